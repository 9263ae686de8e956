//! Task-parameterized HSMMs (Calinon 2016; Pignat & Calinon 2017): demonstrations observed from P
//! task frames, EM over the frames jointly, reproduction for new frames by a product of the
//! frames' Gaussians mapped to the world.
//!
//! A frame j at step t is `{A_tj, b_tj, Q_tj}`: `A` (n x n, any invertible matrix: rotation,
//! scaling, shear), origin `b` (n, world units, e.g. metres) and an optional orientation `Q` (unit
//! quaternion). A world sample `y = [x; ẋ; q]` is seen in frame j as
//! `T_tj(y) = [A⁻¹ (x − b); A⁻¹ ẋ; Q⁻¹ ⊗ q]` (Calinon 2016 eq. 4, with orientations as in
//! Pignat & Calinon 2017). Each state k has one Gaussian per frame, `N(μ_k^j, Σ_k^j)`, and the
//! likelihood of a sample is the product over frames `Π_j N(T_tj(y) | μ_k^j, Σ_k^j)` (eq. 7):
//! EM runs on the stacked local features with block-diagonal covariances (one block per frame).
//! [`FrameCoupling::Joint`] instead lets the covariance couple the frames (full covariance over
//! the stacked features, as pbdlib-python's `reach_target` example does).
//! Reproduction (eq. 5): `N(ξ̂_k, Σ̂_k) ∝ Π_j N(A_j μ_k^j + b_j, A_j Σ_k^j A_jᵀ)`.
//! [`TpHsmm::reproduce_full_at`] adds the speed: durations scaled by a factor `f` go with
//! velocity means scaled by `1 / f` and velocity covariances by `1 / f²` (same path, slower).
//!
//! Orientations seen in a frame are kept sign-continuous along each demonstration (`q` and `−q`
//! are the same rotation; each local quaternion is put in the hemisphere of the previous sample's),
//! so the stacked data and the learned means never jump between hemispheres.
//! [`TpDemo::with_end_dwell`] appends a rest at the end pose, so that the last state encodes the
//! end point itself rather than the mean of the last stretch of motion.
//!
//! [`TpGaussian`] is a single task-parameterized Gaussian (a one-component TP-GMM) reproduced by
//! the same product; [`TpGaussian::fit_end_points`] fits it to the demonstrations' final samples,
//! an end-point model for a tracker's terminal cost when the demonstrations do not rest at their
//! end.

use crate::demo::{Demo, PackedDemos};
use crate::error::{MotionError, Result};
use crate::gaussian::Gaussian;
use crate::hmm::{CovarianceStructure, EmReport, weighted_stats};
use crate::hsmm::{Hsmm, HsmmOptions};
use crate::layout::{Layout, ManifoldGaussian, Segment, unit};
use nalgebra::{DMatrix, DVector, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// A task frame: linear part `a` (n x n, invertible), origin `b` (n, world units) and an optional
/// orientation `q` (applied to quaternion features; identity when `None`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Linear part A (its columns are the frame's axes in world coordinates when A is a rotation).
    #[serde(rename = "A", with = "crate::serde_rows::matrix")]
    pub a: DMatrix<f64>,
    /// Origin b in world coordinates.
    #[serde(with = "crate::serde_rows::vector")]
    pub b: DVector<f64>,
    /// Orientation Q of the frame (for orientation features), `[w, x, y, z]`.
    #[serde(default, with = "crate::serde_rows::opt_quat")]
    pub q: Option<UnitQuaternion<f64>>,
}

impl Frame {
    /// A frame from `A` and `b`; checks shapes, finiteness and invertibility.
    pub fn new(a: DMatrix<f64>, b: DVector<f64>) -> Result<Frame> {
        let f = Frame { a, b, q: None };
        f.check(0, 0)?;
        Ok(f)
    }

    /// A frame with an orientation `q`; if `a` is `None`, A is the rotation matrix of `q` (3-D).
    pub fn with_orientation(
        a: Option<DMatrix<f64>>,
        b: DVector<f64>,
        q: UnitQuaternion<f64>,
    ) -> Result<Frame> {
        let a = a.unwrap_or_else(|| {
            let r = q.to_rotation_matrix();
            DMatrix::from_fn(3, 3, |i, j| r[(i, j)])
        });
        let f = Frame { a, b, q: Some(q) };
        f.check(0, 0)?;
        Ok(f)
    }

    /// The identity frame of dimension n (A = I, b = 0).
    pub fn identity(n: usize) -> Frame {
        Frame {
            a: DMatrix::identity(n, n),
            b: DVector::zeros(n),
            q: None,
        }
    }

    /// A planar frame rotated by `angle` (radians) with origin `b`.
    pub fn planar(angle: f64, b: [f64; 2]) -> Frame {
        let (s, c) = angle.sin_cos();
        Frame {
            a: DMatrix::from_row_slice(2, 2, &[c, -s, s, c]),
            b: DVector::from_row_slice(&b),
            q: None,
        }
    }

    /// Position dimension n.
    pub fn dim(&self) -> usize {
        self.b.len()
    }

    fn check(&self, frame: usize, step: usize) -> Result<()> {
        let n = self.b.len();
        if n == 0 || self.a.nrows() != n || self.a.ncols() != n {
            return Err(MotionError::DimensionMismatch {
                what: format!("frame {frame} at step {step}: A must be n x n with n = len(b)"),
                expected: n,
                found: if self.a.nrows() != n {
                    self.a.nrows()
                } else {
                    self.a.ncols()
                },
            });
        }
        if self.a.iter().chain(self.b.iter()).any(|v| !v.is_finite()) {
            return Err(MotionError::NonFiniteParameter {
                what: format!("frame {frame} at step {step}"),
            });
        }
        let scale = self.a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let det = self.a.determinant();
        if !(scale > 0.0) || det.abs() <= 1e-12 * scale.powi(n as i32) {
            return Err(MotionError::SingularFrame { frame, step });
        }
        Ok(())
    }

