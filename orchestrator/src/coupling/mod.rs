//! One coupled run: start the servers, handshake, read both geometries, build the
//! coupling plan and its mappings, and advance the staggered scheme window by window.
//!
//! Data flow of window k (covering ticks [(k-1)·n, k·n]), for each server in turn (flow,
//! then solid): every exchange of the plan that feeds it maps its source field (the
//! latest window its giver finished: k-1 for the solid's damage when the flow steps, k
//! for the flow's pressure when the solid steps) and publishes the target stamped k; then
//! the server steps window k and publishes its fields stamped k. The window's row goes
//! to qoi.csv.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::node::Node;
use proto::channel::{
    self, ControlLink, Expect, FieldChannel, FieldReader, FieldWriter, GeometryChannel,
    GeometryReader, Stamp, Svc,
};
use proto::{
    codec, FieldId, Geometry, Hello, Location, QoiValue, Ready, Role, ServiceNames, Setup,
    StepCommand, StepResult, ToOrchestrator, ToServer, PROTOCOL_VERSION,
};

use crate::config::{ImplicitSection, Scheme, ValidatedConfig};
use crate::launch::Servers;
use crate::mapping::{CellsFromParticles, NodalToParticles};
use crate::output::QoiCsv;
use crate::plan::{CouplingPlan, Mapper, MappingKind};
use crate::progress::Progress;
use crate::summary::{RecordingSummary, ServerInfo, Summary, Timing};

mod implicit;
mod recording;
mod state;

use recording::Recording;
pub use state::OrchestratorState;

/// How often a wait looks at the children and the deadline.
const POLL: Duration = Duration::from_millis(50);
/// How long servers get to say goodbye before they are killed.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(5);

pub struct RunOptions {
    pub out_dir: PathBuf,
    pub run_id: String,
    pub progress: bool,
    /// Resume from this checkpoint (`--restart`).
    pub restart: Option<proto::RunCheckpoint>,
}

/// The orchestrator's end of one server.
struct Peer {
    link: ControlLink,
}

struct Session<'a> {
    cfg: &'a ValidatedConfig,
    node: Node<Svc>,
    servers: Servers,
    /// The servers of the run (one or two), in [`Role::ALL`] order.
    peers: Vec<(Role, Peer)>,
    /// Servers that said goodbye (their exit is no failure).
    said_bye: Vec<Role>,
    step_timeout: Duration,
}

impl Session<'_> {
    fn peer(&mut self, role: Role) -> &mut Peer {
        self.peers
            .iter_mut()
            .find(|(r, _)| *r == role)
            .map(|(_, p)| p)
            .unwrap_or_else(|| panic!("the run has no {role}"))
    }

    fn roles(&self) -> Vec<Role> {
        self.peers.iter().map(|(r, _)| *r).collect()
    }

    fn send(&mut self, role: Role, msg: &ToServer) -> Result<()> {
        self.peer(role)
            .link
            .tx
            .send(msg)
            .with_context(|| format!("cannot send to {role}"))
    }

    /// The message of an `Error` `role` left unread, if any (reads its queue).
    fn last_error(&mut self, role: Role) -> Option<String> {
        while let Ok(Some(raw)) = self.peer(role).link.rx.try_recv() {
            if let Ok(ToOrchestrator::Error(e)) =
                codec::decode(&raw.bytes, raw.header.protocol_version)
            {
                return Some(e.message);
            }
        }
        None
    }

    /// Waits for `role`'s next message, watching every child and the deadline.
    fn receive(
        &mut self,
        role: Role,
        timeout: Duration,
        what: &str,
        timeout_key: &str,
    ) -> Result<ToOrchestrator> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(raw) = self.peer(role).link.rx.try_recv()? {
                if raw.header.protocol_version != PROTOCOL_VERSION {
                    bail!(
                        "{role} ({}) speaks protocol version {}, this orchestrator speaks protocol version {}: refusing it",
                        self.cfg.executable(role).display(),
                        raw.header.protocol_version,
                        PROTOCOL_VERSION
                    );
                }
                let msg: ToOrchestrator = codec::decode(&raw.bytes, raw.header.protocol_version)
                    .with_context(|| format!("bad message from {role}"))?;
                if let ToOrchestrator::Error(e) = &msg {
                    bail!("{role} failed while {what}: {}", e.message);
                }
                if let ToOrchestrator::Bye = &msg {
                    self.said_bye.push(role);
                }
                return Ok(msg);
            }
            if let Err(exited) = self.servers.check_alive(&self.said_bye) {
                // A server that failed says why before it exits: report its words.
                for other in self.roles() {
                    if let Some(why) = self.last_error(other) {
                        bail!("{other} failed while {what}: {why} ({exited})");
                    }
                }
                return Err(exited).with_context(|| format!("while {what}"));
            }
            if self.node.wait(Duration::ZERO).is_err() {
                bail!("interrupted by a signal while {what}");
            }
            let now = Instant::now();
            if now >= deadline {
                bail!(
                    "{role} did not answer within {:.1} s while {what} (`{timeout_key}`)",
                    timeout.as_secs_f64()
                );
            }
            self.peer(role).link.rx.wait(POLL.min(deadline - now))?;
        }
    }
}

