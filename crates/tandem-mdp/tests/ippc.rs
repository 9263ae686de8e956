//! Conformance on the six IPPC problems of `$TANDEM_SHARED/planning/ppddl` (README table): with the
//! `cost` criterion, the optimal solvers' policies reach the goal with the listed probability and take
//! the listed expected number of actions (within 1e-3), and value iteration and LRTDP agree.

mod common;

use tandem_mdp::{Criterion, HeuristicKind, SolverKind};

const TABLE: [(&str, f64, f64); 6] = [
    ("triangle-tireworld-p01.pddl", 1.0, 6.25),
    ("triangle-tireworld-p02.pddl", 1.0, 11.8594),
    ("triangle-tireworld-p03.pddl", 1.0, 19.2178),
    ("2-tireworlds-p01.pddl", 1.0, 6.25),
    ("ex-blocksworld-p01.pddl", 1.0, 8.0),
    ("elevators-p01.pddl", 1.0, 13.0),
];

#[test]
fn ippc_goal_probability_and_expected_actions_match_the_reference() {
    let Some(dir) =
        common::shared_ppddl("ippc_goal_probability_and_expected_actions_match_the_reference")
    else {
        return;
    };
    for (file, p_ref, steps_ref) in TABLE {
        let task = common::load(&dir.join(file));
        let mut values = Vec::new();
        for kind in [SolverKind::Vi, SolverKind::Lrtdp] {
            let mut pol = common::solve(&task, kind, Criterion::Cost);
            let e = pol.evaluate().unwrap();
            let steps = e.expected_steps.expect("finite expected steps");
            eprintln!(
                "{file} {}: P(goal) {:.6} steps {steps:.6} value {:?} interned {} expanded {}",
                kind.name(),
                e.goal_probability,
                e.value,
                pol.store().len(),
                pol.stats.states_expanded
            );
            assert!(
                (e.goal_probability - p_ref).abs() < 1e-3,
                "{file} {}: {e:?}",
                kind.name()
            );
            assert!(
                (steps - steps_ref).abs() < 1e-3,
                "{file} {}: {steps} vs {steps_ref}",
                kind.name()
            );
            // Unit costs: the value is the expected number of actions.
            assert!((e.value.unwrap() - steps).abs() < 1e-9);
            let init = task.init.clone();
            values.push((
                pol.value(&init).unwrap(),
                pol.goal_probability(&init).unwrap(),
            ));
        }
        assert!(
            (values[0].0 - values[1].0).abs() < 1e-6,
            "{file}: vi {values:?} vs lrtdp"
        );
        assert!(
            (values[0].1 - values[1].1).abs() < 1e-9,
            "{file}: {values:?}"
        );
    }
}

/// LRTDP finds the same value and goal probability at the start with LM-cut as with h_max (the
/// default; expansions printed).
#[test]
fn lrtdp_values_agree_across_heuristics() {
    let Some(dir) = common::shared_ppddl("lrtdp_values_agree_across_heuristics") else {
        return;
    };
    for (file, _, _) in TABLE {
        let task = common::load(&dir.join(file));
        let init = task.init.clone();
        let mut got = Vec::new();
        for kind in [
            HeuristicKind::LmCut,
            HeuristicKind::HMax,
            HeuristicKind::Pdb,
        ] {
            let mut pol = common::solve_lrtdp(&task, kind, Criterion::Cost);
            eprintln!(
                "{file} lrtdp {}: value {:.6} interned {} expanded {}",
                kind.name(),
                pol.value(&init).unwrap(),
                pol.store().len(),
                pol.stats.states_expanded
            );
            got.push((
                pol.value(&init).unwrap(),
                pol.goal_probability(&init).unwrap(),
                pol.stats.states_expanded,
            ));
        }
        for g in &got[1..] {
            assert!((g.0 - got[0].0).abs() < 1e-6, "{file}: {got:?}");
            assert!((g.1 - got[0].1).abs() < 1e-9, "{file}: {got:?}");
        }
    }
}

#[test]
fn lrtdp_expands_fewer_states_than_value_iteration_on_p03() {
    let Some(dir) = common::shared_ppddl("lrtdp_expands_fewer_states_than_value_iteration_on_p03")
    else {
        return;
    };
    let task = common::load(&dir.join("triangle-tireworld-p03.pddl"));
    let vi = common::solve(&task, SolverKind::Vi, Criterion::Cost);
    let lr = common::solve(&task, SolverKind::Lrtdp, Criterion::Cost);
    eprintln!(
        "p03 expanded: vi {} lrtdp {}",
        vi.stats.states_expanded, lr.stats.states_expanded
    );
    assert!(lr.stats.states_expanded * 2 < vi.stats.states_expanded);
}

#[test]
fn reward_criterion_reaches_the_goal_surely_and_earns_the_goal_reward() {
    let Some(dir) =
        common::shared_ppddl("reward_criterion_reaches_the_goal_surely_and_earns_the_goal_reward")
    else {
        return;
    };
    // The tireworlds pay only the goal reward (100): every action is free, so the lexicographic
    // policy reaches the goal surely and earns exactly 100; zero-cost cycles must not trap it.
    for file in ["triangle-tireworld-p01.pddl", "triangle-tireworld-p02.pddl"] {
        let task = common::load(&dir.join(file));
        for kind in [SolverKind::Vi, SolverKind::Lrtdp] {
            let mut pol = common::solve(&task, kind, Criterion::Reward);
            let e = pol.evaluate().unwrap();
            assert!(
                (e.goal_probability - 1.0).abs() < 1e-9,
                "{file} {}: {e:?}",
                kind.name()
            );
            assert!((e.value.unwrap() - 100.0).abs() < 1e-9);
            assert!(e.expected_steps.is_some());
        }
    }
}

