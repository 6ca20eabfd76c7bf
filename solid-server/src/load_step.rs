//! One quasi-static load step (`integrator.kind = "adr"` or `"newton"`): constraints and
//! loads at the step's end, then relax (ADR, [`crate::adr`]) or solve (Newton,
//! [`crate::newton`]) and break over-stretched bonds until none breaks, with lagged
//! breaking and a prescribed crack path's restriction. Pure numerics over the model's
//! parts: no IPC, no files.

use crate::adr::{bond_stiffness_sum, fictitious_density_lps, free_norm, relax, AdrSettings};
use crate::error::SolidError;
use crate::integrator::{micromodulus_2d, micromodulus_3d};
use crate::kernel::{self, dilatation_and_coefficients, Ctx, Soa};
use crate::model::{SolidModel, SolidStepStats};

/// Relax-and-break rounds per ADR load step at most.
const MAX_BREAK_ROUNDS: usize = 200;

/// [`kernel::break_only`] restricted to the bonds of `paths` (`[[crack_path]]`, intact-mask
/// layout; `None`: every bond may break): the others it broke are made intact again.
/// Returns the directed bonds newly broken.
fn break_on_paths(
    c: &Ctx,
    bonds: &mut crate::bond_list::BondList,
    u: &[f64],
    sc: &[f32],
    rule: kernel::StretchRule,
    paths: Option<&(Vec<u8>, Vec<u8>)>,
) -> u64 {
    let Some((path_reg, path_irr)) = paths else {
        return kernel::break_only(c, bonds, u, sc, rule);
    };
    let (reg0, irr0) = {
        let (r, i) = bonds.intact_masks();
        (r.to_vec(), i.to_vec())
    };
    // Only the blocks that hold a path's bond can break one.
    let on_path = bonds.blocks_with_bits((path_reg, path_irr));
    let on_path_ctx = Ctx {
        only_blocks: Some(&on_path),
        ..*c
    };
    kernel::break_only(&on_path_ctx, bonds, u, sc, rule);
    let keep = |after: &[u8], before: &[u8], path: &[u8]| -> Vec<u8> {
        after
            .iter()
            .zip(before)
            .zip(path)
            .map(|((a, b), p)| a | (b & !p))
            .collect()
    };
    let (reg1, irr1) = bonds.intact_masks();
    let (reg, irr) = (keep(reg1, &reg0, path_reg), keep(irr1, &irr0, path_irr));
    let ones = |m: &[u8]| m.iter().map(|b| b.count_ones() as u64).sum::<u64>();
    let broken = ones(&reg0) + ones(&irr0) - ones(&reg) - ones(&irr);
    bonds.set_intact_masks(&reg, &irr);
    broken
}

/// The kernels' [`Ctx`] of a model's parts.
fn parts_ctx<'a>(p: &crate::model::ModelParts<'a>) -> Ctx<'a> {
    Ctx {
        dim: p.dim,
        positions: p.positions,
        positions_soa: p.positions_soa,
        volumes: p.volumes,
        block: p.block_ids,
        weight: p.weight,
        materials: p.materials,
        m: p.m,
        correction: p.correction,
        only_blocks: None,
    }
}

