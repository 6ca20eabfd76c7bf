//! Finite-element mesh data shared by the flow server and the orchestrator.
//!
//! What is here: the mesh container ([`Mesh`]: nodes, cells, tagged boundaries), the reference
//! elements ([`shape`]: shape functions, gradients, quadrature), mesh generators
//! ([`generate`]) and point location ([`PointLocator`]: which cell contains a point, and the
//! shape-function weights there).
//!
//! Why a separate crate: the flow server assembles with these shape functions, and the
//! orchestrator's field mapping (FE nodal field → particles) interpolates with the very same
//! shape functions and point location. One implementation keeps the two consistent.
//!
//! What must not be here: process I/O or IPC, and physics. This crate knows geometry only.
//!
//! Conventions: coordinates are flat (`dim` values per node), cells are flat
//! (`nodes_per_cell` node indices per cell, counter-clockwise in 2D), and boundary facets are
//! flat (`nodes_per_facet` node indices per facet, oriented so the domain lies on the left in
//! 2D, i.e. the outward normal of facet `a → b` is `(t_y, −t_x)` for `t = b − a`).
//! Only 2D cells exist today; the types are dimension-generic so tetrahedra and hexahedra
//! can be added without breaking the API.

// `!(a > b)` is the NaN-safe comparison idiom here: NaN fails the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::collections::HashSet;

pub mod generate;
mod locate;
pub mod shape;

pub use locate::PointLocator;

/// Largest number of nodes per cell over all supported kinds (hexahedra later).
pub const MAX_NODES_PER_CELL: usize = 8;
/// Largest spatial dimension.
pub const MAX_DIM: usize = 3;

/// Cell (element) type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellKind {
    /// Linear triangle, reference element (0,0), (1,0), (0,1).
    Tri3,
    /// Bilinear quadrilateral, reference element [-1, 1]², nodes counter-clockwise from (−1,−1).
    Quad4,
}

impl CellKind {
    /// Spatial dimension of the cell.
    pub fn dim(self) -> usize {
        match self {
            CellKind::Tri3 | CellKind::Quad4 => 2,
        }
    }

    /// Number of nodes of one cell.
    pub fn nodes_per_cell(self) -> usize {
        match self {
            CellKind::Tri3 => 3,
            CellKind::Quad4 => 4,
        }
    }

    /// Number of nodes of one boundary facet (an edge in 2D).
    pub fn nodes_per_facet(self) -> usize {
        match self {
            CellKind::Tri3 | CellKind::Quad4 => 2,
        }
    }

    /// Facets of the reference cell as local node indices, in the cell's orientation.
    pub fn local_facets(self) -> &'static [&'static [usize]] {
        match self {
            CellKind::Tri3 => &[&[0, 1], &[1, 2], &[2, 0]],
            CellKind::Quad4 => &[&[0, 1], &[1, 2], &[2, 3], &[3, 0]],
        }
    }

    /// Lower-case name as used in configuration files.
    pub fn name(self) -> &'static str {
        match self {
            CellKind::Tri3 => "tri3",
            CellKind::Quad4 => "quad4",
        }
    }
}

/// A named set of boundary facets.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    /// Tag, e.g. `"left"`.
    pub name: String,
    /// Flat facet connectivity, `nodes_per_facet` node indices per facet, oriented so the
    /// domain is on the left (2D).
    pub facets: Vec<u32>,
}

impl Boundary {
    /// Number of facets.
    pub fn num_facets(&self, kind: CellKind) -> usize {
        self.facets.len() / kind.nodes_per_facet()
    }
}

/// Errors from mesh construction and generation.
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
    /// A cell is inverted (clockwise) or degenerate (zero area).
    #[error("cell {cell} is inverted or degenerate: signed area {signed_area:e} at corner {corner} (relative tolerance {tolerance:e})")]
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
    /// A boundary facet is not an edge of any cell.
    #[error("boundary `{name}` facet {facet} ({a}, {b}) is not an edge of any cell")]
    FacetNotOnCell {
        name: String,
        facet: usize,
        a: u32,
        b: u32,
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
}

