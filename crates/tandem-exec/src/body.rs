//! The shipped [`Body`]: the simulated world of `tandem-sim`, driven by the learned primitives.
//!
//! A motion runs its primitive like this (1 kHz control loop):
//! 1. the task frames now — robot base, the perceived foot, the shoe where it is at the start — and
//!    the speed's duration factor go into the primitive's TP-HSMM, which returns the product
//!    Gaussians of its states for these frames and the state sequence with the durations scaled
//!    (`crate::skills`);
//! 2. the receding-horizon LQT [`Tracker`] of `tandem-control` tracks them; every
//!    `REFRAME_TICKS` ticks (50 Hz) the perceived foot frame is compared with the one the targets
//!    were built for and, if it moved (> 4 mm or 0.03 rad), the product Gaussians are recomputed and
//!    handed to the tracker (feed-forward-only re-solve when only the means changed);
//! 3. the command goes through the [`SpeedLimiter`] (bounds tighter near the foot, from the perceived
//!    distance) and the low level ([`crate::lowlevel`]: operational-space control on the robot's
//!    *nominal* model with a disturbance observer; the world's plant differs from it), which
//!    sends joint torques;
//! 4. the monitors check every tick; a trip makes the arm hold (the OSC decelerates it to the held
//!    pose) for `STOP_HOLD` seconds and ends the motion.
//!
//! Grasp closes the gripper when the arm has settled at the grasp pose; release opens it first.

use crate::abstraction::{Abstractor, Cues, Predicates, Thresholds};
use crate::dispatch::{Primitive, Schema};
use crate::executive::{Body, MotionReport};
use crate::log::{EpisodeLog, Record};
use crate::lowlevel::LowLevel;
use crate::monitor::{MonitorConfig, MonitorInput, Monitors};
use crate::robot::{Evaluation, Robot, RobotError, RobotInfo, SimRobot, Tap};
use crate::skills::PrimitiveLibrary;
use crate::speech::Speaker;
use crate::trace::{Trace, TraceSample};
use crate::user::Speed;
use nalgebra::Vector3;
use tandem_control::{
    CartesianState, LimiterConfig, PoseTarget, SpeedLimiter, Tracker, TrackerConfig, Twist, Vector7,
};
use tandem_sim::geom::{angle_between, point_segment_distance};
use tandem_sim::world::{
    ArmCommand, Command, GripperCommand, GripperState, Observation, Utterance, World,
};
use tandem_sim::{FramePose, Pose};

/// Ticks between checks of the foot frame (50 Hz at 1 kHz).
pub const REFRAME_TICKS: u64 = 20;
/// Centre of the reachable workspace: the Panda's shoulder (joint 2 axis), base frame, metres.
/// The body uses its robot's ([`tandem_control::Robot::shoulder`]); this is the Panda's.
pub const SHOULDER: [f64; 3] = [0.0, 0.0, 0.333];
/// Targets farther than this from the shoulder are pulled back onto this sphere (metres): beyond
/// it the arm is nearly stretched, close to the elbow singularity, where small end-effector speeds
/// need large joint speeds and braking is slow. The Panda's; the body uses its robot's
/// ([`tandem_control::Robot::reach`], scaled by the arm's length).
pub const REACH: f64 = 0.70;

/// Reach allowed for grasping the shoe (metres from the shoulder): a grasp happens at the stand
/// or at the user's hand, with the arm slow and settling, so it may go closer to the Panda's
/// limit (0.855 m) than [`REACH`]; a stand placed 0.70-0.75 m away is otherwise never grasped
/// (the servo stops short of the handle and every retry fails the same way).
pub const GRASP_REACH: f64 = 0.76;

/// Pulls every target position back into the reachable workspace (see [`REACH`]).
pub fn clamp_to_workspace(targets: &mut [PoseTarget]) {
    clamp_to_reach(targets, REACH);
}

/// Pulls every target position back onto the sphere of radius `reach` (metres) around the
/// Panda's shoulder.
pub fn clamp_to_reach(targets: &mut [PoseTarget], reach: f64) {
    clamp_around(targets, &Vector3::from(SHOULDER), reach);
}

/// Pulls every target position back onto the sphere of radius `reach` (metres) around `c` (a
/// robot's shoulder).
pub fn clamp_around(targets: &mut [PoseTarget], c: &Vector3<f64>, reach: f64) {
    let c = *c;
    for t in targets {
        let d = t.position - c;
        let n = d.norm();
        if n > reach {
            t.position = c + d * (reach / n);
        }
    }
}

/// Unit vector from `p` to its closest point on the foot segment (toe to heel, `length` metres
/// along the foot's -x axis from the toe tip); `None` closer than 5 mm.
fn towards_foot(foot: &Pose, length: f64, p: &Vector3<f64>) -> Option<Vector3<f64>> {
    let toe = foot.translation.vector;
    let heel = toe - foot.rotation * Vector3::x() * length;
    let axis = toe - heel;
    let s = ((p - heel).dot(&axis) / axis.norm_squared()).clamp(0.0, 1.0);
    let r = heel + axis * s - p;
    let d = r.norm();
    (d >= 0.005).then(|| r / d)
}

/// Perceived distance to the foot beyond which nothing can touch the tool (the wrist sensor is
/// tared there), metres.
pub const FREE_DISTANCE: f64 = 0.15;
/// The same while holding the shoe (whose weight is estimated there): the shoe's length farther.
pub const HELD_FREE_DISTANCE: f64 = 0.40;

/// Speed of the yield (on top of the foot's own velocity) when the contact force rises, m/s.
pub const YIELD_SPEED: f64 = 0.15;
/// Acceleration bound of the yield, m/s^2 (a retreat from the person; the Panda allows 13).
pub const YIELD_ACCEL: f64 = 8.0;
/// Speed bound of the yield, m/s: below the speed monitor's trip (0.9 x 0.40 m/s near the foot),
/// so that a yield never crosses the near-foot speed bound (which limits the full speed).
pub const YIELD_V_MAX: f64 = 0.22;
/// Contact force (fraction of the force bound) from which a *rising* force makes the arm yield.
pub const YIELD_FORCE_FRACTION: f64 = 0.4;
/// Rate of rise of the contact force (N/s) that, above [`YIELD_FORCE_FRACTION`], makes the arm
/// yield: the foot pushes into the shoe at more than ~3 cm/s (k_contact = 600 N/m).
pub const YIELD_FORCE_RATE: f64 = 20.0;

/// Contact force (N, sensed) above which a tracked motion stops pushing into the contact.
pub const FORCE_SOFT: f64 = 8.0;
/// Admittance of a tracked motion in contact: yield velocity per newton above [`FORCE_SOFT`],
/// m/s per N.
pub const FORCE_ADMITTANCE: f64 = 0.02;
/// Contact moment (N m, sensed, about the tool point) above which a tracked motion stops turning
/// into it.
pub const MOMENT_SOFT: f64 = 0.5;
/// Angular admittance: yield angular velocity per N m above [`MOMENT_SOFT`], rad/s per N m.
pub const MOMENT_ADMITTANCE: f64 = 1.0;
/// Admittance of the yield ([`RobotBody::back_off`]): velocity along the sensed force, m/s per N.
pub const YIELD_ADMITTANCE: f64 = 0.015;

