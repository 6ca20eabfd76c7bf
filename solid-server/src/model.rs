//! [`SolidModel`]: particles + compact bonds + state, advanced over time windows.
//!
//! Setup: particles from a lattice (kept in raster order) or a mesh (sorted into a
//! Morton-of-cells locality order), blocks assigned, bonds built ([`crate::bond_list`]),
//! notches, weighted volumes, per-particle critical stretch, constraints, initial fields.
//! All per-particle outputs are in the sorted order, which [`SolidModel::positions`]
//! reports.

use crate::bond_list::{build_bond_list, BondList};
use crate::boundary::{build_constraints, Constraints};
use crate::config::{
    IntegratorKind, Interface, MaterialConfig, PartialVolume, Plane, QoiConfig, SolidConfig,
};
use crate::damage::apply_notch_list;
use crate::error::SolidError;
use crate::integrator::{kick, kick_drift, micromodulus_2d, micromodulus_3d, stable_time_step};
use crate::kernel::{
    self, dilatation_and_coefficients, force_and_break, BlockMaterial, Ctx, Soa, StretchRule,
    WeightFn,
};
use crate::lattice::{lattice, locality_order, mesh_particles};
use crate::lps::{biot_in_plane, kappa_prime, LpsParams};
use crate::ConfigError;
use rayon::prelude::*;

/// Relative (to the spacing) widening of boundary boxes against round-off.
const REGION_REL_TOL: f64 = 1.0e-9;

/// Sub-step count n = ceil(window/Δt − this): a sub-step may exceed Δt by this relative
/// amount (far inside the safety factor).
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
    /// Sub-steps taken (Verlet) or load steps (ADR: 1).
    pub substeps: u32,
    /// Bonds (undirected) broken during the window.
    pub newly_broken: u64,
    /// ADR iterations in the window (0 for Verlet).
    pub iterations: u64,
}

/// State-based peridynamic solid (LPS, 2D or 3D) with critical-stretch fracture,
/// pore-pressure and thermal loading, explicit or quasi-static time integration.
///
/// Parallel kernels run on the current rayon pool (install a pool around the calls to
/// choose the thread count); results do not depend on it.
#[derive(Debug, Clone)]
pub struct SolidModel {
    dim: usize,
    positions: Vec<f64>,
    /// The reference positions by component (for the kernels).
    positions_soa: Soa,
    volumes: Vec<f64>,
    block_ids: Vec<u32>,
    block_names: Vec<String>,
    bonds: BondList,
    m: Vec<f64>,
    materials: Vec<BlockMaterial>,
    inv_rho: Vec<f64>,
    params0: LpsParams,
    weight: WeightFn,
    rule: StretchRule,
    sc: Vec<f32>,
    u: Vec<f64>,
    /// `u` by component, refreshed before each dilatation pass.
    u_soa: Soa,
    v: Vec<f64>,
    f: Vec<f64>,
    theta: Vec<f64>,
    coef: Vec<[f64; 2]>,
    pressure: Vec<f64>,
    dtemp: Option<Vec<f64>>,
    damage: Vec<f64>,
    body: Option<Vec<f64>>,
    broken: u64,
    forces_current: bool,
    pub(crate) constraints: Constraints,
    damping: f64,
    kind: IntegratorKind,
    adr_max_iterations: u32,
    adr_tolerance: f64,
    qoi: Vec<QoiConfig>,
    /// Raw stable-step estimate (no safety factor), s.
    dt_estimate: f64,
    /// Sub-step bound actually used, s.
    pub(crate) dt_stable: f64,
}

