//! The position-aware (PALS-type) LPS passes (`correction = "position_aware"` of the `[solid.model]` table):
//! the entry points, the weights and their bases; the block loops are in
//! [`super::corrected_lanes`] (portable Rust in lane-array form, with an AVX2 build of the
//! same source), with the scalar `reference` loops they are tested against. The AVX-512
//! loops serve plain LPS (`correction = "none"`) and are never reached from here.
//!
//! Each particle i carries frozen [`ParticleWeights`] (set up by `solid_server::correction`),
//! from which every bond's two weights follow, with φ and n the kernel bases of
//! [`basis`] (ξ exact, r0 the stored f32 length):
//!
//! * dilatation weight × r0:     a_ij = r0 ω̂_ij = u_i ω r0 + r0 λ_i·φ(ξ)
//! * deviatoric stiffness:       s_ij = 2μ_i σ_ij = b_i ω + t_i·n(ξ)/r0²
//!
//! Pass 1: θ_i = Σ_intact Vβ a_ij e, 2μS_i = Σ_intact Vβ s_ij r0 e, then
//! p_i = (κ + k2_i) θ_i − 2μS_i/d − αp_i − τΔT_i (k2 = 2μ m^σ/d², m^σ = Σ Vβ σ r0² of the
//! setup family) and `coef[i] = [p_i, θ_i/d]`.
//!
//! Pass 2: t_ij = p_i a_ij + s_ij (e − θ_i r0/d), f_i = Σ_intact Vβ (t_ij + t_ji) Y/|Y|,
//! with t_ji from j's own weights of the same bond (φ and n are even in ξ). This is the
//! exact derivative of W_i = κθ_i²/2 + ½ Σ_intact Vβ s_ij (e − θ_i r0/d)² (the note's
//! W_i = κθ²/2 + μ Σ σ e_d² V; [`strain_energy_density`] adds the frozen-m^σ term that keeps
//! this exact after bonds break); the −2μS/d and m^σ terms of p_i vanish identically only
//! for plain LPS (s ∝ a), so dropping them would make the forces non-conservative.
//! With λ = t = 0, u = d/m and b = c_d μ/m the passes are plain LPS (to rounding).
//!
//! Breaking, the extension e = num/(|Y| + r0) and the summation order are those of the
//! plain loops, so results are bit-identical for any thread count.

// Slots are parallel arrays (base, length, masks) walked by index.
#![allow(clippy::needless_range_loop)]

use super::corrected_lanes;
use super::portable::ForceInputs;
use super::uniform::UniformSlots;
use super::{expect_len, with_weight, Beta, Ctx, Infl, Soa, BLOCKS_PER_TASK, CHUNK, W};
use crate::bond_list::{BondList, LANES};
use rayon::prelude::*;

/// Frozen per-particle weights of the position-aware correction (module docs). All zero
/// for a particle without bonds at setup.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ParticleWeights {
    /// d/m_i: reference dilatation weight ω̂⁰ = u ω.
    pub u: f64,
    /// c_d μ_i/m_i: reference deviatoric stiffness 2μσ⁰ = b ω (c_d = 15 in 3D, 8 in 2D).
    pub b: f64,
    /// 2μ_i m^σ_i/d², the m^σ term of p_i.
    pub k2: f64,
    /// Dilatation multipliers on φ = (x², y², z², xy, xz, yz) (2D: x², y², xy), 1/m^(d+2).
    pub lambda: [f64; 6],
    /// Deviatoric multipliers 2μ_i s_i τ_i on n = ((x² − r0²/d)², …, (xy)², …) (2D: 3
    /// entries), with the positivity-guard factor s_i folded in, Pa/m^(d+4).
    pub t: [f64; 6],
}

/// [`ParticleWeights`] of every particle by field (the layout the lane loops read: a
/// regular slot's neighbours are contiguous in each field). 2D tables leave the fields
/// of the absent basis functions (3..6) empty.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WeightTable {
    dim: usize,
    pub(crate) u: Vec<f64>,
    pub(crate) b: Vec<f64>,
    pub(crate) k2: Vec<f64>,
    pub(crate) lambda: [Vec<f64>; 6],
    pub(crate) t: [Vec<f64>; 6],
    /// The regular slots whose lanes share their weights ([`UniformSlots`]); empty until
    /// [`Self::set_uniform_slots`] (then every slot takes the general path).
    pub(crate) slots: UniformSlots,
}

