//! Finite-element mesh data shared by the flow server and the orchestrator.
//!
//! What is here: the mesh container ([`Mesh`]: nodes, cells, cell regions, tagged boundaries),
//! the reference elements ([`shape`]: shape functions, gradients, quadrature; [`facet`]:
//! boundary-facet quadrature and normals), mesh generators ([`generate`]), Gmsh MSH 4.1
//! import ([`gmsh`], files read by [`io`] only) and point location ([`PointLocator`]: which cell contains a point, and
//! the shape-function weights there).
//!
//! Why a separate crate: the flow server assembles with these shape functions, and the
//! orchestrator's field mapping (FE nodal field → particles) interpolates with the very same
//! shape functions and point location. One implementation keeps the two consistent.
//!
//! What must not be here: process I/O or IPC, and physics. This crate knows geometry only.
//!
//! Conventions: coordinates are flat (`dim` values per node), cells are flat
//! (`nodes_per_cell` node indices per cell; counter-clockwise in 2D, positive Jacobian in 3D),
//! and boundary facets are flat (`nodes_per_facet` node indices per facet). In 2D a facet
//! `a → b` has the domain on its left, i.e. the outward normal is `(t_y, −t_x)` for
//! `t = b − a`. In 3D a facet's outward normal follows the right-hand rule
//! (`(x1 − x0) × (x2 − x0)` points out of the domain). [`CellKind::local_facets`] lists every
//! cell's facets in exactly this outward orientation.

// `!(a > b)` is the NaN-safe comparison idiom here: NaN fails the check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::collections::{HashMap, HashSet};

pub mod facet;
pub mod generate;
pub mod gmsh;
pub mod io;
mod locate;
pub mod shape;
pub mod spec;

pub use locate::PointLocator;
pub use spec::MeshSpec;

/// Largest number of nodes per cell over all supported kinds (hexahedra).
pub const MAX_NODES_PER_CELL: usize = 8;
/// Largest spatial dimension.
pub const MAX_DIM: usize = 3;

pub use proto::cell::{CellKind, FacetKind};

/// A named set of boundary facets.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    /// Tag, e.g. `"left"`.
    pub name: String,
    /// Flat facet connectivity, `nodes_per_facet` node indices per facet, oriented outward
    /// (see the crate conventions).
    pub facets: Vec<u32>,
}

impl Boundary {
    /// Number of facets.
    pub fn num_facets(&self, kind: CellKind) -> usize {
        self.facets.len() / kind.nodes_per_facet()
    }
}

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

/// An unstructured mesh of one cell kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Spatial dimension.
    pub dim: usize,
    /// Cell kind (one kind per mesh).
    pub kind: CellKind,
    /// Node coordinates, `dim` values per node, m.
    pub points: Vec<f64>,
    /// Cell connectivity, `nodes_per_cell` node indices per cell (counter-clockwise in 2D,
    /// positive Jacobian in 3D).
    pub cells: Vec<u32>,
    /// Tagged boundaries.
    pub boundaries: Vec<Boundary>,
    /// Region (material block) id of every cell, an index into `region_names`.
    pub cell_regions: Vec<u32>,
    /// Region names; [`Mesh::new`] sets the single region `"domain"`.
    pub region_names: Vec<String>,
}

/// Relative tolerance on signed corner areas / volumes (relative to h^dim).
const DEGENERATE_TOL: f64 = 1e-12;

/// Sorted facet node key (unused entries `u32::MAX`).
pub(crate) fn facet_key(f: &[u32]) -> [u32; 4] {
    let mut k = [u32::MAX; 4];
    k[..f.len()].copy_from_slice(f);
    k.sort_unstable();
    k
}

