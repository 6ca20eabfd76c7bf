//! The flow model, split by what a field is:
//!
//! - `Params`: built once from the config and the mesh, never changed by a step (per-cell
//!   properties, boundary conditions, the QoI plan, tolerances);
//! - `Caches`: rebuildable from the parameters, the mesh and the state (element matrices,
//!   pattern, assembled matrices, factorisations, scratch buffers, permeability from damage);
//! - [`FlowState`]: what evolves and what the next step reads (see `state`).
//!
//! Submodules: `state` (the state, snapshot and restore), `pressure` (time stepping and the
//! pressure-only fast path), `post` (fluxes, velocities, QoIs), `record` (the fields of a
//! record, [`FlowModel::record_fields`]). The coupled Newton path (thermal and/or
//! reaction) is in `crate::newton`.

use crate::assembly::{element_matrices, facet_integrals, Pattern, Reduced};
use crate::bc::Value;
use crate::config::{BcField, BcKind, FlowConfig, PermeabilityModel, StorageMass};
use crate::newton::Coupled;
use crate::qoi::{self, QoiPlan};
use crate::solver::CholeskySolver;
use crate::{ConfigError, FlowError};
use mesh::{Mesh, MAX_DIM, MAX_NODES_PER_CELL};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Cells per parallel batch of element matrices in [`FlowModel::new`].
const ASSEMBLY_CHUNK: usize = 1 << 14;

mod post;
mod pressure;
mod record;
mod state;
#[cfg(test)]
pub(crate) mod tests;

pub use state::FlowState;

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

/// What the model is built from and never changes: properties, conditions, tolerances.
#[derive(Debug)]
pub(crate) struct Params {
    pub(crate) viscosity: f64,
    pub(crate) perm_model: PermeabilityModel,
    /// Per-cell k0, kf, m².
    pub(crate) k0: Vec<f64>,
    pub(crate) kf: Vec<f64>,
    /// The uniform temperature of a model without `[thermal]`, K (`initial.temperature`,
    /// 0 without it).
    pub(crate) fixed_temperature: f64,
    /// Per-cell width h = V^(1/d), m (the cubic law's smearing width).
    pub(crate) cell_width: Vec<f64>,
    /// Some cell has a positive specific storage.
    pub(crate) storage_any: bool,
    pub(crate) biot: f64,
    /// ρ_f g (zero without gravity).
    pub(crate) rho_g: [f64; 3],
    pub(crate) max_step: Option<f64>,
    pub(crate) min_step: Option<f64>,
    pub(crate) newton_tol: f64,
    pub(crate) max_newton: u32,
    pub(crate) growth: f64,
    /// `time.reaction_tolerance`.
    pub(crate) reaction_tol: f64,
    pub(crate) bcs: Vec<Bc>,
    pub(crate) qois: Vec<QoiPlan>,
    /// `[thermal]` is on (the state has a temperature).
    pub(crate) thermal: bool,
    /// `[reaction]` is on (the state has a mass fraction).
    pub(crate) reaction: bool,
    /// Initial nodal temperature (the reference of `heat_stored`; empty without thermal).
    pub(crate) t_init: Vec<f64>,
}

/// Everything rebuildable from the parameters, the mesh and the state.
#[derive(Debug)]
pub(crate) struct Caches {
    /// Per-cell permeability, m² (a function of the state's damage / crack opening).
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
    pub(crate) is_dirichlet: Vec<bool>,
    pub(crate) reduced: Reduced,
    pub(crate) red_values: Vec<f64>,
    pub(crate) solver: Option<CholeskySolver>,
    /// `(perm_version, (1/Δt).to_bits())` of the numeric factorisation held by `solver`.
    pub(crate) factored: Option<(u64, u64)>,
    /// Pressure at the start of the last step (for the consistent reactions).
    pub(crate) p_old: Vec<f64>,
    /// 1/Δt of the last step (0 for a steady solve).
    pub(crate) last_inv_dt: f64,
    /// Reduced right-hand side as assembled, and the solution buffer.
    pub(crate) rhs: Vec<f64>,
    pub(crate) sol: Vec<f64>,
    /// Coupled Newton system and its scratch (thermal and/or reaction on).
    pub(crate) coupled: Option<Coupled>,
}

