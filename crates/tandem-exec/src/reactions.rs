//! How people of each profile react to each motion: a table learned from a labelled population,
//! the likelihood of the adaptive robot's belief update ([`crate::belief`]) in place of the
//! hand-set domain model and remark rates.
//!
//! **Why.** The belief's default evidence is the domain's outcome model (a motion faster than liked
//! ends with the foot withdrawn with probability 0.4 instead of 0.1) and hand-set remark rates. Both
//! are modelling choices, and where they are wrong the belief drifts the wrong way: in the
//! simulated population a medium user is hardly bothered by the quick motions (near the foot the
//! limiter caps them at 0.33 m/s against that user's comfort of 0.26 m/s), so the quick approach
//! that the model expects to fail for them succeeds as often as for a quick user, and every such
//! success moved the belief toward "quick"; an informative user startled by a motion it thought
//! unannounced withdraws the foot, which the model reads as "too fast".
//!
//! **What.** For every motion (ground action, so per speed), whether it was announced (the
//! `(informed)` memory fact before it) and every one of the six profiles, a categorical
//! distribution over the *observation*: the observable facts after the motion and which speed
//! remarks were heard with it (`too_fast`, `go_faster`), jointly, so that a startle and the "too
//! fast!" said with it are one observation, not two independent pieces of evidence. It is estimated
//! from episode logs whose `user_true` field names the person's profile: in the simulation the
//! evaluator's truth; on a real robot the preferences people state in a user study. The robot
//! itself never sees that label; at run time it looks its own observation up in the table.
//!
//! **Estimate.** A two-level Dirichlet backoff (Gelman et al., *Bayesian Data Analysis*, 3rd ed.,
//! §5.2): the counts of all profiles together give a Laplace-smoothed pooled distribution
//! `P₀(o) = (1 + n₀(o)) / (|O| + N₀)` over the observations `O` seen after that (action,
//! announced); each profile's own counts refine it, `P(o | u) = (κ P₀(o) + n_u(o)) / (κ + N_u)`
//! with prior strength `κ` ([`DEFAULT_REACTION_STRENGTH`]). A profile never seen after the action
//! gets `P₀` (no evidence); an observation the table never saw gives no evidence either.
//!
//! **File.** Pretty JSON, `format` = [`REACTIONS_FORMAT`], `version` = [`REACTIONS_VERSION`],
//! cells sorted, so two tables diff. The shoe package ships one
//! (`tasks/shoe/reactions.json`, [`embedded`]), fitted by `scripts/reaction-study.sh` and
//! `tandem calibrate --reactions`.

use crate::calibrate::{CalibrationError, line_of, read_log_bytes};
use crate::log::{LOG_FORMAT_VERSION, Record};
use crate::user::UserModel;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

/// The `format` field of a reaction table.
pub const REACTIONS_FORMAT: &str = "tandem-reactions";
/// The `version` field of a reaction table written now.
pub const REACTIONS_VERSION: u32 = 1;
/// Default prior strength κ of a profile's cell (pseudo-counts of the pooled distribution).
pub const DEFAULT_REACTION_STRENGTH: f64 = 4.0;
/// The file of a package's reaction table.
pub const REACTIONS_FILE: &str = "reactions.json";

/// The speed remarks that are part of an observation, in the order they are written.
const SPEED_REMARKS: [&str; 2] = ["too_fast", "go_faster"];

/// The observation key: the observable facts after the motion (sorted, space-separated; `-` for
/// none) and the speed remarks heard, e.g. `(at-foot) (shoe-grasped) | too_fast`.
pub fn observation_key<S: AsRef<str>>(observable_after: &[S], remarks: &[&str]) -> String {
    let facts = if observable_after.is_empty() {
        "-".to_string()
    } else {
        let mut f: Vec<&str> = observable_after.iter().map(AsRef::as_ref).collect();
        f.sort_unstable();
        f.join(" ")
    };
    let heard: Vec<&str> = SPEED_REMARKS
        .iter()
        .copied()
        .filter(|r| remarks.contains(r))
        .collect();
    if heard.is_empty() {
        facts
    } else {
        format!("{facts} | {}", heard.join(" "))
    }
}

