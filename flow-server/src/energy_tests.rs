//! Heat sources, the energy budget and its QoIs, and transient conduction with the lumped
//! capacity: closed forms, balances on the discrete solution, config keys and errors.

use crate::bc::Value;
use crate::config::*;
use crate::model::tests::{base, bc, model};
use crate::verification::{l2_error, slope};
use crate::FlowModel;
use mesh::CellKind;

const RHO_CP: f64 = 1800.0 * 1200.0;

fn thermal(q: Option<Value>) -> ThermalConfig {
    ThermalConfig {
        density: 1800.0,
        heat_capacity: 1200.0,
        conductivity: 0.5,
        heat_source: q,
    }
}

/// Thermal-only config on `mesh` at 300 K with a tight rock (the pressure stays 0).
fn heat_cfg(mesh: MeshConfig, q: Option<Value>, boundary: Vec<BoundaryConfig>) -> FlowConfig {
    let mut cfg = base(mesh, boundary);
    cfg.fluid.viscosity = 1e-3;
    cfg.rock.permeability = 1e-15;
    cfg.rock.fractured_permeability = 1e-14;
    cfg.thermal = Some(thermal(q));
    cfg.initial.temperature = Some(300.0);
    cfg
}

fn square(cell: CellKind, n: usize) -> MeshConfig {
    MeshConfig::Rectangle {
        cell,
        x: [0.0, 0.02],
        y: [0.0, 0.01],
        nx: 2 * n,
        ny: n,
    }
}

fn temp_bc(tag: &str, kind: BcKind, v: f64) -> BoundaryConfig {
    BoundaryConfig {
        field: BcField::Temperature,
        ..bc(tag, kind, v)
    }
}

fn qoi(m: &FlowModel, name: &str) -> proto::QoiValue {
    m.qois().into_iter().find(|q| q.name == name).unwrap()
}

fn budget_qois() -> Vec<QoiConfig> {
    vec![
        QoiConfig::HeatStored {
            name: "stored".into(),
        },
        QoiConfig::SourceHeat {
            name: "source".into(),
        },
        QoiConfig::BoundaryHeat {
            name: "boundary".into(),
            tag: None,
        },
    ]
}

/// `∫_0^t q` of the table `[[0, 0], [10, 2e6], [20, 2e6], [30, 0]]` (W/m³ · s), by hand.
fn table_integral(t: f64) -> f64 {
    let ramp = |s: f64| 1e5 * s * s; // ∫ 2e5 s ds
    match t {
        t if t <= 10.0 => ramp(t),
        t if t <= 20.0 => ramp(10.0) + 2e6 * (t - 10.0),
        t if t <= 30.0 => 3e7 + ramp(10.0) - ramp(30.0 - t),
        _ => 4e7,
    }
}

fn table() -> Value {
    Value::Table(vec![[0.0, 0.0], [10.0, 2e6], [20.0, 2e6], [30.0, 0.0]])
}

