//! One coupled run: start the servers, handshake, build the mappings, and
//! advance the staggered scheme window by window.
//!
//! Data flow of window k (covering ticks [(k-1)·n, k·n]):
//! 1. damage of window k-1 (particles) → cells, published as `damage_on_cells` stamped k;
//! 2. flow-server steps window k, publishes nodal `pressure` stamped k, replies with QoIs;
//! 3. pressure → particles, published as `pressure_on_particles` stamped k;
//! 4. solid-server steps window k, publishes `damage` and `displacement` stamped k, replies;
//! 5. the row of window k goes to qoi.csv.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::node::Node;
use proto::channel::{self, ControlLink, FieldChannel, FieldReader, FieldWriter, Stamp, Svc};
use proto::{
    codec, FieldId, Geometry, Hello, MeshGeometry, ParticleGeometry, QoiValue, Ready, Role,
    ServiceNames, Setup, StepCommand, StepResult, ToOrchestrator, ToServer, PROTOCOL_VERSION,
};

use crate::config::ValidatedConfig;
use crate::launch::Servers;
use crate::mapping::{CellsFromParticles, NodalToParticles};
use crate::output::QoiCsv;
use crate::summary::{ServerInfo, Summary, Timing};

/// How often a wait looks at the children and the deadline.
const POLL: Duration = Duration::from_millis(50);
/// How long servers get to say goodbye before they are killed.
const SHUTDOWN_GRACE: Duration = Duration::from_secs(5);

pub struct RunOptions {
    pub out_dir: PathBuf,
    pub run_id: String,
    pub progress: bool,
}

/// The orchestrator's end of one server.
struct Peer {
    link: ControlLink,
}

struct Session<'a> {
    cfg: &'a ValidatedConfig,
    node: Node<Svc>,
    servers: Servers,
    flow: Peer,
    solid: Peer,
}

impl Session<'_> {
    fn peer(&mut self, role: Role) -> &mut Peer {
        match role {
            Role::Flow => &mut self.flow,
            Role::Solid => &mut self.solid,
        }
    }

    fn send(&mut self, role: Role, msg: &ToServer) -> Result<()> {
        self.peer(role)
            .link
            .tx
            .send(msg)
            .with_context(|| format!("cannot send to {role}"))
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
                return Ok(msg);
            }
            self.servers
                .check_alive()
                .with_context(|| format!("while {what}"))?;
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
    let (gives, takes) = match role {
        Role::Flow => (vec![FieldId::Pressure], vec![FieldId::DamageOnCells]),
        Role::Solid => (vec![FieldId::Damage], vec![FieldId::PressureOnParticles]),
    };
    for g in gives {
        if !hello.gives.contains(&g) {
            bail!(
                "{role} ({}) does not publish the `{}` field this coupling needs",
                hello.build_id,
                g.key()
            );
        }
    }
    if hello.takes != takes {
        bail!(
            "{role} ({}) reads {:?}, this coupling gives it {:?}",
            hello.build_id,
            hello.takes,
            takes
        );
    }
    Ok(())
}

fn mesh_from(g: &MeshGeometry) -> Result<mesh::Mesh> {
    let kind = match g.kind {
        proto::CellKind::Tri3 => mesh::CellKind::Tri3,
        proto::CellKind::Quad4 => mesh::CellKind::Quad4,
        proto::CellKind::Tet4 => mesh::CellKind::Tet4,
        proto::CellKind::Hex8 => mesh::CellKind::Hex8,
    };
    mesh::Mesh::new(
        g.dim as usize,
        kind,
        g.points.clone(),
        g.cells.clone(),
        Vec::new(),
    )
    .map_err(|e| anyhow!("the flow-server's mesh is invalid: {e}"))
}

struct Mappings {
    to_particles: NodalToParticles,
    to_cells: CellsFromParticles,
    cells: usize,
    particles: usize,
}

