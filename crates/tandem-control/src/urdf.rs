//! Serial chains from URDF robot descriptions (parsed by `urdf-rs`; meshes are ignored).
//!
//! [`Chain::from_urdf_str`] extracts the chain between two named links of a URDF tree with the
//! same semantics as Pinocchio's URDF parser with the joints off the chain locked (the
//! convention of the project's golden dynamics data):
//! - the joints on the path root → tip become the chain's joints (`revolute` and `continuous` as
//!   [`JointKind::Revolute`], `prismatic`); `fixed` joints on the path are folded into the next
//!   joint's origin (or, past the last moving joint, into [`Chain::tip_offset`]);
//! - every link rigidly attached to a moving body (by fixed joints, or by joints off the path,
//!   which are locked at `q = 0`) is merged into that body: masses add, the COM is the weighted
//!   mean, rotational inertias are rotated into the body's axes (`R I Rᵀ`, with `R` including the
//!   `<inertial><origin rpy>`) and moved to the common COM by the parallel-axis theorem;
//! - links attached to the fixed root, or above it in the tree, do not enter the dynamics.
//!
//! The root may be any link of the tree (for Baxter `base` → `left_gripper`), as long as the tip
//! descends from it. Every failure is a [`UrdfError`] whose message names the file and the
//! element (`panda.urdf: joint "panda_joint3": unknown joint type "floating"`); no input panics.
//!
//! The three robots shipped with the crate (`robots/`, see its README for provenance) are
//! embedded: [`Chain::panda`], [`Chain::ur5`], [`Chain::baxter_left`]; [`RobotSpec`] names one of
//! them or a file on the command line.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use crate::rbd::{BodyInertia, Chain, Joint, JointKind, definiteness};

/// The Franka Emika Panda URDF shipped with the crate (franka_description, Apache-2.0).
pub const PANDA_URDF: &str = include_str!("../robots/panda.urdf");
/// The Universal Robots UR5 URDF shipped with the crate (ur_description, BSD).
pub const UR5_URDF: &str = include_str!("../robots/ur5.urdf");
/// The Rethink Robotics Baxter URDF shipped with the crate (baxter_description, BSD).
pub const BAXTER_URDF: &str = include_str!("../robots/baxter.urdf");

/// Why a URDF could not be turned into a [`Chain`]. Every message starts with the file name and
/// names the offending element.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{file}: cannot read the file: {source}")]
    Io {
        /// File name.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not well-formed XML or not a URDF `<robot>` document.
    #[error("{file}: <robot>: malformed URDF: {message}")]
    Xml {
        /// File name.
        file: String,
        /// The parser's message.
        message: String,
    },
    /// The requested root or tip link is not in the file.
    #[error("{file}: link \"{link}\" (the chain's {role}) not found")]
    LinkNotFound {
        /// File name.
        file: String,
        /// "root" or "tip".
        role: &'static str,
        /// The requested link name.
        link: String,
    },
    /// A joint names a parent or child link that does not exist.
    #[error("{file}: joint \"{joint}\": {role} link \"{link}\" does not exist")]
    MissingLink {
        /// File name.
        file: String,
        /// Joint name.
        joint: String,
        /// "parent" or "child".
        role: &'static str,
        /// The missing link name.
        link: String,
    },
    /// Two links or two joints share a name.
    #[error("{file}: {element}: defined twice")]
    Duplicate {
        /// File name.
        file: String,
        /// The element, e.g. `link "a"`.
        element: String,
    },
    /// The kinematic graph is not a tree: a link with two parent joints, or a loop of joints.
    #[error("{file}: link \"{link}\": not a tree: {detail}")]
    Cycle {
        /// File name.
        file: String,
        /// A link on the cycle.
        link: String,
        /// What was found.
        detail: String,
    },
    /// The tip link does not descend from the root link.
    #[error(
        "{file}: link \"{tip}\" is not a descendant of link \"{root}\": the chain does not connect them"
    )]
    NotConnected {
        /// File name.
        file: String,
        /// Root link.
        root: String,
        /// Tip link.
        tip: String,
    },
    /// The path root → tip has no moving joint.
    #[error("{file}: link \"{tip}\": no moving joint between link \"{root}\" and it")]
    NoMovingJoint {
        /// File name.
        file: String,
        /// Root link.
        root: String,
        /// Tip link.
        tip: String,
    },
    /// A body of the dynamics has zero total mass.
    #[error("{file}: link \"{link}\": the body moved by joint \"{joint}\" has zero mass ({mass})")]
    ZeroMass {
        /// File name.
        file: String,
        /// The body's link (child of the moving joint).
        link: String,
        /// The moving joint.
        joint: String,
        /// The total mass found.
        mass: f64,
    },
    /// A link's inertia is not positive semi-definite, or a body's merged inertia about its COM
    /// is not positive definite.
    #[error("{file}: link \"{link}\": {detail}")]
    NotPositiveDefinite {
        /// File name.
        file: String,
        /// The link (a body's link for a merged inertia).
        link: String,
        /// What is wrong.
        detail: String,
    },
    /// A number is NaN or infinite where it must be finite, or a mass is negative.
    #[error("{file}: {element}: {detail}")]
    BadNumber {
        /// File name.
        file: String,
        /// The element, e.g. `link "a"` or `joint "b"`.
        element: String,
        /// What is wrong.
        detail: String,
    },
    /// A joint of a type the chain does not support (floating, planar, spherical) or does not
    /// exist at all.
    #[error("{file}: joint \"{joint}\": unknown joint type \"{kind}\"")]
    UnknownJointType {
        /// File name.
        file: String,
        /// Joint name.
        joint: String,
        /// The type as written.
        kind: String,
    },
    /// A moving joint's axis is zero (or not finite).
    #[error("{file}: joint \"{joint}\": zero axis")]
    ZeroAxis {
        /// File name.
        file: String,
        /// Joint name.
        joint: String,
    },
    /// A robot specification (`panda|ur5|baxter-left|FILE.urdf:ROOT:TIP`) is malformed.
    #[error("robot specification \"{spec}\": {reason}")]
    Spec {
        /// The text given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
}