/// Power and force limiting of a tracked command (in the spirit of ISO/TS 15066): with the
/// sensed contact force `f` (N, base frame, the push of the person on the tool) above
/// [`FORCE_SOFT`], the command's velocity and acceleration lose their component into the contact
/// (along −f), and along f the arm is servoed (gain 30 /s, at most 10 m/s²) to an admittance
/// velocity of [`FORCE_ADMITTANCE`] per newton above it, at most [`YIELD_V_MAX`]: the arm gives way
/// instead of pressing harder, at a bounded speed. The sensed moment `moment` (N m) does the same
/// for the orientation above [`MOMENT_SOFT`] ([`MOMENT_ADMITTANCE`], at most 1 rad/s). Below them
/// the command is unchanged; `velocity` and `omega` are the end effector's.
pub fn limit_contact_force(
    mut cmd: tandem_control::CartesianCommand,
    f: &Vector3<f64>,
    moment: &Vector3<f64>,
    velocity: &Vector3<f64>,
    omega: &Vector3<f64>,
) -> tandem_control::CartesianCommand {
    struct Yield {
        soft: f64,
        admittance: f64,
        v_max: f64,
        a_max: f64,
    }
    fn give_way(
        v: &mut Vector3<f64>,
        a: &mut Vector3<f64>,
        w: &Vector3<f64>,
        now: &Vector3<f64>,
        y: &Yield,
    ) {
        let m = w.norm();
        if m <= y.soft || !m.is_finite() {
            return;
        }
        let n = w / m;
        let into = v.dot(&n);
        if into < 0.0 {
            *v -= n * into;
        }
        let into = a.dot(&n);
        if into < 0.0 {
            *a -= n * into;
        }
        let v_yield = (y.admittance * (m - y.soft)).min(y.v_max);
        *v += n * v_yield;
        *a += n * (30.0 * (v_yield - now.dot(&n))).clamp(-y.a_max, y.a_max);
    }
    let lin = Yield {
        soft: FORCE_SOFT,
        admittance: FORCE_ADMITTANCE,
        v_max: YIELD_V_MAX,
        a_max: 10.0,
    };
    give_way(
        &mut cmd.twist.linear,
        &mut cmd.accel.linear,
        f,
        velocity,
        &lin,
    );
    let ang = Yield {
        soft: MOMENT_SOFT,
        admittance: MOMENT_ADMITTANCE,
        v_max: 1.0,
        a_max: 20.0,
    };
    give_way(
        &mut cmd.twist.angular,
        &mut cmd.accel.angular,
        moment,
        omega,
        &ang,
    );
    cmd
}

/// A held shoe pressing harder than this fraction of the force bound is released.
pub const RELEASE_FORCE_FRACTION: f64 = 0.85;

/// Joint damping of the emergency brake, N m s / rad (clipped per joint around the gravity
/// torque at the torque limits).
pub const BRAKE_DAMPING: f64 = 30.0;
/// Gain of the Cartesian brake (deceleration per unit speed), 1/s.
pub const BRAKE_CARTESIAN_GAIN: f64 = 40.0;
/// Largest deceleration of the Cartesian brake, m/s².
pub const BRAKE_CARTESIAN_ACCEL: f64 = 10.0;
/// The brake also engages when a joint exceeds this fraction of its velocity limit.
pub const BRAKE_JOINT_SPEED: f64 = 0.8;
/// The engaged brake is released when the speed has come down to this fraction of the bound that
/// engaged it.
pub const BRAKE_RELEASE: f64 = 0.6;
/// The brake stays engaged at least this long (s), so that it and the OSC do not take turns.
pub const BRAKE_MIN_ENGAGED: f64 = 0.05;
/// The foot frame must move this far (metres) before the targets are recomputed.
pub const RETARGET_SHIFT: f64 = 0.005;
/// ... and turn this far (radians) before the precisions (hence the LQT gains) are recomputed.
pub const RETARGET_TURN: f64 = 0.1;
/// Hold time after a monitor trip, seconds.
pub const STOP_HOLD: f64 = 0.3;

/// The limiter's bounds used by the executive: near the foot (d <= 0.25 m) at most 0.33 m/s, far
/// (d >= 0.55 m) 0.5 m/s, so that the monitor (trips at 0.36 m/s within 0.2 m) and the safety bound
/// (0.40 m/s) are not reached by a tracked motion, even when the foot comes towards the arm.
pub fn limiter_config(dt: f64) -> LimiterConfig {
    LimiterConfig {
        v_max_far: 0.5,
        v_max_near: 0.33,
        a_max_far: 4.0,
        a_max_near: 3.0,
        d_near: 0.25,
        d_far: 0.55,
        dt,
        ..LimiterConfig::default()
    }
}

/// The monitor bounds used by the executive (see [`MonitorConfig`]): speed bound 0.40 m/s within
/// 0.20 m of the foot, force bound 30 N.
pub fn monitor_config() -> MonitorConfig {
    MonitorConfig {
        ee_speed_bound: 0.40,
        force_bound: 30.0,
        ..MonitorConfig::default()
    }
}

/// Foot perception bookkeeping: last measurement, filtered pose, velocity, time unseen, home pose.
///
/// The velocity is the least-squares slope of the last `VEL_WINDOW` camera positions (200 ms at
/// 100 Hz): with 2 mm measurement noise a plain finite difference would be ~0.3 m/s of noise, the
/// slope over the window ~0.01 m/s per axis.
#[derive(Clone, Debug, Default)]
struct FootTrack {
    last: Option<(Pose, f64)>,
    /// Low-pass filtered pose (per capture: 0.8 old + 0.2 new; ~50 ms at 100 Hz), for the frames.
    filtered: Option<Pose>,
    window: std::collections::VecDeque<(f64, Vector3<f64>)>,
    speed: f64,
    /// Least-squares velocity over the window, m/s (zero with fewer than 5 samples).
    vel: Vector3<f64>,
    home: Option<Pose>,
    unseen_since: Option<f64>,
}

/// Camera samples in the velocity window.
const VEL_WINDOW: usize = 20;

impl FootTrack {
    /// Updates from an observation; returns seconds unseen.
    fn update(&mut self, obs: &Observation) -> f64 {
        match obs.foot {
            Some(m) => {
                self.unseen_since = None;
                let new = self.last.is_none_or(|(_, st)| m.stamp > st + 1e-9);
                if new {
                    if self.window.len() == VEL_WINDOW {
                        self.window.pop_front();
                    }
                    // A gap (drop-out) restarts the window.
                    if self.window.back().is_some_and(|&(t, _)| m.stamp - t > 0.1) {
                        self.window.clear();
                    }
                    self.window.push_back((m.stamp, m.pose.translation.vector));
                    self.vel = self.slope_velocity();
                    self.speed = self.vel.norm();
                    self.last = Some((m.pose, m.stamp));
                    self.filtered = Some(match self.filtered {
                        Some(f) => {
                            let p = f.translation.vector * 0.8 + m.pose.translation.vector * 0.2;
                            let q = f.rotation.slerp(&m.pose.rotation, 0.2);
                            tandem_sim::geom::pose(p, q)
                        }
                        None => m.pose,
                    });
                    if self.home.is_none() {
                        self.home = Some(m.pose);
                    }
                }
                0.0
            }
            None => {
                let since = *self.unseen_since.get_or_insert(obs.t);
                obs.t - since
            }
        }
    }

