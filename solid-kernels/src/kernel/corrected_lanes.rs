//! The corrected block loops ([`super::corrected`]) in lane-array form: per slot, the
//! neighbours' data are gathered into one array per quantity (one entry per lane), then
//! every formula runs as a branch-free loop over the [`LANES`] lanes, which the compiler
//! vectorises (inactive lanes compute on the particle itself and are discarded by a
//! select). Plain Rust; on x86-64 CPUs with AVX2 the same source is compiled a second time
//! with AVX2 enabled and chosen at run time. Rust never contracts a·b + c into an FMA and
//! each lane keeps its own summation order, so both builds give the same bits as the
//! scalar reference loops (`corrected::reference`, tested) on any CPU.

// Lanes and basis entries are parallel arrays walked by index.
#![allow(clippy::needless_range_loop)]

use super::corrected::{basis_len, WeightTable};
use super::portable::{ForceInputs, SlotKind};
use super::uniform::GENERAL;
use super::{exceeds, Beta, Infl, W};
use crate::bond_list::{BlockSlots, LANES};

type L = [f64; LANES];

/// [`super::ParticleWeights`] of eight particles, by field.
#[derive(Clone, Copy)]
struct LaneWeights {
    u: L,
    b: L,
    lam: [L; 6],
    t: [L; 6],
}

/// `v[idx[l]]` per lane, or the contiguous `v[b..b + LANES]` when `run` is `Some(b)`.
#[inline(always)]
fn lanes_of(v: &[f64], idx: &[usize; LANES], run: Option<usize>) -> L {
    match run {
        Some(b) => v[b..b + LANES].try_into().expect("LANES values"),
        None => std::array::from_fn(|l| v[idx[l]]),
    }
}

#[inline(always)]
fn gather<const D: usize>(
    pw: &WeightTable,
    idx: &[usize; LANES],
    run: Option<usize>,
) -> LaneWeights {
    let mut o = LaneWeights {
        u: lanes_of(&pw.u, idx, run),
        b: lanes_of(&pw.b, idx, run),
        lam: [[0.0; LANES]; 6],
        t: [[0.0; LANES]; 6],
    };
    for k in 0..basis_len(D) {
        o.lam[k] = lanes_of(&pw.lambda[k], idx, run);
        o.t[k] = lanes_of(&pw.t[k], idx, run);
    }
    o
}

/// [`super::corrected::basis`] lane by lane.
#[inline(always)]
fn basis<const D: usize>(xi: &[L; D], r0: &L) -> ([L; 6], [L; 6]) {
    let mut phi = [[0.0; LANES]; 6];
    let mut n = [[0.0; LANES]; 6];
    for l in 0..LANES {
        let q = r0[l] * r0[l] / D as f64;
        for a in 0..D {
            phi[a][l] = xi[a][l] * xi[a][l];
            let d = phi[a][l] - q;
            n[a][l] = d * d;
        }
        let mut k = D;
        for a in 0..D {
            for b in a + 1..D {
                let p = xi[a][l] * xi[b][l];
                phi[k][l] = p;
                n[k][l] = p * p;
                k += 1;
            }
        }
    }
    (phi, n)
}

/// [`super::corrected::bond_weights`] lane by lane: (a, s).
#[inline(always)]
fn weights<const D: usize>(
    w: &LaneWeights,
    wr: &L,
    r0: &L,
    inv: &L,
    phi: &[L; 6],
    n: &[L; 6],
) -> (L, L) {
    let (mut dl, mut dt) = ([0.0; LANES], [0.0; LANES]);
    for k in 0..basis_len(D) {
        for l in 0..LANES {
            dl[l] += w.lam[k][l] * phi[k][l];
            dt[l] += w.t[k][l] * n[k][l];
        }
    }
    let (mut a, mut s) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        a[l] = w.u[l] * wr[l] + r0[l] * dl[l];
        s[l] = (w.b[l] * wr[l] * r0[l] + dt[l]) * inv[l];
    }
    (a, s)
}

/// The four weights (a_ij, s_ij, a_ji, s_ji) of regular slot `k` when it is uniform
/// ([`super::uniform`]), as lanes.
#[inline(always)]
fn uniform_weights(pw: &WeightTable, class: &[u32], k: usize) -> Option<[L; 4]> {
    let c = *class.get(k)?;
    if c == GENERAL {
        return None;
    }
    let v = pw.slots.values[c as usize];
    Some(v.map(|x| [x; LANES]))
}

