//! Kernel tests: the vector loops against the portable ones, and the length checks of
//! every safe entry point.

use solid_kernels::bond_list::{build_bond_list, BondList, LANES};
use solid_kernels::kernel::*;
#[cfg(target_arch = "x86_64")]
use solid_kernels::kernel::{avx512, portable};
#[macro_use]
mod common;

use common::jittered_lattice;
use solid_kernels::testing::lcg;

/// A lattice with a jittered corner (irregular slots) and a random displacement.
fn body(dim: usize) -> (Vec<f64>, Vec<f64>, BondList) {
    let mut uniform = lcg(7);
    let mut rnd = move || uniform() - 0.5;
    let (x, u) = jittered_lattice(dim, &mut rnd);
    let bonds = build_bond_list(dim, &x, 3.015, &|_, _| true);
    (x, u, bonds)
}

/// The AVX-512 block loops agree with the portable ones to 1e-12 (relative to the
/// largest term) and break the same bonds: 2D and 3D, regular and irregular slots,
/// each influence function with and without the partial volume, both stretch rules.
#[cfg(target_arch = "x86_64")]
#[test]
fn vector_loops_match_portable_loops() {
    if !simd() {
        eprintln!("no AVX-512 here: nothing to compare");
        return;
    }
    fn check<const D: usize, const MAXA: bool, I: Infl, B: Beta>(w: W<I, B>) {
        let (x, u, bonds) = body(D);
        let n = bonds.num_particles();
        let (xs, us) = (Soa::from_aos(D, &x), Soa::from_aos(D, &u));
        let (xs, us) = (xs.comps::<D>(), us.comps::<D>());
        let vol: Vec<f64> = (0..n).map(|i| 1.0 + 0.1 * (i % 3) as f64).collect();
        // Two interleaved blocks with their own critical stretch.
        let blk: Vec<u32> = (0..n).map(|i| (i % 5 == 0) as u32).collect();
        let coef: Vec<[f64; 2]> = (0..n).map(|i| [1.0 + i as f64 * 1e-3, 2.0]).collect();
        let sc: Vec<f32> = blk
            .iter()
            .map(|&b| if b == 1 { 2.0e-3 } else { 1.2e-3 })
            .collect();
        let p = ForceInputs::<D> {
            x: xs,
            u: us,
            vol: &vol,
            blk: &blk,
            coef: &coef,
            sc: &sc,
        };
        let (mut worst, mut scale, mut broke) = (0.0f64, 0.0f64, 0u64);
        let (nreg, nirr) = bonds.slot_counts();
        assert!(nreg > 0 && nirr > 0);
        for b in 0..bonds.num_blocks() {
            let s = bonds.block(b);
            let (ri, ii) = bonds.block_intact_masks(b);
            let lanes = (n - b * LANES).min(LANES);
            let first = b * LANES;
            let a = portable::dil_block::<D, _, _>(&xs, &us, &vol, &s, ri, ii, first, lanes, w);
            // SAFETY: `simd` checked above.
            let v = unsafe {
                avx512::dil_block::<D, _, _>(&xs, &us, &vol, &s, ri, ii, first, lanes, w)
            };
            for l in 0..lanes {
                worst = worst.max((a[l] - v[l]).abs());
                scale = scale.max(a[l].abs());
            }
            let (mut ra, mut ia) = (ri.to_vec(), ii.to_vec());
            let (mut rv, mut iv) = (ri.to_vec(), ii.to_vec());
            let (mut fa, mut fv) = (vec![0.0; lanes * D], vec![0.0; lanes * D]);
            let ba = portable::force_block::<D, MAXA, true, _, _>(
                &p, &s, &mut ra, &mut ia, first, lanes, w, &mut fa,
            );
            // SAFETY: `simd` checked above.
            let bv = unsafe {
                avx512::force_block::<D, MAXA, true, _, _>(
                    &p, &s, &mut rv, &mut iv, first, lanes, w, &mut fv,
                )
            };
            assert_eq!(
                (ba, &ra, &ia),
                (bv, &rv, &iv),
                "block {b}: same bonds break"
            );
            broke += ba;
            let fs = fa.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (a, v) in fa.iter().zip(&fv) {
                assert!((a - v).abs() <= 1e-12 * fs, "block {b}: force {a} vs {v}");
            }
        }
        assert!(
            worst <= 1e-12 * scale,
            "dilatation sums differ by {worst} of {scale}"
        );
        assert!(broke > 0 && (broke as usize) < bonds.num_directed() / 2);
    }
    each_weight_case!(check);
}

