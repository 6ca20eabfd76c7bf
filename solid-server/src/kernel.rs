//! The model's hot kernels on the compact [`BondList`]: 2D and 3D LPS, any influence
//! function, optional LAMMPS partial volume, per-particle materials.
//!
//! Per step there are two passes over the bonds, both gathers (particle i writes only its
//! own outputs, sums in CSR order), so results are bit-identical for any thread count:
//!
//! 1. [`dilatation_and_coefficients`]: θ_i = (d/m_i) Σ_intact V_j β ωr0 e, then the
//!    per-particle force coefficients (computed once per step) A_i = (d ψ_i − c_d μ θ_i/d)/m_i,
//!    B_i = c_d μ/m_i, ψ_i = κθ_i − αp_i − τΔT_i (τ = 3Kα_T in 3D and plane strain,
//!    2κ'α_T in plane stress);
//! 2. [`force_and_break`]: f_i = Σ_intact V_j β ω [(A_i + A_j) r0 + (B_i + B_j) e] Y/|Y| (+ body
//!    force), then the bond breaks if its stretch e/r0 of this same state exceeds
//!    s_c = min(s_i, s_j) (or max across blocks with `interface = "stronger"`).
//!
//! With e = num/(|Y| + r0), num = 2ξ·η + η·η, each pass costs one sqrt and one division
//! per bond: the force term is V β (ω r0) [(A_i+A_j) r0 (|Y|+r0) + (B_i+B_j) num] /
//! (r0 (|Y|+r0) |Y|) and the break test is num > s_c r0 (|Y|+r0). ω and β are recomputed
//! from the stored f32 r0 (no per-bond weight array).

use crate::config::Influence;
use crate::damage::par_for_each_family;
use crate::neighbors::BondList;
use rayon::prelude::*;

/// Particles per parallel task (fixed: the schedule never affects results anyway).
pub(crate) const CHUNK: usize = 256;

/// ω(r0)·r0·β(r0) settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightFn {
    /// Influence function.
    pub influence: Influence,
    /// Horizon δ, m.
    pub horizon: f64,
    /// Lattice spacing a for the LAMMPS partial volume, or `None` (β = 1).
    pub beta_spacing: Option<f64>,
}

impl WeightFn {
    /// β(r0): 1 if r0 < δ − a/2, (δ + a/2 − r0)/a within a/2 of the horizon (LAMMPS).
    pub fn beta(&self, r0: f64) -> f64 {
        match self.beta_spacing {
            None => 1.0,
            Some(a) => Lammps::new(self.horizon, a).beta(r0),
        }
    }

    /// ω(r0)·r0·β(r0) (no volume).
    pub fn wr0(&self, r0: f64) -> f64 {
        self.influence.eval(r0, self.horizon) * r0 * self.beta(r0)
    }
}

pub(crate) trait Infl: Copy + Send + Sync {
    fn omega_r0(&self, r0: f64) -> f64;
}
pub(crate) trait Beta: Copy + Send + Sync {
    fn beta(&self, r0: f64) -> f64;
}
#[derive(Clone, Copy)]
pub(crate) struct One;
impl Infl for One {
    #[inline(always)]
    fn omega_r0(&self, r0: f64) -> f64 {
        r0
    }
}
#[derive(Clone, Copy)]
pub(crate) struct Inv;
impl Infl for Inv {
    #[inline(always)]
    fn omega_r0(&self, _r0: f64) -> f64 {
        1.0
    }
}
#[derive(Clone, Copy)]
pub(crate) struct Gauss {
    inv_d2: f64,
}
impl Infl for Gauss {
    #[inline(always)]
    fn omega_r0(&self, r0: f64) -> f64 {
        r0 * (-(r0 * r0) * self.inv_d2).exp()
    }
}
#[derive(Clone, Copy)]
pub(crate) struct NoBeta;
impl Beta for NoBeta {
    #[inline(always)]
    fn beta(&self, _r0: f64) -> f64 {
        1.0
    }
}
#[derive(Clone, Copy)]
pub(crate) struct Lammps {
    c0: f64,
    inv_a: f64,
}
impl Lammps {
    fn new(horizon: f64, a: f64) -> Self {
        Lammps {
            c0: (horizon + 0.5 * a) / a,
            inv_a: 1.0 / a,
        }
    }
}
impl Beta for Lammps {
    #[inline(always)]
    fn beta(&self, r0: f64) -> f64 {
        (self.c0 - r0 * self.inv_a).min(1.0)
    }
}
#[derive(Clone, Copy)]
pub(crate) struct W<I, B> {
    i: I,
    b: B,
}
impl<I: Infl, B: Beta> W<I, B> {
    #[inline(always)]
    fn wr0(&self, r0: f64) -> f64 {
        self.i.omega_r0(r0) * self.b.beta(r0)
    }
}