    /// The least-squares velocity over the window (0 with fewer than 5 samples).
    fn slope_velocity(&self) -> Vector3<f64> {
        let n = self.window.len();
        if n < 5 {
            return Vector3::zeros();
        }
        let tm = self.window.iter().map(|w| w.0).sum::<f64>() / n as f64;
        let pm = self.window.iter().map(|w| w.1).sum::<Vector3<f64>>() / n as f64;
        let (mut stt, mut stp) = (0.0, Vector3::zeros());
        for (t, p) in &self.window {
            stt += (t - tm) * (t - tm);
            stp += (p - pm) * (t - tm);
        }
        if stt > 0.0 {
            stp / stt
        } else {
            Vector3::zeros()
        }
    }

    fn pose(&self) -> Option<Pose> {
        self.last.map(|(p, _)| p)
    }

    fn filtered(&self) -> Option<Pose> {
        self.filtered
    }
}

/// The simulated body.
pub struct RobotBody<'a> {
    /// The robot.
    robot: Box<dyn Robot + 'a>,
    /// What the body knows of the robot and the task beforehand.
    info: RobotInfo,
    /// Why the robot can no longer be driven, once it cannot.
    halted: Option<RobotError>,
    /// A recorder of the control loop, if one is attached.
    tap: Option<Box<dyn Tap + 'a>>,
    lib: &'a PrimitiveLibrary,
    abstractor: Abstractor,
    foot: FootTrack,
    last_shoe: Option<Pose>,
    last_depth: f64,
    tracker: Tracker,
    limiter: SpeedLimiter,
    monitors: Monitors,
    speaker: Speaker,
    trace: Option<Trace>,
    next_sample: f64,
    releases: u32,
    current_seq: Vec<usize>,
    brakes: u64,
    braking: bool,
    /// When the brake last engaged (s).
    brake_engaged_at: f64,
    shoe_stamp: Option<f64>,
    backing_off: bool,
    /// Measured contact force of the previous tick, N, and its low-passed rate of change, N/s.
    last_force: f64,
    force_rate: f64,
    low: LowLevel,
}

/// Errors building the body.
#[derive(Debug, thiserror::Error)]
pub enum BodyError {
    /// The controller configuration was rejected.
    #[error("controller: {0}")]
    Control(#[from] tandem_control::ControlError),
}

impl<'a> RobotBody<'a> {
    /// A body for the in-process simulation `world` using the primitives of `lib`; `trace`
    /// records a report trace.
    pub fn new(
        world: World,
        lib: &'a PrimitiveLibrary,
        speaker: Speaker,
        trace: bool,
    ) -> Result<Self, BodyError> {
        RobotBody::with_robot(
            Box::new(SimRobot::new(world, monitor_config())),
            lib,
            speaker,
            trace,
        )
    }

    /// A body for `robot` using the primitives of `lib`; `trace` records a report trace (with
    /// the evaluator's ground truth where the robot has one, else the perceived foot).
    pub fn with_robot(
        robot: Box<dyn Robot + 'a>,
        lib: &'a PrimitiveLibrary,
        speaker: Speaker,
        trace: bool,
    ) -> Result<Self, BodyError> {
        let info = robot.info().clone();
        let dt = info.dt;
        // The LQT feedback is the controller: the OSC only realises the (limited) acceleration,
        // F = Lambda a*, so the limiter's speed bounds hold (OscGains::acceleration_only), on the
        // robot's nominal model, with the disturbance observer making up for the rest.
        let mut low = LowLevel::new(info.robot.clone(), dt, &robot.observe())?;
        // The task's nominal shoe (the plant's differs), until the wrist sensor has weighed it.
        low.set_payload_prior(info.payload_prior);
        let tracker = Tracker::new(TrackerConfig {
            dt: lib.dt(),
            tick_dt: dt,
            horizon: 100,
            replan_period: REFRAME_TICKS as usize,
            ..TrackerConfig::default()
        })?;
        let limiter = SpeedLimiter::new(limiter_config(dt))?;
        let mut b = RobotBody {
            robot,
            info,
            halted: None,
            tap: None,
            lib,
            abstractor: Abstractor::new(Thresholds::default()),
            foot: FootTrack::default(),
            last_shoe: None,
            last_depth: 0.0,
            tracker,
            limiter,
            monitors: Monitors {
                cfg: monitor_config(),
            },
            speaker,
            trace: trace.then(Trace::default),
            next_sample: 0.0,
            releases: 0,
            current_seq: Vec::new(),
            brakes: 0,
            braking: false,
            brake_engaged_at: 0.0,
            shoe_stamp: None,
            backing_off: false,
            last_force: 0.0,
            force_rate: 0.0,
            low,
        };
        // Look before acting: let the camera deliver its first measurements (latency 30 ms).
        let mut scratch = EpisodeLog::memory();
        b.hold_here();
        b.run_for(0.1, GripperCommand::Keep, &mut scratch);
        Ok(b)
    }

    /// Attaches a recorder of the control loop (a rosbag2 bag).
    pub fn set_tap(&mut self, tap: Box<dyn Tap + 'a>) {
        self.tap = Some(tap);
    }

    /// The recorded trace (if enabled).
    pub fn take_trace(&mut self) -> Option<Trace> {
        self.trace.take()
    }

    /// The shoe pose as the robot believes it: the held shoe from the gripper pose, else the
    /// camera's last measurement.
    fn shoe_estimate(&mut self, obs: &Observation) -> Option<Pose> {
        let g = &self.info.shoe;
        if obs.holding {
            self.last_shoe = Some(g.shoe_for_ee(&obs.ee_pose));
            self.shoe_stamp = None;
        } else if let Some(m) = obs.shoe
            && self.shoe_stamp.is_none_or(|s| m.stamp > s + 1e-9)
        {
            // Low-pass filter over new camera captures (0.8 old + 0.2 new), restarted when the shoe
            // jumped (picked up, pulled off: more than 3 cm).
            let prev = self
                .last_shoe
                .filter(|p| (p.translation.vector - m.pose.translation.vector).norm() < 0.03);
            self.last_shoe = Some(match (prev, self.shoe_stamp) {
                (Some(f), Some(_)) => tandem_sim::geom::pose(
                    f.translation.vector * 0.8 + m.pose.translation.vector * 0.2,
                    f.rotation.slerp(&m.pose.rotation, 0.2),
                ),
                _ => m.pose,
            });
            self.shoe_stamp = Some(m.stamp);
        }
        self.last_shoe
    }

    /// Whether the held shoe presses on the foot so that the arm, holding still (stopped or
    /// waiting), must yield: the measured force is above `force_trip_fraction` of the bound, or
    /// above [`YIELD_FORCE_FRACTION`] of it and rising faster than [`YIELD_FORCE_RATE`] (the user
    /// moves the foot into the still shoe: yielding early keeps the force under the bound although
    /// the foot may move at 0.4 m/s). During a motion the force monitor of [`Monitors`] applies.
    fn must_yield(&self, obs: &Observation) -> Option<f64> {
        let c = &self.monitors.cfg;
        let f = self.low.contact();
        let trip = f > c.force_trip_fraction * c.force_bound
            || (f > YIELD_FORCE_FRACTION * c.force_bound && self.force_rate > YIELD_FORCE_RATE);
        (obs.holding && trip).then_some(YIELD_FORCE_FRACTION * c.force_bound)
    }

