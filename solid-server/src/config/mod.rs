//! The `[solid]` configuration table: plain serde types with SI units, and their validation.
//!
//! The orchestrator embeds this as the `[solid]` table of its deck and sends it back to the
//! server as a TOML string, so every type round-trips through `toml::to_string` /
//! `toml::from_str`. Unknown keys are rejected (`deny_unknown_fields`) everywhere.
//! [`SolidConfig::validate`] reports the first offending key, dotted relative to the solid
//! table (`material.bulk_modulus`, `boundary[0].region`); the solid-server binary prefixes
//! `solid.` (and the file name) when it reports it.

use serde::{Deserialize, Serialize};

mod probe;
pub(crate) mod validate;

pub use probe::ProbeField;

#[cfg(test)]
pub(crate) mod tests;

pub use config_check::ConfigError;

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
    /// Prescribed fracture paths (`[[solid.crack_path]]`, 2D, quasi-static kinds only):
    /// when any is given, only bonds crossing one of them can break.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub crack_path: Vec<NotchConfig>,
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
    /// Linear thermal expansion coefficient α_T, 1/K: thermal strain α_T (T − T_ref) per
    /// direction, T the temperature a run feeds (`temperature_on_particles`). Default 0.
    #[serde(default)]
    pub thermal_expansion: f64,
    /// Stress-free temperature T_ref, K (> 0); required with a non-zero
    /// `thermal_expansion`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_temperature: Option<f64>,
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
    /// Lattice and surface correction of the LPS weights: `"position_aware"` (default;
    /// `"pals"` is accepted as an alias) or `"none"` (plain LPS, bit-identical to the
    /// model without this key and to LAMMPS peri/lps). See [`Correction`].
    #[serde(default)]
    pub correction: Correction,
    /// The pore pressure acts across broken bonds (`true`; default `false`): the water in a
    /// crack pushes its faces apart. Without it the pore pressure only loads the intact
    /// bonds, whose forces cancel over any piece of the body, so a crack's faces are
    /// traction free whatever the pressure in it. See [`crate::crack_pressure`].
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub fluid_in_cracks: bool,
}

/// Correction of the LPS influence functions ([`ModelConfig::correction`]).
///
/// Plain LPS on a lattice with a few spacings per horizon is cubically (square)
/// anisotropic in the bulk (3D, ω = 1, δ = 3h: E along an axis 0.854 E, ν 0.329 for an
/// input 0.3) and has a stiff skin within δ of a free surface (bars 4δ wide 8–15 % stiffer
/// than its bulk); `shared/notes/lps-corrections.md` measures both.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Correction {
    /// Position-aware weights (PALS-type, Mitchell, Silling & Littlewood 2015, normalised
    /// by the local m_i and with a positivity guard; [`crate::correction`]). Each particle
    /// gets its own dilatation weights ω̂ = (d/m_i) ω + λ_i·(ξ⊗ξ), so that θ_i = tr ε for
    /// every uniform strain, and deviatoric weights σ = σ⁰ + τ_i·ε_k(ξ)², so that the
    /// deviatoric energy of the d uniaxial and the simple-shear unit strains is exact.
    /// The bulk then has the input K and μ exactly (isotropic) at any lattice, horizon,
    /// influence function and partial volume, and bars and plates come within a few %
    /// of the input E and ν. Dilatation weights may be negative near faces; deviatoric
    /// weights are kept ≥ 0.1 × the LPS value. The weights are computed once at
    /// construction from the bonds intact then (pre-notches are surfaces) and frozen.
    ///
    /// Cost: setup solves two small (6×6 in 3D, 3×3 in 2D) systems per particle; the
    /// model stores 15 numbers per particle (the multipliers λ_i, τ_i and three
    /// scalars, about 130 bytes with the stiffness ratio); each step evaluates the two
    /// weights of every bond from them (about 2.5× the arithmetic of plain LPS per bond),
    /// in portable loops vectorised by the compiler (AVX2 where the CPU has it), never
    /// the AVX-512 ones: on a CPU without AVX-512 about 10 % slower per step than plain
    /// LPS, on one with AVX-512 slower than plain LPS's AVX-512 loops. The stable step
    /// and the ADR density are estimated with the corrected weights (up to ~15 % smaller
    /// steps in features one horizon thin).
    #[default]
    #[serde(alias = "pals")]
    PositionAware,
    /// Plain LPS: ω/m_i everywhere (bit-identical to the model before the correction and
    /// to LAMMPS peri/lps; use it for parity runs).
    None,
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

