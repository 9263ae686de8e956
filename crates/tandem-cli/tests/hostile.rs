//! Hostile input to `learn`, `reproduce`, `run` and `experiment` (issue 13), one regression test
//! per class, on the real binary; and a reduced `experiment all` whose figures must stay within
//! the bands documented on [`reduced_experiment_all_stays_within_its_bands`].

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::TempDir as Dir;

/// Runs the binary; returns (exit code, stdout, stderr) after checking it did not panic.
fn tandem(cwd: &Path, args: &[&str]) -> (i32, String, String) {
    let (code, so, se) = common::run_tandem(cwd, args);
    (code.expect("not killed by a signal"), so, se)
}

fn expect_error(cwd: &Path, args: &[&str], needles: &[&str]) -> String {
    let (code, _, se) = tandem(cwd, args);
    assert_eq!(code, 2, "{args:?}: exit {code}\n{se}");
    for n in needles {
        assert!(se.contains(n), "{args:?}: {n:?} not in\n{se}");
    }
    se
}

fn demo_csv(i: usize) -> String {
    (0..60)
        .map(|t| {
            let s = t as f64 / 59.0;
            format!("{},{}\n", s + 0.01 * i as f64, (3.0 * s).sin())
        })
        .collect()
}

/// Three CSV demos and a model learned from them.
fn learned(d: &Dir) -> PathBuf {
    for i in 0..3 {
        d.write(&format!("d{i}.csv"), demo_csv(i));
    }
    let (code, _, se) = tandem(
        &d.0,
        &[
            "learn", "d0.csv", "d1.csv", "d2.csv", "-k", "3", "-o", "m.json",
        ],
    );
    assert_eq!(code, 0, "{se}");
    d.0.join("m.json")
}

fn npy(shape: &str, n: usize) -> Vec<u8> {
    let mut h = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
    while (11 + h.len()) % 64 != 0 {
        h.push(' ');
    }
    h.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(h.len() as u16).to_le_bytes());
    out.extend_from_slice(h.as_bytes());
    out.resize(out.len() + 8 * n, 0);
    out
}

#[test]
fn learn_rejects_hostile_data_and_columns() {
    let d = Dir::new("learn");
    d.write("big.npy", npy("(4294967296, 4294967296, 16)", 4));
    expect_error(&d.0, &["learn", "big.npy", "-k", "2"], &["big.npy", "2^64"]);
    d.write("typo.csv", "1.0,2.O\n3,4\n5,6\n");
    expect_error(
        &d.0,
        &["learn", "typo.csv", "-k", "2"],
        &["typo.csv:1:", "header"],
    );
    d.write("d0.csv", demo_csv(0));
    let huge = format!("0..{}", u64::MAX);
    expect_error(
        &d.0,
        &["learn", "d0.csv", "-k", "2", "--columns", &huge],
        &["out of range", "2 columns"],
    );
    expect_error(
        &d.0,
        &["learn", "/dev/zero", "-k", "2"],
        &["/dev/zero", "--max-input-bytes"],
    );
    expect_error(
        &d.0,
        &["learn", "d0.csv", "-k", "2", "--max-input-bytes", "100"],
        &["input size limit of 100 bytes", "--max-input-bytes"],
    );
    // A headerless CSV starting with a byte-order mark keeps its first sample (60 rows: 60 is the
    // total of the mean durations printed).
    let mut bom = b"\xef\xbb\xbf".to_vec();
    bom.extend(demo_csv(0).replace('\n', "\r\n").into_bytes());
    d.write("bom.csv", bom);
    let (code, so, se) = tandem(&d.0, &["learn", "bom.csv", "-k", "1", "-o", "bom.json"]);
    assert_eq!(code, 0, "{se}");
    assert!(so.contains("mean duration 60.0 steps"), "{so}");
}

#[test]
fn learn_reports_em_that_did_not_converge() {
    let d = Dir::new("em");
    learned(&d);
    let (code, so, se) = tandem(
        &d.0,
        &[
            "learn",
            "d0.csv",
            "d1.csv",
            "d2.csv",
            "-k",
            "3",
            "--max-iter",
            "2",
            "-o",
            "m2.json",
        ],
    );
    assert_eq!(code, 3, "exit 3 for a result short of its tolerance\n{se}");
    assert!(
        so.contains("NOT converged") && so.contains("tolerance"),
        "{so}"
    );
    assert!(se.contains("warning: EM did not converge"), "{se}");
    assert!(d.0.join("m2.json").exists(), "the model is still written");
}

