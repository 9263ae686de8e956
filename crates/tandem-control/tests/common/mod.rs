//! Shared helpers of the integration tests: locating the reference data.
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared reference data folder from TANDEM_SHARED (a relative value is resolved against the
/// workspace root). Prints a loud SKIPPED line and returns None when the variable is unset.
pub fn shared_dir(test_name: &str) -> Option<PathBuf> {
    match std::env::var_os("TANDEM_SHARED") {
        None => {
            eprintln!("SKIPPED (TANDEM_SHARED not set): {test_name}");
            None
        }
        Some(v) => {
            let p = PathBuf::from(v);
            let p = if p.is_absolute() {
                p
            } else {
                PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                    .join("../..")
                    .join(p)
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
