//! Exact evaluation and Monte-Carlo simulation of any closed-loop controller: a stationary policy
//! ([`PolicyController`]) or a finite-memory one such as the replanner
//! ([`crate::replan::Replanner`]).
//!
//! Evaluation builds the Markov chain over (state, controller memory) reachable from the start and
//! solves its linear equations by Gauss-Seidel iteration to 1e-12. An episode ends at a goal state
//! (the goal reward is paid) or where the controller has no action (stuck or giving up).
//! Expected steps, reward and cost are reported as `None` (infinite) when the episode can run forever
//! with positive probability (some reachable part of the chain never ends). Figures "given goal" are
//! conditioned on reaching the goal: E[X 1{goal}] / P(goal), with E[X 1{goal}] from
//! W(n) = sum_n' T(n, n') (x(n, n') P(n') + W(n')).

use std::collections::HashMap;
use std::fmt::Debug;
use std::hash::Hash;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;
use tandem_ppddl::Task;

use crate::error::MdpError;
use crate::objective::{Criterion, DeadEnds, Objective};
use crate::solver::Solver;
use crate::store::{StateId, StateStore};

/// A closed-loop controller with finite memory.
pub trait Controller {
    /// What the controller remembers between steps (`()` for a stationary policy).
    type Memory: Clone + Eq + Hash + Debug;
    /// Memory at the start of an episode in `s`.
    fn start(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s: StateId,
    ) -> Result<Self::Memory, MdpError>;
    /// The ground action to execute in `s` (None: no action; the episode ends there).
    fn act(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s: StateId,
        m: &Self::Memory,
    ) -> Result<Option<usize>, MdpError>;
    /// Memory after the action chosen with `m` led to `next`.
    fn observe(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        m: &Self::Memory,
        next: StateId,
    ) -> Result<Self::Memory, MdpError>;
}

/// A solver's policy as a stationary controller; unsolved states are solved on demand.
pub struct PolicyController<'a, S: Solver + ?Sized>(pub &'a mut S);

impl<S: Solver + ?Sized> Controller for PolicyController<'_, S> {
    type Memory = ();
    fn start(&mut self, _: &Task, _: &mut StateStore, _: StateId) -> Result<(), MdpError> {
        Ok(())
    }
    fn act(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s: StateId,
        _: &(),
    ) -> Result<Option<usize>, MdpError> {
        if !self.0.values().is_solved(s) {
            self.0.solve(task, store, s)?;
        }
        Ok(self.0.values().action(s))
    }
    fn observe(
        &mut self,
        _: &Task,
        _: &mut StateStore,
        _: &(),
        _: StateId,
    ) -> Result<(), MdpError> {
        Ok(())
    }
}

/// Exact figures of a controller from a start state.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Evaluation {
    /// Probability of reaching the goal.
    pub goal_probability: f64,
    /// Expected number of actions until the episode ends (None: infinite).
    pub expected_steps: Option<f64>,
    /// Expected total reward (action rewards plus the goal reward when reached; None: infinite).
    pub expected_reward: Option<f64>,
    /// Expected total step cost of the criterion until the episode ends (None: infinite).
    pub expected_cost: Option<f64>,
    /// Expected number of actions given that the goal is reached (None if P(goal) = 0).
    pub expected_steps_given_goal: Option<f64>,
    /// Expected step cost given that the goal is reached.
    pub expected_cost_given_goal: Option<f64>,
    /// Expected total reward (incl. the goal reward) given that the goal is reached.
    pub expected_reward_given_goal: Option<f64>,
    /// The objective's value in criterion units: lexicographic model, the criterion conditioned on
    /// reaching the goal (reward: E[reward | goal]; cost: E[cost | goal]); penalty model, the
    /// unconditional figure with D charged for every episode that does not reach the goal.
    pub value: Option<f64>,
    /// Nodes (state, memory) of the evaluated chain.
    pub chain_states: usize,
}

enum Node {
    Goal,
    Stuck,
    /// Successor node, probability, step cost, reward.
    Act(Vec<(usize, f64, f64, f64)>),
}

