//! The robot boundary: what the executive gets from a robot and what it sends to one.
//!
//! A [`Robot`] gives what a real arm's drivers and sensors give — timestamped joint positions,
//! velocities and torques, the wrist wrench, the gripper's state, the perceived foot and shoe poses
//! (possibly missing or late), what the user said — as one [`Observation`] per control tick, and
//! takes what a real arm takes: joint torques and a gripper command every tick ([`Robot::step`]),
//! and utterances ([`Robot::say`]). Everything the executive knows beforehand is the *nominal*
//! [`RobotInfo`]: the controller's URDF model, the control period, the task's shoe geometry and
//! where the foot and the shoe usually are.
//!
//! Two implementations: [`SimRobot`], the in-process simulation of `tandem-sim`, and the ROS 2
//! node's (`tandem-ros`), which reads the same quantities from topics. Ground truth — was the
//! shoe really fitted, did the user get scared, was a safety bound crossed — is not part of the
//! boundary: it belongs to the simulation's evaluator ([`GroundTruth`]), which only the in-process
//! simulation offers ([`Robot::truth`]) and which the experiments read; the control path never
//! asks it.

use crate::log::{EpisodeLog, Record};
use crate::monitor::{MonitorConfig, SafetyCheck};
use nalgebra::Vector3;
use tandem_control::Vector7;
use tandem_sim::world::{ArmCommand, Command, GripperCommand, Observation, Utterance, World};
use tandem_sim::{EventKind, GarmentGeometry, Pose, UserRemark, WorldConfig};

/// What the executive knows of the robot and the task before it starts: nominal values, never
/// the plant's truth.
#[derive(Clone, Debug)]
pub struct RobotInfo {
    /// The controller's model of the arm (from its URDF).
    pub robot: tandem_control::Robot,
    /// The control period, seconds (1 ms).
    pub dt: f64,
    /// The task's shoe geometry (its length, the handle the gripper holds).
    pub garment: GarmentGeometry,
    /// Where the foot usually rests (used until the camera has seen it).
    pub part_rest: Pose,
    /// Where the shoe usually stands (used until the camera has seen it).
    pub garment_stand: Pose,
    /// How long the gripper takes to open or close, seconds.
    pub gripper_move_time: f64,
    /// The nominal payload of a held shoe: mass (kg) and centre of mass in the tool frame (m),
    /// until the wrist sensor has weighed it.
    pub payload_prior: Option<(f64, Vector3<f64>)>,
    /// The camera's capture period, seconds (the foot and shoe estimates' filters are set by it).
    pub camera_period: f64,
}

impl RobotInfo {
    /// The nominal knowledge for `robot` in a world configured by `cfg` (its scene is the layout
    /// the robot was set up in, its shoe the task's).
    pub fn nominal(robot: tandem_control::Robot, cfg: &WorldConfig) -> RobotInfo {
        RobotInfo {
            robot,
            dt: cfg.dt,
            garment: cfg.garment,
            part_rest: cfg.scene.part_rest,
            garment_stand: cfg.scene.garment_stand,
            gripper_move_time: cfg.gripper.move_time,
            payload_prior: Some((cfg.plant.garment_mass, cfg.garment.com_in_tool())),
            camera_period: f64::from(cfg.perception.period_ticks) * cfg.dt,
        }
    }
}

/// Why a robot cannot go on.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// No sensor data for longer than the watchdog allows.
    #[error("robot silent for {ms:.0} ms ({what})")]
    Silent {
        /// How long nothing came, milliseconds.
        ms: f64,
        /// Which stream went silent.
        what: String,
    },
    /// The executive's commands came too late too often: the boundary held instead of them on
    /// `late` of the last `of` control ticks.
    #[error("executive overrun: {late} of the last {of} commands came after the deadline")]
    Overrun {
        /// Late commands in the window.
        late: u32,
        /// The window, ticks.
        of: u32,
    },
    /// The transport failed.
    #[error("robot link: {0}")]
    Link(String),
    /// Told to stop (SIGINT).
    #[error("interrupted")]
    Interrupted,
}

