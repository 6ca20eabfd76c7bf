//! Generators, 3D cells and point location in 3D.

mod common;

use std::f64::consts::PI;

use mesh::generate::{box_mesh, cylinder, layered_box, layered_rectangle, quarter_annulus, Layer};
use mesh::{CellKind, Mesh, MeshError, PointLocator};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

#[test]
fn box_volumes_faces_and_normals() {
    for kind in [CellKind::Hex8, CellKind::Tet4] {
        let m = box_mesh([1.0, 3.0], [-1.0, 0.5], [0.0, 0.7], 4, 3, 5, kind).unwrap();
        let per = if kind == CellKind::Hex8 { 1 } else { 6 };
        assert_eq!(m.num_nodes(), 5 * 4 * 6);
        assert_eq!(m.num_cells(), 60 * per);
        assert!(close(m.total_volume(), 2.0 * 1.5 * 0.7, 1e-14));
        for c in 0..m.num_cells() {
            assert!(m.cell_volume(c) > 0.0);
        }
        assert_eq!(m.boundary_names(), mesh::generate::BOX_TAGS);
        let fpq = if kind == CellKind::Hex8 { 1 } else { 2 };
        for (name, area, nf, axis, value) in [
            ("left", 1.5 * 0.7, 15, 0, 1.0),
            ("right", 1.5 * 0.7, 15, 0, 3.0),
            ("front", 2.0 * 0.7, 20, 1, -1.0),
            ("back", 2.0 * 0.7, 20, 1, 0.5),
            ("bottom", 2.0 * 1.5, 12, 2, 0.0),
            ("top", 2.0 * 1.5, 12, 2, 0.7),
        ] {
            assert!(
                close(m.boundary_measure(name).unwrap(), area, 1e-14),
                "{kind:?} {name}"
            );
            assert_eq!(m.boundary(name).unwrap().num_facets(kind), nf * fpq);
            for &n in &m.boundary_nodes(name).unwrap() {
                assert_eq!(m.point(n as usize)[axis], value);
            }
        }
        assert_eq!(common::check_outward(&m), 2 * (15 + 20 + 12) * fpq);
        assert_eq!(m.region_names(), ["domain"]);
    }
}

#[test]
fn tet_split_is_conforming() {
    // Every interior face is shared by exactly two tets, boundary faces by one.
    let m = box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], 3, 2, 2, CellKind::Tet4).unwrap();
    let mut count = std::collections::HashMap::new();
    for c in 0..m.num_cells() {
        for k in 0..4 {
            *count.entry(common::key(&m.cell_facet(c, k))).or_insert(0) += 1;
        }
    }
    let boundary: usize = m.boundaries.iter().map(|b| b.num_facets(m.kind)).sum();
    assert!(count.values().all(|&n| n == 1 || n == 2));
    assert_eq!(count.values().filter(|&&n| n == 1).count(), boundary);
}

