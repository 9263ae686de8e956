//! A probabilistic pattern database: the optimal expected cost of a projection of the MDP onto a
//! subset of its facts (the pattern), solved exactly and looked up as an admissible heuristic
//! (Klößner & Hoffmann, "Pattern databases for stochastic shortest path problems", SoCS 2019).
//!
//! Unlike h_max and LM-cut, which see only the all-outcomes determinisation and so assume every
//! probabilistic outcome goes the planner's way, a projection keeps the probabilities: on the IPPC
//! triangle-tireworlds the pattern {vehicle-at, not-flattire, hasspare} charges each move the
//! expected cost of changing a flat tyre, which doubles the estimate at the start.
//!
//! **The projection.** An abstract state is an assignment to the pattern's facts. A ground action
//! is applicable in it when its precondition is not false under three-valued logic (facts outside
//! the pattern are unknown), and each outcome changes the pattern's facts as it would in any
//! concrete state (the pattern is closed under the conditions of the effects that touch it, so
//! these are known). An outcome costs the least it can cost concretely (as in h_max: 1 under unit
//! cost, else the least cost of its effects, clamped at 0). Every concrete transition therefore
//! has an abstract image with the same probability and at most the same cost: every concrete
//! policy is mirrored by an abstract one that is no costlier, and the abstract optimum is a lower
//! bound on the concrete one.
//!
//! **The dead-end models.** With the penalty D, the abstract values are those of the same model
//! (V = min(D, min_a Q)). With the lexicographic model, the solvers that use a heuristic minimise
//! the cost over the policies that reach the goal with probability 1 (V = +inf elsewhere); an
//! abstract state from which the goal is not almost surely reachable (found by the qualitative
//! fixed point of de Alfaro 1997) covers only concrete states with the same property, so it gets
//! +inf, and the others the least cost of the abstract proper policies. Such a value bounds the
//! cost of proper policies, **not** the cost conditioned on reaching the goal: it must not guide a
//! search over the conditioned criterion of states with P* < 1.
//!
//! **The values** come from Gauss-Seidel value iteration started at 0: every iterate is below the
//! optimum (the Bellman operator is monotone), so the table is admissible however early the sweep
//! cap stops it.
//!
//! **The pattern** grows greedily along the causal graph (in the spirit of Haslum, Botea, Helmert,
//! Bonet & Koenig, AAAI 2007, without their search over patterns): it starts from the goal's facts
//! and adds, one predicate at a time, the facts that the preconditions of the pattern's actions
//! mention, as long as the abstract reachable space stays within [`PDB_MAX_STATES`] (and grows by at
//! most [`PDB_MAX_GROWTH`] per predicate) and the work
//! of the whole construction within [`PDB_MAX_WORK`].

use std::cell::RefCell;

use hashbrown::HashMap;
use tandem_ppddl::{Condition, State, Task};

use crate::heuristic::outcome_cost;
use crate::limits::Clock;
use crate::objective::Objective;
use crate::store::FastBuild;

/// Largest abstract reachable space a pattern may have.
pub const PDB_MAX_STATES: usize = 1 << 15;

/// Largest factor by which one added predicate may multiply the abstract space.
pub const PDB_MAX_GROWTH: usize = 16;

/// Budget of the whole construction, in (abstract state, ground action) visits.
pub const PDB_MAX_WORK: usize = 400_000;

/// Sweeps of the abstract value iteration (early stops stay admissible, see the module doc).
const PDB_MAX_SWEEPS: usize = 10_000;

/// Three-valued truth: facts outside the pattern are unknown.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Tri {
    T,
    F,
    U,
}

fn eval3(c: &Condition, s: &State, known: &[bool]) -> Tri {
    match c {
        Condition::True => Tri::T,
        Condition::False => Tri::F,
        Condition::Lits { pos, neg } => {
            let mut unknown = false;
            for (&f, want) in pos
                .iter()
                .map(|f| (f, true))
                .chain(neg.iter().map(|f| (f, false)))
            {
                if known[f as usize] {
                    if s.get(f) != want {
                        return Tri::F;
                    }
                } else {
                    unknown = true;
                }
            }
            if unknown { Tri::U } else { Tri::T }
        }
        Condition::And(cs) => {
            let mut r = Tri::T;
            for c in cs {
                match eval3(c, s, known) {
                    Tri::F => return Tri::F,
                    Tri::U => r = Tri::U,
                    Tri::T => {}
                }
            }
            r
        }
        Condition::Or(cs) => {
            let mut r = Tri::F;
            for c in cs {
                match eval3(c, s, known) {
                    Tri::T => return Tri::T,
                    Tri::U => r = Tri::U,
                    Tri::F => {}
                }
            }
            r
        }
        Condition::Not(c) => match eval3(c, s, known) {
            Tri::T => Tri::F,
            Tri::F => Tri::T,
            Tri::U => Tri::U,
        },
    }
}

