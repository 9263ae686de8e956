//! Value iteration over the reachable states: the exact reference solver.
//!
//! Gauss-Seidel sweeps (states in reverse breadth-first order, so values flow back from the goal)
//! until the largest change is below `epsilon` (relative to the value's magnitude).
//!
//! **Lexicographic dead ends** (default), after Kolobov, Mausam & Weld (UAI 2012):
//! 1. MaxProb: P*(s) = max_a sum_t T(s,a,t) P*(t), P* = 1 at goals, 0 where no action applies;
//!    iterated from P = 0, which converges to the least fixed point, i.e. the true maximal goal
//!    probability (zero-reward cycles cannot inflate it). States that cannot reach the goal keep
//!    exactly P* = 0.
//! 2. The MaxProb-greedy actions A*(s) = {a : Q_P(s,a) >= P*(s) - 1e-9}.
//! 3. On the states with P* > 0, the criterion is optimised over A* in the MDP *conditioned on
//!    reaching the goal* (a Doob h-transform with h = P*): T'(s,a,t) = T(s,a,t) P*(t) / Q_P(s,a).
//!    A policy over A* that reaches the goal with probability 1 in this MDP is exactly one that
//!    attains P* in the original, and its value there is E[cost | goal reached]. Policies that loop
//!    forever among A* actions are improper in the conditioned MDP and cost +inf there, unless the loop
//!    costs nothing; see step 4.
//! 4. Policy extraction guarding against zero-cost cycles: among the actions within tolerance of the
//!    optimal Q, a state is only given an action that has (conditioned) positive probability of
//!    moving to a state that already has its action, growing outwards from the goal. Every state so
//!    gets an optimal action from which the goal stays reachable, hence the policy is proper.
//!
//! **Penalty dead ends**: V(s) = min(D, min_a Q(s,a)); a state whose best Q exceeds D gives up (no
//! action). Extraction as in step 4, with give-up states counting as terminal.

use tandem_ppddl::Task;

use crate::error::MdpError;
use crate::objective::{Criterion, DeadEnds, Objective};
use crate::solver::{SolveStats, Solver};
use crate::store::{StateId, StateStore};
use crate::values::{NO_ACTION, Values};

/// Convergence threshold of the MaxProb iteration (absolute).
pub const P_EPSILON: f64 = 1e-12;
/// Slack for MaxProb-greedy actions.
pub const P_GREEDY_TOL: f64 = 1e-9;

/// Value iteration (Gauss-Seidel) over all states reachable from the start.
#[derive(Clone, Debug)]
pub struct ValueIteration {
    obj: Objective,
    values: Values,
    /// Convergence threshold: stop when every change is below `epsilon * (1 + |v|)`.
    pub epsilon: f64,
    /// Sweep cap; hitting it is an error ([`MdpError::NoConvergence`]).
    pub max_sweeps: usize,
}

impl ValueIteration {
    /// Value iteration for `criterion` with `dead_ends` on `task`.
    pub fn new(task: &Task, criterion: Criterion, dead_ends: DeadEnds) -> Result<Self, MdpError> {
        Ok(Self::with_objective(Objective::new(
            task, criterion, dead_ends,
        )?))
    }

    /// Value iteration for a prepared objective.
    pub fn with_objective(obj: Objective) -> Self {
        ValueIteration {
            obj,
            values: Values::default(),
            epsilon: 1e-10,
            max_sweeps: 1_000_000,
        }
    }

    /// Mutable access to the value table (used by LRTDP when it falls back to value iteration).
    pub(crate) fn values_mut(&mut self) -> &mut Values {
        &mut self.values
    }
}

/// Per region state: the candidate actions (entry index into `store.actions(s)`, and the MaxProb
/// Q-value used for conditioning; 1 in the penalty model).
type Cands = Vec<(usize, f64)>;