/// One observation's count and estimated probability in a cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationEstimate {
    /// Times it was observed for this profile.
    pub count: u64,
    /// Its estimated probability P(o | action, announced, profile).
    pub prob: f64,
}

/// The reactions of one profile to one motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReactionCell {
    /// The ground action, e.g. `approach_foot quick`.
    pub action: String,
    /// Whether the motion had been announced (`(informed)` held before it).
    pub announced: bool,
    /// The person's profile, e.g. `medium,informative`.
    pub profile: String,
    /// Motions observed for this profile.
    pub n: u64,
    /// Every observation seen after this (action, announced) for any profile.
    pub observations: BTreeMap<String, ObservationEstimate>,
}

/// A reaction table (see the module doc).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReactionTable {
    /// Always [`REACTIONS_FORMAT`].
    pub format: String,
    /// [`REACTIONS_VERSION`].
    pub version: u32,
    /// The domain of the logs it was fitted on.
    pub domain: String,
    /// The prior strength κ.
    pub prior_strength: f64,
    /// Episodes it was fitted on.
    pub episodes: u64,
    /// The cells, sorted by action, announced, profile.
    pub cells: Vec<ReactionCell>,
}

impl ReactionTable {
    /// Pretty JSON, one field a line.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Parses and validates a table (`file` names it in errors).
    pub fn from_json(text: &str, file: &str) -> Result<ReactionTable, CalibrationError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let t: ReactionTable = serde_json::from_str(text).map_err(|e| CalibrationError::Line {
            file: file.to_string(),
            line: e.line(),
            msg: format!("not a tandem reaction table: {e}"),
        })?;
        t.validate().map_err(|msg| CalibrationError::File {
            file: file.to_string(),
            msg,
        })?;
        Ok(t)
    }

    /// Reads a table file of at most `max_bytes`.
    pub fn load(path: &Path, max_bytes: u64) -> Result<ReactionTable, CalibrationError> {
        let file = path.display().to_string();
        let err = |msg: String| CalibrationError::File {
            file: file.clone(),
            msg,
        };
        let meta = std::fs::metadata(path).map_err(|e| err(format!("cannot read: {e}")))?;
        if !meta.is_file() {
            return Err(err("not a regular file".into()));
        }
        if meta.len() > max_bytes {
            return Err(err(format!(
                "{} bytes, more than the limit of {max_bytes} (--max-input-bytes)",
                meta.len()
            )));
        }
        let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
        let text = std::str::from_utf8(&bytes).map_err(|e| CalibrationError::Line {
            file: file.clone(),
            line: line_of(&bytes, e.valid_up_to()),
            msg: format!("not UTF-8 text: {e}"),
        })?;
        ReactionTable::from_json(text, &file)
    }

    /// Checks the format, version, domain, profile names and ground actions, that every motion
    /// (action, announced) has a cell for each of the six profiles, all listing the same
    /// observations, and that every cell is a distribution.
    pub fn validate(&self) -> Result<(), String> {
        if self.format != REACTIONS_FORMAT {
            return Err(format!(
                "format {:?}, expected {REACTIONS_FORMAT:?} (a file written by `tandem calibrate --reactions`)",
                self.format
            ));
        }
        if self.version == 0 || self.version > REACTIONS_VERSION {
            return Err(format!(
                "reaction table version {}; this tandem reads version {REACTIONS_VERSION}",
                self.version
            ));
        }
        let domain = crate::calibrate::garment_domain_name().map_err(|e| e.to_string())?;
        if self.domain != domain {
            return Err(format!(
                "a table of domain {:?}; the robot plans in domain {domain:?}",
                self.domain
            ));
        }
        if !(self.prior_strength.is_finite() && self.prior_strength > 0.0) {
            return Err(format!(
                "prior_strength {} must be a positive number",
                self.prior_strength
            ));
        }
        let task = crate::planner::load_task(UserModel::all()[0]).map_err(|e| e.to_string())?;
        // Per (action, announced): the profiles given and the observations of the first cell.
        let mut rows: BTreeMap<(&str, bool), (usize, Vec<&String>)> = BTreeMap::new();
        let mut seen = BTreeSet::new();
        for c in &self.cells {
            let at = format!(
                "cell {} (announced {}) {}",
                c.action, c.announced, c.profile
            );
            c.profile
                .parse::<UserModel>()
                .map_err(|e| format!("{at}: profile: {e}"))?;
            if !seen.insert((c.action.clone(), c.announced, c.profile.clone())) {
                return Err(format!("{at}: given twice"));
            }
            if c.observations.is_empty() {
                return Err(format!("{at}: no observations"));
            }
            if !task.actions.iter().any(|a| a.name == c.action) {
                return Err(format!(
                    "{at}: {:?} is not a ground action of the {domain} domain",
                    c.action
                ));
            }
            let keys: Vec<&String> = c.observations.keys().collect();
            let row = rows
                .entry((c.action.as_str(), c.announced))
                .or_insert_with(|| (0, keys.clone()));
            row.0 += 1;
            if row.1 != keys {
                return Err(format!(
                    "{at}: its observations differ from the other profiles' of the same motion (every cell of a motion lists the same observations)"
                ));
            }
            let mut sum = 0.0;
            for (o, e) in &c.observations {
                if !(e.prob.is_finite() && e.prob > 0.0 && e.prob <= 1.0) {
                    return Err(format!(
                        "{at}: observation {o:?}: probability {} must be in (0, 1]",
                        e.prob
                    ));
                }
                sum += e.prob;
            }
            if (sum - 1.0).abs() > 1e-6 {
                return Err(format!("{at}: probabilities sum to {sum}, not 1"));
            }
        }
        for ((action, announced), (n, _)) in &rows {
            if *n != crate::belief::N_PROFILES {
                return Err(format!(
                    "motion {action} (announced {announced}): {n} profiles, every motion needs all {}",
                    crate::belief::N_PROFILES
                ));
            }
        }
        Ok(())
    }
}

