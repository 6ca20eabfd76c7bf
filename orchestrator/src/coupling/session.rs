//! The orchestrator's end of the servers of one run: the control links, the waits that
//! watch every child and a deadline, and the handshake check.

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use iceoryx2::node::Node;
use proto::channel::{ControlLink, Svc};
use proto::{codec, Hello, Role, ToOrchestrator, ToServer, PROTOCOL_VERSION};

use crate::config::ValidatedConfig;
use crate::launch::Servers;

/// How often a wait looks at the children and the deadline.
pub(super) const POLL: Duration = Duration::from_millis(50);

/// The orchestrator's end of one server.
pub(super) struct Peer {
    pub link: ControlLink,
}

pub(super) struct Session<'a> {
    pub cfg: &'a ValidatedConfig,
    pub node: Node<Svc>,
    pub servers: Servers,
    /// The servers of the run (one or two), in [`Role::ALL`] order.
    pub peers: Vec<(Role, Peer)>,
    /// Servers that said goodbye (their exit is no failure).
    pub said_bye: Vec<Role>,
    pub step_timeout: Duration,
}

impl Session<'_> {
    pub(super) fn peer(&mut self, role: Role) -> &mut Peer {
        self.peers
            .iter_mut()
            .find(|(r, _)| *r == role)
            .map(|(_, p)| p)
            .unwrap_or_else(|| panic!("the run has no {role}"))
    }

    pub(super) fn roles(&self) -> Vec<Role> {
        self.peers.iter().map(|(r, _)| *r).collect()
    }

    pub(super) fn send(&mut self, role: Role, msg: &ToServer) -> Result<()> {
        self.peer(role)
            .link
            .tx
            .send(msg)
            .with_context(|| format!("cannot send to {role}"))
    }

    /// The message of an `Error` `role` left unread, if any (reads its queue).
    pub(super) fn last_error(&mut self, role: Role) -> Option<String> {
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
    pub(super) fn receive(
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

pub(super) fn check_hello(role: Role, hello: &Hello, exe: &std::path::Path) -> Result<()> {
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
