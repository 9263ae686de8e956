//! Grounding: resolved schemas to a compact [`Task`].
//!
//! 1. Relaxed reachability (the delete relaxation, as in the planning graph of Blum & Furst 1997 and
//!    the h+ fixpoint of Hoffmann & Nebel 2001): starting from the initial facts, instantiate every
//!    action whose precondition can hold when negative literals are ignored, add all atoms its
//!    effects can add (every probabilistic branch, every `when` whose condition can hold), repeat to
//!    a fixpoint. Bindings are enumerated by joining the precondition's positive atoms with the
//!    reached facts, so only plausible instantiations are tried.
//! 2. Static predicates (in no effect) are evaluated against `:init` and folded away; fluent atoms
//!    never reached are folded to false; `=` is decided at grounding; quantifiers are expanded over
//!    the objects of their type.
//! 3. Effects are flattened into outcome lists (PPDDL 1.0 semantics, Younes & Littman 2004 §2.4):
//!    independent probabilistic choices multiply, effects under `when` keep their condition, the
//!    probability remainder is an explicit no-change outcome, identical outcomes are merged and
//!    zero-probability outcomes dropped.

use crate::ast::{BinOp, Domain, Problem};
use crate::diag::{Diagnostic, Span};
use crate::parser::PROB_TOLERANCE;
use crate::resolve::{IAction, IAtom, ICond, IEff, INum, QVar, Resolved, T, resolve};
use crate::task::{Condition, Effect, GroundAction, Metric, Outcome, State, Task};
use std::collections::{HashMap, HashSet};

/// Default of [`Limits::max_outcomes`]: outcomes per ground action (independent probabilistic
/// effects multiply).
pub const MAX_OUTCOMES: usize = 1 << 16;

/// Default of [`Limits::max_bindings`]: candidate parameter bindings per action schema.
pub const MAX_BINDINGS: usize = 1_000_000;

/// Default of [`Limits::max_ground_size`]: nodes of the grounded conditions and effects.
pub const MAX_GROUND_SIZE: usize = 4_000_000;

/// Default of [`Limits::max_file_bytes`]: 64 MiB per input file.
pub const MAX_FILE_BYTES: u64 = 64 << 20;

/// Resource limits of loading and grounding, checked before the memory is spent: beyond each,
/// loading stops with [`crate::LoadError::Limit`] naming the limit and the `tandem plan` flag that
/// raises it. The defaults keep the peak memory of grounding well under 1 GB.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Largest input file, in bytes (`--max-file-mb`); read with a bound, so `/dev/zero` stops.
    pub max_file_bytes: u64,
    /// Candidate parameter bindings per action schema (`--max-bindings`).
    pub max_bindings: usize,
    /// Outcomes per ground action (`--max-outcomes`).
    pub max_outcomes: usize,
    /// Total size of the ground actions kept, and of any single one while it is built: one unit
    /// per condition or effect node and per quantifier instance (`--max-ground-size`; a unit is a
    /// few dozen bytes).
    pub max_ground_size: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_file_bytes: MAX_FILE_BYTES,
            max_bindings: MAX_BINDINGS,
            max_outcomes: MAX_OUTCOMES,
            max_ground_size: MAX_GROUND_SIZE,
        }
    }
}

fn gc_size(c: &Gc) -> usize {
    match c {
        Gc::True | Gc::False => 1,
        Gc::Lits(p, n) => 1 + p.len() + n.len(),
        Gc::And(xs) | Gc::Or(xs) => 1 + xs.iter().map(gc_size).sum::<usize>(),
    }
}

fn ge_size(e: &Ge) -> usize {
    match e {
        Ge::And(es) => 1 + es.iter().map(ge_size).sum::<usize>(),
        Ge::Add(_) | Ge::Del(_) | Ge::Reward(_) => 1,
        Ge::When(c, e) => 1 + gc_size(c) + ge_size(e),
        Ge::Prob(bs) => 1 + bs.iter().map(|(_, e)| ge_size(e)).sum::<usize>(),
    }
}

const UNBOUND: u32 = u32::MAX;

/// A ground condition in negation normal form over atom ids (or fact indices after remapping).
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
enum Gc {
    True,
    False,
    Lits(Vec<u32>, Vec<u32>),
    And(Vec<Gc>),
    Or(Vec<Gc>),
}

fn lit(a: u32, positive: bool) -> Gc {
    if positive {
        Gc::Lits(vec![a], vec![])
    } else {
        Gc::Lits(vec![], vec![a])
    }
}

fn gc_and(items: Vec<Gc>) -> Gc {
    let mut pos = Vec::new();
    let mut neg = Vec::new();
    let mut rest = Vec::new();
    let mut stack = items;
    while let Some(c) = stack.pop() {
        match c {
            Gc::True => {}
            Gc::False => return Gc::False,
            Gc::Lits(p, n) => {
                pos.extend(p);
                neg.extend(n);
            }
            Gc::And(xs) => stack.extend(xs),
            other => rest.push(other),
        }
    }
    pos.sort_unstable();
    pos.dedup();
    neg.sort_unstable();
    neg.dedup();
    if pos.iter().any(|p| neg.binary_search(p).is_ok()) {
        return Gc::False;
    }
    rest.sort();
    rest.dedup();
    let lits = !(pos.is_empty() && neg.is_empty());
    match (lits, rest.len()) {
        (false, 0) => Gc::True,
        (true, 0) => Gc::Lits(pos, neg),
        (false, 1) => rest.pop().unwrap_or(Gc::True),
        _ => {
            if lits {
                rest.insert(0, Gc::Lits(pos, neg));
            }
            Gc::And(rest)
        }
    }
}