/// The default embedded package's table (the shoe's, fitted on the population study of
/// `scripts/reaction-study.sh`).
pub fn embedded() -> Result<ReactionTable, CalibrationError> {
    let file = format!("{REACTIONS_FILE} of the embedded default package");
    let text =
        crate::task::embedded_file(REACTIONS_FILE).ok_or_else(|| CalibrationError::File {
            file: file.clone(),
            msg: "the default package has no reaction table".into(),
        })?;
    ReactionTable::from_json(text, &file)
}

/// A table indexed for the belief update: (action, announced) -> per profile (belief order),
/// observation -> probability.
#[derive(Clone, Debug, Default)]
pub struct ReactionIndex {
    cells: HashMap<(String, bool), [HashMap<String, f64>; crate::belief::N_PROFILES]>,
}

impl ReactionIndex {
    /// Indexes `t` (validated); an (action, announced) is usable only when all six profiles have a
    /// cell (each with the same observations, as [`ReactionStudy::finish`] writes them).
    pub fn new(t: &ReactionTable) -> ReactionIndex {
        type Row = Vec<Option<HashMap<String, f64>>>;
        let mut tmp: HashMap<(String, bool), Row> = HashMap::new();
        for c in &t.cells {
            let Ok(m) = c.profile.parse::<UserModel>() else {
                continue;
            };
            let row = tmp
                .entry((c.action.clone(), c.announced))
                .or_insert_with(|| vec![None; crate::belief::N_PROFILES]);
            row[crate::belief::profile_index(m)] = Some(
                c.observations
                    .iter()
                    .map(|(o, e)| (o.clone(), e.prob))
                    .collect(),
            );
        }
        let cells = tmp
            .into_iter()
            .filter_map(|(k, row)| {
                let row: Vec<HashMap<String, f64>> = row.into_iter().collect::<Option<_>>()?;
                let arr: [HashMap<String, f64>; crate::belief::N_PROFILES] = row.try_into().ok()?;
                Some((k, arr))
            })
            .collect();
        ReactionIndex { cells }
    }

