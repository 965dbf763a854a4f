//! The checks every section's resolution shares: numbers in range, and
//! an input file read into one line's error.

use super::error::{ConfigError, invalid};

pub(super) fn read(path: &str) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
        // a name with a newline in it must not break the one-line message
        path: if path.chars().any(char::is_control) {
            format!("{path:?}")
        } else {
            path.to_string()
        },
        message: e.to_string(),
    })
}

pub(super) fn positive(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, format!("must be a positive number, got {v}")))
    }
}

pub(super) fn non_negative(key: &str, v: f64) -> Result<f64, ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(
            key,
            format!("must be a non-negative number, got {v}"),
        ))
    }
}
