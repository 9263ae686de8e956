//! Grounding semantics on small domains written here (always run).

use tandem_ppddl::{Condition, State, Task, ast::InitElem, ground, load_str, parse};

const WASH: &str = "(define (domain wash)
  (:requirements :adl :probabilistic-effects :rewards)
  (:types vehicle place - object car truck - vehicle)
  (:constants depot - place)
  (:predicates (at ?v - vehicle ?p - place) (clean ?v - vehicle) (road ?a ?b - place) (washed))
  (:functions (dist ?a ?b - place) - number)
  (:action drive :parameters (?v - vehicle ?a ?b - place)
     :precondition (and (at ?v ?a) (road ?a ?b) (not (= ?a ?b)))
     :effect (and (at ?v ?b) (not (at ?v ?a)) (decrease (reward) (* 2 (dist ?a ?b)))))
  (:action wash-all
     :precondition (exists (?v - vehicle) (at ?v depot))
     :effect (forall (?c - car) (when (at ?c depot) (probabilistic 0.5 (clean ?c)))))
  (:action finish :precondition (forall (?c - car) (clean ?c)) :effect (washed)))
(define (problem w1) (:domain wash) (:objects c1 c2 - car t1 - truck home - place)
  (:init (at c1 home) (at c2 depot) (at t1 home) (road home depot) (road depot home)
         (road home home) (= (dist home depot) 3) (= (dist depot home) 3) (= (dist home home) 0))
  (:goal (washed)) (:goal-reward 10) (:metric maximize (reward)))";

fn load(src: &str) -> Task {
    match load_str(src, "t.pddl", None) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    }
}

fn state(t: &Task, facts: &[&str]) -> State {
    let mut s = State::empty(t.facts.len());
    for f in facts {
        s.set(
            t.fact_index(f).unwrap_or_else(|| panic!("no fact {f}")),
            true,
        );
    }
    s
}

fn action<'a>(t: &'a Task, name: &str) -> &'a tandem_ppddl::GroundAction {
    t.actions
        .iter()
        .find(|a| a.name == name)
        .unwrap_or_else(|| panic!("no action {name}"))
}

fn sums_to_one(t: &Task) {
    for a in &t.actions {
        let s: f64 = a.outcomes.iter().map(|o| o.prob).sum();
        assert!((s - 1.0).abs() < 1e-9, "{}: {s}", a.name);
    }
}

#[test]
fn types_constants_quantifiers_equality_functions() {
    let t = load(WASH);
    sums_to_one(&t);
    // 3 vehicles x 2 places + 2 clean + washed; the static road predicate is gone.
    assert_eq!(t.facts.len(), 9, "{:?}", t.facts);
    assert!(t.facts.iter().all(|f| !f.starts_with("(road")));
    // drive: 3 vehicles x 2 directions; (road home home) is excluded by (not (= ?a ?b)).
    let drives: Vec<&str> = t
        .actions
        .iter()
        .filter(|a| a.name.starts_with("drive"))
        .map(|a| a.name.as_str())
        .collect();
    assert_eq!(drives.len(), 6, "{drives:?}");
    assert!(!drives.contains(&"drive c1 home home"));
    let d = action(&t, "drive t1 home depot");
    assert_eq!(d.args, vec!["t1", "home", "depot"]);
    assert_eq!(d.outcomes.len(), 1);
    let (s, r) = d.outcomes[0].apply(&t.init);
    assert_eq!(r, -6.0);
    assert!(s.get(t.fact_index("(at t1 depot)").unwrap()));
    assert!(!s.get(t.fact_index("(at t1 home)").unwrap()));
    // wash-all: exists over vehicles is a disjunction; the forall over cars gives two independent
    // coin flips, each under its car's condition.
    let w = action(&t, "wash-all");
    assert!(
        matches!(w.pre, Condition::Or(ref v) if v.len() == 3),
        "{:?}",
        w.pre
    );
    assert_eq!(w.outcomes.len(), 4);
    for o in &w.outcomes {
        assert!((o.prob - 0.25).abs() < 1e-12);
    }
    let mut clean_c2 = 0.0;
    let mut clean_c1 = 0.0;
    for o in &w.outcomes {
        let (s, _) = o.apply(&t.init);
        if s.get(t.fact_index("(clean c2)").unwrap()) {
            clean_c2 += o.prob;
        }
        if s.get(t.fact_index("(clean c1)").unwrap()) {
            clean_c1 += o.prob;
        }
    }
    // c1 is not at the depot in the initial state: its effect does not fire.
    assert_eq!((clean_c1, clean_c2), (0.0, 0.5));
    // finish: forall over cars is a conjunction of literals.
    let f = action(&t, "finish");
    let (c1, c2) = (
        t.fact_index("(clean c1)").unwrap(),
        t.fact_index("(clean c2)").unwrap(),
    );
    assert_eq!(
        f.pre,
        Condition::Lits {
            pos: vec![c1, c2],
            neg: vec![]
        }
    );
    assert_eq!(t.goal_reward, 10.0);
    assert!(t.has_rewards);
    assert!(t.is_goal(&state(&t, &["(washed)"])));
}

