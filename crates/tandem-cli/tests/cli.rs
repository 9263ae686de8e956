//! End-to-end tests of the `tandem` binary: exit codes, the JSON a script reads, the files written,
//! and the error messages a user sees on bad input (file:line:col with a caret, never a panic).
//!
//! Every test runs the real binary (`CARGO_BIN_EXE_tandem`) in its own temporary directory
//! (`<tmp>/tandem-cli-<pid>-<test>`), removed when the test ends.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde_json::Value;

mod common;
use common::TempDir;

/// The workspace root (domains/ lives there).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn garment_domain() -> PathBuf {
    root().join("tasks/shoe/domain.ppddl")
}

fn garment_problem() -> PathBuf {
    root().join("tasks/shoe/problems/slow-informative.ppddl")
}

/// What one invocation gave.
struct Out {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

impl Out {
    /// Panics (fails the test) when the binary panicked or was killed.
    fn no_panic(&self, what: &str) -> &Self {
        assert!(
            !self.stderr.contains("panicked") && !self.stderr.contains("RUST_BACKTRACE"),
            "{what}: the binary panicked:\n{}",
            self.stderr
        );
        assert!(self.code.is_some(), "{what}: killed by a signal");
        self
    }

    fn success(&self, what: &str) -> &Self {
        self.no_panic(what);
        assert_eq!(
            self.code,
            Some(0),
            "{what}: expected exit 0\nstdout:\n{}\nstderr:\n{}",
            self.stdout,
            self.stderr
        );
        self
    }

    fn failure(&self, what: &str) -> &Self {
        self.no_panic(what);
        assert_ne!(
            self.code,
            Some(0),
            "{what}: expected a non-zero exit\nstdout:\n{}",
            self.stdout
        );
        self
    }
}

/// Runs `tandem ARGS` in `cwd`.
fn tandem(cwd: &Path, args: &[&dyn AsRef<std::ffi::OsStr>]) -> Out {
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args.iter().map(|a| a.as_ref()))
        .current_dir(cwd)
        .env_remove("TANDEM_LOG")
        .stdin(Stdio::null())
        .output()
        .expect("spawn tandem");
    Out {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn json(text: &str, what: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{what}: not JSON ({e}):\n{text}"))
}

fn num(v: &Value, key: &str) -> f64 {
    let x = v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("field {key:?} missing or not a number in {v}"));
    assert!(x.is_finite(), "field {key:?} is not finite: {x}");
    x
}

// ------------------------------------------------------------------------------------------------
// tandem plan
// ------------------------------------------------------------------------------------------------

#[test]
fn plan_json_report_of_the_garment_domain() {
    let dir = TempDir::new("plan_json");
    let out = tandem(
        &dir.0,
        &[&"plan", &garment_domain(), &garment_problem(), &"--json"],
    );
    out.success("plan --json");
    let v = json(&out.stdout, "plan --json stdout");
    assert_eq!(v["solver"], "lrtdp");
    assert_eq!(v["criterion"], "reward");
    assert_eq!(v["domain"], "shoe-fitting");
    assert_eq!(v["problem"], "slow-informative");
    let gp = num(&v, "goal_probability");
    assert!((gp - 1.0).abs() < 1e-6, "goal probability {gp}");
    let value = num(&v, "value");
    let steps = num(&v, "expected_steps");
    // Every action has reward R_d = -1 and the goal reward pays for finishing, so the value is
    // below the goal reward and at least a handful of actions are needed (grasp, approach, ...).
    assert!((4.0..100.0).contains(&steps), "expected steps {steps}");
    assert!(value > 0.0 && value < 100.0, "value {value}");
    let reachable = v["states_reachable"].as_u64().expect("states_reachable");
    let expanded = v["states_expanded"].as_u64().expect("states_expanded");
    assert!(
        expanded > 0 && expanded <= reachable,
        "{expanded} / {reachable}"
    );
    let first = v["first_action"].as_str().expect("first_action");
    assert!(!first.is_empty());
    assert!(num(&v, "seconds") >= 0.0);
    assert!(
        v.get("success_rate").is_none(),
        "no simulation figures without --simulate"
    );

    // The exact reference (value iteration) agrees with LRTDP on the optimal value.
    let vi = tandem(
        &dir.0,
        &[
            &"plan",
            &garment_domain(),
            &garment_problem(),
            &"--json",
            &"--solver",
            &"vi",
        ],
    );
    vi.success("plan --solver vi");
    let vi = json(&vi.stdout, "plan --solver vi");
    assert_eq!(vi["solver"], "vi");
    let vi_value = num(&vi, "value");
    assert!(
        (vi_value - value).abs() < 1e-6 * value.abs().max(1.0),
        "VI {vi_value} vs LRTDP {value}"
    );
    assert_eq!(vi["first_action"], v["first_action"]);
    assert!(vi.get("heuristic").is_none(), "no heuristic for vi: {vi}");
    assert_eq!(v["heuristic"], "pdb");

    // LRTDP with h_max, LM-cut (and with h = 0) finds the same value as with the default.
    for h in ["hmax", "lmcut", "zero"] {
        let o = tandem(
            &dir.0,
            &[
                &"plan",
                &garment_domain(),
                &garment_problem(),
                &"--json",
                &"--heuristic",
                &h,
            ],
        );
        o.success("plan --heuristic");
        let o = json(&o.stdout, "plan --heuristic");
        assert_eq!(o["heuristic"], h);
        let hv = num(&o, "value");
        assert!(
            (hv - value).abs() < 1e-6 * value.abs().max(1.0),
            "{h} {hv} vs pdb {value}"
        );
    }

    // --policy writes the state -> action table; the initial state's action is the first action.
    let pol = dir.path("policy.json");
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &garment_domain(),
            &garment_problem(),
            &"--policy",
            &pol,
        ],
    );
    out.success("plan --policy");
    let p = json(&std::fs::read_to_string(&pol).unwrap(), "policy file");
    let states = p["states"].as_array().expect("states array");
    assert!(!states.is_empty());
    let init = states
        .iter()
        .find(|s| s["facts"].as_array().is_some_and(Vec::is_empty))
        .expect("the initial (empty) state is in the policy");
    assert_eq!(init["action"].as_str(), Some(first), "{init}");

    // The plain-text report carries the same figures.
    let txt = tandem(&dir.0, &[&"plan", &garment_domain(), &garment_problem()]);
    txt.success("plan (text)");
    assert!(txt.stdout.contains("goal probability"), "{}", txt.stdout);
    assert!(txt.stdout.contains(first), "{}", txt.stdout);
}

