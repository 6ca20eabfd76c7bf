//! The `[solid]` configuration table: plain serde types with SI units, and their validation.
//!
//! The orchestrator embeds this as the `[solid]` table of its deck and sends it back to the
//! server as a TOML string, so every type round-trips through `toml::to_string` /
//! `toml::from_str`. Unknown keys are rejected (`deny_unknown_fields`) everywhere.
//! [`SolidConfig::validate`] reports the first offending key, dotted relative to the solid
//! table (`material.bulk_modulus`, `boundary[0].region`); the orchestrator prefixes `solid.`.

use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::fmt;

/// More particles than this is refused by [`SolidConfig::validate`] (memory would run out first).
pub const MAX_PARTICLES: f64 = 5.0e7;

/// Allowed mismatch, in cells, between a domain length and a whole number of lattice cells.
pub const CELL_COUNT_TOLERANCE: f64 = 1.0e-6;

/// Whole `[solid]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidConfig {
    /// Particle lattice (`[solid.lattice]`); exactly one of `lattice` and `mesh`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lattice: Option<LatticeConfig>,
    /// Particles at the cell centroids of a mesh (`[solid.mesh]`); exactly one of
    /// `lattice` and `mesh`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<mesh::MeshSpec>,
    /// Material of block 0 (`[solid.material]`): every particle no `[[solid.block]]` claims.
    pub material: MaterialConfig,
    /// Further material blocks (`[[solid.block]]`), block id = 1 + index; later entries win
    /// where selections overlap.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub block: Vec<BlockConfig>,
    /// Peridynamic model choices (`[solid.model]`).
    pub model: ModelConfig,
    /// Time integration (`[solid.integrator]`, optional).
    #[serde(default)]
    pub integrator: IntegratorConfig,
    /// Initial displacement field (`[solid.initial]`, optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialConfig>,
    /// Pre-notches (`[[solid.notch]]`, 2D only): bonds crossing them are broken at setup.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notch: Vec<NotchConfig>,
    /// Boundary conditions (`[[solid.boundary]]`, any number), applied in order: where two
    /// sets overlap, the later entry wins for each component it prescribes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub boundary: Vec<BoundaryConfig>,
    /// Extra quantities of interest (`[[solid.qoi]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub qoi: Vec<QoiConfig>,
}

/// Regular lattice: particles at the centres of cells of size `spacing` filling the box
/// (square in 2D, simple cubic in 3D when `z` is given).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatticeConfig {
    /// Domain extent along x, `[min, max]`, m.
    pub x: [f64; 2],
    /// Domain extent along y, `[min, max]`, m.
    pub y: [f64; 2],
    /// Domain extent along z, `[min, max]`, m: given → 3D lattice.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<[f64; 2]>,
    /// Cell size, m. Each extent must be a whole number of cells (to 1e-6 of a cell).
    pub spacing: f64,
    /// Boxes whose particles are deleted before the bonds are built (`[[solid.lattice.remove]]`,
    /// e.g. the one-site-thick notch row of the LAMMPS plate). Inclusive, by position.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub remove: Vec<RegionConfig>,
}

/// Generators `[solid.mesh]` accepts (particles at cell centroids, volume = cell volume,
/// block = region); the others of [`mesh::MeshSpec`] are refused by
/// [`SolidConfig::validate`] under `mesh.generator`.
pub const MESH_GENERATORS: &[&str] = &[
    "rectangle",
    "layered_rectangle",
    "box",
    "layered_box",
    "gmsh",
];

/// A material block: its particles and its material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockConfig {
    /// Unique block name (boundary sets may select it with `block = "name"`).
    pub name: String,
    /// Selects the particles inside this box (lattice or mesh).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<RegionConfig>,
    /// Selects the particles of the cells of this mesh region (mesh only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh_region: Option<String>,
    /// The block's material.
    pub material: MaterialConfig,
}

/// Linear elastic, brittle, poroelastic (optionally thermoelastic) material.
///
/// Fracture: exactly one of `critical_stretch`, `fracture_energy` and
/// `random_critical_stretch`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    /// Mass density, kg/m^3.
    pub density: f64,
    /// Bulk modulus K, Pa (3D value; the 2D models derive κ' from K and μ).
    pub bulk_modulus: f64,
    /// Shear modulus μ, Pa.
    pub shear_modulus: f64,
    /// Biot coefficient α, dimensionless, in [0, 1]. Default 0.
    #[serde(default)]
    pub biot_coefficient: f64,
    /// Critical bond stretch s_c, dimensionless, > 0 (`inf` disables fracture).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critical_stretch: Option<f64>,
    /// Fracture energy G0, J/m^2: s_c from `fracture::critical_stretch_from_energy`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fracture_energy: Option<f64>,
    /// Critical stretch from a bounded Karhunen–Loève Gaussian random field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random_critical_stretch: Option<RandomStretchConfig>,
    /// Linear thermal expansion coefficient α_T, 1/K (used with
    /// `SolidModel::set_temperature_change`). Default 0.
    #[serde(default)]
    pub thermal_expansion: f64,
}

