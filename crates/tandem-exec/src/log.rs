//! The episode log: one JSON object per line (JSON Lines), flushed after every line.
//!
//! Every record carries the simulated time `t_sim` (seconds since the episode started, world clock)
//! and the wall-clock time `t_wall` (seconds since the episode started, host clock), and a `kind`
//! tag. The log is *streamed* rather than written atomically on purpose: a crashed or interrupted
//! episode leaves a complete prefix (every line parses), and the last line of a finished episode is
//! always an [`Record::EpisodeEnd`]. To avoid clobbering, [`EpisodeLog::create`] refuses an existing
//! file unless told to overwrite, and [`fresh_default_path`] picks an unused `out/episode-<seed>.jsonl`.

use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Errors of the episode log.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file exists and overwriting was not requested.
    #[error(
        "log file {0} already exists (pass --force to overwrite, or choose another --log path)"
    )]
    Exists(PathBuf),
    /// Creating or writing the file failed.
    #[error("cannot write log file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Serialising a record failed (should not happen: every record is plain data).
    #[error("cannot serialise log record: {0}")]
    Json(#[from] serde_json::Error),
}

/// How the episode ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// The goal was reached: the shoe is on the foot and released.
    Fitted,
    /// The simulated-time budget ran out (the default: what an episode ends with unless
    /// something else ends it first).
    #[default]
    Timeout,
    /// The action budget ran out.
    MaxActions,
    /// The policy has no applicable action in the observed state (a dead end of the model).
    NoAction,
    /// The fixed (open-loop) plan was executed to its end without reaching the goal.
    PlanExhausted,
    /// An unrecoverable fault (e.g. the gripper is stuck and no action can make progress).
    Fault,
}

impl EndReason {
    /// Short human-readable phrase.
    pub fn describe(self) -> &'static str {
        match self {
            EndReason::Fitted => "garment on",
            EndReason::Timeout => "timeout (simulated-time budget exhausted)",
            EndReason::MaxActions => "action budget exhausted",
            EndReason::NoAction => "no applicable action in the observed state",
            EndReason::PlanExhausted => "fixed plan executed to its end without the goal",
            EndReason::Fault => "unrecoverable fault",
        }
    }
}

/// Format version of the episode log written now: 3 names the body part and the garment
/// generically (monitors `part_lost`, `part_fast`, `garment_slip` and the safety bound
/// `ee_speed_near_part`, were `foot_*`, `shoe_slip`, `ee_speed_near_foot`) and the primitives by
/// the package's names; 2 added `domain` and
/// `log_version` to [`Record::EpisodeStart`] (and the [`Record::MotionQuality`] record); 1 had
/// neither. Records and remark names added within a version (the `belief` record, the
/// `question` record and the `answer_*` remarks) are new kinds a reader of that version that
/// predates them refuses; no existing record changed.
pub const LOG_FORMAT_VERSION: u32 = 3;

fn log_version_1() -> u32 {
    1
}

