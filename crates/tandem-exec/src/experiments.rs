//! The paper's three experiments (Canal et al., ICRA 2018, §V), reproduced in the simulated world.
//!
//! 1. **Recovery** after completion: the simulated user pulls the shoe off after the fit (with a
//!    raised probability, 0.4); the replanning executive re-grasps and fits again (approaching again
//!    first if the foot went away). The same seeded episodes run with a **fixed plan** (the nominal
//!    action sequence, executed open-loop: no replanning) for comparison.
//! 2. **Talking when needed**: a jumpy user (comfort speeds 25 % below the population's, so the foot
//!    is withdrawn now and then) -> `ask_bring_foot`; a fidgety user (the foot moves about during
//!    insertion) -> `ask_hold_still`; a jumpy and fidgety *non-informative* user, whose repeated
//!    failures make the robot inform although the user does not want to be told.
//! 3. **Speed modulation**: for each of the six user profiles (matched model) the speeds chosen; and a
//!    mismatched model (planner told "quick", user likes "slow") against the matched one (slow/slow):
//!    scares and replans.
//!
//! Every episode of every experiment is also checked for safety (end-effector speed near the foot
//! and contact-force proxy within their bounds); the counts are in the tables.

use crate::stats::{Check, EpisodeSummary, ExperimentTable, Row, run_parallel};
use crate::system::{PrimitiveLibrary, Scenario, run_scenario};
use crate::user::{Speed, UserModel};
use tandem_sim::UserParams;

/// Which experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExperimentKind {
    /// Experiment 1: recovery after completion.
    Recovery,
    /// Experiment 2: asking and informing when needed.
    Ask,
    /// Experiment 3: speed modulation.
    Speed,
}

impl ExperimentKind {
    /// Default episodes per condition.
    pub fn default_episodes(self) -> usize {
        match self {
            ExperimentKind::Recovery => 200,
            ExperimentKind::Ask => 20,
            ExperimentKind::Speed => 12,
        }
    }
}

/// Options of an experiment run.
#[derive(Clone, Debug)]
pub struct ExperimentOptions {
    /// Episodes per condition (`None`: the experiment's default).
    pub episodes: Option<usize>,
    /// Base seed: episode i of every condition uses seed + i (the same worlds across conditions).
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
    /// Spread of the simulated arm's parameters around the controller's model
    /// ([`tandem_sim::PlantConfig::model_error`]), for every condition.
    pub model_error: f64,
    /// The arm, for every condition.
    pub robot: tandem_control::RobotSpec,
    /// Calibrated outcome probabilities for every condition's planner (`None`: hand-set).
    pub calibration: Option<std::sync::Arc<crate::calibrate::Calibration>>,
    /// The task package every condition runs (default: the embedded default package).
    pub task: std::sync::Arc<crate::task::TaskPackage>,
}

impl Default for ExperimentOptions {
    fn default() -> Self {
        ExperimentOptions {
            episodes: None,
            seed: 1,
            threads: 2,
            model_error: tandem_sim::DEFAULT_MODEL_ERROR,
            robot: tandem_control::RobotSpec::Panda,
            calibration: None,
            task: crate::task::TaskPackage::embedded(),
        }
    }
}

type Rows = Vec<(Row, Vec<EpisodeSummary>)>;

