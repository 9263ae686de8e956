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

/// A relaxed rule with a conjunctive precondition: fires once every atom of `pre` is reached.
#[derive(Clone, Debug)]
pub(crate) struct Rule {
    pub(crate) pre: Vec<u32>,
    pub(crate) cost: f64,
    pub(crate) add: Vec<u32>,
}

/// The rule form of the relaxation, used when every condition is a conjunction of literals
/// (then h_max is computed by a Dijkstra-like sweep with precondition counters).
#[derive(Clone, Debug)]
pub(crate) struct Rules {
    pub(crate) rules: Vec<Rule>,
    /// The state atoms that matter (fact, polarity): `2 * fact` if true, `2 * fact + 1` if not.
    pub(crate) seeds: Vec<(u32, bool)>,
    /// Per relaxed atom: the rules it is a precondition of.
    pub(crate) watch: Vec<Vec<u32>>,
    pub(crate) goal: Vec<u32>,
    goal_mark: Vec<bool>,
    /// Every rule costs 0 or 1: a double-ended queue replaces the heap (0-1 BFS).
    zero_one: bool,
    /// Reused buffers of [`HMax::eval`].
    scratch: std::cell::RefCell<Scratch>,
}

#[derive(Clone, Debug, Default)]
struct Scratch {
    dist: Vec<f64>,
    settled: Vec<bool>,
    count: Vec<u32>,
    heap: std::collections::BinaryHeap<std::cmp::Reverse<(u64, u32)>>,
    deque: std::collections::VecDeque<(f64, u32)>,
}

/// Precompiled h_max for one task and objective.
#[derive(Clone, Debug)]
pub struct HMax {
    n_facts: usize,
    pres: Vec<Condition>,
    acts: Vec<DetAction>,
    goal: Condition,
    rules: Option<Rules>,
}

/// The relaxed atoms of a condition that is a conjunction of literals (None otherwise).
fn conj_atoms(c: &Condition, out: &mut Vec<u32>) -> bool {
    match c {
        Condition::True => true,
        Condition::Lits { pos, neg } => {
            out.extend(pos.iter().map(|&f| 2 * f));
            out.extend(neg.iter().map(|&f| 2 * f + 1));
            true
        }
        Condition::And(cs) => cs.iter().all(|c| conj_atoms(c, out)),
        _ => false,
    }
}

