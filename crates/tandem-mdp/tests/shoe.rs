//! The shoe-fitting domain (tasks/shoe, embedded): the user model shapes the policy.
//! - slow/informative user: slow speed, and every motion is announced (inform) first;
//! - quick/non-informative user: quick speed, never informs (until motions failed repeatedly);
//! - after "shoe fitted, then pulled off" the policy re-grasps: with the foot still close it fits
//!   again directly (no approach); with the foot away it asks the user to bring it back, then
//!   approaches again;
//! - from "foot moved away" it asks;
//! - every profile reaches the goal with probability 1, and VI and LRTDP agree.

mod common;

use tandem_mdp::{Criterion, SolverKind};
use tandem_ppddl::{State, Task};

const DOMAIN: &str = include_str!("../../../tasks/shoe/domain.ppddl");
const PROBLEMS: [(&str, &str); 6] = [
    (
        "slow-informative",
        include_str!("../../../tasks/shoe/problems/slow-informative.ppddl"),
    ),
    (
        "slow-non-informative",
        include_str!("../../../tasks/shoe/problems/slow-non-informative.ppddl"),
    ),
    (
        "medium-informative",
        include_str!("../../../tasks/shoe/problems/medium-informative.ppddl"),
    ),
    (
        "medium-non-informative",
        include_str!("../../../tasks/shoe/problems/medium-non-informative.ppddl"),
    ),
    (
        "quick-informative",
        include_str!("../../../tasks/shoe/problems/quick-informative.ppddl"),
    ),
    (
        "quick-non-informative",
        include_str!("../../../tasks/shoe/problems/quick-non-informative.ppddl"),
    ),
];

fn task(profile: &str) -> Task {
    let (_, src) = PROBLEMS
        .iter()
        .find(|(n, _)| *n == profile)
        .expect("profile");
    tandem_ppddl::load_str(DOMAIN, "domain.ppddl", Some((src, "problem.ppddl")))
        .unwrap_or_else(|e| panic!("{profile}: {e}"))
}

fn state(t: &Task, facts: &[&str]) -> State {
    let mut s = State::empty(t.facts.len());
    for f in facts {
        let i = t.fact_index(f).unwrap_or_else(|| panic!("no fact {f}"));
        s.set(i, true);
    }
    s
}

const MOTIONS: [&str; 4] = ["grasp_shoe", "approach_foot", "insert_foot", "release_shoe"];

fn is_motion(name: &str) -> bool {
    MOTIONS.iter().any(|m| name.starts_with(m))
}

/// Follows the most likely outcome of each chosen action from `s`, collecting action names
/// (at most `k`), until the goal or no action.
fn likely_path(p: &mut tandem_mdp::Policy, s: &State, k: usize) -> Vec<String> {
    let mut out = Vec::new();
    let mut s = s.clone();
    for _ in 0..k {
        let Some(a) = p.best_action(&s) else { break };
        out.push(p.task().actions[a].name.clone());
        let act = &p.task().actions[a];
        let best = act
            .outcomes
            .iter()
            .max_by(|x, y| x.prob.total_cmp(&y.prob))
            .expect("outcome");
        s = best.apply(&s).0;
        if p.task().is_goal(&s) {
            break;
        }
    }
    out
}

#[test]
fn every_profile_reaches_the_goal_surely_and_solvers_agree() {
    for (profile, _) in PROBLEMS {
        let t = task(profile);
        let mut vals = Vec::new();
        for kind in [SolverKind::Vi, SolverKind::Lrtdp] {
            for crit in [Criterion::Reward, Criterion::Cost] {
                let mut p = common::solve(&t, kind, crit);
                let e = p.evaluate().unwrap();
                assert!((e.goal_probability - 1.0).abs() < 1e-9, "{profile}: {e:?}");
                if crit == Criterion::Reward {
                    vals.push(e.value.unwrap());
                    eprintln!(
                        "{profile} {}: expected reward {:.4}, expected actions {:.4}, first {:?}",
                        kind.name(),
                        e.value.unwrap(),
                        e.expected_steps.unwrap(),
                        p.best_action_name(&t.init)
                    );
                } else {
                    // cost = minus the action rewards, so reward = goal reward - cost.
                    assert!((100.0 - e.value.unwrap() - vals[vals.len() - 1]).abs() < 1e-6);
                }
            }
        }
        assert!((vals[0] - vals[1]).abs() < 1e-6, "{profile}: {vals:?}");
    }
}

/// Every motion the policy can execute (from the initial state) uses `speed`, and in states where
/// the policy moves, (informed) holds iff `informs`. Returns the number of reachable states.
fn check_profile(profile: &str, speed: &str, informs: bool) -> usize {
    let t = task(profile);
    let mut p = common::solve(&t, SolverKind::Lrtdp, Criterion::Reward);
    let informed = t.fact_index("(informed)").unwrap();
    let repeated = t.fact_index("(repeated-failure)").unwrap();
    let ids = p.policy_states().unwrap();
    let mut motions = 0;
    for &id in &ids {
        let s = p.store().state(id).clone();
        let Some(a) = p.best_action(&s) else { continue };
        let name = t.actions[a].name.clone();
        if is_motion(&name) {
            motions += 1;
            assert!(name.ends_with(&format!(" {speed}")), "{profile}: {name}");
            if !s.get(repeated) {
                assert_eq!(
                    s.get(informed),
                    informs,
                    "{profile}: {name} in {:?}",
                    s.true_facts().collect::<Vec<_>>()
                );
            } else {
                // After repeated failures the robot explains itself to everybody (the paper).
                assert!(
                    s.get(informed),
                    "{profile}: {name} after repeated failures, uninformed"
                );
            }
        }
        if name == "inform" && !informs {
            assert!(s.get(repeated), "{profile}: informs a non-informative user");
        }
    }
    assert!(motions >= 4);
    ids.len()
}

