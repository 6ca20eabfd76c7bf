//! Rigid plates (`kind = "rigid_plate"`): a particle set that moves as one body along one
//! component under a prescribed total force, free in the others (a frictionless rigid
//! platen, as in Mandel's problem).
//!
//! The plate is one degree of freedom w: every particle of the set gets the same
//! acceleration along the component, the total force over the set's mass,
//!
//!   ẅ = (F(t) + Σ_i f_i V_i) / Σ_i ρ_i V_i,
//!
//! with f_i the particle's force density along the component (internal, pore pressure,
//! body force, loads) and ρ_i its density (for the explicit integrator) or its fictitious
//! density (for adaptive dynamic relaxation, whose steady state is then the static
//! equilibrium F + Σ f_i V_i = 0). [`apply`] replaces each f_i by ρ_i ẅ, so the
//! integrators need no other change: particles that start with the same displacement and
//! velocity along the component keep them (offsets present at the start, such as an
//! initial strain, are carried along unchanged). F is the total force on the set: N per
//! unit thickness (N/m) in 2D, N in 3D; a table gives it in time, piecewise linear and
//! constant beyond its ends.

use crate::config::{BoundaryConfig, BoundaryKind, ConfigError};
use crate::traction::Magnitude;

/// One rigid plate.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidPlate {
    /// The boundary's name (logs, errors).
    pub name: String,
    /// Particles of the set, ascending.
    pub particles: Vec<u32>,
    /// Component index along which the set moves as one.
    pub component: usize,
    /// Total force on the set over time, N/m (2D) or N (3D).
    pub force: Magnitude,
}

/// Why a `rigid_plate` boundary without its force is refused.
pub const MISSING_FORCE: &str =
    "a rigid plate needs its total force: `value` (N/m in 2D, N in 3D) or `table` [[t, force], ...]";

/// The total force of a `rigid_plate` boundary: its `table` or its `value`, `None` when it
/// has neither or both.
pub fn force(b: &BoundaryConfig) -> Option<Magnitude> {
    match (&b.table, b.value) {
        (Some(t), None) => Some(Magnitude::Table(t.clone())),
        (None, Some(v)) => Some(Magnitude::Constant(v)),
        _ => None,
    }
}

/// The rigid plates of `boundaries`, from the particle sets `select` gives for boundary
/// `bi` (the sets of every boundary kind are chosen alike). A plate whose particles are
/// held along its component by a constraint (`constrained(dof)`) or lie on another plate
/// is an error naming the boundary.
pub fn build(
    dim: usize,
    boundaries: &[BoundaryConfig],
    mut select: impl FnMut(usize) -> Result<Vec<usize>, ConfigError>,
    constrained: impl Fn(usize) -> bool,
) -> Result<Vec<RigidPlate>, ConfigError> {
    let mut plates: Vec<RigidPlate> = Vec::new();
    for (bi, b) in boundaries.iter().enumerate() {
        if b.kind != BoundaryKind::RigidPlate {
            continue;
        }
        let key = |k: &str| format!("boundary[{bi}].{k}");
        let component = b
            .component
            .ok_or_else(|| ConfigError::new(key("component"), "required with this kind"))?
            .index();
        if component >= dim {
            return Err(ConfigError::new(
                key("component"),
                format!("this model is {dim}D"),
            ));
        }
        let force = force(b).ok_or_else(|| ConfigError::new(key("value"), MISSING_FORCE))?;
        let particles = select(bi)?;
        if let Some(&i) = particles
            .iter()
            .find(|&&i| constrained(i * dim + component))
        {
            return Err(ConfigError::new(
                key("region"),
                format!(
                    "particle {i} of rigid plate `{}` is also held along its component by \
                     a constraint",
                    b.name
                ),
            ));
        }
        for other in &plates {
            if other.component == component
                && particles
                    .iter()
                    .any(|&i| other.particles.binary_search(&(i as u32)).is_ok())
            {
                return Err(ConfigError::new(
                    key("region"),
                    format!(
                        "rigid plate `{}` shares particles with rigid plate `{}`",
                        b.name, other.name
                    ),
                ));
            }
        }
        plates.push(RigidPlate {
            name: b.name.clone(),
            particles: particles.into_iter().map(|i| i as u32).collect(),
            component,
            force,
        });
    }
    Ok(plates)
}

