//! Outcomes: scalars a run derives from its QoI time series once it ends (`[[outcome]]`
//! in the config), written to `summary.json` under `outcomes`. The peak of a column and
//! when it happened, the first time a column crosses a threshold, the ratio of its final
//! (or peak) to its first value, the fraction it drops after its peak, and a power-law
//! fit over a window of time, optionally against a reference law.
//!
//! Pure functions of the rows: no IPC, no files.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use proto::{QoiColumn, QoiRow};

/// What an outcome computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutcomeKind {
    /// The largest value, and the time of the first row that has it.
    Max,
    /// The smallest value, and the time of the first row that has it.
    Min,
    /// The value of the last row.
    Final,
    /// The first time the column rises above `above` (or falls below `below`),
    /// interpolated linearly between the two rows around the crossing.
    Crossing,
    /// `at` (final or max) over the value of the first row.
    Ratio,
    /// How far the column falls after its first peak (a breakdown):
    /// `(y_peak − min) / y_peak`, with y_peak the first row larger than the next and
    /// min the smallest value after it until the column regains y_peak.
    Drop,
    /// Least-squares fit of `log y = log a + b log (t − t0)` over the rows with
    /// `from ≤ t − t0 ≤ to`; t0 is the time of the outcome named by `origin` (0 without).
    PowerLaw,
}

/// `ratio`: which value is set over the first row's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RatioAt {
    #[default]
    Final,
    Max,
}

/// A reference power law `y = prefactor · (t − t0)^exponent` a `power_law` fit is
/// compared with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceLaw {
    /// In the column's unit per s^exponent.
    pub prefactor: f64,
    pub exponent: f64,
    /// What the law is (written to the summary), e.g. "KGD, toughness-dominated".
    #[serde(default)]
    pub name: String,
}

/// One `[[outcome]]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutcomeConfig {
    /// Key in `summary.json`'s `outcomes`.
    pub name: String,
    pub kind: OutcomeKind,
    /// A `qoi.csv` column, `<server>.<qoi>`.
    pub column: String,
    /// `crossing`: the threshold crossed upward.
    #[serde(default)]
    pub above: Option<f64>,
    /// `crossing`: the threshold crossed downward.
    #[serde(default)]
    pub below: Option<f64>,
    /// `ratio`: the value set over the first row's.
    #[serde(default)]
    pub at: RatioAt,
    /// `drop`: the smallest relative drop a peak needs to count (default 0: the first
    /// peak), so that a wobble of a rising series is not taken for its breakdown.
    #[serde(default)]
    pub min_drop: Option<f64>,
    /// `power_law`: the name of an earlier outcome with a time (`max`, `min`,
    /// `crossing`): the fit's t0.
    #[serde(default)]
    pub origin: Option<String>,
    /// `power_law`: the fit window, s after t0.
    #[serde(default)]
    pub from: Option<f64>,
    #[serde(default)]
    pub to: Option<f64>,
    /// `power_law`: a law to compare with.
    #[serde(default)]
    pub reference: Option<ReferenceLaw>,
}

/// One outcome in `summary.json`. Fields that do not apply are left out; `value` is
/// null (with a `note`) when the run did not produce it (a threshold never crossed).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct OutcomeSummary {
    pub kind: String,
    pub column: String,
    pub unit: String,
    pub value: Option<f64>,
    /// s: when the max / min / crossing happened.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// `drop`: the value at the first peak.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak: Option<f64>,
    /// `power_law`: t0 and the window [from, to] actually covered by rows, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub origin_time: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points: Option<usize>,
    /// `power_law`: the fitted exponent is `value`; the prefactor and the r² of the fit in
    /// log-log.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prefactor: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r_squared: Option<f64>,
    /// `power_law` with a reference: the reference, and the largest relative deviation
    /// of the column from it over the window.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceLaw>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_relative_deviation: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exponent_error: Option<f64>,
}

