//! The 1 kHz control loop of the robot boundary: its jitter and overruns, over loopback DDS and
//! over the in-memory link (the same loop without a network, to separate the loop from the
//! transport).
//!
//! The robot end (the bench's main thread) is paced at 1 kHz on absolute deadlines (tick `k` is
//! due at `start + k ms`; between ticks it waits on the link for the commands until the next
//! deadline, so a command's arrival is timed as it comes) and publishes what the robot node
//! publishes every tick: the wrist wrench, the gripper state and the joint states last. On the
//! other end a [`LinkRobot`] (its control thread, the default 900 µs command deadline, the
//! default watchdog and limits) answers every joint state with a torque command: in the
//! `executive` mode a trivial executive thread answers each observation with the nominal model's
//! gravity torques ([`Robot::step`]), so the command is the executive's unless it comes late and
//! the control thread holds; in the `hold` mode nobody steps and every command is the control
//! thread's hold, sent at its deadline.
//!
//! Measured per run, after a second of warm-up: the period between consecutive torque commands
//! as the robot end receives them (p50, p99, p99.9, max) and its jitter |period − 1 ms|;
//! overruns: periods over 2 ms, ticks the [`LinkRobot`] held because the executive's command
//! was late, commands that never came; the robot end's own lateness (publish time − deadline),
//! so that its pacing is not taken for the loop's (a tick it is late for by a whole period it
//! drops, as a real-time loop does, rather than publish the missed ones in a burst); and the
//! response time from a joint state to the executive's command to it (matched bit for bit: the
//! robot end computes the same gravity torques for each tick's joints, a ramp unique per tick).
//! Then divan times one tick back to back (the robot publishes, the command comes back) on both
//! transports, and the per-tick computations of the executive's side.
//!
//! `cargo bench -p tandem-ros --bench control_loop`; `TANDEM_LOOP_SECS` (default 60) is the
//! length of each executive run, `TANDEM_LOOP_HOLD_SECS` (default 10) of each hold run, 0 skips
//! them. Without `--bench` (`cargo test --benches`) each run is 1 s.
//! The DDS domain is `230 + pid % 3`, apart from the tests' (100..200) and the `dds` bench's
//! (200..230).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tandem_control::{ArmModel, Vector7};
use tandem_exec::robot::{Robot, RobotInfo};
use tandem_ros::bridge::{Assembler, SensorMessages, joint_names};
use tandem_ros::config::RosConfig;
use tandem_ros::dds_link::{DdsExecLink, DdsRobotLink};
use tandem_ros::exec_node::{ExecNodeOptions, LinkRobot, LoopStats};
use tandem_ros::link::{ExecLink, RobotLink, ToExec, ToRobot, memory_pair};
use tandem_ros::msg::{Float64MultiArray, JointState, Time, WrenchStamped};
use tandem_sim::world::GripperCommand;

static NEVER: AtomicBool = AtomicBool::new(false);

const WAIT: Duration = Duration::from_secs(15);
const PERIOD: Duration = Duration::from_millis(1);

#[derive(Clone, Copy, Debug, PartialEq)]
enum Transport {
    Memory,
    Dds,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    /// A trivial executive answers every observation.
    Executive,
    /// Nobody steps: the control thread's hold every tick.
    Hold,
}

/// The configuration of one rig: the bench's DDS domain, every topic under `/{ns}` (each rig's
/// participants meet only each other, whatever the previous rig left in discovery).
fn config(ns: &str) -> RosConfig {
    let mut c = RosConfig {
        domain_id: 230 + (std::process::id() % 3) as u16,
        ..RosConfig::default()
    };
    let t = &mut c.topics;
    for topic in [
        &mut t.joint_states,
        &mut t.wrench,
        &mut t.part_pose,
        &mut t.garment_pose,
        &mut t.gripper_state,
        &mut t.tf,
        &mut t.torque_command,
        &mut t.gripper_command,
        &mut t.say,
        &mut t.heard,
        &mut t.status,
        &mut t.markers,
        &mut t.reference,
    ] {
        *topic = format!("/{ns}{topic}");
    }
    c
}

/// What the executive's thread leaves.
struct ExecEnd {
    stats: LoopStats,
    halted: Option<String>,
    /// The loop's figures when the executive was halted.
    halted_at: Option<LoopStats>,
}

