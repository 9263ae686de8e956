//! The world: state and the 1 kHz step.
//!
//! One [`World::step`] (dt = 1 ms by default) does, in order: the arm (operational-space torque
//! from a Cartesian command, or the given joint torques, then one step of the arm's dynamics, from
//! `tandem-control`), the gripper, the shoe (held, on the foot, on its stand, ...), the insertion
//! geometry and the contact-force proxy, the user's reactions, the foot's motion and the camera.
//! Everything is deterministic given the seed; a tick allocates nothing (events are pushed to a
//! pre-reserved buffer).

use crate::config::WorldConfig;
use crate::error::SimError;
use crate::events::{AskKind, Event, EventKind, GraspFailure, Stats};
use crate::foot::{Foot, FootMode};
use crate::geom::{Pose, point_segment_distance};
use crate::perception::{Camera, Measurement};
use crate::shoe::{Insertion, ShoePlace};
use crate::user::{User, UserAct, UserInput, UserParams, UserProfile};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use tandem_control::{
    ArmSim, ArmState, CartesianCommand, Kinematics, Osc, OscGains, PANDA_READY, Panda, TaskInertia,
    Vector7,
};

/// What the arm is told to do this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArmCommand {
    /// Joint torques (Nm), applied as given (saturated at the limits by the arm model).
    Torques(Vector7),
    /// A Cartesian command (pose, twist, feed-forward acceleration, base frame), turned into torques
    /// by the world's operational-space controller ([`World::osc`]).
    Cartesian(CartesianCommand),
    /// Hold the end-effector where it is (the pose at the first tick of holding).
    Hold,
}

/// What the gripper is told to do this tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum GripperCommand {
    /// Keep doing what it does.
    #[default]
    Keep,
    /// Open (release).
    Open,
    /// Close (grasp).
    Close,
}

/// One tick's command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// The arm.
    pub arm: ArmCommand,
    /// The gripper.
    pub gripper: GripperCommand,
}

impl Command {
    /// Hold the arm still, gripper unchanged.
    pub fn hold() -> Command {
        Command {
            arm: ArmCommand::Hold,
            gripper: GripperCommand::Keep,
        }
    }

    /// Track a Cartesian command, gripper unchanged.
    pub fn cartesian(c: CartesianCommand) -> Command {
        Command {
            arm: ArmCommand::Cartesian(c),
            gripper: GripperCommand::Keep,
        }
    }

    /// The same arm command with a gripper command.
    pub fn with_gripper(self, gripper: GripperCommand) -> Command {
        Command { gripper, ..self }
    }
}

/// What the robot says to the user.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Utterance {
    /// Tells the user what the robot will do next (an informative user wants this before each
    /// motion; a non-informative one is annoyed by it).
    Inform {
        /// The sentence (for logs; the simulated user only registers that it was told).
        text: String,
    },
    /// "Please bring your foot back."
    AskBringFoot,
    /// "Please keep your foot still."
    AskHoldStill,
}

/// The gripper's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GripperState {
    /// Fully open.
    Open,
    /// Closing (takes `gripper.move_time`).
    Closing,
    /// Closed (on the shoe or on nothing).
    Closed,
    /// Opening.
    Opening,
}

/// An injected perception drop-out burst.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DropoutBurst {
    /// Start time, seconds.
    pub start: f64,
    /// Duration, seconds.
    pub duration: f64,
}

/// Faults to inject (for the executive's tests). `Faults::default()` injects none.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Faults {
    /// The camera sees nothing during this burst (on top of the natural drop-outs).
    pub perception_dropout_burst: Option<DropoutBurst>,
    /// The first `grasp_fails` grasps that would succeed fail (the shoe slips out as the fingers
    /// close).
    pub grasp_fails: u32,
    /// The foot jumps 4 cm sideways the first time the held shoe is 30 % on.
    pub foot_jumps_during_insertion: bool,
    /// From this time on (seconds) the gripper ignores commands and stays as it is.
    pub gripper_stuck: Option<f64>,
}