    fn inverse(&self, frame: usize, step: usize) -> Result<DMatrix<f64>> {
        self.check(frame, step)?;
        self.a
            .clone()
            .try_inverse()
            .ok_or(MotionError::SingularFrame { frame, step })
    }
}

/// One block of the world feature vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Feature {
    /// A position x (n numbers, world units): seen as A⁻¹ (x − b).
    Position,
    /// A velocity ẋ (n numbers, world units per second): seen as A⁻¹ ẋ.
    Velocity,
    /// An orientation q (4 numbers `[w, x, y, z]`): seen as Q⁻¹ ⊗ q.
    Orientation,
}

/// The world feature vector: `pos_dim` (n) and the ordered blocks.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Features {
    /// Dimension n of positions and velocities (2 or 3).
    pub pos_dim: usize,
    /// Blocks in column order.
    pub blocks: Vec<Feature>,
}

impl Features {
    /// Position and velocity (2n columns), the usual choice.
    pub fn position_velocity(pos_dim: usize) -> Features {
        Features {
            pos_dim,
            blocks: vec![Feature::Position, Feature::Velocity],
        }
    }

    /// Position, velocity and orientation (2n + 4 columns).
    pub fn position_velocity_orientation(pos_dim: usize) -> Features {
        Features {
            pos_dim,
            blocks: vec![Feature::Position, Feature::Velocity, Feature::Orientation],
        }
    }

    /// Number of world columns.
    pub fn world_dim(&self) -> usize {
        self.blocks
            .iter()
            .map(|b| {
                if *b == Feature::Orientation {
                    4
                } else {
                    self.pos_dim
                }
            })
            .sum()
    }

    /// The layout of one frame's local features (and of the world features).
    pub fn layout(&self) -> Result<Layout> {
        Layout::new(
            self.blocks
                .iter()
                .map(|b| {
                    if *b == Feature::Orientation {
                        Segment::Quaternion
                    } else {
                        Segment::Euclid(self.pos_dim)
                    }
                })
                .collect(),
        )
    }

    fn validate(&self) -> Result<()> {
        if self.blocks.is_empty() {
            return Err(MotionError::InvalidArgument("no features".into()));
        }
        if self.pos_dim == 0 && self.blocks.iter().any(|b| *b != Feature::Orientation) {
            return Err(MotionError::InvalidArgument("pos_dim must be >= 1".into()));
        }
        Ok(())
    }
}

/// A demonstration with its frames: `demo` holds world features (see [`Features`]), `frames[t][j]`
/// frame j at step t. `frames` may have one entry (frames constant over the demo) or one per step.
#[derive(Clone, Debug, PartialEq)]
pub struct TpDemo {
    /// World samples.
    pub demo: Demo,
    /// Frames per step (or one set for the whole demo).
    pub frames: Vec<Vec<Frame>>,
}

impl TpDemo {
    /// A demonstration whose frames do not move.
    pub fn with_constant_frames(demo: Demo, frames: Vec<Frame>) -> TpDemo {
        TpDemo {
            demo,
            frames: vec![frames],
        }
    }

    /// The demonstration followed by `n` samples of rest at its end pose: the last sample
    /// repeated with its [`Feature::Velocity`] blocks set to zero (positions and orientations
    /// held), the last frames held. An HSMM learned on such demonstrations has a final state
    /// centred on the end point (a grasp or insertion pose) with a near-zero velocity, instead of
    /// the average of the last stretch of motion; its duration model then includes the rest of
    /// `n` steps. Fails if the demo's columns do not match `features` or the demo is empty.
    pub fn with_end_dwell(&self, features: &Features, n: usize) -> Result<TpDemo> {
        features.validate()?;
        let wd = features.world_dim();
        if self.demo.dim() != wd {
            return Err(MotionError::DimensionMismatch {
                what: "demo columns vs features (end dwell)".into(),
                expected: wd,
                found: self.demo.dim(),
            });
        }
        let t_len = self.demo.len();
        if t_len == 0 {
            return Err(MotionError::NoData(
                "empty demonstration (end dwell)".into(),
            ));
        }
        if self.frames.is_empty() || (self.frames.len() != 1 && self.frames.len() != t_len) {
            return Err(MotionError::DimensionMismatch {
                what: "frame steps (1 or one per sample) (end dwell)".into(),
                expected: t_len,
                found: self.frames.len(),
            });
        }
        let mut rest = self.demo.sample(t_len - 1).to_vec();
        let mut a = 0;
        for b in &features.blocks {
            match b {
                Feature::Position => a += features.pos_dim,
                Feature::Velocity => {
                    rest[a..a + features.pos_dim].fill(0.0);
                    a += features.pos_dim;
                }
                Feature::Orientation => a += 4,
            }
        }
        let mut data = Vec::with_capacity((t_len + n) * wd);
        for t in 0..t_len {
            data.extend_from_slice(self.demo.sample(t));
        }
        for _ in 0..n {
            data.extend_from_slice(&rest);
        }
        let mut frames = self.frames.clone();
        if frames.len() != 1 {
            let last = frames[frames.len() - 1].clone();
            frames.extend(std::iter::repeat_n(last, n));
        }
        Ok(TpDemo {
            demo: Demo::from_flat(wd, data)?,
            frames,
        })
    }

    fn frames_at(&self, t: usize) -> &[Frame] {
        if self.frames.len() == 1 {
            &self.frames[0]
        } else {
            &self.frames[t]
        }
    }
}

/// How the frames' Gaussians of a state relate during EM.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameCoupling {
    /// Independent per-frame Gaussians; likelihood = product over frames (Calinon 2016 eq. 7).
    #[default]
    Independent,
    /// As `Independent`, and within each frame the feature blocks (position, velocity,
    /// orientation) are independent too: fewer parameters, for very few demonstrations.
    IndependentFeatures,
    /// One full covariance over all frames' stacked features (pbdlib's reach_target example).
    Joint,
}

