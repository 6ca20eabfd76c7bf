//! [`SolidModel`]: particles + compact bonds + state, advanced over time windows.
//!
//! Setup: particles from a lattice (kept in raster order) or a mesh (sorted into a
//! Morton-of-cells locality order), blocks assigned, bonds built ([`crate::bond_list`]),
//! notches, weighted volumes, per-particle critical stretch, constraints, initial fields.
//! All per-particle outputs are in the sorted order, which [`SolidModel::positions`]
//! reports. Submodules: `build` ([`SolidModel::new`]), `state` (the state, snapshot and
//! restore), `record` (the fields of a record, [`SolidModel::record_fields`]).

mod build;
pub use build::KnownParticles;
mod record;
mod state;

pub use state::SolidState;

use crate::bond_list::BondList;
use crate::boundary::Constraints;
use crate::config::IntegratorKind;
use crate::error::SolidError;
use crate::integrator::{kick, kick_drift};
use crate::kernel::{
    self, dilatation_and_coefficients, force_and_break, BlockMaterial, Ctx, Soa, StretchRule,
    WeightFn,
};
use crate::lps::LpsParams;
use proto::QoiValue;
use rayon::prelude::*;

/// Sub-step count n = ceil(window/Δt − this): a sub-step may exceed Δt by this relative
/// amount (far inside the safety factor).
const SUBSTEP_ROUNDING_TOL: f64 = 1.0e-9;

/// What one [`SolidModel::advance`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolidStepStats {
    /// Sub-steps taken (Verlet) or load steps (ADR: 1).
    pub substeps: u32,
    /// Bonds (undirected) broken during the window.
    pub newly_broken: u64,
    /// ADR iterations in the window (0 for Verlet).
    pub iterations: u64,
    /// Bonds (undirected) still beyond their critical stretch in the window's final state,
    /// which the next window breaks at its start: with `integrator.lagged_breaking`, or
    /// after `max_break_rounds` rounds. 0 otherwise (every other kind breaks them in the
    /// window).
    pub pending_breaks: u64,
}

/// State-based peridynamic solid (LPS, 2D or 3D; by default with the position-aware
/// lattice and surface correction, [`crate::correction`]) with critical-stretch fracture,
/// pore-pressure and thermal loading, explicit or quasi-static time integration.
///
/// Its data fall in three parts: [`Params`] (built once from the config), the
/// [`SolidState`] (what evolves, and what [`SolidModel::snapshot`] saves), and rebuildable
/// caches. The bond store's layout is a parameter; its intact masks are the state's
/// (`SolidState::regular_intact`, `irregular_intact`): the kernels break bonds in the
/// store, and every public call that may break some copies the masks into the state
/// before it returns.
///
/// Parallel kernels run on the current rayon pool (install a pool around the calls to
/// choose the thread count); results do not depend on it.
#[derive(Debug, Clone)]
pub struct SolidModel {
    pub(crate) params: Params,
    pub(crate) bonds: BondList,
    state: SolidState,
    cache: Caches,
}

