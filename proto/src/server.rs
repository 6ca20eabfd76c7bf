//! The server side of the protocol, shared by every solver process: its command line
//! (`serve` and `check`), handshake, setup, one step per command, checkpoints, shutdown.
//! A solver only implements [`Solver`]; this loop owns the message sequence, the field
//! and geometry channels and the waits.
//!
//! The command line is part of the contract: the orchestrator starts a server as
//! `EXE serve --run-id RUN_ID [config args...]` and validates a config with
//! `EXE check CONFIG`, which reads the server's own table (`[flow]` or `[solid]`) of
//! CONFIG, builds the discretization it describes, and prints a [`CheckReport`] (TOML)
//! on stdout, or `CONFIG: `key`: reason` on stderr with exit code 2.

use std::path::Path;
use std::time::{Duration, Instant};

use crate::channel::{
    self, ControlLink, Expect, FieldChannel, FieldReader, FieldWriter, GeometryChannel,
    GeometryPublisher, Stamp,
};
use crate::{
    codec, CheckReport, Checkpoint, FieldId, FieldSpec, Geometry, Hello, ProtoError, Ready,
    RestoreFrom, Role, ServerError, ServerRecord, ServiceNames, StepCommand, StepResult,
    ToOrchestrator, ToServer,
};

/// How long a server waits for the first command before it gives up. The orchestrator
/// sends it only once every server said hello (within its `coupling.setup_timeout`), so
/// this is a last resort for a server nobody drives, far above any setup timeout in use.
const FIRST_COMMAND_TIMEOUT: Duration = Duration::from_secs(600);
/// Longest single blocking wait; between waits the server checks its parent and serves
/// late geometry subscribers.
const POLL: Duration = Duration::from_millis(200);

/// A server's table of the run configuration, and where it comes from.
#[derive(Debug, Clone, Copy)]
pub struct ServerTable<'a> {
    /// The table's content as TOML text (not wrapped in `[flow]`/`[solid]`).
    pub toml: &'a str,
    /// The config file it was read from (for messages).
    pub config_file: &'a Path,
    /// The directory relative file names in the table are relative to.
    pub base_dir: &'a Path,
}

impl ServerTable<'_> {
    /// Deserialises the table as `T`; an error names the full key (`` `flow.rock.permeability` ``
    /// under `table_key` = `flow`) and the reason.
    pub fn parse<T: serde::de::DeserializeOwned>(&self, table_key: &str) -> Result<T, String> {
        let table: toml::Table =
            toml::from_str(self.toml).map_err(|e| format!("`{table_key}`: {}", e.message()))?;
        toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| {
                // Without a source text, toml names the key as "in `a.b`".
                let text = e.to_string();
                let text = text.trim_end();
                match text.rsplit_once("\nin `") {
                    Some((reason, key)) => format!(
                        "`{table_key}.{}`: {}",
                        key.trim_end_matches('`'),
                        reason.trim()
                    ),
                    None => format!("`{table_key}`: {text}"),
                }
            })
    }
}

/// What [`Solver::setup`] built besides its geometry (which it hands to its
/// [`Discretized`] as soon as it is known).
#[derive(Debug, Clone)]
pub struct Built {
    /// Entities and components of every field the solver publishes.
    pub outputs: Vec<FieldSpec>,
    /// Parameters derived from the table, reported in the run's summary.
    pub derived: Vec<crate::DerivedValue>,
}

/// Where a solver's set-up hands its discretization, once, as soon as it is known and
/// before the rest of the set-up (the orchestrator maps it meanwhile). An error (the
/// geometry could not be published) ends the set-up with that message.
pub type Discretized<'a> = &'a mut dyn FnMut(Geometry) -> Result<(), String>;

