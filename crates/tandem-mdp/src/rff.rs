//! A satisficing classical planner on the all-outcomes determinisation, for the RFF-style closure
//! of Bounded RTDP's upper bound ([`crate::brtdp`]; Teichteil-Königsbuch, Kuter & Infantes,
//! "Incremental plan aggregation for generating policies in MDPs", AAMAS 2010).
//!
//! Every probabilistic outcome of every ground action is a deterministic action of its own (Yoon,
//! Fern & Givan 2007). The search is greedy best-first search (eager, the earliest-generated node
//! first among equal heuristic values) on h_add (Bonet & Geffner, "Planning as heuristic search",
//! AIJ 2001) over the delete relaxation of that determinisation, in the rule form of
//! [`crate::heuristic::HMax`]: one rule per conditional effect of each outcome, whose precondition
//! is the action's precondition and the effect's condition, so conditional effects (IPPC 2008
//! boxworld's `when` clauses) are relaxed as separate actions, which is sound for a relaxation and
//! loses nothing a satisficing search needs. Where a condition is not a conjunction of literals the
//! guide is h_max instead. Neither is admissible here in the sense the bounds need: the plans only
//! propose a policy, whose value is then evaluated exactly by the caller.
//!
//! The search states are kept in the search's own table, not interned in the
//! [`crate::StateStore`] (only the states of a plan are, by the caller), which keeps the store, and
//! the memory limit, to the policy's states.
//!
//! **Completeness, and what "no plan" proves.** On a finite state space, greedy best-first search
//! with a closed list is complete: [`Search::NoPlan`] means that no sequence of determinised
//! outcomes reaches a goal state or a state `done` accepts, while avoiding the actions `avoid`
//! refuses. With `done` and `avoid` refusing nothing, that state is a dead end of the MDP (no policy
//! reaches the goal with positive probability). The caller also uses it with `avoid` refusing the
//! actions that have an outcome in a state already proved to have no sure way to the goal (P* < 1):
//! a policy that reached the goal with probability 1 from the start would give a path of such
//! actions (every outcome of its actions is reached with positive probability, hence is itself
//! sure), so "no plan" then proves P* < 1 at the start (by induction over the proofs).

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use tandem_ppddl::{State, Task};

use crate::heuristic::{HMax, Rules};
use crate::limits::Clock;
use crate::objective::Objective;
use crate::store::FastBuild;

/// What [`DetPlanner::plan`] found.
#[derive(Clone, Debug, PartialEq)]
pub enum Search {
    /// A plan: (state, ground action) for each step from the start, the last action's chosen
    /// outcome reaching a goal or an accepted state.
    Plan(Vec<(State, u32)>),
    /// No plan exists (the search space was exhausted).
    NoPlan,
    /// The node budget or the deadline ended the search.
    Budget,
}

/// The budget of one [`DetPlanner::plan`]: at most `max_nodes` expansions, until `clock` passes
/// `deadline` seconds.
#[derive(Clone, Copy, Debug)]
pub struct Budget<'a> {
    /// Expansions.
    pub max_nodes: usize,
    /// The clock of the solve.
    pub clock: &'a Clock,
    /// Seconds on `clock`.
    pub deadline: f64,
}

/// h_add (sum of the relaxed atom costs, Bonet & Geffner 2001) or h_max as the guide, on the
/// all-outcomes determinisation of one task (see the module doc).
#[derive(Debug)]
pub struct DetPlanner {
    hmax: HMax,
    /// Searches run, nodes expanded by them.
    pub searches: usize,
    /// Nodes expanded over all searches.
    pub expanded: usize,
    scratch: HAddScratch,
}

