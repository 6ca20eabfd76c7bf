//! 3D and LAMMPS-anchor tests of the model (timings are `solid-bench`'s job).

use crate::config::SolidConfig;
use crate::test_support::on_threads;
use crate::SolidModel;
use nalgebra::{Matrix3, Vector3};

use crate::anchor::lammps_plate;

fn cube(n: usize, influence: &str, pv: &str, extra: &str) -> SolidConfig {
    let a = 1.0e-3;
    let l = n as f64 * a;
    SolidConfig::from_toml_str(&format!(
        r#"[lattice]
x = [0.0, {l:e}]
y = [0.0, {l:e}]
z = [0.0, {l:e}]
spacing = {a:e}
[material]
density = 2200.0
bulk_modulus = 12.0e9
shear_modulus = 9.0e9
critical_stretch = inf
[model]
horizon = {d:e}
influence = "{influence}"
partial_volume = "{pv}"
correction = "none"
{extra}
"#,
        d = 3.015 * a
    ))
    .expect("cube config")
}

/// Particle nearest to `p`.
fn nearest(m: &SolidModel, p: &[f64]) -> usize {
    let d = m.dim();
    (0..m.num_particles())
        .min_by(|&i, &j| {
            let di: f64 = (0..d)
                .map(|k| (m.positions()[i * d + k] - p[k]).powi(2))
                .sum();
            let dj: f64 = (0..d)
                .map(|k| (m.positions()[j * d + k] - p[k]).powi(2))
                .sum();
            di.total_cmp(&dj)
        })
        .expect("particles")
}

/// Site stress σ = Σ_j V_j t_ij (Y/|Y|) ⊗ ξ, t_ij = β ω (A_i r0 + B_i e) (the force-state
/// moment of i's own bonds), from the last force pass; in 2D the third row and column
/// are zero.
fn site_stress(m: &SolidModel, i: usize) -> Matrix3<f64> {
    let d = m.dim();
    let (x, u) = (m.positions(), m.displacement());
    // The vector of particle p in a flat field, zero beyond `d`.
    let at = |v: &[f64], p: usize| Vector3::from_fn(|k, _| if k < d { v[p * d + k] } else { 0.0 });
    let [ai, bi] = m.coefficients()[i];
    let wf = m.weight_fn();
    let mut s = Matrix3::zeros();
    for bd in m.bonds().family(i) {
        if !bd.intact {
            continue;
        }
        let (j, r0) = (bd.j, bd.r0);
        let xi = at(x, j) - at(x, i);
        let y = xi + at(u, j) - at(u, i);
        let (ylen, r) = (y.norm(), xi.norm());
        let e = ylen - r;
        let t = wf.wr0(r0) / r0 * (ai * r0 + bi * e) * m.volumes()[j];
        s += (y * t / ylen) * xi.transpose();
    }
    s
}

/// u = H (X − c) on every particle at construction (the leading `dim` × `dim` block of
/// `h` used).
fn with_gradient(cfg: &mut SolidConfig, h: Matrix3<f64>, c: [f64; 3]) {
    let d = cfg.dim().expect("a lattice");
    cfg.initial = Some(crate::config::InitialConfig {
        displacement_gradient: (0..d)
            .map(|r| (0..d).map(|q| h[(r, q)]).collect())
            .collect(),
        center: Some(c[..d].to_vec()),
    });
}

#[test]
fn lammps_interior_anchors_and_exact_dilatation() {
    // Interior site of a simple cubic lattice, δ = 3.015a, V = a³, ω = 1/r.
    let a: f64 = 1.0e-3;
    let centre = [6.5e-3, 6.5e-3, 6.5e-3];
    for (pv, m_anchor) in [("lammps", 230.93), ("none", 285.22)] {
        let mut cfg = cube(13, "inverse_distance", pv, "");
        // An arbitrary small homogeneous deformation: θ = tr H exactly in the bulk.
        #[rustfmt::skip]
        let h = Matrix3::new(
            3e-7, 1e-7, -2e-7,
            0.5e-7, -1e-7, 0.7e-7,
            -1e-7, 2e-7, 4e-7,
        );
        with_gradient(&mut cfg, h, centre);
        let mut m = crate::test_support::model(&cfg).expect("model");
        let c = nearest(&m, &centre);
        assert_eq!(m.bonds().family(c).len(), 122);
        let ma4 = m.weighted_volume()[c] / a.powi(4);
        assert!((ma4 - m_anchor).abs() < 0.005, "{pv}: m = {ma4} a^4");
        m.evaluate_forces();
        let tr = h.trace();
        let mut checked = 0;
        for i in 0..m.num_particles() {
            let p = &m.positions()[3 * i..3 * i + 3];
            let depth = p
                .iter()
                .map(|v| v.min(13e-3 - v))
                .fold(f64::INFINITY, f64::min);
            if depth > 3.1 * a {
                let th = m.dilatation()[i];
                // Linear part exact; O(|H|²) and the f32 r0 in e's denominator: < 1e-6 tr.
                assert!(
                    (th - tr).abs() < 1e-6 * tr.abs(),
                    "{pv} i {i}: θ {th} vs {tr}"
                );
                checked += 1;
            }
        }
        assert!(checked >= 125, "{checked}");
        // Can fail: a surface site's θ is not tr H.
        assert!((m.dilatation()[0] - tr).abs() > 1e-3 * tr.abs());
    }
}

