//! Heuristic search for the lexicographic criterion (MaxProb, then the cost conditioned on
//! reaching the goal) when the goal cannot be reached with certainty: what LRTDP runs when its
//! sure-goal search finds V(start) = +inf (issue 14, part 4).
//!
//! The search is LAO* (Hansen & Zilberstein, "LAO*: a heuristic search algorithm that finds
//! solutions with loops", AIJ 2001) on the lexicographic value, with the admissible bounds of FRET
//! (Kolobov, Mausam, Weld & Geffner, ICAPS 2011) and FRET-π (Steinmetz, Hoffmann & Buffet,
//! ICAPS 2016) at the frontier, and the envelope solved exactly each time:
//!
//! 1. The envelope E: the unsolved non-goal states reachable from the start through expanded,
//!    unsolved states. Its frontier F: the unexpanded states it reaches. A frontier state with
//!    h = +inf (LRTDP's admissible heuristic; of the pattern-database heuristic, only its h_max
//!    part: `Heuristic::eval_conditioned`) is a dead end (P* = 0, exact, solved). Any other frontier state t is given the optimistic terminal values P̂(t) = 1 (an
//!    upper bound on P*(t)) and Ĉ(t) = goal value + h(t) (a lower bound on the cost of every path
//!    from t to the goal, hence on the conditioned cost; costs are positive here).
//! 2. The MDP M_E (E, with F terminal at those values) is solved exactly by the SCC-wise
//!    lexicographic value iteration of [`crate::vi`] (`solve_region`: almost-sure analysis, MaxProb
//!    as least fixed point from below, so traps - end components that never reach the goal - get
//!    exactly their probability, as FRET's trap elimination would; then the conditioned cost and
//!    the proper-policy extraction).
//! 3. If the extracted policy π_E reaches a frontier state from the start, every such state is
//!    expanded (its h_max-dead-end successors recognised), with a few levels of look-ahead along
//!    locally best actions below it, and the search goes back to 1. Otherwise the search ends:
//!    the states π_E reaches from the start are solved, the rest of E is left unsolved with the
//!    estimates it had before the search.
//!
//! E only grows, and only the states of E that can reach a newly added state can change value
//! (with a consistent heuristic, only those whose current policy reaches one: `ancestors`): each
//! solve is restricted to those (the others are boundary with their last values), and the
//! conditioned-cost iteration starts from the last values (`vi::solve_region`, warm).
//!
//! **Why the result is exact.** P*_E ≥ P* everywhere (a run of any policy either reaches the goal
//! inside E or stops at a frontier state t, where it could continue with at most P*(t) ≤ P̂(t)).
//! When π_E never reaches F from a state s, it is a real policy with goal probability
//! P_E(s) ≥ P*(s): so P*(s) = P_E(s), and π_E attains it. For the cost, write W = P · C
//! (the expected cost accumulated on the runs that reach the goal). Any policy σ attaining P*(s)
//! really, cut at F, attains P_E(s) in M_E, which forces P̂(t) = P_σ(t) on the frontier states it
//! reaches; there the terminal W of M_E, P̂(t) Ĉ(t), is at most the real W_σ(t) = P_σ(t) C_σ(t).
//! So W_E(s) ≤ W_σ(s), i.e. the conditioned cost of π_E (its real one, as it never reaches F) is at
//! most that of σ: π_E is lexicographically optimal at s. Both values are those the exact value
//! iteration over the whole reachable space gives (to its tolerances), from a fraction of it.
//!
//! Not used (LRTDP falls back to [`crate::vi::ValueIteration`] over the reachable states) with
//! zero-cost transitions, where h_max gives no cost bound worth the name and the conditioned cost
//! needs the iteration from above; nor under the dead-end penalty, where LRTDP itself applies.

use tandem_ppddl::Task;

use super::Lrtdp;
use crate::error::MdpError;
use crate::solver::Solver;
use crate::store::{StateId, StateStore};
use crate::values::NO_ACTION;

