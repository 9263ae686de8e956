//! The reward criterion with a discount factor, for tasks whose undiscounted total reward is
//! unbounded (IPPC 2008 sysAdmin-SLP: every step pays one per running computer, and the goal "all
//! up" can be put off forever, so the supremum of the expected total reward is +inf).
//!
//! **Model.** Discounted expected total reward (Puterman, "Markov Decision Processes", 1994,
//! ch. 6) on the states reachable from the start: goal states are terminal with value
//! `sign * goal_reward` (the goal reward is paid on arrival, the episode ends there), a state with
//! no applicable action is terminal with value 0, and elsewhere
//! V(s) = max_a sum_t T(s,a,t) (sign * r(s,a,t) + gamma V(t)), with `sign` = -1 under
//! `(:metric minimize (reward))`, +1 otherwise.
//!
//! **Method.** Gauss-Seidel value iteration from V = 0 (a gamma-contraction, so it converges from
//! anywhere). It stops when the largest change of a sweep, delta, satisfies
//! 2 gamma delta / (1 - gamma) <= `epsilon` (1 + |V(start)|): the greedy policy is then
//! `epsilon`-optimal (Puterman, Theorem 6.3.1), and |V - V*| <= gamma delta / (1 - gamma) is
//! reported as the value's error bound.
//!
//! **What the policy does, undiscounted.** The greedy policy is then evaluated exactly on the
//! states it reaches: its probability of reaching the goal (least fixed point of
//! P = sum_t T P(t), iterated from 0) and, when that is 1, its expected undiscounted total reward
//! (goal reward included) and expected number of actions. These are the figures of the reward
//! criterion for that policy; the discount only chose it.

use tandem_ppddl::Task;

use crate::error::MdpError;
use crate::objective::{Criterion, DeadEnds, Objective};
use crate::store::{StateId, StateStore};
use crate::vi::sweep_limit;

/// Tolerance on the goal probability for "reaches the goal surely" (then the undiscounted reward
/// and steps are evaluated).
pub const SURE_GOAL_TOL: f64 = 1e-9;

/// Options of [`solve_discounted`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscountConfig {
    /// The discount factor, in (0, 1).
    pub gamma: f64,
    /// Relative optimality tolerance of the greedy policy (see the module doc).
    pub epsilon: f64,
    /// Sweep cap of each iteration; hitting it is [`MdpError::Limit`] with the residual.
    pub max_sweeps: usize,
}

/// The result of [`solve_discounted`].
#[derive(Clone, Debug, PartialEq)]
pub struct DiscountedSolution {
    /// The discount factor used.
    pub gamma: f64,
    /// Optimal discounted value of the start state, in reward units.
    pub discounted_value: f64,
    /// Bound on |discounted_value - V*(start)|: gamma delta / (1 - gamma).
    pub error_bound: f64,
    /// States reachable from the start (all of them were iterated).
    pub states: usize,
    /// Sweeps of the value iteration.
    pub sweeps: usize,
    /// The greedy policy: a ground action per state id of the store (`None`: goal, dead end).
    pub policy: Vec<Option<u32>>,
    /// States the greedy policy reaches from the start.
    pub policy_states: usize,
    /// Undiscounted probability that the greedy policy reaches the goal.
    pub goal_probability: f64,
    /// Undiscounted expected total reward of the greedy policy (goal reward included), in reward
    /// units; `None` unless it reaches the goal surely (otherwise it may be infinite).
    pub expected_reward: Option<f64>,
    /// Expected number of actions of the greedy policy until the goal (as `expected_reward`).
    pub expected_steps: Option<f64>,
}