/// The robot boundary (see the module doc).
pub trait Robot {
    /// The nominal knowledge the executive starts from.
    fn info(&self) -> &RobotInfo;
    /// The robot's clock, seconds (the stamp of the latest snapshot).
    fn time(&self) -> f64;
    /// The latest sensor snapshot (encoders, torque sensors, wrist wrench, gripper, camera).
    fn observe(&self) -> Observation;
    /// Sends one control tick's joint torques (N m) and gripper command, and returns when the
    /// next snapshot is there; `Err` when the robot can no longer be driven (it then holds still).
    fn step(&mut self, tau: &Vector7, gripper: GripperCommand) -> Result<(), RobotError>;
    /// Says something to the user (the asks are requests the user may follow).
    fn say(&mut self, u: &Utterance);
    /// What the user said since the last call (the speech recognizer's output), with times.
    fn heard(&mut self) -> Vec<(f64, UserRemark)>;
    /// The simulation's evaluator, when the robot is a simulation that has one (never on a
    /// real robot; never read by the control path).
    fn truth(&mut self) -> Option<&mut dyn GroundTruth> {
        None
    }
    /// The joint torques the robot's side applied for the last [`Robot::step`], when a layer of
    /// its own may have replaced the executive's (a boundary's hold when the command came late,
    /// its command limits); `None`: applied as sent. The low level's disturbance observer takes
    /// this, so that a torque the arm never got is not mistaken for a disturbance.
    fn applied(&self) -> Option<Vector7> {
        None
    }
}

/// What a recorder sees of the control loop: every tick's observation with the command sent
/// for it, and every primitive's targets (the product Gaussians of its HSMM states for the
/// current frames) with their state sequence (the LQT reference). A rosbag2 recorder
/// (`tandem-ros`) implements it; speech and status it reads from the episode log's listener.
pub trait Tap {
    /// After a tick: the new observation, the joint torques and the gripper command sent.
    fn tick(&mut self, obs: &Observation, tau: &Vector7, gripper: GripperCommand);
    /// A primitive's targets were set or updated (the foot moved) at time `t`.
    fn primitive(
        &mut self,
        t: f64,
        name: &str,
        targets: &[tandem_control::PoseTarget],
        seq: &[usize],
    );
}

/// The ground truth of an episode, for the evaluator's side: logs, traces, experiment tables.
pub trait GroundTruth {
    /// After a tick: logs what happened in the world (user events, safety violations as they
    /// start) into the episode log.
    fn log_tick(&mut self, log: &mut EpisodeLog);
    /// The true foot pose (for report traces).
    fn part_pose(&self) -> Pose;
    /// The last tick's safety record: end-effector speed, true distance to the foot, contact
    /// force.
    fn safety_record(&self) -> tandem_sim::world::SafetyRecord;
    /// The episode's evaluation so far.
    fn evaluation(&self) -> Evaluation;
}

/// An episode's ground truth, as the evaluator sees it.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Evaluation {
    /// The shoe is on the foot and released.
    pub fitted: bool,
    /// The user's scares.
    pub scares: usize,
    /// The user's pull-offs.
    pub pull_offs: usize,
    /// Ticks above a safety bound.
    pub violations: usize,
    /// Highest end-effector speed near the foot, m/s.
    pub max_speed_near_part: f64,
    /// Highest contact force, N.
    pub max_force: f64,
}

/// The in-process simulation as a robot: the world of `tandem-sim`, stepped one tick per
/// command, with its evaluator (an independent [`SafetyCheck`] on the world's ground truth, the
/// world's events narrated into the log).
pub struct SimRobot {
    /// The world.
    pub world: World,
    info: RobotInfo,
    last: tandem_sim::world::SafetyRecord,
    safety: SafetyCheck,
    cfg: MonitorConfig,
    violations_logged: usize,
    violating: Option<&'static str>,
    /// The body part's and the garment's names in the narration.
    names: (String, String),
}

