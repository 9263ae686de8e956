//! The command limits and refusals of both ends of the robot boundary, over the in-memory link.
//!
//! The executive's side ([`LinkRobot`]): a torque beyond `torque_fraction` of the URDF effort
//! limit is clamped, a jump beyond `max_torque_step` from the previous command is rate-limited
//! (both counted in `limited`); a non-finite command is never sent, the hold goes instead
//! (`refused`); the message carries exactly the arm's joints; malformed sensor messages are
//! refused and counted (`bad_messages`) and the control thread goes on. The robot's side
//! ([`run_sim_node`]): a torque command of the wrong length or with a non-finite value, and a
//! gripper command other than `open` or `close`, are refused and counted (`refused`).
//!
//! The executive's tests run in lockstep: the test plays the robot (one joint state, then the
//! command it answers), a thread plays the executive, and the control thread's deadline is long,
//! so every command is the executive's. Every wait is bounded.

use std::sync::atomic::AtomicBool;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tandem_control::{ArmModel, Robot, RobotSpec, Vector7};
use tandem_exec::log::EpisodeLog;
use tandem_exec::robot::{Robot as _, RobotInfo};
use tandem_ros::bridge::joint_names;
use tandem_ros::config::RosConfig;
use tandem_ros::exec_node::{LinkRobot, LoopStats};
use tandem_ros::link::{
    ExecLink, MemoryRobotLink, RobotLink, Status, ToExec, ToRobot, memory_pair,
};
use tandem_ros::msg::{
    Float64MultiArray, Header, JointState, Point, Pose, PoseStamped, Quaternion, StringMsg,
    Vector3, Wrench, WrenchStamped,
};
use tandem_ros::sim_node::{SimNodeOptions, run_sim_node};
use tandem_sim::world::GripperCommand;

static NEVER: AtomicBool = AtomicBool::new(false);

const WAIT: Duration = Duration::from_secs(5);

/// A configuration whose watchdog never trips during a test (the test paces the ticks).
fn config(torque_fraction: f64, max_torque_step: f64) -> RosConfig {
    let mut c = RosConfig::default();
    c.limits.torque_fraction = torque_fraction;
    c.limits.max_torque_step = max_torque_step;
    c.watchdog.joint_states_ms = 60_000.0;
    c.watchdog.wrench_ms = 60_000.0;
    c
}

fn joint_state(robot: &Robot, t: f64) -> JointState {
    let n = robot.dof();
    JointState {
        header: Header::at(t, "base_link"),
        name: joint_names(robot),
        position: robot.home.as_slice()[..n].to_vec(),
        velocity: vec![0.0; n],
        effort: vec![0.0; n],
    }
}

fn v7(v: [f64; 7]) -> Vector7 {
    Vector7::from_column_slice(&v)
}

/// The next torque command the robot end receives (other messages skipped), within [`WAIT`].
fn next_torque(link: &mut MemoryRobotLink) -> Vec<f64> {
    let end = Instant::now() + WAIT;
    while Instant::now() < end {
        if let Some(ToRobot::Torque(m)) = link.recv(Duration::from_millis(10)).unwrap() {
            return m.data;
        }
    }
    panic!("no torque command within {WAIT:?}");
}

/// Starts a [`LinkRobot`] for `robot` on one end of an in-memory pair (after a first joint
/// state) and returns it with the robot's end.
fn start(robot: &Robot, cfg: &RosConfig, deadline: Duration) -> (LinkRobot, MemoryRobotLink) {
    let (exec_end, mut robot_end) = memory_pair();
    robot_end
        .send(ToExec::JointState(joint_state(robot, 0.001)))
        .unwrap();
    let info = RobotInfo::nominal(robot.clone(), &tandem_sim::WorldConfig::default());
    let lr = LinkRobot::start(Box::new(exec_end), info, cfg, deadline, &NEVER)
        .expect("the link robot starts");
    (lr, robot_end)
}

