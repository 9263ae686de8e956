//! Regression tests of issue 13 (hostile input), grounding side: input sizes and grounding are
//! bounded by [`tandem_ppddl::Limits`], checked before the memory is spent, and a limit is its own
//! error naming the flag that raises it.

use tandem_ppddl::{Limits, LoadError, load_files_with, load_str_with};

fn limit_flag(r: Result<tandem_ppddl::Task, LoadError>) -> (&'static str, String) {
    match r {
        Err(LoadError::Limit { flag, message }) => (flag, message),
        Err(e) => panic!("expected a limit, got: {e}"),
        Ok(t) => panic!(
            "expected a limit, got a task of {} actions",
            t.actions.len()
        ),
    }
}

#[test]
fn grounding_just_under_the_binding_cap_stops_at_the_ground_size_limit() {
    // 99^3 = 970,299 bindings (under the 10^6 cap), each with a 99-way `forall`: this reached
    // 7 GB before; the ground-size limit stops it at a few hundred MB.
    let src = include_str!("../../../domains/hostile/bindings.ppddl");
    let (flag, msg) = limit_flag(load_str_with(
        src,
        "bind.pddl",
        None,
        None,
        &Limits::default(),
    ));
    assert_eq!(flag, "--max-ground-size");
    assert!(
        msg.starts_with("bind.pddl:5:12: error: grounding action `a`"),
        "{msg}"
    );
    // One action whose single `forall` nest is larger than the limit is stopped while built.
    let small = Limits {
        max_ground_size: 50,
        ..Limits::default()
    };
    let (flag, _) = limit_flag(load_str_with(src, "bind.pddl", None, None, &small));
    assert_eq!(flag, "--max-ground-size");
}

#[test]
fn outcome_and_binding_limits_are_configurable() {
    // 12 independent coin flips: 4096 outcomes.
    let flips: String = (0..12)
        .map(|i| format!("(probabilistic 0.5 (c{i})) "))
        .collect();
    let preds: String = (0..12).map(|i| format!("(c{i}) ")).collect();
    let src = format!(
        "(define (domain flip) (:requirements :probabilistic-effects) (:predicates {preds})
  (:action flip :effect (and {flips})))
(define (problem f1) (:domain flip) (:goal (c0)))"
    );
    let t = load_str_with(&src, "f.pddl", None, None, &Limits::default()).unwrap();
    assert_eq!(t.actions[0].outcomes.len(), 4096);
    let l = Limits {
        max_outcomes: 1000,
        ..Limits::default()
    };
    let (flag, msg) = limit_flag(load_str_with(&src, "f.pddl", None, None, &l));
    assert_eq!(flag, "--max-outcomes");
    assert!(msg.contains("more than 1000 outcomes"), "{msg}");
    let l = Limits {
        max_bindings: 0,
        ..Limits::default()
    };
    assert_eq!(
        limit_flag(load_str_with(&src, "f.pddl", None, None, &l)).0,
        "--max-bindings"
    );
}

#[test]
fn an_endless_input_file_is_refused_at_the_size_limit() {
    // `/dev/zero` has no size to check up front: the read itself is bounded.
    let l = Limits {
        max_file_bytes: 1 << 20,
        ..Limits::default()
    };
    if std::path::Path::new("/dev/zero").exists() {
        let (flag, msg) = limit_flag(load_files_with("/dev/zero".as_ref(), None, None, &l));
        assert_eq!(flag, "--max-file-mb");
        assert!(msg.contains("larger than 1 MiB"), "{msg}");
    }
    let big = "; comment\n".repeat(200_000);
    let (flag, _) = limit_flag(load_str_with(&big, "big.pddl", None, None, &l));
    assert_eq!(flag, "--max-file-mb");
}
