//! Adaptive dynamic relaxation (ADR) for quasi-static peridynamics (Kilic & Madenci 2010,
//! "An adaptive dynamic relaxation method for quasi-static simulations using the
//! peridynamic theory", Theor. Appl. Fract. Mech. 53:194–204).
//!
//! The static problem `F(u) = f_int(u) + f_ext = 0` is solved as the steady state of the
//! damped fictitious dynamics `Λ ü + c Λ u̇ = F(u)` with a diagonal fictitious density Λ
//! and a unit fictitious time step (Δt = 1). Central differences give
//!
//! - first step: `v^{1/2} = F^0 / (2Λ)`;
//! - then `v^{n+1/2} = ((2 − cⁿ) v^{n−1/2} + 2 Fⁿ/Λ) / (2 + cⁿ)`;
//! - `u^{n+1} = uⁿ + v^{n+1/2}`;
//!
//! with the adaptive damping `cⁿ = 2 √((uⁿᵀ Kⁿ uⁿ)/(uⁿᵀ uⁿ))` from the diagonal
//! "local stiffness" `Kⁿ_ii = −(Fⁿ_i − Fⁿ⁻¹_i) / (Λ_ii (uⁿ_i − uⁿ⁻¹_i))`
//! (`uⁿ − uⁿ⁻¹ = v^{n−1/2}`; a DOF that did not move contributes 0). If the Rayleigh
//! quotient is not positive, c = 0 (paper); c is clamped to [0, [`C_MAX`]] for stability.
//!
//! Fixed DOFs are never moved (their velocity is 0 and their force, a reaction, is ignored).
//!
//! **Residual**: `r = ‖F(u)‖₂ / S` over the free DOFs, with the force scale
//! `S = settings.force_scale` if given, else `‖F(u⁰)‖₂` at the first evaluation, which is
//! `‖f_ext‖` when starting from the undeformed state (u⁰ = 0, so f_int = 0). Converged when
//! `r ≤ tolerance`; if `S` is 0 (already in equilibrium) the call returns at once.

/// Largest damping coefficient used (c must stay below 2 with Δt = 1).
pub const C_MAX: f64 = 1.99;

/// Kilic & Madenci's safety factor on the Gershgorin bound of the fictitious density.
pub const KILIC_MADENCI_SAFETY: f64 = 5.0;

/// Settings of [`relax`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdrSettings {
    /// Maximum number of displacement updates.
    pub max_iterations: usize,
    /// Relative residual at which to stop (see the module docs).
    pub tolerance: f64,
    /// Multiplier on the caller's fictitious density (1 = use it as given; > 1 is more
    /// robust for nonlinear or softening problems, slower).
    pub safety: f64,
    /// Force scale S of the relative residual; `None` = ‖F(u⁰)‖₂ at the start.
    pub force_scale: Option<f64>,
}

impl Default for AdrSettings {
    fn default() -> Self {
        AdrSettings {
            max_iterations: 100_000,
            tolerance: 1.0e-6,
            safety: 1.0,
            force_scale: None,
        }
    }
}

/// Outcome of [`relax`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdrReport {
    /// Displacement updates performed.
    pub iterations: usize,
    /// Relative residual at the returned `u`.
    pub residual: f64,
    /// Whether `residual ≤ tolerance`.
    pub converged: bool,
}

/// ‖f‖₂ over the dofs not `fixed`.
pub(crate) fn free_norm(f: &[f64], fixed: &[bool]) -> f64 {
    f.iter()
        .zip(fixed)
        .filter(|(_, &fx)| !fx)
        .map(|(x, _)| x * x)
        .sum::<f64>()
        .sqrt()
}

