//! Errors of the solvers.

use thiserror::Error;

/// What can go wrong while solving or evaluating a task.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MdpError {
    /// A state whose bitset length does not match the task (it was built for another task).
    #[error("state has {got} words but the task has {expected} facts ({want} words)")]
    StateSize {
        /// Words in the given state.
        got: usize,
        /// Facts of the task.
        expected: usize,
        /// Words the task needs.
        want: usize,
    },
    /// Some transition has a negative cost (an action with a positive reward) where the method
    /// needs non-negative costs (heuristic search, determinised search, the `cost` criterion).
    #[error(
        "action `{action}` has a positive reward ({reward}), i.e. a negative cost: {what} needs \
         non-negative costs"
    )]
    NegativeCost {
        /// Ground action name.
        action: String,
        /// Its reward.
        reward: f64,
        /// The method that refused.
        what: &'static str,
    },
    /// Value iteration did not converge: the criterion is unbounded (a cycle of positive reward) or
    /// the iteration cap was hit.
    #[error(
        "value iteration did not converge after {sweeps} sweeps (residual {residual:e}): {why}"
    )]
    NoConvergence {
        /// Sweeps done.
        sweeps: usize,
        /// Last residual.
        residual: f64,
        /// Likely reason.
        why: &'static str,
    },
    /// The reachable state space exceeds the configured limit.
    #[error("more than {limit} states reachable; raise the limit or use a heuristic solver")]
    TooManyStates {
        /// The limit.
        limit: usize,
    },
    /// A bad argument (e.g. a dead-end penalty that is not positive and finite).
    #[error("invalid argument: {0}")]
    Invalid(String),
    /// Writing an output file failed.
    #[error("cannot write {path}: {msg}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        msg: String,
    },
}
