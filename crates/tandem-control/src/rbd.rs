//! Rigid-body kinematics and dynamics of a serial chain (Featherstone, *Rigid Body Dynamics
//! Algorithms*, Springer 2008), for any number of revolute or prismatic joints, allocation-free.
//!
//! The algorithms:
//! - forward kinematics and the geometric Jacobian of a tool frame (chapter 4 notation; Jacobian
//!   in the root frame's axes at the tool point, Pinocchio's `LOCAL_WORLD_ALIGNED`), its time
//!   derivative and the bias acceleration `J̇ q̇`;
//! - inverse dynamics by the recursive Newton–Euler algorithm (RNEA, Table 5.1),
//!   `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)`, with gravity entered as a base acceleration `a₀ = −g`
//!   (section 5.3);
//! - the joint-space inertia matrix by the composite-rigid-body algorithm (CRBA, Table 6.2);
//! - forward dynamics by the articulated-body algorithm (ABA, Table 7.1), O(n);
//! - kinetic energy `½ q̇ᵀ M q̇` (summed over bodies as `½ vᵀ I v`) and the potential energy of
//!   gravity `−Σ m gᵀ c` (the total energy is conserved by the free motion).
//!
//! Spatial quantities are kept as pairs of 3-vectors in body coordinates, `(ω, v)` for motions
//! (angular; linear velocity of the body frame's origin) and `(n, f)` for forces (moment about
//! the body frame's origin; force). A coordinate transform is a rotation `R` (the child's axes in
//! the parent frame) and a translation `p` (the child's origin in the parent frame); no 6×6 matrix
//! is ever formed. Rigid-body inertias are `(m, h = m c, I_o)` with `I_o` about the body frame's
//! origin; articulated inertias (chapter 7) are three 3×3 blocks `[[A, B], [Bᵀ, C]]`, the rigid
//! body being `A = I_o`, `B = [h]×`, `C = m 1`.
//!
//! No per-chain constant is cached anywhere: the public fields of [`Chain`] are always the model
//! (editing them, e.g. for a perturbed plant, needs no refresh), and a [`Workspace`] serves any
//! chain with the same number of joints. Axes along ±x, ±y or ±z take a cheaper joint transform.
//!
//! All per-body buffers live in a [`Workspace`] made once by [`Chain::workspace`]; no algorithm
//! call allocates. Slices in and out: `q`, `v` (= q̇), `a` (= q̈), `tau` of length
//! [`Chain::dof`]; matrices column-major (`M` n×n, `J` 6×n), so a caller may pass
//! `SMatrix::<f64, 6, 7>::as_mut_slice()` or a `DMatrix`'s slice.
//!
//! # Panics
//! Every algorithm asserts once, at its top, that the slice lengths and the workspace match the
//! chain (a programming error, cheap to check); it never panics otherwise and never allocates.

// Index loops over the parallel per-body arrays read like the book's tables.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6};

/// Kind of a moving joint (URDF `revolute` and `continuous` are both [`JointKind::Revolute`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, `q` in radians, torque in N·m.
    Revolute,
    /// Translation along the axis, `q` in metres, force in N.
    Prismatic,
}

/// One moving joint of a chain: the fixed placement of its frame in the parent body frame and its
/// motion subspace `S` (Featherstone chapter 4: `S = (axis; 0)` revolute, `(0; axis)` prismatic).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Name of the joint (URDF).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Parent body frame → joint frame at `q = 0` (fixed joints between the bodies folded in).
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Lower position limit (rad or m; `-inf` for a continuous joint).
    pub lower: f64,
    /// Upper position limit (rad or m; `+inf` for a continuous joint).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s).
    pub velocity: f64,
    /// Effort limit (N·m or N).
    pub effort: f64,
}

/// Rigid-body inertia of one body of the chain: mass, centre of mass and rotational inertia about
/// the centre of mass (the spatial rigid-body inertia of Featherstone section 2.13 is built from
/// these).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyInertia {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, body-frame axes (kg·m²).
    pub inertia: Matrix3<f64>,
}

impl BodyInertia {
    /// A body with no mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// Rotational inertia about the body frame's origin: `I_o = I_c + m (|c|² 1 − c cᵀ)`
    /// (parallel-axis theorem).
    pub fn inertia_about_origin(&self) -> Matrix3<f64> {
        let c = self.com;
        self.inertia + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * self.mass
    }

    /// The same body seen from another frame: `pose` is the placement of this body's frame in the
    /// new frame (COM transformed, inertia rotated `R I Rᵀ`).
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix().into_inner();
        Self {
            mass: self.mass,
            com: pose
                .transform_point(&nalgebra::Point3::from(self.com))
                .coords,
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// Sum of two rigid bodies expressed in the same frame: masses add, the COM is the weighted
    /// mean, inertias are moved to the common COM by the parallel-axis theorem before adding.
    pub fn merged(&self, other: &Self) -> Self {
        let m = self.mass + other.mass;
        if m <= 0.0 {
            return Self {
                mass: m,
                com: Vector3::zeros(),
                inertia: self.inertia + other.inertia,
            };
        }
        let c = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |b: &Self| {
            let d = b.com - c;
            b.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass
        };
        Self {
            mass: m,
            com: c,
            inertia: shift(self) + shift(other),
        }
    }
}

/// What is wrong with a [`Chain`] (see [`Chain::validate`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynError {
    /// `joints`, `bodies` and `armature` do not have the same length.
    #[error(
        "chain {chain:?}: {joints} joints, {bodies} bodies and {armature} armatures (must be equal)"
    )]
    Lengths {
        /// Chain name.
        chain: String,
        /// Number of joints.
        joints: usize,
        /// Number of bodies.
        bodies: usize,
        /// Number of armature values.
        armature: usize,
    },
    /// A body's mass is not positive or its inertia about the COM is not positive definite.
    #[error("chain {chain:?}: body {body} (after joint {joint:?}): {reason}")]
    Body {
        /// Chain name.
        chain: String,
        /// Body index.
        body: usize,
        /// Name of the joint that moves the body.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// A joint has a non-unit axis, a non-finite placement or bad limits; or an armature is
    /// negative.
    #[error("chain {chain:?}: joint {joint:?}: {reason}")]
    Joint {
        /// Chain name.
        chain: String,
        /// Joint name.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// Gravity or the tip offset is not finite.
    #[error("chain {chain:?}: {what} is not finite")]
    NonFinite {
        /// Chain name.
        chain: String,
        /// Which field.
        what: &'static str,
    },
}

/// A fixed-base serial chain of rigid bodies: body `i` hangs from body `i − 1` (body `−1` is the
/// fixed root) by joint `i`. Body `i`'s frame is the frame of joint `i` after its motion (the URDF
/// child link's frame).
///
/// The fields are public so that a model may be built or perturbed by hand; call
/// [`Chain::validate`] after doing so. A [`Workspace`] holds only buffers (no copy of the chain),
/// so one workspace serves any chain of the same number of joints.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Name of the robot (URDF `robot` name).
    pub name: String,
    /// Name of the root link (the fixed base frame of the dynamics).
    pub root: String,
    /// Name of the tip link.
    pub tip: String,
    /// The moving joints, root to tip.
    pub joints: Vec<Joint>,
    /// The bodies (body `i` moved by joint `i`), with everything rigidly attached merged in.
    pub bodies: Vec<BodyInertia>,
    /// Last body frame → tip link frame.
    pub tip_offset: Isometry3<f64>,
    /// Gravity in the root frame (m/s²), default `(0, 0, −9.81)`.
    pub gravity: Vector3<f64>,
    /// Reflected rotor inertia per joint (kg·m² or kg), added to `M`'s diagonal; default zeros.
    pub armature: Vec<f64>,
}