#[test]
fn layered_meshes_have_exact_layers() {
    let layers = [
        Layer::new("bedrock", 2.0, 3),
        Layer::new("aquifer", 0.5, 2),
        Layer::new("caprock", 1.25, 4),
    ];
    for kind in [CellKind::Hex8, CellKind::Tet4] {
        let m = layered_box([0.0, 2.0], [0.0, 1.0], -1.0, 3, 2, &layers, kind).unwrap();
        assert_eq!(m.region_names(), ["bedrock", "aquifer", "caprock"]);
        for l in &layers {
            assert!(close(
                common::region_volume(&m, &l.name),
                2.0 * l.thickness,
                1e-14
            ));
        }
        assert!(close(m.total_volume(), 2.0 * 3.75, 1e-14));
        assert!(close(m.boundary_measure("left").unwrap(), 3.75, 1e-14));
        assert!(m.points.chunks(3).any(|p| p[2] == 1.0) && m.points.chunks(3).any(|p| p[2] == 1.5));
        for &n in &m.boundary_nodes("top").unwrap() {
            assert_eq!(m.point(n as usize)[2], 2.75);
        }
        // A cell's region matches its height.
        for c in 0..m.num_cells() {
            let z = m.cell_centroid(c)[2];
            let expect = if z < 1.0 {
                0
            } else if z < 1.5 {
                1
            } else {
                2
            };
            assert_eq!(m.cell_regions[c], expect);
        }
        common::check_outward(&m);
    }
    for kind in [CellKind::Tri3, CellKind::Quad4] {
        let m = layered_rectangle([0.0, 2.0], 1.0, 4, &layers, kind).unwrap();
        assert_eq!(m.boundary_names(), mesh::generate::RECTANGLE_TAGS);
        for l in &layers {
            assert!(close(
                common::region_volume(&m, &l.name),
                2.0 * l.thickness,
                1e-14
            ));
        }
        assert!(close(m.boundary_measure("right").unwrap(), 3.75, 1e-14));
        for c in 0..m.num_cells() {
            let y = m.cell_centroid(c)[1];
            let expect = if y < 3.0 {
                0
            } else if y < 3.5 {
                1
            } else {
                2
            };
            assert_eq!(m.cell_regions[c], expect);
        }
        common::check_outward(&m);
    }
    let e = layered_box([0.0, 1.0], [0.0, 1.0], 0.0, 1, 1, &[], CellKind::Hex8).unwrap_err();
    assert!(matches!(
        e,
        MeshError::InvalidParameter { name: "layers", .. }
    ));
    let dup = [Layer::new("a", 1.0, 1), Layer::new("a", 1.0, 1)];
    let e = layered_rectangle([0.0, 1.0], 0.0, 1, &dup, CellKind::Quad4).unwrap_err();
    assert!(matches!(
        e,
        MeshError::InvalidParameter { name: "layers", .. }
    ));
    let neg = [Layer::new("a", -1.0, 1)];
    assert!(layered_rectangle([0.0, 1.0], 0.0, 1, &neg, CellKind::Quad4).is_err());
    let e = box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], 1, 1, 1, CellKind::Quad4).unwrap_err();
    assert!(matches!(
        e,
        MeshError::InvalidParameter { name: "kind", .. }
    ));
    let e = box_mesh([0.0, 1.0], [0.0, 1.0], [1.0, 1.0], 1, 1, 1, CellKind::Hex8).unwrap_err();
    assert!(matches!(e, MeshError::InvalidParameter { name: "z", .. }));
    let e = box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], 1, 0, 1, CellKind::Hex8).unwrap_err();
    assert!(matches!(e, MeshError::InvalidParameter { name: "ny", .. }));
}

/// Errors of a sequence of refinements (each halving h) should fall ~4× per step.
fn assert_second_order(errors: &[f64], what: &str) {
    for w in errors.windows(2) {
        let rate = (w[0] / w[1]).log2();
        assert!(
            (1.8..2.2).contains(&rate),
            "{what}: rate {rate} from {errors:?}"
        );
    }
}

