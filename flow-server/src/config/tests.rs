use super::*;

pub(crate) const EXAMPLE: &str = r#"
[mesh]
generator = "rectangle"
cell = "quad4"
x = [0.0, 0.1]
y = [0.0, 0.05]
nx = 40
ny = 20

[fluid]
viscosity = 1.0e-3

[rock]
permeability = 1.0e-15
fractured_permeability = 1.0e-11
specific_storage = 1.0e-9

[time]
max_step = 1.0e-4

[initial]
pressure = 0.0

[[boundary]]
tag = "bottom"
kind = "dirichlet"
value = 1.0e6

[[qoi]]
name = "flux_top"
kind = "boundary_flux"
tag = "top"

[[qoi]]
name = "p_center"
kind = "point_pressure"
point = [0.05, 0.025]
"#;

#[test]
fn example_parses_validates_and_round_trips() {
    let cfg = FlowConfig::from_toml_str(EXAMPLE).unwrap();
    assert_eq!(cfg.time.max_step, Some(1e-4));
    assert_eq!(cfg.qoi.len(), 2);
    let text = cfg.to_toml_string().unwrap();
    let back: FlowConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    // Also inside a bigger document as the orchestrator embeds it.
    #[derive(Serialize, Deserialize)]
    struct Outer {
        flow: FlowConfig,
    }
    let outer = toml::to_string(&Outer { flow: cfg.clone() }).unwrap();
    let back: Outer = toml::from_str(&outer).unwrap();
    assert_eq!(back.flow, cfg);
    // Optional tables default.
    let mut min: FlowConfig = toml::from_str(EXAMPLE).unwrap();
    min.time = TimeConfig::default();
    let text = min.to_toml_string().unwrap();
    assert!(!text.contains("max_step"));
    assert_eq!(FlowConfig::from_toml_str(&text).unwrap(), min);
}

#[test]
fn unknown_keys_are_rejected_naming_the_key() {
    for (bad, key) in [
        (EXAMPLE.replace("viscosity =", "viscosityy ="), "viscosityy"),
        (EXAMPLE.replace("nx = 40", "nx = 40\nnz = 3"), "nz"),
        (
            EXAMPLE.replace("tag = \"top\"", "tag = \"top\"\nunit = \"x\""),
            "unit",
        ),
        (
            EXAMPLE.replace("value = 1.0e6", "value = 1.0e6\nvalu = 2"),
            "valu",
        ),
        (format!("{EXAMPLE}\n[extra]\na = 1\n"), "extra"),
    ] {
        let err = FlowConfig::from_toml_str(&bad).unwrap_err();
        assert!(err.reason.contains(&format!("`{key}`")), "{key}: {err}");
    }
    let err =
        FlowConfig::from_toml_str(&EXAMPLE.replace("\"dirichlet\"", "\"neumann\"")).unwrap_err();
    assert!(err.reason.contains("neumann"), "{err}");
}

fn with(f: impl FnOnce(&mut FlowConfig)) -> ConfigError {
    let mut cfg: FlowConfig = toml::from_str(EXAMPLE).unwrap();
    f(&mut cfg);
    cfg.validate().unwrap_err()
}

#[test]
fn validate_names_the_offending_key() {
    let e = with(|c| c.rock.permeability = -1e-15);
    assert_eq!(e.key, "rock.permeability");
    assert_eq!(
        e.to_string(),
        "`rock.permeability`: must be positive and finite, got -0.000000000000001"
    );
    assert_eq!(
        with(|c| c.fluid.viscosity = f64::NAN).key,
        "fluid.viscosity"
    );
    assert_eq!(
        with(|c| c.rock.specific_storage = -1.0).key,
        "rock.specific_storage"
    );
    assert_eq!(with(|c| c.time.max_step = Some(0.0)).key, "time.max_step");
    assert_eq!(
        with(|c| {
            if let MeshConfig::Rectangle { x, .. } = &mut c.mesh {
                *x = [1.0, 0.0];
            }
        })
        .key,
        "mesh.x"
    );
    assert_eq!(
        with(|c| {
            if let MeshConfig::Rectangle { ny, .. } = &mut c.mesh {
                *ny = 0;
            }
        })
        .key,
        "mesh.ny"
    );
    let e = with(|c| c.boundary[0].tag = "side".into());
    assert_eq!(e.key, "boundary[0].tag");
    assert!(e.reason.contains("left, right, bottom, top"));
    let e = with(|c| {
        let b = c.boundary[0].clone();
        c.boundary.push(BoundaryConfig {
            kind: BcKind::TotalFlux,
            ..b
        })
    });
    assert_eq!(e.key, "boundary[1].tag");
    let e = with(|c| {
        c.boundary.clear();
        c.rock.specific_storage = 0.0;
    });
    assert_eq!(e.key, "boundary");
    let e = with(|c| {
        c.qoi[1] = QoiConfig::BoundaryFlux {
            name: "flux_top".into(),
            tag: "top".into(),
        }
    });
    assert_eq!(e.key, "qoi[1].name");
    let e = with(|c| {
        c.qoi[1] = QoiConfig::PointPressure {
            name: "p".into(),
            point: vec![0.0],
        }
    });
    assert_eq!(e.key, "qoi[1].point");
    let e = with(|c| {
        c.qoi[0] = QoiConfig::BoundaryFlux {
            name: "mean_permeability".into(),
            tag: "top".into(),
        }
    });
    assert_eq!(e.key, "qoi[0].name");
}
