//! Labeled RTDP (Bonet & Geffner, "Labeled RTDP: improving the convergence of real-time dynamic
//! programming", ICAPS 2003) with an admissible heuristic:
//! by default h_max ([`crate::heuristic::HMax`]) and, once 2048 states are expanded, the max of
//! h_max and a probabilistic pattern database ([`crate::pdb`]); or LM-cut ([`crate::lmcut::LmCut`])
//! or zero ([`HeuristicKind`]).
//!
//! Trials follow the greedy policy from the start, sampling outcomes, and back values up; on the way
//! back `check_solved` labels a state solved once every state its greedy policy can reach has a
//! residual below `epsilon`. Only the states the greedy (eventually optimal) policy visits are
//! expanded.
//!
//! Dead ends: with the penalty model V = min(D, min_a Q) and h is capped at D. With the lexicographic
//! model, a state with h_max = +inf (or no applicable action) has V = +inf; LRTDP then minimises the
//! cost over the policies that reach the goal with probability 1 (every other policy costs +inf). If
//! the start itself gets V = +inf, no policy reaches the goal surely (P* < 1) and the solver hands
//! over to a heuristic search for MaxProb and the conditioned cost (LAO* with exact envelope
//! solves, see `lrtdp/envelope.rs`), keeping the solved states as boundary ([`SolveStats::fallback`]
//! says so). The task's zero-cost transitions, where LRTDP's trials can cycle without their values
//! growing (and h_max bounds no cost), make it fall back to exact value iteration ([`crate::vi`])
//! over the unsolved states reachable from the start instead.

use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use tandem_ppddl::Task;

use crate::error::MdpError;
use crate::heuristic::{Heuristic, HeuristicKind};
use crate::limits::Limit;
use crate::objective::{Criterion, DeadEnds, Objective};
use crate::solver::{SolveStats, Solver};
use crate::store::{StateId, StateStore};
use crate::values::{NO_ACTION, Values};
use crate::vi::{P_EPSILON, ValueIteration, solve_self_loop, sweep_limit};

mod envelope;

/// Labeled RTDP with an admissible heuristic ([`HeuristicKind::Pdb`] by default).
#[derive(Clone, Debug)]
pub struct Lrtdp {
    obj: Objective,
    h: Heuristic,
    vi: ValueIteration,
    /// Residual threshold for labelling a state solved (absolute, in criterion units).
    pub epsilon: f64,
    /// Longest trial (steps) before it is cut short.
    pub max_trial_len: usize,
    /// Trials of one solve; beyond it the solve is [`MdpError::Limit`] with the residual at the
    /// start state (the value there is then only a lower bound on the cost).
    pub max_trials: usize,
    /// Re-solves only: when the unsolved region reachable from the new start has at most this
    /// many states, it is solved exactly by value iteration (cheaper than trials on a handful of
    /// states); 0 disables. The first solve always runs trials.
    pub small_region_vi: usize,
    /// Estimates above `goal_value + trap_threshold` trigger a goal-reachability test (see
    /// `update`); in criterion units.
    pub trap_threshold: f64,
    /// With [`HeuristicKind::Pdb`]: the expanded states after which the pattern database is built
    /// ([`crate::heuristic::PDB_AFTER_EXPANSIONS`] by default; 0 builds it at the first expansion).
    pub pdb_after: usize,
    trap_checked: std::collections::HashSet<StateId>,
    solves: usize,
    rng: SmallRng,
    stamp: Vec<u32>,
    epoch: u32,
    /// Reused state of `init_value`'s heuristic evaluation.
    scratch: tandem_ppddl::State,
    /// Set while `check_solved` runs: the pattern database is not built then.
    checking: bool,
}

