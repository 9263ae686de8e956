//! Value iteration over the reachable states: the exact reference solver.
//!
//! Gauss-Seidel sweeps (states in reverse breadth-first order, so values flow back from the goal)
//! until the largest change is below `epsilon` (relative to the value's magnitude).
//!
//! **Lexicographic dead ends** (default), after Kolobov, Mausam & Weld (UAI 2012):
//! 1. MaxProb. First exactly, by graph analysis, the states with P* = 1 (almost-sure
//!    reachability, `almost_sure`); on the others P*(s) = max_a sum_t T(s,a,t) P*(t) is iterated
//!    from P = 0, which converges to the least fixed point, i.e. the true maximal goal probability
//!    (zero-reward cycles cannot inflate it). States that cannot reach the goal keep exactly
//!    P* = 0.
//! 2. The MaxProb-greedy actions A*(s): where P* = 1, exactly the actions whose successors all
//!    have P* = 1; elsewhere {a : Q_P(s,a) >= P*(s) - 1e-9}.
//! 3. On the states with P* > 0, the criterion is optimised over A* in the MDP *conditioned on
//!    reaching the goal* (a Doob h-transform with h = P*): T'(s,a,t) = T(s,a,t) P*(t) / Q_P(s,a).
//!    A policy over A* that reaches the goal with probability 1 in this MDP is exactly one that
//!    attains P* in the original, and its value there is E[cost | goal reached]. Policies that loop
//!    forever among A* actions are improper in the conditioned MDP and cost +inf there, unless the loop
//!    costs nothing. With zero-cost transitions the iteration starts from an upper bound (the
//!    value of a proper policy), from which it converges to the optimum over proper policies
//!    (Bertsekas & Yu 2016); see also step 4.
//! 4. Policy extraction guarding against zero-cost cycles: among the actions within tolerance of the
//!    optimal Q, a state is only given an action that has (conditioned) positive probability of
//!    moving to a state that already has its action, growing outwards from the goal. Every state so
//!    gets an optimal action from which the goal stays reachable, hence the policy is proper.
//!
//! **Penalty dead ends**: V(s) = min(D, min_a Q(s,a)); a state whose best Q exceeds D gives up (no
//! action). Extraction as in step 4, with give-up states counting as terminal.
//!
//! **Memory** (issue 14). Besides the store and the value table, a solve holds per region state
//! its id in the region (4 bytes), its place in the component order (4 bytes and one bit) and
//! the extraction's flag (1 byte per store state). The components' search (Tarjan: 9 bytes per
//! region state, and the 4-byte location map) runs before the value table grows to the store;
//! the store's interning table is released for the solve (value iteration only uses ids; the
//! next lookup rebuilds it); the penalty model stores no candidate list (every action is one,
//! with weight 1); and a single near-optimal candidate, the common case, is kept in the state's
//! `act` slot until the extraction decides it ([`Ties`]). The lexicographic model adds the
//! almost-sure analysis (also run before the value table grows; its answer is one byte per
//! region state) and the candidate lists of the states with 0 < P* < 1 (those of the sure states
//! are found again at each use); tie-breaking, where two near-optimal candidates remain, its
//! location map and two values per region state.

use tandem_ppddl::Task;

use crate::error::MdpError;
use crate::limits::Limit;
use crate::objective::{Criterion, DeadEnds, Objective};
use crate::solver::{SolveStats, Solver};
use crate::store::{StateId, StateStore};
use crate::values::{NO_ACTION, Values};

/// Convergence threshold of the MaxProb iteration (absolute).
pub const P_EPSILON: f64 = 1e-12;
/// Slack for MaxProb-greedy actions.
pub const P_GREEDY_TOL: f64 = 1e-9;

/// How far above a state's value an action's Q may be and still count as optimal (relative:
/// 1e-6 (1 + |v|)): value iteration's near-optimal candidates, among which the tie-break decides,
/// and LRTDP's test for giving up in the penalty model.
pub(crate) fn near_optimal_tolerance(v: f64) -> f64 {
    1e-6 * (1.0 + v.abs())
}

/// Value iteration (Gauss-Seidel) over all states reachable from the start.
#[derive(Clone, Debug)]
pub struct ValueIteration {
    obj: Objective,
    values: Values,
    /// Convergence threshold: stop when every change is below `epsilon * (1 + |v|)`.
    pub epsilon: f64,
    /// Sweep cap of each iteration; hitting it is [`MdpError::Limit`] with the residual.
    pub max_sweeps: usize,
}

impl ValueIteration {
    /// Value iteration for `criterion` with `dead_ends` on `task`.
    pub fn new(task: &Task, criterion: Criterion, dead_ends: DeadEnds) -> Result<Self, MdpError> {
        Ok(Self::with_objective(Objective::new(
            task, criterion, dead_ends,
        )?))
    }

    /// Value iteration for a prepared objective.
    pub fn with_objective(obj: Objective) -> Self {
        ValueIteration {
            obj,
            values: Values::default(),
            epsilon: 1e-12,
            max_sweeps: 1_000_000,
        }
    }

    /// Mutable access to the value table (used by LRTDP when it falls back to value iteration).
    pub(crate) fn values_mut(&mut self) -> &mut Values {
        &mut self.values
    }
}

/// The Bellman value of one action with its self-loop solved for: `q` holds the weighted terms
/// of every transition (self-loops contribute their cost only), `w_self` the weight of the
/// self-loops and `w_other` that of the rest. x = q + w_self x gives x = q / (1 - w_self), with
/// 1 - w_self taken as `w_other` (exact for loops of probability near 1). The fixed points of
/// the Bellman operator are unchanged, and a retry action of success probability p is valued in
/// one backup instead of ~1/p sweeps. An action that never leaves the state is worth +inf.
#[inline]
pub(crate) fn solve_self_loop(q: f64, w_self: f64, w_other: f64) -> f64 {
    if w_self <= 0.0 {
        q
    } else if w_other <= 0.0 {
        f64::INFINITY
    } else {
        q / w_other
    }
}

/// [`MdpError::Limit`] for a sweep cap.
pub(crate) fn sweep_limit(max_sweeps: usize, during: &str, residual: f64) -> MdpError {
    MdpError::Limit {
        limit: Limit::Sweeps,
        value: format!("{max_sweeps} sweeps"),
        during: during.to_string(),
        residual: Some(residual),
    }
}

/// Per region state: the candidate actions (entry index into `store.actions(s)`, and the MaxProb
/// Q-value used for conditioning). In the penalty model every action is a candidate with weight
/// 1, and nothing is stored ([`Cands::All`]). In the lexicographic model: none where P* = 0;
/// where P* = 1, the actions whose successors all have P* = 1 (Q_P = 1); elsewhere those with
/// Q_P >= P* - [`P_GREEDY_TOL`]. Either listed for every region state ([`Cands::Lists`]), or, to
/// save memory, listed only where 0 < P* < 1 and found from the goal probabilities where P* = 1
/// ([`Cands::Greedy`]: `at` holds the listed region indices, ascending).
#[derive(Clone, Debug)]
enum Cands {
    All,
    Lists(Segs),
    Greedy { at: Vec<u32>, lists: Segs },
}

/// Whether every successor of action entry `a` has goal probability 1 in `p`.
#[inline]
fn all_sure(store: &StateStore, p: &[f64], a: &crate::store::ActionEntry) -> bool {
    store
        .transitions(a)
        .iter()
        .all(|t| p[t.next as usize] == 1.0)
}

