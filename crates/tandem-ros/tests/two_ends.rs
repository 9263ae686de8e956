//! Both ends of the robot boundary in one process, over the in-memory link: the executive's
//! node drives the simulated robot's node through messages alone, in lockstep, and fits the
//! shoe; a robot that falls silent halts the executive within the watchdog's time.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};
use tandem_exec::log::{EndReason, EpisodeLog, Record};
use tandem_exec::system::{LibraryOptions, PrimitiveLibrary, Scenario};
use tandem_ros::config::RosConfig;
use tandem_ros::exec_node::{ExecNodeOptions, run_exec_node};
use tandem_ros::link::{LinkError, RobotLink, ToExec, ToRobot, memory_pair};
use tandem_ros::sim_node::{SimNodeOptions, run_sim_node};
use tandem_sim::world::World;

static NEVER: AtomicBool = AtomicBool::new(false);

fn lib() -> PrimitiveLibrary {
    PrimitiveLibrary::learn(&LibraryOptions {
        cache: false,
        max_iter: 30,
        ..LibraryOptions::default()
    })
    .expect("learning the primitives")
}

fn world(seed: u64) -> World {
    tandem_exec::system::scenario_world(&Scenario::default(), seed).unwrap()
}

/// The configuration of a lockstep run: the watchdog at the floor `tandem ros` gives it in
/// lockstep (1 s): a tick's round trip includes both threads' scheduling, which a virtual
/// machine's host can stall for tens of milliseconds (measured here: `vmstat`'s `st` at 50-77 %,
/// gaps of 55-79 ms), and lockstep has no deadline to keep.
fn lockstep_config() -> RosConfig {
    let mut cfg = RosConfig::default();
    cfg.watchdog.joint_states_ms = 1000.0;
    cfg.watchdog.wrench_ms = 1000.0;
    cfg
}

/// The simulated robot's node in lockstep on its own thread, serving `world` on `robot_end`:
/// its outcome and its (the evaluator's) log lines when the executive is done.
fn lockstep_robot(
    world: World,
    mut robot_end: tandem_ros::link::MemoryRobotLink,
    cfg: &RosConfig,
    seed: u64,
) -> std::thread::JoinHandle<(
    Result<tandem_ros::sim_node::SimOutcome, tandem_ros::sim_node::SimNodeError>,
    Vec<tandem_exec::log::LogLine>,
)> {
    let cfg = cfg.clone();
    std::thread::spawn(move || {
        let opts = SimNodeOptions {
            lockstep: true,
            seed,
            ..SimNodeOptions::default()
        };
        let mut log = EpisodeLog::memory();
        let never = AtomicBool::new(false);
        let out = run_sim_node(world, &mut robot_end, &cfg, &opts, &mut log, &never);
        (out, log.lines().to_vec())
    })
}

/// The watchdog of the silent-robot test, ms: above the scheduling stalls of a loaded virtual
/// machine, so that only the robot's silence trips it.
const SILENT_WATCHDOG_MS: f64 = 300.0;

#[test]
fn the_executive_fits_the_garment_through_messages_alone() {
    let lib = lib();
    let cfg = lockstep_config();
    let (exec_end, robot_end) = memory_pair();
    let robot = lockstep_robot(world(3), robot_end, &cfg, 3);
    let opts = ExecNodeOptions {
        seed: 3,
        // Lockstep: the robot waits for every command, so the control thread may wait long.
        deadline: Duration::from_millis(100),
        ..ExecNodeOptions::default()
    };
    let out = run_exec_node(
        &lib,
        Box::new(exec_end),
        &cfg,
        &opts,
        EpisodeLog::memory(),
        None,
        &NEVER,
        None,
    )
    .expect("the executive node runs");
    let (sim, sim_log) = robot.join().unwrap();
    let sim = sim.expect("the robot node runs");
    eprintln!(
        "executive: {:?}\nloop: {:?}\nrobot: {sim:?}",
        out.summary, out.stats
    );
    assert!(
        !out.summary.ground_truth,
        "the executive has no ground truth"
    );
    assert_eq!(out.summary.reason, EndReason::Fitted, "{:?}", out.summary);
    assert!(
        sim.evaluation.fitted,
        "the robot's evaluator says fitted: {sim:?}"
    );
    assert_eq!(sim.evaluation.violations, 0);
    assert!(
        sim.ended_by.contains("executive finished"),
        "{}",
        sim.ended_by
    );
    // Lockstep: the executive commanded (nearly) every tick itself; planning is the rest.
    assert!(
        out.stats.commanded as f64 > 0.95 * out.stats.ticks as f64,
        "{:?}",
        out.stats
    );
    assert_eq!(out.stats.bad_messages, 0);
    // The speed guard never brakes a sound episode (the body's own brake and limiter act first;
    // a held shoe at the foot is near, not fast).
    assert_eq!(out.stats.guarded, 0, "{:?}", out.stats);
    // The user's reactions are in the robot's (evaluator's) log, never in the executive's.
    assert!(!out.log.iter().any(|l| matches!(
        l.record,
        Record::UserEvent { .. } | Record::SafetyViolation { .. }
    )));
    assert!(
        sim_log
            .iter()
            .any(|l| matches!(l.record, Record::UserEvent { .. }))
    );
}

