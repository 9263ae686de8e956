//! Calibration from experience: the shoe domain's outcome probabilities estimated from episode
//! logs, shared by both levels (Canal et al., ICRA 2018, §VI: "probabilities shared by the
//! high-level and the low-level actions").
//!
//! **Estimate.** For every user profile (the planner's model of the user, `user_model` of the log's
//! [`Record::EpisodeStart`]), every ground action `a` (its speed is an argument of the action, so
//! the estimate is per speed) and every pre-state `s` the executive observed before it
//! ([`Record::Observe`]), the successors observed after it ([`Record::Outcome`]) are counted,
//! `n_i = #(s → s'_i)`. The outcome distribution is a categorical with a Dirichlet prior centred on
//! the hand-set domain model, `α_i = κ · P_model(s'_i | s, a)` with the prior strength `κ`
//! ([`DEFAULT_PRIOR_STRENGTH`] = 2 pseudo-counts: the model is worth two observations), so the
//! posterior is `Dir(α + n)` and its mean, the calibrated probability, is
//!
//! ```text
//!     P_cal(s'_i | s, a) = (κ P_model(s'_i | s, a) + n_i) / (κ + N),   N = Σ_i n_i
//! ```
//!
//! (Gelman et al., *Bayesian Data Analysis*, 3rd ed., §5.2 / §23.2: the Dirichlet–multinomial
//! conjugate pair). A successor the model did not predict has `α_i = 0` and takes `n_i / (κ + N)`.
//!
//! **Pooled over the memory facts.** The executive's memory facts (`(informed)`, `(failed)`,
//! `(repeated-failure)`) change the rewards, not what the user and the world do, and a planner
//! given exact-state estimates only where it has been would steer into the memory variants it has
//! not seen, where the hand-set optimism still holds. So the estimate is hierarchical (a two-level
//! Dirichlet backoff): the states that differ only in memory facts pool their counts by the
//! *observable* part of the successor, `n₁ᵢ` of `N₁`, into `P₁ = (κ P_model + n₁ᵢ) / (κ + N₁)`, and
//! each state's own counts refine it, `P_cal = (κ P₁ + n_i) / (κ + N)`. Every memory variant of
//! an observed state gets an entry (with `n = 0` when unseen: then `P_cal = P₁`); the memory
//! facts of a successor are the model's (its most probable successor with those observables, as
//! the executive keeps them), or the domain's rules ([`Memory::after_unpredicted`]) for one the
//! model does not predict.
//! The prior is always the embedded hand-set model (never the predictions written in the log, which
//! may come from a calibrated planner), so calibrating again from more logs does not count the
//! prior twice.
//!
//! **Low level.** Per motion primitive and speed, the success rate (the action's intended fact holds
//! after it: `(shoe-grasped)`, `(at-foot)`, `(shoe-fitted)`, `(shoe-released)`) and, from the
//! body's [`Record::MotionQuality`] records, the mean per-step forward-variable log-likelihood of
//! the tracked path under the primitive's HSMM for successful and failed runs, and the area under
//! the ROC curve of "low log-likelihood predicts failure" (Mann–Whitney U / (n_s n_f); 0.5 is chance).
//!
//! **Planning with it** ([`calibrated_task`]): every calibrated (ground action, pre-state) splits
//! its action in two: a copy whose precondition is exactly that state and whose outcomes produce
//! each calibrated successor with its posterior probability (reward: the original outcomes' reward
//! for that successor, their expected reward for a successor the model did not predict), placed
//! right after the original, and the original restricted to every other state. The names stay, so
//! dispatch is unchanged, and the result is still a `tandem_ppddl::Task` solved by
//! `tandem_mdp::Policy`. With zero counts it plans exactly the hand-set policy.
//!
//! **File.** [`Calibration`] is written as pretty JSON (`format` = [`CALIBRATION_FORMAT`],
//! `version` = [`CALIBRATION_VERSION`], entries sorted), so two calibrations diff line by line.
//!
//! **Bad input.** A log of another domain or format version, or a line that is not a record of
//! this format, is an error naming the file and the line; a last line cut off (no newline at the
//! end, not valid JSON: a log being written, or a crashed run) is skipped with a warning. A UTF-8
//! byte-order mark and LF, CRLF or CR line ends are accepted. Nothing here panics on any input.

pub mod experiment;
pub mod person;

use crate::log::{LOG_FORMAT_VERSION, LogLine, Record};
use crate::outcome::successors;
use crate::planner::{PlannerError, load_task, solve_task};
use crate::symbolic::{FactMap, Memory};
use crate::task::{ActionSpec, TaskPackage};
use crate::user::UserModel;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use tandem_mdp::Policy;
use tandem_ppddl::{Condition, Effect, GroundAction, Outcome, State, Task};

/// The `format` field of a calibration file.
pub const CALIBRATION_FORMAT: &str = "tandem-calibration";
/// The `version` field of a calibration file written now.
pub const CALIBRATION_VERSION: u32 = 1;
/// Default prior strength κ: the hand-set model counts as this many observations.
pub const DEFAULT_PRIOR_STRENGTH: f64 = 2.0;
/// Largest prior strength accepted (beyond it the data would never move the estimate).
pub const MAX_PRIOR_STRENGTH: f64 = 1e6;
/// Tolerance on the sum of a calibrated distribution.
const SUM_TOLERANCE: f64 = 1e-6;

/// Errors of calibration.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// A line of a log (or of a calibration file) is not what it must be.
    #[error("{file}:{line}: {msg}")]
    Line {
        /// The file.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// A file as a whole is not what it must be (unreadable, not UTF-8, wrong format or version).
    #[error("{file}: {msg}")]
    File {
        /// The file.
        file: String,
        /// What is wrong.
        msg: String,
    },
    /// The calibration is of another domain than the planner's.
    #[error(
        "the calibration is of domain {found:?}, but the planner's domain is {expected:?}; calibrate from logs of this domain"
    )]
    Domain {
        /// The calibration's domain.
        found: String,
        /// The planner's domain.
        expected: String,
    },
    /// An entry of a calibration does not fit the domain (unknown action or fact, bad
    /// probabilities).
    #[error("calibration, profile {profile}, action {action:?}: {msg}")]
    Entry {
        /// The profile.
        profile: String,
        /// The ground action.
        action: String,
        /// What is wrong.
        msg: String,
    },
    /// The prior strength is not a positive finite number of at most [`MAX_PRIOR_STRENGTH`].
    #[error("prior strength {0}: must be finite, above 0 and at most 1e6")]
    PriorStrength(f64),
    /// An option or a combination of them is out of range.
    #[error("{0}")]
    Invalid(String),
    /// The embedded domain did not load or solve.
    #[error(transparent)]
    Planner(#[from] PlannerError),
}

