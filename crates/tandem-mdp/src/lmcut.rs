//! The LM-cut heuristic (Helmert & Domshlak, "Landmarks, critical paths and abstractions: what's
//! the difference anyway?", ICAPS 2009) on the delete relaxation of the all-outcomes
//! determinisation, the same relaxed task as [`crate::heuristic::HMax`]: every probabilistic
//! outcome of every ground action is a deterministic operator costing the least cost the outcome
//! can incur, and every fact has two relaxed atoms, "f true" (`2f`) and "f false" (`2f + 1`, reached
//! by a delete), so that negative preconditions are conjunctions of atoms too.
//!
//! **The algorithm.** Repeat until h_max(goal) = 0: compute h_max with the current operator
//! costs; let every operator's *precondition choice* be a precondition atom of maximal h_max (an
//! artificial atom I for operators without precondition); in the *justification graph* (an edge
//! from the chosen precondition to every effect, weighted with the operator's current cost), the
//! goal zone is the set of atoms with a zero-cost path to the artificial goal atom G; the cut is the
//! set of operators whose chosen precondition is reachable from the state without entering the goal
//! zone and that add a goal-zone atom. The cut is a disjunctive action landmark; its least cost m is
//! added to h and subtracted from the cost of every operator of the cut. h_max is recomputed
//! incrementally after each cut (only the atoms whose value decreases are re-propagated).
//!
//! **Admissibility.** LM-cut is at most h+ (the optimal delete-relaxed plan cost), hence at most the
//! cost of any plan of the determinisation from the state; every trajectory that reaches the goal
//! in the MDP is such a plan, so LM-cut is a lower bound on the expected cost (also conditioned on
//! reaching the goal) for non-negative costs. LM-cut ≥ h_max on the same relaxed task.
//!
//! **Conditional effects and general conditions.** LM-cut needs STRIPS operators (one cost paid
//! once for all effects); splitting a conditional action into one operator per effect would count
//! its cost once per effect, which is not admissible. An outcome with conditional effects is
//! compiled into a base operator (the precondition, the unconditional effects and a fresh atom
//! "fired", the outcome's cost) and one zero-cost operator per conditional effect ("fired" and the
//! effect condition, its atoms). Every real application maps to the base operator followed by the
//! zero-cost ones whose conditions hold, so the compiled task is a relaxation and LM-cut on it is
//! admissible. Conditions that are not conjunctions of literals (disjunctions, negated
//! conjunctions) are weakened to a conjunction of literals they imply (a disjunction to true), which
//! relaxes further. Either compilation can make LM-cut smaller than h_max on the original
//! relaxation, so for such tasks the heuristic returns max(LM-cut, h_max), both admissible.
//!
//! h = +inf exactly when the relaxed goal is unreachable from the state (a proven dead end).

use std::cell::{Cell, RefCell};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

use tandem_ppddl::{Condition, State, Task};

use crate::heuristic::{HMax, effect_atoms, outcome_cost};
use crate::objective::Objective;

const NONE: u32 = u32::MAX;

/// Evaluations after which [`LmCut::eval`] gives way to h_max if LM-cut never exceeded it.
pub const PROBATION: u32 = 256;

/// Precompiled LM-cut for one task and objective.
#[derive(Clone, Debug)]
pub struct LmCut {
    /// The state atoms that matter, as (fact, polarity): atom `2 * fact` when the polarity is
    /// true, `2 * fact + 1` otherwise.
    state_atoms: Vec<(u32, bool)>,
    n_atoms: usize,
    /// The artificial atom every operator without precondition requires.
    init_atom: u32,
    /// The artificial goal atom, added by the zero-cost goal operator.
    goal_atom: u32,
    /// Base cost of each operator.
    cost: Vec<f64>,
    /// Operator i's preconditions: `pre[pre_off[i]..pre_off[i + 1]]`.
    pre_off: Vec<u32>,
    pre: Vec<u32>,
    /// Operator i's effects.
    eff_off: Vec<u32>,
    eff: Vec<u32>,
    /// Per atom: the operators it is a precondition of.
    watch_off: Vec<u32>,
    watch: Vec<u32>,
    /// Per atom: the operators that add it.
    ach_off: Vec<u32>,
    ach: Vec<u32>,
    /// h_max on the uncompiled relaxation: part of the value when the compilation weakened
    /// something (max(LM-cut, h_max)), and the whole of it after an unproductive probation.
    hmax: HMax,
    /// Whether the compilation was exact (then LM-cut ≥ h_max by construction).
    exact: bool,
    /// Evaluations of the probation left (see [`LmCut::eval`]).
    probe: Cell<u32>,
    /// Whether LM-cut exceeded h_max in some evaluated state.
    gained: Cell<bool>,
    /// Whether the goal is trivially true (no goal atom).
    goal_empty: bool,
    /// Whether the goal condition is unsatisfiable.
    goal_false: bool,
    scratch: RefCell<Scratch>,
}