/// Per-particle critical stretch s_c(x) = bounded(g(x), min, max), g a KL-truncated
/// standard Gaussian random field; a bond takes the smaller of its two end values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomStretchConfig {
    /// `"exponential"` or `"squared_exponential"`.
    pub covariance: Covariance,
    /// Correlation length, m.
    pub correlation_length: f64,
    /// Lower bound of s_c (the report's 0.02).
    pub min: f64,
    /// Upper bound of s_c (the report's 0.08).
    pub max: f64,
    /// Seed of the KL coefficients.
    pub seed: u64,
    /// Fraction of the variance the truncated expansion keeps, in (0, 1]. Default 0.95.
    #[serde(default = "default_captured")]
    pub captured_variance: f64,
    /// Coarse grid for the eigenproblem, points per axis (`[nx, ny]` or `[nx, ny, nz]`).
    pub coarse: Vec<usize>,
}

fn default_captured() -> f64 {
    0.95
}

/// Covariance kernel of the random field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Covariance {
    /// exp(−r/ℓ).
    Exponential,
    /// exp(−r²/ℓ²).
    SquaredExponential,
}

/// Peridynamic model choices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// 2D idealisation: `"strain"` or `"stress"` (required in 2D, not allowed in 3D).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plane: Option<Plane>,
    /// Horizon δ, m, at least one spacing (about 3 spacings is usual).
    pub horizon: f64,
    /// Influence function ω(|ξ|): `"one"`, `"inverse_distance"` or `"gaussian"`.
    pub influence: Influence,
    /// Partial-volume correction at the horizon edge: `"none"` (default) or `"lammps"`.
    #[serde(default)]
    pub partial_volume: PartialVolume,
    /// Bonds between particles of different blocks: `"weaker"` (default; the bond's
    /// critical stretch is the smaller end value), `"stronger"` (the larger end value) or
    /// `"none"` (no bonds across blocks: the blocks only touch). Within a block the smaller
    /// end value is always used. The force of a cross-block bond is the LPS t_ij + t_ji
    /// with each end's own material.
    #[serde(default)]
    pub interface: Interface,
}

/// 2D idealisation of the 3D material.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Plane {
    /// Plane strain (ε_zz = 0): κ' = K + μ/3.
    Strain,
    /// Plane stress (σ_zz = 0): κ' = 9Kμ/(3K + 4μ).
    Stress,
}

/// Influence function ω(|ξ|).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Influence {
    /// ω = 1.
    One,
    /// ω = 1/|ξ| (LAMMPS peri/lps), 1/m.
    InverseDistance,
    /// ω = exp(−|ξ|²/δ²).
    Gaussian,
}

impl Influence {
    /// ω for a bond of reference length `r0` (m) and horizon `horizon` (m).
    pub fn eval(self, r0: f64, horizon: f64) -> f64 {
        match self {
            Influence::One => 1.0,
            Influence::InverseDistance => 1.0 / r0,
            Influence::Gaussian => (-(r0 * r0) / (horizon * horizon)).exp(),
        }
    }
}

/// Partial-volume correction of the neighbour volume.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum PartialVolume {
    /// Full volume V_j for every neighbour.
    #[default]
    None,
    /// LAMMPS `vfrac_scale` β: 1 if r0 < δ − a/2, (δ + a/2 − r0)/a otherwise (a = lattice
    /// spacing, or the mean cell size V^(1/d) of a mesh). Applied in m, θ and the force,
    /// not in the damage.
    Lammps,
}

/// Bonds between blocks (see [`ModelConfig::interface`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Interface {
    /// Cross-block bond s_c = min of the end values.
    #[default]
    Weaker,
    /// Cross-block bond s_c = max of the end values.
    Stronger,
    /// No bonds across blocks.
    None,
}

/// Integrator kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum IntegratorKind {
    /// Explicit velocity Verlet (dynamics).
    #[default]
    Verlet,
    /// Adaptive dynamic relaxation: each window is one quasi-static load step.
    Adr,
}

/// Time integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorConfig {
    /// `"verlet"` (default) or `"adr"`.
    #[serde(default)]
    pub kind: IntegratorKind,
    /// Verlet: fraction of the estimated stable step used when `time_step` is not given,
    /// in (0, 1]. Default 0.5.
    #[serde(default = "default_safety")]
    pub safety_factor: f64,
    /// Verlet: mass-proportional damping c, 1/s (a = f/ρ − c v), ≥ 0. Default 0.
    #[serde(default)]
    pub damping: f64,
    /// Verlet: fixed sub-step, s; must not exceed the stable step estimate (without the
    /// safety factor). Windows are then cut into ceil(window/time_step) equal sub-steps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_step: Option<f64>,
    /// ADR: iteration limit per load step. Default 100000.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_iterations: Option<u32>,
    /// ADR: convergence when the residual (|f| over free dofs relative to the force scale)
    /// drops below this. Default 1e-6.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
}

