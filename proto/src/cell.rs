//! Cell and facet kinds with their reference topology (node counts, outward local
//! facets). They cross the process boundary in the geometry a flow server publishes, so
//! they live here; the `mesh` crate re-exports them and builds everything else on them.

/// Cell (element) type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CellKind {
    /// Linear triangle, reference element (0,0), (1,0), (0,1).
    Tri3,
    /// Bilinear quadrilateral, reference element [-1, 1]², nodes counter-clockwise from (−1,−1).
    Quad4,
    /// Linear tetrahedron, reference element (0,0,0), (1,0,0), (0,1,0), (0,0,1).
    Tet4,
    /// Trilinear hexahedron, reference element [-1, 1]³, Gmsh/VTK node order: the bottom face
    /// (ζ = −1) counter-clockwise seen from above starting at (−1,−1,−1), then the top face.
    Hex8,
}

/// Boundary facet type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FacetKind {
    /// Two-node line (facet of a 2D cell), reference [−1, 1].
    Line2,
    /// Three-node triangle (facet of a tetrahedron), reference (0,0), (1,0), (0,1).
    Tri3,
    /// Four-node quadrilateral (facet of a hexahedron), reference [−1, 1]².
    Quad4,
}

impl FacetKind {
    /// Number of nodes of the facet.
    pub fn num_nodes(self) -> usize {
        match self {
            FacetKind::Line2 => 2,
            FacetKind::Tri3 => 3,
            FacetKind::Quad4 => 4,
        }
    }
}

impl CellKind {
    /// Spatial dimension of the cell.
    pub fn dim(self) -> usize {
        match self {
            CellKind::Tri3 | CellKind::Quad4 => 2,
            CellKind::Tet4 | CellKind::Hex8 => 3,
        }
    }

    /// Number of nodes of one cell.
    pub fn nodes_per_cell(self) -> usize {
        match self {
            CellKind::Tri3 => 3,
            CellKind::Quad4 | CellKind::Tet4 => 4,
            CellKind::Hex8 => 8,
        }
    }

    /// Number of nodes of one boundary facet (an edge in 2D, a face in 3D).
    pub fn nodes_per_facet(self) -> usize {
        self.facet_kind().num_nodes()
    }

    /// Kind of the cell's facets.
    pub fn facet_kind(self) -> FacetKind {
        match self {
            CellKind::Tri3 | CellKind::Quad4 => FacetKind::Line2,
            CellKind::Tet4 => FacetKind::Tri3,
            CellKind::Hex8 => FacetKind::Quad4,
        }
    }

    /// Facets of the reference cell as local node indices, oriented outward: in 2D the cell
    /// is on the left of `a → b`; in 3D the right-hand-rule normal points out of the cell.
    pub fn local_facets(self) -> &'static [&'static [usize]] {
        match self {
            CellKind::Tri3 => &[&[0, 1], &[1, 2], &[2, 0]],
            CellKind::Quad4 => &[&[0, 1], &[1, 2], &[2, 3], &[3, 0]],
            CellKind::Tet4 => &[&[0, 2, 1], &[0, 1, 3], &[0, 3, 2], &[1, 2, 3]],
            CellKind::Hex8 => &[
                &[0, 3, 2, 1], // ζ = −1
                &[4, 5, 6, 7], // ζ = +1
                &[0, 1, 5, 4], // η = −1
                &[1, 2, 6, 5], // ξ = +1
                &[2, 3, 7, 6], // η = +1
                &[3, 0, 4, 7], // ξ = −1
            ],
        }
    }

    /// Lower-case name as used in configuration files.
    pub fn name(self) -> &'static str {
        match self {
            CellKind::Tri3 => "tri3",
            CellKind::Quad4 => "quad4",
            CellKind::Tet4 => "tet4",
            CellKind::Hex8 => "hex8",
        }
    }
}
