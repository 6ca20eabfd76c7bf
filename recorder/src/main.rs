//! `recorder`: joins a running continua run and writes its records to `DIR/fields.h5` and
//! `DIR/fields.xdmf`. A thin loop: the file layout lives in the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use clap::{Parser, Subcommand};
use proto::channel::{
    self, GeometryChannel, GeometryReader, RecordChannel, RecordReader, RecordSource,
};
use proto::{RecorderStatus, Role, RunRecord, ServerRecord, ServiceNames};
use recorder::h5::FieldsFile;

#[derive(Parser)]
#[command(
    name = "recorder",
    version,
    about = "Records a running continua run to HDF5 + XDMF"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Join the run RUN_ID (at any time) and record it until it ends or you stop it (Ctrl-C).
    Attach {
        /// The run id (`orchestrator run --run-id`, or the id the orchestrator logs).
        run_id: String,
        /// Output directory (fields.h5, fields.xdmf).
        #[arg(long)]
        out: PathBuf,
        /// Longest wait for the servers' geometry after attaching, s.
        #[arg(long, default_value_t = 60.0)]
        geometry_timeout: f64,
    },
}

/// How often an idle recorder looks for records, signals and the orchestrator.
const POLL: Duration = Duration::from_millis(5);
/// How often an idle recorder checks that the orchestrator is still there.
const LIVENESS: Duration = Duration::from_millis(500);
/// Longest wait for a server's record once the orchestrator's record of the window came.
const SERVER_RECORD_TIMEOUT: Duration = Duration::from_secs(30);

struct Attached {
    node: iceoryx2::node::Node<channel::Svc>,
    names: ServiceNames,
    flow: RecordReader,
    solid: RecordReader,
    run: RecordReader,
    status: channel::StatusSender,
    /// Subscribers of both geometry services: the first record says which servers the run
    /// has, and their geometries are read then (the services keep them).
    geometry: Vec<(Role, GeometryReader)>,
    geometry_timeout: Duration,
}

fn attach(run_id: &str, geometry_timeout: Duration) -> Result<Attached> {
    let names = ServiceNames::new(run_id).context("RUN_ID")?;
    let node = channel::create_node(&format!("recorder-{}", std::process::id()))?;
    if !channel::node_alive(&names.orchestrator_node())? {
        bail!("no run `{run_id}` is running on this machine (no orchestrator of that run id)");
    }
    let open = |source| -> Result<RecordReader> {
        Ok(RecordChannel::open(&node, &names, source)
            .with_context(|| format!("cannot join run `{run_id}`"))?
            .reader()?)
    };
    // Subscribe to every record service before saying we are here: nothing sent after
    // the orchestrator reads `Attached` can be missed.
    let flow = open(RecordSource::Server(Role::Flow))?;
    let solid = open(RecordSource::Server(Role::Solid))?;
    let run = open(RecordSource::Run)?;
    let mut geometry = Vec::new();
    for role in Role::ALL {
        geometry.push((
            role,
            GeometryChannel::open(&node, &names, role)?.subscriber()?,
        ));
    }
    let status = channel::StatusChannel::open(&node, &names)?.sender()?;
    Ok(Attached {
        node,
        names,
        flow,
        solid,
        run,
        status,
        geometry,
        geometry_timeout,
    })
}

/// The server record of `window`, which the server published before the orchestrator's.
fn server_record(reader: &RecordReader, role: Role, window: u64) -> Result<ServerRecord> {
    let deadline = Instant::now() + SERVER_RECORD_TIMEOUT;
    loop {
        match reader.try_receive::<ServerRecord>()? {
            Some((w, r)) if w == window => return Ok(r),
            // An older one (sent before this recorder was counted): not wanted.
            Some((w, _)) if w < window => continue,
            Some((w, _)) => {
                bail!("{role} sent its record of window {w} before that of window {window}")
            }
            None if Instant::now() < deadline => std::thread::sleep(POLL),
            None => bail!("{role}'s record of window {window} did not arrive"),
        }
    }
}

/// Records until the run's last record (Ok), a signal (Ok) or a failure (Err).
fn record(a: &Attached, out: &Path) -> Result<()> {
    let pid = std::process::id();
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create the output directory {}", out.display()))?;
    let h5 = out.join("fields.h5");
    let xdmf = out.join("fields.xdmf");
    a.status.send(&RecorderStatus::Attached {
        pid,
        out_dir: out.display().to_string(),
    })?;
    tracing::info!(run_id = a.names.run_id(), out = %out.display(), "attached");
    let mut file: Option<FieldsFile> = None;
    let mut last_alive_check = Instant::now();
    loop {
        let Some((window, run)) = a.run.try_receive::<RunRecord>()? else {
            if a.node.wait(Duration::ZERO).is_err() {
                a.status.send(&RecorderStatus::Detached { pid })?;
                tracing::info!(
                    "stopped by a signal; every record so far is in {}",
                    h5.display()
                );
                return Ok(());
            }
            if last_alive_check.elapsed() >= LIVENESS {
                last_alive_check = Instant::now();
                if !channel::node_alive(&a.names.orchestrator_node())? {
                    tracing::warn!(
                        "the run ended without a last record (its orchestrator is gone); every record so far is in {}",
                        h5.display()
                    );
                    return Ok(());
                }
            }
            std::thread::sleep(POLL);
            continue;
        };
        let flow = run
            .flow_record
            .then(|| server_record(&a.flow, Role::Flow, window))
            .transpose()?;
        let solid = run
            .solid_record
            .then(|| server_record(&a.solid, Role::Solid, window))
            .transpose()?;
        let f = match &mut file {
            Some(f) => f,
            None => {
                let mut f = FieldsFile::create(&h5, &run.info)?;
                for (role, reader) in a
                    .geometry
                    .iter()
                    .filter(|(r, _)| run.info.roles.contains(r))
                {
                    let g = reader.receive(a.geometry_timeout)?.ok_or_else(|| {
                        anyhow!(
                            "the {role} geometry did not arrive within {:?}",
                            a.geometry_timeout
                        )
                    })?;
                    f.write_geometry(*role, &g)?;
                }
                file.insert(f)
            }
        };
        f.write_record(&run, flow.as_ref(), solid.as_ref())?;
        f.write_xdmf(&xdmf)?;
        a.status.send(&RecorderStatus::Recorded { pid, window })?;
        tracing::info!(
            window,
            checkpoint = run.checkpoint.is_some(),
            "recorded window {window}"
        );
        if run.last {
            a.status.send(&RecorderStatus::Detached { pid })?;
            tracing::info!("the run ended; output in {}", out.display());
            return Ok(());
        }
    }
}

fn main() -> ExitCode {
    proto::server::init_logs();
    let cli = Cli::parse();
    let Command::Attach {
        run_id,
        out,
        geometry_timeout,
    } = cli.command;
    let result = (|| {
        if !(geometry_timeout.is_finite() && geometry_timeout > 0.0 && geometry_timeout < 3.2e7) {
            bail!(
                "--geometry-timeout: must be a positive number of seconds, got {geometry_timeout}"
            );
        }
        let a = attach(&run_id, Duration::from_secs_f64(geometry_timeout))?;
        let recorded = record(&a, &out);
        if let Err(e) = &recorded {
            let _ = a.status.send(&RecorderStatus::Failed {
                pid: std::process::id(),
                message: format!("{e:#}"),
            });
        }
        recorded
    })();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: recorder: {e:#}");
            ExitCode::FAILURE
        }
    }
}