fn gc_or(items: Vec<Gc>) -> Gc {
    let mut rest = Vec::new();
    let mut stack = items;
    while let Some(c) = stack.pop() {
        match c {
            Gc::True => return Gc::True,
            Gc::False => {}
            Gc::Or(xs) => stack.extend(xs),
            other => rest.push(other),
        }
    }
    rest.sort();
    rest.dedup();
    match rest.len() {
        0 => Gc::False,
        1 => rest.pop().unwrap_or(Gc::False),
        _ => Gc::Or(rest),
    }
}

fn gc_not(c: Gc) -> Gc {
    match c {
        Gc::True => Gc::False,
        Gc::False => Gc::True,
        Gc::Lits(p, n) => {
            if p.len() + n.len() == 1 {
                Gc::Lits(n, p)
            } else {
                gc_or(
                    p.into_iter()
                        .map(|a| lit(a, false))
                        .chain(n.into_iter().map(|a| lit(a, true)))
                        .collect(),
                )
            }
        }
        Gc::And(xs) => gc_or(xs.into_iter().map(gc_not).collect()),
        Gc::Or(xs) => gc_and(xs.into_iter().map(gc_not).collect()),
    }
}

/// Whether `c` can hold in the delete relaxation given the reached atoms (negative literals
/// are assumed satisfiable).
fn possible(c: &Gc, reached: &[bool]) -> bool {
    match c {
        Gc::True => true,
        Gc::False => false,
        Gc::Lits(p, _) => p.iter().all(|&a| reached[a as usize]),
        Gc::And(xs) => xs.iter().all(|x| possible(x, reached)),
        Gc::Or(xs) => xs.iter().any(|x| possible(x, reached)),
    }
}

/// Maps atom ids to fact indices (`u32::MAX`: never true), folding unreachable atoms.
fn remap(c: &Gc, map: &[u32]) -> Gc {
    match c {
        Gc::True => Gc::True,
        Gc::False => Gc::False,
        Gc::Lits(p, n) => {
            let mut pos = Vec::with_capacity(p.len());
            for &a in p {
                match map[a as usize] {
                    UNBOUND => return Gc::False,
                    f => pos.push(f),
                }
            }
            let neg = n
                .iter()
                .map(|&a| map[a as usize])
                .filter(|&f| f != UNBOUND)
                .collect();
            gc_and(vec![Gc::Lits(pos, neg)])
        }
        Gc::And(xs) => gc_and(xs.iter().map(|x| remap(x, map)).collect()),
        Gc::Or(xs) => gc_or(xs.iter().map(|x| remap(x, map)).collect()),
    }
}

fn to_condition(c: &Gc) -> Condition {
    match c {
        Gc::True => Condition::True,
        Gc::False => Condition::False,
        Gc::Lits(p, n) => Condition::Lits {
            pos: p.clone(),
            neg: n.clone(),
        },
        Gc::And(xs) => Condition::And(xs.iter().map(to_condition).collect()),
        Gc::Or(xs) => Condition::Or(xs.iter().map(to_condition).collect()),
    }
}

/// A ground effect tree over atom ids.
#[derive(Clone, Debug)]
enum Ge {
    And(Vec<Ge>),
    Add(u32),
    Del(u32),
    When(Gc, Box<Ge>),
    Prob(Vec<(f64, Ge)>),
    Reward(f64),
}

/// Interned ground atoms and the set reached so far.
struct Atoms {
    index: HashMap<Box<[u32]>, u32>,
    keys: Vec<Box<[u32]>>,
    reached: Vec<bool>,
    /// Fixpoint iteration in which each atom was reached (0: initially).
    stamp: Vec<u32>,
    by_pred: Vec<Vec<u32>>,
    /// Reached atoms by (predicate, argument position, object): the join's index.
    by_arg: HashMap<(u32, u32, u32), Vec<u32>>,
}

impl Atoms {
    fn intern(&mut self, key: &[u32]) -> u32 {
        if let Some(&id) = self.index.get(key) {
            return id;
        }
        let id = self.keys.len() as u32;
        self.keys.push(key.into());
        self.index.insert(key.into(), id);
        self.reached.push(false);
        self.stamp.push(u32::MAX);
        id
    }

    /// Marks `id` reached in iteration `it`; returns whether it is new.
    fn reach(&mut self, id: u32, it: u32) -> bool {
        if std::mem::replace(&mut self.reached[id as usize], true) {
            return false;
        }
        self.stamp[id as usize] = it;
        let pred = self.keys[id as usize][0];
        self.by_pred[pred as usize].push(id);
        let key = &self.keys[id as usize];
        for (pos, &o) in key[1..].iter().enumerate() {
            self.by_arg
                .entry((pred, pos as u32, o))
                .or_default()
                .push(id);
        }
        true
    }
}

struct GAct {
    schema: usize,
    args: Vec<u32>,
    pre: Gc,
    eff: Ge,
    /// All conditional effects were already relaxed-applicable: no need to revisit.
    done: bool,
}

/// A callback grounding one instance of a quantified body.
type GroundFn<'f, 'r, X> =
    dyn FnMut(&mut Grounder<'r>, &mut Vec<u32>) -> Result<X, Diagnostic> + 'f;

struct Grounder<'r> {
    r: &'r Resolved,
    atoms: Atoms,
    key: Vec<u32>,
    dsrc: &'r crate::diag::Source,
    limits: Limits,
    /// Quantifier instances expanded for the action being grounded (reset per binding).
    work: usize,
    /// Set when a limit stopped grounding: the flag that raises it.
    limit_hit: Option<&'static str>,
}

fn value(t: T, b: &[u32]) -> u32 {
    match t {
        T::V(v) => b[v as usize],
        T::O(o) => o,
    }
}