impl Solver for ValueIteration {
    fn name(&self) -> &'static str {
        "vi"
    }

    fn objective(&self) -> &Objective {
        &self.obj
    }

    fn values(&self) -> &Values {
        &self.values
    }

    fn solve(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        from: StateId,
    ) -> Result<SolveStats, MdpError> {
        let vals = &mut self.values;
        vals.grow(store.len());
        if vals.is_solved(from) {
            return Ok(SolveStats {
                states_expanded: store.expanded_count(),
                ..Default::default()
            });
        }
        let solved = vals.solved.clone();
        let order = store.explore(task, from, |s| {
            solved.get(s as usize).copied().unwrap_or(false)
        })?;
        vals.grow(store.len());
        let mut region: Vec<StateId> = Vec::with_capacity(order.len());
        for &s in order.iter().rev() {
            if vals.is_solved(s) {
                continue;
            }
            if store.is_goal(s) {
                let i = s as usize;
                vals.v[i] = self.obj.goal_value;
                vals.p[i] = 1.0;
                vals.act[i] = NO_ACTION;
                vals.solved[i] = true;
                vals.known[i] = true;
                continue;
            }
            region.push(s);
        }
        let sweeps = solve_region(
            &self.obj,
            self.epsilon,
            self.max_sweeps,
            store,
            vals,
            &region,
        )?;
        Ok(SolveStats {
            states_expanded: store.expanded_count(),
            states_solved: region.len(),
            iterations: sweeps,
            fallback: None,
        })
    }
}

