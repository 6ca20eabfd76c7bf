//! The run configuration (one TOML file) and its validation, before any process starts.
//! The orchestrator checks its own tables (`[run]`, `[coupling]`, `[servers]`,
//! `[mapping]`); each server's table (`[flow]`, `[solid]`) is judged by that server's
//! executable (`EXE check CONFIG`), so a swapped build is judged by its own code. Every
//! error names the file, the key and the reason.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use proto::{CheckReport, FieldId, Role};

/// A whole run: coupling, processes, and each server's own table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    #[serde(default)]
    pub run: RunSection,
    pub coupling: CouplingSection,
    #[serde(default)]
    pub servers: ServersSection,
    #[serde(default)]
    pub mapping: MappingSection,
    /// Records, checkpoints and the recorder the run starts (absent: no recorder is
    /// started; one attached from outside records every window).
    #[serde(default)]
    pub recorder: Option<RecorderSection>,
    /// Scalars derived from the QoI time series at the end of the run, written to
    /// `summary.json` (`[[outcome]]`).
    #[serde(default)]
    pub outcome: Vec<crate::outcome::OutcomeConfig>,
    /// The flow-server's table, checked by the flow-server executable. Absent: a
    /// solid-only run (no flow-server is started).
    #[serde(default)]
    pub flow: Option<toml::Table>,
    /// The solid-server's table, checked by the solid-server executable. Absent: a
    /// flow-only run (no solid-server is started).
    #[serde(default)]
    pub solid: Option<toml::Table>,
}

impl RunConfig {
    /// The servers this config has a table for, in [`Role::ALL`] order.
    pub fn roles(&self) -> Vec<Role> {
        Role::ALL
            .into_iter()
            .filter(|r| self.table(*r).is_some())
            .collect()
    }

    /// `role`'s table, if the config has one.
    pub fn table(&self, role: Role) -> Option<&toml::Table> {
        match role {
            Role::Flow => self.flow.as_ref(),
            Role::Solid => self.solid.as_ref(),
        }
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// A name for the run, used in the run id and the summary.
    #[serde(default)]
    pub name: Option<String>,
}

/// How the two servers are advanced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Flow first, then the solid with the new pressure (Gauss-Seidel), once per window.
    Staggered,
    /// Both servers step the same window at once on the fields of the previous window
    /// (Jacobi): both cores work, at the price of a one-window lag in both directions.
    Parallel,
    /// Staggered, repeated from the window's start (both servers restored from an
    /// in-memory snapshot) until the fields the solid gives the flow converge
    /// (`[coupling.implicit]`).
    Implicit,
}

/// How the implicit scheme updates the fields it iterates on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Acceleration {
    /// x ← x + ω r with a fixed ω = `relaxation`.
    Constant,
    /// x ← x + ω_k r with Aitken's dynamic ω_k, starting each window from `relaxation`.
    Aitken,
    /// Interface quasi-Newton with inverse least squares, reusing earlier windows.
    IqnIls,
}

/// The implicit scheme's iteration (`[coupling.implicit]`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImplicitSection {
    /// Most iterations per window; a window that has not converged then stops the run.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: u32,
    /// Convergence: ‖x̃ − x‖₂ ≤ tolerance · ‖x̃‖₂ for every iterated field, dimensionless.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    #[serde(default = "default_acceleration")]
    pub acceleration: Acceleration,
    /// ω of `constant`, the first ω of each window with `aitken`, the first update of
    /// `iqn_ils`, in (0, 1].
    #[serde(default = "default_relaxation")]
    pub relaxation: f64,
    /// `iqn_ils`: how many earlier windows' secants the least squares keeps.
    #[serde(default = "default_reused_windows")]
    pub reused_windows: u64,
    /// `iqn_ils`: most secant columns kept (the oldest go first).
    #[serde(default = "default_max_columns")]
    pub max_columns: usize,
    /// `iqn_ils`: a column whose part orthogonal to the newer ones is below `filter`
    /// times its norm is dropped (preCICE's QR2 filter), in [0, 1).
    #[serde(default = "default_filter")]
    pub filter: f64,
}