/// Expands `$body` with `$w` bound to the concrete weight type of `$wf` (6 variants).
macro_rules! with_weight {
    ($wf:expr, $w:ident => $body:expr) => {{
        let wf: WeightFn = $wf;
        let gauss = Gauss {
            inv_d2: 1.0 / (wf.horizon * wf.horizon),
        };
        match (wf.influence, wf.beta_spacing) {
            (Influence::One, None) => {
                let $w = W { i: One, b: NoBeta };
                $body
            }
            (Influence::InverseDistance, None) => {
                let $w = W { i: Inv, b: NoBeta };
                $body
            }
            (Influence::Gaussian, None) => {
                let $w = W {
                    i: gauss,
                    b: NoBeta,
                };
                $body
            }
            (Influence::One, Some(a)) => {
                let $w = W {
                    i: One,
                    b: Lammps::new(wf.horizon, a),
                };
                $body
            }
            (Influence::InverseDistance, Some(a)) => {
                let $w = W {
                    i: Inv,
                    b: Lammps::new(wf.horizon, a),
                };
                $body
            }
            (Influence::Gaussian, Some(a)) => {
                let $w = W {
                    i: gauss,
                    b: Lammps::new(wf.horizon, a),
                };
                $body
            }
        }
    }};
}

/// Material constants of one block for the force state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockMaterial {
    /// κ of the d-dimensional model (κ' in 2D, K in 3D), Pa.
    pub kappa: f64,
    /// μ, Pa.
    pub mu: f64,
    /// Pore-pressure coefficient (α, or α' in plane stress).
    pub alpha: f64,
    /// Thermal coefficient τ (ψ = κθ − αp − τΔT), Pa/K.
    pub tau: f64,
    /// Density, kg/m^3.
    pub density: f64,
}

/// Reference data shared by the kernels.
#[derive(Clone, Copy)]
pub struct Ctx<'a> {
    /// Dimension (2 or 3).
    pub dim: usize,
    /// Reference positions, `dim` per particle.
    pub positions: &'a [f64],
    /// Volumes.
    pub volumes: &'a [f64],
    /// Block id per particle.
    pub block: &'a [u32],
    /// Weight settings.
    pub weight: WeightFn,
    /// Materials by block id.
    pub materials: &'a [BlockMaterial],
    /// Weighted volume m per particle.
    pub m: &'a [f64],
}

/// Deformed-state geometry of bond i→j: (Y, num = 2ξ·η + η·η, |Y|²). Exactly antisymmetric.
#[inline(always)]
fn bond_state<const D: usize>(
    x: &[f64],
    u: &[f64],
    xi: &[f64; D],
    ui: &[f64; D],
    j: usize,
) -> ([f64; D], f64, f64) {
    debug_assert!(j * D + D <= x.len() && j * D + D <= u.len());
    let mut y = [0.0; D];
    let (mut xe, mut ee, mut yy) = (0.0, 0.0, 0.0);
    for k in 0..D {
        // SAFETY: j < N (CSR neighbour indices are particle indices), checked in debug.
        let (xj, uj) = unsafe { (*x.get_unchecked(j * D + k), *u.get_unchecked(j * D + k)) };
        let a = xj - xi[k];
        let e = uj - ui[k];
        y[k] = a + e;
        xe += a * e;
        ee += e * e;
        yy += y[k] * y[k];
    }
    (y, 2.0 * xe + ee, yy)
}

