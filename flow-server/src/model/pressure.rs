//! Time stepping: `advance` for both paths, and the pressure-only fast path (loads,
//! stiffness assembly, factorisation reuse, the reduced solve).

use super::FlowModel;
use crate::config::{BcField, BcKind};
use crate::{FlowError, FlowStepStats, SystemView};
use std::time::Instant;

/// Largest number of sub-steps one `advance` may take.
const MAX_SUBSTEPS: f64 = 1.0e7;
/// Relative tolerance under which two values of 1/Δt share a factorisation.
const INV_DT_REL_TOL: f64 = 1e-10;

impl FlowModel {
    /// Biot source for a window of length `span`.
    fn set_biot_rate(&mut self, span: f64) {
        if self.par.biot == 0.0 {
            return;
        }
        let npc = self.mesh.kind.nodes_per_cell();
        let s = &self.state;
        let f_biot = &mut self.cache.f_biot;
        f_biot.fill(0.0);
        for c in 0..self.mesh.num_cells() {
            let rate = -self.par.biot * (s.volumetric_strain[c] - s.committed_strain[c]) / span;
            if rate == 0.0 {
                continue;
            }
            for (a, &n) in self.mesh.cell_nodes(c).iter().enumerate() {
                f_biot[n as usize] += rate * self.cache.elem_nint[c * npc + a];
            }
        }
    }

    /// Total pressure load at time `t`: sources, gravity, Biot and boundary fluxes; also
    /// sets Dirichlet pressures to their values at `t`.
    pub(crate) fn update_load(&mut self, t: f64) {
        let c = &mut self.cache;
        for i in 0..c.f_full.len() {
            c.f_full[i] = c.f_src[i] + c.f_grav[i] + c.f_biot[i];
        }
        for b in &self.par.bcs {
            if b.field != BcField::Pressure {
                continue;
            }
            match b.kind {
                BcKind::TotalFlux => {
                    let q = b.value.at(t) / b.measure;
                    for &(n, w) in &b.load {
                        c.f_full[n] += q * w;
                    }
                }
                BcKind::Dirichlet => {
                    let v = b.value.at(t);
                    for &n in &b.owned_nodes {
                        self.state.pressure[n] = v;
                    }
                }
                _ => {}
            }
        }
    }

    /// Advances from `t_start` to `t_end`.
    ///
    /// Pressure only: `n = ceil((t_end − t_start)/max_step)` equal backward-Euler sub-steps
    /// (one without `max_step`; a ratio within 1e-9 of an integer is not rounded up).
    /// Coupled (thermal and/or reaction): adaptive sub-steps with Newton, see
    /// [`FlowModel`]'s `newton` documentation in the crate docs.
    pub fn advance(&mut self, t_start: f64, t_end: f64) -> Result<FlowStepStats, FlowError> {
        let span = t_end - t_start;
        let bad = |reason: &str| FlowError::InvalidTime {
            t_start,
            t_end,
            reason: reason.into(),
        };
        if !(t_start.is_finite() && t_end.is_finite()) {
            return Err(bad("times must be finite"));
        }
        if !(span > 0.0) {
            return Err(bad("t_end must be after t_start"));
        }
        self.set_biot_rate(span);
        let stats = if self.cache.coupled.is_some() {
            self.advance_coupled(t_start, t_end)?
        } else {
            let n = match self.par.max_step {
                Some(h) => ((span / h) - 1e-9).ceil().max(1.0),
                None => 1.0,
            };
            if n > MAX_SUBSTEPS {
                return Err(bad(&format!(
                    "needs {n} sub-steps of time.max_step, more than {MAX_SUBSTEPS}"
                )));
            }
            let n = n as u32;
            let dt = span / f64::from(n);
            // Without storage the mass term vanishes: keep 1/Δt = 0 so Δt changes do not
            // refactorise.
            let inv_dt = if self.par.storage_any { 1.0 / dt } else { 0.0 };
            let mut stats = FlowStepStats::default();
            for k in 1..=n {
                let t = if k == n {
                    t_end
                } else {
                    t_start + f64::from(k) * dt
                };
                self.step(t, inv_dt, &mut stats)?;
            }
            stats
        };
        let s = &mut self.state;
        s.committed_strain.copy_from_slice(&s.volumetric_strain);
        s.time = t_end;
        Ok(stats)
    }

    /// Solves the steady pressure problem `−div((k/μ)(grad p − ρ_f g)) = q` with the current
    /// boundary values (at the time of the last `advance`) and permeability (storage term
    /// dropped). Needs a Dirichlet pressure boundary; pressure-only mode.
    pub fn solve_steady(&mut self) -> Result<FlowStepStats, FlowError> {
        if self.cache.coupled.is_some() {
            return Err(FlowError::Solve {
                stage: "steady solve",
                message: "only in pressure-only mode (no [thermal], no [reaction])".into(),
            });
        }
        if !self.cache.is_dirichlet.iter().any(|&d| d) {
            return Err(FlowError::Solve {
                stage: "steady solve",
                message: "no dirichlet boundary: the steady pressure is not unique".into(),
            });
        }
        let mut stats = FlowStepStats::default();
        self.step(self.state.time, 0.0, &mut stats)?;
        Ok(stats)
    }

