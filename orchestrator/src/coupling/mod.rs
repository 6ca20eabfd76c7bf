//! One coupled run: start the servers, handshake, read both geometries, build the
//! coupling plan and its mappings, and advance the configured scheme window by window.
//!
//! Data flow of a staggered window k (ticks [start, end]), for each server in turn (flow,
//! then solid): every exchange of the plan that feeds it maps its source field (the
//! latest window its giver finished: k-1 for the solid's damage when the flow steps, k
//! for the flow's pressure when the solid steps) and publishes the target stamped k; then
//! the server steps window k and publishes its fields stamped k. The window's row goes
//! to qoi.csv. The schemes' attempts are in [`window`]; with `[coupling.adaptive]` an
//! attempt may be refused, both servers restored and the window run again shorter
//! ([`adaptive`]).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use proto::channel::{
    self, ControlLink, Expect, FieldChannel, FieldReader, GeometryChannel, GeometryReader,
};
use proto::{
    FieldId, Geometry, Location, QoiValue, Ready, Role, ServiceNames, Setup, ToOrchestrator,
    ToServer,
};

use crate::config::{Scheme, ValidatedConfig};
use crate::launch::Servers;
use crate::mapping::{CellsFromParticles, Located, NodalToParticles};
use crate::output::QoiCsv;
use crate::plan::{CouplingPlan, Mapper, MappingKind};
use crate::progress::Progress;
use crate::summary::{RecordingSummary, ServerInfo, Summary, Timing};

mod adaptive;
mod implicit;
mod recording;
mod session;
mod state;
mod stop;
mod window;

use adaptive::Verdict;
use session::{check_hello, Peer, Session};
use window::{Route, RouteValues};

use recording::Recording;
pub use state::OrchestratorState;

/// How long servers get to say goodbye before they are killed.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(5);

pub struct RunOptions {
    pub out_dir: PathBuf,
    pub run_id: String,
    pub progress: bool,
    /// Resume from this checkpoint (`--restart`).
    pub restart: Option<proto::RunCheckpoint>,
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
    /// The particles' locations in the mesh (built by the first mapping).
    located: std::sync::OnceLock<Located>,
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
        Ok(Discretizations {
            mesh,
            particles,
            located: std::sync::OnceLock::new(),
        })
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