/// Both ends of the loop: the robot's end here, the [`LinkRobot`] and its executive on theirs.
struct Rig {
    robot: Box<dyn RobotLink>,
    msgs: SensorMessages,
    home: Vector7,
    k: u64,
    /// The robot end's copy of the nominal model: the trivial executive's answer to each tick.
    model: ArmModel,
    /// The latest ticks published: when, and the executive's answer to each.
    sent: VecDeque<(Instant, Vector7)>,
    stop: Arc<AtomicBool>,
    snap_req: Arc<AtomicU64>,
    snaps: mpsc::Receiver<LoopStats>,
    exec: Option<JoinHandle<ExecEnd>>,
}

impl Rig {
    fn new(transport: Transport, mode: Mode, cfg: RosConfig) -> Rig {
        let arm = tandem_control::Robot::panda();
        let info = RobotInfo::nominal(arm.clone(), &tandem_sim::WorldConfig::default());
        let asm = Assembler::new(arm.clone(), info.garment, 0.1);
        let msgs = SensorMessages::of(&asm.observation(), &joint_names(&arm), &cfg.frames);
        let (exec_link, robot): (Box<dyn ExecLink>, Box<dyn RobotLink>) = match transport {
            Transport::Memory => {
                let (e, r) = memory_pair();
                (Box::new(e), Box::new(r))
            }
            Transport::Dds => {
                let e = DdsExecLink::new("bench_loop_exec", &cfg).expect("executive node");
                let r = DdsRobotLink::new("bench_loop_robot", &cfg).expect("robot node");
                let t = &cfg.topics;
                assert!(
                    r.node()
                        .wait_for_subscriptions::<JointState>(&t.joint_states, 1, WAIT)
                        && r.node()
                            .wait_for_subscriptions::<WrenchStamped>(&t.wrench, 1, WAIT)
                        && e.node().wait_for_subscriptions::<Float64MultiArray>(
                            &t.torque_command,
                            1,
                            WAIT
                        ),
                    "the two nodes did not discover each other within {WAIT:?}"
                );
                (Box::new(e), Box::new(r))
            }
        };
        let stop = Arc::new(AtomicBool::new(false));
        let snap_req = Arc::new(AtomicU64::new(0));
        let (snap_tx, snaps) = mpsc::channel();
        let (ready_tx, ready_rx) = mpsc::channel();
        let (stop2, req2) = (stop.clone(), snap_req.clone());
        let deadline = ExecNodeOptions::default().deadline;
        let exec = std::thread::Builder::new()
            .name("bench-executive".into())
            .spawn(move || {
                let mut lr = LinkRobot::start(exec_link, info, &cfg, deadline, &NEVER)
                    .expect("the link robot starts");
                let _ = ready_tx.send(());
                let mut model = ArmModel::new(arm);
                let mut halted = None;
                let mut halted_at = None;
                let mut answered = 0;
                while !stop2.load(Ordering::Relaxed) {
                    while answered < req2.load(Ordering::Relaxed) {
                        let _ = snap_tx.send(lr.stats());
                        answered += 1;
                    }
                    if mode == Mode::Hold || halted.is_some() {
                        std::thread::sleep(Duration::from_micros(500));
                        continue;
                    }
                    let obs = lr.observe();
                    let tau = model.kinematics(&obs.arm.q, &obs.arm.dq).gravity;
                    if let Err(e) = lr.step(&tau, GripperCommand::Keep) {
                        halted = Some(e.to_string());
                        halted_at = Some(lr.stats());
                    }
                }
                ExecEnd {
                    stats: lr.shutdown(),
                    halted,
                    halted_at,
                }
            })
            .expect("the executive thread");
        let mut rig = Rig {
            robot,
            home: arm_home(),
            msgs,
            k: 0,
            model: ArmModel::new(tandem_control::Robot::panda()),
            sent: VecDeque::with_capacity(64),
            stop,
            snap_req,
            snaps,
            exec: Some(exec),
        };
        // Publish until the link robot has its first joint state (best effort: the first samples
        // may be lost while discovery settles).
        let end = Instant::now() + WAIT;
        while ready_rx.try_recv().is_err() {
            assert!(Instant::now() < end, "the link robot did not start");
            rig.publish();
            rig.recv_until(Instant::now() + PERIOD, |_, _| {});
        }
        rig
    }