/// Options of [`TpHsmm::fit`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// World feature layout.
    pub features: Features,
    /// HSMM options (states, initialisation, regularisation, durations).
    pub hsmm: HsmmOptions,
    /// Frame coupling in EM.
    pub coupling: FrameCoupling,
}

impl FitOptions {
    /// Defaults (k-bins, regularisation 1e-4, Gaussian durations, independent frames) for
    /// `n_states` states.
    pub fn new(features: Features, n_states: usize) -> FitOptions {
        let mut hsmm = HsmmOptions::default();
        hsmm.em.n_states = n_states;
        FitOptions {
            features,
            hsmm,
            coupling: FrameCoupling::Independent,
        }
    }
}

/// A task-parameterized HSMM: an [`Hsmm`] over the stacked local features of `n_frames` frames.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TpHsmm {
    /// World feature layout.
    pub features: Features,
    /// Number of frames P.
    pub n_frames: usize,
    /// Frame coupling used in EM.
    pub coupling: FrameCoupling,
    /// The HSMM on stacked local features `[T_1(y); …; T_P(y)]`.
    pub hsmm: Hsmm,
}

/// What a reproduction gives the controller: the per-state world Gaussians for the frames given,
/// and the state at each step of the horizon.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Reproduction {
    /// Per-state product Gaussians in world coordinates (Euclidean features: positions and
    /// velocities; orientations are in [`Reproduction::full`]).
    pub gaussians: Vec<Gaussian>,
    /// Per-state product Gaussians including orientation blocks (mean quaternion, tangent covariance).
    pub full: Vec<ManifoldGaussian>,
    /// Most likely state at each step (durations-only forward variable).
    pub state_seq: Vec<usize>,
    /// The duration factor used (see [`crate::Speed`]).
    pub speed_factor: f64,
}

impl Reproduction {
    /// The target Gaussian of each step: `gaussians[state_seq[t]]`.
    pub fn per_step(&self) -> Vec<&Gaussian> {
        self.state_seq.iter().map(|&s| &self.gaussians[s]).collect()
    }
}

/// Maps one world sample into every frame (stacked), writing into `out`. `prev[j * n_blocks + i]`
/// is the previous sample's local quaternion of frame j, block i (`None` at a demo's start): each
/// local quaternion is put in its hemisphere (sign continuity along the demo), then stored there.
fn to_local(
    features: &Features,
    y: &[f64],
    frames: &[Frame],
    inv: &[DMatrix<f64>],
    prev: &mut [Option<UnitQuaternion<f64>>],
    out: &mut Vec<f64>,
) -> Result<()> {
    let n = features.pos_dim;
    let nb = features.blocks.len();
    for (j, f) in frames.iter().enumerate() {
        let mut a = 0;
        for (i, b) in features.blocks.iter().enumerate() {
            match b {
                Feature::Position | Feature::Velocity => {
                    let x = &y[a..a + n];
                    for r in 0..n {
                        let mut s = 0.0;
                        for c in 0..n {
                            let v = if *b == Feature::Position {
                                x[c] - f.b[c]
                            } else {
                                x[c]
                            };
                            s += inv[j][(r, c)] * v;
                        }
                        out.push(s);
                    }
                    a += n;
                }
                Feature::Orientation => {
                    let q = crate::quaternion::quat_from_wxyz(&y[a..a + 4])?;
                    let l = match &f.q {
                        Some(fq) => fq.inverse() * q,
                        None => q,
                    };
                    let slot = &mut prev[j * nb + i];
                    let l = match slot {
                        Some(p) => crate::quaternion::align_hemisphere(p, &l),
                        None => l,
                    };
                    *slot = Some(l);
                    out.extend_from_slice(&[l.w, l.i, l.j, l.k]);
                    a += 4;
                }
            }
        }
    }
    Ok(())
}

impl TpHsmm {
    /// Learns a TP-HSMM from demonstrations (EM on the stacked local features, then durations).
    pub fn fit(demos: &[TpDemo], opts: &FitOptions) -> Result<TpHsmm> {
        Ok(Self::fit_with_progress(demos, opts, &mut |_, _| {})?.0)
    }

    /// As [`TpHsmm::fit`], reporting `(iteration, mean log-likelihood per demo)` after each EM
    /// iteration, and returning the EM report.
    pub fn fit_with_progress(
        demos: &[TpDemo],
        opts: &FitOptions,
        progress: &mut dyn FnMut(usize, f64),
    ) -> Result<(TpHsmm, EmReport)> {
        opts.features.validate()?;
        let n_frames = count_frames(demos)?;
        let local = demos
            .iter()
            .enumerate()
            .map(|(i, d)| local_demo(&opts.features, n_frames, d, i))
            .collect::<Result<Vec<_>>>()?;
        let layout = stacked_layout(&opts.features, n_frames)?;
        let mut hopts = opts.hsmm.clone();
        hopts.em.covariance = coupling_structure(
            &opts.features,
            n_frames,
            opts.coupling,
            &opts.hsmm.em.covariance,
        )?;
        let (hsmm, report) = Hsmm::fit_with_progress(&local, &layout, &hopts, progress)?;
        Ok((
            TpHsmm {
                features: opts.features.clone(),
                n_frames,
                coupling: opts.coupling,
                hsmm,
            },
            report,
        ))
    }

    /// The demo's samples seen from every frame, stacked (the data EM runs on).
    pub fn local_demo(&self, d: &TpDemo) -> Result<Demo> {
        local_demo(&self.features, self.n_frames, d, 0)
    }

    /// Log-likelihood of each demonstration under the model (nats).
    pub fn loglik_per_demo(&self, demos: &[TpDemo]) -> Result<Vec<f64>> {
        let local = demos
            .iter()
            .enumerate()
            .map(|(i, d)| local_demo(&self.features, self.n_frames, d, i))
            .collect::<Result<Vec<_>>>()?;
        self.hsmm.hmm.loglik_per_demo(&local)
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.hsmm.n_states()
    }

