//! Mapping a ground action to what the robot does: motion primitives at a speed, with gripper and
//! alignment steps, or an utterance.
//!
//! The mapping is the task package's data (`[actions]` of `task.toml`, [`crate::task::ActionSpec`]),
//! bound once per grounded task into a per-action table ([`crate::task::TaskPackage::bind`],
//! [`crate::task::BoundTask`]): the executive looks an action up by its index and never parses its
//! name. The shoe package's table:
//!
//! | ground action | dispatch |
//! |---|---|
//! | `grasp_shoe ?s` | open the gripper if closed, primitive `grasp_shoe`, align to the grasp pose, close |
//! | `approach_foot ?s` | primitive `approach_foot`, align the shoe to the foot's entry pose |
//! | `insert_foot ?s` | primitive `insert_foot` |
//! | `release_shoe ?s` | open the gripper, primitive `release_shoe` (up off the heel loop), then `retreat` |
//! | `inform` | say what the next motion will be |
//! | `ask_bring_foot` | ask the user to bring the foot back, wait until it is not away |
//! | `ask_hold_still` | ask the user to keep the foot still, wait until it does not move |

/// A learned motion primitive (one TP-HSMM each): the teacher's primitives of `tandem-sim`
/// (`grasp_shoe`, `approach_foot`, `insert_foot`, `release_shoe`, `retreat`).
pub use tandem_sim::Primitive;

pub use crate::task::{
    ActionSpec, BoundAction, BoundTask, GripperStep, MotionStep, Request, SayKind,
};
