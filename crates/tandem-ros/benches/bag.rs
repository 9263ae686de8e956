//! Bag benchmarks: what recording costs the control loop. Run with
//! `cargo bench -p tandem-ros --bench bag`.
//!
//! - `tick_all_due`: one control tick whose every message is due (joint states, wrench, torque
//!   command, gripper state, `/tf` with the seven links, tool, foot and shoe, and new foot and
//!   shoe poses): the worst tick, into a file in the temporary directory.
//! - `tick_1khz`: one tick of the 1 kHz loop with the default decimation (control data at
//!   100 Hz, tf at 50 Hz, the camera at its own rate): the mean cost per control tick.
//! - `write_joint_state`: one `sensor_msgs/JointState` of seven joints, encoded and written.

use divan::{Bencher, black_box};
use std::path::PathBuf;
use tandem_ros::bag::BagWriter;
use tandem_ros::config::RosConfig;
use tandem_ros::msg::{Header, JointState};
use tandem_ros::record::{EpisodeRecorder, RecorderOptions};
use tandem_sim::{Command, Faults, Observation, UserParams, UserProfile, World, WorldConfig};

fn main() {
    divan::main();
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tandem-ros-bench-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn world_and_obs() -> (World, Observation) {
    let mut w = World::new(
        WorldConfig::default(),
        UserProfile::default(),
        UserParams::calm(),
        Faults::default(),
        3,
    )
    .unwrap();
    for _ in 0..100 {
        w.step(&Command::hold());
    }
    let obs = w.observe();
    assert!(obs.part.is_some() && obs.garment.is_some());
    (w, obs)
}

fn recorder(name: &str, w: &World) -> EpisodeRecorder {
    let cfg = RosConfig::default();
    EpisodeRecorder::create(
        &scratch(name),
        true,
        &cfg,
        w.robot(),
        &RecorderOptions::from_config(&cfg),
    )
    .unwrap()
}

#[divan::bench(sample_count = 100, sample_size = 100)]
fn tick_all_due(b: Bencher) {
    let (w, mut obs) = world_and_obs();
    let mut rec = recorder("all_due.mcap", &w);
    let tau = obs.tau_measured;
    b.bench_local(|| {
        // 20 ms on: control (100 Hz) and tf (50 Hz) are both due, and the camera has news.
        obs.t += 0.02;
        for m in [&mut obs.part, &mut obs.garment].into_iter().flatten() {
            m.stamp += 0.02;
        }
        rec.tick(black_box(&obs), &tau, tandem_sim::GripperCommand::Keep)
            .unwrap();
    });
    rec.finish().unwrap();
}

// 100 × 1000 ticks: 100 s of the loop, so that the 1 MiB chunks' writes are in the mean.
#[divan::bench(sample_count = 100, sample_size = 1000)]
fn tick_1khz(b: Bencher) {
    let (w, mut obs) = world_and_obs();
    let mut rec = recorder("1khz.mcap", &w);
    let tau = obs.tau_measured;
    let mut k = 0u64;
    b.bench_local(|| {
        k += 1;
        obs.t += 0.001;
        // A new capture every 10 ticks (the default camera).
        if k.is_multiple_of(10) {
            for m in [&mut obs.part, &mut obs.garment].into_iter().flatten() {
                m.stamp += 0.01;
            }
        }
        rec.tick(black_box(&obs), &tau, tandem_sim::GripperCommand::Keep)
            .unwrap();
    });
    rec.finish().unwrap();
}

#[divan::bench(sample_count = 100, sample_size = 1000)]
fn write_joint_state(b: Bencher) {
    let mut bag = BagWriter::create(&scratch("js.mcap"), true).unwrap();
    let mut js = JointState {
        header: Header::at(0.0, ""),
        name: (1..=7).map(|i| format!("panda_joint{i}")).collect(),
        position: vec![0.1; 7],
        velocity: vec![0.0; 7],
        effort: vec![1.0; 7],
    };
    let mut t = 0u64;
    b.bench_local(|| {
        t += 1_000_000;
        js.position[0] = t as f64;
        bag.write("/joint_states", t, black_box(&js)).unwrap();
    });
    bag.finish().unwrap();
}
