//! Linear peridynamic solid (LPS) kernels: free functions on flat slices and CSR bonds.
//!
//! Notation (d = dimension, 2 here, 3 later): ξ = X_j − X_i, η = u_j − u_i, Y = ξ + η,
//! e = |Y| − |ξ| evaluated as (2ξ·η + η·η)/(|Y| + |ξ|) (no cancellation at small strain),
//! w = ω(|ξ|)·V_j the per-bond weight (see [`bond_weights`]).
//!
//! * weighted volume  m_i = Σ_all w |ξ|²      (initial family, not updated when bonds break,
//!   as LAMMPS peri/lps does; so θ of a damaged site under-counts, which softens it)
//! * dilatation       θ_i = (d/m_i) Σ_intact w |ξ| e
//! * deviatoric ext.  e_d = e − θ_i |ξ| / d
//! * force state      t_ij = ω [ (d/m_i)(κ θ_i − α p_i) |ξ| + (c_d μ/m_i) e_d ],  c_2 = 8, c_3 = 15
//! * force density    f_i = Σ_intact (t_ij + t_ji) V_j Y/|Y|
//!
//! with κ = κ' (2D, [`kappa_prime`]) or K (3D). Tension is positive: t > 0 pulls i toward j,
//! and a positive pore pressure pushes particles apart. Writing t_ij = ω (A_i |ξ| + B_i e)
//! with A_i = (d/m_i)(κθ_i − αp_i) − (c_d μ/m_i) θ_i/d and B_i = c_d μ/m_i
//! ([`force_coefficients`]), the pair term is w [(A_i + A_j)|ξ| + (B_i + B_j) e] Y/|Y|.
//!
//! These reference kernels are plain LPS; the model's position-aware correction (the
//! default) lives in [`crate::correction`] and [`crate::kernel`].
//!
//! Every kernel gathers: particle i computes only its own outputs, reading its neighbours'
//! (θ_j, A_j, B_j), with a fixed summation order (CSR order). Results are therefore
//! bit-identical for any rayon thread count. Sites with m_i = 0 (no family) get θ = 0 and
//! zero coefficients.

use crate::config::{Influence, Plane};
use crate::damage::par_for_each_family;
use crate::neighbors::Bonds;
use rayon::prelude::*;

/// Particles per rayon task at least (the per-particle work is a few dozen bonds).
pub(crate) const MIN_PARTICLES_PER_TASK: usize = 256;

/// Material constants entering the LPS force state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LpsParams {
    /// Spatial dimension d (2 or 3).
    pub dim: usize,
    /// Volumetric modulus κ of the d-dimensional model, Pa: κ' in 2D, K in 3D.
    pub kappa: f64,
    /// Shear modulus μ, Pa.
    pub mu: f64,
    /// Pore-pressure coefficient of the d-dimensional model: α in 3D and plane strain,
    /// α·6μ/(3K + 4μ) in plane stress (see [`biot_in_plane`]).
    pub alpha: f64,
}

/// 2D volumetric modulus κ': K + μ/3 (plane strain), 9Kμ/(3K + 4μ) (plane stress), Pa.
pub fn kappa_prime(plane: Plane, bulk: f64, shear: f64) -> f64 {
    match plane {
        Plane::Strain => bulk + shear / 3.0,
        Plane::Stress => 9.0 * bulk * shear / (3.0 * bulk + 4.0 * shear),
    }
}

/// In-plane Biot coefficient of the 2D model: the coefficient α' of the mean in-plane
/// total stress σ_m = κ'θ − α'p.
///
/// Plane strain (ε_zz = 0): α' = α. Plane stress (σ_zz = 0, so the pore pressure also
/// swells the plate through its thickness, ε_zz = (αp − λθ)/(λ + 2μ)): α' = α·2μ/(λ + 2μ)
/// = α·6μ/(3K + 4μ) = α(1 − 2ν)/(1 − ν). With it the free swelling θ = α'p/κ' equals the
/// 3D value 2αp/(3K) in both cases.
pub fn biot_in_plane(plane: Plane, bulk: f64, shear: f64, alpha: f64) -> f64 {
    match plane {
        Plane::Strain => alpha,
        Plane::Stress => alpha * 6.0 * shear / (3.0 * bulk + 4.0 * shear),
    }
}

