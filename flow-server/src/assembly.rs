//! Element kernels (local) and the global sparse pattern with precomputed scatter positions.
//!
//! The global matrices are stored full (both triangles) in CSC over all nodes: they give the
//! consistent boundary reactions. The reduced system on free (non-Dirichlet) nodes is the
//! lower triangle of the free–free block, filled from the full values by a precomputed map.

use mesh::{shape, CellKind, Mesh, MAX_DIM, MAX_NODES_PER_CELL};
use rayon::prelude::*;

/// Error from an element kernel: the cell's Jacobian is not positive at a quadrature point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BadJacobian {
    pub(crate) det: f64,
}

/// Element matrices of one cell with node coordinates `coords` (any [`CellKind`]): the
/// unit-conductivity stiffness `∫ ∇N_i · ∇N_j` and the unit-storage consistent mass
/// `∫ N_i N_j`, row-major `npc × npc`, and the gradient integrals `∫ ∇N_i` (`npc × dim`,
/// node-major; the gravity load is `ρ_f (k/μ) g · ∫ ∇N_i`).
pub(crate) fn element_matrices(
    kind: CellKind,
    coords: &[f64],
    stiff: &mut [f64],
    mass: &mut [f64],
    grad: &mut [f64],
) -> Result<(), BadJacobian> {
    let npc = kind.nodes_per_cell();
    let dim = kind.dim();
    stiff[..npc * npc].fill(0.0);
    mass[..npc * npc].fill(0.0);
    grad[..npc * dim].fill(0.0);
    let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
    let mut n = [0.0; MAX_NODES_PER_CELL];
    for (xi, w) in shape::quadrature(kind) {
        let det = shape::physical_gradients(kind, coords, xi, &mut g);
        if !(det > 0.0) {
            return Err(BadJacobian { det });
        }
        shape::values(kind, xi, &mut n);
        let wd = w * det;
        for i in 0..npc {
            for d in 0..dim {
                grad[i * dim + d] += wd * g[i * dim + d];
            }
            for j in 0..npc {
                let gij: f64 = (0..dim).map(|d| g[i * dim + d] * g[j * dim + d]).sum();
                stiff[i * npc + j] += wd * gij;
                mass[i * npc + j] += wd * n[i] * n[j];
            }
        }
    }
    Ok(())
}

/// Load vector `∫ f N_i` of one cell for a source density `f(x)` (cell quadrature).
#[cfg(test)]
pub(crate) fn element_load(
    kind: CellKind,
    coords: &[f64],
    f: &dyn Fn(&[f64]) -> f64,
    out: &mut [f64],
) {
    let npc = kind.nodes_per_cell();
    out[..npc].fill(0.0);
    let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
    let mut n = [0.0; MAX_NODES_PER_CELL];
    for (xi, w) in shape::quadrature(kind) {
        let det = shape::physical_gradients(kind, coords, xi, &mut g);
        shape::values(kind, xi, &mut n);
        let x = shape::map_point(kind, coords, xi);
        let fx = f(&x[..kind.dim()]);
        for i in 0..npc {
            out[i] += w * det * fx * n[i];
        }
    }
}