    /// P(observation | action, announced, u) for every profile u ([`TableEvidence`]).
    pub fn likelihood(&self, action: &str, announced: bool, observation: &str) -> TableEvidence {
        let Some(row) = self.cells.get(&(action.to_string(), announced)) else {
            return TableEvidence::NoRow;
        };
        let mut out = [0.0; crate::belief::N_PROFILES];
        for (u, cell) in row.iter().enumerate() {
            match cell.get(observation) {
                Some(&p) => out[u] = p,
                None => return TableEvidence::Unseen,
            }
        }
        TableEvidence::Likelihood(out)
    }

    /// The row of (action, announced): per observation seen there, P(o | u) for every profile u.
    pub fn row(
        &self,
        action: &str,
        announced: bool,
    ) -> Option<Vec<[f64; crate::belief::N_PROFILES]>> {
        let row = self.cells.get(&(action.to_string(), announced))?;
        Some(
            row[0]
                .keys()
                .filter_map(|o| {
                    let mut l = [0.0; crate::belief::N_PROFILES];
                    for (u, cell) in row.iter().enumerate() {
                        l[u] = *cell.get(o)?;
                    }
                    Some(l)
                })
                .collect(),
        )
    }

    /// Whether the index has no usable row.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
}

/// What the table says of one observation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TableEvidence {
    /// The table has no row for this (action, announced): the hand-set model must judge.
    NoRow,
    /// The row never saw this observation: no evidence.
    Unseen,
    /// P(observation | action, announced, u), in belief order.
    Likelihood([f64; crate::belief::N_PROFILES]),
}

/// Counts (action, announced, profile, observation) from episode logs.
#[derive(Debug)]
pub struct ReactionStudy {
    prior_strength: f64,
    domain: String,
    memory_facts: [String; 3],
    task: tandem_ppddl::Task,
    counts: BTreeMap<(String, bool), BTreeMap<String, BTreeMap<String, u64>>>,
    episodes: u64,
    warnings: Vec<String>,
    cur: StudyCursor,
}

#[derive(Debug, Default)]
struct StudyCursor {
    profile: Option<String>,
    announced: bool,
    pending: Option<String>,
    heard: Vec<String>,
}

impl ReactionStudy {
    /// An empty study with prior strength κ.
    pub fn new(prior_strength: f64) -> Result<ReactionStudy, CalibrationError> {
        if !(prior_strength.is_finite() && prior_strength > 0.0 && prior_strength <= 1e6) {
            return Err(CalibrationError::File {
                file: "the reaction study".into(),
                msg: format!("prior strength {prior_strength} must be a number in (0, 1e6]"),
            });
        }
        let pkg = crate::task::TaskPackage::embedded();
        let task = crate::planner::load_task(UserModel::all()[0])?;
        Ok(ReactionStudy {
            prior_strength,
            domain: crate::calibrate::garment_domain_name()?,
            memory_facts: [
                format!("({})", pkg.memory.informed),
                format!("({})", pkg.memory.failed),
                format!("({})", pkg.memory.repeated_failure),
            ],
            task,
            counts: BTreeMap::new(),
            episodes: 0,
            warnings: Vec::new(),
            cur: StudyCursor::default(),
        })
    }

