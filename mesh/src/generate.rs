//! Structured mesh generators. Every generator tags its boundaries and sets cell regions
//! (`"domain"` unless stated otherwise), and validates its parameters
//! ([`MeshError::InvalidParameter`] names the offending one).

use std::f64::consts::{FRAC_PI_2, PI};

use crate::{Boundary, CellKind, Mesh, MeshError};
use serde::{Deserialize, Serialize};

/// One layer of a layered mesh: a named region of `thickness` m meshed with `cells` cells
/// across its thickness.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// Region name of the layer's cells.
    pub name: String,
    /// Thickness, m (> 0).
    pub thickness: f64,
    /// Cells across the thickness (≥ 1).
    pub cells: usize,
}

impl Layer {
    /// Convenience constructor.
    pub fn new(name: &str, thickness: f64, cells: usize) -> Layer {
        Layer {
            name: name.to_string(),
            thickness,
            cells,
        }
    }
}

fn bad<T>(name: &'static str, reason: impl Into<String>) -> Result<T, MeshError> {
    Err(MeshError::InvalidParameter {
        name,
        reason: reason.into(),
    })
}

fn check_range(name: &'static str, r: [f64; 2]) -> Result<(), MeshError> {
    if !(r[0].is_finite() && r[1].is_finite()) {
        return bad(name, format!("bounds {r:?} must be finite"));
    }
    if !(r[1] > r[0]) {
        return bad(
            name,
            format!("upper bound {} must exceed lower bound {}", r[1], r[0]),
        );
    }
    Ok(())
}

fn check_count(name: &'static str, n: usize) -> Result<(), MeshError> {
    if n == 0 {
        return bad(name, "must be at least 1");
    }
    Ok(())
}

fn check_positive(name: &'static str, v: f64) -> Result<(), MeshError> {
    if !(v.is_finite() && v > 0.0) {
        return bad(name, format!("{v} must be positive and finite"));
    }
    Ok(())
}

fn check_nodes(name: &'static str, counts: &[usize]) -> Result<usize, MeshError> {
    counts
        .iter()
        .try_fold(1usize, |acc, &n| acc.checked_mul(n))
        .filter(|&n| u32::try_from(n).is_ok())
        .map_or_else(
            || bad(name, format!("{counts:?} nodes: more than u32 can index")),
            Ok,
        )
}

/// `n + 1` uniformly spaced values from `a` to `b`, the last exactly `b`.
fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| {
            if i == n {
                b
            } else {
                a + (b - a) * (i as f64 / n as f64)
            }
        })
        .collect()
}

/// Node coordinates across stacked layers from `x0`, and the layer index of each cell row.
/// Node coordinates, layer index per cell row, layer names.
type LayerCoords = (Vec<f64>, Vec<u32>, Vec<String>);

fn layer_coords(x0: f64, layers: &[Layer]) -> Result<LayerCoords, MeshError> {
    if !x0.is_finite() {
        return bad("layers", format!("origin {x0} must be finite"));
    }
    if layers.is_empty() {
        return bad("layers", "at least one layer is needed");
    }
    let mut coords = vec![x0];
    let mut row_layer = Vec::new();
    let mut names: Vec<String> = Vec::new();
    let mut base = x0;
    for (l, layer) in layers.iter().enumerate() {
        if !(layer.thickness.is_finite() && layer.thickness > 0.0) {
            return bad(
                "layers",
                format!(
                    "layer `{}` thickness {} must be positive",
                    layer.name, layer.thickness
                ),
            );
        }
        if layer.cells == 0 {
            return bad(
                "layers",
                format!("layer `{}` needs at least 1 cell", layer.name),
            );
        }
        if names.contains(&layer.name) {
            return bad(
                "layers",
                format!("layer name `{}` is used twice", layer.name),
            );
        }
        names.push(layer.name.clone());
        let top = base + layer.thickness;
        coords.extend_from_slice(&linspace(base, top, layer.cells)[1..]);
        row_layer.extend(std::iter::repeat_n(l as u32, layer.cells));
        base = top;
    }
    Ok((coords, row_layer, names))
}

