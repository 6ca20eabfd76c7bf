//! Readers of `fields.h5` for restarts and plots. Each opens the file read-only, checks
//! that it is a `continua-fields` file of [`FORMAT_VERSION`], reads and closes it.
//!
//! HDF5 1.10 locks a file while it is open: a file another process still writes is
//! refused (read it after the recorder detached, or after the run).

use std::path::Path;

use proto::{
    BoundaryFacets, CellBlock, Checkpoint, Geometry, MeshGeometry, ParticleGeometry, QoiColumn,
    QoiRow, RecordField, Role, RunCheckpoint, RunInfo,
};

use crate::hdf::{
    h5err, join, malformed, not_found, open_dataset, open_group, read_attr, read_attr_str,
    read_attr_strs, read_data, window_members,
};
use crate::{
    cell_kind_from_name, location_from_name, window_name, RecorderError, FORMAT, FORMAT_VERSION,
};

/// Opens `path` read-only and checks its `format` and `format_version`.
fn open(path: &Path) -> Result<hdf5::File, RecorderError> {
    if !path.exists() {
        return Err(not_found(path, "-", "the file does not exist"));
    }
    let file = hdf5::File::open(path).map_err(h5err(path, "-", "opening the file"))?;
    let format = read_attr_str(path, "/", &file, "format").map_err(|_| {
        malformed(
            path,
            "/",
            format!("not a {FORMAT} file (no format attribute)"),
        )
    })?;
    if format != FORMAT {
        return Err(malformed(
            path,
            "/",
            format!("format is {format:?}, not {FORMAT:?}"),
        ));
    }
    let version: u32 = read_attr(path, "/", &file, "format_version")?;
    if version != FORMAT_VERSION {
        return Err(malformed(
            path,
            "/",
            format!("format_version is {version}, this build reads {FORMAT_VERSION}"),
        ));
    }
    Ok(file)
}

fn to_u32(path: &Path, object: &str, v: Vec<i64>) -> Result<Vec<u32>, RecorderError> {
    v.into_iter()
        .map(|x| {
            u32::try_from(x)
                .map_err(|_| malformed(path, object, format!("node id {x} out of range")))
        })
        .collect()
}

/// The run description of the root attributes.
pub fn read_run_info(path: &Path) -> Result<RunInfo, RecorderError> {
    let f = open(path)?;
    let s = |name| read_attr_str(path, "/", &f, name);
    Ok(RunInfo {
        run_id: s("run_id")?,
        config_file: s("config_file")?,
        config_text: s("config_text")?,
        roles: {
            let servers = s("servers")?;
            let roles: Vec<Role> = Role::ALL
                .into_iter()
                .filter(|r| servers.split(',').any(|k| k == r.key()))
                .collect();
            if roles.is_empty() {
                return Err(malformed(
                    path,
                    "/",
                    format!("attribute `servers` is {servers:?}, not a list of flow, solid"),
                ));
            }
            roles
        },
        flow_build_id: s("flow_build_id")?,
        solid_build_id: s("solid_build_id")?,
        orchestrator_build_id: s("orchestrator_build_id")?,
        tick_seconds: read_attr(path, "/", &f, "tick_seconds")?,
        record_every: read_attr(path, "/", &f, "record_every")?,
        checkpoint_every: read_attr(path, "/", &f, "checkpoint_every")?,
        windows_planned: read_attr(path, "/", &f, "windows_planned")?,
    })
}

/// The checkpoint of the highest window under `/checkpoints`.
pub fn last_checkpoint(path: &Path) -> Result<RunCheckpoint, RecorderError> {
    let f = open(path)?;
    let none = || {
        not_found(
            path,
            "/checkpoints",
            "the file holds no checkpoint (was checkpoint_every 0, or did the run stop before the first one?)",
        )
    };
    if !f.link_exists("checkpoints") {
        return Err(none());
    }
    let (cps, cpath) = open_group(path, &f, "/", "checkpoints")?;
    let windows = window_members(path, &cpath, &cps)?;
    let Some(&w) = windows.last() else {
        return Err(none());
    };
    let (g, gpath) = open_group(path, &cps, &cpath, &window_name(w))?;
    let bytes = |name: &str| -> Result<(hdf5::Dataset, String, Vec<u8>), RecorderError> {
        let (ds, dpath) = open_dataset(path, &g, &gpath, name)?;
        let (v, _) = read_data::<u8>(path, &dpath, &ds)?;
        Ok((ds, dpath, v))
    };
    let server = |name: &str| -> Result<Checkpoint, RecorderError> {
        let (ds, dpath, state) = bytes(name)?;
        Ok(Checkpoint {
            server: read_attr_str(path, &dpath, &ds, "server")?,
            build_id: read_attr_str(path, &dpath, &ds, "build_id")?,
            window: read_attr(path, &dpath, &ds, "window")?,
            end_tick: read_attr(path, &dpath, &ds, "end_tick")?,
            state,
        })
    };
    Ok(RunCheckpoint {
        window: read_attr(path, &gpath, &g, "window")?,
        end_tick: read_attr(path, &gpath, &g, "end_tick")?,
        orchestrator_build_id: read_attr_str(path, &gpath, &g, "orchestrator_build_id")?,
        orchestrator: bytes("orchestrator")?.2,
        // A run of one server holds one server state.
        flow: g.link_exists("flow").then(|| server("flow")).transpose()?,
        solid: g
            .link_exists("solid")
            .then(|| server("solid"))
            .transpose()?,
    })
}

