//! The coupled (p, T, X) system: block pattern, residual and analytic Jacobian, Newton with
//! step-size control.
//!
//! Unknowns are stored field by field: `u = [p (nn), T (nn, with [thermal]), X (nn, with
//! [reaction])]`. Residuals (per node `i`, lumped volume `m_i = ∫ N_i`):
//!
//! ```text
//! R_p = S_s M (p − p_old)/Δt + K_p p − f_p(t) − β m_i S_i
//! R_T = ρC_p M (T − T_old)/Δt + (K_κ + H_robin) T − f_T(t) − q̇ (Σρ∫N_i) S_i
//! R_X = m_i ((X − X_old)/Δt + S_i)
//! ```
//!
//! with consistent mass M, stiffness K, and the reaction terms lumped to the nodes (so the
//! reaction couples the blocks only through their diagonals). Dirichlet rows are replaced by
//! identity rows with zero residual (the values are imposed before the iteration); the
//! unmasked residual is kept: it gives the consistent boundary reactions (fluxes).
//!
//! Convergence (tolerance `tol`, default 1e-8): after each evaluation, for every field f,
//! the Jacobi-scaled residual `max_i |R_i / J_ii|` and the last update `max_i |δu_i|` are
//! compared with `tol · (max_i |u_i| + 1)` (units of the field: Pa, K, -). The step has
//! converged when the scaled residual or the last update is below it for every field.
//! It fails (and is retried with Δt/2) when the iteration limit is hit, a value is not
//! finite, the LU factorisation fails, or X leaves [−1e-6, 1 + 1e-6].

use crate::chemistry::Rate;
use crate::config::{BcField, BcKind, FlowConfig};
use crate::model::{Bc, FlowModel, FlowState};
use crate::solver::LuSolver;
use crate::{assembly::Pattern, FlowError, FlowStepStats};
use mesh::Mesh;
use std::time::Instant;

/// Tolerance on X outside [0, 1] before a step is rejected.
const X_BOUND_TOL: f64 = 1e-6;

/// A field of the coupled system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Field {
    P,
    T,
    X,
}

/// The coupled Newton system: its pattern and constant matrices (rebuildable from the
/// parameters and the mesh) and its scratch. The unknowns themselves live in the model's
/// [`FlowState`] (pressure, temperature, mass fraction), once.
#[derive(Debug)]
pub(crate) struct Coupled {
    pub(crate) fields: Vec<Field>,
    nn: usize,
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) col_ptr: Vec<usize>,
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) row_idx: Vec<usize>,
    /// Per field slot with a full block (p, T): node-pattern position → coupled position.
    block_map: Vec<Vec<usize>>,
    /// `diag[g * F + f][i]`: position of (row (g, i), column (f, i)).
    diag: Vec<Vec<usize>>,
    dirichlet: Vec<bool>,
    dirichlet_positions: Vec<usize>,
    pub(crate) values: Vec<f64>,
    pub(crate) res: Vec<f64>,
    res_full: Vec<f64>,
    du: Vec<f64>,
    /// The unknowns at the start of the current step, field by field (scratch).
    pub(crate) u_old: Vec<f64>,
    lu: LuSolver,
    pub(crate) rate: Option<Rate>,
    beta: f64,
    qdot: f64,
    kt_full: Vec<f64>,
    mt_full: Vec<f64>,
    rho_lumped: Vec<f64>,
    f_t: Vec<f64>,
    t_fixed: f64,
}