fn check_hello(role: Role, hello: &Hello, exe: &std::path::Path) -> Result<()> {
    if hello.protocol_version != PROTOCOL_VERSION {
        bail!(
            "{role} ({}) speaks protocol version {}, this orchestrator speaks protocol version {PROTOCOL_VERSION}: refusing it",
            exe.display(),
            hello.protocol_version
        );
    }
    if hello.server != role.process_name() {
        bail!(
            "{} answered as `{}`, expected `{}`",
            exe.display(),
            hello.server,
            role.process_name()
        );
    }
    Ok(())
}

/// The particles of the solid, as it published them.
struct Particles {
    positions: Vec<f64>,
    volumes: Vec<f64>,
}

/// The discretizations of the run's servers, as they published them (a run of one
/// server has one).
struct Discretizations {
    mesh: Option<mesh::Mesh>,
    particles: Option<Particles>,
}

impl Discretizations {
    fn from(flow: Option<Geometry>, solid: Option<Geometry>) -> Result<Discretizations> {
        let mesh = match flow {
            Some(Geometry::Mesh(mg)) => Some(mg),
            Some(_) => bail!("flow-server published particles, expected a mesh"),
            None => None,
        };
        let particles = match solid {
            Some(Geometry::Particles(pg)) => Some(pg),
            Some(_) => bail!("solid-server published a mesh, expected particles"),
            None => None,
        };
        if let (Some(mg), Some(pg)) = (&mesh, &particles) {
            if pg.dim != mg.dim {
                bail!(
                    "flow-server runs in {}D, solid-server in {}D",
                    mg.dim,
                    pg.dim
                );
            }
        }
        let particles = particles
            .map(|pg| {
                let n = pg.volumes.len();
                if pg.positions.len() != n * pg.dim as usize {
                    bail!(
                        "solid-server published {} coordinates for {n} particles in {}D",
                        pg.positions.len(),
                        pg.dim
                    );
                }
                Ok(Particles {
                    positions: pg.positions,
                    volumes: pg.volumes,
                })
            })
            .transpose()?;
        let mesh = mesh
            .map(|mg| {
                mesh::wire::from_geometry(&mg)
                    .map_err(|e| anyhow!("the flow-server's mesh is invalid: {e}"))
            })
            .transpose()?;
        Ok(Discretizations { mesh, particles })
    }

    fn nodes(&self) -> usize {
        self.mesh.as_ref().map_or(0, |m| m.num_nodes())
    }
    fn cells(&self) -> usize {
        self.mesh.as_ref().map_or(0, |m| m.num_cells())
    }
    fn num_particles(&self) -> usize {
        self.particles.as_ref().map_or(0, |p| p.volumes.len())
    }

    fn entities(&self, at: Location) -> usize {
        match at {
            Location::Nodes => self.nodes(),
            Location::Cells => self.cells(),
            Location::Particles => self.num_particles(),
        }
    }

    /// The mapping of exchange `e` (which needs both discretizations).
    fn mapper(&self, e: &crate::plan::Exchange, cfg: &ValidatedConfig) -> Result<Mapper> {
        let (Some(mesh), Some(p)) = (&self.mesh, &self.particles) else {
            bail!("an exchange needs both servers' discretizations");
        };
        let locator = mesh::PointLocator::new(mesh);
        Ok(match e.mapping {
            MappingKind::NodesToParticles => {
                let outside = match e.source {
                    FieldId::Temperature => cfg.config.mapping.outside_temperature,
                    _ => Some(cfg.config.mapping.outside_pressure),
                };
                let m = NodalToParticles::build(
                    mesh,
                    &locator,
                    &p.positions,
                    outside.unwrap_or(f64::NAN),
                );
                if outside.is_none() && m.outside_count() > 0 {
                    bail!(
                        "`mapping.outside_temperature`: {} particles lie outside the flow mesh and the `{}` exchange needs a value for them",
                        m.outside_count(),
                        e.source.key()
                    );
                }
                Mapper::NodesToParticles(m)
            }
            MappingKind::ParticlesToCells(how) => Mapper::ParticlesToCells(
                CellsFromParticles::build(mesh, &locator, &p.positions, &p.volumes)?,
                how,
            ),
        })
    }
}

