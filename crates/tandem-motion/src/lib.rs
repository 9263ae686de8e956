//! tandem-motion: learned motion primitives as (task-parameterized) hidden semi-Markov models.
//!
//! Each symbolic action of the robot is a motion primitive: an HSMM whose states are Gaussians over
//! position, velocity and orientation, seen from several task frames, learned by EM from a few
//! demonstrations and reproduced in new situations by a product of the frames' Gaussians
//! (Calinon, "A tutorial on task-parameterized movement learning and retrieval", 2016; Pignat &
//! Calinon, "Learning adaptive dressing assistance from human demonstration", 2017; Yu,
//! "Hidden semi-Markov models", 2010).
//!
//! Main types:
//! - [`Gaussian`]: N(mu, sigma) with a cached Cholesky factor; product, affine transform, marginal,
//!   conditioning ([`gaussian`]); [`ManifoldGaussian`] adds quaternion blocks ([`layout`],
//!   [`quaternion`]).
//! - [`Hmm`]: Baum–Welch EM (k-bins or k-means++ initialisation), Viterbi; [`Gmm`] with GMR.
//! - [`Hsmm`]: an HMM plus explicit durations ([`Durations`]), the forward variable with and
//!   without observations, [`Hsmm::state_sequence`]; [`Speed`] maps slow/medium/quick to duration
//!   factors 1.5/1.0/0.7.
//! - [`TpHsmm`]: task-parameterized HSMM over [`Frame`]s; [`TpHsmm::fit`] on [`TpDemo`]s,
//!   [`TpHsmm::reproduce`] for new frames (per-state world Gaussians), [`TpHsmm::reproduce_full_at`]
//!   (with orientations, velocities scaled for a speed), [`TpHsmm::reproduce_for`] (Gaussians +
//!   state sequence for a horizon and speed); [`TpDemo::with_end_dwell`] adds a rest at the end.
//! - [`TpGaussian`]: one task-parameterized Gaussian reproduced by the same product;
//!   [`TpGaussian::fit_end_points`] models where the demonstrations end (a terminal cost).
//! - [`io`] reads demos (.npy, CSV, TP JSON, TP CSV with named columns) and frames;
//!   [`model_file`] saves/loads the versioned model file, a [`ModelSet`] of [`NamedModel`]s.
//!
//! ```
//! use tandem_motion::{Demo, Features, FitOptions, Frame, Speed, TpDemo, TpHsmm};
//! // Two straight 2-D reaches towards a target frame placed at the end point.
//! let make = |target: [f64; 2]| {
//!     let rows: Vec<Vec<f64>> = (0..40)
//!         .map(|t| {
//!             let s = t as f64 / 39.0;
//!             vec![s * target[0], s * target[1], target[0] / 39.0, target[1] / 39.0]
//!         })
//!         .collect();
//!     let frames = vec![Frame::identity(2), Frame::planar(0.0, target)];
//!     TpDemo::with_constant_frames(Demo::from_rows(&rows).unwrap(), frames)
//! };
//! let demos = vec![make([1.0, 0.0]), make([0.0, 1.0]), make([1.0, 1.0])];
//! let mut opts = FitOptions::new(Features::position_velocity(2), 3);
//! opts.hsmm.em.reg = 1e-3;
//! let model = TpHsmm::fit(&demos, &opts).unwrap();
//! let rep = model
//!     .reproduce_for(&[Frame::identity(2), Frame::planar(0.0, [2.0, 0.5])], 40, Speed::Quick.duration_factor())
//!     .unwrap();
//! assert_eq!(rep.state_seq.len(), 40);
//! assert_eq!(rep.gaussians.len(), 3);
//! ```
#![warn(missing_docs)]
// Numeric code: index loops mirror the equations; `!(x > y)` deliberately treats NaN as failure.
#![allow(
    clippy::needless_range_loop,
    clippy::neg_cmp_op_on_partial_ord,
    clippy::type_complexity
)]

pub mod demo;
pub mod duration;
pub mod error;
pub mod gaussian;
pub mod gmm;
pub mod hmm;
pub mod hsmm;
pub mod io;
pub mod layout;
pub mod model_file;
pub mod named;
pub mod quaternion;
mod serde_rows;
pub mod tp;

pub use demo::{Demo, PackedDemos};
pub use duration::{DurationKind, Durations, Speed};
pub use error::{MotionError, Result};
pub use gaussian::Gaussian;
pub use gmm::Gmm;
pub use hmm::{CovarianceStructure, EmOptions, EmReport, EmWorkspace, Hmm, Init, TransUpdate};
pub use hsmm::{ForwardVariable, Hsmm, HsmmOptions};
pub use layout::{Layout, ManifoldGaussian, Segment};
pub use model_file::{
    Model, ModelSet, NamedModel, Provenance, load_model, load_model_limited, save_model,
    save_model_to,
};
pub use named::{PoseTrack, TpDemoSet};
pub use tp::{
    Feature, Features, FitOptions, Frame, FrameCoupling, Reproduction, TpDemo, TpGaussian, TpHsmm,
};
