//! Probe QoIs (`kind = "point" | "region"`): nearest-particle values, volume-weighted
//! means, min / max, units, and the config errors naming their keys.

use super::{cube, parse, plate, with_gradient};
use crate::config::tests::EXAMPLE;
use crate::config::{QoiConfig, QoiKind, RegionConfig, SolidConfig};
use crate::test_support::model;
use crate::{SolidError, SolidModel};
use nalgebra::Matrix3;

fn point(name: &str, field: &str, p: &[f64]) -> QoiConfig {
    QoiConfig {
        kind: QoiKind::Point,
        name: Some(name.into()),
        from: None,
        threshold: None,
        field: Some(field.into()),
        point: Some(p.to_vec()),
        stat: None,
        region: None,
        boundary: None,
        component: None,
        region_a: None,
        region_b: None,
        block: None,
        min_particles: None,
    }
}

fn region(name: &str, field: &str, stat: &str, r: Option<RegionConfig>) -> QoiConfig {
    QoiConfig {
        kind: QoiKind::Region,
        name: Some(name.into()),
        from: None,
        threshold: None,
        field: Some(field.into()),
        point: None,
        stat: Some(stat.into()),
        region: r,
        boundary: None,
        component: None,
        region_a: None,
        region_b: None,
        block: None,
        min_particles: None,
    }
}

fn bx(x: [f64; 2], y: [f64; 2], z: Option<[f64; 2]>) -> Option<RegionConfig> {
    Some(RegionConfig { x, y, z, r: None })
}

fn value(m: &SolidModel, name: &str) -> (f64, String) {
    let q = m
        .qois()
        .into_iter()
        .find(|q| q.name == name)
        .unwrap_or_else(|| panic!("no qoi `{name}`"));
    (q.value, q.unit)
}

fn config_error(r: Result<SolidModel, SolidError>) -> config_check::ConfigError {
    match r {
        Err(SolidError::Config(e)) => e,
        other => panic!("expected a config error, got {:?}", other.map(|_| ())),
    }
}

/// 20 × 12 plate with u = H (X − c): u_x = 2e-6 (x − c_x) + 1e-6 (y − c_y),
/// u_y = −3e-6 (y − c_y).
fn linear_plate(qoi: Vec<QoiConfig>) -> (SolidModel, impl Fn(&[f64]) -> [f64; 2]) {
    let mut cfg = plate(20, 12, "strain", "");
    let c = [4.0e-3, 1.0e-3, 0.0];
    #[rustfmt::skip]
    let h = Matrix3::new(
        2e-6, 1e-6, 0.0,
        0.0, -3e-6, 0.0,
        0.0, 0.0, 0.0,
    );
    with_gradient(&mut cfg, &h, &c);
    cfg.qoi = qoi;
    let m = model(&cfg).expect("model");
    let u = move |x: &[f64]| {
        [
            2e-6 * (x[0] - c[0]) + 1e-6 * (x[1] - c[1]),
            -3e-6 * (x[1] - c[1]),
        ]
    };
    (m, u)
}

#[test]
fn a_point_probe_reads_the_nearest_particle() {
    // Particles sit at ((i + 1/2) a, (j + 1/2) a).
    let p = [7.4e-3, 3.3e-3];
    let at = [7.5e-3, 3.5e-3];
    let (mut m, u) = linear_plate(vec![
        point("ux", "displacement_x", &p),
        point("uy", "displacement_y", &p),
        point("u", "displacement_magnitude", &p),
        point("vx", "velocity_x", &p),
        point("v", "velocity_magnitude", &p),
        point("d", "damage", &p),
        point("theta", "dilatation", &p),
    ]);
    let i = (0..m.num_particles())
        .find(|&i| {
            let x = &m.positions()[2 * i..2 * i + 2];
            (x[0] - at[0]).abs() < 1e-12 && (x[1] - at[1]).abs() < 1e-12
        })
        .expect("the particle at (7.5, 3.5) mm");
    let v: Vec<f64> = (0..2 * m.num_particles())
        .map(|k| k as f64 * 1e-3)
        .collect();
    m.set_velocity(&v).expect("velocity");
    let [ux, uy] = u(&m.positions()[2 * i..2 * i + 2]);
    assert_eq!(value(&m, "ux"), (m.displacement()[2 * i], "m".into()));
    assert!((value(&m, "ux").0 - ux).abs() < 1e-15 * ux.abs().max(1e-9));
    assert!((value(&m, "uy").0 - uy).abs() < 1e-15 * uy.abs().max(1e-9));
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * b.abs();
    let du = &m.displacement()[2 * i..2 * i + 2];
    assert!(close(value(&m, "u").0, du[0].hypot(du[1])));
    assert_eq!(value(&m, "vx"), (v[2 * i], "m/s".into()));
    assert!(close(value(&m, "v").0, v[2 * i].hypot(v[2 * i + 1])));
    assert_eq!(value(&m, "d"), (0.0, "-".into()));
    assert_eq!(value(&m, "theta"), (m.current_dilatation()[i], "-".into()));
}