#[inline(always)]
fn load<const D: usize>(a: &[f64], i: usize) -> [f64; D] {
    let mut o = [0.0; D];
    o.copy_from_slice(&a[i * D..i * D + D]);
    o
}

/// Weighted volume m_i = Σ_all V_j β ω |ξ|² (initial family; |ξ| exact from the positions,
/// ω and β from the stored f32 length, consistent with the kernels so that θ is exact for
/// homogeneous strain at interior sites).
pub fn weighted_volume(c: &Ctx, bonds: &BondList, m_out: &mut [f64]) {
    let d = c.dim;
    let wf = c.weight;
    m_out
        .par_iter_mut()
        .with_min_len(CHUNK)
        .enumerate()
        .for_each(|(i, m)| {
            let mut s = 0.0;
            for b in bonds.range(i) {
                let j = bonds.neighbor[b] as usize;
                let r0f = bonds.r0(b);
                let mut d2 = 0.0;
                for k in 0..d {
                    let t = c.positions[j * d + k] - c.positions[i * d + k];
                    d2 += t * t;
                }
                s += c.volumes[j] * wf.wr0(r0f) / r0f * d2;
            }
            *m = s;
        });
}

/// Pass 1: dilatation θ and force coefficients `coef[i] = [A_i, B_i]` for every particle.
#[allow(clippy::too_many_arguments)]
pub fn dilatation_and_coefficients(
    c: &Ctx,
    bonds: &BondList,
    u: &[f64],
    pressure: &[f64],
    dtemp: Option<&[f64]>,
    theta: &mut [f64],
    coef: &mut [[f64; 2]],
) {
    with_weight!(c.weight, w => match c.dim {
        2 => dil_d::<2, _, _>(c, bonds, u, pressure, dtemp, theta, coef, w),
        3 => dil_d::<3, _, _>(c, bonds, u, pressure, dtemp, theta, coef, w),
        d => panic!("unsupported dimension {d}"),
    })
}

#[allow(clippy::too_many_arguments)]
fn dil_d<const D: usize, I: Infl, B: Beta>(
    c: &Ctx,
    bonds: &BondList,
    u: &[f64],
    pressure: &[f64],
    dtemp: Option<&[f64]>,
    theta: &mut [f64],
    coef: &mut [[f64; 2]],
    w: W<I, B>,
) {
    let (x, vol) = (c.positions, c.volumes);
    let (off, nb, len) = (&bonds.offsets[..], &bonds.neighbor[..], &bonds.length[..]);
    let d = D as f64;
    let cd = if D == 2 { 8.0 } else { 15.0 };
    theta
        .par_chunks_mut(CHUNK)
        .zip(coef.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(ch, (th_c, co_c))| {
            let base = ch * CHUNK;
            for (k, (th, co)) in th_c.iter_mut().zip(co_c.iter_mut()).enumerate() {
                let i = base + k;
                let mi = c.m[i];
                if mi <= 0.0 {
                    *th = 0.0;
                    *co = [0.0, 0.0];
                    continue;
                }
                let xi = load::<D>(x, i);
                let ui = load::<D>(u, i);
                let (b0, b1) = (off[i], off[i + 1]);
                let s = if simd() {
                    // SAFETY: the CPU supports the features (checked by `simd`).
                    unsafe {
                        dil_family_simd::<D, I, B>(
                            x,
                            u,
                            vol,
                            &nb[b0..b1],
                            &len[b0..b1],
                            &xi,
                            &ui,
                            w,
                        )
                    }
                } else {
                    dil_family::<D, I, B>(x, u, vol, &nb[b0..b1], &len[b0..b1], &xi, &ui, w)
                };
                let t = d * s / mi;
                let mat = &c.materials[c.block[i] as usize];
                let dt = dtemp.map_or(0.0, |a| a[i]);
                let psi = mat.kappa * t - mat.alpha * pressure[i] - mat.tau * dt;
                *th = t;
                *co = [(d * psi - cd * mat.mu * t / d) / mi, cd * mat.mu / mi];
            }
        });
}

