//! The learned motion primitives: task-parameterized HSMMs (TP-HSMM) learned from the sim teacher's
//! demonstrations, cached in a model file, reproduced for new frames and speeds.
//!
//! **Model** (Calinon 2016, "A tutorial on task-parameterized movement learning and retrieval",
//! §3-4; Pignat & Calinon 2017): one [`TpHsmm`] of `tandem-motion` per primitive. Each
//! demonstration step `y = [x; v; q]` (position m, velocity m/s, unit quaternion,
//! [`Features::position_velocity_orientation`]) is seen from the P = 3 task frames (robot base,
//! foot, shoe-at-start), frame j with rotation A_j, origin b_j and orientation q_j
//! ([`Frame::with_orientation`]): `X^j = [A_j^-1 (x - b_j); A_j^-1 v; q_j^-1 ⊗ q]`. The HSMM's
//! emission of state i is the product over frames, `Π_j N(X^j | mu_i^j, sigma_i^j)`, with the
//! position, velocity and orientation blocks of each frame independent
//! ([`FrameCoupling::IndependentFeatures`], one 3 x 3 block each: with only 3-6 demonstrations a
//! full 9 x 9 block per frame is rank-deficient and its spurious position-orientation correlations
//! in irrelevant frames pull the product off the end point). Every demonstration is extended by
//! [`END_DWELL`] samples of rest at its end pose ([`TpDemo::with_end_dwell`]), so the last state
//! encodes the end point itself. EM (k-bins initialisation) and the explicit durations
//! (mu_d, sigma_d) are those of [`TpHsmm::fit`].
//!
//! **Reproduction** for frames now (eq. 5 of the tutorial): [`TpHsmm::reproduce_full_at`] maps each
//! frame's Gaussian to the world and multiplies the frames' Gaussians; at the speed's duration
//! factor `f` the durations are scaled by `f` ([`TpHsmm::state_sequence`]) and the velocity means
//! by `1 / f` (sigma_v by `1 / f^2`), so a slow motion is the demonstrated path, slower. The
//! product's precision is reordered to the tracker's `[p, e, v, w]` ([`PoseTarget`]).
//!
//! **The model file** is tandem-motion's one format, a set of named primitives
//! ([`tandem_motion::ModelSet`], `{"format": "tandem-hsmm", "version": 2, "primitives": [...]}`),
//! the same file `tandem learn --name PRIMITIVE` writes:
//! - the cache (`out/primitives.json` for the default package, `out/primitives-NAME.json` for
//!   another) is such a set with the provenance `learner: "teacher"` and a hash of everything the
//!   models were learned from (teacher settings and scene ranges, the garment's geometry, the
//!   package's names, number of demonstrations and states, seed, model format and crate
//!   version); a missing or stale cache of the same task (or a cache of the older executive
//!   format, `"format": 2`) makes them be re-learned and the file rewritten; another task's
//!   teacher cache is refused;
//! - any other set (`tandem learn`'s, or one a user assembled) is taken as it is and never
//!   replaced: it must hold a model of every role ([`Primitive::ALL`]) under the package's name
//!   for it ([`ModelNames`]; [`SkillError::NotInFile`] names the first one missing and those the
//!   file holds), each a TP-HSMM over position, velocity and orientation (3-D) in the 3 frames
//!   robot base, the package's body part and its garment (in that order), all with the same
//!   sample period `dt` ([`SkillError::Unusable`] otherwise). Its `nominal_steps` defaults to the
//!   sum of the mean state durations.

use crate::dispatch::Primitive;
use crate::trace::DemoPaths;
use nalgebra::{DMatrix, DVector, SMatrix, UnitQuaternion};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tandem_control::PoseTarget;
use tandem_motion::model_file::TEACHER_LEARNER;
use tandem_motion::{
    EmOptions, Features, FitOptions, Frame, FrameCoupling, Hsmm, HsmmOptions, Init, TpDemo, TpHsmm,
};
use tandem_sim::{FramePose, GarmentGeometry, N_FRAMES, Teacher, TeacherConfig};

/// Version of the executive's learner, part of the cache hash; bump when the models change (2: the
/// models are `tandem_motion::TpHsmm`s; 3: the file is tandem-motion's model set, version 2).
pub const MODEL_FORMAT: u32 = 3;

/// The learner's fixed choices, part of the cache hash: a change re-learns the models.
const LEARNER: &str = "tandem_motion::TpHsmm: frames base/part/garment; features p,v,q; independent features (3x3 blocks); end dwell 50; reg 4e-6; init_reg 1e-4; kbins";