#[test]
fn a_uniform_heat_source_heats_an_insulated_body_by_its_time_integral() {
    for cell in [CellKind::Quad4, CellKind::Tri3, CellKind::Hex8] {
        let mesh = match cell {
            CellKind::Hex8 => MeshConfig::Box {
                cell,
                x: [0.0, 0.02],
                y: [0.0, 0.01],
                z: [0.0, 0.01],
                nx: 2,
                ny: 2,
                nz: 2,
            },
            _ => square(cell, 2),
        };
        let volume = if cell == CellKind::Hex8 { 2e-6 } else { 2e-4 };
        // Constant: ΔT = q t / (ρ C_p), whatever the steps (default settings).
        let mut cfg = heat_cfg(mesh.clone(), Some(Value::Constant(1e6)), vec![]);
        cfg.qoi = budget_qois();
        let mut m = model(&cfg).unwrap();
        m.advance(0.0, 10.0).unwrap();
        m.advance(10.0, 25.0).unwrap();
        let dt_exact = 1e6 * 25.0 / RHO_CP;
        let worst = m
            .temperature()
            .unwrap()
            .iter()
            .fold(0.0f64, |w, t| w.max((t - 300.0 - dt_exact).abs()));
        eprintln!("constant source {cell:?}: ΔT = {dt_exact:.6} K, max error {worst:.1e} K");
        assert!(worst < 1e-12 * 300.0, "{cell:?}: {worst:e}");
        let source = qoi(&m, "source");
        assert_eq!(
            source.unit,
            if cell == CellKind::Hex8 { "J" } else { "J/m" }
        );
        assert!((source.value - 1e6 * 25.0 * volume).abs() < 1e-12 * source.value);
        let stored = qoi(&m, "stored").value;
        assert!(
            (stored - source.value).abs() < 1e-11 * source.value,
            "{stored}"
        );
        assert_eq!(qoi(&m, "boundary").value, 0.0);

        // Table: windows that straddle its breakpoints; every window end on ∫ q dt.
        let mut cfg = heat_cfg(mesh, Some(table()), vec![]);
        cfg.qoi = budget_qois();
        let mut m = model(&cfg).unwrap();
        let mut t = 0.0;
        while t < 42.0 {
            m.advance(t, t + 7.0).unwrap();
            t += 7.0;
            let rise = table_integral(t) / RHO_CP;
            for &temp in m.temperature().unwrap() {
                assert!(
                    (temp - 300.0 - rise).abs() < 1e-12 * 300.0,
                    "{cell:?} t {t}"
                );
            }
            let src = qoi(&m, "source").value;
            assert!((src - table_integral(t) * volume).abs() < 1e-12 * 4e7 * volume);
        }
        eprintln!(
            "table source {cell:?}: ΔT(42 s) = {:.6} K (∫q dt / ρC_p = {:.6})",
            m.temperature().unwrap()[0] - 300.0,
            4e7 / RHO_CP
        );
    }
}

#[test]
fn region_sources_replace_the_global_one_and_the_budget_closes() {
    let mesh = MeshConfig::LayeredRectangle {
        cell: CellKind::Quad4,
        x: [0.0, 0.02],
        y0: 0.0,
        nx: 4,
        layers: vec![
            LayerConfig {
                name: "lower".into(),
                thickness: 0.01,
                cells: 2,
            },
            LayerConfig {
                name: "upper".into(),
                thickness: 0.005,
                cells: 2,
            },
        ],
    };
    // Global 1 MW/m³ in `lower`, the table in `upper`; heat leaves through a Robin top,
    // enters by a prescribed total on the left; conduction between the layers.
    let mut cfg = heat_cfg(
        mesh,
        Some(Value::Constant(1e6)),
        vec![
            BoundaryConfig {
                heat_transfer_coefficient: Some(50.0),
                ..temp_bc("top", BcKind::Robin, 290.0)
            },
            temp_bc("left", BcKind::TotalFlux, 20.0),
            temp_bc("bottom", BcKind::Dirichlet, 310.0),
        ],
    );
    cfg.regions.insert(
        "upper".into(),
        RegionConfig {
            heat_source: Some(table()),
            ..Default::default()
        },
    );
    cfg.qoi = budget_qois();
    cfg.qoi.push(QoiConfig::BoundaryHeat {
        name: "top_in".into(),
        tag: Some("top".into()),
    });
    cfg.qoi.push(QoiConfig::BoundaryHeatFlux {
        name: "top_out".into(),
        tag: "top".into(),
    });
    let mut m = model(&cfg).unwrap();
    let mut t = 0.0;
    let mut top = 0.0;
    while t < 60.0 {
        m.advance(t, t + 5.0).unwrap();
        t += 5.0;
        top -= 5.0 * qoi(&m, "top_out").value; // one sub-step per window (no reaction)
        let (stored, source, boundary) = (
            qoi(&m, "stored").value,
            qoi(&m, "source").value,
            qoi(&m, "boundary").value,
        );
        let expected_source = 1e6 * t * 0.02 * 0.01 + table_integral(t) * 0.02 * 0.005;
        assert!(
            (source - expected_source).abs() < 1e-12 * expected_source,
            "t {t}"
        );
        let scale = stored.abs().max(source).max(boundary.abs());
        let res = (stored - source - boundary).abs() / scale;
        assert!(res < 1e-10, "t {t}: balance {res:e}");
        assert!(
            (qoi(&m, "top_in").value - top).abs() < 1e-12 * top.abs(),
            "t {t}"
        );
    }
    let b = m.heat_budget().unwrap();
    assert_eq!(b.boundary.len(), 3);
    // The prescribed total: 20 W/m for 60 s.
    assert!((b.boundary[1] - 1200.0).abs() < 1e-9, "{:?}", b.boundary);
    eprintln!(
        "regions: stored {:.6e}, source {:.6e}, boundary {:?} J/m, balance residual {:.1e}",
        m.heat_stored().unwrap(),
        b.source,
        b.boundary,
        (m.heat_stored().unwrap() - b.source - b.boundary_total()).abs() / b.source
    );
}

