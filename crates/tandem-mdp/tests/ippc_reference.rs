//! The IPPC 2006 problems of the mdp-lib table in `$TANDEM_SHARED/planning/ppddl/README.md` that
//! solve in well under a second: with unit costs and a dead-end penalty of 500 (mdp-lib's setting),
//! LRTDP and value iteration give mdp-lib's value within 1e-3. Drive p01 is the same problem as
//! drive-unrolled p01 written with nested effects: tandem gives both 73.5949 (mdp-lib gives 140.511
//! on drive, its parser's error, see the README). Also: IPPC 2008 sysAdmin-SLP p01 under the
//! discounted reward criterion (its undiscounted total reward is unbounded).

mod common;

use std::path::Path;
use tandem_mdp::{
    Criterion, DeadEnds, DiscountConfig, PlanConfig, Policy, SolverKind, StateStore,
    solve_discounted,
};
use tandem_ppddl::Task;

/// (problem file, the folder's domain file if the problem file holds none, mdp-lib's value).
const MDP_LIB: [(&str, Option<&str>, f64); 9] = [
    ("ippc2006/elevators/p01.pddl", None, 13.0),
    ("ippc2006/elevators/p02.pddl", None, 8.0),
    ("ippc2006/tireworld/p01.pddl", Some("domain.pddl"), 387.622),
    ("ippc2006/zenotravel/p01.pddl", Some("domain.pddl"), 0.0),
    ("ippc2006/ex-blocksworld/p01.pddl", Some("domain.pddl"), 6.0),
    ("ippc2006/pitchcatch/p01.pddl", None, 81.694),
    ("ippc2006/schedule/p01.pddl", None, 29.9993),
    ("ippc2006/drive-unrolled/p01.pddl", None, 73.5949),
    // mdp-lib: 140.511, its misreading of the nested effects (the problem is drive-unrolled p01).
    ("ippc2006/drive/p01.pddl", None, 73.5949),
];

fn load(dir: &Path, file: &str, domain: Option<&str>) -> Task {
    let p = dir.join(file);
    let r = match domain {
        Some(d) => tandem_ppddl::load_files(&p.parent().unwrap().join(d), Some(&p)),
        None => tandem_ppddl::load_files(&p, None),
    };
    r.unwrap_or_else(|e| panic!("{file}: {e}"))
}

#[test]
fn ippc_2006_values_match_mdp_lib_with_unit_cost_and_penalty_500() {
    let Some(dir) =
        common::shared_ppddl("ippc_2006_values_match_mdp_lib_with_unit_cost_and_penalty_500")
    else {
        return;
    };
    for (file, domain, reference) in MDP_LIB {
        let task = load(&dir, file, domain);
        for solver in [SolverKind::Lrtdp, SolverKind::Vi] {
            let mut pol = Policy::solve(
                task.clone(),
                PlanConfig {
                    solver,
                    criterion: Criterion::Cost,
                    dead_ends: DeadEnds::Penalty(500.0),
                    ..PlanConfig::default()
                },
            )
            .unwrap_or_else(|e| panic!("{file} {}: {e}", solver.name()));
            let e = pol.evaluate().unwrap();
            let v = e.value.expect("a finite value");
            eprintln!(
                "{file} {}: value {v:.6} (mdp-lib {reference}), P(goal) {:.6}",
                solver.name(),
                e.goal_probability
            );
            assert!(
                (v - reference).abs() < 1e-3,
                "{file} {}: {v} vs mdp-lib {reference}",
                solver.name()
            );
        }
    }
}

#[test]
fn sysadmin_slp_p01_under_a_discount_reaches_the_goal_surely() {
    // sysAdmin-SLP pays one per running computer per step and 500 on "all up"; keeping one computer
    // down keeps the episode (and its reward) going forever, so only a discounted criterion has a
    // finite optimum. With gamma 0.9 the stream of rewards is worth at most 4 / (1 - 0.9) = 40,
    // far less than the goal reward discounted over the few reboots it takes (500 * 0.9^4 = 328
    // for four): the policy reboots every computer and reaches the goal surely.
    let Some(dir) =
        common::shared_ppddl("sysadmin_slp_p01_under_a_discount_reaches_the_goal_surely")
    else {
        return;
    };
    let task = load(
        &dir,
        "ippc2008/sysAdmin-SLP/p01-n4-l1-s1.pddl",
        Some("domain.pddl"),
    );
    let mut store = StateStore::new(&task, 1000);
    let init = store.intern(&task, &task.init).unwrap();
    let sol = solve_discounted(
        &task,
        &mut store,
        init,
        DiscountConfig {
            gamma: 0.9,
            epsilon: 1e-9,
            max_sweeps: 1_000_000,
        },
    )
    .unwrap();
    eprintln!("{sol:?}");
    assert_eq!(sol.states, 16, "4 computers, up or down");
    assert!((sol.goal_probability - 1.0).abs() < 1e-9, "{sol:?}");
    let r = sol.expected_reward.unwrap();
    let steps = sol.expected_steps.unwrap();
    // At least 4 reboots from "all down", each paying at most 3 (the computers up before it).
    assert!(
        steps >= 4.0 && r > 500.0 && r < 500.0 + 4.0 * steps,
        "{sol:?}"
    );
    // The discounted value lies between the goal reward discounted over the expected steps
    // (Jensen) and the undiscounted reward.
    assert!(
        sol.discounted_value < r && sol.discounted_value > 0.0,
        "{sol:?}"
    );
    // Undiscounted, the reward is unbounded: value iteration on the plain reward criterion does
    // not settle (its values keep growing), within a small sweep budget.
    let e = Policy::solve(
        task,
        PlanConfig {
            solver: SolverKind::Vi,
            criterion: Criterion::Reward,
            limits: tandem_mdp::Limits {
                max_sweeps: 2_000,
                ..Default::default()
            },
            ..PlanConfig::default()
        },
    )
    .unwrap_err();
    eprintln!("undiscounted: {e}");
    assert!(
        matches!(
            e,
            tandem_mdp::MdpError::Limit {
                limit: tandem_mdp::Limit::Sweeps,
                ..
            } | tandem_mdp::MdpError::NoConvergence { .. }
        ),
        "{e}"
    );
}
