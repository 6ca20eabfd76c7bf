//! The block loops in plain Rust (any CPU): one slot at a time, one lane per particle,
//! IEEE `sqrt` and division. The reference for the [`super::avx512`] loops, which follow
//! the same slot order and formulas.

// Slots are parallel arrays (base, length, masks) walked by index.
#![allow(clippy::needless_range_loop)]

use super::{exceeds, Beta, Infl, W};
use crate::bond_list::{BlockSlots, LANES};

/// One slot as lanes: intact mask, neighbour per lane (valid where the mask is set) and
/// length per lane.
#[inline(always)]
pub fn for_each_slot(
    s: &BlockSlots,
    reg_intact: &[u8],
    irr_intact: &[u8],
    mut f: impl FnMut(u8, [usize; LANES], [f64; LANES], SlotKind),
) {
    for k in 0..s.reg_base.len() {
        let m = reg_intact[k];
        if m == 0 {
            continue;
        }
        let base = s.reg_base[k] as i64;
        let mut j = [0usize; LANES];
        for (l, jl) in j.iter_mut().enumerate() {
            // Lanes outside the mask may point below 0; they are never read.
            *jl = (base + l as i64).max(0) as usize;
        }
        f(m, j, [s.reg_r0[k] as f64; LANES], SlotKind::Regular(k));
    }
    for k in 0..s.irr_neighbor.len() {
        let m = irr_intact[k];
        if m == 0 {
            continue;
        }
        let mut j = [0usize; LANES];
        let mut r0 = [0.0; LANES];
        for l in 0..LANES {
            j[l] = s.irr_neighbor[k][l] as usize;
            r0[l] = s.irr_r0[k][l] as f64;
        }
        f(m, j, r0, SlotKind::Irregular(k));
    }
}

/// Which slot array a slot came from, with its index in the block.
#[derive(Clone, Copy)]
pub enum SlotKind {
    Regular(usize),
    Irregular(usize),
}

/// ξ·η-form bond geometry: (Y, num = 2ξ·η + η·η, |Y|²).
#[inline(always)]
fn geometry<const D: usize>(
    x: &[&[f64]; D],
    u: &[&[f64]; D],
    xi: &[f64; D],
    ui: &[f64; D],
    j: usize,
) -> ([f64; D], f64, f64) {
    let mut y = [0.0; D];
    let (mut xe, mut ee, mut yy) = (0.0, 0.0, 0.0);
    for c in 0..D {
        let a = x[c][j] - xi[c];
        let e = u[c][j] - ui[c];
        y[c] = a + e;
        xe += a * e;
        ee += e * e;
        yy += y[c] * y[c];
    }
    (y, 2.0 * xe + ee, yy)
}

#[inline(always)]
fn own<const D: usize>(a: &[&[f64]; D], i0: usize, lanes: usize) -> [[f64; D]; LANES] {
    let mut o = [[0.0; D]; LANES];
    for l in 0..lanes {
        for c in 0..D {
            o[l][c] = a[c][i0 + l];
        }
    }
    o
}

/// Σ_intact V_j β ωr0 e per lane of one block (particles `i0..i0 + lanes`).
#[allow(clippy::too_many_arguments)]
pub fn dil_block<const D: usize, I: Infl, B: Beta>(
    x: &[&[f64]; D],
    u: &[&[f64]; D],
    vol: &[f64],
    s: &BlockSlots,
    reg_intact: &[u8],
    irr_intact: &[u8],
    i0: usize,
    lanes: usize,
    w: W<I, B>,
) -> [f64; LANES] {
    let (xi, ui) = (own::<D>(x, i0, lanes), own::<D>(u, i0, lanes));
    let mut acc = [0.0; LANES];
    for_each_slot(s, reg_intact, irr_intact, |m, j, r0, _| {
        for l in 0..LANES {
            if m & (1 << l) != 0 {
                let (_, num, yy) = geometry::<D>(x, u, &xi[l], &ui[l], j[l]);
                let e = num / (yy.sqrt() + r0[l]);
                acc[l] += vol[j[l]] * w.wr0(r0[l]) * e;
            }
        }
    });
    acc
}

/// Per-lane inputs of the force pass for one block.
pub struct ForceInputs<'a, const D: usize> {
    pub x: [&'a [f64]; D],
    pub u: [&'a [f64]; D],
    pub vol: &'a [f64],
    pub blk: &'a [u32],
    pub coef: &'a [[f64; 2]],
    pub sc: &'a [f32],
}

/// Force per lane of one block, and (with `BREAK`) the breaking of over-stretched bonds
/// after their force is taken; returns the directed bonds broken.
#[allow(clippy::too_many_arguments)]
pub fn force_block<const D: usize, const MAXA: bool, const BREAK: bool, I: Infl, B: Beta>(
    p: &ForceInputs<D>,
    s: &BlockSlots,
    reg_intact: &mut [u8],
    irr_intact: &mut [u8],
    i0: usize,
    lanes: usize,
    w: W<I, B>,
    out: &mut [f64],
) -> u64 {
    let (xi, ui) = (own::<D>(&p.x, i0, lanes), own::<D>(&p.u, i0, lanes));
    let mut acc = [[0.0; D]; LANES];
    let mut breaks: Vec<(SlotKind, u8)> = Vec::new();
    for_each_slot(s, reg_intact, irr_intact, |m, j, r0, kind| {
        let mut brk = 0u8;
        for l in 0..LANES {
            if m & (1 << l) == 0 {
                continue;
            }
            let (i, j, r0) = (i0 + l, j[l], r0[l]);
            let (y, num, yy) = geometry::<D>(&p.x, &p.u, &xi[l], &ui[l], j);
            let ylen = yy.sqrt();
            let den = ylen + r0;
            if yy > 0.0 {
                let [ai, bi] = p.coef[i];
                let [aj, bj] = p.coef[j];
                let q = p.vol[j] * w.wr0(r0) / (r0 * den * ylen);
                let t = q * ((ai + aj) * r0 * den + (bi + bj) * num);
                for c in 0..D {
                    acc[l][c] += t * y[c];
                }
            }
            if BREAK {
                let (si, sj) = (p.sc[i] as f64, p.sc[j] as f64);
                let sc = if MAXA && p.blk[i] != p.blk[j] {
                    si.max(sj)
                } else {
                    si.min(sj)
                };
                // Stretch e/r0 = num/(r0 (|Y| + r0)) > s_c; a NaN state breaks too.
                if exceeds(num, sc * (r0 * den)) {
                    brk |= 1 << l;
                }
            }
        }
        if brk != 0 {
            breaks.push((kind, brk));
        }
    });
    let mut broke = 0;
    for (kind, brk) in breaks {
        match kind {
            SlotKind::Regular(k) => reg_intact[k] &= !brk,
            SlotKind::Irregular(k) => irr_intact[k] &= !brk,
        }
        broke += brk.count_ones() as u64;
    }
    for l in 0..lanes {
        out[l * D..(l + 1) * D].copy_from_slice(&acc[l]);
    }
    broke
}