/// Owned inputs of every safe kernel entry for the [`body`] lattice (2D: 117 particles).
struct Fixture {
    dim: usize,
    x: Vec<f64>,
    xs: Soa,
    u: Vec<f64>,
    us: Soa,
    vol: Vec<f64>,
    blk: Vec<u32>,
    mats: Vec<BlockMaterial>,
    m: Vec<f64>,
    bonds: BondList,
}

impl Fixture {
    fn new(dim: usize) -> Fixture {
        let (x, u, bonds) = body(dim);
        let n = bonds.num_particles();
        let mat = BlockMaterial {
            kappa: 1.0e10,
            mu: 6.0e9,
            alpha: 0.8,
            tau: 0.0,
            density: 2500.0,
            model: ForceModel::Lps,
        };
        Fixture {
            dim,
            xs: Soa::from_aos(dim, &x),
            us: Soa::from_aos(dim, &u),
            x,
            u,
            vol: vec![1.0; n],
            blk: vec![0; n],
            mats: vec![mat],
            m: vec![1.0; n],
            bonds,
        }
    }

    fn n(&self) -> usize {
        self.bonds.num_particles()
    }

    fn ctx(&self) -> Ctx<'_> {
        Ctx {
            dim: self.dim,
            positions: &self.x,
            positions_soa: &self.xs,
            volumes: &self.vol,
            block: &self.blk,
            weight: WeightFn {
                influence: Influence::One,
                horizon: 3.015,
                beta_spacing: None,
            },
            materials: &self.mats,
            m: &self.m,
            correction: None,
            only_blocks: None,
        }
    }
}

#[test]
fn full_length_inputs_run_every_entry() {
    for dim in [2, 3] {
        let mut fx = Fixture::new(dim);
        let n = fx.n();
        let (mut th, mut coef) = (vec![0.0; n], vec![[0.0; 2]; n]);
        let mut m = vec![0.0; n];
        weighted_volume(&fx.ctx(), &fx.bonds, &mut m);
        fx.m = m;
        let c = fx.ctx();
        let p = vec![0.0; n];
        dilatation_and_coefficients(&c, &fx.bonds, &fx.us, &p, Some(&p), &mut th, &mut coef);
        let mut f = vec![0.0; n * dim];
        force_only(
            &c,
            &fx.bonds,
            &fx.us,
            &coef,
            Some(&vec![0.0; n * dim]),
            &mut f,
        );
        let mut w = vec![0.0; n];
        strain_energy_density(&c, &fx.bonds, &fx.u, &th, &mut w);
        damage(&fx.bonds, &fx.vol, &mut w);
        let mut bonds = fx.bonds.clone();
        let sc = vec![f32::INFINITY; n];
        let mut g = vec![0.0; n * dim];
        assert_eq!(
            force_and_break(
                &c,
                &mut bonds,
                &fx.us,
                &coef,
                &sc,
                StretchRule::Min,
                None,
                &mut g
            ),
            0
        );
        assert_eq!(f, g, "force_only and force_and_break agree");
        assert_eq!(break_only(&c, &mut bonds, &fx.u, &sc, StretchRule::Min), 0);
    }
}