/// Influence function ω(|ξ|) (`model.influence`), defined beside the kernels that use it.
pub use solid_kernels::kernel::Influence;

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
    /// Newton's method with a sparse direct solve ([`crate::newton`]): each window is one
    /// quasi-static load step, as with ADR.
    Newton,
}

/// Time integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorConfig {
    /// `"verlet"` (default), `"adr"` or `"newton"`.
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
    /// ADR: the residual each round of relaxing and breaking stops at while bonds still
    /// break (default: `tolerance`). A larger one (1e-4, say) finds the bonds a crack breaks
    /// without relaxing each of its rounds fully; the round that breaks none is relaxed on
    /// to `tolerance` and checked again, so the window still ends relaxed to `tolerance`
    /// with no bond beyond its critical stretch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub break_tolerance: Option<f64>,
    /// ADR: the most rounds of relaxing and breaking that break bonds in one window
    /// (default: no limit, the window relaxes and breaks until no bond is beyond its
    /// critical stretch). After them one more round relaxes with the bonds as they are;
    /// those still beyond their critical stretch break in the next window. In a coupled
    /// run this lets the partner follow a running crack window by window (a fluid-driven
    /// crack whose pressure would not drop while it runs at a fixed pore pressure); the
    /// crack then advances at most this many rounds per window.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_break_rounds: Option<u32>,
    /// ADR: a window shorter than this, s, and every window after it run explicit Verlet
    /// dynamics instead (at rest from the last relaxed state; `safety_factor`, `damping`
    /// and `time_step` apply): a slow load relaxed quasi-statically until a fast event,
    /// such as a burst the adaptive windows resolve, is followed in time. Absent: never.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dynamic_below: Option<f64>,
    /// ADR and Newton: break at the window's start the bonds beyond their critical stretch
    /// in the state the last window ended in, then relax with the bonds as they are (no
    /// breaking rounds). A window's result is then a smooth function of its loads, as an
    /// implicit coupling iteration needs, and a crack advances one front of bonds per
    /// window, one window behind the loads. Default false.
    #[serde(default)]
    pub lagged_breaking: bool,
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
            break_tolerance: None,
            max_break_rounds: None,
            dynamic_below: None,
            lagged_breaking: false,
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
/// m/s set at construction), `traction` (a surface traction, Pa: `vector`, or `component`
/// with `value` or `table` [[t, Pa], ...]) and `pressure` (Pa along the inward normal:
/// `value` or `table`; `normal` chooses the normals). Tables are piecewise linear in t,
/// constant beyond their ends.
///
/// Traction and pressure are applied as a body-force density on the selected particles
/// (peridynamics has no surface; see [`crate::traction`]): with the set's outward normal N
/// (its net missing first moment, on a lattice the nearest coordinate axis) and its
/// thickness d along N (lattice: distinct layers × spacing), every particle gets t/d, so
/// the total force is t × (set volume / d), exactly t × face area on a lattice. `pressure`
/// with `normal = "particle"` instead gives each particle p M_i / C (M_i its family's
/// first moment, pointing inwards near a surface): for curved surfaces such as a borehole.
/// Loads add up where sets overlap (and add to `body_force`).
///
/// `rigid_plate` (`component`, and the total force `value` or `table` [[t, F], ...], N/m
/// per unit thickness in 2D, N in 3D): the set moves as one frictionless rigid platen
/// along the component, free in the others ([`crate::plate`]); its particles must not be
/// constrained along that component.
///
/// ```toml
/// [[boundary]]              # σ = 1 MPa pulling the right end of a bar
/// name = "pull"
/// region = { x = [0.099, 0.1], y = [0.0, 0.01], z = [0.0, 0.01] }
/// kind = "traction"
/// vector = [1.0e6, 0.0, 0.0]          # Pa; or component = "x" with value / table
///
/// [[boundary]]              # a ramped pressure in a borehole (2D, hole of radius 5 mm)
/// name = "borehole"
/// region = { x = [-0.009, 0.009], y = [-0.009, 0.009] }   # the hole and δ around it
/// kind = "pressure"
/// table = [[0.0, 0.0], [1.0, 2.0e6]]  # [t (s), p (Pa)]; or value = 2.0e6
/// normal = "particle"                 # "face" (default, flat faces) | "particle"
/// ```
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
    /// Component for `roller`, `displacement`, `velocity`, and `traction` given by `value`
    /// or `table`: `"x"`, `"y"` or `"z"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub component: Option<Component>,
    /// `displacement`: u_c(0), m. Default 0. `traction`: the traction component t_c, Pa;
    /// `pressure`: p, Pa (positive pushes on the body). No default for these two.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// `displacement`: du_c/dt, m/s; `velocity`: v_c, m/s. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    /// `displacement` / `velocity` / `traction` / `pressure`: time table `[[t, value], ...]`
    /// (t in s, increasing; value in m, m/s, Pa, Pa).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<Vec<[f64; 2]>>,
    /// `body_force` (N/m^3) / `initial_velocity` (m/s) / `traction` (Pa, constant): `dim`
    /// values.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vector: Option<Vec<f64>>,
    /// `pressure`: `"face"` (default: one normal for the whole set, for a flat face),
    /// `"particle"` (each particle's own, from its family, for a curved surface, the set
    /// holding the whole layer within the horizon of it) or `"surface_layer"` (each
    /// particle's own direction, p / spacing on a set one lattice layer thick).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<LoadNormal>,
    /// `pressure`: instead of `value` / `table`, the volume-weighted mean pore pressure
    /// (Pa, as the run feeds it) of the particles in this box: the gas pressure of a void
    /// beside them (an ullage), loading the void's walls. Refreshed with every pore
    /// pressure the solid receives.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pore_pressure_of: Option<RegionConfig>,
}

