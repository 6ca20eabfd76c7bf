//! The QoI series of a run (`qoi.csv`) and their plots.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::{draw_err, finite_min_max, padded_range, prepare_output, tick_label, PlotError};

/// One QoI column of `qoi.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct QoiColumn {
    /// The header as written, e.g. `flow.flux_top [m^2/s]`.
    pub header: String,
    /// The name without the unit, e.g. `flow.flux_top`.
    pub name: String,
    /// The unit between the brackets, e.g. `m^2/s` (empty if the header has none).
    pub unit: String,
    /// One value per row.
    pub values: Vec<f64>,
}

/// The contents of a `qoi.csv`: `window,time [s],<server>.<qoi> [unit],...`.
#[derive(Debug, Clone, PartialEq)]
pub struct QoiTable {
    pub windows: Vec<u64>,
    /// Time at the end of each window, s.
    pub times: Vec<f64>,
    pub columns: Vec<QoiColumn>,
}

/// Reads a `qoi.csv` as written by the orchestrator: a header
/// `window,time [s],<server>.<qoi> [unit],...`, then one row per window with the values in
/// Rust's `{:e}` format (`1.5e0`; `NaN`, `inf` and `-inf` are accepted). Blank lines are
/// ignored. Errors name the file and, for a bad row, its line.
pub fn read_qoi_csv(path: &Path) -> Result<QoiTable, PlotError> {
    let text = std::fs::read_to_string(path).map_err(|source| PlotError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_qoi_csv(&text, path)
}

fn parse_qoi_csv(text: &str, path: &Path) -> Result<QoiTable, PlotError> {
    let csv_err = |line: usize, reason: String| PlotError::Csv {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((header_line, header)) = lines.next() else {
        return Err(PlotError::EmptyCsv {
            path: path.to_path_buf(),
            reason: "no header line".into(),
        });
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if names.len() < 2 || names[0] != "window" || !names[1].starts_with("time") {
        return Err(csv_err(
            header_line,
            format!("the header must start with `window,time [s]`, found `{header}`"),
        ));
    }
    let mut columns: Vec<QoiColumn> = names[2..]
        .iter()
        .map(|h| {
            let (name, unit) = split_unit(h);
            QoiColumn {
                header: h.to_string(),
                name: name.to_string(),
                unit: unit.to_string(),
                values: Vec::new(),
            }
        })
        .collect();
    let mut windows = Vec::new();
    let mut times = Vec::new();
    for (line, row) in lines {
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(csv_err(
                line,
                format!(
                    "{} fields, but the header has {} columns",
                    fields.len(),
                    names.len()
                ),
            ));
        }
        let window = fields[0]
            .parse::<u64>()
            .map_err(|e| csv_err(line, format!("window `{}`: {e}", fields[0])))?;
        let number = |col: usize| {
            fields[col].parse::<f64>().map_err(|_| {
                csv_err(
                    line,
                    format!(
                        "`{}` (column `{}`) is not a number",
                        fields[col], names[col]
                    ),
                )
            })
        };
        windows.push(window);
        times.push(number(1)?);
        for (c, column) in columns.iter_mut().enumerate() {
            column.values.push(number(c + 2)?);
        }
    }
    if windows.is_empty() {
        return Err(PlotError::EmptyCsv {
            path: path.to_path_buf(),
            reason: "a header but no rows".into(),
        });
    }
    Ok(QoiTable {
        windows,
        times,
        columns,
    })
}

/// `name [unit]` → (`name`, `unit`); a header without a bracketed unit is all name.
fn split_unit(header: &str) -> (&str, &str) {
    if let Some(stripped) = header.strip_suffix(']') {
        if let Some(open) = stripped.rfind('[') {
            return (stripped[..open].trim_end(), &stripped[open + 1..]);
        }
    }
    (header, "")
}

/// A file-name-safe version of a column name: ASCII letters, digits, `.`, `-` and `_`
/// are kept, anything else becomes `_`.
fn sanitize(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let s = s.trim_matches('.').to_string();
    if s.is_empty() {
        "column".into()
    } else {
        s
    }
}

/// Plot size of the QoI series, pixels.
const QOI_SIZE: (u32, u32) = (800, 500);

/// Reads `qoi_csv` (see [`read_qoi_csv`]) and writes one 800x500 PNG per QoI column into
/// `out_dir` (created if missing): the column against time, titled with the QoI's name
/// and with its header (name and unit) on the y axis. The file is
/// `qoi_<name>.png` with the name made file-name safe (e.g. `qoi_flow.flux_top.png`;
/// a clash gets the column number appended). Non-finite values are left out (the line
/// breaks there); a constant series is shown in a range around its value. Returns the
/// written files in column order.
pub fn qoi_plots(qoi_csv: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let table = read_qoi_csv(qoi_csv)?;
    let mut used = HashSet::new();
    let mut written = Vec::with_capacity(table.columns.len());
    for (c, column) in table.columns.iter().enumerate() {
        let mut stem = format!("qoi_{}", sanitize(&column.name));
        if !used.insert(stem.clone()) {
            stem = format!("{stem}_{}", c + 3);
            used.insert(stem.clone());
        }
        let path = out_dir.join(format!("{stem}.png"));
        plot_series(
            &table.times,
            &column.values,
            &column.name,
            "time [s]",
            &column.header,
            &path,
        )?;
        written.push(path);
    }
    Ok(written)
}

/// A line plot (with markers) of `ys` against `xs`, leaving out non-finite points.
fn plot_series(
    xs: &[f64],
    ys: &[f64],
    title: &str,
    x_desc: &str,
    y_desc: &str,
    path: &Path,
) -> Result<(), PlotError> {
    prepare_output(path)?;
    let err = draw_err(path);
    let finite = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite();
    let points: Vec<(f64, f64)> = xs.iter().copied().zip(ys.iter().copied()).collect();
    let (x0, x1) = padded_range(finite_min_max(
        points.iter().filter(|p| finite(p)).map(|p| p.0),
    ));
    let (y0, y1) = padded_range(finite_min_max(
        points.iter().filter(|p| finite(p)).map(|p| p.1),
    ));

    let root = BitMapBackend::new(path, QOI_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .axis_desc_style(("sans-serif", 16))
        .label_style(("sans-serif", 14))
        .x_label_formatter(&|v| tick_label(*v, x0, x1))
        .y_label_formatter(&|v| tick_label(*v, y0, y1))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(&err)?;

    let colour = RGBColor(31, 119, 180);
    // Runs of consecutive finite points: the line breaks at a non-finite value.
    for run in points.split(|p| !finite(p)).filter(|r| !r.is_empty()) {
        chart
            .draw_series(LineSeries::new(run.iter().copied(), colour.stroke_width(2)))
            .map_err(&err)?;
    }
    if points.len() <= 200 {
        chart
            .draw_series(
                points
                    .iter()
                    .filter(|p| finite(p))
                    .map(|&p| Circle::new(p, 3, colour.filled())),
            )
            .map_err(&err)?;
    }
    if !points.iter().any(finite) {
        root.draw(&Text::new(
            "no finite values",
            (QOI_SIZE.0 as i32 / 2 - 60, QOI_SIZE.1 as i32 / 2),
            ("sans-serif", 18).into_font().color(&RED),
        ))
        .map_err(&err)?;
    }
    root.present().map_err(&err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{dark_pixels, load_png, test_dir};

    const CSV: &str = "window,time [s],flow.flux_top [m^2/s],solid.max_damage [-]\n\
                       1,5e-1,1.5e0,0e0\n\
                       2,1e0,2.5e0,0e0\n\
                       3,1.5e0,NaN,0e0\n\
                       4,2e0,inf,0e0\n\
                       5,2.5e0,-1e0,0e0\n";

    #[test]
    fn parses_header_with_units_and_special_values() {
        let t = parse_qoi_csv(CSV, Path::new("qoi.csv")).unwrap();
        assert_eq!(t.windows, vec![1, 2, 3, 4, 5]);
        assert_eq!(t.times, vec![0.5, 1.0, 1.5, 2.0, 2.5]);
        assert_eq!(t.columns.len(), 2);
        let flux = &t.columns[0];
        assert_eq!(flux.header, "flow.flux_top [m^2/s]");
        assert_eq!(flux.name, "flow.flux_top");
        assert_eq!(flux.unit, "m^2/s");
        assert_eq!(flux.values[..2], [1.5, 2.5]);
        assert!(flux.values[2].is_nan());
        assert_eq!(flux.values[3], f64::INFINITY);
        assert_eq!(t.columns[1].name, "solid.max_damage");
        assert_eq!(t.columns[1].unit, "-");
        assert_eq!(split_unit("no_unit"), ("no_unit", ""));
    }

    #[test]
    fn bad_line_names_file_and_line() {
        let text = "window,time [s],a.b [m]\n1,1e0,2e0\n\n2,2e0,oops\n";
        let err = parse_qoi_csv(text, Path::new("/run/qoi.csv")).unwrap_err();
        match &err {
            PlotError::Csv { line, .. } => assert_eq!(*line, 4),
            other => panic!("{other:?}"),
        }
        let msg = err.to_string();
        assert!(
            msg.contains("/run/qoi.csv") && msg.contains("line 4"),
            "{msg}"
        );
        assert!(msg.contains("oops"), "{msg}");

        let short = "window,time [s],a.b [m]\n1,1e0\n";
        let msg = parse_qoi_csv(short, Path::new("q.csv"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("line 2") && msg.contains("2 fields"), "{msg}");

        let msg = parse_qoi_csv("time,window\n", Path::new("q.csv"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("line 1"), "{msg}");
    }

    #[test]
    fn empty_and_unreadable_csv() {
        for text in ["", "\n\n", "window,time [s],a [m]\n"] {
            let err = parse_qoi_csv(text, Path::new("e.csv")).unwrap_err();
            assert!(matches!(err, PlotError::EmptyCsv { .. }), "{err:?}");
            assert!(err.to_string().contains("e.csv"));
        }
        let dir = test_dir("unreadable");
        let missing = dir.join("missing.csv");
        let err = qoi_plots(&missing, &dir).unwrap_err();
        assert!(matches!(err, PlotError::Read { .. }), "{err:?}");
        assert!(err.to_string().contains("missing.csv"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sanitized_names() {
        assert_eq!(sanitize("flow.flux_top"), "flow.flux_top");
        assert_eq!(sanitize("solid.max damage/%"), "solid.max_damage__");
        assert_eq!(sanitize("../x"), "_x");
        assert_eq!(sanitize(""), "column");
    }

    #[test]
    fn writes_one_png_per_column_with_title_text() {
        let dir = test_dir("qoi_plots");
        let csv = dir.join("qoi.csv");
        std::fs::write(&csv, CSV).unwrap();
        let out = dir.join("plots");
        let files = qoi_plots(&csv, &out).unwrap();
        assert_eq!(
            files,
            vec![
                out.join("qoi_flow.flux_top.png"),
                out.join("qoi_solid.max_damage.png")
            ]
        );
        for f in &files {
            let img = load_png(f);
            assert_eq!(img.dimensions(), QOI_SIZE);
            // The title is drawn (the embedded font works): dark pixels in the top band,
            // around the centre where the caption goes.
            let title_ink = dark_pixels(&img, 250, 550, 0, 40);
            assert!(title_ink > 50, "{}: {title_ink} dark pixels", f.display());
            // The plot area is not blank either (the line, the axes).
            assert!(dark_pixels(&img, 0, 800, 40, 500) > 500);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn all_nan_column_still_plots() {
        let dir = test_dir("qoi_nan");
        let csv = dir.join("qoi.csv");
        std::fs::write(&csv, "window,time [s],x.y [Pa]\n1,1e0,NaN\n2,2e0,NaN\n").unwrap();
        let files = qoi_plots(&csv, &dir).unwrap();
        assert_eq!(load_png(&files[0]).dimensions(), QOI_SIZE);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
