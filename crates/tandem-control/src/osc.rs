//! Operational-space control (Khatib 1987, "A unified approach for motion and force control of
//! robot manipulators: the operational space formulation", IEEE J. Robotics and Automation 3(1)):
//!
//! τ = Jᵀ F + N τ_0 − D_j q̇ + C(q, q̇) q̇ + g(q) + τ_ff,   F = Λ (a* + Kp e + Kd (v* − v) − J̇ q̇),
//!
//! with e = [x* − x; log(q* q⁻¹)] (orientation error by the quaternion log, base frame), the full
//! operational-space inertia Λ = (J M⁻¹ Jᵀ + λ² I)⁻¹ of the controller's model (damped only near
//! singularities) or, as in the seed paper, the constant inertia of a rigid body attached to the
//! end-effector ([`TaskInertia::RigidBody`]); τ_0 = M (Kp_n (q_n − q) − Kd_n q̇) + a joint-limit
//! repulsion (null-space posture), N = I − Jᵀ J̄ᵀ with J̄ = M⁻¹ Jᵀ Λ (the dynamically consistent
//! projector: posture torques cause no task acceleration); C q̇ + g compensated from the model
//! (RNEA); τ_ff a joint torque the caller adds (disturbance-observer or payload compensation,
//! [`crate::observer`]). The torque is scaled to the joint torque limits keeping gravity and τ_ff
//! ([`scale_to_torque_limits`]); a non-finite result is replaced by gravity compensation and
//! damping. All of M, C, g, J, J̇ come from the *controller's model* ([`crate::ArmModel`]): on a
//! real arm, or the simulated plant of `tandem-sim`, they are only approximately right.

use nalgebra::{Matrix3, Vector3, Vector6};

use crate::error::{ControlError, Result, check_params};
use crate::pose::{Pose, Twist, orientation_error};
use crate::robot::{JointLimits, Kinematics, MAX_DOF, Vector7, inverse_task_inertia};

/// A Cartesian command for the end-effector: desired pose, desired twist and feed-forward
/// acceleration (linear m/s², angular rad/s²), all in the base frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CartesianCommand {
    /// Desired pose x*.
    pub pose: Pose,
    /// Desired twist v* (m/s, rad/s).
    pub twist: Twist,
    /// Feed-forward acceleration a* (m/s², rad/s²).
    pub accel: Twist,
}

impl CartesianCommand {
    /// Hold a pose: zero desired twist and acceleration.
    pub fn hold(pose: Pose) -> Self {
        Self {
            pose,
            ..Default::default()
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        crate::pose::pose_is_finite(&self.pose) && self.twist.is_finite() && self.accel.is_finite()
    }
}

/// Joint positions (rad) and velocities (rad/s) of the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmState {
    /// Joint positions q (rad).
    pub q: Vector7,
    /// Joint velocities q̇ (rad/s).
    pub dq: Vector7,
}

/// How the Cartesian force is obtained from the desired Cartesian acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TaskInertia {
    /// The operational-space inertia Λ(q) = (J M⁻¹ Jᵀ + λ² I)⁻¹ of the arm model.
    Operational,
    /// A rigid body attached to the end-effector (the paper's approximation): F = diag(m I, I_r) a.
    RigidBody {
        /// Mass (kg).
        mass: f64,
        /// Rotational inertia (kg m², base frame).
        inertia: Matrix3<f64>,
    },
}

/// Gains of the operational-space controller. Task gains act on accelerations (1/s², 1/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OscGains {
    /// Position stiffness (1/s²).
    pub kp_pos: f64,
    /// Linear velocity damping (1/s).
    pub kd_pos: f64,
    /// Orientation stiffness (1/s²).
    pub kp_rot: f64,
    /// Angular velocity damping (1/s).
    pub kd_rot: f64,
    /// Joint damping D_j (Nm s/rad) applied in joint space.
    pub joint_damping: f64,
    /// Null-space posture stiffness (1/s²).
    pub kp_null: f64,
    /// Null-space posture damping (1/s).
    pub kd_null: f64,
    /// Largest singularity damping λ² added to J M⁻¹ Jᵀ (units of J M⁻¹ Jᵀ: 1/kg, 1/(kg m²)).
    pub singular_damping: f64,
    /// Below this smallest Cholesky pivot of J M⁻¹ Jᵀ the damping ramps in:
    /// λ² = singular_damping (1 − d / singular_threshold)²; above it the projector is exact.
    pub singular_threshold: f64,
    /// Width of the joint-limit repulsion zone (rad).
    pub limit_margin: f64,
    /// Joint-limit repulsion stiffness (Nm/rad).
    pub limit_stiffness: f64,
}

