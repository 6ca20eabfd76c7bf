//! The `[flow]` configuration table: serde types (here) and validation (`validate`).
//!
//! Every struct and enum denies unknown fields, so a misspelt key is an error naming it.
//! The table round-trips through `toml::to_string` / `toml::from_str` (the orchestrator embeds
//! it in its own config and sends it to the server as a TOML string).
//!
//! Two checks: [`FlowConfig::validate`] checks everything that does not need the mesh;
//! [`FlowConfig::check_against_mesh`] checks boundary tags, region names and point
//! dimensions against the mesh (a Gmsh file's tags are only known from the file).
//! [`crate::FlowModel::new`] runs both, and reports every other mesh-dependent problem
//! (a QoI point outside the mesh, a pressure that is determined only up to a constant) as a
//! [`ConfigError`] too. Every key is relative to the `[flow]` table.

pub use crate::bc::Value;
pub use config_check::ConfigError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[cfg(test)]
pub(crate) mod tests;
mod validate;

/// Spatial dimensions the flow library supports.
pub const DIMENSIONS: &[usize] = &[2, 3];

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
    /// `k = k0 + w³/(12 h)` with the crack opening `w` per cell
    /// (`FlowModel::set_crack_opening`) and the cell width `h = V^(1/d)`: a crack of
    /// aperture w carries w³/12 per unit pressure gradient (the cubic law), smeared over
    /// the cell it crosses.
    CubicLaw,
}

/// How the storage term S_s ∂p/∂t is integrated.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StorageMass {
    /// The consistent mass ∫ S_s N_i N_j: second order in space, but where the
    /// conductivity is negligible (a seal beside an injected layer) the nodal pressures
    /// follow their neighbours' rate through the off-diagonal entries and undershoot.
    #[default]
    Consistent,
    /// Row sums on the diagonal: no such undershoot (each node's storage sees its own
    /// pressure only), first order in the storage term.
    Lumped,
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
    /// Integration of the storage term (default `consistent`).
    #[serde(default, skip_serializing_if = "is_consistent")]
    pub storage_mass: StorageMass,
    /// Biot coefficient α_B of the `−α_B ∂ε_v/∂t` source (default 0: off).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub biot_coefficient: f64,
}

fn is_consistent(m: &StorageMass) -> bool {
    *m == StorageMass::Consistent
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
    /// Volumetric heat source q''' of the region's cells, W/m³ (thermal): a number or a
    /// `[[t, q], ...]` time table (t in s), replacing `thermal.heat_source` there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heat_source: Option<Value>,
    /// Whether the region's cells hold the reactant (default true; needs `[reaction]`).
    /// `false` (a metal case, a seal): no reaction heat and no gas come from them, and a
    /// node with no reactive cell around it keeps its species fraction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reactive: Option<bool>,
}

/// Heat conduction `ρ C_p ∂T/∂t − div(κ grad T) = ρ q̇ S + q'''` (no advection term).
///
/// The capacity `ρ C_p` is lumped (row sums of the consistent matrix: `Σ ρC_p ∫ N_i` at
/// node i), as are the reaction and species terms, so a uniform body stays uniform and no
/// node passes the adiabatic bound `T0 + q̇ X0 / C_p`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalConfig {
    /// Density ρ, kg/m³ (> 0).
    pub density: f64,
    /// Heat capacity C_p, J/(kg K) (> 0).
    pub heat_capacity: f64,
    /// Conductivity κ, W/(m K) (> 0).
    pub conductivity: f64,
    /// Volumetric heat source q''', W/m³ (default none): a number, or a `[[t, q], ...]`
    /// time table (t in s, strictly increasing; linear in between, held constant beyond
    /// the ends). `regions.<name>.heat_source` replaces it in a region. Each sub-step
    /// deposits the exact integral of q''' over the step (its mean over the step, as the
    /// table gives it), so the heat put in is `∫ q''' dt` times the volume whatever the
    /// step sizes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heat_source: Option<Value>,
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
    /// Depletion scale X_ε of the factor `φ(X) = 1 − exp(−X/X_ε)` that takes the rate
    /// smoothly to 0 as the reactant runs out (every order n, also n = 0), - (in (0, 0.01];
    /// default 1e-6). The rate is unchanged (to the last bit) for X > ~37 X_ε; see the
    /// `chemistry` module for its effect on the closed forms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depletion_scale: Option<f64>,
}

fn default_p0() -> f64 {
    1.0e5
}
fn one() -> f64 {
    1.0
}

/// Default Newton tolerance (scaled residual and update, relative to each field's
/// magnitude). 1e-10 keeps the energy budget closed to ~1e-8 over thousands of steps.
pub const DEFAULT_NEWTON_TOLERANCE: f64 = 1e-10;
/// Default Newton iteration limit per step.
pub const DEFAULT_MAX_NEWTON_ITERATIONS: u32 = 20;
/// Default growth factor of Δt after an accepted step.
pub const DEFAULT_STEP_GROWTH: f64 = 1.5;
/// Default reaction tolerance (`time.reaction_tolerance`).
pub const DEFAULT_REACTION_TOLERANCE: f64 = 2e-5;

