//! Kinematic and approximate dynamic model of the 7-DoF Franka Emika Panda.
//!
//! Kinematics: modified (Craig) Denavit–Hartenberg parameters published by Franka Emika in the
//! Franka Control Interface documentation, "Robot and interface specifications"
//! (<https://frankaemika.github.io/docs/control_parameters.html>): per joint i the transform is
//! Rot_x(alpha_i) Trans_x(a_i) Rot_z(theta_i) Trans_z(d_i), with
//!
//! | joint | a (m)   | d (m) | alpha (rad) |
//! |-------|---------|-------|-------------|
//! | 1     | 0       | 0.333 | 0           |
//! | 2     | 0       | 0     | −π/2        |
//! | 3     | 0       | 0.316 | π/2         |
//! | 4     | 0.0825  | 0     | π/2         |
//! | 5     | −0.0825 | 0.384 | −π/2        |
//! | 6     | 0       | 0     | π/2         |
//! | 7     | 0.088   | 0     | π/2         |
//! | flange| 0       | 0.107 | 0           |
//!
//! Joint limits are the ones of the same page (position, velocity, torque).
//!
//! Dynamics (an approximation, not identified parameters): point masses at the middle of each
//! link (masses rounded from the inertial values commonly used for Panda simulation models,
//! about 5, 0.65, 3.2, 3.6, 1.2, 1.7, 0.7 kg), a diagonal, configuration-dependent joint
//! inertia M_ii(q) = armature_i + Σ_{k ≥ i} m_k |z_i × (c_k − o_i)|² (coupling between joints is
//! neglected) and gravity torques g(q) = −Σ_k J_{v,k}ᵀ m_k g.

use nalgebra::{Matrix3, Matrix6x1, Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};

use crate::error::{ControlError, Result};
use crate::pose::Pose;

/// A vector of 7 joint values (rad, rad/s or Nm).
pub type Vector7 = SVector<f64, 7>;
/// The 6 x 7 geometric Jacobian (rows: linear velocity, then angular velocity, world frame).
pub type Jacobian = SMatrix<f64, 6, 7>;

/// Modified DH parameters (a, d, alpha) of the Panda's joints 1..7 (metres, radians).
pub const PANDA_DH: [(f64, f64, f64); 7] = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -std::f64::consts::FRAC_PI_2),
    (0.0, 0.316, std::f64::consts::FRAC_PI_2),
    (0.0825, 0.0, std::f64::consts::FRAC_PI_2),
    (-0.0825, 0.384, -std::f64::consts::FRAC_PI_2),
    (0.0, 0.0, std::f64::consts::FRAC_PI_2),
    (0.088, 0.0, std::f64::consts::FRAC_PI_2),
];

/// Distance from joint 7's frame to the flange along its z axis (metres).
pub const PANDA_FLANGE_D: f64 = 0.107;

/// Distance from the flange to the Franka Hand's fingertip centre (TCP) along z (metres); the
/// hand is also rotated by −π/4 about z (Franka documentation).
pub const PANDA_HAND_TCP_D: f64 = 0.1034;

/// The Panda's "ready" pose used by Franka's examples: [0, −π/4, 0, −3π/4, 0, π/2, π/4] (rad).
pub const PANDA_READY: [f64; 7] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// Joint limits of a 7-DoF arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limits (rad).
    pub q_min: Vector7,
    /// Upper position limits (rad).
    pub q_max: Vector7,
    /// Velocity limits, symmetric (rad/s).
    pub dq_max: Vector7,
    /// Torque limits, symmetric (Nm).
    pub tau_max: Vector7,
}

impl JointLimits {
    /// The Panda's limits from Franka's "Robot and interface specifications".
    pub fn panda() -> Self {
        Self {
            q_min: Vector7::from([
                -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
            ]),
            q_max: Vector7::from([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]),
            dq_max: Vector7::from([2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100]),
            tau_max: Vector7::from([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]),
        }
    }

    /// Whether q is within the position limits (inclusive).
    pub fn contains(&self, q: &Vector7) -> bool {
        (0..7).all(|i| q[i] >= self.q_min[i] && q[i] <= self.q_max[i])
    }

    /// The middle of the position range of each joint (rad).
    pub fn middle(&self) -> Vector7 {
        (self.q_min + self.q_max) * 0.5
    }
}