/// The outputs of [`Chain::control_terms`], sized once for a chain by [`ControlTerms::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct ControlTerms {
    /// Geometric Jacobian of the tool frame (6×n column-major, as [`Chain::frame_jacobian`]).
    pub jacobian: Vec<f64>,
    /// `M(q)` with the chain's armature (n×n column-major, as [`Chain::crba`]).
    pub mass: Vec<f64>,
    /// `C(q, q̇) q̇ + g(q)`.
    pub nle: Vec<f64>,
    /// `g(q)`.
    pub gravity: Vec<f64>,
    /// `J̇ q̇` of the tool (linear; angular), as [`Chain::bias_acceleration`].
    pub bias: Vector6<f64>,
}

impl ControlTerms {
    /// Buffers for a chain of `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            jacobian: vec![0.0; 6 * n],
            mass: vec![0.0; n * n],
            nle: vec![0.0; n],
            gravity: vec![0.0; n],
            bias: Vector6::zeros(),
        }
    }
}

/// Every per-body buffer of the algorithms (joint transforms, body poses, velocities,
/// accelerations, forces, composite and articulated inertias). Made by
/// [`Chain::workspace`]; reusable across calls and across chains of the same [`Chain::dof`]
/// (except what [`Chain::aba_same_configuration`] reuses, which belongs to one chain's last ABA).
#[derive(Debug, Clone)]
pub struct Workspace {
    n: usize,
    // What the buffers hold: the joint transforms of some q (any algorithm), and the articulated
    // inertias of the last full ABA at the q of those transforms.
    transforms_valid: bool,
    aba_valid: bool,
    // Joint transforms at q: rotation (child axes in parent) and translation (child origin in parent).
    rot: Vec<Matrix3<f64>>,
    pos: Vec<Vector3<f64>>,
    // Body poses in the root frame.
    wrot: Vec<Matrix3<f64>>,
    wpos: Vec<Vector3<f64>>,
    // Spatial velocities / accelerations (body coordinates), or world velocities for J̇.
    vw: Vec<Vector3<f64>>,
    vv: Vec<Vector3<f64>>,
    aw: Vec<Vector3<f64>>,
    av: Vec<Vector3<f64>>,
    // Forces / articulated bias forces.
    fn_: Vec<Vector3<f64>>,
    ff: Vec<Vector3<f64>>,
    // Rigid-body or composite inertias: mass, first moment, rotational inertia about origin.
    im: Vec<f64>,
    ih: Vec<Vector3<f64>>,
    io: Vec<Matrix3<f64>>,
    // Articulated inertias (blocks A, B, C) and ABA scratch.
    ia: Vec<Matrix3<f64>>,
    ib: Vec<Matrix3<f64>>,
    ic: Vec<Matrix3<f64>>,
    // ABA's articulated inertias less the joint's own projection (I^a − U D⁻¹ Uᵀ), per body.
    ra: Vec<Matrix3<f64>>,
    rb: Vec<Matrix3<f64>>,
    rc: Vec<Matrix3<f64>>,
    un: Vec<Vector3<f64>>,
    uf: Vec<Vector3<f64>>,
    dinv: Vec<f64>,
    u: Vec<f64>,
}

impl Workspace {
    /// Buffers for a chain of `n` joints.
    pub fn new(n: usize) -> Self {
        let m3 = vec![Matrix3::zeros(); n];
        let v3 = vec![Vector3::zeros(); n];
        Self {
            n,
            transforms_valid: false,
            aba_valid: false,
            rot: m3.clone(),
            pos: v3.clone(),
            wrot: m3.clone(),
            wpos: v3.clone(),
            vw: v3.clone(),
            vv: v3.clone(),
            aw: v3.clone(),
            av: v3.clone(),
            fn_: v3.clone(),
            ff: v3.clone(),
            im: vec![0.0; n],
            ih: v3.clone(),
            io: m3.clone(),
            ia: m3.clone(),
            ib: m3.clone(),
            ic: m3.clone(),
            ra: m3.clone(),
            rb: m3.clone(),
            rc: m3,
            un: v3.clone(),
            uf: v3,
            dinv: vec![0.0; n],
            u: vec![0.0; n],
        }
    }

    /// Number of joints the workspace was made for.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// Pose of body `i` in the root frame, from the last call of [`Chain::forward_kinematics`],
    /// [`Chain::frame_jacobian`], [`Chain::tool_pose`], [`Chain::jacobian_dot`] or
    /// [`Chain::bias_acceleration`].
    ///
    /// # Panics
    /// If `i >= dof`.
    pub fn body_pose(&self, i: usize) -> Isometry3<f64> {
        iso(&self.wrot[i], &self.wpos[i])
    }

    /// Rotation matrix of body `i` in the root frame (see [`Workspace::body_pose`]).
    pub fn body_rotation(&self, i: usize) -> &Matrix3<f64> {
        &self.wrot[i]
    }

    /// Origin of body `i` in the root frame (see [`Workspace::body_pose`]).
    pub fn body_position(&self, i: usize) -> &Vector3<f64> {
        &self.wpos[i]
    }
}

#[inline]
fn iso(r: &Matrix3<f64>, p: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*p),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
    )
}

/// Skew-symmetric matrix `[x]×` with `[x]× y = x × y`.
#[inline(always)]
fn skew(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -x.z, x.y, x.z, 0.0, -x.x, -x.y, x.x, 0.0)
}

/// Joint transform at `q`, parent body → child body: the origin's placement followed by the
/// joint's motion about / along its axis (Featherstone's `X_J X_T`, chapter 4), as (R, p).
#[inline(always)]
fn joint_transform(j: &Joint, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let r0 = *j.origin.rotation.to_rotation_matrix().matrix();
    let p0 = j.origin.translation.vector;
    match j.kind {
        JointKind::Revolute => {
            let (s, c) = q.sin_cos();
            let a = &j.axis;
            // Axes along ±x, ±y, ±z (most URDFs): rotate two columns of the origin's rotation.
            let col = |k: usize| r0.column(k).into_owned();
            if a.x == 0.0 && a.y == 0.0 {
                let s = s * a.z.signum();
                let (c0, c1) = (col(0), col(1));
                return (
                    Matrix3::from_columns(&[c0 * c + c1 * s, c1 * c - c0 * s, col(2)]),
                    p0,
                );
            }
            if a.x == 0.0 && a.z == 0.0 {
                let s = s * a.y.signum();
                let (c0, c2) = (col(0), col(2));
                return (
                    Matrix3::from_columns(&[c0 * c - c2 * s, col(1), c0 * s + c2 * c]),
                    p0,
                );
            }
            if a.y == 0.0 && a.z == 0.0 {
                let s = s * a.x.signum();
                let (c1, c2) = (col(1), col(2));
                return (
                    Matrix3::from_columns(&[col(0), c1 * c + c2 * s, c2 * c - c1 * s]),
                    p0,
                );
            }
            let t = 1.0 - c;
            // Rodrigues: c 1 + s [a]× + (1 − c) a aᵀ.
            let (x, y, z) = (a.x, a.y, a.z);
            let (tx, ty, tz) = (t * x, t * y, t * z);
            let rq = Matrix3::new(
                tx * x + c,
                tx * y - s * z,
                tx * z + s * y,
                tx * y + s * z,
                ty * y + c,
                ty * z - s * x,
                tx * z - s * y,
                ty * z + s * x,
                tz * z + c,
            );
            (r0 * rq, p0)
        }
        JointKind::Prismatic => (r0, p0 + r0 * (j.axis * q)),
    }
}