    /// Per-state world Gaussians for `frames` (one per frame, in training order), with the
    /// orientation blocks if the features have any: for each state, each frame's local Gaussian is
    /// mapped to the world (`A μ + b`, `A Σ Aᵀ`; `Q ⊗ q̄`, `R(Q) Σ R(Q)ᵀ`) and the P Gaussians
    /// are multiplied (Calinon 2016 eq. 5; [`ManifoldGaussian::product`]).
    pub fn reproduce_full(&self, frames: &[Frame]) -> Result<Vec<ManifoldGaussian>> {
        check_frames(&self.features, self.n_frames, frames)?;
        let hmm = &self.hsmm.hmm;
        check_stacked_layout(&self.features, self.n_frames, &hmm.layout)?;
        hmm.validate()?;
        (0..self.n_states())
            .map(|k| frames_product(&self.features, frames, &hmm.mu[k], &hmm.sigma[k]))
            .collect()
    }

    /// Per-state world Gaussians for `frames` at duration factor `speed_factor` (durations ×
    /// factor, see [`crate::Speed`]): those of [`TpHsmm::reproduce_full`] with the velocity means
    /// divided by the factor and the velocity covariances by its square, so that a motion whose
    /// states last `f` times longer moves `1 / f` times as fast along the same path. The velocity
    /// scaling `S = diag(I, I/f, I)` is linear and the same for every frame, so applying it after
    /// the product equals applying it to each frame's Gaussian before (`Π_j N(Sμ_j, SΣ_jSᵀ) =
    /// N(Sμ, SΣSᵀ)`). At factor 1 the Gaussians are exactly those of `reproduce_full`. Fails on a
    /// factor that is not finite and positive.
    pub fn reproduce_full_at(
        &self,
        frames: &[Frame],
        speed_factor: f64,
    ) -> Result<Vec<ManifoldGaussian>> {
        check_speed_factor(speed_factor)?;
        self.reproduce_full(frames)?
            .iter()
            .map(|g| scale_velocities(&self.features, g, 1.0 / speed_factor))
            .collect()
    }

    /// Per-state world Gaussians of the Euclidean features (positions, velocities) for `frames`
    /// (see [`TpHsmm::reproduce_full`]; orientation blocks, if any, are marginalised out).
    pub fn reproduce(&self, frames: &[Frame]) -> Result<Vec<Gaussian>> {
        self.reproduce_full(frames)?
            .iter()
            .map(|g| g.euclidean_marginal())
            .collect()
    }

    /// Reproduction for `frames` over `horizon` steps at `speed_factor` (durations × factor): the
    /// per-state world Gaussians and the state sequence. For consistency with the scaled durations,
    /// velocity means are divided by the factor and velocity covariances by its square (a motion
    /// that takes 1.5 times longer moves 1.5 times slower along the same path;
    /// [`TpHsmm::reproduce_full_at`]); at factor 1 the Gaussians are those of
    /// [`TpHsmm::reproduce_full`].
    pub fn reproduce_for(
        &self,
        frames: &[Frame],
        horizon: usize,
        speed_factor: f64,
    ) -> Result<Reproduction> {
        let full = self.reproduce_full_at(frames, speed_factor)?;
        let gaussians = full
            .iter()
            .map(|g| g.euclidean_marginal())
            .collect::<Result<Vec<_>>>()?;
        let state_seq = self.hsmm.state_sequence(horizon, speed_factor)?;
        Ok(Reproduction {
            gaussians,
            full,
            state_seq,
            speed_factor,
        })
    }

    /// Per-step targets for frames that move: step t uses `frames[t]` (or `frames[0]` for every
    /// step if only one set is given) and state `state_seq[t]`; the product is recomputed only when
    /// a step's frames differ from the previous step's. Returns one world Gaussian (Euclidean
    /// features) per step.
    pub fn reproduce_steps(
        &self,
        frames: &[Vec<Frame>],
        state_seq: &[usize],
    ) -> Result<Vec<Gaussian>> {
        if frames.is_empty() || (frames.len() != 1 && frames.len() != state_seq.len()) {
            return Err(MotionError::DimensionMismatch {
                what: "frame steps (1 or one per step)".into(),
                expected: state_seq.len(),
                found: frames.len(),
            });
        }
        if let Some(&bad) = state_seq.iter().find(|&&s| s >= self.n_states()) {
            return Err(MotionError::InvalidArgument(format!(
                "state {bad} in sequence, model has {}",
                self.n_states()
            )));
        }
        let mut out = Vec::with_capacity(state_seq.len());
        let mut cache: Option<(usize, Vec<Gaussian>)> = None;
        for (t, &s) in state_seq.iter().enumerate() {
            let idx = if frames.len() == 1 { 0 } else { t };
            let fresh = match &cache {
                Some((i, _)) => frames[*i] != frames[idx],
                None => true,
            };
            if fresh {
                cache = Some((idx, self.reproduce(&frames[idx])?));
            }
            if let Some((_, g)) = &cache {
                out.push(g[s].clone());
            }
        }
        Ok(out)
    }

    /// The state at each of `horizon` steps with durations scaled by `speed_factor`.
    pub fn state_sequence(&self, horizon: usize, speed_factor: f64) -> Result<Vec<usize>> {
        self.hsmm.state_sequence(horizon, speed_factor)
    }
}

