//! Quantities of interest: resolved once at construction, evaluated after each window.
//!
//! Every QoI that reads a field (`point_pressure`, `boundary_mean_pressure` and the probes
//! `point`, `region`, `boundary`) is planned as a [`Reduce`] over the entities the field
//! lives on (nodes, or cells for the permeability): a fixed linear combination (shape
//! function weights at a point, normalised cell or facet integrals of the shape functions
//! for a mean, one cell with weight 1), or the min / max over a fixed set of entities.
//! Everything that needs the mesh (point location, regions, facet → cell) is done here,
//! once, so evaluation is a few sums.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use crate::config::{
    ProbeField, ProbeStat, QoiConfig, MAX_TEMPERATURE, MEAN_CONVERSION, MEAN_PERMEABILITY,
};
use crate::model::boundary_integrals;
use crate::{ConfigError, FlowError, FlowModel};
use mesh::{shape, Mesh, PointLocator, MAX_DIM, MAX_NODES_PER_CELL};
use proto::{Location, QoiValue};

/// A configured QoI with its precomputed data.
#[derive(Debug, Clone)]
pub(crate) enum QoiPlan {
    BoundaryFlux {
        name: String,
        tag: String,
    },
    BoundaryHeatFlux {
        name: String,
        tag: String,
    },
    /// A term of the energy budget, cumulative since t = 0 (see `energy`).
    Heat {
        name: String,
        term: HeatTerm,
    },
    /// A field reduced over fixed entities (`point_pressure`, `boundary_mean_pressure`,
    /// `point`, `region`, `boundary`).
    Probe {
        name: String,
        field: ProbeField,
        reduce: Reduce,
    },
}

/// A term of the energy budget (`heat_stored`, `reaction_heat`, `boundary_heat`,
/// `source_heat`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum HeatTerm {
    Stored,
    Reaction,
    /// Through one boundary tag, or all.
    Boundary(Option<String>),
    Source,
}

/// How a probe reduces its field; indices are nodes or cells, as the field's location.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Reduce {
    /// `Σ w_k u[i_k]`.
    Weighted(Vec<(usize, f64)>),
    /// `min_k u[i_k]` (sorted, unique indices).
    Min(Vec<usize>),
    /// `max_k u[i_k]` (sorted, unique indices).
    Max(Vec<usize>),
}

impl Reduce {
    fn apply(&self, u: impl Fn(usize) -> f64) -> f64 {
        match self {
            Reduce::Weighted(w) => w.iter().map(|&(i, w)| w * u(i)).sum(),
            Reduce::Min(ids) => ids.iter().map(|&i| u(i)).fold(f64::INFINITY, f64::min),
            Reduce::Max(ids) => ids.iter().map(|&i| u(i)).fold(f64::NEG_INFINITY, f64::max),
        }
    }

    /// Min or max over `ids` (sorted and deduplicated here).
    fn extreme(stat: ProbeStat, ids: impl IntoIterator<Item = usize>) -> Reduce {
        let ids: Vec<usize> = ids
            .into_iter()
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        match stat {
            ProbeStat::Min => Reduce::Min(ids),
            _ => Reduce::Max(ids),
        }
    }
}

/// `(entity, weight)` pairs accumulated in a map, normalised to sum 1.
fn normalised(acc: BTreeMap<usize, f64>) -> Vec<(usize, f64)> {
    let total: f64 = acc.values().sum();
    acc.into_iter().map(|(i, w)| (i, w / total)).collect()
}

/// `∫ N_a dV` over cell `c` for its `npc` nodes (the cell quadrature, exact for the
/// straight-sided cells of a mesh), added into `acc` by node.
fn add_cell_node_integrals(mesh: &Mesh, c: usize, acc: &mut BTreeMap<usize, f64>) {
    let kind = mesh.kind;
    let mut coords = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
    let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
    let mut n = [0.0; MAX_NODES_PER_CELL];
    let mut load = [0.0; MAX_NODES_PER_CELL];
    mesh.cell_coords(c, &mut coords);
    for (xi, w) in shape::quadrature(kind) {
        let det = shape::physical_gradients(kind, &coords, xi, &mut g);
        shape::values(kind, xi, &mut n);
        for (l, &na) in load.iter_mut().zip(&n[..kind.nodes_per_cell()]) {
            *l += w * det * na;
        }
    }
    for (&node, &l) in mesh.cell_nodes(c).iter().zip(&load) {
        *acc.entry(node as usize).or_insert(0.0) += l;
    }
}