impl Cands {
    /// The candidates of region state `i` (store state `s`); `p` holds the goal probabilities.
    #[inline]
    fn get<'a>(
        &'a self,
        store: &'a StateStore,
        p: &'a [f64],
        i: usize,
        s: StateId,
    ) -> CandIter<'a> {
        match self {
            Cands::All => CandIter::All(0..store.actions(s).len()),
            Cands::Lists(l) => CandIter::List(l[i].iter()),
            Cands::Greedy { at, lists } => match p[s as usize] {
                1.0 => CandIter::Sure { store, p, s, k: 0 },
                x if x <= 0.0 => CandIter::List([].iter()),
                _ => {
                    let j = at
                        .binary_search(&(i as u32))
                        .expect("an unsure state is listed");
                    CandIter::List(lists[j].iter())
                }
            },
        }
    }

    /// Whether region state `i` has no candidate.
    #[inline]
    fn is_empty(&self, store: &StateStore, p: &[f64], i: usize, s: StateId) -> bool {
        self.get(store, p, i, s).next().is_none()
    }
}

/// Iterator over [`Cands::get`].
enum CandIter<'a> {
    All(std::ops::Range<usize>),
    List(std::slice::Iter<'a, (usize, f64)>),
    /// The entries of `s` from `k` on whose successors are all sure.
    Sure {
        store: &'a StateStore,
        p: &'a [f64],
        s: StateId,
        k: usize,
    },
}

impl Iterator for CandIter<'_> {
    type Item = (usize, f64);
    #[inline]
    fn next(&mut self) -> Option<(usize, f64)> {
        match self {
            CandIter::All(r) => r.next().map(|k| (k, 1.0)),
            CandIter::List(l) => l.next().copied(),
            CandIter::Sure { store, p, s, k } => {
                let acts = store.actions(*s);
                while *k < acts.len() {
                    let j = *k;
                    *k += 1;
                    if all_sure(store, p, &acts.at(j)) {
                        return Some((j, 1.0));
                    }
                }
                None
            }
        }
    }
}

/// Marker in a region state's `act` slot: its near-optimal candidates are in [`Ties`].
const TIED: u32 = u32::MAX - 1;

/// The near-optimal candidates of the region states, (entry index, Q) sorted by the extraction's
/// order. Until the extraction decides a region state's action, its `act` slot (which holds
/// nothing meaningful before) codes the list: [`NO_ACTION`] for none, an entry index for a single
/// candidate (the common case: nothing else is stored), [`TIED`] for two or more, listed here by
/// region index (ascending) with their lists.
#[derive(Clone, Debug, Default)]
struct Ties {
    at: Vec<u32>,
    lists: Segs,
}

/// A list of [`Ties`] (a single candidate's Q is not kept: `NaN`).
enum Best<'a> {
    One([(usize, f64); 1]),
    Many(&'a [(usize, f64)]),
}

impl Best<'_> {
    fn as_slice(&self) -> &[(usize, f64)] {
        match self {
            Best::One(a) => a,
            Best::Many(m) => m,
        }
    }
}

impl Ties {
    /// Records the list of region state `i` (states in ascending order) and returns its code.
    fn push(&mut self, i: usize, list: &[(usize, f64)]) -> u32 {
        match list {
            [] => NO_ACTION,
            [(k, _)] => *k as u32,
            _ => {
                self.at.push(i as u32);
                self.lists.push(list.iter().copied());
                TIED
            }
        }
    }

    /// The list of region state `i` whose `act` slot holds `code`.
    fn of(&self, code: u32, i: usize) -> Best<'_> {
        match code {
            NO_ACTION => Best::Many(&[]),
            TIED => {
                let j = self
                    .at
                    .binary_search(&(i as u32))
                    .expect("a tied state is listed");
                Best::Many(&self.lists[j])
            }
            k => Best::One([(k as usize, f64::NAN)]),
        }
    }
}

/// Per region state, a list of (action entry index, value) pairs; all lists in one flat array, so
/// that no state owns an allocation (issue 14: value iteration's memory per state).
#[derive(Clone, Debug, Default)]
pub(crate) struct Segs {
    /// Start of each list in `data` (fits: the lists hold distinct action entries of the store,
    /// whose successor ids are indexed by `u32`).
    start: Vec<u32>,
    len: Vec<u32>,
    data: Vec<(usize, f64)>,
}

impl Segs {
    fn with_capacity(n: usize) -> Self {
        Segs {
            start: Vec::with_capacity(n),
            len: Vec::with_capacity(n),
            data: Vec::new(),
        }
    }

    /// Appends the list of the next state.
    fn push(&mut self, items: impl IntoIterator<Item = (usize, f64)>) {
        let s = self.data.len();
        self.data.extend(items);
        self.start.push(s as u32);
        self.len.push((self.data.len() - s) as u32);
    }

    /// Keeps the first `n` pairs of list `i`.
    fn truncate(&mut self, i: usize, n: usize) {
        self.len[i] = self.len[i].min(n as u32);
    }

    /// Keeps the pairs of list `i` for which `keep` is true (in order).
    fn retain_by(&mut self, i: usize, keep: &[bool]) {
        let mut w = 0;
        let (s, n) = (self.start[i] as usize, self.len[i] as usize);
        for (r, &k) in keep.iter().enumerate().take(n) {
            if k {
                self.data[s + w] = self.data[s + r];
                w += 1;
            }
        }
        self.truncate(i, w);
    }
}

impl std::ops::Index<usize> for Segs {
    type Output = [(usize, f64)];
    #[inline]
    fn index(&self, i: usize) -> &[(usize, f64)] {
        let s = self.start[i] as usize;
        &self.data[s..s + self.len[i] as usize]
    }
}

impl std::ops::IndexMut<usize> for Segs {
    #[inline]
    fn index_mut(&mut self, i: usize) -> &mut [(usize, f64)] {
        let s = self.start[i] as usize;
        &mut self.data[s..s + self.len[i] as usize]
    }
}

impl Solver for ValueIteration {
    fn name(&self) -> &'static str {
        "vi"
    }

    fn objective(&self) -> &Objective {
        &self.obj
    }

    fn values(&self) -> &Values {
        &self.values
    }

    fn solve(
        &mut self,
        task: &Task,
        store: &mut StateStore,
        from: StateId,
    ) -> Result<SolveStats, MdpError> {
        let vals = &mut self.values;
        vals.grow(store.len());
        if vals.is_solved(from) {
            return Ok(SolveStats {
                states_expanded: store.expanded_count(),
                ..Default::default()
            });
        }
        let solved = vals.solved.clone();
        let mut region = store.explore(task, from, |s| {
            solved.get(s as usize).copied().unwrap_or(false)
        })?;
        drop(solved);
        // The region (reverse breadth-first order, without goals and solved states) in place of
        // the explored order; goals reached are marked below.
        region.reverse();
        // The goals reached, as a bitset (1 bit per store state instead of 4 bytes per goal).
        let mut goals = vec![0u64; store.len().div_ceil(64)];
        region.retain(|&s| {
            if vals.is_solved(s) {
                return false;
            }
            if store.is_goal(s) {
                goals[s as usize / 64] |= 1 << (s % 64);
                return false;
            }
            true
        });
        region.shrink_to_fit();
        // Memory (issue 14): the sweeps only use ids, so the interning table is released (rebuilt
        // at the next lookup), and the components are found before the value table grows to the
        // store, so that their scratch arrays and the table are never held together.
        store.release_index();
        let loc = region_loc(store, &region);
        let comps = components(store, &region, &loc);
        // Step 1a too, before the table grows: outside the region, P = 1 on the goals and on
        // the solved states of P = 1.
        let sure = self.obj.penalty().is_none().then(|| {
            let out_sure =
                |t: StateId| store.is_goal(t) || (vals.is_solved(t) && vals.p[t as usize] == 1.0);
            almost_sure_in(store, &out_sure, &region, &loc, &comps)
        });
        drop(loc);
        vals.grow(store.len());
        for (w, &bits) in goals.iter().enumerate() {
            let mut bits = bits;
            while bits != 0 {
                let i = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                vals.v[i] = self.obj.goal_value;
                vals.p[i] = 1.0;
                vals.act[i] = NO_ACTION;
                vals.solved[i] = true;
                vals.known[i] = true;
            }
        }
        drop(goals);
        let sweeps = solve_planned(
            &self.obj,
            self.epsilon,
            self.max_sweeps,
            store,
            vals,
            &region,
            false,
            sure,
            comps,
            true,
        )?;
        Ok(SolveStats {
            states_expanded: store.expanded_count(),
            states_solved: region.len(),
            iterations: sweeps,
            fallback: None,
            pattern_database: None,
        })
    }
}

