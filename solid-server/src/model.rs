//! [`SolidModel`]: lattice + families + state, advanced over time windows.

use crate::boundary::{apply_prescribed, build_constraints, Dof};
use crate::config::SolidConfig;
use crate::damage::{apply_notch, count_broken, damage};
use crate::error::SolidError;
use crate::integrator::{kick, kick_drift, micromodulus_2d, stable_time_step};
use crate::lattice::square_lattice;
use crate::lps::{
    bond_weights, dilatation, force_coefficients, force_density, force_density_and_break,
    strain_energy_density, weighted_volume, LpsParams, Reference,
};
use crate::neighbors::{build_bonds, Bonds};
use rayon::prelude::*;

/// Relative (to the spacing) widening of boundary boxes against round-off.
const REGION_REL_TOL: f64 = 1.0e-9;

/// Sub-step count n = ceil(window/Δt_stable − this): a sub-step may exceed the stable step
/// by this relative amount (far inside the safety factor).
const SUBSTEP_ROUNDING_TOL: f64 = 1.0e-9;

/// A scalar quantity of interest.
#[derive(Debug, Clone, PartialEq)]
pub struct Qoi {
    /// Identifier, snake_case.
    pub name: String,
    /// SI unit ("-" for dimensionless).
    pub unit: String,
    /// Value.
    pub value: f64,
}

/// What one [`SolidModel::advance`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolidStepStats {
    /// Sub-steps taken.
    pub substeps: u32,
    /// Bonds (undirected) broken during the window.
    pub newly_broken: u64,
}

/// Reference configuration (fixed after setup).
#[derive(Debug, Clone)]
struct Geometry {
    dim: usize,
    positions: Vec<f64>,
    volumes: Vec<f64>,
    block_ids: Vec<u32>,
    bonds: Bonds,
    /// ω V_j per directed bond.
    weight: Vec<f64>,
    /// Weighted volume of the initial family.
    m: Vec<f64>,
}

impl Geometry {
    fn reference(&self) -> Reference<'_> {
        Reference {
            dim: self.dim,
            positions: &self.positions,
            bonds: &self.bonds,
            weight: &self.weight,
        }
    }
}

/// Evolving state and scratch.
#[derive(Debug, Clone)]
struct State {
    u: Vec<f64>,
    v: Vec<f64>,
    /// Force density of the current `u` (valid when `forces_current`).
    f: Vec<f64>,
    theta: Vec<f64>,
    coef_a: Vec<f64>,
    coef_b: Vec<f64>,
    pressure: Vec<f64>,
    intact: Vec<bool>,
    damage: Vec<f64>,
    /// Undirected broken bonds, pre-notch included.
    broken: u64,
    forces_current: bool,
}

/// 2D state-based peridynamic solid (LPS) on a square lattice, with critical-stretch
/// fracture, pore-pressure loading, and explicit time integration.
///
/// Parallel kernels run on the current rayon pool (install a pool around the calls to
/// choose the thread count); results do not depend on it.
#[derive(Debug, Clone)]
pub struct SolidModel {
    geo: Geometry,
    st: State,
    params: LpsParams,
    density: f64,
    damping: f64,
    critical_stretch: f64,
    pub(crate) dofs: Vec<Dof>,
    pub(crate) dt_stable: f64,
}

fn check_field(field: &'static str, values: &[f64], expected: usize) -> Result<(), SolidError> {
    if values.len() != expected {
        return Err(SolidError::FieldLength {
            field,
            expected,
            got: values.len(),
        });
    }
    if let Some(index) = values.iter().position(|v| !v.is_finite()) {
        return Err(SolidError::NonFiniteField {
            field,
            index,
            value: values[index],
        });
    }
    Ok(())
}

