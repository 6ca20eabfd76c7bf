//! `orchestrator`: the command line around the coupling loop.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

use orchestrator::config::{self, ValidatedConfig};
use orchestrator::coupling::{self, RunOptions};
use orchestrator::summary::Summary;

#[derive(Parser)]
#[command(
    name = "orchestrator",
    version,
    about = "Runs a coupled continua simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
        /// Hide the progress bar.
        #[arg(long)]
        no_progress: bool,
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

fn run(
    config_path: &Path,
    out: &Path,
    run_id: Option<String>,
    progress: bool,
    restart: Option<PathBuf>,
) -> Result<()> {
    let started = Instant::now();
    let cfg = load(config_path)?;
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
    let mut summary = Summary {
        run_id: run_id.clone(),
        config: config_path.display().to_string(),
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
    proto::server::init_logs();
    let cli = Cli::parse();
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
            restart,
        } => run(&config, &out, run_id, !no_progress, restart),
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
