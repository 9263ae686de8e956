//! Anytime planning with bounds: Bounded RTDP (McMahan, Likhachev & Gordon, "Bounded real-time
//! dynamic programming: RTDP with monotone upper bounds and performance guarantees", ICML 2005)
//! on the internal minimisation form of [`crate::objective`] (issue 14, part 5).
//!
//! Every state keeps a lower bound L and an upper bound U on the optimal expected cost V*.
//! Trials start at the initial state, follow the action greedy on L, back both bounds up (on the way
//! down and again on the way back), and pick each next state with probability proportional to
//! P(s'|s,a)·(U(s') − L(s')); a trial ends at a goal, a dead end, or once the expected gap of the
//! successors falls below (U(s0) − L(s0)) / τ (the paper's test). The solve ends when
//! U(s0) − L(s0) ≤ ε·(1 + |L(s0)|), or when a [`crate::Limits`] bound (states, memory, seconds,
//! trials) stops it: then the bounds reached so far are returned ([`BoundedSolution::stopped_by`]),
//! not an error. Only the states the trials touch are expanded.
//!
//! **Soundness.** Both bounds start sound and stay so, because the Bellman operator T is monotone
//! and V* = T V*: L ≤ V* implies T L ≤ V*, U ≥ V* implies T U ≥ V* (each is also kept monotone:
//! L never decreases, U never increases). Self-loops are solved for in each backup as in LRTDP
//! (`vi::solve_self_loop`), which keeps both directions sound.
//! - L starts at the admissible heuristic ([`HeuristicKind`]: h_max, LM-cut or 0 on the
//!   all-outcomes determinisation, or the pattern database), plus the goal's terminal value. Admissibility needs
//!   non-negative costs, and the policy guarantee below needs positive ones: tasks with
//!   zero-cost or negative-cost transitions are refused (use `--solver vi`).
//! - U starts at the dead-end penalty D in the penalty model (giving up always costs D, so
//!   V* ≤ D), and at +inf in the lexicographic model, where no finite bound is sound in general
//!   (a state with P* < 1 has no policy that reaches the goal surely: V = +inf in the sure-goal
//!   search LRTDP also runs). U(s) becomes finite once some action leads only to states with a
//!   finite U: it is then the cost of an explicit closed policy.
//!
//! **The policy.** U starts with U ≥ T U and is only lowered by backups, so it stays an
//! "upper bound of its own greedy policy": with positive costs, the policy π that picks at each
//! state the action of least Q_U (gives up where D is less, and at unexpanded states in the
//! penalty model) is proper where U is finite and its expected cost is at most U (Bertsekas &
//! Tsitsiklis 1996, SSP: U ≥ T_π U). [`BoundedSolution::policy`] is that policy; it can be
//! evaluated exactly ([`BoundedSolution::evaluate_policy`]). In the lexicographic model, a finite
//! U(s0) therefore certifies P* = 1 at the start. When U(s0) = +inf there is no certified policy:
//! [`BoundedSolution::first_action`] is then the action greedy on L.
//!
//! **Closed policies (lexicographic model).** U becomes finite there only through explicit
//! policies that are closed (every state they reach has an action) and evaluated exactly: a
//! verified y ≥ J_π (T_π y ≤ y) lowers U, U = min(U, y), which keeps U ≥ T U (T U ≤ T y ≤ T_π y ≤
//! y). Three are tried: the policy greedy on L after trials 1, 2, 4, 8, …; where the solve has used
//! 1/16 of its time without a finite U(s0) (large tasks whose greedy policy never closes: IPPC
//! 2008 boxworld, IPPC 2006 random), the RFF-style closure (Teichteil-Königsbuch, Kuter &
//! Infantes, "Incremental plan aggregation for generating policies in MDPs", AAMAS 2010):
//! satisficing plans of the all-outcomes determinisation ([`crate::rff`]) from the start and then
//! from every state the partial policy reaches and does not cover, until none is left (resumed at
//! the doubling points while U(s0) = +inf); after it, the policy greedy on U at the same doubling
//! points and once when a limit stops the solve (a policy-iteration step: J_π ≤ U already, so it
//! only tightens). Where the determinised search proves that a state has no sure way to the goal
//! (no plan that avoids the states already so proved), both bounds become +inf there (sound:
//! V = +inf in the sure-goal search).

use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;
use tandem_ppddl::Task;

use crate::error::MdpError;
use crate::eval::{Controller, Evaluation, evaluate};
use crate::heuristic::{Heuristic, HeuristicKind};
use crate::limits::Limit;
use crate::objective::Objective;
use crate::rff::{Budget, DetPlanner, Search};
use crate::store::{StateId, StateStore};
use crate::values::NO_ACTION;
use crate::vi::solve_self_loop;
use std::collections::{HashMap, HashSet};

/// In the lexicographic model, once L(s0) exceeds the goal's value by this much (in criterion
/// units, as LRTDP's `trap_threshold`), the reachable states are analysed once for a sure way to
/// the goal (`Bounds::mark_unsure`).
const TRAP_THRESHOLD: f64 = 1e3;

/// Settings of [`solve_bounded`] (Bounded RTDP, McMahan et al. ICML 2005).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrtdpConfig {
    /// The admissible heuristic giving the initial lower bound (with [`HeuristicKind::Pdb`], h_max
    /// until [`crate::heuristic::PDB_AFTER_EXPANSIONS`] states are expanded, as in LRTDP).
    pub heuristic: HeuristicKind,
    /// Seed of the outcome sampling.
    pub seed: u64,
    /// Converged when U(s0) − L(s0) ≤ epsilon · (1 + |L(s0)|).
    pub epsilon: f64,
    /// The paper's τ: a trial ends once the expected successor gap is below gap(s0) / τ.
    pub tau: f64,
    /// Longest trial (steps) before it is cut short.
    pub max_trial_len: usize,
    /// Trials of one solve; reaching it stops the solve with its bounds.
    pub max_trials: usize,
}

impl Default for BrtdpConfig {
    /// h_max, seed 0, ε = 1e-9, τ = 10 (the paper's), trials of at most 100 000 steps, the
    /// default trial limit.
    fn default() -> Self {
        BrtdpConfig {
            heuristic: HeuristicKind::HMax,
            seed: 0,
            epsilon: 1e-9,
            tau: 10.0,
            max_trial_len: 100_000,
            max_trials: crate::limits::Limits::default().max_trials,
        }
    }
}

