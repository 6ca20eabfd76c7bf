//! `coupling-bench`: what coupling costs beside the servers' own work, as tables.
//!
//! 1. **Exchange** per window, for 10^4, 10^5 and 10^6 values: a 2D quad mesh with about N
//!    nodes and a lattice of N particles. `write`: copying N f64 into a buffer (the cost
//!    of writing the values at all); `map`: the orchestrator's nodal → particle
//!    interpolation into a buffer (`NodalToParticles`, what a route computes) and reading
//!    them through; `publish + map + receive`: the same values mapped straight into an
//!    iceoryx2 shared-memory sample (`FieldWriter::publish_from_fn`), published, received
//!    by a subscriber of the same kind a server holds and read through. `beyond map` =
//!    that minus `map`: what the IPC adds to computing the values. The three are timed in
//!    turn in every repetition; the minimum of each is reported. Then the one-off cost: point
//!    location and operator assembly of both mappings (`build`).
//! 2. **Examples**: each `configs/*.toml` run by the orchestrator; the coupling's share
//!    of the wall time, from `summary.json` (`timing.exchange_seconds`: the coupling
//!    loop's wall time minus the servers' compute; it holds the messages, the maps,
//!    commits and restores).
//! 3. **Schemes**: the caprock example, a variant whose flow mesh is 10 times finer in
//!    each direction, and a balanced variant (solid at twice the spacing, flow on 600 ×
//!    300 cells: about the same work each), under `staggered` and `parallel`, wall time
//!    of the coupling loop; the balanced one also with one rayon thread per server.
//! 4. **Set-up at scale**: the caprock plate with a 1000 × 1000 FE mesh (1.0e6 nodes)
//!    and a 1420 × 710 lattice (1.01e6 particles, the 10^6): `orchestrator check` (both servers
//!    build their models to judge their tables) and the run's set-up until its first
//!    window (`timing.setup_seconds`), with the servers' and the mappings' steps from the
//!    log.
//!
//! Run it through `scripts/bench-coupling.sh`, which builds everything first.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use mesh::{generate, CellKind, PointLocator};
use orchestrator::mapping::{CellsFromParticles, Located, NodalToParticles};
use proto::channel::{self, Expect, FieldChannel, Stamp};
use proto::{FieldId, ServiceNames};

#[derive(Parser)]
#[command(
    about = "What coupling costs: exchange per window, share of wall time, schemes, set-up at scale"
)]
struct Args {
    /// Values per exchange, one case each.
    #[arg(long, value_delimiter = ',', default_value = "10000,100000,1000000")]
    values: Vec<usize>,
    /// Repetitions per exchange case (the minimum is reported).
    #[arg(long, default_value_t = 30)]
    reps: usize,
    /// Skip the runs of the examples, the schemes and the set-up at scale.
    #[arg(long)]
    exchange_only: bool,
}