#[test]
fn quarter_annulus_converges_to_the_exact_geometry() {
    let (ri, ro) = (0.1, 1.0);
    for kind in [CellKind::Tri3, CellKind::Quad4] {
        let mut area_err = Vec::new();
        let mut inner_err = Vec::new();
        for n in [4, 8, 16, 32] {
            let m = quarter_annulus(ri, ro, n, 2 * n, kind).unwrap();
            assert_eq!(m.boundary_names(), mesh::generate::ANNULUS_TAGS);
            for &k in &m.boundary_nodes("inner").unwrap() {
                let p = m.point(k as usize);
                assert!((p[0].hypot(p[1]) - ri).abs() < 1e-15);
            }
            for &k in &m.boundary_nodes("outer").unwrap() {
                let p = m.point(k as usize);
                assert!((p[0].hypot(p[1]) - ro).abs() < 1e-15);
            }
            for &k in &m.boundary_nodes("bottom").unwrap() {
                assert_eq!(m.point(k as usize)[1], 0.0);
            }
            for &k in &m.boundary_nodes("left").unwrap() {
                assert_eq!(m.point(k as usize)[0], 0.0);
            }
            assert!(close(m.boundary_measure("bottom").unwrap(), ro - ri, 1e-14));
            assert!(close(m.boundary_measure("left").unwrap(), ro - ri, 1e-14));
            area_err.push(PI / 4.0 * (ro * ro - ri * ri) - m.total_volume());
            inner_err.push(PI * ri / 2.0 - m.boundary_measure("inner").unwrap());
            let outer = m.boundary_measure("outer").unwrap();
            assert!(outer < PI * ro / 2.0 && outer > 0.99 * PI * ro / 2.0);
            common::check_outward(&m);
        }
        assert!(area_err.iter().chain(&inner_err).all(|&e| e > 0.0));
        assert_second_order(&area_err, "annulus area");
        assert_second_order(&inner_err, "annulus inner length");
    }
    for (args, name) in [
        ((1.0, 0.5, 2, 2), "r_inner"),
        ((0.0, 0.5, 2, 2), "r_inner"),
        ((0.1, 0.5, 0, 2), "n_radial"),
        ((0.1, 0.5, 2, 0), "n_angular"),
    ] {
        let e = quarter_annulus(args.0, args.1, args.2, args.3, CellKind::Quad4).unwrap_err();
        assert!(
            matches!(e, MeshError::InvalidParameter { name: n, .. } if n == name),
            "{e}"
        );
    }
}

#[test]
fn cylinder_converges_and_has_a_gap_region() {
    let (r, h, g) = (0.5, 2.0, 0.3);
    let mut vol_err = Vec::new();
    let mut side_err = Vec::new();
    for n in [2, 4, 8, 16] {
        let m = cylinder(r, h, n, 10, Some(g)).unwrap();
        assert_eq!(m.kind, CellKind::Hex8);
        assert_eq!(m.boundary_names(), mesh::generate::CYLINDER_TAGS);
        assert_eq!(m.region_names(), ["charge", "gap"]);
        for &k in &m.boundary_nodes("side").unwrap() {
            let p = m.point(k as usize);
            assert!((p[0].hypot(p[1]) - r).abs() < 1e-15);
        }
        for &k in &m.boundary_nodes("top").unwrap() {
            assert_eq!(m.point(k as usize)[2], h);
        }
        let total = m.total_volume();
        // The cross-section is the same at every height: region volumes split exactly.
        assert!(close(
            common::region_volume(&m, "gap"),
            total * g / h,
            1e-12
        ));
        for c in 0..m.num_cells() {
            let z = m.cell_centroid(c)[2];
            assert_eq!(m.cell_regions[c], u32::from(z > h - g));
        }
        assert!(m.points.chunks(3).any(|p| p[2] == h - g));
        let bottom = m.boundary_measure("bottom").unwrap();
        assert!(close(bottom, total / h, 1e-12));
        assert!(close(m.boundary_measure("top").unwrap(), bottom, 1e-12));
        vol_err.push(PI * r * r * h - total);
        side_err.push(2.0 * PI * r * h - m.boundary_measure("side").unwrap());
        common::check_outward(&m);
    }
    assert!(vol_err.iter().chain(&side_err).all(|&e| e > 0.0));
    assert_second_order(&vol_err, "cylinder volume");
    assert_second_order(&side_err, "cylinder side area");

    let m = cylinder(1.0, 1.0, 3, 1, None).unwrap();
    assert_eq!(m.region_names(), ["charge"]);
    let e = cylinder(1.0, 1.0, 3, 4, Some(1.0)).unwrap_err();
    assert!(matches!(
        e,
        MeshError::InvalidParameter {
            name: "top_gap",
            ..
        }
    ));
    let e = cylinder(1.0, 1.0, 1, 4, None).unwrap_err();
    assert!(matches!(
        e,
        MeshError::InvalidParameter {
            name: "n_radial",
            ..
        }
    ));
    let e = cylinder(-1.0, 1.0, 2, 4, None).unwrap_err();
    assert!(matches!(
        e,
        MeshError::InvalidParameter { name: "radius", .. }
    ));
    let e = cylinder(1.0, 1.0, 2, 1, Some(0.5)).unwrap_err();
    assert!(matches!(
        e,
        MeshError::InvalidParameter {
            name: "n_axial",
            ..
        }
    ));
}

