//! `tandem experiment adapt`: does the robot learn whoever it is dressing?
//!
//! Users of all six profiles (`users_per_profile` simulated people each, population reactions),
//! `episodes` visits in a row per person. Three robots meet every person on the same seeds:
//!
//! - **adaptive**: starts from the uniform prior and keeps its belief from one visit to the next
//!   ([`crate::belief`]: Bayes' rule on the outcomes and the user's remarks, acting by `choice`);
//! - **told**: planned for the person's true profile (the upper bound);
//! - **wrong**: planned for a fixed wrong profile (the lower bound): slow ↔ quick, medium → quick,
//!   verbosity flipped.
//!
//! Per episode index the report gives the share of motions at the person's preferred speed, scares,
//! informs the person did not want (to a non-informative user, other than after repeated failures,
//! when the domain says an explanation is welcome), success and duration; for the adaptive robot
//! also how often its most probable profile is the true one at the episode's end. A second part
//! repeats the speed experiment's mismatch (told "quick", the user likes "slow") with adaptation
//! on, from a prior that holds the told profile at [`MISMATCH_PRIOR_WEIGHT`].

use crate::belief::{AdaptConfig, AdaptivePlanner, UserBelief};
use crate::stats::{Check, EpisodeSummary, run_parallel};
use crate::system::{PrimitiveLibrary, Scenario, SystemError, run_scenario_with};
use crate::user::{Speed, UserModel};
use serde::{Deserialize, Serialize};
use tandem_sim::UserParams;

/// Simulated people per profile of [`AdaptOptions::default`] (`--users`): ten. A profile's share
/// of motions at the preferred speed pools its people's motions, so one person served off their
/// speed for a visit of average length moves it by about 1/people: with four, a quarter, so a
/// per-profile check at 90 % holds only if nearly every person is served right; with ten, about
/// the tenth the threshold spares (less if that person's visit is longer than most).
pub const DEFAULT_USERS_PER_PROFILE: usize = 10;

/// The weight the mismatch condition's prior gives the told profile.
pub const MISMATCH_PRIOR_WEIGHT: f64 = 0.5;

/// Options of the adaptation experiment.
#[derive(Clone, Debug)]
pub struct AdaptOptions {
    /// Simulated people per profile.
    pub users_per_profile: usize,
    /// Visits per person.
    pub episodes: usize,
    /// Base seed.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
    /// Plant model error, as in every experiment.
    pub model_error: f64,
    /// The arm.
    pub robot: tandem_control::RobotSpec,
    /// The adaptive robot's settings.
    pub adapt: AdaptConfig,
    /// The simulated people's reaction parameters (every robot meets the same people; how
    /// truly they answer a preference question is [`UserParams::answer_true_prob`]).
    pub user_params: UserParams,
    /// The adaptive robot calibrates its outcome models by each person's own observed
    /// transitions between visits ([`crate::calibrate::person`]).
    pub learn_outcomes: bool,
}

impl Default for AdaptOptions {
    /// [`DEFAULT_USERS_PER_PROFILE`] people per profile, 20 visits, seed 1, 2 threads, the
    /// default adaptation.
    fn default() -> Self {
        AdaptOptions {
            users_per_profile: DEFAULT_USERS_PER_PROFILE,
            episodes: 20,
            seed: 1,
            threads: 2,
            model_error: tandem_sim::DEFAULT_MODEL_ERROR,
            robot: tandem_control::RobotSpec::Panda,
            adapt: AdaptConfig::default(),
            user_params: UserParams::default(),
            learn_outcomes: false,
        }
    }
}

/// The fixed wrong profile of the lower bound.
pub fn wrong_model(m: UserModel) -> UserModel {
    UserModel {
        speed: match m.speed {
            Speed::Slow => Speed::Quick,
            Speed::Medium => Speed::Quick,
            Speed::Quick => Speed::Slow,
        },
        informative: !m.informative,
    }
}