/// `num > limit`, true also when `num` is NaN (a non-finite state breaks the bond).
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn exceeds(num: f64, limit: f64) -> bool {
    !(num <= limit)
}

/// Bonds per lane block of the family loops: the per-bond arithmetic (sqrt, division)
/// runs on `LANES` independent bonds so the compiler can vectorise it; each lane keeps its
/// own partial sum and the lanes are combined in a fixed order, so the result depends only
/// on the family, never on the thread count.
const LANES: usize = 8;

#[inline(always)]
fn lane_sum(a: [f64; LANES]) -> f64 {
    ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
}

/// Σ_intact V_j β ωr0 e over one family.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn dil_family<const D: usize, I: Infl, B: Beta>(
    x: &[f64],
    u: &[f64],
    vol: &[f64],
    nb: &[u32],
    len: &[f32],
    xi: &[f64; D],
    ui: &[f64; D],
    w: W<I, B>,
) -> f64 {
    let mut acc = [0.0f64; LANES];
    let nfull = nb.len() / LANES * LANES;
    let mut k = 0;
    while k < nfull {
        let (mut xj, mut uj) = ([[0.0; LANES]; D], [[0.0; LANES]; D]);
        let (mut r0, mut wv) = ([0.0; LANES], [0.0; LANES]);
        for l in 0..LANES {
            // SAFETY: k + l < nfull ≤ len; j < N (CSR neighbour indices).
            let (j, lf) = unsafe { (*nb.get_unchecked(k + l) as usize, *len.get_unchecked(k + l)) };
            debug_assert!(j * D + D <= x.len());
            for c in 0..D {
                // SAFETY: j < N.
                unsafe {
                    xj[c][l] = *x.get_unchecked(j * D + c);
                    uj[c][l] = *u.get_unchecked(j * D + c);
                }
            }
            r0[l] = lf.abs() as f64;
            // SAFETY: j < N.
            let vj = unsafe { *vol.get_unchecked(j) };
            wv[l] = if lf > 0.0 { vj } else { 0.0 };
        }
        for l in 0..LANES {
            let (mut xe, mut ee, mut yy) = (0.0, 0.0, 0.0);
            for c in 0..D {
                let a = xj[c][l] - xi[c];
                let e = uj[c][l] - ui[c];
                let y = a + e;
                xe += a * e;
                ee += e * e;
                yy += y * y;
            }
            let num = 2.0 * xe + ee;
            let e = num / (yy.sqrt() + r0[l]);
            acc[l] += wv[l] * w.wr0(r0[l]) * e;
        }
        k += LANES;
    }
    let mut rest = 0.0;
    for (&j, &lf) in nb[nfull..].iter().zip(&len[nfull..]) {
        if lf > 0.0 {
            let j = j as usize;
            let r0 = lf as f64;
            let (_, nm, y2) = bond_state::<D>(x, u, xi, ui, j);
            rest += vol[j] * w.wr0(r0) * (nm / (y2.sqrt() + r0));
        }
    }
    lane_sum(acc) + rest
}

