//! The exchanges beyond the default plan, each run by the real binaries on the coarse
//! example and compared with the same run without that exchange: the crack opening
//! feeding the cubic law, the temperature feeding the solid's thermal strain, the
//! dilatation feeding the flow's Biot source.

mod common;

use common::*;

/// `text` with `line` added at the top of table `header` (which must be there).
fn with_key(text: &str, header: &str, line: &str) -> String {
    let at = format!("\n{header}\n");
    assert!(text.contains(&at), "no {header} in the example");
    text.replacen(&at, &format!("\n{header}\n{line}\n"), 1)
}

/// The exchanges of the default plan plus `extra` (source, target) pairs.
fn plan(extra: &[(&str, &str)]) -> String {
    let mut s = String::new();
    for (source, target) in [
        ("pressure", "pressure_on_particles"),
        ("damage", "damage_on_cells"),
    ]
    .iter()
    .chain(extra)
    {
        s += &format!("[[coupling.exchange]]\nsource = \"{source}\"\ntarget = \"{target}\"\n");
    }
    s
}

/// QoI columns by header.
type Qoi = std::collections::HashMap<String, Vec<f64>>;

/// The coarse example with `windows` windows, the default plan plus `extra` exchanges,
/// `tail` appended and `line` added to `[flow.rock]`.
fn rock_variant(windows: u64, line: &str, extra: &[(&str, &str)], tail: &str) -> String {
    with_key(
        &variant(windows, &(plan(extra) + tail)),
        "[flow.rock]",
        line,
    )
}

/// `text` under another `coupling.scheme`.
fn with_scheme(text: &str, scheme: &str) -> String {
    assert!(
        text.contains("scheme = \"staggered\""),
        "the example's scheme moved"
    );
    text.replace("scheme = \"staggered\"", &format!("scheme = \"{scheme}\""))
}

/// Runs `text` (a unique `name` per run) and returns its QoI columns.
fn run(name: &str, text: &str) -> Qoi {
    let case = Case::new(name);
    let out = case.run(&case.write_config(text));
    assert!(out.status.success(), "{name}: {}", stderr(&out));
    read_qoi(&case.out()).1
}

#[test]
fn the_crack_opening_feeds_the_cubic_law_and_the_crack_leaks() {
    let cubic =
        |extra: &[(&str, &str)]| rock_variant(24, "permeability_model = \"cubic_law\"", extra, "");
    let open = run(
        "exchange-opening",
        &cubic(&[("crack_opening", "crack_opening_on_cells")]),
    );
    let closed = run("exchange-no-opening", &cubic(&[]));
    let flux = |c: &Qoi| c["flow.flux_top [m^2/s]"].clone();
    let (open_flux, closed_flux) = (flux(&open), flux(&closed));
    let damaged = open["solid.max_damage [-]"].last().copied().unwrap();
    assert!(damaged > 0.5, "the plate cracks: max damage {damaged}");
    // Without the opening the cubic law keeps k = k0: the flux only rises to the intact
    // steady value k0/μ · Δp/H · W = 1e-15/1e-3 · 2e6/0.05 · 0.1 = 4e-6 m²/s.
    let intact = 4.0e-6;
    for f in &closed_flux {
        assert!(*f <= intact * (1.0 + 1e-9), "{closed_flux:?}");
    }
    // With it, the opened crack carries w³/12 per unit gradient through its cells.
    let last = *open_flux.last().unwrap();
    assert!(last > 10.0 * intact, "the crack leaks: {open_flux:?}");
}