/// One exchange of the plan, ready to run: read the source, map, publish the target.
struct Route {
    from: Role,
    to: Role,
    target: FieldId,
    reader: FieldReader,
    source_len: usize,
    mapper: Mapper,
    writer: FieldWriter,
    target_len: usize,
}

impl Route {
    /// Maps the source sample of `source_window` and publishes it for `window`, stamped
    /// with the source's tick and time (the state it describes).
    fn run(&self, source_window: u64, window: u64) -> Result<()> {
        let sample = self.reader.read(Expect {
            window: source_window,
            iteration: 0,
            len: Some(self.source_len),
        })?;
        let h = *sample.user_header();
        let stamp = Stamp {
            window,
            iteration: 0,
            tick: h.tick,
            time: h.time,
        };
        let source = sample.payload();
        self.writer
            .publish_from_fn(stamp, self.target_len, |i| self.mapper.value(source, i))?;
        Ok(())
    }

    /// The source sample of (`window`, `iteration`), mapped, with its tick and time.
    fn mapped(&self, window: u64, iteration: u32) -> Result<(Vec<f64>, u64, f64)> {
        let sample = self.reader.read(Expect {
            window,
            iteration,
            len: Some(self.source_len),
        })?;
        let h = *sample.user_header();
        let source = sample.payload();
        let values = (0..self.target_len)
            .map(|i| self.mapper.value(source, i))
            .collect();
        Ok((values, h.tick, h.time))
    }

    /// Publishes `values` (mapped target values) for (`window`, `iteration`), stamped
    /// with the tick and time of the state they describe.
    fn publish(
        &self,
        values: &[f64],
        window: u64,
        iteration: u32,
        tick: u64,
        time: f64,
    ) -> Result<()> {
        let stamp = Stamp {
            window,
            iteration,
            tick,
            time,
        };
        self.writer
            .publish_from_fn(stamp, self.target_len, |i| values[i])?;
        Ok(())
    }
}

/// Mapped values of one exchange with the tick and time of the state they describe.
type RouteValues = (Vec<f64>, u64, f64);

/// An accepted implicit window: the servers' results of its last pass, the diagnostics
/// (`coupling.*` QoIs) and the accepted fields into the flow.
type AcceptedWindow = (
    Vec<(&'static str, StepResult)>,
    Vec<QoiValue>,
    Vec<RouteValues>,
);

/// One window of the implicit scheme (module docs of [`implicit`]).
struct ImplicitWindow<'a> {
    window: u64,
    start_tick: u64,
    end_tick: u64,
    tick_seconds: f64,
    step_timeout: Duration,
    section: &'a ImplicitSection,
}

