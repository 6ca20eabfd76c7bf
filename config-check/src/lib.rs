//! `config-check`: the one config-error type and the validation helpers with which each
//! server checks its own table (`[flow]`, `[solid]`, and the mesh specs inside them).
//!
//! A [`ConfigError`] names a dotted key relative to the table being checked
//! (`rock.permeability`, `boundary[1].tag`) and a reason for a person. The server binary
//! prefixes the table (`flow.`) with [`ConfigError::within`] and the file name when it
//! reports the error, so every message names the file, the full key and the reason.
//!
//! What it must not do: parse files, know any server's keys, or do physics.

/// A configuration error: which key (dotted, relative to the checked table) and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{key}`: {reason}")]
pub struct ConfigError {
    /// Dotted key path, e.g. `material.bulk_modulus`, `boundary[0].region`.
    pub key: String,
    /// What is wrong, for a person.
    pub reason: String,
}

impl ConfigError {
    /// An error for `key`.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> ConfigError {
        ConfigError {
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// The same error with `prefix.` in front of its key (the key of the enclosing table).
    pub fn within(self, prefix: &str) -> ConfigError {
        let key = match (prefix.is_empty(), self.key.is_empty()) {
            (true, _) => self.key,
            (false, true) => prefix.to_string(),
            (false, false) => format!("{prefix}.{}", self.key),
        };
        ConfigError {
            key,
            reason: self.reason,
        }
    }
}

/// `v` must be finite and > 0.
pub fn positive(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            key,
            format!("must be positive and finite, got {v}"),
        ))
    }
}

/// `v` must be finite and >= 0.
pub fn non_negative(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            key,
            format!("must be non-negative and finite, got {v}"),
        ))
    }
}

/// `v` must be finite.
pub fn finite(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(key, format!("must be finite, got {v}")))
    }
}

/// `v` must lie in the closed interval `[lo, hi]`.
pub fn in_range(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::new(
            key,
            format!("must be in [{lo}, {hi}], got {v}"),
        ))
    }
}

/// `[min, max]` with finite bounds and `min < max` (`min <= max` when `allow_empty`).
pub fn interval(key: &str, v: [f64; 2], allow_empty: bool) -> Result<(), ConfigError> {
    if !(v[0].is_finite() && v[1].is_finite()) {
        return Err(ConfigError::new(
            key,
            format!("bounds must be finite, got {v:?}"),
        ));
    }
    if v[1] < v[0] || (!allow_empty && v[1] == v[0]) {
        return Err(ConfigError::new(
            key,
            format!("needs min < max, got [{}, {}]", v[0], v[1]),
        ));
    }
    Ok(())
}

/// A list of `(time, value)` points must have finite entries and strictly increasing times.
pub fn time_table(key: &str, points: &[(f64, f64)]) -> Result<(), ConfigError> {
    if points.is_empty() {
        return Err(ConfigError::new(
            key,
            "needs at least one (time, value) point",
        ));
    }
    for (i, (t, v)) in points.iter().enumerate() {
        if !(t.is_finite() && v.is_finite()) {
            return Err(ConfigError::new(
                format!("{key}[{i}]"),
                format!("must be finite, got ({t}, {v})"),
            ));
        }
        if i > 0 && (*t <= points[i - 1].0 || t.is_nan()) {
            return Err(ConfigError::new(
                format!("{key}[{i}]"),
                format!(
                    "times must increase strictly, got {} then {t}",
                    points[i - 1].0
                ),
            ));
        }
    }
    Ok(())
}

/// The entry of `all` whose name (in `names`, same order) is `name`; otherwise an
/// error at `key`: ``unknown {what} `name`; expected one of a, b, c``.
pub fn one_of<T: Copy>(
    key: impl Into<String>,
    what: &str,
    name: &str,
    names: &[&str],
    all: &[T],
) -> Result<T, ConfigError> {
    names
        .iter()
        .position(|n| *n == name)
        .and_then(|i| all.get(i).copied())
        .ok_or_else(|| {
            ConfigError::new(
                key,
                format!(
                    "unknown {what} `{name}`; expected one of {}",
                    names.join(", ")
                ),
            )
        })
}

/// The statistic of a probe QoI over a set of entities (both servers' `[[qoi]]` `stat`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProbeStat {
    /// Volume- (region) or measure- (boundary) weighted mean.
    Mean,
    /// Smallest value over the entities (nodes, cells or particles).
    Min,
    /// Largest value over the entities.
    Max,
}

impl ProbeStat {
    /// Every statistic, in the order [`ProbeStat::NAMES`] lists them.
    pub const ALL: [ProbeStat; 3] = [ProbeStat::Mean, ProbeStat::Min, ProbeStat::Max];
    /// The names a config writes.
    pub const NAMES: [&'static str; 3] = ["mean", "min", "max"];

    /// The statistic of a config name, `None` if unknown.
    pub fn parse(name: &str) -> Option<ProbeStat> {
        Self::NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Self::ALL[i])
    }

    /// The statistic `name` at config key `key`, or an error naming the key.
    pub fn from_config(key: impl Into<String>, name: &str) -> Result<ProbeStat, ConfigError> {
        one_of(key, "stat", name, &Self::NAMES, &Self::ALL)
    }

    /// The config name.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn within_prefixes_the_key() {
        let e = ConfigError::new("rock.permeability", "bad").within("flow");
        assert_eq!(e.key, "flow.rock.permeability");
        assert_eq!(e.to_string(), "`flow.rock.permeability`: bad");
        assert_eq!(ConfigError::new("", "x").within("flow").key, "flow");
        assert_eq!(ConfigError::new("a", "x").within("").key, "a");
    }

    #[test]
    fn helpers_refuse_nan_infinity_and_out_of_range() {
        assert!(positive("k", 1.0).is_ok());
        for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(positive("k", v).is_err(), "{v}");
        }
        assert!(non_negative("k", 0.0).is_ok());
        assert!(non_negative("k", -1e-300).is_err());
        assert!(finite("k", f64::NAN).unwrap_err().reason.contains("NaN"));
        assert!(in_range("k", 0.5, 0.0, 1.0).is_ok());
        assert!(in_range("k", 1.5, 0.0, 1.0).is_err());
        assert!(interval("k", [0.0, 0.0], true).is_ok());
        assert!(interval("k", [0.0, 0.0], false).is_err());
        assert!(interval("k", [1.0, 0.0], true).is_err());
        assert!(time_table("t", &[(0.0, 1.0), (1.0, 2.0)]).is_ok());
        let e = time_table("t", &[(0.0, 1.0), (0.0, 2.0)]).unwrap_err();
        assert_eq!(e.key, "t[1]");
        assert!(time_table("t", &[]).is_err());
    }
}
