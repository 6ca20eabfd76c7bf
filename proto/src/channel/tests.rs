//! Tests of the channels: checked field reads, geometry history.

use super::*;
use crate::{CellBlock, CellKind, Geometry, MeshGeometry};

fn names(test: &str) -> ServiceNames {
    ServiceNames::new(&format!("proto-{test}-{}", std::process::id())).unwrap()
}

#[test]
fn a_field_of_another_run_field_or_window_is_refused_by_name() {
    let names = names("field-checks");
    let node = create_node("proto-test").unwrap();
    let ch = FieldChannel::create(&node, &names, FieldId::Damage).unwrap();
    let writer = ch.writer(4, 1).unwrap();
    let reader = ch.reader().unwrap();
    let stamp = Stamp {
        window: 3,
        iteration: 0,
        tick: 30,
        time: 3.0,
    };
    let expect = Expect {
        window: 3,
        iteration: 0,
        len: Some(4),
    };
    let values = [0.0, 0.25, 0.5, 1.0];
    let good = writer.header(stamp, 4);
    writer.publish(stamp, &values).unwrap();
    assert_eq!(reader.read(expect).unwrap().payload(), &values);

    let refused = |header: FieldHeader, expect: Expect| -> String {
        writer.publish_with_header(header, &values).unwrap();
        match reader.read(expect) {
            Ok(_) => panic!("a bad sample was accepted: {header:?}"),
            Err(e) => e.to_string(),
        }
    };
    let e = refused(
        FieldHeader {
            run_id_hash: good.run_id_hash ^ 1,
            ..good
        },
        expect,
    );
    assert!(e.contains("`damage` field refused: run id hash"), "{e}");
    let e = refused(
        FieldHeader {
            field_id: FieldId::Pressure as u32,
            ..good
        },
        expect,
    );
    assert!(
        e.contains("field id is 1 (pressure), expected 2 (damage)"),
        "{e}"
    );
    let e = refused(FieldHeader { window: 2, ..good }, expect);
    assert!(
        e.contains("window is 2 iteration 0, expected 3 iteration 0"),
        "{e}"
    );
    let e = refused(
        good,
        Expect {
            iteration: 1,
            ..expect
        },
    );
    assert!(
        e.contains("window is 3 iteration 0, expected 3 iteration 1"),
        "{e}"
    );
    let e = refused(
        good,
        Expect {
            len: Some(5),
            ..expect
        },
    );
    assert!(e.contains("length is 4 values"), "{e}");
    let e = refused(
        FieldHeader {
            protocol_version: crate::PROTOCOL_VERSION + 1,
            ..good
        },
        expect,
    );
    assert!(e.contains("protocol version"), "{e}");
    // nothing newer arrived: the reader says so, naming field and window
    let e = reader.read(expect).unwrap_err().to_string();
    assert_eq!(e, "no `damage` field arrived for window 3");
}

#[test]
fn a_late_geometry_subscriber_receives_the_history() {
    let names = names("geometry-history");
    let node = create_node("proto-test").unwrap();
    let created = GeometryChannel::create(&node, &names, Role::Flow).unwrap();
    let geometry = Geometry::Mesh(MeshGeometry {
        dim: 2,
        points: vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        blocks: vec![CellBlock {
            kind: CellKind::Tri3,
            cells: vec![0, 1, 2],
            regions: vec![0],
        }],
        region_names: vec!["all".into()],
        boundaries: vec![],
    });
    let publisher = GeometryChannel::open(&node, &names, Role::Flow)
        .unwrap()
        .publish(&geometry)
        .unwrap();
    // opened after the sample was sent
    let late = created.subscriber().unwrap();
    publisher.serve().unwrap();
    let got = late.receive(Duration::from_secs(5)).unwrap();
    assert_eq!(got, Some(geometry));
}
