//! Optimisation criteria and dead-end handling, reduced to one internal form: minimise the expected
//! total cost until the goal, with a terminal value at goal states.
//!
//! - [`Criterion::Reward`]: maximise the expected total reward; the `:goal-reward` is paid on reaching
//!   the goal, where the episode ends. Internally cost = -reward and the goal's terminal value is
//!   -goal_reward.
//! - [`Criterion::Cost`]: stochastic shortest path (Bertsekas & Tsitsiklis 1991). Each action costs 1,
//!   or minus its reward when the domain has actions that change the reward (the IPPC tireworlds
//!   declare `:rewards` only for the goal reward, so they get unit costs); the goal reward is ignored.
//!
//! Dead ends (states from which the goal cannot be reached) are handled by [`DeadEnds`]:
//! - [`DeadEnds::Lexicographic`] (default): first maximise the probability of reaching the goal
//!   (MaxProb), then, among the policies that attain it, optimise the criterion *conditioned on
//!   reaching the goal* (Kolobov, Mausam & Weld, "A theory of goal-oriented MDPs with dead ends",
//!   UAI 2012). See [`crate::vi`] for the exact procedure.
//! - [`DeadEnds::Penalty`]: the agent may give up in any state at a fixed cost D (a dead end costs D),
//!   i.e. V(s) = min(D, min_a Q(s, a)) (the fSSPUDE model of the same paper), for comparison with
//!   planners that use a fixed dead-end penalty.

use serde::{Deserialize, Serialize};
use tandem_ppddl::Task;

use crate::error::MdpError;
use crate::store::Transition;

/// What the policy optimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Criterion {
    /// Maximise the expected total reward (action rewards plus the goal reward).
    Reward,
    /// Minimise the expected cost to the goal (unit action costs, or minus the action rewards).
    Cost,
}

impl Criterion {
    /// Lower-case name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Reward => "reward",
            Criterion::Cost => "cost",
        }
    }
}

/// How states from which the goal is unreachable are treated.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum DeadEnds {
    /// Maximise the goal probability first, then the criterion conditioned on reaching the goal.
    Lexicographic,
    /// Giving up (or being stuck) costs this much (in criterion units); V = min(D, min_a Q).
    Penalty(f64),
}

/// The internal minimisation form of a (criterion, dead-end) choice for one task.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Objective {
    /// The criterion.
    pub criterion: Criterion,
    /// Dead-end treatment.
    pub dead_ends: DeadEnds,
    /// Whether every action costs 1 (cost criterion on a task whose actions carry no reward).
    pub unit_cost: bool,
    /// Terminal cost at goal states (-goal_reward for the reward criterion, 0 for cost).
    pub goal_value: f64,
    /// Whether some transition has a negative cost.
    pub has_negative_cost: bool,
    /// Whether some transition has zero cost.
    pub has_zero_cost: bool,
}

impl Objective {
    /// The objective of `criterion` with `dead_ends` on `task`.
    pub fn new(task: &Task, criterion: Criterion, dead_ends: DeadEnds) -> Result<Self, MdpError> {
        if let DeadEnds::Penalty(d) = dead_ends
            && !(d.is_finite() && d > 0.0)
        {
            return Err(MdpError::Invalid(format!(
                "dead-end penalty must be positive and finite, got {d}"
            )));
        }
        let mut any_reward = false;
        let mut has_neg = false;
        let mut has_zero = false;
        for a in &task.actions {
            for o in &a.outcomes {
                if o.effects.iter().any(|e| e.reward != 0.0) {
                    any_reward = true;
                }
                // The least cost the outcome can incur: the unconditional rewards always count,
                // a conditional one only when it helps.
                let lb = least_cost(o);
                if lb < 0.0 {
                    has_neg = true;
                } else if lb == 0.0 {
                    has_zero = true;
                }
            }
        }
        let unit_cost = criterion == Criterion::Cost && !any_reward;
        if unit_cost {
            has_neg = false;
            has_zero = false;
        }
        let goal_value = match criterion {
            Criterion::Reward => -task.goal_reward,
            Criterion::Cost => 0.0,
        };
        Ok(Objective {
            criterion,
            dead_ends,
            unit_cost,
            goal_value,
            has_negative_cost: has_neg,
            has_zero_cost: has_zero,
        })
    }

    /// Cost of one transition (1 under unit cost, else minus its reward).
    #[inline]
    pub fn cost(&self, t: &Transition) -> f64 {
        if self.unit_cost { 1.0 } else { -t.reward }
    }

    /// The dead-end penalty D, if the penalty model is used.
    pub fn penalty(&self) -> Option<f64> {
        match self.dead_ends {
            DeadEnds::Penalty(d) => Some(d),
            DeadEnds::Lexicographic => None,
        }
    }

    /// Converts an internal cost value to the criterion's sign (reward: -cost).
    #[inline]
    pub fn report(&self, internal: f64) -> f64 {
        match self.criterion {
            Criterion::Reward => -internal,
            Criterion::Cost => internal,
        }
    }
}

/// The least cost (minus reward) an outcome can incur: unconditional effect rewards always count,
/// conditional ones only where positive.
pub fn least_cost(o: &tandem_ppddl::Outcome) -> f64 {
    let mut c = 0.0;
    for e in &o.effects {
        if matches!(e.cond, tandem_ppddl::Condition::True) {
            c -= e.reward;
        } else {
            c -= e.reward.max(0.0);
        }
    }
    c
}

/// Refuses `task` for `what`, a method that needs non-negative action costs (an admissible
/// heuristic, a shortest-path search), when `obj` found a negative cost; names the first action with
/// a positive reward in the error.
pub fn require_nonnegative_costs(
    task: &Task,
    obj: &Objective,
    what: &'static str,
) -> Result<(), MdpError> {
    if !obj.has_negative_cost {
        return Ok(());
    }
    let (action, reward) = first_positive_reward(task);
    Err(MdpError::NegativeCost {
        action,
        reward,
        what,
    })
}

/// The first ground action with a positive effect reward (a possible negative cost), for errors.
pub fn first_positive_reward(task: &Task) -> (String, f64) {
    task.actions
        .iter()
        .flat_map(|a| {
            a.outcomes
                .iter()
                .flat_map(|o| o.effects.iter())
                .filter(|e| e.reward > 0.0)
                .map(move |e| (a.name.clone(), e.reward))
        })
        .next()
        .unwrap_or_default()
}
