//! The flow model: state, setup, the pressure-only fast path, post-processing.
//! The coupled Newton path (thermal and/or reaction) is in `newton.rs`.

use crate::assembly::{element_matrices, facet_integrals, Pattern, Reduced};
use crate::bc::Value;
use crate::config::{BcField, BcKind, FlowConfig, PermeabilityModel};
use crate::newton::Coupled;
use crate::qoi::{self, QoiPlan};
use crate::solver::CholeskySolver;
use crate::{FlowError, FlowStepStats, Qoi, SystemView};
use mesh::{shape, Mesh, MAX_DIM, MAX_NODES_PER_CELL};
use std::collections::BTreeMap;
use std::time::Instant;

/// Largest number of sub-steps one `advance` may take.
const MAX_SUBSTEPS: f64 = 1.0e7;
/// Relative tolerance under which two values of 1/Δt share a factorisation.
const INV_DT_REL_TOL: f64 = 1e-10;

/// A boundary condition resolved on the mesh.
#[derive(Debug, Clone)]
pub(crate) struct Bc {
    pub(crate) tag: String,
    pub(crate) field: BcField,
    pub(crate) kind: BcKind,
    pub(crate) value: Value,
    /// Robin h (0 otherwise).
    pub(crate) h: f64,
    /// Dirichlet only: the nodes whose reaction this boundary reports. A node shared by two
    /// Dirichlet boundaries of the same field (a corner) belongs to the first one listed in
    /// the config, and takes that boundary's value.
    pub(crate) owned_nodes: Vec<usize>,
    /// `(node, ∫_Γ N_i dΓ)` over the boundary's nodes.
    pub(crate) load: Vec<(usize, f64)>,
    /// Boundary measure |Γ|, m^(dim−1).
    pub(crate) measure: f64,
    /// Robin only: `(i, j, ∫_Γ N_i N_j dΓ)` facet mass entries.
    pub(crate) facet_mass: Vec<(usize, usize, f64)>,
}

/// `(node, ∫_Γ N_i dΓ)` of a boundary, its measure, and its facet mass entries.
pub(crate) type BoundaryIntegrals = (Vec<(usize, f64)>, f64, Vec<(usize, usize, f64)>);

/// Facet integrals of a tagged boundary (`None` if the mesh has no such boundary).
pub(crate) fn boundary_integrals(mesh: &Mesh, tag: &str) -> Option<BoundaryIntegrals> {
    let b = mesh.boundary(tag)?;
    let npf = mesh.kind.nodes_per_facet();
    let dim = mesh.dim;
    let mut load = BTreeMap::new();
    let mut mass = Vec::new();
    let mut coords = vec![0.0; npf * dim];
    let (mut fm, mut fl) = ([0.0; 16], [0.0; 4]);
    let mut measure = 0.0;
    for f in b.facets.chunks_exact(npf) {
        for (k, &n) in f.iter().enumerate() {
            coords[k * dim..(k + 1) * dim].copy_from_slice(mesh.point(n as usize));
        }
        facet_integrals(&coords, npf, dim, &mut fm, &mut fl);
        for i in 0..npf {
            *load.entry(f[i] as usize).or_insert(0.0) += fl[i];
            measure += fl[i];
            for j in 0..npf {
                mass.push((f[i] as usize, f[j] as usize, fm[i * npf + j]));
            }
        }
    }
    Some((load.into_iter().collect(), measure, mass))
}

/// Pressure, temperature and reaction of a fixed mesh (see the crate documentation for the
/// equations and the two solution paths).
///
/// Boundary fluxes are the consistent nodal reactions of the full system, so the flux
/// balance over all boundaries closes to round-off.
#[derive(Debug)]
pub struct FlowModel {
    pub(crate) mesh: Mesh,
    pub(crate) viscosity: f64,
    pub(crate) perm_model: PermeabilityModel,
    /// Per-cell k0, kf, m².
    pub(crate) k0: Vec<f64>,
    pub(crate) kf: Vec<f64>,
    pub(crate) damage: Vec<f64>,
    pub(crate) opening: Vec<f64>,
    pub(crate) storage_any: bool,
    pub(crate) max_step: Option<f64>,
    pub(crate) min_step: Option<f64>,
    pub(crate) newton_tol: f64,
    pub(crate) max_newton: u32,
    pub(crate) growth: f64,
    /// Per-cell permeability, m².
    pub(crate) perm: Vec<f64>,
    pub(crate) cell_volume: Vec<f64>,
    /// Incremented whenever `perm` changes.
    pub(crate) perm_version: u64,
    /// `perm_version` assembled into `k_full`.
    pub(crate) k_full_version: u64,
    /// Unit-conductivity element stiffness, `npc²` per cell.
    pub(crate) elem_stiff: Vec<f64>,
    /// `ρ_f g · ∫ ∇N_i` per cell (`npc` per cell), empty without gravity.
    pub(crate) elem_grav: Vec<f64>,
    /// `∫ N_i` per cell (`npc` per cell), empty without the Biot term.
    pub(crate) elem_nint: Vec<f64>,
    pub(crate) pattern: Pattern,
    /// Full stiffness `Σ (k_e/μ) K_e`, pattern `pattern`.
    pub(crate) k_full: Vec<f64>,
    /// Full storage mass `Σ S_s,e M_e`.
    pub(crate) m_full: Vec<f64>,
    /// Lumped volume `∫ N_i` per node.
    pub(crate) lumped: Vec<f64>,
    /// Constant sources (`q_src`), per node.
    pub(crate) f_src: Vec<f64>,
    /// Gravity load `Σ (k_e/μ) ρ_f g · ∫ ∇N_i`, per node (follows the permeability).
    pub(crate) f_grav: Vec<f64>,
    /// Biot source `−α_B Δε_v/Δt_window ∫ N_i`, per node (set per window).
    pub(crate) f_biot: Vec<f64>,
    /// Full load of the last step (sources + boundary fluxes), per node.
    pub(crate) f_full: Vec<f64>,
    pub(crate) biot: f64,
    pub(crate) strain: Vec<f64>,
    pub(crate) strain_committed: Vec<f64>,
    pub(crate) is_dirichlet: Vec<bool>,
    pub(crate) reduced: Reduced,
    pub(crate) red_values: Vec<f64>,
    pub(crate) solver: Option<CholeskySolver>,
    /// `(perm_version, (1/Δt).to_bits())` of the current factorisation.
    pub(crate) factored: Option<(u64, u64)>,
    pub(crate) p: Vec<f64>,
    /// Pressure at the start of the last step.
    pub(crate) p_old: Vec<f64>,
    /// 1/Δt of the last step (0 for a steady solve).
    pub(crate) last_inv_dt: f64,
    /// Reduced right-hand side as assembled, and the solution buffer.
    pub(crate) rhs: Vec<f64>,
    pub(crate) sol: Vec<f64>,
    pub(crate) bcs: Vec<Bc>,
    pub(crate) qois: Vec<QoiPlan>,
    /// Time reached by the last `advance` (0 initially).
    pub(crate) time: f64,
    /// Coupled Newton data (thermal and/or reaction on).
    pub(crate) coupled: Option<Coupled>,
    /// ρ_f g (zero without gravity).
    pub(crate) rho_g: [f64; 3],
}