impl Default for ImplicitSection {
    fn default() -> Self {
        Self {
            max_iterations: default_max_iterations(),
            tolerance: default_tolerance(),
            acceleration: default_acceleration(),
            relaxation: default_relaxation(),
            reused_windows: default_reused_windows(),
            max_columns: default_max_columns(),
            filter: default_filter(),
        }
    }
}

fn default_max_iterations() -> u32 {
    30
}
fn default_tolerance() -> f64 {
    1.0e-6
}
fn default_acceleration() -> Acceleration {
    Acceleration::Aitken
}
fn default_relaxation() -> f64 {
    0.5
}
fn default_reused_windows() -> u64 {
    8
}
fn default_max_columns() -> usize {
    50
}
fn default_filter() -> f64 {
    1.0e-2
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSection {
    #[serde(default = "default_scheme")]
    pub scheme: Scheme,
    /// Coupling window length, s. Must be a whole number of ticks.
    pub window: f64,
    /// Number of windows to run.
    pub windows: u64,
    /// Length of one tick, s (the integer unit of time on the wire).
    #[serde(default = "default_tick")]
    pub tick: f64,
    /// Longest a server may take for one window before the run is stopped, s.
    #[serde(default = "default_step_timeout")]
    pub step_timeout: f64,
    /// Longest a server may take to start and build its discretization, s.
    #[serde(default = "default_setup_timeout")]
    pub setup_timeout: f64,
    /// The exchanges of the coupling plan; default (a run of both servers): `pressure` →
    /// `pressure_on_particles` and `damage` → `damage_on_cells`; a run of one server has
    /// none.
    #[serde(default)]
    pub exchange: Option<Vec<ExchangeConfig>>,
    /// The iteration of `scheme = "implicit"` (ignored by the other schemes).
    #[serde(default)]
    pub implicit: ImplicitSection,
    /// Adaptive window lengths (`[coupling.adaptive]`); absent: every window is `window`.
    #[serde(default)]
    pub adaptive: Option<AdaptiveSection>,
    /// Ends the run early, a set time after an event in the QoIs (`[coupling.stop]`);
    /// absent: the run ends at `window · windows`.
    #[serde(default)]
    pub stop: Option<StopSection>,
}

/// `[coupling.stop]`: the run ends `after` seconds (rounded up to whole ticks) after the
/// end of the first window whose QoI `column` (a `qoi.csv` column name without its unit,
/// e.g. `solid.dynamic`) is above `above`, or at `window · windows` if that is sooner.
/// For a slow load followed by a fast event: the run follows the event for a while and
/// then stops instead of running the fast windows to the slow end time.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopSection {
    /// The QoI column watched.
    pub column: String,
    /// The threshold (in the column's unit); the event is the first value above it.
    pub above: f64,
    /// How long the run goes on after the event, s (≥ 0).
    pub after: f64,
}

/// Adaptive windows (`[coupling.adaptive]`): a window that breaks more than
/// `max_broken_bonds` bonds, or whose implicit iteration does not converge, is repeated
/// from its start with a window `shrink` times as long (whole ticks, at least
/// `min_window`); after `quiet_windows` windows in a row that broke at most half the
/// allowed bonds the window grows `grow` times (at most `max_window`). The run still ends
/// at `window · windows`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveSection {
    /// Most bonds (undirected) a window may break before it is repeated shorter.
    pub max_broken_bonds: u64,
    /// Shortest window, s (a whole number of ticks).
    pub min_window: f64,
    /// Longest window, s (a whole number of ticks); default `coupling.window`.
    #[serde(default)]
    pub max_window: Option<f64>,
    /// Factor of a repeated window's length, in (0, 1).
    #[serde(default = "default_shrink")]
    pub shrink: f64,
    /// Factor of the length after a quiet stretch, > 1.
    #[serde(default = "default_grow")]
    pub grow: f64,
    /// Quiet windows in a row before the window grows, ≥ 1.
    #[serde(default = "default_quiet_windows")]
    pub quiet_windows: u32,
    /// Length of the windows that follow one whose solid left bonds beyond their critical
    /// stretch for the next window to break (`solid.integrator.lagged_breaking`), s (a
    /// whole number of ticks, at least `min_window`); unset: no such windows. A running
    /// crack then breaks front after front in short windows, the flow in the loop and
    /// little injected between, until none is left; the window then takes back the length
    /// it had.
    #[serde(default)]
    pub pending_window: Option<f64>,
}

