//! Tests of the probe QoIs (`point`, `region`, `boundary`): exact values on linear fields,
//! volume- and measure-weighted means, min / max, units, and the config errors.

use crate::config::tests::EXAMPLE;
use crate::config::{BcKind, LayerConfig, MeshConfig, QoiConfig, ReactionConfig, ThermalConfig};
use crate::model::tests::{base, bc, model};
use crate::{FlowConfig, FlowError, FlowModel};
use mesh::CellKind;

fn point(name: &str, field: &str, p: &[f64]) -> QoiConfig {
    QoiConfig::Point {
        name: name.into(),
        field: field.into(),
        point: p.to_vec(),
    }
}

fn region(name: &str, field: &str, stat: &str, r: Option<&str>) -> QoiConfig {
    QoiConfig::Region {
        name: name.into(),
        field: field.into(),
        stat: stat.into(),
        region: r.map(str::to_string),
    }
}

fn boundary(name: &str, field: &str, stat: &str, tag: &str) -> QoiConfig {
    QoiConfig::Boundary {
        name: name.into(),
        field: field.into(),
        stat: stat.into(),
        tag: tag.into(),
    }
}

/// `a + g·x`.
fn linear(a: f64, g: &[f64]) -> impl Fn(&[f64]) -> f64 + '_ {
    move |x| a + x.iter().zip(g).map(|(x, g)| x * g).sum::<f64>()
}

/// Sets the nodal pressure (and temperature, mass fraction when present) to `f`, `f + 300`
/// and `0.25 + f·1e-9`.
fn set_nodal(m: &mut FlowModel, f: &dyn Fn(&[f64]) -> f64) {
    for i in 0..m.mesh.num_nodes() {
        let v = f(m.mesh.point(i));
        m.state.pressure[i] = v;
        if let Some(t) = m.state.temperature.as_mut() {
            t[i] = v + 300.0;
        }
        if let Some(x) = m.state.mass_fraction.as_mut() {
            x[i] = 0.25 + v * 1e-9;
        }
    }
}

fn value(m: &FlowModel, name: &str) -> f64 {
    m.qois()
        .into_iter()
        .find(|q| q.name == name)
        .unwrap_or_else(|| panic!("no qoi `{name}`"))
        .value
}

fn close(a: f64, b: f64, scale: f64) -> bool {
    (a - b).abs() <= 1e-12 * scale
}

/// A layered rectangle `[0, 2] × [0, 3]`: `lower` is y ∈ [0, 1] (2 rows), `upper`
/// y ∈ [1, 3] (4 rows), 5 cells along x.
fn layered(cell: CellKind) -> MeshConfig {
    MeshConfig::LayeredRectangle {
        cell,
        x: [0.0, 2.0],
        y0: 0.0,
        nx: 5,
        layers: vec![
            LayerConfig {
                name: "lower".into(),
                thickness: 1.0,
                cells: 2,
            },
            LayerConfig {
                name: "upper".into(),
                thickness: 2.0,
                cells: 4,
            },
        ],
    }
}

fn key_of(r: Result<FlowModel, FlowError>) -> config_check::ConfigError {
    match r {
        Err(FlowError::Config(e)) => e,
        other => panic!("expected a config error, got {other:?}"),
    }
}