impl<'r> Grounder<'r> {
    fn atom_key(&mut self, a: &IAtom, b: &[u32]) {
        self.key.clear();
        self.key.push(a.pred);
        self.key.extend(a.args.iter().map(|&t| value(t, b)));
    }

    fn ground_atom(&mut self, a: &IAtom, b: &[u32]) -> Gc {
        self.atom_key(a, b);
        if self.r.pred_static[a.pred as usize] {
            match self.atoms.index.get(self.key.as_slice()) {
                Some(&id) if self.atoms.reached[id as usize] => Gc::True,
                _ => Gc::False,
            }
        } else {
            let key = std::mem::take(&mut self.key);
            let id = self.atoms.intern(&key);
            self.key = key;
            lit(id, true)
        }
    }

    fn fluent_atom(&mut self, a: &IAtom, b: &[u32]) -> u32 {
        self.atom_key(a, b);
        let key = std::mem::take(&mut self.key);
        let id = self.atoms.intern(&key);
        self.key = key;
        id
    }

    fn quant<X>(
        &mut self,
        vars: &[QVar],
        b: &mut Vec<u32>,
        out: &mut Vec<X>,
        f: &mut GroundFn<'_, 'r, X>,
    ) -> Result<(), Diagnostic> {
        let Some(((slot, objs), rest)) = vars.split_first() else {
            out.push(f(self, b)?);
            return Ok(());
        };
        for &o in objs {
            self.work += 1;
            if self.work > self.limits.max_ground_size {
                self.limit_hit = Some("--max-ground-size");
                return Err(self.dsrc.diag(
                    Span::default(),
                    format!(
                        "grounding one action expands more than {} quantifier instances \
                         (limit --max-ground-size)",
                        self.limits.max_ground_size
                    ),
                ));
            }
            b[*slot as usize] = o;
            self.quant(rest, b, out, f)?;
        }
        b[*slot as usize] = UNBOUND;
        Ok(())
    }

    fn cond(&mut self, c: &ICond, b: &mut Vec<u32>) -> Gc {
        match c {
            ICond::Atom(a) => self.ground_atom(a, b),
            ICond::Not(x) => gc_not(self.cond(x, b)),
            ICond::And(xs) => {
                let mut out = Vec::with_capacity(xs.len());
                for x in xs {
                    let g = self.cond(x, b);
                    if g == Gc::False {
                        return Gc::False;
                    }
                    out.push(g);
                }
                gc_and(out)
            }
            ICond::Or(xs) => {
                let v = xs.iter().map(|x| self.cond(x, b)).collect();
                gc_or(v)
            }
            ICond::Eq(x, y) => {
                if value(*x, b) == value(*y, b) {
                    Gc::True
                } else {
                    Gc::False
                }
            }
            ICond::Quant { forall, vars, body } => {
                let mut out = Vec::new();
                // Infallible closure: conditions never fail.
                let _ = self.quant(vars, b, &mut out, &mut |g, b| Ok(g.cond(body, b)));
                if *forall { gc_and(out) } else { gc_or(out) }
            }
        }
    }

    fn num(&self, e: &INum, b: &[u32]) -> Result<f64, Diagnostic> {
        Ok(match e {
            INum::C(v) => *v,
            INum::F(f, args, span) => {
                let objs: Vec<u32> = args.iter().map(|&t| value(t, b)).collect();
                match self.r.fn_values.get(&(*f, objs)) {
                    Some(v) => *v,
                    None => {
                        let term = std::iter::once(self.r.func_names[*f as usize].as_str())
                            .chain(
                                args.iter()
                                    .map(|&t| self.r.object_names[value(t, b) as usize].as_str()),
                            )
                            .collect::<Vec<_>>()
                            .join(" ");
                        return Err(self.dsrc.diag(
                            *span,
                            format!(
                                "undefined static function value: `({term})` has no value; give it in \
                                 the problem's :init as `(= ({term}) number)`"
                            ),
                        ));
                    }
                }
            }
            INum::Bin(op, x, y, span) => {
                let (x, y) = (self.num(x, b)?, self.num(y, b)?);
                let v = match op {
                    BinOp::Add => x + y,
                    BinOp::Sub => x - y,
                    BinOp::Mul => x * y,
                    BinOp::Div => {
                        if y == 0.0 {
                            return Err(self
                                .dsrc
                                .diag(*span, "division by zero in a reward expression"));
                        }
                        x / y
                    }
                };
                if !v.is_finite() {
                    return Err(self.dsrc.diag(*span, "reward expression is not finite"));
                }
                v
            }
            INum::Neg(x) => -self.num(x, b)?,
        })
    }

    fn effect(&mut self, e: &IEff, b: &mut Vec<u32>) -> Result<Ge, Diagnostic> {
        Ok(match e {
            IEff::And(es) => {
                let mut out = Vec::with_capacity(es.len());
                for e in es {
                    out.push(self.effect(e, b)?);
                }
                Ge::And(out)
            }
            IEff::Add(a) => Ge::Add(self.fluent_atom(a, b)),
            IEff::Del(a) => Ge::Del(self.fluent_atom(a, b)),
            IEff::When(c, e) => {
                let c = self.cond(c, b);
                if c == Gc::False {
                    Ge::And(vec![])
                } else {
                    Ge::When(c, Box::new(self.effect(e, b)?))
                }
            }
            IEff::Forall(vars, e) => {
                let mut out = Vec::new();
                self.quant(vars, b, &mut out, &mut |g, b| g.effect(e, b))?;
                Ge::And(out)
            }
            IEff::Prob(bs) => {
                let mut out = Vec::with_capacity(bs.len());
                for (p, e) in bs {
                    if *p > 0.0 {
                        out.push((*p, self.effect(e, b)?));
                    }
                }
                Ge::Prob(out)
            }
            IEff::Reward(sign, amount) => Ge::Reward(sign * self.num(amount, b)?),
        })
    }