/// The facets of boundary `tag` as `(cell the facet belongs to, facet measure)`, in the
/// boundary's facet order. `None` if the mesh has no such boundary.
fn boundary_facet_cells(mesh: &Mesh, tag: &str) -> Option<Vec<(usize, f64)>> {
    let b = mesh.boundary(tag)?;
    let npf = mesh.kind.nodes_per_facet();
    let key = |f: &[u32]| {
        let mut k = [u32::MAX; 4];
        k[..f.len()].copy_from_slice(f);
        k.sort_unstable();
        k
    };
    let mut on = vec![false; mesh.num_nodes()];
    for &n in &b.facets {
        on[n as usize] = true;
    }
    // Cell facets whose nodes all lie on the boundary; the first cell wins (a boundary facet
    // belongs to one cell anyway).
    let mut owner: HashMap<[u32; 4], usize> = HashMap::new();
    let mut f = [0u32; 4];
    for c in 0..mesh.num_cells() {
        let nodes = mesh.cell_nodes(c);
        for lf in mesh.kind.local_facets() {
            if lf.iter().all(|&i| on[nodes[i] as usize]) {
                for (k, &i) in lf.iter().enumerate() {
                    f[k] = nodes[i];
                }
                owner.entry(key(&f[..npf])).or_insert(c);
            }
        }
    }
    // `Mesh::new` checked that every boundary facet is a cell facet.
    Some(
        b.facets
            .chunks_exact(npf)
            .filter_map(|f| Some((*owner.get(&key(f))?, mesh.facet_measure(f))))
            .collect(),
    )
}

fn outside(i: usize, point: &[f64]) -> FlowError {
    ConfigError::new(
        format!("qoi[{i}].point"),
        format!("point {point:?} is outside the mesh"),
    )
    .into()
}

/// A `point` probe (and `point_pressure`): shape-function weights for a nodal field, the
/// containing cell for a cell field.
fn plan_point(
    locator: &PointLocator,
    i: usize,
    field: ProbeField,
    point: &[f64],
) -> Result<Reduce, FlowError> {
    Ok(match field.location() {
        Location::Cells => {
            let (c, _) = locator.locate(point).ok_or_else(|| outside(i, point))?;
            Reduce::Weighted(vec![(c, 1.0)])
        }
        _ => {
            let (_, w) = locator
                .interpolation_weights(point)
                .ok_or_else(|| outside(i, point))?;
            Reduce::Weighted(w.into_iter().map(|(n, w)| (n as usize, w)).collect())
        }
    })
}

/// A `region` probe over the cells of `region` (all cells without one).
fn plan_region(
    mesh: &Mesh,
    i: usize,
    field: ProbeField,
    stat: ProbeStat,
    region: Option<&str>,
) -> Result<Reduce, FlowError> {
    let cells: Vec<usize> = match region {
        None => (0..mesh.num_cells()).collect(),
        Some(name) => {
            let id = mesh.region_id(name).ok_or_else(|| {
                ConfigError::new(
                    format!("qoi[{i}].region"),
                    format!(
                        "the mesh has no region `{name}` (regions: {})",
                        mesh.region_names.join(", ")
                    ),
                )
            })?;
            (0..mesh.num_cells())
                .filter(|&c| mesh.cell_region(c) == id)
                .collect()
        }
    };
    if cells.is_empty() {
        return Err(ConfigError::new(
            format!("qoi[{i}].region"),
            format!(
                "region `{}` has no cells: nothing to take the {} of",
                region.unwrap_or_default(),
                stat.name()
            ),
        )
        .into());
    }
    Ok(match (stat, field.location()) {
        (ProbeStat::Mean, Location::Cells) => Reduce::Weighted(normalised(
            cells.iter().map(|&c| (c, mesh.cell_volume(c))).collect(),
        )),
        (ProbeStat::Mean, _) => {
            let mut acc = BTreeMap::new();
            for &c in &cells {
                add_cell_node_integrals(mesh, c, &mut acc);
            }
            Reduce::Weighted(normalised(acc))
        }
        (_, Location::Cells) => Reduce::extreme(stat, cells),
        (_, _) => Reduce::extreme(
            stat,
            cells
                .iter()
                .flat_map(|&c| mesh.cell_nodes(c).iter().map(|&n| n as usize)),
        ),
    })
}

