//! The model's hot kernels on the blocked [`BondList`]: 2D and 3D LPS, any influence
//! function, optional LAMMPS partial volume, per-particle materials.
//!
//! Per step there are two passes over the bonds, both gathers (particle i writes only its
//! own outputs and sums its bonds in slot order), so results are bit-identical for any
//! thread count:
//!
//! 1. [`dilatation_and_coefficients`]: θ_i = (d/m_i) Σ_intact V_j β ωr0 e, then the
//!    per-particle force coefficients (computed once per step) A_i = (d ψ_i − c_d μ θ_i/d)/m_i,
//!    B_i = c_d μ/m_i, ψ_i = κθ_i − αp_i − τΔT_i (τ = 3Kα_T in 3D and plane strain,
//!    2κ'α_T in plane stress);
//! 2. [`force_and_break`]: f_i = Σ_intact V_j β ω [(A_i + A_j) r0 + (B_i + B_j) e] Y/|Y| (+ body
//!    force), then the bond breaks if its stretch e/r0 of this same state exceeds
//!    s_c = min(s_i, s_j) (or max across blocks with `interface = "stronger"`).
//!
//! The extension is e = num/(|Y| + r0) with num = 2ξ·η + η·η from the exact f64 ξ and η,
//! so it is exact to the f32 rounding of r0 in the denominator and vanishes exactly at
//! η = 0; the force term is V β (ω r0) [(A_i+A_j) + (B_i+B_j) e/r0] Y/|Y| and the break
//! test num > s_c r0 (|Y| + r0) needs no division. ω and β come from the stored f32 r0.
//!
//! Both passes work on a block of [`LANES`] particles at a time, one slot (one bond per
//! particle) per step of the loop: [`portable`] in plain Rust with IEEE `sqrt` and
//! division, [`avx512`] (chosen at run time when the CPU has AVX-512) with contiguous
//! neighbour loads for regular slots and Newton-refined `rsqrt`/`rcp` estimates. The two
//! agree to a few ulp (tested); a given machine always takes the same path.
//!
//! With the position-aware correction ([`Ctx::correction`], `correction =
//! "position_aware"`, the default) every entry point runs the `corrected` loops instead: per-bond
//! weights (ω̂ r0, 2μσ) from frozen per-particle multipliers, p_i with the −2μS/d and m^σ
//! terms, `coef = [p_i, θ_i/d]`. Those loops are plain Rust in lane-array form
//! (`corrected_lanes`), compiled a second time with AVX2 where the CPU has it (same
//! bits); the AVX-512 loops serve plain LPS only (`correction = "none"`, the LAMMPS parity
//! path) and are never reached with the correction.

use crate::bond_list::{BondList, LANES};
pub use corrected::{basis, basis_len, bond_weights};
pub use corrected::{ParticleWeights, WeightTable};
pub use portable::ForceInputs;
use rayon::prelude::*;
pub use soa::Soa;
pub use uniform::UniformSlots;
pub(crate) use weight::with_weight;
pub use weight::Influence;
pub use weight::WeightFn;
pub use weight::{Beta, Gauss, Infl, Inv, Lammps, NoBeta, One, W};

// The loop modules are public for the tests in tests/, which compare the implementations
// block by block (this crate has no unit-test harness: lib.rs says why); every other
// caller uses the safe entry points below.
#[cfg(target_arch = "x86_64")]
#[doc(hidden)]
pub mod avx512;
#[doc(hidden)]
pub mod corrected;
#[doc(hidden)]
pub mod corrected_lanes;
#[doc(hidden)]
pub mod portable;
mod soa;
pub mod uniform;
mod weight;

/// Particles per parallel task (fixed: the schedule never affects results anyway).
pub const CHUNK: usize = 256;

/// Blocks per parallel task of the read-only block passes.
const BLOCKS_PER_TASK: usize = 32;

