//! The Gaussian influence function ω(r) = exp(−r²/δ²): weighted volume, exact dilatation
//! and interior equilibrium, lattice-sum stresses, forces against the reference kernels.

use super::*;
use crate::lps::{self, LpsParams, Reference};
use nalgebra::{Matrix3, Vector3};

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

/// Gaussian influence ω(r) = exp(−r²/δ²), written out here (not through the config).
fn gauss(r: f64) -> f64 {
    (-(r * r) / (DELTA * DELTA)).exp()
}

/// Σ g(ξ) over the simple cubic lattice offsets ξ = a(p, q, r) with 0 < |ξ| ≤ δ: the
/// family of an interior site, computed independently of the model.
fn lattice_sum(g: impl Fn(Vector3<f64>, f64) -> f64) -> f64 {
    let n = (DELTA / A).ceil() as i32;
    let mut s = 0.0;
    for p in -n..=n {
        for q in -n..=n {
            for r in -n..=n {
                if (p, q, r) == (0, 0, 0) {
                    continue;
                }
                let xi = Vector3::new(p as f64, q as f64, r as f64) * A;
                let len = xi.norm();
                if len <= DELTA * (1.0 + 1e-10) {
                    s += g(xi, len);
                }
            }
        }
    }
    s
}

/// The vector of particle `i` in the flat field `v` (`d` values per particle), zero
/// beyond `d`.
fn at(v: &[f64], d: usize, i: usize) -> Vector3<f64> {
    Vector3::from_fn(|k, _| if k < d { v[i * d + k] } else { 0.0 })
}

/// Bond geometry of i → j for the current displacement: ξ, Y, |Y| and the extension e
/// = |Y| − |ξ| (the kernels' ξ·η form); in 2D the third components are zero.
fn bond_state(m: &SolidModel, i: usize, j: usize) -> (Vector3<f64>, Vector3<f64>, f64, f64) {
    let d = m.dim();
    let (x, u) = (m.positions(), m.displacement());
    let xi = at(x, d, j) - at(x, d, i);
    let eta = at(u, d, j) - at(u, d, i);
    let y = xi + eta;
    let (ylen, r) = (y.norm(), xi.norm());
    let num = 2.0 * xi.dot(&eta) + eta.norm_squared();
    (xi, y, ylen, num / (ylen + r))
}

/// Site stress σ = Σ_j V_j t_ij (Y/|Y|) ⊗ ξ with the Gaussian t_ij = ω(r0)(A_i r0 + B_i e)
/// (the force-state moment of i's own bonds) from the last force pass; in 2D the third
/// row and column are zero.
fn gaussian_site_stress(m: &SolidModel, i: usize) -> Matrix3<f64> {
    let [ai, bi] = m.coefficients()[i];
    let mut s = Matrix3::zeros();
    for b in m.bonds().family(i) {
        if !b.intact {
            continue;
        }
        let (xi, y, ylen, e) = bond_state(m, i, b.j);
        let t = gauss(b.r0) * (ai * b.r0 + bi * e) * m.volumes()[b.j];
        s += (y * t / ylen) * xi.transpose();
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
    #[rustfmt::skip]
    let h = Matrix3::new(
        3e-7, 1e-7, -2e-7,
        0.5e-7, -1e-7, 0.7e-7,
        -1e-7, 2e-7, 4e-7,
    );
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
    let tr = h.trace();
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
    let stress = |h: Matrix3<f64>| {
        let mut cfg = cube(13, "gaussian", "");
        with_gradient(&mut cfg, &h, &centre);
        let mut m = crate::test_support::model(&cfg).expect("model");
        m.evaluate_forces();
        let c = nearest(&m, &centre);
        gaussian_site_stress(&m, c)
    };
    let s = stress(Matrix3::from_diagonal_element(eps));
    let p = 3.0 * K3 * eps;
    let worst = (s - Matrix3::from_diagonal_element(p)).amax() / p;
    eprintln!("gaussian: isotropic σ vs 3Kε I, worst relative {worst:.2e}");
    assert!(worst < 1e-6, "{s:?}");

    let m_sum = lattice_sum(|_, r| gauss(r) * r * r);
    let r_xy_lattice =
        15.0 * lattice_sum(|x, r| gauss(r) * x[0] * x[0] * x[1] * x[1] / (r * r)) / m_sum;
    let r_axes_lattice =
        3.75 * lattice_sum(|x, r| gauss(r) * (x[0] * x[0] - x[1] * x[1]).powi(2) / (r * r)) / m_sum;
    // u = ε(y, x, 0) and u = ε(x, −y, 0).
    let shear = Matrix3::new(0.0, eps, 0.0, eps, 0.0, 0.0, 0.0, 0.0, 0.0);
    let s = stress(shear);
    let r_xy = s[(0, 1)] / (2.0 * MU3 * eps);
    let s = stress(Matrix3::from_diagonal(&Vector3::new(eps, -eps, 0.0)));
    let r_axes = (s[(0, 0)] - s[(1, 1)]) / (4.0 * MU3 * eps);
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
