//! Volumetric heat sources and the energy budget of the discrete solution.
//!
//! Sources: `thermal.heat_source` (W/m³, a number or a `[[t, q], ...]` table) on every
//! cell, replaced per region by `regions.<name>.heat_source`. Cells with the same source
//! form a group with the nodal weights `Σ_cells ∫ N_i`; a sub-step `[t_old, t]` loads node
//! `i` with `(1/Δt) ∫_{t_old}^{t} q(t') dt' · w_i` (exact for the piecewise-linear tables),
//! so the energy put in over any sequence of steps is `∫ q dt · V`.
//!
//! Budget (J per unit depth in 2D, J in 3D), cumulative since t = 0 and part of the state:
//! per accepted sub-step of length Δt, with the values at its end,
//!
//! ```text
//! reaction += Δt Σ_i q̇ (Σρ∫N_i) S_i          (the reaction term of R_T)
//! source   += Δt Σ_i Q_i                       (the source term of R_T)
//! boundary += Δt · inflow of each thermal condition
//! stored    = Σ_i C_i (T_i − T_i(0))            (from the state)
//! ```
//!
//! Summing the energy rows `R_T` over all nodes (conduction sums to zero, the Robin matrix
//! and load give the Robin inflow, a Dirichlet node's row is its reaction) gives
//! `stored = reaction + source + boundary` up to the Newton residual of the free rows.

use crate::bc::Value;
use crate::config::{BcField, BcKind, FlowConfig};
use crate::model::{Bc, FlowModel};
use crate::newton::{Coupled, Field};
use mesh::Mesh;
use serde::{Deserialize, Serialize};

/// The cumulative heat budget of a model with `[thermal]` since t = 0, J/m (2D, per unit
/// depth) or J (3D); see [`FlowModel::heat_budget`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct HeatBudget {
    /// Heat released by the reaction.
    pub reaction: f64,
    /// Heat put in by the volumetric sources.
    pub source: f64,
    /// Heat in through each temperature condition (positive inward), one per
    /// `[[boundary]]` entry with `field = "temperature"`, in config order.
    pub boundary: Vec<f64>,
}

impl HeatBudget {
    /// Heat in through all boundaries.
    pub fn boundary_total(&self) -> f64 {
        self.boundary.iter().sum()
    }
}

/// A volumetric heat source q''' on a group of cells.
#[derive(Debug, Clone)]
pub(crate) struct HeatSource {
    /// q''', W/m³ (constant or table in time).
    pub(crate) value: Value,
    /// `(node, Σ_cells ∫ N_i)` over the group's cells, by node.
    pub(crate) weights: Vec<(usize, f64)>,
}

/// The source groups of the config on the mesh: the values (the global
/// `thermal.heat_source` first if set, then one per region that sets its own) and, per
/// cell, its group (`None`: no source).
pub(crate) fn source_groups(cfg: &FlowConfig, mesh: &Mesh) -> (Vec<Value>, Vec<Option<usize>>) {
    let Some(th) = &cfg.thermal else {
        return (vec![], vec![None; mesh.num_cells()]);
    };
    let mut values = Vec::new();
    let global = th.heat_source.clone().map(|v| {
        values.push(v);
        values.len() - 1
    });
    let per_region: Vec<Option<usize>> = mesh
        .region_names
        .iter()
        .map(
            |name| match cfg.regions.get(name).and_then(|r| r.heat_source.clone()) {
                Some(v) => {
                    values.push(v);
                    Some(values.len() - 1)
                }
                None => global,
            },
        )
        .collect();
    let cells = (0..mesh.num_cells())
        .map(|c| {
            let r = mesh.cell_regions.get(c).copied().unwrap_or(0) as usize;
            per_region.get(r).copied().unwrap_or(global)
        })
        .collect();
    (values, cells)
}

