//! # tandem-control
//!
//! Motion synthesis and control for the tandem assistive robot (Canal, Pignat, Alenyà, Calinon,
//! Torras, ICRA 2018): the robot tracks the zone of high probability of a motion primitive's
//! Gaussians by linear quadratic tracking (LQT) and executes the motion by operational-space
//! control of an arm loaded from URDF (the Franka Emika Panda by default).
//!
//! Main parts:
//! - [`system`]: discrete linear systems, exact integrators ([`LinearSystem`], [`FixedSystem`]).
//! - [`lqt`]: batch LQT (lifted least squares) and a reference recursive LQT with `DMatrix`.
//! - [`riccati`]: allocation-free fixed-size recursive LQT with separate gain / feed-forward passes.
//! - [`pose`]: [`Pose`], [`Twist`], quaternion log / exp maps (rotation vectors).
//! - [`tracker`]: [`Tracker`], receding-horizon LQT of a position + orientation primitive, called
//!   every 1 kHz tick; re-solves at 50–100 Hz, reusing the gains when only the targets translate.
//! - [`trajectory`]: the LQT-tracked path of a primitive at the control rate
//!   ([`track_euclidean`] by recursive LQT of a double integrator, [`track_pose`] by the
//!   [`Tracker`] with an ideal end-effector), what `tandem reproduce --trajectory` writes.
//! - [`urdf`]: serial chains from URDF ([`Chain::from_urdf_file`], [`RobotSpec`]: `panda`, `ur5`,
//!   `baxter-left` or `FILE.urdf:ROOT:TIP`); the three arms ship with the crate.
//! - [`rbd`]: rigid-body dynamics (Featherstone 2008): forward kinematics, geometric Jacobian and
//!   its derivative, RNEA, CRBA, ABA, allocation-free for any chain length.
//! - [`robot`]: the controller's model of an arm ([`Robot`], [`ArmModel`] → [`Kinematics`]:
//!   pose, J, J̇ q̇, M, C q̇ + g, g).
//! - [`osc`]: operational-space control with the full operational-space inertia and a
//!   dynamically consistent null space ([`Osc`]).
//! - [`observer`]: generalized-momentum disturbance observer and payload estimation (robustness
//!   to a model that is not the plant).
//! - [`limiter`]: [`SpeedLimiter`], Cartesian speed / acceleration / jerk bounds, tighter near a
//!   person.
//!
//! A control tick of the whole chain (what the executive does every millisecond), here against
//! the model itself integrated by semi-implicit Euler on ABA (the simulated plant of
//! `tandem-sim` differs from the controller's model):
//!
//! ```
//! use tandem_control::*;
//! let mut model = ArmModel::new(Robot::panda());
//! let limits = model.robot.limits;
//! let q0 = model.robot.home;
//! let mut state = ArmState { q: q0, dq: Vector7::zeros() };
//! let osc = Osc::new(OscGains::acceleration_only(), TaskInertia::Operational, q0).unwrap();
//! let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
//! let mut limiter = SpeedLimiter::new(LimiterConfig::default()).unwrap();
//! let start = model.tool_pose(&q0);
//! // A primitive of 11 Gaussians (1 cm, ~2 degrees standard deviation) 10 cm down, 100 ms each.
//! let states: Vec<PoseTarget> = (0..=10)
//!     .map(|i| {
//!         let mut p = start;
//!         p.translation.vector.z -= 0.01 * i as f64;
//!         PoseTarget::at_pose(&p, 1e4, 1e3)
//!     })
//!     .collect();
//! let seq: Vec<usize> = (0..110).map(|t| t / 10).collect();
//! tracker.set_plan(&states, &seq).unwrap();
//! let goal = states[10];
//! for _ in 0..2000 {
//!     let kin = model.kinematics(&state.q, &state.dq);
//!     let twist = Osc::twist(&kin, &state.dq);
//!     let cs = CartesianState { pose: kin.pose, twist };
//!     let cmd = tracker.tick(&cs);
//!     let limited = limiter.limit(&cmd, &cs.twist, 1.0);
//!     let out = osc.torque(&limits, &kin, &state, &limited.command, &Vector7::zeros());
//!     // The plant here is the model itself: M q̈ = τ − (C q̇ + g), one millisecond.
//!     let ddq = kin.mass.cholesky().unwrap().solve(&(out.tau - kin.nle));
//!     state.dq += ddq * 1e-3;
//!     state.q += state.dq * 1e-3;
//! }
//! let end = model.tool_pose(&state.q);
//! assert!((end.translation.vector - goal.position).norm() < 5e-3);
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
pub mod observer;
pub mod osc;
pub mod pose;
pub mod rbd;
pub mod riccati;
pub mod robot;
pub mod system;
pub mod tracker;
pub mod trajectory;
pub mod urdf;

pub use error::{ControlError, Result};
pub use limiter::{Bounds, Limited, LimiterConfig, SpeedLimiter};
pub use lqt::{LqtSolution, lqt_batch, lqt_cost, lqt_recursive};
pub use observer::{DisturbanceObserver, estimate_payload};
pub use osc::{
    ArmSim, ArmState, CartesianCommand, Osc, OscGains, OscOutput, StepFlags, TaskInertia, arm_tick,
    scale_to_torque_limits,
};
pub use pose::{
    Pose, Twist, exp_identity, exp_map, log_identity, log_map, orientation_error, pose_at,
    pose_is_finite,
};
pub use rbd::{BodyInertia, Chain, ControlTerms, DynError, Joint, JointKind, Workspace};
pub use riccati::Riccati;
pub use robot::{
    ArmModel, Counterbalance, Jacobian, JointLimits, Kinematics, MAX_DOF, MassMatrix,
    PANDA_GRASP_REACH, PANDA_HAND_TCP_D, PANDA_REACH, PANDA_READY, Robot, Vector7,
};
pub use system::{FixedSystem, LinearSystem};
pub use tracker::{CartesianState, PosePrecision, PoseTarget, SolveKind, Tracker, TrackerConfig};
pub use trajectory::{TrackOptions, TrackedPath, track_euclidean, track_pose};
pub use urdf::{RobotSpec, UrdfError};
