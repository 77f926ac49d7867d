//! The error type of `stereotype-geom`.

use thiserror::Error;

/// Errors returned by the geometry routines of this crate.
///
/// Degenerate *data* (collinear points, a singular system) is usually reported through the
/// `Option`/`Result` of the routine concerned with one of these variants naming the reason.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum GeomError {
    /// Fewer correspondences than the minimal set the estimator needs.
    #[error("{what}: need at least {needed} correspondences, got {got}")]
    TooFewPoints {
        /// The estimator or routine.
        what: &'static str,
        /// The minimum required.
        needed: usize,
        /// The number supplied.
        got: usize,
    },
    /// Two input slices that must have equal lengths do not.
    #[error("{what}: length mismatch ({a} vs {b})")]
    LengthMismatch {
        /// The routine.
        what: &'static str,
        /// Length of the first input.
        a: usize,
        /// Length of the second input.
        b: usize,
    },
    /// The input configuration is degenerate for this estimator (e.g. collinear points).
    #[error("{what}: degenerate input: {reason}")]
    Degenerate {
        /// The routine.
        what: &'static str,
        /// Why the input is degenerate.
        reason: String,
    },
    /// A non-finite value (NaN or infinity) appeared in the input.
    #[error("{what}: non-finite input value")]
    NonFinite {
        /// The routine.
        what: &'static str,
    },
    /// A parameter struct failed validation.
    #[error("invalid parameter {field}: {reason}")]
    InvalidParam {
        /// The parameter name.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// An iterative solver failed (a singular normal matrix, a non-finite cost).
    #[error("{what}: solver failed: {reason}")]
    SolverFailed {
        /// The routine.
        what: &'static str,
        /// Why.
        reason: String,
    },
}
