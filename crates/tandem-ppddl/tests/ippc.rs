//! Conformance: the six IPPC files in `$TANDEM_SHARED/planning/ppddl` parse and ground, with
//! plausible sizes, and every ground action's outcome probabilities sum to 1; so do the two
//! IPPC 2008 domains whose files bend the grammar (rectangle-tireworld, search-and-rescue).

use std::path::PathBuf;
use tandem_ppddl::{Condition, Task, load_files};

/// `$TANDEM_SHARED/planning/ppddl`, or `None` after a visible SKIPPED line (a failure under
/// `CI=true`); see [`tandem_testkit::shared_dir`].
fn ppddl_dir(test: &str) -> Option<PathBuf> {
    tandem_testkit::shared_subdir(test, "planning/ppddl")
}

fn load(dir: &std::path::Path, file: &str) -> Task {
    let path = dir.join(file);
    match load_files(&path, None) {
        Ok(t) => t,
        Err(e) => panic!("{file} failed to load:\n{e}"),
    }
}

fn check_probabilities(t: &Task) {
    for a in &t.actions {
        let s: f64 = a.outcomes.iter().map(|o| o.prob).sum();
        assert!((s - 1.0).abs() < 1e-9, "{}: outcomes sum to {s}", a.name);
        assert!(a.outcomes.iter().all(|o| o.prob > 0.0 && o.prob <= 1.0));
        assert_ne!(a.pre, Condition::False, "{}", a.name);
        for o in &a.outcomes {
            for e in &o.effects {
                for &f in e.add.iter().chain(&e.del) {
                    assert!((f as usize) < t.facts.len());
                }
            }
        }
    }
}

/// (file, facts, actions, outcomes, goal reward) as grounded by this crate; the sizes were checked
/// by hand for triangle-tireworld p01 (6 reachable locations + 3 spares + 2 flags; 8 roads + 3
/// spares + changetire).
const EXPECTED: [(&str, usize, usize, usize, f64); 6] = [
    ("triangle-tireworld-p01.pddl", 11, 12, 20, 100.0),
    ("triangle-tireworld-p02.pddl", 26, 34, 58, 100.0),
    ("triangle-tireworld-p03.pddl", 47, 66, 114, 100.0),
    ("2-tireworlds-p01.pddl", 11, 12, 20, 100.0),
    ("ex-blocksworld-p01.pddl", 52, 60, 90, 1.0),
    ("elevators-p01.pddl", 26, 41, 44, 0.0),
];

#[test]
fn ippc_files_parse_and_ground() {
    let Some(dir) = ppddl_dir("ippc_files_parse_and_ground") else {
        return;
    };
    for (file, facts, actions, outcomes, goal_reward) in EXPECTED {
        let t = load(&dir, file);
        let n_out: usize = t.actions.iter().map(|a| a.outcomes.len()).sum();
        eprintln!(
            "{file}: {} facts, {} ground actions, {n_out} outcomes",
            t.facts.len(),
            t.actions.len()
        );
        check_probabilities(&t);
        assert_eq!(
            (t.facts.len(), t.actions.len(), n_out),
            (facts, actions, outcomes),
            "{file}"
        );
        assert_eq!(t.goal_reward, goal_reward, "{file}");
        assert!(!t.is_goal(&t.init), "{file}: goal holds initially");
        assert!(t.applicable(&t.init).next().is_some(), "{file}");
    }
}

#[test]
fn triangle_tireworld_move_car_semantics() {
    let Some(dir) = ppddl_dir("triangle_tireworld_move_car_semantics") else {
        return;
    };
    let t = load(&dir, "triangle-tireworld-p01.pddl");
    let a = t
        .actions
        .iter()
        .find(|a| a.name == "move-car l-1-1 l-1-2")
        .expect("move-car l-1-1 l-1-2 is reachable");
    assert_eq!(a.args, vec!["l-1-1", "l-1-2"]);
    assert_eq!(a.outcomes.len(), 2);
    let flat = t.fact_index("(not-flattire)").unwrap();
    let at12 = t.fact_index("(VEHICLE-AT l-1-2)").unwrap();
    let mut flats = 0;
    for o in &a.outcomes {
        assert!((o.prob - 0.5).abs() < 1e-12);
        let (s, r) = o.apply(&t.init);
        assert!(s.get(at12));
        assert_eq!(r, 0.0);
        flats += usize::from(!s.get(flat));
    }
    assert_eq!(flats, 1);
    // The static road predicate is folded away: no (road ...) fact is a state variable.
    assert!(t.facts.iter().all(|f| !f.starts_with("(road")));
    assert!(t.has_rewards);
    assert_eq!(t.metric, tandem_ppddl::Metric::MaximizeReward);
}

#[test]
fn elevators_conditional_gate_outcome() {
    let Some(dir) = ppddl_dir("elevators_conditional_gate_outcome") else {
        return;
    };
    let t = load(&dir, "elevators-p01.pddl");
    // (gate f2 p4) holds: moving left from p4 on f2 sends the agent to (at f1 p1) with prob 1/2.
    let a = t
        .actions
        .iter()
        .find(|a| a.name == "move-left f2 p4 p3")
        .unwrap();
    assert_eq!(a.outcomes.len(), 2);
    let f1p1 = t.fact_index("(at f1 p1)").unwrap();
    assert!(
        a.outcomes
            .iter()
            .any(|o| o.effects.iter().any(|e| e.add == vec![f1p1]))
    );
    // No gate on f1: both branches coincide and merge into one certain outcome.
    let a = t
        .actions
        .iter()
        .find(|a| a.name == "move-left f1 p3 p2")
        .unwrap();
    assert_eq!(a.outcomes.len(), 1);
    assert!((a.outcomes[0].prob - 1.0).abs() < 1e-12);
    assert!(!t.has_rewards);
}

#[test]
fn ippc2008_quirks_parse_a_bare_atom_effect_and_a_glued_type_marker() {
    // rectangle-tireworld: `(when (unsafe ?x ?y) dead)` (a bare nullary atom as an effect);
    // search-and-rescue: `(?loc -zone)` (the type marker against its type). Both were
    // "expected an effect" / "expected a variable" errors.
    let Some(dir) = ppddl_dir("ippc2008_quirks_parse_a_bare_atom_effect_and_a_glued_type_marker")
    else {
        return;
    };
    let d = dir.join("ippc2008/rectangle-tireworld");
    let t = load_files(
        &d.join("domain.pddl"),
        Some(&d.join("p01-x5-y5-h2-v2-u0-s1.pddl")),
    )
    .unwrap_or_else(|e| panic!("rectangle-tireworld p01:\n{e}"));
    check_probabilities(&t);
    let dead = t.fact_index("(dead)").expect("the nullary fact (dead)");
    assert!(
        t.actions.iter().any(|a| a
            .outcomes
            .iter()
            .any(|o| o.effects.iter().any(|e| e.add.contains(&dead)))),
        "some move adds (dead)"
    );
    let d = dir.join("ippc2008/search-and-rescue");
    let t = load_files(&d.join("domain.pddl"), Some(&d.join("p01-z4.pddl")))
        .unwrap_or_else(|e| panic!("search-and-rescue p01:\n{e}"));
    check_probabilities(&t);
    assert!(
        t.actions.iter().any(|a| a.name.starts_with("takeoff ")),
        "takeoff is grounded over the zones"
    );
}