#[test]
fn a_linear_field_gives_exact_point_values_on_every_cell_kind() {
    let meshes = [
        (layered(CellKind::Tri3), vec![0.37, 2.11]),
        (layered(CellKind::Quad4), vec![1.93, 0.05]),
        (
            MeshConfig::Box {
                cell: CellKind::Tet4,
                x: [0.0, 1.0],
                y: [0.0, 2.0],
                z: [0.0, 1.0],
                nx: 3,
                ny: 2,
                nz: 2,
            },
            vec![0.31, 1.57, 0.77],
        ),
        (
            MeshConfig::Box {
                cell: CellKind::Hex8,
                x: [0.0, 1.0],
                y: [0.0, 2.0],
                z: [0.0, 1.0],
                nx: 3,
                ny: 2,
                nz: 2,
            },
            vec![0.91, 0.13, 0.42],
        ),
    ];
    let g = [2.0e5, -3.0e5, 1.25e5];
    for (mesh, p) in meshes {
        let mut cfg = base(mesh, vec![bc("left", BcKind::Dirichlet, 0.0)]);
        let dim = p.len();
        cfg.qoi = vec![
            point("p", "pressure", &p),
            QoiConfig::PointPressure {
                name: "p_old".into(),
                point: p.clone(),
            },
            point("k", "permeability", &p),
        ];
        let mut m = model(&cfg).unwrap();
        let f = linear(1.0e6, &g[..dim]);
        set_nodal(&mut m, &f);
        let nc = m.mesh().num_cells();
        let d: Vec<f64> = (0..nc).map(|c| c as f64 / nc as f64).collect();
        m.set_damage(&d).unwrap();
        let exact = f(&p);
        let kind = m.mesh().kind;
        assert!(
            close(value(&m, "p"), exact, 1e6),
            "{kind:?}: {} vs {exact}",
            value(&m, "p")
        );
        assert_eq!(value(&m, "p").to_bits(), value(&m, "p_old").to_bits());
        // The cell field: the value of the containing cell.
        let (c, _) = mesh::PointLocator::new(m.mesh()).locate(&p).unwrap();
        assert_eq!(value(&m, "k"), m.permeability()[c], "{kind:?}");
        let units: Vec<_> = m.qois().iter().map(|q| q.unit.clone()).collect();
        assert_eq!(units[..3], ["Pa", "Pa", "m^2"]);
    }
}

#[test]
fn thermal_and_reaction_fields_are_probed_at_points_and_over_regions() {
    let mut cfg = base(
        layered(CellKind::Quad4),
        vec![bc("left", BcKind::Dirichlet, 1.0e5)],
    );
    cfg.thermal = Some(ThermalConfig {
        density: 2000.0,
        heat_capacity: 1000.0,
        conductivity: 2.0,
        heat_source: None,
    });
    cfg.reaction = Some(ReactionConfig {
        prefactor: 1.0,
        activation_energy: 0.0,
        pressure_exponent: 0.0,
        reference_pressure: 1.0e5,
        order: 1.0,
        coefficient_a: 0.0,
        exponent_m: 0.0,
        heat_of_reaction: 0.0,
        gas_generation: 0.0,
        depletion_scale: None,
    });
    cfg.initial.temperature = Some(300.0);
    let p = [0.77, 1.4];
    cfg.qoi = vec![
        point("T", "temperature", &p),
        point("c", "conversion", &p),
        region("T_mean", "temperature", "mean", None),
        region("c_max", "conversion", "max", Some("upper")),
        boundary("T_top", "temperature", "mean", "top"),
    ];
    let mut m = model(&cfg).unwrap();
    let f = linear(1.0e5, &[4.0e4, -2.0e4]);
    set_nodal(&mut m, &f);
    let q = m.qois();
    let units: Vec<_> = q.iter().map(|q| q.unit.as_str()).collect();
    assert_eq!(units[..5], ["K", "-", "K", "-", "K"]);
    assert!(close(value(&m, "T"), f(&p) + 300.0, 1e5));
    assert!(close(value(&m, "c"), 0.75 - f(&p) * 1e-9, 1.0));
    // Mean over the whole mesh = the value at the centre (1, 1.5).
    assert!(close(value(&m, "T_mean"), f(&[1.0, 1.5]) + 300.0, 1e5));
    // Conversion 1 − X is largest where X (growing with f) is smallest: the upper layer's
    // node where f is least, (0, 3).
    assert!(close(value(&m, "c_max"), 0.75 - f(&[0.0, 3.0]) * 1e-9, 1.0));
    assert!(close(value(&m, "T_top"), f(&[1.0, 3.0]) + 300.0, 1e5));
}