/// Tangent dimension of the world features: position, velocity, orientation (3 each).
const BLOCK: usize = 9;

/// Errors of learning, loading and reproducing primitives.
#[derive(Debug, thiserror::Error)]
pub enum SkillError {
    /// The teacher failed.
    #[error("teacher: {0}")]
    Teacher(#[from] tandem_sim::SimError),
    /// Learning or reproduction in `tandem-motion` failed.
    #[error("motion model of {primitive}: {source}")]
    Motion {
        /// Which primitive.
        primitive: String,
        /// The error.
        source: tandem_motion::MotionError,
    },
    /// The library has no model of this primitive.
    #[error("no learned model for primitive {0}")]
    Missing(String),
    /// The cache file could not be written.
    #[error("cannot write the model file {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Invalid options.
    #[error("invalid primitive-learning option: {0}")]
    Options(String),
    /// A model file (not the teacher's cache) lacks a primitive the task needs.
    #[error(
        "{}: no model of primitive {name:?}, which the task needs (the file holds: {}); learn it with `tandem learn DEMOS --name {name} --add -o {}`",
        path.display(), if available.is_empty() { "none".to_string() } else { available.join(", ") }, path.display()
    )]
    NotInFile {
        /// The file.
        path: PathBuf,
        /// The missing primitive.
        name: String,
        /// The primitives the file holds.
        available: Vec<String>,
    },
    /// A primitive of a model file cannot drive the executive (wrong features, frames or `dt`).
    #[error("{}: primitive {primitive:?}: {msg}", path.display())]
    Unusable {
        /// The file.
        path: PathBuf,
        /// The primitive.
        primitive: String,
        /// What is wrong and what is expected.
        msg: String,
    },
    /// A tandem model file that cannot be read (unsupported version, invalid parameters).
    #[error("{0}")]
    Unreadable(tandem_motion::MotionError),
    /// The model path holds a file that is not a primitives cache: it is never replaced.
    #[error(
        "{0} exists and is not a tandem primitives file; refusing to overwrite it (choose another --models path)"
    )]
    Foreign(PathBuf),
}

/// How to obtain the primitives.
#[derive(Clone, Debug, Serialize)]
pub struct LibraryOptions {
    /// Model file: read if present and fresh, else written after learning. `None`: the default
    /// `out/primitives.json` when `cache` is true.
    pub path: Option<PathBuf>,
    /// Whether to use a model file at all (tests learn in memory).
    pub cache: bool,
    /// Demonstrations per primitive (3-6).
    pub n_demos: usize,
    /// HSMM states per primitive.
    pub n_states: usize,
    /// Seed of the teacher's scenes and variability.
    pub seed: u64,
    /// The teacher's settings.
    pub teacher: TeacherConfig,
    /// EM iterations at most.
    pub max_iter: usize,
    /// The garment the teacher handles (its geometry and grasp handle: the task's world).
    pub garment: GarmentGeometry,
    /// The task's names of the primitives and frames (in the model file and the log).
    pub names: ModelNames,
    /// The cache's file name under `out/` when `path` is `None`: `primitives.json` for the
    /// default package, `primitives-NAME.json` for another ([`LibraryOptions::for_task`]).
    pub cache_name: String,
}

/// A task package's names of its primitives (by role) and of the models' three frames (robot
/// base, body part, garment): what a model set names them.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ModelNames {
    /// The name of each role's primitive the task runs, in [`Primitive::ALL`] order (a model set
    /// must hold these; another role keeps its own name).
    pub primitives: Vec<(String, Primitive)>,
    /// The frames' names in the models' order.
    pub frames: [String; N_FRAMES],
}

impl Default for ModelNames {
    /// The roles' own names; frames `base`, `part`, `garment`.
    fn default() -> Self {
        ModelNames {
            primitives: Primitive::ALL
                .iter()
                .map(|p| (p.name().to_string(), *p))
                .collect(),
            frames: ["base".into(), "part".into(), "garment".into()],
        }
    }
}