    /// Adds the atoms `e` can add in the relaxation; returns whether every `when` was applicable.
    fn relax(atoms: &mut Atoms, e: &Ge, it: u32, changed: &mut bool) -> bool {
        match e {
            Ge::And(es) => {
                // No short-circuit: every branch must add its atoms.
                let mut all = true;
                for e in es {
                    all &= Self::relax(atoms, e, it, changed);
                }
                all
            }
            Ge::Add(a) => {
                *changed |= atoms.reach(*a, it);
                true
            }
            Ge::Del(_) | Ge::Reward(_) => true,
            Ge::When(c, e) => possible(c, &atoms.reached) && Self::relax(atoms, e, it, changed),
            Ge::Prob(bs) => {
                let mut all = true;
                for (_, e) in bs {
                    all &= Self::relax(atoms, e, it, changed);
                }
                all
            }
        }
    }
}

/// The positive atoms of a precondition's top-level conjunction (used to join bindings).
fn join_atoms<'a>(c: &'a ICond, out: &mut Vec<&'a IAtom>) {
    match c {
        ICond::And(xs) => xs.iter().for_each(|x| join_atoms(x, out)),
        ICond::Atom(a) => out.push(a),
        _ => {}
    }
}

/// Orders join atoms greedily: most already-bound variables first, static atoms before fluent.
fn order_atoms<'a>(mut atoms: Vec<&'a IAtom>, r: &Resolved) -> Vec<&'a IAtom> {
    let mut bound: HashSet<u32> = HashSet::new();
    let mut out = Vec::with_capacity(atoms.len());
    while !atoms.is_empty() {
        let score = |a: &IAtom| {
            let unbound = a
                .args
                .iter()
                .filter(|t| matches!(t, T::V(v) if !bound.contains(v)))
                .count();
            (unbound, !r.pred_static[a.pred as usize])
        };
        let (k, _) = atoms
            .iter()
            .enumerate()
            .min_by_key(|(_, a)| score(a))
            .unwrap_or((0, &atoms[0]));
        let a = atoms.remove(k);
        for t in &a.args {
            if let T::V(v) = t {
                bound.insert(*v);
            }
        }
        out.push(a);
    }
    out
}

/// Whether some fluent atom occurs with positive polarity outside the precondition's top-level
/// conjunction (then a binding may become possible without a new join atom: no semi-naive skip).
fn has_hidden_positive(c: &ICond, top: bool, positive: bool, r: &Resolved) -> bool {
    match c {
        ICond::Atom(a) => positive && !top && !r.pred_static[a.pred as usize],
        ICond::Not(x) => has_hidden_positive(x, false, !positive, r),
        ICond::And(xs) => xs.iter().any(|x| has_hidden_positive(x, top, positive, r)),
        ICond::Or(xs) => xs
            .iter()
            .any(|x| has_hidden_positive(x, false, positive, r)),
        ICond::Quant { body, .. } => has_hidden_positive(body, false, positive, r),
        ICond::Eq(..) => false,
    }
}

struct Join<'a> {
    atoms: Vec<&'a IAtom>,
    /// Semi-naive evaluation applies: a binding is new only if it uses an atom reached in the
    /// previous iteration.
    semi_naive: bool,
    /// Per parameter: membership of each object in its type.
    allowed: Vec<Vec<bool>>,
    n_params: usize,
}

/// Enumerates the bindings that match join atoms `k..` with reached atoms; `fresh`: some atom
/// matched so far was reached at or after iteration `since`.
#[allow(clippy::too_many_arguments)]
fn join_rec(
    j: &Join,
    atoms: &Atoms,
    k: usize,
    b: &mut Vec<u32>,
    act: &IAction,
    since: u32,
    fresh: bool,
    out: &mut Bindings,
) {
    if k == j.atoms.len() {
        if fresh {
            fill_rest(j, 0, b, act, out);
        }
        return;
    }
    let a = j.atoms[k];
    let mut newly: Vec<u32> = Vec::with_capacity(a.args.len());
    // Candidates: through the index on the first argument already known, else all reached atoms.
    let known = a.args.iter().enumerate().find_map(|(pos, &t)| match t {
        T::O(o) => Some((pos, o)),
        T::V(v) if b[v as usize] != UNBOUND => Some((pos, b[v as usize])),
        T::V(_) => None,
    });
    let candidates: &[u32] = match known {
        Some((pos, o)) => atoms
            .by_arg
            .get(&(a.pred, pos as u32, o))
            .map(Vec::as_slice)
            .unwrap_or(&[]),
        None => &atoms.by_pred[a.pred as usize],
    };
    for &id in candidates {
        if out.n >= out.cap {
            return;
        }
        let args = &atoms.keys[id as usize][1..];
        let mut ok = true;
        for (&t, &o) in a.args.iter().zip(args) {
            match t {
                T::O(c) => ok = c == o,
                T::V(v) => {
                    let vu = v as usize;
                    if b[vu] == UNBOUND {
                        if vu < j.n_params && j.allowed[vu][o as usize] {
                            b[vu] = o;
                            newly.push(v);
                        } else {
                            ok = false;
                        }
                    } else {
                        ok = b[vu] == o;
                    }
                }
            }
            if !ok {
                break;
            }
        }
        if ok {
            let fresh = fresh || atoms.stamp[id as usize] >= since;
            join_rec(j, atoms, k + 1, b, act, since, fresh, out);
        }
        for v in newly.drain(..) {
            b[v as usize] = UNBOUND;
        }
    }
}

/// Candidate bindings of one schema, stored flat (`n` bindings of `n_params` objects each).
struct Bindings {
    flat: Vec<u32>,
    n: usize,
    /// Stop enumerating at this many ([`Limits::max_bindings`]).
    cap: usize,
}