fn min_time(reps: usize, mut f: impl FnMut()) -> f64 {
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn exchange(n: usize, reps: usize, run_id: &str) -> Result<String> {
    // About n nodes: a square mesh of (m+1)^2 nodes, and n particles on a lattice.
    let m = ((n as f64).sqrt() - 1.0).round().max(1.0) as usize;
    let mesh = generate::rectangle([0.0, 1.0], [0.0, 1.0], m, m, CellKind::Quad4)?;
    let side = (n as f64).sqrt().round() as usize;
    let h = 1.0 / side as f64;
    let mut positions = Vec::with_capacity(2 * side * side);
    for j in 0..side {
        for i in 0..side {
            positions.push((i as f64 + 0.5) * h);
            positions.push((j as f64 + 0.5) * h);
        }
    }
    let volumes = vec![h * h; side * side];
    let particles = volumes.len();
    let t = Instant::now();
    let locator = PointLocator::new(&mesh);
    let located = Located::new(&locator, &positions);
    let to_particles = NodalToParticles::build(&mesh, &located, 0.0);
    let to_cells = CellsFromParticles::build(&mesh, &located, &positions, &volumes)?;
    let build = t.elapsed().as_secs_f64();
    assert_eq!(to_cells.targets(), mesh.num_cells());
    let nodal: Vec<f64> = (0..mesh.num_nodes()).map(|i| mesh.point(i)[0]).collect();
    let source: Vec<f64> = (0..particles).map(|i| i as f64).collect();
    let mut buffer = vec![0.0; particles];
    let names = ServiceNames::new(run_id)?;
    let node = channel::create_node(&names.orchestrator_node())?;
    let field = FieldChannel::create(&node, &names, FieldId::PressureOnParticles)?;
    let writer = field.writer(particles, 1)?;
    let reader = field.reader()?;
    let mut window = 0u64;
    let mut checksum = 0.0;
    // Every value read through, as a server does (8 lanes, so the sum is not one chain).
    let touch = |v: &[f64]| -> f64 {
        v.chunks_exact(8)
            .fold([0.0; 8], |mut a, c| {
                for k in 0..8 {
                    a[k] += c[k];
                }
                a
            })
            .iter()
            .sum()
    };
    // The three measured in turn in each repetition, so they see the same machine state.
    let (mut write, mut map, mut ipc) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for _ in 0..reps {
        write = write.min(min_time(1, || {
            buffer.copy_from_slice(&source);
            std::hint::black_box(&buffer);
        }));
        map = map.min(min_time(1, || {
            for (i, b) in buffer.iter_mut().enumerate() {
                *b = to_particles.value(&nodal, i);
            }
            checksum += touch(&buffer);
        }));
        ipc = ipc.min(min_time(1, || {
            window += 1;
            let stamp = Stamp {
                window,
                iteration: 0,
                tick: window,
                time: window as f64,
            };
            writer
                .publish_from_fn(stamp, particles, |i| to_particles.value(&nodal, i))
                .expect("publish");
            let sample = reader
                .read(Expect {
                    window,
                    iteration: 0,
                    len: Some(particles),
                })
                .expect("receive");
            checksum += touch(sample.payload());
        }));
    }
    std::hint::black_box(checksum);
    let ms = |s: f64| s * 1e3;
    Ok(format!(
        "| {particles:>9} | {:>9} | {:>8.3} | {:>8.3} | {:>10.3} | {:>8.3} | {:>9.1} |",
        mesh.num_nodes(),
        ms(write),
        ms(map),
        ms(ipc),
        ms(ipc - map),
        ms(build),
    ))
}

fn orchestrator_exe() -> PathBuf {
    let exe = std::env::current_exe().expect("own path");
    exe.with_file_name("orchestrator")
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs `config_text` (written beside the configs so relative paths hold) and returns
/// its summary.json and wall time.
fn run(name: &str, config_text: &str, dir: &Path) -> Result<(serde_json::Value, f64)> {
    run_with(name, config_text, dir, None)
}

/// [`run`] with `threads` rayon threads in each server (`None`: their default).
fn run_with(
    name: &str,
    config_text: &str,
    dir: &Path,
    threads: Option<usize>,
) -> Result<(serde_json::Value, f64)> {
    let config = workspace()
        .join("configs")
        .join(format!(".bench-{name}.toml"));
    std::fs::write(&config, config_text)?;
    let out = dir.join(name);
    let t = Instant::now();
    let mut cmd = Command::new(orchestrator_exe());
    if let Some(n) = threads {
        cmd.env("RAYON_NUM_THREADS", n.to_string());
    }
    let status = cmd
        .arg("run")
        .arg("--no-progress")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .arg("--run-id")
        .arg(format!("bench-{name}-{}", std::process::id()))
        .env("RUST_LOG", "error")
        .stdout(std::process::Stdio::null())
        .status();
    let wall = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&config);
    if !status?.success() {
        bail!("{name}: the run failed");
    }
    let summary = std::fs::read_to_string(out.join("summary.json"))?;
    Ok((serde_json::from_str(&summary)?, wall))
}

fn timing(s: &serde_json::Value, key: &str) -> f64 {
    s["timing"][key].as_f64().unwrap_or(f64::NAN)
}

fn examples(dir: &Path) -> Result<()> {
    println!("\n## Examples: the coupling's share of the wall time\n");
    println!(
        "Exchange / run: against the run's wall time (start to exit: what a user waits for, \
         the target's measure); exchange / loop: against the coupling loop alone (stricter: \
         a run of one short window is mostly its wake-ups).\n"
    );
    println!("| config | windows | run wall s | coupling loop s | servers' compute s | exchange s | exchange / run | exchange / loop |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut configs: Vec<PathBuf> = std::fs::read_dir(workspace().join("configs"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect();
    configs.sort();
    for path in configs {
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let text = std::fs::read_to_string(&path)?;
        let (s, wall) = run(&name, &text, dir)?;
        let (loop_s, exchange) = (
            timing(&s, "coupling_seconds"),
            timing(&s, "exchange_seconds"),
        );
        println!(
            "| {name} | {} | {wall:.3} | {loop_s:.3} | {:.3} | {exchange:.4} | {:.2} % | {:.2} % |",
            s["windows_completed"],
            loop_s - exchange,
            100.0 * exchange / wall,
            100.0 * exchange / loop_s
        );
    }
    Ok(())
}

fn caprock() -> Result<String> {
    let text = std::fs::read_to_string(workspace().join("configs/caprock_tension.toml"))?;
    Ok(text
        .split("\n# ------------------------------------------------------------------ recorder")
        .next()
        .unwrap_or(&text)
        .to_string())
}

fn schemes(dir: &Path) -> Result<()> {
    println!("\n## Schemes: staggered against parallel (wall time of the coupling loop)\n");
    println!(
        "Threads: each server's rayon threads (`RAYON_NUM_THREADS`; default: one per core).\n"
    );
    println!("| case | threads per server | flow compute s | solid compute s | staggered s | parallel s | parallel / staggered |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let base = caprock()?;
    let fine = base.replace("nx = 40\nny = 20", "nx = 400\nny = 200");
    // Both servers with about the same work: the solid at twice the spacing, the flow
    // on a 600 x 300 mesh.
    let balanced = base
        .replace("nx = 40\nny = 20", "nx = 600\nny = 300")
        .replace("spacing = 1.0e-3 ", "spacing = 2.0e-3 ")
        .replace("horizon = 3.015e-3 ", "horizon = 6.03e-3 ");
    for (name, text, threads) in [
        ("caprock", &base, None),
        ("caprock-fine-flow", &fine, None),
        ("balanced", &balanced, None),
        ("balanced", &balanced, Some(1)),
    ] {
        let mut walls = Vec::new();
        let mut computes = (0.0, 0.0);
        for scheme in ["staggered", "parallel"] {
            let t = text.replace("scheme = \"staggered\"", &format!("scheme = \"{scheme}\""));
            let label = format!("{name}-{scheme}-{}", threads.unwrap_or(0));
            let (s, _) = run_with(&label, &t, dir, threads)?;
            walls.push(timing(&s, "coupling_seconds"));
            computes = (
                timing(&s, "flow_compute_seconds"),
                timing(&s, "solid_compute_seconds"),
            );
        }
        println!(
            "| {name} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
            threads.map_or("default".to_string(), |t| t.to_string()),
            computes.0,
            computes.1,
            walls[0],
            walls[1],
            walls[1] / walls[0]
        );
    }
    Ok(())
}

fn setup_at_scale(dir: &Path) -> Result<()> {
    println!("\n## Set-up at scale: 1.0e6 FE nodes, 1.01e6 particles (2D plate)\n");
    let text = caprock()?
        .replace("nx = 40\nny = 20", "nx = 1000\nny = 1000")
        .replace("spacing = 1.0e-3 ", "spacing = 7.042253521126761e-5 ")
        .replace("horizon = 3.015e-3 ", "horizon = 2.1232394366197183e-4 ")
        .replace("windows = 24", "windows = 1")
        .replace("window = 5.0e-5 ", "window = 1.0e-8 ");
    let config = workspace().join("configs/.bench-scale.toml");
    std::fs::write(&config, &text)?;
    let t = Instant::now();
    let check = Command::new(orchestrator_exe())
        .arg("check")
        .arg(&config)
        .env("RUST_LOG", "error")
        .output()?;
    let check_s = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&config);
    if !check.status.success() {
        bail!("check failed: {}", String::from_utf8_lossy(&check.stderr));
    }
    let (s, wall) = run("scale", &text, dir)?;
    println!("| step | s |");
    println!("|---|---:|");
    println!(
        "| `orchestrator check` (both servers build their models to judge them) | {check_s:.2} |"
    );
    println!(
        "| run: set-up until the first window (`timing.setup_seconds`) | {:.2} |",
        timing(&s, "setup_seconds")
    );
    println!("| run: wall time in all (check, set-up, one window, shutdown) | {wall:.2} |");
    println!("| target: set-up under | 4.00 |");
    Ok(())
}

fn main() -> Result<()> {
    let args = Args::parse();
    println!(
        "## Exchange per window (minimum of {} repetitions)\n",
        args.reps
    );
    println!("| particles | FE nodes | write ms | map ms | publish + map + receive ms | beyond map ms | build ms |");
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    for &n in &args.values {
        println!(
            "{}",
            exchange(n, args.reps, &format!("cbench-{}-{n}", std::process::id()))?
        );
    }
    if args.exchange_only {
        return Ok(());
    }
    let dir = tempfile::tempdir().context("a temporary directory")?;
    examples(dir.path())?;
    schemes(dir.path())?;
    setup_at_scale(dir.path())?;
    Ok(())
}