/// The component-wise iterations read the clock once per this many state backups.
const CLOCK_EVERY: usize = 1 << 16;

/// Marker for "not in the region" in the per-store-state location map.
const OUT: u32 = u32::MAX;

/// The strongly connected components of the transition graph restricted to `region` (edges: every
/// transition of every action of a region state to a region state; `loc` maps a store state to its
/// index in `region`, or [`OUT`]), by Tarjan's algorithm (Tarjan, "Depth-first search and linear
/// graph algorithms", SIAM J. Comput. 1972), iteratively. Returns the region indices grouped by
/// component, each group sorted (region order), with the group ends as a bitset ([`Comps`]).
/// Tarjan emits a component
/// only after every component it can reach, so the groups are in reverse topological order: the
/// order in which values flow back from the goal (topological value iteration, Dai, Mausam, Weld &
/// Goldsmith, JAIR 2011).
pub(crate) fn components(store: &StateStore, region: &[StateId], loc: &[u32]) -> Comps {
    const UNSEEN: u32 = u32::MAX;
    let m = region.len();
    let mut index = vec![UNSEEN; m];
    let mut low = vec![0u32; m];
    let mut on_stack = vec![false; m];
    let mut stack: Vec<u32> = Vec::new();
    // DFS frames: (region index, cursor into its successor slice).
    let mut call: Vec<(u32, u32)> = Vec::new();
    let mut order: Vec<u32> = Vec::with_capacity(m);
    let mut ends = vec![0u64; m.div_ceil(64)];
    let mut counter = 0u32;
    for root in 0..m {
        if index[root] != UNSEEN {
            continue;
        }
        index[root] = counter;
        low[root] = counter;
        counter += 1;
        stack.push(root as u32);
        on_stack[root] = true;
        call.push((root as u32, 0));
        while let Some(&mut (v, ref mut cur)) = call.last_mut() {
            let succ = store.successor_slice(region[v as usize]);
            if (*cur as usize) < succ.len() {
                let t = succ[*cur as usize];
                *cur += 1;
                let w = loc[t as usize];
                if w == OUT {
                    continue;
                }
                let wi = w as usize;
                if index[wi] == UNSEEN {
                    index[wi] = counter;
                    low[wi] = counter;
                    counter += 1;
                    stack.push(w);
                    on_stack[wi] = true;
                    call.push((w, 0));
                } else if on_stack[wi] {
                    low[v as usize] = low[v as usize].min(index[wi]);
                }
                continue;
            }
            call.pop();
            let vi = v as usize;
            if low[vi] == index[vi] {
                let first = order.len();
                while let Some(x) = stack.pop() {
                    on_stack[x as usize] = false;
                    order.push(x);
                    if x == v {
                        break;
                    }
                }
                order[first..].sort_unstable();
                let last = order.len() - 1;
                ends[last / 64] |= 1 << (last % 64);
            }
            if let Some(&(p, _)) = call.last() {
                low[p as usize] = low[p as usize].min(low[vi]);
            }
        }
    }
    Comps { order, ends }
}

/// Strongly connected components of a region ([`components`]): the region indices grouped by
/// component, in reverse topological order, and one bit per position marking the last member of
/// each group (a bit instead of a 4-byte boundary per component: in acyclic regions every state
/// is a component of its own).
#[derive(Clone, Debug, Default)]
pub(crate) struct Comps {
    order: Vec<u32>,
    ends: Vec<u64>,
}

impl Comps {
    /// The groups, in order.
    pub(crate) fn groups(&self) -> CompIter<'_> {
        CompIter { c: self, at: 0 }
    }

    /// Number of groups.
    #[cfg(test)]
    pub(crate) fn count(&self) -> usize {
        self.ends.iter().map(|w| w.count_ones() as usize).sum()
    }
}

/// Iterator over the groups of [`Comps`].
pub(crate) struct CompIter<'a> {
    c: &'a Comps,
    at: usize,
}

impl<'a> Iterator for CompIter<'a> {
    type Item = &'a [u32];
    fn next(&mut self) -> Option<&'a [u32]> {
        let lo = self.at;
        if lo >= self.c.order.len() {
            return None;
        }
        // The next set bit at or after `lo`.
        let mut w = lo / 64;
        let mut bits = self.c.ends[w] & (u64::MAX << (lo % 64));
        while bits == 0 {
            w += 1;
            bits = self.c.ends[w];
        }
        let hi = w * 64 + bits.trailing_zeros() as usize + 1;
        self.at = hi;
        Some(&self.c.order[lo..hi])
    }
}

/// The states of `region` from which the goal can be reached with probability 1, by the classic
/// graph fixed point (de Alfaro 1997; Baier & Katoen, "Principles of Model Checking", alg. 45):
/// X = region; repeat { keep the states of X that can reach the goal (or a solved state with
/// P = 1) with positive probability using only actions whose successors all stay in X (or are
/// sure) } until X is stable. Successors outside `region` must be solved (their `p` is final).
/// The fixed point is computed one strongly connected component at a time, in reverse
/// topological order ([`components`]): a state's answer depends only on what it can reach, so the
/// components it reaches are settled before it.
pub(crate) fn almost_sure(store: &StateStore, vals: &Values, region: &[StateId]) -> Vec<bool> {
    let loc = region_loc(store, region);
    let comps = components(store, region, &loc);
    almost_sure_in(store, &|t| vals.p[t as usize] == 1.0, region, &loc, &comps)
}

/// The location map of `region`: per store state, its index in `region` or [`OUT`].
fn region_loc(store: &StateStore, region: &[StateId]) -> Vec<u32> {
    let mut loc = vec![OUT; store.len()];
    for (i, &s) in region.iter().enumerate() {
        loc[s as usize] = i as u32;
    }
    loc
}

/// [`almost_sure`] with the location map and components given; `out_sure` says whether a state
/// outside the region (solved, or a goal) has P = 1.
fn almost_sure_in(
    store: &StateStore,
    out_sure: &dyn Fn(StateId) -> bool,
    region: &[StateId],
    loc: &[u32],
    comps: &Comps,
) -> Vec<bool> {
    // Per region state: 0 not yet settled (or not in X), 1 in X / reached, settled answers in
    // `sure`; `comp` says which component a region state belongs to.
    let mut comp = vec![0u32; region.len()];
    for (c, members) in comps.groups().enumerate() {
        for &i in members {
            comp[i as usize] = c as u32;
        }
    }
    let mut sure = vec![false; region.len()];
    let mut in_x = vec![false; region.len()];
    let mut reach = vec![false; region.len()];
    for (c, members) in comps.groups().enumerate() {
        for &i in members {
            in_x[i as usize] = true;
        }
        loop {
            // Inside the component: in X; before it (settled): sure; outside the region: P = 1.
            let good = |t: StateId, in_x: &[bool], sure: &[bool]| -> bool {
                match loc[t as usize] {
                    OUT => out_sure(t),
                    j if comp[j as usize] == c as u32 => in_x[j as usize],
                    j => sure[j as usize],
                }
            };
            let target = |t: StateId, sure: &[bool], reach: &[bool]| -> bool {
                match loc[t as usize] {
                    OUT => out_sure(t),
                    j if comp[j as usize] == c as u32 => reach[j as usize],
                    j => sure[j as usize],
                }
            };
            // Backward reachability by repeated passes (members in reverse BFS order, so few
            // passes are needed).
            for &i in members {
                reach[i as usize] = false;
            }
            let mut changed = true;
            while changed {
                changed = false;
                for &i in members {
                    let i = i as usize;
                    if reach[i] || !in_x[i] {
                        continue;
                    }
                    let s = region[i];
                    let ok = store.actions(s).iter().any(|a| {
                        let ts = store.transitions(&a);
                        ts.iter().all(|t| good(t.next, &in_x, &sure))
                            && ts.iter().any(|t| target(t.next, &sure, &reach))
                    });
                    if ok {
                        reach[i] = true;
                        changed = true;
                    }
                }
            }
            let stable = members
                .iter()
                .all(|&i| reach[i as usize] == in_x[i as usize]);
            for &i in members {
                in_x[i as usize] = reach[i as usize];
            }
            if stable {
                for &i in members {
                    sure[i as usize] = in_x[i as usize];
                }
                break;
            }
        }
    }
    sure
}