/// A calibration: per profile, the estimated outcome distributions; per primitive and speed, the
/// low level's figures. Serialised as the calibration file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Always [`CALIBRATION_FORMAT`].
    pub format: String,
    /// [`CALIBRATION_VERSION`].
    pub version: u32,
    /// The PPDDL domain the logs were planned in (`shoe-fitting`).
    pub domain: String,
    /// Prior strength κ (pseudo-counts of the hand-set model).
    pub prior_strength: f64,
    /// Episodes read (an [`Record::EpisodeStart`] each).
    pub episodes: usize,
    /// Per profile, sorted by profile.
    pub profiles: Vec<ProfileCalibration>,
    /// Per primitive and speed, sorted.
    pub primitives: Vec<PrimitiveStats>,
}

/// The calibrated outcome distributions of one user profile.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfileCalibration {
    /// The planner's model of the user, e.g. `slow,informative`.
    pub profile: String,
    /// The PPDDL problem planned for, e.g. `slow-informative`.
    pub problem: String,
    /// Per (ground action, pre-state), sorted by action then pre-state.
    pub entries: Vec<Entry>,
}

/// The calibrated outcome distribution of a ground action in one pre-state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Ground action name, e.g. `approach_foot slow`.
    pub action: String,
    /// Its speed argument, if it has one.
    pub speed: Option<String>,
    /// True facts of the pre-state (the executive's observation before the action).
    pub pre: Vec<String>,
    /// Observations N of the action in this state.
    pub n: u64,
    /// Observations N₁ of the action in the states that differ from this one only in the
    /// executive's memory facts (`(informed)`, `(failed)`, `(repeated-failure)`), this one included.
    pub pooled_n: u64,
    /// The successors: predicted by the model or observed, sorted by their facts.
    pub successors: Vec<SuccessorEstimate>,
}

/// One successor of an [`Entry`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuccessorEstimate {
    /// True facts of the successor.
    pub facts: Vec<String>,
    /// The hand-set model's probability P_model (the prior's mean).
    pub prior: f64,
    /// Times observed in this state, n_i.
    pub count: u64,
    /// Times its observable part was observed in the pooled states, n₁ᵢ.
    pub pooled_count: u64,
    /// The calibrated probability (κ P₁ + n_i) / (κ + N), with P₁ = (κ P_model + n₁ᵢ) / (κ + N₁).
    pub posterior: f64,
}

/// The low level's figures for one primitive at one speed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrimitiveStats {
    /// The primitive (`grasp_shoe`, ..., `retreat`).
    pub primitive: String,
    /// The speed.
    pub speed: String,
    /// Runs (motion actions that used it).
    pub runs: u64,
    /// Runs whose action achieved its intended fact.
    pub successes: u64,
    /// successes / runs.
    pub success_rate: f64,
    /// Runs with a [`Record::MotionQuality`] record.
    pub quality_runs: u64,
    /// Mean per-step forward-variable log-likelihood of successful runs (nats per step).
    pub mean_loglik_success: Option<f64>,
    /// The same for failed runs.
    pub mean_loglik_failure: Option<f64>,
    /// Area under the ROC curve of a threshold on the log-likelihood as a predictor of failure
    /// (the probability that a failed run scores lower than a successful one; ties count half).
    pub auc_failure: Option<f64>,
}

impl Calibration {
    /// The calibration of `profile` (e.g. `slow,informative`), if any episode of it was read.
    pub fn profile(&self, profile: &str) -> Option<&ProfileCalibration> {
        self.profiles.iter().find(|p| p.profile == profile)
    }

    /// The calibration file's text (pretty JSON, one field a line, a final newline).
    pub fn to_json(&self) -> String {
        // Plain data: serialisation cannot fail.
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Reads a calibration file's text (`file` names it in errors): a leading byte-order mark is
    /// skipped; the format, version and domain are checked, and every entry is checked against the
    /// embedded domain ([`calibrated_task`] for each profile), so a file that loads also plans.
    pub fn from_json(text: &str, file: &str) -> Result<Calibration, CalibrationError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| CalibrationError::Line {
                file: file.to_string(),
                line: e.line(),
                msg: format!("not a calibration file (invalid JSON): {e}"),
            })?;
        let format = v.get("format").and_then(|f| f.as_str()).unwrap_or("");
        if format != CALIBRATION_FORMAT {
            return Err(CalibrationError::File {
                file: file.to_string(),
                msg: format!(
                    "not a calibration file: format {format:?}, expected {CALIBRATION_FORMAT:?}"
                ),
            });
        }
        let version = v.get("version").and_then(|f| f.as_u64());
        if version != Some(u64::from(CALIBRATION_VERSION)) {
            return Err(CalibrationError::File {
                file: file.to_string(),
                msg: format!(
                    "calibration file version {}, this tandem reads version {CALIBRATION_VERSION}",
                    version.map_or("missing".to_string(), |v| v.to_string())
                ),
            });
        }
        let cal: Calibration = serde_json::from_str(text).map_err(|e| CalibrationError::Line {
            file: file.to_string(),
            line: e.line(),
            msg: format!("invalid calibration file: {e}"),
        })?;
        cal.validate()?;
        Ok(cal)
    }

    /// Reads a calibration file of at most `max_bytes` bytes (see [`Calibration::from_json`]).
    pub fn load(path: &Path, max_bytes: u64) -> Result<Calibration, CalibrationError> {
        let file = path.display().to_string();
        let bytes = tandem_motion::io::read_bytes_limited(path, max_bytes).map_err(|e| {
            CalibrationError::File {
                file: file.clone(),
                msg: e.to_string(),
            }
        })?;
        let text = std::str::from_utf8(&bytes).map_err(|e| CalibrationError::Line {
            file: file.clone(),
            line: line_of(&bytes, e.valid_up_to()),
            msg: format!("not UTF-8 text: {e}"),
        })?;
        Calibration::from_json(text, &file)
    }

    /// Checks the calibration against the embedded domain: its domain, its prior strength, and
    /// every profile's entries (see [`calibrated_task`]).
    pub fn validate(&self) -> Result<(), CalibrationError> {
        check_strength(self.prior_strength)?;
        let expected = garment_domain_name()?;
        if self.domain != expected {
            return Err(CalibrationError::Domain {
                found: self.domain.clone(),
                expected,
            });
        }
        for p in &self.profiles {
            let m: UserModel = p.profile.parse().map_err(|e| CalibrationError::Entry {
                profile: p.profile.clone(),
                action: String::new(),
                msg: format!("{e}"),
            })?;
            calibrated_task(&load_task(m)?, p)?;
        }
        Ok(())
    }

    /// The task for user model `m` with this calibration's probabilities (the hand-set task when
    /// no episode of `m` was calibrated).
    pub fn task_for(&self, m: UserModel) -> Result<Task, CalibrationError> {
        let task = load_task(m)?;
        if self.domain != task.domain {
            return Err(CalibrationError::Domain {
                found: self.domain.clone(),
                expected: task.domain,
            });
        }
        match self.profile(&m.to_string()) {
            Some(p) => calibrated_task(&task, p),
            None => Ok(task),
        }
    }
}