#[inline(always)]
fn rigid_inertia(b: &BodyInertia) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let c = b.com;
    let m = b.mass;
    let h = c * m;
    // I_o = I_c − m [c]×² = I_c + m(|c|² 1 − c cᵀ)
    let cc = c.norm_squared();
    let mut io = b.inertia;
    io[(0, 0)] += m * (cc - c.x * c.x);
    io[(1, 1)] += m * (cc - c.y * c.y);
    io[(2, 2)] += m * (cc - c.z * c.z);
    let xy = m * c.x * c.y;
    let xz = m * c.x * c.z;
    let yz = m * c.y * c.z;
    io[(0, 1)] -= xy;
    io[(1, 0)] -= xy;
    io[(0, 2)] -= xz;
    io[(2, 0)] -= xz;
    io[(1, 2)] -= yz;
    io[(2, 1)] -= yz;
    (m, h, io)
}

/// `R S Rᵀ` for a symmetric `S` (result symmetric).
#[inline(always)]
fn congruence(r: &Matrix3<f64>, s: &Matrix3<f64>) -> Matrix3<f64> {
    r * s * r.transpose()
}

impl Chain {
    /// Number of degrees of freedom (moving joints).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// A workspace with every buffer the algorithms need, sized for this chain.
    pub fn workspace(&self) -> Workspace {
        Workspace::new(self.dof())
    }

    /// Names of the moving joints, root to tip.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Checks the chain's physical and structural consistency: equal lengths of `joints`,
    /// `bodies`, `armature`; unit axes; finite placements; every body with positive finite mass
    /// and a symmetric positive definite inertia about its COM; non-negative armature; finite
    /// gravity and tip offset.
    pub fn validate(&self) -> Result<(), DynError> {
        let chain = || self.name.clone();
        if self.joints.len() != self.bodies.len() || self.joints.len() != self.armature.len() {
            return Err(DynError::Lengths {
                chain: chain(),
                joints: self.joints.len(),
                bodies: self.bodies.len(),
                armature: self.armature.len(),
            });
        }
        let finite_iso = |x: &Isometry3<f64>| {
            x.translation.vector.iter().all(|v| v.is_finite())
                && x.rotation.coords.iter().all(|v| v.is_finite())
        };
        for (i, (j, b)) in self.joints.iter().zip(&self.bodies).enumerate() {
            let jerr = |reason: String| DynError::Joint {
                chain: chain(),
                joint: j.name.clone(),
                reason,
            };
            if !finite_iso(&j.origin) {
                return Err(jerr("origin is not finite".into()));
            }
            if !j.axis.iter().all(|v| v.is_finite()) || (j.axis.norm() - 1.0).abs() > 1e-9 {
                return Err(jerr(format!(
                    "axis {:?} is not a unit vector",
                    j.axis.as_slice()
                )));
            }
            if j.lower.is_nan() || j.upper.is_nan() || j.lower > j.upper {
                return Err(jerr(format!(
                    "limits [{}, {}] are not an interval",
                    j.lower, j.upper
                )));
            }
            let arm = self.armature[i];
            if !(arm.is_finite() && arm >= 0.0) {
                return Err(jerr(format!(
                    "armature {arm} is not a finite non-negative number"
                )));
            }
            if let Some(reason) = body_problem(b) {
                return Err(DynError::Body {
                    chain: chain(),
                    body: i,
                    joint: j.name.clone(),
                    reason,
                });
            }
        }
        if !self.gravity.iter().all(|v| v.is_finite()) {
            return Err(DynError::NonFinite {
                chain: chain(),
                what: "gravity",
            });
        }
        if !finite_iso(&self.tip_offset) {
            return Err(DynError::NonFinite {
                chain: chain(),
                what: "tip_offset",
            });
        }
        Ok(())
    }

    /// A copy with a rigid payload attached to the tip link (merged into the last body):
    /// `mass` (kg), its COM in the tip link frame and its inertia about that COM (tip axes).
    ///
    /// # Panics
    /// If the chain has no joints.
    pub fn with_payload(
        &self,
        mass: f64,
        com_in_tip: Vector3<f64>,
        inertia_about_com: Matrix3<f64>,
    ) -> Chain {
        let mut out = self.clone();
        let payload = BodyInertia {
            mass,
            com: com_in_tip,
            inertia: inertia_about_com,
        }
        .transformed(&self.tip_offset);
        let last = out
            .bodies
            .last_mut()
            .expect("with_payload: chain without bodies");
        *last = last.merged(&payload);
        out
    }

    /// Scales body `i`'s mass and rotational inertia (about its COM) by `mass_factor` and moves
    /// its COM by `com_shift` (body frame): a physically consistent perturbation (the inertia
    /// stays positive definite and keeps its shape) for a "true" plant against a nominal model.
    ///
    /// # Panics
    /// If `i >= dof` or `mass_factor` is not finite and positive.
    pub fn scale_body(&mut self, i: usize, mass_factor: f64, com_shift: Vector3<f64>) {
        assert!(
            mass_factor.is_finite() && mass_factor > 0.0,
            "scale_body: mass factor {mass_factor} must be finite and positive"
        );
        let b = &mut self.bodies[i];
        b.mass *= mass_factor;
        b.inertia *= mass_factor;
        b.com += com_shift;
    }

    #[inline(always)]
    fn check(&self, ws: &Workspace, slices: &[usize]) {
        let n = self.joints.len();
        assert!(
            ws.n == n
                && self.bodies.len() == n
                && self.armature.len() == n
                && slices.iter().all(|&l| l == n),
            "rbd: chain {:?} has {n} joints; workspace {}, bodies {}, armature {}, arguments {:?}",
            self.name,
            ws.n,
            self.bodies.len(),
            self.armature.len(),
            slices
        );
    }

    /// Fills the joint transforms and the body poses in the root frame.
    #[inline(always)]
    fn kinematics(&self, q: &[f64], ws: &mut Workspace) {
        ws.transforms_valid = true;
        ws.aba_valid = false;
        let mut wr = Matrix3::identity();
        let mut wp = Vector3::zeros();
        for i in 0..self.joints.len() {
            let (r, p) = joint_transform(&self.joints[i], q[i]);
            wp += wr * p;
            wr *= r;
            ws.rot[i] = r;
            ws.pos[i] = p;
            ws.wrot[i] = wr;
            ws.wpos[i] = wp;
        }
    }

    /// Tool pose in the root frame as (rotation, position), after [`Chain::kinematics`].
    #[inline(always)]
    fn tool_in_root(&self, tool: &Isometry3<f64>, ws: &Workspace) -> (Matrix3<f64>, Vector3<f64>) {
        let n = self.joints.len();
        let (wr, wp) = if n == 0 {
            (Matrix3::identity(), Vector3::zeros())
        } else {
            (ws.wrot[n - 1], ws.wpos[n - 1])
        };
        let t = self.tip_offset * tool;
        let r = wr * t.rotation.to_rotation_matrix().matrix();
        (r, wp + wr * t.translation.vector)
    }

