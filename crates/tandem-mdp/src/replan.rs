//! All-outcomes determinisation replanner, the FF-Replan baseline (Yoon, Fern & Givan, "FF-Replan: a
//! baseline for probabilistic planning", ICAPS 2007).
//!
//! Every probabilistic outcome of every action is taken as a deterministic action of its own; a
//! classical planner (here A* with the admissible h_max of [`crate::heuristic`], so plans are
//! cost-optimal in the determinisation) finds a plan from the current state. The robot follows the
//! plan as long as each observed successor is the one the plan expected, and replans from the
//! observed state otherwise. Probabilities are ignored, which is the weakness probabilistic planning
//! is compared against (triangle-tireworld: the shortest road has no spare tyres).
//!
//! Plans are deterministic functions of the state they start from (cached), so the closed loop is a
//! finite-memory controller (state, plan, position) that [`crate::eval::evaluate`] evaluates exactly.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::sync::Arc;

use tandem_ppddl::Task;

use crate::error::MdpError;
use crate::eval::Controller;
use crate::heuristic::HMax;
use crate::objective::{Criterion, DeadEnds, Objective};
use crate::solver::{SolveStats, Solver};
use crate::store::{FastBuild, StateId, StateStore};
use crate::values::Values;

/// A plan in the determinisation: (ground action, expected successor) steps.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The steps, in order.
    pub steps: Vec<(u32, StateId)>,
    /// Determinised cost of the plan.
    pub cost: f64,
}

/// The determinisation replanner.
#[derive(Clone, Debug)]
pub struct Replanner {
    obj: Objective,
    h: HMax,
    hcache: HashMap<StateId, f64, FastBuild>,
    plans: HashMap<StateId, Option<Arc<Plan>>, FastBuild>,
    values: Values,
    /// Number of A* searches run.
    pub searches: usize,
}

impl Replanner {
    /// A replanner optimising `criterion` in the determinisation (dead ends are ignored by design:
    /// `dead_ends` only sets how its evaluation reports them).
    pub fn new(task: &Task, criterion: Criterion, dead_ends: DeadEnds) -> Result<Self, MdpError> {
        let obj = Objective::new(task, criterion, dead_ends)?;
        crate::objective::require_nonnegative_costs(task, &obj, "the determinised search")?;
        Ok(Replanner {
            h: HMax::new(task, &obj),
            obj,
            hcache: HashMap::default(),
            plans: HashMap::default(),
            values: Values::default(),
            searches: 0,
        })
    }

    fn h(&mut self, store: &StateStore, s: StateId) -> f64 {
        if let Some(&h) = self.hcache.get(&s) {
            return h;
        }
        let h = self.h.eval(&store.state(s));
        self.hcache.insert(s, h);
        h
    }

    /// The (cached) cost-optimal determinised plan from `s`; `None` if the goal is unreachable.
    pub fn plan(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s: StateId,
    ) -> Result<Option<Arc<Plan>>, MdpError> {
        if let Some(p) = self.plans.get(&s) {
            return Ok(p.clone());
        }
        self.searches += 1;
        let p = self.astar(task, store, s)?.map(Arc::new);
        self.plans.insert(s, p.clone());
        Ok(p)
    }

    fn astar(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s0: StateId,
    ) -> Result<Option<Plan>, MdpError> {
        let mut g: HashMap<StateId, f64, FastBuild> = HashMap::default();
        let mut parent: HashMap<StateId, (StateId, u32), FastBuild> = HashMap::default();
        let mut closed: HashMap<StateId, (), FastBuild> = HashMap::default();
        // Key: (f, -g, insertion counter) smallest first; costs are non-negative, so the bit
        // patterns of the f64s order like the numbers.
        let mut open = BinaryHeap::new();
        let mut counter: u64 = 0;
        let h0 = self.h(store, s0);
        if h0.is_infinite() {
            return Ok(None);
        }
        g.insert(s0, 0.0);
        open.push(Reverse((h0.to_bits(), Reverse(0u64), counter, s0)));
        let mut pops: usize = 0;
        while let Some(Reverse((_, _, _, s))) = open.pop() {
            pops += 1;
            if pops.is_multiple_of(1024) {
                store.clock().check("determinised search (A*)", None)?;
            }
            if closed.insert(s, ()).is_some() {
                continue;
            }
            let gs = g[&s];
            if store.is_goal(s) {
                let mut steps = Vec::new();
                let mut x = s;
                while x != s0 {
                    let (p, a) = parent[&x];
                    steps.push((a, x));
                    x = p;
                }
                steps.reverse();
                return Ok(Some(Plan { steps, cost: gs }));
            }
            store.expand(task, s)?;
            let obj = &self.obj;
            let succ: Vec<(u32, StateId, f64)> = store
                .actions(s)
                .iter()
                .flat_map(|a| {
                    store
                        .transitions(&a)
                        .iter()
                        .map(move |t| (a.action, t.next, obj.cost(&t)))
                })
                .collect();
            for (a, n, c) in succ {
                if closed.contains_key(&n) {
                    continue;
                }
                let ng = gs + c;
                if g.get(&n).is_some_and(|&old| old <= ng) {
                    continue;
                }
                let hn = self.h(store, n);
                if hn.is_infinite() {
                    continue;
                }
                g.insert(n, ng);
                parent.insert(n, (s, a));
                counter += 1;
                open.push(Reverse((
                    (ng + hn).to_bits(),
                    Reverse(ng.to_bits()),
                    counter,
                    n,
                )));
            }
        }
        Ok(None)
    }
}

