//! Rigid plates (`kind = "rigid_plate"`, [`crate::plate`]): a plane-strain block squeezed
//! between two plates reaches the drained uniaxial-stress strain, its plate rows stay
//! rigid and slide freely; the config's refusals name the boundary.

use crate::config::SolidConfig;
use crate::SolidError;

const BODY: &str = "[lattice]\nx = [-0.0105, 0.0105]\ny = [-0.0105, 0.0105]\nspacing = 1.0e-3\n\
    [material]\ndensity = 2500.0\nbulk_modulus = 5.5e9\nshear_modulus = 6.0e9\n\
    critical_stretch = inf\n\
    [model]\nplane = \"strain\"\nhorizon = 3.015e-3\ninfluence = \"one\"\n";

const SYMMETRY: &str = "[[boundary]]\nname = \"sym_x\"\n\
    region = { x = [-1.0e-4, 1.0e-4], y = [-0.0105, 0.0105] }\nkind = \"roller\"\ncomponent = \"x\"\n\
    [[boundary]]\nname = \"sym_y\"\n\
    region = { x = [-0.0105, 0.0105], y = [-1.0e-4, 1.0e-4] }\nkind = \"roller\"\ncomponent = \"y\"\n";

/// The two plates (rows y = ±10 mm) pressing with σ = 1 MPa over the width 2a = 21 mm.
fn plates(value: &str) -> String {
    format!(
        "[[boundary]]\nname = \"top\"\nregion = {{ x = [-0.0105, 0.0105], y = [0.0095, 0.0105] }}\n\
         kind = \"rigid_plate\"\ncomponent = \"y\"\n{value}\n\
         [[boundary]]\nname = \"bottom\"\nregion = {{ x = [-0.0105, 0.0105], y = [-0.0105, -0.0095] }}\n\
         kind = \"rigid_plate\"\ncomponent = \"y\"\nvalue = 2.1e4\n"
    )
}

fn config(extra: &str) -> SolidConfig {
    let text = format!("{BODY}{extra}");
    SolidConfig::from_toml_str(&text).unwrap_or_else(|e| panic!("config: {e}\n{text}"))
}

#[test]
fn a_block_between_two_rigid_plates_takes_the_uniaxial_stress_strain() {
    let cfg = config(&format!(
        "[integrator]\nkind = \"adr\"\ntolerance = 1.0e-10\nmax_iterations = 400000\n\
         {SYMMETRY}{}",
        plates("value = -2.1e4")
    ));
    let mut m = crate::test_support::model(&cfg).expect("model");
    m.advance(0.0, 1.0).expect("adr");
    let (x, u) = (m.positions(), m.displacement());
    let top: Vec<usize> = (0..m.num_particles())
        .filter(|&i| (x[2 * i + 1] - 0.010).abs() < 1e-6)
        .collect();
    assert_eq!(top.len(), 21);
    // The plate row moves as one along y ...
    let w = u[2 * top[0] + 1];
    for &i in &top {
        assert!(
            (u[2 * i + 1] / w - 1.0).abs() < 1e-12,
            "{} vs {w}",
            u[2 * i + 1]
        );
    }
    // ... by the plane-strain uniaxial-stress strain σ(1 − ν)/(2G) (ν = 0.1) times its
    // height, to the peridynamic surface layers' 1 %, ...
    let want = -1.0e6 * 0.9 / (2.0 * 6.0e9) * 0.010;
    assert!((w / want - 1.0).abs() < 0.01, "plate {w} against {want}");
    // ... and slides: the plate row's ends spread sideways by ν(1 + ν)σ/E per metre
    // (frictionless), as the middle row's do.
    let spread = |row_y: f64| {
        let end = (0..m.num_particles())
            .find(|&i| (x[2 * i] - 0.010).abs() < 1e-6 && (x[2 * i + 1] - row_y).abs() < 1e-6)
            .unwrap();
        u[2 * end]
    };
    let lateral = 0.1 * 1.0e6 / (2.0 * 6.0e9) * 0.010;
    for row in [0.0, 0.010] {
        let s = spread(row);
        assert!(
            (s / lateral - 1.0).abs() < 0.1,
            "row {row}: {s} against {lateral}"
        );
    }
}

#[test]
fn under_the_explicit_integrator_a_plate_moves_as_one_and_pushes() {
    let cfg = config(&format!(
        "[integrator]\ndamping = 0.0\n{SYMMETRY}{}",
        plates("table = [[0.0, 0.0], [1.0e-5, -2.1e4]]")
    ));
    let mut m = crate::test_support::model(&cfg).expect("model");
    m.advance(0.0, 5.0e-6).expect("verlet");
    let (x, u) = (m.positions(), m.displacement());
    let top: Vec<usize> = (0..m.num_particles())
        .filter(|&i| (x[2 * i + 1] - 0.010).abs() < 1e-6)
        .collect();
    let w = u[2 * top[0] + 1];
    assert!(w < 0.0, "the plate did not move down: {w}");
    assert!(top.iter().all(|&i| u[2 * i + 1] == w));
    // The rows below are compressed too, less the farther from the plate.
    let row_mean = |y: f64| {
        let r: Vec<f64> = (0..m.num_particles())
            .filter(|&i| (x[2 * i + 1] - y).abs() < 1e-6)
            .map(|i| u[2 * i + 1])
            .collect();
        r.iter().sum::<f64>() / r.len() as f64
    };
    assert!(row_mean(0.009) < 0.0 && row_mean(0.009) > w);
}

#[test]
fn rigid_plate_configs_are_refused_naming_the_boundary() {
    // No force: refused by the config check.
    let cfg = config(&plates(""));
    let e = cfg.validate().expect_err("a plate without its force");
    assert_eq!(e.key, "boundary[0].value");
    // A vector is not a plate's.
    let cfg = config(&plates("value = -1.0\nvector = [0.0, 1.0]"));
    assert_eq!(
        cfg.validate().expect_err("vector").key,
        "boundary[0].vector"
    );
    // Held along its own component by a roller: refused at construction.
    let held = "[[boundary]]\nname = \"held\"\n\
        region = { x = [-0.0105, 0.0105], y = [0.0095, 0.0105] }\nkind = \"roller\"\ncomponent = \"y\"\n";
    let cfg = config(&format!("{held}{}", plates("value = -1.0")));
    cfg.validate()
        .expect("validate does not look at the particles");
    match crate::test_support::model(&cfg) {
        Err(SolidError::Config(e)) => {
            assert_eq!(e.key, "boundary[1].region");
            assert!(e.reason.contains("`top`"), "{}", e.reason);
        }
        other => panic!("expected a config error, got {:?}", other.err()),
    }
    // A roller along another component is fine (the plates of Mandel's problem).
    let sideways = held.replace("component = \"y\"", "component = \"x\"");
    crate::test_support::model(&config(&format!("{sideways}{}", plates("value = -1.0"))))
        .expect("a plate may roll sideways");
    // Two plates on one set along one component: refused.
    let twice = plates("value = -1.0")
        .replace("name = \"bottom\"", "name = \"again\"")
        .replace("y = [-0.0105, -0.0095]", "y = [0.0095, 0.0105]");
    match crate::test_support::model(&config(&twice)) {
        Err(SolidError::Config(e)) => {
            assert_eq!(e.key, "boundary[1].region");
            assert!(e.reason.contains("shares particles"), "{}", e.reason);
        }
        other => panic!("expected a config error, got {:?}", other.err()),
    }
}
