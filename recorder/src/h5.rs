//! The writer of `fields.h5` (layout: see the crate documentation).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use proto::{CellKind, Geometry, Location, QoiColumn, Role, RunInfo, RunRecord, ServerRecord};

use crate::hdf::{
    attr, attr_str, attr_strs, check_link_name, dataset, group, h5err, invalid, join,
};
use crate::{location_name, window_name, xdmf_type_id, RecorderError, FORMAT, FORMAT_VERSION};

/// Rows per chunk of `/qoi/table`.
const QOI_CHUNK_ROWS: usize = 128;

/// What the file holds of one role's geometry (for the XDMF and to check record fields).
#[derive(Debug, Clone, PartialEq)]
pub enum GeometryIndex {
    Mesh {
        dim: u32,
        nodes: usize,
        blocks: Vec<BlockIndex>,
        /// Length of `/flow/mixed_topology` (more than one block only).
        mixed_len: Option<usize>,
    },
    Particles {
        dim: u32,
        particles: usize,
    },
}

impl GeometryIndex {
    /// Number of cells of a mesh (particles count as cells of a Polyvertex topology).
    pub fn cells(&self) -> usize {
        match self {
            GeometryIndex::Mesh { blocks, .. } => blocks.iter().map(|b| b.cells).sum(),
            GeometryIndex::Particles { particles, .. } => *particles,
        }
    }

    /// Entities a field at `location` must have; `None` if it cannot live on this geometry.
    pub fn entities(&self, location: Location) -> Option<usize> {
        match (self, location) {
            (GeometryIndex::Mesh { nodes, .. }, Location::Nodes) => Some(*nodes),
            (GeometryIndex::Mesh { .. }, Location::Cells) => Some(self.cells()),
            (GeometryIndex::Mesh { .. }, Location::Particles) => None,
            (GeometryIndex::Particles { particles, .. }, _) => Some(*particles),
        }
    }
}

/// One cell block as written under `/<role>/cells`.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockIndex {
    pub kind: CellKind,
    /// HDF5 path of its connectivity dataset.
    pub dataset: String,
    pub cells: usize,
}

/// One field of a record as written.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldIndex {
    pub role: Role,
    pub name: String,
    pub unit: String,
    pub location: Location,
    /// The original number of components (the dataset is padded to 3 for 2 components).
    pub components: u32,
    pub entities: usize,
    /// HDF5 path of the dataset, e.g. `/records/00000012/flow/pressure`.
    pub dataset: String,
}

impl FieldIndex {
    /// Columns of the dataset on disk (1: a 1-D dataset).
    pub fn stored_components(&self) -> usize {
        stored_components(self.components)
    }
}

/// One record as written.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordIndex {
    pub window: u64,
    pub tick: u64,
    pub time: f64,
    pub fields: Vec<FieldIndex>,
}

/// Columns a field of `components` has on disk: 1 (scalar, 1-D), 3 for 2 or 3 (vectors,
/// zero-padded so ParaView's Warp By Vector works), the count itself above 3.
pub(crate) fn stored_components(components: u32) -> usize {
    match components {
        1 => 1,
        2 | 3 => 3,
        c => c as usize,
    }
}

struct QoiTable {
    dataset: hdf5::Dataset,
    columns: Vec<QoiColumn>,
    windows: BTreeSet<u64>,
    rows: usize,
    last_window: Option<u64>,
}

/// The writer of `DIR/fields.h5`. Every `write_*` call ends with a flush of the whole
/// file: once it returns, a SIGKILL of the writer leaves a file `h5dump` and the readers
/// of [`crate::read`] open, with everything written so far.
pub struct FieldsFile {
    path: PathBuf,
    file: hdf5::File,
    /// Flow, solid.
    geometry: [Option<GeometryIndex>; 2],
    records: Vec<RecordIndex>,
    qoi: Option<QoiTable>,
}