fn default_shrink() -> f64 {
    0.5
}
fn default_grow() -> f64 {
    2.0
}
fn default_quiet_windows() -> u32 {
    2
}

/// `[coupling.adaptive]` in ticks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveTicks {
    pub max_broken_bonds: u64,
    pub min_ticks: u64,
    pub max_ticks: u64,
    pub shrink: f64,
    pub grow: f64,
    pub quiet_windows: u32,
    pub pending_ticks: Option<u64>,
}

/// `seconds` as a whole number of ticks of `tick` s, or an error naming `key`.
fn whole_ticks(key: &str, seconds: f64, tick: f64) -> Result<u64, String> {
    positive(key, seconds)?;
    let ticks = seconds / tick;
    let whole = ticks.round();
    if whole < 1.0 || (ticks - whole).abs() > 1e-9 * whole {
        return Err(format!(
            "`{key}`: {seconds} s is not a whole number of ticks of {tick} s (`coupling.tick`)"
        ));
    }
    Ok(whole as u64)
}

fn adaptive_ticks(
    c: &CouplingSection,
    ticks_per_window: u64,
) -> Result<Option<AdaptiveTicks>, String> {
    let Some(a) = &c.adaptive else {
        return Ok(None);
    };
    if a.max_broken_bonds == 0 {
        return Err("`coupling.adaptive.max_broken_bonds`: must be at least 1".into());
    }
    let min_ticks = whole_ticks("coupling.adaptive.min_window", a.min_window, c.tick)?;
    let max_ticks = match a.max_window {
        Some(w) => whole_ticks("coupling.adaptive.max_window", w, c.tick)?,
        None => ticks_per_window,
    };
    if min_ticks > ticks_per_window {
        return Err(format!(
            "`coupling.adaptive.min_window`: {} s is longer than `coupling.window` ({} s)",
            a.min_window, c.window
        ));
    }
    if max_ticks < ticks_per_window {
        return Err(format!(
            "`coupling.adaptive.max_window`: {} s is shorter than `coupling.window` ({} s)",
            a.max_window.unwrap_or(c.window),
            c.window
        ));
    }
    if !(a.shrink > 0.0 && a.shrink < 1.0) {
        return Err("`coupling.adaptive.shrink`: must be in (0, 1)".into());
    }
    if !(a.grow > 1.0 && a.grow.is_finite()) {
        return Err("`coupling.adaptive.grow`: must be finite and above 1".into());
    }
    if a.quiet_windows == 0 {
        return Err("`coupling.adaptive.quiet_windows`: must be at least 1".into());
    }
    let pending_ticks = match a.pending_window {
        Some(w) => {
            let t = whole_ticks("coupling.adaptive.pending_window", w, c.tick)?;
            if t < min_ticks {
                return Err(format!(
                    "`coupling.adaptive.pending_window`: {w} s is shorter than `coupling.adaptive.min_window` ({} s)",
                    a.min_window
                ));
            }
            Some(t)
        }
        None => None,
    };
    Ok(Some(AdaptiveTicks {
        max_broken_bonds: a.max_broken_bonds,
        min_ticks,
        max_ticks,
        shrink: a.shrink,
        grow: a.grow,
        quiet_windows: a.quiet_windows,
        pending_ticks,
    }))
}

impl CouplingSection {
    /// The configured exchanges, or the default ones for a run of `servers` servers.
    pub fn exchanges(&self, servers: usize) -> Vec<ExchangeConfig> {
        match &self.exchange {
            Some(e) => e.clone(),
            None if servers == 2 => default_exchanges(),
            None => Vec::new(),
        }
    }
}

/// One entry of the coupling plan: a field a server gives, mapped onto a field a server
/// takes. The mapping follows from where the two fields live (nodes, cells, particles).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExchangeConfig {
    /// The field published by one server, e.g. `pressure`.
    pub source: String,
    /// The field read by the other server, e.g. `pressure_on_particles`.
    pub target: String,
}

fn default_exchanges() -> Vec<ExchangeConfig> {
    [
        (FieldId::Pressure, FieldId::PressureOnParticles),
        (FieldId::Damage, FieldId::DamageOnCells),
    ]
    .into_iter()
    .map(|(s, t)| ExchangeConfig {
        source: s.key().to_string(),
        target: t.key().to_string(),
    })
    .collect()
}