/// What the robot perceives (noisy, delayed, possibly missing): the input of the executive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Current time, seconds.
    pub t: f64,
    /// Latest camera measurement of the foot (toe-tip frame), `None` in a drop-out.
    pub foot: Option<Measurement>,
    /// Latest camera measurement of the shoe when it is not in the gripper, `None` otherwise or
    /// in a drop-out.
    pub shoe: Option<Measurement>,
    /// End-effector pose from the joint encoders (exact).
    pub ee_pose: Pose,
    /// End-effector linear velocity, m/s.
    pub ee_vel: Vector3<f64>,
    /// End-effector angular velocity, rad/s.
    pub ee_omega: Vector3<f64>,
    /// Joint state.
    pub arm: ArmState,
    /// Gripper state.
    pub gripper: GripperState,
    /// Finger-width sensing: the gripper is closed on an object.
    pub holding: bool,
    /// Tactile slip sensing: the held shoe is slipping.
    pub slipping: bool,
    /// Wrist force sensor reading of the contact force, newtons (noisy).
    pub contact_force: f64,
    /// Insertion-depth estimate from the perceived foot and the shoe (from the gripper's pose when
    /// holding, else the camera), 0..1; `None` without a foot (or shoe) measurement.
    pub insertion_estimate: Option<f64>,
}

/// The quantities a safety monitor checks, ground truth, for every tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SafetyRecord {
    /// Time, seconds.
    pub t: f64,
    /// End-effector linear speed, m/s.
    pub ee_speed: f64,
    /// Distance from the gripper and the held shoe to the foot, metres.
    pub dist_to_foot: f64,
    /// Contact-force proxy, newtons.
    pub contact_force: f64,
}

/// The simulated shoe-fitting world.
#[derive(Clone, Debug)]
pub struct World {
    cfg: WorldConfig,
    faults: Faults,
    k: u64,
    t: f64,
    arm: ArmSim,
    osc: Osc,
    kin: Kinematics,
    hold_pose: Option<tandem_control::Pose>,
    ee: Pose,
    ee_vel: Vector3<f64>,
    ee_omega: Vector3<f64>,
    gripper: GripperState,
    gripper_timer: f64,
    stuck: bool,
    shoe_place: ShoePlace,
    shoe_pose: Pose,
    shoe_rel: Pose,
    fallen_at: f64,
    ins: Insertion,
    force: f64,
    measured_force: f64,
    fitted: bool,
    slipping: bool,
    slip_acc: f64,
    grasp_failures_injected: u32,
    last_grasp_failure: Option<GraspFailure>,
    jumped: bool,
    foot: Foot,
    user: User,
    camera: Camera,
    rng: SmallRng,
    foot_rng: SmallRng,
    safety: SafetyRecord,
    events: Vec<Event>,
    stats: Stats,
}

fn to_ctrl(p: &Pose) -> tandem_control::Pose {
    tandem_control::Pose::new(p.translation.vector, p.rotation)
}

fn from_ctrl(p: &tandem_control::Pose) -> Pose {
    crate::geom::pose(p.position, p.orientation)
}

