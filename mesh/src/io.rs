//! The one place the mesh crate reads files: a Gmsh MSH 4.1 file, or a mesh spec whose
//! `gmsh` file is resolved against the directory of the config that names it. The
//! physics libraries never call this; their binaries (and the tests) do, and hand the
//! built [`Mesh`] to the model constructors.

use std::path::Path;

use crate::{gmsh, Mesh, MeshError, MeshSpec};

/// Reads and converts a Gmsh MSH 4.1 file (ASCII or binary). Errors are wrapped in
/// [`MeshError::File`] naming the path.
pub fn read_gmsh(path: &Path) -> Result<Mesh, MeshError> {
    let wrap = |e| MeshError::File {
        path: path.display().to_string(),
        source: Box::new(e),
    };
    let bytes = std::fs::read(path).map_err(|e| {
        wrap(MeshError::Io {
            message: e.to_string(),
        })
    })?;
    gmsh::parse(&bytes).map_err(wrap)
}

/// Builds the mesh of `spec`: reads a `gmsh` file (a relative path is taken relative to
/// `base_dir`, the directory of the config file), generates any other spec.
pub fn load(spec: &MeshSpec, base_dir: &Path) -> Result<Mesh, MeshError> {
    match spec {
        MeshSpec::Gmsh { file } => read_gmsh(&base_dir.join(file)),
        generator => generator.generate(),
    }
}
