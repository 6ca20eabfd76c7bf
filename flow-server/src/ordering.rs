//! Geometric nested dissection: a fill-reducing ordering of a mesh's unknowns from their
//! coordinates (recursive coordinate bisection with vertex separators; George 1973 for
//! grids, Gilbert, Miller & Teng 1998 for well-shaped meshes).
//!
//! A set of vertices is cut across its bounding box's longest side, at the widest gap
//! between consecutive coordinates near the median (so the cut falls between two mesh
//! lines); the separator is the vertices of one side with a neighbour on the other (of
//! the side where they are fewer), and they are ordered after both sides, each ordered the same way. Sets of at
//! most `leaf_size` vertices (leaves) are ordered by the caller's leaf ordering on their
//! induced subgraph (the solver gives METIS's, which ends in minimum degree), or keep
//! their index order. On a structured grid the separators are single mesh lines, as in
//! optimal nested dissection. The cuts cost a few passes over the graph per level (no
//! multilevel coarsening), and the two sides are ordered at once. The result does not depend on
//! the thread count: each vertex's label is written by the one set that holds it, and
//! every set's cut depends only on its vertices.

use std::sync::atomic::{AtomicU64, Ordering};

/// Sets larger than this order their two sides on two threads.
const PARALLEL_MIN: usize = 20_000;

/// Symmetric adjacency of the unknowns (CSR, no diagonal).
pub(crate) struct Graph {
    pub xadj: Vec<usize>,
    pub adj: Vec<u32>,
}

impl Graph {
    /// The adjacency of a lower-triangular CSC pattern (`col_ptr`, `row_idx`).
    pub fn from_lower(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Graph {
        let mut degree = vec![0usize; n];
        for j in 0..n {
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                if i != j {
                    degree[i] += 1;
                    degree[j] += 1;
                }
            }
        }
        let mut xadj = Vec::with_capacity(n + 1);
        xadj.push(0);
        for d in &degree {
            xadj.push(xadj.last().copied().unwrap_or(0) + d);
        }
        let mut fill = xadj[..n].to_vec();
        let mut adj = vec![0u32; xadj[n]];
        for j in 0..n {
            for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
                if i != j {
                    adj[fill[i]] = j as u32;
                    fill[i] += 1;
                    adj[fill[j]] = i as u32;
                    fill[j] += 1;
                }
            }
        }
        Graph { xadj, adj }
    }

    fn neighbours(&self, v: u32) -> &[u32] {
        &self.adj[self.xadj[v as usize]..self.xadj[v as usize + 1]]
    }
}

/// Orders a leaf: its induced subgraph (`xadj`, `adj`, local indices) to its local
/// elimination order, or `None` to keep the index order.
pub(crate) type LeafOrder<'a> = &'a (dyn Fn(&[usize], &[u32]) -> Option<Vec<usize>> + Sync);

/// The vertices of `graph` in elimination order (`perm[k]` is eliminated k-th), from
/// their coordinates (`dim` per vertex): cuts down to sets of at most `leaf_size`
/// vertices, each ordered by `leaf`.
pub(crate) fn geometric_dissection(
    graph: &Graph,
    dim: usize,
    coords: &[f64],
    leaf_size: usize,
    leaf: LeafOrder,
) -> Vec<usize> {
    let n = graph.xadj.len() - 1;
    assert_eq!(coords.len(), n * dim, "coordinates of another graph");
    assert!(n < u32::MAX as usize, "too many unknowns");
    let labels: Vec<AtomicU64> = (0..n).map(|_| AtomicU64::new(1)).collect();
    let cx = Cut {
        graph,
        dim,
        coords,
        labels: &labels,
        leaf_size: leaf_size.max(1),
        leaf,
    };
    cx.order((0..n as u32).collect(), 1)
        .into_iter()
        .map(|v| v as usize)
        .collect()
}

struct Cut<'a> {
    graph: &'a Graph,
    dim: usize,
    coords: &'a [f64],
    /// Per vertex: the id of the set it was last put in (sets are numbered as a heap:
    /// the sides of set `id` are `2 id` and `2 id + 1`, so no two sets share an id).
    labels: &'a [AtomicU64],
    leaf_size: usize,
    leaf: LeafOrder<'a>,
}

