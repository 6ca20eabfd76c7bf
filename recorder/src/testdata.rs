//! Test fixtures: a small 2-D run (a quad mesh, five particles, records, QoIs and
//! checkpoints) and helpers shared by the unit tests of the modules.

use std::path::Path;

use proto::{
    BoundaryFacets, CellBlock, CellKind, Checkpoint, Geometry, Location, MeshGeometry,
    ParticleGeometry, QoiColumn, QoiRow, RecordField, RunCheckpoint, RunInfo, RunRecord,
    ServerRecord,
};

pub(crate) fn info() -> RunInfo {
    RunInfo {
        run_id: "test-run.1".into(),
        config_file: "/tmp/run.toml".into(),
        config_text: "[run]\nwindows = 6 # \"quoted\" & <tagged>\n".into(),
        roles: proto::Role::ALL.to_vec(),
        flow_build_id: "flow-server 0.1.0 (abc)".into(),
        solid_build_id: "solid-server 0.1.0 (abc)".into(),
        orchestrator_build_id: "orchestrator 0.1.0 (abc)".into(),
        tick_seconds: 1e-3,
        record_every: 2,
        checkpoint_every: 2,
        windows_planned: 6,
    }
}

/// 3 × 2 nodes, two quads (regions 0 and 1), two tagged boundaries.
pub(crate) fn quad_mesh() -> MeshGeometry {
    MeshGeometry {
        dim: 2,
        points: vec![0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0, 0.5, 0.5, 0.5, 1.0, 0.5],
        blocks: vec![CellBlock {
            kind: CellKind::Quad4,
            cells: vec![0, 1, 4, 3, 1, 2, 5, 4],
            regions: vec![0, 1],
        }],
        region_names: vec!["rock".into(), "fault zone".into()],
        boundaries: vec![
            BoundaryFacets {
                tag: "left".into(),
                facets: vec![3, 0],
            },
            BoundaryFacets {
                tag: "bottom".into(),
                facets: vec![0, 1, 1, 2],
            },
        ],
    }
}

/// The quad mesh with a triangle block added on top: 2 quads then 2 triangles.
pub(crate) fn mixed_mesh() -> MeshGeometry {
    let mut m = quad_mesh();
    m.points.extend([0.25, 1.0, 0.75, 1.0]);
    m.blocks.push(CellBlock {
        kind: CellKind::Tri3,
        cells: vec![3, 4, 6, 4, 5, 7],
        regions: vec![1, 0],
    });
    m.boundaries.push(BoundaryFacets {
        tag: "top".into(),
        facets: vec![6, 3, 5, 7],
    });
    m
}

pub(crate) fn particles() -> ParticleGeometry {
    ParticleGeometry {
        dim: 2,
        positions: vec![0.1, 0.1, 0.3, 0.1, 0.5, 0.1, 0.1, 0.3, 0.3, 0.3],
        volumes: vec![0.04, 0.04, 0.04, 0.04, 1.0 / 3.0],
        block_ids: vec![0, 0, 1, 1, 0],
        block_names: vec!["granite".into(), "notch".into()],
    }
}

pub(crate) fn geometries() -> (Geometry, Geometry) {
    (
        Geometry::Mesh(quad_mesh()),
        Geometry::Particles(particles()),
    )
}

/// Values whose bits are worth checking: negative zero, subnormals, irrational thirds.
fn values(window: u64, n: usize, salt: f64) -> Vec<f64> {
    (0..n)
        .map(|i| match i % 4 {
            0 => -0.0,
            1 => f64::MIN_POSITIVE / 3.0,
            _ => (window as f64 + salt) / 3.0 + i as f64 * 1e-17,
        })
        .collect()
}

pub(crate) fn flow_record(window: u64) -> ServerRecord {
    ServerRecord {
        window,
        tick: window * 100,
        time: window as f64 * 0.1,
        fields: vec![
            RecordField::scalar("pressure", "Pa", Location::Nodes, values(window, 6, 1.0)),
            RecordField::scalar(
                "damage_on_cells",
                "-",
                Location::Cells,
                values(window, 2, 2.0),
            ),
            RecordField::vector(
                "darcy_velocity",
                "m/s",
                Location::Cells,
                2,
                values(window, 4, 3.0),
            ),
        ],
    }
}

