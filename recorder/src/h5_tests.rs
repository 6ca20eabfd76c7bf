//! Tests of `h5`.

use std::io::BufRead;

use proto::{Geometry, Role};

use super::FieldsFile;
use crate::testdata::{self, bits};
use crate::{read, FIELDS_H5};

#[test]
fn round_trip_is_bit_identical() {
    let _files = testdata::files_guard();
    let dir = tempfile::tempdir().unwrap();
    let f = testdata::write_run(dir.path());
    assert_eq!(f.records().len(), 3);
    f.close().unwrap();
    let path = dir.path().join(FIELDS_H5);

    assert_eq!(read::read_run_info(&path).unwrap(), testdata::info());

    let (mesh, parts) = testdata::geometries();
    let back = read::read_geometry(&path, Role::Flow).unwrap();
    assert_eq!(back, mesh);
    let (Geometry::Mesh(a), Geometry::Mesh(b)) = (&back, &mesh) else {
        panic!("not a mesh")
    };
    assert_eq!(bits(&a.points), bits(&b.points));
    let back = read::read_geometry(&path, Role::Solid).unwrap();
    assert_eq!(back, parts);
    let (Geometry::Particles(a), Geometry::Particles(b)) = (&back, &parts) else {
        panic!("not particles")
    };
    assert_eq!(bits(&a.positions), bits(&b.positions));
    assert_eq!(bits(&a.volumes), bits(&b.volumes));

    assert_eq!(read::record_windows(&path).unwrap(), vec![2, 4, 6]);

    let (window, time, fields) = read::last_record(&path).unwrap().unwrap();
    assert_eq!(window, 6);
    assert_eq!(time.to_bits(), (6.0f64 * 0.1).to_bits());
    let expected: Vec<_> = testdata::flow_record(6)
        .fields
        .into_iter()
        .map(|f| (Role::Flow, f))
        .chain(
            testdata::solid_record(6)
                .fields
                .into_iter()
                .map(|f| (Role::Solid, f)),
        )
        .collect();
    assert_eq!(fields.len(), expected.len());
    for ((ra, a), (rb, b)) in fields.iter().zip(&expected) {
        assert_eq!(ra, rb);
        assert_eq!(a.name, b.name);
        assert_eq!(a.unit, b.unit);
        assert_eq!(a.location, b.location);
        assert_eq!(a.components, b.components);
        assert_eq!(bits(&a.values), bits(&b.values), "{}", a.name);
    }

    // The QoI rows of windows 1 and 2 came twice (late attach): once in the table.
    let (columns, rows) = read::qoi_table(&path).unwrap();
    assert_eq!(columns, testdata::qoi_columns());
    let want: Vec<_> = (1..=6).map(testdata::qoi_row).collect();
    assert_eq!(rows, want);
    for (a, b) in rows.iter().zip(&want) {
        assert_eq!(a.time.to_bits(), b.time.to_bits());
        assert_eq!(bits(&a.values), bits(&b.values));
    }

    assert_eq!(
        read::last_checkpoint(&path).unwrap(),
        testdata::checkpoint(6)
    );

    // Superblock version 0 (byte 8, after the 8-byte signature): no "open for write"
    // flag in the file.
    let head = std::fs::read(&path).unwrap();
    assert_eq!(&head[..8], b"\x89HDF\r\n\x1a\n");
    assert_eq!(head[8], 0, "superblock version");

    if let Some(out) = testdata::h5dump(&["-H"], &path) {
        assert!(
            out.status.success(),
            "h5dump -H failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        for object in [
            "/flow/points",
            "/flow/cells/quad4",
            "/records/00000006/solid/displacement",
            "/qoi/table",
            "/checkpoints/00000004",
        ] {
            let leaf = object.rsplit('/').next().unwrap();
            assert!(text.contains(leaf), "h5dump shows no {object}");
        }
    }
}