impl ModelNames {
    /// The names a task package gives: its `[primitives]` (a role it does not name keeps the
    /// role's name) and its robot base, body-part and object frames.
    pub fn of_task(task: &crate::task::TaskPackage) -> ModelNames {
        use crate::task::FrameSource;
        let d = ModelNames::default();
        let frame = |want: fn(&FrameSource) -> bool, or: &str| {
            task.frames
                .iter()
                .find(|f| want(&f.source))
                .map(|f| f.name.clone())
                .unwrap_or_else(|| or.to_string())
        };
        // The roles the package's motions run: a model set needs those (a role it never runs keeps
        // its own name in the teacher's cache).
        let used: Vec<Primitive> = task
            .actions
            .values()
            .flat_map(|a| match a {
                crate::task::ActionSpec::Motion { steps, .. } => {
                    steps.iter().map(|s| s.primitive).collect::<Vec<_>>()
                }
                crate::task::ActionSpec::Say { .. } => Vec::new(),
            })
            .collect();
        ModelNames {
            primitives: Primitive::ALL
                .iter()
                .filter(|r| used.contains(r))
                .map(|&r| (task.primitive_name(r).to_string(), r))
                .collect(),
            frames: [
                frame(|s| matches!(s, FrameSource::RobotBase), &d.frames[0]),
                frame(|s| matches!(s, FrameSource::BodyPart { .. }), &d.frames[1]),
                frame(|s| matches!(s, FrameSource::Object { .. }), &d.frames[2]),
            ],
        }
    }

    /// The name of a role's primitive.
    pub fn name(&self, p: Primitive) -> &str {
        crate::task::name_of_role(&self.primitives, p)
    }
}

impl Default for LibraryOptions {
    /// 6 demonstrations and 8 states per primitive, seed 7, default teacher, cached in
    /// `out/primitives.json`.
    fn default() -> Self {
        LibraryOptions {
            path: None,
            cache: true,
            n_demos: 6,
            n_states: 8,
            seed: 7,
            teacher: TeacherConfig::default(),
            max_iter: 60,
            garment: GarmentGeometry::default(),
            names: ModelNames::default(),
            cache_name: "primitives.json".into(),
        }
        .for_task(&crate::task::TaskPackage::embedded())
    }
}

impl LibraryOptions {
    /// These options for a task package: its names of the primitives and frames, and the
    /// teacher in its simulated world (the garment and the scene ranges of `[world]`).
    pub fn for_task(mut self, task: &crate::task::TaskPackage) -> LibraryOptions {
        self.names = ModelNames::of_task(task);
        self.cache_name = if task.name == crate::task::TaskPackage::embedded().name {
            "primitives.json".into()
        } else {
            format!("primitives-{}.json", task.name)
        };
        if let Some(w) = &task.world {
            self.garment = w.config.garment;
            self.teacher.ranges = w.config.ranges;
        }
        self
    }

    /// The model file used, if any.
    pub fn resolved_path(&self) -> Option<PathBuf> {
        if !self.cache {
            return None;
        }
        Some(
            self.path
                .clone()
                .unwrap_or_else(|| PathBuf::from("out").join(&self.cache_name)),
        )
    }

    /// A hash of everything the models depend on (FNV-1a, 64 bits, hex).
    pub fn hash(&self) -> String {
        let key = serde_json::json!({
            "format": MODEL_FORMAT,
            "learner": LEARNER,
            "crate": env!("CARGO_PKG_VERSION"),
            "n_demos": self.n_demos,
            "n_states": self.n_states,
            "seed": self.seed,
            "max_iter": self.max_iter,
            "teacher": self.teacher,
            "garment": self.garment,
            "names": self.names,
            "home": tandem_sim::world::home_pose(),
        });
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in key.to_string().bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        format!("{h:016x}")
    }
}

/// One learned primitive.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SkillModel {
    /// Which primitive.
    pub primitive: Primitive,
    /// The TP-HSMM over the frames robot/foot/shoe (see the module doc).
    pub tp: TpHsmm,
    /// Mean demonstration length, steps of `dt`.
    pub nominal_steps: usize,
    /// Final EM log-likelihood per demonstration.
    pub loglik: f64,
    /// How EM ended: iterations, converged or not, the last gain against the tolerance
    /// ([`tandem_motion::EmReport::describe`]; empty in caches written before it was kept).
    #[serde(default)]
    pub em: String,
    /// Whether EM reached its tolerance before `max_iter` (true for older caches).
    #[serde(default = "converged_default")]
    pub converged: bool,
}

fn converged_default() -> bool {
    true
}

impl SkillModel {
    /// The HSMM over the stacked frame observations (`self.tp.hsmm`).
    pub fn hsmm(&self) -> &Hsmm {
        &self.tp.hsmm
    }

