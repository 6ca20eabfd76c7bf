//! Quantities of interest: resolved once at construction, evaluated after each window.

use crate::config::{QoiConfig, MEAN_PERMEABILITY};
use crate::{ConfigError, FlowError, FlowModel, Qoi};
use mesh::{Mesh, PointLocator};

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
        tag: String,
        length: f64,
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
                let length = mesh.boundary_measure(tag).ok_or_else(|| {
                    ConfigError::new(
                        format!("qoi[{i}].tag"),
                        format!("the mesh has no boundary `{tag}`"),
                    )
                })?;
                QoiPlan::BoundaryMeanPressure {
                    name: name.clone(),
                    tag: tag.clone(),
                    length,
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

pub(crate) fn evaluate(model: &FlowModel, plans: &[QoiPlan]) -> Vec<Qoi> {
    let mesh = model.mesh();
    let p = model.pressure();
    let mut out = Vec::with_capacity(plans.len() + 1);
    for plan in plans {
        out.push(match plan {
            QoiPlan::BoundaryFlux { name, tag } => Qoi {
                name: name.clone(),
                unit: flux_unit(mesh.dim).into(),
                value: model.boundary_flux(tag).unwrap_or(0.0),
            },
            QoiPlan::PointPressure { name, weights } => Qoi {
                name: name.clone(),
                unit: "Pa".into(),
                value: weights.iter().map(|&(n, w)| w * p[n as usize]).sum(),
            },
            QoiPlan::BoundaryMeanPressure { name, tag, length } => {
                let integral: f64 = mesh
                    .boundary(tag)
                    .map(|b| {
                        b.facets
                            .chunks_exact(2)
                            .map(|f| {
                                mesh.facet_measure(f) * 0.5 * (p[f[0] as usize] + p[f[1] as usize])
                            })
                            .sum()
                    })
                    .unwrap_or(0.0);
                Qoi {
                    name: name.clone(),
                    unit: "Pa".into(),
                    value: integral / length,
                }
            }
        });
    }
    out.push(Qoi {
        name: MEAN_PERMEABILITY.into(),
        unit: "m^2".into(),
        value: model.mean_permeability(),
    });
    out
}
