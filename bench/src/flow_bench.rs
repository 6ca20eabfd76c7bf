//! `flow-bench`: times one flow-server pressure step (assembly, numeric
//! factorisation, solve) on 2D and 3D P1 meshes, and CHOLMOD (or SciPy) on the
//! very same matrix in the same run, and prints a table of ratios and peak memory.
//!
//! Each size runs in a child process of its own (`--single`), so its peak
//! resident memory (VmHWM) is its own. The peer reads the matrix we exported in
//! Matrix Market form. Setup: `scripts/bench-setup.sh`; run: `scripts/bench-flow.sh`.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use continua_bench::peak_rss_mb;
use flow_server::{FlowConfig, FlowModel};
use serde::{Deserialize, Serialize};

#[derive(Parser)]
#[command(about = "Flow-server step timings vs CHOLMOD on the same matrix")]
struct Args {
    /// 2D P1 sizes (nodes, approximate).
    #[arg(long, value_delimiter = ',', default_value = "10000,100000,1000000")]
    nodes_2d: Vec<usize>,
    /// 3D P1 sizes (nodes, approximate).
    #[arg(long, value_delimiter = ',', default_value = "30000,300000")]
    nodes_3d: Vec<usize>,
    /// Steps with new damage (refactorisation) per size; the best is reported.
    #[arg(long, default_value_t = 3)]
    steps: usize,
    /// Where matrices are exported for the peer.
    #[arg(long, default_value = "target/flow-bench")]
    work: PathBuf,
    /// Python with scikit-sparse (or SciPy); empty to skip the peer.
    #[arg(long, default_value = ".venv-bench/bin/python")]
    python: String,
    /// Child mode: run one size and print its JSON.
    #[arg(long, hide = true)]
    single: bool,
    #[arg(long, hide = true, default_value_t = 2)]
    dim: usize,
    #[arg(long, hide = true, default_value_t = 0)]
    nodes: usize,
}

/// What one size measured in our solver.
#[derive(Debug, Serialize, Deserialize)]
struct Ours {
    dim: usize,
    nodes: usize,
    cells: usize,
    unknowns: usize,
    nnz_lower: usize,
    setup_seconds: f64,
    assembly_seconds: f64,
    factorisation_seconds: f64,
    solve_seconds: f64,
    step_seconds: f64,
    /// A step with unchanged damage and Δt (the factorisation is reused).
    reuse_step_seconds: f64,
    reuse_factorisations: u32,
    peak_rss_mb: f64,
}

#[derive(Debug, Deserialize)]
struct Peer {
    peer: String,
    refactor_solve_seconds: f64,
    solve_seconds: f64,
    relative_residual: f64,
    peak_rss_mb: f64,
}

fn config_toml(dim: usize, nodes: usize) -> String {
    let (mesh, boundaries) = if dim == 2 {
        let n = ((nodes as f64).sqrt().round() as usize)
            .saturating_sub(1)
            .max(1);
        (
            format!("generator = \"rectangle\"\ncell = \"tri3\"\nx = [0.0, 1.0]\ny = [0.0, 1.0]\nnx = {n}\nny = {n}\n"),
            ("left", "right"),
        )
    } else {
        let n = ((nodes as f64).cbrt().round() as usize)
            .saturating_sub(1)
            .max(1);
        (
            format!(
                "generator = \"box\"\ncell = \"tet4\"\nx = [0.0, 1.0]\ny = [0.0, 1.0]\nz = [0.0, 1.0]\nnx = {n}\nny = {n}\nnz = {n}\n"
            ),
            ("left", "right"),
        )
    };
    format!(
        "[mesh]\n{mesh}\n[fluid]\nviscosity = 1.0e-3\n\n[rock]\npermeability = 1.0e-15\nfractured_permeability = 1.0e-12\nspecific_storage = 1.0e-9\n\n\
         [[boundary]]\ntag = \"{}\"\nkind = \"dirichlet\"\nvalue = 1.0e6\n\n[[boundary]]\ntag = \"{}\"\nkind = \"dirichlet\"\nvalue = 0.0\n",
        boundaries.0, boundaries.1
    )
}

/// A damage field that changes every step, so the matrix must be refactorised.
fn damage(cells: usize, step: usize) -> Vec<f64> {
    (0..cells)
        .map(|c| ((c.wrapping_mul(7919) + step.wrapping_mul(104_729)) % 1000) as f64 * 5.0e-4)
        .collect()
}

fn single(args: &Args) -> Result<()> {
    let cfg: FlowConfig =
        toml::from_str(&config_toml(args.dim, args.nodes)).context("bench config")?;
    let t = Instant::now();
    let mesh = cfg
        .mesh
        .generate()
        .map_err(|e| anyhow::anyhow!("bench mesh: {e}"))?;
    let mut model = FlowModel::new(&cfg, mesh)?;
    let setup_seconds = t.elapsed().as_secs_f64();
    let cells = model.mesh().num_cells();
    let dt = 1.0e-3;
    let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
    let mut time = 0.0;
    for step in 0..args.steps.max(1) {
        model.set_damage(&damage(cells, step))?;
        let t = Instant::now();
        let stats = model.advance(time, time + dt)?;
        let total = t.elapsed().as_secs_f64();
        time += dt;
        if stats.factorisations != 1 {
            bail!(
                "step {step} did {} factorisations, expected 1",
                stats.factorisations
            );
        }
        if total < best.0 {
            best = (
                total,
                stats.assembly_seconds,
                stats.factorisation_seconds,
                stats.solve_seconds,
            );
        }
    }
    let t = Instant::now();
    let reuse = model.advance(time, time + dt)?;
    let reuse_step_seconds = t.elapsed().as_secs_f64();
    let system = model
        .pressure_system()
        .context("no pressure system was assembled")?;
    export(&args.work, args.dim, args.nodes, &system)?;
    let ours = Ours {
        dim: args.dim,
        nodes: model.mesh().num_nodes(),
        cells,
        unknowns: system.n,
        nnz_lower: system.values.len(),
        setup_seconds,
        step_seconds: best.0,
        assembly_seconds: best.1,
        factorisation_seconds: best.2,
        solve_seconds: best.3,
        reuse_step_seconds,
        reuse_factorisations: reuse.factorisations,
        peak_rss_mb: peak_rss_mb(),
    };
    println!("{}", serde_json::to_string(&ours)?);
    Ok(())
}

