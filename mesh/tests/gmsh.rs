//! Gmsh MSH 4.1 import, against fixtures made by Debian gmsh 4.8.4 from the .geo files in
//! tests/data (ASCII and binary).

mod common;

use std::path::{Path, PathBuf};

use mesh::{gmsh, CellKind, Mesh, MeshError};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn load(name: &str) -> Mesh {
    mesh::io::read_gmsh(&data(name)).unwrap_or_else(|e| panic!("{e}"))
}

fn assert_same(a: &Mesh, b: &Mesh) {
    assert_eq!((a.dim, a.kind), (b.dim, b.kind));
    assert_eq!(a.cells, b.cells);
    assert_eq!(a.boundaries, b.boundaries);
    assert_eq!(a.cell_regions, b.cell_regions);
    assert_eq!(a.region_names, b.region_names);
    assert_eq!(a.points.len(), b.points.len());
    for (x, y) in a.points.iter().zip(&b.points) {
        assert!((x - y).abs() <= 1e-15 * (1.0 + x.abs()), "{x} vs {y}");
    }
}

#[test]
fn plates_load_with_names_counts_and_measures() {
    for (stem, kind, nodes, cells, facets) in [
        ("plate_tri", CellKind::Tri3, 28, 38, [5, 3, 5, 3]),
        ("plate_quad", CellKind::Quad4, 41, 30, [6, 4, 6, 4]),
    ] {
        let a = load(&format!("{stem}.msh"));
        let b = load(&format!("{stem}_bin.msh"));
        assert_same(&a, &b);
        assert_eq!((a.dim, a.kind), (2, kind));
        assert_eq!((a.num_nodes(), a.num_cells()), (nodes, cells), "{stem}");
        assert_eq!(a.region_names(), ["rock"]);
        assert!(a.cell_regions.iter().all(|&r| r == 0));
        // Ascending physical tag; the unnamed group 7 gets a generated name.
        assert_eq!(a.boundary_names(), ["bottom", "right", "top", "boundary_7"]);
        for (name, (n, len)) in a
            .boundary_names()
            .iter()
            .zip(facets.iter().zip([2.0, 1.0, 2.0, 1.0]))
        {
            assert_eq!(
                a.boundary(name).unwrap().num_facets(kind),
                *n,
                "{stem} {name}"
            );
            assert!((a.boundary_measure(name).unwrap() - len).abs() < 1e-12);
        }
        for &n in &a.boundary_nodes("right").unwrap() {
            assert!((a.point(n as usize)[0] - 2.0).abs() < 1e-15);
        }
        assert!((a.total_volume() - 2.0).abs() < 1e-12);
        assert_eq!(common::check_outward(&a), facets.iter().sum::<usize>());
    }
}

#[test]
fn tet_box_loads_with_regions_and_outward_faces() {
    let a = load("box_tet.msh");
    let b = load("box_tet_bin.msh");
    assert_same(&a, &b);
    assert_eq!((a.dim, a.kind), (3, CellKind::Tet4));
    assert_eq!((a.num_nodes(), a.num_cells()), (92, 252));
    assert_eq!(a.region_names(), ["lower", "upper"]);
    assert!((common::region_volume(&a, "lower") - 0.5).abs() < 1e-12);
    assert!((common::region_volume(&a, "upper") - 0.5).abs() < 1e-12);
    for c in 0..a.num_cells() {
        let z = a.cell_centroid(c)[2];
        assert_eq!(a.cell_regions[c], u32::from(z > 0.5));
    }
    assert_eq!(a.boundary_names(), ["bottom", "top", "left"]);
    for name in ["bottom", "top", "left"] {
        assert!(
            (a.boundary_measure(name).unwrap() - 1.0).abs() < 1e-12,
            "{name}"
        );
    }
    assert_eq!(common::check_outward(&a), 26 + 26 + 28);
    // Point location works on the imported mesh.
    let loc = mesh::PointLocator::new(&a);
    let (_, w) = loc.interpolation_weights(&[0.3, 0.6, 0.7]).unwrap();
    let x: f64 = w.iter().map(|&(n, wi)| wi * a.point(n as usize)[1]).sum();
    assert!((x - 0.6).abs() < 1e-12);
}