/// An unstructured mesh of one cell kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Spatial dimension.
    pub dim: usize,
    /// Cell kind (one kind per mesh).
    pub kind: CellKind,
    /// Node coordinates, `dim` values per node, m.
    pub points: Vec<f64>,
    /// Cell connectivity, `nodes_per_cell` node indices per cell, counter-clockwise (2D).
    pub cells: Vec<u32>,
    /// Tagged boundaries.
    pub boundaries: Vec<Boundary>,
}

/// Relative tolerance on signed corner areas (relative to the squared cell size).
const DEGENERATE_TOL: f64 = 1e-12;

impl Mesh {
    /// Builds and validates a mesh.
    ///
    /// Checks array lengths, finite coordinates, node indices, orientation and
    /// non-degeneracy of every cell (each corner's signed area must exceed
    /// `1e-12 · h²`, `h` the cell's longest edge; for a quadrilateral this means convex and
    /// counter-clockwise), unique boundary names, and that every boundary facet is a cell edge.
    pub fn new(
        dim: usize,
        kind: CellKind,
        points: Vec<f64>,
        cells: Vec<u32>,
        boundaries: Vec<Boundary>,
    ) -> Result<Mesh, MeshError> {
        if dim != kind.dim() {
            return Err(MeshError::Dimension {
                dim,
                kind,
                expected: kind.dim(),
            });
        }
        if !points.len().is_multiple_of(dim) {
            return Err(MeshError::Length {
                array: "points",
                len: points.len(),
                stride: dim,
            });
        }
        let npc = kind.nodes_per_cell();
        if !cells.len().is_multiple_of(npc) {
            return Err(MeshError::Length {
                array: "cells",
                len: cells.len(),
                stride: npc,
            });
        }
        let num_nodes = points.len() / dim;
        if u32::try_from(num_nodes).is_err() {
            return Err(MeshError::TooManyNodes { num_nodes });
        }
        if let Some(pos) = points.iter().position(|x| !x.is_finite()) {
            return Err(MeshError::NonFinitePoint { node: pos / dim });
        }
        for (c, nodes) in cells.chunks_exact(npc).enumerate() {
            if let Some(&node) = nodes.iter().find(|&&n| n as usize >= num_nodes) {
                return Err(MeshError::CellNodeOutOfRange {
                    cell: c,
                    node,
                    num_nodes,
                });
            }
        }
        let mesh = Mesh {
            dim,
            kind,
            points,
            cells,
            boundaries,
        };
        for c in 0..mesh.num_cells() {
            mesh.check_cell(c)?;
        }
        mesh.check_boundaries()?;
        Ok(mesh)
    }

    fn check_cell(&self, c: usize) -> Result<(), MeshError> {
        let nodes = self.cell_nodes(c);
        let n = nodes.len();
        let p = |i: usize| self.point(nodes[i % n] as usize);
        let mut h2: f64 = 0.0;
        for i in 0..n {
            let (a, b) = (p(i), p(i + 1));
            h2 = h2.max((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2));
        }
        let tolerance = DEGENERATE_TOL * h2;
        for corner in 0..n {
            let (prev, here, next) = (p(corner + n - 1), p(corner), p(corner + 1));
            let signed_area = 0.5
                * ((next[0] - here[0]) * (prev[1] - here[1])
                    - (next[1] - here[1]) * (prev[0] - here[0]));
            // NaN-safe: `!(x > tol)`.
            if !(signed_area > tolerance) {
                return Err(MeshError::InvalidCell {
                    cell: c,
                    corner,
                    signed_area,
                    tolerance: DEGENERATE_TOL,
                });
            }
        }
        Ok(())
    }

