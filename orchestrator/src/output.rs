//! The run's outputs in DIR: `qoi.csv` (a row per window, written and flushed
//! as each window completes, so a failed run keeps every finished window) and
//! `summary.json`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use proto::{QoiColumn, QoiValue};

/// The columns (`<server>.<qoi>` with units) and values of one row of `groups`.
pub fn flatten_qois(groups: &[(&str, &[QoiValue])]) -> (Vec<QoiColumn>, Vec<f64>) {
    let columns = groups
        .iter()
        .flat_map(|(prefix, qois)| {
            qois.iter().map(move |q| QoiColumn {
                name: format!("{prefix}.{}", q.name),
                unit: q.unit.clone(),
            })
        })
        .collect();
    let values = groups
        .iter()
        .flat_map(|(_, qois)| qois.iter().map(|q| q.value))
        .collect();
    (columns, values)
}

/// `ticks × tick` seconds written exactly, in the `{:e}` style of the other columns: the
/// product of the tick count and the decimal digits of `tick` (its shortest round-trip
/// form), so 21 ticks of 5e-5 s give `1.05e-3` where `21.0 * 5e-5` prints
/// `1.0500000000000002e-3`. `tick` must be positive and finite (the config checks it).
pub fn tick_time(ticks: u64, tick: f64) -> String {
    let text = format!("{tick:e}");
    let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
    let exponent: i32 = exponent.parse().unwrap_or(0);
    let (int, frac) = mantissa.split_once('.').unwrap_or((mantissa, ""));
    let digits: u128 = format!("{int}{frac}").parse().unwrap_or(0);
    // tick = digits × 10^power; u64 × (at most 17 digits) fits in u128.
    let mut power = exponent - frac.len() as i32;
    let mut n = u128::from(ticks) * digits;
    if n == 0 {
        return "0e0".into();
    }
    while n.is_multiple_of(10) {
        n /= 10;
        power += 1;
    }
    let d = n.to_string();
    let sci = power + d.len() as i32 - 1;
    if d.len() == 1 {
        format!("{d}e{sci}")
    } else {
        format!("{}.{}e{sci}", &d[..1], &d[1..])
    }
}

/// A QoI value as written: an exact integer (a count such as broken bonds) without an
/// exponent, anything else in `{:e}` form (shortest round-trip).
pub fn qoi_value(v: f64) -> String {
    // Below 2^53 every integer-valued f64 is an exact i64.
    if v.fract() == 0.0 && v.abs() < 9_007_199_254_740_992.0 {
        format!("{}", v as i64)
    } else {
        format!("{v:e}")
    }
}

/// `qoi.csv`: `window,time [s],<server>.<qoi> [unit],...`.
pub struct QoiCsv {
    path: PathBuf,
    out: BufWriter<File>,
    columns: Option<Vec<QoiColumn>>,
    /// Length of one tick, s.
    tick: f64,
}