/// Facet integrals of a boundary facet with `npf` nodes at `coords` (`dim` per node):
/// the facet mass `∫ N_i N_j dΓ` (`npf × npf`) and the load `∫ N_i dΓ` (`npf`). Line2 (in
/// 2D) and Tri3 facets are exact closed forms; Quad4 facets use 2×2 Gauss on the bilinear
/// map (nodes counter-clockwise), also for warped facets.
pub(crate) fn facet_integrals(
    coords: &[f64],
    npf: usize,
    dim: usize,
    mass: &mut [f64],
    load: &mut [f64],
) {
    let p = |i: usize, d: usize| if d < dim { coords[i * dim + d] } else { 0.0 };
    let sub = |i: usize, j: usize| [p(i, 0) - p(j, 0), p(i, 1) - p(j, 1), p(i, 2) - p(j, 2)];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    match npf {
        2 | 3 => {
            let measure = if npf == 2 {
                norm(sub(1, 0))
            } else {
                0.5 * norm(cross(sub(1, 0), sub(2, 0)))
            };
            let (diag, off) = if npf == 2 {
                (measure / 3.0, measure / 6.0)
            } else {
                (measure / 6.0, measure / 12.0)
            };
            for i in 0..npf {
                load[i] = measure / npf as f64;
                for j in 0..npf {
                    mass[i * npf + j] = if i == j { diag } else { off };
                }
            }
        }
        4 => {
            const Q: [[f64; 2]; 4] = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
            const G: f64 = 0.577_350_269_189_625_8;
            mass[..16].fill(0.0);
            load[..4].fill(0.0);
            for (a, b) in [(-G, -G), (G, -G), (G, G), (-G, G)] {
                let mut n = [0.0; 4];
                let (mut xa, mut xb) = ([0.0; 3], [0.0; 3]);
                for (i, q) in Q.iter().enumerate() {
                    n[i] = 0.25 * (1.0 + a * q[0]) * (1.0 + b * q[1]);
                    let (da, db) = (
                        0.25 * q[0] * (1.0 + b * q[1]),
                        0.25 * q[1] * (1.0 + a * q[0]),
                    );
                    for d in 0..3 {
                        xa[d] += da * p(i, d);
                        xb[d] += db * p(i, d);
                    }
                }
                let da = norm(cross(xa, xb));
                for i in 0..4 {
                    load[i] += da * n[i];
                    for j in 0..4 {
                        mass[i * 4 + j] += da * n[i] * n[j];
                    }
                }
            }
        }
        _ => unreachable!("facets have 2, 3 or 4 nodes"),
    }
}

/// Full symmetric CSC pattern over all nodes, with per-cell scatter positions.
#[derive(Debug, Clone)]
pub(crate) struct Pattern {
    pub(crate) col_ptr: Vec<usize>,
    pub(crate) row_idx: Vec<usize>,
    /// `npc × npc` positions into the value array per cell, row-major local `(i, j)`.
    pub(crate) scatter: Vec<usize>,
}

/// Columns per parallel task of [`Pattern::new`].
const PATTERN_CHUNK: usize = 4096;

impl Pattern {
    /// The pattern of `mesh`: column j holds the nodes of the cells around node j, sorted.
    /// Built from the node → cells adjacency, columns in parallel (each column's rows
    /// depend only on the mesh, so the result does not depend on the thread count).
    pub(crate) fn new(mesh: &Mesh) -> Pattern {
        let n = mesh.num_nodes();
        let nc = mesh.num_cells();
        let npc = mesh.kind.nodes_per_cell();
        // Node → cells (CSR, cells ascending).
        let mut cell_start = vec![0usize; n + 1];
        for &v in &mesh.cells {
            cell_start[v as usize + 1] += 1;
        }
        for j in 0..n {
            cell_start[j + 1] += cell_start[j];
        }
        let mut fill = cell_start[..n].to_vec();
        let mut cells_of = vec![0u32; cell_start[n]];
        for c in 0..nc {
            for &v in mesh.cell_nodes(c) {
                cells_of[fill[v as usize]] = c as u32;
                fill[v as usize] += 1;
            }
        }
        // Columns in chunks: each chunk's rows and column lengths, then joined in order.
        let chunks: Vec<(Vec<usize>, Vec<usize>)> = (0..n.div_ceil(PATTERN_CHUNK))
            .into_par_iter()
            .map(|k| {
                let (lo, hi) = (k * PATTERN_CHUNK, ((k + 1) * PATTERN_CHUNK).min(n));
                let mut rows = Vec::with_capacity((hi - lo) * 3 * npc);
                let mut lens = Vec::with_capacity(hi - lo);
                for j in lo..hi {
                    let first = rows.len();
                    for &c in &cells_of[cell_start[j]..cell_start[j + 1]] {
                        rows.extend(mesh.cell_nodes(c as usize).iter().map(|&i| i as usize));
                    }
                    rows[first..].sort_unstable();
                    let mut kept = first;
                    for r in first..rows.len() {
                        if kept == first || rows[r] != rows[kept - 1] {
                            rows[kept] = rows[r];
                            kept += 1;
                        }
                    }
                    rows.truncate(kept);
                    lens.push(kept - first);
                }
                (rows, lens)
            })
            .collect();
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0);
        let mut row_idx = Vec::with_capacity(chunks.iter().map(|c| c.0.len()).sum());
        for (rows, lens) in &chunks {
            row_idx.extend_from_slice(rows);
            for &l in lens {
                col_ptr.push(col_ptr.last().copied().unwrap_or(0) + l);
            }
        }
        let mut scatter = vec![0usize; nc * npc * npc];
        scatter
            .par_chunks_mut(npc * npc)
            .enumerate()
            .for_each(|(c, out)| {
                let nodes = mesh.cell_nodes(c);
                for (a, &i) in nodes.iter().enumerate() {
                    for (b, &j) in nodes.iter().enumerate() {
                        let (s, e) = (col_ptr[j as usize], col_ptr[j as usize + 1]);
                        // Present by construction.
                        let k = row_idx[s..e].binary_search(&(i as usize)).unwrap_or(0);
                        out[a * npc + b] = s + k;
                    }
                }
            });
        Pattern {
            col_ptr,
            row_idx,
            scatter,
        }
    }

    pub(crate) fn nnz(&self) -> usize {
        self.row_idx.len()
    }
}