/// Asks the cache for the neighbour weights of regular slot `k` (if there is one): a
/// hint, no effect on results.
#[inline(always)]
fn prefetch_slot<const D: usize>(pw: &WeightTable, bs: &BlockSlots, k: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(&b) = bs.reg_base.get(k) {
        let b = b.max(0) as usize;
        let line = |v: &[f64]| {
            if let Some(x) = v.get(b..b + LANES) {
                for p in [x.as_ptr(), x[LANES - 1..].as_ptr()] {
                    // SAFETY: a prefetch never faults and reads nothing into the program;
                    // `p` points into `v` anyway.
                    unsafe {
                        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                            p as *const i8,
                        )
                    };
                }
            }
        };
        line(&pw.u);
        line(&pw.b);
        for k in 0..basis_len(D) {
            line(&pw.lambda[k]);
            line(&pw.t[k]);
        }
    }
}

/// Index pairs (a, b) of the mixed basis entries after the D diagonal ones, in the order
/// of [`super::corrected::basis`] (2D uses the first).
const PAIRS: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

/// Basis entry k of [`basis`] lane by lane, (φ_k, n_k), with q = r0²/D per lane.
#[inline(always)]
fn basis_entry<const D: usize>(xi: &[L; D], q: &L, k: usize) -> (L, L) {
    let (mut phi, mut n) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..LANES {
        if k < D {
            phi[l] = xi[k][l] * xi[k][l];
            let d = phi[l] - q[l];
            n[l] = d * d;
        } else {
            let (a, c) = PAIRS[k - D];
            let p = xi[a][l] * xi[c][l];
            phi[l] = p;
            n[l] = p * p;
        }
    }
    (phi, n)
}

/// Both ends' (a, s) of a slot whose neighbours are the contiguous `b..b + LANES`: one pass
/// over the basis entries, each computed once and not stored, the neighbours' weights read
/// in place (the arithmetic of [`basis`] and [`weights`], so the same bits).
#[inline(always)]
fn both_weights_run<const D: usize>(
    wi: &LaneWeights,
    pw: &WeightTable,
    b: usize,
    xi: &[L; D],
    wr: &L,
    r0: &L,
    inv: &L,
) -> [L; 4] {
    let run = |v: &[f64]| -> [f64; LANES] { v[b..b + LANES].try_into().expect("LANES values") };
    let mut q = [0.0; LANES];
    for l in 0..LANES {
        q[l] = r0[l] * r0[l] / D as f64;
    }
    let (mut dli, mut dti, mut dlj, mut dtj) =
        ([0.0; LANES], [0.0; LANES], [0.0; LANES], [0.0; LANES]);
    for k in 0..basis_len(D) {
        let (lam, t) = (run(&pw.lambda[k]), run(&pw.t[k]));
        let (phi, n) = basis_entry::<D>(xi, &q, k);
        for l in 0..LANES {
            dli[l] += wi.lam[k][l] * phi[l];
            dti[l] += wi.t[k][l] * n[l];
            dlj[l] += lam[l] * phi[l];
            dtj[l] += t[l] * n[l];
        }
    }
    let (u, bw) = (run(&pw.u), run(&pw.b));
    let mut o = [[0.0; LANES]; 4];
    for l in 0..LANES {
        o[0][l] = wi.u[l] * wr[l] + r0[l] * dli[l];
        o[1][l] = (wi.b[l] * wr[l] * r0[l] + dti[l]) * inv[l];
        o[2][l] = u[l] * wr[l] + r0[l] * dlj[l];
        o[3][l] = (bw[l] * wr[l] * r0[l] + dtj[l]) * inv[l];
    }
    o
}

