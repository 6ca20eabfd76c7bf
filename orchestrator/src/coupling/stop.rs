//! `[coupling.stop]`: where a run ends that watches a QoI column for an event.
//!
//! The event is the first window whose value of the column is above the threshold; the
//! run then ends `after` seconds (rounded up to whole ticks) past that window's end. The
//! rows decide it, so a run restarted from a checkpoint finds the same end from the rows
//! it restored.

use crate::config::StopSection;
use proto::{QoiColumn, QoiRow};

/// The end tick of the first row whose `stop.column` is above `stop.above` (`row_ticks`
/// holds each row's end tick), plus `stop.after` in ticks; `None` before the event.
/// An unknown column is an error naming the key and the columns there are.
pub(super) fn stop_tick(
    stop: &StopSection,
    columns: &[QoiColumn],
    rows: &[QoiRow],
    row_ticks: &[u64],
    tick_seconds: f64,
) -> Result<Option<u64>, String> {
    if rows.is_empty() {
        return Ok(None);
    }
    let Some(k) = columns.iter().position(|c| c.name == stop.column) else {
        return Err(format!(
            "`coupling.stop.column`: `{}` is not a column of this run's qoi.csv (its columns: {})",
            stop.column,
            columns
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    };
    let after_ticks = (stop.after / tick_seconds - 1.0e-9).ceil().max(0.0) as u64;
    Ok(rows
        .iter()
        .zip(row_ticks)
        .find(|(r, _)| r.values.get(k).is_some_and(|&v| v > stop.above))
        .map(|(_, &t)| t.saturating_add(after_ticks)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(values: &[f64]) -> (Vec<QoiColumn>, Vec<QoiRow>, Vec<u64>) {
        let columns = vec![QoiColumn {
            name: "solid.dynamic".into(),
            unit: "-".into(),
        }];
        let rows = values
            .iter()
            .enumerate()
            .map(|(i, &v)| QoiRow {
                window: i as u64 + 1,
                time: (i + 1) as f64,
                values: vec![v],
            })
            .collect();
        let ticks = (1..=values.len() as u64).map(|w| 1000 * w).collect();
        (columns, rows, ticks)
    }

    #[test]
    fn the_run_ends_after_the_first_row_above_the_threshold() {
        let stop = StopSection {
            column: "solid.dynamic".into(),
            above: 0.5,
            after: 0.25,
        };
        let (c, r, t) = rows(&[0.0, 0.0, 1.0, 0.0, 1.0]);
        // The event is window 3 (end tick 3000); 0.25 s at 1 ms ticks is 250 ticks.
        assert_eq!(stop_tick(&stop, &c, &r, &t, 1.0e-3), Ok(Some(3250)));
        let (c, r, t) = rows(&[0.0, 0.5]);
        assert_eq!(stop_tick(&stop, &c, &r, &t, 1.0e-3), Ok(None), "not above");
        let (c, r, t) = rows(&[]);
        assert_eq!(stop_tick(&stop, &c, &r, &t, 1.0e-3), Ok(None));
    }

    #[test]
    fn an_unknown_column_is_named() {
        let stop = StopSection {
            column: "solid.nothing".into(),
            above: 0.0,
            after: 0.0,
        };
        let (c, r, t) = rows(&[1.0]);
        let e = stop_tick(&stop, &c, &r, &t, 1.0).unwrap_err();
        assert!(
            e.contains("coupling.stop.column") && e.contains("solid.dynamic"),
            "{e}"
        );
    }
}