impl SimRobot {
    /// The robot of `world`; the safety bounds of `cfg` are the evaluator's.
    pub fn new(world: World, cfg: MonitorConfig) -> SimRobot {
        let info = RobotInfo::nominal(world.robot().clone(), world.config());
        let last = world.safety();
        SimRobot {
            world,
            info,
            last,
            safety: SafetyCheck::default(),
            cfg,
            violations_logged: 0,
            violating: None,
            names: ("body part".into(), "garment".into()),
        }
    }

    /// The robot of `world` for the task package `task`: its monitors' bounds are the
    /// evaluator's, its world's entity names the narration's.
    pub fn for_task(world: World, task: &crate::task::TaskPackage) -> SimRobot {
        let mut r = SimRobot::new(world, task.monitors);
        let (part, garment) = task.entity_names();
        r.names = (part.to_string(), garment.to_string());
        r
    }
}

impl SimRobot {
    /// One tick under any world command (the ROS robot node's driver hold uses the world's own
    /// hold), with the evaluator's bookkeeping as [`Robot::step`].
    pub fn step_world(&mut self, cmd: &Command) {
        self.last = self.world.step(cmd);
    }
}

impl<R: Robot + ?Sized> Robot for &mut R {
    fn info(&self) -> &RobotInfo {
        (**self).info()
    }
    fn time(&self) -> f64 {
        (**self).time()
    }
    fn observe(&self) -> Observation {
        (**self).observe()
    }
    fn step(&mut self, tau: &Vector7, gripper: GripperCommand) -> Result<(), RobotError> {
        (**self).step(tau, gripper)
    }
    fn say(&mut self, u: &Utterance) {
        (**self).say(u)
    }
    fn heard(&mut self) -> Vec<(f64, UserRemark)> {
        (**self).heard()
    }
    fn truth(&mut self) -> Option<&mut dyn GroundTruth> {
        (**self).truth()
    }
    fn applied(&self) -> Option<Vector7> {
        (**self).applied()
    }
}

impl Robot for SimRobot {
    fn info(&self) -> &RobotInfo {
        &self.info
    }

    fn time(&self) -> f64 {
        self.world.time()
    }

    fn observe(&self) -> Observation {
        self.world.observe()
    }

    fn step(&mut self, tau: &Vector7, gripper: GripperCommand) -> Result<(), RobotError> {
        self.last = self.world.step(&Command {
            arm: ArmCommand::Torques(*tau),
            gripper,
        });
        Ok(())
    }

    fn say(&mut self, u: &Utterance) {
        self.world.say(u);
    }

    fn heard(&mut self) -> Vec<(f64, UserRemark)> {
        self.world.drain_heard().collect()
    }

    fn truth(&mut self) -> Option<&mut dyn GroundTruth> {
        Some(self)
    }
}

impl GroundTruth for SimRobot {
    fn log_tick(&mut self, log: &mut EpisodeLog) {
        let rec = self.last;
        // A violation is logged when it starts (a run of ticks above the same bound is one
        // entry), at most 50 per episode; every tick is counted.
        let crossed =
            self.safety
                .check(&self.cfg, rec.ee_speed, rec.dist_to_part, rec.contact_force);
        let onset = crossed.is_some_and(|(w, _, _)| self.violating != Some(w));
        self.violating = crossed.map(|c| c.0);
        if let Some((what, value, bound)) = crossed
            && onset
            && self.violations_logged < 50
        {
            self.violations_logged += 1;
            log.push(
                rec.t,
                Record::SafetyViolation {
                    what: what.to_string(),
                    value,
                    bound,
                },
            );
        }
        let events: Vec<_> = self.world.drain_events().collect();
        for e in events {
            if let Some(mut text) = describe_event(&e.kind, &self.names.0, &self.names.1) {
                if e.kind == EventKind::GraspFailed
                    && let Some(why) = self.world.last_grasp_failure()
                {
                    text = format!("{text}: {}", describe_grasp_failure(&why, &self.names.1));
                }
                log.push(e.t, Record::UserEvent { event: text });
            }
        }
    }

