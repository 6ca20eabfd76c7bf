//! [`SolidState`]: what a model's evolution changes, as one serialisable value, and the
//! model's [`SolidModel::state`], [`SolidModel::snapshot`] and [`SolidModel::restore`].
//!
//! A restored model stepped again gives the same bits as the original: everything the
//! next window reads that can change is in the state (displacement, velocity, the last
//! force and whether it is current, the bond masks, the constraint captures, the last
//! inputs); parameters come from the config and caches are rebuilt.

use super::SolidModel;
use crate::error::SolidError;
use serde::{Deserialize, Serialize};

/// The evolving state of a [`SolidModel`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolidState {
    /// Displacement, `dim` per particle, m.
    pub displacement: Vec<f64>,
    /// Velocity, `dim` per particle, m/s.
    pub velocity: Vec<f64>,
    /// Force density of the last force pass, `dim` per particle, N/m^3 (what the next
    /// Verlet step's first half-kick reads when `force_current`).
    pub force: Vec<f64>,
    /// `force` belongs to the current displacement, bonds and inputs (else the next
    /// window recomputes it first).
    pub force_current: bool,
    /// Intact lanes of every regular slot of the bond store (a bit per bond).
    pub regular_intact: Vec<u8>,
    /// Intact lanes of every irregular slot.
    pub irregular_intact: Vec<u8>,
    /// Damage per particle (of the masks above).
    pub damage: Vec<f64>,
    /// Broken bonds (undirected), pre-notch included.
    pub broken_bonds: u64,
    /// Time at which the constraints captured their displacements (first advance), s.
    pub capture_time: Option<f64>,
    /// Captured displacement of every constrained dof, in the constraints' order, m.
    pub captured: Vec<f64>,
    /// Pore pressure input, Pa, per particle (held only here).
    pub pore_pressure: Vec<f64>,
    /// Temperature change input, K, per particle (`None`: never set).
    pub temperature_change: Option<Vec<f64>>,
    /// Time at which the traction / pressure loads in the body force (and so in `force`)
    /// were evaluated, s (0 at construction; [`crate::traction`]).
    pub load_time: f64,
    /// An ADR model has switched to Verlet dynamics (`integrator.dynamic_below`).
    pub dynamic: bool,
}

impl SolidModel {
    /// The current state.
    pub fn state(&self) -> &SolidState {
        &self.state
    }

    /// The state as bytes (bincode 2, standard configuration) for [`SolidModel::restore`].
    pub fn snapshot(&self) -> Vec<u8> {
        bincode::serde::encode_to_vec(&self.state, bincode::config::standard())
            .expect("a solid state always encodes")
    }

    /// Installs a state saved by [`SolidModel::snapshot`] of a model built from the same
    /// config: decodes it, checks every length (and that its masks mark only bonds this
    /// model has), then replaces the state, the bond store's masks and the constraint
    /// captures, and drops the caches. On error the model is unchanged.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), SolidError> {
        let (state, used): (SolidState, usize) =
            bincode::serde::decode_from_slice(bytes, bincode::config::standard())
                .map_err(|e| SolidError::SnapshotDecode(e.to_string()))?;
        if used != bytes.len() {
            return Err(SolidError::SnapshotDecode(format!(
                "{} trailing bytes after the state",
                bytes.len() - used
            )));
        }
        self.check_state(&state)?;
        self.bonds
            .set_intact_masks(&state.regular_intact, &state.irregular_intact);
        let c = &mut self.params.constraints;
        c.t0 = state.capture_time;
        for (k, u0) in c.list.iter_mut().zip(&state.captured) {
            k.u0 = *u0;
        }
        self.state = state;
        let t = self.state.load_time;
        self.params
            .loads
            .set_pore_pressure(&self.state.pore_pressure);
        self.params.loads.set_time(t, &mut self.params.body);
        self.cache.invalidate();
        Ok(())
    }

    /// Evaluates the traction / pressure loads at time `t` (s) into the body force and
    /// keeps `t` in the state; true if the body force changed.
    pub(crate) fn set_load_time(&mut self, t: f64) -> bool {
        self.state.load_time = t;
        self.params.loads.set_time(t, &mut self.params.body)
    }

    /// Every length of `s` against this model, and its masks within the present ones.
    fn check_state(&self, s: &SolidState) -> Result<(), SolidError> {
        let (n, nd) = (self.num_particles(), self.num_particles() * self.params.dim);
        let (reg_present, irr_present) = self.bonds.present_masks();
        let mut lengths = vec![
            ("displacement", nd, s.displacement.len()),
            ("velocity", nd, s.velocity.len()),
            ("force", nd, s.force.len()),
            ("regular_intact", reg_present.len(), s.regular_intact.len()),
            (
                "irregular_intact",
                irr_present.len(),
                s.irregular_intact.len(),
            ),
            ("damage", n, s.damage.len()),
            (
                "captured",
                self.params.constraints.list.len(),
                s.captured.len(),
            ),
            ("pore_pressure", n, s.pore_pressure.len()),
        ];
        if let Some(t) = &s.temperature_change {
            lengths.push(("temperature_change", n, t.len()));
        }
        for (field, expected, got) in lengths {
            if expected != got {
                return Err(SolidError::SnapshotMismatch {
                    field,
                    expected,
                    got,
                });
            }
        }
        for (field, intact, present) in [
            ("regular_intact", &s.regular_intact, reg_present),
            ("irregular_intact", &s.irregular_intact, irr_present),
        ] {
            if let Some(slot) = intact.iter().zip(present).position(|(k, p)| k & !p != 0) {
                return Err(SolidError::SnapshotBondMask { field, slot });
            }
        }
        Ok(())
    }

    /// Copies what the kernels change in the stores (bond masks, constraint captures) into
    /// the state.
    pub(super) fn sync_state_from_stores(&mut self) {
        let (regular, irregular) = self.bonds.intact_masks();
        self.state.regular_intact.copy_from_slice(regular);
        self.state.irregular_intact.copy_from_slice(irregular);
        let c = &self.params.constraints;
        self.state.capture_time = c.t0;
        self.state.captured.clear();
        self.state.captured.extend(c.list.iter().map(|k| k.u0));
    }
}