fn pose_iso(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

fn pose_finite(p: &urdf_rs::Pose) -> bool {
    p.xyz.iter().chain(p.rpy.iter()).all(|v| v.is_finite())
}

fn type_name(t: &urdf_rs::JointType) -> &'static str {
    match t {
        urdf_rs::JointType::Revolute => "revolute",
        urdf_rs::JointType::Continuous => "continuous",
        urdf_rs::JointType::Prismatic => "prismatic",
        urdf_rs::JointType::Fixed => "fixed",
        urdf_rs::JointType::Floating => "floating",
        urdf_rs::JointType::Planar => "planar",
        urdf_rs::JointType::Spherical => "spherical",
    }
}

/// The value of attribute `name` in a tag's attribute text, if any.
fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let mut rest = tag;
    while let Some(pos) = rest.find(name) {
        let before_ok = pos == 0 || rest[..pos].ends_with(|c: char| c.is_whitespace());
        let after = rest[pos + name.len()..].trim_start();
        if before_ok && let Some(after) = after.strip_prefix('=') {
            let after = after.trim_start();
            let quote = after.chars().next()?;
            if quote == '"' || quote == '\'' {
                let body = &after[1..];
                return body.find(quote).map(|end| &body[..end]);
            }
            return None;
        }
        rest = &rest[pos + name.len()..];
    }
    None
}

/// After a parse failure: a `<joint>` with a type urdf-rs does not know gives a clearer message.
fn unknown_joint_type(text: &str, file: &str) -> Option<UrdfError> {
    const KNOWN: [&str; 7] = [
        "revolute",
        "continuous",
        "prismatic",
        "fixed",
        "floating",
        "planar",
        "spherical",
    ];
    let mut rest = text;
    while let Some(pos) = rest.find("<joint") {
        rest = &rest[pos + 6..];
        if !rest.starts_with(|c: char| c.is_whitespace()) {
            continue;
        }
        let tag = &rest[..rest.find('>').unwrap_or(rest.len())];
        if let Some(kind) = attribute(tag, "type")
            && !KNOWN.contains(&kind)
        {
            return Some(UrdfError::UnknownJointType {
                file: file.into(),
                joint: attribute(tag, "name").unwrap_or("?").into(),
                kind: kind.into(),
            });
        }
    }
    None
}

/// Deepest element nesting the parser is given: the XML parsers recurse per level, so a
/// pathological file would overflow the stack; real URDFs nest fewer than ten levels.
const MAX_XML_DEPTH: usize = 256;

