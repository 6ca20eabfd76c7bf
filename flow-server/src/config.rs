//! The `[flow]` configuration table: serde types and validation.
//!
//! Every struct and enum denies unknown fields, so a misspelt key is an error naming it.
//! The table round-trips through `toml::to_string` / `toml::from_str` (the orchestrator embeds
//! it in its own config and sends it to the server as a TOML string).

use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A configuration error: `key` is the dotted path relative to the `[flow]` table
/// (e.g. `rock.permeability`, `boundary[1].tag`), `reason` says what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}`: {reason}")]
pub struct ConfigError {
    /// Dotted key path relative to the flow table.
    pub key: String,
    /// Human-readable reason.
    pub reason: String,
}

impl ConfigError {
    pub(crate) fn new(key: impl Into<String>, reason: impl Into<String>) -> ConfigError {
        ConfigError {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// The `[flow]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowConfig {
    /// Mesh source.
    pub mesh: MeshConfig,
    /// Fluid properties.
    pub fluid: FluidConfig,
    /// Rock (matrix) properties.
    pub rock: RockConfig,
    /// Time stepping inside one coupling window.
    #[serde(default)]
    pub time: TimeConfig,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialConfig,
    /// Boundary conditions on tagged boundaries; boundaries not listed are no-flow.
    #[serde(default)]
    pub boundary: Vec<BoundaryConfig>,
    /// Quantities of interest reported after every window.
    #[serde(default)]
    pub qoi: Vec<QoiConfig>,
}

/// Mesh source, selected by `generator`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "generator", rename_all = "snake_case", deny_unknown_fields)]
pub enum MeshConfig {
    /// Structured mesh of a rectangle; boundary tags `left`, `right`, `bottom`, `top`.
    Rectangle {
        /// Cell kind: `"tri3"` or `"quad4"`.
        cell: mesh::CellKind,
        /// x range `[x0, x1]`, m.
        x: [f64; 2],
        /// y range `[y0, y1]`, m.
        y: [f64; 2],
        /// Number of cells along x (≥ 1).
        nx: usize,
        /// Number of cells along y (≥ 1).
        ny: usize,
    },
}

impl MeshConfig {
    /// Boundary tags the mesh source provides.
    pub fn tags(&self) -> &'static [&'static str] {
        match self {
            MeshConfig::Rectangle { .. } => &mesh::generate::RECTANGLE_TAGS,
        }
    }

    /// Spatial dimension.
    pub fn dim(&self) -> usize {
        match self {
            MeshConfig::Rectangle { .. } => 2,
        }
    }

    /// Generator name as written in the config.
    pub fn generator(&self) -> &'static str {
        match self {
            MeshConfig::Rectangle { .. } => "rectangle",
        }
    }

    /// Builds the mesh.
    pub fn build(&self) -> Result<mesh::Mesh, mesh::MeshError> {
        match *self {
            MeshConfig::Rectangle { cell, x, y, nx, ny } => {
                mesh::generate::rectangle(x, y, nx, ny, cell)
            }
        }
    }
}

/// Fluid properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidConfig {
    /// Dynamic viscosity μ, Pa s (> 0).
    pub viscosity: f64,
}

/// Rock properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RockConfig {
    /// Intact permeability k0, m² (> 0).
    pub permeability: f64,
    /// Permeability of fully damaged rock kf, m² (> 0); `k = (1 − d) k0 + d kf`.
    pub fractured_permeability: f64,
    /// Specific storage S_s, 1/Pa (≥ 0; 0 makes every step quasi-static).
    pub specific_storage: f64,
}

/// Time stepping.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Largest backward-Euler sub-step inside one coupling window, s (> 0). Absent: one
    /// step per window.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_step: Option<f64>,
}

/// Initial state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// Uniform initial pressure, Pa (Dirichlet nodes take their boundary value instead).
    #[serde(default)]
    pub pressure: f64,
}

