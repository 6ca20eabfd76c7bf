//! Setup of the position-aware LPS correction ([`crate::config::Correction::PositionAware`]):
//! normalised PALS-type weights with a positivity guard, the recipe of
//! `shared/notes/lps-corrections.md` §3 (Mitchell, Silling & Littlewood 2015, J. Mech.
//! Mater. Struct. 10(5), with the reference weights normalised by the local m_i).
//!
//! For each particle i, over the bonds intact at construction (so a pre-notch is a free
//! surface), with ξ exact, r0 the stored length, Vβ = V_j β(r0) and ω = ω(r0):
//!
//! 1. m_i = Σ Vβ ω |ξ|².
//! 2. Dilatation weights ω̂ = (d/m_i) ω + Σ_k λ_k φ_k(ξ), φ = (x², y², z², 2xy, 2xz, 2yz)
//!    (2D: x², y², 2xy), with λ from A λ = t − Σ Vβ g r0 (d/m_i) ω φ, A_kl = Σ Vβ g r0 φ_k φ_l,
//!    t = (1, 1, 1, 0, 0, 0): then θ_i = Σ Vβ ω̂ r0 e = tr ε for every uniform strain ε,
//!    at every particle, surfaces included. g = 2/(|ξ| + r0) is the kernels' linearised
//!    extension per unit ξ·ε·ξ (e = (2ξ·η + η·η)/(|Y| + r0)), so the identity holds for the
//!    kernels' own arithmetic, not only for the exact |ξ|. In the bulk λ ≈ 0 (plain LPS).
//! 3. Deviatoric weights σ = σ⁰ + Σ_k τ_k ψ_k(ξ), σ⁰ = c_d ω/(2 m_i) (c_d = 15 in 3D, 8 in
//!    2D: plain LPS), ψ_k = ε_k(ξ)² with ε_k = ξ·E_k·ξ/r0 − r0 tr(E_k)/d for the unit strains
//!    E_k = e_a⊗e_a and e_a⊗e_b + e_b⊗e_a. τ makes Σ Vβ σ ε̃_k² = T_k for each probe, ε̃_k
//!    the kernels' deviatoric extension of E_k and T = (2/3, 2/3, 2/3, 2, 2, 2) (2D: 1/2,
//!    1/2, 2), so that μ Σ Vβ σ e_d² = μ ε_dev:ε_dev for the d uniaxial strains and the
//!    simple shears. On a cubic (square) lattice these pin both cubic shear moduli, so the
//!    bulk is isotropic with exactly the input K and μ.
//! 4. Guard: with Δσ = σ − σ⁰, if some σ < 0.1 σ⁰, the particle's correction is scaled by
//!    s_i = min(1, min over Δσ < 0 of 0.9 σ⁰/(−Δσ)).
//! 5. m^σ_i = Σ Vβ σ r0². λ, s_i τ, m_i and m^σ_i are stored per particle
//!    ([`ParticleWeights`]), from which the kernels evaluate the two weights of each bond
//!    exactly: the same frozen per-bond weights as stored arrays would give, in 15 numbers
//!    per particle instead of two per bond. Nothing is recomputed when bonds break.
//!
//! Rank-deficient systems (families that do not span the quadratic forms) are solved in
//! the least-squares sense (SVD, singular values below 1e-6 of the largest dropped), as
//! the note's script does. The cut-off sits above the f32 rounding of the stored r0
//! (about 1e-7): in 2D the deviatoric probes e_x⊗e_x and e_y⊗e_y have the same ε̃² up
//! to that rounding, so with a finer cut-off the multipliers fit the rounding (two
//! particles of the same family shape then got bond weights 0.4 % apart); with it, they
//! agree to 1e-9. Particles with equal families share one computation
//! (`family_classes`). The private `stable` module scales the stable-step estimate with
//! the corrected weights.

// Small systems and bond components are walked by index.
#![allow(clippy::needless_range_loop)]

pub(crate) mod classes;
pub mod measure;
pub(crate) mod stable;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_specimen;

use crate::bond_list::BondList;
use crate::kernel::{
    basis_len, BlockMaterial, ParticleWeights, UniformSlots, WeightFn, WeightTable,
};
pub(crate) use classes::Classes;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// Floor of the deviatoric weights relative to plain LPS (the guard of step 4).
pub const DEVIATORIC_FLOOR: f64 = 0.1;

