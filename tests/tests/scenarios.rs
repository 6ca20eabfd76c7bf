//! The report's scenarios (`configs/`), run end to end at a coarse resolution by the
//! real binaries, each with the outcome it must show.

mod common;

use common::*;

/// The CO2-storage section (`configs/co2_caprock_section.toml`, the report's fig. 3.1)
/// at half its resolution: the injected aquifer's pressure approaches its steady rise,
/// the aquifer swells and the top rides up over the well, and the intact seal does not
/// leak.
#[test]
fn co2_section_swells_the_aquifer_and_lifts_the_top_over_the_well() {
    let text = std::fs::read_to_string(configs_dir().join("co2_caprock_section.toml")).unwrap();
    // Twice the spacing in both discretizations; the probe boxes keep a row of particles.
    let coarse = [
        ("\nnx = 40\n", "\nnx = 20\n"),
        (
            "thickness = 40.0                  # m\ncells = 4",
            "thickness = 40.0                  # m\ncells = 2",
        ),
        (
            "thickness = 40.0                  # m\ncells = 8",
            "thickness = 40.0                  # m\ncells = 4",
        ),
        ("spacing = 4.0 ", "spacing = 8.0 "),
        ("horizon = 12.06 ", "horizon = 24.12 "),
        (
            "x = [0.0, 4.0], y = [0.0, 120.0]",
            "x = [0.0, 8.0], y = [0.0, 120.0]",
        ),
        (
            "x = [396.0, 400.0], y = [0.0, 120.0]",
            "x = [392.0, 400.0], y = [0.0, 120.0]",
        ),
        (
            "x = [0.0, 8.0], y = [116.0, 120.0]",
            "x = [0.0, 16.0], y = [112.0, 120.0]",
        ),
        (
            "x = [392.0, 400.0], y = [116.0, 120.0]",
            "x = [384.0, 400.0], y = [112.0, 120.0]",
        ),
        (
            "x = [0.0, 8.0], y = [76.0, 80.0]",
            "x = [0.0, 16.0], y = [72.0, 80.0]",
        ),
    ];
    let mut text = text
        .split("\n# ------------------------------------------------------------------ recorder")
        .next()
        .unwrap()
        .to_string();
    for (from, to) in coarse {
        assert!(text.contains(from), "{from:?} moved");
        text = text.replace(from, to);
    }
    let case = Case::new("co2-section");
    let out = case.run(&case.write_config(&text));
    assert!(out.status.success(), "{}", stderr(&out));
    let (_, q) = read_qoi(&case.out());
    let p = &q["flow.p_well [Pa]"];
    let uplift = &q["solid.uplift_axis [m]"];
    let far = &q["solid.uplift_far [m]"];
    let swelling = &q["solid.aquifer_swelling [m]"];
    let n = p.len();
    assert_eq!(n, 24);
    // The steady rise at the well of a uniform source q in a layer of length L drained
    // at its far end: q μ L² / (2 k).
    let steady = 6.25e-8 * 1.0e-3 * 400.0 * 400.0 / (2.0 * 1.0e-12);
    for w in 1..n {
        assert!(
            p[w] > p[w - 1] && uplift[w] > uplift[w - 1],
            "window {}",
            w + 1
        );
    }
    assert!(
        (p[n - 1] / steady - 1.0).abs() < 0.05,
        "{} against {steady}",
        p[n - 1]
    );
    // The top over the well rides up several times more than far away, and the aquifer's
    // swelling is below the uniaxial bound α p H / M (the overburden and the drained far
    // side hold it back).
    assert!(uplift[n - 1] > 5.0e-3, "uplift {}", uplift[n - 1]);
    assert!(
        uplift[n - 1] > 3.0 * far[n - 1],
        "{} against {}",
        uplift[n - 1],
        far[n - 1]
    );
    let bound = 0.9 * p[n - 1] * 40.0 / (8.0e9 + 4.0 / 3.0 * 5.0e9);
    let ratio = swelling[n - 1] / bound;
    assert!(
        (0.6..1.05).contains(&ratio),
        "swelling {} against {bound}",
        swelling[n - 1]
    );
    // The intact seal: no damage, and no leak worth the name (the injection is 1e-3
    // m²/s per metre of section).
    assert_eq!(q["solid.max_damage [-]"][n - 1], 0.0);
    assert_eq!(q["solid.crack_count [-]"][n - 1], 0.0);
    let leak = q["flow.leak_rate [m^2/s]"][n - 1];
    assert!(leak.abs() < 1.0e-9 * 1.0e-3, "leak {leak}");
}