#[test]
fn the_volume_weighted_mean_of_a_linear_field_over_a_box_is_its_centre_value() {
    // Particle centres x = 2.5 … 9.5 mm, y = 1.5 … 6.5 mm: centre (6, 4) mm.
    let b = bx([2.2e-3, 9.8e-3], [1.2e-3, 6.8e-3], None);
    let (m, u) = linear_plate(vec![
        region("ux_mean", "displacement_x", "mean", b.clone()),
        region("uy_mean", "displacement_y", "mean", b.clone()),
        region("ux_all", "displacement_x", "mean", None),
        region("ux_min", "displacement_x", "min", b.clone()),
        region("ux_max", "displacement_x", "max", b.clone()),
        region("uy_max", "displacement_y", "max", None),
    ]);
    let [ux, uy] = u(&[6.0e-3, 4.0e-3]);
    let (v, unit) = value(&m, "ux_mean");
    assert_eq!(unit, "m");
    assert!((v - ux).abs() < 1e-12 * 1e-8, "{v} vs {ux}");
    assert!((value(&m, "uy_mean").0 - uy).abs() < 1e-12 * 1e-8);
    // Whole plate: centre (10, 6) mm.
    let [ux, _] = u(&[10.0e-3, 6.0e-3]);
    assert!((value(&m, "ux_all").0 - ux).abs() < 1e-12 * 1e-8);
    // Extremes: the box's particles with the smallest / largest u_x (the corners).
    let (lo, hi) = (0..m.num_particles())
        .filter(|&i| {
            let x = &m.positions()[2 * i..2 * i + 2];
            x[0] > 2.2e-3 && x[0] < 9.8e-3 && x[1] > 1.2e-3 && x[1] < 6.8e-3
        })
        .map(|i| m.displacement()[2 * i])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), u| {
            (lo.min(u), hi.max(u))
        });
    assert_eq!(value(&m, "ux_min").0, lo);
    assert_eq!(value(&m, "ux_max").0, hi);
    assert!((lo - u(&[2.5e-3, 1.5e-3])[0]).abs() < 1e-20);
    assert!((hi - u(&[9.5e-3, 6.5e-3])[0]).abs() < 1e-20);
    let top = m
        .displacement()
        .chunks_exact(2)
        .map(|u| u[1])
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(value(&m, "uy_max").0, top);
}

#[test]
fn region_mean_of_the_dilatation_in_the_bulk_is_the_trace() {
    let mut cfg = cube(11, "inverse_distance", "");
    #[rustfmt::skip]
    let h = Matrix3::new(
        3e-7, 1e-7, -2e-7,
        0.5e-7, -1e-7, 0.7e-7,
        -1e-7, 2e-7, 4e-7,
    );
    with_gradient(&mut cfg, &h, &[5.5e-3; 3]);
    let inner = [3.2e-3, 7.8e-3];
    cfg.qoi = vec![
        region("theta", "dilatation", "mean", bx(inner, inner, Some(inner))),
        region("theta_min", "dilatation", "min", None),
        region("uz", "displacement_z", "max", bx(inner, inner, None)),
    ];
    let m = model(&cfg).expect("model");
    let tr = h.trace();
    let (v, unit) = value(&m, "theta");
    assert_eq!(unit, "-");
    assert!((v - tr).abs() < 1e-6 * tr.abs(), "{v} vs {tr}");
    let theta = m.current_dilatation();
    assert_eq!(
        value(&m, "theta_min").0,
        theta.iter().copied().fold(f64::INFINITY, f64::min)
    );
    // The box without z takes every z: u_z largest at the largest x, y, z of the box.
    let (uz, unit) = value(&m, "uz");
    assert_eq!(unit, "m");
    let c = 5.5e-3;
    let expect = -1e-7 * (3.5e-3 - c) + 2e-7 * (7.5e-3 - c) + 4e-7 * (10.5e-3 - c);
    assert!(
        (uz - expect).abs() < 1e-12 * expect.abs(),
        "{uz} vs {expect}"
    );
}

