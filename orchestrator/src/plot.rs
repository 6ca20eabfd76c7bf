//! The PNG plots of a run: every QoI against time (from `qoi.csv`) and maps of damage on
//! the particles and pressure on the mesh at the last record of a recorder's `fields.h5`,
//! or, for a run that recorded nothing, at its last window (from the exchanged fields).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use proto::{Geometry, MeshGeometry, ParticleGeometry, Role};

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
    Ok(names(out, &written))
}

/// The file names of `paths` relative to `out` (as `summary.json` lists them).
pub fn names(out: &Path, paths: &[PathBuf]) -> Vec<String> {
    paths
        .iter()
        .map(|p| p.strip_prefix(out).unwrap_or(p).display().to_string())
        .collect()
}

fn maps(file: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    let Some((window, time, fields)) = recorder::read::last_record(file)? else {
        return Ok(Vec::new());
    };
    let field = |role: Role, name: &str| {
        fields
            .iter()
            .find(|(r, f)| *r == role && f.name == name)
            .map(|(_, f)| f.values.as_slice())
    };
    // A run of one server has one geometry.
    let mesh = match recorder::read::read_geometry(file, Role::Flow).ok() {
        Some(Geometry::Mesh(m)) => Some(m),
        Some(_) => anyhow::bail!("{}: the flow geometry is not a mesh", file.display()),
        None => None,
    };
    let particles = match recorder::read::read_geometry(file, Role::Solid).ok() {
        Some(Geometry::Particles(p)) => Some(p),
        Some(_) => anyhow::bail!("{}: the solid geometry is not particles", file.display()),
        None => None,
    };
    field_maps(
        out,
        &MapFields {
            window,
            time,
            mesh: mesh.as_ref(),
            pressure: field(Role::Flow, "pressure"),
            particles: particles.as_ref(),
            damage: field(Role::Solid, "damage"),
            displacement: field(Role::Solid, "displacement"),
        },
    )
}

/// The fields the maps show, at the end of `window`.
pub struct MapFields<'a> {
    pub window: u64,
    /// s.
    pub time: f64,
    /// The flow's mesh (absent in a solid-only run).
    pub mesh: Option<&'a MeshGeometry>,
    /// Pa, per node.
    pub pressure: Option<&'a [f64]>,
    /// The solid's particles (absent in a flow-only run).
    pub particles: Option<&'a ParticleGeometry>,
    /// Per particle.
    pub damage: Option<&'a [f64]>,
    /// m, `dim` per particle.
    pub displacement: Option<&'a [f64]>,
}

/// `map_damage.png` (damage on the deformed particles) and `map_pressure.png` (pressure
/// on the mesh), for the fields that are there.
pub fn field_maps(out: &Path, f: &MapFields) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let when = format!("window {} (t = {:.3e} s)", f.window, f.time);
    if let (Some(particles), Some(damage)) = (f.particles, f.damage) {
        let path = out.join("map_damage.png");
        plots::particle_map(
            particles,
            damage,
            f.displacement,
            &format!("damage, {when}"),
            "-",
            &path,
        )?;
        written.push(path);
    }
    if let (Some(mesh), Some(pressure)) = (f.mesh, f.pressure) {
        let path = out.join("map_pressure.png");
        plots::mesh_map(mesh, pressure, &format!("pressure, {when}"), "Pa", &path)?;
        written.push(path);
    }
    Ok(written)
}