/// Builds the sources from the groups and the per-group nodal weights (dense, `nn` each).
pub(crate) fn heat_sources(values: Vec<Value>, dense: Vec<Vec<f64>>) -> Vec<HeatSource> {
    values
        .into_iter()
        .zip(dense)
        .map(|(value, w)| HeatSource {
            value,
            weights: w
                .into_iter()
                .enumerate()
                .filter(|&(_, w)| w != 0.0)
                .collect(),
        })
        .collect()
}

/// Heat flowing into the domain through thermal condition `b` at the end of the last
/// assembled step (time `t`), W/m (2D) or W (3D): Dirichlet: the consistent reactions of
/// its nodes; `total_flux`: the prescribed total; Robin: `−∫ h (T − T_ambient) dΓ`;
/// natural: 0.
pub(crate) fn thermal_inflow(b: &Bc, c: &Coupled, temp: &[f64], t: f64) -> f64 {
    match b.kind {
        BcKind::Dirichlet => b.owned_nodes.iter().map(|&i| c.reaction(Field::T, i)).sum(),
        BcKind::TotalFlux => b.value.at(t),
        BcKind::Robin => {
            let mt: f64 = b.facet_mass.iter().map(|&(_, j, m)| m * temp[j]).sum();
            -b.h * (mt - b.value.at(t) * b.measure)
        }
        BcKind::Natural => 0.0,
    }
}

impl FlowModel {
    /// Adds an accepted sub-step of length `dt` ending at `t` to the heat budget (the
    /// coupled system holds its last assembly, at the accepted state).
    pub(crate) fn account_heat(&mut self, dt: f64, t: f64) {
        let (Some(c), Some(temp), Some(budget)) = (
            self.cache.coupled.as_ref(),
            self.state.temperature.as_deref(),
            self.state.heat.as_mut(),
        ) else {
            return;
        };
        let released: f64 = c.heat_coef.iter().zip(&c.s_node).map(|(a, s)| a * s).sum();
        budget.reaction += dt * released;
        budget.source += dt * c.f_q.iter().sum::<f64>();
        let thermal = self
            .par
            .bcs
            .iter()
            .filter(|b| b.field == BcField::Temperature);
        for (acc, b) in budget.boundary.iter_mut().zip(thermal) {
            *acc += dt * thermal_inflow(b, c, temp, t);
        }
    }

    /// The cumulative heat budget since t = 0 (`None` without `[thermal]`): heat released
    /// by the reaction, put in by the sources, and in through each thermal boundary
    /// condition, J/m (2D) or J (3D). With [`FlowModel::heat_stored`]:
    /// `stored = reaction + source + Σ boundary` to the Newton tolerance.
    pub fn heat_budget(&self) -> Option<&HeatBudget> {
        self.state.heat.as_ref()
    }

    /// Heat stored since t = 0, `Σ_i C_i (T_i − T_i(0))` with the lumped capacity
    /// `C_i = Σ ρC_p ∫ N_i`, J/m (2D) or J (3D); `None` without `[thermal]`.
    pub fn heat_stored(&self) -> Option<f64> {
        let c = self.cache.coupled.as_ref()?;
        let temp = self.state.temperature.as_deref()?;
        Some(
            c.cap
                .iter()
                .zip(temp.iter().zip(&self.par.t_init))
                .map(|(c, (t, t0))| c * (t - t0))
                .sum(),
        )
    }

    /// Cumulative heat in through boundary `tag` (all boundaries for `None`), J/m (2D) or
    /// J (3D); 0 for a boundary without a thermal condition; `None` without `[thermal]`.
    pub fn boundary_heat(&self, tag: Option<&str>) -> Option<f64> {
        let budget = self.state.heat.as_ref()?;
        let thermal = self
            .par
            .bcs
            .iter()
            .filter(|b| b.field == BcField::Temperature);
        Some(
            budget
                .boundary
                .iter()
                .zip(thermal)
                .filter(|(_, b)| tag.is_none_or(|t| b.tag == t))
                .map(|(q, _)| q)
                .sum(),
        )
    }
}
