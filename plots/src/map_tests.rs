//! Tests of `map`.

use super::*;
use crate::test_util::{load_png, test_dir};
use proto::CellBlock;

/// A regular lattice of `nx` x `ny` particles of spacing `h` (and `nz` layers in 3D).
fn lattice(nx: usize, ny: usize, nz: usize, h: f64) -> ParticleGeometry {
    let dim: i32 = if nz > 1 { 3 } else { 2 };
    let mut positions = Vec::new();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                positions.push((i as f64 + 0.5) * h);
                positions.push((j as f64 + 0.5) * h);
                if dim == 3 {
                    positions.push((k as f64 + 0.5) * h);
                }
            }
        }
    }
    let n = nx * ny * nz;
    ParticleGeometry {
        dim: dim as u32,
        positions,
        volumes: vec![h.powi(dim); n],
        block_ids: vec![0; n],
        block_names: vec!["rock".into()],
    }
}

/// A structured mesh of [0, lx] x [0, ly], `nx` x `ny` cells (quad4, or tri3 halves).
fn grid_mesh(nx: usize, ny: usize, lx: f64, ly: f64, triangles: bool) -> MeshGeometry {
    let mut points = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            points.push(lx * i as f64 / nx as f64);
            points.push(ly * j as f64 / ny as f64);
        }
    }
    let node = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut cells = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let q = [
                node(i, j),
                node(i + 1, j),
                node(i + 1, j + 1),
                node(i, j + 1),
            ];
            if triangles {
                cells.extend([q[0], q[1], q[2], q[0], q[2], q[3]]);
            } else {
                cells.extend(q);
            }
        }
    }
    let (kind, per) = if triangles {
        (CellKind::Tri3, 3)
    } else {
        (CellKind::Quad4, 4)
    };
    let ncells = cells.len() / per;
    MeshGeometry {
        dim: 2,
        points,
        blocks: vec![CellBlock {
            kind,
            cells,
            regions: vec![0; ncells],
        }],
        region_names: vec!["domain".into()],
        boundaries: vec![],
    }
}

/// A structured hex8 mesh of the unit cube, `n`³ cells.
fn cube_mesh(n: usize) -> MeshGeometry {
    let mut points = Vec::new();
    for k in 0..=n {
        for j in 0..=n {
            for i in 0..=n {
                points.extend([i as f64, j as f64, k as f64].map(|c| c / n as f64));
            }
        }
    }
    let v = |i: usize, j: usize, k: usize| (k * (n + 1) * (n + 1) + j * (n + 1) + i) as u32;
    let mut cells = Vec::new();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                cells.extend([
                    v(i, j, k),
                    v(i + 1, j, k),
                    v(i + 1, j + 1, k),
                    v(i, j + 1, k),
                    v(i, j, k + 1),
                    v(i + 1, j, k + 1),
                    v(i + 1, j + 1, k + 1),
                    v(i, j + 1, k + 1),
                ]);
            }
        }
    }
    MeshGeometry {
        dim: 3,
        points,
        blocks: vec![CellBlock {
            kind: CellKind::Hex8,
            regions: vec![0; n * n * n],
            cells,
        }],
        region_names: vec!["domain".into()],
        boundaries: vec![],
    }
}

fn pixel(img: &image::RgbImage, (x, y): (u32, u32)) -> RGBColor {
    let p = img.get_pixel(x, y).0;
    RGBColor(p[0], p[1], p[2])
}

fn assert_png(path: &Path, figure: (u32, u32)) -> image::RgbImage {
    assert!(path.exists(), "{} missing", path.display());
    let img = load_png(path);
    assert_eq!(img.dimensions(), figure);
    img
}

