//! Hand-built tasks for the unit tests (small MDPs with known values).

use tandem_ppddl::{Condition, Effect, GroundAction, Metric, Outcome, State, Task};

/// A builder: facts by name, actions from (pre facts, [(prob, add, del, reward)]).
pub struct B {
    pub facts: Vec<String>,
    pub actions: Vec<GroundAction>,
}

impl B {
    pub fn new(facts: &[&str]) -> Self {
        B {
            facts: facts.iter().map(|f| format!("({f})")).collect(),
            actions: Vec::new(),
        }
    }
    fn f(&self, name: &str) -> u32 {
        self.facts
            .iter()
            .position(|x| *x == format!("({name})"))
            .expect("fact") as u32
    }
    /// Adds an action with positive preconditions `pre` and outcomes (prob, adds, dels, reward).
    pub fn act(mut self, name: &str, pre: &[&str], outs: &[(f64, &[&str], &[&str], f64)]) -> Self {
        let pre = Condition::Lits {
            pos: pre.iter().map(|p| self.f(p)).collect(),
            neg: vec![],
        };
        let outcomes = outs
            .iter()
            .map(|(p, add, del, r)| Outcome {
                prob: *p,
                effects: vec![Effect {
                    cond: Condition::True,
                    add: add.iter().map(|a| self.f(a)).collect(),
                    del: del.iter().map(|d| self.f(d)).collect(),
                    reward: *r,
                }],
            })
            .collect();
        self.actions.push(GroundAction {
            name: name.to_string(),
            schema: 0,
            args: vec![],
            pre,
            outcomes,
        });
        self
    }
    /// The task: initial facts, goal facts, goal reward.
    pub fn task(self, init: &[&str], goal: &[&str], goal_reward: f64) -> Task {
        let mut s = State::empty(self.facts.len());
        for i in init {
            s.set(self.f(i), true);
        }
        let goal = Condition::Lits {
            pos: goal.iter().map(|g| self.f(g)).collect(),
            neg: vec![],
        };
        Task {
            domain: "hand".into(),
            problem: "built".into(),
            facts: self.facts,
            actions: self.actions,
            init: s,
            goal,
            goal_reward,
            metric: Metric::MaximizeReward,
            has_rewards: true,
        }
    }
}

/// Chain at0 -> at1 -> at2 (goal); each `step` succeeds with probability 1/2 (else no change):
/// expected 4 actions.
pub fn chain() -> Task {
    B::new(&["at0", "at1", "at2"])
        .act(
            "step0",
            &["at0"],
            &[(0.5, &["at1"], &["at0"], 0.0), (0.5, &[], &[], 0.0)],
        )
        .act(
            "step1",
            &["at1"],
            &[(0.5, &["at2"], &["at1"], 0.0), (0.5, &[], &[], 0.0)],
        )
        .task(&["at0"], &["at2"], 0.0)
}

/// Two-action gamble: `safe` reaches the goal surely in 3 steps (s0 -> a -> b -> goal); `risky`
/// reaches it in 1 step with 0.9, else a dead end (no action applies).
pub fn gamble() -> Task {
    B::new(&["s0", "a", "b", "goal", "dead"])
        .act("safe0", &["s0"], &[(1.0, &["a"], &["s0"], 0.0)])
        .act("safe1", &["a"], &[(1.0, &["b"], &["a"], 0.0)])
        .act("safe2", &["b"], &[(1.0, &["goal"], &["b"], 0.0)])
        .act(
            "risky",
            &["s0"],
            &[
                (0.9, &["goal"], &["s0"], 0.0),
                (0.1, &["dead"], &["s0"], 0.0),
            ],
        )
        .task(&["s0"], &["goal"], 10.0)
}

/// No sure way to the goal: `a` reaches it with 0.5 at cost 1 (else a dead end), `b` with 0.5
/// through an extra step (cost 2 given success), `c` with 0.4, and `wait` loops in place (it keeps
/// the goal probability, and is free under the reward criterion: a zero-cost cycle).
pub fn unsure() -> Task {
    B::new(&["s0", "mid", "goal", "dead"])
        .act(
            "a",
            &["s0"],
            &[
                (0.5, &["goal"], &["s0"], -1.0),
                (0.5, &["dead"], &["s0"], -1.0),
            ],
        )
        .act(
            "b",
            &["s0"],
            &[
                (0.5, &["mid"], &["s0"], -1.0),
                (0.5, &["dead"], &["s0"], -1.0),
            ],
        )
        .act("b2", &["mid"], &[(1.0, &["goal"], &["mid"], -1.0)])
        .act(
            "c",
            &["s0"],
            &[
                (0.4, &["goal"], &["s0"], -1.0),
                (0.6, &["dead"], &["s0"], -1.0),
            ],
        )
        .act("wait", &["s0"], &[(1.0, &[], &[], 0.0)])
        .task(&["s0"], &["goal"], 10.0)
}

/// No sure way to the goal and no free action: `a` reaches it with 0.5, `c` with 0.4 (else dead).
pub fn unsure_costly() -> Task {
    B::new(&["s0", "goal", "dead"])
        .act(
            "c",
            &["s0"],
            &[
                (0.4, &["goal"], &["s0"], -1.0),
                (0.6, &["dead"], &["s0"], -1.0),
            ],
        )
        .act(
            "a",
            &["s0"],
            &[
                (0.5, &["goal"], &["s0"], -1.0),
                (0.5, &["dead"], &["s0"], -1.0),
            ],
        )
        .task(&["s0"], &["goal"], 10.0)
}
