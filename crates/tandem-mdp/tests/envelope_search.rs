//! Property test of LRTDP's envelope search (the lexicographic criterion when the goal cannot be
//! reached surely, issue 14 part 4) against the exact SCC-wise value iteration over the whole
//! reachable space: on random tasks with many dead ends (7 facts, one of them a "broken" fact that
//! no action removes and every action forbids), every state the search leaves solved has the goal
//! probability and conditioned value that value iteration gives it (1e-9 and 1e-6 relative), and
//! the exact evaluation of the search's policy from the start reproduces both, as do replanning
//! queries from every reachable state. LRTDP is guided by h_max, LM-cut or the pattern database
//! (a third of the tasks each; the re-solving LRTDP builds the database at once).
//! It also checks that the search ran, and expanded less than the reachable space, on enough of
//! the tasks.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use tandem_mdp::{
    Criterion, DeadEnds, HeuristicKind, Lrtdp, PlanConfig, Policy, Solver, SolverKind, StateStore,
};
use tandem_ppddl::{Condition, Effect, GroundAction, Metric, Outcome, State, Task};

/// Facts; the last one is "broken".
const N: u32 = 7;
const BROKEN: u32 = N - 1;

fn bits(m: u32) -> Vec<u32> {
    (0..N).filter(|b| m >> b & 1 == 1).collect()
}

/// (add mask, del mask, weight, cost, breaks)
type Out = (u32, u32, u32, u8, bool);
/// (positive precondition mask, negative precondition mask, outcomes)
type Act = (u32, u32, Vec<Out>);

fn build(acts: &[Act], goal: u32, init: u32) -> Task {
    let free = (1u32 << BROKEN) - 1;
    let actions = acts
        .iter()
        .enumerate()
        .map(|(i, (pp, pn, outs))| {
            let wsum: u32 = outs.iter().map(|o| o.2).sum();
            let pos = bits(pp & free);
            let neg = bits((pn & !pp & free) | 1 << BROKEN);
            GroundAction {
                name: format!("a{i}"),
                schema: 0,
                args: vec![],
                pre: Condition::Lits { pos, neg },
                outcomes: outs
                    .iter()
                    .map(|&(add, del, w, c, breaks)| Outcome {
                        prob: w as f64 / wsum as f64,
                        effects: vec![Effect {
                            cond: Condition::True,
                            add: bits(add & free | if breaks { 1 << BROKEN } else { 0 }),
                            del: bits(del & free & !add),
                            reward: -(c as f64),
                        }],
                    })
                    .collect(),
            }
        })
        .collect();
    let mut s = State::empty(N as usize);
    for b in 0..N {
        s.set(b, init >> b & 1 == 1);
    }
    Task {
        domain: "random-dead-ends".into(),
        problem: "p".into(),
        facts: (0..N).map(|i| format!("(f{i})")).collect(),
        actions,
        init: s,
        goal: Condition::Lits {
            pos: bits(goal),
            neg: vec![BROKEN],
        },
        goal_reward: 20.0,
        metric: Metric::MaximizeReward,
        has_rewards: true,
    }
}

fn arb_task() -> impl Strategy<Value = Task> {
    let mask = || (0u32..1 << N, 0u32..1 << N).prop_map(|(a, b)| a & b);
    let out = (mask(), mask(), 1u32..5, 1u8..4, prop::bool::weighted(0.25));
    let act = (mask(), mask(), prop::collection::vec(out, 1..4));
    let free = (1u32 << BROKEN) - 1;
    (
        prop::collection::vec(act, 4..16),
        1u32..1 << BROKEN,
        0u32..1 << BROKEN,
    )
        .prop_map(move |(a, g, i)| {
            // A goal of 2+ facts not all true at the start.
            let g = g & free;
            let g = if g.count_ones() < 2 { g | 3 } else { g };
            build(&a, g, i & !g)
        })
}

