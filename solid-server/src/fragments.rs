//! Fragments (connected components over intact bonds) and crack length from a point.
//!
//! Bonds come as a [`FamilyGraph`]: the model's [`BondList`] or a CSR list ([`Csr`]),
//! directed (each bond stored once in each end's family). Two particles are joined when
//! *any* of the directed bonds between them is intact.
//! Union-find with path compression and union by smaller root index; all output is
//! deterministic and independent of thread count (the pass is serial).

// Index loops mirror the formulas here; `!(a > b)` is the NaN-safe check.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

use crate::bond_list::BondList;

/// Directed bonds of a particle set as the fragment and crack searches see them.
pub trait FamilyGraph {
    /// Number of particles.
    fn num_particles(&self) -> usize;
    /// Calls `f(j, intact)` for every directed bond i → j.
    fn visit(&self, i: usize, f: &mut dyn FnMut(usize, bool));
}

impl FamilyGraph for BondList {
    fn num_particles(&self) -> usize {
        BondList::num_particles(self)
    }
    fn visit(&self, i: usize, f: &mut dyn FnMut(usize, bool)) {
        self.for_each(i, |b| f(b.j, b.intact));
    }
}

/// A CSR family list (`offsets`, `neighbor`, as in `neighbors::Bonds`) with an intact test
/// per directed bond index.
pub struct Csr<'a, F> {
    /// Bonds of i are `offsets[i]..offsets[i + 1]`.
    pub offsets: &'a [usize],
    /// Neighbour of each bond.
    pub neighbor: &'a [u32],
    /// Intact test of bond b.
    pub intact: F,
}

impl<F: Fn(usize) -> bool> FamilyGraph for Csr<'_, F> {
    fn num_particles(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    fn visit(&self, i: usize, f: &mut dyn FnMut(usize, bool)) {
        for b in self.offsets[i]..self.offsets[i + 1] {
            f(self.neighbor[b] as usize, (self.intact)(b));
        }
    }
}

/// A [`FamilyGraph`] restricted to the particles `keep` marks: a bond counts as intact
/// only between two kept particles, so the others are isolated.
pub struct Masked<'a, G: ?Sized> {
    /// The whole graph.
    pub graph: &'a G,
    /// One flag per particle.
    pub keep: &'a [bool],
}

impl<G: FamilyGraph + ?Sized> FamilyGraph for Masked<'_, G> {
    fn num_particles(&self) -> usize {
        self.graph.num_particles()
    }
    fn visit(&self, i: usize, f: &mut dyn FnMut(usize, bool)) {
        let keep_i = self.keep[i];
        self.graph
            .visit(i, &mut |j, intact| f(j, intact && keep_i && self.keep[j]));
    }
}

/// One connected body.
#[derive(Debug, Clone, PartialEq)]
pub struct Fragment {
    /// Number of particles.
    pub particles: usize,
    /// Σ m_i, kg (or per-unit-thickness in 2D, whatever `mass` holds).
    pub mass: f64,
    /// ½ Σ m_i |v_i|² (lab frame), J.
    pub kinetic_energy: f64,
    /// Σ m_i x_i / Σ m_i; components beyond `dim` are 0.
    pub center_of_mass: [f64; 3],
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    let mut root = i;
    while parent[root as usize] != root {
        root = parent[root as usize];
    }
    while parent[i as usize] != root {
        let next = parent[i as usize];
        parent[i as usize] = root;
        i = next;
    }
    root
}

/// Root-per-particle, then label/ordering: returns (label per particle, roots in order).
fn components(graph: &(impl FamilyGraph + ?Sized), mass: &[f64]) -> (Vec<u32>, usize) {
    let n = graph.num_particles();
    assert!(n <= u32::MAX as usize, "particle count must fit in u32");
    assert_eq!(mass.len(), n, "one mass per particle");
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for i in 0..n {
        graph.visit(i, &mut |j, intact| {
            if !intact {
                return;
            }
            let ri = find(&mut parent, i as u32);
            let rj = find(&mut parent, j as u32);
            if ri != rj {
                let (lo, hi) = if ri < rj { (ri, rj) } else { (rj, ri) };
                parent[hi as usize] = lo;
            }
        });
    }
    // With union by smaller index every root is its component's lowest particle index.
    let mut comp_of_root = vec![u32::MAX; n];
    let mut comp_mass: Vec<f64> = Vec::new();
    let mut comp_first: Vec<usize> = Vec::new();
    let mut raw = vec![0u32; n];
    for i in 0..n {
        let r = find(&mut parent, i as u32) as usize;
        if comp_of_root[r] == u32::MAX {
            comp_of_root[r] = comp_mass.len() as u32;
            comp_mass.push(0.0);
            comp_first.push(i);
        }
        let c = comp_of_root[r];
        comp_mass[c as usize] += mass[i];
        raw[i] = c;
    }
    let nc = comp_mass.len();
    let mut order: Vec<usize> = (0..nc).collect();
    order.sort_by(|&a, &b| {
        comp_mass[b]
            .total_cmp(&comp_mass[a])
            .then(comp_first[a].cmp(&comp_first[b]))
    });
    let mut rank = vec![0u32; nc];
    for (r, &c) in order.iter().enumerate() {
        rank[c] = r as u32;
    }
    (raw.iter().map(|&c| rank[c as usize]).collect(), nc)
}

