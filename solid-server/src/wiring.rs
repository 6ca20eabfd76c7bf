//! Glue between the model and the self-contained modules: per-particle critical stretch
//! ([`crate::fracture`], [`crate::random_field`]), configured QoIs ([`crate::fragments`],
//! the `point` / `region` probes, `reaction` and `strain`, resolved on the particles once
//! by [`plan_qois`]). The quasi-static load step is [`crate::load_step`].

use crate::config::validate::{probe_field, probe_stat};
use crate::config::{
    BoundaryConfig, Covariance, MaterialConfig, Plane, ProbeField, ProbeStat, QoiConfig, QoiKind,
    RegionConfig,
};
use crate::error::SolidError;
use crate::model::SolidModel;
use crate::random_field::{bounded, coarse_grid, KlField};
use crate::ConfigError;
use proto::QoiValue;

/// Per-particle critical stretch of one block (pairs (particle, s_c)) and what was
/// derived from the table for the run's summary.
pub(crate) type BlockCriticalStretch = (Vec<(usize, f64)>, Vec<proto::DerivedValue>);

/// Critical stretch of the particles of block `block` (pairs (particle, s_c)):
/// `critical_stretch` as given; `fracture_energy` G0 through
/// [`crate::fracture::critical_stretch_from_energy`] (with the block's K, μ and δ);
/// `random_critical_stretch`: s_c(x) = bounded(g(x), min, max), g the KL field built on a
/// `coarse` cell-centred grid over the bounding box of the block's particles, sampled at
/// the particle positions. A bond uses the smaller end value (see `interface`).
///
/// Also returns what was derived from the table, for the run's summary (names suffixed
/// with `suffix`, e.g. `.caprock` for a named block): `critical_stretch` from a fracture
/// energy; for a random field the retained KL eigenvalues (`kl_eigenvalues`, m^dim: the
/// covariance operator integrates over the block), their number `kl_terms`, the captured
/// variance fraction `kl_captured_variance`, and the min / mean / max of the sampled
/// critical stretch.
#[allow(clippy::too_many_arguments)]
pub(crate) fn critical_stretch(
    key: &str,
    dim: usize,
    plane: Option<Plane>,
    horizon: f64,
    mat: &MaterialConfig,
    positions: &[f64],
    block_ids: &[u32],
    block: u32,
    suffix: &str,
) -> Result<BlockCriticalStretch, SolidError> {
    let derived = |name: &str, unit: &str, values: Vec<f64>| proto::DerivedValue {
        name: format!("{name}{suffix}"),
        unit: unit.to_string(),
        values,
    };
    let members: Vec<usize> = block_ids
        .iter()
        .enumerate()
        .filter(|(_, &b)| b == block)
        .map(|(i, _)| i)
        .collect();
    if let Some(s) = mat.critical_stretch {
        return Ok((members.into_iter().map(|i| (i, s)).collect(), Vec::new()));
    }
    if let Some(g0) = mat.fracture_energy {
        let s = crate::fracture::critical_stretch_from_energy(
            dim,
            plane == Some(Plane::Stress),
            g0,
            mat.bulk_modulus,
            mat.shear_modulus,
            horizon,
        );
        let report = vec![derived("critical_stretch", "-", vec![s])];
        return Ok((members.into_iter().map(|i| (i, s)).collect(), report));
    }
    let r = mat
        .random_critical_stretch
        .as_ref()
        .ok_or_else(|| ConfigError::new(format!("{key}.critical_stretch"), "missing"))?;
    if members.is_empty() {
        return Ok((Vec::new(), Vec::new()));
    }
    let mut lo = vec![f64::INFINITY; dim];
    let mut hi = vec![f64::NEG_INFINITY; dim];
    let mut pts = Vec::with_capacity(members.len() * dim);
    for &i in &members {
        for k in 0..dim {
            let x = positions[i * dim + k];
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
            pts.push(x);
        }
    }
    for k in 0..dim {
        if hi[k] <= lo[k] {
            hi[k] = lo[k] + horizon;
        }
    }
    let (grid, weights) = coarse_grid(&lo, &hi, &r.coarse);
    let cov = match r.covariance {
        Covariance::Exponential => crate::random_field::Covariance::Exponential {
            correlation_length: r.correlation_length,
        },
        Covariance::SquaredExponential => crate::random_field::Covariance::SquaredExponential {
            correlation_length: r.correlation_length,
        },
    };
    let field = KlField::new(
        cov,
        &grid,
        dim,
        &weights,
        r.captured_variance,
        weights.len(),
    )
    .map_err(|e| ConfigError::new(format!("{key}.random_critical_stretch"), e.to_string()))?;
    let g = field.sample(r.seed, &pts);
    let values: Vec<(usize, f64)> = members
        .into_iter()
        .zip(g)
        .map(|(i, g)| (i, bounded(g, r.min, r.max)))
        .collect();
    let (lo, hi, sum) = values.iter().fold(
        (f64::INFINITY, f64::NEG_INFINITY, 0.0),
        |(lo, hi, sum), &(_, s)| (lo.min(s), hi.max(s), sum + s),
    );
    let report = vec![
        derived(
            "kl_eigenvalues",
            &format!("m^{dim}"),
            field.eigenvalues().to_vec(),
        ),
        derived("kl_terms", "-", vec![field.terms() as f64]),
        derived("kl_captured_variance", "-", vec![field.captured()]),
        derived("critical_stretch_min", "-", vec![lo]),
        derived(
            "critical_stretch_mean",
            "-",
            vec![sum / values.len() as f64],
        ),
        derived("critical_stretch_max", "-", vec![hi]),
    ];
    Ok((values, report))
}

