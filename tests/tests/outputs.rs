//! What a newcomer sees of a run (issue 11): an output directory of an earlier run is
//! refused unless `--force`, a log piped to a file holds no escape codes and shows
//! progress, qoi.csv writes exact times and integer counts, and summary.json says what
//! ran (times, build ids beside content hashes, the config and its hash, threads).
//! Each test starts the real binaries with its own run id and directory.

mod common;

use std::time::Duration;

use common::*;

/// `orchestrator FLAGS run CONFIG --out OUT --run-id ID`: `Case::run_command` without its
/// `--no-progress`.
fn run_with_progress(
    flags: &[&str],
    case: &Case,
    config: &std::path::Path,
) -> std::process::Command {
    let mut cmd = orchestrator();
    cmd.args(flags)
        .arg("run")
        .arg(config)
        .arg("--out")
        .arg(case.out())
        .arg("--run-id")
        .arg(&case.run_id);
    cmd
}

#[test]
fn a_used_output_directory_is_refused_unless_forced() {
    let case = Case::new("out-used");
    let config = case.write_config(&variant(2, ""));
    let first = case.run(&config);
    assert!(first.status.success(), "{}", stderr(&first));
    let before = std::fs::read_to_string(case.out().join("qoi.csv")).unwrap();

    let again = case.run(&config);
    assert!(
        !again.status.success(),
        "a rerun into a used --out was accepted"
    );
    let err = stderr(&again);
    assert!(
        err.contains(&case.out().display().to_string())
            && err.contains("earlier run")
            && err.contains("--force"),
        "the refusal does not name the directory and the way out:\n{err}"
    );
    // Nothing of the earlier run was touched, and no server was started.
    assert_eq!(
        std::fs::read_to_string(case.out().join("qoi.csv")).unwrap(),
        before
    );

    let mut forced = case.run_command(&config);
    forced.arg("--force");
    let forced = output_within(forced, Duration::from_secs(300));
    assert!(forced.status.success(), "{}", stderr(&forced));
    assert_eq!(
        std::fs::read_to_string(case.out().join("qoi.csv")).unwrap(),
        before,
        "the forced rerun of the same config gives other numbers"
    );
}

#[test]
fn a_piped_log_has_no_escape_codes_and_shows_progress() {
    let case = Case::new("out-piped");
    let config = case.write_config(&variant(3, ""));
    let mut cmd = run_with_progress(&[], &case, &config);
    cmd.env("RUST_LOG", "info").env_remove("NO_COLOR");
    // stdout and stderr are pipes here, as in a batch job writing to a log file.
    let out = output_within(cmd, Duration::from_secs(300));
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    let all = format!("{}{err}", String::from_utf8_lossy(&out.stdout));
    assert!(
        !all.contains('\u{1b}'),
        "escape codes in a piped log:\n{all}"
    );
    // The last window's progress line always shows (others every few seconds).
    assert!(
        err.contains("window 3/3, t = 1.5e-4 s,") && err.contains("elapsed"),
        "no plain progress line:\n{err}"
    );

    // -q: warnings and errors only, no progress.
    let quiet_case = Case::new("out-quiet");
    let config = quiet_case.write_config(&variant(1, ""));
    let mut cmd = run_with_progress(&["-q"], &quiet_case, &config);
    cmd.env_remove("RUST_LOG");
    let out = output_within(cmd, Duration::from_secs(300));
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(
        !err.contains(" INFO ") && !err.contains("window 1/1"),
        "-q still logs progress or info:\n{err}"
    );
}

