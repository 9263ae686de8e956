//! Coverage: every problem file of the IPPC 2006 and 2008 PPDDL sets in
//! `$TANDEM_SHARED/planning/ppddl/ippc2006` and `ippc2008` (README "IPPC coverage") parses and
//! grounds, or stops at a named limit with the flag that raises it. The one malformed file,
//! IPPC 2006 elevators p07, is refused at its stray token, and loads once that token is removed.
//!
//! Each problem is loaded as `tandem plan` would be given it: alone when the file defines its
//! domain (IPPC 2006 pitchcatch, drive, random, schedule, ... hold theirs), else after the
//! folder's `domain.pddl`; a link placeholder (IPPC 2008 `2-tireworlds/*`, a symbolic link
//! checked out as a text file holding its target's path) is followed.

use std::path::{Path, PathBuf};
use tandem_ppddl::{Limits, LoadError, Task, follow_link_placeholder, load_files_with, load_str};

/// `$TANDEM_SHARED/planning/ppddl`, or `None` after a visible SKIPPED line.
fn ppddl_dir(test: &str) -> Option<PathBuf> {
    tandem_testkit::shared_subdir(test, "planning/ppddl")
}

/// Problems whose grounding exceeds a default limit of `tandem plan`, with that limit's flag (as
/// measured in release with `examples/ground_stats`; sysAdmin-SLP p14 and p15 take 64 s and 139 s
/// to get there). They are checked here with that one limit lowered ([`check_limits`]), so that
/// the test stays fast in debug: what is asserted is that grounding ends at that flag, named in
/// the message, not a panic or an unbounded allocation.
const LIMIT_BOUND: &[(&str, &str)] = &[
    (
        "ippc2008/rectangle-tireworld/p13-x30-y30-h8-v8-u100-s13.pddl",
        "--max-ground-size",
    ),
    (
        "ippc2008/rectangle-tireworld/p14-x30-y30-h25-v20-u700-s14.pddl",
        "--max-ground-size",
    ),
    (
        "ippc2008/rectangle-tireworld/p15-x60-y60-h15-v25-u1500-s15.pddl",
        "--max-bindings",
    ),
    ("ippc2008/sysAdmin-SLP/p05-n12-l6-s5.pddl", "--max-outcomes"),
    ("ippc2008/sysAdmin-SLP/p06-n16-l8-s6.pddl", "--max-outcomes"),
    (
        "ippc2008/sysAdmin-SLP/p07-n20-l10-s7.pddl",
        "--max-outcomes",
    ),
    (
        "ippc2008/sysAdmin-SLP/p08-n25-l12-s8.pddl",
        "--max-outcomes",
    ),
    (
        "ippc2008/sysAdmin-SLP/p09-n30-l15-s9.pddl",
        "--max-outcomes",
    ),
    (
        "ippc2008/sysAdmin-SLP/p10-n60-l30-s10.pddl",
        "--max-outcomes",
    ),
    (
        "ippc2008/sysAdmin-SLP/p11-n120-l60-s11.pddl",
        "--max-outcomes",
    ),
    (
        "ippc2008/sysAdmin-SLP/p12-n240-l120-s12.pddl",
        "--max-outcomes",
    ),
    (
        "ippc2008/sysAdmin-SLP/p13-n480-l240-s13.pddl",
        "--max-outcomes",
    ),
    (
        "ippc2008/sysAdmin-SLP/p14-n960-l480-s14.pddl",
        "--max-ground-size",
    ),
    (
        "ippc2008/sysAdmin-SLP/p15-n1920-l960-s15.pddl",
        "--max-ground-size",
    ),
];

/// Problems that ground within the default limits but take seconds in release (sysAdmin-SLP p04:
/// 8 actions of 32768 outcomes each, 26 s; the 20x20 rectangle-tireworlds: 163k actions,
/// 1.5 s): checked under a small limit here like [`LIMIT_BOUND`], with the flag they reach.
const SLOW: &[(&str, &str)] = &[
    ("ippc2008/sysAdmin-SLP/p04-n8-l4-s4.pddl", "--max-outcomes"),
    (
        "ippc2008/rectangle-tireworld/p11-x20-y20-h5-v5-u80-s11.pddl",
        "--max-ground-size",
    ),
    (
        "ippc2008/rectangle-tireworld/p12-x20-y20-h15-v15-u300-s12.pddl",
        "--max-ground-size",
    ),
];

/// The default limits with the one behind `flag` lowered, so that a [`LIMIT_BOUND`] or [`SLOW`]
/// problem reaches it within a fraction of a second (the others stay at their defaults: the flag
/// reached is the one reached with the defaults).
fn check_limits(flag: &str) -> Limits {
    let mut l = Limits::default();
    match flag {
        "--max-outcomes" => l.max_outcomes = 1 << 10,
        "--max-ground-size" => l.max_ground_size = 200_000,
        "--max-bindings" => l.max_bindings = 100_000,
        _ => panic!("no such limit {flag}"),
    }
    l
}