/// The reduced (free–free, lower triangle) pattern and the map from full positions.
#[derive(Debug, Clone)]
pub(crate) struct Reduced {
    /// Node per free index, ascending.
    pub(crate) free_nodes: Vec<usize>,
    pub(crate) col_ptr: Vec<usize>,
    pub(crate) row_idx: Vec<usize>,
    /// `(full position, reduced position)` pairs.
    pub(crate) map: Vec<(usize, usize)>,
}

impl Reduced {
    pub(crate) fn new(full: &Pattern, is_dirichlet: &[bool]) -> Reduced {
        let n = is_dirichlet.len();
        let mut free_index = vec![usize::MAX; n];
        let mut free_nodes = Vec::new();
        for (node, &d) in is_dirichlet.iter().enumerate() {
            if !d {
                free_index[node] = free_nodes.len();
                free_nodes.push(node);
            }
        }
        let mut col_ptr = vec![0];
        let mut row_idx = Vec::new();
        let mut map = Vec::new();
        for (jf, &j) in free_nodes.iter().enumerate() {
            for pos in full.col_ptr[j]..full.col_ptr[j + 1] {
                let i = full.row_idx[pos];
                let fi = free_index[i];
                if fi != usize::MAX && fi >= jf {
                    map.push((pos, row_idx.len()));
                    row_idx.push(fi);
                }
            }
            col_ptr.push(row_idx.len());
        }
        Reduced {
            free_nodes,
            col_ptr,
            row_idx,
            map,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mesh::generate::rectangle;

    #[test]
    fn element_matrices_properties() {
        for (kind, coords) in [
            (
                CellKind::Quad4,
                vec![0.0, 0.0, 2.0, 0.2, 2.3, 1.5, -0.1, 1.0],
            ),
            (CellKind::Tri3, vec![0.1, 0.0, 1.0, 0.3, 0.2, 0.8]),
        ] {
            let npc = kind.nodes_per_cell();
            let (mut k, mut m, mut g) = ([0.0; 16], [0.0; 16], [0.0; 8]);
            element_matrices(kind, &coords, &mut k, &mut m, &mut g).unwrap();
            // ∫ ∇N_i sums to 0 (partition of unity).
            for d in 0..2 {
                let s: f64 = (0..npc).map(|i| g[i * 2 + d]).sum();
                assert!(s.abs() < 1e-14);
            }
            let area = {
                let mesh =
                    mesh::Mesh::new(2, kind, coords.clone(), (0..npc as u32).collect(), vec![])
                        .unwrap();
                mesh.cell_volume(0)
            };
            let msum: f64 = m[..npc * npc].iter().sum();
            assert!((msum - area).abs() < 1e-14, "{kind:?} mass sums to area");
            for i in 0..npc {
                let row: f64 = k[i * npc..(i + 1) * npc].iter().sum();
                assert!(row.abs() < 1e-14, "{kind:?} constants in the kernel");
                for j in 0..npc {
                    assert!((k[i * npc + j] - k[j * npc + i]).abs() < 1e-15);
                }
            }
            // Energy of the linear field u = x: ∫ |∇u|² = area.
            let u: Vec<f64> = (0..npc).map(|i| coords[2 * i]).collect();
            let e: f64 = (0..npc)
                .flat_map(|i| (0..npc).map(move |j| (i, j)))
                .map(|(i, j)| u[i] * k[i * npc + j] * u[j])
                .sum();
            assert!((e - area).abs() < 1e-13, "{kind:?}");
        }
        // Known P1 mass matrix: area/12 [2 1 1; 1 2 1; 1 1 2].
        let (mut k, mut m, mut g) = ([0.0; 9], [0.0; 9], [0.0; 6]);
        element_matrices(
            CellKind::Tri3,
            &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
            &mut k,
            &mut m,
            &mut g,
        )
        .unwrap();
        assert!((m[0] - 1.0 / 12.0).abs() < 1e-16 && (m[1] - 1.0 / 24.0).abs() < 1e-16);
        assert!(element_matrices(
            CellKind::Tri3,
            &[0.0, 0.0, 0.0, 1.0, 1.0, 0.0],
            &mut k,
            &mut m,
            &mut g
        )
        .is_err());
    }

    #[test]
    fn facet_integrals_sum_to_measure_and_reproduce_mass() {
        let (mut m, mut l) = ([0.0; 16], [0.0; 4]);
        facet_integrals(&[0.0, 0.0, 3.0, 4.0], 2, 2, &mut m, &mut l);
        assert_eq!(l[..2], [2.5, 2.5]);
        assert!((m[0] - 5.0 / 3.0).abs() < 1e-15 && (m[1] - 5.0 / 6.0).abs() < 1e-15);
        facet_integrals(
            &[0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.0, 0.0],
            3,
            3,
            &mut m,
            &mut l,
        );
        let s: f64 = l[..3].iter().sum();
        assert!((s - 3.0).abs() < 1e-14);
        let ms: f64 = m[..9].iter().sum();
        assert!((ms - 3.0).abs() < 1e-14);
        // A 2 × 3 rectangle in the plane x = 1, counter-clockwise.
        facet_integrals(
            &[1.0, 0.0, 0.0, 1.0, 2.0, 0.0, 1.0, 2.0, 3.0, 1.0, 0.0, 3.0],
            4,
            3,
            &mut m,
            &mut l,
        );
        for v in &l[..4] {
            assert!((v - 1.5).abs() < 1e-14);
        }
        // Bilinear mass: 6/36 [4 2 1 2; ...].
        assert!((m[0] - 6.0 * 4.0 / 36.0).abs() < 1e-14 && (m[2] - 6.0 / 36.0).abs() < 1e-14);
    }

    #[test]
    fn pattern_and_reduction() {
        let m = rectangle([0.0, 1.0], [0.0, 1.0], 2, 1, CellKind::Quad4).unwrap();
        let p = Pattern::new(&m);
        // 6 nodes; corner nodes couple to 4, middle nodes to 6.
        assert_eq!(p.nnz(), 4 * 4 + 2 * 6);
        let mut dirichlet = vec![false; 6];
        dirichlet[0] = true;
        dirichlet[3] = true;
        let r = Reduced::new(&p, &dirichlet);
        assert_eq!(r.free_nodes, vec![1, 2, 4, 5]);
        assert_eq!(r.col_ptr.len(), 5);
        for (jf, win) in r.col_ptr.windows(2).enumerate() {
            let rows = &r.row_idx[win[0]..win[1]];
            assert_eq!(rows[0], jf, "diagonal first");
            assert!(rows.windows(2).all(|w| w[0] < w[1]), "sorted, unique");
        }
        // Every reduced entry comes from exactly one full entry.
        assert_eq!(r.map.len(), r.row_idx.len());
    }
}
