//! Errors of the simulated world.

use thiserror::Error;

/// Why a world, a user or a teacher could not be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// A configuration value is out of range or not finite.
    #[error("invalid configuration: `{field}` = {value}: {reason}")]
    InvalidConfig {
        /// The field's path, e.g. `perception.latency_ticks`.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the value must be.
        reason: &'static str,
    },
    /// The arm model (tandem-control) rejected a request.
    #[error("arm: {0}")]
    Arm(String),
    /// The teacher could not produce a demonstration.
    #[error("teacher: {0}")]
    Teacher(String),
}

/// Checks that `value` is finite and inside `[lo, hi]`.
pub(crate) fn check_range(
    field: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
) -> Result<(), SimError> {
    if !value.is_finite() {
        return Err(SimError::InvalidConfig {
            field,
            value,
            reason: "must be finite",
        });
    }
    if value < lo || value > hi {
        return Err(SimError::InvalidConfig {
            field,
            value,
            reason: "outside its allowed range (see the field's doc)",
        });
    }
    Ok(())
}

/// Checks that `value` is a probability.
pub(crate) fn check_prob(field: &'static str, value: f64) -> Result<(), SimError> {
    check_range(field, value, 0.0, 1.0)
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn check_pos(field: &'static str, value: f64) -> Result<(), SimError> {
    if !(value.is_finite() && value > 0.0) {
        return Err(SimError::InvalidConfig {
            field,
            value,
            reason: "must be finite and > 0",
        });
    }
    Ok(())
}
