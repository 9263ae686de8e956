//! Mapping a ground action of the shoe domain to what the robot does: motion primitives at a speed,
//! or an utterance.
//!
//! | ground action | dispatch |
//! |---|---|
//! | `grasp_shoe ?s` | primitive `grasp_shoe` (then close the gripper) |
//! | `approach_foot ?s` | primitive `approach_foot` |
//! | `insert_foot ?s` | primitive `insert_foot` |
//! | `release_shoe ?s` | open the gripper, primitive `release_shoe` (up off the heel loop), then `retreat` |
//! | `inform` | say what the next motion will be |
//! | `ask_bring_foot` | ask the user to bring the foot back |
//! | `ask_hold_still` | ask the user to keep the foot still |

use crate::user::Speed;
use serde::{Deserialize, Serialize};

/// A learned motion primitive (one TP-HSMM each): the teacher's primitives of `tandem-sim`
/// (`grasp_shoe`, `approach_foot`, `insert_foot`, `release_shoe`, `retreat`).
pub use tandem_sim::Primitive;

/// What a ground action means for the robot.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Dispatch {
    /// Run the primitives in order at `speed`; `close_after` closes the gripper at the end (grasp),
    /// `open_first` opens it first (release).
    Motion {
        /// The schema (`grasp_shoe`, ...).
        schema: Schema,
        /// The speed the planner chose.
        speed: Speed,
        /// Primitives to run.
        primitives: Vec<Primitive>,
    },
    /// Say something.
    Say {
        /// The schema (`inform`, `ask_bring_foot`, `ask_hold_still`).
        schema: Schema,
    },
}

/// The action schemas of the shoe domain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Schema {
    /// `grasp_shoe ?s`.
    GraspShoe,
    /// `approach_foot ?s`.
    ApproachFoot,
    /// `insert_foot ?s`.
    InsertFoot,
    /// `release_shoe ?s`.
    ReleaseShoe,
    /// `inform`.
    Inform,
    /// `ask_bring_foot`.
    AskBringFoot,
    /// `ask_hold_still`.
    AskHoldStill,
}

impl Schema {
    /// The schema name in the domain.
    pub fn name(self) -> &'static str {
        match self {
            Schema::GraspShoe => "grasp_shoe",
            Schema::ApproachFoot => "approach_foot",
            Schema::InsertFoot => "insert_foot",
            Schema::ReleaseShoe => "release_shoe",
            Schema::Inform => "inform",
            Schema::AskBringFoot => "ask_bring_foot",
            Schema::AskHoldStill => "ask_hold_still",
        }
    }

    /// Whether this is a motion.
    pub fn is_motion(self) -> bool {
        matches!(
            self,
            Schema::GraspShoe | Schema::ApproachFoot | Schema::InsertFoot | Schema::ReleaseShoe
        )
    }

    /// What the robot says before doing this motion (used by `inform`), at `speed`.
    pub fn announce(self, speed: Option<Speed>) -> String {
        let how = match speed {
            Some(Speed::Slow) => " slowly",
            Some(Speed::Medium) => "",
            Some(Speed::Quick) => " quickly",
            None => "",
        };
        match self {
            Schema::GraspShoe => format!("I am going to pick up the shoe{how}."),
            Schema::ApproachFoot => format!("I will bring the shoe to your foot{how}."),
            Schema::InsertFoot => {
                format!("Now I will put the shoe on your foot{how}; keep it still, please.")
            }
            Schema::ReleaseShoe => format!("I will let go of the shoe and move away{how}."),
            Schema::Inform => "I will tell you what I do next.".into(),
            Schema::AskBringFoot => "Could you bring your foot back in front of me, please?".into(),
            Schema::AskHoldStill => "Please keep your foot still for a moment.".into(),
        }
    }
}

/// Error for a ground action the executive does not know.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "the executive does not know the ground action {0:?} (expected one of grasp_shoe/approach_foot/insert_foot/release_shoe with a speed, inform, ask_bring_foot, ask_hold_still)"
)]
pub struct UnknownAction(pub String);

/// Maps a ground action name (`approach_foot slow`, `inform`, ...) to its dispatch.
pub fn dispatch(ground_name: &str) -> Result<Dispatch, UnknownAction> {
    let lower = ground_name.to_ascii_lowercase();
    let mut parts = lower.split_whitespace();
    let schema_name = parts.next().unwrap_or("");
    let args: Vec<&str> = parts.collect();
    let unknown = || UnknownAction(ground_name.to_string());
    // The domain may spell names with '-' or '_'.
    let norm = schema_name.replace('-', "_");
    let schema = match norm.as_str() {
        "grasp_shoe" => Schema::GraspShoe,
        "approach_foot" => Schema::ApproachFoot,
        "insert_foot" => Schema::InsertFoot,
        "release_shoe" => Schema::ReleaseShoe,
        "inform" => Schema::Inform,
        "ask_bring_foot" => Schema::AskBringFoot,
        "ask_hold_still" => Schema::AskHoldStill,
        _ => return Err(unknown()),
    };
    if !schema.is_motion() {
        return Ok(Dispatch::Say { schema });
    }
    let speed = args
        .iter()
        .find_map(|a| Speed::from_name(a))
        .ok_or_else(unknown)?;
    let primitives = match schema {
        Schema::GraspShoe => vec![Primitive::GraspShoe],
        Schema::ApproachFoot => vec![Primitive::ApproachFoot],
        Schema::InsertFoot => vec![Primitive::InsertFoot],
        Schema::ReleaseShoe => vec![Primitive::ReleaseShoe, Primitive::Retreat],
        _ => return Err(unknown()),
    };
    Ok(Dispatch::Motion {
        schema,
        speed,
        primitives,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_every_schema() {
        assert_eq!(
            dispatch("approach_foot slow").unwrap(),
            Dispatch::Motion {
                schema: Schema::ApproachFoot,
                speed: Speed::Slow,
                primitives: vec![Primitive::ApproachFoot]
            }
        );
        match dispatch("RELEASE-SHOE quick").unwrap() {
            Dispatch::Motion {
                primitives, speed, ..
            } => {
                assert_eq!(primitives, vec![Primitive::ReleaseShoe, Primitive::Retreat]);
                assert_eq!(speed, Speed::Quick);
            }
            d => panic!("{d:?}"),
        }
        assert_eq!(
            dispatch("inform").unwrap(),
            Dispatch::Say {
                schema: Schema::Inform
            }
        );
        assert!(dispatch("ask_hold_still").is_ok());
        assert!(dispatch("ask_bring_foot").is_ok());
        assert!(dispatch("insert_foot").is_err(), "motion without speed");
        assert!(dispatch("dance fast").is_err());
        assert!(dispatch("").is_err());
        assert!(
            Schema::InsertFoot
                .announce(Some(Speed::Slow))
                .contains("slowly")
        );
    }
}