#[derive(Debug, Default)]
struct HAddScratch {
    dist: Vec<f64>,
    count: Vec<u32>,
    sum: Vec<f64>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

/// h_add over conjunctive rules: a generalised Dijkstra sweep in which a rule fires once all its
/// precondition atoms are settled, at the sum of their costs plus its own; h is the sum over the
/// goal atoms (+inf if one is unreachable). Costs are non-negative, so atoms settle in order.
fn h_add(r: &Rules, n_facts: usize, s: &State, sc: &mut HAddScratch) -> f64 {
    if r.goal.is_empty() {
        return 0.0;
    }
    let n_atoms = 2 * n_facts;
    sc.dist.clear();
    sc.dist.resize(n_atoms, f64::INFINITY);
    sc.count.clear();
    sc.count.extend(r.rules.iter().map(|x| x.pre.len() as u32));
    sc.sum.clear();
    sc.sum.resize(r.rules.len(), 0.0);
    sc.heap.clear();
    for &(f, pos) in &r.seeds {
        if s.get(f) == pos {
            let a = 2 * f + !pos as u32;
            sc.dist[a as usize] = 0.0;
            sc.heap.push(Reverse((0f64.to_bits(), a)));
        }
    }
    let fire = |ri: usize, c: f64, dist: &mut [f64], heap: &mut BinaryHeap<Reverse<(u64, u32)>>| {
        let rule = &r.rules[ri];
        let c = c + rule.cost;
        for &a in &rule.add {
            if c < dist[a as usize] {
                dist[a as usize] = c;
                heap.push(Reverse((c.to_bits(), a)));
            }
        }
    };
    for (ri, rule) in r.rules.iter().enumerate() {
        if rule.pre.is_empty() {
            fire(ri, 0.0, &mut sc.dist, &mut sc.heap);
        }
    }
    let mut settled = vec![false; n_atoms];
    while let Some(Reverse((bits, a))) = sc.heap.pop() {
        let d = f64::from_bits(bits);
        let ai = a as usize;
        if settled[ai] || d > sc.dist[ai] {
            continue;
        }
        settled[ai] = true;
        for &ri in &r.watch[ai] {
            let ri = ri as usize;
            sc.sum[ri] += d;
            sc.count[ri] -= 1;
            if sc.count[ri] == 0 {
                let c = sc.sum[ri];
                fire(ri, c, &mut sc.dist, &mut sc.heap);
            }
        }
    }
    r.goal.iter().map(|&a| sc.dist[a as usize]).sum()
}

impl DetPlanner {
    /// The planner of `task` with the determinised step costs of `obj`
    /// ([`crate::heuristic::outcome_cost`]: 1 under unit cost).
    pub fn new(task: &Task, obj: &Objective) -> Self {
        DetPlanner {
            hmax: HMax::new(task, obj),
            searches: 0,
            expanded: 0,
            scratch: HAddScratch::default(),
        }
    }

    /// The guide's value at `s`: h_add where the relaxation is conjunctive, else h_max.
    pub fn h(&mut self, s: &State) -> f64 {
        match self.hmax.rules() {
            Some(r) => h_add(r, self.hmax.n_facts(), s, &mut self.scratch),
            None => self.hmax.eval(s),
        }
    }

