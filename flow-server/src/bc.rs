//! Boundary values that may vary in time: a constant or a piecewise-linear table.

use crate::config::ConfigError;
use serde::{Deserialize, Serialize};

/// A boundary value: `value = 1.0e6` or `value = [[0.0, 300.0], [3600.0, 500.0]]`
/// (`[t, v]` pairs, strictly increasing `t`; linear in between, held constant outside).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Value {
    /// Constant in time.
    Constant(f64),
    /// Piecewise-linear table of `[t, v]` rows.
    Table(Vec<[f64; 2]>),
}

impl Default for Value {
    fn default() -> Value {
        Value::Constant(0.0)
    }
}

impl From<f64> for Value {
    fn from(v: f64) -> Value {
        Value::Constant(v)
    }
}

impl Value {
    /// Value at time `t`.
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Value::Constant(v) => *v,
            Value::Table(rows) => {
                let (first, last) = (rows[0], rows[rows.len() - 1]);
                if !(t > first[0]) {
                    return first[1];
                }
                if t >= last[0] {
                    return last[1];
                }
                // First row with time > t (exists: t < last time).
                let k = rows.partition_point(|r| r[0] <= t);
                let (a, b) = (rows[k - 1], rows[k]);
                let s = (t - a[0]) / (b[0] - a[0]);
                a[1] + s * (b[1] - a[1])
            }
        }
    }

    /// Exact integral `∫_a^b v(t) dt` (a ≤ b) of the constant or the piecewise-linear
    /// table (held constant beyond its ends): the trapezoid rule on every piece between
    /// `a`, the table times inside `(a, b)`, and `b`.
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        match self {
            Value::Constant(v) => v * (b - a),
            Value::Table(rows) => {
                let (mut t0, mut v0) = (a, self.at(a));
                let mut sum = 0.0;
                let first = rows.partition_point(|r| r[0] <= a);
                for r in rows[first..].iter().take_while(|r| r[0] < b) {
                    sum += 0.5 * (v0 + r[1]) * (r[0] - t0);
                    (t0, v0) = (r[0], r[1]);
                }
                sum + 0.5 * (v0 + self.at(b)) * (b - t0)
            }
        }
    }

    /// Checks finiteness and, for a table, at least one row and strictly increasing times.
    pub fn validate(&self, key: &str) -> Result<(), ConfigError> {
        match self {
            Value::Constant(v) => config_check::finite(key, *v),
            Value::Table(rows) => {
                if rows.is_empty() {
                    return Err(ConfigError::new(key, "time table has no rows"));
                }
                for (i, r) in rows.iter().enumerate() {
                    if !(r[0].is_finite() && r[1].is_finite()) {
                        return Err(ConfigError::new(
                            key,
                            format!("row {i} {r:?} is not finite"),
                        ));
                    }
                    if i > 0 && !(r[0] > rows[i - 1][0]) {
                        return Err(ConfigError::new(
                            key,
                            format!(
                                "times must be strictly increasing: row {i} has t = {} after t = {}",
                                r[0],
                                rows[i - 1][0]
                            ),
                        ));
                    }
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_interpolate_hold_and_validate() {
        let v = Value::Table(vec![[0.0, 300.0], [10.0, 500.0], [20.0, 500.0]]);
        v.validate("x").unwrap();
        assert_eq!(v.at(-5.0), 300.0);
        assert_eq!(v.at(0.0), 300.0);
        assert_eq!(v.at(5.0), 400.0);
        assert_eq!(v.at(10.0), 500.0);
        assert_eq!(v.at(1e9), 500.0);
        assert_eq!(Value::Constant(2.0).at(7.0), 2.0);
        let e = Value::Table(vec![[0.0, 1.0], [0.0, 2.0]])
            .validate("boundary[0].value")
            .unwrap_err();
        assert_eq!(e.key, "boundary[0].value");
        assert!(e.reason.contains("strictly increasing"), "{e}");
        assert!(Value::Table(vec![]).validate("k").is_err());
        assert!(Value::Table(vec![[0.0, f64::NAN]]).validate("k").is_err());
        assert!(Value::Constant(f64::INFINITY).validate("k").is_err());
    }

    #[test]
    fn integrals_are_exact_for_constants_and_tables() {
        assert_eq!(Value::Constant(2.0).integral(1.0, 4.0), 6.0);
        let v = Value::Table(vec![[0.0, 0.0], [10.0, 100.0], [20.0, 100.0]]);
        // Held at 0 before t = 0, ramp to 100 at 10, then 100.
        assert_eq!(v.integral(-5.0, 0.0), 0.0);
        assert!((v.integral(-5.0, 10.0) - 500.0).abs() < 1e-12);
        assert!((v.integral(2.0, 4.0) - 60.0).abs() < 1e-12);
        assert!((v.integral(5.0, 30.0) - (375.0 + 2000.0)).abs() < 1e-12);
        assert_eq!(v.integral(25.0, 30.0), 500.0);
        // Additive over any split.
        let whole = v.integral(-1.0, 27.0);
        let parts: f64 = (0..28)
            .map(|k| v.integral(f64::from(k) - 1.0, f64::from(k)))
            .sum();
        assert!((whole - parts).abs() < 1e-11, "{whole} vs {parts}");
        assert_eq!(Value::Table(vec![[3.0, 7.0]]).integral(0.0, 10.0), 70.0);
    }
}