impl SolidModel {
    /// Validates `cfg`, builds the lattice, families, pre-notches and boundary sets.
    pub fn new(cfg: &SolidConfig) -> Result<SolidModel, SolidError> {
        cfg.validate()?;
        let particles = square_lattice(&cfg.lattice);
        let dim = particles.dim;
        let n = particles.len();
        let bonds = build_bonds(dim, &particles.positions, cfg.model.horizon);
        let weight = bond_weights(&bonds, &particles.volumes, cfg.model.influence);
        let mut m = vec![0.0; n];
        weighted_volume(&bonds, &weight, &mut m);

        let mut intact = vec![true; bonds.num_directed()];
        for notch in &cfg.notch {
            apply_notch(
                &particles.positions,
                &bonds,
                notch.from,
                notch.to,
                &mut intact,
            );
        }
        let mut dmg = vec![0.0; n];
        damage(&bonds, &weight, &intact, &mut dmg);
        let broken = count_broken(&intact) / 2;

        let dofs = build_constraints(
            dim,
            &particles.positions,
            &cfg.boundary,
            REGION_REL_TOL * cfg.lattice.spacing,
        )?;

        let mat = &cfg.material;
        let params = LpsParams::plane(
            cfg.model.plane,
            mat.bulk_modulus,
            mat.shear_modulus,
            mat.biot_coefficient,
        );
        let c = micromodulus_2d(params.kappa, cfg.model.horizon);
        let dt_stable = cfg.integrator.safety_factor
            * stable_time_step(&bonds, &particles.volumes, mat.density, c);

        Ok(SolidModel {
            geo: Geometry {
                dim,
                positions: particles.positions,
                volumes: particles.volumes,
                block_ids: vec![0; n],
                bonds,
                weight,
                m,
            },
            st: State {
                u: vec![0.0; n * dim],
                v: vec![0.0; n * dim],
                f: vec![0.0; n * dim],
                theta: vec![0.0; n],
                coef_a: vec![0.0; n],
                coef_b: vec![0.0; n],
                pressure: vec![0.0; n],
                intact,
                damage: dmg,
                broken,
                forces_current: false,
            },
            params,
            density: mat.density,
            damping: cfg.integrator.damping,
            critical_stretch: mat.critical_stretch,
            dofs,
            dt_stable,
        })
    }

    /// Spatial dimension (2).
    pub fn dim(&self) -> usize {
        self.geo.dim
    }

    /// Number of particles.
    pub fn num_particles(&self) -> usize {
        self.geo.volumes.len()
    }

    /// Reference positions, `dim` per particle, m.
    pub fn positions(&self) -> &[f64] {
        &self.geo.positions
    }

    /// Particle volumes, m^2 in 2D (per unit thickness).
    pub fn volumes(&self) -> &[f64] {
        &self.geo.volumes
    }

    /// Block (material) ids, all 0 for now.
    pub fn block_ids(&self) -> &[u32] {
        &self.geo.block_ids
    }

    /// Families (directed bonds, CSR).
    pub fn bonds(&self) -> &Bonds {
        &self.geo.bonds
    }

    /// Intact flag per directed bond.
    pub fn intact(&self) -> &[bool] {
        &self.st.intact
    }

    /// LPS constants of the 2D model (κ', μ, in-plane α').
    pub fn params(&self) -> &LpsParams {
        &self.params
    }

    /// Sets the pore pressure, Pa, one value per particle (all finite). Zero until set.
    pub fn set_pore_pressure(&mut self, p: &[f64]) -> Result<(), SolidError> {
        check_field("pore_pressure", p, self.num_particles())?;
        self.st.pressure.copy_from_slice(p);
        self.st.forces_current = false;
        Ok(())
    }

    /// Pore pressure, Pa, per particle.
    pub fn pore_pressure(&self) -> &[f64] {
        &self.st.pressure
    }

    /// Overwrites the displacement, m, `dim` per particle (initial conditions; prescribed
    /// components are reset at the next `advance`).
    pub fn set_displacement(&mut self, u: &[f64]) -> Result<(), SolidError> {
        check_field("displacement", u, self.st.u.len())?;
        self.st.u.copy_from_slice(u);
        self.st.forces_current = false;
        Ok(())
    }

