//! `summary.json`: what ran, how far it got, how long each part took, final QoIs.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

#[derive(Debug, Default, Serialize)]
pub struct Summary {
    pub run_id: String,
    pub config: String,
    /// SHA-256 of the config file's bytes; a copy of the file is `config.toml` beside
    /// this summary.
    pub config_sha256: String,
    /// UTC, RFC 3339, when the run started and when this summary was written.
    pub started_at: String,
    pub ended_at: String,
    /// The orchestrator that ran: build id (crate version + git revision), executable and
    /// the SHA-256 of its bytes (a copied or rebuilt binary differs here, not in the id).
    pub orchestrator: BuildInfo,
    /// Worker threads per server: `RAYON_NUM_THREADS` (which the servers inherit) or,
    /// unset, the CPUs available to this process.
    pub threads_per_server: usize,
    /// Where `threads_per_server` came from: `RAYON_NUM_THREADS` or `available CPUs`.
    pub threads_source: String,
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
    /// The config's `[[outcome]]`s, from the QoI rows of the completed windows.
    pub outcomes: BTreeMap<String, crate::outcome::OutcomeSummary>,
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

/// A binary's identity.
#[derive(Debug, Default, Serialize)]
pub struct BuildInfo {
    pub build_id: String,
    pub executable: String,
    /// SHA-256 of the executable's bytes (empty if it could not be read).
    pub sha256: String,
}

#[derive(Debug, Default, Serialize)]
pub struct ServerInfo {
    pub role: String,
    pub executable: String,
    pub build_id: String,
    /// SHA-256 of the executable's bytes (empty if it could not be read).
    pub sha256: String,
    pub protocol_version: u32,
    pub pid: u32,
}

#[derive(Debug, Default, Serialize)]
pub struct Discretization {
    pub nodes: usize,
    pub cells: usize,
    pub particles: usize,
}

/// Where the time went, s. `exchange` is the coupling loop minus the servers' physics
/// on the wall clock (under `parallel`, the slower server's of each window): mapping,
/// shared-memory hand-offs, messages and wake-ups.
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

impl Timing {
    /// Adds one step of `role`: its round trip (command to answer) and compute time, s.
    pub fn add_step(&mut self, role: proto::Role, round_trip: f64, compute: f64) {
        match role {
            proto::Role::Flow => {
                self.flow_round_trip_seconds += round_trip;
                self.flow_compute_seconds += compute;
            }
            proto::Role::Solid => {
                self.solid_round_trip_seconds += round_trip;
                self.solid_compute_seconds += compute;
            }
        }
    }
}

/// Hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Hex SHA-256 of the file at `path`, or empty when it cannot be read (the summary says
/// what it can; the run does not stop for it).
pub fn file_sha256(path: &Path) -> String {
    match std::fs::read(path) {
        Ok(bytes) => sha256_hex(&bytes),
        Err(e) => {
            tracing::warn!("cannot hash {}: {e}", path.display());
            String::new()
        }
    }
}

/// UTC RFC 3339 with seconds, e.g. `2026-12-17T12:30:46Z`.
pub fn utc(t: std::time::SystemTime) -> String {
    humantime::format_rfc3339_seconds(t).to_string()
}

/// Worker threads per server and where the number came from (summary.json).
pub fn threads_per_server() -> (usize, String) {
    let from_env = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&n| n > 0);
    match from_env {
        Some(n) => (n, "RAYON_NUM_THREADS".into()),
        None => (
            std::thread::available_parallelism().map_or(1, |n| n.get()),
            "available CPUs".into(),
        ),
    }
}

impl Summary {
    pub fn write(&mut self, dir: &Path) -> std::io::Result<()> {
        self.ended_at = utc(std::time::SystemTime::now());
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        let tmp = dir.join("summary.json.tmp");
        std::fs::write(&tmp, text + "\n")?;
        std::fs::rename(tmp, dir.join("summary.json"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_and_times_have_their_standard_forms() {
        // FIPS 180-2 test vector.
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let t = std::time::UNIX_EPOCH + std::time::Duration::from_secs(1_797_510_646);
        assert_eq!(utc(t), "2026-12-17T12:30:46Z");
        assert_eq!(file_sha256(Path::new("/nonexistent/continua")), "");
    }
}