/// Slot `k` of a block as lanes (regular slots first, then irregular ones, the order of
/// `portable::for_each_slot`): intact mask, the base of a regular slot, neighbour per
/// lane (valid where the mask is set) and length per lane. A plain function, not a closure, so that it is compiled
/// into the AVX2 build.
#[inline(always)]
fn slot_lanes(
    s: &BlockSlots,
    reg_intact: &[u8],
    irr_intact: &[u8],
    k: usize,
) -> (u8, Option<i64>, [usize; LANES], [f64; LANES], SlotKind) {
    let nreg = s.reg_base.len();
    if k < nreg {
        let base = s.reg_base[k] as i64;
        let mut j = [0usize; LANES];
        for (l, jl) in j.iter_mut().enumerate() {
            // Lanes outside the mask may point below 0; they are never read.
            *jl = (base + l as i64).max(0) as usize;
        }
        (
            reg_intact[k],
            Some(base),
            j,
            [s.reg_r0[k] as f64; LANES],
            SlotKind::Regular(k),
        )
    } else {
        let k = k - nreg;
        let mut j = [0usize; LANES];
        let mut r0 = [0.0; LANES];
        for l in 0..LANES {
            j[l] = s.irr_neighbor[k][l] as usize;
            r0[l] = s.irr_r0[k][l] as f64;
        }
        (irr_intact[k], None, j, r0, SlotKind::Irregular(k))
    }
}

/// One slot gathered: lanes, neighbours (the particle itself on inactive lanes), r0 (1 on
/// inactive lanes), ξ, Y, num = 2ξ·η + η·η, |Y|², 1/r0² (the same for the lanes of a
/// regular slot), ω r0 and β.
struct Slot<const D: usize> {
    act: [bool; LANES],
    j: [usize; LANES],
    /// `Some(b)` when the neighbours are the contiguous b..b + LANES (a regular slot
    /// inside the particle range; inactive lanes then hold real, discarded neighbours).
    run: Option<usize>,
    r0: L,
    xi: [L; D],
    y: [L; D],
    num: L,
    yy: L,
    inv: L,
    wr: L,
    beta: L,
}

/// Own positions, displacements and indices of a block (lanes beyond `lanes` repeat the
/// block's first particle).
struct Own<const D: usize> {
    idx: [usize; LANES],
    /// `Some(i0)` for a full block.
    run: Option<usize>,
    x: [L; D],
    u: [L; D],
}