#[test]
fn plan_simulation_is_seeded_and_dot_is_written() {
    let dir = TempDir::new("plan_sim");
    let dot = dir.path("policy.dot");
    let run = |dot: Option<&Path>| {
        let (d, p) = (garment_domain(), garment_problem());
        let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![
            &"plan",
            &d,
            &p,
            &"--json",
            &"--simulate",
            &"50",
            &"--seed",
            &"3",
        ];
        if let Some(f) = &dot {
            args.push(&"--dot");
            args.push(f);
        }
        let out = tandem(&dir.0, &args);
        out.success("plan --simulate");
        json(&out.stdout, "plan --simulate")
    };
    let a = run(Some(&dot));
    let sr = num(&a, "success_rate");
    assert!((0.0..=1.0).contains(&sr), "success rate {sr}");
    // The policy reaches the goal with probability ~1 and the action cap is 10 000.
    assert!(sr > 0.9, "success rate {sr}");
    let mr = num(&a, "mean_reward");
    assert!(mr > 0.0 && mr < 100.0, "mean reward {mr}");
    assert_eq!(a["runs"].as_u64(), Some(50));
    assert!(num(&a, "mean_steps") >= 1.0);

    let text = std::fs::read_to_string(&dot).expect("--dot file written");
    assert!(text.trim_start().starts_with("digraph"), "{text}");
    assert!(text.trim_end().ends_with('}'), "DOT not closed");
    assert!(text.contains("->"), "DOT without edges");
    // No temporary file left beside it (atomic write).
    let names: Vec<String> = std::fs::read_dir(&dir.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["policy.dot".to_string()], "files: {names:?}");

    // Same seed, same figures.
    let b = run(None);
    for k in ["success_rate", "mean_reward", "mean_steps", "value"] {
        assert_eq!(a[k], b[k], "{k} differs between two runs with --seed 3");
    }
}

/// A tiny domain and problem in one file: one action reaching the goal with probability 0.8.
const TINY: &str = "(define (domain tiny)
  (:requirements :strips :probabilistic-effects)
  (:predicates (a) (b))
  (:action go
    :parameters ()
    :precondition (a)
    :effect (probabilistic 0.8 (b) 0.2 (and))))
(define (problem tinyp)
  (:domain tiny)
  (:init (a))
  (:goal (b)))
";

#[test]
fn plan_single_file_geometric_retries() {
    let dir = TempDir::new("plan_tiny");
    let f = dir.write("tiny.ppddl", TINY);
    let out = tandem(&dir.0, &[&"plan", &f, &"--json"]);
    out.success("plan tiny.ppddl");
    let v = json(&out.stdout, "plan tiny");
    // Retrying an action that succeeds with p = 0.8 takes 1/p = 1.25 actions on average.
    assert!((num(&v, "expected_steps") - 1.25).abs() < 1e-9, "{v}");
    assert!((num(&v, "goal_probability") - 1.0).abs() < 1e-9);
    assert_eq!(v["first_action"], "go");
}

/// Each `toss` pays 1 and reaches the goal (reward 10) with probability 1/4.
const TOSS: &str = "(define (domain toss) (:requirements :rewards :probabilistic-effects)
  (:predicates (done))
  (:action toss :precondition (not (done))
     :effect (and (increase (reward) 1) (probabilistic 0.25 (done)))))
(define (problem p) (:domain toss) (:goal (done)) (:goal-reward 10))
";

#[test]
fn plan_discount_reports_the_discounted_value_and_the_undiscounted_figures() {
    let dir = TempDir::new("plan_discount");
    let f = dir.write("toss.ppddl", TOSS);
    let out = tandem(&dir.0, &[&"plan", &f, &"--discount", &"0.9", &"--json"]);
    out.success("plan --discount");
    let v = json(&out.stdout, "plan --discount");
    // V = 1 + 0.9 (0.25 * 10 + 0.75 V), i.e. V = 3.25 / 0.325 = 10.
    assert!((num(&v, "discounted_value") - 10.0).abs() < 1e-6, "{v}");
    assert!((num(&v, "goal_probability") - 1.0).abs() < 1e-9, "{v}");
    // Undiscounted: 4 tosses on average, 4 + 10 reward.
    assert!((num(&v, "expected_steps") - 4.0).abs() < 1e-9, "{v}");
    assert!((num(&v, "expected_reward") - 14.0).abs() < 1e-9, "{v}");
    for (args, needle) in [
        (
            vec!["--discount", "1"],
            "discount factor must lie in (0, 1)",
        ),
        (
            vec!["--discount", "0.9", "--criterion", "cost"],
            "--criterion reward",
        ),
        (
            vec!["--discount", "0.9", "--dead-end-penalty", "5"],
            "dead-end penalty",
        ),
        (
            vec!["--discount", "0.9", "--simulate", "3"],
            "drop --simulate",
        ),
    ] {
        let mut a: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"plan", &f];
        a.extend(args.iter().map(|x| x as &dyn AsRef<std::ffi::OsStr>));
        let out = tandem(&dir.0, &a);
        out.failure("plan --discount, refused");
        assert_eq!(out.code, Some(2), "{args:?}: {}", out.stderr);
        assert!(out.stderr.contains(needle), "{args:?}: {}", out.stderr);
    }
}

/// Asserts a PPDDL diagnostic: exit 2, `name:line:col` (line and column positive), a caret line,
/// the `needle` in the message, no panic.
fn assert_diagnostic(out: &Out, name: &str, needle: &str) -> (usize, usize) {
    out.failure(name);
    assert_eq!(out.code, Some(2), "{name}: exit code\n{}", out.stderr);
    assert!(
        out.stderr.to_lowercase().contains(&needle.to_lowercase()),
        "{name}: message lacks {needle:?}:\n{}",
        out.stderr
    );
    assert!(
        out.stderr
            .lines()
            .any(|l| l.trim_start().contains('^') && l.chars().all(|c| " |^~".contains(c))),
        "{name}: no caret line:\n{}",
        out.stderr
    );
    let at = out
        .stderr
        .find(&format!("{name}:"))
        .unwrap_or_else(|| panic!("{name}: file name not in the message:\n{}", out.stderr));
    let rest = &out.stderr[at + name.len() + 1..];
    let mut parts = rest.splitn(3, ':');
    let line: usize = parts
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{name}: no line number:\n{}", out.stderr));
    let col: usize = parts
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{name}: no column:\n{}", out.stderr));
    assert!(line >= 1 && col >= 1, "{name}: {line}:{col}");
    (line, col)
}