/// Gauss-Seidel fixed point of x(n) = sum_k p_k (r(n, k) + x(succ_k)) over the `active` nodes
/// (terminal rows fixed at `init`), with self-loops solved for in each row (x(n) = (sum over the
/// other successors + p_self r_self) / (1 - p_self), `vi::solve_self_loop`; a node that only loops
/// on itself keeps 0, the least fixed point). Stops when the relative change is below 1e-13;
/// at `store`'s sweep or time limit it is [`MdpError::Limit`] with the residual: a truncated
/// figure is never returned.
fn gauss_seidel(
    store: &StateStore,
    what: &str,
    nodes: &[Node],
    active: &[bool],
    init: impl Fn(usize) -> f64,
    r: impl Fn(usize, &(usize, f64, f64, f64)) -> f64,
) -> Result<Vec<f64>, MdpError> {
    let mut x: Vec<f64> = (0..nodes.len()).map(&init).collect();
    let cap = store.limits().max_sweeps;
    let mut sweeps = 0;
    loop {
        let mut res: f64 = 0.0;
        for n in (0..nodes.len()).rev() {
            if !active[n] {
                continue;
            }
            if let Node::Act(es) = &nodes[n] {
                let (mut q, mut ws, mut wo) = (0.0, 0.0, 0.0);
                for e in es {
                    if e.0 == n {
                        ws += e.1;
                        q += e.1 * r(n, e);
                    } else {
                        wo += e.1;
                        q += e.1 * (r(n, e) + x[e.0]);
                    }
                }
                let v = if ws > 0.0 && wo <= 0.0 {
                    0.0
                } else {
                    crate::vi::solve_self_loop(q, ws, wo)
                };
                res = res.max((v - x[n]).abs() / (1.0 + v.abs()));
                x[n] = v;
            }
        }
        sweeps += 1;
        if res < 1e-13 {
            return Ok(x);
        }
        if sweeps >= cap {
            return Err(crate::vi::sweep_limit(cap, what, res));
        }
        store.clock().check(what, Some(res))?;
    }
}

/// Exact evaluation of `ctl` from `from` (see the module doc); `obj` sets the costs and the value.
pub fn evaluate<C: Controller>(
    task: &Task,
    store: &mut StateStore,
    ctl: &mut C,
    obj: &Objective,
    from: StateId,
) -> Result<Evaluation, MdpError> {
    let m0 = ctl.start(task, store, from)?;
    let mut index: HashMap<(StateId, C::Memory), usize> = HashMap::new();
    let mut keys: Vec<(StateId, C::Memory)> = vec![(from, m0.clone())];
    index.insert((from, m0), 0);
    let mut nodes: Vec<Node> = Vec::new();
    let mut k = 0;
    while k < keys.len() {
        let (s, m) = keys[k].clone();
        k += 1;
        if k.is_multiple_of(1024) {
            store
                .clock()
                .check("policy evaluation (building the chain)", None)?;
        }
        if store.is_goal(s) {
            nodes.push(Node::Goal);
            continue;
        }
        let Some(a) = ctl.act(task, store, s, &m)? else {
            nodes.push(Node::Stuck);
            continue;
        };
        store.expand(task, s)?;
        let ts: Vec<_> = store.transitions_of(s, a).unwrap_or_default().to_vec();
        if ts.is_empty() {
            nodes.push(Node::Stuck);
            continue;
        }
        let mut es = Vec::with_capacity(ts.len());
        for t in ts {
            let m2 = ctl.observe(task, store, &m, t.next)?;
            let key = (t.next, m2);
            let id = match index.get(&key) {
                Some(&i) => i,
                None => {
                    let i = keys.len();
                    index.insert(key.clone(), i);
                    keys.push(key);
                    i
                }
            };
            es.push((id, t.prob, obj.cost(&t), t.reward));
        }
        nodes.push(Node::Act(es));
    }
    let n = nodes.len();
    let all = vec![true; n];
    let is_goal = |i: usize| matches!(nodes[i], Node::Goal);
    // Goal probability.
    let what = "policy evaluation";
    let p = gauss_seidel(
        store,
        "policy evaluation (goal probability)",
        &nodes,
        &all,
        |i| if is_goal(i) { 1.0 } else { 0.0 },
        |_, _| 0.0,
    )?;
    // Which nodes end with probability 1: none of their reachable nodes is cut off from the ends.
    let mut preds: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, nd) in nodes.iter().enumerate() {
        if let Node::Act(es) = nd {
            for e in es {
                preds[e.0].push(i);
            }
        }
    }
    let mut reach_end = vec![false; n];
    let mut stack: Vec<usize> = (0..n)
        .filter(|&i| !matches!(nodes[i], Node::Act(_)))
        .collect();
    for &i in &stack {
        reach_end[i] = true;
    }
    while let Some(i) = stack.pop() {
        for &q in &preds[i] {
            if !reach_end[q] {
                reach_end[q] = true;
                stack.push(q);
            }
        }
    }
    let mut infinite = vec![false; n];
    let mut stack: Vec<usize> = (0..n).filter(|&i| !reach_end[i]).collect();
    for &i in &stack {
        infinite[i] = true;
    }
    while let Some(i) = stack.pop() {
        for &q in &preds[i] {
            if !infinite[q] {
                infinite[q] = true;
                stack.push(q);
            }
        }
    }
    let finite: Vec<bool> = infinite.iter().map(|b| !b).collect();
    let steps = gauss_seidel(store, what, &nodes, &finite, |_| 0.0, |_, _| 1.0)?;
    let reward = gauss_seidel(
        store,
        what,
        &nodes,
        &finite,
        |i| if is_goal(i) { task.goal_reward } else { 0.0 },
        |_, e| e.3,
    )?;
    let cost = gauss_seidel(store, what, &nodes, &finite, |_| 0.0, |_, e| e.2)?;
    let w_steps = gauss_seidel(store, what, &nodes, &all, |_| 0.0, |_, e| p[e.0])?;
    let w_cost = gauss_seidel(store, what, &nodes, &all, |_| 0.0, |_, e| e.2 * p[e.0])?;
    let w_reward = gauss_seidel(
        store,
        what,
        &nodes,
        &all,
        |i| if is_goal(i) { task.goal_reward } else { 0.0 },
        |_, e| e.3 * p[e.0],
    )?;
    let pg = p[0];
    let fin = |v: f64| (!infinite[0] && v.is_finite()).then_some(v);
    let given = |w: f64| (pg > 0.0 && w.is_finite()).then_some(w / pg);
    let value = match obj.dead_ends {
        DeadEnds::Lexicographic => match obj.criterion {
            Criterion::Reward => given(w_reward[0]),
            Criterion::Cost => given(w_cost[0]),
        },
        DeadEnds::Penalty(d) => match obj.criterion {
            Criterion::Reward => fin(reward[0]).map(|r| r - obj.reward_sign * d * (1.0 - pg)),
            Criterion::Cost => fin(cost[0]).map(|c| c + d * (1.0 - pg)),
        },
    };
    Ok(Evaluation {
        goal_probability: pg.clamp(0.0, 1.0),
        expected_steps: fin(steps[0]),
        expected_reward: fin(reward[0]),
        expected_cost: fin(cost[0]),
        expected_steps_given_goal: given(w_steps[0]),
        expected_cost_given_goal: given(w_cost[0]),
        expected_reward_given_goal: given(w_reward[0]),
        value,
        chain_states: n,
    })
}