/// What the loop needs from a solver.
pub trait Solver {
    /// The fields this solver can read each window, in the order [`Solver::step`] gets
    /// them. A run feeds all of them (two servers) or none (a run of this server alone).
    fn inputs(&self) -> Vec<FieldId>;
    /// The fields this solver publishes after each window.
    fn gives(&self) -> Vec<FieldId>;
    /// Spatial dimensions this build can run in.
    fn dimensions(&self) -> Vec<u32>;
    /// Optional features this build offers (e.g. [`crate::CAPABILITY_CHECKPOINT`]).
    fn capabilities(&self) -> Vec<String> {
        Vec::new()
    }
    /// Parses and fully checks the server's table and builds the discretization, handing
    /// its geometry to `discretized` as soon as it is known. Errors name the full key
    /// (`` `flow.rock.permeability`: must be positive ``). `check` mode calls this too,
    /// so everything a run would refuse at setup is refused by `check`.
    fn setup(&mut self, table: &ServerTable, discretized: Discretized) -> Result<Built, String>;
    /// What `SERVER check CONFIG` runs: refuses everything [`Solver::setup`] refuses and
    /// describes the same discretization, but may skip work that cannot fail on a valid
    /// table (the flow skips its factorisation's ordering, the solid its position-aware
    /// correction weights). Default: `setup`.
    fn check(&mut self, table: &ServerTable, discretized: Discretized) -> Result<Built, String> {
        self.setup(table, discretized)
    }
    /// Advances over `[t_start, t_end]` (s) with this window's input fields, one per
    /// [`Solver::inputs`] entry: `None` for a field the run does not feed (no partner
    /// server gives it), which the solver then holds at its initial value.
    fn step(
        &mut self,
        t_start: f64,
        t_end: f64,
        inputs: &[Option<&[f64]>],
    ) -> Result<StepReport, String>;
    /// The current values of an output field announced by [`Solver::setup`].
    fn output(&self, id: FieldId) -> &[f64];
    /// The evolving state as bytes (the solver's own encoding).
    fn snapshot(&self) -> Result<Vec<u8>, String> {
        Err("this server cannot save its state".into())
    }
    /// Puts back a state [`Solver::snapshot`] made; stepping on from it gives the same bits.
    fn restore(&mut self, _state: &[u8]) -> Result<(), String> {
        Err("this server cannot restore a state".into())
    }
    /// The fields a user looks at (for a recorder), of the current state. Called only
    /// while a recorder is attached.
    fn record_fields(&self) -> Result<Vec<crate::RecordField>, String> {
        Err("this server has no record fields".into())
    }
}

/// What a solver reports after a window; the loop adds the window and the compute time.
#[derive(Debug, Clone, Default)]
pub struct StepReport {
    pub qois: Vec<crate::QoiValue>,
    /// Solver counters (sub-steps, factorisations, newly broken bonds, ...).
    pub counters: Vec<(String, u64)>,
}

/// Options of a server process, from its command line.
#[derive(Debug, Clone)]
pub struct ServerOptions {
    pub run_id: String,
    /// Protocol version written into every header; differs from
    /// [`crate::PROTOCOL_VERSION`] only to test the orchestrator's refusal.
    pub announced_version: u32,
    pub build_id: String,
    /// Capabilities left out of the hello (tests a build without them).
    pub withheld_capabilities: Vec<String>,
}

