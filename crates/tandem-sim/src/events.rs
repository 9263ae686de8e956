//! Ground-truth events of the world, for logs, tests and experiment tables (the robot does not see
//! these; it sees [`crate::Observation`]s).

use serde::{Deserialize, Serialize};

/// Why the user was startled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ScareCause {
    /// The end-effector moved faster than the user's comfort speed near the foot.
    TooFast,
    /// An informative user was not told before the motion started.
    Unannounced,
    /// The shoe pushed on the foot harder than the user tolerates.
    Pushed,
}

/// Which request the user heard.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum AskKind {
    /// "Please bring your foot back."
    BringPart,
    /// "Please keep your foot still."
    HoldStill,
}

/// A question the robot asks the user about their preferences (the two factors of Canal et al.'s
/// user model, ICRA 2018: preferred speed alpha_u and verbosity beta_u). The answer comes back as
/// a [`UserRemark`] through the speech recognizer, like every other thing the user says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Question {
    /// "How fast would you like me to move?"
    Speed = 0,
    /// "Shall I tell you what I am going to do before each move?"
    Verbosity = 1,
}

impl Question {
    /// Every question.
    pub const ALL: [Question; 2] = [Question::Speed, Question::Verbosity];

    /// What the robot says.
    pub fn text(self) -> &'static str {
        match self {
            Question::Speed => {
                "How fast would you like me to move: slowly, at a normal pace, or quickly?"
            }
            Question::Verbosity => "Shall I tell you what I am going to do before each move?",
        }
    }

    /// Snake-case name, for logs and files.
    pub fn name(self) -> &'static str {
        match self {
            Question::Speed => "speed",
            Question::Verbosity => "verbosity",
        }
    }

    /// The question a sentence is (exact text, case and surrounding blanks ignored).
    pub fn of_text(text: &str) -> Option<Question> {
        let t = text.trim();
        Question::ALL
            .into_iter()
            .find(|q| q.text().eq_ignore_ascii_case(t))
    }
}

/// Something the user says that a speech recognizer picks up (what the robot *hears*: unlike the
/// ground-truth [`EventKind`]s, remarks are a sensor channel, [`crate::World::drain_heard`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum UserRemark {
    /// "You don't need to tell me every time": annoyance after an inform.
    NoNeedToTell,
    /// "What are you doing?": confusion when a motion starts unannounced.
    WhatAreYouDoing,
    /// "Too fast!": a user startled by a fast motion.
    TooFast,
    /// "You can go a bit faster": a user tired by a slow motion.
    GoFaster,
    /// "Slowly, please": the answer to [`Question::Speed`] of a user who says they like slow.
    AnswerSlow,
    /// "At a normal pace": the answer to [`Question::Speed`] for medium.
    AnswerMedium,
    /// "Quickly, please": the answer to [`Question::Speed`] for quick.
    AnswerQuick,
    /// "Yes, please tell me": the answer to [`Question::Verbosity`] of an informative user.
    AnswerTellMe,
    /// "No, just go ahead": the answer to [`Question::Verbosity`] of a non-informative user.
    AnswerDontTell,
    /// "As you like": an answer that says nothing.
    AnswerAsYouLike,
}

impl UserRemark {
    /// Every remark.
    pub const ALL: [UserRemark; 10] = [
        UserRemark::NoNeedToTell,
        UserRemark::WhatAreYouDoing,
        UserRemark::TooFast,
        UserRemark::GoFaster,
        UserRemark::AnswerSlow,
        UserRemark::AnswerMedium,
        UserRemark::AnswerQuick,
        UserRemark::AnswerTellMe,
        UserRemark::AnswerDontTell,
        UserRemark::AnswerAsYouLike,
    ];

    /// The answer to [`Question::Speed`] naming speed `k` (0 slow, 1 medium, 2 quick; larger
    /// is quick).
    pub fn speed_answer(k: usize) -> UserRemark {
        match k {
            0 => UserRemark::AnswerSlow,
            1 => UserRemark::AnswerMedium,
            _ => UserRemark::AnswerQuick,
        }
    }

    /// The answer to [`Question::Verbosity`] of a person who wants to be told (`true`) or not.
    pub fn verbosity_answer(informative: bool) -> UserRemark {
        if informative {
            UserRemark::AnswerTellMe
        } else {
            UserRemark::AnswerDontTell
        }
    }

    /// The speed an answer names (0 slow, 1 medium, 2 quick), if it names one.
    pub fn answered_speed(self) -> Option<usize> {
        match self {
            UserRemark::AnswerSlow => Some(0),
            UserRemark::AnswerMedium => Some(1),
            UserRemark::AnswerQuick => Some(2),
            _ => None,
        }
    }

    /// Whether an answer says the person wants to be told, if it says either.
    pub fn answered_informative(self) -> Option<bool> {
        match self {
            UserRemark::AnswerTellMe => Some(true),
            UserRemark::AnswerDontTell => Some(false),
            _ => None,
        }
    }

    /// Whether this is an answer to a [`Question`] (not a remark on what the robot does).
    pub fn is_answer(self) -> bool {
        !matches!(
            self,
            UserRemark::NoNeedToTell
                | UserRemark::WhatAreYouDoing
                | UserRemark::TooFast
                | UserRemark::GoFaster
        )
    }

