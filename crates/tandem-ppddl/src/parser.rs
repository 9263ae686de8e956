//! S-expressions to the PPDDL AST (syntax only; names are resolved by the grounder).

use crate::ast::*;
use crate::diag::{Diagnostic, Source, Span};
use crate::lexer::{Sexp, read_sexps};
use std::sync::Arc;

/// Probabilities may exceed 1 in sum by this much (rounding of decimal literals).
pub(crate) const PROB_TOLERANCE: f64 = 1e-9;

type R<T> = Result<T, Diagnostic>;

struct P<'a> {
    src: &'a Arc<Source>,
}

fn describe(s: &Sexp) -> String {
    match s {
        Sexp::List(items, _) => match items.first() {
            Some(Sexp::Sym(h, _)) => format!("a list `({h} ...)`"),
            Some(_) => "a list".to_string(),
            None => "`()`".to_string(),
        },
        Sexp::Sym(s, _) => format!("`{s}`"),
        Sexp::Num(v, _) => format!("the number {v}"),
    }
}

impl<'a> P<'a> {
    fn err<T>(&self, span: Span, msg: impl Into<String>) -> R<T> {
        Err(self.src.diag(span, msg))
    }

    /// The items of a list, or an error saying what was expected.
    fn list<'s>(&self, s: &'s Sexp, what: &str) -> R<(&'s [Sexp], Span)> {
        match s {
            Sexp::List(items, sp) => Ok((items, *sp)),
            other => self.err(
                other.span(),
                format!("expected {what}, found {}", describe(other)),
            ),
        }
    }

    fn sym<'s>(&self, s: &'s Sexp, what: &str) -> R<(&'s str, Span)> {
        match s {
            Sexp::Sym(t, sp) => Ok((t, *sp)),
            other => self.err(
                other.span(),
                format!("expected {what}, found {}", describe(other)),
            ),
        }
    }

    fn name(&self, s: &Sexp, what: &str) -> R<Name> {
        let (t, span) = self.sym(s, what)?;
        if t.starts_with('?') || t.starts_with(':') || t == "-" {
            return self.err(span, format!("expected {what}, found `{t}`"));
        }
        Ok(Name {
            text: t.to_string(),
            span,
        })
    }

    fn var(&self, s: &Sexp) -> R<Name> {
        let (t, span) = self.sym(s, "a variable `?name`")?;
        if !t.starts_with('?') || t.len() < 2 {
            return self.err(span, format!("expected a variable `?name`, found `{t}`"));
        }
        Ok(Name {
            text: t.to_string(),
            span,
        })
    }

    fn number(&self, s: &Sexp, what: &str) -> R<(f64, Span)> {
        match s {
            Sexp::Num(v, sp) => Ok((*v, *sp)),
            other => self.err(
                other.span(),
                format!("expected {what}, found {}", describe(other)),
            ),
        }
    }

    /// A type after `-`: a name or `(either t1 ...)`.
    fn type_ref(&self, s: &Sexp) -> R<TypeRef> {
        match s {
            Sexp::List(items, sp) => {
                match items.first() {
                    Some(Sexp::Sym(h, _)) if h == "either" => {}
                    _ => return self.err(*sp, "expected a type name or `(either type ...)`"),
                }
                if items.len() < 2 {
                    return self.err(*sp, "`(either)` needs at least one type");
                }
                items[1..]
                    .iter()
                    .map(|t| self.name(t, "a type name"))
                    .collect()
            }
            other => Ok(vec![self.name(other, "a type name")?]),
        }
    }

    /// A typed list `a b - t c - (either u v) d`; `vars` selects `?variables` or names.
    fn typed_list(&self, items: &[Sexp], vars: bool) -> R<Vec<Typed>> {
        let mut out = Vec::new();
        let mut pending: Vec<Name> = Vec::new();
        let mut i = 0;
        while i < items.len() {
            if let Sexp::Sym(t, sp) = &items[i]
                && t == "-"
            {
                if pending.is_empty() {
                    return self.err(*sp, "`-` must follow at least one name in a typed list");
                }
                let Some(ty) = items.get(i + 1) else {
                    return self.err(*sp, "expected a type after `-`");
                };
                let ty = self.type_ref(ty)?;
                out.extend(pending.drain(..).map(|name| Typed {
                    name,
                    ty: ty.clone(),
                }));
                i += 2;
                continue;
            }
            // `?x -zone`: a type marker written against its type (IPPC 2008's search-and-rescue).
            if let Sexp::Sym(t, sp) = &items[i]
                && t.len() > 1
                && t.starts_with('-')
                && !pending.is_empty()
            {
                let ty = vec![self.name(&Sexp::Sym(t[1..].to_string(), *sp), "a type name")?];
                out.extend(pending.drain(..).map(|name| Typed {
                    name,
                    ty: ty.clone(),
                }));
                i += 1;
                continue;
            }
            let n = if vars {
                self.var(&items[i])?
            } else {
                self.name(&items[i], "a name")?
            };
            pending.push(n);
            i += 1;
        }
        out.extend(pending.into_iter().map(|name| Typed { name, ty: vec![] }));
        Ok(out)
    }

    fn term(&self, s: &Sexp) -> R<Term> {
        let (t, span) = self.sym(s, "a term (variable or object)")?;
        let name = Name {
            text: t.to_string(),
            span,
        };
        if t.starts_with('?') {
            if t.len() < 2 {
                return self.err(span, "`?` is not a variable name");
            }
            Ok(Term::Var(name))
        } else if t.starts_with(':') || t == "-" {
            self.err(span, format!("expected a term, found `{t}`"))
        } else {
            Ok(Term::Const(name))
        }
    }

    fn atom(&self, items: &[Sexp], span: Span) -> R<Atom> {
        let Some(head) = items.first() else {
            return self.err(span, "expected an atom `(predicate args...)`, found `()`");
        };
        let pred = self.name(head, "a predicate name")?;
        let args = items[1..]
            .iter()
            .map(|a| self.term(a))
            .collect::<R<Vec<_>>>()?;
        Ok(Atom { pred, args, span })
    }

    fn head<'s>(&self, items: &'s [Sexp]) -> Option<&'s str> {
        match items.first() {
            Some(Sexp::Sym(h, _)) => Some(h.as_str()),
            _ => None,
        }
    }

    fn arity(&self, items: &[Sexp], n: usize, span: Span, form: &str) -> R<()> {
        if items.len() != n + 1 {
            return self.err(
                span,
                format!(
                    "`({form} ...)` takes {n} argument{}, found {}",
                    if n == 1 { "" } else { "s" },
                    items.len() - 1
                ),
            );
        }
        Ok(())
    }

    fn gd(&self, s: &Sexp) -> R<Gd> {
        let (items, span) = self.list(s, "a condition `( ... )`")?;
        let Some(head) = self.head(items) else {
            if items.is_empty() {
                return Ok(Gd::And(vec![], span));
            }
            return self.err(span, "expected a condition such as `(and ...)` or an atom");
        };
        Ok(match head {
            "and" => Gd::And(
                items[1..].iter().map(|g| self.gd(g)).collect::<R<_>>()?,
                span,
            ),
            "or" => Gd::Or(
                items[1..].iter().map(|g| self.gd(g)).collect::<R<_>>()?,
                span,
            ),
            "not" => {
                self.arity(items, 1, span, "not")?;
                Gd::Not(Box::new(self.gd(&items[1])?), span)
            }
            "imply" => {
                self.arity(items, 2, span, "imply")?;
                Gd::Imply(
                    Box::new(self.gd(&items[1])?),
                    Box::new(self.gd(&items[2])?),
                    span,
                )
            }
            "exists" | "forall" => {
                self.arity(items, 2, span, head)?;
                let (vars, _) = self.list(&items[1], "a variable list `(?x - type ...)`")?;
                let vars = self.typed_list(vars, true)?;
                let body = Box::new(self.gd(&items[2])?);
                if head == "exists" {
                    Gd::Exists(vars, body, span)
                } else {
                    Gd::Forall(vars, body, span)
                }
            }
            "=" => {
                self.arity(items, 2, span, "=")?;
                Gd::Eq(self.term(&items[1])?, self.term(&items[2])?, span)
            }
            "when" | "probabilistic" | "increase" | "decrease" => {
                return self.err(span, format!("`{head}` is an effect, not a condition"));
            }
            _ => Gd::Atom(self.atom(items, span)?),
        })
    }

    fn num_expr(&self, s: &Sexp) -> R<NumExpr> {
        match s {
            Sexp::Num(v, sp) => Ok(NumExpr::Num(*v, *sp)),
            Sexp::Sym(t, sp) => self.err(
                *sp,
                format!("expected a number or a function term `(f ...)`, found `{t}`"),
            ),
            Sexp::List(items, span) => {
                let span = *span;
                let Some(head) = self.head(items) else {
                    return self.err(span, "expected a numeric expression");
                };
                let op = match head {
                    "+" => Some(BinOp::Add),
                    "-" => Some(BinOp::Sub),
                    "*" => Some(BinOp::Mul),
                    "/" => Some(BinOp::Div),
                    _ => None,
                };
                match op {
                    Some(BinOp::Sub) if items.len() == 2 => {
                        Ok(NumExpr::Neg(Box::new(self.num_expr(&items[1])?), span))
                    }
                    Some(op) => {
                        let n = items.len() - 1;
                        let variadic = matches!(op, BinOp::Add | BinOp::Mul);
                        if n < 2 || (!variadic && n != 2) {
                            return self
                                .err(span, format!("`({head} ...)` takes 2 arguments, found {n}"));
                        }
                        let mut acc = self.num_expr(&items[1])?;
                        for it in &items[2..] {
                            let rhs = self.num_expr(it)?;
                            acc = NumExpr::Bin(op, Box::new(acc), Box::new(rhs), span);
                        }
                        Ok(acc)
                    }
                    None => {
                        let f = self.name(&items[0], "a function name")?;
                        let args = items[1..]
                            .iter()
                            .map(|a| self.term(a))
                            .collect::<R<Vec<_>>>()?;
                        Ok(NumExpr::Fn(f, args, span))
                    }
                }
            }
        }
    }

    fn effect(&self, s: &Sexp) -> R<EffectExpr> {
        // A bare name stands for a nullary atom: IPPC 2008's rectangle-tireworld writes
        // `(when (unsafe ?x ?y) dead)` for `(dead)`.
        if let Sexp::Sym(t, sp) = s
            && !t.starts_with('?')
            && !t.starts_with(':')
            && t != "-"
        {
            return self.effect(&Sexp::List(vec![s.clone()], *sp));
        }
        let (items, span) = self.list(s, "an effect `( ... )`")?;
        let Some(head) = self.head(items) else {
            if items.is_empty() {
                return Ok(EffectExpr::And(vec![], span));
            }
            return self.err(span, "expected an effect such as `(and ...)` or an atom");
        };
        Ok(match head {
            "and" => EffectExpr::And(
                items[1..]
                    .iter()
                    .map(|e| self.effect(e))
                    .collect::<R<_>>()?,
                span,
            ),
            "not" => {
                self.arity(items, 1, span, "not")?;
                let (inner, isp) = self.list(&items[1], "an atom to delete")?;
                if let Some(h @ ("and" | "or" | "not" | "when" | "forall" | "probabilistic")) =
                    self.head(inner)
                {
                    return self.err(
                        isp,
                        format!("`(not ...)` in an effect takes an atom, not `({h} ...)`"),
                    );
                }
                EffectExpr::Del(self.atom(inner, isp)?, span)
            }
            "when" => {
                self.arity(items, 2, span, "when")?;
                EffectExpr::When(self.gd(&items[1])?, Box::new(self.effect(&items[2])?), span)
            }
            "forall" => {
                self.arity(items, 2, span, "forall")?;
                let (vars, _) = self.list(&items[1], "a variable list `(?x - type ...)`")?;
                EffectExpr::Forall(
                    self.typed_list(vars, true)?,
                    Box::new(self.effect(&items[2])?),
                    span,
                )
            }
            "probabilistic" => {
                let kw = items[0].span();
                let rest = &items[1..];
                if rest.is_empty() || rest.len() % 2 != 0 {
                    return self.err(
                        kw,
                        "`probabilistic` takes pairs `p1 effect1 p2 effect2 ...`",
                    );
                }
                let mut branches = Vec::with_capacity(rest.len() / 2);
                let mut total = 0.0;
                for pair in rest.chunks(2) {
                    let (p, psp) = self.number(&pair[0], "a probability")?;
                    if !(0.0..=1.0).contains(&p) {
                        return self.err(psp, format!("probability {p} is outside [0, 1]"));
                    }
                    total += p;
                    branches.push((p, self.effect(&pair[1])?));
                }
                if total > 1.0 + PROB_TOLERANCE {
                    return self.err(kw, format!("probabilities sum to {total}, above 1"));
                }
                EffectExpr::Probabilistic(branches, span)
            }
            "increase" | "decrease" => {
                self.arity(items, 2, span, head)?;
                let is_reward = match &items[1] {
                    Sexp::List(t, _) => t.len() == 1 && self.head(t) == Some("reward"),
                    Sexp::Sym(t, _) => t == "reward",
                    _ => false,
                };
                if !is_reward {
                    return self.err(
                        items[1].span(),
                        format!(
                            "only `({head} (reward) amount)` is supported: numeric fluents other \
                             than (reward) are static"
                        ),
                    );
                }
                EffectExpr::Reward {
                    sign: if head == "increase" { 1.0 } else { -1.0 },
                    amount: self.num_expr(&items[2])?,
                    span,
                }
            }
            "assign" | "scale-up" | "scale-down" => {
                return self.err(span, format!("`{head}` effects are not supported"));
            }
            "or" | "exists" | "imply" | "=" => {
                return self.err(span, format!("`{head}` is a condition, not an effect"));
            }
            _ => EffectExpr::Add(self.atom(items, span)?),
        })
    }

    fn requirements(&self, items: &[Sexp]) -> R<Vec<(Requirement, Span)>> {
        items
            .iter()
            .map(|r| {
                let (k, sp) = self.sym(r, "a requirement `:name`")?;
                match Requirement::from_keyword(k) {
                    Some(req) => Ok((req, sp)),
                    None => self.err(sp, format!("unsupported requirement `{k}`")),
                }
            })
            .collect()
    }

    fn skeletons(&self, items: &[Sexp], functions: bool) -> R<Vec<PredicateDecl>> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < items.len() {
            let s = &items[i];
            i += 1;
            if functions
                && let Sexp::Sym(t, sp) = s
                && t == "-"
            {
                match items.get(i) {
                    Some(Sexp::Sym(ty, _)) if ty == "number" => {
                        i += 1;
                        continue;
                    }
                    _ => {
                        return self
                            .err(*sp, "function types other than `number` are not supported");
                    }
                }
            }
            let what = if functions {
                "a function `(name ?x - type ...)`"
            } else {
                "a predicate `(name ?x - type ...)`"
            };
            let (parts, span) = self.list(s, what)?;
            let Some(h) = parts.first() else {
                return self.err(span, format!("expected {what}, found `()`"));
            };
            out.push(PredicateDecl {
                name: self.name(
                    h,
                    if functions {
                        "a function name"
                    } else {
                        "a predicate name"
                    },
                )?,
                params: self.typed_list(&parts[1..], true)?,
                span,
            });
        }
        Ok(out)
    }

    fn action(&self, items: &[Sexp], span: Span) -> R<ActionDecl> {
        let Some(n) = items.get(1) else {
            return self.err(span, "`(:action` needs a name");
        };
        let name = self.name(n, "an action name")?;
        let mut a = ActionDecl {
            name,
            params: vec![],
            precondition: None,
            effect: None,
            span,
        };
        let mut seen: Vec<&str> = Vec::new();
        let mut i = 2;
        while i < items.len() {
            let (k, ksp) = self.sym(&items[i], "`:parameters`, `:precondition` or `:effect`")?;
            let Some(v) = items.get(i + 1) else {
                return self.err(ksp, format!("`{k}` needs a value"));
            };
            if seen.contains(&k) {
                return self.err(ksp, format!("duplicate definition: `{k}` given twice"));
            }
            seen.push(k);
            match k {
                ":parameters" => {
                    let (ps, _) = self.list(v, "a parameter list `(?x - type ...)`")?;
                    a.params = self.typed_list(ps, true)?;
                }
                ":precondition" => a.precondition = Some(self.gd(v)?),
                ":effect" => a.effect = Some(self.effect(v)?),
                _ => {
                    return self.err(
                        ksp,
                        format!("unknown action field `{k}` (expected :parameters, :precondition or :effect)"),
                    );
                }
            }
            i += 2;
        }
        Ok(a)
    }

    fn domain(&self, name: Name, sections: &[Sexp], span: Span) -> R<Domain> {
        let mut d = Domain {
            name,
            requirements: vec![],
            types: vec![],
            constants: vec![],
            predicates: vec![],
            functions: vec![],
            actions: vec![],
            span,
            source: self.src.clone(),
        };
        for s in sections {
            let (items, sp) = self.list(s, "a domain section such as `(:predicates ...)`")?;
            let Some(h) = self.head(items) else {
                return self.err(sp, "expected a domain section such as `(:predicates ...)`");
            };
            let rest = &items[1..];
            match h {
                ":requirements" => d.requirements.extend(self.requirements(rest)?),
                ":types" => d
                    .types
                    .extend(self.typed_list(rest, false)?.into_iter().map(|t| TypeDecl {
                        name: t.name,
                        parents: t.ty,
                    })),
                ":constants" => d.constants.extend(self.typed_list(rest, false)?),
                ":predicates" => d.predicates.extend(self.skeletons(rest, false)?),
                ":functions" => d.functions.extend(self.skeletons(rest, true)?),
                ":action" => d.actions.push(self.action(items, sp)?),
                _ => {
                    return self.err(items[0].span(), format!("unsupported domain section `{h}`"));
                }
            }
        }
        Ok(d)
    }

    fn init_elem(&self, s: &Sexp) -> R<InitElem> {
        let (items, span) = self.list(s, "an initial fact `(predicate objects...)`")?;
        match self.head(items) {
            Some("=") => {
                self.arity(items, 2, span, "=")?;
                let (f, fsp) = self.list(&items[1], "a function term `(f objects...)`")?;
                let Some(fh) = f.first() else {
                    return self.err(fsp, "expected a function term `(f objects...)`, found `()`");
                };
                let func = self.name(fh, "a function name")?;
                let args = f[1..]
                    .iter()
                    .map(|a| self.name(a, "an object"))
                    .collect::<R<Vec<_>>>()?;
                let (value, _) = self.number(&items[2], "a number")?;
                Ok(InitElem::FnValue {
                    func,
                    args,
                    value,
                    span,
                })
            }
            Some("probabilistic") => {
                self.err(span, "probabilistic initial states are not supported")
            }
            Some(h @ ("and" | "not" | "or" | "forall" | "when")) => self.err(
                span,
                format!("`({h} ...)` is not allowed in :init: list ground facts"),
            ),
            _ => {
                let a = self.atom(items, span)?;
                for t in &a.args {
                    if let Term::Var(v) = t {
                        return self.err(
                            v.span,
                            format!("variable `{}` in :init: facts must be ground", v.text),
                        );
                    }
                }
                Ok(InitElem::Fact(a))
            }
        }
    }

    fn problem(&self, name: Name, sections: &[Sexp], span: Span) -> R<Problem> {
        let mut domain = None;
        let mut p = Problem {
            name,
            domain: Name::synthetic(""),
            requirements: vec![],
            objects: vec![],
            init: vec![],
            goal: None,
            goal_reward: None,
            metric: None,
            span,
            source: self.src.clone(),
        };
        let mut seen: Vec<&str> = Vec::new();
        for s in sections {
            let (items, sp) = self.list(s, "a problem section such as `(:init ...)`")?;
            let Some(h) = self.head(items) else {
                return self.err(sp, "expected a problem section such as `(:init ...)`");
            };
            if seen.contains(&h) && h != ":objects" && h != ":init" {
                return self.err(
                    items[0].span(),
                    format!("duplicate definition: `{h}` given twice"),
                );
            }
            seen.push(h);
            let rest = &items[1..];
            match h {
                ":domain" => {
                    self.arity(items, 1, sp, ":domain")?;
                    domain = Some(self.name(&rest[0], "a domain name")?);
                }
                ":requirements" => p.requirements.extend(self.requirements(rest)?),
                ":objects" => p.objects.extend(self.typed_list(rest, false)?),
                ":init" => {
                    for e in rest {
                        p.init.push(self.init_elem(e)?);
                    }
                }
                ":goal" => {
                    self.arity(items, 1, sp, ":goal")?;
                    p.goal = Some(self.gd(&rest[0])?);
                }
                ":goal-reward" => {
                    self.arity(items, 1, sp, ":goal-reward")?;
                    p.goal_reward = Some(self.number(&rest[0], "a number")?);
                }
                ":metric" => {
                    self.arity(items, 2, sp, ":metric")?;
                    let (dir, dsp) = self.sym(&rest[0], "`maximize` or `minimize`")?;
                    let is_reward = match &rest[1] {
                        Sexp::List(t, _) => t.len() == 1 && self.head(t) == Some("reward"),
                        Sexp::Sym(t, _) => t == "reward",
                        _ => false,
                    };
                    if !is_reward {
                        return self.err(rest[1].span(), "only the metric `(reward)` is supported");
                    }
                    p.metric = Some(match dir {
                        "maximize" => MetricDecl::MaximizeReward,
                        "minimize" => MetricDecl::MinimizeReward,
                        _ => {
                            return self.err(
                                dsp,
                                format!("expected `maximize` or `minimize`, found `{dir}`"),
                            );
                        }
                    });
                }
                ":horizon" => {}
                _ => {
                    return self.err(
                        items[0].span(),
                        format!("unsupported problem section `{h}`"),
                    );
                }
            }
        }
        match domain {
            Some(d) => p.domain = d,
            None => return self.err(span, "problem has no `(:domain name)`"),
        }
        Ok(p)
    }
}