#[test]
fn bulk_stress_3d_matches_continuum() {
    // Stress as the force-state moment Σ_j V_j t_ij (Y/|Y|) ⊗ ξ at the centre site.
    let (k, mu) = (12.0e9, 9.0e9);
    let centre = [6.5e-3, 6.5e-3, 6.5e-3];
    let eps = 1.0e-6;
    for (pv, shear_anchor, axes_anchor) in [("lammps", 1.060, 0.910), ("none", 1.086, 0.871)] {
        // Isotropic expansion: σ = 3Kε I (exact: e_d = 0).
        let mut cfg = cube(13, "inverse_distance", pv, "");
        with_gradient(&mut cfg, Matrix3::from_diagonal_element(eps), centre);
        let mut m = crate::test_support::model(&cfg).expect("model");
        m.evaluate_forces();
        let c = nearest(&m, &centre);
        let s = site_stress(&m, c);
        for p in 0..3 {
            assert!(
                (s[(p, p)] - 3.0 * k * eps).abs() < 1e-6 * 3.0 * k * eps,
                "{s:?}"
            );
            for q in 0..3 {
                if p != q {
                    assert!(s[(p, q)].abs() < 1e-6 * k * eps, "{s:?}");
                }
            }
        }
        // Simple shear ε_xy = ε (u = ε(y, x, 0)): σ_xy = 2 μ_eff ε; the cubic lattice gives
        // μ_eff/μ = 1.086 (1.060 with β) by direct summation (bench/lammps/README.md).
        let mut cfg = cube(13, "inverse_distance", pv, "");
        let shear = Matrix3::new(0.0, eps, 0.0, eps, 0.0, 0.0, 0.0, 0.0, 0.0);
        with_gradient(&mut cfg, shear, centre);
        let mut m = crate::test_support::model(&cfg).expect("model");
        m.evaluate_forces();
        let s = site_stress(&m, c);
        let r_xy = s[(0, 1)] / (2.0 * mu * eps);
        // Pure shear along the axes (u = ε(x, −y, 0)): (σ_xx − σ_yy)/2 = 2 μ_eff' ε.
        let mut cfg = cube(13, "inverse_distance", pv, "");
        let pure = Matrix3::from_diagonal(&Vector3::new(eps, -eps, 0.0));
        with_gradient(&mut cfg, pure, centre);
        let mut m = crate::test_support::model(&cfg).expect("model");
        m.evaluate_forces();
        let s2 = site_stress(&m, c);
        let r_axes = (s2[(0, 0)] - s2[(1, 1)]) / 2.0 / (2.0 * mu * eps);
        eprintln!("{pv}: μ_eff/μ xy shear {r_xy:.4}, axis-aligned pure shear {r_axes:.4}");
        // README: 1.086 / 1.060 for xy shear, 0.871 / 0.910 "along the cube diagonal"
        // (the axis-aligned pure shear x − y, whose principal axes are the face diagonals).
        assert!(
            (r_xy - shear_anchor).abs() < 1e-3,
            "{pv}: {r_xy} vs {shear_anchor}"
        );
        assert!(
            (r_axes - axes_anchor).abs() < 1e-3,
            "{pv}: {r_axes} vs {axes_anchor}"
        );
        // Isotropic mean of the lattice: within 15 % of μ either way.
        assert!((0.85..1.15).contains(&r_xy) && (0.85..1.15).contains(&r_axes));
    }
}