/// Relaxes `u` (in/out, the starting guess) to equilibrium of `force`, which writes the
/// total force density `f_int(u) + f_ext` into its second argument (all DOFs).
/// `v` is output only: on return it holds the last half-step velocity. Slices `u`, `v`,
/// `fictitious_density` (> 0) and `fixed` have one entry per DOF.
pub fn relax<F: FnMut(&[f64], &mut [f64])>(
    u: &mut [f64],
    v: &mut [f64],
    fictitious_density: &[f64],
    fixed: &[bool],
    settings: &AdrSettings,
    mut force: F,
) -> AdrReport {
    let n = u.len();
    assert!(
        v.len() == n && fictitious_density.len() == n && fixed.len() == n,
        "u, v, fictitious_density and fixed need one entry per DOF"
    );
    assert!(settings.safety > 0.0, "safety must be positive");
    let lam: Vec<f64> = fictitious_density
        .iter()
        .map(|l| {
            assert!(*l > 0.0, "fictitious density must be positive");
            l * settings.safety
        })
        .collect();
    let mut f = vec![0.0; n];
    let mut f_prev = vec![0.0; n];
    force(u, &mut f);
    let f0 = free_norm(&f, fixed);
    let scale = settings.force_scale.unwrap_or(f0);
    v.iter_mut().for_each(|x| *x = 0.0);
    if scale == 0.0 || f0 <= settings.tolerance * scale {
        return AdrReport {
            iterations: 0,
            residual: if scale == 0.0 { 0.0 } else { f0 / scale },
            converged: true,
        };
    }
    let mut residual = f0 / scale;
    for it in 1..=settings.max_iterations {
        if it == 1 {
            for i in 0..n {
                if !fixed[i] {
                    v[i] = f[i] / (2.0 * lam[i]);
                }
            }
        } else {
            // Adaptive damping from the local diagonal stiffness.
            let mut num = 0.0;
            let mut den = 0.0;
            for i in 0..n {
                if fixed[i] {
                    continue;
                }
                den += u[i] * u[i];
                if v[i] != 0.0 {
                    let k = -(f[i] - f_prev[i]) / (lam[i] * v[i]);
                    num += u[i] * k * u[i];
                }
            }
            let c = if num > 0.0 && den > 0.0 {
                (2.0 * (num / den).sqrt()).min(C_MAX)
            } else {
                0.0
            };
            for i in 0..n {
                if !fixed[i] {
                    v[i] = ((2.0 - c) * v[i] + 2.0 * f[i] / lam[i]) / (2.0 + c);
                }
            }
        }
        for i in 0..n {
            if !fixed[i] {
                u[i] += v[i];
            }
        }
        std::mem::swap(&mut f, &mut f_prev);
        force(u, &mut f);
        residual = free_norm(&f, fixed) / scale;
        if residual <= settings.tolerance {
            return AdrReport {
                iterations: it,
                residual,
                converged: true,
            };
        }
    }
    AdrReport {
        iterations: settings.max_iterations,
        residual,
        converged: false,
    }
}

/// Kilic & Madenci's stable fictitious density, per DOF (`dim` per particle):
/// `Λ_i = (1/4) Δt² · 5 · stiffness_sum_i` with Δt = 1 and their safety factor 5
/// ([`KILIC_MADENCI_SAFETY`]). `stiffness_sum_i` is a per-particle bound on the row sum of
/// the stiffness, e.g. Σ_j c_ij V_j / |ξ_ij| for a bond family with micromodulus c_ij
/// (bond-based: c = 18K/(πδ⁴) in 3D; for LPS use an equivalent bond stiffness), or any
/// Gershgorin row sum Σ_j |K_ij| of the linearised stiffness. Every DOF of a particle gets
/// the same density.
pub fn fictitious_density_lps(stiffness_sum: &[f64], dim: usize) -> Vec<f64> {
    assert!(dim > 0, "dim must be positive");
    stiffness_sum
        .iter()
        .flat_map(|&s| std::iter::repeat_n(0.25 * KILIC_MADENCI_SAFETY * s, dim))
        .collect()
}