fn det3(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> f64 {
    a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
        + a[2] * (b[0] * c[1] - b[1] * c[0])
}

impl Mesh {
    /// Builds and validates a mesh with the single region `"domain"`.
    ///
    /// Checks array lengths, finite coordinates, node indices, orientation and
    /// non-degeneracy of every cell, unique boundary names, and that every boundary facet is a
    /// cell facet (edge in 2D, face in 3D; facet orientation is not checked). Degeneracy:
    /// 2D: each corner's signed area must exceed `1e-12 · h²`, `h` the cell's longest edge
    /// (for a quadrilateral: convex and counter-clockwise); Tet4: signed volume
    /// > `1e-12 · h³`; Hex8: Jacobian determinant > `1e-12 · h³` at all 8 corners.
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
        let num_cells = cells.len() / npc;
        let mesh = Mesh {
            dim,
            kind,
            points,
            cells,
            boundaries,
            cell_regions: vec![0; num_cells],
            region_names: vec!["domain".to_string()],
        };
        for c in 0..mesh.num_cells() {
            mesh.check_cell(c)?;
        }
        mesh.check_boundaries()?;
        Ok(mesh)
    }

    /// Replaces the regions: `cell_regions[c]` indexes `region_names`. Checks one entry per
    /// cell, ids in range and unique names (names may be unused).
    pub fn with_regions(
        mut self,
        cell_regions: Vec<u32>,
        region_names: Vec<String>,
    ) -> Result<Mesh, MeshError> {
        if cell_regions.len() != self.num_cells() {
            return Err(MeshError::RegionLength {
                len: cell_regions.len(),
                num_cells: self.num_cells(),
            });
        }
        if let Some((cell, &region)) = cell_regions
            .iter()
            .enumerate()
            .find(|(_, &r)| r as usize >= region_names.len())
        {
            return Err(MeshError::RegionOutOfRange {
                cell,
                region,
                num_regions: region_names.len(),
            });
        }
        let mut seen = HashSet::new();
        for n in &region_names {
            if !seen.insert(n.as_str()) {
                return Err(MeshError::DuplicateRegion { name: n.clone() });
            }
        }
        self.cell_regions = cell_regions;
        self.region_names = region_names;
        Ok(self)
    }

    /// Region id by name.
    pub fn region_id(&self, name: &str) -> Option<u32> {
        self.region_names
            .iter()
            .position(|n| n == name)
            .map(|i| i as u32)
    }

    /// Region names, indexed by region id.
    pub fn region_names(&self) -> &[String] {
        &self.region_names
    }

    /// Region id of cell `c`.
    pub fn cell_region(&self, c: usize) -> u32 {
        self.cell_regions[c]
    }

    fn cell_size2(&self, nodes: &[u32]) -> f64 {
        // Longest node-to-node distance squared (edges and diagonals; cheap for ≤ 8 nodes).
        let mut h2: f64 = 0.0;
        for i in 0..nodes.len() {
            for j in i + 1..nodes.len() {
                let (a, b) = (self.point(nodes[i] as usize), self.point(nodes[j] as usize));
                h2 = h2.max(a.iter().zip(b).map(|(x, y)| (y - x).powi(2)).sum());
            }
        }
        h2
    }

    fn check_cell(&self, c: usize) -> Result<(), MeshError> {
        let nodes = self.cell_nodes(c);
        let n = nodes.len();
        let invalid = |corner, signed_area| {
            Err(MeshError::InvalidCell {
                cell: c,
                corner,
                signed_area,
                tolerance: DEGENERATE_TOL,
            })
        };
        match self.kind {
            CellKind::Tri3 | CellKind::Quad4 => {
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
                        return invalid(corner, signed_area);
                    }
                }
            }
            CellKind::Tet4 => {
                let tolerance = DEGENERATE_TOL * self.cell_size2(nodes).powf(1.5);
                let v = self.cell_volume(c);
                if !(v > tolerance) {
                    return invalid(0, v);
                }
            }
            CellKind::Hex8 => {
                let tolerance = DEGENERATE_TOL * self.cell_size2(nodes).powf(1.5);
                let mut x = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
                self.cell_coords(c, &mut x);
                let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
                for (corner, xi) in shape::reference_nodes(self.kind).iter().enumerate() {
                    let det = shape::jacobian(self.kind, &x, xi, &mut g).1;
                    if !(det > tolerance) {
                        return invalid(corner, det);
                    }
                }
            }
        }
        Ok(())
    }

    fn check_boundaries(&self) -> Result<(), MeshError> {
        let num_nodes = self.num_nodes();
        let npf = self.kind.nodes_per_facet();
        let mut names = HashSet::new();
        let mut on_boundary = vec![false; num_nodes];
        let mut wanted = HashSet::new();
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
                for &n in f {
                    on_boundary[n as usize] = true;
                }
                wanted.insert(facet_key(f));
            }
        }
        if wanted.is_empty() {
            return Ok(());
        }
        // Only cell facets whose nodes are all boundary nodes can match: cheap filter so
        // large generated meshes do not hash every cell facet.
        let mut found = HashSet::new();
        for c in 0..self.num_cells() {
            let nodes = self.cell_nodes(c);
            for lf in self.kind.local_facets() {
                if lf.iter().all(|&i| on_boundary[nodes[i] as usize]) {
                    let mut f = [0u32; 4];
                    for (k, &i) in lf.iter().enumerate() {
                        f[k] = nodes[i];
                    }
                    let key = facet_key(&f[..npf]);
                    if wanted.contains(&key) {
                        found.insert(key);
                    }
                }
            }
        }
        for b in &self.boundaries {
            for (facet, f) in b.facets.chunks_exact(npf).enumerate() {
                if !found.contains(&facet_key(f)) {
                    return Err(if npf == 2 {
                        MeshError::FacetNotOnCell {
                            name: b.name.clone(),
                            facet,
                            a: f[0],
                            b: f[1],
                        }
                    } else {
                        MeshError::FaceNotOnCell {
                            name: b.name.clone(),
                            facet,
                            nodes: f.to_vec(),
                        }
                    });
                }
            }
        }
        Ok(())
    }

    /// Map from sorted facet key to `(cell, local facet)` for every cell facet (the first cell
    /// wins for interior facets).
    pub(crate) fn facet_map(&self) -> HashMap<[u32; 4], (u32, u8)> {
        let npf = self.kind.nodes_per_facet();
        let mut map = HashMap::with_capacity(self.num_cells() * self.kind.local_facets().len());
        for c in 0..self.num_cells() {
            let nodes = self.cell_nodes(c);
            for (k, lf) in self.kind.local_facets().iter().enumerate() {
                let mut f = [0u32; 4];
                for (m, &i) in lf.iter().enumerate() {
                    f[m] = nodes[i];
                }
                map.entry(facet_key(&f[..npf]))
                    .or_insert((c as u32, k as u8));
            }
        }
        map
    }

    /// Node indices of local facet `k` of cell `c`, in outward orientation.
    pub fn cell_facet(&self, c: usize, k: usize) -> Vec<u32> {
        let nodes = self.cell_nodes(c);
        self.kind.local_facets()[k]
            .iter()
            .map(|&i| nodes[i])
            .collect()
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

    /// Cell volume (area in 2D), m^dim. Exact for straight-sided 2D cells (shoelace formula),
    /// tetrahedra, and trilinear hexahedra (2×2×2 Gauss integration of det J is exact).
    /// Signed: negative for inverted cells.
    pub fn cell_volume(&self, c: usize) -> f64 {
        let nodes = self.cell_nodes(c);
        let n = nodes.len();
        match self.kind {
            CellKind::Tri3 | CellKind::Quad4 => {
                let mut twice = 0.0;
                for i in 0..n {
                    let a = self.point(nodes[i] as usize);
                    let b = self.point(nodes[(i + 1) % n] as usize);
                    twice += a[0] * b[1] - a[1] * b[0];
                }
                0.5 * twice
            }
            CellKind::Tet4 => {
                let o = self.point(nodes[0] as usize);
                let e = |k: usize| {
                    let p = self.point(nodes[k] as usize);
                    [p[0] - o[0], p[1] - o[1], p[2] - o[2]]
                };
                det3(e(1), e(2), e(3)) / 6.0
            }
            CellKind::Hex8 => self.hex_moments(c).0,
        }
    }

    /// Volume and first moments (relative to node 0) of a hexahedron by 2×2×2 Gauss.
    fn hex_moments(&self, c: usize) -> (f64, [f64; 3]) {
        let mut x = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
        self.cell_coords(c, &mut x);
        let o = [x[0], x[1], x[2]];
        for k in 0..8 {
            for d in 0..3 {
                x[3 * k + d] -= o[d];
            }
        }
        let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
        let (mut v, mut m) = (0.0, [0.0; 3]);
        for (xi, w) in shape::quadrature(CellKind::Hex8) {
            let det = shape::jacobian(CellKind::Hex8, &x, xi, &mut g).1;
            let p = shape::map_point(CellKind::Hex8, &x, xi);
            v += w * det;
            for d in 0..3 {
                m[d] += w * det * p[d];
            }
        }
        (v, [m[0] + o[0] * v, m[1] + o[1] * v, m[2] + o[2] * v])
    }

    /// Volume (area) centroid of cell `c` (unused components are 0).
    pub fn cell_centroid(&self, c: usize) -> [f64; 3] {
        let nodes = self.cell_nodes(c);
        let n = nodes.len();
        match self.kind {
            CellKind::Tri3 | CellKind::Quad4 => {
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
            CellKind::Tet4 => {
                let mut s = [0.0; 3];
                for &v in nodes {
                    for (d, x) in self.point(v as usize).iter().enumerate() {
                        s[d] += 0.25 * x;
                    }
                }
                s
            }
            CellKind::Hex8 => {
                let (v, m) = self.hex_moments(c);
                [m[0] / v, m[1] / v, m[2] / v]
            }
        }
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

    /// Coordinates of a facet's nodes, `dim` per node.
    pub fn facet_coords(&self, facet: &[u32]) -> Vec<f64> {
        facet
            .iter()
            .flat_map(|&n| self.point(n as usize).iter().copied())
            .collect()
    }

    /// Measure (length in 2D, area in 3D) of one facet given by its node indices,
    /// m^(dim−1). Bilinear quadrilateral faces are integrated by 2×2 Gauss.
    pub fn facet_measure(&self, facet: &[u32]) -> f64 {
        let x = self.facet_coords(facet);
        facet::facet_measure(self.kind.facet_kind(), &x, self.dim)
    }

    /// Total measure (length in 2D, area in 3D) of a boundary, m^(dim−1).
    pub fn boundary_measure(&self, name: &str) -> Option<f64> {
        let b = self.boundary(name)?;
        Some(
            b.facets
                .chunks_exact(self.kind.nodes_per_facet())
                .map(|f| self.facet_measure(f))
                .sum(),
        )
    }

    /// Total volume (area in 2D) of all cells.
    pub fn total_volume(&self) -> f64 {
        (0..self.num_cells()).map(|c| self.cell_volume(c)).sum()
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