/// Sets `v` on `region` to an upper bound of the optimal value over proper policies.
#[allow(clippy::too_many_arguments)]
fn init_from_above(
    obj: &Objective,
    penalty: Option<f64>,
    store: &StateStore,
    vals: &mut Values,
    region: &[StateId],
    cands: &Cands,
    q_of: &dyn Fn(&Values, StateId, usize, f64) -> f64,
    max_sweeps: usize,
) {
    if let Some(d) = penalty {
        for &s in region {
            vals.v[s as usize] = d;
        }
        return;
    }
    let _ = obj;
    let n = store.len();
    let mut done = vec![false; n];
    let mut in_region = vec![false; n];
    for &s in region {
        in_region[s as usize] = true;
    }
    for (s, d) in done.iter_mut().enumerate() {
        *d = !in_region[s] && vals.is_solved(s as StateId) && vals.p[s] > 0.0;
    }
    // The picked candidate per state (its index in the state's list; u32::MAX: none yet).
    let mut pick: Vec<u32> = vec![u32::MAX; region.len()];
    let mut changed = true;
    while changed {
        changed = false;
        for (i, &s) in region.iter().enumerate() {
            if pick[i] != u32::MAX || cands.is_empty(store, &vals.p, i, s) {
                continue;
            }
            for (j, (k, _)) in cands.get(store, &vals.p, i, s).enumerate() {
                let a = store.actions(s).at(k);
                if store
                    .transitions(&a)
                    .iter()
                    .any(|t| t.next != s && done[t.next as usize] && vals.p[t.next as usize] > 0.0)
                {
                    pick[i] = j as u32;
                    done[s as usize] = true;
                    changed = true;
                    break;
                }
            }
        }
    }
    for _ in 0..max_sweeps {
        let mut res: f64 = 0.0;
        for (i, &s) in region.iter().enumerate() {
            if let Some((k, qp)) = cands.get(store, &vals.p, i, s).nth(pick[i] as usize) {
                let q = q_of(vals, s, k, qp);
                res = res.max((q - vals.v[s as usize]).abs() / (1.0 + q.abs()));
                vals.v[s as usize] = q;
            }
        }
        if res < 1e-12 {
            break;
        }
    }
}

/// Solves the unsolved, non-goal states `region` (all their successors are in `region` or solved),
/// in place in `vals`; marks them solved. Returns the number of sweeps.
///
/// With `warm`, the criterion's iteration starts from the finite values the region states already
/// hold instead of 0. Only without zero-cost transitions: every action then costs something, so
/// every policy that never reaches the goal costs +inf (in the conditioned MDP), the Bellman
/// operator has a unique fixed point and value iteration converges to it from any start
/// (Bertsekas & Tsitsiklis, "An analysis of stochastic shortest path problems", 1991). Used by
/// LRTDP's envelope search, whose successive envelopes change little.
pub(crate) fn solve_region(
    obj: &Objective,
    epsilon: f64,
    max_sweeps: usize,
    store: &StateStore,
    vals: &mut Values,
    region: &[StateId],
    warm: bool,
) -> Result<usize, MdpError> {
    // The strongly connected components of the region, in reverse topological order: every
    // iteration below runs one component at a time (topological value iteration).
    let loc = region_loc(store, region);
    let comps = components(store, region, &loc);
    let sure = obj
        .penalty()
        .is_none()
        .then(|| almost_sure_in(store, &|t| vals.p[t as usize] == 1.0, region, &loc, &comps));
    drop(loc);
    solve_planned(
        obj, epsilon, max_sweeps, store, vals, region, warm, sure, comps, false,
    )
}

