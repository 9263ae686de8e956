//! `tandem experiment all` with its default episode counts (200 recovery episodes x 2
//! conditions, 20 x 4 ask conditions, 12 x 7 speed conditions = 564 episodes), on all cores:
//! the issue asks for under a minute on the 2-core development machine.
//!
//! Run: `cargo bench -p tandem-exec --bench experiments` (one sample: about 45 s).

use tandem_exec::experiments::{ExperimentKind, ExperimentOptions, run_experiment};
mod common;

use common::lib;

fn main() {
    lib();
    divan::main();
}

/// All three experiments, default counts, `available_parallelism` worker threads.
#[divan::bench(sample_count = 1, sample_size = 1)]
fn experiment_all_default_counts() -> usize {
    let opts = ExperimentOptions {
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        ..ExperimentOptions::default()
    };
    [
        ExperimentKind::Recovery,
        ExperimentKind::Ask,
        ExperimentKind::Speed,
    ]
    .into_iter()
    .map(|k| {
        run_experiment(k, &opts, lib())
            .expect("experiment")
            .violations()
    })
    .sum()
}