/// A task-parameterized Gaussian: one Gaussian over the stacked local features of `n_frames`
/// frames (a one-component TP-GMM, Calinon 2016 §3), reproduced for new frames by the product of
/// the frames' Gaussians mapped to the world (eq. 5), exactly as a [`TpHsmm`] state is.
///
/// [`TpGaussian::fit_end_points`] fits it to the demonstrations' final samples: an end-point
/// model, equivalent to a terminal HSMM state fitted to the last sample of each demonstration.
/// Used as the terminal cost of a tracker (e.g. LQT `Q_{T-1} = w Σ̂_end⁻¹`) it makes the
/// reproduction end where the demonstrations ended relative to the frames, which a static HSMM
/// state cannot when the demonstrations move through their end point (the last state's mean then
/// lies before it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TpGaussian {
    /// World feature layout.
    pub features: Features,
    /// Number of frames P.
    pub n_frames: usize,
    /// Frame coupling of the covariance (as in [`TpHsmm`]).
    pub coupling: FrameCoupling,
    /// Mean of the stacked local features `[T_1(y); …; T_P(y)]` (ambient coordinates; unit
    /// quaternions for orientation blocks).
    #[serde(with = "crate::serde_rows::vector")]
    pub mu: DVector<f64>,
    /// Covariance over the stacked local tangent coordinates (orientation blocks in radians²),
    /// including the regularisation.
    #[serde(with = "crate::serde_rows::matrix")]
    pub sigma: DMatrix<f64>,
    /// Number of samples it was fitted to.
    pub n_samples: usize,
}

impl TpGaussian {
    /// Fits the final sample of every demonstration, seen from its final frames: the mean
    /// (Karcher mean for orientations) and the covariance `Σ = 1/N Σ_n (X_n − μ)(X_n − μ)ᵀ +
    /// reg I` of the stacked local features (divisor N, maximum likelihood), with the cross terms
    /// that `coupling` forbids set to zero (as in [`TpHsmm::fit`]; for a model's terminal cost
    /// pass its `features` and `coupling`). Fails on no demonstrations, mismatched demos or
    /// frames, non-finite samples, or a `reg` that is not finite and >= 0.
    pub fn fit_end_points(
        demos: &[TpDemo],
        features: &Features,
        coupling: FrameCoupling,
        reg: f64,
    ) -> Result<TpGaussian> {
        features.validate()?;
        if !(reg.is_finite() && reg >= 0.0) {
            return Err(MotionError::InvalidArgument(format!(
                "end-point regularisation {reg} must be finite and >= 0"
            )));
        }
        let n_frames = count_frames(demos)?;
        let layout = stacked_layout(features, n_frames)?;
        let da = layout.ambient_dim();
        let mut ends = Vec::with_capacity(demos.len() * da);
        for (i, d) in demos.iter().enumerate() {
            let local = local_demo(features, n_frames, d, i)?;
            if local.is_empty() {
                return Err(MotionError::NoData(format!("demo {i} has no samples")));
            }
            ends.extend_from_slice(local.sample(local.len() - 1));
        }
        let packed = PackedDemos::new(&[Demo::from_flat(da, ends)?], &layout)?;
        let n = packed.n_samples();
        let structure =
            coupling_structure(features, n_frames, coupling, &CovarianceStructure::Full)?;
        let dt = layout.tangent_dim();
        let (mut mu, mut sigma) = weighted_stats(
            &packed,
            &vec![1.0; n],
            1,
            &[DVector::from_column_slice(packed.sample(0))],
            &[DMatrix::identity(dt, dt)],
            reg,
            &structure,
            &mut vec![0.0; dt],
            &mut vec![0.0; dt * dt],
        )?;
        match (mu.pop(), sigma.pop()) {
            (Some(mu), Some(sigma)) => Ok(TpGaussian {
                features: features.clone(),
                n_frames,
                coupling,
                mu,
                sigma,
                n_samples: n,
            }),
            _ => Err(MotionError::NoData("no end points".into())),
        }
    }

    /// The world Gaussian for `frames` (one per frame, in training order), with orientation
    /// blocks if the features have any: each frame's block mapped to the world (`A μ + b`,
    /// `A Σ Aᵀ`; `Q ⊗ q̄`, `R(Q) Σ R(Q)ᵀ`) and the P Gaussians multiplied (Calinon 2016 eq. 5).
    pub fn reproduce_full(&self, frames: &[Frame]) -> Result<ManifoldGaussian> {
        check_frames(&self.features, self.n_frames, frames)?;
        let layout = stacked_layout(&self.features, self.n_frames)?;
        if self.mu.len() != layout.ambient_dim()
            || self.sigma.nrows() != layout.tangent_dim()
            || self.sigma.ncols() != layout.tangent_dim()
        {
            return Err(MotionError::DimensionMismatch {
                what: "TP Gaussian mean/covariance vs features x frames".into(),
                expected: layout.ambient_dim(),
                found: self.mu.len(),
            });
        }
        if self
            .mu
            .iter()
            .chain(self.sigma.iter())
            .any(|v| !v.is_finite())
        {
            return Err(MotionError::NonFiniteParameter {
                what: "TP Gaussian".into(),
            });
        }
        frames_product(&self.features, frames, &self.mu, &self.sigma)
    }

    /// As [`TpGaussian::reproduce_full`] with the velocity blocks scaled for duration factor
    /// `speed_factor` (mean / f, covariance / f², as [`TpHsmm::reproduce_full_at`]).
    pub fn reproduce_full_at(
        &self,
        frames: &[Frame],
        speed_factor: f64,
    ) -> Result<ManifoldGaussian> {
        check_speed_factor(speed_factor)?;
        scale_velocities(
            &self.features,
            &self.reproduce_full(frames)?,
            1.0 / speed_factor,
        )
    }

    /// The world Gaussian of the Euclidean features (positions, velocities) for `frames`
    /// (orientation blocks, if any, marginalised out).
    pub fn reproduce(&self, frames: &[Frame]) -> Result<Gaussian> {
        self.reproduce_full(frames)?.euclidean_marginal()
    }
}

