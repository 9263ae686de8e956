#![warn(missing_docs)]
//! tandem-ppddl: PPDDL 1.0 (Younes & Littman 2004, CMU-CS-04-167) text to an AST with source
//! spans, and grounding into a compact [`Task`] that the solvers of `tandem-mdp` consume.
//!
//! Pipeline: [`parse`] (lexer with spans, s-expressions, [`ast`]) → [`ground`] (name, arity and
//! type checks; relaxed reachability; static predicates folded into constants; quantifiers
//! expanded; conditional and nested probabilistic effects flattened into outcome lists) → [`Task`].
//! Every bad input is a [`Diagnostic`] naming file, line and column with a caret under the
//! offending text; nothing here panics on user input. Input size and grounding are bounded by
//! [`Limits`] (file bytes, bindings per schema, outcomes per action, ground size), checked before
//! the memory is spent; reaching one is [`LoadError::Limit`]. The parser and grounder are fuzzed
//! by `fuzz/target.rs` (bounded in `cargo test`, long runs with `examples/fuzz.rs`).
//!
//! Main entry points:
//! - [`load_files`] / [`load_str`] (and `_named` variants to pick a problem): text or files to a
//!   [`Task`], errors as [`LoadError`];
//! - [`parse`] → [`Ast`] (domains and problems with public fields), [`select`] a problem and its
//!   domain, [`ground`] them. To re-ground with another initial state, edit [`Problem::init`]
//!   (e.g. with [`Problem::set_init_facts`]) and call [`ground`] again;
//! - [`Task::describe`] lists a grounded task for humans.
//!
//! ```
//! let src = "(define (domain d) (:requirements :probabilistic-effects)
//!   (:predicates (done))
//!   (:action try :effect (probabilistic 0.25 (done))))
//! (define (problem p) (:domain d) (:goal (done)))";
//! let task = tandem_ppddl::load_str(src, "d.pddl", None).unwrap();
//! assert_eq!(task.facts, vec!["(done)"]);
//! assert_eq!(task.actions[0].outcomes.len(), 2); // done with 0.25, no change with 0.75
//!
//! let bad = src.replace("(done))))", "(dnoe))))");
//! let err = tandem_ppddl::load_str(&bad, "d.pddl", None).unwrap_err().to_string();
//! assert!(err.starts_with("d.pddl:3:45: error: unknown predicate `dnoe`"), "{err}");
//! ```

pub mod ast;
pub mod diag;
mod ground;
pub mod lexer;
mod parser;
mod pretty;
mod resolve;
pub mod task;

pub use ast::{Ast, Domain, Problem};
pub use diag::{Diagnostic, Source, Span};
pub use ground::{
    Limits, MAX_BINDINGS, MAX_FILE_BYTES, MAX_GROUND_SIZE, MAX_OUTCOMES, ground, ground_limited,
};
pub use parser::parse;
pub use task::{Condition, Effect, GroundAction, Metric, Outcome, State, Task};

use std::path::{Path, PathBuf};

/// Why loading a task failed: the file could not be read, or its content is wrong.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// Reading a file failed.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not valid PPDDL (or not supported); the diagnostic says where.
    #[error("{0}")]
    Diagnostic(Box<Diagnostic>),
    /// A [`Limits`] bound was reached (file size, bindings, outcomes, ground size); `message`
    /// names the limit and where, `flag` is the `tandem plan` flag that raises it.
    #[error("{message}")]
    Limit {
        /// The flag that raises the limit (e.g. `--max-bindings`).
        flag: &'static str,
        /// What was too large, and where.
        message: String,
    },
}

impl From<Diagnostic> for LoadError {
    fn from(d: Diagnostic) -> Self {
        LoadError::Diagnostic(Box::new(d))
    }
}

/// Picks the problem named `name` (case-insensitive; the first problem if `None`) from `ast` and
/// the domain it names. `fallback` is the source a diagnostic points into when no problem matches
/// (at its line 1, column 1).
pub fn select<'a>(
    ast: &'a Ast,
    name: Option<&str>,
    fallback: &Source,
) -> Result<(&'a Domain, &'a Problem), Diagnostic> {
    let problem = match name {
        None => ast.problems.first().ok_or_else(|| {
            fallback.diag(
                Span::default(),
                "no `(define (problem ...))` found: give a problem file or append a problem",
            )
        })?,
        Some(n) => {
            let n = n.to_ascii_lowercase();
            ast.problems
                .iter()
                .find(|p| p.name.text == n)
                .ok_or_else(|| {
                    let names: Vec<&str> =
                        ast.problems.iter().map(|p| p.name.text.as_str()).collect();
                    fallback.diag(
                        Span::default(),
                        format!(
                            "no problem named `{n}` (problems found: {})",
                            names.join(", ")
                        ),
                    )
                })?
        }
    };
    let domain = ast
        .domains
        .iter()
        .find(|d| d.name.text == problem.domain.text)
        .ok_or_else(|| {
            let names: Vec<&str> = ast.domains.iter().map(|d| d.name.text.as_str()).collect();
            problem.source.diag(
                problem.domain.span,
                format!(
                    "unknown domain `{}` (domains found: {})",
                    problem.domain.text,
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ),
            )
        })?;
    Ok((domain, problem))
}