/// Levels of look-ahead expansion below each frontier state the policy reaches (`expand_ahead`).
const LOOKAHEAD: usize = 4;

/// The envelope E of one search, kept across its iterations.
#[derive(Default)]
struct Envelope {
    /// Per store state: whether it is in E.
    in_e: Vec<bool>,
    /// E in the order its states joined (breadth first from the start).
    list: Vec<StateId>,
    /// Per store state: the states of E it is a successor of.
    preds: Vec<Vec<StateId>>,
    /// Per state of E (same order as `list`): its value before the search.
    prior: Vec<f64>,
    /// Per store state: whether it is solved in the current iteration (see `ancestors`).
    todo: Vec<bool>,
}

impl Envelope {
    fn grow(&mut self, n: usize) {
        if self.in_e.len() < n {
            self.in_e.resize(n, false);
            self.todo.resize(n, false);
            self.preds.resize_with(n, Vec::new);
        }
    }

    #[inline]
    fn contains(&self, s: StateId) -> bool {
        self.in_e.get(s as usize).copied().unwrap_or(false)
    }
}

impl Lrtdp {
    /// The search of the module doc from `from` (unsolved, lexicographic model, positive costs);
    /// returns the number of LAO* iterations (envelope solves).
    pub(super) fn envelope_search(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        from: StateId,
    ) -> Result<usize, MdpError> {
        let mut env = Envelope::default();
        let mut iterations = 0;
        // No pattern database is built during the search (its values do not bound the
        // conditioned cost); one built before is read through `frontier_init`.
        let pdb_after = std::mem::replace(&mut self.pdb_after, usize::MAX);
        self.ensure(task, store, from)?;
        let mut changed = self.join(store, &mut env, &[from]);
        let r = loop {
            iterations += 1;
            if let Err(e) = store.clock().check("lexicographic envelope search", None) {
                break Err(e);
            }
            let open = match self.envelope_step(store, &mut env, from, &changed) {
                Ok(Some(open)) => open,
                Ok(None) => break Ok(iterations),
                Err(e) => break Err(e),
            };
            match self.expand_ahead(task, store, open, &env) {
                Ok(expanded) => changed = self.join(store, &mut env, &expanded),
                Err(e) => break Err(e),
            }
        };
        // Done (or failed): the states of E left unsolved get their prior estimates back.
        let vals = self.vi.values_mut();
        for (&s, &v) in env.list.iter().zip(&env.prior) {
            let i = s as usize;
            if !vals.solved[i] {
                vals.v[i] = v;
                vals.p[i] = 0.0;
                vals.act[i] = NO_ACTION;
            }
        }
        self.pdb_after = pdb_after;
        r
    }

    /// Initialises successor `t` of a state of E: [`Lrtdp::init_value`], then, when a pattern
    /// database is in use, the bound of an unexpanded state from the heuristic's h_max part
    /// ([`crate::heuristic::Heuristic::eval_conditioned`]): +inf there is a dead end, otherwise the
    /// state is an unsolved frontier state at goal value + h_max.
    fn frontier_init(&mut self, store: &StateStore, t: StateId) {
        self.init_value(store, t);
        if self.h.pdb().is_none() || store.is_goal(t) || store.is_expanded(t) {
            return;
        }
        self.scratch.copy_from_words(store.words(t));
        let hc = self.h.eval_conditioned(&self.scratch);
        let goal_value = self.obj.goal_value;
        let vals = self.vi.values_mut();
        let i = t as usize;
        if hc.is_infinite() {
            vals.solved[i] = true;
            vals.v[i] = f64::INFINITY;
            vals.act[i] = NO_ACTION;
        } else {
            vals.solved[i] = false;
            vals.v[i] = goal_value + hc;
        }
        vals.p[i] = 0.0;
    }

