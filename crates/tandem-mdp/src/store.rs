//! The shared state store: every solver interns [`State`]s into dense [`StateId`]s and caches the
//! successor lists of each (state, action) pair, so that a state is expanded at most once whatever the
//! solver (value iteration, LRTDP, the determinised replanner, evaluation, simulation).
//!
//! **Compact layout** (issue 14, part 2). No state owns an allocation:
//! - the packed bitsets of all states live in one flat word arena (state `i` is the words
//!   `[i * w, (i + 1) * w)`), stored once;
//! - the interning hash table holds only `u32` ids (a `hashbrown::HashTable<u32>`, open
//!   addressing with one control byte per bucket); a probe hashes and compares the arena words;
//! - the successors are kept in one flat array of successor ids (4 bytes each): per state, the
//!   start of its block there (4 bytes), which holds its *signature* (the list of its stored
//!   actions' kinds with the offset of each one's ids, interned once and shared by every state with
//!   the same applicable actions and outcome lists: in triangle-tireworld p05, 285 signatures for
//!   10 M expanded states) and then its successor ids; so the store holds 4 bytes per state, 4 per
//!   expanded state and 4 per transition, and nothing per action. The probabilities
//!   and rewards of a transition list are not stored per transition: the list of
//!   (probability, reward) pairs of an expanded (state, action) pair is interned once as a *kind*
//!   (action, pairs), shared by every state where the action yields the same pairs (in PPDDL the
//!   outcomes of a ground action are the same in every state, except where conditional effects or
//!   merged outcomes differ). Values are exact `f64`s: nothing is rounded.
//!
//! Outcomes of one action that lead to the same successor with the same reward are merged
//! (probabilities summed, in outcome order).

use hashbrown::HashTable;
use std::cell::OnceCell;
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

/// One applicable ground action of an expanded state and the range of its transitions (a value
/// decoded from the store's compact entry).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActionEntry {
    /// Index into [`Task::actions`].
    pub action: u32,
    kind: u32,
    start: u32,
}

/// One action entry of a signature: its kind and the offset of its successor ids from the start
/// of the state's ids.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Entry {
    kind: u32,
    off: u32,
}

/// An interned signature: a range of [`Entry`]s and the number of successor ids they cover.
#[derive(Clone, Copy, Debug)]
struct Sig {
    start: u32,
    len: u32,
    succ: u32,
}

/// Signatures are deduplicated through their hash index while at least one in
/// `SIG_SHARING` expanded states shares one (checked from `SIG_INDEXED_MIN` signatures on);
/// beyond, new signatures are appended without being indexed, so that a task whose states all
/// differ in their applicable actions pays one [`Sig`] per state and no index.
const SIG_SHARING: usize = 2;
const SIG_INDEXED_MIN: usize = 4096;

/// An interned (action, list of (probability, reward)) pair.
#[derive(Clone, Copy, Debug)]
struct Kind {
    action: u32,
    start: u32,
    len: u32,
}

/// The transitions of one action entry: a view into the store (successor ids and the entry's
/// interned (probability, reward) pairs), iterated as [`Transition`] values.
#[derive(Clone, Copy, Debug, Default)]
pub struct Transitions<'a> {
    next: &'a [u32],
    pr: &'a [(f64, f64)],
}

impl<'a> Transitions<'a> {
    /// Number of transitions.
    #[inline]
    pub fn len(&self) -> usize {
        self.next.len()
    }

    /// Whether there is none.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.next.is_empty()
    }

    /// Transition `i`.
    #[inline]
    pub fn get(&self, i: usize) -> Option<Transition> {
        let (&next, &(prob, reward)) = (self.next.get(i)?, self.pr.get(i)?);
        Some(Transition { next, prob, reward })
    }

    /// The last transition.
    #[inline]
    pub fn last(&self) -> Option<Transition> {
        self.len().checked_sub(1).and_then(|i| self.get(i))
    }

    /// The transitions, in order.
    #[inline]
    pub fn iter(&self) -> TransitionIter<'a> {
        TransitionIter {
            next: self.next.iter(),
            pr: self.pr.iter(),
        }
    }

    /// The transitions as a vector.
    pub fn to_vec(&self) -> Vec<Transition> {
        self.iter().collect()
    }
}

