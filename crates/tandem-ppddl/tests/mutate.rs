//! Property test: mutated domain/problem files (tokens deleted, duplicated, swapped or replaced,
//! characters deleted, parentheses inserted) never make the parser or grounder panic; when a
//! mutant still loads, the task's invariants hold (outcome probabilities sum to 1, fact indices
//! in range, finite rewards).

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use tandem_ppddl::{Condition, Task, load_str};

const SHOE_DOMAIN: &str = include_str!("../../../domains/shoe-fitting/domain.ppddl");
const SHOE_PROBLEM: &str =
    include_str!("../../../domains/shoe-fitting/problems/slow-informative.ppddl");

const EMBEDDED: &str = "(define (domain m) (:requirements :adl :probabilistic-effects :rewards)
  (:types a b - object c - a)
  (:constants k - c)
  (:predicates (p ?x - a) (q ?x ?y - object) (r) (s ?z - b))
  (:functions (w ?x - a))
  (:action act :parameters (?x - a ?y - b)
    :precondition (and (p ?x) (not (s ?y)) (or (r) (exists (?z - c) (q ?z ?y))))
    :effect (and (s ?y) (forall (?z - a) (when (p ?z) (probabilistic 1/3 (q ?z ?y) 0.5 (r))))
                 (decrease (reward) (+ 1 (w ?x)))))
  (:action reset :parameters (?y - b) :precondition (imply (r) (s ?y))
    :effect (probabilistic 0.2 (and (not (r)) (not (s ?y))) 0.8 (increase (reward) 2))))
(define (problem m1) (:domain m) (:objects x1 - a x2 - c y1 y2 - b)
  (:init (p x1) (p k) (q k y1) (= (w x1) 1) (= (w x2) 2) (= (w k) 0.5))
  (:goal (and (r) (s y1) (q k y2))) (:goal-reward 5) (:metric maximize (reward)))";

/// One mutation: (kind, position, other position/choice).
type Op = (u8, u32, u32);

/// Byte ranges of the tokens: parentheses and maximal runs of other non-space characters.
fn tokens(s: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    let b = s.as_bytes();
    while i < b.len() {
        let c = b[i];
        if c == b'(' || c == b')' {
            out.push((i, i + 1));
            i += 1;
        } else if c.is_ascii_whitespace() {
            i += 1;
        } else {
            let st = i;
            while i < b.len() && !b[i].is_ascii_whitespace() && b[i] != b'(' && b[i] != b')' {
                i += 1;
            }
            out.push((st, i));
        }
    }
    out
}

fn mutate(src: &str, ops: &[Op]) -> String {
    let mut s = src.to_string();
    for &(kind, x, y) in ops {
        // Token-level edits act on words (not parentheses) three times in four, so that most
        // mutants get past the reader into the grounder; the rest may hit parentheses too.
        let all = tokens(&s);
        let words: Vec<(usize, usize)> = all
            .iter()
            .copied()
            .filter(|&(a, _)| !matches!(s.as_bytes()[a], b'(' | b')'))
            .collect();
        let toks = if words.is_empty() || y % 4 == 3 {
            all
        } else {
            words
        };
        if toks.is_empty() {
            break;
        }
        let t1 = toks[x as usize % toks.len()];
        let t2 = toks[(y / 4) as usize % toks.len()];
        let (a, b) = if t1.0 <= t2.0 { (t1, t2) } else { (t2, t1) };
        s = match kind % 8 {
            // Delete a token.
            0 => format!("{}{}", &s[..t1.0], &s[t1.1..]),
            // Duplicate a token.
            1 => format!("{} {}", &s[..t1.1], &s[t1.0..]),
            // Swap two tokens.
            2 if a.1 <= b.0 => format!(
                "{}{}{}{}{}",
                &s[..a.0],
                &s[b.0..b.1],
                &s[a.1..b.0],
                &s[a.0..a.1],
                &s[b.1..]
            ),
            // Replace a token by another one of the file.
            3 => format!("{}{}{}", &s[..t1.0], &s[t2.0..t2.1], &s[t1.1..]),
            // Insert a parenthesis.
            4 => format!(
                "{}{}{}",
                &s[..t1.0],
                if y % 2 == 0 { "(" } else { ")" },
                &s[t1.0..]
            ),
            // Delete a character (at a char boundary).
            5 => {
                let mut chars: Vec<char> = s.chars().collect();
                if !chars.is_empty() {
                    chars.remove(x as usize % chars.len());
                }
                chars.into_iter().collect()
            }
            // Replace a token by a number, possibly odd.
            6 => {
                let nums = [
                    "0",
                    "1",
                    "-1",
                    "1/2",
                    "2/1",
                    "0/0",
                    "1e9",
                    "-0.5",
                    "1.0000000001",
                ];
                format!(
                    "{}{}{}",
                    &s[..t1.0],
                    nums[y as usize % nums.len()],
                    &s[t1.1..]
                )
            }
            // Replace a token by a keyword.
            _ => {
                let kws = [
                    "and",
                    "or",
                    "not",
                    "when",
                    "forall",
                    "exists",
                    "probabilistic",
                    "?x",
                    "-",
                    "either",
                    "=",
                    ":parameters",
                    "increase",
                    "object",
                    "define",
                ];
                format!(
                    "{}{}{}",
                    &s[..t1.0],
                    kws[y as usize % kws.len()],
                    &s[t1.1..]
                )
            }
        };
    }
    s
}