/// Whether the text's element nesting (counted conservatively from `<`, `</` and `/>`) exceeds
/// `limit`.
fn too_deep(text: &str, limit: usize) -> bool {
    let b = text.as_bytes();
    let mut depth = 0usize;
    for i in 0..b.len() {
        match (b[i], b.get(i + 1)) {
            (b'<', Some(b'/')) | (b'/', Some(b'>')) => depth = depth.saturating_sub(1),
            (b'<', Some(b'!' | b'?')) => {}
            (b'<', _) => {
                depth += 1;
                if depth > limit {
                    return true;
                }
            }
            _ => {}
        }
    }
    false
}

impl Chain {
    /// Loads the serial chain from link `root` to link `tip` of a URDF given as text; `source`
    /// names the file in error messages. See the [module docs](crate::urdf) for the semantics.
    pub fn from_urdf_str(
        text: &str,
        source: &str,
        root: &str,
        tip: &str,
    ) -> Result<Chain, UrdfError> {
        let file = source.to_string();
        if too_deep(text, MAX_XML_DEPTH) {
            return Err(UrdfError::Xml {
                file,
                message: format!("elements nested deeper than {MAX_XML_DEPTH} levels"),
            });
        }
        let robot = match urdf_rs::read_from_string(text) {
            Ok(r) => r,
            Err(e) => {
                return Err(unknown_joint_type(text, source).unwrap_or(UrdfError::Xml {
                    file,
                    message: e.to_string(),
                }));
            }
        };
        build(&robot, &file, root, tip)
    }

    /// Loads the serial chain from link `root` to link `tip` of a URDF file
    /// ([`Chain::from_urdf_str`]); messages name the file by its path.
    pub fn from_urdf_file(path: &Path, root: &str, tip: &str) -> Result<Chain, UrdfError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| UrdfError::Io {
            file: file.clone(),
            source,
        })?;
        Chain::from_urdf_str(&text, &file, root, tip)
    }

    /// The Franka Emika Panda, `panda_link0` → `panda_link8` (7 DoF; the last body carries link7,
    /// link8, the hand and both fingers locked at 0), from the shipped `robots/panda.urdf`.
    pub fn panda() -> Chain {
        // The embedded file is tested to load (tests/dynamics.rs); it cannot fail at run time.
        Chain::from_urdf_str(PANDA_URDF, "panda.urdf", "panda_link0", "panda_link8")
            .expect("shipped panda.urdf loads")
    }

    /// The Universal Robots UR5, `base_link` → `tool0` (6 DoF), from the shipped
    /// `robots/ur5.urdf`.
    pub fn ur5() -> Chain {
        // The embedded file is tested to load (tests/dynamics.rs); it cannot fail at run time.
        Chain::from_urdf_str(UR5_URDF, "ur5.urdf", "base_link", "tool0")
            .expect("shipped ur5.urdf loads")
    }

    /// Baxter's left arm, `base` → `left_gripper` (7 DoF; the `left_w2` body carries the wrist,
    /// hand, gripper, fingers and sensors), from the shipped `robots/baxter.urdf`.
    pub fn baxter_left() -> Chain {
        // The embedded file is tested to load (tests/dynamics.rs); it cannot fail at run time.
        Chain::from_urdf_str(BAXTER_URDF, "baxter.urdf", "base", "left_gripper")
            .expect("shipped baxter.urdf loads")
    }
}