impl<'a> IntoIterator for Transitions<'a> {
    type Item = Transition;
    type IntoIter = TransitionIter<'a>;
    #[inline]
    fn into_iter(self) -> TransitionIter<'a> {
        self.iter()
    }
}

/// Iterator over [`Transitions`].
#[derive(Clone, Debug)]
pub struct TransitionIter<'a> {
    next: std::slice::Iter<'a, u32>,
    pr: std::slice::Iter<'a, (f64, f64)>,
}

impl Iterator for TransitionIter<'_> {
    type Item = Transition;
    #[inline]
    fn next(&mut self) -> Option<Transition> {
        let &next = self.next.next()?;
        let &(prob, reward) = self.pr.next()?;
        Some(Transition { next, prob, reward })
    }
    #[inline]
    fn size_hint(&self) -> (usize, Option<usize>) {
        self.next.size_hint()
    }
}

impl ExactSizeIterator for TransitionIter<'_> {}

/// The applicable actions of an expanded state: a view into the store, iterated as
/// [`ActionEntry`] values (in ascending action index).
#[derive(Clone, Copy, Debug)]
pub struct Actions<'a> {
    entries: &'a [Entry],
    kinds: &'a [Kind],
    base: u32,
}

impl<'a> Actions<'a> {
    /// Number of applicable actions.
    #[inline]
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there is none.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Entry `k` (panics beyond [`Actions::len`], as slice indexing does).
    #[inline]
    pub fn at(&self, k: usize) -> ActionEntry {
        let e = self.entries[k];
        ActionEntry {
            action: self.kinds[e.kind as usize].action,
            kind: e.kind,
            start: self.base + e.off,
        }
    }

    /// The entries, in order.
    #[inline]
    pub fn iter(&self) -> ActionIter<'a> {
        ActionIter {
            entries: self.entries.iter(),
            kinds: self.kinds,
            base: self.base,
        }
    }
}

impl<'a> IntoIterator for Actions<'a> {
    type Item = ActionEntry;
    type IntoIter = ActionIter<'a>;
    #[inline]
    fn into_iter(self) -> ActionIter<'a> {
        self.iter()
    }
}

/// Iterator over [`Actions`].
#[derive(Clone, Debug)]
pub struct ActionIter<'a> {
    entries: std::slice::Iter<'a, Entry>,
    kinds: &'a [Kind],
    base: u32,
}

impl Iterator for ActionIter<'_> {
    type Item = ActionEntry;
    #[inline]
    fn next(&mut self) -> Option<ActionEntry> {
        let e = *self.entries.next()?;
        Some(ActionEntry {
            action: self.kinds[e.kind as usize].action,
            kind: e.kind,
            start: self.base + e.off,
        })
    }
    #[inline]
    fn size_hint(&self) -> (usize, Option<usize>) {
        self.entries.size_hint()
    }
}

impl ExactSizeIterator for ActionIter<'_> {}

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

/// Hash of a packed bitset.
#[inline]
fn hash_words(words: &[u64]) -> u64 {
    let mut h = WordHasher::default();
    for &w in words {
        h.write_u64(w);
    }
    h.finish()
}

/// Hash of an action and its (probability, reward) list.
#[inline]
fn hash_kind(action: u32, pr: &[(f64, f64)]) -> u64 {
    let mut h = WordHasher::default();
    h.write_u64(action as u64);
    for &(p, r) in pr {
        h.write_u64(p.to_bits());
        h.write_u64(r.to_bits());
    }
    h.finish()
}

/// Hash of a signature (its kinds; the offsets follow from them).
#[inline]
fn hash_sig(entries: &[Entry]) -> u64 {
    let mut h = WordHasher::default();
    h.write_u64(entries.len() as u64);
    for e in entries {
        h.write_u64(e.kind as u64);
    }
    h.finish()
}

/// Bitwise equality of (probability, reward) lists (so that interning never merges values that
/// differ in any bit).
#[inline]
fn same_pairs(a: &[(f64, f64)], b: &[(f64, f64)]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.0.to_bits() == y.0.to_bits() && x.1.to_bits() == y.1.to_bits())
}