#[test]
fn the_temperature_feeds_the_solid_thermal_strain() {
    // A flow without [flow.thermal] publishes its fixed initial temperature: 350 K.
    let (alpha, dt) = (1.0e-5, 50.0);
    let heated = |reference: f64| {
        let text = variant(
            8,
            &(plan(&[("temperature", "temperature_on_particles")])
                + "[[solid.qoi]]\nname = \"theta\"\nkind = \"region\"\nfield = \"dilatation\"\nstat = \"mean\"\nregion = { x = [0.02, 0.04], y = [0.015, 0.035] }\n"),
        );
        let text = with_key(&text, "[flow.initial]", "temperature = 350.0");
        with_key(
            &text,
            "[solid.material]",
            &format!("thermal_expansion = {alpha:e}\nreference_temperature = {reference:e}"),
        )
    };
    let warm = run("exchange-temperature", &heated(350.0 - dt));
    let neutral = run("exchange-no-temperature-change", &heated(350.0));
    let theta = |c: &Qoi| *c["solid.theta [-]"].last().unwrap();
    let rise = theta(&warm) - theta(&neutral);
    // Free in-plane expansion gives θ = 2(1 + ν) α ΔT in plane strain; the grips hold
    // x, which leaves about half of it, and the window is dynamic.
    assert!(
        rise > 0.25 * alpha * dt && rise < 4.0 * alpha * dt,
        "dilatation rise {rise} for α ΔT = {}",
        alpha * dt
    );
}

#[test]
fn the_dilatation_feeds_the_flow_biot_source() {
    let biot = |extra: &[(&str, &str)]| rock_variant(6, "biot_coefficient = 0.8", extra, "");
    let coupled = run(
        "exchange-strain",
        &biot(&[("dilatation", "volumetric_strain_on_cells")]),
    );
    let uncoupled = run("exchange-no-strain", &biot(&[]));
    let p = |c: &Qoi| c["flow.p_center [Pa]"].clone();
    let (pc, pu) = (p(&coupled), p(&uncoupled));
    // The grips stretch the plate (θ grows): the Biot source −α ∂θ/∂t lowers the pore
    // pressure below the uncoupled run's.
    assert!(
        pc.iter().zip(&pu).skip(1).any(|(c, u)| c < u),
        "coupled {pc:?} vs uncoupled {pu:?}"
    );
}

#[test]
fn the_parallel_scheme_steps_both_servers_on_the_last_window_fields() {
    let text = variant(24, "");
    let staggered = run("scheme-staggered", &text);
    let parallel = run("scheme-parallel", &with_scheme(&text, "parallel"));
    let col = "flow.flux_top [m^2/s]";
    let (fs, fp) = (&staggered[col], &parallel[col]);
    assert_eq!(fs.len(), fp.len());
    // The flow of window k sees the damage of window k − 1 in both schemes; the solid of
    // window k sees the pressure of window k (staggered) or k − 1 (parallel). The crack
    // opens either way and the leak follows it.
    assert!(fp.last().unwrap() > &(10.0 * fp[1]), "{fp:?}");
    assert_ne!(
        staggered["solid.max_damage [-]"], parallel["solid.max_damage [-]"],
        "the solid's pressure lags by one window under parallel"
    );
    let rel = (fs.last().unwrap() - fp.last().unwrap()).abs() / fs.last().unwrap();
    assert!(rel < 0.5, "the schemes agree to the lag: {rel}");
}

/// The coarse example with the two-way Biot exchange, a storage of a real rock (the
/// example's 1e-14 1/Pa makes the strain's pressure Δp = α Δε / S_s too strong for any
/// fixed-point scheme) and `implicit` settings.
fn biot_two_way(windows: u64, implicit: &str) -> String {
    biot_two_way_with_storage(windows, implicit, "1.0e-10")
}

/// [`biot_two_way`] with the specific storage `storage` (1/Pa): the smaller, the stronger
/// the coupling.
fn biot_two_way_with_storage(windows: u64, implicit: &str, storage: &str) -> String {
    let text = rock_variant(
        windows,
        "biot_coefficient = 0.8",
        &[("dilatation", "volumetric_strain_on_cells")],
        &format!("[coupling.implicit]\n{implicit}"),
    );
    assert!(
        text.contains("specific_storage = 1.0e-14 "),
        "the example's storage moved"
    );
    text.replace(
        "specific_storage = 1.0e-14 ",
        &format!("specific_storage = {storage} "),
    )
}

