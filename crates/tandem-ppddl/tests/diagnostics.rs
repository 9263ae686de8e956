//! One test per kind of bad input: the error is a diagnostic at the right line and column, and
//! its display shows `file:line:col: error:` with the source line and a caret.

use tandem_ppddl::{Diagnostic, LoadError, load_files, load_str};

const DOMAIN: &str = "(define (domain d)
  (:requirements :typing :probabilistic-effects :rewards :negative-preconditions)
  (:types place car - object)
  (:constants depot - place)
  (:predicates (at ?c - car ?p - place) (road ?a ?b - place) (ok))
  (:functions (dist ?a ?b - place))
  (:action drive
    :parameters (?c - car ?a ?b - place)
    :precondition (and (at ?c ?a) (road ?a ?b))
    :effect (and (at ?c ?b) (not (at ?c ?a)) (decrease (reward) (dist ?a ?b)))))
";
const PROBLEM: &str = "(define (problem p) (:domain d)
  (:objects c1 - car home - place)
  (:init (at c1 home) (road home depot) (= (dist home depot) 2))
  (:goal (at c1 depot)))
";

/// Line and column (1-based, characters) of the first occurrence of `needle` in `text`.
fn pos(text: &str, needle: &str) -> (usize, usize) {
    let off = text
        .find(needle)
        .unwrap_or_else(|| panic!("test bug: `{needle}` not in text"));
    let before = &text[..off];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().unwrap_or("").chars().count() + 1;
    (line, col)
}

fn diag(domain: &str, problem: &str) -> Diagnostic {
    match load_str(domain, "dom.pddl", Some((problem, "prob.pddl"))) {
        Ok(_) => panic!("expected an error"),
        Err(LoadError::Diagnostic(d)) => *d,
        Err(e) => panic!("expected a diagnostic, got {e}"),
    }
}

/// Asserts the diagnostic is in `file` at the first occurrence of `needle` in `text`, that its
/// message contains `msg`, and that the display has the header, the source line and a caret.
fn check(d: &Diagnostic, file: &str, text: &str, needle: &str, msg: &str) {
    let (line, col) = pos(text, needle);
    let shown = d.to_string();
    assert_eq!(
        (d.file.as_str(), d.line, d.col),
        (file, line, col),
        "{shown}"
    );
    assert!(
        d.message.contains(msg),
        "message {:?} lacks {msg:?}",
        d.message
    );
    assert!(
        shown.starts_with(&format!("{file}:{line}:{col}: error: ")),
        "{shown}"
    );
    let src_line = text.lines().nth(line - 1).unwrap_or("");
    assert!(shown.contains(src_line), "{shown}");
    let caret = shown.lines().last().unwrap_or("");
    let bar = caret.find("| ").expect("gutter") + 2;
    assert_eq!(
        caret[bar..].find('^'),
        Some(col - 1),
        "caret column in\n{shown}"
    );
    eprintln!("{shown}");
}

#[test]
fn the_base_files_are_valid() {
    let t = load_str(DOMAIN, "dom.pddl", Some((PROBLEM, "prob.pddl"))).unwrap();
    assert_eq!(t.actions.len(), 1);
    assert_eq!(t.actions[0].outcomes[0].effects[0].reward, -2.0);
}

#[test]
fn unbalanced_parentheses_unclosed() {
    let dom = DOMAIN.replace("(road ?a ?b))\n", "(road ?a ?b)\n");
    let d = diag(&dom, PROBLEM);
    // The indentation shows which list lacks its `)`: the precondition's `(and`.
    check(
        &d,
        "dom.pddl",
        &dom,
        "(and (at ?c ?a)",
        "probably never closed",
    );
}

#[test]
fn unbalanced_parentheses_stray_close() {
    let prob = PROBLEM.replace("(at c1 home)", "(at c1 home))");
    let d = diag(DOMAIN, &prob);
    // Structurally the last `)` is the unmatched one; the message points back at the early close.
    let (line, col) = (4, 24);
    assert_eq!((d.line, d.col), (line, col), "{d}");
    assert!(
        d.message.contains("opened at 1:1 was already closed at 3:"),
        "{d}"
    );
    assert!(d.to_string().ends_with('^'));
}

