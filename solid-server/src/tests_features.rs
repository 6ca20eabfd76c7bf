//! Model-level tests of the features that `tests` and `tests3d` do not cover, each against
//! a closed-form or exact expectation: the Gaussian influence function (weighted volume,
//! exact dilatation, lattice-sum stresses, forces against the reference kernels), thermal
//! strain (free expansion is force-free in 3D, plane strain and plane stress), the
//! `interface` rule for the critical stretch of cross-block bonds, velocity boundary tables,
//! body forces, particles at mesh cell centroids, and ADR quasi-static fracture.

use crate::config::SolidConfig;
use crate::lps::{self, LpsParams, Reference};
use crate::{SolidError, SolidModel};

/// Lattice spacing of every test body, m.
const A: f64 = 1.0e-3;
/// Horizon, m (3.015 spacings, as in the other tests).
const DELTA: f64 = 3.015e-3;
/// 3D material (the `tests3d` cube): K, μ in Pa.
const K3: f64 = 12.0e9;
const MU3: f64 = 9.0e9;
/// 2D material (the `tests` plate): K, μ in Pa, ρ in kg/m^3.
const K2: f64 = 1.0e10;
const MU2: f64 = 6.0e9;
const RHO2: f64 = 2500.0;

fn parse(s: &str) -> SolidConfig {
    SolidConfig::from_toml_str(s).unwrap_or_else(|e| panic!("config: {e}\n{s}"))
}

/// Simple cubic lattice n × n × n of spacing [`A`] from the origin; `extra` is appended
/// after `[model]` (model keys first, then further tables).
fn cube(n: usize, influence: &str, extra: &str) -> SolidConfig {
    let l = n as f64 * A;
    parse(&format!(
        r#"[lattice]
x = [0.0, {l:e}]
y = [0.0, {l:e}]
z = [0.0, {l:e}]
spacing = {A:e}
[material]
density = 2200.0
bulk_modulus = {K3:e}
shear_modulus = {MU3:e}
critical_stretch = inf
[model]
horizon = {DELTA:e}
influence = "{influence}"
{extra}
"#
    ))
}

/// Square lattice nx × ny of spacing [`A`] from the origin (2D, `plane` given).
fn plate(nx: usize, ny: usize, plane: &str, extra: &str) -> SolidConfig {
    let (lx, ly) = (nx as f64 * A, ny as f64 * A);
    parse(&format!(
        r#"[lattice]
x = [0.0, {lx:e}]
y = [0.0, {ly:e}]
spacing = {A:e}
[material]
density = {RHO2:e}
bulk_modulus = {K2:e}
shear_modulus = {MU2:e}
critical_stretch = inf
[model]
plane = "{plane}"
horizon = {DELTA:e}
influence = "one"
{extra}
"#
    ))
}

/// u = H (X − c) on every particle at construction (`dim` rows of `h` used).
fn with_gradient(cfg: &mut SolidConfig, h: &[[f64; 3]; 3], c: &[f64; 3]) {
    let d = cfg.dim().expect("a lattice");
    cfg.initial = Some(crate::config::InitialConfig {
        displacement_gradient: (0..d).map(|r| h[r][..d].to_vec()).collect(),
        center: Some(c[..d].to_vec()),
    });
}

fn diag(e: f64) -> [[f64; 3]; 3] {
    [[e, 0.0, 0.0], [0.0, e, 0.0], [0.0, 0.0, e]]
}

/// Particle nearest to `p`.
fn nearest(m: &SolidModel, p: &[f64]) -> usize {
    let d = m.dim();
    let dist = |i: usize| -> f64 {
        (0..d)
            .map(|k| (m.positions()[i * d + k] - p[k]).powi(2))
            .sum()
    };
    (0..m.num_particles())
        .min_by(|&i, &j| dist(i).total_cmp(&dist(j)))
        .expect("particles")
}