const UNEXPANDED: u32 = u32::MAX;

/// Interned states and cached successor lists, shared by all solvers of one task.
#[derive(Clone, Debug)]
pub struct StateStore {
    n_words: usize,
    n_facts: usize,
    /// Number of interned states.
    n_states: usize,
    /// Number of expanded states.
    n_expanded: usize,
    /// Whether actions that change nothing and pay nothing are stored (see
    /// [`StateStore::keep_idle_actions`]).
    keep_idle: bool,
    /// The packed bitsets of all states, `n_words` words each.
    words: Vec<u64>,
    /// Interning table: state ids, hashed by their arena words. Released by
    /// [`StateStore::release_index`] while a solver only needs ids (value iteration's sweeps), and
    /// rebuilt from the arena at the next lookup.
    index: OnceCell<HashTable<u32>>,
    /// Goal flag per state, packed.
    goal: Vec<u64>,
    /// Per state: where its block starts in `next` (its signature, then its successor ids), or
    /// UNEXPANDED.
    ranges: Vec<u32>,
    /// The interned signatures and their entries.
    sigs: Vec<Sig>,
    sig_entries: Vec<Entry>,
    sig_index: HashTable<u32>,
    /// Whether new signatures are still indexed (see [`SIG_SHARING`]).
    sig_indexing: bool,
    /// Stored action entries of all expanded states.
    n_entries: usize,
    /// Per expanded state, its signature and the successor ids of its action entries.
    next: Vec<u32>,
    kinds: Vec<Kind>,
    /// The (probability, reward) lists of the kinds.
    pairs: Vec<(f64, f64)>,
    kind_index: HashTable<u32>,
    limits: Limits,
    clock: Clock,
    /// Per fact: the actions whose precondition requires it (each action is listed under one of
    /// its positive precondition facts, the rarest); used to skip inapplicable actions.
    by_fact: Vec<Vec<u32>>,
    /// Actions without a positive precondition literal (always checked).
    unindexed: Vec<u32>,
    /// Reused buffers of [`StateStore::expand`] (no allocation per expanded state or outcome).
    scratch: ExpandScratch,
}

/// The buffers [`StateStore::expand`] reuses.
#[derive(Clone, Debug, Default)]
struct ExpandScratch {
    state: State,
    next: State,
    adds: Vec<u32>,
    cands: Vec<u32>,
    buf: Vec<(StateId, f64, f64)>,
    pr: Vec<(f64, f64)>,
    entries: Vec<Entry>,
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
            n_states: 0,
            n_expanded: 0,
            keep_idle: false,
            words: Vec::new(),
            index: OnceCell::from(HashTable::new()),
            goal: Vec::new(),
            ranges: Vec::new(),
            sigs: Vec::new(),
            sig_entries: Vec::new(),
            sig_index: HashTable::new(),
            sig_indexing: true,
            n_entries: 0,
            next: Vec::new(),
            kinds: Vec::new(),
            pairs: Vec::new(),
            kind_index: HashTable::new(),
            limits,
            clock: Clock::new(limits.max_seconds),
            scratch: ExpandScratch::default(),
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
        self.heap_bytes() + self.n_states * SOLVER_BYTES_PER_STATE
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

    /// The packed words of state `id` (64 facts a word, as [`State::words`]).
    #[inline]
    pub fn words(&self, id: StateId) -> &[u64] {
        let i = id as usize * self.n_words;
        &self.words[i..i + self.n_words]
    }

    /// The interning table, rebuilt from the arena if it was released.
    #[inline]
    fn index(&self) -> &HashTable<u32> {
        self.index.get_or_init(|| {
            let n = self.n_words;
            let arena = &self.words;
            let hash = |x: &u32| {
                let j = *x as usize * n;
                hash_words(&arena[j..j + n])
            };
            let mut t = HashTable::with_capacity(self.n_states);
            for id in 0..self.n_states as u32 {
                t.insert_unique(hash(&id), id, hash);
            }
            t
        })
    }

    /// Releases the interning table (its memory: about 5 to 10 bytes per state) until the next
    /// lookup or interning, which rebuilds it from the arena (value iteration calls this once the
    /// reachable states are expanded; its sweeps only use ids).
    pub fn release_index(&mut self) {
        self.index = OnceCell::new();
    }

