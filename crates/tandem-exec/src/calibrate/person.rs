//! One person's outcome memory: the transitions the adaptive robot observed with this person
//! (ground action, observed pre-state, observed successor, count), kept in the user file, and
//! the calibration of all six profiles' models by them.
//!
//! The paper's "probabilities shared by the high-level and the low-level actions", per person: a
//! care robot meets the same people again, and how *this* person reacts to a quick approach (how
//! often the foot is withdrawn, how often it sinks) is learned from their own visits, while the
//! belief still tells the profiles apart by their rewards and by the remarks and answers. For
//! every profile u the calibrated probability is the module's Dirichlet posterior mean with u's
//! hand-set model as the prior (κ pseudo-counts, pooled over the memory facts,
//! [`super::Calibrator`]): P_u,person(s' | s, a) = (κ P_u(s' | s, a) + n(s → s')) / (κ + N).
//! Every profile is calibrated with the same counts, so the six calibrated tasks have the same
//! action copies in the same order and still share one state space and action list (the
//! adaptive planner needs that).

use super::{Calibration, CalibrationError, Calibrator, checked_facts};
use crate::log::{LogLine, Record};
use crate::planner::load_task;
use crate::user::UserModel;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One observed transition and how often it was seen.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonCell {
    /// Ground action, e.g. `approach_foot quick`.
    pub action: String,
    /// Its speed argument, if it has one.
    pub speed: Option<String>,
    /// The observed state before it (true facts, memory facts included, sorted).
    pub pre: Vec<String>,
    /// The observed state after it.
    pub post: Vec<String>,
    /// How many times (≥ 1).
    pub count: u64,
}

/// A person's observed transitions, sorted by (action, pre, post): the user file's `outcomes`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PersonOutcomes {
    /// The transitions.
    pub cells: Vec<PersonCell>,
}

type Key = (String, Vec<String>, Vec<String>);

impl PersonOutcomes {
    /// Number of transitions observed.
    pub fn total(&self) -> u64 {
        self.cells.iter().map(|c| c.count).sum()
    }

    /// Checks every cell against the shoe domain: known ground action, known facts, a count ≥ 1,
    /// no cell twice.
    pub fn validate(&self) -> Result<(), String> {
        let task = load_task(UserModel::default()).map_err(|e| e.to_string())?;
        let mut seen = std::collections::BTreeSet::new();
        for (i, c) in self.cells.iter().enumerate() {
            let at = |msg: String| format!("outcomes[{i}] ({:?}): {msg}", c.action);
            if !task.actions.iter().any(|a| a.name == c.action) {
                return Err(at(format!(
                    "not a ground action of the {} domain",
                    task.domain.as_str()
                )));
            }
            checked_facts(&task, &c.pre).map_err(|e| at(format!("pre: {e}")))?;
            checked_facts(&task, &c.post).map_err(|e| at(format!("post: {e}")))?;
            if c.count == 0 {
                return Err(at("count must be at least 1".into()));
            }
            if !seen.insert((&c.action, &c.pre, &c.post)) {
                return Err(at("the same transition twice".into()));
            }
        }
        Ok(())
    }

    /// Adds the transitions of one episode's log (each `observe`, `action`, `outcome` triple);
    /// `source` names it in errors. The facts are checked against the shoe domain.
    pub fn add_episode(&mut self, lines: &[LogLine], source: &str) -> Result<(), CalibrationError> {
        let task = load_task(UserModel::default())?;
        let mut map: BTreeMap<Key, (Option<String>, u64)> = self
            .cells
            .drain(..)
            .map(|c| ((c.action, c.pre, c.post), (c.speed, c.count)))
            .collect();
        let mut pre: Option<Vec<String>> = None;
        let mut pending: Option<(String, Option<String>)> = None;
        for (i, l) in lines.iter().enumerate() {
            let err = |msg: String| CalibrationError::Line {
                file: source.to_string(),
                line: i + 1,
                msg,
            };
            match &l.record {
                Record::Observe { facts } => {
                    pre = Some(checked_facts(&task, facts).map_err(err)?);
                    pending = None;
                }
                Record::Action { action, speed, .. } => {
                    pending = Some((action.clone(), speed.clone()));
                }
                Record::Outcome {
                    action, observed, ..
                } => {
                    let (Some(p), Some((a, speed))) = (pre.take(), pending.take()) else {
                        continue;
                    };
                    if a != *action {
                        return Err(err(format!("outcome of {action:?} after the action {a:?}")));
                    }
                    let post = checked_facts(&task, observed).map_err(err)?;
                    let e = map.entry((a, p, post)).or_insert((speed, 0));
                    e.1 += 1;
                }
                Record::EpisodeEnd { .. } => {
                    pre = None;
                    pending = None;
                }
                _ => {}
            }
        }
        self.cells = map
            .into_iter()
            .map(|((action, pre, post), (speed, count))| PersonCell {
                action,
                speed,
                pre,
                post,
                count,
            })
            .collect();
        Ok(())
    }

    /// The six profiles' models calibrated by this person's transitions, prior strength κ =
    /// `prior_strength` (see the module doc).
    pub fn calibration(&self, prior_strength: f64) -> Result<Calibration, CalibrationError> {
        let mut c = Calibrator::new(prior_strength)?;
        c.add_person(self)?;
        c.finish()
    }
}

