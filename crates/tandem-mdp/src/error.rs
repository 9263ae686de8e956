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
    /// Some transition has a negative cost (an action with a positive reward, or a negative one
    /// under `(:metric minimize (reward))`) where the method needs non-negative costs (heuristic
    /// search, determinised search, the `cost` criterion).
    #[error(
        "action `{action}` has a reward of {reward}, i.e. a negative cost under the problem's \
         metric: {what} needs non-negative costs"
    )]
    NegativeCost {
        /// Ground action name.
        action: String,
        /// Its reward.
        reward: f64,
        /// The method that refused.
        what: &'static str,
    },
    /// Value iteration diverged: the criterion is unbounded (a cycle of positive reward).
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
    /// A [`crate::Limits`] bound stopped the computation before its tolerance was reached.
    #[error(
        "{during}: {} limit reached ({value}){}; raise it with {}",
        limit.name(),
        residual.map(|r| format!(", stopped at residual {r:.3e}")).unwrap_or_default(),
        limit.flag()
    )]
    Limit {
        /// The limit.
        limit: crate::limits::Limit,
        /// Its value, with unit.
        value: String,
        /// What was running.
        during: String,
        /// How far the iteration was from its tolerance (iterative procedures).
        residual: Option<f64>,
    },
    /// A reward (or the goal reward) outside the range the solvers handle exactly.
    #[error(
        "{what} is {value:e}, outside ±{max:e}: expected totals would overflow or lose their \
         precision; rescale the rewards"
    )]
    RewardRange {
        /// Which reward.
        what: String,
        /// Its value.
        value: f64,
        /// The bound.
        max: f64,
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