fn build(robot: &urdf_rs::Robot, file: &str, root: &str, tip: &str) -> Result<Chain, UrdfError> {
    let f = || file.to_string();
    // Names and numbers.
    let mut link_idx: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_idx.insert(l.name.as_str(), i).is_some() {
            return Err(UrdfError::Duplicate {
                file: f(),
                element: format!("link \"{}\"", l.name),
            });
        }
        let inr = &l.inertial;
        let values = [
            inr.mass.value,
            inr.inertia.ixx,
            inr.inertia.ixy,
            inr.inertia.ixz,
            inr.inertia.iyy,
            inr.inertia.iyz,
            inr.inertia.izz,
        ];
        if !values.iter().all(|v| v.is_finite()) || !pose_finite(&inr.origin) {
            return Err(UrdfError::BadNumber {
                file: f(),
                element: format!("link \"{}\"", l.name),
                detail: "non-finite number in <inertial>".into(),
            });
        }
        if inr.mass.value < 0.0 {
            return Err(UrdfError::BadNumber {
                file: f(),
                element: format!("link \"{}\"", l.name),
                detail: format!("negative mass {}", inr.mass.value),
            });
        }
    }
    let mut joint_names: HashMap<&str, usize> = HashMap::new();
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    let mut jparent = Vec::with_capacity(robot.joints.len());
    let mut jchild = Vec::with_capacity(robot.joints.len());
    for (k, j) in robot.joints.iter().enumerate() {
        if joint_names.insert(j.name.as_str(), k).is_some() {
            return Err(UrdfError::Duplicate {
                file: f(),
                element: format!("joint \"{}\"", j.name),
            });
        }
        if !pose_finite(&j.origin)
            || !j.axis.xyz.iter().all(|v| v.is_finite())
            || j.limit.lower.is_nan()
            || j.limit.upper.is_nan()
            || j.limit.velocity.is_nan()
            || j.limit.effort.is_nan()
        {
            return Err(UrdfError::BadNumber {
                file: f(),
                element: format!("joint \"{}\"", j.name),
                detail: "non-finite origin or axis, or NaN limit".into(),
            });
        }
        let p = *link_idx
            .get(j.parent.link.as_str())
            .ok_or_else(|| UrdfError::MissingLink {
                file: f(),
                joint: j.name.clone(),
                role: "parent",
                link: j.parent.link.clone(),
            })?;
        let c = *link_idx
            .get(j.child.link.as_str())
            .ok_or_else(|| UrdfError::MissingLink {
                file: f(),
                joint: j.name.clone(),
                role: "child",
                link: j.child.link.clone(),
            })?;
        if p == c {
            return Err(UrdfError::Cycle {
                file: f(),
                link: j.child.link.clone(),
                detail: format!("joint \"{}\" attaches the link to itself", j.name),
            });
        }
        if let Some(other) = parent_joint[c] {
            return Err(UrdfError::Cycle {
                file: f(),
                link: j.child.link.clone(),
                detail: format!(
                    "two parent joints, \"{}\" and \"{}\"",
                    robot.joints[other].name, j.name
                ),
            });
        }
        parent_joint[c] = Some(k);
        children[p].push(k);
        jparent.push(p);
        jchild.push(c);
    }
    // Loops: walking up from any link must end within (number of links) steps.
    for start in 0..robot.links.len() {
        let mut l = start;
        let mut steps = 0;
        while let Some(k) = parent_joint[l] {
            l = jparent[k];
            steps += 1;
            if steps > robot.links.len() {
                return Err(UrdfError::Cycle {
                    file: f(),
                    link: robot.links[start].name.clone(),
                    detail: "its chain of parent joints loops".into(),
                });
            }
        }
    }
    let root_i = *link_idx.get(root).ok_or_else(|| UrdfError::LinkNotFound {
        file: f(),
        role: "root",
        link: root.into(),
    })?;
    let tip_i = *link_idx.get(tip).ok_or_else(|| UrdfError::LinkNotFound {
        file: f(),
        role: "tip",
        link: tip.into(),
    })?;
    // Path tip → root.
    let mut path = Vec::new();
    let mut l = tip_i;
    while l != root_i {
        match parent_joint[l] {
            Some(k) => {
                path.push(k);
                l = jparent[k];
            }
            None => {
                return Err(UrdfError::NotConnected {
                    file: f(),
                    root: root.into(),
                    tip: tip.into(),
                });
            }
        }
    }
    path.reverse();
    let on_path: Vec<bool> = {
        let mut v = vec![false; robot.joints.len()];
        for &k in &path {
            v[k] = true;
        }
        v
    };

    let mut joints: Vec<Joint> = Vec::new();
    let mut bodies: Vec<BodyInertia> = Vec::new();
    let mut body_links: Vec<usize> = Vec::new();
    // Transform from the current body's frame (or the root's) to the current path link's frame.
    let mut t = Isometry3::identity();
    let mut link = root_i;
    // Merges link `start` (at `t_start` in the current body) and, when `subtree`, every link
    // below it through joints not on the path (locked at 0).
    let merge = |body: &mut BodyInertia,
                 start: usize,
                 t_start: Isometry3<f64>,
                 subtree: bool|
     -> Result<(), UrdfError> {
        let mut stack = vec![(start, t_start)];
        while let Some((li, tl)) = stack.pop() {
            let l = &robot.links[li];
            let inr = &l.inertial;
            let ii = &inr.inertia;
            let i = Matrix3::new(
                ii.ixx, ii.ixy, ii.ixz, ii.ixy, ii.iyy, ii.iyz, ii.ixz, ii.iyz, ii.izz,
            );
            if !definiteness(&i).0 {
                return Err(UrdfError::NotPositiveDefinite {
                    file: file.into(),
                    link: l.name.clone(),
                    detail: "inertia is not positive semi-definite".into(),
                });
            }
            let part = BodyInertia {
                mass: inr.mass.value,
                com: Vector3::zeros(),
                inertia: i,
            }
            .transformed(&(tl * pose_iso(&inr.origin)));
            *body = body.merged(&part);
            if !subtree {
                continue;
            }
            for &k in &children[li] {
                if on_path[k] {
                    continue;
                }
                let j = &robot.joints[k];
                match j.joint_type {
                    urdf_rs::JointType::Fixed
                    | urdf_rs::JointType::Revolute
                    | urdf_rs::JointType::Continuous
                    | urdf_rs::JointType::Prismatic => {}
                    ref other => {
                        return Err(UrdfError::UnknownJointType {
                            file: file.into(),
                            joint: j.name.clone(),
                            kind: type_name(other).into(),
                        });
                    }
                }
                stack.push((jchild[k], tl * pose_iso(&j.origin)));
            }
        }
        Ok(())
    };
    for &k in &path {
        // The current path link (and what hangs from it off the path) belongs to the current body.
        if let Some(body) = bodies.last_mut() {
            merge(body, link, t, true)?;
        }
        let j = &robot.joints[k];
        let origin = t * pose_iso(&j.origin);
        let kind = match j.joint_type {
            urdf_rs::JointType::Fixed => {
                t = origin;
                link = jchild[k];
                continue;
            }
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointKind::Revolute,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            ref other => {
                return Err(UrdfError::UnknownJointType {
                    file: f(),
                    joint: j.name.clone(),
                    kind: type_name(other).into(),
                });
            }
        };
        let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
        let norm = axis.norm();
        if norm.is_nan() || norm <= 1e-12 {
            return Err(UrdfError::ZeroAxis {
                file: f(),
                joint: j.name.clone(),
            });
        }
        let (lower, upper) = if j.joint_type == urdf_rs::JointType::Continuous {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (j.limit.lower, j.limit.upper)
        };
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            origin,
            axis: axis / norm,
            lower,
            upper,
            velocity: j.limit.velocity,
            effort: j.limit.effort,
        });
        bodies.push(BodyInertia::zero());
        body_links.push(jchild[k]);
        t = Isometry3::identity();
        link = jchild[k];
    }
    if joints.is_empty() {
        return Err(UrdfError::NoMovingJoint {
            file: f(),
            root: root.into(),
            tip: tip.into(),
        });
    }
    if let Some(body) = bodies.last_mut() {
        merge(body, link, t, true)?;
    }
    for (i, b) in bodies.iter().enumerate() {
        let link = robot.links[body_links[i]].name.clone();
        if b.mass.is_nan() || b.mass <= 0.0 {
            return Err(UrdfError::ZeroMass {
                file: f(),
                link,
                joint: joints[i].name.clone(),
                mass: b.mass,
            });
        }
        if !definiteness(&b.inertia).1 {
            return Err(UrdfError::NotPositiveDefinite {
                file: f(),
                link,
                detail: format!(
                    "the body moved by joint \"{}\" has an inertia about its COM that is not positive definite",
                    joints[i].name
                ),
            });
        }
    }
    let n = joints.len();
    Ok(Chain {
        name: robot.name.clone(),
        root: root.into(),
        tip: tip.into(),
        joints,
        bodies,
        tip_offset: t,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        armature: vec![0.0; n],
    })
}

