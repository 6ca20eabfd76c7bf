//! Records and checkpoints for recorders: who is attached, when a record is due, and the
//! flow control that keeps recording lossless.
//!
//! A record of window `w` is: [`ToServer::Record`] to each server (each publishes its
//! fields on its record service), then, every `checkpoint_every` windows, a
//! [`ToServer::Snapshot`] of each, then the orchestrator's [`RunRecord`] (the QoI rows the
//! recorders lack and the checkpoint). The record services never block; instead the
//! orchestrator sends no more than [`RECORD_BUFFER`] records ahead of any recorder's
//! [`RecorderStatus::Recorded`] answer, and waits (logging that the recorder is the slow
//! one) when that many are outstanding. A recorder the run started that dies stops the
//! run; one attached from outside that dies or detaches is dropped with a warning.

use std::collections::VecDeque;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use iceoryx2::node::Node;
use proto::channel::{
    RecordChannel, RecordSource, RecordWriter, StatusChannel, StatusReceiver, Svc, RECORD_BUFFER,
};
use proto::{
    Checkpoint, RecorderStatus, Role, RunCheckpoint, RunInfo, RunRecord, ServiceNames,
    ToOrchestrator, ToServer,
};

use super::state::OrchestratorState;
use super::Session;
use crate::config::{RecorderSection, ValidatedConfig};
use crate::launch::describe;

/// After this long waiting for a recorder, the log says it is the slow one.
const SLOW_NOTICE: Duration = Duration::from_secs(1);
/// How often a wait looks at the recorders.
const POLL: Duration = Duration::from_millis(20);

/// One attached recorder.
struct Attached {
    pid: u32,
    out_dir: String,
    /// Windows sent and not yet answered, oldest first.
    pending: VecDeque<u64>,
}

/// The recorder the run started itself (`[recorder]` with `start = true`).
struct Owned {
    child: Child,
    exe: PathBuf,
    out_dir: PathBuf,
    /// It said `Detached` after the last record (its exit is then no failure).
    finished: bool,
}

pub(super) struct Recording {
    section: RecorderSection,
    /// Kept open so servers and recorders can open the services the orchestrator created.
    _server_records: Vec<RecordChannel>,
    _run_records: RecordChannel,
    _status_channel: StatusChannel,
    writer: RecordWriter,
    status: StatusReceiver,
    recorders: Vec<Attached>,
    owned: Option<Owned>,
    /// QoI rows already sent to every recorder attached now.
    rows_sent: usize,
    /// The record of the run's last window went out.
    sent_last: bool,
    /// The window of the last record sent.
    last_recorded: Option<u64>,
    /// The servers that announced the `record` capability (the others send no fields).
    recording_roles: Vec<Role>,
    /// Records and checkpoints sent, and f64 values in the servers' records.
    pub records: u64,
    pub checkpoints: u64,
    pub values: u64,
    /// Time spent waiting for recorders, s.
    pub waiting_seconds: f64,
}

impl Recording {
    /// Creates the record and status services (before any process starts).
    pub fn create(node: &Node<Svc>, names: &ServiceNames, cfg: &ValidatedConfig) -> Result<Self> {
        let mut server_records = Vec::new();
        for role in Role::ALL {
            server_records.push(RecordChannel::create(
                node,
                names,
                RecordSource::Server(role),
            )?);
        }
        let run_records = RecordChannel::create(node, names, RecordSource::Run)?;
        let writer = run_records.writer()?;
        let status_channel = StatusChannel::create(node, names)?;
        let status = status_channel.receiver()?;
        Ok(Self {
            section: cfg.config.recorder.clone().unwrap_or_default(),
            _server_records: server_records,
            _run_records: run_records,
            _status_channel: status_channel,
            writer,
            status,
            recorders: Vec::new(),
            owned: None,
            rows_sent: 0,
            sent_last: false,
            last_recorded: None,
            recording_roles: Vec::new(),
            records: 0,
            checkpoints: 0,
            values: 0,
            waiting_seconds: 0.0,
        })
    }

