//! Helpers shared by the integration tests: locating `TANDEM_SHARED` and reading reference data.
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared reference-data directory, or `None` (after printing a loud SKIPPED line) when
/// `TANDEM_SHARED` is not set. A relative value is resolved against the workspace root.
pub fn shared_dir(test: &str) -> Option<PathBuf> {
    match std::env::var_os("TANDEM_SHARED") {
        None => {
            // Written to the process's stderr directly so that the test harness does not capture it.
            use std::io::Write as _;
            let _ = writeln!(std::io::stderr(), "SKIPPED (TANDEM_SHARED not set): {test}");
            None
        }
        Some(v) => {
            let p = PathBuf::from(v);
            let p = if p.is_relative() {
                PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                    .join("../..")
                    .join(p)
            } else {
                p
            };
            assert!(
                p.is_dir(),
                "TANDEM_SHARED={} is not a directory",
                p.display()
            );
            Some(p)
        }
    }
}

/// Parses a JSON file.
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A JSON array of numbers as a Vec.
pub fn vec1(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// A JSON array of arrays of numbers.
pub fn vec2(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array().expect("array").iter().map(vec1).collect()
}
