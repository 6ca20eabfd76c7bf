//! AVX-512 block loops: one slot (eight bonds, one per particle of the block) per vector,
//! no `sqrt` or division per bond. Regular slots read their neighbours with contiguous
//! masked loads (de-interleaved in registers), irregular ones with hardware gathers.
//!
//! The IEEE square root and division of the portable loops cost about half of their
//! cycles (they share one unpipelined divider). Here 1/|Y| comes from `vrsqrt14pd` and the
//! reciprocals from `vrcp14pd` (relative error < 2⁻¹⁴), each refined by two Newton steps
//! (error ≈ 2⁻⁵², a few ulp). The bond extension still comes from the exact form
//! e = (2ξ·η + η·η)/(|Y| + r0), so the error stays a few ulp of e itself (it is never a
//! difference of two nearly equal lengths), and the break test `num > s_c r0 (|Y| + r0)`
//! needs no reciprocal at all.
//!
//! Results agree with the [`super::portable`] loops to a few ulp (a unit test checks
//! 1e-12), are deterministic, and do not depend on the thread count: every lane sums its
//! particle's bonds in slot order, as the portable loops do.

// Every function here is `unsafe`: it needs a CPU with AVX-512 F/VL and FMA, which the
// caller checks (`super::simd`), and the loads need in-bounds indices, which the safe
// entry points of `super` check (slice lengths against the particle count). The helpers
// are inlined into the two `target_feature` entry points; each states its own contract
// in a `# Safety` section.
// Slots are parallel arrays (base, length, masks) walked by index.
#![allow(clippy::needless_range_loop)]

use super::portable::ForceInputs;
use super::{Beta, Infl, W};
use crate::bond_list::{BlockSlots, LANES};
use std::arch::x86_64::*;

/// ω(r0) r0 β(r0) of eight lengths.
/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]).
#[inline(always)]
unsafe fn weight<I: Infl, B: Beta>(w: W<I, B>, r0: __m512d) -> __m512d {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let iv = match w.i.vector_form() {
            InflForm::R0 => r0,
            InflForm::One => _mm512_set1_pd(1.0),
            InflForm::Lanes => {
                let mut a = [0.0f64; 8];
                _mm512_storeu_pd(a.as_mut_ptr(), r0);
                for v in a.iter_mut() {
                    *v = w.i.omega_r0(*v);
                }
                _mm512_loadu_pd(a.as_ptr())
            }
        };
        match w.b.vector_form() {
            None => iv,
            Some((c0, inv_a)) => {
                let beta = _mm512_min_pd(
                    _mm512_sub_pd(_mm512_set1_pd(c0), _mm512_mul_pd(r0, _mm512_set1_pd(inv_a))),
                    _mm512_set1_pd(1.0),
                );
                _mm512_mul_pd(iv, beta)
            }
        }
    }
}

/// How an influence function is evaluated on a vector of lengths.
pub enum InflForm {
    /// ω r0 = r0 (ω = 1).
    R0,
    /// ω r0 = 1 (ω = 1/r).
    One,
    /// Lane by lane with [`Infl::omega_r0`] (e.g. the Gaussian's `exp`).
    Lanes,
}

/// 1/√x to a few ulp: `vrsqrt14pd` and two Newton steps r ← r (3/2 − x r²/2).
/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]).
#[inline(always)]
unsafe fn rsqrt(x: __m512d) -> __m512d {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let hx = _mm512_mul_pd(x, _mm512_set1_pd(0.5));
        let c = _mm512_set1_pd(1.5);
        let mut r = _mm512_rsqrt14_pd(x);
        r = _mm512_mul_pd(r, _mm512_fnmadd_pd(_mm512_mul_pd(hx, r), r, c));
        r = _mm512_mul_pd(r, _mm512_fnmadd_pd(_mm512_mul_pd(hx, r), r, c));
        r
    }
}

/// 1/x to a few ulp: `vrcp14pd` and two Newton steps r ← r + r (1 − x r).
/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]).
#[inline(always)]
unsafe fn recip(x: __m512d) -> __m512d {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let one = _mm512_set1_pd(1.0);
        let mut r = _mm512_rcp14_pd(x);
        r = _mm512_fmadd_pd(r, _mm512_fnmadd_pd(x, r, one), r);
        r = _mm512_fmadd_pd(r, _mm512_fnmadd_pd(x, r, one), r);
        r
    }
}