#[test]
fn the_volume_weighted_mean_of_a_linear_field_is_its_centre_value() {
    let g = [3.0e5, -1.0e5];
    for cell in [CellKind::Tri3, CellKind::Quad4] {
        let mut cfg = base(layered(cell), vec![bc("left", BcKind::Dirichlet, 0.0)]);
        cfg.qoi = vec![
            region("all", "pressure", "mean", None),
            region("lower", "pressure", "mean", Some("lower")),
            region("upper", "pressure", "mean", Some("upper")),
            region("k_all", "permeability", "mean", None),
            region("k_upper", "permeability", "mean", Some("upper")),
        ];
        let mut m = model(&cfg).unwrap();
        let f = linear(2.0e6, &g);
        set_nodal(&mut m, &f);
        for (name, centre) in [
            ("all", [1.0, 1.5]),
            ("lower", [1.0, 0.5]),
            ("upper", [1.0, 2.0]),
        ] {
            let v = value(&m, name);
            assert!(
                close(v, f(&centre), 2e6),
                "{cell:?} {name}: {v} vs {}",
                f(&centre)
            );
        }
        // A cell field: Σ k V / Σ V over the region's cells.
        let nc = m.mesh().num_cells();
        let d: Vec<f64> = (0..nc).map(|c| ((c * 7) % 5) as f64 / 4.0).collect();
        m.set_damage(&d).unwrap();
        assert!(close(value(&m, "k_all"), m.mean_permeability(), 10.0));
        let upper = m.mesh().region_id("upper").unwrap();
        let (kv, v) =
            (0..nc)
                .filter(|&c| m.mesh().cell_region(c) == upper)
                .fold((0.0, 0.0), |(kv, v), c| {
                    let vol = m.mesh().cell_volume(c);
                    (kv + m.permeability()[c] * vol, v + vol)
                });
        assert!(close(value(&m, "k_upper"), kv / v, 10.0), "{cell:?}");
    }
}

#[test]
fn the_volume_weighted_mean_over_a_box_is_its_centre_value() {
    for cell in [CellKind::Tet4, CellKind::Hex8] {
        let mesh = MeshConfig::Box {
            cell,
            x: [0.0, 1.0],
            y: [0.0, 2.0],
            z: [-1.0, 0.0],
            nx: 2,
            ny: 3,
            nz: 2,
        };
        let mut cfg = base(mesh, vec![bc("left", BcKind::Dirichlet, 0.0)]);
        cfg.qoi = vec![region("all", "pressure", "mean", None)];
        let mut m = model(&cfg).unwrap();
        let f = linear(1.0e6, &[1.0e5, 2.0e5, -3.0e5]);
        set_nodal(&mut m, &f);
        assert!(
            close(value(&m, "all"), f(&[0.5, 1.0, -0.5]), 1e6),
            "{cell:?}"
        );
    }
}

