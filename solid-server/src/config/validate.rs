//! [`SolidConfig::validate`] and the per-table checks it runs, with config-check's
//! helpers; every error names its key relative to `[solid]`.

use super::*;
use config_check::{finite, in_range, interval, positive};
use std::collections::HashSet;

fn region(key: &str, r: &RegionConfig, dim: usize) -> Result<(), ConfigError> {
    interval(key, r.x, true)?;
    interval(key, r.y, true)?;
    if let Some(z) = r.z {
        // dim 0: a Gmsh mesh, not loaded yet. A 2D model refuses `z` in a boundary
        // region; in block, notch and QoI regions a 2D model ignores it.
        if dim == 2 {
            return Err(ConfigError::new(key, "`z` is only allowed in 3D"));
        }
        interval(key, z, true)?;
    }
    if let Some(r) = r.r {
        if dim == 2 {
            return Err(ConfigError::new(
                key,
                "`r` (distance from the z axis) is only allowed in 3D",
            ));
        }
        interval(key, r, true)?;
        if r[0] < 0.0 {
            return Err(ConfigError::new(
                key,
                format!("`r` starts at {} m: a distance is ≥ 0", r[0]),
            ));
        }
    }
    Ok(())
}

impl MaterialConfig {
    fn validate(&self, key: &str, dim: usize) -> Result<(), ConfigError> {
        let k = |s: &str| format!("{key}.{s}");
        positive(&k("density"), self.density)?;
        positive(&k("bulk_modulus"), self.bulk_modulus)?;
        positive(&k("shear_modulus"), self.shear_modulus)?;
        in_range(&k("biot_coefficient"), self.biot_coefficient, 0.0, 1.0)?;
        finite(&k("thermal_expansion"), self.thermal_expansion)?;
        match self.reference_temperature {
            Some(t) => positive(&k("reference_temperature"), t)?,
            None if self.thermal_expansion != 0.0 => return Err(ConfigError::new(
                k("reference_temperature"),
                "is required with a non-zero `thermal_expansion` (the stress-free temperature, K)",
            )),
            None => {}
        }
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
                m.validate().map_err(|e| e.within("mesh"))?;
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
                (Some(r), None) => region(&key("region"), r, dim)?,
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
        if it.max_break_rounds == Some(0) {
            return Err(ConfigError::new(
                "integrator.max_break_rounds",
                "must be at least 1",
            ));
        }
        if let Some(t) = it.break_tolerance {
            positive("integrator.break_tolerance", t)?;
        }
        if let Some(t) = it.tolerance {
            positive("integrator.tolerance", t)?;
        }
        if let Some(w) = it.dynamic_below {
            positive("integrator.dynamic_below", w)?;
            if it.kind == IntegratorKind::Verlet {
                return Err(ConfigError::new(
                    "integrator.dynamic_below",
                    "switches quasi-static load steps to dynamics: only with `kind = \"adr\"` or `\"newton\"`",
                ));
            }
        }
        if it.lagged_breaking {
            if it.kind == IntegratorKind::Verlet {
                return Err(ConfigError::new(
                    "integrator.lagged_breaking",
                    "is for quasi-static load steps: only with `kind = \"adr\"` or `\"newton\"`",
                ));
            }
            if it.max_break_rounds.is_some() || it.break_tolerance.is_some() {
                return Err(ConfigError::new(
                    "integrator.lagged_breaking",
                    "breaks once at the window's start: `max_break_rounds` and `break_tolerance` do not apply",
                ));
            }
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

        if !self.crack_path.is_empty() && self.integrator.kind == IntegratorKind::Verlet {
            return Err(ConfigError::new(
                "crack_path[0]",
                "restricts the breaking of quasi-static load steps: only with `integrator.kind = \"adr\"` or `\"newton\"`",
            ));
        }
        let segments = self
            .notch
            .iter()
            .enumerate()
            .map(|(i, n)| (format!("notch[{i}]"), n))
            .chain(
                self.crack_path
                    .iter()
                    .enumerate()
                    .map(|(i, n)| (format!("crack_path[{i}]"), n)),
            );
        for (key, n) in segments {
            if dim == 3 {
                return Err(ConfigError::new(key, "notches and crack paths are 2D only"));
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
                (Some(r), None) => region(&key("region"), r, dim)?,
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
                BoundaryKind::Roller
                    | BoundaryKind::Displacement
                    | BoundaryKind::Velocity
                    | BoundaryKind::RigidPlate
            );
            let allowed: &[&str] = match b.kind {
                BoundaryKind::Fixed | BoundaryKind::Hold => &[],
                BoundaryKind::Roller => &["component"],
                BoundaryKind::Displacement => &["component", "value", "rate", "table"],
                BoundaryKind::Velocity => &["component", "rate", "table"],
                BoundaryKind::BodyForce | BoundaryKind::InitialVelocity => &["vector"],
                BoundaryKind::Traction => &["component", "value", "table", "vector"],
                BoundaryKind::Pressure => &["value", "table", "normal"],
                BoundaryKind::RigidPlate => &["component", "value", "table"],
            };
            for (k, present) in [
                ("component", b.component.is_some()),
                ("value", b.value.is_some()),
                ("rate", b.rate.is_some()),
                ("table", b.table.is_some()),
                ("vector", b.vector.is_some()),
                ("normal", b.normal.is_some()),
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
                // dim 0: a Gmsh mesh, not loaded yet; the model checks the length.
                let len_ok = |n: usize| if dim == 0 { n == 2 || n == 3 } else { n == dim };
                match &b.vector {
                    Some(v) if len_ok(v.len()) && v.iter().all(|x| x.is_finite()) => {}
                    _ => {
                        let dims = if dim == 0 {
                            "2 or 3".to_string()
                        } else {
                            dim.to_string()
                        };
                        return Err(ConfigError::new(
                            key("vector"),
                            format!("needs {dims} finite values"),
                        ));
                    }
                }
            }
            if matches!(b.kind, BoundaryKind::Traction | BoundaryKind::Pressure) {
                load_magnitude(i, b, dim)?;
            }
            if b.pore_pressure_of.is_some() && b.kind != BoundaryKind::Pressure {
                return Err(ConfigError::new(
                    key("pore_pressure_of"),
                    "only a `pressure` boundary reads it",
                ));
            }
            if b.kind == BoundaryKind::RigidPlate && crate::plate::force(b).is_none() {
                return Err(ConfigError::new(key("value"), crate::plate::MISSING_FORCE));
            }
            if b.kind == BoundaryKind::RigidPlate && self.integrator.kind == IntegratorKind::Newton
            {
                return Err(ConfigError::new(
                    key("kind"),
                    "rigid plates move with a density (Verlet, ADR): not with `integrator.kind = \"newton\"`",
                ));
            }
        }

        for (i, q) in self.qoi.iter().enumerate() {
            let key = |k: &str| format!("qoi[{i}].{k}");
            let probe = q.kind.named();
            // Keys a kind does not read are refused rather than ignored.
            let allowed: &[&str] = match q.kind {
                QoiKind::CrackLength => &["from", "threshold"],
                QoiKind::CrackCount => &["threshold"],
                QoiKind::Fragments => &["block", "min_particles"],
                QoiKind::Point => &["field", "point"],
                QoiKind::Region => &["field", "stat", "region"],
                QoiKind::Reaction => &["boundary", "component"],
                QoiKind::Strain => &["component", "region_a", "region_b"],
            };
            for (k, present) in [
                ("from", q.from.is_some()),
                ("threshold", q.threshold.is_some()),
                ("field", q.field.is_some()),
                ("point", q.point.is_some()),
                ("stat", q.stat.is_some()),
                ("region", q.region.is_some()),
                ("boundary", q.boundary.is_some()),
                ("component", q.component.is_some()),
                ("region_a", q.region_a.is_some()),
                ("region_b", q.region_b.is_some()),
                ("block", q.block.is_some()),
                ("min_particles", q.min_particles.is_some()),
            ] {
                if present && !allowed.contains(&k) {
                    return Err(ConfigError::new(
                        key(k),
                        format!("not used by kind = \"{}\"", q.kind.name()),
                    ));
                }
            }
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
                QoiKind::CrackCount => {}
                QoiKind::Fragments => {
                    if q.min_particles.is_some_and(|n| n < 2) {
                        return Err(ConfigError::new(
                            key("min_particles"),
                            "must be at least 2 (a fragment of one particle is a loose particle)",
                        ));
                    }
                    if let Some(b) = &q.block {
                        if b != "default" && !self.block.iter().any(|k| &k.name == b) {
                            return Err(ConfigError::new(
                                key("block"),
                                format!("no block named `{b}` (a [[block]] name or \"default\")"),
                            ));
                        }
                    }
                }
                QoiKind::Point => {
                    probe_field(i, q.field.as_deref(), dim)?;
                    match &q.point {
                        Some(p)
                            if (dim == 0 || p.len() == dim) && p.iter().all(|x| x.is_finite()) => {}
                        _ => {
                            return Err(ConfigError::new(
                                key("point"),
                                format!(
                                    "a point probe needs `point` with {} finite values",
                                    if dim == 0 {
                                        "`dim`".to_string()
                                    } else {
                                        dim.to_string()
                                    }
                                ),
                            ))
                        }
                    }
                }
                QoiKind::Region => {
                    probe_field(i, q.field.as_deref(), dim)?;
                    probe_stat(i, q.stat.as_deref())?;
                    if let Some(r) = &q.region {
                        region(&key("region"), r, dim)?;
                    }
                }
                QoiKind::Reaction => {
                    match q.boundary.as_deref() {
                        Some(b) if self.boundary.iter().any(|c| c.name == b) => {}
                        Some(b) => {
                            return Err(ConfigError::new(
                                key("boundary"),
                                format!("no [[boundary]] is named `{b}`"),
                            ))
                        }
                        None => {
                            return Err(ConfigError::new(
                                key("boundary"),
                                "a reaction needs `boundary`, the name of a [[boundary]]",
                            ))
                        }
                    }
                    qoi_component(i, q.component, dim)?;
                }
                QoiKind::Strain => {
                    qoi_component(i, q.component, dim)?;
                    for (k, r) in [("region_a", &q.region_a), ("region_b", &q.region_b)] {
                        match r {
                            Some(r) => region(&key(k), r, dim)?,
                            None => {
                                return Err(ConfigError::new(
                                    key(k),
                                    "a strain needs the two gauge boxes `region_a` and `region_b`",
                                ))
                            }
                        }
                    }
                }
            }
            if let Some(t) = q.threshold {
                if !(0.0..=1.0).contains(&t) {
                    return Err(ConfigError::new(key("threshold"), "must be in [0, 1]"));
                }
            }
            if probe {
                let name = match q.name.as_deref().map(str::trim) {
                    Some(n) if !n.is_empty() => n,
                    _ => {
                        return Err(ConfigError::new(
                            key("name"),
                            format!(
                                "kind = \"{}\" needs a non-empty `name` (its QoI column)",
                                q.kind.name()
                            ),
                        ))
                    }
                };
                if BUILTIN_QOIS.contains(&name) {
                    return Err(ConfigError::new(
                        key("name"),
                        format!("`{name}` is reserved (reported automatically)"),
                    ));
                }
            }
            // A probe's name is unique among every QoI name (the other kinds keep what
            // they always allowed among themselves).
            let names = q.names();
            let earlier = self.qoi[..i].iter().enumerate().find_map(|(j, o)| {
                if !probe && !o.kind.named() {
                    return None;
                }
                let on = o.names();
                names
                    .iter()
                    .find(|n| on.contains(*n))
                    .map(|n| (j, n.clone()))
            });
            if let Some((j, n)) = earlier {
                return Err(ConfigError::new(
                    key("name"),
                    format!("`{n}` is already used by qoi[{j}]"),
                ));
            }
        }
        Ok(())
    }
}

