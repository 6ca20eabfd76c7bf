//! Reference elements: shape functions, their gradients and quadrature rules.
//!
//! - `Tri3` on the triangle (0,0), (1,0), (0,1): `N = [1 − ξ − η, ξ, η]`.
//! - `Quad4` on [−1, 1]², nodes (−1,−1), (1,−1), (1,1), (−1,1):
//!   `N_i = (1 + ξ ξ_i)(1 + η η_i) / 4`.
//! - `Tet4` on (0,0,0), (1,0,0), (0,1,0), (0,0,1): `N = [1 − ξ − η − ζ, ξ, η, ζ]`.
//! - `Hex8` on [−1, 1]³, nodes as `Quad4` at ζ = −1 then at ζ = +1:
//!   `N_i = (1 + ξ ξ_i)(1 + η η_i)(1 + ζ ζ_i) / 8`.
//!
//! Reference coordinates are passed as slices of length ≥ `dim` (a `[f64; 3]` works for all).
//!
//! Jacobians are fixed-size nalgebra matrices ([`jacobian_2d`], [`jacobian_3d`],
//! [`jacobian_matrix`]): determinants and inverses are nalgebra's closed forms, and nothing
//! here allocates, so [`physical_gradients`] can be called per quadrature point in assembly.

use nalgebra::{Const, DimMin, Matrix2, Matrix3, SMatrix, SVector};

use crate::{CellKind, MAX_DIM, MAX_NODES_PER_CELL};