/// Which robot to load: one of the shipped ones or a URDF file and the chain's end links.
/// Parsed from `panda`, `ur5`, `baxter-left` or `FILE.urdf:ROOT:TIP`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RobotSpec {
    /// [`Chain::panda`].
    Panda,
    /// [`Chain::ur5`].
    Ur5,
    /// [`Chain::baxter_left`].
    BaxterLeft,
    /// A URDF file and the root and tip links of the chain.
    File {
        /// Path of the URDF file.
        path: PathBuf,
        /// Root link.
        root: String,
        /// Tip link.
        tip: String,
    },
}

impl FromStr for RobotSpec {
    type Err = UrdfError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "panda" => return Ok(RobotSpec::Panda),
            "ur5" => return Ok(RobotSpec::Ur5),
            "baxter-left" => return Ok(RobotSpec::BaxterLeft),
            _ => {}
        }
        let err = |reason: &str| UrdfError::Spec {
            spec: s.into(),
            reason: reason.into(),
        };
        let mut parts = s.rsplitn(3, ':');
        let (tip, root, path) = match (parts.next(), parts.next(), parts.next()) {
            (Some(t), Some(r), Some(p)) => (t, r, p),
            _ => {
                return Err(err(
                    "expected panda, ur5, baxter-left or FILE.urdf:ROOT:TIP",
                ));
            }
        };
        if path.is_empty() || root.is_empty() || tip.is_empty() {
            return Err(err(
                "FILE.urdf:ROOT:TIP needs a file, a root link and a tip link, none empty",
            ));
        }
        if !path.to_ascii_lowercase().ends_with(".urdf") {
            return Err(err("the file of FILE.urdf:ROOT:TIP must end in .urdf"));
        }
        Ok(RobotSpec::File {
            path: path.into(),
            root: root.into(),
            tip: tip.into(),
        })
    }
}