#[test]
fn passes_restricted_to_blocks_compute_those_blocks_as_the_full_passes_do() {
    // Every other block (of LANES particles): θ, the coefficients and the force there
    // bit for bit the full passes', the other blocks' outputs untouched.
    for dim in [2, 3] {
        let mut fx = Fixture::new(dim);
        let n = fx.n();
        let mut m = vec![0.0; n];
        weighted_volume(&fx.ctx(), &fx.bonds, &mut m);
        fx.m = m;
        let p = vec![1.0e5; n];
        let full = fx.ctx();
        let (mut th, mut coef) = (vec![0.0; n], vec![[0.0; 2]; n]);
        dilatation_and_coefficients(&full, &fx.bonds, &fx.us, &p, None, &mut th, &mut coef);
        let mut f = vec![0.0; n * dim];
        force_only(&full, &fx.bonds, &fx.us, &coef, None, &mut f);
        let only: Vec<bool> = (0..fx.bonds.num_blocks()).map(|b| b % 2 == 0).collect();
        assert!(only.iter().any(|&b| !b), "more than one block");
        let part = Ctx {
            only_blocks: Some(&only),
            ..fx.ctx()
        };
        let sentinel = -7.0;
        let (mut th2, mut coef2) = (vec![sentinel; n], vec![[sentinel; 2]; n]);
        dilatation_and_coefficients(&part, &fx.bonds, &fx.us, &p, None, &mut th2, &mut coef2);
        // The force of the marked blocks needs the coefficients of their families.
        let mut f2 = vec![sentinel; n * dim];
        force_only(&part, &fx.bonds, &fx.us, &coef, None, &mut f2);
        for i in 0..n {
            let marked = only[i / LANES];
            let (t, c) = if marked {
                (th[i], coef[i])
            } else {
                (sentinel, [sentinel; 2])
            };
            assert_eq!((th2[i], coef2[i]), (t, c), "dim {dim}, particle {i}");
            for k in 0..dim {
                let want = if marked { f[i * dim + k] } else { sentinel };
                assert_eq!(f2[i * dim + k], want, "dim {dim}, particle {i}");
            }
        }
    }
}

/// `force_and_break` on `fx` with critical stretches and coefficients of the given
/// lengths and an optional body force (each test shortens one of them).
fn force_and_break_with(fx: &Fixture, sc_len: usize, coef_len: usize, body: Option<&[f64]>) {
    let mut bonds = fx.bonds.clone();
    let mut f = vec![0.0; fx.dim * fx.n()];
    let sc = vec![1.0e-3f32; sc_len];
    let coef = vec![[0.0; 2]; coef_len];
    let rule = if body.is_some() {
        StretchRule::MaxAcross
    } else {
        StretchRule::Min
    };
    force_and_break(
        &fx.ctx(),
        &mut bonds,
        &fx.us,
        &coef,
        &sc,
        rule,
        body,
        &mut f,
    );
}

#[test]
#[should_panic(expected = "force_and_break: critical stretch has 116 values for 117 particles")]
fn force_and_break_refuses_a_short_critical_stretch() {
    let fx = Fixture::new(2);
    force_and_break_with(&fx, fx.n() - 1, fx.n(), None);
}

#[test]
#[should_panic(expected = "force_and_break: coefficients has 116 values for 117 particles")]
fn force_and_break_refuses_short_coefficients() {
    let fx = Fixture::new(2);
    force_and_break_with(&fx, fx.n(), fx.n() - 1, None);
}

#[test]
#[should_panic(expected = "force_and_break: body force has 2103 values for 702 particles")]
fn force_and_break_refuses_a_short_body_force() {
    let fx = Fixture::new(3);
    let body = vec![0.0; 3 * fx.n() - 3];
    force_and_break_with(&fx, fx.n(), fx.n(), Some(&body));
}