const QUAD_NODES: [[f64; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];

const HEX_NODES: [[f64; 3]; 8] = [
    [-1.0, -1.0, -1.0],
    [1.0, -1.0, -1.0],
    [1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0],
    [-1.0, -1.0, 1.0],
    [1.0, -1.0, 1.0],
    [1.0, 1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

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

/// Degree-2 tetrahedron rule: a = (5 + 3√5)/20, b = (5 − √5)/20.
const TA: f64 = 0.585_410_196_624_968_5;
const TB: f64 = 0.138_196_601_125_010_5;

const TET4_RULE: [([f64; 3], f64); 4] = [
    ([TB, TB, TB], 1.0 / 24.0),
    ([TA, TB, TB], 1.0 / 24.0),
    ([TB, TA, TB], 1.0 / 24.0),
    ([TB, TB, TA], 1.0 / 24.0),
];

const HEX8_RULE: [([f64; 3], f64); 8] = [
    ([-G, -G, -G], 1.0),
    ([G, -G, -G], 1.0),
    ([G, G, -G], 1.0),
    ([-G, G, -G], 1.0),
    ([-G, -G, G], 1.0),
    ([G, -G, G], 1.0),
    ([G, G, G], 1.0),
    ([-G, G, G], 1.0),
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
        CellKind::Tet4 => &[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        CellKind::Hex8 => &HEX_NODES,
    }
}

/// Reference coordinates of the cell's centre (the centroid of the reference element).
pub fn reference_center(kind: CellKind) -> [f64; 3] {
    match kind {
        CellKind::Tri3 => [1.0 / 3.0, 1.0 / 3.0, 0.0],
        CellKind::Quad4 | CellKind::Hex8 => [0.0, 0.0, 0.0],
        CellKind::Tet4 => [0.25, 0.25, 0.25],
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
        CellKind::Tet4 => {
            out[0] = 1.0 - xi[0] - xi[1] - xi[2];
            out[1] = xi[0];
            out[2] = xi[1];
            out[3] = xi[2];
        }
        CellKind::Hex8 => {
            for (o, n) in out.iter_mut().zip(HEX_NODES.iter()) {
                *o = 0.125 * (1.0 + xi[0] * n[0]) * (1.0 + xi[1] * n[1]) * (1.0 + xi[2] * n[2]);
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
        CellKind::Tet4 => {
            out[..12].copy_from_slice(&[
                -1.0, -1.0, -1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
            ]);
        }
        CellKind::Hex8 => {
            for (i, n) in HEX_NODES.iter().enumerate() {
                let (a, b, c) = (1.0 + xi[0] * n[0], 1.0 + xi[1] * n[1], 1.0 + xi[2] * n[2]);
                out[3 * i] = 0.125 * n[0] * b * c;
                out[3 * i + 1] = 0.125 * n[1] * a * c;
                out[3 * i + 2] = 0.125 * n[2] * a * b;
            }
        }
    }
}

/// Quadrature rule on the reference element: `(ξ, weight)` pairs; exact for the mass matrix
/// (`Tri3`: 3-point rule of degree 2; `Quad4`: 2×2 Gauss, exact for bi-cubic; `Tet4`:
/// 4-point rule of degree 2; `Hex8`: 2×2×2 Gauss, exact for tri-cubic).
pub fn quadrature(kind: CellKind) -> &'static [([f64; 3], f64)] {
    match kind {
        CellKind::Tri3 => &TRI3_RULE,
        CellKind::Quad4 => &QUAD4_RULE,
        CellKind::Tet4 => &TET4_RULE,
        CellKind::Hex8 => &HEX8_RULE,
    }
}

/// Jacobian `J = ∂x/∂ξ` (`J[(a, b)] = ∂x_a/∂ξ_b`) at `xi` of a `D`-dimensional cell with node
/// coordinates `coords` (node-major, `D` per node), as a fixed-size matrix (no allocation);
/// also writes the reference gradients into `g` (as [`gradients`]). `D` must be
/// `kind.dim()`. Determinant and inverse: `j.determinant()`, `j.try_inverse()`.
#[inline]
pub fn jacobian_matrix<const D: usize>(
    kind: CellKind,
    coords: &[f64],
    xi: &[f64],
    g: &mut [f64],
) -> SMatrix<f64, D, D> {
    assert_eq!(kind.dim(), D, "{kind:?} is not a {D}D cell");
    gradients(kind, xi, g);
    let mut j = SMatrix::<f64, D, D>::zeros();
    for i in 0..kind.nodes_per_cell() {
        let x = SVector::<f64, D>::from_column_slice(&coords[i * D..(i + 1) * D]);
        let gi = SVector::<f64, D>::from_column_slice(&g[i * D..(i + 1) * D]);
        j += x * gi.transpose();
    }
    j
}

/// [`jacobian_matrix`] of a 2D cell.
#[inline]
pub fn jacobian_2d(kind: CellKind, coords: &[f64], xi: &[f64], g: &mut [f64]) -> Matrix2<f64> {
    jacobian_matrix::<2>(kind, coords, xi, g)
}

/// [`jacobian_matrix`] of a 3D cell.
#[inline]
pub fn jacobian_3d(kind: CellKind, coords: &[f64], xi: &[f64], g: &mut [f64]) -> Matrix3<f64> {
    jacobian_matrix::<3>(kind, coords, xi, g)
}

/// Jacobian `J[a][b] = ∂x_a/∂ξ_b` at `xi` as an array (only the leading `dim × dim` block is
/// used, the rest is 0) and its determinant; also writes the reference gradients into `g`
/// (as [`gradients`]). Array form of [`jacobian_2d`] / [`jacobian_3d`], kept for existing
/// callers.
pub fn jacobian(kind: CellKind, coords: &[f64], xi: &[f64], g: &mut [f64]) -> ([[f64; 3]; 3], f64) {
    fn to_array<const D: usize>(m: &SMatrix<f64, D, D>) -> [[f64; 3]; 3] {
        let mut out = [[0.0; 3]; 3];
        for (a, row) in out.iter_mut().enumerate().take(D) {
            for (b, v) in row.iter_mut().enumerate().take(D) {
                *v = m[(a, b)];
            }
        }
        out
    }
    if kind.dim() == 2 {
        let j = jacobian_2d(kind, coords, xi, g);
        (to_array(&j), j.determinant())
    } else {
        let j = jacobian_3d(kind, coords, xi, g);
        (to_array(&j), j.determinant())
    }
}

/// [`physical_gradients`] for a `D`-dimensional cell.
#[inline]
fn physical_gradients_d<const D: usize>(
    kind: CellKind,
    coords: &[f64],
    xi: &[f64],
    out: &mut [f64],
) -> f64
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
    let j = jacobian_matrix::<D>(kind, coords, xi, &mut g);
    let det = j.determinant();
    if !(det > 0.0) {
        return det;
    }
    let Some(inv) = j.try_inverse() else {
        return det;
    };
    // ∇_x N_i = J^{-T} ∇_ξ N_i.
    for i in 0..kind.nodes_per_cell() {
        let gi = SVector::<f64, D>::from_column_slice(&g[i * D..(i + 1) * D]);
        out[i * D..(i + 1) * D].copy_from_slice(inv.tr_mul(&gi).as_slice());
    }
    det
}

/// Maps reference gradients to physical gradients at `xi` for a cell with node coordinates
/// `coords` (node-major, `dim` per node). Writes `∂N_i/∂x_d` into `out[i * dim + d]` and
/// returns the Jacobian determinant `det(∂x/∂ξ)` (≤ 0 means an inverted cell: `out` is then
/// left untouched).
pub fn physical_gradients(kind: CellKind, coords: &[f64], xi: &[f64], out: &mut [f64]) -> f64 {
    if kind.dim() == 2 {
        physical_gradients_d::<2>(kind, coords, xi, out)
    } else {
        physical_gradients_d::<3>(kind, coords, xi, out)
    }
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

    const KINDS: [CellKind; 4] = [
        CellKind::Tri3,
        CellKind::Quad4,
        CellKind::Tet4,
        CellKind::Hex8,
    ];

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
            CellKind::Tet4 => vec![
                [0.2, 0.3, 0.1],
                [0.0, 0.0, 0.0],
                [0.1, 0.1, 0.7],
                [0.25, 0.25, 0.25],
            ],
            CellKind::Hex8 => vec![
                [0.2, -0.3, 0.5],
                [-1.0, 1.0, 1.0],
                [0.9, 0.7, -0.6],
                [0.0, 0.0, 0.0],
            ],
        }
    }

    #[test]
    fn partition_of_unity_and_linear_reproduction() {
        for kind in KINDS {
            let nodes = reference_nodes(kind);
            assert_eq!(nodes.len(), kind.nodes_per_cell());
            let mut n = [0.0; 8];
            for xi in sample_points(kind) {
                values(kind, &xi, &mut n);
                let sum: f64 = n[..kind.nodes_per_cell()].iter().sum();
                assert!((sum - 1.0).abs() < 1e-15, "{kind:?}");
                for d in 0..kind.dim() {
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
            // The centre maps to the centroid of the reference nodes.
            let c = reference_center(kind);
            for d in 0..3 {
                let mean: f64 = nodes.iter().map(|p| p[d]).sum::<f64>() / nodes.len() as f64;
                assert!((mean - c[d]).abs() < 1e-15, "{kind:?}");
            }
        }
    }

    #[test]
    fn gradients_match_finite_differences() {
        let h = 1e-6;
        for kind in KINDS {
            let npc = kind.nodes_per_cell();
            let dim = kind.dim();
            for xi in sample_points(kind) {
                let mut g = [0.0; 24];
                gradients(kind, &xi, &mut g);
                for d in 0..dim {
                    let (mut p, mut m) = (xi, xi);
                    p[d] += h;
                    m[d] -= h;
                    let (mut np, mut nm) = ([0.0; 8], [0.0; 8]);
                    values(kind, &p, &mut np);
                    values(kind, &m, &mut nm);
                    for i in 0..npc {
                        let fd = (np[i] - nm[i]) / (2.0 * h);
                        assert!(
                            (fd - g[i * dim + d]).abs() < 1e-9,
                            "{kind:?} node {i} dir {d}"
                        );
                    }
                }
            }
        }
    }

    /// ∫ ξ^a η^b ζ^c over the reference element, exactly.
    fn exact_monomial(kind: CellKind, e: [i32; 3]) -> f64 {
        fn fact(n: i32) -> f64 {
            (1..=n).map(f64::from).product()
        }
        let one = |k: i32| {
            if k % 2 == 1 {
                0.0
            } else {
                2.0 / f64::from(k + 1)
            }
        };
        match kind {
            CellKind::Tri3 => fact(e[0]) * fact(e[1]) / fact(e[0] + e[1] + 2),
            CellKind::Quad4 => one(e[0]) * one(e[1]),
            CellKind::Tet4 => fact(e[0]) * fact(e[1]) * fact(e[2]) / fact(e[0] + e[1] + e[2] + 3),
            CellKind::Hex8 => one(e[0]) * one(e[1]) * one(e[2]),
        }
    }

    #[test]
    fn quadrature_is_exact_to_its_degree() {
        for kind in KINDS {
            let cmax = if kind.dim() == 3 { 4 } else { 1 };
            for a in 0..4 {
                for b in 0..4 {
                    for c in 0..cmax {
                        let total = a + b + c;
                        let exact_expected = match kind {
                            CellKind::Tri3 | CellKind::Tet4 => total <= 2,
                            CellKind::Quad4 | CellKind::Hex8 => true, // degree ≤ 3 each
                        };
                        let q: f64 = quadrature(kind)
                            .iter()
                            .map(|(xi, w)| w * xi[0].powi(a) * xi[1].powi(b) * xi[2].powi(c))
                            .sum();
                        let e = exact_monomial(kind, [a, b, c]);
                        if exact_expected {
                            assert!((q - e).abs() < 1e-15, "{kind:?} {a} {b} {c}: {q} vs {e}");
                        } else if total == 3 && (a == 3 || b == 3 || c == 3) {
                            assert!(
                                (q - e).abs() > 1e-6,
                                "{kind:?}: degree 3 should not be exact"
                            );
                        }
                    }
                }
            }
            // Mass matrix of the reference element: Σ_ij M_ij = volume, and for simplices
            // M_ii = 2 M_ij (i ≠ j) exactly.
            let npc = kind.nodes_per_cell();
            let mut m = vec![0.0; npc * npc];
            let mut n = [0.0; 8];
            for (xi, w) in quadrature(kind) {
                values(kind, xi, &mut n);
                for i in 0..npc {
                    for j in 0..npc {
                        m[i * npc + j] += w * n[i] * n[j];
                    }
                }
            }
            let vol = exact_monomial(kind, [0, 0, 0]);
            assert!((m.iter().sum::<f64>() - vol).abs() < 1e-14 * vol);
            if matches!(kind, CellKind::Tri3 | CellKind::Tet4) {
                let d = kind.dim() as f64;
                let off = vol / ((d + 1.0) * (d + 2.0));
                for i in 0..npc {
                    for j in 0..npc {
                        let e = if i == j { 2.0 * off } else { off };
                        assert!((m[i * npc + j] - e).abs() < 1e-15, "{kind:?}");
                    }
                }
            }
            if kind == CellKind::Hex8 {
                // Tensor product of 1D masses (1/3)[2 1; 1 2]: M_00 = 8/27, M_06 = 1/27.
                assert!((m[0] - 8.0 / 27.0).abs() < 1e-15 && (m[6] - 1.0 / 27.0).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn physical_gradients_of_linear_field_are_exact() {
        // Skewed cells; field u = 2 + 3x − 5y + 0.5z.
        let cases: [(CellKind, &[f64]); 4] = [
            (CellKind::Quad4, &[0.0, 0.0, 2.0, 0.2, 2.3, 1.5, -0.1, 1.0]),
            (CellKind::Tri3, &[0.1, 0.0, 1.0, 0.3, 0.2, 0.8]),
            (
                CellKind::Tet4,
                &[0.1, 0.0, 0.0, 1.0, 0.3, 0.1, 0.2, 0.8, 0.0, 0.1, 0.2, 0.9],
            ),
            (
                CellKind::Hex8,
                &[
                    0.0, 0.0, 0.0, 1.1, 0.1, 0.0, 1.0, 1.2, 0.1, 0.0, 0.9, 0.0, //
                    0.1, 0.0, 1.0, 1.0, 0.0, 1.1, 1.2, 1.1, 1.0, 0.0, 1.0, 0.9,
                ],
            ),
        ];
        let grad = [3.0, -5.0, 0.5];
        for (kind, coords) in cases {
            let npc = kind.nodes_per_cell();
            let dim = kind.dim();
            let u: Vec<f64> = (0..npc)
                .map(|i| 2.0 + (0..dim).map(|d| grad[d] * coords[dim * i + d]).sum::<f64>())
                .collect();
            let mut vol = 0.0;
            for (xi, w) in quadrature(kind) {
                let mut g = [0.0; 24];
                let det = physical_gradients(kind, coords, xi, &mut g);
                assert!(det > 0.0);
                vol += w * det;
                for d in 0..dim {
                    let gd: f64 = (0..npc).map(|i| g[dim * i + d] * u[i]).sum();
                    assert!((gd - grad[d]).abs() < 1e-12, "{kind:?} {d}: {gd}");
                }
            }
            assert!(vol > 0.0);
            // Inverted: a mirror image (x → −x) flips the sign of det.
            let mut inv = coords.to_vec();
            for i in 0..npc {
                inv[i * dim] = -inv[i * dim];
            }
            let mut g = [7.0; 24];
            let det = physical_gradients(kind, &inv, &reference_center(kind), &mut g);
            assert!(det < 0.0 && g[0] == 7.0, "{kind:?}");
        }
    }

    #[test]
    fn jacobian_forms_agree_and_invert() {
        // Skewed Quad4 and Hex8 (the Jacobian varies over the cell).
        let quad = [0.0, 0.0, 2.0, 0.2, 2.3, 1.5, -0.1, 1.0];
        let hex = [
            0.0, 0.0, 0.0, 1.1, 0.1, 0.0, 1.0, 1.2, 0.1, 0.0, 0.9, 0.0, //
            0.1, 0.0, 1.0, 1.0, 0.0, 1.1, 1.2, 1.1, 1.0, 0.0, 1.0, 0.9,
        ];
        let xi = [0.3, -0.4, 0.2];
        let mut g = [0.0; 24];
        let (a, det) = jacobian(CellKind::Quad4, &quad, &xi, &mut g);
        let j = jacobian_2d(CellKind::Quad4, &quad, &xi, &mut g);
        assert_eq!(det, j.determinant());
        assert!((j * j.try_inverse().unwrap() - Matrix2::identity()).amax() < 1e-14);
        for r in 0..3 {
            for c in 0..3 {
                assert_eq!(a[r][c], if r < 2 && c < 2 { j[(r, c)] } else { 0.0 });
            }
        }
        let (a, det) = jacobian(CellKind::Hex8, &hex, &xi, &mut g);
        let j = jacobian_3d(CellKind::Hex8, &hex, &xi, &mut g);
        assert_eq!(det, j.determinant());
        assert!((j * j.try_inverse().unwrap() - Matrix3::identity()).amax() < 1e-14);
        for r in 0..3 {
            for c in 0..3 {
                assert_eq!(a[r][c], j[(r, c)]);
            }
        }
        // The determinant is the cell volume over the reference volume for an affine map.
        let tri = [1.0, 1.0, 4.0, 1.0, 1.0, 3.0];
        let j = jacobian_2d(CellKind::Tri3, &tri, &[0.2, 0.2], &mut g);
        assert_eq!(j, Matrix2::new(3.0, 0.0, 0.0, 2.0));
    }
}
