//! Stable-step scaling for the corrected weights.
//!
//! The model's step estimate (Silling & Askari, [`crate::integrator::stable_time_step`])
//! knows only K and the bond lengths, not the weights; the corrected weights stiffen
//! thin features (the note measures dt/dt_plain = 0.84 for a 3D bar one horizon wide by
//! power iteration). Each particle's term of that estimate is therefore multiplied by
//! r_k = max(1, R_k(corrected) / R_k(plain)), with R_k a Gershgorin bound on the rows of
//! particle k of the linearised stiffness H = ∂²(Σ V_i W_i)/∂u², computed the same way
//! for the corrected weights and for plain-LPS weights on the same families. The step is
//! never longer than the plain estimate.
//!
//! The bound: H = Σ_i V_i [κ_i g_i g_iᵀ + Σ_b Vβ s_b d_b d_bᵀ] with g_i = ∇θ_i and d_b =
//! ∇(e_b − θ_i r0/d), a sum of positive rank-one terms, each bounded row by row by
//! w |v_k| ‖v‖₁ (per particle, components summed). With γ_b = Vβ |a_b| ‖n_b‖₁ (a the
//! dilatation weight × r0), γ_ii = ‖Σ_b Vβ a_b n_b‖₁, Γ_i = γ_ii + Σ_b γ_b and N_b =
//! 2‖n_b‖₁ + (r0/d) Γ_i:
//!
//! * family i bounds its own row by V_i [κ_i γ_ii Γ_i + Σ_b Vβ s_b (‖n_b‖₁ + (r0/d) γ_ii) N_b];
//! * and the row of a neighbour k (bond b* = i → k) by γ_b* (Z_i + Q_i) + V_i Vβ s_b*
//!   ‖n_b*‖₁ N_b*, with Z_i = V_i κ_i Γ_i and Q_i = (V_i/d) Σ_b Vβ s_b r0 N_b.
//!
//! The second sum is gathered from k's own bonds (families are symmetric at setup).

use super::{family, plain_weights, weighted_volume, Classes, FamBond, Site};
use crate::kernel::{basis, bond_weights, ParticleWeights};
use rayon::prelude::*;

/// Per-family scalars of the bound.
#[derive(Clone, Copy, Default)]
struct FamilyTerms {
    /// Γ_i.
    gamma: f64,
    /// Z_i + Q_i.
    zq: f64,
    /// Family i's bound on its own row.
    own: f64,
}

/// (a, s) of bond `b` of a particle with weights `w`.
fn weights_of<const D: usize>(w: &ParticleWeights, b: &FamBond<D>) -> (f64, f64) {
    let (phi, n) = basis::<D>(&b.xi, b.r0);
    bond_weights::<D>(w, b.wr, b.r0, 1.0 / (b.r0 * b.r0), &phi, &n)
}

fn norm1<const D: usize>(b: &FamBond<D>) -> f64 {
    let r = b.xi.iter().map(|c| c * c).sum::<f64>().sqrt();
    b.xi.iter().map(|c| c.abs()).sum::<f64>() / r
}

fn family_terms<const D: usize>(
    fam: &[FamBond<D>],
    w: &ParticleWeights,
    vi: f64,
    kappa: f64,
) -> FamilyTerms {
    let d = D as f64;
    let mut gi = [0.0; D];
    let mut sum_gamma = 0.0;
    for b in fam {
        let (a, _) = weights_of(w, b);
        let r = b.xi.iter().map(|c| c * c).sum::<f64>().sqrt();
        for c in 0..D {
            gi[c] += b.vb * a * b.xi[c] / r;
        }
        sum_gamma += b.vb * a.abs() * norm1(b);
    }
    let gii: f64 = gi.iter().map(|c| c.abs()).sum();
    let gamma = gii + sum_gamma;
    let (mut q, mut dev_own) = (0.0, 0.0);
    for b in fam {
        let (_, s) = weights_of(w, b);
        let nb = 2.0 * norm1(b) + b.r0 / d * gamma;
        q += b.vb * s * b.r0 * nb;
        dev_own += b.vb * s * (norm1(b) + b.r0 / d * gii) * nb;
    }
    FamilyTerms {
        gamma,
        zq: vi * kappa * gamma + vi / d * q,
        own: vi * (kappa * gii * gamma + dev_own),
    }
}

/// r_k = max(1, R_k(corrected)/R_k(plain)) per particle (module docs), both bounds from
/// one walk of each family per pass: pass 1 the family terms of both weight sets (and
/// the plain weights), once per class of equal families (`classes`, whose corrected
/// weights are `corrected`); pass 2 each particle's row from its own and its
/// neighbours' terms, once per class of particles whose family class and whose
/// neighbours' classes, bond for bond, are equal.
pub(crate) fn stiffness_ratio(
    site: &Site,
    classes: &Classes,
    corrected: &[ParticleWeights],
) -> Vec<f64> {
    fn go<const D: usize>(
        site: &Site,
        classes: &Classes,
        corrected: &[ParticleWeights],
    ) -> Vec<f64> {
        let kappa = |i: usize| site.materials[site.block[i] as usize].kappa;
        // Per family class: its plain weights, and the family terms of [corrected, plain].
        let per: Vec<(ParticleWeights, [FamilyTerms; 2])> = classes
            .reps
            .par_iter()
            .with_min_len(16)
            .zip(corrected)
            .map(|(&i, w)| {
                let fam = family::<D>(site, i);
                let mu = site.materials[site.block[i] as usize].mu;
                let plain = plain_weights(D, weighted_volume(&fam), mu);
                let (vi, ki) = (site.volumes[i], kappa(i));
                let terms = [
                    family_terms(&fam, w, vi, ki),
                    family_terms(&fam, &plain, vi, ki),
                ];
                (plain, terms)
            })
            .collect();
        let class = |i: usize| classes.of[i] as usize;
        let rows = Classes::build(site.bonds.num_particles(), |k, out| {
            out.push(classes.of[k].into());
            site.bonds.for_each(k, |b| {
                if b.intact {
                    out.push(classes.of[b.j].into());
                }
            });
        });
        let per_row: Vec<f64> = rows
            .reps
            .par_iter()
            .with_min_len(16)
            .map(|&k| {
                let own = &per[class(k)].1;
                let mut r = [own[0].own, own[1].own];
                // Bond k → i is the twin of i → k: the same r0 and ξ up to sign (the
                // bases are even), the neighbour volume V_k.
                for b in family::<D>(site, k) {
                    let i = b.j;
                    let twin = FamBond {
                        vb: site.volumes[k] * site.weight.beta(b.r0),
                        ..b
                    };
                    let n1 = norm1(&twin);
                    let (plain, terms) = &per[class(i)];
                    for (set, w) in [(0, &corrected[class(i)]), (1, plain)] {
                        let (a, s) = weights_of(w, &twin);
                        let nb = 2.0 * n1 + twin.r0 / D as f64 * terms[set].gamma;
                        r[set] += twin.vb * a.abs() * n1 * terms[set].zq
                            + site.volumes[i] * twin.vb * s * n1 * nb;
                    }
                }
                let [c, p] = r;
                if p > 0.0 {
                    (c / p).max(1.0)
                } else {
                    1.0
                }
            })
            .collect();
        rows.expand(&per_row)
    }
    match site.dim {
        2 => go::<2>(site, classes, corrected),
        3 => go::<3>(site, classes, corrected),
        d => panic!("unsupported dimension {d}"),
    }
}
