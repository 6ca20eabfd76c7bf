//! Newton iteration and step control of the coupled (p, T, X) system (`newton` has the
//! system itself).
//!
//! Newton (tolerance `tol` = `time.newton_tolerance`, default 1e-10): every field f has
//! the scale `s_f = max_i |u_i| + floor` of the current iterate (floors 1 Pa and 1 K; X,
//! whose natural range is [0, 1], has 1 + max X). After at least one iteration a step has
//! converged when, for every field, the last update `max_i |δu_i|` or the Jacobi-scaled
//! residual `max_i |R_i / J_ii|` (the correction still to come) is below `tol · s_f`.
//! Updates are projected on what the exact step allows: X stays in `[X_KEEP · X, X_old]`
//! (the rate is ≥ 0 and vanishes at X = 0, so `0 < X_new ≤ X_old`; an iteration that
//! would cross 0 only moves towards it) and T may at most halve per iteration. A solve
//! fails (and the step is retried with Δt/2) when the iteration limit is hit, the scaled
//! update has not decreased over two iterations (from the fourth on), a value is not
//! finite or the LU factorisation fails.
//!
//! Step control (with `[reaction]`; Δt in `[min_step, max_step]`, landing on the window
//! end, a remainder below 1.5 Δt split in two equal steps):
//! - before a step, from the rates at its start: `Δt λ_i ≤ 0.25` with the growth rate of
//!   the local adiabatic runaway `λ_i = (q̇ Σρ∫N_i / C_i) ∂S/∂T − ∂S/∂X` (where positive;
//!   the thermal part not at Dirichlet nodes): backward Euler of a growing mode needs
//!   `Δt λ < 1` at the end of the step, and the runaway doubles λ within `1/(2λ)`; and the
//!   predicted consumption `Δt S_i ≤ 0.2`;
//! - after a converged step, its timing error: backward Euler takes the rate at the end of
//!   the step for the whole step, which shifts a node's reaction progress in time by about
//!   `δt_i = (Δt |S_end − S_start| / 2) / v_i`, with the rate scale `v_i = max(S_start,
//!   S_end)` for the consumption and `max(a S_max, |ΔT_i|/Δt)` for the heating
//!   (`a = q̇ Σρ∫N_i / C_i`, times `a` on top; so a node heated by conduction counts by its
//!   reaction's share). A node whose reaction consumes less than 1e-3 of X, or heats it by
//!   less than 1e-3 R T²/E, in the step has those as its scales instead. The error
//!   `e = max_i δt_i / (tol_r t)`, with
//!   `tol_r` = `time.reaction_tolerance` (default 2e-5) and t the model time (from 0): a
//!   step above 1 is rejected and retried with `Δt · max(0.2, 0.9/√e)` (not below
//!   `min_step`, where it is accepted); the next step is `Δt · min(step_growth, 0.9/√e)`
//!   (no growth after a Newton failure or a solve that took more than half of
//!   `max_newton_iterations`).
//!
//! Bounding each step's shift by a fraction of the time elapsed (error per step, not per
//! unit step) makes the induction, where most of the time passes, accurate (an adiabatic
//! explosion at `t_i` gets `δt/t_i ≈ (π/2) sqrt(tol_r/2)`, 0.5 % by default, in about
//! `π / sqrt(2 tol_r)` steps), while the runaway and burn-out, short against the time
//! elapsed, are stepped by the predictive limits alone. Without reaction `e = 0`: steps
//! grow by `step_growth` up to `max_step`. So a quiet heat-up takes long steps, ignition
//! follows its own time scale `1/λ`, and steps grow again after burn-out, with the default
//! settings.

use crate::model::FlowModel;
use crate::newton::Field;
use crate::{FlowError, FlowStepStats};
use std::time::Instant;