/// What a model is built from and never changes (constraint captures excepted, which
/// the state mirrors).
#[derive(Debug, Clone)]
pub(crate) struct Params {
    pub dim: usize,
    pub positions: Vec<f64>,
    /// The reference positions by component (for the kernels).
    pub positions_soa: Soa,
    pub volumes: Vec<f64>,
    pub block_ids: Vec<u32>,
    pub block_names: Vec<String>,
    pub m: Vec<f64>,
    pub materials: Vec<BlockMaterial>,
    /// Stress-free temperature per block, K (0 for a block without thermal expansion).
    pub reference_temperature: Vec<f64>,
    pub inv_rho: Vec<f64>,
    pub params0: LpsParams,
    pub weight: WeightFn,
    pub rule: StretchRule,
    pub sc: Vec<f32>,
    pub body: Option<Vec<f64>>,
    /// Traction / pressure loads; their values at the state's `load_time` are in `body`.
    pub loads: crate::traction::Loads,
    /// Rigid plates: sets that move as one along a component under a total force.
    pub plates: Vec<crate::plate::RigidPlate>,
    /// Rules and dofs; the captured u0 and t0 are state (mirrored in [`SolidState`]).
    pub constraints: Constraints,
    /// What the model derived from its table (critical stretch from a fracture energy,
    /// the KL field's eigenvalues), for the run's summary.
    pub derived: Vec<proto::DerivedValue>,
    pub damping: f64,
    pub kind: IntegratorKind,
    pub adr_max_iterations: u32,
    pub adr_tolerance: f64,
    /// ADR: the tolerance of the rounds that still break bonds (`integrator.break_tolerance`).
    pub adr_break_tolerance: Option<f64>,
    /// ADR: the most rounds that break bonds per window (`integrator.max_break_rounds`).
    pub adr_max_break_rounds: Option<u32>,
    /// ADR: windows shorter than this (s) switch the model to Verlet for good.
    pub dynamic_below: Option<f64>,
    /// `integrator.lagged_breaking`: break at the window's start, then relax once.
    pub lagged_breaking: bool,
    /// `[[crack_path]]`: the bonds that may break (intact-mask layout), or `None`: all.
    pub crack_path: Option<(Vec<u8>, Vec<u8>)>,
    /// The configured `[[qoi]]`, resolved on the particles.
    pub qoi: Vec<crate::wiring::QoiPlan>,
    /// Raw stable-step estimate (no safety factor), s.
    pub dt_estimate: f64,
    /// Sub-step bound actually used, s.
    pub dt_stable: f64,
    /// The frozen position-aware weights (`correction = "position_aware"`), or `None`
    /// for plain LPS.
    pub correction: Option<crate::correction::PositionAware>,
    /// `model.fluid_in_cracks`: the pore pressure acts across broken bonds
    /// ([`crate::crack_pressure`]).
    pub fluid_in_cracks: bool,
}

/// Scratch of the force passes, rebuilt from the state on demand.
#[derive(Debug, Clone)]
struct Caches {
    /// `u` by component, refreshed before each dilatation pass.
    u_soa: Soa,
    theta: Vec<f64>,
    coef: Vec<[f64; 2]>,
    /// `integrator.kind = "newton"`: pattern, colouring and the factor of the last bond
    /// state, built on the first load step.
    newton: NewtonCache,
}

/// The Newton solver as a cache: a clone starts without it (it is rebuilt on demand).
#[derive(Debug, Default)]
pub(crate) struct NewtonCache(pub Option<crate::newton::NewtonSolver>);

impl Clone for NewtonCache {
    fn clone(&self) -> Self {
        NewtonCache(None)
    }
}

impl Caches {
    fn new(n: usize) -> Caches {
        Caches {
            u_soa: Soa::default(),
            theta: vec![0.0; n],
            coef: vec![[0.0; 2]; n],
            newton: NewtonCache::default(),
        }
    }

    /// Forgets the last force pass (θ and coefficients read 0 until the next one).
    fn invalidate(&mut self) {
        self.u_soa = Soa::default();
        self.theta.iter_mut().for_each(|t| *t = 0.0);
        self.coef.iter_mut().for_each(|c| *c = [0.0; 2]);
    }
}

