//! The value table shared by the solvers: per interned state, the value, the goal probability, the
//! decided action and whether the state is solved (its value and action are final).

use crate::store::StateId;

/// Marker for "no action" in [`Values::act`].
pub const NO_ACTION: u32 = u32::MAX;

/// Per-state solver output, indexed by [`StateId`]; grows with the store.
#[derive(Clone, Debug, Default)]
pub struct Values {
    /// Internal value: expected cost to go (minimisation form, see [`crate::objective`]); in the
    /// lexicographic model, conditioned on reaching the goal; +inf where the goal is unreachable.
    pub v: Vec<f64>,
    /// Probability of reaching the goal from the state under the decided policy.
    pub p: Vec<f64>,
    /// Decided ground action (index into `Task::actions`), or [`NO_ACTION`] (goal, dead end, give up).
    pub act: Vec<u32>,
    /// Whether the state's entries are final.
    pub solved: Vec<bool>,
    /// Whether `v` holds an estimate (heuristic or backed up) for the state.
    pub known: Vec<bool>,
}

impl Values {
    /// Grows the table to `n` states (new entries unknown, unsolved).
    pub fn grow(&mut self, n: usize) {
        if self.v.len() < n {
            self.v.resize(n, 0.0);
            self.p.resize(n, 0.0);
            self.act.resize(n, NO_ACTION);
            self.solved.resize(n, false);
            self.known.resize(n, false);
        }
    }

    /// Whether state `s` is solved.
    #[inline]
    pub fn is_solved(&self, s: StateId) -> bool {
        self.solved.get(s as usize).copied().unwrap_or(false)
    }

    /// The decided action of a solved state.
    #[inline]
    pub fn action(&self, s: StateId) -> Option<usize> {
        match self.act.get(s as usize) {
            Some(&a) if a != NO_ACTION && self.is_solved(s) => Some(a as usize),
            _ => None,
        }
    }
}