/// `qoi[i].component` of a reaction or strain: given, and `z` only in 3D (`dim` 0: not
/// known yet).
fn qoi_component(i: usize, c: Option<Component>, dim: usize) -> Result<usize, ConfigError> {
    let key = format!("qoi[{i}].component");
    match c {
        None => Err(ConfigError::new(key, "required (\"x\", \"y\" or \"z\")")),
        Some(Component::Z) if dim != 0 && dim < 3 => Err(ConfigError::new(key, "`z` is 3D only")),
        Some(c) => Ok(c.index()),
    }
}

/// The magnitude keys of a `traction` / `pressure` boundary i (their finiteness, the
/// table's order and the keys other kinds use are checked before): a traction takes
/// `vector` (Pa, `dim` finite values) or `component` with `value` or `table`; a pressure
/// takes `value` or `table`. `dim` 0 (a gmsh mesh, not loaded yet) takes 2 or 3 values
/// (the model checks them against the mesh).
fn load_magnitude(i: usize, b: &BoundaryConfig, dim: usize) -> Result<(), ConfigError> {
    let key = |k: &str| format!("boundary[{i}].{k}");
    let scalar = b.value.is_some() || b.table.is_some();
    let len_ok = |n: usize| if dim == 0 { n == 2 || n == 3 } else { n == dim };
    let dims = if dim == 0 {
        "`dim`".to_string()
    } else {
        dim.to_string()
    };
    match b.kind {
        BoundaryKind::Traction => match &b.vector {
            Some(_) if scalar || b.component.is_some() => Err(ConfigError::new(
                key("vector"),
                "give either `vector` or `component` with `value` or `table`",
            )),
            Some(v) if !len_ok(v.len()) || v.iter().any(|x| !x.is_finite()) => Err(
                ConfigError::new(key("vector"), format!("needs {dims} finite values (Pa)")),
            ),
            Some(_) => Ok(()),
            None if !scalar => Err(ConfigError::new(
                key("vector"),
                format!(
                    "a traction needs `vector` (Pa, {dims} values), or `component` with `value` \
                     (Pa) or `table` [[t, Pa], ...]"
                ),
            )),
            None => match b.component {
                None => Err(ConfigError::new(
                    key("component"),
                    "required with `value` or `table` (\"x\", \"y\" or \"z\")",
                )),
                Some(c) if dim != 0 && c.index() >= dim => {
                    Err(ConfigError::new(key("component"), "`z` is 3D only"))
                }
                Some(_) => Ok(()),
            },
        },
        _ if scalar && b.pore_pressure_of.is_some() => Err(ConfigError::new(
            key("pore_pressure_of"),
            "give either `pore_pressure_of` or `value` / `table`",
        )),
        _ if !scalar && b.pore_pressure_of.is_none() => Err(ConfigError::new(
            key("value"),
            "a pressure needs `value` (Pa), `table` [[t, Pa], ...] or `pore_pressure_of`",
        )),
        _ => match &b.pore_pressure_of {
            Some(r) => region(&key("pore_pressure_of"), r, dim),
            None => Ok(()),
        },
    }
}

