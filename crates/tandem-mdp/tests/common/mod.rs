//! Shared helpers of the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

use proptest::prelude::*;
use tandem_mdp::{Criterion, DeadEnds, HeuristicKind, PlanConfig, Policy, SolverKind};
use tandem_ppddl::{Condition, Effect, GroundAction, Metric, Outcome, State, Task};

/// The reference-data directory `$TANDEM_SHARED/planning/ppddl`, or `None` after a visible
/// SKIPPED line (a failure under `CI=true`); see [`tandem_testkit::shared_dir`].
pub fn shared_ppddl(test: &str) -> Option<PathBuf> {
    tandem_testkit::shared_subdir(test, "planning/ppddl")
}

/// Loads a file holding domain and problem.
pub fn load(path: &std::path::Path) -> Task {
    tandem_ppddl::load_files(path, None).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Solves with a solver and criterion (lexicographic dead ends).
pub fn solve(task: &Task, solver: SolverKind, criterion: Criterion) -> Policy {
    Policy::solve(
        task.clone(),
        PlanConfig {
            solver,
            criterion,
            dead_ends: DeadEnds::Lexicographic,
            ..PlanConfig::default()
        },
    )
    .unwrap_or_else(|e| panic!("{}: {e}", solver.name()))
}

/// Solves with LRTDP guided by `heuristic` (lexicographic dead ends).
pub fn solve_lrtdp(task: &Task, heuristic: HeuristicKind, criterion: Criterion) -> Policy {
    Policy::solve(
        task.clone(),
        PlanConfig {
            solver: SolverKind::Lrtdp,
            criterion,
            dead_ends: DeadEnds::Lexicographic,
            heuristic,
            ..PlanConfig::default()
        },
    )
    .unwrap_or_else(|e| panic!("lrtdp with {}: {e}", heuristic.name()))
}

/// Facts of the random tasks of the property tests.
pub const N: u32 = 5;

/// The facts of a 5-bit mask, ascending.
pub fn bits(m: u32) -> Vec<u32> {
    (0..N).filter(|b| m >> b & 1 == 1).collect()
}

/// The conjunction of the facts of `mask_pos` and the negations of those of `mask_neg` (a fact in
/// both is positive).
pub fn lits(mask_pos: u32, mask_neg: u32) -> Condition {
    Condition::Lits {
        pos: bits(mask_pos),
        neg: bits(mask_neg & !mask_pos),
    }
}

/// A sparse random 5-bit mask (each bit set with probability 1/4).
pub fn sparse() -> impl Strategy<Value = u32> {
    (0u32..32, 0u32..32).prop_map(|(a, b)| a & b)
}

/// A random task over the 5 facts: `actions`, the initial state and the goal as masks.
pub fn random_task(
    actions: Vec<GroundAction>,
    goal: u32,
    init: u32,
    goal_reward: f64,
    has_rewards: bool,
) -> Task {
    let mut s = State::empty(N as usize);
    for b in 0..N {
        s.set(b, init >> b & 1 == 1);
    }
    Task {
        domain: "random".into(),
        problem: "p".into(),
        facts: (0..N).map(|i| format!("(f{i})")).collect(),
        actions,
        init: s,
        goal: lits(goal, 0),
        goal_reward,
        metric: Metric::MaximizeReward,
        has_rewards,
    }
}

/// One outcome of [`cost_task`]: add mask, del mask, weight, cost.
pub type CostOut = (u32, u32, u32, u8);
/// One action of [`cost_task`]: precondition masks (positive, negative) and outcomes.
pub type CostAct = (u32, u32, Vec<CostOut>);

/// A random task with unconditional effects and costs (minus the rewards) 1-3, goal reward 20.
pub fn cost_task(acts: &[CostAct], goal: u32, init: u32) -> Task {
    let actions = acts
        .iter()
        .enumerate()
        .map(|(i, (pp, pn, outs))| {
            let wsum: u32 = outs.iter().map(|o| o.2).sum();
            GroundAction {
                name: format!("a{i}"),
                schema: 0,
                args: vec![],
                pre: lits(*pp, *pn),
                outcomes: outs
                    .iter()
                    .map(|(add, del, w, c)| Outcome {
                        prob: *w as f64 / wsum as f64,
                        effects: vec![Effect {
                            cond: Condition::True,
                            add: bits(*add),
                            del: bits(*del),
                            reward: -(*c as f64),
                        }],
                    })
                    .collect(),
            }
        })
        .collect();
    random_task(actions, goal, init, 20.0, true)
}

/// Random [`cost_task`]s: 1-8 actions of 1-3 outcomes; the goal never holds initially unless
/// it is only fact 0.
pub fn arb_cost_task() -> impl Strategy<Value = Task> {
    let out = (sparse(), sparse(), 1u32..5, 1u8..4);
    let act = (sparse(), sparse(), prop::collection::vec(out, 1..4));
    (prop::collection::vec(act, 1..9), 1u32..32, 0u32..32)
        .prop_map(|(a, g, i)| cost_task(&a, g & !i | (g & i & 1), i))
}

/// Runs `check` on `cases` tasks drawn from `strategy` (proptest, shrinking a failure); returns
/// how many of them `check` found non-trivial.
pub fn count_cases<S: Strategy>(
    cases: u32,
    strategy: &S,
    check: impl Fn(S::Value) -> Result<bool, proptest::test_runner::TestCaseError>,
) -> usize {
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases,
        ..ProptestConfig::default()
    });
    let n = std::cell::Cell::new(0usize);
    runner
        .run(strategy, |t| {
            if check(t)? {
                n.set(n.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    n.get()
}