fn facts_of(c: &Condition, out: &mut Vec<u32>) {
    match c {
        Condition::True | Condition::False => {}
        Condition::Lits { pos, neg } => out.extend(pos.iter().chain(neg)),
        Condition::And(cs) | Condition::Or(cs) => cs.iter().for_each(|c| facts_of(c, out)),
        Condition::Not(c) => facts_of(c, out),
    }
}

/// The predicate of a printable fact: `(vehicle-at l-1-1)` -> `vehicle-at`.
fn predicate(fact: &str) -> &str {
    let s = fact.trim_start_matches('(');
    s.split([' ', ')']).next().unwrap_or(s)
}

/// A pattern fact that `pre` needs true, if its top-level conjunction has one.
fn trigger(pre: &Condition, known: &[bool]) -> Option<u32> {
    match pre {
        Condition::Lits { pos, .. } => pos.iter().copied().find(|&f| known[f as usize]),
        Condition::And(cs) => cs.iter().find_map(|c| trigger(c, known)),
        _ => None,
    }
}

/// Whether effect `e` changes a pattern fact.
fn touches(e: &tandem_ppddl::Effect, known: &[bool]) -> bool {
    e.add.iter().chain(&e.del).any(|&f| known[f as usize])
}

/// Closes the pattern under the conditions of the effects that touch it.
fn close(task: &Task, known: &mut [bool]) {
    let mut buf = Vec::new();
    loop {
        let mut grew = false;
        for a in &task.actions {
            for o in &a.outcomes {
                for e in &o.effects {
                    if touches(e, known) {
                        buf.clear();
                        facts_of(&e.cond, &mut buf);
                        for &f in &buf {
                            if !std::mem::replace(&mut known[f as usize], true) {
                                grew = true;
                            }
                        }
                    }
                }
            }
        }
        if !grew {
            return;
        }
    }
}

/// The reachable abstract space of one pattern: states, and per state its actions' outcomes.
struct Space {
    /// Abstract states (pattern-only bitsets over all facts).
    states: Vec<State>,
    goal: Vec<bool>,
    /// `acts[act_start[s]..act_start[s + 1]]`: the actions of state s, each a range of `outs`.
    act_start: Vec<u32>,
    acts: Vec<(u32, u32)>,
    /// (probability, cost, successor).
    outs: Vec<(f64, f64, u32)>,
}

/// Enumerates the abstract space reachable from the projected initial state (`costs`: per action
/// and outcome, [`outcome_cost`]); None when it exceeds
/// `max_states` or the work budget `work` (decremented).
fn enumerate(
    task: &Task,
    costs: &[Vec<f64>],
    known: &[bool],
    max_states: usize,
    work: &mut usize,
) -> Option<Space> {
    let n_facts = task.facts.len();
    let pattern: Vec<u32> = (0..n_facts as u32).filter(|&f| known[f as usize]).collect();
    // The actions that change a pattern fact, indexed by a pattern fact their precondition needs
    // true (so that a state checks only the actions its true facts can enable).
    let mut by_fact: Vec<Vec<usize>> = vec![Vec::new(); n_facts];
    let mut unindexed: Vec<usize> = Vec::new();
    for (i, a) in task.actions.iter().enumerate() {
        if !a
            .outcomes
            .iter()
            .any(|o| o.effects.iter().any(|e| touches(e, known)))
        {
            continue;
        }
        match trigger(&a.pre, known) {
            Some(f) => by_fact[f as usize].push(i),
            None => unindexed.push(i),
        }
    }
    let mut init = State::empty(n_facts);
    for &f in &pattern {
        init.set(f, task.init.get(f));
    }
    let mut index: HashMap<Vec<u64>, u32, FastBuild> = HashMap::default();
    index.insert(init.words().to_vec(), 0);
    let mut sp = Space {
        states: vec![init],
        goal: Vec::new(),
        act_start: vec![0],
        acts: Vec::new(),
        outs: Vec::new(),
    };
    let mut next = State::empty(n_facts);
    let mut s_i = 0;
    while s_i < sp.states.len() {
        let s = sp.states[s_i].clone();
        let is_goal = eval3(&task.goal, &s, known) != Tri::F;
        sp.goal.push(is_goal);
        if !is_goal {
            let candidates = pattern
                .iter()
                .filter(|&&f| s.get(f))
                .flat_map(|&f| by_fact[f as usize].iter())
                .chain(&unindexed);
            *work = work.checked_sub(1)?;
            for &ai in candidates {
                *work = work.checked_sub(1)?;
                let a = &task.actions[ai];
                if eval3(&a.pre, &s, known) == Tri::F {
                    continue;
                }
                let start = sp.outs.len() as u32;
                let mut moves = false;
                for (o, &c) in a.outcomes.iter().zip(&costs[ai]) {
                    if o.prob <= 0.0 {
                        continue;
                    }
                    next.copy_from_words(s.words());
                    let mut adds: Vec<u32> = Vec::new();
                    for e in o.effects.iter().filter(|e| touches(e, known)) {
                        if eval3(&e.cond, &s, known) == Tri::T {
                            for &d in e.del.iter().filter(|&&d| known[d as usize]) {
                                next.set(d, false);
                            }
                            adds.extend(e.add.iter().filter(|&&f| known[f as usize]));
                        }
                    }
                    for &f in &adds {
                        next.set(f, true);
                    }
                    let id = match index.get(next.words()) {
                        Some(&id) => id,
                        None => {
                            if sp.states.len() >= max_states {
                                return None;
                            }
                            let id = sp.states.len() as u32;
                            index.insert(next.words().to_vec(), id);
                            sp.states.push(next.clone());
                            id
                        }
                    };
                    moves |= id as usize != s_i;
                    sp.outs.push((o.prob, c, id));
                }
                if moves {
                    sp.acts.push((start, sp.outs.len() as u32));
                } else {
                    // A pure self-loop never helps a minimisation with non-negative costs.
                    sp.outs.truncate(start as usize);
                }
            }
        }
        sp.act_start.push(sp.acts.len() as u32);
        s_i += 1;
    }
    Some(sp)
}

