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
