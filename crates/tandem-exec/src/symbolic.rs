//! The symbolic side of the executive: mapping predicates and the executive's memory to the grounded
//! task's [`State`] bitset and back.
//!
//! Observable facts come from the abstraction ([`Predicates`], the task package's observed
//! predicates); the memory facts (the shoe package's `(informed)`, `(failed)` and
//! `(repeated-failure)`) cannot be observed and are kept by the executive
//! ([`Memory`]). After an action the executive takes the memory facts from the most probable
//! predicted successor that agrees with the observation on every observable fact (the model's own
//! bookkeeping); when the observation was not predicted at all it applies the domain's rules
//! directly ([`Memory::after_unpredicted`]).

use crate::abstraction::Predicates;
use crate::outcome::Successor;
use tandem_ppddl::{State, Task};

/// Error: the task lacks a fact the package names.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the grounded task has no fluent fact {0} (named by the task package)")]
pub struct MissingFact(pub String);

/// The executive's memory facts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Memory {
    /// `(informed)`: the robot has just told the user what it will do.
    pub informed: bool,
    /// `(failed)`: a motion failed once in this episode.
    pub failed: bool,
    /// `(repeated-failure)`: a second motion failed.
    pub repeated_failure: bool,
}

impl Memory {
    /// The domain's rules, for an outcome the model did not predict: inform sets `(informed)`, a
    /// motion clears it; a failed motion sets `(failed)`, and `(repeated-failure)` if `(failed)` was
    /// already set.
    pub fn after_unpredicted(
        self,
        was_inform: bool,
        was_motion: bool,
        motion_failed: bool,
    ) -> Memory {
        let mut m = self;
        if was_inform {
            m.informed = true;
        }
        if was_motion {
            m.informed = false;
            if motion_failed {
                if m.failed {
                    m.repeated_failure = true;
                }
                m.failed = true;
            }
        }
        m
    }
}

/// Indices of the package's observable and memory facts in a grounded [`Task`].
#[derive(Clone, Debug)]
pub struct FactMap {
    n_facts: usize,
    /// Per observable predicate of the package (its order): the fact index.
    observed: Vec<u32>,
    informed: u32,
    failed: u32,
    repeated_failure: u32,
}

impl FactMap {
    /// Looks the package's facts up in `task`; fails if one is missing.
    pub fn new(task: &Task, pkg: &crate::task::TaskPackage) -> Result<FactMap, MissingFact> {
        let get = |n: &str| {
            let f = format!("({n})");
            task.fact_index(&f).ok_or(MissingFact(f))
        };
        Ok(FactMap {
            n_facts: task.facts.len(),
            observed: pkg
                .predicates
                .iter()
                .map(|p| get(&p.fact))
                .collect::<Result<_, _>>()?,
            informed: get(&pkg.memory.informed)?,
            failed: get(&pkg.memory.failed)?,
            repeated_failure: get(&pkg.memory.repeated_failure)?,
        })
    }

    /// The state for observed predicates and memory.
    pub fn to_state(&self, p: &Predicates, m: &Memory) -> State {
        let mut s = State::empty(self.n_facts);
        for (i, &f) in self.observed.iter().enumerate() {
            s.set(f, p.get(i));
        }
        s.set(self.informed, m.informed);
        s.set(self.failed, m.failed);
        s.set(self.repeated_failure, m.repeated_failure);
        s
    }

    /// The observable predicates of a state.
    pub fn predicates(&self, s: &State) -> Predicates {
        let mut p = Predicates::default();
        for (i, &f) in self.observed.iter().enumerate() {
            p.set(i, s.get(f));
        }
        p
    }

    /// The memory facts of a state.
    pub fn memory(&self, s: &State) -> Memory {
        Memory {
            informed: s.get(self.informed),
            failed: s.get(self.failed),
            repeated_failure: s.get(self.repeated_failure),
        }
    }

    /// The names of the observable facts that hold in `s` (memory facts left out).
    pub fn observable_facts<'t>(&self, task: &'t Task, s: &State) -> Vec<&'t str> {
        self.observed
            .iter()
            .filter(|&&f| s.get(f))
            .filter_map(|&f| task.facts.get(f as usize).map(String::as_str))
            .collect()
    }

    /// Whether two states agree on every observable fact.
    pub fn same_observables(&self, a: &State, b: &State) -> bool {
        self.predicates(a) == self.predicates(b)
    }

    /// The memory after an action: from the most probable predicted successor that agrees with the
    /// observed predicates, else by [`Memory::after_unpredicted`].
    pub fn memory_after(
        &self,
        predicted: &[Successor],
        observed: &Predicates,
        before: Memory,
        was_inform: bool,
        was_motion: bool,
        motion_failed: bool,
    ) -> Memory {
        let obs = self.to_state(observed, &before);
        predicted
            .iter()
            .find(|x| self.same_observables(&x.state, &obs))
            .map(|x| self.memory(&x.state))
            .unwrap_or_else(|| before.after_unpredicted(was_inform, was_motion, motion_failed))
    }
}

/// The printable true facts of a state.
pub fn facts_of(task: &Task, s: &State) -> Vec<String> {
    s.true_facts()
        .filter_map(|i| task.facts.get(i as usize).cloned())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_rules() {
        let m = Memory::default().after_unpredicted(true, false, false);
        assert!(m.informed);
        let m = m.after_unpredicted(false, true, true);
        assert!(!m.informed && m.failed && !m.repeated_failure);
        let m = m.after_unpredicted(false, true, true);
        assert!(m.repeated_failure);
    }
}
