//! Helpers shared by the integration tests: locating `TANDEM_SHARED` and reading reference data.
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared reference-data directory, or `None` after a visible SKIPPED line (a failure under
/// `CI=true`); see [`tandem_testkit::shared_dir`].
pub fn shared_dir(test: &str) -> Option<PathBuf> {
    tandem_testkit::shared_dir(test)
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