    #[inline]
    fn find(&self, w: &[u64], hash: u64) -> Option<StateId> {
        let n = self.n_words;
        let arena = &self.words;
        self.index()
            .find(hash, |&id| {
                let i = id as usize * n;
                &arena[i..i + n] == w
            })
            .copied()
    }

    /// The id of `s` if it is already interned.
    #[inline]
    pub fn lookup(&self, s: &State) -> Option<StateId> {
        let w = s.words();
        if w.len() != self.n_words {
            return None;
        }
        self.find(w, hash_words(w))
    }

    /// Interns `s` (checking its size) and returns its id.
    pub fn intern(&mut self, task: &Task, s: &State) -> Result<StateId, MdpError> {
        self.check(s)?;
        let h = hash_words(s.words());
        if let Some(id) = self.find(s.words(), h) {
            return Ok(id);
        }
        self.insert(task, s, h)
    }

    fn insert(&mut self, task: &Task, s: &State, hash: u64) -> Result<StateId, MdpError> {
        if self.n_states >= self.limits.max_states {
            return Err(MdpError::Limit {
                limit: Limit::States,
                value: format!("{} states", self.limits.max_states),
                during: "state expansion".to_string(),
                residual: None,
            });
        }
        // Built before the new state is in the arena (a rebuild would include it).
        self.index();
        if self.n_states % 1024 == 1023 {
            self.check_memory()?;
            self.clock.check("state expansion", None)?;
        }
        let id = self.n_states as StateId;
        let i = self.n_states;
        if i.is_multiple_of(64) {
            self.goal.push(0);
        }
        if task.is_goal(s) {
            self.goal[i / 64] |= 1 << (i % 64);
        }
        self.words.extend_from_slice(s.words());
        self.n_states += 1;
        let n = self.n_words;
        let arena = &self.words;
        let index = self.index.get_mut().expect("built above");
        index.insert_unique(hash, id, |&x| {
            let j = x as usize * n;
            hash_words(&arena[j..j + n])
        });
        self.ranges.push(UNEXPANDED);
        Ok(id)
    }

    /// Number of interned states.
    pub fn len(&self) -> usize {
        self.n_states
    }

    /// Whether no state is interned.
    pub fn is_empty(&self) -> bool {
        self.n_states == 0
    }

    /// The state with id `id` (rebuilt from its packed words).
    pub fn state(&self, id: StateId) -> State {
        let mut s = State::empty(self.n_facts);
        s.copy_from_words(self.words(id));
        s
    }

    /// Whether state `id` satisfies the goal (goal states are terminal: never expanded).
    #[inline]
    pub fn is_goal(&self, id: StateId) -> bool {
        let i = id as usize;
        (self.goal[i / 64] >> (i % 64)) & 1 == 1
    }

    /// Whether state `id` has been expanded.
    #[inline]
    pub fn is_expanded(&self, id: StateId) -> bool {
        self.ranges[id as usize] != UNEXPANDED
    }

    /// Stores, from now on, also the actions that leave a state unchanged and pay nothing in every
    /// outcome (left out by default: no minimisation uses them). The discounted criterion needs
    /// them, since staying put at no cost is worth 0 there, more than any run of negative
    /// rewards. Refused once a state is expanded (its actions would be missing).
    pub fn keep_idle_actions(&mut self) -> Result<(), MdpError> {
        if self.n_expanded > 0 && !self.keep_idle {
            return Err(MdpError::Invalid(
                "idle actions must be kept from the first expansion on: use a fresh state store"
                    .to_string(),
            ));
        }
        self.keep_idle = true;
        Ok(())
    }

    /// Number of expanded states.
    pub fn expanded_count(&self) -> usize {
        self.n_expanded
    }

