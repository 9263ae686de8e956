//! The grounded task: what the solvers of `tandem-mdp` consume.
//!
//! A [`Task`] is a finite MDP given implicitly: states are sets of ground facts packed into a bitset
//! ([`State`]); each [`GroundAction`] has a precondition ([`Condition`]) and a list of [`Outcome`]s
//! whose probabilities sum to 1 (the PPDDL "remainder means no change" is an explicit outcome with no
//! effect). Conditional effects (`when`) survive grounding as [`Effect`]s with a condition that is
//! evaluated in the state *before* the action, as PPDDL 1.0 (Younes & Littman 2004, §2.3) prescribes.
//! Applying an outcome: first all deletes of the effects whose condition holds, then all adds
//! (so an atom both added and deleted ends up true), and the rewards of those effects are summed.

use serde::{Deserialize, Serialize};

/// A state: one bit per ground fluent fact (index into [`Task::facts`]).
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug, Default, Serialize, Deserialize)]
pub struct State {
    words: Vec<u64>,
}

impl State {
    /// The empty state (all facts false) for `n_facts` facts.
    pub fn empty(n_facts: usize) -> Self {
        State {
            words: vec![0; n_facts.div_ceil(64)],
        }
    }

    /// Whether fact `i` is true.
    #[inline]
    pub fn get(&self, i: u32) -> bool {
        let i = i as usize;
        (self.words[i / 64] >> (i % 64)) & 1 == 1
    }

    /// Sets fact `i` to `v`.
    #[inline]
    pub fn set(&mut self, i: u32, v: bool) {
        let i = i as usize;
        let m = 1u64 << (i % 64);
        if v {
            self.words[i / 64] |= m;
        } else {
            self.words[i / 64] &= !m;
        }
    }

    /// The packed words (64 facts a word, fact 0 in the lowest bit of word 0).
    pub fn words(&self) -> &[u64] {
        &self.words
    }

    /// Overwrites this state with packed `words` (as [`State::words`] gives them), reusing its
    /// allocation.
    #[inline]
    pub fn copy_from_words(&mut self, words: &[u64]) {
        self.words.clear();
        self.words.extend_from_slice(words);
    }

    /// Indices of the true facts, ascending.
    pub fn true_facts(&self) -> impl Iterator<Item = u32> + '_ {
        self.words.iter().enumerate().flat_map(|(w, &bits)| {
            (0..64u32)
                .filter(move |b| (bits >> b) & 1 == 1)
                .map(move |b| w as u32 * 64 + b)
        })
    }
}

/// A ground condition over fluent facts (static facts are folded away during grounding).
#[derive(Clone, PartialEq, Debug, Serialize, Deserialize)]
pub enum Condition {
    /// Always true.
    True,
    /// Always false.
    False,
    /// Conjunction of literals: all `pos` true and all `neg` false (the common, fast case).
    Lits {
        /// Facts that must be true.
        pos: Vec<u32>,
        /// Facts that must be false.
        neg: Vec<u32>,
    },
    /// All must hold.
    And(Vec<Condition>),
    /// At least one must hold.
    Or(Vec<Condition>),
    /// Negation.
    Not(Box<Condition>),
}

impl Condition {
    /// Evaluates the condition in `s`.
    pub fn holds(&self, s: &State) -> bool {
        match self {
            Condition::True => true,
            Condition::False => false,
            Condition::Lits { pos, neg } => {
                pos.iter().all(|&f| s.get(f)) && neg.iter().all(|&f| !s.get(f))
            }
            Condition::And(cs) => cs.iter().all(|c| c.holds(s)),
            Condition::Or(cs) => cs.iter().any(|c| c.holds(s)),
            Condition::Not(c) => !c.holds(s),
        }
    }
}

/// One (possibly conditional) effect of an outcome.
#[derive(Clone, PartialEq, Debug, Serialize, Deserialize)]
pub struct Effect {
    /// Evaluated in the state before the action; `Condition::True` for unconditional effects.
    pub cond: Condition,
    /// Facts made true.
    pub add: Vec<u32>,
    /// Facts made false.
    pub del: Vec<u32>,
    /// Reward collected when this effect fires (`increase (reward)` positive, `decrease` negative).
    pub reward: f64,
}

/// One probabilistic outcome of a ground action.
#[derive(Clone, PartialEq, Debug, Serialize, Deserialize)]
pub struct Outcome {
    /// Probability of this outcome; the outcomes of an action sum to 1 (within 1e-9).
    pub prob: f64,
    /// The effects of this outcome, applied together.
    pub effects: Vec<Effect>,
}