/// The nodes of `mesh` a Dirichlet condition on `field` fixes (boundaries the mesh
/// lacks are skipped: the set-up refuses them when it reads the conditions).
fn dirichlet_flags(cfg: &FlowConfig, mesh: &Mesh, field: BcField) -> Vec<bool> {
    let mut flags = vec![false; mesh.num_nodes()];
    for b in &cfg.boundary {
        if b.kind == BcKind::Dirichlet && b.field == field {
            for n in mesh.boundary_nodes(&b.tag).unwrap_or_default() {
                flags[n as usize] = true;
            }
        }
    }
    flags
}

/// Pressure, temperature and reaction of a fixed mesh (see the crate documentation for the
/// equations and the two solution paths).
///
/// Boundary fluxes are the consistent nodal reactions of the full system, so the flux
/// balance over all boundaries closes to round-off.
#[derive(Debug)]
pub struct FlowModel {
    pub(crate) mesh: Mesh,
    pub(crate) par: Params,
    pub(crate) cache: Caches,
    pub(crate) state: FlowState,
}

impl FlowModel {
    /// Validates the config, checks it against `mesh`, and builds the element matrices,
    /// sparse pattern, boundary data and the symbolic factorisation. The initial state is
    /// uniform, except at Dirichlet nodes, which take their boundary value at t = 0.
    ///
    /// Every problem of the config, including those that need the mesh (unknown boundary
    /// tags or regions, QoI points outside the mesh, a pressure determined only up to a
    /// constant), is a [`FlowError::Config`] whose key is relative to the `[flow]` table.
    /// Reads no file: the caller builds the mesh (`MeshSpec::generate`, `mesh::io::load`).
    pub fn new(cfg: &FlowConfig, mesh: Mesh) -> Result<FlowModel, FlowError> {
        Self::build(cfg, mesh, true)
    }

    /// Everything [`FlowModel::new`] checks, without the fill-reducing ordering and the
    /// symbolic factorisation (what `flow-server check` needs: they cannot fail on a valid
    /// table, and on a 10^6-node mesh they are most of the set-up). Gives the mesh back.
    pub fn check(cfg: &FlowConfig, mesh: Mesh) -> Result<Mesh, FlowError> {
        Ok(Self::build(cfg, mesh, false)?.mesh)
    }

