//! `flow-server`: the FE flow physics of [`flow_server`] behind the continua protocol.
//! This file only converts between the library and the wire types; the command line,
//! the message loop and the channels are `proto::server`'s.

use flow_server::{FlowConfig, FlowError, FlowModel};
use proto::server::{field_spec, Built, Discretized, ServerTable, Solver, StepReport};
use proto::{FieldId, Geometry, Role, CAPABILITY_CHECKPOINT};

#[derive(Default)]
struct FlowSolver {
    model: Option<FlowModel>,
    /// The nodal temperature of a model without `[thermal]` (uniform and fixed), published
    /// as `temperature`.
    fixed_temperature: Vec<f64>,
}

impl FlowSolver {
    fn model(&mut self) -> Result<&mut FlowModel, String> {
        self.model.as_mut().ok_or_else(|| "not set up".to_string())
    }
}

/// A library error as a message naming the full key (`flow.<key>`).
fn named(e: FlowError) -> String {
    match e {
        FlowError::Config(c) => c.within("flow").to_string(),
        other => format!("`flow`: {other}"),
    }
}

/// Parses and validates the `[flow]` table and loads its mesh.
fn parse(table: &ServerTable) -> Result<(FlowConfig, mesh::Mesh), String> {
    let cfg: FlowConfig = table.parse("flow")?;
    cfg.validate().map_err(|e| e.within("flow").to_string())?;
    let mesh = mesh::io::load(&cfg.mesh, table.base_dir)
        .map_err(|e| format!("`flow.{}`: {e}", cfg.mesh.source_key()))?;
    Ok((cfg, mesh))
}

/// The fields a run's discretization announces (on the mesh it published).
fn built(mesh: &mesh::Mesh) -> Built {
    Built {
        outputs: vec![
            field_spec(FieldId::Pressure, mesh.num_nodes(), 1),
            field_spec(FieldId::Temperature, mesh.num_nodes(), 1),
        ],
        derived: Vec::new(),
    }
}

fn geometry(mesh: &mesh::Mesh) -> Geometry {
    Geometry::Mesh(mesh::wire::to_geometry(mesh))
}

impl Solver for FlowSolver {
    fn inputs(&self) -> Vec<FieldId> {
        vec![
            FieldId::DamageOnCells,
            FieldId::VolumetricStrainOnCells,
            FieldId::CrackOpeningOnCells,
        ]
    }
    fn gives(&self) -> Vec<FieldId> {
        vec![FieldId::Pressure, FieldId::Temperature]
    }
    fn dimensions(&self) -> Vec<u32> {
        flow_server::DIMENSIONS.iter().map(|&d| d as u32).collect()
    }
    fn capabilities(&self) -> Vec<String> {
        vec![
            CAPABILITY_CHECKPOINT.to_string(),
            proto::CAPABILITY_RECORD.to_string(),
        ]
    }
    fn check(&mut self, table: &ServerTable, discretized: Discretized) -> Result<Built, String> {
        let (cfg, mesh) = parse(table)?;
        let mesh = FlowModel::check(&cfg, mesh).map_err(named)?;
        discretized(geometry(&mesh))?;
        Ok(built(&mesh))
    }
    fn setup(&mut self, table: &ServerTable, discretized: Discretized) -> Result<Built, String> {
        // The mesh is published before the model is built: the orchestrator maps it
        // meanwhile (a table the model refuses still fails the set-up after it).
        let (cfg, mesh) = parse(table)?;
        discretized(geometry(&mesh))?;
        let model = FlowModel::new(&cfg, mesh).map_err(named)?;
        let mesh = model.mesh();
        let built = built(mesh);
        tracing::info!(
            nodes = mesh.num_nodes(),
            cells = mesh.num_cells(),
            "flow model built"
        );
        self.fixed_temperature = match model.temperature() {
            Some(_) => Vec::new(),
            None => vec![model.fixed_temperature(); mesh.num_nodes()],
        };
        self.model = Some(model);
        Ok(built)
    }
    fn step(
        &mut self,
        t_start: f64,
        t_end: f64,
        inputs: &[Option<&[f64]>],
    ) -> Result<StepReport, String> {
        let model = self.model()?;
        // Unfed inputs (no exchange feeds them): the cells keep their initial damage,
        // no strain and no opening.
        if let Some(damage) = inputs[0] {
            model.set_damage(damage).map_err(|e| e.to_string())?;
        }
        if let Some(strain) = inputs[1] {
            model
                .set_volumetric_strain(strain)
                .map_err(|e| e.to_string())?;
        }
        if let Some(opening) = inputs[2] {
            model
                .set_crack_opening(opening)
                .map_err(|e| e.to_string())?;
        }
        let stats = model.advance(t_start, t_end).map_err(|e| e.to_string())?;
        Ok(StepReport {
            qois: model.qois(),
            counters: vec![
                ("substeps".into(), u64::from(stats.substeps)),
                ("factorisations".into(), u64::from(stats.factorisations)),
                ("solves".into(), u64::from(stats.solves)),
            ],
        })
    }
    fn output(&self, id: FieldId) -> &[f64] {
        match (id, &self.model) {
            (FieldId::Pressure, Some(m)) => m.pressure(),
            (FieldId::Temperature, Some(m)) => m.temperature().unwrap_or(&self.fixed_temperature),
            _ => &[],
        }
    }
    fn snapshot(&self) -> Result<Vec<u8>, String> {
        self.model
            .as_ref()
            .map(FlowModel::snapshot)
            .ok_or_else(|| "not set up".to_string())
    }
    fn restore(&mut self, state: &[u8]) -> Result<(), String> {
        self.model()?.restore(state).map_err(|e| e.to_string())
    }
    fn record_fields(&self) -> Result<Vec<proto::RecordField>, String> {
        self.model
            .as_ref()
            .map(|m| m.record_fields())
            .ok_or_else(|| "not set up".to_string())
    }
}

fn main() -> std::process::ExitCode {
    let build = proto::build_id(env!("CARGO_PKG_NAME"), env!("CARGO_PKG_VERSION"));
    proto::server::main(Role::Flow, build, &mut FlowSolver::default())
}
