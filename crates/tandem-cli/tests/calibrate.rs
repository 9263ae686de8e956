//! `tandem calibrate` and `--calibration FILE` end to end: the file written, no clobbering, and
//! every bad input (a corrupt line, a cut-off last line, another domain or log version, a foreign
//! or broken calibration file) a clear message naming the file and line, exit 2, never a panic.

use std::path::Path;

mod common;
use common::TempDir;
use tandem_exec::log::{LOG_FORMAT_VERSION, LogLine, PredictedOutcome, Record};

/// Runs the binary in `cwd`: (exit code, stdout, stderr); fails the test on a panic.
fn tandem(cwd: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    common::run_tandem(cwd, args)
}

fn line(r: Record) -> String {
    serde_json::to_string(&LogLine {
        t_sim: 0.5,
        t_wall: 0.0,
        record: r,
    })
    .unwrap()
        + "\n"
}

/// An episode log of the real format: `n` insertions of a medium,informative user, every other
/// one a failure with the foot withdrawn.
fn log(n: usize) -> String {
    let v = |x: &[&str]| x.iter().map(|s| s.to_string()).collect::<Vec<String>>();
    let mut s = line(Record::EpisodeStart {
        seed: 1,
        user_model: "medium,informative".into(),
        user_true: "medium,informative".into(),
        problem: "medium-informative".into(),
        replanning: true,
        domain: "shoe-fitting".into(),
        log_version: LOG_FORMAT_VERSION,
    });
    let pre = ["(shoe-grasped)", "(at-foot)", "(informed)"];
    for i in 0..n {
        let post = if i % 2 == 0 {
            v(&["(shoe-grasped)", "(shoe-fitted)"])
        } else {
            v(&["(shoe-grasped)", "(foot-away)", "(failed)"])
        };
        s += &line(Record::Observe { facts: v(&pre) });
        s += &line(Record::Action {
            step: i,
            action: "insert_foot medium".into(),
            speed: Some("medium".into()),
            primitives: v(&["insert_foot"]),
            predicted: vec![PredictedOutcome {
                prob: 0.85,
                facts: v(&["(shoe-grasped)", "(shoe-fitted)"]),
            }],
        });
        s += &line(Record::Outcome {
            action: "insert_foot medium".into(),
            observed: post,
            expected: vec![],
            status: "expected".into(),
            prob: 0.85,
            duration: 4.0,
        });
    }
    s
}

#[test]
fn calibrate_writes_a_file_that_runs_accept_and_never_clobbers() {
    let d = TempDir::new("calibrate-ok");
    d.write("a.jsonl", log(6));
    // BOM and CRLF line ends, and a last line cut off mid-record (a warning, not an error).
    let text = log(4);
    let cut = format!("\u{feff}{}", &text[..text.len() - 30].replace('\n', "\r\n"));
    d.write("b.jsonl", cut);
    let (code, out, err) = tandem(&d.0, &["calibrate", "a.jsonl", "b.jsonl", "-o", "cal.json"]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(
        err.contains("warning: b.jsonl:13: the last line is cut off"),
        "{err}"
    );
    // 6 + 3 insertions, 5 fitted: predicted 0.85, observed 5/9.
    assert!(out.contains("insert_foot medium"), "{out}");
    assert!(out.contains("0.850      0.556"), "{out}");
    let cal = std::fs::read_to_string(d.path("cal.json")).unwrap();
    assert!(cal.contains("\"format\": \"tandem-calibration\""), "{cal}");
    assert!(cal.contains("\"episodes\": 2"), "{cal}");
    // Existing output: refused without --force, replaced with it; a log is never the output.
    let (code, _, err) = tandem(&d.0, &["calibrate", "a.jsonl", "-o", "cal.json"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("already exists; pass --force"), "{err}");
    let (code, _, _) = tandem(&d.0, &["calibrate", "a.jsonl", "-o", "cal.json", "--force"]);
    assert_eq!(code, Some(0));
    let (code, _, err) = tandem(&d.0, &["calibrate", "a.jsonl", "-o", "a.jsonl", "--force"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("is one of the logs"), "{err}");
    assert_eq!(std::fs::read_to_string(d.path("a.jsonl")).unwrap(), log(6));
}

#[test]
fn calibrate_names_the_file_and_line_of_bad_logs() {
    let d = TempDir::new("calibrate-bad");
    let good = log(3);
    let mut lines: Vec<&str> = good.lines().collect();
    lines[4] = "{\"t_sim\": 1, \"kind\": \"outc";
    d.write("corrupt.jsonl", lines.join("\n") + "\n");
    d.write(
        "domain.jsonl",
        good.replace("\"shoe-fitting\"", "\"blocksworld\""),
    );
    d.write(
        "version.jsonl",
        good.replace(
            &format!("\"log_version\":{LOG_FORMAT_VERSION}"),
            "\"log_version\":99",
        ),
    );
    d.write("fact.jsonl", good.replacen("(at-foot)", "(at-knee)", 1));
    for (file, needle) in [
        (
            "corrupt.jsonl",
            "corrupt.jsonl:5: not an episode-log record",
        ),
        (
            "domain.jsonl",
            "domain.jsonl:1: a log of domain \"blocksworld\"",
        ),
        (
            "version.jsonl",
            "version.jsonl:1: episode log format version 99",
        ),
        (
            "fact.jsonl",
            "fact.jsonl:2: \"(at-knee)\" is not a fluent fact",
        ),
        ("missing.jsonl", "missing.jsonl"),
    ] {
        let (code, _, err) = tandem(&d.0, &["calibrate", file, "-o", "out.json"]);
        assert_eq!(code, Some(2), "{file}: {err}");
        assert!(err.contains(needle), "{file}: {err}");
        assert!(!d.path("out.json").exists(), "{file}: nothing written");
    }
    let (code, _, err) = tandem(
        &d.0,
        &["calibrate", "missing.jsonl", "--prior-strength", "0"],
    );
    assert_eq!(code, Some(2));
    assert!(err.contains("prior strength 0"), "{err}");
}

#[test]
fn foreign_or_broken_calibration_files_are_refused_before_any_work() {
    let d = TempDir::new("calibrate-refused");
    d.write("a.jsonl", log(4));
    let (code, _, err) = tandem(&d.0, &["calibrate", "a.jsonl", "-o", "cal.json"]);
    assert_eq!(code, Some(0), "{err}");
    let cal = std::fs::read_to_string(d.path("cal.json")).unwrap();
    d.write(
        "foreign.json",
        cal.replace("\"domain\": \"shoe-fitting\"", "\"domain\": \"tireworld\""),
    );
    d.write("v9.json", cal.replace("\"version\": 1,", "\"version\": 9,"));
    d.write("cut.json", &cal[..cal.len() / 2]);
    d.write(
        "sum.json",
        cal.replace("\"posterior\": 0.", "\"posterior\": 0.0"),
    );
    for (file, needle) in [
        ("foreign.json", "the calibration is of domain \"tireworld\""),
        ("v9.json", "v9.json: calibration file version 9"),
        ("cut.json", "cut.json:"),
        ("sum.json", "sum to"),
        ("missing.json", "missing.json"),
    ] {
        for cmd in [
            &["run", "--calibration", file][..],
            &["experiment", "speed", "--calibration", file][..],
        ] {
            let (code, _, err) = tandem(&d.0, cmd);
            assert_eq!(code, Some(2), "{cmd:?}: {err}");
            assert!(err.contains(needle), "{cmd:?}: {err}");
            // Refused before the primitives are learned.
            assert!(!d.path("out/primitives.json").exists(), "{cmd:?}");
        }
    }
}