#[derive(Clone, Debug, Default)]
struct Scratch {
    h: Vec<f64>,
    cost: Vec<f64>,
    unsat: Vec<u32>,
    sup: Vec<u32>,
    /// Per atom, the first operator it is the precondition choice of; `next`/`prev` link the
    /// operators of one choice (an intrusive list, updated when a choice changes).
    head: Vec<u32>,
    next: Vec<u32>,
    prev: Vec<u32>,
    done: Vec<bool>,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
    zone: Vec<bool>,
    seen: Vec<bool>,
    in_cut: Vec<bool>,
    stack: Vec<u32>,
    touched: Vec<u32>,
    cut: Vec<u32>,
}

/// Appends the relaxed atoms of a conjunction of literals implied by `c` to `out`; `exact` is
/// cleared when `c` had to be weakened. Returns false when `c` is unsatisfiable (`False`, an empty
/// disjunction, a conjunction with one).
fn implicant(c: &Condition, out: &mut Vec<u32>, exact: &mut bool) -> bool {
    match c {
        Condition::True => true,
        Condition::False => false,
        Condition::Lits { pos, neg } => {
            out.extend(pos.iter().map(|&f| 2 * f));
            out.extend(neg.iter().map(|&f| 2 * f + 1));
            true
        }
        Condition::And(cs) => {
            let mut ok = true;
            for c in cs {
                ok &= implicant(c, out, exact);
            }
            ok
        }
        Condition::Or(cs) => {
            if cs.is_empty() {
                return false;
            }
            // The common literals of every disjunct would be sharper; true is always implied.
            if cs.len() == 1 {
                return implicant(&cs[0], out, exact);
            }
            *exact = false;
            true
        }
        Condition::Not(inner) => match &**inner {
            Condition::True => false,
            Condition::False => true,
            Condition::Not(c) => implicant(c, out, exact),
            Condition::Lits { pos, neg } if pos.len() + neg.len() == 1 => {
                out.extend(pos.iter().map(|&f| 2 * f + 1));
                out.extend(neg.iter().map(|&f| 2 * f));
                true
            }
            Condition::Lits { pos, neg } if pos.is_empty() && neg.is_empty() => false,
            _ => {
                *exact = false;
                true
            }
        },
    }
}

/// Puts `op` first in the list of the operators whose precondition choice is `a`.
#[inline]
fn link(sc: &mut Scratch, op: u32, a: u32) {
    let h = sc.head[a as usize];
    sc.next[op as usize] = h;
    sc.prev[op as usize] = NONE;
    if h != NONE {
        sc.prev[h as usize] = op;
    }
    sc.head[a as usize] = op;
}

/// Takes `op` out of the list of choice `a`.
#[inline]
fn unlink(sc: &mut Scratch, op: u32, a: u32) {
    let (p, n) = (sc.prev[op as usize], sc.next[op as usize]);
    if p == NONE {
        sc.head[a as usize] = n;
    } else {
        sc.next[p as usize] = n;
    }
    if n != NONE {
        sc.prev[n as usize] = p;
    }
}

/// Builds offsets and a flat list from per-item lists.
fn flatten(lists: &[Vec<u32>]) -> (Vec<u32>, Vec<u32>) {
    let mut off = Vec::with_capacity(lists.len() + 1);
    let mut flat = Vec::new();
    off.push(0);
    for l in lists {
        flat.extend_from_slice(l);
        off.push(flat.len() as u32);
    }
    (off, flat)
}

