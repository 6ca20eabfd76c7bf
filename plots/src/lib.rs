//! `plots`: PNG plots of a continua run, drawn with plotters' bitmap backend.
//!
//! - [`qoi_plots`]: one line plot per QoI column of a run's `qoi.csv`, against time.
//! - [`particle_map`]: a per-particle scalar (e.g. damage) at the particle positions,
//!   optionally on the (magnified) deformed configuration.
//! - [`mesh_map`]: a nodal scalar (e.g. pressure) on the finite-element mesh.
//!
//! Needs no system fonts and no display: the text is set in DejaVu Sans, embedded in the
//! library (`assets/DejaVuSans.ttf`, licence in `assets/LICENSE-DejaVu.txt`) and
//! registered with plotters' `ab_glyph` text rendering as the `sans-serif` family the
//! first time a plot is drawn. Maps use the perceptually uniform viridis colour map.
//!
//! What it must not do: physics, IPC, or reading run files other than `qoi.csv`; the
//! caller (the orchestrator) hands it geometries and values.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;

use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::{FontStyle, RGBColor};

mod map;
mod qoi;

pub use map::{mesh_map, particle_map};
pub use qoi::{qoi_plots, read_qoi_csv, QoiColumn, QoiTable};

/// What went wrong, and with which file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}, line {line}: {reason}")]
    Csv {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{path}: empty csv ({reason})")]
    EmptyCsv { path: PathBuf, reason: String },
    #[error(
        "{path}: {what} has {got} values, but the geometry needs {expected} ({entities} {entity_name} x {per_entity})"
    )]
    Length {
        path: PathBuf,
        what: &'static str,
        got: usize,
        expected: usize,
        entities: usize,
        entity_name: &'static str,
        per_entity: usize,
    },
    #[error("{path}: invalid geometry: {reason}")]
    Geometry { path: PathBuf, reason: String },
    #[error("{path}: {reason}")]
    Output { path: PathBuf, reason: String },
    #[error("{path}: cannot draw the plot: {reason}")]
    Draw { path: PathBuf, reason: String },
}

/// The embedded font (DejaVu Sans 2.37, Bitstream Vera + Arev licence, see
/// `assets/LICENSE-DejaVu.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER_FONT: Once = Once::new();
static FONT_OK: AtomicBool = AtomicBool::new(false);

/// Registers the embedded font as plotters' `sans-serif` family (the family every plot
/// here uses, and plotters' default for axis labels), once per process.
fn ensure_font(path: &Path) -> Result<(), PlotError> {
    REGISTER_FONT.call_once(|| {
        let ok =
            plotters::style::register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS).is_ok();
        FONT_OK.store(ok, Ordering::SeqCst);
    });
    if FONT_OK.load(Ordering::SeqCst) {
        Ok(())
    } else {
        Err(PlotError::Draw {
            path: path.to_path_buf(),
            reason: "the embedded font (DejaVu Sans) could not be loaded".into(),
        })
    }
}

/// Colour of non-finite values in the maps.
const NAN_COLOUR: RGBColor = RGBColor(150, 150, 150);

/// Viridis colour of `t` in [0, 1] (clamped); grey for a non-finite `t`.
fn viridis(t: f64) -> RGBColor {
    if t.is_finite() {
        ViridisRGB::get_color(t.clamp(0.0, 1.0))
    } else {
        NAN_COLOUR
    }
}