impl FlowModel {
    /// Validates the config, builds the mesh, checks the config against it, and builds the
    /// element matrices, sparse pattern, boundary data and the symbolic factorisation. The
    /// initial state is uniform, except at Dirichlet nodes, which take their boundary value
    /// at t = 0.
    pub fn new(cfg: &FlowConfig) -> Result<FlowModel, FlowError> {
        cfg.validate()?;
        let mesh = cfg.mesh.build()?;
        FlowModel::with_mesh(cfg, mesh)
    }

    /// As [`FlowModel::new`] with a given mesh instead of `cfg.mesh`.
    pub fn with_mesh(cfg: &FlowConfig, mesh: Mesh) -> Result<FlowModel, FlowError> {
        cfg.validate()?;
        cfg.check_against_mesh(&mesh)?;
        let kind = mesh.kind;
        let dim = mesh.dim;
        let npc = kind.nodes_per_cell();
        let nn = mesh.num_nodes();
        let nc = mesh.num_cells();
        let pattern = Pattern::new(&mesh);

        // Per-cell properties with region overrides.
        let region_of = |c: usize| {
            let r = mesh.cell_regions.get(c).copied().unwrap_or(0) as usize;
            mesh.region_names.get(r).and_then(|n| cfg.regions.get(n))
        };
        let rock = &cfg.rock;
        let th = cfg.thermal.as_ref();
        let mut k0 = Vec::with_capacity(nc);
        let mut kf = Vec::with_capacity(nc);
        let mut ss = Vec::with_capacity(nc);
        let mut src = Vec::with_capacity(nc);
        let mut kappa = Vec::with_capacity(nc);
        let mut rho = Vec::with_capacity(nc);
        let mut rho_cp = Vec::with_capacity(nc);
        for c in 0..nc {
            let r = region_of(c);
            let get = |f: fn(&crate::config::RegionConfig) -> Option<f64>, d: f64| {
                r.and_then(f).unwrap_or(d)
            };
            k0.push(get(|r| r.permeability, rock.permeability));
            kf.push(get(
                |r| r.fractured_permeability,
                rock.fractured_permeability,
            ));
            ss.push(get(|r| r.specific_storage, rock.specific_storage));
            src.push(get(|r| r.source, rock.source));
            if let Some(th) = th {
                let d = get(|r| r.density, th.density);
                kappa.push(get(|r| r.conductivity, th.conductivity));
                rho.push(d);
                rho_cp.push(d * get(|r| r.heat_capacity, th.heat_capacity));
            }
        }

        let gravity_on = cfg.fluid.density > 0.0 && cfg.fluid.gravity.iter().any(|&g| g != 0.0);
        let mut rho_g = [0.0; 3];
        if gravity_on {
            for d in 0..dim {
                rho_g[d] = cfg.fluid.density * cfg.fluid.gravity[d];
            }
        }
        let biot = cfg.rock.biot_coefficient;
        let mut elem_stiff = vec![0.0; nc * npc * npc];
        let mut elem_grav = if gravity_on {
            vec![0.0; nc * npc]
        } else {
            vec![]
        };
        let mut elem_nint = if biot > 0.0 {
            vec![0.0; nc * npc]
        } else {
            vec![]
        };
        let mut m_full = vec![0.0; pattern.nnz()];
        let mut kt_full = vec![0.0; if th.is_some() { pattern.nnz() } else { 0 }];
        let mut mt_full = kt_full.clone();
        let mut lumped = vec![0.0; nn];
        let mut rho_lumped = vec![0.0; if th.is_some() { nn } else { 0 }];
        let mut f_src = vec![0.0; nn];
        let cell_volume: Vec<f64> = (0..nc).map(|c| mesh.cell_volume(c)).collect();
        let mut coords = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
        let mut mass = [0.0; MAX_NODES_PER_CELL * MAX_NODES_PER_CELL];
        let mut grad = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
        for c in 0..nc {
            mesh.cell_coords(c, &mut coords);
            let ke = &mut elem_stiff[c * npc * npc..(c + 1) * npc * npc];
            element_matrices(kind, &coords, ke, &mut mass, &mut grad).map_err(|e| {
                mesh::MeshError::InvalidCell {
                    cell: c,
                    corner: 0,
                    signed_area: e.det,
                    tolerance: 0.0,
                }
            })?;
            let nodes = mesh.cell_nodes(c);
            let scatter = &pattern.scatter[c * npc * npc..(c + 1) * npc * npc];
            for (k, &pos) in scatter.iter().enumerate() {
                m_full[pos] += ss[c] * mass[k];
                if th.is_some() {
                    kt_full[pos] += kappa[c] * ke[k];
                    mt_full[pos] += rho_cp[c] * mass[k];
                }
            }
            for (a, &n) in nodes.iter().enumerate() {
                let nint: f64 = mass[a * npc..(a + 1) * npc].iter().sum();
                lumped[n as usize] += nint;
                f_src[n as usize] += src[c] * nint;
                if th.is_some() {
                    rho_lumped[n as usize] += rho[c] * nint;
                }
                if gravity_on {
                    elem_grav[c * npc + a] = cfg.fluid.density
                        * (0..dim)
                            .map(|d| cfg.fluid.gravity[d] * grad[a * dim + d])
                            .sum::<f64>();
                }
                if biot > 0.0 {
                    elem_nint[c * npc + a] = nint;
                }
            }
        }

        // Boundary conditions.
        let t0 = 0.0;
        let mut is_dirichlet = vec![false; nn];
        let mut t_dirichlet = vec![false; nn];
        let mut p = vec![cfg.initial.pressure; nn];
        let mut temp = vec![cfg.initial.temperature.unwrap_or(0.0); nn];
        let mut bcs = Vec::with_capacity(cfg.boundary.len());
        for (i, b) in cfg.boundary.iter().enumerate() {
            let (load, measure, facet_mass) =
                boundary_integrals(&mesh, &b.tag).ok_or_else(|| {
                    crate::ConfigError::new(
                        format!("boundary[{i}].tag"),
                        format!("the mesh has no boundary `{}`", b.tag),
                    )
                })?;
            let mut owned_nodes = Vec::new();
            if b.kind == BcKind::Dirichlet {
                let (flags, state) = match b.field {
                    BcField::Pressure => (&mut is_dirichlet, &mut p),
                    BcField::Temperature => (&mut t_dirichlet, &mut temp),
                };
                for n in mesh.boundary_nodes(&b.tag).unwrap_or_default() {
                    let n = n as usize;
                    if !flags[n] {
                        flags[n] = true;
                        state[n] = b.value.at(t0);
                        owned_nodes.push(n);
                    }
                }
            }
            let h = b.heat_transfer_coefficient.unwrap_or(0.0);
            if b.kind == BcKind::Robin {
                for &(a, c, m) in &facet_mass {
                    let col = &pattern.row_idx[pattern.col_ptr[c]..pattern.col_ptr[c + 1]];
                    let pos = pattern.col_ptr[c] + col.binary_search(&a).unwrap_or(0);
                    kt_full[pos] += h * m;
                }
            }
            bcs.push(Bc {
                tag: b.tag.clone(),
                field: b.field,
                kind: b.kind,
                value: b.value.clone(),
                h,
                owned_nodes,
                load,
                measure,
                facet_mass: if b.kind == BcKind::Robin {
                    facet_mass
                } else {
                    vec![]
                },
            });
        }

        let coupled = if cfg.is_coupled() {
            Some(Coupled::new(
                cfg,
                &mesh,
                &pattern,
                &is_dirichlet,
                &t_dirichlet,
                &p,
                &temp,
                kt_full,
                mt_full,
                rho_lumped,
            )?)
        } else {
            None
        };
        let reduced = Reduced::new(&pattern, &is_dirichlet);
        let n_free = reduced.free_nodes.len();
        let solver = if n_free > 0 && coupled.is_none() {
            Some(CholeskySolver::new(
                n_free,
                reduced.col_ptr.clone(),
                reduced.row_idx.clone(),
            )?)
        } else {
            None
        };
        let red_values = vec![0.0; reduced.row_idx.len()];
        let qois = qoi::plan(&mesh, &cfg.qoi)?;

        let mut model = FlowModel {
            viscosity: cfg.fluid.viscosity,
            perm_model: cfg.rock.permeability_model,
            perm: k0.clone(),
            k0,
            kf,
            damage: vec![0.0; nc],
            opening: vec![0.0; nc],
            storage_any: ss.iter().any(|&s| s > 0.0),
            max_step: cfg.time.max_step,
            min_step: cfg.time.min_step,
            newton_tol: cfg
                .time
                .newton_tolerance
                .unwrap_or(crate::config::DEFAULT_NEWTON_TOLERANCE),
            max_newton: cfg
                .time
                .max_newton_iterations
                .unwrap_or(crate::config::DEFAULT_MAX_NEWTON_ITERATIONS),
            growth: cfg
                .time
                .step_growth
                .unwrap_or(crate::config::DEFAULT_STEP_GROWTH),
            cell_volume,
            perm_version: 1,
            k_full_version: 0,
            elem_stiff,
            elem_grav,
            elem_nint,
            k_full: vec![0.0; pattern.nnz()],
            m_full,
            lumped,
            f_src,
            f_grav: vec![0.0; nn],
            f_biot: vec![0.0; nn],
            f_full: vec![0.0; nn],
            biot,
            strain: vec![0.0; nc],
            strain_committed: vec![0.0; nc],
            is_dirichlet,
            reduced,
            red_values,
            solver,
            factored: None,
            p_old: p.clone(),
            p,
            last_inv_dt: 0.0,
            rhs: vec![0.0; n_free],
            sol: vec![0.0; n_free],
            bcs,
            qois,
            pattern,
            mesh,
            time: 0.0,
            coupled,
            rho_g,
        };
        model.assemble_stiffness();
        model.update_load(0.0);
        Ok(model)
    }