/// Closed-loop memory of the replanner: the state its current plan started from, and the position
/// in that plan.
pub type ReplanMemory = (StateId, u32);

impl Controller for Replanner {
    type Memory = ReplanMemory;

    fn start(
        &mut self,
        _task: &Task,
        _store: &mut StateStore,
        s: StateId,
    ) -> Result<ReplanMemory, MdpError> {
        Ok((s, 0))
    }

    fn act(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        _s: StateId,
        m: &ReplanMemory,
    ) -> Result<Option<usize>, MdpError> {
        Ok(self
            .plan(task, store, m.0)?
            .and_then(|p| p.steps.get(m.1 as usize).map(|st| st.0 as usize)))
    }

    fn observe(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        m: &ReplanMemory,
        next: StateId,
    ) -> Result<ReplanMemory, MdpError> {
        let plan = self.plan(task, store, m.0)?;
        let expected = plan.and_then(|p| p.steps.get(m.1 as usize).map(|st| st.1));
        Ok(if expected == Some(next) {
            (m.0, m.1 + 1)
        } else {
            (next, 0)
        })
    }
}

impl Solver for Replanner {
    fn name(&self) -> &'static str {
        "replan"
    }

    fn objective(&self) -> &Objective {
        &self.obj
    }

    /// Along each plan computed so far: the plan's action, `v` = remaining determinised plan cost
    /// (plus the goal's terminal value) and `p` = 1, the determinisation's optimism. Exact figures
    /// of the closed loop come from [`crate::eval::evaluate`].
    fn values(&self) -> &Values {
        &self.values
    }

    /// Plans from `from` (replanning) and records the plan's actions for the states along it that
    /// have none yet.
    fn solve(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        from: StateId,
    ) -> Result<SolveStats, MdpError> {
        let before = self.searches;
        let plan = self.plan(task, store, from)?;
        self.values.grow(store.len());
        let vals = &mut self.values;
        let mut solved = 0;
        let i = from as usize;
        if !vals.solved[i] {
            vals.solved[i] = true;
            vals.known[i] = true;
            solved += 1;
            vals.act[i] = plan
                .as_ref()
                .and_then(|p| p.steps.first())
                .map_or(crate::values::NO_ACTION, |st| st.0);
            vals.v[i] = plan
                .as_ref()
                .map_or(f64::INFINITY, |p| p.cost + self.obj.goal_value);
            vals.p[i] = if plan.is_some() { 1.0 } else { 0.0 };
        }
        if let Some(p) = plan {
            let mut rest = p.cost;
            for (k, &(_, x)) in p.steps.iter().enumerate() {
                let c = store
                    .transitions_of(
                        if k == 0 { from } else { p.steps[k - 1].1 },
                        p.steps[k].0 as usize,
                    )
                    .and_then(|ts| ts.iter().find(|t| t.next == x))
                    .map_or(0.0, |t| self.obj.cost(&t));
                rest -= c;
                let xi = x as usize;
                if vals.solved[xi] {
                    continue;
                }
                vals.solved[xi] = true;
                vals.known[xi] = true;
                solved += 1;
                vals.act[xi] = p
                    .steps
                    .get(k + 1)
                    .map_or(crate::values::NO_ACTION, |st| st.0);
                vals.v[xi] = rest.max(0.0) + self.obj.goal_value;
                vals.p[xi] = 1.0;
            }
        }
        Ok(SolveStats {
            states_expanded: store.expanded_count(),
            states_solved: solved,
            iterations: self.searches - before,
            fallback: None,
            pattern_database: None,
        })
    }
}