    /// Checks that the model is a TP-HSMM over the expected features and frames with valid
    /// parameters (a cache file may hold anything).
    fn validate(&self) -> Result<(), tandem_motion::MotionError> {
        if self.tp.features != features() || self.tp.n_frames != N_FRAMES {
            return Err(tandem_motion::MotionError::InvalidArgument(format!(
                "model of {} is not over features p,v,q in {N_FRAMES} frames",
                self.primitive.name()
            )));
        }
        self.tp.hsmm.validate()
    }
}

/// The names of the task frames, in the models' frame order (written into the model file).
/// The learned primitives.
#[derive(Clone, Debug)]
pub struct PrimitiveLibrary {
    models: BTreeMap<Primitive, SkillModel>,
    dt: f64,
    /// The task's names of the primitives and frames.
    pub names: ModelNames,
    /// The demonstrations' end-effector paths in their foot frame (for reports).
    pub demos: DemoPaths,
    /// The hash of the options they were learned with.
    pub hash: String,
}

/// The world features of a demonstration step: position, velocity, orientation (3-D).
fn features() -> Features {
    Features::position_velocity_orientation(3)
}

fn motion_err(name: &str) -> impl Fn(tandem_motion::MotionError) -> SkillError + '_ {
    move |source| SkillError::Motion {
        primitive: name.to_string(),
        source,
    }
}

/// Samples of rest appended to every demonstration: the end pose held still for 0.5 s, so that
/// the last HSMM state encodes the end point (where the gripper must be to grasp, to insert, ...)
/// rather than the average of the last stretch of motion ([`TpDemo::with_end_dwell`]).
pub const END_DWELL: usize = 50;

/// A sim frame `{A, b, q}` as a task frame of `tandem-motion`.
fn tp_frame(f: &FramePose) -> Result<Frame, tandem_motion::MotionError> {
    Frame::with_orientation(
        Some(DMatrix::from_column_slice(3, 3, f.a.as_slice())),
        DVector::from_column_slice(f.b.as_slice()),
        f.q,
    )
}

/// The sim frames as task frames.
fn tp_frames(frames: &[FramePose; N_FRAMES]) -> Result<Vec<Frame>, tandem_motion::MotionError> {
    frames.iter().map(tp_frame).collect()
}

/// One teacher demonstration as a [`TpDemo`] (world samples `[x; v; q]` and the frames; frames
/// stored once when they are constant over the demonstration), with the end pose held for
/// [`END_DWELL`] samples.
fn tp_demo(d: &tandem_sim::Demo) -> Result<TpDemo, tandem_motion::MotionError> {
    let rows: Vec<Vec<f64>> = (0..d.len())
        .map(|t| {
            let (x, v, q) = (&d.pos[t], &d.vel[t], &d.quat[t]);
            vec![x.x, x.y, x.z, v.x, v.y, v.z, q.w, q.i, q.j, q.k]
        })
        .collect();
    let demo = tandem_motion::Demo::from_rows(&rows)?;
    let frames = match d.frames.first() {
        Some(f0) if d.frames.iter().all(|f| f == f0) => vec![tp_frames(f0)?],
        _ => d.frames.iter().map(tp_frames).collect::<Result<_, _>>()?,
    };
    TpDemo { demo, frames }.with_end_dwell(&features(), END_DWELL)
}

impl PrimitiveLibrary {
    /// The primitives whose EM stopped at `max_iter` short of its tolerance, with how it ended
    /// (the models are used as learned; the CLI warns).
    pub fn unconverged(&self) -> Vec<(Primitive, &str)> {
        self.models
            .values()
            .filter(|m| !m.converged)
            .map(|m| (m.primitive, m.em.as_str()))
            .collect()
    }