/// Solves the unsolved, non-goal states `region` (all their successors are in `region` or solved),
/// in place in `vals`; marks them solved. Returns the number of sweeps.
pub(crate) fn solve_region(
    obj: &Objective,
    epsilon: f64,
    max_sweeps: usize,
    store: &StateStore,
    vals: &mut Values,
    region: &[StateId],
) -> Result<usize, MdpError> {
    let mut sweeps = 0;
    let cands: Vec<Cands> = match obj.dead_ends {
        DeadEnds::Lexicographic => {
            // 1. MaxProb from below.
            for &s in region {
                vals.p[s as usize] = 0.0;
            }
            loop {
                let mut res: f64 = 0.0;
                for &s in region {
                    let mut best: f64 = 0.0;
                    for a in store.actions(s) {
                        let q: f64 = store
                            .transitions(a)
                            .iter()
                            .map(|t| t.prob * vals.p[t.next as usize])
                            .sum();
                        best = best.max(q);
                    }
                    let best = best.min(1.0);
                    res = res.max((best - vals.p[s as usize]).abs());
                    vals.p[s as usize] = best;
                }
                sweeps += 1;
                if res < P_EPSILON {
                    break;
                }
                if sweeps >= max_sweeps {
                    return Err(MdpError::NoConvergence {
                        sweeps,
                        residual: res,
                        why: "goal-probability iteration hit the sweep cap",
                    });
                }
            }
            // 2. MaxProb-greedy actions.
            region
                .iter()
                .map(|&s| {
                    let ps = vals.p[s as usize];
                    if ps <= 0.0 {
                        return Vec::new();
                    }
                    store
                        .actions(s)
                        .iter()
                        .enumerate()
                        .filter_map(|(k, a)| {
                            let q: f64 = store
                                .transitions(a)
                                .iter()
                                .map(|t| t.prob * vals.p[t.next as usize])
                                .sum();
                            (q > 0.0 && q >= ps - P_GREEDY_TOL).then_some((k, q))
                        })
                        .collect()
                })
                .collect()
        }
        DeadEnds::Penalty(_) => region
            .iter()
            .map(|&s| (0..store.actions(s).len()).map(|k| (k, 1.0)).collect())
            .collect(),
    };
    let penalty = obj.penalty();
    let lex = penalty.is_none();
    // 3. The criterion on the (conditioned) MDP.
    let q_of = |vals: &Values, s: StateId, k: usize, qp: f64| -> f64 {
        let a = &store.actions(s)[k];
        let mut q = 0.0;
        for t in store.transitions(a) {
            let w = if lex {
                let pt = vals.p[t.next as usize];
                if pt <= 0.0 {
                    continue;
                }
                t.prob * pt / qp
            } else {
                t.prob
            };
            q += w * (obj.cost(t) + vals.v[t.next as usize]);
        }
        q
    };
    for (i, &s) in region.iter().enumerate() {
        vals.v[s as usize] = if cands[i].is_empty() {
            penalty.unwrap_or(f64::INFINITY)
        } else {
            0.0
        };
    }
    let mut vsweeps = 0;
    loop {
        let mut res: f64 = 0.0;
        for (i, &s) in region.iter().enumerate() {
            if cands[i].is_empty() {
                continue;
            }
            let mut best = f64::INFINITY;
            for &(k, qp) in &cands[i] {
                best = best.min(q_of(vals, s, k, qp));
            }
            if let Some(d) = penalty {
                best = best.min(d);
            }
            let old = vals.v[s as usize];
            res = res.max((best - old).abs() / (1.0 + best.abs()));
            vals.v[s as usize] = best;
            if best.abs() > 1e13 {
                return Err(MdpError::NoConvergence {
                    sweeps: vsweeps,
                    residual: res,
                    why: "values diverge: the criterion is unbounded (a cycle with positive reward?)",
                });
            }
        }
        vsweeps += 1;
        if res < epsilon {
            break;
        }
        if vsweeps >= max_sweeps {
            return Err(MdpError::NoConvergence {
                sweeps: vsweeps,
                residual: res,
                why: "value iteration hit the sweep cap",
            });
        }
    }
    sweeps += vsweeps;
    // 4. Proper policy extraction among the near-optimal actions.
    let n = store.len();
    let mut done = vec![false; n];
    let mut in_region = vec![false; n];
    for &s in region {
        in_region[s as usize] = true;
    }
    for s in 0..n {
        if !in_region[s] && vals.is_solved(s as StateId) && (vals.p[s] > 0.0 || penalty.is_some()) {
            done[s] = true;
        }
    }
    let mut best_cands: Vec<Vec<(usize, f64)>> = Vec::with_capacity(region.len());
    for (i, &s) in region.iter().enumerate() {
        let si = s as usize;
        let vs = vals.v[si];
        let tol = 1e-6 * (1.0 + vs.abs());
        let mut bc: Vec<(usize, f64)> = cands[i]
            .iter()
            .map(|&(k, qp)| (k, q_of(vals, s, k, qp), qp))
            .filter(|&(_, q, _)| q <= vs + tol)
            .map(|(k, q, _)| (k, q))
            .collect();
        bc.sort_by(|a, b| a.1.total_cmp(&b.1));
        vals.act[si] = NO_ACTION;
        if bc.is_empty() {
            // lexicographic: P* = 0 (no goal reachable); penalty: giving up is best.
            done[si] = true;
        }
        best_cands.push(bc);
    }
    let mut changed = true;
    while changed {
        changed = false;
        for (i, &s) in region.iter().enumerate() {
            let si = s as usize;
            if done[si] {
                continue;
            }
            for &(k, _) in &best_cands[i] {
                let a = &store.actions(s)[k];
                let progress = store.transitions(a).iter().any(|t| {
                    t.next != s && done[t.next as usize] && (!lex || vals.p[t.next as usize] > 0.0)
                });
                if progress {
                    vals.act[si] = a.action;
                    done[si] = true;
                    changed = true;
                    break;
                }
            }
        }
    }
    for (i, &s) in region.iter().enumerate() {
        let si = s as usize;
        if !done[si]
            && let Some(&(k, _)) = best_cands[i].first()
        {
            // Cannot happen when a proper optimal policy exists; keep the greedy action.
            tracing::warn!(
                state = si,
                "no proper optimal action found; using the greedy one"
            );
            vals.act[si] = store.actions(s)[k].action;
        }
    }
    // Goal probability of the decided policy (the penalty model may give up on reachable goals).
    if !lex {
        for &s in region {
            vals.p[s as usize] = 0.0;
        }
        let mut psweeps = 0;
        loop {
            let mut res: f64 = 0.0;
            for &s in region {
                let si = s as usize;
                let a = vals.act[si];
                let np = if a == NO_ACTION {
                    0.0
                } else {
                    store
                        .transitions_of(s, a as usize)
                        .map(|ts| ts.iter().map(|t| t.prob * vals.p[t.next as usize]).sum())
                        .unwrap_or(0.0)
                };
                res = res.max((np - vals.p[si]).abs());
                vals.p[si] = np;
            }
            psweeps += 1;
            if res < P_EPSILON || psweeps >= max_sweeps {
                break;
            }
        }
    }
    for &s in region {
        vals.solved[s as usize] = true;
        vals.known[s as usize] = true;
    }
    Ok(sweeps)
}
