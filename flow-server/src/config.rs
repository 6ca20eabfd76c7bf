//! The `[flow]` configuration table: serde types and validation.
//!
//! Every struct and enum denies unknown fields, so a misspelt key is an error naming it.
//! The table round-trips through `toml::to_string` / `toml::from_str` (the orchestrator embeds
//! it in its own config and sends it to the server as a TOML string).
//!
//! Two checks: [`FlowConfig::validate`] checks everything that does not need the mesh;
//! [`FlowConfig::check_against_mesh`] checks boundary tags, region names and point
//! dimensions against the built mesh (a Gmsh file's tags are only known from the file).
//! [`crate::FlowModel::new`] runs both.

pub use crate::bc::Value;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};

/// Spatial dimensions the flow library supports.
pub const DIMENSIONS: &[usize] = &[2, 3];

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
    /// Per-region overrides of rock and thermal properties, `[flow.regions.<name>]`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub regions: BTreeMap<String, RegionConfig>,
    /// Heat conduction; absent: no temperature unknown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal: Option<ThermalConfig>,
    /// Arrhenius reaction; absent: no species unknown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reaction: Option<ReactionConfig>,
    /// Time stepping inside one coupling window.
    #[serde(default)]
    pub time: TimeConfig,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialConfig,
    /// Boundary conditions on tagged boundaries; boundaries not listed are natural
    /// (no flow, insulated).
    #[serde(default)]
    pub boundary: Vec<BoundaryConfig>,
    /// Quantities of interest reported after every window.
    #[serde(default)]
    pub qoi: Vec<QoiConfig>,
}

/// One layer of a layered generator, listed bottom to top (`name`, `thickness`, `cells`).
pub use mesh::generate::Layer as LayerConfig;

/// Mesh source, selected by `generator` (shared with the solid server's `[solid.mesh]`).
pub use mesh::MeshSpec as MeshConfig;

/// Checks the mesh table, naming keys `mesh.<key>`.
fn validate_mesh(m: &MeshConfig) -> Result<(), ConfigError> {
    m.validate()
        .map_err(|e| e.within("mesh"))
}

/// Fluid properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidConfig {
    /// Dynamic viscosity μ, Pa s (> 0).
    pub viscosity: f64,
    /// Fluid density ρ_f for the gravity term, kg/m³ (≥ 0; default 0: no gravity term).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub density: f64,
    /// Gravity vector g, m/s² (`dim` components, e.g. `[0, -9.81]`); empty: off.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gravity: Vec<f64>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Permeability model.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PermeabilityModel {
    /// `k = (1 − d) k0 + d kf` with the damage `d` per cell (`FlowModel::set_damage`).
    #[default]
    Damage,
    /// `k = max(k0, w²/12)` with the crack opening `w` per cell
    /// (`FlowModel::set_crack_opening`).
    CubicLaw,
}

/// Rock properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RockConfig {
    /// Intact permeability k0, m² (> 0).
    pub permeability: f64,
    /// Permeability of fully damaged rock kf, m² (> 0); `k = (1 − d) k0 + d kf`.
    pub fractured_permeability: f64,
    /// Specific storage S_s, 1/Pa (≥ 0; 0 makes every pressure step quasi-static).
    pub specific_storage: f64,
    /// Permeability model (default `damage`).
    #[serde(default, skip_serializing_if = "is_default_model")]
    pub permeability_model: PermeabilityModel,
    /// Volumetric fluid source q_src, 1/s (default 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub source: f64,
    /// Biot coefficient α_B of the `−α_B ∂ε_v/∂t` source (default 0: off).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub biot_coefficient: f64,
}

fn is_default_model(m: &PermeabilityModel) -> bool {
    *m == PermeabilityModel::Damage
}

/// Per-region overrides; absent keys take the global value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionConfig {
    /// k0, m².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub permeability: Option<f64>,
    /// kf, m².
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fractured_permeability: Option<f64>,
    /// S_s, 1/Pa.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub specific_storage: Option<f64>,
    /// q_src, 1/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<f64>,
    /// ρ, kg/m³ (thermal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    /// C_p, J/(kg K).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heat_capacity: Option<f64>,
    /// κ, W/(m K).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conductivity: Option<f64>,
}