/// Normals of a `pressure` boundary (see [`BoundaryConfig`] and [`crate::traction`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum LoadNormal {
    /// One outward normal N for the set (its net missing first moment, snapped to the
    /// nearest axis on a lattice); the load p/d along −N on every particle of the set.
    #[default]
    Face,
    /// Each particle's own: p M_i / C along its family's first moment M_i (bulk particles,
    /// M_i = 0, get none).
    Particle,
    /// Each particle's own direction M_i / |M_i|, magnitude p / a (a the lattice spacing):
    /// a set one lattice layer thick on a curved surface.
    SurfaceLayer,
}

/// Inclusive axis-aligned box, m (`z` ignored in 2D; absent = unbounded in 3D), in 3D
/// optionally cut to an annulus about the z axis (`r`).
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
    /// `[min, max]` of the distance from the z axis, √(x² + y²), m (3D only): the box is
    /// then cut to this annulus, which is how a lattice is shaped into a cylinder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r: Option<[f64; 2]>,
}

impl RegionConfig {
    /// True when `p` (`dim` values) lies in the region widened by `tol`.
    pub fn contains(&self, p: &[f64], tol: f64) -> bool {
        let inside = |r: [f64; 2], v: f64| v >= r[0] - tol && v <= r[1] + tol;
        inside(self.x, p[0])
            && inside(self.y, p[1])
            && (p.len() < 3 || self.z.is_none_or(|z| inside(z, p[2])))
            && (p.len() < 3 || self.r.is_none_or(|r| inside(r, p[0].hypot(p[1]))))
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
    /// Surface traction, Pa (`vector`, or `component` with `value` / `table`).
    Traction,
    /// Pressure along the inward normal, Pa (`value` / `table`, `normal`).
    Pressure,
    /// The set moves as one rigid, frictionless plate along `component` under the total
    /// force `value` or `table` (N/m per unit thickness in 2D, N in 3D; see
    /// [`crate::plate`]).
    RigidPlate,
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

/// An extra quantity of interest, reported after every window after the built-in ones
/// (`max_damage`, `mean_damage`, `broken_bonds`, `strain_energy`, `kinetic_energy`).
///
/// Kinds: `crack_length` (needs `from`), `fragments`, `reaction` and `strain` (below), and
/// two probes that follow any
/// field of [`ProbeField`] (`damage` \[-\], `displacement_x` / `_y` / `_z` and
/// `displacement_magnitude` \[m\], `velocity_x` / `_y` / `_z` and `velocity_magnitude`
/// \[m/s\], `dilatation` \[-\], the LPS θ of the current displacement); a probe's unit is
/// its field's:
///
/// ```toml
/// [[qoi]]                   # the value of the particle nearest to a point
/// kind = "point"
/// name = "ux_tip"
/// field = "displacement_x"
/// point = [0.05, 0.005]     # m, `dim` values, within the horizon of some particle
///
/// [[qoi]]                   # a statistic over the particles in a box (or all of them)
/// kind = "region"
/// name = "damage_band_max"
/// field = "damage"
/// stat = "max"              # "mean" (volume-weighted) | "min" | "max"
/// region = { x = [0.04, 0.06], y = [0.0, 0.05] }   # optional; z in 3D (absent: all z)
///
/// [[qoi]]                   # the force a boundary set's constraint exerts on the body
/// kind = "reaction"
/// name = "rx_left"
/// boundary = "left_grip"    # the `name` of a [[boundary]]
/// component = "x"           # N in 3D, N/m (per unit thickness) in 2D
///
/// [[qoi]]                   # an extensometer: (ū_c(b) − ū_c(a)) / (x̄_c(b) − x̄_c(a)), -
/// kind = "strain"
/// name = "eps_xx"
/// component = "x"
/// region_a = { x = [0.02, 0.03], y = [0.0, 0.05] }
/// region_b = { x = [0.07, 0.08], y = [0.0, 0.05] }
/// ```
///
/// `reaction`: R_c = −Σ_{i∈set} V_i (f_i + b_i)_c over the particles the boundary selects,
/// f the internal (peridynamic, pore pressure included) force density of the current
/// state and b the external one (body force, traction, pressure): the force the
/// constraint applies to the body to hold its particles (static: their inertia is not
/// included), so a bar held at x = 0 and pulled by +F reports −F. At equilibrium the
/// reactions of all sets and the applied loads sum to zero. `strain`: ū and x̄ are the
/// volume-weighted means of u_c and X_c (reference positions) over each box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QoiConfig {
    /// `"crack_length"` (needs `from`), `"fragments"`, `"point"`, `"region"`, `"reaction"`
    /// or `"strain"`.
    pub kind: QoiKind,
    /// Name of the reported value (default `crack_length`; `fragments` reports
    /// [`FRAGMENT_COLUMNS`], prefixed `<name>_` when named; required for `point`, `region`, `reaction` and `strain`, and
    /// then unique among
    /// every QoI name of the solid, the built-in ones included).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// crack_length: start point, m (`dim` values).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<Vec<f64>>,
    /// crack_length: damage above which a particle counts as cracked. Default 0.5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
    /// point / region: the field probed, one of [`ProbeField::NAMES`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
    /// point: the probe point, m (`dim` values). The value is the one of the particle
    /// nearest to it (by reference position; the lowest index on a tie); a point farther
    /// than the horizon from every particle is refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<Vec<f64>>,
    /// region: the statistic, one of [`ProbeStat::NAMES`]: `mean` (volume-weighted,
    /// Σ V_i f_i / Σ V_i), `min`, `max` over the particles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stat: Option<String>,
    /// region: inclusive box selecting the particles by reference position (the box type
    /// of `[[boundary]]`); absent: every particle. A box selecting no particle is refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<RegionConfig>,
    /// fragments: the fewest particles a fragment counts with (smaller pieces are debris,
    /// in no column). Default 2, at least 2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_particles: Option<usize>,
    /// fragments: only the particles of this block (a `[[block]]` name or `"default"`,
    /// block 0) and the bonds between them, e.g. the confinement without its contents.
    /// Absent: every particle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub block: Option<String>,
    /// reaction: the `name` of the `[[boundary]]` whose particles are summed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundary: Option<String>,
    /// reaction / strain: the component, `"x"`, `"y"` or `"z"` (3D only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub component: Option<Component>,
    /// strain: the first gauge box (inclusive, by reference position, m); must select
    /// particles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region_a: Option<RegionConfig>,
    /// strain: the second gauge box; its mean reference position along `component` must
    /// differ from the first's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region_b: Option<RegionConfig>,
}

/// Kind of an extra quantity of interest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum QoiKind {
    /// Crack length from a point: extent of the damaged particles connected to it, m.
    CrackLength,
    /// Cracks: clusters of damaged particles connected through the family graph, of
    /// at least [`MIN_CRACK_PARTICLES`] particles, -.
    CrackCount,
    /// Fragments (connected components over intact bonds): count and largest mass.
    Fragments,
    /// A field's value at the particle nearest to `point`, in the field's unit.
    Point,
    /// A statistic (`stat`) of a field over the particles in `region`, in the field's unit.
    Region,
    /// Reaction force of a boundary set along `component`, N (N/m in 2D).
    Reaction,
    /// Mean strain along `component` between `region_a` and `region_b`, -.
    Strain,
}

