//! The compact directed-bond store the model runs on: particles in blocks of [`LANES`],
//! each block's bonds in *slots* of one bond per lane.
//!
//! Particles `LANES·b .. LANES·b + LANES` form block b. A slot holds at most one bond of
//! each of the block's particles (its lanes), so the kernels work on one slot at a time,
//! one particle per vector lane, each particle summing its own bonds in slot order (a
//! gather: bit-identical for any thread count).
//!
//! * A **regular** slot holds bonds i → j with j = `base` + lane and one shared f32
//!   reference length. On a lattice in raster order every bond of the block's interior
//!   sites falls into one (lattice translation is an index shift), so the kernels read
//!   the neighbours with contiguous loads and the slot costs 14 bytes for up to 8 bonds:
//!   `base` (i32), `r0` (f32), the present and intact lane masks (u8 each), and the
//!   4-byte per-block offset tables amortised.
//! * An **irregular** slot stores a neighbour (u32) and a length (f32) per lane, 66 bytes;
//!   the kernels gather. Bonds that do not share a base with at least
//!   [`MIN_REGULAR_LANES`] lanes of their block, or whose lengths differ in f32, go here.
//!
//! Within a block the regular slots come first (by ascending base), then the irregular
//! ones (each lane's leftover bonds by ascending j). The layout is a function of the
//! positions and the bond rule only. A bond id is `slot·LANES + lane`, with the irregular
//! slots numbered after all regular ones; ids of empty lanes are never handed out.

use crate::neighbors::{dist2, CellGrid, LatticeStencil, NeighborSearch};
use rayon::prelude::*;

/// Particles per block (vector lanes of one slot).
pub const LANES: usize = 8;

/// Least number of lanes sharing a base for a regular slot.
pub const MIN_REGULAR_LANES: usize = 4;

/// One directed bond as seen from its owner particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bond {
    /// Bond id (see the module docs).
    pub id: usize,
    /// Neighbour particle.
    pub j: usize,
    /// Reference length |ξ| (stored as f32), m.
    pub r0: f64,
    /// Not broken.
    pub intact: bool,
}

/// Directed bonds in blocks of [`LANES`] particles (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct BondList {
    n: usize,
    directed: usize,
    /// Regular slots of block b: `reg_start[b]..reg_start[b + 1]`.
    pub(crate) reg_start: Vec<u32>,
    /// Neighbour of lane 0 (j = base + lane; may be negative for absent low lanes).
    pub(crate) reg_base: Vec<i32>,
    /// Shared reference length, m.
    pub(crate) reg_r0: Vec<f32>,
    /// Lanes holding a bond.
    pub(crate) reg_present: Vec<u8>,
    /// Lanes whose bond is intact (⊆ present).
    pub(crate) reg_intact: Vec<u8>,
    /// Irregular slots of block b: `irr_start[b]..irr_start[b + 1]`.
    pub(crate) irr_start: Vec<u32>,
    /// Neighbour per lane (0 in empty lanes).
    pub(crate) irr_neighbor: Vec<[u32; LANES]>,
    /// Reference length per lane, m (0 in empty lanes).
    pub(crate) irr_r0: Vec<[f32; LANES]>,
    pub(crate) irr_present: Vec<u8>,
    pub(crate) irr_intact: Vec<u8>,
}

/// The slots of one block (read-only part).
#[derive(Clone, Copy)]
pub struct BlockSlots<'a> {
    pub(crate) reg_base: &'a [i32],
    pub(crate) reg_r0: &'a [f32],
    pub(crate) irr_neighbor: &'a [[u32; LANES]],
    pub(crate) irr_r0: &'a [[f32; LANES]],
}

impl BondList {
    /// The intact masks of the regular and the irregular slots (one byte per slot, bit l
    /// for lane l): all that breaking changes, so what a snapshot saves.
    pub fn intact_masks(&self) -> (&[u8], &[u8]) {
        (&self.reg_intact, &self.irr_intact)
    }

