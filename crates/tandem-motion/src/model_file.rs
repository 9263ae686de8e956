//! Versioned JSON model files: `{"format": "tandem-hsmm", "version": 1, "model": {...}}`, written
//! atomically; an unknown format or version is a clear error, and every loaded model is validated
//! (shapes, finiteness, SPD covariances) before it is returned.

use crate::error::{MotionError, Result};
use crate::hsmm::Hsmm;
use crate::tp::TpHsmm;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The `format` tag of model files.
pub const FORMAT: &str = "tandem-hsmm";
/// The file version this build writes and reads.
pub const VERSION: u64 = 1;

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

#[derive(Serialize)]
struct FileOut<'a> {
    format: &'a str,
    version: u64,
    model: &'a Model,
}

/// Saves a model as versioned JSON (atomically: temporary file + rename; see
/// [`crate::io::write_atomic`]). The model must pass the checks of loading ([`Model::validate`]).
pub fn save_model(path: &Path, model: &Model) -> Result<()> {
    save_model_to(path, model, true)
}

/// As [`save_model`]; with `overwrite = false` an existing file is never replaced
/// ([`crate::io::write_file`]).
pub fn save_model_to(path: &Path, model: &Model, overwrite: bool) -> Result<()> {
    model.validate()?;
    let text = serde_json::to_string_pretty(&FileOut {
        format: FORMAT,
        version: VERSION,
        model,
    })
    .map_err(|e| MotionError::Json {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    crate::io::write_file(path, text.as_bytes(), overwrite)
}

/// Parses a model from JSON text (`path` is only used in error messages).
pub fn model_from_json(text: &str, path: &Path) -> Result<Model> {
    let json = |msg: String| MotionError::Json {
        path: path.to_path_buf(),
        msg,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| json(e.to_string()))?;
    let format = v.get("format").and_then(|f| f.as_str());
    if format != Some(FORMAT) {
        return Err(MotionError::UnsupportedModel {
            path: path.to_path_buf(),
            msg: format!("format is {format:?}, expected \"{FORMAT}\""),
        });
    }
    match v.get("version").and_then(|x| x.as_u64()) {
        Some(VERSION) => {}
        other => {
            let found = match (other, v.get("version")) {
                (Some(n), _) => n.to_string(),
                (None, Some(x)) => x.to_string(),
                (None, None) => "missing".to_string(),
            };
            return Err(MotionError::UnsupportedModel {
                path: path.to_path_buf(),
                msg: format!("version {found}; this build reads version {VERSION}"),
            });
        }
    }
    let m = v
        .get("model")
        .ok_or_else(|| json("missing \"model\"".into()))?;
    let model: Model = serde_json::from_value(m.clone()).map_err(|e| json(e.to_string()))?;
    model
        .validate()
        .map_err(|e| json(format!("invalid parameters: {e}")))?;
    Ok(model)
}

/// Loads a model saved by [`save_model`] (at most [`crate::io::DEFAULT_MAX_INPUT_BYTES`]).
pub fn load_model(path: &Path) -> Result<Model> {
    load_model_limited(path, crate::io::DEFAULT_MAX_INPUT_BYTES)
}

/// As [`load_model`] with an input size limit in bytes.
pub fn load_model_limited(path: &Path, limit: u64) -> Result<Model> {
    model_from_json(&crate::io::read_text_limited(path, limit)?, path)
}
