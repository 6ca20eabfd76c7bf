//! State as an object: snapshot after two windows, advance windows 3..5, restore, advance
//! them again with the same inputs: the same bits (state and QoIs), for Verlet with
//! fracture and for ADR, on 1 and 2 threads. Snapshots of another model and garbage are
//! refused.

use crate::config::SolidConfig;
use crate::test_support::{model, on_threads};
use crate::{QoiValue, SolidError, SolidModel, SolidState};

/// Plane-strain plate 40 × 25 a (a = 1 mm), s_c = 1e-4, left edge fixed, right edge
/// pulled at 20 m/s (ADR: u = 20 t), a held strip at the bottom (a captured constraint), with `integrator`.
fn plate(integrator: &str) -> SolidConfig {
    SolidConfig::from_toml_str(&format!(
        r#"[lattice]
x = [0.0, 0.04]
y = [0.0, 0.025]
spacing = 1.0e-3
[material]
density = 2500.0
bulk_modulus = 1.0e10
shear_modulus = 6.0e9
biot_coefficient = 0.8
critical_stretch = 1.0e-4
[model]
plane = "strain"
horizon = 3.015e-3
influence = "inverse_distance"
{integrator}
[[boundary]]
name = "left"
region = {{ x = [0.0, 2.0e-3], y = [0.0, 0.025] }}
kind = "fixed"
[[boundary]]
name = "right"
region = {{ x = [0.038, 0.04], y = [0.0, 0.025] }}
kind = "displacement"
component = "x"
rate = 20.0
[[boundary]]
name = "strip"
region = {{ x = [0.01, 0.03], y = [0.0, 1.0e-3] }}
kind = "hold"
"#
    ))
    .expect("plate parses")
}

/// Pore pressure of window k (the same inputs on both passes), 1 MPa·k scale in the
/// plate (which it helps to break), 1 kPa·k in the ADR bar.
fn pressure(n: usize, k: usize) -> Vec<f64> {
    let scale = if n == 150 { 1.0e3 } else { 1.0e6 };
    (0..n)
        .map(|i| scale * k as f64 * (1.0 + 0.5 * ((i * 7 + k) as f64).sin()))
        .collect()
}

/// Window k covers `[t(k − 1), t(k)]`.
type Times = dyn Fn(usize) -> f64 + Sync;

fn window(m: &mut SolidModel, k: usize, t: &Times) -> (SolidState, Vec<QoiValue>, u64) {
    let p = pressure(m.num_particles(), k);
    m.set_pore_pressure(&p).expect("pressure");
    let st = m.advance(t(k - 1), t(k)).expect("advance");
    (m.state().clone(), m.qois(), st.newly_broken)
}

type Windows = Vec<(SolidState, Vec<QoiValue>, u64)>;

/// Windows 1, 2, snapshot, 3..5, restore, 3..5 again.
fn replay(cfg: &SolidConfig, t: &Times) -> (Windows, Windows) {
    let mut m = model(cfg).expect("model");
    let u0: Vec<f64> = (0..m.displacement().len())
        .map(|i| 1.0e-8 * ((i * 13) as f64).cos())
        .collect();
    m.set_displacement(&u0).expect("u0");
    for k in 1..=2 {
        window(&mut m, k, t);
    }
    let snap = m.snapshot();
    let first: Windows = (3..=5).map(|k| window(&mut m, k, t)).collect();
    m.restore(&snap).expect("restore");
    let again: Windows = (3..=5).map(|k| window(&mut m, k, t)).collect();
    (first, again)
}

fn check_replay(cfg: &SolidConfig, t: &Times) {
    let runs: Vec<(Windows, Windows)> = [1, 2]
        .into_iter()
        .map(|threads| on_threads(threads, || replay(cfg, t)))
        .collect();
    for (first, again) in &runs {
        let broke: Vec<u64> = first.iter().map(|w| w.2).collect();
        assert!(
            broke.iter().sum::<u64>() > 0,
            "bonds must break during windows 3..5: {broke:?}, total {}",
            first[2].0.broken_bonds
        );
        for (k, (a, b)) in first.iter().zip(again).enumerate() {
            assert!(a.0 == b.0, "window {}: state differs after restore", k + 3);
            let bits = |q: &[QoiValue]| -> Vec<(String, u64)> {
                q.iter()
                    .map(|q| (q.name.clone(), q.value.to_bits()))
                    .collect()
            };
            assert_eq!(bits(&a.1), bits(&b.1), "window {}: QoIs", k + 3);
            assert_eq!(a.2, b.2);
        }
    }
    assert!(runs[0] == runs[1], "1 and 2 threads agree");
}

