//! `tandem experiment calibrate`: how well the planner's probabilities match what happens, before
//! and after calibration from experience.
//!
//! 1. **Train**: `episodes` seeded episodes (episode k: seed + k, user profile
//!    `UserModel::all()[k mod 6]`, the planner told the true profile), planned with the hand-set
//!    model; their logs are calibrated ([`super::Calibrator`], prior strength κ).
//! 2. **Test**: `episodes` other seeded episodes (seed + episodes + k, the same profile cycle), run
//!    twice on the same worlds: planned with the hand-set model (*before*) and with the
//!    calibrated one (*after*).
//!
//! For every executed action the planner predicts its expected outcome (the most probable
//! successor) with probability p; y = 1 when that successor is the one observed. Per ground action:
//! the mean p, the observed frequency of y, their absolute gap |mean p − freq| and the Brier score
//! mean (p − y)² (Brier 1950). The **mean absolute gap** is the mean of the per-action gaps weighted
//! by their counts; the **cell gap** (the expected calibration error binned by the model's own
//! cells: profile, action, pre-state) is reported beside it. The effect on the task: success rate
//! and mean duration before and after, on the same test worlds.

use super::{Calibration, CalibrationError, Calibrator};
use crate::log::{LogLine, Record};
use crate::stats::{Check, EpisodeSummary, Row, run_parallel};
use crate::system::{PrimitiveLibrary, Scenario, SystemError, run_scenario};
use crate::user::UserModel;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::Arc;

/// Options of the calibration experiment.
#[derive(Clone, Debug)]
pub struct CalibrateOptions {
    /// Episodes of the training set, and of the test set.
    pub episodes: usize,
    /// Base seed (training seed + k, test seed + episodes + k).
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
    /// The simulated arm's spread around the controller's model.
    pub model_error: f64,
    /// The arm.
    pub robot: tandem_control::RobotSpec,
    /// Prior strength κ of the calibration.
    pub prior_strength: f64,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        CalibrateOptions {
            episodes: 200,
            seed: 1,
            threads: 2,
            model_error: tandem_sim::DEFAULT_MODEL_ERROR,
            robot: tandem_control::RobotSpec::Panda,
            prior_strength: super::DEFAULT_PRIOR_STRENGTH,
        }
    }
}

/// How well predictions of the expected outcome match the observations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// Predictions (executed actions).
    pub n: usize,
    /// Mean predicted probability of the expected outcome.
    pub predicted: f64,
    /// Observed frequency of the expected outcome.
    pub observed: f64,
    /// |predicted − observed|.
    pub gap: f64,
    /// Brier score: mean (p − y)².
    pub brier: f64,
}

/// One action's row: before and after.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionRow {
    /// Ground action name.
    pub action: String,
    /// Hand-set model on the test worlds.
    pub before: Fit,
    /// Calibrated model on the test worlds.
    pub after: Fit,
}

/// Summary figures of one model on the test worlds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Overall {
    /// Mean absolute gap over actions, weighted by their counts.
    pub gap: f64,
    /// Expected calibration error over the model's cells (profile, action, pre-state).
    pub cell_gap: f64,
    /// Brier score over every prediction.
    pub brier: f64,
    /// Predictions.
    pub n: usize,
}

/// What the calibration experiment found.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CalibrateReport {
    /// Training episodes (hand-set model).
    pub train: Row,
    /// Test episodes, hand-set model.
    pub test_before: Row,
    /// Test episodes, calibrated model.
    pub test_after: Row,
    /// Per ground action, sorted by name.
    pub actions: Vec<ActionRow>,
    /// Hand-set model overall.
    pub before: Overall,
    /// Calibrated model overall.
    pub after: Overall,
    /// The calibration learned from the training episodes.
    pub calibration: Calibration,
    /// The checks (the must-show of issue 12 and safety).
    pub checks: Vec<Check>,
}

/// One prediction: (profile, action, pre-state) cell, p, y.
#[derive(Clone, Debug)]
struct Prediction {
    cell: (String, String, Vec<String>),
    p: f64,
    y: bool,
}

