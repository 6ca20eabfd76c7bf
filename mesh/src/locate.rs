//! Point location on a uniform bucket grid over cell bounding boxes.

use nalgebra::{Matrix2, Matrix3, SVector, Vector2, Vector3};

use crate::{shape, CellKind, Mesh, MAX_NODES_PER_CELL};

/// Tolerance on reference coordinates: a point at most this far outside a cell (in reference
/// units) is taken as inside, so points on shared edges and at nodes are always found.
const REF_TOL: f64 = 1e-10;
/// Absolute geometric tolerance relative to the mesh bounding-box diagonal.
const GEOM_TOL: f64 = 1e-10;
/// How far inside its hint cell (in reference coordinates) a point must lie for
/// [`PointLocator::locate_near`] to skip the search: far above [`REF_TOL`], so the
/// tolerance band of no neighbouring cell reaches it.
pub const HINT_MARGIN: f64 = 1e-6;

/// Finds the cell containing a point and the reference coordinates there.
///
/// Built once per mesh (O(cells)); a lookup visits the cells whose (slightly enlarged)
/// bounding boxes overlap the point's bucket, O(1) on average for quasi-uniform meshes.
/// The locator owns a copy of the geometry it needs, so it does not borrow the mesh.
///
/// Deterministic: when a point lies in several cells (on a shared edge or node), the lowest
/// cell index wins.
#[derive(Debug, Clone)]
pub struct PointLocator {
    kind: CellKind,
    dim: usize,
    points: Vec<f64>,
    cells: Vec<u32>,
    lo: [f64; 3],
    h: [f64; 3],
    n: [usize; 3],
    tol: f64,
    /// CSR: cells of bucket `b` are `bucket_cells[bucket_start[b]..bucket_start[b + 1]]`,
    /// ascending.
    bucket_start: Vec<usize>,
    bucket_cells: Vec<u32>,
}

impl PointLocator {
    /// Builds the bucket grid (about one bucket per cell).
    pub fn new(mesh: &Mesh) -> PointLocator {
        let dim = mesh.dim;
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        if mesh.num_nodes() > 0 {
            lo[..dim].copy_from_slice(mesh.point(0));
            hi[..dim].copy_from_slice(mesh.point(0));
        }
        for i in 0..mesh.num_nodes() {
            for (d, &x) in mesh.point(i).iter().enumerate() {
                lo[d] = lo[d].min(x);
                hi[d] = hi[d].max(x);
            }
        }
        let diag = (0..dim)
            .map(|d| (hi[d] - lo[d]).powi(2))
            .sum::<f64>()
            .sqrt();
        let tol = GEOM_TOL * diag.max(f64::MIN_POSITIVE);
        for d in 0..dim {
            lo[d] -= tol;
            hi[d] += tol;
        }
        // Buckets: about as many as cells, shaped like the bounding box.
        let ncells = mesh.num_cells().max(1) as f64;
        let extent: Vec<f64> = (0..dim).map(|d| hi[d] - lo[d]).collect();
        let vol: f64 = extent.iter().product();
        let side = (vol / ncells).powf(1.0 / dim as f64);
        let mut n = [1usize; 3];
        let mut h = [1.0; 3];
        for d in 0..dim {
            n[d] = ((extent[d] / side).ceil() as usize).clamp(1, 1 << 12);
            h[d] = extent[d] / n[d] as f64;
        }
        let nb: usize = n[..dim].iter().product();
        let bucket_of =
            |x: f64, d: usize| (((x - lo[d]) / h[d]).floor().max(0.0) as usize).min(n[d] - 1);
        // Two passes: count, then fill (cells visited in ascending order → sorted lists).
        let mut counts = vec![0usize; nb + 1];
        let mut ranges = Vec::with_capacity(mesh.num_cells());
        for c in 0..mesh.num_cells() {
            let mut clo = [f64::INFINITY; 3];
            let mut chi = [f64::NEG_INFINITY; 3];
            for &v in mesh.cell_nodes(c) {
                for (d, &x) in mesh.point(v as usize).iter().enumerate() {
                    clo[d] = clo[d].min(x);
                    chi[d] = chi[d].max(x);
                }
            }
            let mut r = [[0usize; 2]; 3];
            for d in 0..dim {
                r[d] = [bucket_of(clo[d] - tol, d), bucket_of(chi[d] + tol, d)];
            }
            for_each_bucket(&r, dim, &n, |b| counts[b + 1] += 1);
            ranges.push(r);
        }
        for b in 0..nb {
            counts[b + 1] += counts[b];
        }
        let mut fill = counts.clone();
        let mut bucket_cells = vec![0u32; counts[nb]];
        for (c, r) in ranges.iter().enumerate() {
            for_each_bucket(r, dim, &n, |b| {
                bucket_cells[fill[b]] = c as u32;
                fill[b] += 1;
            });
        }
        PointLocator {
            kind: mesh.kind,
            dim,
            points: mesh.points.clone(),
            cells: mesh.cells.clone(),
            lo,
            h,
            n,
            tol,
            bucket_start: counts,
            bucket_cells,
        }
    }