    /// The intact masks of block `b`'s regular and irregular slots (a part of
    /// [`Self::intact_masks`]), in the order the block loops walk them.
    pub fn block_intact_masks(&self, b: usize) -> (&[u8], &[u8]) {
        let (r0, r1) = (self.reg_start[b] as usize, self.reg_start[b + 1] as usize);
        let (i0, i1) = (self.irr_start[b] as usize, self.irr_start[b + 1] as usize);
        (&self.reg_intact[r0..r1], &self.irr_intact[i0..i1])
    }

    /// The present masks (lanes that hold a bond), in the layout of [`Self::intact_masks`].
    pub fn present_masks(&self) -> (&[u8], &[u8]) {
        (&self.reg_present, &self.irr_present)
    }

    /// Installs intact masks saved from [`Self::intact_masks`] of this same store.
    ///
    /// # Panics
    /// If a length differs from this store's, or a mask has a lane that holds no bond
    /// (callers check saved masks against [`Self::present_masks`] first).
    pub fn set_intact_masks(&mut self, regular: &[u8], irregular: &[u8]) {
        for (what, new, present) in [
            ("regular", regular, &self.reg_present),
            ("irregular", irregular, &self.irr_present),
        ] {
            assert_eq!(new.len(), present.len(), "{what} intact mask length");
            assert!(
                new.iter().zip(present).all(|(k, p)| k & !p == 0),
                "{what} intact mask has lanes without a bond"
            );
        }
        self.reg_intact.copy_from_slice(regular);
        self.irr_intact.copy_from_slice(irregular);
    }

    /// Per block, whether `masks` (in the layout of [`Self::intact_masks`]) marks a bond of
    /// one of its particles.
    pub fn blocks_with_bits(&self, masks: (&[u8], &[u8])) -> Vec<bool> {
        assert_eq!(masks.0.len(), self.reg_intact.len(), "regular mask length");
        assert_eq!(
            masks.1.len(),
            self.irr_intact.len(),
            "irregular mask length"
        );
        (0..self.num_blocks())
            .map(|b| {
                let (r0, r1) = (self.reg_start[b] as usize, self.reg_start[b + 1] as usize);
                let (i0, i1) = (self.irr_start[b] as usize, self.irr_start[b + 1] as usize);
                masks.0[r0..r1]
                    .iter()
                    .chain(&masks.1[i0..i1])
                    .any(|&m| m != 0)
            })
            .collect()
    }

    /// Number of particles.
    pub fn num_particles(&self) -> usize {
        self.n
    }

    /// Number of blocks.
    pub fn num_blocks(&self) -> usize {
        self.reg_start.len() - 1
    }

    /// Number of directed bonds (twice the number of bonds).
    pub fn num_directed(&self) -> usize {
        self.directed
    }

    /// Size of the bond-id space (ids are below it).
    pub fn id_bound(&self) -> usize {
        (self.reg_base.len() + self.irr_neighbor.len()) * LANES
    }

    /// Regular and irregular slots (for reports).
    pub fn slot_counts(&self) -> (usize, usize) {
        (self.reg_base.len(), self.irr_neighbor.len())
    }

    /// Directed bonds held in regular slots.
    pub fn bonds_in_regular_slots(&self) -> usize {
        self.reg_present
            .iter()
            .map(|m| m.count_ones() as usize)
            .sum()
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        let (r, i) = self.slot_counts();
        (self.reg_start.len() + self.irr_start.len()) * 4 + r * 10 + i * (2 * 4 * LANES + 2)
    }