mod ffi {
    use std::os::raw::c_int;
    extern "C" {
        /// `herr_t H5Fflush(hid_t object_id, H5F_scope_t scope)` of libhdf5 (linked by
        /// hdf5-metno-sys); `hid_t` is `int64_t` from HDF5 1.10 on.
        ///
        /// # Safety
        ///
        /// `object_id` must be an open HDF5 identifier (of a file, or an object in it), and
        /// the call must hold the hdf5 crate's library lock (`hdf5::sync::sync`), as every
        /// HDF5 call does. [`super::FieldsFile::flush`] passes the id of the file it holds
        /// open, inside that lock.
        pub fn H5Fflush(object_id: i64, scope: c_int) -> c_int;
    }
    /// `H5F_SCOPE_GLOBAL`.
    pub const H5F_SCOPE_GLOBAL: c_int = 1;
}

impl FieldsFile {
    /// Creates (truncates) `path` and writes the run's description as root attributes.
    pub fn create(path: impl AsRef<Path>, info: &RunInfo) -> Result<Self, RecorderError> {
        let path = path.as_ref().to_path_buf();
        // The default (earliest) library version bounds: superblock version 0, which has
        // no "open for write" flag a killed writer would leave set.
        let file = hdf5::File::create(&path).map_err(h5err(&path, "-", "creating the file"))?;
        let p = path.as_path();
        let root: &hdf5::Location = &file;
        attr_str(p, "/", root, "format", FORMAT)?;
        attr(p, "/", root, "format_version", FORMAT_VERSION)?;
        attr_str(p, "/", root, "run_id", &info.run_id)?;
        attr_str(p, "/", root, "config_file", &info.config_file)?;
        attr_str(p, "/", root, "config_text", &info.config_text)?;
        let servers: Vec<&str> = info.roles.iter().map(|r| r.key()).collect();
        attr_str(p, "/", root, "servers", &servers.join(","))?;
        attr_str(p, "/", root, "flow_build_id", &info.flow_build_id)?;
        attr_str(p, "/", root, "solid_build_id", &info.solid_build_id)?;
        attr_str(
            p,
            "/",
            root,
            "orchestrator_build_id",
            &info.orchestrator_build_id,
        )?;
        attr(p, "/", root, "protocol_version", proto::PROTOCOL_VERSION)?;
        attr(p, "/", root, "tick_seconds", info.tick_seconds)?;
        attr(p, "/", root, "record_every", info.record_every)?;
        attr(p, "/", root, "checkpoint_every", info.checkpoint_every)?;
        attr(p, "/", root, "windows_planned", info.windows_planned)?;
        let me = Self {
            path,
            file,
            geometry: [None, None],
            records: Vec::new(),
            qoi: None,
        };
        me.flush()?;
        Ok(me)
    }

    /// The HDF5 file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `fields.xdmf` beside the HDF5 file (the file name with the extension `xdmf`).
    pub fn default_xdmf_path(&self) -> PathBuf {
        self.path.with_extension("xdmf")
    }

    /// The records written so far, in the order they were written.
    pub fn records(&self) -> &[RecordIndex] {
        &self.records
    }

    /// What was written of `role`'s geometry.
    pub fn geometry(&self, role: Role) -> Option<&GeometryIndex> {
        self.geometry[role.wire() as usize].as_ref()
    }

    /// Flushes every buffer of the file to the operating system (`H5Fflush`, global
    /// scope). Called by every `write_*`.
    pub fn flush(&self) -> Result<(), RecorderError> {
        let id: i64 = self.file.id();
        // SAFETY: `id` is the open file's identifier (held by `self.file`); the call runs
        // under the hdf5 crate's library lock like every other HDF5 call.
        let rc = hdf5::sync::sync(|| unsafe { ffi::H5Fflush(id, ffi::H5F_SCOPE_GLOBAL) });
        if rc < 0 {
            return Err(RecorderError::Hdf5 {
                file: self.path.clone(),
                object: "-".into(),
                action: "flushing the file (H5Fflush)".into(),
                error: hdf5::Error::from(format!("H5Fflush returned {rc}")),
            });
        }
        Ok(())
    }

    /// Flushes and closes the file.
    pub fn close(self) -> Result<(), RecorderError> {
        self.flush()?;
        let path = self.path;
        self.file
            .close()
            .map_err(h5err(&path, "-", "closing the file"))
    }