impl Default for OscGains {
    fn default() -> Self {
        Self {
            kp_pos: 400.0,
            kd_pos: 40.0,
            kp_rot: 400.0,
            kd_rot: 40.0,
            joint_damping: 0.5,
            kp_null: 25.0,
            kd_null: 10.0,
            singular_damping: 1e-2,
            singular_threshold: 1e-2,
            limit_margin: 0.15,
            limit_stiffness: 200.0,
        }
    }
}

impl OscGains {
    /// Gains for use behind the [`crate::Tracker`] and the [`crate::SpeedLimiter`]: no Cartesian
    /// stiffness or damping (the LQT feedback in the commanded acceleration provides them), so
    /// the Cartesian force is F = Λ a* for the (limited) command; the joint damping D_j q̇ acts
    /// outside the null-space projector, so the realised acceleration is a* − J M⁻¹ D_j q̇ (exactly
    /// a* at rest).
    pub fn acceleration_only() -> Self {
        Self {
            kp_pos: 0.0,
            kd_pos: 0.0,
            kp_rot: 0.0,
            kd_rot: 0.0,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<()> {
        let all = [
            ("kp_pos", self.kp_pos),
            ("kd_pos", self.kd_pos),
            ("kp_rot", self.kp_rot),
            ("kd_rot", self.kd_rot),
            ("joint_damping", self.joint_damping),
            ("kp_null", self.kp_null),
            ("kd_null", self.kd_null),
            ("singular_damping", self.singular_damping),
            ("singular_threshold", self.singular_threshold),
            ("limit_margin", self.limit_margin),
            ("limit_stiffness", self.limit_stiffness),
        ];
        check_params(&all, false)?;
        if self.singular_damping <= 0.0 || self.singular_threshold <= 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "singular_damping / singular_threshold",
                reason: "must be > 0".into(),
            });
        }
        Ok(())
    }
}

/// The torque computed by [`Osc::torque`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OscOutput {
    /// Joint torques (Nm), within the torque limits and finite.
    pub tau: Vector7,
    /// Whether any joint torque was clipped at its limit.
    pub saturated: bool,
    /// Whether a non-finite intermediate result (bad command or state) was replaced by the safe
    /// fallback (gravity compensation and damping).
    pub fallback: bool,
}

/// Operational-space controller of the Panda.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Osc {
    gains: OscGains,
    inertia: TaskInertia,
    /// Null-space posture q_n (rad).
    q_null: Vector7,
}

