//! Quantities of interest: resolved once at construction, evaluated after each window.

use crate::config::{QoiConfig, MAX_TEMPERATURE, MEAN_CONVERSION, MEAN_PERMEABILITY};
use crate::model::boundary_integrals;
use crate::{ConfigError, FlowError, FlowModel};
use mesh::{Mesh, PointLocator};
use proto::QoiValue;

/// A configured QoI with its precomputed data.
#[derive(Debug, Clone)]
pub(crate) enum QoiPlan {
    BoundaryFlux {
        name: String,
        tag: String,
    },
    PointPressure {
        name: String,
        weights: Vec<(u32, f64)>,
    },
    BoundaryMeanPressure {
        name: String,
        /// `(node, ∫ N_i dΓ / |Γ|)`.
        weights: Vec<(usize, f64)>,
    },
    BoundaryHeatFlux {
        name: String,
        tag: String,
    },
}

pub(crate) fn plan(mesh: &Mesh, qois: &[QoiConfig]) -> Result<Vec<QoiPlan>, FlowError> {
    let mut locator = None;
    let mut plans = Vec::with_capacity(qois.len());
    for (i, q) in qois.iter().enumerate() {
        plans.push(match q {
            QoiConfig::BoundaryFlux { name, tag } => QoiPlan::BoundaryFlux {
                name: name.clone(),
                tag: tag.clone(),
            },
            QoiConfig::BoundaryHeatFlux { name, tag } => QoiPlan::BoundaryHeatFlux {
                name: name.clone(),
                tag: tag.clone(),
            },
            QoiConfig::PointPressure { name, point } => {
                let loc = locator.get_or_insert_with(|| PointLocator::new(mesh));
                let Some((_, weights)) = loc.interpolation_weights(point) else {
                    return Err(ConfigError::new(
                        format!("qoi[{i}].point"),
                        format!("point {point:?} is outside the mesh"),
                    )
                    .into());
                };
                QoiPlan::PointPressure {
                    name: name.clone(),
                    weights,
                }
            }
            QoiConfig::BoundaryMeanPressure { name, tag } => {
                let (load, measure, _) = boundary_integrals(mesh, tag).ok_or_else(|| {
                    ConfigError::new(
                        format!("qoi[{i}].tag"),
                        format!("the mesh has no boundary `{tag}`"),
                    )
                })?;
                QoiPlan::BoundaryMeanPressure {
                    name: name.clone(),
                    weights: load.into_iter().map(|(n, w)| (n, w / measure)).collect(),
                }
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

pub(crate) fn evaluate(model: &FlowModel, plans: &[QoiPlan]) -> Vec<QoiValue> {
    let mesh = model.mesh();
    let p = model.pressure();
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
            QoiPlan::PointPressure { name, weights } => QoiValue::new(
                name.clone(),
                "Pa",
                weights.iter().map(|&(n, w)| w * p[n as usize]).sum(),
            ),
            QoiPlan::BoundaryMeanPressure { name, weights } => QoiValue::new(
                name.clone(),
                "Pa",
                weights.iter().map(|&(n, w)| w * p[n]).sum(),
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
