//! `proto`: the one contract between continua processes.
//!
//! Everything that crosses a process boundary is defined here and nowhere else:
//! the protocol version, the run-id-prefixed service names, the zero-copy field
//! header, the control messages (serde types encoded with bincode 2, in [`codec`]),
//! and, behind the default `ipc` feature, the thin iceoryx2 plumbing both sides use
//! (`channel`) and the server message loop (`server`). Without `ipc` it is the wire types
//! only, which the physics libraries share (cell kinds, QoI values) without linking any IPC.
//!
//! What it must not do: physics, configuration parsing, or file I/O. A server
//! built from another revision can be swapped in as long as it speaks the same
//! [`PROTOCOL_VERSION`]; the orchestrator refuses any other version at the handshake.

pub mod cell;
#[cfg(feature = "ipc")]
pub mod channel;
pub mod codec;
pub mod control;
pub mod field;
pub mod names;
pub mod record;
#[cfg(feature = "ipc")]
pub mod server;

pub use cell::{CellKind, FacetKind};
pub use control::*;
pub use field::{CellReduction, FieldHeader, FieldId, GeometryHeader, Location, RecordHeader};
pub use names::{Role, ServiceNames};
pub use record::*;

/// Version of the wire protocol (control messages and field layout). Bump it on
/// any change to a type in this crate.
pub const PROTOCOL_VERSION: u32 = 7;

/// A build id for the handshake: crate name, crate version and git revision.
pub fn build_id(crate_name: &str, crate_version: &str) -> String {
    format!(
        "{crate_name} {crate_version} ({})",
        env!("CONTINUA_GIT_REVISION")
    )
}

/// Errors of the wire layer.
#[derive(Debug, thiserror::Error)]
pub enum ProtoError {
    #[error("invalid run id {run_id:?}: {reason}")]
    InvalidRunId { run_id: String, reason: String },
    #[error("iceoryx2 {operation} failed for service `{service}`: {detail}")]
    Ipc {
        operation: &'static str,
        service: String,
        detail: String,
    },
    #[error("could not encode a control message: {0}")]
    Encode(String),
    #[error("could not decode a control message (protocol version {version}): {detail}")]
    Decode { version: u32, detail: String },
    #[error("`{field}` field refused: {what} is {got}, expected {expected}")]
    FieldMismatch {
        field: String,
        what: &'static str,
        got: String,
        expected: String,
    },
    #[error("no `{field}` field arrived for window {window}")]
    FieldMissing { field: String, window: u64 },
    #[error("the {role} geometry is not valid: {detail}")]
    Geometry { role: String, detail: String },
    #[error("bad record on `{service}`: {detail}")]
    Record { service: String, detail: String },
    #[error("field `{field}` has {got} values, this channel takes at most {max}")]
    FieldTooLong {
        field: String,
        got: usize,
        max: usize,
    },
}

#[cfg(feature = "ipc")]
pub(crate) fn ipc_err(
    operation: &'static str,
    service: &str,
    detail: impl std::fmt::Debug,
) -> ProtoError {
    ProtoError::Ipc {
        operation,
        service: service.to_string(),
        detail: format!("{detail:?}"),
    }
}