impl QoiCsv {
    /// A new `dir/qoi.csv` for a run whose ticks last `tick` seconds.
    pub fn create(dir: &Path, tick: f64) -> std::io::Result<Self> {
        let path = dir.join("qoi.csv");
        let out = BufWriter::new(File::create(&path)?);
        Ok(Self {
            path,
            out,
            columns: None,
            tick,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one row; the first row fixes the columns and writes the header.
    /// `groups` are (prefix, qois) pairs, e.g. ("flow", [...]).
    pub fn write_row(
        &mut self,
        window: u64,
        end_tick: u64,
        groups: &[(&str, &[QoiValue])],
    ) -> std::io::Result<()> {
        let (columns, values) = flatten_qois(groups);
        self.write_values(window, end_tick, &columns, &values)
    }

    /// Appends one row of `values` in `columns` for the window ending at tick `end_tick`;
    /// the first row fixes the columns.
    pub fn write_values(
        &mut self,
        window: u64,
        end_tick: u64,
        columns: &[QoiColumn],
        values: &[f64],
    ) -> std::io::Result<()> {
        match &self.columns {
            None => {
                let mut header = vec!["window".to_string(), "time [s]".to_string()];
                header.extend(columns.iter().map(|c| format!("{} [{}]", c.name, c.unit)));
                writeln!(self.out, "{}", header.join(","))?;
                self.columns = Some(columns.to_vec());
            }
            Some(cols) if cols != columns => {
                let names = |c: &[QoiColumn]| c.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
                return Err(std::io::Error::other(format!(
                    "the QoI columns changed at window {window}: {:?} instead of {:?}",
                    names(columns),
                    names(cols)
                )));
            }
            Some(_) => {}
        }
        let mut row = vec![window.to_string(), tick_time(end_tick, self.tick)];
        row.extend(values.iter().map(|&v| qoi_value(v)));
        writeln!(self.out, "{}", row.join(","))?;
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(name: &str, unit: &str, value: f64) -> QoiValue {
        QoiValue {
            name: name.into(),
            unit: unit.into(),
            value,
        }
    }

    #[test]
    fn header_names_units_and_rows_follow() {
        let dir = tempfile::tempdir().unwrap();
        let mut csv = QoiCsv::create(dir.path(), 0.25).unwrap();
        let flow = [q("flux_top", "m^2/s", 1.5)];
        let solid = [q("broken_bonds", "-", 1428.0)];
        csv.write_row(1, 2, &[("flow", &flow), ("solid", &solid)])
            .unwrap();
        csv.write_row(2, 4, &[("flow", &flow), ("solid", &solid)])
            .unwrap();
        let renamed = [q("other", "-", 0.0)];
        assert!(csv
            .write_row(3, 6, &[("flow", &renamed), ("solid", &solid)])
            .is_err());
        let text = std::fs::read_to_string(csv.path()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "window,time [s],flow.flux_top [m^2/s],solid.broken_bonds [-]"
        );
        assert_eq!(lines[1], "1,5e-1,1.5e0,1428");
        assert_eq!(lines[2], "2,1e0,1.5e0,1428");
        assert_eq!(lines.len(), 3);
    }

    #[test]
    fn times_are_exact_decimals_of_the_ticks() {
        // The f64 products these replace: 21.0 * 5e-5 = 1.0500000000000002e-3 and
        // 3.0 * 0.1 = 3.0000000000000004e-1.
        assert_eq!(format!("{:e}", 21.0 * 5e-5), "1.0500000000000002e-3");
        assert_eq!(tick_time(21, 5e-5), "1.05e-3");
        assert_eq!(tick_time(3, 0.1), "3e-1");
        assert_eq!(tick_time(0, 1e-9), "0e0");
        assert_eq!(tick_time(1_000_000_000, 1e-9), "1e0");
        assert_eq!(tick_time(123_456, 2.5e-7), "3.0864e-2");
        assert_eq!(tick_time(u64::MAX, 1e-9), "1.8446744073709551615e10");
        // Every representation reads back as the nearest f64 of the exact product.
        for (ticks, tick) in [(7u64, 1e-9), (99_999, 3e-6), (24, 5e-5), (17, 0.3)] {
            let back: f64 = tick_time(ticks, tick).parse().unwrap();
            assert!((back - ticks as f64 * tick).abs() <= 4e-16 * back.abs());
        }
    }

    #[test]
    fn counts_are_integers_and_the_rest_keeps_its_exponent() {
        assert_eq!(qoi_value(1395.0), "1395");
        assert_eq!(qoi_value(0.0), "0");
        assert_eq!(qoi_value(-0.0), "0");
        assert_eq!(qoi_value(-12.0), "-12");
        assert_eq!(qoi_value(0.5), "5e-1");
        assert_eq!(qoi_value(1.0218467261488782e6), "1.0218467261488782e6");
        assert_eq!(qoi_value(1e300), "1e300");
        assert_eq!(qoi_value(f64::NAN), "NaN");
        assert_eq!(qoi_value(f64::INFINITY), "inf");
    }
}