/// True when this CPU runs the [`avx512`] family loops (AVX-512 F and VL, FMA). The
/// choice depends on the CPU only, never on the thread count.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn simd() -> bool {
    std::is_x86_feature_detected!("avx512f")
        && std::is_x86_feature_detected!("avx512vl")
        && std::is_x86_feature_detected!("fma")
}

/// `$vector` (an `avx512` call) when [`simd`] holds, else `$portable`.
macro_rules! vector_or_portable {
    ($vector:expr, $portable:expr) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if simd() {
                // SAFETY: the CPU has the features the vector loops enable (`simd`), and
                // the safe entry point checked every slice length against the bond
                // store's particle count (`Ctx::check`, `expect_len`), which is what the
                // `# Safety` sections of the `avx512` loops ask for.
                unsafe { $vector }
            } else {
                $portable
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            $portable
        }
    }};
}

/// The force state of a block's particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ForceModel {
    /// Linear peridynamic solid: t = ω (A_i |ξ| + B_i e) with
    /// A_i = (d/m_i)(κθ_i − αp_i − τΔT_i) − (c_d μ/m_i) θ_i/d and B_i = c_d μ/m_i.
    #[default]
    Lps,
    /// Bond-based (prototype microelastic brittle, PMB, with micromodulus c(ξ) =
    /// 2 c_d μ ω |ξ| / m): the same kernel without the dilatation terms, A_i =
    /// (d/m_i)(−αp_i − τΔT_i), B_i = c_d μ/m_i. It is LPS with κ = c_d μ/d² (the
    /// dilatation terms cancel), so its Poisson ratio is fixed: 1/4 in 3D and plane
    /// strain, 1/3 for plane stress (κ' = 2μ in 2D, K = 5μ/3 in 3D); the pore-pressure
    /// and thermal terms stay isotropic stresses −αp, −τΔT.
    BondBased,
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
    /// State-based (LPS) or bond-based.
    pub model: ForceModel,
}

/// Panics, naming `who` and `what`, unless `got == per · n` (n particles, `per` values
/// each). Every safe kernel entry checks its slices with it before any loop runs.
#[track_caller]
fn expect_len(who: &str, what: &str, got: usize, per: usize, n: usize) {
    assert!(
        got == per * n,
        "{who}: {what} has {got} values for {n} particles (expected {})",
        per * n
    );
}

/// Reference data shared by the kernels.
///
/// Every per-particle slice must hold the values of the bond store's particles; the
/// kernels check that ([`Ctx::check`]) and panic naming the slice otherwise.
#[derive(Clone, Copy)]
pub struct Ctx<'a> {
    /// Dimension (2 or 3).
    pub dim: usize,
    /// Reference positions, `dim` per particle.
    pub positions: &'a [f64],
    /// The same positions by component (what the block kernels read).
    pub positions_soa: &'a Soa,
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
    /// Frozen weights of the position-aware correction, one per particle, or `None` for
    /// plain LPS. With them every pass runs the [`corrected`] loops (portable code, never
    /// the AVX-512 ones) and the coefficients are `[p_i, θ_i/d]` instead of `[A_i, B_i]`.
    pub correction: Option<&'a WeightTable>,
    /// Blocks (of [`LANES`] particles) that [`dilatation_and_coefficients`] and
    /// [`force_only`] compute, the others' outputs left as they are, and whose bonds
    /// [`break_only`] checks; `None`: all. A Jacobian column's finite difference needs
    /// only the rows near it, a prescribed crack path's breaking only its bonds. The
    /// other passes require `None`.
    pub only_blocks: Option<&'a [bool]>,
}