/// IPPC 2006 elevators p07: `)07` at line 33, a stray number `07` between two actions of its
/// domain. mdpsim's grammar (the competition server's parser) has no rule for a number there
/// either, so the file is refused, at that token.
const MALFORMED: &str = "ippc2006/elevators/p07.pddl";

/// The files `tandem plan` is given for problem `file`: (domain, problem).
fn inputs(file: &Path) -> (PathBuf, Option<PathBuf>) {
    let real = follow_link_placeholder(file).unwrap_or_else(|e| panic!("{e}"));
    let text = std::fs::read_to_string(&real).unwrap().to_ascii_lowercase();
    // A problem file names its domain with `(:domain d)`; one that defines it has
    // `(define (domain d)`.
    let words = text.split_whitespace().collect::<Vec<_>>().join(" ");
    if words.contains("(define (domain") {
        (real, None)
    } else {
        let d = real.parent().unwrap().join("domain.pddl");
        (d, Some(real))
    }
}

fn problem_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for set in ["ippc2006", "ippc2008"] {
        let mut domains: Vec<PathBuf> = std::fs::read_dir(dir.join(set))
            .unwrap_or_else(|e| panic!("{set}: {e}"))
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_dir())
            .collect();
        domains.sort();
        for d in domains {
            let mut files: Vec<PathBuf> = std::fs::read_dir(&d)
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| {
                    let n = p.file_name().unwrap().to_string_lossy();
                    n.ends_with(".pddl") && n != "domain.pddl"
                })
                .collect();
            files.sort();
            out.extend(files);
        }
    }
    out
}

fn check_probabilities(t: &Task, file: &str) {
    assert!(
        !t.facts.is_empty() || !t.actions.is_empty(),
        "{file}: empty"
    );
    for a in &t.actions {
        let s: f64 = a.outcomes.iter().map(|o| o.prob).sum();
        assert!(
            (s - 1.0).abs() < 1e-9,
            "{file}: {}: outcomes sum to {s}",
            a.name
        );
    }
}

#[test]
fn every_ippc_2006_and_2008_problem_grounds_or_stops_at_a_named_limit() {
    let Some(dir) = ppddl_dir("every_ippc_2006_and_2008_problem_grounds_or_stops_at_a_named_limit")
    else {
        return;
    };
    let files = problem_files(&dir);
    // 10 IPPC 2006 domains with 15 problems and a sample each, and IPPC 2008's 158 problems.
    assert_eq!(files.len(), 318, "problem files found");
    let (mut grounded, mut limited) = (0, 0);
    // Per domain folder: (problems grounded, stopped at a default limit, malformed, grounding in
    // release but checked here at a lowered limit).
    let mut per_domain: std::collections::BTreeMap<String, (usize, usize, usize, usize)> =
        Default::default();
    for f in &files {
        let rel = f.strip_prefix(&dir).unwrap().to_string_lossy().into_owned();
        let (d, p) = inputs(f);
        let expect_limit = LIMIT_BOUND
            .iter()
            .chain(SLOW)
            .find(|(n, _)| rel == *n || following(&dir, &rel) == *n)
            .map(|&(_, flag)| flag);
        let limits = expect_limit.map_or_else(Limits::default, check_limits);
        let folder = rel.rsplit_once('/').map_or("", |(f, _)| f).to_string();
        let counts = per_domain.entry(folder).or_default();
        let r = load_files_with(&d, p.as_deref(), None, &limits);
        match (r, expect_limit) {
            (Ok(t), None) => {
                check_probabilities(&t, &rel);
                grounded += 1;
                counts.0 += 1;
            }
            (Err(LoadError::Limit { flag, message }), Some(want)) => {
                assert_eq!(flag, want, "{rel}: {message}");
                assert!(
                    message.contains(want),
                    "{rel}: the message names the flag: {message}"
                );
                limited += 1;
                if SLOW
                    .iter()
                    .any(|(n, _)| rel == *n || following(&dir, &rel) == *n)
                {
                    counts.3 += 1;
                } else {
                    counts.1 += 1;
                }
            }
            (Err(LoadError::Diagnostic(e)), None) if rel == MALFORMED => {
                assert_eq!((e.line, e.col), (33, 4), "{rel}: {e}");
                assert!(e.message.contains("found the number"), "{e}");
                counts.2 += 1;
            }
            (Ok(_), Some(flag)) => panic!("{rel}: expected to stop at {flag} under {limits:?}"),
            (Err(e), _) => panic!("{rel} failed to load:\n{e}"),
        }
    }
    eprintln!(
        "| domain | problem files | grounded | grounded in release (here: at a lowered limit) | \
         stop at a default limit | malformed |"
    );
    eprintln!("|---|---|---|---|---|---|");
    for (d, (g, l, m, slow)) in &per_domain {
        eprintln!("| {d} | {} | {g} | {slow} | {l} | {m} |", g + l + m + slow);
    }
    let slow: usize = per_domain.values().map(|c| c.3).sum();
    eprintln!(
        "{} files: {grounded} grounded, {slow} grounded in release (checked at a lowered limit), \
         {} stop at a default limit, 1 malformed",
        files.len(),
        limited - slow
    );
    assert_eq!(grounded + limited + 1, files.len());
    // Every one of the 21 domain folders has problems that ground.
    assert_eq!(per_domain.len(), 21, "{per_domain:?}");
    assert!(per_domain.values().all(|c| c.0 > 0), "{per_domain:?}");
}