    /// The lowest-index cell containing `p` (within tolerance) and the reference coordinates
    /// of `p` in it (unused components 0), or `None` if `p` is outside the mesh.
    /// Reference coordinates may lie outside the reference element by up to 1e-10.
    pub fn locate(&self, p: &[f64]) -> Option<(usize, [f64; 3])> {
        if p.len() < self.dim || p[..self.dim].iter().any(|x| !x.is_finite()) {
            return None;
        }
        let mut b = 0;
        for d in (0..self.dim).rev() {
            let t = (p[d] - self.lo[d]) / self.h[d];
            if t < 0.0 || t > self.n[d] as f64 {
                return None;
            }
            b = b * self.n[d] + (t.floor() as usize).min(self.n[d] - 1);
        }
        let range = self.bucket_start[b]..self.bucket_start[b + 1];
        self.bucket_cells[range].iter().find_map(|&c| {
            let xi = self.reference_coords(c as usize, p)?;
            Some((c as usize, xi))
        })
    }

    /// [`PointLocator::locate`] that first tries cell `hint` (for instance the cell of
    /// the previous point of a sequence of nearby points): when `p` lies inside it by
    /// more than [`HINT_MARGIN`] in reference coordinates, no other cell of a valid
    /// mesh contains it within the tolerance, so that is the answer `locate` gives, with
    /// the same reference coordinates; otherwise the full search runs.
    pub fn locate_near(&self, p: &[f64], hint: Option<usize>) -> Option<(usize, [f64; 3])> {
        if let Some(c) = hint.filter(|&c| c < self.cells.len() / self.kind.nodes_per_cell()) {
            if p.len() >= self.dim && p[..self.dim].iter().all(|x| x.is_finite()) {
                if let Some(xi) = self.reference_coords(c, p) {
                    if self.well_inside(&xi) {
                        return Some((c, xi));
                    }
                }
            }
        }
        self.locate(p)
    }

    /// Reference coordinates at least [`HINT_MARGIN`] inside the reference element.
    fn well_inside(&self, xi: &[f64; 3]) -> bool {
        let d = self.dim;
        match self.kind {
            CellKind::Tri3 | CellKind::Tet4 => {
                xi[..d].iter().all(|&v| v >= HINT_MARGIN)
                    && xi[..d].iter().sum::<f64>() <= 1.0 - HINT_MARGIN
            }
            CellKind::Quad4 | CellKind::Hex8 => {
                xi[..d].iter().all(|&v| v.abs() <= 1.0 - HINT_MARGIN)
            }
        }
    }

    /// Cell containing `p` and the shape-function weights `(node, N_node(p))` there.
    /// Dimension of the located points.
    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn interpolation_weights(&self, p: &[f64]) -> Option<(usize, Vec<(u32, f64)>)> {
        let (c, xi) = self.locate(p)?;
        let npc = self.kind.nodes_per_cell();
        let mut n = [0.0; MAX_NODES_PER_CELL];
        shape::values(self.kind, &xi, &mut n);
        let nodes = &self.cells[c * npc..(c + 1) * npc];
        Some((
            c,
            nodes.iter().zip(n.iter()).map(|(&v, &w)| (v, w)).collect(),
        ))
    }

    fn coords(&self, c: usize) -> [f64; MAX_NODES_PER_CELL * 3] {
        let npc = self.kind.nodes_per_cell();
        let dim = self.dim;
        let mut x = [0.0; MAX_NODES_PER_CELL * 3];
        for (k, &v) in self.cells[c * npc..(c + 1) * npc].iter().enumerate() {
            let v = v as usize;
            x[k * dim..(k + 1) * dim].copy_from_slice(&self.points[v * dim..(v + 1) * dim]);
        }
        x
    }

