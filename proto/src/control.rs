//! Control messages: handshake, setup, step command, step result, error.
//! Encoded with bincode 2 by [`crate::codec`].

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

use crate::{CellKind, FieldId};

/// Header of every control sample. Its layout and type name never change, so a
/// peer of another protocol version is still understood well enough to be refused.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("continua.ControlHeader")
)]
#[repr(C)]
pub struct ControlHeader {
    pub protocol_version: u32,
    pub _reserved: u32,
    /// Per-sender message counter, from 0.
    pub sequence: u64,
}

/// Capability a server announces in [`Hello::capabilities`] when it answers
/// [`ToServer::Commit`], [`ToServer::Snapshot`] and [`ToServer::Restore`].
pub const CAPABILITY_CHECKPOINT: &str = "checkpoint";

/// Orchestrator → server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ToServer {
    Setup(Setup),
    Step(StepCommand),
    /// Keep the current state in server memory as the iteration checkpoint (the state a
    /// repeated window starts from). Answered by [`ToOrchestrator::Committed`].
    Commit,
    /// Send the current state (a restart checkpoint). Answered by [`ToOrchestrator::Snapshot`].
    Snapshot,
    /// Put a state back and republish the output fields stamped with its window.
    /// Answered by [`ToOrchestrator::Restored`].
    Restore(RestoreFrom),
    /// Publish the record fields of the current state (the end of `window`) on the
    /// server's record service. Answered by [`ToOrchestrator::Recorded`]. Sent only while
    /// a recorder is attached.
    Record {
        window: u64,
    },
    Shutdown,
}

/// Where a [`ToServer::Restore`] takes its state from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum RestoreFrom {
    /// The last [`ToServer::Commit`]ted state, held in server memory.
    Committed,
    /// A checkpoint an earlier [`ToServer::Snapshot`] sent (restart).
    Checkpoint(Checkpoint),
}

/// A server's evolving state as bytes, with the window it belongs to. The bytes are the
/// server's own (bincode of its state type): only the same server build reads them back.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// Process name of the server that wrote it.
    pub server: String,
    /// Build id of the server that wrote it.
    pub build_id: String,
    /// The state is the state at the end of this window (0: initial state)...
    pub window: u64,
    /// ...which ends at this tick.
    pub end_tick: u64,
    pub state: Vec<u8>,
}

/// Server → orchestrator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ToOrchestrator {
    Hello(Hello),
    /// The server's geometry is published; its set-up goes on (the orchestrator maps the
    /// geometry meanwhile). `Ready` or `Error` follows.
    Discretized,
    Ready(Ready),
    StepDone(StepResult),
    /// The state of the end of `window` is now the in-memory checkpoint.
    Committed {
        window: u64,
    },
    Snapshot(Checkpoint),
    /// The state of the end of `window` is back and its fields are republished.
    Restored {
        window: u64,
    },
    /// The record of `window` is published; it holds `values` f64 values.
    Recorded {
        window: u64,
        values: u64,
    },
    Error(ServerError),
    Bye,
}

/// First message of a server, sent as soon as its ports are open.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// Process name, e.g. `flow-server`.
    pub server: String,
    /// Crate name, version and git revision.
    pub build_id: String,
    pub protocol_version: u32,
    pub pid: u32,
    /// Spatial dimensions this build can run in (the one in use is the geometry's, in [`Ready`]).
    pub dimensions: Vec<u32>,
    /// Optional features, e.g. `checkpoint`.
    pub capabilities: Vec<String>,
    /// Fields it publishes.
    pub gives: Vec<FieldId>,
    /// Fields it reads.
    pub takes: Vec<FieldId>,
}

/// The server's part of the run configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    pub run_id: String,
    /// The server's table of the run configuration, as TOML text. The server parses and
    /// checks it itself (the orchestrator does not know its keys).
    pub config_toml: String,
    /// The config file the table comes from (for error messages).
    pub config_file: String,
    /// The directory relative file names in the table (meshes) are relative to.
    pub base_dir: String,
    /// Length of one tick, s. Wire times are integer ticks.
    pub tick_seconds: f64,
    /// The inputs the run feeds (every one the server takes in a run of two servers,
    /// none in a run of this server alone); the server reads only these.
    pub fed: Vec<FieldId>,
}

