//! The fields a record of the flow model holds ([`FlowModel::record_fields`]).

use super::FlowModel;
use proto::{Location, RecordField};

impl FlowModel {
    /// The model's current fields as record fields, in this order:
    ///
    /// - `pressure` \[Pa\] at the nodes;
    /// - `temperature` \[K\] at the nodes (where the model holds it), only with `[thermal]`;
    /// - `conversion` \[-\] at the nodes, `1 − X` with X the species mass fraction (the
    ///   quantity whose volume mean is the `mean_conversion` QoI), only with `[reaction]`;
    /// - `permeability` \[m^2\] per cell: the damage / crack-opening dependent permeability
    ///   the solver assembles ([`FlowModel::permeability`]);
    /// - `darcy_velocity` \[m/s\] per cell, `dim` components: `−(k/μ)(∇p − ρ_f g)` at the
    ///   reference-element centre ([`FlowModel::darcy_velocity`]; `−(k/μ)∇p` without
    ///   gravity).
    ///
    /// Cell values follow the mesh's cell order (its single cell block, as the published
    /// geometry lists them); node values the mesh's node order.
    pub fn record_fields(&self) -> Vec<RecordField> {
        let mut out = Vec::with_capacity(5);
        out.push(RecordField::scalar(
            "pressure",
            "Pa",
            Location::Nodes,
            self.pressure().to_vec(),
        ));
        if let Some(t) = self.temperature() {
            out.push(RecordField::scalar(
                "temperature",
                "K",
                Location::Nodes,
                t.to_vec(),
            ));
        }
        if let Some(x) = self.mass_fraction() {
            out.push(RecordField::scalar(
                "conversion",
                "-",
                Location::Nodes,
                x.iter().map(|x| 1.0 - x).collect(),
            ));
        }
        out.push(RecordField::scalar(
            "permeability",
            "m^2",
            Location::Cells,
            self.permeability().to_vec(),
        ));
        out.push(RecordField::vector(
            "darcy_velocity",
            "m/s",
            Location::Cells,
            self.mesh.dim as u32,
            self.darcy_velocity(),
        ));
        out
    }
}

#[cfg(test)]
mod tests {
    use crate::config::{BcKind, MeshConfig, ReactionConfig, ThermalConfig};
    use crate::model::tests::{base, bc, model};
    use crate::FlowModel;
    use mesh::CellKind;
    use proto::{Location, RecordField};

    fn summary(f: &[RecordField]) -> Vec<(&str, &str, Location, u32, usize)> {
        f.iter()
            .map(|f| {
                (
                    f.name.as_str(),
                    f.unit.as_str(),
                    f.location,
                    f.components,
                    f.entities(),
                )
            })
            .collect()
    }

    fn rectangle(cell: CellKind) -> MeshConfig {
        MeshConfig::Rectangle {
            cell,
            x: [0.0, 2.0],
            y: [-1.0, 0.5],
            nx: 5,
            ny: 3,
        }
    }

    /// Sets the nodal pressure to `p0 + g·x` and returns the model.
    fn with_linear_pressure(mut m: FlowModel, p0: f64, g: &[f64]) -> FlowModel {
        for i in 0..m.mesh.num_nodes() {
            let x = m.mesh.point(i);
            m.state.pressure[i] = p0 + x.iter().zip(g).map(|(x, g)| x * g).sum::<f64>();
        }
        m
    }

    #[test]
    fn pressure_only_model_records_pressure_permeability_and_darcy_velocity() {
        let cfg = base(
            rectangle(CellKind::Quad4),
            vec![bc("left", BcKind::Dirichlet, 1.0)],
        );
        let m = model(&cfg).unwrap();
        let (nn, nc) = (m.mesh().num_nodes(), m.mesh().num_cells());
        let f = m.record_fields();
        assert_eq!(
            summary(&f),
            [
                ("pressure", "Pa", Location::Nodes, 1, nn),
                ("permeability", "m^2", Location::Cells, 1, nc),
                ("darcy_velocity", "m/s", Location::Cells, 2, nc),
            ]
        );
        assert_eq!(f[0].values, m.pressure());
        assert_eq!(f[1].values, m.permeability());
        assert_eq!(f[2].values.len(), 2 * nc);
    }