impl Coupled {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        cfg: &FlowConfig,
        mesh: &Mesh,
        pattern: &Pattern,
        p_dirichlet: &[bool],
        t_dirichlet: &[bool],
        kt_full: Vec<f64>,
        mt_full: Vec<f64>,
        rho_lumped: Vec<f64>,
    ) -> Result<Coupled, FlowError> {
        let nn = mesh.num_nodes();
        let mut fields = vec![Field::P];
        if cfg.thermal.is_some() {
            fields.push(Field::T);
        }
        if cfg.reaction.is_some() {
            fields.push(Field::X);
        }
        let nf = fields.len();
        let full = |f: Field| f != Field::X;
        let mut col_ptr = Vec::with_capacity(nf * nn + 1);
        let mut row_idx = Vec::new();
        let mut block_map: Vec<Vec<usize>> = fields
            .iter()
            .map(|&f| {
                if full(f) {
                    vec![0; pattern.nnz()]
                } else {
                    vec![]
                }
            })
            .collect();
        let mut diag = vec![vec![0usize; nn]; nf * nf];
        col_ptr.push(0);
        for (fi, &f) in fields.iter().enumerate() {
            for j in 0..nn {
                for gi in 0..nf {
                    if gi == fi && full(f) {
                        for pos in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                            let i = pattern.row_idx[pos];
                            block_map[fi][pos] = row_idx.len();
                            if i == j {
                                diag[gi * nf + fi][j] = row_idx.len();
                            }
                            row_idx.push(gi * nn + i);
                        }
                    } else {
                        diag[gi * nf + fi][j] = row_idx.len();
                        row_idx.push(gi * nn + j);
                    }
                }
                col_ptr.push(row_idx.len());
            }
        }
        let mut dirichlet = vec![false; nf * nn];
        for (fi, &f) in fields.iter().enumerate() {
            for i in 0..nn {
                dirichlet[fi * nn + i] = match f {
                    Field::P => p_dirichlet[i],
                    Field::T => t_dirichlet[i],
                    Field::X => false,
                };
            }
        }
        let dirichlet_positions = row_idx
            .iter()
            .enumerate()
            .filter(|(_, &r)| dirichlet[r])
            .map(|(k, _)| k)
            .collect();
        let n = nf * nn;
        let lu = LuSolver::new(n, col_ptr.clone(), row_idx.clone())?;
        let nnz = row_idx.len();
        let (beta, qdot) = cfg
            .reaction
            .as_ref()
            .map_or((0.0, 0.0), |r| (r.gas_generation, r.heat_of_reaction));
        Ok(Coupled {
            fields,
            nn,
            col_ptr,
            row_idx,
            block_map,
            diag,
            dirichlet,
            dirichlet_positions,
            values: vec![0.0; nnz],
            res: vec![0.0; n],
            res_full: vec![0.0; n],
            du: vec![0.0; n],
            u_old: vec![0.0; n],
            lu,
            rate: cfg.reaction.as_ref().map(Rate::from_config),
            beta,
            qdot,
            f_t: vec![0.0; if kt_full.is_empty() { 0 } else { nn }],
            kt_full,
            mt_full,
            rho_lumped,
            t_fixed: cfg.initial.temperature.unwrap_or(0.0),
        })
    }

    fn slot(&self, f: Field) -> Option<usize> {
        self.fields.iter().position(|&g| g == f)
    }

    /// Unmasked residual of field `f` at node `i` (the boundary inflow there).
    pub(crate) fn reaction(&self, f: Field, i: usize) -> f64 {
        self.slot(f).map_or(0.0, |s| self.res_full[s * self.nn + i])
    }

    /// Thermal boundary loads at time `t`, and Dirichlet temperatures into `temp`.
    fn update_thermal(&mut self, bcs: &[Bc], t: f64, temp: Option<&mut [f64]>) {
        let Some(temp) = temp else {
            return;
        };
        self.f_t.fill(0.0);
        for b in bcs.iter().filter(|b| b.field == BcField::Temperature) {
            let v = b.value.at(t);
            match b.kind {
                BcKind::TotalFlux => {
                    for &(n, w) in &b.load {
                        self.f_t[n] += v / b.measure * w;
                    }
                }
                BcKind::Robin => {
                    for &(n, w) in &b.load {
                        self.f_t[n] += b.h * v * w;
                    }
                }
                BcKind::Dirichlet => {
                    for &n in &b.owned_nodes {
                        temp[n] = v;
                    }
                }
                BcKind::Natural => {}
            }
        }
    }

    /// Residual and Jacobian at the state's unknowns (pressure data from the model).
    /// `mask`: replace Dirichlet rows by identity rows (the unmasked residual is kept in
    /// `res_full`).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn assemble(
        &mut self,
        pattern: &Pattern,
        k_full: &[f64],
        m_full: &[f64],
        f_full: &[f64],
        lumped: &[f64],
        inv_dt: f64,
        mask: bool,
        state: &FlowState,
    ) {
        let nn = self.nn;
        let nf = self.fields.len();
        let u_of = |s: usize| state.field(self.fields[s]);
        self.values.fill(0.0);
        self.res.fill(0.0);
        // Diffusion + storage blocks.
        for (s, &f) in self.fields.iter().enumerate() {
            let (k, m, load) = match f {
                Field::P => (k_full, m_full, f_full),
                Field::T => (&self.kt_full[..], &self.mt_full[..], &self.f_t[..]),
                Field::X => continue,
            };
            let (u, u_old) = (u_of(s), &self.u_old[s * nn..(s + 1) * nn]);
            let res = &mut self.res[s * nn..(s + 1) * nn];
            for j in 0..nn {
                for pos in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                    let i = pattern.row_idx[pos];
                    let a = k[pos] + inv_dt * m[pos];
                    res[i] += a * u[j] - inv_dt * m[pos] * u_old[j];
                    self.values[self.block_map[s][pos]] += a;
                }
            }
            for i in 0..nn {
                res[i] -= load[i];
            }
        }
        // Reaction (lumped at the nodes).
        if let Some(rate) = self.rate {
            let sp = 0;
            let st = self.slot(Field::T);
            let sx = self.slot(Field::X).expect("reaction has X");
            for i in 0..nn {
                let t = st.map_or(self.t_fixed, |s| u_of(s)[i]);
                let x = u_of(sx)[i];
                let e = rate.eval(u_of(sp)[i], t, x);
                let m = lumped[i];
                let d = [e.ds_dp, e.ds_dt, e.ds_dx];
                let cols = [Some(sp), st, Some(sx)];
                // Row p.
                let c = self.beta * m;
                if c != 0.0 {
                    self.res[sp * nn + i] -= c * e.s;
                    for (col, dv) in cols.iter().zip(d) {
                        if let Some(col) = col {
                            self.values[self.diag[sp * nf + col][i]] -= c * dv;
                        }
                    }
                }
                // Row T.
                if let Some(st) = st {
                    let c = self.qdot * self.rho_lumped[i];
                    self.res[st * nn + i] -= c * e.s;
                    for (col, dv) in cols.iter().zip(d) {
                        if let Some(col) = col {
                            self.values[self.diag[st * nf + col][i]] -= c * dv;
                        }
                    }
                }
                // Row X.
                let x_old = self.u_old[sx * nn + i];
                self.res[sx * nn + i] = m * ((x - x_old) * inv_dt + e.s);
                self.values[self.diag[sx * nf + sx][i]] += m * inv_dt;
                for (col, dv) in cols.iter().zip(d) {
                    if let Some(col) = col {
                        self.values[self.diag[sx * nf + col][i]] += m * dv;
                    }
                }
            }
        }
        self.res_full.copy_from_slice(&self.res);
        if mask {
            for &pos in &self.dirichlet_positions {
                self.values[pos] = 0.0;
            }
            for k in 0..nf * nn {
                if self.dirichlet[k] {
                    self.res[k] = 0.0;
                    let s = k / nn;
                    self.values[self.diag[s * nf + s][k % nn]] = 1.0;
                }
            }
        }
    }

    /// Per field: `(max |R_i/J_ii|, max |u_i| + 1)`.
    fn scaled_residual(&self, state: &FlowState) -> Vec<(f64, f64)> {
        let nn = self.nn;
        let nf = self.fields.len();
        (0..nf)
            .map(|s| {
                let us = state.field(self.fields[s]);
                let mut r: f64 = 0.0;
                let mut u: f64 = 0.0;
                for i in 0..nn {
                    let jii = self.values[self.diag[s * nf + s][i]].abs();
                    let ri = self.res[s * nn + i];
                    let v = if jii > 0.0 { ri.abs() / jii } else { ri.abs() };
                    r = if v.is_nan() { f64::INFINITY } else { r.max(v) };
                    u = u.max(us[i].abs());
                }
                (r, u + 1.0)
            })
            .collect()
    }
}