/// Errors that end a server.
#[derive(Debug, thiserror::Error)]
pub enum ServerLoopError {
    #[error(transparent)]
    Proto(#[from] ProtoError),
    #[error("the orchestrator (parent process) is gone")]
    OrphanedByOrchestrator,
    #[error("no command from the orchestrator within {0:?}")]
    NoCommand(Duration),
    #[error("termination requested by signal")]
    Terminated,
    #[error("the orchestrator speaks protocol version {theirs}, this server speaks {ours}")]
    VersionMismatch { ours: u32, theirs: u32 },
    #[error("{0}")]
    Refused(String),
}

/// What the loop holds once the solver is set up.
struct Running {
    specs: Vec<FieldSpec>,
    writers: Vec<(FieldId, FieldWriter)>,
    /// One per [`Solver::inputs`] entry: a reader for a fed input, `None` for one the run
    /// does not feed.
    inputs: Vec<Option<FieldReader>>,
    /// Kept alive so late subscribers receive the geometry.
    geometry: GeometryPublisher,
    tick_seconds: f64,
    /// The window the solver's state is at the end of, and its end tick.
    window: u64,
    tick: u64,
    /// The in-memory iteration checkpoint: window, end tick, state.
    committed: Option<(u64, u64, Vec<u8>)>,
    /// The record publisher, opened at the first record (a run without a recorder never
    /// opens it), and the records published so far.
    record: Option<channel::RecordWriter>,
    records_published: u64,
}

impl Running {
    fn publish_outputs<S: Solver>(&self, solver: &S, stamp: Stamp) -> Result<(), ProtoError> {
        for (id, writer) in &self.writers {
            writer.publish(stamp, solver.output(*id))?;
        }
        Ok(())
    }
}

fn stamp_at(window: u64, iteration: u32, tick: u64, tick_seconds: f64) -> Stamp {
    Stamp {
        window,
        iteration,
        tick,
        time: tick as f64 * tick_seconds,
    }
}

/// Runs the server until the orchestrator says `Shutdown` (Ok) or something fails (Err).
pub fn run<S: Solver>(
    role: Role,
    opts: &ServerOptions,
    solver: &mut S,
) -> Result<(), ServerLoopError> {
    let names = ServiceNames::new(&opts.run_id)?;
    let node = channel::create_node(role.process_name())?;
    // SAFETY: getppid has no preconditions and cannot fail.
    let parent = unsafe { libc::getppid() };
    let mut link = ControlLink::open_for_server(&node, &names, role, opts.announced_version)?;
    link.tx.send(&ToOrchestrator::Hello(Hello {
        server: role.process_name().to_string(),
        build_id: opts.build_id.clone(),
        protocol_version: opts.announced_version,
        pid: std::process::id(),
        dimensions: solver.dimensions(),
        capabilities: solver
            .capabilities()
            .into_iter()
            .filter(|c| !opts.withheld_capabilities.contains(c))
            .collect(),
        gives: solver.gives(),
        takes: solver.inputs(),
    }))?;
    tracing::info!(run_id = %opts.run_id, "{} sent its hello", role);

    let mut running: Option<Running> = None;
    let mut first = true;
    loop {
        let msg = next_command(
            &node,
            &link,
            parent,
            running.as_ref().map(|r| &r.geometry),
            first.then_some(FIRST_COMMAND_TIMEOUT),
        )?;
        first = false;
        if msg.header.protocol_version != opts.announced_version {
            return Err(ServerLoopError::VersionMismatch {
                ours: opts.announced_version,
                theirs: msg.header.protocol_version,
            });
        }
        let cmd: ToServer = codec::decode(&msg.bytes, msg.header.protocol_version)?;
        if let ToServer::Shutdown = cmd {
            link.tx.send(&ToOrchestrator::Bye)?;
            let records = running.as_ref().map_or(0, |r| r.records_published);
            tracing::info!(records, "{} shut down on request", role);
            return Ok(());
        }
        let reply = match (cmd, running.as_mut()) {
            (ToServer::Setup(setup), None) => {
                let table = ServerTable {
                    toml: &setup.config_toml,
                    config_file: Path::new(&setup.config_file),
                    base_dir: Path::new(&setup.base_dir),
                };
                let file = setup.config_file.clone();
                // The geometry is published (and said so) mid-set-up, once.
                let mut geometry: Option<GeometryPublisher> = None;
                let built = solver.setup(&table, &mut |g| {
                    if geometry.is_some() {
                        return Err("the set-up gave its geometry twice".to_string());
                    }
                    let publisher = GeometryChannel::open(&node, &names, role)
                        .and_then(|c| c.publish(&g))
                        .map_err(|e| format!("cannot publish the geometry: {e}"))?;
                    geometry = Some(publisher);
                    link.tx
                        .send(&ToOrchestrator::Discretized)
                        .map_err(|e| format!("cannot announce the geometry: {e}"))
                });
                built.map_err(|e| format!("{file}: {e}")).and_then(|built| {
                    let geometry =
                        geometry.ok_or_else(|| "the set-up gave no geometry".to_string())?;
                    let derived = built.derived.clone();
                    let r = start(&node, &names, solver, built, geometry, &setup)
                        .map_err(|e| e.to_string())?;
                    let outputs = r.specs.clone();
                    running = Some(r);
                    Ok(ToOrchestrator::Ready(Ready { outputs, derived }))
                })
            }
            (ToServer::Setup(_), Some(_)) => Err("a second setup command came".to_string()),
            (_, None) => Err("a command came before setup".to_string()),
            (ToServer::Step(step), Some(r)) => run_step(solver, &step, r),
            (ToServer::Commit, Some(r)) => solver.snapshot().map(|state| {
                r.committed = Some((r.window, r.tick, state));
                ToOrchestrator::Committed { window: r.window }
            }),
            (ToServer::Snapshot, Some(r)) => solver.snapshot().map(|state| {
                ToOrchestrator::Snapshot(Checkpoint {
                    server: role.process_name().to_string(),
                    build_id: opts.build_id.clone(),
                    window: r.window,
                    end_tick: r.tick,
                    state,
                })
            }),
            (ToServer::Restore(from), Some(r)) => restore(solver, role, opts, r, from),
            (ToServer::Record { window }, Some(r)) => {
                record(&node, &names, role, solver, r, window)
            }
            (ToServer::Shutdown, _) => unreachable!("handled above"),
        };
        match reply {
            Ok(reply) => link.tx.send(&reply)?,
            Err(message) => {
                link.tx.send(&ToOrchestrator::Error(ServerError {
                    message: message.clone(),
                }))?;
                return Err(ServerLoopError::Refused(message));
            }
        }
    }
}

/// Opens the output writers and input readers and publishes the initial state (window
/// 0, tick 0) before `Ready`, so the orchestrator can map it for window 1 (the geometry
/// is published already).
fn start<S: Solver>(
    node: &iceoryx2::node::Node<channel::Svc>,
    names: &ServiceNames,
    solver: &S,
    built: Built,
    geometry: GeometryPublisher,
    setup: &crate::Setup,
) -> Result<Running, ProtoError> {
    let tick_seconds = setup.tick_seconds;
    let mut writers = Vec::new();
    for spec in &built.outputs {
        let len = (spec.entities as usize) * (spec.components as usize);
        let ch = FieldChannel::open(node, names, spec.id)?;
        writers.push((spec.id, ch.writer(len, spec.components)?));
    }
    let inputs = solver
        .inputs()
        .into_iter()
        .map(|id| {
            setup
                .fed
                .contains(&id)
                .then(|| FieldChannel::open(node, names, id)?.reader())
                .transpose()
        })
        .collect::<Result<_, _>>()?;
    let r = Running {
        specs: built.outputs,
        writers,
        inputs,
        geometry,
        tick_seconds,
        window: 0,
        tick: 0,
        committed: None,
        record: None,
        records_published: 0,
    };
    r.publish_outputs(solver, stamp_at(0, 0, 0, tick_seconds))?;
    Ok(r)
}

fn restore<S: Solver>(
    solver: &mut S,
    role: Role,
    opts: &ServerOptions,
    r: &mut Running,
    from: RestoreFrom,
) -> Result<ToOrchestrator, String> {
    let (window, tick) = match from {
        RestoreFrom::Committed => {
            let Some((window, tick, state)) = &r.committed else {
                return Err(
                    "restore asked for the committed state, but nothing was committed".into(),
                );
            };
            solver.restore(state)?;
            (*window, *tick)
        }
        RestoreFrom::Checkpoint(c) => {
            if c.server != role.process_name() {
                return Err(format!(
                    "the checkpoint of window {} was written by {}, not by {role}",
                    c.window, c.server
                ));
            }
            if c.build_id != opts.build_id {
                tracing::warn!(
                    theirs = %c.build_id, ours = %opts.build_id,
                    "restoring a checkpoint written by another build"
                );
            }
            solver.restore(&c.state)?;
            (c.window, c.end_tick)
        }
    };
    r.window = window;
    r.tick = tick;
    r.publish_outputs(solver, stamp_at(window, 0, tick, r.tick_seconds))
        .map_err(|e| e.to_string())?;
    Ok(ToOrchestrator::Restored { window })
}

/// Publishes the record of the current state, which must be the end of `window`.
fn record<S: Solver>(
    node: &iceoryx2::node::Node<channel::Svc>,
    names: &ServiceNames,
    role: Role,
    solver: &S,
    r: &mut Running,
    window: u64,
) -> Result<ToOrchestrator, String> {
    if window != r.window {
        return Err(format!(
            "a record of window {window} was asked for, but the state is at the end of window {}",
            r.window
        ));
    }
    let fields = solver.record_fields()?;
    let values: usize = fields.iter().map(|f| f.values.len()).sum();
    let record = ServerRecord {
        window,
        tick: r.tick,
        time: r.tick as f64 * r.tick_seconds,
        fields,
    };
    if r.record.is_none() {
        let ch = channel::RecordChannel::open(node, names, channel::RecordSource::Server(role))
            .map_err(|e| e.to_string())?;
        r.record = Some(ch.writer().map_err(|e| e.to_string())?);
    }
    let writer = r.record.as_ref().expect("opened above");
    writer.publish(window, &record).map_err(|e| e.to_string())?;
    r.records_published += 1;
    Ok(ToOrchestrator::Recorded {
        window,
        values: values as u64,
    })
}

fn run_step<S: Solver>(
    solver: &mut S,
    step: &StepCommand,
    r: &mut Running,
) -> Result<ToOrchestrator, String> {
    // Hold the samples (zero-copy views into shared memory) while the solver reads them.
    let mut samples = Vec::with_capacity(r.inputs.len());
    for reader in &r.inputs {
        // The solver checks the lengths of its inputs against its discretization.
        let expect = Expect {
            window: step.window,
            iteration: step.iteration,
            len: None,
        };
        samples.push(
            reader
                .as_ref()
                .map(|reader| reader.read(expect))
                .transpose()
                .map_err(|e| e.to_string())?,
        );
    }
    let views: Vec<Option<&[f64]>> = samples
        .iter()
        .map(|s| s.as_ref().map(|s| s.payload()))
        .collect();
    let t_start = step.start_tick as f64 * r.tick_seconds;
    let t_end = step.end_tick as f64 * r.tick_seconds;
    let started = Instant::now();
    let report = solver.step(t_start, t_end, &views)?;
    let result = StepResult {
        window: step.window,
        qois: report.qois,
        compute_seconds: started.elapsed().as_secs_f64(),
        counters: report.counters,
    };
    drop(views);
    drop(samples);
    r.window = step.window;
    r.tick = step.end_tick;
    r.publish_outputs(
        solver,
        stamp_at(step.window, step.iteration, step.end_tick, r.tick_seconds),
    )
    .map_err(|e| e.to_string())?;
    Ok(ToOrchestrator::StepDone(result))
}

fn next_command(
    node: &iceoryx2::node::Node<channel::Svc>,
    link: &ControlLink,
    parent: libc::pid_t,
    geometry: Option<&GeometryPublisher>,
    timeout: Option<Duration>,
) -> Result<channel::RawControl, ServerLoopError> {
    let start = Instant::now();
    loop {
        if let Some(msg) = link.rx.try_recv()? {
            return Ok(msg);
        }
        if let Some(g) = geometry {
            g.serve()?;
        }
        // SAFETY: getppid has no preconditions and cannot fail.
        if unsafe { libc::getppid() } != parent {
            return Err(ServerLoopError::OrphanedByOrchestrator);
        }
        if node.wait(Duration::ZERO).is_err() {
            return Err(ServerLoopError::Terminated);
        }
        if let Some(t) = timeout {
            if start.elapsed() >= t {
                return Err(ServerLoopError::NoCommand(t));
            }
        }
        link.rx.wait(POLL)?;
    }
}

/// Declares the field specs of a solver's outputs.
pub fn field_spec(id: FieldId, entities: usize, components: u32) -> FieldSpec {
    FieldSpec {
        id,
        entities: entities as u64,
        components,
    }
}

/// The command line every server takes (see the module documentation).
#[derive(Debug, Clone, clap::Parser)]
pub struct ServerArgs {
    #[command(subcommand)]
    pub command: ServerCommand,
}

#[derive(Debug, Clone, clap::Subcommand)]
pub enum ServerCommand {
    /// Serve one run: open its services, handshake, step until shutdown.
    Serve {
        /// Run id prefixing every service of the run.
        #[arg(long)]
        run_id: String,
        /// Announce this protocol version instead of the real one (tests the
        /// orchestrator's refusal of a mismatched server).
        #[arg(long, hide = true)]
        announce_protocol_version: Option<u32>,
        /// Leave this capability out of the hello (tests the orchestrator with a build
        /// that lacks it); repeatable.
        #[arg(long, hide = true)]
        withhold_capability: Vec<String>,
    },
    /// Check this server's table of a run config (parse, validate, build the
    /// discretization); print a report (TOML) on stdout, or the error on stderr (exit 2).
    Check {
        /// The run configuration (TOML).
        config: std::path::PathBuf,
    },
}

/// Exit code of `check` for a config this server refuses.
pub const CHECK_REFUSED: u8 = 2;

/// `EXE check CONFIG`: reads the file, takes the server's table, sets the solver up.
fn check<S: Solver>(
    role: Role,
    build_id: String,
    solver: &mut S,
    config: &Path,
) -> Result<CheckReport, String> {
    let file = config.display();
    let text = std::fs::read_to_string(config)
        .map_err(|e| format!("{file}: cannot read the file: {e}"))?;
    let root: toml::Table =
        toml::from_str(&text).map_err(|e| format!("{file}: {}", e.to_string().trim_end()))?;
    let key = role.key();
    let table = match root.get(key) {
        Some(toml::Value::Table(t)) => t,
        Some(_) => return Err(format!("{file}: `{key}`: must be a table")),
        None => return Err(format!("{file}: `{key}`: the table is missing")),
    };
    let table_text = toml::to_string(table).map_err(|e| format!("{file}: `{key}`: {e}"))?;
    let base_dir = config.parent().unwrap_or(Path::new("."));
    let mut geometry = None;
    solver
        .check(
            &ServerTable {
                toml: &table_text,
                config_file: config,
                base_dir,
            },
            &mut |g| {
                geometry = Some(g);
                Ok(())
            },
        )
        .map_err(|e| format!("{file}: {e}"))?;
    let geometry = geometry.ok_or_else(|| format!("{file}: the set-up gave no geometry"))?;
    let entities = match &geometry {
        Geometry::Mesh(m) => m.points.len() as u64 / u64::from(m.dim.max(1)),
        Geometry::Particles(p) => p.volumes.len() as u64,
    };
    Ok(CheckReport {
        server: role.process_name().to_string(),
        build_id,
        protocol_version: crate::PROTOCOL_VERSION,
        dim: geometry.dim(),
        entities,
        gives: solver.gives(),
        takes: solver.inputs(),
    })
}

/// Logs of every continua process: to stderr, `RUST_LOG` filtering (default `info`),
/// colours only on a terminal (a log file or a pipe gets plain text); iceoryx2's own
/// logs below `Error` silenced.
pub fn init_logs() {
    init_logs_at("info");
}

/// Logs to stderr at `default` (a `tracing` filter such as `info` or `warn`) unless
/// `RUST_LOG` says otherwise; colour only when stderr is a terminal and `NO_COLOR` is not
/// set (<https://no-color.org>), so a log piped to a file holds no escape codes.
pub fn init_logs_at(default: &str) {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| default.into()),
        )
        .with_ansi(colour_logs())
        .with_writer(std::io::stderr)
        .init();
    channel::quiet_iceoryx_logs();
}