/// Reads `/<role>/points` back to `dim` coordinates per point.
fn read_points(
    path: &Path,
    g: &hdf5::Group,
    gpath: &str,
    dim: usize,
) -> Result<Vec<f64>, RecorderError> {
    let (ds, dpath) = open_dataset(path, g, gpath, "points")?;
    let (xyz, shape) = read_data::<f64>(path, &dpath, &ds)?;
    if shape.len() != 2 || shape[1] != 3 {
        return Err(malformed(
            path,
            &dpath,
            format!("shape {shape:?}, not [n, 3]"),
        ));
    }
    Ok(xyz
        .chunks_exact(3)
        .flat_map(|c| c[..dim].iter().copied())
        .collect())
}

/// The geometry `write_geometry` wrote for `role`, exactly.
pub fn read_geometry(path: &Path, role: Role) -> Result<Geometry, RecorderError> {
    let f = open(path)?;
    let key = role.key();
    if !f.link_exists(key) {
        return Err(not_found(
            path,
            &join("/", key),
            format!("the file holds no {role} geometry"),
        ));
    }
    let (g, gpath) = open_group(path, &f, "/", key)?;
    let kind = read_attr_str(path, &gpath, &g, "geometry")?;
    let dim: u32 = read_attr(path, &gpath, &g, "dim")?;
    if !(1..=3).contains(&dim) {
        return Err(malformed(path, &gpath, format!("dim is {dim}")));
    }
    match kind.as_str() {
        "mesh" => read_mesh(path, &g, &gpath, dim).map(Geometry::Mesh),
        "particles" => read_particles(path, &g, &gpath, dim).map(Geometry::Particles),
        other => Err(malformed(
            path,
            &gpath,
            format!("geometry is {other:?}, not \"mesh\" or \"particles\""),
        )),
    }
}

fn read_mesh(
    path: &Path,
    g: &hdf5::Group,
    gpath: &str,
    dim: u32,
) -> Result<MeshGeometry, RecorderError> {
    let points = read_points(path, g, gpath, dim as usize)?;

    let (cg, cpath) = open_group(path, g, gpath, "cells")?;
    let mut blocks = Vec::new();
    for name in cg
        .member_names()
        .map_err(h5err(path, &cpath, "listing the members"))?
    {
        let (ds, dpath) = open_dataset(path, &cg, &cpath, &name)?;
        let kname = read_attr_str(path, &dpath, &ds, "kind")?;
        let kind = cell_kind_from_name(&kname)
            .ok_or_else(|| malformed(path, &dpath, format!("unknown cell kind {kname:?}")))?;
        let index: u32 = read_attr(path, &dpath, &ds, "block_index")?;
        let first: u64 = read_attr(path, &dpath, &ds, "first_cell")?;
        let (ids, shape) = read_data::<i64>(path, &dpath, &ds)?;
        if shape.len() != 2 || shape[1] != kind.nodes_per_cell() {
            return Err(malformed(
                path,
                &dpath,
                format!("shape {shape:?}, not [n, {}]", kind.nodes_per_cell()),
            ));
        }
        blocks.push((index, first, kind, to_u32(path, &dpath, ids)?, dpath));
    }
    blocks.sort_by_key(|b| b.0);
    for (i, b) in blocks.iter().enumerate() {
        if b.0 as usize != i {
            return Err(malformed(
                path,
                &cpath,
                format!("block indices are not 0..{}", blocks.len()),
            ));
        }
    }

    let (ds, rpath) = open_dataset(path, g, gpath, "regions")?;
    let (regions, _) = read_data::<u32>(path, &rpath, &ds)?;
    let region_names = read_attr_strs(path, &rpath, &ds, "region_names")?;
    let mut out_blocks = Vec::with_capacity(blocks.len());
    let mut at = 0usize;
    for (_, first, kind, cells, dpath) in blocks {
        let n = cells.len() / kind.nodes_per_cell();
        if first != at as u64 || at + n > regions.len() {
            return Err(malformed(
                path,
                &dpath,
                format!(
                    "first_cell is {first}, the blocks before hold {at} cells, {rpath} has {}",
                    regions.len()
                ),
            ));
        }
        out_blocks.push(CellBlock {
            kind,
            cells,
            regions: regions[at..at + n].to_vec(),
        });
        at += n;
    }
    if at != regions.len() {
        return Err(malformed(
            path,
            &rpath,
            format!("{} region ids for {at} cells", regions.len()),
        ));
    }

    let (bg, bpath) = open_group(path, g, gpath, "boundaries")?;
    let mut boundaries = Vec::new();
    for name in bg
        .member_names()
        .map_err(h5err(path, &bpath, "listing the members"))?
    {
        let (ds, dpath) = open_dataset(path, &bg, &bpath, &name)?;
        let tag = read_attr_str(path, &dpath, &ds, "tag")?;
        let index: u32 = read_attr(path, &dpath, &ds, "index")?;
        let (ids, _) = read_data::<i64>(path, &dpath, &ds)?;
        boundaries.push((
            index,
            BoundaryFacets {
                tag,
                facets: to_u32(path, &dpath, ids)?,
            },
        ));
    }
    boundaries.sort_by_key(|b| b.0);

    Ok(MeshGeometry {
        dim,
        points,
        blocks: out_blocks,
        region_names,
        boundaries: boundaries.into_iter().map(|b| b.1).collect(),
    })
}

