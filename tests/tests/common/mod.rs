//! What the cross-process tests share: finding the built binaries, per-test directories
//! and run ids, bounded waits, and reading a run's outputs.
#![allow(dead_code)] // each test binary uses its own part

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

pub fn bin_dir() -> PathBuf {
    // target/<profile>/deps/<this test> -> target/<profile>
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target dir")
        .to_path_buf()
}

pub fn orchestrator() -> Command {
    let path = bin_dir().join("orchestrator");
    assert!(
        path.exists() && bin_dir().join("flow-server").exists() && bin_dir().join("solid-server").exists(),
        "the binaries are not built in {}: run `cargo build --release` first (scripts/test.sh does)",
        bin_dir().display()
    );
    let mut cmd = Command::new(path);
    cmd.env("RUST_LOG", "warn");
    cmd
}

pub fn configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

pub fn example_config() -> String {
    let path = configs_dir().join("caprock_tension.toml");
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The Gmsh variant of the example, with its mesh path made absolute so the
/// config can be written anywhere.
pub fn gmsh_example_config() -> String {
    let path = configs_dir().join("caprock_tension_gmsh.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mesh = configs_dir().join("meshes/caprock_plate.msh");
    assert!(text.contains("file = \"meshes/caprock_plate.msh\""));
    text.replace(
        "file = \"meshes/caprock_plate.msh\"",
        &format!("file = \"{}\"", mesh.display()),
    )
}

/// Where the example's `[recorder]` section starts (it is the last one).
pub const RECORDER_SECTION: &str =
    "\n# ------------------------------------------------------------------ recorder";

/// The example without its recorder, at twice its particle spacing (and horizon), with
/// `windows` windows and extra TOML appended: the same plate, notch, grips and crack with a
/// quarter of the particles and half the steps, so the tests of the plumbing (recording,
/// restarts, faults, outputs) run 8 times faster than on the example itself. The tests of
/// the example's numbers (gold qoi.csv, Gmsh mesh) use [`example_config`] unchanged.
pub fn variant(windows: u64, extra: &str) -> String {
    // Without the example's recorder: a test that wants one says so in `extra`.
    let text = example_config();
    let text = text
        .split_once(RECORDER_SECTION)
        .map_or(text.as_str(), |(before, _)| before)
        .to_string();
    assert!(
        text.contains("\nwindows = 24\n"),
        "the example's window count moved"
    );
    let text = coarse(&text).replace("\nwindows = 24\n", &format!("\nwindows = {windows}\n"));
    format!("{text}\n{extra}\n")
}

/// `text` (the example or its Gmsh variant) with the solid lattice at twice the spacing
/// and horizon (m = 3.015 kept).
pub fn coarse(text: &str) -> String {
    for line in ["\nspacing = 1.0e-3 ", "\nhorizon = 3.015e-3 "] {
        assert!(text.contains(line), "the example's {line:?} moved");
    }
    text.replace("\nspacing = 1.0e-3 ", "\nspacing = 2.0e-3 ")
        .replace("\nhorizon = 3.015e-3 ", "\nhorizon = 6.03e-3 ")
}

/// `text` without the tables of one server (`"flow"` or `"solid"`): every `[key...]` and
/// `[[key...]]` table and the lines under it, up to the next table of another key.
pub fn without_server(text: &str, key: &str) -> String {
    let mut kept = Vec::new();
    let mut skipping = false;
    for line in text.lines() {
        let header = line.trim_start().trim_start_matches('[');
        if line.trim_start().starts_with('[') {
            skipping =
                header.starts_with(&format!("{key}.")) || header.starts_with(&format!("{key}]"));
        }
        if !skipping {
            kept.push(line);
        }
    }
    kept.join("\n") + "\n"
}

pub struct Case {
    pub dir: tempfile::TempDir,
    pub run_id: String,
}

impl Case {
    pub fn new(name: &str) -> Self {
        Self {
            dir: tempfile::Builder::new()
                .prefix(&format!("continua-{name}-"))
                .tempdir()
                .unwrap(),
            run_id: format!("test-{name}-{}", std::process::id()),
        }
    }
    pub fn write_config(&self, text: &str) -> PathBuf {
        let p = self.dir.path().join("run.toml");
        std::fs::write(&p, text).unwrap();
        p
    }
    pub fn out(&self) -> PathBuf {
        self.dir.path().join("out")
    }
    pub fn run_command(&self, config: &Path) -> Command {
        let mut cmd = orchestrator();
        cmd.arg("run")
            .arg(config)
            .arg("--out")
            .arg(self.out())
            .arg("--run-id")
            .arg(&self.run_id)
            .arg("--no-progress");
        cmd
    }
    pub fn run(&self, config: &Path) -> Output {
        output_within(self.run_command(config), Duration::from_secs(300))
    }
}

/// Runs `cmd` to completion, failing the test if it takes longer than `limit`.
pub fn output_within(mut cmd: Command, limit: Duration) -> Output {
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_with_limit(child, limit)
}

pub fn wait_with_limit(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "still running after {limit:?}; stderr:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// qoi.csv as column name -> values.
pub fn read_qoi(dir: &Path) -> (Vec<String>, HashMap<String, Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("qoi.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let mut cols: HashMap<String, Vec<f64>> = HashMap::new();
    for line in lines {
        for (h, v) in header.iter().zip(line.split(',')) {
            cols.entry(h.clone()).or_default().push(v.parse().unwrap());
        }
    }
    (header, cols)
}

/// The run's `summary.json` in output directory `dir`.
pub fn summary(dir: &Path) -> serde_json::Value {
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Children of `pid`, with their process names.
pub fn children(pid: u32) -> Vec<(u32, String)> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let Some(close) = stat.rfind(')') else {
            continue;
        };
        let comm = stat[stat.find('(').unwrap() + 1..close].to_string();
        let ppid: u32 = stat[close + 2..]
            .split_whitespace()
            .nth(1)
            .unwrap()
            .parse()
            .unwrap();
        if ppid == pid {
            found.push((child, comm));
        }
    }
    found
}

pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat[stat.rfind(')').unwrap() + 2..].starts_with('Z'),
        Err(_) => false,
    }
}

/// A running orchestrator that is killed (with its servers, by their parent-death signal)
/// if the test panics before it waits for it.
pub struct RunningRun(pub Option<Child>);

impl RunningRun {
    pub fn id(&self) -> u32 {
        self.0.as_ref().expect("running").id()
    }
    /// Waits for the run to end (bounded by `limit`).
    pub fn finish(mut self, limit: Duration) -> Output {
        wait_with_limit(self.0.take().expect("running"), limit)
    }
}

impl Drop for RunningRun {
    fn drop(&mut self) {
        if let Some(mut child) = self.0.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Starts a long run and waits until `rows` windows are in its qoi.csv.
pub fn start_long_run(case: &Case, text: &str, rows: usize) -> RunningRun {
    let config = case.write_config(text);
    let mut run = RunningRun(Some(
        case.run_command(&config)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    ));
    let start = Instant::now();
    loop {
        let done = std::fs::read_to_string(case.out().join("qoi.csv"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0);
        if done >= rows {
            return run;
        }
        let child = run.0.as_mut().expect("running");
        if start.elapsed() > Duration::from_secs(120) || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            let out = run.finish(Duration::from_secs(10));
            panic!("the run never got going:\n{}", stderr(&out));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