#[test]
fn plan_bad_ppddl_gives_located_diagnostics() {
    let dir = TempDir::new("plan_bad");
    // The problem's `define` is never closed.
    let unbal = dir.write(
        "unbalanced.ppddl",
        TINY.replace("(:goal (b)))", "(:goal (b))"),
    );
    let out = tandem(&dir.0, &[&"plan", &unbal]);
    let (line, _) = assert_diagnostic(&out, "unbalanced.ppddl", "parenthes");
    assert!(
        line == 8 || line == 11,
        "points at the open `(`: line {line}"
    );

    let unknown = dir.write(
        "unknown.ppddl",
        TINY.replace(":precondition (a)", ":precondition (zork)"),
    );
    let out = tandem(&dir.0, &[&"plan", &unknown]);
    assert_eq!(
        assert_diagnostic(&out, "unknown.ppddl", "zork"),
        (6, 20),
        "{}",
        out.stderr
    );

    let prob = dir.write("prob.ppddl", TINY.replace("0.2 (and)", "0.3 (and)"));
    let out = tandem(&dir.0, &[&"plan", &prob]);
    let (line, _) = assert_diagnostic(&out, "prob.ppddl", "probabilit");
    assert_eq!(line, 7, "{}", out.stderr);
    assert!(out.stderr.contains("1.1"), "names the sum:\n{}", out.stderr);

    // A missing file: non-zero, the path in the message.
    let missing = dir.path("no-such-domain.ppddl");
    let out = tandem(&dir.0, &[&"plan", &missing]);
    out.failure("plan missing file");
    assert!(
        out.stderr.contains("no-such-domain.ppddl"),
        "{}",
        out.stderr
    );
    // A bad --dot target: an error, not a panic, and nothing on stdout claims success.
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &garment_domain(),
            &garment_problem(),
            &"--dot",
            &dir.path("no/such/dir/p.dot"),
        ],
    );
    // Like every output of the CLI (crate::files::write_output), a missing directory is made.
    out.success("plan --dot into a missing directory");
    let dot = std::fs::read_to_string(dir.path("no/such/dir/p.dot")).unwrap();
    assert!(dot.starts_with("digraph"), "{dot}");
    // Non-finite penalties are refused.
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &garment_domain(),
            &garment_problem(),
            &"--dead-end-penalty",
            &"NaN",
        ],
    );
    out.failure("plan --dead-end-penalty NaN");
    assert!(out.stderr.contains("penalty"), "{}", out.stderr);
}

/// A hostile case of `domains/hostile/` (each file says what it reproduces).
fn hostile(name: &str) -> PathBuf {
    root().join(format!("domains/hostile/{name}.ppddl"))
}

/// Issue 13, planner side: each class of hostile input ends with its documented exit code
/// (README "Limits and exit codes") and a message naming the limit or the problem.
#[test]
fn plan_limits_and_exit_codes() {
    let dir = TempDir::new("plan_limits");
    let code = |out: &Out, want: i32, needle: &str, what: &str| {
        out.no_panic(what);
        assert_eq!(out.code, Some(want), "{what}:\n{}", out.stderr);
        assert!(
            out.stderr.contains(needle),
            "{what}: no {needle:?} in\n{}",
            out.stderr
        );
        assert!(
            out.stdout.is_empty(),
            "{what}: printed a result:\n{}",
            out.stdout
        );
    };
    // Hangs (LRTDP), sweeps caps (VI), exhaustive solves (memory), input size and grounding:
    // each ends at its limit with exit 3, naming the flag (and the residual when iterative).
    let cases: [(&str, &[&str], &str, bool); 8] = [
        (
            "cycle",
            &["--criterion", "cost", "--max-seconds", "0.5"],
            "--max-seconds",
            true,
        ),
        (
            "cycle",
            &["--criterion", "cost", "--max-trials", "50"],
            "--max-trials",
            true,
        ),
        (
            "cycle",
            &[
                "--solver",
                "vi",
                "--criterion",
                "cost",
                "--max-sweeps",
                "1000",
            ],
            "--max-sweeps",
            true,
        ),
        (
            "all-on",
            &["--solver", "vi", "--max-states", "20000"],
            "--max-states",
            false,
        ),
        (
            "all-on",
            &["--solver", "vi", "--max-memory-mb", "8"],
            "--max-memory-mb",
            false,
        ),
        (
            "all-on",
            &["--max-ground-size", "10"],
            "--max-ground-size",
            false,
        ),
        ("bindings", &[], "--max-ground-size", false),
        ("/dev/zero", &["--max-file-mb", "1"], "--max-file-mb", false),
    ];
    for (file, extra, flag, residual) in cases {
        let path = if file.starts_with('/') {
            PathBuf::from(file)
        } else {
            hostile(file)
        };
        let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"plan", &path];
        args.extend(extra.iter().map(|a| a as &dyn AsRef<std::ffi::OsStr>));
        let t0 = std::time::Instant::now();
        let out = tandem(&dir.0, &args);
        let what = format!("plan {file} {}", extra.join(" "));
        code(&out, 3, flag, &what);
        assert!(
            !residual || out.stderr.contains("residual"),
            "{what}: {}",
            out.stderr
        );
        assert!(t0.elapsed().as_secs_f64() < 30.0, "{what}: too slow");
    }
    // Silent wrong answers: an absurd goal reward is refused as bad input.
    let big = hostile("goal-reward");
    let out = tandem(&dir.0, &[&"plan", &big]);
    code(&out, 2, "outside", "goal reward 1e308");
    // `(:metric minimize (reward))` is minimised, and the report says so.
    let minr = hostile("minimize");
    let out = tandem(&dir.0, &[&"plan", &minr, &"--json"]);
    out.success("plan minimize");
    let v = json(&out.stdout, "plan minimize");
    assert_eq!(v["first_action"], "cheap", "{v}");
    assert_eq!(v["metric"], "minimize", "{v}");
    assert!((num(&v, "value") - 2.0).abs() < 1e-9, "{v}");
}