fn read_particles(
    path: &Path,
    g: &hdf5::Group,
    gpath: &str,
    dim: u32,
) -> Result<ParticleGeometry, RecorderError> {
    let positions = read_points(path, g, gpath, dim as usize)?;
    let (ds, dpath) = open_dataset(path, g, gpath, "volumes")?;
    let (volumes, _) = read_data::<f64>(path, &dpath, &ds)?;
    let (ds, dpath) = open_dataset(path, g, gpath, "block_ids")?;
    let (block_ids, _) = read_data::<u32>(path, &dpath, &ds)?;
    let block_names = read_attr_strs(path, &dpath, &ds, "block_names")?;
    Ok(ParticleGeometry {
        dim,
        positions,
        volumes,
        block_ids,
        block_names,
    })
}

/// The windows recorded under `/records`, ascending.
pub fn record_windows(path: &Path) -> Result<Vec<u64>, RecorderError> {
    let f = open(path)?;
    if !f.link_exists("records") {
        return Ok(Vec::new());
    }
    let (g, gpath) = open_group(path, &f, "/", "records")?;
    window_members(path, &gpath, &g)
}

/// The record of the highest window: its window, time and fields (each with its original
/// component count, the zero padding removed), flow fields first. `None` if no record
/// was written.
#[allow(clippy::type_complexity)]
pub fn last_record(
    path: &Path,
) -> Result<Option<(u64, f64, Vec<(Role, RecordField)>)>, RecorderError> {
    let Some(&w) = record_windows(path)?.last() else {
        return Ok(None);
    };
    record_at(path, w).map(Some)
}

/// The fields of the record of `window` (as [`last_record`] gives them).
pub fn record(path: &Path, window: u64) -> Result<Vec<(Role, RecordField)>, RecorderError> {
    record_at(path, window).map(|(_, _, fields)| fields)
}

#[allow(clippy::type_complexity)]
fn record_at(path: &Path, w: u64) -> Result<(u64, f64, Vec<(Role, RecordField)>), RecorderError> {
    let f = open(path)?;
    let (records, rspath) = open_group(path, &f, "/", "records")?;
    let (rg, rpath) = open_group(path, &records, &rspath, &window_name(w))?;
    let window: u64 = read_attr(path, &rpath, &rg, "window")?;
    let time: f64 = read_attr(path, &rpath, &rg, "time")?;
    let mut out = Vec::new();
    for role in Role::ALL {
        if !rg.link_exists(role.key()) {
            continue;
        }
        let (sg, spath) = open_group(path, &rg, &rpath, role.key())?;
        let mut fields = Vec::new();
        for name in sg
            .member_names()
            .map_err(h5err(path, &spath, "listing the members"))?
        {
            let (ds, dpath) = open_dataset(path, &sg, &spath, &name)?;
            let unit = read_attr_str(path, &dpath, &ds, "unit")?;
            let lname = read_attr_str(path, &dpath, &ds, "location")?;
            let location = location_from_name(&lname)
                .ok_or_else(|| malformed(path, &dpath, format!("unknown location {lname:?}")))?;
            let components: u32 = read_attr(path, &dpath, &ds, "components")?;
            let index: u32 = read_attr(path, &dpath, &ds, "index")?;
            let stored = crate::h5::stored_components(components);
            let (values, shape) = read_data::<f64>(path, &dpath, &ds)?;
            let ok = match stored {
                1 => shape.len() == 1,
                s => shape.len() == 2 && shape[1] == s,
            };
            if components == 0 || !ok {
                return Err(malformed(
                    path,
                    &dpath,
                    format!("shape {shape:?} does not fit components = {components}"),
                ));
            }
            let c = components as usize;
            let values = if stored == c {
                values
            } else {
                values
                    .chunks_exact(stored)
                    .flat_map(|row| row[..c].iter().copied())
                    .collect()
            };
            fields.push((
                index,
                RecordField {
                    name,
                    unit,
                    location,
                    components,
                    values,
                },
            ));
        }
        fields.sort_by_key(|f| f.0);
        out.extend(fields.into_iter().map(|f| (role, f.1)));
    }
    Ok((window, time, out))
}