impl std::fmt::Display for RobotSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RobotSpec::Panda => f.write_str("panda"),
            RobotSpec::Ur5 => f.write_str("ur5"),
            RobotSpec::BaxterLeft => f.write_str("baxter-left"),
            RobotSpec::File { path, root, tip } => write!(f, "{}:{root}:{tip}", path.display()),
        }
    }
}

impl RobotSpec {
    /// Loads the chain (the shipped robots from the embedded files, `File` from disk).
    pub fn load(&self) -> Result<Chain, UrdfError> {
        match self {
            RobotSpec::Panda => {
                Chain::from_urdf_str(PANDA_URDF, "panda.urdf", "panda_link0", "panda_link8")
            }
            RobotSpec::Ur5 => Chain::from_urdf_str(UR5_URDF, "ur5.urdf", "base_link", "tool0"),
            RobotSpec::BaxterLeft => {
                Chain::from_urdf_str(BAXTER_URDF, "baxter.urdf", "base", "left_gripper")
            }
            RobotSpec::File { path, root, tip } => Chain::from_urdf_file(path, root, tip),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_robots_load() {
        let p = Chain::panda();
        assert_eq!(p.dof(), 7);
        assert_eq!(p.joint_names()[6], "panda_joint7");
        p.validate().unwrap();
        let u = Chain::ur5();
        assert_eq!(u.dof(), 6);
        u.validate().unwrap();
        let b = Chain::baxter_left();
        assert_eq!(b.dof(), 7);
        assert_eq!(b.joint_names()[0], "left_s0");
        b.validate().unwrap();
        for s in ["panda", "ur5", "baxter-left"] {
            assert_eq!(s.parse::<RobotSpec>().unwrap().to_string(), s);
            s.parse::<RobotSpec>().unwrap().load().unwrap();
        }
    }

    #[test]
    fn spec_parsing() {
        let s: RobotSpec = "dir/a.urdf:base:tool".parse().unwrap();
        assert_eq!(
            s,
            RobotSpec::File {
                path: "dir/a.urdf".into(),
                root: "base".into(),
                tip: "tool".into()
            }
        );
        let s: RobotSpec = "C:/x/a.urdf:base:tool".parse().unwrap();
        assert!(matches!(s, RobotSpec::File { ref root, .. } if root == "base"));
        for bad in [
            "",
            "pand",
            "a.urdf:base",
            "a.urdf::tip",
            "a.txt:b:c",
            ":b:c",
        ] {
            let e = bad.parse::<RobotSpec>().unwrap_err();
            assert!(matches!(e, UrdfError::Spec { .. }), "{bad}: {e}");
            assert!(e.to_string().contains("robot specification"));
        }
        let e = "missing.urdf:a:b"
            .parse::<RobotSpec>()
            .unwrap()
            .load()
            .unwrap_err();
        assert!(
            matches!(e, UrdfError::Io { .. }) && e.to_string().starts_with("missing.urdf:"),
            "{e}"
        );
    }

    #[test]
    fn attribute_scanner() {
        assert_eq!(
            attribute(r#" name="a" type='banana'"#, "type"),
            Some("banana")
        );
        assert_eq!(attribute(r#" subtype="x" type = "y""#, "type"), Some("y"));
        assert_eq!(attribute(r#" name="a"#, "name"), None);
    }
}