/// Solves the shoe task for `m`, with the calibrated probabilities when `cal` is given (the
/// hand-set task and [`crate::planner::solve`]'s solver otherwise).
pub fn solve_with(m: UserModel, cal: Option<&Calibration>) -> Result<Policy, CalibrationError> {
    let task = match cal {
        Some(c) => c.task_for(m)?,
        None => load_task(m)?,
    };
    Ok(solve_task(task)?)
}

fn check_strength(k: f64) -> Result<(), CalibrationError> {
    if k.is_finite() && k > 0.0 && k <= MAX_PRIOR_STRENGTH {
        Ok(())
    } else {
        Err(CalibrationError::PriorStrength(k))
    }
}

/// The embedded domain's name (`shoe-fitting`).
pub fn garment_domain_name() -> Result<String, CalibrationError> {
    Ok(load_task(UserModel::default())?.domain)
}

/// 1-based line of byte offset `at` (LF, CRLF or CR line ends).
pub(crate) fn line_of(bytes: &[u8], at: usize) -> usize {
    let prefix = &bytes[..at.min(bytes.len())];
    let mut line = 1;
    let mut i = 0;
    while i < prefix.len() {
        match prefix[i] {
            b'\n' => line += 1,
            b'\r' => {
                line += 1;
                if prefix.get(i + 1) == Some(&b'\n') {
                    i += 1;
                }
            }
            _ => {}
        }
        i += 1;
    }
    line
}

/// Splits text into (1-based line number, line) at LF, CRLF or CR; the flag says whether the text
/// ends with a line end (so the last line is complete).
fn split_lines(text: &str) -> (Vec<(usize, &str)>, bool) {
    let mut out = Vec::new();
    let b = text.as_bytes();
    let (mut start, mut i, mut n) = (0, 0, 1);
    while i < b.len() {
        if b[i] == b'\n' || b[i] == b'\r' {
            out.push((n, &text[start..i]));
            n += 1;
            if b[i] == b'\r' && b.get(i + 1) == Some(&b'\n') {
                i += 1;
            }
            start = i + 1;
        }
        i += 1;
    }
    let complete = start == b.len();
    if !complete {
        out.push((n, &text[start..]));
    }
    (out, complete)
}

/// Reads an episode log's bytes record by record (`file` names it in errors and warnings): UTF-8
/// with an optional BOM, LF, CRLF or CR line ends, blank lines skipped; a line that is not a record
/// is an error naming the file and line, except a last line cut off (no line end, not valid JSON),
/// which is skipped with a warning. `each` gets every record with its 1-based line.
pub(crate) fn read_log_bytes(
    bytes: &[u8],
    file: &str,
    warnings: &mut Vec<String>,
    each: &mut dyn FnMut(&Record, usize) -> Result<(), CalibrationError>,
) -> Result<(), CalibrationError> {
    let text = std::str::from_utf8(bytes).map_err(|e| CalibrationError::Line {
        file: file.to_string(),
        line: line_of(bytes, e.valid_up_to()),
        msg: format!("not UTF-8 text: {e}"),
    })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let (lines, complete) = split_lines(text);
    let last = lines.len();
    for (k, (n, l)) in lines.into_iter().enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<LogLine>(l) {
            Ok(line) => each(&line.record, n)?,
            Err(e) if k + 1 == last && !complete && (e.is_eof() || e.is_syntax()) => {
                warnings.push(format!(
                    "{file}:{n}: the last line is cut off (no line end, not valid JSON: {e}); skipped"
                ));
            }
            Err(e) => {
                return Err(CalibrationError::Line {
                    file: file.to_string(),
                    line: n,
                    msg: format!("not an episode-log record: {e}"),
                });
            }
        }
    }
    Ok(())
}

/// The fact a motion must make true to succeed (the executive's own test, on the logged facts:
/// the shoe package's `achieves`).
fn intended_fact(spec: &ActionSpec) -> Option<String> {
    match spec {
        ActionSpec::Motion { achieves, .. } => achieves
            .first()
            .map(|&i| format!("({})", TaskPackage::embedded().predicates[i].fact)),
        ActionSpec::Say { .. } => None,
    }
}

/// The shoe package's spec of a ground action.
fn spec_of(action: &str) -> Option<ActionSpec> {
    TaskPackage::embedded().action_of(action).cloned()
}

/// Observations of one (action, pre-state).
#[derive(Clone, Debug, Default)]
struct Cell {
    speed: Option<String>,
    counts: BTreeMap<Vec<String>, u64>,
}

#[derive(Debug)]
struct ProfileAcc {
    task: Task,
    cells: BTreeMap<(String, Vec<String>), Cell>,
}

#[derive(Clone, Debug, Default)]
struct PrimAcc {
    runs: u64,
    successes: u64,
    /// (log-likelihood per step, success) of the runs with a quality record.
    quality: Vec<(f64, bool)>,
}

/// The action between its [`Record::Action`] and its [`Record::Outcome`].
#[derive(Clone, Debug)]
struct Pending {
    action: String,
    speed: Option<String>,
    primitives: Vec<String>,
    schema: Option<ActionSpec>,
}

/// Where the reader is within the current episode.
#[derive(Clone, Debug, Default)]
struct Cursor {
    profile: Option<String>,
    pre: Option<Vec<String>>,
    pending: Option<Pending>,
    /// (primitive, speed, log-likelihood per step) of the pending action's motion records.
    quality: Vec<(String, String, f64)>,
}

/// Counts observed outcomes from episode logs and produces a [`Calibration`].
#[derive(Debug)]
pub struct Calibrator {
    prior_strength: f64,
    domain: String,
    profiles: BTreeMap<String, ProfileAcc>,
    primitives: BTreeMap<(String, String), PrimAcc>,
    episodes: usize,
    warnings: Vec<String>,
    cursor: Cursor,
}

impl Calibrator {
    /// A calibrator with prior strength κ = `prior_strength` (see the module doc).
    pub fn new(prior_strength: f64) -> Result<Calibrator, CalibrationError> {
        check_strength(prior_strength)?;
        Ok(Calibrator {
            prior_strength,
            domain: garment_domain_name()?,
            profiles: BTreeMap::new(),
            primitives: BTreeMap::new(),
            episodes: 0,
            warnings: Vec::new(),
            cursor: Cursor::default(),
        })
    }

    /// Warnings so far (a skipped truncated last line, each naming its file and line).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Episodes read so far.
    pub fn episodes(&self) -> usize {
        self.episodes
    }

    /// Reads one log file's bytes (`file` names it in errors and warnings). A file is a sequence of
    /// episodes; an episode cut off before its end counts with the actions it completed.
    pub fn add_log_bytes(&mut self, bytes: &[u8], file: &str) -> Result<(), CalibrationError> {
        self.cursor = Cursor::default();
        let mut warnings = std::mem::take(&mut self.warnings);
        let r = read_log_bytes(bytes, file, &mut warnings, &mut |rec, n| {
            self.add_record(rec, file, n)
        });
        self.warnings = warnings;
        self.cursor = Cursor::default();
        r
    }

    /// [`Calibrator::add_log_bytes`] for text.
    pub fn add_log_text(&mut self, text: &str, file: &str) -> Result<(), CalibrationError> {
        self.add_log_bytes(text.as_bytes(), file)
    }