#[test]
fn nested_probabilistic_and_merging() {
    let src = "(define (domain n) (:requirements :probabilistic-effects)
      (:predicates (a) (b) (c) (go))
      (:action nest :precondition (go)
         :effect (probabilistic 0.5 (and (a) (probabilistic 0.5 (b))) 0.25 (c)))
      (:action same :precondition (go) :effect (probabilistic 0.3 (a) 0.3 (a) 0 (b)))
      (:action never :precondition (and (go) (not (go))) :effect (c)))
    (define (problem p) (:domain n) (:init (go)) (:goal (and (a) (b) (c))))";
    let t = load(src);
    sums_to_one(&t);
    let n = action(&t, "nest");
    let mut probs: Vec<(usize, f64)> = n
        .outcomes
        .iter()
        .map(|o| (o.effects.iter().map(|e| e.add.len()).sum::<usize>(), o.prob))
        .collect();
    probs.sort_by(|x, y| x.partial_cmp(y).unwrap());
    // a&b 0.25, a 0.25, c 0.25, nothing 0.25.
    assert_eq!(probs, vec![(0, 0.25), (1, 0.25), (1, 0.25), (2, 0.25)]);
    let s = action(&t, "same");
    assert_eq!(s.outcomes.len(), 2);
    assert!((s.outcomes[0].prob - 0.6).abs() < 1e-12);
    assert!(s.outcomes[1].effects.is_empty());
    assert!((s.outcomes[1].prob - 0.4).abs() < 1e-12);
    // A contradictory precondition folds to false: the action is dropped.
    assert!(t.actions.iter().all(|a| a.name != "never"));
}

#[test]
fn unreachable_actions_are_pruned_and_unreachable_facts_fold() {
    let src = "(define (domain r) (:requirements :strips :negative-preconditions)
      (:predicates (s) (t) (u) (v) (key))
      (:action step :precondition (s) :effect (t))
      (:action locked :precondition (and (t) (key)) :effect (u))
      (:action free :precondition (and (t) (not (key))) :effect (v)))
    (define (problem p) (:domain r) (:init (s)) (:goal (v)))";
    let t = load(src);
    // (s) is static and true, (key) static and false; (u) is never reachable; `locked` is gone,
    // `free` needs only (t).
    assert_eq!(t.facts, vec!["(t)", "(v)"]);
    assert_eq!(action(&t, "step").pre, Condition::True);
    let names: Vec<&str> = t.actions.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(names, vec!["step", "free"]);
    assert_eq!(
        action(&t, "free").pre,
        Condition::Lits {
            pos: vec![0],
            neg: vec![]
        }
    );
}

#[test]
fn conditional_effects_read_the_old_state() {
    let src = "(define (domain c) (:requirements :conditional-effects :rewards)
      (:predicates (on) (lit))
      (:action toggle :effect (and (when (on) (and (not (on)) (increase (reward) 1)))
                                    (when (not (on)) (and (on) (lit) (decrease (reward) 2))))))
    (define (problem p) (:domain c) (:goal (lit)))";
    let t = load(src);
    let a = action(&t, "toggle");
    assert_eq!(a.outcomes.len(), 1);
    let o = &a.outcomes[0];
    assert_eq!(o.effects.len(), 2);
    let (s1, r1) = o.apply(&t.init);
    assert_eq!(r1, -2.0);
    assert!(s1.get(t.fact_index("(on)").unwrap()));
    let (s2, r2) = o.apply(&s1);
    assert_eq!(r2, 1.0);
    assert!(!s2.get(t.fact_index("(on)").unwrap()));
    assert!(s2.get(t.fact_index("(lit)").unwrap()));
}