    /// One tick's messages: wrench, gripper, joint states (every joint a slow ramp of 10 mrad
    /// over 10 s, so that each tick's gravity torques, the trivial executive's answer, are its
    /// own).
    fn publish(&mut self) {
        self.try_publish().expect("the robot end sends");
    }

    fn try_publish(&mut self) -> Result<(), tandem_ros::link::LinkError> {
        self.k += 1;
        let t = self.k as f64 * 1e-3;
        let stamp = Time::from_secs(t);
        let mut js = self.msgs.joint_state.clone();
        js.header.stamp = stamp;
        let mut q7 = self.home;
        for (i, q) in js.position.iter_mut().enumerate() {
            *q = self.home[i] + 1e-6 * (self.k % 10_000) as f64;
            q7[i] = *q;
        }
        let answer = self.model.kinematics(&q7, &Vector7::zeros()).gravity;
        let mut w = self.msgs.wrench.clone();
        w.header.stamp = stamp;
        let mut g = self.msgs.gripper.clone();
        g.header.stamp = stamp;
        self.robot.send(ToExec::Wrench(w))?;
        self.robot.send(ToExec::Gripper(g))?;
        let at = Instant::now();
        self.robot.send(ToExec::JointState(js))?;
        if self.sent.len() == self.sent.capacity() {
            self.sent.pop_front();
        }
        self.sent.push_back((at, answer));
        Ok(())
    }

    /// Receives until `until`; `on_torque` gets each torque command's arrival time and, when it
    /// is the executive's answer to one of the latest ticks (bit for bit), how many ticks were
    /// published after that one and the time since its joint state was sent.
    fn recv_until(
        &mut self,
        until: Instant,
        mut on_torque: impl FnMut(Instant, Option<(usize, Duration)>),
    ) {
        loop {
            let now = Instant::now();
            if now >= until {
                return;
            }
            match self.robot.recv(until - now) {
                Ok(Some(ToRobot::Torque(m))) => {
                    let t = Instant::now();
                    let matched = self
                        .sent
                        .iter()
                        .rev()
                        .enumerate()
                        .find(|(_, (_, a))| a.as_slice()[..m.data.len()] == m.data[..])
                        .map(|(behind, (at, _))| (behind, t - *at));
                    on_torque(t, matched);
                }
                Ok(_) => {}
                // The executive's end has gone (only when the rig finishes).
                Err(_) => std::thread::sleep(until - now),
            }
        }
    }

    /// One tick back to back: publish, wait for the command (at most 50 ms).
    fn round_trip(&mut self) -> bool {
        self.publish();
        let end = Instant::now() + Duration::from_millis(50);
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            if let Ok(Some(ToRobot::Torque(_))) = self.robot.recv(left) {
                return true;
            }
        }
        false
    }

    /// Asks the executive's thread for the loop's figures (answered after its next step).
    fn request_stats(&self) {
        self.snap_req.fetch_add(1, Ordering::Relaxed);
    }

    /// Stops the executive (publishing, paced, until it has left) and returns what it left.
    fn finish(&mut self) -> Option<ExecEnd> {
        let h = self.exec.take()?;
        self.stop.store(true, Ordering::Relaxed);
        let end = Instant::now() + Duration::from_secs(2);
        // The executive's end leaving closes an in-memory link.
        while !h.is_finished() && Instant::now() < end && self.try_publish().is_ok() {
            self.recv_until(Instant::now() + PERIOD, |_, _| {});
        }
        h.join().ok()
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        self.finish();
    }
}

fn arm_home() -> Vector7 {
    tandem_control::Robot::panda().home
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".into())
}

/// One paced run's figures (microseconds unless named otherwise).
struct Report {
    name: String,
    secs: f64,
    ticks: u64,
    published: u64,
    skipped: u64,
    commands: usize,
    period: Vec<f64>,
    jitter: Vec<f64>,
    over_2ms: usize,
    late_pub: Vec<f64>,
    /// Response times of the commands matched to their tick (the executive's).
    response: Vec<f64>,
    /// Matched commands that answered an older tick than the latest published.
    behind: usize,
    mode: Mode,
    halted_after: Option<u64>,
    window: LoopStats,
    total: LoopStats,
    halted: Option<String>,
    load: (String, String),
}