/// One visit, as the experiment scores it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Visit {
    /// The person's true profile.
    pub user: String,
    /// Motions at the preferred speed.
    pub preferred: usize,
    /// Motions.
    pub motions: usize,
    /// Scares (ground truth).
    pub scares: usize,
    /// Informs the person did not want.
    pub unwanted_informs: usize,
    /// Preference questions asked (off with `--no-ask`).
    #[serde(default)]
    pub questions: usize,
    /// Whether the shoe ended fitted.
    pub fitted: bool,
    /// Simulated duration, s.
    pub duration: f64,
    /// Safety violations.
    pub violations: usize,
    /// Adaptive robot: whether the belief's top profile is the true one at the end.
    pub top_correct: Option<bool>,
    /// Adaptive robot: the preferred speed of the belief's top profile at the end.
    pub top_speed: Option<String>,
}

impl Visit {
    fn new(user: UserModel, s: &EpisodeSummary, ad: Option<&AdaptivePlanner>) -> Visit {
        let i = user.speed.index();
        Visit {
            user: user.to_string(),
            preferred: s.speeds[i],
            motions: s.motions,
            scares: s.scares,
            unwanted_informs: if user.informative {
                0
            } else {
                s.informs.saturating_sub(s.informs_after_repeated_failure)
            },
            questions: s.questions,
            fitted: s.fitted,
            duration: s.sim_time,
            violations: s.violations,
            top_correct: ad.map(|a| a.belief().top().0 == user),
            top_speed: ad.map(|a| a.belief().top().0.speed.to_string()),
        }
    }
}

/// Means over the people at one episode index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndexRow {
    /// Episode index, 1-based.
    pub episode: usize,
    /// Share of motions at the preferred speed (pooled over people).
    pub preferred_share: f64,
    /// Mean scares.
    pub scares: f64,
    /// Mean unwanted informs.
    pub unwanted_informs: f64,
    /// Mean preference questions asked.
    #[serde(default)]
    pub questions: f64,
    /// Success rate.
    pub success: f64,
    /// Mean duration, s.
    pub duration: f64,
    /// Share of people whose belief's top profile is the true one (adaptive only).
    pub top_correct: Option<f64>,
}

fn index_row(k: usize, visits: &[&Visit]) -> IndexRow {
    let n = visits.len().max(1) as f64;
    let motions: usize = visits.iter().map(|v| v.motions).sum();
    let pref: usize = visits.iter().map(|v| v.preferred).sum();
    let tops: Vec<bool> = visits.iter().filter_map(|v| v.top_correct).collect();
    IndexRow {
        episode: k + 1,
        preferred_share: pref as f64 / motions.max(1) as f64,
        scares: visits.iter().map(|v| v.scares).sum::<usize>() as f64 / n,
        unwanted_informs: visits.iter().map(|v| v.unwanted_informs).sum::<usize>() as f64 / n,
        questions: visits.iter().map(|v| v.questions).sum::<usize>() as f64 / n,
        success: visits.iter().filter(|v| v.fitted).count() as f64 / n,
        duration: visits.iter().map(|v| v.duration).sum::<f64>() / n,
        top_correct: (!tops.is_empty())
            .then(|| tops.iter().filter(|&&b| b).count() as f64 / tops.len() as f64),
    }
}

/// One robot's visits: `visits[person][episode]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// `adaptive`, `told` or `wrong`.
    pub name: String,
    /// Per person (profile-major, `users_per_profile` each), per visit.
    pub visits: Vec<Vec<Visit>>,
    /// Means per episode index.
    pub per_index: Vec<IndexRow>,
}

impl Condition {
    fn new(name: &str, visits: Vec<Vec<Visit>>) -> Condition {
        let n_ep = visits.iter().map(Vec::len).max().unwrap_or(0);
        let per_index = (0..n_ep)
            .map(|k| {
                let at: Vec<&Visit> = visits.iter().filter_map(|v| v.get(k)).collect();
                index_row(k, &at)
            })
            .collect();
        Condition {
            name: name.into(),
            visits,
            per_index,
        }
    }