/// What [`solve_bounded`] found: bounds on the optimal value at the start and the policy greedy on
/// the upper bound (see the module doc for what is guaranteed).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BoundedSolution {
    /// Lower bound on the optimal expected cost at the start (internal minimisation form). In the
    /// lexicographic model before a policy is certified, it bounds the cost conditioned on reaching
    /// the goal (goal value + h_max at the start, or the search's bound if lower): the search's
    /// own bound holds only for the policies that reach the goal surely, and P* = 1 is not known.
    pub lower: f64,
    /// Upper bound on it (+inf: none found yet).
    pub upper: f64,
    /// Whether the gap closed to the tolerance (the value is then V* within it).
    pub converged: bool,
    /// The limit that stopped the solve before convergence, if any.
    pub stopped_by: Option<Limit>,
    /// The limit's message (what was running, the flag that raises it).
    pub stop_message: Option<String>,
    /// Trials run.
    pub trials: usize,
    /// States expanded in the store.
    pub states_expanded: usize,
    /// The policy greedy on U, per interned state (ground action index, or [`NO_ACTION`]: goal,
    /// give up, unexpanded or no finite bound).
    #[serde(skip)]
    pub policy: Vec<u32>,
    /// The first action: of the certified policy when U(s0) is finite, else greedy on L.
    pub first_action: Option<usize>,
    /// Whether `policy` is certified at the start (U(s0) finite: its expected cost is ≤ upper).
    pub certified: bool,
    /// The start state.
    #[serde(skip)]
    pub start: StateId,
    /// What the RFF closure did, where it ran (lexicographic model, no upper bound at the start
    /// after the first closing of the policy greedy on L).
    pub closure: Option<ClosureReport>,
}

/// The work of the RFF closure ([`solve_bounded`]; Teichteil-Königsbuch, Kuter & Infantes, AAMAS
/// 2010).
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct ClosureReport {
    /// Determinised plans added to the policy.
    pub plans: usize,
    /// Determinised searches run (plans, proofs of no plan, searches cut by the budget).
    pub searches: usize,
    /// Nodes those searches expanded.
    pub search_nodes: usize,
    /// States proved to have no sure way to the goal (P* < 1).
    pub unsure: usize,
    /// States the policy covers.
    pub covered: usize,
    /// Whether every state the policy reaches was covered, and the policy evaluated.
    pub completed: bool,
    /// States of the closed policy from the start (0 until completed).
    pub closed_states: usize,
    /// Seconds into the solve when the closure was completed (0 until then).
    pub seconds: f64,
}

impl BoundedSolution {
    /// The bounds in the criterion's units ([`Objective::report`]): (lower, upper) on the optimal
    /// value, `None` where that side is unbounded. For a maximised reward the internal upper bound
    /// on cost is the lower bound on reward.
    pub fn report_bounds(&self, obj: &Objective) -> (Option<f64>, Option<f64>) {
        let (a, b) = (obj.report(self.lower), obj.report(self.upper));
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        (lo.is_finite().then_some(lo), hi.is_finite().then_some(hi))
    }

    /// Exact evaluation ([`evaluate`]) of [`BoundedSolution::policy`] from the start; expands
    /// nothing new in the lexicographic model when the policy is certified (all its states are
    /// expanded), and ends episodes at unexpanded states in the penalty model (giving up).
    /// `None` when the policy is not certified.
    pub fn evaluate_policy(
        &self,
        task: &Task,
        store: &mut StateStore,
        obj: &Objective,
    ) -> Option<Result<Evaluation, MdpError>> {
        if !self.certified {
            return None;
        }
        let mut c = FixedPolicy(&self.policy);
        Some(evaluate(task, store, &mut c, obj, self.start))
    }
}

/// A stationary policy given as a table (state id -> action), for [`evaluate`].
struct FixedPolicy<'a>(&'a [u32]);