impl LpsParams {
    /// 2D parameters from the 3D constants (K, μ in Pa, Biot α).
    pub fn plane(plane: Plane, bulk: f64, shear: f64, alpha: f64) -> Self {
        LpsParams {
            dim: 2,
            kappa: kappa_prime(plane, bulk, shear),
            mu: shear,
            alpha: biot_in_plane(plane, bulk, shear, alpha),
        }
    }

    /// Deviatoric factor c_d of the force state: 8 in 2D, 15 in 3D.
    pub fn deviatoric_factor(&self) -> f64 {
        if self.dim == 2 {
            8.0
        } else {
            15.0
        }
    }
}

/// Reference configuration shared by all kernels.
#[derive(Debug, Clone, Copy)]
pub struct Reference<'a> {
    /// Spatial dimension (2 or 3).
    pub dim: usize,
    /// Reference positions, `dim` per particle, m.
    pub positions: &'a [f64],
    /// Families.
    pub bonds: &'a Bonds,
    /// Per-bond weight w = ω(|ξ|)·V_j ([`bond_weights`]).
    pub weight: &'a [f64],
}

/// Per-bond weights w_b = ω(|ξ_b|)·V_j (reference kernels) for horizon δ (the Gaussian's
/// length scale).
pub fn bond_weights(
    bonds: &Bonds,
    volumes: &[f64],
    influence: Influence,
    horizon: f64,
) -> Vec<f64> {
    bonds
        .neighbor
        .par_iter()
        .zip(bonds.length.par_iter())
        .map(|(&j, &r0)| influence.eval(r0, horizon) * volumes[j as usize])
        .collect()
}

/// Weighted volume m_i = Σ_all w |ξ|² over the whole (initial) family, m^(d+2)·ω.
pub fn weighted_volume(bonds: &Bonds, weight: &[f64], m_out: &mut [f64]) {
    m_out
        .par_iter_mut()
        .with_min_len(MIN_PARTICLES_PER_TASK)
        .enumerate()
        .for_each(|(i, m)| {
            *m = bonds
                .range(i)
                .map(|b| weight[b] * bonds.length[b] * bonds.length[b])
                .sum();
        });
}

/// Deformed bond vector Y, its length and the extension e of bond i→j (reference length
/// `r0`). Bitwise antisymmetric: the twin j→i gives −Y and the identical |Y| and e.
#[inline(always)]
pub(crate) fn kinematics<const D: usize>(
    x: &[f64],
    u: &[f64],
    i: usize,
    j: usize,
    r0: f64,
) -> ([f64; D], f64, f64) {
    let mut y = [0.0; D];
    let mut xe = 0.0;
    let mut ee = 0.0;
    let mut yy = 0.0;
    for k in 0..D {
        let xi = x[j * D + k] - x[i * D + k];
        let eta = u[j * D + k] - u[i * D + k];
        y[k] = xi + eta;
        xe += xi * eta;
        ee += eta * eta;
        yy += y[k] * y[k];
    }
    let ylen = yy.sqrt();
    let e = (2.0 * xe + ee) / (ylen + r0);
    (y, ylen, e)
}

macro_rules! dispatch {
    ($dim:expr, $f:ident ( $($arg:expr),* )) => {
        match $dim {
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            d => panic!("unsupported dimension {d}"),
        }
    };
}
pub(crate) use dispatch;

/// Dilatation θ_i = (d/m_i) Σ_intact w |ξ| e for every particle (dimensionless).
pub fn dilatation(r: &Reference, intact: &[bool], u: &[f64], m: &[f64], theta_out: &mut [f64]) {
    dispatch!(r.dim, dilatation_d(r, intact, u, m, theta_out))
}

