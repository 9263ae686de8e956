//! The long run of the PPDDL fuzz target (`fuzz/target.rs`): N structure-aware mutants of the
//! seed corpus through the parser and grounder, reporting panics, the slowest input and the peak
//! memory (VmHWM; run it under `/usr/bin/time -v` for the same figure from outside).
//!
//! ```text
//! nice -n 19 /usr/bin/time -v cargo run --release -p tandem-ppddl --example fuzz -- 1000000 [SEED] [SLOWEST_OUT]
//! ```
//! Exit status 1 if any input panicked (each is printed) or took more than 10 s.

#[path = "../fuzz/target.rs"]
mod target;

use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use target::{Verdict, corpus, run_one};

fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let seed: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(0);
    let slow_out = args.get(3).cloned();
    // Panics are counted and printed by us, not by the default hook on every input.
    std::panic::set_hook(Box::new(|_| {}));
    let corpus = corpus();
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &key),
    );
    let strategy = (
        any::<u32>(),
        any::<bool>(),
        prop::collection::vec((any::<u8>(), any::<u32>(), any::<u32>()), 1..4),
    );
    let (mut tasks, mut rejected, mut limits, mut panics, mut over10) =
        (0u64, 0u64, 0u64, 0u64, 0u64);
    let mut slowest = (0.0f64, String::new());
    let t0 = std::time::Instant::now();
    for i in 0..n {
        let (which, in_problem, ops) = match strategy.new_tree(&mut runner) {
            Ok(t) => t.current(),
            Err(e) => panic!("strategy: {e}"),
        };
        let seed = &corpus[which as usize % corpus.len()];
        let (v, dt, input) = run_one(seed, in_problem, &ops);
        let dt = dt.as_secs_f64();
        if dt > slowest.0 {
            slowest = (dt, input.clone());
        }
        if dt > 10.0 {
            over10 += 1;
        }
        match v {
            Verdict::Task => tasks += 1,
            Verdict::Rejected => rejected += 1,
            Verdict::Limit => limits += 1,
            Verdict::Panic(m) => {
                panics += 1;
                println!("PANIC at input {i}: {m}\n{input}\n");
            }
        }
        if (i + 1) % 100_000 == 0 {
            eprintln!(
                "{} inputs, {:.0} s, slowest {:.4} s, peak {} KiB",
                i + 1,
                t0.elapsed().as_secs_f64(),
                slowest.0,
                peak_rss_kib().unwrap_or(0)
            );
        }
    }
    if let Some(p) = slow_out {
        let _ = std::fs::write(&p, &slowest.1);
    }
    println!(
        "inputs {n} (seed {seed}, {} seeds): loaded {tasks}, rejected {rejected}, limit {limits}, \
         panics {panics}, over 10 s {over10}; slowest input {:.4} s; total {:.0} s; peak memory \
         (VmHWM) {} KiB",
        corpus.len(),
        slowest.0,
        t0.elapsed().as_secs_f64(),
        peak_rss_kib().unwrap_or(0)
    );
    if panics > 0 || over10 > 0 {
        std::process::exit(1);
    }
}
