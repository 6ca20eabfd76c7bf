//! The two mapping operators of the coupling, built once at start from both
//! discretizations and applied every window:
//! - [`NodalToParticles`]: an FE nodal field (pore pressure) at each particle's
//!   reference position, by the cell's shape functions (consistent: reproduces
//!   any field the FE space holds, so linear fields exactly);
//! - [`CellsFromParticles`]: a particle field per FE cell from the particles inside
//!   the cell: their volume-weighted average for an intensive field (damage, strain:
//!   consistent, a uniform field stays uniform) or their largest value for a crack
//!   opening; a cell with no particle takes its nearest particle's value.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use mesh::{Mesh, PointLocator};
use proto::CellReduction;
use rayon::prelude::*;

/// Errors building a mapping.
#[derive(Debug, thiserror::Error)]
pub enum MappingError {
    #[error("the particle geometry has {positions} coordinates for {volumes} volumes in {dim}D")]
    Inconsistent {
        positions: usize,
        volumes: usize,
        dim: usize,
    },
    #[error("mapping in {0}D is not supported")]
    Dimension(usize),
    #[error("there are no particles to map from")]
    NoParticles,
    #[error("the nearest-particle search failed: {0}")]
    Search(String),
}

/// Sparse rows: for each target, (source index, weight) pairs.
#[derive(Debug, Clone, Default)]
struct SparseRows {
    offsets: Vec<usize>,
    sources: Vec<u32>,
    weights: Vec<f64>,
}

impl SparseRows {
    fn new() -> Self {
        Self {
            offsets: vec![0],
            ..Default::default()
        }
    }
    fn push_row(&mut self, entries: impl IntoIterator<Item = (u32, f64)>) {
        for (s, w) in entries {
            self.sources.push(s);
            self.weights.push(w);
        }
        self.offsets.push(self.sources.len());
    }
    fn rows(&self) -> usize {
        self.offsets.len() - 1
    }
    fn max_row(&self, row: usize, values: &[f64]) -> Option<f64> {
        let (a, b) = (self.offsets[row], self.offsets[row + 1]);
        self.sources[a..b]
            .iter()
            .map(|s| values[*s as usize])
            .reduce(f64::max)
    }
    fn apply_row(&self, row: usize, values: &[f64]) -> Option<f64> {
        let (a, b) = (self.offsets[row], self.offsets[row + 1]);
        if a == b {
            return None;
        }
        Some(
            self.sources[a..b]
                .iter()
                .zip(&self.weights[a..b])
                .map(|(s, w)| w * values[*s as usize])
                .sum(),
        )
    }
}

/// Points per rayon task when locating particles (each task walks its points in order).
const LOCATE_CHUNK: usize = 4096;

/// The cell and reference coordinates of every particle (`None` outside the mesh): the
/// point location both mappings of a run share, done once.
#[derive(Debug, Clone)]
pub struct Located(Vec<Option<(usize, [f64; 3])>>);

