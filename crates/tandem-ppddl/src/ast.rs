//! The PPDDL abstract syntax tree (Younes & Littman 2004, CMU-CS-04-167, §2), with source spans.
//!
//! All names are lower-case (PDDL is case-insensitive). Every node keeps the [`Span`] it came from
//! in its file ([`Domain::source`] / [`Problem::source`]) so later stages can report errors there.
//! The fields are public: a caller may edit a [`Problem`] (e.g. replace its `:init`) and ground it
//! again with [`crate::ground`].

use crate::diag::{Source, Span};
use std::sync::Arc;

/// A parsed file or set of files: all domains and problems found, in order.
#[derive(Clone, Debug, Default)]
pub struct Ast {
    /// `(define (domain ...))` blocks.
    pub domains: Vec<Domain>,
    /// `(define (problem ...))` blocks.
    pub problems: Vec<Problem>,
}

/// A lower-case name with its span.
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub struct Name {
    /// The name, lower case (variables keep their `?`).
    pub text: String,
    /// Where it is.
    pub span: Span,
}

impl Name {
    /// A name made by a program, not read from a file (empty span at offset 0).
    pub fn synthetic(text: &str) -> Name {
        Name {
            text: text.to_ascii_lowercase(),
            span: Span::default(),
        }
    }
}

/// A PPDDL requirement flag.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Requirement {
    /// `:strips`
    Strips,
    /// `:typing`
    Typing,
    /// `:equality`
    Equality,
    /// `:negative-preconditions`
    NegativePreconditions,
    /// `:disjunctive-preconditions`
    DisjunctivePreconditions,
    /// `:existential-preconditions`
    ExistentialPreconditions,
    /// `:universal-preconditions`
    UniversalPreconditions,
    /// `:quantified-preconditions`
    QuantifiedPreconditions,
    /// `:conditional-effects`
    ConditionalEffects,
    /// `:probabilistic-effects`
    ProbabilisticEffects,
    /// `:rewards`
    Rewards,
    /// `:mdp` (= `:probabilistic-effects` + `:rewards`)
    Mdp,
    /// `:adl`
    Adl,
}

impl Requirement {
    /// The requirement for a keyword such as `:typing`, if supported.
    pub fn from_keyword(k: &str) -> Option<Requirement> {
        use Requirement::*;
        Some(match k {
            ":strips" => Strips,
            ":typing" => Typing,
            ":equality" => Equality,
            ":negative-preconditions" => NegativePreconditions,
            ":disjunctive-preconditions" => DisjunctivePreconditions,
            ":existential-preconditions" => ExistentialPreconditions,
            ":universal-preconditions" => UniversalPreconditions,
            ":quantified-preconditions" => QuantifiedPreconditions,
            ":conditional-effects" => ConditionalEffects,
            ":probabilistic-effects" => ProbabilisticEffects,
            ":rewards" => Rewards,
            ":mdp" => Mdp,
            ":adl" => Adl,
            _ => return None,
        })
    }
}

/// A type reference: one type, or `(either t1 t2 ...)`. Empty means `object`.
pub type TypeRef = Vec<Name>;

/// A name with its declared type(s), from a typed list such as `?x ?y - block`.
#[derive(Clone, PartialEq, Debug)]
pub struct Typed {
    /// The variable, object or type name.
    pub name: Name,
    /// Its type (`object` if empty); several names mean `(either ...)`.
    pub ty: TypeRef,
}

/// A predicate or function skeleton: `(on ?x ?y - block)`.
#[derive(Clone, PartialEq, Debug)]
pub struct PredicateDecl {
    /// Name.
    pub name: Name,
    /// Typed parameters.
    pub params: Vec<Typed>,
    /// The whole declaration.
    pub span: Span,
}

/// A term: a `?variable` or a constant/object name.
#[derive(Clone, PartialEq, Debug)]
pub enum Term {
    /// `?x`
    Var(Name),
    /// `a`
    Const(Name),
}

impl Term {
    /// The term's name.
    pub fn name(&self) -> &Name {
        match self {
            Term::Var(n) | Term::Const(n) => n,
        }
    }
}

