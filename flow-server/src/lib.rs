//! Finite-element flow physics of continua: a library. The `flow-server` binary reads the
//! mesh file, does the IPC and the logging around it.
//!
//! What it must not do: IPC, files (the caller builds the [`mesh::Mesh`] and hands it to
//! [`FlowModel::new`]), logging.
//!
//! Physics, in 2D (Tri3, Quad4) and 3D (Tet4, Hex8), Galerkin FE with backward Euler:
//!
//! ```text
//! mass:     S_s ∂p/∂t − div((k/μ)(grad p − ρ_f g)) = q_src + β S − α_B ∂ε_v/∂t
//! energy:   ρ C_p ∂T/∂t − div(κ grad T) = ρ q̇ S + q'''   (conduction only, no advection)
//! species:  dX/dt = −S                                    (at the nodes, no diffusion)
//! rate:     S = A exp(−E/(R T)) (p/p0)^r X^n (1 − aX)^m φ(X),  φ = 1 − exp(−X/X_ε)
//! ```
//!
//! (the rate guarded and vanishing smoothly at X = 0 for every order, see `chemistry`).
//! The capacity of the energy and species equations is lumped (row sums), so a uniform
//! body stays uniform and no node passes the adiabatic bound `T0 + q̇ X0 / C_p`; the
//! pressure keeps its consistent storage (see `newton`). The heat source q''' (W/m³) is a
//! constant or a time table, globally and per region (see `energy`), and the energy
//! budget (stored, released by the reaction, in through the boundary, from the sources)
//! is accumulated on the discrete solution, where it closes to the Newton tolerance.
//!
//! Darcy velocity per cell `v = −(k/μ)(grad p − ρ_f g)`. Permeability per cell: `damage`
//! model `k = (1 − d) k0 + d kf`, or `cubic_law` `k = max(k0, w²/12)` with the crack opening
//! `w`. Rock and thermal properties may be overridden per mesh region. The Biot source uses
//! the solid's volumetric strain per cell: compression (ε_v decreasing) raises the pressure.
//!
//! Two solution paths:
//! - pressure only (no `[thermal]`, no `[reaction]`): linear and SPD. Dirichlet nodes are
//!   eliminated; the pattern, per-cell scatter positions and the symbolic Cholesky (faer) are
//!   computed once in [`FlowModel::new`]; a step refactorises numerically only when the
//!   permeability or Δt changed, and otherwise only solves. Equal sub-steps of `max_step`.
//! - coupled (thermal and/or reaction): Newton on the monolithic (p, T, X) system with the
//!   analytic Jacobian and faer sparse LU (symbolic analysis once), adaptive sub-steps that
//!   follow the reaction's time scale (limited by the local runaway rate and the timing
//!   error of the reaction, halved on Newton failure, grown when quiet, landing on the
//!   window end); see `newton` (system) and `stepping` (Newton, step control).
//!
//! Everything runs sequentially (`Par::Seq`), so results are bit-identical whatever the
//! thread count; the pressure time loop does not allocate.
//!
//! A model is parameters (built once from the config), caches (rebuildable) and a
//! [`FlowState`] (pressure, temperature, mass fraction, per-cell damage / opening / strain,
//! time, step controllers) that [`FlowModel::snapshot`] encodes and [`FlowModel::restore`]
//! installs: a restored model continues bit for bit.
//!
//! Modules: [`config`] (the `[flow]` table: types in `config`, checks in `config::validate`),
//! `bc` (time tables), `chemistry` (rate and derivatives), `assembly` (element and facet
//! kernels, pattern, scatter), `solver` (faer Cholesky and LU), `newton` (coupled system),
//! `stepping` (Newton iteration and step control), `energy` (heat sources, energy budget),
//! [`model`] (`FlowModel` and its construction; `model::state`: the state, snapshot and
//! restore; `model::pressure`: time stepping and the pressure-only fast path; `model::post`:
//! fluxes, velocities, QoIs; `model::record`: the fields of a record), `qoi` (QoI plan and
//! evaluation: fluxes, and probes of any [`ProbeField`] at a point, over a region or over
//! a boundary). QoIs are [`proto::QoiValue`]s, recorded fields
//! [`proto::RecordField`]s ([`FlowModel::record_fields`]), config errors
//! [`ConfigError`]s (from `config-check`).

// `!(a > b)` is the NaN-safe comparison idiom here: NaN fails the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over nodes/dofs read several parallel arrays; iterators would obscure them.
#![allow(clippy::needless_range_loop)]