    /// Distance from the gripper (and the held shoe) to the perceived foot, metres.
    fn perceived_dist(&self, obs: &Observation) -> f64 {
        let Some(fp) = self.foot.pose() else {
            return f64::INFINITY;
        };
        let g = &self.info.shoe;
        let toe = fp.translation.vector;
        let heel = toe - fp.rotation * Vector3::x() * g.length;
        let mut d = point_segment_distance(&obs.ee_pose.translation.vector, &toe, &heel);
        if obs.holding {
            let s = g.shoe_for_ee(&obs.ee_pose);
            d = d
                .min(point_segment_distance(&g.heel_opening(&s), &toe, &heel))
                .min(point_segment_distance(&s.translation.vector, &toe, &heel));
        }
        d
    }

    fn cues(&mut self, obs: &Observation, unseen: f64) -> Cues {
        let g = self.info.shoe;
        let shoe = self.shoe_estimate(obs);
        let foot = self.foot.pose();
        let foot_dist_home = match (foot, self.foot.home) {
            (Some(f), Some(h)) => (f.translation.vector - h.translation.vector).norm(),
            _ => f64::INFINITY,
        };
        let shoe_to_entry = match (shoe, foot) {
            (Some(s), Some(f)) => {
                let e = g.entry_shoe_pose(&f);
                let d = (s.translation.vector - e.translation.vector).norm();
                // An orientation error counts like a position error (8 cm per radian).
                let d_entry = d + 0.08 * angle_between(&s.rotation, &e.rotation);
                // A shoe already partly on the foot, aligned with it, is "at the foot" too: the
                // insertion continues from there (an approach would drag it sideways).
                let ins = g.insertion(&s, &f);
                let partly_on =
                    ins.depth > 0.0 && ins.depth < 0.95 && ins.lateral < 0.02 && ins.angle < 0.2;
                if partly_on { d_entry.min(0.0) } else { d_entry }
            }
            _ => f64::INFINITY,
        };
        // Insertion depth from the perceived foot and the believed shoe pose; a shoe that is not
        // around the foot (laterally off, misaligned, or beyond the toes) counts as depth 0.
        if let (Some(s), Some(f)) = (shoe, foot) {
            let ins = g.insertion(&s, &f);
            self.last_depth = if ins.lateral < 0.02 && ins.angle < 0.3 && ins.axial > -0.05 {
                ins.depth
            } else {
                0.0
            };
        }
        let gripper_to_shoe = if obs.holding {
            0.0
        } else {
            match shoe {
                Some(s) => {
                    (g.ee_for_shoe(&s).translation.vector - obs.ee_pose.translation.vector).norm()
                }
                None => f64::INFINITY,
            }
        };
        Cues {
            foot_unseen_for: unseen,
            foot_dist_home,
            foot_speed: self.foot.speed,
            holding: obs.holding,
            gripper_to_shoe,
            shoe_to_entry,
            fit_depth: self.last_depth,
            gripper_open: matches!(obs.gripper, GripperState::Open | GripperState::Opening),
        }
    }

    /// The emergency brake (1 kHz safety layer under the limiter), given the observation the
    /// next command was computed from: joint-damping torques while it is engaged, else `None`.
    ///
    /// It engages when the arm moves faster than the monitor's trip speed near the foot (or than
    /// 0.6 m/s anywhere) - which a limited command cannot cause, but a stretched or near-singular
    /// arm can - or when a joint exceeds [`BRAKE_JOINT_SPEED`] of its velocity limit (a
    /// near-singular wrist spinning up while the end effector barely turns: at the limit the motor
    /// clamps the joint speed, the operational-space model no longer holds and the end effector
    /// goes where the command does not say). It is latched with hysteresis and released below
    /// [`BRAKE_RELEASE`] of what engaged it, and not before [`BRAKE_MIN_ENGAGED`]: a brake released
    /// at once would alternate with the tracker tick by tick and hold the speed at the bound
    /// instead of bringing it down. While engaged its torques replace every command, yields
    /// included (they resume after it). Per
    /// joint, the damping torque is clipped around the gravity torque at the torque limits (never
    /// the gravity compensation itself: a clipped shoulder would let the arm fall).
    fn brake(&mut self, pre: &Observation) -> Option<Vector7> {
        let v = pre.ee_vel.norm();
        let near = self.perceived_dist(pre) < self.monitors.cfg.near_radius + 0.05;
        let v_trip = self.monitors.cfg.trip_fraction * self.monitors.cfg.ee_speed_bound;
        let dq = pre.arm.dq;
        let lim = self.low.robot().limits;
        let joint_ratio = (0..self.low.robot().dof())
            .map(|i| dq[i].abs() / lim.dq_max[i])
            .fold(0.0, f64::max);
        let engage = (near && v > v_trip) || v > 0.6 || joint_ratio > BRAKE_JOINT_SPEED;
        // Released on speed and only after BRAKE_MIN_ENGAGED: released as soon as the speed fell,
        // the brake and the OSC took turns every 20-40 ms on Baxter's stretched arm (joint speeds
        // swinging by ±1 rad/s), and the end effector peaked at 0.46 m/s near the foot.
        let release = (v < BRAKE_RELEASE * v_trip || (!near && v < BRAKE_RELEASE * 0.6))
            && joint_ratio < BRAKE_RELEASE * BRAKE_JOINT_SPEED
            && pre.t - self.brake_engaged_at >= BRAKE_MIN_ENGAGED;
        if engage && !self.braking {
            self.brake_engaged_at = pre.t;
        }
        self.braking = engage || (self.braking && !release);
        if !self.braking {
            return None;
        }
        self.brakes += 1;
        // Decelerate the end effector itself (operational space, on the model with the
        // observer's compensation), so that its speed falls monotonically: damping every joint
        // slows them unequally and, on a stretched arm, let the end-effector speed rise by 15 %
        // before it fell (measured); and it let an arm whose gravity model is off sag. A joint
        // spinning up (a near-singular wrist) is damped on top, that joint alone.
        let mut a = -pre.ee_vel * BRAKE_CARTESIAN_GAIN;
        if a.norm() > BRAKE_CARTESIAN_ACCEL {
            a *= BRAKE_CARTESIAN_ACCEL / a.norm();
        }
        let mut w = -pre.ee_omega * BRAKE_CARTESIAN_GAIN;
        if w.norm() > 4.0 * BRAKE_CARTESIAN_ACCEL {
            w *= 4.0 * BRAKE_CARTESIAN_ACCEL / w.norm();
        }
        let cmd = tandem_control::CartesianCommand {
            pose: pre.ee_pose,
            twist: Twist::default(),
            accel: Twist::new(a, w),
        };
        let mut tau = self.low.torque(&pre.arm, &cmd);
        for i in 0..self.low.robot().dof() {
            if dq[i].abs() > BRAKE_RELEASE * BRAKE_JOINT_SPEED * lim.dq_max[i] {
                let t = tau[i] - BRAKE_DAMPING * dq[i];
                tau[i] = t.clamp(-lim.tau_max[i], lim.tau_max[i]);
            }
        }
        Some(tau)
    }

