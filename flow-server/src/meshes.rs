//! Building meshes from [`MeshConfig`] with the `mesh` crate's generators and Gmsh reader.

use crate::config::{LayerConfig, MeshConfig};
use mesh::{generate, Mesh, MeshError};

fn layers(ls: &[LayerConfig]) -> Vec<generate::Layer> {
    ls.iter()
        .map(|l| generate::Layer::new(&l.name, l.thickness, l.cells))
        .collect()
}

/// Builds the mesh of a mesh source.
pub(crate) fn build(cfg: &MeshConfig) -> Result<Mesh, MeshError> {
    match cfg {
        MeshConfig::Rectangle { cell, x, y, nx, ny } => {
            generate::rectangle(*x, *y, *nx, *ny, *cell)
        }
        MeshConfig::LayeredRectangle {
            cell,
            x,
            y0,
            nx,
            layers: ls,
        } => generate::layered_rectangle(*x, *y0, *nx, &layers(ls), *cell),
        MeshConfig::Box {
            cell,
            x,
            y,
            z,
            nx,
            ny,
            nz,
        } => generate::box_mesh(*x, *y, *z, *nx, *ny, *nz, *cell),
        MeshConfig::LayeredBox {
            cell,
            x,
            y,
            z0,
            nx,
            ny,
            layers: ls,
        } => generate::layered_box(*x, *y, *z0, *nx, *ny, &layers(ls), *cell),
        MeshConfig::QuarterAnnulus {
            cell,
            r_inner,
            r_outer,
            n_radial,
            n_angular,
        } => generate::quarter_annulus(*r_inner, *r_outer, *n_radial, *n_angular, *cell),
        MeshConfig::Cylinder {
            radius,
            height,
            n_radial,
            n_axial,
            top_gap,
        } => generate::cylinder(*radius, *height, *n_radial, *n_axial, *top_gap),
        MeshConfig::Gmsh { file } => mesh::gmsh::read(std::path::Path::new(file)),
    }
}

/// Region names of the mesh.
pub(crate) fn region_names(mesh: &Mesh) -> Vec<String> {
    mesh.region_names.clone()
}
