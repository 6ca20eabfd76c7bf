//! `integrator.kind = "newton"` against ADR on the same load steps, and
//! `integrator.lagged_breaking`.

use super::*;
use crate::test_support::model;

/// Plane-stress bar 30a × 5a: the left grip (x < 2a) on an x roller, the right grip
/// (x > 28a) displaced by u_x = t (m), y free; `correction` the model's, `integrator`
/// the table's body.
fn gripped_bar(correction: &str, integrator: &str, sc: f64) -> SolidModel {
    let extra = format!(
        "correction = \"{correction}\"\n[integrator]\n{integrator}\n\
         [[boundary]]\nname = \"left\"\nregion = {{ x = [0.0, 2.0e-3], y = [0.0, 5.0e-3] }}\nkind = \"roller\"\ncomponent = \"x\"\n\
         [[boundary]]\nname = \"right\"\nregion = {{ x = [28.0e-3, 30.0e-3], y = [0.0, 5.0e-3] }}\nkind = \"displacement\"\ncomponent = \"x\"\nrate = 1.0\n"
    );
    let mut cfg = plate(30, 5, "stress", &extra);
    cfg.material.critical_stretch = Some(sc);
    model(&cfg).expect("model")
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn newton_finds_the_equilibrium_adr_finds_in_a_few_updates() {
    // The elastic bar at ε = 0.6 s_c (no bond breaks), plain and position-aware LPS: the
    // two solvers' displacements agree to the ADR tolerance's size, and Newton needs a
    // handful of updates (one factorisation) where ADR needs hundreds of iterations.
    // y is held by nothing (a rigid-body mode, which the Newton factor regularises).
    let sc = 1.0e-4;
    let u_grip = 0.6 * sc * 27.0 * A;
    for correction in ["none", "position_aware"] {
        let with = |kind: &str| {
            let mut m = gripped_bar(
                correction,
                &format!("kind = \"{kind}\"\ntolerance = 1.0e-10\nmax_iterations = 400000"),
                sc,
            );
            let s = m.advance(0.0, u_grip).expect("converges");
            (m, s)
        };
        let (adr, s_adr) = with("adr");
        let (newton, s_newton) = with("newton");
        let scale = adr
            .displacement()
            .iter()
            .fold(0.0f64, |a, x| a.max(x.abs()));
        // u_x: y has a rigid-body mode, in which the two may differ.
        let x = |m: &SolidModel| {
            m.displacement()
                .iter()
                .step_by(2)
                .copied()
                .collect::<Vec<_>>()
        };
        let diff = max_abs_diff(&x(&adr), &x(&newton));
        eprintln!(
            "{correction}: ADR {} iterations, Newton {}, max |Δu| {diff:.3e} of {scale:.3e}",
            s_adr.iterations, s_newton.iterations
        );
        assert!(diff < 1e-6 * scale, "{correction}: {diff} vs {scale}");
        assert!(s_newton.iterations <= 5, "{s_newton:?}");
        assert!(s_adr.iterations > 20 * s_newton.iterations);
        assert_eq!(newton.broken_bonds(), 0);
    }
}

#[test]
fn lagged_breaking_breaks_one_window_late_and_then_the_load_step_relaxes_once() {
    // ε = 1.5 s_c in one window: with breaking rounds the bonds break within it; lagged,
    // none breaks in it (the state it started from was unstrained) and the window ends
    // with intact bonds beyond s_c; the next window (the same grip position) breaks them
    // at its start and relaxes, and the bar is then as soft as with breaking rounds.
    let sc = 1.0e-4;
    let u_grip = 1.5 * sc * 27.0 * A;
    let mut rounds = gripped_bar("none", "kind = \"newton\"\ntolerance = 1.0e-9", sc);
    let st = rounds.advance(0.0, u_grip).expect("rounds");
    assert!(st.newly_broken > 0);
    let mut lagged = gripped_bar(
        "none",
        "kind = \"newton\"\ntolerance = 1.0e-9\nlagged_breaking = true",
        sc,
    );
    let st1 = lagged.advance(0.0, u_grip).expect("lagged, first window");
    assert_eq!(
        st1.newly_broken, 0,
        "nothing breaks in the window that overloads"
    );
    let e_intact = lagged.strain_energy();
    let st2 = lagged
        .advance(u_grip, u_grip)
        .expect("empty window: nothing");
    assert_eq!(st2.newly_broken, 0);
    let st3 = lagged
        .advance(u_grip, u_grip * (1.0 + 1e-12))
        .expect("lagged, second window");
    assert!(
        st3.newly_broken > 0,
        "the overloaded bonds break at the start"
    );
    // The first window reports as pending exactly the bonds the next one breaks.
    assert_eq!(st1.pending_breaks, st3.newly_broken, "pending, then broken");
    assert_eq!(st.pending_breaks, 0, "breaking rounds leave none pending");
    // Window 1 ends with the whole overloaded (intact) bar's energy; the breaks release
    // most of it, to about what the rounds' bar keeps.
    let _ = st1;
    let e_rounds = rounds.strain_energy();
    let e_lagged = lagged.strain_energy();
    eprintln!(
        "rounds: {} broken, W = {e_rounds:.4e}; lagged: {} broken, W = {e_lagged:.4e} \
         (overloaded, intact: W = {e_intact:.4e})",
        rounds.broken_bonds(),
        lagged.broken_bonds()
    );
    assert!(e_lagged < 0.5 * e_intact, "{e_lagged} vs {e_intact}");
    assert!(
        (0.5..2.0).contains(&(e_lagged / e_rounds)),
        "{e_lagged} vs {e_rounds}"
    );
}

/// LEFM's onset stress σ_c = K_IC / (√(πa) F), F = √(sec(πa/2W)), of the centre notch
/// (half-length a = 10 mm) of the 80 mm plane-strain plate of [`notched_plate`], with
/// K_IC = √(G_c E′) of its material.
fn griffith_onset() -> f64 {
    let (k, g) = (K2, MU2);
    let e = 9.0 * k * g / (3.0 * k + g);
    let nu = (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g));
    let kic = (50.0 * e / (1.0 - nu * nu)).sqrt();
    let f = (1.0 / (std::f64::consts::PI * 0.01 / 0.08).cos()).sqrt();
    kic / (std::f64::consts::PI * 0.01).sqrt() / f
}