    /// One world tick under `cmd` (computed from the observation `pre`), through the emergency
    /// brake, with safety bookkeeping, user events and the trace. Returns the new observation.
    fn tick(
        &mut self,
        pre: &Observation,
        cmd: &Command,
        log: &mut EpisodeLog,
        prim: Option<(Primitive, f64)>,
    ) -> Observation {
        // The last layer against the person's own pull: a held shoe that presses harder than
        // RELEASE_FORCE_FRACTION of the bound is let go (the foot jerked out of it, twisting it,
        // faster than the arm can follow); the planner then sees the shoe released.
        let mut gripper = cmd.gripper;
        let f_release = RELEASE_FORCE_FRACTION * self.monitors.cfg.force_bound;
        if pre.holding && self.low.contact() > f_release {
            gripper = GripperCommand::Open;
            self.releases += 1;
            log.push(
                pre.t,
                Record::MonitorTrip {
                    monitor: "safety_release".into(),
                    value: self.low.contact(),
                    bound: f_release,
                    detail: format!(
                        "contact force {:.1} N (> {f_release:.1} N) on the held shoe: released",
                        self.low.contact()
                    ),
                    action: "release".into(),
                },
            );
        }
        // Everything the world receives is joint torques: the brake's, or the low level's for
        // the (limited) Cartesian command.
        let arm = match self.brake(pre) {
            Some(tau) => tau,
            None => match cmd.arm {
                ArmCommand::Cartesian(c) => self.low.torque(&pre.arm, &c),
                ArmCommand::Torques(tau) => tau,
                ArmCommand::Hold => self.low.torque(
                    &pre.arm,
                    &tandem_control::CartesianCommand::hold(pre.ee_pose),
                ),
            },
        };
        self.low.sent(&arm);
        if self.halted.is_none()
            && let Err(e) = self.robot.step(&arm, gripper)
        {
            log.push(
                pre.t,
                Record::MonitorTrip {
                    monitor: "robot_link".into(),
                    value: 0.0,
                    bound: 0.0,
                    detail: e.to_string(),
                    action: "stop".into(),
                },
            );
            self.halted = Some(e);
        }
        let cfg = self.monitors.cfg;
        let o = self.robot.observe();
        if let Some(tap) = &mut self.tap {
            tap.tick(&o, &arm, gripper);
        }
        // Free: nothing can touch the tool or what it holds (far from the perceived foot and not at
        // the shoe). The distance is measured to the held shoe's frame and opening, but the shoe is
        // a body: seen on the UR5, its sole resting on the foot at 0.16 m was taken for 1.8 kg of
        // payload, and the wrong weight then read as a 14 N contact that the arm yielded to.
        let free = self.perceived_dist(&o)
            > if o.holding {
                HELD_FREE_DISTANCE
            } else {
                FREE_DISTANCE
            };
        self.low.sense(&o, free);
        let force = self.low.contact();
        let rate = (force - self.last_force) / self.info.dt;
        // Low-pass over ~10 ms (the force sensor's noise is 0.2 N per tick).
        self.force_rate += 0.1 * (rate - self.force_rate);
        self.last_force = force;
        // The evaluator's side (simulation only): ground-truth safety and the world's events.
        let truth = self.robot.truth().map(|t| {
            t.log_tick(log);
            (t.foot_pose(), t.safety_record())
        });
        let obs = o;
        let hsmm_state = prim.and_then(|_| self.lib_state());
        if self.trace.is_some() && obs.t >= self.next_sample {
            self.next_sample = obs.t + Trace::PERIOD;
            // Without an evaluator (a real robot) the trace shows what was perceived.
            let (fp, ee_speed, dist) = match truth {
                Some((fp, rec)) => (fp, rec.ee_speed, rec.dist_to_foot),
                None => (
                    self.foot.pose().unwrap_or(self.info.foot_rest),
                    obs.ee_vel.norm(),
                    self.perceived_dist(&obs),
                ),
            };
            let speed_bound = if dist < cfg.near_radius {
                cfg.ee_speed_bound
            } else {
                self.limiter.bounds_at(dist).v_max
            };
            let rel =
                fp.inverse_transform_point(&nalgebra::Point3::from(obs.ee_pose.translation.vector));
            let Some(tr) = &mut self.trace else {
                return obs;
            };
            tr.samples.push(TraceSample {
                t: obs.t,
                ee: obs.ee_pose.translation.vector.into(),
                ee_in_foot: rel.coords.into(),
                foot: fp.translation.vector.into(),
                foot_seen: obs.foot.is_some(),
                primitive: prim.map(|p| p.0),
                hsmm_state,
                ee_speed,
                speed_bound,
                duration_factor: prim.map(|p| p.1),
            });
        }
        obs
    }

    fn lib_state(&self) -> Option<usize> {
        if !self.tracker.has_plan() {
            return None;
        }
        self.current_seq
            .get(
                self.tracker
                    .step()
                    .min(self.current_seq.len().saturating_sub(1)),
            )
            .copied()
    }

    /// Makes the tracker hold the current pose (zero velocity): used to stop and to wait.
    fn hold_here(&mut self) {
        let o = self.robot.observe();
        let mut t = PoseTarget::at_pose(&o.ee_pose, 1e4, 1e3);
        for i in 6..9 {
            t.lambda[(i, i)] = 1e2;
        }
        self.current_seq.clear();
        let _ = self.tracker.set_plan(&[t], &[0]);
        self.limiter.reset();
    }