#[test]
fn errors_name_the_file() {
    let e = mesh::io::read_gmsh(&data("missing.msh")).unwrap_err();
    assert!(
        matches!(&e, MeshError::File { source, .. } if matches!(**source, MeshError::Io { .. }))
    );
    assert!(e.to_string().contains("missing.msh"), "{e}");
}

#[test]
fn msh22_is_rejected() {
    let text = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n0\n$EndNodes\n";
    let e = gmsh::parse(text.as_bytes()).unwrap_err();
    assert!(matches!(e, MeshError::GmshFormat { .. }), "{e}");
    assert!(
        e.to_string().contains("4.1") && e.to_string().contains("2.2"),
        "{e}"
    );
    let e = gmsh::parse(b"solid stl\n").unwrap_err();
    assert!(matches!(e, MeshError::GmshFormat { .. }), "{e}");
}

/// A hand-written MSH 4.1 ASCII file on the unit square: nodes 1..=5 (5 = centre),
/// curve 1 is y = 0 (physical 1), surface 1 (physical 10 "rock").
fn mini(names: &str, curves: &str, blocks: &[&str]) -> String {
    let nblocks = blocks.len();
    let nelem: usize = blocks.iter().map(|b| b.lines().count() - 1).sum();
    let ncurves = curves.lines().count();
    format!(
        "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n{}\n{names}$EndPhysicalNames\n\
         $Entities\n0 {ncurves} 1 0\n{curves}1 0 0 0 1 1 0 1 10 0\n$EndEntities\n\
         $Nodes\n1 5 1 5\n2 1 0 5\n1\n2\n3\n4\n5\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 0.5 0\n$EndNodes\n\
         $Elements\n{nblocks} {nelem} 1 {nelem}\n{}$EndElements\n",
        names.lines().count(),
        blocks.concat()
    )
}

const CURVE1: &str = "1 0 0 0 1 0 0 1 1 0\n";
const NAMES: &str = "1 1 \"bottom\"\n2 10 \"rock\"\n";

#[test]
fn hand_written_file_reorients_clockwise_cells_and_boundary_edges() {
    // Four triangles around the centre, two of them clockwise; the boundary edge is given
    // backwards (2 → 1).
    let text = mini(
        NAMES,
        CURVE1,
        &[
            "1 1 1 1\n1 2 1\n",
            "2 1 2 4\n2 1 2 5\n3 2 5 3\n4 3 4 5\n5 4 5 1\n",
        ],
    );
    let m = gmsh::parse(text.as_bytes()).unwrap();
    assert_eq!((m.num_nodes(), m.num_cells()), (5, 4));
    assert_eq!(m.region_names(), ["rock"]);
    assert_eq!(m.boundary("bottom").unwrap().facets, vec![0, 1]);
    assert!((m.total_volume() - 1.0).abs() < 1e-15);
    assert_eq!(common::check_outward(&m), 1);
}

