//! The fluid's pressure on the faces of a crack (`model.fluid_in_cracks`).
//!
//! The pore pressure enters the LPS force state of the intact bonds only, as
//! ψ_i = κθ_i − αp_i. Those bond forces are pairwise equal and opposite, so over any piece
//! of the body they sum to zero: a piece cut free by a crack feels no net force from the
//! pore pressure, whatever the pressure of the water in the crack. The pressure only swells
//! the particles it sits in. In the continuum the faces of a fluid-filled crack carry the
//! total traction −p n (the fluid's stress is −p I); the peridynamic bonds across a crack
//! are broken and carry nothing, so that traction is missing and the crack is traction free.
//!
//! With `fluid_in_cracks` every broken bond keeps the fluid's share of the isotropic force
//! state: the force density on particle i is
//!
//! ```text
//!     f_i += Σ_broken V_j β ω r0 (A_i + A_j) ξ/|ξ|,   A_k = −d p_ij / m_k
//! ```
//!
//! (the intact bonds' pressure term with α = 1 and the reference direction ξ = x_j − x_i),
//! with p_ij the pressure of the water in the crack the bond crosses: the largest of p̂_i
//! and p̂_j, where p̂_k is the largest pore pressure of k and of the particles k's broken
//! bonds reach. In a tight rock only the particles on a crack's faces carry the crack's
//! pressure (those a row away hold what the flow's interpolation gives them, less); with
//! the endpoints' own pressures, the bonds reaching from a face to the second and third
//! rows across the crack would push with half of it or none, and a crack with the
//! pressure p on its faces' particles would be opened by less than half of p (measured:
//! a pressurised Griffith notch then needs 2 to 2.5 times LEFM's pressure to grow).
//! A particle whose bonds are all broken and whose family sits in water of pressure p then
//! has the stress −p I of the fluid, and a straight crack whose faces' particles have the
//! pressure p is pushed open by p per unit area: the bonds across a line carry
//! (1/2) Σ_ξ f(ξ) ⊗ ξ V = −p I exactly on a uniform lattice. With α = 1 a crack at the
//! same pressure as the rock around it is not opened at all (total −p I everywhere, no
//! effective stress), as in the continuum.

use crate::bond_list::{BondList, LANES};
use crate::kernel::WeightFn;
use rayon::prelude::*;

/// Adds the broken bonds' fluid-pressure force density (module docs) to `f` (`dim` per
/// particle), in the units of the kernels' force density.
/// Only particles with a broken bond are visited. Parallel over particles, the same bits
/// for any thread count.
#[allow(clippy::too_many_arguments)]
pub fn add_crack_pressure(
    dim: usize,
    positions: &[f64],
    volumes: &[f64],
    m: &[f64],
    weight: WeightFn,
    bonds: &BondList,
    pressure: &[f64],
    f: &mut [f64],
) {
    let d = dim as f64;
    let inv_m = |k: usize| if m[k] > 0.0 { 1.0 / m[k] } else { 0.0 };
    let has_broken = |i: usize| bonds.lanes_with_broken_bonds(i / LANES) & (1 << (i % LANES)) != 0;
    // The crack's pressure seen from each particle (module docs).
    let crack_p: Vec<f64> = (0..pressure.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|i| {
            let mut p = pressure[i];
            if has_broken(i) {
                bonds.for_each(i, |b| {
                    if !b.intact {
                        p = p.max(pressure[b.j]);
                    }
                });
            }
            p
        })
        .collect();
    f.par_chunks_mut(dim)
        .with_min_len(256)
        .enumerate()
        .for_each(|(i, fi)| {
            if !has_broken(i) {
                return;
            }
            // A particle with no intact bond left is debris in the water: its pressure
            // would push it about with nothing to hold it (the static problem would have
            // no solution), so it gets none. Its neighbours' faces still get theirs.
            let mut intact = false;
            bonds.for_each(i, |b| intact |= b.intact);
            if !intact {
                return;
            }
            let mut acc = [0.0f64; 3];
            bonds.for_each(i, |b| {
                if b.intact {
                    return;
                }
                let s = -d * crack_p[i].max(crack_p[b.j]) * (inv_m(i) + inv_m(b.j));
                if s == 0.0 {
                    return;
                }
                let mut xi = [0.0f64; 3];
                let mut r = 0.0;
                for c in 0..dim {
                    xi[c] = positions[b.j * dim + c] - positions[i * dim + c];
                    r += xi[c] * xi[c];
                }
                let r = r.sqrt();
                let k = volumes[b.j] * weight.wr0(b.r0) * s / r;
                for c in 0..dim {
                    acc[c] += k * xi[c];
                }
            });
            for c in 0..dim {
                fi[c] += acc[c];
            }
        });
}
