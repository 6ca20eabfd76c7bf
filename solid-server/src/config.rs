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
    /// Particle lattice (`[solid.lattice]`).
    pub lattice: LatticeConfig,
    /// Material constants (`[solid.material]`).
    pub material: MaterialConfig,
    /// Peridynamic model choices (`[solid.model]`).
    pub model: ModelConfig,
    /// Time integration (`[solid.integrator]`, optional).
    #[serde(default)]
    pub integrator: IntegratorConfig,
    /// Pre-notches (`[[solid.notch]]`, any number): bonds crossing them are broken at setup.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notch: Vec<NotchConfig>,
    /// Boundary conditions (`[[solid.boundary]]`, any number), applied in order: where two
    /// sets overlap, the later entry wins for each component it prescribes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub boundary: Vec<BoundaryConfig>,
}

/// Square lattice: particles at the centres of cells of size `spacing` filling the box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatticeConfig {
    /// Domain extent along x, `[min, max]`, m.
    pub x: [f64; 2],
    /// Domain extent along y, `[min, max]`, m.
    pub y: [f64; 2],
    /// Cell size, m. Each extent must be a whole number of cells (to 1e-6 of a cell).
    pub spacing: f64,
}

/// Linear elastic, brittle, poroelastic material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    /// Mass density, kg/m^3.
    pub density: f64,
    /// Bulk modulus K, Pa (3D value; the 2D models derive κ' from K and μ).
    pub bulk_modulus: f64,
    /// Shear modulus μ, Pa.
    pub shear_modulus: f64,
    /// Biot coefficient α, dimensionless, in [0, 1].
    pub biot_coefficient: f64,
    /// Critical bond stretch s_c, dimensionless, > 0 (`inf` disables fracture).
    pub critical_stretch: f64,
}

/// Peridynamic model choices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// 2D idealisation: `"strain"` or `"stress"`.
    pub plane: Plane,
    /// Horizon δ, m, at least one spacing (about 3 spacings is usual; below about 2 spacings
    /// the lattice dominates the response but it is accepted).
    pub horizon: f64,
    /// Influence function ω(|ξ|): `"one"` or `"inverse_distance"`.
    pub influence: Influence,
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
}

impl Influence {
    /// ω for a bond of reference length `r0` (m).
    pub fn eval(self, r0: f64) -> f64 {
        match self {
            Influence::One => 1.0,
            Influence::InverseDistance => 1.0 / r0,
        }
    }
}

/// Explicit time integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorConfig {
    /// Fraction of the estimated stable step actually used, in (0, 1]. Default 0.5.
    #[serde(default = "default_safety")]
    pub safety_factor: f64,
    /// Mass-proportional damping c, 1/s (a = f/ρ − c v), ≥ 0. Default 0.
    #[serde(default)]
    pub damping: f64,
}

fn default_safety() -> f64 {
    0.5
}

impl Default for IntegratorConfig {
    fn default() -> Self {
        IntegratorConfig {
            safety_factor: default_safety(),
            damping: 0.0,
        }
    }
}

/// A straight pre-notch: every bond whose reference segment meets the closed segment
/// `from`–`to` is broken at setup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NotchConfig {
    /// Start point, m.
    pub from: [f64; 2],
    /// End point, m.
    pub to: [f64; 2],
}

/// A boundary condition on the particles inside an axis-aligned box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryConfig {
    /// Unique name (used in logs and errors).
    pub name: String,
    /// Inclusive box selecting the particles (by reference position).
    pub region: RegionConfig,
    /// `"fixed"` (u = 0, v = 0) or `"displacement"` (one component prescribed).
    pub kind: BoundaryKind,
    /// Displacement only: the prescribed component, `"x"` or `"y"`; the other stays free.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub component: Option<Component>,
    /// Displacement only: u_c(0), m. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// Displacement only: du_c/dt, m/s, so u_c(t) = value + rate·t and v_c = rate. Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
}

/// Inclusive axis-aligned box, m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionConfig {
    /// `[min, max]` along x, m.
    pub x: [f64; 2],
    /// `[min, max]` along y, m.
    pub y: [f64; 2],
}

/// Boundary condition kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum BoundaryKind {
    /// u = 0 and v = 0 in every component.
    Fixed,
    /// One component prescribed as value + rate·t.
    Displacement,
}

/// Displacement component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Component {
    /// x component (index 0).
    X,
    /// y component (index 1).
    Y,
}

impl Component {
    /// Index of the component in a particle's `dim` values.
    pub fn index(self) -> usize {
        match self {
            Component::X => 0,
            Component::Y => 1,
        }
    }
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