/// Fragment label of every particle: an index into the output of [`fragments`] for the
/// same inputs (fragments sorted by descending mass, ties by lowest particle index).
pub fn fragment_labels(graph: &(impl FamilyGraph + ?Sized), mass: &[f64]) -> Vec<u32> {
    components(graph, mass).0
}

/// Connected components over intact bonds with their particle count, mass, kinetic energy
/// ½ Σ m |v|² and centre of mass; `velocity` and `positions` hold `dim` (1..=3) values per
/// particle. Sorted by descending mass, ties by lowest particle index. Isolated particles
/// are one-particle fragments (filter them with [`significant`]).
pub fn fragments(
    graph: &(impl FamilyGraph + ?Sized),
    mass: &[f64],
    velocity: &[f64],
    dim: usize,
    positions: &[f64],
) -> Vec<Fragment> {
    let n = graph.num_particles();
    assert!((1..=3).contains(&dim), "dim must be 1, 2 or 3");
    assert_eq!(velocity.len(), n * dim, "velocity: dim values per particle");
    assert_eq!(
        positions.len(),
        n * dim,
        "positions: dim values per particle"
    );
    let (labels, nc) = components(graph, mass);
    let mut out = vec![
        Fragment {
            particles: 0,
            mass: 0.0,
            kinetic_energy: 0.0,
            center_of_mass: [0.0; 3],
        };
        nc
    ];
    for i in 0..n {
        let f = &mut out[labels[i] as usize];
        let m = mass[i];
        f.particles += 1;
        f.mass += m;
        let mut v2 = 0.0;
        for k in 0..dim {
            let v = velocity[i * dim + k];
            v2 += v * v;
            f.center_of_mass[k] += m * positions[i * dim + k];
        }
        f.kinetic_energy += 0.5 * m * v2;
    }
    for f in &mut out {
        if f.mass != 0.0 {
            for c in &mut f.center_of_mass[..dim] {
                *c /= f.mass;
            }
        }
    }
    out
}

/// The fragments with at least `min_particles` particles, order kept.
pub fn significant(fragments: &[Fragment], min_particles: usize) -> Vec<Fragment> {
    fragments
        .iter()
        .filter(|f| f.particles >= min_particles)
        .cloned()
        .collect()
}

/// Crack length measured from the point `from` (`dim` values).
///
/// Definition: let D be the damaged particles (`damage ≥ threshold`). Take the damaged
/// particle nearest to `from` (ties: lowest index) and the cluster of D connected to it
/// through the family graph (any bond, intact or broken, between two damaged particles).
/// The crack length is the largest distance from `from` to a particle of that cluster
/// (reference positions advised). Returns 0 if no particle is damaged. For a crack grown
/// from a notch tip at `from` this is the tip-to-front distance, resolved to one spacing;
/// if `from` lies away from the damage, the gap is included.
pub fn crack_length(
    from: &[f64],
    threshold: f64,
    damage: &[f64],
    positions: &[f64],
    dim: usize,
    graph: &(impl FamilyGraph + ?Sized),
) -> f64 {
    let n = damage.len();
    assert_eq!(graph.num_particles(), n, "one damage value per particle");
    assert!(dim > 0 && from.len() == dim, "from must have dim values");
    assert_eq!(
        positions.len(),
        n * dim,
        "positions: dim values per particle"
    );
    let d2 = |i: usize| -> f64 {
        let mut s = 0.0;
        for k in 0..dim {
            let d = positions[i * dim + k] - from[k];
            s += d * d;
        }
        s
    };
    let damaged = |i: usize| damage[i] >= threshold;
    let mut seed = None;
    let mut best = f64::INFINITY;
    for i in 0..n {
        if damaged(i) {
            let r = d2(i);
            if r < best {
                best = r;
                seed = Some(i);
            }
        }
    }
    let Some(seed) = seed else { return 0.0 };
    let mut seen = vec![false; n];
    let mut far = 0.0f64;
    damaged_cluster(graph, seed, &damaged, &mut seen, |i| far = far.max(d2(i)));
    far.sqrt()
}

