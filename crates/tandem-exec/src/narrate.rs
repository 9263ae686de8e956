//! Readable narration of an episode, one line per log record worth telling.

use crate::log::{LogLine, Record};

/// A readable line for a log record (`None` for records not worth telling, e.g. observations).
///
/// Format: `[  12.34 s] robot: ...`, `[  12.34 s] user:  ...`, `[  12.34 s] world: ...` (gripper,
/// shoe), `[  12.34 s] plan:  ...`.
pub fn narrate(l: &LogLine) -> Option<String> {
    let t = format!("[{:7.2} s]", l.t_sim);
    let text = match &l.record {
        Record::EpisodeStart {
            seed,
            user_model,
            user_true,
            problem,
            replanning,
            ..
        } => format!(
            "episode seed {seed}: {} (problem {problem}){}{}",
            match user_model.strip_prefix("learning ") {
                Some(b) => format!("planner is learning the user {b}"),
                None => format!("planner believes the user is {user_model}"),
            },
            if user_true.is_empty() {
                String::new()
            } else {
                format!("; the simulated user is {user_true}")
            },
            if *replanning {
                ""
            } else {
                "; FIXED PLAN, no replanning"
            }
        ),
        Record::Observe { .. } | Record::MotionQuality { .. } => return None,
        Record::Action {
            action, primitives, ..
        } => {
            if primitives.is_empty() {
                return None;
            }
            format!("robot: {action}  (primitives: {})", primitives.join(" + "))
        }
        Record::Utterance { text, spoken, .. } => {
            format!(
                "robot says: \"{text}\"{}",
                if *spoken { " (spoken)" } else { "" }
            )
        }
        Record::Question { text, spoken, .. } => {
            format!(
                "robot asks: \"{text}\"{}",
                if *spoken { " (spoken)" } else { "" }
            )
        }
        Record::MonitorTrip {
            monitor, detail, ..
        } => {
            format!("robot: STOP ({monitor}): {detail}; holding and replanning")
        }
        Record::UserEvent { event } => {
            match event.strip_prefix('(').and_then(|e| e.strip_suffix(')')) {
                Some(world) => format!("world: {world}"),
                None => format!("user:  {event}"),
            }
        }
        Record::Outcome {
            action,
            observed,
            status,
            prob,
            duration,
            ..
        } => {
            let facts = if observed.is_empty() {
                "nothing holds".to_string()
            } else {
                observed.join(" ")
            };
            format!(
                "        -> {action} took {duration:.1} s; now {facts}  [{status}, p = {prob:.2}]"
            )
        }
        Record::Replan {
            reason,
            next_action,
        } => format!(
            "plan:  replanning ({reason}); next: {}",
            next_action.as_deref().unwrap_or("none")
        ),
        Record::Heard { text, .. } => format!("heard: \"{text}\""),
        Record::Belief {
            top,
            top_prob,
            acting,
            why,
            ..
        } => {
            let why = if why.is_empty() {
                String::new()
            } else {
                format!(" ({})", why.join("; "))
            };
            format!(
                "robot: now believes the user is {top} (p = {top_prob:.2}), acts for {acting}{why}"
            )
        }
        Record::SafetyViolation { what, value, bound } => {
            format!("SAFETY VIOLATION: {what} = {value:.3} > {bound:.3}")
        }
        Record::EpisodeEnd {
            fitted,
            detail,
            actions,
            replans,
            ..
        } => format!(
            "episode ends: {} ({detail}) after {actions} actions and {replans} replans",
            if *fitted { "FITTED" } else { "NOT fitted" }
        ),
    };
    Some(format!("{t} {text}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn narrates_utterances_and_skips_observations() {
        let l = LogLine {
            t_sim: 1.5,
            t_wall: 0.0,
            record: Record::Utterance {
                text: "hi".into(),
                action: "inform".into(),
                spoken: false,
            },
        };
        let s = narrate(&l).unwrap();
        assert!(s.contains("1.50 s") && s.contains("\"hi\""), "{s}");
        let o = LogLine {
            t_sim: 0.0,
            t_wall: 0.0,
            record: Record::Observe { facts: vec![] },
        };
        assert!(narrate(&o).is_none());
    }
}