/// Relative cut-off of the singular values in the least-squares solves (module docs: above
/// the f32 rounding of r0).
const RCOND: f64 = 1.0e-6;

/// What the setup reads: the model's reference configuration.
#[derive(Clone, Copy)]
pub struct Site<'a> {
    /// Dimension (2 or 3).
    pub dim: usize,
    /// Reference positions, `dim` per particle, m.
    pub positions: &'a [f64],
    /// Volumes, m^3 (m^2 in 2D).
    pub volumes: &'a [f64],
    /// Bonds; those intact now (after pre-notches) form the setup families.
    pub bonds: &'a BondList,
    /// Influence function and partial volume.
    pub weight: WeightFn,
    /// Block id per particle.
    pub block: &'a [u32],
    /// Materials by block id (μ enters the stored weights, κ the stable-step ratio).
    pub materials: &'a [BlockMaterial],
}

/// The frozen correction of a model.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionAware {
    /// Per-particle weights the kernels read.
    pub weights: WeightTable,
    /// Guard factor s_i per particle (1 where the guard did not act).
    pub guard: Vec<f64>,
    /// Per-particle ratio (≥ 1) of a Gershgorin bound on the corrected stiffness to the
    /// same bound with plain weights: the stable-step estimate and the ADR density are
    /// scaled by it (module `correction::stable`).
    pub stiffness_ratio: Vec<f64>,
}

/// One bond of a setup family.
#[derive(Clone, Copy)]
pub(crate) struct FamBond<const D: usize> {
    pub j: usize,
    pub xi: [f64; D],
    pub r0: f64,
    /// V_j β(r0).
    pub vb: f64,
    /// ω(r0) r0 as the kernels evaluate it.
    pub wr: f64,
}

/// The bonds of `i` intact now.
pub(crate) fn family<const D: usize>(s: &Site, i: usize) -> Vec<FamBond<D>> {
    let x = s.positions;
    let mut out = Vec::new();
    s.bonds.for_each(i, |b| {
        if !b.intact {
            return;
        }
        let mut xi = [0.0; D];
        for k in 0..D {
            xi[k] = x[b.j * D + k] - x[i * D + k];
        }
        out.push(FamBond {
            j: b.j,
            xi,
            r0: b.r0,
            vb: s.volumes[b.j] * s.weight.beta(b.r0),
            wr: s.weight.omega_r0(b.r0),
        });
    });
    out
}

/// Deviatoric factor c_d of plain LPS.
pub(crate) fn deviatoric_factor(dim: usize) -> f64 {
    if dim == 3 {
        15.0
    } else {
        8.0
    }
}

/// m_i = Σ Vβ ω |ξ|² of a setup family.
pub(crate) fn weighted_volume<const D: usize>(fam: &[FamBond<D>]) -> f64 {
    fam.iter()
        .map(|b| b.vb * b.wr / b.r0 * b.xi.iter().map(|c| c * c).sum::<f64>())
        .sum()
}

/// Plain-LPS weights of a family with weighted volume `m` and shear modulus `mu`, in the
/// corrected form (λ = t = 0, m^σ = c_d/2 · m/m).
pub(crate) fn plain_weights(dim: usize, m: f64, mu: f64) -> ParticleWeights {
    if m <= 0.0 {
        return ParticleWeights::default();
    }
    let (d, cd) = (dim as f64, deviatoric_factor(dim));
    ParticleWeights {
        u: d / m,
        b: cd * mu / m,
        k2: mu * cd / (d * d),
        ..ParticleWeights::default()
    }
}

/// Builds the correction of `site`: one computation per class of equal families
/// ([`family_classes`]), so the result does not depend on the thread count.
pub fn build(site: &Site) -> PositionAware {
    let classes = family_classes(site);
    let per_class: Vec<(ParticleWeights, f64)> = classes
        .reps
        .par_iter()
        .with_min_len(16)
        .map(|&i| {
            let mu = site.materials[site.block[i] as usize].mu;
            match site.dim {
                2 => particle::<2, 3>(&family::<2>(site, i), mu),
                3 => particle::<3, 6>(&family::<3>(site, i), mu),
                d => panic!("unsupported dimension {d}"),
            }
        })
        .collect();
    let (class_weights, class_guard): (Vec<_>, Vec<_>) = per_class.into_iter().unzip();
    let weights = classes.expand(&class_weights);
    let stiffness_ratio = stable::stiffness_ratio(site, &classes, &class_weights);
    let mut table = WeightTable::from_particles(site.dim, &weights);
    table.set_uniform_slots(UniformSlots::build(
        site.dim,
        site.positions,
        site.bonds,
        &table,
        site.weight,
        Some(&classes.of),
    ));
    PositionAware {
        weights: table,
        guard: classes.expand(&class_guard),
        stiffness_ratio,
    }
}