/// Optimal abstract values (see the module doc for the two dead-end models).
fn solve(sp: &Space, obj: &Objective, clock: Option<&Clock>) -> Vec<f64> {
    let n = sp.states.len();
    let acts = |s: usize| &sp.acts[sp.act_start[s] as usize..sp.act_start[s + 1] as usize];
    // Lexicographic: the states from which the goal is almost surely reachable (de Alfaro's
    // fixed point: repeatedly keep the states that reach the goal through actions whose every
    // outcome stays in the kept set).
    let mut alive = vec![true; n];
    let cap = obj.penalty().map(|d| (d - obj.goal_value).max(0.0));
    if cap.is_none() {
        let mut preds: Vec<Vec<(u32, u32)>> = vec![Vec::new(); n];
        for s in 0..n {
            for (k, &(a, b)) in acts(s).iter().enumerate() {
                for &(_, _, t) in &sp.outs[a as usize..b as usize] {
                    preds[t as usize].push((s as u32, k as u32));
                }
            }
        }
        loop {
            let safe = |s: usize, k: usize, alive: &[bool]| {
                let (a, b) = acts(s)[k];
                sp.outs[a as usize..b as usize]
                    .iter()
                    .all(|&(_, _, t)| alive[t as usize])
            };
            let mut reach = vec![false; n];
            let mut work: Vec<u32> = (0..n as u32)
                .filter(|&s| sp.goal[s as usize] && alive[s as usize])
                .collect();
            for &g in &work {
                reach[g as usize] = true;
            }
            while let Some(t) = work.pop() {
                for &(s, k) in &preds[t as usize] {
                    if !reach[s as usize]
                        && alive[s as usize]
                        && safe(s as usize, k as usize, &alive)
                    {
                        reach[s as usize] = true;
                        work.push(s);
                    }
                }
            }
            if reach == alive {
                break;
            }
            alive = reach;
        }
    }
    let mut v: Vec<f64> = (0..n)
        .map(|s| if alive[s] { 0.0 } else { f64::INFINITY })
        .collect();
    for _ in 0..PDB_MAX_SWEEPS {
        let mut residual: f64 = 0.0;
        for s in (0..n).rev() {
            if sp.goal[s] || !alive[s] {
                continue;
            }
            let mut best = cap.unwrap_or(f64::INFINITY);
            for &(a, b) in acts(s) {
                let outs = &sp.outs[a as usize..b as usize];
                if cap.is_none() && outs.iter().any(|&(_, _, t)| !alive[t as usize]) {
                    continue;
                }
                let q: f64 = outs.iter().map(|&(p, c, t)| p * (c + v[t as usize])).sum();
                best = best.min(q);
            }
            if best.is_finite() {
                residual = residual.max((best - v[s]) / (1.0 + best.abs()));
                v[s] = best;
            }
        }
        // Relative change; an early stop (the sweep cap, the caller's clock) stays admissible.
        if residual < 1e-12 || clock.is_some_and(|c| c.expired()) {
            break;
        }
    }
    v
}