fn dilatation_d<const D: usize>(
    r: &Reference,
    intact: &[bool],
    u: &[f64],
    m: &[f64],
    theta_out: &mut [f64],
) {
    let (x, bonds, w) = (r.positions, r.bonds, r.weight);
    theta_out
        .par_iter_mut()
        .with_min_len(MIN_PARTICLES_PER_TASK)
        .enumerate()
        .for_each(|(i, th)| {
            if m[i] <= 0.0 {
                *th = 0.0;
                return;
            }
            let mut s = 0.0;
            for b in bonds.range(i) {
                if intact[b] {
                    let j = bonds.neighbor[b] as usize;
                    let r0 = bonds.length[b];
                    let (_, _, e) = kinematics::<D>(x, u, i, j, r0);
                    s += w[b] * r0 * e;
                }
            }
            *th = D as f64 * s / m[i];
        });
}

/// Per-particle force-state coefficients: t_ij = ω (A_i |ξ| + B_i e) with
/// A_i = (d/m_i)(κθ_i − αp_i) − (c_d μ/m_i)θ_i/d, B_i = c_d μ/m_i.
pub fn force_coefficients(
    params: &LpsParams,
    m: &[f64],
    theta: &[f64],
    pressure: &[f64],
    a_out: &mut [f64],
    b_out: &mut [f64],
) {
    let d = params.dim as f64;
    let cd = params.deviatoric_factor();
    a_out
        .par_iter_mut()
        .zip(b_out.par_iter_mut())
        .with_min_len(MIN_PARTICLES_PER_TASK)
        .enumerate()
        .for_each(|(i, (a, b))| {
            if m[i] <= 0.0 {
                *a = 0.0;
                *b = 0.0;
                return;
            }
            let th = theta[i];
            let psi = params.kappa * th - params.alpha * pressure[i];
            *a = (d * psi - cd * params.mu * th / d) / m[i];
            *b = cd * params.mu / m[i];
        });
}

/// Force density f_i = Σ_intact w [(A_i + A_j)|ξ| + (B_i + B_j) e] Y/|Y|, N/m^3
/// (N/m^3 per unit thickness in 2D). A bond whose deformed length is 0 contributes nothing.
pub fn force_density(
    r: &Reference,
    intact: &[bool],
    u: &[f64],
    a: &[f64],
    b: &[f64],
    f_out: &mut [f64],
) {
    dispatch!(r.dim, force_density_d(r, intact, u, a, b, f_out))
}

fn force_density_d<const D: usize>(
    r: &Reference,
    intact: &[bool],
    u: &[f64],
    a: &[f64],
    bc: &[f64],
    f_out: &mut [f64],
) {
    let (x, bonds, w) = (r.positions, r.bonds, r.weight);
    f_out
        .par_chunks_mut(D)
        .with_min_len(MIN_PARTICLES_PER_TASK)
        .enumerate()
        .for_each(|(i, fi)| {
            let mut acc = [0.0; D];
            let (ai, bi) = (a[i], bc[i]);
            for bd in bonds.range(i) {
                if intact[bd] {
                    let j = bonds.neighbor[bd] as usize;
                    let r0 = bonds.length[bd];
                    let (y, ylen, e) = kinematics::<D>(x, u, i, j, r0);
                    if ylen > 0.0 {
                        let t = w[bd] * ((ai + a[j]) * r0 + (bi + bc[j]) * e) / ylen;
                        for k in 0..D {
                            acc[k] += t * y[k];
                        }
                    }
                }
            }
            fi.copy_from_slice(&acc);
        });
}

/// [`force_density`] fused with [`crate::damage::break_bonds`] (the pass the model uses):
/// each intact bond adds its force, then breaks if the stretch of this same state exceeds
/// `critical_stretch` (so it still carried force in the step that broke it, as in LAMMPS).
/// Returns the number of directed bonds newly broken. Same results as the two kernels
/// called in sequence, one pass over the bonds fewer.
#[allow(clippy::too_many_arguments)]
pub fn force_density_and_break(
    r: &Reference,
    intact: &mut [bool],
    u: &[f64],
    a: &[f64],
    b: &[f64],
    critical_stretch: f64,
    f_out: &mut [f64],
) -> u64 {
    dispatch!(
        r.dim,
        force_density_and_break_d(r, intact, u, a, b, critical_stretch, f_out)
    )
}