    /// Writes `role`'s geometry under `/flow` or `/solid` (once per role).
    pub fn write_geometry(&mut self, role: Role, geometry: &Geometry) -> Result<(), RecorderError> {
        let p = self.path.clone();
        let p = p.as_path();
        let key = role.key();
        let gpath = join("/", key);
        if self.geometry[role.wire() as usize].is_some() || self.file.link_exists(key) {
            return Err(invalid(p, &gpath, "the geometry is already written"));
        }
        let index = match geometry {
            Geometry::Mesh(m) => self.write_mesh(key, m)?,
            Geometry::Particles(g) => self.write_particles(key, g)?,
        };
        self.geometry[role.wire() as usize] = Some(index);
        self.flush()
    }

    fn write_mesh(
        &mut self,
        key: &str,
        m: &proto::MeshGeometry,
    ) -> Result<GeometryIndex, RecorderError> {
        let p = self.path.as_path();
        let gpath = join("/", key);
        let dim = m.dim as usize;
        if !(1..=3).contains(&dim) {
            return Err(invalid(
                p,
                &gpath,
                format!("dim is {}, not 1, 2 or 3", m.dim),
            ));
        }
        if !m.points.len().is_multiple_of(dim) {
            return Err(invalid(
                p,
                &gpath,
                format!(
                    "{} point coordinates are not a multiple of dim = {dim}",
                    m.points.len()
                ),
            ));
        }
        let nodes = m.points.len() / dim;
        // Check everything before the first byte is written.
        let mut n_cells = 0usize;
        for (i, b) in m.blocks.iter().enumerate() {
            let npc = b.kind.nodes_per_cell();
            let what = format!("block {i} ({})", b.kind.name());
            if !b.cells.len().is_multiple_of(npc) {
                return Err(invalid(
                    p,
                    &gpath,
                    format!(
                        "{what}: {} node ids are not a multiple of {npc}",
                        b.cells.len()
                    ),
                ));
            }
            if b.regions.len() != b.cells.len() / npc {
                return Err(invalid(
                    p,
                    &gpath,
                    format!(
                        "{what}: {} region ids for {} cells",
                        b.regions.len(),
                        b.cells.len() / npc
                    ),
                ));
            }
            if let Some(bad) = b.cells.iter().find(|&&n| n as usize >= nodes) {
                return Err(invalid(
                    p,
                    &gpath,
                    format!("{what}: node id {bad} out of range ({nodes} nodes)"),
                ));
            }
            n_cells += b.regions.len();
        }
        let facet_nodes: BTreeSet<usize> =
            m.blocks.iter().map(|b| b.kind.nodes_per_facet()).collect();
        let npf = if facet_nodes.len() == 1 {
            facet_nodes.first().copied()
        } else {
            None
        };
        let mut tags = BTreeSet::new();
        for bf in &m.boundaries {
            check_link_name(p, &join(&gpath, "boundaries"), &bf.tag)?;
            if !tags.insert(bf.tag.as_str()) {
                return Err(invalid(
                    p,
                    &join(&gpath, "boundaries"),
                    format!("boundary tag {:?} appears twice", bf.tag),
                ));
            }
            if let Some(bad) = bf.facets.iter().find(|&&n| n as usize >= nodes) {
                return Err(invalid(
                    p,
                    &join(&join(&gpath, "boundaries"), &bf.tag),
                    format!("node id {bad} out of range ({nodes} nodes)"),
                ));
            }
        }

        let (g, gpath) = group(p, &self.file, "/", key)?;
        attr_str(p, &gpath, &g, "geometry", "mesh")?;
        attr(p, &gpath, &g, "dim", m.dim)?;

        let xyz = pad_points(&m.points, dim);
        let (ds, dpath) = dataset(p, &g, &gpath, "points", &[nodes, 3], &xyz)?;
        attr_str(p, &dpath, &ds, "units", "m")?;
        attr(p, &dpath, &ds, "dim", m.dim)?;

        let (cg, cpath) = group(p, &g, &gpath, "cells")?;
        let mut blocks = Vec::with_capacity(m.blocks.len());
        let mut first_cell = 0u64;
        let mut used = BTreeSet::new();
        for (i, b) in m.blocks.iter().enumerate() {
            let npc = b.kind.nodes_per_cell();
            let n = b.cells.len() / npc;
            let mut name = b.kind.name().to_string();
            if !used.insert(name.clone()) {
                name = format!("{}_{i}", b.kind.name());
                used.insert(name.clone());
            }
            let ids: Vec<i64> = b.cells.iter().map(|&c| i64::from(c)).collect();
            let (ds, dpath) = dataset(p, &cg, &cpath, &name, &[n, npc], &ids)?;
            attr_str(p, &dpath, &ds, "kind", b.kind.name())?;
            attr(p, &dpath, &ds, "block_index", i as u32)?;
            attr(p, &dpath, &ds, "first_cell", first_cell)?;
            first_cell += n as u64;
            blocks.push(BlockIndex {
                kind: b.kind,
                dataset: dpath,
                cells: n,
            });
        }

        let regions: Vec<u32> = m
            .blocks
            .iter()
            .flat_map(|b| b.regions.iter().copied())
            .collect();
        let (ds, dpath) = dataset(p, &g, &gpath, "regions", &[n_cells], &regions)?;
        attr_strs(p, &dpath, &ds, "region_names", &m.region_names)?;

        let (bg, bpath) = group(p, &g, &gpath, "boundaries")?;
        for (i, bf) in m.boundaries.iter().enumerate() {
            let ids: Vec<i64> = bf.facets.iter().map(|&c| i64::from(c)).collect();
            let shape = match npf {
                Some(k) if ids.len().is_multiple_of(k) => vec![ids.len() / k, k],
                _ => vec![ids.len()],
            };
            let (ds, dpath) = dataset(p, &bg, &bpath, &bf.tag, &shape, &ids)?;
            attr_str(p, &dpath, &ds, "tag", &bf.tag)?;
            attr(p, &dpath, &ds, "index", i as u32)?;
        }

        let mut mixed_len = None;
        if m.blocks.len() > 1 {
            let mut mixed =
                Vec::with_capacity(n_cells + m.blocks.iter().map(|b| b.cells.len()).sum::<usize>());
            for b in &m.blocks {
                for cell in b.cells.chunks_exact(b.kind.nodes_per_cell()) {
                    mixed.push(xdmf_type_id(b.kind));
                    mixed.extend(cell.iter().map(|&c| i64::from(c)));
                }
            }
            dataset(p, &g, &gpath, "mixed_topology", &[mixed.len()], &mixed)?;
            mixed_len = Some(mixed.len());
        }
        Ok(GeometryIndex::Mesh {
            dim: m.dim,
            nodes,
            blocks,
            mixed_len,
        })
    }

