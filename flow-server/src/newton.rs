//! The coupled (p, T, X) system: block pattern, residual and analytic Jacobian; the
//! Newton iteration and the step control are in `stepping`.
//!
//! Unknowns are stored field by field: `u = [p (nn), T (nn, with [thermal]), X (nn, with
//! [reaction])]`. Residuals (per node `i`, lumped volume `m_i = ∫ N_i`):
//!
//! ```text
//! R_p = S_s M (p − p_old)/Δt + K_p p − f_p(t) − β (Σ_r ∫N_i) S_i
//! R_T = C_i (T_i − T_old,i)/Δt + (K_κ + H_robin) T − f_T(t) − Q_i − q̇ (Σ_r ρ∫N_i) S_i
//! R_X = m_i ((X − X_old)/Δt + S_i)
//! ```
//!
//! where Σ_r runs over the reactive cells around node i (a node without one has S_i = 0),
//! with the consistent storage mass M and stiffness K of the pressure, the lumped
//! (row-sum) heat capacity `C_i = Σ_cells ρC_p ∫ N_i`, the heat source
//! `Q_i = Σ_cells (1/Δt) ∫_step q''' dt ∫ N_i`, and the reaction terms lumped to the nodes
//! (so the reaction couples the blocks only through their diagonals).
//!
//! Why lumped for T and X: with every term of the energy and species rows diagonal except
//! conduction, a uniform body obeys the same ODE at every node (conduction of a uniform
//! field is zero to round-off), and each node keeps `C_i T_i + q̇ (Σρ∫N_i) X_i` exactly in
//! an adiabatic step, so no node passes `T0 + q̇ X0 / C_p` (the consistent capacity couples
//! the node rates and lets a node overshoot: no discrete maximum principle). The pressure
//! keeps the consistent storage: its equation is linear and diffusive with no source that
//! feeds on its own value, the consistent mass is the more accurate in time (the
//! pressure-only Cholesky path and its tests use it), and no bound is at stake.
//!
//! Dirichlet rows are replaced by identity rows with zero residual (the values are
//! imposed before the iteration); the unmasked residual is kept: it gives the consistent
//! boundary reactions (fluxes, boundary heat).