/// The QoI columns (without `window` and `time`) and rows of `/qoi/table`; both empty if
/// no record was written.
pub fn qoi_table(path: &Path) -> Result<(Vec<QoiColumn>, Vec<QoiRow>), RecorderError> {
    let f = open(path)?;
    if !f.link_exists("qoi") {
        return Ok((Vec::new(), Vec::new()));
    }
    let (g, gpath) = open_group(path, &f, "/", "qoi")?;
    let (ds, tpath) = open_dataset(path, &g, &gpath, "table")?;
    let names = read_attr_strs(path, &tpath, &ds, "columns")?;
    let units = read_attr_strs(path, &tpath, &ds, "units")?;
    let (data, shape) = read_data::<f64>(path, &tpath, &ds)?;
    let ncols = names.len();
    if ncols < 2 || units.len() != ncols || shape.len() != 2 || shape[1] != ncols {
        return Err(malformed(
            path,
            &tpath,
            format!(
                "shape {shape:?} with {ncols} column names and {} units",
                units.len()
            ),
        ));
    }
    let columns = names
        .into_iter()
        .zip(units)
        .skip(2)
        .map(|(name, unit)| QoiColumn { name, unit })
        .collect();
    let rows = data
        .chunks_exact(ncols)
        .map(|r| QoiRow {
            window: r[0] as u64,
            time: r[1],
            values: r[2..].to_vec(),
        })
        .collect();
    Ok((columns, rows))
}

#[cfg(test)]
mod tests {
    use proto::Role;

    use super::*;
    use crate::testdata;
    use crate::{FieldsFile, FIELDS_H5};

    #[test]
    fn no_checkpoint_error_names_the_file() {
        let _files = testdata::files_guard();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(FIELDS_H5);
        let mut f = FieldsFile::create(&path, &testdata::info()).unwrap();
        f.write_record(
            &testdata::run_record(2, &[1, 2], false),
            Some(&testdata::flow_record(2)),
            None,
        )
        .unwrap();
        f.close().unwrap();
        let e = last_checkpoint(&path).unwrap_err();
        assert!(matches!(e, RecorderError::NotFound { .. }), "{e:?}");
        assert_eq!(e.file(), path);
        let msg = e.to_string();
        assert!(msg.contains(&path.display().to_string()), "{msg}");
        assert!(
            msg.contains("/checkpoints") && msg.contains("no checkpoint"),
            "{msg}"
        );
    }

    #[test]
    fn a_fresh_file_reads_as_empty() {
        let _files = testdata::files_guard();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(FIELDS_H5);
        FieldsFile::create(&path, &testdata::info())
            .unwrap()
            .close()
            .unwrap();
        assert_eq!(last_record(&path).unwrap(), None);
        assert_eq!(record_windows(&path).unwrap(), Vec::<u64>::new());
        assert_eq!(qoi_table(&path).unwrap(), (vec![], vec![]));
        let e = read_geometry(&path, Role::Solid).unwrap_err().to_string();
        assert!(e.contains("/solid") && e.contains("fields.h5"), "{e}");
        assert!(last_checkpoint(&path).is_err());
    }

    #[test]
    fn other_files_are_refused_by_name() {
        let _files = testdata::files_guard();
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nothing.h5");
        let e = record_windows(&missing).unwrap_err().to_string();
        assert!(
            e.contains("nothing.h5") && e.contains("does not exist"),
            "{e}"
        );

        let foreign = dir.path().join("foreign.h5");
        hdf5::File::create(&foreign).unwrap().close().unwrap();
        let e = last_checkpoint(&foreign).unwrap_err().to_string();
        assert!(
            e.contains("foreign.h5") && e.contains("continua-fields"),
            "{e}"
        );

        let text = dir.path().join("text.h5");
        std::fs::write(&text, "not hdf5").unwrap();
        let e = qoi_table(&text).unwrap_err().to_string();
        assert!(e.contains("text.h5"), "{e}");
    }
}