/// Kind of boundary condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum BcKind {
    /// Prescribed pressure, `value` in Pa.
    Dirichlet,
    /// Prescribed total volumetric inflow over the whole boundary, `value` in m²/s per unit
    /// thickness (2D), positive into the domain; applied as a uniform normal flux density.
    TotalFlux,
}

/// One boundary condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryConfig {
    /// Boundary tag of the mesh.
    pub tag: String,
    /// Condition kind.
    pub kind: BcKind,
    /// Pressure (Pa) for `dirichlet`, total inflow (m²/s in 2D) for `total_flux`.
    pub value: f64,
}

/// A quantity of interest, selected by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum QoiConfig {
    /// Outward volumetric flux through a tagged boundary, m²/s (2D, per unit thickness).
    BoundaryFlux {
        /// Column name in the QoI output.
        name: String,
        /// Boundary tag.
        tag: String,
    },
    /// Pressure interpolated at a point, Pa.
    PointPressure {
        /// Column name in the QoI output.
        name: String,
        /// Point coordinates, m (`dim` values).
        point: Vec<f64>,
    },
    /// Length-weighted mean pressure over a tagged boundary, Pa (e.g. borehole pressure).
    BoundaryMeanPressure {
        /// Column name in the QoI output.
        name: String,
        /// Boundary tag.
        tag: String,
    },
}

impl QoiConfig {
    /// The QoI's name.
    pub fn name(&self) -> &str {
        match self {
            QoiConfig::BoundaryFlux { name, .. }
            | QoiConfig::PointPressure { name, .. }
            | QoiConfig::BoundaryMeanPressure { name, .. } => name,
        }
    }
}

/// Name of the QoI that is always reported.
pub const MEAN_PERMEABILITY: &str = "mean_permeability";

fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            key,
            format!("must be positive and finite, got {v}"),
        ))
    }
}

fn finite(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(key, format!("must be finite, got {v}")))
    }
}

impl FlowConfig {
    /// Parses a `[flow]` table from TOML text (the table's content, not wrapped in `[flow]`)
    /// and validates it. Parse errors carry toml's message (line, column, key) with key `""`.
    pub fn from_toml_str(text: &str) -> Result<FlowConfig, ConfigError> {
        let cfg: FlowConfig =
            toml::from_str(text).map_err(|e| ConfigError::new("", e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Serialises to TOML text that [`FlowConfig::from_toml_str`] reads back.
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::new("", e.to_string()))
    }

    /// Checks ranges and cross-references. Point QoIs are located on the mesh later, in
    /// `FlowModel::new`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match &self.mesh {
            MeshConfig::Rectangle { x, y, nx, ny, .. } => {
                for (key, r) in [("mesh.x", x), ("mesh.y", y)] {
                    finite(key, r[0])?;
                    finite(key, r[1])?;
                    if !(r[1] > r[0]) {
                        return Err(ConfigError::new(
                            key,
                            format!("upper bound {} must exceed lower bound {}", r[1], r[0]),
                        ));
                    }
                }
                for (key, n) in [("mesh.nx", *nx), ("mesh.ny", *ny)] {
                    if n == 0 {
                        return Err(ConfigError::new(key, "must be at least 1"));
                    }
                }
                if (nx + 1)
                    .checked_mul(ny + 1)
                    .is_none_or(|n| n > u32::MAX as usize)
                {
                    return Err(ConfigError::new(
                        "mesh.nx",
                        "too many nodes for u32 indices",
                    ));
                }
            }
        }
        positive("fluid.viscosity", self.fluid.viscosity)?;
        positive("rock.permeability", self.rock.permeability)?;
        positive(
            "rock.fractured_permeability",
            self.rock.fractured_permeability,
        )?;
        let ss = self.rock.specific_storage;
        if !(ss.is_finite() && ss >= 0.0) {
            return Err(ConfigError::new(
                "rock.specific_storage",
                format!("must be non-negative and finite, got {ss}"),
            ));
        }
        if let Some(h) = self.time.max_step {
            positive("time.max_step", h)?;
        }
        finite("initial.pressure", self.initial.pressure)?;