    /// The kind of (action, pairs), interned.
    fn kind_of(&mut self, action: u32, pr: &[(f64, f64)]) -> Result<u32, MdpError> {
        let h = hash_kind(action, pr);
        let (kinds, pairs) = (&self.kinds, &self.pairs);
        let found = self.kind_index.find(h, |&k| {
            let kd = kinds[k as usize];
            kd.action == action
                && same_pairs(&pairs[kd.start as usize..(kd.start + kd.len) as usize], pr)
        });
        if let Some(&k) = found {
            return Ok(k);
        }
        let k = self.kinds.len() as u32;
        let start = u32::try_from(self.pairs.len()).map_err(|_| self.index_overflow())?;
        self.pairs.extend_from_slice(pr);
        self.kinds.push(Kind {
            action,
            start,
            len: pr.len() as u32,
        });
        let (kinds, pairs) = (&self.kinds, &self.pairs);
        self.kind_index.insert_unique(h, k, |&x| {
            let kd = kinds[x as usize];
            hash_kind(
                kd.action,
                &pairs[kd.start as usize..(kd.start + kd.len) as usize],
            )
        });
        Ok(k)
    }

    /// The memory limit error for a successor table beyond 2^32 entries.
    fn index_overflow(&self) -> MdpError {
        MdpError::Limit {
            limit: Limit::Memory,
            value: format!("2^32 stored transitions, {} states interned", self.n_states),
            during: "state expansion".to_string(),
            residual: None,
        }
    }

    /// Expands state `id` (computes and caches the transitions of every applicable action);
    /// a no-op if already expanded. Goal states get no actions.
    pub fn expand(&mut self, task: &Task, id: StateId) -> Result<(), MdpError> {
        if self.is_expanded(id) {
            return Ok(());
        }
        let slot = u32::try_from(self.next.len())
            .ok()
            .filter(|&b| b < u32::MAX - 1)
            .ok_or_else(|| self.index_overflow())?;
        // The signature's slot, then the successor ids.
        self.next.push(0);
        let mut sc = std::mem::take(&mut self.scratch);
        sc.entries.clear();
        let r = if self.is_goal(id) {
            Ok(())
        } else {
            self.expand_actions(task, id, &mut sc)
        };
        let r = r.and_then(|()| self.sig_of(&sc.entries));
        let n_entries = sc.entries.len();
        self.scratch = sc;
        let sig = r?;
        self.next[slot as usize] = sig;
        self.ranges[id as usize] = slot;
        self.n_entries += n_entries;
        self.n_expanded += 1;
        Ok(())
    }

    /// The signature of the action entries `entries`, interned (see [`SIG_SHARING`]).
    fn sig_of(&mut self, entries: &[Entry]) -> Result<u32, MdpError> {
        let h = hash_sig(entries);
        let (sigs, all) = (&self.sigs, &self.sig_entries);
        let at = |g: &Sig| &all[g.start as usize..(g.start + g.len) as usize];
        if let Some(&g) = self
            .sig_index
            .find(h, |&g| at(&sigs[g as usize]) == entries)
        {
            return Ok(g);
        }
        let g = u32::try_from(self.sigs.len())
            .ok()
            .filter(|&g| g != UNEXPANDED)
            .ok_or_else(|| self.index_overflow())?;
        let start = u32::try_from(self.sig_entries.len()).map_err(|_| self.index_overflow())?;
        let succ = entries
            .last()
            .map_or(0, |e| e.off + self.kinds[e.kind as usize].len);
        self.sig_entries.extend_from_slice(entries);
        self.sigs.push(Sig {
            start,
            len: entries.len() as u32,
            succ,
        });
        if self.sig_indexing
            && self.sigs.len() >= SIG_INDEXED_MIN
            && self.sigs.len() * SIG_SHARING > self.n_expanded
        {
            // Too little sharing: stop indexing (the index would cost more than it saves).
            self.sig_indexing = false;
            self.sig_index = HashTable::new();
        }
        if self.sig_indexing {
            let (sigs, all) = (&self.sigs, &self.sig_entries);
            self.sig_index.insert_unique(h, g, |&x| {
                let s = sigs[x as usize];
                hash_sig(&all[s.start as usize..(s.start + s.len) as usize])
            });
        }
        Ok(g)
    }