    /// Reference coordinates of `p` in cell `c` if `p` is inside (within tolerance).
    fn reference_coords(&self, c: usize, p: &[f64]) -> Option<[f64; 3]> {
        let x = self.coords(c);
        // A point outside the cell's bounding box (enlarged by the tolerance) is not in
        // the cell: skip the inverse map (most candidates of a bucket are such cells).
        let npc = self.kind.nodes_per_cell();
        for d in 0..self.dim {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for k in 0..npc {
                lo = lo.min(x[k * self.dim + d]);
                hi = hi.max(x[k * self.dim + d]);
            }
            if p[d] < lo - self.tol || p[d] > hi + self.tol {
                return None;
            }
        }
        match self.kind {
            CellKind::Tri3 => {
                // Affine map: x = x0 + J ξ, the columns of J the edges from node 0.
                let j = Matrix2::new(x[2] - x[0], x[4] - x[0], x[3] - x[1], x[5] - x[1]);
                let r = Vector2::new(p[0] - x[0], p[1] - x[1]);
                let xi = j.try_inverse()? * r;
                let ok = xi.x >= -REF_TOL && xi.y >= -REF_TOL && xi.x + xi.y <= 1.0 + REF_TOL;
                ok.then_some([xi.x, xi.y, 0.0])
            }
            CellKind::Tet4 => {
                let node = |k: usize| Vector3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
                let x0 = node(0);
                let j = Matrix3::from_columns(&[node(1) - x0, node(2) - x0, node(3) - x0]);
                let xi = j.try_inverse()? * (Vector3::new(p[0], p[1], p[2]) - x0);
                let ok = xi.iter().all(|&v| v >= -REF_TOL) && xi.sum() <= 1.0 + REF_TOL;
                ok.then_some(xi.into())
            }
            CellKind::Quad4 => match parallelogram_coords(&x, p) {
                // The same acceptance as Newton's: inside, and the map reproduces p.
                Some(xi) => {
                    let inside = xi.iter().all(|v| v.abs() <= 1.0 + REF_TOL);
                    (inside && self.quad_residual(&x, &xi, p) <= self.tol)
                        .then_some([xi[0], xi[1], 0.0])
                }
                None => {
                    let xi = self.newton::<2>(&x, p)?;
                    Some([xi[0], xi[1], 0.0])
                }
            },
            CellKind::Hex8 => self.newton::<3>(&x, p).map(Into::into),
        }
    }

    /// Largest component of x(ξ) − p in a Quad4 cell with node coordinates `x`.
    fn quad_residual(&self, x: &[f64], xi: &[f64; 2], p: &[f64]) -> f64 {
        let m = shape::map_point(CellKind::Quad4, x, xi);
        (m[0] - p[0]).abs().max((m[1] - p[1]).abs())
    }

    /// Reference coordinates of `p` in a Quad4 (`D` = 2) or Hex8 (`D` = 3) cell with node
    /// coordinates `x`, by Newton on the (bi/tri)linear map from the centre; `None` unless it
    /// converges inside the reference square/cube. The cell has a positive Jacobian at its
    /// corners (checked in `Mesh::new`), so the map is invertible for the meshes we build and
    /// Newton converges for inside points.
    fn newton<const D: usize>(&self, x: &[f64], p: &[f64]) -> Option<SVector<f64, D>> {
        let target = SVector::<f64, D>::from_column_slice(&p[..D]);
        // Reference coordinates are passed as slices of length `D` = `dim`.
        let map = |xi: &SVector<f64, D>| {
            SVector::<f64, D>::from_column_slice(
                &shape::map_point(self.kind, x, xi.as_slice())[..D],
            )
        };
        let mut xi = SVector::<f64, D>::zeros();
        let mut g = [0.0; MAX_NODES_PER_CELL * 3];
        for _ in 0..30 {
            let j = shape::jacobian_matrix::<D>(self.kind, x, xi.as_slice(), &mut g);
            let dxi = j.try_inverse()? * (map(&xi) - target);
            xi -= dxi;
            if !xi.iter().all(|v| v.abs() < 10.0) {
                return None; // far outside (or NaN)
            }
            if dxi.amax() < 1e-14 {
                break;
            }
        }
        // Accept only a converged solution inside the reference square/cube.
        let resid = (map(&xi) - target).amax();
        let inside = xi.iter().all(|v| v.abs() <= 1.0 + REF_TOL);
        (inside && resid <= self.tol).then_some(xi)
    }
}