/// An 80 mm square plane-strain plate with a centre notch from x = 30 to 50 mm at
/// y = 40 mm, G_c = 50 J/m², Newton load steps, x held on the centre line and y on the
/// left edge's middle; `extra` appended (model keys first).
fn notched_plate(extra: &str) -> SolidModel {
    let text = format!(
        "{extra}[integrator]\nkind = \"newton\"\ntolerance = 1.0e-9\n\
         [[notch]]\nfrom = [0.03, 0.04]\nto = [0.05, 0.04]\n\
         [[boundary]]\nname = \"hold_x\"\nregion = {{ x = [0.0395, 0.0405], y = [0.0, 0.08] }}\nkind = \"roller\"\ncomponent = \"x\"\n\
         [[boundary]]\nname = \"hold_y\"\nregion = {{ x = [0.0, 0.001], y = [0.0395, 0.0405] }}\nkind = \"roller\"\ncomponent = \"y\"\n"
    );
    let mut cfg = plate(80, 80, "strain", &text);
    cfg.material.critical_stretch = None;
    cfg.material.fracture_energy = Some(50.0);
    model(&cfg).expect("model")
}

#[test]
fn a_griffith_notch_grows_at_the_lefm_stress() {
    // The notched plate pulled by a remote traction σ on its top and bottom faces: at
    // 0.9 σ_c nothing beyond the notch breaks; at 1.1 σ_c the crack runs (under load
    // control through the plate, which then has no equilibrium: the step fails, and the
    // bonds its rounds broke are kept). Measured: the first bonds break between 0.9 and
    // 1.0 σ_c, for plain and for position-aware LPS.
    let sigma_c = griffith_onset();
    let load = |s: f64| {
        format!(
            "[[boundary]]\nname = \"top\"\nregion = {{ x = [0.0, 0.08], y = [0.079, 0.08] }}\nkind = \"traction\"\ncomponent = \"y\"\nvalue = {:e}\n\
             [[boundary]]\nname = \"bottom\"\nregion = {{ x = [0.0, 0.08], y = [0.0, 0.001] }}\nkind = \"traction\"\ncomponent = \"y\"\nvalue = {:e}\n",
            s * sigma_c,
            -s * sigma_c
        )
    };
    for (s, grows) in [(0.9, false), (1.1, true)] {
        let mut m = notched_plate(&format!("correction = \"none\"\n{}", load(s)));
        let notch = m.broken_bonds();
        let st = m.advance(0.0, 1.0);
        let beyond = m.broken_bonds() - notch;
        eprintln!("σ = {s} σ_c: {st:?}, {beyond} bonds broken beyond the notch");
        assert_eq!(beyond > 0, grows, "σ = {s} σ_c: {beyond}");
    }
}