/// Runs `cmds` through a [`LinkRobot`] in lockstep: the executive (a thread) sends each, the
/// test's robot end answers each with the next joint state. Returns the torques as the robot
/// received them and the loop's figures as of the last command (the tick the last joint state
/// opened has not ended: its hold on shutdown is not counted).
fn lockstep(robot: &Robot, cfg: &RosConfig, cmds: Vec<Vector7>) -> (Vec<Vec<f64>>, LoopStats) {
    let (mut lr, mut robot_end) = start(robot, cfg, WAIT);
    let n = cmds.len();
    let exec: JoinHandle<(LinkRobot, LoopStats)> = std::thread::spawn(move || {
        for c in &cmds {
            lr.step(c, GripperCommand::Keep).expect("a step");
        }
        let stats = lr.stats();
        (lr, stats)
    });
    let mut got = Vec::new();
    for k in 0..n {
        got.push(next_torque(&mut robot_end));
        // The next joint state closes the executive's step.
        robot_end
            .send(ToExec::JointState(joint_state(
                robot,
                0.002 + k as f64 * 1e-3,
            )))
            .unwrap();
    }
    let (lr, stats) = exec.join().expect("the executive thread");
    lr.shutdown();
    (got, stats)
}

#[test]
fn a_torque_beyond_its_share_of_the_effort_limit_is_clamped_and_counted() {
    let robot = Robot::panda();
    let m = robot.limits.tau_max * 0.5;
    let cfg = config(0.5, 1e6);
    let (got, stats) = lockstep(
        &robot,
        &cfg,
        vec![
            v7([1000.0, -1000.0, 10.0, 0.0, 100.0, -100.0, 1.0]),
            v7([10.0, -10.0, 10.0, 0.0, 1.0, -1.0, 1.0]),
        ],
    );
    assert_eq!(
        got[0],
        vec![m[0], -m[1], 10.0, 0.0, m[4], -m[5], 1.0],
        "clamped to half the URDF effort limits {:?}",
        robot.limits.tau_max
    );
    assert_eq!(got[1], vec![10.0, -10.0, 10.0, 0.0, 1.0, -1.0, 1.0]);
    assert_eq!(
        (stats.commanded, stats.held, stats.limited, stats.refused),
        (2, 0, 1, 0),
        "{stats:?}"
    );
}

