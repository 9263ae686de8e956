//! The controller's model of the arm: a serial chain loaded from URDF ([`crate::rbd::Chain`]), a
//! tool centre point, joint limits and a home configuration, evaluated into everything the
//! operational-space controller needs at one joint state ([`Kinematics`]): tool pose, geometric
//! Jacobian J, the bias acceleration J̇ q̇, the joint-space mass matrix M(q) (CRBA), the nonlinear
//! effects C(q, q̇) q̇ + g(q) and the gravity torque g(q) (RNEA), all from Featherstone's
//! algorithms (*Rigid Body Dynamics Algorithms*, 2008).
//!
//! Joint-space vectors have a fixed capacity of [`MAX_DOF`] = 7 (nalgebra's stack types, so the
//! 1 kHz loop does not allocate): an arm with n < 7 joints (the UR5 has 6) uses the first n
//! entries; the others are inert (zero Jacobian column, unit mass-matrix diagonal, zero torque,
//! zero limits).
//!
//! This is a *model*: the controller gets the nominal one, the simulated plant of `tandem-sim` a
//! perturbed copy (masses, inertias, centres of mass, payload, friction).

use nalgebra::{
    Isometry3, Matrix6, SMatrix, SVector, Translation3, UnitQuaternion, Vector3, Vector6,
};

use crate::error::{ControlError, Result};
use crate::pose::Pose;
use crate::rbd::{Chain, Workspace};
use crate::urdf::RobotSpec;

/// Capacity of the joint-space vectors: the largest number of joints a [`Robot`] may have.
pub const MAX_DOF: usize = 7;
/// A vector of joint values (rad, rad/s or Nm), capacity [`MAX_DOF`].
pub type Vector7 = SVector<f64, MAX_DOF>;
/// The 6 x 7 geometric Jacobian (rows: linear velocity, then angular velocity, base frame).
pub type Jacobian = SMatrix<f64, 6, MAX_DOF>;
/// The joint-space mass matrix, 7 x 7 (inert joints have a unit diagonal).
pub type MassMatrix = SMatrix<f64, MAX_DOF, MAX_DOF>;

/// Distance from the Panda's flange (`panda_link8`) to the Franka Hand's fingertip centre (TCP)
/// along z (metres); the hand is also rotated by −π/4 about z (Franka documentation).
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

/// Joint limits (entries beyond the arm's joints are zero, velocity limits one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limits (rad or m).
    pub q_min: Vector7,
    /// Upper position limits.
    pub q_max: Vector7,
    /// Velocity limits, symmetric (rad/s or m/s).
    pub dq_max: Vector7,
    /// Torque limits, symmetric (Nm or N).
    pub tau_max: Vector7,
}

impl JointLimits {
    /// The limits of a chain's joints as its URDF gives them (continuous joints: ±1e9 rad).
    pub fn of_chain(chain: &Chain) -> Self {
        let mut l = JointLimits {
            q_min: Vector7::zeros(),
            q_max: Vector7::zeros(),
            dq_max: Vector7::from_element(1.0),
            tau_max: Vector7::zeros(),
        };
        for (i, j) in chain.joints.iter().enumerate().take(MAX_DOF) {
            l.q_min[i] = j.lower.max(-1e9);
            l.q_max[i] = j.upper.min(1e9);
            l.dq_max[i] = j.velocity;
            l.tau_max[i] = j.effort;
        }
        l
    }

    /// Whether the first `dof` joints of q are within the position limits (inclusive).
    pub fn contains(&self, q: &Vector7, dof: usize) -> bool {
        (0..dof).all(|i| q[i] >= self.q_min[i] && q[i] <= self.q_max[i])
    }

    /// The middle of the position range of each joint.
    pub fn middle(&self) -> Vector7 {
        (self.q_min + self.q_max) * 0.5
    }
}

/// An arm: its chain (kinematics and nominal dynamics), tool centre point, limits and home
/// configuration.
#[derive(Debug, Clone)]
pub struct Robot {
    /// The chain, root (base) to tip link.
    pub chain: Chain,
    /// The tool centre point in the tip link's frame.
    pub tool: Isometry3<f64>,
    /// Joint limits (from the URDF).
    pub limits: JointLimits,
    /// Home configuration (first `dof` entries).
    pub home: Vector7,
    /// Reflected rotor inertia (armature) of each joint, kg m², on the mass-matrix diagonal.
    pub armature: Vector7,
}

impl Robot {
    /// An arm from a chain, a tool frame and a home configuration; checks that the chain has at
    /// most [`MAX_DOF`] joints and that home is within the limits.
    pub fn new(chain: Chain, tool: Isometry3<f64>, home: Vector7) -> Result<Self> {
        let n = chain.dof();
        if n == 0 || n > MAX_DOF {
            return Err(ControlError::InvalidParameter {
                name: "chain",
                reason: format!(
                    "{} ({} -> {}) has {n} joints; tandem controls 1..={MAX_DOF}",
                    chain.name, chain.root, chain.tip
                ),
            });
        }
        let limits = JointLimits::of_chain(&chain);
        let mut home = home;
        for i in n..MAX_DOF {
            home[i] = 0.0;
        }
        if !limits.contains(&home, n) {
            return Err(ControlError::InvalidParameter {
                name: "home",
                reason: format!("outside the joint limits: {:?}", &home.as_slice()[..n]),
            });
        }
        Ok(Self {
            chain,
            tool,
            limits,
            home,
            armature: Vector7::zeros(),
        })
    }