/// Puts the pore pressure `p` on the two face rows of [`notched_plate`]'s notch (nothing
/// else), runs one load step, and returns the bonds it broke beyond the notch with the
/// step's result.
fn water_on_the_notch_faces(
    m: &mut SolidModel,
    p: f64,
) -> (u64, Result<crate::SolidStepStats, crate::SolidError>) {
    let pos = m.positions().to_vec();
    let pressure: Vec<f64> = (0..m.num_particles())
        .map(|i| {
            let (x, y) = (pos[2 * i], pos[2 * i + 1]);
            if (x - 0.04).abs() < 0.01 && (y - 0.04).abs() < A {
                p
            } else {
                0.0
            }
        })
        .collect();
    m.set_pore_pressure(&pressure).unwrap();
    let notch = m.broken_bonds();
    let step = m.advance(0.0, 1.0);
    (m.broken_bonds() - notch, step)
}

#[test]
fn water_on_the_faces_of_a_notch_opens_it_at_the_lefm_pressure_within_a_fifth() {
    // The notch's two face rows carry a pore pressure p, nothing else does (the water in
    // a crack of a tight rock), with `fluid_in_cracks`: LEFM's onset is p_c = σ_c. At
    // p = σ_c nothing breaks; by 1.3 σ_c the tips break. Measured: between 1.1 and
    // 1.2 σ_c (with the endpoints' own pressures on the broken bonds instead of the
    // crack's, 2 to 2.5 σ_c).
    let sigma_c = griffith_onset();
    for (s, grows) in [(1.0, false), (1.3, true)] {
        let mut m = notched_plate("correction = \"none\"\nfluid_in_cracks = true\n");
        let (beyond, step) = water_on_the_notch_faces(&mut m, s * sigma_c);
        step.expect("converges");
        eprintln!("p = {s} σ_c: {beyond} bonds broken beyond the notch");
        assert_eq!(beyond > 0, grows, "p = {s} σ_c: {beyond}");
    }
}

#[test]
fn a_crack_path_lets_only_the_bonds_across_it_break() {
    // The gripped bar at ε = 1.5 s_c breaks across its whole section (every axial bond is
    // over-stretched); with a crack path across it at x = 15 mm only the bonds crossing
    // that line break, and the bar still comes apart there.
    let sc = 1.0e-4;
    let u_grip = 1.5 * sc * 27.0 * A;
    let x_path = 15.0e-3;
    let mut free = gripped_bar("none", "kind = \"newton\"\ntolerance = 1.0e-9", sc);
    free.advance(0.0, u_grip).expect("free");
    let mut cfg_text = String::from("kind = \"newton\"\ntolerance = 1.0e-9\n");
    cfg_text.push_str(&format!(
        "[[crack_path]]\nfrom = [{x_path:e}, -1.0e-3]\nto = [{x_path:e}, 6.0e-3]\n"
    ));
    let mut path = gripped_bar("none", &cfg_text, sc);
    let st = path.advance(0.0, u_grip).expect("path");
    let crosses = |m: &SolidModel, i: usize, j: usize| {
        let (xi, xj) = (m.positions()[2 * i], m.positions()[2 * j]);
        (xi - x_path) * (xj - x_path) < 0.0
    };
    let (mut broken, mut off_path_free) = (0, 0);
    for i in 0..path.num_particles() {
        path.bonds().for_each(i, |b| {
            if !b.intact {
                broken += 1;
                assert!(
                    crosses(&path, i, b.j),
                    "bond {i}-{} broke off the path",
                    b.j
                );
            }
        });
        free.bonds().for_each(i, |b| {
            if !b.intact && !crosses(&free, i, b.j) {
                off_path_free += 1;
            }
        });
    }
    assert!(broken > 0 && st.newly_broken > 0);
    assert!(
        off_path_free > 0,
        "without the path, bonds elsewhere break too"
    );
    // Cut through: the right grip's reaction is gone (the bar holds no strain energy).
    assert!(
        path.strain_energy() < 1e-3 * free.strain_energy().max(1e-30)
            || path.strain_energy() < 1e-12
    );
}