#[test]
fn a_damage_probe_sees_the_notch() {
    let mut cfg = crate::config::tests::example();
    cfg.qoi = vec![
        region(
            "d_notch",
            "damage",
            "max",
            bx([0.045, 0.055], [0.0, 0.01], None),
        ),
        region(
            "d_far",
            "damage",
            "max",
            bx([0.0, 0.01], [0.04, 0.05], None),
        ),
        region("d_mean", "damage", "mean", None),
    ];
    let m = model(&cfg).expect("model");
    let q = m.qois();
    let get = |n: &str| q.iter().find(|q| q.name == n).expect("qoi").value;
    assert!(get("d_notch") > 0.0);
    assert_eq!(get("d_notch"), get("max_damage"));
    assert_eq!(get("d_far"), 0.0);
    // Equal volumes: the volume-weighted mean is the plain mean of `mean_damage`.
    assert!((get("d_mean") - get("mean_damage")).abs() < 1e-14);
}

const PROBES: &str = r#"
[[qoi]]
kind = "point"
name = "ux_tip"
field = "displacement_x"
point = [0.05, 0.005]

[[qoi]]
kind = "region"
name = "damage_band_max"
field = "damage"
stat = "max"
region = { x = [0.04, 0.06], y = [0.0, 0.05] }
"#;

fn example_with(extra: &str) -> SolidConfig {
    parse(&format!("{EXAMPLE}{PROBES}{extra}"))
}

#[test]
fn probes_parse_round_trip_and_report_in_config_order() {
    let cfg = example_with("[[qoi]]\nkind = \"fragments\"\n");
    cfg.validate().expect("valid");
    let back = SolidConfig::from_toml_str(&cfg.to_toml_string().expect("toml")).expect("parse");
    assert_eq!(back, cfg);
    let m = model(&cfg).expect("model");
    let q = m.qois();
    let cols: Vec<_> = q[5..]
        .iter()
        .map(|q| (q.name.as_str(), q.unit.as_str()))
        .collect();
    assert_eq!(
        cols,
        [
            ("ux_tip", "m"),
            ("damage_band_max", "-"),
            ("fragment_count", "-"),
            ("largest_fragment_mass", "kg/m"),
            ("median_fragment_mass", "kg/m"),
            ("projectile_kinetic_energy", "J/m"),
        ]
    );
}

#[test]
fn bad_probe_keys_are_refused_naming_the_key() {
    // The example has no qoi: the extra one is qoi[2].
    let err = |extra: &str| example_with(extra).validate().expect_err("refused");
    let e = err("[[qoi]]\nkind = \"point\"\nname = \"x\"\nfield = \"damag\"\npoint = [0.0, 0.0]\n");
    assert_eq!(e.key, "qoi[2].field");
    assert_eq!(
        e.reason,
        "unknown field `damag`; expected one of damage, displacement_x, displacement_y, \
         displacement_z, displacement_magnitude, velocity_x, velocity_y, velocity_z, \
         velocity_magnitude, dilatation"
    );
    let e = err(
        "[[qoi]]\nkind = \"point\"\nname = \"x\"\nfield = \"displacement_z\"\npoint = [0.0, 0.0]\n",
    );
    assert_eq!(e.key, "qoi[2].field");
    assert!(e.reason.contains("needs a 3D model"), "{e}");
    let e = err("[[qoi]]\nkind = \"region\"\nname = \"x\"\nstat = \"max\"\n");
    assert_eq!(e.key, "qoi[2].field");
    let e = err("[[qoi]]\nkind = \"region\"\nname = \"x\"\nfield = \"damage\"\n");
    assert_eq!(e.key, "qoi[2].stat");
    let e =
        err("[[qoi]]\nkind = \"region\"\nname = \"x\"\nfield = \"damage\"\nstat = \"median\"\n");
    assert_eq!(e.key, "qoi[2].stat");
    assert_eq!(
        e.reason,
        "unknown stat `median`; expected one of mean, min, max"
    );
    let e = err("[[qoi]]\nkind = \"point\"\nname = \"x\"\nfield = \"damage\"\npoint = [0.0]\n");
    assert_eq!(e.key, "qoi[2].point");
    let e = err("[[qoi]]\nkind = \"point\"\nname = \"x\"\nfield = \"damage\"\npoint = [0.0, 0.0]\nstat = \"max\"\n");
    assert_eq!(e.key, "qoi[2].stat");
    assert!(e.reason.contains("not used by kind = \"point\""), "{e}");
    let e = err("[[qoi]]\nkind = \"region\"\nfield = \"damage\"\nstat = \"max\"\n");
    assert_eq!(e.key, "qoi[2].name");
    let e = err(
        "[[qoi]]\nkind = \"region\"\nname = \"max_damage\"\nfield = \"damage\"\nstat = \"max\"\n",
    );
    assert_eq!(e.key, "qoi[2].name");
    assert!(e.reason.contains("reserved"), "{e}");
    let e =
        err("[[qoi]]\nkind = \"region\"\nname = \"ux_tip\"\nfield = \"damage\"\nstat = \"max\"\n");
    assert_eq!(
        (e.key.as_str(), e.reason.as_str()),
        ("qoi[2].name", "`ux_tip` is already used by qoi[0]")
    );
    // Also against the default name of another kind.
    let e = err("[[qoi]]\nkind = \"region\"\nname = \"fragment_count\"\nfield = \"damage\"\nstat = \"max\"\n[[qoi]]\nkind = \"fragments\"\n");
    assert_eq!(e.key, "qoi[3].name");
    let e = err("[[qoi]]\nkind = \"region\"\nname = \"x\"\nfield = \"damage\"\nstat = \"max\"\nregion = { x = [0.0, 0.01], y = [0.0, 0.01], z = [0.0, 1.0] }\n");
    assert_eq!(e.key, "qoi[2].region");
    let e = err("[[qoi]]\nkind = \"fragments\"\nfield = \"damage\"\n");
    assert_eq!(e.key, "qoi[2].field");
}