    /// Adds to E the expanded, unsolved non-goal states among `states` and every such state they
    /// reach through such states; returns the states added.
    fn join(&mut self, store: &StateStore, env: &mut Envelope, states: &[StateId]) -> Vec<StateId> {
        env.grow(store.len());
        self.vi.values_mut().grow(store.len());
        let first = env.list.len();
        let mut queue: std::collections::VecDeque<StateId> = states.iter().copied().collect();
        while let Some(x) = queue.pop_front() {
            let vals = self.vi.values();
            if env.contains(x) || store.is_goal(x) || vals.is_solved(x) || !store.is_expanded(x) {
                continue;
            }
            env.in_e[x as usize] = true;
            env.list.push(x);
            env.prior.push(vals.v[x as usize]);
            for &t in store.successor_slice(x) {
                let preds = &mut env.preds[t as usize];
                if preds.last() != Some(&x) {
                    preds.push(x);
                }
                // Goals and dead ends (h_max = +inf) are solved by `frontier_init`.
                self.frontier_init(store, t);
                if store.is_expanded(t) && !env.contains(t) {
                    queue.push_back(t);
                }
            }
        }
        env.list[first..].to_vec()
    }

    /// One iteration (steps 1-3 of the module doc) after `changed` joined E: solves the states of
    /// E that reach one of them; returns the frontier states the extracted policy reaches from
    /// `from`, or `None` when there are none (the states it reaches are then left solved).
    fn envelope_step(
        &mut self,
        store: &StateStore,
        env: &mut Envelope,
        from: StateId,
        changed: &[StateId],
    ) -> Result<Option<Vec<StateId>>, MdpError> {
        let (obj, epsilon, max_sweeps) = (self.obj, self.vi.epsilon, self.vi.max_sweeps);
        let consistent = self.h.kind() != crate::heuristic::HeuristicKind::LmCut;
        let todo = ancestors(env, store, self.vi.values(), changed, consistent);
        let vals = self.vi.values_mut();
        // Boundary for this solve: the frontier (P̂ = 1, Ĉ = goal value + h) and the states of
        // E that keep their values, marked solved meanwhile.
        let mut marked = Vec::new();
        for &s in &todo {
            vals.solved[s as usize] = false;
        }
        for &s in &todo {
            for &t in store.successor_slice(s) {
                let i = t as usize;
                if vals.solved[i] || store.is_goal(t) {
                    continue;
                }
                if env.todo[i] {
                    continue;
                }
                if !env.contains(t) {
                    vals.p[i] = 1.0;
                    vals.act[i] = NO_ACTION;
                }
                vals.solved[i] = true;
                marked.push(t);
            }
        }
        let solved = crate::vi::solve_region(&obj, epsilon, max_sweeps, store, vals, &todo, true);
        for &t in &marked {
            let i = t as usize;
            vals.solved[i] = false;
            if !env.contains(t) {
                vals.p[i] = 0.0;
            }
        }
        for &s in &todo {
            vals.solved[s as usize] = false;
            env.todo[s as usize] = false;
        }
        solved?;
        // The states the extracted policy reaches from the start (breadth first), and the
        // frontier states among them.
        let mut seen = vec![false; store.len()];
        seen[from as usize] = true;
        let mut reached = vec![from];
        let mut open = Vec::new();
        let mut k = 0;
        while k < reached.len() {
            let s = reached[k];
            k += 1;
            if !env.contains(s) {
                if !store.is_goal(s) && !vals.is_solved(s) {
                    open.push(s);
                }
                continue;
            }
            let a = vals.act[s as usize];
            if a == NO_ACTION {
                continue;
            }
            for t in store.transitions_of(s, a as usize).unwrap_or_default() {
                if !seen[t.next as usize] {
                    seen[t.next as usize] = true;
                    reached.push(t.next);
                }
            }
        }
        if !open.is_empty() {
            return Ok(Some(open));
        }
        for &s in &reached {
            if env.contains(s) {
                vals.solved[s as usize] = true;
                vals.known[s as usize] = true;
            }
        }
        Ok(None)
    }

