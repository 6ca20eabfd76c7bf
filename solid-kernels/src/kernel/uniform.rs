//! Uniform slots of the position-aware correction: a regular slot whose present lanes
//! all have the same four bond weights (a_ij, s_ij of the own end, a_ji, s_ji of the
//! neighbour's, [`super::corrected::bond_weights`]) to [`UNIFORM_REL_TOL`]. In a lattice
//! that is the rule away from edges: the eight particles of a block lie on one row, so
//! they and the slot's eight neighbours have the same family shapes, hence the same
//! frozen weights and bond vector, up to the rounding of the positions. The lane loops
//! ([`super::corrected_lanes`]) then read four numbers once per slot instead of
//! gathering fourteen weights per neighbour (eight in 2D) and evaluating the bases lane
//! by lane. Slots of one shape share one entry of the table (weights equal to 2^-45
//! relative), so it stays small and in the cache.
//!
//! The price is a change of the weights by at most about 1e-13 relative against the
//! lane-by-lane evaluation (each lane takes the first lane's, or its shape's, values):
//! far below the 1e-7 the stored f32 bond length already moves them by. The table
//! depends only on the reference configuration and the frozen weights, and is built in
//! slot order, so results stay the same for any thread count. A cache: rebuilt with
//! the model, never part of a snapshot.

use std::collections::HashMap;

use rayon::prelude::*;

use super::corrected::{basis, bond_weights, ParticleWeights, WeightTable};
use super::WeightFn;
use crate::bond_list::{BondList, LANES};

/// The class of a regular slot that has no uniform weights.
pub const GENERAL: u32 = u32::MAX;

/// Per regular slot of a bond store (its global order), the index of its four weights in
/// `values`, or [`GENERAL`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UniformSlots {
    /// Slots of block b: `start[b]..start[b + 1]` (the store's regular slot ranges).
    start: Vec<u32>,
    pub(crate) class: Vec<u32>,
    /// Distinct (a_ij, s_ij, a_ji, s_ji), in order of first use.
    pub(crate) values: Vec<[f64; 4]>,
}

impl UniformSlots {
    /// The classes of `bonds`' regular slots for the frozen weights `pw`, from the
    /// reference positions (`dim` per particle) and the weight settings, evaluated with
    /// the arithmetic of the kernels.
    ///
    /// `same`: when given, a class per particle such that particles of one class have
    /// bit-identical weights in `pw`; a lane whose two ends are in the classes of the
    /// slot's first lane and whose bond vector has the same bits then has the same four
    /// weights and is not evaluated again. The result is the same as without it.
    pub fn build(
        dim: usize,
        positions: &[f64],
        bonds: &BondList,
        pw: &WeightTable,
        weight: WeightFn,
        same: Option<&[u32]>,
    ) -> UniformSlots {
        if let Some(c) = same {
            assert_eq!(c.len(), bonds.num_particles(), "classes of another store");
        }
        match dim {
            2 => build_d::<2>(positions, bonds, pw, weight, same),
            3 => build_d::<3>(positions, bonds, pw, weight, same),
            d => panic!("unsupported dimension {d}"),
        }
    }

    /// The classes of block `b`'s regular slots, in the order the block loops walk them
    /// (empty when no table is installed: every slot then takes the general path).
    #[inline(always)]
    pub(crate) fn block(&self, b: usize) -> &[u32] {
        match self.start.get(b..b + 2) {
            Some(&[s, e]) => &self.class[s as usize..e as usize],
            _ => &[],
        }
    }

    /// Number of regular slots classified.
    pub fn len(&self) -> usize {
        self.class.len()
    }

    /// True without slots.
    pub fn is_empty(&self) -> bool {
        self.class.is_empty()
    }

    /// Share of the regular slots that are uniform.
    pub fn uniform_share(&self) -> f64 {
        if self.class.is_empty() {
            return 0.0;
        }
        let u = self.class.iter().filter(|&&c| c != GENERAL).count();
        u as f64 / self.class.len() as f64
    }

    /// Number of distinct weight quadruples.
    pub fn distinct(&self) -> usize {
        self.values.len()
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        4 * (self.start.len() + self.class.len()) + 32 * self.values.len()
    }
}

/// Blocks classified per parallel batch (bounds the transient memory).
const BATCH_BLOCKS: usize = 512;

/// Mantissa bits dropped from the weights to find equal quadruples: slots of one family
/// shape share an entry of `values` when their weights agree to 2^-45 relative (the
/// lanes of one slot agree to [`UNIFORM_REL_TOL`] already), so the table stays a few
/// hundred entries long and sits in the cache.
const KEY_DROP_BITS: u32 = 7;

