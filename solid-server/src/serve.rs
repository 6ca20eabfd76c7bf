//! The server loop both solid builds share (`solid-server`, state-based LPS, and
//! `solid-server-pmb`, bond-based): it only converts between the library and the wire
//! types; the command line, the message loop and the channels are `proto::server`'s.

use proto::server::{field_spec, Built, Discretized, ServerTable, Solver, StepReport};
use proto::{FieldId, Geometry, ParticleGeometry, Role, CAPABILITY_CHECKPOINT};
use solid_server::kernel::ForceModel;
use solid_server::{KnownParticles, SolidConfig, SolidError, SolidModel};

struct SolidSolver {
    force_model: ForceModel,
    model: Option<SolidModel>,
    /// θ and the crack opening of the model's current state (refreshed after setup, each
    /// step and each restore: the outputs a partner may take).
    dilatation: Vec<f64>,
    crack_opening: Vec<f64>,
}

impl SolidSolver {
    fn model(&mut self) -> Result<&mut SolidModel, String> {
        self.model.as_mut().ok_or_else(|| "not set up".to_string())
    }
    fn refresh_outputs(&mut self) {
        if let Some(m) = &self.model {
            self.dilatation = m.volumetric_strain();
            self.crack_opening = m.crack_opening();
        }
    }
}

/// A library error as a message naming the full key (`solid.<key>`).
fn named(e: SolidError) -> String {
    match e {
        SolidError::Config(c) => c.within("solid").to_string(),
        other => format!("`solid`: {other}"),
    }
}

/// Parses, validates and builds the model of the `[solid]` table (`for_check`: the
/// lighter model of [`SolidModel::check_with_force_model`]), handing its particles to
/// `discretized` as soon as they are known (a run) or once built (a check).
fn build(
    table: &ServerTable,
    force_model: ForceModel,
    for_check: bool,
    discretized: Discretized,
) -> Result<SolidModel, String> {
    let cfg: SolidConfig = table.parse("solid")?;
    cfg.validate().map_err(|e| e.within("solid").to_string())?;
    let mesh = match &cfg.mesh {
        Some(spec) => Some(
            mesh::io::load(spec, table.base_dir)
                .map_err(|e| format!("`solid.{}`: {e}", spec.source_key()))?,
        ),
        None => None,
    };
    if for_check {
        let model = SolidModel::check_with_force_model(&cfg, mesh, force_model).map_err(named)?;
        discretized(geometry(KnownParticles {
            dim: model.dim(),
            positions: model.positions(),
            volumes: model.volumes(),
            block_ids: model.block_ids(),
            block_names: model.block_names(),
        }))?;
        Ok(model)
    } else {
        let mut published = Ok(());
        let model = SolidModel::with_force_model_announcing(&cfg, mesh, force_model, &mut |p| {
            published = discretized(geometry(p));
        })
        .map_err(named)?;
        published?;
        Ok(model)
    }
}

fn geometry(p: KnownParticles<'_>) -> Geometry {
    Geometry::Particles(ParticleGeometry {
        dim: p.dim as u32,
        positions: p.positions.to_vec(),
        volumes: p.volumes.to_vec(),
        block_ids: p.block_ids.to_vec(),
        block_names: p.block_names.to_vec(),
    })
}

impl SolidSolver {
    /// What set-up (or check) tells the orchestrator of `model`, which the solver keeps.
    fn built(&mut self, model: SolidModel) -> Result<Built, String> {
        let n = model.num_particles();
        let built = Built {
            outputs: vec![
                field_spec(FieldId::Damage, n, 1),
                field_spec(FieldId::Displacement, n, model.dim() as u32),
                field_spec(FieldId::Dilatation, n, 1),
                field_spec(FieldId::CrackOpening, n, 1),
            ],
            derived: model.derived().to_vec(),
        };
        tracing::info!(
            particles = n,
            force_model = ?self.force_model,
            stable_dt = model.stable_time_step(),
            "solid model built"
        );
        self.model = Some(model);
        self.refresh_outputs();
        Ok(built)
    }
}

impl Solver for SolidSolver {
    fn inputs(&self) -> Vec<FieldId> {
        vec![
            FieldId::PressureOnParticles,
            FieldId::TemperatureOnParticles,
        ]
    }
    fn gives(&self) -> Vec<FieldId> {
        vec![
            FieldId::Damage,
            FieldId::Displacement,
            FieldId::Dilatation,
            FieldId::CrackOpening,
        ]
    }
    fn dimensions(&self) -> Vec<u32> {
        vec![2, 3]
    }
    fn capabilities(&self) -> Vec<String> {
        vec![
            CAPABILITY_CHECKPOINT.to_string(),
            proto::CAPABILITY_RECORD.to_string(),
        ]
    }
    fn setup(&mut self, table: &ServerTable, discretized: Discretized) -> Result<Built, String> {
        self.built(build(table, self.force_model, false, discretized)?)
    }
    fn check(&mut self, table: &ServerTable, discretized: Discretized) -> Result<Built, String> {
        self.built(build(table, self.force_model, true, discretized)?)
    }
    fn step(
        &mut self,
        t_start: f64,
        t_end: f64,
        inputs: &[Option<&[f64]>],
    ) -> Result<StepReport, String> {
        let model = self.model()?;
        // Unfed inputs (no exchange feeds them): the particles keep their initial pore
        // pressure and their reference temperature.
        if let Some(pressure) = inputs[0] {
            model
                .set_pore_pressure(pressure)
                .map_err(|e| e.to_string())?;
        }
        if let Some(temperature) = inputs[1] {
            model
                .set_temperature(temperature)
                .map_err(|e| e.to_string())?;
        }
        let stats = model.advance(t_start, t_end).map_err(|e| e.to_string())?;
        let report = StepReport {
            qois: model.qois(),
            counters: vec![
                ("substeps".into(), u64::from(stats.substeps)),
                ("newly_broken_bonds".into(), stats.newly_broken),
                ("adr_iterations".into(), stats.iterations),
                ("pending_broken_bonds".into(), stats.pending_breaks),
            ],
        };
        self.refresh_outputs();
        Ok(report)
    }
    fn output(&self, id: FieldId) -> &[f64] {
        match (id, &self.model) {
            (FieldId::Damage, Some(m)) => m.damage(),
            (FieldId::Displacement, Some(m)) => m.displacement(),
            (FieldId::Dilatation, Some(_)) => &self.dilatation,
            (FieldId::CrackOpening, Some(_)) => &self.crack_opening,
            _ => &[],
        }
    }
    fn snapshot(&self) -> Result<Vec<u8>, String> {
        self.model
            .as_ref()
            .map(SolidModel::snapshot)
            .ok_or_else(|| "not set up".to_string())
    }
    fn restore(&mut self, state: &[u8]) -> Result<(), String> {
        self.model()?.restore(state).map_err(|e| e.to_string())?;
        self.refresh_outputs();
        Ok(())
    }
    fn record_fields(&self) -> Result<Vec<proto::RecordField>, String> {
        self.model
            .as_ref()
            .map(|m| m.record_fields())
            .ok_or_else(|| "not set up".to_string())
    }
}

/// Runs the server of `binary` (its name, for the build id) with `force_model`.
pub fn main(binary: &str, force_model: ForceModel) -> std::process::ExitCode {
    let build = proto::build_id(binary, env!("CARGO_PKG_VERSION"));
    let mut solver = SolidSolver {
        force_model,
        model: None,
        dilatation: Vec::new(),
        crack_opening: Vec::new(),
    };
    proto::server::main(Role::Solid, build, &mut solver)
}
