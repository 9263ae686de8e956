//! tandem-motion: learned motion primitives.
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
pub mod hmm;
pub mod hsmm;
pub mod io;
pub mod layout;
pub mod quaternion;

pub use demo::{Demo, PackedDemos};
pub use duration::{DurationKind, Durations, Speed};
pub use error::{MotionError, Result};
pub use gaussian::Gaussian;
pub use hmm::{CovarianceStructure, EmOptions, EmReport, EmWorkspace, Hmm, Init, TransUpdate};
pub use hsmm::{ForwardVariable, Hsmm, HsmmOptions};
pub use layout::{Layout, ManifoldGaussian, Segment};