/// Heat conduction `ρ C_p ∂T/∂t − div(κ grad T) = ρ q̇ S` (no advection term).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalConfig {
    /// Density ρ, kg/m³ (> 0).
    pub density: f64,
    /// Heat capacity C_p, J/(kg K) (> 0).
    pub heat_capacity: f64,
    /// Conductivity κ, W/(m K) (> 0).
    pub conductivity: f64,
}

/// Rate `S = A exp(−E/(R T)) (p/p0)^r X^n (1 − aX)^m`, 1/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReactionConfig {
    /// Pre-exponential factor A, 1/s (≥ 0).
    pub prefactor: f64,
    /// Activation energy E, J/mol (≥ 0).
    pub activation_energy: f64,
    /// Pressure exponent r (≥ 0; default 0).
    #[serde(default)]
    pub pressure_exponent: f64,
    /// Reference pressure p0, Pa (> 0; default 1e5).
    #[serde(default = "default_p0")]
    pub reference_pressure: f64,
    /// Reaction order n (≥ 0; default 1).
    #[serde(default = "one")]
    pub order: f64,
    /// Coefficient a of `(1 − aX)^m` (default 0).
    #[serde(default)]
    pub coefficient_a: f64,
    /// Exponent m of `(1 − aX)^m` (≥ 0; default 0).
    #[serde(default)]
    pub exponent_m: f64,
    /// Heat of reaction q̇, J/kg (default 0); the heat source is `ρ q̇ S`.
    #[serde(default)]
    pub heat_of_reaction: f64,
    /// Gas generation β (default 0); the fluid source is `β S`, 1/s.
    #[serde(default)]
    pub gas_generation: f64,
}

fn default_p0() -> f64 {
    1.0e5
}
fn one() -> f64 {
    1.0
}

/// Default Newton tolerance (scaled residual and update, see `FlowModel`).
pub const DEFAULT_NEWTON_TOLERANCE: f64 = 1e-8;
/// Default Newton iteration limit per step.
pub const DEFAULT_MAX_NEWTON_ITERATIONS: u32 = 20;
/// Default growth factor of Δt after an accepted step.
pub const DEFAULT_STEP_GROWTH: f64 = 1.5;

/// Time stepping.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Largest backward-Euler sub-step inside one coupling window, s (> 0). Absent: one
    /// step per window (pressure only) or the window as the first trial step (Newton).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_step: Option<f64>,
    /// Smallest sub-step the Newton step control may cut to, s (> 0; default 1e-9 of the
    /// window).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_step: Option<f64>,
    /// Newton tolerance (default 1e-8).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub newton_tolerance: Option<f64>,
    /// Newton iteration limit per step (default 20).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_newton_iterations: Option<u32>,
    /// Growth factor of Δt after an accepted Newton step, in (1, 2] (default 1.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_growth: Option<f64>,
}

/// Initial state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// Uniform initial pressure, Pa (Dirichlet nodes take their boundary value instead).
    #[serde(default)]
    pub pressure: f64,
    /// Uniform initial temperature, K (> 0; needed with `thermal` or `reaction`; without
    /// `thermal` it is the fixed temperature of the reaction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
    /// Uniform initial species mass fraction X in [0, 1] (default 1: nothing converted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_fraction: Option<f64>,
}

/// The field a boundary condition acts on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BcField {
    /// Pressure (mass balance).
    #[default]
    Pressure,
    /// Temperature (energy balance).
    Temperature,
}

/// Kind of boundary condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum BcKind {
    /// Prescribed value (Pa or K).
    Dirichlet,
    /// Prescribed total inflow over the whole boundary, positive into the domain, applied
    /// as a uniform normal flux density: pressure m²/s (2D, per unit thickness) or m³/s
    /// (3D); temperature W/m (2D) or W (3D).
    TotalFlux,
    /// Temperature only: `−κ ∂T/∂n = h (T − T_ambient)`, `value` = T_ambient (K),
    /// `heat_transfer_coefficient` = h (W/m²/K).
    Robin,
    /// Natural (no flow / insulated), the same as not listing the boundary.
    Natural,
}