fn force_density_and_break_d<const D: usize>(
    r: &Reference,
    intact: &mut [bool],
    u: &[f64],
    a: &[f64],
    bc: &[f64],
    sc: f64,
    f_out: &mut [f64],
) -> u64 {
    let (x, bonds, w) = (r.positions, r.bonds, r.weight);
    let n = bonds.num_particles();
    if n == 0 {
        return 0;
    }
    par_for_each_family(
        &bonds.offsets,
        0,
        n,
        f_out,
        D,
        intact,
        &|i, fi, fam: &mut [bool]| {
            let start = bonds.offsets[i];
            let mut acc = [0.0; D];
            let (ai, bi) = (a[i], bc[i]);
            let mut broke = 0;
            for (k, ok) in fam.iter_mut().enumerate() {
                if *ok {
                    let bd = start + k;
                    let j = bonds.neighbor[bd] as usize;
                    let r0 = bonds.length[bd];
                    let (y, ylen, e) = kinematics::<D>(x, u, i, j, r0);
                    if ylen > 0.0 {
                        let t = w[bd] * ((ai + a[j]) * r0 + (bi + bc[j]) * e) / ylen;
                        for c in 0..D {
                            acc[c] += t * y[c];
                        }
                    }
                    let stretch = e / r0;
                    if stretch > sc || stretch.is_nan() {
                        *ok = false;
                        broke += 1;
                    }
                }
            }
            fi.copy_from_slice(&acc);
            broke
        },
    )
}

/// LPS strain-energy density W_i = κθ_i²/2 + (c_d μ/(2 m_i)) Σ_intact w e_d², J/m^3
/// (θ as given, normally from [`dilatation`] of the same state). The pore-pressure work
/// −αpθ is not included: this is the stored elastic energy. For an intact family it is the
/// potential of the force state above (∂W/∂e = t/V_j).
pub fn strain_energy_density(
    r: &Reference,
    params: &LpsParams,
    intact: &[bool],
    u: &[f64],
    m: &[f64],
    theta: &[f64],
    w_out: &mut [f64],
) {
    dispatch!(
        r.dim,
        strain_energy_density_d(r, params, intact, u, m, theta, w_out)
    )
}