type Parts = (Vec<f64>, Vec<u32>, Vec<Boundary>);

/// Tensor-product 2D grid on node coordinates `xs × ys` (see [`rectangle`] for numbering).
fn grid_2d(xs: &[f64], ys: &[f64], kind: CellKind) -> Parts {
    let (nx, ny) = (xs.len() - 1, ys.len() - 1);
    let mut points = Vec::with_capacity(2 * xs.len() * ys.len());
    for &y in ys {
        for &x in xs {
            points.push(x);
            points.push(y);
        }
    }
    // Fits in u32: checked by the callers.
    let id = |i: usize, j: usize| (i + j * (nx + 1)) as u32;
    let mut cells = Vec::with_capacity(nx * ny * 6);
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            match kind {
                CellKind::Quad4 => cells.extend_from_slice(&[a, b, c, d]),
                _ => cells.extend_from_slice(&[a, b, c, a, c, d]),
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
    let b = |name: &str, facets| Boundary {
        name: name.into(),
        facets,
    };
    let boundaries = vec![
        b("left", left),
        b("right", right),
        b("bottom", bottom),
        b("top", top),
    ];
    (points, cells, boundaries)
}

fn check_2d_kind(kind: CellKind) -> Result<(), MeshError> {
    if kind.dim() != 2 {
        return bad("kind", format!("{kind:?} is not a 2D cell"));
    }
    Ok(())
}

/// Structured mesh of the rectangle `[x0, x1] × [y0, y1]` with `nx × ny` quadrilaterals.
///
/// Nodes are numbered row by row, `i + j (nx + 1)` with `i` along x. `Quad4` cells are
/// `(i,j), (i+1,j), (i+1,j+1), (i,j+1)`. `Tri3` splits every quadrilateral along the same
/// diagonal, lower-left to upper-right (not alternated), into `(i,j), (i+1,j), (i+1,j+1)` and
/// `(i,j), (i+1,j+1), (i,j+1)`; cell `2q` and `2q + 1` come from quadrilateral `q`.
///
/// Boundary tags `"left"`, `"right"`, `"bottom"`, `"top"`, facets oriented counter-clockwise
/// around the domain (domain on the left). One region, `"domain"`.
pub fn rectangle(
    x: [f64; 2],
    y: [f64; 2],
    nx: usize,
    ny: usize,
    kind: CellKind,
) -> Result<Mesh, MeshError> {
    check_2d_kind(kind)?;
    check_range("x", x)?;
    check_range("y", y)?;
    check_count("nx", nx)?;
    check_count("ny", ny)?;
    check_nodes("nx", &[nx + 1, ny + 1])?;
    let (p, c, b) = grid_2d(&linspace(x[0], x[1], nx), &linspace(y[0], y[1], ny), kind);
    Mesh::new(2, kind, p, c, b)
}

/// Boundary tags created by [`rectangle`] and [`layered_rectangle`].
pub const RECTANGLE_TAGS: [&str; 4] = ["left", "right", "bottom", "top"];

/// Rectangle `[x0, x1] × [y0, y0 + Σ thickness]` of layers stacked upward in y, `nx` cells
/// along x. Numbering and boundaries as [`rectangle`]; regions are the layer names, in order
/// (region id = layer index). Layer interfaces lie exactly at the cumulative thicknesses.
pub fn layered_rectangle(
    x: [f64; 2],
    y0: f64,
    nx: usize,
    layers: &[Layer],
    kind: CellKind,
) -> Result<Mesh, MeshError> {
    check_2d_kind(kind)?;
    check_range("x", x)?;
    check_count("nx", nx)?;
    let (ys, row_layer, names) = layer_coords(y0, layers)?;
    check_nodes("layers", &[nx + 1, ys.len()])?;
    let (p, c, b) = grid_2d(&linspace(x[0], x[1], nx), &ys, kind);
    let per_row = nx * if kind == CellKind::Tri3 { 2 } else { 1 };
    let regions = (0..per_row * row_layer.len())
        .map(|c| row_layer[c / per_row])
        .collect();
    Mesh::new(2, kind, p, c, b)?.with_regions(regions, names)
}

/// Boundary tags created by [`box_mesh`] and [`layered_box`].
pub const BOX_TAGS: [&str; 6] = ["left", "right", "front", "back", "bottom", "top"];

/// Tensor-product 3D grid on `xs × ys × zs`; returns the mesh parts.
fn grid_3d(xs: &[f64], ys: &[f64], zs: &[f64], kind: CellKind) -> Parts {
    let (nx, ny, nz) = (xs.len() - 1, ys.len() - 1, zs.len() - 1);
    let (sx, sxy) = (nx + 1, (nx + 1) * (ny + 1));
    let mut points = Vec::with_capacity(3 * sxy * (nz + 1));
    for &z in zs {
        for &y in ys {
            for &x in xs {
                points.extend_from_slice(&[x, y, z]);
            }
        }
    }
    let id = |i: usize, j: usize, k: usize| (i + sx * j + sxy * k) as u32;
    // Kuhn (Freudenthal) split: 6 tets along the diagonal (0,0,0)–(1,1,1), one per axis
    // permutation; odd permutations get two nodes swapped for a positive volume.
    const PERMS: [([usize; 3], bool); 6] = [
        ([0, 1, 2], true),
        ([1, 2, 0], true),
        ([2, 0, 1], true),
        ([0, 2, 1], false),
        ([2, 1, 0], false),
        ([1, 0, 2], false),
    ];
    let cpc = if kind == CellKind::Hex8 { 8 } else { 24 };
    let mut cells = Vec::with_capacity(nx * ny * nz * cpc);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let c = |a: usize, b: usize, d: usize| id(i + a, j + b, k + d);
                if kind == CellKind::Hex8 {
                    cells.extend_from_slice(&[
                        c(0, 0, 0),
                        c(1, 0, 0),
                        c(1, 1, 0),
                        c(0, 1, 0),
                        c(0, 0, 1),
                        c(1, 0, 1),
                        c(1, 1, 1),
                        c(0, 1, 1),
                    ]);
                } else {
                    for (perm, even) in PERMS {
                        let mut o = [0usize; 3];
                        let v0 = c(0, 0, 0);
                        o[perm[0]] = 1;
                        let v1 = c(o[0], o[1], o[2]);
                        o[perm[1]] = 1;
                        let v2 = c(o[0], o[1], o[2]);
                        let v3 = c(1, 1, 1);
                        if even {
                            cells.extend_from_slice(&[v0, v1, v2, v3]);
                        } else {
                            cells.extend_from_slice(&[v0, v2, v1, v3]);
                        }
                    }
                }
            }
        }
    }
    // Boundary facets: the outward-oriented local facets of the cells next to each side
    // whose nodes all lie on that side.
    let npc = kind.nodes_per_cell();
    let cells_per_cube = cpc / npc;
    let ijk = |n: u32| {
        let n = n as usize;
        [n % sx, (n / sx) % (ny + 1), n / sxy]
    };
    let n_max = [nx, ny, nz];
    let mut boundaries = Vec::with_capacity(6);
    for (s, name) in BOX_TAGS.iter().enumerate() {
        let axis = s / 2;
        let level = if s % 2 == 0 { 0 } else { n_max[axis] };
        let cube_level = if s % 2 == 0 { 0 } else { n_max[axis] - 1 };
        let mut facets = Vec::new();
        let (ra, rb) = match axis {
            0 => (ny, nz),
            1 => (nx, nz),
            _ => (nx, ny),
        };
        for b in 0..rb {
            for a in 0..ra {
                let (i, j, k) = match axis {
                    0 => (cube_level, a, b),
                    1 => (a, cube_level, b),
                    _ => (a, b, cube_level),
                };
                let q = i + nx * (j + ny * k);
                for cell in q * cells_per_cube..(q + 1) * cells_per_cube {
                    let nodes = &cells[cell * npc..(cell + 1) * npc];
                    for lf in kind.local_facets() {
                        if lf.iter().all(|&l| ijk(nodes[l])[axis] == level) {
                            facets.extend(lf.iter().map(|&l| nodes[l]));
                        }
                    }
                }
            }
        }
        boundaries.push(Boundary {
            name: name.to_string(),
            facets,
        });
    }
    (points, cells, boundaries)
}

