//! `recorder`: the files of a continua run — `fields.h5` (HDF5 heavy data: meshes,
//! record fields, the QoI table and restart checkpoints) and `fields.xdmf` (the XDMF 3
//! light data ParaView opens) — and the readers the orchestrator uses for restarts and
//! plots.
//!
//! The library is physics-free and IPC-free: it only turns the wire types of [`proto`]
//! (a [`proto::RunInfo`], [`proto::Geometry`], [`proto::RunRecord`],
//! [`proto::ServerRecord`]) into files and back. What it must not do: talk to other
//! processes (the `recorder` executable, behind the `attach` feature, receives the
//! records over iceoryx2 and calls this library), interpret the fields (no units
//! conversion, no mapping, no physics) or decode the checkpoint states (their bytes
//! belong to the server builds that wrote them).
//!
//! # Layout of `fields.h5`
//!
//! ```text
//! /                               attrs: format = "continua-fields", format_version (u32) = 1,
//! │                                      run_id, config_file, config_text, flow_build_id,
//! │                                      solid_build_id, orchestrator_build_id (strings),
//! │                                      protocol_version (u32), tick_seconds (f64),
//! │                                      record_every, checkpoint_every, windows_planned (u64)
//! ├── flow/                       attrs: geometry = "mesh", dim (u32)
//! │   ├── points                  f64 [n_nodes, 3] (z = 0 in 2D)   attrs: units = "m", dim
//! │   ├── cells/
//! │   │   └── <kind>              i64 [n, nodes_per_cell], one per block (tri3 | quad4 | tet4 | hex8;
//! │   │                               a second block of one kind is <kind>_<block index>)
//! │   │                               attrs: kind, block_index (u32), first_cell (u64: the
//! │   │                                      block's offset in cell-ordered fields)
//! │   ├── regions                 u32 [n_cells] (cell order)       attrs: region_names (string [k])
//! │   ├── boundaries/
//! │   │   └── <tag>               i64 [n_facets, nodes_per_facet] (i64 [len] if the blocks'
//! │   │                               facet sizes differ)          attrs: tag, index (u32)
//! │   └── mixed_topology          i64 [len], only with more than one block: XDMF mixed
//! │                                   topology (type id 4/5/6/9, then the cell's nodes, per cell)
//! ├── solid/                      attrs: geometry = "particles", dim (u32)
//! │   ├── points                  f64 [n, 3] (reference positions, z = 0 in 2D)  attrs: units, dim
//! │   ├── volumes                 f64 [n]                 attrs: units = "m^3" (3D) | "m^2" (2D)
//! │   ├── block_ids               u32 [n]                 attrs: block_names (string [k])
//! │   └── vertices                i64 [n] = 0..n (the Polyvertex connectivity of the XDMF)
//! ├── records/
//! │   └── <window %08d>/          attrs: window (u64), tick (u64), time (f64), last (u8)
//! │       ├── flow/<field>        f64 [n] (scalar) | f64 [n, 3] (2 or 3 components, zero-padded
//! │       │                           to 3) | f64 [n, c] (c > 3); the group only if flow sent a record
//! │       │                           attrs: unit, location ("nodes" | "cells" | "particles"),
//! │       │                                  components (u32, the original count),
//! │       │                                  index (u32, the field's place in the record)
//! │       └── solid/<field>       (same)
//! ├── qoi/
//! │   └── table                   f64 [rows, 2 + n_qoi], chunked, extendible in rows:
//! │                                   columns window, time, then the QoIs, one row per window
//! │                                   attrs: columns (string [2 + n_qoi]: "window", "time",
//! │                                          then `<server>.<qoi>`), units (string [2 + n_qoi]:
//! │                                          "-", "s", then the QoI units)
//! └── checkpoints/
//!     └── <window %08d>/          attrs: window (u64), end_tick (u64), orchestrator_build_id
//!         ├── orchestrator        u8 [len]
//!         ├── flow                u8 [len]  attrs: server, build_id, window (u64), end_tick (u64)
//!         └── solid               u8 [len]  attrs: server, build_id, window (u64), end_tick (u64)
//! ```
//!
//! Strings are variable-length UTF-8. The file uses the earliest HDF5 format the data
//! allows (superblock version 0): a file left by a killed writer carries no "open for
//! write" mark, so `h5dump` and the readers here open it.