/// Distance of particle `i` to the surface of the box [0, extent[k]] (k < dim).
fn depth(m: &SolidModel, i: usize, extent: &[f64]) -> f64 {
    let d = m.dim();
    (0..d)
        .map(|k| {
            let x = m.positions()[i * d + k];
            x.min(extent[k] - x)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Deterministic pseudo-random numbers in [-0.5, 0.5).
fn noise(n: usize, seed: u64) -> Vec<f64> {
    let mut uniform = crate::test_support::lcg(seed);
    (0..n).map(|_| uniform() - 0.5).collect()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// Gaussian influence ω(r) = exp(−r²/δ²), written out here (not through the config).
fn gauss(r: f64) -> f64 {
    (-(r * r) / (DELTA * DELTA)).exp()
}

/// Σ g(ξ) over the simple cubic lattice offsets ξ = a(p, q, r) with 0 < |ξ| ≤ δ: the
/// family of an interior site, computed independently of the model.
fn lattice_sum(g: impl Fn([f64; 3], f64) -> f64) -> f64 {
    let n = (DELTA / A).ceil() as i32;
    let mut s = 0.0;
    for p in -n..=n {
        for q in -n..=n {
            for r in -n..=n {
                if (p, q, r) == (0, 0, 0) {
                    continue;
                }
                let xi = [p as f64 * A, q as f64 * A, r as f64 * A];
                let len = (xi[0] * xi[0] + xi[1] * xi[1] + xi[2] * xi[2]).sqrt();
                if len <= DELTA * (1.0 + 1e-10) {
                    s += g(xi, len);
                }
            }
        }
    }
    s
}

/// Bond geometry of i → j for the current displacement: ξ, Y, |Y| and the extension e
/// = |Y| − |ξ| (the kernels' ξ·η form).
fn bond_state(m: &SolidModel, i: usize, j: usize) -> (Vec<f64>, Vec<f64>, f64, f64) {
    let d = m.dim();
    let (x, u) = (m.positions(), m.displacement());
    let xi: Vec<f64> = (0..d).map(|k| x[j * d + k] - x[i * d + k]).collect();
    let eta: Vec<f64> = (0..d).map(|k| u[j * d + k] - u[i * d + k]).collect();
    let y: Vec<f64> = (0..d).map(|k| xi[k] + eta[k]).collect();
    let ylen = y.iter().map(|v| v * v).sum::<f64>().sqrt();
    let r = xi.iter().map(|v| v * v).sum::<f64>().sqrt();
    let num: f64 = (0..d).map(|k| 2.0 * xi[k] * eta[k] + eta[k] * eta[k]).sum();
    (xi, y, ylen, num / (ylen + r))
}

/// Bond stretch as the breaking test sees it: (2ξ·η + η·η) / (r0 (|Y| + r0)), r0 the
/// stored (f32) length.
fn stretch(m: &SolidModel, i: usize, j: usize, r0: f64) -> f64 {
    let d = m.dim();
    let (x, u) = (m.positions(), m.displacement());
    let (mut num, mut yy) = (0.0, 0.0);
    for k in 0..d {
        let (xi, eta) = (x[j * d + k] - x[i * d + k], u[j * d + k] - u[i * d + k]);
        num += 2.0 * xi * eta + eta * eta;
        yy += (xi + eta) * (xi + eta);
    }
    num / (r0 * (yy.sqrt() + r0))
}

/// Site stress σ_ab = Σ_j V_j t_ij (Y_a/|Y|) ξ_b with the Gaussian t_ij = ω(r0)(A_i r0 +
/// B_i e) (the force-state moment of i's own bonds) from the last force pass.
fn gaussian_site_stress(m: &SolidModel, i: usize) -> [[f64; 3]; 3] {
    let d = m.dim();
    let [ai, bi] = m.coefficients()[i];
    let mut s = [[0.0; 3]; 3];
    for b in m.bonds().family(i) {
        if !b.intact {
            continue;
        }
        let (xi, y, ylen, e) = bond_state(m, i, b.j);
        let t = gauss(b.r0) * (ai * b.r0 + bi * e) * m.volumes()[b.j];
        for p in 0..d {
            for q in 0..d {
                s[p][q] += t * y[p] / ylen * xi[q];
            }
        }
    }
    s
}

// ---------------------------------------------------------------------------------------
// 1. Gaussian influence function.
// ---------------------------------------------------------------------------------------

#[test]
fn gaussian_weighted_volume_exact_dilatation_and_interior_equilibrium() {
    // 15³ simple cubic lattice, δ = 3.015a, ω = exp(−r²/δ²). As for ω = 1/r
    // (`tests3d::lammps_interior_anchors_and_exact_dilatation`): for a homogeneous
    // u = H (X − c), θ = tr H at every site whose family is complete (linear part exact,
    // O(|H|²) and the f32 r0 below 1e-6 tr H), and the force density vanishes where the
    // neighbours' families are complete too (depth > 2δ).
    let n = 15;
    let l = n as f64 * A;
    let centre = [7.5e-3; 3];
    let h = [
        [3e-7, 1e-7, -2e-7],
        [0.5e-7, -1e-7, 0.7e-7],
        [-1e-7, 2e-7, 4e-7],
    ];
    let mut cfg = cube(n, "gaussian", "");
    with_gradient(&mut cfg, &h, &centre);
    let mut m = crate::test_support::model(&cfg).expect("model");
    let c = nearest(&m, &centre);
    assert_eq!(m.bonds().family(c).len(), 122);

    // m = Σ V ω |ξ|² over the 122 offsets, summed here from the Gaussian formula; it is
    // far from the ω = 1 value, so a wrong influence function cannot pass.
    let m_gauss = lattice_sum(|_, r| A.powi(3) * gauss(r) * r * r);
    let m_one = lattice_sum(|_, r| A.powi(3) * r * r);
    let m_err = (m.weighted_volume()[c] / m_gauss - 1.0).abs();
    eprintln!(
        "gaussian: m = {:.6} a^5 (ω = 1: {:.6} a^5), relative error {m_err:.2e}",
        m_gauss / A.powi(5),
        m_one / A.powi(5)
    );
    assert!(m_err < 1e-6, "m {} vs {m_gauss}", m.weighted_volume()[c]);
    assert!(m_gauss < 0.7 * m_one);

    m.evaluate_forces();
    let tr = h[0][0] + h[1][1] + h[2][2];
    let (mut checked, mut worst_theta) = (0, 0.0f64);
    for i in 0..m.num_particles() {
        if depth(&m, i, &[l; 3]) > 3.1 * A {
            let err = (m.dilatation()[i] - tr).abs() / tr.abs();
            worst_theta = worst_theta.max(err);
            checked += 1;
        }
    }
    eprintln!("gaussian: θ vs tr H at {checked} interior sites, worst relative {worst_theta:.2e}");
    assert_eq!(checked, 9 * 9 * 9);
    assert!(worst_theta < 1e-6, "{worst_theta}");
    // Can fail: a corner site's θ is not tr H.
    assert!((m.dilatation()[0] - tr).abs() > 1e-3 * tr.abs());

    // Interior force density against the largest single-bond term of the same site,
    // V_j ω |(A_i + A_j) r0 + (B_i + B_j) e|.
    let bond_term = |i: usize| -> f64 {
        let [ai, bi] = m.coefficients()[i];
        m.bonds()
            .family(i)
            .iter()
            .map(|b| {
                let [aj, bj] = m.coefficients()[b.j];
                let (_, _, _, e) = bond_state(&m, i, b.j);
                (m.volumes()[b.j] * gauss(b.r0) * ((ai + aj) * b.r0 + (bi + bj) * e)).abs()
            })
            .fold(0.0, f64::max)
    };
    let (mut deep, mut worst_f) = (0, 0.0f64);
    for i in 0..m.num_particles() {
        if depth(&m, i, &[l; 3]) > 2.0 * DELTA + 0.1 * A {
            let f = max_abs(&m.force_density()[3 * i..3 * i + 3]);
            worst_f = worst_f.max(f / bond_term(i));
            deep += 1;
        }
    }
    eprintln!("gaussian: |f| / single-bond term at {deep} deep sites, worst {worst_f:.2e}");
    assert_eq!(deep, 27);
    assert!(worst_f < 1e-10, "{worst_f}");
    // Can fail: a surface site is not in equilibrium.
    assert!(max_abs(&m.force_density()[0..3]) > 0.1 * bond_term(0));
}

#[test]
fn gaussian_bulk_stress_matches_lattice_sums() {
    // Force-state moment σ = Σ_j V_j t_ij (Y/|Y|) ⊗ ξ at the centre of a 13³ lattice (as
    // `tests3d::bulk_stress_3d_matches_continuum` for ω = 1/r), with the Gaussian ω.
    // Isotropic ε: e = ε r0 and θ = 3ε exactly, so σ = 3Kε I for any ω (1e-6).
    // Shear: to first order in ε, θ = 0 and t = ω (15μ/m) e, so
    //   simple shear u = ε(y, x, 0): σ_xy/(2με) = 15 Σ ω ξx²ξy²/r² / Σ ω r²,
    //   pure shear u = ε(x, −y, 0): (σ_xx − σ_yy)/(4με) = (15/4) Σ ω (ξx² − ξy²)²/r² / Σ ω r²,
    // lattice sums over the 122 offsets, evaluated here (1e-5: O(ε) nonlinearity); both
    // are 1 for a continuous isotropic family.
    let eps = 1.0e-6;
    let centre = [6.5e-3; 3];
    let stress = |h: [[f64; 3]; 3]| {
        let mut cfg = cube(13, "gaussian", "");
        with_gradient(&mut cfg, &h, &centre);
        let mut m = crate::test_support::model(&cfg).expect("model");
        m.evaluate_forces();
        let c = nearest(&m, &centre);
        gaussian_site_stress(&m, c)
    };
    let s = stress(diag(eps));
    let p = 3.0 * K3 * eps;
    let mut worst = 0.0f64;
    for (a, row) in s.iter().enumerate() {
        for (b, v) in row.iter().enumerate() {
            let want = if a == b { p } else { 0.0 };
            worst = worst.max((v - want).abs() / p);
        }
    }
    eprintln!("gaussian: isotropic σ vs 3Kε I, worst relative {worst:.2e}");
    assert!(worst < 1e-6, "{s:?}");

    let m_sum = lattice_sum(|_, r| gauss(r) * r * r);
    let r_xy_lattice =
        15.0 * lattice_sum(|x, r| gauss(r) * x[0] * x[0] * x[1] * x[1] / (r * r)) / m_sum;
    let r_axes_lattice =
        3.75 * lattice_sum(|x, r| gauss(r) * (x[0] * x[0] - x[1] * x[1]).powi(2) / (r * r)) / m_sum;
    let s = stress([[0.0, eps, 0.0], [eps, 0.0, 0.0], [0.0; 3]]);
    let r_xy = s[0][1] / (2.0 * MU3 * eps);
    let s = stress([[eps, 0.0, 0.0], [0.0, -eps, 0.0], [0.0; 3]]);
    let r_axes = (s[0][0] - s[1][1]) / (4.0 * MU3 * eps);
    eprintln!(
        "gaussian: μ_eff/μ simple shear {r_xy:.6} (lattice sum {r_xy_lattice:.6}), \
         axis pure shear {r_axes:.6} (lattice sum {r_axes_lattice:.6})"
    );
    assert!(
        (r_xy / r_xy_lattice - 1.0).abs() < 1e-5,
        "{r_xy} vs {r_xy_lattice}"
    );
    assert!(
        (r_axes / r_axes_lattice - 1.0).abs() < 1e-5,
        "{r_axes} vs {r_axes_lattice}"
    );
    // The cubic lattice is not isotropic: measured 1.0844 / 0.8735; within 15 % of the
    // continuum μ either way, and different from the ω = 1/r values (1.086 / 0.871).
    assert!((0.85..1.15).contains(&r_xy) && (0.85..1.15).contains(&r_axes));
    // The 1e-5 checks discriminate: the ω = 1/r lattice sums differ by more than 1e-3.
    let m_inv = lattice_sum(|_, r| r);
    let r_xy_inv = 15.0 * lattice_sum(|x, r| x[0] * x[0] * x[1] * x[1] / (r * r * r)) / m_inv;
    let r_axes_inv =
        3.75 * lattice_sum(|x, r| (x[0] * x[0] - x[1] * x[1]).powi(2) / (r * r * r)) / m_inv;
    eprintln!("ω = 1/r lattice sums: {r_xy_inv:.6}, {r_axes_inv:.6}");
    assert!((r_xy_inv / r_xy_lattice - 1.0).abs() > 1e-3);
    assert!((r_axes_inv / r_axes_lattice - 1.0).abs() > 1e-3);
}

#[test]
fn gaussian_forces_match_reference_kernels() {
    // Random displacement on an 8³ lattice (surface sites included): the model's compact
    // kernels (lane-blocked, f32 r0) against the f64 reference kernels of `lps` fed with
    // Gaussian weights w = β ω V_j computed here with the model's δ, without and with the
    // LAMMPS partial volume β = min((δ + a/2 − r0)/a, 1). Agreement to 1e-6 of max |f|
    // (the f32 r0 in ω, β and the extension's denominator).
    for pv in ["none", "lammps"] {
        let mut m =
            crate::test_support::model(&cube(8, "gaussian", &format!("partial_volume = \"{pv}\"")))
                .expect("model");
        let np = m.num_particles();
        let u: Vec<f64> = noise(3 * np, 21).iter().map(|r| 2.0e-7 * r).collect();
        m.set_displacement(&u).expect("u");
        m.evaluate_forces();

        let x = m.positions().to_vec();
        let bonds = crate::neighbors::build_bonds(3, &x, DELTA);
        assert_eq!(bonds.num_directed(), m.bonds().num_directed());
        let beta = |r: f64| match pv {
            "lammps" => ((DELTA + 0.5 * A - r) / A).min(1.0),
            _ => 1.0,
        };
        let w: Vec<f64> = bonds
            .neighbor
            .iter()
            .zip(&bonds.length)
            .map(|(&j, &r)| beta(r) * gauss(r) * m.volumes()[j as usize])
            .collect();
        let r = Reference {
            dim: 3,
            positions: &x,
            bonds: &bonds,
            weight: &w,
        };
        let intact = vec![true; bonds.num_directed()];
        let mut mv = vec![0.0; np];
        lps::weighted_volume(&bonds, &w, &mut mv);
        let mut theta = vec![0.0; np];
        lps::dilatation(&r, &intact, &u, &mv, &mut theta);
        let params = LpsParams {
            dim: 3,
            kappa: K3,
            mu: MU3,
            alpha: 0.0,
        };
        let (mut ca, mut cb) = (vec![0.0; np], vec![0.0; np]);
        lps::force_coefficients(&params, &mv, &theta, &vec![0.0; np], &mut ca, &mut cb);
        let mut f = vec![0.0; 3 * np];
        lps::force_density(&r, &intact, &u, &ca, &cb, &mut f);

        let rel = |a: &[f64], b: &[f64]| {
            let d: Vec<f64> = a.iter().zip(b).map(|(p, q)| p - q).collect();
            max_abs(&d) / max_abs(b)
        };
        let (em, et, ef) = (
            rel(m.weighted_volume(), &mv),
            rel(m.dilatation(), &theta),
            rel(m.force_density(), &f),
        );
        eprintln!("gaussian {pv}: model vs reference: m {em:.2e}, θ {et:.2e}, f {ef:.2e}");
        assert!(em < 1e-6 && et < 1e-6 && ef < 1e-6, "{pv}: {em} {et} {ef}");
        assert!(max_abs(&f) > 0.0);
    }
}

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
            with_gradient(&mut cfg, &diag(eps), &[4.0e-3, 5.0e-3, 3.0e-3]);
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
// 3. Interface rule for cross-block bonds.
// ---------------------------------------------------------------------------------------

#[test]
fn interface_stronger_keeps_and_weaker_breaks_cross_bonds() {
    // Plate 16a × 8a: block 0 (x < 8a) s_c = 1e-3, block `strong` (x > 8a) s_c = 3e-3.
    // Uniform isotropic stretch s = 2e-3 (every bond's stretch is s), held by a `hold` set
    // on all particles, one Verlet step. Block-0 bonds break and block-1 bonds survive
    // with either rule; cross bonds take min (weaker: break) or max (stronger: survive).
    let s = 2.0e-3;
    for (rule, cross_break) in [("weaker", true), ("stronger", false)] {
        let mut cfg = plate(
            16,
            8,
            "strain",
            &format!(
                "interface = \"{rule}\"\n\
                 [[boundary]]\nname = \"all\"\nregion = {{ x = [0.0, 16.0e-3], y = [0.0, 8.0e-3] }}\nkind = \"hold\"\n"
            ),
        );
        cfg.material.critical_stretch = Some(1.0e-3);
        let mut strong = cfg.material.clone();
        strong.critical_stretch = Some(3.0e-3);
        cfg.block.push(crate::config::BlockConfig {
            name: "strong".into(),
            region: Some(crate::config::RegionConfig {
                x: [8.0e-3, 16.0e-3],
                y: [0.0, 8.0e-3],
                z: None,
            }),
            mesh_region: None,
            material: strong,
        });
        with_gradient(&mut cfg, &diag(s), &[0.0; 3]);
        let mut m = crate::test_support::model(&cfg).expect("model");
        assert_eq!(m.broken_bonds(), 0);
        let dt = m.stable_time_step();
        let st = m.advance(0.0, dt).expect("advance");
        assert_eq!(st.substeps, 1);
        let u_err = (0..m.num_particles())
            .map(|i| (m.displacement()[2 * i] - s * m.positions()[2 * i]).abs())
            .fold(0.0, f64::max);
        assert!(u_err < 1e-20, "hold keeps the stretch: {u_err}");
        // [intact, broken] directed counts: block 0, block 1, cross.
        let mut count = [[0u64; 2]; 3];
        let ids = m.block_ids();
        for i in 0..m.num_particles() {
            m.bonds().for_each(i, |b| {
                let kind = match (ids[i], ids[b.j]) {
                    (0, 0) => 0,
                    (1, 1) => 1,
                    _ => 2,
                };
                count[kind][usize::from(!b.intact)] += 1;
            });
        }
        eprintln!(
            "interface {rule}: [intact, broken] block0 {:?} block1 {:?} cross {:?}",
            count[0], count[1], count[2]
        );
        assert!(count.iter().all(|c| c[0] + c[1] > 0));
        assert_eq!(count[0][0], 0, "{rule}: every block-0 bond breaks");
        assert_eq!(count[1][1], 0, "{rule}: no block-1 bond breaks");
        let cross = count[2][0] + count[2][1];
        assert_eq!(count[2][1], if cross_break { cross } else { 0 }, "{rule}");
        assert_eq!(2 * m.broken_bonds(), count[0][1] + count[2][1]);
        assert_eq!(st.newly_broken, m.broken_bonds());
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

// ---------------------------------------------------------------------------------------
// 6. Particles from a mesh.
// ---------------------------------------------------------------------------------------

#[test]
fn box_mesh_particles_equal_the_lattice() {
    // Structured hex8 box 10a × 10a × 10a: one particle per cell at its centroid, volume
    // a³; the cell-centroid body is the simple cubic lattice (in Morton order), so under
    // a homogeneous gradient θ = tr H at interior particles (1e-6) and the whole force
    // density equals the lattice model's, particle by particle (1e-9 of max |f|).
    let h = [
        [2e-7, -1e-7, 0.5e-7],
        [1e-7, 3e-7, -2e-7],
        [0.0, 1.5e-7, -1e-7],
    ];
    let centre = [5.0e-3; 3];
    let lattice = cube(10, "one", "");
    let mut cfg = lattice.clone();
    cfg.lattice = None;
    cfg.mesh = Some(mesh::MeshSpec::Box {
        cell: mesh::CellKind::Hex8,
        x: [0.0, 10.0e-3],
        y: [0.0, 10.0e-3],
        z: [0.0, 10.0e-3],
        nx: 10,
        ny: 10,
        nz: 10,
    });
    with_gradient(&mut cfg, &h, &centre);
    let mut lat = lattice;
    with_gradient(&mut lat, &h, &centre);

    let cells = cfg
        .mesh
        .as_ref()
        .expect("mesh")
        .generate()
        .expect("mesh")
        .num_cells();
    let mut m = crate::test_support::model(&cfg).expect("mesh model");
    let mut ml = crate::test_support::model(&lat).expect("lattice model");
    assert_eq!((m.dim(), m.num_particles(), cells), (3, 1000, 1000));
    let vol: f64 = m.volumes().iter().sum();
    assert!((vol / 1.0e-6 - 1.0).abs() < 1e-12, "{vol}");
    assert!(m
        .volumes()
        .iter()
        .all(|v| (v / A.powi(3) - 1.0).abs() < 1e-12));
    assert_eq!(m.num_directed_bonds(), ml.num_directed_bonds());

    m.evaluate_forces();
    ml.evaluate_forces();
    let tr = h[0][0] + h[1][1] + h[2][2];
    let (mut interior, mut worst_theta, mut worst_f) = (0, 0.0f64, 0.0f64);
    let f_scale = max_abs(ml.force_density());
    for i in 0..m.num_particles() {
        let p = &m.positions()[3 * i..3 * i + 3];
        // The lattice site with the same position (raster order, x fastest).
        let ix: Vec<usize> = p.iter().map(|v| (v / A - 0.5).round() as usize).collect();
        let j = ix[0] + 10 * (ix[1] + 10 * ix[2]);
        for (k, pk) in p.iter().enumerate() {
            assert!(
                (pk - ml.positions()[3 * j + k]).abs() < 1e-15,
                "particle {i}"
            );
            let df = m.force_density()[3 * i + k] - ml.force_density()[3 * j + k];
            worst_f = worst_f.max(df.abs() / f_scale);
        }
        if depth(&m, i, &[10.0e-3; 3]) > 3.1 * A {
            interior += 1;
            worst_theta = worst_theta.max((m.dilatation()[i] - tr).abs() / tr.abs());
        }
    }
    eprintln!("box mesh: θ vs tr H at {interior} interior particles, worst {worst_theta:.2e}; f vs lattice {worst_f:.2e}");
    assert_eq!(interior, 64);
    assert!(worst_theta < 1e-6, "{worst_theta}");
    assert!(worst_f < 1e-9, "{worst_f}");
    assert!(f_scale > 0.0);
}

#[test]
fn rectangle_and_tet_meshes_count_cells_and_conserve_volume() {
    // Unstructured-centroid meshes: particle count = cell count (tri3: 2 per quad, tet4: 6
    // per hex), volumes sum to the domain's to 1e-12.
    let cases = [
        (
            "[mesh]\ngenerator = \"rectangle\"\ncell = \"quad4\"\nx = [0.0, 12.0e-3]\ny = [0.0, 5.0e-3]\nnx = 12\nny = 5\n\
             [model]\nplane = \"stress\"\n",
            60,
            12.0e-3 * 5.0e-3,
        ),
        (
            "[mesh]\ngenerator = \"rectangle\"\ncell = \"tri3\"\nx = [0.0, 12.0e-3]\ny = [0.0, 5.0e-3]\nnx = 12\nny = 5\n\
             [model]\nplane = \"strain\"\n",
            120,
            12.0e-3 * 5.0e-3,
        ),
        (
            "[mesh]\ngenerator = \"box\"\ncell = \"tet4\"\nx = [0.0, 4.0e-3]\ny = [0.0, 3.0e-3]\nz = [0.0, 5.0e-3]\nnx = 4\nny = 3\nnz = 5\n\
             [model]\n",
            360,
            60.0e-9,
        ),
    ];
    for (mesh, count, volume) in cases {
        let cfg = parse(&format!(
            "{mesh}horizon = {DELTA:e}\ninfluence = \"one\"\n\
             [material]\ndensity = 2500.0\nbulk_modulus = 1.0e10\nshear_modulus = 6.0e9\ncritical_stretch = inf\n"
        ));
        let cells = cfg
            .mesh
            .as_ref()
            .expect("mesh")
            .generate()
            .expect("mesh")
            .num_cells();
        let m = crate::test_support::model(&cfg).expect("model");
        let vol: f64 = m.volumes().iter().sum();
        eprintln!(
            "mesh: {} particles, volume relative error {:.2e}",
            m.num_particles(),
            (vol / volume - 1.0).abs()
        );
        assert_eq!((m.num_particles(), cells), (count, count));
        assert!((vol / volume - 1.0).abs() < 1e-12, "{vol} vs {volume}");
        let mass: f64 = m.masses().iter().sum();
        assert!((mass / (2500.0 * volume) - 1.0).abs() < 1e-12);
    }
}

#[test]
fn layered_mesh_regions_become_blocks() {
    // Layered quad4 rectangle: `lower` 3 cells over 3 mm, `upper` 2 cells over 2 mm; block
    // `top` selects the `upper` region: particles above y = 3 mm are block 1.
    let cfg = parse(
        "[mesh]\ngenerator = \"layered_rectangle\"\ncell = \"quad4\"\nx = [0.0, 6.0e-3]\ny0 = 0.0\nnx = 6\n\
         layers = [{ name = \"lower\", thickness = 3.0e-3, cells = 3 }, { name = \"upper\", thickness = 2.0e-3, cells = 2 }]\n\
         [material]\ndensity = 2500.0\nbulk_modulus = 1.0e10\nshear_modulus = 6.0e9\ncritical_stretch = inf\n\
         [[block]]\nname = \"top\"\nmesh_region = \"upper\"\n\
         [block.material]\ndensity = 4000.0\nbulk_modulus = 1.0e10\nshear_modulus = 6.0e9\ncritical_stretch = inf\n\
         [model]\nplane = \"strain\"\nhorizon = 3.015e-3\ninfluence = \"one\"\n",
    );
    let m = crate::test_support::model(&cfg).expect("model");
    assert_eq!(m.num_particles(), 30);
    assert_eq!(m.block_names(), ["default".to_string(), "top".to_string()]);
    for i in 0..30 {
        let y = m.positions()[2 * i + 1];
        assert_eq!(
            m.block_ids()[i],
            u32::from(y > 3.0e-3),
            "particle {i} at y = {y}"
        );
    }
    let mass: f64 = m.masses().iter().sum();
    let want = 2500.0 * 18.0e-6 + 4000.0 * 12.0e-6;
    assert!((mass / want - 1.0).abs() < 1e-12, "{mass} vs {want}");
}

// ---------------------------------------------------------------------------------------
// 7. ADR quasi-static fracture.
// ---------------------------------------------------------------------------------------

/// Largest stretch over the intact bonds (as the breaking test computes it), and the
/// largest ratio of an intact bond's stretch to its critical stretch.
fn stretch_extremes(m: &SolidModel) -> (f64, f64) {
    let mut intact = f64::NEG_INFINITY;
    let mut over = 0.0f64;
    let sc = m.critical_stretch();
    for i in 0..m.num_particles() {
        m.bonds().for_each(i, |b| {
            if b.intact {
                let s = stretch(m, i, b.j, b.r0);
                intact = intact.max(s);
                over = over.max(s / (sc[i].min(sc[b.j]) as f64));
            }
        });
    }
    (intact, over)
}

#[test]
fn adr_bar_holds_below_and_breaks_above_the_critical_stretch() {
    // Plane-stress bar 30a × 5a, s_c = 1e-4: the left grip (x < 2a) on an x roller, the
    // right grip (x > 28a) at u_x = t (the load parameter t is the grip displacement U,
    // m); y free everywhere (the bar narrows). Nominal strain ε = U / 27a (the innermost
    // grip columns are 27a apart). The most stretched bond, at the corner next to the
    // right grip, carries 1.43 ε, so the elastic steps are ε = 0.3 and 0.6 s_c.
    // Elastic steps: Ok (converged), nothing breaks, every bond below s_c, the two grip
    // reactions balance, and the response is linear: R(0.6)/R(0.3) = 2 (to 1e-3: geometric
    // nonlinearity O(s_c), ADR tolerance 1e-8).
    // ε = 1.5 s_c: every axial bond is over-stretched at once, bonds break within the load
    // step, which ends (as `advance` documents: relax, break, repeat until no bond breaks)
    // converged with no intact bond above s_c; the damaged bar is much softer (reaction
    // below half the linear extrapolation). ε = 2 s_c: nothing more breaks (measured), so
    // the damaged network answers linearly, R(2)/R(1.5) = 4/3 (1e-3).
    let sc = 1.0e-4;
    let l_free = 27.0 * A;
    let extra = "[integrator]\nkind = \"adr\"\ntolerance = 1.0e-8\nmax_iterations = 200000\n\
                 [[boundary]]\nname = \"left\"\nregion = { x = [0.0, 2.0e-3], y = [0.0, 5.0e-3] }\nkind = \"roller\"\ncomponent = \"x\"\n\
                 [[boundary]]\nname = \"right\"\nregion = { x = [28.0e-3, 30.0e-3], y = [0.0, 5.0e-3] }\nkind = \"displacement\"\ncomponent = \"x\"\nrate = 1.0\n";
    let mut cfg = plate(30, 5, "stress", extra);
    cfg.material.critical_stretch = Some(sc);
    let mut m = crate::test_support::model(&cfg).expect("model");
    let np = m.num_particles();
    // Grip reaction, N/m: minus the x force the bar exerts on the grip's particles.
    let reaction = |m: &SolidModel, right: bool| -> f64 {
        (0..np)
            .filter(|&i| {
                let x = m.positions()[2 * i];
                if right {
                    x > 28.0e-3
                } else {
                    x < 2.0e-3
                }
            })
            .map(|i| -m.force_density()[2 * i] * m.volumes()[i])
            .sum()
    };
    let free_force = |m: &SolidModel| -> f64 {
        (0..np)
            .filter(|&i| (2.0e-3..28.0e-3).contains(&m.positions()[2 * i]))
            .map(|i| max_abs(&m.force_density()[2 * i..2 * i + 2]))
            .fold(0.0, f64::max)
    };
    let bond_force_scale = 15.0e9 * sc / A; // E s_c / a, N/m^3

    let mut t = 0.0;
    let mut reactions: Vec<f64> = Vec::new();
    for frac in [0.3, 0.6, 1.5, 2.0] {
        let t1 = frac * sc * l_free;
        let before = m.broken_bonds();
        let res = m.advance(t, t1);
        t = t1;
        let (smax, over) = stretch_extremes(&m);
        let (rr, rl) = (reaction(&m, true), reaction(&m, false));
        let ff = free_force(&m) / bond_force_scale;
        eprintln!(
            "adr ε = {frac} s_c: {res:?}, broken {}, max intact stretch {smax:.4e} ({over:.4} s_c), \
             reactions {rr:.4e} / {rl:.4e} N/m, free |f| {ff:.2e} E s_c/a",
            m.broken_bonds()
        );
        let st = match res {
            Ok(st) => st,
            Err(e @ SolidError::NotConverged { .. }) => panic!("ε = {frac} s_c: {e}"),
            Err(e) => panic!("{e}"),
        };
        assert_eq!(st.substeps, 1);
        assert!(st.iterations > 0);
        assert_eq!(m.broken_bonds(), before + st.newly_broken);
        assert!(
            over <= 1.0,
            "ε = {frac} s_c: an intact bond is above s_c ({over})"
        );
        assert!(rr > 0.0 && (rr + rl).abs() < 1e-4 * rr, "balance {rr} {rl}");
        assert!(ff < 1e-4, "ε = {frac} s_c: residual force {ff}");
        match frac {
            0.3 | 0.6 => assert_eq!((st.newly_broken, m.broken_bonds()), (0, 0)),
            1.5 => {
                assert!(st.newly_broken > 0, "bonds must break above s_c");
                let linear = reactions[1] * 1.5 / 0.6;
                assert!(rr < 0.5 * linear, "damaged bar: {rr} vs linear {linear}");
            }
            _ => {
                assert_eq!(st.newly_broken, 0);
                let r = rr / reactions[2];
                assert!((r / (4.0 / 3.0) - 1.0).abs() < 1e-3, "damaged, linear: {r}");
            }
        }
        reactions.push(rr);
    }
    let r = reactions[1] / reactions[0];
    assert!((r / 2.0 - 1.0).abs() < 1e-3, "linear response: {r}");
}