impl QoiKind {
    /// The config name (`kind = "..."`).
    pub fn name(self) -> &'static str {
        match self {
            QoiKind::CrackLength => "crack_length",
            QoiKind::CrackCount => "crack_count",
            QoiKind::Fragments => "fragments",
            QoiKind::Point => "point",
            QoiKind::Region => "region",
            QoiKind::Reaction => "reaction",
            QoiKind::Strain => "strain",
        }
    }

    /// Kinds that need a `name`, unique among every QoI name of the solid.
    pub fn named(self) -> bool {
        !matches!(
            self,
            QoiKind::CrackLength | QoiKind::CrackCount | QoiKind::Fragments
        )
    }
}

/// Fewest damaged particles that count as a crack in [`QoiKind::CrackCount`] (a lone
/// damaged particle or pair is a flaw, not a crack).
pub const MIN_CRACK_PARTICLES: usize = 3;

pub use config_check::ProbeStat;

/// The values a `fragments` QoI reports (each prefixed `<name>_` when it has a name):
/// the fragments of at least `min_particles` particles (default 2), their largest and
/// median mass, and the kinetic energy of all of them but the largest (the projectiles).
pub const FRAGMENT_COLUMNS: [&str; 4] = [
    "fragment_count",
    "largest_fragment_mass",
    "median_fragment_mass",
    "projectile_kinetic_energy",
];

