//! The flow model: state, time stepping and post-processing.

use crate::assembly::{element_matrices, Pattern, Reduced};
use crate::config::{BcKind, FlowConfig};
use crate::qoi::{self, QoiPlan};
use crate::solver::CholeskySolver;
use crate::{FlowError, FlowStepStats, Qoi};
use mesh::{shape, Mesh, MAX_DIM, MAX_NODES_PER_CELL};

/// Largest number of sub-steps one `advance` may take.
const MAX_SUBSTEPS: f64 = 1.0e7;
/// Relative tolerance under which two values of 1/Δt share a factorisation.
const INV_DT_REL_TOL: f64 = 1e-10;

/// A boundary condition resolved on the mesh.
#[derive(Debug, Clone)]
struct Bc {
    tag: String,
    kind: BcKind,
    value: f64,
    /// Dirichlet only: the nodes whose reaction this boundary reports. A node shared by two
    /// Dirichlet boundaries (a corner) belongs to the first one listed in the config, and
    /// takes that boundary's value.
    owned_nodes: Vec<usize>,
}

/// Transient Darcy flow on a fixed mesh (see the crate documentation for the equations).
///
/// Boundary fluxes are the consistent nodal reactions of the full system, so the flux
/// balance over all boundaries closes to round-off.
#[derive(Debug)]
pub struct FlowModel {
    mesh: Mesh,
    viscosity: f64,
    k0: f64,
    kf: f64,
    storage: f64,
    max_step: Option<f64>,
    /// Per-cell permeability, m².
    perm: Vec<f64>,
    cell_volume: Vec<f64>,
    /// Incremented whenever `perm` changes.
    perm_version: u64,
    /// `perm_version` assembled into `k_full`.
    k_full_version: u64,
    /// Unit-conductivity element stiffness, `npc²` per cell.
    elem_stiff: Vec<f64>,
    pattern: Pattern,
    /// Full stiffness `Σ (k_e/μ) K_e`, pattern `pattern`.
    k_full: Vec<f64>,
    /// Full storage mass `S_s Σ M_e`.
    m_full: Vec<f64>,
    /// Full load vector (prescribed boundary fluxes), m²/s per node (2D).
    f_full: Vec<f64>,
    is_dirichlet: Vec<bool>,
    reduced: Reduced,
    red_values: Vec<f64>,
    solver: Option<CholeskySolver>,
    /// `(perm_version, (1/Δt).to_bits())` of the current factorisation.
    factored: Option<(u64, u64)>,
    p: Vec<f64>,
    /// Pressure at the start of the last step.
    p_old: Vec<f64>,
    /// 1/Δt of the last step (0 for a steady solve).
    last_inv_dt: f64,
    rhs: Vec<f64>,
    bcs: Vec<Bc>,
    qois: Vec<QoiPlan>,
}