    /// The action entries of non-goal state `id` (into `sc.entries`; their successors appended
    /// to `next`).
    fn expand_actions(
        &mut self,
        task: &Task,
        id: StateId,
        sc: &mut ExpandScratch,
    ) -> Result<(), MdpError> {
        let n = self.n_words;
        let at = id as usize * n;
        sc.state.copy_from_words(&self.words[at..at + n]);
        let s = &sc.state;
        let base = self.next.len();
        sc.cands.clear();
        sc.cands.extend_from_slice(&self.unindexed);
        for (wi, &w) in s.words().iter().enumerate() {
            let mut bits = w;
            while bits != 0 {
                let f = wi * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                if let Some(v) = self.by_fact.get(f) {
                    sc.cands.extend_from_slice(v);
                }
            }
        }
        sc.cands.sort_unstable();
        for &ai in &sc.cands {
            let act = &task.actions[ai as usize];
            if !act.applicable(s) {
                continue;
            }
            sc.buf.clear();
            for o in &act.outcomes {
                if o.prob <= 0.0 {
                    continue;
                }
                let reward = o.apply_into(s, &mut sc.next, &mut sc.adds);
                let h = hash_words(sc.next.words());
                let nid = match self.find(sc.next.words(), h) {
                    Some(n) => n,
                    None => self.insert(task, &sc.next, h)?,
                };
                match sc.buf.iter_mut().find(|t| t.0 == nid && t.2 == reward) {
                    Some(t) => t.1 += o.prob,
                    None => sc.buf.push((nid, o.prob, reward)),
                }
            }
            // An action that leaves the state as it is and pays nothing, whatever the outcome, is
            // not stored: repeating the state at no gain is never part of an optimal policy (nor
            // of QMDP's choice, nor a proper policy), and domains whose actions all apply in
            // every state through conditional effects (IPPC 2008 boxworld: ~750 per state) would
            // otherwise store hundreds of no-ops per state.
            if !self.keep_idle && sc.buf.iter().all(|t| t.0 == id && t.2 == 0.0) {
                continue;
            }
            sc.pr.clear();
            sc.pr.extend(sc.buf.iter().map(|t| (t.1, t.2)));
            let kind = self.kind_of(ai, &sc.pr)?;
            let off = u32::try_from(self.next.len() - base)
                .ok()
                .filter(|_| {
                    u32::try_from(self.next.len() + sc.buf.len()).is_ok_and(|e| e != u32::MAX)
                })
                .ok_or_else(|| self.index_overflow())?;
            self.next.extend(sc.buf.iter().map(|t| t.0));
            sc.entries.push(Entry { kind, off });
        }
        Ok(())
    }