    /// Test-only: replaces the constant sources by a spatially varying source density
    /// `f(x)` (1/s), integrated with the cell quadrature.
    #[cfg(test)]
    pub(crate) fn set_source_density(&mut self, f: &dyn Fn(&[f64]) -> f64) {
        let npc = self.mesh.kind.nodes_per_cell();
        let mut coords = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
        let mut load = [0.0; MAX_NODES_PER_CELL];
        self.f_src.fill(0.0);
        for c in 0..self.mesh.num_cells() {
            self.mesh.cell_coords(c, &mut coords);
            crate::assembly::element_load(self.mesh.kind, &coords, f, &mut load);
            for a in 0..npc {
                self.f_src[self.mesh.cell_nodes(c)[a] as usize] += load[a];
            }
        }
        self.update_load(self.time);
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    fn check_cell_field(&self, field: &'static str, v: &[f64]) -> Result<(), FlowError> {
        let nc = self.mesh.num_cells();
        if v.len() != nc {
            return Err(FlowError::FieldLength {
                field,
                expected: nc,
                got: v.len(),
            });
        }
        if let Some(index) = v.iter().position(|d| !d.is_finite()) {
            return Err(FlowError::NonFinite { field, index });
        }
        Ok(())
    }

    /// Recomputes the permeability from damage / crack opening; bumps the version if it
    /// changed.
    fn update_permeability(&mut self) {
        let mut changed = false;
        for c in 0..self.perm.len() {
            let new = match self.perm_model {
                PermeabilityModel::Damage => {
                    let d = self.damage[c].clamp(0.0, 1.0);
                    (1.0 - d) * self.k0[c] + d * self.kf[c]
                }
                PermeabilityModel::CubicLaw => {
                    let w = self.opening[c].max(0.0);
                    self.k0[c].max(w * w / 12.0)
                }
            };
            if new != self.perm[c] {
                self.perm[c] = new;
                changed = true;
            }
        }
        if changed {
            self.perm_version += 1;
        }
    }

    /// Sets the per-cell damage `d ∈ [0, 1]` (values outside are clamped). With the
    /// `damage` permeability model, `k = (1 − d) k0 + d kf`; with `cubic_law` the damage is
    /// stored but does not change k. The matrix is marked for re-factorisation only if some
    /// permeability changed. On error nothing is changed.
    pub fn set_damage(&mut self, damage_per_cell: &[f64]) -> Result<(), FlowError> {
        self.check_cell_field("damage", damage_per_cell)?;
        self.damage.copy_from_slice(damage_per_cell);
        self.update_permeability();
        Ok(())
    }

    /// Sets the per-cell crack opening `w`, m (negative values count as 0). With the
    /// `cubic_law` model `k = max(k0, w²/12)`; with `damage` it is stored only.
    pub fn set_crack_opening(&mut self, opening_per_cell: &[f64]) -> Result<(), FlowError> {
        self.check_cell_field("crack_opening", opening_per_cell)?;
        self.opening.copy_from_slice(opening_per_cell);
        self.update_permeability();
        Ok(())
    }

    /// Sets the per-cell volumetric strain ε_v of the solid at the end of the coming window.
    /// With `rock.biot_coefficient = α_B > 0`, the next [`FlowModel::advance`] adds the
    /// source `−α_B (ε_v − ε_v,prev)/(t_end − t_start)` (1/s), where ε_v,prev is the strain
    /// at the end of the last completed window (0 initially): compression (ε_v decreasing)
    /// raises the pore pressure. Call it again before repeating a window: the previous
    /// strain only moves on when `advance` succeeds.
    pub fn set_volumetric_strain(&mut self, strain_per_cell: &[f64]) -> Result<(), FlowError> {
        self.check_cell_field("volumetric_strain", strain_per_cell)?;
        self.strain.copy_from_slice(strain_per_cell);
        Ok(())
    }

    /// Biot source for a window of length `span`.
    fn set_biot_rate(&mut self, span: f64) {
        if self.biot == 0.0 {
            return;
        }
        let npc = self.mesh.kind.nodes_per_cell();
        self.f_biot.fill(0.0);
        for c in 0..self.mesh.num_cells() {
            let rate = -self.biot * (self.strain[c] - self.strain_committed[c]) / span;
            if rate == 0.0 {
                continue;
            }
            for (a, &n) in self.mesh.cell_nodes(c).iter().enumerate() {
                self.f_biot[n as usize] += rate * self.elem_nint[c * npc + a];
            }
        }
    }

    /// Total pressure load at time `t`: sources, gravity, Biot and boundary fluxes; also
    /// sets Dirichlet pressures to their values at `t`.
    pub(crate) fn update_load(&mut self, t: f64) {
        for i in 0..self.f_full.len() {
            self.f_full[i] = self.f_src[i] + self.f_grav[i] + self.f_biot[i];
        }
        for b in &self.bcs {
            if b.field != BcField::Pressure {
                continue;
            }
            match b.kind {
                BcKind::TotalFlux => {
                    let q = b.value.at(t) / b.measure;
                    for &(n, w) in &b.load {
                        self.f_full[n] += q * w;
                    }
                }
                BcKind::Dirichlet => {
                    let v = b.value.at(t);
                    for &n in &b.owned_nodes {
                        self.p[n] = v;
                    }
                }
                _ => {}
            }
        }
    }

    /// Advances from `t_start` to `t_end`.
    ///
    /// Pressure only: `n = ceil((t_end − t_start)/max_step)` equal backward-Euler sub-steps
    /// (one without `max_step`; a ratio within 1e-9 of an integer is not rounded up).
    /// Coupled (thermal and/or reaction): adaptive sub-steps with Newton, see
    /// [`FlowModel`]'s `newton` documentation in the crate docs.
    pub fn advance(&mut self, t_start: f64, t_end: f64) -> Result<FlowStepStats, FlowError> {
        let span = t_end - t_start;
        let bad = |reason: &str| FlowError::InvalidTime {
            t_start,
            t_end,
            reason: reason.into(),
        };
        if !(t_start.is_finite() && t_end.is_finite()) {
            return Err(bad("times must be finite"));
        }
        if !(span > 0.0) {
            return Err(bad("t_end must be after t_start"));
        }
        self.set_biot_rate(span);
        let stats = if self.coupled.is_some() {
            self.advance_coupled(t_start, t_end)?
        } else {
            let n = match self.max_step {
                Some(h) => ((span / h) - 1e-9).ceil().max(1.0),
                None => 1.0,
            };
            if n > MAX_SUBSTEPS {
                return Err(bad(&format!(
                    "needs {n} sub-steps of time.max_step, more than {MAX_SUBSTEPS}"
                )));
            }
            let n = n as u32;
            let dt = span / f64::from(n);
            // Without storage the mass term vanishes: keep 1/Δt = 0 so Δt changes do not
            // refactorise.
            let inv_dt = if self.storage_any { 1.0 / dt } else { 0.0 };
            let mut stats = FlowStepStats::default();
            for k in 1..=n {
                let t = if k == n {
                    t_end
                } else {
                    t_start + f64::from(k) * dt
                };
                self.step(t, inv_dt, &mut stats)?;
            }
            stats
        };
        self.strain_committed.copy_from_slice(&self.strain);
        self.time = t_end;
        Ok(stats)
    }

    /// Solves the steady pressure problem `−div((k/μ)(grad p − ρ_f g)) = q` with the current
    /// boundary values (at the time of the last `advance`) and permeability (storage term
    /// dropped). Needs a Dirichlet pressure boundary; pressure-only mode.
    pub fn solve_steady(&mut self) -> Result<FlowStepStats, FlowError> {
        if self.coupled.is_some() {
            return Err(FlowError::Solve {
                stage: "steady solve",
                message: "only in pressure-only mode (no [thermal], no [reaction])".into(),
            });
        }
        if !self.is_dirichlet.iter().any(|&d| d) {
            return Err(FlowError::Solve {
                stage: "steady solve",
                message: "no dirichlet boundary: the steady pressure is not unique".into(),
            });
        }
        let mut stats = FlowStepStats::default();
        self.step(self.time, 0.0, &mut stats)?;
        Ok(stats)
    }

    /// One backward-Euler pressure step ending at time `t` with the given 1/Δt (0: steady).
    fn step(&mut self, t: f64, inv_dt: f64, stats: &mut FlowStepStats) -> Result<(), FlowError> {
        let t_asm = Instant::now();
        if self.k_full_version != self.perm_version {
            self.assemble_stiffness();
        }
        self.p_old.copy_from_slice(&self.p);
        self.update_load(t);
        self.last_inv_dt = inv_dt;
        stats.substeps += 1;
        if self.solver.is_none() {
            stats.assembly_seconds += t_asm.elapsed().as_secs_f64();
            return Ok(()); // every node is Dirichlet
        }
        // A window's Δt computed from float times jitters in the last bits: reuse the
        // factorisation (and its exact Δt) when 1/Δt agrees to a relative 1e-10.
        let mut inv_dt = inv_dt;
        if let Some((version, bits)) = self.factored {
            let f = f64::from_bits(bits);
            if version == self.perm_version && (f - inv_dt).abs() <= INV_DT_REL_TOL * inv_dt.abs() {
                inv_dt = f;
            }
        }
        self.last_inv_dt = inv_dt;
        let key = (self.perm_version, inv_dt.to_bits());
        let refactor = self.factored != Some(key);
        if refactor {
            self.factored = None;
            for &(full, red) in &self.reduced.map {
                self.red_values[red] = self.k_full[full] + inv_dt * self.m_full[full];
            }
        }
        // rhs_i = f_i + (1/Δt) Σ_j M_ij p_old_j − Σ_{j Dirichlet} (K_ij + M_ij/Δt) p_j
        let pat = &self.pattern;
        for (r, &i) in self.reduced.free_nodes.iter().enumerate() {
            let mut b = self.f_full[i];
            for pos in pat.col_ptr[i]..pat.col_ptr[i + 1] {
                let j = pat.row_idx[pos];
                b += inv_dt * self.m_full[pos] * self.p_old[j];
                if self.is_dirichlet[j] {
                    b -= (self.k_full[pos] + inv_dt * self.m_full[pos]) * self.p[j];
                }
            }
            self.rhs[r] = b;
        }
        stats.assembly_seconds += t_asm.elapsed().as_secs_f64();
        let solver = self.solver.as_mut().expect("checked above");
        if refactor {
            let t_fac = Instant::now();
            solver.factorise(&self.red_values)?;
            stats.factorisation_seconds += t_fac.elapsed().as_secs_f64();
            self.factored = Some(key);
            stats.factorisations += 1;
        }
        let t_sol = Instant::now();
        self.sol.copy_from_slice(&self.rhs);
        solver.solve_in_place(&mut self.sol)?;
        stats.solve_seconds += t_sol.elapsed().as_secs_f64();
        stats.solves += 1;
        for (r, &i) in self.reduced.free_nodes.iter().enumerate() {
            self.p[i] = self.sol[r];
        }
        Ok(())
    }

    /// Scatters `Σ (k_e/μ) K_e` into the full stiffness values, and the gravity load.
    pub(crate) fn assemble_stiffness(&mut self) {
        let npc = self.mesh.kind.nodes_per_cell();
        let nn2 = npc * npc;
        self.k_full.fill(0.0);
        let gravity = !self.elem_grav.is_empty();
        if gravity {
            self.f_grav.fill(0.0);
        }
        for c in 0..self.mesh.num_cells() {
            let s = self.perm[c] / self.viscosity;
            let ke = &self.elem_stiff[c * nn2..(c + 1) * nn2];
            for (&pos, &k) in self.pattern.scatter[c * nn2..(c + 1) * nn2].iter().zip(ke) {
                self.k_full[pos] += s * k;
            }
            if gravity {
                let nodes = &self.mesh.cells[c * npc..(c + 1) * npc];
                for (a, &n) in nodes.iter().enumerate() {
                    self.f_grav[n as usize] += s * self.elem_grav[c * npc + a];
                }
            }
        }
        self.k_full_version = self.perm_version;
    }

    /// The last assembled reduced pressure system (free nodes; lower triangle, CSC; the
    /// right-hand side as assembled, before the solve). `None` in coupled mode or before
    /// the first factorisation.
    pub fn pressure_system(&self) -> Option<SystemView<'_>> {
        if self.coupled.is_some() || self.solver.is_none() || self.factored.is_none() {
            return None;
        }
        Some(SystemView {
            n: self.reduced.free_nodes.len(),
            col_ptr: &self.reduced.col_ptr,
            row_idx: &self.reduced.row_idx,
            values: &self.red_values,
            rhs: &self.rhs,
        })
    }

