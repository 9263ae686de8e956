//! The shared state store: every solver interns [`State`]s into dense [`StateId`]s and caches the
//! successor lists of each (state, action) pair, so that a state is expanded at most once whatever the
//! solver (value iteration, LRTDP, the determinised replanner, evaluation, simulation).
//!
//! Layout: the successors are kept in flat arrays (compressed sparse rows): state -> range of
//! [`ActionEntry`]s -> range of [`Transition`]s. Outcomes of one action that lead to the same
//! successor with the same reward are merged (probabilities summed).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use tandem_ppddl::{State, Task};

use crate::error::MdpError;
use crate::limits::{Clock, Limit, Limits, SOLVER_BYTES_PER_STATE};

/// Dense id of an interned state (index into the store).
pub type StateId = u32;

/// One probabilistic transition of a (state, action) pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// Successor state.
    pub next: StateId,
    /// Probability of this transition (the transitions of one action sum to 1).
    pub prob: f64,
    /// Reward collected (the PPDDL `(reward)` increments of the outcome).
    pub reward: f64,
}

/// One applicable ground action of an expanded state and the range of its transitions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActionEntry {
    /// Index into [`Task::actions`].
    pub action: u32,
    start: u32,
    end: u32,
}

/// A fast, non-cryptographic hasher for the packed bitsets (FxHash-style multiply-rotate).
#[derive(Default, Clone, Copy)]
pub struct WordHasher(u64);

impl Hasher for WordHasher {
    #[inline]
    fn finish(&self) -> u64 {
        // Fold the high bits (where the multiplications put the entropy) into the low bits that
        // pick the hash bucket.
        let h = self.0;
        (h ^ (h >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9) ^ (h >> 32)
    }
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut w = [0u8; 8];
            w[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(w));
        }
    }
    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    #[inline]
    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }
}

/// Hash-map builder used for state interning.
pub type FastBuild = BuildHasherDefault<WordHasher>;

const UNEXPANDED: u32 = u32::MAX;

/// Interned states and cached successor lists, shared by all solvers of one task.
#[derive(Clone, Debug)]
pub struct StateStore {
    n_words: usize,
    n_facts: usize,
    states: Vec<State>,
    index: HashMap<State, StateId, FastBuild>,
    goal: Vec<bool>,
    /// Per state: (start, end) into `acts`, or (UNEXPANDED, _).
    ranges: Vec<(u32, u32)>,
    acts: Vec<ActionEntry>,
    trans: Vec<Transition>,
    limits: Limits,
    clock: Clock,
    /// Per fact: the actions whose precondition requires it (each action is listed under one of
    /// its positive precondition facts, the rarest); used to skip inapplicable actions.
    by_fact: Vec<Vec<u32>>,
    /// Actions without a positive precondition literal (always checked).
    unindexed: Vec<u32>,
}

/// The positive literals a condition requires (top-level conjunction only).
fn required_facts(c: &tandem_ppddl::Condition, out: &mut Vec<u32>) {
    match c {
        tandem_ppddl::Condition::Lits { pos, .. } => out.extend_from_slice(pos),
        tandem_ppddl::Condition::And(cs) => cs.iter().for_each(|c| required_facts(c, out)),
        _ => {}
    }
}

impl StateStore {
    /// An empty store for `task`, holding at most `limit` states (expansion fails beyond it),
    /// with the other [`Limits`] at their defaults.
    pub fn new(task: &Task, limit: usize) -> Self {
        Self::with_limits(
            task,
            Limits {
                max_states: limit,
                ..Limits::default()
            },
        )
    }