/// Bond vectors of two families that agree to this fraction of the horizon count as
/// equal: far above the rounding of x_j − x_i on a lattice, far below anything that
/// moves the weights beyond rounding (the weights change by about this fraction).
const FAMILY_QUANTUM: f64 = 1.0 / (1u64 << 30) as f64;

/// Classes of particles with equal setup families ([`classes`]): the same block and own
/// volume, and bond for bond (intact, in store order) the same bond vector to
/// [`FAMILY_QUANTUM`] of the horizon, the same stored length and neighbour volume.
/// Everything [`particle`] and the stiffness bound's family terms read is then equal.
pub(crate) fn family_classes(site: &Site) -> Classes {
    fn go<const D: usize>(site: &Site) -> Classes {
        let inv_q = 1.0 / (site.weight.horizon * FAMILY_QUANTUM);
        let x = site.positions;
        Classes::build(site.bonds.num_particles(), |i, out| {
            out.push(u64::from(site.block[i]));
            out.push(site.volumes[i].to_bits());
            site.bonds.for_each(i, |b| {
                if !b.intact {
                    return;
                }
                for k in 0..D {
                    // Truncation (one instruction; `round` is a library call here).
                    out.push(((x[b.j * D + k] - x[i * D + k]) * inv_q) as i64 as u64);
                }
                out.push(b.r0.to_bits());
                out.push(site.volumes[b.j].to_bits());
            });
        })
    }
    match site.dim {
        2 => go::<2>(site),
        3 => go::<3>(site),
        d => panic!("unsupported dimension {d}"),
    }
}

/// The note's bases of one bond (d = `D`, N = basis size): φ = (x², y², z², 2xy, 2xz,
/// 2yz), ψ_k = ε_k(ξ)² with r0, and the kernels' probe extensions ε̃_k = g ξ·E_k·ξ −
/// r0 tr(E_k)/d.
fn note_bases<const D: usize, const N: usize>(b: &FamBond<D>) -> ([f64; N], [f64; N], [f64; N]) {
    let (xi, r0) = (&b.xi, b.r0);
    let r = xi.iter().map(|c| c * c).sum::<f64>().sqrt();
    let g = 2.0 / (r + r0);
    let d = D as f64;
    let (mut phi, mut psi, mut eps) = ([0.0; N], [0.0; N], [0.0; N]);
    for a in 0..D {
        phi[a] = xi[a] * xi[a];
        let e = (xi[a] * xi[a] - r0 * r0 / d) / r0;
        psi[a] = e * e;
        eps[a] = g * xi[a] * xi[a] - r0 / d;
    }
    let mut k = D;
    for a in 0..D {
        for c in a + 1..D {
            phi[k] = 2.0 * xi[a] * xi[c];
            let e = 2.0 * xi[a] * xi[c] / r0;
            psi[k] = e * e;
            eps[k] = 2.0 * g * xi[a] * xi[c];
            k += 1;
        }
    }
    (phi, psi, eps)
}

/// Solution of the N×N system `a x = b`: Gaussian elimination with partial pivoting when
/// it is well conditioned (every pivot above [`PIVOT_RTOL`] of the largest), else the
/// least-squares (minimum-norm) solution by SVD with the relative cut-off [`RCOND`].
fn lstsq<const N: usize>(a: [[f64; N]; N], b: [f64; N]) -> [f64; N] {
    gauss(a, b).unwrap_or_else(|| {
        let m = DMatrix::<f64>::from_fn(N, N, |r, c| a[r][c]);
        let v = DVector::<f64>::from_fn(N, |r, _| b[r]);
        let svd = m.svd(true, true);
        let smax = svd.singular_values.max();
        if !(smax > 0.0 && smax.is_finite()) {
            return [0.0; N];
        }
        match svd.solve(&v, RCOND * smax) {
            Ok(x) => std::array::from_fn(|k| x[k]),
            Err(_) => [0.0; N],
        }
    })
}