/// A `boundary` probe (and `boundary_mean_pressure`) over boundary `tag`.
fn plan_boundary(
    mesh: &Mesh,
    i: usize,
    field: ProbeField,
    stat: ProbeStat,
    tag: &str,
) -> Result<Reduce, FlowError> {
    let no_boundary = || {
        FlowError::from(ConfigError::new(
            format!("qoi[{i}].tag"),
            format!("the mesh has no boundary `{tag}`"),
        ))
    };
    let (load, measure, _) = boundary_integrals(mesh, tag).ok_or_else(no_boundary)?;
    if load.is_empty() || !(measure > 0.0) {
        return Err(ConfigError::new(
            format!("qoi[{i}].tag"),
            format!(
                "boundary `{tag}` has no facets: nothing to take the {} of",
                stat.name()
            ),
        )
        .into());
    }
    Ok(match (stat, field.location()) {
        (ProbeStat::Mean, Location::Cells) => {
            let mut acc = BTreeMap::new();
            for (c, m) in boundary_facet_cells(mesh, tag).ok_or_else(no_boundary)? {
                *acc.entry(c).or_insert(0.0) += m;
            }
            Reduce::Weighted(normalised(acc))
        }
        // As `boundary_mean_pressure` always did: `∫ N_i dΓ / |Γ|`.
        (ProbeStat::Mean, _) => {
            Reduce::Weighted(load.into_iter().map(|(n, w)| (n, w / measure)).collect())
        }
        (_, Location::Cells) => Reduce::extreme(
            stat,
            boundary_facet_cells(mesh, tag)
                .ok_or_else(no_boundary)?
                .into_iter()
                .map(|(c, _)| c),
        ),
        (_, _) => Reduce::extreme(stat, load.into_iter().map(|(n, _)| n)),
    })
}

/// Parses a probe's field and stat strings, already checked by `FlowConfig::validate`
/// (refused again here, naming the key, for a config that skipped it).
fn field_of(i: usize, name: &str) -> Result<ProbeField, FlowError> {
    let key = format!("qoi[{i}].field");
    Ok(config_check::one_of(
        key,
        "field",
        name,
        &ProbeField::NAMES,
        &ProbeField::ALL,
    )?)
}

fn stat_of(i: usize, name: &str) -> Result<ProbeStat, FlowError> {
    Ok(ProbeStat::from_config(format!("qoi[{i}].stat"), name)?)
}

fn heat(name: &str, term: HeatTerm) -> QoiPlan {
    QoiPlan::Heat {
        name: name.to_string(),
        term,
    }
}

pub(crate) fn plan(mesh: &Mesh, qois: &[QoiConfig]) -> Result<Vec<QoiPlan>, FlowError> {
    let mut locator = None;
    let mut plans = Vec::with_capacity(qois.len());
    for (i, q) in qois.iter().enumerate() {
        let probe = |field, reduce| QoiPlan::Probe {
            name: q.name().to_string(),
            field,
            reduce,
        };
        plans.push(match q {
            QoiConfig::BoundaryFlux { name, tag } => QoiPlan::BoundaryFlux {
                name: name.clone(),
                tag: tag.clone(),
            },
            QoiConfig::BoundaryHeatFlux { name, tag } => QoiPlan::BoundaryHeatFlux {
                name: name.clone(),
                tag: tag.clone(),
            },
            QoiConfig::HeatStored { name } => heat(name, HeatTerm::Stored),
            QoiConfig::ReactionHeat { name } => heat(name, HeatTerm::Reaction),
            QoiConfig::BoundaryHeat { name, tag } => heat(name, HeatTerm::Boundary(tag.clone())),
            QoiConfig::SourceHeat { name } => heat(name, HeatTerm::Source),
            QoiConfig::PointPressure { point, .. } => {
                let loc = locator.get_or_insert_with(|| PointLocator::new(mesh));
                probe(
                    ProbeField::Pressure,
                    plan_point(loc, i, ProbeField::Pressure, point)?,
                )
            }
            QoiConfig::Point { field, point, .. } => {
                let field = field_of(i, field)?;
                let loc = locator.get_or_insert_with(|| PointLocator::new(mesh));
                probe(field, plan_point(loc, i, field, point)?)
            }
            QoiConfig::BoundaryMeanPressure { tag, .. } => probe(
                ProbeField::Pressure,
                plan_boundary(mesh, i, ProbeField::Pressure, ProbeStat::Mean, tag)?,
            ),
            QoiConfig::Region {
                field,
                stat,
                region,
                ..
            } => {
                let field = field_of(i, field)?;
                let stat = stat_of(i, stat)?;
                probe(field, plan_region(mesh, i, field, stat, region.as_deref())?)
            }
            QoiConfig::Boundary {
                field, stat, tag, ..
            } => {
                let field = field_of(i, field)?;
                let stat = stat_of(i, stat)?;
                probe(field, plan_boundary(mesh, i, field, stat, tag)?)
            }
        });
    }
    Ok(plans)
}

