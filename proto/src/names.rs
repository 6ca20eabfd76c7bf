//! Service names. Every name is prefixed by the run id, so two runs (or two
//! tests) on one machine never share a service.

use crate::{FieldId, ProtoError};

/// Longest run id accepted; keeps every service name far below iceoryx2's 255 bytes.
pub const MAX_RUN_ID_LEN: usize = 96;

/// The two solver processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Role {
    Flow,
    Solid,
}

impl Role {
    /// Process (and executable) name.
    pub fn process_name(self) -> &'static str {
        match self {
            Role::Flow => "flow-server",
            Role::Solid => "solid-server",
        }
    }
    /// Short name used inside service names and config keys.
    pub fn key(self) -> &'static str {
        match self {
            Role::Flow => "flow",
            Role::Solid => "solid",
        }
    }
    pub const ALL: [Role; 2] = [Role::Flow, Role::Solid];
    /// Stable number on the wire (geometry header).
    pub fn wire(self) -> u32 {
        match self {
            Role::Flow => 0,
            Role::Solid => 1,
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.process_name())
    }
}

/// Checks that a run id is non-empty, short, and made of `[A-Za-z0-9._-]`.
pub fn validate_run_id(run_id: &str) -> Result<(), ProtoError> {
    let bad = |reason: &str| {
        Err(ProtoError::InvalidRunId {
            run_id: run_id.to_string(),
            reason: reason.to_string(),
        })
    };
    if run_id.is_empty() {
        return bad("it is empty");
    }
    if run_id.len() > MAX_RUN_ID_LEN {
        return bad(&format!("it is longer than {MAX_RUN_ID_LEN} bytes"));
    }
    if !run_id
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
    {
        return bad("only ASCII letters, digits, '.', '_' and '-' are allowed");
    }
    Ok(())
}

/// The names of every service of one run.
#[derive(Debug, Clone)]
pub struct ServiceNames {
    run_id: String,
}

impl ServiceNames {
    pub fn new(run_id: &str) -> Result<Self, ProtoError> {
        validate_run_id(run_id)?;
        Ok(Self {
            run_id: run_id.to_string(),
        })
    }
    pub fn run_id(&self) -> &str {
        &self.run_id
    }
    fn name(&self, suffix: &str) -> String {
        format!("continua/{}/{suffix}", self.run_id)
    }
    /// The orchestrator's iceoryx2 node name: a recorder looks for it to tell whether the
    /// run is still going.
    pub fn orchestrator_node(&self) -> String {
        format!("orchestrator-{}", self.run_id)
    }
    /// Orchestrator → server control messages.
    pub fn command(&self, role: Role) -> String {
        self.name(&format!("{}/command", role.key()))
    }
    /// Event raised after a command was published.
    pub fn command_event(&self, role: Role) -> String {
        self.name(&format!("{}/command/event", role.key()))
    }
    /// Server → orchestrator control messages.
    pub fn reply(&self, role: Role) -> String {
        self.name(&format!("{}/reply", role.key()))
    }
    /// Event raised after a reply was published.
    pub fn reply_event(&self, role: Role) -> String {
        self.name(&format!("{}/reply/event", role.key()))
    }
    /// The geometry `role` publishes once at setup (kept as history for late subscribers).
    pub fn geometry(&self, role: Role) -> String {
        self.name(&format!("{}/geometry", role.key()))
    }
    /// Records of `source` (`flow`, `solid` or `run`) for recorders.
    pub fn record(&self, source: &str) -> String {
        self.name(&format!("{source}/record"))
    }
    /// Recorders → orchestrator: attach, recorded, detach.
    pub fn recorder_status(&self) -> String {
        self.name("recorder/status")
    }
    /// A field channel.
    pub fn field(&self, id: FieldId) -> String {
        self.name(&format!("field/{}", id.key()))
    }
}

/// A stable 64-bit hash (FNV-1a) of the run id, stamped into every field header.
pub fn run_id_hash(run_id: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in run_id.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_prefixed_by_the_run_id() {
        let n = ServiceNames::new("run-1").unwrap();
        assert_eq!(n.command(Role::Flow), "continua/run-1/flow/command");
        assert_eq!(n.field(FieldId::Damage), "continua/run-1/field/damage");
        assert!(n.field(FieldId::PressureOnParticles).len() < 255);
    }

    #[test]
    fn bad_run_ids_are_refused() {
        assert!(ServiceNames::new("").is_err());
        assert!(ServiceNames::new("a/b").is_err());
        assert!(ServiceNames::new(&"x".repeat(MAX_RUN_ID_LEN + 1)).is_err());
        let e = validate_run_id("a b").unwrap_err().to_string();
        assert!(e.contains("a b"), "{e}");
    }

    #[test]
    fn run_id_hash_is_stable() {
        assert_eq!(run_id_hash(""), 0xcbf2_9ce4_8422_2325);
        assert_ne!(run_id_hash("a"), run_id_hash("b"));
    }
}