fn diff(a: LoopStats, b: LoopStats) -> LoopStats {
    LoopStats {
        ticks: b.ticks - a.ticks,
        commanded: b.commanded - a.commanded,
        held: b.held - a.held,
        refused: b.refused - a.refused,
        limited: b.limited - a.limited,
        bad_messages: b.bad_messages - a.bad_messages,
        max_gap_ms: b.max_gap_ms,
        late: b.late - a.late,
        guarded: b.guarded - a.guarded,
        guard_engaged: b.guard_engaged - a.guard_engaged,
    }
}

/// Runs the loop paced at 1 kHz for `secs` after a second of warm-up.
fn paced(transport: Transport, mode: Mode, secs: f64, ns: &str) -> Report {
    let load0 = loadavg();
    let mut rig = Rig::new(transport, mode, config(ns));
    let warm = 1000u64;
    let n = (secs * 1000.0).round() as u64;
    let mut arrivals: Vec<Instant> = Vec::with_capacity(n as usize + 16);
    let mut late_pub = Vec::with_capacity(n as usize);
    let mut response = Vec::with_capacity(n as usize);
    let start = Instant::now() + PERIOD;
    let mut behind = 0usize;
    let mut recording = false;
    let (mut published, mut skipped) = (0u64, 0u64);
    for k in 0..warm + n + 1 {
        let due = start + PERIOD * k as u32;
        rig.recv_until(due, |t, matched| {
            if recording {
                arrivals.push(t);
                if let Some((b, d)) = matched {
                    response.push(d.as_secs_f64() * 1e6);
                    behind += usize::from(b > 0);
                }
            }
        });
        if k == warm {
            rig.request_stats();
            recording = true;
        }
        if k == warm + n {
            // The last tick's command has come (or not) by now: the window ends.
            rig.request_stats();
            break;
        }
        let now = Instant::now();
        if now >= due + PERIOD {
            // The robot end missed this tick by a whole period: like a real-time robot loop it
            // drops the tick rather than publish the missed ones in a burst.
            skipped += u64::from(recording);
            continue;
        }
        if recording {
            late_pub.push((now - due).as_secs_f64() * 1e6);
            published += 1;
        }
        rig.publish();
    }
    // The end of the window's figures: go on (paced, unrecorded) until they are there.
    let mut snaps = Vec::new();
    let end = Instant::now() + Duration::from_secs(2);
    while snaps.len() < 2 && Instant::now() < end {
        snaps.extend(rig.snaps.try_iter());
        if snaps.len() < 2 {
            rig.publish();
            rig.recv_until(Instant::now() + PERIOD, |_, _| {});
        }
    }
    let exec = rig.finish();
    let period: Vec<f64> = arrivals
        .windows(2)
        .map(|w| (w[1] - w[0]).as_secs_f64() * 1e6)
        .collect();
    let jitter = sorted(period.iter().map(|p| (p - 1000.0).abs()).collect());
    let over_2ms = period.iter().filter(|p| **p > 2000.0).count();
    let window = match snaps[..] {
        [a, b, ..] => diff(a, b),
        _ => LoopStats::default(),
    };
    let (total, halted, halted_at) = exec.map(|e| (e.stats, e.halted, e.halted_at)).unwrap_or((
        LoopStats::default(),
        Some("the executive thread panicked".into()),
        None,
    ));
    // The window's tick at which the executive was halted (0: before the window).
    let halted_after = match (halted_at, snaps.first()) {
        (Some(h), Some(a)) => Some(h.ticks.saturating_sub(a.ticks)),
        _ => None,
    };
    let name = format!(
        "{} / {}",
        match transport {
            Transport::Memory => "memory",
            Transport::Dds => "dds",
        },
        match mode {
            Mode::Executive => "executive",
            Mode::Hold => "hold",
        }
    );
    Report {
        name,
        secs,
        ticks: n,
        published,
        skipped,
        commands: arrivals.len(),
        period: sorted(period),
        jitter,
        over_2ms,
        late_pub: sorted(late_pub),
        response: sorted(response),
        behind,
        mode,
        halted_after,
        window,
        total,
        halted,
        load: (load0, loadavg()),
    }
}