/// Replaces the force density of every plate particle along its plate's component by
/// ρ_i ẅ (module docs), at time `t`; `density(dof)` is the (fictitious) density of a dof,
/// `volumes` the particle volumes, `f` the total force density (`dim` per particle).
pub fn apply(
    plates: &[RigidPlate],
    dim: usize,
    t: f64,
    volumes: &[f64],
    density: impl Fn(usize) -> f64,
    f: &mut [f64],
) {
    for p in plates {
        let (mut force, mut mass) = (p.force.at(t), 0.0);
        for &i in &p.particles {
            let (i, dof) = (i as usize, i as usize * dim + p.component);
            force += f[dof] * volumes[i];
            mass += density(dof) * volumes[i];
        }
        let acc = force / mass;
        for &i in &p.particles {
            let dof = i as usize * dim + p.component;
            f[dof] = density(dof) * acc;
        }
    }
}

/// The norm of the plate forces spread as force densities over their sets (the residual
/// scale a load step takes them at, like the other loads), at time `t`.
pub fn load_norm(plates: &[RigidPlate], t: f64, volumes: &[f64]) -> f64 {
    plates
        .iter()
        .map(|p| {
            let v: f64 = p.particles.iter().map(|&i| volumes[i as usize]).sum();
            let density = p.force.at(t) / v;
            density * density * p.particles.len() as f64
        })
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plate(force: f64) -> RigidPlate {
        RigidPlate {
            name: "top".into(),
            particles: vec![1, 2],
            component: 1,
            force: Magnitude::Constant(force),
        }
    }

    #[test]
    fn every_particle_of_a_plate_gets_the_acceleration_of_the_whole() {
        // Three 2D particles; 1 and 2 on the plate, with different volumes and densities.
        let volumes = [1.0, 2.0, 3.0];
        let density = |dof: usize| [1.0, 1.0, 4.0, 4.0, 5.0, 5.0][dof];
        let mut f = vec![7.0, 8.0, 1.0, 2.0, 3.0, -4.0];
        apply(&[plate(-10.0)], 2, 0.0, &volumes, density, &mut f);
        // ẅ = (−10 + 2·2 − 4·3) / (4·2 + 5·3) = −18/23.
        let acc = -18.0 / 23.0;
        assert_eq!(&f[..3], &[7.0, 8.0, 1.0]);
        assert!((f[3] - 4.0 * acc).abs() < 1e-15 && (f[5] - 5.0 * acc).abs() < 1e-15);
        assert!((f[3] / 4.0 - f[5] / 5.0).abs() < 1e-15);
        // In equilibrium (F + Σ f V = 0) the plate's forces vanish.
        let mut g = vec![0.0, 0.0, 0.0, 2.0, 0.0, 2.0];
        apply(&[plate(-10.0)], 2, 0.0, &volumes, density, &mut g);
        assert_eq!(g, vec![0.0; 6]);
    }

    #[test]
    fn a_table_force_is_piecewise_linear_and_the_load_norm_spreads_it() {
        let f = Magnitude::Table(vec![[0.0, 0.0], [2.0, -4.0]]);
        assert_eq!((f.at(-1.0), f.at(1.0), f.at(5.0)), (0.0, -2.0, -4.0));
        let n = load_norm(&[plate(-6.0)], 0.0, &[1.0, 1.0, 2.0]);
        // −6 over volume 3: density −2 on two particles.
        assert!((n - 8.0f64.sqrt()).abs() < 1e-15);
    }
}