/// Time stepping.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Largest backward-Euler sub-step inside one coupling window, s (> 0). Absent: one
    /// step per window (pressure only) or the window as the first trial step (Newton).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_step: Option<f64>,
    /// Smallest sub-step the Newton step control may cut to, s (> 0; default 1e-9 of the
    /// window). A step at `min_step` is accepted whatever its reaction timing error; a
    /// Newton failure there fails the window.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_step: Option<f64>,
    /// Newton tolerance, relative to each field's magnitude (default 1e-10): the update or
    /// the Jacobi-scaled residual below `tol · (max |u| + floor)` (floors 1 Pa, 1 K, 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub newton_tolerance: Option<f64>,
    /// Newton iteration limit per step (default 20).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_newton_iterations: Option<u32>,
    /// Largest growth factor of Δt after an accepted Newton step, in (1, 2] (default 1.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_growth: Option<f64>,
    /// Timing tolerance of the reaction, - (in (0, 1); default 2e-5; with `[reaction]`):
    /// each sub-step may shift the reaction's progress at a node (backward Euler takes the
    /// rate at the step's end for the whole step) by at most this fraction of the model
    /// time t (t from 0). The time of an ignition is then accurate to about
    /// `(π/2) sqrt(tol / 2)` relative (0.5 % by default); the runaway itself is stepped at
    /// `Δt ≤ 0.25 / λ` (λ the local runaway growth rate), the consumption at `Δt S ≤ 0.2`.
    /// See `flow_server`'s `stepping` module for the controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reaction_tolerance: Option<f64>,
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

/// A quantity of interest, selected by `kind`, reported after every window as one column
/// of `qoi.csv`.
///
/// Besides the fixed kinds (`boundary_flux`, `point_pressure`, `boundary_mean_pressure`,
/// `boundary_heat_flux`) and the energy budget (`heat_stored`, `reaction_heat`,
/// `boundary_heat`, `source_heat`, cumulative since t = 0, J/m in 2D, J in 3D), three
/// probe kinds follow any field of [`ProbeField`] (`field =
/// "pressure"` (Pa), `"temperature"` (K, needs `[thermal]`), `"conversion"` (-, 1 − X,
/// needs `[reaction]`), `"permeability"` (m², per cell)); a probe's unit is its field's:
///
/// ```toml
/// [[qoi]]                        # field at a point
/// name = "T_probe"
/// kind = "point"
/// field = "temperature"
/// point = [0.05, 0.025]          # m, `dim` values, inside the mesh
///
/// [[qoi]]                        # statistic over a mesh region (or the whole mesh)
/// name = "k_caprock_max"
/// kind = "region"
/// field = "permeability"
/// stat = "max"                   # "mean" | "min" | "max"
/// region = "caprock"             # a region of the mesh; absent: the whole mesh
///
/// [[qoi]]                        # statistic over a tagged boundary
/// name = "p_well"
/// kind = "boundary"
/// field = "pressure"
/// stat = "mean"
/// tag = "inner"
///
/// [[qoi]]                        # energy budget: stored = reaction + boundary + source
/// name = "E_stored"
/// kind = "heat_stored"           # also "reaction_heat", "source_heat"
///
/// [[qoi]]
/// name = "E_wall"
/// kind = "boundary_heat"         # heat in through `tag`; absent: all boundaries
/// tag = "right"
/// ```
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
    /// A field at a point, in the field's unit: a nodal field (pressure, temperature,
    /// conversion) interpolated with the shape functions of the cell containing the point
    /// (as `point_pressure`), a cell field (permeability) the value of that cell (on a
    /// shared edge or node: the lowest-numbered cell). A point outside the mesh is refused.
    Point {
        /// Column name in the QoI output.
        name: String,
        /// One of [`ProbeField::NAMES`].
        field: String,
        /// Point coordinates, m (`dim` values).
        point: Vec<f64>,
    },
    /// A statistic of a field over a mesh region, or over the whole mesh without `region`,
    /// in the field's unit. `mean`: volume-weighted, the field integrated over the region's
    /// cells divided by their volume (nodal fields with the shape functions, so a linear
    /// field gives its value at the region's centroid; cell fields Σ k_c V_c / Σ V_c);
    /// `min` / `max`: over the nodes of the region's cells (nodal fields) or over its cells
    /// (cell fields). A region without cells is refused.
    Region {
        /// Column name in the QoI output.
        name: String,
        /// One of [`ProbeField::NAMES`].
        field: String,
        /// One of [`ProbeStat::NAMES`]: `mean`, `min`, `max`.
        stat: String,
        /// Mesh region name (a region of the mesh: a layer of a layered generator, a
        /// physical group of a Gmsh file; a single-region mesh calls it `domain`); absent:
        /// the whole mesh.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        region: Option<String>,
    },
    /// Heat stored in the body since t = 0, J/m (2D, per unit depth) or J (3D):
    /// `Σ_i C_i (T_i − T_i(0))` with the lumped capacity `C_i = Σ_cells ρ C_p ∫ N_i` that
    /// the energy equation uses, and `T_i(0)` the initial nodal temperature
    /// (`initial.temperature`; a Dirichlet node its boundary value at t = 0). Needs
    /// `[thermal]`. On the discrete solution `heat_stored = reaction_heat + boundary_heat +
    /// source_heat` (all boundaries) to the Newton tolerance.
    HeatStored {
        /// Column name in the QoI output.
        name: String,
    },
    /// Heat released by the reaction since t = 0, J/m (2D) or J (3D): the sum over the
    /// accepted sub-steps of `Δt Σ_i q̇ (Σ_cells ρ ∫ N_i) S_i` with the rate at the end of
    /// each step (the term backward Euler integrates). Needs `[thermal]` and `[reaction]`.
    ReactionHeat {
        /// Column name in the QoI output.
        name: String,
    },
    /// Heat that entered the body through its boundary since t = 0, positive inward, J/m
    /// (2D) or J (3D): through the boundary `tag`, or through every thermal condition
    /// without `tag`. Per sub-step `Δt` times the inflow at its end: Dirichlet: the
    /// consistent nodal reactions; `total_flux`: the prescribed total; Robin:
    /// `−∫ h (T − T_ambient) dΓ`; natural boundaries: 0. Needs `[thermal]`.
    BoundaryHeat {
        /// Column name in the QoI output.
        name: String,
        /// Boundary tag; absent: all boundaries.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tag: Option<String>,
    },
    /// Heat put in by the volumetric heat sources (`heat_source`) since t = 0,
    /// `∫∫ q''' dV dt`, J/m (2D) or J (3D). Needs `[thermal]`.
    SourceHeat {
        /// Column name in the QoI output.
        name: String,
    },
    /// A statistic of a field over a tagged boundary, in the field's unit. `mean`:
    /// measure-weighted, `∫_Γ u dΓ / |Γ|` (as `boundary_mean_pressure`; a cell field takes
    /// on each facet the value of the cell the facet belongs to); `min` / `max`: over the
    /// boundary's nodes (nodal fields) or the cells its facets belong to (cell fields).
    Boundary {
        /// Column name in the QoI output.
        name: String,
        /// One of [`ProbeField::NAMES`].
        field: String,
        /// One of [`ProbeStat::NAMES`]: `mean`, `min`, `max`.
        stat: String,
        /// Boundary tag.
        tag: String,
    },
}

