//! The cell-list neighbour search (O(N)) and families (bonds) in plain CSR order, the
//! layout of the reference kernels in `lps` and `damage` (the model itself stores its
//! bonds in `bond_list`).
//!
//! The family of particle i is every j ≠ i with |X_j − X_i| ≤ δ·(1 + [`HORIZON_REL_TOL`]);
//! the tiny tolerance keeps lattice sites lying exactly on the horizon (δ = 3h, say) from
//! dropping in or out through round-off. Within a family bonds are sorted by j, so the
//! layout (and every sum over it) is independent of the thread count. Every bond is stored
//! twice, once in each particle's family (directed bonds).

use rayon::prelude::*;

/// Relative tolerance on the horizon for family membership.
pub const HORIZON_REL_TOL: f64 = 1.0e-10;

/// Directed bonds in compressed-sparse-row layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Bonds {
    /// Bonds of particle i are `offsets[i]..offsets[i + 1]`; length N + 1.
    pub offsets: Vec<usize>,
    /// Neighbour index j of each bond.
    pub neighbor: Vec<u32>,
    /// Reference length |ξ| = |X_j − X_i| of each bond, m.
    pub length: Vec<f64>,
}

impl Bonds {
    /// Number of particles.
    pub fn num_particles(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Number of directed bonds (twice the number of bonds).
    pub fn num_directed(&self) -> usize {
        self.neighbor.len()
    }

    /// Bond index range of particle `i`.
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i]..self.offsets[i + 1]
    }
}

/// Squared distance between particles `i` and `j`, summed in component order.
#[inline]
pub(crate) fn dist2(dim: usize, x: &[f64], i: usize, j: usize) -> f64 {
    let mut s = 0.0;
    for k in 0..dim {
        let d = x[j * dim + k] - x[i * dim + k];
        s += d * d;
    }
    s
}

/// Builds the families of `positions` (`dim` per particle) for horizon `horizon` with a
/// cell list of cell size ≥ δ. Panics only if `dim` is 0 or `positions.len()` is not a
/// multiple of `dim` (programming errors); the particle count must fit in `u32`.
pub fn build_bonds(dim: usize, positions: &[f64], horizon: f64) -> Bonds {
    assert!(
        dim > 0 && positions.len().is_multiple_of(dim),
        "positions must hold dim values per particle"
    );
    let n = positions.len() / dim;
    assert!(n <= u32::MAX as usize, "particle count must fit in u32");
    let cut = horizon * (1.0 + HORIZON_REL_TOL);
    let cut2 = cut * cut;
    if n == 0 {
        return Bonds {
            offsets: vec![0],
            neighbor: Vec::new(),
            length: Vec::new(),
        };
    }

    // Bounding box and grid.
    let mut lo = vec![f64::INFINITY; dim];
    let mut hi = vec![f64::NEG_INFINITY; dim];
    for p in positions.chunks_exact(dim) {
        for k in 0..dim {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let cell = cut.max(f64::MIN_POSITIVE);
    let ncell: Vec<usize> = (0..dim)
        .map(|k| (((hi[k] - lo[k]) / cell).floor() as usize).saturating_add(1))
        .collect();
    let cell_of = |p: &[f64]| -> usize {
        let mut c = 0;
        for k in (0..dim).rev() {
            let ck = (((p[k] - lo[k]) / cell).floor() as usize).min(ncell[k] - 1);
            c = c * ncell[k] + ck;
        }
        c
    };
    let total_cells: usize = ncell.iter().product();

    // Counting sort of particles into cells (particle order kept within a cell).
    let cells: Vec<usize> = positions.par_chunks_exact(dim).map(cell_of).collect();
    let mut start = vec![0usize; total_cells + 1];
    for &c in &cells {
        start[c + 1] += 1;
    }
    for c in 0..total_cells {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut sorted = vec![0u32; n];
    for (i, &c) in cells.iter().enumerate() {
        sorted[fill[c]] = i as u32;
        fill[c] += 1;
    }

    // Per-particle search over the 3^dim surrounding cells.
    let families: Vec<Vec<(u32, f64)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let p = &positions[i * dim..(i + 1) * dim];
            let mut home = vec![0usize; dim];
            for k in 0..dim {
                home[k] = (((p[k] - lo[k]) / cell).floor() as usize).min(ncell[k] - 1);
            }
            let mut fam = Vec::new();
            let mut offset = vec![0i64; dim];
            let combos = 3usize.pow(dim as u32);
            'combo: for mut code in 0..combos {
                for o in offset.iter_mut() {
                    *o = (code % 3) as i64 - 1;
                    code /= 3;
                }
                let mut c = 0usize;
                for k in (0..dim).rev() {
                    let ck = home[k] as i64 + offset[k];
                    if ck < 0 || ck >= ncell[k] as i64 {
                        continue 'combo;
                    }
                    c = c * ncell[k] + ck as usize;
                }
                for &j in &sorted[start[c]..start[c + 1]] {
                    let j = j as usize;
                    if j == i {
                        continue;
                    }
                    let d2 = dist2(dim, positions, i, j);
                    if d2 <= cut2 {
                        fam.push((j as u32, d2.sqrt()));
                    }
                }
            }
            fam.sort_unstable_by_key(|&(j, _)| j);
            fam
        })
        .collect();

    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0);
    let total: usize = families.iter().map(Vec::len).sum();
    let mut neighbor = Vec::with_capacity(total);
    let mut length = Vec::with_capacity(total);
    for fam in families {
        for (j, r) in fam {
            neighbor.push(j);
            length.push(r);
        }
        offsets.push(neighbor.len());
    }
    Bonds {
        offsets,
        neighbor,
        length,
    }
}

