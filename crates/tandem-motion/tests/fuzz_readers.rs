//! Property-based fuzzing (proptest, stable Rust) of the readers of untrusted files: `.npy`, CSV,
//! CSV with named columns, task-parameterized demo JSON (with frame names), frames JSON, and the
//! model-file loader (versions 1 and 2) (a model it accepts is
//! also reproduced). Each input is a file of the seed corpus (`tests/corpus/`) under a random
//! list of mutations: byte flips, insertions, deletions, chunk duplication, truncation, and
//! replacement of a number by a hostile one (1e308, -1, 2^64, 1e-320, ...). The property: the
//! reader returns (Ok or a clear error), never panics, and takes under a second per input.
//!
//! `cargo test` runs a bounded number of cases per target (`TANDEM_FUZZ_CASES`, default 1000). The
//! long run, in release and at low priority (see the README, "Limits, files and exit codes"):
//!
//! ```text
//! cargo test --release -p tandem-motion --test fuzz_readers --no-run
//! TANDEM_FUZZ_CASES=1000000 nice -n 19 /usr/bin/time -v target/release/deps/fuzz_readers-* \
//!     --test-threads 1 --nocapture
//! ```
//!
//! Every target prints its count of inputs, accepted inputs and the slowest input.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::path::Path;
use std::time::{Duration, Instant};
use tandem_motion::{io, model_file};

const HOSTILE: [&str; 14] = [
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0.0",
    "-1",
    "1e12",
    "1e300",
    "18446744073709551616",
    "4294967296",
    "NaN",
    "1.0000000001",
    "[]",
    "{}",
];

#[derive(Clone, Debug)]
enum Mutation {
    Flip(usize, u8),
    Insert(usize, u8),
    Delete(usize, usize),
    Duplicate(usize, usize),
    Truncate(usize),
    Number(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Mutation::Flip(p, b)),
        (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Mutation::Insert(p, b)),
        (any::<usize>(), 1usize..16).prop_map(|(p, n)| Mutation::Delete(p, n)),
        (any::<usize>(), 1usize..64).prop_map(|(p, n)| Mutation::Duplicate(p, n)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 0..HOSTILE.len()).prop_map(|(k, h)| Mutation::Number(k, h)),
    ]
}

/// Byte spans of the numbers in `b` (runs of digits, signs, dots and exponents).
fn numbers(b: &[u8]) -> Vec<(usize, usize)> {
    let is_num = |c: u8| c.is_ascii_digit() || matches!(c, b'-' | b'+' | b'.' | b'e' | b'E');
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            let s = i;
            while i < b.len() && is_num(b[i]) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn apply(seed: &[u8], muts: &[Mutation]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for m in muts {
        let at = |p: usize, len: usize| if len == 0 { 0 } else { p % len };
        match *m {
            Mutation::Flip(p, x) if !b.is_empty() => {
                let i = at(p, b.len());
                b[i] ^= x;
            }
            Mutation::Insert(p, x) => {
                let i = at(p, b.len() + 1);
                b.insert(i, x);
            }
            Mutation::Delete(p, n) if !b.is_empty() => {
                let i = at(p, b.len());
                b.drain(i..(i + n).min(b.len()));
            }
            Mutation::Duplicate(p, n) if !b.is_empty() && b.len() < 1 << 16 => {
                let i = at(p, b.len());
                let chunk = b[i..(i + n).min(b.len())].to_vec();
                b.splice(i..i, chunk);
            }
            Mutation::Truncate(p) => {
                let i = at(p, b.len() + 1);
                b.truncate(i);
            }
            Mutation::Number(k, h) => {
                let spans = numbers(&b);
                if !spans.is_empty() {
                    let (s, e) = spans[k % spans.len()];
                    b.splice(s..e, HOSTILE[h].bytes());
                }
            }
            _ => {}
        }
    }
    b
}

fn corpus(ext: &[&str]) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            ext.iter().any(|x| name.starts_with(x) || name.ends_with(x))
        })
        .collect();
    files.sort();
    assert!(
        !files.is_empty(),
        "no corpus files for {ext:?} in {}",
        dir.display()
    );
    files.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