/// The box with its interior nodes displaced (cells stay valid): non-affine hexahedra.
fn skewed(kind: CellKind) -> Mesh {
    let m = box_mesh([0.0, 1.0], [0.0, 2.0], [0.0, 1.5], 4, 5, 3, kind).unwrap();
    let mut p = m.points.clone();
    for (i, x) in p.chunks_exact_mut(3).enumerate() {
        let inside =
            (x[0] > 0.0 && x[0] < 1.0) && (x[1] > 0.0 && x[1] < 2.0) && (x[2] > 0.0 && x[2] < 1.5);
        if inside {
            let s = (i as f64 * 0.7).sin();
            x[0] += 0.04 * s;
            x[1] += 0.05 * (i as f64 * 1.3).cos();
            x[2] += 0.03 * s;
        }
    }
    Mesh::new(3, kind, p, m.cells, m.boundaries).unwrap()
}

#[test]
fn point_location_in_3d_interpolates_linear_fields_exactly() {
    let f = |x: &[f64]| 1.5 - 2.0 * x[0] + 0.7 * x[1] + 0.3 * x[2];
    for kind in [CellKind::Tet4, CellKind::Hex8] {
        let m = skewed(kind);
        let loc = PointLocator::new(&m);
        let u: Vec<f64> = (0..m.num_nodes()).map(|i| f(m.point(i))).collect();
        for i in 0..m.num_nodes() {
            let (c, _) = loc
                .locate(m.point(i))
                .unwrap_or_else(|| panic!("{kind:?} node {i}"));
            assert!(m.cell_nodes(c).contains(&(i as u32)) || kind == CellKind::Tet4);
        }
        for c in 0..m.num_cells() {
            let cen = m.cell_centroid(c);
            assert_eq!(loc.locate(&cen).unwrap().0, c, "{kind:?}");
        }
        let mut found = 0;
        for k in 0..=10 {
            for l in 0..=10 {
                for q in 0..=10 {
                    let p = [
                        k as f64 / 10.0,
                        2.0 * l as f64 / 10.0,
                        1.5 * q as f64 / 10.0,
                    ];
                    let (_, w) = loc
                        .interpolation_weights(&p)
                        .unwrap_or_else(|| panic!("{p:?}"));
                    let s: f64 = w.iter().map(|&(_, wi)| wi).sum();
                    let v: f64 = w.iter().map(|&(n, wi)| wi * u[n as usize]).sum();
                    assert!((s - 1.0).abs() < 1e-12);
                    if kind == CellKind::Tet4 {
                        assert!((v - f(&p)).abs() < 1e-12, "{kind:?} {p:?}");
                    } else {
                        // Trilinear cells reproduce linear fields exactly, too.
                        assert!(
                            (v - f(&p)).abs() < 1e-12,
                            "{kind:?} {p:?}: {v} vs {}",
                            f(&p)
                        );
                    }
                    found += 1;
                }
            }
        }
        assert_eq!(found, 1331);
        for p in [
            [-1e-6, 0.5, 0.5],
            [0.5, 2.001, 0.5],
            [0.5, 0.5, 9.0],
            [f64::NAN, 0.1, 0.1],
        ] {
            assert!(loc.locate(&p).is_none(), "{p:?}");
        }
    }
}