impl LmCut {
    /// Compiles the determinisation of `task` with the step costs of `obj` (as
    /// [`HMax::new`]: 1 under unit cost, else the least cost of each outcome clamped at 0).
    pub fn new(task: &Task, obj: &Objective) -> Self {
        let n_facts = task.facts.len();
        let mut exact = true;
        let mut pres: Vec<Vec<u32>> = Vec::new();
        let mut effs: Vec<Vec<u32>> = Vec::new();
        let mut costs: Vec<f64> = Vec::new();
        let mut next_atom = 2 * n_facts as u32;
        // Operators whose precondition uses the artificial init atom get it patched in below
        // (its index is only known once every fired atom is numbered).
        for a in &task.actions {
            let mut pre = Vec::new();
            if !implicant(&a.pre, &mut pre, &mut exact) {
                continue;
            }
            pre.sort_unstable();
            pre.dedup();
            for o in &a.outcomes {
                if o.prob <= 0.0 {
                    continue;
                }
                let cost = outcome_cost(obj, o);
                let mut base: Vec<u32> = Vec::new();
                let mut conds: Vec<(Vec<u32>, Vec<u32>)> = Vec::new();
                for e in &o.effects {
                    let atoms = effect_atoms(e);
                    if atoms.is_empty() {
                        continue;
                    }
                    let mut c = Vec::new();
                    if !implicant(&e.cond, &mut c, &mut exact) {
                        continue;
                    }
                    c.retain(|x| pre.binary_search(x).is_err());
                    if c.is_empty() {
                        // Implied by the precondition (or weakened to true): fires with the action.
                        base.extend(atoms);
                    } else {
                        conds.push((c, atoms));
                    }
                }
                if base.is_empty() && conds.is_empty() {
                    continue;
                }
                if !conds.is_empty() {
                    exact = false;
                    let fired = next_atom;
                    next_atom += 1;
                    base.push(fired);
                    for (mut c, atoms) in conds {
                        c.push(fired);
                        c.sort_unstable();
                        c.dedup();
                        pres.push(c);
                        effs.push(atoms);
                        costs.push(0.0);
                    }
                }
                base.sort_unstable();
                base.dedup();
                pres.push(pre.clone());
                effs.push(base);
                costs.push(cost);
            }
        }
        let init_atom = next_atom;
        let goal_atom = next_atom + 1;
        let n_atoms = next_atom as usize + 2;
        let mut goal = Vec::new();
        let goal_false = !implicant(&task.goal, &mut goal, &mut exact);
        goal.sort_unstable();
        goal.dedup();
        let goal_empty = goal.is_empty() && !goal_false;
        pres.push(goal);
        effs.push(vec![goal_atom]);
        costs.push(0.0);
        for p in &mut pres {
            if p.is_empty() {
                p.push(init_atom);
            }
        }
        // Backward relevance: an atom matters if it is the goal atom or a precondition of an
        // operator that adds an atom that matters; other operators and effects never enter a
        // cut nor change the h_max of an atom that matters, so they are dropped (exactly).
        let mut ach_l = vec![Vec::new(); n_atoms];
        for (i, e) in effs.iter().enumerate() {
            for &a in e {
                ach_l[a as usize].push(i as u32);
            }
        }
        let mut rel = vec![false; n_atoms];
        let mut op_rel = vec![false; pres.len()];
        let mut work = vec![goal_atom];
        rel[goal_atom as usize] = true;
        while let Some(a) = work.pop() {
            for &op in &ach_l[a as usize] {
                if !std::mem::replace(&mut op_rel[op as usize], true) {
                    for &p in &pres[op as usize] {
                        if !std::mem::replace(&mut rel[p as usize], true) {
                            work.push(p);
                        }
                    }
                }
            }
        }
        let mut kept = Vec::new();
        for (i, (p, mut e)) in pres.into_iter().zip(effs).enumerate() {
            if op_rel[i] {
                e.retain(|&a| rel[a as usize]);
                kept.push((p, e, costs[i]));
            }
        }
        let pres: Vec<Vec<u32>> = kept.iter().map(|k| k.0.clone()).collect();
        let effs: Vec<Vec<u32>> = kept.iter().map(|k| k.1.clone()).collect();
        let costs: Vec<f64> = kept.iter().map(|k| k.2).collect();
        let state_atoms: Vec<(u32, bool)> = (0..2 * n_facts as u32)
            .filter(|&a| rel[a as usize])
            .map(|a| (a / 2, a % 2 == 0))
            .collect();
        let mut watch_l = vec![Vec::new(); n_atoms];
        let mut ach_l = vec![Vec::new(); n_atoms];
        for (i, (p, e)) in pres.iter().zip(&effs).enumerate() {
            for &a in p {
                watch_l[a as usize].push(i as u32);
            }
            for &a in e {
                ach_l[a as usize].push(i as u32);
            }
        }
        let (pre_off, pre) = flatten(&pres);
        let (eff_off, eff) = flatten(&effs);
        let (watch_off, watch) = flatten(&watch_l);
        let (ach_off, ach) = flatten(&ach_l);
        LmCut {
            state_atoms,
            n_atoms,
            init_atom,
            goal_atom,
            cost: costs,
            pre_off,
            pre,
            eff_off,
            eff,
            watch_off,
            watch,
            ach_off,
            ach,
            hmax: HMax::new(task, obj),
            exact,
            probe: Cell::new(PROBATION),
            gained: Cell::new(false),
            goal_empty,
            goal_false,
            scratch: Default::default(),
        }
    }