/// The number of frames of the first demonstration (the model's P).
fn count_frames(demos: &[TpDemo]) -> Result<usize> {
    let n_frames = demos
        .first()
        .and_then(|d| d.frames.first())
        .map(|f| f.len())
        .ok_or_else(|| {
            MotionError::NoData("no demonstrations (or a demo without frames)".into())
        })?;
    if n_frames == 0 {
        return Err(MotionError::InvalidArgument("demo 0 has no frame".into()));
    }
    Ok(n_frames)
}

/// The covariance structure over the stacked local tangent features for `coupling`: one block
/// per frame ([`FrameCoupling::Independent`]), one per feature and frame
/// ([`FrameCoupling::IndependentFeatures`]), or `joint` ([`FrameCoupling::Joint`]).
fn coupling_structure(
    features: &Features,
    n_frames: usize,
    coupling: FrameCoupling,
    joint: &CovarianceStructure,
) -> Result<CovarianceStructure> {
    Ok(match coupling {
        FrameCoupling::Independent => {
            let block = features.layout()?.tangent_dim();
            CovarianceStructure::BlockDiagonal(vec![block; n_frames])
        }
        FrameCoupling::IndependentFeatures => {
            let n = features.pos_dim;
            let per_frame: Vec<usize> = features
                .blocks
                .iter()
                .map(|b| if *b == Feature::Orientation { 3 } else { n })
                .collect();
            CovarianceStructure::BlockDiagonal(
                (0..n_frames).flat_map(|_| per_frame.clone()).collect(),
            )
        }
        FrameCoupling::Joint => joint.clone(),
    })
}

fn check_speed_factor(speed_factor: f64) -> Result<()> {
    if !(speed_factor.is_finite() && speed_factor > 0.0) {
        return Err(MotionError::InvalidArgument(format!(
            "speed factor {speed_factor} must be finite and > 0"
        )));
    }
    Ok(())
}

/// Checks the number, validity and dimension of the frames given for reproduction.
fn check_frames(features: &Features, n_frames: usize, frames: &[Frame]) -> Result<()> {
    if frames.len() != n_frames {
        return Err(MotionError::DimensionMismatch {
            what: "number of frames".into(),
            expected: n_frames,
            found: frames.len(),
        });
    }
    for (j, f) in frames.iter().enumerate() {
        f.check(j, 0)?;
        if f.dim() != features.pos_dim {
            return Err(MotionError::DimensionMismatch {
                what: format!("frame {j} dimension"),
                expected: features.pos_dim,
                found: f.dim(),
            });
        }
    }
    Ok(())
}

/// Checks that `layout` is the stacked layout of `features` over `n_frames` frames.
fn check_stacked_layout(features: &Features, n_frames: usize, layout: &Layout) -> Result<()> {
    let local = features.layout()?;
    if layout.ambient_dim() != local.ambient_dim() * n_frames
        || layout.tangent_dim() != local.tangent_dim() * n_frames
    {
        return Err(MotionError::DimensionMismatch {
            what: "TP-HSMM layout vs features x frames".into(),
            expected: local.ambient_dim() * n_frames,
            found: layout.ambient_dim(),
        });
    }
    Ok(())
}

/// The product over frames (Calinon 2016 eq. 5) of the stacked local Gaussian `(mu, sigma)`:
/// frame j's block (ambient rows `j la ..`, tangent block `j lt ..`) mapped to the world, then
/// the P world Gaussians multiplied ([`ManifoldGaussian::product`]). Cross-frame covariance
/// terms (joint coupling) are not used: each frame contributes its marginal.
fn frames_product(
    features: &Features,
    frames: &[Frame],
    mu: &DVector<f64>,
    sigma: &DMatrix<f64>,
) -> Result<ManifoldGaussian> {
    let local = features.layout()?;
    let (la, lt) = (local.ambient_dim(), local.tangent_dim());
    let world: Vec<ManifoldGaussian> = frames
        .iter()
        .enumerate()
        .map(|(j, f)| {
            let m = mu.rows(j * la, la).into_owned();
            let s = sigma.view((j * lt, j * lt), (lt, lt)).into_owned();
            local_to_world(features, &local, f, &m, &s)
        })
        .collect::<Result<_>>()?;
    ManifoldGaussian::product(&world)
}

/// Multiplies the velocity blocks of a world Gaussian by `c` (mean × c, covariance × c²).
fn scale_velocities(features: &Features, g: &ManifoldGaussian, c: f64) -> Result<ManifoldGaussian> {
    if c == 1.0 {
        return Ok(g.clone());
    }
    let n = features.pos_dim;
    let mut mu = g.mu().clone();
    let mut s = DVector::from_element(g.layout().tangent_dim(), 1.0);
    let (mut a, mut t) = (0, 0);
    for b in &features.blocks {
        match b {
            Feature::Velocity => {
                mu.rows_mut(a, n).scale_mut(c);
                s.rows_mut(t, n).fill(c);
                a += n;
                t += n;
            }
            Feature::Position => {
                a += n;
                t += n;
            }
            Feature::Orientation => {
                a += 4;
                t += 3;
            }
        }
    }
    let sigma = DMatrix::from_fn(s.len(), s.len(), |i, j| g.sigma()[(i, j)] * s[i] * s[j]);
    ManifoldGaussian::new(g.layout().clone(), mu, sigma)
}