impl ImplicitWindow<'_> {
    /// Sends `msg` to both servers and waits for each answer, checked by `ok`.
    fn both(
        &self,
        s: &mut Session,
        msg: &ToServer,
        doing: &str,
        ok: impl Fn(&ToOrchestrator) -> bool,
    ) -> Result<()> {
        for role in [Role::Flow, Role::Solid] {
            s.send(role, msg)?;
        }
        for role in [Role::Flow, Role::Solid] {
            let answer = s.receive(role, self.step_timeout, doing, "coupling.step_timeout")?;
            if !ok(&answer) {
                bail!("{role} sent {answer:?} while {doing}");
            }
        }
        Ok(())
    }

    /// Steps `role` through this window as iteration `iteration`.
    fn step(
        &self,
        s: &mut Session,
        role: Role,
        iteration: u32,
        timing: &mut Timing,
        compute_wall: &mut f64,
    ) -> Result<StepResult> {
        let t = Instant::now();
        s.send(
            role,
            &ToServer::Step(StepCommand {
                window: self.window,
                iteration,
                start_tick: self.start_tick,
                end_tick: self.end_tick,
            }),
        )?;
        let window = self.window;
        let msg = s.receive(
            role,
            self.step_timeout,
            &format!("stepping window {window} (iteration {iteration})"),
            "coupling.step_timeout",
        )?;
        let result = qois_and_compute(msg, role, window)?;
        timing.add_step(role, t.elapsed().as_secs_f64(), result.compute_seconds);
        *compute_wall += result.compute_seconds;
        Ok(result)
    }

    /// Runs the window to convergence: the servers' results of the accepted iteration, the
    /// diagnostics (iterations, final residual per iterated field, last ω) and the accepted
    /// fields into the flow. `first_guess`: the last window's accepted fields (`None`: read
    /// the solid's fields as published for the last window, iteration 0).
    fn run(
        &self,
        s: &mut Session,
        routes: &[Route],
        timing: &mut Timing,
        compute_wall: &mut f64,
        first_guess: Option<Vec<RouteValues>>,
        acc: &mut implicit::Accelerator,
    ) -> Result<AcceptedWindow> {
        let (k, imp) = (self.window, self.section);
        let into_flow: Vec<&Route> = routes.iter().filter(|r| r.to == Role::Flow).collect();
        let into_solid: Vec<&Route> = routes.iter().filter(|r| r.to == Role::Solid).collect();
        self.both(
            s,
            &ToServer::Commit,
            &format!("committing the start of window {k}"),
            |m| matches!(m, ToOrchestrator::Committed { window } if *window == k - 1),
        )?;
        let mut x: Vec<Vec<f64>> = match first_guess {
            Some(g) => g.into_iter().map(|(v, _, _)| v).collect(),
            None => into_flow
                .iter()
                .map(|r| r.mapped(k - 1, 0).map(|(v, _, _)| v))
                .collect::<Result<_>>()?,
        };
        acc.start_window();
        let mut residuals = vec![f64::INFINITY; into_flow.len()];
        for it in 0..imp.max_iterations {
            if it > 0 {
                self.both(
                    s,
                    &ToServer::Restore(proto::RestoreFrom::Committed),
                    &format!("restoring the start of window {k}"),
                    |m| matches!(m, ToOrchestrator::Restored { window } if *window == k - 1),
                )?;
            }
            for (r, v) in into_flow.iter().zip(&x) {
                // The state the values describe: the end of this window.
                let time = self.end_tick as f64 * self.tick_seconds;
                r.publish(v, k, it, self.end_tick, time)?;
            }
            let flow = self.step(s, Role::Flow, it, timing, compute_wall)?;
            for r in &into_solid {
                let (v, tick, time) = r
                    .mapped(k, it)
                    .with_context(|| format!("while feeding solid-server for window {k}"))?;
                r.publish(&v, k, it, tick, time)?;
            }
            let solid = self.step(s, Role::Solid, it, timing, compute_wall)?;
            let new: Vec<RouteValues> = into_flow
                .iter()
                .map(|r| r.mapped(k, it))
                .collect::<Result<_>>()?;
            for (f, (xf, (nf, _, _))) in x.iter().zip(&new).enumerate() {
                residuals[f] = implicit::relative_residual(xf, nf);
            }
            tracing::debug!(
                window = k,
                iteration = it,
                ?residuals,
                update = ?acc.diagnostic(),
                "implicit iteration"
            );
            if residuals.iter().all(|r| *r <= imp.tolerance) {
                let mut diagnostics = vec![QoiValue::new("iterations", "-", f64::from(it + 1))];
                for (r, res) in into_flow.iter().zip(&residuals) {
                    diagnostics.push(QoiValue::new(
                        format!("residual_{}", r.target.key()),
                        "-",
                        *res,
                    ));
                }
                let (name, value) = acc.diagnostic();
                diagnostics.push(QoiValue::new(name, "-", value));
                return Ok((
                    vec![(Role::Flow.key(), flow), (Role::Solid.key(), solid)],
                    diagnostics,
                    new,
                ));
            }
            let new: Vec<Vec<f64>> = new.into_iter().map(|(v, _, _)| v).collect();
            acc.update(&mut x, &new);
        }
        let worst = into_flow
            .iter()
            .zip(&residuals)
            .map(|(r, res)| format!("`{}` {res:.3e}", r.target.key()))
            .collect::<Vec<_>>()
            .join(", ");
        bail!(
            "window {k}: the implicit scheme did not converge in {} iterations (`coupling.implicit.max_iterations`; tolerance {:e}): relative residuals {worst}",
            imp.max_iterations,
            imp.tolerance
        )
    }
}

fn check_output(ready: &Ready, role: Role, id: FieldId, entities: usize) -> Result<()> {
    match ready.outputs.iter().find(|s| s.id == id) {
        Some(s) if s.entities as usize == entities && s.components == 1 => Ok(()),
        Some(s) => bail!(
            "{role} announces `{}` with {} entities x {} components, expected {entities} x 1",
            id.key(),
            s.entities,
            s.components
        ),
        None => bail!("{role} does not announce the `{}` field", id.key()),
    }
}

fn qois_and_compute(msg: ToOrchestrator, role: Role, window: u64) -> Result<StepResult> {
    match msg {
        ToOrchestrator::StepDone(r) if r.window == window => Ok(r),
        ToOrchestrator::StepDone(r) => {
            bail!("{role} finished window {}, expected {window}", r.window)
        }
        other => bail!("{role} sent {other:?} instead of finishing window {window}"),
    }
}