    /// Learns every primitive from fresh teacher demonstrations.
    pub fn learn(opts: &LibraryOptions) -> Result<PrimitiveLibrary, SkillError> {
        if !(2..=20).contains(&opts.n_demos) {
            return Err(SkillError::Options(format!(
                "n_demos = {} (expected 2..=20)",
                opts.n_demos
            )));
        }
        if !(2..=20).contains(&opts.n_states) {
            return Err(SkillError::Options(format!(
                "n_states = {} (expected 2..=20)",
                opts.n_states
            )));
        }
        let teacher = Teacher::new(opts.teacher, opts.garment, tandem_sim::world::home_pose())?;
        let mut models = BTreeMap::new();
        let mut demos = DemoPaths::default();
        for (prim, ds) in teacher.all_demos(opts.n_demos, opts.seed)? {
            let tp_demos: Vec<TpDemo> = ds
                .iter()
                .map(tp_demo)
                .collect::<Result<_, _>>()
                .map_err(motion_err(opts.names.name(prim)))?;
            let fit = FitOptions {
                features: features(),
                hsmm: HsmmOptions {
                    em: EmOptions {
                        n_states: opts.n_states,
                        init: Init::KBins,
                        max_iter: opts.max_iter,
                        reg: 4e-6,
                        init_reg: 1e-4,
                        ..EmOptions::default()
                    },
                    ..HsmmOptions::default()
                },
                coupling: FrameCoupling::IndependentFeatures,
            };
            let (tp, report) = TpHsmm::fit_with_progress(&tp_demos, &fit, &mut |_, _| {})
                .map_err(motion_err(opts.names.name(prim)))?;
            let nominal_steps =
                tp_demos.iter().map(|d| d.demo.len()).sum::<usize>() / tp_demos.len().max(1);
            demos.in_part.insert(
                prim,
                ds.iter()
                    .map(|d| {
                        let f = &d.frames[0][1];
                        d.pos
                            .iter()
                            .map(|x| (f.a.transpose() * (x - f.b)).into())
                            .collect()
                    })
                    .collect(),
            );
            models.insert(
                prim,
                SkillModel {
                    primitive: prim,
                    tp,
                    nominal_steps,
                    loglik: report.loglik_history.last().copied().unwrap_or(f64::NAN),
                    em: report.describe(),
                    converged: report.converged,
                },
            );
        }
        Ok(PrimitiveLibrary {
            models,
            dt: opts.teacher.demo_dt,
            demos,
            hash: opts.hash(),
            names: opts.names.clone(),
        })
    }

    /// Loads the model file if it exists: the teacher's cache when its hash matches (else the
    /// models are re-learned and the cache rewritten, atomically), any other model set as it is
    /// (see the module doc; never replaced). Without a file the models are learned and written.
    /// Returns the library and whether it was (re-)learned.
    pub fn load_or_learn(opts: &LibraryOptions) -> Result<(PrimitiveLibrary, bool), SkillError> {
        let hash = opts.hash();
        let path = opts.resolved_path();
        if let Some(p) = &path
            && p.exists()
        {
            let text = std::fs::read_to_string(p).ok();
            let parsed = text
                .as_deref()
                .map(|t| tandem_motion::ModelSet::from_json(t, p));
            match parsed {
                Some(Ok(set)) if set.provenance.learner == TEACHER_LEARNER => {
                    if let Some(lib) = Self::from_cache(&set, &hash, &opts.names) {
                        return Ok((lib, false));
                    }
                    // Another task's teacher cache is not this task's to overwrite.
                    let mut have: Vec<&str> = set.names();
                    let mut want: Vec<&str> =
                        Primitive::ALL.iter().map(|&r| opts.names.name(r)).collect();
                    have.sort_unstable();
                    want.sort_unstable();
                    if have != want {
                        return Err(SkillError::Options(format!(
                            "{} is the teacher's cache of another task (its primitives: {}; this task's: {}); refusing to overwrite it: choose another --models path",
                            p.display(),
                            have.join(", "),
                            want.join(", ")
                        )));
                    }
                }
                Some(Ok(set)) => return Ok((Self::from_set(&set, p, &opts.names)?, false)),
                Some(Err(e)) if !Self::is_old_cache(text.as_deref()) => {
                    let v = text
                        .as_deref()
                        .and_then(|t| serde_json::from_str::<serde_json::Value>(t).ok());
                    let ours = v.as_ref().is_some_and(|v| {
                        v.get("format").and_then(|f| f.as_str())
                            == Some(tandem_motion::model_file::FORMAT)
                    });
                    let teachers = v.as_ref().is_some_and(|v| {
                        v.pointer("/provenance/learner").and_then(|l| l.as_str())
                            == Some(TEACHER_LEARNER)
                    });
                    // A teacher cache that does not load (damaged parameters, another version
                    // of the set) is stale: re-learned below.
                    if teachers {
                        let lib = Self::learn(opts)?;
                        lib.save(p)?;
                        return Ok((lib, true));
                    }
                    return Err(if ours {
                        SkillError::Unreadable(e)
                    } else {
                        SkillError::Foreign(p.clone())
                    });
                }
                Some(Err(_)) => {}
                None => return Err(SkillError::Foreign(p.clone())),
            }
        }
        let lib = Self::learn(opts)?;
        if let Some(p) = &path {
            lib.save(p)?;
        }
        Ok((lib, true))
    }