/// The bits of `v` rounded to nearest after dropping [`KEY_DROP_BITS`] bits.
fn key(v: f64) -> u64 {
    (v.to_bits() + (1 << (KEY_DROP_BITS - 1))) >> KEY_DROP_BITS
}

fn build_d<const D: usize>(
    x: &[f64],
    bonds: &BondList,
    pw: &WeightTable,
    weight: WeightFn,
    same: Option<&[u32]>,
) -> UniformSlots {
    let n = bonds.num_particles();
    assert_eq!(x.len(), n * D, "positions of another store");
    assert_eq!(pw.len(), n, "correction weights of another store");
    let mut out = UniformSlots {
        start: bonds.reg_start.clone(),
        ..UniformSlots::default()
    };
    out.class.reserve(bonds.reg_base.len());
    let mut index: HashMap<[u64; 4], u32> = HashMap::new();
    let nb = bonds.num_blocks();
    for lo in (0..nb).step_by(BATCH_BLOCKS) {
        let batch: Vec<Vec<Option<[f64; 4]>>> = (lo..(lo + BATCH_BLOCKS).min(nb))
            .into_par_iter()
            .with_min_len(64)
            .map(|b| {
                let (k0, k1) = (bonds.reg_start[b] as usize, bonds.reg_start[b + 1] as usize);
                (k0..k1)
                    .map(|k| slot_weights::<D>(x, bonds, pw, weight, same, b, k))
                    .collect()
            })
            .collect();
        // In slot order, so the table (first of each key) is the same whatever the
        // thread count.
        for v in batch.into_iter().flatten() {
            out.class.push(match v {
                None => GENERAL,
                Some(v) => *index.entry(v.map(key)).or_insert_with(|| {
                    out.values.push(v);
                    (out.values.len() - 1) as u32
                }),
            });
        }
    }
    out
}

/// Relative agreement of the lanes' weights under which a slot is uniform (about 50
/// ulps; the slot's stored f32 length alone moves the weights by 1e-7).
pub const UNIFORM_REL_TOL: f64 = 1e-14;

/// The four weights of regular slot `k` (global index) of block `b`, those of its first
/// present lane, when every present lane's agree with them to [`UNIFORM_REL_TOL`], else
/// `None`.
fn slot_weights<const D: usize>(
    x: &[f64],
    bonds: &BondList,
    pw: &WeightTable,
    weight: WeightFn,
    same: Option<&[u32]>,
    b: usize,
    k: usize,
) -> Option<[f64; 4]> {
    let present = bonds.reg_present[k];
    let base = bonds.reg_base[k] as i64;
    // As the lane loops: one length, ω r0 and 1/r0² per regular slot.
    let r0 = bonds.reg_r0[k] as f64;
    let wr = weight.omega_r0(r0);
    let inv = 1.0 / (r0 * r0);
    // (values, their scales: the plain parts u ωr0 and b ωr0 r0/r0²) of the first lane.
    let mut first: Option<([f64; 4], [f64; 4])> = None;
    // The first lane's classes and bond vector (with `same`).
    let mut first_key: Option<([u32; 2], [u64; D])> = None;
    for l in 0..LANES {
        if present & (1 << l) == 0 {
            continue;
        }
        let (i, j) = (b * LANES + l, (base + l as i64) as usize);
        let mut xi = [0.0; D];
        for c in 0..D {
            xi[c] = x[j * D + c] - x[i * D + c];
        }
        if let Some(cls) = same {
            let key = ([cls[i], cls[j]], xi.map(f64::to_bits));
            match first_key {
                None => first_key = Some(key),
                Some(f) if f == key => continue,
                Some(_) => {}
            }
        }
        let (phi, nb) = basis::<D>(&xi, r0);
        let (wi, wj) = (pw.get(i), pw.get(j));
        let end = |w: &ParticleWeights| bond_weights::<D>(w, wr, r0, inv, &phi, &nb);
        let ((ai, si), (aj, sj)) = (end(&wi), end(&wj));
        let v = [ai, si, aj, sj];
        match first {
            None => {
                let scale = |w: &ParticleWeights| [w.u * wr, w.b * wr * r0 * inv];
                let ([sa, ss], [ta, ts]) = (scale(&wi), scale(&wj));
                first = Some((v, [sa, ss, ta, ts]));
            }
            Some((f, sc)) => {
                let close = (0..4)
                    .all(|q| (v[q] - f[q]).abs() <= UNIFORM_REL_TOL * (f[q].abs() + sc[q].abs()));
                if !close {
                    return None;
                }
            }
        }
    }
    first.map(|(f, _)| f)
}