#[test]
fn the_implicit_scheme_iterates_each_window_to_its_tolerance() {
    let text = biot_two_way(4, "tolerance = 1.0e-8\nacceleration = \"aitken\"\n");
    let implicit = run("scheme-implicit", &with_scheme(&text, "implicit"));
    let iterations = &implicit["coupling.iterations [-]"];
    assert!(iterations.iter().all(|&n| n >= 2.0), "{iterations:?}");
    for field in ["damage_on_cells", "volumetric_strain_on_cells"] {
        let r = &implicit[&format!("coupling.residual_{field} [-]")];
        assert!(r.iter().all(|&r| r <= 1.0e-8), "{field}: {r:?}");
    }
    // Aitken's dynamic ω takes fewer passes than a constant ω = 0.5 on the same case.
    let constant = run(
        "scheme-implicit-constant",
        &with_scheme(
            &biot_two_way(4, "tolerance = 1.0e-8\nacceleration = \"constant\"\n"),
            "implicit",
        ),
    );
    let total = |c: &Qoi| -> f64 { c["coupling.iterations [-]"].iter().sum() };
    assert!(
        total(&implicit) < total(&constant),
        "Aitken {:?} vs constant {:?}",
        implicit["coupling.iterations [-]"],
        constant["coupling.iterations [-]"]
    );
    // The staggered run has no scheme columns and other numbers (one pass per window).
    let staggered = run("scheme-implicit-staggered", &text);
    assert!(!staggered.contains_key("coupling.iterations [-]"));
    assert_ne!(
        staggered["flow.p_center [Pa]"],
        implicit["flow.p_center [Pa]"]
    );
}

#[test]
fn iqn_ils_takes_fewer_passes_than_aitken_on_a_strongly_coupled_case() {
    // S_s = 3e-11 1/Pa: Aitken needs 13 to 14 passes a window, constant ω far more.
    let passes = |name: &str, acceleration: &str| -> Vec<f64> {
        let text = biot_two_way_with_storage(
            4,
            &format!("acceleration = \"{acceleration}\"\nmax_iterations = 60\n"),
            "3.0e-11",
        );
        run(name, &with_scheme(&text, "implicit"))["coupling.iterations [-]"].clone()
    };
    let aitken = passes("strong-aitken", "aitken");
    let quasi_newton = passes("strong-iqn-ils", "iqn_ils");
    let total = |v: &[f64]| -> f64 { v.iter().sum() };
    // The note's table (`-- --nocapture`): passes per window.
    eprintln!(
        "S = 3e-11 1/Pa, passes per window: Aitken {aitken:?} ({}), IQN-ILS {quasi_newton:?} ({})",
        total(&aitken),
        total(&quasi_newton)
    );
    assert!(
        total(&quasi_newton) < total(&aitken),
        "IQN-ILS {quasi_newton:?} vs Aitken {aitken:?}"
    );
    // Reuse: its later windows need fewer passes than its first.
    assert!(
        quasi_newton[3] < quasi_newton[0],
        "IQN-ILS per window {quasi_newton:?}"
    );
}

#[test]
fn a_build_without_snapshots_is_refused_under_the_implicit_scheme() {
    let case = Case::new("implicit-no-checkpoint");
    let text = with_scheme(
        &variant(
            2,
            "[servers.solid]\nargs = [\"--withhold-capability\", \"checkpoint\"]\n",
        ),
        "implicit",
    );
    let out = case.run(&case.write_config(&text));
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("`coupling.scheme = \"implicit\"` repeats windows from an in-memory snapshot, and solid-server (solid-server")
            && err.contains("does not offer the `checkpoint` capability"),
        "{err}"
    );
}