fn strain_energy_density_d<const D: usize>(
    r: &Reference,
    params: &LpsParams,
    intact: &[bool],
    u: &[f64],
    m: &[f64],
    theta: &[f64],
    w_out: &mut [f64],
) {
    let (x, bonds, w) = (r.positions, r.bonds, r.weight);
    let half_cd_mu = 0.5 * params.deviatoric_factor() * params.mu;
    w_out
        .par_iter_mut()
        .with_min_len(MIN_PARTICLES_PER_TASK)
        .enumerate()
        .for_each(|(i, wi)| {
            if m[i] <= 0.0 {
                *wi = 0.0;
                return;
            }
            let th = theta[i];
            let mut s = 0.0;
            for b in bonds.range(i) {
                if intact[b] {
                    let j = bonds.neighbor[b] as usize;
                    let r0 = bonds.length[b];
                    let (_, _, e) = kinematics::<D>(x, u, i, j, r0);
                    let ed = e - th * r0 / D as f64;
                    s += w[b] * ed * ed;
                }
            }
            *wi = 0.5 * params.kappa * th * th + half_cd_mu * s / m[i];
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbors::build_bonds;

    pub(crate) struct Setup {
        pub x: Vec<f64>,
        pub bonds: Bonds,
        pub w: Vec<f64>,
        pub m: Vec<f64>,
        pub intact: Vec<bool>,
        pub nx: usize,
        pub ny: usize,
        pub h: f64,
        pub delta: f64,
    }

    pub(crate) fn setup(nx: usize, ny: usize, influence: Influence) -> Setup {
        let h = 1.0e-3;
        let delta = 3.015 * h;
        let mut x = Vec::new();
        for iy in 0..ny {
            for ix in 0..nx {
                x.push((ix as f64 + 0.5) * h);
                x.push((iy as f64 + 0.5) * h);
            }
        }
        let bonds = build_bonds(2, &x, delta);
        let vol = vec![h * h; nx * ny];
        let w = bond_weights(&bonds, &vol, influence, delta);
        let mut m = vec![0.0; nx * ny];
        weighted_volume(&bonds, &w, &mut m);
        let intact = vec![true; bonds.num_directed()];
        Setup {
            x,
            bonds,
            w,
            m,
            intact,
            nx,
            ny,
            h,
            delta,
        }
    }

    impl Setup {
        fn reference(&self) -> Reference<'_> {
            Reference {
                dim: 2,
                positions: &self.x,
                bonds: &self.bonds,
                weight: &self.w,
            }
        }
        /// Distance from particle i to the lattice boundary.
        fn depth(&self, i: usize) -> f64 {
            let (px, py) = (self.x[2 * i], self.x[2 * i + 1]);
            let (lx, ly) = (self.nx as f64 * self.h, self.ny as f64 * self.h);
            px.min(lx - px).min(py).min(ly - py)
        }
        /// θ, f and the force scale Σ_j |t_ij + t_ji| V_j for a displacement field.
        fn evaluate(&self, p: &LpsParams, u: &[f64], pr: &[f64]) -> (Vec<f64>, Vec<f64>, f64) {
            let n = self.nx * self.ny;
            let r = self.reference();
            let mut th = vec![0.0; n];
            dilatation(&r, &self.intact, u, &self.m, &mut th);
            let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
            force_coefficients(p, &self.m, &th, pr, &mut a, &mut b);
            let mut f = vec![0.0; 2 * n];
            force_density(&r, &self.intact, u, &a, &b, &mut f);
            let mut scale: f64 = 0.0;
            for i in 0..n {
                let mut s = 0.0;
                for bd in self.bonds.range(i) {
                    let j = self.bonds.neighbor[bd] as usize;
                    let r0 = self.bonds.length[bd];
                    let (_, _, e) = kinematics::<2>(&self.x, u, i, j, r0);
                    s += (self.w[bd] * ((a[i] + a[j]) * r0 + (b[i] + b[j]) * e)).abs();
                }
                scale = scale.max(s);
            }
            (th, f, scale)
        }
    }

    const K: f64 = 1.0e10;
    const MU: f64 = 6.0e9;

    #[test]
    fn kappa_prime_values() {
        assert_eq!(kappa_prime(Plane::Strain, K, MU), 1.2e10);
        assert!((kappa_prime(Plane::Stress, K, MU) - 1.0e10).abs() < 1.0);
        // Plane stress with E, ν: κ' = E/(2(1 − ν)).
        let (e, nu) = (
            9.0 * K * MU / (3.0 * K + MU),
            (3.0 * K - 2.0 * MU) / (2.0 * (3.0 * K + MU)),
        );
        assert!((kappa_prime(Plane::Stress, K, MU) - e / (2.0 * (1.0 - nu))).abs() < 1.0);
        // Plane strain: κ' = λ + μ.
        let lambda = K - 2.0 * MU / 3.0;
        assert!((kappa_prime(Plane::Strain, K, MU) - (lambda + MU)).abs() < 1.0);
        // Free swelling equals the 3D value 2αp/(3K) in both idealisations (plane stress).
        let alpha = 0.8;
        let th = biot_in_plane(Plane::Stress, K, MU, alpha) / kappa_prime(Plane::Stress, K, MU);
        assert!((th - 2.0 * alpha / (3.0 * K)).abs() < 1e-12 * th);
        assert_eq!(biot_in_plane(Plane::Strain, K, MU, alpha), alpha);
        let p = LpsParams::plane(Plane::Stress, K, MU, alpha);
        assert_eq!((p.dim, p.deviatoric_factor()), (2, 8.0));
    }

    #[test]
    fn weighted_volume_interior_anchor() {
        // Interior site, δ = 3.015 h, V = h², ω = 1: m = Σ |ξ|² h² over 28 neighbours
        // = h^4 (4·1 + 4·2 + 4·4 + 8·5 + 4·8 + 4·9) = 136 h^4.
        let s = setup(11, 11, Influence::One);
        let c = 5 * 11 + 5;
        assert_eq!(s.bonds.range(c).len(), 28);
        let h4 = s.h.powi(4);
        assert!((s.m[c] / h4 - 136.0).abs() < 1e-9, "{}", s.m[c] / h4);
    }

    fn bulk_uniform(influence: Influence, plane: Plane) {
        let s = setup(20, 16, influence);
        let n = s.nx * s.ny;
        let p = LpsParams::plane(plane, K, MU, 0.8);
        let pr = vec![0.0; n];
        let eps = 1.0e-6;
        // (field, expected θ in the bulk, θ tolerance)
        type Field = fn(f64, f64, f64) -> (f64, f64);
        let cases: [(Field, f64, f64); 3] = [
            (|e, x, y| (e * x, e * y), 2.0 * eps, 1e-9 * eps), // isotropic stretch
            (|e, x, y| (e * x, -e * y), 0.0, 10.0 * eps * eps), // pure shear
            (|e, x, y| (e * y, e * x), 0.0, 10.0 * eps * eps), // pure shear at 45°
        ];
        for (ci, (field, theta_exp, tol)) in cases.iter().enumerate() {
            let mut u = vec![0.0; 2 * n];
            for i in 0..n {
                let (ux, uy) = field(eps, s.x[2 * i], s.x[2 * i + 1]);
                u[2 * i] = ux;
                u[2 * i + 1] = uy;
            }
            let (th, f, scale) = s.evaluate(&p, &u, &pr);
            assert!(scale > 0.0);
            let mut checked = (0, 0);
            for i in 0..n {
                // θ needs the family of i complete (depth > δ); f also needs the families of
                // i's neighbours complete (depth > 2δ).
                if s.depth(i) > s.delta {
                    assert!(
                        (th[i] - theta_exp).abs() <= *tol,
                        "case {ci} i {i}: θ = {}",
                        th[i]
                    );
                    checked.0 += 1;
                }
                if s.depth(i) > 2.0 * s.delta {
                    let fmag = f[2 * i].hypot(f[2 * i + 1]);
                    assert!(
                        fmag <= 1e-9 * scale,
                        "case {ci} i {i}: |f| = {fmag}, scale {scale}"
                    );
                    checked.1 += 1;
                }
            }
            assert!(checked.0 > 50 && checked.1 > 10, "{checked:?}");
            // The test can fail: near the free edge the force is not zero.
            let edge = f[0].hypot(f[1]);
            assert!(edge > 1e-3 * scale, "edge force {edge} vs scale {scale}");
        }
    }

    #[test]
    fn bulk_uniform_strain_zero_force_exact_dilatation() {
        bulk_uniform(Influence::One, Plane::Strain);
        bulk_uniform(Influence::InverseDistance, Plane::Stress);
    }

    #[test]
    fn isotropic_stretch_energy_matches_continuum() {
        // e_d = 0 for an isotropic stretch, so W = κ'θ²/2 = 2κ'ε² exactly in the bulk,
        // the continuum value (plane strain: 2(λ + μ)ε²).
        let s = setup(16, 16, Influence::One);
        let n = s.nx * s.ny;
        let p = LpsParams::plane(Plane::Strain, K, MU, 0.0);
        let eps = 1.0e-5;
        let u: Vec<f64> = s.x.iter().map(|x| eps * x).collect();
        let mut th = vec![0.0; n];
        dilatation(&s.reference(), &s.intact, &u, &s.m, &mut th);
        let mut w = vec![0.0; n];
        strain_energy_density(&s.reference(), &p, &s.intact, &u, &s.m, &th, &mut w);
        let c = 8 * 16 + 8;
        let exact = 2.0 * p.kappa * eps * eps;
        assert!((w[c] - exact).abs() < 1e-8 * exact, "{} vs {exact}", w[c]);
        // Pure shear: W ≈ 2με² (continuum); the square lattice is anisotropic, so only
        // roughly (the ratio depends on the shear orientation).
        let u: Vec<f64> =
            s.x.chunks(2)
                .flat_map(|x| [eps * x[0], -eps * x[1]])
                .collect();
        dilatation(&s.reference(), &s.intact, &u, &s.m, &mut th);
        strain_energy_density(&s.reference(), &p, &s.intact, &u, &s.m, &th, &mut w);
        let ratio = w[c] / (2.0 * MU * eps * eps);
        assert!((0.7..1.3).contains(&ratio), "shear energy ratio {ratio}");
    }

    /// Peridynamic stress of an interior site, σ_i = Σ_j t_ij (Y/|Y|) ⊗ ξ V_j (xx, yy, xy).
    fn site_stress(s: &Setup, p: &LpsParams, u: &[f64], pr: &[f64], i: usize) -> [f64; 3] {
        let n = s.nx * s.ny;
        let r = s.reference();
        let mut th = vec![0.0; n];
        dilatation(&r, &s.intact, u, &s.m, &mut th);
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        force_coefficients(p, &s.m, &th, pr, &mut a, &mut b);
        let mut sig = [0.0; 3];
        for bd in s.bonds.range(i) {
            let j = s.bonds.neighbor[bd] as usize;
            let r0 = s.bonds.length[bd];
            let (y, ylen, e) = kinematics::<2>(&s.x, u, i, j, r0);
            let t = s.w[bd] * (a[i] * r0 + b[i] * e) / ylen;
            let xi = [s.x[2 * j] - s.x[2 * i], s.x[2 * j + 1] - s.x[2 * i + 1]];
            sig[0] += t * y[0] * xi[0];
            sig[1] += t * y[1] * xi[1];
            sig[2] += t * y[0] * xi[1];
        }
        sig
    }

    #[test]
    fn bulk_stress_matches_continuum() {
        // Checks the moduli in the force state (zero-force tests cannot: any uniform
        // coefficient balances a uniform strain).
        let s = setup(16, 16, Influence::One);
        let n = s.nx * s.ny;
        let c = 8 * 16 + 8;
        let eps = 1.0e-6;
        for plane in [Plane::Strain, Plane::Stress] {
            let p = LpsParams::plane(plane, K, MU, 0.8);
            let zero = vec![0.0; n];
            // Isotropic stretch: σ_xx = σ_yy = κ'θ = 2κ'ε, σ_xy = 0.
            let u: Vec<f64> = s.x.iter().map(|x| eps * x).collect();
            let sig = site_stress(&s, &p, &u, &zero, c);
            let exact = 2.0 * p.kappa * eps;
            assert!(
                (sig[0] - exact).abs() < 1e-6 * exact && (sig[1] - exact).abs() < 1e-6 * exact,
                "{sig:?}"
            );
            assert!(sig[2].abs() < 1e-6 * exact);
            // Pore pressure alone: σ = −α' p I.
            let sig = site_stress(&s, &p, &vec![0.0; 2 * n], &vec![1.0e6; n], c);
            assert!((sig[0] + p.alpha * 1.0e6).abs() < 1e-9 * 1.0e6, "{sig:?}");
            // Pure shear: σ_xx = −σ_yy = 2μ_eff ε; the square lattice makes μ_eff/μ
            // orientation dependent (like the cubic lattice of bench/lammps).
            let u: Vec<f64> =
                s.x.chunks(2)
                    .flat_map(|x| [eps * x[0], -eps * x[1]])
                    .collect();
            let sig = site_stress(&s, &p, &u, &zero, c);
            // Interior anchors (ω = 1, δ = 3.015h, direct summation): μ_eff/μ = 88/85 along
            // the lattice axes and 82/85 at 45°; their mean is exactly 1.
            let ratio = sig[0] / (2.0 * MU * eps);
            assert!(
                (ratio - 88.0 / 85.0).abs() < 1e-5 && (sig[0] + sig[1]).abs() < 1e-6 * sig[0],
                "{ratio} {sig:?}"
            );
            let u: Vec<f64> =
                s.x.chunks(2)
                    .flat_map(|x| [eps * x[1], eps * x[0]])
                    .collect();
            let sig = site_stress(&s, &p, &u, &zero, c);
            let ratio = sig[2] / (2.0 * MU * eps);
            assert!((ratio - 82.0 / 85.0).abs() < 1e-5, "{ratio} {sig:?}");
        }
    }

    #[test]
    fn fused_force_and_break_equals_sequence() {
        let s = setup(14, 11, Influence::InverseDistance);
        let n = s.nx * s.ny;
        let p = LpsParams::plane(Plane::Strain, K, MU, 0.8);
        let u: Vec<f64> = (0..2 * n)
            .map(|k| 2e-6 * ((k * 7919 % 97) as f64 / 97.0 - 0.5))
            .collect();
        let pr: Vec<f64> = (0..n).map(|i| 1e5 * (i % 3) as f64).collect();
        let r = s.reference();
        let mut th = vec![0.0; n];
        dilatation(&r, &s.intact, &u, &s.m, &mut th);
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        force_coefficients(&p, &s.m, &th, &pr, &mut a, &mut b);
        let sc = 1.0e-3;
        let mut f1 = vec![0.0; 2 * n];
        force_density(&r, &s.intact, &u, &a, &b, &mut f1);
        let mut intact1 = s.intact.clone();
        let broke1 = crate::damage::break_bonds(&r, &u, &mut intact1, sc);
        let mut f2 = vec![0.0; 2 * n];
        let mut intact2 = s.intact.clone();
        let broke2 = force_density_and_break(&r, &mut intact2, &u, &a, &b, sc, &mut f2);
        assert!(
            broke1 > 0 && broke1 < s.bonds.num_directed() as u64 / 2,
            "{broke1}"
        );
        assert_eq!(broke1, broke2);
        assert_eq!(intact1, intact2);
        assert!(f1.iter().zip(&f2).all(|(x, y)| x.to_bits() == y.to_bits()));
    }

    #[test]
    fn pore_pressure_pushes_apart() {
        let s = setup(12, 12, Influence::One);
        let n = s.nx * s.ny;
        let p = LpsParams::plane(Plane::Strain, K, MU, 0.8);
        let u = vec![0.0; 2 * n];
        let pr = vec![1.0e6; n];
        let (_, f, _) = s.evaluate(&p, &u, &pr);
        // Bottom-left corner particle is pushed outwards (−x, −y).
        assert!(f[0] < 0.0 && f[1] < 0.0, "{:?}", &f[..2]);
        // Top-right corner outwards (+x, +y).
        assert!(f[2 * n - 2] > 0.0 && f[2 * n - 1] > 0.0);
    }

    #[test]
    fn gathered_force_is_antisymmetric_pairwise() {
        // Σ_i f_i V_i = 0 for any displacement (momentum conservation), to round-off.
        let s = setup(10, 9, Influence::InverseDistance);
        let n = s.nx * s.ny;
        let p = LpsParams::plane(Plane::Stress, K, MU, 0.5);
        let u: Vec<f64> = (0..2 * n)
            .map(|k| 1e-6 * ((k * 7919 % 97) as f64 / 97.0 - 0.5))
            .collect();
        let pr: Vec<f64> = (0..n).map(|i| 1e5 * (i % 5) as f64).collect();
        let (_, f, scale) = s.evaluate(&p, &u, &pr);
        let (sx, sy) = f
            .chunks(2)
            .fold((0.0, 0.0), |(a, b), c| (a + c[0], b + c[1]));
        assert!(sx.abs() < 1e-10 * scale * n as f64 && sy.abs() < 1e-10 * scale * n as f64);
    }
}
