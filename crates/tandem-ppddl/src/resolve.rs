//! Name resolution and checking: the AST of a domain and problem to indexed schemas.
//!
//! Types, objects (domain constants first, then problem objects), predicates and functions get
//! dense indices; every name, arity and argument type is checked here, so the grounder works on
//! indices only. Errors are [`Diagnostic`]s at the offending span.

use crate::ast::*;
use crate::diag::{Diagnostic, Source, Span};
use std::collections::HashMap;

/// Index of the root type `object`.
pub(crate) const OBJECT: u32 = 0;

/// A term after resolution: a variable slot or an object index.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum T {
    /// Variable slot in the binding array.
    V(u32),
    /// Object index.
    O(u32),
}

/// A resolved atom.
#[derive(Clone, Debug)]
pub(crate) struct IAtom {
    pub pred: u32,
    pub args: Vec<T>,
}

/// A quantified variable: its slot and the objects it ranges over.
pub(crate) type QVar = (u32, Vec<u32>);

/// A resolved condition.
#[derive(Clone, Debug)]
pub(crate) enum ICond {
    Atom(IAtom),
    Not(Box<ICond>),
    And(Vec<ICond>),
    Or(Vec<ICond>),
    Eq(T, T),
    Quant {
        forall: bool,
        vars: Vec<QVar>,
        body: Box<ICond>,
    },
}

/// A resolved numeric expression (reward amounts).
#[derive(Clone, Debug)]
pub(crate) enum INum {
    C(f64),
    F(u32, Vec<T>, Span),
    Bin(BinOp, Box<INum>, Box<INum>, Span),
    Neg(Box<INum>),
}

/// A resolved effect.
#[derive(Clone, Debug)]
pub(crate) enum IEff {
    And(Vec<IEff>),
    Add(IAtom),
    Del(IAtom),
    When(ICond, Box<IEff>),
    Forall(Vec<QVar>, Box<IEff>),
    Prob(Vec<(f64, IEff)>),
    Reward(f64, INum),
}

/// A resolved action schema.
#[derive(Clone, Debug)]
pub(crate) struct IAction {
    pub name: String,
    /// Per parameter: the objects of its type, ascending.
    pub param_objects: Vec<Vec<u32>>,
    /// Number of variable slots (parameters first, then quantified variables).
    pub n_vars: usize,
    pub pre: Option<ICond>,
    pub eff: Option<IEff>,
}

/// Everything the grounder needs, by index.
pub(crate) struct Resolved {
    pub object_names: Vec<String>,
    pub pred_names: Vec<String>,
    pub pred_static: Vec<bool>,
    pub func_names: Vec<String>,
    pub actions: Vec<IAction>,
    /// Initial facts `(pred, args)`, duplicates removed.
    pub init: Vec<(u32, Vec<u32>)>,
    /// Static function values.
    pub fn_values: HashMap<(u32, Vec<u32>), f64>,
    pub goal: Option<ICond>,
    /// Variable slots the goal's quantifiers need.
    pub goal_vars: usize,
    pub goal_atoms: Vec<(IAtom, Span)>,
    pub has_reward_requirement: bool,
}

struct Types {
    index: HashMap<String, u32>,
    /// Reflexive-transitive supertypes of each type, ascending.
    supers: Vec<Vec<u32>>,
}

impl Types {
    fn is_sub(&self, a: u32, b: u32) -> bool {
        b == OBJECT || self.supers[a as usize].binary_search(&b).is_ok()
    }

    /// Whether some type of `a` is a subtype of some type of `b`.
    fn fits(&self, a: &[u32], b: &[u32]) -> bool {
        a.iter().any(|&x| b.iter().any(|&y| self.is_sub(x, y)))
    }

    /// Whether the two type sets overlap (one is a subtype of the other).
    fn compatible(&self, a: &[u32], b: &[u32]) -> bool {
        a.iter()
            .any(|&x| b.iter().any(|&y| self.is_sub(x, y) || self.is_sub(y, x)))
    }
}