#[test]
fn reproduce_limits_and_hostile_models() {
    let d = Dir::new("reproduce");
    learned(&d);
    for h in [u64::MAX.to_string(), "1000000000".into()] {
        expect_error(
            &d.0,
            &["reproduce", "m.json", "--horizon", &h],
            &["--max-horizon"],
        );
    }
    let text = std::fs::read_to_string(d.0.join("m.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for mu in [1e12, 1e300, -1.0] {
        let mut w = v.clone();
        w["primitives"][0]["model"]["durations"]["mu_d"][0] = serde_json::json!(mu);
        d.write("bad.json", w.to_string());
        expect_error(
            &d.0,
            &["reproduce", "bad.json"],
            &["bad.json", "MAX_DURATION_STEPS"],
        );
    }
    let mut w = v.clone();
    let s = w["primitives"][0]["model"]["hmm"]["sigma"][0][0][1]
        .as_f64()
        .unwrap();
    w["primitives"][0]["model"]["hmm"]["sigma"][0][0][1] = serde_json::json!(s + 1e-6);
    d.write("asym.json", w.to_string());
    expect_error(&d.0, &["reproduce", "asym.json"], &["not symmetric"]);
    expect_error(&d.0, &["reproduce", "/dev/zero"], &["--max-input-bytes"]);
    // 10^5 steps in well under a second of work (it was 11 s, quadratic in the horizon).
    let (code, so, _) = tandem(&d.0, &["reproduce", "m.json", "--horizon", "100000"]);
    assert_eq!(code, 0);
    assert!(so.contains("\"horizon\": 100000"));
}

#[cfg(unix)]
#[test]
fn outputs_are_never_clobbered_and_write_errors_fail() {
    use std::os::unix::fs::FileTypeExt;
    let d = Dir::new("outputs");
    learned(&d);
    d.write("keep.csv", "mine");
    expect_error(
        &d.0,
        &["reproduce", "m.json", "--horizon", "5", "-o", "keep.csv"],
        &["already exists", "--force"],
    );
    assert_eq!(
        std::fs::read_to_string(d.0.join("keep.csv")).unwrap(),
        "mine"
    );
    // --force on /dev/null writes into the device; it stays a device.
    let (code, _, se) = tandem(
        &d.0,
        &[
            "reproduce",
            "m.json",
            "--horizon",
            "5",
            "-o",
            "/dev/null",
            "--force",
        ],
    );
    assert_eq!(code, 0, "{se}");
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    expect_error(
        &d.0,
        &[
            "reproduce",
            "m.json",
            "--horizon",
            "5",
            "-o",
            "/dev/full",
            "--force",
        ],
        &["No space left"],
    );
    let (code, _, _) = tandem(
        &d.0,
        &[
            "learn",
            "d0.csv",
            "d1.csv",
            "-k",
            "2",
            "-o",
            "/dev/full",
            "--force",
        ],
    );
    assert_eq!(code, 2);
    // A link is written through: the link stays, its target gets the text.
    d.write("target.json", "old");
    std::os::unix::fs::symlink(d.0.join("target.json"), d.0.join("link.json")).unwrap();
    let (code, _, se) = tandem(
        &d.0,
        &[
            "reproduce",
            "m.json",
            "--horizon",
            "5",
            "-o",
            "link.json",
            "--force",
        ],
    );
    assert_eq!(code, 0, "{se}");
    assert!(
        std::fs::symlink_metadata(d.0.join("link.json"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(d.0.join("target.json"))
            .unwrap()
            .contains("state_seq")
    );
    // Standard output on a full device: an error, not a panic.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["reproduce", "m.json", "--horizon", "5"])
        .current_dir(&d.0)
        .stdout(full)
        .output()
        .unwrap();
    assert_eq!(
        st.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
}

#[test]
fn run_and_experiment_refuse_hostile_counts_and_files() {
    let d = Dir::new("counts");
    let max = u64::MAX.to_string();
    for cmd in ["run", "experiment"] {
        let with = |extra: &[&str]| -> Vec<String> {
            let mut a = vec![cmd.to_string()];
            if cmd == "experiment" {
                a.push("ask".into());
            }
            a.extend(extra.iter().map(|x| x.to_string()));
            a
        };
        let check = |extra: &[&str], needles: &[&str]| {
            let a = with(extra);
            let a: Vec<&str> = a.iter().map(String::as_str).collect();
            expect_error(&d.0, &a, needles);
        };
        check(&["--episodes", "18446744073709551615"], &["--max-episodes"]);
        check(&["--episodes", "2", "--seed", &max], &["largest seed"]);
        check(&["--models", "/dev/zero"], &["not a regular file"]);
        d.write("huge.json", vec![b' '; 2000]);
        check(
            &["--models", "huge.json", "--max-input-bytes", "1000"],
            &["--max-input-bytes"],
        );
    }
}

/// `run` with an empty primitives cache: moved aside with a warning and re-learned; a log that
/// cannot be written (`--log /dev/full`) is a non-zero exit; two runs in one folder never share a
/// log name.
#[test]
fn run_recovers_an_empty_cache_and_fails_on_a_lost_log() {
    let d = Dir::new("run");
    d.write("prim.json", "");
    let (code, so, se) = tandem(
        &d.0,
        &[
            "run",
            "--quiet",
            "--models",
            "prim.json",
            "--log",
            "/dev/full",
            "--force",
        ],
    );
    assert!(
        se.contains("moved aside") && se.contains("re-learned"),
        "{se}"
    );
    assert!(d.0.join("prim.json.corrupt-1").exists());
    assert!(so.contains("summary: seed 1"), "{so}");
    assert_eq!(
        code, 2,
        "a log that could not be written fails the run\n{se}"
    );
    assert!(se.contains("could not be written"), "{se}");
    // Two concurrent runs, same seed, same folder: two logs.
    let spawn = || {
        Command::new(env!("CARGO_BIN_EXE_tandem"))
            .args(["run", "--quiet", "--models", "prim.json"])
            .current_dir(&d.0)
            .output()
            .unwrap()
    };
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(spawn);
        let b = s.spawn(spawn);
        (a.join().unwrap(), b.join().unwrap())
    });
    for o in [&a, &b] {
        assert!(
            matches!(o.status.code(), Some(0 | 1)),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let mut logs: Vec<String> = std::fs::read_dir(d.0.join("out"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".jsonl"))
        .collect();
    logs.sort();
    assert_eq!(logs, ["episode-1-1.jsonl", "episode-1.jsonl"]);
}

/// The reduced `experiment all`: 3 episodes per condition, seed 1 (the episodes are seeded, so the
/// figures do not depend on the number of threads). Bands:
/// - recovery: replanning fits in every episode; the fixed plan in at most 2 of 3;
/// - ask: every condition fits in at least 2 of 3 episodes; a fidgety user is asked to hold still
///   at least as often as a calm one (and at least once per episode); a non-informative user is
///   informed after repeated failures (> 0 per episode). (With 3 episodes "more often" is noise for
///   both asks, 1.33 vs 1.33 and 1.00 vs 1.33 for seed 1: the strict comparisons are the full run's.)
/// - speed: every matched profile moves at its preferred speed in at least 90 % of the motions;
///   the mismatched model scares and replans more than the matched one;
/// - safety: no violation of the speed bound near the foot or of the force bound.
#[test]
fn reduced_experiment_all_stays_within_its_bands() {
    let d = Dir::new("experiment-all");
    let (code, so, se) = tandem(
        &d.0,
        &[
            "experiment",
            "all",
            "--episodes",
            "3",
            "--seed",
            "1",
            "--json",
            "--models",
            "prim.json",
        ],
    );
    assert!(matches!(code, 0 | 1), "{se}");
    let v: serde_json::Value = serde_json::from_str(&so).expect("JSON on stdout");
    assert_eq!(v["safety_violations"], 0, "{se}");
    let exps = v["experiments"].as_array().unwrap();
    let row = |e: usize, label: &str| -> serde_json::Value {
        exps[e]["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["label"].as_str().unwrap().starts_with(label))
            .unwrap_or_else(|| panic!("no row {label}"))
            .clone()
    };
    let f = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap();
    assert_eq!(exps.len(), 3);
    // Recovery.
    assert_eq!(f(&row(0, "replanning"), "success_rate"), 1.0, "{se}");
    assert!(
        f(&row(0, "fixed plan"), "success_rate") <= 2.0 / 3.0 + 1e-9,
        "{se}"
    );
    // Ask.
    for r in exps[1]["rows"].as_array().unwrap() {
        assert!(f(r, "success_rate") >= 2.0 / 3.0 - 1e-9, "{r}");
    }
    assert!(
        f(&row(1, "fidgety"), "asks_hold_still") >= f(&row(1, "calm"), "asks_hold_still")
            && f(&row(1, "fidgety"), "asks_hold_still") >= 1.0,
        "{se}"
    );
    assert!(f(&row(1, "jumpy+fidgety"), "informs_after_repeated_failure") > 0.0);
    // Speed.
    for (label, idx) in [
        ("matched slow", 0),
        ("matched medium", 1),
        ("matched quick", 2),
    ] {
        for r in exps[2]["rows"].as_array().unwrap() {
            if r["label"].as_str().unwrap().starts_with(label) {
                assert!(r["speed_share"][idx].as_f64().unwrap() >= 0.9, "{r}");
            }
        }
    }
    let matched = row(2, "matched slow,informative");
    let mismatch = exps[2]["rows"].as_array().unwrap().last().unwrap().clone();
    assert!(f(&mismatch, "scares") > f(&matched, "scares"), "{se}");
    assert!(f(&mismatch, "replans") > f(&matched, "replans"), "{se}");
}
