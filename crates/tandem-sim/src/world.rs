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
use crate::events::{AskKind, Event, EventKind, GraspFailure, Question, Stats, UserRemark};
use crate::garment::Contact;
use crate::garment::{GarmentPlace, Insertion};
use crate::geom::{Pose, point_segment_distance};
use crate::part::{Part, PartMode};
use crate::perception::{Camera, Measurement};
use crate::plant::{Plant, PlantTruth};
use crate::user::{User, UserAct, UserInput, UserParams, UserProfile};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use tandem_control::{
    ArmModel, ArmState, CartesianCommand, Osc, OscGains, Robot, TaskInertia, Vector7,
};

/// Time the gripper's fingers take to centre a grasped shoe on the nominal handle, seconds.
pub const CENTRING_TIME: f64 = 0.3;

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
    AskToBringBack,
    /// "Please keep your foot still."
    AskToHoldStill,
    /// A question about the user's preferences; the answer is heard
    /// ([`World::drain_heard`]).
    Question(Question),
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
    pub part_jumps_during_insertion: bool,
    /// From this time on (seconds) the gripper ignores commands and stays as it is.
    pub gripper_stuck: Option<f64>,
    /// The shoe catches on the foot at this insertion depth (0..1: a folded heel counter) and
    /// the foot is held rigidly (it cannot yield): pushing on raises the contact force.
    pub blocked_at_depth: Option<f64>,
}

/// What the robot perceives (noisy, delayed, possibly missing): the input of the executive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Current time, seconds.
    pub t: f64,
    /// Latest camera measurement of the foot (toe-tip frame), `None` in a drop-out.
    pub part: Option<Measurement>,
    /// Latest camera measurement of the shoe when it is not in the gripper, `None` otherwise or
    /// in a drop-out.
    pub garment: Option<Measurement>,
    /// End-effector pose from the joint encoders (exact).
    pub ee_pose: Pose,
    /// End-effector linear velocity, m/s.
    pub ee_vel: Vector3<f64>,
    /// End-effector angular velocity, rad/s.
    pub ee_omega: Vector3<f64>,
    /// Joint state (encoders).
    pub arm: ArmState,
    /// Joint-torque sensors' reading (N m): the torque applied over the last tick, with the
    /// sensors' bias and noise.
    pub tau_measured: Vector7,
    /// Wrist force/torque sensor, force (N, tool frame; tared with the hand: what it reads is the
    /// contact and the weight of a held payload), with bias and noise.
    pub wrist_force: Vector3<f64>,
    /// Wrist force/torque sensor, moment about the tool point (N m, tool frame).
    pub wrist_moment: Vector3<f64>,
    /// Gripper state.
    pub gripper: GripperState,
    /// Finger-width sensing: the gripper is closed on an object.
    pub holding: bool,
    /// Tactile slip sensing: the held shoe is slipping.
    pub slipping: bool,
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
    pub dist_to_part: f64,
    /// Magnitude of the shoe–foot contact force, newtons.
    pub contact_force: f64,
}