fn compile_rules(
    n_facts: usize,
    pres: &[Condition],
    acts: &[DetAction],
    goal: &Condition,
) -> Option<Rules> {
    let mut g = Vec::new();
    if !conj_atoms(goal, &mut g) {
        return None;
    }
    g.sort_unstable();
    g.dedup();
    let mut rules = Vec::new();
    for a in acts {
        let mut pre = Vec::new();
        if !conj_atoms(&pres[a.pre], &mut pre) {
            return None;
        }
        for e in &a.effects {
            let mut p = pre.clone();
            if !conj_atoms(&e.cond, &mut p) {
                return None;
            }
            p.sort_unstable();
            p.dedup();
            rules.push(Rule {
                pre: p,
                cost: a.cost,
                add: e.atoms.clone(),
            });
        }
    }
    // Backward relevance: keep the rules that add an atom the goal needs, directly or through
    // the preconditions of kept rules, and only those atoms of their adds (exact for h_max of the
    // goal: no other atom's value can reach it).
    let mut rel = vec![false; 2 * n_facts];
    for &a in &g {
        rel[a as usize] = true;
    }
    let mut adders = vec![Vec::new(); 2 * n_facts];
    for (i, r) in rules.iter().enumerate() {
        for &a in &r.add {
            adders[a as usize].push(i as u32);
        }
    }
    let mut keep = vec![false; rules.len()];
    let mut work = g.clone();
    while let Some(a) = work.pop() {
        for &ri in &adders[a as usize] {
            if !std::mem::replace(&mut keep[ri as usize], true) {
                for &p in &rules[ri as usize].pre {
                    if !std::mem::replace(&mut rel[p as usize], true) {
                        work.push(p);
                    }
                }
            }
        }
    }
    let rules: Vec<Rule> = rules
        .into_iter()
        .zip(keep)
        .filter(|(_, k)| *k)
        .map(|(mut r, _)| {
            r.add.retain(|&a| rel[a as usize]);
            r
        })
        .collect();
    let seeds: Vec<(u32, bool)> = (0..2 * n_facts as u32)
        .filter(|&a| rel[a as usize])
        .map(|a| (a / 2, a % 2 == 0))
        .collect();
    let mut watch = vec![Vec::new(); 2 * n_facts];
    for (i, r) in rules.iter().enumerate() {
        for &a in &r.pre {
            watch[a as usize].push(i as u32);
        }
    }
    let mut goal_mark = vec![false; 2 * n_facts];
    for &a in &g {
        goal_mark[a as usize] = true;
    }
    let zero_one = rules.iter().all(|r| r.cost == 0.0 || r.cost == 1.0);
    Some(Rules {
        rules,
        seeds,
        watch,
        goal: g,
        goal_mark,
        zero_one,
        scratch: Default::default(),
    })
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

/// The cost of outcome `o` as a deterministic action of the determinisation: 1 under unit cost,
/// else the least cost it can incur ([`crate::objective::least_cost`]) clamped at 0.
pub(crate) fn outcome_cost(obj: &Objective, o: &tandem_ppddl::Outcome) -> f64 {
    if obj.unit_cost {
        1.0
    } else {
        crate::objective::least_cost(o, obj.reward_sign).max(0.0)
    }
}

/// The relaxed atoms an effect achieves: `2f` for an add of f, `2f + 1` for a delete.
pub(crate) fn effect_atoms(e: &tandem_ppddl::Effect) -> Vec<u32> {
    e.add
        .iter()
        .map(|&f| 2 * f)
        .chain(e.del.iter().map(|&f| 2 * f + 1))
        .collect()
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
                let cost = outcome_cost(obj, o);
                let effects = o
                    .effects
                    .iter()
                    .map(|e| RelaxedEffect {
                        cond: e.cond.clone(),
                        atoms: effect_atoms(e),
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
        let rules = compile_rules(task.facts.len(), &pres, &acts, &task.goal);
        HMax {
            n_facts: task.facts.len(),
            pres,
            acts,
            goal: task.goal.clone(),
            rules,
        }
    }

    /// Whether every condition is a conjunction of literals (then the fast rule-based sweep is
    /// used instead of the generic fixed point).
    pub fn is_conjunctive(&self) -> bool {
        self.rules.is_some()
    }

    /// The conjunctive rule form of the relaxation (one rule per conditional effect of each
    /// determinised outcome, its precondition the action's and the effect's condition), when
    /// every condition is a conjunction of literals; what [`crate::rff`]'s h_add sums over.
    pub(crate) fn rules(&self) -> Option<&Rules> {
        self.rules.as_ref()
    }

    /// The number of facts of the task.
    pub(crate) fn n_facts(&self) -> usize {
        self.n_facts
    }

    /// h_max(s): a lower bound on the cost from `s` to the goal (+inf: goal unreachable).
    pub fn eval(&self, s: &State) -> f64 {
        match &self.rules {
            Some(r) => self.eval_rules(r, s),
            None => self.eval_fixpoint(s),
        }
    }

    /// Dijkstra-like h_max over conjunctive rules: atoms are settled in increasing cost, and a rule
    /// fires when its last precondition atom is settled (at that atom's cost, the maximum).
    fn eval_rules(&self, r: &Rules, s: &State) -> f64 {
        use std::cmp::Reverse;
        if r.goal.is_empty() {
            return 0.0;
        }
        let n_atoms = 2 * self.n_facts;
        let mut guard = r.scratch.borrow_mut();
        let sc = &mut *guard;
        sc.dist.clear();
        sc.dist.resize(n_atoms, f64::INFINITY);
        sc.settled.clear();
        sc.settled.resize(n_atoms, false);
        sc.count.clear();
        sc.count.extend(r.rules.iter().map(|x| x.pre.len() as u32));
        // The queue: a heap in general, a deque when every rule costs 0 or 1 (then the front
        // always holds a smallest tentative cost).
        let mut heap = std::mem::take(&mut sc.heap);
        let mut deque = std::mem::take(&mut sc.deque);
        heap.clear();
        deque.clear();
        let zero_one = r.zero_one;
        let push = |a: u32,
                    c: f64,
                    heap: &mut std::collections::BinaryHeap<Reverse<(u64, u32)>>,
                    deque: &mut std::collections::VecDeque<(f64, u32)>,
                    front: bool| {
            if zero_one {
                if front {
                    deque.push_front((c, a));
                } else {
                    deque.push_back((c, a));
                }
            } else {
                heap.push(Reverse((c.to_bits(), a)));
            }
        };
        for &(f, pos) in &r.seeds {
            if s.get(f) == pos {
                let a = 2 * f + !pos as u32;
                sc.dist[a as usize] = 0.0;
                push(a, 0.0, &mut heap, &mut deque, false);
            }
        }
        let fire_at = |rule: &Rule,
                       d: f64,
                       dist: &mut [f64],
                       heap: &mut std::collections::BinaryHeap<Reverse<(u64, u32)>>,
                       deque: &mut std::collections::VecDeque<(f64, u32)>| {
            let c = d + rule.cost;
            for &a in &rule.add {
                if c < dist[a as usize] {
                    dist[a as usize] = c;
                    push(a, c, heap, deque, rule.cost == 0.0);
                }
            }
        };
        for rule in r.rules.iter().filter(|x| x.pre.is_empty()) {
            fire_at(rule, 0.0, &mut sc.dist, &mut heap, &mut deque);
        }
        let mut goal_left = r.goal.len();
        let mut h: f64 = 0.0;
        loop {
            let (d, a) = if zero_one {
                match deque.pop_front() {
                    Some(x) => x,
                    None => break,
                }
            } else {
                match heap.pop() {
                    Some(Reverse((bits, a))) => (f64::from_bits(bits), a),
                    None => break,
                }
            };
            let ai = a as usize;
            if sc.settled[ai] || d > sc.dist[ai] {
                continue;
            }
            sc.settled[ai] = true;
            if r.goal_mark[ai] {
                h = h.max(d);
                goal_left -= 1;
                if goal_left == 0 {
                    sc.heap = heap;
                    sc.deque = deque;
                    return h;
                }
            }
            for &ri in &r.watch[ai] {
                let c = &mut sc.count[ri as usize];
                *c -= 1;
                if *c == 0 {
                    fire_at(
                        &r.rules[ri as usize],
                        d,
                        &mut sc.dist,
                        &mut heap,
                        &mut deque,
                    );
                }
            }
        }
        sc.heap = heap;
        sc.deque = deque;
        f64::INFINITY
    }

    /// Generic fixed-point h_max (any condition shape).
    fn eval_fixpoint(&self, s: &State) -> f64 {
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

/// Which admissible heuristic guides LRTDP (`tandem plan --heuristic`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeuristicKind {
    /// h = 0 everywhere (blind search; dead ends are found only by the search itself).
    Zero,
    /// [`HMax`]: h_max on the delete relaxation of the all-outcomes determinisation.
    HMax,
    /// [`crate::lmcut::LmCut`]: LM-cut on the same relaxation (at least h_max).
    LmCut,
    /// h_max, then max(h_max, [`crate::pdb::Pdb`]) once the search has expanded
    /// [`PDB_AFTER_EXPANSIONS`] states: a probabilistic pattern database sees the outcome
    /// probabilities that the determinisation drops. The default (LM-cut is not: it expands fewer
    /// states than h_max but costs more per state; on blocksworld-2006 p01 it took 3.5x as long,
    /// see the README).
    #[default]
    Pdb,
}

impl HeuristicKind {
    /// Lower-case name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            HeuristicKind::Zero => "zero",
            HeuristicKind::HMax => "hmax",
            HeuristicKind::LmCut => "lmcut",
            HeuristicKind::Pdb => "pdb",
        }
    }
}

/// A compiled admissible heuristic: a lower bound on the expected cost to the goal under
/// non-negative costs, +inf only where the goal is provably unreachable.
#[derive(Clone, Debug)]
pub enum Heuristic {
    /// h = 0.
    Zero,
    /// h_max ([`HMax`]).
    HMax(Box<HMax>),
    /// LM-cut ([`crate::lmcut::LmCut`]).
    LmCut(Box<crate::lmcut::LmCut>),
    /// h_max, then max(h_max, PDB) ([`crate::pdb::Pdb`]) once [`Heuristic::prepare`] has seen
    /// enough expanded states ([`PDB_AFTER_EXPANSIONS`] in LRTDP); h_max alone when no pattern
    /// fits the budget.
    Pdb(Box<HMax>, PdbSlot),
}

/// Expanded states after which [`HeuristicKind::Pdb`] builds its pattern database: below it the
/// search is cheaper than the database (the shoe and hat tasks never reach it, so their policies
/// are those of h_max).
pub const PDB_AFTER_EXPANSIONS: usize = 2048;

/// The pattern database of [`Heuristic::Pdb`], built on demand.
#[derive(Clone, Debug)]
pub enum PdbSlot {
    /// Not built yet.
    Deferred,
    /// Built.
    Built(Box<crate::pdb::Pdb>),
    /// Tried: no pattern within the budget.
    None,
}

impl Heuristic {
    /// Compiles `kind` for `task` with the step costs of `obj`.
    pub fn new(kind: HeuristicKind, task: &Task, obj: &Objective) -> Self {
        match kind {
            HeuristicKind::Zero => Heuristic::Zero,
            HeuristicKind::HMax => Heuristic::HMax(Box::new(HMax::new(task, obj))),
            HeuristicKind::LmCut => Heuristic::LmCut(Box::new(crate::lmcut::LmCut::new(task, obj))),
            HeuristicKind::Pdb => Heuristic::Pdb(Box::new(HMax::new(task, obj)), PdbSlot::Deferred),
        }
    }

    /// Which heuristic this is.
    pub fn kind(&self) -> HeuristicKind {
        match self {
            Heuristic::Zero => HeuristicKind::Zero,
            Heuristic::HMax(_) => HeuristicKind::HMax,
            Heuristic::LmCut(_) => HeuristicKind::LmCut,
            Heuristic::Pdb(..) => HeuristicKind::Pdb,
        }
    }

    /// h(s).
    #[inline]
    pub fn eval(&self, s: &State) -> f64 {
        match self {
            Heuristic::Zero => 0.0,
            Heuristic::HMax(h) => h.eval(s),
            Heuristic::LmCut(h) => h.eval(s),
            Heuristic::Pdb(h, pdb) => {
                let hm = h.eval(s);
                match pdb {
                    PdbSlot::Built(p) if hm.is_finite() => hm.max(p.eval(s)),
                    _ => hm,
                }
            }
        }
    }

    /// Called by the search after each expansion with the number of states expanded so far:
    /// builds the pattern database of [`Heuristic::Pdb`] once the search has expanded `after`
    /// states (a no-op for the other heuristics). Values computed before
    /// stay valid: each was admissible when it was set. Returns whether the heuristic changed
    /// (then the caller may raise its estimates to the new, stronger bound).
    pub fn prepare(
        &mut self,
        task: &Task,
        obj: &Objective,
        expanded: usize,
        after: usize,
        clock: &crate::limits::Clock,
    ) -> bool {
        if let Heuristic::Pdb(_, slot @ PdbSlot::Deferred) = self
            && expanded >= after
        {
            *slot = match crate::pdb::Pdb::build_within(task, obj, Some(clock)) {
                Some(p) => {
                    tracing::debug!(
                        pattern = p.pattern().len(),
                        abstract_states = p.len(),
                        "pattern database built"
                    );
                    PdbSlot::Built(Box::new(p))
                }
                None => PdbSlot::None,
            };
            return matches!(slot, PdbSlot::Built(_));
        }
        false
    }

    /// A lower bound on the cost *conditioned on reaching the goal*, +inf only where the goal is
    /// unreachable (P* = 0), for LRTDP's envelope search (the lexicographic criterion where the
    /// goal is not sure): h itself, but the h_max part of [`Heuristic::Pdb`] (the pattern
    /// database bounds the cost of proper policies only, and is +inf wherever P* < 1; see
    /// [`crate::pdb`]).
    #[inline]
    pub fn eval_conditioned(&self, s: &State) -> f64 {
        match self {
            Heuristic::Pdb(h, _) => h.eval(s),
            h => h.eval(s),
        }
    }

    /// The pattern database in use, if built.
    pub fn pdb(&self) -> Option<&crate::pdb::Pdb> {
        match self {
            Heuristic::Pdb(_, PdbSlot::Built(p)) => Some(p),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_ppddl::{Effect, GroundAction, Metric, Outcome};

    fn lits(pos: &[u32], neg: &[u32]) -> Condition {
        Condition::Lits {
            pos: pos.to_vec(),
            neg: neg.to_vec(),
        }
    }

    /// A chain 0 -> 1 -> 2 -> 3 (fact i = "at i"), goal at 3, and a shortcut needing fact 4.
    fn chain() -> Task {
        let mv = |from: u32, to: u32| GroundAction {
            name: format!("move {from} {to}"),
            schema: 0,
            args: vec![],
            pre: lits(&[from], &[]),
            outcomes: vec![Outcome {
                prob: 1.0,
                effects: vec![Effect {
                    cond: Condition::True,
                    add: vec![to],
                    del: vec![from],
                    reward: 0.0,
                }],
            }],
        };
        let mut init = State::empty(5);
        init.set(0, true);
        let mut shortcut = mv(0, 3);
        shortcut.pre = lits(&[0, 4], &[]);
        Task {
            domain: "d".into(),
            problem: "p".into(),
            facts: (0..5).map(|i| format!("(f{i})")).collect(),
            actions: vec![mv(0, 1), mv(1, 2), mv(2, 3), shortcut],
            init,
            goal: lits(&[3], &[]),
            goal_reward: 0.0,
            metric: Metric::None,
            has_rewards: false,
        }
    }

    #[test]
    fn rules_and_fixpoint_agree_and_detect_dead_ends() {
        let t = chain();
        let obj =
            Objective::new(&t, crate::Criterion::Cost, crate::DeadEnds::Lexicographic).unwrap();
        let h = HMax::new(&t, &obj);
        assert!(h.rules.is_some());
        assert_eq!(h.eval(&t.init), 3.0);
        assert_eq!(h.eval_fixpoint(&t.init), 3.0);
        let mut s = t.init.clone();
        s.set(4, true);
        assert_eq!(h.eval(&s), 1.0);
        assert_eq!(h.eval_fixpoint(&s), 1.0);
        let stuck = State::empty(5);
        assert_eq!(h.eval(&stuck), f64::INFINITY);
        assert_eq!(h.eval_fixpoint(&stuck), f64::INFINITY);
    }
}
