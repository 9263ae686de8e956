//! # tandem-sim
//!
//! The simulated dressing world of tandem (after Canal, Pignat, Alenyà, Calinon, Torras,
//! ICRA 2018): a garment slid onto a body part along the part's x axis. A 7-DoF arm with a
//! gripper, the garment, the user's body part as a 6-D pose that drifts, trembles, jerks away,
//! sinks and comes back, a simulated user who reacts to the robot's speed and verbosity, a camera
//! with noise, latency and drop-outs, and a teacher that gives kinesthetic demonstrations of each
//! motion primitive. [`WorldConfig`] says which world: its defaults are a shoe and a foot, and a
//! task package's world file (a partial [`WorldConfig`] in TOML) makes it another, e.g. a hat and a
//! head (`tasks/hat/world.toml`). One body part and one garment per world.
//!
//! The world knows nothing of planners, learned models or task packages.
//!
//! Main types:
//! - [`World`]: `World::new(config, profile, params, faults, seed)`, [`World::step`] (one 1 kHz
//!   tick under a [`Command`]: joint torques or a Cartesian command for the operational-space
//!   controller of `tandem-control`, plus a gripper command), [`World::say`] (an [`Utterance`]),
//!   [`World::observe`] (the noisy, delayed [`Observation`] the executive sees), ground-truth
//!   accessors, [`Event`]s and [`Stats`], and the per-tick [`SafetyRecord`] (end-effector speed,
//!   distance to the body part, contact-force proxy).
//! - [`WorldConfig`]: the scene, the ranges of random scenes ([`WorldConfig::randomized`]), the
//!   garment's geometry ([`GarmentGeometry`]: length, grasp handle, entry clearance, centre of
//!   mass, release direction), the contact, the part's motion ([`PartConfig`]), camera, gripper,
//!   plant.
//! - [`UserProfile`] (true speed preference and verbosity) and [`UserParams`] (all reaction rates
//!   and probabilities; the defaults are the simulated population, deliberately not the planner's
//!   model): see [`user`] for the hazard model.
//! - [`Faults`]: perception drop-out bursts, failed grasps, a body part that jumps during
//!   insertion, a stuck gripper.
//! - [`Teacher`]: kinesthetic demonstrations ([`Demo`]) of each [`Primitive`] role (grasp,
//!   approach, insert, release, retreat) in varied scenes (drawn from [`TeacherConfig`]'s
//!   ranges, for a [`GarmentGeometry`]), with the task frames robot / part / garment ([`FramePose`] = {A, b, q}) at each step; [`reach`] checks them
//!   against the Panda's inverse kinematics.
//! - [`garment`]: frames, insertion depth and contact-force proxy; [`part`]: the body part's
//!   motion; [`perception`]: the camera; [`scripted`]: a simple scripted controller for tests and
//!   benches.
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
pub use events::{
    AskKind, Event, EventKind, GraspFailure, Question, ScareCause, Stats, UserRemark,
};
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