/// `rel` after following its link placeholder, relative to `dir` (`2-tireworlds/p11...` is
/// `rectangle-tireworld/p11...`).
fn following(dir: &Path, rel: &str) -> String {
    let real = follow_link_placeholder(&dir.join(rel)).unwrap();
    let mut parts: Vec<&std::ffi::OsStr> = Vec::new();
    for c in real.strip_prefix(dir).unwrap_or(&real).components() {
        match c {
            std::path::Component::ParentDir => {
                parts.pop();
            }
            c => parts.push(c.as_os_str()),
        }
    }
    parts
        .iter()
        .map(|p| p.to_string_lossy())
        .collect::<Vec<_>>()
        .join("/")
}

#[test]
fn elevators_p07_is_refused_at_its_stray_token_and_loads_without_it() {
    let Some(dir) = ppddl_dir("elevators_p07_is_refused_at_its_stray_token_and_loads_without_it")
    else {
        return;
    };
    let text = std::fs::read_to_string(dir.join(MALFORMED)).unwrap();
    let e = load_str(&text, "p07.pddl", None).unwrap_err().to_string();
    assert!(e.starts_with("p07.pddl:33:4: error:"), "{e}");
    assert_eq!(text.matches(")07").count(), 1);
    let fixed = text.replacen(")07", ")", 1);
    let t = load_str(&fixed, "p07.pddl", None).unwrap_or_else(|e| panic!("{e}"));
    check_probabilities(&t, MALFORMED);
    // The rest of the file is the elevators domain of the other problems, token for token: with
    // the folder's domain.pddl first, the repaired domain is accepted as the same definition.
    let d = std::fs::read_to_string(dir.join("ippc2006/elevators/domain.pddl")).unwrap();
    load_str(&d, "domain.pddl", Some((&fixed, "p07.pddl"))).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn a_problem_file_with_its_own_different_domain_is_not_mixed_with_the_folders() {
    // IPPC 2006 pitchcatch: each problem file defines its own `pitchcatch` (its own constants and
    // predicate arities); the folder's domain.pddl is another one. Given both, the loader says
    // so at the problem file's copy instead of grounding one with the other's objects.
    let Some(dir) =
        ppddl_dir("a_problem_file_with_its_own_different_domain_is_not_mixed_with_the_folders")
    else {
        return;
    };
    let d = dir.join("ippc2006/pitchcatch");
    let e = load_files_with(
        &d.join("domain.pddl"),
        Some(&d.join("p01.pddl")),
        None,
        &Limits::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("p01.pddl:1:17: error: this file defines domain `pitchcatch` differently"),
        "{e}"
    );
    assert!(e.contains("give this file alone"), "{e}");
    let alone = load_files_with(&d.join("p01.pddl"), None, None, &Limits::default())
        .unwrap_or_else(|e| panic!("{e}"));
    check_probabilities(&alone, "pitchcatch p01");
}

#[test]
fn a_link_placeholder_is_followed_and_a_dangling_one_is_named() {
    let tmp = std::env::temp_dir().join(format!("tandem-link-{}", std::process::id()));
    std::fs::create_dir_all(tmp.join("a")).unwrap();
    let src = "(define (domain d) (:predicates (done)) (:action go :effect (done)))
(define (problem p) (:domain d) (:goal (done)))";
    std::fs::write(tmp.join("a/real.pddl"), src).unwrap();
    std::fs::write(tmp.join("link.pddl"), "a/real.pddl\n").unwrap();
    std::fs::write(tmp.join("link2.pddl"), "link.pddl").unwrap();
    std::fs::write(tmp.join("dangling.pddl"), "../nowhere/x.pddl").unwrap();
    let t = load_files_with(&tmp.join("link2.pddl"), None, None, &Limits::default()).unwrap();
    assert_eq!(t.facts, vec!["(done)"]);
    let e = load_files_with(&tmp.join("dangling.pddl"), None, None, &Limits::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("dangling.pddl") && e.contains("../nowhere/x.pddl"),
        "{e}"
    );
    // A loop of placeholders stops after MAX_LINK_HOPS.
    std::fs::write(tmp.join("loop.pddl"), "loop.pddl").unwrap();
    let e = load_files_with(&tmp.join("loop.pddl"), None, None, &Limits::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("link placeholders"), "{e}");
    // A one-word PPDDL-less file that names no path is read as PPDDL (and refused as such).
    std::fs::write(tmp.join("word.pddl"), "hello").unwrap();
    let e = load_files_with(&tmp.join("word.pddl"), None, None, &Limits::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("word.pddl:1:1"), "{e}");
    std::fs::remove_dir_all(&tmp).unwrap();
}
