//! State snapshots: run, snapshot, run on, restore, run again with the same inputs: the
//! state and the QoIs are bit-identical; bad snapshots are errors naming the problem.

use crate::config::*;
use crate::model::tests::{base, bc, model};
use crate::{FlowError, FlowModel, FlowState};
use mesh::CellKind;

fn rect(cell: CellKind, nx: usize, ny: usize) -> MeshConfig {
    MeshConfig::Rectangle {
        cell,
        x: [0.0, 0.1],
        y: [0.0, 0.05],
        nx,
        ny,
    }
}

/// Pressure only, with a time table, gravity, sources, Biot and jittery sub-steps.
pub(crate) fn pressure_cfg() -> FlowConfig {
    let mut cfg = base(
        rect(CellKind::Tri3, 8, 5),
        vec![
            BoundaryConfig {
                value: Value::Table(vec![[0.0, 1e6], [0.004, 2e6]]),
                ..bc("left", BcKind::Dirichlet, 0.0)
            },
            bc("right", BcKind::Dirichlet, 0.0),
            bc("top", BcKind::TotalFlux, 1e-9),
        ],
    );
    cfg.fluid.viscosity = 1e-3;
    cfg.fluid.density = 1000.0;
    cfg.fluid.gravity = vec![0.0, -9.81];
    cfg.rock.permeability = 1e-15;
    cfg.rock.fractured_permeability = 1e-11;
    cfg.rock.biot_coefficient = 0.7;
    cfg.rock.source = 1e-6;
    cfg.time.max_step = Some(3e-4);
    cfg.qoi = vec![
        QoiConfig::BoundaryFlux {
            name: "q_right".into(),
            tag: "right".into(),
        },
        QoiConfig::PointPressure {
            name: "p_mid".into(),
            point: vec![0.031, 0.017],
        },
        QoiConfig::BoundaryMeanPressure {
            name: "p_bottom".into(),
            tag: "bottom".into(),
        },
    ];
    cfg
}

/// Thermal + reaction (Newton, adaptive steps), Dirichlet and Robin temperatures.
pub(crate) fn coupled_cfg() -> FlowConfig {
    let mut cfg = base(
        rect(CellKind::Quad4, 6, 3),
        vec![
            bc("left", BcKind::Dirichlet, 2e5),
            bc("right", BcKind::Dirichlet, 1e5),
            BoundaryConfig {
                field: BcField::Temperature,
                heat_transfer_coefficient: Some(25.0),
                ..bc("top", BcKind::Robin, 350.0)
            },
            BoundaryConfig {
                field: BcField::Temperature,
                ..bc("bottom", BcKind::Dirichlet, 600.0)
            },
        ],
    );
    cfg.fluid.viscosity = 1e-3;
    cfg.rock.permeability = 1e-13;
    cfg.rock.fractured_permeability = 1e-11;
    cfg.rock.specific_storage = 1e-9;
    cfg.thermal = Some(ThermalConfig {
        density: 2000.0,
        heat_capacity: 1000.0,
        conductivity: 2.0,
        heat_source: Some(crate::bc::Value::Table(vec![[0.0, 0.0], [20.0, 5e4]])),
    });
    cfg.reaction = Some(ReactionConfig {
        prefactor: 1e3,
        activation_energy: 5e4,
        pressure_exponent: 0.5,
        reference_pressure: 1e5,
        order: 1.0,
        coefficient_a: 0.0,
        exponent_m: 0.0,
        heat_of_reaction: 1e4,
        gas_generation: 0.1,
        depletion_scale: None,
    });
    cfg.initial.temperature = Some(500.0);
    cfg.initial.pressure = 1e5;
    cfg.time.max_step = Some(5.0);
    cfg.qoi = vec![
        QoiConfig::BoundaryFlux {
            name: "q_right".into(),
            tag: "right".into(),
        },
        QoiConfig::BoundaryHeatFlux {
            name: "h_top".into(),
            tag: "top".into(),
        },
    ];
    cfg
}

/// Damage of window `k`: none in windows 0 and 1, changing in 2, 3 and 4, then constant.
pub(crate) fn damage(nc: usize, k: usize) -> Vec<f64> {
    (0..nc)
        .map(|c| {
            if k < 2 {
                0.0
            } else {
                ((c * 7 + k.min(4) * 3) % 10) as f64 * 0.1
            }
        })
        .collect()
}

