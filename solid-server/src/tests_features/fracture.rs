//! Fracture: the `interface` rule for the critical stretch of cross-block bonds, and ADR
//! quasi-static fracture of a bar.

use super::*;
use crate::SolidError;
use nalgebra::Matrix3;

/// Bond stretch as the breaking test sees it: (2ξ·η + η·η) / (r0 (|Y| + r0)), r0 the
/// stored (f32) length.
fn stretch(m: &SolidModel, i: usize, j: usize, r0: f64) -> f64 {
    let d = m.dim();
    let (x, u) = (m.positions(), m.displacement());
    let (mut num, mut yy) = (0.0, 0.0);
    for k in 0..d {
        let (xi, eta) = (x[j * d + k] - x[i * d + k], u[j * d + k] - u[i * d + k]);
        num += 2.0 * xi * eta + eta * eta;
        yy += (xi + eta) * (xi + eta);
    }
    num / (r0 * (yy.sqrt() + r0))
}

// ---------------------------------------------------------------------------------------
// 3. Interface rule for cross-block bonds.
// ---------------------------------------------------------------------------------------

#[test]
fn interface_stronger_keeps_and_weaker_breaks_cross_bonds() {
    // Plate 16a × 8a: block 0 (x < 8a) s_c = 1e-3, block `strong` (x > 8a) s_c = 3e-3.
    // Uniform isotropic stretch s = 2e-3 (every bond's stretch is s), held by a `hold` set
    // on all particles, one Verlet step. Block-0 bonds break and block-1 bonds survive
    // with either rule; cross bonds take min (weaker: break) or max (stronger: survive).
    let s = 2.0e-3;
    for (rule, cross_break) in [("weaker", true), ("stronger", false)] {
        let mut cfg = plate(
            16,
            8,
            "strain",
            &format!(
                "interface = \"{rule}\"\n\
                 [[boundary]]\nname = \"all\"\nregion = {{ x = [0.0, 16.0e-3], y = [0.0, 8.0e-3] }}\nkind = \"hold\"\n"
            ),
        );
        cfg.material.critical_stretch = Some(1.0e-3);
        let mut strong = cfg.material.clone();
        strong.critical_stretch = Some(3.0e-3);
        cfg.block.push(crate::config::BlockConfig {
            name: "strong".into(),
            region: Some(crate::config::RegionConfig {
                x: [8.0e-3, 16.0e-3],
                y: [0.0, 8.0e-3],
                z: None,
                r: None,
            }),
            mesh_region: None,
            material: strong,
        });
        with_gradient(&mut cfg, &Matrix3::from_diagonal_element(s), &[0.0; 3]);
        let mut m = crate::test_support::model(&cfg).expect("model");
        assert_eq!(m.broken_bonds(), 0);
        let dt = m.stable_time_step();
        let st = m.advance(0.0, dt).expect("advance");
        assert_eq!(st.substeps, 1);
        let u_err = (0..m.num_particles())
            .map(|i| (m.displacement()[2 * i] - s * m.positions()[2 * i]).abs())
            .fold(0.0, f64::max);
        assert!(u_err < 1e-20, "hold keeps the stretch: {u_err}");
        // [intact, broken] directed counts: block 0, block 1, cross.
        let mut count = [[0u64; 2]; 3];
        let ids = m.block_ids();
        for i in 0..m.num_particles() {
            m.bonds().for_each(i, |b| {
                let kind = match (ids[i], ids[b.j]) {
                    (0, 0) => 0,
                    (1, 1) => 1,
                    _ => 2,
                };
                count[kind][usize::from(!b.intact)] += 1;
            });
        }
        eprintln!(
            "interface {rule}: [intact, broken] block0 {:?} block1 {:?} cross {:?}",
            count[0], count[1], count[2]
        );
        assert!(count.iter().all(|c| c[0] + c[1] > 0));
        assert_eq!(count[0][0], 0, "{rule}: every block-0 bond breaks");
        assert_eq!(count[1][1], 0, "{rule}: no block-1 bond breaks");
        let cross = count[2][0] + count[2][1];
        assert_eq!(count[2][1], if cross_break { cross } else { 0 }, "{rule}");
        assert_eq!(2 * m.broken_bonds(), count[0][1] + count[2][1]);
        assert_eq!(st.newly_broken, m.broken_bonds());
    }
}

// ---------------------------------------------------------------------------------------
// 7. ADR quasi-static fracture.
// ---------------------------------------------------------------------------------------

/// Largest stretch over the intact bonds (as the breaking test computes it), and the
/// largest ratio of an intact bond's stretch to its critical stretch.
fn stretch_extremes(m: &SolidModel) -> (f64, f64) {
    let mut intact = f64::NEG_INFINITY;
    let mut over = 0.0f64;
    let sc = m.critical_stretch();
    for i in 0..m.num_particles() {
        m.bonds().for_each(i, |b| {
            if b.intact {
                let s = stretch(m, i, b.j, b.r0);
                intact = intact.max(s);
                over = over.max(s / (sc[i].min(sc[b.j]) as f64));
            }
        });
    }
    (intact, over)
}

