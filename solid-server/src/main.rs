//! `solid-server`: the peridynamics of [`solid_server`] behind the continua
//! protocol. This file only converts between the library and the wire types.

use proto::server::{field_spec, Solver, StepReport};
use proto::{FieldId, Geometry, ParticleGeometry, QoiValue, Ready, Role, Setup};
use solid_server::{SolidConfig, SolidModel};

#[derive(Default)]
struct SolidSolver {
    model: Option<SolidModel>,
}

impl Solver for SolidSolver {
    fn inputs(&self) -> Vec<FieldId> {
        vec![FieldId::PressureOnParticles]
    }
    fn gives(&self) -> Vec<FieldId> {
        vec![FieldId::Damage, FieldId::Displacement]
    }
    fn dimensions(&self) -> Vec<u32> {
        vec![2, 3]
    }
    fn setup(&mut self, setup: &Setup) -> Result<Ready, String> {
        let cfg: SolidConfig =
            toml::from_str(&setup.config_toml).map_err(|e| format!("bad `solid` table: {e}"))?;
        cfg.validate()
            .map_err(|e| format!("`solid.{}`: {}", e.key, e.reason))?;
        let model = SolidModel::new(&cfg).map_err(|e| e.to_string())?;
        let n = model.num_particles();
        let ready = Ready {
            geometry: Geometry::Particles(ParticleGeometry {
                dim: model.dim() as u32,
                positions: model.positions().to_vec(),
                volumes: model.volumes().to_vec(),
                block_ids: model.block_ids().to_vec(),
            }),
            outputs: vec![
                field_spec(FieldId::Damage, n, 1),
                field_spec(FieldId::Displacement, n, model.dim() as u32),
            ],
        };
        tracing::info!(
            particles = n,
            stable_dt = model.stable_time_step(),
            "solid model built"
        );
        self.model = Some(model);
        Ok(ready)
    }
    fn step(&mut self, t_start: f64, t_end: f64, inputs: &[&[f64]]) -> Result<StepReport, String> {
        let model = self.model.as_mut().ok_or("not set up")?;
        model
            .set_pore_pressure(inputs[0])
            .map_err(|e| e.to_string())?;
        let stats = model.advance(t_start, t_end).map_err(|e| e.to_string())?;
        let qois = model
            .qois()
            .into_iter()
            .map(|q| QoiValue::new(q.name, q.unit, q.value))
            .collect();
        Ok(StepReport {
            qois,
            counters: vec![
                ("substeps".into(), u64::from(stats.substeps)),
                ("newly_broken_bonds".into(), stats.newly_broken),
                ("adr_iterations".into(), stats.iterations),
            ],
        })
    }
    fn output(&self, id: FieldId) -> &[f64] {
        match (id, &self.model) {
            (FieldId::Damage, Some(m)) => m.damage(),
            (FieldId::Displacement, Some(m)) => m.displacement(),
            _ => &[],
        }
    }
}

fn main() -> std::process::ExitCode {
    let build = proto::build_id(env!("CARGO_PKG_NAME"), env!("CARGO_PKG_VERSION"));
    proto::server::main(Role::Solid, build, &mut SolidSolver::default())
}