impl Osc {
    /// A controller with the given gains, task inertia and null-space posture (rad).
    pub fn new(gains: OscGains, inertia: TaskInertia, q_null: Vector7) -> Result<Self> {
        gains.validate()?;
        if let TaskInertia::RigidBody { mass, inertia } = inertia {
            let mass_ok = mass.is_finite() && mass > 0.0;
            let inertia_ok = inertia.iter().all(|v| v.is_finite()) && inertia.cholesky().is_some();
            if !(mass_ok && inertia_ok) {
                return Err(ControlError::InvalidParameter {
                    name: "TaskInertia::RigidBody",
                    reason: "mass must be > 0 and the inertia symmetric positive definite".into(),
                });
            }
        }
        if !q_null.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite {
                what: "null-space posture q_null".into(),
            });
        }
        Ok(Self {
            gains,
            inertia,
            q_null,
        })
    }

    /// The gains.
    pub fn gains(&self) -> &OscGains {
        &self.gains
    }

    /// Replaces the gains (validated).
    pub fn set_gains(&mut self, gains: OscGains) -> Result<()> {
        gains.validate()?;
        self.gains = gains;
        Ok(())
    }

    /// The null-space posture.
    pub fn q_null(&self) -> &Vector7 {
        &self.q_null
    }

    /// Sets the null-space posture (rad); non-finite values are an error.
    pub fn set_q_null(&mut self, q_null: Vector7) -> Result<()> {
        if !q_null.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite {
                what: "null-space posture q_null".into(),
            });
        }
        self.q_null = q_null;
        Ok(())
    }

    /// End-effector twist J q̇ (m/s, rad/s).
    pub fn twist(kin: &Kinematics, dq: &Vector7) -> Twist {
        let v = kin.jacobian * dq;
        Twist::new(
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        )
    }

    /// Joint torques for `cmd` at `state`, with `kin` the model evaluated at `state`
    /// ([`crate::ArmModel::kinematics`]) and `tau_ff` a joint torque to add (zero for none).
    /// Allocation-free; the result is always finite and within the torque limits.
    pub fn torque(
        &self,
        limits: &JointLimits,
        kin: &Kinematics,
        state: &ArmState,
        cmd: &CartesianCommand,
        tau_ff: &Vector7,
    ) -> OscOutput {
        let g = &self.gains;
        let n = kin.dof;
        let tau_max = limits.tau_max;
        let safe = |tau: Vector7| -> (Vector7, bool) {
            let mut sat = false;
            let mut out = tau;
            for i in 0..MAX_DOF {
                if i >= n {
                    out[i] = 0.0;
                    continue;
                }
                if !out[i].is_finite() {
                    out[i] = 0.0;
                    sat = true;
                }
                if out[i].abs() > tau_max[i] {
                    out[i] = out[i].signum() * tau_max[i];
                    sat = true;
                }
            }
            (out, sat)
        };
        let fallback = |fallback_reason: bool| -> OscOutput {
            let mut tau = kin.gravity - state.dq * g.joint_damping.max(1.0);
            if !tau.iter().all(|v| v.is_finite()) {
                tau = Vector7::zeros();
            }
            let (tau, saturated) = safe(tau);
            OscOutput {
                tau,
                saturated,
                fallback: fallback_reason,
            }
        };
        let finite_in = cmd.is_finite()
            && state.q.iter().chain(state.dq.iter()).all(|v| v.is_finite())
            && tau_ff.iter().all(|v| v.is_finite())
            && kin.nle.iter().all(|v| v.is_finite())
            && kin.bias_accel.iter().all(|v| v.is_finite());
        if !finite_in {
            return fallback(true);
        }
        let j = &kin.jacobian;
        let v = j * state.dq;
        let pose = &kin.pose;
        let e_p = cmd.pose.translation.vector - pose.translation.vector;
        let e_r = orientation_error(&cmd.pose.rotation, &pose.rotation);
        let mut acc = Vector6::zeros();
        for i in 0..3 {
            acc[i] =
                cmd.accel.linear[i] + g.kp_pos * e_p[i] + g.kd_pos * (cmd.twist.linear[i] - v[i]);
            acc[i + 3] = cmd.accel.angular[i]
                + g.kp_rot * e_r[i]
                + g.kd_rot * (cmd.twist.angular[i] - v[i + 3]);
        }
        // ẍ = J q̈ + J̇ q̇: the joint acceleration that gives `acc` must cancel the bias.
        acc -= kin.bias_accel;
        let Some((jmj, m_inv_jt)) = inverse_task_inertia(kin) else {
            return fallback(true);
        };
        // Damped least squares only near singularities (smallest pivot below the threshold),
        // so that away from them the null-space projector is exact and posture torques do not
        // leak into the task.
        let mut damped = jmj;
        for i in 0..6 {
            damped[(i, i)] += 1e-9;
        }
        let first = damped.cholesky();
        let pivot = first.as_ref().map(|c| {
            (0..6)
                .map(|i| c.l_dirty()[(i, i)].powi(2))
                .fold(f64::INFINITY, f64::min)
        });
        let lambda2 = match pivot {
            Some(d) if d >= g.singular_threshold => 0.0,
            Some(d) => g.singular_damping * (1.0 - d / g.singular_threshold).powi(2),
            None => g.singular_damping,
        };
        // Away from singularities (λ² = 0) the first factorisation is the one to use; Λ is applied
        // by solves with it, never formed.
        let chol = match first {
            Some(c) if lambda2 == 0.0 => c,
            _ => {
                let mut damped = jmj;
                for i in 0..6 {
                    damped[(i, i)] += 1e-9 + lambda2;
                }
                let Some(c) = damped.cholesky() else {
                    return fallback(true);
                };
                c
            }
        };
        let force = match self.inertia {
            TaskInertia::Operational => chol.solve(&acc),
            TaskInertia::RigidBody { mass, inertia } => {
                let lin = Vector3::new(acc[0], acc[1], acc[2]) * mass;
                let ang = inertia * Vector3::new(acc[3], acc[4], acc[5]);
                Vector6::new(lin[0], lin[1], lin[2], ang[0], ang[1], ang[2])
            }
        };
        let tau_task = j.transpose() * force;
        // Null-space posture with joint-limit repulsion: τ0 = M (Kp_n (q_n − q) − Kd_n q̇).
        let mut posture = Vector7::zeros();
        let mut repulse = Vector7::zeros();
        for i in 0..n {
            posture[i] = g.kp_null * (self.q_null[i] - state.q[i]) - g.kd_null * state.dq[i];
            let lo = limits.q_min[i] + g.limit_margin;
            let hi = limits.q_max[i] - g.limit_margin;
            if state.q[i] < lo {
                repulse[i] = g.limit_stiffness * (lo - state.q[i]);
            } else if state.q[i] > hi {
                repulse[i] = -g.limit_stiffness * (state.q[i] - hi);
            }
        }
        let tau0 = kin.mass * posture + repulse;
        // N τ0 = τ0 − Jᵀ J̄ᵀ τ0, J̄ᵀ τ0 = Λ J M⁻¹ τ0.
        let jbar_t_tau0 = chol.solve(&(m_inv_jt.transpose() * tau0));
        let tau_null = tau0 - j.transpose() * jbar_t_tau0;
        let coriolis = kin.nle - kin.gravity;
        let rest = tau_task + tau_null + coriolis - state.dq * g.joint_damping;
        if !rest.iter().all(|v| v.is_finite()) {
            return fallback(true);
        }
        let kept = kin.gravity + tau_ff;
        let (tau, scale) = scale_to_torque_limits(&kept, &rest, &tau_max);
        let (tau, clipped) = safe(tau);
        let saturated = clipped || scale < 1.0;
        OscOutput {
            tau,
            saturated,
            fallback: false,
        }
    }
}