/// Names of the QoIs [`crate::SolidModel::qois`] always reports first.
pub const BUILTIN_QOIS: [&str; 5] = [
    "max_damage",
    "mean_damage",
    "broken_bonds",
    "strain_energy",
    "kinetic_energy",
];

impl QoiConfig {
    /// The names of the values this QoI reports (defaults applied).
    pub fn names(&self) -> Vec<String> {
        let name = |default: &str| self.name.clone().unwrap_or_else(|| default.to_string());
        match self.kind {
            QoiKind::CrackLength => vec![name("crack_length")],
            QoiKind::CrackCount => vec![name("crack_count")],
            QoiKind::Fragments => FRAGMENT_COLUMNS
                .iter()
                .map(|s| match &self.name {
                    Some(b) => format!("{b}_{s}"),
                    None => s.to_string(),
                })
                .collect(),
            QoiKind::Point | QoiKind::Region | QoiKind::Reaction | QoiKind::Strain => {
                vec![name("")]
            }
        }
    }
}

/// Number of cells of size `h` along `[a, b]` (validated to be a whole number).
pub(crate) fn cell_count(range: [f64; 2], h: f64) -> f64 {
    ((range[1] - range[0]) / h).round()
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

    /// Spatial dimension when the config alone tells it: 3 for a lattice with `z`, 2
    /// without, the generator's for a generated mesh; `None` for a gmsh mesh (its
    /// dimension is known once loaded: [`SolidModel::dim`](crate::SolidModel::dim) is the
    /// truth) or when neither `lattice` nor `mesh` is given.
    pub fn dim(&self) -> Option<usize> {
        if let Some(l) = &self.lattice {
            return Some(if l.z.is_some() { 3 } else { 2 });
        }
        self.mesh.as_ref().and_then(|m| m.dim())
    }

    /// Lattice spacing, or `None` for a mesh.
    pub fn spacing(&self) -> Option<f64> {
        self.lattice.as_ref().map(|l| l.spacing)
    }
}