#[test]
fn transient_conduction_with_the_lumped_capacity_converges_at_order_2() {
    // T = 300 + 50 e^{−π² D t} cos(π x) on [0, 1] × [0, 0.1] (square cells of side h),
    // insulated, D = κ/(ρ C_p) = 1; Δt = h²/2 so that the time error O(Δt) is O(h²) too.
    use std::f64::consts::PI;
    let t_end = 0.02;
    let exact = |x: &[f64]| 300.0 + 50.0 * (-PI * PI * t_end).exp() * (PI * x[0]).cos();
    for cell in [CellKind::Quad4, CellKind::Tri3] {
        let (mut hs, mut es) = (vec![], vec![]);
        for n in [10, 20, 40, 80] {
            let h = 1.0 / n as f64;
            let mut cfg = heat_cfg(
                MeshConfig::Rectangle {
                    cell,
                    x: [0.0, 1.0],
                    y: [0.0, 0.1],
                    nx: n,
                    ny: n / 10,
                },
                None,
                vec![],
            );
            cfg.thermal = Some(ThermalConfig {
                density: 1.0,
                heat_capacity: 1.0,
                conductivity: 1.0,
                heat_source: None,
            });
            let steps = (t_end / (0.5 * h * h)).round() as u32;
            cfg.time.max_step = Some(t_end / f64::from(steps));
            let mut m = model(&cfg).unwrap();
            for i in 0..m.mesh().num_nodes() {
                let x = m.mesh().point(i)[0];
                m.state.temperature.as_mut().unwrap()[i] = 300.0 + 50.0 * (PI * x).cos();
            }
            let s = m.advance(0.0, t_end).unwrap();
            assert_eq!(s.substeps, steps);
            hs.push(h);
            es.push(l2_error(&m, m.temperature().unwrap(), &exact));
        }
        let order = slope(&hs, &es);
        eprintln!("lumped conduction {cell:?}: L2 errors {es:?}, order {order:.3}");
        assert!(order > 1.9 && order < 2.2, "{cell:?}: order {order}");
    }
}