fn square(n: usize, plane: &str) -> SolidConfig {
    let a = 1.0e-3;
    let l = n as f64 * a;
    SolidConfig::from_toml_str(&format!(
        r#"[lattice]
x = [0.0, {l:e}]
y = [0.0, {l:e}]
spacing = {a:e}
[material]
density = 2500.0
bulk_modulus = 1.0e10
shear_modulus = 6.0e9
critical_stretch = inf
[model]
plane = "{plane}"
horizon = {d:e}
influence = "one"
correction = "none"
"#,
        d = 3.015 * a
    ))
    .expect("square config")
}

#[test]
fn plane_strain_and_stress_uniaxial_states_match_e_nu() {
    // E = 15 GPa, ν = 0.25 from K = 10 GPa, μ = 6 GPa. Stress = force-state moment at the
    // centre site. The square lattice (ω = 1, δ = 3.015a) has μ_eff/μ = 88/85 for the
    // axis-aligned pure shear that a uniaxial state contains, so σ is checked exactly
    // (1e-6) against the plane formulas with that μ_eff, and within 2 % of E, ν continuum.
    let (k, mu) = (1.0e10, 6.0e9);
    let e_mod = 9.0 * k * mu / (3.0 * k + mu);
    let nu = (3.0 * k - 2.0 * mu) / (2.0 * (3.0 * k + mu));
    let lambda = k - 2.0 * mu / 3.0;
    let mu_a = 88.0 / 85.0 * mu;
    let eps = 1.0e-6;
    let centre = [10.5e-3, 10.5e-3, 0.0];
    // Plane strain, uniaxial strain ε_xx = ε: σ_xx = (λ + 2μ)ε = E(1−ν)/((1+ν)(1−2ν)) ε.
    let mut cfg = square(21, "strain");
    let uniaxial = Matrix3::from_diagonal(&Vector3::new(eps, 0.0, 0.0));
    with_gradient(&mut cfg, uniaxial, centre);
    let mut m = crate::test_support::model(&cfg).expect("model");
    m.evaluate_forces();
    let c = nearest(&m, &centre);
    let s = site_stress(&m, c);
    let kp = lambda + mu;
    assert!(
        (s[(0, 0)] - (kp + mu_a) * eps).abs() < 1e-6 * s[(0, 0)],
        "{s:?}"
    );
    assert!(
        (s[(1, 1)] - (kp - mu_a) * eps).abs() < 1e-6 * s[(0, 0)],
        "{s:?}"
    );
    let cont = e_mod * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu)) * eps;
    assert!(
        (s[(0, 0)] / cont - 1.0).abs() < 0.02,
        "{} vs {cont}",
        s[(0, 0)]
    );
    assert!((s[(1, 1)] / (lambda * eps) - 1.0).abs() < 0.05);
    // Plane stress, uniaxial stress: u = ε(x, −ν y): σ_xx = Eε, σ_yy = 0.
    let mut cfg = square(21, "stress");
    let uniaxial_stress = Matrix3::from_diagonal(&Vector3::new(eps, -nu * eps, 0.0));
    with_gradient(&mut cfg, uniaxial_stress, centre);
    let mut m = crate::test_support::model(&cfg).expect("model");
    m.evaluate_forces();
    let s = site_stress(&m, c);
    let half = 0.5 * e_mod * eps;
    assert!(
        (s[(0, 0)] - half * (1.0 + 88.0 / 85.0)).abs() < 1e-6 * s[(0, 0)],
        "{s:?}"
    );
    assert!((s[(0, 0)] / (e_mod * eps) - 1.0).abs() < 0.02, "{s:?}");
    assert!(s[(1, 1)].abs() < 0.02 * e_mod * eps, "{s:?}");
}