impl World {
    /// A world at rest: arm at the Panda's ready pose (with the Franka Hand), gripper open, shoe on
    /// its stand, foot at its rest pose. `seed` makes everything reproducible.
    pub fn new(
        cfg: WorldConfig,
        profile: UserProfile,
        params: UserParams,
        faults: Faults,
        seed: u64,
    ) -> Result<World, SimError> {
        cfg.validate()?;
        params.validate()?;
        if let Some(b) = faults.perception_dropout_burst {
            crate::error::check_range("faults.perception_dropout_burst.start", b.start, 0.0, 1e9)?;
            crate::error::check_range(
                "faults.perception_dropout_burst.duration",
                b.duration,
                0.0,
                1e9,
            )?;
        }
        if let Some(ts) = faults.gripper_stuck {
            crate::error::check_range("faults.gripper_stuck", ts, 0.0, 1e9)?;
        }
        let panda = Panda::with_hand();
        let q0 = Vector7::from(PANDA_READY);
        let arm = ArmSim::new(panda, q0, cfg.dt).map_err(|e| SimError::Arm(e.to_string()))?;
        let osc = Osc::new(OscGains::default(), TaskInertia::Operational, q0)
            .map_err(|e| SimError::Arm(e.to_string()))?;
        let kin = arm.panda.kinematics(&arm.state.q);
        let stream = |i: u64| {
            SmallRng::seed_from_u64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(i))
        };
        let forced = faults
            .perception_dropout_burst
            .map(|b| (b.start, b.duration));
        let mut w = World {
            cfg,
            faults,
            k: 0,
            t: 0.0,
            ee: from_ctrl(&kin.pose),
            arm,
            osc,
            kin,
            hold_pose: None,
            ee_vel: Vector3::zeros(),
            ee_omega: Vector3::zeros(),
            gripper: GripperState::Open,
            gripper_timer: 0.0,
            stuck: false,
            shoe_place: ShoePlace::OnStand,
            shoe_pose: cfg.scene.shoe_stand,
            shoe_rel: Pose::identity(),
            fallen_at: 0.0,
            ins: Insertion::default(),
            force: 0.0,
            measured_force: 0.0,
            fitted: false,
            slipping: false,
            slip_acc: 0.0,
            grasp_failures_injected: 0,
            last_grasp_failure: None,
            jumped: false,
            foot: Foot::new(cfg.foot, cfg.scene.foot_rest),
            user: User::new(profile, params, stream(1)),
            camera: Camera::new(cfg.perception, forced, stream(2)),
            rng: stream(3),
            foot_rng: stream(4),
            safety: SafetyRecord::default(),
            events: Vec::with_capacity(256),
            stats: Stats::default(),
        };
        w.ins = w.cfg.shoe.insertion(&w.shoe_pose, w.foot.pose());
        w.safety = w.safety_now();
        Ok(w)
    }

    /// Replaces the operational-space controller used for [`ArmCommand::Cartesian`].
    pub fn set_osc(&mut self, osc: Osc) {
        self.osc = osc;
    }

    /// The operational-space controller used for [`ArmCommand::Cartesian`].
    pub fn osc(&self) -> &Osc {
        &self.osc
    }

    /// The arm model (kinematics, limits, dynamics).
    pub fn panda(&self) -> &Panda {
        &self.arm.panda
    }

    /// The home end-effector pose: the forward kinematics of the Panda's ready configuration.
    pub fn home_pose(&self) -> Pose {
        home_pose()
    }

    fn push(&mut self, kind: EventKind) {
        let t = self.t;
        push_event(&mut self.events, &mut self.stats, t, kind);
    }

    /// The user hears an utterance (takes effect at once; reactions follow after the user's
    /// reaction time).
    pub fn say(&mut self, u: &Utterance) {
        let ask = match u {
            Utterance::Inform { .. } => None,
            Utterance::AskBringFoot => Some(AskKind::BringFoot),
            Utterance::AskHoldStill => Some(AskKind::HoldStill),
        };
        let ev = self.user.hear(ask, self.t, &self.foot);
        self.push(ev);
    }

    /// Advances the world by one tick (`config.dt`) under `cmd`; returns the tick's safety record.
    pub fn step(&mut self, cmd: &Command) -> SafetyRecord {
        let dt = self.cfg.dt;
        // --- Arm.
        let tau = match cmd.arm {
            ArmCommand::Torques(tau) => {
                self.hold_pose = None;
                tau
            }
            ArmCommand::Cartesian(c) => {
                self.hold_pose = None;
                self.osc
                    .torque(&self.arm.panda, &self.kin, &self.arm.state, &c)
                    .tau
            }
            ArmCommand::Hold => {
                let hp = *self.hold_pose.get_or_insert(self.kin.pose);
                self.osc
                    .torque(
                        &self.arm.panda,
                        &self.kin,
                        &self.arm.state,
                        &CartesianCommand::hold(hp),
                    )
                    .tau
            }
        };
        self.arm.step_with(&self.kin, &tau);
        self.kin = self.arm.panda.kinematics(&self.arm.state.q);
        let tw = Osc::twist(&self.kin, &self.arm.state.dq);
        self.ee = from_ctrl(&self.kin.pose);
        self.ee_vel = tw.linear;
        self.ee_omega = tw.angular;
        if !crate::geom::pose_is_finite(&self.ee) {
            // The arm model guarantees finite states; keep the world finite whatever happens.
            self.ee = Pose::identity();
            self.ee_vel = Vector3::zeros();
        }
        self.k += 1;
        self.t = self.k as f64 * dt;
        // --- Gripper.
        self.step_gripper(cmd.gripper, dt);
        // --- Shoe pose.
        self.place_shoe();
        // --- Insertion and contact.
        let prev_axial = self.ins.axial;
        self.ins = self.cfg.shoe.insertion(&self.shoe_pose, self.foot.pose());
        let touching = matches!(self.shoe_place, ShoePlace::InGripper | ShoePlace::OnFoot);
        self.force = if touching {
            self.cfg.contact.force(
                &self.ins,
                self.cfg.shoe.length,
                (self.ins.axial - prev_axial) / dt,
            )
        } else {
            0.0
        };
        let fitted = touching && self.cfg.contact.is_fitted(&self.ins);
        if fitted && !self.fitted {
            self.push(EventKind::Fitted);
        }
        self.fitted = fitted;
        self.step_slip(dt);
        if self.shoe_place == ShoePlace::OnFoot && self.ins.depth < self.cfg.contact.stay_depth {
            // The foot came out of a loose shoe.
            self.shoe_place = ShoePlace::Fallen;
            self.fall_here();
        }
        if self.faults.foot_jumps_during_insertion
            && !self.jumped
            && self.shoe_place == ShoePlace::InGripper
            && self.ins.depth >= 0.3
            && self.ins.lateral < self.cfg.contact.capture_radius()
        {
            self.jumped = true;
            let side = self.foot.pose().rotation * Vector3::y() * 0.04;
            self.foot.jump(&side);
            self.push(EventKind::FootJumped);
        }
        if self.shoe_place == ShoePlace::Fallen && self.t - self.fallen_at >= self.cfg.pick_up_delay
        {
            self.shoe_place = ShoePlace::HeldByUser;
            self.shoe_pose = self.cfg.scene.user_hand;
            self.push(EventKind::PickedUp);
        }
        // --- User.
        self.safety = self.safety_now();
        let inp = UserInput {
            t: self.t,
            dt,
            ee_speed: self.safety.ee_speed,
            dist_to_foot: self.safety.dist_to_foot,
        };
        let (events, stats, t) = (&mut self.events, &mut self.stats, self.t);
        let act = self.user.step(&inp, &mut self.foot, &mut |kind| {
            push_event(events, stats, t, kind)
        });
        if let Some(UserAct::PullOff { foot_away }) = act
            && self.shoe_place == ShoePlace::OnFoot
        {
            self.shoe_place = ShoePlace::HeldByUser;
            self.shoe_pose = if foot_away {
                self.foot.withdraw();
                self.cfg.scene.user_hand
            } else {
                self.cfg.shoe_in_front_of(self.foot.pose())
            };
            self.fitted = false;
            self.push(EventKind::PulledOff { foot_away });
        }
        // --- Foot.
        self.foot.step(dt, &mut self.foot_rng);
        if self.shoe_place == ShoePlace::OnFoot {
            self.shoe_pose = self.foot.pose() * self.shoe_rel;
        }
        // --- Camera and force sensor.
        let shoe_seen = (self.shoe_place != ShoePlace::InGripper).then_some(self.shoe_pose);
        self.camera
            .step(self.k, self.t, dt, self.foot.pose(), shoe_seen.as_ref());
        self.measured_force = self.camera.force(self.force);
        self.safety
    }

    fn safety_now(&self) -> SafetyRecord {
        let fp = self.foot.pose();
        let toe = fp.translation.vector;
        let heel = toe - fp.rotation * Vector3::x() * self.cfg.shoe.length;
        let mut d = point_segment_distance(&self.ee.translation.vector, &toe, &heel);
        if self.shoe_place == ShoePlace::InGripper {
            let opening = self.cfg.shoe.heel_opening(&self.shoe_pose);
            d = d
                .min(point_segment_distance(&opening, &toe, &heel))
                .min(point_segment_distance(
                    &self.shoe_pose.translation.vector,
                    &toe,
                    &heel,
                ));
        }
        SafetyRecord {
            t: self.t,
            ee_speed: self.ee_vel.norm(),
            dist_to_foot: d,
            contact_force: self.force,
        }
    }

    fn step_gripper(&mut self, cmd: GripperCommand, dt: f64) {
        if let Some(ts) = self.faults.gripper_stuck
            && !self.stuck
            && self.t >= ts
        {
            self.stuck = true;
            self.push(EventKind::GripperStuck);
        }
        if !self.stuck {
            match (cmd, self.gripper) {
                (GripperCommand::Close, GripperState::Open | GripperState::Opening) => {
                    self.gripper = GripperState::Closing;
                    self.gripper_timer = 0.0;
                }
                (GripperCommand::Open, GripperState::Closed | GripperState::Closing) => {
                    self.gripper = GripperState::Opening;
                    self.gripper_timer = 0.0;
                    if self.shoe_place == ShoePlace::InGripper {
                        self.release_shoe();
                    }
                }
                _ => {}
            }
        }
        match self.gripper {
            GripperState::Closing if !self.stuck => {
                self.gripper_timer += dt;
                if self.gripper_timer >= self.cfg.gripper.move_time {
                    self.gripper = GripperState::Closed;
                    self.try_grasp();
                }
            }
            GripperState::Opening if !self.stuck => {
                self.gripper_timer += dt;
                if self.gripper_timer >= self.cfg.gripper.move_time {
                    self.gripper = GripperState::Open;
                }
            }
            _ => {}
        }
    }

    fn try_grasp(&mut self) {
        let g = &self.cfg.gripper;
        let graspable = matches!(
            self.shoe_place,
            ShoePlace::OnStand | ShoePlace::HeldByUser | ShoePlace::OnFoot
        );
        let target = self.cfg.shoe.ee_for_shoe(&self.shoe_pose);
        let pos_err = (target.translation.vector - self.ee.translation.vector).norm();
        let ang_err = crate::geom::angle_between(&target.rotation, &self.ee.rotation);
        let speed = self.ee_vel.norm();
        let natural_slip = self.rng.random::<f64>() < g.grasp_slip_prob;
        let failure = if !graspable {
            Some(GraspFailure::NotGraspable)
        } else if pos_err > g.grasp_pos_tol || ang_err > g.grasp_angle_tol {
            Some(GraspFailure::NotAtHandle { pos_err, ang_err })
        } else if speed > g.grasp_max_speed {
            Some(GraspFailure::TooFast { speed })
        } else if self.grasp_failures_injected < self.faults.grasp_fails {
            self.grasp_failures_injected += 1;
            Some(GraspFailure::Injected)
        } else if natural_slip {
            Some(GraspFailure::Slipped)
        } else {
            None
        };
        if let Some(f) = failure {
            self.last_grasp_failure = Some(f);
            self.push(EventKind::GraspFailed);
            return;
        }
        // The fingers centre the shoe's handle: from now on the shoe sits at the nominal handle.
        self.shoe_place = ShoePlace::InGripper;
        self.user.cancel_pull_off();
        self.slip_acc = 0.0;
        self.push(EventKind::Grasped);
    }

    fn release_shoe(&mut self) {
        self.push(EventKind::Released);
        let c = &self.cfg.contact;
        if self.ins.depth >= c.stay_depth && self.ins.lateral < c.foot_radius + c.tol_pos {
            self.shoe_place = ShoePlace::OnFoot;
            self.shoe_rel = self.foot.pose().inverse() * self.shoe_pose;
            if self.fitted {
                self.user.fitted_shoe_released(self.t);
            }
        } else if (self.shoe_pose.translation.vector - self.cfg.scene.shoe_stand.translation.vector)
            .norm()
            < 0.03
        {
            self.shoe_place = ShoePlace::OnStand;
            self.shoe_pose = self.cfg.scene.shoe_stand;
        } else {
            self.shoe_place = ShoePlace::Fallen;
            self.fall_here();
        }
        self.slipping = false;
    }

    fn fall_here(&mut self) {
        self.fallen_at = self.t;
        let p = self.shoe_pose.translation.vector;
        let yaw = self.shoe_pose.rotation.euler_angles().2;
        self.shoe_pose = crate::geom::pose(
            Vector3::new(p.x, p.y, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        self.fitted = false;
        self.push(EventKind::ShoeFell);
    }

    fn place_shoe(&mut self) {
        match self.shoe_place {
            ShoePlace::InGripper => self.shoe_pose = self.cfg.shoe.shoe_for_ee(&self.ee),
            ShoePlace::OnFoot => self.shoe_pose = self.foot.pose() * self.shoe_rel,
            ShoePlace::OnStand | ShoePlace::HeldByUser | ShoePlace::Fallen => {}
        }
    }

    fn step_slip(&mut self, dt: f64) {
        self.slipping =
            self.shoe_place == ShoePlace::InGripper && self.force > self.cfg.gripper.slip_force;
        if self.slipping {
            self.slip_acc += dt;
            if self.slip_acc >= self.cfg.gripper.slip_time {
                self.push(EventKind::SlippedOut);
                self.release_shoe();
            }
        } else {
            self.slip_acc = (self.slip_acc - dt).max(0.0);
        }
    }

    /// What the robot perceives now.
    pub fn observe(&self) -> Observation {
        let holding =
            self.gripper == GripperState::Closed && self.shoe_place == ShoePlace::InGripper;
        let foot = self.camera.foot();
        let shoe = self.camera.shoe();
        let shoe_est = if holding {
            Some(self.cfg.shoe.shoe_for_ee(&self.ee))
        } else {
            shoe.map(|m| m.pose)
        };
        let insertion_estimate = match (foot, shoe_est) {
            (Some(f), Some(s)) => Some(self.cfg.shoe.insertion(&s, &f.pose).depth),
            _ => None,
        };
        Observation {
            t: self.t,
            foot,
            shoe,
            ee_pose: self.ee,
            ee_vel: self.ee_vel,
            ee_omega: self.ee_omega,
            arm: self.arm.state,
            gripper: self.gripper,
            holding,
            slipping: self.slipping,
            contact_force: self.measured_force,
            insertion_estimate,
        }
    }

    // ----- ground truth -----

    /// Simulated time, seconds.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Ticks done.
    pub fn ticks(&self) -> u64 {
        self.k
    }

    /// The configuration.
    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }

    /// The injected faults.
    pub fn faults(&self) -> &Faults {
        &self.faults
    }

    /// The user's true profile.
    pub fn profile(&self) -> UserProfile {
        self.user.profile
    }

    /// The user's reaction parameters.
    pub fn user_params(&self) -> &UserParams {
        &self.user.params
    }

    /// The user's accumulated fatigue, seconds.
    pub fn user_fatigue(&self) -> f64 {
        self.user.fatigue
    }

    /// True foot pose (toe-tip frame).
    pub fn foot_pose(&self) -> Pose {
        *self.foot.pose()
    }

    /// True foot velocity, m/s.
    pub fn foot_velocity(&self) -> Vector3<f64> {
        self.foot.velocity()
    }

    /// What the foot is doing.
    pub fn foot_mode(&self) -> FootMode {
        self.foot.mode()
    }

    /// Whether the user is fidgeting.
    pub fn foot_fidgeting(&self) -> bool {
        self.foot.fidgeting()
    }

    /// The pose the user holds the foot at when resting.
    pub fn foot_rest_pose(&self) -> Pose {
        self.foot.rest_pose()
    }

    /// True shoe pose.
    pub fn shoe_pose(&self) -> Pose {
        self.shoe_pose
    }

    /// Where the shoe is.
    pub fn shoe_place(&self) -> ShoePlace {
        self.shoe_place
    }

    /// True insertion geometry of the shoe on the foot.
    pub fn insertion(&self) -> Insertion {
        self.ins
    }

    /// Whether the shoe is fitted (on the foot, deep and aligned), held or not.
    pub fn is_fitted(&self) -> bool {
        self.fitted
    }

    /// True contact-force proxy, newtons.
    pub fn contact_force(&self) -> f64 {
        self.force
    }

    /// End-effector pose.
    pub fn ee_pose(&self) -> Pose {
        self.ee
    }

    /// End-effector linear velocity, m/s.
    pub fn ee_velocity(&self) -> Vector3<f64> {
        self.ee_vel
    }

    /// Joint state.
    pub fn arm_state(&self) -> ArmState {
        self.arm.state
    }

    /// Kinematics (pose, Jacobian, inertia, gravity) at the current joint state.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// Gripper state.
    pub fn gripper(&self) -> GripperState {
        self.gripper
    }

    /// Whether the camera is in a drop-out burst.
    pub fn perception_dropout(&self) -> bool {
        self.camera.in_dropout()
    }

    /// The last tick's safety record.
    pub fn safety(&self) -> SafetyRecord {
        self.safety
    }

    /// Events so far (oldest first), until drained.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Removes and returns the events so far.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, Event> {
        self.events.drain(..)
    }

    /// Why the last failed grasp failed (`None` if none failed yet).
    pub fn last_grasp_failure(&self) -> Option<GraspFailure> {
        self.last_grasp_failure
    }

    /// Counters over the episode.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The end-effector pose that grasps the shoe where it is now.
    pub fn grasp_pose(&self) -> Pose {
        self.cfg.shoe.ee_for_shoe(&self.shoe_pose)
    }

    /// The end-effector pose that holds the shoe at the entry pose of the foot's current pose.
    pub fn entry_ee_pose(&self) -> Pose {
        self.cfg
            .shoe
            .ee_for_shoe(&self.cfg.shoe.entry_shoe_pose(self.foot.pose()))
    }

    /// The end-effector pose with the shoe fully fitted on the foot's current pose (depth 0.98,
    /// as the teacher demonstrates).
    pub fn fitted_ee_pose(&self) -> Pose {
        self.cfg
            .shoe
            .ee_for_shoe(&(self.foot.pose() * Translation3::new(0.005, 0.0, 0.0)))
    }
}

