//! Parameter validation errors shared by every crate's configuration.

/// A parameter outside its allowed range: names the key, the value and what was expected.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("`{key}` = {value}: expected {expected}")]
pub struct ParamError {
    /// Dotted key path, e.g. `model.slider.max_speed_mps`.
    pub key: String,
    /// The offending value, as written.
    pub value: String,
    /// What was expected.
    pub expected: String,
}

impl ParamError {
    /// A new error.
    pub fn new(key: String, value: impl core::fmt::Display, expected: String) -> Self {
        Self { key, value: value.to_string(), expected }
    }

    fn join(prefix: &str, name: &str) -> String {
        if prefix.is_empty() { name.to_string() } else { format!("{prefix}.{name}") }
    }

    /// Push an error unless `v` is finite and > 0.
    pub fn positive(errs: &mut Vec<ParamError>, prefix: &str, name: &str, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            errs.push(Self::new(Self::join(prefix, name), v, "a finite number > 0".into()));
        }
    }

    /// Push an error unless `v` is finite and ≥ 0.
    pub fn non_negative(errs: &mut Vec<ParamError>, prefix: &str, name: &str, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            errs.push(Self::new(Self::join(prefix, name), v, "a finite number ≥ 0".into()));
        }
    }

    /// Push an error unless `lo ≤ v ≤ hi`.
    pub fn in_range(errs: &mut Vec<ParamError>, prefix: &str, name: &str, v: f64, lo: f64, hi: f64) {
        if !(v.is_finite() && v >= lo && v <= hi) {
            errs.push(Self::new(Self::join(prefix, name), v, format!("a number in [{lo}, {hi}]")));
        }
    }
}
