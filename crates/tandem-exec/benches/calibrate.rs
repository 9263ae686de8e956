//! `calibrate` on 1000 episode logs (issue 12: ≤ 1 s): parse the JSON Lines, count the outcomes,
//! pool and estimate. The logs are real: 12 seeded episodes (two per user profile) run once in
//! the setup, each serialised as `tandem run` writes it, cycled to 1000 logs.
//!
//! Run: `cargo bench -p tandem-exec --bench calibrate`.

use std::sync::OnceLock;
mod common;

use common::lib;
use tandem_exec::calibrate::Calibrator;
use tandem_exec::system::{Scenario, run_scenario};
use tandem_exec::user::UserModel;

/// The 12 real logs as JSON Lines text.
fn real_logs() -> &'static [String] {
    static LOGS: OnceLock<Vec<String>> = OnceLock::new();
    LOGS.get_or_init(|| {
        let profiles = UserModel::all();
        (0..12u64)
            .map(|k| {
                let m = profiles[(k % 6) as usize];
                let sc = Scenario {
                    user_model: m,
                    user_true: m,
                    ..Scenario::default()
                };
                let out = run_scenario(lib(), &sc, 1 + k, None).expect("episode");
                out.log
                    .iter()
                    .map(|l| serde_json::to_string(l).expect("a log line") + "\n")
                    .collect()
            })
            .collect()
    })
}

fn main() {
    let logs = real_logs();
    let lines: usize = logs.iter().map(|l| l.lines().count()).sum();
    let bytes: usize = logs.iter().map(String::len).sum();
    println!(
        "12 real episode logs: {lines} lines, {bytes} bytes; the bench reads 1000 of them ({} lines, {:.1} MB)",
        lines * 1000 / 12,
        bytes as f64 * 1000.0 / 12.0 / 1e6
    );
    divan::main();
}

/// Calibrates from 1000 logs (parse, count, pool, estimate).
#[divan::bench(sample_count = 10)]
fn calibrate_1000_logs(b: divan::Bencher) {
    let logs = real_logs();
    b.bench(|| {
        let mut c = Calibrator::new(2.0).expect("calibrator");
        for i in 0..1000 {
            c.add_log_text(&logs[i % logs.len()], "bench.jsonl")
                .expect("a real log");
        }
        c.finish().expect("a calibration")
    });
}