/// One boundary condition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryConfig {
    /// Boundary tag of the mesh.
    pub tag: String,
    /// Field (default `pressure`).
    #[serde(default)]
    pub field: BcField,
    /// Condition kind.
    pub kind: BcKind,
    /// Dirichlet value, total inflow, or Robin ambient temperature: a number or a
    /// `[[t, v], ...]` time table (not used by `natural`).
    #[serde(default)]
    pub value: Value,
    /// Robin h, W/m²/K (> 0; robin only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heat_transfer_coefficient: Option<f64>,
}

/// A quantity of interest, selected by `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum QoiConfig {
    /// Outward volumetric flux through a tagged boundary, m²/s (2D) or m³/s (3D).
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
    /// Measure-weighted mean pressure over a tagged boundary, Pa (e.g. borehole pressure).
    BoundaryMeanPressure {
        /// Column name in the QoI output.
        name: String,
        /// Boundary tag.
        tag: String,
    },
    /// Outward heat flux through a tagged boundary, W/m (2D) or W (3D); needs `thermal`.
    BoundaryHeatFlux {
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
            | QoiConfig::BoundaryMeanPressure { name, .. }
            | QoiConfig::BoundaryHeatFlux { name, .. } => name,
        }
    }
}

/// Name of the QoI that is always reported.
pub const MEAN_PERMEABILITY: &str = "mean_permeability";
/// Name of the QoI reported when `thermal` is on (K).
pub const MAX_TEMPERATURE: &str = "max_temperature";
/// Name of the QoI reported when `reaction` is on (mean of 1 − X, volume-weighted).
pub const MEAN_CONVERSION: &str = "mean_conversion";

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