/// `qoi[i].field` of a probe: given, known, and present in `dim` (0: not known yet).
pub(crate) fn probe_field(
    i: usize,
    name: Option<&str>,
    dim: usize,
) -> Result<ProbeField, ConfigError> {
    let key = format!("qoi[{i}].field");
    let expected = || ProbeField::NAMES.join(", ");
    let name = name.ok_or_else(|| {
        ConfigError::new(
            &key,
            format!("a probe needs `field`, one of {}", expected()),
        )
    })?;
    let field = config_check::one_of(&key, "field", name, &ProbeField::NAMES, &ProbeField::ALL)?;
    if dim != 0 && dim < field.min_dim() {
        return Err(ConfigError::new(
            key,
            format!("field `{name}` needs a 3D model, this one is {dim}D"),
        ));
    }
    Ok(field)
}

/// `qoi[i].stat` of a region probe: `mean`, `min` or `max`.
pub(crate) fn probe_stat(i: usize, name: Option<&str>) -> Result<ProbeStat, ConfigError> {
    let key = format!("qoi[{i}].stat");
    let expected = ProbeStat::NAMES.join(", ");
    let name = name.ok_or_else(|| {
        ConfigError::new(
            &key,
            format!("a region probe needs `stat`, one of {expected}"),
        )
    })?;
    ProbeStat::from_config(key, name)
}