fn solve(t: &Task, solver: SolverKind, criterion: Criterion, heuristic: HeuristicKind) -> Policy {
    Policy::solve(
        t.clone(),
        PlanConfig {
            solver,
            criterion,
            dead_ends: DeadEnds::Lexicographic,
            heuristic,
            seed: 3,
            ..PlanConfig::default()
        },
    )
    .expect("solve")
}

/// Checks one task with LRTDP guided by `h` (h_max, consistent: the search re-solves only along
/// the policy; LM-cut, not necessarily consistent: every ancestor; the pattern database, whose
/// values bound proper policies only: the search reads its h_max part); returns whether the
/// envelope search ran on it and expanded fewer states than value iteration.
fn check(t: &Task, h: HeuristicKind) -> Result<bool, TestCaseError> {
    let mut partial = false;
    for crit in [Criterion::Cost, Criterion::Reward] {
        let mut vi = solve(t, SolverKind::Vi, crit, h);
        let mut lr = solve(t, SolverKind::Lrtdp, crit, h);
        let searched = lr
            .stats
            .fallback
            .as_deref()
            .is_some_and(|f| f.contains("envelope search"));
        let mut compared = 0;
        for id in 0..lr.store().len() as u32 {
            let Some((_, v, p)) = lr.entry(id) else {
                continue;
            };
            let s = lr.store().state(id);
            let vid = vi
                .store()
                .lookup(&s)
                .expect("a state LRTDP solved is reachable");
            let (_, vv, pv) = vi
                .entry(vid)
                .expect("value iteration solves every reachable state");
            prop_assert!(
                (p - pv).abs() < 1e-9,
                "{crit:?} state {id}: P {p} (lrtdp) vs {pv} (vi); fallback {:?}",
                lr.stats.fallback
            );
            if pv > 0.0 {
                prop_assert!(
                    (v - vv).abs() <= 1e-6 * (1.0 + vv.abs()),
                    "{crit:?} state {id}: value {v} (lrtdp) vs {vv} (vi); P {pv}; fallback {:?}",
                    lr.stats.fallback
                );
            } else {
                prop_assert!(v.is_infinite() && vv.is_infinite());
            }
            compared += 1;
        }
        prop_assert!(compared > 0, "the start is solved");
        let (el, ev) = (lr.evaluate().unwrap(), vi.evaluate().unwrap());
        prop_assert!(
            (el.goal_probability - ev.goal_probability).abs() < 1e-9,
            "{crit:?}: lrtdp {el:?} vi {ev:?}"
        );
        if ev.goal_probability > 0.0 {
            let (a, b) = (el.value.unwrap(), ev.value.unwrap());
            prop_assert!(
                (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                "{crit:?}: lrtdp {el:?} vi {ev:?}"
            );
        }
        // Replanning queries from every reachable state (re-solves from there) agree too.
        for vid in 0..vi.store().len() as u32 {
            let Some((_, _, pv)) = vi.entry(vid) else {
                continue;
            };
            let s = vi.store().state(vid);
            let vv = vi.value(&s).unwrap();
            let (p, v) = (lr.goal_probability(&s).unwrap(), lr.value(&s).unwrap());
            prop_assert!((p - pv).abs() < 1e-9, "{crit:?} query: P {p} vs {pv}");
            prop_assert!(
                if pv > 0.0 {
                    (v - vv).abs() <= 1e-6 * (1.0 + vv.abs())
                } else {
                    v.is_infinite()
                },
                "{crit:?} query: value {v} vs {vv} (P {pv})"
            );
        }
        // The same queries on a bare LRTDP that re-solves by trials (and the search), not by
        // value iteration of the small unsolved region as `Policy`'s does here.
        let mut raw = Lrtdp::with_heuristic(t, crit, DeadEnds::Lexicographic, 3, h).unwrap();
        // (Trials capped: a solve that does not converge fails the case instead of hanging.)
        raw.small_region_vi = 0;
        // (The pattern database, if that is the heuristic, from the first expansion.)
        raw.pdb_after = 0;
        raw.max_trials = 2_000;
        raw.max_trial_len = 1_000;
        let mut store = StateStore::new(t, 1 << 20);
        for vid in 0..vi.store().len() as u32 {
            let Some((_, vv, pv)) = vi.entry(vid) else {
                continue;
            };
            let id = store.intern(t, &vi.store().state(vid)).unwrap();
            let r = raw.solve(t, &mut store, id);
            prop_assert!(r.is_ok(), "{crit:?} re-solve from {vid}: {r:?}");
            let (p, v) = (raw.values().p[id as usize], raw.values().v[id as usize]);
            prop_assert!(raw.values().is_solved(id));
            prop_assert!((p - pv).abs() < 1e-9, "{crit:?} re-solve: P {p} vs {pv}");
            prop_assert!(
                if pv > 0.0 {
                    (v - vv).abs() <= 1e-6 * (1.0 + vv.abs())
                } else {
                    v.is_infinite()
                },
                "{crit:?} re-solve: value {v} vs {vv} (P {pv})"
            );
        }
        partial |= searched
            && ev.goal_probability > 0.0
            && lr.stats.states_expanded < vi.stats.states_expanded;
    }
    Ok(partial)
}

#[test]
fn envelope_search_matches_value_iteration_on_random_tasks_with_dead_ends() {
    // The same 1000 tasks on every run, as every property test's (`PROPTEST_RNG_SEED` in
    // .cargo/config.toml; a random draw found `lrtdp_stores_the_greedy_action_of_its_final_values`).
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases: 1000,
        // A failing case re-solves from every state: shrinking stays short.
        max_shrink_iters: 64,
        ..ProptestConfig::default()
    });
    let partial = std::cell::Cell::new(0usize);
    runner
        .run(&(arb_task(), 0u8..3), |(t, k)| {
            let h = [
                HeuristicKind::HMax,
                HeuristicKind::LmCut,
                HeuristicKind::Pdb,
            ][k as usize];
            if check(&t, h)? {
                partial.set(partial.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    eprintln!(
        "random tasks with dead ends: the envelope search ran and expanded less than value \
         iteration on {} of 1000",
        partial.get()
    );
    assert!(
        partial.get() >= 150,
        "too few tasks exercise the search: {}",
        partial.get()
    );
}

/// A case a random draw of the property test above found (CI, 2026-12-24): at the state
/// {f0, f1, f3, f4, f5} a4 (a retry loop of self-loop probability 3/8, Q 3) and a6 (Q 3 too while
/// its successor {f0, f3, f4, f5} still had its h_max bound 2; 4.67 once that state is solved)
/// tied, and the labelling's final backup switched to a6, the tie going to more mass on solved
/// states, and labelled the state solved with an unsolved successor: LRTDP's policy cost 7.64
/// against value iteration's 6.93. `Lrtdp::check_solved` now labels only a closed greedy graph.
#[test]
fn lrtdp_stores_the_greedy_action_of_its_final_values() {
    let acts: Vec<Act> = vec![
        (20, 0, vec![(0, 0, 2, 3, false), (33, 16, 3, 3, false)]),
        (
            0,
            0,
            vec![
                (5, 0, 2, 2, false),
                (48, 0, 3, 3, false),
                (50, 1, 2, 1, false),
            ],
        ),
        (8, 16, vec![(45, 16, 3, 1, false), (0, 8, 2, 1, true)]),
        (0, 0, vec![(12, 33, 1, 3, false)]),
        (
            10,
            4,
            vec![
                (57, 4, 3, 1, false),
                (4, 0, 4, 1, false),
                (40, 7, 1, 1, false),
            ],
        ),
        (0, 16, vec![(16, 32, 3, 1, false), (32, 18, 1, 3, false)]),
        (35, 0, vec![(1, 2, 1, 3, false), (20, 0, 2, 2, false)]),
    ];
    let t = build(&acts, 21, 42);
    check(&t, HeuristicKind::HMax).unwrap();
}
