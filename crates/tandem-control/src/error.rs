//! Error type of the control crate.

/// Everything that can go wrong when building systems, solving LQT problems or configuring the
/// arm, tracker and limiter. Every variant says what was wrong and where (time step, matrix name).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A horizon (number of time steps) of zero was given; an LQT problem needs at least one step.
    #[error("horizon must be at least 1 time step, got 0 ({what})")]
    EmptyHorizon {
        /// Which input had no time steps.
        what: &'static str,
    },
    /// Two inputs do not have compatible dimensions.
    #[error("dimension mismatch in {what}: expected {expected}, got {got}")]
    Dimension {
        /// Which input (and time step) was wrong.
        what: String,
        /// The expected shape.
        expected: String,
        /// The shape that was given.
        got: String,
    },
    /// An input contains NaN or an infinite value.
    #[error("{what} contains a non-finite value (NaN or infinite)")]
    NonFinite {
        /// Which input (and time step) was wrong.
        what: String,
    },
    /// A weight matrix is not symmetric positive (semi-)definite.
    #[error("{what} is not symmetric positive {kind}")]
    NotPositiveDefinite {
        /// Which matrix (and time step) was wrong.
        what: String,
        /// "definite" (R, H) or "semi-definite" (Q).
        kind: &'static str,
    },
    /// A scalar parameter is out of its valid range.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    /// The fixed-size solver was asked for a system whose size does not match its const generics.
    #[error("fixed-size solver for {expected} cannot take a system of size {got}")]
    FixedSize {
        /// The solver's (state, control) sizes.
        expected: String,
        /// The system's (state, control) sizes.
        got: String,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, ControlError>;

/// Returns an error if any entry of `values` is not finite.
pub(crate) fn check_finite<'a>(
    values: impl IntoIterator<Item = &'a f64>,
    what: impl FnOnce() -> String,
) -> Result<()> {
    if values.into_iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ControlError::NonFinite { what: what() })
    }
}

/// Returns an error naming the first parameter that is not finite and ≥ 0 (`strict = false`) or
/// not finite and > 0 (`strict = true`).
pub(crate) fn check_params(params: &[(&'static str, f64)], strict: bool) -> Result<()> {
    for &(name, v) in params {
        let ok = v.is_finite() && if strict { v > 0.0 } else { v >= 0.0 };
        if !ok {
            let bound = if strict { "> 0" } else { ">= 0" };
            return Err(ControlError::InvalidParameter {
                name,
                reason: format!("must be finite and {bound}, got {v}"),
            });
        }
    }
    Ok(())
}
