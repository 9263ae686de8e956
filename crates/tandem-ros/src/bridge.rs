//! Between tandem's types and the ROS 2 messages of the robot boundary.
//!
//! The robot side ([`SensorMessages::of`]) turns one sensor snapshot of the arm into what a
//! ROS 2 arm publishes: `sensor_msgs/JointState` (encoders and joint-torque sensors), a
//! `geometry_msgs/WrenchStamped` (the wrist sensor, tool frame), the gripper as a
//! `sensor_msgs/JointState`, and the camera's foot and shoe as `geometry_msgs/PoseStamped`
//! stamped with their capture time. The executive's side ([`Assembler`]) rebuilds a
//! [`tandem_sim::Observation`] from those messages alone: the end-effector pose and twist by
//! forward kinematics and the Jacobian of the controller's *nominal* model (encoders are exact,
//! so these equal the robot's own), the camera measurements as they arrived (a pose older than
//! [`Assembler::max_age`] counts as a drop-out), the insertion-depth estimate from the perceived
//! poses and the task's shoe geometry.
//!
//! The gripper message: `name = [gripper, holding, slipping]`, `position = [opening, holding,
//! slipping]` with the opening 1 (open), 0 (closed) or 0.5 (moving), the flags 0 or 1, and
//! `velocity[0]` +1 while opening, -1 while closing.

use crate::config::Frames;
use crate::msg::{Header, JointState, Pose as PoseMsg, PoseStamped, Wrench, WrenchStamped};
use nalgebra::Vector3;
use tandem_control::{ArmModel, ArmState, Vector7};
use tandem_sim::world::{GripperState, Observation};
use tandem_sim::{GarmentGeometry, Measurement};

/// The messages of one sensor snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorMessages {
    /// Encoders and joint-torque sensors.
    pub joint_state: JointState,
    /// The wrist force/torque sensor.
    pub wrench: WrenchStamped,
    /// The gripper.
    pub gripper: JointState,
    /// The camera's foot, when it has a measurement.
    pub part: Option<PoseStamped>,
    /// The camera's shoe, when it has a measurement.
    pub garment: Option<PoseStamped>,
}

impl SensorMessages {
    /// The messages of `obs` for an arm with joints `names`.
    pub fn of(obs: &Observation, names: &[String], frames: &Frames) -> SensorMessages {
        let n = names.len();
        let header = Header::at(obs.t, &frames.base);
        let joint_state = JointState {
            header: header.clone(),
            name: names.to_vec(),
            position: obs.arm.q.as_slice()[..n].to_vec(),
            velocity: obs.arm.dq.as_slice()[..n].to_vec(),
            effort: obs.tau_measured.as_slice()[..n].to_vec(),
        };
        let wrench = WrenchStamped {
            header: Header::at(obs.t, &frames.tool),
            wrench: Wrench {
                force: obs.wrist_force.into(),
                torque: obs.wrist_moment.into(),
            },
        };
        let gripper = gripper_message(obs, header);
        let pose = |m: &Measurement, child: &str| PoseStamped {
            header: Header {
                frame_id: frames.base.clone(),
                ..Header::at(m.stamp, child)
            },
            pose: PoseMsg::from(&m.pose),
        };
        SensorMessages {
            joint_state,
            wrench,
            gripper,
            part: obs.part.as_ref().map(|m| pose(m, &frames.part)),
            garment: obs.garment.as_ref().map(|m| pose(m, &frames.garment)),
        }
    }
}

/// The gripper as a `sensor_msgs/JointState` (the module doc's encoding): names `[gripper,
/// holding, slipping]`, positions `[opening (1 open, 0 closed, 0.5 moving), holding 0/1,
/// slipping 0/1]`, velocities `[+1 opening / −1 closing / 0, 0, 0]`.
pub fn gripper_message(obs: &Observation, header: Header) -> JointState {
    let (opening, moving) = match obs.gripper {
        GripperState::Open => (1.0, 0.0),
        GripperState::Closed => (0.0, 0.0),
        GripperState::Opening => (0.5, 1.0),
        GripperState::Closing => (0.5, -1.0),
    };
    JointState {
        header,
        name: vec!["gripper".into(), "holding".into(), "slipping".into()],
        position: vec![
            opening,
            f64::from(u8::from(obs.holding)),
            f64::from(u8::from(obs.slipping)),
        ],
        velocity: vec![moving, 0.0, 0.0],
        effort: Vec::new(),
    }
}

