//! Runs of one server alone: a config with only `[flow]` or only `[solid]` starts that
//! server and no partner (no dummy), with or without a recorder, and restarts.

mod common;

use common::*;
use std::time::Duration;

use proto::Role;

/// The example with only the `keep` server's tables.
fn alone(keep: &str, windows: u64, extra: &str) -> String {
    let other = if keep == "flow" { "solid" } else { "flow" };
    let text = without_server(&variant(windows, extra), other);
    assert!(!text.contains(&format!("[{other}.")), "{text}");
    text
}

#[test]
fn a_flow_only_run_starts_no_solid_and_reaches_the_linear_steady_state() {
    let case = Case::new("flow-only");
    let config = case.write_config(&alone("flow", 6, ""));
    let check = output_within(
        {
            let mut c = orchestrator();
            c.arg("check").arg(&config);
            c
        },
        Duration::from_secs(60),
    );
    let said = String::from_utf8_lossy(&check.stdout).to_string();
    assert!(check.status.success(), "{}", stderr(&check));
    assert!(said.contains("flow-server alone"), "{said}");
    assert!(!said.contains("solid-server"), "{said}");
    let out = case.run(&config);
    assert!(out.status.success(), "{}", stderr(&out));
    let s = summary(&case.out());
    assert_eq!(s["status"], "completed");
    let servers: Vec<&str> = s["servers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["role"].as_str().unwrap())
        .collect();
    assert_eq!(servers, ["flow-server"]);
    assert_eq!(s["discretization"]["particles"], 0);
    let (header, cols) = read_qoi(&case.out());
    assert!(
        header.iter().all(|h| !h.starts_with("solid.")),
        "{header:?}"
    );
    // Undamaged, uniform rock between 2 MPa (bottom) and 0 (top): once pressure has
    // diffused (the example's storage makes that one window) the profile is linear, so
    // the centre holds 1 MPa and the top flux is k/μ · Δp/H · W per unit depth.
    let p = cols["flow.p_center [Pa]"].last().copied().unwrap();
    assert!((p - 1.0e6).abs() < 1e-6 * 1.0e6, "p_center = {p}");
    let flux = cols["flow.flux_top [m^2/s]"].last().copied().unwrap();
    let expected = 1.0e-15 / 1.0e-3 * 2.0e6 / 0.05 * 0.1;
    assert!(
        (flux.abs() - expected).abs() < 1e-6 * expected,
        "flux_top = {flux}, expected magnitude {expected}"
    );
}

#[test]
fn a_solid_only_run_starts_no_flow_and_cracks_the_plate() {
    let case = Case::new("solid-only");
    let config = case.write_config(&alone("solid", 12, ""));
    let out = case.run(&config);
    assert!(out.status.success(), "{}", stderr(&out));
    let s = summary(&case.out());
    let servers: Vec<&str> = s["servers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["role"].as_str().unwrap())
        .collect();
    assert_eq!(servers, ["solid-server"]);
    assert_eq!(s["discretization"]["nodes"], 0);
    let (header, cols) = read_qoi(&case.out());
    assert!(header.iter().all(|h| !h.starts_with("flow.")), "{header:?}");
    let broken = cols["solid.broken_bonds [-]"].last().copied().unwrap();
    assert!(broken > 0.0, "the grips pull the notched plate apart");
}

#[test]
fn a_server_alone_records_its_geometry_only_and_restarts_bit_identical() {
    for keep in ["flow", "solid"] {
        let role = if keep == "flow" {
            Role::Flow
        } else {
            Role::Solid
        };
        let other = if keep == "flow" {
            Role::Solid
        } else {
            Role::Flow
        };
        let text = alone(keep, 8, "[recorder]\ncheckpoint_every = 4\n");
        let whole = Case::new(&format!("alone-rec-{keep}"));
        let config = whole.write_config(&text);
        let out = whole.run(&config);
        assert!(out.status.success(), "{keep}: {}", stderr(&out));
        let file = whole.out().join("fields.h5");
        assert!(recorder::read::read_geometry(&file, role).is_ok());
        assert!(recorder::read::read_geometry(&file, other).is_err());
        let info = recorder::read::read_run_info(&file).unwrap();
        assert_eq!(info.roles, vec![role]);
        let checkpoint = recorder::read::last_checkpoint(&file).unwrap();
        assert_eq!(checkpoint.window, 8);
        assert_eq!(
            (checkpoint.flow.is_some(), checkpoint.solid.is_some()),
            (role == Role::Flow, role == Role::Solid)
        );
        assert!(whole.out().join("fields.xdmf").is_file());
        // Resume from the checkpoint of window 4 of a copy holding only that one.
        let partial = Case::new(&format!("alone-part-{keep}"));
        let config_part =
            partial.write_config(&alone(keep, 4, "[recorder]\ncheckpoint_every = 4\n"));
        let out = partial.run(&config_part);
        assert!(out.status.success(), "{keep}: {}", stderr(&out));
        let resumed = Case::new(&format!("alone-res-{keep}"));
        let config = resumed.write_config(&text);
        let mut cmd = resumed.run_command(&config);
        cmd.arg("--restart").arg(partial.out());
        let out = output_within(cmd, Duration::from_secs(300));
        assert!(out.status.success(), "{keep}: {}", stderr(&out));
        assert_eq!(summary(&resumed.out())["restarted_from"], 4);
        let csv = |c: &Case| std::fs::read_to_string(c.out().join("qoi.csv")).unwrap();
        assert_eq!(
            csv(&resumed),
            csv(&whole),
            "{keep}: qoi.csv differs after the restart"
        );
        // A checkpoint of a one-server run does not restart a run of the other server.
        let wrong = Case::new(&format!("alone-wrong-{keep}"));
        let other_key = if keep == "flow" { "solid" } else { "flow" };
        let config = wrong.write_config(&alone(other_key, 8, "[recorder]\ncheckpoint_every = 4\n"));
        let mut cmd = wrong.run_command(&config);
        cmd.arg("--restart").arg(whole.out());
        let out = output_within(cmd, Duration::from_secs(120));
        assert!(!out.status.success());
        assert!(
            stderr(&out).contains(&format!("holds a {role} state, and this run has no {role}")),
            "{keep}: {}",
            stderr(&out)
        );
    }
}

#[test]
fn a_run_of_one_server_with_exchanges_or_of_none_is_refused() {
    let case = Case::new("alone-bad");
    let exchange =
        "[[coupling.exchange]]\nsource = \"pressure\"\ntarget = \"pressure_on_particles\"\n";
    let text = alone("flow", 2, "").replace("[mapping]", &format!("{exchange}\n[mapping]"));
    let config = case.write_config(&text);
    let out = output_within(
        {
            let mut c = orchestrator();
            c.arg("check").arg(&config);
            c
        },
        Duration::from_secs(60),
    );
    assert!(!out.status.success(), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("`coupling.exchange`: a run of the flow-server alone"),
        "{}",
        stderr(&out)
    );
    let none = without_server(&alone("flow", 2, ""), "flow");
    let config = case.write_config(&none);
    let out = case.run(&config);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("neither a `[flow]` nor a `[solid]` table"),
        "{}",
        stderr(&out)
    );
    assert!(
        !case.out().exists(),
        "nothing is started for a refused config"
    );
}

/// `configs/thiem_borehole.toml`, the flow-server alone on a logarithmically graded
/// quarter annulus: the well flux and the pressure at r = 1 m against Thiem's closed form,
/// and the same mesh with uniform radial spacing an order of magnitude worse.
#[test]
fn the_thiem_example_matches_the_closed_form_and_grading_helps() {
    let text = std::fs::read_to_string(configs_dir().join("thiem_borehole.toml")).unwrap();
    let q_exact = std::f64::consts::FRAC_PI_2 * 1.0e-13 / 1.0e-3 * 1.0e6 / 100f64.ln();
    let mut errors = Vec::new();
    for grading in ["logarithmic", "uniform"] {
        let case = Case::new(&format!("thiem-{grading}"));
        let config = case.write_config(&text.replace(
            "radial_grading = \"logarithmic\"",
            &format!("radial_grading = \"{grading}\""),
        ));
        let out = case.run(&config);
        assert!(out.status.success(), "{}", stderr(&out));
        let (_, cols) = read_qoi(&case.out());
        let q = -cols["flow.well_flux [m^2/s]"][0];
        let p = cols["flow.p_r1 [Pa]"][0];
        errors.push(((q - q_exact).abs() / q_exact, (p - 5.0e5).abs() / 5.0e5));
    }
    let (log, uniform) = (errors[0], errors[1]);
    assert!(
        log.0 < 5e-3,
        "well flux error {} with logarithmic grading",
        log.0
    );
    assert!(
        log.1 < 1e-9,
        "p(r = 1 m) error {} (a node circle lies on r = 1 m)",
        log.1
    );
    assert!(uniform.0 > 10.0 * log.0, "{errors:?}");
}

/// `configs/cookoff_slab.toml`, the flow-server alone with its default time settings: a
/// slab heated past Frank-Kamenetskii criticality ignites, burns out completely, and the
/// energy budget (stored = released + wall) closes in every window.
#[test]
fn the_cookoff_slab_ignites_burns_out_and_balances_its_energy() {
    let case = Case::new("cookoff-slab");
    let text = std::fs::read_to_string(configs_dir().join("cookoff_slab.toml")).unwrap();
    assert!(
        !text.contains("[flow.time]"),
        "the example uses the default time settings"
    );
    let config = case.write_config(&text);
    let out = case.run(&config);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(summary(&case.out())["status"], "completed");
    let (_, cols) = read_qoi(&case.out());
    let t_max = cols["flow.max_temperature [K]"]
        .iter()
        .copied()
        .fold(0.0, f64::max);
    assert!(t_max > 1500.0, "the slab must ignite: hottest {t_max} K");
    let conversion = *cols["flow.mean_conversion [-]"].last().unwrap();
    assert!(
        conversion >= 0.999,
        "burn-out: mean conversion {conversion}"
    );
    let stored = &cols["flow.heat_stored [J/m]"];
    let released = &cols["flow.reaction_heat [J/m]"];
    let wall = &cols["flow.wall_heat [J/m]"];
    for w in 0..stored.len() {
        let scale = stored[w].abs().max(released[w].abs()).max(wall[w].abs());
        let residual = (stored[w] - released[w] - wall[w]).abs() / scale;
        assert!(
            residual < 1e-6,
            "window {}: energy balance {residual:e}",
            w + 1
        );
    }
    // Full conversion releases q ρ V: 2e6 J/kg · 1800 kg/m³ · 1e-5 m² per metre of depth.
    let total = 2.0e6 * 1800.0 * 0.01 * 0.001;
    let last = *released.last().unwrap();
    assert!(
        (last - total).abs() < 1e-3 * total,
        "released {last} J/m of {total}"
    );
}

/// `configs/bar_traction.toml`, the solid-server alone: a bar under an end traction
/// against uniaxial stress (ε = σ/E, u_end = σ(L − a)/E, reaction −σh).
#[test]
fn the_bar_under_traction_stretches_by_sigma_l_over_e() {
    let case = Case::new("bar-traction");
    let text = std::fs::read_to_string(configs_dir().join("bar_traction.toml")).unwrap();
    let config = case.write_config(&text);
    let out = case.run(&config);
    assert!(out.status.success(), "{}", stderr(&out));
    let (_, cols) = read_qoi(&case.out());
    let (sigma, e) = (1.0e6, 9.0 * 1.0e10 * 6.0e9 / (3.0 * 1.0e10 + 6.0e9));
    let u_end = cols["solid.u_end [m]"][0] / (sigma * 0.039 / e);
    let eps = cols["solid.eps_xx [-]"][0] / (sigma / e);
    let reaction = cols["solid.reaction_left [N/m]"][0] / (-sigma * 0.006);
    assert!((u_end - 1.0).abs() < 0.02, "u_end / (σ(L − a)/E) = {u_end}");
    assert!((eps - 1.0).abs() < 0.02, "ε / (σ/E) = {eps}");
    assert!(
        (reaction - 1.0).abs() < 1e-6,
        "reaction / (−σh) = {reaction}"
    );
    // A given critical stretch derives nothing; one from a fracture energy is reported in
    // summary.json (`derived`), with its unit.
    assert_eq!(summary(&case.out())["derived"], serde_json::json!({}));
    let from_energy = Case::new("bar-traction-g0");
    let config = from_energy.write_config(&text.replace(
        "critical_stretch = 1.0            # no bond breaks in this test",
        "fracture_energy = 50.0           # J/m^2",
    ));
    let out = from_energy.run(&config);
    assert!(out.status.success(), "{}", stderr(&out));
    let derived = &summary(&from_energy.out())["derived"]["solid.critical_stretch"];
    assert_eq!(derived["unit"], "-");
    let s0 = derived["value"].as_f64().unwrap();
    assert!(s0 > 1e-4 && s0 < 1e-2, "critical stretch {s0}");
}