    /// Nodal pressure, Pa.
    pub fn pressure(&self) -> &[f64] {
        &self.p
    }

    /// Nodal temperature, K (`None` without `[thermal]`).
    pub fn temperature(&self) -> Option<&[f64]> {
        self.coupled
            .as_ref()
            .and_then(|c| c.field(crate::newton::Field::T))
    }

    /// Nodal species mass fraction X (`None` without `[reaction]`).
    pub fn mass_fraction(&self) -> Option<&[f64]> {
        self.coupled
            .as_ref()
            .and_then(|c| c.field(crate::newton::Field::X))
    }

    /// Per-cell permeability, m².
    pub fn permeability(&self) -> &[f64] {
        &self.perm
    }

    /// Lumped nodal volume `∫ N_i`, m^dim (sums to the domain volume).
    pub fn lumped_volume(&self) -> &[f64] {
        &self.lumped
    }

    /// Time reached by the last [`FlowModel::advance`], s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Volume-weighted mean permeability, m².
    pub fn mean_permeability(&self) -> f64 {
        let (kv, v) = self
            .perm
            .iter()
            .zip(&self.cell_volume)
            .fold((0.0, 0.0), |(kv, v), (k, vol)| (kv + k * vol, v + vol));
        kv / v
    }

    /// Darcy velocity `−(k/μ)(grad p − ρ_f g)` per cell at the reference-element centre,
    /// `dim` components per cell, m/s.
    pub fn darcy_velocity(&self) -> Vec<f64> {
        let mut v = vec![0.0; self.mesh.num_cells() * self.mesh.dim];
        self.darcy_velocity_into(&mut v);
        v
    }