fn default_safety() -> f64 {
    0.5
}

impl Default for IntegratorConfig {
    fn default() -> Self {
        IntegratorConfig {
            kind: IntegratorKind::Verlet,
            safety_factor: default_safety(),
            damping: 0.0,
            time_step: None,
            max_iterations: None,
            tolerance: None,
        }
    }
}

/// Initial displacement u = H (X − c) on every particle (grips included), applied at
/// construction after the bonds are built (the LAMMPS pre-strain).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// H, `dim` rows of `dim` values (`H[r][c]` = ∂u_r/∂X_c).
    pub displacement_gradient: Vec<Vec<f64>>,
    /// c, m (`dim` values). Default origin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<Vec<f64>>,
}

/// A straight pre-notch (2D): every bond whose reference segment meets the closed segment
/// `from`–`to` is broken at setup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NotchConfig {
    /// Start point, m.
    pub from: [f64; 2],
    /// End point, m.
    pub to: [f64; 2],
}

/// A boundary condition on a particle set: the particles inside a box (`region`) or of a
/// block (`block`), exactly one of the two.
///
/// Kinds: `fixed` (u = 0, v = 0), `roller` (u_c = 0 for `component`), `hold` (every
/// component keeps the displacement it has at the first `advance`, v = 0: the LAMMPS
/// grips), `displacement` (u_c = value + rate·t, or u_c(t) from `table` [[t, u], ...]),
/// `velocity` (v_c = rate or v_c(t) from `table` [[t, v], ...], u_c = u_c(0) + ∫v),
/// `body_force` (`vector` N/m^3 added to the force density), `initial_velocity` (`vector`
/// m/s set at construction). Tables are piecewise linear in t, constant beyond their ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryConfig {
    /// Unique name (used in logs and errors).
    pub name: String,
    /// Inclusive box selecting the particles (by reference position).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<RegionConfig>,
    /// Block name selecting the particles (`"default"` = block 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub block: Option<String>,
    /// Condition kind.
    pub kind: BoundaryKind,
    /// Component for `roller`, `displacement`, `velocity`: `"x"`, `"y"` or `"z"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub component: Option<Component>,
    /// `displacement`: u_c(0), m. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// `displacement`: du_c/dt, m/s; `velocity`: v_c, m/s. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    /// `displacement` / `velocity`: time table `[[t, value], ...]`, t increasing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<Vec<[f64; 2]>>,
    /// `body_force` (N/m^3) / `initial_velocity` (m/s): `dim` values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vector: Option<Vec<f64>>,
}

/// Inclusive axis-aligned box, m (`z` ignored in 2D; absent = unbounded in 3D).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionConfig {
    /// `[min, max]` along x, m.
    pub x: [f64; 2],
    /// `[min, max]` along y, m.
    pub y: [f64; 2],
    /// `[min, max]` along z, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<[f64; 2]>,
}

impl RegionConfig {
    /// True when `p` (`dim` values) lies in the box widened by `tol`.
    pub fn contains(&self, p: &[f64], tol: f64) -> bool {
        let inside = |r: [f64; 2], v: f64| v >= r[0] - tol && v <= r[1] + tol;
        inside(self.x, p[0])
            && inside(self.y, p[1])
            && (p.len() < 3 || self.z.is_none_or(|z| inside(z, p[2])))
    }
}

/// Boundary condition kind (see [`BoundaryConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum BoundaryKind {
    /// u = 0 and v = 0 in every component.
    Fixed,
    /// u_c = 0, v_c = 0 for one component.
    Roller,
    /// Every component held at its displacement at the first `advance`, v = 0.
    Hold,
    /// One component prescribed: value + rate·t or a table.
    Displacement,
    /// One component's velocity prescribed: rate or a table.
    Velocity,
    /// Body force density `vector`, N/m^3.
    BodyForce,
    /// Initial velocity `vector`, m/s.
    InitialVelocity,
}

/// Displacement component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Component {
    /// x component (index 0).
    X,
    /// y component (index 1).
    Y,
    /// z component (index 2, 3D only).
    Z,
}

impl Component {
    /// Index of the component in a particle's `dim` values.
    pub fn index(self) -> usize {
        match self {
            Component::X => 0,
            Component::Y => 1,
            Component::Z => 2,
        }
    }
}

/// An extra quantity of interest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QoiConfig {
    /// `"crack_length"` (needs `from`) or `"fragments"`.
    pub kind: QoiKind,
    /// Name of the reported value (default `crack_length` / `fragment_count` and
    /// `largest_fragment_mass`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// crack_length: start point, m (`dim` values).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<Vec<f64>>,
    /// crack_length: damage above which a particle counts as cracked. Default 0.5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
}