impl Cut<'_> {
    fn coord(&self, v: u32, axis: usize) -> f64 {
        self.coords[v as usize * self.dim + axis]
    }

    /// `verts` (ascending) in elimination order; `id` is the set's heap number.
    fn order(&self, verts: Vec<u32>, id: u64) -> Vec<u32> {
        // Beyond 62 levels the heap numbers would overflow: such a set is a leaf.
        if verts.len() <= self.leaf_size || id >= 1 << 62 {
            return self.order_leaf(verts, id);
        }
        let Some((lower, upper)) = self.split(&verts) else {
            return self.order_leaf(verts, id);
        };
        let (lo_id, up_id) = (2 * id, 2 * id + 1);
        for &v in &lower {
            self.labels[v as usize].store(lo_id, Ordering::Relaxed);
        }
        for &v in &upper {
            self.labels[v as usize].store(up_id, Ordering::Relaxed);
        }
        // The separator: the vertices of one side with a neighbour on the other, of the
        // side where they are fewer.
        let touches = |v: u32, other: u64| {
            self.graph
                .neighbours(v)
                .iter()
                .any(|&w| self.labels[w as usize].load(Ordering::Relaxed) == other)
        };
        let on_lower = lower.iter().filter(|&&v| touches(v, up_id)).count();
        let on_upper = upper.iter().filter(|&&v| touches(v, lo_id)).count();
        let (lower, upper, separator) = if on_lower <= on_upper {
            let (sep, rest): (Vec<u32>, Vec<u32>) =
                lower.into_iter().partition(|&v| touches(v, up_id));
            (rest, upper, sep)
        } else {
            let (sep, rest): (Vec<u32>, Vec<u32>) =
                upper.into_iter().partition(|&v| touches(v, lo_id));
            (lower, rest, sep)
        };
        let (mut first, second) = if verts.len() > PARALLEL_MIN {
            rayon::join(|| self.order(lower, lo_id), || self.order(upper, up_id))
        } else {
            (self.order(lower, lo_id), self.order(upper, up_id))
        };
        first.extend(second);
        first.extend(separator);
        first
    }

    /// A leaf `verts` (ascending, labelled `id`) by the leaf ordering of its subgraph.
    fn order_leaf(&self, verts: Vec<u32>, id: u64) -> Vec<u32> {
        if verts.len() < 3 {
            return verts;
        }
        let (mut xadj, mut adj) = (Vec::with_capacity(verts.len() + 1), Vec::new());
        xadj.push(0);
        for &v in &verts {
            self.labels[v as usize].store(id, Ordering::Relaxed);
        }
        for &v in &verts {
            for &w in self.graph.neighbours(v) {
                if self.labels[w as usize].load(Ordering::Relaxed) == id {
                    if let Ok(k) = verts.binary_search(&w) {
                        adj.push(k as u32);
                    }
                }
            }
            xadj.push(adj.len());
        }
        match (self.leaf)(&xadj, &adj) {
            Some(local) if local.len() == verts.len() => local.iter().map(|&k| verts[k]).collect(),
            _ => verts,
        }
    }

    /// The two sides of `verts`, below and from the cut along the longest side of their
    /// bounding box (`None` if all coincide there).
    fn split(&self, verts: &[u32]) -> Option<(Vec<u32>, Vec<u32>)> {
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for &v in verts {
            for k in 0..self.dim {
                let c = self.coord(v, k);
                lo[k] = lo[k].min(c);
                hi[k] = hi[k].max(c);
            }
        }
        let axis = (0..self.dim).max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))?;
        let mut values: Vec<f64> = verts.iter().map(|&v| self.coord(v, axis)).collect();
        // The cut: the widest gap between consecutive coordinates among the middle fifth
        // (so that the cut falls between two mesh lines, not through one whose nodes are
        // not aligned), at a coordinate value (a line is not split between the sides).
        let len = values.len();
        let (a, b) = (len / 2 - len / 10, len / 2 + len / 10);
        values.select_nth_unstable_by(a, f64::total_cmp);
        let middle = &mut values[a..];
        middle.select_nth_unstable_by(b - a, f64::total_cmp);
        let middle = &mut middle[..=b - a];
        middle.sort_unstable_by(f64::total_cmp);
        // Gaps within 1 % of each other count as equal: the one nearest the median wins.
        let centre = middle.len() / 2;
        let (mut cut, mut widest, mut off) = (middle[centre], 0.0, usize::MAX);
        for (k, w) in middle.windows(2).enumerate() {
            let (gap, d) = (w[1] - w[0], (k + 1).abs_diff(centre));
            if gap > 1.01 * widest || (gap >= 0.99 * widest && d < off) {
                (cut, widest, off) = (w[1], gap.max(widest), d);
            }
        }
        let (mut lower, mut upper): (Vec<u32>, Vec<u32>) =
            verts.iter().partition(|&&v| self.coord(v, axis) < cut);
        if lower.is_empty() {
            (lower, upper) = verts.iter().partition(|&&v| self.coord(v, axis) <= cut);
        }
        (!lower.is_empty() && !upper.is_empty()).then_some((lower, upper))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The lower pattern of a Q4 grid of (m+1)² nodes (each node coupled to its 8
    /// neighbours) and the nodes' coordinates.
    pub(crate) fn q4_grid(m: usize) -> (usize, Vec<usize>, Vec<usize>, Vec<f64>) {
        let side = m + 1;
        let n = side * side;
        let (mut col_ptr, mut row_idx) = (vec![0], Vec::new());
        for j in 0..n {
            let (x, y) = (j % side, j / side);
            let mut rows = vec![j];
            for (dx, dy) in [(1i64, 0i64), (-1, 1), (0, 1), (1, 1)] {
                let (a, b) = (x as i64 + dx, y as i64 + dy);
                if a >= 0 && a < side as i64 && b < side as i64 {
                    rows.push(b as usize * side + a as usize);
                }
            }
            rows.sort_unstable();
            row_idx.extend(rows);
            col_ptr.push(row_idx.len());
        }
        let coords = (0..n)
            .flat_map(|j| [(j % side) as f64, (j / side) as f64])
            .collect();
        (n, col_ptr, row_idx, coords)
    }

    #[test]
    fn is_a_permutation_that_orders_a_grid_line_separator_last_whatever_the_threads() {
        let (n, col_ptr, row_idx, coords) = q4_grid(200);
        let g = Graph::from_lower(n, &col_ptr, &row_idx);
        let perm = geometric_dissection(&g, 2, &coords, 4, &|_, _| None);
        let mut seen = vec![false; n];
        for &v in &perm {
            assert!(!seen[v], "{v} twice");
            seen[v] = true;
        }
        assert!(seen.iter().all(|&s| s));
        // The top-level separator is one grid line (201 nodes, x or y = 99), ordered last.
        let last: Vec<usize> = perm[n - 201..].to_vec();
        let line = |c: fn(usize) -> usize| last.iter().all(|&v| c(v) == 99);
        assert!(line(|v| v % 201) || line(|v| v / 201), "{:?}", &last[..5]);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| geometric_dissection(&g, 2, &coords, 4, &|_, _| None));
        assert_eq!(one, perm);
    }
}