    /// [`FlowModel::darcy_velocity`] into a caller-provided buffer (no allocation).
    ///
    /// # Panics
    /// If `out.len() != num_cells * dim`.
    pub fn darcy_velocity_into(&self, out: &mut [f64]) {
        let kind = self.mesh.kind;
        let dim = self.mesh.dim;
        assert_eq!(
            out.len(),
            self.mesh.num_cells() * dim,
            "darcy velocity buffer length"
        );
        let xi = shape::reference_center(kind);
        let mut coords = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
        let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
        let rho_g = self.rho_g;
        for c in 0..self.mesh.num_cells() {
            self.mesh.cell_coords(c, &mut coords);
            shape::physical_gradients(kind, &coords, &xi, &mut g);
            let s = -self.perm[c] / self.viscosity;
            let v = &mut out[c * dim..(c + 1) * dim];
            for d in 0..dim {
                v[d] = -s * rho_g[d];
            }
            for (k, &n) in self.mesh.cell_nodes(c).iter().enumerate() {
                for d in 0..dim {
                    v[d] += s * g[k * dim + d] * self.p[n as usize];
                }
            }
        }
    }

    /// Residual of the full (unreduced) pressure equation at node `i` for the last step:
    /// the inflow through the boundary at that node.
    fn reaction(&self, i: usize) -> f64 {
        if let Some(c) = &self.coupled {
            return c.reaction(crate::newton::Field::P, i);
        }
        let pat = &self.pattern;
        let mut r = -self.f_full[i];
        for pos in pat.col_ptr[i]..pat.col_ptr[i + 1] {
            let j = pat.row_idx[pos];
            r += self.last_inv_dt * self.m_full[pos] * (self.p[j] - self.p_old[j])
                + self.k_full[pos] * self.p[j];
        }
        r
    }