/// Parses a domain text and optionally a separate problem text `(text, file name)`, and merges
/// them into one [`Ast`] (the domain file's own problems come after the problem file's). A domain
/// defined in both texts must be the same token for token (the IPPC 2006 files repeat the folder's
/// `domain.pddl`); a different definition is an error at the problem file's copy.
pub fn parse_pair(
    domain_src: &str,
    domain_file: &str,
    problem: Option<(&str, &str)>,
) -> Result<Ast, Diagnostic> {
    let mut ast = parse(domain_src, domain_file)?;
    if let Some((psrc, pfile)) = problem {
        let past = parse(psrc, pfile)?;
        let mut problems = past.problems;
        problems.append(&mut ast.problems);
        ast.problems = problems;
        for d in past.domains {
            match ast.domains.iter().find(|e| e.name.text == d.name.text) {
                None => ast.domains.push(d),
                Some(e) if same_text(e, &d) => {}
                Some(e) => {
                    // IPPC 2006 pitchcatch: every problem file carries its own `pitchcatch`
                    // domain (its own constants and predicate arities), unlike the folder's
                    // `domain.pddl`. Using either silently would ground the wrong task.
                    let (l, c) = e.source.line_col(e.span.start);
                    return Err(d.source.diag(
                        d.name.span,
                        format!(
                            "this file defines domain `{}` differently from {}:{l}:{c}: give this \
                             file alone (it holds its own domain), or a problem file without a \
                             domain",
                            d.name.text, e.source.name
                        ),
                    ));
                }
            }
        }
    }
    Ok(ast)
}

/// Whether two domain definitions have the same tokens (spans, layout and comments aside).
fn same_text(a: &Domain, b: &Domain) -> bool {
    let sexps = |d: &Domain| {
        let text = d.source.text.get(d.span.start..d.span.end).unwrap_or("");
        lexer::read_sexps(&Source::new("", text)).ok()
    };
    match (sexps(a), sexps(b)) {
        (Some(x), Some(y)) => x.len() == y.len() && x.iter().zip(&y).all(|(p, q)| p.same_as(q)),
        _ => false,
    }
}

/// Loads a task from text: the domain (possibly with problems appended) and an optional separate
/// problem `(text, file name)`. Takes the first problem; see [`load_str_named`] to pick one.
pub fn load_str(
    domain_src: &str,
    domain_file: &str,
    problem: Option<(&str, &str)>,
) -> Result<Task, LoadError> {
    load_str_named(domain_src, domain_file, problem, None)
}

/// As [`load_str`], selecting the problem by name when `problem_name` is given.
pub fn load_str_named(
    domain_src: &str,
    domain_file: &str,
    problem: Option<(&str, &str)>,
    problem_name: Option<&str>,
) -> Result<Task, LoadError> {
    load_str_with(
        domain_src,
        domain_file,
        problem,
        problem_name,
        &Limits::default(),
    )
}

/// As [`load_str_named`], with explicit [`Limits`] (the text sizes are checked too).
pub fn load_str_with(
    domain_src: &str,
    domain_file: &str,
    problem: Option<(&str, &str)>,
    problem_name: Option<&str>,
    limits: &Limits,
) -> Result<Task, LoadError> {
    for (text, name) in std::iter::once((domain_src, domain_file)).chain(problem) {
        if text.len() as u64 > limits.max_file_bytes {
            return Err(too_big(name, limits.max_file_bytes));
        }
    }
    let ast = parse_pair(domain_src, domain_file, problem)?;
    let fallback = match problem {
        Some((s, f)) => Source::new(f, s),
        None => Source::new(domain_file, domain_src),
    };
    let (d, p) = select(&ast, problem_name, &fallback)?;
    ground_limited(d, p, limits)
}