#[test]
fn inverted_tet_and_hex_are_rejected_with_their_index() {
    let unit_tet = [
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0,
    ];
    // cell 0 fine, cell 1 = (1, 2, 3, 4) fine, cell 2 inverted (two nodes swapped).
    let cells = vec![0, 1, 2, 3, 1, 2, 3, 4, 0, 2, 1, 3];
    let e = Mesh::new(3, CellKind::Tet4, unit_tet.to_vec(), cells, vec![]).unwrap_err();
    assert!(matches!(e, MeshError::InvalidCell { cell: 2, .. }), "{e}");
    assert!(e.to_string().contains("cell 2"));
    // Flat tet.
    let flat = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0];
    let e = Mesh::new(3, CellKind::Tet4, flat.to_vec(), vec![0, 1, 2, 3], vec![]).unwrap_err();
    assert!(matches!(e, MeshError::InvalidCell { cell: 0, .. }), "{e}");

    let good = box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], 2, 1, 1, CellKind::Hex8).unwrap();
    // Swap bottom and top of cell 1: negative Jacobian everywhere.
    let mut cells = good.cells.clone();
    let (lo, hi) = cells[8..16].split_at_mut(4);
    lo.swap_with_slice(hi);
    let e = Mesh::new(3, CellKind::Hex8, good.points.clone(), cells, vec![]).unwrap_err();
    assert!(
        matches!(
            e,
            MeshError::InvalidCell {
                cell: 1,
                corner: 0,
                ..
            }
        ),
        "{e}"
    );
    // Push one top corner of cell 0 below its bottom: inverted near that corner.
    let mut pts = good.points.clone();
    let top_corner = good.cell_nodes(0)[6] as usize;
    pts[3 * top_corner + 2] = -0.5;
    let e = Mesh::new(3, CellKind::Hex8, pts, good.cells.clone(), vec![]).unwrap_err();
    assert!(matches!(e, MeshError::InvalidCell { cell: 0, .. }), "{e}");
    // A 3D boundary facet that is not a face.
    let b = mesh::Boundary {
        name: "x".into(),
        facets: vec![0, 4, 10, 6],
    };
    let e = Mesh::new(
        3,
        CellKind::Hex8,
        good.points.clone(),
        good.cells.clone(),
        vec![b],
    )
    .unwrap_err();
    assert!(matches!(e, MeshError::FaceNotOnCell { .. }), "{e}");
}

#[test]
fn regions_are_validated() {
    let m = box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], 1, 1, 2, CellKind::Hex8).unwrap();
    assert_eq!(m.region_id("domain"), Some(0));
    let e = m
        .clone()
        .with_regions(vec![0], vec!["a".into()])
        .unwrap_err();
    assert_eq!(
        e,
        MeshError::RegionLength {
            len: 1,
            num_cells: 2
        }
    );
    let e = m
        .clone()
        .with_regions(vec![0, 2], vec!["a".into(), "b".into()])
        .unwrap_err();
    assert!(matches!(
        e,
        MeshError::RegionOutOfRange {
            cell: 1,
            region: 2,
            ..
        }
    ));
    let e = m
        .clone()
        .with_regions(vec![0, 1], vec!["a".into(), "a".into()])
        .unwrap_err();
    assert_eq!(e, MeshError::DuplicateRegion { name: "a".into() });
    let m = m
        .with_regions(vec![1, 0], vec!["a".into(), "b".into()])
        .unwrap();
    assert_eq!(m.region_id("b"), Some(1));
    assert_eq!(m.region_id("domain"), None);
    assert_eq!(m.region_names(), ["a", "b"]);
}