/// Everything computed from one joint configuration: end-effector pose, geometric Jacobian,
/// joint axes and origins, approximate diagonal inertia and gravity torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// End-effector (tool centre point) pose in the base frame.
    pub pose: Pose,
    /// Geometric Jacobian of the tool centre point (6 x 7).
    pub jacobian: Jacobian,
    /// Joint axes z_i in the base frame (unit vectors).
    pub axes: [Vector3<f64>; 7],
    /// Joint origins o_i in the base frame (metres), then the flange origin.
    pub origins: [Vector3<f64>; 8],
    /// Approximate diagonal of the joint-space inertia matrix (kg m²).
    pub inertia_diag: Vector7,
    /// Gravity torque g(q) (Nm): the torque that holds the arm still.
    pub gravity: Vector7,
}

/// The Panda model: kinematics, limits, tool offset and approximate dynamics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Panda {
    /// Joint limits.
    pub limits: JointLimits,
    /// Tool centre point in the flange frame: translation (metres).
    pub tool_translation: Vector3<f64>,
    /// Tool centre point in the flange frame: rotation.
    pub tool_rotation: UnitQuaternion<f64>,
    /// Point masses of links 1..7 (kg), placed at the middle of each link.
    pub link_masses: [f64; 7],
    /// Mass carried at the tool (kg): hand and payload.
    pub tool_mass: f64,
    /// Reflected motor (armature) inertia per joint (kg m²), added to the diagonal inertia.
    pub armature: Vector7,
    /// Gravity vector in the base frame (m/s²).
    pub gravity: Vector3<f64>,
}

impl Default for Panda {
    fn default() -> Self {
        Self::new()
    }
}

impl Panda {
    /// The Panda with the flange as end-effector (no hand), gravity −9.81 m/s² along z.
    pub fn new() -> Self {
        Self {
            limits: JointLimits::panda(),
            tool_translation: Vector3::zeros(),
            tool_rotation: UnitQuaternion::identity(),
            link_masses: [4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74],
            tool_mass: 0.0,
            armature: Vector7::from([0.4, 0.4, 0.3, 0.3, 0.1, 0.1, 0.05]),
            gravity: Vector3::new(0.0, 0.0, -9.81),
        }
    }