    /// Reads the lines of an episode kept in memory (an experiment's [`LogLine`]s); `source`
    /// names it in errors.
    pub fn add_lines(&mut self, lines: &[LogLine], source: &str) -> Result<(), CalibrationError> {
        self.cursor = Cursor::default();
        for (i, l) in lines.iter().enumerate() {
            self.add_record(&l.record, source, i + 1)?;
        }
        self.cursor = Cursor::default();
        Ok(())
    }

    /// The accumulator of profile `m` (created with its hand-set task when new).
    fn profile_acc(&mut self, m: UserModel) -> Result<&mut ProfileAcc, CalibrationError> {
        use std::collections::btree_map::Entry as Slot;
        Ok(match self.profiles.entry(m.to_string()) {
            Slot::Occupied(o) => o.into_mut(),
            Slot::Vacant(v) => v.insert(ProfileAcc {
                task: load_task(m)?,
                cells: BTreeMap::new(),
            }),
        })
    }

    fn task_of(&self, file: &str, line: usize) -> Result<(&str, &Task), CalibrationError> {
        let err = |msg: &str| CalibrationError::Line {
            file: file.to_string(),
            line,
            msg: msg.to_string(),
        };
        let p = self
            .cursor
            .profile
            .as_deref()
            .ok_or_else(|| err("a record before the episode's start (episode_start)"))?;
        let acc = self
            .profiles
            .get(p)
            .ok_or_else(|| err("a record before the episode's start (episode_start)"))?;
        Ok((p, &acc.task))
    }

    fn add_record(&mut self, r: &Record, file: &str, line: usize) -> Result<(), CalibrationError> {
        let err = |msg: String| CalibrationError::Line {
            file: file.to_string(),
            line,
            msg,
        };
        match r {
            Record::EpisodeStart {
                user_model,
                problem,
                domain,
                log_version,
                ..
            } => {
                if *log_version == 0 || *log_version > LOG_FORMAT_VERSION {
                    return Err(err(format!(
                        "episode log format version {log_version}; this tandem reads versions 1 to {LOG_FORMAT_VERSION}"
                    )));
                }
                if !domain.is_empty() && *domain != self.domain {
                    return Err(err(format!(
                        "a log of domain {domain:?}; the calibration is of domain {:?}",
                        self.domain
                    )));
                }
                if user_model.starts_with("learning") {
                    return Err(err(
                        "an episode of a learning planner (--adapt): its actions were planned for a changing profile; calibrate from episodes with a told user model".into(),
                    ));
                }
                let m: UserModel = user_model
                    .parse()
                    .map_err(|e| err(format!("user_model: {e}")))?;
                let key = m.to_string();
                self.profile_acc(m)?;
                let expected = self.profiles.get(&key).map(|a| a.task.problem.clone());
                if expected.as_deref() != Some(problem.as_str()) {
                    return Err(err(format!(
                        "problem {problem:?} is not the {:?} problem the user model {key} plans with",
                        expected.unwrap_or_default()
                    )));
                }
                self.episodes += 1;
                self.cursor = Cursor {
                    profile: Some(key),
                    ..Cursor::default()
                };
            }
            Record::Observe { facts } => {
                let (_, task) = self.task_of(file, line)?;
                let facts = checked_facts(task, facts).map_err(err)?;
                self.cursor.pre = Some(facts);
                self.cursor.pending = None;
                self.cursor.quality.clear();
            }
            Record::Action {
                action,
                speed,
                primitives,
                ..
            } => {
                let (_, task) = self.task_of(file, line)?;
                let pre = self.cursor.pre.as_ref().ok_or_else(|| {
                    err(format!(
                        "action {action:?} without an observation before it"
                    ))
                })?;
                let s = state_of(task, pre).map_err(err)?;
                let a = task
                    .actions
                    .iter()
                    .find(|g| g.name == *action)
                    .ok_or_else(|| {
                        err(format!(
                            "action {action:?} is not a ground action of problem {}",
                            task.problem
                        ))
                    })?;
                if !a.applicable(&s) {
                    return Err(err(format!(
                        "action {action:?} is not applicable in the observed state {}",
                        show(pre)
                    )));
                }
                self.cursor.pending = Some(Pending {
                    action: action.clone(),
                    speed: speed.clone(),
                    primitives: primitives.clone(),
                    schema: spec_of(action),
                });
            }
            Record::Outcome {
                action, observed, ..
            } => {
                let (profile, task) = self.task_of(file, line)?;
                let profile = profile.to_string();
                let observed = checked_facts(task, observed).map_err(err)?;
                let pending = self.cursor.pending.take().ok_or_else(|| {
                    err(format!("outcome of {action:?} without its action record"))
                })?;
                if pending.action != *action {
                    return Err(err(format!(
                        "outcome of {action:?} after the action {:?}",
                        pending.action
                    )));
                }
                let pre = self.cursor.pre.take().unwrap_or_default();
                let quality = std::mem::take(&mut self.cursor.quality);
                if let Some(acc) = self.profiles.get_mut(&profile) {
                    let cell = acc.cells.entry((action.clone(), pre)).or_default();
                    cell.speed = pending.speed.clone();
                    *cell.counts.entry(observed.clone()).or_default() += 1;
                }
                if let (Some(fact), Some(speed)) = (
                    pending.schema.as_ref().and_then(intended_fact),
                    pending.speed.as_ref(),
                ) {
                    let ok = observed.contains(&fact);
                    for (p, sp, ll) in quality {
                        self.primitives
                            .entry((p, sp))
                            .or_default()
                            .quality
                            .push((ll, ok));
                    }
                    for p in &pending.primitives {
                        let acc = self
                            .primitives
                            .entry((p.clone(), speed.clone()))
                            .or_default();
                        acc.runs += 1;
                        acc.successes += u64::from(ok);
                    }
                }
            }
            Record::MotionQuality {
                primitive,
                speed,
                loglik_per_step,
                ..
            } => {
                self.task_of(file, line)?;
                if self.cursor.pending.is_none() {
                    return Err(err(format!(
                        "motion quality of {primitive:?} outside an action"
                    )));
                }
                if loglik_per_step.is_finite() {
                    self.cursor
                        .quality
                        .push((primitive.clone(), speed.clone(), *loglik_per_step));
                }
            }
            Record::EpisodeEnd { .. } => self.cursor = Cursor::default(),
            _ => {}
        }
        Ok(())
    }

    /// The calibration of everything read so far.
    pub fn finish(&self) -> Result<Calibration, CalibrationError> {
        let mut profiles = Vec::new();
        for (name, acc) in &self.profiles {
            profiles.push(ProfileCalibration {
                profile: name.clone(),
                problem: acc.task.problem.clone(),
                entries: self.profile_entries(name, acc)?,
            });
        }
        let primitives = self
            .primitives
            .iter()
            .map(|((p, sp), acc)| primitive_stats(p, sp, acc))
            .collect();
        Ok(Calibration {
            format: CALIBRATION_FORMAT.into(),
            version: CALIBRATION_VERSION,
            domain: self.domain.clone(),
            prior_strength: self.prior_strength,
            episodes: self.episodes,
            profiles,
            primitives,
        })
    }

