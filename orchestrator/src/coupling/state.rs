//! The orchestrator's evolving state: what a restart checkpoint holds besides the two
//! servers' states.

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use proto::{QoiColumn, QoiRow};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct OrchestratorState {
    /// The last completed window (0: the initial state).
    pub window: u64,
    /// The end tick of that window.
    pub tick: u64,
    /// The next window's length under `[coupling.adaptive]` (0 until the run sets it).
    pub length: super::adaptive::WindowLength,
    /// The last window each server finished, by [`proto::Role::wire`].
    pub finished: [u64; 2],
    /// Every QoI row of the run so far (`qoi.csv` is rewritten from them on restart).
    pub qoi_columns: Vec<QoiColumn>,
    pub qoi_rows: Vec<QoiRow>,
    /// The end tick of each row's window.
    pub row_ticks: Vec<u64>,
    /// Solver counters summed over the windows.
    pub counters: BTreeMap<String, u64>,
}

impl OrchestratorState {
    pub fn encode(&self) -> Result<Vec<u8>> {
        Ok(proto::codec::encode(self)?)
    }

    pub fn decode(bytes: &[u8]) -> Result<Self> {
        proto::codec::decode(bytes, proto::PROTOCOL_VERSION).context(
            "the checkpoint's orchestrator state is unreadable (written by another build?)",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_round_trips() {
        let s = OrchestratorState {
            window: 7,
            tick: 70,
            length: super::super::adaptive::WindowLength {
                ticks: 5,
                quiet: 1,
                resume: Some(40),
            },
            finished: [7, 7],
            qoi_columns: vec![QoiColumn {
                name: "flow.flux_top".into(),
                unit: "m^2/s".into(),
            }],
            qoi_rows: vec![QoiRow {
                window: 1,
                time: 0.5,
                values: vec![f64::NAN],
            }],
            row_ticks: vec![10],
            counters: [("flow.solves".to_string(), 3)].into_iter().collect(),
        };
        let back = OrchestratorState::decode(&s.encode().unwrap()).unwrap();
        assert_eq!(back.window, 7);
        assert_eq!(back.qoi_rows[0].values[0].to_bits(), f64::NAN.to_bits());
        assert_eq!(back.counters, s.counters);
        assert_eq!(
            (back.tick, back.length, back.row_ticks),
            (70, s.length, vec![10])
        );
        assert!(OrchestratorState::decode(&[1, 2, 3]).is_err());
    }
}