impl WeightTable {
    /// The table of `w` (one entry per particle) for dimension `dim`.
    pub fn from_particles(dim: usize, w: &[ParticleWeights]) -> WeightTable {
        let field = |f: &dyn Fn(&ParticleWeights) -> f64| w.iter().map(f).collect::<Vec<_>>();
        let nb = basis_len(dim);
        WeightTable {
            dim,
            u: field(&|p| p.u),
            b: field(&|p| p.b),
            k2: field(&|p| p.k2),
            lambda: std::array::from_fn(|k| {
                if k < nb {
                    field(&|p| p.lambda[k])
                } else {
                    Vec::new()
                }
            }),
            t: std::array::from_fn(|k| {
                if k < nb {
                    field(&|p| p.t[k])
                } else {
                    Vec::new()
                }
            }),
            slots: UniformSlots::default(),
        }
    }

    /// Installs the uniform slots of the bond store the kernels will run on (built from
    /// this table by [`UniformSlots::build`]).
    pub fn set_uniform_slots(&mut self, slots: UniformSlots) {
        self.slots = slots;
    }

    /// The uniform slots installed (empty if none).
    pub fn uniform_slots(&self) -> &UniformSlots {
        &self.slots
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.u.len()
    }

    /// True without particles.
    pub fn is_empty(&self) -> bool {
        self.u.is_empty()
    }

    /// Dimension the table was built for.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The weights of particle `i`.
    #[inline(always)]
    pub fn get(&self, i: usize) -> ParticleWeights {
        let mut w = ParticleWeights {
            u: self.u[i],
            b: self.b[i],
            k2: self.k2[i],
            ..ParticleWeights::default()
        };
        for k in 0..basis_len(self.dim) {
            w.lambda[k] = self.lambda[k][i];
            w.t[k] = self.t[k][i];
        }
        w
    }

    /// Heap bytes held.
    pub fn heap_bytes(&self) -> usize {
        8 * self.len() * (3 + 2 * basis_len(self.dim)) + self.slots.heap_bytes()
    }
}

/// Basis functions per bond: 6 in 3D, 3 in 2D.
#[inline(always)]
pub const fn basis_len(dim: usize) -> usize {
    if dim == 3 {
        6
    } else {
        3
    }
}

/// The kernel bases of bond ξ (stored length r0): φ = (x², y², z², xy, xz, yz) and
/// n = ((x² − r0²/d)², (y² − r0²/d)², (z² − r0²/d)², (xy)², (xz)², (yz)²); in 2D
/// φ = (x², y², xy) and n = ((x² − r0²/2)², (y² − r0²/2)², (xy)²), the rest 0.
#[inline(always)]
pub fn basis<const D: usize>(xi: &[f64; D], r0: f64) -> ([f64; 6], [f64; 6]) {
    let q = r0 * r0 / D as f64;
    let mut phi = [0.0; 6];
    let mut n = [0.0; 6];
    for a in 0..D {
        phi[a] = xi[a] * xi[a];
        let d = phi[a] - q;
        n[a] = d * d;
    }
    let mut k = D;
    for a in 0..D {
        for b in a + 1..D {
            let p = xi[a] * xi[b];
            phi[k] = p;
            n[k] = p * p;
            k += 1;
        }
    }
    (phi, n)
}

#[inline(always)]
fn dot<const D: usize>(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    let mut s = 0.0;
    for k in 0..basis_len(D) {
        s += a[k] * b[k];
    }
    s
}

/// (a, s) of one bond of a particle with weights `w`: a = r0 ω̂ = u ωr0 + r0 λ·φ and
/// s = 2μσ = (b ωr0 r0 + t·n)/r0², from ωr0 = ω(r0) r0 and 1/r0².
#[inline(always)]
pub fn bond_weights<const D: usize>(
    w: &ParticleWeights,
    omega_r0: f64,
    r0: f64,
    inv_r02: f64,
    phi: &[f64; 6],
    n: &[f64; 6],
) -> (f64, f64) {
    let a = w.u * omega_r0 + r0 * dot::<D>(&w.lambda, phi);
    let s = (w.b * omega_r0 * r0 + dot::<D>(&w.t, n)) * inv_r02;
    (a, s)
}

