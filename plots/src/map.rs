//! Maps of a scalar field: per particle ([`particle_map`]) or per FE node ([`mesh_map`]).

use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use proto::{CellKind, MeshGeometry, ParticleGeometry};

use crate::{
    constant_safe, draw_err, finite_min_max, prepare_output, short_number, tick_label, viridis,
    PlotError,
};

/// Height of the title band, pixels.
const TITLE_H: u32 = 50;
/// Margin around the map's chart, pixels.
const MARGIN: u32 = 10;
/// Height of the x label area (ticks and `x [m]`), pixels.
const X_LABELS: u32 = 45;
/// Width of the y label area, pixels.
const Y_LABELS: u32 = 80;
/// Width of the colour bar column, pixels.
const BAR_W: u32 = 140;
/// The map's plotting area is at most this wide and this high, pixels.
const MAX_PLOT: (f64, f64) = (720.0, 620.0);

/// Where the data landed in the image (for the tests to read pixels back).
#[cfg_attr(not(test), allow(dead_code))]
#[derive(Debug, Clone)]
struct Frame {
    /// Pixel rectangle of the plotting area.
    px: (Range<i32>, Range<i32>),
    /// Data ranges it shows.
    x: (f64, f64),
    y: (f64, f64),
}

impl Frame {
    #[cfg(test)]
    fn to_pixel(&self, x: f64, y: f64) -> (u32, u32) {
        let fx = (x - self.x.0) / (self.x.1 - self.x.0);
        let fy = (y - self.y.0) / (self.y.1 - self.y.0);
        let px = self.px.0.start as f64 + fx * (self.px.0.end - self.px.0.start) as f64;
        let py = self.px.1.end as f64 - fy * (self.px.1.end - self.px.1.start) as f64;
        (px.round() as u32, py.round() as u32)
    }
}

/// What a map draws, in data coordinates, in drawing order.
#[derive(Default)]
struct Shapes {
    /// Axis-aligned squares: centre, half side, colour.
    squares: Vec<((f64, f64), f64, RGBColor)>,
    /// Filled polygons.
    polygons: Vec<(Vec<(f64, f64)>, RGBColor)>,
    /// Cell outlines (closed polylines), drawn over the fill.
    outlines: Vec<Vec<(f64, f64)>>,
}

/// The colour range of a field: min and max of its finite values (a constant field gets a
/// range around its value, so it shows in the middle colour).
struct ColourRange {
    /// Finite data min and max, `None` if there are no finite values.
    data: Option<(f64, f64)>,
    lo: f64,
    hi: f64,
}

impl ColourRange {
    fn of(values: &[f64]) -> Self {
        let data = finite_min_max(values.iter().copied());
        let (lo, hi) = data.map_or((0.0, 1.0), |(lo, hi)| constant_safe(lo, hi));
        Self { data, lo, hi }
    }

    fn colour(&self, v: f64) -> RGBColor {
        viridis((v - self.lo) / (self.hi - self.lo))
    }
}

fn length_error(
    path: &Path,
    what: &'static str,
    got: usize,
    entities: usize,
    entity_name: &'static str,
    per_entity: usize,
) -> PlotError {
    PlotError::Length {
        path: path.to_path_buf(),
        what,
        got,
        expected: entities * per_entity,
        entities,
        entity_name,
        per_entity,
    }
}

fn check_dim(dim: u32, coords: usize, path: &Path, what: &str) -> Result<usize, PlotError> {
    let geometry_err = |reason: String| PlotError::Geometry {
        path: path.to_path_buf(),
        reason,
    };
    if dim != 2 && dim != 3 {
        return Err(geometry_err(format!(
            "dimension {dim} (only 2 and 3 are drawn)"
        )));
    }
    if !coords.is_multiple_of(dim as usize) {
        return Err(geometry_err(format!(
            "{coords} {what} coordinates are not a multiple of the dimension {dim}"
        )));
    }
    Ok(dim as usize)
}

/// Draws a map of a per-particle scalar: each particle is a square of its own size (the
/// side is `volume^(1/dim)`, the particle spacing of a regular lattice) at its position,
/// coloured by its value with the viridis colour map (grey for a non-finite value), with a
/// colour bar labelled with `unit` and the field's min and max.
///
/// With `displacement` (`dim` components per particle) the particles are drawn at
/// `position + factor * displacement`, the factor chosen so that the largest displacement
/// (vector norm over all components) is 5% of the domain size (the larger of its x and y
/// extents); the title says the factor.
///
/// In 3D the particles are projected onto the x-y plane and drawn in increasing z order
/// (of the drawn position), so the map shows the top layer (largest z) as seen from +z.
///
/// `path` must end in `.png`; its directory is created if missing.
pub fn particle_map(
    geometry: &ParticleGeometry,
    values: &[f64],
    displacement: Option<&[f64]>,
    title: &str,
    unit: &str,
    path: &Path,
) -> Result<(), PlotError> {
    particle_frame(geometry, values, displacement, title, unit, path).map(|_| ())
}