/// Solves `task` under the discounted reward criterion from state `from` (see the module doc).
/// Errors: gamma outside (0, 1), a reward out of range, and the store's and sweeps' limits.
pub fn solve_discounted(
    task: &Task,
    store: &mut StateStore,
    from: StateId,
    cfg: DiscountConfig,
) -> Result<DiscountedSolution, MdpError> {
    let gamma = cfg.gamma;
    if !(gamma > 0.0 && gamma < 1.0) {
        return Err(MdpError::Invalid(format!(
            "the discount factor must lie in (0, 1), got {gamma}"
        )));
    }
    if !(cfg.epsilon > 0.0 && cfg.epsilon.is_finite()) {
        return Err(MdpError::Invalid(format!(
            "the tolerance must be positive, got {}",
            cfg.epsilon
        )));
    }
    // Checks the rewards' range and gives the metric's sign.
    let obj = Objective::new(task, Criterion::Reward, DeadEnds::Lexicographic)?;
    let sign = obj.reward_sign;
    let goal_value = sign * task.goal_reward;
    // Staying put for free is an option worth 0 here.
    store.keep_idle_actions()?;
    let order = store.explore(task, from, |_| false)?;
    let n = store.len();
    let mut v = vec![0.0f64; n];
    for &s in &order {
        if store.is_goal(s) {
            v[s as usize] = goal_value;
        }
    }
    // Reverse discovery order: values flow back from the goal first.
    let region: Vec<StateId> = order
        .iter()
        .rev()
        .copied()
        .filter(|&s| !store.is_goal(s) && !store.actions(s).is_empty())
        .collect();
    // Q(s, a) = Σ p (sign · r + γ V(s')), the discounted Bellman backup of one action.
    let backup = |v: &[f64], a: &crate::store::ActionEntry| -> f64 {
        store
            .transitions(a)
            .iter()
            .map(|t| t.prob * (sign * t.reward + gamma * v[t.next as usize]))
            .sum()
    };
    let mut sweeps = 0;
    let delta = loop {
        let mut delta = 0.0f64;
        for &s in &region {
            let mut best = f64::NEG_INFINITY;
            for a in store.actions(s) {
                best = best.max(backup(&v, &a));
            }
            delta = delta.max((best - v[s as usize]).abs());
            v[s as usize] = best;
        }
        sweeps += 1;
        let scale = 1.0 + v[from as usize].abs();
        if 2.0 * gamma * delta / (1.0 - gamma) <= cfg.epsilon * scale {
            break delta;
        }
        if !delta.is_finite() {
            return Err(MdpError::NoConvergence {
                sweeps,
                residual: delta,
                why: "a value is not finite",
            });
        }
        if sweeps >= cfg.max_sweeps {
            return Err(sweep_limit(
                cfg.max_sweeps,
                "discounted value iteration",
                delta,
            ));
        }
        store
            .clock()
            .check("discounted value iteration", Some(delta))?;
    };
    // Greedy policy (first best action in the store's order, ties within 1e-12 relative).
    let mut policy: Vec<Option<u32>> = vec![None; n];
    for &s in &region {
        let mut best = (f64::NEG_INFINITY, None);
        for a in store.actions(s) {
            let q = backup(&v, &a);
            if q > best.0 + 1e-12 * (1.0 + q.abs()) {
                best = (q, Some(a.action));
            }
        }
        policy[s as usize] = best.1;
    }
    // The states the policy reaches, and its undiscounted figures there.
    let reach = policy_reach(store, &policy, from);
    let trans = |s: StateId| -> crate::store::Transitions<'_> {
        match policy[s as usize] {
            Some(a) => store.transitions_of(s, a as usize).unwrap_or_default(),
            None => crate::store::Transitions::default(),
        }
    };
    let eval = |init_goal: f64, step: f64, reward: bool| -> Result<Vec<f64>, MdpError> {
        let mut x = vec![0.0f64; n];
        for &s in &reach {
            if store.is_goal(s) {
                x[s as usize] = init_goal;
            }
        }
        let mut k = 0;
        loop {
            let mut d = 0.0f64;
            for &s in reach.iter().rev() {
                if store.is_goal(s) || policy[s as usize].is_none() {
                    continue;
                }
                // Self-loops solved for: x = q + w_self x, i.e. x = q / (1 - w_self), with
                // 1 - w_self taken as the weight of the other transitions (as in `crate::vi`).
                let (mut q, mut w_other) = (step, 0.0f64);
                for t in trans(s) {
                    let r = if reward { t.reward } else { 0.0 };
                    q += t.prob * r;
                    if t.next != s {
                        q += t.prob * x[t.next as usize];
                        w_other += t.prob;
                    }
                }
                if w_other <= 0.0 {
                    // Never leaves: no goal (P stays 0, and the rest is not evaluated).
                    continue;
                }
                let y = q / w_other;
                d = d.max((y - x[s as usize]).abs());
                x[s as usize] = y;
            }
            k += 1;
            if d <= 1e-12 * (1.0 + x[from as usize].abs()) {
                return Ok(x);
            }
            if k >= cfg.max_sweeps {
                return Err(sweep_limit(cfg.max_sweeps, "policy evaluation", d));
            }
            store.clock().check("policy evaluation", Some(d))?;
        }
    };
    let p = eval(1.0, 0.0, false)?[from as usize];
    let (expected_reward, expected_steps) = if p >= 1.0 - SURE_GOAL_TOL {
        let r = eval(task.goal_reward, 0.0, true)?[from as usize];
        let k = eval(0.0, 1.0, false)?[from as usize];
        (Some(r), Some(k))
    } else {
        (None, None)
    };
    Ok(DiscountedSolution {
        gamma,
        discounted_value: sign * v[from as usize],
        error_bound: gamma * delta / (1.0 - gamma),
        states: order.len(),
        sweeps,
        policy,
        policy_states: reach.len(),
        goal_probability: p.min(1.0),
        expected_reward,
        expected_steps,
    })
}