/// Per-particle `Σ_j c_i V_j / |ξ_ij|` over the families of `n` particles
/// (`family(i, f)` calls `f(j, |ξ_ij|)` for each bond of i), with `micromodulus(i)` the
/// c of particle i and `volume` the particle volumes; the input of
/// [`fictitious_density_lps`].
pub fn bond_stiffness_sum(
    n: usize,
    family: impl Fn(usize, &mut dyn FnMut(usize, f64)),
    volume: &[f64],
    micromodulus: impl Fn(usize) -> f64,
) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let c = micromodulus(i);
            let mut s = 0.0;
            family(i, &mut |j, r0| s += c * volume[j] / r0);
            s
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain(n: usize, k: f64, p: f64, tol: f64) -> (Vec<f64>, AdrReport) {
        // Nodes 0..n, springs between neighbours, node 0 fixed, force p at node n-1.
        let force = |u: &[f64], f: &mut [f64]| {
            for i in 0..n {
                let mut s = 0.0;
                if i > 0 {
                    s += k * (u[i - 1] - u[i]);
                }
                if i + 1 < n {
                    s += k * (u[i + 1] - u[i]);
                }
                f[i] = s;
            }
            f[n - 1] += p;
        };
        let lam = fictitious_density_lps(&vec![2.0 * k; n], 1);
        let mut fixed = vec![false; n];
        fixed[0] = true;
        let mut u = vec![0.0; n];
        let mut v = vec![0.0; n];
        let s = AdrSettings {
            max_iterations: 200_000,
            tolerance: tol,
            safety: 1.0,
            force_scale: None,
        };
        let rep = relax(&mut u, &mut v, &lam, &fixed, &s, force);
        (u, rep)
    }

    #[test]
    fn spring_chain_static_solution() {
        let (n, k, p) = (30, 2.0e3, 5.0);
        let (u, rep) = chain(n, k, p, 1e-10);
        assert!(rep.converged, "{rep:?}");
        assert_eq!(u[0], 0.0, "fixed DOF moved");
        let mut err = 0.0f64;
        for (i, ui) in u.iter().enumerate() {
            err = err.max((ui - i as f64 * p / k).abs());
        }
        let umax = (n - 1) as f64 * p / k;
        eprintln!(
            "chain: {} iterations, max rel error {:.2e}",
            rep.iterations,
            err / umax
        );
        assert!(err < 1e-8 * umax);
        let (_, loose) = chain(n, k, p, 1e-4);
        assert!(loose.converged && loose.iterations < rep.iterations);
        eprintln!("chain: tol 1e-4 → {} iterations", loose.iterations);
        // An iteration cap is honoured and reported as not converged.
        let force = |u: &[f64], f: &mut [f64]| {
            for i in 0..n {
                f[i] = -k * u[i] + if i == n - 1 { p } else { 0.0 };
            }
        };
        let (mut u, mut v) = (vec![0.0; n], vec![0.0; n]);
        let s = AdrSettings {
            max_iterations: 3,
            tolerance: 1e-14,
            ..Default::default()
        };
        let few = relax(
            &mut u,
            &mut v,
            &vec![1.25 * k; n],
            &vec![false; n],
            &s,
            force,
        );
        assert!(!few.converged && few.iterations == 3);
    }

    #[test]
    fn spring_lattice_2d_converges_to_direct_solve() {
        // nx × ny nodes, axial springs to the 8 nearest sites (small-displacement linear),
        // left column fixed, uniform pull on the right column plus a shear load.
        let (nx, ny) = (8usize, 5usize);
        let n = nx * ny;
        let k = 1.0e4;
        let mut springs: Vec<(usize, usize, [f64; 2])> = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                let a = j * nx + i;
                for (di, dj) in [(1i64, 0i64), (0, 1), (1, 1), (-1, 1)] {
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    if ii < 0 || jj < 0 || ii >= nx as i64 || jj >= ny as i64 {
                        continue;
                    }
                    let b = jj as usize * nx + ii as usize;
                    let l = ((di * di + dj * dj) as f64).sqrt();
                    springs.push((a, b, [di as f64 / l, dj as f64 / l]));
                }
            }
        }
        let mut fext = vec![0.0; 2 * n];
        for j in 0..ny {
            fext[2 * (j * nx + nx - 1)] = 10.0;
            fext[2 * (j * nx + nx - 1) + 1] = -3.0;
        }
        let fixed: Vec<bool> = (0..2 * n).map(|d| (d / 2) % nx == 0).collect();
        // Dense stiffness for the direct solution and the Gershgorin row sums.
        let mut kmat = faer::Mat::<f64>::zeros(2 * n, 2 * n);
        for &(a, b, e) in &springs {
            for p in 0..2 {
                for q in 0..2 {
                    let kk = k * e[p] * e[q];
                    kmat[(2 * a + p, 2 * a + q)] += kk;
                    kmat[(2 * b + p, 2 * b + q)] += kk;
                    kmat[(2 * a + p, 2 * b + q)] -= kk;
                    kmat[(2 * b + p, 2 * a + q)] -= kk;
                }
            }
        }
        let row_sum: Vec<f64> = (0..2 * n)
            .map(|r| (0..2 * n).map(|c| kmat[(r, c)].abs()).sum())
            .collect();
        // Gershgorin: Λ ≥ ¼ Σ|K|; fictitious_density_lps adds the factor 5.
        let lam: Vec<f64> = row_sum.iter().map(|s| 1.25 * s).collect();
        let force = |u: &[f64], f: &mut [f64]| {
            f.copy_from_slice(&fext);
            for r in 0..2 * n {
                let mut s = 0.0;
                for c in 0..2 * n {
                    s += kmat[(r, c)] * u[c];
                }
                f[r] -= s;
            }
        };
        let mut u = vec![0.0; 2 * n];
        let mut v = vec![0.0; 2 * n];
        let s = AdrSettings {
            max_iterations: 100_000,
            tolerance: 1e-9,
            ..Default::default()
        };
        let rep = relax(&mut u, &mut v, &lam, &fixed, &s, force);
        assert!(rep.converged, "{rep:?}");
        // Direct solve on the free DOFs.
        let free: Vec<usize> = (0..2 * n).filter(|&d| !fixed[d]).collect();
        let m = free.len();
        let kf = faer::Mat::<f64>::from_fn(m, m, |a, b| kmat[(free[a], free[b])]);
        let rhs = faer::Mat::<f64>::from_fn(m, 1, |a, _| fext[free[a]]);
        use faer::prelude::Solve;
        let sol = kf.partial_piv_lu().solve(&rhs);
        let mut err = 0.0f64;
        let mut umax = 0.0f64;
        for (a, &d) in free.iter().enumerate() {
            err = err.max((u[d] - sol[(a, 0)]).abs());
            umax = umax.max(sol[(a, 0)].abs());
        }
        eprintln!(
            "2D lattice: {} iterations, residual {:.2e}, max rel error {:.2e}",
            rep.iterations,
            rep.residual,
            err / umax
        );
        assert!(err < 1e-6 * umax);
        for d in 0..2 * n {
            if fixed[d] {
                assert_eq!(u[d], 0.0);
                assert_eq!(v[d], 0.0);
            }
        }
    }

    #[test]
    fn density_helpers() {
        assert_eq!(
            fictitious_density_lps(&[4.0, 8.0], 2),
            vec![5.0, 5.0, 10.0, 10.0]
        );
        let offsets = [0, 1, 2];
        let neighbor = [1u32, 0];
        let length = [0.5, 0.5];
        let volume = [2.0, 3.0];
        let family = |i: usize, f: &mut dyn FnMut(usize, f64)| {
            for b in offsets[i]..offsets[i + 1] {
                f(neighbor[b] as usize, length[b]);
            }
        };
        let s = bond_stiffness_sum(2, family, &volume, |_| 10.0);
        assert_eq!(s, vec![60.0, 40.0]);
    }
}
