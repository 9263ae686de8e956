//! The executive has no task-specific code: no name of either shipped task (its package name,
//! actions, predicates, signals, primitives, frames and simulated entities) occurs in the code of
//! `tandem-exec` (comments and `#[cfg(test)]` modules aside), except in the one table that embeds
//! the shipped packages' files as data (between the `embedded packages: begin` and `end`
//! markers of `task.rs`). A name both packages use (`inform`, `failed`, `holding`, `ee`, ...) and
//! the teacher's role names (`grasp`, ..., `retreat`) are the framework's words, not a task's.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use tandem_exec::task::{FrameSource, TaskPackage};
use tandem_sim::Primitive;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every name a package defines, normalised (lower case, `-` as `_`).
fn names(p: &TaskPackage) -> BTreeSet<String> {
    let mut v: Vec<String> = vec![p.name.clone()];
    v.extend(p.actions.keys().cloned());
    v.extend(p.predicates.iter().map(|x| x.fact.clone()));
    v.extend(p.signals.iter().map(|(n, _)| n.clone()));
    v.extend(p.primitives.iter().map(|(n, _)| n.clone()));
    for f in &p.frames {
        v.push(f.name.clone());
        match &f.source {
            FrameSource::BodyPart { entity, .. } | FrameSource::Object { entity, .. } => {
                v.push(entity.clone())
            }
            _ => {}
        }
    }
    if let Some(w) = &p.world {
        v.push(w.body_part.clone());
        v.push(w.object.clone());
    }
    v.into_iter()
        .map(|s| s.to_ascii_lowercase().replace('-', "_"))
        .collect()
}

/// The code of a Rust file without comments, `#[cfg(test)]` modules and the embedded-packages
/// table, as (line number, text) with identifiers in snake case and lower case.
fn code_lines(src: &str) -> Vec<(usize, String)> {
    // Strip comments (keeping strings and line structure).
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            let mut d = 0;
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    d += 1;
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    d -= 1;
                    i += 2;
                    if d == 0 {
                        break;
                    }
                } else {
                    if b[i] == b'\n' {
                        out.push('\n');
                    }
                    i += 1;
                }
            }
        } else if b[i] == b'"' {
            out.push('"');
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' && i + 1 < b.len() {
                    out.push(b[i] as char);
                    i += 1;
                }
                out.push(b[i] as char);
                i += 1;
            }
            if i < b.len() {
                out.push('"');
                i += 1;
            }
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    // Drop #[cfg(test)] modules and the embedded table.
    let lines: Vec<&str> = out.lines().collect();
    let mut keep = Vec::new();
    let mut n = 0;
    let raw: Vec<&str> = src.lines().collect();
    while n < lines.len() {
        if raw
            .get(n)
            .is_some_and(|l| l.contains("embedded packages: begin"))
        {
            while n < lines.len()
                && !raw
                    .get(n)
                    .is_some_and(|l| l.contains("embedded packages: end"))
            {
                n += 1;
            }
            n += 1;
            continue;
        }
        if lines[n].trim() == "#[cfg(test)]"
            && lines
                .get(n + 1)
                .is_some_and(|l| l.trim_start().starts_with("mod "))
        {
            let mut depth = 0i32;
            let mut opened = false;
            n += 1;
            while n < lines.len() {
                for c in lines[n].chars() {
                    match c {
                        '{' => {
                            depth += 1;
                            opened = true;
                        }
                        '}' => depth -= 1,
                        _ => {}
                    }
                }
                n += 1;
                if opened && depth == 0 {
                    break;
                }
            }
            continue;
        }
        keep.push((n + 1, snake(lines[n])));
        n += 1;
    }
    keep
}

/// `PartMode::Withdrawn` -> `part_mode::withdrawn`; `-` as `_`.
fn snake(line: &str) -> String {
    let mut s = String::with_capacity(line.len() + 8);
    let mut prev_lower = false;
    for c in line.chars() {
        if c.is_ascii_uppercase() && prev_lower {
            s.push('_');
        }
        prev_lower = c.is_ascii_lowercase() || c.is_ascii_digit();
        s.push(if c == '-' {
            '_'
        } else {
            c.to_ascii_lowercase()
        });
    }
    s
}

/// Whether `name` occurs in `text` as a whole word, `_` and non-alphanumerics being boundaries.
fn has_word(text: &str, name: &str) -> bool {
    let t = text.as_bytes();
    let mut from = 0;
    while let Some(k) = text[from..].find(name) {
        let a = from + k;
        let e = a + name.len();
        let before = a == 0 || !t[a - 1].is_ascii_alphanumeric();
        let after = e >= t.len() || !t[e].is_ascii_alphanumeric();
        if before && after {
            return true;
        }
        from = a + 1;
    }
    false
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn the_executive_names_neither_shipped_task() {
    let mut per_package = Vec::new();
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(repo().join("tasks"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("task.toml").is_file())
        .collect();
    dirs.sort();
    assert!(dirs.len() >= 2, "two shipped packages: {dirs:?}");
    for d in &dirs {
        let p = TaskPackage::load(d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
        per_package.push(names(&p));
    }
    // The framework's words: in every package, or a role's name.
    let common: BTreeSet<String> = per_package[0]
        .iter()
        .filter(|n| per_package.iter().all(|s| s.contains(*n)))
        .cloned()
        .chain(Primitive::ALL.iter().map(|r| r.name().to_string()))
        .collect();
    let task_names: BTreeSet<&String> = per_package
        .iter()
        .flatten()
        .filter(|n| !common.contains(*n))
        .collect();
    for must in [
        "shoe",
        "foot",
        "hat",
        "head",
        "grasp_shoe",
        "shoe_fitted",
        "lower_hat",
    ] {
        assert!(
            task_names.iter().any(|n| n.as_str() == must),
            "{must} is one of the names checked: {task_names:?}"
        );
    }
    let mut files = Vec::new();
    rust_files(&repo().join("crates/tandem-exec/src"), &mut files);
    files.sort();
    let mut hits = Vec::new();
    for f in &files {
        let src = std::fs::read_to_string(f).unwrap();
        for (line, text) in code_lines(&src) {
            for n in &task_names {
                if has_word(&text, n) {
                    hits.push(format!("{}:{line}: `{n}`: {}", f.display(), text.trim()));
                }
            }
        }
    }
    assert!(
        hits.is_empty(),
        "the executive's code names a task ({} places):\n{}",
        hits.len(),
        hits.join("\n")
    );
}

#[test]
fn the_scan_finds_a_name_where_it_is() {
    // The scan itself can fail: a name in code is found, one in a comment or a test module is not.
    let src = "fn f() { let foot_rest = 1; }\n// the foot\n#[cfg(test)]\nmod t {\n    fn g() { shoe(); }\n}\nconst A: &str = \"at-foot\";\nstruct PartMode; type X = FootLost;\n";
    let lines = code_lines(src);
    let found: Vec<usize> = lines
        .iter()
        .filter(|(_, t)| has_word(t, "foot") || has_word(t, "at_foot"))
        .map(|(l, _)| *l)
        .collect();
    assert_eq!(found, vec![1, 7, 8], "{lines:?}");
    assert!(!lines.iter().any(|(_, t)| has_word(t, "shoe")));
}
