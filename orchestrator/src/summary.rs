//! `summary.json`: what ran, how far it got, how long each part took, final QoIs.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

#[derive(Debug, Default, Serialize)]
pub struct Summary {
    pub run_id: String,
    pub config: String,
    /// `completed` or `failed`.
    pub status: String,
    /// The error that stopped a failed run.
    pub error: Option<String>,
    pub servers: Vec<ServerInfo>,
    pub discretization: Discretization,
    pub windows_planned: u64,
    pub windows_completed: u64,
    /// End time of the last completed window, s.
    pub final_time: f64,
    pub wall_seconds: f64,
    pub timing: Timing,
    /// `<server>.<qoi>` of the last completed window.
    pub final_qois: BTreeMap<String, f64>,
    /// Solver counters summed over the windows.
    pub counters: BTreeMap<String, u64>,
    /// The window a restarted run resumed after.
    pub restarted_from: Option<u64>,
    /// What was recorded (absent when the run did not get that far).
    pub recording: Option<RecordingSummary>,
    /// The PNG plots in the output directory.
    pub plots: Vec<String>,
    /// `<server>.<name>`: parameters the servers derived from their tables at setup
    /// (e.g. `solid.critical_stretch`, `solid.kl_eigenvalues`).
    pub derived: BTreeMap<String, DerivedSummary>,
}

/// One derived parameter: its unit and value (a scalar) or values (a list).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DerivedSummary {
    pub unit: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<f64>>,
}

impl DerivedSummary {
    pub fn from_wire(d: &proto::DerivedValue) -> Self {
        let scalar = d.values.len() == 1;
        Self {
            unit: d.unit.clone(),
            value: scalar.then(|| d.values[0]),
            values: (!scalar).then(|| d.values.clone()),
        }
    }
}

#[derive(Debug, Default, Serialize)]
pub struct RecordingSummary {
    /// Records sent to recorders (0: no recorder was attached).
    pub records: u64,
    pub checkpoints: u64,
    /// f64 values in the servers' records.
    pub values: u64,
    /// Time the run waited for recorders, s.
    pub waiting_seconds: f64,
}

#[derive(Debug, Default, Serialize)]
pub struct ServerInfo {
    pub role: String,
    pub executable: String,
    pub build_id: String,
    pub protocol_version: u32,
    pub pid: u32,
}

#[derive(Debug, Default, Serialize)]
pub struct Discretization {
    pub nodes: usize,
    pub cells: usize,
    pub particles: usize,
}

/// Where the time went, s. `exchange` is the coupling loop minus both servers'
/// physics: mapping, shared-memory hand-offs, messages and wake-ups.
#[derive(Debug, Default, Clone, Serialize)]
pub struct Timing {
    pub setup_seconds: f64,
    pub coupling_seconds: f64,
    pub flow_compute_seconds: f64,
    pub solid_compute_seconds: f64,
    pub exchange_seconds: f64,
    pub mapping_seconds: f64,
    pub flow_round_trip_seconds: f64,
    pub solid_round_trip_seconds: f64,
}

impl Summary {
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        let tmp = dir.join("summary.json.tmp");
        std::fs::write(&tmp, text + "\n")?;
        std::fs::rename(tmp, dir.join("summary.json"))
    }
}