fn particle_frame(
    geometry: &ParticleGeometry,
    values: &[f64],
    displacement: Option<&[f64]>,
    title: &str,
    unit: &str,
    path: &Path,
) -> Result<Frame, PlotError> {
    let pos = &geometry.positions;
    let dim = check_dim(geometry.dim, pos.len(), path, "position")?;
    let n = pos.len() / dim;
    if values.len() != n {
        return Err(length_error(
            path,
            "the value array",
            values.len(),
            n,
            "particles",
            1,
        ));
    }
    if let Some(u) = displacement {
        if u.len() != n * dim {
            return Err(length_error(
                path,
                "the displacement array",
                u.len(),
                n,
                "particles",
                dim,
            ));
        }
    }

    let reference_x = finite_min_max((0..n).map(|i| pos[i * dim]));
    let reference_y = finite_min_max((0..n).map(|i| pos[i * dim + 1]));
    let extent = |r: Option<(f64, f64)>| r.map_or(0.0, |(lo, hi)| hi - lo);
    let domain = extent(reference_x).max(extent(reference_y));

    // The magnification of the displacements, and the title that says it.
    let (factor, title) = match displacement {
        None => (0.0, title.to_string()),
        Some(u) => {
            let max_norm = u
                .chunks_exact(dim)
                .filter(|c| c.iter().all(|v| v.is_finite()))
                .map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt())
                .fold(0.0, f64::max);
            let factor = displacement_factor(max_norm, domain);
            let note = if factor > 0.0 {
                format!("displacement ×{}", short_number(factor))
            } else {
                "zero displacement".to_string()
            };
            (factor, format!("{title} ({note})"))
        }
    };

    // Drawn positions and particle sizes.
    let drawn: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let mut p = [0.0; 3];
            p[..dim].copy_from_slice(&pos[i * dim..(i + 1) * dim]);
            if let Some(u) = displacement {
                let ui = &u[i * dim..(i + 1) * dim];
                if ui.iter().all(|v| v.is_finite()) {
                    for (pk, uk) in p.iter_mut().zip(ui) {
                        *pk += factor * uk;
                    }
                }
            }
            p
        })
        .collect();
    let fallback_h = if n > 0 && domain > 0.0 {
        let area = extent(reference_x).max(domain * 1e-3) * extent(reference_y).max(domain * 1e-3);
        (area / n as f64).sqrt()
    } else {
        1.0
    };
    let side = |i: usize| {
        let v = geometry.volumes.get(i).copied().unwrap_or(f64::NAN);
        let h = v.powf(1.0 / dim as f64);
        if h.is_finite() && h > 0.0 {
            h
        } else {
            fallback_h
        }
    };

    let mut order: Vec<usize> = (0..n)
        .filter(|&i| drawn[i][0].is_finite() && drawn[i][1].is_finite())
        .collect();
    if dim == 3 {
        order.sort_by(|&a, &b| drawn[a][2].total_cmp(&drawn[b][2]));
    }
    let bbox = bounding_box(
        order
            .iter()
            .map(|&i| (drawn[i][0], drawn[i][1], 0.5 * side(i))),
    );
    // Half a pixel more on each side, so that neighbours overlap instead of leaving
    // rounding gaps (real gaps, of a pixel or more, still show).
    let overlap = bbox.map_or(0.0, |b| 0.5 / pixels_per_metre(b));
    let colours = ColourRange::of(values);
    let shapes = Shapes {
        squares: order
            .iter()
            .map(|&i| {
                (
                    (drawn[i][0], drawn[i][1]),
                    0.5 * side(i) + overlap,
                    colours.colour(values[i]),
                )
            })
            .collect(),
        ..Shapes::default()
    };
    draw_map(path, &title, unit, bbox, &colours, &shapes)
}

/// The factor that makes a displacement of `max_norm` 5% of `domain` (0 if there is no
/// displacement).
fn displacement_factor(max_norm: f64, domain: f64) -> f64 {
    if max_norm > 0.0 && max_norm.is_finite() {
        let domain = if domain > 0.0 { domain } else { 1.0 };
        0.05 * domain / max_norm
    } else {
        0.0
    }
}