fn build_mappings(cfg: &ValidatedConfig, flow: &Ready, solid: &Ready) -> Result<Mappings> {
    let Geometry::Mesh(mg) = &flow.geometry else {
        bail!("flow-server sent particles, expected a mesh");
    };
    let Geometry::Particles(pg) = &solid.geometry else {
        bail!("solid-server sent a mesh, expected particles");
    };
    let ParticleGeometry {
        dim,
        positions,
        volumes,
        ..
    } = pg;
    if *dim != mg.dim {
        bail!("flow-server runs in {}D, solid-server in {dim}D", mg.dim);
    }
    let mesh = mesh_from(mg)?;
    let locator = mesh::PointLocator::new(&mesh);
    let to_particles = NodalToParticles::build(
        &mesh,
        &locator,
        positions,
        cfg.config.mapping.outside_pressure,
    );
    let to_cells = CellsFromParticles::build(&mesh, &locator, positions, volumes)?;
    tracing::info!(
        nodes = mesh.num_nodes(),
        cells = mesh.num_cells(),
        particles = volumes.len(),
        particles_outside_mesh = to_particles.outside_count(),
        cells_without_particles = to_cells.empty_cells(),
        "mappings built"
    );
    Ok(Mappings {
        cells: mesh.num_cells(),
        particles: volumes.len(),
        to_particles,
        to_cells,
    })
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

/// Reads the sample of `window` from `reader`, checks its length, and hands it to `f`.
fn with_field<T>(
    reader: &FieldReader,
    window: u64,
    len: usize,
    f: impl FnOnce(&[f64]) -> T,
) -> Result<T> {
    let sample = reader.latest()?.ok_or_else(|| {
        anyhow!(
            "no `{}` field arrived for window {window}",
            reader.id().key()
        )
    })?;
    let h = *sample.user_header();
    if h.window != window {
        bail!(
            "`{}` field is for window {}, expected window {window}",
            reader.id().key(),
            h.window
        );
    }
    if sample.payload().len() != len {
        bail!(
            "`{}` field has {} values, expected {len}",
            reader.id().key(),
            sample.payload().len()
        );
    }
    Ok(f(sample.payload()))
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
    let node = channel::create_node("orchestrator")?;
    let flow = Peer {
        link: ControlLink::create_for_orchestrator(&node, &names, Role::Flow)?,
    };
    let solid = Peer {
        link: ControlLink::create_for_orchestrator(&node, &names, Role::Solid)?,
    };
    let mut fields = std::collections::HashMap::new();
    for id in FieldId::ALL {
        fields.insert(id, FieldChannel::create(&node, &names, id)?);
    }
    let pressure_reader = fields[&FieldId::Pressure].reader()?;
    let damage_reader = fields[&FieldId::Damage].reader()?;

    let mut s = Session {
        cfg,
        node,
        servers: Servers::default(),
        flow,
        solid,
    };
    for role in Role::ALL {
        let pid = s
            .servers
            .spawn(role, cfg.executable(role), cfg.args(role), &opts.run_id)?;
        tracing::info!(%role, pid, exe = %cfg.executable(role).display(), "started");
    }
    let setup_timeout = Duration::from_secs_f64(cfg.config.coupling.setup_timeout);
    for role in Role::ALL {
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
            build_id: hello.build_id,
            protocol_version: hello.protocol_version,
            pid: hello.pid,
        });
    }
    let tick = cfg.config.coupling.tick;
    for role in Role::ALL {
        let config_toml = cfg
            .server_table(role)
            .context("cannot serialise a server table")?;
        s.send(
            role,
            &ToServer::Setup(Setup {
                run_id: opts.run_id.clone(),
                config_toml,
                tick_seconds: tick,
            }),
        )?;
    }
    let mut ready = Vec::new();
    for role in Role::ALL {
        match s.receive(role, setup_timeout, "setting up", "coupling.setup_timeout")? {
            ToOrchestrator::Ready(r) => ready.push(r),
            other => bail!("{role} sent {other:?} instead of being ready"),
        }
    }
    let maps = build_mappings(cfg, &ready[0], &ready[1])?;
    let nodes = match &ready[0].geometry {
        Geometry::Mesh(m) => m.points.len() / m.dim as usize,
        Geometry::Particles(_) => unreachable!("checked in build_mappings"),
    };
    check_output(&ready[0], Role::Flow, FieldId::Pressure, nodes)?;
    check_output(&ready[1], Role::Solid, FieldId::Damage, maps.particles)?;
    summary.discretization.nodes = nodes;
    summary.discretization.cells = maps.cells;
    summary.discretization.particles = maps.particles;
    let damage_to_flow: FieldWriter = fields[&FieldId::DamageOnCells].writer(maps.cells, 1)?;
    let pressure_to_solid: FieldWriter =
        fields[&FieldId::PressureOnParticles].writer(maps.particles, 1)?;
    let mut csv = QoiCsv::create(&opts.out_dir)?;
    summary.timing.setup_seconds = started.elapsed().as_secs_f64();

    let coupling = &cfg.config.coupling;
    let step_timeout = Duration::from_secs_f64(coupling.step_timeout);
    let bar = progress_bar(coupling.windows, opts.progress);
    let mut timing = Timing::default();
    let loop_start = Instant::now();
    for window in 1..=coupling.windows {
        let start_tick = (window - 1) * cfg.ticks_per_window;
        let end_tick = window * cfg.ticks_per_window;
        let stamp = Stamp {
            window,
            iteration: 0,
            tick: start_tick,
            time: start_tick as f64 * tick,
        };
        let cmd = StepCommand {
            window,
            iteration: 0,
            start_tick,
            end_tick,
        };
        let _span = tracing::info_span!("window", window).entered();

        let t = Instant::now();
        with_field(&damage_reader, window - 1, maps.particles, |damage| {
            damage_to_flow.publish_from_fn(stamp, maps.cells, |c| maps.to_cells.value(damage, c))
        })??;
        timing.mapping_seconds += t.elapsed().as_secs_f64();

        let t = Instant::now();
        s.send(Role::Flow, &ToServer::Step(cmd))?;
        let flow_msg = s.receive(
            Role::Flow,
            step_timeout,
            &format!("stepping window {window}"),
            "coupling.step_timeout",
        )?;
        let flow_result = qois_and_compute(flow_msg, Role::Flow, window)?;
        timing.flow_round_trip_seconds += t.elapsed().as_secs_f64();
        timing.flow_compute_seconds += flow_result.compute_seconds;

        let t = Instant::now();
        with_field(&pressure_reader, window, nodes, |pressure| {
            pressure_to_solid.publish_from_fn(stamp, maps.particles, |i| {
                maps.to_particles.value(pressure, i)
            })
        })??;
        timing.mapping_seconds += t.elapsed().as_secs_f64();

        let t = Instant::now();
        s.send(Role::Solid, &ToServer::Step(cmd))?;
        let solid_msg = s.receive(
            Role::Solid,
            step_timeout,
            &format!("stepping window {window}"),
            "coupling.step_timeout",
        )?;
        let solid_result = qois_and_compute(solid_msg, Role::Solid, window)?;
        timing.solid_round_trip_seconds += t.elapsed().as_secs_f64();
        timing.solid_compute_seconds += solid_result.compute_seconds;

        let time = end_tick as f64 * tick;
        csv.write_row(
            window,
            time,
            &[("flow", &flow_result.qois), ("solid", &solid_result.qois)],
        )
        .with_context(|| format!("cannot write {}", csv.path().display()))?;
        summary.windows_completed = window;
        summary.final_time = time;
        summary.final_qois = prefixed(&flow_result.qois, "flow")
            .chain(prefixed(&solid_result.qois, "solid"))
            .collect();
        for (name, v) in flow_result
            .counters
            .iter()
            .map(|(n, v)| (format!("flow.{n}"), v))
            .chain(
                solid_result
                    .counters
                    .iter()
                    .map(|(n, v)| (format!("solid.{n}"), v)),
            )
        {
            *summary.counters.entry(name).or_insert(0) += v;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    timing.coupling_seconds = loop_start.elapsed().as_secs_f64();
    timing.setup_seconds = summary.timing.setup_seconds;
    timing.exchange_seconds =
        timing.coupling_seconds - timing.flow_compute_seconds - timing.solid_compute_seconds;
    summary.timing = timing;

    for role in Role::ALL {
        s.send(role, &ToServer::Shutdown)?;
    }
    for role in Role::ALL {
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

fn prefixed<'a>(qois: &'a [QoiValue], prefix: &'a str) -> impl Iterator<Item = (String, f64)> + 'a {
    qois.iter()
        .map(move |q| (format!("{prefix}.{}", q.name), q.value))
}

fn progress_bar(windows: u64, enabled: bool) -> indicatif::ProgressBar {
    if !enabled {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(windows);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:40}] window {pos}/{len} (eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}
