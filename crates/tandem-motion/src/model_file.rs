//! The model file: one versioned JSON format for a **set of named motion primitives**, written by
//! `tandem learn` and by the executive's primitive cache, read by `tandem reproduce`,
//! `tandem run --models` and the executive alike.
//!
//! ```json
//! {"format": "tandem-hsmm", "version": 2,
//!  "primitives": [
//!    {"name": "grasp_shoe", "frames": ["base", "foot", "shoe"], "dt": 0.01,
//!     "nominal_steps": 180, "loglik": 4521.3, "em": "...", "converged": true,
//!     "model": {"kind": "tp_hsmm", ...}}],
//!  "provenance": {"learner": "tandem learn", "hash": null},
//!  "extra": {}}
//! ```
//!
//! - [`ModelSet`] is the file; [`NamedModel`] one primitive: its unique `name`
//!   (`[A-Za-z0-9_.-]+`), the names of its task `frames` (in the model's frame order; empty for a
//!   plain HSMM), the sample period `dt` of its demonstrations (seconds; the LQT step of the
//!   executive), the mean demonstration length `nominal_steps`, how EM ended and the [`Model`].
//! - `provenance` says who wrote it: the executive's cache writes `learner: "teacher"` and a hash
//!   of everything the models were learned from (a stale cache is re-learned); a file without the
//!   teacher's provenance is the user's and is never replaced.
//! - `extra` holds data a writer keeps beside the models (the executive: the demonstrations'
//!   paths for its reports); readers ignore keys they do not know.
//!
//! **Older files.** Version 1 (`{"format": "tandem-hsmm", "version": 1, "model": {...}}`, one
//! unnamed model, written by `tandem learn` before version 2) is still read: as a set of one
//! primitive named after the file (`grasp.json` → `grasp`), without frame names or `dt`. Any other
//! format or version is an [`MotionError::UnsupportedModel`] that says what was found and what is
//! read. Writing is atomic ([`crate::io::write_file`]); every loaded model is validated (shapes,
//! finiteness, SPD covariances) before it is returned ([`Model::validate`]).

use crate::error::{MotionError, Result};
use crate::hsmm::Hsmm;
use crate::tp::TpHsmm;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The `format` tag of model files.
pub const FORMAT: &str = "tandem-hsmm";
/// The file version this build writes (it also reads [`VERSION_SINGLE`]).
pub const VERSION: u64 = 2;
/// The older single-model version, still read ([`ModelSet::from_json`]).
pub const VERSION_SINGLE: u64 = 1;
/// The `provenance.learner` of the executive's teacher cache.
pub const TEACHER_LEARNER: &str = "teacher";

/// A learned model: a plain HSMM (features in one coordinate system) or a task-parameterized one.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Model {
    /// A plain HSMM.
    Hsmm(Hsmm),
    /// A task-parameterized HSMM.
    TpHsmm(TpHsmm),
}

impl Model {
    /// The underlying HSMM.
    pub fn hsmm(&self) -> &Hsmm {
        match self {
            Model::Hsmm(h) => h,
            Model::TpHsmm(t) => &t.hsmm,
        }
    }

    /// The underlying HSMM, mutable.
    pub fn hsmm_mut(&mut self) -> &mut Hsmm {
        match self {
            Model::Hsmm(h) => h,
            Model::TpHsmm(t) => &mut t.hsmm,
        }
    }

    /// Number of task frames (0 for a plain HSMM).
    pub fn n_frames(&self) -> usize {
        match self {
            Model::Hsmm(_) => 0,
            Model::TpHsmm(t) => t.n_frames,
        }
    }

    /// Validates every parameter as a model file must be ([`Hsmm::validate_strict`]: shapes,
    /// finiteness, symmetric positive definite covariances, durations within
    /// [`crate::duration::MAX_DURATION_STEPS`], probabilities summing to 1; for a TP-HSMM the
    /// layout against features x frames).
    pub fn validate(&self) -> Result<()> {
        let h = self.hsmm();
        h.validate_strict()?;
        if let Model::TpHsmm(t) = self {
            let local = t.features.layout()?;
            if h.hmm.layout.ambient_dim() != local.ambient_dim() * t.n_frames {
                return Err(MotionError::DimensionMismatch {
                    what: "TP-HSMM layout vs features x frames".into(),
                    expected: local.ambient_dim() * t.n_frames,
                    found: h.hmm.layout.ambient_dim(),
                });
            }
        }
        Ok(())
    }
}