/// An atomic formula `(p t1 ... tn)`.
#[derive(Clone, PartialEq, Debug)]
pub struct Atom {
    /// Predicate.
    pub pred: Name,
    /// Arguments.
    pub args: Vec<Term>,
    /// The whole atom.
    pub span: Span,
}

impl Atom {
    /// A ground atom made by a program (e.g. an `:init` fact for a modified problem).
    pub fn ground(pred: &str, args: &[&str]) -> Atom {
        Atom {
            pred: Name::synthetic(pred),
            args: args
                .iter()
                .map(|a| Term::Const(Name::synthetic(a)))
                .collect(),
            span: Span::default(),
        }
    }
}

/// A goal description (precondition or goal formula), PPDDL 1.0 §2.3.
#[derive(Clone, PartialEq, Debug)]
pub enum Gd {
    /// `(and ...)`; `()` is the empty conjunction.
    And(Vec<Gd>, Span),
    /// `(or ...)`
    Or(Vec<Gd>, Span),
    /// `(not g)`
    Not(Box<Gd>, Span),
    /// `(imply a b)`
    Imply(Box<Gd>, Box<Gd>, Span),
    /// `(exists (vars) g)`
    Exists(Vec<Typed>, Box<Gd>, Span),
    /// `(forall (vars) g)`
    Forall(Vec<Typed>, Box<Gd>, Span),
    /// `(= t1 t2)`
    Eq(Term, Term, Span),
    /// An atom.
    Atom(Atom),
}

impl Gd {
    /// The span of this formula.
    pub fn span(&self) -> Span {
        match self {
            Gd::And(_, s)
            | Gd::Or(_, s)
            | Gd::Not(_, s)
            | Gd::Imply(_, _, s)
            | Gd::Exists(_, _, s)
            | Gd::Forall(_, _, s)
            | Gd::Eq(_, _, s) => *s,
            Gd::Atom(a) => a.span,
        }
    }
}

/// A binary arithmetic operator in a reward expression.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
}

/// A numeric expression: the amount of an `(increase (reward) EXPR)`.
#[derive(Clone, PartialEq, Debug)]
pub enum NumExpr {
    /// A literal.
    Num(f64, Span),
    /// A static function term `(f t1 ... tn)`, valued in the problem's `:init`.
    Fn(Name, Vec<Term>, Span),
    /// `(op a b)`
    Bin(BinOp, Box<NumExpr>, Box<NumExpr>, Span),
    /// `(- a)`
    Neg(Box<NumExpr>, Span),
}

impl NumExpr {
    /// The span of this expression.
    pub fn span(&self) -> Span {
        match self {
            NumExpr::Num(_, s)
            | NumExpr::Fn(_, _, s)
            | NumExpr::Bin(_, _, _, s)
            | NumExpr::Neg(_, s) => *s,
        }
    }
}

/// An effect, PPDDL 1.0 §2.4: `probabilistic` may be nested anywhere.
#[derive(Clone, PartialEq, Debug)]
pub enum EffectExpr {
    /// `(and ...)`
    And(Vec<EffectExpr>, Span),
    /// An atom made true.
    Add(Atom),
    /// `(not atom)`: an atom made false.
    Del(Atom, Span),
    /// `(when cond effect)`: cond evaluated in the state before the action.
    When(Gd, Box<EffectExpr>, Span),
    /// `(forall (vars) effect)`
    Forall(Vec<Typed>, Box<EffectExpr>, Span),
    /// `(probabilistic p1 e1 ... pn en)`; the remainder `1 - sum p` is "no change".
    Probabilistic(Vec<(f64, EffectExpr)>, Span),
    /// `(increase (reward) e)` (`sign` +1) or `(decrease (reward) e)` (`sign` -1).
    Reward {
        /// +1 for increase, -1 for decrease.
        sign: f64,
        /// The amount.
        amount: NumExpr,
        /// The whole effect.
        span: Span,
    },
}

impl EffectExpr {
    /// The span of this effect.
    pub fn span(&self) -> Span {
        match self {
            EffectExpr::And(_, s)
            | EffectExpr::Del(_, s)
            | EffectExpr::When(_, _, s)
            | EffectExpr::Forall(_, _, s)
            | EffectExpr::Probabilistic(_, s)
            | EffectExpr::Reward { span: s, .. } => *s,
            EffectExpr::Add(a) => a.span,
        }
    }
}