/// Kind of an extra quantity of interest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum QoiKind {
    /// Crack length from a point: extent of the damaged particles connected to it, m.
    CrackLength,
    /// Fragments (connected components over intact bonds): count and largest mass.
    Fragments,
}

/// A configuration value out of range: `key` is dotted relative to the solid table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// Dotted key relative to `[solid]`, e.g. `material.bulk_modulus`, `boundary[0].region`.
    pub key: String,
    /// What is wrong, for a person.
    pub reason: String,
}

impl ConfigError {
    /// Builds an error for `key`.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        ConfigError {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}`: {}", self.key, self.reason)
    }
}

impl std::error::Error for ConfigError {}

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

fn interval(key: &str, v: [f64; 2], allow_empty: bool) -> Result<(), ConfigError> {
    if !(v[0].is_finite() && v[1].is_finite()) {
        return Err(ConfigError::new(
            key,
            format!("bounds must be finite, got {v:?}"),
        ));
    }
    if v[1] < v[0] || (!allow_empty && v[1] == v[0]) {
        return Err(ConfigError::new(
            key,
            format!("needs min < max, got [{}, {}]", v[0], v[1]),
        ));
    }
    Ok(())
}

/// Number of cells of size `h` along `[a, b]` (validated to be a whole number).
pub(crate) fn cell_count(range: [f64; 2], h: f64) -> f64 {
    ((range[1] - range[0]) / h).round()
}

fn finite(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(key, format!("must be finite, got {v}")))
    }
}

fn region(key: &str, r: &RegionConfig, dim: usize) -> Result<(), ConfigError> {
    interval(key, r.x, true)?;
    interval(key, r.y, true)?;
    if let Some(z) = r.z {
        if dim < 3 {
            return Err(ConfigError::new(key, "`z` is only allowed in 3D"));
        }
        interval(key, z, true)?;
    }
    Ok(())
}

impl MaterialConfig {
    fn validate(&self, key: &str, dim: usize) -> Result<(), ConfigError> {
        let k = |s: &str| format!("{key}.{s}");
        positive(&k("density"), self.density)?;
        positive(&k("bulk_modulus"), self.bulk_modulus)?;
        positive(&k("shear_modulus"), self.shear_modulus)?;
        if !(self.biot_coefficient.is_finite() && (0.0..=1.0).contains(&self.biot_coefficient)) {
            return Err(ConfigError::new(
                k("biot_coefficient"),
                format!("must be in [0, 1], got {}", self.biot_coefficient),
            ));
        }
        finite(&k("thermal_expansion"), self.thermal_expansion)?;
        let given = [
            self.critical_stretch.is_some(),
            self.fracture_energy.is_some(),
            self.random_critical_stretch.is_some(),
        ]
        .iter()
        .filter(|b| **b)
        .count();
        if given != 1 {
            return Err(ConfigError::new(
                k("critical_stretch"),
                "exactly one of `critical_stretch`, `fracture_energy`, `random_critical_stretch` is required",
            ));
        }
        if let Some(s) = self.critical_stretch {
            if s.is_nan() || s <= 0.0 {
                return Err(ConfigError::new(
                    k("critical_stretch"),
                    format!("must be positive (inf disables fracture), got {s}"),
                ));
            }
        }
        if let Some(g) = self.fracture_energy {
            positive(&k("fracture_energy"), g)?;
        }
        if let Some(r) = &self.random_critical_stretch {
            let rk = |s: &str| format!("{key}.random_critical_stretch.{s}");
            positive(&rk("correlation_length"), r.correlation_length)?;
            positive(&rk("min"), r.min)?;
            positive(&rk("max"), r.max)?;
            if r.max < r.min {
                return Err(ConfigError::new(rk("max"), "must be >= min"));
            }
            if !(r.captured_variance > 0.0 && r.captured_variance <= 1.0) {
                return Err(ConfigError::new(
                    rk("captured_variance"),
                    format!("must be in (0, 1], got {}", r.captured_variance),
                ));
            }
            if r.coarse.len() != dim || r.coarse.iter().any(|&n| n < 2) {
                return Err(ConfigError::new(
                    rk("coarse"),
                    format!("needs {dim} point counts, each >= 2"),
                ));
            }
        }
        Ok(())
    }
}

impl SolidConfig {
    /// Parses a `[solid]` table given as a TOML string (the table's contents, without the
    /// `solid.` prefix). Does not validate.
    pub fn from_toml_str(s: &str) -> Result<SolidConfig, toml::de::Error> {
        toml::from_str(s)
    }

    /// Serialises to a TOML string that [`SolidConfig::from_toml_str`] reads back unchanged.
    pub fn to_toml_string(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }

