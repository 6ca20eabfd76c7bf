//! Irreversible bond breaking (critical stretch), pre-notches, per-particle damage.
//!
//! Both directed copies of a bond see the bitwise-identical stretch (the kinematics are
//! exactly antisymmetric, see [`crate::lps`]), and both are checked in the same pass, so a
//! bond always breaks in both families in the same step. The check runs after the force
//! pass with the stretch of that step, as LAMMPS peri/lps does: a bond that breaks still
//! carried force in the step that broke it. The model runs the check fused into the force
//! pass ([`crate::lps::force_density_and_break`]); [`break_bonds`] is the stand-alone kernel.

use crate::lps::{dispatch, kinematics, Reference, MIN_PARTICLES_PER_TASK};
use crate::neighbors::Bonds;
use rayon::prelude::*;

/// Runs `f(i, node_i, bonds_of_i)` for every particle in `lo..hi` in parallel, handing each
/// particle its own `stride` values of `node` (which covers particles `lo..`) and the mutable
/// slice of its own per-bond data (`data` covers bonds `offsets[lo]..`), and sums the
/// returned counts. Allocation-free; the result does not depend on the thread count.
pub(crate) fn par_for_each_family<T, F>(
    offsets: &[usize],
    lo: usize,
    hi: usize,
    node: &mut [f64],
    stride: usize,
    data: &mut [T],
    f: &F,
) -> u64
where
    T: Send,
    F: Fn(usize, &mut [f64], &mut [T]) -> u64 + Sync,
{
    if hi - lo <= MIN_PARTICLES_PER_TASK {
        let base = offsets[lo];
        (lo..hi)
            .map(|i| {
                let k = (i - lo) * stride;
                f(
                    i,
                    &mut node[k..k + stride],
                    &mut data[offsets[i] - base..offsets[i + 1] - base],
                )
            })
            .sum()
    } else {
        let mid = lo + (hi - lo) / 2;
        let (left, right) = data.split_at_mut(offsets[mid] - offsets[lo]);
        let (nl, nr) = node.split_at_mut((mid - lo) * stride);
        let (a, b) = rayon::join(
            || par_for_each_family(offsets, lo, mid, nl, stride, left, f),
            || par_for_each_family(offsets, mid, hi, nr, stride, right, f),
        );
        a + b
    }
}

/// Breaks every intact bond whose stretch (|Y| − |ξ|)/|ξ| exceeds `critical_stretch`.
/// Returns the number of directed bonds newly broken (twice the number of bonds).
pub fn break_bonds(r: &Reference, u: &[f64], intact: &mut [bool], critical_stretch: f64) -> u64 {
    if critical_stretch.is_infinite() {
        return 0;
    }
    dispatch!(r.dim, break_bonds_d(r, u, intact, critical_stretch))
}

fn break_bonds_d<const D: usize>(r: &Reference, u: &[f64], intact: &mut [bool], sc: f64) -> u64 {
    let (bonds, x) = (r.bonds, r.positions);
    break_where(bonds, intact, &|i, b| {
        let j = bonds.neighbor[b] as usize;
        let r0 = bonds.length[b];
        let (_, _, e) = kinematics::<D>(x, u, i, j, r0);
        // A NaN stretch also breaks (the model reports non-finite states first).
        let stretch = e / r0;
        stretch > sc || stretch.is_nan()
    })
}

/// Breaks every intact directed bond b (of particle i) with `cut(i, b)`, in parallel over
/// families; returns the number newly broken.
fn break_where<F>(bonds: &Bonds, intact: &mut [bool], cut: &F) -> u64
where
    F: Fn(usize, usize) -> bool + Sync,
{
    let n = bonds.num_particles();
    if n == 0 {
        return 0;
    }
    par_for_each_family(
        &bonds.offsets,
        0,
        n,
        &mut [],
        0,
        intact,
        &|i, _, fam: &mut [bool]| {
            let start = bonds.offsets[i];
            let mut broke = 0;
            for (k, ok) in fam.iter_mut().enumerate() {
                if *ok && cut(i, start + k) {
                    *ok = false;
                    broke += 1;
                }
            }
            broke
        },
    )
}

/// Per-particle damage φ_i = 1 − Σ_intact w / Σ_all w (w = ω V_j); 0 for an empty family.
pub fn damage(bonds: &Bonds, weight: &[f64], intact: &[bool], damage_out: &mut [f64]) {
    damage_out
        .par_iter_mut()
        .with_min_len(MIN_PARTICLES_PER_TASK)
        .enumerate()
        .for_each(|(i, d)| {
            let (mut all, mut ok) = (0.0, 0.0);
            for b in bonds.range(i) {
                all += weight[b];
                if intact[b] {
                    ok += weight[b];
                }
            }
            *d = if all > 0.0 { 1.0 - ok / all } else { 0.0 };
        });
}

/// Number of broken directed bonds.
pub fn count_broken(intact: &[bool]) -> u64 {
    intact.par_iter().filter(|ok| !**ok).count() as u64
}