    /// Warnings (a skipped truncated last line).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Episodes read.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Reads one log file's bytes (`file` names it in errors; the reader of
    /// [`crate::calibrate`]: a cut-off last line is skipped with a warning).
    pub fn add_log_bytes(&mut self, bytes: &[u8], file: &str) -> Result<(), CalibrationError> {
        self.cur = StudyCursor::default();
        let mut warnings = std::mem::take(&mut self.warnings);
        let r = read_log_bytes(bytes, file, &mut warnings, &mut |rec, n| {
            self.add_record(rec, file, n)
        });
        self.warnings = warnings;
        self.cur = StudyCursor::default();
        r
    }

    fn add_record(&mut self, r: &Record, file: &str, line: usize) -> Result<(), CalibrationError> {
        let err = |msg: String| CalibrationError::Line {
            file: file.to_string(),
            line,
            msg,
        };
        let started = |c: &StudyCursor| {
            c.profile
                .clone()
                .ok_or_else(|| err("a record before the episode's start (episode_start)".into()))
        };
        match r {
            Record::EpisodeStart {
                user_true,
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
                        "a log of domain {domain:?}; the reaction table is of domain {:?}",
                        self.domain
                    )));
                }
                if user_true.is_empty() {
                    return Err(err(
                        "the log names no person (an executive that cannot know them, as `tandem ros exec`): a reaction study needs labelled logs, as `tandem run` writes"
                            .to_string(),
                    ));
                }
                let m: UserModel = user_true
                    .parse()
                    .map_err(|e| err(format!("user_true (the person's profile): {e}")))?;
                self.episodes += 1;
                self.cur = StudyCursor {
                    profile: Some(m.to_string()),
                    ..StudyCursor::default()
                };
            }
            Record::Observe { facts } => {
                started(&self.cur)?;
                for f in facts {
                    if self.task.fact_index(f).is_none() {
                        return Err(err(format!(
                            "{f:?} is not a fluent fact of the {} domain",
                            self.domain
                        )));
                    }
                }
                self.cur.announced = facts.contains(&self.memory_facts[0]);
                self.cur.pending = None;
                self.cur.heard.clear();
            }
            Record::Action { action, speed, .. } => {
                started(&self.cur)?;
                if !self.task.actions.iter().any(|a| a.name == *action) {
                    return Err(err(format!(
                        "action {action:?} is not a ground action of the {} domain",
                        self.domain
                    )));
                }
                self.cur.pending = speed.is_some().then(|| action.clone());
                self.cur.heard.clear();
            }
            Record::Heard { remark, .. } => {
                started(&self.cur)?;
                self.cur.heard.push(remark.clone());
            }
            Record::Outcome {
                action, observed, ..
            } => {
                let profile = started(&self.cur)?;
                let Some(pending) = self.cur.pending.take() else {
                    return Ok(());
                };
                if pending != *action {
                    return Err(err(format!(
                        "outcome of {action:?} after the action {pending:?}"
                    )));
                }
                let mut obs = Vec::new();
                for f in observed {
                    if self.task.fact_index(f).is_none() {
                        return Err(err(format!(
                            "{f:?} is not a fluent fact of the {} domain",
                            self.domain
                        )));
                    }
                    if !self.memory_facts.contains(f) {
                        obs.push(f.as_str());
                    }
                }
                let heard: Vec<&str> = self.cur.heard.iter().map(String::as_str).collect();
                let key = observation_key(&obs, &heard);
                *self
                    .counts
                    .entry((pending, self.cur.announced))
                    .or_default()
                    .entry(profile)
                    .or_default()
                    .entry(key)
                    .or_default() += 1;
            }
            Record::EpisodeEnd { .. } => self.cur = StudyCursor::default(),
            _ => {}
        }
        Ok(())
    }

    /// The table of everything read (see the module doc for the estimate).
    pub fn finish(&self) -> ReactionTable {
        let k = self.prior_strength;
        let mut cells = Vec::new();
        for ((action, announced), by_profile) in &self.counts {
            let mut pooled: BTreeMap<&str, u64> = BTreeMap::new();
            for counts in by_profile.values() {
                for (o, n) in counts {
                    *pooled.entry(o.as_str()).or_default() += n;
                }
            }
            let n0: u64 = pooled.values().sum();
            let p0 = |o: &str| {
                (1.0 + pooled.get(o).copied().unwrap_or(0) as f64)
                    / (pooled.len() as f64 + n0 as f64)
            };
            for m in crate::belief::PROFILES {
                let profile = m.to_string();
                let own = by_profile.get(&profile);
                let n: u64 = own.map_or(0, |c| c.values().sum());
                let observations = pooled
                    .keys()
                    .map(|&o| {
                        let c = own.and_then(|c| c.get(o)).copied().unwrap_or(0);
                        let prob = (k * p0(o) + c as f64) / (k + n as f64);
                        (o.to_string(), ObservationEstimate { count: c, prob })
                    })
                    .collect();
                cells.push(ReactionCell {
                    action: action.clone(),
                    announced: *announced,
                    profile,
                    n,
                    observations,
                });
            }
        }
        ReactionTable {
            format: REACTIONS_FORMAT.into(),
            version: REACTIONS_VERSION,
            domain: self.domain.clone(),
            prior_strength: k,
            episodes: self.episodes,
            cells,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(profile: &str, announced: bool, heard: &[&str], observed: &[&str]) -> String {
        let mut s = format!(
            r#"{{"t_sim":0,"t_wall":0,"kind":"episode_start","seed":1,"user_model":"medium,informative","user_true":"{profile}","problem":"medium-informative","replanning":true,"domain":"shoe-fitting","log_version":3}}"#
        );
        s.push('\n');
        let pre = if announced {
            r#"["(shoe-grasped)","(informed)"]"#
        } else {
            r#"["(shoe-grasped)"]"#
        };
        s += &format!(r#"{{"t_sim":0,"t_wall":0,"kind":"observe","facts":{pre}}}"#);
        s.push('\n');
        s += r#"{"t_sim":0,"t_wall":0,"kind":"action","step":0,"action":"approach_foot quick","speed":"quick","primitives":["approach_foot"],"predicted":[]}"#;
        s.push('\n');
        for h in heard {
            s += &format!(r#"{{"t_sim":0,"t_wall":0,"kind":"heard","remark":"{h}","text":"x"}}"#);
            s.push('\n');
        }
        let obs: Vec<String> = observed.iter().map(|f| format!("\"{f}\"")).collect();
        s += &format!(
            r#"{{"t_sim":0,"t_wall":0,"kind":"outcome","action":"approach_foot quick","observed":[{}],"expected":[],"status":"expected","prob":1,"duration":1}}"#,
            obs.join(",")
        );
        s.push('\n');
        s
    }

    #[test]
    fn the_table_separates_profiles_that_react_differently_and_pools_the_unseen() {
        let mut st = ReactionStudy::new(2.0).unwrap();
        let ok = ["(shoe-grasped)", "(at-foot)", "(failed)"];
        for _ in 0..8 {
            st.add_log_bytes(
                log("medium,informative", true, &["too_fast"], &ok).as_bytes(),
                "a",
            )
            .unwrap();
            st.add_log_bytes(log("quick,informative", true, &[], &ok).as_bytes(), "b")
                .unwrap();
        }
        let t = st.finish();
        t.validate().unwrap();
        let t = ReactionTable::from_json(&t.to_json(), "t.json").unwrap();
        let idx = ReactionIndex::new(&t);
        // Memory facts are not part of the observation.
        let silent = observation_key(&["(shoe-grasped)", "(at-foot)"], &[]);
        let remark = observation_key(&["(at-foot)", "(shoe-grasped)"], &["too_fast", "what"]);
        assert_eq!(remark, "(at-foot) (shoe-grasped) | too_fast");
        let lik = |o: &str| match idx.likelihood("approach_foot quick", true, o) {
            TableEvidence::Likelihood(l) => l,
            other => panic!("{o}: {other:?}"),
        };
        let (l, r) = (lik(&silent), lik(&remark));
        let (med, quick, slow) = (
            crate::belief::profile_index("medium,informative".parse().unwrap()),
            crate::belief::profile_index("quick,informative".parse().unwrap()),
            crate::belief::profile_index("slow,informative".parse().unwrap()),
        );
        assert!(r[med] > 4.0 * r[quick], "{r:?}");
        assert!(l[quick] > 4.0 * l[med], "{l:?}");
        // An unseen profile gets the pooled distribution: the same for both observations.
        assert!((l[slow] - r[slow]).abs() < 1e-12);
        for u in 0..crate::belief::N_PROFILES {
            assert!((l[u] + r[u] - 1.0).abs() < 1e-9);
        }
        // An unannounced motion, or an observation never seen: no row, no evidence.
        assert_eq!(
            idx.likelihood("approach_foot quick", false, &silent),
            TableEvidence::NoRow
        );
        assert_eq!(
            idx.likelihood("approach_foot quick", true, "-"),
            TableEvidence::Unseen
        );
    }

    #[test]
    fn bad_logs_and_tables_are_refused_with_file_and_line() {
        let mut st = ReactionStudy::new(2.0).unwrap();
        let bad = log("medium,informative", true, &[], &["(no-such-fact)"]);
        let e = st.add_log_bytes(bad.as_bytes(), "x.jsonl").unwrap_err();
        assert!(e.to_string().starts_with("x.jsonl:4:"), "{e}");
        let e = st
            .add_log_bytes(b"{\"kind\":\"observe\"}\n", "y.jsonl")
            .unwrap_err();
        assert!(e.to_string().starts_with("y.jsonl:1:"), "{e}");
        let other = log("medium,informative", true, &[], &[]).replace("shoe-fitting", "blocks");
        let e = st.add_log_bytes(other.as_bytes(), "z.jsonl").unwrap_err();
        assert!(e.to_string().contains("domain"), "{e}");
        // A cut-off last line is skipped with a warning.
        let mut cut = log("medium,informative", true, &[], &["(at-foot)"]);
        cut.push_str("{\"t_sim\":0,\"kind\":\"obs");
        st.add_log_bytes(cut.as_bytes(), "c.jsonl").unwrap();
        assert!(
            st.warnings()[0].starts_with("c.jsonl:5:"),
            "{:?}",
            st.warnings()
        );

        let mut t = st.finish();
        assert!(ReactionTable::from_json("{", "t.json").is_err());
        let mut five = t.clone();
        five.cells.pop();
        let e = ReactionTable::from_json(&five.to_json(), "t.json").unwrap_err();
        assert!(e.to_string().contains("5 profiles"), "{e}");
        let mut unknown = t.clone();
        for c in &mut unknown.cells {
            c.action = "fly_away quick".into();
        }
        let e = ReactionTable::from_json(&unknown.to_json(), "t.json").unwrap_err();
        assert!(e.to_string().contains("not a ground action"), "{e}");
        t.cells[0].observations.values_mut().next().unwrap().prob = 0.9;
        let e = ReactionTable::from_json(&t.to_json(), "t.json").unwrap_err();
        assert!(e.to_string().contains("sum to"), "{e}");
        t.format = "tandem-user".into();
        let e = ReactionTable::from_json(&t.to_json(), "t.json").unwrap_err();
        assert!(e.to_string().contains("format"), "{e}");
    }

    #[test]
    fn the_embedded_table_loads_and_covers_the_motions_near_the_foot() {
        let t = embedded().unwrap();
        let idx = ReactionIndex::new(&t);
        for speed in ["slow", "medium", "quick"] {
            for a in ["approach_foot", "insert_foot"] {
                let name = format!("{a} {speed}");
                assert!(
                    t.cells.iter().any(|c| c.action == name && c.n > 0),
                    "{name} is not in the embedded table"
                );
            }
        }
        assert!(!idx.is_empty());
    }
}