/// Blocksworld (IPPC 2006) p01 with unit cost and dead-end penalty 500: LRTDP with LM-cut and with
/// h_max both find mdp-lib's 19.4443 (the shared README's reference), LM-cut with fewer expansions.
#[test]
fn blocksworld_2006_p01_same_value_with_either_heuristic() {
    let Some(dir) = common::shared_ppddl("blocksworld_2006_p01_same_value_with_either_heuristic")
    else {
        return;
    };
    let dir = dir.join("ippc2006/blocksworld");
    let task = tandem_ppddl::load_files(&dir.join("domain.pddl"), Some(&dir.join("p01.pddl")))
        .expect("blocksworld p01");
    let mut expanded = Vec::new();
    for kind in [
        HeuristicKind::LmCut,
        HeuristicKind::HMax,
        HeuristicKind::Pdb,
    ] {
        let mut pol = tandem_mdp::Policy::solve(
            task.clone(),
            tandem_mdp::PlanConfig {
                solver: SolverKind::Lrtdp,
                criterion: Criterion::Cost,
                dead_ends: tandem_mdp::DeadEnds::Penalty(500.0),
                heuristic: kind,
                ..tandem_mdp::PlanConfig::default()
            },
        )
        .expect("solve");
        let v = pol.value(&task.init).unwrap();
        eprintln!(
            "blocksworld p01 lrtdp {}: value {v:.6} interned {} expanded {}",
            kind.name(),
            pol.store().len(),
            pol.stats.states_expanded
        );
        assert!((v - 19.4443).abs() < 1e-3, "{}: {v}", kind.name());
        expanded.push(pol.stats.states_expanded);
    }
    assert!(
        expanded[0] < expanded[1],
        "LM-cut should expand fewer: {expanded:?}"
    );
    assert!(
        expanded[2] < expanded[1],
        "the pattern database should expand fewer: {expanded:?}"
    );
}

/// Dead ends the goal cannot avoid (issue 14, part 4): on tireworld-2006 p01 (P* = 0.23328) and
/// ex-blocksworld-fixed-2008 p02 (P* = 0.36), unit cost, lexicographic, LRTDP's envelope search
/// finds the goal probability and conditioned cost of value iteration over the reachable space,
/// its policy's exact evaluation reproduces them, and it expands under a tenth of what value
/// iteration expands.
#[test]
fn envelope_search_matches_value_iteration_on_unavoidable_dead_ends() {
    let Some(dir) =
        common::shared_ppddl("envelope_search_matches_value_iteration_on_unavoidable_dead_ends")
    else {
        return;
    };
    for (sub, problem, p_ref, v_ref) in [
        ("ippc2006/tireworld", "p01.pddl", 0.23328, 10.4),
        ("ippc2008/ex-blocksworld-fixed", "p02.pddl", 0.36, 12.0),
    ] {
        let d = dir.join(sub);
        let task = tandem_ppddl::load_files(&d.join("domain.pddl"), Some(&d.join(problem)))
            .unwrap_or_else(|e| panic!("{sub}/{problem}: {e}"));
        let mut vi = common::solve(&task, SolverKind::Vi, Criterion::Cost);
        let mut lr = common::solve(&task, SolverKind::Lrtdp, Criterion::Cost);
        assert!(
            lr.stats
                .fallback
                .as_deref()
                .is_some_and(|f| f.contains("envelope search")),
            "{sub}: {:?}",
            lr.stats
        );
        let init = task.init.clone();
        let (pv, vv) = (
            vi.goal_probability(&init).unwrap(),
            vi.value(&init).unwrap(),
        );
        let (pl, vl) = (
            lr.goal_probability(&init).unwrap(),
            lr.value(&init).unwrap(),
        );
        let el = lr.evaluate().unwrap();
        eprintln!(
            "{sub}/{problem}: vi P {pv} value {vv} expanded {}; lrtdp P {pl} value {vl} expanded {}",
            vi.stats.states_expanded, lr.stats.states_expanded
        );
        assert!(
            (pv - p_ref).abs() < 1e-9 && (vv - v_ref).abs() < 1e-9,
            "{sub}"
        );
        assert!((pl - pv).abs() < 1e-12, "{sub}: {pl} vs {pv}");
        assert!((vl - vv).abs() < 1e-9, "{sub}: {vl} vs {vv}");
        assert!((el.goal_probability - pv).abs() < 1e-9, "{sub}: {el:?}");
        assert!((el.value.unwrap() - vv).abs() < 1e-9, "{sub}: {el:?}");
        assert!(
            lr.stats.states_expanded * 10 < vi.stats.states_expanded,
            "{sub}: {} vs {}",
            lr.stats.states_expanded,
            vi.stats.states_expanded
        );
    }
}
