//! Cross-process tests: they start the real `orchestrator`, which starts the
//! real `flow-server` and `solid-server`. Build the binaries first
//! (`cargo build --release`, done by `scripts/test.sh`). Every test uses its
//! own run id, so the tests run in parallel without sharing a service.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

#[test]
fn example_runs_and_the_top_flux_rises_once_damage_appears() {
    let out = assert_flux_rises_once_damage_appears("example", &example_config());
    assert_matches_gold(&out, "caprock_tension_qoi.csv");
    // The example's recorder wrote every window and the initial state; the plots are
    // listed in the summary and are there.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["recording"]["records"], 25);
    assert_eq!(summary["recording"]["checkpoints"], 3);
    assert!(out.join("fields.h5").is_file() && out.join("fields.xdmf").is_file());
    let plots: Vec<String> = summary["plots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap().to_string())
        .collect();
    for want in [
        "qoi_flow.flux_top.png",
        "map_damage.png",
        "map_pressure.png",
    ] {
        assert!(plots.iter().any(|p| p == want), "{want} not in {plots:?}");
    }
    // `orchestrator plot DIR` makes them again from the output alone.
    for p in &plots {
        std::fs::remove_file(out.join(p)).unwrap();
    }
    let again = orchestrator().arg("plot").arg(&out).output().unwrap();
    assert!(again.status.success(), "{}", stderr(&again));
    for p in &plots {
        assert!(out.join(p).is_file(), "plot did not remake {p}");
    }
    std::fs::remove_dir_all(out.parent().unwrap()).unwrap();
}

/// Compares a run's qoi.csv with the gold file kept in tests/gold/: the same header and
/// rows, every value within 1e-9 relative (a few ulps of machine dependence allowed, see
/// the README: the AVX-512 and portable kernels differ by ulps), so a change in results is
/// seen, not guessed. Regenerate the gold file only for a change meant to move results.
fn assert_matches_gold(out_dir: &Path, gold: &str) {
    let gold_path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("gold")
        .join(gold);
    let want = std::fs::read_to_string(&gold_path).unwrap();
    let got = std::fs::read_to_string(out_dir.join("qoi.csv")).unwrap();
    let (want, got): (Vec<&str>, Vec<&str>) = (want.lines().collect(), got.lines().collect());
    assert_eq!(want[0], got[0], "the qoi.csv header changed");
    assert_eq!(want.len(), got.len(), "the number of windows changed");
    for (row, (w, g)) in want.iter().zip(&got).enumerate().skip(1) {
        for (col, (a, b)) in w.split(',').zip(g.split(',')).enumerate() {
            let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
            assert!(
                (a - b).abs() <= 1e-9 * a.abs().max(b.abs()),
                "row {row}, column {} ({}): gold {a}, got {b} ({})",
                col,
                want[0].split(',').nth(col).unwrap_or("?"),
                gold_path.display()
            );
        }
    }
}

#[test]
fn the_example_on_a_gmsh_mesh_runs_and_the_top_flux_rises() {
    // The flow mesh from Gmsh is what this tests: the solid lattice at the coarse spacing.
    let out =
        assert_flux_rises_once_damage_appears("gmsh-example", &coarse(&gmsh_example_config()));
    std::fs::remove_dir_all(out.parent().unwrap()).unwrap();
}

/// Runs `text` and checks the crack and the flux; returns the output directory (kept).
fn assert_flux_rises_once_damage_appears(name: &str, text: &str) -> PathBuf {
    let case = Case::new(name);
    let config = case.write_config(text);
    let out = case.run(&config);
    assert!(out.status.success(), "run failed:\n{}", stderr(&out));

    let (header, q) = read_qoi(&case.out());
    assert_eq!(header[0], "window");
    assert_eq!(header[1], "time [s]");
    assert!(
        header.contains(&"flow.flux_top [m^2/s]".to_string()),
        "{header:?}"
    );
    let flux = &q["flow.flux_top [m^2/s]"];
    let broken = &q["solid.broken_bonds [-]"];
    assert_eq!(flux.len(), 24);
    // The notch's bonds are broken from the start; the crack grows later.
    let growth = broken
        .iter()
        .position(|b| *b > broken[0])
        .expect("the crack never grew");
    assert!(
        growth >= 2,
        "the crack grew at once (window {})",
        growth + 1
    );
    let before = flux[growth - 1];
    // Before the crack grows the flow is (quasi-)steady...
    assert!(
        (flux[growth - 1] - flux[growth - 2]).abs() < 0.01 * before,
        "{flux:?}"
    );
    // ...and once it has grown the flux through the top is far higher.
    let last = *flux.last().unwrap();
    assert!(
        last > 10.0 * before,
        "flux went from {before} to {last} only"
    );
    for w in growth..flux.len() {
        assert!(
            flux[w] > 0.999 * flux[w - 1],
            "flux fell at window {}: {flux:?}",
            w + 1
        );
    }

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(case.out().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "completed");
    assert_eq!(summary["run_id"], case.run_id.as_str());
    assert_eq!(summary["windows_completed"], 24);
    assert_eq!(summary["servers"][0]["role"], "flow-server");
    assert!(summary["servers"][1]["build_id"]
        .as_str()
        .unwrap()
        .starts_with("solid-server "));
    let t = &summary["timing"];
    let split = t["flow_compute_seconds"].as_f64().unwrap()
        + t["solid_compute_seconds"].as_f64().unwrap()
        + t["exchange_seconds"].as_f64().unwrap();
    assert!((split - t["coupling_seconds"].as_f64().unwrap()).abs() < 1e-6);
    assert_eq!(
        summary["final_qois"]["flow.flux_top"].as_f64().unwrap(),
        last
    );
    case.dir.keep().join("out")
}

#[test]
fn the_same_config_gives_the_same_numbers_for_any_thread_count() {
    let text = variant(10, "");
    let mut csvs = Vec::new();
    for threads in ["1", "2"] {
        let case = Case::new(&format!("determinism-{threads}"));
        let config = case.write_config(&text);
        let mut cmd = case.run_command(&config);
        cmd.env("RAYON_NUM_THREADS", threads);
        let out = output_within(cmd, Duration::from_secs(300));
        assert!(out.status.success(), "run failed:\n{}", stderr(&out));
        csvs.push(std::fs::read_to_string(case.out().join("qoi.csv")).unwrap());
    }
    assert_eq!(csvs[0].lines().count(), 11);
    assert_eq!(csvs[0], csvs[1], "1 and 2 threads differ");
}

fn check(text: &str, name: &str) -> (Output, PathBuf) {
    let case = Case::new(name);
    let config = case.write_config(text);
    let mut cmd = orchestrator();
    cmd.arg("check").arg(&config);
    let out = output_within(cmd, Duration::from_secs(30));
    // keep the dir alive until the output is inspected
    let dir = case.dir.keep();
    (out, dir.join("run.toml"))
}

#[test]
fn check_accepts_the_example() {
    let (out, _) = check(&example_config(), "check-ok");
    assert!(out.status.success(), "{}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("ok"), "{stdout}");
    assert!(
        stdout.contains("a record every 1 window(s), checkpoints every 8 windows"),
        "{stdout}"
    );
}

#[test]
fn check_rejects_a_bad_config_naming_the_file_and_key() {
    let cases = [
        // unknown key (a typo)
        (
            example_config().replace("step_timeout = 120.0", "step_timeout = 120.0\nwindowz = 3"),
            "windowz",
        ),
        // out of range in a server table
        (
            example_config().replace("permeability = 1.0e-15", "permeability = -1.0e-15"),
            "flow.rock.permeability",
        ),
        (
            example_config().replace("bulk_modulus = 1.0e10", "bulk_modulus = -1.0"),
            "solid.material.bulk_modulus",
        ),
        // wrong type
        (
            example_config().replace("windows = 24", "windows = \"many\""),
            "windows",
        ),
        // missing key
        (example_config().replace("window = 5.0e-5", ""), "window"),
        // window not a whole number of ticks
        (
            example_config().replace("window = 5.0e-5", "window = 5.00000001e-5"),
            "coupling.window",
        ),
        // a mesh file that is not there
        (
            gmsh_example_config().replace("caprock_plate.msh", "no_such_plate.msh"),
            "flow.mesh.file",
        ),
        // a boundary tag the Gmsh mesh does not have
        (
            gmsh_example_config().replace("tag = \"top\"\nkind", "tag = \"roof\"\nkind"),
            "flow.boundary[1].tag",
        ),
        // wrong type inside a server table: the server names the full key
        (
            example_config().replace("bulk_modulus = 1.0e10", "bulk_modulus = \"stiff\""),
            "solid.material.bulk_modulus",
        ),
        // a coupling plan that has a server feed itself, judged at check time
        (
            format!(
                "{}\n[[coupling.exchange]]\nsource = \"temperature\"\ntarget = \"damage_on_cells\"\n",
                example_config()
            ),
            "`coupling.exchange[0]`: flow-server would feed itself",
        ),
        // a timeout that would overflow the clocks
        (
            example_config().replace("step_timeout = 120.0", "step_timeout = 1.0e20"),
            "coupling.step_timeout",
        ),
        // refused only once the discretization is built (the servers' check builds it):
        // a QoI point outside the mesh, a grip that selects no particle, a horizon
        // longer than the body
        (
            example_config().replace("point = [0.05, 0.025]", "point = [0.5, 0.025]"),
            "flow.qoi[1].point",
        ),
        (
            example_config().replace(
                "region = { x = [0.0, 0.003], y = [0.0, 0.05] }",
                "region = { x = [0.2, 0.3], y = [0.0, 0.05] }",
            ),
            "solid.boundary[0].region",
        ),
        (
            example_config().replace("horizon = 3.015e-3 ", "horizon = 0.3 "),
            "solid.model.horizon",
        ),
        // a missing executable
        (
            format!(
                "{}\n[servers.solid]\nexecutable = \"no/such/solid-server\"\n",
                example_config()
            ),
            "servers.solid.executable",
        ),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let (out, path) = check(text, &format!("check-bad-{i}"));
        let err = stderr(&out);
        assert!(!out.status.success(), "case {i} ({key}) was accepted");
        assert!(
            err.contains(key),
            "case {i}: the error does not name `{key}`:\n{err}"
        );
        assert!(
            err.contains(&path.display().to_string()),
            "case {i}: the error does not name the file:\n{err}"
        );
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    }
}

#[test]
fn a_killed_solid_server_stops_the_run_naming_it() {
    let case = Case::new("kill-solid");
    // two windows done: the run is well under way
    let run = start_long_run(&case, &variant(100_000, ""), 2);
    let orch = run.id();
    let kids = children(orch);
    let solid = kids
        .iter()
        .find(|(_, n)| n == "solid-server")
        .expect("no solid-server child")
        .0;
    let flow = kids
        .iter()
        .find(|(_, n)| n == "flow-server")
        .expect("no flow-server child")
        .0;
    let rows_before = std::fs::read_to_string(case.out().join("qoi.csv"))
        .unwrap()
        .lines()
        .count();
    unsafe { libc::kill(solid as i32, libc::SIGKILL) };
    // bounded, not timed: a run that does not stop fails the test at the limit
    let out = run.finish(Duration::from_secs(20));
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("solid-server"), "{err}");
    assert!(err.contains("SIGKILL"), "{err}");
    assert!(!alive(flow), "flow-server {flow} outlived the run");
    assert!(!alive(solid));
    // Nothing lost: every finished window is still in qoi.csv, and the summary says why it stopped.
    let rows_after = std::fs::read_to_string(case.out().join("qoi.csv"))
        .unwrap()
        .lines()
        .count();
    assert!(rows_after >= rows_before);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(case.out().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "failed");
    assert!(summary["error"].as_str().unwrap().contains("solid-server"));
    assert_eq!(
        summary["windows_completed"].as_u64().unwrap() as usize,
        rows_after - 1
    );

    // The killed run's shared memory does not block the next run, even under the same run id.
    // (--force: the output directory holds the killed run.)
    let again = case.write_config(&variant(2, ""));
    let mut cmd = case.run_command(&again);
    cmd.arg("--force");
    let out = output_within(cmd, Duration::from_secs(300));
    assert!(
        out.status.success(),
        "a rerun after the kill failed:\n{}",
        stderr(&out)
    );
}

#[test]
fn a_server_that_misses_its_step_deadline_stops_the_run() {
    // A stopped (SIGSTOP) solid-server is a hang the step deadline must catch.
    let case = Case::new("deadline");
    let text = variant(100_000, "").replace("step_timeout = 120.0", "step_timeout = 3.0");
    let run = start_long_run(&case, &text, 2);
    let solid = children(run.id())
        .into_iter()
        .find(|(_, n)| n == "solid-server")
        .expect("no solid-server child")
        .0;
    unsafe { libc::kill(solid as i32, libc::SIGSTOP) };
    // the orchestrator kills the stopped server when the deadline fires
    let out = run.finish(Duration::from_secs(300));
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("solid-server did not answer within 3.0 s"),
        "{err}"
    );
    assert!(err.contains("coupling.step_timeout"), "{err}");
}