#[test]
fn pressure_pulse_travels_at_p_wave_speed() {
    // 3D bar 160a × 8a × 8a, every particle on y and z rollers (uniaxial strain, so the
    // P-wave modulus M = K + 4μ/3 applies), ω = 1/r, LAMMPS β. A Gaussian displacement
    // pulse u_x = A exp(−((x − x0)/w)²) at rest splits in two; the peak of the
    // cross-section-mean u_x passes a station 60a downstream at t = 60a / c.
    let (n, w) = (160usize, 14usize);
    let a = 1.0e-3;
    let (lx, lw) = (n as f64 * a, w as f64 * a);
    let cfg = SolidConfig::from_toml_str(&format!(
        r#"[lattice]
x = [0.0, {lx:e}]
y = [0.0, {lw:e}]
z = [0.0, {lw:e}]
spacing = {a:e}
[material]
density = 2200.0
bulk_modulus = 12.0e9
shear_modulus = 9.0e9
critical_stretch = inf
[model]
horizon = {d:e}
influence = "inverse_distance"
partial_volume = "lammps"
[[boundary]]
name = "ry"
region = {{ x = [0.0, {lx:e}], y = [0.0, {lw:e}] }}
kind = "roller"
component = "y"
[[boundary]]
name = "rz"
region = {{ x = [0.0, {lx:e}], y = [0.0, {lw:e}] }}
kind = "roller"
component = "z"
"#,
        d = 3.015 * a
    ))
    .expect("bar");
    let mut m = crate::test_support::model(&cfg).expect("model");
    let np = m.num_particles();
    let (x0, x1, width, amp) = (40.5 * a, 100.5 * a, 6.0 * a, 1.0e-7);
    let mut u = vec![0.0; 3 * np];
    for i in 0..np {
        let x = m.positions()[3 * i];
        u[3 * i] = amp * (-((x - x0) / width).powi(2)).exp();
    }
    m.set_displacement(&u).expect("u");
    let station: Vec<usize> = (0..np)
        .filter(|&i| (m.positions()[3 * i] - x1).abs() < 0.5 * a)
        .collect();
    assert_eq!(station.len(), w * w);
    let dt = m.stable_time_step();
    let c_p = ((12.0e9 + 4.0 / 3.0 * 9.0e9) / 2200.0f64).sqrt();
    let t_expected = (x1 - x0) / c_p;
    let steps = (1.6 * t_expected / dt) as usize;
    let mut signal = Vec::with_capacity(steps);
    for k in 0..steps {
        m.advance(k as f64 * dt, (k + 1) as f64 * dt)
            .expect("advance");
        let s: f64 = station.iter().map(|&i| m.displacement()[3 * i]).sum();
        signal.push(s / station.len() as f64);
    }
    let (kmax, _) = signal
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("samples");
    assert!(kmax > 0 && kmax + 1 < steps, "peak at the window edge");
    // Parabolic interpolation of the peak time (sample k is at t = (k + 1) dt).
    let (ym, y0, yp) = (signal[kmax - 1], signal[kmax], signal[kmax + 1]);
    let frac = 0.5 * (ym - yp) / (ym - 2.0 * y0 + yp);
    let t_peak = (kmax as f64 + 1.0 + frac) * dt;
    let c = (x1 - x0) / t_peak;
    // The cubic lattice's modulus for uniaxial strain along an axis: K + 4/3 μ·0.910
    // (axis-aligned pure shear ratio with β, see bulk_stress_3d_matches_continuum).
    let c_lattice = ((12.0e9 + 4.0 / 3.0 * 9.0e9 * 0.910) / 2200.0f64).sqrt();
    eprintln!("pulse: c = {c:.1} m/s, continuum {c_p:.1}, cubic-lattice {c_lattice:.1}, peak amplitude {:.3e}", y0);
    // LPS surface stiffening under axial strain makes a narrow bar faster (8a × 8a:
    // +3.9 %); at 14a × 14a the measured c is within 0.5 % of c_P (+2.6 % over the
    // infinite cubic lattice value): assert 3 %.
    assert!((c / c_p - 1.0).abs() < 0.03, "c = {c}, c_P = {c_p}");
    assert!(y0 > 0.3 * amp, "the pulse must arrive: peak {y0}");
}

fn plate_run() -> (Vec<u64>, u64) {
    let cfg = SolidConfig::from_toml_str(&lammps_plate(16, 6)).expect("plate");
    let mut m = crate::test_support::model(&cfg).expect("model");
    m.advance(0.0, 150.0 * 5.0e-8).expect("advance");
    let mut bits: Vec<u64> = m.displacement().iter().map(|x| x.to_bits()).collect();
    bits.extend(m.velocity().iter().map(|x| x.to_bits()));
    bits.extend(m.damage().iter().map(|x| x.to_bits()));
    (bits, m.broken_bonds())
}

#[test]
fn bit_identical_for_one_and_two_threads_3d() {
    let a = on_threads(1, plate_run);
    let b = on_threads(2, plate_run);
    assert!(a.1 > 100, "the run should break bonds: {}", a.1);
    assert!(a == b, "results differ between 1 and 2 threads");
}