/// Force of one family and its breaking (`fam` = the family's f32 lengths, updated).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn force_family<const D: usize, const MAXA: bool, I: Infl, B: Beta>(
    x: &[f64],
    u: &[f64],
    vol: &[f64],
    blk: &[u32],
    coef: &[[f64; 2]],
    sc: &[f32],
    nb: &[u32],
    fam: &mut [f32],
    xi: &[f64; D],
    ui: &[f64; D],
    ai: f64,
    bi: f64,
    sci: f64,
    bli: u32,
    w: W<I, B>,
) -> ([f64; D], u64) {
    let mut acc = [[0.0f64; LANES]; D];
    let mut broke = 0u64;
    let nfull = nb.len() / LANES * LANES;
    let mut k = 0;
    while k < nfull {
        let (mut xj, mut uj) = ([[0.0; LANES]; D], [[0.0; LANES]; D]);
        let (mut r0, mut wv) = ([0.0; LANES], [0.0; LANES]);
        let (mut asum, mut bsum, mut s) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
        for l in 0..LANES {
            // SAFETY: k + l < nfull ≤ len; j < N (CSR neighbour indices).
            let (j, lf) = unsafe { (*nb.get_unchecked(k + l) as usize, *fam.get_unchecked(k + l)) };
            debug_assert!(j * D + D <= x.len() && j < coef.len());
            for c in 0..D {
                // SAFETY: j < N.
                unsafe {
                    xj[c][l] = *x.get_unchecked(j * D + c);
                    uj[c][l] = *u.get_unchecked(j * D + c);
                }
            }
            r0[l] = lf.abs() as f64;
            // SAFETY: j < N.
            let ([aj, bj], vj, scj) = unsafe {
                (
                    *coef.get_unchecked(j),
                    *vol.get_unchecked(j),
                    *sc.get_unchecked(j) as f64,
                )
            };
            wv[l] = if lf > 0.0 { vj } else { 0.0 };
            asum[l] = ai + aj;
            bsum[l] = bi + bj;
            s[l] = if MAXA && unsafe { *blk.get_unchecked(j) } != bli {
                sci.max(scj)
            } else {
                sci.min(scj)
            };
        }
        let mut y = [[0.0; LANES]; D];
        let (mut num, mut yy) = ([0.0; LANES], [0.0; LANES]);
        for l in 0..LANES {
            let (mut xe, mut ee, mut y2) = (0.0, 0.0, 0.0);
            for c in 0..D {
                let a = xj[c][l] - xi[c];
                let e = uj[c][l] - ui[c];
                y[c][l] = a + e;
                xe += a * e;
                ee += e * e;
                y2 += y[c][l] * y[c][l];
            }
            num[l] = 2.0 * xe + ee;
            yy[l] = y2;
        }
        let mut brk = [false; LANES];
        for l in 0..LANES {
            let ylen = yy[l].sqrt();
            let den = ylen + r0[l];
            let q = wv[l] * w.wr0(r0[l]) / (r0[l] * den * ylen);
            let t = q * (asum[l] * r0[l] * den + bsum[l] * num[l]);
            let t = if yy[l] > 0.0 { t } else { 0.0 };
            for c in 0..D {
                acc[c][l] += t * y[c][l];
            }
            // Stretch e/r0 = num/(r0 (|Y| + r0)); a NaN state breaks too.
            brk[l] = wv[l] > 0.0 && exceeds(num[l], s[l] * r0[l] * den);
        }
        for l in 0..LANES {
            if brk[l] {
                fam[k + l] = -fam[k + l];
                broke += 1;
            }
        }
        k += LANES;
    }
    let mut rest = [0.0; D];
    for (l, &j) in fam[nfull..].iter_mut().zip(&nb[nfull..]) {
        if *l > 0.0 {
            let j = j as usize;
            let r0 = *l as f64;
            let (y, num, yy) = bond_state::<D>(x, u, xi, ui, j);
            let ylen = yy.sqrt();
            let den = ylen + r0;
            let [aj, bj] = coef[j];
            if yy > 0.0 {
                let q = vol[j] * w.wr0(r0) / (r0 * den * ylen);
                let t = q * ((ai + aj) * r0 * den + (bi + bj) * num);
                for c in 0..D {
                    rest[c] += t * y[c];
                }
            }
            let scj = sc[j] as f64;
            let s = if MAXA && blk[j] != bli {
                sci.max(scj)
            } else {
                sci.min(scj)
            };
            if exceeds(num, s * r0 * den) {
                *l = -*l;
                broke += 1;
            }
        }
    }
    let mut out = [0.0; D];
    for c in 0..D {
        out[c] = lane_sum(acc[c]) + rest[c];
    }
    (out, broke)
}