fn fill_rest(j: &Join, p: usize, b: &mut Vec<u32>, act: &IAction, out: &mut Bindings) {
    if out.n >= out.cap {
        return;
    }
    if p == j.n_params {
        out.flat.extend_from_slice(&b[..j.n_params]);
        out.n += 1;
        return;
    }
    if b[p] != UNBOUND {
        fill_rest(j, p + 1, b, act, out);
        return;
    }
    for &o in &act.param_objects[p] {
        b[p] = o;
        fill_rest(j, p + 1, b, act, out);
    }
    b[p] = UNBOUND;
}

type Piece = (Gc, Vec<u32>, Vec<u32>, f64);
type Dist = Vec<(f64, Vec<Piece>)>;
type PieceKey = (Gc, Vec<u32>, Vec<u32>, u64);

/// Canonical form of one outcome: effects grouped by condition, add-wins-over-delete applied,
/// no-op effects dropped; sorted by condition.
fn canon_pieces(mut pieces: Vec<Piece>) -> Vec<Piece> {
    pieces.retain(|p| p.0 != Gc::False);
    // Group by condition: a stable sort brings equal conditions together (cheap when all are
    // `True`, the common case).
    pieces.sort_by(|a, b| a.0.cmp(&b.0));
    let mut groups: Vec<Piece> = Vec::with_capacity(pieces.len());
    for (c, add, del, rw) in pieces {
        match groups.last_mut() {
            Some(g) if g.0 == c => {
                g.1.extend(add);
                g.2.extend(del);
                g.3 += rw;
            }
            _ => groups.push((c, add, del, rw)),
        }
    }
    for g in &mut groups {
        g.1.sort_unstable();
        g.1.dedup();
        g.2.sort_unstable();
        g.2.dedup();
    }
    // `True` sorts first: its adds win over every delete of the outcome.
    let always_add: Vec<u32> = match groups.first() {
        Some(g) if g.0 == Gc::True => g.1.clone(),
        _ => Vec::new(),
    };
    groups.retain_mut(|(_, add, del, rw)| {
        del.retain(|d| add.binary_search(d).is_err() && always_add.binary_search(d).is_err());
        if *rw == 0.0 {
            *rw = 0.0; // normalises -0.0
        }
        !(add.is_empty() && del.is_empty() && *rw == 0.0)
    });
    groups
}

/// Merges identical outcomes (summing probabilities) and drops zero-probability ones, keeping
/// first-appearance order.
fn merge(dist: Dist) -> Dist {
    let mut out: Dist = Vec::with_capacity(dist.len());
    let mut seen: HashMap<Vec<PieceKey>, usize> = HashMap::new();
    let key = |pieces: &[Piece]| -> Vec<PieceKey> {
        pieces
            .iter()
            .map(|(c, a, d, r)| (c.clone(), a.clone(), d.clone(), r.to_bits()))
            .collect()
    };
    for (p, pieces) in dist {
        if p <= 0.0 {
            continue;
        }
        let pieces = canon_pieces(pieces);
        // Few outcomes: a linear scan; many: a hash index over the canonical pieces.
        const LINEAR: usize = 16;
        let found = if out.len() <= LINEAR {
            out.iter().position(|(_, q)| *q == pieces)
        } else {
            if seen.is_empty() {
                for (i, (_, q)) in out.iter().enumerate() {
                    seen.insert(key(q), i);
                }
            }
            seen.get(&key(&pieces)).copied()
        };
        match found {
            Some(i) => out[i].0 += p,
            None => {
                if !seen.is_empty() {
                    seen.insert(key(&pieces), out.len());
                }
                out.push((p, pieces));
            }
        }
    }
    out
}

fn flatten(e: &Ge, ctx: &Gc, map: &[u32], span: Span, g: &Grounder) -> Result<Dist, Diagnostic> {
    let unit = |piece: Option<Piece>| Ok(vec![(1.0, piece.into_iter().collect())]);
    match e {
        Ge::Add(a) => match map[*a as usize] {
            UNBOUND => unit(None),
            f => unit(Some((ctx.clone(), vec![f], vec![], 0.0))),
        },
        Ge::Del(a) => match map[*a as usize] {
            UNBOUND => unit(None),
            f => unit(Some((ctx.clone(), vec![], vec![f], 0.0))),
        },
        Ge::Reward(r) => unit(Some((ctx.clone(), vec![], vec![], *r))),
        Ge::When(c, e) => {
            let c = gc_and(vec![ctx.clone(), remap(c, map)]);
            if c == Gc::False {
                unit(None)
            } else {
                flatten(e, &c, map, span, g)
            }
        }
        Ge::And(es) => {
            let mut acc: Dist = vec![(1.0, vec![])];
            for e in es {
                let d = flatten(e, ctx, map, span, g)?;
                if d.len() == 1 {
                    for (_, pieces) in acc.iter_mut() {
                        pieces.extend(d[0].1.iter().cloned());
                    }
                    continue;
                }
                if acc.len().saturating_mul(d.len()) > g.limits.max_outcomes {
                    return Err(g.dsrc.diag(
                        span,
                        format!(
                            "a ground action of this schema has more than {} outcomes \
                             (limit --max-outcomes)",
                            g.limits.max_outcomes
                        ),
                    ));
                }
                let mut next = Vec::with_capacity(acc.len() * d.len());
                for (p, a) in &acc {
                    for (q, b) in &d {
                        let mut pieces = a.clone();
                        pieces.extend(b.iter().cloned());
                        next.push((p * q, pieces));
                    }
                }
                acc = merge(next);
            }
            Ok(acc)
        }
        Ge::Prob(bs) => {
            let mut out: Dist = Vec::new();
            let mut total = 0.0;
            for (p, e) in bs {
                total += p;
                for (q, pieces) in flatten(e, ctx, map, span, g)? {
                    out.push((p * q, pieces));
                }
            }
            let rest = 1.0 - total;
            if rest > PROB_TOLERANCE {
                out.push((rest, vec![]));
            }
            Ok(merge(out))
        }
    }
}