    #[test]
    fn permeability_record_follows_the_damage() {
        let cfg = base(
            rectangle(CellKind::Tri3),
            vec![bc("left", BcKind::Dirichlet, 1.0)],
        );
        let mut m = model(&cfg).unwrap();
        let nc = m.mesh().num_cells();
        let d: Vec<f64> = (0..nc).map(|c| c as f64 / nc as f64).collect();
        m.set_damage(&d).unwrap();
        let f = m.record_fields();
        let k = &f.iter().find(|f| f.name == "permeability").unwrap().values;
        // base(): k0 = 1, kf = 10: k = (1 − d) + 10 d.
        for c in 0..nc {
            assert!((k[c] - (1.0 + 9.0 * d[c])).abs() < 1e-15 * 10.0, "cell {c}");
        }
    }

    #[test]
    fn uniform_gradient_gives_the_analytic_darcy_velocity_in_every_cell() {
        let meshes = [
            rectangle(CellKind::Tri3),
            rectangle(CellKind::Quad4),
            MeshConfig::Box {
                cell: CellKind::Tet4,
                x: [0.0, 1.0],
                y: [0.0, 2.0],
                z: [-1.0, 0.0],
                nx: 2,
                ny: 3,
                nz: 2,
            },
            MeshConfig::Box {
                cell: CellKind::Hex8,
                x: [0.0, 1.0],
                y: [0.0, 2.0],
                z: [-1.0, 0.0],
                nx: 2,
                ny: 3,
                nz: 2,
            },
        ];
        for mesh in meshes {
            let mut cfg = base(mesh, vec![bc("left", BcKind::Dirichlet, 0.0)]);
            let (k, mu) = (3.0e-13, 2.0e-3);
            cfg.rock.permeability = k;
            cfg.rock.fractured_permeability = 1.0e-11;
            cfg.fluid.viscosity = mu;
            let dim = cfg.dim().unwrap();
            let g = [1.5e5, -2.5e5, 0.75e5];
            let m = with_linear_pressure(model(&cfg).unwrap(), 1.0e6, &g[..dim]);
            let f = m.record_fields();
            let v = f.iter().find(|f| f.name == "darcy_velocity").unwrap();
            assert_eq!(v.components as usize, dim);
            assert_eq!(v.entities(), m.mesh().num_cells());
            let exact: Vec<f64> = g[..dim].iter().map(|g| -k / mu * g).collect();
            let scale = exact.iter().map(|e| e.abs()).fold(0.0, f64::max);
            for (c, vc) in v.values.chunks_exact(dim).enumerate() {
                for d in 0..dim {
                    assert!(
                        (vc[d] - exact[d]).abs() <= 1e-12 * scale,
                        "{:?} cell {c}: v[{d}] = {} vs {}",
                        m.mesh().kind,
                        vc[d],
                        exact[d]
                    );
                }
            }
        }
    }

    #[test]
    fn coupled_model_records_temperature_and_conversion_at_the_nodes() {
        let mut cfg = base(
            rectangle(CellKind::Quad4),
            vec![bc("left", BcKind::Dirichlet, 1.0e5)],
        );
        cfg.thermal = Some(ThermalConfig {
            density: 2000.0,
            heat_capacity: 1000.0,
            conductivity: 2.0,
            heat_source: None,
        });
        cfg.reaction = Some(ReactionConfig {
            prefactor: 1.0,
            activation_energy: 0.0,
            pressure_exponent: 0.0,
            reference_pressure: 1.0e5,
            order: 1.0,
            coefficient_a: 0.0,
            exponent_m: 0.0,
            heat_of_reaction: 0.0,
            gas_generation: 0.0,
            depletion_scale: None,
        });
        cfg.initial.temperature = Some(300.0);
        cfg.initial.mass_fraction = Some(0.75);
        let m = model(&cfg).unwrap();
        let (nn, nc) = (m.mesh().num_nodes(), m.mesh().num_cells());
        let f = m.record_fields();
        assert_eq!(
            summary(&f),
            [
                ("pressure", "Pa", Location::Nodes, 1, nn),
                ("temperature", "K", Location::Nodes, 1, nn),
                ("conversion", "-", Location::Nodes, 1, nn),
                ("permeability", "m^2", Location::Cells, 1, nc),
                ("darcy_velocity", "m/s", Location::Cells, 2, nc),
            ]
        );
        assert!(f[1].values.iter().all(|&t| t == 300.0));
        assert!(f[2].values.iter().all(|&x| x == 0.25));
    }
}