    fn write_particles(
        &mut self,
        key: &str,
        pg: &proto::ParticleGeometry,
    ) -> Result<GeometryIndex, RecorderError> {
        let p = self.path.as_path();
        let gpath = join("/", key);
        let dim = pg.dim as usize;
        if !(1..=3).contains(&dim) {
            return Err(invalid(
                p,
                &gpath,
                format!("dim is {}, not 1, 2 or 3", pg.dim),
            ));
        }
        if !pg.positions.len().is_multiple_of(dim) {
            return Err(invalid(
                p,
                &gpath,
                format!(
                    "{} position coordinates are not a multiple of dim = {dim}",
                    pg.positions.len()
                ),
            ));
        }
        let n = pg.positions.len() / dim;
        if pg.volumes.len() != n || pg.block_ids.len() != n {
            return Err(invalid(
                p,
                &gpath,
                format!(
                    "{n} particles but {} volumes and {} block ids",
                    pg.volumes.len(),
                    pg.block_ids.len()
                ),
            ));
        }
        let (g, gpath) = group(p, &self.file, "/", key)?;
        attr_str(p, &gpath, &g, "geometry", "particles")?;
        attr(p, &gpath, &g, "dim", pg.dim)?;

        let xyz = pad_points(&pg.positions, dim);
        let (ds, dpath) = dataset(p, &g, &gpath, "points", &[n, 3], &xyz)?;
        attr_str(p, &dpath, &ds, "units", "m")?;
        attr(p, &dpath, &ds, "dim", pg.dim)?;

        let (ds, dpath) = dataset(p, &g, &gpath, "volumes", &[n], &pg.volumes)?;
        let units = match dim {
            3 => "m^3",
            2 => "m^2",
            _ => "m",
        };
        attr_str(p, &dpath, &ds, "units", units)?;

        let (ds, dpath) = dataset(p, &g, &gpath, "block_ids", &[n], &pg.block_ids)?;
        attr_strs(p, &dpath, &ds, "block_names", &pg.block_names)?;

        let vertices: Vec<i64> = (0..n as i64).collect();
        dataset(p, &g, &gpath, "vertices", &[n], &vertices)?;
        Ok(GeometryIndex::Particles {
            dim: pg.dim,
            particles: n,
        })
    }