/// True when the family loops may use the wider vector instructions of this CPU. The
/// arithmetic is the same IEEE operations in the same order either way (Rust never fuses
/// a·b + c), so results are bit-identical with and without them.
#[inline]
fn simd() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn dil_family_simd<const D: usize, I: Infl, B: Beta>(
    x: &[f64],
    u: &[f64],
    vol: &[f64],
    nb: &[u32],
    len: &[f32],
    xi: &[f64; D],
    ui: &[f64; D],
    w: W<I, B>,
) -> f64 {
    dil_family::<D, I, B>(x, u, vol, nb, len, xi, ui, w)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn force_family_simd<const D: usize, const MAXA: bool, I: Infl, B: Beta>(
    x: &[f64],
    u: &[f64],
    vol: &[f64],
    blk: &[u32],
    coef: &[[f64; 2]],
    sc: &[f32],
    nb: &[u32],
    fam: &mut [f32],
    xi: &[f64; D],
    ui: &[f64; D],
    ai: f64,
    bi: f64,
    sci: f64,
    bli: u32,
    w: W<I, B>,
) -> ([f64; D], u64) {
    force_family::<D, MAXA, I, B>(
        x, u, vol, blk, coef, sc, nb, fam, xi, ui, ai, bi, sci, bli, w,
    )
}

/// Critical stretch of a bond from its end values: min (same block, or `interface =
/// "weaker"`), max (`stronger` across blocks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StretchRule {
    /// min(s_i, s_j) always.
    Min,
    /// min within a block, max across blocks.
    MaxAcross,
}

/// Pass 2: force density (plus `body`, N/m^3, `dim` per particle, if given) and bond
/// breaking. Returns the number of directed bonds newly broken.
#[allow(clippy::too_many_arguments)]
pub fn force_and_break(
    c: &Ctx,
    bonds: &mut BondList,
    u: &[f64],
    coef: &[[f64; 2]],
    sc: &[f32],
    rule: StretchRule,
    body: Option<&[f64]>,
    f_out: &mut [f64],
) -> u64 {
    with_weight!(c.weight, w => match (c.dim, rule) {
        (2, StretchRule::Min) => force_d::<2, false, _, _>(c, bonds, u, coef, sc, body, f_out, w),
        (3, StretchRule::Min) => force_d::<3, false, _, _>(c, bonds, u, coef, sc, body, f_out, w),
        (2, StretchRule::MaxAcross) => force_d::<2, true, _, _>(c, bonds, u, coef, sc, body, f_out, w),
        (3, StretchRule::MaxAcross) => force_d::<3, true, _, _>(c, bonds, u, coef, sc, body, f_out, w),
        (d, _) => panic!("unsupported dimension {d}"),
    })
}