#[inline(always)]
fn own<const D: usize>(x: &[&[f64]; D], u: &[&[f64]; D], i0: usize, lanes: usize) -> Own<D> {
    let mut o = Own {
        idx: [i0; LANES],
        run: (lanes == LANES).then_some(i0),
        x: [[0.0; LANES]; D],
        u: [[0.0; LANES]; D],
    };
    for l in 0..LANES {
        let i = if l < lanes { i0 + l } else { i0 };
        o.idx[l] = i;
        for c in 0..D {
            o.x[c][l] = x[c][i];
            o.u[c][l] = u[c][i];
        }
    }
    o
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn slot<const D: usize, I: Infl, B: Beta>(
    x: &[&[f64]; D],
    u: &[&[f64]; D],
    me: &Own<D>,
    m: u8,
    base: Option<i64>,
    j: [usize; LANES],
    r0: [f64; LANES],
    w: W<I, B>,
) -> Slot<D> {
    let n = x[0].len();
    let run = base
        .filter(|&b| b >= 0 && b as usize + LANES <= n)
        .map(|b| b as usize);
    let mut s = Slot {
        act: [false; LANES],
        j: me.idx,
        run,
        r0: [1.0; LANES],
        xi: [[0.0; LANES]; D],
        y: [[0.0; LANES]; D],
        num: [0.0; LANES],
        yy: [0.0; LANES],
        inv: [0.0; LANES],
        wr: [0.0; LANES],
        beta: [0.0; LANES],
    };
    for l in 0..LANES {
        if m & (1 << l) != 0 {
            s.act[l] = true;
            s.j[l] = j[l];
            s.r0[l] = r0[l];
        } else if let Some(b) = run {
            s.j[l] = b + l;
        }
    }
    // Gathers (contiguous loads for a run).
    let (mut xj, mut uj) = ([[0.0; LANES]; D], [[0.0; LANES]; D]);
    for c in 0..D {
        xj[c] = lanes_of(x[c], &s.j, run);
        uj[c] = lanes_of(u[c], &s.j, run);
    }
    let (mut xe, mut ee) = ([0.0; LANES], [0.0; LANES]);
    for c in 0..D {
        for l in 0..LANES {
            let a = xj[c][l] - me.x[c][l];
            let e = uj[c][l] - me.u[c][l];
            s.xi[c][l] = a;
            s.y[c][l] = a + e;
            xe[l] += a * e;
            ee[l] += e * e;
            s.yy[l] += s.y[c][l] * s.y[c][l];
        }
    }
    for l in 0..LANES {
        s.num[l] = 2.0 * xe[l] + ee[l];
    }
    if base.is_some() {
        // A regular slot: one length for all lanes, one division.
        s.inv = [1.0 / (r0[0] * r0[0]); LANES];
        s.wr = [w.i.omega_r0(r0[0]); LANES];
        s.beta = [w.b.beta(r0[0]); LANES];
    } else {
        for l in 0..LANES {
            s.inv[l] = 1.0 / (s.r0[l] * s.r0[l]);
            s.wr[l] = w.i.omega_r0(s.r0[l]);
            s.beta[l] = w.b.beta(s.r0[l]);
        }
    }
    s
}

/// (Σ Vβ a e, Σ Vβ s r0 e) per lane of one block.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn dil_impl<const D: usize, I: Infl, B: Beta>(
    x: &[&[f64]; D],
    u: &[&[f64]; D],
    vol: &[f64],
    pw: &WeightTable,
    bs: &BlockSlots,
    reg_intact: &[u8],
    irr_intact: &[u8],
    i0: usize,
    lanes: usize,
    w: W<I, B>,
) -> [[f64; 2]; LANES] {
    let class = pw.slots.block(i0 / LANES);
    let me = own::<D>(x, u, i0, lanes);
    let wi = gather::<D>(pw, &me.idx, me.run);
    let (mut acc0, mut acc1) = ([0.0; LANES], [0.0; LANES]);
    for k in 0..bs.reg_base.len() + bs.irr_neighbor.len() {
        let (m, base, j, r0, _) = slot_lanes(bs, reg_intact, irr_intact, k);
        if m == 0 {
            continue;
        }
        let s = slot::<D, I, B>(x, u, &me, m, base, j, r0, w);
        let (a, sd) = match uniform_weights(pw, class, k) {
            Some([a, sd, _, _]) => (a, sd),
            None => {
                let (phi, n) = basis::<D>(&s.xi, &s.r0);
                weights::<D>(&wi, &s.wr, &s.r0, &s.inv, &phi, &n)
            }
        };
        let vj = lanes_of(vol, &s.j, s.run);
        for l in 0..LANES {
            let e = s.num[l] / (s.yy[l].sqrt() + s.r0[l]);
            let ve = vj[l] * s.beta[l] * e;
            let (da, ds) = (a[l] * ve, sd[l] * s.r0[l] * ve);
            acc0[l] += if s.act[l] { da } else { 0.0 };
            acc1[l] += if s.act[l] { ds } else { 0.0 };
        }
    }
    std::array::from_fn(|l| [acc0[l], acc1[l]])
}

