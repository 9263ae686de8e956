//! Human-readable rendering of a grounded [`Task`] (for debugging and `--verbose` output).

use crate::task::{Condition, State, Task};
use std::fmt::Write;

impl Task {
    /// The true facts of `s`, space separated, e.g. `(at-foot) (shoe-grasped)`.
    pub fn state_to_string(&self, s: &State) -> String {
        s.true_facts()
            .filter_map(|f| self.facts.get(f as usize).map(String::as_str))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The state in which exactly `facts` (printable names such as `(at-foot)`, case-insensitive)
    /// are true. Errors with the first name that is not a fluent fact of this task (static facts
    /// and facts unreachable from the problem's `:init` are not state variables).
    pub fn state_from_facts<S: AsRef<str>>(&self, facts: &[S]) -> Result<State, String> {
        let mut s = State::empty(self.facts.len());
        for f in facts {
            let f = f.as_ref();
            match self.fact_index(f) {
                Some(i) => s.set(i, true),
                None => return Err(format!("`{f}` is not a fluent fact of this task")),
            }
        }
        Ok(s)
    }

    /// Renders a condition with fact names, e.g. `(and (at a) (not (ok)))`.
    pub fn condition_to_string(&self, c: &Condition) -> String {
        let name = |f: &u32| {
            self.facts
                .get(*f as usize)
                .cloned()
                .unwrap_or_else(|| format!("#{f}"))
        };
        match c {
            Condition::True => "true".into(),
            Condition::False => "false".into(),
            Condition::Lits { pos, neg } => {
                let mut parts: Vec<String> = pos.iter().map(name).collect();
                parts.extend(neg.iter().map(|f| format!("(not {})", name(f))));
                if parts.len() == 1 {
                    parts.remove(0)
                } else {
                    format!("(and {})", parts.join(" "))
                }
            }
            Condition::And(cs) => format!(
                "(and {})",
                cs.iter()
                    .map(|c| self.condition_to_string(c))
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
            Condition::Or(cs) => format!(
                "(or {})",
                cs.iter()
                    .map(|c| self.condition_to_string(c))
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
            Condition::Not(c) => format!("(not {})", self.condition_to_string(c)),
        }
    }

    /// A multi-line listing of the task: facts, initial state, goal, every action with its
    /// precondition and outcomes (probability, conditional adds/deletes, reward).
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "domain {} problem {}", self.domain, self.problem);
        let _ = writeln!(s, "facts ({}): {}", self.facts.len(), self.facts.join(" "));
        let init: Vec<&str> = self
            .init
            .true_facts()
            .map(|f| self.facts[f as usize].as_str())
            .collect();
        let _ = writeln!(s, "init: {}", init.join(" "));
        let _ = writeln!(
            s,
            "goal: {} (reward {})",
            self.condition_to_string(&self.goal),
            self.goal_reward
        );
        for a in &self.actions {
            let _ = writeln!(
                s,
                "action {}: pre {}",
                a.name,
                self.condition_to_string(&a.pre)
            );
            for o in &a.outcomes {
                let _ = write!(s, "  {:.6}:", o.prob);
                if o.effects.is_empty() {
                    let _ = write!(s, " no change");
                }
                for e in &o.effects {
                    let _ = write!(s, " [");
                    if e.cond != Condition::True {
                        let _ = write!(s, "when {} ", self.condition_to_string(&e.cond));
                    }
                    let adds: Vec<&str> = e
                        .add
                        .iter()
                        .map(|&f| self.facts[f as usize].as_str())
                        .collect();
                    let dels: Vec<String> = e
                        .del
                        .iter()
                        .map(|&f| format!("-{}", self.facts[f as usize]))
                        .collect();
                    let _ = write!(
                        s,
                        "{}",
                        adds.into_iter()
                            .map(String::from)
                            .chain(dels)
                            .collect::<Vec<_>>()
                            .join(" ")
                    );
                    if e.reward != 0.0 {
                        let _ = write!(s, " reward {}", e.reward);
                    }
                    let _ = write!(s, "]");
                }
                let _ = writeln!(s);
            }
        }
        s
    }
}