/// A configured `[[qoi]]` resolved on the particles at construction.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum QoiPlan {
    /// `crack_length` and `fragments`, evaluated from the config.
    Configured(Box<QoiConfig>),
    /// A `point` or `region` probe.
    Probe {
        name: String,
        field: ProbeField,
        reduce: Reduce,
    },
    /// `reaction`: −Σ_{i ∈ ids} V_i (f_int + b)_i[comp].
    Reaction {
        name: String,
        ids: Vec<usize>,
        comp: usize,
    },
    /// `strain`: (Σ w_b u[comp] − Σ w_a u[comp]) / span (volume fractions w).
    Strain {
        name: String,
        a: Vec<(usize, f64)>,
        b: Vec<(usize, f64)>,
        comp: usize,
        span: f64,
    },
}

/// What a `reaction` QoI needs to find its boundary's particles.
pub(crate) struct BoundarySets<'a> {
    /// The `[[boundary]]` entries.
    pub boundaries: &'a [BoundaryConfig],
    /// Block id per particle.
    pub block_ids: &'a [u32],
    /// Block names by id.
    pub block_names: &'a [String],
}

/// Volume fractions of the particles in box `r` (widened by `tol`); an empty box is an
/// error naming `key`.
fn box_weights(
    key: String,
    r: &RegionConfig,
    dim: usize,
    positions: &[f64],
    volumes: &[f64],
    tol: f64,
) -> Result<Vec<(usize, f64)>, ConfigError> {
    let ids: Vec<usize> = (0..volumes.len())
        .filter(|&j| r.contains(&positions[j * dim..(j + 1) * dim], tol))
        .collect();
    if ids.is_empty() {
        return Err(ConfigError::new(
            key,
            "selects no particle: a gauge box needs particles",
        ));
    }
    let total: f64 = ids.iter().map(|&j| volumes[j]).sum();
    Ok(ids.iter().map(|&j| (j, volumes[j] / total)).collect())
}

/// How a probe reduces its field over particles.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Reduce {
    /// One particle's value.
    At(usize),
    /// `Σ w_k f(i_k)` (volume fractions, summing to 1).
    Weighted(Vec<(usize, f64)>),
    /// Smallest value over the particles (ascending indices).
    Min(Vec<usize>),
    /// Largest value over the particles.
    Max(Vec<usize>),
}

