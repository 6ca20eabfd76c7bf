//! Construction-time config checks of [`crate::SolidModel::new`] that
//! [`crate::SolidConfig::validate`] cannot make (they need the particles): a block whose
//! box selects no particle, a horizon longer than the body. (A boundary box selecting no
//! particle, `boundary[i].region`, is `tests::empty_boundary_region_is_an_error`.)

use crate::config::SolidConfig;
use crate::SolidError;

const MATERIAL: &str = "density = 2500.0\nbulk_modulus = 1.0e10\nshear_modulus = 6.0e9\n\
                        critical_stretch = inf\n";

fn parse(s: &str) -> SolidConfig {
    SolidConfig::from_toml_str(s).unwrap_or_else(|e| panic!("config: {e}\n{s}"))
}

/// Plate 6 mm × 5 mm, lattice spacing 1 mm (particles at 0.5 … 5.5 mm along x, so the
/// body's largest extent is 5 mm + one spacing = 6 mm), plane strain; `extra` follows
/// `[model]`.
fn plate(horizon: f64, extra: &str) -> SolidConfig {
    parse(&format!(
        "[lattice]\nx = [0.0, 6.0e-3]\ny = [0.0, 5.0e-3]\nspacing = 1.0e-3\n\
         [material]\n{MATERIAL}\
         [model]\nplane = \"strain\"\nhorizon = {horizon:e}\ninfluence = \"one\"\n{extra}"
    ))
}

/// The key of the [`SolidError::Config`] that building `cfg` gives.
fn refused_key(cfg: &SolidConfig) -> String {
    match crate::test_support::model(cfg) {
        Err(SolidError::Config(e)) => e.key,
        Err(e) => panic!("expected a config error, got {e:?}"),
        Ok(_) => panic!("expected a config error, the model built"),
    }
}

#[test]
fn block_region_selecting_no_particle_is_refused() {
    // Block 0 (`left`) selects the left half; block 1 (`far`) is a well-formed box beside
    // the plate: `validate` accepts it, construction refuses it by its own index.
    let block = |name: &str, x: [f64; 2]| {
        format!(
            "[[block]]\nname = \"{name}\"\nregion = {{ x = [{:e}, {:e}], y = [0.0, 5.0e-3] }}\n\
             [block.material]\n{MATERIAL}",
            x[0], x[1]
        )
    };
    let left = block("left", [0.0, 3.0e-3]);
    let far = block("far", [10.0e-3, 20.0e-3]);
    let good = plate(3.015e-3, &left);
    let m = crate::test_support::model(&good).expect("a block that selects particles");
    assert_eq!(m.block_names(), ["default".to_string(), "left".to_string()]);
    assert_eq!(m.block_ids().iter().filter(|&&b| b == 1).count(), 15);

    let cfg = plate(3.015e-3, &format!("{left}{far}"));
    cfg.validate()
        .expect("validate does not look at the particles");
    assert_eq!(refused_key(&cfg), "block[1].region");
    // The same empty block first is block[0].
    let cfg = plate(3.015e-3, &format!("{far}{left}"));
    assert_eq!(refused_key(&cfg), "block[0].region");
}

#[test]
fn horizon_longer_than_the_body_is_refused() {
    // Lattice: largest extent 6 mm. 5.9 mm builds (every family is nearly the whole
    // body), 6.1 mm is refused; both pass `validate` (horizon ≥ one spacing).
    let fits = plate(5.9e-3, "");
    fits.validate().expect("valid");
    crate::test_support::model(&fits).expect("a horizon inside the body");
    let cfg = plate(6.1e-3, "");
    cfg.validate()
        .expect("validate does not look at the particles");
    assert_eq!(refused_key(&cfg), "model.horizon");

    // Mesh (spacing from the cell volumes, 1 mm): quad4 rectangle 12 mm × 5 mm, centroids
    // 0.5 … 11.5 mm, largest extent 12 mm.
    let mesh = |horizon: f64| {
        parse(&format!(
            "[mesh]\ngenerator = \"rectangle\"\ncell = \"quad4\"\nx = [0.0, 12.0e-3]\n\
             y = [0.0, 5.0e-3]\nnx = 12\nny = 5\n\
             [material]\n{MATERIAL}\
             [model]\nplane = \"stress\"\nhorizon = {horizon:e}\ninfluence = \"one\"\n"
        ))
    };
    crate::test_support::model(&mesh(11.5e-3)).expect("a horizon inside the body");
    assert_eq!(refused_key(&mesh(12.5e-3)), "model.horizon");
}