#[test]
fn unknown_predicate_in_action() {
    let dom = DOMAIN.replace("(road ?a ?b))\n", "(raod ?a ?b))\n");
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        "raod",
        "unknown predicate `raod`",
    );
}

#[test]
fn unknown_predicate_in_init() {
    let prob = PROBLEM.replace("(at c1 home)", "(att c1 home)");
    check(
        &diag(DOMAIN, &prob),
        "prob.pddl",
        &prob,
        "att",
        "unknown predicate `att`",
    );
}

#[test]
fn unknown_type() {
    let dom = DOMAIN.replace("?p - place)", "?p - plaec)");
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        "plaec",
        "unknown type `plaec`",
    );
}

#[test]
fn unknown_object_in_goal() {
    let prob = PROBLEM.replace("(at c1 depot)", "(at c2 depot)");
    check(
        &diag(DOMAIN, &prob),
        "prob.pddl",
        &prob,
        "c2 depot",
        "unknown object `c2`",
    );
}

#[test]
fn unknown_constant_in_action() {
    let dom = DOMAIN.replace("(at ?c ?b) (not", "(at ?c garage) (not");
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        "garage",
        "unknown constant `garage`",
    );
}

#[test]
fn unknown_variable() {
    let dom = DOMAIN.replace("(road ?a ?b))\n", "(road ?a ?x))\n");
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        "?x",
        "unknown variable `?x`",
    );
}

#[test]
fn arity_mismatch() {
    let dom = DOMAIN.replace("(road ?a ?b))\n", "(road ?a))\n");
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        "(road ?a))",
        "arity mismatch",
    );
}

#[test]
fn type_mismatch_object() {
    let prob = PROBLEM.replace("(at c1 home)", "(at home c1)");
    check(
        &diag(DOMAIN, &prob),
        "prob.pddl",
        &prob,
        "home c1",
        "type mismatch",
    );
}

#[test]
fn type_mismatch_variable() {
    let dom = DOMAIN.replace("(road ?a ?b))\n", "(road ?c ?b))\n");
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        "?c ?b))",
        "type mismatch",
    );
}

#[test]
fn duplicate_predicate() {
    let dom = DOMAIN.replace("(ok))", "(ok) (road ?x ?y - place))");
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        "road ?x",
        "duplicate definition of predicate `road`",
    );
}

#[test]
fn duplicate_object() {
    let prob = PROBLEM.replace("home - place)", "home - place c1 - car)");
    check(
        &diag(DOMAIN, &prob),
        "prob.pddl",
        &prob,
        "c1 - car)",
        "duplicate definition of object `c1`",
    );
}

#[test]
fn duplicate_action() {
    let dom = DOMAIN.replace(
        "  (:action drive",
        "  (:action drive :effect (ok))\n  (:action drive",
    );
    let second = dom.rfind("drive\n").unwrap();
    let (line, col) = pos(&dom[second..], "drive");
    let d = diag(&dom, PROBLEM);
    assert!(d.message.contains("duplicate definition of action `drive`"));
    assert_eq!(
        (d.line, d.col),
        (line + dom[..second].matches('\n').count(), col + 11)
    );
}

#[test]
fn probability_outside_unit_interval() {
    let dom = DOMAIN.replace(
        "(decrease (reward)",
        "(probabilistic 1.25 (ok)) (decrease (reward)",
    );
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        "1.25",
        "outside [0, 1]",
    );
}

#[test]
fn probabilities_sum_above_one() {
    let dom = DOMAIN.replace(
        "(decrease (reward)",
        "(probabilistic 2/3 (ok) 0.5 (not (ok))) (decrease (reward)",
    );
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        "probabilistic 2/3",
        "sum to",
    );
}

#[test]
fn probabilities_summing_to_one_within_tolerance_are_fine() {
    let dom = DOMAIN.replace(
        "(decrease (reward)",
        "(probabilistic 0.1 (ok) 0.2 (not (ok)) 0.7 (and)) (decrease (reward)",
    );
    let t = load_str(&dom, "dom.pddl", Some((PROBLEM, "prob.pddl"))).unwrap();
    let s: f64 = t.actions[0].outcomes.iter().map(|o| o.prob).sum();
    assert!((s - 1.0).abs() < 1e-12);
}