fn check_3d_kind(kind: CellKind) -> Result<(), MeshError> {
    if kind.dim() != 3 {
        return bad("kind", format!("{kind:?} is not a 3D cell"));
    }
    Ok(())
}

/// Structured mesh of the box `[x0,x1] × [y0,y1] × [z0,z1]` with `nx × ny × nz` hexahedra
/// (`Hex8`) or 6 tetrahedra per hexahedron (`Tet4`, Kuhn/Freudenthal split along the
/// diagonal from the cube's lowest to its highest corner: conforming across cells).
///
/// Nodes are numbered `i + (nx+1) (j + (ny+1) k)`; cells cube by cube (x fastest), 6 tets per
/// cube for `Tet4`. Boundaries `"left"` (x0), `"right"` (x1), `"front"` (y0), `"back"`
/// (y1), `"bottom"` (z0), `"top"` (z1), outward oriented. One region, `"domain"`.
pub fn box_mesh(
    x: [f64; 2],
    y: [f64; 2],
    z: [f64; 2],
    nx: usize,
    ny: usize,
    nz: usize,
    kind: CellKind,
) -> Result<Mesh, MeshError> {
    check_3d_kind(kind)?;
    check_range("x", x)?;
    check_range("y", y)?;
    check_range("z", z)?;
    check_count("nx", nx)?;
    check_count("ny", ny)?;
    check_count("nz", nz)?;
    check_nodes("nx", &[nx + 1, ny + 1, nz + 1])?;
    let (p, c, b) = grid_3d(
        &linspace(x[0], x[1], nx),
        &linspace(y[0], y[1], ny),
        &linspace(z[0], z[1], nz),
        kind,
    );
    Mesh::new(3, kind, p, c, b)
}