fn default_scheme() -> Scheme {
    Scheme::Staggered
}
fn default_tick() -> f64 {
    1.0e-9
}
fn default_step_timeout() -> f64 {
    120.0
}
fn default_setup_timeout() -> f64 {
    60.0
}

/// Which executables to start. Default: `flow-server` and `solid-server` beside the orchestrator.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServersSection {
    #[serde(default)]
    pub flow: ServerProcess,
    #[serde(default)]
    pub solid: ServerProcess,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServerProcess {
    /// Path of the executable; relative paths are relative to the config file.
    #[serde(default)]
    pub executable: Option<PathBuf>,
    /// Extra command-line arguments, passed after `serve --run-id ID`. Today's servers
    /// take no options there (an unknown one makes the server exit at start-up).
    #[serde(default)]
    pub args: Vec<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingSection {
    /// Pore pressure given to particles outside the flow mesh, Pa.
    #[serde(default)]
    pub outside_pressure: f64,
    /// Temperature given to particles outside the flow mesh, K (> 0); needed only when a
    /// `temperature` exchange finds particles outside the mesh.
    #[serde(default)]
    pub outside_temperature: Option<f64>,
}

impl Default for MappingSection {
    fn default() -> Self {
        Self {
            outside_pressure: 0.0,
            outside_temperature: None,
        }
    }
}

/// A config error: which file, which key, why.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {message}")]
pub struct ConfigFileError {
    pub file: PathBuf,
    pub message: String,
}

/// One server of a validated run: its executable and what its `check` said of its table.
#[derive(Debug, Clone)]
pub struct CheckedServer {
    pub role: Role,
    pub executable: PathBuf,
    pub check: CheckReport,
}

/// A config that passed every check, with resolved executables.
#[derive(Debug, Clone)]
pub struct ValidatedConfig {
    pub path: PathBuf,
    pub config: RunConfig,
    pub ticks_per_window: u64,
    /// `[coupling.adaptive]` in ticks, if configured.
    pub adaptive: Option<AdaptiveTicks>,
    /// Spatial dimension of the run (every server's).
    pub dim: usize,
    /// The exchanges, as field ids (source, target).
    pub exchanges: Vec<(FieldId, FieldId)>,
    /// The servers of the run (one or two), in [`Role::ALL`] order.
    pub servers: Vec<CheckedServer>,
    /// The recorder the run starts (`[recorder]` with `start = true`).
    pub recorder_executable: Option<PathBuf>,
}

impl ValidatedConfig {
    /// The servers of the run, in [`Role::ALL`] order.
    pub fn roles(&self) -> Vec<Role> {
        self.servers.iter().map(|s| s.role).collect()
    }
    /// Whether the run has `role`.
    pub fn has(&self, role: Role) -> bool {
        self.servers.iter().any(|s| s.role == role)
    }
    fn server(&self, role: Role) -> &CheckedServer {
        self.servers
            .iter()
            .find(|s| s.role == role)
            .unwrap_or_else(|| panic!("the run has no {role}"))
    }
    /// The executable of `role` (a server of the run).
    pub fn executable(&self, role: Role) -> &Path {
        &self.server(role).executable
    }
    /// What `role`'s `check` reported (a server of the run).
    pub fn check(&self, role: Role) -> &CheckReport {
        &self.server(role).check
    }
    pub fn args(&self, role: Role) -> &[String] {
        match role {
            Role::Flow => &self.config.servers.flow.args,
            Role::Solid => &self.config.servers.solid.args,
        }
    }
    /// The server's own table as TOML text, sent to it at setup.
    pub fn server_table(&self, role: Role) -> Result<String, toml::ser::Error> {
        toml::to_string(self.config.table(role).unwrap_or(&toml::Table::new()))
    }
    /// The directory relative paths of the config are relative to.
    pub fn base_dir(&self) -> &Path {
        self.path.parent().unwrap_or(Path::new("."))
    }
}

/// `[recorder]`: what is recorded, how often, and the recorder the run starts.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecorderSection {
    /// Start a recorder with the run (default true). `false` only sets the cadence for
    /// recorders attached from outside (`recorder attach RUN_ID --out DIR`).
    #[serde(default = "yes")]
    pub start: bool,
    /// Windows between records (default 1). The initial state and the last window are
    /// always recorded.
    #[serde(default = "one")]
    pub every: u64,
    /// Windows between restart checkpoints (default 0: none).
    #[serde(default)]
    pub checkpoint_every: u64,
    /// Output directory of the started recorder, relative to `--out` (default: `--out`).
    #[serde(default)]
    pub out: Option<PathBuf>,
    /// The recorder executable, relative to the config file (default: `recorder` beside
    /// the orchestrator).
    #[serde(default)]
    pub executable: Option<PathBuf>,
    /// Longest wait for a recorder to store one record, s (default 600).
    #[serde(default = "recorder_timeout")]
    pub timeout: f64,
}

