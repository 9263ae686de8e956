//! # tandem-sim
//!
//! The simulated shoe-fitting world of tandem (after Canal, Pignat, Alenyà, Calinon, Torras,
//! ICRA 2018): a 7-DoF arm with a gripper, a shoe, the user's foot as a 6-D pose that drifts,
//! trembles, jerks away, sinks and comes back, a simulated user who reacts to the robot's speed and
//! verbosity, a camera with noise, latency and drop-outs, and a teacher that gives kinesthetic
//! demonstrations of each motion primitive.
//!
//! The world knows nothing of planners or learned models.
#![warn(missing_docs)]

pub mod config;
pub mod error;
pub mod events;
pub mod foot;
pub mod geom;
pub mod perception;
pub mod scripted;
pub mod shoe;
pub mod teacher;
pub mod user;
pub mod world;

pub use config::{GripperConfig, Scene, SceneRanges, WorldConfig};
pub use error::SimError;
pub use events::{AskKind, Event, EventKind, ScareCause, Stats};
pub use foot::{FootConfig, FootMode};
pub use geom::{FramePose, Pose};
pub use perception::{Measurement, PerceptionConfig};
pub use shoe::{ContactModel, Insertion, ShoeGeometry, ShoePlace};
pub use teacher::{Demo, FRAME_NAMES, N_FRAMES, Primitive, Teacher, TeacherConfig};
pub use user::{SpeedPref, UserParams, UserProfile};
pub use world::{
    ArmCommand, Command, DropoutBurst, Faults, GripperCommand, GripperState, Observation,
    SafetyRecord, Utterance, World, home_pose, pose_from_control, pose_to_control,
};