    /// Whether the compilation was exact (STRIPS operators with conjunctive conditions, no
    /// conditional effects): then LM-cut ≥ h_max by construction, else the value is
    /// max(LM-cut, h_max).
    pub fn is_exact(&self) -> bool {
        self.exact
    }

    /// Sets the probation of [`LmCut::eval`] (0: h_max from the start unless LM-cut has already
    /// exceeded it; `u32::MAX`: LM-cut always, in practice).
    pub fn set_probation(&mut self, n: u32) {
        self.probe.set(n);
    }

    /// Whether [`LmCut::eval`] now evaluates h_max only (the probation found no state where
    /// LM-cut exceeds h_max).
    pub fn gave_way_to_hmax(&self) -> bool {
        !self.gained.get() && self.probe.get() == 0
    }

    /// Number of relaxed operators (the goal operator included).
    pub fn operators(&self) -> usize {
        self.cost.len()
    }

    #[inline]
    fn pre_of(&self, op: u32) -> &[u32] {
        let o = op as usize;
        &self.pre[self.pre_off[o] as usize..self.pre_off[o + 1] as usize]
    }
    #[inline]
    fn eff_of(&self, op: u32) -> &[u32] {
        let o = op as usize;
        &self.eff[self.eff_off[o] as usize..self.eff_off[o + 1] as usize]
    }
    #[inline]
    fn watch_of(&self, a: u32) -> &[u32] {
        let a = a as usize;
        &self.watch[self.watch_off[a] as usize..self.watch_off[a + 1] as usize]
    }
    #[inline]
    fn ach_of(&self, a: u32) -> &[u32] {
        let a = a as usize;
        &self.ach[self.ach_off[a] as usize..self.ach_off[a + 1] as usize]
    }

    /// The heuristic value LRTDP uses: [`LmCut::eval_lmcut`], on probation. If in the first
    /// [`PROBATION`] evaluations LM-cut never exceeds h_max, the relaxed task is one where the
    /// landmarks add nothing to the critical path (triangle-tireworld: every relaxed plan is a
    /// single route, LM-cut = h+ = h_max in every state), and from then on h_max alone is
    /// evaluated, several times cheaper. Both are admissible, so the solve's values do not
    /// change, only its speed.
    pub fn eval(&self, s: &State) -> f64 {
        if self.gave_way_to_hmax() {
            return self.hmax.eval(s);
        }
        let (v, hm) = self.eval_both(s);
        if !self.gained.get() {
            if v > hm + 1e-9 * (1.0 + hm.abs()) {
                self.gained.set(true);
            } else {
                self.probe.set(self.probe.get().saturating_sub(1));
            }
        }
        v
    }