/// One frame's local Gaussian in world coordinates: positions `A μ + b`, velocities `A μ`,
/// orientations `Q ⊗ q̄`; covariance `M Σ Mᵀ` with `M = blockdiag(A, A, R(Q))`.
fn local_to_world(
    features: &Features,
    layout: &Layout,
    f: &Frame,
    mu: &DVector<f64>,
    sigma: &DMatrix<f64>,
) -> Result<ManifoldGaussian> {
    let n = features.pos_dim;
    let lt = layout.tangent_dim();
    let mut m = DMatrix::zeros(lt, lt);
    let mut wmu = DVector::zeros(mu.len());
    let (mut a, mut t) = (0, 0);
    for b in &features.blocks {
        match b {
            Feature::Position | Feature::Velocity => {
                m.view_mut((t, t), (n, n)).copy_from(&f.a);
                let x = &f.a * mu.rows(a, n);
                let x = if *b == Feature::Position { x + &f.b } else { x };
                wmu.rows_mut(a, n).copy_from(&x);
                a += n;
                t += n;
            }
            Feature::Orientation => {
                let q = unit(&mu.as_slice()[a..a + 4]);
                let (wq, r) = match &f.q {
                    Some(fq) => (fq * q, fq.to_rotation_matrix().into_inner()),
                    None => (q, nalgebra::Matrix3::identity()),
                };
                m.view_mut((t, t), (3, 3)).copy_from(&r);
                wmu.rows_mut(a, 4)
                    .copy_from_slice(&[wq.w, wq.i, wq.j, wq.k]);
                a += 4;
                t += 3;
            }
        }
    }
    ManifoldGaussian::new(layout.clone(), wmu, &m * sigma * m.transpose())
}

fn stacked_layout(features: &Features, n_frames: usize) -> Result<Layout> {
    let one = features.layout()?;
    Layout::new(
        (0..n_frames)
            .flat_map(|_| one.segments().to_vec())
            .collect(),
    )
}