/// Grounds `problem` of `domain` into a [`Task`] (see the module doc for the steps), with the
/// default [`Limits`].
pub fn ground(domain: &Domain, problem: &Problem) -> Result<Task, Diagnostic> {
    let mut hit = None;
    ground_with(domain, problem, true, &Limits::default(), &mut hit)
}

/// [`ground`] with explicit [`Limits`]; a limit reached is [`crate::LoadError::Limit`], any other
/// error [`crate::LoadError::Diagnostic`].
pub fn ground_limited(
    domain: &Domain,
    problem: &Problem,
    limits: &Limits,
) -> Result<Task, crate::LoadError> {
    let mut hit = None;
    ground_with(domain, problem, true, limits, &mut hit).map_err(|d| match hit {
        Some(flag) => crate::LoadError::Limit {
            flag,
            message: d.to_string(),
        },
        None => crate::LoadError::Diagnostic(Box::new(d)),
    })
}

/// [`ground`], with semi-naive evaluation of the reachability fixpoint switchable (for tests);
/// `hit` receives the flag of the limit that stopped grounding, if one did.
fn ground_with(
    domain: &Domain,
    problem: &Problem,
    semi_naive: bool,
    limits: &Limits,
    hit: &mut Option<&'static str>,
) -> Result<Task, Diagnostic> {
    let r = resolve(domain, problem)?;
    let mut g = Grounder {
        limits: *limits,
        work: 0,
        limit_hit: None,
        r: &r,
        atoms: Atoms {
            index: HashMap::new(),
            keys: Vec::new(),
            reached: Vec::new(),
            stamp: Vec::new(),
            by_pred: vec![Vec::new(); r.pred_names.len()],
            by_arg: HashMap::new(),
        },
        key: Vec::new(),
        dsrc: &domain.source,
    };
    for (p, args) in &r.init {
        let mut key = Vec::with_capacity(args.len() + 1);
        key.push(*p);
        key.extend_from_slice(args);
        let id = g.atoms.intern(&key);
        g.atoms.reach(id, 0);
    }

    let n_objects = r.object_names.len();
    let joins: Vec<Join> = r
        .actions
        .iter()
        .map(|a| {
            let mut atoms = Vec::new();
            let mut semi_naive = true;
            if let Some(pre) = &a.pre {
                join_atoms(pre, &mut atoms);
                semi_naive = !has_hidden_positive(pre, true, true, &r);
            }
            let allowed = a
                .param_objects
                .iter()
                .map(|objs| {
                    let mut m = vec![false; n_objects];
                    objs.iter().for_each(|&o| m[o as usize] = true);
                    m
                })
                .collect();
            Join {
                atoms: order_atoms(atoms, &r),
                semi_naive,
                allowed,
                n_params: a.param_objects.len(),
            }
        })
        .collect();

    // Relaxed reachability fixpoint.
    let mut seen: Vec<HashSet<Vec<u32>>> = vec![HashSet::new(); r.actions.len()];
    let mut acts: Vec<GAct> = Vec::new();
    let mut bindings = Bindings {
        flat: Vec::new(),
        n: 0,
        cap: limits.max_bindings,
    };
    // Size of the ground actions kept so far (see `Limits::max_ground_size`).
    let mut kept: usize = 0;
    let mut it: u32 = 0;
    loop {
        it += 1;
        let mut changed = false;
        for (s, act) in r.actions.iter().enumerate() {
            bindings.flat.clear();
            bindings.n = 0;
            let mut b = vec![UNBOUND; act.n_vars.max(act.param_objects.len())];
            // Iteration `it` sees atoms reached up to iteration it-1; semi-naive: only bindings
            // using one reached in it-1 can be new (all are new in the first iteration).
            let j = &joins[s];
            let fresh = it == 1 || !j.semi_naive || !semi_naive;
            join_rec(j, &g.atoms, 0, &mut b, act, it - 1, fresh, &mut bindings);
            if bindings.n >= limits.max_bindings {
                *hit = Some("--max-bindings");
                return Err(domain.source.diag(
                    domain.actions[s].name.span,
                    format!(
                        "action `{}` has more than {} candidate instantiations (limit \
                         --max-bindings): constrain its parameters with preconditions or types",
                        act.name, limits.max_bindings
                    ),
                ));
            }
            let np = act.param_objects.len();
            for k in 0..bindings.n {
                let args = &bindings.flat[k * np..(k + 1) * np];
                if seen[s].contains(args) {
                    continue;
                }
                let mut b = vec![UNBOUND; act.n_vars.max(args.len())];
                b[..args.len()].copy_from_slice(args);
                g.work = 0;
                let pre = match &act.pre {
                    Some(c) => g.cond(c, &mut b),
                    None => Gc::True,
                };
                let over = |g: &Grounder, hit: &mut Option<&'static str>| {
                    *hit = g.limit_hit;
                    domain.source.diag(
                        domain.actions[s].name.span,
                        format!(
                            "grounding action `{}` needs more than {} condition and effect \
                             nodes (limit --max-ground-size)",
                            act.name, limits.max_ground_size
                        ),
                    )
                };
                if g.limit_hit.is_some() {
                    return Err(over(&g, hit));
                }
                if !possible(&pre, &g.atoms.reached) {
                    continue;
                }
                let eff = match &act.eff {
                    Some(e) => match g.effect(e, &mut b) {
                        Ok(_) if g.limit_hit.is_some() => return Err(over(&g, hit)),
                        Ok(e) => e,
                        Err(_) if g.limit_hit.is_some() => return Err(over(&g, hit)),
                        Err(d) => return Err(d),
                    },
                    None => Ge::And(vec![]),
                };
                kept += gc_size(&pre) + ge_size(&eff) + args.len();
                if kept > limits.max_ground_size {
                    g.limit_hit = Some("--max-ground-size");
                    return Err(over(&g, hit));
                }
                seen[s].insert(args.to_vec());
                acts.push(GAct {
                    schema: s,
                    args: args.to_vec(),
                    pre,
                    eff,
                    done: false,
                });
                changed = true;
            }
        }
        for a in acts.iter_mut().filter(|a| !a.done) {
            a.done = Grounder::relax(&mut g.atoms, &a.eff, it, &mut changed);
        }
        if !changed {
            break;
        }
    }

    // Fluent facts: reached atoms of fluent predicates, sorted by predicate then arguments.
    let mut fluent: Vec<u32> = (0..g.atoms.keys.len() as u32)
        .filter(|&id| {
            g.atoms.reached[id as usize] && !r.pred_static[g.atoms.keys[id as usize][0] as usize]
        })
        .collect();
    fluent.sort_by(|&a, &b| g.atoms.keys[a as usize].cmp(&g.atoms.keys[b as usize]));
    let mut map = vec![UNBOUND; g.atoms.keys.len()];
    for (i, &id) in fluent.iter().enumerate() {
        map[id as usize] = i as u32;
    }
    let fact_name = |id: u32| {
        let key = &g.atoms.keys[id as usize];
        let mut s = format!("({}", r.pred_names[key[0] as usize]);
        for &o in &key[1..] {
            s.push(' ');
            s.push_str(&r.object_names[o as usize]);
        }
        s.push(')');
        s
    };
    let facts: Vec<String> = fluent.iter().map(|&id| fact_name(id)).collect();
    let mut init = State::empty(facts.len());
    for (p, args) in &r.init {
        let key: Vec<u32> = std::iter::once(*p).chain(args.iter().copied()).collect();
        if let Some(&id) = g.atoms.index.get(key.as_slice())
            && map[id as usize] != UNBOUND
        {
            init.set(map[id as usize], true);
        }
    }

    // Goal.
    let goal = match &r.goal {
        Some(c) => {
            let mut b = vec![UNBOUND; r.goal_vars];
            g.work = 0;
            let gc = g.cond(c, &mut b);
            if g.limit_hit.is_some() {
                *hit = g.limit_hit;
                return Err(problem.source.diag(
                    problem
                        .goal
                        .as_ref()
                        .map(|g| g.span())
                        .unwrap_or(problem.span),
                    format!(
                        "the goal expands to more than {} quantifier instances (limit \
                         --max-ground-size)",
                        limits.max_ground_size
                    ),
                ));
            }
            // Atoms interned only now were never reached.
            map.resize(g.atoms.keys.len(), UNBOUND);
            if !possible(&gc, &g.atoms.reached) {
                let span = problem
                    .goal
                    .as_ref()
                    .map(|g| g.span())
                    .unwrap_or(problem.span);
                let missing = r.goal_atoms.iter().find_map(|(a, _)| {
                    let key: Vec<u32> = std::iter::once(a.pred)
                        .chain(a.args.iter().map(|&t| value(t, &[])))
                        .collect();
                    let hit = g
                        .atoms
                        .index
                        .get(key.as_slice())
                        .is_some_and(|&id| g.atoms.reached[id as usize]);
                    (!hit).then(|| {
                        let mut s = format!("({}", r.pred_names[a.pred as usize]);
                        for &o in &key[1..] {
                            s.push(' ');
                            s.push_str(&r.object_names[o as usize]);
                        }
                        s + ")"
                    })
                });
                let msg = match missing {
                    Some(f) => format!(
                        "goal cannot be reached even in the delete relaxation: {f} is never true"
                    ),
                    None => "goal cannot be reached even in the delete relaxation".to_string(),
                };
                return Err(problem.source.diag(span, msg));
            }
            remap(&gc, &map)
        }
        None => Gc::True,
    };

    // Ground actions.
    let mut actions = Vec::with_capacity(acts.len());
    acts.sort_by(|a, b| (a.schema, &a.args).cmp(&(b.schema, &b.args)));
    let mut has_reward_effects = false;
    for a in &acts {
        let pre = remap(&a.pre, &map);
        if pre == Gc::False {
            continue;
        }
        let span = domain.actions[a.schema].span;
        let dist = match flatten(&a.eff, &Gc::True, &map, span, &g) {
            Ok(d) => merge(d),
            Err(d) => {
                if d.message.ends_with("(limit --max-outcomes)") {
                    *hit = Some("--max-outcomes");
                }
                return Err(d);
            }
        };
        let outcomes: Vec<Outcome> = dist
            .into_iter()
            .map(|(prob, pieces)| Outcome {
                prob,
                effects: pieces
                    .into_iter()
                    .map(|(c, add, del, reward)| {
                        has_reward_effects |= reward != 0.0;
                        Effect {
                            cond: to_condition(&c),
                            add,
                            del,
                            reward,
                        }
                    })
                    .collect(),
            })
            .collect();
        let args: Vec<String> = a
            .args
            .iter()
            .map(|&o| r.object_names[o as usize].clone())
            .collect();
        let schema_name = &r.actions[a.schema].name;
        let name = if args.is_empty() {
            schema_name.clone()
        } else {
            format!("{schema_name} {}", args.join(" "))
        };
        actions.push(GroundAction {
            name,
            schema: a.schema,
            args,
            pre: to_condition(&pre),
            outcomes,
        });
    }

    Ok(Task {
        domain: domain.name.text.clone(),
        problem: problem.name.text.clone(),
        facts,
        actions,
        init,
        goal: to_condition(&goal),
        goal_reward: problem.goal_reward.map(|g| g.0).unwrap_or(0.0),
        metric: match problem.metric {
            Some(crate::ast::MetricDecl::MaximizeReward) => Metric::MaximizeReward,
            Some(crate::ast::MetricDecl::MinimizeReward) => Metric::MinimizeReward,
            None => Metric::None,
        },
        has_rewards: r.has_reward_requirement || has_reward_effects,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn semi_naive_fixpoint_equals_naive() {
        let nodes: Vec<String> = (0..12).map(|i| format!("n{i}")).collect();
        let edges: String = (0..11)
            .map(|i| format!("(edge n{i} n{})", i + 1))
            .chain(["(edge n5 n2)".to_string(), "(edge n11 n0)".to_string()])
            .collect();
        let src = format!(
            "(define (domain chain) (:requirements :adl :probabilistic-effects)
              (:types n) (:predicates (at ?x - n) (edge ?x ?y - n) (mark ?x - n) (lit ?x - n))
              (:action go :parameters (?x ?y - n) :precondition (and (at ?x) (edge ?x ?y))
                 :effect (and (at ?y) (when (mark ?x) (probabilistic 0.5 (lit ?y)))))
              (:action mark :parameters (?x - n) :precondition (and (at ?x) (not (lit ?x)))
                 :effect (mark ?x))
              (:action jump :parameters (?x ?y - n) :precondition (and (lit ?x) (or (mark ?y) (edge ?y ?x)))
                 :effect (at ?y)))
            (define (problem p) (:domain chain) (:objects {} - n) (:init (at n0) {edges})
              (:goal (lit n11)))",
            nodes.join(" ")
        );
        let ast = crate::parse(&src, "chain.pddl").unwrap();
        let (d, p) = (&ast.domains[0], &ast.problems[0]);
        let l = Limits::default();
        let fast = ground_with(d, p, true, &l, &mut None).unwrap();
        let slow = ground_with(d, p, false, &l, &mut None).unwrap();
        assert_eq!(format!("{fast:?}"), format!("{slow:?}"));
        assert_eq!(fast.facts.len(), 12 * 3);
        assert!(fast.actions.iter().any(|a| a.name == "jump n5 n2"));
    }

    #[test]
    fn conjunction_simplifies_to_literals() {
        let c = gc_and(vec![
            lit(3, true),
            Gc::True,
            gc_and(vec![lit(1, true), lit(2, false)]),
            lit(3, true),
        ]);
        assert_eq!(c, Gc::Lits(vec![1, 3], vec![2]));
        assert_eq!(gc_and(vec![lit(1, true), lit(1, false)]), Gc::False);
        assert_eq!(gc_and(vec![]), Gc::True);
        assert_eq!(gc_and(vec![Gc::False, lit(1, true)]), Gc::False);
    }

    #[test]
    fn negation_normal_form() {
        // not (a and not b) = (not a) or b
        let c = gc_not(Gc::Lits(vec![1], vec![2]));
        assert_eq!(
            c,
            Gc::Or(vec![Gc::Lits(vec![], vec![1]), Gc::Lits(vec![2], vec![])])
        );
        // not (a or b) = (not a) and (not b)
        let c = gc_not(gc_or(vec![lit(1, true), lit(2, true)]));
        assert_eq!(c, Gc::Lits(vec![], vec![1, 2]));
        assert_eq!(gc_or(vec![Gc::False, lit(4, true)]), lit(4, true));
        assert_eq!(gc_or(vec![Gc::True, lit(4, true)]), Gc::True);
        assert_eq!(gc_or(vec![]), Gc::False);
    }

    #[test]
    fn relaxed_possibility_ignores_negative_literals() {
        let reached = [true, false];
        assert!(possible(&Gc::Lits(vec![0], vec![0]), &reached));
        assert!(!possible(&Gc::Lits(vec![1], vec![]), &reached));
        assert!(possible(
            &Gc::Or(vec![lit(1, true), lit(0, false)]),
            &reached
        ));
    }

    #[test]
    fn remap_folds_unreachable_atoms() {
        let map = [0, UNBOUND, 1];
        assert_eq!(remap(&Gc::Lits(vec![0, 1], vec![]), &map), Gc::False);
        assert_eq!(
            remap(&Gc::Lits(vec![2], vec![1]), &map),
            Gc::Lits(vec![1], vec![])
        );
        assert_eq!(remap(&Gc::Lits(vec![], vec![1]), &map), Gc::True);
    }

    #[test]
    fn merge_groups_effects_and_outcomes() {
        let dist: Dist = vec![
            (
                0.25,
                vec![
                    (Gc::True, vec![1], vec![], 0.0),
                    (Gc::True, vec![], vec![2], -1.0),
                ],
            ),
            (
                0.25,
                vec![
                    (Gc::True, vec![], vec![2], -1.0),
                    (Gc::True, vec![1], vec![], 0.0),
                ],
            ),
            (
                0.5,
                vec![
                    (Gc::True, vec![3], vec![3], 0.0),
                    (lit(5, true), vec![], vec![], 0.0),
                ],
            ),
            (0.0, vec![(Gc::True, vec![4], vec![], 0.0)]),
        ];
        let m = merge(dist);
        assert_eq!(m.len(), 2);
        assert_eq!(m[0], (0.5, vec![(Gc::True, vec![1], vec![2], -1.0)]));
        // Add wins over delete; a no-op conditional effect is dropped.
        assert_eq!(m[1], (0.5, vec![(Gc::True, vec![3], vec![], 0.0)]));
    }
}