#[test]
fn imply_or_and_either_types() {
    let src = "(define (domain e) (:requirements :typing :adl)
      (:types cat dog)
      (:predicates (fed ?x - (either cat dog)) (happy) (bowl))
      (:action feed :parameters (?x - (either cat dog)) :precondition (or (bowl) (happy))
         :effect (fed ?x))
      (:action rest :precondition (imply (bowl) (forall (?y - (either cat dog)) (fed ?y)))
         :effect (happy)))
    (define (problem p) (:domain e) (:objects tom - cat rex - dog) (:init (bowl))
      (:goal (and (happy) (fed tom))))";
    let t = load(src);
    assert_eq!(t.facts, vec!["(fed tom)", "(fed rex)", "(happy)"]);
    // (bowl) is static and true: rest needs both fed.
    assert_eq!(
        action(&t, "rest").pre,
        Condition::Lits {
            pos: vec![0, 1],
            neg: vec![]
        }
    );
    assert_eq!(action(&t, "feed tom").pre, Condition::True);
}

#[test]
fn domain_and_problem_in_two_texts_and_modified_init() {
    let (dom, prob) = WASH.split_at(WASH.find("(define (problem").unwrap());
    let t = load_str(dom, "wash.pddl", Some((prob, "w1.pddl"))).unwrap();
    assert_eq!(t.problem, "w1");
    // Re-ground with a changed :init (the executive's use): c1 now starts at the depot.
    let mut ast = parse(prob, "w1.pddl").unwrap();
    let d = parse(dom, "wash.pddl").unwrap();
    let p = &mut ast.problems[0];
    let statics: Vec<_> = p
        .init
        .iter()
        .filter(|e| matches!(e, InitElem::Fact(a) if a.pred.text == "road"))
        .cloned()
        .collect();
    p.set_init_facts([
        ("at", &["c1", "depot"][..]),
        ("at", &["c2", "depot"][..]),
        ("at", &["t1", "home"][..]),
    ]);
    p.init.extend(statics);
    let t2 = ground(&d.domains[0], p).unwrap();
    assert!(t2.init.get(t2.fact_index("(at c1 depot)").unwrap()));
    let w = action(&t2, "wash-all");
    let clean_c1: f64 = w
        .outcomes
        .iter()
        .filter(|o| {
            o.apply(&t2.init)
                .0
                .get(t2.fact_index("(clean c1)").unwrap())
        })
        .map(|o| o.prob)
        .sum();
    assert!((clean_c1 - 0.5).abs() < 1e-12);
    // A bad modified fact is a diagnostic, not a panic.
    p.set_init_facts([("at", &["nobody", "depot"][..])]);
    let e = ground(&d.domains[0], p).unwrap_err();
    assert!(e.message.contains("unknown object `nobody`"), "{e}");
}

#[test]
fn requirements_and_case_insensitivity() {
    let src = "(DEFINE (DOMAIN Up) (:REQUIREMENTS :STRIPS :MDP)
      (:PREDICATES (Done))
      (:ACTION Finish :EFFECT (AND (Done) (INCREASE (REWARD) 1/2))))
    (define (problem P) (:domain up) (:goal (done)) (:metric minimize (reward)))";
    let t = load(src);
    assert_eq!(t.domain, "up");
    assert_eq!(t.actions[0].name, "finish");
    assert_eq!(t.actions[0].outcomes[0].effects[0].reward, 0.5);
    assert_eq!(t.metric, tandem_ppddl::Metric::MinimizeReward);
}

#[test]
fn states_from_and_to_fact_names() {
    let t = load(WASH);
    let s = t.state_from_facts(&["(AT c1 depot)", "(washed)"]).unwrap();
    assert_eq!(t.state_to_string(&s), "(at c1 depot) (washed)");
    assert!(
        t.state_from_facts(&["(road home depot)"])
            .unwrap_err()
            .contains("(road home depot)")
    );
    assert!(t.describe().contains("action wash-all: pre (or"));
}