/// The predictions of the expected outcome in an episode's log.
fn predictions(lines: &[LogLine]) -> Vec<Prediction> {
    let mut out = Vec::new();
    let (mut profile, mut pre) = (String::new(), Vec::new());
    let mut pending: Option<(String, f64, Vec<String>)> = None;
    for l in lines {
        match &l.record {
            Record::EpisodeStart { user_model, .. } => profile = user_model.clone(),
            Record::Observe { facts } => pre = facts.clone(),
            Record::Action {
                action, predicted, ..
            } => {
                pending = predicted
                    .first()
                    .map(|x| (action.clone(), x.prob, x.facts.clone()));
            }
            Record::Outcome {
                action, observed, ..
            } => {
                if let Some((a, p, expected)) = pending.take()
                    && a == *action
                {
                    out.push(Prediction {
                        cell: (profile.clone(), a, pre.clone()),
                        p,
                        y: *observed == expected,
                    });
                }
            }
            _ => {}
        }
    }
    out
}

fn fit<'a>(ps: impl Iterator<Item = &'a Prediction>) -> Fit {
    let (mut n, mut sp, mut sy, mut sb) = (0usize, 0.0, 0.0, 0.0);
    for x in ps {
        let y = f64::from(u8::from(x.y));
        n += 1;
        sp += x.p;
        sy += y;
        sb += (x.p - y).powi(2);
    }
    if n == 0 {
        return Fit::default();
    }
    let k = n as f64;
    Fit {
        n,
        predicted: sp / k,
        observed: sy / k,
        gap: (sp / k - sy / k).abs(),
        brier: sb / k,
    }
}

/// Count-weighted mean of the groups' gaps.
fn weighted_gap<K: Ord>(ps: &[Prediction], key: impl Fn(&Prediction) -> K) -> f64 {
    let mut groups: BTreeMap<K, Vec<&Prediction>> = BTreeMap::new();
    for x in ps {
        groups.entry(key(x)).or_default().push(x);
    }
    let total: usize = groups.values().map(Vec::len).sum();
    if total == 0 {
        return 0.0;
    }
    groups
        .values()
        .map(|g| g.len() as f64 * fit(g.iter().copied()).gap)
        .sum::<f64>()
        / total as f64
}

fn overall(ps: &[Prediction]) -> Overall {
    Overall {
        gap: weighted_gap(ps, |x| x.cell.1.clone()),
        cell_gap: weighted_gap(ps, |x| x.cell.clone()),
        brier: fit(ps.iter()).brier,
        n: ps.len(),
    }
}

/// One phase: `n` episodes from `seed0`, profile k mod 6, with `cal` (None: hand-set).
fn phase(
    lib: &PrimitiveLibrary,
    opts: &CalibrateOptions,
    seed0: u64,
    cal: Option<Arc<Calibration>>,
    on_episode: &(dyn Fn() + Sync),
) -> Result<Vec<(EpisodeSummary, Vec<LogLine>)>, SystemError> {
    let profiles = UserModel::all();
    let ks: Vec<u64> = (0..opts.episodes as u64).collect();
    let out = run_parallel(&ks, opts.threads, |k| {
        let m = profiles[(k % profiles.len() as u64) as usize];
        let sc = Scenario {
            label: format!("calibrate {m}"),
            user_model: m,
            user_true: m,
            model_error: opts.model_error,
            robot: opts.robot.clone(),
            calibration: cal.clone(),
            ..Scenario::default()
        };
        let r = run_scenario(lib, &sc, seed0 + k, None).map(|o| (o.summary, o.log));
        on_episode();
        r
    });
    out.into_iter().collect()
}