/// Checks the outcome tables on their own (before anything starts): names unique and
/// non-empty, the keys each kind needs present and finite, `origin` an earlier outcome
/// that has a time. The columns are checked against the run's QoIs by [`check_columns`].
pub fn validate(outcomes: &[OutcomeConfig]) -> Result<(), String> {
    let mut seen: BTreeMap<&str, OutcomeKind> = BTreeMap::new();
    for (i, o) in outcomes.iter().enumerate() {
        let key = |k: &str| format!("`outcome[{i}].{k}`");
        if o.name.is_empty() {
            return Err(format!("{}: must not be empty", key("name")));
        }
        if seen.contains_key(o.name.as_str()) {
            return Err(format!("{}: `{}` is given twice", key("name"), o.name));
        }
        let finite = |k: &str, v: Option<f64>| match v {
            Some(v) if !v.is_finite() => Err(format!("{}: must be finite (got {v})", key(k))),
            _ => Ok(()),
        };
        finite("above", o.above)?;
        finite("below", o.below)?;
        let only = |k: &str, present: bool, kind: OutcomeKind, kind_name: &str| {
            if present && o.kind != kind {
                Err(format!(
                    "{}: only `kind = \"{kind_name}\"` takes it",
                    key(k)
                ))
            } else {
                Ok(())
            }
        };
        use OutcomeKind::{Crossing, PowerLaw, Ratio};
        only("above", o.above.is_some(), Crossing, "crossing")?;
        only("below", o.below.is_some(), Crossing, "crossing")?;
        only("origin", o.origin.is_some(), PowerLaw, "power_law")?;
        only("from", o.from.is_some(), PowerLaw, "power_law")?;
        only("to", o.to.is_some(), PowerLaw, "power_law")?;
        only("reference", o.reference.is_some(), PowerLaw, "power_law")?;
        only("min_drop", o.min_drop.is_some(), OutcomeKind::Drop, "drop")?;
        if let Some(d) = o.min_drop {
            if !(0.0..1.0).contains(&d) {
                return Err(format!(
                    "`outcome[{i}].min_drop`: must be in [0, 1), got {d}"
                ));
            }
        }
        only("at", o.at != RatioAt::Final, Ratio, "ratio")?;
        match o.kind {
            OutcomeKind::Crossing if o.above.is_some() == o.below.is_some() => {
                return Err(format!(
                    "`outcome[{i}]`: `kind = \"crossing\"` takes exactly one of `above` and `below`"
                ));
            }
            OutcomeKind::PowerLaw => {
                let (Some(from), Some(to)) = (o.from, o.to) else {
                    return Err(format!(
                        "`outcome[{i}]`: `kind = \"power_law\"` needs `from` and `to` (s after the origin)"
                    ));
                };
                if !(from.is_finite() && to.is_finite() && from > 0.0 && to > from) {
                    return Err(format!(
                        "{} and {}: need 0 < from < to, finite (got {from}, {to})",
                        key("from"),
                        key("to")
                    ));
                }
                if let Some(origin) = &o.origin {
                    match seen.get(origin.as_str()) {
                        Some(OutcomeKind::Max | OutcomeKind::Min | OutcomeKind::Crossing) => {}
                        Some(_) => {
                            return Err(format!(
                                "{}: `{origin}` has no time (take a `max`, `min` or `crossing` outcome)",
                                key("origin")
                            ))
                        }
                        None => {
                            return Err(format!(
                                "{}: `{origin}` is not an earlier outcome",
                                key("origin")
                            ))
                        }
                    }
                }
                if let Some(r) = &o.reference {
                    if !(r.prefactor.is_finite() && r.prefactor > 0.0 && r.exponent.is_finite()) {
                        return Err(format!(
                            "{}: needs a positive finite `prefactor` and a finite `exponent`",
                            key("reference")
                        ));
                    }
                }
            }
            _ => {}
        }
        seen.insert(&o.name, o.kind);
    }
    Ok(())
}