    /// The entries of one profile: every observed (action, pre-state), and every state that
    /// differs from one only in the executive's memory facts (see the module doc: pooled).
    fn profile_entries(
        &self,
        name: &str,
        acc: &ProfileAcc,
    ) -> Result<Vec<Entry>, CalibrationError> {
        let k = self.prior_strength;
        let task = &acc.task;
        let fm = FactMap::new(task, &TaskPackage::embedded()).map_err(PlannerError::from)?;
        let observable = |s: &State| fm.to_state(&fm.predicates(s), &Memory::default());
        // Pool: (action, observable pre-state) -> (speed, observable successor -> count, the
        // full pre-states seen).
        type Pool = (Option<String>, BTreeMap<State, u64>, Vec<State>);
        let mut pools: BTreeMap<(String, State), Pool> = BTreeMap::new();
        for ((action, pre), cell) in &acc.cells {
            let entry_err = |msg: String| CalibrationError::Entry {
                profile: name.to_string(),
                action: action.clone(),
                msg,
            };
            let s = state_of(task, pre).map_err(entry_err)?;
            let pool = pools
                .entry((action.clone(), observable(&s)))
                .or_insert_with(|| (cell.speed.clone(), BTreeMap::new(), Vec::new()));
            pool.2.push(s);
            for (facts, c) in &cell.counts {
                let t = state_of(task, facts).map_err(entry_err)?;
                *pool.1.entry(observable(&t)).or_default() += c;
            }
        }
        let memories = [
            (false, false, false),
            (true, false, false),
            (false, true, false),
            (true, true, false),
            (false, true, true),
            (true, true, true),
        ]
        .map(|(informed, failed, repeated_failure)| Memory {
            informed,
            failed,
            repeated_failure,
        });
        let mut entries = Vec::new();
        for ((action, base), (speed, pooled, seen)) in &pools {
            let Some(a) = task.actions.iter().position(|g| g.name == *action) else {
                continue;
            };
            let schema = spec_of(action);
            let pooled_n: u64 = pooled.values().sum();
            let mut states: Vec<State> = memories
                .iter()
                .map(|m| fm.to_state(&fm.predicates(base), m))
                .chain(seen.iter().cloned())
                .filter(|s| task.actions[a].applicable(s) && !task.is_goal(s))
                .collect();
            states.sort();
            states.dedup();
            for s in states {
                let pre = crate::symbolic::facts_of(task, &s);
                // The fine cell's counts by observable successor, and the full successors seen.
                let mut fine: BTreeMap<State, (u64, State)> = BTreeMap::new();
                if let Some(cell) = acc.cells.get(&(action.clone(), pre.clone())) {
                    for (facts, c) in &cell.counts {
                        if let Ok(t) = state_of(task, facts) {
                            let e = fine.entry(observable(&t)).or_insert((0, t));
                            e.0 += c;
                        }
                    }
                }
                let n: u64 = fine.values().map(|x| x.0).sum();
                // The model's successors by observable part (the most probable full state of each).
                let mut model: BTreeMap<State, (f64, State)> = BTreeMap::new();
                for x in successors(task, a, &s) {
                    let e = model
                        .entry(observable(&x.state))
                        .or_insert((0.0, x.state.clone()));
                    e.0 += x.prob;
                }
                let mut keys: Vec<&State> = model
                    .keys()
                    .chain(pooled.keys())
                    .chain(fine.keys())
                    .collect();
                keys.sort();
                keys.dedup();
                let mut succ: Vec<SuccessorEstimate> = keys
                    .into_iter()
                    .map(|o| {
                        let full = model
                            .get(o)
                            .map(|x| x.1.clone())
                            .or_else(|| fine.get(o).map(|x| x.1.clone()))
                            .unwrap_or_else(|| {
                                let motion = schema.as_ref().is_some_and(ActionSpec::is_motion);
                                let ok = schema
                                    .as_ref()
                                    .and_then(intended_fact)
                                    .and_then(|f| task.fact_index(&f))
                                    .is_none_or(|i| o.get(i));
                                let m = fm.memory(&s).after_unpredicted(
                                    schema.as_ref().is_some_and(ActionSpec::is_inform),
                                    motion,
                                    motion && !ok,
                                );
                                fm.to_state(&fm.predicates(o), &m)
                            });
                        let p = model.get(o).map_or(0.0, |x| x.0);
                        let n1 = pooled.get(o).copied().unwrap_or(0);
                        let c = fine.get(o).map_or(0, |x| x.0);
                        let p1 = dirichlet_mean(k, p, n1, pooled_n);
                        SuccessorEstimate {
                            facts: crate::symbolic::facts_of(task, &full),
                            prior: p,
                            count: c,
                            pooled_count: n1,
                            posterior: (k * p1 + c as f64) / (k + n as f64),
                        }
                    })
                    .collect();
                succ.sort_by(|x, y| x.facts.cmp(&y.facts));
                entries.push(Entry {
                    action: action.clone(),
                    speed: speed.clone(),
                    pre,
                    n,
                    pooled_n,
                    successors: succ,
                });
            }
        }
        entries.sort_by(|x, y| (&x.action, &x.pre).cmp(&(&y.action, &y.pre)));
        Ok(entries)
    }
}

/// The posterior mean of a Dirichlet(κ p + n) component: (κ p + n_i) / (κ + N).
pub fn dirichlet_mean(prior_strength: f64, prior: f64, count: u64, total: u64) -> f64 {
    (prior_strength * prior + count as f64) / (prior_strength + total as f64)
}

/// Area under the ROC curve of "a lower score predicts failure": the probability that a failed
/// run scores below a successful one, ties counting half (Mann–Whitney U / (n_s n_f); Hanley &
/// McNeil 1982). `None` without both classes.
pub fn auc_low_score_fails(runs: &[(f64, bool)]) -> Option<f64> {
    let ok: Vec<f64> = runs.iter().filter(|r| r.1).map(|r| r.0).collect();
    let bad: Vec<f64> = runs.iter().filter(|r| !r.1).map(|r| r.0).collect();
    if ok.is_empty() || bad.is_empty() {
        return None;
    }
    let mut u = 0.0;
    for f in &bad {
        for s in &ok {
            u += if f < s {
                1.0
            } else if f == s {
                0.5
            } else {
                0.0
            };
        }
    }
    Some(u / (ok.len() * bad.len()) as f64)
}

