//! The speed guard of the executive's control thread ([`tandem_ros::exec_node`]): an executive
//! that accelerates the arm near the perceived foot is braked by the control thread itself
//! before the end effector reaches the safety bound (0.40 m/s), whatever the executive sends.
//!
//! The test plays the robot in lockstep over the in-memory link: a Panda (the nominal model,
//! integrated at 1 kHz) publishes its joint states and a foot pose at the camera's rate, and
//! applies the torques it receives; a thread plays an executive that accelerates the base joint
//! at a constant rate (the end effector gains about 2 m/s per second). With the guard's distance
//! set to 0 (only its bound anywhere, 0.6 m/s, is left) or with no foot ever perceived, the same
//! run passes the bound near the foot, so the test can fail.
//!
//! `cargo test -p tandem-ros --test guard -- --nocapture` prints the peak speeds.

use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};
use tandem_control::{ArmModel, ArmSim, Osc, Robot, Vector7};
use tandem_exec::robot::{Robot as _, RobotInfo};
use tandem_ros::bridge::joint_names;
use tandem_ros::config::RosConfig;
use tandem_ros::exec_node::{LinkRobot, LoopStats};
use tandem_ros::link::{RobotLink, ToExec, ToRobot, memory_pair};
use tandem_ros::msg::{Header, JointState, Point, Pose, PoseStamped, Quaternion};
use tandem_sim::world::GripperCommand;

static NEVER: AtomicBool = AtomicBool::new(false);

const WAIT: Duration = Duration::from_secs(5);
/// Ticks of the run (1 ms each).
const TICKS: usize = 700;
/// The executive's base-joint acceleration, rad/s².
const ACCEL: f64 = 4.0;

struct Run {
    /// Largest end-effector speed within 0.20 m of the foot (the evaluator's bound's zone), m/s.
    max_speed_near: f64,
    stats: LoopStats,
}

fn run(guard_distance: f64, part_seen: bool) -> Run {
    let robot = Robot::panda();
    let n = robot.dof();
    let mut cfg = RosConfig::default();
    cfg.watchdog.joint_states_ms = 60_000.0;
    cfg.watchdog.wrench_ms = 60_000.0;
    cfg.limits.guard_distance = guard_distance;
    let info = RobotInfo::nominal(robot.clone(), &tandem_sim::WorldConfig::default());
    let garment = info.garment;
    let mut arm = ArmSim::new(robot.clone(), robot.home, 1e-3).expect("the arm");
    // The foot lies where the gripper starts, along the base's x axis (toe at the gripper).
    let ee0 = arm.kinematics().pose;
    let part = tandem_sim::Pose::from_parts(ee0.translation, nalgebra::UnitQuaternion::identity());
    let joint_state = |arm: &ArmSim, t: f64| JointState {
        header: Header::at(t, "base_link"),
        name: joint_names(&robot),
        position: arm.state.q.as_slice()[..n].to_vec(),
        velocity: arm.state.dq.as_slice()[..n].to_vec(),
        effort: vec![0.0; n],
    };
    let part_msg = |t: f64| PoseStamped {
        header: Header::at(t, "base_link"),
        pose: Pose {
            position: Point {
                x: part.translation.x,
                y: part.translation.y,
                z: part.translation.z,
            },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
        },
    };
    let (exec_end, mut robot_end) = memory_pair();
    if part_seen {
        robot_end.send(ToExec::Part(part_msg(0.001))).unwrap();
    }
    robot_end
        .send(ToExec::JointState(joint_state(&arm, 0.001)))
        .unwrap();
    let mut lr = LinkRobot::start(Box::new(exec_end), info, &cfg, WAIT, &NEVER)
        .expect("the link robot starts");
    let model_robot = robot.clone();
    let exec = std::thread::spawn(move || {
        let mut model = ArmModel::new(model_robot);
        for _ in 0..TICKS {
            let obs = lr.observe();
            let k = model.kinematics(&obs.arm.q, &obs.arm.dq);
            let mut ddq = Vector7::zeros();
            ddq[0] = ACCEL;
            let tau = k.nle + k.mass * ddq;
            if lr.step(&tau, GripperCommand::Keep).is_err() {
                break;
            }
        }
        let stats = lr.stats();
        lr.shutdown();
        stats
    });
    let mut max_speed_near = 0.0f64;
    for k in 0..TICKS {
        let end = Instant::now() + WAIT;
        let tau = loop {
            assert!(Instant::now() < end, "no torque command within {WAIT:?}");
            if let Some(ToRobot::Torque(m)) = robot_end.recv(Duration::from_millis(10)).unwrap() {
                break m.data;
            }
        };
        let mut t = Vector7::zeros();
        t.as_mut_slice()[..n].copy_from_slice(&tau);
        arm.step(&t);
        let kin = arm.kinematics();
        let v = Osc::twist(&kin, &arm.state.dq).linear.norm();
        let d = tandem_exec::body::dist_to_part(&garment, &part, &kin.pose, false);
        if d < 0.20 {
            max_speed_near = max_speed_near.max(v);
        }
        let time = 0.002 + k as f64 * 1e-3;
        if part_seen && k % 33 == 0 {
            robot_end.send(ToExec::Part(part_msg(time))).unwrap();
        }
        robot_end
            .send(ToExec::JointState(joint_state(&arm, time)))
            .unwrap();
    }
    let stats = exec.join().expect("the executive thread");
    eprintln!(
        "guard distance {guard_distance} m, foot seen {part_seen}: {max_speed_near:.4} m/s at most near the foot; {stats:?}"
    );
    Run {
        max_speed_near,
        stats,
    }
}

#[test]
fn an_executive_accelerating_near_the_part_is_braked_below_the_bound() {
    let guarded = run(RosConfig::default().limits.guard_distance, true);
    let s = guarded.stats;
    // The executive keeps accelerating: the guard brakes, releases, and brakes again; each
    // time for at least its 50 ms latch (but the last, cut by the end of the run).
    assert!(s.guard_engaged >= 2, "{s:?}");
    assert!(s.guarded >= 50 * (s.guard_engaged - 1), "{s:?}");
    assert!(s.guarded < TICKS as u64 / 2, "the guard released: {s:?}");
    assert!(
        guarded.max_speed_near < 0.40,
        "guarded: {:.3} m/s near the foot ({s:?})",
        guarded.max_speed_near
    );
    // The guard engages at its speed, and brakes within a tick or two.
    assert!(
        guarded.max_speed_near < RosConfig::default().limits.guard_speed + 0.01,
        "{:.3} m/s",
        guarded.max_speed_near
    );
}

#[test]
fn without_the_guard_the_same_executive_passes_the_bound() {
    for (distance, seen) in [
        (0.0, true),
        (RosConfig::default().limits.guard_distance, false),
    ] {
        let free = run(distance, seen);
        assert!(
            free.max_speed_near > 0.40,
            "the run must pass the bound near the foot without the guard's bound there: {:.3} \
             m/s (distance {distance}, foot seen {seen})",
            free.max_speed_near
        );
        // The bound anywhere still holds.
        assert!(
            free.max_speed_near < tandem_ros::exec_node::GUARD_FAR_SPEED + 0.02,
            "{:.3} m/s",
            free.max_speed_near
        );
    }
}