impl Outcome {
    /// Applies the outcome to `s`: deletes, then adds, of every effect whose condition holds in `s`.
    /// Returns the successor and the reward collected.
    pub fn apply(&self, s: &State) -> (State, f64) {
        let mut next = State::default();
        let reward = self.apply_into(s, &mut next, &mut Vec::new());
        (next, reward)
    }

    /// [`Outcome::apply`] into `next` (overwritten, its allocation reused), with `adds` as scratch
    /// space; returns the reward. What a solver expanding many states calls.
    pub fn apply_into(&self, s: &State, next: &mut State, adds: &mut Vec<u32>) -> f64 {
        next.copy_from_words(s.words());
        adds.clear();
        let mut reward = 0.0;
        for e in &self.effects {
            if e.cond.holds(s) {
                for &d in &e.del {
                    next.set(d, false);
                }
                adds.extend_from_slice(&e.add);
                reward += e.reward;
            }
        }
        for &a in adds.iter() {
            next.set(a, true);
        }
        reward
    }
}

/// A ground action: a schema instantiated with objects.
#[derive(Clone, PartialEq, Debug, Serialize, Deserialize)]
pub struct GroundAction {
    /// Printable name, PDDL style: `move-car l-1-1 l-1-2` (schema name then arguments, lower case).
    pub name: String,
    /// Index of the schema in the domain's action list.
    pub schema: usize,
    /// Argument objects, by name.
    pub args: Vec<String>,
    /// Precondition over fluent facts.
    pub pre: Condition,
    /// Outcomes, probabilities summing to 1.
    pub outcomes: Vec<Outcome>,
}

impl GroundAction {
    /// Whether the action is applicable in `s`.
    pub fn applicable(&self, s: &State) -> bool {
        self.pre.holds(s)
    }
}

/// The optimisation metric the problem declares.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Serialize, Deserialize)]
pub enum Metric {
    /// `(:metric maximize (reward))`.
    MaximizeReward,
    /// `(:metric minimize (reward))` or a cost-like metric.
    MinimizeReward,
    /// No metric given.
    None,
}

/// A grounded probabilistic planning task.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Task {
    /// Domain name.
    pub domain: String,
    /// Problem name.
    pub problem: String,
    /// Printable ground fluent facts, e.g. `(vehicle-at l-1-1)`; a state bit per entry.
    pub facts: Vec<String>,
    /// Reachable ground actions (relaxed reachability from the initial state).
    pub actions: Vec<GroundAction>,
    /// Initial state.
    pub init: State,
    /// Goal condition; reaching it ends the episode.
    pub goal: Condition,
    /// `(:goal-reward r)`, paid once on reaching the goal; 0 if absent.
    pub goal_reward: f64,
    /// The declared metric.
    pub metric: Metric,
    /// Whether the domain declares `:rewards` or any action changes the reward.
    pub has_rewards: bool,
}

impl Task {
    /// Index of a fact by its printable name (`(at a b)`, case-insensitive), if it is a fluent fact.
    pub fn fact_index(&self, name: &str) -> Option<u32> {
        let n = name.to_ascii_lowercase();
        self.facts.iter().position(|f| *f == n).map(|i| i as u32)
    }

    /// Whether `s` satisfies the goal.
    pub fn is_goal(&self, s: &State) -> bool {
        self.goal.holds(s)
    }

    /// The ground actions applicable in `s`, as indices into [`Task::actions`].
    pub fn applicable<'a>(&'a self, s: &'a State) -> impl Iterator<Item = usize> + 'a {
        self.actions
            .iter()
            .enumerate()
            .filter(move |(_, a)| a.applicable(s))
            .map(|(i, _)| i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bitset_roundtrip() {
        let mut s = State::empty(130);
        s.set(0, true);
        s.set(64, true);
        s.set(129, true);
        assert!(s.get(0) && s.get(64) && s.get(129) && !s.get(1));
        assert_eq!(s.true_facts().collect::<Vec<_>>(), vec![0, 64, 129]);
        s.set(64, false);
        assert!(!s.get(64));
    }

    #[test]
    fn add_wins_over_delete_and_conditions_read_old_state() {
        let o = Outcome {
            prob: 1.0,
            effects: vec![
                Effect {
                    cond: Condition::True,
                    add: vec![0],
                    del: vec![0, 1],
                    reward: -1.0,
                },
                Effect {
                    cond: Condition::Lits {
                        pos: vec![1],
                        neg: vec![],
                    },
                    add: vec![2],
                    del: vec![],
                    reward: 5.0,
                },
            ],
        };
        let mut s = State::empty(3);
        s.set(1, true);
        let (n, r) = o.apply(&s);
        assert!(n.get(0) && !n.get(1) && n.get(2));
        assert_eq!(r, 4.0);
    }
}
