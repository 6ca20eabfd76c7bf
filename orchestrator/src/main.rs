//! `orchestrator`: the command line around the coupling loop.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use orchestrator::config::{self, ValidatedConfig};
use orchestrator::coupling::{self, RunOptions};
use orchestrator::summary::{self, BuildInfo, Summary};

#[derive(Parser)]
#[command(
    name = "orchestrator",
    version,
    about = "Runs a coupled continua simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// More log output (-v: debug, -vv: trace); `RUST_LOG` overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Only warnings and errors (and no progress lines); `RUST_LOG` overrides.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a config (keys, types, ranges, executables) without starting anything.
    Check {
        /// The run configuration (TOML).
        config: PathBuf,
    },
    /// Run a coupled simulation.
    Run {
        /// The run configuration (TOML).
        config: PathBuf,
        /// Output directory (qoi.csv, summary.json).
        #[arg(long)]
        out: PathBuf,
        /// Run id prefixing every shared-memory service; default: name, pid and time.
        #[arg(long)]
        run_id: Option<String>,
        /// Hide the progress (the bar on a terminal, the line every few seconds otherwise).
        #[arg(long)]
        no_progress: bool,
        /// Write into an output directory that holds an earlier run (its outputs are
        /// removed first).
        #[arg(long)]
        force: bool,
        /// Resume from the last checkpoint in DIR/fields.h5 (or in the given .h5 file).
        #[arg(long, value_name = "DIR_OR_FILE")]
        restart: Option<PathBuf>,
    },
    /// Make the PNG plots of a finished run's output directory (QoIs and field maps).
    Plot {
        /// The run's output directory (qoi.csv, and fields.h5 when a recorder ran).
        dir: PathBuf,
    },
}

fn beside_me() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the orchestrator's own executable")?;
    Ok(exe.parent().map(Path::to_path_buf).unwrap_or_default())
}

fn load(path: &Path) -> Result<ValidatedConfig> {
    Ok(config::load(path, &beside_me()?)?)
}

/// Whether `a` and `b` name the same existing file.
fn same_file(a: &Path, b: &Path) -> bool {
    matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
}

fn default_run_id(cfg: &ValidatedConfig) -> String {
    let name = cfg
        .config
        .run
        .name
        .clone()
        .unwrap_or_else(|| "run".to_string());
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    format!("{name}-{}-{:x}", std::process::id(), nanos & 0xffff_ffff)
}

/// What a run writes at the top of its output directory (the recorder's files may sit in
/// a subdirectory, which it replaces itself).
const RUN_OUTPUTS: [&str; 5] = [
    "summary.json",
    "qoi.csv",
    "config.toml",
    "fields.h5",
    "fields.xdmf",
];

/// Refuses an output directory that holds an earlier run, unless `force` (then that run's
/// outputs and plots are removed) or a restart was asked (it resumes into `out`).
fn claim_out_dir(out: &Path, force: bool, restart: bool) -> Result<()> {
    let earlier: Vec<&str> = RUN_OUTPUTS
        .iter()
        .copied()
        .filter(|f| out.join(f).exists())
        .collect();
    if earlier.is_empty() || restart {
        return Ok(());
    }
    if !force {
        anyhow::bail!(
            "--out {}: holds an earlier run ({}); give another directory, or add --force to replace it",
            out.display(),
            earlier.join(", ")
        );
    }
    let plots = std::fs::read_dir(out)
        .with_context(|| format!("cannot list {}", out.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "png"));
    for path in earlier.iter().map(|f| out.join(f)).chain(plots) {
        std::fs::remove_file(&path)
            .with_context(|| format!("--force: cannot remove {}", path.display()))?;
    }
    tracing::info!(out = %out.display(), "--force: removed the earlier run's outputs");
    Ok(())
}