impl Lrtdp {
    /// LRTDP for `criterion` with `dead_ends` on `task`; `seed` drives the trial sampling (rand's
    /// `SmallRng`, so a solver, and a [`crate::Policy`], can be cloned).
    pub fn new(
        task: &Task,
        criterion: Criterion,
        dead_ends: DeadEnds,
        seed: u64,
    ) -> Result<Self, MdpError> {
        Self::with_heuristic(task, criterion, dead_ends, seed, HeuristicKind::default())
    }

    /// As [`Lrtdp::new`], guided by the heuristic `kind`.
    pub fn with_heuristic(
        task: &Task,
        criterion: Criterion,
        dead_ends: DeadEnds,
        seed: u64,
        kind: HeuristicKind,
    ) -> Result<Self, MdpError> {
        let obj = Objective::new(task, criterion, dead_ends)?;
        crate::objective::require_nonnegative_costs(task, &obj, "LRTDP (admissible heuristic)")?;
        Ok(Lrtdp {
            h: Heuristic::new(kind, task, &obj),
            vi: ValueIteration::with_objective(obj),
            obj,
            epsilon: 1e-9,
            max_trial_len: 100_000,
            max_trials: crate::limits::Limits::default().max_trials,
            small_region_vi: 256,
            trap_threshold: 1e3,
            pdb_after: crate::heuristic::PDB_AFTER_EXPANSIONS,
            trap_checked: Default::default(),
            solves: 0,
            rng: SmallRng::seed_from_u64(seed),
            stamp: Vec::new(),
            epoch: 0,
            scratch: tandem_ppddl::State::default(),
            checking: false,
        })
    }

    /// The heuristic guiding the trials.
    pub fn heuristic(&self) -> HeuristicKind {
        self.h.kind()
    }

    /// Sets the sweep cap of the value iteration LRTDP falls back to (and of its own goal
    /// probability iteration).
    pub fn set_max_sweeps(&mut self, n: usize) {
        self.vi.max_sweeps = n;
    }

    fn vals(&mut self) -> &mut Values {
        self.vi.values_mut()
    }

    /// Makes sure `s` has a value estimate: terminal values for goals, h otherwise.
    fn init_value(&mut self, store: &StateStore, s: StateId) {
        let goal_value = self.obj.goal_value;
        let cap = self.obj.penalty();
        let need = !self.vi.values().known[s as usize];
        if !need {
            return;
        }
        let (v, solved, p) = if store.is_goal(s) {
            (goal_value, true, 1.0)
        } else {
            self.scratch.copy_from_words(store.words(s));
            let h = self.h.eval(&self.scratch);
            match cap {
                Some(d) => ((goal_value + h).min(d), h.is_infinite(), 0.0),
                None => (goal_value + h, h.is_infinite(), 0.0),
            }
        };
        let vals = self.vals();
        let i = s as usize;
        vals.v[i] = v;
        vals.known[i] = true;
        vals.p[i] = p;
        if solved {
            vals.solved[i] = true;
            vals.act[i] = NO_ACTION;
        }
    }

    /// After the heuristic got stronger: raises every unsolved estimate to the new bound (the max
    /// of two lower bounds on V* is one), so that the states seen before do not keep drawing the
    /// trials.
    fn raise_estimates(&mut self, store: &StateStore) {
        let goal_value = self.obj.goal_value;
        let cap = self.obj.penalty();
        for i in 0..store.len() {
            let vals = self.vi.values();
            if !vals.known[i] || vals.solved[i] || store.is_goal(i as StateId) {
                continue;
            }
            let h = self.h.eval(&store.state(i as StateId));
            let new = match cap {
                Some(d) => (goal_value + h).min(d),
                None => goal_value + h,
            };
            let vals = self.vals();
            if new > vals.v[i] {
                vals.v[i] = new;
            }
            if h.is_infinite() {
                vals.solved[i] = true;
                vals.act[i] = NO_ACTION;
            }
        }
    }

