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

#[test]
#[ignore = "a timing probe for development (`--ignored --nocapture`), not a check"]
fn newton_cost_on_a_large_plate() {
    // 100 × 200 particles (the hydraulic fracture's half core): the first load step
    // (pattern, colouring, symbolic analysis, Jacobian, factor) and a second one with new
    // bonds (Jacobian and factor again).
    let extra = "[integrator]\nkind = \"newton\"\ntolerance = 1.0e-9\n\
         [[boundary]]\nname = \"left\"\nregion = { x = [0.0, 1.0e-3], y = [0.0, 0.2] }\nkind = \"fixed\"\n\
         [[boundary]]\nname = \"pull\"\nregion = { x = [0.099, 0.1], y = [0.0, 0.2] }\nkind = \"traction\"\ncomponent = \"x\"\nvalue = 1.0e6\n";
    let cfg = plate(100, 200, "strain", extra);
    let mut m = model(&cfg).expect("model");
    for k in 0..2 {
        let t0 = std::time::Instant::now();
        let s = m.advance(k as f64, k as f64 + 1.0).expect("converges");
        eprintln!(
            "load step {k}: {:?} in {:.2} s",
            s,
            t0.elapsed().as_secs_f64()
        );
        let id = (0..m.num_particles() * 4)
            .find(|&id| m.bonds().intact(id))
            .unwrap();
        m.bonds.break_bond(id);
    }
}