fn yes() -> bool {
    true
}
fn one() -> u64 {
    1
}
fn recorder_timeout() -> f64 {
    600.0
}

impl Default for RecorderSection {
    /// The cadence recorders attached from outside get when the config has no `[recorder]`.
    fn default() -> Self {
        Self {
            start: false,
            every: 1,
            checkpoint_every: 0,
            out: None,
            executable: None,
            timeout: recorder_timeout(),
        }
    }
}

/// Reads, parses and validates `path`. `beside` is the directory default executables are looked up in.
pub fn load(path: &Path, beside: &Path) -> Result<ValidatedConfig, ConfigFileError> {
    let err = |message: String| ConfigFileError {
        file: path.to_path_buf(),
        message,
    };
    let text =
        std::fs::read_to_string(path).map_err(|e| err(format!("cannot read the file: {e}")))?;
    let config: RunConfig =
        toml::from_str(&text).map_err(|e| err(format!("{e}").trim_end().to_string()))?;
    validate(path, config, beside).map_err(err)
}

fn positive(key: &str, v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!(
            "`{key}`: must be a positive finite number (got {v})"
        ))
    }
}

/// Longest `run.name`: the default run id `NAME-PID-HEX` must stay a valid run id.
pub const MAX_RUN_NAME_LEN: usize = proto::names::MAX_RUN_ID_LEN - 20;

/// Longest timeout accepted, s (a year; a longer one is a typo, and would overflow clocks).
const MAX_TIMEOUT: f64 = 3.2e7;

fn timeout(key: &str, v: f64) -> Result<(), String> {
    positive(key, v)?;
    if v > MAX_TIMEOUT {
        return Err(format!(
            "`{key}`: at most {MAX_TIMEOUT} s (a year), got {v}"
        ));
    }
    Ok(())
}