/// Reference coordinates of `p` in a Quad4 cell (nodes `x`, counter-clockwise from
/// (−1, −1)) that is a parallelogram, x0 + x2 = x1 + x3 exactly (every cell of a
/// generated rectangle): the map is then affine, x = c + ξ a + η b, and one 2 × 2 solve
/// gives ξ (Newton's answer, without its iterations). `None` for other cells, or a
/// degenerate one.
fn parallelogram_coords(x: &[f64], p: &[f64]) -> Option<[f64; 2]> {
    let node = |k: usize| [x[2 * k], x[2 * k + 1]];
    let (x0, x1, x2, x3) = (node(0), node(1), node(2), node(3));
    if x0[0] + x2[0] != x1[0] + x3[0] || x0[1] + x2[1] != x1[1] + x3[1] {
        return None;
    }
    let c = [
        0.25 * (x0[0] + x1[0] + x2[0] + x3[0]),
        0.25 * (x0[1] + x1[1] + x2[1] + x3[1]),
    ];
    let a = [
        0.25 * (x1[0] - x0[0] + x2[0] - x3[0]),
        0.25 * (x1[1] - x0[1] + x2[1] - x3[1]),
    ];
    let b = [
        0.25 * (x3[0] - x0[0] + x2[0] - x1[0]),
        0.25 * (x3[1] - x0[1] + x2[1] - x1[1]),
    ];
    let det = a[0] * b[1] - a[1] * b[0];
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let r = [p[0] - c[0], p[1] - c[1]];
    Some([
        (r[0] * b[1] - r[1] * b[0]) / det,
        (a[0] * r[1] - a[1] * r[0]) / det,
    ])
}