struct Decl {
    params: Vec<Vec<u32>>,
}

struct Scope {
    /// (name, slot, types)
    vars: Vec<(String, u32, Vec<u32>)>,
    next: u32,
    max: u32,
}

struct Resolver {
    types: Types,
    type_names: Vec<String>,
    objects: HashMap<String, u32>,
    n_constants: usize,
    object_types: Vec<Vec<u32>>,
    type_objects: Vec<Vec<u32>>,
    preds: HashMap<String, u32>,
    pred_decls: Vec<Decl>,
    funcs: HashMap<String, u32>,
    func_decls: Vec<Decl>,
}

fn plural(n: usize, w: &str) -> String {
    if n == 1 {
        format!("{n} {w}")
    } else {
        format!("{n} {w}s")
    }
}

impl Resolver {
    fn type_ref(&self, src: &Source, t: &TypeRef) -> Result<Vec<u32>, Diagnostic> {
        if t.is_empty() {
            return Ok(vec![OBJECT]);
        }
        t.iter()
            .map(|n| {
                self.types
                    .index
                    .get(&n.text)
                    .copied()
                    .ok_or_else(|| src.diag(n.span, format!("unknown type `{}`", n.text)))
            })
            .collect()
    }

    fn type_list(&self, ts: &[u32]) -> String {
        let names: Vec<&str> = ts
            .iter()
            .map(|&t| self.type_names[t as usize].as_str())
            .collect();
        if names.len() == 1 {
            names[0].to_string()
        } else {
            format!("(either {})", names.join(" "))
        }
    }

