//! Solver benchmarks (release): `cargo bench -p tandem-mdp --bench solve`.
//!
//! Targets (issue 2): triangle-tireworld p03 solved optimally in under 50 ms (an established C++
//! planner takes 0.75 s on this machine, 10-17 s for p04); the shoe domain in under 1 ms; a
//! replanning query in under 10 µs. The tireworld problems come from the crate's generator, which
//! reproduces the competition files (tests/replan.rs checks it against them).
//!
//! Issue 14 (`heuristic_*`): LRTDP with LM-cut and with h_max, unit cost, dead-end penalty 500 (the
//! setting of the mdp-lib reference values): triangle-tireworld p03 (target 20 ms), p04 (0.3 s),
//! p05 (2 s), and blocksworld-2006 p01 (0.5 s) read from `$TANDEM_SHARED/planning/ppddl`
//! (default: the `shared` folder beside the repository; skipped with a note when absent).

use tandem_mdp::tireworld::triangle_tireworld;
use tandem_mdp::{Criterion, DeadEnds, HeuristicKind, PlanConfig, Policy, SolverKind};
use tandem_ppddl::{State, Task};

fn main() {
    divan::main();
}

fn tireworld(n: usize) -> Task {
    tandem_ppddl::load_str(&triangle_tireworld(n), "gen.pddl", None).expect("generated problem")
}

fn shoe() -> Task {
    tandem_ppddl::load_str(
        include_str!("../../../tasks/shoe/domain.ppddl"),
        "domain.ppddl",
        Some((
            include_str!("../../../tasks/shoe/problems/medium-informative.ppddl"),
            "medium-informative.ppddl",
        )),
    )
    .expect("shoe domain")
}

fn config(solver: SolverKind, criterion: Criterion) -> PlanConfig {
    PlanConfig {
        solver,
        criterion,
        ..PlanConfig::default()
    }
}

fn solve(task: Task, solver: SolverKind, criterion: Criterion) -> Policy {
    Policy::solve(task, config(solver, criterion)).expect("solve")
}

/// Triangle-tireworld p01-p03, LRTDP, unit cost (optimal: 6.25, 11.8594, 19.2178 actions).
#[divan::bench(args = [1, 2, 3])]
fn tireworld_lrtdp(bencher: divan::Bencher, n: usize) {
    let task = tireworld(n);
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve(t, SolverKind::Lrtdp, Criterion::Cost));
}

/// Triangle-tireworld p03, value iteration over all reachable states (the exact reference).
#[divan::bench(sample_count = 10)]
fn tireworld_p03_vi(bencher: divan::Bencher) {
    let task = tireworld(3);
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve(t, SolverKind::Vi, Criterion::Cost));
}

/// Triangle-tireworld p04 (the C++ planner: 10-17 s), LRTDP.
#[divan::bench(sample_count = 3, sample_size = 1)]
fn tireworld_p04_lrtdp(bencher: divan::Bencher) {
    let task = tireworld(4);
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve(t, SolverKind::Lrtdp, Criterion::Cost));
}

/// Triangle-tireworld p05 (the C++ planner: over 120 s), LRTDP; one sample.
#[divan::bench(sample_count = 1, sample_size = 1)]
fn tireworld_p05_lrtdp(bencher: divan::Bencher) {
    let task = tireworld(5);
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve(t, SolverKind::Lrtdp, Criterion::Cost));
}

fn heuristic_kind(name: &str) -> HeuristicKind {
    match name {
        "lmcut" => HeuristicKind::LmCut,
        "hmax" => HeuristicKind::HMax,
        "pdb" => HeuristicKind::Pdb,
        _ => HeuristicKind::Zero,
    }
}

/// LRTDP with `heuristic`, cost criterion, dead-end penalty 500.
fn solve_penalty(task: Task, heuristic: &str) -> Policy {
    Policy::solve(
        task,
        PlanConfig {
            solver: SolverKind::Lrtdp,
            criterion: Criterion::Cost,
            dead_ends: DeadEnds::Penalty(500.0),
            heuristic: heuristic_kind(heuristic),
            ..PlanConfig::default()
        },
    )
    .expect("solve")
}

