//! Explicit velocity Verlet with mass-proportional damping, and the stable-step estimate.
//!
//! a = f/ρ − c v. One step of size Δt, with f_n from the previous force pass:
//! 1. v ← v + Δt/2 (f_n/ρ − c v);  u ← u + Δt v           ([`kick_drift`])
//! 2. prescribed components set at t + Δt; force pass → f_{n+1}
//! 3. v ← (v + Δt/2 f_{n+1}/ρ) / (1 + c Δt/2)             ([`kick`], damping implicit in
//!    the second half so c Δt may be large without an instability)
//!
//! Every component is integrated here; the model then overwrites the constrained ones
//! ([`crate::boundary::Constraints`]).

use crate::bond_list::BondList;
use rayon::prelude::*;

const MIN_DOFS_PER_TASK: usize = 1024;

/// First half-kick and drift over all components.
#[allow(clippy::too_many_arguments)]
/// `inv_rho[block[i]]` is 1/ρ of particle i (`dim` dofs each).
pub fn kick_drift(
    dt: f64,
    damping: f64,
    dim: usize,
    block: &[u32],
    inv_rho: &[f64],
    f: &[f64],
    u: &mut [f64],
    v: &mut [f64],
) {
    let h = 0.5 * dt;
    u.par_chunks_mut(dim * MIN_DOFS_PER_TASK)
        .zip(v.par_chunks_mut(dim * MIN_DOFS_PER_TASK))
        .zip(f.par_chunks(dim * MIN_DOFS_PER_TASK))
        .enumerate()
        .for_each(|(c, ((u, v), f))| {
            for (k, ((u, v), f)) in u.iter_mut().zip(v.iter_mut()).zip(f).enumerate() {
                let ir = inv_rho[block[c * MIN_DOFS_PER_TASK + k / dim] as usize];
                *v += h * (f * ir - damping * *v);
                *u += dt * *v;
            }
        });
}

/// Second half-kick over the free components (damping taken implicitly at t + Δt).
#[allow(clippy::too_many_arguments)]
pub fn kick(
    dt: f64,
    damping: f64,
    dim: usize,
    block: &[u32],
    inv_rho: &[f64],
    f: &[f64],
    v: &mut [f64],
) {
    let h = 0.5 * dt;
    let denom = 1.0 / (1.0 + h * damping);
    v.par_chunks_mut(dim * MIN_DOFS_PER_TASK)
        .zip(f.par_chunks(dim * MIN_DOFS_PER_TASK))
        .enumerate()
        .for_each(|(c, (v, f))| {
            for (k, (v, f)) in v.iter_mut().zip(f).enumerate() {
                let ir = inv_rho[block[c * MIN_DOFS_PER_TASK + k / dim] as usize];
                *v = (*v + h * f * ir) * denom;
            }
        });
}

/// 2D bond-based equivalent micromodulus c = 12κ'/(πδ³), N/m^5 per unit thickness.
///
/// This is the bond-based (PMB) estimate with the same bulk response; the LPS deviatoric
/// term is not in it, and the safety factor (default 0.5) is what covers the difference.
pub fn micromodulus_2d(kappa: f64, horizon: f64) -> f64 {
    12.0 * kappa / (std::f64::consts::PI * horizon.powi(3))
}

/// 3D bond-based equivalent micromodulus c = 18K/(πδ⁴), N/m^6.
pub fn micromodulus_3d(bulk: f64, horizon: f64) -> f64 {
    18.0 * bulk / (std::f64::consts::PI * horizon.powi(4))
}

/// Silling & Askari (2005) stable step: min_i sqrt(2ρ_i / Σ_j V_j c_i/|ξ_ij|) over the
/// initial families, with ρ_i and c_i the density and micromodulus of i's block (s; not
/// multiplied by the safety factor). `f64::INFINITY` if no particle has a bond. With the
/// position-aware correction the model passes c_i × the particle's stiffness ratio
/// ([`crate::correction::PositionAware::stiffness_ratio`]).
pub fn stable_time_step(
    bonds: &BondList,
    volumes: &[f64],
    density_micromodulus: &(dyn Fn(usize) -> (f64, f64) + Sync),
) -> f64 {
    (0..bonds.num_particles())
        .into_par_iter()
        .map(|i| {
            let (rho, c) = density_micromodulus(i);
            let mut s = 0.0;
            bonds.for_each(i, |b| s += volumes[b.j] * c / b.r0);
            if s > 0.0 {
                (2.0 * rho / s).sqrt()
            } else {
                f64::INFINITY
            }
        })
        .reduce(|| f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn harmonic_oscillator_damped_and_undamped() {
        // One dof, f = −k u per unit volume, ρ = 1: ω = sqrt(k). Velocity Verlet conserves
        // the energy to O(Δt²) and damping decays it.
        let k = 4.0;
        let inv_rho = [1.0];
        for (damping, decays) in [(0.0, false), (1.0, true)] {
            let (mut u, mut v) = ([1.0], [0.0]);
            let mut f = [-k * u[0]];
            let dt = 0.01;
            for _ in 0..10_000 {
                kick_drift(dt, damping, 1, &[0], &inv_rho, &f, &mut u, &mut v);
                f[0] = -k * u[0];
                kick(dt, damping, 1, &[0], &inv_rho, &f, &mut v);
            }
            let e = 0.5 * v[0] * v[0] + 0.5 * k * u[0] * u[0];
            if decays {
                assert!(e < 1e-10, "{e}");
            } else {
                assert!((e - 2.0).abs() < 1e-3, "{e}");
            }
        }
    }
}