#[test]
fn particle_halves_have_different_colours() {
    let dir = test_dir("particle_halves");
    let g = lattice(40, 20, 1, 0.05);
    let values: Vec<f64> = g
        .positions
        .chunks(2)
        .map(|p| if p[0] < 1.0 { 0.0 } else { 1.0 })
        .collect();
    let path = dir.join("damage.png");
    let frame = particle_frame(&g, &values, None, "damage", "-", &path).unwrap();
    let expected = layout(Some([0.0, 2.0, 0.0, 1.0])).figure;
    let img = assert_png(&path, expected);
    let left = pixel(&img, frame.to_pixel(0.5, 0.5));
    let right = pixel(&img, frame.to_pixel(1.5, 0.5));
    assert_eq!(left, viridis(0.0));
    assert_eq!(right, viridis(1.0));
    // Equal scales: as many pixels per metre in x as in y.
    let w = (frame.px.0.end - frame.px.0.start) as f64;
    let h = (frame.px.1.end - frame.px.1.start) as f64;
    let (sx, sy) = (w / (frame.x.1 - frame.x.0), h / (frame.y.1 - frame.y.0));
    assert!((sx / sy - 1.0).abs() < 0.01, "{sx} vs {sy} px/m");
    assert!(w > 1.8 * h, "{w} x {h}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn particle_map_deformed_and_3d() {
    let dir = test_dir("particle_3d");
    let g = lattice(10, 10, 4, 0.1);
    let n = 400;
    // Damage equal to the layer index: the top layer (1.0) must show from above.
    let values: Vec<f64> = g.positions.chunks(3).map(|p| p[2]).collect();
    let u: Vec<f64> = g
        .positions
        .chunks(3)
        .flat_map(|p| [1e-4 * p[0], 0.0, 0.0])
        .collect();
    assert_eq!(values.len(), n);
    let path = dir.join("damage3d.png");
    let frame = particle_frame(&g, &values, Some(&u), "damage", "-", &path).unwrap();
    let img = load_png(&path);
    let top = viridis(1.0);
    assert_eq!(pixel(&img, frame.to_pixel(0.5, 0.5)), top);
    // max |u| = 1e-4 * 0.95, domain 0.9: factor = 0.05 * 0.9 / 0.95e-4.
    let factor = displacement_factor(0.95e-4, 0.9);
    assert!((factor - 473.684).abs() < 1e-2, "{factor}");
    assert_eq!(displacement_factor(0.0, 1.0), 0.0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn length_mismatch_names_both_numbers() {
    let g = lattice(4, 3, 1, 1.0);
    let path = Path::new("/nonexistent/damage.png");
    let msg = particle_map(&g, &[0.0; 11], None, "d", "-", path)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("11") && msg.contains("12") && msg.contains("damage.png"),
        "{msg}"
    );
    let msg = particle_map(&g, &[0.0; 12], Some(&[0.0; 12]), "d", "-", path)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("12 values") && msg.contains("24"), "{msg}");
    let m = grid_mesh(2, 2, 1.0, 1.0, false);
    let msg = mesh_map(&m, &[0.0; 8], "p", "Pa", path)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("8 values") && msg.contains("9 nodes"), "{msg}");
}

#[test]
fn bad_mesh_is_refused() {
    let mut m = grid_mesh(1, 1, 1.0, 1.0, false);
    m.blocks[0].cells[2] = 17;
    let err = mesh_map(&m, &[0.0; 4], "p", "Pa", Path::new("m.png")).unwrap_err();
    assert!(matches!(err, PlotError::Geometry { .. }), "{err:?}");
    assert!(err.to_string().contains("17"), "{err}");
}

#[test]
fn mesh_halves_have_different_colours() {
    for triangles in [false, true] {
        let dir = test_dir(&format!("mesh_halves_{triangles}"));
        let m = grid_mesh(8, 4, 2.0, 1.0, triangles);
        let values: Vec<f64> = m
            .points
            .chunks(2)
            .map(|p| {
                if p[0] < 1.0 {
                    0.0
                } else if p[0] > 1.0 {
                    1.0
                } else {
                    0.5
                }
            })
            .collect();
        let path = dir.join("pressure.png");
        let frame = mesh_frame(&m, &values, "pressure", "Pa", &path).unwrap();
        let img = assert_png(&path, layout(Some([0.0, 2.0, 0.0, 1.0])).figure);
        // Sample inside cells, away from their edges and diagonals.
        let left = pixel(&img, frame.to_pixel(0.3, 0.7));
        let right = pixel(&img, frame.to_pixel(1.7, 0.3));
        assert_eq!(left, viridis(0.0), "triangles: {triangles}");
        assert_eq!(right, viridis(1.0), "triangles: {triangles}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn mesh_3d_shows_the_top() {
    let dir = test_dir("mesh_3d");
    let m = cube_mesh(6);
    let values: Vec<f64> = m.points.chunks(3).map(|p| p[2]).collect();
    assert_eq!(boundary_nodes(&m).len(), 7 * 7 * 7 - 5 * 5 * 5);
    let path = dir.join("p3d.png");
    let frame = mesh_frame(&m, &values, "pressure", "Pa", &path).unwrap();
    let img = load_png(&path);
    assert_eq!(pixel(&img, frame.to_pixel(0.5, 0.5)), viridis(1.0));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn constant_and_nan_fields_draw() {
    let dir = test_dir("constant_field");
    let g = lattice(5, 5, 1, 1.0);
    let path = dir.join("const.png");
    let frame = particle_frame(&g, &[3.0; 25], None, "c", "K", &path).unwrap();
    let img = load_png(&path);
    // A constant field shows in the middle of the colour map.
    let mid = ColourRange::of(&[3.0]).colour(3.0);
    assert_eq!(pixel(&img, frame.to_pixel(2.5, 2.5)), mid);
    let v = viridis(0.5);
    assert!((mid.0 as i32 - v.0 as i32).abs() <= 1 && (mid.1 as i32 - v.1 as i32).abs() <= 1);
    let mut v = vec![f64::NAN; 25];
    v[0] = 1.0;
    let path = dir.join("nan.png");
    let frame = particle_frame(&g, &v, None, "n", "K", &path).unwrap();
    let img = load_png(&path);
    assert_eq!(pixel(&img, frame.to_pixel(2.5, 2.5)), crate::NAN_COLOUR);
    std::fs::remove_dir_all(&dir).unwrap();
}
