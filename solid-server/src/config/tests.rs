//! Tests of the `[solid]` table: parsing, round trips, defaults, validation keys.

use super::*;

pub(crate) const EXAMPLE: &str = r#"
[lattice]
x = [0.0, 0.1]
y = [0.0, 0.05]
spacing = 1.0e-3
[material]
density = 2500.0
bulk_modulus = 1.0e10
shear_modulus = 6.0e9
biot_coefficient = 0.8
critical_stretch = 1.0e-3
[model]
plane = "strain"
horizon = 3.015e-3
influence = "one"
[integrator]
safety_factor = 0.5
damping = 0.0
[[notch]]
from = [0.05, 0.0]
to = [0.05, 0.005]
[[boundary]]
name = "left_grip"
region = { x = [0.0, 0.003], y = [0.0, 0.05] }
kind = "fixed"
[[boundary]]
name = "right_pull"
region = { x = [0.097, 0.1], y = [0.0, 0.05] }
kind = "displacement"
component = "x"
rate = 1.0e-3
"#;

pub(crate) fn example() -> SolidConfig {
    SolidConfig::from_toml_str(EXAMPLE).expect("example parses")
}

#[test]
fn example_parses_validates_and_round_trips() {
    let cfg = example();
    cfg.validate().expect("example is valid");
    assert_eq!(cfg.boundary.len(), 2);
    assert_eq!(cfg.boundary[1].component, Some(Component::X));
    assert_eq!(cfg.boundary[1].value, None);
    let s = cfg.to_toml_string().expect("serialises");
    let back = SolidConfig::from_toml_str(&s).expect("reparses");
    assert_eq!(back, cfg);
}

#[test]
fn round_trip_inside_a_bigger_deck() {
    // The orchestrator embeds the table as [solid] and sends the sub-table back.
    #[derive(Serialize, Deserialize)]
    struct Deck {
        solid: SolidConfig,
    }
    let deck = Deck { solid: example() };
    let s = toml::to_string(&deck).expect("serialises");
    let back: Deck = toml::from_str(&s).expect("reparses");
    assert_eq!(back.solid, deck.solid);
    let inner = back.solid.to_toml_string().expect("serialises");
    assert_eq!(
        SolidConfig::from_toml_str(&inner).expect("reparses"),
        deck.solid
    );
}

#[test]
fn mesh_is_checked_naming_mesh_keys() {
    let with = |m: mesh::MeshSpec| {
        let mut cfg = example();
        cfg.lattice = None;
        cfg.mesh = Some(m);
        cfg.validate()
    };
    let rect = |nx| mesh::MeshSpec::Rectangle {
        cell: mesh::CellKind::Quad4,
        x: [0.0, 0.1],
        y: [0.0, 0.05],
        nx,
        ny: 50,
    };
    with(rect(100)).expect("a rectangle mesh is valid");
    assert_eq!(with(rect(0)).unwrap_err().key, "mesh.nx");
    let e = with(mesh::MeshSpec::QuarterAnnulus {
        cell: mesh::CellKind::Quad4,
        r_inner: 0.01,
        r_outer: 0.1,
        n_radial: 4,
        n_angular: 4,
        radial_grading: None,
        radial_ratio: None,
    })
    .unwrap_err();
    assert_eq!(e.key, "mesh.generator");
    assert!(
        e.reason.contains("`quarter_annulus` is not supported"),
        "{e}"
    );
    let s = EXAMPLE.replace(
        "[lattice]\nx = [0.0, 0.1]\ny = [0.0, 0.05]\nspacing = 1.0e-3\n",
        "[mesh]\ngenerator = \"cylinder\"\nradius = 0.1\nheight = 0.1\nn_radial = 2\nn_axial = 2\n",
    );
    let cfg = SolidConfig::from_toml_str(&s).expect("a cylinder parses");
    assert_eq!(cfg.validate().unwrap_err().key, "mesh.generator");
}

#[test]
fn defaults_apply() {
    let s = EXAMPLE.replace("[integrator]\nsafety_factor = 0.5\ndamping = 0.0\n", "");
    let cfg = SolidConfig::from_toml_str(&s).expect("parses");
    assert_eq!(cfg.integrator, IntegratorConfig::default());
    assert_eq!(cfg.integrator.safety_factor, 0.5);
}