    /// LM-cut(s), or max(LM-cut, h_max) when the compilation was not exact; +inf exactly when the
    /// relaxed goal is unreachable from `s`. Always at least h_max(s).
    pub fn eval_lmcut(&self, s: &State) -> f64 {
        self.eval_both(s).0
    }

    /// (the value of [`LmCut::eval_lmcut`], h_max).
    fn eval_both(&self, s: &State) -> (f64, f64) {
        if self.goal_false {
            return (f64::INFINITY, f64::INFINITY);
        }
        if self.goal_empty {
            return (0.0, 0.0);
        }
        let (lm, h_first) = self.lmcut(s);
        if lm.is_infinite() {
            return (lm, lm);
        }
        let hm = if self.exact {
            h_first
        } else {
            self.hmax.eval(s)
        };
        (lm.max(hm), hm)
    }

    /// Dijkstra from the atoms already queued: settles atoms in increasing h_max; an operator
    /// becomes reached when its last precondition is settled (its precondition choice, of maximal
    /// h_max), and an operator whose choice decreases is re-chosen (the incremental update).
    fn propagate(&self, sc: &mut Scratch) {
        while let Some(Reverse((bits, a))) = sc.heap.pop() {
            let d = f64::from_bits(bits);
            if d > sc.h[a as usize] {
                continue;
            }
            // An atom's first settling counts down its operators' preconditions; a later one (its
            // value decreased after a cut) only re-chooses where it was the choice.
            let first = !sc.done[a as usize];
            sc.done[a as usize] = true;
            for &op in self.watch_of(a) {
                let o = op as usize;
                let v = if first {
                    sc.unsat[o] -= 1;
                    if sc.unsat[o] > 0 {
                        continue;
                    }
                    sc.sup[o] = a;
                    link(sc, op, a);
                    d + sc.cost[o]
                } else if sc.sup[o] == a {
                    // Incremental: the choice decreased; re-choose the maximum.
                    let mut best = a;
                    let mut bh = d;
                    for &p in self.pre_of(op) {
                        if sc.h[p as usize] > bh {
                            bh = sc.h[p as usize];
                            best = p;
                        }
                    }
                    if best != a {
                        unlink(sc, op, a);
                        sc.sup[o] = best;
                        link(sc, op, best);
                    }
                    bh + sc.cost[o]
                } else {
                    continue;
                };
                for &e in self.eff_of(op) {
                    if v < sc.h[e as usize] {
                        sc.h[e as usize] = v;
                        sc.heap.push(Reverse((v.to_bits(), e)));
                    }
                }
            }
        }
    }