fn check_task(t: &Task) {
    let n = t.facts.len() as u32;
    fn cond_ok(c: &Condition, n: u32) -> bool {
        match c {
            Condition::True | Condition::False => true,
            Condition::Lits { pos, neg } => pos.iter().chain(neg).all(|&f| f < n),
            Condition::And(cs) | Condition::Or(cs) => cs.iter().all(|c| cond_ok(c, n)),
            Condition::Not(c) => cond_ok(c, n),
        }
    }
    assert!(cond_ok(&t.goal, n));
    assert!(t.goal_reward.is_finite());
    for a in &t.actions {
        let s: f64 = a.outcomes.iter().map(|o| o.prob).sum();
        assert!((s - 1.0).abs() < 1e-6, "{}: outcomes sum to {s}", a.name);
        assert!(cond_ok(&a.pre, n));
        for o in &a.outcomes {
            assert!(o.prob > 0.0 && o.prob.is_finite());
            for e in &o.effects {
                assert!(e.reward.is_finite());
                assert!(cond_ok(&e.cond, n));
                assert!(e.add.iter().chain(&e.del).all(|&f| f < n));
            }
        }
    }
}

/// Mutates `domain` (or `problem` when `which_file` is odd and there is one) and loads it.
fn run(corpus: &[(String, Option<String>)], cases: u32) {
    // `PPDDL_MUTATE_CASES=N` runs a longer hunt.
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
    let result = runner.run(&strategy, |(which, in_problem, ops)| {
        let (d, p) = &corpus[which as usize % corpus.len()];
        let (d, p) = match (p, in_problem) {
            (Some(p), true) => (d.clone(), Some(mutate(p, &ops))),
            (p, _) => (mutate(d, &ops), p.clone()),
        };
        let loaded = load_str(
            &d,
            "mutant.pddl",
            p.as_deref().map(|p| (p, "mutant-problem.pddl")),
        );
        if std::env::var_os("MUTATE_VERBOSE").is_some() {
            match &loaded {
                Ok(t) => eprintln!("OK {} facts {} actions", t.facts.len(), t.actions.len()),
                Err(e) => eprintln!("ERR {}", e.to_string().lines().next().unwrap_or("")),
            }
        }
        match loaded {
            Ok(t) => check_task(&t),
            Err(e) => {
                let shown = e.to_string();
                prop_assert!(!shown.is_empty());
                if let tandem_ppddl::LoadError::Diagnostic(d) = &e {
                    prop_assert!(d.line >= 1 && d.col >= 1);
                    prop_assert!(shown.contains('^'), "{}", shown);
                }
            }
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

#[test]
fn mutated_embedded_and_shoe_files_never_panic() {
    // The unmutated inputs load.
    load_str(EMBEDDED, "m.pddl", None).unwrap();
    load_str(SHOE_DOMAIN, "domain.ppddl", Some((SHOE_PROBLEM, "p.ppddl"))).unwrap();
    let corpus = vec![
        (EMBEDDED.to_string(), None),
        (SHOE_DOMAIN.to_string(), Some(SHOE_PROBLEM.to_string())),
    ];
    run(&corpus, 512);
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
