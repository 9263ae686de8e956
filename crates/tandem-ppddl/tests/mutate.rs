//! The bounded CI run of the PPDDL fuzz target (`fuzz/target.rs`): mutants of the seed corpus
//! (and of six IPPC files when `TANDEM_SHARED` is set) never make the parser or grounder panic,
//! never take over 10 s, and when a mutant still loads, the task's invariants hold. The long run
//! is `examples/fuzz.rs` (README "Limits and exit codes").

#[path = "../fuzz/target.rs"]
mod target;

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use target::{Seed, Verdict, corpus, run_one};

/// Runs `cases` mutants (`PPDDL_MUTATE_CASES=N` runs a longer hunt); returns the verdict counts
/// (task, rejected, limit).
fn run(corpus: &[Seed], cases: u32) -> (u32, u32, u32) {
    let cases = std::env::var("PPDDL_MUTATE_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(cases);
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = (
        any::<u32>(),
        any::<bool>(),
        prop::collection::vec((any::<u8>(), any::<u32>(), any::<u32>()), 1..4),
    );
    let counts = std::cell::Cell::new((0, 0, 0));
    let result = runner.run(&strategy, |(which, in_problem, ops)| {
        let seed = &corpus[which as usize % corpus.len()];
        let (v, dt, input) = run_one(seed, in_problem, &ops);
        let (a, b, c) = counts.get();
        match v {
            Verdict::Task => counts.set((a + 1, b, c)),
            Verdict::Rejected => counts.set((a, b + 1, c)),
            Verdict::Limit => counts.set((a, b, c + 1)),
            Verdict::Panic(m) => prop_assert!(false, "panic: {m}\ninput:\n{input}"),
        }
        prop_assert!(dt.as_secs_f64() < 10.0, "{dt:?} for\n{input}");
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    counts.get()
}

#[test]
fn mutated_corpus_files_never_panic() {
    let corpus = corpus();
    assert!(corpus.len() >= 10, "{} seeds", corpus.len());
    // The unmutated seeds load (or stop at a limit, never a diagnostic about the seed itself).
    for (d, p) in &corpus {
        let r = tandem_ppddl::load_str(d, "seed.pddl", p.as_deref().map(|p| (p, "p.pddl")));
        assert!(r.is_ok(), "a seed does not load: {}", r.unwrap_err());
    }
    let (tasks, rejected, _) = run(&corpus, 1500);
    // The mutants reach both sides: some still load (the grounder runs), some are rejected.
    assert!(
        tasks > 50 && rejected > 50,
        "{tasks} loaded, {rejected} rejected"
    );
}

#[test]
fn mutated_ippc_files_never_panic() {
    let Some(dir) =
        tandem_testkit::shared_subdir("mutated_ippc_files_never_panic", "planning/ppddl")
    else {
        return;
    };
    let mut corpus = Vec::new();
    for f in [
        "triangle-tireworld-p01.pddl",
        "triangle-tireworld-p02.pddl",
        "triangle-tireworld-p03.pddl",
        "2-tireworlds-p01.pddl",
        "ex-blocksworld-p01.pddl",
        "elevators-p01.pddl",
    ] {
        let text = std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        corpus.push((text, None));
    }
    run(&corpus, 512);
}