    /// Whether `text` is a primitives cache of the executive's format before model-file version 2
    /// (a JSON object with a numeric `format`, `hash` and `models`): stale, may be replaced.
    fn is_old_cache(text: Option<&str>) -> bool {
        text.and_then(|t| serde_json::from_str::<serde_json::Value>(t).ok())
            .is_some_and(|v| {
                v.get("format").is_some_and(|f| f.is_u64())
                    && v.get("hash").is_some_and(|h| h.is_string())
                    && v.get("models").is_some_and(|m| m.is_array())
            })
    }

    /// The teacher's cache as a library; `None` if stale (another hash) or incomplete.
    fn from_cache(
        set: &tandem_motion::ModelSet,
        hash: &str,
        names: &ModelNames,
    ) -> Option<PrimitiveLibrary> {
        if set.provenance.hash.as_deref() != Some(hash) {
            return None;
        }
        let mut lib = Self::from_set(set, Path::new("cache"), names).ok()?;
        lib.demos = set
            .extra
            .get("demos")
            .and_then(|d| serde_json::from_value(d.clone()).ok())
            .unwrap_or_default();
        lib.hash = hash.to_string();
        Some(lib)
    }

    /// A library from a model set (see the module doc for what it must hold); `path` names the
    /// file in errors.
    pub fn from_set(
        set: &tandem_motion::ModelSet,
        path: &Path,
        names: &ModelNames,
    ) -> Result<PrimitiveLibrary, SkillError> {
        let mut models = BTreeMap::new();
        let mut dt: Option<(f64, &str)> = None;
        let frame_names = &names.frames;
        for (pname, prim) in &names.primitives {
            let prim = *prim;
            let n = set.get(pname).ok_or_else(|| SkillError::NotInFile {
                path: path.to_path_buf(),
                name: pname.clone(),
                available: set.names().iter().map(|s| s.to_string()).collect(),
            })?;
            let unusable = |msg: String| SkillError::Unusable {
                path: path.to_path_buf(),
                primitive: n.name.clone(),
                msg,
            };
            let tp = match &n.model {
                tandem_motion::Model::TpHsmm(tp) => tp.clone(),
                tandem_motion::Model::Hsmm(_) => {
                    return Err(unusable(format!(
                        "a plain HSMM; the executive needs a TP-HSMM in the {N_FRAMES} frames {} (learn it from demos with frames: TP JSON, CSV with frame columns or MCAP with --frames)",
                        frame_names.join(", ")
                    )));
                }
            };
            // The frames must come in the executive's order (base, foot, shoe): a set learned
            // with another order would be reproduced with the frames swapped. The base may have
            // any other name (`base_link`, `world`); the others must name their part.
            let frames_ok = n.frames.is_empty()
                || (n.frames.len() == N_FRAMES
                    && n.frames.iter().enumerate().all(|(i, f)| {
                        if i == 0 {
                            !frame_names[1..].iter().any(|o| f.contains(o.as_str()))
                        } else {
                            f.contains(frame_names[i].as_str())
                        }
                    }));
            if !frames_ok {
                return Err(unusable(format!(
                    "its frames are {}; the executive needs {N_FRAMES} in the order {} (the base \
                     under any name, then the body part and the garment): re-learn it with --frames in \
                     that order",
                    n.frames.join(", "),
                    frame_names.join(", ")
                )));
            }
            let n_dt = n.dt.ok_or_else(|| {
                unusable("no sample period dt (a version-1 file?); re-learn it with `tandem learn ... --dt SECONDS`".into())
            })?;
            match dt {
                Some((d, other)) if (d - n_dt).abs() > 1e-9 * d => {
                    return Err(unusable(format!(
                        "dt {n_dt} s differs from {other}'s {d} s; every primitive must share one sample period"
                    )));
                }
                None => dt = Some((n_dt, pname.as_str())),
                _ => {}
            }
            let nominal_steps = n.nominal_steps.unwrap_or_else(|| {
                (0..tp.hsmm.n_states())
                    .map(|k| tp.hsmm.durations.mean_steps(k))
                    .sum::<f64>()
                    .round()
                    .max(2.0) as usize
            });
            let m = SkillModel {
                primitive: prim,
                tp,
                nominal_steps,
                loglik: n.loglik.unwrap_or(f64::NAN),
                em: n.em.clone(),
                converged: n.converged,
            };
            m.validate().map_err(|e| unusable(e.to_string()))?;
            models.insert(prim, m);
        }
        Ok(PrimitiveLibrary {
            models,
            dt: dt.map(|d| d.0).unwrap_or(0.01),
            demos: DemoPaths::default(),
            hash: String::new(),
            names: names.clone(),
        })
    }