/// A pattern database for one task and objective (module doc).
#[derive(Clone, Debug)]
pub struct Pdb {
    pattern: Vec<u32>,
    table: HashMap<Vec<u64>, f64, FastBuild>,
    key: RefCell<Vec<u64>>,
}

impl Pdb {
    /// Selects a pattern and solves its projection; None when even the goal's facts give an
    /// abstract space over the budget (or the goal mentions no fact).
    pub fn build(task: &Task, obj: &Objective) -> Option<Self> {
        Self::build_within(task, obj, None)
    }

    /// [`Pdb::build`], its value iteration cut short (still admissible) when `clock` expires, so
    /// that a solve's `--max-seconds` holds. The construction itself is bounded by
    /// [`PDB_MAX_STATES`] and [`PDB_MAX_WORK`].
    pub fn build_within(task: &Task, obj: &Objective, clock: Option<&Clock>) -> Option<Self> {
        let n_facts = task.facts.len();
        let mut known = vec![false; n_facts];
        let mut goal_facts = Vec::new();
        facts_of(&task.goal, &mut goal_facts);
        if goal_facts.is_empty() {
            return None;
        }
        for &f in &goal_facts {
            known[f as usize] = true;
        }
        close(task, &mut known);
        let costs: Vec<Vec<f64>> = task
            .actions
            .iter()
            .map(|a| a.outcomes.iter().map(|o| outcome_cost(obj, o)).collect())
            .collect();
        let mut work = PDB_MAX_WORK;
        let mut space = enumerate(task, &costs, &known, PDB_MAX_STATES, &mut work)?;
        let mut failed: Vec<String> = Vec::new();
        loop {
            // Candidate predicates, in causal order: those the preconditions of the actions that
            // change the pattern mention.
            let mut cands: Vec<&str> = Vec::new();
            let mut buf = Vec::new();
            for a in &task.actions {
                if !a
                    .outcomes
                    .iter()
                    .any(|o| o.effects.iter().any(|e| touches(e, &known)))
                {
                    continue;
                }
                buf.clear();
                facts_of(&a.pre, &mut buf);
                for &f in &buf {
                    if !known[f as usize] {
                        let p = predicate(&task.facts[f as usize]);
                        if !cands.contains(&p) && !failed.iter().any(|x| x == p) {
                            cands.push(p);
                        }
                    }
                }
            }
            let mut grew = false;
            for p in cands {
                let mut trial = known.clone();
                for (f, name) in task.facts.iter().enumerate() {
                    if predicate(name) == p {
                        trial[f] = true;
                    }
                }
                close(task, &mut trial);
                // A predicate may multiply the abstract space by at most PDB_MAX_GROWTH (so that a
                // failing trial costs little against the search it guides).
                let cap = PDB_MAX_STATES.min(PDB_MAX_GROWTH * space.states.len().max(64));
                match enumerate(task, &costs, &trial, cap, &mut work) {
                    Some(sp) => {
                        known = trial;
                        space = sp;
                        grew = true;
                        break;
                    }
                    None => {
                        if work == 0 {
                            break;
                        }
                        failed.push(p.to_string());
                    }
                }
            }
            if !grew || work == 0 {
                break;
            }
        }
        let values = solve(&space, obj, clock);
        let pattern: Vec<u32> = (0..n_facts as u32).filter(|&f| known[f as usize]).collect();
        let mut table: HashMap<Vec<u64>, f64, FastBuild> = HashMap::default();
        let mut key = Vec::new();
        for (s, &v) in space.states.iter().zip(&values) {
            pack(&pattern, s, &mut key);
            table.insert(key.clone(), v);
        }
        Some(Pdb {
            pattern,
            table,
            key: RefCell::new(key),
        })
    }

    /// The pattern's facts.
    pub fn pattern(&self) -> &[u32] {
        &self.pattern
    }

    /// Abstract states in the table.
    pub fn len(&self) -> usize {
        self.table.len()
    }

    /// Whether the table is empty (never, once built).
    pub fn is_empty(&self) -> bool {
        self.table.is_empty()
    }

    /// The abstract optimum of `s`'s projection: a lower bound on its cost (0 for a projection
    /// outside the table, which no state reachable from the initial state has).
    pub fn eval(&self, s: &State) -> f64 {
        let mut key = self.key.borrow_mut();
        pack(&self.pattern, s, &mut key);
        self.table.get(key.as_slice()).copied().unwrap_or(0.0)
    }
}

/// Packs the pattern's facts of `s` into `key`, bit i for `pattern[i]`.
fn pack(pattern: &[u32], s: &State, key: &mut Vec<u64>) {
    key.clear();
    key.resize(pattern.len().div_ceil(64), 0);
    for (i, &f) in pattern.iter().enumerate() {
        if s.get(f) {
            key[i / 64] |= 1 << (i % 64);
        }
    }
}
