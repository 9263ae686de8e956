//! Test support shared by the tandem crates (a dev-dependency only): one way to locate the
//! reference data and to skip a test without it.
//!
//! [`shared_dir`] returns `$TANDEM_SHARED` (a relative value is resolved against the workspace
//! root). When the variable is unset:
//! - under `CI=true` (or `CI=1`) the test **fails**: the continuous run must have the data;
//! - otherwise the test is skipped with a line `SKIPPED (TANDEM_SHARED not set): NAME` written to
//!   the process's standard error *handle*. libtest captures only the `print!`/`eprint!` macros
//!   of a test thread, not writes to the handle, so the line shows in `cargo test` output
//!   whether or not `--nocapture` is given (one line per skipped test).
#![warn(missing_docs)]

use std::io::Write as _;
use std::path::PathBuf;

/// Whether the environment says this is a CI run (`CI` set to `true` or `1`).
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true") || v == "1")
}

/// The reference-data directory, or `None` after a visible SKIPPED line (see the crate doc);
/// panics under CI when `TANDEM_SHARED` is unset, and whenever it names no directory.
pub fn shared_dir(test: &str) -> Option<PathBuf> {
    let Some(v) = std::env::var_os("TANDEM_SHARED") else {
        if in_ci() {
            panic!(
                "{test}: TANDEM_SHARED is not set, and CI=true requires the reference data \
                 (set TANDEM_SHARED=../shared)"
            );
        }
        let _ = writeln!(std::io::stderr(), "SKIPPED (TANDEM_SHARED not set): {test}");
        return None;
    };
    let p = resolve(PathBuf::from(v));
    assert!(
        p.is_dir(),
        "{test}: TANDEM_SHARED={} is not a directory",
        p.display()
    );
    Some(p)
}

/// `$TANDEM_SHARED` resolved like [`shared_dir`], or `None` when unset, with no skip line and no
/// CI rule: for benches, which fall back to other data.
pub fn shared_path() -> Option<PathBuf> {
    std::env::var_os("TANDEM_SHARED").map(|v| resolve(PathBuf::from(v)))
}

/// A relative path is taken from the workspace root.
fn resolve(p: PathBuf) -> PathBuf {
    if p.is_relative() {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(p)
    } else {
        p
    }
}

/// `shared_dir(test)` joined with `sub` (e.g. `planning/ppddl`).
pub fn shared_subdir(test: &str, sub: &str) -> Option<PathBuf> {
    shared_dir(test).map(|p| p.join(sub))
}

/// The Python interpreter of the interop tests' venv (`$TANDEM_PYTHON`, which `.ci/run` creates
/// with `cyclonedds` and `rosbags` installed), or `None` after a visible SKIPPED line; panics
/// under CI when it is unset or names no file.
pub fn python(test: &str) -> Option<PathBuf> {
    let Some(v) = std::env::var_os("TANDEM_PYTHON") else {
        if in_ci() {
            panic!(
                "{test}: TANDEM_PYTHON is not set, and CI=true requires the interop venv \
                 (.ci/run creates it)"
            );
        }
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED (TANDEM_PYTHON not set; .ci/run makes a venv with cyclonedds and rosbags): {test}"
        );
        return None;
    };
    let p = PathBuf::from(v);
    assert!(
        p.is_file(),
        "{test}: TANDEM_PYTHON={} is not a file",
        p.display()
    );
    Some(p)
}

/// A DDS domain id (ROS_DOMAIN_ID) for a test that talks over loopback DDS: `100..200`, derived
/// from the process id so that two test processes (a developer's and CI's, or the two nodes'
/// tests of different crates) rarely meet, plus `slot` (0..5) so the tests of one binary, which
/// run in parallel, each get a domain of their own. Pass it to a Python peer too.
pub fn dds_domain(slot: u16) -> u16 {
    100 + (std::process::id() % 20) as u16 * 5 + slot % 5
}