/// Issue 13: `plan --dot/--policy` never replaces a file without `--force`, never an input file,
/// never renames over a device, keeps symbolic links, and a failed write is a non-zero exit.
#[test]
fn plan_output_files_are_not_clobbered() {
    let dir = TempDir::new("plan_files");
    let dom = dir.write("tiny.ppddl", TINY);
    let dot = dir.write("p.dot", "mine");
    let out = tandem(&dir.0, &[&"plan", &dom, &"--dot", &dot]);
    out.failure("plan --dot over an existing file");
    assert_eq!(out.code, Some(2));
    assert!(out.stderr.contains("--force"), "{}", out.stderr);
    assert_eq!(std::fs::read_to_string(&dot).unwrap(), "mine");
    let out = tandem(&dir.0, &[&"plan", &dom, &"--dot", &dot, &"--force"]);
    out.success("plan --dot --force");
    assert!(
        std::fs::read_to_string(&dot)
            .unwrap()
            .starts_with("digraph")
    );
    // Its own domain file: refused even with --force (one run replaced it).
    let out = tandem(&dir.0, &[&"plan", &dom, &"--policy", &dom, &"--force"]);
    out.failure("plan --policy DOMAIN");
    assert!(out.stderr.contains("input file"), "{}", out.stderr);
    assert_eq!(std::fs::read_to_string(&dom).unwrap(), TINY);
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &dom,
            &"--dot",
            &"same.json",
            &"--policy",
            &"same.json",
        ],
    );
    out.failure("plan --dot X --policy X");
    // The same file spelled twice.
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &dom,
            &"--dot",
            &"twice.json",
            &"--policy",
            &"./twice.json",
        ],
    );
    out.failure("plan --dot X --policy ./X");
    assert!(out.stderr.contains("same file"), "{}", out.stderr);
    // A device is written only with --force, like any existing output.
    let out = tandem(&dir.0, &[&"plan", &dom, &"--dot", &"/dev/null"]);
    out.failure("plan --dot /dev/null without --force");
    assert_eq!(out.code, Some(2));
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        // A device is written in place, never replaced by a regular file.
        let out = tandem(&dir.0, &[&"plan", &dom, &"--dot", &"/dev/null", &"--force"]);
        out.success("plan --dot /dev/null --force");
        let ft = std::fs::metadata("/dev/null").unwrap().file_type();
        assert!(ft.is_char_device(), "/dev/null is no longer a device");
        // A failed write is a non-zero exit.
        if std::path::Path::new("/dev/full").exists() {
            let out = tandem(
                &dir.0,
                &[&"plan", &dom, &"--policy", &"/dev/full", &"--force"],
            );
            out.failure("plan --policy /dev/full");
            assert_eq!(out.code, Some(2), "{}", out.stderr);
            assert!(out.stderr.contains("/dev/full"), "{}", out.stderr);
        }
        // A symbolic link keeps pointing at its target, which gets the new content.
        let target = dir.write("target.json", "old");
        let link = dir.path("link.json");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let out = tandem(&dir.0, &[&"plan", &dom, &"--policy", &link]);
        out.failure("plan --policy LINK without --force");
        let out = tandem(&dir.0, &[&"plan", &dom, &"--policy", &link, &"--force"]);
        out.success("plan --policy LINK --force");
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert!(
            std::fs::read_to_string(&target)
                .unwrap()
                .contains("\"action\"")
        );
    }
}

// ------------------------------------------------------------------------------------------------
// tandem learn / reproduce
// ------------------------------------------------------------------------------------------------

/// A smooth 2-D reaching demo as CSV (header + 50 rows): x goes 0 -> 1, y = sin(3x).
fn demo_csv(n: usize, nan_at: Option<usize>) -> String {
    let mut s = String::from("x,y\n");
    for t in 0..50 {
        let u = t as f64 / 49.0;
        let y = if nan_at == Some(t) {
            "NaN".to_string()
        } else {
            format!("{}", (3.0 * u).sin() + 0.02 * n as f64)
        };
        s += &format!("{},{y}\n", u + 0.01 * n as f64);
    }
    s
}

/// The CSV rows of a reproduction, checked: header, finite numbers, `2 + d + d*d` fields.
fn csv_rows(text: &str, d: usize) -> Vec<Vec<f64>> {
    let mut lines = text.lines();
    let header = lines.next().expect("CSV header");
    assert!(
        header.starts_with("t,state,mu_0,mu_1,sigma_0_0"),
        "{header}"
    );
    assert_eq!(header.split(',').count(), 2 + d + d * d, "{header}");
    lines
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|f| {
                    f.parse::<f64>()
                        .unwrap_or_else(|_| panic!("bad field {f:?}"))
                })
                .collect();
            assert_eq!(v.len(), 2 + d + d * d, "{l}");
            assert!(v.iter().all(|x| x.is_finite()), "{l}");
            v
        })
        .collect()
}