/// [`solve_region`] with the components of the region given, and in the lexicographic model the
/// states of P* = 1 ([`almost_sure`], step 1a; found here if `None`).
/// With `lean`, the lexicographic candidates of the sure states are not stored but found again at
/// each use ([`Cands::Greedy`]; value iteration over the whole reachable space, where memory
/// matters more than the extra pass over their successors).
#[allow(clippy::too_many_arguments)]
fn solve_planned(
    obj: &Objective,
    epsilon: f64,
    max_sweeps: usize,
    store: &StateStore,
    vals: &mut Values,
    region: &[StateId],
    warm: bool,
    sure: Option<Vec<bool>>,
    comps: Comps,
    lean: bool,
) -> Result<usize, MdpError> {
    let warm = warm && !obj.has_zero_cost && !obj.has_negative_cost;
    let mut sweeps = 0;
    let mut cands = Cands::All;
    match obj.dead_ends {
        DeadEnds::Lexicographic => {
            let mut lists = Segs::with_capacity(if lean { 0 } else { region.len() });
            // 1a. Exactly, by graph analysis: the states from which the goal can be reached
            // with probability 1 (P* = 1).
            let sure = sure.unwrap_or_else(|| {
                let loc = region_loc(store, region);
                almost_sure_in(store, &|t| vals.p[t as usize] == 1.0, region, &loc, &comps)
            });
            // 1b. MaxProb from below on the rest, with the sure states fixed at 1, one strongly
            // connected component at a time in reverse topological order (topological value
            // iteration): each component iterates until its own change is below `P_EPSILON`,
            // with the components it reaches already converged.
            for (i, &s) in region.iter().enumerate() {
                vals.p[s as usize] = if sure[i] { 1.0 } else { 0.0 };
            }
            let mut unsure: Vec<StateId> = Vec::new();
            let mut work = 0usize;
            for members in comps.groups() {
                unsure.clear();
                unsure.extend(
                    members
                        .iter()
                        .filter(|&&i| !sure[i as usize])
                        .map(|&i| region[i as usize]),
                );
                let mut csweeps = 0;
                while !unsure.is_empty() {
                    let mut res: f64 = 0.0;
                    for &s in &unsure {
                        let mut best: f64 = 0.0;
                        for a in store.actions(s) {
                            let q: f64 = store
                                .transitions(&a)
                                .iter()
                                .map(|t| t.prob * vals.p[t.next as usize])
                                .sum();
                            best = best.max(q);
                        }
                        // Not sure, so below 1 (rounding could otherwise reach it).
                        let best = best.min(1.0 - f64::EPSILON);
                        res = res.max((best - vals.p[s as usize]).abs());
                        vals.p[s as usize] = best;
                    }
                    csweeps += 1;
                    if res < P_EPSILON {
                        break;
                    }
                    if csweeps >= max_sweeps {
                        return Err(sweep_limit(
                            max_sweeps,
                            "value iteration (goal probabilities)",
                            res,
                        ));
                    }
                    // The clock is read once per 2^16 state backups (components are small).
                    work += unsure.len();
                    if work >= CLOCK_EVERY {
                        work = 0;
                        store
                            .clock()
                            .check("value iteration (goal probabilities)", Some(res))?;
                    }
                }
                sweeps = sweeps.max(csweeps);
            }
            // 2. MaxProb-greedy actions.
            let mut at: Vec<u32> = Vec::new();
            for (i, &s) in region.iter().enumerate() {
                let ps = vals.p[s as usize];
                if ps <= 0.0 {
                    if !lean {
                        lists.push(std::iter::empty());
                    }
                } else if ps == 1.0 {
                    // Sure state: exactly the actions whose successors are all sure.
                    if !lean {
                        lists.push(
                            store
                                .actions(s)
                                .iter()
                                .enumerate()
                                .filter(|(_, a)| all_sure(store, &vals.p, a))
                                .map(|(k, _)| (k, 1.0)),
                        );
                    }
                } else {
                    if lean {
                        at.push(i as u32);
                    }
                    lists.push(store.actions(s).iter().enumerate().filter_map(|(k, a)| {
                        let q: f64 = store
                            .transitions(&a)
                            .iter()
                            .map(|t| t.prob * vals.p[t.next as usize])
                            .sum();
                        (q > 0.0 && q >= ps - P_GREEDY_TOL).then_some((k, q))
                    }));
                }
            }
            cands = if lean {
                Cands::Greedy { at, lists }
            } else {
                Cands::Lists(lists)
            };
        }
        // Every action, with conditioning weight 1: nothing stored.
        DeadEnds::Penalty(_) => {}
    }
    let penalty = obj.penalty();
    let lex = penalty.is_none();
    // 3. The criterion on the (conditioned) MDP.
    // Conditioned weight of a transition.
    let weight = |vals: &Values, t: &crate::store::Transition, qp: f64| -> f64 {
        if lex {
            let pt = vals.p[t.next as usize];
            if pt <= 0.0 { 0.0 } else { t.prob * pt / qp }
        } else {
            t.prob
        }
    };
    // Q with the self-loop solved for (`solve_self_loop`); `step` is the cost of a transition.
    let q_with = |vals: &Values,
                  x: &dyn Fn(StateId) -> f64,
                  step: &dyn Fn(&crate::store::Transition) -> f64,
                  s: StateId,
                  k: usize,
                  qp: f64|
     -> f64 {
        let a = store.actions(s).at(k);
        let (mut q, mut ws, mut wo) = (0.0, 0.0, 0.0);
        for t in store.transitions(&a) {
            let w = weight(vals, &t, qp);
            if w <= 0.0 {
                continue;
            }
            if t.next == s {
                ws += w;
                q += w * step(&t);
            } else {
                wo += w;
                q += w * (step(&t) + x(t.next));
            }
        }
        solve_self_loop(q, ws, wo)
    };
    let q_of = |vals: &Values, s: StateId, k: usize, qp: f64| -> f64 {
        q_with(vals, &|n| vals.v[n as usize], &|t| obj.cost(t), s, k, qp)
    };
    for (i, &s) in region.iter().enumerate() {
        let old = vals.v[s as usize];
        vals.v[s as usize] = if cands.is_empty(store, &vals.p, i, s) {
            penalty.unwrap_or(f64::INFINITY)
        } else if warm && old.is_finite() {
            old
        } else {
            0.0
        };
    }
    if obj.has_zero_cost {
        // Zero-cost cycles give the Bellman operator spurious fixed points below the optimal
        // value over proper policies; value iteration started *above* it converges to it
        // (Bertsekas & Yu, "Stochastic shortest path problems under weak conditions", 2016).
        // Upper bound: D in the penalty model; else the value of a proper policy that always
        // moves one layer closer to the goal.
        init_from_above(obj, penalty, store, vals, region, &cands, &q_of, max_sweeps);
    }
    let mut vsweeps = 0;
    let mut work = 0usize;
    for members in comps.groups() {
        let mut csweeps = 0;
        loop {
            let mut res: f64 = 0.0;
            for &i in members {
                let i = i as usize;
                let s = region[i];
                if cands.is_empty(store, &vals.p, i, s) {
                    continue;
                }
                let mut best = f64::INFINITY;
                for (k, qp) in cands.get(store, &vals.p, i, s) {
                    best = best.min(q_of(vals, s, k, qp));
                }
                if let Some(d) = penalty {
                    best = best.min(d);
                }
                let old = vals.v[s as usize];
                res = res.max((best - old).abs() / (1.0 + best.abs()));
                vals.v[s as usize] = best;
                if best.abs() > 1e13 {
                    return Err(MdpError::NoConvergence {
                        sweeps: csweeps,
                        residual: res,
                        why: "values diverge: the criterion is unbounded (a cycle with positive reward?)",
                    });
                }
            }
            csweeps += 1;
            if res < epsilon {
                break;
            }
            if csweeps >= max_sweeps {
                return Err(sweep_limit(max_sweeps, "value iteration", res));
            }
            work += members.len();
            if work >= CLOCK_EVERY {
                work = 0;
                store.clock().check("value iteration", Some(res))?;
            }
        }
        vsweeps = vsweeps.max(csweeps);
    }
    sweeps += vsweeps;
    // 4. Proper policy extraction among the near-optimal actions.
    // The components are only needed below by the warm-started tie-breaking.
    let blocks = if warm {
        Some(comps)
    } else {
        drop(comps);
        None
    };
    let n = store.len();
    // Region states are unsolved; outside the region, solved states are final.
    let mut done = vec![false; n];
    for (s, d) in done.iter_mut().enumerate() {
        *d = vals.is_solved(s as StateId) && (vals.p[s] > 0.0 || penalty.is_some());
    }
    // The near-optimal candidates of each region state, sorted by Q ([`Ties`]: one candidate is
    // kept in the state's `act` slot until the extraction below decides it).
    let mut best_cands = Ties::default();
    let mut bc: Vec<(usize, f64)> = Vec::new();
    for (i, &s) in region.iter().enumerate() {
        let si = s as usize;
        let vs = vals.v[si];
        let tol = near_optimal_tolerance(vs);
        bc.clear();
        bc.extend(
            cands
                .get(store, &vals.p, i, s)
                .map(|(k, qp)| (k, q_of(vals, s, k, qp), qp))
                .filter(|&(_, q, _)| q <= vs + tol)
                .map(|(k, q, _)| (k, q)),
        );
        bc.sort_by(|a, b| a.1.total_cmp(&b.1));
        vals.act[si] = best_cands.push(i, &bc);
        if bc.is_empty() {
            // lexicographic: P* = 0 (no goal reachable); penalty: giving up is best.
            done[si] = true;
        }
    }
    // With unit costs the lexicographic model's value *is* the expected number of steps given the
    // goal, so the expected-steps ordering of `tie_break` only sorts equal keys by rounding noise;
    // the warm-started solves (LRTDP's envelope search, which solves often) skip it.
    // Warm (the envelope search): the expected steps one component at a time; otherwise the
    // region as one block, as value iteration has always broken its ties.
    if !(warm && lex && obj.unit_cost) {
        tie_break(
            obj,
            store,
            vals,
            region,
            &cands,
            &mut best_cands,
            max_sweeps,
            &q_with,
            blocks.as_ref(),
        )?;
    }
    drop(blocks);
    drop(cands);
    let mut changed = true;
    while changed {
        changed = false;
        for (i, &s) in region.iter().enumerate() {
            let si = s as usize;
            if done[si] {
                continue;
            }
            let mut pick = None;
            for &(k, _) in best_cands.of(vals.act[si], i).as_slice() {
                let a = store.actions(s).at(k);
                let progress = store.transitions(&a).iter().any(|t| {
                    t.next != s && done[t.next as usize] && (!lex || vals.p[t.next as usize] > 0.0)
                });
                if progress {
                    pick = Some(a.action);
                    break;
                }
            }
            if let Some(a) = pick {
                vals.act[si] = a;
                done[si] = true;
                changed = true;
            }
        }
    }
    for (i, &s) in region.iter().enumerate() {
        let si = s as usize;
        if !done[si]
            && let Some(&(k, _)) = best_cands.of(vals.act[si], i).as_slice().first()
        {
            // Cannot happen when a proper optimal policy exists; keep the greedy action.
            tracing::warn!(
                state = si,
                "no proper optimal action found; using the greedy one"
            );
            vals.act[si] = store.actions(s).at(k).action;
        }
    }
    // Goal probability of the decided policy (the penalty model may give up on reachable goals).
    if !lex {
        for &s in region {
            vals.p[s as usize] = 0.0;
        }
        let mut psweeps = 0;
        loop {
            let mut res: f64 = 0.0;
            for &s in region {
                let si = s as usize;
                let a = vals.act[si];
                let np = if a == NO_ACTION {
                    0.0
                } else {
                    store
                        .transitions_of(s, a as usize)
                        .map(|ts| ts.iter().map(|t| t.prob * vals.p[t.next as usize]).sum())
                        .unwrap_or(0.0)
                };
                res = res.max((np - vals.p[si]).abs());
                vals.p[si] = np;
            }
            psweeps += 1;
            if res < P_EPSILON {
                break;
            }
            if psweeps >= max_sweeps {
                return Err(sweep_limit(
                    max_sweeps,
                    "value iteration (goal probability of the policy)",
                    res,
                ));
            }
            store.clock().check(
                "value iteration (goal probability of the policy)",
                Some(res),
            )?;
        }
    }
    for &s in region {
        vals.solved[s as usize] = true;
        vals.known[s as usize] = true;
    }
    Ok(sweeps)
}