    fn objects_of(&self, ts: &[u32]) -> Vec<u32> {
        let mut v: Vec<u32> = ts
            .iter()
            .flat_map(|&t| self.type_objects[t as usize].iter().copied())
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// Resolves a term in the domain (`in_domain`: only constants are visible) or problem.
    fn term(
        &self,
        src: &Source,
        t: &Term,
        scope: &Scope,
        in_domain: bool,
    ) -> Result<(T, Vec<u32>), Diagnostic> {
        match t {
            Term::Var(n) => scope
                .vars
                .iter()
                .rev()
                .find(|(v, _, _)| *v == n.text)
                .map(|(_, slot, ty)| (T::V(*slot), ty.clone()))
                .ok_or_else(|| src.diag(n.span, format!("unknown variable `{}`", n.text))),
            Term::Const(n) => match self.objects.get(&n.text) {
                Some(&o) if !in_domain || (o as usize) < self.n_constants => {
                    Ok((T::O(o), self.object_types[o as usize].clone()))
                }
                _ if in_domain => Err(src.diag(
                    n.span,
                    format!("unknown constant `{}` (declare it in :constants)", n.text),
                )),
                _ => Err(src.diag(n.span, format!("unknown object `{}`", n.text))),
            },
        }
    }

    /// Checks a predicate or function application's name, arity and argument types.
    #[allow(clippy::too_many_arguments)]
    fn application(
        &self,
        src: &Source,
        name: &Name,
        args: &[Term],
        span: Span,
        scope: &Scope,
        in_domain: bool,
        is_fn: bool,
    ) -> Result<(u32, Vec<T>), Diagnostic> {
        let (table, decls, what) = if is_fn {
            (&self.funcs, &self.func_decls, "function")
        } else {
            (&self.preds, &self.pred_decls, "predicate")
        };
        let Some(&id) = table.get(&name.text) else {
            return Err(src.diag(name.span, format!("unknown {what} `{}`", name.text)));
        };
        let decl = &decls[id as usize];
        if decl.params.len() != args.len() {
            return Err(src.diag(
                span,
                format!(
                    "arity mismatch: {what} `{}` takes {}, found {}",
                    name.text,
                    plural(decl.params.len(), "argument"),
                    args.len()
                ),
            ));
        }
        let mut out = Vec::with_capacity(args.len());
        for (i, (a, want)) in args.iter().zip(&decl.params).enumerate() {
            let (t, have) = self.term(src, a, scope, in_domain)?;
            let ok = match t {
                T::V(_) => self.types.compatible(&have, want),
                T::O(_) => self.types.fits(&have, want),
            };
            if !ok {
                return Err(src.diag(
                    a.name().span,
                    format!(
                        "type mismatch: argument {} of `{}` must be of type {}, but `{}` is of type {}",
                        i + 1,
                        name.text,
                        self.type_list(want),
                        a.name().text,
                        self.type_list(&have)
                    ),
                ));
            }
            out.push(t);
        }
        Ok((id, out))
    }

    fn atom(
        &self,
        src: &Source,
        a: &Atom,
        scope: &Scope,
        in_domain: bool,
    ) -> Result<IAtom, Diagnostic> {
        let (pred, args) =
            self.application(src, &a.pred, &a.args, a.span, scope, in_domain, false)?;
        Ok(IAtom { pred, args })
    }

    fn bind(
        &self,
        src: &Source,
        vars: &[Typed],
        scope: &mut Scope,
    ) -> Result<Vec<QVar>, Diagnostic> {
        let mut out = Vec::new();
        for (i, v) in vars.iter().enumerate() {
            if vars[..i].iter().any(|w| w.name.text == v.name.text) {
                return Err(src.diag(
                    v.name.span,
                    format!("duplicate definition of variable `{}`", v.name.text),
                ));
            }
            let ty = self.type_ref(src, &v.ty)?;
            let slot = scope.next;
            scope.next += 1;
            scope.max = scope.max.max(scope.next);
            out.push((slot, self.objects_of(&ty)));
            scope.vars.push((v.name.text.clone(), slot, ty));
        }
        Ok(out)
    }

    fn unbind(scope: &mut Scope, n: usize) {
        for _ in 0..n {
            scope.vars.pop();
            scope.next -= 1;
        }
    }

    fn cond(
        &self,
        src: &Source,
        g: &Gd,
        scope: &mut Scope,
        in_domain: bool,
    ) -> Result<ICond, Diagnostic> {
        Ok(match g {
            Gd::And(gs, _) => ICond::And(
                gs.iter()
                    .map(|g| self.cond(src, g, scope, in_domain))
                    .collect::<Result<_, _>>()?,
            ),
            Gd::Or(gs, _) => ICond::Or(
                gs.iter()
                    .map(|g| self.cond(src, g, scope, in_domain))
                    .collect::<Result<_, _>>()?,
            ),
            Gd::Not(g, _) => ICond::Not(Box::new(self.cond(src, g, scope, in_domain)?)),
            Gd::Imply(a, b, _) => ICond::Or(vec![
                ICond::Not(Box::new(self.cond(src, a, scope, in_domain)?)),
                self.cond(src, b, scope, in_domain)?,
            ]),
            Gd::Exists(vs, body, _) | Gd::Forall(vs, body, _) => {
                let vars = self.bind(src, vs, scope)?;
                let body = self.cond(src, body, scope, in_domain);
                Self::unbind(scope, vs.len());
                ICond::Quant {
                    forall: matches!(g, Gd::Forall(..)),
                    vars,
                    body: Box::new(body?),
                }
            }
            Gd::Eq(a, b, _) => ICond::Eq(
                self.term(src, a, scope, in_domain)?.0,
                self.term(src, b, scope, in_domain)?.0,
            ),
            Gd::Atom(a) => ICond::Atom(self.atom(src, a, scope, in_domain)?),
        })
    }

    fn num(&self, src: &Source, e: &NumExpr, scope: &Scope) -> Result<INum, Diagnostic> {
        Ok(match e {
            NumExpr::Num(v, _) => INum::C(*v),
            NumExpr::Fn(f, args, span) => {
                let (id, ts) = self.application(src, f, args, *span, scope, true, true)?;
                INum::F(id, ts, *span)
            }
            NumExpr::Bin(op, a, b, span) => INum::Bin(
                *op,
                Box::new(self.num(src, a, scope)?),
                Box::new(self.num(src, b, scope)?),
                *span,
            ),
            NumExpr::Neg(a, _) => INum::Neg(Box::new(self.num(src, a, scope)?)),
        })
    }

    fn effect(&self, src: &Source, e: &EffectExpr, scope: &mut Scope) -> Result<IEff, Diagnostic> {
        Ok(match e {
            EffectExpr::And(es, _) => IEff::And(
                es.iter()
                    .map(|e| self.effect(src, e, scope))
                    .collect::<Result<_, _>>()?,
            ),
            EffectExpr::Add(a) => IEff::Add(self.atom(src, a, scope, true)?),
            EffectExpr::Del(a, _) => IEff::Del(self.atom(src, a, scope, true)?),
            EffectExpr::When(c, e, _) => IEff::When(
                self.cond(src, c, scope, true)?,
                Box::new(self.effect(src, e, scope)?),
            ),
            EffectExpr::Forall(vs, e, _) => {
                let vars = self.bind(src, vs, scope)?;
                let body = self.effect(src, e, scope);
                Self::unbind(scope, vs.len());
                IEff::Forall(vars, Box::new(body?))
            }
            EffectExpr::Probabilistic(bs, _) => IEff::Prob(
                bs.iter()
                    .map(|(p, e)| Ok((*p, self.effect(src, e, scope)?)))
                    .collect::<Result<_, Diagnostic>>()?,
            ),
            EffectExpr::Reward { sign, amount, .. } => {
                IEff::Reward(*sign, self.num(src, amount, scope)?)
            }
        })
    }
}

fn mark_fluents(e: &IEff, fluent: &mut [bool]) {
    match e {
        IEff::And(es) => es.iter().for_each(|e| mark_fluents(e, fluent)),
        IEff::Add(a) | IEff::Del(a) => fluent[a.pred as usize] = true,
        IEff::When(_, e) | IEff::Forall(_, e) => mark_fluents(e, fluent),
        IEff::Prob(bs) => bs.iter().for_each(|(_, e)| mark_fluents(e, fluent)),
        IEff::Reward(..) => {}
    }
}

fn has_requirement(reqs: &[(Requirement, Span)], r: &[Requirement]) -> bool {
    reqs.iter().any(|(q, _)| r.contains(q))
}

/// Resolves and checks `domain` and `problem`.
pub(crate) fn resolve(domain: &Domain, problem: &Problem) -> Result<Resolved, Diagnostic> {
    let dsrc: &Source = &domain.source;
    let psrc: &Source = &problem.source;
    if problem.domain.text != domain.name.text {
        return Err(psrc.diag(
            problem.domain.span,
            format!(
                "problem `{}` is for domain `{}`, not `{}`",
                problem.name.text, problem.domain.text, domain.name.text
            ),
        ));
    }

    // Types: declared names first (so a parent may be declared after its use), then parents.
    let mut type_names = vec!["object".to_string()];
    let mut index: HashMap<String, u32> = HashMap::from([("object".to_string(), OBJECT)]);
    for t in &domain.types {
        if t.name.text == "object" {
            continue;
        }
        if index.contains_key(&t.name.text) {
            return Err(dsrc.diag(
                t.name.span,
                format!("duplicate definition of type `{}`", t.name.text),
            ));
        }
        index.insert(t.name.text.clone(), type_names.len() as u32);
        type_names.push(t.name.text.clone());
    }
    let mut parents: Vec<Vec<u32>> = vec![vec![]; type_names.len()];
    for t in &domain.types {
        let child = index[&t.name.text];
        for p in &t.parents {
            let pid = match index.get(&p.text) {
                Some(&id) => id,
                None => {
                    // A parent that is only used as a parent is implicitly a subtype of object.
                    let id = type_names.len() as u32;
                    index.insert(p.text.clone(), id);
                    type_names.push(p.text.clone());
                    parents.push(vec![]);
                    id
                }
            };
            parents[child as usize].push(pid);
        }
    }
    let n_types = type_names.len();
    let mut supers = Vec::with_capacity(n_types);
    for t in 0..n_types {
        let mut seen = vec![false; n_types];
        let mut stack = vec![t as u32];
        while let Some(x) = stack.pop() {
            if !std::mem::replace(&mut seen[x as usize], true) {
                stack.extend(parents[x as usize].iter().copied());
            }
        }
        seen[OBJECT as usize] = true;
        supers.push(
            (0..n_types as u32)
                .filter(|&i| seen[i as usize])
                .collect::<Vec<_>>(),
        );
    }
    let mut r = Resolver {
        types: Types { index, supers },
        type_names,
        objects: HashMap::new(),
        n_constants: 0,
        object_types: vec![],
        type_objects: vec![],
        preds: HashMap::new(),
        pred_decls: vec![],
        funcs: HashMap::new(),
        func_decls: vec![],
    };

    // Objects: constants, then problem objects (a problem may repeat a constant with its type).
    let mut object_names = Vec::new();
    for (src, list, is_const) in [
        (dsrc, &domain.constants, true),
        (psrc, &problem.objects, false),
    ] {
        for o in list.iter() {
            let ty = r.type_ref(src, &o.ty)?;
            if let Some(&prev) = r.objects.get(&o.name.text) {
                let same = r.object_types[prev as usize] == ty;
                if !is_const && (prev as usize) < r.n_constants && same {
                    continue;
                }
                let what = if is_const { "constant" } else { "object" };
                return Err(src.diag(
                    o.name.span,
                    format!("duplicate definition of {what} `{}`", o.name.text),
                ));
            }
            r.objects
                .insert(o.name.text.clone(), object_names.len() as u32);
            object_names.push(o.name.text.clone());
            r.object_types.push(ty);
        }
        if is_const {
            r.n_constants = object_names.len();
        }
    }
    r.type_objects = (0..r.type_names.len() as u32)
        .map(|t| {
            (0..object_names.len() as u32)
                .filter(|&o| {
                    r.object_types[o as usize]
                        .iter()
                        .any(|&ot| r.types.is_sub(ot, t))
                })
                .collect()
        })
        .collect();

    // Predicates and functions.
    let mut pred_names = Vec::new();
    for p in &domain.predicates {
        if r.preds.contains_key(&p.name.text) || p.name.text == "=" {
            return Err(dsrc.diag(
                p.name.span,
                format!("duplicate definition of predicate `{}`", p.name.text),
            ));
        }
        let mut params = Vec::new();
        for (i, v) in p.params.iter().enumerate() {
            if p.params[..i].iter().any(|w| w.name.text == v.name.text) {
                return Err(dsrc.diag(
                    v.name.span,
                    format!("duplicate definition of parameter `{}`", v.name.text),
                ));
            }
            params.push(r.type_ref(dsrc, &v.ty)?);
        }
        r.preds.insert(p.name.text.clone(), pred_names.len() as u32);
        pred_names.push(p.name.text.clone());
        r.pred_decls.push(Decl { params });
    }
    let mut func_names = Vec::new();
    for f in &domain.functions {
        if f.name.text == "reward" && f.params.is_empty() {
            continue; // the built-in reward fluent may be declared
        }
        if r.funcs.contains_key(&f.name.text) {
            return Err(dsrc.diag(
                f.name.span,
                format!("duplicate definition of function `{}`", f.name.text),
            ));
        }
        let params = f
            .params
            .iter()
            .map(|v| r.type_ref(dsrc, &v.ty))
            .collect::<Result<_, _>>()?;
        r.funcs.insert(f.name.text.clone(), func_names.len() as u32);
        func_names.push(f.name.text.clone());
        r.func_decls.push(Decl { params });
    }

    // Actions.
    let mut actions: Vec<IAction> = Vec::new();
    for (k, a) in domain.actions.iter().enumerate() {
        if domain.actions[..k]
            .iter()
            .any(|b| b.name.text == a.name.text)
        {
            return Err(dsrc.diag(
                a.name.span,
                format!("duplicate definition of action `{}`", a.name.text),
            ));
        }
        let mut scope = Scope {
            vars: vec![],
            next: 0,
            max: 0,
        };
        let params = r.bind(dsrc, &a.params, &mut scope)?;
        let pre = a
            .precondition
            .as_ref()
            .map(|g| r.cond(dsrc, g, &mut scope, true))
            .transpose()?;
        let eff = a
            .effect
            .as_ref()
            .map(|e| r.effect(dsrc, e, &mut scope))
            .transpose()?;
        actions.push(IAction {
            name: a.name.text.clone(),
            param_objects: params.into_iter().map(|(_, objs)| objs).collect(),
            n_vars: scope.max as usize,
            pre,
            eff,
        });
    }
    let mut fluent = vec![false; pred_names.len()];
    for a in &actions {
        if let Some(e) = &a.eff {
            mark_fluents(e, &mut fluent);
        }
    }

    // Problem: init facts and function values, goal.
    let empty = Scope {
        vars: vec![],
        next: 0,
        max: 0,
    };
    let mut init = Vec::new();
    let mut fn_values: HashMap<(u32, Vec<u32>), f64> = HashMap::new();
    for e in &problem.init {
        match e {
            InitElem::Fact(a) => {
                let ia = r.atom(psrc, a, &empty, false)?;
                let args = ia
                    .args
                    .iter()
                    .map(|t| match t {
                        T::O(o) => *o,
                        T::V(v) => *v, // unreachable: the empty scope has no variables
                    })
                    .collect();
                init.push((ia.pred, args));
            }
            InitElem::FnValue {
                func,
                args,
                value,
                span,
            } => {
                let terms: Vec<Term> = args.iter().cloned().map(Term::Const).collect();
                let (id, ts) = r.application(psrc, func, &terms, *span, &empty, false, true)?;
                let objs: Vec<u32> = ts
                    .iter()
                    .map(|t| match t {
                        T::O(o) => *o,
                        T::V(v) => *v,
                    })
                    .collect();
                if let Some(old) = fn_values.insert((id, objs), *value)
                    && old != *value
                {
                    return Err(psrc.diag(
                        *span,
                        format!(
                            "duplicate definition: `{}` is given the values {old} and {value}",
                            func.text
                        ),
                    ));
                }
            }
        }
    }
    init.sort();
    init.dedup();
    let mut goal_atoms = Vec::new();
    let mut scope = empty;
    let goal = match &problem.goal {
        Some(g) => {
            let c = r.cond(psrc, g, &mut scope, false)?;
            collect_positive_atoms(g, &c, &mut goal_atoms);
            Some(c)
        }
        None => None,
    };
    Ok(Resolved {
        object_names,
        pred_names,
        pred_static: fluent.iter().map(|f| !f).collect(),
        func_names,
        actions,
        init,
        fn_values,
        goal,
        goal_vars: scope.max as usize,
        goal_atoms,
        has_reward_requirement: has_requirement(
            &domain.requirements,
            &[Requirement::Rewards, Requirement::Mdp],
        ),
    })
}

/// The ground atoms of the goal's top-level conjunction, with their spans (to name one that the
/// relaxed reachability never reaches).
fn collect_positive_atoms(g: &Gd, c: &ICond, out: &mut Vec<(IAtom, Span)>) {
    match (g, c) {
        (Gd::And(gs, _), ICond::And(cs)) => {
            for (g, c) in gs.iter().zip(cs) {
                collect_positive_atoms(g, c, out);
            }
        }
        (Gd::Atom(a), ICond::Atom(ia)) => out.push((ia.clone(), a.span)),
        _ => {}
    }
}