    /// Writes the record of `run.window`: the servers' fields under
    /// `/records/<window>/{flow,solid}`, the QoI rows not yet in `/qoi/table`, and the
    /// checkpoint if there is one; then flushes the file. Everything is checked before
    /// anything is written.
    pub fn write_record(
        &mut self,
        run: &RunRecord,
        flow: Option<&ServerRecord>,
        solid: Option<&ServerRecord>,
    ) -> Result<(), RecorderError> {
        let p = self.path.clone();
        let p = p.as_path();
        let rpath = join("/records", &window_name(run.window));

        // ---- checks ----
        if self.records.iter().any(|r| r.window == run.window) || self.file.link_exists(&rpath) {
            return Err(invalid(p, &rpath, "this window is already recorded"));
        }
        let servers = [(Role::Flow, flow), (Role::Solid, solid)];
        for (role, rec) in servers {
            let Some(rec) = rec else { continue };
            let spath = join(&rpath, role.key());
            if rec.window != run.window {
                return Err(invalid(
                    p,
                    &spath,
                    format!(
                        "the {role} record is of window {}, the run record of window {}",
                        rec.window, run.window
                    ),
                ));
            }
            let mut names = BTreeSet::new();
            for f in &rec.fields {
                check_link_name(p, &spath, &f.name)?;
                let fpath = join(&spath, &f.name);
                if !names.insert(f.name.as_str()) {
                    return Err(invalid(p, &fpath, "the field appears twice in the record"));
                }
                if f.components == 0 || !f.values.len().is_multiple_of(f.components as usize) {
                    return Err(invalid(
                        p,
                        &fpath,
                        format!(
                            "{} values are not a whole number of entities of {} components",
                            f.values.len(),
                            f.components
                        ),
                    ));
                }
                if let Some(g) = &self.geometry[role.wire() as usize] {
                    match g.entities(f.location) {
                        None => {
                            return Err(invalid(
                                p,
                                &fpath,
                                format!(
                                    "a field on {} cannot live on the {role} mesh",
                                    location_name(f.location)
                                ),
                            ))
                        }
                        Some(n) if n != f.entities() => {
                            return Err(invalid(
                                p,
                                &fpath,
                                format!(
                                    "{} entities, the {role} geometry has {n} {}",
                                    f.entities(),
                                    location_name(f.location)
                                ),
                            ))
                        }
                        Some(_) => {}
                    }
                }
            }
        }
        let new_rows = self.check_qoi(run)?;
        let cp_path = run
            .checkpoint
            .as_ref()
            .map(|cp| join("/checkpoints", &window_name(cp.window)));
        if let Some(cp_path) = &cp_path {
            if self.file.link_exists(cp_path) {
                return Err(invalid(p, cp_path, "this checkpoint is already written"));
            }
        }

        // ---- the record ----
        let records = match self.file.link_exists("records") {
            true => {
                self.file
                    .group("records")
                    .map_err(h5err(p, "/records", "opening the group"))?
            }
            false => group(p, &self.file, "/", "records")?.0,
        };
        let (rg, rpath) = group(p, &records, "/records", &window_name(run.window))?;
        attr(p, &rpath, &rg, "window", run.window)?;
        attr(p, &rpath, &rg, "tick", run.tick)?;
        attr(p, &rpath, &rg, "time", run.time)?;
        attr(p, &rpath, &rg, "last", u8::from(run.last))?;
        let mut fields = Vec::new();
        for (role, rec) in servers {
            let Some(rec) = rec else { continue };
            let (sg, spath) = group(p, &rg, &rpath, role.key())?;
            for (i, f) in rec.fields.iter().enumerate() {
                let n = f.entities();
                let cols = stored_components(f.components);
                let c = f.components as usize;
                let (ds, dpath) = if cols == 1 {
                    dataset(p, &sg, &spath, &f.name, &[n], &f.values)?
                } else if cols == c {
                    dataset(p, &sg, &spath, &f.name, &[n, cols], &f.values)?
                } else {
                    let mut padded = vec![0.0; n * cols];
                    for (dst, src) in padded.chunks_exact_mut(cols).zip(f.values.chunks_exact(c)) {
                        dst[..c].copy_from_slice(src);
                    }
                    dataset(p, &sg, &spath, &f.name, &[n, cols], &padded)?
                };
                attr_str(p, &dpath, &ds, "unit", &f.unit)?;
                attr_str(p, &dpath, &ds, "location", location_name(f.location))?;
                attr(p, &dpath, &ds, "components", f.components)?;
                attr(p, &dpath, &ds, "index", i as u32)?;
                fields.push(FieldIndex {
                    role,
                    name: f.name.clone(),
                    unit: f.unit.clone(),
                    location: f.location,
                    components: f.components,
                    entities: n,
                    dataset: dpath,
                });
            }
        }

        self.append_qoi(run, &new_rows)?;
        if let Some(cp) = &run.checkpoint {
            self.write_checkpoint(cp)?;
        }
        self.flush()?;
        self.records.push(RecordIndex {
            window: run.window,
            tick: run.tick,
            time: run.time,
            fields,
        });
        Ok(())
    }