#[allow(clippy::too_many_arguments)]
fn force_d<const D: usize, const MAXA: bool, I: Infl, B: Beta>(
    c: &Ctx,
    bonds: &mut BondList,
    u: &[f64],
    coef: &[[f64; 2]],
    sc: &[f32],
    body: Option<&[f64]>,
    f_out: &mut [f64],
    w: W<I, B>,
) -> u64 {
    let (x, vol, blk) = (c.positions, c.volumes, c.block);
    let n = bonds.num_particles();
    if n == 0 {
        return 0;
    }
    let BondList {
        offsets,
        neighbor,
        length,
    } = bonds;
    let (off, nb) = (&offsets[..], &neighbor[..]);
    par_for_each_family(
        off,
        0,
        n,
        f_out,
        D,
        &mut length[..],
        &|i, fi, fam: &mut [f32]| {
            let xi = load::<D>(x, i);
            let ui = load::<D>(u, i);
            let [ai, bi] = coef[i];
            let sci = sc[i] as f64;
            let bli = blk[i];
            let nbs = &nb[off[i]..off[i + 1]];
            let (mut acc, broke) = if simd() {
                // SAFETY: the CPU supports the features (checked by `simd`).
                unsafe {
                    force_family_simd::<D, MAXA, I, B>(
                        x, u, vol, blk, coef, sc, nbs, fam, &xi, &ui, ai, bi, sci, bli, w,
                    )
                }
            } else {
                force_family::<D, MAXA, I, B>(
                    x, u, vol, blk, coef, sc, nbs, fam, &xi, &ui, ai, bi, sci, bli, w,
                )
            };
            if let Some(bf) = body {
                for k in 0..D {
                    acc[k] += bf[i * D + k];
                }
            }
            fi.copy_from_slice(&acc);
            broke
        },
    )
}

/// Force density only (no breaking), e.g. for ADR iterations: [`force_and_break`] with
/// infinite critical stretch semantics, bonds left unchanged.
pub fn force_only(
    c: &Ctx,
    bonds: &BondList,
    u: &[f64],
    coef: &[[f64; 2]],
    body: Option<&[f64]>,
    f_out: &mut [f64],
) {
    with_weight!(c.weight, w => match c.dim {
        2 => force_only_d::<2, _, _>(c, bonds, u, coef, body, f_out, w),
        3 => force_only_d::<3, _, _>(c, bonds, u, coef, body, f_out, w),
        d => panic!("unsupported dimension {d}"),
    })
}

fn force_only_d<const D: usize, I: Infl, B: Beta>(
    c: &Ctx,
    bonds: &BondList,
    u: &[f64],
    coef: &[[f64; 2]],
    body: Option<&[f64]>,
    f_out: &mut [f64],
    w: W<I, B>,
) {
    let (x, vol) = (c.positions, c.volumes);
    let (off, nb, len) = (&bonds.offsets[..], &bonds.neighbor[..], &bonds.length[..]);
    f_out
        .par_chunks_mut(D * CHUNK)
        .enumerate()
        .for_each(|(ch, fc)| {
            for (k, fi) in fc.chunks_exact_mut(D).enumerate() {
                let i = ch * CHUNK + k;
                let xi = load::<D>(x, i);
                let ui = load::<D>(u, i);
                let [ai, bi] = coef[i];
                let mut acc = [0.0; D];
                for b in off[i]..off[i + 1] {
                    let l = len[b];
                    if l > 0.0 {
                        let j = nb[b] as usize;
                        let r0 = l as f64;
                        let (y, num, yy) = bond_state::<D>(x, u, &xi, &ui, j);
                        if yy > 0.0 {
                            let ylen = yy.sqrt();
                            let den = ylen + r0;
                            let [aj, bj] = coef[j];
                            let q = vol[j] * w.wr0(r0) / (r0 * den * ylen);
                            let t = q * ((ai + aj) * r0 * den + (bi + bj) * num);
                            for kk in 0..D {
                                acc[kk] += t * y[kk];
                            }
                        }
                    }
                }
                if let Some(bf) = body {
                    for kk in 0..D {
                        acc[kk] += bf[i * D + kk];
                    }
                }
                fi.copy_from_slice(&acc);
            }
        });
}