/// One named primitive of a [`ModelSet`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NamedModel {
    /// The primitive's name, unique in its set (`[A-Za-z0-9_.-]+`).
    pub name: String,
    /// The names of the task frames, in the model's frame order (empty: unnamed, or a plain HSMM).
    #[serde(default)]
    pub frames: Vec<String>,
    /// Sample period of the demonstrations, seconds (`None`: unknown, e.g. a version-1 file).
    #[serde(default)]
    pub dt: Option<f64>,
    /// Mean demonstration length, samples.
    #[serde(default)]
    pub nominal_steps: Option<usize>,
    /// Final EM log-likelihood per demonstration, nats.
    #[serde(default)]
    pub loglik: Option<f64>,
    /// How EM ended ([`crate::EmReport::describe`]).
    #[serde(default)]
    pub em: String,
    /// Whether EM reached its tolerance before its iteration limit.
    #[serde(default = "yes")]
    pub converged: bool,
    /// The model.
    pub model: Model,
}

fn yes() -> bool {
    true
}

impl NamedModel {
    /// A primitive with only a name and a model (no frame names, `dt` or EM report).
    pub fn new(name: impl Into<String>, model: Model) -> NamedModel {
        NamedModel {
            name: name.into(),
            frames: Vec::new(),
            dt: None,
            nominal_steps: None,
            loglik: None,
            em: String::new(),
            converged: true,
            model,
        }
    }

    /// Checks the name, the frame names against the model's frames, `dt` and the model itself.
    pub fn validate(&self) -> Result<()> {
        check_name(&self.name)?;
        let bad = |msg: String| MotionError::InvalidArgument(format!("{}: {msg}", self.name));
        if !self.frames.is_empty() && self.frames.len() != self.model.n_frames() {
            return Err(bad(format!(
                "{} frame names {:?} for a model of {} frames",
                self.frames.len(),
                self.frames,
                self.model.n_frames()
            )));
        }
        for (i, f) in self.frames.iter().enumerate() {
            if f.is_empty() || self.frames[..i].contains(f) {
                return Err(bad(format!("frame name {f:?} is empty or repeated")));
            }
        }
        if let Some(dt) = self.dt
            && !(dt.is_finite() && dt > 0.0)
        {
            return Err(bad(format!(
                "dt = {dt} (expected a positive number of seconds)"
            )));
        }
        self.model.validate().map_err(|e| bad(e.to_string()))
    }
}

/// Checks a primitive name: non-empty, at most 64 characters of `[A-Za-z0-9_.-]`.
pub fn check_name(name: &str) -> Result<()> {
    if name.is_empty()
        || name.len() > 64
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
    {
        return Err(MotionError::InvalidArgument(format!(
            "primitive name {name:?}: expected 1-64 characters of A-Z a-z 0-9 _ - ."
        )));
    }
    Ok(())
}

/// Who wrote a [`ModelSet`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// `"teacher"` for the executive's cache ([`TEACHER_LEARNER`]), `"tandem learn"` for the CLI.
    pub learner: String,
    /// For a cache: the hash of everything the models were learned from.
    #[serde(default)]
    pub hash: Option<String>,
}

/// A set of named primitives: the content of a model file (see the module doc).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ModelSet {
    /// The primitives, in file order.
    pub primitives: Vec<NamedModel>,
    /// Who wrote the file.
    #[serde(default)]
    pub provenance: Provenance,
    /// Data kept beside the models by their writer.
    #[serde(default)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

#[derive(Serialize)]
struct FileOut<'a> {
    format: &'a str,
    version: u64,
    #[serde(flatten)]
    set: &'a ModelSet,
}

impl ModelSet {
    /// The primitive called `name`.
    pub fn get(&self, name: &str) -> Option<&NamedModel> {
        self.primitives.iter().find(|p| p.name == name)
    }

    /// The primitives' names, in file order.
    pub fn names(&self) -> Vec<&str> {
        self.primitives.iter().map(|p| p.name.as_str()).collect()
    }

    /// Adds `m`, replacing (and returning) a primitive of the same name.
    pub fn insert(&mut self, m: NamedModel) -> Option<NamedModel> {
        match self.primitives.iter_mut().find(|p| p.name == m.name) {
            Some(slot) => Some(std::mem::replace(slot, m)),
            None => {
                self.primitives.push(m);
                None
            }
        }
    }

    /// The primitive called `name`, or [`MotionError::MissingPrimitive`] naming the file (`path`,
    /// for the message), the primitive and those the set holds.
    pub fn require(&self, name: &str, path: &Path) -> Result<&NamedModel> {
        self.get(name).ok_or_else(|| MotionError::MissingPrimitive {
            path: path.to_path_buf(),
            name: name.to_string(),
            available: self.names().iter().map(|s| s.to_string()).collect(),
        })
    }

