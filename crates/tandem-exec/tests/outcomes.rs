//! Outcome comparison and the symbolic mapping on the real shoe domain.

use tandem_exec::abstraction::Predicates;
use tandem_exec::outcome::{OutcomeMatch, compare, successors};
use tandem_exec::planner::solve;
use tandem_exec::symbolic::{FactMap, Memory};
use tandem_exec::user::{Speed, UserModel};

#[test]
fn grasp_outcomes_are_classified_against_the_domain() {
    let m = UserModel {
        speed: Speed::Medium,
        informative: true,
    };
    let mut p = solve(m).unwrap();
    let task = p.task().clone();
    let facts = FactMap::new(&task, &tandem_exec::task::TaskPackage::embedded()).unwrap();
    let s0 = facts.to_state(
        &Predicates::default(),
        &Memory {
            informed: true,
            ..Memory::default()
        },
    );
    let a = task
        .actions
        .iter()
        .position(|a| a.name == "grasp_shoe medium")
        .unwrap();
    let pred = successors(&task, a, &s0);
    assert!((pred.iter().map(|x| x.prob).sum::<f64>() - 1.0).abs() < 1e-9);
    // Grasped (the shoe domain's 0.9 outcome) is the expected one.
    let grasped = facts.to_state(
        &Predicates::with(
            &tandem_exec::task::TaskPackage::embedded(),
            &["shoe-grasped"],
        ),
        &Memory::default(),
    );
    assert!(
        compare(&pred, &grasped).is_expected(),
        "{:?}",
        compare(&pred, &grasped)
    );
    // A failed grasp is predicted but not expected: replanning.
    let failed = facts.to_state(
        &Predicates::default(),
        &Memory {
            failed: true,
            ..Memory::default()
        },
    );
    match compare(&pred, &failed) {
        OutcomeMatch::Predicted { prob } => assert!(prob > 0.0 && prob < 0.5),
        v => panic!("{v:?}"),
    }
    // The foot going away during a grasp is not in the model at all.
    let away = facts.to_state(
        &Predicates::with(&tandem_exec::task::TaskPackage::embedded(), &["foot-away"]),
        &Memory::default(),
    );
    assert_eq!(compare(&pred, &away), OutcomeMatch::Unpredicted);
    // Memory facts follow the model's own bookkeeping for a predicted outcome.
    let mem = facts.memory_after(
        &pred,
        &Predicates::default(),
        Memory {
            informed: true,
            ..Memory::default()
        },
        false,
        true,
        true,
    );
    assert!(mem.failed && !mem.informed && !mem.repeated_failure);
    // The policy answers the observed states, including unpredicted ones (replanning).
    assert!(p.best_action(&away).is_some());
    assert!(p.best_action(&failed).is_some());
}

#[test]
fn pulled_off_garment_is_regrasped() {
    // After the fit and release the user pulled the shoe off: nothing holds but (failed).
    let m = UserModel::default();
    let mut p = solve(m).unwrap();
    let task = p.task().clone();
    let facts = FactMap::new(&task, &tandem_exec::task::TaskPackage::embedded()).unwrap();
    let s = facts.to_state(
        &Predicates::with(
            &tandem_exec::task::TaskPackage::embedded(),
            &["shoe-near-foot"],
        ),
        &Memory {
            failed: true,
            informed: true,
            ..Memory::default()
        },
    );
    let a = p.best_action(&s).unwrap();
    assert!(
        task.actions[a].name.starts_with("grasp_shoe"),
        "{}",
        task.actions[a].name
    );
}