    /// Yields to a contact force: the arm moves with the perceived foot's velocity (so the foot
    /// no longer pushes into the shoe) plus [`YIELD_SPEED`] along the foot's x axis (sliding the
    /// shoe out, towards the toes), until the force is below a fifth of the bound and the shoe has
    /// slid `dist` metres out relative to the foot (or the force has stayed low for 0.2 s), at most
    /// 2 s; then holds for [`STOP_HOLD`].
    ///
    /// It runs at most at [`YIELD_V_MAX`] (within the near-foot speed bound) and, being a retreat
    /// from the person, at a higher acceleration than tracked motions ([`YIELD_ACCEL`]),
    /// velocity-servoed (gain 30 /s) through the OSC, with the velocity component towards the foot
    /// removed and the outward component dropped at the workspace boundary ([`REACH`]).
    fn back_off(&mut self, dist: f64, log: &mut EpisodeLog) {
        self.backing_off = true;
        let o = self.robot.observe();
        let dir = self
            .foot
            .pose()
            .map(|f| f.rotation * Vector3::x())
            .unwrap_or_else(Vector3::x);
        let g = self.info.shoe;
        let rel0 = self
            .foot
            .pose()
            .map(|f| g.insertion(&g.shoe_for_ee(&o.ee_pose), &f).axial);
        let (t0, mut low_since) = (o.t, None::<f64>);
        let (c, reach) = (self.low.robot().shoulder(), self.low.robot().reach());
        let f_low = 0.2 * self.monitors.cfg.force_bound;
        loop {
            let o = self.robot.observe();
            self.foot.update(&o);
            // Slide out along the foot, move with it, and give way to the push (admittance).
            let mut v_des =
                self.foot.vel + dir * YIELD_SPEED + self.low.contact_force() * YIELD_ADMITTANCE;
            // Never towards the foot: drop a component along the direction to it.
            if let Some(u) = self
                .foot
                .pose()
                .and_then(|fp| towards_foot(&fp, g.length, &o.ee_pose.translation.vector))
            {
                let towards = v_des.dot(&u);
                if towards > 0.0 {
                    v_des -= u * towards;
                }
            }
            let radial = o.ee_pose.translation.vector - c;
            if radial.norm() > reach {
                let ur = radial / radial.norm();
                let out = v_des.dot(&ur);
                if out > 0.0 {
                    v_des -= ur * out;
                }
            }
            if v_des.norm() > YIELD_V_MAX {
                v_des *= YIELD_V_MAX / v_des.norm();
            }
            let mut a = (v_des - o.ee_vel) * 30.0;
            if a.norm() > YIELD_ACCEL {
                a *= YIELD_ACCEL / a.norm();
            }
            let mut w = -o.ee_omega * 20.0;
            if w.norm() > 6.0 {
                w *= 6.0 / w.norm();
            }
            let cmd = tandem_control::CartesianCommand {
                pose: o.ee_pose,
                twist: Twist::new(v_des, Vector3::zeros()),
                accel: Twist::new(a, w),
            };
            let o = self.tick(&o, &Command::cartesian(cmd), log, None);
            if self.halted.is_some() {
                break;
            }
            let out = match (rel0, self.foot.pose()) {
                (Some(r0), Some(f)) => g.insertion(&g.shoe_for_ee(&o.ee_pose), &f).axial - r0,
                _ => (o.t - t0) * YIELD_SPEED,
            };
            if self.low.contact() < f_low {
                low_since.get_or_insert(o.t);
            } else {
                low_since = None;
            }
            // Done when the shoe has slid out far enough, or the force has stayed low for 0.2 s,
            // and the force is low now; at most 2 s (a shoe still pressed then is left to the
            // monitors and the planner).
            let low_long = low_since.is_some_and(|s| o.t - s > 0.2);
            if ((out >= dist || low_long) && self.low.contact() < f_low)
                || o.t - t0 > 2.0
                || !o.holding
            {
                break;
            }
        }
        self.hold_here();
        self.run_for(STOP_HOLD, GripperCommand::Keep, log);
        self.backing_off = false;
    }

    /// Fine alignment before closing the gripper: the learned primitive brings the gripper to the
    /// shoe; this servo (at most 1.5 s, LQT on a single target) corrects the last centimetres
    /// towards the grasp pose of the *perceived* (filtered) shoe, since a TP-HSMM learned from a
    /// few demonstrations at the stand extrapolates imperfectly to a shoe held elsewhere.
    fn align_for_grasp(&mut self, log: &mut EpisodeLog) {
        let obs = self.robot.observe();
        let Some(shoe) = self.shoe_estimate(&obs) else {
            return;
        };
        let g = self.info.shoe;
        let reach = self.low.robot().grasp_reach();
        self.align_to(&g.ee_for_shoe(&shoe), reach, log);
    }

    /// Fine alignment at the end of the approach, for the same reason as
    /// [`RobotBody::align_for_grasp`]: the servo brings the held shoe to the entry pose of the
    /// perceived (filtered) foot; a shoe the learned approach left with its rim on the toes is
    /// backed out to the entry (the contact limiting keeps it from pressing on the way).
    fn align_for_insertion(&mut self, log: &mut EpisodeLog) {
        let obs = self.robot.observe();
        let Some(foot) = self.foot.filtered() else {
            return;
        };
        if !obs.holding {
            return;
        }
        let g = self.info.shoe;
        let reach = self.low.robot().reach();
        self.align_to(&g.ee_for_shoe(&g.entry_shoe_pose(&foot)), reach, log);
    }

    /// The servo of the fine alignments: LQT on the single end-effector target `goal`, at most
    /// 1.5 s, until within 4 mm and slower than 2 cm/s; nothing if the target is out of `reach` or
    /// more than 8 cm away (misperceived).
    fn align_to(&mut self, goal: &Pose, reach: f64, log: &mut EpisodeLog) {
        let obs = self.robot.observe();
        let target = *goal;
        let mut t = [PoseTarget::at_pose(&target, 1e4, 1e3)];
        for i in 6..9 {
            t[0].lambda[(i, i)] = 1e2;
        }
        clamp_around(&mut t, &self.low.robot().shoulder(), reach);
        // A shoe out of reach (or misperceived far away) is not servoed to.
        if (t[0].position - target.translation.vector).norm() > 1e-9
            || (target.translation.vector - obs.ee_pose.translation.vector).norm() > 0.08
        {
            return;
        }
        self.current_seq.clear();
        let _ = self.tracker.set_plan(&t, &[0]);
        let t_end = obs.t + 1.5;
        loop {
            let o = self.tracked_tick(GripperCommand::Keep, log, None);
            if self.halted.is_some() {
                break;
            }
            self.foot.update(&o);
            let err = (o.ee_pose.translation.vector - target.translation.vector).norm();
            if (err < 0.004 && o.ee_vel.norm() < 0.02) || o.t > t_end {
                break;
            }
        }
    }

    /// The tracker's command for the state in `obs`, through the limiter (bounds from the
    /// perceived distance to the foot); returns the limited command and that distance.
    fn tracked_command(&mut self, obs: &Observation) -> (tandem_control::CartesianCommand, f64) {
        let state = CartesianState {
            pose: obs.ee_pose,
            twist: Twist::new(obs.ee_vel, obs.ee_omega),
        };
        let cmd = self.tracker.tick(&state);
        let dist = self.perceived_dist(obs);
        let limited = self.limiter.limit(&cmd, &state.twist, dist).command;
        let (f, m) = (self.low.contact_force(), self.low.contact_moment());
        (
            limit_contact_force(limited, &f, &m, &obs.ee_vel, &obs.ee_omega),
            dist,
        )
    }

    /// One tick following the tracker's current plan through the limiter.
    fn tracked_tick(
        &mut self,
        gripper: GripperCommand,
        log: &mut EpisodeLog,
        prim: Option<(Primitive, f64)>,
    ) -> Observation {
        let obs = self.robot.observe();
        let (cmd, _) = self.tracked_command(&obs);
        self.tick(
            &obs,
            &Command::cartesian(cmd).with_gripper(gripper),
            log,
            prim,
        )
    }

    /// Ticks for `seconds` following the current plan (a hold after [`RobotBody::hold_here`]).
    fn run_for(&mut self, seconds: f64, gripper: GripperCommand, log: &mut EpisodeLog) {
        let n = (seconds / self.info.dt).ceil() as u64;
        for _ in 0..n {
            if self.halted.is_some() {
                return;
            }
            let obs = self.tracked_tick(gripper, log, None);
            self.foot.update(&obs);
            // A held shoe pressed by the foot (the user moving it into the shoe while the arm
            // holds) makes the arm yield, as during a motion.
            if self.yield_if_pressed(&obs, log, "hold", "holding") {
                return;
            }
        }
    }