/// Pass 1 of the corrected model (the caller checked the lengths): θ and
/// `coef[i] = [p_i, θ_i/d]`.
#[allow(clippy::too_many_arguments)]
pub fn dilatation_and_coefficients(
    c: &Ctx,
    pw: &WeightTable,
    bonds: &BondList,
    u: &Soa,
    pressure: &[f64],
    dtemp: Option<&[f64]>,
    theta: &mut [f64],
    coef: &mut [[f64; 2]],
) {
    expect_len(
        "dilatation_and_coefficients",
        "correction weights",
        pw.len(),
        1,
        bonds.num_particles(),
    );
    assert_eq!(pw.dim(), c.dim, "correction weights of another dimension");
    with_weight!(c.weight, w => match c.dim {
        2 => dil_d::<2, _, _>(c, pw, bonds, u, pressure, dtemp, theta, coef, w),
        3 => dil_d::<3, _, _>(c, pw, bonds, u, pressure, dtemp, theta, coef, w),
        d => panic!("unsupported dimension {d}"),
    })
}

#[allow(clippy::too_many_arguments)]
fn dil_d<const D: usize, I: Infl, B: Beta>(
    c: &Ctx,
    pw: &WeightTable,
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
            let first = blk * LANES;
            let lanes = th_c.len();
            let sums = corrected_lanes::dil_block::<D, I, B>(
                x,
                u,
                vol,
                pw,
                &s,
                &reg_intact[r0..r1],
                &irr_intact[i0..i1],
                first,
                lanes,
                w,
            );
            for (l, (th, co)) in th_c.iter_mut().zip(co_c.iter_mut()).enumerate() {
                let i = first + l;
                let (ui, k2) = (pw.u[i], pw.k2[i]);
                if ui == 0.0 {
                    *th = 0.0;
                    *co = [0.0, 0.0];
                    continue;
                }
                let [t, s2] = sums[l];
                let mat = &c.materials[c.block[i] as usize];
                let dt = dtemp.map_or(0.0, |a| a[i]);
                let p = (mat.kappa + k2) * t - s2 / d - mat.alpha * pressure[i] - mat.tau * dt;
                *th = t;
                *co = [p, t / d];
            }
        });
}

/// Pass 2 of the corrected model with breaking (the caller checked the lengths and
/// built the inputs).
pub fn force_d<const D: usize, const MAXA: bool, I: Infl, B: Beta>(
    p: &ForceInputs<D>,
    pw: &WeightTable,
    bonds: &mut BondList,
    body: Option<&[f64]>,
    f_out: &mut [f64],
    w: W<I, B>,
) -> u64 {
    bonds.par_blocks(f_out, D, &|blk, s, ri, ii, out| {
        let first = blk * LANES;
        let lanes = out.len() / D;
        let broke = corrected_lanes::force_block::<D, MAXA, true, I, B>(
            p, pw, &s, ri, ii, first, lanes, w, out,
        );
        if let Some(bf) = body {
            for (k, o) in out.iter_mut().enumerate() {
                *o += bf[first * D + k];
            }
        }
        broke
    })
}

/// Pass 2 of the corrected model without breaking (the caller checked the lengths and
/// built the inputs).
pub fn force_only_d<const D: usize, I: Infl, B: Beta>(
    p: &ForceInputs<D>,
    pw: &WeightTable,
    bonds: &BondList,
    body: Option<&[f64]>,
    only: Option<&[bool]>,
    f_out: &mut [f64],
    w: W<I, B>,
) {
    super::force_only_blocks::<D>(bonds, body, only, f_out, |s, ri, ii, first, lanes, out| {
        corrected_lanes::force_block::<D, false, false, I, B>(
            p, pw, s, ri, ii, first, lanes, w, out,
        );
    });
}