    /// One backward-Euler pressure step ending at time `t` with the given 1/Δt (0: steady).
    fn step(&mut self, t: f64, inv_dt: f64, stats: &mut FlowStepStats) -> Result<(), FlowError> {
        let t_asm = Instant::now();
        if self.cache.k_full_version != self.cache.perm_version {
            self.assemble_stiffness();
        }
        self.cache.p_old.copy_from_slice(&self.state.pressure);
        self.update_load(t);
        self.cache.last_inv_dt = inv_dt;
        stats.substeps += 1;
        if self.cache.solver.is_none() {
            stats.assembly_seconds += t_asm.elapsed().as_secs_f64();
            return Ok(()); // every node is Dirichlet
        }
        // A window's Δt computed from float times jitters in the last bits: reuse the
        // factorisation (and its exact Δt) when 1/Δt agrees to a relative 1e-10. The 1/Δt
        // of the factorisation is state (it decides the next step's bits); whether the
        // numeric factorisation is at hand is cache.
        let mut inv_dt = inv_dt;
        if let Some(f) = self.state.factored_inv_dt {
            if (f - inv_dt).abs() <= INV_DT_REL_TOL * inv_dt.abs() {
                inv_dt = f;
            }
        }
        let c = &mut self.cache;
        c.last_inv_dt = inv_dt;
        let key = (c.perm_version, inv_dt.to_bits());
        let refactor = c.factored != Some(key);
        if refactor {
            c.factored = None;
            self.state.factored_inv_dt = None;
            for &(full, red) in &c.reduced.map {
                c.red_values[red] = c.k_full[full] + inv_dt * c.m_full[full];
            }
        }
        // rhs_i = f_i + (1/Δt) Σ_j M_ij p_old_j − Σ_{j Dirichlet} (K_ij + M_ij/Δt) p_j
        let pat = &c.pattern;
        let p = &mut self.state.pressure;
        for (r, &i) in c.reduced.free_nodes.iter().enumerate() {
            let mut b = c.f_full[i];
            for pos in pat.col_ptr[i]..pat.col_ptr[i + 1] {
                let j = pat.row_idx[pos];
                b += inv_dt * c.m_full[pos] * c.p_old[j];
                if c.is_dirichlet[j] {
                    b -= (c.k_full[pos] + inv_dt * c.m_full[pos]) * p[j];
                }
            }
            c.rhs[r] = b;
        }
        stats.assembly_seconds += t_asm.elapsed().as_secs_f64();
        let solver = c.solver.as_mut().expect("checked above");
        if refactor {
            let t_fac = Instant::now();
            solver.factorise(&c.red_values)?;
            stats.factorisation_seconds += t_fac.elapsed().as_secs_f64();
            c.factored = Some(key);
            self.state.factored_inv_dt = Some(inv_dt);
            stats.factorisations += 1;
        }
        let t_sol = Instant::now();
        c.sol.copy_from_slice(&c.rhs);
        solver.solve_in_place(&mut c.sol)?;
        stats.solve_seconds += t_sol.elapsed().as_secs_f64();
        stats.solves += 1;
        for (r, &i) in c.reduced.free_nodes.iter().enumerate() {
            p[i] = c.sol[r];
        }
        Ok(())
    }

    /// Scatters `Σ (k_e/μ) K_e` into the full stiffness values, and the gravity load.
    pub(crate) fn assemble_stiffness(&mut self) {
        let npc = self.mesh.kind.nodes_per_cell();
        let nn2 = npc * npc;
        let c = &mut self.cache;
        c.k_full.fill(0.0);
        let gravity = !c.elem_grav.is_empty();
        if gravity {
            c.f_grav.fill(0.0);
        }
        for e in 0..self.mesh.num_cells() {
            let s = c.perm[e] / self.par.viscosity;
            let ke = &c.elem_stiff[e * nn2..(e + 1) * nn2];
            for (&pos, &k) in c.pattern.scatter[e * nn2..(e + 1) * nn2].iter().zip(ke) {
                c.k_full[pos] += s * k;
            }
            if gravity {
                let nodes = &self.mesh.cells[e * npc..(e + 1) * npc];
                for (a, &n) in nodes.iter().enumerate() {
                    c.f_grav[n as usize] += s * c.elem_grav[e * npc + a];
                }
            }
        }
        c.k_full_version = c.perm_version;
    }

    /// The last assembled reduced pressure system (free nodes; lower triangle, CSC; the
    /// right-hand side as assembled, before the solve). `None` in coupled mode or before
    /// the first factorisation (also after [`FlowModel::restore`], until the next step).
    pub fn pressure_system(&self) -> Option<SystemView<'_>> {
        let c = &self.cache;
        if c.coupled.is_some() || c.solver.is_none() || c.factored.is_none() {
            return None;
        }
        Some(SystemView {
            n: c.reduced.free_nodes.len(),
            col_ptr: &c.reduced.col_ptr,
            row_idx: &c.reduced.row_idx,
            values: &c.red_values,
            rhs: &c.rhs,
        })
    }
}
