//! Resource limits of a solve, checked *before* the memory or time is spent: the states a
//! [`crate::StateStore`] may intern, an estimate of the memory it and the solver tables may hold,
//! the wall-clock seconds of one top-level call (solve, re-solve from a new state, evaluation), the
//! trials of LRTDP and the sweeps of every Gauss-Seidel iteration. Reaching one is
//! [`MdpError::Limit`], which names the limit, the `tandem plan` flag that raises it and, for
//! iterative procedures, the residual at which they stopped: a figure that did not reach its
//! tolerance is never returned as a value.

use std::time::Instant;

use serde::Serialize;

use crate::error::MdpError;

/// Which limit was reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Limit {
    /// States interned ([`Limits::max_states`]).
    States,
    /// Estimated bytes of the store and solver tables ([`Limits::max_memory_bytes`]).
    Memory,
    /// Wall-clock seconds of one call ([`Limits::max_seconds`]).
    Seconds,
    /// LRTDP trials of one solve ([`Limits::max_trials`]).
    Trials,
    /// Sweeps of one Gauss-Seidel iteration ([`Limits::max_sweeps`]).
    Sweeps,
}

impl Limit {
    /// The `tandem plan` flag that raises the limit.
    pub fn flag(self) -> &'static str {
        match self {
            Limit::States => "--max-states",
            Limit::Memory => "--max-memory-mb",
            Limit::Seconds => "--max-seconds",
            Limit::Trials => "--max-trials",
            Limit::Sweeps => "--max-sweeps",
        }
    }

    /// What is counted, for messages.
    pub fn name(self) -> &'static str {
        match self {
            Limit::States => "state",
            Limit::Memory => "memory",
            Limit::Seconds => "time",
            Limit::Trials => "trial",
            Limit::Sweeps => "sweep",
        }
    }
}

/// The limits of a solve (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Limits {
    /// States the store may intern.
    pub max_states: usize,
    /// Estimated heap bytes of the store and the solver tables.
    pub max_memory_bytes: usize,
    /// Wall-clock seconds of one top-level call.
    pub max_seconds: f64,
    /// LRTDP trials of one solve.
    pub max_trials: usize,
    /// Sweeps of one Gauss-Seidel iteration (value iteration, goal probabilities, evaluation).
    pub max_sweeps: usize,
}

impl Default for Limits {
    /// 20 million states, 2 GiB, 600 s, 1 million trials, 1 million sweeps.
    fn default() -> Self {
        Limits {
            max_states: 20_000_000,
            max_memory_bytes: 2 << 30,
            max_seconds: 600.0,
            max_trials: 1_000_000,
            max_sweeps: 1_000_000,
        }
    }
}

/// Estimated bytes the solvers keep per interned state besides the store (the value table and
/// the per-state scratch arrays of value iteration and evaluation).
pub const SOLVER_BYTES_PER_STATE: usize = 64;

/// A clock for [`Limits::max_seconds`], restarted at each top-level call.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    start: Instant,
    max_seconds: f64,
}

impl Clock {
    /// A clock started now.
    pub fn new(max_seconds: f64) -> Self {
        Clock {
            start: Instant::now(),
            max_seconds,
        }
    }

    /// Seconds since the start.
    pub fn elapsed(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Whether the time is up.
    pub fn expired(&self) -> bool {
        self.elapsed() > self.max_seconds
    }

    /// [`MdpError::Limit`] (seconds) when the time is up; `during` says what was running and
    /// `residual` how far it was from its tolerance.
    pub fn check(&self, during: &str, residual: Option<f64>) -> Result<(), MdpError> {
        if self.expired() {
            return Err(MdpError::Limit {
                limit: Limit::Seconds,
                value: format!("{} s", self.max_seconds),
                during: during.to_string(),
                residual,
            });
        }
        Ok(())
    }
}