#[test]
fn an_empty_box_or_a_point_off_the_body_is_refused_at_construction() {
    let build = |extra: &str| config_error(model(&example_with(extra)));
    let e = build("[[qoi]]\nkind = \"region\"\nname = \"x\"\nfield = \"damage\"\nstat = \"mean\"\nregion = { x = [0.2, 0.3], y = [0.0, 0.05] }\n");
    assert_eq!(e.key, "qoi[2].region");
    assert!(e.reason.contains("selects no particle"), "{e}");
    // The plate is [0, 0.1] × [0, 0.05]; δ ≈ 3 mm.
    let e = build(
        "[[qoi]]\nkind = \"point\"\nname = \"x\"\nfield = \"damage\"\npoint = [0.11, 0.02]\n",
    );
    assert_eq!(e.key, "qoi[2].point");
    assert!(e.reason.contains("outside the body"), "{e}");
    // Just outside the surface but within the horizon: the surface particle.
    let m = model(&example_with(
        "[[qoi]]\nkind = \"point\"\nname = \"x\"\nfield = \"displacement_x\"\npoint = [0.101, 0.02]\n",
    ))
    .expect("within the horizon");
    assert_eq!(value(&m, "x").1, "m");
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
    let units: Vec<_> = ProbeField::ALL.iter().map(|f| f.unit()).collect();
    assert_eq!(
        units,
        ["-", "m", "m", "m", "m", "m/s", "m/s", "m/s", "m/s", "-"]
    );
}

#[test]
fn the_region_mean_is_volume_weighted_on_mesh_particles_of_unequal_volume() {
    // Particles at the centroids of a graded layered mesh: 4 thin rows (1 mm) under 2
    // thick ones (4 mm). Σ V_i y_i / Σ V_i is the body's centroid, y = 6 mm; the plain
    // particle average is (0.5 + 1.5 + 2.5 + 3.5 + 6 + 10)/6 = 4 mm.
    let mut cfg = plate(12, 12, "strain", "");
    cfg.lattice = None;
    cfg.mesh = Some(mesh::MeshSpec::LayeredRectangle {
        cell: mesh::CellKind::Quad4,
        x: [0.0, 12.0e-3],
        y0: 0.0,
        nx: 12,
        layers: vec![
            mesh::generate::Layer::new("thin", 4.0e-3, 4),
            mesh::generate::Layer::new("thick", 8.0e-3, 2),
        ],
    });
    #[rustfmt::skip]
    let h = Matrix3::new(
        0.0, 0.0, 0.0,
        0.0, 1e-6, 0.0,
        0.0, 0.0, 0.0,
    );
    with_gradient(&mut cfg, &h, &[0.0; 3]);
    cfg.qoi = vec![region("uy", "displacement_y", "mean", None)];
    let m = model(&cfg).expect("model");
    let plain =
        m.displacement().chunks_exact(2).map(|u| u[1]).sum::<f64>() / m.num_particles() as f64;
    let exact = 1e-6 * 6.0e-3;
    assert!(
        (plain - exact).abs() > 1e-2 * exact,
        "the test can fail: {plain}"
    );
    let (v, unit) = value(&m, "uy");
    assert_eq!(unit, "m");
    assert!((v - exact).abs() < 1e-12 * exact, "{v} vs {exact}");
}