/// Errors of a message that cannot be taken as it is.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BridgeError {
    /// A joint state that does not name the arm's joints in order, or has the wrong lengths.
    #[error("joint state: {0}")]
    Joints(String),
    /// A non-finite value.
    #[error("{0}: non-finite value")]
    NonFinite(&'static str),
    /// A pose with a non-unit quaternion or a non-finite value.
    #[error("{0}: not a valid pose (non-finite, or the quaternion is not of unit norm)")]
    BadPose(&'static str),
    /// A gripper state that is not `[gripper, holding, slipping]`.
    #[error("gripper state: expected names [gripper, holding, slipping] and 3 positions")]
    Gripper,
}

/// Rebuilds the executive's [`Observation`] from the boundary's messages (see the module doc).
pub struct Assembler {
    model: ArmModel,
    names: Vec<String>,
    garment: GarmentGeometry,
    /// A camera measurement older than this (seconds, by its stamp against the latest joint
    /// state's) is a drop-out.
    pub max_age: f64,
    obs: Observation,
    has_joints: bool,
    part: Option<Measurement>,
    garment_m: Option<Measurement>,
}

impl Assembler {
    /// An assembler for the arm of `robot` (its nominal model) and the task's `shoe`; camera
    /// measurements older than `max_age` seconds are drop-outs.
    pub fn new(robot: tandem_control::Robot, garment: GarmentGeometry, max_age: f64) -> Assembler {
        let names = joint_names(&robot);
        let mut model = ArmModel::new(robot);
        let q = model.robot.home;
        let ee_pose = model.tool_pose(&q);
        let obs = Observation {
            t: 0.0,
            part: None,
            garment: None,
            ee_pose,
            ee_vel: Vector3::zeros(),
            ee_omega: Vector3::zeros(),
            arm: ArmState {
                q,
                dq: Vector7::zeros(),
            },
            tau_measured: Vector7::zeros(),
            wrist_force: Vector3::zeros(),
            wrist_moment: Vector3::zeros(),
            gripper: GripperState::Open,
            holding: false,
            slipping: false,
            insertion_estimate: None,
        };
        Assembler {
            model,
            names,
            garment,
            max_age,
            obs,
            has_joints: false,
            part: None,
            garment_m: None,
        }
    }

    /// The arm's joint names, in the order of its chain.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Whether a joint state has arrived.
    pub fn has_joints(&self) -> bool {
        self.has_joints
    }

    /// Takes a joint state: positions, velocities and measured torques, in the chain's order.
    pub fn joint_state(&mut self, m: &JointState) -> Result<(), BridgeError> {
        let n = self.names.len();
        if m.name.len() != n || m.name != self.names {
            return Err(BridgeError::Joints(format!(
                "expected the joints {:?} in this order, got {:?}",
                self.names, m.name
            )));
        }
        if m.position.len() != n || m.velocity.len() != n || m.effort.len() != n {
            return Err(BridgeError::Joints(format!(
                "expected {n} positions, velocities and efforts, got {}, {}, {}",
                m.position.len(),
                m.velocity.len(),
                m.effort.len()
            )));
        }
        let all = m.position.iter().chain(&m.velocity).chain(&m.effort);
        if all.clone().any(|v| !v.is_finite()) || !m.header.stamp.secs().is_finite() {
            return Err(BridgeError::NonFinite("joint state"));
        }
        let o = &mut self.obs;
        o.t = m.header.stamp.secs();
        for i in 0..n {
            o.arm.q[i] = m.position[i];
            o.arm.dq[i] = m.velocity[i];
            o.tau_measured[i] = m.effort[i];
        }
        let (pose, jac) = self.model.pose_and_jacobian(&o.arm.q);
        let twist = jac * o.arm.dq;
        o.ee_pose = pose;
        o.ee_vel = Vector3::new(twist[0], twist[1], twist[2]);
        o.ee_omega = Vector3::new(twist[3], twist[4], twist[5]);
        self.has_joints = true;
        Ok(())
    }

    /// Takes a wrist wrench (tool frame).
    pub fn wrench(&mut self, m: &WrenchStamped) -> Result<(), BridgeError> {
        let f: Vector3<f64> = m.wrench.force.into();
        let t: Vector3<f64> = m.wrench.torque.into();
        if f.iter().chain(t.iter()).any(|v| !v.is_finite()) {
            return Err(BridgeError::NonFinite("wrench"));
        }
        self.obs.wrist_force = f;
        self.obs.wrist_moment = t;
        Ok(())
    }

    /// Takes a gripper state (the module doc's encoding).
    pub fn gripper(&mut self, m: &JointState) -> Result<(), BridgeError> {
        if m.name != ["gripper", "holding", "slipping"] || m.position.len() != 3 {
            return Err(BridgeError::Gripper);
        }
        if m.position.iter().chain(&m.velocity).any(|v| !v.is_finite()) {
            return Err(BridgeError::NonFinite("gripper state"));
        }
        let moving = m.velocity.first().copied().unwrap_or(0.0);
        let o = &mut self.obs;
        o.gripper = if m.position[0] >= 0.75 {
            GripperState::Open
        } else if m.position[0] <= 0.25 {
            GripperState::Closed
        } else if moving > 0.0 {
            GripperState::Opening
        } else {
            GripperState::Closing
        };
        o.holding = m.position[1] > 0.5;
        o.slipping = m.position[2] > 0.5;
        Ok(())
    }

    /// Takes a perceived foot pose.
    pub fn part(&mut self, m: &PoseStamped) -> Result<(), BridgeError> {
        self.part = Some(measurement(m, "foot pose")?);
        Ok(())
    }

    /// Takes a perceived shoe pose.
    pub fn garment(&mut self, m: &PoseStamped) -> Result<(), BridgeError> {
        self.garment_m = Some(measurement(m, "shoe pose")?);
        Ok(())
    }

    /// The observation as of the latest joint state.
    pub fn observation(&self) -> Observation {
        let mut o = self.obs;
        let fresh = |m: &Option<Measurement>| m.filter(|m| o.t - m.stamp <= self.max_age);
        o.part = fresh(&self.part);
        o.garment = if o.holding {
            None
        } else {
            fresh(&self.garment_m)
        };
        let garment_est = if o.holding {
            Some(self.garment.garment_for_ee(&o.ee_pose))
        } else {
            o.garment.map(|m| m.pose)
        };
        o.insertion_estimate = match (o.part, garment_est) {
            (Some(f), Some(s)) => Some(self.garment.insertion(&s, &f.pose).depth),
            _ => None,
        };
        o
    }
}

fn measurement(m: &PoseStamped, what: &'static str) -> Result<Measurement, BridgeError> {
    let pose = m.pose.to_isometry().ok_or(BridgeError::BadPose(what))?;
    Ok(Measurement {
        pose,
        stamp: m.header.stamp.secs(),
    })
}

/// The joint names of `robot`'s chain (the URDF's), in order.
pub fn joint_names(robot: &tandem_control::Robot) -> Vec<String> {
    robot
        .chain
        .joint_names()
        .into_iter()
        .map(str::to_string)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_sim::world::{Command, World};
    use tandem_sim::{Faults, UserParams, UserProfile, WorldConfig};

    #[test]
    fn the_executive_side_rebuilds_the_observation_from_the_messages() {
        let cfg = WorldConfig::default();
        let mut w = World::new(
            cfg,
            UserProfile::default(),
            UserParams::default(),
            Faults::default(),
            3,
        )
        .unwrap();
        let frames = Frames::default();
        let names = joint_names(w.robot());
        let mut a = Assembler::new(w.robot().clone(), cfg.garment, 0.1);
        let mut seen_part = false;
        for k in 0..400 {
            // Move a little so that the velocities are not zero.
            let mut c = tandem_control::CartesianCommand::hold(tandem_sim::world::home_pose());
            c.twist.linear = Vector3::new(0.05 * (k as f64 * 0.01).sin(), 0.02, 0.0);
            w.step(&Command::cartesian(c));
            let o = w.observe();
            let m = SensorMessages::of(&o, &names, &frames);
            a.joint_state(&m.joint_state).unwrap();
            a.wrench(&m.wrench).unwrap();
            a.gripper(&m.gripper).unwrap();
            if let Some(f) = &m.part {
                a.part(f).unwrap();
                seen_part = true;
            }
            if let Some(s) = &m.garment {
                a.garment(s).unwrap();
            }
            let r = a.observation();
            assert!((r.t - o.t).abs() < 1e-9);
            assert!((r.ee_pose.translation.vector - o.ee_pose.translation.vector).norm() < 1e-9);
            assert!(r.ee_pose.rotation.angle_to(&o.ee_pose.rotation) < 1e-9);
            assert!(
                (r.ee_vel - o.ee_vel).norm() < 1e-6,
                "{} vs {}",
                r.ee_vel,
                o.ee_vel
            );
            assert!((r.ee_omega - o.ee_omega).norm() < 1e-6);
            assert_eq!(r.tau_measured, o.tau_measured);
            assert_eq!(r.wrist_force, o.wrist_force);
            assert_eq!(
                (r.gripper, r.holding, r.slipping),
                (o.gripper, o.holding, o.slipping)
            );
            if let (Some(x), Some(y)) = (r.part, o.part) {
                assert!((x.stamp - y.stamp).abs() < 1e-9);
                assert!((x.pose.translation.vector - y.pose.translation.vector).norm() < 1e-12);
            }
        }
        assert!(seen_part);
    }

    #[test]
    fn bad_messages_are_refused_with_what_is_wrong() {
        let robot = tandem_control::Robot::panda();
        let mut a = Assembler::new(robot, GarmentGeometry::default(), 0.1);
        let mut js = JointState {
            name: a.names().to_vec(),
            position: vec![0.0; 7],
            velocity: vec![0.0; 7],
            effort: vec![0.0; 7],
            ..JointState::default()
        };
        assert!(a.joint_state(&js).is_ok());
        js.name.swap(0, 1);
        let e = a.joint_state(&js).unwrap_err().to_string();
        assert!(e.contains("in this order"), "{e}");
        js.name.swap(0, 1);
        js.velocity.pop();
        assert!(
            a.joint_state(&js)
                .unwrap_err()
                .to_string()
                .contains("expected 7")
        );
        js.velocity.push(f64::NAN);
        assert_eq!(
            a.joint_state(&js).unwrap_err(),
            BridgeError::NonFinite("joint state")
        );
        let mut p = PoseStamped::default();
        p.pose.orientation.w = 2.0;
        assert_eq!(a.part(&p).unwrap_err(), BridgeError::BadPose("foot pose"));
        assert_eq!(
            a.gripper(&JointState::default()).unwrap_err(),
            BridgeError::Gripper
        );
        let mut g = JointState {
            name: vec!["gripper".into(), "holding".into(), "slipping".into()],
            position: vec![1.0, 0.0, 0.0],
            velocity: vec![0.0, 0.0, 0.0],
            ..JointState::default()
        };
        assert!(a.gripper(&g).is_ok());
        g.position[0] = f64::NAN;
        assert_eq!(
            a.gripper(&g).unwrap_err(),
            BridgeError::NonFinite("gripper state")
        );
        g.position[0] = 1.0;
        g.name[2] = "slip".into();
        assert_eq!(a.gripper(&g).unwrap_err(), BridgeError::Gripper);
    }
}