/// Whether logs may use colour: stderr is a terminal and `NO_COLOR` is unset or empty.
pub fn colour_logs() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

/// The whole `main` of a server process: parse the command line, log to stderr, then
/// serve until shutdown or check a config, and map the outcome to an exit code.
pub fn main<S: Solver>(role: Role, build_id: String, solver: &mut S) -> std::process::ExitCode {
    use clap::Parser;
    let args = ServerArgs::parse();
    init_logs();
    match args.command {
        ServerCommand::Check { config } => match check(role, build_id, solver, &config) {
            Ok(report) => {
                print!("{}", toml::to_string(&report).unwrap_or_default());
                std::process::ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{e}");
                std::process::ExitCode::from(CHECK_REFUSED)
            }
        },
        ServerCommand::Serve {
            run_id,
            announce_protocol_version,
            withhold_capability,
        } => {
            let opts = ServerOptions {
                run_id,
                announced_version: announce_protocol_version.unwrap_or(crate::PROTOCOL_VERSION),
                build_id,
                withheld_capabilities: withhold_capability,
            };
            match run(role, &opts, solver) {
                Ok(()) => std::process::ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("{role}: error: {e}");
                    std::process::ExitCode::FAILURE
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Rock {
        permeability: f64,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Table {
        rock: Rock,
    }

    fn parse(text: &str) -> Result<Table, String> {
        ServerTable {
            toml: text,
            config_file: Path::new("run.toml"),
            base_dir: Path::new("."),
        }
        .parse("flow")
    }

    #[test]
    fn a_bad_value_in_a_server_table_names_the_full_key() {
        assert!(parse("[rock]\npermeability = 1e-15\n").is_ok());
        let e = parse("[rock]\npermeability = \"abc\"\n").unwrap_err();
        assert!(e.starts_with("`flow.rock.permeability`: "), "{e}");
        let e = parse("[rock]\npermeability = 1.0\nporosity = 0.1\n").unwrap_err();
        assert!(
            e.starts_with("`flow.rock`: ") && e.contains("porosity"),
            "{e}"
        );
        let e = parse("").unwrap_err();
        assert!(e.contains("rock"), "{e}");
    }
}
