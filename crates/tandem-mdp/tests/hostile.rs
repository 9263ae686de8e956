//! Regression tests of issue 13 (hostile input), planner side: each reproduces a case that used to
//! hang, exhaust memory or print a wrong figure, and checks that it now ends with the right answer
//! or with an error naming the limit and the residual.

use tandem_mdp::{
    Criterion, DeadEnds, Limit, Limits, Lrtdp, MdpError, PlanConfig, Policy, SolverKind, StateStore,
};
use tandem_ppddl::Task;

fn load(src: &str) -> Task {
    tandem_ppddl::load_str(src, "hostile.pddl", None).unwrap_or_else(|e| panic!("{e}"))
}

fn config(solver: SolverKind, criterion: Criterion, dead_ends: DeadEnds) -> PlanConfig {
    PlanConfig {
        solver,
        criterion,
        dead_ends,
        ..PlanConfig::default()
    }
}

/// The hostile cases of `domains/hostile/` (each file says what it reproduces).
macro_rules! hostile {
    ($name:literal) => {
        include_str!(concat!("../../../domains/hostile/", $name, ".ppddl"))
    };
}

const RARE: &str = hostile!("rare");
const CYCLE: &str = hostile!("cycle");
const TIE: &str = hostile!("tie");

#[test]
fn a_retry_of_probability_1e9_is_solved_exactly_by_every_solver() {
    // It used to hang LRTDP (no trial cap, the value creeping up by 1 per backup).
    for solver in [SolverKind::Lrtdp, SolverKind::Vi] {
        for criterion in [Criterion::Cost, Criterion::Reward] {
            let mut p = Policy::solve(
                load(RARE),
                config(solver, criterion, DeadEnds::Lexicographic),
            )
            .unwrap();
            let e = p.evaluate().unwrap();
            assert_eq!(e.goal_probability, 1.0, "{solver:?} {criterion:?}");
            let steps = e.expected_steps.unwrap();
            assert!((steps / 1e9 - 1.0).abs() < 1e-6, "{solver:?}: {steps}");
        }
    }
}

#[test]
fn lrtdp_that_cannot_converge_stops_at_its_trial_or_time_limit_with_the_residual() {
    let task = load(CYCLE);
    let mut store = StateStore::new(&task, 1000);
    let s0 = store.intern(&task, &task.init).unwrap();
    let mut lr = Lrtdp::new(&task, Criterion::Cost, DeadEnds::Lexicographic, 0).unwrap();
    lr.max_trial_len = 100;
    lr.max_trials = 200;
    use tandem_mdp::Solver;
    match lr.solve(&task, &mut store, s0) {
        Err(MdpError::Limit {
            limit: Limit::Trials,
            residual: Some(r),
            ..
        }) => assert!(r > 0.0 && r.is_finite(), "{r}"),
        other => panic!("expected the trial limit, got {other:?}"),
    }
    // Through a policy, the clock ends it (default trial cap, 0.3 s).
    let cfg = PlanConfig {
        limits: Limits {
            max_seconds: 0.3,
            ..Limits::default()
        },
        ..config(SolverKind::Lrtdp, Criterion::Cost, DeadEnds::Lexicographic)
    };
    let t0 = std::time::Instant::now();
    let err = Policy::solve(task, cfg).unwrap_err();
    assert!(
        matches!(
            err,
            MdpError::Limit {
                limit: Limit::Seconds,
                residual: Some(_),
                ..
            }
        ),
        "{err}"
    );
    assert!(t0.elapsed().as_secs_f64() < 5.0);
    let msg = err.to_string();
    assert!(
        msg.contains("--max-seconds") && msg.contains("residual"),
        "{msg}"
    );
}

#[test]
fn value_iteration_at_its_sweep_cap_is_an_error_not_a_value() {
    let cfg = PlanConfig {
        limits: Limits {
            max_sweeps: 1000,
            ..Limits::default()
        },
        ..config(SolverKind::Vi, Criterion::Cost, DeadEnds::Lexicographic)
    };
    let err = Policy::solve(load(CYCLE), cfg).unwrap_err();
    match &err {
        MdpError::Limit {
            limit: Limit::Sweeps,
            residual: Some(r),
            ..
        } => assert!(*r > 1e-12),
        other => panic!("{other:?}"),
    }
    assert!(err.to_string().contains("--max-sweeps"), "{err}");
}

#[test]
fn evaluation_that_does_not_converge_is_an_error_not_a_truncated_probability() {
    // The goal is reached with probability 1; evaluation used to stop after its sweep cap and
    // report the partial sum (0.095 or 0.000) as the goal probability. The replanner's closed
    // loop on the cycle is such a chain (its own plans need no iteration).
    let cfg = PlanConfig {
        limits: Limits {
            max_sweeps: 10_000,
            ..Limits::default()
        },
        ..config(SolverKind::Replan, Criterion::Cost, DeadEnds::Lexicographic)
    };
    let mut p = Policy::solve(load(CYCLE), cfg).unwrap();
    match p.evaluate() {
        Err(MdpError::Limit {
            limit: Limit::Sweeps,
            residual: Some(r),
            during,
            ..
        }) => assert!(r > 1e-13 && during.contains("evaluation"), "{during} {r}"),
        other => panic!("expected the sweep limit, got {other:?}"),
    }
}