/// Bounding box of squares (centre x, centre y, half side), `None` for none.
fn bounding_box(squares: impl Iterator<Item = (f64, f64, f64)>) -> Option<[f64; 4]> {
    squares.fold(None, |acc, (x, y, h)| {
        let b = [x - h, x + h, y - h, y + h];
        Some(match acc {
            None => b,
            Some(a) => [
                a[0].min(b[0]),
                a[1].max(b[1]),
                a[2].min(b[2]),
                a[3].max(b[3]),
            ],
        })
    })
}

/// Draws a map of a nodal scalar on a finite-element mesh, coloured with the viridis
/// colour map (grey where a value is not finite), with a colour bar labelled with `unit`
/// and the field's min and max.
///
/// In 2D every cell is filled: a tri3 with the linear and a quad4 with the bilinear
/// interpolation of its nodal values, each cell subdivided into up to 8 x 8 pieces of one
/// colour (as many as its size in pixels warrants; a tiny cell is one piece of the colour
/// of its nodes' mean). Cell edges are drawn when the cells are at least 16 pixels wide.
///
/// In 3D the map is a view from +z: the nodes on the mesh boundary (nodes of cell faces
/// that belong to one cell only) are projected onto the x-y plane and drawn as coloured
/// squares about one cell wide, in increasing z order, so the top surface shows.
///
/// `path` must end in `.png`; its directory is created if missing.
pub fn mesh_map(
    geometry: &MeshGeometry,
    nodal_values: &[f64],
    title: &str,
    unit: &str,
    path: &Path,
) -> Result<(), PlotError> {
    mesh_frame(geometry, nodal_values, title, unit, path).map(|_| ())
}

fn mesh_frame(
    geometry: &MeshGeometry,
    values: &[f64],
    title: &str,
    unit: &str,
    path: &Path,
) -> Result<Frame, PlotError> {
    let pts = &geometry.points;
    let dim = check_dim(geometry.dim, pts.len(), path, "point")?;
    let n = pts.len() / dim;
    if values.len() != n {
        return Err(length_error(
            path,
            "the nodal value array",
            values.len(),
            n,
            "nodes",
            1,
        ));
    }
    for (b, block) in geometry.blocks.iter().enumerate() {
        let npc = block.kind.nodes_per_cell();
        let geometry_err = |reason: String| PlotError::Geometry {
            path: path.to_path_buf(),
            reason: format!("block {b} ({}): {reason}", block.kind.name()),
        };
        if block.kind.dim() != dim {
            return Err(geometry_err(format!(
                "{}D cells in a {dim}D mesh",
                block.kind.dim()
            )));
        }
        if !block.cells.len().is_multiple_of(npc) {
            return Err(geometry_err(format!(
                "{} node indices are not a multiple of {npc} nodes per cell",
                block.cells.len()
            )));
        }
        if let Some(&bad) = block.cells.iter().find(|&&v| v as usize >= n) {
            return Err(geometry_err(format!(
                "node index {bad}, but the mesh has {n} nodes"
            )));
        }
    }
    let xy = |v: u32| (pts[v as usize * dim], pts[v as usize * dim + 1]);
    let colours = ColourRange::of(values);

    // Cell size in the x-y plane (median of the cells' larger bounding-box side).
    let mut sizes: Vec<f64> = geometry
        .blocks
        .iter()
        .flat_map(|b| b.cells.chunks_exact(b.kind.nodes_per_cell()))
        .map(|cell| {
            let bb =
                bounding_box(cell.iter().map(|&v| (xy(v).0, xy(v).1, 0.0))).unwrap_or([0.0; 4]);
            (bb[1] - bb[0]).max(bb[3] - bb[2])
        })
        .filter(|s| s.is_finite() && *s > 0.0)
        .collect();
    sizes.sort_by(f64::total_cmp);
    let all_nodes = bounding_box((0..n as u32).map(|v| (xy(v).0, xy(v).1, 0.0)));
    let cell_size = sizes.get(sizes.len() / 2).copied().unwrap_or_else(|| {
        all_nodes.map_or(1.0, |b| {
            ((b[1] - b[0]).max(b[3] - b[2]) / (n as f64).sqrt().max(1.0)).max(f64::MIN_POSITIVE)
        })
    });

    let mut shapes = Shapes::default();
    let has_cells = geometry.blocks.iter().any(|b| !b.cells.is_empty());
    let bbox;
    if dim == 2 && has_cells {
        bbox = all_nodes;
        let px_per_m = all_nodes.map_or(1.0, pixels_per_metre);
        let cell_px = cell_size * px_per_m;
        let pieces = ((cell_px / 6.0).ceil() as usize).clamp(1, 8);
        for block in &geometry.blocks {
            for cell in block.cells.chunks_exact(block.kind.nodes_per_cell()) {
                let p: Vec<(f64, f64)> = cell.iter().map(|&v| xy(v)).collect();
                let f: Vec<f64> = cell.iter().map(|&v| values[v as usize]).collect();
                match block.kind {
                    CellKind::Tri3 => fill_triangle(&p, &f, pieces, &colours, &mut shapes),
                    _ => fill_quad(&p, &f, pieces, &colours, &mut shapes),
                }
                if cell_px >= 16.0 {
                    shapes.outlines.push(p);
                }
            }
        }
    } else {
        // 3D (or a 2D mesh without cells): boundary nodes as squares, in increasing z.
        let mut nodes: Vec<u32> = if dim == 3 && has_cells {
            boundary_nodes(geometry)
        } else {
            (0..n as u32).collect()
        };
        let z = |v: u32| {
            if dim == 3 {
                pts[v as usize * 3 + 2]
            } else {
                0.0
            }
        };
        nodes.retain(|&v| xy(v).0.is_finite() && xy(v).1.is_finite());
        nodes.sort_by(|&a, &b| z(a).total_cmp(&z(b)));
        bbox = bounding_box(nodes.iter().map(|&v| (xy(v).0, xy(v).1, 0.5 * cell_size)));
        // Half a pixel of overlap against rounding gaps.
        let half = 0.5 * cell_size + bbox.map_or(0.0, |b| 0.5 / pixels_per_metre(b));
        shapes.squares = nodes
            .iter()
            .map(|&v| (xy(v), half, colours.colour(values[v as usize])))
            .collect();
    }
    draw_map(path, title, unit, bbox, &colours, &shapes)
}

