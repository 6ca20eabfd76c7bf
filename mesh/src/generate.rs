//! Structured mesh generators.

use crate::{Boundary, CellKind, Mesh, MeshError};

/// Structured mesh of the rectangle `[x0, x1] × [y0, y1]` with `nx × ny` quadrilaterals.
///
/// Nodes are numbered row by row, `i + j (nx + 1)` with `i` along x. `Quad4` cells are
/// `(i,j), (i+1,j), (i+1,j+1), (i,j+1)`. `Tri3` splits every quadrilateral along the same
/// diagonal, lower-left to upper-right (not alternated), into `(i,j), (i+1,j), (i+1,j+1)` and
/// `(i,j), (i+1,j+1), (i,j+1)`; cell `2q` and `2q + 1` come from quadrilateral `q`.
///
/// Boundary tags `"left"`, `"right"`, `"bottom"`, `"top"`, facets oriented counter-clockwise
/// around the domain (domain on the left).
pub fn rectangle(
    x: [f64; 2],
    y: [f64; 2],
    nx: usize,
    ny: usize,
    kind: CellKind,
) -> Result<Mesh, MeshError> {
    let bad = |name, reason: String| Err(MeshError::InvalidParameter { name, reason });
    if kind.dim() != 2 {
        return bad("kind", format!("{kind:?} is not a 2D cell"));
    }
    for (name, r) in [("x", x), ("y", y)] {
        if !(r[0].is_finite() && r[1].is_finite()) {
            return bad(name, format!("bounds {r:?} must be finite"));
        }
        if !(r[1] > r[0]) {
            return bad(
                name,
                format!("upper bound {} must exceed lower bound {}", r[1], r[0]),
            );
        }
    }
    for (name, n) in [("nx", nx), ("ny", ny)] {
        if n == 0 {
            return bad(name, "must be at least 1".into());
        }
    }
    let num_nodes = (nx + 1)
        .checked_mul(ny + 1)
        .filter(|&n| u32::try_from(n).is_ok());
    let Some(num_nodes) = num_nodes else {
        return bad(
            "nx",
            format!("{nx} × {ny} cells need more nodes than u32 can index"),
        );
    };
    let mut points = Vec::with_capacity(2 * num_nodes);
    for j in 0..=ny {
        // Interpolate from both ends so the last node lands exactly on the bound.
        let ty = j as f64 / ny as f64;
        let yj = if j == ny {
            y[1]
        } else {
            y[0] + (y[1] - y[0]) * ty
        };
        for i in 0..=nx {
            let tx = i as f64 / nx as f64;
            let xi = if i == nx {
                x[1]
            } else {
                x[0] + (x[1] - x[0]) * tx
            };
            points.push(xi);
            points.push(yj);
        }
    }
    // Fits in u32: checked above.
    let id = |i: usize, j: usize| (i + j * (nx + 1)) as u32;
    let mut cells = Vec::with_capacity(nx * ny * 6);
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            match kind {
                CellKind::Quad4 => cells.extend_from_slice(&[a, b, c, d]),
                CellKind::Tri3 => cells.extend_from_slice(&[a, b, c, a, c, d]),
            }
        }
    }
    let mut bottom = Vec::new();
    let mut top = Vec::new();
    for i in 0..nx {
        bottom.extend_from_slice(&[id(i, 0), id(i + 1, 0)]);
        top.extend_from_slice(&[id(nx - i, ny), id(nx - i - 1, ny)]);
    }
    let mut right = Vec::new();
    let mut left = Vec::new();
    for j in 0..ny {
        right.extend_from_slice(&[id(nx, j), id(nx, j + 1)]);
        left.extend_from_slice(&[id(0, ny - j), id(0, ny - j - 1)]);
    }
    let boundaries = vec![
        Boundary {
            name: "left".into(),
            facets: left,
        },
        Boundary {
            name: "right".into(),
            facets: right,
        },
        Boundary {
            name: "bottom".into(),
            facets: bottom,
        },
        Boundary {
            name: "top".into(),
            facets: top,
        },
    ];
    Mesh::new(2, kind, points, cells, boundaries)
}

/// Boundary tags created by [`rectangle`].
pub const RECTANGLE_TAGS: [&str; 4] = ["left", "right", "bottom", "top"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_counts_tags_and_areas() {
        for kind in [CellKind::Tri3, CellKind::Quad4] {
            let m = rectangle([1.0, 3.0], [-1.0, 0.5], 4, 3, kind).unwrap();
            assert_eq!(m.num_nodes(), 20);
            assert_eq!(m.num_cells(), if kind == CellKind::Tri3 { 24 } else { 12 });
            let area: f64 = (0..m.num_cells()).map(|c| m.cell_volume(c)).sum();
            assert!((area - 3.0).abs() < 1e-14);
            assert_eq!(m.boundary_names(), RECTANGLE_TAGS.to_vec());
            let len = |t| m.boundary_measure(t).unwrap();
            assert!((len("bottom") - 2.0).abs() < 1e-14 && (len("top") - 2.0).abs() < 1e-14);
            assert!((len("left") - 1.5).abs() < 1e-14 && (len("right") - 1.5).abs() < 1e-14);
            assert_eq!(m.boundary_nodes("bottom").unwrap(), vec![0, 1, 2, 3, 4]);
            assert_eq!(m.boundary_nodes("left").unwrap(), vec![0, 5, 10, 15]);
            for &n in &m.boundary_nodes("right").unwrap() {
                assert_eq!(m.point(n as usize)[0], 3.0);
            }
            for &n in &m.boundary_nodes("top").unwrap() {
                assert_eq!(m.point(n as usize)[1], 0.5);
            }
            // Orientation: outward normal (t_y, −t_x) points away from the centre.
            for b in &m.boundaries {
                for f in b.facets.chunks_exact(2) {
                    let (p, q) = (m.point(f[0] as usize), m.point(f[1] as usize));
                    let n = [q[1] - p[1], -(q[0] - p[0])];
                    let mid = [0.5 * (p[0] + q[0]) - 2.0, 0.5 * (p[1] + q[1]) + 0.25];
                    assert!(n[0] * mid[0] + n[1] * mid[1] > 0.0, "{}", b.name);
                }
            }
            assert!(m.boundary("nope").is_none());
        }
    }

    #[test]
    fn rectangle_rejects_bad_parameters() {
        let e = rectangle([0.0, 1.0], [0.0, 1.0], 0, 1, CellKind::Quad4).unwrap_err();
        assert!(matches!(e, MeshError::InvalidParameter { name: "nx", .. }));
        let e = rectangle([1.0, 1.0], [0.0, 1.0], 1, 1, CellKind::Quad4).unwrap_err();
        assert!(matches!(e, MeshError::InvalidParameter { name: "x", .. }));
        let e = rectangle([0.0, 1.0], [0.0, f64::NAN], 1, 1, CellKind::Tri3).unwrap_err();
        assert!(matches!(e, MeshError::InvalidParameter { name: "y", .. }));
    }
}