#[test]
fn learn_then_reproduce_csv_demos() {
    let dir = TempDir::new("learn");
    let demos: Vec<PathBuf> = (0..3)
        .map(|n| dir.write(&format!("demo{n}.csv"), demo_csv(n, None)))
        .collect();
    let model = dir.path("model.json");
    let out = tandem(
        &dir.0,
        &[
            &"learn",
            &demos[0],
            &demos[1],
            &demos[2],
            &"--states",
            &"3",
            &"-o",
            &model,
        ],
    );
    out.success("learn");
    let ll_line = out
        .stdout
        .lines()
        .find(|l| l.starts_with("mean log-likelihood per demo:"))
        .unwrap_or_else(|| panic!("no final log-likelihood:\n{}", out.stdout));
    let ll: f64 = ll_line
        .rsplit(':')
        .next()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("unparsable: {ll_line}"));
    // 50 samples of a 2-D curve fitted by 3 Gaussians with variances ~1e-2: a positive density.
    assert!(ll.is_finite() && ll > 0.0, "log-likelihood {ll}");
    assert_eq!(
        out.stdout
            .lines()
            .filter(|l| l.starts_with("demo "))
            .count(),
        3,
        "one log-likelihood per demo:\n{}",
        out.stdout
    );
    let m = json(
        &std::fs::read_to_string(&model).expect("model written"),
        "model file",
    );
    assert_eq!(m["format"], "tandem-hsmm");
    assert!(m["version"].as_u64().is_some(), "model version");

    // JSON reproduction at medium speed: horizon = length of the state sequence.
    let out = tandem(&dir.0, &[&"reproduce", &model, &"--format", &"json"]);
    out.success("reproduce --format json");
    let r = json(&out.stdout, "reproduce json");
    let horizon = r["horizon"].as_u64().expect("horizon") as usize;
    let seq: Vec<usize> = r["state_seq"]
        .as_array()
        .expect("state_seq")
        .iter()
        .map(|k| k.as_u64().expect("state index") as usize)
        .collect();
    assert_eq!(seq.len(), horizon);
    // The demos last 50 steps; the default horizon is the sum of the mean durations.
    assert!((35..=65).contains(&horizon), "horizon {horizon}");
    assert_eq!(r["gaussians"].as_array().map(Vec::len), Some(3));
    assert_eq!(r["speed"], "medium");
    // Monotone demos give a left-right model: start in state 0, visit every state in order.
    assert_eq!(seq[0], 0, "{seq:?}");
    assert_eq!(*seq.last().unwrap(), 2, "{seq:?}");
    assert!(seq.windows(2).all(|w| w[0] <= w[1]), "{seq:?}");

    // CSV reproduction: one row per step, the same state sequence.
    let out = tandem(&dir.0, &[&"reproduce", &model, &"--format", &"csv"]);
    out.success("reproduce --format csv");
    let rows = csv_rows(&out.stdout, 2);
    assert_eq!(rows.len(), horizon);
    for (t, row) in rows.iter().enumerate() {
        assert_eq!(row[0] as usize, t);
        assert_eq!(row[1] as usize, seq[t]);
        // Means inside the demonstrated box, variances positive.
        assert!((-0.1..=1.1).contains(&row[2]), "mu_0 {}", row[2]);
        assert!((-0.1..=1.1).contains(&row[3]), "mu_1 {}", row[3]);
        assert!(row[4] > 0.0 && row[7] > 0.0, "variances {row:?}");
    }
    // The reach goes forward: the last state's x mean is beyond the first one's.
    assert!(rows[horizon - 1][2] > rows[0][2] + 0.3, "{rows:?}");

    // --horizon and --speed: an explicit horizon is honoured; slow > medium > quick.
    let out = tandem(
        &dir.0,
        &[
            &"reproduce",
            &model,
            &"--format",
            &"csv",
            &"--horizon",
            &"40",
        ],
    );
    out.success("reproduce --horizon 40");
    assert_eq!(csv_rows(&out.stdout, 2).len(), 40);
    let h = |speed: &str| {
        let out = tandem(&dir.0, &[&"reproduce", &model, &"--speed", &speed]);
        out.success("reproduce --speed");
        json(&out.stdout, "reproduce --speed")["horizon"]
            .as_u64()
            .unwrap()
    };
    let (slow, quick) = (h("slow"), h("quick"));
    assert!(
        slow > horizon as u64 && (horizon as u64) > quick,
        "{slow} {horizon} {quick}"
    );

    // -o writes the file (and says so on stderr, keeping stdout empty).
    let rep = dir.path("rep.csv");
    let out = tandem(
        &dir.0,
        &[&"reproduce", &model, &"--format", &"csv", &"-o", &rep],
    );
    out.success("reproduce -o");
    assert!(out.stdout.is_empty(), "{}", out.stdout);
    assert_eq!(
        csv_rows(&std::fs::read_to_string(&rep).unwrap(), 2).len(),
        horizon
    );
}

#[test]
fn learn_rejects_bad_data_with_located_messages() {
    let dir = TempDir::new("learn_bad");
    let good = dir.write("good.csv", demo_csv(0, None));
    let nan = dir.write("nan.csv", demo_csv(1, Some(17)));
    let model = dir.path("m.json");
    let out = tandem(
        &dir.0,
        &[&"learn", &good, &nan, &"--states", &"3", &"-o", &model],
    );
    out.failure("learn with a NaN");
    assert!(
        out.stderr.contains("sample 17")
            && out.stderr.contains("demo 1")
            && out.stderr.contains("nan.csv"),
        "names the file, the demo and the sample:\n{}",
        out.stderr
    );
    assert!(!model.exists(), "no model written from bad data");

    let rag = dir.write("ragged.csv", "x,y\n1,2\n3\n");
    let out = tandem(&dir.0, &[&"learn", &rag, &"--states", &"1", &"-o", &model]);
    out.failure("learn ragged CSV");
    assert!(out.stderr.contains("ragged.csv:3"), "{}", out.stderr);

    let word = dir.write("word.csv", "x,y\n1,2\n3,abc\n");
    let out = tandem(&dir.0, &[&"learn", &word, &"--states", &"1", &"-o", &model]);
    out.failure("learn non-numeric CSV");
    assert!(
        out.stderr.contains("word.csv:3") && out.stderr.contains("abc"),
        "{}",
        out.stderr
    );

    let out = tandem(
        &dir.0,
        &[&"learn", &good, &"--states", &"80", &"-o", &model],
    );
    out.failure("learn more states than samples");
    assert!(out.stderr.contains("80"), "{}", out.stderr);

    let out = tandem(&dir.0, &[&"learn", &good, &"--states", &"0", &"-o", &model]);
    out.failure("learn --states 0");
    assert!(out.stderr.contains("--states"), "{}", out.stderr);

    let out = tandem(
        &dir.0,
        &[
            &"learn",
            &good,
            &"--states",
            &"2",
            &"--reg",
            &"NaN",
            &"-o",
            &model,
        ],
    );
    out.failure("learn --reg NaN");

    let out = tandem(
        &dir.0,
        &[
            &"learn",
            &dir.path("absent.csv"),
            &"--states",
            &"2",
            &"-o",
            &model,
        ],
    );
    out.failure("learn missing file");
    assert!(out.stderr.contains("absent.csv"), "{}", out.stderr);
    assert!(!model.exists(), "no model written from bad data");

    // reproduce: a JSON file that is not a model, and a missing model.
    let not_model = dir.write("other.json", "{\"a\": 1}");
    let out = tandem(&dir.0, &[&"reproduce", &not_model]);
    out.failure("reproduce a non-model JSON");
    assert!(out.stderr.contains("other.json"), "{}", out.stderr);
    let out = tandem(&dir.0, &[&"reproduce", &dir.path("absent.json")]);
    out.failure("reproduce a missing model");
    assert!(out.stderr.contains("absent.json"), "{}", out.stderr);
}