impl Reduce {
    fn apply(&self, f: impl Fn(usize) -> f64) -> f64 {
        match self {
            Reduce::At(i) => f(*i),
            Reduce::Weighted(w) => w.iter().map(|&(i, w)| w * f(i)).sum(),
            Reduce::Min(ids) => ids.iter().map(|&i| f(i)).fold(f64::INFINITY, f64::min),
            Reduce::Max(ids) => ids.iter().map(|&i| f(i)).fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// Resolves the configured QoIs on the particles (reference `positions`, `dim` each, in
/// the model's order, and their `volumes`): a point probe finds its nearest particle (a
/// point farther than `horizon` from every particle is refused), a region probe the
/// particles of its box widened by `tol` (an empty selection is refused), a reaction the
/// particles of its boundary (`sets`), a strain its two gauge boxes (each must select
/// particles, and their mean positions along the component must differ). The keys of the
/// errors are `qoi[i].<key>`.
pub(crate) fn plan_qois(
    qois: &[QoiConfig],
    dim: usize,
    positions: &[f64],
    volumes: &[f64],
    horizon: f64,
    tol: f64,
    sets: &BoundarySets,
) -> Result<Vec<QoiPlan>, ConfigError> {
    let mut plans = Vec::with_capacity(qois.len());
    for (i, q) in qois.iter().enumerate() {
        let key = |k: &str| format!("qoi[{i}].{k}");
        let plan = match q.kind {
            QoiKind::CrackLength | QoiKind::CrackCount | QoiKind::Fragments => {
                QoiPlan::Configured(Box::new(q.clone()))
            }
            QoiKind::Point => {
                let field = probe_field(i, q.field.as_deref(), dim)?;
                let p = q.point.as_deref().unwrap_or_default();
                if p.len() != dim {
                    return Err(ConfigError::new(
                        key("point"),
                        format!("needs {dim} coordinates, got {}", p.len()),
                    ));
                }
                let (best, d2) = positions
                    .chunks_exact(dim)
                    .map(|x| x.iter().zip(p).map(|(x, p)| (x - p) * (x - p)).sum::<f64>())
                    .enumerate()
                    .fold((usize::MAX, f64::INFINITY), |(b, bd), (j, d)| {
                        if d < bd {
                            (j, d)
                        } else {
                            (b, bd)
                        }
                    });
                if best == usize::MAX || d2.sqrt() > horizon {
                    return Err(ConfigError::new(
                        key("point"),
                        format!(
                            "point {p:?} is outside the body: the nearest particle is {} m \
                             away, farther than the horizon {horizon} m",
                            d2.sqrt()
                        ),
                    ));
                }
                QoiPlan::Probe {
                    name: q.name.clone().unwrap_or_default(),
                    field,
                    reduce: Reduce::At(best),
                }
            }
            QoiKind::Region => {
                let field = probe_field(i, q.field.as_deref(), dim)?;
                let stat = probe_stat(i, q.stat.as_deref())?;
                let ids: Vec<usize> = match &q.region {
                    None => (0..volumes.len()).collect(),
                    Some(r) => (0..volumes.len())
                        .filter(|&j| r.contains(&positions[j * dim..(j + 1) * dim], tol))
                        .collect(),
                };
                if ids.is_empty() {
                    return Err(ConfigError::new(
                        key("region"),
                        format!(
                            "selects no particle: nothing to take the {} of",
                            stat.name()
                        ),
                    ));
                }
                let reduce = match stat {
                    ProbeStat::Mean => {
                        let total: f64 = ids.iter().map(|&j| volumes[j]).sum();
                        Reduce::Weighted(ids.iter().map(|&j| (j, volumes[j] / total)).collect())
                    }
                    ProbeStat::Min => Reduce::Min(ids),
                    ProbeStat::Max => Reduce::Max(ids),
                };
                QoiPlan::Probe {
                    name: q.name.clone().unwrap_or_default(),
                    field,
                    reduce,
                }
            }
            QoiKind::Reaction => {
                let comp = component(i, q, dim)?;
                let target = q.boundary.as_deref().unwrap_or_default();
                let bi = sets
                    .boundaries
                    .iter()
                    .position(|b| b.name == target)
                    .ok_or_else(|| {
                        ConfigError::new(
                            key("boundary"),
                            format!("no [[boundary]] is named `{target}`"),
                        )
                    })?;
                let ids = crate::boundary::select(
                    dim,
                    positions,
                    sets.block_ids,
                    sets.block_names,
                    bi,
                    &sets.boundaries[bi],
                    tol,
                )?;
                QoiPlan::Reaction {
                    name: q.name.clone().unwrap_or_default(),
                    ids,
                    comp,
                }
            }
            QoiKind::Strain => {
                let comp = component(i, q, dim)?;
                let mut gauge = Vec::new();
                for (k, r) in [("region_a", &q.region_a), ("region_b", &q.region_b)] {
                    let r = r
                        .as_ref()
                        .ok_or_else(|| ConfigError::new(key(k), "missing"))?;
                    gauge.push(box_weights(key(k), r, dim, positions, volumes, tol)?);
                }
                let mean_x = |w: &[(usize, f64)]| -> f64 {
                    w.iter().map(|&(j, w)| w * positions[j * dim + comp]).sum()
                };
                let (b, a) = (
                    gauge.pop().unwrap_or_default(),
                    gauge.pop().unwrap_or_default(),
                );
                let span = mean_x(&b) - mean_x(&a);
                if span.abs() <= tol {
                    return Err(ConfigError::new(
                        key("region_b"),
                        format!(
                            "its mean position along {} equals that of `region_a`: the gauge \
                             length is zero",
                            ["x", "y", "z"][comp]
                        ),
                    ));
                }
                QoiPlan::Strain {
                    name: q.name.clone().unwrap_or_default(),
                    a,
                    b,
                    comp,
                    span,
                }
            }
        };
        plans.push(plan);
    }
    Ok(plans)
}

/// `qoi[i].component` as an index, present in `dim`.
fn component(i: usize, q: &QoiConfig, dim: usize) -> Result<usize, ConfigError> {
    match q.component {
        Some(c) if c.index() < dim => Ok(c.index()),
        Some(_) => Err(ConfigError::new(
            format!("qoi[{i}].component"),
            format!("`z` is 3D only (this model is {dim}D)"),
        )),
        None => Err(ConfigError::new(format!("qoi[{i}].component"), "required")),
    }
}

/// The value of probe `field` reduced by `reduce` on model `m`; `theta` is the dilatation
/// of the current displacement (read only for `dilatation`).
fn probe_value(m: &SolidModel, field: ProbeField, reduce: &Reduce, theta: &[f64]) -> f64 {
    let dim = m.dim();
    let (u, v, d) = (m.displacement(), m.velocity(), m.damage());
    let norm = |a: &[f64], i: usize| {
        a[i * dim..(i + 1) * dim]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
    };
    reduce.apply(|i| match field {
        ProbeField::Damage => d[i],
        ProbeField::Dilatation => theta[i],
        ProbeField::DisplacementX => u[i * dim],
        ProbeField::DisplacementY => u[i * dim + 1],
        ProbeField::DisplacementZ => u[i * dim + 2],
        ProbeField::DisplacementMagnitude => norm(u, i),
        ProbeField::VelocityX => v[i * dim],
        ProbeField::VelocityY => v[i * dim + 1],
        ProbeField::VelocityZ => v[i * dim + 2],
        ProbeField::VelocityMagnitude => norm(v, i),
    })
}

/// Values of the configured `[[qoi]]`s in order ([`planned_qoi`]); the internal force a
/// reaction needs is computed once ([`SolidModel::internal_force_density`]), and only if
/// some reaction is configured.
pub(crate) fn planned_qois(m: &SolidModel, plans: &[QoiPlan], theta: &[f64]) -> Vec<QoiValue> {
    let mut internal: Option<Vec<f64>> = None;
    let mut out = Vec::new();
    for plan in plans {
        if let QoiPlan::Reaction { name, ids, comp } = plan {
            let f = internal.get_or_insert_with(|| m.internal_force_density());
            let (dim, vol) = (m.dim(), m.volumes());
            let body = m.external_force_density();
            let r: f64 = ids
                .iter()
                .map(|&i| {
                    let k = i * dim + comp;
                    vol[i] * (f[k] + body.map_or(0.0, |b| b[k]))
                })
                .sum();
            let unit = if dim == 3 { "N" } else { "N/m" };
            out.push(QoiValue::new(name.clone(), unit, -r));
        } else {
            out.extend(planned_qoi(m, plan, theta));
        }
    }
    out
}

/// Values of one configured `[[qoi]]` ([`configured_qoi`], a probe in its field's unit, a
/// strain; a reaction needs [`planned_qois`]); `theta` is the dilatation of the current
/// displacement.
pub(crate) fn planned_qoi(m: &SolidModel, plan: &QoiPlan, theta: &[f64]) -> Vec<QoiValue> {
    match plan {
        QoiPlan::Reaction { .. } => Vec::new(),
        QoiPlan::Strain {
            name,
            a,
            b,
            comp,
            span,
        } => {
            let (u, dim) = (m.displacement(), m.dim());
            let mean =
                |w: &[(usize, f64)]| -> f64 { w.iter().map(|&(j, w)| w * u[j * dim + comp]).sum() };
            vec![QoiValue::new(name.clone(), "-", (mean(b) - mean(a)) / span)]
        }
        QoiPlan::Configured(q) => configured_qoi(m, q),
        QoiPlan::Probe {
            name,
            field,
            reduce,
        } => vec![QoiValue::new(
            name.clone(),
            field.unit(),
            probe_value(m, *field, reduce, theta),
        )],
    }
}

/// Values of one configured `[[qoi]]`: `crack_length` [m] (damaged cluster reached from
/// `from`, damage ≥ `threshold`, default 0.5), `crack_count` [-] (damaged clusters of at
/// least [`crate::config::MIN_CRACK_PARTICLES`]), or [`crate::config::FRAGMENT_COLUMNS`]
/// (count [-], largest and median mass [kg, kg/m in 2D], projectile kinetic energy [J,
/// J/m in 2D]) of the fragments of `block` (all particles without) with at least
/// `min_particles` particles. Probes: see
/// [`planned_qoi`].
pub(crate) fn configured_qoi(m: &SolidModel, q: &QoiConfig) -> Vec<QoiValue> {
    let name = |default: &str| q.name.clone().unwrap_or_else(|| default.to_string());
    match q.kind {
        QoiKind::Point | QoiKind::Region | QoiKind::Reaction | QoiKind::Strain => Vec::new(),
        QoiKind::CrackLength => {
            let from = q.from.clone().unwrap_or_default();
            let value = crate::fragments::crack_length(
                &from,
                q.threshold.unwrap_or(0.5),
                m.damage(),
                m.positions(),
                m.dim(),
                m.bonds(),
            );
            vec![QoiValue::new(name("crack_length"), "m", value)]
        }
        QoiKind::CrackCount => {
            let count = crate::fragments::crack_count(
                q.threshold.unwrap_or(0.5),
                m.damage(),
                m.bonds(),
                crate::config::MIN_CRACK_PARTICLES,
            );
            vec![QoiValue::new(name("crack_count"), "-", count as f64)]
        }
        QoiKind::Fragments => {
            let fr = m.fragments_of_block(q.block.as_deref());
            let big = crate::fragments::significant(&fr, q.min_particles.unwrap_or(2));
            let (mass_unit, energy_unit) = if m.dim() == 3 {
                ("kg", "J")
            } else {
                ("kg/m", "J/m")
            };
            // Sorted by descending mass: the median is the middle one (mean of the two
            // middle ones for an even count).
            let median = match big.len() {
                0 => 0.0,
                n if n % 2 == 1 => big[n / 2].mass,
                n => 0.5 * (big[n / 2 - 1].mass + big[n / 2].mass),
            };
            let projectiles: f64 = big.iter().skip(1).map(|f| f.kinetic_energy).sum();
            let values = [
                ("-", big.len() as f64),
                (mass_unit, big.first().map_or(0.0, |f| f.mass)),
                (mass_unit, median),
                (energy_unit, projectiles),
            ];
            q.names()
                .into_iter()
                .zip(values)
                .map(|(name, (unit, v))| QoiValue::new(name, unit, v))
                .collect()
        }
    }
}