    /// An empty store for `task` under `limits` (states and memory are checked as states are
    /// interned, time every 1024 states; see [`crate::limits`]).
    pub fn with_limits(task: &Task, limits: Limits) -> Self {
        let n_facts = task.facts.len();
        let mut count = vec![0usize; n_facts];
        let reqs: Vec<Vec<u32>> = task
            .actions
            .iter()
            .map(|a| {
                let mut r = Vec::new();
                required_facts(&a.pre, &mut r);
                r.retain(|&f| (f as usize) < n_facts);
                r
            })
            .collect();
        for r in &reqs {
            for &f in r {
                count[f as usize] += 1;
            }
        }
        let mut by_fact = vec![Vec::new(); n_facts];
        let mut unindexed = Vec::new();
        for (ai, r) in reqs.iter().enumerate() {
            match r.iter().min_by_key(|&&f| count[f as usize]) {
                Some(&f) => by_fact[f as usize].push(ai as u32),
                None => unindexed.push(ai as u32),
            }
        }
        StateStore {
            by_fact,
            unindexed,
            n_words: n_facts.div_ceil(64),
            n_facts,
            states: Vec::new(),
            index: HashMap::default(),
            goal: Vec::new(),
            ranges: Vec::new(),
            acts: Vec::new(),
            trans: Vec::new(),
            limits,
            clock: Clock::new(limits.max_seconds),
        }
    }

    /// The limits of this store's solves.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Restarts the clock of [`Limits::max_seconds`] (at each top-level call: solve, re-solve,
    /// evaluation).
    pub fn restart_clock(&mut self) {
        self.clock = Clock::new(self.limits.max_seconds);
    }

    /// The clock of the current call.
    pub fn clock(&self) -> &Clock {
        &self.clock
    }

    /// Estimated heap bytes of the store plus the solvers' per-state tables.
    pub fn estimated_bytes(&self) -> usize {
        self.heap_bytes() + self.states.len() * SOLVER_BYTES_PER_STATE
    }

    /// Checks that `s` has the bitset length of this task.
    pub fn check(&self, s: &State) -> Result<(), MdpError> {
        if s.words().len() == self.n_words {
            Ok(())
        } else {
            Err(MdpError::StateSize {
                got: s.words().len(),
                expected: self.n_facts,
                want: self.n_words,
            })
        }
    }

    /// The id of `s` if it is already interned.
    #[inline]
    pub fn lookup(&self, s: &State) -> Option<StateId> {
        self.index.get(s).copied()
    }

    /// Interns `s` (checking its size) and returns its id.
    pub fn intern(&mut self, task: &Task, s: &State) -> Result<StateId, MdpError> {
        if let Some(id) = self.lookup(s) {
            return Ok(id);
        }
        self.check(s)?;
        self.insert(task, s.clone())
    }

    fn insert(&mut self, task: &Task, s: State) -> Result<StateId, MdpError> {
        if self.states.len() >= self.limits.max_states {
            return Err(MdpError::Limit {
                limit: Limit::States,
                value: format!("{} states", self.limits.max_states),
                during: "state expansion".to_string(),
                residual: None,
            });
        }
        if self.states.len() % 1024 == 1023 {
            self.check_memory()?;
            self.clock.check("state expansion", None)?;
        }
        let id = self.states.len() as StateId;
        self.goal.push(task.is_goal(&s));
        self.states.push(s.clone());
        self.index.insert(s, id);
        self.ranges.push((UNEXPANDED, 0));
        Ok(id)
    }

    /// Number of interned states.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether no state is interned.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// The state with id `id`.
    #[inline]
    pub fn state(&self, id: StateId) -> &State {
        &self.states[id as usize]
    }

    /// Whether state `id` satisfies the goal (goal states are terminal: never expanded).
    #[inline]
    pub fn is_goal(&self, id: StateId) -> bool {
        self.goal[id as usize]
    }

    /// Whether state `id` has been expanded.
    #[inline]
    pub fn is_expanded(&self, id: StateId) -> bool {
        self.ranges[id as usize].0 != UNEXPANDED
    }

    /// Number of expanded states.
    pub fn expanded_count(&self) -> usize {
        self.ranges.iter().filter(|r| r.0 != UNEXPANDED).count()
    }