impl Ctx<'_> {
    /// Panics (naming `who` and the slice) unless every per-particle slice of the context
    /// holds the values of `bonds`' particles (`m` too with `with_m`); returns their count.
    #[track_caller]
    fn check(&self, who: &str, bonds: &BondList, with_m: bool) -> usize {
        let (n, d) = (bonds.num_particles(), self.dim);
        expect_len(who, "positions", self.positions.len(), d, n);
        self.positions_soa
            .check(who, "positions by component", d, n);
        expect_len(who, "volumes", self.volumes.len(), 1, n);
        expect_len(who, "block ids", self.block.len(), 1, n);
        if with_m {
            expect_len(who, "weighted volumes", self.m.len(), 1, n);
        }
        if let Some(only) = self.only_blocks {
            expect_len(who, "blocks to compute", only.len(), 1, bonds.num_blocks());
        }
        n
    }
}

/// `num > limit`, true also when `num` is NaN (a non-finite state breaks the bond).
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn exceeds(num: f64, limit: f64) -> bool {
    !(num <= limit)
}

/// Weighted volume m_i = Σ_all V_j β ω |ξ|² (initial family; |ξ| exact from the positions,
/// ω and β from the stored f32 length, consistent with the kernels so that θ is exact for
/// homogeneous strain at interior sites).
///
/// Panics if a slice of `c` (its `m` is not read) or `m_out` does not hold one entry per
/// particle of `bonds`.
pub fn weighted_volume(c: &Ctx, bonds: &BondList, m_out: &mut [f64]) {
    let n = c.check("weighted_volume", bonds, false);
    expect_len("weighted_volume", "output", m_out.len(), 1, n);
    let d = c.dim;
    let wf = c.weight;
    m_out
        .par_iter_mut()
        .with_min_len(CHUNK)
        .enumerate()
        .for_each(|(i, m)| {
            let mut s = 0.0;
            bonds.for_each(i, |b| {
                let mut d2 = 0.0;
                for k in 0..d {
                    let t = c.positions[b.j * d + k] - c.positions[i * d + k];
                    d2 += t * t;
                }
                s += c.volumes[b.j] * wf.wr0(b.r0) / b.r0 * d2;
            });
            *m = s;
        });
}

