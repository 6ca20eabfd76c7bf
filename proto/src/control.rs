//! Control messages: handshake, setup, step command, step result, error.
//! Encoded with bincode 2 by [`crate::codec`].

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

use crate::{CellKind, FieldId};

/// Header of every control sample. Its layout and type name never change, so a
/// peer of another protocol version is still understood well enough to be refused.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name("continua.ControlHeader"))]
#[repr(C)]
pub struct ControlHeader {
    pub protocol_version: u32,
    pub _reserved: u32,
    /// Per-sender message counter, from 0.
    pub sequence: u64,
}

/// Orchestrator → server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ToServer {
    Setup(Setup),
    Step(StepCommand),
    Shutdown,
}

/// Server → orchestrator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ToOrchestrator {
    Hello(Hello),
    Ready(Ready),
    StepDone(StepResult),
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
    /// The server's table of the run configuration, as TOML text.
    pub config_toml: String,
    /// Length of one tick, s. Wire times are integer ticks.
    pub tick_seconds: f64,
}

/// Reply to [`Setup`]: the server built its discretization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ready {
    pub geometry: Geometry,
    /// Entities (nodes, cells or particles) and components of every field it publishes.
    pub outputs: Vec<FieldSpec>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FieldSpec {
    pub id: FieldId,
    pub entities: u64,
    pub components: u32,
}

/// A server's discretization, sent once at setup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Geometry {
    Mesh(MeshGeometry),
    Particles(ParticleGeometry),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshGeometry {
    pub dim: u32,
    pub kind: CellKind,
    /// `dim` coordinates per node, m.
    pub points: Vec<f64>,
    /// Node indices, nodes-per-cell per cell.
    pub cells: Vec<u32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParticleGeometry {
    pub dim: u32,
    /// Reference positions, `dim` per particle, m.
    pub positions: Vec<f64>,
    /// Particle volumes, m^dim (per unit thickness in 2D).
    pub volumes: Vec<f64>,
    pub block_ids: Vec<u32>,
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