fn flux_unit(dim: usize) -> &'static str {
    if dim == 2 {
        "m^2/s"
    } else {
        "m^3/s"
    }
}

/// The value of probe field `field` of `model` at entity `i` (node or cell). A field the
/// model does not have (refused by the config checks) reads NaN.
fn probe_value(model: &FlowModel, field: ProbeField, reduce: &Reduce) -> f64 {
    match field {
        ProbeField::Pressure => reduce.apply(|i| model.pressure()[i]),
        ProbeField::Permeability => reduce.apply(|i| model.permeability()[i]),
        ProbeField::Temperature => match model.temperature() {
            Some(t) => reduce.apply(|i| t[i]),
            None => f64::NAN,
        },
        ProbeField::Conversion => match model.mass_fraction() {
            Some(x) => reduce.apply(|i| 1.0 - x[i]),
            None => f64::NAN,
        },
    }
}

/// A term of the energy budget; NaN without `[thermal]` (refused by the config checks).
fn heat_value(model: &FlowModel, term: &HeatTerm) -> f64 {
    let budget = model.heat_budget();
    match term {
        HeatTerm::Stored => model.heat_stored(),
        HeatTerm::Reaction => budget.map(|b| b.reaction),
        HeatTerm::Boundary(tag) => model.boundary_heat(tag.as_deref()),
        HeatTerm::Source => budget.map(|b| b.source),
    }
    .unwrap_or(f64::NAN)
}

pub(crate) fn evaluate(model: &FlowModel, plans: &[QoiPlan]) -> Vec<QoiValue> {
    let mesh = model.mesh();
    let mut out = Vec::with_capacity(plans.len() + 3);
    for plan in plans {
        out.push(match plan {
            QoiPlan::BoundaryFlux { name, tag } => QoiValue::new(
                name.clone(),
                flux_unit(mesh.dim),
                model.boundary_flux(tag).unwrap_or(0.0),
            ),
            QoiPlan::BoundaryHeatFlux { name, tag } => QoiValue::new(
                name.clone(),
                if mesh.dim == 2 { "W/m" } else { "W" },
                model.boundary_heat_flux(tag).unwrap_or(0.0),
            ),
            QoiPlan::Heat { name, term } => QoiValue::new(
                name.clone(),
                if mesh.dim == 2 { "J/m" } else { "J" },
                heat_value(model, term),
            ),
            QoiPlan::Probe {
                name,
                field,
                reduce,
            } => QoiValue::new(
                name.clone(),
                field.unit(),
                probe_value(model, *field, reduce),
            ),
        });
    }
    out.push(QoiValue::new(
        MEAN_PERMEABILITY,
        "m^2",
        model.mean_permeability(),
    ));
    if let Some(t) = model.temperature() {
        out.push(QoiValue::new(
            MAX_TEMPERATURE,
            "K",
            t.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ));
    }
    if let Some(x) = model.mass_fraction() {
        let (s, v) = x
            .iter()
            .zip(model.lumped_volume())
            .fold((0.0, 0.0), |(s, v), (x, m)| (s + (1.0 - x) * m, v + m));
        out.push(QoiValue::new(MEAN_CONVERSION, "-", s / v));
    }
    out
}

#[cfg(test)]
#[path = "qoi_tests.rs"]
mod tests;