    fn build(cfg: &FlowConfig, mesh: Mesh, factorise: bool) -> Result<FlowModel, FlowError> {
        cfg.validate()?;
        cfg.check_against_mesh(&mesh)?;
        let qois = qoi::plan(&mesh, &cfg.qoi)?;
        let kind = mesh.kind;
        let dim = mesh.dim;
        let npc = kind.nodes_per_cell();
        let nn = mesh.num_nodes();
        let nc = mesh.num_cells();

        // Per-cell properties with region overrides.
        let overrides: Vec<_> = mesh
            .region_names
            .iter()
            .map(|n| cfg.regions.get(n))
            .collect();
        let region_of = |c: usize| {
            let r = mesh.cell_regions.get(c).copied().unwrap_or(0) as usize;
            overrides.get(r).copied().flatten()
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
        let reactive: Vec<bool> = (0..nc)
            .map(|c| region_of(c).and_then(|r| r.reactive).unwrap_or(true))
            .collect();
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
        let storage_any = ss.iter().any(|&s| s > 0.0);
        let pressure_dirichlet = cfg
            .boundary
            .iter()
            .any(|b| b.kind == BcKind::Dirichlet && b.field == BcField::Pressure);
        if !pressure_dirichlet && !storage_any {
            return Err(ConfigError::new(
                "boundary",
                "no dirichlet boundary and no cell of the mesh has a positive specific \
                 storage: the pressure is determined only up to a constant",
            )
            .into());
        }

        let pattern = Pattern::new(&mesh);
        // The reduced system's ordering and symbolic factorisation need only the pattern
        // and the pressure's Dirichlet nodes: they run on a thread of their own while the
        // element matrices are assembled.
        let pressure_fixed = dirichlet_flags(cfg, &mesh, BcField::Pressure);
        let reduced = Reduced::new(&pattern, &pressure_fixed);
        let n_free = reduced.free_nodes.len();
        let solver_thread = (factorise && n_free > 0 && !cfg.is_coupled()).then(|| {
            let coords: Vec<f64> = reduced
                .free_nodes
                .iter()
                .flat_map(|&node| mesh.point(node)[..dim].to_vec())
                .collect();
            let (col_ptr, row_idx) = (reduced.col_ptr.clone(), reduced.row_idx.clone());
            std::thread::spawn(move || {
                CholeskySolver::new(n_free, col_ptr, row_idx, Some((dim, &coords)))
            })
        });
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
        let mut lumped = vec![0.0; nn];
        let mut rho_lumped = vec![0.0; if th.is_some() { nn } else { 0 }];
        let mut cap_lumped = rho_lumped.clone();
        // Σ ∫ N_i over the reactive cells: the volume the reaction's gas comes from.
        let mut reactive_lumped = vec![0.0; if cfg.reaction.is_some() { nn } else { 0 }];
        let (source_values, source_group) = crate::energy::source_groups(cfg, &mesh);
        let mut source_weights = vec![vec![0.0; nn]; source_values.len()];
        let mut f_src = vec![0.0; nn];
        let cell_volume: Vec<f64> = (0..nc).map(|c| mesh.cell_volume(c)).collect();
        // Element matrices in parallel, a chunk of cells at a time; then scattered in
        // cell order, so every sum is taken in the same order whatever the thread count.
        let chunk = ASSEMBLY_CHUNK.min(nc.max(1));
        let mut mass_chunk = vec![0.0; chunk * npc * npc];
        let mut grad_chunk = vec![0.0; chunk * npc * dim];
        for c0 in (0..nc).step_by(chunk) {
            let c1 = (c0 + chunk).min(nc);
            let bad = elem_stiff[c0 * npc * npc..c1 * npc * npc]
                .par_chunks_mut(npc * npc)
                .zip(mass_chunk.par_chunks_mut(npc * npc))
                .zip(grad_chunk.par_chunks_mut(npc * dim))
                .enumerate()
                .filter_map(|(k, ((ke, mass), grad))| {
                    let mut coords = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
                    mesh.cell_coords(c0 + k, &mut coords);
                    let mut m = [0.0; MAX_NODES_PER_CELL * MAX_NODES_PER_CELL];
                    let mut g = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
                    let r = element_matrices(kind, &coords, ke, &mut m, &mut g);
                    mass.copy_from_slice(&m[..npc * npc]);
                    grad.copy_from_slice(&g[..npc * dim]);
                    r.err().map(|e| (c0 + k, e.det))
                })
                .min_by_key(|&(c, _)| c);
            if let Some((cell, det)) = bad {
                return Err(mesh::MeshError::InvalidCell {
                    cell,
                    corner: 0,
                    signed_area: det,
                    tolerance: 0.0,
                }
                .into());
            }
            for c in c0..c1 {
                let ke = &elem_stiff[c * npc * npc..(c + 1) * npc * npc];
                let mass = &mass_chunk[(c - c0) * npc * npc..(c - c0 + 1) * npc * npc];
                let grad = &grad_chunk[(c - c0) * npc * dim..(c - c0 + 1) * npc * dim];
                let nodes = mesh.cell_nodes(c);
                let scatter = &pattern.scatter[c * npc * npc..(c + 1) * npc * npc];
                for (k, &pos) in scatter.iter().enumerate() {
                    match cfg.rock.storage_mass {
                        StorageMass::Consistent => m_full[pos] += ss[c] * mass[k],
                        // Row a's sum on its diagonal entry (a, a).
                        StorageMass::Lumped => {
                            m_full[scatter[(k / npc) * (npc + 1)]] += ss[c] * mass[k]
                        }
                    }
                    if th.is_some() {
                        kt_full[pos] += kappa[c] * ke[k];
                    }
                }
                for (a, &n) in nodes.iter().enumerate() {
                    let nint: f64 = mass[a * npc..(a + 1) * npc].iter().sum();
                    lumped[n as usize] += nint;
                    f_src[n as usize] += src[c] * nint;
                    if th.is_some() {
                        if reactive[c] {
                            rho_lumped[n as usize] += rho[c] * nint;
                        }
                        cap_lumped[n as usize] += rho_cp[c] * nint;
                    }
                    if cfg.reaction.is_some() && reactive[c] {
                        reactive_lumped[n as usize] += nint;
                    }
                    if let Some(g) = source_group[c] {
                        source_weights[g][n as usize] += nint;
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
                    ConfigError::new(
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
                kt_full,
                cap_lumped,
                rho_lumped,
                reactive_lumped,
                crate::energy::heat_sources(source_values, source_weights),
            )?)
        } else {
            None
        };
        debug_assert_eq!(is_dirichlet, pressure_fixed);
        let solver = match solver_thread {
            Some(t) => Some(t.join().expect("the ordering thread panicked")?),
            None => None,
        };
        let red_values = vec![0.0; reduced.row_idx.len()];

        let n_thermal_bcs = bcs
            .iter()
            .filter(|b| b.field == BcField::Temperature)
            .count();
        let par = Params {
            viscosity: cfg.fluid.viscosity,
            perm_model: cfg.rock.permeability_model,
            storage_any,
            biot,
            rho_g,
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
            reaction_tol: cfg
                .time
                .reaction_tolerance
                .unwrap_or(crate::config::DEFAULT_REACTION_TOLERANCE),
            bcs,
            qois,
            thermal: cfg.thermal.is_some(),
            reaction: cfg.reaction.is_some(),
            t_init: if th.is_some() { temp.clone() } else { vec![] },
            k0,
            kf,
            fixed_temperature: cfg.initial.temperature.unwrap_or(0.0),
            cell_width: (0..nc)
                .map(|c| mesh.cell_volume(c).powf(1.0 / mesh.dim as f64))
                .collect(),
        };
        let state = FlowState {
            time: 0.0,
            temperature: par.thermal.then_some(temp),
            mass_fraction: par
                .reaction
                .then(|| vec![cfg.initial.mass_fraction.unwrap_or(1.0); nn]),
            damage: vec![0.0; nc],
            crack_opening: vec![0.0; nc],
            volumetric_strain: vec![0.0; nc],
            committed_strain: vec![0.0; nc],
            next_step: None,
            factored_inv_dt: None,
            heat: par.thermal.then(|| crate::energy::HeatBudget {
                boundary: vec![0.0; n_thermal_bcs],
                ..Default::default()
            }),
            pressure: p,
        };
        let cache = Caches {
            perm: par.k0.clone(),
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
            is_dirichlet,
            reduced,
            red_values,
            solver,
            factored: None,
            p_old: state.pressure.clone(),
            last_inv_dt: 0.0,
            rhs: vec![0.0; n_free],
            sol: vec![0.0; n_free],
            coupled,
            pattern,
        };
        let mut model = FlowModel {
            mesh,
            par,
            cache,
            state,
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
        self.cache.f_src.fill(0.0);
        for c in 0..self.mesh.num_cells() {
            self.mesh.cell_coords(c, &mut coords);
            crate::assembly::element_load(self.mesh.kind, &coords, f, &mut load);
            for a in 0..npc {
                self.cache.f_src[self.mesh.cell_nodes(c)[a] as usize] += load[a];
            }
        }
        self.update_load(self.state.time);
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

    /// Permeability of cell `c` from the state's damage / crack opening.
    fn cell_permeability(&self, c: usize) -> f64 {
        match self.par.perm_model {
            PermeabilityModel::Damage => {
                let d = self.state.damage[c].clamp(0.0, 1.0);
                (1.0 - d) * self.par.k0[c] + d * self.par.kf[c]
            }
            PermeabilityModel::CubicLaw => {
                let w = self.state.crack_opening[c].max(0.0);
                self.par.k0[c] + w * w * w / (12.0 * self.par.cell_width[c])
            }
        }
    }

    /// Marks everything derived from the permeability stale: the stiffness is reassembled
    /// and the matrix refactorised at the next step.
    fn permeability_changed(&mut self) {
        self.cache.perm_version += 1;
        self.state.factored_inv_dt = None;
    }

    /// Recomputes the permeability from damage / crack opening; bumps the version if it
    /// changed.
    fn update_permeability(&mut self) {
        let mut changed = false;
        for c in 0..self.cache.perm.len() {
            let new = self.cell_permeability(c);
            if new != self.cache.perm[c] {
                self.cache.perm[c] = new;
                changed = true;
            }
        }
        if changed {
            self.permeability_changed();
        }
    }

    /// Sets the per-cell damage `d ∈ [0, 1]` (values outside are clamped). With the
    /// `damage` permeability model, `k = (1 − d) k0 + d kf`; with `cubic_law` the damage is
    /// stored but does not change k. The matrix is marked for re-factorisation only if some
    /// permeability changed. On error nothing is changed.
    pub fn set_damage(&mut self, damage_per_cell: &[f64]) -> Result<(), FlowError> {
        self.check_cell_field("damage", damage_per_cell)?;
        self.state.damage.copy_from_slice(damage_per_cell);
        self.update_permeability();
        Ok(())
    }

    /// Sets the per-cell crack opening `w`, m (negative values count as 0). With the
    /// `cubic_law` model `k = k0 + w³/(12 h)`, h the cell width; with `damage` it is
    /// stored only.
    pub fn set_crack_opening(&mut self, opening_per_cell: &[f64]) -> Result<(), FlowError> {
        self.check_cell_field("crack_opening", opening_per_cell)?;
        self.state.crack_opening.copy_from_slice(opening_per_cell);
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
        self.state
            .volumetric_strain
            .copy_from_slice(strain_per_cell);
        Ok(())
    }

    /// Nodal pressure, Pa.
    pub fn pressure(&self) -> &[f64] {
        &self.state.pressure
    }

    /// The temperature of a model without `[thermal]`, K: uniform and fixed
    /// (`initial.temperature`, 0 without it).
    pub fn fixed_temperature(&self) -> f64 {
        self.par.fixed_temperature
    }

    /// Nodal temperature, K (`None` without `[thermal]`).
    pub fn temperature(&self) -> Option<&[f64]> {
        self.state.temperature.as_deref()
    }

    /// Nodal species mass fraction X (`None` without `[reaction]`).
    pub fn mass_fraction(&self) -> Option<&[f64]> {
        self.state.mass_fraction.as_deref()
    }

    /// Per-cell permeability, m².
    pub fn permeability(&self) -> &[f64] {
        &self.cache.perm
    }

    /// Lumped nodal volume `∫ N_i`, m^dim (sums to the domain volume).
    pub fn lumped_volume(&self) -> &[f64] {
        &self.cache.lumped
    }

    /// Time reached by the last [`FlowModel::advance`], s.
    pub fn time(&self) -> f64 {
        self.state.time
    }
}