    pub fn block(&self, b: usize) -> BlockSlots<'_> {
        let (r0, r1) = (self.reg_start[b] as usize, self.reg_start[b + 1] as usize);
        let (i0, i1) = (self.irr_start[b] as usize, self.irr_start[b + 1] as usize);
        BlockSlots {
            reg_base: &self.reg_base[r0..r1],
            reg_r0: &self.reg_r0[r0..r1],
            irr_neighbor: &self.irr_neighbor[i0..i1],
            irr_r0: &self.irr_r0[i0..i1],
        }
    }

    /// Calls `f` for every directed bond of particle `i`, in the kernels' summation order.
    #[inline]
    pub fn for_each(&self, i: usize, mut f: impl FnMut(Bond)) {
        let (b, l) = (i / LANES, i % LANES);
        let bit = 1u8 << l;
        let nreg = self.reg_base.len();
        for s in self.reg_start[b] as usize..self.reg_start[b + 1] as usize {
            if self.reg_present[s] & bit != 0 {
                f(Bond {
                    id: s * LANES + l,
                    j: (self.reg_base[s] as i64 + l as i64) as usize,
                    r0: self.reg_r0[s] as f64,
                    intact: self.reg_intact[s] & bit != 0,
                });
            }
        }
        for s in self.irr_start[b] as usize..self.irr_start[b + 1] as usize {
            if self.irr_present[s] & bit != 0 {
                f(Bond {
                    id: (nreg + s) * LANES + l,
                    j: self.irr_neighbor[s][l] as usize,
                    r0: self.irr_r0[s][l] as f64,
                    intact: self.irr_intact[s] & bit != 0,
                });
            }
        }
    }

    /// The bonds of particle `i` (see [`BondList::for_each`]).
    pub fn family(&self, i: usize) -> Vec<Bond> {
        let mut v = Vec::new();
        self.for_each(i, |b| v.push(b));
        v
    }

    fn locate(&self, id: usize) -> (bool, usize, u8) {
        let (s, l) = (id / LANES, id % LANES);
        let nreg = self.reg_base.len();
        if s < nreg {
            (true, s, 1 << l)
        } else {
            (false, s - nreg, 1 << l)
        }
    }

    /// True when bond `id` is intact.
    pub fn intact(&self, id: usize) -> bool {
        match self.locate(id) {
            (true, s, bit) => self.reg_intact[s] & bit != 0,
            (false, s, bit) => self.irr_intact[s] & bit != 0,
        }
    }

    /// Marks bond `id` broken.
    pub fn break_bond(&mut self, id: usize) {
        match self.locate(id) {
            (true, s, bit) => self.reg_intact[s] &= !bit,
            (false, s, bit) => self.irr_intact[s] &= !bit,
        }
    }

    /// Intact flag of every directed bond, particle by particle, each family in
    /// [`BondList::for_each`] order.
    pub fn intact_flags(&self) -> Vec<bool> {
        let mut v = Vec::with_capacity(self.directed);
        for i in 0..self.n {
            self.for_each(i, |b| v.push(b.intact));
        }
        v
    }

    /// The lanes of block `b` whose particle has a broken bond (bit l for lane l).
    pub fn lanes_with_broken_bonds(&self, b: usize) -> u8 {
        let (r0, r1) = (self.reg_start[b] as usize, self.reg_start[b + 1] as usize);
        let (i0, i1) = (self.irr_start[b] as usize, self.irr_start[b + 1] as usize);
        let broken = |p: &[u8], k: &[u8]| p.iter().zip(k).fold(0u8, |m, (p, k)| m | (p & !k));
        broken(&self.reg_present[r0..r1], &self.reg_intact[r0..r1])
            | broken(&self.irr_present[i0..i1], &self.irr_intact[i0..i1])
    }

    /// Broken directed bonds.
    pub fn count_broken(&self) -> u64 {
        let broken = |p: &[u8], k: &[u8]| -> u64 {
            p.par_iter()
                .zip(k.par_iter())
                .map(|(p, k)| (p & !k).count_ones() as u64)
                .sum()
        };
        broken(&self.reg_present, &self.reg_intact) + broken(&self.irr_present, &self.irr_intact)
    }

    /// Runs `f(block, slots, reg_intact, irr_intact, out)` on every block in parallel with
    /// that block's mutable intact masks and its `LANES·stride` values of `out` (the last
    /// block's slice is shorter when N is not a multiple of LANES); returns Σ f.
    pub fn par_blocks<F>(&mut self, out: &mut [f64], stride: usize, f: &F) -> u64
    where
        F: Fn(usize, BlockSlots<'_>, &mut [u8], &mut [u8], &mut [f64]) -> u64 + Sync,
    {
        let nb = self.num_blocks();
        let mut reg_intact = std::mem::take(&mut self.reg_intact);
        let mut irr_intact = std::mem::take(&mut self.irr_intact);
        let total = {
            let this = &*self;
            split_blocks(
                this,
                0,
                nb,
                &mut reg_intact,
                &mut irr_intact,
                out,
                stride,
                f,
            )
        };
        self.reg_intact = reg_intact;
        self.irr_intact = irr_intact;
        total
    }
}

