//! Terzaghi's consolidation (configs/terzaghi.toml): the two-way Biot coupling of the two
//! real servers against the series solution, under `implicit` and under `staggered`.

mod common;

use common::*;

const K: f64 = 1.0e10;
const MU: f64 = 6.0e9;
const ALPHA: f64 = 1.0;
const STORAGE: f64 = 1.0e-10;
const MOBILITY: f64 = 1.0e-15 / 1.0e-3;
const SIGMA0: f64 = 1.0e6;
const H: f64 = 0.05;
const SPACING: f64 = 2.5e-3;

/// Constrained modulus, undrained pressure and consolidation coefficient.
fn constants() -> (f64, f64, f64) {
    let m = K + 4.0 * MU / 3.0;
    let p0 = ALPHA * SIGMA0 / (ALPHA * ALPHA + STORAGE * m);
    let cv = MOBILITY / (STORAGE + ALPHA * ALPHA / m);
    (m, p0, cv)
}

/// The series terms (2m+1)π/2, summed until they no longer matter.
fn series(mut term: impl FnMut(f64) -> f64) -> f64 {
    (0..400)
        .map(|m| term((2 * m + 1) as f64 * std::f64::consts::FRAC_PI_2))
        .sum()
}

/// Pore pressure at depth `z` below the drained top at time `t`.
fn pressure(z: f64, t: f64) -> f64 {
    let (_, p0, cv) = constants();
    series(|l| 2.0 * p0 / l * (l * z / H).sin() * (-l * l * cv * t / (H * H)).exp())
}

/// Mean displacement of the top layer: ∫ε dy from the mid-plane (the base, which does not
/// move) to the top layer's centre, H − h/2, with ε = −(σ0 − αp̄)/M and p̄ the depth-mean
/// pressure.
fn settlement(t: f64) -> f64 {
    let (m, p0, cv) = constants();
    let mean_p = series(|l| 2.0 * p0 / (l * l) * (-l * l * cv * t / (H * H)).exp());
    -(SIGMA0 - ALPHA * mean_p) * (H - 0.5 * SPACING) / m
}

/// The depths of the config's pressure probes, by QoI name.
const PROBES: [(&str, f64); 4] = [
    ("flow.p_z25 [Pa]", 0.25 * H),
    ("flow.p_z50 [Pa]", 0.5 * H),
    ("flow.p_z75 [Pa]", 0.75 * H),
    ("flow.p_base [Pa]", H),
];

/// One window of a run: its time, the signed pressure error of each probe relative to p0,
/// and the relative settlement error.
struct Row {
    t: f64,
    p: Vec<f64>,
    u: f64,
}

impl Row {
    fn worst_p(&self) -> f64 {
        self.p.iter().map(|e| e.abs()).fold(0.0, f64::max)
    }
}

/// Runs the config under `scheme` with windows `refine` times shorter.
fn run(name: &str, scheme: &str, refine: u32) -> Vec<Row> {
    let text = std::fs::read_to_string(configs_dir().join("terzaghi.toml")).unwrap();
    for line in [
        "scheme = \"implicit\"",
        "\nwindow = 1.0e-2 ",
        "\nwindows = 20\n",
    ] {
        assert!(text.contains(line), "{line:?} moved");
    }
    let text = text
        .replace("scheme = \"implicit\"", &format!("scheme = \"{scheme}\""))
        .replace(
            "\nwindow = 1.0e-2 ",
            &format!("\nwindow = {:e} ", 1.0e-2 / f64::from(refine)),
        )
        .replace(
            "\nwindows = 20\n",
            &format!("\nwindows = {}\n", 20 * refine),
        );
    let case = Case::new(name);
    let out = case.run(&case.write_config(&text));
    assert!(out.status.success(), "{}", stderr(&out));
    let (_, q) = read_qoi(&case.out());
    let (_, p0, _) = constants();
    let times = &q["time [s]"];
    (0..times.len())
        .map(|w| {
            let t = times[w];
            let u = q["solid.settlement [m]"][w];
            Row {
                t,
                p: PROBES
                    .iter()
                    .map(|(key, z)| (q[*key][w] - pressure(*z, t)) / p0)
                    .collect(),
                u: ((u - settlement(t)) / settlement(t)).abs(),
            }
        })
        .collect()
}