/// Parses PPDDL text (any number of domains and problems) into an [`Ast`]. Only syntax and literal
/// values (probabilities in [0, 1] summing to at most 1) are checked here; names, arities and types
/// are checked by [`crate::ground`].
pub fn parse(src: &str, file: &str) -> Result<Ast, Diagnostic> {
    parse_source(&Source::new(file, src))
}

pub(crate) fn parse_source(src: &Arc<Source>) -> Result<Ast, Diagnostic> {
    let p = P { src };
    let mut ast = Ast::default();
    let mut domain_sexps: Vec<&Sexp> = Vec::new();
    let top = read_sexps(src)?;
    for s in &top {
        let (items, span) = p.list(s, "`(define ...)`")?;
        match p.head(items) {
            Some("define") => {}
            _ => {
                return p.err(
                    span,
                    "expected `(define (domain name) ...)` or `(define (problem name) ...)`",
                );
            }
        }
        let Some(hdr) = items.get(1) else {
            return p.err(span, "`(define` needs `(domain name)` or `(problem name)`");
        };
        let (h, hsp) = p.list(hdr, "`(domain name)` or `(problem name)`")?;
        if h.len() != 2 {
            return p.err(hsp, "expected `(domain name)` or `(problem name)`");
        }
        let name = p.name(&h[1], "a name")?;
        match p.head(h) {
            Some("domain") => {
                if let Some(k) = ast.domains.iter().position(|d| d.name.text == name.text) {
                    if domain_sexps[k].same_as(s) {
                        // The IPPC 2006 files repeat the domain verbatim: accept identical copies.
                        continue;
                    }
                    let (l, c) = src.line_col(ast.domains[k].span.start);
                    return p.err(
                        name.span,
                        format!(
                            "duplicate definition of domain `{}` (first defined at {l}:{c}, with different content)",
                            name.text
                        ),
                    );
                }
                ast.domains.push(p.domain(name, &items[2..], span)?);
                domain_sexps.push(s);
            }
            Some("problem") => {
                if let Some(q) = ast.problems.iter().find(|q| q.name.text == name.text) {
                    let (l, c) = src.line_col(q.span.start);
                    return p.err(
                        name.span,
                        format!(
                            "duplicate definition of problem `{}` (first defined at {l}:{c})",
                            name.text
                        ),
                    );
                }
                ast.problems.push(p.problem(name, &items[2..], span)?);
            }
            _ => return p.err(hsp, "expected `(domain name)` or `(problem name)`"),
        }
    }
    Ok(ast)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIRE: &str = "(define (domain t) (:requirements :typing :probabilistic-effects :rewards)
      (:types location)
      (:predicates (at ?l - location) (road ?a ?b - location) (ok))
      (:functions (cost ?l - location) - number)
      (:action move :parameters (?a ?b - location)
        :precondition (and (at ?a) (road ?a ?b) (ok) (not (= ?a ?b)))
        :effect (and (at ?b) (not (at ?a)) (probabilistic 1/3 (not (ok)) 0.5 (decrease (reward) (+ 1 (cost ?b)))))))
    (define (problem p) (:domain t) (:objects a b - location)
      (:init (at a) (road a b) (ok) (= (cost b) 2)) (:goal (at b)) (:goal-reward 10) (:metric maximize (reward)) (:horizon 40))";

    #[test]
    fn parses_domain_and_problem() {
        let ast = parse(TIRE, "t.pddl").unwrap();
        assert_eq!(ast.domains.len(), 1);
        let d = &ast.domains[0];
        assert_eq!(d.requirements.len(), 3);
        assert_eq!(d.predicates.len(), 3);
        assert_eq!(d.predicates[1].params[1].ty[0].text, "location");
        assert_eq!(d.functions.len(), 1);
        let a = &d.actions[0];
        assert_eq!(a.params.len(), 2);
        let Some(EffectExpr::And(es, _)) = &a.effect else {
            panic!("and effect")
        };
        let EffectExpr::Probabilistic(br, _) = &es[2] else {
            panic!("probabilistic")
        };
        assert!((br[0].0 - 1.0 / 3.0).abs() < 1e-15);
        assert!(matches!(br[1].1, EffectExpr::Reward { sign, .. } if sign == -1.0));
        let p = &ast.problems[0];
        assert_eq!(p.domain.text, "t");
        assert_eq!(p.init.len(), 4);
        assert_eq!(p.goal_reward.map(|g| g.0), Some(10.0));
        assert_eq!(p.metric, Some(MetricDecl::MaximizeReward));
    }

    #[test]
    fn probability_errors() {
        let e = parse(
            "(define (domain d) (:action a :effect (probabilistic 0.7 (p) 0.4 (q))))",
            "x",
        )
        .unwrap_err();
        assert!(e.message.contains("sum to"), "{e}");
        assert_eq!(e.col, 40);
        let e = parse(
            "(define (domain d) (:action a :effect (probabilistic 1.5 (p))))",
            "x",
        )
        .unwrap_err();
        assert!(e.message.contains("outside"), "{e}");
        assert_eq!(e.col, 54);
    }

    #[test]
    fn identical_domain_twice_is_accepted_different_is_not() {
        let d = "(define (domain d) (:predicates (p)))";
        assert_eq!(parse(&format!("{d}\n{d}"), "x").unwrap().domains.len(), 1);
        let e = parse(&format!("{d}\n(define (domain d) (:predicates (q)))"), "x").unwrap_err();
        assert_eq!((e.line, e.col), (2, 17));
    }

    #[test]
    fn unsupported_requirement() {
        let e = parse(
            "(define (domain d)\n (:requirements :strips :fluents))",
            "x",
        )
        .unwrap_err();
        assert_eq!((e.line, e.col), (2, 25));
        assert!(e.message.contains("unsupported requirement `:fluents`"));
    }
}
