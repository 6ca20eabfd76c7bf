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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_relative_gmsh_file_is_read_from_the_config_directory() {
        let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
        let relative = MeshSpec::Gmsh {
            file: "plate_quad.msh".into(),
        };
        let m = load(&relative, &data).unwrap();
        assert!(m.num_cells() > 0);
        // an absolute file ignores the directory
        let absolute = MeshSpec::Gmsh {
            file: data.join("plate_quad.msh").display().to_string(),
        };
        assert_eq!(load(&absolute, Path::new("/elsewhere")).unwrap(), m);
        // a missing file names its resolved path
        let missing = MeshSpec::Gmsh {
            file: "no_such.msh".into(),
        };
        let e = load(&missing, &data).unwrap_err().to_string();
        assert!(
            e.contains(&data.join("no_such.msh").display().to_string()),
            "{e}"
        );
    }
}