    fn part_pose(&self) -> Pose {
        self.world.part_pose()
    }

    fn safety_record(&self) -> tandem_sim::world::SafetyRecord {
        self.last
    }

    fn evaluation(&self) -> Evaluation {
        let w = &self.world;
        let s = w.stats();
        Evaluation {
            fitted: w.is_fitted()
                && w.gripper() != tandem_sim::world::GripperState::Closed
                && w.garment_place() == tandem_sim::GarmentPlace::OnPart,
            scares: s.scares as usize,
            pull_offs: s.pull_offs as usize,
            violations: self.safety.violations,
            max_speed_near_part: self.safety.max_speed_near_part,
            max_force: self.safety.max_force,
        }
    }
}

/// Why a grasp failed, for the narration (ground truth of the world, like every world event).
fn describe_grasp_failure(f: &tandem_sim::GraspFailure, garment: &str) -> String {
    use tandem_sim::GraspFailure as G;
    match f {
        G::NotGraspable => format!("the {garment} cannot be grasped there"),
        G::NotAtHandle { pos_err, ang_err } => format!(
            "{:.1} cm and {:.0} deg from the handle",
            100.0 * pos_err,
            ang_err.to_degrees()
        ),
        G::TooFast { speed } => format!("the gripper moved at {speed:.2} m/s"),
        G::Injected => "injected fault".into(),
        G::Slipped => format!("the {garment} slipped"),
    }
}

/// Narration text for a world event (ground truth about the user; `None` for internal ones),
/// naming the world's body part and garment as the task package does.
pub fn describe_event(k: &EventKind, part: &str, garment: &str) -> Option<String> {
    use tandem_sim::{AskKind, ScareCause};
    let ask = |a: &AskKind| match a {
        AskKind::BringPart => format!("bring the {part} back"),
        AskKind::HoldStill => "hold still".to_string(),
    };
    Some(match k {
        EventKind::Scared(ScareCause::TooFast) => {
            format!("startled by the speed: jerks the {part} away")
        }
        EventKind::Scared(ScareCause::Pushed) => {
            format!("hurt by the push of the {garment}: pulls the {part} away")
        }
        EventKind::Scared(ScareCause::Unannounced) => {
            format!("startled by an unannounced motion: jerks the {part} away")
        }
        EventKind::FidgetStarted => format!("gets tired and starts moving the {part} about"),
        EventKind::FidgetEnded => format!("keeps the {part} still again"),
        EventKind::PartDropped => format!("lets the tired {part} sink"),
        EventKind::CameBackUnasked => format!("brings the {part} back unasked"),
        EventKind::Informed => return None,
        EventKind::Answered(q) => format!("answers the question about {}", q.name()),
        EventKind::WillComply(a) => format!("will {}", ask(a)),
        EventKind::Refused(a) => format!("does not {}", ask(a)),
        EventKind::Complied(a) => format!("complies: {}", ask(a)),
        EventKind::PulledOff { part_away } => {
            if *part_away {
                format!("pulls the {garment} off and takes the {part} away")
            } else {
                format!("pulls the {garment} off, keeps the {part} close")
            }
        }
        EventKind::Grasped => format!("(gripper: {garment} grasped)"),
        EventKind::GraspFailed => "(gripper: grasp failed)".into(),
        EventKind::Released => format!("(gripper: {garment} released)"),
        EventKind::Fitted => format!("(the {garment} is on)"),
        EventKind::SlippedOut => format!("(the {garment} slipped out of the gripper)"),
        EventKind::GarmentFell => format!("(the {garment} fell)"),
        EventKind::PickedUp => format!("picks the fallen {garment} up"),
        EventKind::PartJumped => format!("the {part} jumps sideways"),
        EventKind::GripperStuck => "(fault: the gripper is stuck)".into(),
    })
}