    /// What the user says.
    pub fn text(self) -> &'static str {
        match self {
            UserRemark::NoNeedToTell => "you don't need to tell me every time",
            UserRemark::WhatAreYouDoing => "what are you doing?",
            UserRemark::TooFast => "too fast!",
            UserRemark::GoFaster => "you can go a bit faster",
            UserRemark::AnswerSlow => "slowly, please",
            UserRemark::AnswerMedium => "at a normal pace",
            UserRemark::AnswerQuick => "quickly, please",
            UserRemark::AnswerTellMe => "yes, please tell me",
            UserRemark::AnswerDontTell => "no, just go ahead",
            UserRemark::AnswerAsYouLike => "as you like",
        }
    }

    /// Snake-case name, for logs and files.
    pub fn name(self) -> &'static str {
        match self {
            UserRemark::NoNeedToTell => "no_need_to_tell",
            UserRemark::WhatAreYouDoing => "what_are_you_doing",
            UserRemark::TooFast => "too_fast",
            UserRemark::GoFaster => "go_faster",
            UserRemark::AnswerSlow => "answer_slow",
            UserRemark::AnswerMedium => "answer_medium",
            UserRemark::AnswerQuick => "answer_quick",
            UserRemark::AnswerTellMe => "answer_tell_me",
            UserRemark::AnswerDontTell => "answer_dont_tell",
            UserRemark::AnswerAsYouLike => "answer_as_you_like",
        }
    }
}

/// Why a grasp failed (see [`crate::World::last_grasp_failure`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum GraspFailure {
    /// The shoe is not where it can be grasped (already held, or on the floor).
    NotGraspable,
    /// The end-effector was too far from the grasp pose (errors in metres and radians).
    NotAtHandle {
        /// Position error, metres.
        pos_err: f64,
        /// Orientation error, radians.
        ang_err: f64,
    },
    /// The end-effector was moving too fast when the fingers closed, m/s.
    TooFast {
        /// End-effector speed, m/s.
        speed: f64,
    },
    /// An injected fault ([`crate::Faults::grasp_fails`]).
    Injected,
    /// A natural slip (probability `gripper.grasp_slip_prob`).
    Slipped,
}

/// Something that happened in the world.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum EventKind {
    /// The user was startled and jerks the foot away.
    Scared(ScareCause),
    /// The tired user started moving the foot about.
    FidgetStarted,
    /// The user stopped fidgeting on their own.
    FidgetEnded,
    /// The tired user let the foot sink.
    PartDropped,
    /// The user brought the foot back without being asked.
    CameBackUnasked,
    /// The user heard an inform utterance.
    Informed,
    /// The user was asked about their preferences and answered.
    Answered(Question),
    /// The user will comply with a request (the reaction follows after the reaction time).
    WillComply(AskKind),
    /// The user does not comply with a request.
    Refused(AskKind),
    /// The user's reaction to a request starts now.
    Complied(AskKind),
    /// The user pulled the fitted shoe off; `foot_away`: the foot goes away too.
    PulledOff {
        /// Whether the foot is withdrawn as well.
        part_away: bool,
    },
    /// The gripper closed on the shoe and holds it.
    Grasped,
    /// The gripper closed but did not get the shoe (pose, speed, or an injected fault).
    GraspFailed,
    /// The gripper opened and let the shoe go.
    Released,
    /// The shoe became fitted on the foot.
    Fitted,
    /// The shoe slipped out of the gripper under a large contact force.
    SlippedOut,
    /// The shoe fell to the floor.
    GarmentFell,
    /// The user picked the fallen shoe up and holds it out.
    PickedUp,
    /// The foot jumped (injected fault).
    PartJumped,
    /// The gripper is stuck from now on (injected fault).
    GripperStuck,
}

/// A time-stamped event.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Simulated time, seconds.
    pub t: f64,
    /// What happened.
    pub kind: EventKind,
}

/// Counters over an episode (ground truth).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stats {
    /// Scares for any cause.
    pub scares: u32,
    /// Scares caused by a fast robot.
    pub scares_fast: u32,
    /// Scares caused by an unannounced motion.
    pub scares_unannounced: u32,
    /// Withdrawals caused by a push of the shoe above the user's comfort.
    pub scares_pushed: u32,
    /// Fidget episodes.
    pub fidgets: u32,
    /// Foot drops.
    pub drops: u32,
    /// Requests complied with.
    pub complied: u32,
    /// Requests refused.
    pub refused: u32,
    /// Pull-offs after a fit.
    pub pull_offs: u32,
    /// Successful grasps.
    pub grasps: u32,
    /// Failed grasps.
    pub grasp_failures: u32,
    /// Times the shoe became fitted.
    pub fits: u32,
    /// Shoe slipped out of the gripper.
    pub slips: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn questions_and_remarks_are_told_apart_by_their_texts() {
        // A speech topic carries only text: each question and each remark must be recognisable.
        for q in Question::ALL {
            assert_eq!(Question::of_text(q.text()), Some(q));
            assert_eq!(
                Question::of_text(&format!("  {}\n", q.text().to_uppercase())),
                Some(q)
            );
        }
        let texts: std::collections::BTreeSet<&str> =
            UserRemark::ALL.iter().map(|r| r.text()).collect();
        assert_eq!(texts.len(), UserRemark::ALL.len());
        for r in UserRemark::ALL {
            assert_eq!(Question::of_text(r.text()), None);
            let named = r.answered_speed().is_some() || r.answered_informative().is_some();
            assert_eq!(
                named || r == UserRemark::AnswerAsYouLike,
                r.is_answer(),
                "{r:?}"
            );
        }
        for k in 0..3 {
            assert_eq!(UserRemark::speed_answer(k).answered_speed(), Some(k));
        }
        for b in [true, false] {
            assert_eq!(
                UserRemark::verbosity_answer(b).answered_informative(),
                Some(b)
            );
        }
    }
}