    /// Expands state `id` (computes and caches the transitions of every applicable action);
    /// a no-op if already expanded. Goal states get no actions.
    pub fn expand(&mut self, task: &Task, id: StateId) -> Result<(), MdpError> {
        if self.is_expanded(id) {
            return Ok(());
        }
        let a_start = self.acts.len() as u32;
        if !self.goal[id as usize] {
            let s = self.states[id as usize].clone();
            let mut buf: Vec<Transition> = Vec::new();
            let mut cands: Vec<u32> = self.unindexed.clone();
            for f in s.true_facts() {
                if let Some(v) = self.by_fact.get(f as usize) {
                    cands.extend_from_slice(v);
                }
            }
            cands.sort_unstable();
            for ai in cands {
                let ai = ai as usize;
                let act = &task.actions[ai];
                if !act.applicable(&s) {
                    continue;
                }
                buf.clear();
                for o in &act.outcomes {
                    if o.prob <= 0.0 {
                        continue;
                    }
                    let (next, reward) = o.apply(&s);
                    let nid = match self.index.get(&next) {
                        Some(&n) => n,
                        None => self.insert(task, next)?,
                    };
                    match buf.iter_mut().find(|t| t.next == nid && t.reward == reward) {
                        Some(t) => t.prob += o.prob,
                        None => buf.push(Transition {
                            next: nid,
                            prob: o.prob,
                            reward,
                        }),
                    }
                }
                let start = self.trans.len() as u32;
                self.trans.extend_from_slice(&buf);
                self.acts.push(ActionEntry {
                    action: ai as u32,
                    start,
                    end: self.trans.len() as u32,
                });
            }
        }
        self.ranges[id as usize] = (a_start, self.acts.len() as u32);
        Ok(())
    }

    /// The applicable actions of an expanded state (empty if unexpanded, goal, or a dead end).
    #[inline]
    pub fn actions(&self, id: StateId) -> &[ActionEntry] {
        let (s, e) = self.ranges[id as usize];
        if s == UNEXPANDED {
            &[]
        } else {
            &self.acts[s as usize..e as usize]
        }
    }

    /// The transitions of one action entry.
    #[inline]
    pub fn transitions(&self, a: &ActionEntry) -> &[Transition] {
        &self.trans[a.start as usize..a.end as usize]
    }

    /// The transitions of ground action `action` in state `id`, if expanded and applicable.
    pub fn transitions_of(&self, id: StateId, action: usize) -> Option<&[Transition]> {
        self.actions(id)
            .iter()
            .find(|a| a.action as usize == action)
            .map(|a| self.transitions(a))
    }

    /// Expands every state reachable from `from` (breadth first, not through goal states) and returns
    /// them in discovery order. States for which `stop` returns true are listed but not expanded
    /// further (used to stop at states that are already solved).
    pub fn explore(
        &mut self,
        task: &Task,
        from: StateId,
        mut stop: impl FnMut(StateId) -> bool,
    ) -> Result<Vec<StateId>, MdpError> {
        let mut seen = vec![false; self.len()];
        let mut order = vec![from];
        seen[from as usize] = true;
        let mut head = 0;
        while head < order.len() {
            let s = order[head];
            head += 1;
            if self.is_goal(s) || stop(s) {
                continue;
            }
            self.expand(task, s)?;
            let (a0, a1) = self.ranges[s as usize];
            for t in &self.trans[self.acts[a0 as usize..a1 as usize]
                .first()
                .map_or(0, |a| a.start as usize)
                ..self.acts[a0 as usize..a1 as usize]
                    .last()
                    .map_or(0, |a| a.end as usize)]
            {
                let n = t.next as usize;
                if n >= seen.len() {
                    seen.resize(self.len(), false);
                }
                if !seen[n] {
                    seen[n] = true;
                    order.push(t.next);
                }
            }
        }
        Ok(order)
    }

    /// [`MdpError::Limit`] (memory) when [`StateStore::estimated_bytes`] exceeds the budget.
    pub fn check_memory(&self) -> Result<(), MdpError> {
        let b = self.estimated_bytes();
        if b > self.limits.max_memory_bytes {
            return Err(MdpError::Limit {
                limit: Limit::Memory,
                value: format!(
                    "{} MiB, {} states interned",
                    self.limits.max_memory_bytes >> 20,
                    self.states.len()
                ),
                during: "state expansion".to_string(),
                residual: None,
            });
        }
        Ok(())
    }

    /// Approximate heap memory held by the store, in bytes.
    pub fn heap_bytes(&self) -> usize {
        self.states.len() * (std::mem::size_of::<State>() + self.n_words * 8) * 2
            + self.index.capacity() * (std::mem::size_of::<State>() + 4)
            + self.acts.capacity() * std::mem::size_of::<ActionEntry>()
            + self.trans.capacity() * std::mem::size_of::<Transition>()
            + self.ranges.capacity() * 8
    }
}
