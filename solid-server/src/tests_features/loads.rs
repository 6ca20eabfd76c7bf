//! Loads: thermal strain (free expansion is force-free in 3D, plane strain and plane
//! stress), velocity boundary conditions from a table, body forces.

use super::*;
use nalgebra::Matrix3;

// ---------------------------------------------------------------------------------------
// 2. Thermal strain.
// ---------------------------------------------------------------------------------------

#[test]
fn free_thermal_expansion_is_force_free() {
    // ψ = κθ − τΔT with τ = 3Kα_T (3D, plane strain) or 2κ'α_T (plane stress); for an
    // isotropic in-plane/3D stretch u = ε (X − c), e = ε r0 and θ = dε exactly at EVERY
    // site (m_i is summed over the same, possibly truncated, family), so the deviatoric
    // part vanishes and the force density is exactly (ψ/κdε) times the force density of
    // the same u without ΔT. The free-expansion strain (ψ = 0) is
    //   3D:           ε = α_T ΔT (3Kθ − 3K·3α_TΔT = 0);
    //   plane stress: ε = α_T ΔT (σ_zz = 0: the plate also expands freely through its
    //                 thickness, ε_zz = α_TΔT, in-plane κ'·2ε = 2κ'α_TΔT);
    //   plane strain: ε = 3Kα_TΔT/(2κ') = (1 + ν)α_TΔT (ε_zz = 0 is held, so the plate
    //                 is not stress-free: σ_zz = 2λε − 3Kα_TΔT = −Eα_TΔT, and the
    //                 in-plane strain exceeds α_TΔT).
    // Checked at every particle: |f| ≤ 1e-6 max |f_ref| at the free-expansion strain, and
    // f = (1 − τΔT/(κdε)) f_ref to 1e-6 max |f_ref| at another strain (in plane strain
    // that other strain is α_TΔT, which is NOT force-free: factor 1 − 3K/(2κ') ≠ 0).
    let (alpha_t, dtemp) = (1.0e-5, 20.0);
    let at = alpha_t * dtemp;
    let kp_strain = K2 + MU2 / 3.0;
    let kp_stress = 9.0 * K2 * MU2 / (3.0 * K2 + 4.0 * MU2);
    let nu = (3.0 * K2 - 2.0 * MU2) / (2.0 * (3.0 * K2 + MU2));
    let cases: Vec<(&str, SolidConfig, f64, f64, f64)> = vec![
        // (name, config, κ·d, τ, free-expansion strain)
        ("3D", cube(8, "one", ""), 3.0 * K3, 3.0 * K3 * alpha_t, at),
        (
            "plane strain",
            plate(16, 12, "strain", ""),
            2.0 * kp_strain,
            3.0 * K2 * alpha_t,
            (1.0 + nu) * at,
        ),
        (
            "plane stress",
            plate(16, 12, "stress", ""),
            2.0 * kp_stress,
            2.0 * kp_stress * alpha_t,
            at,
        ),
    ];
    for (name, base, kd, tau, eps_free) in cases {
        assert!(
            (tau * dtemp / kd - eps_free).abs() < 1e-12 * eps_free,
            "{name}"
        );
        let other = if name == "plane strain" { at } else { 2.0 * at };
        for eps in [eps_free, other] {
            let mut cfg = base.clone();
            cfg.material.thermal_expansion = alpha_t;
            cfg.material.reference_temperature = Some(300.0);
            with_gradient(
                &mut cfg,
                &Matrix3::from_diagonal_element(eps),
                &[4.0e-3, 5.0e-3, 3.0e-3],
            );
            let mut m = crate::test_support::model(&cfg).expect("model");
            let d = m.dim();
            m.evaluate_forces();
            let f_ref = m.force_density().to_vec();
            let theta_err = m
                .dilatation()
                .iter()
                .map(|t| (t / (d as f64 * eps) - 1.0).abs())
                .fold(0.0, f64::max);
            m.set_temperature_change(&vec![dtemp; m.num_particles()])
                .expect("ΔT");
            m.evaluate_forces();
            let factor = 1.0 - tau * dtemp / (kd * eps);
            let scale = max_abs(&f_ref);
            let err = m
                .force_density()
                .iter()
                .zip(&f_ref)
                .map(|(f, r)| (f - factor * r).abs())
                .fold(0.0, f64::max)
                / scale;
            eprintln!(
                "thermal {name}: ε/α_TΔT = {:.4}, factor {factor:.4}, |f − factor f_ref| / max|f_ref| \
                 = {err:.2e}, θ/(dε) − 1 ≤ {theta_err:.2e}, max|f_ref| = {scale:.3e}",
                eps / at
            );
            assert!(theta_err < 1e-6, "{name}: θ {theta_err}");
            assert!(err < 1e-6, "{name} ε = {eps}: {err}");
            if eps == eps_free {
                assert!(factor.abs() < 1e-12);
            } else {
                // Can fail: the state is loaded and the thermal term changes the forces.
                assert!(factor.abs() > 0.2 && max_abs(m.force_density()) > 0.2 * scale);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// 4. Velocity boundary condition from a table.
// ---------------------------------------------------------------------------------------

#[test]
fn velocity_table_is_followed_and_integrated_exactly() {
    // v_x(t) piecewise linear through (0, 0), (2 µs, 0.1), (5 µs, 0.1), (6 µs, −0.05),
    // constant beyond; u_x = u_x(t0) + ∫_{t0}^{t} v, t0 the start of the first window.
    // Closed-form ∫_0^t v (m): 1 µs: 0.025e-6; 3 µs: 0.2e-6; 5.5 µs: 0.43125e-6;
    // 8 µs: 0.325e-6 (0.1·1 + 0.1·3 + ½(0.1 − 0.05)·1 − 0.05·2, in µs·m/s).
    let extra =
        "[[boundary]]\nname = \"pull\"\nregion = { x = [18.0e-3, 20.0e-3], y = [0.0, 6.0e-3] }\n\
                 kind = \"velocity\"\ncomponent = \"x\"\n\
                 table = [[0.0, 0.0], [2.0e-6, 0.1], [5.0e-6, 0.1], [6.0e-6, -0.05]]\n";
    // (window end t, v(t), ∫_0^t v), closed form.
    let expected = [
        (1.0e-6, 0.05, 0.025e-6),
        (3.0e-6, 0.1, 0.2e-6),
        (5.5e-6, 0.025, 0.43125e-6),
        (8.0e-6, -0.05, 0.325e-6),
    ];
    for t_first in [0.0, 1.0e-6] {
        let mut m = crate::test_support::model(&plate(20, 6, "strain", extra)).expect("model");
        let np = m.num_particles();
        let region: Vec<usize> = (0..np)
            .filter(|&i| m.positions()[2 * i] > 18.0e-3)
            .collect();
        assert_eq!(region.len(), 12);
        // ∫_0^{t_first} v: 0 at 0, 0.025e-6 at 1 µs.
        let a_first = if t_first == 0.0 { 0.0 } else { 0.025e-6 };
        let mut t0 = t_first;
        let (mut worst_v, mut worst_u) = (0.0f64, 0.0f64);
        for &(t1, v_want, a_end) in expected.iter().filter(|e| e.0 > t_first) {
            let st = m.advance(t0, t1).expect("advance");
            assert!(st.substeps > 1);
            let u_want = a_end - a_first;
            for &i in &region {
                worst_v = worst_v.max((m.velocity()[2 * i] - v_want).abs() / 0.1);
                worst_u = worst_u.max((m.displacement()[2 * i] - u_want).abs() / 0.43125e-6);
            }
            t0 = t1;
        }
        eprintln!(
            "velocity table from t0 = {t_first:e}: worst relative v {worst_v:.2e}, u {worst_u:.2e}"
        );
        assert!(worst_v < 1e-12 && worst_u < 1e-12, "{worst_v} {worst_u}");
        // Can fail: the free particles respond (they are not prescribed).
        let free_moved = (0..np)
            .filter(|i| !region.contains(i))
            .any(|i| m.displacement()[2 * i].abs() > 1e-12);
        assert!(free_moved);
    }
}

// ---------------------------------------------------------------------------------------
// 5. Body force.
// ---------------------------------------------------------------------------------------

#[test]
fn body_force_accelerates_a_free_body_rigidly() {
    // Free 6³ cube at rest, u = 0, body force b on every particle. One Verlet step:
    // f_0 = b (no internal force at u = 0), v_½ = b/ρ·dt/2, u = b/ρ·dt²/2 (the same bits
    // on every particle, so η = 0 and the internal force is exactly 0 again), v = b/ρ·dt.
    let b = [3.0e6, -1.0e6, 2.0e6];
    let extra = format!(
        "[[boundary]]\nname = \"gravity\"\nregion = {{ x = [0.0, 6.0e-3], y = [0.0, 6.0e-3] }}\n\
         kind = \"body_force\"\nvector = [{:e}, {:e}, {:e}]\n",
        b[0], b[1], b[2]
    );
    let mut m = crate::test_support::model(&cube(6, "one", &extra)).expect("model");
    let dt = m.stable_time_step();
    let st = m.advance(0.0, dt).expect("advance");
    assert_eq!(st.substeps, 1);
    let rho = 2200.0;
    let bn = max_abs(&b);
    let (mut ev, mut eu, mut ef) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..m.num_particles() {
        for (k, bk) in b.iter().enumerate() {
            ev = ev.max((m.velocity()[3 * i + k] - bk / rho * dt).abs() / (bn / rho * dt));
            eu = eu.max(
                (m.displacement()[3 * i + k] - 0.5 * bk / rho * dt * dt).abs()
                    / (0.5 * bn / rho * dt * dt),
            );
            ef = ef.max((m.force_density()[3 * i + k] - bk).abs() / bn);
        }
    }
    eprintln!("body force: relative errors v {ev:.2e}, u {eu:.2e}, f {ef:.2e}");
    assert!(ev < 1e-14 && eu < 1e-14 && ef < 1e-14, "{ev} {eu} {ef}");
}

#[test]
fn body_force_adds_to_the_force_density_of_its_region() {
    // A strained plate (random u) with a body force on the left half (x ≤ 6a) and the
    // same plate without: f_with − f_without = b inside the box, 0 outside (round-off of
    // the sum relative to max |f|).
    let b = [1.0e9, -2.0e9];
    let extra = format!(
        "[[boundary]]\nname = \"load\"\nregion = {{ x = [0.0, 6.0e-3], y = [0.0, 8.0e-3] }}\n\
         kind = \"body_force\"\nvector = [{:e}, {:e}]\n",
        b[0], b[1]
    );
    let mut with = crate::test_support::model(&plate(12, 8, "stress", &extra)).expect("model");
    let mut without = crate::test_support::model(&plate(12, 8, "stress", "")).expect("model");
    let np = with.num_particles();
    let u: Vec<f64> = noise(2 * np, 5).iter().map(|r| 1.0e-7 * r).collect();
    for m in [&mut with, &mut without] {
        m.set_displacement(&u).expect("u");
        m.evaluate_forces();
    }
    let scale = max_abs(without.force_density()).max(max_abs(&b));
    let mut worst = 0.0f64;
    let mut inside = 0;
    for i in 0..np {
        let loaded = with.positions()[2 * i] < 6.0e-3;
        inside += usize::from(loaded);
        for (k, bk) in b.iter().enumerate() {
            let want = if loaded { *bk } else { 0.0 };
            let got = with.force_density()[2 * i + k] - without.force_density()[2 * i + k];
            worst = worst.max((got - want).abs() / scale);
        }
    }
    eprintln!("body force region: worst |Δf − b| / scale {worst:.2e} (scale {scale:.3e})");
    assert_eq!(inside, 48);
    assert!(worst < 1e-14, "{worst}");
    assert!(
        max_abs(without.force_density()) > 0.1 * max_abs(&b),
        "u must load the plate"
    );
}