    /// The indices into `run.qoi_rows` of the rows to append.
    fn check_qoi(&self, run: &RunRecord) -> Result<Vec<usize>, RecorderError> {
        let p = self.path.as_path();
        let tpath = "/qoi/table";
        if let Some(t) = &self.qoi {
            if t.columns != run.qoi_columns {
                return Err(invalid(
                    p,
                    tpath,
                    format!(
                        "the QoI columns changed from [{}] to [{}]",
                        column_list(&t.columns),
                        column_list(&run.qoi_columns)
                    ),
                ));
            }
        }
        let empty = BTreeSet::new();
        let have = self.qoi.as_ref().map_or(&empty, |t| &t.windows);
        let mut last = self.qoi.as_ref().and_then(|t| t.last_window);
        let mut take = Vec::new();
        for (i, row) in run.qoi_rows.iter().enumerate() {
            if row.values.len() != run.qoi_columns.len() {
                return Err(invalid(
                    p,
                    tpath,
                    format!(
                        "the QoI row of window {} has {} values for {} columns",
                        row.window,
                        row.values.len(),
                        run.qoi_columns.len()
                    ),
                ));
            }
            if have.contains(&row.window) {
                continue;
            }
            if last.is_some_and(|l| row.window <= l) {
                return Err(invalid(
                    p,
                    tpath,
                    format!(
                        "the QoI row of window {} comes after the row of window {}",
                        row.window,
                        last.unwrap_or_default()
                    ),
                ));
            }
            last = Some(row.window);
            take.push(i);
        }
        Ok(take)
    }