/// Largest `Δt λ` of the local runaway growth rate before a step.
const GROWTH_LIMIT: f64 = 0.25;
/// Consumption per step (of X) and reaction heating per step (in R T²/E) below which a
/// node's reaction counts as insignificant in the error estimate.
const SIGNIFICANT_DX: f64 = 1e-3;
const SIGNIFICANT_DT: f64 = 1e-3;
/// Largest predicted consumption `Δt S` per step.
const MAX_PREDICTED_DX: f64 = 0.2;
/// Safety factor of the error controller.
const SAFETY: f64 = 0.9;
/// Smallest step factor of the error controller.
const MIN_FACTOR: f64 = 0.2;
/// An iteration moves X at most to this fraction of its value towards 0.
const X_KEEP: f64 = 0.01;
/// Scale floors of the Newton tests: Pa, K.
const P_FLOOR: f64 = 1.0;
const T_FLOOR: f64 = 1.0;

impl FlowModel {
    /// The rates at the current state into `s_start`, and the largest sub-step the
    /// predictive limits allow (infinite without reaction or where nothing reacts).
    fn reaction_step_limit(&mut self) -> f64 {
        let state = &self.state;
        let Some(c) = self.cache.coupled.as_mut() else {
            return f64::INFINITY;
        };
        let Some(rate) = c.rate else {
            return f64::INFINITY;
        };
        let (p, x) = (&state.pressure, state.field(Field::X));
        let temp = state.temperature.as_deref();
        let st = c.slot(Field::T);
        let mut limit = f64::INFINITY;
        for i in 0..c.nn {
            let e = rate.eval(p[i], temp.map_or(c.t_fixed, |t| t[i]), x[i]);
            c.s_start[i] = e.s;
            let a = match (temp, st) {
                (Some(_), Some(st)) if !c.dirichlet[st * c.nn + i] => c.heat_coef[i] / c.cap[i],
                _ => 0.0,
            };
            let lambda = a * e.ds_dt - e.ds_dx;
            if lambda > 0.0 {
                limit = limit.min(GROWTH_LIMIT / lambda);
            }
            if e.s > 0.0 {
                limit = limit.min(MAX_PREDICTED_DX / e.s);
            }
        }
        limit
    }

    /// Normalised local error of the reaction terms of the step `[t_new − dt, t_new]` just
    /// solved (0 without reaction); see the module documentation.
    fn reaction_error(&self, dt: f64, t_new: f64) -> f64 {
        let Some(c) = self.cache.coupled.as_ref() else {
            return 0.0;
        };
        let Some(rate) = c.rate else {
            return 0.0;
        };
        let allowed = self.par.reaction_tol * t_new.max(dt);
        let temp = self.state.temperature.as_deref();
        let nn = c.nn;
        let st = c.slot(Field::T);
        let mut lag: f64 = 0.0;
        for i in 0..nn {
            let (s0, s1) = (c.s_start[i], c.s_node[i]);
            let ds = (s1 - s0).abs();
            if ds == 0.0 {
                continue;
            }
            let s_max = s0.max(s1);
            // The shift in time of the consumption, then of the heating.
            let ex = 0.5 * dt * ds;
            let mut node = ex / s_max.max(SIGNIFICANT_DX / dt);
            if let (Some(t), Some(st)) = (temp, st) {
                let a = (c.heat_coef[i] / c.cap[i]).abs();
                if a > 0.0 {
                    let theta = if rate.e_over_r > 0.0 {
                        t[i] * t[i] / rate.e_over_r
                    } else {
                        t[i]
                    };
                    let dtemp = (t[i] - c.u_old[st * nn + i]).abs() / dt;
                    let v = (a * s_max).max(dtemp).max(SIGNIFICANT_DT * theta / dt);
                    node = node.max(a * ex / v);
                }
            }
            lag = lag.max(node);
        }
        if lag.is_finite() {
            lag / allowed
        } else {
            f64::INFINITY
        }
    }

    /// Test-only: records `(t, max T)` of an accepted step.
    #[cfg(test)]
    fn push_trace(&mut self, t: f64) {
        let t_max = self
            .state
            .temperature
            .as_deref()
            .map_or(f64::NAN, |v| v.iter().copied().fold(f64::MIN, f64::max));
        if let Some(c) = self.cache.coupled.as_mut() {
            c.trace.push((t, t_max));
        }
    }