#[test]
fn slow_informative_user_gets_slow_announced_motions() {
    check_profile("slow-informative", "slow", true);
    check_profile("medium-informative", "medium", true);
    let t = task("slow-informative");
    let mut p = common::solve(&t, SolverKind::Vi, Criterion::Reward);
    let path = likely_path(&mut p, &t.init, 20);
    assert_eq!(
        path,
        [
            "inform",
            "grasp_shoe slow",
            "inform",
            "approach_foot slow",
            "inform",
            "insert_foot slow",
            "inform",
            "release_shoe slow"
        ]
    );
}

#[test]
fn quick_non_informative_user_gets_quick_silent_motions() {
    check_profile("quick-non-informative", "quick", false);
    check_profile("slow-non-informative", "slow", false);
    let t = task("quick-non-informative");
    let mut p = common::solve(&t, SolverKind::Vi, Criterion::Reward);
    assert_eq!(
        likely_path(&mut p, &t.init, 20),
        [
            "grasp_shoe quick",
            "approach_foot quick",
            "insert_foot quick",
            "release_shoe quick"
        ]
    );
}

#[test]
fn after_a_pull_off_it_regrasps_and_fits_again() {
    for profile in ["quick-non-informative", "slow-informative"] {
        let t = task(profile);
        let mut p = common::solve(&t, SolverKind::Lrtdp, Criterion::Reward);
        let motions = |path: Vec<String>| -> Vec<String> {
            path.into_iter().filter(|a| a != "inform").collect()
        };
        // Pulled off, foot still close (the shoe is in front of it): grasp there, insert directly.
        let close = state(&t, &["(failed)", "(shoe-near-foot)"]);
        let m = motions(likely_path(&mut p, &close, 20));
        assert!(m[0].starts_with("grasp_shoe"), "{profile}: {m:?}");
        assert!(m[1].starts_with("insert_foot"), "{profile}: {m:?}");
        assert!(
            !m.iter().any(|a| a.starts_with("approach_foot")),
            "{profile}: {m:?}"
        );
        // Pulled off, foot away: grasp, ask for the foot, approach again, insert.
        let away = state(&t, &["(failed)", "(foot-away)"]);
        let m = motions(likely_path(&mut p, &away, 20));
        assert!(m[0].starts_with("grasp_shoe"), "{profile}: {m:?}");
        assert_eq!(m[1], "ask_bring_foot", "{profile}: {m:?}");
        assert!(m[2].starts_with("approach_foot"), "{profile}: {m:?}");
        assert!(m[3].starts_with("insert_foot"), "{profile}: {m:?}");
        assert!(m[4].starts_with("release_shoe"), "{profile}: {m:?}");
    }
}

#[test]
fn when_the_foot_moved_away_it_asks() {
    for (profile, _) in PROBLEMS {
        let t = task(profile);
        let mut p = common::solve(&t, SolverKind::Lrtdp, Criterion::Reward);
        for extra in [
            &[][..],
            &["(failed)"][..],
            &["(failed)", "(repeated-failure)"][..],
        ] {
            let mut facts = vec!["(shoe-grasped)", "(foot-away)"];
            facts.extend_from_slice(extra);
            let s = state(&t, &facts);
            let first_non_inform = likely_path(&mut p, &s, 5)
                .into_iter()
                .find(|a| a != "inform");
            assert_eq!(
                first_non_inform.as_deref(),
                Some("ask_bring_foot"),
                "{profile} {facts:?}"
            );
        }
        // Foot moving at the foot: ask to hold still before inserting.
        let s = state(
            &t,
            &["(shoe-grasped)", "(at-foot)", "(foot-moving)", "(failed)"],
        );
        let first = likely_path(&mut p, &s, 5)
            .into_iter()
            .find(|a| a != "inform");
        assert_eq!(first.as_deref(), Some("ask_hold_still"), "{profile}");
    }
}

#[test]
fn replanning_from_unknown_states_matches_value_iteration() {
    // Every one of the 2^10 fact combinations: the LRTDP policy (solving each unknown state on
    // demand, reusing its table) and exact value iteration agree on the value.
    let t = task("medium-informative");
    let mut lr = common::solve(&t, SolverKind::Lrtdp, Criterion::Reward);
    let mut vi = common::solve(&t, SolverKind::Vi, Criterion::Reward);
    let n = t.facts.len();
    let before = lr.store().len();
    for bits in 0u32..(1 << n) {
        let mut s = State::empty(n);
        for f in 0..n {
            s.set(f as u32, bits >> f & 1 == 1);
        }
        let a = lr.best_action(&s);
        let (va, vb) = (lr.value(&s).unwrap(), vi.value(&s).unwrap());
        if t.is_goal(&s) {
            assert!(a.is_none());
        } else if va.is_finite() {
            assert!(a.is_some());
            assert!(
                (va - vb).abs() < 1e-6,
                "{:?}: lrtdp {va} vi {vb}",
                s.true_facts().collect::<Vec<_>>()
            );
        } else {
            assert!(a.is_none() && !vb.is_finite(), "lrtdp {va} vi {vb}");
        }
    }
    assert!(lr.store().len() > before);
    // A state of the wrong size is an error, not a panic.
    let bad = State::empty(n + 64);
    assert!(lr.try_best_action(&bad).is_err());
    assert!(lr.best_action(&bad).is_none());
}
