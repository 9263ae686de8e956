//! The shipped [`Body`]: a [`Robot`] (the simulated world in process, or an arm behind ROS 2),
//! driven by the learned primitives.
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
//!
//! The jobs live apart: `estimation` (the perceived foot and shoe, the abstraction's cues),
//! `safety` (workspace clamps, contact-force limiting, the brake, the yield trigger, the
//! limiter's and monitors' bounds), `primitive` (the task frames, the primitive runner, motion
//! quality); this module holds the body itself (its loops, holds, yields, the [`Body`] interface)
//! and narration is [`crate::narrate`]'s.

use crate::abstraction::{Abstractor, Predicates};
use crate::dispatch::Primitive;
use crate::executive::{Body, MotionReport};
use crate::log::{EpisodeLog, Record};
use crate::lowlevel::LowLevel;
use crate::monitor::{MonitorConfig, MonitorInput, Monitors};
use crate::robot::{Evaluation, Robot, RobotError, RobotInfo, SimRobot, Tap};
use crate::skills::PrimitiveLibrary;
use crate::speech::Speaker;
use crate::task::{GripperStep, MotionStep, Request, Signal, TaskPackage};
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

mod estimation;
mod primitive;
mod safety;

use estimation::{Cues, PartTrack};
pub use primitive::QUALITY_STRIDE;
pub use safety::*;

/// Ticks between checks of the foot frame (50 Hz at 1 kHz).
pub const REFRAME_TICKS: u64 = 20;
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
    /// The task package's signals, in its order (the abstraction's input).
    signals: Vec<Signal>,
    /// Metres per radian of orientation error in the entry distance (the package's).
    entry_angle_weight: f64,
    /// The package's frames and what provides them.
    frames: Vec<(String, crate::task::FrameSource)>,
    part: PartTrack,
    last_garment: Option<Pose>,
    /// The garment's pose the last time the gripper held it (from the gripper).
    last_held: Option<Pose>,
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
    garment_stamp: Option<f64>,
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
    /// The task package asks for a frame this body cannot provide.
    #[error(transparent)]
    Task(#[from] crate::task::TaskError),
}

impl<'a> RobotBody<'a> {
    /// A body for the in-process simulation `world` using the primitives of `lib`, the
    /// signals, predicates and monitor bounds of `task`; `trace` records a report trace.
    pub fn new(
        world: World,
        lib: &'a PrimitiveLibrary,
        speaker: Speaker,
        trace: bool,
        task: &TaskPackage,
    ) -> Result<Self, BodyError> {
        RobotBody::with_robot(
            Box::new(SimRobot::for_task(world, task)),
            lib,
            speaker,
            trace,
            task,
        )
    }