/// `tandem learn -o EXISTING` must not clobber a user's file silently: either it refuses (non-zero,
/// file intact) or it says on stderr that it overwrote the file.
#[test]
fn learn_does_not_clobber_an_existing_output_silently() {
    let dir = TempDir::new("learn_clobber");
    let good = dir.write("good.csv", demo_csv(0, None));
    let mine = dir.write("notes.json", "my precious notes\n");
    let out = tandem(&dir.0, &[&"learn", &good, &"--states", &"2", &"-o", &mine]);
    out.no_panic("learn onto an existing file");
    let now = std::fs::read_to_string(&mine).unwrap();
    if out.code == Some(0) {
        assert!(
            out.stderr.to_lowercase().contains("overwr"),
            "notes.json was replaced without a word (stderr: {:?}); it now starts {:?}",
            out.stderr,
            &now[..now.len().min(40)]
        );
    } else {
        assert_eq!(now, "my precious notes\n", "refused, but the file changed");
    }
}

// ------------------------------------------------------------------------------------------------
// tandem run / experiment
// ------------------------------------------------------------------------------------------------

#[test]
fn run_and_experiment_reject_bad_flags() {
    let dir = TempDir::new("run_flags");
    let out = tandem(&dir.0, &[&"run", &"--user", &"bogus"]);
    out.failure("run --user bogus");
    assert!(
        out.stderr.contains("--user") && out.stderr.contains("bogus"),
        "{}",
        out.stderr
    );
    assert!(
        out.stderr.contains("slow") && out.stderr.contains("informative"),
        "says what is accepted:\n{}",
        out.stderr
    );

    let out = tandem(&dir.0, &[&"run", &"--true-user", &"quick,chatty"]);
    out.failure("run --true-user quick,chatty");
    assert!(out.stderr.contains("--true-user"), "{}", out.stderr);

    let out = tandem(&dir.0, &[&"run", &"--episodes", &"0"]);
    out.failure("run --episodes 0");
    assert!(out.stderr.contains("--episodes"), "{}", out.stderr);

    let out = tandem(
        &dir.0,
        &[
            &"run",
            &"--episodes",
            &"2",
            &"--log",
            &dir.path("one.jsonl"),
        ],
    );
    out.failure("run --episodes 2 --log FILE");
    assert!(out.stderr.contains("--log"), "{}", out.stderr);

    let out = tandem(&dir.0, &[&"experiment", &"nonsense"]);
    out.failure("experiment nonsense");
    assert!(
        out.stderr.contains("nonsense") && out.stderr.contains("recovery"),
        "names the bad value and the accepted ones:\n{}",
        out.stderr
    );

    let out = tandem(&dir.0, &[&"experiment", &"recovery", &"--episodes", &"0"]);
    out.failure("experiment recovery --episodes 0");
    assert!(out.stderr.contains("--episodes"), "{}", out.stderr);

    let out = tandem(&dir.0, &[&"experiment", &"ask", &"--threads", &"0"]);
    out.failure("experiment ask --threads 0");
    assert!(out.stderr.contains("--threads"), "{}", out.stderr);

    // None of these learned primitives or wrote logs in the working directory.
    let left: Vec<_> = std::fs::read_dir(&dir.0).unwrap().collect();
    assert!(left.is_empty(), "files left behind: {left:?}");
}

/// Parses an episode log: every line a JSON object with `kind` and `t_sim`.
fn read_log(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path).expect("episode log written");
    let lines: Vec<Value> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let v = json(l, &format!("log line {}", i + 1));
            assert!(v["kind"].is_string(), "line {}: no kind: {l}", i + 1);
            assert!(v["t_sim"].is_number(), "line {}: no t_sim: {l}", i + 1);
            v
        })
        .collect();
    assert!(lines.len() >= 3, "log too short: {text}");
    lines
}

/// The episode's records without the host clock (`t_wall`), for reproducibility checks.
fn without_wall(lines: &[Value]) -> Vec<Value> {
    lines
        .iter()
        .map(|v| {
            let mut v = v.clone();
            if let Some(o) = v.as_object_mut() {
                o.remove("t_wall");
            }
            v
        })
        .collect()
}