/// A large box (67³ ≈ 3.0e5 nodes) generates and validates completely.
///
/// This test used to assert a wall-clock limit (< 1 s per box). Timing asserts fail on a
/// loaded or slow machine (two cores shared with other builds) and pass on a fast one however
/// the code scales, so there is none here. What the limit protected — that `Mesh::new`'s
/// boundary check does not key every cell facet of a large generated mesh — is checked
/// deterministically, by counting, in the unit test
/// `topology::tests::boundary_check_keys_only_boundary_facets`. Here: the result is right.
#[test]
fn large_boxes_generate() {
    let n = 66;
    for kind in [CellKind::Hex8, CellKind::Tet4] {
        let m = box_mesh([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], n, n, n, kind).unwrap();
        let (per_cell, per_square) = if kind == CellKind::Hex8 {
            (1, 1)
        } else {
            (6, 2)
        };
        assert_eq!(m.num_nodes(), (n + 1).pow(3));
        assert!(m.num_nodes() >= 300_000);
        assert_eq!(m.num_cells(), per_cell * n.pow(3));
        assert_eq!(m.boundary_names(), mesh::generate::BOX_TAGS);
        for b in &m.boundaries {
            assert_eq!(
                b.num_facets(kind),
                per_square * n * n,
                "{kind:?} {}",
                b.name
            );
            assert!(close(m.boundary_measure(&b.name).unwrap(), 1.0, 1e-12));
        }
        assert!((0..m.num_cells()).all(|c| m.cell_volume(c) > 0.0));
        // Summing ~10⁶ cell volumes: round-off ~ cells × ε.
        assert!(
            close(m.total_volume(), 1.0, 1e-10),
            "{kind:?}: {}",
            m.total_volume()
        );
    }
}

#[test]
fn graded_quarter_annuli_place_their_circles_as_asked_and_stay_exact_on_the_boundary() {
    use mesh::generate::{quarter_annulus_graded, RadialSpacing};
    let (ri, ro, n) = (0.1, 1.0, 8);
    let radii = |spacing: RadialSpacing| {
        let m = quarter_annulus_graded(ri, ro, n, 4, CellKind::Quad4, spacing).unwrap();
        // nodes (i, 0) lie on the x axis at the circle radii
        (0..=n).map(|i| m.point(i)[0]).collect::<Vec<f64>>()
    };
    let log = radii(RadialSpacing::Logarithmic);
    for w in log.windows(2) {
        assert!(
            close(w[1] / w[0], (ro / ri).powf(1.0 / n as f64), 1e-13),
            "{log:?}"
        );
    }
    let geo = radii(RadialSpacing::Geometric { ratio: 4.0 });
    let h: Vec<f64> = geo.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(close(h[n - 1] / h[0], 4.0, 1e-12), "{h:?}");
    for w in h.windows(2) {
        assert!(close(w[1] / w[0], 4f64.powf(1.0 / (n - 1) as f64), 1e-12));
    }
    assert!(close(h.iter().sum::<f64>(), ro - ri, 1e-14));
    let uni = radii(RadialSpacing::Geometric { ratio: 1.0 });
    assert_eq!(uni, radii(RadialSpacing::Uniform));
    for spacing in [
        RadialSpacing::Logarithmic,
        RadialSpacing::Geometric { ratio: 0.25 },
    ] {
        for kind in [CellKind::Tri3, CellKind::Quad4] {
            let m = quarter_annulus_graded(ri, ro, n, 16, kind, spacing).unwrap();
            for &k in &m.boundary_nodes("inner").unwrap() {
                let p = m.point(k as usize);
                assert!((p[0].hypot(p[1]) - ri).abs() < 1e-15);
            }
            for &k in &m.boundary_nodes("outer").unwrap() {
                let p = m.point(k as usize);
                assert!((p[0].hypot(p[1]) - ro).abs() < 1e-15);
            }
            assert!(close(m.boundary_measure("bottom").unwrap(), ro - ri, 1e-14));
            let exact = PI / 4.0 * (ro * ro - ri * ri);
            assert!((m.total_volume() - exact).abs() < 2e-2 * exact);
            common::check_outward(&m);
        }
    }
    // Spec keys reach the generator: the logarithmic annulus from TOML has the same nodes.
    let spec: mesh::MeshSpec = toml::from_str(
        "generator = \"quarter_annulus\"\ncell = \"quad4\"\nr_inner = 0.1\nr_outer = 1.0\nn_radial = 8\nn_angular = 4\nradial_grading = \"logarithmic\"\n",
    )
    .unwrap();
    let m = spec.generate().unwrap();
    assert_eq!((0..=n).map(|i| m.point(i)[0]).collect::<Vec<_>>(), log);
}