fn local_demo(features: &Features, n_frames: usize, d: &TpDemo, index: usize) -> Result<Demo> {
    let wd = features.world_dim();
    if d.demo.dim() != wd {
        return Err(MotionError::DimensionMismatch {
            what: format!("demo {index} columns vs features"),
            expected: wd,
            found: d.demo.dim(),
        });
    }
    let t_len = d.demo.len();
    if d.frames.len() != 1 && d.frames.len() != t_len {
        return Err(MotionError::DimensionMismatch {
            what: format!("demo {index} frame steps (1 or one per sample)"),
            expected: t_len,
            found: d.frames.len(),
        });
    }
    let mut out = Vec::with_capacity(t_len * n_frames * features.layout()?.ambient_dim());
    let mut inv: Vec<DMatrix<f64>> = Vec::new();
    let mut prev = vec![None; n_frames * features.blocks.len()];
    for t in 0..t_len {
        let frames = d.frames_at(t);
        if frames.len() != n_frames {
            return Err(MotionError::DimensionMismatch {
                what: format!("demo {index}, step {t}: number of frames"),
                expected: n_frames,
                found: frames.len(),
            });
        }
        if t == 0 || d.frames.len() != 1 {
            inv = frames
                .iter()
                .enumerate()
                .map(|(j, f)| {
                    if f.dim() != features.pos_dim {
                        return Err(MotionError::DimensionMismatch {
                            what: format!("demo {index}, step {t}, frame {j} dimension"),
                            expected: features.pos_dim,
                            found: f.dim(),
                        });
                    }
                    f.inverse(j, t)
                })
                .collect::<Result<_>>()?;
        }
        let y = d.demo.sample(t);
        if let Some((c, &v)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(MotionError::NonFinite {
                demo: index,
                sample: t,
                column: c,
                value: v,
            });
        }
        to_local(features, y, frames, &inv, &mut prev, &mut out)?;
    }
    Demo::from_flat(n_frames * features.layout()?.ambient_dim(), out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quaternion::{exp_identity, log_map, quat_from_wxyz};
    use nalgebra::Vector3;

    /// 2-D reach from the world origin through the goal frame's origin: the demo ends `past`
    /// units beyond the goal along the goal frame's x axis, moving at 1 unit/step.
    fn planar_reach(goal: &Frame, past: f64) -> TpDemo {
        let g = goal.a.column(0).into_owned();
        let end = &goal.b + &g * past;
        let rows: Vec<Vec<f64>> = (0..30)
            .map(|t| {
                let s = t as f64 / 29.0;
                vec![s * end[0], s * end[1], g[0], g[1]]
            })
            .collect();
        TpDemo::with_constant_frames(
            Demo::from_rows(&rows).unwrap(),
            vec![Frame::identity(2), goal.clone()],
        )
    }

    /// `n` goal frames spread over position and angle (seeded).
    fn goals(n: usize, seed: u64) -> Vec<Frame> {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let u = Normal::new(0.0, 1.0).unwrap();
        (0..n)
            .map(|_| {
                Frame::planar(
                    u.sample(&mut rng),
                    [2.0 + u.sample(&mut rng), 1.0 + u.sample(&mut rng)],
                )
            })
            .collect()
    }

    #[test]
    fn end_point_model_is_the_product_of_per_frame_end_statistics() {
        let goals = goals(8, 4);
        let pasts = [0.1, -0.2, 0.15, -0.05, 0.0, 0.12, -0.1, 0.02];
        let demos: Vec<TpDemo> = goals
            .iter()
            .zip(pasts)
            .map(|(g, p)| planar_reach(g, p))
            .collect();
        let features = Features::position_velocity(2);
        let reg = 1e-6;
        let tg =
            TpGaussian::fit_end_points(&demos, &features, FrameCoupling::Independent, reg).unwrap();
        assert_eq!(tg.n_samples, 8);
        assert_eq!(tg.mu.len(), 8);
        // Reference: per frame j, the mean and (1/N) covariance + reg I of the final samples
        // A_j⁻¹ (x − b_j), A_j⁻¹ ẋ, then the product of the world-mapped Gaussians.
        let new_goal = Frame::planar(0.8, [3.0, 0.5]);
        let frames = vec![Frame::identity(2), new_goal.clone()];
        let world: Vec<Gaussian> = (0..2)
            .map(|j| {
                let locals: Vec<DVector<f64>> = demos
                    .iter()
                    .map(|d| {
                        let f = &d.frames[0][j];
                        let ainv = f.a.clone().try_inverse().unwrap();
                        let y = d.demo.sample(d.demo.len() - 1);
                        let x = DVector::from_row_slice(&y[0..2]) - &f.b;
                        let v = DVector::from_row_slice(&y[2..4]);
                        let (lx, lv) = (&ainv * x, &ainv * v);
                        DVector::from_vec(vec![lx[0], lx[1], lv[0], lv[1]])
                    })
                    .collect();
                let n = locals.len() as f64;
                let mu = locals.iter().fold(DVector::zeros(4), |a, e| a + e) / n;
                let sigma = locals.iter().fold(DMatrix::identity(4, 4) * reg, |a, e| {
                    a + (e - &mu) * (e - &mu).transpose() / n
                });
                let f = &frames[j];
                let mut m = DMatrix::zeros(4, 4);
                m.view_mut((0, 0), (2, 2)).copy_from(&f.a);
                m.view_mut((2, 2), (2, 2)).copy_from(&f.a);
                let mut b = DVector::zeros(4);
                b.rows_mut(0, 2).copy_from(&f.b);
                Gaussian::new(mu, sigma).unwrap().transform(&m, &b).unwrap()
            })
            .collect();
        let want = Gaussian::product(&world).unwrap();
        let got = tg.reproduce(&frames).unwrap();
        assert!(
            (got.mu() - want.mu()).norm() < 1e-9,
            "{} vs {}",
            got.mu(),
            want.mu()
        );
        assert!((got.sigma() - want.sigma()).norm() < 1e-9 * want.sigma().norm());
        // Speed: velocities / f, covariance / f².
        let slow = tg.reproduce_full_at(&frames, 1.5).unwrap();
        assert!((slow.mu()[2] * 1.5 - got.mu()[2]).abs() < 1e-12);
        assert!((slow.sigma()[(3, 3)] * 2.25 - got.sigma()[(3, 3)]).abs() < 1e-12);
        // Serde round trip.
        let back: TpGaussian = serde_json::from_str(&serde_json::to_string(&tg).unwrap()).unwrap();
        assert_eq!(back, tg);
        // Independent features: no position-velocity cross terms.
        let tf =
            TpGaussian::fit_end_points(&demos, &features, FrameCoupling::IndependentFeatures, reg)
                .unwrap();
        assert_eq!(tf.sigma[(0, 2)], 0.0);
        assert_ne!(tg.sigma[(0, 2)], 0.0);
        // The end point follows the goal frame: the demos end within 0.2 of its origin along its
        // x axis (mean overshoot 0.005), while in the world frame they spread over units.
        let end = tf.reproduce(&frames).unwrap();
        let miss = (end.mu().rows(0, 2) - &new_goal.b).norm();
        assert!(miss < 0.05, "{miss}: {}", end.mu());
        // Bad input.
        assert!(
            TpGaussian::fit_end_points(&[], &features, FrameCoupling::Independent, reg).is_err()
        );
        for bad in [-1.0, f64::NAN] {
            assert!(
                TpGaussian::fit_end_points(&demos, &features, FrameCoupling::Independent, bad)
                    .is_err()
            );
        }
        assert!(
            TpGaussian::fit_end_points(
                &demos,
                &Features::position_velocity(3),
                FrameCoupling::Independent,
                reg
            )
            .is_err()
        );
        assert!(tg.reproduce(&frames[..1]).is_err());
        assert!(
            tg.reproduce(&[Frame::identity(2), Frame::identity(3)])
                .is_err()
        );
        assert!(tg.reproduce_full_at(&frames, 0.0).is_err());
    }

    #[test]
    fn end_point_model_with_orientation_follows_the_frame_orientation() {
        // 3-D: the demos end at the goal frame's origin with the goal frame's orientation
        // composed with a fixed local offset, so the model's orientation is Q_new ⊗ offset.
        let offset = exp_identity(&Vector3::new(0.2, -0.1, 0.4));
        let make = |r: Vector3<f64>, b: Vector3<f64>| {
            Frame::with_orientation(
                None,
                DVector::from_column_slice(b.as_slice()),
                exp_identity(&r),
            )
            .unwrap()
        };
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand::rngs::StdRng::seed_from_u64(8);
        let u = Normal::new(0.0, 1.0).unwrap();
        let mut v3 =
            |k: f64| Vector3::new(u.sample(&mut rng), u.sample(&mut rng), u.sample(&mut rng)) * k;
        let demos: Vec<TpDemo> = (0..8)
            .map(|i| {
                let goal = make(v3(0.6), v3(1.0));
                let q_end = goal.q.unwrap() * offset;
                let rows: Vec<Vec<f64>> = (0..10)
                    .map(|t| {
                        let h = t as f64 / 9.0;
                        let q = UnitQuaternion::identity().slerp(&q_end, h);
                        let x = &goal.b * h;
                        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                        vec![
                            x[0],
                            x[1],
                            x[2],
                            0.0,
                            0.0,
                            0.0,
                            sign * q.w,
                            sign * q.i,
                            sign * q.j,
                            sign * q.k,
                        ]
                    })
                    .collect();
                TpDemo::with_constant_frames(
                    Demo::from_rows(&rows).unwrap(),
                    vec![Frame::identity(3), goal],
                )
            })
            .collect();
        let features = Features::position_velocity_orientation(3);
        let tg =
            TpGaussian::fit_end_points(&demos, &features, FrameCoupling::IndependentFeatures, 1e-6)
                .unwrap();
        let new_goal = make(Vector3::new(-0.4, 0.6, 1.0), Vector3::new(0.3, -0.7, 0.2));
        let g = tg
            .reproduce_full(&[Frame::identity(3), new_goal.clone()])
            .unwrap();
        let q = quat_from_wxyz(&g.mu().as_slice()[6..10]).unwrap();
        // The goal frame sees the same local orientation in every demo (tight), the world frame a
        // spread one: the product follows the goal frame.
        assert!(log_map(&(new_goal.q.unwrap() * offset), &q).norm() < 1e-3);
        assert!((g.mu().rows(0, 3) - &new_goal.b).norm() < 1e-3);
    }
}