/// Blocks per parallel task at the leaves (fixed, so the schedule is too).
const MIN_BLOCKS_PER_TASK: usize = 32;

#[allow(clippy::too_many_arguments)]
fn split_blocks<F>(
    bl: &BondList,
    lo: usize,
    hi: usize,
    reg: &mut [u8],
    irr: &mut [u8],
    out: &mut [f64],
    stride: usize,
    f: &F,
) -> u64
where
    F: Fn(usize, BlockSlots<'_>, &mut [u8], &mut [u8], &mut [f64]) -> u64 + Sync,
{
    if hi - lo <= MIN_BLOCKS_PER_TASK {
        let (r_base, i_base) = (bl.reg_start[lo] as usize, bl.irr_start[lo] as usize);
        let mut total = 0;
        let mut out = out;
        for b in lo..hi {
            let (r0, r1) = (
                bl.reg_start[b] as usize - r_base,
                bl.reg_start[b + 1] as usize - r_base,
            );
            let (i0, i1) = (
                bl.irr_start[b] as usize - i_base,
                bl.irr_start[b + 1] as usize - i_base,
            );
            let lanes = (bl.n - b * LANES).min(LANES);
            let (mine, rest) = std::mem::take(&mut out).split_at_mut(lanes * stride);
            out = rest;
            total += f(b, bl.block(b), &mut reg[r0..r1], &mut irr[i0..i1], mine);
        }
        total
    } else {
        let mid = lo + (hi - lo) / 2;
        let (rl, rr) = reg.split_at_mut((bl.reg_start[mid] - bl.reg_start[lo]) as usize);
        let (il, ir) = irr.split_at_mut((bl.irr_start[mid] - bl.irr_start[lo]) as usize);
        let (ol, or) = out.split_at_mut(((mid - lo) * LANES * stride).min(out.len()));
        let (a, b) = rayon::join(
            || split_blocks(bl, lo, mid, rl, il, ol, stride, f),
            || split_blocks(bl, mid, hi, rr, ir, or, stride, f),
        );
        a + b
    }
}

/// The slots of one block while building.
/// A block's bonds while it is built: sort words, then (base, lane, j, r0).
type BlockBuffers = (Vec<u64>, Vec<(i64, u8, u32, f32)>);

// The sort words keep the lane in 3 bits.
const _: () = assert!(LANES == 8);

#[derive(Default)]
struct BuiltBlock {
    reg: Vec<(i32, f32, u8)>,
    irr: Vec<([u32; LANES], [f32; LANES], u8)>,
}

/// Builds the bonds of `positions` (`dim` per particle) for `horizon`: the family of i is
/// every j ≠ i with |X_j − X_i| ≤ δ(1 + [`crate::neighbors::HORIZON_REL_TOL`]) and
/// `keep(i, j)` (must be symmetric), all intact. Particle count below 2³¹.
pub fn build_bond_list(
    dim: usize,
    positions: &[f64],
    horizon: f64,
    keep: &(dyn Fn(usize, usize) -> bool + Sync),
) -> BondList {
    let grid = CellGrid::new(dim, positions, horizon);
    bond_list_from(dim, positions, keep, &grid)
}

/// [`build_bond_list`] of a full lattice: `counts` sites per axis (1 for the unused
/// axes) at `spacing`, every site present, in raster order (x fastest). The same bonds
/// as [`build_bond_list`] gives for these positions, found from the lattice's offsets
/// instead of a cell list (several times fewer candidates).
pub fn build_lattice_bond_list(
    dim: usize,
    positions: &[f64],
    counts: [usize; 3],
    spacing: f64,
    horizon: f64,
    keep: &(dyn Fn(usize, usize) -> bool + Sync),
) -> BondList {
    let stencil = LatticeStencil::new(dim, positions, counts, spacing, horizon);
    bond_list_from(dim, positions, keep, &stencil)
}

/// The bonds of `positions` whose neighbours `search` finds.
fn bond_list_from(
    dim: usize,
    positions: &[f64],
    keep: &(dyn Fn(usize, usize) -> bool + Sync),
    search: &impl NeighborSearch,
) -> BondList {
    let n = positions.len() / dim;
    assert!(n < i32::MAX as usize, "particle count must be below 2^31");
    let nblocks = n.div_ceil(LANES);
    let blocks: Vec<BuiltBlock> = (0..nblocks)
        .into_par_iter()
        .map_init(Default::default, |(keys, pairs): &mut BlockBuffers, b| {
            // Each bond as one sortable word: (base j − l, lane) with base + LANES ≥ 0;
            // sorting words is several times faster than sorting tuples by a key.
            keys.clear();
            for l in 0..LANES {
                let i = b * LANES + l;
                if i >= n {
                    break;
                }
                search.for_each_neighbor(i, |j, _| {
                    if keep(i, j) {
                        keys.push((((j + LANES - l) as u64) << 3) | l as u64);
                    }
                });
            }
            keys.sort_unstable();
            // Back to (base, lane, j, r0): the length as the cell search computed it.
            pairs.clear();
            pairs.extend(keys.iter().map(|&key| {
                let l = (key & 7) as usize;
                let j = (key >> 3) as usize + l - LANES;
                let r0 = dist2(dim, positions, b * LANES + l, j).sqrt() as f32;
                (j as i64 - l as i64, l as u8, j as u32, r0)
            }));
            let mut out = BuiltBlock::default();
            let mut left: [Vec<(u32, f32)>; LANES] = Default::default();
            let mut k = 0;
            while k < pairs.len() {
                let mut e = k + 1;
                while e < pairs.len() && pairs[e].0 == pairs[k].0 {
                    e += 1;
                }
                let run = &pairs[k..e];
                let same_r0 = run.iter().all(|p| p.3.to_bits() == run[0].3.to_bits());
                if run.len() >= MIN_REGULAR_LANES && same_r0 {
                    let mask = run.iter().fold(0u8, |m, p| m | (1 << p.1));
                    out.reg.push((run[0].0 as i32, run[0].3, mask));
                } else {
                    for p in run {
                        left[p.1 as usize].push((p.2, p.3));
                    }
                }
                k = e;
            }
            // Leftovers came in ascending base, i.e. ascending j per lane.
            let width = left.iter().map(Vec::len).max().unwrap_or(0);
            for s in 0..width {
                let (mut nb, mut r0, mut mask) = ([0u32; LANES], [0f32; LANES], 0u8);
                for (l, v) in left.iter().enumerate() {
                    if let Some(&(j, r)) = v.get(s) {
                        nb[l] = j;
                        r0[l] = r;
                        mask |= 1 << l;
                    }
                }
                out.irr.push((nb, r0, mask));
            }
            out
        })
        .collect();

    let nreg: usize = blocks.iter().map(|b| b.reg.len()).sum();
    let nirr: usize = blocks.iter().map(|b| b.irr.len()).sum();
    assert!(
        nreg + nirr < u32::MAX as usize / LANES,
        "too many bond slots"
    );
    let mut bl = BondList {
        n,
        directed: 0,
        reg_start: Vec::with_capacity(nblocks + 1),
        reg_base: Vec::with_capacity(nreg),
        reg_r0: Vec::with_capacity(nreg),
        reg_present: Vec::with_capacity(nreg),
        reg_intact: Vec::new(),
        irr_start: Vec::with_capacity(nblocks + 1),
        irr_neighbor: Vec::with_capacity(nirr),
        irr_r0: Vec::with_capacity(nirr),
        irr_present: Vec::with_capacity(nirr),
        irr_intact: Vec::new(),
    };
    bl.reg_start.push(0);
    bl.irr_start.push(0);
    for blk in blocks {
        for (base, r0, m) in blk.reg {
            bl.reg_base.push(base);
            bl.reg_r0.push(r0);
            bl.reg_present.push(m);
            bl.directed += m.count_ones() as usize;
        }
        for (nb, r0, m) in blk.irr {
            bl.irr_neighbor.push(nb);
            bl.irr_r0.push(r0);
            bl.irr_present.push(m);
            bl.directed += m.count_ones() as usize;
        }
        bl.reg_start.push(bl.reg_base.len() as u32);
        bl.irr_start.push(bl.irr_neighbor.len() as u32);
    }
    bl.reg_intact = bl.reg_present.clone();
    bl.irr_intact = bl.irr_present.clone();
    bl
}