    /// The mapping of exchange `e` (which needs both discretizations). The particles'
    /// locations in the mesh are found once, for every mapping.
    fn mapper(&self, e: &crate::plan::Exchange, cfg: &ValidatedConfig) -> Result<Mapper> {
        let (Some(mesh), Some(p)) = (&self.mesh, &self.particles) else {
            bail!("an exchange needs both servers' discretizations");
        };
        let located = self
            .located
            .get_or_init(|| Located::new(&mesh::PointLocator::new(mesh), &p.positions));
        Ok(match e.mapping {
            MappingKind::NodesToParticles => {
                let outside = match e.source {
                    FieldId::Temperature => cfg.config.mapping.outside_temperature,
                    _ => Some(cfg.config.mapping.outside_pressure),
                };
                let m = NodalToParticles::build(mesh, located, outside.unwrap_or(f64::NAN));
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
                CellsFromParticles::build(mesh, located, &p.positions, &p.volumes)?,
                how,
            ),
        })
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
            // Hashed while the servers set up (below).
            sha256: String::new(),
            protocol_version: hello.protocol_version,
            pid: hello.pid,
        });
        hellos.push((role, hello));
    }
    recording.set_capabilities(&hellos);
    // What repeats a window from an in-memory snapshot: the implicit scheme, adaptive
    // windows.
    let repeats = match (cfg.config.coupling.scheme, cfg.adaptive.is_some()) {
        (Scheme::Implicit, _) => Some("`coupling.scheme = \"implicit\"`"),
        (_, true) => Some("`[coupling.adaptive]`"),
        _ => None,
    };
    if let Some(what) = repeats {
        for (role, hello) in &hellos {
            if !hello
                .capabilities
                .iter()
                .any(|c| c == proto::CAPABILITY_CHECKPOINT)
            {
                bail!(
                    "{what} repeats windows from an in-memory snapshot, and {role} ({}) does not offer the `{}` capability",
                    hello.build_id,
                    proto::CAPABILITY_CHECKPOINT
                );
            }
        }
    }
    if cfg.config.coupling.scheme == Scheme::Implicit && roles.len() != 2 {
        bail!("`coupling.scheme = \"implicit\"` needs both servers");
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
    // The executables' hashes for the summary, while the servers set up.
    for info in &mut summary.servers {
        if let Some(&role) = roles.iter().find(|r| r.process_name() == info.role) {
            info.sha256 = crate::summary::file_sha256(cfg.executable(role));
        }
    }
    // Each server publishes its geometry early in its set-up; the mappings are built
    // while the servers finish theirs.
    for &role in &roles {
        match s.receive(role, setup_timeout, "setting up", "coupling.setup_timeout")? {
            ToOrchestrator::Discretized => {}
            other => bail!("{role} sent {other:?} instead of announcing its geometry"),
        }
    }
    let mut geometries = [None, None];
    for (role, reader) in geometry_readers.iter().filter(|(r, _)| roles.contains(r)) {
        let g = reader
            .receive(setup_timeout)?
            .ok_or_else(|| anyhow!("{role} announced its geometry but it did not arrive"))?;
        geometries[role.wire() as usize] = Some(g);
    }
    let [flow_geometry, solid_geometry] = geometries;
    let map_geometry = (flow_geometry.clone(), solid_geometry.clone());
    let disc = Discretizations::from(flow_geometry, solid_geometry)?;
    let mappers = plan
        .exchanges
        .iter()
        .map(|e| disc.mapper(e, cfg))
        .collect::<Result<Vec<_>>>()?;
    let mut ready = Vec::new();
    for &role in &roles {
        match s.receive(role, setup_timeout, "setting up", "coupling.setup_timeout")? {
            ToOrchestrator::Ready(r) => ready.push((role, r)),
            other => bail!("{role} sent {other:?} instead of being ready"),
        }
    }
    for (role, r) in &ready {
        for d in &r.derived {
            summary.derived.insert(
                format!("{}.{}", role.key(), d.name),
                crate::summary::DerivedSummary::from_wire(d),
            );
        }
    }
    let mut routes = Vec::new();
    for (e, mapper) in plan.exchanges.iter().zip(mappers) {
        let (_, giver) = ready
            .iter()
            .find(|(r, _)| *r == e.from)
            .expect("both ready");
        let source_len = disc.entities(e.source.location());
        check_output(giver, e.from, e.source, source_len)?;
        let target_len = disc.entities(e.target.location());
        let writer = fields[&e.target].writer(target_len, 1)?;
        routes.push(Route {
            from: e.from,
            to: e.to,
            target: e.target,
            // the plan gives each source one exchange
            reader: sources.remove(&e.source).expect("a reader per source"),
            source_len,
            mapper,
            writer,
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
        for (row, &end_tick) in state.qoi_rows.iter().zip(&state.row_ticks) {
            csv.write_values(row.window, end_tick, &state.qoi_columns, &row.values)
                .with_context(|| format!("cannot write {}", csv.path().display()))?;
        }
        summary.restarted_from = Some(state.window);
        summary.windows_completed = state.window;
        summary.counters = state.counters.clone();
    }
    summary.timing.setup_seconds = started.elapsed().as_secs_f64();
    recording.wait_for_owned(&mut s, setup_timeout)?;
    if state.length.ticks == 0 {
        state.length = adaptive::WindowLength::new(cfg.ticks_per_window);
    }
    let mut total_ticks = cfg.config.coupling.windows * cfg.ticks_per_window;
    // `[coupling.stop]`: a restarted run may have seen its event already.
    let mut stopping = false;
    if let Some(stop) = &cfg.config.coupling.stop {
        let found = stop::stop_tick(
            stop,
            &state.qoi_columns,
            &state.qoi_rows,
            &state.row_ticks,
            tick,
        )
        .map_err(|e| anyhow!("{}: {e}", cfg.path.display()))?;
        if let Some(t) = found {
            total_ticks = total_ticks.min(t.max(state.tick));
            stopping = true;
        }
    }
    recording.after_window(
        &mut s,
        &info,
        &state,
        state.tick,
        state.tick as f64 * tick,
        true,
        state.tick == total_ticks,
    )?;

    let coupling = &cfg.config.coupling;
    let step_timeout = Duration::from_secs_f64(coupling.step_timeout);
    let mut progress = Progress::new(
        coupling.windows,
        state.tick / cfg.ticks_per_window,
        opts.progress,
    );
    let mut timing = Timing::default();
    let mut compute_wall_seconds = 0.0;
    // The implicit scheme's accepted fields into the flow of the last window (the next
    // window's first guess); `None` at the start and after a restart.
    let mut accepted: Option<Vec<RouteValues>> = None;
    // The iteration the servers' newest outputs are stamped with (a restore publishes
    // them again as iteration 0).
    let mut output_iteration = 0u32;
    let loop_start = Instant::now();
    let index = |role: Role| role.wire() as usize;
    let mut accelerator = implicit::Accelerator::new(&coupling.implicit);
    let groups: Vec<Vec<Role>> = match coupling.scheme {
        Scheme::Staggered | Scheme::Implicit => roles.iter().map(|&r| vec![r]).collect(),
        Scheme::Parallel => vec![roles.clone()],
    };
    // A run of one server with no exchange, fixed windows and an explicit scheme is
    // pipelined: the steps of the next two windows are sent ahead (unless the recording
    // talks to the server after a window), so the server always has its next command
    // waiting and goes on while the orchestrator writes a window's row. A recorder that
    // attaches meanwhile is served from the first window not yet sent.
    let pipelined = roles.len() == 1
        && routes.is_empty()
        && cfg.adaptive.is_none()
        && coupling.stop.is_none()
        && coupling.scheme != Scheme::Implicit;
    let mut sent_ahead: std::collections::VecDeque<(proto::StepCommand, Instant)> =
        Default::default();
    let span_of = |window: u64, start_tick: u64| window::Span {
        window,
        start_tick,
        end_tick: start_tick + cfg.ticks_per_window,
        tick_seconds: tick,
        step_timeout,
        first_iteration: 0,
    };
    while state.tick < total_ticks {
        let window = state.window + 1;
        let start_tick = state.tick;
        let _span = tracing::info_span!("window", window).entered();
        if cfg.adaptive.is_some() && coupling.scheme != Scheme::Implicit {
            window::commit(&mut s, window, step_timeout)?;
        }
        let mut attempt = 0u32;
        let mut first_iteration = 0u32;
        let (stepped, end_tick) = loop {
            let end_tick = match cfg.adaptive {
                Some(_) => state.length.end_of(start_tick, total_ticks),
                None => start_tick + cfg.ticks_per_window,
            };
            let span = window::Span {
                window,
                start_tick,
                end_tick,
                tick_seconds: tick,
                step_timeout,
                first_iteration,
            };
            let (stepped, failure) = if coupling.scheme == Scheme::Implicit {
                match span.implicit(
                    &mut s,
                    &routes,
                    &coupling.implicit,
                    &mut timing,
                    &mut compute_wall_seconds,
                    accepted.as_deref(),
                    &mut accelerator,
                )? {
                    window::Implicit::Converged(st) => (Some(st), None),
                    window::Implicit::NotConverged {
                        why,
                        next_iteration,
                    } => {
                        first_iteration = next_iteration;
                        (None, Some(why))
                    }
                }
            } else {
                let iteration = if attempt == 0 { output_iteration } else { 0 };
                let outputs = state.finished.map(|w| (w, iteration));
                let st = span.explicit(
                    &mut s,
                    &routes,
                    &groups,
                    outputs,
                    &mut timing,
                    &mut compute_wall_seconds,
                    sent_ahead.pop_front(),
                )?;
                first_iteration += 1;
                (Some(st), None)
            };
            let verdict = match &cfg.adaptive {
                None => Verdict::Accept,
                Some(a) => {
                    let broken = stepped.as_ref().map_or(0, |st| st.broken_bonds());
                    let pending = stepped.as_ref().map_or(0, |st| st.pending_bonds());
                    let v = state.length.judge(
                        a,
                        end_tick - start_tick,
                        broken,
                        pending,
                        failure.is_some(),
                    );
                    if let Verdict::Repeat(ticks) = v {
                        tracing::info!(
                            window,
                            attempt,
                            broken,
                            converged = failure.is_none(),
                            ticks,
                            "repeating the window shorter"
                        );
                    }
                    v
                }
            };
            match (verdict, stepped, failure) {
                (Verdict::Accept, Some(st), _) => break (st, end_tick),
                (Verdict::Accept, None, Some(why)) => bail!(why),
                (Verdict::Repeat(_), _, _) => {
                    window::restore(&mut s, window, step_timeout)?;
                    attempt += 1;
                }
                (Verdict::Accept, None, None) => unreachable!("an attempt either steps or fails"),
            }
        };
        if pipelined {
            // Window w + 1 is sent when nothing is to be recorded after w.
            let mut newest = (window, end_tick);
            if let Some((c, _)) = sent_ahead.back() {
                newest = (c.window, c.end_tick);
            }
            while sent_ahead.len() < 2
                && newest.1 < total_ticks
                && !recording.talks_after(newest.0, false)?
            {
                let next = span_of(newest.0 + 1, newest.1);
                sent_ahead.push_back(next.send_ahead(&mut s, &roles)?);
                newest = (next.window, next.end_tick);
            }
        }
        let window::Stepped {
            results,
            mut diagnostics,
            accepted: accepted_x,
            iteration,
        } = stepped;
        accepted = accepted_x;
        output_iteration = iteration;
        for &role in &roles {
            state.finished[index(role)] = window;
        }
        if cfg.adaptive.is_some() {
            diagnostics.push(QoiValue::new(
                "window",
                "s",
                (end_tick - start_tick) as f64 * tick,
            ));
            diagnostics.push(QoiValue::new("attempts", "-", f64::from(attempt + 1)));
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
        if state.qoi_rows.is_empty() {
            // The first row names the run's columns: the outcomes' must be among them.
            crate::outcome::check_columns(&cfg.config.outcome, &columns)
                .map_err(|e| anyhow!("{}: {e}", cfg.path.display()))?;
        }
        state.window = window;
        state.tick = end_tick;
        state.qoi_columns = columns;
        state.qoi_rows.push(proto::QoiRow {
            window,
            time,
            values,
        });
        state.row_ticks.push(end_tick);
        if let (Some(stop), false) = (&coupling.stop, stopping) {
            let found = stop::stop_tick(
                stop,
                &state.qoi_columns,
                &state.qoi_rows[state.qoi_rows.len() - 1..],
                &state.row_ticks[state.row_ticks.len() - 1..],
                tick,
            )
            .map_err(|e| anyhow!("{}: {e}", cfg.path.display()))?;
            if let Some(t) = found {
                total_ticks = total_ticks.min(t);
                stopping = true;
                tracing::info!(
                    window,
                    column = %stop.column,
                    end = total_ticks as f64 * tick,
                    "stop event: the run ends at the time given"
                );
            }
        }
        let last = end_tick == total_ticks;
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
        // The next window sent ahead: the recording was found to have nothing to ask.
        if sent_ahead.is_empty() {
            recording.after_window(&mut s, &info, &state, end_tick, time, false, last)?;
        }
        progress.window_done(
            end_tick / cfg.ticks_per_window,
            &crate::output::tick_time(end_tick, tick),
        );
    }
    // The coupling loop ends with its last window (the end-of-run maps below are plots).
    timing.coupling_seconds = loop_start.elapsed().as_secs_f64();
    summary.outcomes =
        crate::outcome::evaluate(&cfg.config.outcome, &state.qoi_columns, &state.qoi_rows);
    recording.finish(&mut s)?;
    if !recording.recorded(state.window) {
        let time = state.tick as f64 * tick;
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
    let total_ticks = info.windows_planned * s.cfg.ticks_per_window;
    if state.tick > total_ticks || state.row_ticks.len() != state.qoi_rows.len() {
        bail!(
            "the checkpoint is of window {} at t = {} s, beyond this run's end at {} s (`coupling.window` · `coupling.windows`)",
            state.window,
            state.tick as f64 * info.tick_seconds,
            total_ticks as f64 * info.tick_seconds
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