    /// Expands `s` and initialises its successors.
    fn ensure(&mut self, task: &Task, store: &mut StateStore, s: StateId) -> Result<(), MdpError> {
        if !store.is_expanded(s) {
            store.expand(task, s)?;
            self.vi.values_mut().grow(store.len());
            if !self.checking
                && self.h.prepare(
                    task,
                    &self.obj,
                    store.expanded_count(),
                    self.pdb_after,
                    store.clock(),
                )
            {
                self.raise_estimates(store);
            }
            for k in 0..store.successor_slice(s).len() {
                let t = store.successor_slice(s)[k];
                self.init_value(store, t);
            }
        }
        Ok(())
    }

    /// Best Q and its action entry index at an expanded state (+inf / none without actions);
    /// capped at D in the penalty model (then no action means "give up").
    fn greedy(&self, store: &StateStore, s: StateId) -> (f64, Option<usize>) {
        let vals = self.vi.values();
        let lex = self.obj.penalty().is_none();
        let mut best = f64::INFINITY;
        let mut arg = None;
        let mut best_mass = f64::NAN;
        for (k, a) in store.actions(s).iter().enumerate() {
            // Self-loops solved for (`vi::solve_self_loop`): min_a of these Q is still a lower
            // bound when the successors' values are, and a retry loop of success probability p
            // is valued in one backup instead of ~1/p.
            let (mut q, mut ws, mut wo) = (0.0, 0.0, 0.0);
            for t in store.transitions(&a) {
                let n = t.next as usize;
                if t.next == s {
                    ws += t.prob;
                    q += t.prob * self.obj.cost(&t);
                    continue;
                }
                wo += t.prob;
                // Lexicographic: a state that value iteration found to reach the goal only
                // with P* < 1 is a (partial) dead end for the sure-goal search.
                let vt = if lex && vals.solved[n] && vals.p[n] < 1.0 {
                    f64::INFINITY
                } else {
                    vals.v[n]
                };
                q += t.prob * (self.obj.cost(&t) + vt);
            }
            let q = solve_self_loop(q, ws, wo);
            // Ties (equal Q) go to the action with more probability of reaching a solved state
            // (a goal) at once: it keeps the greedy envelope small, where the first of the tied
            // actions could lead through exponentially many equal-valued states (independent
            // toggles beside a retry-until-success action).
            let tie = q.is_finite() && (q - best).abs() <= 1e-12 * (1.0 + q.abs());
            if q < best && !tie {
                best = q;
                arg = Some(k);
                best_mass = f64::NAN;
            } else if tie {
                let mass = |k: usize| -> f64 {
                    store
                        .transitions(&store.actions(s).at(k))
                        .iter()
                        .filter(|t| vals.solved[t.next as usize])
                        .map(|t| t.prob)
                        .sum()
                };
                if best_mass.is_nan() {
                    best_mass = arg.map_or(0.0, mass);
                }
                let m = mass(k);
                if m > best_mass {
                    best = best.min(q);
                    arg = Some(k);
                    best_mass = m;
                }
            }
        }
        // Penalty model: give up only where acting costs more than D. At a tie (within value
        // iteration's near-optimal tolerance) acting is kept, as value iteration keeps it: its
        // tie-break prefers the higher goal probability, and giving up has none. The value stays
        // min(D, Q).
        if let Some(d) = self.obj.penalty() {
            if best > d + crate::vi::near_optimal_tolerance(d) {
                return (d, None);
            }
            return (best.min(d), arg);
        }
        (best, arg)
    }