    /// Spatial dimension of the configured model (2 for now).
    pub fn dim(&self) -> usize {
        2
    }

    /// Checks ranges and consistency; returns the first offending key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let l = &self.lattice;
        interval("lattice.x", l.x, false)?;
        interval("lattice.y", l.y, false)?;
        positive("lattice.spacing", l.spacing)?;
        let mut count = 1.0;
        for (key, range) in [("lattice.x", l.x), ("lattice.y", l.y)] {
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

        let m = &self.material;
        positive("material.density", m.density)?;
        positive("material.bulk_modulus", m.bulk_modulus)?;
        positive("material.shear_modulus", m.shear_modulus)?;
        if !(m.biot_coefficient.is_finite() && (0.0..=1.0).contains(&m.biot_coefficient)) {
            return Err(ConfigError::new(
                "material.biot_coefficient",
                format!("must be in [0, 1], got {}", m.biot_coefficient),
            ));
        }
        if m.critical_stretch.is_nan() || m.critical_stretch <= 0.0 {
            return Err(ConfigError::new(
                "material.critical_stretch",
                format!(
                    "must be positive (inf disables fracture), got {}",
                    m.critical_stretch
                ),
            ));
        }

        positive("model.horizon", self.model.horizon)?;
        if self.model.horizon < l.spacing {
            return Err(ConfigError::new(
                "model.horizon",
                format!(
                    "must be at least one lattice spacing ({}), got {}",
                    l.spacing, self.model.horizon
                ),
            ));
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

        for (i, n) in self.notch.iter().enumerate() {
            let key = format!("notch[{i}]");
            if !n.from.iter().chain(n.to.iter()).all(|c| c.is_finite()) {
                return Err(ConfigError::new(key, "end points must be finite"));
            }
            if n.from == n.to {
                return Err(ConfigError::new(key, "has zero length (`from` == `to`)"));
            }
        }

        let mut names = HashSet::new();
        for (i, b) in self.boundary.iter().enumerate() {
            let key = |k: &str| format!("boundary[{i}].{k}");
            if b.name.trim().is_empty() {
                return Err(ConfigError::new(key("name"), "must not be empty"));
            }
            if !names.insert(b.name.as_str()) {
                return Err(ConfigError::new(
                    key("name"),
                    format!("`{}` is used by an earlier boundary", b.name),
                ));
            }
            interval(&key("region"), b.region.x, true)?;
            interval(&key("region"), b.region.y, true)?;
            match b.kind {
                BoundaryKind::Fixed => {
                    for (k, present) in [
                        ("component", b.component.is_some()),
                        ("value", b.value.is_some()),
                        ("rate", b.rate.is_some()),
                    ] {
                        if present {
                            return Err(ConfigError::new(
                                key(k),
                                "only allowed with kind = \"displacement\"",
                            ));
                        }
                    }
                }
                BoundaryKind::Displacement => {
                    if b.component.is_none() {
                        return Err(ConfigError::new(
                            key("component"),
                            "required with kind = \"displacement\" (\"x\" or \"y\")",
                        ));
                    }
                    for (k, v) in [("value", b.value), ("rate", b.rate)] {
                        if let Some(v) = v {
                            if !v.is_finite() {
                                return Err(ConfigError::new(
                                    key(k),
                                    format!("must be finite, got {v}"),
                                ));
                            }
                        }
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
        let s = EXAMPLE.replace("kind = \"fixed\"", "kind = \"fixed\"\nvelocity = 1.0");
        let err = SolidConfig::from_toml_str(&s).expect_err("unknown key");
        assert!(err.to_string().contains("velocity"), "{err}");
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
                Box::new(|c| c.material.critical_stretch = 0.0),
                "material.critical_stretch",
            ),
            (Box::new(|c| c.model.horizon = 0.5e-3), "model.horizon"),
            (Box::new(|c| c.lattice.spacing = -1.0), "lattice.spacing"),
            (Box::new(|c| c.lattice.spacing = 3.0e-3), "lattice.x"),
            (Box::new(|c| c.lattice.y = [0.05, 0.0]), "lattice.y"),
            (Box::new(|c| c.lattice.spacing = 1.0e-6), "lattice.spacing"),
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
                Box::new(|c| c.boundary[0].region.x = [1.0, 0.0]),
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
        cfg.material.critical_stretch = f64::INFINITY;
        cfg.validate().expect("inf critical stretch");
        let back = SolidConfig::from_toml_str(&cfg.to_toml_string().expect("ser")).expect("de");
        assert_eq!(back, cfg);
    }
}