#[test]
fn unsupported_requirement() {
    let dom = DOMAIN.replace(":rewards", ":rewards :durative-actions");
    check(
        &diag(&dom, PROBLEM),
        "dom.pddl",
        &dom,
        ":durative-actions",
        "unsupported requirement",
    );
}

#[test]
fn unreachable_goal() {
    // No road from home to depot: (at c1 depot) is never true, even ignoring deletes.
    let prob = PROBLEM.replace("(road home depot)", "(road depot home)");
    let d = diag(DOMAIN, &prob);
    check(
        &d,
        "prob.pddl",
        &prob,
        "(at c1 depot)))",
        "cannot be reached",
    );
    assert!(d.message.contains("(at c1 depot)"), "{d}");
}

#[test]
fn undefined_static_function_value() {
    let prob = PROBLEM.replace(" (= (dist home depot) 2)", "");
    let d = diag(DOMAIN, &prob);
    check(
        &d,
        "dom.pddl",
        DOMAIN,
        "(dist ?a ?b)))",
        "undefined static function value",
    );
    assert!(d.message.contains("(dist home depot)"), "{d}");
}

#[test]
fn unknown_domain() {
    let prob = PROBLEM.replace("(:domain d)", "(:domain e)");
    check(
        &diag(DOMAIN, &prob),
        "prob.pddl",
        &prob,
        "e)",
        "unknown domain `e`",
    );
}

#[test]
fn bad_number_and_bad_character() {
    let prob = PROBLEM.replace("2))", "2/0))");
    check(
        &diag(DOMAIN, &prob),
        "prob.pddl",
        &prob,
        "2/0",
        "not finite",
    );
    let prob = PROBLEM.replace("c1 - car", "c1 - car é");
    check(
        &diag(DOMAIN, &prob),
        "prob.pddl",
        &prob,
        "é",
        "unexpected character",
    );
}

#[test]
fn missing_problem_and_missing_file() {
    let e = load_str(DOMAIN, "dom.pddl", None).unwrap_err();
    assert!(
        e.to_string()
            .contains("dom.pddl:1:1: error: no `(define (problem"),
        "{e}"
    );
    let e = load_files(std::path::Path::new("/nonexistent/x.pddl"), None).unwrap_err();
    assert!(matches!(e, LoadError::Io { .. }));
    assert!(e.to_string().contains("/nonexistent/x.pddl"));
}

#[test]
fn problem_selected_by_name() {
    let two = format!(
        "{PROBLEM}\n{}",
        PROBLEM
            .replace("(problem p)", "(problem q)")
            .replace("(road home depot)", "(road depot home)")
    );
    let e = tandem_ppddl::load_str_named(DOMAIN, "dom.pddl", Some((&two, "prob.pddl")), Some("q"))
        .unwrap_err();
    assert!(e.to_string().contains("cannot be reached"), "{e}");
    let t = tandem_ppddl::load_str_named(DOMAIN, "dom.pddl", Some((&two, "prob.pddl")), Some("P"))
        .unwrap();
    assert_eq!(t.problem, "p");
    let e = tandem_ppddl::load_str_named(DOMAIN, "dom.pddl", Some((&two, "prob.pddl")), Some("r"))
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("no problem named `r` (problems found: p, q)"),
        "{e}"
    );
}

#[test]
fn too_many_instantiations_is_a_diagnostic() {
    let objs: Vec<String> = (0..20).map(|i| format!("o{i}")).collect();
    let src = format!(
        "(define (domain big) (:predicates (done))
  (:action blow :parameters (?a ?b ?c ?d ?e) :effect (done)))
(define (problem p) (:domain big) (:objects {}) (:goal (done)))",
        objs.join(" ")
    );
    // A limit, not bad input: its own error variant, located, naming the flag that raises it.
    let (flag, message) = match load_str(&src, "big.pddl", None) {
        Err(LoadError::Limit { flag, message }) => (flag, message),
        other => panic!(
            "expected a limit error, got {:?}",
            other.map(|t| t.actions.len())
        ),
    };
    assert_eq!(flag, "--max-bindings");
    assert!(
        message.starts_with("big.pddl:2:12: error: action `blow` has more than 1000000")
            && message.contains("(limit --max-bindings)")
            && message.contains('^'),
        "{message}"
    );
}