    /// While the arm holds or waits (not during a motion, where the monitors watch, nor during
    /// a yield): if [`RobotBody::must_yield`], logs the force trip and yields by sliding the shoe
    /// back out ([`RobotBody::back_off`]). `action` names what was interrupted in the log,
    /// `during` in the trip's text. Returns whether it yielded.
    fn yield_if_pressed(
        &mut self,
        obs: &Observation,
        log: &mut EpisodeLog,
        action: &str,
        during: &str,
    ) -> bool {
        if self.backing_off {
            return false;
        }
        let Some(f_trip) = self.must_yield(obs) else {
            return false;
        };
        log.push(
            obs.t,
            Record::MonitorTrip {
                monitor: "safety_force".into(),
                value: self.low.contact(),
                bound: f_trip,
                detail: format!(
                    "contact force {:.1} N (> {f_trip:.1} N) while {during}",
                    self.low.contact()
                ),
                action: action.into(),
            },
        );
        self.back_off(0.06, log);
        true
    }

    /// The task frames now: robot base, perceived foot (or its last pose), the shoe where it is.
    fn frames(&mut self, obs: &Observation) -> [FramePose; 3] {
        let foot = self.foot.filtered().unwrap_or(self.info.foot_rest);
        let shoe = self.shoe_estimate(obs).unwrap_or(self.info.shoe_stand);
        [
            FramePose::from_pose(&Pose::identity()),
            FramePose::from_pose(&foot),
            FramePose::from_pose(&shoe),
        ]
    }

    /// Runs one primitive; returns a trip if a monitor stopped it.
    fn run_primitive(
        &mut self,
        prim: Primitive,
        speed: Speed,
        log: &mut EpisodeLog,
        action: &str,
    ) -> Result<Option<crate::monitor::Trip>, String> {
        let dt = self.info.dt;
        let factor = speed.duration_factor();
        let r = self.low.robot();
        let (shoulder, reach) = if prim == Primitive::GraspShoe {
            (r.shoulder(), r.grasp_reach())
        } else {
            (r.shoulder(), r.reach())
        };
        let obs = self.robot.observe();
        let mut frames = self.frames(&obs);
        let mut targets = self
            .lib
            .targets_at(prim, &frames, factor)
            .map_err(|e| format!("reproducing {}: {e}", prim.name()))?;
        clamp_around(&mut targets, &shoulder, reach);
        let mut current = targets.clone();
        let mut lambda_q = frames[1].q;
        let seq = self
            .lib
            .sequence(prim, factor)
            .map_err(|e| format!("state sequence of {}: {e}", prim.name()))?;
        self.current_seq = seq.clone();
        self.tracker
            .set_plan(&targets, &seq)
            .map_err(|e| format!("tracker rejected the plan of {}: {e}", prim.name()))?;
        if let Some(tap) = &mut self.tap {
            tap.primitive(obs.t, prim.name(), &targets, &seq);
        }
        self.limiter.reset();
        let plan_time = seq.len() as f64 * self.lib.dt();
        let t0 = self.robot.time();
        let t_end = t0 + plan_time + 2.0;
        let goal = seq.last().and_then(|&k| targets.get(k)).map(|t| t.position);
        let expect_holding = matches!(prim, Primitive::ApproachFoot | Primitive::InsertFoot);
        let foot_relevant = matches!(prim, Primitive::ApproachFoot | Primitive::InsertFoot);
        let mut k: u64 = 0;
        let mut obs = obs;
        // The tracked path every QUALITY_STRIDE demonstration steps, for the motion-quality record.
        let stride = ((self.lib.dt() / dt).round() as u64).max(1) * QUALITY_STRIDE as u64;
        let mut path: Vec<Vec<f64>> = Vec::new();
        loop {
            if k.is_multiple_of(stride) {
                let hint = seq
                    .get((path.len() * QUALITY_STRIDE).min(seq.len().saturating_sub(1)))
                    .and_then(|&i| targets.get(i))
                    .map(|t| t.orientation);
                path.push(path_sample(&obs, hint));
            }
            let unseen = self.foot.update(&obs);
            if k.is_multiple_of(REFRAME_TICKS) && k > 0 {
                let fresh = self.frames(&obs);
                // The foot frame (index 1) is the one that moves; the shoe frame is a start frame.
                let turned = angle_between(&fresh[1].q, &lambda_q) > RETARGET_TURN;
                let moved = (fresh[1].b - frames[1].b).norm() > RETARGET_SHIFT
                    || angle_between(&fresh[1].q, &frames[1].q) > 0.03;
                if moved {
                    frames[1] = fresh[1];
                    if let Ok(mut t) = self.lib.targets_at(prim, &frames, factor) {
                        clamp_around(&mut t, &shoulder, reach);
                        if turned {
                            // The frame turned: the precisions change, the gains are redone.
                            lambda_q = fresh[1].q;
                        } else {
                            // Small turn: keep the precisions, so the tracker's re-solve is a
                            // feed-forward pass only (the gains depend on the precisions alone).
                            for (n, o) in t.iter_mut().zip(&current) {
                                n.lambda = o.lambda;
                            }
                        }
                        if self.tracker.update_targets(&t).is_ok() {
                            if let Some(tap) = &mut self.tap {
                                tap.primitive(obs.t, prim.name(), &t, &seq);
                            }
                            current = t;
                        }
                    }
                }
            }
            let (cmd, dist) = self.tracked_command(&obs);
            let mi = MonitorInput {
                foot_unseen_for: unseen,
                foot_speed: self.foot.speed,
                expect_holding,
                gripper_to_shoe: if obs.holding && !obs.slipping {
                    0.0
                } else if obs.holding {
                    1.0
                } else {
                    f64::INFINITY
                },
                ee_speed: obs.ee_vel.norm(),
                dist_to_foot: dist,
                force: self.low.contact(),
                foot_relevant,
            };
            // During the insertion a fast-rising force (the foot moving into the shoe) trips the
            // force monitor at half the bound already: the moving arm needs longer to yield.
            let c = &self.monitors.cfg;
            let early = (prim == Primitive::InsertFoot
                && obs.holding
                && self.low.contact() > 0.5 * c.force_bound
                && self.force_rate > 2.0 * YIELD_FORCE_RATE)
                .then_some(crate::monitor::Trip {
                    kind: crate::monitor::MonitorKind::SafetyForce,
                    value: self.low.contact(),
                    bound: 0.5 * c.force_bound,
                });
            if let Some(trip) = early.or_else(|| self.monitors.check(&mi)) {
                log.push(
                    obs.t,
                    Record::MonitorTrip {
                        monitor: trip.kind.name().to_string(),
                        value: trip.value,
                        bound: trip.bound,
                        detail: trip.describe(),
                        action: action.to_string(),
                    },
                );
                use crate::monitor::MonitorKind;
                if matches!(trip.kind, MonitorKind::SafetyForce | MonitorKind::ShoeSlip)
                    && obs.holding
                {
                    // Yield: slide the shoe 6 cm back out along the foot axis, then hold.
                    self.back_off(0.06, log);
                } else {
                    self.hold_here();
                    self.run_for(STOP_HOLD, GripperCommand::Keep, log);
                }
                self.log_quality(prim, speed, &frames, &path, log, action);
                return Ok(Some(trip));
            }
            obs = self.tick(&obs, &Command::cartesian(cmd), log, Some((prim, factor)));
            if let Some(e) = &self.halted {
                return Err(e.to_string());
            }
            k += 1;
            if self.tracker.plan_finished() {
                let settled = goal
                    .is_none_or(|g| (obs.ee_pose.translation.vector - g).norm() < 0.006)
                    && obs.ee_vel.norm() < 0.03;
                if settled || obs.t > t_end {
                    break;
                }
            }
            let _ = dt;
        }
        self.log_quality(prim, speed, &frames, &path, log, action);
        Ok(None)
    }

