//! The continua orchestrator: reads and validates a run configuration, starts
//! the flow and solid servers as child processes, checks their handshake, builds
//! the field mappings between their discretizations and advances coupled time
//! window by window, writing `qoi.csv` and `summary.json`.
//!
//! What it must not do: physics, or judge a server's table. Both discretizations come
//! from the servers' geometry services; the orchestrator only maps fields between them
//! ([`mapping`]) along the coupling plan ([`plan`]). It links no server crate: each
//! server's table is checked by that server's executable (`EXE check CONFIG`), so a
//! swapped build is judged by its own code.

pub mod config;
pub mod coupling;
pub mod launch;
pub mod mapping;
pub mod outcome;
pub mod output;
pub mod plan;
pub mod plot;
pub mod progress;
pub mod summary;