    /// The geometric Jacobian's columns (see [`Chain::frame_jacobian`]) at the tool point `pt`
    /// from the body poses in `ws`.
    #[inline(always)]
    fn jacobian_columns(&self, ws: &Workspace, pt: &Vector3<f64>, j_out: &mut [f64]) {
        for i in 0..self.joints.len() {
            let z = ws.wrot[i] * self.joints[i].axis;
            let col = &mut j_out[6 * i..6 * i + 6];
            match self.joints[i].kind {
                JointKind::Revolute => {
                    let lin = z.cross(&(pt - ws.wpos[i]));
                    col[..3].copy_from_slice(lin.as_slice());
                    col[3..].copy_from_slice(z.as_slice());
                }
                JointKind::Prismatic => {
                    col[..3].copy_from_slice(z.as_slice());
                    col[3..].fill(0.0);
                }
            }
        }
    }

    /// Forward kinematics (product of the joint transforms): the pose of the tip link in
    /// the root frame. Also leaves every body's pose in `ws` ([`Workspace::body_pose`]).
    pub fn forward_kinematics(&self, q: &[f64], ws: &mut Workspace) -> Isometry3<f64> {
        self.tool_pose(q, &Isometry3::identity(), ws)
    }

    /// Pose in the root frame of a tool frame given in the tip link frame
    /// (`T_root_tip(q) · tool`).
    pub fn tool_pose(
        &self,
        q: &[f64],
        tool: &Isometry3<f64>,
        ws: &mut Workspace,
    ) -> Isometry3<f64> {
        self.check(ws, &[q.len()]);
        self.kinematics(q, ws);
        let (r, p) = self.tool_in_root(tool, ws);
        iso(&r, &p)
    }

    /// Geometric Jacobian (6×n, column-major into `j_out`) of the tool frame (given in the tip
    /// link frame): column `i` is `(z_i × (p_tool − o_i); z_i)` for a revolute joint and
    /// `(z_i; 0)` for a prismatic one, `z_i` the joint axis and `o_i` the body origin in root axes
    /// (Pinocchio `LOCAL_WORLD_ALIGNED`): `(ṗ_tool; ω) = J q̇`. Returns the tool pose
    /// ([`Chain::tool_pose`]), which it computes on the way.
    ///
    /// # Panics
    /// If `q.len() != dof` or `j_out.len() != 6 dof`.
    pub fn frame_jacobian(
        &self,
        q: &[f64],
        tool: &Isometry3<f64>,
        ws: &mut Workspace,
        j_out: &mut [f64],
    ) -> Isometry3<f64> {
        self.check(ws, &[q.len(), j_out.len() / 6]);
        assert_eq!(
            j_out.len(),
            6 * self.joints.len(),
            "frame_jacobian: j_out must hold 6×dof values"
        );
        self.kinematics(q, ws);
        let (rt, pt) = self.tool_in_root(tool, ws);
        self.jacobian_columns(ws, &pt, j_out);
        iso(&rt, &pt)
    }

    /// Body poses and world-frame velocities (`ω_i`, `ȯ_i`), then the tool point and its velocity.
    #[inline(always)]
    fn world_velocities(
        &self,
        q: &[f64],
        v: &[f64],
        tool: &Isometry3<f64>,
        ws: &mut Workspace,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        self.kinematics(q, ws);
        let mut w = Vector3::zeros();
        let mut od = Vector3::zeros();
        let mut prev = Vector3::zeros();
        for i in 0..self.joints.len() {
            let z = ws.wrot[i] * self.joints[i].axis;
            od += w.cross(&(ws.wpos[i] - prev));
            prev = ws.wpos[i];
            match self.joints[i].kind {
                JointKind::Revolute => w += z * v[i],
                JointKind::Prismatic => od += z * v[i],
            }
            ws.vw[i] = w;
            ws.vv[i] = od;
            ws.aw[i] = z;
        }
        let (_, pt) = self.tool_in_root(tool, ws);
        let ptd = od + w.cross(&(pt - prev));
        (pt, ptd, w)
    }

    /// Time derivative `J̇(q, q̇)` of [`Chain::frame_jacobian`] (6×n, column-major): for a revolute
    /// joint `(ż_i × (p − o_i) + z_i × (ṗ − ȯ_i); ż_i)`, for a prismatic one `(ż_i; 0)`, with
    /// `ż_i = ω_i × z_i`.
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn jacobian_dot(
        &self,
        q: &[f64],
        v: &[f64],
        tool: &Isometry3<f64>,
        ws: &mut Workspace,
        jdot_out: &mut [f64],
    ) {
        self.check(ws, &[q.len(), v.len()]);
        assert_eq!(
            jdot_out.len(),
            6 * self.joints.len(),
            "jacobian_dot: jdot_out must hold 6×dof values"
        );
        let (pt, ptd, _) = self.world_velocities(q, v, tool, ws);
        for i in 0..self.joints.len() {
            let z = ws.aw[i];
            let zd = ws.vw[i].cross(&z);
            let col = &mut jdot_out[6 * i..6 * i + 6];
            match self.joints[i].kind {
                JointKind::Revolute => {
                    let lin = zd.cross(&(pt - ws.wpos[i])) + z.cross(&(ptd - ws.vv[i]));
                    col[..3].copy_from_slice(lin.as_slice());
                    col[3..].copy_from_slice(zd.as_slice());
                }
                JointKind::Prismatic => {
                    col[..3].copy_from_slice(zd.as_slice());
                    col[3..].fill(0.0);
                }
            }
        }
    }

    /// Bias acceleration `J̇ q̇` of the tool (linear; angular, root axes): the classical
    /// acceleration of the tool point when `q̈ = 0`, so that `ẍ = J q̈ + J̇ q̇`.
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn bias_acceleration(
        &self,
        q: &[f64],
        v: &[f64],
        tool: &Isometry3<f64>,
        ws: &mut Workspace,
    ) -> Vector6<f64> {
        self.check(ws, &[q.len(), v.len()]);
        let (pt, ptd, _) = self.world_velocities(q, v, tool, ws);
        let mut lin = Vector3::zeros();
        let mut ang = Vector3::zeros();
        for i in 0..self.joints.len() {
            let z = ws.aw[i];
            let zd = ws.vw[i].cross(&z);
            match self.joints[i].kind {
                JointKind::Revolute => {
                    lin += (zd.cross(&(pt - ws.wpos[i])) + z.cross(&(ptd - ws.vv[i]))) * v[i];
                    ang += zd * v[i];
                }
                JointKind::Prismatic => lin += zd * v[i],
            }
        }
        Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    }

    /// RNEA's backward pass (Table 5.1): projects the body forces in `ws.fn_/ff` on the joint axes
    /// (plus the armature times `a`), accumulating them towards the root.
    #[inline(always)]
    fn rnea_backward(&self, ws: &mut Workspace, a: Option<&[f64]>, tau: &mut [f64]) {
        let n = self.joints.len();
        for i in (0..n).rev() {
            let j = &self.joints[i];
            let (fnn, ff) = (ws.fn_[i], ws.ff[i]);
            tau[i] = match j.kind {
                JointKind::Revolute => j.axis.dot(&fnn),
                JointKind::Prismatic => j.axis.dot(&ff),
            } + self.armature[i] * a.map_or(0.0, |a| a[i]);
            if i > 0 {
                let fp = ws.rot[i] * ff;
                let np = ws.rot[i] * fnn + ws.pos[i].cross(&fp);
                ws.ff[i - 1] += fp;
                ws.fn_[i - 1] += np;
            }
        }
    }