impl Located {
    /// Locates `positions` (`locator.dim()` coordinates per point), in parallel, in
    /// point order. Consecutive particles are mostly neighbours (a lattice in raster
    /// order, mesh particles in locality order), so each point is first tried in the
    /// previous point's cell ([`PointLocator::locate_near`]: the same answer as a full
    /// search). Tasks are fixed chunks, so the result does not depend on the threads.
    pub fn new(locator: &PointLocator, positions: &[f64]) -> Located {
        let dim = locator.dim();
        Located(
            positions
                .par_chunks(LOCATE_CHUNK * dim)
                .flat_map_iter(|chunk| {
                    let mut previous = None;
                    chunk.chunks_exact(dim).map(move |p| {
                        let found = locator.locate_near(p, previous);
                        previous = found.map(|(c, _)| c);
                        found
                    })
                })
                .collect(),
        )
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// True without points.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// FE nodal field → particles (shape-function interpolation).
#[derive(Debug, Clone)]
pub struct NodalToParticles {
    rows: SparseRows,
    outside_value: f64,
    outside: usize,
}

impl NodalToParticles {
    /// From the particles' locations in `mesh`. Particles outside the mesh get
    /// `outside_value`.
    pub fn build(mesh: &Mesh, located: &Located, outside_value: f64) -> Self {
        let npc = mesh.kind.nodes_per_cell();
        let mut rows = SparseRows::new();
        let mut outside = 0;
        let mut n = [0.0; mesh::MAX_NODES_PER_CELL];
        for l in &located.0 {
            match l {
                Some((c, xi)) => {
                    mesh::shape::values(mesh.kind, xi, &mut n);
                    rows.push_row(
                        mesh.cell_nodes(*c)
                            .iter()
                            .zip(&n[..npc])
                            .map(|(&v, &w)| (v, w)),
                    );
                }
                None => {
                    outside += 1;
                    rows.push_row([]);
                }
            }
        }
        Self {
            rows,
            outside_value,
            outside,
        }
    }
    pub fn targets(&self) -> usize {
        self.rows.rows()
    }
    /// Particles that lie outside the mesh.
    pub fn outside_count(&self) -> usize {
        self.outside
    }
    /// The mapped value at particle `i`.
    pub fn value(&self, nodal: &[f64], i: usize) -> f64 {
        self.rows.apply_row(i, nodal).unwrap_or(self.outside_value)
    }
    pub fn apply(&self, nodal: &[f64]) -> Vec<f64> {
        (0..self.targets()).map(|i| self.value(nodal, i)).collect()
    }
}

/// Particle field → FE cells (volume-weighted average or largest value, nearest particle
/// for empty cells).
#[derive(Debug, Clone)]
pub struct CellsFromParticles {
    rows: SparseRows,
    /// Particle volume inside each cell (0 for a cell fed by its nearest particle).
    covered_volume: Vec<f64>,
    empty_cells: usize,
}

impl CellsFromParticles {
    /// From the particles' locations in `mesh`, their positions and volumes.
    pub fn build(
        mesh: &Mesh,
        located: &Located,
        positions: &[f64],
        volumes: &[f64],
    ) -> Result<Self, MappingError> {
        let dim = mesh.dim;
        if positions.len() != volumes.len() * dim {
            return Err(MappingError::Inconsistent {
                positions: positions.len(),
                volumes: volumes.len(),
                dim,
            });
        }
        if volumes.is_empty() {
            return Err(MappingError::NoParticles);
        }
        let cells = mesh.num_cells();
        // The cell of each particle (in parallel), then the particles of each cell in
        // ascending order (a counting sort).
        if located.len() != volumes.len() {
            return Err(MappingError::Inconsistent {
                positions: located.len() * dim,
                volumes: volumes.len(),
                dim,
            });
        }
        let cell_of: Vec<u32> = located
            .0
            .iter()
            .map(|l| l.map_or(u32::MAX, |(c, _)| c as u32))
            .collect();
        let mut start = vec![0usize; cells + 1];
        for &c in &cell_of {
            if c != u32::MAX {
                start[c as usize + 1] += 1;
            }
        }
        for c in 0..cells {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut member = vec![0u32; start[cells]];
        for (i, &c) in cell_of.iter().enumerate() {
            if c != u32::MAX {
                member[fill[c as usize]] = i as u32;
                fill[c as usize] += 1;
            }
        }
        let members = |c: usize| &member[start[c]..start[c + 1]];
        let empty: Vec<usize> = (0..cells).filter(|c| members(*c).is_empty()).collect();
        let nearest = nearest_particles(
            positions,
            dim,
            &empty
                .iter()
                .map(|c| mesh.cell_centroid(*c))
                .collect::<Vec<_>>(),
        )?;
        let mut nearest_of = vec![u32::MAX; cells];
        for (c, p) in empty.iter().zip(nearest) {
            nearest_of[*c] = p;
        }
        let mut rows = SparseRows::new();
        let mut covered_volume = vec![0.0; cells];
        for c in 0..cells {
            if members(c).is_empty() {
                rows.push_row([(nearest_of[c], 1.0)]);
                continue;
            }
            let total: f64 = members(c).iter().map(|p| volumes[*p as usize]).sum();
            covered_volume[c] = total;
            rows.push_row(
                members(c)
                    .iter()
                    .map(|p| (*p, volumes[*p as usize] / total)),
            );
        }
        Ok(Self {
            rows,
            covered_volume,
            empty_cells: empty.len(),
        })
    }
    pub fn targets(&self) -> usize {
        self.rows.rows()
    }
    /// Cells that hold no particle (fed by the nearest one).
    pub fn empty_cells(&self) -> usize {
        self.empty_cells
    }
    /// Particle volume inside each cell.
    pub fn covered_volume(&self) -> &[f64] {
        &self.covered_volume
    }
    /// The volume-weighted mean of cell `c`'s particles.
    pub fn value(&self, particle_values: &[f64], c: usize) -> f64 {
        self.reduced(CellReduction::Mean, particle_values, c)
    }
    /// Cell `c`'s particles reduced by `how`.
    pub fn reduced(&self, how: CellReduction, particle_values: &[f64], c: usize) -> f64 {
        match how {
            CellReduction::Mean => self.rows.apply_row(c, particle_values),
            CellReduction::Max => self.rows.max_row(c, particle_values),
        }
        .expect("every cell has a row with at least one particle")
    }
    pub fn apply(&self, particle_values: &[f64]) -> Vec<f64> {
        (0..self.targets())
            .map(|c| self.value(particle_values, c))
            .collect()
    }
}

fn nearest_particles(
    positions: &[f64],
    dim: usize,
    queries: &[[f64; 3]],
) -> Result<Vec<u32>, MappingError> {
    if queries.is_empty() {
        return Ok(Vec::new());
    }
    fn search<const K: usize>(
        positions: &[f64],
        queries: &[[f64; 3]],
    ) -> Result<Vec<u32>, MappingError> {
        let points: Vec<[f64; K]> = positions
            .chunks_exact(K)
            .map(|c| std::array::from_fn(|k| c[k]))
            .collect();
        let tree = ImmutableKdTree::<f64, K>::new_from_slice(&points)
            .map_err(|e| MappingError::Search(format!("{e:?}")))?;
        Ok(queries
            .iter()
            .map(|q| {
                let q: [f64; K] = std::array::from_fn(|k| q[k]);
                tree.query(&q)
                    .nearest_one::<SquaredEuclidean<f64>>()
                    .execute()
                    .item
            })
            .collect())
    }
    match dim {
        2 => search::<2>(positions, queries),
        3 => search::<3>(positions, queries),
        d => Err(MappingError::Dimension(d)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mesh::{generate, CellKind};

    /// Particles at the centres of an `n x m` lattice over the rectangle.
    fn lattice(x: [f64; 2], y: [f64; 2], n: usize, m: usize) -> (Vec<f64>, Vec<f64>) {
        let (hx, hy) = ((x[1] - x[0]) / n as f64, (y[1] - y[0]) / m as f64);
        let mut pos = Vec::new();
        for j in 0..m {
            for i in 0..n {
                pos.push(x[0] + (i as f64 + 0.5) * hx);
                pos.push(y[0] + (j as f64 + 0.5) * hy);
            }
        }
        (pos, vec![hx * hy; n * m])
    }

    #[test]
    fn nodal_to_particles_reproduces_a_linear_field_exactly() {
        for kind in [CellKind::Tri3, CellKind::Quad4] {
            let mesh = generate::rectangle([0.0, 2.0], [-1.0, 0.5], 7, 5, kind).unwrap();
            let locator = PointLocator::new(&mesh);
            let (pos, _) = lattice([0.0, 2.0], [-1.0, 0.5], 23, 17);
            let map = NodalToParticles::build(&mesh, &Located::new(&locator, &pos), -99.0);
            assert_eq!(map.outside_count(), 0);
            let f = |p: &[f64]| 3.0 - 2.0 * p[0] + 5.5 * p[1];
            let nodal: Vec<f64> = (0..mesh.num_nodes()).map(|i| f(mesh.point(i))).collect();
            let mapped = map.apply(&nodal);
            for (i, p) in pos.chunks_exact(2).enumerate() {
                assert!(
                    (mapped[i] - f(p)).abs() < 1e-12,
                    "{kind:?} particle {i}: {} vs {}",
                    mapped[i],
                    f(p)
                );
            }
        }
    }

    /// Particles at the centres of an `n × m × l` lattice over the box.
    fn lattice_3d(b: [[f64; 2]; 3], n: [usize; 3]) -> (Vec<f64>, Vec<f64>) {
        let h: Vec<f64> = (0..3).map(|d| (b[d][1] - b[d][0]) / n[d] as f64).collect();
        let mut pos = Vec::new();
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    for (d, idx) in [i, j, k].into_iter().enumerate() {
                        pos.push(b[d][0] + (idx as f64 + 0.5) * h[d]);
                    }
                }
            }
        }
        (pos, vec![h[0] * h[1] * h[2]; n[0] * n[1] * n[2]])
    }

    fn boxes() -> Vec<(CellKind, Mesh)> {
        [CellKind::Tet4, CellKind::Hex8]
            .into_iter()
            .map(|kind| {
                let mesh =
                    generate::box_mesh([0.0, 1.0], [0.0, 0.6], [-0.2, 0.2], 5, 3, 2, kind).unwrap();
                (kind, mesh)
            })
            .collect()
    }

    #[test]
    fn nodal_to_particles_reproduces_a_linear_field_exactly_in_3d() {
        for (kind, mesh) in boxes() {
            let locator = PointLocator::new(&mesh);
            let (pos, _) = lattice_3d([[0.0, 1.0], [0.0, 0.6], [-0.2, 0.2]], [13, 7, 5]);
            let map = NodalToParticles::build(&mesh, &Located::new(&locator, &pos), -99.0);
            assert_eq!(map.outside_count(), 0, "{kind:?}");
            let f = |p: &[f64]| 1.0 + 2.0 * p[0] - 3.0 * p[1] + 4.0 * p[2];
            let nodal: Vec<f64> = (0..mesh.num_nodes()).map(|i| f(mesh.point(i))).collect();
            let mapped = map.apply(&nodal);
            for (i, p) in pos.chunks_exact(3).enumerate() {
                assert!((mapped[i] - f(p)).abs() < 1e-12, "{kind:?} particle {i}");
            }
        }
    }

    #[test]
    fn nodal_interpolation_converges_at_second_order_for_every_element_kind() {
        // A smooth field sampled at the nodes and interpolated to the particles: the
        // largest error falls by about 4 when the cells halve (P1 / Q1 interpolation).
        let f = |p: &[f64]| {
            (2.0 * p[0]).sin() * (1.0 + p[1] * p[1]) + p.get(2).map_or(0.0, |z| z.cos())
        };
        let error = |mesh: &Mesh, pos: &[f64]| -> f64 {
            let locator = PointLocator::new(mesh);
            let map = NodalToParticles::build(mesh, &Located::new(&locator, pos), f64::NAN);
            let nodal: Vec<f64> = (0..mesh.num_nodes()).map(|i| f(mesh.point(i))).collect();
            let mapped = map.apply(&nodal);
            pos.chunks_exact(mesh.dim)
                .zip(&mapped)
                .map(|(p, v)| (v - f(p)).abs())
                .fold(0.0, f64::max)
        };
        for kind in [CellKind::Tri3, CellKind::Quad4] {
            let (pos, _) = lattice([0.0, 1.0], [0.0, 1.0], 37, 37);
            let e: Vec<f64> = [4, 8]
                .iter()
                .map(|&n| {
                    error(
                        &generate::rectangle([0.0, 1.0], [0.0, 1.0], n, n, kind).unwrap(),
                        &pos,
                    )
                })
                .collect();
            let rate = (e[0] / e[1]).log2();
            assert!((1.7..2.4).contains(&rate), "{kind:?}: {e:?}, rate {rate}");
        }
        for kind in [CellKind::Tet4, CellKind::Hex8] {
            let (pos, _) = lattice_3d([[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]], [17, 17, 17]);
            let e: Vec<f64> = [3, 6]
                .iter()
                .map(|&n| {
                    let mesh =
                        generate::box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], n, n, n, kind)
                            .unwrap();
                    error(&mesh, &pos)
                })
                .collect();
            let rate = (e[0] / e[1]).log2();
            assert!((1.6..2.5).contains(&rate), "{kind:?}: {e:?}, rate {rate}");
        }
    }