/// Box `[x0,x1] × [y0,y1] × [z0, z0 + Σ thickness]` of layers stacked upward in z; as
/// [`box_mesh`] otherwise. Regions are the layer names (region id = layer index).
pub fn layered_box(
    x: [f64; 2],
    y: [f64; 2],
    z0: f64,
    nx: usize,
    ny: usize,
    layers: &[Layer],
    kind: CellKind,
) -> Result<Mesh, MeshError> {
    check_3d_kind(kind)?;
    check_range("x", x)?;
    check_range("y", y)?;
    check_count("nx", nx)?;
    check_count("ny", ny)?;
    let (zs, row_layer, names) = layer_coords(z0, layers)?;
    check_nodes("layers", &[nx + 1, ny + 1, zs.len()])?;
    let (p, c, b) = grid_3d(
        &linspace(x[0], x[1], nx),
        &linspace(y[0], y[1], ny),
        &zs,
        kind,
    );
    let per_level = nx * ny * if kind == CellKind::Hex8 { 1 } else { 6 };
    let regions = (0..per_level * row_layer.len())
        .map(|c| row_layer[c / per_level])
        .collect();
    Mesh::new(3, kind, p, c, b)?.with_regions(regions, names)
}

/// Quarter annulus `r_inner ≤ r ≤ r_outer`, `x ≥ 0`, `y ≥ 0` (a borehole's near field by
/// symmetry) with `n_radial × n_angular` cells (`Quad4`, or each split into two `Tri3`).
///
/// Node `(i, j)` (index `i + j (n_radial + 1)`) lies at radius
/// `r_inner + (r_outer − r_inner) i / n_radial` and angle `(π/2) j / n_angular`, exactly on
/// its circle (and exactly on the axes at `j = 0` and `j = n_angular`). Boundaries
/// `"inner"` (r = r_inner), `"outer"`, `"bottom"` (the y = 0 cut), `"left"` (the x = 0 cut),
/// oriented with the domain on the left. One region, `"domain"`.
pub fn quarter_annulus(
    r_inner: f64,
    r_outer: f64,
    n_radial: usize,
    n_angular: usize,
    kind: CellKind,
) -> Result<Mesh, MeshError> {
    quarter_annulus_graded(
        r_inner,
        r_outer,
        n_radial,
        n_angular,
        kind,
        RadialSpacing::Uniform,
    )
}