    /// Means over the visits with index in `from..` (0-based), optionally of one profile.
    pub fn mean_from(&self, from: usize, user: Option<&str>) -> IndexRow {
        let at: Vec<&Visit> = self
            .visits
            .iter()
            .flat_map(|v| v.iter().skip(from))
            .filter(|v| user.is_none_or(|u| v.user == u))
            .collect();
        index_row(from, &at)
    }

    /// The visits with index `k` (0-based), optionally of one profile.
    fn visits_at(&self, k: usize, user: Option<&str>) -> Vec<&Visit> {
        self.visits
            .iter()
            .filter_map(|v| v.get(k))
            .filter(|v| user.is_none_or(|u| v.user == u))
            .collect()
    }

    /// People, optionally of one profile, with at least one motion of visit `k` (0-based) at
    /// another speed than theirs, and how many people had a visit `k`: `(off, people)` (the
    /// per-profile share pools motions, so this says whether a low share is one person or many).
    pub fn people_off(&self, k: usize, user: Option<&str>) -> (usize, usize) {
        let at = self.visits_at(k, user);
        let off = at.iter().filter(|v| v.preferred < v.motions).count();
        (off, at.len())
    }

    /// Means at one index (0-based), optionally of one profile.
    pub fn at(&self, k: usize, user: Option<&str>) -> IndexRow {
        index_row(k, &self.visits_at(k, user))
    }
}

/// The whole report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptReport {
    /// The adaptive robot's choice rule.
    pub choice: String,
    /// Whether the adaptive robot asked preference questions.
    #[serde(default)]
    pub asking: bool,
    /// How truly and how vaguely the simulated people answer them
    /// ([`UserParams::answer_true_prob`], [`UserParams::answer_vague_prob`]).
    #[serde(default)]
    pub answers: (f64, f64),
    /// Whether the adaptive robot calibrated its outcome models by each person's transitions.
    #[serde(default)]
    pub learn_outcomes: bool,
    /// adaptive, told, wrong.
    pub conditions: Vec<Condition>,
    /// The speed experiment's mismatch with adaptation on: per person, two visits.
    pub mismatch: Condition,
    /// What must hold.
    pub checks: Vec<Check>,
}

#[derive(Clone, Copy)]
enum Robot {
    Adaptive,
    Told,
    Wrong,
    Mismatch,
}