    /// RNEA core (Table 5.1): `v`/`a` None stand for zero; gravity as base acceleration.
    #[inline(always)]
    fn rnea_impl(
        &self,
        q: &[f64],
        v: Option<&[f64]>,
        a: Option<&[f64]>,
        ws: &mut Workspace,
        tau: &mut [f64],
    ) {
        let n = self.joints.len();
        ws.transforms_valid = true;
        ws.aba_valid = false;
        let mut pw = Vector3::zeros();
        let mut pv = Vector3::zeros();
        let mut paw = Vector3::zeros();
        let mut pav = -self.gravity;
        for i in 0..n {
            let j = &self.joints[i];
            let (r, p) = joint_transform(j, q[i]);
            ws.rot[i] = r;
            ws.pos[i] = p;
            let rt = r.transpose();
            let qd = v.map_or(0.0, |v| v[i]);
            let qdd = a.map_or(0.0, |a| a[i]);
            let mut w = rt * pw;
            let mut vv = rt * (pv + pw.cross(&p));
            let mut aw = rt * paw;
            let mut av = rt * (pav + paw.cross(&p));
            let s = j.axis;
            match j.kind {
                JointKind::Revolute => {
                    let sq = s * qd;
                    w += sq;
                    aw += s * qdd + w.cross(&sq);
                    av += vv.cross(&sq);
                }
                JointKind::Prismatic => {
                    let sq = s * qd;
                    vv += sq;
                    av += s * qdd + w.cross(&sq);
                }
            }
            let (m, h, io) = rigid_inertia(&self.bodies[i]);
            // I v and I a with I (ω, v) = (I_o ω + h × v, m v − h × ω)
            let ivn = io * w + h.cross(&vv);
            let ivf = vv * m - h.cross(&w);
            let ian = io * aw + h.cross(&av);
            let iaf = av * m - h.cross(&aw);
            // f = I a + v ×* I v, (ω, v) ×* (n, f) = (ω × n + v × f, ω × f)
            ws.fn_[i] = ian + w.cross(&ivn) + vv.cross(&ivf);
            ws.ff[i] = iaf + w.cross(&ivf);
            pw = w;
            pv = vv;
            paw = aw;
            pav = av;
        }
        self.rnea_backward(ws, a, tau);
    }

    /// Inverse dynamics by the recursive Newton–Euler algorithm (Featherstone Table 5.1, gravity
    /// as a fictitious base acceleration): `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)`, with the armature
    /// term `diag(armature) q̈` included.
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn rnea(&self, q: &[f64], v: &[f64], a: &[f64], ws: &mut Workspace, tau_out: &mut [f64]) {
        self.check(ws, &[q.len(), v.len(), a.len(), tau_out.len()]);
        self.rnea_impl(q, Some(v), Some(a), ws, tau_out);
    }

    /// Nonlinear effects `C(q, q̇) q̇ + g(q)` (RNEA with `q̈ = 0`).
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn nonlinear_effects(&self, q: &[f64], v: &[f64], ws: &mut Workspace, out: &mut [f64]) {
        self.check(ws, &[q.len(), v.len(), out.len()]);
        self.rnea_impl(q, Some(v), None, ws, out);
    }

    /// Gravity torque `g(q)` (RNEA with `q̇ = q̈ = 0`).
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn gravity_torque(&self, q: &[f64], ws: &mut Workspace, out: &mut [f64]) {
        self.check(ws, &[q.len(), out.len()]);
        self.rnea_impl(q, None, None, ws, out);
    }

    /// CRBA's backward pass (Table 6.2) over the rigid inertias and joint transforms in `ws`:
    /// fills `m_out` and leaves in `ws.im/ih/io[i]` the composite inertia of the subtree at `i`.
    #[inline(always)]
    fn crba_backward(&self, ws: &mut Workspace, m_out: &mut [f64]) {
        let n = self.joints.len();
        for i in (0..n).rev() {
            // F = I^c_i S_i
            let ji = &self.joints[i];
            let (h, io, m) = (ws.ih[i], ws.io[i], ws.im[i]);
            let s = ji.axis;
            let (mut fnn, mut ff) = match ji.kind {
                JointKind::Revolute => (io * s, s.cross(&h)),
                JointKind::Prismatic => (h.cross(&s), s * m),
            };
            m_out[i * n + i] = match ji.kind {
                JointKind::Revolute => s.dot(&fnn),
                JointKind::Prismatic => s.dot(&ff),
            } + self.armature[i];
            let mut j = i;
            while j > 0 {
                let r = &ws.rot[j];
                ff = r * ff;
                fnn = r * fnn + ws.pos[j].cross(&ff);
                j -= 1;
                let jj = &self.joints[j];
                let val = match jj.kind {
                    JointKind::Revolute => jj.axis.dot(&fnn),
                    JointKind::Prismatic => jj.axis.dot(&ff),
                };
                m_out[i * n + j] = val;
                m_out[j * n + i] = val;
            }
            if i > 0 {
                // I^c_{i-1} += X^T I^c_i X (rigid-body inertia in the parent frame)
                let r = &ws.rot[i];
                let p = ws.pos[i];
                let rh = r * h;
                let hp = rh.dot(&p);
                let pp = p.norm_squared();
                let mut add = congruence(r, &io)
                    - (p * rh.transpose() + rh * p.transpose() + p * p.transpose() * m);
                let d = 2.0 * hp + m * pp;
                add[(0, 0)] += d;
                add[(1, 1)] += d;
                add[(2, 2)] += d;
                ws.io[i - 1] += add;
                ws.ih[i - 1] += rh + p * m;
                ws.im[i - 1] += m;
            }
        }
    }

    /// Joint-space inertia matrix `M(q)` by the composite-rigid-body algorithm (Featherstone
    /// Table 6.2), plus `diag(armature)`; written full (both triangles), column-major n×n.
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn crba(&self, q: &[f64], ws: &mut Workspace, m_out: &mut [f64]) {
        let n = self.joints.len();
        self.check(ws, &[q.len()]);
        assert_eq!(m_out.len(), n * n, "crba: m_out must hold dof×dof values");
        ws.transforms_valid = true;
        ws.aba_valid = false;
        for i in 0..n {
            let (r, p) = joint_transform(&self.joints[i], q[i]);
            ws.rot[i] = r;
            ws.pos[i] = p;
            let (m, h, io) = rigid_inertia(&self.bodies[i]);
            ws.im[i] = m;
            ws.ih[i] = h;
            ws.io[i] = io;
        }
        self.crba_backward(ws, m_out);
    }

