//! # tandem-control
//!
//! Motion synthesis and control for the tandem assistive robot (Canal, Pignat, Alenyà, Calinon,
//! Torras, ICRA 2018): the robot tracks the zone of high probability of a motion primitive's
//! Gaussians by linear quadratic tracking (LQT) and executes the motion by operational-space
//! control of a 7-DoF Franka Emika Panda.
//!
//! Main parts:
//! - [`system`]: discrete linear systems, exact integrators ([`LinearSystem`], [`FixedSystem`]).
//! - [`lqt`]: batch LQT (lifted least squares) and a reference recursive LQT with `DMatrix`.
//! - [`riccati`]: allocation-free fixed-size recursive LQT with separate gain / feed-forward passes.
//!
//! Pure maths: deterministic, and allocation-free in the control loop. Targets are given in
//! nalgebra types (mu as vectors, precisions Q as matrices); this crate does not depend on the
//! motion-primitive crate.
//!
//! ```
//! use tandem_control::{LinearSystem, lqt_batch};
//! use nalgebra::{DMatrix, DVector};
//! let sys = LinearSystem::double_integrator(1, 0.1).unwrap();
//! let mu = vec![DVector::from_vec(vec![1.0, 0.0]); 30];
//! // Partial target: weight on the position only (1e3 per m²), none on the velocity.
//! let q = vec![DMatrix::from_diagonal(&DVector::from_vec(vec![1e3, 0.0])); 30];
//! let r = DMatrix::identity(1, 1) * 1e-2;
//! let sol = lqt_batch(&sys, &mu, &q, &r, &DVector::zeros(2)).unwrap();
//! assert!((sol.x[29][0] - 1.0).abs() < 0.1);
//! ```
#![warn(missing_docs)]

pub mod error;
pub mod lqt;
pub mod riccati;
pub mod system;

pub use error::{ControlError, Result};
pub use lqt::{LqtSolution, lqt_batch, lqt_cost, lqt_recursive};
pub use riccati::Riccati;
pub use system::{FixedSystem, LinearSystem};