#[test]
fn plane_cut_body_gives_two_fragments_of_the_right_masses() {
    // 3D bar 10a × 4a × 4a; block `right` (x > 6a, density 3000) has no bonds to the rest
    // (`interface = "none"`): the plane x = 6a cuts the body.
    let a = 1.0e-3;
    let mut cfg = cube(4, "one", "none", "interface = \"none\"\n[[qoi]]\nkind = \"fragments\"\n[[qoi]]\nkind = \"crack_length\"\nfrom = [0.0, 0.0, 0.0]");
    cfg.lattice.as_mut().expect("lattice").x = [0.0, 10.0 * a];
    let mut right = cfg.material.clone();
    right.density = 3000.0;
    cfg.block.push(crate::config::BlockConfig {
        name: "right".into(),
        region: Some(crate::config::RegionConfig {
            x: [6.0 * a, 10.0 * a],
            y: [0.0, 4.0 * a],
            z: None,
            r: None,
        }),
        mesh_region: None,
        material: right,
    });
    let m = crate::test_support::model(&cfg).expect("model");
    let fr = m.fragments();
    assert_eq!(fr.len(), 2, "{fr:?}");
    let v = a * a * a;
    let (m_left, m_right) = (6.0 * 16.0 * v * 2200.0, 4.0 * 16.0 * v * 3000.0);
    assert!((fr[0].mass - m_left).abs() < 1e-12 * m_left, "{fr:?}");
    assert!((fr[1].mass - m_right).abs() < 1e-12 * m_right, "{fr:?}");
    assert_eq!((fr[0].particles, fr[1].particles), (96, 64));
    let q = m.qois();
    let get = |n: &str| q.iter().find(|q| q.name == n).expect(n).value;
    assert_eq!(get("fragment_count"), 2.0);
    assert_eq!(get("largest_fragment_mass"), fr[0].mass);
    assert_eq!(get("crack_length"), 0.0);
    // With the default interface the body is one fragment.
    cfg.model.interface = crate::config::Interface::Weaker;
    assert_eq!(
        crate::test_support::model(&cfg)
            .expect("model")
            .fragments()
            .len(),
        1
    );
}

#[test]
fn kl_critical_stretch_stays_in_bounds_and_is_seeded() {
    let extra = "";
    let mut cfg = cube(8, "one", "none", extra);
    cfg.material.critical_stretch = None;
    cfg.material.random_critical_stretch = Some(crate::config::RandomStretchConfig {
        covariance: crate::config::Covariance::Exponential,
        correlation_length: 2.0e-3,
        min: 0.02,
        max: 0.08,
        seed: 7,
        captured_variance: 0.95,
        coarse: vec![6, 6, 6],
    });
    cfg.validate().expect("valid");
    let m = crate::test_support::model(&cfg).expect("model");
    let sc = m.critical_stretch();
    assert!(sc
        .iter()
        .all(|&s| s as f64 >= 0.02 - 1e-9 && s as f64 <= 0.08 + 1e-9));
    let (lo, hi) = sc
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &s| (a.min(s), b.max(s)));
    assert!(hi - lo > 0.01, "the field must vary: [{lo}, {hi}]");
    // The summary's derived values: the retained KL eigenvalues (descending, summing to
    // the captured fraction of the block volume), their number, the captured variance
    // (at least the requested 0.95) and the sampled range.
    let derived = |m: &SolidModel, name: &str| -> Vec<f64> {
        m.derived()
            .iter()
            .find(|d| d.name == name)
            .unwrap_or_else(|| panic!("no derived `{name}` in {:?}", m.derived()))
            .values
            .clone()
    };
    let lambda = derived(&m, "kl_eigenvalues");
    assert!(lambda.windows(2).all(|w| w[0] >= w[1]), "{lambda:?}");
    assert_eq!(derived(&m, "kl_terms"), vec![lambda.len() as f64]);
    let captured = derived(&m, "kl_captured_variance")[0];
    assert!((0.95..=1.0).contains(&captured), "{captured}");
    // tr A is the volume of the coarse grid: the bounding box of the particle centres.
    let side = |k: usize| {
        let x = m.positions().iter().skip(k).step_by(3);
        x.clone().copied().fold(f64::MIN, f64::max) - x.copied().fold(f64::MAX, f64::min)
    };
    let volume = side(0) * side(1) * side(2);
    let sum: f64 = lambda.iter().sum();
    assert!(
        (sum / captured / volume - 1.0).abs() < 1e-9,
        "Σλ / captured = {} vs the grid volume {volume}",
        sum / captured
    );
    assert!((derived(&m, "critical_stretch_min")[0] - lo as f64).abs() < 1e-7);
    assert!((derived(&m, "critical_stretch_max")[0] - hi as f64).abs() < 1e-7);
    let again = crate::test_support::model(&cfg).expect("model");
    assert_eq!(again.critical_stretch(), sc);
    let mut other = cfg.clone();
    other
        .material
        .random_critical_stretch
        .as_mut()
        .expect("random")
        .seed = 8;
    assert_ne!(
        crate::test_support::model(&other)
            .expect("model")
            .critical_stretch(),
        sc
    );
    // Fracture energy: a constant s_c from fracture::critical_stretch_from_energy.
    let mut fe = cfg.clone();
    fe.material.random_critical_stretch = None;
    fe.material.fracture_energy = Some(100.0);
    let m = crate::test_support::model(&fe).expect("model");
    let s0 =
        crate::fracture::critical_stretch_from_energy(3, false, 100.0, 12.0e9, 9.0e9, 3.015e-3);
    assert!(m.critical_stretch().iter().all(|&s| s == s0 as f32));
    let reported = derived(&m, "critical_stretch");
    assert!(
        reported.len() == 1 && (reported[0] / s0 - 1.0).abs() < 1e-12,
        "{reported:?} vs {s0}"
    );
    assert_eq!(m.derived().len(), 1);
}