    fn check_boundaries(&self) -> Result<(), MeshError> {
        let num_nodes = self.num_nodes();
        let mut names = HashSet::new();
        let mut edges = HashSet::new();
        for c in 0..self.num_cells() {
            let nodes = self.cell_nodes(c);
            for f in self.kind.local_facets() {
                let (a, b) = (nodes[f[0]], nodes[f[1]]);
                edges.insert((a.min(b), a.max(b)));
            }
        }
        let npf = self.kind.nodes_per_facet();
        for b in &self.boundaries {
            if !names.insert(b.name.as_str()) {
                return Err(MeshError::DuplicateBoundary {
                    name: b.name.clone(),
                });
            }
            if !b.facets.len().is_multiple_of(npf) {
                return Err(MeshError::Length {
                    array: "boundary facets",
                    len: b.facets.len(),
                    stride: npf,
                });
            }
            for (facet, f) in b.facets.chunks_exact(npf).enumerate() {
                if let Some(&node) = f.iter().find(|&&n| n as usize >= num_nodes) {
                    return Err(MeshError::FacetNodeOutOfRange {
                        name: b.name.clone(),
                        facet,
                        node,
                        num_nodes,
                    });
                }
                let (x, y) = (f[0], f[1]);
                if !edges.contains(&(x.min(y), x.max(y))) {
                    return Err(MeshError::FacetNotOnCell {
                        name: b.name.clone(),
                        facet,
                        a: x,
                        b: y,
                    });
                }
            }
        }
        Ok(())
    }

    /// Number of nodes.
    pub fn num_nodes(&self) -> usize {
        self.points.len() / self.dim
    }

    /// Number of cells.
    pub fn num_cells(&self) -> usize {
        self.cells.len() / self.kind.nodes_per_cell()
    }

    /// Coordinates of node `i` (`dim` values).
    pub fn point(&self, i: usize) -> &[f64] {
        &self.points[i * self.dim..(i + 1) * self.dim]
    }

    /// Node indices of cell `c`.
    pub fn cell_nodes(&self, c: usize) -> &[u32] {
        let npc = self.kind.nodes_per_cell();
        &self.cells[c * npc..(c + 1) * npc]
    }

    /// Copies the node coordinates of cell `c` into `out` (node-major, `dim` per node).
    pub fn cell_coords(&self, c: usize, out: &mut [f64]) {
        let dim = self.dim;
        for (k, &n) in self.cell_nodes(c).iter().enumerate() {
            out[k * dim..(k + 1) * dim].copy_from_slice(self.point(n as usize));
        }
    }

    /// Cell volume (area in 2D), m^dim. Exact for straight-sided cells (shoelace formula).
    pub fn cell_volume(&self, c: usize) -> f64 {
        let nodes = self.cell_nodes(c);
        let n = nodes.len();
        let mut twice = 0.0;
        for i in 0..n {
            let a = self.point(nodes[i] as usize);
            let b = self.point(nodes[(i + 1) % n] as usize);
            twice += a[0] * b[1] - a[1] * b[0];
        }
        0.5 * twice
    }

