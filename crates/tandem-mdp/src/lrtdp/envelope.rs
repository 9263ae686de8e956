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
//!    h_max = +inf is a dead end (P* = 0, exact, solved). Any other frontier state t is given the
//!    optimistic terminal values P̂(t) = 1 (an upper bound on P*(t)) and Ĉ(t) = goal value +
//!    h_max(t) (a lower bound on the cost of every path from t to the goal, hence on the
//!    conditioned cost; costs are positive here).
//! 2. The MDP M_E (E, with F terminal at those values) is solved exactly by the SCC-wise
//!    lexicographic value iteration of [`crate::vi`] (`solve_region`: almost-sure analysis, MaxProb
//!    as least fixed point from below, so traps - end components that never reach the goal - get
//!    exactly their probability, as FRET's trap elimination would; then the conditioned cost and
//!    the proper-policy extraction).
//! 3. If the extracted policy π_E reaches a frontier state from the start, every such state is
//!    expanded (its h_max-dead-end successors recognised) and the search goes back to 1. Otherwise
//!    the search ends: the states π_E reaches from the start are solved, the rest of E is left
//!    unsolved with the estimates it had before the search.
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

/// Per-store-state role during one iteration.
const NONE: u8 = 0;
const IN_E: u8 = 1;
const FRONTIER: u8 = 2;

/// Levels of look-ahead expansion below each frontier state the policy reaches (`expand_ahead`).
const LOOKAHEAD: usize = 4;

impl Lrtdp {
    /// The search of the module doc from `from` (unsolved, lexicographic model, positive costs);
    /// returns the number of LAO* iterations (envelope solves).
    pub(super) fn envelope_search(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        from: StateId,
    ) -> Result<usize, MdpError> {
        // Estimates of the states in E before the search (restored where the search leaves them
        // unsolved, so that later LRTDP trials read admissible values for their own model).
        let mut prior: Vec<(StateId, f64)> = Vec::new();
        let mut role: Vec<u8> = Vec::new();
        let mut iterations = 0;
        // The states expanded since the last envelope solve (None: solve all of E).
        let mut changed: Option<Vec<StateId>> = None;
        self.ensure(task, store, from)?;
        loop {
            iterations += 1;
            store.clock().check("lexicographic envelope search", None)?;
            let tt = std::time::Instant::now();
            let (region, frontier) = self.envelope(store, from, &mut role, &mut prior);
            let t_env = tt.elapsed();
            let (obj, epsilon, max_sweeps) = (self.obj, self.vi.epsilon, self.vi.max_sweeps);
            // Only the states of E that reach a newly expanded one can change value: the others
            // keep their last solution and are boundary (solved) for this solve.
            let todo = match &changed {
                None => region.clone(),
                Some(c) => ancestors(store, &region, &role, c),
            };
            let t_anc = tt.elapsed();
            let vals = self.vi.values_mut();
            for &t in &frontier {
                let i = t as usize;
                vals.solved[i] = true;
                vals.p[i] = 1.0;
                vals.act[i] = NO_ACTION;
            }
            if todo.len() < region.len() {
                for &s in &region {
                    vals.solved[s as usize] = true;
                }
            }
            for &s in &todo {
                vals.solved[s as usize] = false;
            }
            let region_all = region;
            let region = todo;
            let t0 = std::time::Instant::now();
            let solved =
                crate::vi::solve_region_from(&obj, epsilon, max_sweeps, store, vals, &region, true);
            if std::env::var_os("FRET_DEBUG2").is_some() { eprintln!("it {iterations} region {}/{} frontier {} sweeps {:?} {:?}", region.len(), region_all.len(), frontier.len(), solved.as_ref().ok(), t0.elapsed()); }
            // The frontier reached by the extracted policy from the start, and the states it
            // reaches before (breadth first).
            let mut reached = Vec::new();
            let mut open = Vec::new();
            if solved.is_ok() {
                let mut seen = std::collections::HashSet::new();
                seen.insert(from);
                reached.push(from);
                let mut k = 0;
                while k < reached.len() {
                    let s = reached[k];
                    k += 1;
                    let a = vals.act[s as usize];
                    if role[s as usize] != IN_E || a == NO_ACTION {
                        continue;
                    }
                    for t in store.transitions_of(s, a as usize).unwrap_or_default() {
                        if seen.insert(t.next) {
                            reached.push(t.next);
                        }
                    }
                }
                reached.retain(|&s| match role[s as usize] {
                    FRONTIER => {
                        open.push(s);
                        false
                    }
                    r => r == IN_E,
                });
            }
            for &t in &frontier {
                let i = t as usize;
                vals.solved[i] = false;
                vals.p[i] = 0.0;
            }
            let ok = solved.is_ok() && open.is_empty();
            if !ok {
                for &s in &region_all {
                    vals.solved[s as usize] = false;
                }
            }
            if ok || solved.is_err() {
                // Done (or failed): everything the final policy does not reach gets its prior
                // estimate back, unsolved.
                for &s in &reached {
                    role[s as usize] = NONE;
                }
                for &(s, v) in &prior {
                    let i = s as usize;
                    if role[i] == IN_E {
                        vals.solved[i] = false;
                        vals.v[i] = v;
                        vals.p[i] = 0.0;
                        vals.act[i] = NO_ACTION;
                    }
                }
                solved?;
                return Ok(iterations);
            }
            let t_x = tt.elapsed();
            changed = Some(self.expand_ahead(task, store, open, &role)?);
            if std::env::var_os("FRET_DEBUG2").is_some() { eprintln!("   env {t_env:?} anc {t_anc:?} pre-expand {t_x:?} all {:?}", tt.elapsed()); }
        }
    }