    /// Everything a task-space controller needs at `(q, q̇)`, in one sweep over the chain: the
    /// tool pose, its Jacobian ([`Chain::frame_jacobian`]), the bias acceleration `J̇ q̇`
    /// ([`Chain::bias_acceleration`]), `M(q)` ([`Chain::crba`]), `C(q, q̇) q̇ + g(q)`
    /// ([`Chain::nonlinear_effects`]) and `g(q)` ([`Chain::gravity_torque`]).
    ///
    /// The joint transforms are computed once (the separate calls compute them five times). One
    /// forward RNEA pass without gravity gives the body velocities, the velocity-product
    /// accelerations (whose value at the tool point is `J̇ q̇`) and forces, the backward pass
    /// `C q̇`; gravity is a uniform acceleration field, so `g_i = S_iᵀ I^c_i a_g,i` uses the
    /// composite inertias `I^c_i` that CRBA builds anyway (Featherstone section 6.2; `a_g,i` the
    /// base acceleration `−g` in body `i`'s axes).
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn control_terms(
        &self,
        q: &[f64],
        v: &[f64],
        tool: &Isometry3<f64>,
        ws: &mut Workspace,
        out: &mut ControlTerms,
    ) -> Isometry3<f64> {
        let n = self.joints.len();
        self.check(ws, &[q.len(), v.len(), out.nle.len(), out.gravity.len()]);
        assert!(
            out.jacobian.len() == 6 * n && out.mass.len() == n * n,
            "control_terms: ControlTerms made for another chain"
        );
        ws.transforms_valid = true;
        ws.aba_valid = false;
        // Forward: joint transforms, body poses, velocity-product RNEA (no gravity).
        let mut wr = Matrix3::identity();
        let mut wp = Vector3::zeros();
        let (mut pw, mut pv, mut paw, mut pav) = (
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
        );
        for i in 0..n {
            let j = &self.joints[i];
            let (r, p) = joint_transform(j, q[i]);
            wp += wr * p;
            wr *= r;
            ws.rot[i] = r;
            ws.pos[i] = p;
            ws.wrot[i] = wr;
            ws.wpos[i] = wp;
            let rt = r.transpose();
            let mut w = rt * pw;
            let mut vv = rt * (pv + pw.cross(&p));
            let mut aw = rt * paw;
            let mut av = rt * (pav + paw.cross(&p));
            let sq = j.axis * v[i];
            match j.kind {
                JointKind::Revolute => {
                    w += sq;
                    aw += w.cross(&sq);
                    av += vv.cross(&sq);
                }
                JointKind::Prismatic => {
                    vv += sq;
                    av += w.cross(&sq);
                }
            }
            let (m, h, io) = rigid_inertia(&self.bodies[i]);
            ws.im[i] = m;
            ws.ih[i] = h;
            ws.io[i] = io;
            let ivn = io * w + h.cross(&vv);
            let ivf = vv * m - h.cross(&w);
            let ian = io * aw + h.cross(&av);
            let iaf = av * m - h.cross(&aw);
            ws.fn_[i] = ian + w.cross(&ivn) + vv.cross(&ivf);
            ws.ff[i] = iaf + w.cross(&ivf);
            (pw, pv, paw, pav) = (w, vv, aw, av);
        }
        // Tool pose, Jacobian and J̇ q̇ (the classical acceleration of the tool point at q̈ = 0:
        // a + α × r + ω × (v + ω × r) in the last body's axes, then in the root's).
        let (tr, tp) = self.tool_in_root(tool, ws);
        self.jacobian_columns(ws, &tp, &mut out.jacobian);
        out.bias = if n == 0 {
            Vector6::zeros()
        } else {
            let r = (self.tip_offset * tool).translation.vector;
            let lin = pav + paw.cross(&r) + pw.cross(&(pv + pw.cross(&r)));
            let (lin, ang) = (wr * lin, wr * paw);
            Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
        };
        // Backward: C q̇ by RNEA, M by CRBA, then g from the composite inertias CRBA leaves.
        self.rnea_backward(ws, None, &mut out.nle);
        self.crba_backward(ws, &mut out.mass);
        for i in 0..n {
            let s = self.joints[i].axis;
            let ag = ws.wrot[i].transpose() * (-self.gravity);
            let g = match self.joints[i].kind {
                JointKind::Revolute => s.dot(&ws.ih[i].cross(&ag)),
                JointKind::Prismatic => ws.im[i] * s.dot(&ag),
            };
            out.gravity[i] = g;
            out.nle[i] += g;
        }
        iso(&tr, &tp)
    }

    /// Forward dynamics by the articulated-body algorithm (Featherstone Table 7.1, O(n)):
    /// `q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))`, with the armature added to each `D_i = S_iᵀ U_i`.
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn aba(&self, q: &[f64], v: &[f64], tau: &[f64], ws: &mut Workspace, ddq_out: &mut [f64]) {
        self.check(ws, &[q.len(), v.len(), tau.len(), ddq_out.len()]);
        self.aba_impl(Some(q), v, tau, ws, ddq_out);
    }

    /// [`Chain::aba`] at the configuration of the last algorithm call on `ws` (any of this chain's
    /// algorithms leaves the joint transforms of its `q` there: [`Chain::forward_kinematics`],
    /// [`Chain::frame_jacobian`], [`Chain::control_terms`], [`Chain::rnea`], ...): the transforms
    /// are reused, not recomputed (a simulator that evaluated the tool's pose and Jacobian at the
    /// state it integrates from). The caller guarantees that call was at the `q` meant, on this
    /// chain (or one with the same joints).
    ///
    /// # Panics
    /// If a length does not match the chain, or no algorithm ran on `ws` yet.
    pub fn aba_at_last_kinematics(
        &self,
        v: &[f64],
        tau: &[f64],
        ws: &mut Workspace,
        ddq_out: &mut [f64],
    ) {
        self.check(ws, &[v.len(), tau.len(), ddq_out.len()]);
        self.aba_impl(None, v, tau, ws, ddq_out);
    }

    /// [`Chain::aba`] at the configuration of the last [`Chain::aba`] or
    /// [`Chain::aba_at_last_kinematics`] call on `ws`, for new velocities and torques: the joint
    /// transforms and the articulated inertias `I^a_i`, `U_i`, `D_i` (Table 7.1's second pass,
    /// which depend on q alone and are most of its cost) are reused; only the velocity products,
    /// the articulated bias forces and the accelerations are recomputed. Exact for that q; a
    /// simulator that substeps the velocity within a tick uses it to hold the configuration-
    /// dependent quantities at the tick's start. Any other algorithm call on `ws` in between
    /// overwrites what is reused (it is then refused); the caller guarantees the chain is the one
    /// of that ABA (its bodies are baked into the articulated inertias).
    ///
    /// # Panics
    /// If a length does not match the chain, or the last algorithm call on `ws` was not an ABA.
    pub fn aba_same_configuration(
        &self,
        v: &[f64],
        tau: &[f64],
        ws: &mut Workspace,
        ddq_out: &mut [f64],
    ) {
        self.check(ws, &[v.len(), tau.len(), ddq_out.len()]);
        assert!(
            ws.aba_valid,
            "aba_same_configuration: the workspace holds no ABA at the current configuration"
        );
        let n = self.joints.len();
        self.aba_velocities(None, v, ws, false);
        // Pass 2, forces only: p^a_{i-1} += X*(p^a_i + I^a_i c_i + U_i D_i⁻¹ u_i).
        for i in (0..n).rev() {
            let j = &self.joints[i];
            let spa = match j.kind {
                JointKind::Revolute => j.axis.dot(&ws.fn_[i]),
                JointKind::Prismatic => j.axis.dot(&ws.ff[i]),
            };
            let u = tau[i] - spa;
            ws.u[i] = u;
            if i > 0 {
                let dinv = ws.dinv[i];
                let (und, ufd) = (ws.un[i] * dinv, ws.uf[i] * dinv);
                let (cw, cv) = (ws.aw[i], ws.av[i]);
                let (a, b, c) = (&ws.ra[i], &ws.rb[i], &ws.rc[i]);
                let pan = ws.fn_[i] + a * cw + b * cv + und * u;
                let paf = ws.ff[i] + b.tr_mul(&cw) + c * cv + ufd * u;
                let r = ws.rot[i];
                let fp = r * paf;
                ws.ff[i - 1] += fp;
                ws.fn_[i - 1] += r * pan + ws.pos[i].cross(&fp);
            }
        }
        self.aba_accelerations(ws, ddq_out);
    }

