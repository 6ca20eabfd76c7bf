//! What a pressure vessel's burst needs, against exact or closed-form expectations: a
//! lattice cut to a cylinder (`r` of a region), a pressure load taken from the mean pore
//! pressure of a particle set (`pore_pressure_of`) on a flat face and on a curved one
//! (`normal = "surface_layer"`), the fragments of one block, and an ADR model that turns
//! to dynamics below a window length (`integrator.dynamic_below`).

use super::*;
use crate::test_support::model;

/// Σ_i V_i b_i of load term `k`, `dim` values, N.
fn term_force(m: &SolidModel, k: usize) -> Vec<f64> {
    m.loads().term_force(k, m.state().load_time, m.volumes())
}

/// A can of `n_r` spacings outer radius and `h` spacings height on a lattice centred on
/// the z axis: the wall `r ≥ r_in` spacings, no base or lid; `extra` appended.
fn can(n_r: usize, r_in: usize, h: usize, extra: &str) -> SolidConfig {
    let (r, r_i, z) = (n_r as f64 * A, r_in as f64 * A, h as f64 * A);
    parse(&format!(
        r#"[lattice]
x = [{m:e}, {r:e}]
y = [{m:e}, {r:e}]
z = [0.0, {z:e}]
spacing = {A:e}
[[lattice.remove]]
x = [{m:e}, {r:e}]
y = [{m:e}, {r:e}]
r = [{r:e}, 1.0]
[material]
density = 2700.0
bulk_modulus = {K3:e}
shear_modulus = {MU3:e}
critical_stretch = inf
[[block]]
name = "inside"
region = {{ x = [{m:e}, {r:e}], y = [{m:e}, {r:e}], r = [0.0, {r_i:e}] }}
material = {{ density = 1800.0, bulk_modulus = 4.0e9, shear_modulus = 2.0e9, critical_stretch = inf }}
[model]
horizon = {DELTA:e}
influence = "one"
correction = "none"
interface = "none"
{extra}
"#,
        m = -r
    ))
}

#[test]
fn a_lattice_cut_by_r_is_a_cylinder_of_the_right_volume() {
    let m = model(&can(10, 6, 4, "")).expect("can");
    let total: f64 = m.volumes().iter().sum();
    let exact = std::f64::consts::PI * (10.0 * A).powi(2) * 4.0 * A;
    // A staircase disc of radius 10 spacings: its cell count is within a few % of π R².
    assert!((total / exact - 1.0).abs() < 0.03, "{total} vs {exact}");
    let inside = m.block_ids().iter().filter(|&&b| b == 1).count() as f64;
    let exact_in = std::f64::consts::PI * 36.0 * 4.0;
    assert!(
        (inside / exact_in - 1.0).abs() < 0.05,
        "{inside} vs {exact_in}"
    );
    // 2D refuses `r`.
    let e = SolidConfig::from_toml_str(
        "[lattice]\nx = [0.0, 0.004]\ny = [0.0, 0.004]\nspacing = 1.0e-3\n\
         [[lattice.remove]]\nx = [0.0, 0.004]\ny = [0.0, 0.004]\nr = [0.003, 1.0]\n\
         [material]\ndensity = 1.0\nbulk_modulus = 1.0e9\nshear_modulus = 1.0e9\n\
         critical_stretch = 0.01\n[model]\nhorizon = 3.015e-3\ninfluence = \"one\"\nplane = \"strain\"\n",
    )
    .expect("parses")
    .validate()
    .expect_err("r in 2D");
    assert!(e.to_string().contains("`r`"), "{e}");
}

/// The can with a pressure on the wall's inner layer and on a flat face (the top layer
/// of the inside), both the mean pore pressure of the inside's particles.
fn loaded_can() -> SolidModel {
    let inside = "pore_pressure_of = { x = [-0.01, 0.01], y = [-0.01, 0.01], r = [0.0, 0.006] }";
    let extra = format!(
        "[[boundary]]\nname = \"wall\"\nregion = {{ x = [-0.01, 0.01], y = [-0.01, 0.01], r = [0.006, 0.007] }}\n\
         kind = \"pressure\"\nnormal = \"surface_layer\"\n{inside}\n\
         [[boundary]]\nname = \"top\"\nregion = {{ x = [-0.01, 0.01], y = [-0.01, 0.01], z = [0.007, 0.008], r = [0.0, 0.006] }}\n\
         kind = \"pressure\"\n{inside}\n"
    );
    model(&can(10, 6, 8, &extra)).expect("loaded can")
}