/// Bit k of a lane mask spread to the element bits 2k, 2k + 1 of pair records.
const fn spread_to_pairs() -> [u16; 256] {
    let mut t = [0u16; 256];
    let mut m = 0;
    while m < 256 {
        let mut l = 0;
        while l < 8 {
            if m & (1 << l) != 0 {
                t[m] |= 0b11 << (2 * l);
            }
            l += 1;
        }
        m += 1;
    }
    t
}
const PAIR_MASK: [u16; 256] = spread_to_pairs();

/// Lane mask of the first `lanes` lanes.
#[inline(always)]
fn first_lanes(lanes: usize) -> u8 {
    if lanes >= LANES {
        0xff
    } else {
        ((1u32 << lanes) - 1) as u8
    }
}

/// Both halves of the pair records `p .. p + 8` at `a` (e.g. `[A, B]` coefficients;
/// lanes outside `m` are not read and come out 0).
/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]). For every lane k set in `m`, record `p + k` of
/// `a` is in bounds of the allocation `a` points into.
#[inline(always)]
unsafe fn load_pairs(a: *const [f64; 2], p: isize, m: u8) -> [__m512d; 2] {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let ptr = (a as *const f64).wrapping_offset(2 * p);
        let spread = PAIR_MASK[m as usize];
        let lo = _mm512_maskz_loadu_pd(spread as u8, ptr);
        let hi = _mm512_maskz_loadu_pd((spread >> 8) as u8, ptr.wrapping_add(8));
        let even = _mm512_set_epi64(14, 12, 10, 8, 6, 4, 2, 0);
        let odd = _mm512_set_epi64(15, 13, 11, 9, 7, 5, 3, 1);
        [
            _mm512_permutex2var_pd(lo, even, hi),
            _mm512_permutex2var_pd(lo, odd, hi),
        ]
    }
}

/// Components `p .. p + 8` of a structure-of-arrays field (lanes outside `m` not read, 0).
/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]). For every lane k set in `m`, `p + k` is an index
/// in bounds of every slice of `a`.
#[inline(always)]
unsafe fn load_comps<const D: usize>(a: &[&[f64]; D], p: isize, m: u8) -> [__m512d; D] {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let mut o = [_mm512_setzero_pd(); D];
        for c in 0..D {
            o[c] = _mm512_maskz_loadu_pd(m, a[c].as_ptr().wrapping_offset(p));
        }
        o
    }
}

/// Components of particles `idx` of a structure-of-arrays field (lanes outside `m`: 0).
/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]). For every lane set in `m`, its index in `idx`
/// is in bounds of every slice of `a`.
#[inline(always)]
unsafe fn gather_comps<const D: usize>(a: &[&[f64]; D], idx: __m256i, m: u8) -> [__m512d; D] {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let mut o = [_mm512_setzero_pd(); D];
        for c in 0..D {
            o[c] = _mm512_mask_i32gather_pd::<8>(_mm512_setzero_pd(), m, idx, a[c].as_ptr());
        }
        o
    }
}

/// Both halves of the pair records `idx` of `a` (lanes outside `m` are 0).
/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]). For every lane set in `m`, its index in `idx`
/// is in bounds of `a`.
#[inline(always)]
unsafe fn gather_pairs(a: &[[f64; 2]], idx: __m256i, m: u8) -> [__m512d; 2] {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let first = _mm256_slli_epi32::<1>(idx);
        let second = _mm256_add_epi32(first, _mm256_set1_epi32(1));
        let base = a.as_ptr() as *const f64;
        let zero = _mm512_setzero_pd();
        [
            _mm512_mask_i32gather_pd::<8>(zero, m, first, base),
            _mm512_mask_i32gather_pd::<8>(zero, m, second, base),
        ]
    }
}

/// Bond geometry of eight bonds from the neighbour records: per component Y = ξ + η, and
/// num = 2ξ·η + η·η, |Y|².
struct Geometry<const D: usize> {
    y: [__m512d; D],
    num: __m512d,
    yy: __m512d,
}