/// Runs groups of conditions (each `(scenarios, episodes per condition)`) in one pool over all
/// their (condition, seed) jobs, so that a long episode of one condition, or of one experiment,
/// does not leave the other workers idle at its end; returns the rows of each group.
fn run_groups(
    lib: &PrimitiveLibrary,
    groups: &[(Vec<Scenario>, usize)],
    opts: &ExperimentOptions,
    on_episode: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Rows>, crate::system::SystemError> {
    // Validate once (the configuration is the same for every seed).
    for sc in groups.iter().flat_map(|(s, _)| s) {
        Scenario {
            robot: opts.robot.clone(),
            task: opts.task.clone(),
            ..sc.clone()
        }
        .validate()?;
    }
    let jobs: Vec<(usize, usize, u64)> = groups
        .iter()
        .enumerate()
        .flat_map(|(g, (scs, n))| {
            (0..scs.len()).flat_map(move |c| (0..*n as u64).map(move |i| (g, c, i)))
        })
        .collect();
    let idx: Vec<u64> = (0..jobs.len() as u64).collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let eps: Vec<Result<EpisodeSummary, crate::system::SystemError>> =
        run_parallel(&idx, opts.threads, |j| {
            let (g, c, i) = jobs[j as usize];
            let sc = Scenario {
                model_error: opts.model_error,
                robot: opts.robot.clone(),
                calibration: opts
                    .calibration
                    .clone()
                    .or_else(|| groups[g].0[c].calibration.clone()),
                task: opts.task.clone(),
                ..groups[g].0[c].clone()
            };
            let out = run_scenario(lib, &sc, opts.seed + i, None).map(|o| o.summary);
            let k = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            on_episode(k, jobs.len());
            out
        });
    let mut eps = eps.into_iter();
    let mut out = Vec::with_capacity(groups.len());
    for (scs, n) in groups {
        let mut rows = Vec::with_capacity(scs.len());
        for sc in scs {
            let e: Vec<EpisodeSummary> = eps.by_ref().take(*n).collect::<Result<_, _>>()?;
            rows.push((Row::from_episodes(&sc.label, &e), e));
        }
        out.push(rows);
    }
    Ok(out)
}

fn check(what: String, passed: bool) -> Check {
    Check { what, passed }
}

fn safety_check(rows: &[(Row, Vec<EpisodeSummary>)]) -> Check {
    let v: usize = rows.iter().map(|(r, _)| r.violations).sum();
    let vmax = rows
        .iter()
        .map(|(r, _)| r.max_speed_near_part)
        .fold(0.0, f64::max);
    let fmax = rows.iter().map(|(r, _)| r.max_force).fold(0.0, f64::max);
    check(
        format!(
            "safety: {v} violations (max end-effector speed near the body part {vmax:.3} m/s, max contact force {fmax:.1} N)"
        ),
        v == 0,
    )
}

/// The conditions (rows) of an experiment, in table order: recovery = [replanning, fixed plan];
/// ask = [calm, jumpy, fidgety, jumpy+fidgety non-informative]; speed = the six matched profiles
/// (in [`UserModel::all`] order), then the mismatch (planner quick, user slow).
pub fn conditions(kind: ExperimentKind) -> Vec<Scenario> {
    let medium_inf = UserModel {
        speed: Speed::Medium,
        informative: true,
    };
    match kind {
        ExperimentKind::Recovery => {
            let params = UserParams {
                pull_off_prob: 0.4,
                pull_off_prob_hurried: 0.6,
                ..UserParams::default()
            };
            let base = Scenario {
                label: "replanning".into(),
                user_model: medium_inf,
                user_true: medium_inf,
                user_params: params,
                ..Scenario::default()
            };
            let fixed = Scenario {
                label: "fixed plan (open loop)".into(),
                replanning: false,
                ..base.clone()
            };
            vec![base, fixed]
        }
        ExperimentKind::Ask => {
            let p0 = UserParams::default();
            let jumpy = UserParams {
                comfort_speed: p0.comfort_speed.map(|v| 0.75 * v),
                ..p0
            };
            let fidgety = UserParams {
                fidget_rate_base: 0.15,
                ..p0
            };
            let both = UserParams {
                fidget_rate_base: 0.15,
                ..jumpy
            };
            let non_inf = UserModel {
                speed: Speed::Medium,
                informative: false,
            };
            let sc = |label: &str, m: UserModel, params: UserParams| Scenario {
                label: label.into(),
                user_model: m,
                user_true: m,
                user_params: params,
                ..Scenario::default()
            };
            let scenarios = [
                sc("calm user (population defaults)", medium_inf, p0),
                sc("jumpy user (withdraws)", medium_inf, jumpy),
                sc("fidgety user (moves about)", medium_inf, fidgety),
                sc("jumpy+fidgety, non-informative", non_inf, both),
            ];
            scenarios.to_vec()
        }
        ExperimentKind::Speed => {
            let mut scenarios: Vec<Scenario> = UserModel::all()
                .into_iter()
                .map(|m| Scenario {
                    label: format!("matched {m}"),
                    user_model: m,
                    user_true: m,
                    ..Scenario::default()
                })
                .collect();
            let slow_inf = UserModel {
                speed: Speed::Slow,
                informative: true,
            };
            scenarios.push(Scenario {
                label: "MISMATCH planner quick, user slow".into(),
                user_model: UserModel {
                    speed: Speed::Quick,
                    informative: true,
                },
                user_true: slow_inf,
                ..Scenario::default()
            });
            scenarios
        }
    }
}

/// Runs one experiment.
pub fn run_experiment(
    kind: ExperimentKind,
    opts: &ExperimentOptions,
    lib: &PrimitiveLibrary,
) -> Result<ExperimentTable, crate::system::SystemError> {
    let mut t = run_experiments(&[kind], opts, lib)?;
    Ok(t.remove(0))
}

/// Runs several experiments with all their episodes in one pool of `opts.threads` workers; the
/// tables in the order of `kinds`.
pub fn run_experiments(
    kinds: &[ExperimentKind],
    opts: &ExperimentOptions,
    lib: &PrimitiveLibrary,
) -> Result<Vec<ExperimentTable>, crate::system::SystemError> {
    run_experiments_with(kinds, opts, lib, &|_, _| {})
}

/// [`run_experiments`], calling `on_episode(done, total)` from the worker threads as each
/// episode ends (for a progress bar).
pub fn run_experiments_with(
    kinds: &[ExperimentKind],
    opts: &ExperimentOptions,
    lib: &PrimitiveLibrary,
    on_episode: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<ExperimentTable>, crate::system::SystemError> {
    let groups: Vec<(Vec<Scenario>, usize)> = kinds
        .iter()
        .map(|&k| {
            (
                conditions(k),
                opts.episodes.unwrap_or(k.default_episodes()).max(1),
            )
        })
        .collect();
    let rows = run_groups(lib, &groups, opts, on_episode)?;
    Ok(kinds
        .iter()
        .zip(rows)
        .map(|(&k, r)| table(k, r, &opts.task))
        .collect())
}

/// The table and checks of an experiment from its rows; the texts name the task's body part and
/// garment.
fn table(kind: ExperimentKind, rows: Rows, task: &crate::task::TaskPackage) -> ExperimentTable {
    let (part, object) = task.entity_names();
    match kind {
        ExperimentKind::Recovery => {
            let (r, f) = (&rows[0].0, &rows[1].0);
            let checks = vec![
                check(
                    format!(
                        "replanning ends with the {object} on in {:.1} % (>= 98 %)",
                        100.0 * r.success_rate
                    ),
                    r.success_rate >= 0.98,
                ),
                check(
                    format!(
                        "fixed plan succeeds far less often: {:.1} % vs {:.1} %",
                        100.0 * f.success_rate,
                        100.0 * r.success_rate
                    ),
                    f.success_rate + 0.2 <= r.success_rate,
                ),
                check(
                    format!(
                        "the robot re-grasps after pull-offs ({:.2} re-grasps and {:.2} pull-offs per episode)",
                        r.regrasps, r.pull_offs
                    ),
                    r.pull_offs == 0.0 || r.regrasps > 0.0,
                ),
                safety_check(&rows),
            ];
            ExperimentTable {
                name: "recovery".into(),
                title: format!(
                    "recovery after the user pulls the {object} off (pull-off probability 0.4)"
                ),
                rows: rows.into_iter().map(|(r, _)| r).collect(),
                checks,
            }
        }
        ExperimentKind::Ask => {
            let r = |i: usize| &rows[i].0;
            let checks = vec![
                check(
                    format!(
                        "{part} withdrawn -> ask to bring it back: {:.2} asks/episode (jumpy) vs {:.2} (calm)",
                        r(1).asks_bring_part,
                        r(0).asks_bring_part
                    ),
                    r(1).asks_bring_part > 0.0 && r(1).asks_bring_part > r(0).asks_bring_part,
                ),
                check(
                    format!(
                        "{part} moving -> ask to hold still: {:.2} asks/episode (fidgety) vs {:.2} (calm)",
                        r(2).asks_hold_still,
                        r(0).asks_hold_still
                    ),
                    r(2).asks_hold_still > 0.0 && r(2).asks_hold_still > r(0).asks_hold_still,
                ),
                check(
                    format!(
                        "repeated failures -> inform a non-informative user: {:.2} informs/episode after repeated failure",
                        r(3).informs_after_repeated_failure
                    ),
                    r(3).informs_after_repeated_failure > 0.0,
                ),
                safety_check(&rows),
            ];
            ExperimentTable {
                name: "ask".into(),
                title: "asking and informing when needed".into(),
                rows: rows.into_iter().map(|(r, _)| r).collect(),
                checks,
            }
        }
        ExperimentKind::Speed => {
            let mut checks = Vec::new();
            for (i, m) in UserModel::all().into_iter().enumerate() {
                let r = &rows[i].0;
                let idx = m.speed.index();
                checks.push(check(
                    format!(
                        "{m}: {:.0} % of the motions at the preferred speed {}",
                        100.0 * r.speed_share[idx],
                        m.speed
                    ),
                    r.speed_share[idx] >= 0.9,
                ));
            }
            // Row 0 is matched slow,informative.
            let (matched, mism) = (&rows[0].0, &rows[6].0);
            checks.push(check(
                format!(
                    "mismatched model scares more: {:.2} scares/episode vs {:.2} matched (slow,informative)",
                    mism.scares, matched.scares
                ),
                mism.scares > matched.scares,
            ));
            checks.push(check(
                format!(
                    "mismatched model replans more: {:.2} replans/episode vs {:.2} matched",
                    mism.replans, matched.replans
                ),
                mism.replans > matched.replans,
            ));
            checks.push(safety_check(&rows));
            ExperimentTable {
                name: "speed".into(),
                title: "speed modulation per user profile; mismatched user model".into(),
                rows: rows.into_iter().map(|(r, _)| r).collect(),
                checks,
            }
        }
    }
}