/// Runs the experiment (every person of every robot is one job of the worker pool; a person's
/// visits run in order, so that the adaptive robot's memory carries over).
pub fn run_adapt(
    lib: &PrimitiveLibrary,
    opts: &AdaptOptions,
    on_episode: &(dyn Fn(usize, usize) + Sync),
) -> Result<AdaptReport, SystemError> {
    let users: Vec<UserModel> = UserModel::all()
        .into_iter()
        .flat_map(|m| std::iter::repeat_n(m, opts.users_per_profile.max(1)))
        .collect();
    let n_ep = opts.episodes.max(1);
    let mismatch_users = 2 * opts.users_per_profile.max(1);
    let mut jobs: Vec<(Robot, usize)> = Vec::new();
    for r in [Robot::Adaptive, Robot::Told, Robot::Wrong] {
        jobs.extend((0..users.len()).map(|u| (r, u)));
    }
    jobs.extend((0..mismatch_users).map(|u| (Robot::Mismatch, u)));
    let total: usize = jobs
        .iter()
        .map(|(r, _)| {
            if matches!(r, Robot::Mismatch) {
                2
            } else {
                n_ep
            }
        })
        .sum();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let base = Scenario {
        model_error: opts.model_error,
        robot: opts.robot.clone(),
        user_params: opts.user_params,
        ..Scenario::default()
    };
    base.validate()?;
    let idx: Vec<u64> = (0..jobs.len() as u64).collect();
    let slow_inf = UserModel {
        speed: Speed::Slow,
        informative: true,
    };
    let quick_inf = UserModel {
        speed: Speed::Quick,
        informative: true,
    };
    let results: Vec<Result<Vec<Visit>, SystemError>> = run_parallel(&idx, opts.threads, |j| {
        let (robot, u) = jobs[j as usize];
        let (truth, told, episodes, prior) = match robot {
            Robot::Mismatch => (
                slow_inf,
                quick_inf,
                2,
                Some(UserBelief::told(quick_inf, MISMATCH_PRIOR_WEIGHT)),
            ),
            Robot::Adaptive => (users[u], users[u], n_ep, Some(UserBelief::uniform())),
            Robot::Told => (users[u], users[u], n_ep, None),
            Robot::Wrong => (users[u], wrong_model(users[u]), n_ep, None),
        };
        // Person u's visits use seeds that no other person shares (a stride of at least the
        // visits); the three robots meet the same people on the same seeds. The CLI checks that
        // the largest seed fits in a u64.
        let stride = (n_ep as u64).max(1000);
        let seed0 = opts.seed.saturating_add((u as u64).saturating_mul(stride));
        let sc = Scenario {
            label: format!("{truth}"),
            user_model: told,
            user_true: truth,
            ..base.clone()
        };
        let mut ad = match prior {
            Some(p) => Some(AdaptivePlanner::new(p, opts.adapt.clone(), seed0)?),
            None => None,
        };
        let mut out = Vec::with_capacity(episodes);
        let mut person = crate::calibrate::person::PersonOutcomes::default();
        for e in 0..episodes {
            let seed = seed0.saturating_add(e as u64);
            if let (Some(a), Some(p)) = (ad.as_mut(), prior.as_ref())
                && e > 0
            {
                a.new_episode(p, seed);
                if opts.learn_outcomes {
                    let cal = person.calibration(crate::calibrate::DEFAULT_PRIOR_STRENGTH)?;
                    a.recalibrate(Some(&cal))?;
                }
            }
            let o = run_scenario_with(lib, &sc, seed, None, ad.as_mut())?;
            if opts.learn_outcomes && ad.is_some() {
                person.add_episode(&o.log, &format!("{truth}, seed {seed}"))?;
            }
            out.push(Visit::new(truth, &o.summary, ad.as_ref()));
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            on_episode(k, total);
        }
        Ok(out)
    });
    let mut by_robot: [Vec<Vec<Visit>>; 4] = Default::default();
    for ((robot, _), r) in jobs.iter().zip(results) {
        by_robot[*robot as usize].push(r?);
    }
    let [a, t, w, m] = by_robot;
    let conditions = vec![
        Condition::new("adaptive", a),
        Condition::new("told", t),
        Condition::new("wrong", w),
    ];
    let mismatch = Condition::new("mismatch, adaptive", m);
    let checks = checks(&conditions, &mismatch, n_ep);
    Ok(AdaptReport {
        choice: opts.adapt.choice.name(),
        asking: opts.adapt.ask.is_some(),
        answers: (
            opts.user_params.answer_true_prob,
            opts.user_params.answer_vague_prob,
        ),
        learn_outcomes: opts.learn_outcomes,
        conditions,
        mismatch,
        checks,
    })
}