#[test]
fn the_series_solution_is_what_the_config_says() {
    let (m, p0, cv) = constants();
    assert_eq!(m, 1.8e10);
    assert!((p0 / 3.5714e5 - 1.0).abs() < 1e-4 && (cv / 6.4286e-3 - 1.0).abs() < 1e-4);
    // Undrained at t = 0 below the top, drained (p → 0, settlement → σ0 (H − h/2) / M) late.
    assert!((pressure(0.5 * H, 0.0) / p0 - 1.0).abs() < 1e-2);
    assert!(pressure(H, 10.0).abs() < 1e-6 * p0);
    assert!((settlement(10.0) / (-SIGMA0 * (H - 0.5 * SPACING) / m) - 1.0).abs() < 1e-9);
}

#[test]
fn implicit_coupling_matches_terzaghi_converges_in_time_and_staggered_lags_and_overshoots() {
    let implicit = run("terzaghi-implicit", "implicit", 1);
    // From the first window on the column carries the undrained pressure (the implicit
    // window converges the solid's strain and the flow's pressure together); the error is
    // mostly the first-order time step's, largest near the drained top early on.
    let worst_p = implicit.iter().map(Row::worst_p).fold(0.0, f64::max);
    let worst_u = implicit.iter().map(|r| r.u).fold(0.0, f64::max);
    assert!(worst_p < 0.05, "pressure error {worst_p} of p0");
    assert!(worst_u < 0.012, "settlement error {worst_u}");
    assert!(
        implicit[0].p[3].abs() < 0.01,
        "base at the first window: {:?}",
        implicit[0].p
    );
    // Windows half as long: at t = 0.2 s (T = 0.51) every probe's error shrinks at least
    // as fast as the window (backward Euler in the flow is first order).
    let finer = run("terzaghi-implicit-finer", "implicit", 2);
    let (coarse_row, fine_row) = (&implicit[19], &finer[39]);
    assert!((coarse_row.t - 0.2).abs() < 1e-12 && (fine_row.t - 0.2).abs() < 1e-12);
    for (probe, (c, f)) in coarse_row.p.iter().zip(&fine_row.p).enumerate() {
        assert!(
            c.abs() > 1.8 * f.abs(),
            "probe {probe}: error {c} with the window, {f} with half of it"
        );
    }
    // Staggered (one pass a window): the flow sees the solid's strain one window late, so
    // the first window has no pressure at all and the second overshoots.
    let staggered = run("terzaghi-staggered", "staggered", 1);
    // The table of the docs (`cargo test --test terzaghi -- --nocapture`).
    eprintln!("| t (ms) | scheme | z = H/4 | z = H/2 | z = 3H/4 | z = H | settlement |");
    for w in [0usize, 1, 4, 9, 19] {
        for (scheme, rows) in [("implicit", &implicit), ("staggered", &staggered)] {
            let r = &rows[w];
            let p: Vec<String> = r.p.iter().map(|e| format!("{:+.2} %", 100.0 * e)).collect();
            eprintln!(
                "| {:.0} | {scheme} | {} | {:.2} % |",
                1e3 * r.t,
                p.join(" | "),
                100.0 * r.u
            );
        }
    }
    assert!(staggered[0].worst_p() > 0.9, "{:?}", staggered[0].p);
    assert!(staggered[1].worst_p() > 0.3, "{:?}", staggered[1].p);
    for w in 0..4 {
        assert!(
            staggered[w].worst_p() > 2.0 * implicit[w].worst_p(),
            "window {w}"
        );
    }
}
