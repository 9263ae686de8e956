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
use crate::rbd::{Chain, ControlTerms, Workspace};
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

/// Distance from the UR5's flange (`tool0`) to the TCP of its gripper along z (metres), of the
/// order of a Robotiq 2F-85's fingertip centre.
pub const UR5_GRIPPER_TCP_D: f64 = 0.12;

/// The UR5's home configuration (rad): elbow up, wrist down, the TCP at the Panda's home TCP
/// pose ([`PANDA_READY`]'s: (0.307, 0, 0.487) m, pointing down, x forward). Found by the damped
/// least-squares inverse kinematics of `tandem-sim` (`reach::solve_ik`) from
/// [0, −1.9, 1.9, −π/2, −π/2, 0]; `tandem-sim`'s tests check it.
pub const UR5_HOME: [f64; 7] = [
    -0.363437, -1.919035, 1.383459, -1.035231, -1.570801, -0.363433, 0.0,
];

/// Where Baxter's left shoulder (the `left_s1` joint) is placed in the world (metres).
pub const BAXTER_SHOULDER: [f64; 3] = [0.0, 0.0, 0.45];

/// Baxter's left arm's home configuration (rad), the TCP at the Panda's home TCP pose, found like
/// [`UR5_HOME`] from Baxter's neutral pose [0, −0.55, 0, 0.75, 0, 1.26, 0].
pub const BAXTER_HOME: [f64; 7] = [0.0, -1.928391, 0.0, 1.744558, 0.0, 1.754629, 0.0];

/// Baxter's neutral pose (rad), Rethink's `neutral` arm configuration; the posture at which the
/// shoulder counterbalance of [`Robot::baxter_left`] is sized.
pub const BAXTER_NEUTRAL: [f64; 7] = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0];

/// The share of the shoulder's (`left_s1`) gravity torque at [`BAXTER_NEUTRAL`] that Baxter's
/// counterbalance springs carry in tandem's model of them. Rethink does not publish the springs'
/// constants (its firmware adds their torque from an "internal spring model" to the KDL gravity
/// compensation, SDK wiki "Gravity Compensation"); without them the shipped URDF's arm needs
/// 50.2 N m at `left_s1` to hold the neutral pose, the joint's whole 50 N m rating.
pub const BAXTER_SPRING_SHARE: f64 = 0.8;

/// The Panda's workspace radius around its shoulder for tracked motions (metres, about 0.82 of
/// its 0.855 m maximum reach); [`Robot::reach`] scales it for other arms.
pub const PANDA_REACH: f64 = 0.70;
/// The Panda's workspace radius for grasping (metres); [`Robot::grasp_reach`].
pub const PANDA_GRASP_REACH: f64 = 0.76;

/// [`Robot::arm_length`] of the Panda (computed once).
fn panda_arm_length() -> f64 {
    static L: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    *L.get_or_init(|| Robot::panda().arm_length())
}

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
    /// Placement of the chain's root link in the world (world ← root). The chain is kept in world
    /// coordinates: the placement is folded into the first joint's origin ([`Robot::placed`]),
    /// so the tool pose, the Jacobian's linear and angular rows and J̇ q̇ come out in the world
    /// frame and gravity is the world's (0, 0, −9.81), for the controller's model and for every
    /// copy of the chain (the simulated plant) alike. Identity for the Panda, whose base frame is
    /// the world frame.
    pub base: Isometry3<f64>,
    /// A passive gravity counterbalance (spring) on one joint, if the arm has one (Baxter's
    /// shoulder): its torque is part of [`Kinematics::gravity`], so the motors supply only the rest.
    pub counterbalance: Option<Counterbalance>,
}

/// A passive counterbalance on joint `joint`: a (zero-length) spring mechanism whose torque on the
/// joint is `a cos q_j + b sin q_j` (N m), the form of the gravity torque of a body turning about a
/// horizontal axis, so that it can cancel a share of the arm's weight over the joint's whole range
/// (Rivin, *Mechanical design of robots*, 1988, ch. 4, spring balancing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Counterbalance {
    /// The joint (index in the chain).
    pub joint: usize,
    /// Coefficient of cos q_j (N m).
    pub a: f64,
    /// Coefficient of sin q_j (N m).
    pub b: f64,
}