#[test]
fn run_episode_writes_a_complete_log_and_refuses_to_clobber_it() {
    let dir = TempDir::new("run_episode");
    let log = dir.path("ep.jsonl");
    let models = dir.path("prim.json");
    let args: [&dyn AsRef<std::ffi::OsStr>; 8] = [
        &"run",
        &"--quiet",
        &"--seed",
        &"1",
        &"--log",
        &log,
        &"--models",
        &models,
    ];
    let out = tandem(&dir.0, &args);
    out.no_panic("run");
    assert!(
        matches!(out.code, Some(0) | Some(1)),
        "run: exit {:?}\n{}",
        out.code,
        out.stderr
    );
    assert!(models.exists(), "--models file written after learning");
    assert!(
        out.stdout.contains("summary: seed 1"),
        "--quiet prints the summary:\n{}",
        out.stdout
    );
    let first = read_log(&log);
    assert_eq!(first[0]["kind"], "episode_start", "{}", first[0]);
    assert_eq!(first[0]["seed"], 1);
    let end = first.last().unwrap();
    assert_eq!(end["kind"], "episode_end", "{end}");
    let fitted = end["fitted"].as_bool().expect("fitted flag");
    assert_eq!(
        out.code,
        Some(if fitted { 0 } else { 1 }),
        "exit code 0 iff the shoe was fitted"
    );
    assert_eq!(
        first.iter().filter(|v| v["kind"] == "episode_end").count(),
        1
    );
    let t: Vec<f64> = first.iter().map(|v| v["t_sim"].as_f64().unwrap()).collect();
    assert!(t.windows(2).all(|w| w[0] <= w[1]), "t_sim not monotone");

    // Again without --force: refused, the log untouched, and the cached primitives reused.
    let before = std::fs::read(&log).unwrap();
    let out = tandem(&dir.0, &args);
    out.failure("run onto an existing --log");
    assert!(
        out.stderr.contains("ep.jsonl") && out.stderr.contains("--force"),
        "{}",
        out.stderr
    );
    assert_eq!(std::fs::read(&log).unwrap(), before, "log was modified");

    // With --force: rewritten, from the cached primitives, and the same seed replays the same
    // episode (every record equal up to the host clock).
    let mut forced: Vec<&dyn AsRef<std::ffi::OsStr>> = args.to_vec();
    forced.push(&"--force");
    let out = tandem(&dir.0, &forced);
    out.no_panic("run --force");
    assert!(
        !out.stderr.contains("learned the motion primitives"),
        "primitives re-learned despite --models cache:\n{}",
        out.stderr
    );
    let second = read_log(&log);
    assert_eq!(
        without_wall(&first),
        without_wall(&second),
        "same seed, different episode"
    );

    // --report DIR: SVG plots and the DOT graph of the actions; recording them does not change
    // the episode.
    let rep = dir.path("report");
    let log2 = dir.path("ep-report.jsonl");
    let out = tandem(
        &dir.0,
        &[
            &"run",
            &"--quiet",
            &"--seed",
            &"1",
            &"--log",
            &log2,
            &"--models",
            &models,
            &"--report",
            &rep,
        ],
    );
    out.no_panic("run --report");
    assert!(out.stdout.contains("report:"), "{}", out.stdout);
    let files: Vec<PathBuf> = std::fs::read_dir(&rep)
        .expect("report directory created")
        .map(|e| e.unwrap().path())
        .collect();
    let svgs: Vec<&PathBuf> = files
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "svg"))
        .collect();
    assert!(!svgs.is_empty(), "no SVG in {files:?}");
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        if f.extension().is_some_and(|e| e == "svg") {
            assert!(
                text.contains("<svg") && text.trim_end().ends_with("</svg>"),
                "{f:?}"
            );
        } else if f.extension().is_some_and(|e| e == "dot") {
            assert!(text.trim_start().starts_with("digraph"), "{f:?}");
        }
    }
    assert_eq!(
        without_wall(&first),
        without_wall(&read_log(&log2)),
        "--report changed the episode"
    );

    // The same report directory again: refused before the episode runs (no log is started), the
    // earlier report is kept byte for byte.
    let before: Vec<String> = files
        .iter()
        .map(|f| std::fs::read_to_string(f).unwrap())
        .collect();
    let log3 = dir.path("ep-report-again.jsonl");
    let out = tandem(
        &dir.0,
        &[
            &"run",
            &"--quiet",
            &"--log",
            &log3,
            &"--models",
            &models,
            &"--report",
            &rep,
        ],
    );
    out.failure("run --report into an existing report");
    assert!(
        out.stderr.contains("exists") && out.stderr.contains("--force"),
        "{}",
        out.stderr
    );
    assert!(
        !log3.exists(),
        "the episode ran although its report could not be written"
    );
    for (f, text) in files.iter().zip(&before) {
        assert_eq!(
            &std::fs::read_to_string(f).unwrap(),
            text,
            "{f:?} was changed"
        );
    }
    // A --report path that is a file is refused up front too.
    let out = tandem(
        &dir.0,
        &[
            &"run",
            &"--quiet",
            &"--log",
            &log3,
            &"--models",
            &models,
            &"--report",
            &log2,
        ],
    );
    out.failure("run --report FILE");
    assert!(out.stderr.contains("not a directory"), "{}", out.stderr);
    assert!(!log3.exists());
}

#[test]
fn experiment_json_matches_its_exit_code() {
    let dir = TempDir::new("experiment");
    let models = dir.path("prim.json");
    let out = tandem(
        &dir.0,
        &[
            &"experiment",
            &"ask",
            &"--episodes",
            &"2",
            &"--seed",
            &"5",
            &"--json",
            &"--models",
            &models,
        ],
    );
    out.no_panic("experiment ask");
    assert!(
        matches!(out.code, Some(0) | Some(1)),
        "exit {:?}\n{}",
        out.code,
        out.stderr
    );
    // --json: the figures on stdout, the tables on stderr.
    let v = json(&out.stdout, "experiment --json stdout");
    assert!(out.stderr.contains("== Experiment"), "{}", out.stderr);
    let exps = v["experiments"].as_array().expect("experiments");
    assert_eq!(exps.len(), 1);
    assert_eq!(exps[0]["name"], "ask");
    let rows = exps[0]["rows"].as_array().expect("rows");
    assert!(!rows.is_empty());
    for r in rows {
        assert_eq!(r["episodes"], 2, "{r}");
        let sr = num(r, "success_rate");
        assert!((0.0..=1.0).contains(&sr), "{r}");
        for k in ["actions", "asks", "informs", "mean_duration", "max_force"] {
            assert!(num(r, k) >= 0.0, "{k} in {r}");
        }
    }
    let checks = exps[0]["checks"].as_array().expect("checks");
    assert!(!checks.is_empty());
    let failed = v["failed_checks"].as_array().expect("failed_checks");
    assert_eq!(
        failed.len(),
        checks.iter().filter(|c| c["passed"] == false).count()
    );
    let violations = v["safety_violations"].as_u64().expect("safety_violations");
    assert_eq!(
        out.code == Some(0),
        failed.is_empty() && violations == 0,
        "exit code 0 iff every check holds and no safety bound was crossed: {v}"
    );
}

/// A closed stdout (`tandem plan ... | head -0`) must end the program quietly, not with a panic.
#[test]
fn closed_stdout_does_not_panic() {
    let dir = TempDir::new("broken_pipe");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("plan")
        .arg(garment_domain())
        .arg(garment_problem())
        .arg("--json")
        .current_dir(&dir.0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .stdin(Stdio::null())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// `--models FILE` that is not a primitives cache at all (a user's text file) must not be replaced
/// by freshly learned primitives: "learned and written there when missing or stale" does not cover
/// a file of another kind.
#[test]
fn run_models_does_not_replace_a_foreign_file() {
    let dir = TempDir::new("run_models_foreign");
    let notes = dir.write("notes.txt", "my notes, not primitives\n");
    let log = dir.path("ep.jsonl");
    let out = tandem(
        &dir.0,
        &[&"run", &"--quiet", &"--models", &notes, &"--log", &log],
    );
    out.no_panic("run --models notes.txt");
    assert_eq!(
        std::fs::read_to_string(&notes).unwrap(),
        "my notes, not primitives\n",
        "notes.txt was replaced (stderr: {})",
        out.stderr
    );
}

/// `plan --simulate 0` has no runs to average: a success rate of 0.0 is a made-up figure. Either
/// refuse the flag or leave the figures out.
#[test]
fn plan_simulate_zero_does_not_invent_figures() {
    let dir = TempDir::new("plan_sim0");
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &garment_domain(),
            &garment_problem(),
            &"--json",
            &"--simulate",
            &"0",
        ],
    );
    out.no_panic("plan --simulate 0");
    if out.code == Some(0) {
        let v = json(&out.stdout, "plan --simulate 0");
        assert!(
            v["success_rate"].is_null(),
            "success rate over 0 runs: {}",
            v["success_rate"]
        );
    }
}