    /// Logs how well the tracked path fits the primitive's HSMM ([`Record::MotionQuality`]);
    /// nothing when it cannot be scored (too short, or no state explains it).
    fn log_quality(
        &self,
        prim: Primitive,
        speed: Speed,
        frames: &[FramePose; 3],
        path: &[Vec<f64>],
        log: &mut EpisodeLog,
        action: &str,
    ) {
        if path.len() < 2 {
            return;
        }
        // Durations in the coarser steps of the path.
        let factor = speed.duration_factor() / QUALITY_STRIDE as f64;
        if let Ok(ll) = self.lib.path_loglik(prim, frames, factor, path) {
            let per_step = ll / path.len() as f64;
            if per_step.is_finite() {
                log.push(
                    self.robot.time(),
                    Record::MotionQuality {
                        action: format!("{action} {}", speed.name()),
                        speed: speed.name().to_string(),
                        primitive: prim.name().to_string(),
                        steps: path.len(),
                        loglik_per_step: per_step,
                    },
                );
            }
        }
    }
}

/// The motion-quality record scores the tracked path every this many demonstration steps, with
/// the HSMM's durations divided by it (a quarter of the cost of every step, the forward variable's
/// durations support a quarter as long: 1.9 % of an episode's time instead of 6.3 %, by perf).
pub const QUALITY_STRIDE: usize = 4;

/// One sample `[x; v; q]` of the end effector from the encoders (the demonstrations' features),
/// the quaternion on the hemisphere of `hint` (the target orientation) when one is given.
fn path_sample(obs: &Observation, hint: Option<nalgebra::UnitQuaternion<f64>>) -> Vec<f64> {
    let (x, v) = (obs.ee_pose.translation.vector, obs.ee_vel);
    let mut q = *obs.ee_pose.rotation.quaternion();
    if hint.is_some_and(|h| h.quaternion().dot(&q) < 0.0) {
        q = -q;
    }
    vec![x.x, x.y, x.z, v.x, v.y, v.z, q.w, q.i, q.j, q.k]
}

impl Body for RobotBody<'_> {
    fn now(&self) -> f64 {
        self.robot.time()
    }

    fn observe(&mut self) -> Predicates {
        let obs = self.robot.observe();
        let unseen = self.foot.update(&obs);
        let c = self.cues(&obs, unseen);
        self.abstractor.update(&c)
    }

    fn run_motion(
        &mut self,
        schema: Schema,
        speed: Speed,
        primitives: &[Primitive],
        log: &mut EpisodeLog,
    ) -> MotionReport {
        let move_time = self.info.gripper_move_time + 0.05;
        let mut report = MotionReport::default();
        for &p in primitives {
            if let Some(e) = &self.halted {
                report.fault = Some(e.to_string());
                return report;
            }
            if p == Primitive::ReleaseShoe {
                self.hold_here();
                self.run_for(move_time, GripperCommand::Open, log);
                if self.robot.observe().gripper != GripperState::Open {
                    report.fault = Some("the gripper does not open (stuck)".into());
                    return report;
                }
            }
            if p == Primitive::GraspShoe && self.robot.observe().gripper != GripperState::Open {
                // Open first (a failed grasp leaves it closed on nothing).
                self.hold_here();
                self.run_for(move_time, GripperCommand::Open, log);
                if self.robot.observe().gripper != GripperState::Open {
                    report.fault = Some("the gripper does not open (stuck)".into());
                    return report;
                }
            }
            match self.run_primitive(p, speed, log, schema.name()) {
                Ok(Some(trip)) => {
                    report.trip = Some(trip);
                    return report;
                }
                Ok(None) => {}
                Err(e) => {
                    report.fault = Some(e);
                    return report;
                }
            }
            if p == Primitive::ApproachFoot {
                self.align_for_insertion(log);
            }
            if p == Primitive::GraspShoe {
                self.align_for_grasp(log);
                // Keep tracking the grasp target while the fingers close.
                let releases = self.releases;
                self.run_for(move_time, GripperCommand::Close, log);
                self.run_for(0.05, GripperCommand::Keep, log);
                // Open after closing is a stuck gripper unless the safety release opened it.
                if self.robot.observe().gripper == GripperState::Open && self.releases == releases {
                    report.fault = Some("the gripper does not close (stuck)".into());
                    return report;
                }
            }
        }
        if let Some(e) = &self.halted {
            report.fault = Some(e.to_string());
        }
        report
    }

    fn wait_until(
        &mut self,
        max_wait: f64,
        confirm: f64,
        done: &dyn Fn(&Predicates) -> bool,
        log: &mut EpisodeLog,
    ) -> Predicates {
        let dt = self.info.dt;
        let t_end = self.robot.time() + max_wait;
        let mut ok_since: Option<f64> = None;
        let mut p = self.abstractor.current();
        self.hold_here();
        let mut k = 0u64;
        while self.robot.time() < t_end && self.halted.is_none() {
            let obs = self.tracked_tick(GripperCommand::Keep, log, None);
            let unseen = self.foot.update(&obs);
            k += 1;
            // The force monitor also watches while the arm waits holding the shoe at the foot
            // (a fidgeting foot pushes into the held shoe): yield by sliding the shoe back out.
            if self.yield_if_pressed(&obs, log, "wait", "waiting") {
                self.hold_here();
            }
            // Abstract at 100 Hz (the camera rate).
            if k.is_multiple_of(10) {
                let c = self.cues(&obs, unseen);
                p = self.abstractor.update(&c);
                if done(&p) {
                    let s = *ok_since.get_or_insert(obs.t);
                    if obs.t - s >= confirm - 1e-9 {
                        break;
                    }
                } else {
                    ok_since = None;
                }
            }
        }
        let _ = dt;
        p
    }

    fn utter(&mut self, schema: Schema, text: &str) -> bool {
        let u = match schema {
            Schema::AskBringFoot => Utterance::AskBringFoot,
            Schema::AskHoldStill => Utterance::AskHoldStill,
            _ => Utterance::Inform {
                text: text.to_string(),
            },
        };
        self.robot.say(&u);
        self.speaker.say(text)
    }

    fn heard(&mut self) -> Vec<tandem_sim::UserRemark> {
        self.robot.heard().into_iter().map(|(_, r)| r).collect()
    }

    fn halted(&self) -> Option<String> {
        self.halted.as_ref().map(|e| e.to_string())
    }

    fn evaluation(&mut self) -> Option<Evaluation> {
        self.robot.truth().map(|t| t.evaluation())
    }
}