    /// Greedy best-first search from `start` to a goal state of `task` or a state `done` accepts,
    /// never applying an action `avoid` refuses (called with the successor of each of its
    /// outcomes), within `budget`. Outcomes that leave the state unchanged are skipped.
    pub fn plan(
        &mut self,
        task: &Task,
        start: &State,
        mut done: impl FnMut(&State) -> bool,
        mut avoid: impl FnMut(&State) -> bool,
        budget: Budget<'_>,
    ) -> Search {
        let Budget {
            max_nodes,
            clock,
            deadline,
        } = budget;
        self.searches += 1;
        if task.is_goal(start) || done(start) {
            return Search::Plan(Vec::new());
        }
        let h0 = self.h(start);
        if h0.is_infinite() {
            return Search::NoPlan;
        }
        // Nodes: state, parent node and the action from it.
        let mut nodes: Vec<(State, u32, u32)> = vec![(start.clone(), u32::MAX, u32::MAX)];
        let mut index: HashMap<Vec<u64>, (), FastBuild> = HashMap::default();
        index.insert(start.words().to_vec(), ());
        let mut open = BinaryHeap::new();
        open.push(Reverse((h0.to_bits(), 0u32)));
        let mut succ: Vec<State> = Vec::new();
        let mut next = State::default();
        let mut adds = Vec::new();
        let mut n_expanded = 0usize;
        let path = |nodes: &[(State, u32, u32)], mut i: u32, last: u32| {
            let mut p = Vec::new();
            let mut a = last;
            loop {
                let (s, par, act) = &nodes[i as usize];
                p.push((s.clone(), a));
                if *par == u32::MAX {
                    break;
                }
                a = *act;
                i = *par;
            }
            p.reverse();
            p
        };
        while let Some(Reverse((_, ni))) = open.pop() {
            n_expanded += 1;
            self.expanded += 1;
            // The clock at every expansion: one expansion evaluates h_add for every applicable
            // action's outcomes (Boxworld: ~750 actions, tens of milliseconds).
            if n_expanded > max_nodes || clock.elapsed() > deadline {
                return Search::Budget;
            }
            let s = nodes[ni as usize].0.clone();
            for (ai, act) in task.actions.iter().enumerate() {
                if !act.applicable(&s) {
                    continue;
                }
                succ.clear();
                for o in &act.outcomes {
                    if o.prob <= 0.0 {
                        continue;
                    }
                    o.apply_into(&s, &mut next, &mut adds);
                    if next.words() != s.words() {
                        succ.push(next.clone());
                    }
                }
                if succ.is_empty() || succ.iter().any(&mut avoid) {
                    continue;
                }
                for t in succ.drain(..) {
                    if task.is_goal(&t) || done(&t) {
                        return Search::Plan(path(&nodes, ni, ai as u32));
                    }
                    if index.contains_key(t.words()) {
                        continue;
                    }
                    index.insert(t.words().to_vec(), ());
                    let h = self.h(&t);
                    if h.is_infinite() {
                        continue;
                    }
                    let id = nodes.len() as u32;
                    nodes.push((t, ni, ai as u32));
                    open.push(Reverse((h.to_bits(), id)));
                }
            }
        }
        Search::NoPlan
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::{Criterion, DeadEnds};
    use crate::testutil::B;

    fn planner(task: &Task) -> DetPlanner {
        let obj = Objective::new(task, Criterion::Cost, DeadEnds::Lexicographic).unwrap();
        DetPlanner::new(task, &obj)
    }

    /// A chain a -> b -> c -> goal with a distracting loop; h_add counts the two-atom goal twice.
    #[test]
    fn plans_follow_outcomes_to_the_goal_and_h_add_sums() {
        let task = B::new(&["a", "b", "c", "g1", "g2"])
            .act("ab", &["a"], &[(1.0, &["b"], &["a"], -1.0)])
            .act("ba", &["b"], &[(1.0, &["a"], &["b"], -1.0)])
            .act(
                "bc",
                &["b"],
                &[(0.5, &["c"], &["b"], -1.0), (0.5, &[], &[], -1.0)],
            )
            .act("cg", &["c"], &[(1.0, &["g1"], &[], -1.0)])
            .act("cg2", &["c"], &[(1.0, &["g2"], &[], -1.0)])
            .task(&["a"], &["g1", "g2"], 0.0);
        let mut p = planner(&task);
        // h_add: g1 and g2 each cost 3 from a (h_max would be 3).
        assert_eq!(p.h(&task.init), 6.0);
        let clock = Clock::new(60.0);
        let budget = |max_nodes| Budget {
            max_nodes,
            clock: &clock,
            deadline: 60.0,
        };
        let Search::Plan(steps) = p.plan(&task, &task.init, |_| false, |_| false, budget(100))
        else {
            panic!("no plan")
        };
        let names: Vec<&str> = steps
            .iter()
            .map(|(_, a)| task.actions[*a as usize].name.as_str())
            .collect();
        assert_eq!(names.len(), 4, "{names:?}");
        assert_eq!(&names[..2], &["ab", "bc"]);
        assert_eq!(steps[0].0, task.init);
        // Accepted states end the search early; refused actions are never used.
        let b = task.fact_index("(b)").unwrap();
        let Search::Plan(steps) = p.plan(&task, &task.init, |s| s.get(b), |_| false, budget(100))
        else {
            panic!("no plan")
        };
        assert_eq!(steps.len(), 1);
        let c = task.fact_index("(c)").unwrap();
        assert_eq!(
            p.plan(&task, &task.init, |_| false, |s| s.get(c), budget(100)),
            Search::NoPlan
        );
        assert_eq!(
            p.plan(&task, &task.init, |_| false, |_| false, budget(1)),
            Search::Budget
        );
    }
}