#[test]
fn verlet_with_fracture_replays_bit_identically_after_restore() {
    // 40 stable steps per window; the pull breaks bonds from window 3 on.
    let cfg = plate("[integrator]\ndamping = 1.0e4\ntime_step = 1.0e-7");
    let dt = model(&cfg).expect("model").stable_time_step();
    assert_eq!(dt, 1.0e-7);
    check_replay(&cfg, &|k| k as f64 * 40.0e-7);
}

#[test]
fn adr_replays_bit_identically_after_restore() {
    // The plane-stress bar of `tests_features` (30 × 5 a, s_c = 1e-4, left x roller,
    // right grip at u_x = t): nominal strain 0.3, 0.6, 1.5, 1.8, 2.1 s_c in windows 1..5,
    // so bonds break in window 3.
    let cfg = SolidConfig::from_toml_str(
        r#"[lattice]
x = [0.0, 0.03]
y = [0.0, 0.005]
spacing = 1.0e-3
[material]
density = 2500.0
bulk_modulus = 1.0e10
shear_modulus = 6.0e9
biot_coefficient = 0.8
critical_stretch = 1.0e-4
[model]
plane = "stress"
horizon = 3.015e-3
influence = "one"
correction = "none"
[integrator]
kind = "adr"
tolerance = 1.0e-8
max_iterations = 200000
[[boundary]]
name = "left"
region = { x = [0.0, 2.0e-3], y = [0.0, 5.0e-3] }
kind = "roller"
component = "x"
[[boundary]]
name = "right"
region = { x = [28.0e-3, 30.0e-3], y = [0.0, 5.0e-3] }
kind = "displacement"
component = "x"
rate = 1.0
"#,
    )
    .expect("bar parses");
    check_replay(&cfg, &|k| {
        [0.0, 0.3, 0.6, 1.5, 1.8, 2.1][k] * 27.0e-3 * 1.0e-4
    });
}

#[test]
fn restore_refuses_other_models_and_garbage() {
    let mut cfg = plate("");
    let mut m = model(&cfg).expect("model");
    let good = m.snapshot();
    cfg.lattice.as_mut().expect("lattice").x = [0.0, 0.041];
    let other = model(&cfg).expect("other model").snapshot();
    match m.restore(&other) {
        Err(SolidError::SnapshotMismatch {
            field,
            expected,
            got,
        }) => assert_eq!((field, expected, got), ("displacement", 2 * 1000, 2 * 1025)),
        r => panic!("another model's snapshot: {r:?}"),
    }
    for bad in [
        &b"not a snapshot"[..],
        &[0xff; 64][..],
        &good[..good.len() / 2],
        &[][..],
    ] {
        assert!(
            matches!(m.restore(bad), Err(SolidError::SnapshotDecode(_))),
            "{bad:?}"
        );
    }
    let mut long = good.clone();
    long.push(0);
    assert!(matches!(
        m.restore(&long),
        Err(SolidError::SnapshotDecode(_))
    ));
    // A mask marking an absent bond intact is refused (the kernels would read it).
    let mut s = m.state().clone();
    let b = m.bonds();
    if let Some(k) = b.present_masks().0.iter().position(|p| *p != 0xff) {
        s.regular_intact[k] = 0xff;
        let bytes = bincode::serde::encode_to_vec(&s, bincode::config::standard()).expect("enc");
        assert!(matches!(
            m.restore(&bytes),
            Err(SolidError::SnapshotBondMask { .. })
        ));
    }
    assert_eq!(m.snapshot(), good, "refusals leave the model unchanged");
    m.restore(&good).expect("its own snapshot");
}