#[test]
fn a_jump_beyond_the_largest_step_is_rate_limited_and_counted() {
    let robot = Robot::panda();
    let cfg = config(1.0, 5.0);
    let (got, stats) = lockstep(
        &robot,
        &cfg,
        vec![
            // The first command has no previous one: only the torque limits apply.
            v7([10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            v7([30.0, -30.0, 0.0, 0.0, 2.0, 0.0, 0.0]),
            v7([30.0, -30.0, 0.0, 0.0, 2.0, 0.0, 0.0]),
            v7([-30.0, -30.0, 0.0, 0.0, 2.0, 0.0, 0.0]),
        ],
    );
    assert_eq!(got[0], vec![10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(got[1], vec![15.0, -5.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
    assert_eq!(got[2], vec![20.0, -10.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
    assert_eq!(got[3], vec![15.0, -15.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
    assert_eq!((stats.commanded, stats.limited), (4, 3), "{stats:?}");
}

#[test]
fn a_non_finite_command_is_never_sent_the_hold_goes_instead() {
    let robot = Robot::panda();
    let cfg = config(1.0, 1e6);
    let good = v7([1.0, 2.0, 3.0, 4.0, 1.0, 1.0, 1.0]);
    let mut nan = good;
    nan[2] = f64::NAN;
    let mut inf = good;
    inf[6] = f64::NEG_INFINITY;
    let (got, stats) = lockstep(&robot, &cfg, vec![nan, inf, good]);
    // The hold at rest where the hold began is the nominal model's gravity.
    let n = robot.dof();
    let g = ArmModel::new(robot.clone())
        .kinematics(&robot.home, &Vector7::zeros())
        .gravity;
    for tau in &got[..2] {
        assert_eq!(tau.len(), n);
        assert!(tau.iter().all(|v| v.is_finite()), "{tau:?}");
        for i in 0..n {
            assert!(
                (tau[i] - g[i]).abs() < 1e-9,
                "the hold {tau:?}, gravity {g}"
            );
        }
    }
    assert_eq!(got[2], good.as_slice().to_vec());
    assert_eq!(
        (stats.commanded, stats.held, stats.refused),
        (1, 2, 2),
        "{stats:?}"
    );
}

#[test]
fn a_late_executive_gets_the_hold() {
    let robot = Robot::panda();
    let cfg = config(1.0, 1e6);
    let (lr, mut robot_end) = start(&robot, &cfg, Duration::from_millis(2));
    // Nobody steps: the control thread holds after its deadline.
    let tau = next_torque(&mut robot_end);
    assert_eq!(tau.len(), robot.dof());
    assert!(tau.iter().all(|v| v.is_finite()));
    let stats = lr.shutdown();
    assert_eq!(
        (stats.ticks, stats.commanded, stats.held, stats.refused),
        (1, 0, 1, 0),
        "{stats:?}"
    );
}

#[test]
fn a_command_for_a_six_joint_arm_carries_six_values() {
    let robot = Robot::from_spec(&RobotSpec::Ur5).unwrap();
    assert_eq!(robot.dof(), 6);
    let cfg = config(1.0, 1e6);
    // A seventh value (a joint the arm does not have) is never sent.
    let (got, stats) = lockstep(&robot, &cfg, vec![v7([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 99.0])]);
    assert_eq!(got[0], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    assert_eq!((stats.commanded, stats.limited), (1, 0), "{stats:?}");
}

fn wrench(f: f64) -> WrenchStamped {
    WrenchStamped {
        header: Header::at(0.0, "tool0"),
        wrench: Wrench {
            force: Vector3 {
                x: f,
                y: 0.0,
                z: 0.0,
            },
            torque: Vector3::default(),
        },
    }
}

fn pose(x: f64, w: f64) -> PoseStamped {
    PoseStamped {
        header: Header::at(0.0, "base_link"),
        pose: Pose {
            position: Point { x, y: 0.0, z: 0.0 },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w,
            },
        },
    }
}

fn gripper(names: [&str; 3], opening: f64) -> JointState {
    JointState {
        header: Header::at(0.0, "base_link"),
        name: names.iter().map(|s| s.to_string()).collect(),
        position: vec![opening, 0.0, 0.0],
        velocity: vec![0.0; 3],
        effort: Vec::new(),
    }
}

#[test]
fn malformed_sensor_messages_are_refused_and_counted_never_a_panic() {
    let robot = Robot::panda();
    let cfg = config(1.0, 1e6);
    let (lr, mut robot_end) = start(&robot, &cfg, Duration::from_millis(1));
    let good = joint_state(&robot, 0.002);
    let mut bad: Vec<ToExec> = Vec::new();
    let mut js = |f: &dyn Fn(&mut JointState)| {
        let mut m = good.clone();
        f(&mut m);
        bad.push(ToExec::JointState(m));
    };
    js(&|m| m.name.swap(0, 1));
    js(&|m| m.name[3] = "elbow".into());
    js(&|m| m.name.clear());
    js(&|m| {
        m.name.pop();
        m.position.pop();
        m.velocity.pop();
        m.effort.pop();
    });
    js(&|m| {
        m.velocity.pop();
    });
    js(&|m| m.effort.push(0.0));
    js(&|m| m.position[1] = f64::NAN);
    js(&|m| m.velocity[4] = f64::INFINITY);
    js(&|m| m.effort[6] = f64::NEG_INFINITY);
    js(&|m| {
        m.position.clear();
        m.velocity.clear();
        m.effort.clear();
    });
    bad.push(ToExec::Wrench(wrench(f64::NAN)));
    bad.push(ToExec::Gripper(gripper(
        ["gripper", "holding", "slipping"],
        f64::NAN,
    )));
    bad.push(ToExec::Gripper(gripper(
        ["finger", "holding", "slipping"],
        1.0,
    )));
    bad.push(ToExec::Gripper(JointState::default()));
    bad.push(ToExec::Part(pose(0.0, 2.0)));
    bad.push(ToExec::Part(pose(f64::NAN, 1.0)));
    bad.push(ToExec::Garment(pose(0.0, 0.0)));
    let n_bad = bad.len() as u64;
    // Good ones between them are taken.
    robot_end.send(ToExec::Wrench(wrench(1.0))).unwrap();
    robot_end
        .send(ToExec::Gripper(gripper(
            ["gripper", "holding", "slipping"],
            1.0,
        )))
        .unwrap();
    robot_end.send(ToExec::Part(pose(0.5, 1.0))).unwrap();
    for m in bad {
        robot_end.send(m).unwrap();
    }
    robot_end.send(ToExec::JointState(good)).unwrap();
    // The control thread is alive: it takes the good joint state and commands the tick.
    let end = Instant::now() + WAIT;
    let stats = loop {
        let s = lr.stats();
        if s.ticks == 2 && s.bad_messages == n_bad {
            break s;
        }
        assert!(Instant::now() < end, "{s:?} (expected {n_bad} refused)");
        std::thread::sleep(Duration::from_millis(5));
    };
    let mut torques = 0;
    while let Some(m) = robot_end.recv(Duration::from_millis(50)).unwrap() {
        if let ToRobot::Torque(t) = m {
            assert_eq!(t.data.len(), 7);
            assert!(t.data.iter().all(|v| v.is_finite()));
            torques += 1;
        }
    }
    assert_eq!(torques, 2, "one command per good joint state");
    let obs = lr.observe();
    assert!((obs.t - 0.002).abs() < 1e-9 && obs.wrist_force.x == 1.0);
    assert!(obs.arm.q.iter().all(|v| v.is_finite()));
    let end = lr.shutdown();
    assert_eq!(end.bad_messages, n_bad);
    assert_eq!(end.ticks, stats.ticks);
}

#[test]
fn the_robot_refuses_bad_commands_and_counts_them() {
    let world = tandem_exec::system::scenario_world(&tandem_exec::system::Scenario::default(), 7)
        .expect("the world");
    let (mut exec_end, mut robot_end) = memory_pair();
    let torque = |v: Vec<f64>| ToRobot::Torque(Float64MultiArray::vector("joints", v));
    let word = |w: &str| ToRobot::Gripper(StringMsg { data: w.into() });
    let mut nan = vec![0.0; 7];
    nan[3] = f64::NAN;
    let mut inf = vec![0.0; 7];
    inf[0] = f64::INFINITY;
    let refused = [
        torque(vec![0.0; 3]),
        torque(vec![0.0; 8]),
        torque(Vec::new()),
        torque(nan),
        torque(inf),
        word("wiggle"),
        word(""),
        word("OPEN"),
    ];
    let n = refused.len() as u64;
    for m in refused {
        exec_end.send(m).unwrap();
    }
    // Good ones are taken (no refusal).
    exec_end.send(torque(vec![0.5; 7])).unwrap();
    exec_end.send(word(" open ")).unwrap();
    exec_end.send(word("close")).unwrap();
    let status = Status {
        state: "finished".into(),
        reason: Some("the test".into()),
        ..Status::default()
    };
    exec_end
        .send(ToRobot::Status(StringMsg {
            data: serde_json::to_string(&status).unwrap(),
        }))
        .unwrap();
    let opts = SimNodeOptions {
        max_time: 1.0,
        ..SimNodeOptions::default()
    };
    let mut log = EpisodeLog::memory();
    let out = run_sim_node(
        world,
        &mut robot_end,
        &RosConfig::default(),
        &opts,
        &mut log,
        &NEVER,
    )
    .expect("the robot node runs");
    assert_eq!(out.refused, n, "{out:?}");
    assert!(out.ended_by.contains("the test"), "{}", out.ended_by);
}

#[test]
fn an_executive_that_keeps_missing_its_deadline_halts_the_robot() {
    use tandem_exec::robot::RobotError;
    use tandem_ros::exec_node::{OVERRUN_LATE, OVERRUN_WINDOW};
    let robot = Robot::panda();
    let cfg = config(1.0, 1e6);
    let (mut lr, mut robot_end) = start(&robot, &cfg, Duration::from_micros(200));
    // The executive takes 3 ms from observing to commanding, at 1 ms ticks: each of its commands
    // is for a tick long gone.
    let exec = std::thread::spawn(move || {
        let end = Instant::now() + WAIT;
        let err = loop {
            assert!(Instant::now() < end, "no halt within {WAIT:?}");
            let _ = lr.observe();
            std::thread::sleep(Duration::from_millis(3));
            if let Err(e) = lr.step(&Vector7::zeros(), GripperCommand::Keep) {
                break e;
            }
        };
        (err, lr.shutdown())
    });
    // The robot: a joint state every millisecond, its commands drained, until the executive
    // has its answer.
    let t0 = Instant::now();
    let mut k = 0;
    while !exec.is_finished() && t0.elapsed() < WAIT + Duration::from_secs(1) {
        k += 1;
        let _ = robot_end.send(ToExec::JointState(joint_state(
            &robot,
            0.001 + k as f64 * 1e-3,
        )));
        while let Ok(Some(_)) = robot_end.recv(Duration::ZERO) {}
        std::thread::sleep(Duration::from_millis(1));
    }
    let (err, stats) = exec.join().expect("the executive thread");
    match err {
        RobotError::Overrun { late, of } => {
            assert!(late >= OVERRUN_LATE, "{late}");
            assert_eq!(of, OVERRUN_WINDOW);
        }
        e => panic!("expected an overrun, got {e}"),
    }
    assert!(stats.late >= u64::from(OVERRUN_LATE), "{stats:?}");
    // Not one late command was sent: the robot got the hold on every tick it was late for.
    assert_eq!(stats.commanded + stats.held, stats.ticks, "{stats:?}");
}
