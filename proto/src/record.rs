//! Records: what a recorder process receives and writes to disk.
//!
//! A record of window `w` is the state at the end of window `w`: each server publishes a
//! [`ServerRecord`] (the fields a user looks at) on its record service when the
//! orchestrator sends [`crate::ToServer::Record`], and the orchestrator publishes a
//! [`RunRecord`] (the run's description, the QoI rows since the last record and, every
//! `checkpoint_every` windows, a [`RunCheckpoint`]). A recorder answers each completed
//! record with [`RecorderStatus::Recorded`] once it is on disk; the orchestrator waits
//! for that answer rather than let a record be dropped.

use serde::{Deserialize, Serialize};

use crate::{Checkpoint, Location, Role};

/// Capability a server announces when it answers [`crate::ToServer::Record`].
pub const CAPABILITY_RECORD: &str = "record";

/// One recorded field of one server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordField {
    /// Field name as written to disk, e.g. `pressure`, `darcy_velocity`.
    pub name: String,
    /// Unit, e.g. `Pa`, `m/s`, `-`.
    pub unit: String,
    /// The entities the values belong to.
    pub location: Location,
    /// Values per entity (1: scalar; `dim`: vector).
    pub components: u32,
    /// `components` values per entity, entity by entity.
    pub values: Vec<f64>,
}

impl RecordField {
    pub fn scalar(name: &str, unit: &str, location: Location, values: Vec<f64>) -> Self {
        Self {
            name: name.to_string(),
            unit: unit.to_string(),
            location,
            components: 1,
            values,
        }
    }
    pub fn vector(
        name: &str,
        unit: &str,
        location: Location,
        components: u32,
        values: Vec<f64>,
    ) -> Self {
        Self {
            name: name.to_string(),
            unit: unit.to_string(),
            location,
            components,
            values,
        }
    }
    /// Number of entities.
    pub fn entities(&self) -> usize {
        self.values.len() / self.components.max(1) as usize
    }
}

/// What a server publishes for one record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServerRecord {
    pub window: u64,
    /// End tick of the window.
    pub tick: u64,
    /// `tick * tick_seconds`, s.
    pub time: f64,
    pub fields: Vec<RecordField>,
}

/// The run as the recorder describes it in the file's attributes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub run_id: String,
    /// The run configuration file and its full text.
    pub config_file: String,
    pub config_text: String,
    /// The servers of the run (one or both); the other's build id is empty.
    pub roles: Vec<Role>,
    pub flow_build_id: String,
    pub solid_build_id: String,
    pub orchestrator_build_id: String,
    pub tick_seconds: f64,
    /// Windows between records.
    pub record_every: u64,
    /// Windows between checkpoints (0: none).
    pub checkpoint_every: u64,
    pub windows_planned: u64,
}

/// One QoI column: `<server>.<qoi>` and its unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QoiColumn {
    pub name: String,
    pub unit: String,
}

/// One row of the QoI series (one per window, as in `qoi.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QoiRow {
    pub window: u64,
    /// s.
    pub time: f64,
    pub values: Vec<f64>,
}

/// The orchestrator's part of a record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub window: u64,
    pub tick: u64,
    pub time: f64,
    pub info: RunInfo,
    pub qoi_columns: Vec<QoiColumn>,
    /// The QoI rows the recorder has not had yet (every row of the run for a recorder
    /// that just attached), in window order.
    pub qoi_rows: Vec<QoiRow>,
    /// Which servers sent a [`ServerRecord`] for this window.
    pub flow_record: bool,
    pub solid_record: bool,
    pub checkpoint: Option<RunCheckpoint>,
    /// The run ends after this record: the recorder may finish its file.
    pub last: bool,
}

/// Everything a restart needs: both servers' states and the orchestrator's, at the end of
/// `window`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunCheckpoint {
    pub window: u64,
    pub end_tick: u64,
    /// The orchestrator's own state (bincode of its type: only the same build reads it).
    pub orchestrator_build_id: String,
    pub orchestrator: Vec<u8>,
    /// Each server's state; `None` for a server the run does not have.
    pub flow: Option<Checkpoint>,
    pub solid: Option<Checkpoint>,
}

/// Recorder → orchestrator, on the run's recorder status service.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum RecorderStatus {
    /// A recorder has subscribed to every record service and wants the records from now on.
    Attached { pid: u32, out_dir: String },
    /// Everything of `window`'s record is on disk (flushed).
    Recorded { pid: u32, window: u64 },
    /// The recorder stops taking records (it leaves the run).
    Detached { pid: u32 },
    /// The recorder cannot go on.
    Failed { pid: u32, message: String },
}

impl RecorderStatus {
    pub fn pid(&self) -> u32 {
        match self {
            RecorderStatus::Attached { pid, .. }
            | RecorderStatus::Recorded { pid, .. }
            | RecorderStatus::Detached { pid }
            | RecorderStatus::Failed { pid, .. } => *pid,
        }
    }
}