    /// Notes which servers can record (from their hellos); a server without the `record`
    /// capability is never asked, and its part of each record is absent.
    pub fn set_capabilities(&mut self, hellos: &[(Role, proto::Hello)]) {
        self.recording_roles = hellos
            .iter()
            .filter(|(_, h)| h.capabilities.iter().any(|c| c == proto::CAPABILITY_RECORD))
            .map(|(r, _)| *r)
            .collect();
        for (role, h) in hellos {
            if !self.recording_roles.contains(role) {
                tracing::warn!(%role, build = %h.build_id, "this server cannot record: recorders get no fields from it");
            }
        }
    }

    /// Starts the configured recorder, if any: `recorder attach RUN_ID --out DIR`.
    pub fn spawn(
        &mut self,
        cfg: &ValidatedConfig,
        run_id: &str,
        out: &std::path::Path,
    ) -> Result<()> {
        let Some(exe) = &cfg.recorder_executable else {
            return Ok(());
        };
        let out_dir = match &self.section.out {
            Some(rel) => out.join(rel),
            None => out.to_path_buf(),
        };
        let mut cmd = Command::new(exe);
        cmd.arg("attach")
            .arg(run_id)
            .arg("--out")
            .arg(&out_dir)
            .stdin(Stdio::null());
        // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
        // SIGTERM (not SIGKILL): a recorder whose orchestrator died finishes its record.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start the recorder {}", exe.display()))?;
        tracing::info!(pid = child.id(), exe = %exe.display(), out = %out_dir.display(), "recorder started");
        self.owned = Some(Owned {
            child,
            exe: exe.clone(),
            out_dir,
            finished: false,
        });
        Ok(())
    }

    /// Waits until the recorder the run started has attached (so it records from the
    /// initial state on).
    pub fn wait_for_owned(&mut self, s: &mut Session, timeout: Duration) -> Result<()> {
        let Some(pid) = self.owned.as_ref().map(|o| o.child.id()) else {
            return Ok(());
        };
        let deadline = Instant::now() + timeout;
        while !self.recorders.iter().any(|r| r.pid == pid) {
            self.poll()?;
            if Instant::now() >= deadline {
                bail!(
                    "the recorder (pid {pid}) did not attach within {:.1} s (`coupling.setup_timeout`)",
                    timeout.as_secs_f64()
                );
            }
            if s.node.wait(Duration::ZERO).is_err() {
                bail!("interrupted by a signal while waiting for the recorder");
            }
            self.status.wait(POLL)?;
        }
        Ok(())
    }

    /// Reads the recorders' messages and checks that they are alive.
    fn poll(&mut self) -> Result<()> {
        while let Some(msg) = self.status.try_recv()? {
            let pid = msg.pid();
            let owned = self.owned.as_ref().is_some_and(|o| o.child.id() == pid);
            match msg {
                RecorderStatus::Attached { out_dir, .. } => {
                    tracing::info!(pid, out = %out_dir, "a recorder attached");
                    // A recorder that attaches gets every QoI row of the run once.
                    self.rows_sent = 0;
                    self.recorders.push(Attached {
                        pid,
                        out_dir,
                        pending: VecDeque::new(),
                    });
                }
                RecorderStatus::Recorded { window, .. } => {
                    if let Some(r) = self.recorders.iter_mut().find(|r| r.pid == pid) {
                        while r.pending.front().is_some_and(|w| *w <= window) {
                            r.pending.pop_front();
                        }
                    }
                }
                RecorderStatus::Detached { .. } => {
                    if owned {
                        if !self.sent_last {
                            bail!("the recorder the run started (pid {pid}) left before the run ended: the run stops");
                        }
                        if let Some(o) = &mut self.owned {
                            o.finished = true;
                        }
                    }
                    tracing::info!(pid, "a recorder detached");
                    self.recorders.retain(|r| r.pid != pid);
                }
                RecorderStatus::Failed { message, .. } => {
                    if owned {
                        bail!("the recorder the run started (pid {pid}) failed: {message}");
                    }
                    tracing::warn!(pid, "a recorder failed and leaves the run: {message}");
                    self.recorders.retain(|r| r.pid != pid);
                }
            }
        }
        if let Some(o) = self.owned.as_mut().filter(|o| !o.finished) {
            if let Ok(Some(status)) = o.child.try_wait() {
                bail!(
                    "the recorder the run started ({}, pid {}, writing {}) exited {}: the run stops",
                    o.exe.display(),
                    o.child.id(),
                    o.out_dir.display(),
                    describe(status)
                );
            }
        }
        let owned_pid = self.owned.as_ref().map(|o| o.child.id());
        self.recorders.retain(|r| {
            if Some(r.pid) == owned_pid || process_alive(r.pid) {
                return true;
            }
            tracing::warn!(
                pid = r.pid,
                out = %r.out_dir,
                "an attached recorder is gone; the run goes on without it"
            );
            false
        });
        Ok(())
    }