#[test]
fn unknown_key_is_rejected_by_name() {
    let s = EXAMPLE.replace("spacing = 1.0e-3", "spacing = 1.0e-3\nspaceing = 2.0");
    let err = SolidConfig::from_toml_str(&s).expect_err("unknown key");
    assert!(err.to_string().contains("spaceing"), "{err}");
    let s = EXAMPLE.replace("kind = \"fixed\"", "kind = \"fixed\"\nspeed = 1.0");
    let err = SolidConfig::from_toml_str(&s).expect_err("unknown key");
    assert!(err.to_string().contains("speed"), "{err}");
    let s = EXAMPLE.replace("plane = \"strain\"", "plane = \"axisymmetric\"");
    let err = SolidConfig::from_toml_str(&s).expect_err("unknown variant");
    assert!(err.to_string().contains("axisymmetric"), "{err}");
}

#[test]
fn validate_names_the_key() {
    let mut cfg = example();
    cfg.material.bulk_modulus = -1.0e10;
    let err = cfg.validate().expect_err("negative K");
    assert_eq!(err.key, "material.bulk_modulus");
    assert!(
        err.to_string().starts_with("`material.bulk_modulus`: "),
        "{err}"
    );

    type Mutation = (Box<dyn Fn(&mut SolidConfig)>, &'static str);
    let cases: Vec<Mutation> = vec![
        (Box::new(|c| c.material.density = 0.0), "material.density"),
        (
            Box::new(|c| c.material.shear_modulus = f64::NAN),
            "material.shear_modulus",
        ),
        (
            Box::new(|c| c.material.biot_coefficient = 1.5),
            "material.biot_coefficient",
        ),
        (
            Box::new(|c| c.material.critical_stretch = Some(0.0)),
            "material.critical_stretch",
        ),
        (Box::new(|c| c.model.horizon = 0.5e-3), "model.horizon"),
        (
            Box::new(|c| c.lattice.as_mut().unwrap().spacing = -1.0),
            "lattice.spacing",
        ),
        (
            Box::new(|c| c.lattice.as_mut().unwrap().spacing = 3.0e-3),
            "lattice.x",
        ),
        (
            Box::new(|c| c.lattice.as_mut().unwrap().y = [0.05, 0.0]),
            "lattice.y",
        ),
        (
            Box::new(|c| c.lattice.as_mut().unwrap().spacing = 1.0e-6),
            "lattice.spacing",
        ),
        (
            Box::new(|c| c.integrator.safety_factor = 1.5),
            "integrator.safety_factor",
        ),
        (
            Box::new(|c| c.integrator.damping = -1.0),
            "integrator.damping",
        ),
        (Box::new(|c| c.notch[0].to = c.notch[0].from), "notch[0]"),
        (
            Box::new(|c| c.boundary[1].name = "left_grip".into()),
            "boundary[1].name",
        ),
        (
            Box::new(|c| c.boundary[0].region.as_mut().unwrap().x = [1.0, 0.0]),
            "boundary[0].region",
        ),
        (
            Box::new(|c| c.boundary[1].component = None),
            "boundary[1].component",
        ),
        (
            Box::new(|c| c.boundary[0].rate = Some(1.0)),
            "boundary[0].rate",
        ),
        (
            Box::new(|c| c.boundary[1].rate = Some(f64::INFINITY)),
            "boundary[1].rate",
        ),
    ];
    for (mutate, key) in cases {
        let mut cfg = example();
        mutate(&mut cfg);
        let err = cfg.validate().expect_err(key);
        assert_eq!(err.key, key, "{err}");
    }
    // Infinite critical stretch = no fracture, accepted.
    let mut cfg = example();
    cfg.material.critical_stretch = Some(f64::INFINITY);
    cfg.validate().expect("inf critical stretch");
    let back = SolidConfig::from_toml_str(&cfg.to_toml_string().expect("ser")).expect("de");
    assert_eq!(back, cfg);
}