#[test]
fn min_and_max_are_the_extreme_nodal_and_cell_values() {
    let mut cfg = base(
        layered(CellKind::Tri3),
        vec![bc("left", BcKind::Dirichlet, 0.0)],
    );
    cfg.qoi = vec![
        region("min_all", "pressure", "min", None),
        region("max_all", "pressure", "max", None),
        region("min_lower", "pressure", "min", Some("lower")),
        region("max_lower", "pressure", "max", Some("lower")),
        boundary("min_top", "pressure", "min", "top"),
        boundary("max_top", "pressure", "max", "top"),
        boundary("mean_top", "pressure", "mean", "top"),
        QoiConfig::BoundaryMeanPressure {
            name: "mean_top_old".into(),
            tag: "top".into(),
        },
        region("kmin_upper", "permeability", "min", Some("upper")),
        region("kmax_upper", "permeability", "max", Some("upper")),
        boundary("kmax_left", "permeability", "max", "left"),
        boundary("kmin_left", "permeability", "min", "left"),
        boundary("kmean_left", "permeability", "mean", "left"),
    ];
    let mut m = model(&cfg).unwrap();
    // Nodal: an arbitrary field; min / max over the selected nodes.
    let f = |x: &[f64]| (3.0 * x[0]).sin() * 1e5 + x[1] * x[1] * 1e4;
    set_nodal(&mut m, &f);
    let mesh = m.mesh().clone();
    let p = m.pressure().to_vec();
    let over = |nodes: &mut dyn Iterator<Item = usize>| {
        nodes.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), n| {
            (lo.min(p[n]), hi.max(p[n]))
        })
    };
    let (lo, hi) = over(&mut (0..mesh.num_nodes()));
    assert_eq!((value(&m, "min_all"), value(&m, "max_all")), (lo, hi));
    let lower = mesh.region_id("lower").unwrap();
    let (lo, hi) = over(
        &mut (0..mesh.num_cells())
            .filter(|&c| mesh.cell_region(c) == lower)
            .flat_map(|c| mesh.cell_nodes(c).iter().map(|&n| n as usize)),
    );
    assert_eq!((value(&m, "min_lower"), value(&m, "max_lower")), (lo, hi));
    let top = mesh.boundary_nodes("top").unwrap();
    let (lo, hi) = over(&mut top.iter().map(|&n| n as usize));
    assert_eq!((value(&m, "min_top"), value(&m, "max_top")), (lo, hi));
    assert_eq!(
        value(&m, "mean_top").to_bits(),
        value(&m, "mean_top_old").to_bits()
    );

    // Cells: damage grows with the cell index, so k does too.
    let nc = mesh.num_cells();
    let d: Vec<f64> = (0..nc).map(|c| c as f64 / nc as f64).collect();
    m.set_damage(&d).unwrap();
    let k = m.permeability();
    let upper = mesh.region_id("upper").unwrap();
    let cells: Vec<usize> = (0..nc).filter(|&c| mesh.cell_region(c) == upper).collect();
    assert_eq!(value(&m, "kmin_upper"), k[cells[0]]);
    assert_eq!(value(&m, "kmax_upper"), k[*cells.last().unwrap()]);
    // The left boundary's facets belong to the first cell of every row: in a Tri3 row of
    // 5 squares, cell 2·5·j + 1 (the upper-left triangle) of row j = 0..6.
    let left: Vec<usize> = (0..6).map(|j| 10 * j + 1).collect();
    assert_eq!(value(&m, "kmin_left"), k[left[0]]);
    assert_eq!(value(&m, "kmax_left"), k[left[5]]);
    // Facet-measure weighted: the lower rows have length 1/2, the upper rows too
    // (1/2 thick each): the plain mean.
    let mean = left.iter().map(|&c| k[c]).sum::<f64>() / 6.0;
    assert!(close(value(&m, "kmean_left"), mean, 10.0));
}

#[test]
fn the_boundary_mean_of_a_linear_field_is_its_value_at_the_facet_centre() {
    let mut cfg = base(
        layered(CellKind::Quad4),
        vec![bc("left", BcKind::Dirichlet, 0.0)],
    );
    cfg.qoi = vec![
        boundary("top", "pressure", "mean", "top"),
        boundary("right", "pressure", "mean", "right"),
    ];
    let mut m = model(&cfg).unwrap();
    let f = linear(5.0e5, &[1.0e5, 3.0e5]);
    set_nodal(&mut m, &f);
    assert!(close(value(&m, "top"), f(&[1.0, 3.0]), 1e6));
    assert!(close(value(&m, "right"), f(&[2.0, 1.5]), 1e6));
}

const PROBES: &str = r#"
[[qoi]]
name = "k_probe"
kind = "point"
field = "permeability"
point = [0.05, 0.025]

[[qoi]]
name = "p_max"
kind = "region"
field = "pressure"
stat = "max"

[[qoi]]
name = "p_domain_mean"
kind = "region"
field = "pressure"
stat = "mean"
region = "domain"

[[qoi]]
name = "p_top"
kind = "boundary"
field = "pressure"
stat = "min"
tag = "top"
"#;

fn example_with(extra: &str) -> String {
    format!("{EXAMPLE}{PROBES}{extra}")
}

