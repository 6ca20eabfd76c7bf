//! Cross-process tests of the recorder: the real `orchestrator`, servers and `recorder`
//! binaries, each test on its own run id.

mod common;

use common::*;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use proto::Role;

fn recorder_bin() -> Command {
    let mut cmd = Command::new(bin_dir().join("recorder"));
    cmd.env("RUST_LOG", "info");
    cmd
}

/// A process whose stderr lines are collected by a thread; killed if the test panics.
struct Watched {
    child: Option<Child>,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Watched {
    fn spawn(mut cmd: Command) -> Self {
        let mut child = cmd
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let err = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Self {
            child: Some(child),
            lines,
            seen: Vec::new(),
        }
    }
    fn pid(&self) -> u32 {
        self.child.as_ref().unwrap().id()
    }
    /// Waits (bounded) until `n` lines contain `pattern`; returns them.
    fn wait_for(&mut self, pattern: &str, n: usize, limit: Duration) -> Vec<String> {
        let start = Instant::now();
        loop {
            let hits: Vec<String> = self
                .seen
                .iter()
                .filter(|l| l.contains(pattern))
                .cloned()
                .collect();
            if hits.len() >= n {
                return hits;
            }
            match self.lines.recv_timeout(Duration::from_millis(50)) {
                Ok(line) => self.seen.push(line),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    panic!(
                        "exited before {n} lines with {pattern:?}:\n{}",
                        self.seen.join("\n")
                    )
                }
            }
            if start.elapsed() > limit {
                panic!(
                    "no {n} lines with {pattern:?} within {limit:?}:\n{}",
                    self.seen.join("\n")
                );
            }
        }
    }
    /// Waits (bounded) for the exit; returns success and every stderr line.
    fn finish(mut self, limit: Duration) -> (bool, String) {
        let mut child = self.child.take().unwrap();
        let start = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if start.elapsed() > limit {
                let _ = child.kill();
                let _ = child.wait();
                panic!("still running after {limit:?}:\n{}", self.seen.join("\n"));
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        // the reader thread ends with the pipe
        while let Ok(line) = self.lines.recv_timeout(Duration::from_secs(5)) {
            self.seen.push(line);
        }
        (status.success(), self.seen.join("\n"))
    }
}

impl Drop for Watched {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// `recorder attach RUN_ID --out CASE/rec`: the recorder and its directory.
fn attach(case: &Case) -> (Watched, PathBuf) {
    let rec_dir = case.dir.path().join("rec");
    let mut cmd = recorder_bin();
    cmd.arg("attach")
        .arg(&case.run_id)
        .arg("--out")
        .arg(&rec_dir);
    (Watched::spawn(cmd), rec_dir)
}

fn windows_logged(lines: &[String]) -> Vec<u64> {
    lines
        .iter()
        .filter_map(|l| l.split("recorded window ").nth(1))
        .filter_map(|w| w.split_whitespace().next()?.parse().ok())
        .collect()
}

fn h5dump_reads(file: &Path) {
    let out = Command::new("h5dump")
        .arg("-H")
        .arg(file)
        .output()
        .expect("h5dump (hdf5-tools; scripts/install-system-deps.sh installs it)");
    assert!(
        out.status.success(),
        "h5dump cannot read {}: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn run_watched(case: &Case, config: &Path, extra: &[&str]) -> Watched {
    let mut cmd = case.run_command(config);
    cmd.args(extra);
    cmd.env("RUST_LOG", "warn,recorder=info,orchestrator=info");
    Watched::spawn(cmd)
}

#[test]
fn a_recorder_attached_halfway_receives_the_geometry_and_every_later_record() {
    let case = Case::new("rec-attach");
    let windows = 60;
    let run = start_long_run(&case, &variant(windows, ""), 10);
    let (recorder, rec_dir) = attach(&case);
    let out = run.finish(Duration::from_secs(300));
    assert!(out.status.success(), "{}", stderr(&out));
    let (ok, log) = recorder.finish(Duration::from_secs(60));
    assert!(ok, "the recorder failed:\n{log}");
    let file = rec_dir.join("fields.h5");
    h5dump_reads(&file);
    let recorded = recorder::read::record_windows(&file).unwrap();
    let first = recorded[0];
    assert!(
        first >= 10,
        "recorded from window {first}, before it attached"
    );
    assert_eq!(
        recorded,
        (first..=windows).collect::<Vec<_>>(),
        "every window after attaching is recorded"
    );
    // both geometries
    let proto::Geometry::Mesh(mesh) = recorder::read::read_geometry(&file, Role::Flow).unwrap()
    else {
        panic!("the flow geometry is not a mesh")
    };
    let disc = &summary(&case.out())["discretization"];
    assert_eq!(
        mesh.points.len() / 2,
        disc["nodes"].as_u64().unwrap() as usize
    );
    let proto::Geometry::Particles(p) = recorder::read::read_geometry(&file, Role::Solid).unwrap()
    else {
        panic!("the solid geometry is not particles")
    };
    assert_eq!(
        p.volumes.len(),
        disc["particles"].as_u64().unwrap() as usize
    );
    // the QoI series of the whole run, also the windows before it attached
    let (columns, rows) = recorder::read::qoi_table(&file).unwrap();
    assert!(columns.iter().any(|c| c.name == "flow.flux_top"));
    assert_eq!(
        rows.iter().map(|r| r.window).collect::<Vec<_>>(),
        (1..=windows).collect::<Vec<_>>()
    );
    let (window, _, fields) = recorder::read::last_record(&file).unwrap().unwrap();
    assert_eq!(window, windows);
    for (role, name) in [
        (Role::Flow, "pressure"),
        (Role::Flow, "permeability"),
        (Role::Flow, "darcy_velocity"),
        (Role::Solid, "displacement"),
        (Role::Solid, "velocity"),
        (Role::Solid, "damage"),
        (Role::Solid, "dilatation"),
    ] {
        assert!(
            fields.iter().any(|(r, f)| *r == role && f.name == name),
            "no {role} {name} in the record"
        );
    }
    assert!(rec_dir.join("fields.xdmf").is_file());
}

#[test]
fn a_killed_recorder_leaves_every_finished_record_and_the_run_goes_on() {
    let case = Case::new("rec-kill");
    let run = start_long_run(&case, &variant(100_000, ""), 2);
    let (mut recorder, rec_dir) = attach(&case);
    recorder.wait_for("recorded window", 5, Duration::from_secs(120));
    // SAFETY: kill has no memory preconditions.
    unsafe { libc::kill(recorder.pid() as i32, libc::SIGKILL) };
    let (ok, log) = recorder.finish(Duration::from_secs(20));
    assert!(!ok);
    let logged = windows_logged(&log.lines().map(str::to_string).collect::<Vec<_>>());
    assert!(logged.len() >= 5);
    // The run is not disturbed: it goes on past the kill.
    let rows = || {
        std::fs::read_to_string(case.out().join("qoi.csv"))
            .unwrap()
            .lines()
            .count()
    };
    let at_kill = rows();
    let start = Instant::now();
    while rows() < at_kill + 3 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the run stalled after the recorder was killed"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(run);
    let file = rec_dir.join("fields.h5");
    h5dump_reads(&file);
    let recorded = recorder::read::record_windows(&file).unwrap();
    for w in &logged {
        assert!(
            recorded.contains(w),
            "window {w} was reported stored but is not in the file ({recorded:?})"
        );
    }
}

#[test]
fn a_configured_recorder_that_dies_stops_the_run_naming_it() {
    let case = Case::new("rec-owned-dies");
    let config = case.write_config(&variant(100_000, "[recorder]\n"));
    let mut run = run_watched(&case, &config, &[]);
    run.wait_for("recorded window", 3, Duration::from_secs(120));
    let recorder = children(run.pid())
        .into_iter()
        .find(|(_, name)| name == "recorder")
        .expect("the orchestrator started no recorder")
        .0;
    // SAFETY: kill has no memory preconditions.
    unsafe { libc::kill(recorder as i32, libc::SIGKILL) };
    let (ok, log) = run.finish(Duration::from_secs(60));
    assert!(!ok, "the run went on without its recorder");
    assert!(log.contains("recorder") && log.contains("SIGKILL"), "{log}");
    let s = summary(&case.out());
    assert_eq!(s["status"], "failed");
    assert!(s["error"].as_str().unwrap().contains("recorder"));
    h5dump_reads(&case.out().join("fields.h5"));
}

#[test]
fn a_run_restarted_from_a_checkpoint_ends_bit_identical() {
    let windows = 16;
    let text = variant(windows, "[recorder]\ncheckpoint_every = 4\n");
    // The uninterrupted run.
    let whole = Case::new("rec-whole");
    let config = whole.write_config(&text);
    let out = whole.run(&config);
    assert!(out.status.success(), "{}", stderr(&out));
    // The same run, killed after its first checkpoint...
    let broken = Case::new("rec-broken");
    let config = broken.write_config(&text);
    let mut run = run_watched(&broken, &config, &[]);
    run.wait_for("checkpoint=true", 1, Duration::from_secs(120));
    let recorder = children(run.pid())
        .into_iter()
        .find(|(_, name)| name == "recorder")
        .map(|(pid, _)| pid);
    // SAFETY: kill has no memory preconditions.
    unsafe { libc::kill(run.pid() as i32, libc::SIGKILL) };
    let _ = run.finish(Duration::from_secs(20));
    // ...whose recorder finishes its record and leaves on the parent-death signal.
    if let Some(pid) = recorder {
        let start = Instant::now();
        while alive(pid) {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "the recorder outlived its run"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    // ...and restarted from its last checkpoint.
    let resumed = Case::new("rec-resumed");
    let mut cmd = resumed.run_command(&config);
    cmd.arg("--restart").arg(broken.out());
    let out = output_within(cmd, Duration::from_secs(300));
    assert!(out.status.success(), "{}", stderr(&out));
    let from = summary(&resumed.out())["restarted_from"].as_u64().unwrap();
    // Restarting into the directory it restarts from would overwrite the checkpoints.
    let mut cmd = broken.run_command(&config);
    cmd.arg("--restart").arg(broken.out());
    let out = output_within(cmd, Duration::from_secs(60));
    assert!(!out.status.success());
    assert!(stderr(&out).contains("would overwrite"), "{}", stderr(&out));
    assert!(recorder::read::last_checkpoint(&broken.out().join("fields.h5")).is_ok());
    assert!(
        from >= 4 && from.is_multiple_of(4),
        "restarted from window {from}"
    );
    let csv = |c: &Case| std::fs::read_to_string(c.out().join("qoi.csv")).unwrap();
    assert_eq!(
        csv(&resumed),
        csv(&whole),
        "qoi.csv differs after the restart"
    );
    // Every record after the restart equals the uninterrupted run's, bit for bit.
    let (a, b) = (
        whole.out().join("fields.h5"),
        resumed.out().join("fields.h5"),
    );
    let resumed_windows = recorder::read::record_windows(&b).unwrap();
    assert_eq!(resumed_windows, (from..=windows).collect::<Vec<_>>());
    for w in resumed_windows {
        let fa = recorder::read::record(&a, w).unwrap();
        let fb = recorder::read::record(&b, w).unwrap();
        assert_eq!(fa.len(), fb.len());
        for ((ra, x), (rb, y)) in fa.iter().zip(&fb) {
            assert_eq!((ra, &x.name), (rb, &y.name));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&x.values),
                bits(&y.values),
                "{ra} {} of window {w}",
                x.name
            );
        }
    }
}

#[test]
fn a_run_without_a_recorder_writes_no_record() {
    use proto::channel::{self, RecordChannel, RecordSource};
    let case = Case::new("rec-none");
    let run = start_long_run(&case, &variant(30, ""), 1);
    // A silent probe on the record services (it never attaches): nothing may arrive.
    let names = proto::ServiceNames::new(&case.run_id).unwrap();
    let node = channel::create_node("record-probe").unwrap();
    let readers: Vec<_> = [
        RecordSource::Server(Role::Flow),
        RecordSource::Server(Role::Solid),
        RecordSource::Run,
    ]
    .into_iter()
    .map(|s| {
        RecordChannel::open(&node, &names, s)
            .unwrap()
            .reader()
            .unwrap()
    })
    .collect();
    let mut run = run;
    let out = loop {
        for r in &readers {
            let got = r.try_receive::<proto::ServerRecord>();
            assert!(
                matches!(got, Ok(None)),
                "a record sample arrived with no recorder attached"
            );
        }
        if run.0.as_mut().unwrap().try_wait().unwrap().is_some() {
            break run.finish(Duration::from_secs(10));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    assert!(out.status.success(), "{}", stderr(&out));
    let s = summary(&case.out());
    assert_eq!(s["recording"]["records"], 0);
    assert_eq!(s["recording"]["values"], 0);
    assert!(!case.out().join("fields.h5").exists());
    // Its field maps come from the last exchanged fields instead.
    let plots = s["plots"].as_array().unwrap();
    for map in ["map_damage.png", "map_pressure.png"] {
        assert!(plots.iter().any(|p| p == map), "{map} not in {plots:?}");
        assert!(case.out().join(map).is_file());
    }
}

#[test]
fn a_stopped_recorder_holds_the_run_back_and_loses_nothing() {
    let case = Case::new("rec-slow");
    let windows = 40;
    let run = start_long_run(&case, &variant(windows, ""), 1);
    let (mut recorder, rec_dir) = attach(&case);
    recorder.wait_for("recorded window", 2, Duration::from_secs(120));
    // SAFETY: kill has no memory preconditions.
    unsafe { libc::kill(recorder.pid() as i32, libc::SIGSTOP) };
    let rows = || {
        std::fs::read_to_string(case.out().join("qoi.csv"))
            .unwrap()
            .lines()
            .count()
    };
    // The run stops a few windows later, waiting for the recorder (bounded wait: the
    // row count stays put while the recorder is stopped).
    let mut last = rows();
    let mut same = 0;
    let start = Instant::now();
    while same < 50 {
        std::thread::sleep(Duration::from_millis(40));
        let now = rows();
        if now == last {
            same += 1;
        } else {
            same = 0;
            last = now;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the run never waited"
        );
    }
    assert!(
        last < windows as usize + 1,
        "the run finished without its recorder"
    );
    // SAFETY: as above.
    unsafe { libc::kill(recorder.pid() as i32, libc::SIGCONT) };
    let out = run.finish(Duration::from_secs(300));
    assert!(out.status.success(), "{}", stderr(&out));
    let (ok, log) = recorder.finish(Duration::from_secs(60));
    assert!(ok, "{log}");
    let recorded = recorder::read::record_windows(&rec_dir.join("fields.h5")).unwrap();
    let first = recorded[0];
    assert_eq!(
        recorded,
        (first..=windows).collect::<Vec<_>>(),
        "a record was lost"
    );
}

#[test]
fn bad_recorder_input_is_refused_with_a_clear_message() {
    // attaching to a run that does not exist
    let out = recorder_bin()
        .arg("attach")
        .arg("no-such-run-4711")
        .arg("--out")
        .arg(std::env::temp_dir().join("continua-never"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("no run `no-such-run-4711`"),
        "{}",
        stderr(&out)
    );
    // a bad [recorder] key, named
    let case = Case::new("rec-bad");
    let config = case.write_config(&variant(2, "[recorder]\nevery = 0\n"));
    let out = case.run(&config);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("recorder.every"), "{}", stderr(&out));
    let config = case.write_config(&variant(2, "[recorder]\neverry = 2\n"));
    let out = case.run(&config);
    assert!(stderr(&out).contains("everry"), "{}", stderr(&out));
    // a restart from a directory with no recorder file
    let config = case.write_config(&variant(2, ""));
    let empty: PathBuf = case.dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let mut cmd = case.run_command(&config);
    cmd.arg("--restart").arg(&empty);
    let out = output_within(cmd, Duration::from_secs(60));
    assert!(!out.status.success());
    assert!(stderr(&out).contains("fields.h5"), "{}", stderr(&out));
}

#[test]
fn a_server_build_that_cannot_record_is_not_asked() {
    // A swapped solid build without the `record` capability: the run records the flow's
    // fields only, and completes.
    let case = Case::new("rec-no-cap");
    let config = case.write_config(&variant(
        3,
        "[servers.solid]\nargs = [\"--withhold-capability\", \"record\"]\n\n[recorder]\n",
    ));
    let out = case.run(&config);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("cannot record"), "{}", stderr(&out));
    let (window, _, fields) = recorder::read::last_record(&case.out().join("fields.h5"))
        .unwrap()
        .unwrap();
    assert_eq!(window, 3);
    assert!(fields
        .iter()
        .any(|(r, f)| *r == Role::Flow && f.name == "pressure"));
    assert!(
        fields.iter().all(|(r, _)| *r == Role::Flow),
        "the solid was asked"
    );
    let s = summary(&case.out());
    assert_eq!(s["recording"]["records"], 4);
}