    /// Outward volumetric flux through a tagged boundary over the last step, m²/s (2D) or
    /// m³/s (3D).
    ///
    /// Dirichlet boundary: minus the sum of the consistent nodal reactions at its nodes
    /// (conservative: the balance over all boundaries closes to round-off against the
    /// sources in steady state, and to the storage rate in transient). A corner shared by
    /// two Dirichlet boundaries belongs to the first one listed. `total_flux`: `−Q(t)`.
    /// Other mesh boundaries: 0 (no flow). `None` if the mesh has no such boundary.
    pub fn boundary_flux(&self, tag: &str) -> Option<f64> {
        let bc = self
            .bcs
            .iter()
            .find(|b| b.tag == tag && b.field == BcField::Pressure);
        match bc {
            Some(b) if b.kind == BcKind::Dirichlet => {
                Some(-b.owned_nodes.iter().map(|&i| self.reaction(i)).sum::<f64>())
            }
            Some(b) if b.kind == BcKind::TotalFlux => Some(-b.value.at(self.time)),
            _ => self.mesh.boundary(tag).map(|_| 0.0),
        }
    }

    /// Outward heat flux through a tagged boundary over the last step, W/m (2D) or W (3D):
    /// Dirichlet: minus the consistent reactions; `total_flux`: `−Q(t)`; Robin:
    /// `∫ h (T − T_ambient) dΓ`; otherwise 0. `None` without `[thermal]` or if the mesh has
    /// no such boundary.
    pub fn boundary_heat_flux(&self, tag: &str) -> Option<f64> {
        let c = self.coupled.as_ref()?;
        let temp = c.field(crate::newton::Field::T)?;
        let bc = self
            .bcs
            .iter()
            .find(|b| b.tag == tag && b.field == BcField::Temperature);
        match bc {
            Some(b) if b.kind == BcKind::Dirichlet => Some(
                -b.owned_nodes
                    .iter()
                    .map(|&i| c.reaction(crate::newton::Field::T, i))
                    .sum::<f64>(),
            ),
            Some(b) if b.kind == BcKind::TotalFlux => Some(-b.value.at(self.time)),
            Some(b) if b.kind == BcKind::Robin => {
                let amb = b.value.at(self.time);
                let mt: f64 = b.facet_mass.iter().map(|&(_, j, m)| m * temp[j]).sum();
                Some(b.h * (mt - amb * b.measure))
            }
            _ => self.mesh.boundary(tag).map(|_| 0.0),
        }
    }