/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]).
#[inline(always)]
unsafe fn geometry<const D: usize>(
    xj: &[__m512d; D],
    uj: &[__m512d; D],
    xi: &[__m512d; D],
    ui: &[__m512d; D],
) -> Geometry<D> {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let zero = _mm512_setzero_pd();
        let mut y = [zero; D];
        let (mut xe, mut ee, mut yy) = (zero, zero, zero);
        for c in 0..D {
            let a = _mm512_sub_pd(xj[c], xi[c]);
            let e = _mm512_sub_pd(uj[c], ui[c]);
            y[c] = _mm512_add_pd(a, e);
            xe = _mm512_fmadd_pd(a, e, xe);
            ee = _mm512_fmadd_pd(e, e, ee);
            yy = _mm512_fmadd_pd(y[c], y[c], yy);
        }
        let num = _mm512_fmadd_pd(_mm512_set1_pd(2.0), xe, ee);
        Geometry { y, num, yy }
    }
}

/// |Y| (0 where |Y|² = 0) and 1/|Y| (unused there).
/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]).
#[inline(always)]
unsafe fn length_and_inverse(yy: __m512d) -> (__m512d, __m512d, __mmask8) {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let positive = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(yy, _mm512_setzero_pd());
        let rs = rsqrt(yy);
        (_mm512_maskz_mul_pd(positive, yy, rs), rs, positive)
    }
}

/// Neighbour data of one slot: lane mask, X_j, u_j, V_j, r0, ωr0β, and the neighbour
/// indices (regular slots: `None`, read contiguously from `base`).
struct Neighbors<const D: usize> {
    xj: [__m512d; D],
    uj: [__m512d; D],
    vj: __m512d,
    r0: __m512d,
    wr0: __m512d,
    at: Where,
}

#[derive(Clone, Copy)]
enum Where {
    Base(isize),
    Index(__m256i),
}

/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]). For every lane k set in `m`, `base + k` is an
/// index in bounds of `vol` and of every slice of `x` and `u`.
#[inline(always)]
unsafe fn regular<const D: usize, I: Infl, B: Beta>(
    x: &[&[f64]; D],
    u: &[&[f64]; D],
    vol: &[f64],
    base: i32,
    r0: f32,
    m: u8,
    w: W<I, B>,
) -> Neighbors<D> {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let base = base as isize;
        let r0 = r0 as f64;
        Neighbors {
            xj: load_comps::<D>(x, base, m),
            uj: load_comps::<D>(u, base, m),
            vj: _mm512_maskz_loadu_pd(m, vol.as_ptr().wrapping_offset(base)),
            r0: _mm512_set1_pd(r0),
            wr0: _mm512_set1_pd(w.wr0(r0)),
            at: Where::Base(base),
        }
    }
}

/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]). For every lane set in `m`, its neighbour in
/// `nb` is in bounds of `vol` and of every slice of `x` and `u`.
#[inline(always)]
unsafe fn irregular<const D: usize, I: Infl, B: Beta>(
    x: &[&[f64]; D],
    u: &[&[f64]; D],
    vol: &[f64],
    nb: &[u32; LANES],
    len: &[f32; LANES],
    m: u8,
    w: W<I, B>,
) -> Neighbors<D> {
    // SAFETY: the contract of this function (`# Safety`).
    unsafe {
        let idx = _mm256_loadu_si256(nb.as_ptr() as *const __m256i);
        let r0 = _mm512_cvtps_pd(_mm256_loadu_ps(len.as_ptr()));
        Neighbors {
            xj: gather_comps::<D>(x, idx, m),
            uj: gather_comps::<D>(u, idx, m),
            vj: _mm512_mask_i32gather_pd::<8>(_mm512_setzero_pd(), m, idx, vol.as_ptr()),
            r0,
            wr0: weight(w, r0),
            at: Where::Index(idx),
        }
    }
}

