//! Reference elements: shape functions, their gradients and quadrature rules.
//!
//! - `Tri3` on the triangle (0,0), (1,0), (0,1): `N = [1 − ξ − η, ξ, η]`.
//! - `Quad4` on [−1, 1]², nodes (−1,−1), (1,−1), (1,1), (−1,1):
//!   `N_i = (1 + ξ ξ_i)(1 + η η_i) / 4`.
//!
//! Reference coordinates are passed as slices of length ≥ `dim` (a `[f64; 3]` works for all).

use crate::{CellKind, MAX_DIM, MAX_NODES_PER_CELL};

const QUAD_NODES: [[f64; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];

/// 1/√3, the 2-point Gauss abscissa.
const G: f64 = 0.577_350_269_189_625_8;

const TRI3_RULE: [([f64; 3], f64); 3] = [
    ([1.0 / 6.0, 1.0 / 6.0, 0.0], 1.0 / 6.0),
    ([2.0 / 3.0, 1.0 / 6.0, 0.0], 1.0 / 6.0),
    ([1.0 / 6.0, 2.0 / 3.0, 0.0], 1.0 / 6.0),
];

const QUAD4_RULE: [([f64; 3], f64); 4] = [
    ([-G, -G, 0.0], 1.0),
    ([G, -G, 0.0], 1.0),
    ([G, G, 0.0], 1.0),
    ([-G, G, 0.0], 1.0),
];

/// Reference coordinates of the cell's nodes.
pub fn reference_nodes(kind: CellKind) -> &'static [[f64; 3]] {
    match kind {
        CellKind::Tri3 => &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        CellKind::Quad4 => &[
            [-1.0, -1.0, 0.0],
            [1.0, -1.0, 0.0],
            [1.0, 1.0, 0.0],
            [-1.0, 1.0, 0.0],
        ],
    }
}

/// Reference coordinates of the cell's centre (the centroid of the reference element).
pub fn reference_center(kind: CellKind) -> [f64; 3] {
    match kind {
        CellKind::Tri3 => [1.0 / 3.0, 1.0 / 3.0, 0.0],
        CellKind::Quad4 => [0.0, 0.0, 0.0],
    }
}

/// Shape function values at `xi`; `out.len() >= nodes_per_cell`.
pub fn values(kind: CellKind, xi: &[f64], out: &mut [f64]) {
    match kind {
        CellKind::Tri3 => {
            out[0] = 1.0 - xi[0] - xi[1];
            out[1] = xi[0];
            out[2] = xi[1];
        }
        CellKind::Quad4 => {
            for (o, n) in out.iter_mut().zip(QUAD_NODES.iter()) {
                *o = 0.25 * (1.0 + xi[0] * n[0]) * (1.0 + xi[1] * n[1]);
            }
        }
    }
}

/// Reference gradients at `xi`, node-major: `out[i * dim + d] = ∂N_i/∂ξ_d`;
/// `out.len() >= nodes_per_cell * dim`.
pub fn gradients(kind: CellKind, xi: &[f64], out: &mut [f64]) {
    match kind {
        CellKind::Tri3 => {
            out[..6].copy_from_slice(&[-1.0, -1.0, 1.0, 0.0, 0.0, 1.0]);
        }
        CellKind::Quad4 => {
            for (i, n) in QUAD_NODES.iter().enumerate() {
                out[2 * i] = 0.25 * n[0] * (1.0 + xi[1] * n[1]);
                out[2 * i + 1] = 0.25 * n[1] * (1.0 + xi[0] * n[0]);
            }
        }
    }
}

/// Quadrature rule on the reference element: `(ξ, weight)` pairs; exact for the mass matrix
/// (`Tri3`: 3-point rule of degree 2; `Quad4`: 2×2 Gauss, exact for bi-cubic).
pub fn quadrature(kind: CellKind) -> &'static [([f64; 3], f64)] {
    match kind {
        CellKind::Tri3 => &TRI3_RULE,
        CellKind::Quad4 => &QUAD4_RULE,
    }
}

/// Maps reference gradients to physical gradients at `xi` for a cell with node coordinates
/// `coords` (node-major, `dim` per node). Writes `∂N_i/∂x_d` into `out[i * dim + d]` and
/// returns the Jacobian determinant `det(∂x/∂ξ)` (≤ 0 means an inverted cell: `out` is then
/// left untouched).
pub fn physical_gradients(kind: CellKind, coords: &[f64], xi: &[f64], out: &mut [f64]) -> f64 {
    let npc = kind.nodes_per_cell();
    let dim = kind.dim();
    debug_assert_eq!(dim, 2, "only 2D cells exist so far");
    let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
    gradients(kind, xi, &mut g);
    // J[a][b] = ∂x_a/∂ξ_b
    let mut j = [[0.0; 2]; 2];
    for i in 0..npc {
        for a in 0..2 {
            for b in 0..2 {
                j[a][b] += coords[i * dim + a] * g[i * dim + b];
            }
        }
    }
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    if !(det > 0.0) {
        return det;
    }
    // ∇_x N = J^{-T} ∇_ξ N
    let inv = [
        [j[1][1] / det, -j[0][1] / det],
        [-j[1][0] / det, j[0][0] / det],
    ];
    for i in 0..npc {
        let (gx, gy) = (g[i * dim], g[i * dim + 1]);
        out[i * dim] = inv[0][0] * gx + inv[1][0] * gy;
        out[i * dim + 1] = inv[0][1] * gx + inv[1][1] * gy;
    }
    det
}