    #[test]
    fn particles_to_cells_conserves_the_integral_in_3d() {
        for (kind, mesh) in boxes() {
            // 4 × 4 × 4 particles per hexahedron.
            let (pos, vol) = lattice_3d([[0.0, 1.0], [0.0, 0.6], [-0.2, 0.2]], [20, 12, 8]);
            let map = check_conservation(&mesh, &pos, &vol, |p| (7.0 * p[0]).sin() + p[1] * p[2]);
            let covered: f64 = map.covered_volume().iter().sum();
            assert!((covered - mesh.total_volume()).abs() < 1e-12, "{kind:?}");
        }
    }

    /// Builds the particles → cells map of `mesh` and checks that it keeps a constant and
    /// conserves the integral of `f`: Σ f_p V_p over the particles equals Σ f_c V_c over the
    /// cells, V_c the particle volume in each cell. Returns the map.
    fn check_conservation(
        mesh: &Mesh,
        pos: &[f64],
        vol: &[f64],
        f: impl Fn(&[f64]) -> f64,
    ) -> CellsFromParticles {
        let kind = mesh.kind;
        let locator = PointLocator::new(mesh);
        let map = CellsFromParticles::build(mesh, &Located::new(&locator, pos), pos, vol).unwrap();
        assert_eq!(map.targets(), mesh.num_cells());
        let constant = map.apply(&vec![0.37; vol.len()]);
        assert!(
            constant.iter().all(|v| (v - 0.37).abs() < 1e-15),
            "{kind:?}"
        );
        let field: Vec<f64> = pos.chunks_exact(mesh.dim).map(f).collect();
        let cells = map.apply(&field);
        let particle_integral: f64 = field.iter().zip(vol).map(|(f, v)| f * v).sum();
        let cell_integral: f64 = cells
            .iter()
            .zip(map.covered_volume())
            .map(|(f, v)| f * v)
            .sum();
        assert!(
            (particle_integral - cell_integral).abs() < 1e-14,
            "{kind:?}"
        );
        map
    }