/// The kernels' [`Ctx`] of a model, borrowing only the fields it names (so a caller can
/// hold `&mut` to the bonds or the outputs at the same time).
macro_rules! model_ctx {
    ($m:expr) => {
        Ctx {
            dim: $m.params.dim,
            positions: &$m.params.positions,
            positions_soa: &$m.params.positions_soa,
            volumes: &$m.params.volumes,
            block: &$m.params.block_ids,
            weight: $m.params.weight,
            materials: &$m.params.materials,
            m: &$m.params.m,
            correction: $m.params.correction.as_ref().map(|c| &c.weights),
            only_blocks: None,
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

impl SolidModel {
    fn ctx(&self) -> Ctx<'_> {
        model_ctx!(self)
    }

    fn update_damage(&mut self) {
        kernel::damage(&self.bonds, &self.params.volumes, &mut self.state.damage);
    }

    /// Spatial dimension (2 or 3).
    pub fn dim(&self) -> usize {
        self.params.dim
    }

    /// Parameters derived from the table at construction: `critical_stretch` from a
    /// fracture energy; for a random critical stretch the KL eigenvalues (`kl_eigenvalues`,
    /// m^dim), `kl_terms`, `kl_captured_variance` and the sampled `critical_stretch_min`,
    /// `_mean`, `_max` (suffixed `.<block>` when the model has several blocks).
    pub fn derived(&self) -> &[proto::DerivedValue] {
        &self.params.derived
    }

    /// Number of particles.
    pub fn num_particles(&self) -> usize {
        self.params.volumes.len()
    }

    /// Number of directed bonds (initial families; broken ones included).
    pub fn num_directed_bonds(&self) -> u64 {
        self.bonds.num_directed() as u64
    }

    /// Reference positions, `dim` per particle, m (locality order).
    pub fn positions(&self) -> &[f64] {
        &self.params.positions
    }

    /// Particle volumes, m^3 (m^2 per unit thickness in 2D).
    pub fn volumes(&self) -> &[f64] {
        &self.params.volumes
    }

    /// Block (material) id per particle: 0 = `[material]`, k = `block[k − 1]`.
    pub fn block_ids(&self) -> &[u32] {
        &self.params.block_ids
    }

    /// Block names by id (`"default"` first).
    pub fn block_names(&self) -> &[String] {
        &self.params.block_names
    }

    /// Families (compact directed bonds, CSR; negative length = broken).
    pub fn bonds(&self) -> &BondList {
        &self.bonds
    }

    /// Intact flag of every directed bond ([`BondList::intact_flags`]).
    pub fn intact(&self) -> Vec<bool> {
        self.bonds.intact_flags()
    }

    /// Weighted volume m per particle (initial family, with β when configured): the m of
    /// plain LPS (the correction keeps its own normalisation in its weights).
    pub fn weighted_volume(&self) -> &[f64] {
        &self.params.m
    }

    /// Critical stretch per particle (a bond uses the min of its ends, or the max across
    /// blocks with `interface = "stronger"`).
    pub fn critical_stretch(&self) -> &[f32] {
        &self.params.sc
    }

    /// LPS constants of block 0 (κ: κ' in 2D, K in 3D; μ; α: α' in plane stress).
    pub fn params(&self) -> &LpsParams {
        &self.params.params0
    }

    /// Sets the pore pressure, Pa, one value per particle (all finite). Zero until set.
    pub fn set_pore_pressure(&mut self, p: &[f64]) -> Result<(), SolidError> {
        check_field("pore_pressure", p, self.num_particles())?;
        self.state.pore_pressure.copy_from_slice(p);
        self.params.loads.set_pore_pressure(p);
        self.state.force_current = false;
        Ok(())
    }

    /// Pore pressure, Pa, per particle.
    pub fn pore_pressure(&self) -> &[f64] {
        &self.state.pore_pressure
    }

    /// Sets the temperature change ΔT, K, per particle: thermal strain α_T ΔT per
    /// direction (ψ = K(θ − 3α_TΔT) − αp in 3D). Off (no storage) until first set.
    pub fn set_temperature_change(&mut self, dt: &[f64]) -> Result<(), SolidError> {
        check_field("temperature_change", dt, self.num_particles())?;
        self.state.temperature_change = Some(dt.to_vec());
        self.state.force_current = false;
        Ok(())
    }

    /// Sets the temperature T, K, per particle: [`SolidModel::set_temperature_change`]
    /// with ΔT = T − T_ref of the particle's block (`material.reference_temperature`).
    pub fn set_temperature(&mut self, t: &[f64]) -> Result<(), SolidError> {
        check_field("temperature", t, self.num_particles())?;
        let dt: Vec<f64> = t
            .iter()
            .zip(&self.params.block_ids)
            .map(|(t, &b)| t - self.params.reference_temperature[b as usize])
            .collect();
        self.set_temperature_change(&dt)
    }

    /// Overwrites the displacement, m, `dim` per particle (initial conditions; constrained
    /// components are reset at the next `advance`).
    pub fn set_displacement(&mut self, u: &[f64]) -> Result<(), SolidError> {
        check_field("displacement", u, self.state.displacement.len())?;
        self.state.displacement.copy_from_slice(u);
        self.state.force_current = false;
        Ok(())
    }

    /// Overwrites the velocity, m/s, `dim` per particle.
    pub fn set_velocity(&mut self, v: &[f64]) -> Result<(), SolidError> {
        check_field("velocity", v, self.state.velocity.len())?;
        self.state.velocity.copy_from_slice(v);
        Ok(())
    }

    /// Sub-step bound used by Verlet: the fixed `time_step`, or safety factor × the
    /// Silling–Askari estimate, s.
    pub fn stable_time_step(&self) -> f64 {
        self.params.dt_stable
    }

    /// Silling–Askari stable-step estimate without the safety factor, s; with the
    /// correction each particle's term is scaled by its stiffness ratio
    /// ([`crate::correction::PositionAware::stiffness_ratio`]).
    pub fn stable_time_step_estimate(&self) -> f64 {
        self.params.dt_estimate
    }

    /// Force coefficients of the last force pass: [A_i, B_i] for plain LPS (t_ij = β ω
    /// (A_i r0 + B_i e)), [p_i, θ_i/d] with the position-aware correction (t_ij = p_i ω̂ r0
    /// + 2μσ (e − θ_i r0/d), [`crate::kernel::ParticleWeights`]).
    pub fn coefficients(&self) -> &[[f64; 2]] {
        &self.cache.coef
    }

    /// Influence / partial-volume settings.
    pub fn weight_fn(&self) -> WeightFn {
        self.params.weight
    }

    /// Recomputes θ, the coefficients and the force density of the current state (no
    /// breaking, no time advance).
    pub fn evaluate_forces(&mut self) {
        self.compute_forces();
    }

    /// Internal (peridynamic) force density of the current displacement, bonds and inputs
    /// (pore pressure, temperature), without body force, traction or pressure, `dim` per
    /// particle, N/m^3: the force passes of [`SolidModel::evaluate_forces`] run afresh
    /// (no breaking; the model is not changed). Allocates.
    pub fn internal_force_density(&self) -> Vec<f64> {
        let (n, dim) = (self.num_particles(), self.params.dim);
        let u = Soa::from_aos(dim, &self.state.displacement);
        let (mut theta, mut coef) = (vec![0.0; n], vec![[0.0; 2]; n]);
        let c = self.ctx();
        dilatation_and_coefficients(
            &c,
            &self.bonds,
            &u,
            &self.state.pore_pressure,
            self.state.temperature_change.as_deref(),
            &mut theta,
            &mut coef,
        );
        let mut f = vec![0.0; n * dim];
        kernel::force_only(&c, &self.bonds, &u, &coef, None, &mut f);
        f
    }

    /// Per-particle damage, 1 − Σ_intact V_j / Σ_all V_j (LAMMPS `damage/atom`).
    pub fn damage(&self) -> &[f64] {
        &self.state.damage
    }

    /// Displacement, `dim` per particle, m.
    pub fn displacement(&self) -> &[f64] {
        &self.state.displacement
    }

    /// Velocity, `dim` per particle, m/s.
    pub fn velocity(&self) -> &[f64] {
        &self.state.velocity
    }

    /// Dilatation of the last force pass, per particle (dimensionless). It is the cache
    /// of the kernels: 0 before the first force pass and after [`SolidModel::restore`], and
    /// not refreshed by [`SolidModel::set_displacement`] (nor by the bonds a step breaks
    /// after its force pass); [`SolidModel::current_dilatation`] computes θ of the current
    /// state.
    pub fn dilatation(&self) -> &[f64] {
        &self.cache.theta
    }

    /// Force density of the last force pass, `dim` per particle, N/m^3.
    pub fn force_density(&self) -> &[f64] {
        &self.state.force
    }

    /// Broken bonds (undirected), pre-notch included.
    pub fn broken_bonds(&self) -> u64 {
        self.state.broken_bonds
    }

    /// Pass 1 for the current `u` (θ, coefficients).
    fn pass1(&mut self) {
        self.cache
            .u_soa
            .assign(self.params.dim, &self.state.displacement);
        let c = model_ctx!(self);
        dilatation_and_coefficients(
            &c,
            &self.bonds,
            &self.cache.u_soa,
            &self.state.pore_pressure,
            self.state.temperature_change.as_deref(),
            &mut self.cache.theta,
            &mut self.cache.coef,
        );
    }

    /// Dilatation pass + force pass (no breaking) for the current `u`.
    pub(crate) fn compute_forces(&mut self) {
        self.pass1();
        let mut f = std::mem::take(&mut self.state.force);
        let c = self.ctx();
        kernel::force_only(
            &c,
            &self.bonds,
            &self.cache.u_soa,
            &self.cache.coef,
            self.params.body.as_deref(),
            &mut f,
        );
        self.state.force = f;
        self.add_crack_pressure();
        self.apply_plates();
        self.state.force_current = true;
    }

    /// With `model.fluid_in_cracks`, the broken bonds' share of the pore pressure
    /// ([`crate::crack_pressure`]) added to the force density.
    fn add_crack_pressure(&mut self) {
        let p = &self.params;
        if !p.fluid_in_cracks || self.state.pore_pressure.iter().all(|&x| x == 0.0) {
            return;
        }
        crate::crack_pressure::add_crack_pressure(
            p.dim,
            &p.positions,
            &p.volumes,
            &p.m,
            p.weight,
            &self.bonds,
            &self.state.pore_pressure,
            &mut self.state.force,
        );
    }

    /// The rigid plates' share of the force density ([`crate::plate::apply`] with the
    /// particles' densities, at the load time).
    fn apply_plates(&mut self) {
        let p = &self.params;
        if p.plates.is_empty() {
            return;
        }
        let density = |dof: usize| 1.0 / p.inv_rho[p.block_ids[dof / p.dim] as usize];
        crate::plate::apply(
            &p.plates,
            p.dim,
            self.state.load_time,
            &p.volumes,
            density,
            &mut self.state.force,
        );
    }

    /// Pass 1 + fused force/break pass; returns directed bonds broken.
    fn step_forces(&mut self) -> u64 {
        self.pass1();
        let c = model_ctx!(self);
        let broke = force_and_break(
            &c,
            &mut self.bonds,
            &self.cache.u_soa,
            &self.cache.coef,
            &self.params.sc,
            self.params.rule,
            self.params.body.as_deref(),
            &mut self.state.force,
        );
        self.add_crack_pressure();
        self.apply_plates();
        broke
    }

    /// The first particle with a non-finite value in `a` (`dim` values per particle).
    /// Chunked so that the common all-finite case is a vectorised scan.
    fn first_bad(&self, a: &[f64]) -> Option<usize> {
        const SCAN: usize = 8192;
        let chunk = a
            .par_chunks(SCAN)
            .position_first(|c| !c.iter().fold(true, |ok, x| ok & x.is_finite()))?;
        let inner = a[chunk * SCAN..].iter().position(|x| !x.is_finite())?;
        Some((chunk * SCAN + inner) / self.params.dim)
    }

    /// [`SolidError::Unstable`] (and forces marked stale) if the displacement, or with
    /// `velocity` the velocity, holds a non-finite value at time `t`.
    fn ensure_finite(&mut self, velocity: bool, t: f64, dt: f64) -> Result<(), SolidError> {
        let bad = self.first_bad(if velocity {
            &self.state.velocity
        } else {
            &self.state.displacement
        });
        match bad {
            None => Ok(()),
            Some(particle) => {
                self.state.force_current = false;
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
        let result = self.advance_window(t_start, t_end);
        self.sync_state_from_stores();
        result
    }

    /// [`SolidModel::advance`] before the state copies what the stores changed.
    fn advance_window(&mut self, t_start: f64, t_end: f64) -> Result<SolidStepStats, SolidError> {
        if !(t_start.is_finite() && t_end.is_finite() && t_end >= t_start) {
            return Err(SolidError::InvalidWindow { t_start, t_end });
        }
        let window = t_end - t_start;
        if window == 0.0 {
            return Ok(SolidStepStats::default());
        }
        if self.params.kind != IntegratorKind::Verlet && !self.state.dynamic {
            if !self.params.dynamic_below.is_some_and(|w| window < w) {
                return crate::load_step::adr_load_step(self, t_start, t_end);
            }
            // From here on dynamics, starting at rest from the relaxed state (the ADR's
            // velocities are fictitious).
            self.state.dynamic = true;
            self.state.velocity.fill(0.0);
            self.state.force_current = false;
        }
        // The tolerance keeps a window of exactly k steps (up to round-off) at k.
        let required = if self.params.dt_stable.is_finite() {
            (window / self.params.dt_stable - SUBSTEP_ROUNDING_TOL)
                .ceil()
                .max(1.0)
        } else {
            1.0
        };
        if required > u32::MAX as f64 {
            return Err(SolidError::TooManySubsteps {
                window,
                required,
                dt_stable: self.params.dt_stable,
            });
        }
        let n = required as u32;
        let dt = window / n as f64;

        let loads_changed = self.set_load_time(t_start);
        if self.params.constraints.apply(
            t_start,
            &mut self.state.displacement,
            &mut self.state.velocity,
        ) || !self.state.force_current
            || loads_changed
        {
            self.compute_forces();
        }
        let mut directed_broken = 0u64;
        let dim = self.params.dim;
        for k in 1..=n {
            let t = if k == n {
                t_end
            } else {
                t_start + k as f64 * dt
            };
            kick_drift(
                dt,
                self.params.damping,
                dim,
                &self.params.block_ids,
                &self.params.inv_rho,
                &self.state.force,
                &mut self.state.displacement,
                &mut self.state.velocity,
            );
            self.params.constraints.apply(
                t,
                &mut self.state.displacement,
                &mut self.state.velocity,
            );
            self.ensure_finite(false, t, dt)?;
            self.set_load_time(t);
            directed_broken += self.step_forces();
            kick(
                dt,
                self.params.damping,
                dim,
                &self.params.block_ids,
                &self.params.inv_rho,
                &self.state.force,
                &mut self.state.velocity,
            );
            self.params
                .constraints
                .apply_velocity(t, &mut self.state.velocity);
            self.ensure_finite(true, t, dt)?;
        }
        self.state.force_current = true;
        // Both copies of a bond break in the same pass, so the directed count is even.
        debug_assert_eq!(directed_broken % 2, 0);
        let newly_broken = directed_broken / 2;
        if newly_broken > 0 {
            self.update_damage();
            self.state.broken_bonds += newly_broken;
        }
        Ok(SolidStepStats {
            substeps: n,
            newly_broken,
            iterations: 0,
            pending_breaks: 0,
        })
    }

    /// Stored elastic energy Σ_i W_i V_i of the current displacement, J (J/m per unit
    /// thickness in 2D); pore-pressure and thermal work not included.
    pub fn strain_energy(&self) -> f64 {
        self.strain_energy_with(&self.current_dilatation())
    }

    /// [`SolidModel::strain_energy`] with θ of the current displacement given.
    fn strain_energy_with(&self, theta: &[f64]) -> f64 {
        let w = self.strain_energy_density_with(theta);
        w.iter().zip(&self.params.volumes).map(|(w, v)| w * v).sum()
    }

    /// Stored elastic energy density W_i of the current displacement per particle, J/m^3
    /// (J/m^3 per unit thickness in 2D): plain LPS κθ²/2 + (c_d μ/(2m)) Σ V β ω e_d², or
    /// with the position-aware correction κθ²/2 + μ Σ V β σ e_d² (plus, for a particle
    /// that lost bonds, the frozen-m^σ term that keeps the forces its exact gradient,
    /// [`crate::correction`]); pore-pressure and thermal work not included. Allocates.
    pub fn strain_energy_density(&self) -> Vec<f64> {
        self.strain_energy_density_with(&self.current_dilatation())
    }

    fn strain_energy_density_with(&self, theta: &[f64]) -> Vec<f64> {
        let c = self.ctx();
        let mut w = vec![0.0; self.num_particles()];
        kernel::strain_energy_density(&c, &self.bonds, &self.state.displacement, theta, &mut w);
        w
    }

    /// The position-aware correction of the model (`None` with `correction = "none"`).
    pub fn correction(&self) -> Option<&crate::correction::PositionAware> {
        self.params.correction.as_ref()
    }

    /// Kinetic energy Σ_i ρ_i|v_i|²V_i/2, J (J/m in 2D).
    pub fn kinetic_energy(&self) -> f64 {
        let dim = self.params.dim;
        self.state
            .velocity
            .chunks_exact(dim)
            .zip(&self.params.volumes)
            .zip(&self.params.block_ids)
            .map(|((v, vol), &b)| {
                0.5 * self.params.materials[b as usize].density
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
            &self.state.velocity,
            self.params.dim,
            &self.params.positions,
        )
    }

    /// [`SolidModel::fragments`] of one block's particles (by name, `"default"` for block
    /// 0; `None` or an unknown name: every particle), over the bonds between them, without
    /// one-particle fragments (the other particles are left out).
    pub fn fragments_of_block(&self, block: Option<&str>) -> Vec<crate::fragments::Fragment> {
        let Some(id) = block.and_then(|b| self.params.block_names.iter().position(|n| n == b))
        else {
            return self.fragments();
        };
        let keep: Vec<bool> = self
            .params
            .block_ids
            .iter()
            .map(|&b| b as usize == id)
            .collect();
        let graph = crate::fragments::Masked {
            graph: &self.bonds,
            keep: &keep,
        };
        let mut fr = crate::fragments::fragments(
            &graph,
            &self.masses(),
            &self.state.velocity,
            self.params.dim,
            &self.params.positions,
        );
        // The left-out particles are isolated: drop every one-particle fragment.
        fr.retain(|f| f.particles > 1);
        fr
    }

    /// Particle masses ρ_i V_i, kg (kg/m in 2D).
    pub fn masses(&self) -> Vec<f64> {
        self.params
            .volumes
            .iter()
            .zip(&self.params.block_ids)
            .map(|(v, &b)| v * self.params.materials[b as usize].density)
            .collect()
    }

    /// max_damage [-], mean_damage [-], broken_bonds [-], strain_energy [J or J/m],
    /// kinetic_energy [J or J/m], with `integrator.dynamic_below` dynamic [-] (1 once the
    /// ADR has switched to dynamics), then the configured `[[qoi]]` values in config order
    /// (probes in their field's unit; `dilatation` probes read θ of the current
    /// displacement, as the strain energy does).
    pub fn qois(&self) -> Vec<QoiValue> {
        let theta = self.current_dilatation();
        let d = &self.state.damage;
        let max = d.iter().copied().fold(0.0, f64::max);
        let mean = if d.is_empty() {
            0.0
        } else {
            d.iter().sum::<f64>() / d.len() as f64
        };
        let q = QoiValue::new;
        let eu = if self.params.dim == 3 { "J" } else { "J/m" };
        let mut out = vec![
            q("max_damage", "-", max),
            q("mean_damage", "-", mean),
            q("broken_bonds", "-", self.state.broken_bonds as f64),
            q("strain_energy", eu, self.strain_energy_with(&theta)),
            q("kinetic_energy", eu, self.kinetic_energy()),
        ];
        if self.params.dynamic_below.is_some() {
            out.push(q("dynamic", "-", f64::from(u8::from(self.state.dynamic))));
        }
        out.extend(crate::wiring::planned_qois(self, &self.params.qoi, &theta));
        out
    }

    // Accessors for the wiring module.
    pub(crate) fn parts_mut(&mut self) -> ModelParts<'_> {
        ModelParts {
            dim: self.params.dim,
            positions: &self.params.positions,
            positions_soa: &self.params.positions_soa,
            volumes: &self.params.volumes,
            block_ids: &self.params.block_ids,
            bonds: &mut self.bonds,
            m: &self.params.m,
            materials: &self.params.materials,
            weight: self.params.weight,
            rule: self.params.rule,
            sc: &self.params.sc,
            u: &mut self.state.displacement,
            v: &mut self.state.velocity,
            pressure: &self.state.pore_pressure,
            dtemp: self.state.temperature_change.as_deref(),
            body: self.params.body.as_deref(),
            plates: &self.params.plates,
            load_time: self.state.load_time,
            constraints: &mut self.params.constraints,
            max_iterations: self.params.adr_max_iterations,
            tolerance: self.params.adr_tolerance,
            break_tolerance: self.params.adr_break_tolerance,
            max_break_rounds: self.params.adr_max_break_rounds,
            lagged_breaking: self.params.lagged_breaking,
            crack_path: self.params.crack_path.as_ref(),
            newton: (self.params.kind == IntegratorKind::Newton).then_some(&mut self.cache.newton),
            fluid_in_cracks: self.params.fluid_in_cracks,
            correction: self.params.correction.as_ref().map(|c| &c.weights),
            stiffness_ratio: self
                .params
                .correction
                .as_ref()
                .map(|c| c.stiffness_ratio.as_slice()),
        }
    }

    pub(crate) fn finish_load_step(&mut self, directed_broken: u64) -> u64 {
        let newly = directed_broken / 2;
        if newly > 0 {
            self.update_damage();
            self.state.broken_bonds += newly;
        }
        self.state.force_current = false;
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
    pub plates: &'a [crate::plate::RigidPlate],
    /// The time the loads are at, s.
    pub load_time: f64,
    pub constraints: &'a mut Constraints,
    pub max_iterations: u32,
    pub tolerance: f64,
    /// ADR: the tolerance of the rounds that still break bonds.
    pub break_tolerance: Option<f64>,
    /// ADR: the most rounds that break bonds per window.
    pub max_break_rounds: Option<u32>,
    /// `integrator.lagged_breaking`.
    pub lagged_breaking: bool,
    /// `[[crack_path]]`'s breakable bonds.
    pub crack_path: Option<&'a (Vec<u8>, Vec<u8>)>,
    /// `kind = "newton"`: the solver's cache (`None` for ADR).
    pub newton: Option<&'a mut NewtonCache>,
    /// `model.fluid_in_cracks`.
    pub fluid_in_cracks: bool,
    /// The kernels' [`Ctx::correction`].
    pub correction: Option<&'a crate::kernel::WeightTable>,
    /// Per-particle stiffness ratio of the correction (scales the ADR density), or
    /// `None` for plain LPS.
    pub stiffness_ratio: Option<&'a [f64]>,
}
