//! Post-processing of the last step: mean permeability, Darcy velocities, boundary fluxes
//! (consistent reactions), QoIs.

use super::FlowModel;
use crate::config::{BcField, BcKind};
use crate::newton::Field;
use crate::qoi;
use mesh::{shape, MAX_DIM, MAX_NODES_PER_CELL};

impl FlowModel {
    /// Volume-weighted mean permeability, m².
    pub fn mean_permeability(&self) -> f64 {
        let (kv, v) = self
            .cache
            .perm
            .iter()
            .zip(&self.cache.cell_volume)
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
        let rho_g = self.par.rho_g;
        let p = &self.state.pressure;
        for c in 0..self.mesh.num_cells() {
            self.mesh.cell_coords(c, &mut coords);
            shape::physical_gradients(kind, &coords, &xi, &mut g);
            let s = -self.cache.perm[c] / self.par.viscosity;
            let v = &mut out[c * dim..(c + 1) * dim];
            for d in 0..dim {
                v[d] = -s * rho_g[d];
            }
            for (k, &n) in self.mesh.cell_nodes(c).iter().enumerate() {
                for d in 0..dim {
                    v[d] += s * g[k * dim + d] * p[n as usize];
                }
            }
        }
    }

    /// Residual of the full (unreduced) pressure equation at node `i` for the last step:
    /// the inflow through the boundary at that node.
    fn reaction(&self, i: usize) -> f64 {
        let c = &self.cache;
        if let Some(cp) = &c.coupled {
            return cp.reaction(Field::P, i);
        }
        let pat = &c.pattern;
        let p = &self.state.pressure;
        let mut r = -c.f_full[i];
        for pos in pat.col_ptr[i]..pat.col_ptr[i + 1] {
            let j = pat.row_idx[pos];
            r += c.last_inv_dt * c.m_full[pos] * (p[j] - c.p_old[j]) + c.k_full[pos] * p[j];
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
            .par
            .bcs
            .iter()
            .find(|b| b.tag == tag && b.field == BcField::Pressure);
        match bc {
            Some(b) if b.kind == BcKind::Dirichlet => {
                Some(-b.owned_nodes.iter().map(|&i| self.reaction(i)).sum::<f64>())
            }
            Some(b) if b.kind == BcKind::TotalFlux => Some(-b.value.at(self.state.time)),
            _ => self.mesh.boundary(tag).map(|_| 0.0),
        }
    }

    /// Outward heat flux through a tagged boundary over the last step, W/m (2D) or W (3D):
    /// Dirichlet: minus the consistent reactions; `total_flux`: `−Q(t)`; Robin:
    /// `∫ h (T − T_ambient) dΓ`; otherwise 0. `None` without `[thermal]` or if the mesh has
    /// no such boundary.
    pub fn boundary_heat_flux(&self, tag: &str) -> Option<f64> {
        let c = self.cache.coupled.as_ref()?;
        let temp = self.state.temperature.as_deref()?;
        let bc = self
            .par
            .bcs
            .iter()
            .find(|b| b.tag == tag && b.field == BcField::Temperature);
        match bc {
            Some(b) => Some(-crate::energy::thermal_inflow(b, c, temp, self.state.time)),
            None => self.mesh.boundary(tag).map(|_| 0.0),
        }
    }

    /// The configured QoIs in config order, then `mean_permeability` (m²), then
    /// `max_temperature` (K, with `[thermal]`) and `mean_conversion` (-, with `[reaction]`).
    pub fn qois(&self) -> Vec<proto::QoiValue> {
        qoi::evaluate(self, &self.par.qois)
    }
}