fn run(
    config_path: &Path,
    out: &Path,
    run_id: Option<String>,
    progress: bool,
    force: bool,
    restart: Option<PathBuf>,
) -> Result<()> {
    let started = Instant::now();
    let started_at = std::time::SystemTime::now();
    let cfg = load(config_path)?;
    claim_out_dir(out, force, restart.is_some())?;
    let restart = restart
        .map(|from| {
            let file = orchestrator::plot::fields_file(&from);
            if let Some(rec) = cfg.config.recorder.as_ref().filter(|r| r.start) {
                let written = out.join(rec.out.clone().unwrap_or_default()).join("fields.h5");
                if same_file(&written, &file) {
                    anyhow::bail!(
                        "--restart {}: this run's recorder would overwrite that file; give another --out",
                        from.display()
                    );
                }
            }
            recorder::read::last_checkpoint(&file)
                .with_context(|| format!("--restart {}", from.display()))
        })
        .transpose()?;
    let run_id = run_id.unwrap_or_else(|| default_run_id(&cfg));
    proto::names::validate_run_id(&run_id).context("--run-id")?;
    let config_bytes = std::fs::read(config_path)
        .with_context(|| format!("cannot read {}", config_path.display()))?;
    let (threads_per_server, threads_source) = summary::threads_per_server();
    let me = std::env::current_exe().unwrap_or_default();
    let mut summary = Summary {
        run_id: run_id.clone(),
        config: config_path.display().to_string(),
        config_sha256: summary::sha256_hex(&config_bytes),
        started_at: summary::utc(started_at),
        orchestrator: BuildInfo {
            build_id: coupling::build_id(),
            sha256: summary::file_sha256(&me),
            executable: me.display().to_string(),
        },
        threads_per_server,
        threads_source,
        windows_planned: cfg.config.coupling.windows,
        ..Default::default()
    };
    tracing::info!(%run_id, config = %config_path.display(), "starting");
    let opts = RunOptions {
        out_dir: out.to_path_buf(),
        run_id,
        progress,
        restart,
    };
    let result = coupling::run(&cfg, &opts, &mut summary);
    summary.wall_seconds = started.elapsed().as_secs_f64();
    match &result {
        Ok(()) => summary.status = "completed".into(),
        Err(e) => {
            summary.status = "failed".into();
            summary.error = Some(format!("{e:#}"));
        }
    }
    if out.is_dir() {
        let recorded = cfg
            .config
            .recorder
            .as_ref()
            .filter(|r| r.start)
            .map(|r| out.join(r.out.clone().unwrap_or_default()));
        match orchestrator::plot::plot_run(out, recorded.as_deref()) {
            Ok(plots) => {
                // the coupling loop may have drawn the maps already (nothing recorded)
                for p in plots {
                    if !summary.plots.contains(&p) {
                        summary.plots.push(p);
                    }
                }
            }
            Err(e) => tracing::warn!("no plots: {e:#}"),
        }
        let copy = out.join("config.toml");
        if !same_file(config_path, &copy) {
            std::fs::write(&copy, &config_bytes)
                .with_context(|| format!("cannot write {}", copy.display()))?;
        }
        summary
            .write(out)
            .with_context(|| format!("cannot write {}", out.join("summary.json").display()))?;
    }
    result?;
    println!(
        "completed {} windows in {:.2} s; output in {}",
        summary.windows_completed,
        summary.wall_seconds,
        out.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let quiet = cli.quiet;
    let level = match (cli.quiet, cli.verbose) {
        (true, _) => "warn",
        (false, 0) => "info",
        (false, 1) => "debug",
        (false, _) => "trace",
    };
    // The servers and the recorder this run starts inherit the level through RUST_LOG
    // (set here, before any thread exists, unless the user set it).
    if std::env::var_os("RUST_LOG").is_none() {
        std::env::set_var("RUST_LOG", level);
    }
    proto::server::init_logs_at(level);
    let result = match cli.command {
        Command::Check { config } => load(&config).map(|cfg| {
            let judged: Vec<String> = cfg
                .servers
                .iter()
                .map(|s| {
                    let what = match s.role {
                        proto::Role::Flow => "nodes",
                        proto::Role::Solid => "particles",
                    };
                    format!(
                        "{} {} judged its table: {} {what}",
                        s.executable.display(),
                        s.check.build_id,
                        s.check.entities
                    )
                })
                .collect();
            let alone = match cfg.roles().as_slice() {
                [only] => format!("; {only} alone, no partner"),
                _ => String::new(),
            };
            println!(
                "{}: ok ({}D; {} windows of {} s{alone}; {})",
                config.display(),
                cfg.dim,
                cfg.config.coupling.windows,
                cfg.config.coupling.window,
                judged.join("; "),
            );
            match (&cfg.config.recorder, &cfg.recorder_executable) {
                (Some(r), Some(exe)) => println!(
                    "recorder: {} starts with the run, a record every {} window(s), checkpoints {}",
                    exe.display(),
                    r.every,
                    if r.checkpoint_every == 0 {
                        "off".to_string()
                    } else {
                        format!("every {} windows", r.checkpoint_every)
                    }
                ),
                (Some(r), None) => println!(
                    "recorder: none started; attached recorders get a record every {} window(s)",
                    r.every
                ),
                (None, _) => println!(
                    "recorder: none started; attach one with `recorder attach RUN_ID --out DIR`"
                ),
            }
        }),
        Command::Run {
            config,
            out,
            run_id,
            no_progress,
            force,
            restart,
        } => run(
            &config,
            &out,
            run_id,
            !no_progress && !quiet,
            force,
            restart,
        ),
        Command::Plot { dir } => orchestrator::plot::plot_run(&dir, Some(&dir)).map(|plots| {
            for p in plots {
                println!("{}", dir.join(p).display());
            }
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