#[test]
fn probes_parse_from_toml_round_trip_and_evaluate() {
    let cfg = FlowConfig::from_toml_str(&example_with("")).unwrap();
    assert_eq!(cfg.qoi.len(), 6);
    assert_eq!(
        cfg.qoi[3],
        region("p_max", "pressure", "max", None),
        "region absent: the whole mesh"
    );
    let back = FlowConfig::from_toml_str(&cfg.to_toml_string().unwrap()).unwrap();
    assert_eq!(back, cfg);
    let mut m = model(&cfg).unwrap();
    m.solve_steady().unwrap();
    let q = m.qois();
    let cols: Vec<_> = q
        .iter()
        .map(|q| (q.name.as_str(), q.unit.as_str()))
        .collect();
    assert_eq!(
        cols,
        [
            ("flux_top", "m^2/s"),
            ("p_center", "Pa"),
            ("k_probe", "m^2"),
            ("p_max", "Pa"),
            ("p_domain_mean", "Pa"),
            ("p_top", "Pa"),
            ("mean_permeability", "m^2"),
        ]
    );
    // p = 1e6 at the bottom, no flow elsewhere: uniform 1e6 in steady state.
    assert_eq!(q[2].value, 1.0e-15);
    for v in [q[3].value, q[4].value, q[5].value] {
        assert!((v - 1.0e6).abs() < 1e-9 * 1.0e6, "{v}");
    }
}

#[test]
fn bad_probe_keys_are_refused_naming_the_key() {
    let err = |extra: &str| FlowConfig::from_toml_str(&example_with(extra)).unwrap_err();
    // qoi[0..6] are the example's and PROBES; the extra one is qoi[6].
    let e =
        err("[[qoi]]\nname = \"x\"\nkind = \"point\"\nfield = \"presure\"\npoint = [0.0, 0.0]\n");
    assert_eq!(e.key, "qoi[6].field");
    assert_eq!(
        e.reason,
        "unknown field `presure`; expected one of pressure, temperature, conversion, permeability"
    );
    let e =
        err("[[qoi]]\nname = \"x\"\nkind = \"region\"\nfield = \"temperature\"\nstat = \"mean\"\n");
    assert_eq!(e.key, "qoi[6].field");
    assert!(e.reason.contains("[thermal]"), "{e}");
    let e = err("[[qoi]]\nname = \"x\"\nkind = \"boundary\"\nfield = \"conversion\"\nstat = \"mean\"\ntag = \"top\"\n");
    assert_eq!(e.key, "qoi[6].field");
    assert!(e.reason.contains("[reaction]"), "{e}");
    let e = err("[[qoi]]\nname = \"x\"\nkind = \"region\"\nfield = \"pressure\"\nstat = \"avg\"\n");
    assert_eq!(e.key, "qoi[6].stat");
    assert_eq!(
        e.reason,
        "unknown stat `avg`; expected one of mean, min, max"
    );
    let e = err("[[qoi]]\nname = \"x\"\nkind = \"boundary\"\nfield = \"pressure\"\nstat = \"min\"\ntag = \"side\"\n");
    assert_eq!(e.key, "qoi[6].tag");
    let e = err("[[qoi]]\nname = \"x\"\nkind = \"point\"\nfield = \"pressure\"\npoint = [0.0]\n");
    assert_eq!(e.key, "qoi[6].point");
    // A missing key is serde's (no key of ours: the message names it).
    let e = err("[[qoi]]\nname = \"x\"\nkind = \"region\"\nstat = \"min\"\n");
    assert!(e.reason.contains("`field`"), "{e}");
    let e = err("[[qoi]]\nname = \"x\"\nkind = \"point\"\nfield = \"pressure\"\npoint = [0.0, 0.0]\nstat = \"min\"\n");
    assert!(e.reason.contains("`stat`"), "{e}");
    // Names are unique over every kind.
    let e =
        err("[[qoi]]\nname = \"p_top\"\nkind = \"region\"\nfield = \"pressure\"\nstat = \"min\"\n");
    assert_eq!(e.key, "qoi[6].name");
}