/// Calls `f` with the flat index of every bucket in the box `r` (inclusive ranges).
fn for_each_bucket(r: &[[usize; 2]; 3], dim: usize, n: &[usize; 3], mut f: impl FnMut(usize)) {
    match dim {
        2 => {
            for j in r[1][0]..=r[1][1] {
                for i in r[0][0]..=r[0][1] {
                    f(i + n[0] * j);
                }
            }
        }
        _ => {
            for k in r[2][0]..=r[2][1] {
                for j in r[1][0]..=r[1][1] {
                    for i in r[0][0]..=r[0][1] {
                        f(i + n[0] * (j + n[1] * k));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::rectangle;

    fn skewed_quads() -> Mesh {
        // 3×2 structured mesh with interior nodes displaced (cells stay convex).
        let mut m = rectangle([0.0, 3.0], [0.0, 2.0], 3, 2, CellKind::Quad4).unwrap();
        for (k, dx, dy) in [(5usize, 0.2, 0.1), (6, -0.15, 0.2)] {
            m.points[2 * k] += dx;
            m.points[2 * k + 1] += dy;
        }
        Mesh::new(2, CellKind::Quad4, m.points, m.cells, m.boundaries).unwrap()
    }

    fn meshes() -> Vec<Mesh> {
        vec![
            rectangle([0.0, 1.0], [0.0, 0.5], 7, 4, CellKind::Tri3).unwrap(),
            rectangle([0.0, 1.0], [0.0, 0.5], 7, 4, CellKind::Quad4).unwrap(),
            skewed_quads(),
        ]
    }

    #[test]
    fn finds_nodes_edges_and_interior_points() {
        for m in meshes() {
            let loc = PointLocator::new(&m);
            for i in 0..m.num_nodes() {
                let (c, _) = loc.locate(m.point(i)).unwrap_or_else(|| panic!("node {i}"));
                // lowest-index cell containing the node
                let lowest = (0..m.num_cells())
                    .find(|&c| m.cell_nodes(c).contains(&(i as u32)))
                    .unwrap();
                assert_eq!(c, lowest, "node {i}");
            }
            for c in 0..m.num_cells() {
                let cen = m.cell_centroid(c);
                assert_eq!(loc.locate(&cen[..2]).unwrap().0, c);
                let nodes = m.cell_nodes(c);
                let (a, b) = (m.point(nodes[0] as usize), m.point(nodes[1] as usize));
                let mid = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
                let (found, _) = loc.locate(&mid).unwrap();
                assert!(found <= c);
            }
        }
    }

    #[test]
    fn rejects_outside_points() {
        for m in meshes() {
            let loc = PointLocator::new(&m);
            for p in [
                [-1e-6, 0.2],
                [0.5, -1e-3],
                [10.0, 10.0],
                [f64::NAN, 0.1],
                [3.5, 0.25],
            ] {
                assert!(loc.locate(&p).is_none(), "{p:?}");
            }
        }
        // Outside a non-convex domain but inside its bounding box: an L-shape of two quads.
        let pts = vec![
            0.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 0.0, 2.0, 1.0, 2.0,
        ];
        let cells = vec![0, 1, 4, 3, 1, 2, 5, 4, 3, 4, 7, 6];
        let m = Mesh::new(2, CellKind::Quad4, pts, cells, vec![]).unwrap();
        let loc = PointLocator::new(&m);
        assert!(loc.locate(&[1.5, 1.5]).is_none());
        assert_eq!(loc.locate(&[0.5, 1.5]).unwrap().0, 2);
    }

    #[test]
    fn interpolation_of_linear_field_is_exact() {
        let f = |x: &[f64]| 1.5 - 2.0 * x[0] + 0.7 * x[1];
        for m in meshes() {
            let loc = PointLocator::new(&m);
            let u: Vec<f64> = (0..m.num_nodes()).map(|i| f(m.point(i))).collect();
            let (x1, y1) = if m.num_cells() == 6 {
                (3.0, 2.0)
            } else {
                (1.0, 0.5)
            };
            for k in 0..=20 {
                for l in 0..=10 {
                    let p = [x1 * k as f64 / 20.0, y1 * l as f64 / 10.0];
                    let (_, w) = loc.interpolation_weights(&p).unwrap();
                    let s: f64 = w.iter().map(|&(_, wi)| wi).sum();
                    let v: f64 = w.iter().map(|&(n, wi)| wi * u[n as usize]).sum();
                    assert!((s - 1.0).abs() < 1e-12);
                    assert!((v - f(&p)).abs() < 1e-12, "{p:?}");
                }
            }
        }
    }

    /// A hint gives the answer of the full search (cell and reference coordinates, bit
    /// for bit), whatever the hint: the right cell, a neighbour, a far cell, none.
    #[test]
    fn locate_near_gives_the_full_search_answer() {
        for m in meshes() {
            let loc = PointLocator::new(&m);
            let mut state = 11u64;
            let mut next = || {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64
            };
            let (w, h) = if m.points.iter().step_by(2).any(|&x| x > 1.5) {
                (3.0, 2.0)
            } else {
                (1.0, 0.5)
            };
            let mut hinted = 0;
            for k in 0..400 {
                // Random points, some on the mesh lines, some outside.
                let mut p = [next() * w * 1.1 - 0.05 * w, next() * h * 1.1 - 0.05 * h];
                if k % 5 == 0 {
                    p[0] = (p[0] * 7.0 / w).round() * w / 7.0;
                }
                let full = loc.locate(&p);
                let nc = m.num_cells();
                for hint in [
                    None,
                    full.map(|(c, _)| c),
                    Some(0),
                    Some(nc / 2),
                    Some(nc - 1),
                    Some(nc + 5),
                ] {
                    let near = loc.locate_near(&p, hint);
                    assert_eq!(
                        near.map(|(c, xi)| (c, xi.map(f64::to_bits))),
                        full.map(|(c, xi)| (c, xi.map(f64::to_bits))),
                        "point {p:?}, hint {hint:?}"
                    );
                }
                hinted += usize::from(full.is_some_and(|(_, xi)| loc.well_inside(&xi)));
            }
            assert!(hinted > 100, "the hint path is exercised ({hinted})");
        }
    }

    /// On a parallelogram the closed form gives Newton's coordinates (to rounding);
    /// other quadrilaterals take Newton.
    #[test]
    fn parallelogram_coordinates_match_newton() {
        let m = rectangle([0.0, 1.0], [0.0, 1.0], 1, 1, CellKind::Quad4).unwrap();
        let loc = PointLocator::new(&m);
        // A sheared, stretched parallelogram and a general quadrilateral.
        let sheared = [0.1, 0.2, 2.1, 0.5, 2.6, 1.9, 0.6, 1.6];
        let general = [0.0, 0.0, 2.0, 0.1, 2.3, 1.7, 0.2, 1.1];
        assert!(parallelogram_coords(&general, &[1.0, 1.0]).is_none());
        for (xi, eta) in [(0.0, 0.0), (0.3, -0.7), (-0.99, 0.99), (1.0, -1.0)] {
            let p = shape::map_point(CellKind::Quad4, &sheared, &[xi, eta]);
            let closed = parallelogram_coords(&sheared, &p).unwrap();
            let newton = loc.newton::<2>(&sheared, &p).unwrap();
            for k in 0..2 {
                assert!(
                    (closed[k] - newton[k]).abs() < 1e-14,
                    "{closed:?} {newton:?}"
                );
            }
            assert!((closed[0] - xi).abs() < 1e-14 && (closed[1] - eta).abs() < 1e-14);
        }
    }
}