fn validate(path: &Path, config: RunConfig, beside: &Path) -> Result<ValidatedConfig, String> {
    let c = &config.coupling;
    positive("coupling.window", c.window)?;
    positive("coupling.tick", c.tick)?;
    timeout("coupling.step_timeout", c.step_timeout)?;
    timeout("coupling.setup_timeout", c.setup_timeout)?;
    let imp = &c.implicit;
    if imp.max_iterations == 0 {
        return Err("`coupling.implicit.max_iterations`: must be at least 1".into());
    }
    if !(imp.tolerance.is_finite() && imp.tolerance > 0.0) {
        return Err("`coupling.implicit.tolerance`: must be positive and finite".into());
    }
    if !(imp.relaxation > 0.0 && imp.relaxation <= 1.0) {
        return Err("`coupling.implicit.relaxation`: must be in (0, 1]".into());
    }
    if imp.max_columns == 0 {
        return Err("`coupling.implicit.max_columns`: must be at least 1".into());
    }
    if !(imp.filter >= 0.0 && imp.filter < 1.0) {
        return Err("`coupling.implicit.filter`: must be in [0, 1)".into());
    }
    if c.windows == 0 {
        return Err("`coupling.windows`: must be at least 1".into());
    }
    let ticks_per_window = whole_ticks("coupling.window", c.window, c.tick)?;
    let adaptive = adaptive_ticks(c, ticks_per_window)?;
    if ticks_per_window
        .checked_mul(c.windows)
        .is_none_or(|t| t > u64::MAX / 2)
    {
        return Err("`coupling.windows`: the run is longer than the tick counter can hold".into());
    }
    if let Some(stop) = &c.stop {
        if !stop.above.is_finite() {
            return Err("`coupling.stop.above`: must be finite".into());
        }
        if !(stop.after.is_finite() && stop.after >= 0.0) {
            return Err("`coupling.stop.after`: must be finite and >= 0 (s)".into());
        }
        if stop.column.is_empty() {
            return Err("`coupling.stop.column`: must name a QoI column".into());
        }
    }
    if !config.mapping.outside_pressure.is_finite() {
        return Err("`mapping.outside_pressure`: must be finite".into());
    }
    if let Some(t) = config.mapping.outside_temperature {
        if !(t.is_finite() && t > 0.0) {
            return Err("`mapping.outside_temperature`: must be a positive temperature, K".into());
        }
    }
    if let Some(name) = &config.run.name {
        proto::names::validate_run_id(name).map_err(|e| format!("`run.name`: {e}"))?;
        if name.len() > MAX_RUN_NAME_LEN {
            return Err(format!(
                "`run.name`: at most {MAX_RUN_NAME_LEN} bytes (the default run id adds the pid and a time stamp), got {}",
                name.len()
            ));
        }
    }
    crate::outcome::validate(&config.outcome)?;
    let roles = config.roles();
    if roles.is_empty() {
        return Err(
            "the config has neither a `[flow]` nor a `[solid]` table: a run needs at least one server".into(),
        );
    }
    let exchanges = config
        .coupling
        .exchanges(roles.len())
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let field = |what: &str, key: &str| {
                FieldId::from_key(key).ok_or_else(|| {
                    format!(
                        "`coupling.exchange[{i}].{what}`: unknown field `{key}` (known: {})",
                        FieldId::ALL.map(|f| f.key()).join(", ")
                    )
                })
            };
            Ok((field("source", &e.source)?, field("target", &e.target)?))
        })
        .collect::<Result<Vec<_>, String>>()?;
    if roles.len() == 1 && !exchanges.is_empty() {
        return Err(format!(
            "`coupling.exchange`: a run of the {} alone has no partner to exchange fields with (remove the exchanges or add the other server's table)",
            roles[0]
        ));
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let limit = Duration::from_secs_f64(config.coupling.setup_timeout);
    let executables = roles
        .iter()
        .map(|&role| {
            let process = match role {
                Role::Flow => &config.servers.flow,
                Role::Solid => &config.servers.solid,
            };
            resolve_executable(base, beside, role, process)
        })
        .collect::<Result<Vec<_>, String>>()?;
    // Both servers judge their tables at once (each builds its model to do so); a
    // refusal is reported in role order, whichever finished first.
    let checks: Vec<Result<CheckReport, String>> = std::thread::scope(|scope| {
        let handles: Vec<_> = roles
            .iter()
            .zip(&executables)
            .map(|(&role, exe)| scope.spawn(move || server_check(role, exe, path, limit)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("a server check panicked".into()))
            })
            .collect()
    });
    let mut servers = Vec::new();
    for ((role, executable), check) in roles.iter().zip(executables).zip(checks) {
        servers.push(CheckedServer {
            role: *role,
            executable,
            check: check?,
        });
    }
    // The plan as the checked builds describe it (the handshake checks it again).
    crate::plan::CouplingPlan::build(
        &exchanges,
        &servers
            .iter()
            .map(|s| (s.role, (&s.check).into()))
            .collect::<Vec<_>>(),
    )
    .map_err(|e| e.to_string())?;
    if let [a, b] = servers.as_slice() {
        if a.check.dim != b.check.dim {
            return Err(format!(
                "`flow` describes a {}D discretization but `solid` a {}D one: both servers must run in the same dimension",
                a.check.dim, b.check.dim
            ));
        }
    }
    let recorder_executable = match &config.recorder {
        Some(r) => {
            if r.every == 0 {
                return Err("`recorder.every`: must be at least 1 (windows)".into());
            }
            timeout("recorder.timeout", r.timeout)?;
            if let Some(out) = &r.out {
                if out.is_absolute()
                    || out
                        .components()
                        .any(|c| c == std::path::Component::ParentDir)
                {
                    return Err(format!(
                        "`recorder.out`: {} must be a relative path inside the run's --out directory",
                        out.display()
                    ));
                }
            }
            if r.start {
                Some(resolve_program(
                    base,
                    beside,
                    "recorder.executable",
                    "recorder",
                    r.executable.as_deref(),
                )?)
            } else {
                None
            }
        }
        None => None,
    };
    Ok(ValidatedConfig {
        path: path.to_path_buf(),
        dim: servers[0].check.dim as usize,
        config,
        ticks_per_window,
        adaptive,
        exchanges,
        servers,
        recorder_executable,
    })
}

