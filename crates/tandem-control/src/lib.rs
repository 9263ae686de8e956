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
//! - [`pose`]: [`Pose`], [`Twist`], quaternion log / exp maps (rotation vectors).
//! - [`tracker`]: [`Tracker`], receding-horizon LQT of a position + orientation primitive, called
//!   every 1 kHz tick; re-solves at 50–100 Hz, reusing the gains when only the targets translate.
//! - [`panda`]: the Franka Emika Panda ([`Panda`]): forward kinematics, geometric Jacobian, joint
//!   limits, approximate inertia and gravity.
//! - [`osc`]: operational-space control with the Jacobian transpose ([`Osc`]) and a simple arm
//!   simulator ([`ArmSim`], [`arm_tick`]).
//! - [`limiter`]: [`SpeedLimiter`], Cartesian speed / acceleration / jerk bounds, tighter near a
//!   person.
//!
//! A control tick of the whole chain (what the executive does every millisecond):
//!
//! ```
//! use tandem_control::*;
//! let panda = Panda::with_hand();
//! let q0 = Vector7::from(PANDA_READY);
//! let mut sim = ArmSim::new(panda, q0, 0.001).unwrap();
//! let osc = Osc::new(OscGains::acceleration_only(), TaskInertia::Operational, q0).unwrap();
//! let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
//! let mut limiter = SpeedLimiter::new(LimiterConfig::default()).unwrap();
//! let start = panda.forward_kinematics(&q0);
//! // A primitive of 11 Gaussians (1 cm, ~2 degrees standard deviation) 10 cm down, 100 ms each.
//! let states: Vec<PoseTarget> = (0..=10)
//!     .map(|i| {
//!         let mut p = start;
//!         p.position.z -= 0.01 * i as f64;
//!         PoseTarget::at_pose(&p, 1e4, 1e3)
//!     })
//!     .collect();
//! let seq: Vec<usize> = (0..110).map(|t| t / 10).collect();
//! tracker.set_plan(&states, &seq).unwrap();
//! let goal = states[10];
//! for _ in 0..2000 {
//!     let kin = panda.kinematics(&sim.state.q);
//!     let state = CartesianState { pose: kin.pose, twist: Osc::twist(&kin, &sim.state.dq) };
//!     let cmd = tracker.tick(&state);
//!     let limited = limiter.limit(&cmd, &state.twist, 1.0);
//!     let out = osc.torque(&panda, &kin, &sim.state, &limited.command);
//!     sim.step_with(&kin, &out.tau);
//! }
//! let end = panda.forward_kinematics(&sim.state.q);
//! assert!((end.position - goal.position).norm() < 5e-3);
//! ```
//!
//! Batch LQT on a 1-D double integrator:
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
pub mod limiter;
pub mod lqt;
pub mod osc;
pub mod panda;
pub mod pose;
pub mod rbd;
pub mod riccati;
pub mod system;
pub mod tracker;
pub mod urdf;

pub use error::{ControlError, Result};
pub use limiter::{Bounds, Limited, LimiterConfig, SpeedLimiter};
pub use lqt::{LqtSolution, lqt_batch, lqt_cost, lqt_recursive};
pub use osc::{
    ArmSim, ArmState, CartesianCommand, Osc, OscGains, OscOutput, StepFlags, TaskInertia, arm_tick,
    scale_to_torque_limits,
};
pub use panda::{Jacobian, JointLimits, Kinematics, PANDA_READY, Panda, Vector7};
pub use pose::{Pose, Twist, exp_map, log_map, orientation_error, rotvec_exp, rotvec_log};
pub use rbd::{BodyInertia, Chain, DynError, Joint, JointKind, Workspace};
pub use riccati::Riccati;
pub use system::{FixedSystem, LinearSystem};
pub use tracker::{CartesianState, PosePrecision, PoseTarget, SolveKind, Tracker, TrackerConfig};
pub use urdf::{RobotSpec, UrdfError};
