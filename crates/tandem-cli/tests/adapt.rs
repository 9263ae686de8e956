//! `tandem run --adapt --user-file`: the robot's memory of a person is created, read back and
//! updated atomically; a corrupt, foreign or truncated user file is refused with the file named,
//! exit code 2, the file untouched, never a panic.

use std::path::Path;

mod common;
use common::TempDir;

fn tandem(cwd: &Path, args: &[&dyn AsRef<std::ffi::OsStr>]) -> (i32, String, String) {
    let (code, so, se) = common::run_tandem(cwd, args.iter().map(|a| a.as_ref()));
    (code.expect("not killed by a signal"), so, se)
}

#[test]
fn bad_user_files_are_refused_and_left_alone() {
    let dir = TempDir::new("adapt_bad_user_files");
    let cases: [(&str, &str, &str); 5] = [
        ("garbage.json", "not json at all", "line 1"),
        (
            "foreign.json",
            "{\"format\": \"tandem-primitives\", \"version\": 1, \"episodes\": 0, \"posterior\": {}}",
            "not a tandem user file",
        ),
        (
            "truncated.json",
            "{\"format\": \"tandem-user\", \"version\": 1, \"episodes\": 2, \"posterior\": {\"slow,informative\": 0.5",
            "line 1",
        ),
        (
            "newer.json",
            "{\"format\": \"tandem-user\", \"version\": 7, \"episodes\": 0, \"posterior\": {}}",
            "version 7",
        ),
        (
            "bad-sum.json",
            "{\"format\": \"tandem-user\", \"version\": 1, \"episodes\": 0, \"posterior\": {\"slow,informative\": 0.9, \"slow,non-informative\": 0.9, \"medium,informative\": 0.0, \"medium,non-informative\": 0.0, \"quick,informative\": 0.0, \"quick,non-informative\": 0.0}}",
            "sum to",
        ),
    ];
    for (name, text, needle) in cases {
        let p = dir.write(name, text);
        let (code, _, err) = tandem(&dir.0, &[&"run", &"--quiet", &"--user-file", &p]);
        assert_eq!(code, 2, "{name}: exit {code}\n{err}");
        assert!(err.contains(name) && err.contains(needle), "{name}: {err}");
        // The ROS executive reads the same memory, before it opens a node.
        let (code, _, err) = tandem(&dir.0, &[&"ros", &"exec", &"--quiet", &"--user-file", &p]);
        assert_eq!(code, 2, "ros exec, {name}: exit {code}\n{err}");
        assert!(
            err.contains(name) && err.contains(needle),
            "ros exec, {name}: {err}"
        );
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            text,
            "{name} was modified"
        );
    }
    let (code, _, err) = tandem(&dir.0, &[&"ros", &"exec", &"--no-ask"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--no-ask") && err.contains("--adapt"), "{err}");
    let (code, _, err) = tandem(&dir.0, &[&"run", &"--adapt", &"--choice", &"greedy"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("greedy") && err.contains("qmdp"), "{err}");
}

#[test]
fn a_person_is_remembered_between_runs() {
    let dir = TempDir::new("adapt_memory");
    let user = dir.path("ann.json");
    let models = dir.path("prim.json");
    let run = |seed: &str| {
        let log = dir.path(&format!("ep-{seed}.jsonl"));
        tandem(
            &dir.0,
            &[
                &"run",
                &"--user",
                &"slow,non-informative",
                &"--user-file",
                &user,
                &"--seed",
                &seed,
                &"--models",
                &models,
                &"--log",
                &log,
            ],
        )
    };
    let (code, out, err) = run("3");
    assert!(matches!(code, 0 | 1), "exit {code}\n{err}");
    assert!(out.contains("a new person, uniform prior"), "{out}");
    assert!(out.contains("robot: now believes the user is"), "{out}");
    let text = std::fs::read_to_string(&user).expect("the user file is written");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["format"], "tandem-user");
    assert_eq!(v["episodes"], 1);
    // The person's observed transitions are kept too (format version 2).
    assert_eq!(v["version"], 2);
    let cells = v["outcomes"]["cells"].as_array().expect("outcomes");
    assert!(!cells.is_empty(), "{text}");
    let total: u64 = cells.iter().map(|c| c["count"].as_u64().unwrap()).sum();
    let p: f64 = v["posterior"]
        .as_object()
        .unwrap()
        .values()
        .map(|x| x.as_f64().unwrap())
        .sum();
    assert!((p - 1.0).abs() < 1e-9, "{text}");
    // The episode log says what the robot believed and why.
    let log = std::fs::read_to_string(dir.path("ep-3.jsonl")).unwrap();
    assert!(log.contains("\"kind\":\"belief\""), "no belief record");
    // The second visit starts from the file's posterior, pulled 5 % back toward the uniform
    // prior (the printed start belief: the three most probable profiles, two decimals).
    let first: std::collections::BTreeMap<String, f64> =
        serde_json::from_value(v["posterior"].clone()).unwrap();
    let (code, out, err) = run("4");
    let v2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&user).unwrap()).unwrap();
    let total2: u64 = v2["outcomes"]["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["count"].as_u64().unwrap())
        .sum();
    assert!(
        total2 > total,
        "the second visit's transitions are added: {total2} vs {total}"
    );
    assert!(matches!(code, 0 | 1), "exit {code}\n{err}");
    let start = out
        .lines()
        .find_map(|l| l.strip_prefix("belief at the start (from 1 visits): "))
        .unwrap_or_else(|| panic!("no start belief from the file:\n{out}"));
    let mut seen = 0;
    for part in start.split(", ") {
        let (name, p) = part.rsplit_once(' ').unwrap();
        let p: f64 = p.parse().unwrap();
        let expect = 0.95 * first[name] + 0.05 / 6.0;
        assert!(
            (p - expect).abs() < 0.006,
            "{name}: {p} vs {expect} ({start})"
        );
        seen += 1;
    }
    assert_eq!(seen, 3, "{start}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&user).unwrap()).unwrap();
    assert_eq!(v["episodes"], 2);
    // No temporary file is left beside it (the write is atomic: a new file linked into place).
    let names: Vec<String> = std::fs::read_dir(&dir.0)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names
            .iter()
            .all(|n| !n.contains("ann.json.") && !n.ends_with(".tmp")),
        "{names:?}"
    );
}