fn cases() -> u32 {
    std::env::var("TANDEM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1000)
}

/// Runs `target` on mutated corpus inputs; `target` returns whether the input was accepted.
fn fuzz(name: &str, seeds: Vec<Vec<u8>>, target: impl Fn(&[u8]) -> bool) {
    let n = cases();
    let mut runner = TestRunner::new(Config {
        cases: n,
        failure_persistence: None,
        ..Config::default()
    });
    let slowest = std::cell::Cell::new(Duration::ZERO);
    let accepted = std::cell::Cell::new(0u64);
    let strat = (0..seeds.len(), prop::collection::vec(mutation(), 0..8));
    let t0 = Instant::now();
    runner
        .run(&strat, |(i, muts)| {
            let input = apply(&seeds[i], &muts);
            let t = Instant::now();
            let ok = target(&input);
            let dt = t.elapsed();
            accepted.set(accepted.get() + ok as u64);
            slowest.set(slowest.get().max(dt));
            prop_assert!(dt < Duration::from_secs(1), "{name}: {dt:?} on one input");
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    println!(
        "fuzz {name}: {n} inputs, {} accepted, 0 panics, slowest input {:.3} ms, total {:.1} s",
        accepted.get(),
        slowest.get().as_secs_f64() * 1e3,
        t0.elapsed().as_secs_f64()
    );
}

#[test]
fn fuzz_npy() {
    fuzz("npy", corpus(&[".npy"]), |b| {
        io::parse_npy(b, Path::new("f.npy")).is_ok()
    });
}

#[test]
fn fuzz_csv() {
    fuzz("csv", corpus(&[".csv"]), |b| {
        let Ok(text) = io::text_from_bytes(b.to_vec(), Path::new("f.csv")) else {
            return false;
        };
        io::parse_csv(&text, Path::new("f.csv")).is_ok()
    });
}

#[test]
fn fuzz_tp_json() {
    fuzz("tp-json", corpus(&["tp"]), |b| {
        let Ok(text) = io::text_from_bytes(b.to_vec(), Path::new("f.json")) else {
            return false;
        };
        io::parse_tp_json(&text, Path::new("f.json")).is_ok()
    });
}

#[test]
fn fuzz_named_csv() {
    fuzz("named-csv", corpus(&["named"]), |b| {
        let Ok(text) = io::text_from_bytes(b.to_vec(), Path::new("f.csv")) else {
            return false;
        };
        tandem_motion::named::parse_tp_csv(&text, Path::new("f.csv")).is_ok()
    });
}

#[test]
fn fuzz_tp_json_set() {
    fuzz("tp-json-set", corpus(&["tp"]), |b| {
        let Ok(text) = io::text_from_bytes(b.to_vec(), Path::new("f.json")) else {
            return false;
        };
        io::parse_tp_json_set(&text, Path::new("f.json")).is_ok()
    });
}

#[test]
fn fuzz_frames_json() {
    fuzz("frames-json", corpus(&["frames"]), |b| {
        let Ok(text) = io::text_from_bytes(b.to_vec(), Path::new("f.json")) else {
            return false;
        };
        io::parse_frames_json(&text, Path::new("f.json")).is_ok()
    });
}

#[test]
fn fuzz_model_file() {
    fuzz("model", corpus(&["model"]), |b| {
        let Ok(text) = io::text_from_bytes(b.to_vec(), Path::new("m.json")) else {
            return false;
        };
        match model_file::model_from_json(&text, Path::new("m.json")) {
            // An accepted model must also reproduce without a panic (an error is fine).
            Ok(m) => {
                let h = m.hsmm();
                let _ = h.state_sequence(300, 1.5);
                let _ = h.forward_variable(50, 0.7);
                true
            }
            Err(_) => false,
        }
    });
}