/// Pivots below this fraction of the largest one send [`lstsq`] to the SVD.
const PIVOT_RTOL: f64 = 1.0e-6;

fn gauss<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> Option<[f64; N]> {
    let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    for col in 0..N {
        let piv = (col..N).max_by(|&p, &q| a[p][col].abs().total_cmp(&a[q][col].abs()))?;
        if a[piv][col].abs() <= PIVOT_RTOL * scale {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..N {
            let f = a[r][col] / a[col][col];
            for c in col..N {
                a[r][c] -= f * a[col][c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; N];
    for r in (0..N).rev() {
        let s: f64 = (r + 1..N).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

/// The weights and guard factor of one particle (family `fam`, shear modulus `mu`).
pub(super) fn particle<const D: usize, const N: usize>(
    fam: &[FamBond<D>],
    mu: f64,
) -> (ParticleWeights, f64) {
    debug_assert_eq!(N, basis_len(D));
    let m = weighted_volume(fam);
    if fam.is_empty() || m <= 0.0 {
        return (ParticleWeights::default(), 1.0);
    }
    let d = D as f64;
    let cd = deviatoric_factor(D);
    let u = d / m;
    let bases: Vec<_> = fam.iter().map(note_bases::<D, N>).collect();

    // Dilatation: Σ Vβ a g φ_k = t_k with a = r0 (u ω + λ·φ).
    let (mut am, mut rhs) = ([[0.0; N]; N], [0.0; N]);
    for k in 0..D {
        rhs[k] = 1.0;
    }
    for (b, (phi, _, _)) in fam.iter().zip(&bases) {
        let r = b.xi.iter().map(|c| c * c).sum::<f64>().sqrt();
        let g = 2.0 / (r + b.r0);
        let a0 = u * b.wr;
        for k in 0..N {
            rhs[k] -= b.vb * a0 * g * phi[k];
            for l in 0..N {
                am[k][l] += b.vb * b.r0 * g * phi[k] * phi[l];
            }
        }
    }
    let lambda = lstsq(am, rhs);

    // Deviatoric: Σ Vβ σ ε̃_k² = T_k with σ = σ⁰ + τ·ψ.
    let target = |k: usize| {
        if k < D {
            (d - 1.0) / d
        } else {
            2.0
        }
    };
    let (mut bm, mut c) = ([[0.0; N]; N], [0.0; N]);
    for k in 0..N {
        c[k] = target(k);
    }
    let sigma0 = |b: &FamBond<D>| 0.5 * cd / m * b.wr / b.r0;
    for (b, (_, psi, eps)) in fam.iter().zip(&bases) {
        let s0 = sigma0(b);
        for k in 0..N {
            let e2 = eps[k] * eps[k];
            c[k] -= b.vb * s0 * e2;
            for l in 0..N {
                bm[k][l] += b.vb * e2 * psi[l];
            }
        }
    }
    let tau = lstsq(bm, c);

    // Guard: σ ≥ 0.1 σ⁰ by scaling the particle's Δσ.
    let mut guard: f64 = 1.0;
    for (b, (_, psi, _)) in fam.iter().zip(&bases) {
        let ds: f64 = (0..N).map(|k| tau[k] * psi[k]).sum();
        if ds < 0.0 {
            guard = guard.min((1.0 - DEVIATORIC_FLOOR) * sigma0(b) / -ds);
        }
    }
    let m_sigma: f64 = fam
        .iter()
        .zip(&bases)
        .map(|(b, (_, psi, _))| {
            let ds: f64 = (0..N).map(|k| tau[k] * psi[k]).sum();
            b.vb * (sigma0(b) + guard * ds) * b.r0 * b.r0
        })
        .sum();

    // Kernel bases (kernel::basis): φ without the 2 of the shears, n = (r0 ε)² without
    // their 4.
    let mut w = ParticleWeights {
        u,
        b: cd * mu / m,
        k2: 2.0 * mu * m_sigma / (d * d),
        ..ParticleWeights::default()
    };
    for k in 0..N {
        let shear = k >= D;
        w.lambda[k] = if shear { 2.0 * lambda[k] } else { lambda[k] };
        w.t[k] = 2.0 * mu * guard * if shear { 4.0 * tau[k] } else { tau[k] };
    }
    (w, guard)
}