impl FlowModel {
    /// Validates the config, builds the mesh, element matrices, sparse pattern, boundary
    /// data and the symbolic factorisation. The initial pressure is uniform, except at
    /// Dirichlet nodes, which take their boundary value.
    pub fn new(cfg: &FlowConfig) -> Result<FlowModel, FlowError> {
        cfg.validate()?;
        let mesh = cfg.mesh.build()?;
        let kind = mesh.kind;
        let npc = kind.nodes_per_cell();
        let nn = mesh.num_nodes();
        let nc = mesh.num_cells();
        let pattern = Pattern::new(&mesh);

        let mut elem_stiff = vec![0.0; nc * npc * npc];
        let mut m_full = vec![0.0; pattern.nnz()];
        let mut coords = [0.0; MAX_NODES_PER_CELL * MAX_DIM];
        let mut mass = [0.0; MAX_NODES_PER_CELL * MAX_NODES_PER_CELL];
        for c in 0..nc {
            mesh.cell_coords(c, &mut coords);
            let ke = &mut elem_stiff[c * npc * npc..(c + 1) * npc * npc];
            element_matrices(kind, &coords, ke, &mut mass).map_err(|e| {
                mesh::MeshError::InvalidCell {
                    cell: c,
                    corner: 0,
                    signed_area: e.det,
                    tolerance: 0.0,
                }
            })?;
            for (k, &pos) in pattern.scatter[c * npc * npc..(c + 1) * npc * npc]
                .iter()
                .enumerate()
            {
                m_full[pos] += cfg.rock.specific_storage * mass[k];
            }
        }

        // Boundary conditions.
        let mut is_dirichlet = vec![false; nn];
        let mut p = vec![cfg.initial.pressure; nn];
        let mut f_full = vec![0.0; nn];
        let mut bcs = Vec::with_capacity(cfg.boundary.len());
        for (i, b) in cfg.boundary.iter().enumerate() {
            let missing = || {
                crate::ConfigError::new(
                    format!("boundary[{i}].tag"),
                    format!("the mesh has no boundary `{}`", b.tag),
                )
            };
            let boundary = mesh.boundary(&b.tag).ok_or_else(missing)?;
            let mut owned_nodes = Vec::new();
            match b.kind {
                BcKind::Dirichlet => {
                    for n in mesh.boundary_nodes(&b.tag).unwrap_or_default() {
                        let n = n as usize;
                        if !is_dirichlet[n] {
                            is_dirichlet[n] = true;
                            p[n] = b.value;
                            owned_nodes.push(n);
                        }
                    }
                }
                BcKind::TotalFlux => {
                    let length = mesh.boundary_measure(&b.tag).unwrap_or(0.0);
                    let q = b.value / length;
                    let npf = kind.nodes_per_facet();
                    for f in boundary.facets.chunks_exact(npf) {
                        let share = q * mesh.facet_measure(f) / npf as f64;
                        for &n in f {
                            f_full[n as usize] += share;
                        }
                    }
                }
            }
            bcs.push(Bc {
                tag: b.tag.clone(),
                kind: b.kind,
                value: b.value,
                owned_nodes,
            });
        }

        let reduced = Reduced::new(&pattern, &is_dirichlet);
        let n_free = reduced.free_nodes.len();
        let solver = if n_free > 0 {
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
        let cell_volume = (0..nc).map(|c| mesh.cell_volume(c)).collect();

        let mut model = FlowModel {
            viscosity: cfg.fluid.viscosity,
            k0: cfg.rock.permeability,
            kf: cfg.rock.fractured_permeability,
            storage: cfg.rock.specific_storage,
            max_step: cfg.time.max_step,
            perm: vec![cfg.rock.permeability; nc],
            cell_volume,
            perm_version: 1,
            k_full_version: 0,
            elem_stiff,
            k_full: vec![0.0; pattern.nnz()],
            m_full,
            f_full,
            is_dirichlet,
            reduced,
            red_values,
            solver,
            factored: None,
            p_old: p.clone(),
            p,
            last_inv_dt: 0.0,
            rhs: vec![0.0; n_free],
            bcs,
            qois,
            pattern,
            mesh,
        };
        model.assemble_stiffness();
        Ok(model)
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// Sets the per-cell damage `d ∈ [0, 1]` (values outside are clamped) and with it the
    /// permeability `k = (1 − d) k0 + d kf`. The matrix is marked for re-factorisation only
    /// if some permeability changed. On error nothing is changed.
    pub fn set_damage(&mut self, damage_per_cell: &[f64]) -> Result<(), FlowError> {
        let nc = self.mesh.num_cells();
        if damage_per_cell.len() != nc {
            return Err(FlowError::FieldLength {
                field: "damage",
                expected: nc,
                got: damage_per_cell.len(),
            });
        }
        if let Some(index) = damage_per_cell.iter().position(|d| !d.is_finite()) {
            return Err(FlowError::NonFinite {
                field: "damage",
                index,
            });
        }
        let mut changed = false;
        for (k, &d) in self.perm.iter_mut().zip(damage_per_cell) {
            let d = d.clamp(0.0, 1.0);
            let new = (1.0 - d) * self.k0 + d * self.kf;
            if new != *k {
                *k = new;
                changed = true;
            }
        }
        if changed {
            self.perm_version += 1;
        }
        Ok(())
    }

    /// Advances from `t_start` to `t_end` in `n = ceil((t_end − t_start)/max_step)` equal
    /// backward-Euler sub-steps (one without `max_step`; a ratio within 1e-9 of an integer
    /// is not rounded up).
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
        // Without storage the mass term vanishes: keep 1/Δt = 0 so Δt changes do not refactorise.
        let inv_dt = if self.storage > 0.0 { 1.0 / dt } else { 0.0 };
        let mut stats = FlowStepStats::default();
        for _ in 0..n {
            self.step(inv_dt, &mut stats)?;
        }
        Ok(stats)
    }

    /// Solves the steady problem `−div((k/μ) grad p) = 0` with the current boundary
    /// conditions and permeability (storage term dropped). Needs a Dirichlet boundary.
    pub fn solve_steady(&mut self) -> Result<FlowStepStats, FlowError> {
        if !self.is_dirichlet.iter().any(|&d| d) {
            return Err(FlowError::Solve {
                stage: "steady solve",
                message: "no dirichlet boundary: the steady pressure is not unique".into(),
            });
        }
        let mut stats = FlowStepStats::default();
        self.step(0.0, &mut stats)?;
        Ok(stats)
    }

    /// One backward-Euler step with the given 1/Δt (0: steady).
    fn step(&mut self, inv_dt: f64, stats: &mut FlowStepStats) -> Result<(), FlowError> {
        if self.k_full_version != self.perm_version {
            self.assemble_stiffness();
        }
        self.p_old.copy_from_slice(&self.p);
        self.last_inv_dt = inv_dt;
        stats.substeps += 1;
        let Some(solver) = self.solver.as_mut() else {
            return Ok(()); // every node is Dirichlet
        };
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
        if self.factored != Some(key) {
            self.factored = None;
            for &(full, red) in &self.reduced.map {
                self.red_values[red] = self.k_full[full] + inv_dt * self.m_full[full];
            }
            solver.factorise(&self.red_values)?;
            self.factored = Some(key);
            stats.factorisations += 1;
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
        solver.solve_in_place(&mut self.rhs)?;
        stats.solves += 1;
        for (r, &i) in self.reduced.free_nodes.iter().enumerate() {
            self.p[i] = self.rhs[r];
        }
        Ok(())
    }

    /// Scatters `Σ (k_e/μ) K_e` into the full stiffness values.
    fn assemble_stiffness(&mut self) {
        let npc = self.mesh.kind.nodes_per_cell();
        let nn2 = npc * npc;
        self.k_full.fill(0.0);
        for c in 0..self.mesh.num_cells() {
            let s = self.perm[c] / self.viscosity;
            let ke = &self.elem_stiff[c * nn2..(c + 1) * nn2];
            for (&pos, &k) in self.pattern.scatter[c * nn2..(c + 1) * nn2].iter().zip(ke) {
                self.k_full[pos] += s * k;
            }
        }
        self.k_full_version = self.perm_version;
    }

    /// Nodal pressure, Pa.
    pub fn pressure(&self) -> &[f64] {
        &self.p
    }

    /// Per-cell permeability, m².
    pub fn permeability(&self) -> &[f64] {
        &self.perm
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

    /// Darcy velocity `−(k/μ) grad p` per cell at the reference-element centre (the centroid
    /// for triangles and parallelograms), `dim` components per cell, m/s.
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
        for c in 0..self.mesh.num_cells() {
            self.mesh.cell_coords(c, &mut coords);
            shape::physical_gradients(kind, &coords, &xi, &mut g);
            let s = -self.perm[c] / self.viscosity;
            let v = &mut out[c * dim..(c + 1) * dim];
            v.fill(0.0);
            for (k, &n) in self.mesh.cell_nodes(c).iter().enumerate() {
                for d in 0..dim {
                    v[d] += s * g[k * dim + d] * self.p[n as usize];
                }
            }
        }
    }

    /// Residual of the full (unreduced) system at node `i` for the last step:
    /// `(M (p − p_old)/Δt + K p − f)_i`, the inflow through the boundary at that node.
    fn reaction(&self, i: usize) -> f64 {
        let pat = &self.pattern;
        let mut r = -self.f_full[i];
        for pos in pat.col_ptr[i]..pat.col_ptr[i + 1] {
            let j = pat.row_idx[pos];
            r += self.last_inv_dt * self.m_full[pos] * (self.p[j] - self.p_old[j])
                + self.k_full[pos] * self.p[j];
        }
        r
    }

    /// Outward volumetric flux through a tagged boundary over the last step, m²/s (2D).
    ///
    /// Dirichlet boundary: minus the sum of the consistent nodal reactions at its nodes
    /// (conservative: the balance over all boundaries closes to round-off in steady state, and
    /// to the storage rate in transient). A corner shared by two Dirichlet boundaries belongs
    /// to the first one listed. `total_flux`: `−Q`. Other mesh boundaries: 0 (no flow).
    /// `None` if the mesh has no such boundary.
    pub fn boundary_flux(&self, tag: &str) -> Option<f64> {
        match self.bcs.iter().find(|b| b.tag == tag) {
            Some(Bc {
                kind: BcKind::Dirichlet,
                owned_nodes,
                ..
            }) => Some(-owned_nodes.iter().map(|&i| self.reaction(i)).sum::<f64>()),
            Some(Bc {
                kind: BcKind::TotalFlux,
                value,
                ..
            }) => Some(-value),
            None => self.mesh.boundary(tag).map(|_| 0.0),
        }
    }

    /// The configured QoIs in config order, then `mean_permeability` (m²).
    pub fn qois(&self) -> Vec<Qoi> {
        qoi::evaluate(self, &self.qois)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{
        BoundaryConfig, FluidConfig, InitialConfig, MeshConfig, QoiConfig, RockConfig, TimeConfig,
    };
    use mesh::CellKind;

    const K0: f64 = 1e-15;
    const KF: f64 = 1e-11;
    const MU: f64 = 1e-3;
    const L: f64 = 0.1;
    const H: f64 = 0.05;
    const P0: f64 = 1e6;

    fn bc(tag: &str, kind: BcKind, value: f64) -> BoundaryConfig {
        BoundaryConfig {
            tag: tag.into(),
            kind,
            value,
        }
    }

    fn config(cell: CellKind, nx: usize, ny: usize, boundary: Vec<BoundaryConfig>) -> FlowConfig {
        FlowConfig {
            mesh: MeshConfig::Rectangle {
                cell,
                x: [0.0, L],
                y: [0.0, H],
                nx,
                ny,
            },
            fluid: FluidConfig { viscosity: MU },
            rock: RockConfig {
                permeability: K0,
                fractured_permeability: KF,
                specific_storage: 1e-9,
            },
            time: TimeConfig::default(),
            initial: InitialConfig::default(),
            boundary,
            qoi: vec![],
        }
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
            assert_eq!(
                stats,
                FlowStepStats {
                    substeps: 1,
                    factorisations: 1,
                    solves: 1
                }
            );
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
        assert_eq!(
            s,
            FlowStepStats {
                substeps: 10,
                factorisations: 1,
                solves: 10
            }
        );
        let s = m.advance(1e-3, 2e-3).unwrap();
        assert_eq!(
            s,
            FlowStepStats {
                substeps: 10,
                factorisations: 0,
                solves: 10
            }
        );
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
        assert_eq!(
            m.advance(5e-3, 5.05e-3).unwrap(),
            FlowStepStats {
                substeps: 1,
                factorisations: 1,
                solves: 1
            }
        );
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