#[test]
fn a_compression_across_a_pressurised_notch_raises_the_peridynamic_onset() {
    // LEFM: the notch of the water test grows at a net pressure p − S_y = σ_c whatever the
    // remote compression S_y across it. The critical-stretch tip, a horizon wide, also
    // sees the uniform compression the water and S_y set there, so its onset rises with
    // S_y: measured (bisection) 1.17-1.18 σ_c at S_y = 0 and 1.49-1.51 σ_c at
    // S_y = 8 MPa (a compression along the notch instead lowers it: 1.10 σ_c at
    // S_x = 12 MPa). Here: at p − S_y = 1.3 σ_c the notch grows without S_y and holds
    // under S_y = 8 MPa. This is the toughening that keeps the confined hydraulic
    // fracture short of KGD's length (docs/scenarios.md).
    let sigma_c = griffith_onset();
    for (sy, grows) in [(0.0, true), (8.0e6, false)] {
        let extra = format!(
            "correction = \"none\"\nfluid_in_cracks = true\n\
             [[boundary]]\nname = \"b\"\nregion = {{ x = [0.0, 0.08], y = [0.0, 0.001] }}\nkind = \"traction\"\ncomponent = \"y\"\nvalue = {sy:e}\n\
             [[boundary]]\nname = \"t\"\nregion = {{ x = [0.0, 0.08], y = [0.079, 0.08] }}\nkind = \"traction\"\ncomponent = \"y\"\nvalue = {:e}\n",
            -sy
        );
        let mut m = notched_plate(&extra);
        let (beyond, _) = water_on_the_notch_faces(&mut m, sy + 1.3 * sigma_c);
        eprintln!("S_y = {sy:e}: {beyond} bonds broken beyond the notch");
        assert_eq!(beyond > 0, grows, "S_y = {sy:e}: {beyond}");
    }
}

#[test]
fn a_load_step_that_does_not_converge_names_the_particle_it_is_stuck_at() {
    // ADR stopped after 3 iterations of the gripped bar's first load step: the error
    // names the most out-of-balance particle, which is next to the moved grip (the
    // displacement has not reached the rest of the bar), with its position and force.
    let sc = 1.0e-4;
    let mut m = gripped_bar("none", "kind = \"adr\"\nmax_iterations = 3", sc);
    let e = m
        .advance(0.0, 0.5 * sc * 27.0 * A)
        .expect_err("3 iterations");
    let crate::SolidError::NotConverged {
        particle,
        position,
        worst_force,
        ..
    } = e
    else {
        panic!("{e}");
    };
    assert_eq!(
        &position[..2],
        &m.positions()[2 * particle..2 * particle + 2]
    );
    assert_eq!(position[2], 0.0);
    assert!(
        worst_force.is_finite() && worst_force > 0.0,
        "{worst_force}"
    );
    assert!(
        (24.0 * A..28.0 * A).contains(&position[0]),
        "stuck at x = {} m, not next to the right grip",
        position[0]
    );
    assert!(
        e.to_string()
            .contains(&format!("on particle {particle} at (")),
        "{e}"
    );
}