#[test]
fn ties_without_step_cost_go_to_the_sure_action() {
    let no_reward = TIE
        .replace("(decrease (reward) 1)", "(paid)")
        .replace(":rewards", "");
    for src in [TIE.to_string(), no_reward] {
        for (solver, dead_ends) in [
            (SolverKind::Vi, DeadEnds::Lexicographic),
            (SolverKind::Lrtdp, DeadEnds::Lexicographic),
            (SolverKind::Vi, DeadEnds::Penalty(5.0)),
        ] {
            let mut p = Policy::solve(load(&src), config(solver, Criterion::Reward, dead_ends))
                .unwrap_or_else(|e| panic!("{solver:?} {dead_ends:?}: {e}"));
            let init = p.task().init.clone();
            assert_eq!(
                p.best_action_name(&init),
                Some("sure"),
                "{solver:?} {dead_ends:?}"
            );
            let e = p.evaluate().unwrap();
            assert_eq!(e.expected_steps, Some(1.0));
            assert!((e.value.unwrap() - 10.0).abs() < 1e-9, "{e:?}");
        }
    }
}

#[test]
fn independent_toggles_without_rewards_are_searched_not_enumerated() {
    // 40 toggles beside a retry action: 2^40 reachable states. The reward criterion used to fall
    // back to value iteration over all of them (4 GB); it is MaxProb-then-fewest-steps, which
    // LRTDP solves touching a handful of states.
    let src = hostile!("toggles");
    let cfg = PlanConfig {
        limits: Limits {
            max_states: 10_000,
            ..Limits::default()
        },
        ..PlanConfig::default()
    };
    let mut p = Policy::solve(load(src), cfg).unwrap();
    assert!(p.store().len() < 100, "{} states", p.store().len());
    let e = p.evaluate().unwrap();
    assert_eq!(e.goal_probability, 1.0);
    assert_eq!(e.expected_steps, Some(2.0));
    assert_eq!(e.value, Some(3.0));
    let init = p.task().init.clone();
    assert!((p.value(&init).unwrap() - 3.0).abs() < 1e-12);
}

#[test]
fn state_and_memory_limits_stop_an_exhaustive_solve() {
    // Every switch must be on: 2^30 states for value iteration.
    let src = hostile!("all-on");
    for (limits, want) in [
        (
            Limits {
                max_states: 5000,
                ..Limits::default()
            },
            Limit::States,
        ),
        (
            Limits {
                max_memory_bytes: 1 << 20,
                ..Limits::default()
            },
            Limit::Memory,
        ),
    ] {
        let cfg = PlanConfig {
            limits,
            ..config(SolverKind::Vi, Criterion::Cost, DeadEnds::Lexicographic)
        };
        match Policy::solve(load(src), cfg) {
            Err(MdpError::Limit { limit, .. }) => assert_eq!(limit, want),
            other => panic!("expected {want:?}, got {:?}", other.map(|_| ())),
        }
    }
}

#[test]
fn rewards_beyond_the_supported_range_are_refused() {
    // A goal reward of 1e308 used to give an LRTDP value above the goal reward.
    let src = hostile!("goal-reward");
    for solver in [SolverKind::Lrtdp, SolverKind::Vi, SolverKind::Replan] {
        match Policy::solve(
            load(src),
            config(solver, Criterion::Reward, DeadEnds::Lexicographic),
        ) {
            Err(e @ MdpError::RewardRange { .. }) => {
                assert!(e.to_string().contains("the goal reward is 1e308"), "{e}")
            }
            other => panic!("{solver:?}: {:?}", other.map(|_| ())),
        }
    }
    let step = src
        .replace("1e308", "10")
        .replace("(decrease (reward) 1)", "(decrease (reward) 1e12)");
    assert!(matches!(
        Policy::solve(load(&step), PlanConfig::default()),
        Err(MdpError::RewardRange { .. })
    ));
}

#[test]
fn metric_minimize_reward_minimises_it() {
    let src = hostile!("minimize");
    for solver in [SolverKind::Lrtdp, SolverKind::Vi] {
        for criterion in [Criterion::Reward, Criterion::Cost] {
            let mut p = Policy::solve(
                load(src),
                config(solver, criterion, DeadEnds::Lexicographic),
            )
            .unwrap_or_else(|e| panic!("{solver:?} {criterion:?}: {e}"));
            let init = p.task().init.clone();
            // cheap: expected total 2 < 5.
            assert_eq!(p.best_action_name(&init), Some("cheap"), "{solver:?}");
            let e = p.evaluate().unwrap();
            assert!((e.value.unwrap() - 2.0).abs() < 1e-9, "{e:?}");
            assert_eq!(p.objective().direction(), "minimize");
        }
    }
    // Maximised instead, `dear` (5) beats `cheap` (2 expected); LRTDP refuses the task
    // (positive rewards are negative costs for its heuristic).
    let max = src.replace("minimize", "maximize");
    let mut p = Policy::solve(
        load(&max),
        config(SolverKind::Vi, Criterion::Reward, DeadEnds::Lexicographic),
    )
    .unwrap();
    let init = p.task().init.clone();
    assert_eq!(p.best_action_name(&init), Some("dear"));
    assert!(matches!(
        Policy::solve(load(&max), PlanConfig::default()).map(|_| ()),
        Err(MdpError::NegativeCost { .. })
    ));
}