/// States reachable from `from` under `policy`, in breadth-first order.
fn policy_reach(store: &StateStore, policy: &[Option<u32>], from: StateId) -> Vec<StateId> {
    let mut seen = vec![false; store.len()];
    let mut out = vec![from];
    seen[from as usize] = true;
    let mut k = 0;
    while k < out.len() {
        let s = out[k];
        k += 1;
        let Some(a) = policy[s as usize] else {
            continue;
        };
        for t in store.transitions_of(s, a as usize).unwrap_or_default() {
            if !seen[t.next as usize] {
                seen[t.next as usize] = true;
                out.push(t.next);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(src: &str) -> Task {
        tandem_ppddl::load_str(src, "t.pddl", None).unwrap()
    }

    const CFG: DiscountConfig = DiscountConfig {
        gamma: 0.9,
        epsilon: 1e-10,
        max_sweeps: 100_000,
    };

    /// One state that pays 1 per `stay` forever, and `go` to the goal (reward 5, paid on arrival,
    /// so discounted once): staying is worth 1 / (1 - gamma), going 5 gamma; with gamma 0.9
    /// (10 vs 4.5) the policy stays and never reaches the goal, with gamma 0.5 (2 vs 2.5) it goes.
    const LOOP: &str = "(define (domain d) (:requirements :rewards)
      (:predicates (done))
      (:action stay :precondition (not (done)) :effect (increase (reward) 1))
      (:action go :precondition (not (done)) :effect (done)))
      (define (problem p) (:domain d) (:goal (done)) (:goal-reward 5)
      (:metric maximize (reward)))";

    #[test]
    fn stays_for_the_stream_or_takes_the_goal_by_the_discount() {
        let t = task(LOOP);
        let mut store = StateStore::new(&t, 100);
        let init = store.intern(&t, &t.init).unwrap();
        let sol = solve_discounted(&t, &mut store, init, CFG).unwrap();
        assert!((sol.discounted_value - 10.0).abs() < 1e-8, "{sol:?}");
        assert!(sol.error_bound < 1e-9);
        assert_eq!(sol.goal_probability, 0.0);
        assert_eq!(sol.expected_reward, None);
        assert_eq!(
            t.actions[sol.policy[init as usize].unwrap() as usize].name,
            "stay"
        );
        let sol =
            solve_discounted(&t, &mut store, init, DiscountConfig { gamma: 0.5, ..CFG }).unwrap();
        assert!((sol.discounted_value - 2.5).abs() < 1e-8, "{sol:?}");
        assert_eq!(sol.goal_probability, 1.0);
        assert_eq!(sol.expected_reward, Some(5.0));
        assert_eq!(sol.expected_steps, Some(1.0));
    }

    /// Each toss pays 1 and reaches the goal (reward 10) with probability 1/4: the Bellman
    /// equation V = 1 + gamma (1/4 * 10 + 3/4 V) has the closed form
    /// V = (1 + 2.5 gamma) / (1 - 0.75 gamma).
    #[test]
    fn matches_the_closed_form_of_a_retry_loop() {
        let src = "(define (domain d) (:requirements :rewards :probabilistic-effects)
          (:predicates (done))
          (:action toss :precondition (not (done))
             :effect (and (increase (reward) 1) (probabilistic 0.25 (done)))))
          (define (problem p) (:domain d) (:goal (done)) (:goal-reward 10))";
        let t = task(src);
        let mut store = StateStore::new(&t, 100);
        let init = store.intern(&t, &t.init).unwrap();
        for gamma in [0.5, 0.9, 0.99] {
            let sol =
                solve_discounted(&t, &mut store, init, DiscountConfig { gamma, ..CFG }).unwrap();
            let exact = (1.0 + gamma * 0.25 * 10.0) / (1.0 - gamma * 0.75);
            assert!(
                (sol.discounted_value - exact).abs() < 1e-7,
                "{gamma}: {sol:?}"
            );
            // Undiscounted: 4 tosses expected, each paying 1, then the goal reward.
            assert!((sol.goal_probability - 1.0).abs() < 1e-12, "{sol:?}");
            assert!((sol.expected_steps.unwrap() - 4.0).abs() < 1e-9);
            assert!((sol.expected_reward.unwrap() - 14.0).abs() < 1e-9);
        }
    }

    /// Waiting for free beats a costly way to the goal: the idle action is kept (the store leaves
    /// such actions out for the other criteria).
    #[test]
    fn a_free_wait_is_worth_zero() {
        let t = task(
            "(define (domain d) (:requirements :rewards)
              (:predicates (done))
              (:action wait :effect (and))
              (:action go :precondition (not (done))
                :effect (and (done) (decrease (reward) 100))))
              (define (problem p) (:domain d) (:goal (done)) (:goal-reward 5)
              (:metric maximize (reward)))",
        );
        let mut store = StateStore::new(&t, 100);
        let init = store.intern(&t, &t.init).unwrap();
        let sol = solve_discounted(&t, &mut store, init, CFG).unwrap();
        assert!(sol.discounted_value.abs() < 1e-9, "{sol:?}");
        assert_eq!(
            t.actions[sol.policy[init as usize].unwrap() as usize].name,
            "wait"
        );
        // A store that has expanded without idle actions is refused.
        let mut used = StateStore::new(&t, 100);
        let s0 = used.intern(&t, &t.init).unwrap();
        used.expand(&t, s0).unwrap();
        assert!(matches!(
            solve_discounted(&t, &mut used, s0, CFG),
            Err(MdpError::Invalid(_))
        ));
    }

    #[test]
    fn refuses_a_discount_outside_the_open_unit_interval() {
        let t = task(LOOP);
        let mut store = StateStore::new(&t, 100);
        let init = store.intern(&t, &t.init).unwrap();
        for gamma in [0.0, 1.0, -0.5, f64::NAN] {
            let e = solve_discounted(&t, &mut store, init, DiscountConfig { gamma, ..CFG });
            assert!(matches!(e, Err(MdpError::Invalid(_))), "{gamma}: {e:?}");
        }
    }
}