    /// ABA's first pass (Table 7.1): body velocities, the velocity-product accelerations c_i (in
    /// `aw`/`av`) and bias forces; with `q`, the joint transforms first (else those in `ws`); with
    /// `rigid_blocks`, each body's rigid inertia as the start of its articulated inertia.
    #[inline(always)]
    fn aba_velocities(&self, q: Option<&[f64]>, v: &[f64], ws: &mut Workspace, rigid_blocks: bool) {
        let n = self.joints.len();
        let mut pw = Vector3::zeros();
        let mut pv = Vector3::zeros();
        for i in 0..n {
            let j = &self.joints[i];
            let (r, p) = match q {
                Some(q) => {
                    let (r, p) = joint_transform(j, q[i]);
                    ws.rot[i] = r;
                    ws.pos[i] = p;
                    (r, p)
                }
                None => (ws.rot[i], ws.pos[i]),
            };
            let rt = r.transpose();
            let mut w = rt * pw;
            let mut vv = rt * (pv + pw.cross(&p));
            let sq = j.axis * v[i];
            let (cw, cv) = match j.kind {
                JointKind::Revolute => {
                    w += sq;
                    (w.cross(&sq), vv.cross(&sq))
                }
                JointKind::Prismatic => {
                    vv += sq;
                    (Vector3::zeros(), w.cross(&sq))
                }
            };
            ws.aw[i] = cw;
            ws.av[i] = cv;
            let (m, h, io) = rigid_inertia(&self.bodies[i]);
            let ivn = io * w + h.cross(&vv);
            let ivf = vv * m - h.cross(&w);
            ws.fn_[i] = w.cross(&ivn) + vv.cross(&ivf);
            ws.ff[i] = w.cross(&ivf);
            if rigid_blocks {
                ws.ia[i] = io;
                ws.ib[i] = skew(&h);
                ws.ic[i] = Matrix3::from_diagonal_element(m);
            }
            pw = w;
            pv = vv;
        }
    }

    /// ABA's third pass (Table 7.1): accelerations root to tip from the articulated quantities in
    /// `ws`.
    #[inline(always)]
    fn aba_accelerations(&self, ws: &Workspace, ddq_out: &mut [f64]) {
        let n = self.joints.len();
        // Pass 3: accelerations, root to tip.
        let mut paw = Vector3::zeros();
        let mut pav = -self.gravity;
        for i in 0..n {
            let j = &self.joints[i];
            let r = &ws.rot[i];
            let p = &ws.pos[i];
            let mut aw = r.tr_mul(&paw) + ws.aw[i];
            let mut av = r.tr_mul(&(pav + paw.cross(p))) + ws.av[i];
            let qdd = (ws.u[i] - ws.un[i].dot(&aw) - ws.uf[i].dot(&av)) * ws.dinv[i];
            ddq_out[i] = qdd;
            match j.kind {
                JointKind::Revolute => aw += j.axis * qdd,
                JointKind::Prismatic => av += j.axis * qdd,
            }
            paw = aw;
            pav = av;
        }
    }

    /// ABA (Table 7.1); `q = None` takes the joint transforms already in `ws`.
    #[inline(always)]
    fn aba_impl(
        &self,
        q: Option<&[f64]>,
        v: &[f64],
        tau: &[f64],
        ws: &mut Workspace,
        ddq_out: &mut [f64],
    ) {
        let n = self.joints.len();
        assert!(
            q.is_some() || ws.transforms_valid,
            "aba_at_last_kinematics: no kinematics call on this workspace yet"
        );
        ws.transforms_valid = true;
        self.aba_velocities(q, v, ws, true);
        // Pass 2: articulated inertias and bias forces, tip to root.
        for i in (0..n).rev() {
            let j = &self.joints[i];
            let s = j.axis;
            let (a, b, c) = (ws.ia[i], ws.ib[i], ws.ic[i]);
            let (un, uf, d, spa) = match j.kind {
                JointKind::Revolute => {
                    let un = a * s;
                    let uf = b.tr_mul(&s);
                    (un, uf, s.dot(&un), s.dot(&ws.fn_[i]))
                }
                JointKind::Prismatic => {
                    let un = b * s;
                    let uf = c * s;
                    (un, uf, s.dot(&uf), s.dot(&ws.ff[i]))
                }
            };
            let dinv = 1.0 / (d + self.armature[i]);
            let u = tau[i] - spa;
            ws.un[i] = un;
            ws.uf[i] = uf;
            ws.dinv[i] = dinv;
            ws.u[i] = u;
            if i > 0 {
                let und = un * dinv;
                let ufd = uf * dinv;
                let a = a - und * un.transpose();
                let b = b - und * uf.transpose();
                let c = c - ufd * uf.transpose();
                ws.ra[i] = a;
                ws.rb[i] = b;
                ws.rc[i] = c;
                // pa = pA + Ia c + U D⁻¹ u
                let (cw, cv) = (ws.aw[i], ws.av[i]);
                let pan = ws.fn_[i] + a * cw + b * cv + und * u;
                let paf = ws.ff[i] + b.tr_mul(&cw) + c * cv + ufd * u;
                let r = ws.rot[i];
                let p = ws.pos[i];
                // rotate blocks into the parent's axes
                let ar = congruence(&r, &a);
                let br = r * b * r.transpose();
                let cr = congruence(&r, &c);
                // translate by p: A += [p]× Bᵀ − B [p]× − [p]× C [p]×, B += [p]× C
                let px = skew(&p);
                let pxc = px * cr;
                let pxbt = px * br.transpose();
                ws.ia[i - 1] += ar + pxbt + pxbt.transpose() - pxc * px;
                ws.ib[i - 1] += br + pxc;
                ws.ic[i - 1] += cr;
                let fp = r * paf;
                ws.ff[i - 1] += fp;
                ws.fn_[i - 1] += r * pan + p.cross(&fp);
            }
        }
        ws.aba_valid = true;
        self.aba_accelerations(ws, ddq_out);
    }

    /// Kinetic energy `½ Σ v_iᵀ I_i v_i + ½ Σ armature_i q̇_i² = ½ q̇ᵀ M q̇` (J).
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn kinetic_energy(&self, q: &[f64], v: &[f64], ws: &mut Workspace) -> f64 {
        self.check(ws, &[q.len(), v.len()]);
        let mut pw = Vector3::zeros();
        let mut pv = Vector3::zeros();
        let mut e = 0.0;
        for i in 0..self.joints.len() {
            let j = &self.joints[i];
            let (r, p) = joint_transform(j, q[i]);
            let rt = r.transpose();
            let mut w = rt * pw;
            let mut vv = rt * (pv + pw.cross(&p));
            match j.kind {
                JointKind::Revolute => w += j.axis * v[i],
                JointKind::Prismatic => vv += j.axis * v[i],
            }
            let (m, h, io) = rigid_inertia(&self.bodies[i]);
            e += w.dot(&(io * w))
                + 2.0 * w.dot(&h.cross(&vv))
                + m * vv.norm_squared()
                + self.armature[i] * v[i] * v[i];
            pw = w;
            pv = vv;
        }
        0.5 * e
    }

    /// Potential energy of gravity `−Σ m_i gᵀ c_i` (COMs in the root frame), J; zero at the
    /// root's origin.
    ///
    /// # Panics
    /// If a length does not match the chain.
    pub fn potential_energy(&self, q: &[f64], ws: &mut Workspace) -> f64 {
        self.check(ws, &[q.len()]);
        self.kinematics(q, ws);
        let mut e = 0.0;
        for i in 0..self.joints.len() {
            let b = &self.bodies[i];
            let c = ws.wpos[i] + ws.wrot[i] * b.com;
            e -= b.mass * self.gravity.dot(&c);
        }
        e
    }
}