    /// The Franka Emika Panda from the shipped URDF (`panda_link0` → `panda_link8`, hand and
    /// fingers merged into the last body) with the Franka Hand's TCP, at the ready pose, with
    /// reflected rotor inertias of 0.1–0.4 kg m² per joint (the order of magnitude identified for
    /// the Panda's gear motors by Gaz et al., "Dynamic identification of the Franka Emika Panda
    /// robot with retrieval of feasible parameters using penalty-based optimization", RA-L 2019).
    pub fn panda() -> Self {
        let tool = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, PANDA_HAND_TCP_D),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_4),
        );
        let mut r = Self::new(Chain::panda(), tool, Vector7::from(PANDA_READY))
            .expect("the shipped Panda URDF has 7 joints and the ready pose is within its limits");
        r.armature = Vector7::from([0.4, 0.4, 0.3, 0.3, 0.1, 0.1, 0.05]);
        r
    }

    /// An arm from a [`RobotSpec`] (`panda`, `ur5`, `baxter-left` or `FILE.urdf:ROOT:TIP`): the
    /// shipped ones with their usual tool and home; a file's with the tip link as tool and the
    /// middle of the joint ranges as home.
    pub fn from_spec(spec: &RobotSpec) -> std::result::Result<Self, crate::urdf::UrdfError> {
        let map = |e: ControlError| crate::urdf::UrdfError::Spec {
            spec: format!("{spec:?}"),
            reason: e.to_string(),
        };
        Ok(match spec {
            RobotSpec::Panda => Self::panda(),
            RobotSpec::Ur5 => {
                // Elbow up, tool pointing down, in front of the base.
                let home = Vector7::from([0.0, -1.9, 1.9, -1.571, -1.571, 0.0, 0.0]);
                let mut r = Self::new(Chain::ur5(), Isometry3::identity(), home).map_err(map)?;
                r.armature = Vector7::from([0.3, 0.3, 0.2, 0.05, 0.05, 0.05, 0.0]);
                r
            }
            RobotSpec::BaxterLeft => {
                let home = Vector7::from([0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0]);
                let mut r =
                    Self::new(Chain::baxter_left(), Isometry3::identity(), home).map_err(map)?;
                r.armature = Vector7::from([0.3, 0.3, 0.2, 0.2, 0.05, 0.05, 0.05]);
                r
            }
            RobotSpec::File { .. } => {
                let chain = spec.load()?;
                let mid = JointLimits::of_chain(&chain).middle();
                Self::new(chain, Isometry3::identity(), mid).map_err(map)?
            }
        })
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.chain.dof()
    }
}

/// Everything the controller needs at one joint state (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Tool centre point pose in the base frame.
    pub pose: Pose,
    /// Geometric Jacobian of the tool centre point (6 x 7, base-frame axes).
    pub jacobian: Jacobian,
    /// J̇ q̇: the tool's acceleration at q̈ = 0 (linear m/s², angular rad/s²).
    pub bias_accel: Vector6<f64>,
    /// Joint-space mass matrix M(q) with the armature on its diagonal (kg m²).
    pub mass: MassMatrix,
    /// Nonlinear effects C(q, q̇) q̇ + g(q) (Nm).
    pub nle: Vector7,
    /// Gravity torque g(q) (Nm): the torque that holds the arm still.
    pub gravity: Vector7,
    /// Number of joints.
    pub dof: usize,
}

/// A [`Robot`] with the workspace of its algorithms: evaluates [`Kinematics`] without allocating.
#[derive(Debug, Clone)]
pub struct ArmModel {
    /// The robot (its chain includes the payload set by [`ArmModel::set_payload`]).
    pub robot: Robot,
    base: Chain,
    payload: Option<(f64, Vector3<f64>)>,
    ws: Workspace,
    m: Vec<f64>,
    j: Vec<f64>,
}

impl ArmModel {
    /// The model of `robot`.
    pub fn new(robot: Robot) -> Self {
        let n = robot.dof();
        let ws = robot.chain.workspace();
        Self {
            base: robot.chain.clone(),
            payload: None,
            robot,
            ws,
            m: vec![0.0; n * n],
            j: vec![0.0; 6 * n],
        }
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.robot.dof()
    }

    /// Sets (or, with `None`, removes) the payload held at the tool: mass (kg) and centre of mass
    /// in the tool frame (metres), a point mass; the chain's last body carries it from now on.
    pub fn set_payload(&mut self, payload: Option<(f64, Vector3<f64>)>) {
        self.payload =
            payload.filter(|(m, c)| *m > 0.0 && m.is_finite() && c.iter().all(|x| x.is_finite()));
        self.robot.chain = match self.payload {
            Some((m, c)) => {
                let c_tip = self.robot.tool.transform_point(&c.into()).coords;
                self.base.with_payload(m, c_tip, nalgebra::Matrix3::zeros())
            }
            None => self.base.clone(),
        };
    }