#[test]
fn a_late_subscriber_receives_both_geometries() {
    let case = Case::new("late-geometry");
    let run = start_long_run(&case, &variant(100_000, ""), 2);
    // opened after the run started: the geometry services kept the samples
    let names = proto::ServiceNames::new(&case.run_id).unwrap();
    let node = proto::channel::create_node("late-probe").unwrap();
    let mut got = Vec::new();
    for role in proto::Role::ALL {
        let reader = proto::channel::GeometryChannel::open(&node, &names, role)
            .unwrap()
            .subscriber()
            .unwrap();
        got.push(reader.receive(Duration::from_secs(30)).unwrap());
    }
    drop(run);
    match &got[0] {
        Some(proto::Geometry::Mesh(m)) => {
            assert_eq!(m.dim, 2);
            assert_eq!(m.points.len(), 2 * 861);
            assert_eq!(m.blocks[0].cells.len(), 4 * 800);
            let tags: Vec<&str> = m.boundaries.iter().map(|b| b.tag.as_str()).collect();
            assert!(
                tags.contains(&"top") && tags.contains(&"bottom"),
                "{tags:?}"
            );
        }
        other => panic!("the flow geometry is {other:?}"),
    }
    match &got[1] {
        Some(proto::Geometry::Particles(p)) => {
            // the variant's 50 x 25 particles
            assert_eq!(p.volumes.len(), 1250);
            assert_eq!(p.positions.len(), 2 * 1250);
            assert_eq!(p.block_ids.len(), 1250);
        }
        other => panic!("the solid geometry is {other:?}"),
    }
}