impl Controller for FixedPolicy<'_> {
    type Memory = ();
    fn start(&mut self, _: &Task, _: &mut StateStore, _: StateId) -> Result<(), MdpError> {
        Ok(())
    }
    fn act(
        &mut self,
        _: &Task,
        store: &mut StateStore,
        s: StateId,
        _: &(),
    ) -> Result<Option<usize>, MdpError> {
        // Only expanded states have a decision (no state is expanded for the policy's sake).
        Ok(match self.0.get(s as usize) {
            Some(&a) if a != NO_ACTION && store.is_expanded(s) => Some(a as usize),
            _ => None,
        })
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

struct Bounds {
    obj: Objective,
    h: Heuristic,
    lo: Vec<f64>,
    up: Vec<f64>,
    known: Vec<bool>,
    rng: SmallRng,
    cfg: BrtdpConfig,
    /// Reused state of `init`'s heuristic evaluation.
    scratch: tandem_ppddl::State,
    /// Whether the RFF closure has run.
    rff_tried: bool,
}

/// The share of the time limit after which the RFF closure runs if no upper bound at the start
/// was found by then (then resumed at the doubling points while U(s0) = +inf). Problems that
/// Bounded RTDP solves within it never run the closure.
const RFF_AFTER: f64 = 1.0 / 16.0;

/// Nodes one determinised search of the RFF closure may expand.
const RFF_MAX_NODES: usize = 1_000_000;

/// The state of the RFF closure ([`Bounds::rff_close`]), kept between its calls.
struct Closure {
    planner: DetPlanner,
    /// The partial policy: state -> action entry.
    policy: HashMap<StateId, usize>,
    /// Per state, the policy states that had an action into it (stale entries are checked).
    preds: HashMap<StateId, Vec<StateId>>,
    /// States the policy reaches that are still to cover.
    stack: Vec<StateId>,
    /// The states proved unsure (no sure way to the goal), by their words.
    unsure: HashSet<Vec<u64>>,
    started: bool,
    evaluated: bool,
    /// Determinised plans made, states proved unsure, states of the closed policy.
    plans: usize,
    marked: usize,
    closed_states: usize,
    seconds: f64,
}

impl Closure {
    fn new(task: &Task, obj: &Objective) -> Self {
        Closure {
            planner: DetPlanner::new(task, obj),
            policy: HashMap::new(),
            preds: HashMap::new(),
            stack: Vec::new(),
            unsure: HashSet::new(),
            started: false,
            evaluated: false,
            plans: 0,
            marked: 0,
            closed_states: 0,
            seconds: 0.0,
        }
    }

    /// `s` is proved unsure: the policy states whose action can reach it lose that action and are
    /// covered again.
    fn revise(&mut self, store: &StateStore, s: StateId) {
        for p in self.preds.remove(&s).unwrap_or_default() {
            if let Some(&k) = self.policy.get(&p)
                && store
                    .transitions(&store.actions(p).at(k))
                    .iter()
                    .any(|t| t.next == s)
            {
                self.policy.remove(&p);
                self.stack.push(p);
            }
        }
    }
}

impl Bounds {
    fn new(task: &Task, obj: &Objective, cfg: BrtdpConfig) -> Self {
        Bounds {
            obj: *obj,
            h: Heuristic::new(cfg.heuristic, task, obj),
            lo: Vec::new(),
            up: Vec::new(),
            known: Vec::new(),
            rng: SmallRng::seed_from_u64(cfg.seed),
            cfg,
            scratch: tandem_ppddl::State::default(),
            rff_tried: false,
        }
    }

    /// Lexicographic model: whether the RFF closure is due before the next doubling point, the
    /// solve having used [`RFF_AFTER`] of its time without an upper bound at the start.
    fn rff_due(&self, store: &StateStore, s0: StateId) -> bool {
        self.obj.penalty().is_none()
            && !self.rff_tried
            && self.up[s0 as usize].is_infinite()
            && store.clock().elapsed() > RFF_AFTER * store.limits().max_seconds
    }

    fn grow(&mut self, n: usize) {
        if self.lo.len() < n {
            self.lo.resize(n, 0.0);
            self.up.resize(n, f64::INFINITY);
            self.known.resize(n, false);
        }
    }

    /// Initial bounds of `s`: the terminal value at goals; [gv + h, D or +inf] elsewhere.
    fn init(&mut self, store: &StateStore, s: StateId) {
        self.grow(store.len());
        let i = s as usize;
        if self.known[i] {
            return;
        }
        self.known[i] = true;
        let gv = self.obj.goal_value;
        if store.is_goal(s) {
            self.lo[i] = gv;
            self.up[i] = gv;
            return;
        }
        self.scratch.copy_from_words(store.words(s));
        let h = self.h.eval(&self.scratch);
        match self.obj.penalty() {
            Some(d) => {
                self.lo[i] = (gv + h).min(d);
                self.up[i] = d;
            }
            None => {
                self.lo[i] = gv + h;
                self.up[i] = f64::INFINITY;
            }
        }
    }

    /// Expands `s` and initialises its successors.
    fn ensure(&mut self, task: &Task, store: &mut StateStore, s: StateId) -> Result<(), MdpError> {
        if !store.is_expanded(s) {
            store.expand(task, s)?;
            self.grow(store.len());
            // `--heuristic pdb`: the pattern database is built after as many expansions as in
            // LRTDP; bounds set before stay sound (each was admissible when set).
            self.h.prepare(
                task,
                &self.obj,
                store.expanded_count(),
                crate::heuristic::PDB_AFTER_EXPANSIONS,
                store.clock(),
            );
            for k in 0..store.successor_slice(s).len() {
                let t = store.successor_slice(s)[k];
                self.init(store, t);
            }
        }
        Ok(())
    }

    /// (Q_L, Q_U) of action entry `k` of expanded state `s`, self-loops solved for.
    fn q(&self, store: &StateStore, s: StateId, k: usize) -> (f64, f64) {
        let a = store.actions(s).at(k);
        let (mut ql, mut qu, mut ws, mut wo) = (0.0, 0.0, 0.0, 0.0);
        for t in store.transitions(&a) {
            let c = self.obj.cost(&t);
            if t.next == s {
                ws += t.prob;
                ql += t.prob * c;
                qu += t.prob * c;
            } else {
                wo += t.prob;
                let n = t.next as usize;
                ql += t.prob * (c + self.lo[n]);
                qu += t.prob * (c + self.up[n]);
            }
        }
        (solve_self_loop(ql, ws, wo), solve_self_loop(qu, ws, wo))
    }

    /// Backs both bounds of expanded non-goal state `s` up; returns the action entry greedy on L
    /// (None: no action, or giving up is no worse).
    fn backup(&mut self, store: &StateStore, s: StateId) -> Option<usize> {
        let (mut bl, mut bu, mut arg) = (f64::INFINITY, f64::INFINITY, None);
        for k in 0..store.actions(s).len() {
            let (ql, qu) = self.q(store, s, k);
            if ql < bl {
                bl = ql;
                arg = Some(k);
            }
            bu = bu.min(qu);
        }
        if let Some(d) = self.obj.penalty() {
            if bl >= d {
                arg = None;
            }
            bl = bl.min(d);
            bu = bu.min(d);
        }
        let i = s as usize;
        // Monotone: L never decreases, U never increases (both stay sound, see the module doc).
        self.lo[i] = self.lo[i].max(bl);
        self.up[i] = self.up[i].min(bu);
        if self.lo[i] > self.up[i] {
            // Rounding only: both are sound, so they meet at V*.
            self.lo[i] = self.up[i];
        }
        arg
    }

    fn gap(&self, s: StateId) -> f64 {
        let i = s as usize;
        if self.up[i] == self.lo[i] {
            0.0
        } else {
            self.up[i] - self.lo[i]
        }
    }

    fn trial(&mut self, task: &Task, store: &mut StateStore, s0: StateId) -> Result<(), MdpError> {
        let threshold = self.gap(s0) / self.cfg.tau;
        let mut visited = Vec::new();
        let mut s = s0;
        let mut weights: Vec<(StateId, f64)> = Vec::new();
        loop {
            if store.is_goal(s) {
                break;
            }
            visited.push(s);
            if visited.len() > self.cfg.max_trial_len {
                break;
            }
            if visited.len().is_multiple_of(1024) {
                store.clock().check("Bounded RTDP", None)?;
                if self.rff_due(store, s0) {
                    // Long trials and no upper bound yet: end this one for the RFF closure.
                    break;
                }
            }
            self.ensure(task, store, s)?;
            let Some(k) = self.backup(store, s) else {
                break;
            };
            if self.lo[s as usize].is_infinite() {
                break;
            }
            // Next state by P·(U − L); states with an infinite gap first, by P.
            weights.clear();
            let mut inf_mass = 0.0;
            let mut b = 0.0;
            for t in store.transitions(&store.actions(s).at(k)) {
                let g = self.gap(t.next);
                if g.is_infinite() {
                    // Marked by a negative weight: minus its probability.
                    inf_mass += t.prob;
                    weights.push((t.next, -t.prob));
                } else {
                    b += t.prob * g;
                    weights.push((t.next, t.prob * g));
                }
            }
            let next = if inf_mass > 0.0 {
                let mut u = self.rng.random::<f64>() * inf_mass;
                let mut pick = None;
                for &(n, w) in &weights {
                    if w < 0.0 {
                        pick = Some(n);
                        if u < -w {
                            break;
                        }
                        u += w;
                    }
                }
                pick
            } else if b <= 0.0 || b < threshold {
                None
            } else {
                let mut u = self.rng.random::<f64>() * b;
                let mut pick = None;
                for &(n, w) in &weights {
                    if w > 0.0 {
                        pick = Some(n);
                        if u < w {
                            break;
                        }
                        u -= w;
                    }
                }
                pick
            };
            match next {
                Some(n) => s = n,
                None => break,
            }
        }
        while let Some(x) = visited.pop() {
            if store.is_expanded(x) {
                self.backup(store, x);
            }
        }
        Ok(())
    }

    /// Lexicographic model: exact graph analysis of the states reachable from `s0` (all of them
    /// expanded, within the store's limits): the states from which some policy reaches the goal
    /// with probability 1 (the greatest fixed point R of "can reach the goal using only actions
    /// that stay in R", de Alfaro 1997). The others have V = +inf in the sure-goal search, so
    /// both bounds become +inf there (sound, and it ends the trials that would circle in such
    /// traps, whose L grows without bound). Returns whether `s0` is sure.
    fn mark_unsure(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s0: StateId,
    ) -> Result<bool, MdpError> {
        let order = store.explore(task, s0, |_| false)?;
        self.grow(store.len());
        for &s in &order {
            self.init(store, s);
        }
        let mut inr = vec![false; store.len()];
        for &s in &order {
            inr[s as usize] = true;
        }
        loop {
            // W: the states of R that reach the goal through actions staying in R.
            let mut w = vec![false; store.len()];
            for &s in &order {
                w[s as usize] = store.is_goal(s);
            }
            let mut changed = true;
            let mut sweeps = 0usize;
            while changed {
                changed = false;
                sweeps += 1;
                if sweeps.is_multiple_of(64) {
                    store.clock().check("Bounded RTDP (sure states)", None)?;
                }
                for &s in order.iter().rev() {
                    if w[s as usize] || store.is_goal(s) {
                        continue;
                    }
                    let ok = store.actions(s).iter().any(|a| {
                        let ts = store.transitions(&a);
                        ts.iter().all(|t| inr[t.next as usize])
                            && ts.iter().any(|t| w[t.next as usize])
                    });
                    if ok {
                        w[s as usize] = true;
                        changed = true;
                    }
                }
            }
            if order.iter().all(|&s| w[s as usize] == inr[s as usize]) {
                break;
            }
            inr = w;
        }
        for &s in &order {
            if !inr[s as usize] {
                self.lo[s as usize] = f64::INFINITY;
                self.up[s as usize] = f64::INFINITY;
            }
        }
        Ok(inr[s0 as usize])
    }

    /// Lexicographic model: closes the policy greedy on L from `s0` (expanding at most `budget`
    /// new states; backing each visited state up on the way, which is sound) and evaluates it on
    /// its closure; where it reaches the goal with probability 1, a verified bound y ≥ J_π ≥ V* on
    /// its expected cost (T_π y ≤ y, checked) lowers U: U = min(U, y), which keeps U ≥ T U
    /// (T U ≤ T y ≤ T_π y ≤ y). This is what
    /// makes U finite through cycles, where backups from U = +inf alone never would. Returns
    /// whether the policy closed within the budget.
    fn close(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s0: StateId,
        budget: usize,
    ) -> Result<bool, MdpError> {
        let mut order: Vec<StateId> = Vec::new();
        let mut act: Vec<Option<usize>> = Vec::new();
        let mut stack = vec![s0];
        let mut seen = std::collections::HashSet::new();
        seen.insert(s0);
        let mut fresh = 0;
        while let Some(s) = stack.pop() {
            if store.is_goal(s) {
                continue;
            }
            if !store.is_expanded(s) {
                if fresh >= budget {
                    return Ok(false);
                }
                fresh += 1;
                self.ensure(task, store, s)?;
            }
            if order.len().is_multiple_of(1024) {
                store
                    .clock()
                    .check("Bounded RTDP (closing a policy)", None)?;
            }
            let arg = if self.lo[s as usize].is_infinite() {
                None
            } else {
                self.backup(store, s)
            };
            order.push(s);
            act.push(arg);
            if let Some(k) = arg {
                for t in store.transitions(&store.actions(s).at(k)) {
                    if seen.insert(t.next) {
                        stack.push(t.next);
                    }
                }
            }
        }
        self.evaluate_chain(store, &order, &act)
    }

    /// Evaluates the stationary policy `act` (an action entry, or `None`: no action) on the states
    /// `order` (`order[0]` the start; every non-goal successor of an action taken is in `order`),
    /// and lowers U by the verified bound y ≥ J_π where it reaches the goal with probability 1
    /// (see [`Bounds::close`]). Returns whether the start is such a state.
    fn evaluate_chain(
        &mut self,
        store: &StateStore,
        order: &[StateId],
        act: &[Option<usize>],
    ) -> Result<bool, MdpError> {
        let index: std::collections::HashMap<StateId, usize> =
            order.iter().enumerate().map(|(i, &s)| (s, i)).collect();
        // Edges of the closed chain: (successor index or None for a goal, probability, cost).
        let n = order.len();
        let mut edges: Vec<Vec<(Option<usize>, f64, f64)>> = Vec::with_capacity(n);
        for (i, &s) in order.iter().enumerate() {
            let mut es = Vec::new();
            if let Some(k) = act[i] {
                for t in store.transitions(&store.actions(s).at(k)) {
                    let j = if store.is_goal(t.next) {
                        None
                    } else {
                        Some(index[&t.next])
                    };
                    es.push((j, t.prob, self.obj.cost(&t)));
                }
            }
            edges.push(es);
        }
        // Sure states: every state they reach can reach the goal (finite Markov chain).
        let mut preds: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut reach = vec![false; n];
        let mut queue = Vec::new();
        for (i, es) in edges.iter().enumerate() {
            for &(j, _, _) in es {
                match j {
                    Some(j) => preds[j].push(i),
                    None => {
                        if !reach[i] {
                            reach[i] = true;
                            queue.push(i);
                        }
                    }
                }
            }
        }
        while let Some(i) = queue.pop() {
            for &q in &preds[i] {
                if !reach[q] {
                    reach[q] = true;
                    queue.push(q);
                }
            }
        }
        let mut bad: Vec<bool> = reach.iter().map(|r| !r).collect();
        let mut queue: Vec<usize> = (0..n).filter(|&i| bad[i]).collect();
        while let Some(i) = queue.pop() {
            for &q in &preds[i] {
                if !bad[q] {
                    bad[q] = true;
                    queue.push(q);
                }
            }
        }
        // J_π on the sure states by Gauss-Seidel from L (≤ J_π), to the evaluation tolerance
        // of `eval` (relative change below 1e-13), self-loops solved for.
        let gv = self.obj.goal_value;
        let mut x: Vec<f64> = order.iter().map(|&s| self.lo[s as usize]).collect();
        let cap = store.limits().max_sweeps;
        let mut sweeps = 0;
        loop {
            let mut res: f64 = 0.0;
            for i in (0..n).rev() {
                if bad[i] {
                    continue;
                }
                let (mut q, mut ws, mut wo) = (0.0, 0.0, 0.0);
                for &(j, p, c) in &edges[i] {
                    if j == Some(i) {
                        ws += p;
                        q += p * c;
                    } else {
                        wo += p;
                        q += p * (c + j.map_or(gv, |j| x[j]));
                    }
                }
                let v = solve_self_loop(q, ws, wo);
                res = res.max((v - x[i]).abs() / (1.0 + v.abs()));
                x[i] = v;
            }
            sweeps += 1;
            if res < 1e-13 {
                break;
            }
            if sweeps >= cap {
                return Ok(false);
            }
            store
                .clock()
                .check("Bounded RTDP (evaluating a policy)", Some(res))?;
        }
        // The iterate approaches J_π from below, so it is not itself an upper bound. Raised by
        // δ(1 + z), z = x - goal value (the cost still to pay), it is one if T_π y ≤ y: for a proper
        // π, T_π is monotone and its iterates from such a y fall to J_π, so J_π ≤ y. At the fixed
        // point T_π y - y = -δ c̄ (c̄ the expected immediate cost, positive), so the check holds
        // once the residual is below δ c̄; the smallest δ of the schedule that passes is used,
        // and where none does (a chain that mixes too slowly for the tolerance) U is left as it is.
        let mut y: Vec<f64> = vec![0.0; n];
        let mut verified = false;
        for delta in [1e-12, 1e-11, 1e-10, 1e-8, 1e-6, 1e-4] {
            for i in 0..n {
                y[i] = x[i] + delta * (1.0 + (x[i] - gv).max(0.0));
            }
            verified = (0..n).filter(|&i| !bad[i]).all(|i| {
                let q: f64 = edges[i]
                    .iter()
                    .map(|&(j, p, c)| p * (c + j.map_or(gv, |j| y[j])))
                    .sum();
                q <= y[i]
            });
            if verified {
                break;
            }
        }
        if !verified {
            return Ok(false);
        }
        for (i, &s) in order.iter().enumerate() {
            if !bad[i] && y[i] < self.up[s as usize] {
                self.up[s as usize] = y[i].max(self.lo[s as usize]);
            }
        }
        Ok(!bad.first().copied().unwrap_or(false))
    }

    /// Lexicographic model: evaluates the policy greedy on U from `s0` (over expanded states, no
    /// new expansion) as [`Bounds::close`] does the one greedy on L: its verified bound
    /// y ≥ J_π lowers U where it reaches the goal surely (a policy-iteration step; U ≥ T U is kept
    /// by the same argument). With U ≥ T U, J_π ≤ U already, so this can only tighten U.
    fn close_upper(&mut self, store: &StateStore, s0: StateId) -> Result<bool, MdpError> {
        let mut order = Vec::new();
        let mut act = Vec::new();
        let mut seen = std::collections::HashSet::new();
        let mut stack = vec![s0];
        seen.insert(s0);
        while let Some(s) = stack.pop() {
            if store.is_goal(s) {
                continue;
            }
            let k = if store.is_expanded(s) && self.up[s as usize].is_finite() {
                self.upper_greedy(store, s)
            } else {
                None
            };
            order.push(s);
            act.push(k);
            if let Some(k) = k {
                for t in store.transitions(&store.actions(s).at(k)) {
                    if seen.insert(t.next) {
                        stack.push(t.next);
                    }
                }
            }
        }
        self.evaluate_chain(store, &order, &act)
    }

    /// Lexicographic model: the RFF-style closure (Teichteil-Königsbuch, Kuter & Infantes,
    /// "Incremental plan aggregation for generating policies in MDPs", AAMAS 2010), resumed from
    /// `c` until `deadline` (seconds on the store's clock). A plan of the all-outcomes
    /// determinisation ([`crate::rff::DetPlanner`], greedy best-first on h_add) is made from the
    /// start, then from every state an action of the partial policy can reach that the policy does
    /// not cover yet, each search ending at a goal or at a covered state; every state of a plan
    /// gets the plan's action (its other outcomes join the states to cover). Where no plan exists
    /// that avoids the actions with an outcome in a state proved unsure, the state has no sure way
    /// to the goal (P* < 1, see [`crate::rff`]): both bounds become +inf there (sound, as in
    /// [`Bounds::mark_unsure`]), and the policy states with an action into it are planned again.
    /// Once every state the policy reaches is covered (full closure: only then is its value a
    /// bound), the policy is evaluated exactly by [`Bounds::evaluate_chain`], which lowers U
    /// where it reaches the goal surely. Returns whether the closure was completed.
    fn rff_close(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        s0: StateId,
        c: &mut Closure,
        deadline: f64,
    ) -> Result<bool, MdpError> {
        if c.evaluated {
            return Ok(true);
        }
        if !c.started {
            c.started = true;
            c.stack.push(s0);
        }
        while let Some(s) = c.stack.pop() {
            if store.is_goal(s) || c.policy.contains_key(&s) {
                continue;
            }
            self.ensure(task, store, s)?;
            if self.lo[s as usize].is_infinite() {
                // Proved unsure (by this closure, the trap test or the heuristic).
                c.revise(store, s);
                continue;
            }
            if store.clock().elapsed() > deadline {
                c.stack.push(s);
                return Ok(false);
            }
            store.clock().check("Bounded RTDP (RFF closure)", None)?;
            let st = store.state(s);
            let found = {
                let (policy, unsure, lo) = (&c.policy, &c.unsure, &self.lo);
                let st_ref: &StateStore = store;
                c.planner.plan(
                    task,
                    &st,
                    |x| st_ref.lookup(x).is_some_and(|id| policy.contains_key(&id)),
                    |x| {
                        unsure.contains(x.words())
                            || st_ref.lookup(x).is_some_and(|id| {
                                lo.get(id as usize).is_some_and(|l| l.is_infinite())
                            })
                    },
                    Budget {
                        max_nodes: RFF_MAX_NODES,
                        clock: st_ref.clock(),
                        deadline,
                    },
                )
            };
            match found {
                Search::Plan(steps) => {
                    c.plans += 1;
                    for (x, a) in steps {
                        let id = store.intern(task, &x)?;
                        if c.policy.contains_key(&id) || store.is_goal(id) {
                            continue;
                        }
                        self.ensure(task, store, id)?;
                        let Some(k) = store.actions(id).iter().position(|e| e.action == a) else {
                            return Err(MdpError::Invalid(format!(
                                "RFF closure: the planned action {} is not stored at its state",
                                task.actions[a as usize].name
                            )));
                        };
                        c.policy.insert(id, k);
                        for t in store.transitions(&store.actions(id).at(k)) {
                            c.preds.entry(t.next).or_default().push(id);
                            if !store.is_goal(t.next) && !c.policy.contains_key(&t.next) {
                                c.stack.push(t.next);
                            }
                        }
                    }
                }
                Search::NoPlan => {
                    c.marked += 1;
                    c.unsure.insert(store.words(s).to_vec());
                    self.lo[s as usize] = f64::INFINITY;
                    self.up[s as usize] = f64::INFINITY;
                    if s == s0 {
                        return Ok(false);
                    }
                    c.revise(store, s);
                }
                Search::Budget => {
                    c.stack.push(s);
                    return Ok(false);
                }
            }
        }
        // Closed: the policy's states from the start, each with its action.
        let mut order = Vec::new();
        let mut act = Vec::new();
        let mut seen = std::collections::HashSet::new();
        let mut stack = vec![s0];
        seen.insert(s0);
        while let Some(s) = stack.pop() {
            if store.is_goal(s) {
                continue;
            }
            let k = c.policy.get(&s).copied();
            order.push(s);
            act.push(k);
            if let Some(k) = k {
                for t in store.transitions(&store.actions(s).at(k)) {
                    if seen.insert(t.next) {
                        stack.push(t.next);
                    }
                }
            }
        }
        c.evaluated = true;
        c.closed_states = order.len();
        c.seconds = store.clock().elapsed();
        self.evaluate_chain(store, &order, &act)?;
        Ok(true)
    }

    /// The action entry of least Q_U at expanded state `s` where it is finite (and, in the penalty
    /// model, below D).
    fn upper_greedy(&self, store: &StateStore, s: StateId) -> Option<usize> {
        let mut best = f64::INFINITY;
        let mut arg = None;
        for k in 0..store.actions(s).len() {
            let (_, qu) = self.q(store, s, k);
            if qu < best {
                best = qu;
                arg = Some(k);
            }
        }
        match self.obj.penalty() {
            Some(d) if best >= d => None,
            _ => arg,
        }
    }
}

/// Bounded RTDP (McMahan, Likhachev & Gordon, ICML 2005) from `from` for `obj` on `task`,
/// within the limits of `store` and `cfg.max_trials` (see the module doc). A limit ends the solve
/// with the bounds reached ([`BoundedSolution::stopped_by`]); errors are kept for tasks the method
/// refuses (zero or negative costs; in the lexicographic model, a start from which no policy
/// reaches the goal surely, where the sure-goal search has no finite value to bound).
pub fn solve_bounded(
    task: &Task,
    store: &mut StateStore,
    from: StateId,
    obj: &Objective,
    cfg: BrtdpConfig,
) -> Result<BoundedSolution, MdpError> {
    crate::objective::require_nonnegative_costs(task, obj, "Bounded RTDP (admissible bound)")?;
    if obj.has_zero_cost {
        return Err(MdpError::Invalid(
            "Bounded RTDP needs positive action costs (its policy guarantee does not hold with \
             zero-cost transitions): use --solver vi or lrtdp"
                .to_string(),
        ));
    }
    if !(cfg.epsilon.is_finite() && cfg.epsilon >= 0.0) {
        return Err(MdpError::Invalid(format!(
            "Bounded RTDP tolerance must be finite and non-negative, got {}",
            cfg.epsilon
        )));
    }
    if !(cfg.tau.is_finite() && cfg.tau > 1.0) {
        return Err(MdpError::Invalid(format!(
            "Bounded RTDP's tau must be finite and above 1, got {}",
            cfg.tau
        )));
    }
    let mut b = Bounds::new(task, obj, cfg);
    b.init(store, from);
    let mut trials = 0;
    let mut trap_checked = false;
    let mut closure: Option<Closure> = None;
    let mut stopped_by = None;
    let mut stop_message = None;
    let i0 = from as usize;
    let converged = loop {
        let (l, u) = (b.lo[i0], b.up[i0]);
        if obj.penalty().is_none() && l.is_infinite() {
            return Err(MdpError::Invalid(
                "Bounded RTDP (lexicographic dead ends): no policy reaches the goal with \
                 certainty from the start (P* < 1), so the sure-goal value it bounds is infinite; \
                 use --solver vi, or --dead-end-penalty"
                    .to_string(),
            ));
        }
        if u - l <= cfg.epsilon * (1.0 + l.abs()) || l == u {
            break true;
        }
        if obj.penalty().is_none() && !trap_checked && l - obj.goal_value > TRAP_THRESHOLD {
            // As LRTDP's trap test: a lower bound this high hints at a trap.
            trap_checked = true;
            match b.mark_unsure(task, store, from) {
                Ok(_) => continue,
                Err(e @ MdpError::Limit { limit, .. }) => {
                    stopped_by = Some(limit);
                    stop_message = Some(e.to_string());
                    break false;
                }
                Err(e) => return Err(e),
            }
        }
        if trials >= cfg.max_trials {
            stopped_by = Some(Limit::Trials);
            stop_message = Some(format!(
                "Bounded RTDP: trial limit reached ({} trials); raise it with --max-trials",
                cfg.max_trials
            ));
            break false;
        }
        let step = match store.clock().check("Bounded RTDP", None) {
            Ok(()) => b.trial(task, store, from).and_then(|()| {
                // Lexicographic: after trials 1, 2, 4, 8, ..., close and evaluate the policy
                // greedy on L (at most as many new expansions as the trials made so far).
                let late = b.rff_due(store, from);
                if obj.penalty().is_none() && ((trials + 1).is_power_of_two() || late) {
                    let budget = store.expanded_count().max(1024);
                    if !late {
                        b.close(task, store, from, budget)?;
                    }
                    if b.up[i0].is_finite() {
                        if b.rff_tried {
                            // After the closure (whose policy is not greedy): a policy-iteration
                            // step on the policy greedy on U.
                            b.close_upper(store, from)?;
                        }
                    } else if b.lo[i0].is_finite() && (late || b.rff_tried) {
                        // Still no upper bound, after a share of the time: the RFF closure (or
                        // its resumption), with half the time left (see `Bounds::rff_close`).
                        let now = store.clock().elapsed();
                        let left = (store.limits().max_seconds - now).max(0.0);
                        let c = closure.get_or_insert_with(|| Closure::new(task, obj));
                        b.rff_tried = true;
                        b.rff_close(task, store, from, c, now + left / 2.0)?;
                    }
                    Ok(())
                } else {
                    Ok(())
                }
            }),
            Err(e) => Err(e),
        };
        match step {
            Ok(()) => trials += 1,
            Err(e @ MdpError::Limit { limit, .. }) => {
                stopped_by = Some(limit);
                stop_message = Some(e.to_string());
                trials += 1;
                break false;
            }
            Err(e) => return Err(e),
        }
    };
    // Stopped with a certified policy: one last evaluation of the policy greedy on U (its own
    // time budget: the store's clock is restarted, as for the caller's evaluation of the policy).
    if !converged && obj.penalty().is_none() && b.up[i0].is_finite() {
        store.restart_clock();
        match b.close_upper(store, from) {
            Ok(_) | Err(MdpError::Limit { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    // The policy greedy on U, over the expanded states.
    let n = store.len();
    b.grow(n);
    let mut policy = vec![NO_ACTION; n];
    for (s, p) in policy.iter_mut().enumerate() {
        let s = s as StateId;
        if store.is_goal(s) || !store.is_expanded(s) || !b.known[s as usize] {
            continue;
        }
        if obj.penalty().is_none() && b.up[s as usize].is_infinite() {
            continue;
        }
        if let Some(k) = b.upper_greedy(store, s) {
            *p = store.actions(s).at(k).action;
        }
    }
    let certified = b.up[i0].is_finite();
    let first_action = if store.is_goal(from) {
        None
    } else if certified {
        (policy[i0] != NO_ACTION).then_some(policy[i0] as usize)
    } else if store.is_expanded(from) {
        let mut best = f64::INFINITY;
        let mut arg = None;
        for k in 0..store.actions(from).len() {
            let (ql, _) = b.q(store, from, k);
            if ql < best {
                best = ql;
                arg = Some(store.actions(from).at(k).action as usize);
            }
        }
        arg
    } else {
        None
    };
    // Lexicographic model: until a policy is certified, P* = 1 is not known, and L bounds only the
    // value over the policies that reach the goal surely; the criterion's value (conditioned on
    // reaching the goal, what value iteration reports) is bounded by the heuristic's path-cost
    // bound instead (h_max, which also bounds conditioned costs).
    let lower = if obj.penalty().is_none() && !certified && !store.is_goal(from) {
        let hc = b.h.eval_conditioned(&store.state(from));
        b.lo[i0].min(obj.goal_value + hc)
    } else {
        b.lo[i0]
    };
    Ok(BoundedSolution {
        lower,
        upper: b.up[i0],
        converged,
        stopped_by,
        stop_message,
        trials,
        states_expanded: store.expanded_count(),
        policy,
        first_action,
        certified,
        start: from,
        closure: closure.map(|c| ClosureReport {
            plans: c.plans,
            searches: c.planner.searches,
            search_nodes: c.planner.expanded,
            unsure: c.marked,
            covered: c.policy.len(),
            completed: c.evaluated,
            closed_states: c.closed_states,
            seconds: c.seconds,
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::{Criterion, DeadEnds};
    use crate::solver::Solver;
    use crate::testutil::{chain, gamble, unsure_costly};
    use crate::vi::ValueIteration;

    /// V* at the start by value iteration (internal form).
    fn exact(task: &Task, c: Criterion, d: DeadEnds) -> f64 {
        let mut vi = ValueIteration::new(task, c, d).unwrap();
        let mut st = StateStore::new(task, 1000);
        let s0 = st.intern(task, &task.init).unwrap();
        vi.solve(task, &mut st, s0).unwrap();
        vi.values().v[s0 as usize]
    }

    fn run(task: &Task, c: Criterion, d: DeadEnds, trials: usize) -> BoundedSolution {
        let obj = Objective::new(task, c, d).unwrap();
        let mut st = StateStore::new(task, 1000);
        let s0 = st.intern(task, &task.init).unwrap();
        let cfg = BrtdpConfig {
            max_trials: trials,
            heuristic: HeuristicKind::Zero,
            ..BrtdpConfig::default()
        };
        solve_bounded(task, &mut st, s0, &obj, cfg).unwrap()
    }

    #[test]
    fn bounds_bracket_the_optimum_and_close_on_it() {
        for (task, c, d) in [
            (chain(), Criterion::Cost, DeadEnds::Lexicographic),
            (chain(), Criterion::Cost, DeadEnds::Penalty(3.0)),
            (gamble(), Criterion::Cost, DeadEnds::Penalty(5.0)),
            (gamble(), Criterion::Cost, DeadEnds::Penalty(30.0)),
            (gamble(), Criterion::Reward, DeadEnds::Lexicographic),
        ] {
            let v = exact(&task, c, d);
            assert!(v.is_finite());
            let mut last_gap = f64::INFINITY;
            for k in [1, 2, 3, 5, 10, 100_000] {
                let b = run(&task, c, d, k);
                assert!(
                    b.lower <= v + 1e-12 && v <= b.upper + 1e-12,
                    "{c:?} {d:?} after {k} trials: {} <= {v} <= {}",
                    b.lower,
                    b.upper
                );
                let gap = b.upper - b.lower;
                assert!(gap <= last_gap || gap.is_nan(), "{gap} > {last_gap}");
                last_gap = gap;
                if !b.converged {
                    assert_eq!(b.stopped_by, Some(Limit::Trials));
                }
            }
            let b = run(&task, c, d, 100_000);
            assert!(b.converged && b.stopped_by.is_none(), "{c:?} {d:?}: {b:?}");
            assert!(
                (b.upper - v).abs() <= 1e-6 * (1.0 + v.abs()),
                "{b:?} vs {v}"
            );
        }
    }

    /// A proper policy through a two-state cycle (s0 -a-> goal or t, t -b-> s0): backups from
    /// U = +inf never make U finite there; the closure and evaluation of the policy do.
    #[test]
    fn a_cyclic_policy_gets_a_finite_upper_bound() {
        use crate::testutil::B;
        let task = B::new(&["s0", "t", "goal"])
            .act(
                "a",
                &["s0"],
                &[
                    (0.5, &["goal"], &["s0"], -1.0),
                    (0.5, &["t"], &["s0"], -1.0),
                ],
            )
            .act("b", &["t"], &[(1.0, &["s0"], &["t"], -1.0)])
            .task(&["s0"], &["goal"], 0.0);
        assert!((exact(&task, Criterion::Cost, DeadEnds::Lexicographic) - 3.0).abs() < 1e-9);
        let b = run(&task, Criterion::Cost, DeadEnds::Lexicographic, 100_000);
        assert!(b.converged && b.certified, "{b:?}");
        assert!(
            (b.lower - 3.0).abs() < 1e-9 && (b.upper - 3.0).abs() < 1e-9,
            "{b:?}"
        );
    }

    #[test]
    fn the_certified_policy_costs_at_most_the_upper_bound() {
        let task = gamble();
        for d in [DeadEnds::Penalty(5.0), DeadEnds::Penalty(2.0)] {
            let obj = Objective::new(&task, Criterion::Cost, d).unwrap();
            let mut st = StateStore::new(&task, 1000);
            let s0 = st.intern(&task, &task.init).unwrap();
            let b = solve_bounded(&task, &mut st, s0, &obj, BrtdpConfig::default()).unwrap();
            assert!(b.certified && b.converged);
            let e = b.evaluate_policy(&task, &mut st, &obj).unwrap().unwrap();
            let v = e.value.unwrap();
            assert!(v <= b.upper + 1e-9 && v >= b.lower - 1e-9, "{e:?} {b:?}");
        }
        // Penalty 5: the risky step (1 + 0.1 * 5 = 1.5) beats the sure way (3 steps).
        let b = run(&task, Criterion::Cost, DeadEnds::Penalty(5.0), 100_000);
        assert!((b.upper - 1.5).abs() < 1e-9, "{b:?}");
        assert_eq!(task.actions[b.first_action.unwrap()].name, "risky");
        // Lexicographic: only the sure way counts (3 steps), P* = 1 certified.
        let b = run(&task, Criterion::Cost, DeadEnds::Lexicographic, 100_000);
        assert!(b.certified && (b.upper - 3.0).abs() < 1e-9, "{b:?}");
        assert_eq!(task.actions[b.first_action.unwrap()].name, "safe0");
    }

    /// s0: `risky` reaches the goal in one step with 0.5, else the trap t, whose only action takes
    /// the key k but deletes t, which the goal action `go` (t and k) needs: t is a dead end the
    /// delete relaxation does not see (h_max finite), only the determinised search proves it. The
    /// sure way is `safe0`, `safe1` (2 steps, 1 each), `slow` a sure detour of 3.
    fn trap() -> Task {
        use crate::testutil::B;
        B::new(&["s0", "a", "b", "t", "k", "goal"])
            .act(
                "risky",
                &["s0"],
                &[
                    (0.5, &["goal"], &["s0"], -1.0),
                    (0.5, &["t"], &["s0"], -1.0),
                ],
            )
            .act("get", &["t"], &[(1.0, &["k"], &["t"], -1.0)])
            .act("go", &["t", "k"], &[(1.0, &["goal"], &[], -1.0)])
            .act("slow", &["s0"], &[(1.0, &["b"], &["s0"], -1.0)])
            .act("slow1", &["b"], &[(1.0, &["a"], &["b"], -1.0)])
            .act(
                "safe0",
                &["s0"],
                &[(0.5, &["a"], &["s0"], -1.0), (0.5, &[], &[], -1.0)],
            )
            .act("safe1", &["a"], &[(1.0, &["goal"], &["a"], -1.0)])
            .task(&["s0"], &["goal"], 0.0)
    }

    /// Runs the RFF closure alone (no trials) from the start of `task`.
    fn closure_of(task: &Task, deadline: f64) -> (Bounds, Closure, StateStore, StateId, Objective) {
        let obj = Objective::new(task, Criterion::Cost, DeadEnds::Lexicographic).unwrap();
        let mut st = StateStore::new(task, 1000);
        let s0 = st.intern(task, &task.init).unwrap();
        let cfg = BrtdpConfig {
            heuristic: HeuristicKind::Zero,
            ..BrtdpConfig::default()
        };
        let mut b = Bounds::new(task, &obj, cfg);
        b.init(&st, s0);
        let mut c = Closure::new(task, &obj);
        b.rff_close(task, &mut st, s0, &mut c, deadline).unwrap();
        (b, c, st, s0, obj)
    }

    #[test]
    fn the_rff_closure_bounds_by_the_exact_value_of_a_sure_policy() {
        for task in [
            trap(),
            crate::testutil::B::new(&["s0", "goal"])
                .act(
                    "g",
                    &["s0"],
                    &[(0.5, &["goal"], &["s0"], -1.0), (0.5, &[], &[], -1.0)],
                )
                .task(&["s0"], &["goal"], 0.0),
        ] {
            let (b, c, mut st, s0, obj) = closure_of(&task, f64::INFINITY);
            assert!(
                c.evaluated && c.closed_states > 0,
                "{}",
                task.actions[0].name
            );
            let u = b.up[s0 as usize];
            assert!(u.is_finite());
            // U(s0) is the exact value of the closed policy (within the δ of the verification).
            let mut table = vec![NO_ACTION; st.len()];
            for (&s, &k) in &c.policy {
                table[s as usize] = st.actions(s).at(k).action;
            }
            let e = evaluate(&task, &mut st, &mut FixedPolicy(&table), &obj, s0).unwrap();
            assert!((e.goal_probability - 1.0).abs() < 1e-12, "{e:?}");
            let j = e.value.unwrap();
            assert!(j <= u && u - j <= 1e-9 * (1.0 + j), "{j} vs U = {u}");
            // And above the optimum of value iteration.
            let v = exact(&task, Criterion::Cost, DeadEnds::Lexicographic);
            assert!(u >= v - 1e-12, "U = {u} < V* = {v}");
        }
        // The trap: risky's plan is tried first (the goal in one step), its other outcome t is
        // proved a dead end by the search (h_max does not see it), and the policy avoids it.
        let task = trap();
        let (b, c, st, s0, _) = closure_of(&task, f64::INFINITY);
        assert_eq!(c.marked, 1, "t is proved unsure by the search");
        let mut t = task.init.clone();
        t.set(task.fact_index("(s0)").unwrap(), false);
        t.set(task.fact_index("(t)").unwrap(), true);
        let tid = st.lookup(&t).expect("t interned");
        assert!(b.lo[tid as usize].is_infinite() && b.up[tid as usize].is_infinite());
        let first = st.actions(s0).at(c.policy[&s0]).action;
        assert_ne!(task.actions[first as usize].name, "risky");
        assert!(c.plans >= 2, "{}", c.plans);
        // The optimum is safe0 then safe1: 2 + 1 = 3 expected steps; the greedy search may take
        // slow (3 sure steps); either way U is that policy's exact cost.
        let u = b.up[s0 as usize];
        assert!((u - 3.0).abs() < 1e-9, "{u}");
    }

    #[test]
    fn the_rff_closure_proves_an_unsure_start_and_stops_at_its_deadline() {
        // No sure way: both actions can fall in the dead end; the start is proved unsure.
        let (b, c, ..) = closure_of(&unsure_costly(), f64::INFINITY);
        assert!(!c.evaluated);
        assert!(b.lo[0].is_infinite() && b.up[0].is_infinite());
        // A deadline already passed: nothing is planned, U stays +inf, and the closure resumes.
        let task = trap();
        let (mut b, mut c, mut st, s0, _) = closure_of(&task, -1.0);
        assert!(!c.evaluated && c.plans == 0 && b.up[s0 as usize].is_infinite());
        assert!(
            b.rff_close(&task, &mut st, s0, &mut c, f64::INFINITY)
                .unwrap()
        );
        assert!(b.up[s0 as usize].is_finite());
    }

    #[test]
    fn limits_stop_with_sound_bounds_and_bad_tasks_are_refused() {
        // The state limit: the store cannot grow, the bounds reached so far are returned.
        let task = chain();
        let obj = Objective::new(&task, Criterion::Cost, DeadEnds::Lexicographic).unwrap();
        let mut st = StateStore::new(&task, 2);
        let s0 = st.intern(&task, &task.init).unwrap();
        let b = solve_bounded(&task, &mut st, s0, &obj, BrtdpConfig::default()).unwrap();
        assert_eq!(b.stopped_by, Some(Limit::States), "{b:?}");
        assert!(!b.converged && b.lower <= 4.0 && b.upper >= 4.0);
        assert!(b.stop_message.unwrap().contains("--max-states"));
        // P* < 1 under the lexicographic model: refused with a clear message.
        let t = unsure_costly();
        let obj = Objective::new(&t, Criterion::Cost, DeadEnds::Lexicographic).unwrap();
        let mut st = StateStore::new(&t, 100);
        let s0 = st.intern(&t, &t.init).unwrap();
        let e = solve_bounded(&t, &mut st, s0, &obj, BrtdpConfig::default()).unwrap_err();
        assert!(e.to_string().contains("P* < 1"), "{e}");
        // A bad tolerance.
        let cfg = BrtdpConfig {
            epsilon: f64::NAN,
            ..BrtdpConfig::default()
        };
        assert!(solve_bounded(&t, &mut st, s0, &obj, cfg).is_err());
    }
}