/// The Q function shape used by [`tie_break`]: (values, x, step cost, state, entry, Q_P).
type QWith<'a> = dyn Fn(
        &Values,
        &dyn Fn(StateId) -> f64,
        &dyn Fn(&crate::store::Transition) -> f64,
        StateId,
        usize,
        f64,
    ) -> f64
    + 'a;

/// Orders the value-optimal actions `best` of each region state by the tie-breaking rule: higher
/// goal probability first (penalty model; the lexicographic model has maximised it already), then
/// fewer expected steps (in the lexicographic model: given that the goal is reached). Both are
/// computed by value iteration restricted to the tied actions (MaxProb from 0, then the expected
/// steps from 0, which converge from below to the optimum over proper policies since each step
/// costs 1; the latter one block of the region at a time: with `blocks = Some((order, bounds))`,
/// the strongly connected components as from [`components`], else the whole region as one). The order only breaks ties between actions of equal value, so
/// an iteration that ends at its sweep cap leaves a valid (if less well broken) order; the clock is
/// still honoured.
#[allow(clippy::too_many_arguments)]
fn tie_break(
    obj: &Objective,
    store: &StateStore,
    vals: &Values,
    region: &[StateId],
    cands: &Cands,
    best: &mut Ties,
    max_sweeps: usize,
    q_with: &QWith<'_>,
    blocks: Option<&Comps>,
) -> Result<(), MdpError> {
    if best.at.is_empty() {
        return Ok(());
    }
    let n = store.len();
    let mut loc = vec![u32::MAX; n];
    for (i, &s) in region.iter().enumerate() {
        loc[s as usize] = i as u32;
    }
    let qp_of = |i: usize, k: usize| -> f64 {
        cands
            .get(store, &vals.p, i, region[i])
            .find(|c| c.0 == k)
            .map_or(1.0, |c| c.1)
    };
    let cap = max_sweeps.min(100_000);
    if obj.penalty().is_some() {
        // Goal probability over the tied actions; outside the region the solved p is final.
        let mut p2: Vec<f64> = vec![0.0; region.len()];
        let pv = |p2: &[f64], t: StateId| match loc[t as usize] {
            u32::MAX => vals.p[t as usize],
            j => p2[j as usize],
        };
        for _ in 0..cap {
            let mut res: f64 = 0.0;
            for (i, &s) in region.iter().enumerate() {
                let mut m: f64 = 0.0;
                for &(k, _) in best.of(vals.act[s as usize], i).as_slice() {
                    let (mut q, mut ws, mut wo) = (0.0, 0.0, 0.0);
                    for t in store.transitions(&store.actions(s).at(k)) {
                        if t.next == s {
                            ws += t.prob;
                        } else {
                            wo += t.prob;
                            q += t.prob * pv(&p2, t.next);
                        }
                    }
                    let q = if ws > 0.0 && wo <= 0.0 {
                        0.0
                    } else {
                        solve_self_loop(q, ws, wo)
                    };
                    m = m.max(q);
                }
                res = res.max((m - p2[i]).abs());
                p2[i] = m;
            }
            if res < P_EPSILON {
                break;
            }
            store
                .clock()
                .check("tie-breaking (goal probability)", Some(res))?;
        }
        for j in 0..best.at.len() {
            let s = region[best.at[j] as usize];
            let qs: Vec<f64> = best.lists[j]
                .iter()
                .map(|&(k, _)| {
                    let ts = store.transitions(&store.actions(s).at(k));
                    ts.iter().map(|t| t.prob * pv(&p2, t.next)).sum::<f64>()
                })
                .collect();
            let top = qs.iter().copied().fold(0.0, f64::max);
            let keep: Vec<bool> = qs.iter().map(|&q| q >= top - P_GREEDY_TOL).collect();
            best.lists.retain_by(j, &keep);
        }
    }
    // Expected steps over the tied actions.
    let mut st: Vec<f64> = vec![0.0; region.len()];
    // Steps from a state: 0 outside the region (goals, solved states: the episode's end as far
    // as the tie is concerned).
    let steps_at = |st: &[f64], t: StateId| match loc[t as usize] {
        u32::MAX => 0.0,
        j => st[j as usize],
    };
    let one = |_: &crate::store::Transition| 1.0;
    // One block at a time; with strongly connected components in reverse topological order
    // (`components`), a slowly converging loop costs sweeps of its own component only.
    // Without blocks: the region as one block, in region order (no index array is allocated).
    let groups: Box<dyn Iterator<Item = Block<'_>>> = match blocks {
        None => Box::new(std::iter::once(Block::Whole(region.len()))),
        Some(c) => Box::new(c.groups().map(Block::Members)),
    };
    let none = |i: usize| vals.act[region[i] as usize] == NO_ACTION;
    let mut work = 0usize;
    for b in groups {
        let len = b.len();
        if (0..len).all(|p| none(b.at(p))) {
            continue;
        }
        for _ in 0..cap {
            let mut res: f64 = 0.0;
            for p in 0..len {
                let i = b.at(p);
                let s = region[i];
                if none(i) {
                    continue;
                }
                let x = |t: StateId| steps_at(&st, t);
                let m = best
                    .of(vals.act[s as usize], i)
                    .as_slice()
                    .iter()
                    .map(|&(k, _)| q_with(vals, &x, &one, s, k, qp_of(i, k)))
                    .fold(f64::INFINITY, f64::min);
                if m.is_finite() {
                    res = res.max((m - st[i]).abs() / (1.0 + m));
                    st[i] = m;
                }
            }
            if res < 1e-9 {
                break;
            }
            work += len;
            if work >= CLOCK_EVERY {
                work = 0;
                store
                    .clock()
                    .check("tie-breaking (expected steps)", Some(res))?;
            }
        }
    }
    for j in 0..best.at.len() {
        let i = best.at[j] as usize;
        let s = region[i];
        let x = |t: StateId| steps_at(&st, t);
        let mut keyed: Vec<(f64, (usize, f64))> = best.lists[j]
            .iter()
            .map(|&(k, q)| (q_with(vals, &x, &one, s, k, qp_of(i, k)), (k, q)))
            .collect();
        keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (slot, (_, c)) in best.lists[j].iter_mut().zip(keyed) {
            *slot = c;
        }
    }
    Ok(())
}