fn checks(c: &[Condition], mismatch: &Condition, n_ep: usize) -> Vec<Check> {
    let (ad, told) = (&c[0], &c[1]);
    let mut out = Vec::new();
    let third = 2.min(n_ep - 1);
    for m in UserModel::all() {
        let name = m.to_string();
        let at3 = ad.at(third, Some(&name)).preferred_share;
        let from3 = ad.mean_from(third, Some(&name)).preferred_share;
        let (off, people) = ad.people_off(third, Some(&name));
        out.push(Check {
            what: format!(
                "{name}: from episode 3 on, {:.0} % of the motions at the preferred speed (episode 3: {:.0} %, {off} of {people} people off their speed; >= 90 %)",
                100.0 * from3,
                100.0 * at3
            ),
            passed: at3 >= 0.9 && from3 >= 0.9,
        });
    }
    let s_ad = ad.mean_from(third, None).scares;
    let s_told = told.mean_from(0, None).scares;
    out.push(Check {
        what: format!(
            "scares from episode 3 on: {s_ad:.2} per episode, within 1.5x of the told robot's {s_told:.2}"
        ),
        passed: s_ad <= 1.5 * s_told,
    });
    let top1 = ad.at(0, None).top_correct.unwrap_or(0.0);
    out.push(Check {
        what: format!(
            "after the first episode the belief's top profile is the true one for {:.0} % of the people (>= 80 %)",
            100.0 * top1
        ),
        passed: top1 >= 0.8,
    });
    let found = mismatch
        .visits
        .iter()
        .filter(|v| v.first().and_then(|x| x.top_speed.as_deref()) == Some("slow"))
        .count();
    let people = mismatch.visits.len();
    let slow_end = found as f64 / people.max(1) as f64;
    let second = mismatch.at(1, None).preferred_share;
    out.push(Check {
        what: format!(
            "mismatch (told quick, user slow) with adaptation: after one episode the robot believes the user likes slow in {:.0} % of the cases ({found} of {people}), and runs {:.0} % of the second episode's motions slow (>= 90 %)",
            100.0 * slow_end,
            100.0 * second
        ),
        passed: slow_end >= 0.9 && second >= 0.9,
    });
    let v: usize = c
        .iter()
        .chain(std::iter::once(mismatch))
        .flat_map(|c| c.visits.iter().flatten())
        .map(|v| v.violations)
        .sum();
    out.push(Check {
        what: format!("safety: {v} violations"),
        passed: v == 0,
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three visits of one person, every one with 4 motions (visits of equal length; a longer
    /// visit weighs more in the pooled share); `off_at_third`: the third runs none of them at the
    /// person's speed.
    fn person(user: UserModel, off_at_third: bool) -> Vec<Visit> {
        (0..3)
            .map(|k| Visit {
                user: user.to_string(),
                preferred: if off_at_third && k == 2 { 0 } else { 4 },
                motions: 4,
                scares: 1,
                unwanted_informs: 0,
                questions: 0,
                fitted: true,
                duration: 50.0,
                violations: 0,
                top_correct: Some(true),
                top_speed: Some(user.speed.to_string()),
            })
            .collect()
    }

    fn report(users_per_profile: usize) -> (Vec<Condition>, Condition) {
        let medium_inf = UserModel {
            speed: Speed::Medium,
            informative: true,
        };
        let people = |off: bool| -> Vec<Vec<Visit>> {
            UserModel::all()
                .into_iter()
                .flat_map(|m| {
                    (0..users_per_profile).map(move |i| person(m, off && m == medium_inf && i == 0))
                })
                .collect()
        };
        let slow = UserModel {
            speed: Speed::Slow,
            informative: true,
        };
        let mismatch = (0..2 * users_per_profile)
            .map(|_| person(slow, false)[..2].to_vec())
            .collect();
        (
            vec![
                Condition::new("adaptive", people(true)),
                Condition::new("told", people(false)),
                Condition::new("wrong", people(false)),
            ],
            Condition::new("mismatch, adaptive", mismatch),
        )
    }

    #[test]
    fn one_person_served_off_their_speed_is_a_quarter_of_four_and_a_tenth_of_ten() {
        let (c4, m4) = report(4);
        assert_eq!(c4[0].people_off(2, Some("medium,informative")), (1, 4));
        assert_eq!(c4[0].people_off(2, Some("slow,informative")), (0, 4));
        assert_eq!(c4[0].people_off(1, None), (0, 24));
        let all4 = checks(&c4, &m4, 3);
        let failed: Vec<&Check> = all4.iter().filter(|c| !c.passed).collect();
        assert_eq!(failed.len(), 1, "{failed:?}");
        assert!(
            failed[0]
                .what
                .starts_with("medium,informative: from episode 3 on, 75 %"),
            "{}",
            failed[0].what
        );
        assert!(failed[0].what.contains("1 of 4 people off their speed"));
        // With ten people per profile the same single person leaves the profile at 90 %.
        let (c10, m10) = report(10);
        assert_eq!(c10[0].people_off(2, Some("medium,informative")), (1, 10));
        let all = checks(&c10, &m10, 3);
        assert!(all.iter().all(|c| c.passed), "{all:?}");
        assert!(all.iter().any(|c| c.what.contains("(20 of 20)")));
    }
}