/// One record of the episode log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Record {
    /// First line: configuration of the episode.
    EpisodeStart {
        /// Random seed of the world and user.
        seed: u64,
        /// The planner's belief of the user's preferences, e.g. `slow,informative`; for a learning
        /// planner `learning (<posterior>; acting for <profile>)`.
        user_model: String,
        /// The simulated user's true preferences; empty where the executive cannot know them
        /// (`tandem ros exec`).
        user_true: String,
        /// Problem name from the PPDDL problem.
        problem: String,
        /// Whether the executive replans (false: fixed open-loop plan).
        replanning: bool,
        /// Domain name from the PPDDL domain (empty in logs of format version 1, which only the
        /// shoe-fitting executive wrote).
        #[serde(default)]
        domain: String,
        /// Format version of the log ([`LOG_FORMAT_VERSION`]; absent = 1).
        #[serde(default = "log_version_1")]
        log_version: u32,
    },
    /// The symbolic state the executive observed before choosing an action.
    Observe {
        /// True facts of the observed state, e.g. `(shoe-grasped)`.
        facts: Vec<String>,
    },
    /// An action was started.
    Action {
        /// Index of the action in this episode (0-based).
        step: usize,
        /// Ground action name, e.g. `approach_foot slow`.
        action: String,
        /// Speed argument, if the action has one.
        speed: Option<String>,
        /// Motion primitives run for this action (empty for speech acts).
        primitives: Vec<String>,
        /// The successors the planner predicted: probability and true facts.
        predicted: Vec<PredictedOutcome>,
    },
    /// The robot said something.
    Utterance {
        /// What was said.
        text: String,
        /// Action that produced it (`inform`, `ask_bring_foot`, ...).
        action: String,
        /// Whether it was also spoken through espeak-ng.
        spoken: bool,
    },
    /// The adaptive robot asked the person about their preferences (off with `--no-ask`); the answer
    /// follows as [`Record::Heard`], and what was learned as [`Record::Belief`].
    Question {
        /// Which preference (`speed`, `verbosity`).
        question: String,
        /// What was said.
        text: String,
        /// Whether it was also spoken through espeak-ng.
        spoken: bool,
    },
    /// A monitor stopped a motion.
    MonitorTrip {
        /// Which monitor.
        monitor: String,
        /// Measured value (units in `detail`).
        value: f64,
        /// The bound it crossed.
        bound: f64,
        /// Human-readable detail.
        detail: String,
        /// The action that was stopped.
        action: String,
    },
    /// Something the simulated user did (ground truth from the world, for narration only).
    UserEvent {
        /// Event description, e.g. `foot jerked away (scared)`.
        event: String,
    },
    /// The observed outcome of an action compared with the prediction.
    Outcome {
        /// The action.
        action: String,
        /// True facts observed after the action.
        observed: Vec<String>,
        /// True facts of the most probable predicted successor.
        expected: Vec<String>,
        /// `expected`, `predicted` (another predicted successor) or `unpredicted`.
        status: String,
        /// Probability the planner gave to the observed successor (0 if unpredicted).
        prob: f64,
        /// Simulated duration of the action in seconds.
        duration: f64,
    },
    /// The executive replanned from the observed state.
    Replan {
        /// Why (`unexpected outcome`, `monitor trip: ...`).
        reason: String,
        /// The next action the policy gives in the observed state.
        next_action: Option<String>,
    },
    /// Something the user said, as the speech recognizer heard it.
    Heard {
        /// The remark's name (`no_need_to_tell`, `what_are_you_doing`, `too_fast`, `go_faster`).
        remark: String,
        /// What was said.
        text: String,
    },
    /// The adaptive planner updated its belief about the user (`--adapt`).
    Belief {
        /// The action whose outcome was the evidence.
        after: String,
        /// The most probable profile now.
        top: String,
        /// Its probability.
        top_prob: f64,
        /// The profile whose policy the planner follows now (under QMDP the most probable one:
        /// its model predicts the outcomes, while the action maximises the belief's mixture).
        acting: String,
        /// The whole posterior, most probable first (`slow,informative 0.71, ...`).
        posterior: String,
        /// The evidence, in words.
        why: Vec<String>,
    },
    /// A safety bound was exceeded (fails experiments).
    SafetyViolation {
        /// Which bound (`ee_speed_near_part`, `contact_force`).
        what: String,
        /// Measured value.
        value: f64,
        /// The bound.
        bound: f64,
    },
    /// Last line of every episode.
    EpisodeEnd {
        /// Whether the shoe ended on the foot and released (ground truth of the world).
        fitted: bool,
        /// Why the episode ended.
        reason: EndReason,
        /// Human-readable reason.
        detail: String,
        /// Actions executed.
        actions: usize,
        /// Replans.
        replans: usize,
        /// Utterances of kind ask.
        asks: usize,
        /// Utterances of kind inform.
        informs: usize,
        /// User scares (ground truth).
        scares: usize,
        /// Monitor trips.
        trips: usize,
        /// Safety violations.
        violations: usize,
    },
    /// The low level's view of one motion primitive run (log format 2), written by the body after
    /// the primitive (before the action's [`Record::Outcome`], which says whether it succeeded):
    /// how well the tracked end-effector path (from the encoders) fits the primitive's HSMM in
    /// the frames it ran in.
    MotionQuality {
        /// The ground action, e.g. `insert_foot slow`.
        action: String,
        /// Its speed.
        speed: String,
        /// The primitive.
        primitive: String,
        /// Samples of the tracked path scored (one every
        /// [`crate::body::QUALITY_STRIDE`] demonstration steps).
        steps: usize,
        /// HSMM forward-variable log-likelihood of the path, per sample scored (nats).
        loglik_per_step: f64,
    },
}

/// A predicted successor state, for the log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictedOutcome {
    /// Probability of this successor.
    pub prob: f64,
    /// Its true facts.
    pub facts: Vec<String>,
}

/// One line of the log: times plus a record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LogLine {
    /// Simulated time since episode start, seconds.
    pub t_sim: f64,
    /// Wall-clock time since episode start, seconds.
    pub t_wall: f64,
    /// The record.
    #[serde(flatten)]
    pub record: Record,
}

/// A callback that sees every log line as it is written.
type Listener = Box<dyn FnMut(&LogLine) + Send>;

/// The episode log: keeps every line in memory and, if a file was given, streams it there.
pub struct EpisodeLog {
    lines: Vec<LogLine>,
    file: Option<(PathBuf, BufWriter<File>)>,
    start: Instant,
    error: Option<LogError>,
    listeners: Vec<Listener>,
}

impl std::fmt::Debug for EpisodeLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EpisodeLog")
            .field("lines", &self.lines.len())
            .field("file", &self.file.as_ref().map(|(p, _)| p))
            .finish()
    }
}

impl Default for EpisodeLog {
    fn default() -> Self {
        Self::memory()
    }
}

impl EpisodeLog {
    /// A log kept in memory only (experiments).
    pub fn memory() -> Self {
        EpisodeLog {
            lines: Vec::new(),
            file: None,
            start: Instant::now(),
            error: None,
            listeners: Vec::new(),
        }
    }