/// Torque-feasible scaling: `tau = g + s * rest` with the largest `s` in `[0, 1]` for which every
/// joint torque stays within `tau_max` (Nm).
///
/// Clipping each joint at its limit on its own (what the motor does) changes the *direction* of
/// the resulting motion: when the shoulder saturates while the arm brakes forward-reaching, the
/// clipped torque no longer holds the arm up and the end effector falls. Scaling the
/// non-gravity part uniformly keeps gravity compensated and the commanded task (and null-space)
/// accelerations in their direction, only smaller - the standard remedy for actuator saturation
/// in operational-space control (cf. Khatib 1987, sec. on torque limits; Chang & Khatib,
/// "Operational space dynamics: efficient algorithms for modeling and control of branching
/// mechanisms", ICRA 2000). Joints whose gravity torque alone exceeds the limit cannot be helped
/// and are left to the final clipping. Returns `(tau, s)`.
pub fn scale_to_torque_limits(g: &Vector7, rest: &Vector7, tau_max: &Vector7) -> (Vector7, f64) {
    let mut s: f64 = 1.0;
    for i in 0..7 {
        let (gi, ri, m) = (g[i], rest[i], tau_max[i]);
        if (gi + ri).abs() <= m || ri == 0.0 {
            continue;
        }
        if gi.abs() >= m {
            // Gravity alone is beyond the limit: nothing to gain on this joint.
            continue;
        }
        // |gi + s ri| = m on the side ri points to.
        let bound = (m * ri.signum() - gi) / ri;
        s = s.min(bound.clamp(0.0, 1.0));
    }
    (g + rest * s, s)
}

/// Flags of one [`ArmSim`] step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepFlags {
    /// A torque was clipped at its limit (or a non-finite torque was replaced by 0).
    pub torque_clipped: bool,
    /// A velocity was clipped at its limit.
    pub velocity_clipped: bool,
    /// A joint reached a position limit (its velocity was stopped).
    pub position_clipped: bool,
}