/// `configs/NAME` without its recorder, with `file = "meshes/MESH"` made absolute and
/// each `(from, to)` replaced (every `from` must be there).
fn edited_config(name: &str, mesh: &str, edits: &[(&str, &str)]) -> String {
    let text = std::fs::read_to_string(configs_dir().join(name)).unwrap();
    let mut text = text.split(RECORDER_SECTION).next().unwrap().to_string();
    let path = configs_dir().join("meshes").join(mesh);
    let file = format!("file = \"meshes/{mesh}\"");
    assert!(text.contains(&file), "{file:?} moved");
    text = text.replace(&file, &format!("file = \"{}\"", path.display()));
    for (from, to) in edits {
        assert!(text.contains(from), "{from:?} moved");
        text = text.replace(from, to);
    }
    text
}

/// Runs two cases at once, each on its config text, and waits for both to succeed.
fn run_both(runs: [(&Case, String); 2], limit: std::time::Duration) {
    let runs: Vec<_> = runs
        .into_iter()
        .map(|(case, text)| {
            let cmd = case.run_command(&case.write_config(&text));
            std::thread::spawn(move || output_within(cmd, limit))
        })
        .collect();
    for r in runs {
        let out = r.join().unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
    }
}

/// A cookoff config (`configs/NAME`) with its mesh path made absolute, at a coarser
/// particle spacing (0.5 mm, horizon 3.015 spacings), without its recorder.
fn coarse_cookoff_seal(name: &str) -> String {
    edited_config(
        name,
        "cookoff_seal.msh",
        &[
            ("spacing = 4.0e-4 ", "spacing = 5.0e-4 "),
            ("horizon = 1.206e-3 ", "horizon = 1.5075e-3 "),
            (
                "region = { x = [0.0, 4.0e-4], y = [0.0, 0.02] }",
                "region = { x = [0.0, 5.0e-4], y = [0.0, 0.02] }",
            ),
            (
                "region = { x = [0.0, 0.012], y = [0.0, 4.0e-4] }",
                "region = { x = [0.0, 0.012], y = [0.0, 5.0e-4] }",
            ),
        ],
    )
}

/// The sealed cookoff (`configs/cookoff_seal.toml` and `cookoff_seal_no_breach.toml`,
/// the report's fig. 3.11) at a coarser particle spacing: with the breach, the seal
/// cracks and vents once the charge's gas pressure has run away, the pressure falls back
/// to the atmosphere's and the pressure-driven reaction stalls; with the breach ignored,
/// the pressure goes on to several times that peak and the charge converts several
/// times more.
#[test]
fn cookoff_seal_breach_releases_the_pressure_and_stalls_the_reaction() {
    let breach = Case::new("cookoff-seal");
    let sealed = Case::new("cookoff-sealed");
    run_both(
        [
            (&breach, coarse_cookoff_seal("cookoff_seal.toml")),
            (&sealed, coarse_cookoff_seal("cookoff_seal_no_breach.toml")),
        ],
        std::time::Duration::from_secs(600),
    );
    let outcome =
        |case: &Case, name: &str| summary(&case.out())["outcomes"][name]["value"].as_f64();
    // Both ignite in the hold (the boundary reaches 470 K at 1200 s), at the same time:
    // until the breach the two runs are the same run.
    let ignition = outcome(&breach, "ignition_time").expect("the breach run ignites");
    let ignition_sealed = outcome(&sealed, "ignition_time").expect("the sealed run ignites");
    assert!(
        (1200.0..3600.0).contains(&ignition),
        "ignition at {ignition} s"
    );
    assert!(
        (ignition / ignition_sealed - 1.0).abs() < 0.02,
        "{ignition} against {ignition_sealed}"
    );
    let breach_time = outcome(&breach, "breach_time").expect("the seal breaches");
    assert!(breach_time > 1200.0, "breach at {breach_time} s");
    assert_eq!(
        outcome(&sealed, "breach_time"),
        None,
        "the ignored breach vents nothing"
    );
    // With the breach, the pressure falls from its peak to the atmosphere's and stays
    // there: the rise stops.
    let (_, q) = read_qoi(&breach.out());
    let (t, p, x) = (
        &q["time [s]"],
        &q["flow.p_charge [Pa]"],
        &q["flow.conversion [-]"],
    );
    let n = p.len();
    let peak = outcome(&breach, "peak_pressure").unwrap();
    let after: Vec<usize> = (0..n).filter(|&k| t[k] > breach_time + 100.0).collect();
    assert!(after.len() > 10, "too few windows after the breach");
    for &k in &after {
        assert!(
            p[k] < 0.05 * peak,
            "window {}: {} Pa after a {peak} Pa peak",
            k + 1,
            p[k]
        );
    }
    // The reaction rate falls: the conversion rate over the windows after the breach is
    // a small fraction of its rate just before.
    let b = (0..n).rfind(|&k| t[k] < breach_time).unwrap();
    let rate_before = (x[b] - x[b - 1]) / (t[b] - t[b - 1]);
    let (k0, k1) = (after[0], after[after.len() - 1]);
    let rate_after = (x[k1] - x[k0]) / (t[k1] - t[k0]);
    assert!(
        rate_after < 0.05 * rate_before,
        "{rate_after} against {rate_before} 1/s"
    );
    // The sealed run goes on: a higher peak and several times the conversion.
    let peak_sealed = outcome(&sealed, "peak_pressure").unwrap();
    assert!(peak_sealed > 4.0 * peak, "{peak_sealed} against {peak} Pa");
    let (x_breach, x_sealed) = (
        outcome(&breach, "final_conversion").unwrap(),
        outcome(&sealed, "final_conversion").unwrap(),
    );
    assert!(x_sealed > 3.0 * x_breach, "{x_sealed} against {x_breach}");
    // The seal's damage opened the mesh's mean permeability by orders of magnitude.
    assert!(outcome(&breach, "permeability_ratio").unwrap() > 10.0);
    assert!(outcome(&sealed, "permeability_ratio").unwrap() < 1.01);
}