#[test]
fn new_keys_parse_round_trip_and_are_validated_naming_the_key() {
    let text = r#"
[mesh]
generator = "layered_rectangle"
cell = "quad4"
x = [0.0, 1.0]
y0 = 0.0
nx = 2
layers = [{ name = "lower", thickness = 1.0, cells = 1 }, { name = "upper", thickness = 1.0, cells = 1 }]

[fluid]
viscosity = 1.0e-3

[rock]
permeability = 1.0e-15
fractured_permeability = 1.0e-11
specific_storage = 1.0e-9

[regions.upper]
heat_source = [[0.0, 0.0], [60.0, 5.0e5]]

[thermal]
density = 1800.0
heat_capacity = 1000.0
conductivity = 0.5
heat_source = 1.0e4

[reaction]
prefactor = 1.0e10
activation_energy = 1.2e5
heat_of_reaction = 1.0e6
depletion_scale = 1.0e-5

[time]
reaction_tolerance = 1.0e-4

[initial]
temperature = 300.0

[[boundary]]
tag = "left"
kind = "dirichlet"
value = 0.0

[[qoi]]
name = "E_stored"
kind = "heat_stored"

[[qoi]]
name = "E_reaction"
kind = "reaction_heat"

[[qoi]]
name = "E_left"
kind = "boundary_heat"
tag = "left"

[[qoi]]
name = "E_source"
kind = "source_heat"
"#;
    let cfg = FlowConfig::from_toml_str(text).unwrap();
    assert_eq!(
        cfg.thermal.as_ref().unwrap().heat_source,
        Some(Value::Constant(1e4))
    );
    assert_eq!(cfg.reaction.as_ref().unwrap().depletion_scale, Some(1e-5));
    assert_eq!(cfg.time.reaction_tolerance, Some(1e-4));
    let back = FlowConfig::from_toml_str(&cfg.to_toml_string().unwrap()).unwrap();
    assert_eq!(back, cfg);
    let mut m = model(&cfg).unwrap();
    m.advance(0.0, 60.0).unwrap();
    let q = m.qois();
    let names: Vec<_> = q
        .iter()
        .map(|q| (q.name.as_str(), q.unit.as_str()))
        .collect();
    assert_eq!(
        names[..4],
        [
            ("E_stored", "J/m"),
            ("E_reaction", "J/m"),
            ("E_left", "J/m"),
            ("E_source", "J/m")
        ]
    );
    // 1e4 W/m³ on 1 m², the ramp to 5e5 on the other for 60 s.
    let expected = 1e4 * 60.0 + 0.5 * 5e5 * 60.0;
    assert!(
        (q[3].value - expected).abs() < 1e-12 * expected,
        "{}",
        q[3].value
    );
    assert_eq!(q[2].value, 0.0);

    let err = |from: &str, to: &str| {
        let bad = text.replace(from, to);
        assert_ne!(bad, text, "{from}");
        FlowConfig::from_toml_str(&bad).unwrap_err()
    };
    let e = err("heat_source = 1.0e4", "heat_source = nan");
    assert_eq!(e.key, "thermal.heat_source", "{e}");
    let e = err("[[0.0, 0.0], [60.0, 5.0e5]]", "[[60.0, 0.0], [0.0, 5.0e5]]");
    assert_eq!(e.key, "regions.upper.heat_source", "{e}");
    assert!(e.reason.contains("strictly increasing"), "{e}");
    let e = err("depletion_scale = 1.0e-5", "depletion_scale = 0.5");
    assert_eq!(e.key, "reaction.depletion_scale", "{e}");
    let e = err("reaction_tolerance = 1.0e-4", "reaction_tolerance = 0.0");
    assert_eq!(e.key, "time.reaction_tolerance", "{e}");
    // Tags of a layered mesh are known from the mesh only.
    let bad = text.replace("tag = \"left\"\n\n[[qoi]]", "tag = \"nowhere\"\n\n[[qoi]]");
    assert_ne!(bad, text);
    match model(&FlowConfig::from_toml_str(&bad).unwrap()) {
        Err(crate::FlowError::Config(e)) => assert_eq!(e.key, "qoi[2].tag", "{e}"),
        other => panic!("{other:?}"),
    }
    let e = err("heat_sourc", "heat_sourcee");
    assert!(e.reason.contains("heat_sourcee"), "{e}");
    // Without [thermal]: the region source and the budget QoIs are refused.
    let no_thermal = text
        .replace("[thermal]\ndensity = 1800.0\nheat_capacity = 1000.0\nconductivity = 0.5\nheat_source = 1.0e4\n", "");
    let e = FlowConfig::from_toml_str(&no_thermal).unwrap_err();
    assert_eq!(e.key, "regions.upper", "{e}");
    let no_region = no_thermal.replace(
        "[regions.upper]\nheat_source = [[0.0, 0.0], [60.0, 5.0e5]]\n",
        "",
    );
    let e = FlowConfig::from_toml_str(&no_region).unwrap_err();
    assert_eq!(e.key, "qoi[0].kind", "{e}");
    assert!(
        e.reason.contains("heat_stored needs a [thermal] table"),
        "{e}"
    );
    // reaction_heat needs [reaction].
    let no_reaction = text.replace(
        "[reaction]\nprefactor = 1.0e10\nactivation_energy = 1.2e5\nheat_of_reaction = 1.0e6\ndepletion_scale = 1.0e-5\n",
        "",
    );
    assert_ne!(no_reaction, text);
    let e = FlowConfig::from_toml_str(&no_reaction).unwrap_err();
    assert_eq!(e.key, "qoi[1].kind", "{e}");
    // A region without cells of that name is a mesh error naming the key.
    let mut cfg = cfg.clone();
    cfg.regions.insert(
        "salt".into(),
        RegionConfig {
            heat_source: Some(Value::Constant(1.0)),
            ..Default::default()
        },
    );
    match model(&cfg) {
        Err(crate::FlowError::Config(e)) => assert_eq!(e.key, "regions.salt"),
        other => panic!("{other:?}"),
    }
}