fn print(r: &Report) {
    let q = |v: &[f64], p| quantile(v, p);
    let max = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
    eprintln!(
        "\n{} — {:.0} s at 1 kHz: {} ticks, {} published ({} dropped by the robot end, late by a \
         whole period), {} torque commands received (load average {} → {})",
        r.name, r.secs, r.ticks, r.published, r.skipped, r.commands, r.load.0, r.load.1
    );
    eprintln!(
        "  period      p50 {:7.1} us   p99 {:7.1} us   p99.9 {:7.1} us   max {:8.1} us   (min {:.1} us)",
        q(&r.period, 0.5),
        q(&r.period, 0.99),
        q(&r.period, 0.999),
        max(&r.period),
        r.period.first().copied().unwrap_or(f64::NAN)
    );
    eprintln!(
        "  jitter      p50 {:7.1} us   p99 {:7.1} us   p99.9 {:7.1} us   max {:8.1} us   (|period − 1 ms|)",
        q(&r.jitter, 0.5),
        q(&r.jitter, 0.99),
        q(&r.jitter, 0.999),
        max(&r.jitter)
    );
    eprintln!(
        "  overruns    {} periods > 2 ms; {} ticks held ({}), {} commanded, {} commands of the \
         executive came after their deadline (dropped); {} commands missing",
        r.over_2ms,
        r.window.held,
        match r.mode {
            Mode::Executive => "the executive's command late",
            Mode::Hold => "every tick: nobody commands",
        },
        r.window.commanded,
        r.window.late,
        r.published.saturating_sub(r.commands as u64)
    );
    eprintln!(
        "  robot end   publish late p50 {:.1} us, p99 {:.1} us, max {:.1} us; {} ticks > 1 ms late",
        q(&r.late_pub, 0.5),
        q(&r.late_pub, 0.99),
        max(&r.late_pub),
        r.late_pub.iter().filter(|v| **v > 1000.0).count()
    );
    if r.mode == Mode::Executive {
        eprintln!(
            "  response    joint state → the executive's command to it p50 {:.1} us, p99 {:.1} us, \
             p99.9 {:.1} us, max {:.1} us ({} matched, {} of them after a later tick was out)",
            q(&r.response, 0.5),
            q(&r.response, 0.99),
            q(&r.response, 0.999),
            max(&r.response),
            r.response.len(),
            r.behind
        );
    }
    eprintln!(
        "  link robot  window: {} ticks, {} commanded, {} held, {} refused, {} limited, {} bad \
         messages; whole run: longest gap between joint states {:.2} ms{}",
        r.window.ticks,
        r.window.commanded,
        r.window.held,
        r.window.refused,
        r.window.limited,
        r.window.bad_messages,
        r.total.max_gap_ms,
        match (&r.halted, r.total.max_gap_ms > watchdog_ms()) {
            (Some(h), _) => format!(
                "; HALTED after {} ticks of the window (every tick held from then on): {h}",
                r.halted_after.unwrap_or(0)
            ),
            (None, true) => format!("; the watchdog ({} ms) tripped", watchdog_ms()),
            (None, false) => String::new(),
        }
    );
}

fn watchdog_ms() -> f64 {
    RosConfig::default().watchdog.joint_states_ms
}

fn table(rs: &[Report]) {
    if rs.is_empty() {
        return;
    }
    eprintln!(
        "\n{:<18} {:>4} {:>8} {:>8} {:>8} {:>8} | {:>8} {:>8} {:>8} | {:>5} {:>5} {:>5} {:>6} {:>7} | {:>8}",
        "control loop",
        "secs",
        "per p50",
        "per p99",
        "p99.9",
        "per max",
        "jit p99",
        "p99.9",
        "jit max",
        ">2ms",
        "held",
        "late",
        "r.drop",
        "missing",
        "resp p99"
    );
    for r in rs {
        let q = |v: &[f64], p| quantile(v, p);
        let max = |v: &[f64]| v.last().copied().unwrap_or(f64::NAN);
        eprintln!(
            "{:<18} {:>4.0} {:>8.1} {:>8.1} {:>8.1} {:>8.1} | {:>8.1} {:>8.1} {:>8.1} | {:>5} {:>5} {:>5} {:>6} {:>7} | {:>8}",
            r.name,
            r.secs,
            q(&r.period, 0.5),
            q(&r.period, 0.99),
            q(&r.period, 0.999),
            max(&r.period),
            q(&r.jitter, 0.99),
            q(&r.jitter, 0.999),
            max(&r.jitter),
            r.over_2ms,
            r.window.held,
            r.window.late,
            r.skipped,
            r.published.saturating_sub(r.commands as u64),
            match r.mode {
                Mode::Executive => format!("{:.1}", q(&r.response, 0.99)),
                Mode::Hold => "-".into(),
            },
        );
    }
    eprintln!(
        "(microseconds; per: period between commands at the robot end, jit: |period − 1 ms|; \
         >2ms: periods over 2 ms; held: ticks the link robot held because the executive's command \
         was late (every tick in the hold runs); late: the executive's commands that came after \
         their deadline (dropped); r.drop: ticks the robot end dropped, itself late \
         by a whole period; missing: published ticks without a command; resp: joint state → \
         the executive's command to it)\n"
    );
}

