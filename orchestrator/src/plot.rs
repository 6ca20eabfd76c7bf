//! The PNG plots of a run: every QoI against time (from `qoi.csv`) and, when a recorder
//! wrote `fields.h5`, maps at its last record of damage on the particles and pressure on
//! the mesh.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use proto::{Geometry, Role};

/// `DIR/fields.h5` for a directory, the path itself for a file.
pub fn fields_file(dir_or_file: &Path) -> PathBuf {
    if dir_or_file.is_dir() {
        dir_or_file.join("fields.h5")
    } else {
        dir_or_file.to_path_buf()
    }
}

/// Writes the plots into `out` and returns their file names. `recorded`: the directory
/// a recorder wrote `fields.h5` into (maps are made from its last record).
pub fn plot_run(out: &Path, recorded: Option<&Path>) -> Result<Vec<String>> {
    let csv = out.join("qoi.csv");
    let mut written =
        plots::qoi_plots(&csv, out).with_context(|| format!("cannot plot {}", csv.display()))?;
    if let Some(dir) = recorded {
        let file = fields_file(dir);
        if file.is_file() {
            written.extend(maps(&file, out)?);
        }
    }
    Ok(written
        .iter()
        .map(|p| p.strip_prefix(out).unwrap_or(p).display().to_string())
        .collect())
}

fn maps(file: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    let Some((window, time, fields)) = recorder::read::last_record(file)? else {
        return Ok(Vec::new());
    };
    let field = |role: Role, name: &str| {
        fields
            .iter()
            .find(|(r, f)| *r == role && f.name == name)
            .map(|(_, f)| f)
    };
    let mut written = Vec::new();
    if let (Geometry::Particles(pg), Some(damage)) = (
        recorder::read::read_geometry(file, Role::Solid)?,
        field(Role::Solid, "damage"),
    ) {
        let path = out.join("map_damage.png");
        let displacement = field(Role::Solid, "displacement").map(|d| d.values.as_slice());
        plots::particle_map(
            &pg,
            &damage.values,
            displacement,
            &format!("damage, window {window} (t = {time:.3e} s)"),
            &damage.unit,
            &path,
        )?;
        written.push(path);
    }
    if let (Geometry::Mesh(mg), Some(pressure)) = (
        recorder::read::read_geometry(file, Role::Flow)?,
        field(Role::Flow, "pressure"),
    ) {
        let path = out.join("map_pressure.png");
        plots::mesh_map(
            &mg,
            &pressure.values,
            &format!("pressure, window {window} (t = {time:.3e} s)"),
            &pressure.unit,
            &path,
        )?;
        written.push(path);
    }
    Ok(written)
}
