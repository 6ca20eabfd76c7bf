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

/// `qoi.csv`: `window,time [s],<server>.<qoi> [unit],...`.
pub struct QoiCsv {
    path: PathBuf,
    out: BufWriter<File>,
    columns: Option<Vec<QoiColumn>>,
}

impl QoiCsv {
    pub fn create(dir: &Path) -> std::io::Result<Self> {
        let path = dir.join("qoi.csv");
        let out = BufWriter::new(File::create(&path)?);
        Ok(Self {
            path,
            out,
            columns: None,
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
        time: f64,
        groups: &[(&str, &[QoiValue])],
    ) -> std::io::Result<()> {
        let (columns, values) = flatten_qois(groups);
        self.write_values(window, time, &columns, &values)
    }

    /// Appends one row of `values` in `columns`; the first row fixes the columns.
    pub fn write_values(
        &mut self,
        window: u64,
        time: f64,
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
        let mut row = vec![window.to_string(), format!("{time:e}")];
        row.extend(values.iter().map(|v| format!("{v:e}")));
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
        let dir = std::env::temp_dir().join(format!("continua-qoi-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut csv = QoiCsv::create(&dir).unwrap();
        let flow = [q("flux_top", "m^2/s", 1.5)];
        let solid = [q("max_damage", "-", 0.0)];
        csv.write_row(1, 0.5, &[("flow", &flow), ("solid", &solid)])
            .unwrap();
        csv.write_row(2, 1.0, &[("flow", &flow), ("solid", &solid)])
            .unwrap();
        let renamed = [q("other", "-", 0.0)];
        assert!(csv
            .write_row(3, 1.5, &[("flow", &renamed), ("solid", &solid)])
            .is_err());
        let text = std::fs::read_to_string(csv.path()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "window,time [s],flow.flux_top [m^2/s],solid.max_damage [-]"
        );
        assert_eq!(lines[1], "1,5e-1,1.5e0,0e0");
        assert_eq!(lines.len(), 3);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