/// Nodes of the faces that belong to one cell only (the mesh boundary), sorted.
fn boundary_nodes(geometry: &MeshGeometry) -> Vec<u32> {
    let mut faces: HashMap<Vec<u32>, u32> = HashMap::new();
    for block in &geometry.blocks {
        for cell in block.cells.chunks_exact(block.kind.nodes_per_cell()) {
            for facet in block.kind.local_facets() {
                let mut key: Vec<u32> = facet.iter().map(|&l| cell[l]).collect();
                key.sort_unstable();
                *faces.entry(key).or_insert(0) += 1;
            }
        }
    }
    let mut nodes: Vec<u32> = faces
        .into_iter()
        .filter(|(_, count)| *count == 1)
        .flat_map(|(face, _)| face)
        .collect();
    nodes.sort_unstable();
    nodes.dedup();
    nodes
}

/// A tri3 cell as `pieces`² sub-triangles, each of the colour of the linear interpolant
/// at its centroid.
fn fill_triangle(
    p: &[(f64, f64)],
    f: &[f64],
    pieces: usize,
    colours: &ColourRange,
    shapes: &mut Shapes,
) {
    let m = pieces as f64;
    // The point and value at barycentric grid position (i, j): p0 + i/m (p1-p0) + j/m (p2-p0).
    let at = |i: usize, j: usize| {
        let (s, t) = (i as f64 / m, j as f64 / m);
        let w = [1.0 - s - t, s, t];
        let x = w[0] * p[0].0 + w[1] * p[1].0 + w[2] * p[2].0;
        let y = w[0] * p[0].1 + w[1] * p[1].1 + w[2] * p[2].1;
        ((x, y), w[0] * f[0] + w[1] * f[1] + w[2] * f[2])
    };
    let mut push = |corners: [(usize, usize); 3]| {
        let c: Vec<((f64, f64), f64)> = corners.iter().map(|&(i, j)| at(i, j)).collect();
        let mean = (c[0].1 + c[1].1 + c[2].1) / 3.0;
        shapes
            .polygons
            .push((c.iter().map(|c| c.0).collect(), colours.colour(mean)));
    };
    for j in 0..pieces {
        for i in 0..pieces - j {
            push([(i, j), (i + 1, j), (i, j + 1)]);
            if i + j + 2 <= pieces {
                push([(i + 1, j), (i + 1, j + 1), (i, j + 1)]);
            }
        }
    }
}

