//! The run configuration (one TOML file) and its validation. Everything is
//! checked here, before any process starts; every error names the file, the
//! key and the reason.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use flow_server::FlowConfig;
use proto::Role;
use solid_server::SolidConfig;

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
    /// The flow-server's table (see `flow_server::FlowConfig`).
    pub flow: FlowConfig,
    /// The solid-server's table (see `solid_server::SolidConfig`).
    pub solid: SolidConfig,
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
    /// Extra command-line arguments.
    #[serde(default)]
    pub args: Vec<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingSection {
    /// Pore pressure given to particles outside the flow mesh, Pa.
    #[serde(default)]
    pub outside_pressure: f64,
}

impl Default for MappingSection {
    fn default() -> Self {
        Self {
            outside_pressure: 0.0,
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

/// A config that passed every check, with resolved executables.
#[derive(Debug, Clone)]
pub struct ValidatedConfig {
    pub path: PathBuf,
    pub config: RunConfig,
    pub ticks_per_window: u64,
    /// Spatial dimension of the run (both servers').
    pub dim: usize,
    pub flow_executable: PathBuf,
    pub solid_executable: PathBuf,
}

impl ValidatedConfig {
    pub fn executable(&self, role: Role) -> &Path {
        match role {
            Role::Flow => &self.flow_executable,
            Role::Solid => &self.solid_executable,
        }
    }
    pub fn args(&self, role: Role) -> &[String] {
        match role {
            Role::Flow => &self.config.servers.flow.args,
            Role::Solid => &self.config.servers.solid.args,
        }
    }
    /// The server's own table as TOML text, sent to it at setup.
    pub fn server_table(&self, role: Role) -> Result<String, toml::ser::Error> {
        match role {
            Role::Flow => toml::to_string(&self.config.flow),
            Role::Solid => toml::to_string(&self.config.solid),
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

fn validate(path: &Path, mut config: RunConfig, beside: &Path) -> Result<ValidatedConfig, String> {
    let c = &config.coupling;
    positive("coupling.window", c.window)?;
    positive("coupling.tick", c.tick)?;
    positive("coupling.step_timeout", c.step_timeout)?;
    positive("coupling.setup_timeout", c.setup_timeout)?;
    if c.windows == 0 {
        return Err("`coupling.windows`: must be at least 1".into());
    }
    let ticks = c.window / c.tick;
    let ticks_per_window = ticks.round();
    if ticks_per_window < 1.0 || (ticks - ticks_per_window).abs() > 1e-9 * ticks_per_window {
        return Err(format!(
            "`coupling.window`: {} s is not a whole number of ticks of {} s (`coupling.tick`)",
            c.window, c.tick
        ));
    }
    let ticks_per_window = ticks_per_window as u64;
    if ticks_per_window
        .checked_mul(c.windows)
        .is_none_or(|t| t > u64::MAX / 2)
    {
        return Err("`coupling.windows`: the run is longer than the tick counter can hold".into());
    }
    if !config.mapping.outside_pressure.is_finite() {
        return Err("`mapping.outside_pressure`: must be finite".into());
    }
    if let Some(name) = &config.run.name {
        proto::names::validate_run_id(name).map_err(|e| format!("`run.name`: {e}"))?;
    }
    config
        .flow
        .validate()
        .map_err(|e| format!("`flow.{}`: {}", e.key, e.reason))?;
    config
        .solid
        .validate()
        .map_err(|e| format!("`solid.{}`: {}", e.key, e.reason))?;
    let base = path.parent().unwrap_or(Path::new("."));
    // A mesh file is resolved against the config's directory, so the server (which
    // gets the table as text) reads the same file; then the whole mesh is built once
    // here, so every tag and region the config names is checked before anything starts.
    resolve_mesh_file(&mut config.flow.mesh, base, "flow.mesh.file")?;
    if let Some(mesh) = &mut config.solid.mesh {
        resolve_mesh_file(mesh, base, "solid.mesh.file")?;
    }
    let flow_mesh = config
        .flow
        .mesh
        .build()
        .map_err(|e| format!("`flow.mesh`: {e}"))?;
    config
        .flow
        .check_against_mesh(&flow_mesh)
        .map_err(|e| format!("`flow.{}`: {}", e.key, e.reason))?;
    let dim = flow_mesh.dim;
    drop(flow_mesh);
    if config.solid.dim() != dim {
        return Err(format!(
            "`flow.mesh` is {dim}D but `solid.lattice` is {}D: both servers must run in the same dimension",
            config.solid.dim()
        ));
    }
    let flow_executable = resolve_executable(base, beside, Role::Flow, &config.servers.flow)?;
    let solid_executable = resolve_executable(base, beside, Role::Solid, &config.servers.solid)?;
    Ok(ValidatedConfig {
        path: path.to_path_buf(),
        config,
        ticks_per_window,
        dim,
        flow_executable,
        solid_executable,
    })
}

/// Resolves a `gmsh` mesh file against the config's directory (in place) and checks
/// that it exists; `key` names it in the error. Generators are left alone.
fn resolve_mesh_file(mesh: &mut mesh::MeshSpec, base: &Path, key: &str) -> Result<(), String> {
    let Some(resolved) = mesh.resolve_file(base) else {
        return Ok(());
    };
    if !resolved.is_file() {
        return Err(format!("`{key}`: {} does not exist", resolved.display()));
    }
    if resolved.to_str().is_none() {
        return Err(format!(
            "`{key}`: {} is not valid UTF-8",
            resolved.display()
        ));
    }
    Ok(())
}

fn resolve_executable(
    base: &Path,
    beside: &Path,
    role: Role,
    p: &ServerProcess,
) -> Result<PathBuf, String> {
    let (key, candidate) = match &p.executable {
        Some(e) if e.is_absolute() => (format!("servers.{}.executable", role.key()), e.clone()),
        Some(e) => (format!("servers.{}.executable", role.key()), base.join(e)),
        None => (
            format!("servers.{}.executable (default)", role.key()),
            beside.join(role.process_name()),
        ),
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
    use std::os::unix::fs::PermissionsExt;

    fn fake_servers() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        for name in ["flow-server", "solid-server"] {
            let p = dir.path().join(name);
            std::fs::write(&p, "#!/bin/sh\n").unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        dir
    }

    fn example() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/caprock_tension.toml")
    }

    #[test]
    fn the_example_validates_with_whole_ticks_per_window() {
        let bin = fake_servers();
        let cfg = load(&example(), bin.path()).unwrap();
        assert_eq!(cfg.ticks_per_window, 50_000);
        assert_eq!(cfg.executable(Role::Solid), bin.path().join("solid-server"));
        // the server tables survive the round trip to TOML text
        let flow: FlowConfig = toml::from_str(&cfg.server_table(Role::Flow).unwrap()).unwrap();
        flow.validate().unwrap();
        let solid: SolidConfig = toml::from_str(&cfg.server_table(Role::Solid).unwrap()).unwrap();
        solid.validate().unwrap();
    }

    #[test]
    fn a_missing_default_executable_is_named() {
        let empty = tempfile::tempdir().unwrap();
        let e = load(&example(), empty.path()).unwrap_err().to_string();
        assert!(e.contains("servers.flow.executable (default)"), "{e}");
        assert!(e.contains("caprock_tension.toml"), "{e}");
    }

    #[test]
    fn a_solid_gmsh_mesh_is_resolved_against_the_config_directory() {
        let bin = fake_servers();
        let dir = tempfile::tempdir().unwrap();
        let text = std::fs::read_to_string(example()).unwrap();
        assert!(text.contains("[solid.lattice]\nx = [0.0, 0.1]\ny = [0.0, 0.05]\nspacing = 1.0e-3"));
        let text = text.replacen(
            "[solid.lattice]\nx = [0.0, 0.1]\ny = [0.0, 0.05]\nspacing = 1.0e-3",
            "[solid.mesh]\ngenerator = \"gmsh\"\nfile = \"plate.msh\"\n#",
            1,
        );
        let config = dir.path().join("run.toml");
        std::fs::write(&config, &text).unwrap();
        let e = load(&config, bin.path()).unwrap_err().to_string();
        let missing = dir.path().join("plate.msh");
        assert!(
            e.contains(&format!(
                "`solid.mesh.file`: {} does not exist",
                missing.display()
            )),
            "{e}"
        );
        std::fs::copy(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/meshes/caprock_plate.msh"),
            &missing,
        )
        .unwrap();
        let cfg = load(&config, bin.path()).unwrap();
        let solid: SolidConfig = toml::from_str(&cfg.server_table(Role::Solid).unwrap()).unwrap();
        assert_eq!(
            solid.mesh,
            Some(mesh::MeshSpec::Gmsh {
                file: missing.to_str().unwrap().to_string()
            })
        );
    }

    #[test]
    fn a_file_that_is_not_there_is_named() {
        let e = load(Path::new("/no/such/run.toml"), Path::new("/"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("/no/such/run.toml: cannot read"), "{e}");
    }
}