/// Reply to [`Setup`]: the server built its discretization and published its
/// [`Geometry`] on its geometry service (which keeps it for late subscribers).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ready {
    /// Entities (nodes, cells or particles) and components of every field it publishes.
    pub outputs: Vec<FieldSpec>,
    /// Parameters the server derived from its table at setup (a critical stretch from a
    /// fracture energy, the eigenvalues of a random field), for the run's summary.
    pub derived: Vec<DerivedValue>,
}

/// One parameter a server derived at setup: a name, its unit and its values (one for a
/// scalar, several for a list such as eigenvalues).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DerivedValue {
    pub name: String,
    pub unit: String,
    pub values: Vec<f64>,
}

/// What `SERVER check CONFIG` prints on its standard output (as TOML) when the
/// server's table of CONFIG is valid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckReport {
    pub server: String,
    pub build_id: String,
    pub protocol_version: u32,
    /// Spatial dimension of the discretization the table describes.
    pub dim: u32,
    /// Entities of the discretization (FE nodes or particles).
    pub entities: u64,
    /// Fields it publishes.
    pub gives: Vec<FieldId>,
    /// Fields it reads.
    pub takes: Vec<FieldId>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldSpec {
    pub id: FieldId,
    pub entities: u64,
    pub components: u32,
}

/// A server's discretization, published once at setup on the server's geometry service
/// (bincode, behind a [`crate::GeometryHeader`]); the service keeps it for late subscribers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Geometry {
    Mesh(MeshGeometry),
    Particles(ParticleGeometry),
}

impl Geometry {
    pub fn dim(&self) -> u32 {
        match self {
            Geometry::Mesh(m) => m.dim,
            Geometry::Particles(p) => p.dim,
        }
    }
}

/// Cells of one kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellBlock {
    pub kind: CellKind,
    /// Node indices, nodes-per-cell per cell.
    pub cells: Vec<u32>,
    /// Region index (into [`MeshGeometry::region_names`]) per cell.
    pub regions: Vec<u32>,
}

/// A tagged boundary: facets given by node indices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoundaryFacets {
    pub tag: String,
    /// Node indices, `kind.nodes_per_facet()` per facet of the owning block's kind,
    /// oriented outward.
    pub facets: Vec<u32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshGeometry {
    pub dim: u32,
    /// `dim` coordinates per node, m.
    pub points: Vec<f64>,
    /// The cells, by kind; cell fields are ordered block by block.
    pub blocks: Vec<CellBlock>,
    pub region_names: Vec<String>,
    pub boundaries: Vec<BoundaryFacets>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParticleGeometry {
    pub dim: u32,
    /// Reference positions, `dim` per particle, m.
    pub positions: Vec<f64>,
    /// Particle volumes, m^dim (per unit thickness in 2D).
    pub volumes: Vec<f64>,
    /// Material block index (into `block_names`) per particle.
    pub block_ids: Vec<u32>,
    pub block_names: Vec<String>,
}

/// Advance over one coupling window `[start_tick, end_tick]`. Windows count from 1;
/// a field stamped with window `k` is the state at the end of window `k`, and
/// window 0 is the initial state each server publishes at setup.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepCommand {
    pub window: u64,
    pub iteration: u32,
    pub start_tick: u64,
    pub end_tick: u64,
}

/// A quantity of interest with its unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QoiValue {
    pub name: String,
    pub unit: String,
    pub value: f64,
}

impl QoiValue {
    pub fn new(name: impl Into<String>, unit: impl Into<String>, value: f64) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
            value,
        }
    }
}

/// Reply to [`StepCommand`], sent after the server published its fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepResult {
    pub window: u64,
    pub qois: Vec<QoiValue>,
    /// Wall time the server spent in physics for this window, s.
    pub compute_seconds: f64,
    /// Solver counters (sub-steps, factorisations, newly broken bonds, ...).
    pub counters: Vec<(String, u64)>,
}

/// A server could not do what it was asked; the run stops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServerError {
    pub message: String,
}