/// W_i = κθ_i²/2 + ½ Σ_intact Vβ s_ij (e − θ_i r0/d)² + ½ θ_i² (k2_i − Σ_intact Vβ s_ij
/// r0²/d²), J/m^3 (the caller checked the lengths; θ from pass 1 of the same `u`). The
/// last term is 0 for the setup family (k2 = 2μ m^σ/d²) and makes W the exact potential
/// of pass 2 also after bonds broke (m^σ stays frozen).
pub fn strain_energy_density(
    c: &Ctx,
    pw: &WeightTable,
    bonds: &BondList,
    u: &[f64],
    theta: &[f64],
    out: &mut [f64],
) {
    expect_len(
        "strain_energy_density",
        "correction weights",
        pw.len(),
        1,
        bonds.num_particles(),
    );
    with_weight!(c.weight, w => match c.dim {
        2 => energy_d::<2, _, _>(c, pw, bonds, u, theta, out, w),
        3 => energy_d::<3, _, _>(c, pw, bonds, u, theta, out, w),
        d => panic!("unsupported dimension {d}"),
    })
}

#[allow(clippy::too_many_arguments)]
fn energy_d<const D: usize, I: Infl, B: Beta>(
    c: &Ctx,
    pw: &WeightTable,
    bonds: &BondList,
    u: &[f64],
    theta: &[f64],
    out: &mut [f64],
    w: W<I, B>,
) {
    let x = c.positions;
    out.par_iter_mut()
        .with_min_len(CHUNK)
        .enumerate()
        .for_each(|(i, wi)| {
            if pw.u[i] == 0.0 {
                *wi = 0.0;
                return;
            }
            let pwi = pw.get(i);
            let th = theta[i];
            let (mut s, mut ms) = (0.0, 0.0);
            bonds.for_each(i, |b| {
                if !b.intact {
                    return;
                }
                let (mut xi, mut num, mut yy, mut ee) = ([0.0; D], 0.0, 0.0, 0.0);
                for k in 0..D {
                    let a = x[b.j * D + k] - x[i * D + k];
                    let e = u[b.j * D + k] - u[i * D + k];
                    xi[k] = a;
                    num += a * e;
                    ee += e * e;
                    yy += (a + e) * (a + e);
                }
                let e = (2.0 * num + ee) / (yy.sqrt() + b.r0);
                let (phi, n) = basis::<D>(&xi, b.r0);
                let inv = 1.0 / (b.r0 * b.r0);
                let (_, sd) = bond_weights::<D>(&pwi, w.i.omega_r0(b.r0), b.r0, inv, &phi, &n);
                let ed = e - th * b.r0 / D as f64;
                let vs = c.volumes[b.j] * w.b.beta(b.r0) * sd;
                s += vs * ed * ed;
                ms += vs * b.r0 * b.r0;
            });
            let mat = &c.materials[c.block[i] as usize];
            // k2 is frozen at setup: for a family that lost bonds, ½θ²(k2 − Σ_intact Vβ s
            // r0²/d²) ≥ 0 keeps the forces of pass 2 the exact gradient (0 when intact).
            let dd = (D * D) as f64;
            *wi = 0.5 * mat.kappa * th * th + 0.5 * s + 0.5 * th * th * (pwi.k2 - ms / dd);
        });
}

/// The scalar loops, one lane at a time: the reference the lane-array loops
/// ([`super::corrected_lanes`]) are tested against.
#[doc(hidden)]
pub mod reference {
    use super::*;
    use crate::bond_list::BlockSlots;
    use crate::kernel::exceeds;
    use crate::kernel::portable::{for_each_slot, SlotKind};

