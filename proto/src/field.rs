//! Field channels: zero-copy `[f64]` slices behind a small `repr(C)` header.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

/// The fields that cross process boundaries. Values are stable wire ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u32)]
pub enum FieldId {
    /// Pore pressure at the FE nodes, Pa (flow-server → orchestrator).
    Pressure = 1,
    /// Damage per particle, 0..1 (solid-server → orchestrator).
    Damage = 2,
    /// Displacement per particle, `dim` components each, m (solid-server → recorder).
    Displacement = 3,
    /// Pore pressure mapped to the particles, Pa (orchestrator → solid-server).
    PressureOnParticles = 4,
    /// Damage mapped to the FE cells, 0..1 (orchestrator → flow-server).
    DamageOnCells = 5,
    /// Temperature at the FE nodes, K (flow-server → orchestrator).
    Temperature = 6,
    /// Dilatation θ (volumetric strain) per particle, dimensionless (solid-server →
    /// orchestrator).
    Dilatation = 7,
    /// Crack opening per particle, m: the largest elongation |Y| − |ξ| of the particle's
    /// broken bonds, 0 without any (solid-server → orchestrator).
    CrackOpening = 8,
    /// Temperature mapped to the particles, K (orchestrator → solid-server: thermal strain).
    TemperatureOnParticles = 9,
    /// Volumetric strain mapped to the FE cells, dimensionless (orchestrator →
    /// flow-server: the Biot term).
    VolumetricStrainOnCells = 10,
    /// Crack opening mapped to the FE cells, m: the largest of the cell's particles
    /// (orchestrator → flow-server: the cubic law).
    CrackOpeningOnCells = 11,
}

impl FieldId {
    pub const ALL: [FieldId; 11] = [
        FieldId::Pressure,
        FieldId::Damage,
        FieldId::Displacement,
        FieldId::PressureOnParticles,
        FieldId::DamageOnCells,
        FieldId::Temperature,
        FieldId::Dilatation,
        FieldId::CrackOpening,
        FieldId::TemperatureOnParticles,
        FieldId::VolumetricStrainOnCells,
        FieldId::CrackOpeningOnCells,
    ];
    pub fn key(self) -> &'static str {
        match self {
            FieldId::Pressure => "pressure",
            FieldId::Damage => "damage",
            FieldId::Displacement => "displacement",
            FieldId::PressureOnParticles => "pressure_on_particles",
            FieldId::DamageOnCells => "damage_on_cells",
            FieldId::Temperature => "temperature",
            FieldId::Dilatation => "dilatation",
            FieldId::CrackOpening => "crack_opening",
            FieldId::TemperatureOnParticles => "temperature_on_particles",
            FieldId::VolumetricStrainOnCells => "volumetric_strain_on_cells",
            FieldId::CrackOpeningOnCells => "crack_opening_on_cells",
        }
    }
    pub fn from_key(key: &str) -> Option<FieldId> {
        FieldId::ALL.into_iter().find(|f| f.key() == key)
    }
    pub fn from_wire(v: u32) -> Option<FieldId> {
        FieldId::ALL.into_iter().find(|f| *f as u32 == v)
    }
    /// One value per entity (all but the displacement, which has `dim`).
    pub fn is_scalar(self) -> bool {
        self != FieldId::Displacement
    }
    /// The entities the field's values belong to.
    pub fn location(self) -> Location {
        match self {
            FieldId::Pressure | FieldId::Temperature => Location::Nodes,
            FieldId::DamageOnCells
            | FieldId::VolumetricStrainOnCells
            | FieldId::CrackOpeningOnCells => Location::Cells,
            FieldId::Damage
            | FieldId::Displacement
            | FieldId::PressureOnParticles
            | FieldId::Dilatation
            | FieldId::CrackOpening
            | FieldId::TemperatureOnParticles => Location::Particles,
        }
    }
    /// How a particle field becomes a cell value: the volume-weighted mean (intensive
    /// fields: damage, strain) or the largest value in the cell (an opening: a crack that
    /// crosses the cell has its aperture there, however few of the cell's particles touch
    /// it).
    pub fn cell_reduction(self) -> CellReduction {
        match self {
            FieldId::CrackOpening => CellReduction::Max,
            _ => CellReduction::Mean,
        }
    }
}

/// How the particle values of one FE cell are reduced to the cell's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum CellReduction {
    /// Volume-weighted mean.
    Mean,
    /// Largest value.
    Max,
}

/// Where a field lives: on the FE nodes, the FE cells, or the particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Location {
    Nodes,
    Cells,
    Particles,
}

/// Header of a geometry sample (payload: the bincode of a [`crate::Geometry`]).
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("continua.GeometryHeader.v1")
)]
#[repr(C)]
pub struct GeometryHeader {
    pub protocol_version: u32,
    /// 0: flow-server, 1: solid-server.
    pub role: u32,
    pub run_id_hash: u64,
    /// Bytes of the payload.
    pub len: u64,
}

/// Header of every field sample. Time on the wire is integer: the window index
/// and the tick at the window's end; `time` is informative only.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("continua.FieldHeader.v1")
)]
#[repr(C)]
pub struct FieldHeader {
    pub protocol_version: u32,
    pub field_id: u32,
    pub run_id_hash: u64,
    /// Coupling window the values belong to (their state at the window's end).
    pub window: u64,
    /// Coupling iteration inside the window (0 for explicit schemes).
    pub iteration: u32,
    /// Values per entity (1 for scalars, `dim` for vectors).
    pub components: u32,
    /// End tick of the window.
    pub tick: u64,
    /// `tick * tick_seconds`, s.
    pub time: f64,
    /// Number of f64 values in the payload.
    pub len: u64,
}

/// Header of every sample on a record or recorder-status service (payload: the bincode
/// of a [`crate::ServerRecord`], [`crate::RunRecord`] or [`crate::RecorderStatus`]).
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("continua.RecordHeader.v1")
)]
#[repr(C)]
pub struct RecordHeader {
    pub protocol_version: u32,
    /// 0: flow-server, 1: solid-server, 2: orchestrator, 3: a recorder.
    pub source: u32,
    pub run_id_hash: u64,
    /// Window of the record (0 for a status message).
    pub window: u64,
    /// Bytes of the payload.
    pub len: u64,
}
