//! Round-trip latency sensor → command over loopback DDS: one participant (the robot) publishes a
//! `sensor_msgs/JointState` (sensor-data QoS), a second (the executive, its own thread) answers
//! each with a `std_msgs/Float64MultiArray` torque command (reliable), and the robot waits for the
//! answer. Both participants are in this process, on separate RustDDS event loops, so every
//! sample crosses the kernel's UDP loopback twice.
//!
//! First a paced run at 1 kHz (the control rate) prints p50/p90/p99/max of our own sample of
//! round trips (divan reports medians and means only); then divan times back-to-back round trips.
//!
//! `cargo bench -p tandem-ros --bench dds` (`TANDEM_BENCH_SAMPLES=N` for the paced run's length).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tandem_ros::dds::{Qos, RosNode, RosPublisher, RosSubscription};
use tandem_ros::msg::{Float64MultiArray, Header, JointState};

const JOINTS: &str = "/joint_states";
const COMMAND: &str = "/effort_controller/commands";

/// The robot's end of the loop, and the executive's echo thread.
struct Loop {
    _robot: RosNode,
    joints: RosPublisher<JointState>,
    command: RosSubscription<Float64MultiArray>,
    stop: Arc<AtomicBool>,
    echo: Option<JoinHandle<()>>,
    next_id: u64,
}

impl Loop {
    fn new() -> Loop {
        let domain = 200 + (std::process::id() % 30) as u16;
        let mut robot = RosNode::with_domain("bench_robot", domain).expect("robot node");
        let joints = robot.publisher(JOINTS, Qos::SensorData).expect("publisher");
        let command = robot.subscription(COMMAND, Qos::Reliable).expect("sub");
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let stop2 = stop.clone();
        let echo = std::thread::spawn(move || {
            let mut exec = RosNode::with_domain("bench_exec", domain).expect("exec node");
            let js = exec
                .subscription::<JointState>(JOINTS, Qos::SensorData)
                .expect("sub");
            let cmd = exec
                .publisher::<Float64MultiArray>(COMMAND, Qos::Reliable)
                .expect("pub");
            let _ = ready_tx.send(());
            while !stop2.load(Ordering::Relaxed) {
                if let Some(s) = js.recv_timeout(Duration::from_millis(50)) {
                    // The torque command echoes the sample's id (position[0]).
                    let _ = cmd.publish(Float64MultiArray::vector("torque", s.msg.position));
                }
            }
        });
        ready_rx.recv().expect("echo thread");
        let timeout = Duration::from_secs(15);
        assert!(
            robot.wait_for_subscriptions::<JointState>(JOINTS, 1, timeout)
                && robot.wait_for_publishers::<Float64MultiArray>(COMMAND, 1, timeout),
            "the two participants did not discover each other"
        );
        let mut l = Loop {
            _robot: robot,
            joints,
            command,
            stop,
            echo: Some(echo),
            next_id: 0,
        };
        // Warm up until the echo answers (discovery settling on both writers).
        let end = Instant::now() + timeout;
        while l.round_trip().is_none() {
            assert!(Instant::now() < end, "no echo within {timeout:?}");
        }
        l
    }

    /// One round trip; `None` if the sample or its answer was lost (best effort) or late.
    fn round_trip(&mut self) -> Option<Duration> {
        self.next_id += 1;
        let id = self.next_id as f64;
        let msg = JointState {
            header: Header::at(0.0, "base_link"),
            name: (1..=7).map(|i| format!("joint{i}")).collect(),
            position: vec![id, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            velocity: vec![0.0; 7],
            effort: vec![0.0; 7],
        };
        let t0 = Instant::now();
        self.joints.publish(msg).ok()?;
        let deadline = t0 + Duration::from_millis(50);
        loop {
            let left = deadline.checked_duration_since(Instant::now())?;
            let s = self.command.recv_timeout(left)?;
            if s.msg.data.first() == Some(&id) {
                return Some(t0.elapsed());
            }
            // A late answer to an earlier sample: keep waiting for ours.
        }
    }
}

impl Drop for Loop {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.echo.take() {
            let _ = h.join();
        }
    }
}

/// The loop, made on first use and dropped (echo thread joined) at the end of `main`.
static LOOP: Mutex<Option<Loop>> = Mutex::new(None);

fn the_loop() -> MutexGuard<'static, Option<Loop>> {
    let mut g = LOOP.lock().unwrap_or_else(|e| e.into_inner());
    if g.is_none() {
        *g = Some(Loop::new());
    }
    g
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Round trips paced at 1 kHz: percentiles of our own sample.
fn paced(n: usize) {
    let mut g = the_loop();
    let Some(l) = g.as_mut() else { return };
    let mut rtts = Vec::with_capacity(n);
    let mut lost = 0;
    let start = Instant::now();
    for i in 0..n {
        match l.round_trip() {
            Some(d) => rtts.push(d),
            None => lost += 1,
        }
        let next = start + Duration::from_micros(1000 * (i as u64 + 1));
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    rtts.sort();
    if rtts.is_empty() {
        println!("dds round trip at 1 kHz: all {n} lost");
        return;
    }
    println!(
        "dds round trip JointState -> Float64MultiArray at 1 kHz over loopback, {} samples \
         ({lost} lost): p50 {:.1} us, p90 {:.1} us, p99 {:.1} us, max {:.1} us",
        rtts.len(),
        percentile(&rtts, 0.5).as_secs_f64() * 1e6,
        percentile(&rtts, 0.9).as_secs_f64() * 1e6,
        percentile(&rtts, 0.99).as_secs_f64() * 1e6,
        rtts[rtts.len() - 1].as_secs_f64() * 1e6,
    );
}

/// Back-to-back round trips.
#[divan::bench(sample_count = 200, sample_size = 5)]
fn round_trip(bencher: divan::Bencher) {
    let mut g = the_loop();
    let Some(l) = g.as_mut() else { return };
    bencher.bench_local(|| l.round_trip());
}

fn main() {
    let n = std::env::var("TANDEM_BENCH_SAMPLES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5000);
    paced(n);
    divan::main();
    drop(LOOP.lock().unwrap_or_else(|e| e.into_inner()).take());
}