/// A quad4 cell as `pieces`² sub-quadrilaterals, each of the colour of the bilinear
/// interpolant at its centre.
fn fill_quad(
    p: &[(f64, f64)],
    f: &[f64],
    pieces: usize,
    colours: &ColourRange,
    shapes: &mut Shapes,
) {
    let m = pieces as f64;
    let weights = |s: f64, t: f64| [(1.0 - s) * (1.0 - t), s * (1.0 - t), s * t, (1.0 - s) * t];
    let point = |s: f64, t: f64| {
        let w = weights(s, t);
        (
            (0..4).map(|k| w[k] * p[k].0).sum::<f64>(),
            (0..4).map(|k| w[k] * p[k].1).sum::<f64>(),
        )
    };
    for j in 0..pieces {
        for i in 0..pieces {
            let (s0, s1) = (i as f64 / m, (i + 1) as f64 / m);
            let (t0, t1) = (j as f64 / m, (j + 1) as f64 / m);
            let w = weights(0.5 * (s0 + s1), 0.5 * (t0 + t1));
            let v: f64 = (0..4).map(|k| w[k] * f[k]).sum();
            shapes.polygons.push((
                vec![point(s0, t0), point(s1, t0), point(s1, t1), point(s0, t1)],
                colours.colour(v),
            ));
        }
    }
}

/// Figure and plotting-area sizes for a data box `[x0, x1, y0, y1]`, and the data ranges
/// (the box padded and widened so that x and y have the same scale).
struct Layout {
    figure: (u32, u32),
    x: (f64, f64),
    y: (f64, f64),
}

fn layout(bbox: Option<[f64; 4]>) -> Layout {
    let [x0, x1, y0, y1] = bbox.unwrap_or([0.0, 1.0, 0.0, 1.0]);
    let l = (x1 - x0).max(y1 - y0);
    let l = if l > 0.0 && l.is_finite() {
        l
    } else {
        let mag = x0.abs().max(y0.abs());
        if mag > 0.0 {
            0.2 * mag
        } else {
            1.0
        }
    };
    let pad = 0.03 * l;
    let (mut dx, mut dy) = (
        (x1 - x0).max(0.05 * l) + 2.0 * pad,
        (y1 - y0).max(0.05 * l) + 2.0 * pad,
    );
    let aspect = (dy / dx).clamp(0.25, 4.0);
    let (mut w, mut h) = (MAX_PLOT.0, MAX_PLOT.0 * aspect);
    if h > MAX_PLOT.1 {
        h = MAX_PLOT.1;
        w = h / aspect;
    }
    let (w, h) = (w.round(), h.round());
    // Same metres per pixel in x and y.
    let scale = (dx / w).max(dy / h);
    dx = scale * w;
    dy = scale * h;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    Layout {
        figure: (
            w as u32 + 2 * MARGIN + Y_LABELS + BAR_W,
            TITLE_H + h as u32 + 2 * MARGIN + X_LABELS,
        ),
        x: (cx - 0.5 * dx, cx + 0.5 * dx),
        y: (cy - 0.5 * dy, cy + 0.5 * dy),
    }
}

/// Pixels per metre of the map of a data box.
fn pixels_per_metre(bbox: [f64; 4]) -> f64 {
    let l = layout(Some(bbox));
    let plot_w = (l.figure.0 - 2 * MARGIN - Y_LABELS - BAR_W) as f64;
    plot_w / (l.x.1 - l.x.0)
}