    /// Waits until every recorder has fewer than `most` records outstanding.
    fn wait_until(&mut self, s: &mut Session, most: usize, what: &str) -> Result<()> {
        let started = Instant::now();
        let timeout = Duration::from_secs_f64(self.section.timeout);
        let mut noticed = false;
        loop {
            self.poll()?;
            let Some(slow) = self.recorders.iter().find(|r| r.pending.len() >= most) else {
                break;
            };
            let waited = started.elapsed();
            if waited >= SLOW_NOTICE && !noticed {
                noticed = true;
                tracing::info!(
                    pid = slow.pid,
                    outstanding = slow.pending.len(),
                    "waiting for a recorder {what}: the recorder is the slow one"
                );
            }
            if waited >= timeout {
                let pid = slow.pid;
                if self.owned.as_ref().is_some_and(|o| o.child.id() == pid) {
                    bail!(
                        "the recorder the run started (pid {pid}) stored nothing for {:.1} s (`recorder.timeout`)",
                        waited.as_secs_f64()
                    );
                }
                tracing::warn!(
                    pid,
                    "an attached recorder stopped answering; the run goes on without it"
                );
                self.recorders.retain(|r| r.pid != pid);
                continue;
            }
            if s.node.wait(Duration::ZERO).is_err() {
                bail!("interrupted by a signal while waiting for a recorder");
            }
            self.status.wait(POLL)?;
        }
        self.waiting_seconds += started.elapsed().as_secs_f64();
        Ok(())
    }

    /// Whether [`Recording::after_window`] of `window` will ask the servers for anything
    /// (a recorder is attached and a record or a checkpoint is due); looks for newly
    /// attached recorders first. `last`: the run ends after this window.
    pub fn talks_after(&mut self, window: u64, last: bool) -> Result<bool> {
        self.poll()?;
        let (record_due, checkpoint_due) = self.due(window, false, last);
        Ok(!self.recorders.is_empty() && (record_due || checkpoint_due))
    }

    /// Whether a record and a checkpoint are due after `window` (`first`, `last`: as
    /// [`Recording::after_window`] takes them).
    fn due(&self, window: u64, first: bool, last: bool) -> (bool, bool) {
        let record_due = first || last || window.is_multiple_of(self.section.every.max(1));
        let checkpoint_due = self.section.checkpoint_every > 0
            && !first
            && window.is_multiple_of(self.section.checkpoint_every);
        (record_due, checkpoint_due)
    }