#[test]
fn a_pressure_from_the_pore_pressure_of_a_set_follows_its_mean() {
    let mut m = loaded_can();
    // No pore pressure yet: no load.
    assert!(term_force(&m, 1).iter().all(|f| *f == 0.0));
    // A pore pressure that varies over the inside: the load is its volume mean.
    let n = m.num_particles();
    let x = m.positions().to_vec();
    let p: Vec<f64> = (0..n).map(|i| 1.0e6 * (1.0 + x[3 * i + 2] / A)).collect();
    let inside: Vec<usize> = (0..n).filter(|&i| m.block_ids()[i] == 1).collect();
    let mean = inside.iter().map(|&i| p[i]).sum::<f64>() / inside.len() as f64;
    m.set_pore_pressure(&p).expect("pressure");
    m.advance(0.0, 1.0e-9).expect("a step applies the loads");
    // The top face (one lattice layer, normal +z): the inside's mean over the face's area.
    let top = term_force(&m, 1);
    let face: f64 = (0..n)
        .filter(|&i| m.block_ids()[i] == 1 && x[3 * i + 2] > 7.0 * A)
        .map(|_| A * A)
        .sum();
    assert!(
        (top[2] / (-mean * face) - 1.0).abs() < 1e-12,
        "{top:?} vs {mean} × {face}"
    );
    assert!(top[0].abs() < 1e-9 * top[2].abs() && top[1].abs() < 1e-9 * top[2].abs());
    // A restored snapshot carries the same load (the mean comes back with the state).
    let snap = m.snapshot();
    let mut fresh = loaded_can();
    fresh.restore(&snap).expect("restore");
    assert_eq!(term_force(&fresh, 1), top);
}

#[test]
fn a_surface_layer_pressure_on_a_curved_wall_pushes_each_half_with_p_times_its_projection() {
    let mut m = loaded_can();
    let n = m.num_particles();
    let p = 2.0e6;
    m.set_pore_pressure(&vec![p; n]).expect("pressure");
    m.advance(0.0, 1.0e-9).expect("step");
    // Net force of the wall's load: zero by symmetry.
    let f = term_force(&m, 0);
    assert!(f.iter().all(|c| c.abs() < 1e-9 * p * A * A), "{f:?}");
    // The x > 0 half: p × its projected area 2 R_in H, within the staircase's excess
    // (a layer one spacing thick counts its cells, about (1 + a/2R) of the face).
    let x = m.positions().to_vec();
    let l = m.loads();
    let term = &l.terms[0];
    let half: f64 = term
        .particles
        .iter()
        .zip(term.unit.chunks_exact(3))
        .filter(|(&i, _)| x[3 * i as usize] > 0.0)
        .map(|(&i, u)| m.volumes()[i as usize] * p * u[0])
        .sum();
    let exact = p * 2.0 * 6.0 * A * 8.0 * A;
    assert!((half / exact - 1.0).abs() < 0.12, "half {half} vs {exact}");
    // Away from the wall's free ends (more than a horizon), the load is radial.
    for (&i, u) in term.particles.iter().zip(term.unit.chunks_exact(3)) {
        let z = x[3 * i as usize + 2];
        if z > 3.0 * A && z < 5.0 * A {
            assert!(u[2].abs() < 1e-9 * u[0].hypot(u[1]), "{u:?} at z = {z}");
        }
    }
}

