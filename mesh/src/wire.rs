//! A [`Mesh`] as the geometry a flow server publishes ([`proto::MeshGeometry`]) and back:
//! nodes, cells (one block per cell kind), regions and tagged boundary facets.

use proto::{BoundaryFacets, CellBlock, MeshGeometry};

use crate::{Boundary, Mesh, MeshError};

/// The wire form of `mesh`.
pub fn to_geometry(mesh: &Mesh) -> MeshGeometry {
    MeshGeometry {
        dim: mesh.dim as u32,
        points: mesh.points.clone(),
        blocks: vec![CellBlock {
            kind: mesh.kind,
            cells: mesh.cells.clone(),
            regions: mesh.cell_regions.clone(),
        }],
        region_names: mesh.region_names.clone(),
        boundaries: mesh
            .boundaries
            .iter()
            .map(|b| BoundaryFacets {
                tag: b.name.clone(),
                facets: b.facets.clone(),
            })
            .collect(),
    }
}

/// The mesh of a published geometry, checked as [`Mesh::new`] checks any mesh.
pub fn from_geometry(g: &MeshGeometry) -> Result<Mesh, MeshError> {
    let [block] = g.blocks.as_slice() else {
        return Err(MeshError::Io {
            message: format!(
                "the geometry has {} cell blocks; a mesh holds exactly one cell kind",
                g.blocks.len()
            ),
        });
    };
    let boundaries = g
        .boundaries
        .iter()
        .map(|b| Boundary {
            name: b.tag.clone(),
            facets: b.facets.clone(),
        })
        .collect();
    Mesh::new(
        g.dim as usize,
        block.kind,
        g.points.clone(),
        block.cells.clone(),
        boundaries,
    )?
    .with_regions(block.regions.clone(), g.region_names.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_generated_mesh_survives_the_wire() {
        let m = crate::generate::layered_rectangle(
            [0.0, 1.0],
            0.0,
            4,
            &[
                crate::generate::Layer::new("bedrock", 0.5, 2),
                crate::generate::Layer::new("caprock", 0.5, 2),
            ],
            crate::CellKind::Quad4,
        )
        .unwrap();
        let back = from_geometry(&to_geometry(&m)).unwrap();
        assert_eq!(back, m);
    }
}