/// How the node circles of a [`quarter_annulus_graded`] are spaced (the config's
/// `radial_grading` key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RadialGrading {
    /// Equal radial cell sizes.
    Uniform,
    /// Radii in geometric progression, `r_i = r_inner (r_outer/r_inner)^(i/n)`: every cell
    /// has the same radial-to-angular aspect ratio.
    Logarithmic,
    /// Radial cell sizes in geometric progression; needs `radial_ratio`.
    Geometric,
}

/// The radii of the node circles, from [`RadialGrading`] and `radial_ratio`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RadialSpacing {
    Uniform,
    Logarithmic,
    /// Outermost over innermost radial cell size (> 0).
    Geometric {
        ratio: f64,
    },
}

impl RadialSpacing {
    /// From the config keys; an error names the key (`radial_ratio`, `radial_grading`).
    pub fn from_keys(
        grading: Option<RadialGrading>,
        ratio: Option<f64>,
    ) -> Result<RadialSpacing, (&'static str, String)> {
        match (grading.unwrap_or(RadialGrading::Uniform), ratio) {
            (RadialGrading::Geometric, Some(q)) if q.is_finite() && q > 0.0 => {
                Ok(RadialSpacing::Geometric { ratio: q })
            }
            (RadialGrading::Geometric, Some(q)) => Err((
                "radial_ratio",
                format!("must be a positive finite number (got {q})"),
            )),
            (RadialGrading::Geometric, None) => Err((
                "radial_ratio",
                "is required by radial_grading = \"geometric\" (outermost over innermost radial cell size)".into(),
            )),
            (g, Some(_)) => Err((
                "radial_ratio",
                format!("applies to radial_grading = \"geometric\" only, not {g:?}"),
            )),
            (RadialGrading::Uniform, None) => Ok(RadialSpacing::Uniform),
            (RadialGrading::Logarithmic, None) => Ok(RadialSpacing::Logarithmic),
        }
    }

    /// The `n + 1` node radii from `a` to `b` (both exact).
    pub fn radii(self, a: f64, b: f64, n: usize) -> Vec<f64> {
        let mut r = match self {
            RadialSpacing::Uniform => linspace(a, b, n),
            RadialSpacing::Logarithmic => (0..=n)
                .map(|i| a * (b / a).powf(i as f64 / n as f64))
                .collect(),
            RadialSpacing::Geometric { ratio } if n > 1 && ratio != 1.0 => {
                // h_i = h_0 q^i, q^(n-1) = ratio, Σ h_i = b − a.
                let q = ratio.powf(1.0 / (n - 1) as f64);
                let h0 = (b - a) * (q - 1.0) / (q.powi(n as i32) - 1.0);
                let mut r = Vec::with_capacity(n + 1);
                let mut x = a;
                for i in 0..=n {
                    r.push(x);
                    x += h0 * q.powi(i as i32);
                }
                r
            }
            RadialSpacing::Geometric { .. } => linspace(a, b, n),
        };
        r[0] = a;
        r[n] = b;
        r
    }
}