    /// The library as a model set (the teacher's cache: provenance `teacher` and the hash; the
    /// demonstrations' paths in `extra.demos`).
    pub fn to_set(&self) -> tandem_motion::ModelSet {
        let mut extra = serde_json::Map::new();
        if let Ok(d) = serde_json::to_value(&self.demos) {
            extra.insert("demos".into(), d);
        }
        tandem_motion::ModelSet {
            primitives: self
                .models
                .values()
                .map(|m| tandem_motion::NamedModel {
                    name: self.names.name(m.primitive).to_string(),
                    frames: self.names.frames.to_vec(),
                    dt: Some(self.dt),
                    nominal_steps: Some(m.nominal_steps),
                    loglik: m.loglik.is_finite().then_some(m.loglik),
                    em: m.em.clone(),
                    converged: m.converged,
                    model: tandem_motion::Model::TpHsmm(m.tp.clone()),
                })
                .collect(),
            provenance: tandem_motion::Provenance {
                learner: TEACHER_LEARNER.into(),
                hash: Some(self.hash.clone()),
            },
            extra,
        }
    }

    /// Writes the model file atomically (temporary file in the same directory, then rename).
    pub fn save(&self, path: &Path) -> Result<(), SkillError> {
        let werr = |source| SkillError::Write {
            path: path.to_path_buf(),
            source,
        };
        let text = self
            .to_set()
            .to_json(path)
            .map_err(|e| werr(std::io::Error::other(e.to_string())))?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(werr)?;
        }
        tandem_motion::io::write_atomic(path, text.as_bytes()).map_err(|e| match e {
            tandem_motion::MotionError::Io { err, .. } => werr(err),
            other => werr(std::io::Error::other(other.to_string())),
        })
    }

    /// The task's name of a role's primitive.
    pub fn name(&self, p: Primitive) -> &str {
        self.names.name(p)
    }

    /// The LQT / demonstration time step, seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The model of a primitive.
    pub fn model(&self, p: Primitive) -> Result<&SkillModel, SkillError> {
        self.models
            .get(&p)
            .ok_or_else(|| SkillError::Missing(self.names.name(p).to_string()))
    }

    /// The per-state targets (product Gaussians over the frames, as tracker targets) for `frames`
    /// at duration factor `factor` ([`TpHsmm::reproduce_full_at`]; see the module doc). Fails on
    /// a factor that is not finite and positive.
    pub fn targets_at(
        &self,
        p: Primitive,
        frames: &[FramePose; N_FRAMES],
        factor: f64,
    ) -> Result<Vec<PoseTarget>, SkillError> {
        let m = self.model(p)?;
        let err = motion_err(self.names.name(p));
        let gs =
            m.tp.reproduce_full_at(&tp_frames(frames).map_err(&err)?, factor)
                .map_err(&err)?;
        let mut out = Vec::with_capacity(gs.len());
        for g in &gs {
            let mu = g.mu();
            let lam9 = g.lambda();
            // Reorder [p, v, e] -> the tracker's [p, e, v, w].
            let map = [0usize, 1, 2, 6, 7, 8, 3, 4, 5];
            let mut lambda = SMatrix::<f64, 12, 12>::zeros();
            for r in 0..BLOCK {
                for c in 0..BLOCK {
                    lambda[(map[r], map[c])] = lam9[(r, c)];
                }
            }
            out.push(PoseTarget {
                position: nalgebra::Vector3::new(mu[0], mu[1], mu[2]),
                orientation: UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
                    mu[6], mu[7], mu[8], mu[9],
                )),
                velocity: nalgebra::Vector3::new(mu[3], mu[4], mu[5]),
                angular_velocity: nalgebra::Vector3::zeros(),
                lambda,
            });
        }
        Ok(out)
    }

    /// The log-likelihood of a tracked end-effector path under the primitive's HSMM, seen from
    /// `frames` (the samples `[x; v; q]` at the library's `dt`, as the demonstrations), with
    /// durations scaled by `factor`: the forward variable with observations
    /// ([`tandem_motion::Hsmm::loglik_obs`]; Yu 2010 §3.1), nats over the whole path.
    pub fn path_loglik(
        &self,
        p: Primitive,
        frames: &[FramePose; N_FRAMES],
        factor: f64,
        rows: &[Vec<f64>],
    ) -> Result<f64, SkillError> {
        let m = self.model(p)?;
        let err = motion_err(self.names.name(p));
        let demo = TpDemo {
            demo: tandem_motion::Demo::from_rows(rows).map_err(&err)?,
            frames: vec![tp_frames(frames).map_err(&err)?],
        };
        let local = m.tp.local_demo(&demo).map_err(&err)?;
        m.tp.hsmm.loglik_obs(&local, factor).map_err(&err)
    }

    /// The state sequence at duration factor `factor` (durations scaled, Hsmm::state_sequence) for
    /// the nominal length scaled by `factor`.
    pub fn sequence(&self, p: Primitive, factor: f64) -> Result<Vec<usize>, SkillError> {
        let m = self.model(p)?;
        let horizon = ((m.nominal_steps as f64) * factor).round().max(2.0) as usize;
        m.tp.state_sequence(horizon, factor)
            .map_err(motion_err(self.names.name(p)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A set whose frames come in another order than base, foot, shoe is refused by name (it
    /// would be reproduced with its frames swapped); `base_link` for the base is taken.
    #[test]
    fn a_set_with_its_frames_in_another_order_is_refused() {
        let opts = LibraryOptions {
            cache: false,
            max_iter: 5,
            ..LibraryOptions::default()
        };
        let set = PrimitiveLibrary::learn(&opts).unwrap().to_set();
        let path = Path::new("set.json");
        let with_frames = |frames: [&str; 3]| {
            let mut s = set.clone();
            for m in &mut s.primitives {
                m.frames = frames.iter().map(|f| f.to_string()).collect();
            }
            s
        };
        assert!(
            PrimitiveLibrary::from_set(
                &with_frames(["base_link", "foot", "shoe"]),
                path,
                &opts.names
            )
            .is_ok()
        );
        for bad in [["foot", "base", "shoe"], ["base", "shoe", "foot"]] {
            match PrimitiveLibrary::from_set(&with_frames(bad), path, &opts.names) {
                Err(SkillError::Unusable { msg, .. }) => {
                    assert!(msg.contains("in the order base, foot, shoe"), "{msg}")
                }
                Err(e) => panic!("{bad:?}: {e}"),
                Ok(_) => panic!("{bad:?}: taken with its frames swapped"),
            }
        }
    }

    /// Held-out scenes: the last state's product Gaussian lands on the demonstrated end point.
    #[test]
    fn reproduction_reaches_held_out_end_points() {
        let opts = LibraryOptions {
            cache: false,
            max_iter: 40,
            ..LibraryOptions::default()
        };
        let lib = PrimitiveLibrary::learn(&opts).unwrap();
        let teacher = Teacher::new(
            opts.teacher,
            GarmentGeometry::default(),
            tandem_sim::world::home_pose(),
        )
        .unwrap();
        let mut rng = rand::rngs::SmallRng::seed_from_u64(99);
        for p in Primitive::ALL {
            let mut errs = Vec::new();
            for _ in 0..4 {
                let scene = opts.teacher.ranges.sample(&mut rng);
                let d = teacher.demonstrate(p, &scene, &mut rng).unwrap();
                let t = lib.targets_at(p, &d.frames[0], 1.0).unwrap();
                let seq = lib.sequence(p, 1.0).unwrap();
                let last = &t[*seq.last().unwrap()];
                let end = d.pos.last().unwrap();
                errs.push((last.position - end).norm());
            }
            eprintln!("{}: end-point errors {:?}", p.name(), errs);
            // The contact primitives must land within the grasp / insertion tolerances (2 cm,
            // 1.2 cm); the free-space ones (release, retreat) end where the noisy demos did.
            if matches!(
                p,
                Primitive::Grasp | Primitive::Approach | Primitive::Insert
            ) {
                assert!(errs.iter().all(|&e| e < 0.01), "{}: {errs:?}", p.name());
            } else {
                assert!(errs.iter().all(|&e| e < 0.08), "{}: {errs:?}", p.name());
            }
        }
    }
}
