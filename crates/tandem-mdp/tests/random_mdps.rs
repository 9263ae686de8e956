//! Property test: on random small tasks (5 facts, random literal preconditions, 1-3 outcomes with
//! random effects, costs 1-3, possibly with dead ends and unreachable goals), value iteration and
//! LRTDP agree on the goal probability and the value at the start, and the exact evaluation of each
//! extracted policy reproduces the solver's own figures (so the policies are proper and optimal);
//! values to 1e-6 relative, probabilities to 1e-9.

mod common;

use common::arb_cost_task as arb_task;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use tandem_mdp::{Criterion, DeadEnds, PlanConfig, Policy, SolverKind};
use tandem_ppddl::Task;

fn solve(t: &Task, solver: SolverKind, criterion: Criterion, dead_ends: DeadEnds) -> Policy {
    Policy::solve(
        t.clone(),
        PlanConfig {
            solver,
            criterion,
            dead_ends,
            seed: 5,
            ..PlanConfig::default()
        },
    )
    .expect("solve")
}

fn check(t: &Task) -> Result<bool, TestCaseError> {
    let mut nontrivial = false;
    for crit in [Criterion::Cost, Criterion::Reward] {
        for de in [DeadEnds::Lexicographic, DeadEnds::Penalty(30.0)] {
            let mut vi = solve(t, SolverKind::Vi, crit, de);
            let mut lr = solve(t, SolverKind::Lrtdp, crit, de);
            let init = t.init.clone();
            let (pv, pl) = (
                vi.goal_probability(&init).unwrap(),
                lr.goal_probability(&init).unwrap(),
            );
            let ev = vi.evaluate().unwrap();
            let el = lr.evaluate().unwrap();
            if de == DeadEnds::Lexicographic {
                // MaxProb first: every optimal policy has the same goal probability. (Under a
                // fixed penalty two optimal policies can tie in value with different goal
                // probabilities - a random MDP found one, value 10 with p = 0.93 and p = 1 - so
                // there only the values are compared, below.)
                prop_assert!(
                    (ev.goal_probability - el.goal_probability).abs() < 1e-9,
                    "{crit:?} {de:?}: vi {ev:?} lrtdp {el:?}"
                );
                prop_assert!(
                    (pv - ev.goal_probability).abs() < 1e-9,
                    "vi p {pv} vs eval {ev:?}"
                );
                prop_assert!(
                    (pl - el.goal_probability).abs() < 1e-9,
                    "lrtdp p {pl} vs eval {el:?}"
                );
                nontrivial |=
                    ev.goal_probability > 0.0 && ev.expected_steps.is_some_and(|s| s >= 2.0);
            }
            let (vv, vl) = (vi.value(&init).unwrap(), lr.value(&init).unwrap());
            if ev.goal_probability > 0.0 || de != DeadEnds::Lexicographic {
                let (a, b) = (ev.value.unwrap(), el.value.unwrap());
                let tol = 1e-6 * (1.0 + a.abs());
                prop_assert!(
                    (a - b).abs() < tol,
                    "{crit:?} {de:?}: vi {ev:?} lrtdp {el:?}"
                );
                prop_assert!(
                    (vv - a).abs() < tol,
                    "{crit:?} {de:?}: vi value {vv} vs eval {a}"
                );
                prop_assert!(
                    (vl - b).abs() < tol,
                    "{crit:?} {de:?}: lrtdp value {vl} vs eval {b}"
                );
            } else {
                prop_assert!(!vv.is_finite() && !vl.is_finite());
                prop_assert!(vi.best_action(&init).is_none() && lr.best_action(&init).is_none());
            }
        }
    }
    Ok(nontrivial)
}

#[test]
fn vi_and_lrtdp_agree_and_evaluation_matches() {
    let nontrivial = common::count_cases(500, &arb_task(), |t| check(&t));
    eprintln!(
        "random MDPs: {} of 500 reach the goal after 2+ expected actions",
        nontrivial
    );
    assert!(
        nontrivial >= 40,
        "too few interesting cases: {}",
        nontrivial
    );
}
