//! The evolving state of a flow model, and its snapshot (bincode) and restore.
//!
//! Everything the next [`FlowModel::advance`] reads that is not rebuilt from the
//! parameters is here, held once: restoring a snapshot into a model built from the same
//! config and mesh, and advancing with the same inputs, gives the same bits as if the
//! state had never left.

use super::FlowModel;
use crate::newton::Field;
use crate::FlowError;
use serde::{Deserialize, Serialize};

/// The state of a [`FlowModel`]: nodal unknowns, per-cell inputs that persist between
/// windows, time, and the step controllers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlowState {
    /// Time reached by the last `advance`, s (0 initially).
    pub time: f64,
    /// Nodal pressure, Pa (one per node).
    pub pressure: Vec<f64>,
    /// Nodal temperature, K (with `[thermal]`; one per node).
    pub temperature: Option<Vec<f64>>,
    /// Nodal species mass fraction X (with `[reaction]`; one per node).
    pub mass_fraction: Option<Vec<f64>>,
    /// Damage per cell as last set (unclamped; the permeability follows from it).
    pub damage: Vec<f64>,
    /// Crack opening per cell as last set, m.
    pub crack_opening: Vec<f64>,
    /// Volumetric strain per cell as last set: the end of the coming window.
    pub volumetric_strain: Vec<f64>,
    /// Volumetric strain per cell at the end of the last completed window (Biot term).
    pub committed_strain: Vec<f64>,
    /// Coupled path: the first trial Δt of the next `advance` (the last accepted step,
    /// grown), s; `None` before the first window.
    pub next_step: Option<f64>,
    /// Pressure-only path: 1/Δt of the current factorisation while the permeability has not
    /// changed since, 1/s. A step whose 1/Δt agrees with it to a relative 1e-10 uses it
    /// exactly (and reuses the factorisation).
    pub factored_inv_dt: Option<f64>,
    /// The cumulative heat budget since t = 0 (with `[thermal]`).
    pub heat: Option<crate::energy::HeatBudget>,
}

impl FlowState {
    /// Nodal values of a field of the coupled system.
    pub(crate) fn field(&self, f: Field) -> &[f64] {
        match f {
            Field::P => &self.pressure,
            Field::T => self.temperature.as_deref().expect("thermal state"),
            Field::X => self.mass_fraction.as_deref().expect("reaction state"),
        }
    }

    /// Mutable nodal values of a field of the coupled system.
    pub(crate) fn field_mut(&mut self, f: Field) -> &mut [f64] {
        match f {
            Field::P => &mut self.pressure,
            Field::T => self.temperature.as_deref_mut().expect("thermal state"),
            Field::X => self.mass_fraction.as_deref_mut().expect("reaction state"),
        }
    }
}

fn snapshot_error(reason: impl Into<String>) -> FlowError {
    FlowError::Snapshot {
        reason: reason.into(),
    }
}

/// `field` has `len` entries, `expected` wanted.
fn check_len(field: &str, len: usize, expected: usize) -> Result<(), FlowError> {
    if len == expected {
        Ok(())
    } else {
        Err(snapshot_error(format!(
            "`{field}` has length {len}, the model expects {expected}"
        )))
    }
}

/// An optional nodal field: present exactly when `on`, with `nn` entries.
fn check_optional(
    field: &str,
    v: &Option<Vec<f64>>,
    on: bool,
    table: &str,
    nn: usize,
) -> Result<(), FlowError> {
    match (v, on) {
        (Some(v), true) => check_len(field, v.len(), nn),
        (None, false) => Ok(()),
        (Some(_), false) => Err(snapshot_error(format!(
            "`{field}` is present but the model has no [{table}]"
        ))),
        (None, true) => Err(snapshot_error(format!(
            "`{field}` is missing but the model has [{table}]"
        ))),
    }
}

impl FlowModel {
    /// The current state.
    pub fn state(&self) -> &FlowState {
        &self.state
    }

    /// The state encoded with bincode 2 (standard configuration); see
    /// [`FlowModel::restore`].
    pub fn snapshot(&self) -> Vec<u8> {
        bincode::serde::encode_to_vec(&self.state, bincode::config::standard())
            .expect("a FlowState always encodes")
    }

    /// Installs a state from [`FlowModel::snapshot`] bytes of a model built from the same
    /// config and mesh. Checks every vector length against the mesh and the presence of
    /// temperature / mass fraction against the config, then rebuilds the caches (the
    /// permeability from the restored damage or opening, and the stiffness and gravity
    /// load from it; the matrix is refactorised at the next step). On error nothing is
    /// changed.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), FlowError> {
        let (state, read): (FlowState, usize) =
            bincode::serde::decode_from_slice(bytes, bincode::config::standard())
                .map_err(|e| snapshot_error(format!("not a flow state: {e}")))?;
        if read != bytes.len() {
            return Err(snapshot_error(format!(
                "{} trailing bytes after the state",
                bytes.len() - read
            )));
        }
        let nn = self.mesh.num_nodes();
        let nc = self.mesh.num_cells();
        check_len("pressure", state.pressure.len(), nn)?;
        check_optional(
            "temperature",
            &state.temperature,
            self.par.thermal,
            "thermal",
            nn,
        )?;
        check_optional(
            "mass_fraction",
            &state.mass_fraction,
            self.par.reaction,
            "reaction",
            nn,
        )?;
        for (field, v) in [
            ("damage", &state.damage),
            ("crack_opening", &state.crack_opening),
            ("volumetric_strain", &state.volumetric_strain),
            ("committed_strain", &state.committed_strain),
        ] {
            check_len(field, v.len(), nc)?;
        }
        let n_thermal = self
            .par
            .bcs
            .iter()
            .filter(|b| b.field == crate::config::BcField::Temperature)
            .count();
        match (&state.heat, self.par.thermal) {
            (Some(h), true) => check_len("heat.boundary", h.boundary.len(), n_thermal)?,
            (None, false) => {}
            (Some(_), false) => {
                return Err(snapshot_error(
                    "`heat` is present but the model has no [thermal]",
                ))
            }
            (None, true) => {
                return Err(snapshot_error(
                    "`heat` is missing but the model has [thermal]",
                ))
            }
        }
        if !state.time.is_finite() {
            return Err(snapshot_error(format!("`time` is {}", state.time)));
        }
        self.state = state;
        // Caches: permeability from the restored inputs, then the stiffness and gravity
        // load from it; the numeric factorisation is redone at the next step.
        for c in 0..nc {
            self.cache.perm[c] = self.cell_permeability(c);
        }
        self.cache.perm_version += 1;
        self.cache.factored = None;
        self.cache.p_old.copy_from_slice(&self.state.pressure);
        self.cache.last_inv_dt = 0.0;
        self.assemble_stiffness();
        Ok(())
    }
}