    /// The payload set by [`ArmModel::set_payload`].
    pub fn payload(&self) -> Option<(f64, Vector3<f64>)> {
        self.payload
    }

    /// The tool pose at q (forward kinematics only).
    pub fn tool_pose(&mut self, q: &Vector7) -> Pose {
        let n = self.dof();
        let iso = self
            .robot
            .chain
            .tool_pose(&q.as_slice()[..n], &self.robot.tool, &mut self.ws);
        Pose::new(iso.translation.vector, iso.rotation)
    }

    /// The tool pose and geometric Jacobian at q (what inverse kinematics needs).
    pub fn pose_and_jacobian(&mut self, q: &Vector7) -> (Pose, Jacobian) {
        let n = self.dof();
        let pose = self.tool_pose(q);
        self.robot.chain.frame_jacobian(
            &q.as_slice()[..n],
            &self.robot.tool,
            &mut self.ws,
            &mut self.j,
        );
        let mut jac = Jacobian::zeros();
        jac.as_mut_slice()[..6 * n].copy_from_slice(&self.j);
        (pose, jac)
    }

    /// Everything at (q, q̇): pose, J, J̇ q̇, M, C q̇ + g and g. Non-finite inputs give non-finite
    /// outputs (the controller checks).
    pub fn kinematics(&mut self, q: &Vector7, dq: &Vector7) -> Kinematics {
        let n = self.dof();
        let (qs, vs) = (&q.as_slice()[..n], &dq.as_slice()[..n]);
        let (pose, jacobian) = self.pose_and_jacobian(q);
        let chain = &self.robot.chain;
        let bias_accel = chain.bias_acceleration(qs, vs, &self.robot.tool, &mut self.ws);
        chain.crba(qs, &mut self.ws, &mut self.m);
        let mut mass = MassMatrix::identity();
        for c in 0..n {
            for r in 0..n {
                mass[(r, c)] = self.m[c * n + r];
            }
            mass[(c, c)] += self.robot.armature[c];
        }
        let mut nle = Vector7::zeros();
        chain.nonlinear_effects(qs, vs, &mut self.ws, &mut nle.as_mut_slice()[..n]);
        let mut gravity = Vector7::zeros();
        chain.gravity_torque(qs, &mut self.ws, &mut gravity.as_mut_slice()[..n]);
        Kinematics {
            pose,
            jacobian,
            bias_accel,
            mass,
            nle,
            gravity,
            dof: n,
        }
    }
}

/// Λ⁻¹ = J M⁻¹ Jᵀ for a Kinematics (6 x 6), with M⁻¹ Jᵀ; `None` if M is not positive definite.
pub(crate) fn inverse_task_inertia(
    kin: &Kinematics,
) -> Option<(Matrix6<f64>, SMatrix<f64, MAX_DOF, 6>)> {
    let chol = kin.mass.cholesky()?;
    let m_inv_jt = chol.solve(&kin.jacobian.transpose());
    Some((kin.jacobian * m_inv_jt, m_inv_jt))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panda_ready_pose_matches_franka() {
        // Franka's ready pose: flange at (0.30689, 0, 0.59028) m pointing down (an independent
        // product of Franka's DH table); with the hand's 0.1034 m the TCP is at z = 0.48688 m, the
        // end-effector position commonly quoted for the ready pose (O_T_EE ≈ [0.307, 0, 0.487]).
        let mut m = ArmModel::new(Robot::panda());
        let p = m.tool_pose(&Vector7::from(PANDA_READY));
        assert!(
            (p.position - Vector3::new(0.30689, 0.0, 0.48688)).norm() < 1e-4,
            "{}",
            p.position
        );
        let z = p.orientation * Vector3::z();
        assert!((z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9, "{z}");
    }

    #[test]
    fn mass_matrix_is_padded_and_positive_definite() {
        let mut m = ArmModel::new(Robot::panda());
        let q = Vector7::from(PANDA_READY);
        let k = m.kinematics(&q, &Vector7::zeros());
        assert!(k.mass.cholesky().is_some());
        assert!((k.mass - k.mass.transpose()).norm() < 1e-12);
        // With q̇ = 0 the nonlinear effects are the gravity torque.
        assert!((k.nle - k.gravity).norm() < 1e-12);
        assert!(k.bias_accel.norm() < 1e-12);
        let ur5 = Robot::from_spec(&RobotSpec::Ur5).unwrap();
        let mut u = ArmModel::new(ur5);
        let k = u.kinematics(&u.robot.home.clone(), &Vector7::zeros());
        assert_eq!(k.dof, 6);
        assert_eq!(k.mass[(6, 6)], 1.0);
        assert_eq!(k.jacobian.column(6).norm(), 0.0);
    }
}