impl Calibrator {
    /// Counts `person`'s transitions for every one of the six profiles (module
    /// [`crate::calibrate::person`]).
    pub fn add_person(&mut self, person: &PersonOutcomes) -> Result<(), CalibrationError> {
        person.validate().map_err(|msg| CalibrationError::File {
            file: "person outcomes".into(),
            msg,
        })?;
        for m in UserModel::all() {
            let acc = self.profile_acc(m)?;
            for c in &person.cells {
                let cell = acc
                    .cells
                    .entry((c.action.clone(), c.pre.clone()))
                    .or_default();
                cell.speed = c.speed.clone();
                *cell.counts.entry(c.post.clone()).or_default() += c.count;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::LogLine;

    fn line(record: Record) -> LogLine {
        LogLine {
            t_sim: 0.0,
            t_wall: 0.0,
            record,
        }
    }

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    /// `n` quick approaches from the held, informed state, `away` of them ending with the foot
    /// withdrawn.
    fn approaches(n: usize, away: usize) -> Vec<LogLine> {
        let mut v = Vec::new();
        for i in 0..n {
            v.push(line(Record::Observe {
                facts: s(&["(shoe-grasped)", "(informed)"]),
            }));
            v.push(line(Record::Action {
                step: i,
                action: "approach_foot quick".into(),
                speed: Some("quick".into()),
                primitives: s(&["approach_foot"]),
                predicted: Vec::new(),
            }));
            let post = if i < away {
                s(&["(shoe-grasped)", "(foot-away)", "(failed)"])
            } else {
                s(&["(shoe-grasped)", "(at-foot)"])
            };
            v.push(line(Record::Outcome {
                action: "approach_foot quick".into(),
                observed: post,
                expected: Vec::new(),
                status: "expected".into(),
                prob: 0.9,
                duration: 3.0,
            }));
        }
        v
    }

    fn p_away(cal: &Calibration, profile: &str) -> f64 {
        let p = cal.profile(profile).expect("every profile calibrated");
        let e = p
            .entries
            .iter()
            .find(|e| {
                e.action == "approach_foot quick" && e.pre == s(&["(shoe-grasped)", "(informed)"])
            })
            .expect("the observed cell");
        e.successors
            .iter()
            .filter(|x| x.facts.iter().any(|f| f == "(foot-away)"))
            .map(|x| x.posterior)
            .sum()
    }

    #[test]
    fn a_persons_transitions_calibrate_every_profile_alike_and_move_it_toward_them() {
        let mut person = PersonOutcomes::default();
        person.add_episode(&approaches(10, 8), "test").unwrap();
        assert_eq!(person.total(), 10);
        assert_eq!(person.cells.len(), 2);
        person.validate().unwrap();
        // Counted again: the counts add up, the cells stay two.
        person.add_episode(&approaches(10, 8), "test").unwrap();
        assert_eq!(person.total(), 20);
        assert_eq!(person.cells.len(), 2);
        let none = PersonOutcomes::default().calibration(2.0).unwrap();
        let cal = person.calibration(2.0).unwrap();
        assert_eq!(cal.profiles.len(), 6);
        // Same cells for every profile (so the six calibrated tasks share their actions).
        let keys = |p: &crate::calibrate::ProfileCalibration| -> Vec<(String, Vec<String>)> {
            p.entries
                .iter()
                .map(|e| (e.action.clone(), e.pre.clone()))
                .collect()
        };
        for p in &cal.profiles[1..] {
            assert_eq!(keys(p), keys(&cal.profiles[0]));
        }
        // 16 of 20 withdrawals: every profile now expects a withdrawal far more often than its
        // hand-set model (0.1 for a quick person, 0.4 for a slower one), but not above 16/20.
        for m in UserModel::all() {
            let name = m.to_string();
            let p = p_away(&cal, &name);
            assert!(p > 0.6 && p <= 0.8 + 1e-9, "{name}: {p}");
        }
        assert!(none.profiles.is_empty() || none.profiles.iter().all(|p| p.entries.is_empty()));
        // The adaptive planner re-solves its six profiles with it.
        let mut ad = crate::belief::AdaptivePlanner::new(
            crate::belief::UserBelief::uniform(),
            crate::belief::AdaptConfig::default(),
            1,
        )
        .unwrap();
        let n_before = ad.task().actions.len();
        ad.recalibrate(Some(&cal)).unwrap();
        assert!(ad.task().actions.len() > n_before, "no calibrated copy");
        ad.recalibrate(None).unwrap();
        assert_eq!(ad.task().actions.len(), n_before);
    }

    #[test]
    fn bad_person_outcomes_are_named() {
        let mut p = PersonOutcomes::default();
        p.add_episode(&approaches(2, 1), "test").unwrap();
        let mut bad = p.clone();
        bad.cells[0].action = "fly_away quick".into();
        assert!(bad.validate().unwrap_err().contains("fly_away"));
        let mut bad = p.clone();
        bad.cells[0].count = 0;
        assert!(bad.validate().unwrap_err().contains("count"));
        let mut bad = p.clone();
        bad.cells[1].pre.push("(no-such-fact)".into());
        assert!(bad.validate().unwrap_err().contains("no-such-fact"));
        let mut bad = p.clone();
        bad.cells.push(bad.cells[0].clone());
        assert!(bad.validate().unwrap_err().contains("twice"));
        // A log whose outcome names another action than the one started.
        let mut lines = approaches(1, 0);
        if let Record::Outcome { action, .. } = &mut lines[2].record {
            *action = "insert_foot quick".into();
        }
        let e = PersonOutcomes::default()
            .add_episode(&lines, "ep.jsonl")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ep.jsonl:3"), "{e}");
    }
}
