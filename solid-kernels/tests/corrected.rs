//! The corrected lane-array loops (both builds: portable and, where the CPU has it, AVX2)
//! against the scalar reference loops: the same bits, and the same bonds broken.

use solid_kernels::bond_list::{build_bond_list, BondList, LANES};
use solid_kernels::kernel::corrected::reference;
use solid_kernels::kernel::corrected_lanes::{self, base};
use solid_kernels::kernel::*;
#[macro_use]
mod common;

use common::jittered_lattice;
use solid_kernels::testing::lcg;

/// A lattice with a jittered corner (irregular slots), a random displacement, random
/// weights and coefficients.
fn inputs(dim: usize) -> (Vec<f64>, Vec<f64>, BondList, WeightTable, Vec<[f64; 2]>) {
    let mut uniform = lcg(3);
    let mut rnd = move || uniform() - 0.5;
    let (x, u) = jittered_lattice(dim, &mut rnd);
    let bonds = build_bond_list(dim, &x, 3.015, &|_, _| true);
    let n = bonds.num_particles();
    let w: Vec<ParticleWeights> = (0..n)
        .map(|_| ParticleWeights {
            u: 1.0 + 0.1 * rnd(),
            b: 2.0 + 0.1 * rnd(),
            k2: 0.3 + 0.1 * rnd(),
            lambda: std::array::from_fn(|_| 0.05 * rnd()),
            t: std::array::from_fn(|_| 0.05 * rnd()),
        })
        .collect();
    let coef = (0..n).map(|_| [1.0 + rnd(), 1e-3 * rnd()]).collect();
    (x, u, bonds, WeightTable::from_particles(dim, &w), coef)
}

/// A force loop on one block: (regular masks, irregular masks, output) → bonds broken.
type BlockLoop<'a> = dyn Fn(&mut [u8], &mut [u8], &mut [f64]) -> u64 + 'a;

