//! Cell and facet geometry of a [`Mesh`]: volumes, centroids, facet and boundary measures.

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::{facet, shape, CellKind, Mesh, MAX_DIM, MAX_NODES_PER_CELL};

impl Mesh {
    /// Cell volume (area in 2D), m^dim. Exact for straight-sided 2D cells (shoelace formula),
    /// tetrahedra, and trilinear hexahedra (2×2×2 Gauss integration of det J is exact).
    /// Signed: negative for inverted cells.
    pub fn cell_volume(&self, c: usize) -> f64 {
        let nodes = self.cell_nodes(c);
        let n = nodes.len();
        match self.kind {
            CellKind::Tri3 | CellKind::Quad4 => {
                let p = |i: usize| Vector2::from_column_slice(self.point(nodes[i % n] as usize));
                let twice: f64 = (0..n).map(|i| p(i).perp(&p(i + 1))).sum();
                0.5 * twice
            }
            CellKind::Tet4 => {
                // det J / 6, the columns of J the edges from node 0.
                let p = |k: usize| Vector3::from_column_slice(self.point(nodes[k] as usize));
                let e = |k: usize| p(k) - p(0);
                Matrix3::from_columns(&[e(1), e(2), e(3)]).determinant() / 6.0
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
            let det = shape::jacobian_3d(CellKind::Hex8, &x, xi, &mut g).determinant();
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
                let p = |i: usize| Vector2::from_column_slice(self.point(nodes[i % n] as usize));
                let o = p(0);
                let (mut a2, mut m) = (0.0, Vector2::zeros());
                for i in 0..n {
                    let (a, b) = (p(i) - o, p(i + 1) - o);
                    let cross = a.perp(&b);
                    a2 += cross;
                    m += (a + b) * cross;
                }
                let c = o + m / (3.0 * a2);
                [c.x, c.y, 0.0]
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
    use crate::generate;

    fn unit_square(kind: CellKind) -> Mesh {
        generate::rectangle([0.0, 1.0], [0.0, 1.0], 1, 1, kind).unwrap()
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
