//! [`MeshError`]: errors from mesh construction, generation, import and reading.

use crate::CellKind;

/// Errors from mesh construction, generation and import.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// `dim` does not match the cell kind.
    #[error("dimension {dim} does not match cell kind {kind:?} (dimension {expected})")]
    Dimension {
        dim: usize,
        kind: CellKind,
        expected: usize,
    },
    /// A flat array has a length that is not a multiple of its stride.
    #[error("`{array}` has length {len}, not a multiple of {stride}")]
    Length {
        array: &'static str,
        len: usize,
        stride: usize,
    },
    /// A node coordinate is NaN or infinite.
    #[error("node {node} has a non-finite coordinate")]
    NonFinitePoint { node: usize },
    /// A cell refers to a node that does not exist.
    #[error("cell {cell} refers to node {node}, but the mesh has {num_nodes} nodes")]
    CellNodeOutOfRange {
        cell: usize,
        node: u32,
        num_nodes: usize,
    },
    /// A cell is inverted (clockwise in 2D, negative Jacobian in 3D) or degenerate.
    /// `signed_area` is the signed corner area (2D), the signed volume (Tet4, `corner` 0) or
    /// the Jacobian determinant at `corner` (Hex8); `tolerance` is relative to h^dim.
    #[error("cell {cell} is inverted or degenerate: signed area/volume {signed_area:e} at corner {corner} (relative tolerance {tolerance:e})")]
    InvalidCell {
        cell: usize,
        corner: usize,
        signed_area: f64,
        tolerance: f64,
    },
    /// A boundary facet refers to a node that does not exist.
    #[error(
        "boundary `{name}` facet {facet} refers to node {node}, but the mesh has {num_nodes} nodes"
    )]
    FacetNodeOutOfRange {
        name: String,
        facet: usize,
        node: u32,
        num_nodes: usize,
    },
    /// A 2D boundary facet is not an edge of any cell.
    #[error("boundary `{name}` facet {facet} ({a}, {b}) is not an edge of any cell")]
    FacetNotOnCell {
        name: String,
        facet: usize,
        a: u32,
        b: u32,
    },
    /// A 3D boundary facet is not a face of any cell.
    #[error("boundary `{name}` facet {facet} {nodes:?} is not a face of any cell")]
    FaceNotOnCell {
        name: String,
        facet: usize,
        nodes: Vec<u32>,
    },
    /// Two boundaries share a name.
    #[error("boundary name `{name}` is used twice")]
    DuplicateBoundary { name: String },
    /// The mesh has more nodes than `u32` can index.
    #[error("too many nodes ({num_nodes}) for u32 node indices")]
    TooManyNodes { num_nodes: usize },
    /// A generator parameter is invalid.
    #[error("generator parameter `{name}`: {reason}")]
    InvalidParameter { name: &'static str, reason: String },
    /// `cell_regions` does not have one entry per cell.
    #[error("{len} cell regions given for {num_cells} cells")]
    RegionLength { len: usize, num_cells: usize },
    /// A cell's region id has no name.
    #[error("cell {cell} has region id {region}, but only {num_regions} region names exist")]
    RegionOutOfRange {
        cell: usize,
        region: u32,
        num_regions: usize,
    },
    /// Two regions share a name.
    #[error("region name `{name}` is used twice")]
    DuplicateRegion { name: String },
    /// The file could not be read.
    #[error("cannot read: {message}")]
    Io { message: String },
    /// The data is not a Gmsh MSH 4.1 file (or mshio could not parse it).
    #[error("not a Gmsh MSH 4.1 file: {reason}")]
    GmshFormat { reason: String },
    /// A Gmsh element type this crate cannot use (as a cell or as a boundary facet).
    #[error("Gmsh element {element}: element type {type_number} ({type_name}) is not supported (supported: 1 line, 2 triangle, 3 quadrangle, 4 tetrahedron, 5 hexahedron, 15 point)")]
    GmshElementType {
        type_number: i64,
        type_name: String,
        element: u64,
    },
    /// Cells of more than one kind in one mesh.
    #[error("mixed cell kinds in one mesh ({kinds}): not supported yet, mesh with one element type (e.g. recombine all surfaces or none)")]
    GmshMixedCells { kinds: String },
    /// A Gmsh element is unusable (inverted, degenerate, not on a cell, unknown node, ...).
    #[error("Gmsh element {element}: {reason}")]
    GmshElement { element: u64, reason: String },
    /// An error in a file (wraps the other variants with the path).
    #[error("{path}: {source}")]
    File {
        path: String,
        source: Box<MeshError>,
    },
}