#[test]
#[should_panic(
    expected = "force_only: displacement holds 116 particles × 2 components for 117 particles × 2"
)]
fn force_only_refuses_a_short_displacement() {
    let fx = Fixture::new(2);
    let n = fx.n();
    let u = Soa::from_aos(2, &fx.u[..2 * (n - 1)]);
    let mut f = vec![0.0; 2 * n];
    force_only(&fx.ctx(), &fx.bonds, &u, &vec![[0.0; 2]; n], None, &mut f);
}

#[test]
#[should_panic(
    expected = "force_only: force output has 232 values for 117 particles (expected 234)"
)]
fn force_only_refuses_a_short_output() {
    let fx = Fixture::new(2);
    let n = fx.n();
    let mut f = vec![0.0; 2 * n - 2];
    force_only(
        &fx.ctx(),
        &fx.bonds,
        &fx.us,
        &vec![[0.0; 2]; n],
        None,
        &mut f,
    );
}

#[test]
#[should_panic(
    expected = "dilatation_and_coefficients: pore pressure has 116 values for 117 particles"
)]
fn dilatation_refuses_a_short_pressure() {
    let fx = Fixture::new(2);
    let n = fx.n();
    let (mut th, mut coef) = (vec![0.0; n], vec![[0.0; 2]; n]);
    let p = vec![0.0; n - 1];
    dilatation_and_coefficients(&fx.ctx(), &fx.bonds, &fx.us, &p, None, &mut th, &mut coef);
}

#[test]
#[should_panic(expected = "dilatation_and_coefficients: volumes has 116 values for 117 particles")]
fn dilatation_refuses_short_volumes() {
    let mut fx = Fixture::new(2);
    let n = fx.n();
    fx.vol.pop();
    let (mut th, mut coef) = (vec![0.0; n], vec![[0.0; 2]; n]);
    let p = vec![0.0; n];
    dilatation_and_coefficients(&fx.ctx(), &fx.bonds, &fx.us, &p, None, &mut th, &mut coef);
}

#[test]
#[should_panic(
    expected = "dilatation_and_coefficients: coefficient output has 701 values for 702 particles"
)]
fn dilatation_refuses_a_short_coefficient_output() {
    let fx = Fixture::new(3);
    let n = fx.n();
    let (mut th, mut coef) = (vec![0.0; n], vec![[0.0; 2]; n - 1]);
    let p = vec![0.0; n];
    dilatation_and_coefficients(&fx.ctx(), &fx.bonds, &fx.us, &p, None, &mut th, &mut coef);
}

#[test]
#[should_panic(expected = "break_only: critical stretch has 116 values for 117 particles")]
fn break_only_refuses_a_short_critical_stretch() {
    let fx = Fixture::new(2);
    let mut bonds = fx.bonds.clone();
    let sc = vec![1.0e-3f32; fx.n() - 1];
    break_only(&fx.ctx(), &mut bonds, &fx.u, &sc, StretchRule::Min);
}

#[test]
#[should_panic(expected = "weighted_volume: block ids has 116 values for 117 particles")]
fn weighted_volume_refuses_short_block_ids() {
    let mut fx = Fixture::new(2);
    fx.blk.pop();
    let mut m = vec![0.0; fx.n()];
    weighted_volume(&fx.ctx(), &fx.bonds, &mut m);
}

#[test]
#[should_panic(expected = "damage: output has 116 values for 117 particles")]
fn damage_refuses_a_short_output() {
    let fx = Fixture::new(2);
    let mut out = vec![0.0; fx.n() - 1];
    damage(&fx.bonds, &fx.vol, &mut out);
}

#[test]
#[should_panic(expected = "strain_energy_density: dilatation has 116 values for 117 particles")]
fn strain_energy_density_refuses_a_short_dilatation() {
    let fx = Fixture::new(2);
    let n = fx.n();
    let mut out = vec![0.0; n];
    strain_energy_density(&fx.ctx(), &fx.bonds, &fx.u, &vec![0.0; n - 1], &mut out);
}