    fn append_qoi(&mut self, run: &RunRecord, take: &[usize]) -> Result<(), RecorderError> {
        if take.is_empty() && self.qoi.is_none() {
            // No row yet (the initial state's record): the first row fixes the columns.
            return Ok(());
        }
        let p = self.path.clone();
        let p = p.as_path();
        let ncols = 2 + run.qoi_columns.len();
        if self.qoi.is_none() {
            let (g, gpath) = group(p, &self.file, "/", "qoi")?;
            let tpath = join(&gpath, "table");
            let ds = g
                .new_dataset::<f64>()
                .chunk((QOI_CHUNK_ROWS, ncols))
                .shape([hdf5::Extent::resizable(0), hdf5::Extent::fixed(ncols)])
                .create("table")
                .map_err(h5err(p, &tpath, "creating the dataset"))?;
            let mut names = vec!["window".to_string(), "time".to_string()];
            let mut units = vec!["-".to_string(), "s".to_string()];
            names.extend(run.qoi_columns.iter().map(|c| c.name.clone()));
            units.extend(run.qoi_columns.iter().map(|c| c.unit.clone()));
            attr_strs(p, &tpath, &ds, "columns", &names)?;
            attr_strs(p, &tpath, &ds, "units", &units)?;
            self.qoi = Some(QoiTable {
                dataset: ds,
                columns: run.qoi_columns.clone(),
                windows: BTreeSet::new(),
                rows: 0,
                last_window: None,
            });
        }
        if take.is_empty() {
            return Ok(());
        }
        let t = self.qoi.as_mut().expect("the QoI table exists");
        let tpath = "/qoi/table";
        let start = t.rows;
        t.dataset
            .resize((start + take.len(), ncols))
            .map_err(h5err(p, tpath, "extending the dataset"))?;
        let mut line = vec![0.0; ncols];
        for (k, &i) in take.iter().enumerate() {
            let row = &run.qoi_rows[i];
            line[0] = row.window as f64;
            line[1] = row.time;
            line[2..].copy_from_slice(&row.values);
            t.dataset
                .write_slice(&line[..], (start + k, ..))
                .map_err(h5err(p, tpath, format!("writing row {}", start + k)))?;
            t.windows.insert(row.window);
            t.last_window = Some(row.window);
            t.rows += 1;
        }
        Ok(())
    }

    fn write_checkpoint(&mut self, cp: &proto::RunCheckpoint) -> Result<(), RecorderError> {
        let p = self.path.as_path();
        let cps = match self.file.link_exists("checkpoints") {
            true => self.file.group("checkpoints").map_err(h5err(
                p,
                "/checkpoints",
                "opening the group",
            ))?,
            false => group(p, &self.file, "/", "checkpoints")?.0,
        };
        let (g, gpath) = group(p, &cps, "/checkpoints", &window_name(cp.window))?;
        attr(p, &gpath, &g, "window", cp.window)?;
        attr(p, &gpath, &g, "end_tick", cp.end_tick)?;
        attr_str(
            p,
            &gpath,
            &g,
            "orchestrator_build_id",
            &cp.orchestrator_build_id,
        )?;
        dataset(
            p,
            &g,
            &gpath,
            "orchestrator",
            &[cp.orchestrator.len()],
            &cp.orchestrator,
        )?;
        let held = [("flow", &cp.flow), ("solid", &cp.solid)];
        for (name, s) in held.into_iter().filter_map(|(n, s)| Some((n, s.as_ref()?))) {
            let (ds, dpath) = dataset(p, &g, &gpath, name, &[s.state.len()], &s.state)?;
            attr_str(p, &dpath, &ds, "server", &s.server)?;
            attr_str(p, &dpath, &ds, "build_id", &s.build_id)?;
            attr(p, &dpath, &ds, "window", s.window)?;
            attr(p, &dpath, &ds, "end_tick", s.end_tick)?;
        }
        Ok(())
    }

    /// Writes the XDMF of everything recorded so far to `xdmf_path`, which must be in the
    /// directory of the HDF5 file (see [`crate::xdmf`]); call it after each
    /// [`write_record`](Self::write_record), whose flush put the datasets it points at on
    /// disk.
    pub fn write_xdmf(&self, xdmf_path: impl AsRef<Path>) -> Result<(), RecorderError> {
        crate::xdmf::write_xdmf(
            xdmf_path.as_ref(),
            &self.path,
            self.geometry(Role::Flow),
            self.geometry(Role::Solid),
            &self.records,
        )
    }
}

fn column_list(c: &[QoiColumn]) -> String {
    c.iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// `dim` coordinates per point → 3, zero-padded.
fn pad_points(points: &[f64], dim: usize) -> Vec<f64> {
    if dim == 3 {
        return points.to_vec();
    }
    let mut xyz = vec![0.0; points.len() / dim * 3];
    for (dst, src) in xyz.chunks_exact_mut(3).zip(points.chunks_exact(dim)) {
        dst[..dim].copy_from_slice(src);
    }
    xyz
}

#[cfg(test)]
#[path = "h5_tests.rs"]
mod tests;