/// Minimum and maximum of the finite values, `None` if there is none.
fn finite_min_max(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// An axis range for data spanning `[lo, hi]`: 5% padding on each side; a constant (or
/// nearly constant) series gets ±10% of its value (±1 around 0).
fn padded_range(min_max: Option<(f64, f64)>) -> (f64, f64) {
    let Some((lo, hi)) = min_max else {
        return (0.0, 1.0);
    };
    let (lo, hi) = constant_safe(lo, hi);
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// `[lo, hi]` unless it is (nearly) empty, then a range around it of ±10% of its value
/// (±1 around 0).
fn constant_safe(lo: f64, hi: f64) -> (f64, f64) {
    let mag = lo.abs().max(hi.abs());
    if hi - lo > 1e-12 * mag && (hi - lo).is_finite() && hi - lo > f64::MIN_POSITIVE {
        (lo, hi)
    } else {
        let mid = 0.5 * (lo + hi);
        let d = if mid == 0.0 { 1.0 } else { 0.1 * mid.abs() };
        (mid - d, mid + d)
    }
}

/// A tick label for `v` on an axis from `lo` to `hi`, with about as many digits as the
/// ticks (about a tenth of the span apart) need. All labels of an axis use the same
/// notation: scientific when the axis reaches 1e5 or stays below 1e-2.
///
/// (Text sizes here are even numbers of pixels: plotters 0.3.7's ab_glyph text rounds
/// half a pixel differently for glyphs above and below the baseline's half size, which
/// at odd sizes lifts `.` and `-` by a pixel.)
fn tick_label(v: f64, lo: f64, hi: f64) -> String {
    let span = (hi - lo).abs();
    let step = span / 10.0;
    if step == 0.0 || !step.is_finite() {
        return format!("{v:e}");
    }
    if v.abs() < 1e-9 * span {
        return "0".into();
    }
    let axis_mag = lo.abs().max(hi.abs());
    if !(1e-2..1e5).contains(&axis_mag) {
        let mag = v.abs();
        let digits = ((mag / step).log10().ceil() as i64).clamp(1, 6) as usize;
        format!("{v:.prec$e}", prec = digits.saturating_sub(1).max(1))
    } else {
        let decimals = (-step.log10()).ceil().clamp(0.0, 8.0) as usize;
        format!("{v:.decimals$}")
    }
}

/// A value with 3 significant digits, for titles and annotations.
fn short_number(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs();
    if (1e-2..1e4).contains(&mag) {
        let decimals = (2 - mag.log10().floor() as i64).clamp(0, 4) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.2e}")
    }
}

/// Checks that `path` names a PNG file and creates its directory.
fn prepare_output(path: &Path) -> Result<(), PlotError> {
    let is_png = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(PlotError::Output {
            path: path.to_path_buf(),
            reason: "the plot file name must end in .png".into(),
        });
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| PlotError::Output {
            path: path.to_path_buf(),
            reason: format!("cannot create the directory {}: {e}", dir.display()),
        })?;
    }
    ensure_font(path)
}

/// Turns a plotters error into a [`PlotError::Draw`] naming `path`.
fn draw_err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    use std::path::{Path, PathBuf};

    /// A fresh directory for one test: temp dir + process id + test name.
    pub fn test_dir(test: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("continua-plots-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Checks the PNG signature and decodes the file.
    pub fn load_png(path: &Path) -> image::RgbImage {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(
            &bytes[..8],
            b"\x89PNG\r\n\x1a\n",
            "{} is not a PNG",
            path.display()
        );
        image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
            .unwrap()
            .to_rgb8()
    }

    /// Pixels darker than mid-grey in the rectangle `[x0, x1) x [y0, y1)`.
    pub fn dark_pixels(img: &image::RgbImage, x0: u32, x1: u32, y0: u32, y1: u32) -> usize {
        let mut n = 0;
        for y in y0..y1.min(img.height()) {
            for x in x0..x1.min(img.width()) {
                let p = img.get_pixel(x, y).0;
                if (p[0] as u32 + p[1] as u32 + p[2] as u32) < 3 * 128 {
                    n += 1;
                }
            }
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_and_empty_ranges_are_sane() {
        assert_eq!(padded_range(None), (0.0, 1.0));
        let (lo, hi) = padded_range(Some((2.0, 2.0)));
        assert!(lo < 2.0 && hi > 2.0);
        let (lo, hi) = padded_range(Some((0.0, 0.0)));
        assert!(lo < 0.0 && hi > 0.0);
        let (lo, hi) = padded_range(Some((1e-300, 1e-300)));
        assert!(lo < hi);
        let (lo, hi) = padded_range(Some((0.0, 10.0)));
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 10.5).abs() < 1e-12);
    }

    #[test]
    fn viridis_ends_and_nan() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(254, 232, 37));
        assert_eq!(viridis(f64::NAN), NAN_COLOUR);
        assert_eq!(viridis(-3.0), viridis(0.0));
    }

    #[test]
    fn labels_are_short() {
        assert_eq!(tick_label(0.5, 0.0, 1.0), "0.5");
        assert_eq!(tick_label(1e-12, 0.0, 1.0), "0");
        assert_eq!(tick_label(2.0e6, 1.5e6, 2.5e6), "2.0e6");
        // One notation per axis.
        assert_eq!(tick_label(8.0e-4, 0.0, 1.2e-3), "8.0e-4");
        assert_eq!(tick_label(1.0e-3, 0.0, 1.2e-3), "1.0e-3");
        assert_eq!(tick_label(0.02, 0.0, 0.06), "0.020");
        assert_eq!(short_number(1234.4), "1234");
        assert_eq!(short_number(0.012345), "0.0123");
        assert_eq!(short_number(3.0e7), "3.00e7");
    }

    #[test]
    fn output_must_be_png() {
        let err = prepare_output(Path::new("/tmp/x.svg")).unwrap_err();
        assert!(err.to_string().contains("x.svg"), "{err}");
    }
}