/// Runs `EXE check CONFIG`: the server judges its own table. A refusal (exit code 2)
/// carries the server's message, which names the file and the key.
fn server_check(
    role: Role,
    exe: &Path,
    config: &Path,
    limit: Duration,
) -> Result<CheckReport, String> {
    let child = Command::new(exe)
        .arg("check")
        .arg(config)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .env("RUST_LOG", "error")
        .spawn()
        .map_err(|e| {
            format!(
                "{role} ({}) cannot be started to check its table: {e}",
                exe.display()
            )
        })?;
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let started = Instant::now();
    let output = match rx.recv_timeout(limit) {
        Ok(Ok(o)) => o,
        Ok(Err(e)) => return Err(format!("{role} ({}) check failed: {e}", exe.display())),
        Err(_) => {
            // SAFETY: kill has no memory preconditions; the pid is our own child's.
            unsafe {
                libc::kill(pid as libc::pid_t, libc::SIGKILL);
            }
            return Err(format!(
                "{role} ({}) did not finish checking its table within {:.1} s (`coupling.setup_timeout`)",
                exe.display(),
                started.elapsed().as_secs_f64()
            ));
        }
    };
    let stderr = String::from_utf8_lossy(&output.stderr).trim().to_string();
    match output.status.code() {
        Some(0) => {
            let stdout = String::from_utf8_lossy(&output.stdout);
            let report: CheckReport = toml::from_str(&stdout).map_err(|e| {
                format!(
                    "{role} ({}) answered `check` with an unreadable report: {}",
                    exe.display(),
                    e.to_string().trim_end()
                )
            })?;
            if report.server != role.process_name() {
                return Err(format!(
                    "{} checked the config as `{}`, expected `{}`",
                    exe.display(),
                    report.server,
                    role.process_name()
                ));
            }
            Ok(report)
        }
        Some(code) if code == i32::from(proto::server::CHECK_REFUSED) => Err(format!(
            "{role} ({}) refuses its table: {}",
            exe.display(),
            // the message starts with the file name, which the caller adds again
            stderr
                .strip_prefix(&format!("{}: ", config.display()))
                .unwrap_or(&stderr)
        )),
        _ => Err(format!(
            "{role} ({}) failed to check its table ({}): {stderr}",
            exe.display(),
            output.status
        )),
    }
}

fn resolve_executable(
    base: &Path,
    beside: &Path,
    role: Role,
    p: &ServerProcess,
) -> Result<PathBuf, String> {
    resolve_program(
        base,
        beside,
        &format!("servers.{}.executable", role.key()),
        role.process_name(),
        p.executable.as_deref(),
    )
}

