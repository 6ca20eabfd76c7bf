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
        // Lagged breaking and crack paths are for quasi-static load steps (the example
        // integrates with Verlet); lagged breaking breaks once, so no rounds.
        (
            Box::new(|c| c.integrator.lagged_breaking = true),
            "integrator.lagged_breaking",
        ),
        (
            Box::new(|c| {
                c.integrator.kind = IntegratorKind::Adr;
                c.integrator.lagged_breaking = true;
                c.integrator.max_break_rounds = Some(3);
            }),
            "integrator.lagged_breaking",
        ),
        (
            Box::new(|c| {
                c.integrator.kind = IntegratorKind::Newton;
                c.integrator.lagged_breaking = true;
                c.integrator.break_tolerance = Some(1e-4);
            }),
            "integrator.lagged_breaking",
        ),
        (
            Box::new(|c| c.crack_path = c.notch.clone()),
            "crack_path[0]",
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

#[test]
fn a_rigid_plate_is_refused_with_newton_load_steps() {
    let plate = "[[boundary]]\nname = \"plate\"\nregion = { x = [0.099, 0.1], y = [0.0, 0.05] }\nkind = \"rigid_plate\"\ncomponent = \"x\"\nvalue = 1.0e3\n";
    let mut cfg = example_plus(plate).expect("parses");
    cfg.boundary.remove(1);
    cfg.integrator.kind = IntegratorKind::Adr;
    cfg.validate().expect("a plate with ADR");
    cfg.integrator.kind = IntegratorKind::Newton;
    let err = cfg.validate().expect_err("a plate with Newton");
    assert_eq!(err.key, "boundary[1].kind", "{err}");
    assert!(
        err.to_string()
            .contains("not with `integrator.kind = \"newton\"`"),
        "{err}"
    );
}

/// The example with `extra` appended (its boundaries are [0] `left_grip`, [1]
/// `right_pull`; it has no qoi).
fn example_plus(extra: &str) -> Result<SolidConfig, toml::de::Error> {
    SolidConfig::from_toml_str(&format!("{EXAMPLE}{extra}"))
}

#[test]
fn traction_and_pressure_keys_parse_round_trip_and_are_checked() {
    const PULL: &str =
        "[[boundary]]\nname = \"t\"\nregion = { x = [0.099, 0.1], y = [0.0, 0.05] }\n";
    let good = [
        "kind = \"traction\"\nvector = [1.0e6, -2.0e5]\n",
        "kind = \"traction\"\ncomponent = \"y\"\nvalue = 1.0e6\n",
        "kind = \"traction\"\ncomponent = \"x\"\ntable = [[0.0, 0.0], [1.0, 1.0e6]]\n",
        "kind = \"pressure\"\nvalue = 2.0e6\n",
        "kind = \"pressure\"\ntable = [[0.0, 0.0], [1.0, 2.0e6]]\nnormal = \"particle\"\n",
        "kind = \"pressure\"\nvalue = 2.0e6\nnormal = \"face\"\n",
    ];
    for g in good {
        let cfg = example_plus(&format!("{PULL}{g}")).expect("parses");
        cfg.validate().unwrap_or_else(|e| panic!("{g}: {e}"));
        let back = SolidConfig::from_toml_str(&cfg.to_toml_string().expect("ser")).expect("de");
        assert_eq!(back, cfg);
    }
    let cfg = example_plus(&format!("{PULL}{}", good[4])).expect("parses");
    assert_eq!(cfg.boundary[2].kind, BoundaryKind::Pressure);
    assert_eq!(cfg.boundary[2].normal, Some(LoadNormal::Particle));
    let bad: [(&str, &str, &str); 14] = [
        (
            "kind = \"traction\"\n",
            "boundary[2].vector",
            "a traction needs `vector`",
        ),
        (
            "kind = \"traction\"\nvector = [1.0e6]\n",
            "boundary[2].vector",
            "needs 2 finite",
        ),
        (
            "kind = \"traction\"\nvector = [nan, 0.0]\n",
            "boundary[2].vector",
            "finite",
        ),
        (
            "kind = \"traction\"\nvector = [1.0, 0.0]\ncomponent = \"x\"\n",
            "boundary[2].vector",
            "either",
        ),
        (
            "kind = \"traction\"\nvector = [1.0, 0.0]\nvalue = 1.0\n",
            "boundary[2].vector",
            "either",
        ),
        (
            "kind = \"traction\"\nvalue = 1.0e6\n",
            "boundary[2].component",
            "required",
        ),
        (
            "kind = \"traction\"\ncomponent = \"z\"\nvalue = 1.0e6\n",
            "boundary[2].component",
            "3D only",
        ),
        (
            "kind = \"traction\"\ncomponent = \"x\"\nvalue = inf\n",
            "boundary[2].value",
            "finite",
        ),
        (
            "kind = \"traction\"\ncomponent = \"x\"\ntable = [[1.0, 0.0], [0.5, 1.0]]\n",
            "boundary[2].table",
            "increasing t",
        ),
        (
            "kind = \"traction\"\ncomponent = \"x\"\nrate = 1.0\n",
            "boundary[2].rate",
            "not allowed",
        ),
        (
            "kind = \"traction\"\nvector = [1.0, 0.0]\nnormal = \"face\"\n",
            "boundary[2].normal",
            "not allowed",
        ),
        (
            "kind = \"pressure\"\n",
            "boundary[2].value",
            "a pressure needs `value`",
        ),
        (
            "kind = \"pressure\"\nvalue = nan\n",
            "boundary[2].value",
            "finite",
        ),
        (
            "kind = \"pressure\"\nvalue = 1.0\ntable = [[0.0, 1.0]]\n",
            "boundary[2].table",
            "either",
        ),
    ];
    for (b, key, reason) in bad {
        let cfg = example_plus(&format!("{PULL}{b}")).expect("parses");
        let e = cfg.validate().expect_err(b);
        assert_eq!(e.key, key, "{b}: {e}");
        assert!(e.reason.contains(reason), "{b}: {e}");
    }
    for b in [
        "kind = \"pressure\"\nvalue = 1.0\ncomponent = \"x\"\n",
        "kind = \"pressure\"\nvalue = 1.0\nvector = [1.0, 0.0]\n",
    ] {
        let e = example_plus(&format!("{PULL}{b}"))
            .expect("parses")
            .validate()
            .expect_err(b);
        assert!(
            e.reason.contains("not allowed with kind = \"pressure\""),
            "{e}"
        );
    }
    let e = example_plus(&format!(
        "{PULL}kind = \"pressure\"\nvalue = 1.0\nnormal = \"radial\"\n"
    ))
    .expect_err("unknown normal");
    assert!(e.to_string().contains("radial"), "{e}");
}

#[test]
fn reaction_and_strain_keys_are_checked() {
    let r =
        "[[qoi]]\nkind = \"reaction\"\nname = \"r\"\nboundary = \"left_grip\"\ncomponent = \"x\"\n";
    let s = "[[qoi]]\nkind = \"strain\"\nname = \"e\"\ncomponent = \"x\"\n\
             region_a = { x = [0.02, 0.03], y = [0.0, 0.05] }\n\
             region_b = { x = [0.07, 0.08], y = [0.0, 0.05] }\n";
    let cfg = example_plus(&format!("{r}{s}")).expect("parses");
    cfg.validate().expect("valid");
    assert_eq!(cfg.qoi[0].kind, QoiKind::Reaction);
    assert_eq!(cfg.qoi[1].names(), ["e"]);
    let back = SolidConfig::from_toml_str(&cfg.to_toml_string().expect("ser")).expect("de");
    assert_eq!(back, cfg);
    let bad: [(String, &str, &str); 11] = [
        (
            r.replace("left_grip", "left"),
            "qoi[0].boundary",
            "no [[boundary]] is named `left`",
        ),
        (
            r.replace("boundary = \"left_grip\"\n", ""),
            "qoi[0].boundary",
            "needs `boundary`",
        ),
        (
            r.replace("component = \"x\"\n", ""),
            "qoi[0].component",
            "required",
        ),
        (r.replace("\"x\"", "\"z\""), "qoi[0].component", "3D only"),
        (
            r.replace("name = \"r\"\n", ""),
            "qoi[0].name",
            "needs a non-empty `name`",
        ),
        (
            r.replace("name = \"r\"", "name = \"strain_energy\""),
            "qoi[0].name",
            "reserved",
        ),
        (
            format!("{r}field = \"damage\"\n"),
            "qoi[0].field",
            "not used by kind = \"reaction\"",
        ),
        (
            s.replace("region_b = { x = [0.07, 0.08], y = [0.0, 0.05] }\n", ""),
            "qoi[0].region_b",
            "two gauge boxes",
        ),
        (
            s.replace("[0.07, 0.08]", "[0.08, 0.07]"),
            "qoi[0].region_b",
            "min < max",
        ),
        (
            format!("{s}boundary = \"left_grip\"\n"),
            "qoi[0].boundary",
            "not used by kind = \"strain\"",
        ),
        (
            format!("{r}{}", s.replace("\"e\"", "\"r\"")),
            "qoi[1].name",
            "already used by qoi[0]",
        ),
    ];
    for (q, key, reason) in bad {
        let e = example_plus(&q).expect("parses").validate().expect_err(&q);
        assert_eq!(e.key, key, "{q}: {e}");
        assert!(e.reason.contains(reason), "{q}: {e}");
    }
}