/// Visits (`each`) the damaged particles connected to `seed` through the family graph
/// (any bond, intact or broken, between two damaged particles) that are not yet `seen`,
/// marking them seen. `seed` must be damaged and not seen.
fn damaged_cluster(
    graph: &(impl FamilyGraph + ?Sized),
    seed: usize,
    damaged: &dyn Fn(usize) -> bool,
    seen: &mut [bool],
    mut each: impl FnMut(usize),
) {
    seen[seed] = true;
    let mut stack = vec![seed];
    while let Some(i) = stack.pop() {
        each(i);
        graph.visit(i, &mut |j, _| {
            if !seen[j] && damaged(j) {
                seen[j] = true;
                stack.push(j);
            }
        });
    }
}

/// Number of cracks: clusters of the damaged particles (`damage ≥ threshold`) connected
/// through the family graph (any bond, intact or broken, between two damaged
/// particles, as in [`crack_length`]), counting those of at least `min_particles`.
/// A pre-notch's damaged particles are one such cluster.
pub fn crack_count(
    threshold: f64,
    damage: &[f64],
    graph: &(impl FamilyGraph + ?Sized),
    min_particles: usize,
) -> usize {
    let n = damage.len();
    assert_eq!(graph.num_particles(), n, "one damage value per particle");
    let damaged = |i: usize| damage[i] >= threshold;
    let mut seen = vec![false; n];
    let mut count = 0;
    for start in 0..n {
        if seen[start] || !damaged(start) {
            continue;
        }
        let mut size = 0;
        damaged_cluster(graph, start, &damaged, &mut seen, |_| size += 1);
        count += usize::from(size >= min_particles);
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force families of a lattice with `nx` sites per axis and spacing h.
    fn lattice(dim: usize, nx: usize, horizon_in_h: f64) -> (Vec<f64>, Vec<usize>, Vec<u32>) {
        let h = 1.0 / nx as f64;
        let total = nx.pow(dim as u32);
        let mut pos = Vec::with_capacity(total * dim);
        for idx in 0..total {
            let mut r = idx;
            for _ in 0..dim {
                pos.push(((r % nx) as f64 + 0.5) * h);
                r /= nx;
            }
        }
        let cut = horizon_in_h * h * (1.0 + 1e-10);
        let mut offsets = vec![0];
        let mut neighbor = Vec::new();
        for i in 0..total {
            for j in 0..total {
                if i == j {
                    continue;
                }
                let d: f64 = (0..dim)
                    .map(|k| (pos[i * dim + k] - pos[j * dim + k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                if d <= cut {
                    neighbor.push(j as u32);
                }
            }
            offsets.push(neighbor.len());
        }
        (pos, offsets, neighbor)
    }

    fn cut_test(dim: usize, nx: usize) {
        let (pos, offsets, neighbor) = lattice(dim, nx, 3.0);
        let n = pos.len() / dim;
        let h = 1.0 / nx as f64;
        let m = h.powi(dim as i32) * 2500.0;
        let mass = vec![m; n];
        let vel: Vec<f64> = (0..n * dim).map(|k| ((k * 7) % 5) as f64 - 2.0).collect();
        let x = |i: usize| pos[i * dim];
        let cut = 0.3;
        let intact = |i: usize, b: usize| (x(i) < cut) == (x(neighbor[b] as usize) < cut);
        // Map bond -> owner via offsets.
        let mut owner = vec![0usize; neighbor.len()];
        for i in 0..n {
            for o in &mut owner[offsets[i]..offsets[i + 1]] {
                *o = i;
            }
        }
        let cut_graph = Csr {
            offsets: &offsets,
            neighbor: &neighbor,
            intact: |b| intact(owner[b], b),
        };
        let fr = fragments(&cut_graph, &mass, &vel, dim, &pos);
        assert_eq!(fr.len(), 2);
        let total = m * n as f64;
        assert!((fr[0].mass - 0.7 * total).abs() < 1e-12 * total);
        assert!((fr[1].mass - 0.3 * total).abs() < 1e-12 * total);
        let labels = fragment_labels(&cut_graph, &mass);
        let mut ke = [0.0; 2];
        for i in 0..n {
            let side = if x(i) < cut { 1 } else { 0 };
            assert_eq!(labels[i], side);
            let v2: f64 = (0..dim).map(|k| vel[i * dim + k].powi(2)).sum();
            ke[side as usize] += 0.5 * m * v2;
        }
        for s in 0..2 {
            assert!((fr[s].kinetic_energy - ke[s]).abs() < 1e-12 * ke[s]);
        }
        assert!((fr[1].center_of_mass[0] - 0.15).abs() < 1e-12);
        assert!((fr[0].center_of_mass[0] - 0.65).abs() < 1e-12);
        // Uncut body: one fragment.
        let all = |intact: bool| Csr {
            offsets: &offsets,
            neighbor: &neighbor,
            intact: move |_| intact,
        };
        let one = fragments(&all(true), &mass, &vel, dim, &pos);
        assert_eq!(one.len(), 1);
        assert_eq!(one[0].particles, n);
        // All bonds broken: n single-particle fragments; significant() filters them.
        let dust = fragments(&all(false), &mass, &vel, dim, &pos);
        assert_eq!(dust.len(), n);
        assert!(significant(&dust, 2).is_empty());
        assert_eq!(significant(&fr, 2).len(), 2);
    }

    #[test]
    fn plane_cut_2d() {
        cut_test(2, 20);
    }

    #[test]
    fn plane_cut_3d() {
        cut_test(3, 10);
    }

    #[test]
    fn crack_length_of_damaged_line() {
        let nx = 40;
        let (pos, offsets, neighbor) = lattice(2, nx, 3.0);
        let n = pos.len() / 2;
        let h = 1.0 / nx as f64;
        // Damaged row y = 20.5 h, x ∈ [0.5 h, 25.5 h]; another far damaged blob elsewhere.
        let mut damage = vec![0.0; n];
        for i in 0..n {
            let (x, y) = (pos[2 * i], pos[2 * i + 1]);
            if (y - 20.5 * h).abs() < 1e-9 && x < 26.0 * h {
                damage[i] = 0.5;
            }
            if (y - 5.5 * h).abs() < 1e-9 && x > 30.0 * h {
                damage[i] = 0.9;
            }
        }
        let from = [0.0, 20.5 * h];
        let graph = Csr {
            offsets: &offsets,
            neighbor: &neighbor,
            intact: |_| true,
        };
        let len = crack_length(&from, 0.3, &damage, &pos, 2, &graph);
        let exact = 26.0 * h;
        assert!((len - exact).abs() <= h, "crack length {len} vs {exact}");
        assert_eq!(crack_length(&from, 0.95, &damage, &pos, 2, &graph), 0.0);
    }

    /// Two damaged rows far apart are two cracks; a lone damaged particle and a pair
    /// are none; rows joined by a damaged column are one; below the threshold, none.
    #[test]
    fn crack_count_counts_separate_damaged_clusters() {
        let nx = 40;
        let (pos, offsets, neighbor) = lattice(2, nx, 3.0);
        let n = pos.len() / 2;
        let h = 1.0 / nx as f64;
        let at = |x: f64, y: f64| {
            (0..n)
                .find(|&i| (pos[2 * i] - x).abs() < 1e-9 && (pos[2 * i + 1] - y).abs() < 1e-9)
                .unwrap()
        };
        let graph = Csr {
            offsets: &offsets,
            neighbor: &neighbor,
            intact: |_| true,
        };
        let mut damage = vec![0.0; n];
        for k in 0..10 {
            damage[at((k as f64 + 5.5) * h, 10.5 * h)] = 0.6;
            damage[at((k as f64 + 5.5) * h, 30.5 * h)] = 0.6;
        }
        damage[at(35.5 * h, 20.5 * h)] = 0.9;
        damage[at(30.5 * h, 2.5 * h)] = 0.9;
        damage[at(31.5 * h, 2.5 * h)] = 0.9;
        assert_eq!(crack_count(0.5, &damage, &graph, 3), 2);
        assert_eq!(crack_count(0.5, &damage, &graph, 1), 4);
        assert_eq!(crack_count(0.7, &damage, &graph, 3), 0);
        for k in 11..30 {
            damage[at(5.5 * h, (k as f64 + 0.5) * h)] = 0.6;
        }
        assert_eq!(crack_count(0.5, &damage, &graph, 3), 1);
    }
}
