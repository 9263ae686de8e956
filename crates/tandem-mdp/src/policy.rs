//! [`Policy`]: a solved task that answers "what now?" for any state, the executive's entry point.

use serde::{Deserialize, Serialize};
use tandem_ppddl::{State, Task};

use crate::error::MdpError;
use crate::eval::{Evaluation, PolicyController, Simulation, evaluate, simulate};
use crate::heuristic::HeuristicKind;
use crate::limits::Limits;
use crate::lrtdp::Lrtdp;
use crate::objective::{Criterion, DeadEnds, Objective};
use crate::replan::Replanner;
use crate::solver::{SolveStats, Solver};
use crate::store::{StateId, StateStore};
use crate::vi::ValueIteration;

/// Which solver to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// Value iteration over all reachable states ([`crate::vi`]).
    Vi,
    /// Labeled RTDP ([`crate::lrtdp`]) with [`PlanConfig::heuristic`].
    Lrtdp,
    /// All-outcomes determinisation replanner ([`crate::replan`]).
    Replan,
}

impl SolverKind {
    /// Lower-case name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::Vi => "vi",
            SolverKind::Lrtdp => "lrtdp",
            SolverKind::Replan => "replan",
        }
    }
}

/// How to plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanConfig {
    /// The solver.
    pub solver: SolverKind,
    /// The criterion.
    pub criterion: Criterion,
    /// Dead-end treatment.
    pub dead_ends: DeadEnds,
    /// Seed of LRTDP's trial sampling.
    pub seed: u64,
    /// LRTDP's heuristic ([`HeuristicKind::Pdb`] by default; ignored by the other solvers).
    pub heuristic: HeuristicKind,
    /// Resource limits of every solve, re-solve and evaluation ([`crate::limits`]).
    pub limits: Limits,
}

impl Default for PlanConfig {
    /// LRTDP with LM-cut, reward criterion, lexicographic dead ends, seed 0, default [`Limits`].
    fn default() -> Self {
        PlanConfig {
            solver: SolverKind::Lrtdp,
            criterion: Criterion::Reward,
            dead_ends: DeadEnds::Lexicographic,
            seed: 0,
            heuristic: HeuristicKind::default(),
            limits: Limits::default(),
        }
    }
}

/// The concrete solvers behind a policy.
#[derive(Clone, Debug)]
enum AnySolver {
    Vi(ValueIteration),
    Lrtdp(Box<Lrtdp>),
    Replan(Box<Replanner>),
}

impl AnySolver {
    fn get(&mut self) -> &mut dyn Solver {
        match self {
            AnySolver::Vi(s) => s,
            AnySolver::Lrtdp(s) => s.as_mut(),
            AnySolver::Replan(s) => s.as_mut(),
        }
    }
    fn get_ref(&self) -> &dyn Solver {
        match self {
            AnySolver::Vi(s) => s,
            AnySolver::Lrtdp(s) => s.as_ref(),
            AnySolver::Replan(s) => s.as_ref(),
        }
    }
}

/// A task with its state store and a solver; solved from the initial state on construction.
///
/// [`Policy::best_action`] answers any state: a state already solved is a hash lookup (well under a
/// microsecond); an unknown one is solved from there first, reusing every value already computed
/// (LRTDP and value iteration stop at solved states). This is what the executive calls after every
/// observed outcome, expected or not. A policy is `Clone` and `Send` (one per thread), not `Sync`.
#[derive(Clone, Debug)]
pub struct Policy {
    task: Task,
    store: StateStore,
    solver: AnySolver,
    config: PlanConfig,
    init: StateId,
    /// Statistics of the initial solve.
    pub stats: SolveStats,
}

impl Policy {
    /// Solves `task` from its initial state with `config`.
    pub fn solve(task: Task, config: PlanConfig) -> Result<Self, MdpError> {
        let mut store = StateStore::with_limits(&task, config.limits);
        let solver = match config.solver {
            SolverKind::Vi => {
                let mut vi = ValueIteration::new(&task, config.criterion, config.dead_ends)?;
                vi.max_sweeps = config.limits.max_sweeps;
                AnySolver::Vi(vi)
            }
            SolverKind::Lrtdp => {
                let mut lr = Lrtdp::with_heuristic(
                    &task,
                    config.criterion,
                    config.dead_ends,
                    config.seed,
                    config.heuristic,
                )?;
                lr.max_trials = config.limits.max_trials;
                lr.set_max_sweeps(config.limits.max_sweeps);
                AnySolver::Lrtdp(Box::new(lr))
            }
            SolverKind::Replan => AnySolver::Replan(Box::new(Replanner::new(
                &task,
                config.criterion,
                config.dead_ends,
            )?)),
        };
        let init = store.intern(&task, &task.init)?;
        let mut p = Policy {
            task,
            store,
            solver,
            config,
            init,
            stats: SolveStats::default(),
        };
        p.stats = p.solver.get().solve(&p.task, &mut p.store, init)?;
        Ok(p)
    }

    /// The task.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The configuration.
    pub fn config(&self) -> &PlanConfig {
        &self.config
    }

    /// The objective being optimised.
    pub fn objective(&self) -> &Objective {
        self.solver.get_ref().objective()
    }

    /// The state store (states interned so far and their successors).
    pub fn store(&self) -> &StateStore {
        &self.store
    }