/// The simulated shoe-fitting world.
#[derive(Clone, Debug)]
pub struct World {
    cfg: WorldConfig,
    faults: Faults,
    k: u64,
    t: f64,
    plant: Plant,
    ctrl: ArmModel,
    osc: Osc,
    hold_pose: Option<tandem_control::Pose>,
    ee: Pose,
    ee_vel: Vector3<f64>,
    ee_omega: Vector3<f64>,
    gripper: GripperState,
    gripper_timer: f64,
    stuck: bool,
    garment_place: GarmentPlace,
    garment_pose: Pose,
    garment_rel: Pose,
    /// The user holds the shoe at their foot (a pull-off with the foot kept close), not by
    /// their side.
    garment_at_part: bool,
    fallen_at: f64,
    ins: Insertion,
    contact: Contact,
    grip_rel: Pose,
    grip_t: f64,
    block_axial: f64,
    wrist: (Vector3<f64>, Vector3<f64>),
    fitted: bool,
    slipping: bool,
    slip_acc: f64,
    grasp_failures_injected: u32,
    last_grasp_failure: Option<GraspFailure>,
    jumped: bool,
    part: Part,
    user: User,
    camera: Camera,
    rng: SmallRng,
    part_rng: SmallRng,
    safety: SafetyRecord,
    events: Vec<Event>,
    stats: Stats,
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
        World::with_robot(Robot::panda(), cfg, profile, params, faults, seed)
    }

    /// A world at rest with `robot` (the controller's nominal model; the plant is a perturbed
    /// copy, [`crate::plant`]) at its home configuration.
    pub fn with_robot(
        robot: Robot,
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
        if let Some(d) = faults.blocked_at_depth {
            crate::error::check_range("faults.blocked_at_depth", d, 0.0, 1.0)?;
        }
        let plant = Plant::new(&robot, &cfg.plant, cfg.dt, seed)?;
        let osc = Osc::new(OscGains::default(), TaskInertia::Operational, robot.home)
            .map_err(|e| SimError::Arm(e.to_string()))?;
        let ctrl = ArmModel::new(robot);
        let start = *plant.tool_pose();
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
            ee: start,
            plant,
            ctrl,
            osc,
            hold_pose: None,
            ee_vel: Vector3::zeros(),
            ee_omega: Vector3::zeros(),
            gripper: GripperState::Open,
            gripper_timer: 0.0,
            stuck: false,
            garment_place: GarmentPlace::OnStand,
            garment_pose: cfg.scene.garment_stand,
            garment_rel: Pose::identity(),
            garment_at_part: false,
            fallen_at: 0.0,
            ins: Insertion::default(),
            contact: Contact::default(),
            grip_rel: Pose::identity(),
            grip_t: f64::NEG_INFINITY,
            block_axial: faults
                .blocked_at_depth
                .map_or(0.0, |d| cfg.garment.length * (1.0 - d)),
            wrist: (Vector3::zeros(), Vector3::zeros()),
            fitted: false,
            slipping: false,
            slip_acc: 0.0,
            grasp_failures_injected: 0,
            last_grasp_failure: None,
            jumped: false,
            part: {
                let mut f = Part::new(cfg.part, cfg.scene.part_rest);
                f.set_rigid(faults.blocked_at_depth.is_some());
                f
            },
            user: User::new(profile, params, stream(1), stream(5), stream(6)),
            camera: Camera::new(cfg.perception, forced, stream(2)),
            rng: stream(3),
            part_rng: stream(4),
            safety: SafetyRecord::default(),
            events: Vec::with_capacity(256),
            stats: Stats::default(),
        };
        w.ins = w.cfg.garment.insertion(&w.garment_pose, w.part.pose());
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

    /// The controller's (nominal) model of the arm: kinematics, limits, nominal dynamics.
    pub fn robot(&self) -> &Robot {
        &self.ctrl.robot
    }

    /// The plant's true parameters of this episode (ground truth, for evaluation).
    pub fn plant_truth(&self) -> &PlantTruth {
        self.plant.truth()
    }

    /// The home end-effector pose: the forward kinematics of the Panda's ready configuration.
    pub fn home_pose(&self) -> Pose {
        home_pose()
    }

    fn push(&mut self, kind: EventKind) {
        let t = self.t;
        push_event(&mut self.events, &mut self.stats, t, kind);
    }

    /// The world's own Cartesian controller: the nominal model, the encoders, no observer.
    fn world_control(&mut self, c: &CartesianCommand) -> Vector7 {
        let st = *self.plant.state();
        let kin = self.ctrl.kinematics(&st.q, &st.dq);
        self.osc
            .torque(&self.ctrl.robot.limits, &kin, &st, c, &Vector7::zeros())
            .tau
    }

    /// The shoe's nominal centre of mass in the tool frame, metres: 12 cm from the toe end
    /// towards the heel, 4 cm above the sole, seen from the handle.
    pub fn garment_com_in_tool(&self) -> Vector3<f64> {
        self.cfg.garment.com_in_tool()
    }

    /// The user hears an utterance (takes effect at once; reactions follow after the user's
    /// reaction time).
    pub fn say(&mut self, u: &Utterance) {
        let ask = match u {
            Utterance::Inform { .. } => None,
            Utterance::AskToBringBack => Some(AskKind::BringPart),
            Utterance::AskToHoldStill => Some(AskKind::HoldStill),
            Utterance::Question(q) => {
                let ev = self.user.answer(*q, self.t);
                self.push(ev);
                return;
            }
        };
        let ev = self.user.hear(ask, self.t, &self.part);
        self.push(ev);
    }

    /// Advances the world by one tick (`config.dt`) under `cmd`; returns the tick's safety record.
    pub fn step(&mut self, cmd: &Command) -> SafetyRecord {
        let dt = self.cfg.dt;
        // --- Arm: the world's own controller (the nominal model, from the encoders) for
        // Cartesian commands; the plant integrates its true dynamics under the contact.
        let tau = match cmd.arm {
            ArmCommand::Torques(tau) => {
                self.hold_pose = None;
                tau
            }
            ArmCommand::Cartesian(c) => {
                self.hold_pose = None;
                self.world_control(&c)
            }
            ArmCommand::Hold => {
                let hp = *self.hold_pose.get_or_insert(*self.plant.tool_pose());
                self.world_control(&CartesianCommand::hold(hp))
            }
        };
        let (on_arm, moment) = if self.garment_place == GarmentPlace::InGripper {
            (self.contact.force, self.contact.moment)
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };
        self.plant.step(&tau, &on_arm, &moment, &self.contact.point);
        let tw = *self.plant.tool_twist();
        self.ee = *self.plant.tool_pose();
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
        self.place_garment();
        // --- Insertion and contact.
        self.ins = self
            .cfg
            .garment
            .insertion(&self.garment_pose, self.part.pose());
        let touching = matches!(
            self.garment_place,
            GarmentPlace::InGripper | GarmentPlace::OnPart
        );
        // A shoe on the foot moves with it: no force between them beyond holding it on.
        self.contact = if self.garment_place == GarmentPlace::InGripper {
            self.cfg.contact.wrench(
                &self.cfg.garment,
                &self.garment_pose,
                self.part.pose(),
                self.block_axial,
                &self.contact,
                dt,
            )
        } else {
            Contact::default()
        };
        let fitted = touching && self.cfg.contact.is_fitted(&self.ins);
        if fitted && !self.fitted {
            self.push(EventKind::Fitted);
        }
        self.fitted = fitted;
        self.step_slip(dt);
        if self.garment_place == GarmentPlace::OnPart
            && self.ins.depth < self.cfg.contact.stay_depth
        {
            // The foot came out of a loose shoe.
            self.garment_place = GarmentPlace::Fallen;
            self.fall_here();
        }
        if self.faults.part_jumps_during_insertion
            && !self.jumped
            && self.garment_place == GarmentPlace::InGripper
            && self.ins.depth >= 0.3
            && self.ins.lateral < self.cfg.contact.capture_radius()
        {
            self.jumped = true;
            let side = self.part.pose().rotation * Vector3::y() * 0.04;
            self.part.jump(&side);
            self.push(EventKind::PartJumped);
        }
        if self.garment_place == GarmentPlace::Fallen
            && self.t - self.fallen_at >= self.cfg.pick_up_delay
        {
            self.garment_place = GarmentPlace::HeldByUser;
            self.garment_pose = self.cfg.scene.user_hand;
            self.garment_at_part = false;
            self.push(EventKind::PickedUp);
        }
        // --- User.
        self.safety = self.safety_now();
        let inp = UserInput {
            t: self.t,
            dt,
            ee_speed: self.safety.ee_speed,
            dist_to_part: self.safety.dist_to_part,
            contact_force: self.contact.magnitude(),
        };
        let (events, stats, t) = (&mut self.events, &mut self.stats, self.t);
        let was_withdrawing = matches!(
            self.part.mode(),
            PartMode::Withdrawing | PartMode::Withdrawn
        );
        let act = self.user.step(&inp, &mut self.part, &mut |kind| {
            push_event(events, stats, t, kind)
        });
        if !was_withdrawing
            && self.part.mode() == PartMode::Withdrawing
            && self.garment_place == GarmentPlace::InGripper
            && self.ins.depth > 0.0
            && self.contact.engaged
        {
            // The foot is in the held shoe: it comes out along the shoe's axis, heel first.
            let out =
                -(self.part.pose().rotation * Vector3::x()) * self.cfg.part.withdraw_offset.norm();
            self.part.withdraw_along(out);
        }
        if let Some(UserAct::PullOff { part_away }) = act
            && self.garment_place == GarmentPlace::OnPart
        {
            self.garment_place = GarmentPlace::HeldByUser;
            self.garment_at_part = !part_away;
            self.garment_pose = if part_away {
                self.part.withdraw();
                self.cfg.scene.user_hand
            } else {
                self.cfg.garment_in_front_of(self.part.pose())
            };
            self.fitted = false;
            self.push(EventKind::PulledOff { part_away });
        }
        // --- Foot.
        let on_part = -self.contact.force;
        self.part.step_pushed(dt, &on_part, &mut self.part_rng);
        if self.garment_place == GarmentPlace::OnPart {
            self.garment_pose = self.part.pose() * self.garment_rel;
        }
        // --- Camera and force sensor.
        let garment_seen =
            (self.garment_place != GarmentPlace::InGripper).then_some(self.garment_pose);
        self.camera
            .step(self.k, self.t, dt, self.part.pose(), garment_seen.as_ref());
        let sigma = self.cfg.perception.force_sigma;
        let (on_arm, moment) = if self.garment_place == GarmentPlace::InGripper {
            (self.contact.force, self.contact.moment)
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };
        self.wrist = self
            .plant
            .wrist_reading(&on_arm, &moment, &self.contact.point, sigma);
        self.safety
    }

    fn safety_now(&self) -> SafetyRecord {
        let fp = self.part.pose();
        let toe = fp.translation.vector;
        let heel = toe - fp.rotation * Vector3::x() * self.cfg.garment.length;
        let mut d = point_segment_distance(&self.ee.translation.vector, &toe, &heel);
        if self.garment_place == GarmentPlace::InGripper {
            let opening = self.cfg.garment.heel_opening(&self.garment_pose);
            d = d
                .min(point_segment_distance(&opening, &toe, &heel))
                .min(point_segment_distance(
                    &self.garment_pose.translation.vector,
                    &toe,
                    &heel,
                ));
        }
        SafetyRecord {
            t: self.t,
            ee_speed: self.ee_vel.norm(),
            dist_to_part: d,
            contact_force: self.contact.magnitude(),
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
                    if self.garment_place == GarmentPlace::InGripper {
                        self.release_garment();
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
            self.garment_place,
            GarmentPlace::OnStand | GarmentPlace::HeldByUser | GarmentPlace::OnPart
        );
        let target = self.cfg.garment.ee_for_garment(&self.garment_pose);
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
        // The fingers centre the shoe's handle: over CENTRING_TIME the shoe moves from where it
        // was grasped to the nominal handle, and sits there from then on; a shoe on the foot is
        // held by it and stays as it was grasped (the fingers conform instead).
        self.grip_rel = self.ee.inverse() * self.garment_pose;
        self.grip_t = if self.garment_place == GarmentPlace::OnPart {
            f64::INFINITY
        } else {
            self.t
        };
        self.garment_place = GarmentPlace::InGripper;
        let com = self.garment_com_in_tool();
        self.plant.grasp_payload(&com);
        // The world's own controller assumes the nominal shoe (the plant's differs).
        self.ctrl
            .set_payload(Some((self.cfg.plant.garment_mass, com)));
        self.user.cancel_pull_off();
        self.slip_acc = 0.0;
        self.push(EventKind::Grasped);
    }

    fn release_garment(&mut self) {
        self.push(EventKind::Released);
        self.plant.release_payload();
        self.ctrl.set_payload(None);
        let c = &self.cfg.contact;
        if self.ins.depth >= c.stay_depth && self.ins.lateral < c.part_radius + c.tol_pos {
            self.garment_place = GarmentPlace::OnPart;
            // Let go, the shoe settles on the foot where it was along it (never beyond the fit),
            // straightened by the foot inside it: no penetration is left to spring back.
            let axial = (self.part.pose().inverse() * self.garment_pose)
                .translation
                .vector
                .x;
            self.garment_rel = Pose::translation(axial.max(0.0), 0.0, 0.0);
            if self.fitted {
                self.user.fitted_garment_released(self.t);
            }
        } else if (self.garment_pose.translation.vector
            - self.cfg.scene.garment_stand.translation.vector)
            .norm()
            < 0.03
        {
            self.garment_place = GarmentPlace::OnStand;
            self.garment_pose = self.cfg.scene.garment_stand;
        } else {
            self.garment_place = GarmentPlace::Fallen;
            self.fall_here();
        }
        self.slipping = false;
    }

    fn fall_here(&mut self) {
        self.fallen_at = self.t;
        let p = self.garment_pose.translation.vector;
        let yaw = self.garment_pose.rotation.euler_angles().2;
        self.garment_pose = crate::geom::pose(
            Vector3::new(p.x, p.y, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        );
        self.fitted = false;
        self.push(EventKind::GarmentFell);
    }

    fn place_garment(&mut self) {
        match self.garment_place {
            GarmentPlace::InGripper => {
                let s = if self.grip_t.is_finite() {
                    ((self.t - self.grip_t) / CENTRING_TIME).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let nominal = self.cfg.garment.handle.inverse();
                let rel = if s >= 1.0 {
                    nominal
                } else {
                    crate::geom::pose(
                        self.grip_rel
                            .translation
                            .vector
                            .lerp(&nominal.translation.vector, s),
                        self.grip_rel.rotation.slerp(&nominal.rotation, s),
                    )
                };
                self.garment_pose = self.ee * rel;
            }
            GarmentPlace::OnPart => self.garment_pose = self.part.pose() * self.garment_rel,
            // Held at the foot, the shoe moves with it (the hand a tick behind the foot): the hand
            // holds it against the foot, which never pushes into it (seen when it stood still in
            // the world: a fidgeting foot moved 2 cm into it, and grasping it there started a
            // 37 N contact).
            GarmentPlace::HeldByUser if self.garment_at_part => {
                self.garment_pose = self.cfg.garment_in_front_of(self.part.pose());
            }
            GarmentPlace::OnStand | GarmentPlace::HeldByUser | GarmentPlace::Fallen => {}
        }
    }

    fn step_slip(&mut self, dt: f64) {
        self.slipping = self.garment_place == GarmentPlace::InGripper
            && self.contact.magnitude() > self.cfg.gripper.slip_force;
        if self.slipping {
            self.slip_acc += dt;
            if self.slip_acc >= self.cfg.gripper.slip_time {
                self.push(EventKind::SlippedOut);
                self.release_garment();
            }
        } else {
            self.slip_acc = (self.slip_acc - dt).max(0.0);
        }
    }

    /// What the robot perceives now.
    pub fn observe(&self) -> Observation {
        let holding =
            self.gripper == GripperState::Closed && self.garment_place == GarmentPlace::InGripper;
        let part = self.camera.part();
        let garment = self.camera.garment();
        let garment_est = if holding {
            Some(self.cfg.garment.garment_for_ee(&self.ee))
        } else {
            garment.map(|m| m.pose)
        };
        let insertion_estimate = match (part, garment_est) {
            (Some(f), Some(s)) => Some(self.cfg.garment.insertion(&s, &f.pose).depth),
            _ => None,
        };
        Observation {
            t: self.t,
            part,
            garment,
            ee_pose: self.ee,
            ee_vel: self.ee_vel,
            ee_omega: self.ee_omega,
            arm: *self.plant.state(),
            tau_measured: *self.plant.measured_torque(),
            wrist_force: self.wrist.0,
            wrist_moment: self.wrist.1,
            gripper: self.gripper,
            holding,
            slipping: self.slipping,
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
    pub fn part_pose(&self) -> Pose {
        *self.part.pose()
    }

    /// True foot velocity, m/s.
    pub fn part_velocity(&self) -> Vector3<f64> {
        self.part.velocity()
    }

    /// What the foot is doing.
    pub fn part_mode(&self) -> PartMode {
        self.part.mode()
    }

    /// Whether the user is fidgeting.
    pub fn part_fidgeting(&self) -> bool {
        self.part.fidgeting()
    }

    /// The pose the user holds the foot at when resting.
    pub fn part_rest_pose(&self) -> Pose {
        self.part.rest_pose()
    }

    /// True shoe pose.
    pub fn garment_pose(&self) -> Pose {
        self.garment_pose
    }

    /// Where the shoe is.
    pub fn garment_place(&self) -> GarmentPlace {
        self.garment_place
    }

    /// True insertion geometry of the shoe on the foot.
    pub fn insertion(&self) -> Insertion {
        self.ins
    }

    /// Whether the shoe is fitted (on the foot, deep and aligned), held or not.
    pub fn is_fitted(&self) -> bool {
        self.fitted
    }

    /// True contact-force magnitude, newtons.
    pub fn contact_force(&self) -> f64 {
        self.contact.magnitude()
    }

    /// True shoe–foot contact (force on the shoe, where it acts).
    pub fn contact(&self) -> Contact {
        self.contact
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
        *self.plant.state()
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

    /// Removes and returns what the user said since the last call (time, remark): the speech
    /// recognizer's output, a sensor channel the robot may read (unlike [`World::events`]).
    pub fn drain_heard(&mut self) -> std::vec::Drain<'_, (f64, UserRemark)> {
        self.user.said.drain(..)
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
        self.cfg.garment.ee_for_garment(&self.garment_pose)
    }

    /// The end-effector pose that holds the shoe at the entry pose of the foot's current pose.
    pub fn entry_ee_pose(&self) -> Pose {
        self.cfg
            .garment
            .ee_for_garment(&self.cfg.garment.entry_garment_pose(self.part.pose()))
    }

    /// The end-effector pose with the shoe fully fitted on the foot's current pose (depth 0.98,
    /// as the teacher demonstrates).
    pub fn fitted_ee_pose(&self) -> Pose {
        self.cfg
            .garment
            .ee_for_garment(&(self.part.pose() * Translation3::new(0.005, 0.0, 0.0)))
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
                ScareCause::Pushed => stats.scares_pushed += 1,
            }
        }
        EventKind::FidgetStarted => stats.fidgets += 1,
        EventKind::PartDropped => stats.drops += 1,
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
/// configuration (computed once).
pub fn home_pose() -> Pose {
    static HOME: std::sync::OnceLock<Pose> = std::sync::OnceLock::new();
    *HOME.get_or_init(|| {
        let robot = Robot::panda();
        let home = robot.home;
        ArmModel::new(robot).tool_pose(&home)
    })
}