    /// The only primitive of the set, or the one called `name`; an error naming the choices when
    /// the set holds several and no name is given.
    pub fn pick(&self, name: Option<&str>, path: &Path) -> Result<&NamedModel> {
        match name {
            Some(n) => self.require(n, path),
            None => match self.primitives.as_slice() {
                [one] => Ok(one),
                _ => Err(MotionError::InvalidArgument(format!(
                    "{} holds {} primitives ({}); name one",
                    path.display(),
                    self.primitives.len(),
                    self.names().join(", ")
                ))),
            },
        }
    }

    /// Validates every primitive ([`NamedModel::validate`]) and the uniqueness of the names.
    pub fn validate(&self) -> Result<()> {
        for (i, p) in self.primitives.iter().enumerate() {
            p.validate()?;
            if self.primitives[..i].iter().any(|q| q.name == p.name) {
                return Err(MotionError::InvalidArgument(format!(
                    "primitive name {:?} appears twice",
                    p.name
                )));
            }
        }
        Ok(())
    }

    /// The file text (pretty JSON, version [`VERSION`]); the set must validate.
    pub fn to_json(&self, path: &Path) -> Result<String> {
        self.validate()?;
        serde_json::to_string_pretty(&FileOut {
            format: FORMAT,
            version: VERSION,
            set: self,
        })
        .map_err(|e| MotionError::Json {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })
    }

    /// Saves the set ([`crate::io::write_file`]: atomic; with `overwrite = false` an existing file
    /// is never replaced).
    pub fn save(&self, path: &Path, overwrite: bool) -> Result<()> {
        let text = self.to_json(path)?;
        crate::io::write_file(path, text.as_bytes(), overwrite)
    }

    /// Parses a model file of version [`VERSION`] or [`VERSION_SINGLE`] (see the module doc;
    /// `path` names the file in messages and, for version 1, the primitive).
    pub fn from_json(text: &str, path: &Path) -> Result<ModelSet> {
        let json = |msg: String| MotionError::Json {
            path: path.to_path_buf(),
            msg,
        };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let v: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| json(format!("line {}, column {}: {e}", e.line(), e.column())))?;
        let format = v.get("format").and_then(|f| f.as_str());
        if format != Some(FORMAT) {
            let hint = if v.get("format").is_some_and(|f| f.is_u64()) && v.get("hash").is_some() {
                " (an executive primitives cache written before model-file version 2)"
            } else {
                ""
            };
            return Err(MotionError::UnsupportedModel {
                path: path.to_path_buf(),
                msg: format!(
                    "format is {}, expected \"{FORMAT}\"{hint}",
                    v.get("format")
                        .map(|f| f.to_string())
                        .unwrap_or_else(|| "missing".into())
                ),
            });
        }
        let set = match v.get("version").and_then(|x| x.as_u64()) {
            Some(VERSION) => {
                let set: ModelSet = serde_json::from_value(v).map_err(|e| json(e.to_string()))?;
                set.validate()
                    .map_err(|e| json(format!("invalid parameters: {e}")))?;
                set
            }
            Some(VERSION_SINGLE) => {
                let m = v
                    .get("model")
                    .ok_or_else(|| json("missing \"model\"".into()))?;
                let model: Model =
                    serde_json::from_value(m.clone()).map_err(|e| json(e.to_string()))?;
                model
                    .validate()
                    .map_err(|e| json(format!("invalid parameters: {e}")))?;
                let stem: String = path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("model")
                    .chars()
                    .map(|c| {
                        if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') {
                            c
                        } else {
                            '_'
                        }
                    })
                    .take(64)
                    .collect();
                ModelSet {
                    primitives: vec![NamedModel::new(
                        if stem.is_empty() {
                            "model".into()
                        } else {
                            stem
                        },
                        model,
                    )],
                    ..ModelSet::default()
                }
            }
            other => {
                let found = match (other, v.get("version")) {
                    (Some(n), _) => n.to_string(),
                    (None, Some(x)) => x.to_string(),
                    (None, None) => "missing".to_string(),
                };
                return Err(MotionError::UnsupportedModel {
                    path: path.to_path_buf(),
                    msg: format!(
                        "version {found}; this build reads versions {VERSION_SINGLE} and {VERSION}"
                    ),
                });
            }
        };
        Ok(set)
    }

    /// Loads a model file (at most [`crate::io::DEFAULT_MAX_INPUT_BYTES`]).
    pub fn load(path: &Path) -> Result<ModelSet> {
        Self::load_limited(path, crate::io::DEFAULT_MAX_INPUT_BYTES)
    }

    /// As [`ModelSet::load`] with an input size limit in bytes.
    pub fn load_limited(path: &Path, limit: u64) -> Result<ModelSet> {
        Self::from_json(&crate::io::read_text_limited(path, limit)?, path)
    }
}