    /// Area centroid of cell `c` (unused components are 0).
    pub fn cell_centroid(&self, c: usize) -> [f64; 3] {
        let nodes = self.cell_nodes(c);
        let n = nodes.len();
        // Shift to the first node for round-off.
        let o = self.point(nodes[0] as usize);
        let (mut a2, mut cx, mut cy) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let a = self.point(nodes[i] as usize);
            let b = self.point(nodes[(i + 1) % n] as usize);
            let (ax, ay, bx, by) = (a[0] - o[0], a[1] - o[1], b[0] - o[0], b[1] - o[1]);
            let cross = ax * by - ay * bx;
            a2 += cross;
            cx += (ax + bx) * cross;
            cy += (ay + by) * cross;
        }
        [o[0] + cx / (3.0 * a2), o[1] + cy / (3.0 * a2), 0.0]
    }

    /// Boundary by tag.
    pub fn boundary(&self, name: &str) -> Option<&Boundary> {
        self.boundaries.iter().find(|b| b.name == name)
    }

    /// All boundary tags, in storage order.
    pub fn boundary_names(&self) -> Vec<&str> {
        self.boundaries.iter().map(|b| b.name.as_str()).collect()
    }

    /// Nodes of a boundary, sorted and unique.
    pub fn boundary_nodes(&self, name: &str) -> Option<Vec<u32>> {
        let b = self.boundary(name)?;
        let mut nodes = b.facets.clone();
        nodes.sort_unstable();
        nodes.dedup();
        Some(nodes)
    }

    /// Measure (length in 2D) of one facet given by its node indices, m^(dim−1).
    pub fn facet_measure(&self, facet: &[u32]) -> f64 {
        let a = self.point(facet[0] as usize);
        let b = self.point(facet[1] as usize);
        ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
    }

    /// Total measure (length in 2D) of a boundary, m^(dim−1).
    pub fn boundary_measure(&self, name: &str) -> Option<f64> {
        let b = self.boundary(name)?;
        Some(
            b.facets
                .chunks_exact(self.kind.nodes_per_facet())
                .map(|f| self.facet_measure(f))
                .sum(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_square(kind: CellKind) -> Mesh {
        generate::rectangle([0.0, 1.0], [0.0, 1.0], 1, 1, kind).unwrap()
    }

    #[test]
    fn inverted_cell_is_rejected_with_its_index() {
        let points = vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        // cell 0 fine (ccw), cell 1 clockwise.
        let cells = vec![0, 1, 2, 1, 2, 3];
        let err = Mesh::new(2, CellKind::Tri3, points, cells, vec![]).unwrap_err();
        assert!(
            matches!(err, MeshError::InvalidCell { cell: 1, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("cell 1"));
    }

    #[test]
    fn degenerate_and_nonconvex_quads_are_rejected() {
        // collinear triangle
        let err = Mesh::new(
            2,
            CellKind::Tri3,
            vec![0.0, 0.0, 1.0, 0.0, 2.0, 0.0],
            vec![0, 1, 2],
            vec![],
        )
        .unwrap_err();
        assert!(matches!(err, MeshError::InvalidCell { cell: 0, .. }));
        // non-convex (arrow-head) quad
        let pts = vec![0.0, 0.0, 1.0, 0.0, 0.2, 0.2, 0.0, 1.0];
        let err = Mesh::new(2, CellKind::Quad4, pts, vec![0, 1, 2, 3], vec![]).unwrap_err();
        assert!(
            matches!(
                err,
                MeshError::InvalidCell {
                    cell: 0,
                    corner: 2,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn bad_indices_and_lengths_are_rejected() {
        let pts = vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0];
        let err = Mesh::new(2, CellKind::Tri3, pts.clone(), vec![0, 1, 7], vec![]).unwrap_err();
        assert!(matches!(
            err,
            MeshError::CellNodeOutOfRange {
                cell: 0,
                node: 7,
                ..
            }
        ));
        let err = Mesh::new(2, CellKind::Tri3, pts.clone(), vec![0, 1], vec![]).unwrap_err();
        assert!(matches!(err, MeshError::Length { array: "cells", .. }));
        let err = Mesh::new(3, CellKind::Tri3, pts.clone(), vec![0, 1, 2], vec![]).unwrap_err();
        assert!(matches!(err, MeshError::Dimension { .. }));
        let b = Boundary {
            name: "x".into(),
            facets: vec![1, 9],
        };
        let err = Mesh::new(2, CellKind::Tri3, pts.clone(), vec![0, 1, 2], vec![b]).unwrap_err();
        assert!(matches!(
            err,
            MeshError::FacetNodeOutOfRange { node: 9, .. }
        ));
        let mut nan = pts;
        nan[3] = f64::NAN;
        let err = Mesh::new(2, CellKind::Tri3, nan, vec![0, 1, 2], vec![]).unwrap_err();
        assert_eq!(err, MeshError::NonFinitePoint { node: 1 });
    }

    #[test]
    fn volume_and_centroid() {
        for kind in [CellKind::Tri3, CellKind::Quad4] {
            let m = unit_square(kind);
            let total: f64 = (0..m.num_cells()).map(|c| m.cell_volume(c)).sum();
            assert!((total - 1.0).abs() < 1e-15);
        }
        let m = unit_square(CellKind::Quad4);
        assert_eq!(m.cell_centroid(0), [0.5, 0.5, 0.0]);
        let t = Mesh::new(
            2,
            CellKind::Tri3,
            vec![0.0, 0.0, 3.0, 0.0, 0.0, 3.0],
            vec![0, 1, 2],
            vec![],
        )
        .unwrap();
        let c = t.cell_centroid(0);
        assert!((c[0] - 1.0).abs() < 1e-15 && (c[1] - 1.0).abs() < 1e-15);
        assert!((t.cell_volume(0) - 4.5).abs() < 1e-15);
    }
}
