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
//! **The metric.** `(:metric minimize (reward))` turns the `(reward)` fluent into a cost to be
//! minimised, as a planning researcher reads it: every reward (and the goal reward) changes sign in
//! the internal cost, so the reward criterion minimises the expected total of `(reward)` and the
//! cost criterion charges `increase (reward) c` as cost c. Maximise (or no metric) is the default.
//!
//! **No action rewards.** Under the reward criterion with lexicographic dead ends, a task whose
//! actions change no reward (only a goal reward, or none) has every policy that attains the maximal
//! goal probability tied at E[reward | goal] = goal reward. Ties are broken toward fewer expected
//! steps, which makes the problem exactly MaxProb-then-unit-cost: it is solved as such (so LRTDP
//! with its admissible heuristic applies instead of exhaustive value iteration over zero-cost
//! transitions) and the value reported is the goal reward.
//!
//! **Ranges.** Every reward and the goal reward must lie within ±[`MAX_ABS_REWARD`], so that
//! expected totals stay far from overflow and below the divergence guard of value iteration.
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

/// Largest magnitude of a reward or goal reward the solvers accept (see the module doc).
pub const MAX_ABS_REWARD: f64 = 1e9;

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
    /// +1 to maximise the reward (the default), -1 under `(:metric minimize (reward))`.
    pub reward_sign: f64,
    /// Reward criterion on a task without action rewards: solved as MaxProb then fewest steps
    /// (unit costs); the criterion value is the goal reward (see the module doc).
    pub steps_for_reward: bool,
    /// The task's goal reward.
    pub goal_reward: f64,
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
        let reward_sign = match task.metric {
            tandem_ppddl::Metric::MinimizeReward => -1.0,
            _ => 1.0,
        };
        check_reward("the goal reward", task.goal_reward)?;
        let mut any_reward = false;
        let mut has_neg = false;
        let mut has_zero = false;
        for a in &task.actions {
            for o in &a.outcomes {
                let mut total = 0.0f64;
                for e in &o.effects {
                    check_reward(&format!("a reward of action `{}`", a.name), e.reward)?;
                    total += e.reward.abs();
                }
                check_reward(&format!("an outcome's total reward in `{}`", a.name), total)?;
                if o.effects.iter().any(|e| e.reward != 0.0) {
                    any_reward = true;
                }
                // The least cost the outcome can incur: the unconditional rewards always count,
                // a conditional one only when it helps.
                let lb = least_cost(o, reward_sign);
                if lb < 0.0 {
                    has_neg = true;
                } else if lb == 0.0 {
                    has_zero = true;
                }
            }
        }
        let steps_for_reward =
            criterion == Criterion::Reward && dead_ends == DeadEnds::Lexicographic && !any_reward;
        let unit_cost = (criterion == Criterion::Cost || steps_for_reward) && !any_reward;
        if unit_cost {
            has_neg = false;
            has_zero = false;
        }
        let goal_value = match criterion {
            Criterion::Reward if !steps_for_reward => -reward_sign * task.goal_reward,
            _ => 0.0,
        };
        Ok(Objective {
            criterion,
            dead_ends,
            unit_cost,
            goal_value,
            has_negative_cost: has_neg,
            has_zero_cost: has_zero,
            reward_sign,
            steps_for_reward,
            goal_reward: task.goal_reward,
        })
    }

    /// Cost of one transition (1 under unit cost, else minus its reward; plus its reward under
    /// `(:metric minimize (reward))`).
    #[inline]
    pub fn cost(&self, t: &Transition) -> f64 {
        if self.unit_cost {
            1.0
        } else {
            -self.reward_sign * t.reward
        }
    }

    /// "maximize" or "minimize": the direction of the reward criterion.
    pub fn direction(&self) -> &'static str {
        if self.reward_sign < 0.0 {
            "minimize"
        } else {
            "maximize"
        }
    }

    /// The dead-end penalty D, if the penalty model is used.
    pub fn penalty(&self) -> Option<f64> {
        match self.dead_ends {
            DeadEnds::Penalty(d) => Some(d),
            DeadEnds::Lexicographic => None,
        }
    }

    /// Converts an internal cost value to the criterion's units (reward: the expected reward, the
    /// goal reward when solved as fewest steps; cost: the cost).
    #[inline]
    pub fn report(&self, internal: f64) -> f64 {
        match self.criterion {
            Criterion::Reward if self.steps_for_reward => {
                if internal.is_finite() {
                    self.goal_reward
                } else {
                    -self.reward_sign * internal
                }
            }
            Criterion::Reward => -self.reward_sign * internal,
            Criterion::Cost => internal,
        }
    }
}

fn check_reward(what: &str, value: f64) -> Result<(), MdpError> {
    if value.is_finite() && value.abs() <= MAX_ABS_REWARD {
        Ok(())
    } else {
        Err(MdpError::RewardRange {
            what: what.to_string(),
            value,
            max: MAX_ABS_REWARD,
        })
    }
}

/// The least cost (minus `sign` times the reward) an outcome can incur: unconditional effect
/// rewards always count, conditional ones only where they lower the cost.
pub fn least_cost(o: &tandem_ppddl::Outcome, sign: f64) -> f64 {
    let mut c = 0.0;
    for e in &o.effects {
        let gain = sign * e.reward;
        if matches!(e.cond, tandem_ppddl::Condition::True) {
            c -= gain;
        } else {
            c -= gain.max(0.0);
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
    let (action, reward) = first_positive_reward(task, obj.reward_sign);
    Err(MdpError::NegativeCost {
        action,
        reward,
        what,
    })
}

/// The first ground action with an effect reward of sign `sign` (a possible negative cost), for
/// errors.
pub fn first_positive_reward(task: &Task, sign: f64) -> (String, f64) {
    task.actions
        .iter()
        .flat_map(|a| {
            a.outcomes
                .iter()
                .flat_map(|o| o.effects.iter())
                .filter(move |e| sign * e.reward > 0.0)
                .map(move |e| (a.name.clone(), e.reward))
        })
        .next()
        .unwrap_or_default()
}
