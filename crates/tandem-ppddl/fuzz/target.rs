//! The fuzz target of the PPDDL parser and grounder, shared by the bounded run in `cargo test`
//! (`tests/mutate.rs`) and the long run (`examples/fuzz.rs`): structure-aware mutations (tokens
//! deleted, duplicated, swapped or replaced by numbers and keywords, characters deleted,
//! parentheses inserted) of a seed corpus, each loaded with the default [`Limits`] under
//! `catch_unwind`, timed, and its task checked for the invariants the solvers rely on.
//!
//! Seed corpus: `fuzz/corpus/*.ppddl` (committed), the shoe-fitting domain with each of its
//! problems and the hostile cases of `domains/hostile/` (all but `bindings.ppddl`, whose grounding
//! alone runs to the ground-size limit).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tandem_ppddl::{Condition, Limits, LoadError, Task, load_str_with};

/// Numbers a token may be replaced by (odd ones included).
const NUMBERS: [&str; 9] = [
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

/// Keywords a token may be replaced by.
const KEYWORDS: [&str; 15] = [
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

/// One mutation: (kind, position, other position/choice).
pub type Op = (u8, u32, u32);

/// Byte ranges of the tokens: parentheses and maximal runs of other non-space characters.
pub fn tokens(s: &str) -> Vec<(usize, usize)> {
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

pub fn mutate(src: &str, ops: &[Op]) -> String {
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
            // Replace a token by a number, possibly odd, or by a keyword.
            k => {
                let words: &[&str] = if k == 6 { &NUMBERS } else { &KEYWORDS };
                let w = words[y as usize % words.len()];
                format!("{}{w}{}", &s[..t1.0], &s[t1.1..])
            }
        };
    }
    s
}

pub fn check_task(t: &Task) {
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

/// One seed: a domain text (possibly holding the problem) and an optional problem text.
pub type Seed = (String, Option<String>);

/// The workspace root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read_dir_sorted(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ppddl"))
        .collect();
    v.sort();
    v
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The seed corpus (see the module doc), in a fixed order.
pub fn corpus() -> Vec<Seed> {
    let r = root();
    let mut out: Vec<Seed> = read_dir_sorted(&r.join("crates/tandem-ppddl/fuzz/corpus"))
        .iter()
        .map(|p| (read(p), None))
        .collect();
    let shoe = read(&r.join("tasks/shoe/domain.ppddl"));
    for p in read_dir_sorted(&r.join("tasks/shoe/problems")) {
        out.push((shoe.clone(), Some(read(&p))));
    }
    for p in read_dir_sorted(&r.join("domains/hostile")) {
        if !p.ends_with("bindings.ppddl") {
            out.push((read(&p), None));
        }
    }
    out
}

/// What one input did.
#[derive(Debug)]
pub enum Verdict {
    /// Loaded; the task's invariants hold.
    Task,
    /// A located diagnostic (or another clean error).
    Rejected,
    /// A limit stopped it.
    Limit,
    /// It panicked (or broke an invariant); the message.
    Panic(String),
}

/// Loads one mutant of `seed` (the problem text when `in_problem` and there is one) under the
/// default limits, catching panics; returns the verdict and the time it took.
pub fn run_one(seed: &Seed, in_problem: bool, ops: &[Op]) -> (Verdict, Duration, String) {
    let (d, p) = match (&seed.1, in_problem) {
        (Some(p), true) => (seed.0.clone(), Some(mutate(p, ops))),
        (p, _) => (mutate(&seed.0, ops), p.clone()),
    };
    let t0 = Instant::now();
    let res = std::panic::catch_unwind(|| {
        let loaded = load_str_with(
            &d,
            "mutant.pddl",
            p.as_deref().map(|p| (p, "mutant-problem.pddl")),
            None,
            &Limits::default(),
        );
        match loaded {
            Ok(t) => {
                check_task(&t);
                Verdict::Task
            }
            Err(LoadError::Limit { .. }) => Verdict::Limit,
            Err(e) => {
                let shown = e.to_string();
                assert!(!shown.is_empty(), "empty error message");
                if let LoadError::Diagnostic(d) = &e {
                    assert!(d.line >= 1 && d.col >= 1, "{shown}");
                    assert!(shown.contains('^'), "no caret: {shown}");
                }
                Verdict::Rejected
            }
        }
    });
    let dt = t0.elapsed();
    let v = res.unwrap_or_else(|e| {
        Verdict::Panic(
            e.downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "(non-string panic)".to_string()),
        )
    });
    let input = match p {
        Some(p) => format!("{d}\n;; problem file:\n{p}"),
        None => d,
    };
    (v, dt, input)
}