    /// Records the state at the end of `state.window` if a recorder is attached and a
    /// record or a checkpoint is due. `first`: the state the run starts from (the initial
    /// or the restored one), always recorded and never checkpointed again; `last`: the
    /// run ends after this window.
    #[allow(clippy::too_many_arguments)]
    pub fn after_window(
        &mut self,
        s: &mut Session,
        info: &RunInfo,
        state: &OrchestratorState,
        tick: u64,
        time: f64,
        first: bool,
        last: bool,
    ) -> Result<()> {
        self.poll()?;
        if self.recorders.is_empty() {
            return Ok(());
        }
        let window = state.window;
        let (record_due, checkpoint_due) = self.due(window, first, last);
        if !record_due && !checkpoint_due {
            return Ok(());
        }
        self.wait_until(s, RECORD_BUFFER, "to make room")?;
        if self.recorders.is_empty() {
            return Ok(());
        }
        let records_from = |role: Role| record_due && self.recording_roles.contains(&role);
        if record_due {
            for role in self.recording_roles.clone() {
                s.send(role, &ToServer::Record { window })?;
                match s.receive(
                    role,
                    s.step_timeout,
                    &format!("recording window {window}"),
                    "coupling.step_timeout",
                )? {
                    ToOrchestrator::Recorded { window: w, values } if w == window => {
                        self.values += values;
                    }
                    other => {
                        bail!("{role} sent {other:?} instead of its record of window {window}")
                    }
                }
            }
        }
        let checkpoint = if checkpoint_due {
            let roles = s.roles();
            let mut state_of = |role: Role| {
                roles
                    .contains(&role)
                    .then(|| snapshot(s, role, window))
                    .transpose()
            };
            let flow = state_of(Role::Flow)?;
            let solid = state_of(Role::Solid)?;
            self.checkpoints += 1;
            Some(RunCheckpoint {
                window,
                end_tick: tick,
                orchestrator_build_id: info.orchestrator_build_id.clone(),
                orchestrator: state.encode()?,
                flow,
                solid,
            })
        } else {
            None
        };
        let record = RunRecord {
            window,
            tick,
            time,
            info: info.clone(),
            qoi_columns: state.qoi_columns.clone(),
            qoi_rows: state.qoi_rows[self.rows_sent.min(state.qoi_rows.len())..].to_vec(),
            flow_record: records_from(Role::Flow),
            solid_record: records_from(Role::Solid),
            checkpoint,
            last,
        };
        self.writer.publish(window, &record)?;
        self.sent_last |= last;
        self.rows_sent = state.qoi_rows.len();
        if record_due {
            self.records += 1;
            self.last_recorded = Some(window);
        }
        for r in &mut self.recorders {
            r.pending.push_back(window);
        }
        Ok(())
    }

    /// Whether a record of `window` went to a recorder.
    pub fn recorded(&self, window: u64) -> bool {
        self.last_recorded == Some(window)
    }

    /// At the end of the run: waits until every recorder has stored everything, and for the
    /// recorder the run started to exit.
    pub fn finish(&mut self, s: &mut Session) -> Result<()> {
        self.wait_until(s, 1, "to store the last record")?;
        if let Some(mut o) = self.owned.take() {
            let deadline = Instant::now() + Duration::from_secs(30);
            loop {
                match o.child.try_wait()? {
                    Some(status) if status.success() => break,
                    Some(status) => bail!(
                        "the recorder the run started ({}, pid {}) exited {}",
                        o.exe.display(),
                        o.child.id(),
                        describe(status)
                    ),
                    None if Instant::now() < deadline => std::thread::sleep(POLL),
                    None => {
                        let _ = o.child.kill();
                        let _ = o.child.wait();
                        bail!("the recorder the run started (pid {}) did not exit after the last record", o.child.id());
                    }
                }
            }
        }
        Ok(())
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        if let Some(o) = &mut self.owned {
            // A failed run: let the recorder finish the record it is writing, then go.
            // SAFETY: kill has no memory preconditions; the pid is our own child's.
            unsafe {
                libc::kill(o.child.id() as libc::pid_t, libc::SIGTERM);
            }
            let deadline = Instant::now() + Duration::from_secs(10);
            while Instant::now() < deadline {
                if let Ok(Some(_)) = o.child.try_wait() {
                    return;
                }
                std::thread::sleep(POLL);
            }
            let _ = o.child.kill();
            let _ = o.child.wait();
        }
    }
}

fn snapshot(s: &mut Session, role: Role, window: u64) -> Result<Checkpoint> {
    s.send(role, &ToServer::Snapshot)?;
    match s.receive(
        role,
        s.step_timeout,
        &format!("saving window {window}"),
        "coupling.step_timeout",
    )? {
        ToOrchestrator::Snapshot(c) if c.window == window => Ok(c),
        ToOrchestrator::Snapshot(c) => {
            bail!("{role} saved window {}, expected {window}", c.window)
        }
        other => bail!("{role} sent {other:?} instead of its checkpoint"),
    }
}

/// Whether process `pid` exists and is not a zombie.
fn process_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the parenthesised command name.
        Ok(stat) => stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .is_some_and(|state| state != "Z" && state != "X"),
        Err(_) => false,
    }
}