    /// Overwrites the velocity, m/s, `dim` per particle.
    pub fn set_velocity(&mut self, v: &[f64]) -> Result<(), SolidError> {
        check_field("velocity", v, self.st.v.len())?;
        self.st.v.copy_from_slice(v);
        Ok(())
    }

    /// Stable sub-step actually used as the upper bound: safety factor × Silling–Askari
    /// estimate, s.
    pub fn stable_time_step(&self) -> f64 {
        self.dt_stable
    }

    /// Per-particle damage, 0 (all bonds intact) ..= 1 (all broken), ω V-weighted.
    pub fn damage(&self) -> &[f64] {
        &self.st.damage
    }

    /// Displacement, `dim` per particle, m.
    pub fn displacement(&self) -> &[f64] {
        &self.st.u
    }

    /// Velocity, `dim` per particle, m/s.
    pub fn velocity(&self) -> &[f64] {
        &self.st.v
    }

    /// Dilatation of the last force pass, per particle (dimensionless).
    pub fn dilatation(&self) -> &[f64] {
        &self.st.theta
    }

    /// Force density of the last force pass, `dim` per particle, N/m^3.
    pub fn force_density(&self) -> &[f64] {
        &self.st.f
    }

    /// Broken bonds (undirected), pre-notch included.
    pub fn broken_bonds(&self) -> u64 {
        self.st.broken
    }

    /// Dilatation pass + force pass for the current `u`.
    fn compute_forces(&mut self) {
        let r = self.geo.reference();
        let st = &mut self.st;
        dilatation(&r, &st.intact, &st.u, &self.geo.m, &mut st.theta);
        force_coefficients(
            &self.params,
            &self.geo.m,
            &st.theta,
            &st.pressure,
            &mut st.coef_a,
            &mut st.coef_b,
        );
        force_density(&r, &st.intact, &st.u, &st.coef_a, &st.coef_b, &mut st.f);
        st.forces_current = true;
    }

    /// Integrates from `t_start` to `t_end` (s) in n = ceil(window / stable step) equal
    /// sub-steps, so that `t_end` is hit exactly. Prescribed components follow
    /// value + rate·t with t the absolute time. Bonds break after each force pass; damage
    /// is updated at the end of the window. An empty window does nothing.
    pub fn advance(&mut self, t_start: f64, t_end: f64) -> Result<SolidStepStats, SolidError> {
        if !(t_start.is_finite() && t_end.is_finite() && t_end >= t_start) {
            return Err(SolidError::InvalidWindow { t_start, t_end });
        }
        let window = t_end - t_start;
        if window == 0.0 {
            return Ok(SolidStepStats::default());
        }
        // The tolerance keeps a window of exactly k stable steps (up to round-off) at k.
        let required = if self.dt_stable.is_finite() {
            (window / self.dt_stable - SUBSTEP_ROUNDING_TOL)
                .ceil()
                .max(1.0)
        } else {
            1.0
        };
        if required > u32::MAX as f64 {
            return Err(SolidError::TooManySubsteps {
                window,
                required,
                dt_stable: self.dt_stable,
            });
        }
        let n = required as u32;
        let dt = window / n as f64;

        if apply_prescribed(&self.dofs, t_start, &mut self.st.u, &mut self.st.v)
            || !self.st.forces_current
        {
            self.compute_forces();
        }
        let mut directed_broken = 0u64;
        let dim = self.geo.dim;
        let first_bad = |a: &[f64]| {
            a.par_iter()
                .position_first(|x| !x.is_finite())
                .map(|k| k / dim)
        };
        for k in 1..=n {
            let t = if k == n {
                t_end
            } else {
                t_start + k as f64 * dt
            };
            kick_drift(
                dt,
                self.damping,
                self.density,
                &self.dofs,
                &self.st.f,
                &mut self.st.u,
                &mut self.st.v,
            );
            apply_prescribed(&self.dofs, t, &mut self.st.u, &mut self.st.v);
            if let Some(particle) = first_bad(&self.st.u) {
                self.st.forces_current = false;
                return Err(SolidError::Unstable {
                    particle,
                    time: t,
                    dt,
                });
            }
            // Dilatation pass, then force pass fused with the bond-breaking check.
            let r = self.geo.reference();
            let st = &mut self.st;
            dilatation(&r, &st.intact, &st.u, &self.geo.m, &mut st.theta);
            force_coefficients(
                &self.params,
                &self.geo.m,
                &st.theta,
                &st.pressure,
                &mut st.coef_a,
                &mut st.coef_b,
            );
            directed_broken += force_density_and_break(
                &r,
                &mut st.intact,
                &st.u,
                &st.coef_a,
                &st.coef_b,
                self.critical_stretch,
                &mut st.f,
            );
            kick(
                dt,
                self.damping,
                self.density,
                &self.dofs,
                &self.st.f,
                &mut self.st.v,
            );
            if let Some(particle) = first_bad(&self.st.v) {
                self.st.forces_current = false;
                return Err(SolidError::Unstable {
                    particle,
                    time: t,
                    dt,
                });
            }
        }
        // Both copies of a bond break in the same pass, so the directed count is even.
        debug_assert_eq!(directed_broken % 2, 0);
        let newly_broken = directed_broken / 2;
        if newly_broken > 0 {
            damage(
                &self.geo.bonds,
                &self.geo.weight,
                &self.st.intact,
                &mut self.st.damage,
            );
            self.st.broken += newly_broken;
        }
        Ok(SolidStepStats {
            substeps: n,
            newly_broken,
        })
    }