    /// A body for `robot` using the primitives of `lib`; `trace` records a report trace (with
    /// the evaluator's ground truth where the robot has one, else the perceived foot).
    pub fn with_robot(
        robot: Box<dyn Robot + 'a>,
        lib: &'a PrimitiveLibrary,
        speaker: Speaker,
        trace: bool,
        task: &TaskPackage,
    ) -> Result<Self, BodyError> {
        task.check_sim_frames()?;
        let info = robot.info().clone();
        let dt = info.dt;
        let camera_period = info.camera_period;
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
            abstractor: Abstractor::new(&task.predicates),
            signals: task.signals.iter().map(|(_, s)| s.clone()).collect(),
            frames: task
                .frames
                .iter()
                .map(|f| (f.name.clone(), f.source.clone()))
                .collect(),
            entry_angle_weight: task
                .signals
                .iter()
                .find_map(|(_, s)| match s {
                    Signal::EntryDistance { angle_weight, .. } => Some(*angle_weight),
                    _ => None,
                })
                .unwrap_or(0.0),
            part: PartTrack::new(camera_period, task.speed_window().unwrap_or(0.2)),
            last_garment: None,
            last_held: None,
            last_depth: 0.0,
            tracker,
            limiter,
            monitors: Monitors { cfg: task.monitors },
            speaker,
            trace: trace.then(Trace::default),
            next_sample: 0.0,
            releases: 0,
            current_seq: Vec::new(),
            brakes: 0,
            braking: false,
            brake_engaged_at: 0.0,
            garment_stamp: None,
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
                        "contact force {:.1} N (> {f_release:.1} N) on the held garment: released",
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
        let stepped = if self.halted.is_none() {
            self.robot.step(&arm, gripper)
        } else {
            Ok(())
        };
        // What the arm got: the boundary's hold or limits may have replaced the command.
        let applied = match stepped {
            Ok(()) => self.robot.applied(),
            Err(_) => None,
        };
        if let Some(a) = &applied {
            self.low.sent(a);
        }
        if let Err(e) = stepped {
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
            tap.tick(&o, &applied.unwrap_or(arm), gripper);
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
            (t.part_pose(), t.safety_record())
        });
        let obs = o;
        let hsmm_state = prim.and_then(|_| self.lib_state());
        if self.trace.is_some() && obs.t >= self.next_sample {
            self.next_sample = obs.t + Trace::PERIOD;
            // Without an evaluator (a real robot) the trace shows what was perceived.
            let (fp, ee_speed, dist) = match truth {
                Some((fp, rec)) => (fp, rec.ee_speed, rec.dist_to_part),
                None => (
                    self.part.pose().unwrap_or(self.info.part_rest),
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
                ee_in_part: rel.coords.into(),
                part: fp.translation.vector.into(),
                part_seen: obs.part.is_some(),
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
            .part
            .pose()
            .map(|f| f.rotation * Vector3::x())
            .unwrap_or_else(Vector3::x);
        let g = self.info.garment;
        let rel0 = self
            .part
            .pose()
            .map(|f| g.insertion(&g.garment_for_ee(&o.ee_pose), &f).axial);
        let (t0, mut low_since) = (o.t, None::<f64>);
        let (c, reach) = (self.low.robot().shoulder(), self.low.robot().reach());
        let f_low = 0.2 * self.monitors.cfg.force_bound;
        loop {
            let o = self.robot.observe();
            self.part.update(&o);
            // Slide out along the foot, move with it, and give way to the push (admittance).
            let mut v_des =
                self.part.vel + dir * YIELD_SPEED + self.low.contact_force() * YIELD_ADMITTANCE;
            // Never towards the foot: drop a component along the direction to it.
            if let Some(u) = self
                .part
                .pose()
                .and_then(|fp| towards_part(&fp, g.length, &o.ee_pose.translation.vector))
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
            let out = match (rel0, self.part.pose()) {
                (Some(r0), Some(f)) => g.insertion(&g.garment_for_ee(&o.ee_pose), &f).axial - r0,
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
        let Some(garment) = self.garment_estimate(&obs) else {
            return;
        };
        let g = self.info.garment;
        let reach = self.low.robot().grasp_reach();
        self.align_to(&g.ee_for_garment(&garment), reach, log);
    }

    /// Fine alignment at the end of the approach, for the same reason as
    /// [`RobotBody::align_for_grasp`]: the servo brings the held shoe to the entry pose of the
    /// perceived (filtered) foot; a shoe the learned approach left with its rim on the toes is
    /// backed out to the entry (the contact limiting keeps it from pressing on the way).
    fn align_for_insertion(&mut self, log: &mut EpisodeLog) {
        let obs = self.robot.observe();
        let Some(part) = self.part.filtered() else {
            return;
        };
        if !obs.holding {
            return;
        }
        let g = self.info.garment;
        let reach = self.low.robot().reach();
        self.align_to(&g.ee_for_garment(&g.entry_garment_pose(&part)), reach, log);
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
            self.part.update(&o);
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
            self.part.update(&obs);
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
}

impl RobotBody<'_> {
    /// One gripper or alignment step of a motion; `Err` is a fault (a stuck gripper).
    fn gripper_step(
        &mut self,
        g: GripperStep,
        move_time: f64,
        log: &mut EpisodeLog,
    ) -> Result<(), String> {
        match g {
            GripperStep::OpenIfClosed if self.robot.observe().gripper == GripperState::Open => {}
            GripperStep::Open | GripperStep::OpenIfClosed => {
                // (A failed grasp leaves it closed on nothing.)
                self.hold_here();
                self.run_for(move_time, GripperCommand::Open, log);
                if self.robot.observe().gripper != GripperState::Open {
                    return Err("the gripper does not open (stuck)".into());
                }
            }
            GripperStep::Close => {
                // Keep tracking the grasp target while the fingers close.
                let releases = self.releases;
                self.run_for(move_time, GripperCommand::Close, log);
                self.run_for(0.05, GripperCommand::Keep, log);
                // Open after closing is a stuck gripper unless the safety release opened it.
                if self.robot.observe().gripper == GripperState::Open && self.releases == releases {
                    return Err("the gripper does not close (stuck)".into());
                }
            }
            GripperStep::AlignToGrasp => self.align_for_grasp(log),
            GripperStep::AlignToEntry => self.align_for_insertion(log),
        }
        Ok(())
    }

    /// The package's signals from the perceived cues, in the package's order.
    fn signal_values(&self, c: &Cues) -> Vec<f64> {
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        self.signals
            .iter()
            .map(|s| match s {
                Signal::Unseen { .. } => c.part_unseen_for,
                Signal::FromRest { .. } => c.part_dist_home,
                Signal::Speed { .. } => c.part_speed,
                Signal::Gripper(crate::task::GripperSignal::Holding) => b(c.holding),
                Signal::Gripper(crate::task::GripperSignal::Open) => b(c.gripper_open),
                Signal::GraspDistance { .. } => c.gripper_to_garment,
                Signal::EntryDistance { .. } => c.garment_to_entry,
                Signal::Insertion { .. } => c.insertion_depth,
                Signal::Distance { a, b } => match (self.frame_pose(a, c), self.frame_pose(b, c)) {
                    (Some(p), Some(q)) => (p.translation.vector - q.translation.vector).norm(),
                    _ => f64::INFINITY,
                },
                Signal::Angle { a, b } => match (self.frame_pose(a, c), self.frame_pose(b, c)) {
                    (Some(p), Some(q)) => angle_between(&p.rotation, &q.rotation),
                    _ => f64::INFINITY,
                },
                Signal::InBox {
                    frame,
                    of,
                    min,
                    max,
                } => match (self.frame_pose(frame, c), self.frame_pose(of, c)) {
                    (Some(p), Some(q)) => {
                        let r = q.inverse_transform_point(&p.translation.vector.into());
                        b((0..3).all(|k| r[k] >= min[k] && r[k] <= max[k]))
                    }
                    _ => 0.0,
                },
                Signal::Force => c.force,
            })
            .collect()
    }

    /// The pose of a package frame from the cues (`None`: not perceived yet).
    fn frame_pose(&self, name: &str, c: &Cues) -> Option<Pose> {
        match self.frames.iter().find(|(n, _)| n == name).map(|(_, k)| k) {
            Some(crate::task::FrameSource::EndEffector) => Some(c.ee),
            Some(crate::task::FrameSource::BodyPart { .. }) => c.part,
            Some(crate::task::FrameSource::Object { .. }) => c.object,
            _ => None,
        }
    }
}

impl Body for RobotBody<'_> {
    fn now(&self) -> f64 {
        self.robot.time()
    }

    fn observe(&mut self) -> Predicates {
        let obs = self.robot.observe();
        let unseen = self.part.update(&obs);
        let c = self.cues(&obs, unseen);
        let v = self.signal_values(&c);
        self.abstractor.update(&v, obs.t)
    }

    fn run_motion(
        &mut self,
        action: &str,
        speed: Speed,
        steps: &[MotionStep],
        log: &mut EpisodeLog,
    ) -> MotionReport {
        let move_time = self.info.gripper_move_time + 0.05;
        let mut report = MotionReport::default();
        for step in steps {
            if let Some(e) = &self.halted {
                report.fault = Some(e.to_string());
                return report;
            }
            for &g in &step.before {
                if let Err(f) = self.gripper_step(g, move_time, log) {
                    report.fault = Some(f);
                    return report;
                }
            }
            match self.run_primitive(step.primitive, speed, log, action) {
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
            for &g in &step.after {
                if let Err(f) = self.gripper_step(g, move_time, log) {
                    report.fault = Some(f);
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
            let unseen = self.part.update(&obs);
            k += 1;
            // The force monitor also watches while the arm waits holding the shoe at the foot
            // (a fidgeting foot pushes into the held shoe): yield by sliding the shoe back out.
            if self.yield_if_pressed(&obs, log, "wait", "waiting") {
                self.hold_here();
            }
            // Abstract at 100 Hz (the camera rate).
            if k.is_multiple_of(10) {
                let c = self.cues(&obs, unseen);
                let v = self.signal_values(&c);
                p = self.abstractor.update(&v, obs.t);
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

    fn utter(&mut self, request: Option<Request>, text: &str) -> bool {
        let u = match request {
            Some(Request::BringBack) => Utterance::AskToBringBack,
            Some(Request::HoldStill) => Utterance::AskToHoldStill,
            None => Utterance::Inform {
                text: text.to_string(),
            },
        };
        self.robot.say(&u);
        self.speaker.say(text)
    }

    fn question(&mut self, q: tandem_sim::Question) -> bool {
        self.robot.say(&Utterance::Question(q));
        self.speaker.say(q.text())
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
