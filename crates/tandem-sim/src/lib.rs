//! # tandem-sim
//!
//! The simulated shoe-fitting world of tandem (after Canal, Pignat, Alenyà, Calinon, Torras,
//! ICRA 2018): a 7-DoF arm with a gripper, a shoe, the user's foot as a 6-D pose that drifts,
//! trembles, jerks away, sinks and comes back, a simulated user who reacts to the robot's speed and
//! verbosity, a camera with noise, latency and drop-outs, and a teacher that gives kinesthetic
//! demonstrations of each motion primitive.
//!
//! The world knows nothing of planners or learned models.
//!
//! Main types:
//! - [`World`]: `World::new(config, profile, params, faults, seed)`, [`World::step`] (one 1 kHz
//!   tick under a [`Command`]: joint torques or a Cartesian command for the operational-space
//!   controller of `tandem-control`, plus a gripper command), [`World::say`] (an [`Utterance`]),
//!   [`World::observe`] (the noisy, delayed [`Observation`] the executive sees), ground-truth
//!   accessors, [`Event`]s and [`Stats`], and the per-tick [`SafetyRecord`] (end-effector speed,
//!   distance to the foot, contact-force proxy).
//! - [`UserProfile`] (true speed preference and verbosity) and [`UserParams`] (all reaction rates
//!   and probabilities; the defaults are the simulated population, deliberately not the planner's
//!   model): see [`user`] for the hazard model.
//! - [`Faults`]: perception drop-out bursts, failed grasps, a foot that jumps during insertion, a
//!   stuck gripper.
//! - [`Teacher`]: kinesthetic demonstrations ([`Demo`]) of each [`Primitive`] in varied scenes, with
//!   the task frames robot / foot / shoe ([`FramePose`] = {A, b, q}) at each step; [`reach`] checks
//!   them against the Panda's inverse kinematics.
//! - [`garment`]: frames, insertion depth and contact-force proxy; [`part`]: the body part's motion;
//!   [`perception`]: the camera; [`scripted`]: a simple scripted controller for tests and benches.
//!
//! ```
//! use tandem_sim::{Faults, UserParams, UserProfile, World, WorldConfig};
//! use tandem_sim::scripted::Scripted;
//! let mut world = World::new(WorldConfig::default(), UserProfile::default(), UserParams::calm(),
//!                            Faults::default(), 42).unwrap();
//! let mut ctrl = Scripted::new(0.2);
//! while world.time() < 2.0 {
//!     let cmd = ctrl.command(&world);
//!     let safety = world.step(&cmd);
//!     assert!(safety.ee_speed.is_finite());
//! }
//! let obs = world.observe();
//! assert!(obs.part.is_some() || world.perception_dropout());
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod error;
pub mod events;
pub mod garment;
pub mod geom;
pub mod part;
pub mod perception;
pub mod plant;
pub mod reach;
pub mod scripted;
pub mod teacher;
pub mod user;
pub mod world;

pub use config::{GripperConfig, Scene, SceneRanges, WorldConfig};
pub use error::SimError;
pub use events::{AskKind, Event, EventKind, GraspFailure, ScareCause, Stats, UserRemark};
pub use garment::{Contact, ContactModel, GarmentGeometry, GarmentPlace, Insertion};
pub use geom::{FramePose, Pose};
pub use part::{PartConfig, PartMode};
pub use perception::{Measurement, PerceptionConfig};
pub use plant::{DEFAULT_MODEL_ERROR, Plant, PlantConfig, PlantTruth};
pub use teacher::{Demo, FRAME_NAMES, N_FRAMES, Primitive, Teacher, TeacherConfig};
pub use user::{Speed, UserParams, UserProfile};
pub use world::{
    ArmCommand, Command, DropoutBurst, Faults, GripperCommand, GripperState, Observation,
    SafetyRecord, Utterance, World, home_pose,
};