/// Triangle-tireworld p03 (value 19.2178), LRTDP with each heuristic.
#[divan::bench(args = ["pdb", "hmax", "lmcut"], sample_count = 20, sample_size = 1)]
fn heuristic_tireworld_p03(bencher: divan::Bencher, heuristic: &str) {
    let task = tireworld(3);
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve_penalty(t, heuristic));
}

/// Triangle-tireworld p04 (value 27.0546), LRTDP with each heuristic.
#[divan::bench(args = ["pdb", "hmax", "lmcut"], sample_count = 5, sample_size = 1)]
fn heuristic_tireworld_p04(bencher: divan::Bencher, heuristic: &str) {
    let task = tireworld(4);
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve_penalty(t, heuristic));
}

/// Triangle-tireworld p05 (value 35.0137), LRTDP with each heuristic; two samples.
#[divan::bench(args = ["pdb", "hmax", "lmcut"], sample_count = 2, sample_size = 1)]
fn heuristic_tireworld_p05(bencher: divan::Bencher, heuristic: &str) {
    let task = tireworld(5);
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve_penalty(t, heuristic));
}

/// Blocksworld (IPPC 2006) p01 (value 19.4443), LRTDP with each heuristic.
#[divan::bench(args = ["pdb", "hmax", "lmcut"], sample_count = 5, sample_size = 1)]
fn heuristic_blocksworld_p01(bencher: divan::Bencher, heuristic: &str) {
    // A relative TANDEM_SHARED is taken from the workspace root (benches run in the crate's
    // folder), as the tests take it.
    let shared = tandem_testkit::shared_path().unwrap_or_else(|| {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared")
    });
    let dir = shared.join("planning/ppddl/ippc2006/blocksworld");
    let task = match tandem_ppddl::load_files(&dir.join("domain.pddl"), Some(&dir.join("p01.pddl")))
    {
        Ok(t) => t,
        Err(e) => {
            eprintln!("SKIPPED heuristic_blocksworld_p01: {}: {e}", dir.display());
            return;
        }
    };
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve_penalty(t, heuristic));
}

/// The shoe-fitting domain (medium speed, informative user), reward criterion.
#[divan::bench(args = ["vi", "lrtdp"])]
fn shoe_solve(bencher: divan::Bencher, solver: &str) {
    let task = shoe();
    let kind = if solver == "vi" {
        SolverKind::Vi
    } else {
        SolverKind::Lrtdp
    };
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve(t, kind, Criterion::Reward));
}

fn shoe_state(t: &Task, facts: &[&str]) -> State {
    let mut s = State::empty(t.facts.len());
    for f in facts {
        s.set(t.fact_index(f).expect("fact"), true);
    }
    s
}

/// Replanning query on a state the policy already knows (the table lookup the executive does
/// after every outcome).
#[divan::bench]
fn replan_query_known(bencher: divan::Bencher) {
    let task = shoe();
    let s = shoe_state(&task, &["(shoe-grasped)", "(foot-away)", "(failed)"]);
    let mut p = solve(task, SolverKind::Lrtdp, Criterion::Reward);
    p.best_action(&s).expect("action");
    bencher.bench_local(|| p.best_action(divan::black_box(&s)));
}