    /// (ξ, Y, num = 2ξ·η + η·η, |Y|²) of a bond.
    #[inline(always)]
    fn geometry<const D: usize>(
        x: &[&[f64]; D],
        u: &[&[f64]; D],
        xi0: &[f64; D],
        ui: &[f64; D],
        j: usize,
    ) -> ([f64; D], [f64; D], f64, f64) {
        let mut xi = [0.0; D];
        let mut y = [0.0; D];
        let (mut xe, mut ee, mut yy) = (0.0, 0.0, 0.0);
        for c in 0..D {
            let a = x[c][j] - xi0[c];
            let e = u[c][j] - ui[c];
            xi[c] = a;
            y[c] = a + e;
            xe += a * e;
            ee += e * e;
            yy += y[c] * y[c];
        }
        (xi, y, 2.0 * xe + ee, yy)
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

    /// 1/r0² per lane of a slot (once for a regular slot, whose lanes share r0).
    #[inline(always)]
    fn inv_sq(r0: &[f64; LANES], kind: SlotKind) -> [f64; LANES] {
        match kind {
            SlotKind::Regular(_) => [1.0 / (r0[0] * r0[0]); LANES],
            SlotKind::Irregular(_) => {
                let mut o = [0.0; LANES];
                for l in 0..LANES {
                    if r0[l] > 0.0 {
                        o[l] = 1.0 / (r0[l] * r0[l]);
                    }
                }
                o
            }
        }
    }

    /// (Σ Vβ a e, Σ Vβ s r0 e) per lane of one block.
    #[allow(clippy::too_many_arguments)]
    pub fn dil_block<const D: usize, I: Infl, B: Beta>(
        x: &[&[f64]; D],
        u: &[&[f64]; D],
        vol: &[f64],
        pw: &WeightTable,
        s: &BlockSlots,
        reg_intact: &[u8],
        irr_intact: &[u8],
        i0: usize,
        lanes: usize,
        w: W<I, B>,
    ) -> [[f64; 2]; LANES] {
        let (xi0, ui) = (own::<D>(x, i0, lanes), own::<D>(u, i0, lanes));
        let mut acc = [[0.0; 2]; LANES];
        for_each_slot(s, reg_intact, irr_intact, |m, j, r0, kind| {
            let inv = inv_sq(&r0, kind);
            for l in 0..LANES {
                if m & (1 << l) != 0 {
                    let (xi, _, num, yy) = geometry::<D>(x, u, &xi0[l], &ui[l], j[l]);
                    let e = num / (yy.sqrt() + r0[l]);
                    let (phi, n) = basis::<D>(&xi, r0[l]);
                    let (a, sd) = bond_weights::<D>(
                        &pw.get(i0 + l),
                        w.i.omega_r0(r0[l]),
                        r0[l],
                        inv[l],
                        &phi,
                        &n,
                    );
                    let ve = vol[j[l]] * w.b.beta(r0[l]) * e;
                    acc[l][0] += a * ve;
                    acc[l][1] += sd * r0[l] * ve;
                }
            }
        });
        acc
    }

    /// Force per lane of one block (and, with `BREAK`, the breaking of over-stretched bonds
    /// after their force is taken, as in the plain loops); returns the directed bonds broken.
    #[allow(clippy::too_many_arguments)]
    pub fn force_block<const D: usize, const MAXA: bool, const BREAK: bool, I: Infl, B: Beta>(
        p: &ForceInputs<D>,
        pw: &WeightTable,
        s: &BlockSlots,
        reg_intact: &mut [u8],
        irr_intact: &mut [u8],
        i0: usize,
        lanes: usize,
        w: W<I, B>,
        out: &mut [f64],
    ) -> u64 {
        let (xi0, ui) = (own::<D>(&p.x, i0, lanes), own::<D>(&p.u, i0, lanes));
        let mut acc = [[0.0; D]; LANES];
        let mut breaks: Vec<(SlotKind, u8)> = Vec::new();
        for_each_slot(s, reg_intact, irr_intact, |m, j, r0, kind| {
            let inv = inv_sq(&r0, kind);
            let mut brk = 0u8;
            for l in 0..LANES {
                if m & (1 << l) == 0 {
                    continue;
                }
                let (i, j, r0) = (i0 + l, j[l], r0[l]);
                let (xi, y, num, yy) = geometry::<D>(&p.x, &p.u, &xi0[l], &ui[l], j);
                let ylen = yy.sqrt();
                let den = ylen + r0;
                if yy > 0.0 {
                    let (phi, n) = basis::<D>(&xi, r0);
                    let wr = w.i.omega_r0(r0);
                    // (t_ij + t_ji)·(|Y| + r0), each end with its own weights and state.
                    let mut f = 0.0;
                    for q in [i, j] {
                        let (a, sd) = bond_weights::<D>(&pw.get(q), wr, r0, inv[l], &phi, &n);
                        let [pq, thq] = p.coef[q];
                        f += pq * a * den + sd * (num - r0 * thq * den);
                    }
                    let t = p.vol[j] * w.b.beta(r0) * f / (den * ylen);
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
}
