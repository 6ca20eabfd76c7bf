//! Validation of the `[flow]` table: ranges and cross-references without the mesh
//! ([`FlowConfig::validate`]), and against the mesh ([`FlowConfig::check_against_mesh`]).

use super::*;
use config_check::{finite, non_negative, positive};
use std::collections::HashMap;

/// Checks the mesh table, naming keys `mesh.<key>`.
fn validate_mesh(m: &MeshConfig) -> Result<(), ConfigError> {
    m.validate().map_err(|e| e.within("mesh"))
}

impl FlowConfig {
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
            if let Some(q) = &r.heat_source {
                q.validate(&key("heat_source"))?;
            }
            if r.reactive.is_some() && self.reaction.is_none() {
                return Err(ConfigError::new(
                    key("reactive"),
                    "given but there is no [reaction] table",
                ));
            }
            if self.thermal.is_none()
                && (r.density.is_some()
                    || r.heat_capacity.is_some()
                    || r.conductivity.is_some()
                    || r.heat_source.is_some())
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
            if let Some(q) = &th.heat_source {
                q.validate("thermal.heat_source")?;
            }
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
            if let Some(e) = r.depletion_scale {
                if !(e > 0.0 && e <= 0.01) {
                    return Err(ConfigError::new(
                        "reaction.depletion_scale",
                        format!("must be in (0, 0.01], got {e}"),
                    ));
                }
            }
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
        if let Some(tol) = t.reaction_tolerance {
            if !(tol > 0.0 && tol < 1.0) {
                return Err(ConfigError::new(
                    "time.reaction_tolerance",
                    format!("must be in (0, 1), got {tol}"),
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
                QoiConfig::HeatStored { .. } | QoiConfig::SourceHeat { .. } => {
                    self.needs_thermal(i)?;
                }
                QoiConfig::ReactionHeat { .. } => {
                    self.needs_thermal(i)?;
                    if self.reaction.is_none() {
                        return Err(ConfigError::new(
                            format!("qoi[{i}].kind"),
                            "reaction_heat needs a [reaction] table",
                        ));
                    }
                }
                QoiConfig::BoundaryHeat { tag, .. } => {
                    self.needs_thermal(i)?;
                    if let Some(tag) = tag {
                        known(format!("qoi[{i}].tag"), tag)?;
                    }
                }
                QoiConfig::PointPressure { point, .. } => self.check_point(i, point)?,
                QoiConfig::Point { field, point, .. } => {
                    self.probe_field(i, field)?;
                    self.check_point(i, point)?;
                }
                QoiConfig::Region {
                    field,
                    stat,
                    region,
                    ..
                } => {
                    self.probe_field(i, field)?;
                    probe_stat(i, stat)?;
                    if region.as_deref().is_some_and(|r| r.trim().is_empty()) {
                        return Err(ConfigError::new(
                            format!("qoi[{i}].region"),
                            "must not be empty (leave `region` out for the whole mesh)",
                        ));
                    }
                }
                QoiConfig::Boundary {
                    field, stat, tag, ..
                } => {
                    self.probe_field(i, field)?;
                    probe_stat(i, stat)?;
                    known(format!("qoi[{i}].tag"), tag)?;
                }
            }
        }
        Ok(())
    }

    /// `qoi[i].kind` is an energy-budget kind: it needs `[thermal]`.
    fn needs_thermal(&self, i: usize) -> Result<(), ConfigError> {
        if self.thermal.is_none() {
            let kind = match &self.qoi[i] {
                QoiConfig::HeatStored { .. } => "heat_stored",
                QoiConfig::ReactionHeat { .. } => "reaction_heat",
                QoiConfig::BoundaryHeat { .. } => "boundary_heat",
                _ => "source_heat",
            };
            return Err(ConfigError::new(
                format!("qoi[{i}].kind"),
                format!("{kind} needs a [thermal] table"),
            ));
        }
        Ok(())
    }

    /// `qoi[i].point`: `dim` finite coordinates (when the dimension is known).
    fn check_point(&self, i: usize, point: &[f64]) -> Result<(), ConfigError> {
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
        Ok(())
    }

    /// `qoi[i].field`: a known probe field that this model has.
    fn probe_field(&self, i: usize, name: &str) -> Result<ProbeField, ConfigError> {
        let key = format!("qoi[{i}].field");
        let field =
            config_check::one_of(&key, "field", name, &ProbeField::NAMES, &ProbeField::ALL)?;
        match field {
            ProbeField::Temperature if self.thermal.is_none() => Err(ConfigError::new(
                key,
                "field `temperature` needs a [thermal] table (the model has no temperature)",
            )),
            ProbeField::Conversion if self.reaction.is_none() => Err(ConfigError::new(
                key,
                "field `conversion` needs a [reaction] table (the model has no species)",
            )),
            _ => Ok(field),
        }
    }
}

/// `qoi[i].stat`: `mean`, `min` or `max`.
fn probe_stat(i: usize, name: &str) -> Result<ProbeStat, ConfigError> {
    ProbeStat::from_config(format!("qoi[{i}].stat"), name)
}

impl FlowConfig {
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
                | QoiConfig::BoundaryHeatFlux { tag: t, .. }
                | QoiConfig::Boundary { tag: t, .. }
                | QoiConfig::BoundaryHeat { tag: Some(t), .. } => tag(format!("qoi[{i}].tag"), t)?,
                QoiConfig::HeatStored { .. }
                | QoiConfig::ReactionHeat { .. }
                | QoiConfig::BoundaryHeat { tag: None, .. }
                | QoiConfig::SourceHeat { .. } => {}
                QoiConfig::PointPressure { point, .. } | QoiConfig::Point { point, .. } => {
                    if point.len() != mesh.dim {
                        return Err(ConfigError::new(
                            format!("qoi[{i}].point"),
                            format!("needs {} coordinates, got {}", mesh.dim, point.len()),
                        ));
                    }
                }
                QoiConfig::Region {
                    region: Some(name), ..
                } => {
                    if mesh.region_id(name).is_none() {
                        return Err(ConfigError::new(
                            format!("qoi[{i}].region"),
                            format!(
                                "the mesh has no region `{name}` (regions: {})",
                                mesh.region_names.join(", ")
                            ),
                        ));
                    }
                }
                QoiConfig::Region { region: None, .. } => {}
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