/// Force per lane of one block and (with `BREAK`) the breaking of over-stretched bonds
/// after their force is taken; returns the directed bonds broken.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn force_impl<const D: usize, const MAXA: bool, const BREAK: bool, I: Infl, B: Beta>(
    p: &ForceInputs<D>,
    pw: &WeightTable,
    bs: &BlockSlots,
    reg_intact: &mut [u8],
    irr_intact: &mut [u8],
    i0: usize,
    lanes: usize,
    w: W<I, B>,
    out: &mut [f64],
) -> u64 {
    let class = pw.slots.block(i0 / LANES);
    let me = own::<D>(&p.x, &p.u, i0, lanes);
    let wi = gather::<D>(pw, &me.idx, me.run);
    let mut ci = [[0.0; LANES]; 2];
    for l in 0..LANES {
        let [pi, qi] = p.coef[me.idx[l]];
        ci[0][l] = pi;
        ci[1][l] = qi;
    }
    let mut acc = [[0.0; LANES]; D];
    let mut breaks: Vec<(SlotKind, u8)> = Vec::new();
    for k in 0..bs.reg_base.len() + bs.irr_neighbor.len() {
        let (m, base, j, r0, kind) = slot_lanes(bs, reg_intact, irr_intact, k);
        if m == 0 {
            continue;
        }
        if class.get(k + 2).is_none_or(|&c| c == GENERAL) {
            prefetch_slot::<D>(pw, bs, k + 2);
        }
        let s = slot::<D, I, B>(&p.x, &p.u, &me, m, base, j, r0, w);
        let mut cj = [[0.0; LANES]; 2];
        for l in 0..LANES {
            let [pj, qj] = p.coef[s.j[l]];
            cj[0][l] = pj;
            cj[1][l] = qj;
        }
        let vj = lanes_of(p.vol, &s.j, s.run);
        let uniform = uniform_weights(pw, class, k);
        let [ai, si, aj, sj] = match (uniform, s.run) {
            (Some(v), _) => v,
            (None, Some(b)) => both_weights_run::<D>(&wi, pw, b, &s.xi, &s.wr, &s.r0, &s.inv),
            (None, None) => {
                let (phi, n) = basis::<D>(&s.xi, &s.r0);
                let wj = gather::<D>(pw, &s.j, None);
                let (ai, si) = weights::<D>(&wi, &s.wr, &s.r0, &s.inv, &phi, &n);
                let (aj, sj) = weights::<D>(&wj, &s.wr, &s.r0, &s.inv, &phi, &n);
                [ai, si, aj, sj]
            }
        };
        let mut den = [0.0; LANES];
        let mut t = [0.0; LANES];
        for l in 0..LANES {
            let ylen = s.yy[l].sqrt();
            den[l] = ylen + s.r0[l];
            let (num, r0, d) = (s.num[l], s.r0[l], den[l]);
            // (t_ij + t_ji)·(|Y| + r0), each end with its own weights and state.
            let mut f = 0.0;
            f += ci[0][l] * ai[l] * d + si[l] * (num - r0 * ci[1][l] * d);
            f += cj[0][l] * aj[l] * d + sj[l] * (num - r0 * cj[1][l] * d);
            let tl = vj[l] * s.beta[l] * f / (d * ylen);
            t[l] = if s.act[l] && s.yy[l] > 0.0 { tl } else { 0.0 };
        }
        for c in 0..D {
            for l in 0..LANES {
                acc[c][l] += t[l] * s.y[c][l];
            }
        }
        if BREAK {
            let mut brk = 0u8;
            for l in 0..LANES {
                if !s.act[l] {
                    continue;
                }
                let (i, j) = (me.idx[l], s.j[l]);
                let (sa, sb) = (p.sc[i] as f64, p.sc[j] as f64);
                let sc = if MAXA && p.blk[i] != p.blk[j] {
                    sa.max(sb)
                } else {
                    sa.min(sb)
                };
                if exceeds(s.num[l], sc * (s.r0[l] * den[l])) {
                    brk |= 1 << l;
                }
            }
            if brk != 0 {
                breaks.push((kind, brk));
            }
        }
    }
    let mut broke = 0;
    for (kind, brk) in breaks {
        match kind {
            SlotKind::Regular(k) => reg_intact[k] &= !brk,
            SlotKind::Irregular(k) => irr_intact[k] &= !brk,
        }
        broke += brk.count_ones() as u64;
    }
    for l in 0..lanes {
        for c in 0..D {
            out[l * D + c] = acc[c][l];
        }
    }
    broke
}

/// True when this CPU runs the AVX2 build of the loops (the results are the same bits).
#[cfg(target_arch = "x86_64")]
#[inline]
fn avx2() -> bool {
    std::is_x86_feature_detected!("avx2")
}

/// [`dil_impl`] compiled with AVX2 enabled.
///
/// # Safety
///
/// The CPU must support AVX2 (`is_x86_feature_detected!("avx2")`). The body is safe
/// code: slices are indexed with bounds checks.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn dil_avx2<const D: usize, I: Infl, B: Beta>(
    x: &[&[f64]; D],
    u: &[&[f64]; D],
    vol: &[f64],
    pw: &WeightTable,
    bs: &BlockSlots,
    reg_intact: &[u8],
    irr_intact: &[u8],
    i0: usize,
    lanes: usize,
    w: W<I, B>,
) -> [[f64; 2]; LANES] {
    dil_impl::<D, I, B>(x, u, vol, pw, bs, reg_intact, irr_intact, i0, lanes, w)
}