/// 2D orientation of c relative to the line a→b (twice the signed triangle area).
fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn within(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> bool {
    c[0] >= a[0].min(b[0])
        && c[0] <= a[0].max(b[0])
        && c[1] >= a[1].min(b[1])
        && c[1] <= a[1].max(b[1])
}

/// True when the closed segments p–q and a–b share a point (touching and collinear
/// overlap count).
pub fn segments_intersect(p: [f64; 2], q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> bool {
    let d1 = orient(a, b, p);
    let d2 = orient(a, b, q);
    let d3 = orient(p, q, a);
    let d4 = orient(p, q, b);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && within(a, b, p))
        || (d2 == 0.0 && within(a, b, q))
        || (d3 == 0.0 && within(p, q, a))
        || (d4 == 0.0 && within(p, q, b))
}

/// Breaks (2D) every bond whose reference segment X_i–X_j meets the closed notch segment
/// `from`–`to`. Both copies test the same canonically ordered segment (lower index first),
/// so they always agree. Returns the number of directed bonds newly broken.
pub fn apply_notch(
    positions: &[f64],
    bonds: &Bonds,
    from: [f64; 2],
    to: [f64; 2],
    intact: &mut [bool],
) -> u64 {
    let pt = |i: usize| [positions[2 * i], positions[2 * i + 1]];
    break_where(bonds, intact, &|i, b| {
        let j = bonds.neighbor[b] as usize;
        let (lo, hi) = if i < j { (i, j) } else { (j, i) };
        segments_intersect(pt(lo), pt(hi), from, to)
    })
}

/// [`apply_notch`] on the compact [`crate::bond_list::BondList`] (setup only; 2D).
/// `horizon`: no bond is longer, so only the particles within it of the notch's box are
/// looked at.
pub fn apply_notch_list(
    positions: &[f64],
    bonds: &mut crate::bond_list::BondList,
    from: [f64; 2],
    to: [f64; 2],
    horizon: f64,
) -> u64 {
    let cut = bonds_crossing(positions, bonds, from, to, horizon);
    for &id in &cut {
        bonds.break_bond(id);
    }
    cut.len() as u64
}

/// The ids of the intact bonds (both directions) whose reference segment meets the
/// closed segment `from`–`to` (2D). `horizon`: no bond is longer, so only the particles
/// within it of the segment's box are looked at.
pub fn bonds_crossing(
    positions: &[f64],
    bonds: &crate::bond_list::BondList,
    from: [f64; 2],
    to: [f64; 2],
    horizon: f64,
) -> Vec<usize> {
    let pt = |i: usize| [positions[2 * i], positions[2 * i + 1]];
    // The margin covers the family tolerance of the bond search many times over.
    let reach = horizon * (1.0 + 1e-6);
    let near = |p: [f64; 2]| {
        p[0] >= from[0].min(to[0]) - reach
            && p[0] <= from[0].max(to[0]) + reach
            && p[1] >= from[1].min(to[1]) - reach
            && p[1] <= from[1].max(to[1]) + reach
    };
    // A bond whose box misses the notch's box does not cross it (the cheap test first).
    let (lo_x, hi_x) = (from[0].min(to[0]), from[0].max(to[0]));
    let (lo_y, hi_y) = (from[1].min(to[1]), from[1].max(to[1]));
    let boxes_meet = |a: [f64; 2], b: [f64; 2]| {
        a[0].max(b[0]) >= lo_x
            && a[0].min(b[0]) <= hi_x
            && a[1].max(b[1]) >= lo_y
            && a[1].min(b[1]) <= hi_y
    };
    let store = bonds;
    let cut: Vec<usize> = (0..store.num_particles())
        .into_par_iter()
        .with_min_len(1024)
        .flat_map_iter(|i| {
            let mut ids = Vec::new();
            if !near(pt(i)) {
                return ids;
            }
            store.for_each(i, |b| {
                let (lo, hi) = if i < b.j { (i, b.j) } else { (b.j, i) };
                let (p, q) = (pt(lo), pt(hi));
                if b.intact && boxes_meet(p, q) && segments_intersect(p, q, from, to) {
                    ids.push(b.id);
                }
            });
            ids
        })
        .collect();
    cut
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Influence;
    use crate::lps::{bond_weights, Reference};
    use crate::neighbors::{build_bonds, reverse_index};

    #[test]
    fn segment_intersection_cases() {
        let (a, b) = ([0.0, 0.0], [0.0, 1.0]);
        assert!(segments_intersect([-1.0, 0.5], [1.0, 0.5], a, b));
        assert!(!segments_intersect([-1.0, 1.5], [1.0, 1.5], a, b));
        assert!(segments_intersect([-1.0, 0.0], [1.0, 2.0], a, b)); // through the end point... at y = 1
        assert!(segments_intersect([-1.0, 1.0], [0.0, 1.0], a, b)); // touching the end
        assert!(!segments_intersect([0.5, 0.0], [1.0, 0.0], a, b));
        assert!(segments_intersect([0.0, 0.5], [0.0, 2.0], a, b)); // collinear overlap
        assert!(!segments_intersect([0.0, 1.5], [0.0, 2.0], a, b)); // collinear, apart
    }

    #[test]
    fn notch_breaks_symmetric_pairs() {
        let h = 1.0;
        let mut x = Vec::new();
        for iy in 0..8 {
            for ix in 0..8 {
                x.push((ix as f64 + 0.5) * h);
                x.push((iy as f64 + 0.5) * h);
            }
        }
        let bonds = build_bonds(2, &x, 3.015);
        let mut intact = vec![true; bonds.num_directed()];
        let broke = apply_notch(&x, &bonds, [4.0, 0.0], [4.0, 2.0], &mut intact);
        assert!(broke > 0 && broke.is_multiple_of(2));
        let rev = reverse_index(&bonds);
        for (b, &r) in rev.iter().enumerate() {
            assert_eq!(intact[b], intact[r]);
        }
        // A bond far above the notch is intact; a bond straddling it low down is broken.
        let find = |i: usize, j: usize| bonds.range(i).find(|&b| bonds.neighbor[b] as usize == j);
        let (i, j) = (3, 4); // (3.5, 0.5) – (4.5, 0.5)
        assert!(!intact[find(i, j).expect("bond")]);
        let (i, j) = (7 * 8 + 3, 7 * 8 + 4);
        assert!(intact[find(i, j).expect("bond")]);
        let vol = vec![1.0; 64];
        let w = bond_weights(&bonds, &vol, Influence::One, 3.015);
        let mut d = vec![0.0; 64];
        damage(&bonds, &w, &intact, &mut d);
        assert!(d[3] > 0.0 && d[7 * 8 + 3] == 0.0);
        assert_eq!(count_broken(&intact), broke);
    }

    /// The bond store's notch breaks the bonds the reference one does (notches inside,
    /// at the edge, oblique), so the particle prefilter misses none.
    #[test]
    fn notch_on_the_bond_store_breaks_the_reference_bonds() {
        let h = 1.0e-3;
        let mut x = Vec::new();
        for iy in 0..30 {
            for ix in 0..40 {
                x.push((ix as f64 + 0.5) * h);
                x.push((iy as f64 + 0.5) * h);
            }
        }
        let delta = 3.015 * h;
        for (from, to) in [
            ([20.0e-3, 0.0], [20.0e-3, 6.0e-3]),
            ([5.2e-3, 10.1e-3], [13.7e-3, 17.3e-3]),
            ([-1.0e-3, 15.0e-3], [0.6e-3, 15.0e-3]),
        ] {
            let reference = build_bonds(2, &x, delta);
            let mut intact = vec![true; reference.num_directed()];
            let broke = apply_notch(&x, &reference, from, to, &mut intact);
            let mut store = crate::bond_list::build_bond_list(2, &x, delta, &|_, _| true);
            let broke_store = apply_notch_list(&x, &mut store, from, to, delta);
            assert!(broke > 0);
            assert_eq!(broke_store, broke);
            for i in 0..x.len() / 2 {
                let mut cut: Vec<usize> = store
                    .family(i)
                    .iter()
                    .filter(|b| !b.intact)
                    .map(|b| b.j)
                    .collect();
                cut.sort_unstable();
                let expected: Vec<usize> = reference
                    .range(i)
                    .filter(|&b| !intact[b])
                    .map(|b| reference.neighbor[b] as usize)
                    .collect();
                assert_eq!(cut, expected, "particle {i}");
            }
        }
    }

    #[test]
    fn stretched_bond_breaks_and_stays_broken() {
        // Two particles 1 mm apart, one bond; stretch it past s_c, then bring it back.
        let x = vec![0.0, 0.0, 1.0e-3, 0.0];
        let bonds = build_bonds(2, &x, 1.5e-3);
        assert_eq!(bonds.num_directed(), 2);
        let w = bond_weights(&bonds, &[1e-6, 1e-6], Influence::One, 1.5e-3);
        let r = Reference {
            dim: 2,
            positions: &x,
            bonds: &bonds,
            weight: &w,
        };
        let mut intact = vec![true; 2];
        let sc = 1.0e-3;
        // Below critical: nothing breaks.
        let u = vec![0.0, 0.0, 0.9e-6, 0.0];
        assert_eq!(break_bonds(&r, &u, &mut intact, sc), 0);
        // Past critical.
        let u = vec![0.0, 0.0, 1.1e-6, 0.0];
        assert_eq!(break_bonds(&r, &u, &mut intact, sc), 2);
        assert_eq!(intact, vec![false, false]);
        // Back to the reference: stays broken.
        let u = vec![0.0; 4];
        assert_eq!(break_bonds(&r, &u, &mut intact, sc), 0);
        assert_eq!(intact, vec![false, false]);
        let mut d = vec![0.0; 2];
        damage(&bonds, &w, &intact, &mut d);
        assert_eq!(d, vec![1.0, 1.0]);
        // Compression never breaks.
        let mut intact = vec![true; 2];
        let u = vec![0.0, 0.0, -0.5e-3, 0.0];
        assert_eq!(break_bonds(&r, &u, &mut intact, sc), 0);
    }
}