    /// Bellman backup; returns the residual. In the lexicographic model, a state whose estimate
    /// climbs above `goal_value + trap_threshold` is tested once, by exact graph analysis of what
    /// it can reach, for a policy that reaches the goal with probability 1; if there is none, it
    /// (and every reachable state without one) gets V = +inf. Without this, a cycle that avoids
    /// the risk of a dead end without ever reaching the goal (which h_max does not see) would make
    /// the values grow forever and LRTDP never terminate.
    fn update(&mut self, task: &Task, store: &mut StateStore, s: StateId) -> Result<f64, MdpError> {
        let (mut q, mut arg) = self.greedy(store, s);
        let i = s as usize;
        if self.obj.penalty().is_none()
            && q.is_finite()
            && q > self.obj.goal_value + self.trap_threshold
            && !self.trap_checked.contains(&s)
        {
            self.trap_checked.insert(s);
            let unsure = self.unsure_states(task, store, s)?;
            if unsure.contains(&s) {
                let vals = self.vi.values_mut();
                vals.grow(store.len());
                for x in unsure {
                    let xi = x as usize;
                    vals.v[xi] = f64::INFINITY;
                    vals.p[xi] = 0.0;
                    vals.act[xi] = NO_ACTION;
                    vals.known[xi] = true;
                    vals.solved[xi] = true;
                }
                q = f64::INFINITY;
                arg = None;
            }
        }
        let old = self.vi.values().v[i];
        let vals = self.vi.values_mut();
        vals.v[i] = q;
        vals.act[i] = arg.map_or(NO_ACTION, |k| store.actions(s).at(k).action);
        Ok(residual(old, q))
    }

    /// The unsolved states reachable from `s` from which no policy reaches the goal with
    /// probability 1 (exact graph analysis, `vi::almost_sure`; solved states are the
    /// boundary: finite ones are sure, +inf ones are not).
    fn unsure_states(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s: StateId,
    ) -> Result<Vec<StateId>, MdpError> {
        let solved = self.vi.values().solved.clone();
        let order = store.explore(task, s, |x| {
            solved.get(x as usize).copied().unwrap_or(false)
        })?;
        self.vi.values_mut().grow(store.len());
        for &x in &order {
            self.init_value(store, x);
        }
        let vals = self.vi.values_mut();
        // Boundary convention of `almost_sure`: p = 1 on goals and sure solved states. (A solved
        // state with a finite value and p < 1 was solved exactly, by the envelope search or
        // value iteration, and is not sure: its p stays.)
        for &x in &order {
            let xi = x as usize;
            if vals.solved[xi] && !vals.v[xi].is_finite() {
                vals.p[xi] = 0.0;
            }
        }
        let region: Vec<StateId> = order
            .iter()
            .rev()
            .copied()
            .filter(|&x| !vals.solved[x as usize] && !store.is_goal(x))
            .collect();
        let sure = crate::vi::almost_sure(store, vals, &region);
        Ok(region
            .into_iter()
            .zip(sure)
            .filter(|(_, ok)| !ok)
            .map(|(x, _)| x)
            .collect())
    }