impl FlowModel {
    /// Assembles the coupled residual/Jacobian at the current state (for tests).
    #[cfg(test)]
    pub(crate) fn assemble_coupled(&mut self, inv_dt: f64, mask: bool) {
        if self.cache.k_full_version != self.cache.perm_version {
            self.assemble_stiffness();
        }
        let k = &mut self.cache;
        let c = k.coupled.as_mut().expect("coupled");
        c.assemble(
            &k.pattern,
            &k.k_full,
            &k.m_full,
            &k.f_full,
            &k.lumped,
            inv_dt,
            mask,
            &self.state,
        );
    }

    /// Test-only: unknown `k` of the coupled system (field by field, as the Jacobian's
    /// columns), in the state.
    #[cfg(test)]
    pub(crate) fn coupled_unknown(&mut self, k: usize) -> &mut f64 {
        let c = self.cache.coupled.as_ref().expect("coupled");
        let f = c.fields[k / c.nn];
        let nn = c.nn;
        &mut self.state.field_mut(f)[k % nn]
    }

    /// One backward-Euler Newton step from the current state to `t_new` with `dt`.
    /// `Ok(Err(reason))`: no convergence (the state is restored).
    fn newton_step(
        &mut self,
        t_new: f64,
        dt: f64,
        stats: &mut FlowStepStats,
    ) -> Result<Result<(), String>, FlowError> {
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
        c.update_thermal(&self.par.bcs, t_new, state.temperature.as_deref_mut());
        stats.assembly_seconds += t_asm.elapsed().as_secs_f64();
        let nf = c.fields.len();
        let mut last_update: Option<Vec<f64>> = None;
        let mut it = 0;
        let outcome = loop {
            let t_asm = Instant::now();
            c.assemble(
                &k.pattern, &k.k_full, &k.m_full, &k.f_full, &k.lumped, inv_dt, true, state,
            );
            let scaled = c.scaled_residual(state);
            stats.assembly_seconds += t_asm.elapsed().as_secs_f64();
            if scaled.iter().any(|(r, u)| !r.is_finite() || !u.is_finite()) {
                break Err("non-finite residual".to_string());
            }
            let res_ok = scaled.iter().all(|&(r, u)| r <= tol * u);
            let upd_ok = last_update
                .as_ref()
                .is_some_and(|d| d.iter().zip(&scaled).all(|(&d, &(_, u))| d <= tol * u));
            if res_ok || upd_ok {
                break Ok(());
            }
            if it >= max_it {
                break Err(format!(
                    "no convergence in {max_it} Newton iterations (scaled residuals {:?})",
                    scaled.iter().map(|(r, u)| r / u).collect::<Vec<_>>()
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
                for (u, d) in state.field_mut(f).iter_mut().zip(du) {
                    *u += d;
                    upd[s] = if d.is_nan() {
                        f64::INFINITY
                    } else {
                        upd[s].max(d.abs())
                    };
                }
            }
            last_update = Some(upd);
            it += 1;
            stats.newton_iterations += 1;
        };
        let outcome = outcome.and_then(|()| match &state.mass_fraction {
            Some(x) => match x
                .iter()
                .position(|&x| !(-X_BOUND_TOL..=1.0 + X_BOUND_TOL).contains(&x))
            {
                Some(i) => Err(format!("X = {} at node {i} left [0, 1]", x[i])),
                None => Ok(()),
            },
            None => Ok(()),
        });
        match outcome {
            Ok(()) => {
                k.p_old.copy_from_slice(&c.u_old[..nn]);
                k.last_inv_dt = inv_dt;
            }
            Err(_) => {
                for (s, &f) in c.fields.iter().enumerate() {
                    state
                        .field_mut(f)
                        .copy_from_slice(&c.u_old[s * nn..(s + 1) * nn]);
                }
            }
        }
        Ok(outcome)
    }

    /// Adaptive Newton sub-stepping over `[t_start, t_end]` (see the module documentation):
    /// the first trial step is the last accepted one (or `max_step`, or the window), cut in
    /// half on failure down to `min_step` (default 1e-9 of the window), grown by
    /// `step_growth` after success up to `max_step`, and the last step lands exactly on
    /// `t_end`.
    pub(crate) fn advance_coupled(
        &mut self,
        t_start: f64,
        t_end: f64,
    ) -> Result<FlowStepStats, FlowError> {
        let span = t_end - t_start;
        let max_h = self.par.max_step.unwrap_or(span);
        let min_h = self.par.min_step.unwrap_or(1e-9 * span).min(max_h);
        let growth = self.par.growth;
        let mut h = self.state.next_step.unwrap_or(max_h).min(max_h);
        let mut t = t_start;
        let mut stats = FlowStepStats::default();
        loop {
            let remaining = t_end - t;
            let last = t + h >= t_end - 1e-12 * span.abs().max(t_end.abs());
            let (dt, t_new) = if last { (remaining, t_end) } else { (h, t + h) };
            match self.newton_step(t_new, dt, &mut stats)? {
                Ok(()) => {
                    stats.substeps += 1;
                    t = t_new;
                    if last {
                        break;
                    }
                    h = (h * growth).min(max_h);
                }
                Err(reason) => {
                    stats.rejected_steps += 1;
                    h = 0.5 * dt;
                    if h < min_h {
                        return Err(FlowError::StepFailed {
                            time: t,
                            dt,
                            reason,
                        });
                    }
                }
            }
        }
        self.state.next_step = Some(h);
        Ok(stats)
    }
}