/// An action schema.
#[derive(Clone, PartialEq, Debug)]
pub struct ActionDecl {
    /// Name.
    pub name: Name,
    /// Typed parameters.
    pub params: Vec<Typed>,
    /// Precondition (`None`: always applicable).
    pub precondition: Option<Gd>,
    /// Effect (`None`: no effect).
    pub effect: Option<EffectExpr>,
    /// The whole `(:action ...)`.
    pub span: Span,
}

/// A type declaration: `name - parent` (several parents for `(either ...)`; none means `object`).
#[derive(Clone, PartialEq, Debug)]
pub struct TypeDecl {
    /// The type.
    pub name: Name,
    /// Its parent type(s).
    pub parents: Vec<Name>,
}

/// `(define (domain ...))`.
#[derive(Clone, Debug)]
pub struct Domain {
    /// Domain name.
    pub name: Name,
    /// Declared requirements.
    pub requirements: Vec<(Requirement, Span)>,
    /// `:types`.
    pub types: Vec<TypeDecl>,
    /// `:constants`.
    pub constants: Vec<Typed>,
    /// `:predicates`.
    pub predicates: Vec<PredicateDecl>,
    /// `:functions` (static numeric functions used in reward expressions).
    pub functions: Vec<PredicateDecl>,
    /// Action schemas, in file order (ground actions refer to them by index).
    pub actions: Vec<ActionDecl>,
    /// The whole `(define ...)`.
    pub span: Span,
    /// The file it was read from.
    pub source: Arc<Source>,
}

/// One element of a problem's `:init`.
#[derive(Clone, PartialEq, Debug)]
pub enum InitElem {
    /// A ground fact, true initially.
    Fact(Atom),
    /// `(= (f o1 ... on) v)`: a static function value.
    FnValue {
        /// Function name.
        func: Name,
        /// Argument objects.
        args: Vec<Name>,
        /// Value.
        value: f64,
        /// The whole `(= ...)`.
        span: Span,
    },
}

/// The problem's `:metric`.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum MetricDecl {
    /// `(:metric maximize (reward))`
    MaximizeReward,
    /// `(:metric minimize (reward))`
    MinimizeReward,
}

/// `(define (problem ...))`.
#[derive(Clone, Debug)]
pub struct Problem {
    /// Problem name.
    pub name: Name,
    /// The `(:domain ...)` it refers to.
    pub domain: Name,
    /// Requirements declared in the problem.
    pub requirements: Vec<(Requirement, Span)>,
    /// `:objects`.
    pub objects: Vec<Typed>,
    /// `:init`.
    pub init: Vec<InitElem>,
    /// `:goal` (`None`: no goal, the empty conjunction).
    pub goal: Option<Gd>,
    /// `:goal-reward` with its span.
    pub goal_reward: Option<(f64, Span)>,
    /// `:metric`.
    pub metric: Option<MetricDecl>,
    /// The whole `(define ...)`.
    pub span: Span,
    /// The file it was read from.
    pub source: Arc<Source>,
}

impl Problem {
    /// Replaces the initial facts (keeping the `(= (f ..) v)` function values) by ground atoms
    /// given as `(predicate, args)`; ground again with [`crate::ground`] to get the new task.
    /// Static facts (e.g. the user model) must be included too. The new facts have no place in
    /// the file: a diagnostic about them points at line 1, column 1 of the problem file.
    /// Fact indices of the new task may differ from the old one's (only facts reachable from the
    /// new initial state are state variables): map states by fact name ([`crate::Task::fact_index`]).
    pub fn set_init_facts<'a>(
        &mut self,
        facts: impl IntoIterator<Item = (&'a str, &'a [&'a str])>,
    ) {
        self.init.retain(|e| matches!(e, InitElem::FnValue { .. }));
        self.init.extend(
            facts
                .into_iter()
                .map(|(p, args)| InitElem::Fact(Atom::ground(p, args))),
        );
    }
}
