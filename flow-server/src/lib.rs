//! Finite-element flow physics of continua, free of IPC and files (the `flow-server` binary
//! does the IPC and logging around this library).
//!
//! Physics (2D for now): transient, single-phase, slightly compressible Darcy flow
//!
//! ```text
//! S_s ∂p/∂t − div((k/μ) grad p) = 0        (gravity and sources come later)
//! ```
//!
//! discretised with Galerkin finite elements on P1 triangles and Q1 quadrilaterals
//! (consistent mass) and backward Euler in time. Permeability is per element and follows the
//! damage of the solid: `k_e = (1 − d_e) k0 + d_e kf`, `d_e` clamped to [0, 1].
//!
//! Linear algebra: Dirichlet nodes are eliminated, so the reduced system on the free nodes is
//! SPD with a pattern fixed for the whole run. The pattern, per-element scatter positions and
//! the symbolic Cholesky factorisation (faer) are computed once in [`FlowModel::new`]; a
//! step re-factorises numerically only when the permeability or Δt changed since the last
//! factorisation, and otherwise only solves. Everything runs sequentially (`Par::Seq`), so
//! results are bit-identical whatever the thread count; the time loop does not allocate.
//!
//! Modules: [`config`] (the `[flow]` table), `assembly` (element kernels, pattern, scatter),
//! `solver` (faer wrapper), [`model`] (state and time stepping), `qoi` (quantities of interest).

// `!(a > b)` is the NaN-safe comparison idiom here: NaN fails the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod config;
pub mod model;

mod assembly;
mod qoi;
mod solver;

pub use config::{
    BcKind, BoundaryConfig, ConfigError, FlowConfig, FluidConfig, InitialConfig, MeshConfig,
    QoiConfig, RockConfig, TimeConfig,
};
pub use model::FlowModel;

/// One quantity of interest with its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Qoi {
    /// Name (configured, or `mean_permeability`).
    pub name: String,
    /// SI unit, e.g. `"Pa"`, `"m^2/s"`.
    pub unit: String,
    /// Value.
    pub value: f64,
}

/// Work done by one call of [`FlowModel::advance`] or [`FlowModel::solve_steady`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FlowStepStats {
    /// Backward-Euler sub-steps taken.
    pub substeps: u32,
    /// Numeric Cholesky factorisations done.
    pub factorisations: u32,
    /// Triangular solves done.
    pub solves: u32,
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