#[test]
fn adr_bar_holds_below_and_breaks_above_the_critical_stretch() {
    // Plane-stress bar 30a × 5a, s_c = 1e-4: the left grip (x < 2a) on an x roller, the
    // right grip (x > 28a) at u_x = t (the load parameter t is the grip displacement U,
    // m); y free everywhere (the bar narrows). Nominal strain ε = U / 27a (the innermost
    // grip columns are 27a apart). The most stretched bond, at the corner next to the
    // right grip, carries 1.43 ε, so the elastic steps are ε = 0.3 and 0.6 s_c.
    // Elastic steps: Ok (converged), nothing breaks, every bond below s_c, the two grip
    // reactions balance, and the response is linear: R(0.6)/R(0.3) = 2 (to 1e-3: geometric
    // nonlinearity O(s_c), ADR tolerance 1e-8).
    // ε = 1.5 s_c: every axial bond is over-stretched at once, bonds break within the load
    // step, which ends (as `advance` documents: relax, break, repeat until no bond breaks)
    // converged with no intact bond above s_c; the damaged bar is much softer (reaction
    // below half the linear extrapolation). ε = 2 s_c: nothing more breaks (measured), so
    // the damaged network answers linearly, R(2)/R(1.5) = 4/3 (1e-3).
    let sc = 1.0e-4;
    let l_free = 27.0 * A;
    let extra = "[integrator]\nkind = \"adr\"\ntolerance = 1.0e-8\nmax_iterations = 200000\n\
                 [[boundary]]\nname = \"left\"\nregion = { x = [0.0, 2.0e-3], y = [0.0, 5.0e-3] }\nkind = \"roller\"\ncomponent = \"x\"\n\
                 [[boundary]]\nname = \"right\"\nregion = { x = [28.0e-3, 30.0e-3], y = [0.0, 5.0e-3] }\nkind = \"displacement\"\ncomponent = \"x\"\nrate = 1.0\n";
    let mut cfg = plate(30, 5, "stress", extra);
    cfg.material.critical_stretch = Some(sc);
    let mut m = crate::test_support::model(&cfg).expect("model");
    let np = m.num_particles();
    // Grip reaction, N/m: minus the x force the bar exerts on the grip's particles.
    let reaction = |m: &SolidModel, right: bool| -> f64 {
        (0..np)
            .filter(|&i| {
                let x = m.positions()[2 * i];
                if right {
                    x > 28.0e-3
                } else {
                    x < 2.0e-3
                }
            })
            .map(|i| -m.force_density()[2 * i] * m.volumes()[i])
            .sum()
    };
    let free_force = |m: &SolidModel| -> f64 {
        (0..np)
            .filter(|&i| (2.0e-3..28.0e-3).contains(&m.positions()[2 * i]))
            .map(|i| max_abs(&m.force_density()[2 * i..2 * i + 2]))
            .fold(0.0, f64::max)
    };
    let bond_force_scale = 15.0e9 * sc / A; // E s_c / a, N/m^3

    let mut t = 0.0;
    let mut reactions: Vec<f64> = Vec::new();
    for frac in [0.3, 0.6, 1.5, 2.0] {
        let t1 = frac * sc * l_free;
        let before = m.broken_bonds();
        let res = m.advance(t, t1);
        t = t1;
        let (smax, over) = stretch_extremes(&m);
        let (rr, rl) = (reaction(&m, true), reaction(&m, false));
        let ff = free_force(&m) / bond_force_scale;
        eprintln!(
            "adr ε = {frac} s_c: {res:?}, broken {}, max intact stretch {smax:.4e} ({over:.4} s_c), \
             reactions {rr:.4e} / {rl:.4e} N/m, free |f| {ff:.2e} E s_c/a",
            m.broken_bonds()
        );
        let st = match res {
            Ok(st) => st,
            Err(e @ SolidError::NotConverged { .. }) => panic!("ε = {frac} s_c: {e}"),
            Err(e) => panic!("{e}"),
        };
        assert_eq!(st.substeps, 1);
        assert!(st.iterations > 0);
        assert_eq!(m.broken_bonds(), before + st.newly_broken);
        assert!(
            over <= 1.0,
            "ε = {frac} s_c: an intact bond is above s_c ({over})"
        );
        assert!(rr > 0.0 && (rr + rl).abs() < 1e-4 * rr, "balance {rr} {rl}");
        assert!(ff < 1e-4, "ε = {frac} s_c: residual force {ff}");
        match frac {
            0.3 | 0.6 => assert_eq!((st.newly_broken, m.broken_bonds()), (0, 0)),
            1.5 => {
                assert!(st.newly_broken > 0, "bonds must break above s_c");
                let linear = reactions[1] * 1.5 / 0.6;
                assert!(rr < 0.5 * linear, "damaged bar: {rr} vs linear {linear}");
            }
            _ => {
                assert_eq!(st.newly_broken, 0);
                let r = rr / reactions[2];
                assert!((r / (4.0 / 3.0) - 1.0).abs() < 1e-3, "damaged, linear: {r}");
            }
        }
        reactions.push(rr);
    }
    let r = reactions[1] / reactions[0];
    assert!((r / 2.0 - 1.0).abs() < 1e-3, "linear response: {r}");
}