/// Saves one model as a set of one primitive named after the file (atomically; see
/// [`crate::io::write_atomic`]). The model must pass the checks of loading ([`Model::validate`]).
pub fn save_model(path: &Path, model: &Model) -> Result<()> {
    save_model_to(path, model, true)
}

/// As [`save_model`]; with `overwrite = false` an existing file is never replaced
/// ([`crate::io::write_file`]).
pub fn save_model_to(path: &Path, model: &Model, overwrite: bool) -> Result<()> {
    let name = path
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| check_name(s).is_ok())
        .unwrap_or("model");
    let set = ModelSet {
        primitives: vec![NamedModel::new(name, model.clone())],
        provenance: Provenance {
            learner: "tandem learn".into(),
            hash: None,
        },
        extra: Default::default(),
    };
    set.save(path, overwrite)
}

/// Parses a model file holding exactly one primitive and returns its model (`path` is only used
/// in error messages); see [`ModelSet::from_json`] for sets.
pub fn model_from_json(text: &str, path: &Path) -> Result<Model> {
    let set = ModelSet::from_json(text, path)?;
    Ok(set.pick(None, path)?.model.clone())
}

/// Loads the model of a file holding one primitive (at most
/// [`crate::io::DEFAULT_MAX_INPUT_BYTES`]).
pub fn load_model(path: &Path) -> Result<Model> {
    load_model_limited(path, crate::io::DEFAULT_MAX_INPUT_BYTES)
}

/// As [`load_model`] with an input size limit in bytes.
pub fn load_model_limited(path: &Path, limit: u64) -> Result<Model> {
    model_from_json(&crate::io::read_text_limited(path, limit)?, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Demo, Layout};

    fn small() -> Model {
        let rows: Vec<Vec<f64>> = (0..30)
            .map(|t| vec![t as f64 / 29.0, (t as f64 / 5.0).sin()])
            .collect();
        let mut o = crate::HsmmOptions::default();
        o.em.n_states = 2;
        o.em.max_iter = 10;
        let (h, _) = Hsmm::fit(
            &[Demo::from_rows(&rows).unwrap()],
            &Layout::euclidean(2).unwrap(),
            &o,
        )
        .unwrap();
        Model::Hsmm(h)
    }

    #[test]
    fn sets_round_trip_and_version_one_reads_as_one_named_primitive() {
        let mut set = ModelSet::default();
        assert!(set.insert(NamedModel::new("a", small())).is_none());
        assert!(set.insert(NamedModel::new("b", small())).is_none());
        assert!(set.insert(NamedModel::new("a", small())).is_some());
        let p = Path::new("set.json");
        let back = ModelSet::from_json(&set.to_json(p).unwrap(), p).unwrap();
        assert_eq!(back.names(), vec!["a", "b"]);
        let e = back.require("c", p).unwrap_err().to_string();
        assert!(
            e.contains("\"c\"") && e.contains("a, b") && e.contains("set.json"),
            "{e}"
        );
        assert!(back.pick(None, p).is_err());
        // Version 1: one unnamed model, named after the file.
        let v1 = serde_json::json!({"format": "tandem-hsmm", "version": 1, "model": small()});
        let s = ModelSet::from_json(&v1.to_string(), Path::new("dir/grasp shoe.json")).unwrap();
        assert_eq!(s.names(), vec!["grasp_shoe"]);
        // Unknown version, old cache, duplicate and bad names.
        let v3 = serde_json::json!({"format": "tandem-hsmm", "version": 3});
        let e = ModelSet::from_json(&v3.to_string(), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("version 3") && e.contains("reads versions 1 and 2"),
            "{e}"
        );
        let old = serde_json::json!({"format": 2, "hash": "x", "models": []});
        let e = ModelSet::from_json(&old.to_string(), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cache written before"), "{e}");
        let mut v: serde_json::Value = serde_json::from_str(&set.to_json(p).unwrap()).unwrap();
        v["primitives"][1]["name"] = "a".into();
        let e = ModelSet::from_json(&v.to_string(), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("twice"), "{e}");
        v["primitives"][1]["name"] = "a b".into();
        assert!(ModelSet::from_json(&v.to_string(), p).is_err());
        v["primitives"][1]["name"] = "b".into();
        v["primitives"][1]["frames"] = serde_json::json!(["world"]);
        let e = ModelSet::from_json(&v.to_string(), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("frame names"), "{e}");
        let e = ModelSet::from_json("{\"format\":\n 1,,}", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