#[test]
fn check_asks_the_configured_server_build_to_judge_its_table() {
    // A key only a newer solid-server knows: today's build refuses it, naming it...
    let text =
        example_config().replace("[solid.material]\n", "[solid.material]\nfuture_key = 1.0\n");
    assert!(
        text.contains("future_key"),
        "the example's [solid.material] moved"
    );
    let (out, _) = check(&text, "check-future-key");
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("solid-server"), "{err}");
    assert!(err.contains("future_key"), "{err}");
    // ...and a build whose table has that key (here a stand-in that accepts it and
    // otherwise forwards to the real server) is judged by its own code.
    let case = Case::new("check-other-build");
    let real = bin_dir().join("solid-server");
    let other = case.dir.path().join("solid-server-next");
    std::fs::write(
        &other,
        format!(
            "#!/bin/sh\nif [ \"$1\" = check ] && grep -q future_key \"$2\"; then\n  printf 'server = \"solid-server\"\\nbuild_id = \"solid-server next\"\\nprotocol_version = {}\\ndim = 2\\nentities = 5000\\ngives = [\"Damage\", \"Displacement\"]\\ntakes = [\"PressureOnParticles\"]\\n'\n  exit 0\nfi\nexec {} \"$@\"\n",
            proto_version(),
            real.display()
        ),
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&other, std::fs::Permissions::from_mode(0o755)).unwrap();
    let text = format!(
        "{text}\n[servers.solid]\nexecutable = \"{}\"\n",
        other.display()
    );
    let config = case.write_config(&text);
    let mut cmd = orchestrator();
    cmd.arg("check").arg(&config);
    let out = output_within(cmd, Duration::from_secs(60));
    assert!(out.status.success(), "{}", stderr(&out));
    // That build gives no dilatation: a plan that needs it is refused before anything
    // starts, naming the build and what it gives.
    let needs = format!(
        "{text}\n[[coupling.exchange]]\nsource = \"pressure\"\ntarget = \"pressure_on_particles\"\n[[coupling.exchange]]\nsource = \"dilatation\"\ntarget = \"volumetric_strain_on_cells\"\n"
    );
    let (out, _) = check(&needs, "check-other-build-biot");
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("`coupling.exchange[1].source`: no server of this run publishes `dilatation`")
            && err.contains("solid-server (solid-server next) gives damage, displacement"),
        "{err}"
    );
}

#[test]
fn a_server_of_another_protocol_version_is_refused() {
    let case = Case::new("protocol");
    let config = case.write_config(&variant(
        3,
        "[servers.solid]\nargs = [\"--announce-protocol-version\", \"999\"]",
    ));
    let out = case.run(&config);
    let err = stderr(&out);
    assert!(
        !out.status.success(),
        "a version-999 server was accepted:\n{err}"
    );
    assert!(err.contains("solid-server"), "{err}");
    assert!(err.contains("protocol version 999"), "{err}");
    assert!(
        err.contains(&format!("protocol version {}", proto_version())),
        "{err}"
    );
    assert!(
        !case.out().join("qoi.csv").exists(),
        "windows ran with a refused server"
    );
}

fn proto_version() -> u32 {
    proto::PROTOCOL_VERSION
}
