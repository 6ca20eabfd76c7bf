//! Boundary facets: quadrature (exact for facet mass matrices) and outward normals.
//!
//! Facets are oriented as in [`crate::CellKind::local_facets`] and the boundary convention:
//! in 2D a line `a → b` has the domain on its left (outward normal `(t_y, −t_x)`); in 3D the
//! right-hand-rule normal `(x1 − x0) × (x2 − x0)` points out of the domain.
//!
//! Reference facets: `Line2` on [−1, 1] with `N = [(1 − s)/2, (1 + s)/2]`; `Tri3` on
//! (0,0), (1,0), (0,1) with `N = [1 − s − t, s, t]`; `Quad4` on [−1, 1]² with the `Quad4`
//! cell's shape functions.

use nalgebra::Vector3;

use crate::FacetKind;

const G: f64 = 0.577_350_269_189_625_8;

/// Node `i` of a facet with `dim` coordinates per node, as a 3-vector (z = 0 in 2D).
fn node(x: &[f64], dim: usize, i: usize) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    v.as_mut_slice()[..dim].copy_from_slice(&x[i * dim..(i + 1) * dim]);
    v
}

/// Shape values and reference points of the facet rule: `(N at the point, reference point,
/// reference weight)`.
fn reference_rule(kind: FacetKind) -> Vec<(Vec<f64>, [f64; 2], f64)> {
    match kind {
        FacetKind::Line2 => [-G, G]
            .iter()
            .map(|&s| (vec![0.5 * (1.0 - s), 0.5 * (1.0 + s)], [s, 0.0], 1.0))
            .collect(),
        FacetKind::Tri3 => [
            [1.0 / 6.0, 1.0 / 6.0],
            [2.0 / 3.0, 1.0 / 6.0],
            [1.0 / 6.0, 2.0 / 3.0],
        ]
        .iter()
        .map(|&[s, t]| (vec![1.0 - s - t, s, t], [s, t], 1.0 / 6.0))
        .collect(),
        FacetKind::Quad4 => [[-G, -G], [G, -G], [G, G], [-G, G]]
            .iter()
            .map(|&[s, t]| {
                let n = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
                    .iter()
                    .map(|c| 0.25 * (1.0 + s * c[0]) * (1.0 + t * c[1]))
                    .collect();
                (n, [s, t], 1.0)
            })
            .collect(),
    }
}

/// Tangent vectors `∂x/∂s`, `∂x/∂t` of the facet at reference point `st`.
fn tangents(kind: FacetKind, x: &[f64], dim: usize, st: [f64; 2]) -> (Vector3<f64>, Vector3<f64>) {
    let p = |i: usize| node(x, dim, i);
    match kind {
        FacetKind::Line2 => (0.5 * (p(1) - p(0)), Vector3::zeros()),
        FacetKind::Tri3 => (p(1) - p(0), p(2) - p(0)),
        FacetKind::Quad4 => {
            let [s, t] = st;
            let mut a = Vector3::zeros();
            let mut b = Vector3::zeros();
            let c = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
            for (i, ci) in c.iter().enumerate() {
                let ds = 0.25 * ci[0] * (1.0 + t * ci[1]);
                let dt = 0.25 * ci[1] * (1.0 + s * ci[0]);
                a += ds * p(i);
                b += dt * p(i);
            }
            (a, b)
        }
    }
}

/// Quadrature on a physical facet with node coordinates `coords` (`dim` per node):
/// `(shape values at the point, weight × surface Jacobian)` pairs. Exact for the facet mass
/// matrix (Line2: 2-point Gauss; Tri3: 3-point degree-2 rule; Quad4: 2×2 Gauss, exact for
/// flat parallelogram faces and accurate to O(h⁴) for warped bilinear faces). The weights
/// sum to the facet measure.
pub fn facet_quadrature(kind: FacetKind, coords: &[f64], dim: usize) -> Vec<(Vec<f64>, f64)> {
    reference_rule(kind)
        .into_iter()
        .map(|(n, st, w)| {
            let (a, b) = tangents(kind, coords, dim, st);
            let jac = match kind {
                FacetKind::Line2 => a.norm(),
                _ => a.cross(&b).norm(),
            };
            (n, w * jac)
        })
        .collect()
}