#[test]
fn adr_load_step_reaches_uniform_strain() {
    // Bar 16a × 4a × 4a: x < 2a held at 0, x > 14a pulled to u_x = 1e-7 m in one
    // quasi-static load step; the middle third then carries the uniform strain.
    let a = 1.0e-3;
    let extra = format!(
        "[integrator]\nkind = \"adr\"\ntolerance = 1.0e-7\n\
         [[boundary]]\nname = \"left\"\nregion = {{ x = [0.0, {l:e}], y = [0.0, 4.0e-3] }}\nkind = \"fixed\"\n\
         [[boundary]]\nname = \"right\"\nregion = {{ x = [{r:e}, 16.0e-3], y = [0.0, 4.0e-3] }}\nkind = \"displacement\"\ncomponent = \"x\"\nrate = 1.0e-7\n",
        l = 2.0 * a,
        r = 14.0 * a
    );
    let mut cfg = cube(4, "inverse_distance", "lammps", &extra);
    cfg.lattice.as_mut().expect("lattice").x = [0.0, 16.0 * a];
    let mut m = crate::test_support::model(&cfg).expect("model");
    let s = m.advance(0.0, 1.0).expect("adr");
    assert!(s.iterations > 10, "{s:?}");
    assert_eq!(s.substeps, 1);
    // Mean u_x per x-layer; the slope in the middle equals the imposed mean strain to a
    // few % (the PD surface layers stiffen the ends).
    let layer = |ix: usize| -> f64 {
        let x = (ix as f64 + 0.5) * a;
        let ids: Vec<usize> = (0..m.num_particles())
            .filter(|&i| (m.positions()[3 * i] - x).abs() < 0.1 * a)
            .collect();
        ids.iter().map(|&i| m.displacement()[3 * i]).sum::<f64>() / ids.len() as f64
    };
    let slope = (layer(10) - layer(5)) / (5.0 * a);
    let mean = 1.0e-7 / (14.0 * a - a);
    assert!((slope / mean - 1.0).abs() < 0.15, "slope {slope} vs {mean}");
    eprintln!("adr: {s:?}, slope/mean {}", slope / mean);
    // Equilibrium: the interior force density is small against the bond force scale.
    // (Grip particles carry the reactions; look at the free ones.)
    let fmax = (0..m.num_particles())
        .filter(|&i| (3.0 * a..13.0 * a).contains(&m.positions()[3 * i]))
        .flat_map(|i| m.force_density()[3 * i..3 * i + 3].to_vec())
        .fold(0.0f64, |acc, f| acc.max(f.abs()));
    let scale = 12.0e9 * mean / a;
    assert!(fmax < 1e-3 * scale, "{fmax} vs {scale}");
}