fn matrix_paths(work: &Path, dim: usize, nodes: usize) -> (PathBuf, PathBuf) {
    (
        work.join(format!("p{dim}d_{nodes}.mtx")),
        work.join(format!("p{dim}d_{nodes}_rhs.mtx")),
    )
}

fn export(work: &Path, dim: usize, nodes: usize, s: &flow_server::SystemView<'_>) -> Result<()> {
    std::fs::create_dir_all(work)?;
    let (mpath, rpath) = matrix_paths(work, dim, nodes);
    let mut out = std::io::BufWriter::new(std::fs::File::create(&mpath)?);
    writeln!(out, "%%MatrixMarket matrix coordinate real symmetric")?;
    writeln!(out, "{} {} {}", s.n, s.n, s.values.len())?;
    for col in 0..s.n {
        for k in s.col_ptr[col]..s.col_ptr[col + 1] {
            writeln!(out, "{} {} {:e}", s.row_idx[k] + 1, col + 1, s.values[k])?;
        }
    }
    out.flush()?;
    let mut out = std::io::BufWriter::new(std::fs::File::create(&rpath)?);
    writeln!(out, "%%MatrixMarket matrix array real general\n{} 1", s.n)?;
    for v in s.rhs {
        writeln!(out, "{v:e}")?;
    }
    out.flush()?;
    Ok(())
}

fn run_child(dim: usize, nodes: usize, args: &Args) -> Result<Ours> {
    let exe = std::env::current_exe()?;
    let out = Command::new(exe)
        .args([
            "--single",
            "--dim",
            &dim.to_string(),
            "--nodes",
            &nodes.to_string(),
        ])
        .args(["--steps", &args.steps.to_string(), "--work"])
        .arg(&args.work)
        .output()?;
    if !out.status.success() {
        bail!(
            "size {dim}D {nodes}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(serde_json::from_slice(&out.stdout)?)
}

fn run_peer(dim: usize, nodes: usize, args: &Args) -> Result<Option<Peer>> {
    if args.python.is_empty() {
        return Ok(None);
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("cholmod_peer.py");
    let (m, r) = matrix_paths(&args.work, dim, nodes);
    let out = Command::new(&args.python)
        .arg(script)
        .arg(&m)
        .arg(&r)
        .output();
    let out = match out {
        Ok(o) => o,
        Err(e) => {
            eprintln!(
                "peer not run ({}: {e}); run scripts/bench-setup.sh",
                args.python
            );
            return Ok(None);
        }
    };
    let _ = std::fs::remove_file(&m);
    let _ = std::fs::remove_file(&r);
    if !out.status.success() {
        bail!(
            "peer failed on {}: {}",
            m.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(Some(serde_json::from_slice(&out.stdout)?))
}

fn main() -> Result<()> {
    let args = Args::parse();
    if args.single {
        return single(&args);
    }
    let mut table = String::new();
    writeln!(
        table,
        "| mesh | nodes | nnz(A) lower | assembly s | factor s | solve s | our step s | peer | peer refactor+solve s | ratio ours/peer | reuse step s (factorisations) | peer solve s | peak MB ours | peak MB peer |"
    )?;
    writeln!(
        table,
        "|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|"
    )?;
    let sizes = args
        .nodes_2d
        .iter()
        .map(|n| (2, *n))
        .chain(args.nodes_3d.iter().map(|n| (3, *n)));
    for (dim, nodes) in sizes {
        eprintln!("{dim}D P1, ~{nodes} nodes ...");
        let ours = run_child(dim, nodes, &args)?;
        let peer = run_peer(dim, nodes, &args)?;
        let (name, p_step, ratio, p_solve, p_mem) = match &peer {
            Some(p) => {
                if p.relative_residual > 1e-8 {
                    eprintln!("warning: the peer's residual is {:e}", p.relative_residual);
                }
                (
                    p.peer.clone(),
                    format!("{:.4}", p.refactor_solve_seconds),
                    format!("{:.2}", ours.step_seconds / p.refactor_solve_seconds),
                    format!("{:.4}", p.solve_seconds),
                    format!("{:.0}", p.peak_rss_mb),
                )
            }
            None => ("-".into(), "-".into(), "-".into(), "-".into(), "-".into()),
        };
        writeln!(
            table,
            "| {}D P1 {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {} | {} | {} | {:.4} ({}) | {} | {:.0} | {} |",
            dim,
            if dim == 2 { "tri" } else { "tet" },
            ours.nodes,
            ours.nnz_lower,
            ours.assembly_seconds,
            ours.factorisation_seconds,
            ours.solve_seconds,
            ours.step_seconds,
            name,
            p_step,
            ratio,
            ours.reuse_step_seconds,
            ours.reuse_factorisations,
            p_solve,
            ours.peak_rss_mb,
            p_mem
        )?;
        eprintln!("{}", table.lines().last().unwrap_or_default());
    }
    println!("{table}");
    Ok(())
}