    /// The applicable actions of an expanded state (empty if unexpanded, goal, or a dead end),
    /// without those that leave the state unchanged and pay no reward in every outcome.
    #[inline]
    pub fn actions(&self, id: StateId) -> Actions<'_> {
        let slot = self.ranges[id as usize];
        let entries = if slot == UNEXPANDED {
            &[][..]
        } else {
            let g = self.sigs[self.next[slot as usize] as usize];
            &self.sig_entries[g.start as usize..(g.start + g.len) as usize]
        };
        Actions {
            entries,
            kinds: &self.kinds,
            base: slot.wrapping_add(1),
        }
    }

    /// The transitions of one action entry.
    #[inline]
    pub fn transitions(&self, a: &ActionEntry) -> Transitions<'_> {
        let kd = self.kinds[a.kind as usize];
        let (s, n) = (a.start as usize, kd.len as usize);
        Transitions {
            next: &self.next[s..s + n],
            pr: &self.pairs[kd.start as usize..kd.start as usize + n],
        }
    }

    /// The transitions of ground action `action` in state `id`, if expanded and applicable.
    pub fn transitions_of(&self, id: StateId, action: usize) -> Option<Transitions<'_>> {
        self.actions(id)
            .iter()
            .find(|a| a.action as usize == action)
            .map(|a| self.transitions(&a))
    }

    /// The successor ids of every action of an expanded state (with repetitions).
    #[inline]
    pub fn successors(&self, id: StateId) -> impl Iterator<Item = StateId> + '_ {
        self.actions(id)
            .iter()
            .flat_map(move |a| self.transitions(&a).next.iter().copied())
    }

    /// The successor ids of every action of an expanded state, as one slice (the transitions of a
    /// state's actions are stored together; empty if unexpanded).
    #[inline]
    pub fn successor_slice(&self, id: StateId) -> &[StateId] {
        let slot = self.ranges[id as usize];
        if slot == UNEXPANDED {
            return &[];
        }
        let n = self.sigs[self.next[slot as usize] as usize].succ as usize;
        let base = slot as usize + 1;
        &self.next[base..base + n]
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
        let mut seen = vec![0u64; self.len().div_ceil(64)];
        let mut order = vec![from];
        seen[from as usize / 64] |= 1 << (from % 64);
        let mut head = 0;
        while head < order.len() {
            let s = order[head];
            head += 1;
            if self.is_goal(s) || stop(s) {
                continue;
            }
            self.expand(task, s)?;
            if seen.len() < self.len().div_ceil(64) {
                seen.resize(self.len().div_ceil(64), 0);
            }
            for n in self.successors(s) {
                let (w, b) = (n as usize / 64, n % 64);
                if (seen[w] >> b) & 1 == 0 {
                    seen[w] |= 1 << b;
                    order.push(n);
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
                    self.n_states
                ),
                during: "state expansion".to_string(),
                residual: None,
            });
        }
        Ok(())
    }

    /// Heap memory held by the store, in bytes (allocated capacities; the hash tables count one
    /// control byte and one id per bucket).
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        self.words.capacity() * 8
            + self.index.get().map_or(0, |t| t.capacity()) * (size_of::<u32>() + 1)
            + self.goal.capacity() * 8
            + self.ranges.capacity() * size_of::<u32>()
            + self.sigs.capacity() * size_of::<Sig>()
            + self.sig_entries.capacity() * size_of::<Entry>()
            + self.sig_index.capacity() * (size_of::<u32>() + 1)
            + self.next.capacity() * size_of::<u32>()
            + self.kinds.capacity() * size_of::<Kind>()
            + self.pairs.capacity() * size_of::<(f64, f64)>()
            + self.kind_index.capacity() * (size_of::<u32>() + 1)
    }

    /// Stored successor ids (transitions) of all expanded states.
    pub fn transition_count(&self) -> usize {
        self.next.len() - self.n_expanded
    }

    /// Stored action entries of all expanded states.
    pub fn action_entry_count(&self) -> usize {
        self.n_entries
    }

    /// Interned signatures (lists of action kinds shared by states).
    pub fn signature_count(&self) -> usize {
        self.sigs.len()
    }

    /// Interned (action, probability and reward list) kinds.
    pub fn kind_count(&self) -> usize {
        self.kinds.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{chain, gamble};

    #[test]
    fn states_are_interned_once_and_rebuilt_exactly() {
        let t = gamble();
        let mut st = StateStore::new(&t, 100);
        let s0 = st.intern(&t, &t.init).unwrap();
        assert_eq!(st.intern(&t, &t.init).unwrap(), s0);
        let order = st.explore(&t, s0, |_| false).unwrap();
        assert_eq!(order.len(), st.len());
        for id in 0..st.len() as StateId {
            let s = st.state(id);
            assert_eq!(s.words(), st.words(id));
            assert_eq!(st.lookup(&s), Some(id));
            assert_eq!(st.is_goal(id), t.is_goal(&s));
        }
        // A state of another size is refused, and unknown states are not found.
        assert!(st.lookup(&State::empty(t.facts.len() + 64)).is_none());
        assert!(st.intern(&t, &State::empty(t.facts.len() + 64)).is_err());
    }

    #[test]
    fn transitions_match_the_task_and_kinds_are_shared() {
        let t = chain();
        let mut st = StateStore::new(&t, 100);
        let s0 = st.intern(&t, &t.init).unwrap();
        st.explore(&t, s0, |_| false).unwrap();
        let mut entries = 0;
        for id in 0..st.len() as StateId {
            let s = st.state(id);
            let acts = st.actions(id);
            entries += acts.len();
            for a in acts {
                let ga = &t.actions[a.action as usize];
                assert!(ga.applicable(&s));
                let ts = st.transitions(&a);
                let total: f64 = ts.iter().map(|x| x.prob).sum();
                assert!((total - 1.0).abs() < 1e-12);
                for x in ts {
                    // Each successor is one of the outcomes applied to s.
                    assert!(
                        ga.outcomes
                            .iter()
                            .any(|o| st.lookup(&o.apply(&s).0) == Some(x.next))
                    );
                }
            }
        }
        assert_eq!(entries, st.action_entry_count());
        assert!(st.kind_count() <= entries);
        assert!(st.heap_bytes() > 0);
    }

    #[test]
    fn states_with_the_same_actions_share_one_signature() {
        // `try` sets x or y (even odds) in every state; the goal is x and y. From {}, {x} and {y}
        // it has two distinct successors with the same (probability, reward) pairs: one
        // signature for the three expanded states, each with its own successor ids.
        let t = crate::testutil::B::new(&["x", "y"])
            .act(
                "try",
                &[],
                &[(0.5, &["x"], &[], 0.0), (0.5, &["y"], &[], 0.0)],
            )
            .task(&[], &["x", "y"], 0.0);
        let mut st = StateStore::new(&t, 100);
        let s0 = st.intern(&t, &t.init).unwrap();
        let order = st.explore(&t, s0, |_| false).unwrap();
        assert_eq!(order.len(), 4);
        assert_eq!(st.expanded_count(), 3);
        assert_eq!(st.signature_count(), 1);
        assert_eq!(st.action_entry_count(), 3);
        for id in 0..st.len() as StateId {
            let s = st.state(id);
            if t.is_goal(&s) {
                assert!(st.actions(id).is_empty() && st.successor_slice(id).is_empty());
                continue;
            }
            let a = st.actions(id).at(0);
            let ts = st.transitions(&a);
            assert_eq!(ts.len(), 2);
            let want: Vec<StateId> = t.actions[0]
                .outcomes
                .iter()
                .map(|o| st.lookup(&o.apply(&s).0).unwrap())
                .collect();
            assert_eq!(ts.iter().map(|x| x.next).collect::<Vec<_>>(), want);
            assert_eq!(st.successor_slice(id), &want[..]);
        }
    }

    #[test]
    fn a_released_index_is_rebuilt_with_the_same_ids() {
        let t = chain();
        let mut st = StateStore::new(&t, 100);
        let s0 = st.intern(&t, &t.init).unwrap();
        st.explore(&t, s0, |_| false).unwrap();
        let n = st.len();
        let held = st.heap_bytes();
        st.release_index();
        let released = st.heap_bytes();
        assert!(released < held);
        // Lookups rebuild it; interning after a release neither duplicates nor renumbers.
        for id in 0..n as StateId {
            assert_eq!(st.lookup(&st.state(id)), Some(id));
        }
        assert!(st.heap_bytes() > released);
        st.release_index();
        assert_eq!(st.intern(&t, &t.init).unwrap(), s0);
        let mut fresh = State::empty(t.facts.len());
        fresh.set(0, true);
        fresh.set(2, true);
        st.release_index();
        let id = st.intern(&t, &fresh).unwrap();
        assert_eq!(id as usize, n);
        assert_eq!(st.len(), n + 1);
        assert_eq!(st.lookup(&fresh), Some(id));
    }

    #[test]
    fn actions_that_change_nothing_and_pay_nothing_are_not_stored() {
        let t = crate::testutil::B::new(&["a", "g"])
            .act("noop", &[], &[(1.0, &[], &[], 0.0)])
            // Re-adds a fact that is already true: no change either.
            .act("again", &["a"], &[(1.0, &["a"], &[], 0.0)])
            // No change, but a reward: kept (a criterion may value it).
            .act("paid", &[], &[(1.0, &[], &[], 1.0)])
            // Changes the state in one outcome: kept.
            .act(
                "try",
                &["a"],
                &[(0.5, &["g"], &[], 0.0), (0.5, &[], &[], 0.0)],
            )
            .task(&["a"], &["g"], 0.0);
        let mut st = StateStore::new(&t, 100);
        let s0 = st.intern(&t, &t.init).unwrap();
        st.expand(&t, s0).unwrap();
        let names: Vec<&str> = st
            .actions(s0)
            .iter()
            .map(|a| t.actions[a.action as usize].name.as_str())
            .collect();
        assert_eq!(names, ["paid", "try"]);
    }
}