#[test]
fn adaptive_windows_shrink_around_a_burst_of_broken_bonds_grow_back_and_restart_bit_identical() {
    let adaptive = "[coupling.adaptive]\nmax_broken_bonds = 30\nmin_window = 5.0e-6\n";
    let text = variant(
        24,
        &format!("{adaptive}\n[recorder]\ncheckpoint_every = 8\n"),
    );
    let case = Case::new("adaptive");
    let out = case.run(&case.write_config(&text));
    assert!(out.status.success(), "{}", stderr(&out));
    let (_, q) = read_qoi(&case.out());
    let length = &q["coupling.window [s]"];
    let attempts = &q["coupling.attempts [-]"];
    let broken = &q["solid.broken_bonds [-]"];
    let nominal = 5.0e-5;
    // The crack's burst: some window was repeated, and shorter windows follow it...
    let first_repeat = attempts
        .iter()
        .position(|&a| a > 1.0)
        .expect("a repeated window");
    assert!(length[first_repeat] < nominal, "{length:?}");
    let shortest = length.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!((shortest - 5.0e-6).abs() < 1e-12, "{length:?}");
    // ...each accepted one broke at most the allowed bonds unless it was at the minimum...
    // (the first row's count includes the notch's bonds)
    for w in 1..length.len() {
        let newly = broken[w] - broken[w - 1];
        assert!(
            newly <= 30.0 || (length[w] - 5.0e-6).abs() < 1e-12,
            "window {w}: {newly} bonds in {} s",
            length[w]
        );
    }
    // ...and once the plate is quiet the window grows back to its nominal length (the
    // last one is clipped at the run's end).
    let last_short = length.iter().rposition(|&l| l == shortest).unwrap();
    assert!(length[last_short..].contains(&nominal), "{length:?}");
    assert!(length.len() > 24, "{} windows", length.len());
    let times = &q["time [s]"];
    assert!((times.last().unwrap() - 24.0 * nominal).abs() < 1e-12);
    // A restart from a checkpoint takes the same windows: the same qoi.csv.
    let resumed = Case::new("adaptive-resumed");
    let mut cmd = resumed.run_command(&case.write_config(&text));
    cmd.arg("--restart").arg(case.out());
    let out = output_within(cmd, std::time::Duration::from_secs(300));
    assert!(out.status.success(), "{}", stderr(&out));
    let from = summary(&resumed.out())["restarted_from"].as_u64().unwrap();
    assert!(
        from > 0 && from < length.len() as u64,
        "restarted from {from}"
    );
    let csv = |c: &Case| std::fs::read_to_string(c.out().join("qoi.csv")).unwrap();
    assert_eq!(csv(&resumed), csv(&case));
}

#[test]
fn adaptive_windows_need_snapshots_and_whole_ticks() {
    let cases = [
        (
            "adaptive-no-checkpoint",
            "min_window = 5.0e-6\n\n[servers.solid]\nargs = [\"--withhold-capability\", \"checkpoint\"]\n",
            [
                "`[coupling.adaptive]` repeats windows from an in-memory snapshot",
                "does not offer the `checkpoint` capability",
            ],
        ),
        (
            "adaptive-bad-min",
            "min_window = 5.5e-9\n",
            [
                "`coupling.adaptive.min_window`: ",
                " s is not a whole number of ticks",
            ],
        ),
        (
            "adaptive-short-pending",
            "min_window = 5.0e-6\npending_window = 1.0e-6\n",
            [
                "`coupling.adaptive.pending_window`: ",
                "is shorter than `coupling.adaptive.min_window`",
            ],
        ),
    ];
    for (name, adaptive, wanted) in cases {
        let case = Case::new(name);
        let text = variant(
            2,
            &format!("[coupling.adaptive]\nmax_broken_bonds = 30\n{adaptive}"),
        );
        let out = case.run(&case.write_config(&text));
        let err = stderr(&out);
        assert!(!out.status.success(), "{name}: {err}");
        assert!(wanted.iter().all(|w| err.contains(w)), "{name}: {err}");
    }
}
