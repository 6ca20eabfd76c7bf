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