/// A field a probe QoI (`kind = "point" | "region" | "boundary"`) can follow.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProbeField {
    /// Pore pressure at the nodes, Pa.
    Pressure,
    /// Temperature at the nodes, K (needs `[thermal]`).
    Temperature,
    /// Conversion `1 − X` of the reacting species at the nodes, - (needs `[reaction]`; X is
    /// the mass fraction, 1 initially unless `initial.mass_fraction` says otherwise).
    Conversion,
    /// Effective permeability per cell (the damage / crack-opening dependent k the solver
    /// uses), m².
    Permeability,
}

impl ProbeField {
    /// Every field, in the order [`ProbeField::NAMES`] lists them.
    pub const ALL: [ProbeField; 4] = [
        ProbeField::Pressure,
        ProbeField::Temperature,
        ProbeField::Conversion,
        ProbeField::Permeability,
    ];
    /// The names a config writes.
    pub const NAMES: [&'static str; 4] = ["pressure", "temperature", "conversion", "permeability"];

    /// The field of a config name, `None` if unknown.
    pub fn parse(name: &str) -> Option<ProbeField> {
        Self::NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Self::ALL[i])
    }

    /// The config name.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// Unit of the field (and of every probe of it).
    pub fn unit(self) -> &'static str {
        match self {
            ProbeField::Pressure => "Pa",
            ProbeField::Temperature => "K",
            ProbeField::Conversion => "-",
            ProbeField::Permeability => "m^2",
        }
    }

    /// Where the model holds the field: nodes, or cells (permeability).
    pub fn location(self) -> proto::Location {
        match self {
            ProbeField::Permeability => proto::Location::Cells,
            _ => proto::Location::Nodes,
        }
    }
}

pub use config_check::ProbeStat;

impl QoiConfig {
    /// The QoI's name.
    pub fn name(&self) -> &str {
        match self {
            QoiConfig::BoundaryFlux { name, .. }
            | QoiConfig::PointPressure { name, .. }
            | QoiConfig::BoundaryMeanPressure { name, .. }
            | QoiConfig::BoundaryHeatFlux { name, .. }
            | QoiConfig::Point { name, .. }
            | QoiConfig::Region { name, .. }
            | QoiConfig::Boundary { name, .. }
            | QoiConfig::HeatStored { name }
            | QoiConfig::ReactionHeat { name }
            | QoiConfig::BoundaryHeat { name, .. }
            | QoiConfig::SourceHeat { name } => name,
        }
    }
}

/// Name of the QoI that is always reported.
pub const MEAN_PERMEABILITY: &str = "mean_permeability";
/// Name of the QoI reported when `thermal` is on (K).
pub const MAX_TEMPERATURE: &str = "max_temperature";
/// Name of the QoI reported when `reaction` is on (mean of 1 − X, volume-weighted).
pub const MEAN_CONVERSION: &str = "mean_conversion";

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
}