pub mod h5;
mod hdf;
pub mod read;
#[cfg(test)]
mod testdata;
pub mod xdmf;

use std::path::{Path, PathBuf};

pub use h5::{BlockIndex, FieldIndex, FieldsFile, GeometryIndex, RecordIndex};
pub use read::{
    last_checkpoint, last_record, qoi_table, read_geometry, read_run_info, record, record_windows,
};
pub use xdmf::write_xdmf;

/// Value of the root attribute `format`.
pub const FORMAT: &str = "continua-fields";
/// Value of the root attribute `format_version`; bump it on any change of the layout.
pub const FORMAT_VERSION: u32 = 1;
/// File name of the HDF5 file in a run's output directory.
pub const FIELDS_H5: &str = "fields.h5";
/// File name of the XDMF file, beside [`FIELDS_H5`].
pub const FIELDS_XDMF: &str = "fields.xdmf";

/// What went wrong, always with the file, the object in it (an HDF5 path such as
/// `/records/00000012/flow/pressure`, or `-` for the file itself) and the reason.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// The HDF5 library refused an operation.
    #[error("{}: {object}: {action} failed: {error}", file.display())]
    Hdf5 {
        file: PathBuf,
        object: String,
        action: String,
        error: hdf5::Error,
    },
    /// Reading or writing a plain file (the XDMF) failed.
    #[error("{}: {action} failed: {error}", file.display())]
    Io {
        file: PathBuf,
        action: String,
        error: std::io::Error,
    },
    /// The data handed to the writer does not fit (lengths, names, a record written twice).
    #[error("{}: {object}: {reason}", file.display())]
    Invalid {
        file: PathBuf,
        object: String,
        reason: String,
    },
    /// The file does not hold what the reader needs (no checkpoint, no geometry).
    #[error("{}: {object}: {reason}", file.display())]
    NotFound {
        file: PathBuf,
        object: String,
        reason: String,
    },
    /// The file holds the object, but not in the layout this crate writes.
    #[error("{}: {object}: {reason}", file.display())]
    Malformed {
        file: PathBuf,
        object: String,
        reason: String,
    },
}

impl RecorderError {
    /// The file the error is about.
    pub fn file(&self) -> &Path {
        match self {
            RecorderError::Hdf5 { file, .. }
            | RecorderError::Io { file, .. }
            | RecorderError::Invalid { file, .. }
            | RecorderError::NotFound { file, .. }
            | RecorderError::Malformed { file, .. } => file,
        }
    }
}

/// Name of the group of window `w` under `/records` and `/checkpoints`: `%08d`.
pub fn window_name(window: u64) -> String {
    format!("{window:08}")
}

/// The name a [`proto::Location`] has in the `location` attribute.
pub fn location_name(location: proto::Location) -> &'static str {
    match location {
        proto::Location::Nodes => "nodes",
        proto::Location::Cells => "cells",
        proto::Location::Particles => "particles",
    }
}

/// Inverse of [`location_name`].
pub fn location_from_name(name: &str) -> Option<proto::Location> {
    match name {
        "nodes" => Some(proto::Location::Nodes),
        "cells" => Some(proto::Location::Cells),
        "particles" => Some(proto::Location::Particles),
        _ => None,
    }
}

/// Inverse of [`proto::CellKind::name`].
pub fn cell_kind_from_name(name: &str) -> Option<proto::CellKind> {
    [
        proto::CellKind::Tri3,
        proto::CellKind::Quad4,
        proto::CellKind::Tet4,
        proto::CellKind::Hex8,
    ]
    .into_iter()
    .find(|k| k.name() == name)
}

/// XDMF topology type id of a cell kind (in `/flow/mixed_topology`).
pub fn xdmf_type_id(kind: proto::CellKind) -> i64 {
    match kind {
        proto::CellKind::Tri3 => 4,
        proto::CellKind::Quad4 => 5,
        proto::CellKind::Tet4 => 6,
        proto::CellKind::Hex8 => 9,
    }
}