#[test]
fn lane_loops_give_the_bits_of_the_scalar_loops() {
    fn check<const D: usize, const MAXA: bool, I: Infl, B: Beta>(w: W<I, B>) {
        let (x, u, bonds, pw, coef) = inputs(D);
        let n = bonds.num_particles();
        let (xs, us) = (Soa::from_aos(D, &x), Soa::from_aos(D, &u));
        let (xs, us) = (xs.comps::<D>(), us.comps::<D>());
        let vol: Vec<f64> = (0..n).map(|i| 1.0 + 0.1 * (i % 3) as f64).collect();
        let blk: Vec<u32> = (0..n).map(|i| (i % 5 == 0) as u32).collect();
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
        let (nreg, nirr) = bonds.slot_counts();
        assert!(nreg > 0 && nirr > 0);
        let mut broke = 0;
        for b in 0..bonds.num_blocks() {
            let s = bonds.block(b);
            let (ri, ii) = bonds.block_intact_masks(b);
            let lanes = (n - b * LANES).min(LANES);
            let first = b * LANES;
            let want =
                reference::dil_block::<D, _, _>(&xs, &us, &vol, &pw, &s, ri, ii, first, lanes, w);
            let got = [
                base::dil_block::<D, _, _>(&xs, &us, &vol, &pw, &s, ri, ii, first, lanes, w),
                corrected_lanes::dil_block::<D, _, _>(
                    &xs, &us, &vol, &pw, &s, ri, ii, first, lanes, w,
                ),
            ];
            for g in got {
                for l in 0..lanes {
                    assert_eq!(
                        g[l].map(f64::to_bits),
                        want[l].map(f64::to_bits),
                        "block {b} lane {l}"
                    );
                }
            }
            let run = |f: &BlockLoop| {
                let (mut r, mut i, mut out) = (ri.to_vec(), ii.to_vec(), vec![0.0; lanes * D]);
                let k = f(&mut r, &mut i, &mut out);
                (k, r, i, out.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
            };
            let want = run(&|r, i, o| {
                reference::force_block::<D, MAXA, true, _, _>(&p, &pw, &s, r, i, first, lanes, w, o)
            });
            let got = [
                run(&|r, i, o| {
                    base::force_block::<D, MAXA, true, _, _>(&p, &pw, &s, r, i, first, lanes, w, o)
                }),
                run(&|r, i, o| {
                    corrected_lanes::force_block::<D, MAXA, true, _, _>(
                        &p, &pw, &s, r, i, first, lanes, w, o,
                    )
                }),
            ];
            for g in got {
                assert!(g == want, "block {b}: force or breaking differs");
            }
            broke += want.0;
        }
        assert!(
            broke > 0 && (broke as usize) < bonds.num_directed() / 2,
            "{broke}"
        );
    }
    each_weight_case!(check);
}

/// The weights of the uniform-slot test: in the lattice part one set per parity of the
/// row (so a slot's two ends may differ, and rows repeat), each field moved by a few ulps per particle as rounding
/// does; random ones in the jittered part.
fn near_uniform_weights(dim: usize, x: &[f64], rnd: &mut impl FnMut() -> f64) -> WeightTable {
    let n = x.len() / dim;
    let shared = ParticleWeights {
        u: 1.0,
        b: 2.0,
        k2: 0.3,
        lambda: std::array::from_fn(|k| 0.01 * (k as f64 + 1.0)),
        t: std::array::from_fn(|k| 0.02 * (k as f64 - 2.5)),
    };
    let w: Vec<ParticleWeights> = (0..n)
        .map(|i| {
            if x[i * dim] > 8.5 {
                ParticleWeights {
                    u: 1.0 + 0.1 * rnd(),
                    b: 2.0 + 0.1 * rnd(),
                    k2: 0.3,
                    lambda: std::array::from_fn(|_| 0.05 * rnd()),
                    t: std::array::from_fn(|_| 0.05 * rnd()),
                }
            } else {
                let parity = |c: usize| (x[i * dim + c] as usize % 2) as f64;
                let row = 1.0 + 0.05 * parity(1) + 0.03 * parity(dim - 1);
                let mut ulps = || row * (1.0 + 4.0 * f64::EPSILON * rnd());
                ParticleWeights {
                    u: shared.u * ulps(),
                    b: shared.b * ulps(),
                    k2: shared.k2,
                    lambda: shared.lambda.map(|v| v * ulps()),
                    t: shared.t.map(|v| v * ulps()),
                }
            }
        })
        .collect();
    WeightTable::from_particles(dim, &w)
}

#[test]
fn uniform_slots_move_the_corrected_passes_by_rounding_only_and_do_not_depend_on_threads() {
    fn check<const D: usize, I: Infl, B: Beta>(w: W<I, B>, wf: WeightFn) {
        let mut uniform = lcg(11);
        let mut rnd = move || uniform() - 0.5;
        let (x, u) = jittered_lattice(D, &mut rnd);
        let bonds = build_bond_list(D, &x, 3.015, &|_, _| true);
        let n = bonds.num_particles();
        let general = near_uniform_weights(D, &x, &mut rnd);
        let slots_on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| UniformSlots::build(D, &x, &bonds, &general, wf, None))
        };
        let slots = slots_on(1);
        assert_eq!(slots, slots_on(2), "the table depends on the thread count");
        // With classes of bit-identical weights the table is the same as without them,
        // also where one class holds the jittered part (equal weights, bond vectors not).
        let class: Vec<u32> = (0..n)
            .map(|i| {
                let parity = |c: usize| x[i * D + c] as u32 % 2;
                if x[i * D] > 8.5 {
                    4
                } else {
                    parity(1) + 2 * parity(D - 1)
                }
            })
            .collect();
        let first: Vec<usize> = (0..n)
            .map(|i| (0..n).find(|&k| class[k] == class[i]).unwrap())
            .collect();
        let exact = WeightTable::from_particles(
            D,
            &(0..n).map(|i| general.get(first[i])).collect::<Vec<_>>(),
        );
        assert_eq!(
            UniformSlots::build(D, &x, &bonds, &exact, wf, Some(&class)),
            UniformSlots::build(D, &x, &bonds, &exact, wf, None),
            "the classes change the table"
        );
        let share = slots.uniform_share();
        assert!(share > 0.3 && share < 0.95, "uniform share {share}");
        let uniform_count = (share * slots.len() as f64) as usize;
        assert!(
            slots.distinct() < uniform_count / 2,
            "{} sets for {uniform_count} slots",
            slots.distinct()
        );
        let mut fast = general.clone();
        fast.set_uniform_slots(slots);

        let (xs, us) = (Soa::from_aos(D, &x), Soa::from_aos(D, &u));
        let (xs, us) = (xs.comps::<D>(), us.comps::<D>());
        let vol = vec![1.0; n];
        let blk = vec![0u32; n];
        let sc = vec![1.2e-3f32; n];
        let coef: Vec<[f64; 2]> = (0..n).map(|_| [1.0 + rnd(), 1e-3 * rnd()]).collect();
        let p = ForceInputs::<D> {
            x: xs,
            u: us,
            vol: &vol,
            blk: &blk,
            coef: &coef,
            sc: &sc,
        };
        // (dilatation sums, forces, masks after breaking) of every block under `pw`.
        let passes = |pw: &WeightTable, portable: bool| {
            let (mut dil, mut force, mut masks) = (Vec::new(), Vec::new(), Vec::new());
            let mut broke = 0;
            for b in 0..bonds.num_blocks() {
                let s = bonds.block(b);
                let (ri, ii) = bonds.block_intact_masks(b);
                let (first, lanes) = (b * LANES, (n - b * LANES).min(LANES));
                let d = if portable {
                    base::dil_block::<D, _, _>(&xs, &us, &vol, pw, &s, ri, ii, first, lanes, w)
                } else {
                    corrected_lanes::dil_block::<D, _, _>(
                        &xs, &us, &vol, pw, &s, ri, ii, first, lanes, w,
                    )
                };
                dil.extend(d[..lanes].iter().flatten().copied());
                let (mut r, mut i, mut out) = (ri.to_vec(), ii.to_vec(), vec![0.0; lanes * D]);
                broke += if portable {
                    base::force_block::<D, false, true, _, _>(
                        &p, pw, &s, &mut r, &mut i, first, lanes, w, &mut out,
                    )
                } else {
                    corrected_lanes::force_block::<D, false, true, _, _>(
                        &p, pw, &s, &mut r, &mut i, first, lanes, w, &mut out,
                    )
                };
                force.extend(out);
                masks.push((r, i));
            }
            assert!(broke > 0, "no bond broke");
            (dil, force, masks)
        };
        let close = |a: &[f64], b: &[f64], what: &str| {
            let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let worst = a
                .iter()
                .zip(b)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            assert!(worst <= 1e-12 * scale, "{what}: {worst:e} of {scale:e}");
            worst
        };
        for portable in [true, false] {
            let (d0, f0, m0) = passes(&general, portable);
            let (d1, f1, m1) = passes(&fast, portable);
            close(&d0, &d1, "dilatation sums");
            let moved = close(&f0, &f1, "forces");
            assert!(moved > 0.0 || d0 != d1, "the uniform path was not taken");
            assert!(m0 == m1, "other bonds broke");
        }
    }
    let (beta, gauss) = (
        Lammps::new(3.015, 1.0),
        Gauss {
            inv_d2: 1.0 / (3.015f64 * 3.015),
        },
    );
    let wf = |influence, beta_spacing| WeightFn {
        influence,
        horizon: 3.015,
        beta_spacing,
    };
    check::<2, _, _>(
        W { i: Inv, b: beta },
        wf(Influence::InverseDistance, Some(1.0)),
    );
    check::<3, _, _>(
        W { i: Inv, b: beta },
        wf(Influence::InverseDistance, Some(1.0)),
    );
    check::<3, _, _>(
        W {
            i: gauss,
            b: NoBeta,
        },
        wf(Influence::Gaussian, None),
    );
}
