//! Shared helpers of the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

use tandem_mdp::{Criterion, DeadEnds, HeuristicKind, PlanConfig, Policy, SolverKind};
use tandem_ppddl::Task;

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