    /// A log streamed to `path` (and kept in memory). Fails if the file exists and `overwrite` is
    /// false. Parent directories are created.
    pub fn create(path: &Path, overwrite: bool) -> Result<Self, LogError> {
        let io = |source| LogError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let mut opts = OpenOptions::new();
        opts.write(true);
        if overwrite {
            opts.create(true).truncate(true);
        } else {
            opts.create_new(true);
        }
        let f = opts.open(path).map_err(|e| {
            if e.kind() == std::io::ErrorKind::AlreadyExists {
                LogError::Exists(path.to_path_buf())
            } else {
                io(e)
            }
        })?;
        Ok(EpisodeLog {
            lines: Vec::new(),
            file: Some((path.to_path_buf(), BufWriter::new(f))),
            start: Instant::now(),
            error: None,
            listeners: Vec::new(),
        })
    }

    /// Calls `f` with every line as it is logged (live narration, a status topic, a bag); the
    /// listeners are called in the order they were added.
    pub fn with_listener(mut self, f: impl FnMut(&LogLine) + Send + 'static) -> Self {
        self.listeners.push(Box::new(f));
        self
    }

    /// Restarts the wall clock (call when the episode starts).
    pub fn restart_clock(&mut self) {
        self.start = Instant::now();
    }

    /// Appends a record at simulated time `t_sim`; streams and flushes it if a file is attached.
    /// A write error is remembered (see [`EpisodeLog::take_error`]) and stops further file writes;
    /// the in-memory copy stays complete.
    pub fn push(&mut self, t_sim: f64, record: Record) {
        let line = LogLine {
            t_sim,
            t_wall: self.start.elapsed().as_secs_f64(),
            record,
        };
        if self.error.is_none()
            && let Some((path, w)) = &mut self.file
        {
            let res = serde_json::to_string(&line)
                .map_err(LogError::from)
                .and_then(|s| {
                    w.write_all(s.as_bytes())
                        .and_then(|_| w.write_all(b"\n"))
                        .and_then(|_| w.flush())
                        .map_err(|source| LogError::Io {
                            path: path.clone(),
                            source,
                        })
                });
            if let Err(e) = res {
                self.error = Some(e);
            }
        }
        for f in &mut self.listeners {
            f(&line);
        }
        self.lines.push(line);
    }

    /// The lines logged so far.
    pub fn lines(&self) -> &[LogLine] {
        &self.lines
    }

    /// The file the log streams to, if any.
    pub fn path(&self) -> Option<&Path> {
        self.file.as_ref().map(|(p, _)| p.as_path())
    }

    /// The first write error, if any happened.
    pub fn take_error(&mut self) -> Option<LogError> {
        self.error.take()
    }
}

/// An unused default log path: `dir/episode-<seed>.jsonl`, or `dir/episode-<seed>-<k>.jsonl` with
/// the smallest `k >= 1` that does not exist yet.
pub fn fresh_default_path(dir: &Path, seed: u64) -> PathBuf {
    let first = dir.join(format!("episode-{seed}.jsonl"));
    if !first.exists() {
        return first;
    }
    (1u32..)
        .map(|k| dir.join(format!("episode-{seed}-{k}.jsonl")))
        .find(|p| !p.exists())
        .unwrap_or(first)
}

/// Parses a JSON Lines log back (for reports and tests). Errors name the line number.
pub fn parse_log(text: &str) -> Result<Vec<LogLine>, String> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| format!("line {}: {e}", i + 1)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tandem-exec-log-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn streams_lines_that_parse_and_refuses_to_clobber() {
        let d = tmpdir("clobber");
        let p = d.join("a.jsonl");
        let mut log = EpisodeLog::create(&p, false).unwrap();
        log.push(
            0.0,
            Record::Utterance {
                text: "hello".into(),
                action: "inform".into(),
                spoken: false,
            },
        );
        // Flushed per line: readable before the log is dropped.
        let text = std::fs::read_to_string(&p).unwrap();
        let lines = parse_log(&text).unwrap();
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].record, log.lines()[0].record);
        drop(log);
        assert!(matches!(
            EpisodeLog::create(&p, false),
            Err(LogError::Exists(_))
        ));
        assert!(EpisodeLog::create(&p, true).is_ok());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "");
    }

    #[test]
    fn fresh_path_never_exists() {
        let d = tmpdir("fresh");
        let p0 = fresh_default_path(&d, 7);
        assert_eq!(p0, d.join("episode-7.jsonl"));
        std::fs::write(&p0, "x").unwrap();
        let p1 = fresh_default_path(&d, 7);
        assert_eq!(p1, d.join("episode-7-1.jsonl"));
    }

    #[test]
    fn bad_line_is_reported_with_its_number() {
        let e = parse_log("{\"t_sim\":0,\"t_wall\":0,\"kind\":\"replan\",\"reason\":\"x\",\"next_action\":null}\n{oops\n")
            .unwrap_err();
        assert!(e.starts_with("line 2"), "{e}");
    }
}