/// Σ_intact V_j β ωr0 e per lane of one block (see [`super::portable::dil_block`]).
///
/// # Safety
///
/// The CPU supports AVX-512 F, AVX-512 VL and FMA ([`super::simd`]); `s`, `reg_intact`
/// and `irr_intact` are block `i0 / LANES` of a [`crate::bond_list::BondList`] of N
/// particles (its intact masks ⊆ its present masks, so every lane set in a mask names a
/// neighbour < N); every slice of `x` and `u`, and `vol`, holds at least N values;
/// `lanes <= LANES` and `i0 + lanes <= N`.
#[target_feature(enable = "avx512f,avx512vl,fma")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn dil_block<const D: usize, I: Infl, B: Beta>(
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
    // SAFETY: the contract above. Loads touch only lanes in their masks: the block's own
    // lanes i0 + lane < N, regular slots' j = base + lane < N where present, irregular
    // slots' neighbours < N, all within the lengths the caller guarantees.
    unsafe {
        let own = first_lanes(lanes);
        let xi = load_comps::<D>(x, i0 as isize, own);
        let ui = load_comps::<D>(u, i0 as isize, own);
        let mut acc = _mm512_setzero_pd();
        let mut add = |nbr: Neighbors<D>, m: u8| {
            let g = geometry::<D>(&nbr.xj, &nbr.uj, &xi, &ui);
            let (ylen, _, _) = length_and_inverse(g.yy);
            let e = _mm512_mul_pd(g.num, recip(_mm512_add_pd(ylen, nbr.r0)));
            let t = _mm512_mul_pd(_mm512_mul_pd(nbr.vj, nbr.wr0), e);
            acc = _mm512_mask_add_pd(acc, m, acc, t);
        };
        for k in 0..s.reg_base.len() {
            let m = reg_intact[k];
            if m != 0 {
                add(
                    regular::<D, I, B>(x, u, vol, s.reg_base[k], s.reg_r0[k], m, w),
                    m,
                );
            }
        }
        for k in 0..s.irr_neighbor.len() {
            let m = irr_intact[k];
            if m != 0 {
                let nbr = irregular::<D, I, B>(x, u, vol, &s.irr_neighbor[k], &s.irr_r0[k], m, w);
                add(nbr, m);
            }
        }
        let mut out = [0.0; LANES];
        _mm512_storeu_pd(out.as_mut_ptr(), acc);
        out
    }
}

