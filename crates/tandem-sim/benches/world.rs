//! World benchmarks: one 1 kHz tick, and 60 s of simulated time under a scripted controller.
//! Run with `cargo bench -p tandem-sim`.

use divan::{Bencher, black_box};
use tandem_sim::scripted::Scripted;
use tandem_sim::*;

fn main() {
    divan::main();
}

fn new_world(seed: u64) -> World {
    World::new(
        WorldConfig::default(),
        UserProfile::default(),
        UserParams::default(),
        Faults::default(),
        seed,
    )
    .unwrap()
}

/// One world tick (arm dynamics + OSC + gripper + shoe + user + foot + camera) under a Cartesian
/// hold command.
#[divan::bench]
fn tick(b: Bencher) {
    let mut w = new_world(1);
    let hold = tandem_control::CartesianCommand::hold(w.ee_pose());
    let cmd = Command::cartesian(hold);
    b.bench_local(|| black_box(w.step(black_box(&cmd))));
}

/// 60 s of simulated time (60 000 ticks) with the scripted controller fitting the shoe.
#[divan::bench(sample_count = 10)]
fn sixty_seconds_scripted(b: Bencher) {
    b.bench_local(|| {
        let mut w = new_world(2);
        let mut s = Scripted::new(0.2);
        while w.time() < 60.0 {
            let c = s.command(&w);
            w.step(&c);
        }
        black_box(w.stats())
    });
}

/// Generating 5 demonstrations of every primitive.
#[divan::bench(sample_count = 10)]
fn teacher_all_demos(b: Bencher) {
    let t = Teacher::new(
        TeacherConfig::default(),
        GarmentGeometry::default(),
        home_pose(),
    )
    .unwrap();
    b.bench_local(|| black_box(t.all_demos(5, 3).unwrap()));
}
