//! One full shoe-fitting episode (seeded, default user): planner, learned primitives, LQT tracker,
//! OSC and the 1 kHz simulated world. Also prints the simulated-time / wall-time ratio.
//!
//! Run: `cargo bench -p tandem-exec --bench episode`.

use std::sync::OnceLock;
mod common;

use common::lib;
use tandem_exec::system::{Scenario, run_scenario};

/// The first seed (1..=40) whose default-user episode lasts 50-70 s of simulated time: the
/// issue's "episode of about a minute". Chosen by running them, so it follows the model.
fn minute_seed() -> u64 {
    static SEED: OnceLock<u64> = OnceLock::new();
    *SEED.get_or_init(|| {
        let sc = Scenario::default();
        (1..=40)
            .find(|&s| {
                let t = run_scenario(lib(), &sc, s, None)
                    .expect("episode")
                    .summary
                    .sim_time;
                (50.0..=70.0).contains(&t)
            })
            .expect("an episode of 50-70 s among seeds 1..=40")
    })
}

fn main() {
    // Simulated time / wall time over a few seeded episodes (one core); the primitives are
    // learned (or loaded) first, outside the timing.
    lib();
    let sc = Scenario::default();
    let (mut sim, mut wall) = (0.0, 0.0);
    for seed in 1..=8 {
        let t0 = std::time::Instant::now();
        let out = run_scenario(lib(), &sc, seed, None).expect("episode");
        wall += t0.elapsed().as_secs_f64();
        sim += out.summary.sim_time;
    }
    println!(
        "episodes 1..=8: {sim:.1} s simulated in {wall:.2} s wall: {:.0}x real time",
        sim / wall
    );
    let seed = minute_seed();
    let t0 = std::time::Instant::now();
    let out = run_scenario(lib(), &sc, seed, None).expect("episode");
    let w = t0.elapsed().as_secs_f64();
    println!(
        "minute episode (seed {seed}): {:.1} s simulated in {w:.3} s wall: {:.0}x real time",
        out.summary.sim_time,
        out.summary.sim_time / w
    );
    divan::main();
}

/// A long episode (seed 4: 146 s simulated, 62 actions, 25 replans: asks, re-grasps, a pull-off).
#[divan::bench(sample_count = 10)]
fn long_episode(b: divan::Bencher) {
    let sc = Scenario::default();
    let lib = lib();
    b.bench(|| {
        run_scenario(lib, &sc, 4, None)
            .expect("episode")
            .summary
            .sim_time
    });
}

/// One episode of about a minute of simulated time (see [`minute_seed`]), one core.
#[divan::bench(sample_count = 10)]
fn minute_episode(b: divan::Bencher) {
    let sc = Scenario::default();
    let (lib, seed) = (lib(), minute_seed());
    b.bench(|| {
        run_scenario(lib, &sc, seed, None)
            .expect("episode")
            .summary
            .sim_time
    });
}