/// Runs the calibration experiment (see the module doc); `on_episode` is called as each of the
/// 3 × `episodes` episodes ends.
pub fn run(
    lib: &PrimitiveLibrary,
    opts: &CalibrateOptions,
    on_episode: &(dyn Fn() + Sync),
) -> Result<CalibrateReport, SystemError> {
    let n = opts.episodes.max(1) as u64;
    let opts = &CalibrateOptions {
        episodes: n as usize,
        ..opts.clone()
    };
    let test_seed = opts.seed.checked_add(n).ok_or_else(|| {
        CalibrationError::Invalid(format!(
            "seed {} + {n} episodes passes the largest seed",
            opts.seed
        ))
    })?;
    if test_seed.checked_add(n - 1).is_none() {
        return Err(CalibrationError::Invalid(format!(
            "seed {} + 2 × {n} episodes passes the largest seed",
            opts.seed
        ))
        .into());
    }
    Scenario {
        model_error: opts.model_error,
        robot: opts.robot.clone(),
        ..Scenario::default()
    }
    .validate()?;
    let train = phase(lib, opts, opts.seed, None, on_episode)?;
    let mut cal = Calibrator::new(opts.prior_strength)?;
    for (s, log) in &train {
        cal.add_lines(log, &format!("episode {}", s.seed))?;
    }
    // Through the file's text, as `tandem run --calibration FILE` reads it.
    let calibration = Calibration::from_json(&cal.finish()?.to_json(), "calibration")?;
    let shared = Arc::new(calibration.clone());
    let before = phase(lib, opts, test_seed, None, on_episode)?;
    let after = phase(lib, opts, test_seed, Some(shared), on_episode)?;
    let preds = |eps: &[(EpisodeSummary, Vec<LogLine>)]| -> Vec<Prediction> {
        eps.iter().flat_map(|(_, l)| predictions(l)).collect()
    };
    let (pb, pa) = (preds(&before), preds(&after));
    let mut names: Vec<&String> = pb.iter().chain(&pa).map(|x| &x.cell.1).collect();
    names.sort();
    names.dedup();
    let actions = names
        .into_iter()
        .map(|a| ActionRow {
            action: a.clone(),
            before: fit(pb.iter().filter(|x| x.cell.1 == *a)),
            after: fit(pa.iter().filter(|x| x.cell.1 == *a)),
        })
        .collect();
    let row = |label: &str, eps: &[(EpisodeSummary, Vec<LogLine>)]| {
        let s: Vec<EpisodeSummary> = eps.iter().map(|e| e.0.clone()).collect();
        Row::from_episodes(label, &s)
    };
    let (ob, oa) = (overall(&pb), overall(&pa));
    let train_row = row("train: hand-set model", &train);
    let before_row = row("test: hand-set model", &before);
    let after_row = row("test: calibrated model", &after);
    let violations = train_row.violations + before_row.violations + after_row.violations;
    let checks = vec![
        Check {
            what: format!(
                "mean absolute gap after calibration {:.4} <= half of the hand-set model's {:.4}",
                oa.gap, ob.gap
            ),
            passed: oa.gap <= 0.5 * ob.gap,
        },
        Check {
            what: format!(
                "safety: {violations} violations over the {} episodes",
                3 * n
            ),
            passed: violations == 0,
        },
    ];
    Ok(CalibrateReport {
        train: train_row,
        test_before: before_row,
        test_after: after_row,
        actions,
        before: ob,
        after: oa,
        calibration,
        checks,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pred(a: &str, p: f64, y: bool) -> Prediction {
        Prediction {
            cell: ("m".into(), a.into(), vec![]),
            p,
            y,
        }
    }

    #[test]
    fn fit_gap_and_brier() {
        let ps = [pred("a", 0.9, true), pred("a", 0.9, false)];
        let f = fit(ps.iter());
        assert_eq!(f.n, 2);
        assert!((f.gap - 0.4).abs() < 1e-12);
        assert!((f.brier - (0.01 + 0.81) / 2.0).abs() < 1e-12);
        // Weighted over actions: a's gap 0.4 (2 predictions), b's 0 (1 prediction).
        let mut all = ps.to_vec();
        all.push(pred("b", 1.0, true));
        assert!((overall(&all).gap - 0.8 / 3.0).abs() < 1e-12);
    }
}