    /// Spatial dimension: 3 for a lattice with `z` or a 3D mesh, else 2. A gmsh mesh is
    /// read to find out (3 if it cannot be read; [`SolidModel::new`](crate::SolidModel::new)
    /// then reports the error).
    pub fn dim(&self) -> usize {
        if let Some(l) = &self.lattice {
            return if l.z.is_some() { 3 } else { 2 };
        }
        match &self.mesh {
            Some(m) => m
                .dim()
                .unwrap_or_else(|| m.build().map(|m| m.dim).unwrap_or(3)),
            None => 2,
        }
    }

    /// Lattice spacing, or `None` for a mesh.
    pub fn spacing(&self) -> Option<f64> {
        self.lattice.as_ref().map(|l| l.spacing)
    }

    /// Checks ranges and consistency; returns the first offending key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let dim = match (&self.lattice, &self.mesh) {
            (Some(_), Some(_)) => {
                return Err(ConfigError::new(
                    "mesh",
                    "give either `lattice` or `mesh`, not both",
                ))
            }
            (None, None) => {
                return Err(ConfigError::new(
                    "lattice",
                    "`lattice` or `mesh` is required",
                ))
            }
            (Some(l), None) => {
                interval("lattice.x", l.x, false)?;
                interval("lattice.y", l.y, false)?;
                if let Some(z) = l.z {
                    interval("lattice.z", z, false)?;
                }
                positive("lattice.spacing", l.spacing)?;
                let mut count = 1.0;
                let mut axes = vec![("lattice.x", l.x), ("lattice.y", l.y)];
                if let Some(z) = l.z {
                    axes.push(("lattice.z", z));
                }
                for (key, range) in axes {
                    let cells = (range[1] - range[0]) / l.spacing;
                    let n = cells.round();
                    if n < 1.0 {
                        return Err(ConfigError::new(
                            key,
                            format!(
                                "extent {} is shorter than one spacing {}",
                                range[1] - range[0],
                                l.spacing
                            ),
                        ));
                    }
                    if (cells - n).abs() > CELL_COUNT_TOLERANCE {
                        return Err(ConfigError::new(
                            key,
                            format!(
                                "extent {} is not a whole number of cells of spacing {} ({cells} cells)",
                                range[1] - range[0],
                                l.spacing
                            ),
                        ));
                    }
                    count *= n;
                }
                if count > MAX_PARTICLES {
                    return Err(ConfigError::new(
                        "lattice.spacing",
                        format!("gives {count:e} particles, more than the limit {MAX_PARTICLES:e}"),
                    ));
                }
                let dim = if l.z.is_some() { 3 } else { 2 };
                for (i, r) in l.remove.iter().enumerate() {
                    region(&format!("lattice.remove[{i}]"), r, dim)?;
                }
                if self.model.horizon.is_finite() && self.model.horizon < l.spacing {
                    return Err(ConfigError::new(
                        "model.horizon",
                        format!(
                            "must be at least one lattice spacing ({}), got {}",
                            l.spacing, self.model.horizon
                        ),
                    ));
                }
                dim
            }
            (None, Some(m)) => {
                if !MESH_GENERATORS.contains(&m.generator()) {
                    return Err(ConfigError::new(
                        "mesh.generator",
                        format!(
                            "`{}` is not supported by the solid (use one of: {})",
                            m.generator(),
                            MESH_GENERATORS.join(", ")
                        ),
                    ));
                }
                m.validate()
                    .map_err(|e| e.within("mesh"))?;
                m.dim().unwrap_or(0)
            }
        };

        self.material.validate("material", dim.max(2))?;
        let mut names: HashSet<&str> = HashSet::new();
        names.insert("default");
        for (i, b) in self.block.iter().enumerate() {
            let key = |k: &str| format!("block[{i}].{k}");
            if b.name.trim().is_empty() || !names.insert(b.name.as_str()) {
                return Err(ConfigError::new(
                    key("name"),
                    format!(
                        "must be non-empty and unique (and not `default`), got `{}`",
                        b.name
                    ),
                ));
            }
            match (&b.region, &b.mesh_region) {
                (Some(r), None) => region(&key("region"), r, dim.max(2))?,
                (None, Some(_)) if self.mesh.is_some() => {}
                (None, Some(_)) => {
                    return Err(ConfigError::new(key("mesh_region"), "only with `mesh`"))
                }
                _ => {
                    return Err(ConfigError::new(
                        key("region"),
                        "exactly one of `region` and `mesh_region` is required",
                    ))
                }
            }
            b.material.validate(&key("material"), dim.max(2))?;
        }

        positive("model.horizon", self.model.horizon)?;
        match (dim, self.model.plane) {
            (2, None) => {
                return Err(ConfigError::new(
                    "model.plane",
                    "required in 2D (\"strain\" or \"stress\")",
                ))
            }
            (3, Some(_)) => return Err(ConfigError::new("model.plane", "only allowed in 2D")),
            _ => {}
        }

        let it = &self.integrator;
        if !(it.safety_factor.is_finite() && it.safety_factor > 0.0 && it.safety_factor <= 1.0) {
            return Err(ConfigError::new(
                "integrator.safety_factor",
                format!("must be in (0, 1], got {}", it.safety_factor),
            ));
        }
        if !(it.damping.is_finite() && it.damping >= 0.0) {
            return Err(ConfigError::new(
                "integrator.damping",
                format!("must be finite and >= 0 (1/s), got {}", it.damping),
            ));
        }
        if let Some(dt) = it.time_step {
            positive("integrator.time_step", dt)?;
        }
        if let Some(t) = it.tolerance {
            positive("integrator.tolerance", t)?;
        }
        if it.max_iterations == Some(0) {
            return Err(ConfigError::new(
                "integrator.max_iterations",
                "must be >= 1",
            ));
        }

        if let Some(ini) = &self.initial {
            let d = dim.max(2);
            if ini.displacement_gradient.len() != d
                || ini.displacement_gradient.iter().any(|r| r.len() != d)
                || ini
                    .displacement_gradient
                    .iter()
                    .flatten()
                    .any(|v| !v.is_finite())
            {
                return Err(ConfigError::new(
                    "initial.displacement_gradient",
                    format!("needs {d} rows of {d} finite values"),
                ));
            }
            if let Some(c) = &ini.center {
                if c.len() != d || c.iter().any(|v| !v.is_finite()) {
                    return Err(ConfigError::new(
                        "initial.center",
                        format!("needs {d} finite values"),
                    ));
                }
            }
        }

        for (i, n) in self.notch.iter().enumerate() {
            let key = format!("notch[{i}]");
            if dim == 3 {
                return Err(ConfigError::new(
                    key,
                    "notches are 2D only (remove particles in 3D)",
                ));
            }
            if !n.from.iter().chain(n.to.iter()).all(|c| c.is_finite()) {
                return Err(ConfigError::new(key, "end points must be finite"));
            }
            if n.from == n.to {
                return Err(ConfigError::new(key, "has zero length (`from` == `to`)"));
            }
        }

        let mut bnames = HashSet::new();
        for (i, b) in self.boundary.iter().enumerate() {
            let key = |k: &str| format!("boundary[{i}].{k}");
            if b.name.trim().is_empty() {
                return Err(ConfigError::new(key("name"), "must not be empty"));
            }
            if !bnames.insert(b.name.as_str()) {
                return Err(ConfigError::new(
                    key("name"),
                    format!("`{}` is used by an earlier boundary", b.name),
                ));
            }
            match (&b.region, &b.block) {
                (Some(r), None) => region(&key("region"), r, dim.max(2))?,
                (None, Some(name)) => {
                    if !names.contains(name.as_str()) {
                        return Err(ConfigError::new(
                            key("block"),
                            format!("no block named `{name}`"),
                        ));
                    }
                }
                _ => {
                    return Err(ConfigError::new(
                        key("region"),
                        "exactly one of `region` and `block` is required",
                    ))
                }
            }
            let needs_component = matches!(
                b.kind,
                BoundaryKind::Roller | BoundaryKind::Displacement | BoundaryKind::Velocity
            );
            let allowed: &[&str] = match b.kind {
                BoundaryKind::Fixed | BoundaryKind::Hold => &[],
                BoundaryKind::Roller => &["component"],
                BoundaryKind::Displacement => &["component", "value", "rate", "table"],
                BoundaryKind::Velocity => &["component", "rate", "table"],
                BoundaryKind::BodyForce | BoundaryKind::InitialVelocity => &["vector"],
            };
            for (k, present) in [
                ("component", b.component.is_some()),
                ("value", b.value.is_some()),
                ("rate", b.rate.is_some()),
                ("table", b.table.is_some()),
                ("vector", b.vector.is_some()),
            ] {
                if present && !allowed.contains(&k) {
                    return Err(ConfigError::new(
                        key(k),
                        format!("not allowed with kind = \"{:?}\"", b.kind).to_lowercase(),
                    ));
                }
            }
            if needs_component {
                match b.component {
                    None => {
                        return Err(ConfigError::new(
                            key("component"),
                            "required with this kind (\"x\", \"y\" or \"z\")",
                        ))
                    }
                    Some(c) if c.index() >= dim.max(2) => {
                        return Err(ConfigError::new(key("component"), "`z` is 3D only"))
                    }
                    _ => {}
                }
            }
            for (k, v) in [("value", b.value), ("rate", b.rate)] {
                if let Some(v) = v {
                    if !v.is_finite() {
                        return Err(ConfigError::new(key(k), format!("must be finite, got {v}")));
                    }
                }
            }
            if let Some(t) = &b.table {
                if b.rate.is_some() || b.value.is_some() {
                    return Err(ConfigError::new(
                        key("table"),
                        "give either `table` or `value`/`rate`",
                    ));
                }
                if t.is_empty()
                    || t.iter().flatten().any(|v| !v.is_finite())
                    || t.windows(2).any(|w| w[1][0] <= w[0][0])
                {
                    return Err(ConfigError::new(
                        key("table"),
                        "needs at least one finite [t, value] row with increasing t",
                    ));
                }
            }
            if matches!(
                b.kind,
                BoundaryKind::BodyForce | BoundaryKind::InitialVelocity
            ) {
                match &b.vector {
                    Some(v) if v.len() == dim.max(2) && v.iter().all(|x| x.is_finite()) => {}
                    _ => {
                        return Err(ConfigError::new(
                            key("vector"),
                            format!("needs {} finite values", dim.max(2)),
                        ))
                    }
                }
            }
        }

        for (i, q) in self.qoi.iter().enumerate() {
            let key = |k: &str| format!("qoi[{i}].{k}");
            match q.kind {
                QoiKind::CrackLength => match &q.from {
                    Some(p) if p.len() == dim.max(2) && p.iter().all(|x| x.is_finite()) => {}
                    _ => {
                        return Err(ConfigError::new(
                            key("from"),
                            format!(
                                "crack_length needs `from` with {} finite values",
                                dim.max(2)
                            ),
                        ))
                    }
                },
                QoiKind::Fragments => {
                    if q.from.is_some() || q.threshold.is_some() {
                        return Err(ConfigError::new(key("from"), "not used by `fragments`"));
                    }
                }
            }
            if let Some(t) = q.threshold {
                if !(0.0..=1.0).contains(&t) {
                    return Err(ConfigError::new(key("threshold"), "must be in [0, 1]"));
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
[lattice]
x = [0.0, 0.1]
y = [0.0, 0.05]
spacing = 1.0e-3
[material]
density = 2500.0
bulk_modulus = 1.0e10
shear_modulus = 6.0e9
biot_coefficient = 0.8
critical_stretch = 1.0e-3
[model]
plane = "strain"
horizon = 3.015e-3
influence = "one"
[integrator]
safety_factor = 0.5
damping = 0.0
[[notch]]
from = [0.05, 0.0]
to = [0.05, 0.005]
[[boundary]]
name = "left_grip"
region = { x = [0.0, 0.003], y = [0.0, 0.05] }
kind = "fixed"
[[boundary]]
name = "right_pull"
region = { x = [0.097, 0.1], y = [0.0, 0.05] }
kind = "displacement"
component = "x"
rate = 1.0e-3
"#;

    pub(crate) fn example() -> SolidConfig {
        SolidConfig::from_toml_str(EXAMPLE).expect("example parses")
    }

    #[test]
    fn example_parses_validates_and_round_trips() {
        let cfg = example();
        cfg.validate().expect("example is valid");
        assert_eq!(cfg.boundary.len(), 2);
        assert_eq!(cfg.boundary[1].component, Some(Component::X));
        assert_eq!(cfg.boundary[1].value, None);
        let s = cfg.to_toml_string().expect("serialises");
        let back = SolidConfig::from_toml_str(&s).expect("reparses");
        assert_eq!(back, cfg);
    }

    #[test]
    fn round_trip_inside_a_bigger_deck() {
        // The orchestrator embeds the table as [solid] and sends the sub-table back.
        #[derive(Serialize, Deserialize)]
        struct Deck {
            solid: SolidConfig,
        }
        let deck = Deck { solid: example() };
        let s = toml::to_string(&deck).expect("serialises");
        let back: Deck = toml::from_str(&s).expect("reparses");
        assert_eq!(back.solid, deck.solid);
        let inner = back.solid.to_toml_string().expect("serialises");
        assert_eq!(
            SolidConfig::from_toml_str(&inner).expect("reparses"),
            deck.solid
        );
    }

    #[test]
    fn mesh_is_checked_naming_mesh_keys() {
        let with = |m: mesh::MeshSpec| {
            let mut cfg = example();
            cfg.lattice = None;
            cfg.mesh = Some(m);
            cfg.validate()
        };
        let rect = |nx| mesh::MeshSpec::Rectangle {
            cell: mesh::CellKind::Quad4,
            x: [0.0, 0.1],
            y: [0.0, 0.05],
            nx,
            ny: 50,
        };
        with(rect(100)).expect("a rectangle mesh is valid");
        assert_eq!(with(rect(0)).unwrap_err().key, "mesh.nx");
        let e = with(mesh::MeshSpec::QuarterAnnulus {
            cell: mesh::CellKind::Quad4,
            r_inner: 0.01,
            r_outer: 0.1,
            n_radial: 4,
            n_angular: 4,
        })
        .unwrap_err();
        assert_eq!(e.key, "mesh.generator");
        assert!(
            e.reason.contains("`quarter_annulus` is not supported"),
            "{e}"
        );
        let s = EXAMPLE.replace(
            "[lattice]\nx = [0.0, 0.1]\ny = [0.0, 0.05]\nspacing = 1.0e-3\n",
            "[mesh]\ngenerator = \"cylinder\"\nradius = 0.1\nheight = 0.1\nn_radial = 2\nn_axial = 2\n",
        );
        let cfg = SolidConfig::from_toml_str(&s).expect("a cylinder parses");
        assert_eq!(cfg.validate().unwrap_err().key, "mesh.generator");
    }

    #[test]
    fn defaults_apply() {
        let s = EXAMPLE.replace("[integrator]\nsafety_factor = 0.5\ndamping = 0.0\n", "");
        let cfg = SolidConfig::from_toml_str(&s).expect("parses");
        assert_eq!(cfg.integrator, IntegratorConfig::default());
        assert_eq!(cfg.integrator.safety_factor, 0.5);
    }

    #[test]
    fn unknown_key_is_rejected_by_name() {
        let s = EXAMPLE.replace("spacing = 1.0e-3", "spacing = 1.0e-3\nspaceing = 2.0");
        let err = SolidConfig::from_toml_str(&s).expect_err("unknown key");
        assert!(err.to_string().contains("spaceing"), "{err}");
        let s = EXAMPLE.replace("kind = \"fixed\"", "kind = \"fixed\"\nspeed = 1.0");
        let err = SolidConfig::from_toml_str(&s).expect_err("unknown key");
        assert!(err.to_string().contains("speed"), "{err}");
        let s = EXAMPLE.replace("plane = \"strain\"", "plane = \"axisymmetric\"");
        let err = SolidConfig::from_toml_str(&s).expect_err("unknown variant");
        assert!(err.to_string().contains("axisymmetric"), "{err}");
    }

    #[test]
    fn validate_names_the_key() {
        let mut cfg = example();
        cfg.material.bulk_modulus = -1.0e10;
        let err = cfg.validate().expect_err("negative K");
        assert_eq!(err.key, "material.bulk_modulus");
        assert!(
            err.to_string().starts_with("`material.bulk_modulus`: "),
            "{err}"
        );

        type Mutation = (Box<dyn Fn(&mut SolidConfig)>, &'static str);
        let cases: Vec<Mutation> = vec![
            (Box::new(|c| c.material.density = 0.0), "material.density"),
            (
                Box::new(|c| c.material.shear_modulus = f64::NAN),
                "material.shear_modulus",
            ),
            (
                Box::new(|c| c.material.biot_coefficient = 1.5),
                "material.biot_coefficient",
            ),
            (
                Box::new(|c| c.material.critical_stretch = Some(0.0)),
                "material.critical_stretch",
            ),
            (Box::new(|c| c.model.horizon = 0.5e-3), "model.horizon"),
            (
                Box::new(|c| c.lattice.as_mut().unwrap().spacing = -1.0),
                "lattice.spacing",
            ),
            (
                Box::new(|c| c.lattice.as_mut().unwrap().spacing = 3.0e-3),
                "lattice.x",
            ),
            (
                Box::new(|c| c.lattice.as_mut().unwrap().y = [0.05, 0.0]),
                "lattice.y",
            ),
            (
                Box::new(|c| c.lattice.as_mut().unwrap().spacing = 1.0e-6),
                "lattice.spacing",
            ),
            (
                Box::new(|c| c.integrator.safety_factor = 1.5),
                "integrator.safety_factor",
            ),
            (
                Box::new(|c| c.integrator.damping = -1.0),
                "integrator.damping",
            ),
            (Box::new(|c| c.notch[0].to = c.notch[0].from), "notch[0]"),
            (
                Box::new(|c| c.boundary[1].name = "left_grip".into()),
                "boundary[1].name",
            ),
            (
                Box::new(|c| c.boundary[0].region.as_mut().unwrap().x = [1.0, 0.0]),
                "boundary[0].region",
            ),
            (
                Box::new(|c| c.boundary[1].component = None),
                "boundary[1].component",
            ),
            (
                Box::new(|c| c.boundary[0].rate = Some(1.0)),
                "boundary[0].rate",
            ),
            (
                Box::new(|c| c.boundary[1].rate = Some(f64::INFINITY)),
                "boundary[1].rate",
            ),
        ];
        for (mutate, key) in cases {
            let mut cfg = example();
            mutate(&mut cfg);
            let err = cfg.validate().expect_err(key);
            assert_eq!(err.key, key, "{err}");
        }
        // Infinite critical stretch = no fracture, accepted.
        let mut cfg = example();
        cfg.material.critical_stretch = Some(f64::INFINITY);
        cfg.validate().expect("inf critical stretch");
        let back = SolidConfig::from_toml_str(&cfg.to_toml_string().expect("ser")).expect("de");
        assert_eq!(back, cfg);
    }
}