    /// The Panda with the Franka Hand: tool centre point 0.1034 m beyond the flange, rotated by
    /// −π/4 about z, hand mass 0.73 kg.
    pub fn with_hand() -> Self {
        Self {
            tool_translation: Vector3::new(0.0, 0.0, PANDA_HAND_TCP_D),
            tool_rotation: UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                -std::f64::consts::FRAC_PI_4,
            ),
            tool_mass: 0.73,
            ..Self::new()
        }
    }

    /// Sets the payload carried at the tool (kg, e.g. a shoe), keeping the hand's mass.
    pub fn set_tool_mass(&mut self, mass: f64) -> Result<()> {
        if !(mass.is_finite() && mass >= 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "tool_mass",
                reason: format!("must be finite and >= 0, got {mass}"),
            });
        }
        self.tool_mass = mass;
        Ok(())
    }

    /// Forward kinematics: the tool pose at joint angles q (rad).
    pub fn forward_kinematics(&self, q: &Vector7) -> Pose {
        self.kinematics(q).pose
    }

    /// The geometric Jacobian at q (6 x 7, world frame, rows: linear then angular).
    pub fn jacobian(&self, q: &Vector7) -> Jacobian {
        self.kinematics(q).jacobian
    }

    /// Forward kinematics, Jacobian, approximate inertia and gravity torque at q in one pass.
    /// Non-finite joint angles give non-finite outputs (callers check; the controller does).
    pub fn kinematics(&self, q: &Vector7) -> Kinematics {
        let mut rot = Matrix3::<f64>::identity();
        let mut pos = Vector3::<f64>::zeros();
        let mut axes = [Vector3::zeros(); 7];
        let mut origins = [Vector3::zeros(); 8];
        for (i, &(a, d, alpha)) in PANDA_DH.iter().enumerate() {
            // Rot_x(alpha) Trans_x(a) Rot_z(theta) Trans_z(d)
            let (sa, ca) = alpha.sin_cos();
            let (st, ct) = q[i].sin_cos();
            let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, ca, -sa, 0.0, sa, ca);
            let rz = Matrix3::new(ct, -st, 0.0, st, ct, 0.0, 0.0, 0.0, 1.0);
            pos += rot.column(0) * a;
            rot *= rx;
            let z = rot.column(2).into_owned();
            pos += z * d;
            rot *= rz;
            axes[i] = z;
            origins[i] = pos;
        }
        let flange = pos + rot.column(2) * PANDA_FLANGE_D;
        origins[7] = flange;
        let tcp = flange + rot * self.tool_translation;
        let rot_tcp = rot * self.tool_rotation.to_rotation_matrix().matrix();
        let orientation =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot_tcp));
        let mut jacobian = Jacobian::zeros();
        for i in 0..7 {
            let lin = axes[i].cross(&(tcp - origins[i]));
            let col = Matrix6x1::new(lin[0], lin[1], lin[2], axes[i][0], axes[i][1], axes[i][2]);
            jacobian.set_column(i, &col);
        }
        // Point masses: link k at the middle of [o_k, o_{k+1}], the tool mass at the TCP.
        let mut centres = [Vector3::zeros(); 8];
        let mut masses = [0.0; 8];
        for k in 0..7 {
            centres[k] = (origins[k] + origins[k + 1]) * 0.5;
            masses[k] = self.link_masses[k];
        }
        centres[7] = tcp;
        masses[7] = self.tool_mass;
        let mut inertia_diag = self.armature;
        let mut gravity = Vector7::zeros();
        // Cumulative mass and first moment of the bodies moved by joint i (links i.., tool).
        let mut m_sum = 0.0;
        let mut moment = Vector3::zeros();
        for i in (0..7).rev() {
            m_sum += masses[i];
            moment += centres[i] * masses[i];
            if i == 6 {
                m_sum += masses[7];
                moment += centres[7] * masses[7];
            }
            for k in i..8 {
                if k == 7 || masses[k] > 0.0 {
                    let r = axes[i].cross(&(centres[k] - origins[i]));
                    inertia_diag[i] += masses[k] * r.norm_squared();
                }
            }
            // τ_g,i = −z_i · ((S_i − M_i o_i) × m g) with S_i = Σ m_k c_k: holds the arm still.
            let lever = moment - origins[i] * m_sum;
            gravity[i] = -axes[i].dot(&lever.cross(&self.gravity));
        }
        Kinematics {
            pose: Pose {
                position: tcp,
                orientation,
            },
            jacobian,
            axes,
            origins,
            inertia_diag,
            gravity,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ready_pose_flange_position() {
        let p = Panda::new();
        let k = p.kinematics(&Vector7::from(PANDA_READY));
        // Expected values from an independent 4x4 homogeneous-matrix product of Franka's DH table
        // (module doc): flange at (0.30689, 0, 0.59028) m pointing down; with the hand's
        // 0.1034 m the TCP is at z = 0.48688 m, the end-effector position commonly quoted for
        // Franka's ready pose (O_T_EE ≈ [0.307, 0, 0.487]).
        assert!(
            (k.pose.position - Vector3::new(0.30689, 0.0, 0.59028)).norm() < 1e-4,
            "{}",
            k.pose.position
        );
        let z = k.pose.orientation * Vector3::z();
        assert!((z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9, "{z}");
        let h = Panda::with_hand().forward_kinematics(&Vector7::from(PANDA_READY));
        assert!(
            (h.position - Vector3::new(0.30689, 0.0, 0.48688)).norm() < 1e-4,
            "{}",
            h.position
        );
    }

    #[test]
    fn zero_pose_is_straight_up() {
        // q = 0: x = 0.0825 − 0.0825 + 0.088 = 0.088, z = 0.333 + 0.316 + 0.384 − 0.107 = 0.926.
        let k = Panda::new().kinematics(&Vector7::zeros());
        assert!(
            (k.pose.position - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-12,
            "{}",
            k.pose.position
        );
    }

    #[test]
    fn gravity_torque_matches_potential_energy_gradient() {
        let p = Panda::with_hand();
        let q = Vector7::from([0.3, -0.5, 0.2, -2.0, 0.4, 1.5, 0.1]);
        let energy = |q: &Vector7| {
            let k = p.kinematics(q);
            let mut e = 0.0;
            for i in 0..7 {
                let c = (k.origins[i] + k.origins[i + 1]) * 0.5;
                e -= p.link_masses[i] * c.dot(&p.gravity);
            }
            e - p.tool_mass * k.pose.position.dot(&p.gravity)
        };
        let g = p.kinematics(&q).gravity;
        for i in 0..7 {
            let h = 1e-6;
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            let fd = (energy(&qp) - energy(&qm)) / (2.0 * h);
            assert!((fd - g[i]).abs() < 1e-6, "joint {i}: {fd} vs {}", g[i]);
        }
    }
}