/// Why a body is not physically valid (mass not positive, inertia about the COM not symmetric
/// positive definite, non-finite values), or None.
pub(crate) fn body_problem(b: &BodyInertia) -> Option<String> {
    if !b.mass.is_finite()
        || !b.com.iter().all(|v| v.is_finite())
        || !b.inertia.iter().all(|v| v.is_finite())
    {
        return Some("mass, COM or inertia is not finite".into());
    }
    if b.mass <= 0.0 {
        return Some(format!("mass {} is not positive", b.mass));
    }
    let i = &b.inertia;
    let scale = i.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    if (i - i.transpose())
        .iter()
        .any(|v| v.abs() > 1e-12 * scale.max(1e-300))
    {
        return Some("inertia is not symmetric".into());
    }
    if !definiteness(i).1 {
        return Some("inertia about the COM is not positive definite".into());
    }
    None
}

/// Definiteness of a symmetric 3×3 matrix from its principal minors (closed form, so no
/// iteration can fail to converge), after scaling by its largest entry:
/// `(positive semi-definite, positive definite)`; a non-finite matrix is neither.
pub(crate) fn definiteness(m: &Matrix3<f64>) -> (bool, bool) {
    let scale = m.amax();
    if !scale.is_finite() {
        return (false, false);
    }
    if scale == 0.0 {
        return (true, false);
    }
    let a = m / scale;
    let tol = 1e-12;
    let d2 = [
        a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)],
        a[(0, 0)] * a[(2, 2)] - a[(0, 2)] * a[(2, 0)],
        a[(1, 1)] * a[(2, 2)] - a[(1, 2)] * a[(2, 1)],
    ];
    let d3 = a.determinant();
    let psd =
        a.diagonal().iter().all(|&v| v >= -tol) && d2.iter().all(|&v| v >= -tol) && d3 >= -tol;
    let pd = a[(0, 0)] > 0.0 && d2[0] > 0.0 && d3 > 0.0;
    (psd, pd)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pendulum() -> Chain {
        // One revolute joint about y, a point-ish mass 1 kg at 1 m along x.
        Chain {
            name: "pendulum".into(),
            root: "base".into(),
            tip: "link".into(),
            joints: vec![Joint {
                name: "j".into(),
                kind: JointKind::Revolute,
                origin: Isometry3::identity(),
                axis: Vector3::y(),
                lower: -3.0,
                upper: 3.0,
                velocity: 1.0,
                effort: 10.0,
            }],
            bodies: vec![BodyInertia {
                mass: 1.0,
                com: Vector3::x(),
                inertia: Matrix3::identity() * 1e-3,
            }],
            tip_offset: Isometry3::identity(),
            gravity: Vector3::new(0.0, 0.0, -9.81),
            armature: vec![0.0],
        }
    }

    #[test]
    fn pendulum_matches_hand_derivation() {
        let c = pendulum();
        c.validate().unwrap();
        let mut ws = c.workspace();
        let mut m = [0.0];
        c.crba(&[0.3], &mut ws, &mut m);
        assert!((m[0] - 1.001).abs() < 1e-12);
        // Rotation about +y by q moves +x toward −z: gravity torque = m g cos q · 1 (about +y,
        // gravity pulls the mass down, i.e. toward +q): τ_g = −(r × F)·y with F = (0,0,−mg)...
        let mut g = [0.0];
        c.gravity_torque(&[0.3], &mut ws, &mut g);
        // COM at (cos q, 0, −sin q); torque needed to hold = −∂V/∂q sign: V = m g z = −m g sin q,
        // g(q) = ∂V/∂q = −m g cos q.
        assert!((g[0] + 9.81 * 0.3f64.cos()).abs() < 1e-12, "{}", g[0]);
        let mut ddq = [0.0];
        c.aba(&[0.3], &[0.0], &[0.0], &mut ws, &mut ddq);
        assert!((ddq[0] - 9.81 * 0.3f64.cos() / 1.001).abs() < 1e-12);
    }

    #[test]
    fn joint_transform_special_axes_match_rodrigues() {
        let origin = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.4, -1.1, 2.0),
        );
        let generic = Vector3::new(0.3, -0.5, 0.8).normalize();
        for axis in [
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::y(),
            Vector3::z(),
            -Vector3::z(),
            generic,
        ] {
            for kind in [JointKind::Revolute, JointKind::Prismatic] {
                let j = Joint {
                    kind,
                    origin,
                    axis,
                    ..pendulum().joints[0].clone()
                };
                let q = 0.7;
                let (r, p) = joint_transform(&j, q);
                let want = match kind {
                    JointKind::Revolute => {
                        origin
                            * UnitQuaternion::from_axis_angle(
                                &nalgebra::Unit::new_normalize(axis),
                                q,
                            )
                    }
                    JointKind::Prismatic => origin * Translation3::from(axis * q),
                };
                let wr = want.rotation.to_rotation_matrix().into_inner();
                assert!((r - wr).amax() < 1e-15, "{axis:?} {kind:?}");
                assert!(
                    (p - want.translation.vector).amax() < 1e-15,
                    "{axis:?} {kind:?}"
                );
            }
        }
    }

    #[test]
    fn merge_and_payload_keep_mass_and_com() {
        let a = BodyInertia {
            mass: 1.0,
            com: Vector3::x(),
            inertia: Matrix3::identity(),
        };
        let b = BodyInertia {
            mass: 3.0,
            com: -Vector3::x(),
            inertia: Matrix3::identity(),
        };
        let s = a.merged(&b);
        assert_eq!(s.mass, 4.0);
        assert!((s.com - Vector3::new(-0.5, 0.0, 0.0)).norm() < 1e-15);
        // parallel axis: about COM the y,z inertia grows by 1·1.5² + 3·0.5² = 3
        assert!((s.inertia[(1, 1)] - 5.0).abs() < 1e-12);
        assert!((s.inertia[(0, 0)] - 2.0).abs() < 1e-12);
        let c = pendulum().with_payload(2.0, Vector3::new(0.0, 0.0, 0.5), Matrix3::zeros());
        assert_eq!(c.bodies[0].mass, 3.0);
        c.validate().unwrap();
    }

    #[test]
    fn definiteness_by_minors() {
        assert_eq!(definiteness(&Matrix3::identity()), (true, true));
        assert_eq!(
            definiteness(&Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0))),
            (true, false)
        );
        assert_eq!(definiteness(&Matrix3::zeros()), (true, false));
        assert_eq!(
            definiteness(&Matrix3::from_diagonal(&Vector3::new(1.0, -1e-3, 1.0))),
            (false, false)
        );
        let m = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(definiteness(&m), (false, false));
        // Huge but finite entries are scaled, not overflowed; infinite ones are rejected.
        assert_eq!(
            definiteness(&(Matrix3::identity() * 1e307 * 10.0)),
            (true, true)
        );
        assert_eq!(
            definiteness(&(Matrix3::identity() * f64::INFINITY)),
            (false, false)
        );
        assert_eq!(definiteness(&(Matrix3::identity() * 1e-9)), (true, true));
    }

    #[test]
    fn validate_rejects_bad_bodies() {
        let mut c = pendulum();
        c.bodies[0].inertia[(2, 2)] = -1.0;
        assert!(matches!(c.validate(), Err(DynError::Body { .. })));
        let mut c = pendulum();
        c.armature.clear();
        assert!(matches!(c.validate(), Err(DynError::Lengths { .. })));
    }
}