impl Counterbalance {
    /// The counterbalance that carries `share` of the gravity torque of joint `joint` when the
    /// other joints are at `posture` (fitted exactly: with the joint's axis horizontal that
    /// torque is `a cos q + b sin q`, sampled at q = 0 and q = π/2).
    pub fn fitted(chain: &Chain, joint: usize, posture: &Vector7, share: f64) -> Self {
        let n = chain.dof();
        let mut ws = chain.workspace();
        let mut g = vec![0.0; n];
        let mut q = posture.as_slice()[..n].to_vec();
        let mut at = |x: f64| {
            q[joint] = x;
            chain.gravity_torque(&q, &mut ws, &mut g);
            g[joint]
        };
        let (a, b) = (at(0.0), at(std::f64::consts::FRAC_PI_2));
        Self {
            joint,
            a: share * a,
            b: share * b,
        }
    }

    /// The passive torque at q (N m, on [`Counterbalance::joint`] only).
    pub fn torque(&self, q: &Vector7) -> Vector7 {
        let mut t = Vector7::zeros();
        if self.joint < MAX_DOF {
            let (s, c) = q[self.joint].sin_cos();
            t[self.joint] = self.a * c + self.b * s;
        }
        t
    }

    /// The same counterbalance with its torque scaled by `factor` (a spring that is stiffer or
    /// softer than modelled).
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            a: self.a * factor,
            b: self.b * factor,
            ..*self
        }
    }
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
            base: Isometry3::identity(),
            counterbalance: None,
        })
    }

    /// The robot with its root link placed at `base` in the world (world ← root), replacing the
    /// current placement: the first joint's origin becomes `base · base_old⁻¹ · origin`.
    pub fn placed(mut self, base: Isometry3<f64>) -> Self {
        let delta = base * self.base.inverse();
        if let Some(j) = self.chain.joints.first_mut() {
            j.origin = delta * j.origin;
        }
        self.base = base;
        self
    }

    /// The centre of the arm's workspace: the world position of the second joint's origin (the
    /// shoulder, for the Panda its joint-2 axis at (0, 0, 0.333) m) at home; the first joint's
    /// origin for a one-joint chain.
    pub fn shoulder(&self) -> Vector3<f64> {
        let j = &self.chain.joints;
        match j.get(1) {
            None => j[0].origin.translation.vector,
            Some(j1) => {
                // The first joint's motion at home, then the second joint's origin (no allocation).
                let motion = match j[0].kind {
                    crate::rbd::JointKind::Revolute => {
                        Isometry3::rotation(j[0].axis * self.home[0])
                    }
                    crate::rbd::JointKind::Prismatic => {
                        Isometry3::translation(0.0, 0.0, 0.0)
                            * Translation3::from(j[0].axis * self.home[0])
                    }
                };
                (j[0].origin * motion * j1.origin).translation.vector
            }
        }
    }

    /// The length of the arm from the shoulder ([`Robot::shoulder`]) to the tool centre point:
    /// the sum of the distances between successive joint origins past the shoulder, the tip
    /// offset and the tool (metres; an upper bound of the distance the tool can get from the
    /// shoulder; 1.090 m for the Panda with its hand).
    pub fn arm_length(&self) -> f64 {
        let j = &self.chain.joints;
        let links: f64 = j
            .iter()
            .skip(2)
            .map(|j| j.origin.translation.vector.norm())
            .sum();
        links
            + (self.chain.tip_offset * self.tool)
                .translation
                .vector
                .norm()
    }

    /// Targets farther than this from the shoulder are pulled back onto this sphere (metres):
    /// beyond it the arm is nearly stretched, close to the elbow singularity, where small tool
    /// speeds need large joint speeds and braking is slow. [`PANDA_REACH`] for the Panda, scaled
    /// by [`Robot::arm_length`] for the others.
    pub fn reach(&self) -> f64 {
        PANDA_REACH * self.arm_length() / panda_arm_length()
    }

    /// The reach allowed for grasping the shoe (metres from the shoulder, slow and settling
    /// motions): [`PANDA_GRASP_REACH`] for the Panda, scaled like [`Robot::reach`].
    pub fn grasp_reach(&self) -> f64 {
        PANDA_GRASP_REACH * self.arm_length() / panda_arm_length()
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

    /// The Universal Robots UR5 (`base_link` → `tool0`), its base at the world origin (where the
    /// Panda's is), with a gripper whose TCP is [`UR5_GRIPPER_TCP_D`] along `tool0`'s z and turned
    /// −π/2 about it, so that at home the TCP has the Panda's home orientation (pointing down, x
    /// forward). Home: elbow up, the TCP at the Panda's home TCP ([`UR5_HOME`]).
    pub fn ur5() -> Result<Self> {
        let tool = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, UR5_GRIPPER_TCP_D),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_2),
        );
        let mut r = Self::new(Chain::ur5(), tool, Vector7::from(UR5_HOME))?;
        r.armature = Vector7::from([0.3, 0.3, 0.2, 0.05, 0.05, 0.05, 0.0]);
        Ok(r)
    }

    /// Baxter's left arm (`base` → `left_gripper`, the electric gripper's finger centre), placed
    /// so that the arm's mount faces the world's +x (Baxter's `base` turned −π/4 about z: the
    /// left arm is mounted at +π/4 on the torso) and its shoulder ([`Robot::shoulder`], the
    /// `left_s1` joint) sits at [`BAXTER_SHOULDER`], 0.12 m above the Panda's: from there the
    /// gripper pointing down reaches the foot, the stand and the user's hand with the wrist
    /// inside its limits. The tool is `left_gripper` turned π about z, so that at home the TCP
    /// has the Panda's home orientation. Home: [`BAXTER_HOME`]. The shoulder's counterbalance
    /// springs carry [`BAXTER_SPRING_SHARE`] of `left_s1`'s gravity torque at [`BAXTER_NEUTRAL`]
    /// ([`Counterbalance`]).
    pub fn baxter_left() -> Result<Self> {
        let tool = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
        );
        let mut r = Self::new(Chain::baxter_left(), tool, Vector7::from(BAXTER_HOME))?;
        r.armature = Vector7::from([0.3, 0.3, 0.2, 0.2, 0.05, 0.05, 0.05]);
        let turn = Isometry3::rotation(Vector3::z() * -std::f64::consts::FRAC_PI_4);
        let r = r.placed(turn);
        let shift = Vector3::from(BAXTER_SHOULDER) - r.shoulder();
        let mut r = r.placed(Translation3::from(shift) * turn);
        r.counterbalance = Some(Counterbalance::fitted(
            &r.chain,
            1,
            &Vector7::from(BAXTER_NEUTRAL),
            BAXTER_SPRING_SHARE,
        ));
        Ok(r)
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
            RobotSpec::Ur5 => Self::ur5().map_err(map)?,
            RobotSpec::BaxterLeft => Self::baxter_left().map_err(map)?,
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
    /// Gravity torque g(q) (Nm): the torque the motors give to hold the arm still (the weight's,
    /// less a [`Counterbalance`]'s passive torque if the arm has one).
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
    terms: ControlTerms,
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
            terms: ControlTerms::new(n),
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
        self.robot
            .chain
            .tool_pose(&q.as_slice()[..n], &self.robot.tool, &mut self.ws)
    }

    /// The tool pose and geometric Jacobian at q (what inverse kinematics needs).
    pub fn pose_and_jacobian(&mut self, q: &Vector7) -> (Pose, Jacobian) {
        let n = self.dof();
        let iso = self.robot.chain.frame_jacobian(
            &q.as_slice()[..n],
            &self.robot.tool,
            &mut self.ws,
            &mut self.j,
        );
        let pose = iso;
        let mut jac = Jacobian::zeros();
        jac.as_mut_slice()[..6 * n].copy_from_slice(&self.j);
        (pose, jac)
    }

    /// Everything at (q, q̇): pose, J, J̇ q̇, M, C q̇ + g and g. Non-finite inputs give non-finite
    /// outputs (the controller checks).
    pub fn kinematics(&mut self, q: &Vector7, dq: &Vector7) -> Kinematics {
        let n = self.dof();
        let (qs, vs) = (&q.as_slice()[..n], &dq.as_slice()[..n]);
        let t = &mut self.terms;
        let iso = self
            .robot
            .chain
            .control_terms(qs, vs, &self.robot.tool, &mut self.ws, t);
        let mut jacobian = Jacobian::zeros();
        jacobian.as_mut_slice()[..6 * n].copy_from_slice(&t.jacobian);
        let mut mass = MassMatrix::identity();
        for c in 0..n {
            for r in 0..n {
                mass[(r, c)] = t.mass[c * n + r];
            }
            mass[(c, c)] += self.robot.armature[c];
        }
        let mut nle = Vector7::zeros();
        nle.as_mut_slice()[..n].copy_from_slice(&t.nle);
        let mut gravity = Vector7::zeros();
        gravity.as_mut_slice()[..n].copy_from_slice(&t.gravity);
        if let Some(cb) = &self.robot.counterbalance {
            let passive = cb.torque(q);
            nle -= passive;
            gravity -= passive;
        }
        Kinematics {
            pose: iso,
            jacobian,
            bias_accel: t.bias,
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
            (p.translation.vector - Vector3::new(0.30689, 0.0, 0.48688)).norm() < 1e-4,
            "{}",
            p.translation.vector
        );
        let z = p.rotation * Vector3::z();
        assert!((z - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9, "{z}");
    }

    #[test]
    fn baxters_springs_carry_their_share_of_the_shoulders_gravity_torque() {
        let r = Robot::baxter_left().unwrap();
        let neutral = Vector7::from(BAXTER_NEUTRAL);
        let mut with = ArmModel::new(r.clone());
        let mut without = ArmModel::new(Robot {
            counterbalance: None,
            ..r
        });
        for q1 in [-1.5, -0.55, 0.0, 0.8] {
            let mut q = neutral;
            q[1] = q1;
            let g0 = without.kinematics(&q, &Vector7::zeros()).gravity;
            let g = with.kinematics(&q, &Vector7::zeros()).gravity;
            assert!(
                (g[1] - (1.0 - BAXTER_SPRING_SHARE) * g0[1]).abs() < 1e-9 * g0[1].abs().max(1.0),
                "q1 {q1}: {} vs {}",
                g[1],
                g0[1]
            );
            for i in [0, 2, 3, 4, 5, 6] {
                assert_eq!(g[i], g0[i]);
            }
        }
        assert!(Robot::panda().counterbalance.is_none());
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

    #[test]
    fn panda_workspace_is_unchanged() {
        let p = Robot::panda();
        assert_eq!(p.base, Isometry3::identity());
        assert!((p.shoulder() - Vector3::new(0.0, 0.0, 0.333)).norm() < 1e-12);
        assert!((p.reach() - 0.70).abs() < 1e-12);
        assert!((p.grasp_reach() - 0.76).abs() < 1e-12);
        for r in [Robot::ur5().unwrap(), Robot::baxter_left().unwrap()] {
            assert!(r.reach() > 0.7 && r.reach() < 0.85, "{}", r.reach());
            assert!(r.grasp_reach() > r.reach());
        }
    }

    #[test]
    fn placement_moves_kinematics_and_keeps_gravity_in_the_world() {
        // A placed arm is the unplaced one seen from the world: tool pose T_base · T(q), the
        // Jacobian's rows rotated, J̇ q̇ rotated, and the dynamics those of the unplaced arm under
        // the world's gravity turned into its root frame.
        let r0 = Robot::from_spec(&RobotSpec::BaxterLeft)
            .unwrap()
            .placed(Isometry3::identity());
        let base = Isometry3::from_parts(
            Translation3::new(-0.3, 0.2, 0.1),
            UnitQuaternion::from_euler_angles(0.2, -0.3, 0.7),
        );
        let r1 = r0.clone().placed(base);
        assert_eq!(r1.base, base);
        let (mut m0, mut m1) = (ArmModel::new(r0.clone()), ArmModel::new(r1));
        let q = r0.home + Vector7::from([0.1, -0.2, 0.3, 0.1, -0.1, 0.2, 0.1]);
        let dq = Vector7::from([0.3, -0.2, 0.5, 0.4, -0.6, 0.2, 0.7]);
        let (k0, k1) = (m0.kinematics(&q, &dq), m1.kinematics(&q, &dq));
        let rot = base.rotation;
        assert!(
            (k1.pose.translation.vector
                - base
                    .transform_point(&k0.pose.translation.vector.into())
                    .coords)
                .norm()
                < 1e-12
        );
        assert!(k1.pose.rotation.angle_to(&(rot * k0.pose.rotation)) < 1e-9);
        for c in 0..7 {
            let (a, b) = (k0.jacobian.column(c), k1.jacobian.column(c));
            let lin = rot * Vector3::new(a[0], a[1], a[2]);
            let ang = rot * Vector3::new(a[3], a[4], a[5]);
            assert!((lin - Vector3::new(b[0], b[1], b[2])).norm() < 1e-12);
            assert!((ang - Vector3::new(b[3], b[4], b[5])).norm() < 1e-12);
        }
        let (b0, b1) = (k0.bias_accel, k1.bias_accel);
        let lin = rot * Vector3::new(b0[0], b0[1], b0[2]);
        assert!((lin - Vector3::new(b1[0], b1[1], b1[2])).norm() < 1e-10);
        assert!((k0.mass - k1.mass).norm() < 1e-10);
        let mut r_g = r0.clone();
        r_g.chain.gravity = rot.inverse() * Vector3::new(0.0, 0.0, -9.81);
        let k_g = ArmModel::new(r_g).kinematics(&q, &dq);
        assert!((k_g.gravity - k1.gravity).norm() < 1e-10);
        assert!((k_g.nle - k1.nle).norm() < 1e-10);
        // Placing again replaces the placement.
        let back = m1.robot.clone().placed(Isometry3::identity());
        assert!(
            (back.chain.joints[0].origin.translation.vector
                - r0.chain.joints[0].origin.translation.vector)
                .norm()
                < 1e-12
        );
    }
}