#[test]
fn mesh_dependent_probe_problems_are_config_errors_at_construction() {
    let cfg = |q: QoiConfig| {
        let mut c = base(
            layered(CellKind::Quad4),
            vec![bc("left", BcKind::Dirichlet, 0.0)],
        );
        c.qoi = vec![q];
        c
    };
    let e = key_of(model(&cfg(point("p", "pressure", &[2.5, 1.0]))));
    assert_eq!(e.key, "qoi[0].point");
    assert!(e.reason.contains("outside the mesh"), "{e}");
    let e = key_of(model(&cfg(point("k", "permeability", &[1.0, -0.1]))));
    assert_eq!(e.key, "qoi[0].point");
    let e = key_of(model(&cfg(region("p", "pressure", "mean", Some("salt")))));
    assert_eq!(e.key, "qoi[0].region");
    assert_eq!(
        e.reason,
        "the mesh has no region `salt` (regions: lower, upper)"
    );
    // Layered tags are known only from the mesh.
    let e = key_of(model(&cfg(boundary("p", "pressure", "max", "side"))));
    assert_eq!(e.key, "qoi[0].tag");
    // A region of the mesh without cells.
    let c = cfg(region("p", "pressure", "max", Some("empty")));
    let mesh = c.mesh.generate().unwrap();
    let regions = mesh.cell_regions.clone();
    let names = vec!["lower".into(), "upper".into(), "empty".into()];
    let mesh = mesh.with_regions(regions, names).unwrap();
    let e = key_of(FlowModel::new(&c, mesh.clone()));
    assert_eq!(e.key, "qoi[0].region");
    assert!(e.reason.contains("has no cells"), "{e}");
    // `check` (no factorisation) refuses the same, and accepts what `new` accepts.
    match FlowModel::check(&c, mesh) {
        Err(FlowError::Config(e)) => assert_eq!(e.key, "qoi[0].region"),
        other => panic!("expected a config error, got {other:?}"),
    }
    let good = cfg(region("p", "pressure", "max", Some("upper")));
    let mesh = good.mesh.generate().unwrap();
    let nodes = mesh.num_nodes();
    assert_eq!(FlowModel::check(&good, mesh).unwrap().num_nodes(), nodes);
}

#[test]
fn probe_field_and_stat_names_round_trip() {
    use crate::config::{ProbeField, ProbeStat};
    for f in ProbeField::ALL {
        assert_eq!(ProbeField::parse(f.name()), Some(f));
    }
    for s in ProbeStat::ALL {
        assert_eq!(ProbeStat::parse(s.name()), Some(s));
    }
    assert_eq!(ProbeField::parse("Pressure"), None);
    let units: Vec<_> = ProbeField::ALL.iter().map(|f| f.unit()).collect();
    assert_eq!(units, ["Pa", "K", "-", "m^2"]);
}

#[test]
fn the_mean_is_volume_weighted_on_a_graded_mesh() {
    // Lower layer: 4 rows of 1/4, upper: 2 rows of 1; a plain nodal average of f(y) would
    // lean towards the finely meshed bottom.
    let graded = |cell| MeshConfig::LayeredRectangle {
        cell,
        x: [0.0, 2.0],
        y0: 0.0,
        nx: 3,
        layers: vec![
            LayerConfig {
                name: "fine".into(),
                thickness: 1.0,
                cells: 4,
            },
            LayerConfig {
                name: "coarse".into(),
                thickness: 2.0,
                cells: 2,
            },
        ],
    };
    for cell in [CellKind::Tri3, CellKind::Quad4] {
        let mut cfg = base(graded(cell), vec![bc("left", BcKind::Dirichlet, 0.0)]);
        cfg.qoi = vec![
            region("p", "pressure", "mean", None),
            region("k", "permeability", "mean", None),
        ];
        let mut m = model(&cfg).unwrap();
        let f = linear(1.0e6, &[2.0e5, 5.0e5]);
        set_nodal(&mut m, &f);
        let nodal_average = m.pressure().iter().sum::<f64>() / m.mesh().num_nodes() as f64;
        assert!(
            (nodal_average - f(&[1.0, 1.5])).abs() > 1e4,
            "the test can fail"
        );
        assert!(close(value(&m, "p"), f(&[1.0, 1.5]), 1e6), "{cell:?}");
        // Damage 1 in the coarse layer only: k = 10 on 2/3 of the area, 1 on 1/3.
        let coarse = m.mesh().region_id("coarse").unwrap();
        let d: Vec<f64> = (0..m.mesh().num_cells())
            .map(|c| f64::from(u8::from(m.mesh().cell_region(c) == coarse)))
            .collect();
        m.set_damage(&d).unwrap();
        assert!(
            close(value(&m, "k"), 7.0, 10.0),
            "{cell:?}: {}",
            value(&m, "k")
        );
    }
}