fn secs(var: &str, default: f64, quick: bool) -> f64 {
    match std::env::var(var).ok().and_then(|v| v.parse::<f64>().ok()) {
        Some(v) if v.is_finite() && v >= 0.0 => v,
        _ if quick => 1.0,
        _ => default,
    }
}

// Divan: one tick back to back, and the executive side's per-tick computations.

/// The back-to-back rigs: a watchdog that divan's pauses between benchmarks do not trip.
static RIGS: Mutex<[Option<Rig>; 2]> = Mutex::new([None, None]);

fn rig(t: Transport) -> MutexGuard<'static, [Option<Rig>; 2]> {
    let mut g = RIGS.lock().unwrap_or_else(|e| e.into_inner());
    let i = t as usize;
    if g[i].is_none() {
        let mut cfg = config(&format!("tick{i}"));
        cfg.watchdog.joint_states_ms = 60_000.0;
        cfg.watchdog.wrench_ms = 60_000.0;
        g[i] = Some(Rig::new(t, Mode::Executive, cfg));
    }
    g
}

fn tick(bencher: divan::Bencher, t: Transport) {
    let mut g = rig(t);
    if let Some(r) = g[t as usize].as_mut() {
        bencher.bench_local(|| r.round_trip());
    }
}

/// One tick over the in-memory link: the robot publishes, the control thread assembles the
/// observation, the executive answers, the limits, the command back.
#[divan::bench(sample_count = 200, sample_size = 5)]
fn tick_memory(bencher: divan::Bencher) {
    tick(bencher, Transport::Memory);
}

/// The same over loopback DDS (every message crosses UDP loopback).
#[divan::bench(sample_count = 200, sample_size = 5)]
fn tick_dds(bencher: divan::Bencher) {
    tick(bencher, Transport::Dds);
}

/// The control thread's share of a tick without the transport: the three messages into the
/// observation (nominal forward kinematics and Jacobian).
#[divan::bench]
fn assemble_observation(bencher: divan::Bencher) {
    let arm = tandem_control::Robot::panda();
    let cfg = RosConfig::default();
    let mut asm = Assembler::new(arm.clone(), tandem_sim::GarmentGeometry::default(), 0.1);
    let m = SensorMessages::of(&asm.observation(), &joint_names(&arm), &cfg.frames);
    bencher.bench_local(|| {
        asm.wrench(&m.wrench).unwrap();
        asm.gripper(&m.gripper).unwrap();
        asm.joint_state(&m.joint_state).unwrap();
        asm.observation()
    });
}

/// The nominal model's gravity and mass matrix: the hold's cost (and the trivial executive's).
#[divan::bench]
fn hold_model(bencher: divan::Bencher) {
    let arm = tandem_control::Robot::panda();
    let q = arm.home;
    let mut model = ArmModel::new(arm);
    bencher.bench_local(|| model.kinematics(&q, &Vector7::zeros()).gravity);
}

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let exec_secs = secs("TANDEM_LOOP_SECS", 60.0, quick);
    let hold_secs = secs("TANDEM_LOOP_HOLD_SECS", 10.0, quick);
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    eprintln!(
        "control loop bench: {cores} cores, load average {} at the start; executive runs {exec_secs} s, \
         hold runs {hold_secs} s",
        loadavg()
    );
    let mut reports = Vec::new();
    for (t, m, s, ns) in [
        (Transport::Memory, Mode::Executive, exec_secs, "me"),
        (Transport::Dds, Mode::Executive, exec_secs, "de"),
        (Transport::Memory, Mode::Hold, hold_secs, "mh"),
        (Transport::Dds, Mode::Hold, hold_secs, "dh"),
    ] {
        if s > 0.0 {
            let r = paced(t, m, s, ns);
            print(&r);
            reports.push(r);
        }
    }
    table(&reports);
    divan::main();
    let rigs = std::mem::take(&mut *RIGS.lock().unwrap_or_else(|e| e.into_inner()));
    drop(rigs);
}