#[test]
fn a_gmsh_body_force_is_checked_against_the_loaded_mesh() {
    // With a Gmsh file the config check cannot know the dimension: it takes 2 or 3
    // values and refuses others; the model, given the loaded mesh, refuses a vector of
    // the other dimension naming the key (it used to refuse every 3D vector, and a 2D
    // vector on a 3D mesh was padded with zeros).
    let gmsh = |vector: &str| {
        parse(&format!(
            "[mesh]\ngenerator = \"gmsh\"\nfile = \"plate.msh\"\n[material]\n{MATERIAL}\
             [model]\nhorizon = 3.015e-3\ninfluence = \"one\"\n\
             [[boundary]]\nname = \"g\"\nkind = \"body_force\"\nvector = {vector}\n\
             region = {{ x = [-1.0, 1.0], y = [-1.0, 1.0], z = [-1.0, 1.0] }}\n"
        ))
    };
    for v in ["[0.0, -9.8e3]", "[0.0, 0.0, -9.8e3]"] {
        gmsh(v).validate().expect("2 or 3 values");
    }
    let e = gmsh("[0.0, 0.0, 0.0, 1.0]").validate().unwrap_err();
    assert_eq!(e.key, "boundary[0].vector");
    assert!(e.reason.contains("2 or 3"), "{}", e.reason);

    // A 3D box of tet4 cells stands for the loaded file.
    let tets = parse(&format!(
        "[mesh]\ngenerator = \"box\"\ncell = \"tet4\"\nx = [0.0, 4.0e-3]\ny = [0.0, 3.0e-3]\n\
         z = [0.0, 5.0e-3]\nnx = 4\nny = 3\nnz = 5\n[material]\n{MATERIAL}\
         [model]\nhorizon = 3.015e-3\ninfluence = \"one\"\n"
    ));
    let mesh = || tets.mesh.as_ref().unwrap().generate().expect("box mesh");
    let m = crate::SolidModel::new(&gmsh("[0.0, 0.0, -9.8e3]"), Some(mesh())).expect("3D");
    assert_eq!(m.dim(), 3);
    match crate::SolidModel::new(&gmsh("[0.0, -9.8e3]"), Some(mesh())) {
        Err(SolidError::Config(e)) => {
            assert_eq!(e.key, "boundary[0].vector");
            assert!(e.reason.contains("needs 3 values"), "{}", e.reason);
        }
        Err(e) => panic!("expected a config error, got {e:?}"),
        Ok(_) => panic!("a 2-vector on a 3D mesh built"),
    }
}

#[test]
fn a_gmsh_region_with_z_is_checked_against_the_loaded_mesh() {
    // `z` passes the config check of a Gmsh config (3D or 2D unknown) and is refused by
    // a 2D model, naming the key.
    let cfg = parse(&format!(
        "[mesh]\ngenerator = \"gmsh\"\nfile = \"plate.msh\"\n[material]\n{MATERIAL}\
         [model]\nplane = \"strain\"\nhorizon = 3.015e-3\ninfluence = \"one\"\n\
         [[boundary]]\nname = \"g\"\nkind = \"fixed\"\n\
         region = {{ x = [-1.0, 1.0], y = [-1.0, 1.0], z = [-1.0, 1.0] }}\n"
    ));
    cfg.validate().expect("z may be 3D");
    let quads = parse(&format!(
        "[mesh]\ngenerator = \"rectangle\"\ncell = \"quad4\"\nx = [0.0, 12.0e-3]\n\
         y = [0.0, 5.0e-3]\nnx = 12\nny = 5\n[material]\n{MATERIAL}\
         [model]\nplane = \"strain\"\nhorizon = 3.015e-3\ninfluence = \"one\"\n"
    ));
    let mesh = quads.mesh.as_ref().unwrap().generate().expect("rectangle");
    match crate::SolidModel::new(&cfg, Some(mesh)) {
        Err(SolidError::Config(e)) => assert_eq!(e.key, "boundary[0].region"),
        Err(e) => panic!("expected a config error, got {e:?}"),
        Ok(_) => panic!("z on a 2D mesh built"),
    }
}

#[test]
fn check_skips_the_correction_weights_but_refuses_what_the_run_refuses() {
    use crate::kernel::ForceModel;
    use crate::SolidModel;
    let cfg = plate(3.015e-3, "");
    let run = crate::test_support::model(&cfg).expect("model");
    let checked = SolidModel::check_with_force_model(&cfg, None, ForceModel::Lps).expect("check");
    assert!(run.correction().is_some() && checked.correction().is_none());
    assert_eq!(checked.positions(), run.positions());
    assert_eq!(checked.block_ids(), run.block_ids());
    // An explicit step is judged against the stable step the correction scales: check
    // then builds the correction too, and refuses what the run refuses.
    let dt = run.stable_time_step();
    for (factor, refused) in [(0.5, false), (20.0, true)] {
        let cfg = plate(
            3.015e-3,
            &format!("[integrator]\ntime_step = {:e}\n", factor * dt),
        );
        let checked = SolidModel::check_with_force_model(&cfg, None, ForceModel::Lps);
        let run = crate::test_support::model(&cfg);
        match (checked, run) {
            (Ok(c), Ok(_)) if !refused => assert!(c.correction().is_some()),
            (Err(SolidError::Config(a)), Err(SolidError::Config(b))) if refused => {
                assert_eq!(
                    (a.key.as_str(), &a.reason),
                    ("integrator.time_step", &b.reason)
                );
            }
            (c, r) => panic!("check {:?} and run {:?} disagree", c.err(), r.err()),
        }
    }
}