#[test]
fn fragments_of_a_block_leave_the_other_blocks_out() {
    let cfg = can(
        6,
        3,
        4,
        "[[qoi]]\nname = \"wall\"\nkind = \"fragments\"\nblock = \"default\"\n",
    );
    let m = model(&cfg).expect("can");
    let all = m.fragments();
    let wall = m.fragments_of_block(Some("default"));
    // With `interface = "none"` the inside and the wall are two bodies; the wall's own
    // fragments are the wall alone.
    assert_eq!(crate::fragments::significant(&all, 2).len(), 2);
    assert_eq!(wall.len(), 1);
    let wall_mass: f64 = m
        .masses()
        .iter()
        .zip(m.block_ids())
        .filter(|(_, &b)| b == 0)
        .map(|(m, _)| m)
        .sum();
    assert!((wall[0].mass - wall_mass).abs() <= 1e-12 * wall_mass);
    let q = m.qois();
    let get = |k: &str| {
        q.iter()
            .find(|v| v.name == k)
            .map(|v| (v.value, v.unit.clone()))
    };
    assert_eq!(get("wall_fragment_count"), Some((1.0, "-".into())));
    assert_eq!(
        get("wall_median_fragment_mass").map(|v| v.0),
        Some(wall[0].mass)
    );
    assert_eq!(
        get("wall_projectile_kinetic_energy"),
        Some((0.0, "J".into()))
    );
    let e = can(
        6,
        3,
        4,
        "[[qoi]]\nkind = \"fragments\"\nmin_particles = 1\n",
    )
    .validate()
    .expect_err("min_particles 1");
    assert!(e.to_string().contains("qoi[0].min_particles"), "{e}");
    // With a threshold above the wall's size, nothing counts.
    let m = model(&can(6, 3, 4, "[[qoi]]\nname = \"w\"\nkind = \"fragments\"\nblock = \"default\"\nmin_particles = 100000\n")).expect("can");
    let q = m.qois();
    assert_eq!(
        q.iter()
            .find(|v| v.name == "w_fragment_count")
            .map(|v| v.value),
        Some(0.0)
    );
    let e = can(6, 3, 4, "[[qoi]]\nkind = \"fragments\"\nblock = \"lid\"\n")
        .validate()
        .expect_err("unknown block");
    assert!(e.to_string().contains("qoi[0].block"), "{e}");
}

#[test]
fn an_adr_model_turns_to_dynamics_below_its_window_threshold_and_stays_there() {
    // The cube pulled at one end: ADR for a long window, Verlet for one shorter than
    // `dynamic_below` and for every window after it.
    let extra = "[integrator]\nkind = \"adr\"\ntolerance = 1.0e-6\ndynamic_below = 1.0e-5\n\
         [[boundary]]\nname = \"left\"\nregion = { x = [0.0, 0.001], y = [0.0, 0.006] }\nkind = \"fixed\"\n\
         [[boundary]]\nname = \"right\"\nregion = { x = [0.005, 0.006], y = [0.0, 0.006] }\n\
         kind = \"traction\"\ncomponent = \"x\"\nvalue = 1.0e6\n";
    let mut m = model(&cube(6, "one", extra)).expect("cube");
    let dynamic = |m: &SolidModel| {
        m.qois()
            .iter()
            .find(|q| q.name == "dynamic")
            .map(|q| q.value)
    };
    assert_eq!(dynamic(&m), Some(0.0));
    let s = m.advance(0.0, 1.0).expect("adr");
    assert!(s.iterations > 0 && s.substeps == 1, "{s:?}");
    assert!(!m.state().dynamic);
    let snap = m.snapshot();
    // Relaxed: the load is carried, the ADR's fictitious velocities are dropped.
    let s = m.advance(1.0, 1.0 + 5.0e-6).expect("verlet");
    assert!(s.iterations == 0 && s.substeps > 1, "{s:?}");
    assert!(m.state().dynamic);
    assert_eq!(dynamic(&m), Some(1.0));
    // Latched: a long window now is Verlet too (many sub-steps).
    let dt = 2.0e-5;
    let s = m
        .advance(1.0 + 5.0e-6, 1.0 + 5.0e-6 + dt)
        .expect("verlet again");
    assert!(s.iterations == 0 && s.substeps > 1, "{s:?}");
    // The flag is state: restoring the snapshot before the switch brings ADR back.
    m.restore(&snap).expect("restore");
    assert!(!m.state().dynamic);
    // (one ADR load step: the state is relaxed under this load already)
    let s = m.advance(1.0, 2.0).expect("adr again");
    assert_eq!(s.substeps, 1, "{s:?}");
    assert!(!m.state().dynamic);
    // Only an ADR integrator takes the key.
    let e = cube(4, "one", "[integrator]\ndynamic_below = 1.0e-5\n")
        .validate()
        .expect_err("verlet with dynamic_below");
    assert!(e.to_string().contains("integrator.dynamic_below"), "{e}");
}