/// Physical coordinates of reference point `xi` in a cell with node coordinates `coords`.
pub fn map_point(kind: CellKind, coords: &[f64], xi: &[f64]) -> [f64; 3] {
    let mut n = [0.0; MAX_NODES_PER_CELL];
    values(kind, xi, &mut n);
    let dim = kind.dim();
    let mut x = [0.0; 3];
    for (i, ni) in n.iter().take(kind.nodes_per_cell()).enumerate() {
        for d in 0..dim {
            x[d] += ni * coords[i * dim + d];
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    const KINDS: [CellKind; 2] = [CellKind::Tri3, CellKind::Quad4];

    fn sample_points(kind: CellKind) -> Vec<[f64; 3]> {
        match kind {
            CellKind::Tri3 => vec![
                [0.2, 0.3, 0.0],
                [0.0, 0.0, 0.0],
                [0.7, 0.1, 0.0],
                [0.05, 0.9, 0.0],
            ],
            CellKind::Quad4 => vec![
                [0.2, -0.3, 0.0],
                [-1.0, 1.0, 0.0],
                [0.9, 0.7, 0.0],
                [0.0, 0.0, 0.0],
            ],
        }
    }

    #[test]
    fn partition_of_unity_and_linear_reproduction() {
        for kind in KINDS {
            let nodes = reference_nodes(kind);
            let mut n = [0.0; 8];
            for xi in sample_points(kind) {
                values(kind, &xi, &mut n);
                let sum: f64 = n[..kind.nodes_per_cell()].iter().sum();
                assert!((sum - 1.0).abs() < 1e-15, "{kind:?}");
                for d in 0..2 {
                    let x: f64 = (0..nodes.len()).map(|i| n[i] * nodes[i][d]).sum();
                    assert!((x - xi[d]).abs() < 1e-15, "{kind:?}");
                }
            }
            // Kronecker property at nodes.
            for (i, xi) in nodes.iter().enumerate() {
                values(kind, xi, &mut n);
                for (j, v) in n[..nodes.len()].iter().enumerate() {
                    assert_eq!(*v, if i == j { 1.0 } else { 0.0 });
                }
            }
        }
    }

    #[test]
    fn gradients_match_finite_differences() {
        let h = 1e-6;
        for kind in KINDS {
            let npc = kind.nodes_per_cell();
            for xi in sample_points(kind) {
                let mut g = [0.0; 16];
                gradients(kind, &xi, &mut g);
                for d in 0..2 {
                    let (mut p, mut m) = (xi, xi);
                    p[d] += h;
                    m[d] -= h;
                    let (mut np, mut nm) = ([0.0; 8], [0.0; 8]);
                    values(kind, &p, &mut np);
                    values(kind, &m, &mut nm);
                    for i in 0..npc {
                        let fd = (np[i] - nm[i]) / (2.0 * h);
                        assert!(
                            (fd - g[i * 2 + d]).abs() < 1e-9,
                            "{kind:?} node {i} dir {d}"
                        );
                    }
                }
            }
        }
    }

    /// ∫ ξ^a η^b over the reference element, exactly.
    fn exact_monomial(kind: CellKind, a: i32, b: i32) -> f64 {
        fn fact(n: i32) -> f64 {
            (1..=n).map(f64::from).product()
        }
        match kind {
            CellKind::Tri3 => fact(a) * fact(b) / fact(a + b + 2),
            CellKind::Quad4 => {
                let one = |k: i32| {
                    if k % 2 == 1 {
                        0.0
                    } else {
                        2.0 / f64::from(k + 1)
                    }
                };
                one(a) * one(b)
            }
        }
    }

    #[test]
    fn quadrature_is_exact_to_its_degree() {
        for kind in KINDS {
            for a in 0..4 {
                for b in 0..4 {
                    let exact_expected = match kind {
                        CellKind::Tri3 => a + b <= 2,
                        CellKind::Quad4 => a <= 3 && b <= 3,
                    };
                    let q: f64 = quadrature(kind)
                        .iter()
                        .map(|(xi, w)| w * xi[0].powi(a) * xi[1].powi(b))
                        .sum();
                    let e = exact_monomial(kind, a, b);
                    if exact_expected {
                        assert!((q - e).abs() < 1e-15, "{kind:?} x^{a} y^{b}: {q} vs {e}");
                    } else if kind == CellKind::Tri3 && a + b == 3 {
                        assert!((q - e).abs() > 1e-6, "degree 3 should not be exact");
                    }
                }
            }
        }
    }

    #[test]
    fn physical_gradients_of_linear_field_are_exact() {
        // Skewed quad and a triangle; field u = 2 + 3x − 5y.
        let cases: [(CellKind, &[f64]); 2] = [
            (CellKind::Quad4, &[0.0, 0.0, 2.0, 0.2, 2.3, 1.5, -0.1, 1.0]),
            (CellKind::Tri3, &[0.1, 0.0, 1.0, 0.3, 0.2, 0.8]),
        ];
        for (kind, coords) in cases {
            let npc = kind.nodes_per_cell();
            let u: Vec<f64> = (0..npc)
                .map(|i| 2.0 + 3.0 * coords[2 * i] - 5.0 * coords[2 * i + 1])
                .collect();
            for (xi, _) in quadrature(kind) {
                let mut g = [0.0; 16];
                let det = physical_gradients(kind, coords, xi, &mut g);
                assert!(det > 0.0);
                let gx: f64 = (0..npc).map(|i| g[2 * i] * u[i]).sum();
                let gy: f64 = (0..npc).map(|i| g[2 * i + 1] * u[i]).sum();
                assert!(
                    (gx - 3.0).abs() < 1e-13 && (gy + 5.0).abs() < 1e-13,
                    "{kind:?}"
                );
            }
        }
    }
}