/// Force per lane of one block and (with `BREAK`) bond breaking (see
/// [`super::portable::force_block`]).
///
/// # Safety
///
/// As for [`dil_block`] with `p.x`, `p.u` and `p.vol`; besides, `p.coef` holds at least
/// N records, and `p.sc` (with `BREAK`) and `p.blk` (with `BREAK` or `MAXA`) at least N
/// values; `out` holds at least `lanes · D` values.
#[target_feature(enable = "avx512f,avx512vl,fma")]
#[allow(clippy::too_many_arguments)]
pub unsafe fn force_block<const D: usize, const MAXA: bool, const BREAK: bool, I: Infl, B: Beta>(
    p: &ForceInputs<D>,
    s: &BlockSlots,
    reg_intact: &mut [u8],
    irr_intact: &mut [u8],
    i0: usize,
    lanes: usize,
    w: W<I, B>,
    out: &mut [f64],
) -> u64 {
    // SAFETY: the contract above. Loads touch only lanes in their masks: the block's own
    // lanes i0 + lane < N, regular slots' j = base + lane < N where present, irregular
    // slots' neighbours < N, all within the lengths the caller guarantees.
    unsafe {
        let own = first_lanes(lanes);
        let zero = _mm512_setzero_pd();
        let xi = load_comps::<D>(&p.x, i0 as isize, own);
        let ui = load_comps::<D>(&p.u, i0 as isize, own);
        let [ai, bi] = load_pairs(p.coef.as_ptr(), i0 as isize, own);
        // Critical stretches and blocks are read only when breaking (`sc` may be empty).
        let (sci, bli) = if BREAK {
            (
                _mm512_cvtps_pd(_mm256_maskz_loadu_ps(own, p.sc.as_ptr().add(i0))),
                _mm256_maskz_loadu_epi32(own, p.blk.as_ptr().add(i0) as *const i32),
            )
        } else {
            (zero, _mm256_setzero_si256())
        };
        let mut acc = [zero; D];
        let mut broke = 0u64;
        // Adds the slot's force to `acc`; returns the lanes that break.
        let mut slot = |nbr: Neighbors<D>, m: u8| -> u8 {
            let g = geometry::<D>(&nbr.xj, &nbr.uj, &xi, &ui);
            let (aj, bj, scj, blj) = match nbr.at {
                Where::Base(base) => {
                    let [aj, bj] = load_pairs(p.coef.as_ptr(), base, m);
                    let scj = if BREAK {
                        _mm256_maskz_loadu_ps(m, p.sc.as_ptr().wrapping_offset(base))
                    } else {
                        _mm256_setzero_ps()
                    };
                    let blj = if MAXA {
                        _mm256_maskz_loadu_epi32(
                            m,
                            p.blk.as_ptr().wrapping_offset(base) as *const i32,
                        )
                    } else {
                        _mm256_setzero_si256()
                    };
                    (aj, bj, scj, blj)
                }
                Where::Index(idx) => {
                    let [aj, bj] = gather_pairs(p.coef, idx, m);
                    let scj = if BREAK {
                        _mm256_mmask_i32gather_ps::<4>(_mm256_setzero_ps(), m, idx, p.sc.as_ptr())
                    } else {
                        _mm256_setzero_ps()
                    };
                    let blj = if MAXA {
                        _mm256_mmask_i32gather_epi32::<4>(
                            _mm256_setzero_si256(),
                            m,
                            idx,
                            p.blk.as_ptr() as *const i32,
                        )
                    } else {
                        _mm256_setzero_si256()
                    };
                    (aj, bj, scj, blj)
                }
            };
            let (ylen, rs, positive) = length_and_inverse(g.yy);
            let den = _mm512_add_pd(ylen, nbr.r0);
            let r0den = _mm512_mul_pd(nbr.r0, den);
            // t = V β ω r0 [(A_i + A_j) + (B_i + B_j) e/r0] / |Y|, applied to Y.
            let stretch = _mm512_mul_pd(g.num, recip(r0den));
            let t = _mm512_mul_pd(
                _mm512_mul_pd(_mm512_mul_pd(nbr.vj, nbr.wr0), rs),
                _mm512_fmadd_pd(_mm512_add_pd(bi, bj), stretch, _mm512_add_pd(ai, aj)),
            );
            let apply = m & positive;
            for c in 0..D {
                acc[c] = _mm512_mask3_fmadd_pd(t, g.y[c], acc[c], apply);
            }
            if !BREAK {
                return 0;
            }
            let scj = _mm512_cvtps_pd(scj);
            let sc = if MAXA {
                let across = _mm256_cmpneq_epi32_mask(blj, bli);
                _mm512_mask_blend_pd(across, _mm512_min_pd(sci, scj), _mm512_max_pd(sci, scj))
            } else {
                _mm512_min_pd(sci, scj)
            };
            // Stretch e/r0 = num/(r0 (|Y| + r0)) > s_c; a NaN state breaks too.
            _mm512_mask_cmp_pd_mask::<_CMP_NLE_UQ>(m, g.num, _mm512_mul_pd(sc, r0den))
        };
        for k in 0..s.reg_base.len() {
            let m = reg_intact[k];
            if m != 0 {
                let brk = slot(
                    regular::<D, I, B>(&p.x, &p.u, p.vol, s.reg_base[k], s.reg_r0[k], m, w),
                    m,
                );
                reg_intact[k] &= !brk;
                broke += brk.count_ones() as u64;
            }
        }
        for k in 0..s.irr_neighbor.len() {
            let m = irr_intact[k];
            if m != 0 {
                let nbr =
                    irregular::<D, I, B>(&p.x, &p.u, p.vol, &s.irr_neighbor[k], &s.irr_r0[k], m, w);
                let brk = slot(nbr, m);
                irr_intact[k] &= !brk;
                broke += brk.count_ones() as u64;
            }
        }
        let mut lanes_out = [[0.0; LANES]; D];
        for c in 0..D {
            _mm512_storeu_pd(lanes_out[c].as_mut_ptr(), acc[c]);
        }
        for l in 0..lanes {
            for c in 0..D {
                out[l * D + c] = lanes_out[c][l];
            }
        }
        broke
    }
}