    /// Expands the frontier states `open` and, below each, the frontier states that its locally
    /// best action reaches, down to [`LOOKAHEAD`] levels (fewer envelope solves for a few more
    /// expansions; which states are expanded does not change the result, only the work).
    fn expand_ahead(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        open: Vec<StateId>,
        env: &Envelope,
    ) -> Result<Vec<StateId>, MdpError> {
        let mut expanded = Vec::new();
        let mut layer = open;
        for depth in 0..=LOOKAHEAD {
            let mut next = Vec::new();
            for s in layer {
                if store.is_expanded(s) || self.vi.values().is_solved(s) {
                    continue;
                }
                self.ensure(task, store, s)?;
                expanded.push(s);
                if depth == LOOKAHEAD {
                    continue;
                }
                if let Some(k) = self.local_best(store, s, env) {
                    for t in store.transitions(&store.actions(s).at(k)) {
                        if !store.is_expanded(t.next) && !self.vi.values().is_solved(t.next) {
                            next.push(t.next);
                        }
                    }
                }
            }
            layer = next;
        }
        Ok(expanded)
    }

    /// The locally best action entry at expanded state `s` for the lexicographic criterion, on the
    /// current estimates (solved states: their values; states of the last envelope: their values
    /// there; others: goal probability 1 and their cost estimate): the highest goal probability,
    /// then the lowest conditioned cost.
    fn local_best(&self, store: &StateStore, s: StateId, env: &Envelope) -> Option<usize> {
        let vals = self.vi.values();
        let mut best: Option<(usize, f64, f64)> = None;
        for (k, a) in store.actions(s).iter().enumerate() {
            let (mut qp, mut w) = (0.0, 0.0);
            for t in store.transitions(&a) {
                let n = t.next as usize;
                let p = if vals.solved[n] || env.contains(t.next) {
                    vals.p[n]
                } else {
                    1.0
                };
                if p > 0.0 {
                    qp += t.prob * p;
                    w += t.prob * p * (self.obj.cost(&t) + vals.v[n]);
                }
            }
            if qp <= 0.0 {
                continue;
            }
            let qc = w / qp;
            let better = match best {
                None => true,
                Some((_, bp, bc)) => qp > bp + 1e-9 || (qp >= bp - 1e-9 && qc < bc),
            };
            if better {
                best = Some((k, qp, qc));
            }
        }
        best.map(|b| b.0)
    }
}

/// The states of E whose value can have changed since `changed` joined E, in the reverse of E's
/// order (the order value iteration sweeps in); marks them in `env.todo`.
///
/// With `policy_only` (a consistent heuristic: h_max, zero), these are `changed` and the states
/// whose current policy reaches one of them (search on the `preds` edges that the predecessor's
/// decided action takes). The others keep their values exactly: expanding a frontier state can
/// only make values worse in the lexicographic order (P_E does not grow, and where it stays, C_E
/// does not fall: every path from the expanded state t to a frontier state t' costs at least
/// h(t) - h(t')), so an action that was not optimal stays so, and a state whose policy avoids
/// `changed` keeps its policy and value. Without (LM-cut, which need not be consistent), every
/// state of E that can reach `changed` at all.
fn ancestors(
    env: &mut Envelope,
    store: &StateStore,
    vals: &crate::values::Values,
    changed: &[StateId],
    policy_only: bool,
) -> Vec<StateId> {
    let mut stack: Vec<StateId> = Vec::new();
    for &s in changed {
        if env.contains(s) && !env.todo[s as usize] {
            env.todo[s as usize] = true;
            stack.push(s);
        }
    }
    while let Some(x) = stack.pop() {
        for &p in &env.preds[x as usize] {
            if env.todo[p as usize] {
                continue;
            }
            let a = vals.act[p as usize];
            let via_policy = !policy_only
                || a != NO_ACTION
                    && store
                        .transitions_of(p, a as usize)
                        .is_some_and(|ts| ts.iter().any(|t| t.next == x));
            if via_policy {
                env.todo[p as usize] = true;
                stack.push(p);
            }
        }
    }
    env.list
        .iter()
        .rev()
        .copied()
        .filter(|&s| env.todo[s as usize])
        .collect()
}