    /// Expands the frontier states `open` and, below each, the frontier states that its locally
    /// best action reaches, down to [`LOOKAHEAD`] levels (fewer envelope solves for a few more
    /// expansions; which states are expanded does not change the result, only the work).
    fn expand_ahead(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        open: Vec<StateId>,
        role: &[u8],
    ) -> Result<Vec<StateId>, MdpError> {
        let mut expanded = Vec::new();
        let mut layer = open;
        let lookahead: usize = std::env::var("LA").ok().and_then(|x| x.parse().ok()).unwrap_or(LOOKAHEAD);
        for depth in 0..=lookahead {
            let mut next = Vec::new();
            for s in layer {
                if store.is_expanded(s) || self.vi.values().is_solved(s) {
                    continue;
                }
                self.ensure(task, store, s)?;
                expanded.push(s);
                if depth == lookahead {
                    continue;
                }
                if let Some(k) = self.local_best(store, s, role) {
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
    fn local_best(&self, store: &StateStore, s: StateId, role: &[u8]) -> Option<usize> {
        let vals = self.vi.values();
        let mut best: Option<(usize, f64, f64)> = None;
        for (k, a) in store.actions(s).iter().enumerate() {
            let (mut qp, mut w) = (0.0, 0.0);
            for t in store.transitions(&a) {
                let n = t.next as usize;
                let p = if vals.solved[n] || role.get(n) == Some(&IN_E) {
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

    /// Step 1 of the module doc: the envelope E (non-goal unsolved expanded states reachable from
    /// `from` through such states; in reverse breadth-first order, the order value iteration
    /// sweeps in) and its frontier (unexpanded unsolved states; those with h_max = +inf are solved
    /// as dead ends on the way). Sets `role` accordingly and records the prior value of every state
    /// that enters E for the first time.
    fn envelope(
        &mut self,
        store: &StateStore,
        from: StateId,
        role: &mut Vec<u8>,
        prior: &mut Vec<(StateId, f64)>,
    ) -> (Vec<StateId>, Vec<StateId>) {
        let mut seen = vec![false; store.len()];
        let mut order = vec![from];
        seen[from as usize] = true;
        let mut frontier = Vec::new();
        let mut k = 0;
        while k < order.len() {
            let s = order[k];
            k += 1;
            // Goals and dead ends (h_max = +inf) are solved by `init_value`.
            self.init_value(store, s);
            if self.vi.values().is_solved(s) {
                continue;
            }
            if !store.is_expanded(s) {
                frontier.push(s);
                continue;
            }
            for t in store.successor_slice(s) {
                if !seen[*t as usize] {
                    seen[*t as usize] = true;
                    order.push(*t);
                }
            }
        }
        role.iter_mut().for_each(|r| *r = NONE);
        role.resize(store.len(), NONE);
        let vals = self.vi.values();
        let region: Vec<StateId> = order
            .iter()
            .rev()
            .copied()
            .filter(|&s| !store.is_goal(s) && !vals.is_solved(s) && store.is_expanded(s))
            .collect();
        let mut old_e = vec![false; store.len()];
        for &(s, _) in prior.iter() {
            old_e[s as usize] = true;
        }
        for &s in &region {
            role[s as usize] = IN_E;
            if !old_e[s as usize] {
                prior.push((s, vals.v[s as usize]));
            }
        }
        for &t in &frontier {
            role[t as usize] = FRONTIER;
        }
        (region, frontier)
    }
}

/// The states of `region` (E, in its order) from which one of `changed` can be reached through E
/// (`changed` included), by breadth-first search on the reversed edges.
fn ancestors(
    store: &StateStore,
    region: &[StateId],
    role: &[u8],
    changed: &[StateId],
) -> Vec<StateId> {
    let mut idx = std::collections::HashMap::with_capacity(region.len());
    for (i, &s) in region.iter().enumerate() {
        idx.insert(s, i as u32);
    }
    // Reversed edges in compressed rows: pred[start[j]..start[j + 1]] are the predecessors of j.
    let mut count = vec![0u32; region.len() + 1];
    let mut edges: Vec<(u32, u32)> = Vec::new();
    for (i, &s) in region.iter().enumerate() {
        for t in store.successor_slice(s) {
            if role.get(*t as usize) == Some(&IN_E)
                && let Some(&j) = idx.get(t)
            {
                edges.push((j, i as u32));
                count[j as usize + 1] += 1;
            }
        }
    }
    for j in 0..region.len() {
        count[j + 1] += count[j];
    }
    let mut fill = count.clone();
    let mut pred = vec![0u32; edges.len()];
    for &(j, i) in &edges {
        pred[fill[j as usize] as usize] = i;
        fill[j as usize] += 1;
    }
    let mut mark = vec![false; region.len()];
    let mut stack: Vec<u32> = changed.iter().filter_map(|s| idx.get(s).copied()).collect();
    for &j in &stack {
        mark[j as usize] = true;
    }
    while let Some(j) = stack.pop() {
        for &i in &pred[count[j as usize] as usize..count[j as usize + 1] as usize] {
            if !mark[i as usize] {
                mark[i as usize] = true;
                stack.push(i);
            }
        }
    }
    region
        .iter()
        .zip(mark)
        .filter(|(_, m)| *m)
        .map(|(&s, _)| s)
        .collect()
}