/// Measure (length or area) of a facet, m^(dim−1): the sum of [`facet_quadrature`] weights.
pub fn facet_measure(kind: FacetKind, coords: &[f64], dim: usize) -> f64 {
    match kind {
        FacetKind::Line2 => (node(coords, dim, 1) - node(coords, dim, 0)).norm(),
        FacetKind::Tri3 => {
            let (a, b) = tangents(kind, coords, dim, [0.0; 2]);
            0.5 * a.cross(&b).norm()
        }
        FacetKind::Quad4 => facet_quadrature(kind, coords, dim)
            .iter()
            .map(|(_, w)| w)
            .sum(),
    }
}

/// Unit outward normal of a facet oriented by the boundary convention (unused components 0).
/// For a warped quadrilateral: the normal of the two diagonals' cross product (the mean
/// normal). Returns NaNs for a degenerate facet.
pub fn facet_outward_normal(kind: FacetKind, coords: &[f64], dim: usize) -> [f64; 3] {
    let p = |i: usize| node(coords, dim, i);
    let n = match kind {
        FacetKind::Line2 => {
            let t = p(1) - p(0);
            Vector3::new(t.y, -t.x, 0.0)
        }
        FacetKind::Tri3 => (p(1) - p(0)).cross(&(p(2) - p(0))),
        FacetKind::Quad4 => (p(2) - p(0)).cross(&(p(3) - p(1))),
    };
    // A degenerate facet gives 0/0: the documented NaNs.
    (n / n.norm()).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn facet_mass_matrices_are_exact() {
        // Line from (1,1) to (4,5): length 5; exact mass matrix L/6 [[2,1],[1,2]].
        let line = [1.0, 1.0, 4.0, 5.0];
        // Triangle with area 3 in 3D; exact mass matrix A/12 (1 + δ_ij).
        let tri = [0.0, 0.0, 1.0, 3.0, 0.0, 1.0, 0.0, 2.0, 1.0];
        // Rectangle 2 × 3 in the plane x = 1; exact mass matrix A/36 [4 2 1 2; ...].
        let quad = [1.0, 0.0, 0.0, 1.0, 2.0, 0.0, 1.0, 2.0, 3.0, 1.0, 0.0, 3.0];
        let cases: [(FacetKind, &[f64], usize, f64); 3] = [
            (FacetKind::Line2, &line, 2, 5.0),
            (FacetKind::Tri3, &tri, 3, 3.0),
            (FacetKind::Quad4, &quad, 3, 6.0),
        ];
        for (kind, x, dim, measure) in cases {
            let q = facet_quadrature(kind, x, dim);
            let n = kind.num_nodes();
            assert!((facet_measure(kind, x, dim) - measure).abs() < 1e-13);
            for i in 0..n {
                for j in 0..n {
                    let m: f64 = q.iter().map(|(v, w)| w * v[i] * v[j]).sum();
                    let exact = match kind {
                        FacetKind::Line2 => measure / 6.0 * if i == j { 2.0 } else { 1.0 },
                        FacetKind::Tri3 => measure / 12.0 * if i == j { 2.0 } else { 1.0 },
                        FacetKind::Quad4 => {
                            // neighbours differ by 1 (mod 4), opposite by 2.
                            let d = (i + 4 - j) % 4;
                            measure / 36.0 * [4.0, 2.0, 1.0, 2.0][d]
                        }
                    };
                    assert!(
                        (m - exact).abs() < 1e-13,
                        "{kind:?} {i} {j}: {m} vs {exact}"
                    );
                }
            }
        }
        let n = facet_outward_normal(FacetKind::Line2, &line, 2);
        assert!((n[0] - 0.8).abs() < 1e-15 && (n[1] + 0.6).abs() < 1e-15);
        let n = facet_outward_normal(FacetKind::Tri3, &tri, 3);
        assert!((n[2] - 1.0).abs() < 1e-15);
        let n = facet_outward_normal(FacetKind::Quad4, &quad, 3);
        assert!((n[0] - 1.0).abs() < 1e-15);
    }
}
