//! Property test of Bounded RTDP ([`tandem_mdp::solve_bounded`], McMahan et al. ICML 2005) on
//! random small tasks (5 facts, costs 1-3, possibly with dead ends and unreachable goals): after
//! any number of trials the bounds bracket the optimal value of value iteration,
//! L ≤ V* ≤ U; unstopped, they meet at V*; the certified policy's exact cost lies between them.
//! In the lexicographic model, a start with P* < 1 is refused, and a finite upper bound only
//! ever appears where P* = 1.

mod common;

use common::arb_cost_task as arb_task;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use tandem_mdp::{
    BrtdpConfig, Criterion, DeadEnds, HeuristicKind, Objective, PlanConfig, Policy, SolverKind,
    StateStore, solve_bounded,
};
use tandem_ppddl::Task;

/// Returns whether the case was non-trivial (a finite V* of at least 2 with a gap to close).
fn check(t: &Task) -> Result<bool, TestCaseError> {
    let mut nontrivial = false;
    for crit in [Criterion::Cost, Criterion::Reward] {
        for de in [DeadEnds::Lexicographic, DeadEnds::Penalty(30.0)] {
            let mut vi = Policy::solve(
                t.clone(),
                PlanConfig {
                    solver: SolverKind::Vi,
                    criterion: crit,
                    dead_ends: de,
                    ..PlanConfig::default()
                },
            )
            .expect("vi");
            let init = t.init.clone();
            let p_star = vi.goal_probability(&init).unwrap();
            let v_star = vi.value(&init).unwrap();
            let obj = Objective::new(t, crit, de).unwrap();
            for (trials, h) in [
                (1, HeuristicKind::Zero),
                (3, HeuristicKind::HMax),
                (1_000_000, HeuristicKind::HMax),
                (1_000_000, HeuristicKind::LmCut),
            ] {
                let mut store = StateStore::new(t, 10_000);
                let s0 = store.intern(t, &t.init).unwrap();
                let cfg = BrtdpConfig {
                    heuristic: h,
                    max_trials: trials,
                    seed: 3,
                    ..BrtdpConfig::default()
                };
                let sol = match solve_bounded(t, &mut store, s0, &obj, cfg) {
                    Ok(s) => s,
                    Err(e) => {
                        // Only the lexicographic model without a sure way to the goal is refused.
                        prop_assert!(
                            de == DeadEnds::Lexicographic && p_star < 1.0 - 1e-9,
                            "{crit:?} {de:?}: refused with P* = {p_star}: {e}"
                        );
                        continue;
                    }
                };
                let (lo, hi) = sol.report_bounds(&obj);
                let tol = 1e-9 * (1.0 + v_star.abs());
                if de == DeadEnds::Lexicographic && p_star < 1.0 - 1e-9 {
                    // No certified policy can exist: no finite upper bound (in cost units), and
                    // never "converged".
                    prop_assert!(!sol.certified && !sol.converged, "{sol:?} with P* {p_star}");
                    continue;
                }
                prop_assert!(v_star.is_finite());
                if let Some(lo) = lo {
                    prop_assert!(
                        lo <= v_star + tol,
                        "{crit:?} {de:?} {trials}: {lo} > {v_star}"
                    );
                }
                if let Some(hi) = hi {
                    prop_assert!(
                        v_star <= hi + tol,
                        "{crit:?} {de:?} {trials}: {hi} < {v_star}"
                    );
                }
                if trials == 1_000_000 {
                    prop_assert!(sol.converged, "{crit:?} {de:?}: {sol:?}");
                    let (lo, hi) = (lo.unwrap(), hi.unwrap());
                    prop_assert!((hi - lo).abs() <= 1e-6 * (1.0 + v_star.abs()));
                    prop_assert!((lo - v_star).abs() <= 1e-6 * (1.0 + v_star.abs()));
                    if v_star.abs() >= 2.0 && sol.trials > 1 {
                        nontrivial = true;
                    }
                }
                if sol.certified {
                    let e = sol.evaluate_policy(t, &mut store, &obj).unwrap().unwrap();
                    let pv = e.value.unwrap();
                    // The certified policy is at least as good as the bound on its side.
                    let (l, u) = (lo.unwrap_or(f64::NEG_INFINITY), hi.unwrap_or(f64::INFINITY));
                    prop_assert!(pv >= l - tol && pv <= u + tol, "{pv} not in [{l}, {u}]");
                    if de == DeadEnds::Lexicographic {
                        prop_assert!((e.goal_probability - 1.0).abs() < 1e-9);
                    }
                }
            }
        }
    }
    Ok(nontrivial)
}

#[test]
fn bounds_bracket_value_iteration_and_meet_at_it() {
    let nontrivial = common::count_cases(300, &arb_task(), |t| check(&t));
    assert!(nontrivial >= 30, "only {} non-trivial cases", nontrivial);
}