fn too_big(name: &str, max: u64) -> LoadError {
    LoadError::Limit {
        flag: "--max-file-mb",
        message: format!(
            "{name}: error: larger than {} MiB (limit --max-file-mb)",
            max as f64 / (1u64 << 20) as f64
        ),
    }
}

/// Reads at most `max` bytes (and one more to tell that the file is longer), so that a huge or
/// endless file (`/dev/zero`) is refused before it is held in memory.
fn read(path: &Path, max: u64) -> Result<String, LoadError> {
    use std::io::Read;
    let io = |source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    f.take(max.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > max {
        return Err(too_big(&path.display().to_string(), max));
    }
    String::from_utf8(bytes).map_err(|e| {
        io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        ))
    })
}

/// How many link placeholders [`follow_link_placeholder`] follows in a row before giving up.
pub const MAX_LINK_HOPS: usize = 8;

/// The file `path` stands for: `path` itself, or, when `path` is a *link placeholder*, the file it
/// names. A placeholder is what git checks out for a symbolic link where links are off
/// (`core.symlinks=false`, or a copy that lost them): a short file whose whole text is one
/// relative or absolute path with no parenthesis, e.g. IPPC 2008 `2-tireworlds/p01.pddl` holding
/// `../triangle-tireworld/p01.pddl`. The path is resolved against the placeholder's folder, as the
/// link would be; a placeholder naming a missing file, or a chain longer than [`MAX_LINK_HOPS`],
/// is an error that names it. Any file containing `(` is PPDDL text and is returned unchanged.
pub fn follow_link_placeholder(path: &Path) -> Result<PathBuf, LoadError> {
    let mut cur = path.to_path_buf();
    for _ in 0..=MAX_LINK_HOPS {
        let Some(target) = placeholder_target(&cur)? else {
            return Ok(cur);
        };
        let next = cur.parent().unwrap_or(Path::new("")).join(target.trim());
        if !next.is_file() {
            return Err(LoadError::Io {
                path: cur.clone(),
                source: std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!(
                        "holds only the path `{}` (a symbolic link checked out as text), and {} \
                         is not a file",
                        target.trim(),
                        next.display()
                    ),
                ),
            });
        }
        cur = next;
    }
    Err(LoadError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(format!(
            "more than {MAX_LINK_HOPS} link placeholders (files holding only a path) in a row"
        )),
    })
}

/// The path text of a link placeholder (see [`follow_link_placeholder`]), `None` for any other
/// file. Only the first bytes are read.
fn placeholder_target(path: &Path) -> Result<Option<String>, LoadError> {
    use std::io::Read;
    const MAX_PLACEHOLDER: u64 = 4096;
    let io = |source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    f.take(MAX_PLACEHOLDER + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_PLACEHOLDER {
        return Ok(None);
    }
    let Ok(text) = String::from_utf8(bytes) else {
        return Ok(None);
    };
    let t = text.trim();
    let is_path = !t.is_empty()
        && t.lines().count() == 1
        && !t.contains(['(', ')', ';', ' ', '\t'])
        && (t.contains('/') || t.ends_with(".pddl"));
    Ok(is_path.then(|| t.to_string()))
}

/// Loads a task from a domain file (possibly holding the problem too, as the IPPC files do) and an
/// optional problem file. Takes the first problem; see [`load_files_named`].
pub fn load_files(domain: &Path, problem: Option<&Path>) -> Result<Task, LoadError> {
    load_files_named(domain, problem, None)
}

/// As [`load_files`], selecting the problem by name when `problem_name` is given.
pub fn load_files_named(
    domain: &Path,
    problem: Option<&Path>,
    problem_name: Option<&str>,
) -> Result<Task, LoadError> {
    load_files_with(domain, problem, problem_name, &Limits::default())
}

/// As [`load_files_named`], with explicit [`Limits`] (file sizes are checked while reading).
pub fn load_files_with(
    domain: &Path,
    problem: Option<&Path>,
    problem_name: Option<&str>,
    limits: &Limits,
) -> Result<Task, LoadError> {
    let domain = &follow_link_placeholder(domain)?;
    let problem = problem.map(follow_link_placeholder).transpose()?;
    let problem = problem.as_deref();
    let dsrc = read(domain, limits.max_file_bytes)?;
    let psrc = problem
        .map(|p| read(p, limits.max_file_bytes))
        .transpose()?;
    let dname = domain.display().to_string();
    let pname = problem.map(|p| p.display().to_string());
    let prob = match (&psrc, &pname) {
        (Some(s), Some(n)) => Some((s.as_str(), n.as_str())),
        _ => None,
    };
    load_str_with(&dsrc, &dname, prob, problem_name, limits)
}
