//! The [`Mesh`] container and its [`Boundary`] sets: construction and validation
//! ([`Mesh::new`], [`Mesh::with_regions`]), regions and plain accessors. Facet topology is in
//! `topology.rs`, volumes and measures in `geometry.rs`.

use std::collections::HashSet;

use nalgebra::Vector2;

use crate::{shape, CellKind, MeshError, MAX_DIM, MAX_NODES_PER_CELL};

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
                let p = |i: usize| Vector2::from_column_slice(self.point(nodes[i % n] as usize));
                let mut h2: f64 = 0.0;
                for i in 0..n {
                    h2 = h2.max((p(i + 1) - p(i)).norm_squared());
                }
                let tolerance = DEGENERATE_TOL * h2;
                for corner in 0..n {
                    let (prev, here, next) = (p(corner + n - 1), p(corner), p(corner + 1));
                    let signed_area = 0.5 * (next - here).perp(&(prev - here));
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
                    let det = shape::jacobian_3d(self.kind, &x, xi, &mut g).determinant();
                    if !(det > tolerance) {
                        return invalid(corner, det);
                    }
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
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