/// Pass 1: dilatation θ and force coefficients `coef[i] = [A_i, B_i]` for every particle
/// (`[p_i, θ_i/d]` with [`Ctx::correction`]).
///
/// Panics unless every slice (those of `c` included) holds the values of `bonds`'
/// particles (`u`: `dim` components each), naming the first that does not.
#[allow(clippy::too_many_arguments)]
pub fn dilatation_and_coefficients(
    c: &Ctx,
    bonds: &BondList,
    u: &Soa,
    pressure: &[f64],
    dtemp: Option<&[f64]>,
    theta: &mut [f64],
    coef: &mut [[f64; 2]],
) {
    const WHO: &str = "dilatation_and_coefficients";
    let n = c.check(WHO, bonds, true);
    u.check(WHO, "displacement", c.dim, n);
    expect_len(WHO, "pore pressure", pressure.len(), 1, n);
    if let Some(t) = dtemp {
        expect_len(WHO, "temperature change", t.len(), 1, n);
    }
    expect_len(WHO, "dilatation output", theta.len(), 1, n);
    expect_len(WHO, "coefficient output", coef.len(), 1, n);
    if let Some(pw) = c.correction {
        return corrected::dilatation_and_coefficients(
            c, pw, bonds, u, pressure, dtemp, theta, coef,
        );
    }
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
    u: &Soa,
    pressure: &[f64],
    dtemp: Option<&[f64]>,
    theta: &mut [f64],
    coef: &mut [[f64; 2]],
    w: W<I, B>,
) {
    let (x, u, vol) = (&c.positions_soa.comps::<D>(), &u.comps::<D>(), c.volumes);
    let d = D as f64;
    let cd = if D == 2 { 8.0 } else { 15.0 };
    let (reg_intact, irr_intact) = (&bonds.reg_intact[..], &bonds.irr_intact[..]);
    theta
        .par_chunks_mut(LANES)
        .zip(coef.par_chunks_mut(LANES))
        .with_min_len(BLOCKS_PER_TASK)
        .enumerate()
        .filter(|(blk, _)| c.only_blocks.is_none_or(|only| only[*blk]))
        .for_each(|(blk, (th_c, co_c))| {
            let s = bonds.block(blk);
            let (r0, r1) = (
                bonds.reg_start[blk] as usize,
                bonds.reg_start[blk + 1] as usize,
            );
            let (i0, i1) = (
                bonds.irr_start[blk] as usize,
                bonds.irr_start[blk + 1] as usize,
            );
            let (ri, ii) = (&reg_intact[r0..r1], &irr_intact[i0..i1]);
            let first = blk * LANES;
            let lanes = th_c.len();
            let sums = vector_or_portable!(
                avx512::dil_block::<D, I, B>(x, u, vol, &s, ri, ii, first, lanes, w),
                portable::dil_block::<D, I, B>(x, u, vol, &s, ri, ii, first, lanes, w)
            );
            for (l, (th, co)) in th_c.iter_mut().zip(co_c.iter_mut()).enumerate() {
                let i = first + l;
                let mi = c.m[i];
                if mi <= 0.0 {
                    *th = 0.0;
                    *co = [0.0, 0.0];
                    continue;
                }
                let t = d * sums[l] / mi;
                let mat = &c.materials[c.block[i] as usize];
                let dt = dtemp.map_or(0.0, |a| a[i]);
                *th = t;
                *co = match mat.model {
                    ForceModel::Lps => {
                        let psi = mat.kappa * t - mat.alpha * pressure[i] - mat.tau * dt;
                        [(d * psi - cd * mat.mu * t / d) / mi, cd * mat.mu / mi]
                    }
                    ForceModel::BondBased => {
                        let psi = -mat.alpha * pressure[i] - mat.tau * dt;
                        [d * psi / mi, cd * mat.mu / mi]
                    }
                };
            }
        });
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
///
/// Panics unless every slice (those of `c` included; its `m` is not read) holds the
/// values of `bonds`' particles (`u`, `body`, `f_out`: `dim` each), naming the first that
/// does not.
#[allow(clippy::too_many_arguments)]
pub fn force_and_break(
    c: &Ctx,
    bonds: &mut BondList,
    u: &Soa,
    coef: &[[f64; 2]],
    sc: &[f32],
    rule: StretchRule,
    body: Option<&[f64]>,
    f_out: &mut [f64],
) -> u64 {
    const WHO: &str = "force_and_break";
    check_force_inputs(WHO, c, bonds, u, coef, body, f_out);
    assert!(c.only_blocks.is_none(), "{WHO} computes every block");
    expect_len(WHO, "critical stretch", sc.len(), 1, bonds.num_particles());
    macro_rules! inputs {
        ($d:literal) => {
            ForceInputs::<$d> {
                x: c.positions_soa.comps::<$d>(),
                u: u.comps::<$d>(),
                vol: c.volumes,
                blk: c.block,
                coef,
                sc,
            }
        };
    }
    if let Some(pw) = c.correction {
        use corrected::force_d as fc;
        expect_len(
            WHO,
            "correction weights",
            pw.len(),
            1,
            bonds.num_particles(),
        );
        if bonds.num_particles() == 0 {
            return 0;
        }
        return with_weight!(c.weight, w => match (c.dim, rule) {
            (2, StretchRule::Min) => fc::<2, false, _, _>(&inputs!(2), pw, bonds, body, f_out, w),
            (3, StretchRule::Min) => fc::<3, false, _, _>(&inputs!(3), pw, bonds, body, f_out, w),
            (2, StretchRule::MaxAcross) => fc::<2, true, _, _>(&inputs!(2), pw, bonds, body, f_out, w),
            (3, StretchRule::MaxAcross) => fc::<3, true, _, _>(&inputs!(3), pw, bonds, body, f_out, w),
            (d, _) => panic!("unsupported dimension {d}"),
        });
    }
    with_weight!(c.weight, w => match (c.dim, rule) {
        (2, StretchRule::Min) => force_d::<2, false, _, _>(&inputs!(2), bonds, body, f_out, w),
        (3, StretchRule::Min) => force_d::<3, false, _, _>(&inputs!(3), bonds, body, f_out, w),
        (2, StretchRule::MaxAcross) => force_d::<2, true, _, _>(&inputs!(2), bonds, body, f_out, w),
        (3, StretchRule::MaxAcross) => force_d::<3, true, _, _>(&inputs!(3), bonds, body, f_out, w),
        (d, _) => panic!("unsupported dimension {d}"),
    })
}

/// The length checks [`force_and_break`] and [`force_only`] share.
#[track_caller]
fn check_force_inputs(
    who: &str,
    c: &Ctx,
    bonds: &BondList,
    u: &Soa,
    coef: &[[f64; 2]],
    body: Option<&[f64]>,
    f_out: &[f64],
) {
    let n = c.check(who, bonds, false);
    u.check(who, "displacement", c.dim, n);
    expect_len(who, "coefficients", coef.len(), 1, n);
    if let Some(b) = body {
        expect_len(who, "body force", b.len(), c.dim, n);
    }
    expect_len(who, "force output", f_out.len(), c.dim, n);
}

/// Force density only, bonds left as they are (e.g. for ADR iterations).
///
/// Panics like [`force_and_break`] (without the critical stretch, which is not read).
pub fn force_only(
    c: &Ctx,
    bonds: &BondList,
    u: &Soa,
    coef: &[[f64; 2]],
    body: Option<&[f64]>,
    f_out: &mut [f64],
) {
    check_force_inputs("force_only", c, bonds, u, coef, body, f_out);
    macro_rules! inputs {
        ($d:literal) => {
            ForceInputs::<$d> {
                x: c.positions_soa.comps::<$d>(),
                u: u.comps::<$d>(),
                vol: c.volumes,
                blk: c.block,
                coef,
                sc: &[],
            }
        };
    }
    if let Some(pw) = c.correction {
        use corrected::force_only_d as fc;
        expect_len(
            "force_only",
            "correction weights",
            pw.len(),
            1,
            bonds.num_particles(),
        );
        return with_weight!(c.weight, w => match c.dim {
            2 => fc::<2, _, _>(&inputs!(2), pw, bonds, body, c.only_blocks, f_out, w),
            3 => fc::<3, _, _>(&inputs!(3), pw, bonds, body, c.only_blocks, f_out, w),
            d => panic!("unsupported dimension {d}"),
        });
    }
    with_weight!(c.weight, w => match c.dim {
        2 => force_only_d::<2, _, _>(&inputs!(2), bonds, body, c.only_blocks, f_out, w),
        3 => force_only_d::<3, _, _>(&inputs!(3), bonds, body, c.only_blocks, f_out, w),
        d => panic!("unsupported dimension {d}"),
    });
}

fn force_only_d<const D: usize, I: Infl, B: Beta>(
    p: &ForceInputs<D>,
    bonds: &BondList,
    body: Option<&[f64]>,
    only: Option<&[bool]>,
    f_out: &mut [f64],
    w: W<I, B>,
) {
    force_only_blocks::<D>(bonds, body, only, f_out, |s, ri, ii, first, lanes, out| {
        vector_or_portable!(
            avx512::force_block::<D, false, false, I, B>(p, s, ri, ii, first, lanes, w, out),
            portable::force_block::<D, false, false, I, B>(p, s, ri, ii, first, lanes, w, out)
        );
    });
}

/// The block loop of a force pass without breaking, shared by plain and corrected LPS:
/// each block's forces from `block(slots, regular masks, irregular masks, first particle,
/// lanes, out)` on working copies of the masks (never changed without breaking), plus
/// the body force; only the blocks `only` marks, if given.
pub fn force_only_blocks<const D: usize>(
    bonds: &BondList,
    body: Option<&[f64]>,
    only: Option<&[bool]>,
    f_out: &mut [f64],
    block: impl Fn(&crate::bond_list::BlockSlots, &mut [u8], &mut [u8], usize, usize, &mut [f64]) + Sync,
) {
    f_out
        .par_chunks_mut(LANES * D)
        .with_min_len(BLOCKS_PER_TASK)
        .enumerate()
        .filter(|(blk, _)| only.is_none_or(|o| o[*blk]))
        .for_each_init(
            || (Vec::new(), Vec::new()),
            |(ri, ii): &mut (Vec<u8>, Vec<u8>), (blk, out)| {
                let s = bonds.block(blk);
                let (r0, r1) = (
                    bonds.reg_start[blk] as usize,
                    bonds.reg_start[blk + 1] as usize,
                );
                let (i0, i1) = (
                    bonds.irr_start[blk] as usize,
                    bonds.irr_start[blk + 1] as usize,
                );
                ri.clear();
                ri.extend_from_slice(&bonds.reg_intact[r0..r1]);
                ii.clear();
                ii.extend_from_slice(&bonds.irr_intact[i0..i1]);
                let first = blk * LANES;
                let lanes = out.len() / D;
                block(&s, ri, ii, first, lanes, out);
                if let Some(bf) = body {
                    for (k, o) in out.iter_mut().enumerate() {
                        *o += bf[first * D + k];
                    }
                }
            },
        );
}

fn force_d<const D: usize, const MAXA: bool, I: Infl, B: Beta>(
    p: &ForceInputs<D>,
    bonds: &mut BondList,
    body: Option<&[f64]>,
    f_out: &mut [f64],
    w: W<I, B>,
) -> u64 {
    if bonds.num_particles() == 0 {
        return 0;
    }
    bonds.par_blocks(f_out, D, &|blk, s, ri, ii, out| {
        let first = blk * LANES;
        let lanes = out.len() / D;
        let broke = vector_or_portable!(
            avx512::force_block::<D, MAXA, true, I, B>(p, &s, ri, ii, first, lanes, w, out),
            portable::force_block::<D, MAXA, true, I, B>(p, &s, ri, ii, first, lanes, w, out)
        );
        if let Some(bf) = body {
            for (k, o) in out.iter_mut().enumerate() {
                *o += bf[first * D + k];
            }
        }
        broke
    })
}

/// Breaks (without computing forces) every intact bond stretched beyond its critical
/// stretch (of the particles in [`Ctx::only_blocks`], if given); returns the directed
/// count. Used between ADR load steps.
///
/// Panics unless `u` (`dim` per particle), `sc` and the slices of `c` (its `m` is not
/// read) hold the values of `bonds`' particles.
pub fn break_only(c: &Ctx, bonds: &mut BondList, u: &[f64], sc: &[f32], rule: StretchRule) -> u64 {
    const WHO: &str = "break_only";
    let n = c.check(WHO, bonds, false);
    expect_len(WHO, "displacement", u.len(), c.dim, n);
    expect_len(WHO, "critical stretch", sc.len(), 1, n);
    let d = c.dim;
    let (x, blk) = (c.positions, c.block);
    let over_stretched = |i: usize| {
        let mut ids = Vec::new();
        bonds.for_each(i, |b| {
            if !b.intact {
                return;
            }
            let (mut xe, mut ee, mut yy) = (0.0, 0.0, 0.0);
            for k in 0..d {
                let a = x[b.j * d + k] - x[i * d + k];
                let e = u[b.j * d + k] - u[i * d + k];
                xe += a * e;
                ee += e * e;
                yy += (a + e) * (a + e);
            }
            let num = 2.0 * xe + ee;
            let den = yy.sqrt() + b.r0;
            let (si, sj) = (sc[i] as f64, sc[b.j] as f64);
            let s = if rule == StretchRule::MaxAcross && blk[i] != blk[b.j] {
                si.max(sj)
            } else {
                si.min(sj)
            };
            if exceeds(num, s * (b.r0 * den)) {
                ids.push(b.id);
            }
        });
        ids
    };
    let broken: Vec<usize> = (0..bonds.num_particles())
        .into_par_iter()
        .with_min_len(CHUNK)
        .filter(|&i| c.only_blocks.is_none_or(|o| o[i / LANES]))
        .flat_map_iter(over_stretched)
        .collect();
    for &id in &broken {
        bonds.break_bond(id);
    }
    broken.len() as u64
}

/// Damage φ_i = 1 − Σ_intact V_j / Σ_all V_j (no ω, no β: LAMMPS `damage/atom`); 0 for an
/// empty family.
///
/// Panics unless `volumes` and `out` hold one value per particle of `bonds`.
pub fn damage(bonds: &BondList, volumes: &[f64], out: &mut [f64]) {
    let n = bonds.num_particles();
    expect_len("damage", "volumes", volumes.len(), 1, n);
    expect_len("damage", "output", out.len(), 1, n);
    out.par_iter_mut()
        .with_min_len(CHUNK)
        .enumerate()
        .for_each(|(i, d)| {
            let (mut all, mut ok) = (0.0, 0.0);
            bonds.for_each(i, |b| {
                let v = volumes[b.j];
                all += v;
                if b.intact {
                    ok += v;
                }
            });
            *d = if all > 0.0 { 1.0 - ok / all } else { 0.0 };
        });
}

/// Strain-energy density W_i = κθ_i²/2 + (c_d μ/(2 m_i)) Σ_intact V_j β ω e_d², e_d = e −
/// θ_i r0/d (θ from pass 1 of the same `u`), J/m^3; pore-pressure and thermal work excluded.
/// Bond-based blocks: W_i = (c_d μ/(2 m_i)) Σ_intact V_j β ω e².
/// With [`Ctx::correction`]: W_i = κθ_i²/2 + μ Σ_intact V_j β σ_ij e_d² (the potential of
/// the corrected force state, [`corrected`]).
///
/// Panics unless `u` (`dim` per particle), `theta`, `out` and the slices of `c` hold the
/// values of `bonds`' particles.
pub fn strain_energy_density(c: &Ctx, bonds: &BondList, u: &[f64], theta: &[f64], out: &mut [f64]) {
    const WHO: &str = "strain_energy_density";
    let n = c.check(WHO, bonds, true);
    expect_len(WHO, "displacement", u.len(), c.dim, n);
    expect_len(WHO, "dilatation", theta.len(), 1, n);
    expect_len(WHO, "output", out.len(), 1, n);
    if let Some(pw) = c.correction {
        return corrected::strain_energy_density(c, pw, bonds, u, theta, out);
    }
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
            let mat = &c.materials[c.block[i] as usize];
            let th = match mat.model {
                ForceModel::Lps => theta[i],
                ForceModel::BondBased => 0.0,
            };
            let mut s = 0.0;
            bonds.for_each(i, |b| {
                if !b.intact {
                    return;
                }
                let (mut num, mut yy, mut ee) = (0.0, 0.0, 0.0);
                for k in 0..d {
                    let a = c.positions[b.j * d + k] - c.positions[i * d + k];
                    let e = u[b.j * d + k] - u[i * d + k];
                    num += a * e;
                    ee += e * e;
                    yy += (a + e) * (a + e);
                }
                let e = (2.0 * num + ee) / (yy.sqrt() + b.r0);
                let ed = e - th * b.r0 / d as f64;
                s += c.volumes[b.j] * wf.wr0(b.r0) / b.r0 * ed * ed;
            });
            *wi = 0.5 * mat.kappa * th * th + 0.5 * cd * mat.mu * s / mi;
        });
}