/// One ADR load step to the state at `t_end`: constrained components and loads (traction,
/// pressure) set at `t_end`, then (relax to equilibrium with [`relax`], break
/// over-stretched bonds) repeated until no bond breaks. The residual is ‖f‖ over free dofs
/// relative to the initial one ([`AdrSettings`]), or to the external force density's norm
/// over the free dofs when that is larger; velocities are zeroed afterwards
/// (quasi-static).
pub(crate) fn adr_load_step(
    m: &mut SolidModel,
    t_start: f64,
    t_end: f64,
) -> Result<SolidStepStats, SolidError> {
    m.set_load_time(t_end);
    let p = m.parts_mut();
    let p_is_newton = p.newton.is_some();
    let dim = p.dim;
    let ndof = p.u.len();
    // `lagged_breaking`: the bonds the last window's state (before this window's
    // prescribed displacements move) stretched beyond their critical stretch break now;
    // the window then relaxes once with the bonds as they are.
    let lagged = if p.lagged_breaking {
        break_on_paths(&parts_ctx(&p), p.bonds, p.u, p.sc, p.rule, p.crack_path)
    } else {
        0
    };
    p.constraints.apply(t_end, p.u, p.v);
    let fixed = p.constraints.mask(ndof);
    // Fictitious density from the bond-based equivalent stiffness (Kilic–Madenci).
    let bonds = &*p.bonds;
    // With `fluid_in_cracks`, the density follows the intact bonds (at least 1 % of the
    // whole family's): a particle a crack has nearly cut free is soft, and a density
    // from its whole family would relax it orders of magnitude slower than the rest.
    // The position-aware correction stiffens thin features (correction::stable).
    let stiff_of = |intact_only: bool| {
        bond_stiffness_sum(
            bonds.num_particles(),
            |i, f| {
                bonds.for_each(i, |b| {
                    if b.intact || !intact_only {
                        f(b.j, b.r0)
                    }
                })
            },
            p.volumes,
            |i| {
                let mat = &p.materials[p.block_ids[i] as usize];
                let scale = p.stiffness_ratio.map_or(1.0, |r| r[i]);
                scale
                    * if dim == 3 {
                        micromodulus_3d(mat.kappa + mat.mu, p.weight.horizon)
                    } else {
                        micromodulus_2d(mat.kappa + mat.mu, p.weight.horizon)
                    }
            },
        )
    };
    // (Newton reads the density only through plates.)
    let lam = if p_is_newton && p.plates.is_empty() {
        Vec::new()
    } else {
        let stiff_intact = p.fluid_in_cracks.then(|| stiff_of(true));
        let stiff = stiff_of(false);
        let stiff = match stiff_intact {
            Some(si) => si
                .iter()
                .zip(&stiff)
                .map(|(a, b)| a.max(0.01 * b))
                .collect(),
            None => stiff,
        };
        fictitious_density_lps(&stiff, dim)
    };
    let settings = AdrSettings {
        max_iterations: p.max_iterations as usize,
        tolerance: p.tolerance,
        ..AdrSettings::default()
    };
    let n = p.volumes.len();
    let mut theta = vec![0.0; n];
    let mut coef = vec![[0.0; 2]; n];
    // With external loads (body force, traction, pressure, a plate's force, pore pressure,
    // thermal strain) the residual scale is at least their norm over the free dofs: a
    // load step that changes little (a slowly rising pore pressure over many windows) then
    // converges to a fraction of the load instead of chasing round-off of its increment.
    // Without them the scale is ‖F(u⁰)‖ of each round, as `relax` takes it. The pore
    // pressure's and the thermal strain's share is the force they exert at u = 0.
    let plate_scale =
        (!p.plates.is_empty()).then(|| crate::plate::load_norm(p.plates, p.load_time, p.volumes));
    let c = parts_ctx(&p);
    let internal_scale = (p.pressure.iter().any(|&x| x != 0.0) || p.dtemp.is_some()).then(|| {
        let zero = Soa::from_aos(dim, &vec![0.0; ndof]);
        let mut f = vec![0.0; ndof];
        dilatation_and_coefficients(
            &c, p.bonds, &zero, p.pressure, p.dtemp, &mut theta, &mut coef,
        );
        kernel::force_only(&c, p.bonds, &zero, &coef, None, &mut f);
        free_norm(&f, &fixed)
    });
    let load_scale = [
        p.body.map(|b| free_norm(b, &fixed)),
        plate_scale,
        internal_scale,
    ]
    .into_iter()
    .flatten()
    .reduce(f64::hypot);
    let mut iterations = 0u64;
    let mut directed = 0u64;
    let mut u = std::mem::take(p.u);
    let mut v = vec![0.0; ndof];
    let mut last = None;
    let mut u_soa = Soa::default();
    let mut settled = false;
    // Rounds that may still break bonds relax to `coarse` only; the one that broke none is
    // relaxed on to the tolerance (`fine`) and checked again.
    let coarse = p.break_tolerance.filter(|&t| t > settings.tolerance);
    let mut fine = coarse.is_none();
    // After `max_break_rounds` rounds that broke bonds, one more round relaxes with the
    // bonds as they are and breaks none: the bonds still beyond their critical stretch
    // break in the next window, after the flow has seen this one's crack.
    let (cap, mut breaking_rounds, mut closing) = (p.max_break_rounds, 0u32, false);
    let crack_pressure = p.fluid_in_cracks && p.pressure.iter().any(|&x| x != 0.0);
    if p.lagged_breaking {
        directed += lagged;
        (closing, fine) = (true, true);
    }
    let mut newton = p.newton.map(|cache| {
        &mut *cache.0.get_or_insert_with(|| {
            let solver = crate::newton::NewtonSolver::new(p.bonds, dim);
            // A prescribed crack path: its band is eliminated last, so that a
            // window's broken bonds refactorise only the band's block.
            match p.crack_path {
                Some((reg, irr)) => solver.with_crack_band(p.bonds, (reg, irr)),
                None => solver,
            }
        })
    });
    let mut failure = None;
    let mut worst = None;
    for _ in 0..MAX_BREAK_ROUNDS {
        let bonds = &*p.bonds;
        let (pressure, dtemp) = (p.pressure, p.dtemp);
        // The water's push on the faces of the cracks of this round (a constant load while
        // the round relaxes: the bonds it acts across are fixed until the round breaks more).
        let round_body = crack_pressure.then(|| {
            let mut b = p.body.map_or_else(|| vec![0.0; ndof], <[f64]>::to_vec);
            crate::crack_pressure::add_crack_pressure(
                dim,
                p.positions,
                p.volumes,
                p.m,
                p.weight,
                bonds,
                pressure,
                &mut b,
            );
            b
        });
        let body = round_body.as_deref().or(p.body);
        let (plates, load_time, lam) = (p.plates, p.load_time, &lam);
        // `only`: the blocks of the dilatation pass and of the force pass (a Newton
        // Jacobian's columns near a crack), or every block.
        let mut force_on = |uu: &[f64], f: &mut [f64], only: Option<(&[bool], &[bool])>| {
            u_soa.assign(dim, uu);
            let (cd, cf) = match only {
                Some((d, r)) => (
                    Ctx {
                        only_blocks: Some(d),
                        ..c
                    },
                    Ctx {
                        only_blocks: Some(r),
                        ..c
                    },
                ),
                None => (c, c),
            };
            dilatation_and_coefficients(&cd, bonds, &u_soa, pressure, dtemp, &mut theta, &mut coef);
            kernel::force_only(&cf, bonds, &u_soa, &coef, body, f);
            crate::plate::apply(plates, dim, load_time, c.volumes, |dof| lam[dof], f);
        };
        let mut round_settings = settings;
        if let (false, Some(t)) = (fine, coarse) {
            round_settings.tolerance = t;
        }
        if let Some(load) = load_scale {
            let mut f0 = vec![0.0; ndof];
            force_on(&u, &mut f0, None);
            round_settings.force_scale = Some(load.max(free_norm(&f0, &fixed)));
        }
        let report = match newton.as_deref_mut() {
            Some(solver) => {
                let warm =
                    solver.warm_start((t_start, t_end), &fixed, bonds.intact_masks(), &mut u);
                let has_bond: Vec<bool> = (0..bonds.num_particles())
                    .map(|i| {
                        let mut any = false;
                        bonds.for_each(i, |b| any |= b.intact);
                        any
                    })
                    .collect();
                let settings = crate::newton::NewtonSettings {
                    max_iterations: round_settings.max_iterations,
                    tolerance: round_settings.tolerance,
                    force_scale: round_settings.force_scale,
                };
                let r = match solver.solve(
                    &mut u,
                    &fixed,
                    &has_bond,
                    bonds.intact_masks(),
                    &settings,
                    // Plates read every row: no restricted passes with them.
                    crate::newton::BlockRestrictedForce::new(
                        &mut force_on,
                        bonds,
                        plates.is_empty(),
                    ),
                ) {
                    Ok(r) => {
                        tracing::debug!(warm, "Newton load step");
                        if r.converged {
                            solver.remember((t_start, t_end), &fixed, bonds.intact_masks(), &u);
                        }
                        r
                    }
                    Err(e) => {
                        // Stop; the rounds' broken bonds are kept and counted below.
                        failure = Some(SolidError::from(e));
                        break;
                    }
                };
                crate::adr::AdrReport {
                    iterations: r.iterations,
                    residual: r.residual,
                    converged: r.converged,
                }
            }
            None => relax(
                &mut u,
                &mut v,
                lam,
                &fixed,
                &round_settings,
                &mut |uu: &[f64], f: &mut [f64]| force_on(uu, f, None),
            ),
        };
        iterations += report.iterations as u64;
        if !report.converged {
            let mut f = vec![0.0; ndof];
            force_on(&u, &mut f, None);
            let (i, r) = largest_residual(&f, &fixed, dim);
            let mut at = [0.0; 3];
            at[..dim].copy_from_slice(&p.positions[i * dim..(i + 1) * dim]);
            worst = Some((i, r, at));
        }
        last = Some(report);
        if closing {
            settled = true;
            break;
        }
        let broke = break_on_paths(&c, p.bonds, &u, p.sc, p.rule, p.crack_path);
        directed += broke;
        if broke == 0 {
            if fine {
                settled = true;
                break;
            }
            fine = true;
        } else {
            fine = coarse.is_none();
            breaking_rounds += 1;
            if cap.is_some_and(|c| breaking_rounds >= c) {
                (closing, fine) = (true, true);
            }
        }
    }
    // The bonds the next window breaks at its start (lagged, or beyond the rounds' cap):
    // counted on a copy of the masks, which stay as they are.
    let pending_breaks = if closing && failure.is_none() {
        let (reg, irr) = {
            let (r, i) = p.bonds.intact_masks();
            (r.to_vec(), i.to_vec())
        };
        let n = break_on_paths(&c, p.bonds, &u, p.sc, p.rule, p.crack_path);
        p.bonds.set_intact_masks(&reg, &irr);
        n / 2
    } else {
        0
    };
    *p.u = u;
    p.v.iter_mut().for_each(|x| *x = 0.0);
    p.constraints.apply(t_end, p.u, p.v);
    let newly_broken = m.finish_load_step(directed);
    m.evaluate_forces();
    if let Some(e) = failure {
        return Err(e);
    }
    let report = last.expect("at least one round");
    if !report.converged {
        let (particle, worst_force, position) = worst.unwrap_or((0, f64::NAN, [f64::NAN; 3]));
        return Err(SolidError::NotConverged {
            solver: if p_is_newton { "Newton" } else { "ADR" },
            iterations,
            residual: report.residual,
            particle,
            position,
            worst_force,
        });
    }
    if !settled {
        return Err(SolidError::BreakingDidNotSettle {
            rounds: MAX_BREAK_ROUNDS,
        });
    }
    Ok(SolidStepStats {
        substeps: 1,
        newly_broken,
        iterations,
        pending_breaks,
    })
}

/// The particle with the largest out-of-balance force density over the free dofs of `f`
/// (`dim` per particle), and that magnitude: where a load step that did not converge is
/// stuck. NaN counts as the largest.
fn largest_residual(f: &[f64], fixed: &[bool], dim: usize) -> (usize, f64) {
    let mut worst = (0, -1.0f64);
    for (i, (fi, xi)) in f.chunks(dim).zip(fixed.chunks(dim)).enumerate() {
        let r = fi
            .iter()
            .zip(xi)
            .filter(|(_, &held)| !held)
            .map(|(x, _)| x * x)
            .sum::<f64>()
            .sqrt();
        if r.is_nan() {
            return (i, r);
        }
        if r > worst.1 {
            worst = (i, r);
        }
    }
    worst
}