/// Replanning query on a state never seen before: the solver solves from there, reusing the
/// values of the solved policy (a fresh solved policy per sample; only the query is timed). The
/// executive uses value iteration for the shoe domain.
#[divan::bench(args = ["vi", "lrtdp"])]
fn replan_query_unknown(bencher: divan::Bencher, solver: &str) {
    let kind = if solver == "vi" {
        SolverKind::Vi
    } else {
        SolverKind::Lrtdp
    };
    let task = shoe();
    let s = shoe_state(
        &task,
        &[
            "(shoe-near-foot)",
            "(foot-moving)",
            "(repeated-failure)",
            "(failed)",
            "(informed)",
        ],
    );
    bencher
        .with_inputs(|| {
            let p = solve(task.clone(), kind, Criterion::Reward);
            let known = p.store().lookup(&s).and_then(|id| p.entry(id));
            assert!(known.is_none(), "the query state must be new to the policy");
            p
        })
        .bench_local_values(|mut p| p.best_action(&s));
}

/// An IPPC problem of `$TANDEM_SHARED/planning/ppddl` (domain file, problem file), or `None` when
/// the shared data is not there (the bench then measures nothing and says so).
fn ippc(domain: &str, problem: &str) -> Option<Task> {
    let Some(root) = tandem_testkit::shared_path() else {
        eprintln!("SKIPPED: set TANDEM_SHARED for the IPPC benches");
        return None;
    };
    let dir = std::path::Path::new(&root).join("planning/ppddl");
    let task = tandem_ppddl::load_files(&dir.join(domain), Some(&dir.join(problem)))
        .unwrap_or_else(|e| panic!("{problem}: {e}"));
    Some(task)
}

fn solve_with(task: Task, solver: SolverKind, dead_ends: DeadEnds) -> Policy {
    Policy::solve(
        task,
        PlanConfig {
            solver,
            criterion: Criterion::Cost,
            dead_ends,
            ..PlanConfig::default()
        },
    )
    .expect("solve")
}

/// Dead-end handling (issue 14, part 4): LRTDP, unit cost, with the default lexicographic
/// criterion (goal probability first; here LRTDP's envelope search, as P* < 1) and with a fixed
/// penalty of 500, on two IPPC problems where the goal cannot be reached surely (tireworld-2006
/// p01: P* = 0.233; ex-blocksworld-fixed-2008 p02: P* = 0.36). Target: lexicographic within 2x of
/// the penalty.
#[divan::bench(args = ["tireworld06-p01 lex", "tireworld06-p01 d500", "exbw08f-p02 lex", "exbw08f-p02 d500"], sample_count = 5, sample_size = 1)]
fn dead_ends_lrtdp(bencher: divan::Bencher, case: &str) {
    let (name, how) = case.split_once(' ').expect("case");
    let (dom, prob) = match name {
        "tireworld06-p01" => (
            "ippc2006/tireworld/domain.pddl",
            "ippc2006/tireworld/p01.pddl",
        ),
        _ => (
            "ippc2008/ex-blocksworld-fixed/domain.pddl",
            "ippc2008/ex-blocksworld-fixed/p02.pddl",
        ),
    };
    let Some(task) = ippc(dom, prob) else { return };
    let de = if how == "lex" {
        DeadEnds::Lexicographic
    } else {
        DeadEnds::Penalty(500.0)
    };
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve_with(t, SolverKind::Lrtdp, de));
}

/// Value iteration over every reachable state (issue 14, part 2: the compact store): ex-blocksworld
/// 2006 p02 (186,690 states) and triangle-tireworld 2008 p04 (843,098 states), unit cost.
#[divan::bench(args = ["exbw06-p02", "tt08-p04"], sample_count = 3, sample_size = 1)]
fn vi_reachable(bencher: divan::Bencher, case: &str) {
    let (dom, prob) = match case {
        "exbw06-p02" => (
            "ippc2006/ex-blocksworld/domain.pddl",
            "ippc2006/ex-blocksworld/p02.pddl",
        ),
        _ => (
            "ippc2008/triangle-tireworld/domain.pddl",
            "ippc2008/triangle-tireworld/p04.pddl",
        ),
    };
    let Some(task) = ippc(dom, prob) else { return };
    bencher
        .with_inputs(|| task.clone())
        .bench_values(|t| solve_with(t, SolverKind::Vi, DeadEnds::Lexicographic));
}