/// A search for the neighbours of a particle within the horizon.
pub(crate) trait NeighborSearch: Sync {
    /// Calls `f(j, |X_j − X_i|²)` for every j ≠ i within the horizon (in any order).
    fn for_each_neighbor(&self, i: usize, f: impl FnMut(usize, f64));
}

/// Cell list over particle positions (cells of side ≥ the cut-off), for O(N) searches.
pub(crate) struct CellGrid<'a> {
    dim: usize,
    positions: &'a [f64],
    lo: [f64; 3],
    ncell: [usize; 3],
    cell: f64,
    start: Vec<usize>,
    sorted: Vec<u32>,
    cut2: f64,
}

impl<'a> CellGrid<'a> {
    pub(crate) fn new(dim: usize, positions: &'a [f64], horizon: f64) -> Self {
        let cut = horizon * (1.0 + HORIZON_REL_TOL);
        let mut lo = [0.0; 3];
        let mut hi = [0.0; 3];
        for k in 0..dim {
            lo[k] = f64::INFINITY;
            hi[k] = f64::NEG_INFINITY;
        }
        for p in positions.chunks_exact(dim) {
            for k in 0..dim {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let cell = cut.max(f64::MIN_POSITIVE);
        let mut ncell = [1usize; 3];
        for k in 0..dim {
            ncell[k] = if positions.is_empty() {
                1
            } else {
                (((hi[k] - lo[k]) / cell).floor() as usize).saturating_add(1)
            };
        }
        let mut g = CellGrid {
            dim,
            positions,
            lo,
            ncell,
            cell,
            start: Vec::new(),
            sorted: Vec::new(),
            cut2: cut * cut,
        };
        let total: usize = ncell.iter().product();
        let cells: Vec<u32> = positions
            .par_chunks_exact(dim)
            .map(|p| g.cell_index(&g.home(p)) as u32)
            .collect();
        let mut start = vec![0usize; total + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for c in 0..total {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut sorted = vec![0u32; cells.len()];
        for (i, &c) in cells.iter().enumerate() {
            sorted[fill[c as usize]] = i as u32;
            fill[c as usize] += 1;
        }
        g.start = start;
        g.sorted = sorted;
        g
    }

    fn home(&self, p: &[f64]) -> [usize; 3] {
        let mut h = [0usize; 3];
        for k in 0..self.dim {
            h[k] = (((p[k] - self.lo[k]) / self.cell).floor().max(0.0) as usize)
                .min(self.ncell[k] - 1);
        }
        h
    }

    fn cell_index(&self, c: &[usize; 3]) -> usize {
        c[0] + self.ncell[0] * (c[1] + self.ncell[1] * c[2])
    }
}

impl NeighborSearch for CellGrid<'_> {
    /// Cell order.
    fn for_each_neighbor(&self, i: usize, mut f: impl FnMut(usize, f64)) {
        let d = self.dim;
        let p = &self.positions[i * d..(i + 1) * d];
        let h = self.home(p);
        let range = |k: usize| -> (usize, usize) {
            if k < d {
                (h[k].saturating_sub(1), (h[k] + 1).min(self.ncell[k] - 1))
            } else {
                (0, 0)
            }
        };
        let (rz, ry, rx) = (range(2), range(1), range(0));
        for cz in rz.0..=rz.1 {
            for cy in ry.0..=ry.1 {
                for cx in rx.0..=rx.1 {
                    let c = self.cell_index(&[cx, cy, cz]);
                    for &j in &self.sorted[self.start[c]..self.start[c + 1]] {
                        let j = j as usize;
                        if j != i {
                            let d2 = dist2(d, self.positions, i, j);
                            if d2 <= self.cut2 {
                                f(j, d2);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The neighbour search of a full lattice in raster order (x fastest, every site
/// present): the candidates of site i are the sites at the integer offsets whose
/// length in spacings is within the horizon (plus a margin far above rounding), so no
/// cell list is built and no candidate outside the ball is visited. A candidate is
/// kept by the same test as [`CellGrid`]'s, on the stored positions, so both searches
/// give the same neighbours.
pub(crate) struct LatticeStencil<'a> {
    dim: usize,
    positions: &'a [f64],
    counts: [usize; 3],
    /// Offsets `[ox, oy, oz]` of the stencil.
    offsets: Vec<[i64; 3]>,
    cut2: f64,
}

impl<'a> LatticeStencil<'a> {
    /// `counts` sites per axis (1 for the unused axes), `spacing` between sites;
    /// `positions` holds `counts[0]·counts[1]·counts[2]` sites in raster order.
    pub(crate) fn new(
        dim: usize,
        positions: &'a [f64],
        counts: [usize; 3],
        spacing: f64,
        horizon: f64,
    ) -> Self {
        let n: usize = counts.iter().product();
        assert_eq!(positions.len(), n * dim, "positions of another lattice");
        assert!(spacing > 0.0, "lattice spacing must be positive");
        let cut = horizon * (1.0 + HORIZON_REL_TOL);
        // Offsets with (|o| spacing)² up to the cut-off and a margin of 1e-6.
        let reach = (cut / spacing).floor() as i64 + 1;
        let span = |k: usize| if k < dim { reach } else { 0 };
        let limit = (cut / spacing).powi(2) * (1.0 + 1.0e-6);
        let mut offsets = Vec::new();
        for oz in -span(2)..=span(2) {
            for oy in -span(1)..=span(1) {
                for ox in -span(0)..=span(0) {
                    let r2 = (ox * ox + oy * oy + oz * oz) as f64;
                    if r2 > 0.0 && r2 <= limit {
                        offsets.push([ox, oy, oz]);
                    }
                }
            }
        }
        LatticeStencil {
            dim,
            positions,
            counts,
            offsets,
            cut2: cut * cut,
        }
    }
}

impl NeighborSearch for LatticeStencil<'_> {
    /// Stencil order.
    fn for_each_neighbor(&self, i: usize, mut f: impl FnMut(usize, f64)) {
        let [nx, ny, nz] = self.counts.map(|c| c as i64);
        let i64_ = i as i64;
        let (ix, iy, iz) = (i64_ % nx, (i64_ / nx) % ny, i64_ / (nx * ny));
        for o in &self.offsets {
            let (jx, jy, jz) = (ix + o[0], iy + o[1], iz + o[2]);
            if jx < 0 || jx >= nx || jy < 0 || jy >= ny || jz < 0 || jz >= nz {
                continue;
            }
            let j = (jx + nx * (jy + ny * jz)) as usize;
            let d2 = dist2(self.dim, self.positions, i, j);
            if d2 <= self.cut2 {
                f(j, d2);
            }
        }
    }
}

/// For every directed bond i→j of a CSR family list, the index of its twin j→i
/// (`usize::MAX` if missing).
pub fn reverse_index_csr(offsets: &[usize], neighbor: &[u32]) -> Vec<usize> {
    let n = offsets.len().saturating_sub(1);
    (0..n)
        .into_par_iter()
        .flat_map_iter(|i| {
            (offsets[i]..offsets[i + 1]).map(move |b| {
                let j = neighbor[b] as usize;
                let fam = &neighbor[offsets[j]..offsets[j + 1]];
                match fam.binary_search(&(i as u32)) {
                    Ok(k) => offsets[j] + k,
                    Err(_) => usize::MAX,
                }
            })
        })
        .collect()
}

/// Reference O(N²) search with the same membership rule (for tests and checks).
pub fn build_bonds_brute_force(dim: usize, positions: &[f64], horizon: f64) -> Bonds {
    let n = positions.len() / dim;
    let cut = horizon * (1.0 + HORIZON_REL_TOL);
    let cut2 = cut * cut;
    let mut offsets = vec![0];
    let mut neighbor = Vec::new();
    let mut length = Vec::new();
    for i in 0..n {
        for j in 0..n {
            if j != i {
                let d2 = dist2(dim, positions, i, j);
                if d2 <= cut2 {
                    neighbor.push(j as u32);
                    length.push(d2.sqrt());
                }
            }
        }
        offsets.push(neighbor.len());
    }
    Bonds {
        offsets,
        neighbor,
        length,
    }
}

/// For every directed bond i→j, the index of its twin j→i (always exists: the membership
/// rule is symmetric).
pub fn reverse_index(bonds: &Bonds) -> Vec<usize> {
    let n = bonds.num_particles();
    (0..n)
        .into_par_iter()
        .flat_map_iter(|i| {
            bonds.range(i).map(move |b| {
                let j = bonds.neighbor[b] as usize;
                let r = bonds.range(j);
                let fam = &bonds.neighbor[r.clone()];
                match fam.binary_search(&(i as u32)) {
                    Ok(k) => r.start + k,
                    Err(_) => usize::MAX,
                }
            })
        })
        .collect()
}