/// A block of [`tie_break`]'s expected-steps iteration: the whole region in order, or one
/// component's members.
enum Block<'a> {
    Whole(usize),
    Members(&'a [u32]),
}

impl Block<'_> {
    fn len(&self) -> usize {
        match self {
            Block::Whole(n) => *n,
            Block::Members(m) => m.len(),
        }
    }

    /// The region index at position `p`.
    fn at(&self, p: usize) -> usize {
        match self {
            Block::Whole(_) => p,
            Block::Members(m) => m[p] as usize,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{PolicyController, evaluate};
    use crate::lrtdp::Lrtdp;
    use crate::testutil::{chain, gamble, unsure, unsure_costly};

    fn run(
        task: &Task,
        solver: &mut dyn Solver,
    ) -> (StateStore, crate::eval::Evaluation, Option<String>) {
        let mut store = StateStore::new(task, 1000);
        let s0 = store.intern(task, &task.init).unwrap();
        solver.solve(task, &mut store, s0).unwrap();
        let obj = *solver.objective();
        let mut c = PolicyController(solver);
        let e = evaluate(task, &mut store, &mut c, &obj, s0).unwrap();
        let a =
            c.0.values()
                .action(s0)
                .map(|a| task.actions[a].name.clone());
        (store, e, a)
    }

    #[test]
    fn components_are_strongly_connected_and_in_reverse_topological_order() {
        // a <-> b (a cycle), b -> c, c -> c (self-loop), c -> goal, a -> d (a dead end).
        let t = crate::testutil::B::new(&["a", "b", "c", "d", "goal"])
            .act("ab", &["a"], &[(1.0, &["b"], &["a"], 0.0)])
            .act("ad", &["a"], &[(1.0, &["d"], &["a"], 0.0)])
            .act(
                "ba",
                &["b"],
                &[(0.5, &["a"], &["b"], 0.0), (0.5, &["c"], &["b"], 0.0)],
            )
            .act(
                "cg",
                &["c"],
                &[(0.5, &["goal"], &["c"], 0.0), (0.5, &[], &[], 0.0)],
            )
            .task(&["a"], &["goal"], 0.0);
        let mut store = StateStore::new(&t, 100);
        let s0 = store.intern(&t, &t.init).unwrap();
        let order = store.explore(&t, s0, |_| false).unwrap();
        let region: Vec<StateId> = order
            .iter()
            .rev()
            .copied()
            .filter(|&s| !store.is_goal(s))
            .collect();
        let loc = region_loc(&store, &region);
        let comps = components(&store, &region, &loc);
        let mut comp = vec![usize::MAX; region.len()];
        for (c, members) in comps.groups().enumerate() {
            for &i in members {
                comp[i as usize] = c;
            }
        }
        assert!(comp.iter().all(|&c| c != usize::MAX));
        let name = |s: StateId| -> String {
            let st = store.state(s);
            st.true_facts()
                .map(|f| t.facts[f as usize].clone())
                .collect()
        };
        let at = |n: &str| region.iter().position(|&s| name(s) == n).unwrap();
        let (a, b, c, d) = (at("(a)"), at("(b)"), at("(c)"), at("(d)"));
        // a and b form one component, c and d their own; 3 components in all.
        assert_eq!(comp[a], comp[b]);
        assert_ne!(comp[a], comp[c]);
        assert_ne!(comp[a], comp[d]);
        assert_eq!(comps.count(), 3);
        assert_eq!(comps.groups().count(), 3);
        // Every edge inside the region goes to the same or an earlier component.
        for (i, &s) in region.iter().enumerate() {
            for n in store.successors(s) {
                if loc[n as usize] != OUT {
                    assert!(comp[loc[n as usize] as usize] <= comp[i]);
                }
            }
        }
        // Goal probabilities: c reaches the goal surely (retry), b with 1 (b -> a -> b ... -> c),
        // a with 1 (via ab), d never.
        let mut vals = Values::default();
        vals.grow(store.len());
        for s in 0..store.len() as StateId {
            if store.is_goal(s) {
                vals.p[s as usize] = 1.0;
            }
        }
        let sure = almost_sure(&store, &vals, &region);
        assert!(sure[a] && sure[b] && sure[c] && !sure[d]);
    }

    #[test]
    fn component_groups_end_at_their_bits_across_words() {
        let ends_at = [0usize, 63, 64, 130, 199];
        let mut ends = vec![0u64; 200usize.div_ceil(64)];
        for &e in &ends_at {
            ends[e / 64] |= 1 << (e % 64);
        }
        let c = Comps {
            order: (0..200).collect(),
            ends,
        };
        let lens: Vec<usize> = c.groups().map(|g| g.len()).collect();
        assert_eq!(lens, [1, 63, 1, 66, 69]);
        assert_eq!(c.count(), 5);
        let flat: Vec<u32> = c.groups().flatten().copied().collect();
        assert_eq!(flat, (0..200).collect::<Vec<u32>>());
        assert_eq!(Comps::default().groups().count(), 0);
    }

    #[test]
    fn near_optimal_lists_are_coded_in_the_act_slot_or_listed() {
        let mut t = Ties::default();
        assert_eq!(t.push(0, &[]), NO_ACTION);
        assert_eq!(t.push(1, &[(3, 1.5)]), 3);
        assert_eq!(t.push(2, &[(1, 1.0), (0, 1.0)]), TIED);
        assert_eq!(t.push(5, &[(2, 0.5), (4, 0.5), (0, 0.7)]), TIED);
        assert!(t.of(NO_ACTION, 0).as_slice().is_empty());
        let one: Vec<usize> = t.of(3, 1).as_slice().iter().map(|c| c.0).collect();
        assert_eq!(one, [3]);
        assert_eq!(t.of(TIED, 2).as_slice(), &[(1, 1.0), (0, 1.0)]);
        assert_eq!(t.of(TIED, 5).as_slice(), &[(2, 0.5), (4, 0.5), (0, 0.7)]);
    }

    #[test]
    fn lean_and_listed_candidates_give_the_same_solution() {
        // Value iteration's solve (components before the table grows, sure candidates found
        // again at each use) against `solve_region` (every list stored) on the same region.
        for t in [unsure(), unsure_costly(), gamble(), chain()] {
            for crit in [Criterion::Cost, Criterion::Reward] {
                for de in [DeadEnds::Lexicographic, DeadEnds::Penalty(5.0)] {
                    let mut vi = ValueIteration::new(&t, crit, de).unwrap();
                    let mut a = StateStore::new(&t, 1000);
                    let s0 = a.intern(&t, &t.init).unwrap();
                    vi.solve(&t, &mut a, s0).unwrap();
                    let mut b = StateStore::new(&t, 1000);
                    let s0 = b.intern(&t, &t.init).unwrap();
                    let order = b.explore(&t, s0, |_| false).unwrap();
                    let mut vals = Values::default();
                    vals.grow(b.len());
                    let obj = *vi.objective();
                    let mut region = Vec::new();
                    for &s in order.iter().rev() {
                        if b.is_goal(s) {
                            let i = s as usize;
                            vals.v[i] = obj.goal_value;
                            vals.p[i] = 1.0;
                            vals.solved[i] = true;
                        } else {
                            region.push(s);
                        }
                    }
                    solve_region(
                        &obj,
                        vi.epsilon,
                        vi.max_sweeps,
                        &b,
                        &mut vals,
                        &region,
                        false,
                    )
                    .unwrap();
                    let got = vi.values();
                    assert_eq!(a.len(), b.len());
                    for s in 0..b.len() {
                        assert_eq!(got.v[s].to_bits(), vals.v[s].to_bits(), "{crit:?} {de:?}");
                        assert_eq!(got.p[s].to_bits(), vals.p[s].to_bits(), "{crit:?} {de:?}");
                        assert_eq!(got.act[s], vals.act[s], "{crit:?} {de:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn chain_expected_steps_is_four() {
        let t = chain();
        for crit in [Criterion::Cost, Criterion::Reward] {
            let mut vi = ValueIteration::new(&t, crit, DeadEnds::Lexicographic).unwrap();
            let (_, e, _) = run(&t, &mut vi);
            assert!((e.goal_probability - 1.0).abs() < 1e-12);
            assert!((e.expected_steps.unwrap() - 4.0).abs() < 1e-9);
        }
        let mut lr = Lrtdp::new(&t, Criterion::Cost, DeadEnds::Lexicographic, 1).unwrap();
        let (_, e, _) = run(&t, &mut lr);
        assert!((e.value.unwrap() - 4.0).abs() < 1e-9, "{e:?}");
    }

    #[test]
    fn gamble_lexicographic_is_safe_penalty_depends_on_d() {
        let t = gamble();
        let mut vi = ValueIteration::new(&t, Criterion::Cost, DeadEnds::Lexicographic).unwrap();
        let (_, e, a) = run(&t, &mut vi);
        assert_eq!(a.as_deref(), Some("safe0"));
        assert_eq!(e.goal_probability, 1.0);
        assert!((e.value.unwrap() - 3.0).abs() < 1e-9);
        // D = 5: risky costs 1 + 0.1 * 5 = 1.5 < 3.
        let mut vi = ValueIteration::new(&t, Criterion::Cost, DeadEnds::Penalty(5.0)).unwrap();
        let (_, e, a) = run(&t, &mut vi);
        assert_eq!(a.as_deref(), Some("risky"));
        assert!((e.goal_probability - 0.9).abs() < 1e-12);
        assert!((e.value.unwrap() - 1.5).abs() < 1e-9);
        // D = 500: risky costs 51 > 3.
        for solver in 0..2 {
            let mut s: Box<dyn Solver> = if solver == 0 {
                Box::new(
                    ValueIteration::new(&t, Criterion::Cost, DeadEnds::Penalty(500.0)).unwrap(),
                )
            } else {
                Box::new(Lrtdp::new(&t, Criterion::Cost, DeadEnds::Penalty(500.0), 3).unwrap())
            };
            let (_, e, a) = run(&t, s.as_mut());
            assert_eq!(a.as_deref(), Some("safe0"));
            assert!((e.value.unwrap() - 3.0).abs() < 1e-9);
        }
        let mut lr = Lrtdp::new(&t, Criterion::Cost, DeadEnds::Lexicographic, 7).unwrap();
        let (store, e, a) = run(&t, &mut lr);
        assert_eq!(a.as_deref(), Some("safe0"));
        assert_eq!(e.goal_probability, 1.0);
        assert!(store.expanded_count() <= store.len());
    }

    #[test]
    fn penalty_ties_go_to_the_higher_goal_probability() {
        // D = 20: risky costs 1 + 0.1 * 20 = 3, the safe path 3. Equal values; the tie must go to
        // the safe path (goal probability 1, not 0.9), whichever action comes first.
        let t = crate::testutil::B::new(&["s0", "a", "b", "goal", "dead"])
            .act(
                "risky",
                &["s0"],
                &[
                    (0.9, &["goal"], &["s0"], 0.0),
                    (0.1, &["dead"], &["s0"], 0.0),
                ],
            )
            .act("safe0", &["s0"], &[(1.0, &["a"], &["s0"], 0.0)])
            .act("safe1", &["a"], &[(1.0, &["b"], &["a"], 0.0)])
            .act("safe2", &["b"], &[(1.0, &["goal"], &["b"], 0.0)])
            .task(&["s0"], &["goal"], 10.0);
        let mut vi = ValueIteration::new(&t, Criterion::Cost, DeadEnds::Penalty(20.0)).unwrap();
        let (_, e, a) = run(&t, &mut vi);
        assert_eq!(a.as_deref(), Some("safe0"));
        assert_eq!(e.goal_probability, 1.0);
        assert!((e.value.unwrap() - 3.0).abs() < 1e-9);
    }

    #[test]
    fn unsure_goal_maxprob_then_conditioned_cost_and_no_zero_cost_loop() {
        let t = unsure();
        for crit in [Criterion::Cost, Criterion::Reward] {
            let solvers: Vec<Box<dyn Solver>> = vec![
                Box::new(ValueIteration::new(&t, crit, DeadEnds::Lexicographic).unwrap()),
                Box::new(Lrtdp::new(&t, crit, DeadEnds::Lexicographic, 0).unwrap()),
            ];
            for mut s in solvers {
                let (_, e, a) = run(&t, s.as_mut());
                // a and b both attain P* = 0.5; a is cheaper given success (1 vs 2); c has 0.4;
                // wait keeps P* but never reaches the goal and must not be chosen (free under
                // the reward criterion).
                assert_eq!(a.as_deref(), Some("a"), "{crit:?} {}", s.name());
                assert!((e.goal_probability - 0.5).abs() < 1e-12);
                let want = if crit == Criterion::Cost { 1.0 } else { 9.0 };
                assert!((e.value.unwrap() - want).abs() < 1e-9, "{e:?}");
                assert!((e.expected_steps.unwrap() - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn resolving_from_a_new_state_reuses_solved_values() {
        let t = chain();
        let mut store = StateStore::new(&t, 100);
        let mut vi = ValueIteration::new(&t, Criterion::Cost, DeadEnds::Lexicographic).unwrap();
        // Solve from at1 first, then from at0: the second call only solves at0.
        let mut s1 = tandem_ppddl::State::empty(3);
        s1.set(1, true);
        let id1 = store.intern(&t, &s1).unwrap();
        let st = vi.solve(&t, &mut store, id1).unwrap();
        assert_eq!(st.states_solved, 1);
        let id0 = store.intern(&t, &t.init).unwrap();
        let st = vi.solve(&t, &mut store, id0).unwrap();
        assert_eq!(st.states_solved, 1);
        assert!((vi.values().v[id0 as usize] - 4.0).abs() < 1e-9);
    }

    #[test]
    fn lrtdp_falls_back_to_value_iteration_when_the_goal_is_not_sure() {
        let t = unsure_costly();
        let mut lr = Lrtdp::new(&t, Criterion::Cost, DeadEnds::Lexicographic, 0).unwrap();
        let mut store = StateStore::new(&t, 100);
        let s0 = store.intern(&t, &t.init).unwrap();
        let st = lr.solve(&t, &mut store, s0).unwrap();
        assert!(st.fallback.is_some_and(|f| f.contains("P* < 1")));
        assert_eq!(
            lr.values().action(s0).map(|a| t.actions[a].name.as_str()),
            Some("a")
        );
        assert!((lr.values().p[s0 as usize] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn simulation_is_reproducible_and_close_to_the_exact_figures() {
        let t = gamble();
        let mut vi = ValueIteration::new(&t, Criterion::Cost, DeadEnds::Penalty(5.0)).unwrap();
        let mut store = StateStore::new(&t, 100);
        let s0 = store.intern(&t, &t.init).unwrap();
        vi.solve(&t, &mut store, s0).unwrap();
        let mut c = PolicyController(&mut vi);
        let a = crate::eval::simulate(&t, &mut store, &mut c, s0, 4000, 9, 100).unwrap();
        let b = crate::eval::simulate(&t, &mut store, &mut c, s0, 4000, 9, 100).unwrap();
        assert_eq!(a, b);
        // risky: goal with 0.9 (reward 10), sigma = sqrt(0.09 / 4000) = 0.0047.
        assert!((a.success_rate - 0.9).abs() < 4.0 * 0.0047, "{a:?}");
        assert!((a.mean_steps - 1.0).abs() < 1e-12);
    }
}