/// `regions.<name>.reactive = false`: the region's cells give no reaction heat and no
/// gas. A node of the reactive layer reacts; a node with only inert cells around it keeps
/// X = 1; the heat released is `q̇ ρ Σ_i (Σ_reactive ∫ N_i)(1 − X_i)`, summed over the
/// reactive cells only; and the gas raises the pressure by β ∫_reactive (1 − X) / S_s
/// in all (the domain is closed).
#[test]
fn an_inert_region_gives_no_heat_and_no_gas() {
    let text = r#"
[mesh]
generator = "layered_rectangle"
cell = "quad4"
x = [0.0, 1.0]
y0 = 0.0
nx = 2
layers = [{ name = "charge", thickness = 1.0, cells = 1 }, { name = "case", thickness = 1.0, cells = 1 }]

[fluid]
viscosity = 1.0e-3

[rock]
permeability = 1.0e-9
fractured_permeability = 1.0e-9
specific_storage = 1.0e-9

[regions.case]
reactive = false
density = 2700.0

[thermal]
density = 1800.0
heat_capacity = 1000.0
conductivity = 1.0e-9

[reaction]
prefactor = 1.0e-3
activation_energy = 0.0
heat_of_reaction = 1.0e5
gas_generation = 0.01

[initial]
temperature = 300.0

[[qoi]]
name = "E_reaction"
kind = "reaction_heat"
"#;
    let cfg = FlowConfig::from_toml_str(text).unwrap();
    let mut m = model(&cfg).unwrap();
    m.advance(0.0, 100.0).unwrap();
    let x = m.mass_fraction().unwrap().to_vec();
    // Lumped ∫ N_i of a Q4 rectangle: a quarter of its area at each corner; the charge's
    // two cells are 0.5 x 1.
    let mut reactive_volume = vec![0.0; m.mesh().num_nodes()];
    let mut area = 0.0f64;
    for i in 0..m.mesh().num_nodes() {
        let y = m.mesh().point(i)[1];
        let corner_cells = if m.mesh().point(i)[0] == 0.5 {
            2.0
        } else {
            1.0
        };
        if y < 1.5 {
            reactive_volume[i] = corner_cells * 0.5 / 4.0;
            area += reactive_volume[i];
        }
        if y > 1.5 {
            assert_eq!(x[i], 1.0, "node {i} has only inert cells around it");
        } else {
            assert!(x[i] < 1.0, "node {i} reacts");
        }
    }
    assert!((area - 1.0).abs() < 1e-12);
    let converted: f64 = reactive_volume
        .iter()
        .zip(&x)
        .map(|(v, x)| v * (1.0 - x))
        .sum();
    let released = m
        .qois()
        .iter()
        .find(|q| q.name == "E_reaction")
        .unwrap()
        .value;
    let expected = 1.0e5 * 1800.0 * converted;
    assert!(
        (released / expected - 1.0).abs() < 1e-9,
        "{released} against {expected}"
    );
    // The gas fills the whole closed domain (2 m² of storage); it came from the charge.
    let mean_p: f64 = m
        .lumped_volume()
        .iter()
        .zip(m.pressure())
        .map(|(v, p)| v * p)
        .sum::<f64>()
        / 2.0;
    let gas = 0.01 * converted / (2.0 * 1.0e-9);
    assert!((mean_p / gas - 1.0).abs() < 1e-6, "{mean_p} against {gas}");
}