/// The executable `key` names (relative to the config's directory `base`), or the
/// default `name` in `beside`; it must be an executable file.
fn resolve_program(
    base: &Path,
    beside: &Path,
    key: &str,
    name: &str,
    given: Option<&Path>,
) -> Result<PathBuf, String> {
    let (key, candidate) = match given {
        Some(e) if e.is_absolute() => (key.to_string(), e.to_path_buf()),
        Some(e) => (key.to_string(), base.join(e)),
        None => (format!("{key} (default)"), beside.join(name)),
    };
    let meta = std::fs::metadata(&candidate)
        .map_err(|e| format!("`{key}`: {} cannot be used: {e}", candidate.display()))?;
    use std::os::unix::fs::PermissionsExt;
    if !meta.is_file() || meta.permissions().mode() & 0o111 == 0 {
        return Err(format!(
            "`{key}`: {} is not an executable file",
            candidate.display()
        ));
    }
    Ok(candidate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_coupling_key_is_named() {
        let e = toml::from_str::<CouplingSection>("window = 1.0\nwindows = 2\nwindowz = 3\n")
            .unwrap_err();
        assert!(e.to_string().contains("windowz"), "{e}");
    }
}

#[cfg(test)]
mod load_tests {
    use super::*;

    #[test]
    fn implicit_settings_are_checked_naming_the_key() {
        let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/caprock_tension.toml");
        let text = std::fs::read_to_string(&example).unwrap();
        let with = |implicit: &str| -> Result<RunConfig, String> {
            toml::from_str(&format!("{text}\n[coupling.implicit]\n{implicit}\n"))
                .map_err(|e: toml::de::Error| e.to_string())
        };
        let defaults = with("").unwrap().coupling.implicit;
        assert_eq!(
            (
                defaults.max_iterations,
                defaults.tolerance,
                defaults.relaxation
            ),
            (30, 1.0e-6, 0.5)
        );
        assert_eq!(defaults.acceleration, Acceleration::Aitken);
        assert!(with("tolerence = 1e-6").unwrap_err().contains("tolerence"));
        assert!(with("acceleration = \"newton\"")
            .unwrap_err()
            .contains("newton"));
        for (bad, key) in [
            ("relaxation = 1.5", "`coupling.implicit.relaxation`"),
            ("relaxation = 0.0", "`coupling.implicit.relaxation`"),
            ("tolerance = 0.0", "`coupling.implicit.tolerance`"),
            ("tolerance = nan", "`coupling.implicit.tolerance`"),
            ("max_iterations = 0", "`coupling.implicit.max_iterations`"),
            ("max_columns = 0", "`coupling.implicit.max_columns`"),
            ("filter = 1.0", "`coupling.implicit.filter`"),
            ("filter = nan", "`coupling.implicit.filter`"),
        ] {
            let e = validate(&example, with(bad).unwrap(), Path::new("/")).unwrap_err();
            assert!(e.contains(key), "{bad}: {e}");
        }
    }

    #[test]
    fn a_missing_default_executable_is_named() {
        let empty = tempfile::tempdir().unwrap();
        let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/caprock_tension.toml");
        let e = load(&example, empty.path()).unwrap_err().to_string();
        assert!(e.contains("servers.flow.executable (default)"), "{e}");
        assert!(e.contains("caprock_tension.toml"), "{e}");
    }

    #[test]
    fn a_missing_recorder_executable_is_named_after_the_servers() {
        // The servers are found beside the test binary's target dir; the recorder is not
        // in an empty directory given as its explicit place.
        let dir = tempfile::tempdir().unwrap();
        let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/caprock_tension.toml");
        let text = std::fs::read_to_string(&example).unwrap().replace(
            "checkpoint_every = 8",
            &format!(
                "checkpoint_every = 8\nexecutable = \"{}\"",
                dir.path().join("recorder").display()
            ),
        );
        let config: RunConfig = toml::from_str(&text).unwrap();
        let section = config.recorder.clone().unwrap();
        assert_eq!(
            (section.every, section.checkpoint_every, section.start),
            (1, 8, true)
        );
        let base = example.parent().unwrap();
        let e = resolve_program(
            base,
            dir.path(),
            "recorder.executable",
            "recorder",
            section.executable.as_deref(),
        )
        .unwrap_err();
        assert!(e.contains("`recorder.executable`"), "{e}");
        assert!(e.contains("No such file"), "{e}");
    }

    #[test]
    fn recorder_keys_are_checked() {
        let bad = |text: &str| toml::from_str::<RecorderSection>(text);
        assert!(bad("everry = 2")
            .unwrap_err()
            .to_string()
            .contains("everry"));
        let ok = bad("").unwrap();
        assert!(ok.start && ok.every == 1 && ok.checkpoint_every == 0);
        assert!(!RecorderSection::default().start);
    }

    #[test]
    fn a_file_that_is_not_there_is_named() {
        let e = load(Path::new("/no/such/run.toml"), Path::new("/"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("/no/such/run.toml: cannot read"), "{e}");
    }

    #[test]
    fn the_default_plan_is_pressure_to_particles_and_damage_to_cells() {
        let c: CouplingSection = toml::from_str("window = 1.0\nwindows = 2\n").unwrap();
        let both = c.exchanges(2);
        assert_eq!(both.len(), 2);
        assert_eq!(both[0].source, "pressure");
        assert_eq!(both[1].target, "damage_on_cells");
        assert!(
            c.exchanges(1).is_empty(),
            "a run of one server exchanges nothing"
        );
    }
}