#[test]
fn qoi_csv_has_exact_times_and_integer_counts() {
    let case = Case::new("out-csv");
    // 21 windows of 5e-5 s: 21 * 5e-5 in f64 prints 1.0500000000000002e-3.
    let config = case.write_config(&variant(21, ""));
    let out = case.run(&config);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = std::fs::read_to_string(case.out().join("qoi.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let broken = header
        .iter()
        .position(|h| h.starts_with("solid.broken_bonds"))
        .expect("a broken-bonds column");
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 21);
    assert_eq!(rows[20][1], "1.05e-3");
    for (i, row) in rows.iter().enumerate() {
        let w = (i + 1) as f64;
        let t = row[1];
        // w × 5e-5 s has at most three significant digits (5w ≤ 105): no float noise.
        let (mantissa, _) = t.split_once('e').unwrap();
        let digits = mantissa.chars().filter(char::is_ascii_digit).count();
        assert!(
            digits <= 3,
            "window {w}: time {t} is not the short exact form"
        );
        assert!(
            (t.parse::<f64>().unwrap() - w * 5e-5).abs() < 1e-18,
            "window {w}: {t}"
        );
        assert!(
            row[broken].parse::<u64>().is_ok(),
            "window {w}: broken bonds {} is not an integer",
            row[broken]
        );
    }
}

#[test]
fn summary_json_says_what_ran() {
    let case = Case::new("out-provenance");
    let text = variant(1, "");
    let config = case.write_config(&text);
    let mut cmd = case.run_command(&config);
    cmd.env("RAYON_NUM_THREADS", "1");
    let out = output_within(cmd, Duration::from_secs(300));
    assert!(out.status.success(), "{}", stderr(&out));
    let s = summary(&case.out());
    let utc = |k: &str| {
        let v = s[k].as_str().unwrap_or_else(|| panic!("{k} missing"));
        assert!(
            v.len() == 20 && v.ends_with('Z') && v.as_bytes()[10] == b'T',
            "{k}: {v}"
        );
        v.to_string()
    };
    assert!(utc("started_at") <= utc("ended_at"));
    let hex64 = |v: &serde_json::Value| {
        let h = v.as_str().unwrap_or_default();
        h.len() == 64 && h.bytes().all(|b| b.is_ascii_hexdigit())
    };
    // The config: a copy beside the summary, and the hash of its bytes.
    let copy = std::fs::read_to_string(case.out().join("config.toml")).unwrap();
    assert_eq!(copy, text);
    assert!(hex64(&s["config_sha256"]), "{}", s["config_sha256"]);
    // Every binary: build id beside the hash of its bytes.
    let orch = &s["orchestrator"];
    assert!(orch["build_id"]
        .as_str()
        .unwrap()
        .starts_with("orchestrator "));
    assert!(hex64(&orch["sha256"]), "{orch}");
    let servers = s["servers"].as_array().unwrap();
    assert_eq!(servers.len(), 2);
    for server in servers {
        assert!(hex64(&server["sha256"]), "{server}");
        assert_ne!(server["sha256"], orch["sha256"]);
    }
    assert_eq!(s["threads_per_server"], 1);
    assert_eq!(s["threads_source"], "RAYON_NUM_THREADS");
}

#[test]
fn a_modified_copy_of_a_server_keeps_its_build_id_and_gets_another_hash() {
    // A copy of the solid-server binary with one byte appended: the build id (which names
    // only the source revision) stays, the content hash tells the two apart.
    let case = Case::new("out-copied");
    let copy = case.dir.path().join("solid-server-copy");
    let mut bytes = std::fs::read(bin_dir().join("solid-server")).unwrap();
    bytes.push(0);
    std::fs::write(&copy, &bytes).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&copy, std::fs::Permissions::from_mode(0o755)).unwrap();
    let text = format!(
        "{}\n[servers.solid]\nexecutable = \"{}\"\n",
        variant(1, ""),
        copy.display()
    );
    let copied = solid_server_of_a_run(&case, &text);
    let original = solid_server_of_a_run(&Case::new("out-copied-ref"), &variant(1, ""));
    assert_eq!(copied["build_id"], original["build_id"]);
    assert_ne!(copied["sha256"], original["sha256"]);
}

/// Runs `text` in `case` and returns the solid-server's entry of its summary.json.
fn solid_server_of_a_run(case: &Case, text: &str) -> serde_json::Value {
    let config = case.write_config(text);
    let out = case.run(&config);
    assert!(out.status.success(), "{}", stderr(&out));
    summary(&case.out())["servers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["role"] == "solid-server")
        .expect("a solid-server entry")
        .clone()
}