fn mean(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

fn primitive_stats(primitive: &str, speed: &str, acc: &PrimAcc) -> PrimitiveStats {
    PrimitiveStats {
        primitive: primitive.to_string(),
        speed: speed.to_string(),
        runs: acc.runs,
        successes: acc.successes,
        success_rate: if acc.runs > 0 {
            acc.successes as f64 / acc.runs as f64
        } else {
            0.0
        },
        quality_runs: acc.quality.len() as u64,
        mean_loglik_success: mean(acc.quality.iter().filter(|q| q.1).map(|q| q.0)),
        mean_loglik_failure: mean(acc.quality.iter().filter(|q| !q.1).map(|q| q.0)),
        auc_failure: auc_low_score_fails(&acc.quality),
    }
}

fn show(facts: &[String]) -> String {
    if facts.is_empty() {
        "(nothing holds)".into()
    } else {
        facts.join(" ")
    }
}

/// The facts sorted in the task's order, each checked to be a fluent fact of `task`.
fn checked_facts(task: &Task, facts: &[String]) -> Result<Vec<String>, String> {
    let s = state_of(task, facts)?;
    Ok(crate::symbolic::facts_of(task, &s))
}

/// The state whose true facts are `facts`.
fn state_of(task: &Task, facts: &[String]) -> Result<State, String> {
    let mut s = State::empty(task.facts.len());
    for f in facts {
        let i = task.fact_index(f).ok_or_else(|| {
            format!(
                "{f:?} is not a fluent fact of the {} domain",
                task.domain.as_str()
            )
        })?;
        s.set(i, true);
    }
    Ok(s)
}

/// The condition "the state is exactly `s`".
fn exactly(task: &Task, s: &State) -> Condition {
    let (pos, neg): (Vec<u32>, Vec<u32>) = (0..task.facts.len() as u32).partition(|&i| s.get(i));
    Condition::Lits { pos, neg }
}

/// The ground task with `cal`'s probabilities (see the module doc): each calibrated (action,
/// pre-state) becomes a copy of the action restricted to exactly that state, with one outcome per
/// calibrated successor, placed right after the original, which no longer applies there.
pub fn calibrated_task(task: &Task, cal: &ProfileCalibration) -> Result<Task, CalibrationError> {
    let mut by_action: BTreeMap<&str, Vec<(State, &Entry)>> = BTreeMap::new();
    for e in &cal.entries {
        let err = |msg: String| CalibrationError::Entry {
            profile: cal.profile.clone(),
            action: e.action.clone(),
            msg,
        };
        if !task.actions.iter().any(|g| g.name == e.action) {
            return Err(err(format!(
                "not a ground action of problem {}",
                task.problem
            )));
        }
        let s = state_of(task, &e.pre).map_err(err)?;
        let list = by_action.entry(e.action.as_str()).or_default();
        if list.iter().any(|(t, _)| *t == s) {
            return Err(err(format!("pre-state {} given twice", show(&e.pre))));
        }
        check_entry(task, &s, e).map_err(err)?;
        list.push((s, e));
    }
    let mut actions = Vec::with_capacity(task.actions.len() + cal.entries.len());
    for a in &task.actions {
        let Some(list) = by_action.get(a.name.as_str()) else {
            actions.push(a.clone());
            continue;
        };
        let mut rest = vec![a.pre.clone()];
        rest.extend(
            list.iter()
                .map(|(s, _)| Condition::Not(Box::new(exactly(task, s)))),
        );
        actions.push(GroundAction {
            pre: Condition::And(rest),
            ..a.clone()
        });
        for (s, e) in list {
            actions.push(split_copy(task, a, s, e));
        }
    }
    Ok(Task {
        actions,
        ..task.clone()
    })
}

/// Checks an entry of a (possibly hand-edited) calibration: the action applies in the pre-state,
/// every successor's facts are facts of the task, each posterior is in [0, 1] and they sum to 1.
fn check_entry(task: &Task, s: &State, e: &Entry) -> Result<(), String> {
    let Some(a) = task.actions.iter().find(|g| g.name == e.action) else {
        return Err("not a ground action".into());
    };
    if !a.applicable(s) {
        return Err(format!("not applicable in its pre-state {}", show(&e.pre)));
    }
    let mut seen: Vec<State> = Vec::new();
    let mut sum = 0.0;
    for x in &e.successors {
        let t = state_of(task, &x.facts)?;
        if seen.contains(&t) {
            return Err(format!("successor {} given twice", show(&x.facts)));
        }
        seen.push(t);
        if !(x.posterior.is_finite() && (0.0..=1.0).contains(&x.posterior)) {
            return Err(format!(
                "posterior {} of successor {} is not a probability",
                x.posterior,
                show(&x.facts)
            ));
        }
        sum += x.posterior;
    }
    if (sum - 1.0).abs() > SUM_TOLERANCE {
        return Err(format!(
            "posteriors in pre-state {} sum to {sum}, not 1",
            show(&e.pre)
        ));
    }
    Ok(())
}

/// The copy of `a` for exactly state `s`, with the outcomes of `e`.
fn split_copy(task: &Task, a: &GroundAction, s: &State, e: &Entry) -> GroundAction {
    // Reward of each successor the model predicts: the probability-weighted mean of its outcomes'
    // rewards; of one it does not: the action's expected reward in s.
    let applied: Vec<(State, f64, f64)> = a
        .outcomes
        .iter()
        .filter(|o| o.prob > 0.0)
        .map(|o| {
            let (t, r) = o.apply(s);
            (t, r, o.prob)
        })
        .collect();
    let total: f64 = applied.iter().map(|x| x.2).sum();
    let expected_reward = if total > 0.0 {
        applied.iter().map(|x| x.1 * x.2).sum::<f64>() / total
    } else {
        0.0
    };
    let sum: f64 = e.successors.iter().map(|x| x.posterior).sum();
    let outcomes = e
        .successors
        .iter()
        .filter(|x| x.posterior > 0.0)
        .filter_map(|x| {
            // Checked by check_entry: every fact is known.
            let t = state_of(task, &x.facts).ok()?;
            let (w, wr) = applied
                .iter()
                .filter(|y| y.0 == t)
                .fold((0.0, 0.0), |(w, wr), y| (w + y.2, wr + y.2 * y.1));
            let reward = if w > 0.0 { wr / w } else { expected_reward };
            let n = task.facts.len() as u32;
            Some(Outcome {
                prob: x.posterior / sum,
                effects: vec![Effect {
                    cond: Condition::True,
                    add: (0..n).filter(|&i| t.get(i) && !s.get(i)).collect(),
                    del: (0..n).filter(|&i| !t.get(i) && s.get(i)).collect(),
                    reward,
                }],
            })
        })
        .collect();
    GroundAction {
        pre: exactly(task, s),
        outcomes,
        ..a.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::PredictedOutcome;
    use crate::user::Speed;
    use std::collections::{BTreeSet, VecDeque};

    fn line(r: Record) -> String {
        let l = LogLine {
            t_sim: 0.0,
            t_wall: 0.0,
            record: r,
        };
        serde_json::to_string(&l).unwrap()
    }

    fn start(m: UserModel) -> Record {
        Record::EpisodeStart {
            seed: 1,
            user_model: m.to_string(),
            user_true: m.to_string(),
            problem: format!("{}-{}", m.speed, m.verbosity_name()),
            replanning: true,
            domain: "shoe-fitting".into(),
            log_version: LOG_FORMAT_VERSION,
        }
    }

    fn step(action: &str, pre: &[&str], post: &[&str]) -> Vec<Record> {
        let v = |x: &[&str]| x.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        vec![
            Record::Observe { facts: v(pre) },
            Record::Action {
                step: 0,
                action: action.into(),
                speed: action.split(' ').nth(1).map(String::from),
                primitives: vec![action.split(' ').next().unwrap_or("").into()],
                predicted: vec![PredictedOutcome {
                    prob: 1.0,
                    facts: v(post),
                }],
            },
            Record::Outcome {
                action: action.into(),
                observed: v(post),
                expected: vec![],
                status: "expected".into(),
                prob: 1.0,
                duration: 1.0,
            },
        ]
    }

    /// A log of `fails` failed and `oks` successful grasps (medium,informative user).
    fn grasp_log(oks: usize, fails: usize) -> String {
        let m = UserModel::default();
        let mut rs = vec![start(m)];
        for _ in 0..oks {
            rs.extend(step(
                "grasp_shoe medium",
                &["(informed)"],
                &["(shoe-grasped)"],
            ));
        }
        for _ in 0..fails {
            rs.extend(step("grasp_shoe medium", &["(informed)"], &["(failed)"]));
        }
        rs.into_iter().map(|r| line(r) + "\n").collect()
    }

    #[test]
    fn dirichlet_posterior_mean() {
        // No data: the prior; much data: the frequency; in between: the pseudo-count blend.
        assert_eq!(dirichlet_mean(2.0, 0.9, 0, 0), 0.9);
        assert!((dirichlet_mean(2.0, 0.1, 10, 10) - 10.2 / 12.0).abs() < 1e-15);
        assert!((dirichlet_mean(2.0, 0.9, 0, 10) - 1.8 / 12.0).abs() < 1e-15);
        assert!((dirichlet_mean(2.0, 0.0, 3, 1000) - 3.0 / 1002.0).abs() < 1e-15);
        assert!(Calibrator::new(0.0).is_err() && Calibrator::new(f64::NAN).is_err());
    }

    #[test]
    fn counts_move_the_probabilities_toward_the_frequencies() {
        let mut c = Calibrator::new(2.0).unwrap();
        c.add_log_text(&grasp_log(2, 8), "a.jsonl").unwrap();
        let cal = c.finish().unwrap();
        assert_eq!(cal.episodes, 1);
        let p = cal.profile("medium,informative").unwrap();
        // The observed state, and the 5 others that differ from it only in memory facts.
        assert_eq!(p.entries.len(), 6);
        let e = p.entries.iter().find(|e| e.pre == ["(informed)"]).unwrap();
        assert_eq!(
            (e.n, e.pooled_n, e.speed.as_deref()),
            (10, 10, Some("medium"))
        );
        let fail = e
            .successors
            .iter()
            .find(|x| x.facts == ["(failed)"])
            .unwrap();
        assert_eq!((fail.prior, fail.count, fail.pooled_count), (0.1, 8, 8));
        // Pooled P1 = (0.2 + 8) / 12, then (2 P1 + 8) / 12.
        let p1 = 8.2 / 12.0;
        assert!((fail.posterior - (2.0 * p1 + 8.0) / 12.0).abs() < 1e-12);
        for e in &p.entries {
            let sum: f64 = e.successors.iter().map(|x| x.posterior).sum();
            assert!((sum - 1.0).abs() < 1e-12, "{:?}", e.pre);
        }
        // An unobserved memory variant takes the pooled estimate: (failed) already set, so a
        // failure now sets (repeated-failure).
        let e2 = p.entries.iter().find(|e| e.pre == ["(failed)"]).unwrap();
        assert_eq!((e2.n, e2.pooled_n), (0, 10));
        let f2 = e2
            .successors
            .iter()
            .find(|x| x.facts == ["(failed)", "(repeated-failure)"])
            .unwrap();
        assert!((f2.posterior - p1).abs() < 1e-12, "{}", f2.posterior);
        // The calibrated task predicts the posterior in that state, the model elsewhere.
        let task = load_task(UserModel::default()).unwrap();
        let ct = calibrated_task(&task, p).unwrap();
        let mut s = State::empty(task.facts.len());
        s.set(task.fact_index("(informed)").unwrap(), true);
        let idx: Vec<usize> = ct.applicable(&s).collect();
        let names: Vec<&str> = idx.iter().map(|&i| ct.actions[i].name.as_str()).collect();
        let orig: Vec<&str> = task
            .applicable(&s)
            .map(|i| task.actions[i].name.as_str())
            .collect();
        assert_eq!(names, orig, "the same names apply, in the same order");
        let a = idx[names
            .iter()
            .position(|n| *n == "grasp_shoe medium")
            .unwrap()];
        let succ = successors(&ct, a, &s);
        let failed = task.fact_index("(failed)").unwrap();
        let pf: f64 = succ
            .iter()
            .filter(|x| x.state.get(failed))
            .map(|x| x.prob)
            .sum();
        assert!((pf - (2.0 * p1 + 8.0) / 12.0).abs() < 1e-12, "{pf}");
        // Another state (the shoe lies at the foot): still the hand-set 0.1.
        let mut s2 = s.clone();
        s2.set(task.fact_index("(shoe-near-foot)").unwrap(), true);
        let a2 = ct
            .applicable(&s2)
            .find(|&i| ct.actions[i].name == "grasp_shoe medium")
            .unwrap();
        let pf2: f64 = successors(&ct, a2, &s2)
            .iter()
            .filter(|x| x.state.get(failed))
            .map(|x| x.prob)
            .sum();
        assert!((pf2 - 0.1).abs() < 1e-12);
        // The planner expects less from the start (it informs, then grasps).
        let init = task.init.clone();
        let v0 = solve_task(task).unwrap().value(&init).unwrap();
        let v1 = solve_task(ct).unwrap().value(&init).unwrap();
        assert!(v1 < v0 - 1e-6, "{v1} vs {v0}");
    }

    /// Every state reachable from the initial one under any action.
    fn reachable(task: &Task) -> Vec<State> {
        let mut seen = BTreeSet::new();
        let mut q = VecDeque::from([task.init.clone()]);
        seen.insert(task.init.clone());
        while let Some(s) = q.pop_front() {
            if task.is_goal(&s) {
                continue;
            }
            for a in task.applicable(&s).collect::<Vec<_>>() {
                for x in successors(task, a, &s) {
                    if seen.insert(x.state.clone()) {
                        q.push_back(x.state);
                    }
                }
            }
        }
        seen.into_iter().collect()
    }

    #[test]
    fn zero_counts_plan_exactly_the_hand_set_policy() {
        for m in UserModel::all() {
            let task = load_task(m).unwrap();
            let states = reachable(&task);
            // An entry with zero counts for every applicable action in every reachable state.
            let mut entries = Vec::new();
            for s in &states {
                for a in task.applicable(s) {
                    entries.push(Entry {
                        action: task.actions[a].name.clone(),
                        speed: None,
                        pre: crate::symbolic::facts_of(&task, s),
                        n: 0,
                        pooled_n: 0,
                        successors: successors(&task, a, s)
                            .into_iter()
                            .map(|x| SuccessorEstimate {
                                facts: crate::symbolic::facts_of(&task, &x.state),
                                prior: x.prob,
                                count: 0,
                                pooled_count: 0,
                                posterior: dirichlet_mean(2.0, x.prob, 0, 0),
                            })
                            .collect(),
                    });
                }
            }
            let p = ProfileCalibration {
                profile: m.to_string(),
                problem: task.problem.clone(),
                entries,
            };
            let ct = calibrated_task(&task, &p).unwrap();
            assert!(ct.actions.len() > task.actions.len() + 50, "{m}: split");
            let mut hand = solve_task(task).unwrap();
            let mut cal = solve_task(ct).unwrap();
            for s in &states {
                let a = hand.best_action_name(s).map(String::from);
                let b = cal.best_action_name(s).map(String::from);
                assert_eq!(a, b, "{m}: state {:?}", s);
                let (va, vb) = (hand.value(s).unwrap(), cal.value(s).unwrap());
                assert!((va - vb).abs() < 1e-6, "{m}: {va} vs {vb}");
            }
        }
    }

    #[test]
    fn file_round_trips_and_bad_files_are_refused() {
        let mut c = Calibrator::new(2.0).unwrap();
        c.add_log_text(&grasp_log(3, 1), "a.jsonl").unwrap();
        let cal = c.finish().unwrap();
        let text = cal.to_json();
        assert_eq!(Calibration::from_json(&text, "c.json").unwrap(), cal);
        let bom = format!("\u{feff}{text}");
        assert_eq!(Calibration::from_json(&bom, "c.json").unwrap(), cal);
        let other = text.replace("\"shoe-fitting\"", "\"tireworld\"");
        let e = Calibration::from_json(&other, "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("domain \"tireworld\""), "{e}");
        let v2 = text.replace("\"version\": 1", "\"version\": 7");
        let e = Calibration::from_json(&v2, "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("c.json: calibration file version 7"), "{e}");
        let e = Calibration::from_json("{\"format\": 3", "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("c.json:1: "), "{e}");
        let bad = text.replace("\"posterior\": 0.", "\"posterior\": 0.0");
        let e = Calibration::from_json(&bad, "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sum to"), "{e}");
        let bad = text.replace("grasp_shoe medium", "grasp_shoe fast");
        let e = Calibration::from_json(&bad, "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a ground action"), "{e}");
    }

    #[test]
    fn logs_with_bom_crlf_and_a_cut_last_line_are_read() {
        let log = grasp_log(3, 1);
        let crlf = format!("\u{feff}{}", log.replace('\n', "\r\n"));
        let cut = &log[..log.len() - 20];
        // Cut in a number (a syntax error rather than an end of input): skipped too.
        let cut_number = format!("{log}{{\"t_sim\":1.e");
        for (text, warns) in [
            (log.as_str(), 0),
            (crlf.as_str(), 0),
            (cut, 1),
            (cut_number.as_str(), 1),
        ] {
            let mut c = Calibrator::new(2.0).unwrap();
            c.add_log_text(text, "x.jsonl").unwrap();
            assert_eq!(c.warnings().len(), warns, "{:?}", c.warnings());
            let n = c.finish().unwrap().profiles[0].entries[0].pooled_n;
            assert_eq!(n, if std::ptr::eq(text, cut) { 3 } else { 4 });
        }
        let mut c = Calibrator::new(2.0).unwrap();
        c.add_log_text(cut, "x.jsonl").unwrap();
        assert!(c.warnings()[0].starts_with("x.jsonl:13: the last line is cut off"));
    }

    #[test]
    fn bad_logs_name_file_and_line() {
        let log = grasp_log(2, 0);
        let lines: Vec<&str> = log.lines().collect();
        let err = |text: &str| {
            let mut c = Calibrator::new(2.0).unwrap();
            c.add_log_text(text, "bad.jsonl").unwrap_err().to_string()
        };
        // A corrupt line in the middle (even cut off): an error, not a warning.
        let mut v = lines.clone();
        v[2] = "{\"t_sim\": 0, oops";
        let e = err(&(v.join("\n") + "\n"));
        assert!(
            e.starts_with("bad.jsonl:3: not an episode-log record"),
            "{e}"
        );
        let e = err(&log.replace("\"shoe-fitting\"", "\"blocks\""));
        assert!(
            e.starts_with("bad.jsonl:1: a log of domain \"blocks\""),
            "{e}"
        );
        let e = err(&log.replace(
            &format!("\"log_version\":{LOG_FORMAT_VERSION}"),
            "\"log_version\":9",
        ));
        assert!(
            e.starts_with("bad.jsonl:1: episode log format version 9"),
            "{e}"
        );
        let e = err(&log.replace("grasp_shoe medium", "grasp_shoe warp"));
        assert!(
            e.starts_with("bad.jsonl:3: action \"grasp_shoe warp\""),
            "{e}"
        );
        let e = err(&log.replacen("(informed)", "(flying)", 1));
        assert!(
            e.starts_with("bad.jsonl:2: \"(flying)\" is not a fluent fact"),
            "{e}"
        );
        let e = err(&lines[1..].join("\n"));
        assert!(
            e.starts_with("bad.jsonl:1: a record before the episode's start"),
            "{e}"
        );
        let mut c = Calibrator::new(2.0).unwrap();
        let e = c
            .add_log_bytes(b"\n\xff\xfe", "bin.jsonl")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("bin.jsonl:2: not UTF-8"), "{e}");
        // A version-1 log (no domain, no version) is read.
        let v1 = log
            .replace(",\"domain\":\"shoe-fitting\"", "")
            .replace(&format!(",\"log_version\":{LOG_FORMAT_VERSION}"), "");
        assert!(!v1.contains("log_version"));
        let mut c = Calibrator::new(2.0).unwrap();
        c.add_log_text(&v1, "v1.jsonl").unwrap();
        assert_eq!(c.episodes(), 1);
    }

    #[test]
    fn primitive_success_rates_and_auc() {
        let mut c = Calibrator::new(2.0).unwrap();
        c.add_log_text(&grasp_log(3, 1), "a.jsonl").unwrap();
        let cal = c.finish().unwrap();
        let p = &cal.primitives[0];
        assert_eq!(
            (p.primitive.as_str(), p.speed.as_str()),
            ("grasp_shoe", "medium")
        );
        assert_eq!((p.runs, p.successes), (4, 3));
        assert_eq!(p.auc_failure, None);
        // A perfect separator, a useless one, and ties.
        assert_eq!(
            auc_low_score_fails(&[(-5.0, false), (-1.0, true)]),
            Some(1.0)
        );
        assert_eq!(
            auc_low_score_fails(&[(-1.0, false), (-5.0, true)]),
            Some(0.0)
        );
        assert_eq!(
            auc_low_score_fails(&[(-1.0, false), (-1.0, true)]),
            Some(0.5)
        );
        let _ = Speed::ALL;
    }
}