    /// Puts the unknowns back to the start of the step.
    fn restore_step_start(&mut self) {
        let c = self.cache.coupled.as_ref().expect("coupled mode");
        let nn = c.nn;
        for (s, &f) in c.fields.iter().enumerate() {
            self.state
                .field_mut(f)
                .copy_from_slice(&c.u_old[s * nn..(s + 1) * nn]);
        }
    }

    /// One backward-Euler Newton solve from the current state (time `t_old`) to `t_new`
    /// with `dt`. `Ok(Ok(iterations))`: converged; `Ok(Err(reason))`: no convergence (the
    /// state is restored).
    fn newton_step(
        &mut self,
        t_old: f64,
        t_new: f64,
        dt: f64,
        stats: &mut FlowStepStats,
    ) -> Result<Result<u32, String>, FlowError> {
        let t_asm = Instant::now();
        if self.cache.k_full_version != self.cache.perm_version {
            self.assemble_stiffness();
        }
        // The start of the step, before the boundary values move to `t_new`.
        {
            let c = self.cache.coupled.as_mut().expect("coupled mode");
            let nn = c.nn;
            for (s, &f) in c.fields.iter().enumerate() {
                c.u_old[s * nn..(s + 1) * nn].copy_from_slice(self.state.field(f));
            }
        }
        self.update_load(t_new);
        let inv_dt = 1.0 / dt;
        let tol = self.par.newton_tol;
        let max_it = self.par.max_newton;
        let k = &mut self.cache;
        let state = &mut self.state;
        let c = k.coupled.as_mut().expect("coupled mode");
        let nn = c.nn;
        c.update_thermal(
            &self.par.bcs,
            t_old,
            t_new,
            state.temperature.as_deref_mut(),
        );
        stats.assembly_seconds += t_asm.elapsed().as_secs_f64();
        let nf = c.fields.len();
        let mut last_update: Option<Vec<f64>> = None;
        // Scaled update norms `max_f max_i |δu_i| / s_f` of the iterations.
        let mut norms: Vec<f64> = Vec::new();
        let mut it = 0;
        let outcome = loop {
            let t_asm = Instant::now();
            c.assemble(
                &k.pattern, &k.k_full, &k.m_full, &k.f_full, &k.lumped, inv_dt, true, state,
            );
            let res = c.jacobi_residual();
            let scale: Vec<f64> = c
                .fields
                .iter()
                .map(|&f| {
                    let m = state.field(f).iter().fold(0.0f64, |m, u| m.max(u.abs()));
                    m + match f {
                        Field::P => P_FLOOR,
                        Field::T => T_FLOOR,
                        Field::X => 1.0,
                    }
                })
                .collect();
            stats.assembly_seconds += t_asm.elapsed().as_secs_f64();
            if res.iter().chain(&scale).any(|v| !v.is_finite()) {
                break Err("non-finite residual".to_string());
            }
            if it > 0 {
                let res_ok = res.iter().zip(&scale).all(|(r, s)| *r <= tol * s);
                let upd_ok = last_update
                    .as_ref()
                    .is_some_and(|d| d.iter().zip(&scale).all(|(d, s)| *d <= tol * s));
                if res_ok || upd_ok {
                    break Ok(it);
                }
            }
            if it >= 4 && norms[it as usize - 1] >= norms[it as usize - 3] {
                break Err(format!(
                    "Newton stalls: scaled updates {:?}",
                    &norms[it as usize - 3..]
                ));
            }
            if it >= max_it {
                break Err(format!(
                    "no convergence in {max_it} Newton iterations (scaled residuals {:?})",
                    res.iter()
                        .zip(&scale)
                        .map(|(r, s)| r / s)
                        .collect::<Vec<_>>()
                ));
            }
            let t_fac = Instant::now();
            let fac = c.lu.factorise(&c.values);
            stats.factorisation_seconds += t_fac.elapsed().as_secs_f64();
            if let Err(e) = fac {
                break Err(e.to_string());
            }
            stats.factorisations += 1;
            let t_sol = Instant::now();
            for (d, r) in c.du.iter_mut().zip(&c.res) {
                *d = -r;
            }
            c.lu.solve_in_place(&mut c.du)?;
            stats.solve_seconds += t_sol.elapsed().as_secs_f64();
            stats.solves += 1;
            let mut upd = vec![0.0f64; nf];
            for (s, &f) in c.fields.iter().enumerate() {
                let du = &c.du[s * nn..(s + 1) * nn];
                let u_old = &c.u_old[s * nn..(s + 1) * nn];
                for ((u, &d), &uo) in state.field_mut(f).iter_mut().zip(du).zip(u_old) {
                    let new = match f {
                        Field::P => *u + d,
                        Field::T => (*u + d).max(0.5 * *u),
                        Field::X => (*u + d).min(uo).max(X_KEEP * *u),
                    };
                    let applied = new - *u;
                    *u = new;
                    upd[s] = if applied.is_nan() {
                        f64::INFINITY
                    } else {
                        upd[s].max(applied.abs())
                    };
                }
            }
            norms.push(
                upd.iter()
                    .zip(&scale)
                    .fold(0.0f64, |m, (d, s)| m.max(d / s)),
            );
            last_update = Some(upd);
            it += 1;
            stats.newton_iterations += 1;
        };
        match &outcome {
            Ok(_) => {
                k.p_old.copy_from_slice(&c.u_old[..nn]);
                k.last_inv_dt = inv_dt;
            }
            Err(_) => self.restore_step_start(),
        }
        Ok(outcome)
    }