fn non_negative(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            key,
            format!("must be non-negative and finite, got {v}"),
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

    /// Spatial dimension when known without the mesh (`None` for a Gmsh file).
    pub fn dim(&self) -> Option<usize> {
        self.mesh.dim()
    }

    /// True when the model solves the monolithic Newton system (thermal and/or reaction on).
    pub fn is_coupled(&self) -> bool {
        self.thermal.is_some() || self.reaction.is_some()
    }

    /// Checks ranges and the cross-references that do not need the mesh. Boundary tags are
    /// checked here only for generators with fixed tags; [`FlowConfig::check_against_mesh`]
    /// checks tags, regions and points on the mesh.
    pub fn validate(&self) -> Result<(), ConfigError> {
        validate_mesh(&self.mesh)?;
        positive("fluid.viscosity", self.fluid.viscosity)?;
        non_negative("fluid.density", self.fluid.density)?;
        for (i, &g) in self.fluid.gravity.iter().enumerate() {
            finite(&format!("fluid.gravity[{i}]"), g)?;
        }
        if let Some(dim) = self.dim() {
            let n = self.fluid.gravity.len();
            if n != 0 && n != dim {
                return Err(ConfigError::new(
                    "fluid.gravity",
                    format!("needs {dim} components, got {n}"),
                ));
            }
        }
        positive("rock.permeability", self.rock.permeability)?;
        positive(
            "rock.fractured_permeability",
            self.rock.fractured_permeability,
        )?;
        let ss = self.rock.specific_storage;
        non_negative("rock.specific_storage", ss)?;
        finite("rock.source", self.rock.source)?;
        non_negative("rock.biot_coefficient", self.rock.biot_coefficient)?;
        for (name, r) in &self.regions {
            let key = |k: &str| format!("regions.{name}.{k}");
            for (k, v) in [
                ("permeability", r.permeability),
                ("fractured_permeability", r.fractured_permeability),
                ("density", r.density),
                ("heat_capacity", r.heat_capacity),
                ("conductivity", r.conductivity),
            ] {
                if let Some(v) = v {
                    positive(&key(k), v)?;
                }
            }
            if let Some(v) = r.specific_storage {
                non_negative(&key("specific_storage"), v)?;
            }
            if let Some(v) = r.source {
                finite(&key("source"), v)?;
            }
            if self.thermal.is_none()
                && (r.density.is_some() || r.heat_capacity.is_some() || r.conductivity.is_some())
            {
                return Err(ConfigError::new(
                    format!("regions.{name}"),
                    "thermal properties given but there is no [thermal] table",
                ));
            }
        }
        if let Some(th) = &self.thermal {
            positive("thermal.density", th.density)?;
            positive("thermal.heat_capacity", th.heat_capacity)?;
            positive("thermal.conductivity", th.conductivity)?;
        }
        if let Some(r) = &self.reaction {
            non_negative("reaction.prefactor", r.prefactor)?;
            non_negative("reaction.activation_energy", r.activation_energy)?;
            non_negative("reaction.pressure_exponent", r.pressure_exponent)?;
            positive("reaction.reference_pressure", r.reference_pressure)?;
            non_negative("reaction.order", r.order)?;
            finite("reaction.coefficient_a", r.coefficient_a)?;
            non_negative("reaction.exponent_m", r.exponent_m)?;
            finite("reaction.heat_of_reaction", r.heat_of_reaction)?;
            finite("reaction.gas_generation", r.gas_generation)?;
        }
        let t = &self.time;
        if let Some(h) = t.max_step {
            positive("time.max_step", h)?;
        }
        if let Some(h) = t.min_step {
            positive("time.min_step", h)?;
            if t.max_step.is_some_and(|m| h > m) {
                return Err(ConfigError::new(
                    "time.min_step",
                    format!("{h} exceeds time.max_step"),
                ));
            }
        }
        if let Some(tol) = t.newton_tolerance {
            if !(tol > 0.0 && tol < 1.0) {
                return Err(ConfigError::new(
                    "time.newton_tolerance",
                    format!("must be in (0, 1), got {tol}"),
                ));
            }
        }
        if t.max_newton_iterations == Some(0) {
            return Err(ConfigError::new(
                "time.max_newton_iterations",
                "must be at least 1",
            ));
        }
        if let Some(g) = t.step_growth {
            if !(g > 1.0 && g <= 2.0) {
                return Err(ConfigError::new(
                    "time.step_growth",
                    format!("must be in (1, 2], got {g}"),
                ));
            }
        }
        finite("initial.pressure", self.initial.pressure)?;
        if let Some(t0) = self.initial.temperature {
            positive("initial.temperature", t0)?;
        } else if self.is_coupled() {
            return Err(ConfigError::new(
                "initial.temperature",
                "needed with [thermal] or [reaction]",
            ));
        }
        if let Some(x) = self.initial.mass_fraction {
            if !(0.0..=1.0).contains(&x) {
                return Err(ConfigError::new(
                    "initial.mass_fraction",
                    format!("must be in [0, 1], got {x}"),
                ));
            }
        }

        let tags = self.mesh.tags();
        let known = |key: String, tag: &str| -> Result<(), ConfigError> {
            match tags {
                Some(tags) if !tags.contains(&tag) => Err(ConfigError::new(
                    key,
                    format!(
                        "unknown boundary tag `{tag}` for generator `{}` (known: {})",
                        self.mesh.generator(),
                        tags.join(", ")
                    ),
                )),
                _ => Ok(()),
            }
        };
        let mut seen: HashMap<(&str, BcField), usize> = HashMap::new();
        for (i, b) in self.boundary.iter().enumerate() {
            known(format!("boundary[{i}].tag"), &b.tag)?;
            if let Some(j) = seen.insert((&b.tag, b.field), i) {
                return Err(ConfigError::new(
                    format!("boundary[{i}].tag"),
                    format!(
                        "boundary `{}` already has a {:?} condition in boundary[{j}]",
                        b.tag, b.field
                    ),
                ));
            }
            b.value.validate(&format!("boundary[{i}].value"))?;
            if b.field == BcField::Temperature && self.thermal.is_none() {
                return Err(ConfigError::new(
                    format!("boundary[{i}].field"),
                    "temperature condition but there is no [thermal] table",
                ));
            }
            let h_key = format!("boundary[{i}].heat_transfer_coefficient");
            match (b.kind, b.heat_transfer_coefficient) {
                (BcKind::Robin, _) if b.field != BcField::Temperature => {
                    return Err(ConfigError::new(
                        format!("boundary[{i}].kind"),
                        "robin is for field = \"temperature\" only",
                    ))
                }
                (BcKind::Robin, Some(h)) => positive(&h_key, h)?,
                (BcKind::Robin, None) => {
                    return Err(ConfigError::new(h_key, "needed by a robin condition"))
                }
                (_, Some(_)) => {
                    return Err(ConfigError::new(h_key, "only a robin condition takes it"))
                }
                (_, None) => {}
            }
        }
        let has_dirichlet = self
            .boundary
            .iter()
            .any(|b| b.kind == BcKind::Dirichlet && b.field == BcField::Pressure);
        if !has_dirichlet
            && ss == 0.0
            && self
                .regions
                .values()
                .all(|r| r.specific_storage.is_none_or(|s| s == 0.0))
        {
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
            if [MEAN_PERMEABILITY, MAX_TEMPERATURE, MEAN_CONVERSION].contains(&name) {
                return Err(ConfigError::new(
                    format!("qoi[{i}].name"),
                    format!("`{name}` is reserved (reported automatically)"),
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
                QoiConfig::BoundaryHeatFlux { tag, .. } => {
                    known(format!("qoi[{i}].tag"), tag)?;
                    if self.thermal.is_none() {
                        return Err(ConfigError::new(
                            format!("qoi[{i}].kind"),
                            "boundary_heat_flux needs a [thermal] table",
                        ));
                    }
                }
                QoiConfig::PointPressure { point, .. } => {
                    let key = format!("qoi[{i}].point");
                    if let Some(dim) = self.dim() {
                        if point.len() != dim {
                            return Err(ConfigError::new(
                                key,
                                format!("needs {dim} coordinates, got {}", point.len()),
                            ));
                        }
                    }
                    if point.iter().any(|x| !x.is_finite()) {
                        return Err(ConfigError::new(key, "coordinates must be finite"));
                    }
                }
            }
        }
        Ok(())
    }

    /// Checks the config against the built mesh: every boundary tag (of conditions and
    /// QoIs) and every region name exists, and points and gravity have `mesh.dim`
    /// components. The error names the key and lists what the mesh has.
    pub fn check_against_mesh(&self, mesh: &mesh::Mesh) -> Result<(), ConfigError> {
        let names = mesh.boundary_names();
        let tag = |key: String, t: &str| -> Result<(), ConfigError> {
            if names.contains(&t) {
                Ok(())
            } else {
                Err(ConfigError::new(
                    key,
                    format!(
                        "the mesh has no boundary `{t}` (boundaries: {})",
                        names.join(", ")
                    ),
                ))
            }
        };
        for (i, b) in self.boundary.iter().enumerate() {
            tag(format!("boundary[{i}].tag"), &b.tag)?;
        }
        for (i, q) in self.qoi.iter().enumerate() {
            match q {
                QoiConfig::BoundaryFlux { tag: t, .. }
                | QoiConfig::BoundaryMeanPressure { tag: t, .. }
                | QoiConfig::BoundaryHeatFlux { tag: t, .. } => tag(format!("qoi[{i}].tag"), t)?,
                QoiConfig::PointPressure { point, .. } => {
                    if point.len() != mesh.dim {
                        return Err(ConfigError::new(
                            format!("qoi[{i}].point"),
                            format!("needs {} coordinates, got {}", mesh.dim, point.len()),
                        ));
                    }
                }
            }
        }
        let regions = &mesh.region_names;
        for name in self.regions.keys() {
            if !regions.iter().any(|r| r == name) {
                return Err(ConfigError::new(
                    format!("regions.{name}"),
                    format!(
                        "the mesh has no region `{name}` (regions: {})",
                        if regions.is_empty() {
                            "none".to_string()
                        } else {
                            regions.join(", ")
                        }
                    ),
                ));
            }
        }
        let n = self.fluid.gravity.len();
        if n != 0 && n != mesh.dim {
            return Err(ConfigError::new(
                "fluid.gravity",
                format!("needs {} components, got {n}", mesh.dim),
            ));
        }
        if !DIMENSIONS.contains(&mesh.dim) {
            return Err(ConfigError::new(
                "mesh",
                format!("dimension {} is not supported", mesh.dim),
            ));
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
                if let MeshConfig::Rectangle { x, .. } = &mut c.mesh {
                    *x = [1.0, 0.0];
                }
            })
            .key,
            "mesh.x"
        );
        assert_eq!(
            with(|c| {
                if let MeshConfig::Rectangle { ny, .. } = &mut c.mesh {
                    *ny = 0;
                }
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