    fn next_epoch(&mut self, n: usize) -> u32 {
        if self.stamp.len() < n {
            self.stamp.resize(n, 0);
        }
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.iter_mut().for_each(|x| *x = 0);
            self.epoch = 1;
        }
        self.epoch
    }

    /// CHECK-SOLVED of LRTDP (Bonet & Geffner, ICAPS 2003): the states of the greedy graph
    /// from `s` are labelled solved when every residual is within epsilon and the graph, after
    /// the final backups, is closed over solved states; otherwise they are backed up.
    fn check_solved(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s: StateId,
    ) -> Result<bool, MdpError> {
        let mut rv = true;
        let mut open = Vec::new();
        let mut closed = Vec::new();
        let ep = self.next_epoch(store.len());
        if !self.vi.values().is_solved(s) {
            open.push(s);
            self.stamp[s as usize] = ep;
        }
        while let Some(x) = open.pop() {
            closed.push(x);
            self.ensure(task, store, x)?;
            let (q, arg) = self.greedy(store, x);
            if residual(self.vi.values().v[x as usize], q) > self.epsilon {
                rv = false;
                continue;
            }
            let Some(k) = arg else { continue };
            let a = store.actions(x).at(k);
            if self.stamp.len() < store.len() {
                self.stamp.resize(store.len(), 0);
            }
            for t in store.transitions(&a) {
                let n = t.next;
                if !self.vi.values().is_solved(n) && self.stamp[n as usize] != ep {
                    self.stamp[n as usize] = ep;
                    open.push(n);
                }
            }
        }
        if rv {
            for &x in &closed {
                self.update(task, store, x)?;
                let vals = self.vi.values_mut();
                vals.solved[x as usize] = true;
                vals.p[x as usize] =
                    if vals.v[x as usize].is_finite() && vals.act[x as usize] != NO_ACTION {
                        1.0
                    } else {
                        0.0
                    };
            }
            // The final backups may switch a state to a tied action (equal Q within 1e-12, the
            // tie going to more mass on solved states) whose successors the check did not
            // visit: one of them may be unsolved, its value still a heuristic bound, so the
            // greedy graph is not closed. Then nothing is labelled, and the trials go on.
            let closed_graph = closed.iter().all(|&x| {
                let a = self.vi.values().act[x as usize];
                a == NO_ACTION
                    || store
                        .transitions_of(x, a as usize)
                        .is_some_and(|ts| ts.iter().all(|t| self.vi.values().is_solved(t.next)))
            });
            if !closed_graph {
                let vals = self.vi.values_mut();
                for &x in &closed {
                    vals.solved[x as usize] = false;
                }
                rv = false;
            }
        } else {
            while let Some(x) = closed.pop() {
                self.update(task, store, x)?;
            }
        }
        Ok(rv)
    }

    fn trial(&mut self, task: &Task, store: &mut StateStore, s0: StateId) -> Result<(), MdpError> {
        let mut visited = Vec::new();
        let mut s = s0;
        while !self.vi.values().is_solved(s) {
            visited.push(s);
            if visited.len() > self.max_trial_len {
                break;
            }
            if visited.len().is_multiple_of(1024) && store.clock().expired() {
                let r = self.envelope_residual(store, s0);
                store.clock().check("LRTDP", Some(r))?;
            }
            self.ensure(task, store, s)?;
            self.update(task, store, s)?;
            let i = s as usize;
            let a = self.vi.values().act[i];
            if a == NO_ACTION
                || (self.obj.penalty().is_none() && self.vi.values().v[i].is_infinite())
            {
                // Dead end (lexicographic: no sure way to the goal) or give up (penalty).
                let vals = self.vi.values_mut();
                vals.solved[i] = true;
                vals.act[i] = NO_ACTION;
                vals.p[i] = 0.0;
                break;
            }
            let ts = store.transitions_of(s, a as usize).unwrap_or_default();
            let mut u: f64 = self.rng.random::<f64>();
            let mut next = ts.last().map_or(s, |t| t.next);
            for t in ts {
                if u < t.prob {
                    next = t.next;
                    break;
                }
                u -= t.prob;
            }
            s = next;
        }
        while let Some(x) = visited.pop() {
            // No new heuristic during a labelling test: its states were tested against the old
            // estimates, and raising them midway could label unconverged values solved.
            self.checking = true;
            let solved = self.check_solved(task, store, x);
            self.checking = false;
            if !solved? {
                break;
            }
        }
        Ok(())
    }

    /// Whether the unsolved states reachable from `from` (not through solved states) number at
    /// most `small_region_vi` (expanding them on the way: the work is reused).
    fn region_is_small(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        from: StateId,
    ) -> Result<bool, MdpError> {
        let mut seen = std::collections::HashSet::new();
        let mut stack = vec![from];
        seen.insert(from);
        while let Some(s) = stack.pop() {
            if store.is_goal(s) {
                continue;
            }
            store.expand(task, s)?;
            self.vi.values_mut().grow(store.len());
            for a in store.actions(s) {
                for t in store.transitions(&a) {
                    if !self.vi.values().is_solved(t.next) && seen.insert(t.next) {
                        if seen.len() > self.small_region_vi {
                            return Ok(false);
                        }
                        stack.push(t.next);
                    }
                }
            }
        }
        Ok(true)
    }

    /// Goal probabilities of the decided policy over its envelope from `from` (penalty model).
    fn policy_goal_prob(&mut self, store: &StateStore, from: StateId) -> Result<(), MdpError> {
        let vals = self.vi.values_mut();
        let mut env = vec![from];
        let mut seen = std::collections::HashSet::new();
        seen.insert(from);
        let mut k = 0;
        while k < env.len() {
            let s = env[k];
            k += 1;
            let a = vals.act[s as usize];
            if a == NO_ACTION {
                continue;
            }
            for t in store.transitions_of(s, a as usize).unwrap_or_default() {
                if seen.insert(t.next) && !store.is_goal(t.next) {
                    env.push(t.next);
                }
            }
        }
        for &s in &env {
            vals.p[s as usize] = 0.0;
        }
        let cap = self.vi.max_sweeps;
        let mut sweeps = 0;
        loop {
            let vals = self.vi.values_mut();
            let mut res: f64 = 0.0;
            for &s in env.iter().rev() {
                let a = vals.act[s as usize];
                let np = if a == NO_ACTION {
                    0.0
                } else {
                    store
                        .transitions_of(s, a as usize)
                        .map(|ts| ts.iter().map(|t| t.prob * vals.p[t.next as usize]).sum())
                        .unwrap_or(0.0)
                };
                res = res.max((np - vals.p[s as usize]).abs());
                vals.p[s as usize] = np;
            }
            if res < P_EPSILON {
                return Ok(());
            }
            sweeps += 1;
            if sweeps >= cap {
                return Err(sweep_limit(
                    cap,
                    "LRTDP (goal probability of the policy)",
                    res,
                ));
            }
            store
                .clock()
                .check("LRTDP (goal probability of the policy)", Some(res))?;
        }
    }

    /// The largest Bellman residual over the unsolved states the greedy policy reaches from `s`
    /// (expanded ones; at most a million visited), for messages: how far the solve was from its
    /// tolerance.
    fn envelope_residual(&self, store: &StateStore, s: StateId) -> f64 {
        let vals = self.vi.values();
        let mut seen = std::collections::HashSet::new();
        let mut stack = vec![s];
        seen.insert(s);
        let mut worst: f64 = 0.0;
        while let Some(x) = stack.pop() {
            if vals.is_solved(x) || !store.is_expanded(x) || seen.len() > 1_000_000 {
                continue;
            }
            let (q, arg) = self.greedy(store, x);
            worst = worst.max(residual(vals.v[x as usize], q));
            if let Some(k) = arg {
                for t in store.transitions(&store.actions(x).at(k)) {
                    if seen.insert(t.next) {
                        stack.push(t.next);
                    }
                }
            }
        }
        worst
    }
}