use crate::chemistry::Rate;
use crate::config::{BcField, BcKind, FlowConfig};
use crate::energy::HeatSource;
use crate::model::{Bc, FlowModel, FlowState};
use crate::solver::LuSolver;
use crate::{assembly::Pattern, FlowError};
use mesh::Mesh;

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
    pub(crate) nn: usize,
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) col_ptr: Vec<usize>,
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) row_idx: Vec<usize>,
    /// Per field slot with a full block (p, T): node-pattern position → coupled position.
    block_map: Vec<Vec<usize>>,
    /// `diag[g * F + f][i]`: position of (row (g, i), column (f, i)).
    diag: Vec<Vec<usize>>,
    pub(crate) dirichlet: Vec<bool>,
    dirichlet_positions: Vec<usize>,
    pub(crate) values: Vec<f64>,
    pub(crate) res: Vec<f64>,
    pub(crate) res_full: Vec<f64>,
    pub(crate) du: Vec<f64>,
    /// The unknowns at the start of the current step, field by field (scratch).
    pub(crate) u_old: Vec<f64>,
    pub(crate) lu: LuSolver,
    pub(crate) rate: Option<Rate>,
    beta: f64,
    kt_full: Vec<f64>,
    /// Lumped heat capacity `C_i = Σ ρC_p ∫ N_i` per node, J/K (J/(K m) in 2D).
    pub(crate) cap: Vec<f64>,
    /// `q̇ Σ ρ ∫ N_i` over the reactive cells: reaction heat per unit rate, per node
    /// (empty without thermal).
    pub(crate) heat_coef: Vec<f64>,
    /// `Σ ∫ N_i` over the reactive cells, per node (empty without reaction): the gas
    /// source's volume; a node where it is 0 does not react.
    reactive_lumped: Vec<f64>,
    /// Boundary heat loads (total flux, Robin ambient) at the step's end.
    f_t: Vec<f64>,
    /// Volumetric heat source, mean over the current step, per node (W, or W/m in 2D).
    pub(crate) f_q: Vec<f64>,
    pub(crate) sources: Vec<HeatSource>,
    /// The rate S at every node from the last assembly, 1/s.
    pub(crate) s_node: Vec<f64>,
    /// The rate S at every node at the start of the current step, 1/s.
    pub(crate) s_start: Vec<f64>,
    pub(crate) t_fixed: f64,
    /// Test-only: `(time, max T)` after every accepted sub-step.
    #[cfg(test)]
    pub(crate) trace: Vec<(f64, f64)>,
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
        cap: Vec<f64>,
        rho_lumped: Vec<f64>,
        reactive_lumped: Vec<f64>,
        sources: Vec<HeatSource>,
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
            f_t: vec![0.0; if kt_full.is_empty() { 0 } else { nn }],
            f_q: vec![0.0; if kt_full.is_empty() { 0 } else { nn }],
            kt_full,
            cap,
            heat_coef: rho_lumped.iter().map(|r| qdot * r).collect(),
            reactive_lumped,
            sources,
            s_node: vec![0.0; nn],
            s_start: vec![0.0; nn],
            #[cfg(test)]
            trace: Vec::new(),
            t_fixed: cfg.initial.temperature.unwrap_or(0.0),
        })
    }

    pub(crate) fn slot(&self, f: Field) -> Option<usize> {
        self.fields.iter().position(|&g| g == f)
    }

    /// Unmasked residual of field `f` at node `i` (the boundary inflow there).
    pub(crate) fn reaction(&self, f: Field, i: usize) -> f64 {
        self.slot(f).map_or(0.0, |s| self.res_full[s * self.nn + i])
    }

    /// Thermal loads of the step `[t_old, t]`: boundary loads at `t`, Dirichlet
    /// temperatures at `t` into `temp`, and the heat sources' mean over the step.
    pub(crate) fn update_thermal(
        &mut self,
        bcs: &[Bc],
        t_old: f64,
        t: f64,
        temp: Option<&mut [f64]>,
    ) {
        let Some(temp) = temp else {
            return;
        };
        self.f_q.fill(0.0);
        let dt = t - t_old;
        for src in &self.sources {
            let q = if dt > 0.0 {
                src.value.integral(t_old, t) / dt
            } else {
                src.value.at(t)
            };
            for &(n, w) in &src.weights {
                self.f_q[n] += q * w;
            }
        }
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
        // Diffusion + storage blocks: consistent storage for p, lumped capacity for T.
        for (s, &f) in self.fields.iter().enumerate() {
            let (u, u_old) = (u_of(s), &self.u_old[s * nn..(s + 1) * nn]);
            let res = &mut self.res[s * nn..(s + 1) * nn];
            match f {
                Field::P => {
                    for j in 0..nn {
                        for pos in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                            let i = pattern.row_idx[pos];
                            let a = k_full[pos] + inv_dt * m_full[pos];
                            res[i] += a * u[j] - inv_dt * m_full[pos] * u_old[j];
                            self.values[self.block_map[s][pos]] += a;
                        }
                    }
                    for i in 0..nn {
                        res[i] -= f_full[i];
                    }
                }
                Field::T => {
                    for j in 0..nn {
                        for pos in pattern.col_ptr[j]..pattern.col_ptr[j + 1] {
                            let i = pattern.row_idx[pos];
                            res[i] += self.kt_full[pos] * u[j];
                            self.values[self.block_map[s][pos]] += self.kt_full[pos];
                        }
                    }
                    for i in 0..nn {
                        let ci = inv_dt * self.cap[i];
                        res[i] += ci * (u[i] - u_old[i]) - self.f_t[i] - self.f_q[i];
                        self.values[self.diag[s * nf + s][i]] += ci;
                    }
                }
                Field::X => {}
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
                let e = if self.reactive_lumped[i] > 0.0 {
                    rate.eval(u_of(sp)[i], t, x)
                } else {
                    Default::default()
                };
                self.s_node[i] = e.s;
                let m = lumped[i];
                let d = [e.ds_dp, e.ds_dt, e.ds_dx];
                let cols = [Some(sp), st, Some(sx)];
                // Row p.
                let c = self.beta * self.reactive_lumped[i];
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
                    let c = self.heat_coef[i];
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

    /// Per field: `max_i |R_i / J_ii|`, the Jacobi estimate of the correction still to
    /// come, in the field's unit (NaN counts as infinite).
    pub(crate) fn jacobi_residual(&self) -> Vec<f64> {
        let nn = self.nn;
        let nf = self.fields.len();
        (0..nf)
            .map(|s| {
                let mut r: f64 = 0.0;
                for i in 0..nn {
                    let jii = self.values[self.diag[s * nf + s][i]].abs();
                    let ri = self.res[s * nn + i];
                    let v = if jii > 0.0 { ri.abs() / jii } else { ri.abs() };
                    r = if v.is_nan() { f64::INFINITY } else { r.max(v) };
                }
                r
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
}
