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