fn residual(old: f64, new: f64) -> f64 {
    if old == new { 0.0 } else { (old - new).abs() }
}

impl Solver for Lrtdp {
    fn name(&self) -> &'static str {
        "lrtdp"
    }

    fn objective(&self) -> &Objective {
        &self.obj
    }

    fn values(&self) -> &Values {
        self.vi.values()
    }

    fn solve(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        from: StateId,
    ) -> Result<SolveStats, MdpError> {
        self.vi.values_mut().grow(store.len());
        if self.vi.values().is_solved(from) {
            return Ok(SolveStats {
                states_expanded: store.expanded_count(),
                ..Default::default()
            });
        }
        let solved_before = self.vi.values().solved.iter().filter(|&&b| b).count();
        let mut fallback = None;
        let mut trials = 0;
        // Whether the P* < 1 case goes to the envelope search (`envelope`) instead of value
        // iteration over the reachable states.
        let mut search = false;
        self.solves += 1;
        // The goal-reachability tests of `update` are per solve: a state tested in an earlier
        // solve may have been un-solved since (by the fallbacks below) and climb again.
        self.trap_checked.clear();
        if self.obj.has_zero_cost {
            fallback = Some("zero-cost transitions: solved by value iteration".to_string());
        } else if self.solves > 1
            && self.small_region_vi > 0
            && self.region_is_small(task, store, from)?
        {
            fallback = Some("small region: solved by value iteration".to_string());
        } else {
            self.init_value(store, from);
            while !self.vi.values().is_solved(from) {
                if trials >= self.max_trials {
                    return Err(MdpError::Limit {
                        limit: Limit::Trials,
                        value: format!("{} trials", self.max_trials),
                        during: format!(
                            "LRTDP (the value at the start is only bounded: {} at least {:.6})",
                            match self.obj.criterion {
                                Criterion::Cost => "cost",
                                Criterion::Reward => "-reward",
                            },
                            self.vi.values().v[from as usize]
                        ),
                        residual: Some(self.envelope_residual(store, from)),
                    });
                }
                if store.clock().expired() {
                    let r = self.envelope_residual(store, from);
                    store.clock().check("LRTDP", Some(r))?;
                }
                self.trial(task, store, from)?;
                trials += 1;
            }
            if self.obj.dead_ends == DeadEnds::Lexicographic
                && self.vi.values().v[from as usize].is_infinite()
            {
                search = true;
                fallback = Some(
                    "the goal cannot be reached with certainty (P* < 1): lexicographic envelope search (LAO* on MaxProb, then the conditioned cost)".to_string(),
                );
            }
        }
        if fallback.is_some() {
            // Un-solve the states LRTDP found to be (possibly partial) dead ends; keep the sure ones.
            // (The search keeps the unexpanded ones, h = +inf: exact dead ends, unless a pattern
            // database, +inf wherever P* < 1, was in use.)
            let keep_unexpanded = search && self.h.pdb().is_none();
            let vals = self.vi.values_mut();
            for i in 0..vals.v.len() {
                if vals.solved[i]
                    && !store.is_goal(i as StateId)
                    && !(vals.v[i].is_finite() && vals.p[i] == 1.0)
                    && (!keep_unexpanded || store.is_expanded(i as StateId))
                {
                    vals.solved[i] = false;
                }
            }
            trials += if search {
                self.envelope_search(task, store, from)?
            } else {
                self.vi.solve(task, store, from)?.iterations
            };
        } else if self.obj.penalty().is_some() {
            self.policy_goal_prob(store, from)?;
        } else {
            // Lexicographic with P* = 1 at the start: the expanded states the trials left at
            // V = +inf have no sure way to the goal but may reach it with 0 < P* < 1; they are
            // left unsolved (solved exactly, by the envelope search, when asked for), not
            // reported as dead ends. So are the unexpanded ones a pattern database put at +inf
            // (it does wherever P* < 1); h_max's are exact dead ends.
            let pdb = self.h.pdb().is_some();
            let vals = self.vi.values_mut();
            for i in 0..vals.v.len() {
                let s = i as StateId;
                if vals.solved[i]
                    && vals.v[i].is_infinite()
                    && (pdb || store.is_expanded(s))
                    && !store.is_goal(s)
                {
                    vals.solved[i] = false;
                    vals.act[i] = NO_ACTION;
                    vals.p[i] = 0.0;
                }
            }
        }
        let solved_after = self.vi.values().solved.iter().filter(|&&b| b).count();
        Ok(SolveStats {
            states_expanded: store.expanded_count(),
            states_solved: solved_after.saturating_sub(solved_before),
            iterations: trials,
            fallback,
            pattern_database: self.h.pdb().map(|p| crate::solver::PdbStats {
                facts: p.pattern().len(),
                abstract_states: p.len(),
            }),
        })
    }
}
