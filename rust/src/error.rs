//! The crate's one error type. It becomes a Python exception only in `bindings.rs`.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum CoreError {
    #[error("{what}: expected {expected}, got {got}")]
    Shape { what: &'static str, expected: String, got: String },
    #[error("{what}: value at index {index} is not finite ({value})")]
    NotFinite { what: &'static str, index: usize, value: f64 },
    #[error("{what}: {reason}")]
    Invalid { what: &'static str, reason: String },
}

pub type Result<T> = std::result::Result<T, CoreError>;

/// Fail with `NotFinite` at the first NaN or infinity in `values`.
pub fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(CoreError::NotFinite { what, index, value: values[index] }),
    }
}

/// Fail with `Shape` unless `values.len() == expected`.
pub fn check_len(what: &'static str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(CoreError::Shape { what, expected: format!("{expected} values"), got: format!("{}", values.len()) })
    }
}
