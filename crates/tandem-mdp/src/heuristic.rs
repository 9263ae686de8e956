//! The h_max heuristic (Bonet & Geffner, "Planning as heuristic search", AIJ 2001) computed on the
//! delete relaxation of the all-outcomes determinisation (Yoon, Fern & Givan 2007): every
//! probabilistic outcome of every ground action becomes a deterministic action whose cost is a lower
//! bound on the cost that outcome can incur. Negative literals are handled by giving every fact two
//! relaxed atoms, "f true" and "f false" (a delete achieves "f false"), so negative and disjunctive
//! preconditions and conditional effects are relaxed soundly.
//!
//! h_max(s) is a lower bound on the cost of any path from s to the goal, hence on the expected cost
//! (also when conditioned on reaching the goal): it is admissible for LRTDP and A*. h_max(s) = +inf
//! proves that the goal is unreachable from s (a dead end).

use tandem_ppddl::{Condition, State, Task};

use crate::objective::Objective;

/// One relaxed effect: fires when the action's precondition and `cond` hold.
#[derive(Clone, Debug)]
struct RelaxedEffect {
    cond: Condition,
    /// Relaxed atoms achieved (2f = "f true", 2f+1 = "f false").
    atoms: Vec<u32>,
}

/// One determinised action (ground action, outcome).
#[derive(Clone, Debug)]
struct DetAction {
    pre: usize,
    cost: f64,
    effects: Vec<RelaxedEffect>,
}

/// Precompiled h_max for one task and objective.
#[derive(Clone, Debug)]
pub struct HMax {
    n_facts: usize,
    pres: Vec<Condition>,
    acts: Vec<DetAction>,
    goal: Condition,
}

fn relaxed_cost(c: &Condition, costs: &[f64], negated: bool) -> f64 {
    match (c, negated) {
        (Condition::True, false) | (Condition::False, true) => 0.0,
        (Condition::False, false) | (Condition::True, true) => f64::INFINITY,
        (Condition::Lits { pos, neg }, false) => {
            let mut m: f64 = 0.0;
            for &f in pos {
                m = m.max(costs[2 * f as usize]);
            }
            for &f in neg {
                m = m.max(costs[2 * f as usize + 1]);
            }
            m
        }
        (Condition::Lits { pos, neg }, true) => {
            // not (p1 and .. and not n1 ..) = (not p1) or .. or n1 ..
            let mut m = f64::INFINITY;
            for &f in pos {
                m = m.min(costs[2 * f as usize + 1]);
            }
            for &f in neg {
                m = m.min(costs[2 * f as usize]);
            }
            m
        }
        (Condition::And(cs), false) | (Condition::Or(cs), true) => cs
            .iter()
            .map(|c| relaxed_cost(c, costs, negated))
            .fold(0.0, f64::max),
        (Condition::Or(cs), false) | (Condition::And(cs), true) => cs
            .iter()
            .map(|c| relaxed_cost(c, costs, negated))
            .fold(f64::INFINITY, f64::min),
        (Condition::Not(c), n) => relaxed_cost(c, costs, !n),
    }
}

impl HMax {
    /// Compiles the determinisation of `task` with the step costs of `obj`: each outcome's cost is
    /// the least cost it can incur (1 under unit cost; else minus the unconditional rewards minus
    /// the positive conditional ones), clamped at 0.
    pub fn new(task: &Task, obj: &Objective) -> Self {
        let mut pres = Vec::with_capacity(task.actions.len());
        let mut acts = Vec::new();
        for (ai, a) in task.actions.iter().enumerate() {
            pres.push(a.pre.clone());
            for o in &a.outcomes {
                if o.prob <= 0.0 {
                    continue;
                }
                let cost = if obj.unit_cost {
                    1.0
                } else {
                    crate::objective::least_cost(o).max(0.0)
                };
                let effects = o
                    .effects
                    .iter()
                    .map(|e| RelaxedEffect {
                        cond: e.cond.clone(),
                        atoms: e
                            .add
                            .iter()
                            .map(|&f| 2 * f)
                            .chain(e.del.iter().map(|&f| 2 * f + 1))
                            .collect(),
                    })
                    .filter(|e| !e.atoms.is_empty())
                    .collect();
                acts.push(DetAction {
                    pre: ai,
                    cost,
                    effects,
                });
            }
        }
        HMax {
            n_facts: task.facts.len(),
            pres,
            acts,
            goal: task.goal.clone(),
        }
    }

    /// h_max(s): a lower bound on the cost from `s` to the goal (+inf: goal unreachable).
    pub fn eval(&self, s: &State) -> f64 {
        let mut costs = vec![f64::INFINITY; 2 * self.n_facts];
        for f in 0..self.n_facts {
            let i = if s.get(f as u32) { 2 * f } else { 2 * f + 1 };
            costs[i] = 0.0;
        }
        let mut pre_cost = vec![0.0; self.pres.len()];
        loop {
            let g = relaxed_cost(&self.goal, &costs, false);
            let mut changed = false;
            for (p, c) in self.pres.iter().zip(pre_cost.iter_mut()) {
                *c = relaxed_cost(p, &costs, false);
            }
            for a in &self.acts {
                let pc = pre_cost[a.pre];
                if pc == f64::INFINITY || pc + a.cost >= g {
                    continue;
                }
                for e in &a.effects {
                    let ec = pc.max(relaxed_cost(&e.cond, &costs, false)) + a.cost;
                    if ec == f64::INFINITY {
                        continue;
                    }
                    for &atom in &e.atoms {
                        if ec < costs[atom as usize] {
                            costs[atom as usize] = ec;
                            changed = true;
                        }
                    }
                }
            }
            if !changed {
                return relaxed_cost(&self.goal, &costs, false);
            }
        }
    }
}