    #[test]
    fn particles_outside_the_mesh_take_the_outside_value() {
        let mesh = generate::rectangle([0.0, 1.0], [0.0, 1.0], 2, 2, CellKind::Quad4).unwrap();
        let locator = PointLocator::new(&mesh);
        let map =
            NodalToParticles::build(&mesh, &Located::new(&locator, &[0.5, 0.5, 2.0, 0.5]), 7.0);
        assert_eq!(map.outside_count(), 1);
        let v = map.apply(&vec![1.0; mesh.num_nodes()]);
        assert!((v[0] - 1.0).abs() < 1e-14);
        assert_eq!(v[1], 7.0);
    }

    #[test]
    fn particles_to_cells_keeps_constants_and_conserves_the_integral() {
        for kind in [CellKind::Tri3, CellKind::Quad4] {
            // 4x4 particles per quad: particles nest in the cells of a 5x3 mesh.
            let mesh = generate::rectangle([0.0, 1.0], [0.0, 0.6], 5, 3, kind).unwrap();
            let (pos, vol) = lattice([0.0, 1.0], [0.0, 0.6], 20, 12);
            let f = |p: &[f64]| (7.0 * p[0]).sin() + p[1] * p[1];
            let map = check_conservation(&mesh, &pos, &vol, f);
            if kind == CellKind::Quad4 {
                // Particles tile each quad, so the covered volume is the cell volume and
                // the FE integral of the cell field is the particles' integral.
                for c in 0..mesh.num_cells() {
                    assert!((map.covered_volume()[c] - mesh.cell_volume(c)).abs() < 1e-14);
                }
                let field: Vec<f64> = pos.chunks_exact(2).map(f).collect();
                let cells = map.apply(&field);
                let particle_integral: f64 = field.iter().zip(&vol).map(|(f, v)| f * v).sum();
                let fe_integral: f64 = (0..mesh.num_cells())
                    .map(|c| cells[c] * mesh.cell_volume(c))
                    .sum();
                assert!((particle_integral - fe_integral).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn an_empty_cell_takes_its_nearest_particle() {
        let mesh = generate::rectangle([0.0, 3.0], [0.0, 1.0], 3, 1, CellKind::Quad4).unwrap();
        let locator = PointLocator::new(&mesh);
        // particles only in the first and last cell
        let pos = [0.5, 0.5, 2.5, 0.5, 2.9, 0.5];
        let map =
            CellsFromParticles::build(&mesh, &Located::new(&locator, &pos), &pos, &[1.0, 1.0, 1.0])
                .unwrap();
        let max: Vec<f64> = (0..map.targets())
            .map(|c| map.reduced(CellReduction::Max, &[1.0, 5.0, 3.0], c))
            .collect();
        let mean = map.apply(&[1.0, 5.0, 3.0]);
        for (c, (mx, mn)) in max.iter().zip(&mean).enumerate() {
            assert!(mx >= mn, "cell {c}: the largest value is at least the mean");
        }
        assert_eq!(map.empty_cells(), 1);
        let v = map.apply(&[10.0, 20.0, 30.0]);
        assert_eq!(v[0], 10.0);
        assert_eq!(v[2], 25.0);
        assert!(v[1] == 10.0 || v[1] == 20.0, "middle cell got {}", v[1]);
    }
}