/// The borehole core (`configs/hydraulic_fracture.toml`, the report's figs. 3.3-3.6) to
/// 1.2 s: the well's pressure rises linearly under the constant injection, breaks down at a
/// distinct pressure and drops as the fracture opens; the fracture then grows along
/// y = 0 as the water's volume lets it, within a fifth of the toughness-dominated KGD
/// solution's length (the full run's comparison is in docs/scenarios.md).
#[test]
fn hydraulic_fracture_breaks_down_and_the_fracture_grows_with_the_injected_volume() {
    let text = edited_config(
        "hydraulic_fracture.toml",
        "hydraulic_fracture_half.msh",
        &[
            ("windows = 3200 ", "windows = 240 "),
            ("from = 1.5\nto = 15.0", "from = 0.6\nto = 1.2"),
        ],
    );
    let case = Case::new("hydraulic-fracture");
    // A bound against a hang only (the run takes minutes: one short window per front of
    // bonds the running fracture breaks).
    let out = output_within(
        case.run_command(&case.write_config(&text)),
        std::time::Duration::from_secs(1800),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let (_, q) = read_qoi(&case.out());
    let (t, p) = (&q["time [s]"], &q["flow.p_bore [Pa]"]);
    let l = &q["solid.crack_length [m]"];
    let outcomes = &summary(&case.out())["outcomes"];
    let breakdown = &outcomes["breakdown"];
    let (p_b, t_b) = (
        breakdown["peak"].as_f64().expect("a peak"),
        breakdown["time"].as_f64().unwrap(),
    );
    // Linear rise: until the first bond breaks, the pressure's rate over each window
    // agrees within 5 % with the mean rate (after the first two windows, where the tight
    // rock's pore pressure answers the confining stress).
    let first_break = (0..t.len())
        .find(|&k| q["solid.broken_bonds [-]"][k] > 0.0)
        .expect("bonds break");
    let rise: Vec<f64> = (3..first_break)
        .map(|k| (p[k] - p[k - 1]) / (t[k] - t[k - 1]))
        .collect();
    assert!(
        rise.len() > 10,
        "the first bond breaks at {} s",
        t[first_break]
    );
    let mean = rise.iter().sum::<f64>() / rise.len() as f64;
    for r in &rise {
        assert!(
            (r / mean - 1.0).abs() < 0.05,
            "rate {r} against {mean} Pa/s"
        );
    }
    // A distinct breakdown pressure (Hubbert-Willis 3 S_h - S_H + T = 28.5 MPa with the
    // lattice's bond strength) and a drop of more than a fifth as the fracture takes
    // the water.
    assert!((2.0e7..4.0e7).contains(&p_b), "breakdown at {p_b} Pa");
    assert!(t_b < 1.0, "breakdown at {t_b} s");
    let drop = breakdown["value"].as_f64().unwrap();
    assert!(drop > 0.2, "the pressure drops by {drop} of {p_b} Pa");
    // The fracture grows after breakdown, never shrinks, and at 1.2 s its half-length is
    // within a fifth of KGD's, l = 7.986 mm (t / 1 s)^(2/3) = 9.0 mm.
    assert!(
        l.windows(2).all(|w| w[1] >= w[0]),
        "the crack length never falls"
    );
    let l_end = *l.last().unwrap();
    let kgd = 7.986e-3 * t.last().unwrap().powf(2.0 / 3.0);
    assert!(
        (0.8..1.2).contains(&(l_end / kgd)),
        "crack {l_end} m against KGD's {kgd} m"
    );
    let fit = &outcomes["kgd_fit"];
    let exponent = fit["value"].as_f64().expect("a fit");
    assert!((0.3..1.0).contains(&exponent), "exponent {exponent}");
}

/// A cookoff-fragments config (`configs/NAME`) with its mesh path made absolute, at a
/// coarser particle spacing (1.1 mm, horizon 3.015 spacings; the lattice's 22 mm extents
/// are 20 spacings, and each pressure set is still one layer), without its recorder.
fn coarse_cookoff_fragments(name: &str) -> String {
    edited_config(
        name,
        "cookoff_can.msh",
        &[
            ("spacing = 1.0e-3 ", "spacing = 1.1e-3 "),
            ("horizon = 3.015e-3 ", "horizon = 3.3165e-3 "),
            ("r = [0.008, 0.009] }", "r = [0.008, 0.0091] }"),
            ("z = [-0.001, 0.0],", "z = [-0.0011, 0.0],"),
            ("z = [0.016, 0.017],", "z = [0.016, 0.0171],"),
        ],
    )
}

/// The 3D cookoff fragments (`configs/cookoff_fragments.toml` and
/// `cookoff_fragments_ullage.toml`, the report's fig. 3.12) at a coarser particle
/// spacing: in both the thermal explosion's gas bursts the aluminium case into
/// fragments that fly, and the can with an ullage, whose gas gap holds more of the gas
/// at a lower pressure, breaks into a different number of fragments.
#[test]
fn cookoff_fragments_burst_the_case_and_the_ullage_changes_the_fragments() {
    let full = Case::new("cookoff-fragments");
    let ullage = Case::new("cookoff-fragments-ullage");
    run_both(
        [
            (&full, coarse_cookoff_fragments("cookoff_fragments.toml")),
            (
                &ullage,
                coarse_cookoff_fragments("cookoff_fragments_ullage.toml"),
            ),
        ],
        std::time::Duration::from_secs(900),
    );
    let outcome =
        |case: &Case, name: &str| summary(&case.out())["outcomes"][name]["value"].as_f64();
    let mut found = Vec::new();
    for case in [&full, &ullage] {
        // The case bursts, within the 2 ms the run allows, and the run stops 60 us after
        // the end of the window of the burst (the crossing lies within that window).
        let burst = outcome(case, "burst_time").expect("the case bursts");
        let (_, q) = read_qoi(&case.out());
        let t_end = *q["time [s]"].last().unwrap();
        let past = t_end - burst - 6.0e-5;
        assert!(
            burst < 2.0e-3 && (0.0..=5.0e-6 + 1.0e-12).contains(&past),
            "burst at {burst} s, end at {t_end} s"
        );
        // Into several fragments, none of them the whole case, which fly.
        let n = outcome(case, "fragment_count").unwrap();
        let largest = outcome(case, "largest_fragment_mass").unwrap();
        let energy = outcome(case, "projectile_kinetic_energy").unwrap();
        let peak = outcome(case, "peak_pressure").unwrap();
        eprintln!(
            "{}: burst {burst} s, peak {peak} Pa, {n} fragments, largest {largest} kg, \
             projectiles {energy} J",
            case.run_id
        );
        assert!(n >= 3.0, "{n} fragments");
        let case_mass =
            2700.0 * std::f64::consts::PI * (0.011f64.powi(2) * 0.022 - 0.008f64.powi(2) * 0.016);
        assert!(
            largest < 0.9 * case_mass,
            "largest {largest} of {case_mass} kg"
        );
        assert!(energy > 1.0, "projectiles {energy} J");
        // The gas pressure reached tens of MPa.
        assert!(peak > 2.0e7, "peak {peak} Pa");
        found.push((n, largest, energy));
    }
    let [(n_full, m_full, e_full), (n_ullage, m_ullage, e_ullage)] = found[..] else {
        unreachable!()
    };
    // The gap cushions the upper wall and the lid: fewer, larger fragments, and less
    // energy in the projectiles.
    assert!(n_ullage < n_full, "{n_ullage} against {n_full} fragments");
    assert!(m_ullage > m_full, "{m_ullage} against {m_full} kg");
    assert!(e_ullage < e_full, "{e_ullage} against {e_full} J");
}