/// The kernels' [`Ctx`] of a model, borrowing only the fields it names (so a caller can
/// hold `&mut` to the bonds or the outputs at the same time).
macro_rules! model_ctx {
    ($m:expr) => {
        Ctx {
            dim: $m.dim,
            positions: &$m.positions,
            positions_soa: &$m.positions_soa,
            volumes: &$m.volumes,
            block: &$m.block_ids,
            weight: $m.weight,
            materials: &$m.materials,
            m: &$m.m,
        }
    };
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

fn block_material(dim: usize, plane: Option<Plane>, m: &MaterialConfig) -> BlockMaterial {
    let (k, mu) = (m.bulk_modulus, m.shear_modulus);
    if dim == 3 {
        BlockMaterial {
            kappa: k,
            mu,
            alpha: m.biot_coefficient,
            tau: 3.0 * k * m.thermal_expansion,
            density: m.density,
        }
    } else {
        let plane = plane.unwrap_or(Plane::Strain);
        let kp = kappa_prime(plane, k, mu);
        BlockMaterial {
            kappa: kp,
            mu,
            alpha: biot_in_plane(plane, k, mu, m.biot_coefficient),
            tau: match plane {
                Plane::Strain => 3.0 * k * m.thermal_expansion,
                Plane::Stress => 2.0 * kp * m.thermal_expansion,
            },
            density: m.density,
        }
    }
}

impl SolidModel {
    /// Validates `cfg`, builds particles, families, pre-notches, boundary sets and the
    /// initial state.
    pub fn new(cfg: &SolidConfig) -> Result<SolidModel, SolidError> {
        cfg.validate()?;
        // Particles and their mesh regions.
        let (mut particles, region_names) = match (&cfg.lattice, &cfg.mesh) {
            (Some(l), _) => (lattice(l), Vec::new()),
            (None, Some(mc)) => {
                let mesh = mc
                    .build()
                    .map_err(|e| ConfigError::new("mesh", e.to_string()))?;
                (mesh_particles(&mesh), mesh.region_names.clone())
            }
            (None, None) => unreachable!("validated"),
        };
        let dim = particles.dim;
        if particles.is_empty() {
            return Err(ConfigError::new("lattice", "no particles").into());
        }
        if dim == 2 && cfg.model.plane.is_none() {
            return Err(ConfigError::new("model.plane", "required in 2D").into());
        }
        if dim == 3 && cfg.model.plane.is_some() {
            return Err(ConfigError::new("model.plane", "only allowed in 2D").into());
        }
        let n = particles.len();
        let spacing = cfg.spacing().unwrap_or_else(|| {
            (particles.volumes.iter().sum::<f64>() / n as f64).powf(1.0 / dim as f64)
        });
        let tol = REGION_REL_TOL * spacing;

        // Blocks: 0 = `[material]`, k = block[k − 1]; later entries win.
        let mut block_names = vec!["default".to_string()];
        let mut mats = vec![&cfg.material];
        let mut block_ids = vec![0u32; n];
        for (k, b) in cfg.block.iter().enumerate() {
            block_names.push(b.name.clone());
            mats.push(&b.material);
            let id = (k + 1) as u32;
            let region_id = match &b.mesh_region {
                Some(name) => Some(region_names.iter().position(|r| r == name).ok_or_else(|| {
                    ConfigError::new(
                        format!("block[{k}].mesh_region"),
                        format!("the mesh has no region `{name}` ({region_names:?})"),
                    )
                })? as u32),
                None => None,
            };
            for (i, bid) in block_ids.iter_mut().enumerate() {
                let hit = match (&b.region, region_id) {
                    (Some(r), _) => r.contains(&particles.positions[i * dim..(i + 1) * dim], tol),
                    (None, Some(rid)) => particles.regions[i] == rid,
                    _ => false,
                };
                if hit {
                    *bid = id;
                }
            }
        }
        particles.regions = block_ids;

        // Locality order, then bonds. A lattice keeps its raster order (x fastest): a
        // lattice translation is then an index shift, so the bonds of a block of
        // consecutive sites share slots and the kernels read neighbours contiguously
        // (`bond_list`). Mesh particles go into Morton-of-cells order.
        if cfg.lattice.is_none() {
            let order = locality_order(dim, &particles.positions, cfg.model.horizon);
            particles.permute(&order);
        }
        let block_ids = std::mem::take(&mut particles.regions);
        let keep_all = |_: usize, _: usize| true;
        let same_block = |i: usize, j: usize| block_ids[i] == block_ids[j];
        let keep: &(dyn Fn(usize, usize) -> bool + Sync) = match cfg.model.interface {
            Interface::None => &same_block,
            _ => &keep_all,
        };
        let mut bonds = build_bond_list(dim, &particles.positions, cfg.model.horizon, keep);
        let mut notch_broken = 0;
        for notch in &cfg.notch {
            notch_broken +=
                apply_notch_list(&particles.positions, &mut bonds, notch.from, notch.to);
        }

        let weight = WeightFn {
            influence: cfg.model.influence,
            horizon: cfg.model.horizon,
            beta_spacing: match cfg.model.partial_volume {
                PartialVolume::None => None,
                PartialVolume::Lammps => Some(spacing),
            },
        };
        let materials: Vec<BlockMaterial> = mats
            .iter()
            .map(|m| block_material(dim, cfg.model.plane, m))
            .collect();
        let inv_rho: Vec<f64> = materials.iter().map(|m| 1.0 / m.density).collect();
        let m0 = &cfg.material;
        let params0 = LpsParams {
            dim,
            kappa: materials[0].kappa,
            mu: m0.shear_modulus,
            alpha: materials[0].alpha,
        };

        let positions_soa = Soa::from_aos(dim, &particles.positions);
        let mut m = vec![0.0; n];
        {
            let ctx = Ctx {
                dim,
                positions: &particles.positions,
                positions_soa: &positions_soa,
                volumes: &particles.volumes,
                block: &block_ids,
                weight,
                materials: &materials,
                m: &[],
            };
            kernel::weighted_volume(&ctx, &bonds, &mut m);
        }

        // Critical stretch per particle.
        let mut sc = vec![0f32; n];
        for (k, mat) in mats.iter().enumerate() {
            let key = if k == 0 {
                "material".to_string()
            } else {
                format!("block[{}].material", k - 1)
            };
            let values = crate::wiring::critical_stretch(
                &key,
                dim,
                cfg.model.plane,
                cfg.model.horizon,
                mat,
                &particles.positions,
                &block_ids,
                k as u32,
            )?;
            for (i, s) in values {
                sc[i] = s as f32;
            }
        }

        let setup = build_constraints(
            dim,
            &particles.positions,
            &block_ids,
            &block_names,
            &cfg.boundary,
            tol,
        )?;

        let mut u = vec![0.0; n * dim];
        if let Some(ini) = &cfg.initial {
            let h = &ini.displacement_gradient;
            let c = ini.center.clone().unwrap_or_else(|| vec![0.0; dim]);
            u.par_chunks_mut(dim)
                .zip(particles.positions.par_chunks(dim))
                .for_each(|(ui, x)| {
                    for r in 0..dim {
                        ui[r] = (0..dim).map(|cc| h[r][cc] * (x[cc] - c[cc])).sum();
                    }
                });
        }
        let mut v = vec![0.0; n * dim];
        for (i, vec) in &setup.initial_velocity {
            v[i * dim..(i + 1) * dim].copy_from_slice(&vec[..dim]);
        }

        let it = &cfg.integrator;
        let dt_estimate = stable_time_step(&bonds, &particles.volumes, &|i| {
            let mat = &materials[block_ids[i] as usize];
            let c = if dim == 3 {
                micromodulus_3d(mat.kappa, cfg.model.horizon)
            } else {
                micromodulus_2d(mat.kappa, cfg.model.horizon)
            };
            (mat.density, c)
        });
        let dt_stable = match it.time_step {
            Some(dt) => {
                if dt > dt_estimate {
                    return Err(ConfigError::new(
                        "integrator.time_step",
                        format!("{dt} s exceeds the stable step estimate {dt_estimate} s"),
                    )
                    .into());
                }
                dt
            }
            None => it.safety_factor * dt_estimate,
        };

        let mut model = SolidModel {
            dim,
            positions: particles.positions,
            positions_soa,
            volumes: particles.volumes,
            block_ids,
            block_names,
            bonds,
            m,
            materials,
            inv_rho,
            params0,
            weight,
            rule: match cfg.model.interface {
                Interface::Stronger => StretchRule::MaxAcross,
                _ => StretchRule::Min,
            },
            sc,
            u,
            u_soa: Soa::default(),
            v,
            f: vec![0.0; n * dim],
            theta: vec![0.0; n],
            coef: vec![[0.0; 2]; n],
            pressure: vec![0.0; n],
            dtemp: None,
            damage: vec![0.0; n],
            body: setup.body_force,
            broken: notch_broken / 2,
            forces_current: false,
            constraints: setup.constraints,
            damping: it.damping,
            kind: it.kind,
            adr_max_iterations: it.max_iterations.unwrap_or(100_000),
            adr_tolerance: it.tolerance.unwrap_or(1.0e-6),
            qoi: cfg.qoi.clone(),
            dt_estimate,
            dt_stable,
        };
        model.update_damage();
        Ok(model)
    }

    fn ctx(&self) -> Ctx<'_> {
        model_ctx!(self)
    }

    fn update_damage(&mut self) {
        kernel::damage(&self.bonds, &self.volumes, &mut self.damage);
    }

    /// Spatial dimension (2 or 3).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of particles.
    pub fn num_particles(&self) -> usize {
        self.volumes.len()
    }

    /// Number of directed bonds (initial families; broken ones included).
    pub fn num_directed_bonds(&self) -> u64 {
        self.bonds.num_directed() as u64
    }

    /// Reference positions, `dim` per particle, m (locality order).
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }

    /// Particle volumes, m^3 (m^2 per unit thickness in 2D).
    pub fn volumes(&self) -> &[f64] {
        &self.volumes
    }

    /// Block (material) id per particle: 0 = `[material]`, k = `block[k − 1]`.
    pub fn block_ids(&self) -> &[u32] {
        &self.block_ids
    }

    /// Block names by id (`"default"` first).
    pub fn block_names(&self) -> &[String] {
        &self.block_names
    }

    /// Families (compact directed bonds, CSR; negative length = broken).
    pub fn bonds(&self) -> &BondList {
        &self.bonds
    }

    /// Intact flag of every directed bond ([`BondList::intact_flags`]).
    pub fn intact(&self) -> Vec<bool> {
        self.bonds.intact_flags()
    }

    /// Weighted volume m per particle (initial family, with β when configured).
    pub fn weighted_volume(&self) -> &[f64] {
        &self.m
    }

    /// Critical stretch per particle (a bond uses the min of its ends, or the max across
    /// blocks with `interface = "stronger"`).
    pub fn critical_stretch(&self) -> &[f32] {
        &self.sc
    }

    /// LPS constants of block 0 (κ: κ' in 2D, K in 3D; μ; α: α' in plane stress).
    pub fn params(&self) -> &LpsParams {
        &self.params0
    }

    /// Sets the pore pressure, Pa, one value per particle (all finite). Zero until set.
    pub fn set_pore_pressure(&mut self, p: &[f64]) -> Result<(), SolidError> {
        check_field("pore_pressure", p, self.num_particles())?;
        self.pressure.copy_from_slice(p);
        self.forces_current = false;
        Ok(())
    }

    /// Pore pressure, Pa, per particle.
    pub fn pore_pressure(&self) -> &[f64] {
        &self.pressure
    }

    /// Sets the temperature change ΔT, K, per particle: thermal strain α_T ΔT per
    /// direction (ψ = K(θ − 3α_TΔT) − αp in 3D). Off (no storage) until first set.
    pub fn set_temperature_change(&mut self, dt: &[f64]) -> Result<(), SolidError> {
        check_field("temperature_change", dt, self.num_particles())?;
        self.dtemp = Some(dt.to_vec());
        self.forces_current = false;
        Ok(())
    }

    /// Overwrites the displacement, m, `dim` per particle (initial conditions; constrained
    /// components are reset at the next `advance`).
    pub fn set_displacement(&mut self, u: &[f64]) -> Result<(), SolidError> {
        check_field("displacement", u, self.u.len())?;
        self.u.copy_from_slice(u);
        self.forces_current = false;
        Ok(())
    }

    /// Overwrites the velocity, m/s, `dim` per particle.
    pub fn set_velocity(&mut self, v: &[f64]) -> Result<(), SolidError> {
        check_field("velocity", v, self.v.len())?;
        self.v.copy_from_slice(v);
        Ok(())
    }

    /// Sub-step bound used by Verlet: the fixed `time_step`, or safety factor × the
    /// Silling–Askari estimate, s.
    pub fn stable_time_step(&self) -> f64 {
        self.dt_stable
    }

    /// Silling–Askari stable-step estimate without the safety factor, s.
    pub fn stable_time_step_estimate(&self) -> f64 {
        self.dt_estimate
    }

    /// Force coefficients [A_i, B_i] of the last force pass (t_ij = β ω (A_i r0 + B_i e)).
    pub fn coefficients(&self) -> &[[f64; 2]] {
        &self.coef
    }

    /// Influence / partial-volume settings.
    pub fn weight_fn(&self) -> WeightFn {
        self.weight
    }

    /// Recomputes θ, the coefficients and the force density of the current state (no
    /// breaking, no time advance).
    pub fn evaluate_forces(&mut self) {
        self.compute_forces();
    }

    /// Per-particle damage, 1 − Σ_intact V_j / Σ_all V_j (LAMMPS `damage/atom`).
    pub fn damage(&self) -> &[f64] {
        &self.damage
    }

    /// Displacement, `dim` per particle, m.
    pub fn displacement(&self) -> &[f64] {
        &self.u
    }

    /// Velocity, `dim` per particle, m/s.
    pub fn velocity(&self) -> &[f64] {
        &self.v
    }

    /// Dilatation of the last force pass, per particle (dimensionless).
    pub fn dilatation(&self) -> &[f64] {
        &self.theta
    }

    /// Force density of the last force pass, `dim` per particle, N/m^3.
    pub fn force_density(&self) -> &[f64] {
        &self.f
    }

    /// Broken bonds (undirected), pre-notch included.
    pub fn broken_bonds(&self) -> u64 {
        self.broken
    }

    /// Pass 1 for the current `u` (θ, coefficients).
    fn pass1(&mut self) {
        self.u_soa.assign(self.dim, &self.u);
        let c = model_ctx!(self);
        dilatation_and_coefficients(
            &c,
            &self.bonds,
            &self.u_soa,
            &self.pressure,
            self.dtemp.as_deref(),
            &mut self.theta,
            &mut self.coef,
        );
    }

    /// Dilatation pass + force pass (no breaking) for the current `u`.
    pub(crate) fn compute_forces(&mut self) {
        self.pass1();
        let mut f = std::mem::take(&mut self.f);
        let c = self.ctx();
        kernel::force_only(
            &c,
            &self.bonds,
            &self.u_soa,
            &self.coef,
            self.body.as_deref(),
            &mut f,
        );
        self.f = f;
        self.forces_current = true;
    }

    /// Pass 1 + fused force/break pass; returns directed bonds broken.
    fn step_forces(&mut self) -> u64 {
        self.pass1();
        let c = model_ctx!(self);
        force_and_break(
            &c,
            &mut self.bonds,
            &self.u_soa,
            &self.coef,
            &self.sc,
            self.rule,
            self.body.as_deref(),
            &mut self.f,
        )
    }

    /// The first particle with a non-finite value in `a` (`dim` values per particle).
    /// Chunked so that the common all-finite case is a vectorised scan.
    fn first_bad(&self, a: &[f64]) -> Option<usize> {
        const SCAN: usize = 8192;
        let chunk = a
            .par_chunks(SCAN)
            .position_first(|c| !c.iter().fold(true, |ok, x| ok & x.is_finite()))?;
        let inner = a[chunk * SCAN..].iter().position(|x| !x.is_finite())?;
        Some((chunk * SCAN + inner) / self.dim)
    }

    /// [`SolidError::Unstable`] (and forces marked stale) if the displacement, or with
    /// `velocity` the velocity, holds a non-finite value at time `t`.
    fn ensure_finite(&mut self, velocity: bool, t: f64, dt: f64) -> Result<(), SolidError> {
        let bad = self.first_bad(if velocity { &self.v } else { &self.u });
        match bad {
            None => Ok(()),
            Some(particle) => {
                self.forces_current = false;
                Err(SolidError::Unstable {
                    particle,
                    time: t,
                    dt,
                })
            }
        }
    }

    /// Advances from `t_start` to `t_end` (s).
    ///
    /// Verlet: n = ceil(window / Δt) equal sub-steps (Δt the fixed `time_step` or the
    /// stable step), so `t_end` is hit exactly; constrained components follow their rules
    /// with t the absolute time; bonds break after each force pass. ADR: one quasi-static
    /// load step to the state at `t_end` (relax, break, repeat; `crate::adr::relax`). Damage is updated at the
    /// end of the window. An empty window does nothing.
    pub fn advance(&mut self, t_start: f64, t_end: f64) -> Result<SolidStepStats, SolidError> {
        if !(t_start.is_finite() && t_end.is_finite() && t_end >= t_start) {
            return Err(SolidError::InvalidWindow { t_start, t_end });
        }
        let window = t_end - t_start;
        if window == 0.0 {
            return Ok(SolidStepStats::default());
        }
        if self.kind == IntegratorKind::Adr {
            return crate::wiring::adr_load_step(self, t_start, t_end);
        }
        // The tolerance keeps a window of exactly k steps (up to round-off) at k.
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

        if self.constraints.apply(t_start, &mut self.u, &mut self.v) || !self.forces_current {
            self.compute_forces();
        }
        let mut directed_broken = 0u64;
        let dim = self.dim;
        for k in 1..=n {
            let t = if k == n {
                t_end
            } else {
                t_start + k as f64 * dt
            };
            kick_drift(
                dt,
                self.damping,
                dim,
                &self.block_ids,
                &self.inv_rho,
                &self.f,
                &mut self.u,
                &mut self.v,
            );
            self.constraints.apply(t, &mut self.u, &mut self.v);
            self.ensure_finite(false, t, dt)?;
            directed_broken += self.step_forces();
            kick(
                dt,
                self.damping,
                dim,
                &self.block_ids,
                &self.inv_rho,
                &self.f,
                &mut self.v,
            );
            self.constraints.apply_velocity(t, &mut self.v);
            self.ensure_finite(true, t, dt)?;
        }
        self.forces_current = true;
        // Both copies of a bond break in the same pass, so the directed count is even.
        debug_assert_eq!(directed_broken % 2, 0);
        let newly_broken = directed_broken / 2;
        if newly_broken > 0 {
            self.update_damage();
            self.broken += newly_broken;
        }
        Ok(SolidStepStats {
            substeps: n,
            newly_broken,
            iterations: 0,
        })
    }

    /// Stored elastic energy Σ_i W_i V_i of the current displacement, J (J/m per unit
    /// thickness in 2D); pore-pressure and thermal work not included.
    pub fn strain_energy(&self) -> f64 {
        let n = self.num_particles();
        let c = self.ctx();
        let mut theta = vec![0.0; n];
        let mut coef = vec![[0.0; 2]; n];
        dilatation_and_coefficients(
            &c,
            &self.bonds,
            &Soa::from_aos(self.dim, &self.u),
            &self.pressure,
            None,
            &mut theta,
            &mut coef,
        );
        let mut w = vec![0.0; n];
        kernel::strain_energy_density(&c, &self.bonds, &self.u, &theta, &mut w);
        w.iter().zip(&self.volumes).map(|(w, v)| w * v).sum()
    }

    /// Kinetic energy Σ_i ρ_i|v_i|²V_i/2, J (J/m in 2D).
    pub fn kinetic_energy(&self) -> f64 {
        let dim = self.dim;
        self.v
            .chunks_exact(dim)
            .zip(&self.volumes)
            .zip(&self.block_ids)
            .map(|((v, vol), &b)| {
                0.5 * self.materials[b as usize].density
                    * v.iter().map(|c| c * c).sum::<f64>()
                    * vol
            })
            .sum()
    }

    /// Fragments: connected components over intact bonds, by descending mass
    /// ([`crate::fragments::fragments`]).
    pub fn fragments(&self) -> Vec<crate::fragments::Fragment> {
        crate::fragments::fragments(
            &self.bonds,
            &self.masses(),
            &self.v,
            self.dim,
            &self.positions,
        )
    }

    /// Particle masses ρ_i V_i, kg (kg/m in 2D).
    pub fn masses(&self) -> Vec<f64> {
        self.volumes
            .iter()
            .zip(&self.block_ids)
            .map(|(v, &b)| v * self.materials[b as usize].density)
            .collect()
    }

    /// max_damage [-], mean_damage [-], broken_bonds [-], strain_energy [J or J/m],
    /// kinetic_energy [J or J/m], then the configured `[[qoi]]` values.
    pub fn qois(&self) -> Vec<Qoi> {
        let d = &self.damage;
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
        let eu = if self.dim == 3 { "J" } else { "J/m" };
        let mut out = vec![
            q("max_damage", "-", max),
            q("mean_damage", "-", mean),
            q("broken_bonds", "-", self.broken as f64),
            q("strain_energy", eu, self.strain_energy()),
            q("kinetic_energy", eu, self.kinetic_energy()),
        ];
        for qc in &self.qoi {
            out.extend(crate::wiring::configured_qoi(self, qc));
        }
        out
    }

    // Accessors for the wiring module.
    pub(crate) fn parts_mut(&mut self) -> ModelParts<'_> {
        ModelParts {
            dim: self.dim,
            positions: &self.positions,
            positions_soa: &self.positions_soa,
            volumes: &self.volumes,
            block_ids: &self.block_ids,
            bonds: &mut self.bonds,
            m: &self.m,
            materials: &self.materials,
            weight: self.weight,
            rule: self.rule,
            sc: &self.sc,
            u: &mut self.u,
            v: &mut self.v,
            pressure: &self.pressure,
            dtemp: self.dtemp.as_deref(),
            body: self.body.as_deref(),
            constraints: &mut self.constraints,
            max_iterations: self.adr_max_iterations,
            tolerance: self.adr_tolerance,
        }
    }

    pub(crate) fn finish_load_step(&mut self, directed_broken: u64) -> u64 {
        let newly = directed_broken / 2;
        if newly > 0 {
            self.update_damage();
            self.broken += newly;
        }
        self.forces_current = false;
        newly
    }
}

/// Mutable view of a model for the integrators in [`crate::wiring`].
pub(crate) struct ModelParts<'a> {
    pub dim: usize,
    pub positions: &'a [f64],
    pub positions_soa: &'a Soa,
    pub volumes: &'a [f64],
    pub block_ids: &'a [u32],
    pub bonds: &'a mut BondList,
    pub m: &'a [f64],
    pub materials: &'a [BlockMaterial],
    pub weight: WeightFn,
    pub rule: StretchRule,
    pub sc: &'a [f32],
    pub u: &'a mut Vec<f64>,
    pub v: &'a mut Vec<f64>,
    pub pressure: &'a [f64],
    pub dtemp: Option<&'a [f64]>,
    pub body: Option<&'a [f64]>,
    pub constraints: &'a mut Constraints,
    pub max_iterations: u32,
    pub tolerance: f64,
}