/// [`quarter_annulus`] with node circles spaced by `spacing` (node `(i, j)` at radius
/// `spacing.radii(r_inner, r_outer, n_radial)[i]`).
pub fn quarter_annulus_graded(
    r_inner: f64,
    r_outer: f64,
    n_radial: usize,
    n_angular: usize,
    kind: CellKind,
    spacing: RadialSpacing,
) -> Result<Mesh, MeshError> {
    check_2d_kind(kind)?;
    check_positive("r_inner", r_inner)?;
    check_positive("r_outer", r_outer)?;
    if !(r_inner < r_outer) {
        return bad(
            "r_inner",
            format!("{r_inner} must be less than r_outer {r_outer}"),
        );
    }
    check_count("n_radial", n_radial)?;
    check_count("n_angular", n_angular)?;
    check_nodes("n_radial", &[n_radial + 1, n_angular + 1])?;
    // Mesh the (r, θ) rectangle, then map; (r, θ) → (r cos θ, r sin θ) preserves
    // orientation (Jacobian r > 0), so cells stay counter-clockwise and facets outward.
    let (mut p, c, mut b) = grid_2d(
        &spacing.radii(r_inner, r_outer, n_radial),
        &linspace(0.0, FRAC_PI_2, n_angular),
        kind,
    );
    for (n, xy) in p.chunks_exact_mut(2).enumerate() {
        let j = n / (n_radial + 1);
        let (r, t) = (xy[0], xy[1]);
        let (s, co) = if j == 0 {
            (0.0, 1.0)
        } else if j == n_angular {
            (1.0, 0.0)
        } else {
            t.sin_cos()
        };
        xy[0] = r * co;
        xy[1] = r * s;
    }
    for bd in &mut b {
        bd.name = match bd.name.as_str() {
            "left" => "inner",
            "right" => "outer",
            "bottom" => "bottom",
            _ => "left",
        }
        .to_string();
    }
    Mesh::new(2, kind, p, c, b)
}

/// Boundary tags created by [`quarter_annulus`].
pub const ANNULUS_TAGS: [&str; 4] = ["inner", "outer", "bottom", "left"];