    /// Stored elastic energy Σ_i W_i V_i, J/m (per unit thickness), with
    /// W_i = κ'θ_i²/2 + (4μ/m_i) Σ_intact ω e_d² V_j of the current displacement
    /// ([`crate::lps::strain_energy_density`]; pore-pressure work not included).
    pub fn strain_energy(&self) -> f64 {
        let n = self.num_particles();
        let r = self.geo.reference();
        let mut theta = vec![0.0; n];
        dilatation(&r, &self.st.intact, &self.st.u, &self.geo.m, &mut theta);
        let mut w = vec![0.0; n];
        strain_energy_density(
            &r,
            &self.params,
            &self.st.intact,
            &self.st.u,
            &self.geo.m,
            &theta,
            &mut w,
        );
        w.iter().zip(&self.geo.volumes).map(|(w, v)| w * v).sum()
    }

    /// Kinetic energy Σ_i ρ|v_i|²V_i/2, J/m (per unit thickness).
    pub fn kinetic_energy(&self) -> f64 {
        let dim = self.geo.dim;
        self.st
            .v
            .chunks_exact(dim)
            .zip(&self.geo.volumes)
            .map(|(v, vol)| 0.5 * self.density * v.iter().map(|c| c * c).sum::<f64>() * vol)
            .sum()
    }

    /// max_damage [-], mean_damage [-], broken_bonds [-], strain_energy [J/m],
    /// kinetic_energy [J/m].
    pub fn qois(&self) -> Vec<Qoi> {
        let d = &self.st.damage;
        let max = d.iter().copied().fold(0.0, f64::max);
        let mean = if d.is_empty() {
            0.0
        } else {
            d.iter().sum::<f64>() / d.len() as f64
        };
        let q = |name: &str, unit: &str, value: f64| Qoi {
            name: name.into(),
            unit: unit.into(),
            value,
        };
        vec![
            q("max_damage", "-", max),
            q("mean_damage", "-", mean),
            q("broken_bonds", "-", self.st.broken as f64),
            q("strain_energy", "J/m", self.strain_energy()),
            q("kinetic_energy", "J/m", self.kinetic_energy()),
        ]
    }
}