    /// Id of the initial state.
    pub fn init_id(&self) -> StateId {
        self.init
    }

    /// The best ground action (index into `task().actions`) in `s`, solving from `s` if it was
    /// never solved. `None`: `s` is a goal, the goal is unreachable from `s` (lexicographic model),
    /// giving up is cheaper (penalty model), or `s` does not fit the task (then see
    /// [`Policy::try_best_action`] for the error).
    pub fn best_action(&mut self, s: &State) -> Option<usize> {
        self.try_best_action(s).ok().flatten()
    }

    /// [`Policy::best_action`] with errors (wrong state size, state limit, divergence).
    pub fn try_best_action(&mut self, s: &State) -> Result<Option<usize>, MdpError> {
        // The initial state's id is at hand: no lookup (after value iteration, which releases the
        // store's interning table, a lookup rebuilds it).
        let known = if *s == self.task.init {
            Some(self.init)
        } else {
            self.store.lookup(s)
        };
        if let Some(id) = known {
            let vals = self.solver.get_ref().values();
            if vals.is_solved(id) {
                return Ok(vals.action(id));
            }
        }
        let id = self.resolve(s)?;
        Ok(self.solver.get_ref().values().action(id))
    }

    /// Interns `s` and solves from it if needed; returns its id.
    pub fn resolve(&mut self, s: &State) -> Result<StateId, MdpError> {
        let id = self.store.intern(&self.task, s)?;
        if !self.solver.get_ref().values().is_solved(id) {
            self.store.restart_clock();
            self.solver.get().solve(&self.task, &mut self.store, id)?;
        }
        Ok(id)
    }

    /// Name of the best action in `s` (e.g. `approach_foot slow`).
    pub fn best_action_name(&mut self, s: &State) -> Option<&str> {
        let a = self.best_action(s)?;
        Some(self.task.actions[a].name.as_str())
    }

    /// The solver's value at `s` in criterion units (reward: expected reward; cost: expected
    /// cost), conditioned on reaching the goal in the lexicographic model. For the replanner this is
    /// the determinised plan's value, not the closed loop's (use [`Policy::evaluate`]).
    pub fn value(&mut self, s: &State) -> Result<f64, MdpError> {
        let id = self.resolve(s)?;
        let v = self.solver.get_ref().values().v[id as usize];
        Ok(self.objective().report(v))
    }

    /// The goal probability the solver attributes to `s` (MaxProb P* in the lexicographic model).
    pub fn goal_probability(&mut self, s: &State) -> Result<f64, MdpError> {
        let id = self.resolve(s)?;
        Ok(self.solver.get_ref().values().p[id as usize])
    }

    /// Solver state for state id `id`: (decided action, internal value, goal probability), if solved.
    pub fn entry(&self, id: StateId) -> Option<(Option<usize>, f64, f64)> {
        let v = self.solver.get_ref().values();
        v.is_solved(id)
            .then(|| (v.action(id), v.v[id as usize], v.p[id as usize]))
    }

    /// Exact evaluation of the closed loop from the initial state. For [`SolverKind::Replan`] this
    /// is the FF-Replan closed loop (follow the plan, replan on unexpected outcomes); otherwise the
    /// stationary policy.
    pub fn evaluate(&mut self) -> Result<Evaluation, MdpError> {
        let obj = *self.objective();
        self.store.restart_clock();
        match &mut self.solver {
            AnySolver::Replan(r) => {
                evaluate(&self.task, &mut self.store, r.as_mut(), &obj, self.init)
            }
            s => {
                let mut c = PolicyController(s.get());
                evaluate(&self.task, &mut self.store, &mut c, &obj, self.init)
            }
        }
    }

    /// Monte-Carlo simulation of the closed loop (as [`Policy::evaluate`]) from the initial state.
    pub fn simulate(
        &mut self,
        runs: usize,
        seed: u64,
        max_steps: usize,
    ) -> Result<Simulation, MdpError> {
        self.store.restart_clock();
        match &mut self.solver {
            AnySolver::Replan(r) => simulate(
                &self.task,
                &mut self.store,
                r.as_mut(),
                self.init,
                runs,
                seed,
                max_steps,
            ),
            s => {
                let mut c = PolicyController(s.get());
                simulate(
                    &self.task,
                    &mut self.store,
                    &mut c,
                    self.init,
                    runs,
                    seed,
                    max_steps,
                )
            }
        }
    }

    /// States reachable from the initial state under the stationary policy (for the replanner:
    /// under the recorded plan actions), in breadth-first order, solving on demand.
    pub fn policy_states(&mut self) -> Result<Vec<StateId>, MdpError> {
        self.store.restart_clock();
        let mut out = vec![self.init];
        let mut seen = std::collections::HashSet::new();
        seen.insert(self.init);
        let mut k = 0;
        while k < out.len() {
            let s = out[k];
            k += 1;
            if self.store.is_goal(s) {
                continue;
            }
            if !self.solver.get_ref().values().is_solved(s) {
                self.solver.get().solve(&self.task, &mut self.store, s)?;
            }
            let Some(a) = self.solver.get_ref().values().action(s) else {
                continue;
            };
            self.store.expand(&self.task, s)?;
            for t in self.store.transitions_of(s, a).unwrap_or_default() {
                if seen.insert(t.next) {
                    out.push(t.next);
                }
            }
        }
        Ok(out)
    }
}