#[test]
fn unknown_unsupported_mixed_and_degenerate_elements_are_errors() {
    // Unknown type number 200 (mshio cannot even size it).
    let text = mini(NAMES, CURVE1, &["2 1 200 1\n7 1 2 3\n"]);
    let e = gmsh::parse(text.as_bytes()).unwrap_err();
    assert_eq!(
        e,
        MeshError::GmshElementType {
            type_number: 200,
            type_name: "unknown to Gmsh 4.1".into(),
            element: 7
        },
        "{e}"
    );
    // Known to Gmsh, not supported: 6-node triangle (type 9).
    let text = mini(NAMES, CURVE1, &["2 1 9 1\n8 1 2 3 5 5 5\n"]);
    let e = gmsh::parse(text.as_bytes()).unwrap_err();
    assert!(
        matches!(
            e,
            MeshError::GmshElementType {
                type_number: 9,
                element: 8,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("element 8") && e.to_string().contains("type 9"));
    // Triangles and a quadrangle.
    let text = mini(
        NAMES,
        CURVE1,
        &["2 1 2 1\n1 1 2 5\n", "2 1 3 1\n2 2 3 4 5\n"],
    );
    let e = gmsh::parse(text.as_bytes()).unwrap_err();
    assert!(matches!(e, MeshError::GmshMixedCells { .. }), "{e}");
    assert!(e.to_string().contains("not supported yet"), "{e}");
    // Degenerate triangle (collinear nodes 1, 5, 3).
    let text = mini(NAMES, CURVE1, &["2 1 2 2\n1 1 2 5\n2 1 5 3\n"]);
    let e = gmsh::parse(text.as_bytes()).unwrap_err();
    assert!(
        matches!(e, MeshError::GmshElement { element: 2, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("degenerate"), "{e}");
    // A boundary line that is not an edge of any cell (node 5 is in no cell).
    let text = mini(
        NAMES,
        CURVE1,
        &["1 1 1 1\n3 1 5\n", "2 1 2 2\n1 1 2 3\n2 1 3 4\n"],
    );
    let e = gmsh::parse(text.as_bytes()).unwrap_err();
    assert!(
        matches!(e, MeshError::GmshElement { element: 3, .. }),
        "{e}"
    );
    // Two physical curves with the same name.
    let curves = "1 0 0 0 1 0 0 1 1 0\n2 0 1 0 1 1 0 1 2 0\n";
    let names = "1 1 \"wall\"\n1 2 \"wall\"\n2 10 \"rock\"\n";
    let text = mini(
        names,
        curves,
        &[
            "1 1 1 1\n1 1 2\n",
            "1 2 1 1\n2 3 4\n",
            "2 1 2 2\n3 1 2 3\n4 1 3 4\n",
        ],
    );
    let e = gmsh::parse(text.as_bytes()).unwrap_err();
    assert_eq!(
        e,
        MeshError::DuplicateBoundary {
            name: "wall".into()
        }
    );
    // Without the duplicate the same file loads, with the second curve as the top edge.
    let names = "1 1 \"wall\"\n1 2 \"lid\"\n2 10 \"rock\"\n";
    let text = mini(
        names,
        curves,
        &[
            "1 1 1 1\n1 1 2\n",
            "1 2 1 1\n2 3 4\n",
            "2 1 2 2\n3 1 2 3\n4 1 3 4\n",
        ],
    );
    let m = gmsh::parse(text.as_bytes()).unwrap();
    assert_eq!(m.boundary_names(), ["wall", "lid"]);
    assert_eq!(m.num_nodes(), 4, "the unused centre node is dropped");
}

#[test]
fn inverted_tet_names_the_element() {
    // Gmsh fixture with one tetrahedron's nodes swapped.
    let text = std::fs::read_to_string(data("box_tet.msh")).unwrap();
    let start = text.find("$Elements").unwrap();
    let block = text[start..].find("\n3 1 4 126\n").unwrap() + start + "\n3 1 4 126\n".len();
    let end = block + text[block..].find('\n').unwrap();
    let fields: Vec<&str> = text[block..end].split_whitespace().collect();
    let swapped = format!(
        "{} {} {} {} {}",
        fields[0], fields[2], fields[1], fields[3], fields[4]
    );
    let bad = format!("{}{}{}", &text[..block], swapped, &text[end..]);
    let e = gmsh::parse(bad.as_bytes()).unwrap_err();
    let tag: u64 = fields[0].parse().unwrap();
    assert!(
        matches!(e, MeshError::GmshElement { element, .. } if element == tag),
        "{e}"
    );
}