/// Draws the title, the shapes on x-y axes of equal scale, and the colour bar.
fn draw_map(
    path: &Path,
    title: &str,
    unit: &str,
    bbox: Option<[f64; 4]>,
    colours: &ColourRange,
    shapes: &Shapes,
) -> Result<Frame, PlotError> {
    prepare_output(path)?;
    let err = draw_err(path);
    let l = layout(bbox);
    let (fig_w, fig_h) = l.figure;

    let root = BitMapBackend::new(path, l.figure).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let (top, rest) = root.split_vertically(TITLE_H);
    top.draw(&Text::new(
        title,
        (fig_w as i32 / 2, TITLE_H as i32 / 2),
        ("sans-serif", 22)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center)),
    ))
    .map_err(&err)?;
    let (main, bar) = rest.split_horizontally(fig_w - BAR_W);

    let mut chart = ChartBuilder::on(&main)
        .margin(MARGIN)
        .x_label_area_size(X_LABELS)
        .y_label_area_size(Y_LABELS)
        .build_cartesian_2d(l.x.0..l.x.1, l.y.0..l.y.1)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .axis_desc_style(("sans-serif", 16))
        .label_style(("sans-serif", 12))
        .x_labels(8)
        .y_labels(8)
        .x_label_formatter(&|v| tick_label(*v, l.x.0, l.x.1))
        .y_label_formatter(&|v| tick_label(*v, l.y.0, l.y.1))
        .draw()
        .map_err(&err)?;
    chart
        .draw_series(
            shapes.squares.iter().map(|&((x, y), h, c)| {
                Rectangle::new([(x - h, y - h), (x + h, y + h)], c.filled())
            }),
        )
        .map_err(&err)?;
    // Each polygon is filled and then stroked in its colour: the fill alone leaves out
    // the pixels of some edges (white notches along the mesh boundary).
    let area = chart.plotting_area();
    for (p, c) in &shapes.polygons {
        area.draw(&Polygon::new(p.clone(), c.filled()))
            .map_err(&err)?;
        let mut closed = p.clone();
        closed.push(p[0]);
        area.draw(&PathElement::new(closed, c.stroke_width(1)))
            .map_err(&err)?;
    }
    let edge = BLACK.mix(0.25).stroke_width(1);
    chart
        .draw_series(shapes.outlines.iter().map(|p| {
            let mut closed = p.clone();
            closed.push(p[0]);
            PathElement::new(closed, edge)
        }))
        .map_err(&err)?;
    let px = chart.plotting_area().get_pixel_range();

    draw_colour_bar(&bar, fig_h - TITLE_H, unit, colours, path)?;
    root.present().map_err(&err)?;
    Ok(Frame { px, x: l.x, y: l.y })
}

/// The colour bar, in the column `bar` of height `height`: the gradient from the colour
/// range's low to high end with ticks, `unit` along it, and the data min and max.
fn draw_colour_bar(
    bar: &DrawingArea<BitMapBackend<'_>, Shift>,
    height: u32,
    unit: &str,
    colours: &ColourRange,
    path: &Path,
) -> Result<(), PlotError> {
    let err = draw_err(path);
    const GAP: u32 = 28;
    const BAR_LEFT: u32 = 20;
    const BAR_WIDTH: u32 = 28;
    const BAR_LABELS: u32 = 80;
    let mut chart = ChartBuilder::on(bar)
        .margin_top(MARGIN + GAP)
        .margin_bottom(MARGIN + X_LABELS + GAP)
        .margin_left(BAR_LEFT)
        .margin_right(BAR_W - BAR_LEFT - BAR_WIDTH - BAR_LABELS)
        .set_label_area_size(LabelAreaPosition::Right, BAR_LABELS)
        .build_cartesian_2d(0.0..1.0, colours.lo..colours.hi)
        .map_err(&err)?;
    let span = colours.hi - colours.lo;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(7)
        .y_desc(if unit.is_empty() { "-" } else { unit })
        .axis_desc_style(("sans-serif", 16))
        .label_style(("sans-serif", 12))
        .y_label_formatter(&|v| format!(" {}", tick_label(*v, colours.lo, colours.hi)))
        .draw()
        .map_err(&err)?;
    const STRIPS: usize = 256;
    chart
        .draw_series((0..STRIPS).map(|k| {
            let v0 = colours.lo + span * k as f64 / STRIPS as f64;
            let v1 = colours.lo + span * (k + 1) as f64 / STRIPS as f64;
            Rectangle::new(
                [(0.0, v0), (1.0, v1)],
                colours.colour(0.5 * (v0 + v1)).filled(),
            )
        }))
        .map_err(&err)?;
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(0.0, colours.lo), (1.0, colours.hi)],
            BLACK.stroke_width(1),
        )))
        .map_err(&err)?;

    let style = ("sans-serif", 14)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let (top_text, bottom_text) = match colours.data {
        Some((lo, hi)) => (
            format!("max {}", short_number(hi)),
            format!("min {}", short_number(lo)),
        ),
        None => ("no finite values".to_string(), String::new()),
    };
    bar.draw_text(
        &top_text,
        &style,
        (BAR_LEFT as i32 - 10, (MARGIN + GAP / 2) as i32),
    )
    .map_err(&err)?;
    bar.draw_text(
        &bottom_text,
        &style,
        (
            BAR_LEFT as i32 - 10,
            (height - MARGIN - X_LABELS - GAP / 2) as i32,
        ),
    )
    .map_err(&err)?;
    Ok(())
}

#[cfg(test)]
#[path = "map_tests.rs"]
mod tests;
