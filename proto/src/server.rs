//! The server side of the protocol, shared by every solver process: handshake,
//! setup, one step per command, shutdown. A solver only implements [`Solver`];
//! this loop owns the message sequence, the field channels and the waits.

use std::time::{Duration, Instant};

use crate::channel::{self, ControlLink, FieldChannel, FieldReader, FieldWriter, Stamp};
use crate::{
    codec, FieldId, FieldSpec, Hello, ProtoError, Ready, Role, ServerError, ServiceNames, Setup,
    StepCommand, StepResult, ToOrchestrator, ToServer,
};

/// How long a server waits for the first command before it gives up.
const FIRST_COMMAND_TIMEOUT: Duration = Duration::from_secs(30);
/// Longest single blocking wait; between waits the server checks its parent.
const POLL: Duration = Duration::from_millis(200);

/// What the loop needs from a solver.
pub trait Solver {
    /// The fields this solver reads each window, in the order [`Solver::step`] gets them.
    fn inputs(&self) -> Vec<FieldId>;
    /// The fields this solver publishes after each window.
    fn gives(&self) -> Vec<FieldId>;
    /// Spatial dimensions this build can run in.
    fn dimensions(&self) -> Vec<u32>;
    /// Optional features this build offers (e.g. `checkpoint`).
    fn capabilities(&self) -> Vec<String> {
        Vec::new()
    }
    /// Builds the discretization from the server's config table (TOML text).
    fn setup(&mut self, setup: &Setup) -> Result<Ready, String>;
    /// Advances over `[t_start, t_end]` (s) with this window's input fields.
    fn step(&mut self, t_start: f64, t_end: f64, inputs: &[&[f64]]) -> Result<StepReport, String>;
    /// The current values of an output field announced in [`Ready::outputs`].
    fn output(&self, id: FieldId) -> &[f64];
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

struct Outputs {
    writers: Vec<(FieldId, FieldWriter)>,
}

/// Runs the server until the orchestrator says `Shutdown` (Ok) or something fails (Err).
pub fn run<S: Solver>(
    role: Role,
    opts: &ServerOptions,
    solver: &mut S,
) -> Result<(), ServerLoopError> {
    let names = ServiceNames::new(&opts.run_id)?;
    let node = channel::create_node(role.process_name())?;
    let parent = unsafe { libc::getppid() };
    let mut link = ControlLink::open_for_server(&node, &names, role, opts.announced_version)?;
    link.tx.send(&ToOrchestrator::Hello(Hello {
        server: role.process_name().to_string(),
        build_id: opts.build_id.clone(),
        protocol_version: opts.announced_version,
        pid: std::process::id(),
        dimensions: solver.dimensions(),
        capabilities: solver.capabilities(),
        gives: solver.gives(),
        takes: solver.inputs(),
    }))?;
    tracing::info!(run_id = %opts.run_id, "{} sent its hello", role);

    let mut inputs: Vec<FieldReader> = Vec::new();
    let mut outputs: Option<Outputs> = None;
    let mut tick_seconds = 0.0;
    let mut first = true;
    loop {
        let msg = next_command(
            &node,
            &link,
            parent,
            if first {
                Some(FIRST_COMMAND_TIMEOUT)
            } else {
                None
            },
        )?;
        first = false;
        if msg.header.protocol_version != opts.announced_version {
            return Err(ServerLoopError::VersionMismatch {
                ours: opts.announced_version,
                theirs: msg.header.protocol_version,
            });
        }
        let cmd: ToServer = codec::decode(&msg.bytes, msg.header.protocol_version)?;
        match cmd {
            ToServer::Setup(setup) => match solver.setup(&setup) {
                Ok(ready) => {
                    tick_seconds = setup.tick_seconds;
                    let mut writers = Vec::new();
                    for spec in &ready.outputs {
                        let len = (spec.entities as usize) * (spec.components as usize);
                        let ch = FieldChannel::open(&node, &names, spec.id)?;
                        writers.push((spec.id, ch.writer(len, spec.components)?));
                    }
                    // The initial state (window 0, tick 0) goes out before `Ready`,
                    // so the orchestrator can map it for the first window.
                    let initial = Stamp {
                        window: 0,
                        iteration: 0,
                        tick: 0,
                        time: 0.0,
                    };
                    for (id, writer) in &writers {
                        writer.publish(initial, solver.output(*id))?;
                    }
                    outputs = Some(Outputs { writers });
                    inputs = solver
                        .inputs()
                        .into_iter()
                        .map(|id| FieldChannel::open(&node, &names, id)?.reader())
                        .collect::<Result<_, _>>()?;
                    link.tx.send(&ToOrchestrator::Ready(ready))?;
                }
                Err(message) => {
                    link.tx.send(&ToOrchestrator::Error(ServerError {
                        message: message.clone(),
                    }))?;
                    return Err(ServerLoopError::Refused(message));
                }
            },
            ToServer::Step(step) => {
                let Some(outs) = outputs.as_ref() else {
                    let message = "a step command came before setup".to_string();
                    link.tx.send(&ToOrchestrator::Error(ServerError {
                        message: message.clone(),
                    }))?;
                    return Err(ServerLoopError::Refused(message));
                };
                match run_step(solver, &step, tick_seconds, &inputs, outs) {
                    Ok(result) => link.tx.send(&ToOrchestrator::StepDone(result))?,
                    Err(message) => {
                        link.tx.send(&ToOrchestrator::Error(ServerError {
                            message: message.clone(),
                        }))?;
                        return Err(ServerLoopError::Refused(message));
                    }
                }
            }
            ToServer::Shutdown => {
                link.tx.send(&ToOrchestrator::Bye)?;
                tracing::info!("{} shut down on request", role);
                return Ok(());
            }
        }
    }
}

fn run_step<S: Solver>(
    solver: &mut S,
    step: &StepCommand,
    tick_seconds: f64,
    inputs: &[FieldReader],
    outputs: &Outputs,
) -> Result<StepResult, String> {
    // Hold the samples (zero-copy views into shared memory) while the solver reads them.
    let mut samples = Vec::with_capacity(inputs.len());
    for reader in inputs {
        let sample = reader.latest().map_err(|e| e.to_string())?.ok_or_else(|| {
            format!(
                "no `{}` field arrived for window {}",
                reader.id().key(),
                step.window
            )
        })?;
        let h = *sample.user_header();
        if h.window != step.window || h.iteration != step.iteration {
            return Err(format!(
                "`{}` field is for window {} iteration {}, the command is for window {} iteration {}",
                reader.id().key(),
                h.window,
                h.iteration,
                step.window,
                step.iteration
            ));
        }
        samples.push(sample);
    }
    let views: Vec<&[f64]> = samples.iter().map(|s| s.payload()).collect();
    let t_start = step.start_tick as f64 * tick_seconds;
    let t_end = step.end_tick as f64 * tick_seconds;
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
    let stamp = Stamp {
        window: step.window,
        iteration: step.iteration,
        tick: step.end_tick,
        time: t_end,
    };
    for (id, writer) in &outputs.writers {
        writer
            .publish(stamp, solver.output(*id))
            .map_err(|e| e.to_string())?;
    }
    Ok(result)
}

fn next_command(
    node: &iceoryx2::node::Node<channel::Svc>,
    link: &ControlLink,
    parent: libc::pid_t,
    timeout: Option<Duration>,
) -> Result<channel::RawControl, ServerLoopError> {
    let start = Instant::now();
    loop {
        if let Some(msg) = link.rx.try_recv()? {
            return Ok(msg);
        }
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

/// The command line every server takes: the contract with the orchestrator,
/// which starts servers as `EXE --run-id RUN_ID [config args...]`.
#[derive(Debug, Clone, clap::Parser)]
pub struct ServerArgs {
    /// Run id prefixing every service of the run.
    #[arg(long)]
    pub run_id: String,
    /// Announce this protocol version instead of the real one (tests the
    /// orchestrator's refusal of a mismatched server).
    #[arg(long, hide = true)]
    pub announce_protocol_version: Option<u32>,
}

/// The whole `main` of a server process: parse the command line, log to
/// stderr, serve until shutdown, and map the outcome to an exit code.
pub fn main<S: Solver>(role: Role, build_id: String, solver: &mut S) -> std::process::ExitCode {
    use clap::Parser;
    let args = ServerArgs::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    channel::quiet_iceoryx_logs();
    let opts = ServerOptions {
        run_id: args.run_id,
        announced_version: args
            .announce_protocol_version
            .unwrap_or(crate::PROTOCOL_VERSION),
        build_id,
    };
    match run(role, &opts, solver) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{role}: error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