/// Inputs of window `k` and the advance; the window span is `span` with float jitter from
/// the accumulated start time.
fn window(m: &mut FlowModel, k: usize, t: &mut f64, span: f64) {
    let nc = m.mesh().num_cells();
    m.set_damage(&damage(nc, k)).unwrap();
    let strain: Vec<f64> = (0..nc).map(|c| -1e-7 * (k * c) as f64).collect();
    m.set_volumetric_strain(&strain).unwrap();
    let t1 = *t + span;
    m.advance(*t, t1).unwrap();
    *t = t1;
}

/// The state and the QoI bits after each of windows 2..5.
fn record(m: &mut FlowModel, mut t: f64, span: f64) -> Vec<(FlowState, Vec<u64>, Vec<u64>)> {
    (2..5)
        .map(|k| {
            window(m, k, &mut t, span);
            let q = m.qois().iter().map(|q| q.value.to_bits()).collect();
            let p = m.pressure().iter().map(|p| p.to_bits()).collect();
            (m.state().clone(), p, q)
        })
        .collect()
}

fn restored_run_is_bit_identical(cfg: &FlowConfig, span: f64) {
    let mut m = model(cfg).unwrap();
    let mut t = 0.0;
    for k in 0..2 {
        window(&mut m, k, &mut t, span);
    }
    let snap = m.snapshot();
    let before = m.state().clone();
    let first = record(&mut m, t, span);
    assert_ne!(m.state(), &before, "the windows changed the state");
    m.restore(&snap).unwrap();
    assert_eq!(m.state(), &before);
    let again = record(&mut m, t, span);
    assert_eq!(first, again);
    // A fresh model restored from the snapshot continues the same way.
    let mut fresh = model(cfg).unwrap();
    fresh.restore(&snap).unwrap();
    assert_eq!(record(&mut fresh, t, span), first);
}

#[test]
fn pressure_only_restore_is_bit_identical() {
    restored_run_is_bit_identical(&pressure_cfg(), 1e-3);
}

#[test]
fn coupled_thermal_reaction_restore_is_bit_identical() {
    let cfg = coupled_cfg();
    let mut m = model(&cfg).unwrap();
    assert!(m.temperature().is_some() && m.mass_fraction().is_some());
    let mut t = 0.0;
    window(&mut m, 0, &mut t, 20.0);
    assert!(
        m.state().next_step.is_some(),
        "the step controller is state"
    );
    restored_run_is_bit_identical(&cfg, 20.0);
}

#[test]
fn reaction_without_thermal_restore_is_bit_identical() {
    let mut cfg = coupled_cfg();
    cfg.thermal = None;
    cfg.boundary.truncate(2);
    cfg.qoi.truncate(1);
    restored_run_is_bit_identical(&cfg, 20.0);
}

#[test]
fn snapshot_of_another_mesh_or_garbage_is_an_error() {
    let cfg = pressure_cfg();
    let mut m = model(&cfg).unwrap();
    let mut small = cfg.clone();
    small.mesh = rect(CellKind::Tri3, 4, 5);
    let other = model(&small).unwrap().snapshot();
    let before = m.state().clone();
    match m.restore(&other) {
        Err(FlowError::Snapshot { reason }) => assert!(reason.contains("`pressure`"), "{reason}"),
        r => panic!("{r:?}"),
    }
    // A state with the right node count but the wrong cell count names the cell field.
    let mut state = m.state().clone();
    state.damage.pop();
    let bytes = bincode::serde::encode_to_vec(&state, bincode::config::standard()).unwrap();
    match m.restore(&bytes) {
        Err(FlowError::Snapshot { reason }) => assert!(reason.contains("`damage`"), "{reason}"),
        r => panic!("{r:?}"),
    }
    // A coupled state does not fit a pressure-only model.
    let coupled = model(&coupled_cfg()).unwrap().snapshot();
    assert!(matches!(
        m.restore(&coupled),
        Err(FlowError::Snapshot { .. })
    ));
    for garbage in [&b""[..], b"not a snapshot", &[0xff; 64]] {
        assert!(
            matches!(m.restore(garbage), Err(FlowError::Snapshot { .. })),
            "{garbage:?}"
        );
    }
    let mut long = m.snapshot();
    long.push(0);
    assert!(matches!(m.restore(&long), Err(FlowError::Snapshot { .. })));
    assert_eq!(m.state(), &before, "a failed restore changes nothing");
}
