//! The continua orchestrator: reads and validates a run configuration, starts
//! the flow and solid servers as child processes, checks their handshake, builds
//! the field mappings between their discretizations and advances coupled time
//! window by window, writing `qoi.csv` and `summary.json`.
//!
//! What it must not do: physics. Both discretizations come from the servers'
//! handshakes; the orchestrator only maps fields between them ([`mapping`]).
//! It depends on the server libraries for their *config types* only, so that
//! `orchestrator check` validates every key before any process starts.

pub mod config;
pub mod coupling;
pub mod launch;
pub mod mapping;
pub mod output;
pub mod summary;