#[test]
fn vectors_are_padded_to_three_components_on_disk() {
    let _files = testdata::files_guard();
    let dir = tempfile::tempdir().unwrap();
    testdata::write_run(dir.path()).close().unwrap();
    let path = dir.path().join(FIELDS_H5);
    let file = hdf5::File::open(&path).unwrap();
    let ds = file.dataset("records/00000002/solid/displacement").unwrap();
    assert_eq!(ds.shape(), vec![5, 3]);
    let v: Vec<f64> = ds.read_raw().unwrap();
    let orig = testdata::solid_record(2).fields[0].values.clone();
    for (row, src) in v.chunks_exact(3).zip(orig.chunks_exact(2)) {
        assert_eq!(bits(&row[..2]), bits(src));
        assert_eq!(row[2].to_bits(), 0.0f64.to_bits());
    }
    let c: u32 = ds.attr("components").unwrap().read_scalar().unwrap();
    assert_eq!(c, 2);
    let ds = file.dataset("records/00000002/flow/pressure").unwrap();
    assert_eq!(ds.shape(), vec![6]);
    let ds = file.dataset("flow/points").unwrap();
    assert_eq!(ds.shape(), vec![6, 3]);
    drop(file);
    let (_, _, fields) = read::last_record(&path).unwrap().unwrap();
    let (_, d) = fields
        .iter()
        .find(|(_, f)| f.name == "displacement")
        .unwrap();
    assert_eq!(d.values.len(), 10);
    assert_eq!(d.components, 2);
}

#[test]
fn mixed_mesh_writes_mixed_topology() {
    let _files = testdata::files_guard();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(FIELDS_H5);
    let mesh = testdata::mixed_mesh();
    let mut f = FieldsFile::create(&path, &testdata::info()).unwrap();
    f.write_geometry(Role::Flow, &Geometry::Mesh(mesh.clone()))
        .unwrap();
    f.close().unwrap();

    let file = hdf5::File::open(&path).unwrap();
    let mixed: Vec<i64> = file
        .dataset("flow/mixed_topology")
        .unwrap()
        .read_raw()
        .unwrap();
    assert_eq!(
        mixed,
        vec![5, 0, 1, 4, 3, 5, 1, 2, 5, 4, 4, 3, 4, 6, 4, 4, 5, 7]
    );
    let first: u64 = file
        .dataset("flow/cells/tri3")
        .unwrap()
        .attr("first_cell")
        .unwrap()
        .read_scalar()
        .unwrap();
    assert_eq!(first, 2);
    drop(file);
    assert_eq!(
        read::read_geometry(&path, Role::Flow).unwrap(),
        Geometry::Mesh(mesh)
    );
    // A single-block mesh has none.
    let dir2 = tempfile::tempdir().unwrap();
    testdata::write_run(dir2.path()).close().unwrap();
    let file = hdf5::File::open(dir2.path().join(FIELDS_H5)).unwrap();
    assert!(!file.link_exists("flow/mixed_topology"));
}

#[test]
fn two_blocks_of_one_kind_round_trip() {
    let _files = testdata::files_guard();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(FIELDS_H5);
    let mut mesh = testdata::quad_mesh();
    let b = mesh.blocks[0].clone();
    mesh.blocks.push(proto::CellBlock {
        regions: vec![1],
        cells: b.cells[4..].to_vec(),
        ..b
    });
    let mut f = FieldsFile::create(&path, &testdata::info()).unwrap();
    f.write_geometry(Role::Flow, &Geometry::Mesh(mesh.clone()))
        .unwrap();
    f.close().unwrap();
    assert_eq!(
        read::read_geometry(&path, Role::Flow).unwrap(),
        Geometry::Mesh(mesh)
    );
}