/// Every outcome's column must be one of the run's `qoi.csv` columns.
pub fn check_columns(outcomes: &[OutcomeConfig], columns: &[QoiColumn]) -> Result<(), String> {
    for (i, o) in outcomes.iter().enumerate() {
        if !columns.iter().any(|c| c.name == o.column) {
            return Err(format!(
                "`outcome[{i}].column`: `{}` is not a column of this run's qoi.csv (its columns: {})",
                o.column,
                columns
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
    }
    Ok(())
}

/// The outcomes of `rows` (every completed window, in order). Columns must have been
/// checked by [`check_columns`]; an unknown one gives a null value with a note.
pub fn evaluate(
    outcomes: &[OutcomeConfig],
    columns: &[QoiColumn],
    rows: &[QoiRow],
) -> BTreeMap<String, OutcomeSummary> {
    let mut out: BTreeMap<String, OutcomeSummary> = BTreeMap::new();
    for o in outcomes {
        let mut s = OutcomeSummary {
            kind: serde_json::to_value(o.kind)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default(),
            column: o.column.clone(),
            ..Default::default()
        };
        let Some(c) = columns.iter().position(|c| c.name == o.column) else {
            s.note = Some("no such column".into());
            out.insert(o.name.clone(), s);
            continue;
        };
        s.unit = columns[c].unit.clone();
        let series: Vec<(f64, f64)> = rows.iter().map(|r| (r.time, r.values[c])).collect();
        if series.is_empty() {
            s.note = Some("no window completed".into());
            out.insert(o.name.clone(), s);
            continue;
        }
        match o.kind {
            OutcomeKind::Max | OutcomeKind::Min => {
                let better = |a: f64, b: f64| match o.kind {
                    OutcomeKind::Max => a > b,
                    _ => a < b,
                };
                let mut best = series[0];
                for &p in &series[1..] {
                    if better(p.1, best.1) {
                        best = p;
                    }
                }
                s.value = Some(best.1);
                s.time = Some(best.0);
            }
            OutcomeKind::Final => s.value = Some(series[series.len() - 1].1),
            OutcomeKind::Crossing => {
                let (threshold, up) = match (o.above, o.below) {
                    (Some(a), _) => (a, true),
                    (_, Some(b)) => (b, false),
                    _ => unreachable!("validated: one of above / below"),
                };
                s.time = crossing(&series, threshold, up);
                s.value = s.time;
                s.unit = "s".into();
                if s.time.is_none() {
                    s.note = Some(format!(
                        "`{}` never {} {threshold:e}",
                        o.column,
                        if up { "rose above" } else { "fell below" }
                    ));
                }
            }
            OutcomeKind::Ratio => {
                let first = series[0].1;
                let at = match o.at {
                    RatioAt::Final => series[series.len() - 1].1,
                    RatioAt::Max => series.iter().map(|p| p.1).fold(f64::MIN, f64::max),
                };
                s.unit = "-".into();
                if first != 0.0 {
                    s.value = Some(at / first);
                } else {
                    s.note = Some("the first value is 0".into());
                }
            }
            OutcomeKind::Drop => {
                s.unit = "-".into();
                // The first peak (a row above the next) whose drop, to the smallest value
                // before the series climbs past the peak again, is at least `min_drop`.
                let min_drop = o.min_drop.unwrap_or(0.0);
                let drop_after = |k: usize| {
                    let peak = series[k].1;
                    let after = series[k + 1..]
                        .iter()
                        .map(|p| p.1)
                        .take_while(|&y| y < peak)
                        .fold(peak, f64::min);
                    (peak, after)
                };
                let found = (0..series.len() - 1)
                    .filter(|&k| series[k].1 > series[k + 1].1)
                    .find(|&k| {
                        let (peak, after) = drop_after(k);
                        peak != 0.0 && (peak - after) / peak.abs() >= min_drop
                    });
                let Some(peak_at) = found else {
                    s.note = Some(format!(
                        "`{}` never falls by {min_drop} of a peak",
                        o.column
                    ));
                    out.insert(o.name.clone(), s);
                    continue;
                };
                let (peak, after) = drop_after(peak_at);
                s.time = Some(series[peak_at].0);
                s.peak = Some(peak);
                if peak != 0.0 {
                    s.value = Some((peak - after) / peak);
                } else {
                    s.note = Some("the peak is 0".into());
                }
            }
            OutcomeKind::PowerLaw => power_law(o, &series, &out, &mut s),
        }
        out.insert(o.name.clone(), s);
    }
    out
}

/// The first time the piecewise linear `series` crosses `threshold` (upward when `up`).
fn crossing(series: &[(f64, f64)], threshold: f64, up: bool) -> Option<f64> {
    let past = |y: f64| if up { y > threshold } else { y < threshold };
    if past(series[0].1) {
        return Some(series[0].0);
    }
    series.windows(2).find_map(|w| {
        let ((t0, y0), (t1, y1)) = (w[0], w[1]);
        past(y1).then(|| t0 + (threshold - y0) / (y1 - y0) * (t1 - t0))
    })
}

fn power_law(
    o: &OutcomeConfig,
    series: &[(f64, f64)],
    done: &BTreeMap<String, OutcomeSummary>,
    s: &mut OutcomeSummary,
) {
    let t0 = match &o.origin {
        None => 0.0,
        Some(origin) => match done.get(origin).and_then(|d| d.time) {
            Some(t) => t,
            None => {
                s.note = Some(format!("the origin `{origin}` has no time"));
                return;
            }
        },
    };
    s.origin_time = Some(t0);
    let (from, to) = (o.from.unwrap_or(0.0), o.to.unwrap_or(0.0));
    let points: Vec<(f64, f64)> = series
        .iter()
        .map(|&(t, y)| (t - t0, y))
        .filter(|&(t, y)| t >= from && t <= to && y > 0.0)
        .collect();
    s.unit = "-".into();
    s.points = Some(points.len());
    if points.len() < 3 {
        s.note = Some(format!(
            "{} rows with a positive value in the window (at least 3 are needed)",
            points.len()
        ));
        return;
    }
    s.window = Some([points[0].0, points[points.len() - 1].0]);
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.0.ln(), p.1.ln())).unzip();
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let syy: f64 = ly.iter().map(|y| (y - my) * (y - my)).sum();
    let b = sxy / sxx;
    let a = (my - b * mx).exp();
    s.value = Some(b);
    s.prefactor = Some(a);
    s.r_squared = Some(if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    });
    if let Some(r) = &o.reference {
        s.reference = Some(r.clone());
        s.exponent_error = Some(b - r.exponent);
        let dev = points
            .iter()
            .map(|&(t, y)| {
                let y_ref = r.prefactor * t.powf(r.exponent);
                ((y - y_ref) / y_ref).abs()
            })
            .fold(0.0, f64::max);
        s.max_relative_deviation = Some(dev);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cols(names: &[&str]) -> Vec<QoiColumn> {
        names
            .iter()
            .map(|n| QoiColumn {
                name: n.to_string(),
                unit: "Pa".into(),
            })
            .collect()
    }

    fn rows(f: impl Fn(f64) -> f64, times: &[f64]) -> Vec<QoiRow> {
        times
            .iter()
            .enumerate()
            .map(|(k, &t)| QoiRow {
                window: k as u64 + 1,
                time: t,
                values: vec![f(t)],
            })
            .collect()
    }

    fn outcome(toml_text: &str) -> Vec<OutcomeConfig> {
        #[derive(Deserialize)]
        struct T {
            outcome: Vec<OutcomeConfig>,
        }
        toml::from_str::<T>(toml_text).expect("toml").outcome
    }

    #[test]
    fn peak_crossing_ratio_and_drop_of_a_rise_and_fall() {
        // y = t for t <= 5, then 10 - t: peak 5 at t = 5.
        let times: Vec<f64> = (1..=9).map(f64::from).collect();
        let r = rows(|t| if t <= 5.0 { t } else { 10.0 - t }, &times);
        let o = outcome(
            r#"
            [[outcome]]
            name = "peak"
            kind = "max"
            column = "p"
            [[outcome]]
            name = "up"
            kind = "crossing"
            column = "p"
            above = 2.5
            [[outcome]]
            name = "down"
            kind = "crossing"
            column = "p"
            below = 3.5
            [[outcome]]
            name = "ratio"
            kind = "ratio"
            column = "p"
            at = "max"
            [[outcome]]
            name = "drop"
            kind = "drop"
            column = "p"
            [[outcome]]
            name = "never"
            kind = "crossing"
            column = "p"
            above = 6.0
            "#,
        );
        validate(&o).unwrap();
        let s = evaluate(&o, &cols(&["p"]), &r);
        assert_eq!((s["peak"].value, s["peak"].time), (Some(5.0), Some(5.0)));
        assert_eq!(s["up"].value, Some(2.5));
        // the first row is already below 3.5: its time
        assert_eq!(s["down"].value, Some(1.0));
        assert_eq!(s["ratio"].value, Some(5.0));
        assert_eq!(s["drop"].value, Some((5.0 - 1.0) / 5.0));
        assert_eq!((s["drop"].peak, s["drop"].time), (Some(5.0), Some(5.0)));
        // A breakdown: a rise to 4, a fall to 3, a rise past 4 to 6: the drop is from
        // the first peak, not from the largest value.
        let times = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let r = rows(|t| [1.0, 4.0, 3.0, 3.5, 5.0, 6.0][t as usize - 1], &times);
        let s = evaluate(&o, &cols(&["p"]), &r);
        assert_eq!(s["drop"].value, Some(0.25));
        assert_eq!(s["drop"].time, Some(2.0));
        assert_eq!(s["peak"].value, Some(6.0));
        // With `min_drop = 0.3` the 25 % dip is a wobble: no peak qualifies there, but a
        // rise to 4, a dip to 3.8, a rise to 6 and a fall to 2 takes the 6.
        let mut o2 = o.clone();
        o2[4].min_drop = Some(0.3);
        validate(&o2).unwrap();
        let s = evaluate(&o2, &cols(&["p"]), &r);
        assert_eq!(s["drop"].value, None);
        let r2 = rows(|t| [1.0, 4.0, 3.8, 6.0, 2.0, 2.5][t as usize - 1], &times);
        let s = evaluate(&o2, &cols(&["p"]), &r2);
        assert_eq!((s["drop"].peak, s["drop"].time), (Some(6.0), Some(4.0)));
        assert_eq!(s["drop"].value, Some(4.0 / 6.0));
        let r = rows(|t| t, &[1.0, 2.0]);
        let s = evaluate(&o, &cols(&["p"]), &r);
        assert!(s["drop"].note.as_deref().unwrap().contains("never falls"));
        assert_eq!(s["never"].value, None);
        assert!(s["never"]
            .note
            .as_deref()
            .unwrap()
            .contains("never rose above 6e0"));
    }

    #[test]
    fn power_law_fit_recovers_the_exponent_from_the_origin() {
        // A peak of 100 at t = 2 (the origin), then y = 3 (t - 2)^(2/3).
        let times: Vec<f64> = (1..=200).map(|k| f64::from(k) * 0.1).collect();
        let r = rows(
            |t| match t {
                t if t < 2.0 - 1e-9 => t,
                t if t < 2.0 + 1e-9 => 100.0,
                t => 3.0 * (t - 2.0).powf(2.0 / 3.0),
            },
            &times,
        );
        let o = outcome(
            r#"
            [[outcome]]
            name = "breakdown"
            kind = "max"
            column = "p"
            [[outcome]]
            name = "fit"
            kind = "power_law"
            column = "p"
            origin = "breakdown"
            from = 0.45
            to = 5.05
            reference = { prefactor = 3.3, exponent = 0.7, name = "test" }
            "#,
        );
        validate(&o).unwrap();
        let s = evaluate(&o, &cols(&["p"]), &r);
        let fit = &s["fit"];
        assert!((fit.origin_time.unwrap() - 2.0).abs() < 1e-9, "{fit:?}");
        assert!((fit.value.unwrap() - 2.0 / 3.0).abs() < 1e-6, "{fit:?}");
        assert!((fit.prefactor.unwrap() - 3.0).abs() < 1e-5);
        assert!(fit.r_squared.unwrap() > 0.999_999);
        let [a, b] = fit.window.unwrap();
        assert!((a - 0.5).abs() < 1e-9 && (b - 5.0).abs() < 1e-9, "{a} {b}");
        assert_eq!(fit.points, Some(46));
        assert!((fit.exponent_error.unwrap() - (2.0 / 3.0 - 0.7)).abs() < 1e-6);
        // at t = 5 s: 3.3 * 5^0.7 over 3 * 5^(2/3) - 1
        let dev = 3.3 * 5f64.powf(0.7) / (3.0 * 5f64.powf(2.0 / 3.0)) - 1.0;
        let got = fit.max_relative_deviation.unwrap();
        assert!((got - dev / (1.0 + dev)).abs() < 1e-3, "{got} vs {dev}");
    }

    #[test]
    fn bad_tables_are_refused_with_their_key() {
        let cases = [
            (
                "[[outcome]]\nname = \"a\"\nkind = \"crossing\"\ncolumn = \"p\"\n",
                "exactly one of `above` and `below`",
            ),
            (
                "[[outcome]]\nname = \"a\"\nkind = \"max\"\ncolumn = \"p\"\nabove = 1.0\n",
                "`outcome[0].above`: only `kind = \"crossing\"`",
            ),
            (
                "[[outcome]]\nname = \"a\"\nkind = \"power_law\"\ncolumn = \"p\"\nfrom = 2.0\nto = 1.0\n",
                "need 0 < from < to",
            ),
            (
                "[[outcome]]\nname = \"a\"\nkind = \"final\"\ncolumn = \"p\"\n[[outcome]]\nname = \"b\"\nkind = \"power_law\"\ncolumn = \"p\"\nfrom = 1.0\nto = 2.0\norigin = \"a\"\n",
                "`a` has no time",
            ),
            (
                "[[outcome]]\nname = \"b\"\nkind = \"power_law\"\ncolumn = \"p\"\nfrom = 1.0\nto = 2.0\norigin = \"z\"\n",
                "not an earlier outcome",
            ),
            (
                "[[outcome]]\nname = \"a\"\nkind = \"max\"\ncolumn = \"p\"\n[[outcome]]\nname = \"a\"\nkind = \"min\"\ncolumn = \"p\"\n",
                "given twice",
            ),
            (
                "[[outcome]]\nname = \"a\"\nkind = \"drop\"\ncolumn = \"p\"\nmin_drop = 1.0\n",
                "`outcome[0].min_drop`: must be in [0, 1), got 1",
            ),
            (
                "[[outcome]]\nname = \"a\"\nkind = \"drop\"\ncolumn = \"p\"\nmin_drop = -0.1\n",
                "`outcome[0].min_drop`: must be in [0, 1)",
            ),
            (
                "[[outcome]]\nname = \"a\"\nkind = \"max\"\ncolumn = \"p\"\nmin_drop = 0.2\n",
                "`outcome[0].min_drop`: only",
            ),
        ];
        for (text, want) in cases {
            let e = validate(&outcome(text)).unwrap_err();
            assert!(e.contains(want), "{e} (wanted {want})");
        }
        let e = check_columns(&outcome(cases[1].0), &cols(&["flow.q"])).unwrap_err();
        assert!(
            e.contains("`p` is not a column") && e.contains("flow.q"),
            "{e}"
        );
    }
}