// ------------------------------------------------------------------------------------------------
// --robot
// ------------------------------------------------------------------------------------------------

#[test]
fn a_bad_robot_is_a_clear_error() {
    let dir = TempDir::new("bad_robot");
    let out = tandem(&dir.0, &[&"run", &"--robot", &"pand", &"--quiet"]);
    out.failure("run --robot pand");
    assert!(
        out.stderr.contains("robot specification \"pand\""),
        "{}",
        out.stderr
    );
    let bad = dir.write(
        "arm.urdf",
        "<robot name=\"a\"><link name=\"base\"/></robot>",
    );
    let spec = format!("{}:base:tool", bad.display());
    for cmd in ["run", "experiment"] {
        let args: Vec<&dyn AsRef<std::ffi::OsStr>> = if cmd == "run" {
            vec![&"run", &"--robot", &spec, &"--quiet"]
        } else {
            vec![
                &"experiment",
                &"ask",
                &"--robot",
                &spec,
                &"--episodes",
                &"1",
            ]
        };
        let out = tandem(&dir.0, &args);
        out.failure(cmd);
        assert!(
            out.stderr.contains("arm.urdf") && out.stderr.contains("link \"tool\""),
            "{cmd}: {}",
            out.stderr
        );
    }
    let missing = format!("{}:base:tool", dir.path("missing.urdf").display());
    let out = tandem(&dir.0, &[&"run", &"--robot", &missing, &"--quiet"]);
    out.failure("run --robot missing.urdf");
    assert!(out.stderr.contains("missing.urdf"), "{}", out.stderr);
}

/// Issue 14, part 5: `--solver brtdp` (Bounded RTDP) reports bounds on the optimal value. Unstopped
/// on the garment domain they meet at value iteration's value; stopped by a limit, the run still
/// prints its report (labelled not solved, bounds bracketing the value) and exits 3; bad limits
/// and flags it cannot honour are clear errors.
#[test]
fn plan_brtdp_reports_bounds_and_stops_at_limits_with_them() {
    let dir = TempDir::new("plan_brtdp");
    let vi = tandem(
        &dir.0,
        &[
            &"plan",
            &garment_domain(),
            &garment_problem(),
            &"--solver",
            &"vi",
            &"--json",
        ],
    );
    vi.success("plan --solver vi");
    let v_star = num(&json(&vi.stdout, "vi"), "value");
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &garment_domain(),
            &garment_problem(),
            &"--solver",
            &"brtdp",
            &"--json",
        ],
    );
    out.success("plan --solver brtdp");
    let v = json(&out.stdout, "brtdp");
    assert_eq!(v["solver"], "brtdp");
    assert_eq!(v["solved"], true);
    assert!(v["stopped_by"].is_null());
    let (lo, hi) = (num(&v, "value_lower"), num(&v, "value_upper"));
    assert!(
        (lo - v_star).abs() < 1e-6 && (hi - v_star).abs() < 1e-6,
        "{lo} {hi} vs {v_star}"
    );
    assert!(num(&v, "gap") < 1e-6);
    assert_eq!(v["policy_certified"], true);
    assert!((num(&v, "policy_value") - v_star).abs() < 1e-6);
    assert!((num(&v, "policy_goal_probability") - 1.0).abs() < 1e-9);
    assert!((num(&v, "goal_probability_lower") - 1.0).abs() < 1e-12);

    // One trial: stopped by the trial limit, with its bounds (exit 3, report on stdout).
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &garment_domain(),
            &garment_problem(),
            &"--solver",
            &"brtdp",
            &"--max-trials",
            &"1",
            &"--json",
        ],
    );
    out.no_panic("brtdp --max-trials 1");
    assert_eq!(out.code, Some(3), "{}", out.stderr);
    assert!(
        out.stderr.contains("not solved to optimality"),
        "{}",
        out.stderr
    );
    let v = json(&out.stdout, "brtdp --max-trials 1");
    assert_eq!(v["solved"], false);
    assert_eq!(v["stopped_by"], "trials");
    // Maximised reward: the lower bound on reward may be unbounded, the upper one is not.
    let hi = num(&v, "value_upper");
    assert!(hi >= v_star - 1e-9, "{hi} < {v_star}");
    if let Some(lo) = v["value_lower"].as_f64() {
        assert!(lo <= v_star + 1e-9, "{lo} > {v_star}");
    }

    // A trap that never converges: the time limit ends it with a lower bound, in the text form.
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &hostile("cycle"),
            &"--solver",
            &"brtdp",
            &"--criterion",
            &"cost",
            &"--max-seconds",
            &"0.5",
        ],
    );
    out.no_panic("brtdp on the cycle");
    assert!(matches!(out.code, Some(2) | Some(3)), "{}", out.stderr);
    if out.code == Some(3) {
        assert!(
            out.stdout.contains("not solved to optimality"),
            "{}",
            out.stdout
        );
        assert!(out.stderr.contains("--max-seconds"), "{}", out.stderr);
    } else {
        assert!(out.stderr.contains("P* < 1"), "{}", out.stderr);
    }

    // Bad input: no time, negative time, an output the bounded solver does not write.
    for bad in ["0", "-1", "nan"] {
        let out = tandem(
            &dir.0,
            &[
                &"plan",
                &garment_domain(),
                &garment_problem(),
                &"--solver",
                &"brtdp",
                &"--max-seconds",
                &bad,
            ],
        );
        out.failure("brtdp --max-seconds bad");
        assert_eq!(out.code, Some(2), "{}", out.stderr);
        assert!(
            out.stderr.contains("positive number of seconds"),
            "{}",
            out.stderr
        );
        assert!(out.stdout.is_empty());
    }
    let out = tandem(
        &dir.0,
        &[
            &"plan",
            &garment_domain(),
            &garment_problem(),
            &"--solver",
            &"brtdp",
            &"--dot",
            &"x.dot",
        ],
    );
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(out.stderr.contains("--solver brtdp"), "{}", out.stderr);
}