/// Monte-Carlo figures.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Simulation {
    /// Episodes run.
    pub runs: usize,
    /// Episodes that reached the goal.
    pub successes: usize,
    /// successes / runs.
    pub success_rate: f64,
    /// Mean total reward per episode (action rewards plus the goal reward when reached).
    pub mean_reward: f64,
    /// Mean number of actions per episode.
    pub mean_steps: f64,
    /// Episodes cut at `max_steps`.
    pub truncated: usize,
}

/// Runs `runs` episodes of `ctl` from `from` (at most `max_steps` actions each), sampling outcomes
/// with a `StdRng` seeded by `seed` (reproducible).
pub fn simulate<C: Controller>(
    task: &Task,
    store: &mut StateStore,
    ctl: &mut C,
    from: StateId,
    runs: usize,
    seed: u64,
    max_steps: usize,
) -> Result<Simulation, MdpError> {
    let mut rng = StdRng::seed_from_u64(seed);
    let (mut succ, mut trunc) = (0usize, 0usize);
    let (mut tot_r, mut tot_steps) = (0.0, 0usize);
    for _ in 0..runs {
        store.clock().check("simulation", None)?;
        let mut s = from;
        let mut m = ctl.start(task, store, s)?;
        let mut r = 0.0;
        let mut steps = 0;
        loop {
            if store.is_goal(s) {
                succ += 1;
                r += task.goal_reward;
                break;
            }
            if steps >= max_steps {
                trunc += 1;
                break;
            }
            let Some(a) = ctl.act(task, store, s, &m)? else {
                break;
            };
            store.expand(task, s)?;
            let ts = store.transitions_of(s, a).unwrap_or_default();
            let Some(last) = ts.last() else { break };
            let mut u: f64 = rng.random::<f64>();
            let mut pick = last;
            for t in ts {
                if u < t.prob {
                    pick = t;
                    break;
                }
                u -= t.prob;
            }
            r += pick.reward;
            steps += 1;
            m = ctl.observe(task, store, &m, pick.next)?;
            s = pick.next;
        }
        tot_r += r;
        tot_steps += steps;
    }
    let n = runs.max(1) as f64;
    Ok(Simulation {
        runs,
        successes: succ,
        success_rate: succ as f64 / n,
        mean_reward: tot_r / n,
        mean_steps: tot_steps as f64 / n,
        truncated: trunc,
    })
}