    /// (LM-cut, h_max of the compiled task).
    fn lmcut(&self, s: &State) -> (f64, f64) {
        let mut guard = self.scratch.borrow_mut();
        let sc = &mut *guard;
        let n_ops = self.cost.len();
        sc.h.clear();
        sc.h.resize(self.n_atoms, f64::INFINITY);
        sc.cost.clear();
        sc.cost.extend_from_slice(&self.cost);
        sc.unsat.clear();
        sc.unsat
            .extend((0..n_ops).map(|o| self.pre_off[o + 1] - self.pre_off[o]));
        sc.sup.clear();
        sc.sup.resize(n_ops, NONE);
        sc.head.clear();
        sc.head.resize(self.n_atoms, NONE);
        sc.next.resize(n_ops, NONE);
        sc.prev.resize(n_ops, NONE);
        sc.done.clear();
        sc.done.resize(self.n_atoms, false);
        sc.zone.clear();
        sc.zone.resize(self.n_atoms, false);
        sc.seen.clear();
        sc.seen.resize(self.n_atoms, false);
        sc.in_cut.clear();
        sc.in_cut.resize(n_ops, false);
        sc.heap.clear();
        for &(f, pos) in &self.state_atoms {
            if s.get(f) == pos {
                let a = 2 * f + !pos as u32;
                sc.h[a as usize] = 0.0;
                sc.heap.push(Reverse((0f64.to_bits(), a)));
            }
        }
        sc.h[self.init_atom as usize] = 0.0;
        sc.heap.push(Reverse((0f64.to_bits(), self.init_atom)));
        self.propagate(sc);
        let g = self.goal_atom as usize;
        if sc.h[g].is_infinite() {
            return (f64::INFINITY, f64::INFINITY);
        }
        let h_first = sc.h[g];
        let mut total = 0.0;
        while sc.h[g] > 0.0 {
            // Goal zone: atoms with a zero-cost path to G in the justification graph.
            sc.touched.clear();
            sc.stack.clear();
            sc.zone[g] = true;
            sc.touched.push(g as u32);
            sc.stack.push(g as u32);
            while let Some(x) = sc.stack.pop() {
                for &op in self.ach_of(x) {
                    let o = op as usize;
                    let p = sc.sup[o];
                    if p != NONE && sc.cost[o] == 0.0 && !sc.zone[p as usize] {
                        sc.zone[p as usize] = true;
                        sc.touched.push(p);
                        sc.stack.push(p);
                    }
                }
            }
            // Forward from the state, never entering the zone: the cut.
            sc.cut.clear();
            sc.stack.clear();
            for &(f, pos) in &self.state_atoms {
                if s.get(f) == pos {
                    let a = 2 * f + !pos as u32;
                    sc.seen[a as usize] = true;
                    sc.touched.push(a);
                    sc.stack.push(a);
                }
            }
            sc.seen[self.init_atom as usize] = true;
            sc.touched.push(self.init_atom);
            sc.stack.push(self.init_atom);
            while let Some(x) = sc.stack.pop() {
                let mut op = sc.head[x as usize];
                while op != NONE {
                    let o = op as usize;
                    let here = op;
                    op = sc.next[o];
                    for &e in self.eff_of(here) {
                        let ei = e as usize;
                        if sc.zone[ei] {
                            if !sc.in_cut[o] {
                                sc.in_cut[o] = true;
                                sc.cut.push(here);
                            }
                        } else if !sc.seen[ei] {
                            sc.seen[ei] = true;
                            sc.touched.push(e);
                            sc.stack.push(e);
                        }
                    }
                }
            }
            let m = sc
                .cut
                .iter()
                .map(|&o| sc.cost[o as usize])
                .fold(f64::INFINITY, f64::min);
            if !(m.is_finite() && m > 0.0) {
                // Cannot happen for a finite h_max(G) > 0 (the cut separates the state from G
                // and every zero-cost edge into the zone was absorbed by it); stop soundly.
                break;
            }
            total += m;
            for &op in &sc.cut {
                let o = op as usize;
                sc.in_cut[o] = false;
                sc.cost[o] -= m;
                let v = sc.h[sc.sup[o] as usize] + sc.cost[o];
                for &e in self.eff_of(op) {
                    if v < sc.h[e as usize] {
                        sc.h[e as usize] = v;
                        sc.heap.push(Reverse((v.to_bits(), e)));
                    }
                }
            }
            for &a in &sc.touched {
                sc.zone[a as usize] = false;
                sc.seen[a as usize] = false;
            }
            self.propagate(sc);
        }
        (total, h_first)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::B;
    use crate::{Criterion, DeadEnds};

    fn obj(t: &Task) -> Objective {
        Objective::new(t, Criterion::Cost, DeadEnds::Lexicographic).unwrap()
    }

    /// Two independent goals, each one step away: h_max = 1, LM-cut = h+ = 2.
    #[test]
    fn sums_independent_landmarks_where_hmax_takes_the_max() {
        let t = B::new(&["a", "b", "s"])
            .act("get-a", &["s"], &[(1.0, &["a"], &[], 0.0)])
            .act("get-b", &["s"], &[(1.0, &["b"], &[], 0.0)])
            .task(&["s"], &["a", "b"], 0.0);
        let o = obj(&t);
        let lm = LmCut::new(&t, &o);
        assert!(lm.is_exact());
        assert_eq!(HMax::new(&t, &o).eval(&t.init), 1.0);
        assert_eq!(lm.eval_lmcut(&t.init), 2.0);
    }

    /// The probation: on a chain (LM-cut = h_max everywhere) the heuristic gives way to h_max
    /// after [`PROBATION`] evaluations; where LM-cut is stronger it stays.
    #[test]
    fn probation_gives_way_to_hmax_only_where_lmcut_adds_nothing() {
        let chain = B::new(&["p0", "p1", "g"])
            .act("s0", &["p0"], &[(1.0, &["p1"], &[], 0.0)])
            .act("s1", &["p1"], &[(1.0, &["g"], &[], 0.0)])
            .task(&["p0"], &["g"], 0.0);
        let lm = LmCut::new(&chain, &obj(&chain));
        for _ in 0..PROBATION {
            assert!(!lm.gave_way_to_hmax());
            assert_eq!(lm.eval(&chain.init), 2.0);
        }
        assert!(lm.gave_way_to_hmax());
        assert_eq!(lm.eval(&chain.init), 2.0);
        let two = B::new(&["a", "b", "s"])
            .act("get-a", &["s"], &[(1.0, &["a"], &[], 0.0)])
            .act("get-b", &["s"], &[(1.0, &["b"], &[], 0.0)])
            .task(&["s"], &["a", "b"], 0.0);
        let lm = LmCut::new(&two, &obj(&two));
        for _ in 0..=PROBATION {
            assert_eq!(lm.eval(&two.init), 2.0);
        }
        assert!(!lm.gave_way_to_hmax());
    }

    #[test]
    fn detects_dead_ends_and_goal_states() {
        let t = B::new(&["a", "b", "s"])
            .act("ab", &["a"], &[(1.0, &["b"], &[], 0.0)])
            .task(&["s"], &["b"], 0.0);
        let lm = LmCut::new(&t, &obj(&t));
        assert_eq!(lm.eval_lmcut(&t.init), f64::INFINITY);
        let mut s = t.init.clone();
        s.set(0, true);
        assert_eq!(lm.eval_lmcut(&s), 1.0);
        s.set(1, true);
        assert_eq!(lm.eval_lmcut(&s), 0.0);
    }

    /// One action with two conditional effects achieving both goals in one application: splitting
    /// it into one operator per effect would give 2; the compilation keeps it at 1.
    #[test]
    fn conditional_effects_are_paid_once() {
        let mut t = B::new(&["a", "b", "s", "c"]).task(&["s", "c"], &["a", "b"], 0.0);
        let when = |add: u32| tandem_ppddl::Effect {
            cond: Condition::Lits {
                pos: vec![3],
                neg: vec![],
            },
            add: vec![add],
            del: vec![],
            reward: 0.0,
        };
        t.actions.push(tandem_ppddl::GroundAction {
            name: "both".into(),
            schema: 0,
            args: vec![],
            pre: Condition::Lits {
                pos: vec![2],
                neg: vec![],
            },
            outcomes: vec![tandem_ppddl::Outcome {
                prob: 1.0,
                effects: vec![when(0), when(1)],
            }],
        });
        t.has_rewards = false;
        let lm = LmCut::new(&t, &obj(&t));
        assert!(!lm.is_exact());
        assert_eq!(lm.eval_lmcut(&t.init), 1.0);
        let mut no_c = t.init.clone();
        no_c.set(3, false);
        assert_eq!(lm.eval_lmcut(&no_c), f64::INFINITY);
    }

    /// A chain of three unit steps to the goal, with a parallel two-step route of cost 2 + 2:
    /// LM-cut equals the optimal relaxed plan (3) and respects non-unit costs.
    #[test]
    fn chain_with_costs() {
        let t = B::new(&["p0", "p1", "p2", "g", "q"])
            .act("s0", &["p0"], &[(1.0, &["p1"], &[], -1.0)])
            .act("s1", &["p1"], &[(1.0, &["p2"], &[], -1.0)])
            .act("s2", &["p2"], &[(1.0, &["g"], &[], -1.0)])
            .act("t0", &["p0"], &[(1.0, &["q"], &[], -2.0)])
            .act("t1", &["q"], &[(1.0, &["g"], &[], -2.0)])
            .task(&["p0"], &["g"], 0.0);
        let o = obj(&t);
        assert!(!o.unit_cost);
        let lm = LmCut::new(&t, &o);
        assert_eq!(lm.eval_lmcut(&t.init), 3.0);
    }
}