/// Runs the configured coupled simulation. On error the servers are stopped,
/// and whatever windows finished are already in qoi.csv.
pub fn run(cfg: &ValidatedConfig, opts: &RunOptions, summary: &mut Summary) -> Result<()> {
    let started = Instant::now();
    std::fs::create_dir_all(&opts.out_dir).with_context(|| {
        format!(
            "cannot create the output directory {}",
            opts.out_dir.display()
        )
    })?;
    let names = ServiceNames::new(&opts.run_id)?;
    let node = channel::create_node(&names.orchestrator_node())?;
    let roles = cfg.roles();
    let peers = roles
        .iter()
        .map(|&role| {
            Ok((
                role,
                Peer {
                    link: ControlLink::create_for_orchestrator(&node, &names, role)?,
                },
            ))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut fields = std::collections::HashMap::new();
    for id in FieldId::ALL {
        fields.insert(id, FieldChannel::create(&node, &names, id)?);
    }
    // Subscribe to every configured source before the servers start: field services keep
    // no history, and the servers publish their initial state (window 0) at setup.
    let mut sources: std::collections::HashMap<FieldId, FieldReader> = Default::default();
    for (source, _) in &cfg.exchanges {
        if !sources.contains_key(source) {
            sources.insert(*source, fields[source].reader()?);
        }
    }
    // Second subscribers of the fields the end-of-run maps show: they keep the newest
    // sample, so a run that records nothing can still draw its last window.
    let map_readers: Vec<(FieldId, FieldReader)> =
        [FieldId::Pressure, FieldId::Damage, FieldId::Displacement]
            .into_iter()
            .map(|id| Ok((id, fields[&id].reader()?)))
            .collect::<Result<_>>()?;
    // Every role's geometry service exists (recorders subscribe to both); only the run's
    // servers publish theirs.
    let geometry_readers: Vec<(Role, GeometryReader)> = Role::ALL
        .into_iter()
        .map(|role| {
            Ok((
                role,
                GeometryChannel::create(&node, &names, role)?.subscriber()?,
            ))
        })
        .collect::<Result<_>>()?;

    let mut recording = Recording::create(&node, &names, cfg)?;
    let mut s = Session {
        cfg,
        node,
        servers: Servers::default(),
        peers,
        said_bye: Vec::new(),
        step_timeout: Duration::from_secs_f64(cfg.config.coupling.step_timeout),
    };
    recording.spawn(cfg, &opts.run_id, &opts.out_dir)?;
    for &role in &roles {
        let pid = s
            .servers
            .spawn(role, cfg.executable(role), cfg.args(role), &opts.run_id)?;
        tracing::info!(%role, pid, exe = %cfg.executable(role).display(), "started");
    }
    let setup_timeout = Duration::from_secs_f64(cfg.config.coupling.setup_timeout);
    let mut hellos = Vec::new();
    for &role in &roles {
        let msg = s.receive(role, setup_timeout, "starting up", "coupling.setup_timeout")?;
        let ToOrchestrator::Hello(hello) = msg else {
            bail!("{role} sent {msg:?} before its hello");
        };
        check_hello(role, &hello, cfg.executable(role))?;
        if !hello.dimensions.contains(&(cfg.dim as u32)) {
            bail!(
                "{role} ({}) runs in {:?}D only, this run is {}D",
                hello.build_id,
                hello.dimensions,
                cfg.dim
            );
        }
        tracing::info!(%role, build = %hello.build_id, "handshake ok");
        summary.servers.push(ServerInfo {
            role: role.process_name().to_string(),
            executable: cfg.executable(role).display().to_string(),
            build_id: hello.build_id.clone(),
            sha256: crate::summary::file_sha256(cfg.executable(role)),
            protocol_version: hello.protocol_version,
            pid: hello.pid,
        });
        hellos.push((role, hello));
    }
    recording.set_capabilities(&hellos);
    if cfg.config.coupling.scheme == Scheme::Implicit {
        for (role, hello) in &hellos {
            if !hello
                .capabilities
                .iter()
                .any(|c| c == proto::CAPABILITY_CHECKPOINT)
            {
                bail!(
                    "`coupling.scheme = \"implicit\"` repeats windows from an in-memory snapshot, and {role} ({}) does not offer the `{}` capability",
                    hello.build_id,
                    proto::CAPABILITY_CHECKPOINT
                );
            }
        }
        if roles.len() != 2 {
            bail!("`coupling.scheme = \"implicit\"` needs both servers");
        }
    }
    let plan = CouplingPlan::build(
        &cfg.exchanges,
        &hellos
            .iter()
            .map(|(r, h)| (*r, h.into()))
            .collect::<Vec<_>>(),
    )?;
    let tick = cfg.config.coupling.tick;
    let build_of = |role: Role| {
        hellos
            .iter()
            .find(|(r, _)| *r == role)
            .map(|(_, h)| h.build_id.clone())
            .unwrap_or_default()
    };
    let recorder_section = cfg.config.recorder.clone().unwrap_or_default();
    let info = proto::RunInfo {
        run_id: opts.run_id.clone(),
        config_file: cfg.path.display().to_string(),
        config_text: std::fs::read_to_string(&cfg.path)
            .with_context(|| format!("cannot read {}", cfg.path.display()))?,
        roles: roles.clone(),
        flow_build_id: build_of(Role::Flow),
        solid_build_id: build_of(Role::Solid),
        orchestrator_build_id: build_id(),
        tick_seconds: tick,
        record_every: recorder_section.every,
        checkpoint_every: recorder_section.checkpoint_every,
        windows_planned: cfg.config.coupling.windows,
    };
    for &role in &roles {
        let config_toml = cfg
            .server_table(role)
            .context("cannot serialise a server table")?;
        s.send(
            role,
            &ToServer::Setup(Setup {
                run_id: opts.run_id.clone(),
                config_toml,
                config_file: cfg.path.display().to_string(),
                base_dir: cfg.base_dir().display().to_string(),
                tick_seconds: tick,
                fed: plan.into_role(role).map(|e| e.target).collect(),
            }),
        )?;
    }
    let mut ready = Vec::new();
    for &role in &roles {
        match s.receive(role, setup_timeout, "setting up", "coupling.setup_timeout")? {
            ToOrchestrator::Ready(r) => ready.push((role, r)),
            other => bail!("{role} sent {other:?} instead of being ready"),
        }
    }
    let mut geometries = [None, None];
    for (role, reader) in geometry_readers.iter().filter(|(r, _)| roles.contains(r)) {
        let g = reader
            .receive(setup_timeout)?
            .ok_or_else(|| anyhow!("{role} was ready but its geometry did not arrive"))?;
        geometries[role.wire() as usize] = Some(g);
    }
    let [flow_geometry, solid_geometry] = geometries;
    let map_geometry = (flow_geometry.clone(), solid_geometry.clone());
    let disc = Discretizations::from(flow_geometry, solid_geometry)?;
    for (role, r) in &ready {
        for d in &r.derived {
            summary.derived.insert(
                format!("{}.{}", role.key(), d.name),
                crate::summary::DerivedSummary::from_wire(d),
            );
        }
    }
    let mut routes = Vec::new();
    for e in &plan.exchanges {
        let (_, giver) = ready
            .iter()
            .find(|(r, _)| *r == e.from)
            .expect("both ready");
        let source_len = disc.entities(e.source.location());
        check_output(giver, e.from, e.source, source_len)?;
        let target_len = disc.entities(e.target.location());
        routes.push(Route {
            from: e.from,
            to: e.to,
            target: e.target,
            // the plan gives each source one exchange
            reader: sources.remove(&e.source).expect("a reader per source"),
            source_len,
            mapper: disc.mapper(e, cfg)?,
            writer: fields[&e.target].writer(target_len, 1)?,
            target_len,
        });
    }
    tracing::info!(
        nodes = disc.nodes(),
        cells = disc.cells(),
        particles = disc.num_particles(),
        exchanges = routes.len(),
        "coupling plan and mappings built"
    );
    summary.discretization.nodes = disc.nodes();
    summary.discretization.cells = disc.cells();
    summary.discretization.particles = disc.num_particles();
    let mut csv = QoiCsv::create(&opts.out_dir, tick)?;
    let mut state = OrchestratorState::default();
    if let Some(checkpoint) = &opts.restart {
        state = restart(&mut s, checkpoint, &info)?;
        for row in &state.qoi_rows {
            csv.write_values(
                row.window,
                row.window * cfg.ticks_per_window,
                &state.qoi_columns,
                &row.values,
            )
            .with_context(|| format!("cannot write {}", csv.path().display()))?;
        }
        summary.restarted_from = Some(state.window);
        summary.windows_completed = state.window;
        summary.counters = state.counters.clone();
    }
    summary.timing.setup_seconds = started.elapsed().as_secs_f64();
    recording.wait_for_owned(&mut s, setup_timeout)?;
    let start_tick = state.window * cfg.ticks_per_window;
    recording.after_window(
        &mut s,
        &info,
        &state,
        start_tick,
        start_tick as f64 * tick,
        true,
        state.window == cfg.config.coupling.windows,
    )?;

    let coupling = &cfg.config.coupling;
    let step_timeout = Duration::from_secs_f64(coupling.step_timeout);
    let mut progress = Progress::new(coupling.windows, state.window, opts.progress);
    let mut timing = Timing::default();
    let mut compute_wall_seconds = 0.0;
    // The implicit scheme's accepted fields into the flow of the last window (the next
    // window's first guess); `None` at the start and after a restart.
    let mut accepted: Option<Vec<RouteValues>> = None;
    let loop_start = Instant::now();
    let index = |role: Role| role.wire() as usize;
    let mut accelerator = implicit::Accelerator::new(&coupling.implicit);
    for window in state.window + 1..=coupling.windows {
        let start_tick = (window - 1) * cfg.ticks_per_window;
        let end_tick = window * cfg.ticks_per_window;
        let cmd = StepCommand {
            window,
            iteration: 0,
            start_tick,
            end_tick,
        };
        let _span = tracing::info_span!("window", window).entered();
        let mut results = Vec::with_capacity(2);
        let mut diagnostics: Vec<QoiValue> = Vec::new();
        if coupling.scheme == Scheme::Implicit {
            let w = ImplicitWindow {
                window,
                start_tick,
                end_tick,
                tick_seconds: tick,
                step_timeout,
                section: &coupling.implicit,
            };
            let (r, d, accepted_x) = w.run(
                &mut s,
                &routes,
                &mut timing,
                &mut compute_wall_seconds,
                accepted.take(),
                &mut accelerator,
            )?;
            results = r;
            diagnostics = d;
            accepted = Some(accepted_x);
            for role in [Role::Flow, Role::Solid] {
                state.finished[index(role)] = window;
            }
        } else {
            // Staggered: feed, step and finish each server in turn (the solid gets the
            // pressure of this window). Parallel: feed both from the last window, start both,
            // then finish both, so both cores work at once.
            let groups: Vec<Vec<Role>> = match coupling.scheme {
                Scheme::Staggered | Scheme::Implicit => roles.iter().map(|&r| vec![r]).collect(),
                Scheme::Parallel => vec![roles.clone()],
            };
            for group in &groups {
                let t = Instant::now();
                for &role in group {
                    for route in routes.iter().filter(|r| r.to == role) {
                        route
                            .run(state.finished[index(route.from)], window)
                            .with_context(|| format!("while feeding {role} for window {window}"))?;
                    }
                }
                timing.mapping_seconds += t.elapsed().as_secs_f64();
                let t = Instant::now();
                for &role in group {
                    s.send(role, &ToServer::Step(cmd))?;
                }
                for &role in group {
                    let msg = s.receive(
                        role,
                        step_timeout,
                        &format!("stepping window {window}"),
                        "coupling.step_timeout",
                    )?;
                    let result = qois_and_compute(msg, role, window)?;
                    timing.add_step(role, t.elapsed().as_secs_f64(), result.compute_seconds);
                    results.push((role.key(), result));
                }
                // The servers of a group compute at the same time: the group's wall-clock
                // compute is its slowest server's.
                compute_wall_seconds += results[results.len() - group.len()..]
                    .iter()
                    .map(|(_, r)| r.compute_seconds)
                    .fold(0.0, f64::max);
                for &role in group {
                    state.finished[index(role)] = window;
                }
            }
        }
        let time = end_tick as f64 * tick;
        let mut qois: Vec<(&str, &[QoiValue])> = results
            .iter()
            .map(|(k, r)| (*k, r.qois.as_slice()))
            .collect();
        if !diagnostics.is_empty() {
            qois.push(("coupling", diagnostics.as_slice()));
        }
        let (columns, values) = crate::output::flatten_qois(&qois);
        csv.write_values(window, end_tick, &columns, &values)
            .with_context(|| format!("cannot write {}", csv.path().display()))?;
        state.window = window;
        state.qoi_columns = columns;
        state.qoi_rows.push(proto::QoiRow {
            window,
            time,
            values,
        });
        summary.windows_completed = window;
        summary.final_time = time;
        summary.final_qois = results
            .iter()
            .flat_map(|(k, r)| prefixed(&r.qois, k))
            .collect();
        for (k, r) in &results {
            for (name, v) in &r.counters {
                *state.counters.entry(format!("{k}.{name}")).or_insert(0) += v;
            }
        }
        summary.counters = state.counters.clone();
        recording.after_window(
            &mut s,
            &info,
            &state,
            end_tick,
            time,
            false,
            window == coupling.windows,
        )?;
        progress.window_done(window, &crate::output::tick_time(end_tick, tick));
    }
    recording.finish(&mut s)?;
    if !recording.recorded(state.window) {
        let time = (state.window * cfg.ticks_per_window) as f64 * tick;
        match last_window_maps(
            &opts.out_dir,
            &map_readers,
            &map_geometry,
            state.window,
            time,
        ) {
            Ok(paths) => summary
                .plots
                .extend(crate::plot::names(&opts.out_dir, &paths)),
            Err(e) => tracing::warn!("no field maps: {e:#}"),
        }
    }
    summary.recording = Some(RecordingSummary {
        records: recording.records,
        checkpoints: recording.checkpoints,
        values: recording.values,
        waiting_seconds: recording.waiting_seconds,
    });
    progress.finish();
    timing.coupling_seconds = loop_start.elapsed().as_secs_f64();
    timing.setup_seconds = summary.timing.setup_seconds;
    timing.exchange_seconds = timing.coupling_seconds - compute_wall_seconds;
    summary.timing = timing;

    for &role in &roles {
        s.send(role, &ToServer::Shutdown)?;
    }
    for &role in &roles {
        match s.receive(role, SHUTDOWN_GRACE, "shutting down", "(fixed)") {
            Ok(ToOrchestrator::Bye) => {}
            Ok(other) => tracing::warn!(%role, "sent {other:?} instead of goodbye"),
            Err(e) => tracing::warn!(%role, "did not shut down cleanly: {e:#}"),
        }
    }
    let killed = s.servers.finish(SHUTDOWN_GRACE);
    if !killed.is_empty() {
        tracing::warn!("had to kill {killed:?} at shutdown");
    }
    Ok(())
}

/// The maps of the last window from the newest exchanged samples (a run that recorded
/// nothing).
fn last_window_maps(
    out: &std::path::Path,
    readers: &[(FieldId, FieldReader)],
    (flow, solid): &(Option<Geometry>, Option<Geometry>),
    window: u64,
    time: f64,
) -> Result<Vec<PathBuf>> {
    let mesh = match flow {
        Some(Geometry::Mesh(m)) => Some(m),
        _ => None,
    };
    let particles = match solid {
        Some(Geometry::Particles(p)) => Some(p),
        _ => None,
    };
    let mut samples = std::collections::HashMap::new();
    for (id, reader) in readers {
        let expect = Expect {
            window,
            iteration: 0,
            len: None,
        };
        if let Ok(sample) = reader.read(expect) {
            samples.insert(*id, sample);
        }
    }
    let values = |id: FieldId| samples.get(&id).map(|s| s.payload());
    crate::plot::field_maps(
        out,
        &crate::plot::MapFields {
            window,
            time,
            mesh,
            pressure: values(FieldId::Pressure),
            particles,
            damage: values(FieldId::Damage),
            displacement: values(FieldId::Displacement),
        },
    )
}

/// Puts both servers and the orchestrator back to the end of the checkpoint's window.
fn restart(
    s: &mut Session,
    checkpoint: &proto::RunCheckpoint,
    info: &proto::RunInfo,
) -> Result<OrchestratorState> {
    if checkpoint.orchestrator_build_id != info.orchestrator_build_id {
        tracing::warn!(
            theirs = %checkpoint.orchestrator_build_id,
            ours = %info.orchestrator_build_id,
            "restarting from a checkpoint another orchestrator build wrote"
        );
    }
    let state = OrchestratorState::decode(&checkpoint.orchestrator)?;
    if state.window != checkpoint.window {
        bail!(
            "the checkpoint is of window {} but its orchestrator state of window {}",
            checkpoint.window,
            state.window
        );
    }
    if state.window > info.windows_planned {
        bail!(
            "the checkpoint is of window {}, but this run has only {} windows (`coupling.windows`)",
            state.window,
            info.windows_planned
        );
    }
    for role in Role::ALL {
        let held = match role {
            Role::Flow => checkpoint.flow.is_some(),
            Role::Solid => checkpoint.solid.is_some(),
        };
        if held && !s.roles().contains(&role) {
            bail!(
                "the checkpoint of window {} holds a {role} state, and this run has no {role}",
                checkpoint.window
            );
        }
    }
    for role in s.roles() {
        let c = match role {
            Role::Flow => &checkpoint.flow,
            Role::Solid => &checkpoint.solid,
        };
        let Some(c) = c else {
            bail!(
                "the checkpoint of window {} holds no {role} state, and this run has a {role}",
                checkpoint.window
            );
        };
        s.send(
            role,
            &ToServer::Restore(proto::RestoreFrom::Checkpoint(c.clone())),
        )?;
        match s.receive(
            role,
            s.step_timeout,
            &format!("restoring window {}", c.window),
            "coupling.step_timeout",
        )? {
            ToOrchestrator::Restored { window } if window == state.window => {}
            other => bail!(
                "{role} sent {other:?} instead of restoring window {}",
                state.window
            ),
        }
    }
    tracing::info!(window = state.window, "restarted from a checkpoint");
    Ok(state)
}

/// This orchestrator's build id.
pub fn build_id() -> String {
    proto::build_id(env!("CARGO_PKG_NAME"), env!("CARGO_PKG_VERSION"))
}

fn prefixed<'a>(qois: &'a [QoiValue], prefix: &'a str) -> impl Iterator<Item = (String, f64)> + 'a {
    qois.iter()
        .map(move |q| (format!("{prefix}.{}", q.name), q.value))
}