    /// The configured QoIs in config order, then `mean_permeability` (m²), then
    /// `max_temperature` (K, with `[thermal]`) and `mean_conversion` (-, with `[reaction]`).
    pub fn qois(&self) -> Vec<Qoi> {
        qoi::evaluate(self, &self.qois)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::config::{
        BoundaryConfig, FluidConfig, InitialConfig, MeshConfig, QoiConfig, RockConfig, TimeConfig,
    };
    use mesh::CellKind;

    pub(crate) const K0: f64 = 1e-15;
    pub(crate) const KF: f64 = 1e-11;
    pub(crate) const MU: f64 = 1e-3;
    pub(crate) const L: f64 = 0.1;
    pub(crate) const H: f64 = 0.05;
    pub(crate) const P0: f64 = 1e6;

    pub(crate) fn bc(tag: &str, kind: BcKind, value: f64) -> BoundaryConfig {
        BoundaryConfig {
            tag: tag.into(),
            field: BcField::Pressure,
            kind,
            value: value.into(),
            heat_transfer_coefficient: None,
        }
    }

    /// A Darcy-only config on `mesh` with unit fluid and rock properties (μ = 1 Pa s,
    /// k0 = 1 m², kf = 10 m², S_s = 1e-9 1/Pa), no thermal or reaction part.
    pub(crate) fn base(mesh: MeshConfig, boundary: Vec<BoundaryConfig>) -> FlowConfig {
        FlowConfig {
            mesh,
            fluid: FluidConfig {
                viscosity: 1.0,
                density: 0.0,
                gravity: vec![],
            },
            rock: RockConfig {
                permeability: 1.0,
                fractured_permeability: 10.0,
                specific_storage: 1e-9,
                permeability_model: Default::default(),
                source: 0.0,
                biot_coefficient: 0.0,
            },
            regions: Default::default(),
            thermal: None,
            reaction: None,
            time: TimeConfig::default(),
            initial: InitialConfig::default(),
            boundary,
            qoi: vec![],
        }
    }

    /// [`base`] on the L × H rectangle with μ = [`MU`], k0 = [`K0`], kf = [`KF`].
    pub(crate) fn config(
        cell: CellKind,
        nx: usize,
        ny: usize,
        boundary: Vec<BoundaryConfig>,
    ) -> FlowConfig {
        let mesh = MeshConfig::Rectangle {
            cell,
            x: [0.0, L],
            y: [0.0, H],
            nx,
            ny,
        };
        let mut c = base(mesh, boundary);
        c.fluid.viscosity = MU;
        c.rock.permeability = K0;
        c.rock.fractured_permeability = KF;
        c
    }

    fn left_right(cell: CellKind) -> FlowConfig {
        config(
            cell,
            8,
            5,
            vec![
                bc("left", BcKind::Dirichlet, P0),
                bc("right", BcKind::Dirichlet, 0.0),
            ],
        )
    }

    fn max_rel_error(m: &FlowModel, exact: impl Fn(&[f64]) -> f64, scale: f64) -> f64 {
        (0..m.mesh().num_nodes())
            .map(|i| (m.pressure()[i] - exact(m.mesh().point(i))).abs() / scale)
            .fold(0.0, f64::max)
    }

    fn flux_sum(m: &FlowModel) -> f64 {
        ["left", "right", "bottom", "top"]
            .iter()
            .map(|t| m.boundary_flux(t).unwrap())
            .sum()
    }

    #[test]
    fn steady_linear_pressure_is_exact_on_tri3_and_quad4() {
        for cell in [CellKind::Tri3, CellKind::Quad4] {
            let mut m = FlowModel::new(&left_right(cell)).unwrap();
            let stats = m.solve_steady().unwrap();
            assert_eq!(stats.counts(), (1, 1, 1, 0, 0));
            let err = max_rel_error(&m, |x| P0 * (1.0 - x[0] / L), P0);
            assert!(err < 1e-9, "{cell:?}: {err:e}");
            // Uniform velocity k/μ Δp/L along +x.
            let v = m.darcy_velocity();
            let vx = K0 / MU * P0 / L;
            for c in 0..m.mesh().num_cells() {
                assert!(
                    (v[2 * c] - vx).abs() < 1e-9 * vx && v[2 * c + 1].abs() < 1e-9 * vx,
                    "{cell:?}"
                );
            }
        }
    }

    #[test]
    fn steady_flux_balance_closes_and_matches_darcy() {
        for cell in [CellKind::Tri3, CellKind::Quad4] {
            let mut m = FlowModel::new(&left_right(cell)).unwrap();
            m.solve_steady().unwrap();
            let expected = K0 / MU * P0 / L * H;
            let out = m.boundary_flux("right").unwrap();
            let inn = m.boundary_flux("left").unwrap();
            assert!(
                (out - expected).abs() < 1e-10 * expected,
                "{cell:?}: {out:e} vs {expected:e}"
            );
            assert!((inn + expected).abs() < 1e-10 * expected);
            assert!(
                flux_sum(&m).abs() < 1e-12 * expected,
                "{cell:?}: {:e}",
                flux_sum(&m)
            );
            assert_eq!(m.boundary_flux("top"), Some(0.0));
            assert_eq!(m.boundary_flux("nowhere"), None);
        }
    }

    #[test]
    fn total_flux_inflow_gives_linear_profile_with_right_slope() {
        let q = 1e-7; // m^2/s into the domain through the left side
        for cell in [CellKind::Tri3, CellKind::Quad4] {
            let cfg = config(
                cell,
                10,
                3,
                vec![
                    bc("left", BcKind::TotalFlux, q),
                    bc("right", BcKind::Dirichlet, 0.0),
                ],
            );
            let mut m = FlowModel::new(&cfg).unwrap();
            m.solve_steady().unwrap();
            let slope = q / H * MU / K0; // −dp/dx, Pa/m
            let err = max_rel_error(&m, |x| slope * (L - x[0]), slope * L);
            assert!(err < 1e-9, "{cell:?}: {err:e}");
            assert!((m.boundary_flux("right").unwrap() - q).abs() < 1e-10 * q);
            assert_eq!(m.boundary_flux("left"), Some(-q));
            assert!(flux_sum(&m).abs() < 1e-12 * q);
        }
    }

    #[test]
    fn full_damage_scales_flux_by_kf_over_k0() {
        let mut m = FlowModel::new(&left_right(CellKind::Quad4)).unwrap();
        m.solve_steady().unwrap();
        let intact = m.boundary_flux("right").unwrap();
        let n = m.mesh().num_cells();
        m.set_damage(&vec![1.0; n]).unwrap();
        assert!(m.permeability().iter().all(|&k| k == KF));
        assert_eq!(m.solve_steady().unwrap().factorisations, 1);
        let damaged = m.boundary_flux("right").unwrap();
        assert!((damaged / intact - KF / K0).abs() < 1e-9 * KF / K0);
        // Clamping and errors.
        m.set_damage(&vec![7.0; n]).unwrap();
        assert!(m.permeability().iter().all(|&k| k == KF));
        assert_eq!(
            m.set_damage(&[0.0]),
            Err(FlowError::FieldLength {
                field: "damage",
                expected: n,
                got: 1
            })
        );
        let mut bad = vec![0.0; n];
        bad[3] = f64::NAN;
        assert_eq!(
            m.set_damage(&bad),
            Err(FlowError::NonFinite {
                field: "damage",
                index: 3
            })
        );
        assert!(
            m.permeability().iter().all(|&k| k == KF),
            "failed set_damage changes nothing"
        );
        // Half damage is the arithmetic blend.
        m.set_damage(&vec![0.5; n]).unwrap();
        assert!((m.mean_permeability() - 0.5 * (K0 + KF)).abs() < 1e-12 * KF);
    }

    #[test]
    fn factorisation_is_reused_until_permeability_or_dt_changes() {
        let mut cfg = left_right(CellKind::Tri3);
        cfg.time.max_step = Some(1e-4);
        let mut m = FlowModel::new(&cfg).unwrap();
        let s = m.advance(0.0, 1e-3).unwrap();
        assert_eq!(s.counts(), (10, 1, 10, 0, 0));
        let s = m.advance(1e-3, 2e-3).unwrap();
        assert_eq!(s.counts(), (10, 0, 10, 0, 0));
        // Float jitter in the window bounds does not refactorise.
        let s = m.advance(0.1 + 0.2, 0.1 + 0.2 + 1e-3).unwrap();
        assert_eq!(s.factorisations, 0);
        // Same damage again: no change, no refactorisation.
        let n = m.mesh().num_cells();
        m.set_damage(&vec![0.0; n]).unwrap();
        assert_eq!(m.advance(2e-3, 3e-3).unwrap().factorisations, 0);
        // Changed damage: refactorise once.
        let mut d = vec![0.0; n];
        d[0] = 0.3;
        m.set_damage(&d).unwrap();
        assert_eq!(m.advance(3e-3, 4e-3).unwrap().factorisations, 1);
        assert_eq!(m.advance(4e-3, 5e-3).unwrap().factorisations, 0);
        // Changed Δt: refactorise once.
        assert_eq!(m.advance(5e-3, 5.05e-3).unwrap().counts(), (1, 1, 1, 0, 0));
        // Bad intervals.
        assert!(matches!(
            m.advance(1.0, 1.0),
            Err(FlowError::InvalidTime { .. })
        ));
        assert!(matches!(
            m.advance(0.0, f64::INFINITY),
            Err(FlowError::InvalidTime { .. })
        ));
    }

    /// erfc with fractional error < 1.2e-7 (Numerical Recipes, Chebyshev fit).
    fn erfc(x: f64) -> f64 {
        let z = x.abs();
        let t = 1.0 / (1.0 + 0.5 * z);
        let poly = -z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77))))))));
        let r = t * poly.exp();
        if x >= 0.0 {
            r
        } else {
            2.0 - r
        }
    }

    #[test]
    fn transient_diffusion_matches_erfc_and_conserves_mass() {
        // Pressure step at x = 0, no flow at x = L: p = P0 erfc(x / (2 sqrt(D t))) while the
        // front is far from x = L. D = k/(μ S_s) = 1e-3 m^2/s.
        let d = K0 / (MU * 1e-9);
        let t = 0.5;
        let mut errors = vec![];
        for max_step in [1e-2, 1e-3] {
            let mut cfg = config(
                CellKind::Quad4,
                200,
                1,
                vec![bc("left", BcKind::Dirichlet, P0)],
            );
            cfg.time.max_step = Some(max_step);
            let mut m = FlowModel::new(&cfg).unwrap();
            m.advance(0.0, t).unwrap();
            let err = max_rel_error(&m, |x| P0 * erfc(x[0] / (2.0 * (d * t).sqrt())), P0);
            errors.push(err);
            // Monotone profile, decreasing away from the source.
            let bottom = m.mesh().boundary_nodes("bottom").unwrap();
            for w in bottom.windows(2) {
                assert!(m.pressure()[w[1] as usize] <= m.pressure()[w[0] as usize] + 1e-9 * P0);
            }
            // Last step: inflow through the left equals the storage rate.
            let inflow = -m.boundary_flux("left").unwrap();
            let pat = &m.pattern;
            let storage_rate: f64 = (0..m.mesh().num_nodes())
                .map(|i| {
                    (pat.col_ptr[i]..pat.col_ptr[i + 1])
                        .map(|pos| {
                            m.m_full[pos] * (m.p[pat.row_idx[pos]] - m.p_old[pat.row_idx[pos]])
                        })
                        .sum::<f64>()
                })
                .sum::<f64>()
                * m.last_inv_dt;
            assert!(
                (inflow - storage_rate).abs() < 1e-9 * inflow.abs(),
                "{inflow:e} vs {storage_rate:e}"
            );
            assert!(inflow > 0.0);
        }
        assert!(errors[1] < 5e-3, "{errors:?}");
        assert!(
            errors[1] < errors[0],
            "refining Δt reduces the error: {errors:?}"
        );
    }

    #[test]
    fn transient_approaches_steady_state() {
        let mut cfg = left_right(CellKind::Quad4);
        cfg.time.max_step = Some(0.5);
        let mut m = FlowModel::new(&cfg).unwrap();
        let exact = |x: &[f64]| P0 * (1.0 - x[0] / L);
        let mut last = f64::INFINITY;
        for k in 0..10 {
            m.advance(f64::from(k) * 4.0, f64::from(k + 1) * 4.0)
                .unwrap();
            let e = max_rel_error(&m, exact, P0);
            assert!(e < last, "error decreases monotonically");
            last = e;
        }
        assert!(last < 1e-8, "{last:e}");
    }

    #[test]
    fn qois_and_point_location_errors() {
        let mut cfg = left_right(CellKind::Quad4);
        cfg.qoi = vec![
            QoiConfig::BoundaryFlux {
                name: "q_right".into(),
                tag: "right".into(),
            },
            QoiConfig::PointPressure {
                name: "p_mid".into(),
                point: vec![0.025, 0.0123],
            },
            QoiConfig::BoundaryMeanPressure {
                name: "p_bottom".into(),
                tag: "bottom".into(),
            },
            QoiConfig::BoundaryFlux {
                name: "q_top".into(),
                tag: "top".into(),
            },
        ];
        let mut m = FlowModel::new(&cfg).unwrap();
        m.solve_steady().unwrap();
        let q = m.qois();
        let names: Vec<_> = q.iter().map(|q| q.name.as_str()).collect();
        assert_eq!(
            names,
            ["q_right", "p_mid", "p_bottom", "q_top", "mean_permeability"]
        );
        let units: Vec<_> = q.iter().map(|q| q.unit.as_str()).collect();
        assert_eq!(units, ["m^2/s", "Pa", "Pa", "m^2/s", "m^2"]);
        assert!((q[0].value - K0 / MU * P0 / L * H).abs() < 1e-10 * q[0].value);
        assert!((q[1].value - 0.75 * P0).abs() < 1e-9 * P0);
        assert!((q[2].value - 0.5 * P0).abs() < 1e-9 * P0);
        assert_eq!(q[3].value, 0.0);
        assert_eq!(q[4].value, K0);

        cfg.qoi[1] = QoiConfig::PointPressure {
            name: "p_out".into(),
            point: vec![0.2, 0.01],
        };
        match FlowModel::new(&cfg) {
            Err(FlowError::Config(e)) => assert_eq!(e.key, "qoi[1].point", "{e}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn corner_nodes_belong_to_the_first_dirichlet_boundary() {
        // bottom listed first: its corners take its value and its reactions.
        let cfg = config(
            CellKind::Quad4,
            4,
            4,
            vec![
                bc("bottom", BcKind::Dirichlet, P0),
                bc("left", BcKind::Dirichlet, 0.0),
            ],
        );
        let mut m = FlowModel::new(&cfg).unwrap();
        assert_eq!(m.pressure()[0], P0);
        m.solve_steady().unwrap();
        let total = m.boundary_flux("bottom").unwrap() + m.boundary_flux("left").unwrap();
        assert!(total.abs() < 1e-12 * m.boundary_flux("left").unwrap().abs());
        assert!(m.boundary_flux("left").unwrap() > 0.0);
    }

    #[test]
    fn steady_needs_a_dirichlet_boundary() {
        let cfg = config(
            CellKind::Quad4,
            2,
            2,
            vec![bc("left", BcKind::TotalFlux, 1e-7)],
        );
        let mut m = FlowModel::new(&cfg).unwrap();
        assert!(matches!(m.solve_steady(), Err(FlowError::Solve { .. })));
        // Transient with storage is well posed: pressure rises.
        m.advance(0.0, 1.0).unwrap();
        assert!(m.pressure().iter().all(|&p| p > 0.0));
    }

    #[test]
    fn results_are_bit_identical_across_runs() {
        let run = || {
            let mut cfg = left_right(CellKind::Tri3);
            cfg.time.max_step = Some(1e-3);
            let mut m = FlowModel::new(&cfg).unwrap();
            m.advance(0.0, 1e-2).unwrap();
            m.pressure().to_vec()
        };
        assert_eq!(run(), run());
    }
}