#[test]
fn empty_lists_round_trip() {
    let _files = testdata::files_guard();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(FIELDS_H5);
    let mut mesh = testdata::quad_mesh();
    mesh.region_names.clear();
    mesh.boundaries.clear();
    let mut parts = testdata::particles();
    parts.block_names.clear();
    let mut f = FieldsFile::create(&path, &testdata::info()).unwrap();
    f.write_geometry(Role::Flow, &Geometry::Mesh(mesh.clone()))
        .unwrap();
    f.write_geometry(Role::Solid, &Geometry::Particles(parts.clone()))
        .unwrap();
    let mut run = testdata::run_record(2, &[], false);
    run.qoi_columns.clear();
    f.write_record(&run, None, Some(&testdata::solid_record(2)))
        .unwrap();
    f.close().unwrap();
    assert_eq!(
        read::read_geometry(&path, Role::Flow).unwrap(),
        Geometry::Mesh(mesh)
    );
    assert_eq!(
        read::read_geometry(&path, Role::Solid).unwrap(),
        Geometry::Particles(parts)
    );
    assert_eq!(read::qoi_table(&path).unwrap(), (vec![], vec![]));
    let (w, _, fields) = read::last_record(&path).unwrap().unwrap();
    assert_eq!(w, 2);
    assert!(fields.iter().all(|(r, _)| *r == Role::Solid));
}

#[test]
fn bad_input_is_refused_with_file_and_object() {
    let _files = testdata::files_guard();
    let dir = tempfile::tempdir().unwrap();
    let mut f = testdata::write_run(dir.path());
    let (mesh, _) = testdata::geometries();

    let e = f.write_geometry(Role::Flow, &mesh).unwrap_err().to_string();
    assert!(e.contains("fields.h5") && e.contains("/flow"), "{e}");

    let e = f
        .write_record(&testdata::run_record(6, &[], false), None, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/records/00000006") && e.contains("already"),
        "{e}"
    );

    let mut rec = testdata::flow_record(8);
    rec.fields[0].values.pop();
    let e = f
        .write_record(&testdata::run_record(8, &[7, 8], false), Some(&rec), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("/records/00000008/flow/pressure"), "{e}");

    let e = f
        .write_record(
            &testdata::run_record(8, &[7, 8], false),
            Some(&testdata::flow_record(7)),
            None,
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("window 7"), "{e}");

    // Nothing of the refused records reached the file; a good one still goes in.
    f.write_record(
        &testdata::run_record(8, &[7, 8], false),
        Some(&testdata::flow_record(8)),
        None,
    )
    .unwrap();
    f.close().unwrap();
    let path = dir.path().join(FIELDS_H5);
    assert_eq!(read::record_windows(&path).unwrap(), vec![2, 4, 6, 8]);
    assert_eq!(read::qoi_table(&path).unwrap().1.len(), 8);
}

/// The child of [`sigkill_after_flush_leaves_a_readable_file`]; does nothing unless
/// `RECORDER_TEST_KILL_DIR` is set.
#[test]
#[ignore = "run by sigkill_after_flush_leaves_a_readable_file"]
fn sigkill_child() {
    let Ok(dir) = std::env::var("RECORDER_TEST_KILL_DIR") else {
        return;
    };
    let f = testdata::write_run(std::path::Path::new(&dir));
    println!("RECORDS WRITTEN");
    std::thread::sleep(std::time::Duration::from_secs(120));
    drop(f);
}

#[test]
fn sigkill_after_flush_leaves_a_readable_file() {
    let dir = tempfile::tempdir().unwrap();
    let _files = testdata::files_guard();
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "h5::tests::sigkill_child",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("RECORDER_TEST_KILL_DIR", dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut ready = false;
    for line in std::io::BufReader::new(stdout).lines() {
        if line.unwrap().contains("RECORDS WRITTEN") {
            ready = true;
            break;
        }
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(ready, "the child did not write its records");

    let path = dir.path().join(FIELDS_H5);
    if let Some(out) = testdata::h5dump(&[], &path) {
        assert!(
            out.status.success(),
            "h5dump of the killed writer's file failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert_eq!(read::record_windows(&path).unwrap(), vec![2, 4, 6]);
    assert_eq!(read::qoi_table(&path).unwrap().1.len(), 6);
    assert_eq!(
        read::last_checkpoint(&path).unwrap(),
        testdata::checkpoint(6)
    );
}