#[test]
fn bad_reaction_tables_and_flags_are_refused_before_anything_runs() {
    // `--reactions FILE` is checked before an episode runs: the file is named, exit code 2 for a
    // bad file; a flag that would be silently ignored is an error too.
    let dir = TempDir::new("adapt_bad_reactions");
    let cases: [(&str, &str, &str); 3] = [
        ("garbage.json", "{ not json", "line 1"),
        (
            "foreign.json",
            "{\"format\": \"tandem-user\", \"version\": 1, \"domain\": \"shoe-fitting\", \"prior_strength\": 4, \"episodes\": 0, \"cells\": []}",
            "format",
        ),
        (
            "other-domain.json",
            "{\"format\": \"tandem-reactions\", \"version\": 1, \"domain\": \"blocks\", \"prior_strength\": 4, \"episodes\": 0, \"cells\": []}",
            "domain",
        ),
    ];
    for (name, text, says) in cases {
        let p = dir.0.join(name);
        std::fs::write(&p, text).unwrap();
        let (code, _, err) = tandem(&dir.0, &[&"run", &"--adapt", &"--reactions", &p]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(name) && err.contains(says), "{name}: {err}");
    }
    let (code, _, err) = tandem(&dir.0, &[&"run", &"--reactions", &"embedded"]);
    assert_ne!(code, 0);
    assert!(err.contains("--adapt"), "{err}");
    let (code, _, err) = tandem(&dir.0, &[&"run", &"--choice", &"thompson"]);
    assert_ne!(code, 0);
    assert!(err.contains("--adapt"), "{err}");
    let (code, _, err) = tandem(&dir.0, &[&"run", &"--adapt", &"--choice", &"kg"]);
    assert_ne!(code, 0);
    assert!(err.contains("--reactions"), "{err}");
    let (code, _, err) = tandem(
        &dir.0,
        &[&"experiment", &"recovery", &"--reactions", &"embedded"],
    );
    assert_ne!(code, 0);
    assert!(err.contains("experiment adapt"), "{err}");
    // The questions' flags: --no-ask is the adaptive robot's; the simulated people's answer
    // accuracy only means something when the robot asks, and must be a probability.
    let (code, _, err) = tandem(&dir.0, &[&"run", &"--learn-outcomes"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("--learn-outcomes") && err.contains("--adapt"),
        "{err}"
    );
    let (code, _, err) = tandem(&dir.0, &[&"experiment", &"ask", &"--learn-outcomes"]);
    assert_ne!(code, 0);
    assert!(err.contains("experiment adapt"), "{err}");
    let (code, _, err) = tandem(&dir.0, &[&"run", &"--no-ask"]);
    assert_ne!(code, 0);
    assert!(err.contains("--no-ask") && err.contains("--adapt"), "{err}");
    let (code, _, err) = tandem(&dir.0, &[&"experiment", &"speed", &"--no-ask"]);
    assert_ne!(code, 0);
    assert!(err.contains("experiment adapt"), "{err}");
    let (code, _, err) = tandem(
        &dir.0,
        &[
            &"experiment",
            &"adapt",
            &"--no-ask",
            &"--answer-true",
            &"0.5",
        ],
    );
    assert_ne!(code, 0);
    assert!(err.contains("--answer-true"), "{err}");
    let (code, _, err) = tandem(
        &dir.0,
        &[&"experiment", &"adapt", &"--answer-vague", &"1.5"],
    );
    assert_ne!(code, 0);
    assert!(
        err.contains("answer_vague_prob") && err.contains("1.5"),
        "{err}"
    );
    // The people per profile: `experiment adapt`'s, and a count in 1..=1000. The visits a
    // question counts for: the asking robot's, and a number of visits.
    for (args, flag) in [
        (&["experiment", "recovery", "--users", "10"][..], "--users"),
        (&["experiment", "all", "--users", "4"], "--users"),
        (&["experiment", "adapt", "--users", "0"], "--users"),
        (&["experiment", "adapt", "--users", "1001"], "--users"),
        (&["run", "--visits-to-come", "3"], "--visits-to-come"),
        (
            &["run", "--adapt", "--no-ask", "--visits-to-come", "3"],
            "--visits-to-come",
        ),
        (
            &["run", "--adapt", "--visits-to-come=-1"],
            "--visits-to-come",
        ),
        (
            &["experiment", "speed", "--visits-to-come", "3"],
            "--visits-to-come",
        ),
        (
            &["experiment", "adapt", "--visits-to-come", "NaN"],
            "--visits-to-come",
        ),
    ] {
        let a: Vec<&dyn AsRef<std::ffi::OsStr>> = args.iter().map(|x| x as _).collect();
        let (code, _, err) = tandem(&dir.0, &a);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(flag), "{args:?}: {err}");
    }
    assert!(
        !dir.0.join("out").join("episode-1.jsonl").exists(),
        "an episode ran"
    );
}