/// [`force_impl`] compiled with AVX2 enabled.
///
/// # Safety
///
/// The CPU must support AVX2 (`is_x86_feature_detected!("avx2")`). The body is safe
/// code: slices are indexed with bounds checks.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn force_avx2<const D: usize, const MAXA: bool, const BREAK: bool, I: Infl, B: Beta>(
    p: &ForceInputs<D>,
    pw: &WeightTable,
    bs: &BlockSlots,
    reg_intact: &mut [u8],
    irr_intact: &mut [u8],
    i0: usize,
    lanes: usize,
    w: W<I, B>,
    out: &mut [f64],
) -> u64 {
    force_impl::<D, MAXA, BREAK, I, B>(p, pw, bs, reg_intact, irr_intact, i0, lanes, w, out)
}

/// (Σ Vβ a e, Σ Vβ s r0 e) per lane of one block (AVX2 build when the CPU has it).
#[allow(clippy::too_many_arguments)]
pub fn dil_block<const D: usize, I: Infl, B: Beta>(
    x: &[&[f64]; D],
    u: &[&[f64]; D],
    vol: &[f64],
    pw: &WeightTable,
    bs: &BlockSlots,
    reg_intact: &[u8],
    irr_intact: &[u8],
    i0: usize,
    lanes: usize,
    w: W<I, B>,
) -> [[f64; 2]; LANES] {
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        // SAFETY: the CPU has AVX2 (checked above), the only requirement of `dil_avx2`,
        // whose body is safe code.
        return unsafe {
            dil_avx2::<D, I, B>(x, u, vol, pw, bs, reg_intact, irr_intact, i0, lanes, w)
        };
    }
    dil_impl::<D, I, B>(x, u, vol, pw, bs, reg_intact, irr_intact, i0, lanes, w)
}

/// Force (and breaking) per lane of one block (AVX2 build when the CPU has it).
#[allow(clippy::too_many_arguments)]
pub fn force_block<const D: usize, const MAXA: bool, const BREAK: bool, I: Infl, B: Beta>(
    p: &ForceInputs<D>,
    pw: &WeightTable,
    bs: &BlockSlots,
    reg_intact: &mut [u8],
    irr_intact: &mut [u8],
    i0: usize,
    lanes: usize,
    w: W<I, B>,
    out: &mut [f64],
) -> u64 {
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        // SAFETY: the CPU has AVX2 (checked above), the only requirement of `force_avx2`,
        // whose body is safe code.
        return unsafe {
            force_avx2::<D, MAXA, BREAK, I, B>(p, pw, bs, reg_intact, irr_intact, i0, lanes, w, out)
        };
    }
    force_impl::<D, MAXA, BREAK, I, B>(p, pw, bs, reg_intact, irr_intact, i0, lanes, w, out)
}

/// The portable build whatever the CPU (for the tests comparing the builds).
#[doc(hidden)]
pub mod base {
    use super::*;

    #[allow(clippy::too_many_arguments)]
    pub fn dil_block<const D: usize, I: Infl, B: Beta>(
        x: &[&[f64]; D],
        u: &[&[f64]; D],
        vol: &[f64],
        pw: &WeightTable,
        bs: &BlockSlots,
        reg_intact: &[u8],
        irr_intact: &[u8],
        i0: usize,
        lanes: usize,
        w: W<I, B>,
    ) -> [[f64; 2]; LANES] {
        dil_impl::<D, I, B>(x, u, vol, pw, bs, reg_intact, irr_intact, i0, lanes, w)
    }

    #[allow(clippy::too_many_arguments)]
    pub fn force_block<const D: usize, const MAXA: bool, const BREAK: bool, I: Infl, B: Beta>(
        p: &ForceInputs<D>,
        pw: &WeightTable,
        bs: &BlockSlots,
        reg_intact: &mut [u8],
        irr_intact: &mut [u8],
        i0: usize,
        lanes: usize,
        w: W<I, B>,
        out: &mut [f64],
    ) -> u64 {
        force_impl::<D, MAXA, BREAK, I, B>(p, pw, bs, reg_intact, irr_intact, i0, lanes, w, out)
    }
}