/// `Hex8` mesh of the solid cylinder `x² + y² ≤ radius²`, `0 ≤ z ≤ height`.
///
/// Cross-section: an O-grid. `n_radial` (≥ 2) is the number of cells along a radius on the
/// x axis: a square core of half-width `a = radius · k / n_radial`, `k = n_radial / 2`
/// (rounded down), with `2k × 2k` cells, surrounded by `n_radial − k` ring layers blended
/// linearly from the square's perimeter to the circle; `8k` cells around. Nodes of the
/// outer ring lie exactly on the circle at uniform angles `2π j / (8k)`, the square corners
/// at 45°, so no cell is degenerate. `n_axial` cells along z, uniform; with
/// `top_gap = Some(g)` (0 < g < height) the cells above `z = height − g` (a node layer lies
/// exactly there) form region `"gap"` (the ullage) and those below region `"charge"`,
/// `n_gap = max(1, round(n_axial · g / height))` cells in the gap and the rest (≥ 1, so
/// `n_axial ≥ 2` is required) below. Without a gap one region, `"charge"`.
///
/// Boundaries `"side"`, `"bottom"` (z = 0), `"top"` (z = height), outward oriented.
pub fn cylinder(
    radius: f64,
    height: f64,
    n_radial: usize,
    n_axial: usize,
    top_gap: Option<f64>,
) -> Result<Mesh, MeshError> {
    check_positive("radius", radius)?;
    check_positive("height", height)?;
    if n_radial < 2 {
        return bad(
            "n_radial",
            format!("{n_radial}: the O-grid needs at least 2"),
        );
    }
    check_count("n_axial", n_axial)?;
    let layers = match top_gap {
        None => vec![Layer::new("charge", height, n_axial)],
        Some(g) => {
            check_positive("top_gap", g)?;
            if !(g < height) {
                return bad("top_gap", format!("{g} must be less than height {height}"));
            }
            if n_axial < 2 {
                return bad("n_axial", "must be at least 2 with a top gap");
            }
            let n_gap = ((n_axial as f64 * g / height).round() as usize).clamp(1, n_axial - 1);
            vec![
                Layer::new("charge", height - g, n_axial - n_gap),
                Layer::new("gap", g, n_gap),
            ]
        }
    };
    let (mut zs, row_layer, names) = layer_coords(0.0, &layers)?;
    *zs.last_mut().expect("layers are not empty") = height;

    // 2D cross-section.
    let k = n_radial / 2;
    let ring = n_radial - k;
    let a = radius * k as f64 / n_radial as f64;
    let side = 2 * k + 1;
    let around = 8 * k;
    let core_nodes = side * side;
    let np2 = core_nodes + ring * around;
    check_nodes("n_radial", &[np2, zs.len()])?;
    let core_xy = linspace(-a, a, 2 * k);
    let mut p2 = Vec::with_capacity(2 * np2);
    for q in 0..side {
        for p in 0..side {
            p2.push(core_xy[p]);
            p2.push(core_xy[q]);
        }
    }
    // Core perimeter node of ring position j (counter-clockwise from (a, 0)).
    let perim = |j: usize| -> usize {
        let j = j % around;
        let (p, q) = if j <= k {
            (2 * k, k + j)
        } else if j <= 3 * k {
            (2 * k - (j - k), 2 * k)
        } else if j <= 5 * k {
            (0, 2 * k - (j - 3 * k))
        } else if j <= 7 * k {
            (j - 5 * k, 0)
        } else {
            (2 * k, j - 7 * k)
        };
        p + q * side
    };
    for l in 1..=ring {
        let t = l as f64 / ring as f64;
        for j in 0..around {
            let s = perim(j);
            let (sx, sy) = (p2[2 * s], p2[2 * s + 1]);
            let (sn, cs) = (2.0 * PI * j as f64 / around as f64).sin_cos();
            let (cx, cy) = (radius * cs, radius * sn);
            if l == ring {
                p2.push(cx);
                p2.push(cy);
            } else {
                p2.push(sx + t * (cx - sx));
                p2.push(sy + t * (cy - sy));
            }
        }
    }
    let ring_node = |l: usize, j: usize| -> usize {
        if l == 0 {
            perim(j)
        } else {
            core_nodes + (l - 1) * around + j % around
        }
    };
    let mut quads: Vec<[usize; 4]> = Vec::new();
    for q in 0..2 * k {
        for p in 0..2 * k {
            let n = p + q * side;
            quads.push([n, n + 1, n + 1 + side, n + side]);
        }
    }
    let first_outer = quads.len() + (ring - 1) * around;
    for l in 0..ring {
        for j in 0..around {
            quads.push([
                ring_node(l, j),
                ring_node(l + 1, j),
                ring_node(l + 1, j + 1),
                ring_node(l, j + 1),
            ]);
        }
    }

    // Extrude.
    let nz = zs.len() - 1;
    let mut points = Vec::with_capacity(3 * np2 * zs.len());
    for &z in &zs {
        for xy in p2.chunks_exact(2) {
            points.extend_from_slice(&[xy[0], xy[1], z]);
        }
    }
    let mut cells = Vec::with_capacity(8 * quads.len() * nz);
    let mut regions = Vec::with_capacity(quads.len() * nz);
    for (m, &layer) in row_layer.iter().enumerate() {
        let (lo, hi) = (m * np2, (m + 1) * np2);
        for qd in &quads {
            cells.extend(qd.iter().map(|&n| (n + lo) as u32));
            cells.extend(qd.iter().map(|&n| (n + hi) as u32));
            regions.push(layer);
        }
    }
    let npc = 8;
    let facet = |cell: usize, lf: usize| {
        let nodes = &cells[cell * npc..(cell + 1) * npc];
        CellKind::Hex8.local_facets()[lf]
            .iter()
            .map(|&i| nodes[i])
            .collect::<Vec<_>>()
    };
    let per_level = quads.len();
    let mut side_f = Vec::new();
    let mut bottom = Vec::new();
    let mut top = Vec::new();
    for m in 0..nz {
        for qi in first_outer..per_level {
            side_f.extend(facet(m * per_level + qi, 3));
        }
    }
    for qi in 0..per_level {
        bottom.extend(facet(qi, 0));
        top.extend(facet((nz - 1) * per_level + qi, 1));
    }
    let boundaries = vec![
        Boundary {
            name: "side".into(),
            facets: side_f,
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
    Mesh::new(3, CellKind::Hex8, points, cells, boundaries)?.with_regions(regions, names)
}

/// Boundary tags created by [`cylinder`].
pub const CYLINDER_TAGS: [&str; 3] = ["side", "bottom", "top"];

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