        let tags = self.mesh.tags();
        let known = |key: String, tag: &str| -> Result<(), ConfigError> {
            if tags.contains(&tag) {
                Ok(())
            } else {
                Err(ConfigError::new(
                    key,
                    format!(
                        "unknown boundary tag `{tag}` for generator `{}` (known: {})",
                        self.mesh.generator(),
                        tags.join(", ")
                    ),
                ))
            }
        };
        let mut seen: HashMap<&str, usize> = HashMap::new();
        for (i, b) in self.boundary.iter().enumerate() {
            known(format!("boundary[{i}].tag"), &b.tag)?;
            if let Some(j) = seen.insert(&b.tag, i) {
                return Err(ConfigError::new(
                    format!("boundary[{i}].tag"),
                    format!(
                        "boundary `{}` already has a condition in boundary[{j}]",
                        b.tag
                    ),
                ));
            }
            finite(&format!("boundary[{i}].value"), b.value)?;
        }
        let has_dirichlet = self.boundary.iter().any(|b| b.kind == BcKind::Dirichlet);
        if !has_dirichlet && ss == 0.0 {
            return Err(ConfigError::new(
                "boundary",
                "no dirichlet boundary and rock.specific_storage = 0: the pressure is determined only up to a constant",
            ));
        }

        let mut names: HashMap<&str, usize> = HashMap::new();
        for (i, q) in self.qoi.iter().enumerate() {
            let name = q.name();
            if name.is_empty() {
                return Err(ConfigError::new(
                    format!("qoi[{i}].name"),
                    "must not be empty",
                ));
            }
            if name == MEAN_PERMEABILITY {
                return Err(ConfigError::new(
                    format!("qoi[{i}].name"),
                    format!("`{name}` is reserved (always reported)"),
                ));
            }
            if let Some(j) = names.insert(name, i) {
                return Err(ConfigError::new(
                    format!("qoi[{i}].name"),
                    format!("`{name}` is already used by qoi[{j}]"),
                ));
            }
            match q {
                QoiConfig::BoundaryFlux { tag, .. }
                | QoiConfig::BoundaryMeanPressure { tag, .. } => {
                    known(format!("qoi[{i}].tag"), tag)?;
                }
                QoiConfig::PointPressure { point, .. } => {
                    let key = format!("qoi[{i}].point");
                    if point.len() != self.mesh.dim() {
                        return Err(ConfigError::new(
                            key,
                            format!("needs {} coordinates, got {}", self.mesh.dim(), point.len()),
                        ));
                    }
                    if point.iter().any(|x| !x.is_finite()) {
                        return Err(ConfigError::new(key, "coordinates must be finite"));
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) const EXAMPLE: &str = r#"
[mesh]
generator = "rectangle"
cell = "quad4"
x = [0.0, 0.1]
y = [0.0, 0.05]
nx = 40
ny = 20

[fluid]
viscosity = 1.0e-3

[rock]
permeability = 1.0e-15
fractured_permeability = 1.0e-11
specific_storage = 1.0e-9

[time]
max_step = 1.0e-4

[initial]
pressure = 0.0

[[boundary]]
tag = "bottom"
kind = "dirichlet"
value = 1.0e6

[[qoi]]
name = "flux_top"
kind = "boundary_flux"
tag = "top"

[[qoi]]
name = "p_center"
kind = "point_pressure"
point = [0.05, 0.025]
"#;

    #[test]
    fn example_parses_validates_and_round_trips() {
        let cfg = FlowConfig::from_toml_str(EXAMPLE).unwrap();
        assert_eq!(cfg.time.max_step, Some(1e-4));
        assert_eq!(cfg.qoi.len(), 2);
        let text = cfg.to_toml_string().unwrap();
        let back: FlowConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, cfg);
        // Also inside a bigger document as the orchestrator embeds it.
        #[derive(Serialize, Deserialize)]
        struct Outer {
            flow: FlowConfig,
        }
        let outer = toml::to_string(&Outer { flow: cfg.clone() }).unwrap();
        let back: Outer = toml::from_str(&outer).unwrap();
        assert_eq!(back.flow, cfg);
        // Optional tables default.
        let mut min: FlowConfig = toml::from_str(EXAMPLE).unwrap();
        min.time = TimeConfig::default();
        let text = min.to_toml_string().unwrap();
        assert!(!text.contains("max_step"));
        assert_eq!(FlowConfig::from_toml_str(&text).unwrap(), min);
    }

    #[test]
    fn unknown_keys_are_rejected_naming_the_key() {
        for (bad, key) in [
            (EXAMPLE.replace("viscosity =", "viscosityy ="), "viscosityy"),
            (EXAMPLE.replace("nx = 40", "nx = 40\nnz = 3"), "nz"),
            (
                EXAMPLE.replace("tag = \"top\"", "tag = \"top\"\nunit = \"x\""),
                "unit",
            ),
            (
                EXAMPLE.replace("value = 1.0e6", "value = 1.0e6\nvalu = 2"),
                "valu",
            ),
            (format!("{EXAMPLE}\n[extra]\na = 1\n"), "extra"),
        ] {
            let err = FlowConfig::from_toml_str(&bad).unwrap_err();
            assert!(err.reason.contains(&format!("`{key}`")), "{key}: {err}");
        }
        let err = FlowConfig::from_toml_str(&EXAMPLE.replace("\"dirichlet\"", "\"neumann\""))
            .unwrap_err();
        assert!(err.reason.contains("neumann"), "{err}");
    }

    fn with(f: impl FnOnce(&mut FlowConfig)) -> ConfigError {
        let mut cfg: FlowConfig = toml::from_str(EXAMPLE).unwrap();
        f(&mut cfg);
        cfg.validate().unwrap_err()
    }

    #[test]
    fn validate_names_the_offending_key() {
        let e = with(|c| c.rock.permeability = -1e-15);
        assert_eq!(e.key, "rock.permeability");
        assert_eq!(
            e.to_string(),
            "`rock.permeability`: must be positive and finite, got -0.000000000000001"
        );
        assert_eq!(
            with(|c| c.fluid.viscosity = f64::NAN).key,
            "fluid.viscosity"
        );
        assert_eq!(
            with(|c| c.rock.specific_storage = -1.0).key,
            "rock.specific_storage"
        );
        assert_eq!(with(|c| c.time.max_step = Some(0.0)).key, "time.max_step");
        assert_eq!(
            with(|c| {
                let MeshConfig::Rectangle { x, .. } = &mut c.mesh;
                *x = [1.0, 0.0];
            })
            .key,
            "mesh.x"
        );
        assert_eq!(
            with(|c| {
                let MeshConfig::Rectangle { ny, .. } = &mut c.mesh;
                *ny = 0;
            })
            .key,
            "mesh.ny"
        );
        let e = with(|c| c.boundary[0].tag = "side".into());
        assert_eq!(e.key, "boundary[0].tag");
        assert!(e.reason.contains("left, right, bottom, top"));
        let e = with(|c| {
            let b = c.boundary[0].clone();
            c.boundary.push(BoundaryConfig {
                kind: BcKind::TotalFlux,
                ..b
            })
        });
        assert_eq!(e.key, "boundary[1].tag");
        let e = with(|c| {
            c.boundary.clear();
            c.rock.specific_storage = 0.0;
        });
        assert_eq!(e.key, "boundary");
        let e = with(|c| {
            c.qoi[1] = QoiConfig::BoundaryFlux {
                name: "flux_top".into(),
                tag: "top".into(),
            }
        });
        assert_eq!(e.key, "qoi[1].name");
        let e = with(|c| {
            c.qoi[1] = QoiConfig::PointPressure {
                name: "p".into(),
                point: vec![0.0],
            }
        });
        assert_eq!(e.key, "qoi[1].point");
        let e = with(|c| {
            c.qoi[0] = QoiConfig::BoundaryFlux {
                name: "mean_permeability".into(),
                tag: "top".into(),
            }
        });
        assert_eq!(e.key, "qoi[0].name");
    }
}