    /// Adaptive Newton sub-stepping over `[t_start, t_end]` (see the module
    /// documentation): the first trial step is the last one proposed (or `max_step`, or
    /// the window), limited by the reaction's time scale, cut on failure down to
    /// `min_step` (default 1e-9 of the window), grown after success up to `max_step`, and
    /// the last step lands exactly on `t_end`. Accepted steps add to the heat budget.
    pub(crate) fn advance_coupled(
        &mut self,
        t_start: f64,
        t_end: f64,
    ) -> Result<FlowStepStats, FlowError> {
        let span = t_end - t_start;
        let max_h = self.par.max_step.unwrap_or(span);
        let min_h = self.par.min_step.unwrap_or(1e-9 * span).min(max_h);
        let growth = self.par.growth;
        let slow = self.par.max_newton / 2;
        let end_tol = 1e-12 * span.abs().max(t_end.abs());
        let mut h = self.state.next_step.unwrap_or(max_h).min(max_h);
        let mut t = t_start;
        let mut stats = FlowStepStats::default();
        let mut after_failure = false;
        loop {
            let h_try = h.min(self.reaction_step_limit()).max(min_h);
            let remaining = t_end - t;
            let (dt, t_new, last) = if t + h_try >= t_end - end_tol {
                (remaining, t_end, true)
            } else if remaining < 1.5 * h_try {
                (0.5 * remaining, t + 0.5 * remaining, false)
            } else {
                (h_try, t + h_try, false)
            };
            match self.newton_step(t, t_new, dt, &mut stats)? {
                Err(reason) => {
                    stats.rejected_steps += 1;
                    after_failure = true;
                    h = 0.5 * dt;
                    if h < min_h {
                        return Err(FlowError::StepFailed {
                            time: t,
                            dt,
                            reason,
                        });
                    }
                }
                Ok(iterations) => {
                    let err = self.reaction_error(dt, t_new);
                    let lte_factor = if err > 0.0 {
                        SAFETY / err.sqrt()
                    } else {
                        f64::INFINITY
                    };
                    if err > 1.0 && dt > min_h {
                        self.restore_step_start();
                        stats.rejected_steps += 1;
                        h = (dt * lte_factor.max(MIN_FACTOR)).max(min_h);
                        continue;
                    }
                    self.account_heat(dt, t_new);
                    #[cfg(test)]
                    self.push_trace(t_new);
                    stats.substeps += 1;
                    t = t_new;
                    let grow = if iterations > slow || after_failure {
                        1.0
                    } else {
                        growth
                    };
                    after_failure = false;
                    h = (h_try * grow)
                        .min(dt * lte_factor.max(MIN_FACTOR))
                        .min(max_h);
                    if last {
                        break;
                    }
                }
            }
        }
        self.state.next_step = Some(h);
        Ok(stats)
    }
}