fn push_event(events: &mut Vec<Event>, stats: &mut Stats, t: f64, kind: EventKind) {
    use crate::events::ScareCause;
    match kind {
        EventKind::Scared(c) => {
            stats.scares += 1;
            match c {
                ScareCause::TooFast => stats.scares_fast += 1,
                ScareCause::Unannounced => stats.scares_unannounced += 1,
            }
        }
        EventKind::FidgetStarted => stats.fidgets += 1,
        EventKind::FootDropped => stats.drops += 1,
        EventKind::Complied(_) => stats.complied += 1,
        EventKind::Refused(_) => stats.refused += 1,
        EventKind::PulledOff { .. } => stats.pull_offs += 1,
        EventKind::Grasped => stats.grasps += 1,
        EventKind::GraspFailed => stats.grasp_failures += 1,
        EventKind::Fitted => stats.fits += 1,
        EventKind::SlippedOut => stats.slips += 1,
        _ => {}
    }
    events.push(Event { t, kind });
}

/// The home end-effector pose: forward kinematics of the Panda (with the Franka Hand) at its ready
/// configuration.
pub fn home_pose() -> Pose {
    from_ctrl(&Panda::with_hand().forward_kinematics(&Vector7::from(PANDA_READY)))
}

/// Conversion of a pose to `tandem-control`'s pose type.
pub fn pose_to_control(p: &Pose) -> tandem_control::Pose {
    to_ctrl(p)
}

/// Conversion of `tandem-control`'s pose type to a pose.
pub fn pose_from_control(p: &tandem_control::Pose) -> Pose {
    from_ctrl(p)
}
