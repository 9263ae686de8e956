//! Shared helpers of the integration tests: locating the reference data.
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared reference data folder, or `None` after a visible SKIPPED line (a failure under
/// `CI=true`); see [`tandem_testkit::shared_dir`].
pub fn shared_dir(test_name: &str) -> Option<PathBuf> {
    tandem_testkit::shared_dir(test_name)
}

/// Reads a nested JSON list of numbers as rows.
pub fn rows(v: &serde_json::Value, key: &str) -> Vec<Vec<f64>> {
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("key {key} missing or not a list"))
        .iter()
        .map(|row| match row {
            serde_json::Value::Array(r) => r.iter().map(|x| x.as_f64().expect("number")).collect(),
            x => vec![x.as_f64().expect("number")],
        })
        .collect()
}