/// Breaks (without computing forces) every intact bond stretched beyond its critical
/// stretch; returns the directed count. Used between ADR load steps.
pub fn break_only(c: &Ctx, bonds: &mut BondList, u: &[f64], sc: &[f32], rule: StretchRule) -> u64 {
    let d = c.dim;
    let n = bonds.num_particles();
    if n == 0 {
        return 0;
    }
    let (x, blk) = (c.positions, c.block);
    let BondList {
        offsets,
        neighbor,
        length,
    } = bonds;
    let (off, nb) = (&offsets[..], &neighbor[..]);
    par_for_each_family(
        off,
        0,
        n,
        &mut [],
        0,
        &mut length[..],
        &|i, _, fam: &mut [f32]| {
            let mut broke = 0;
            for (l, &j) in fam.iter_mut().zip(&nb[off[i]..off[i + 1]]) {
                if *l > 0.0 {
                    let j = j as usize;
                    let r0 = *l as f64;
                    let (mut xe, mut ee, mut yy) = (0.0, 0.0, 0.0);
                    for k in 0..d {
                        let a = x[j * d + k] - x[i * d + k];
                        let e = u[j * d + k] - u[i * d + k];
                        xe += a * e;
                        ee += e * e;
                        yy += (a + e) * (a + e);
                    }
                    let num = 2.0 * xe + ee;
                    let den = yy.sqrt() + r0;
                    let (si, sj) = (sc[i] as f64, sc[j] as f64);
                    let s = if rule == StretchRule::MaxAcross && blk[i] != blk[j] {
                        si.max(sj)
                    } else {
                        si.min(sj)
                    };
                    if exceeds(num, s * r0 * den) {
                        *l = -*l;
                        broke += 1;
                    }
                }
            }
            broke
        },
    )
}

/// Damage φ_i = 1 − Σ_intact V_j / Σ_all V_j (no ω, no β: LAMMPS `damage/atom`); 0 for an
/// empty family.
pub fn damage(bonds: &BondList, volumes: &[f64], out: &mut [f64]) {
    out.par_iter_mut()
        .with_min_len(CHUNK)
        .enumerate()
        .for_each(|(i, d)| {
            let (mut all, mut ok) = (0.0, 0.0);
            for b in bonds.range(i) {
                let v = volumes[bonds.neighbor[b] as usize];
                all += v;
                if bonds.intact(b) {
                    ok += v;
                }
            }
            *d = if all > 0.0 { 1.0 - ok / all } else { 0.0 };
        });
}

/// Strain-energy density W_i = κθ_i²/2 + (c_d μ/(2 m_i)) Σ_intact V_j β ω e_d², e_d = e −
/// θ_i r0/d (θ from pass 1 of the same `u`), J/m^3; pore-pressure and thermal work excluded.
pub fn strain_energy_density(c: &Ctx, bonds: &BondList, u: &[f64], theta: &[f64], out: &mut [f64]) {
    let d = c.dim;
    let cd = if d == 2 { 8.0 } else { 15.0 };
    let wf = c.weight;
    out.par_iter_mut()
        .with_min_len(CHUNK)
        .enumerate()
        .for_each(|(i, wi)| {
            let mi = c.m[i];
            if mi <= 0.0 {
                *wi = 0.0;
                return;
            }
            let th = theta[i];
            let mut s = 0.0;
            for b in bonds.range(i) {
                if !bonds.intact(b) {
                    continue;
                }
                let j = bonds.neighbor[b] as usize;
                let r0 = bonds.r0(b);
                let (mut num, mut yy, mut ee) = (0.0, 0.0, 0.0);
                for k in 0..d {
                    let a = c.positions[j * d + k] - c.positions[i * d + k];
                    let e = u[j * d + k] - u[i * d + k];
                    num += a * e;
                    ee += e * e;
                    yy += (a + e) * (a + e);
                }
                let e = (2.0 * num + ee) / (yy.sqrt() + r0);
                let ed = e - th * r0 / d as f64;
                s += c.volumes[j] * wf.wr0(r0) / r0 * ed * ed;
            }
            let mat = &c.materials[c.block[i] as usize];
            *wi = 0.5 * mat.kappa * th * th + 0.5 * cd * mat.mu * s / mi;
        });
}