pub(crate) fn solid_record(window: u64) -> ServerRecord {
    ServerRecord {
        window,
        tick: window * 100,
        time: window as f64 * 0.1,
        fields: vec![
            RecordField::vector(
                "displacement",
                "m",
                Location::Particles,
                2,
                values(window, 10, 4.0),
            ),
            RecordField::scalar("damage", "-", Location::Particles, values(window, 5, 5.0)),
        ],
    }
}

pub(crate) fn qoi_columns() -> Vec<QoiColumn> {
    vec![
        QoiColumn {
            name: "flow.borehole_pressure".into(),
            unit: "Pa".into(),
        },
        QoiColumn {
            name: "solid.crack_length".into(),
            unit: "m".into(),
        },
    ]
}

pub(crate) fn qoi_row(window: u64) -> QoiRow {
    QoiRow {
        window,
        time: window as f64 * 0.1,
        values: vec![1e6 + window as f64 / 7.0, window as f64 * 1e-3],
    }
}

pub(crate) fn checkpoint(window: u64) -> RunCheckpoint {
    RunCheckpoint {
        window,
        end_tick: window * 100,
        orchestrator_build_id: "orchestrator 0.1.0 (abc)".into(),
        orchestrator: vec![1, 2, 3, window as u8],
        flow: Some(Checkpoint {
            server: "flow-server".into(),
            build_id: "flow-server 0.1.0 (abc)".into(),
            window,
            end_tick: window * 100,
            state: (0..=255u8).cycle().take(1000 + window as usize).collect(),
        }),
        solid: Some(Checkpoint {
            server: "solid-server".into(),
            build_id: "solid-server 0.1.0 (abc)".into(),
            window,
            end_tick: window * 100,
            state: Vec::new(),
        }),
    }
}

/// The run record of `window` with the QoI rows `rows`.
pub(crate) fn run_record(window: u64, rows: &[u64], checkpoint: bool) -> RunRecord {
    RunRecord {
        window,
        tick: window * 100,
        time: window as f64 * 0.1,
        info: info(),
        qoi_columns: qoi_columns(),
        qoi_rows: rows.iter().map(|&w| qoi_row(w)).collect(),
        flow_record: true,
        solid_record: true,
        checkpoint: checkpoint.then(|| self::checkpoint(window)),
        last: window == 6,
    }
}

/// Writes the whole test run into `dir/fields.h5` (+ `fields.xdmf`): records of windows
/// 2, 4 and 6. The second record repeats the QoI rows of windows 1 and 2 (a recorder that
/// attached late); the second and third carry checkpoints.
pub(crate) fn write_run(dir: &Path) -> crate::FieldsFile {
    let (mesh, parts) = geometries();
    let mut f = crate::FieldsFile::create(dir.join(crate::FIELDS_H5), &info()).unwrap();
    f.write_geometry(proto::Role::Flow, &mesh).unwrap();
    f.write_geometry(proto::Role::Solid, &parts).unwrap();
    let xdmf = dir.join(crate::FIELDS_XDMF);
    for (w, rows, cp) in [
        (2, &[1, 2][..], false),
        (4, &[1, 2, 3, 4][..], true),
        (6, &[5, 6][..], true),
    ] {
        f.write_record(
            &run_record(w, rows, cp),
            Some(&flow_record(w)),
            Some(&solid_record(w)),
        )
        .unwrap();
        f.write_xdmf(&xdmf).unwrap();
    }
    f
}

pub(crate) fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Runs `h5dump ARGS path`; `None` (with a note) if h5dump is not on PATH.
pub(crate) fn h5dump(args: &[&str], path: &Path) -> Option<std::process::Output> {
    match std::process::Command::new("h5dump")
        .args(args)
        .arg(path)
        .output()
    {
        Ok(o) => Some(o),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            println!("note: h5dump is not on PATH, the h5dump check is skipped");
            None
        }
        Err(e) => panic!("running h5dump: {e}"),
    }
}

/// A child process (h5dump, the SIGKILL test's writer) inherits every open file
/// descriptor of the test process (HDF5 opens without `O_CLOEXEC`), and with them the
/// HDF5 file locks of the tests running at the same time, which then cannot reopen their
/// files. Tests that open files or spawn processes hold this lock for their whole run.
static FILES: std::sync::Mutex<()> = std::sync::Mutex::new(());

pub(crate) fn files_guard() -> std::sync::MutexGuard<'static, ()> {
    FILES.lock().unwrap_or_else(|e| e.into_inner())
}