pub mod config;
pub mod model;

mod assembly;
mod bc;
mod chemistry;
mod energy;
#[cfg(test)]
mod energy_tests;
#[cfg(test)]
mod ignition_tests;
mod newton;
mod ordering;
mod qoi;
#[cfg(test)]
mod snapshot_tests;
mod solver;
mod stepping;
#[cfg(test)]
mod verification;

pub use chemistry::{DEFAULT_DEPLETION_SCALE, GAS_CONSTANT};
pub use config::{
    BcField, BcKind, BoundaryConfig, ConfigError, FlowConfig, FluidConfig, InitialConfig,
    LayerConfig, MeshConfig, PermeabilityModel, ProbeField, ProbeStat, QoiConfig, ReactionConfig,
    RegionConfig, RockConfig, ThermalConfig, TimeConfig, Value, DIMENSIONS,
};
pub use energy::HeatBudget;
pub use model::{FlowModel, FlowState};

/// A view of the last assembled reduced pressure system (pressure-only mode): the lower
/// triangle of the SPD matrix on the free nodes in CSC, and the right-hand side.
#[derive(Debug, Clone, Copy)]
pub struct SystemView<'a> {
    /// Number of unknowns (free nodes).
    pub n: usize,
    /// Column pointers, `n + 1`.
    pub col_ptr: &'a [usize],
    /// Row indices (sorted per column, diagonal first).
    pub row_idx: &'a [usize],
    /// Values (lower triangle).
    pub values: &'a [f64],
    /// Right-hand side.
    pub rhs: &'a [f64],
}

/// Work done by one call of [`FlowModel::advance`] or [`FlowModel::solve_steady`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlowStepStats {
    /// Accepted backward-Euler sub-steps.
    pub substeps: u32,
    /// Numeric factorisations done (Cholesky, or LU per Newton iteration).
    pub factorisations: u32,
    /// Triangular solves done.
    pub solves: u32,
    /// Newton iterations (coupled mode; 0 for pressure only).
    pub newton_iterations: u32,
    /// Sub-steps rejected and retried (coupled mode): Newton failures (retried with Δt/2)
    /// and steps whose reaction timing error was above `time.reaction_tolerance`.
    pub rejected_steps: u32,
    /// Wall time in assembly (matrices, loads, residuals), s.
    pub assembly_seconds: f64,
    /// Wall time in numeric factorisations, s.
    pub factorisation_seconds: f64,
    /// Wall time in triangular solves, s.
    pub solve_seconds: f64,
}

impl FlowStepStats {
    /// The counters only (timings zeroed), for comparisons.
    pub fn counts(&self) -> (u32, u32, u32, u32, u32) {
        (
            self.substeps,
            self.factorisations,
            self.solves,
            self.newton_iterations,
            self.rejected_steps,
        )
    }
}

/// Errors of the flow library.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlowError {
    /// Invalid configuration.
    #[error("invalid flow config: {0}")]
    Config(#[from] ConfigError),
    /// Invalid mesh.
    #[error("invalid flow mesh: {0}")]
    Mesh(#[from] mesh::MeshError),
    /// An input field has the wrong length.
    #[error("field `{field}` has length {got}, expected {expected}")]
    FieldLength {
        field: &'static str,
        expected: usize,
        got: usize,
    },
    /// An input field has a NaN or infinite entry.
    #[error("field `{field}` has a non-finite value at index {index}")]
    NonFinite { field: &'static str, index: usize },
    /// Invalid time interval.
    #[error("invalid time interval [{t_start}, {t_end}]: {reason}")]
    InvalidTime {
        t_start: f64,
        t_end: f64,
        reason: String,
    },
    /// A coupled step could not be completed even at `time.min_step`.
    #[error("step from t = {time} with dt = {dt} failed below time.min_step: {reason}")]
    StepFailed { time: f64, dt: f64, reason: String },
    /// A snapshot could not be restored: not a flow state, or a state that does not fit
    /// this model (`reason` names the field).
    #[error("cannot restore the flow state: {reason}")]
    Snapshot { reason: String },
    /// The linear solver failed (faer's message as text).
    #[error("linear solver failed in {stage}: {message}")]
    Solve {
        stage: &'static str,
        message: String,
    },
}

impl From<solver::SolverError> for FlowError {
    fn from(e: solver::SolverError) -> FlowError {
        FlowError::Solve {
            stage: e.stage,
            message: e.message,
        }
    }
}