/// The controller's own model as a simulator, for testing the controller in isolation:
/// M(q) q̈ + C(q, q̇) q̇ + g(q) = τ − D q̇ with the model's M (CRBA) and C q̇ + g (RNEA), solved by
/// Cholesky,
/// semi-implicit Euler (q̇ first, then q); joint torque, velocity and position limits saturate.
/// The simulated world of `tandem-sim` uses a plant that differs from the model instead.
#[derive(Debug, Clone)]
pub struct ArmSim {
    /// The model integrated (its chain, armature and limits).
    pub model: crate::robot::ArmModel,
    /// Current joint state.
    pub state: ArmState,
    /// Viscous joint friction (Nm s/rad).
    pub friction: Vector7,
    /// Time step (seconds), 0.001 for a 1 kHz loop.
    pub dt: f64,
}

impl ArmSim {
    /// A simulator of `robot` at rest at `q0` (within the limits), time step `dt` seconds.
    pub fn new(robot: crate::robot::Robot, q0: Vector7, dt: f64) -> Result<Self> {
        if !(dt.is_finite() && dt > 0.0 && dt <= 0.1) {
            return Err(ControlError::InvalidParameter {
                name: "dt",
                reason: format!("must be in (0, 0.1] s, got {dt}"),
            });
        }
        if !q0.iter().all(|v| v.is_finite()) {
            return Err(ControlError::NonFinite {
                what: "initial joint angles q0".into(),
            });
        }
        let n = robot.dof();
        if !robot.limits.contains(&q0, n) {
            return Err(ControlError::InvalidParameter {
                name: "q0",
                reason: format!("outside the joint limits: {:?}", &q0.as_slice()[..n]),
            });
        }
        Ok(Self {
            model: crate::robot::ArmModel::new(robot),
            state: ArmState {
                q: q0,
                dq: Vector7::zeros(),
            },
            friction: Vector7::from_element(0.5),
            dt,
        })
    }

    /// The model evaluated at the current state.
    pub fn kinematics(&mut self) -> Kinematics {
        let s = self.state;
        self.model.kinematics(&s.q, &s.dq)
    }

    /// Advances one step with `tau` (Nm), given the model at the current state `kin`.
    pub fn step_with(&mut self, kin: &Kinematics, tau: &Vector7) -> StepFlags {
        let lim = self.model.robot.limits;
        let n = kin.dof;
        let mut flags = StepFlags::default();
        let mut t = *tau;
        for i in 0..n {
            if !t[i].is_finite() {
                t[i] = 0.0;
                flags.torque_clipped = true;
            }
            if t[i].abs() > lim.tau_max[i] {
                t[i] = t[i].signum() * lim.tau_max[i];
                flags.torque_clipped = true;
            }
        }
        let rhs = t - kin.nle - self.friction.component_mul(&self.state.dq);
        let ddq = kin
            .mass
            .cholesky()
            .map_or(Vector7::zeros(), |c| c.solve(&rhs));
        for i in 0..n {
            let mut dq = self.state.dq[i] + self.dt * ddq[i];
            if !dq.is_finite() {
                dq = 0.0;
                flags.velocity_clipped = true;
            }
            if dq.abs() > lim.dq_max[i] {
                dq = dq.signum() * lim.dq_max[i];
                flags.velocity_clipped = true;
            }
            let mut q = self.state.q[i] + self.dt * dq;
            if q < lim.q_min[i] {
                q = lim.q_min[i];
                dq = dq.max(0.0);
                flags.position_clipped = true;
            } else if q > lim.q_max[i] {
                q = lim.q_max[i];
                dq = dq.min(0.0);
                flags.position_clipped = true;
            }
            self.state.q[i] = q;
            self.state.dq[i] = dq;
        }
        flags
    }

    /// Advances one step with `tau` (Nm).
    pub fn step(&mut self, tau: &Vector7) -> StepFlags {
        let kin = self.kinematics();
        self.step_with(&kin, tau)
    }
}

/// One 1 kHz tick of the arm: the model, the operational-space torque and one simulation step.
pub fn arm_tick(sim: &mut ArmSim, osc: &Osc, cmd: &CartesianCommand) -> (OscOutput, StepFlags) {
    let kin = sim.kinematics();
    let lim = sim.model.robot.limits;
    let out = osc.torque(&lim, &kin, &sim.state, cmd, &Vector7::zeros());
    let flags = sim.step_with(&kin, &out.tau);
    (out, flags)
}