#[test]
fn an_adaptive_executive_asks_and_learns_the_person_through_messages_alone() {
    // The robot's simulated person likes quick motions and is never told to the executive: it
    // starts from the uniform prior, asks on the say topic, hears the answer on the speech topic.
    let lib = lib();
    let cfg = lockstep_config();
    let (exec_end, robot_end) = memory_pair();
    let person: tandem_exec::user::UserModel = "quick,informative".parse().unwrap();
    let sc = Scenario {
        user_model: person,
        user_true: person,
        ..Scenario::default()
    };
    let world = tandem_exec::system::scenario_world(&sc, 5).unwrap();
    let robot = lockstep_robot(world, robot_end, &cfg, 5);
    let opts = ExecNodeOptions {
        seed: 5,
        deadline: Duration::from_millis(100),
        ..ExecNodeOptions::default()
    };
    let prior = tandem_exec::belief::UserBelief::uniform();
    let mut ad = tandem_exec::belief::AdaptivePlanner::new(
        prior,
        tandem_exec::belief::AdaptConfig::default(),
        5,
    )
    .unwrap();
    let out = run_exec_node(
        &lib,
        Box::new(exec_end),
        &cfg,
        &opts,
        EpisodeLog::memory(),
        None,
        &NEVER,
        Some(&mut ad),
    )
    .expect("the executive node runs");
    let sim = robot.join().unwrap().0.expect("the robot node runs");
    assert_eq!(out.summary.reason, EndReason::Fitted, "{:?}", out.summary);
    assert_eq!(sim.evaluation.violations, 0);
    // The executive's log names no person: it cannot know who is in front of the robot.
    assert!(out.log.iter().any(|l| matches!(
        &l.record,
        Record::EpisodeStart { user_true, .. } if user_true.is_empty()
    )));
    // It asked how fast to move, heard an answer through the speech topic, and learned from it.
    let asked = out
        .log
        .iter()
        .position(|l| matches!(&l.record, Record::Question { question, .. } if question == "speed"))
        .expect("a speed question on the say topic");
    assert!(
        out.log[asked..].iter().any(|l| matches!(
            &l.record,
            Record::Heard { remark, .. } if remark.starts_with("answer")
        )),
        "an answer heard after the question"
    );
    let speed = ad.belief().speed_marginal();
    eprintln!("belief after the episode: {}", ad.belief().describe(3));
    assert!(
        speed[2] > 0.5 && speed[2] > speed[0] && speed[2] > speed[1],
        "the quick person found out: {speed:?}"
    );
}

/// A robot end that answers for `ticks` joint states and then falls silent (stays connected).
struct Dies {
    inner: tandem_ros::link::MemoryRobotLink,
    left: usize,
}

impl RobotLink for Dies {
    fn recv(&mut self, timeout: Duration) -> Result<Option<ToRobot>, LinkError> {
        self.inner.recv(timeout)
    }
    fn send(&mut self, m: ToExec) -> Result<(), LinkError> {
        if self.left == 0 {
            return Ok(());
        }
        if matches!(m, ToExec::JointState(_)) {
            self.left -= 1;
        }
        self.inner.send(m)
    }
}

#[test]
fn a_silent_robot_halts_the_executive_within_the_watchdog() {
    let lib = lib();
    let mut cfg = RosConfig::default();
    cfg.watchdog.joint_states_ms = SILENT_WATCHDOG_MS;
    cfg.watchdog.wrench_ms = 2.0 * SILENT_WATCHDOG_MS;
    let (exec_end, robot_end) = memory_pair();
    let sim_cfg = cfg.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let stop_robot = stop.clone();
    let robot = std::thread::spawn(move || {
        let mut link = Dies {
            inner: robot_end,
            left: 3000,
        };
        let opts = SimNodeOptions {
            lockstep: true,
            lockstep_timeout: Duration::from_millis(5),
            ..SimNodeOptions::default()
        };
        let mut log = EpisodeLog::memory();
        let _ = run_sim_node(world(5), &mut link, &sim_cfg, &opts, &mut log, &stop_robot);
    });
    let opts = ExecNodeOptions {
        seed: 5,
        deadline: Duration::from_millis(100),
        ..ExecNodeOptions::default()
    };
    let t0 = Instant::now();
    let out = run_exec_node(
        &lib,
        Box::new(exec_end),
        &cfg,
        &opts,
        EpisodeLog::memory(),
        None,
        &NEVER,
        None,
    )
    .expect("the executive node runs");
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    robot.join().unwrap();
    eprintln!("{:?} after {:?}", out.summary, t0.elapsed());
    assert_eq!(out.summary.reason, EndReason::Fault);
    let end = out.log.last().unwrap();
    let Record::EpisodeEnd { detail, .. } = &end.record else {
        panic!("the log ends with the episode's end: {end:?}");
    };
    assert!(detail.contains("robot silent for"), "{detail}");
    // The silence was noticed after the watchdog's time, within a few ticks' scheduling.
    let trip = out
        .log
        .iter()
        .find_map(|l| match &l.record {
            Record::MonitorTrip {
                monitor, detail, ..
            } if monitor == "robot_link" => Some(detail.clone()),
            _ => None,
        })
        .expect("the halt is logged");
    let ms: f64 = trip
        .trim_start_matches("robot silent for ")
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (SILENT_WATCHDOG_MS..SILENT_WATCHDOG_MS + 100.0).contains(&ms),
        "{trip}"
    );
    assert!(
        (out.summary.sim_time - 3.0).abs() < 0.05,
        "{}",
        out.summary.sim_time
    );
}