#[test]
#[ignore = "a probe for development (`--ignored --nocapture`), not a check"]
fn griffith_crack_onset_probe() {
    // A centre notch of half-length a = 10 mm in an 80 mm square plate (plane strain),
    // pulled by a traction σ on its top and bottom faces: the remote stress at which the
    // tips first break bonds, against LEFM's σ_c = K_IC / (√(πa) F), F = √(sec(πa/2W)).
    let correction = std::env::var("PROBE_CORRECTION").unwrap_or("none".into());
    let extra = &format!("correction = \"{correction}\"\n[integrator]\nkind = \"newton\"\ntolerance = 1.0e-9\n\
         [[notch]]\nfrom = [0.03, 0.04]\nto = [0.05, 0.04]\n\
         [[boundary]]\nname = \"hold_x\"\nregion = {{ x = [0.0395, 0.0405], y = [0.0, 0.08] }}\nkind = \"roller\"\ncomponent = \"x\"\n\
         [[boundary]]\nname = \"top\"\nregion = {{ x = [0.0, 0.08], y = [0.079, 0.08] }}\nkind = \"traction\"\ncomponent = \"y\"\ntable = [[0.0, 0.0], [1.0e9, 1.0e9]]\n\
         [[boundary]]\nname = \"bottom\"\nregion = {{ x = [0.0, 0.08], y = [0.0, 0.001] }}\nkind = \"traction\"\ncomponent = \"y\"\ntable = [[0.0, 0.0], [1.0e9, -1.0e9]]\n");
    let mut cfg = plate(80, 80, "strain", extra);
    cfg.material.critical_stretch = None;
    cfg.material.fracture_energy = Some(50.0);
    let mut m = model(&cfg).expect("model");
    let (k, g) = (K2, MU2);
    let e = 9.0 * k * g / (3.0 * k + g);
    let nu = (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g));
    let ep = e / (1.0 - nu * nu);
    let kic = (50.0 * ep).sqrt();
    let f = (1.0 / (std::f64::consts::PI * 0.01 / 0.08).cos()).sqrt();
    let sigma_c = kic / (std::f64::consts::PI * 0.01).sqrt() / f;
    eprintln!("E' = {ep:.3e}, K_IC = {kic:.3e}, LEFM onset σ_c = {sigma_c:.3e} Pa");
    let notch = m.broken_bonds();
    let mut t = 0.0;
    for s in [0.5, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.4, 1.6, 1.8, 2.0, 2.5] {
        let t1 = s * sigma_c;
        let st = m.advance(t, t1);
        t = t1;
        eprintln!(
            "σ = {s:.2} σ_c: {:?}, broken beyond the notch {}",
            st.map(|s| s.iterations),
            m.broken_bonds() - notch
        );
        if m.broken_bonds() > notch + 200 {
            break;
        }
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
#[ignore = "a probe for development (`--ignored --nocapture`), not a check"]
fn pressurised_crack_onset_probe() {
    // The Griffith probe's notch (half-length a = 10 mm, 80 mm plate, plane strain) loaded
    // by a pore pressure p on the two rows of particles along its faces (α = 1, the water
    // in the crack acting across its broken bonds) instead of a remote traction: LEFM's
    // onset is the same, p_c = σ_c. `PROBE_ROWS` = 2 puts p/2 on the next rows as well,
    // as the flow's linear interpolation does.
    let correction = std::env::var("PROBE_CORRECTION").unwrap_or("none".into());
    let rows: usize = std::env::var("PROBE_ROWS").map_or(1, |s| s.parse().unwrap());
    let lagged = if std::env::var("PROBE_LAGGED").is_ok() {
        "lagged_breaking = true\n[[crack_path]]\nfrom = [0.0, 0.04]\nto = [0.08, 0.04]\n"
    } else {
        ""
    };
    let extra = format!("correction = \"{correction}\"\nfluid_in_cracks = true\n[integrator]\nkind = \"newton\"\ntolerance = 1.0e-9\n{lagged}\
         [[notch]]\nfrom = [0.03, 0.04]\nto = [0.05, 0.04]\n\
         [[boundary]]\nname = \"hold_x\"\nregion = {{ x = [0.0395, 0.0405], y = [0.0, 0.08] }}\nkind = \"roller\"\ncomponent = \"x\"\n\
         [[boundary]]\nname = \"hold_y\"\nregion = {{ x = [0.0, 0.001], y = [0.0395, 0.0405] }}\nkind = \"roller\"\ncomponent = \"y\"\n");
    let mut cfg = plate(80, 80, "strain", &extra);
    cfg.material.critical_stretch = None;
    cfg.material.fracture_energy = Some(50.0);
    cfg.material.biot_coefficient =
        std::env::var("PROBE_ALPHA").map_or(1.0, |s| s.parse().unwrap());
    let mut m = model(&cfg).expect("model");
    let (k, g) = (K2, MU2);
    let e = 9.0 * k * g / (3.0 * k + g);
    let nu = (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g));
    let ep = e / (1.0 - nu * nu);
    let kic = (50.0 * ep).sqrt();
    let f = (1.0 / (std::f64::consts::PI * 0.01 / 0.08).cos()).sqrt();
    let sigma_c = kic / (std::f64::consts::PI * 0.01).sqrt() / f;
    eprintln!("LEFM onset p_c = {sigma_c:.3e} Pa ({rows} row(s) each side, {correction})");
    let notch = m.broken_bonds();
    let pos = m.positions().to_vec();
    let mut t = 0.0;
    let steps: Vec<f64> = if lagged.is_empty() {
        vec![0.5, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.4, 1.6, 1.8, 2.0, 2.5]
    } else {
        (0..60).map(|k| 0.9 + 0.02 * (k / 2) as f64).collect()
    };
    for s in steps {
        let p_crack = s * sigma_c;
        let p: Vec<f64> = (0..m.num_particles())
            .map(|i| {
                let (x, y) = (pos[2 * i], pos[2 * i + 1]);
                let row = ((y - 0.04).abs() / A - 0.5).round() as usize;
                if (x - 0.04).abs() < 0.01 && row < rows {
                    if std::env::var("PROBE_FULL").is_ok() {
                        p_crack
                    } else {
                        p_crack / (1 + row) as f64
                    }
                } else {
                    0.0
                }
            })
            .collect();
        m.set_pore_pressure(&p).unwrap();
        let st = m.advance(t, t + 1.0);
        t += 1.0;
        eprintln!(
            "p = {s:.2} σ_c: {:?}, broken beyond the notch {}",
            st.map(|s| s.iterations),
            m.broken_bonds() - notch
        );
        if m.broken_bonds() > notch + 200 {
            break;
        }
    }
}
