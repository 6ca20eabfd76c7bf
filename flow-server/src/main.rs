//! `flow-server`: the FE flow physics of [`flow_server`] behind the continua
//! protocol. This file only converts between the library and the wire types.

use flow_server::{FlowConfig, FlowModel};
use proto::server::{field_spec, Solver, StepReport};
use proto::{FieldId, Geometry, MeshGeometry, QoiValue, Ready, Role, Setup};

#[derive(Default)]
struct FlowSolver {
    model: Option<FlowModel>,
}

impl FlowSolver {
    fn model(&mut self) -> Result<&mut FlowModel, String> {
        self.model.as_mut().ok_or_else(|| "not set up".to_string())
    }
}

fn cell_kind(kind: mesh::CellKind) -> proto::CellKind {
    match kind {
        mesh::CellKind::Tri3 => proto::CellKind::Tri3,
        mesh::CellKind::Quad4 => proto::CellKind::Quad4,
        mesh::CellKind::Tet4 => proto::CellKind::Tet4,
        mesh::CellKind::Hex8 => proto::CellKind::Hex8,
    }
}

impl Solver for FlowSolver {
    fn inputs(&self) -> Vec<FieldId> {
        vec![FieldId::DamageOnCells]
    }
    fn gives(&self) -> Vec<FieldId> {
        vec![FieldId::Pressure]
    }
    fn dimensions(&self) -> Vec<u32> {
        vec![2, 3]
    }
    fn setup(&mut self, setup: &Setup) -> Result<Ready, String> {
        let cfg: FlowConfig =
            toml::from_str(&setup.config_toml).map_err(|e| format!("bad `flow` table: {e}"))?;
        cfg.validate()
            .map_err(|e| format!("`flow.{}`: {}", e.key, e.reason))?;
        let model = FlowModel::new(&cfg).map_err(|e| e.to_string())?;
        let mesh = model.mesh();
        let ready = Ready {
            geometry: Geometry::Mesh(MeshGeometry {
                dim: mesh.dim as u32,
                kind: cell_kind(mesh.kind),
                points: mesh.points.clone(),
                cells: mesh.cells.clone(),
            }),
            outputs: vec![field_spec(FieldId::Pressure, mesh.num_nodes(), 1)],
        };
        tracing::info!(
            nodes = mesh.num_nodes(),
            cells = mesh.num_cells(),
            "flow model built"
        );
        self.model = Some(model);
        Ok(ready)
    }
    fn step(&mut self, t_start: f64, t_end: f64, inputs: &[&[f64]]) -> Result<StepReport, String> {
        let model = self.model()?;
        model.set_damage(inputs[0]).map_err(|e| e.to_string())?;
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
                ("factorisations".into(), u64::from(stats.factorisations)),
                ("solves".into(), u64::from(stats.solves)),
            ],
        })
    }
    fn output(&self, id: FieldId) -> &[f64] {
        match (id, &self.model) {
            (FieldId::Pressure, Some(m)) => m.pressure(),
            _ => &[],
        }
    }
}

fn main() -> std::process::ExitCode {
    let build = proto::build_id(env!("CARGO_PKG_NAME"), env!("CARGO_PKG_VERSION"));
    proto::server::main(Role::Flow, build, &mut FlowSolver::default())
}
