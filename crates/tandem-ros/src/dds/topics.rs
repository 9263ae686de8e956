//! The two sides of the robot boundary as bundles of topics, named by a [`RosConfig`].

use super::{DdsError, Qos, RosNode, RosPublisher, RosSubscription};
use crate::config::RosConfig;
use crate::msg::{
    Float64MultiArray, JointState, MarkerArray, Path, PoseStamped, StringMsg, TFMessage,
    WrenchStamped,
};

/// The robot's side (the simulated world as a robot, or a real robot's drivers): what its
/// drivers, camera, force sensor and speech recogniser publish, and the commands it takes.
/// Sensor streams with [`Qos::SensorData`], the rest [`Qos::Reliable`].
pub struct RobotTopics {
    /// `sensor_msgs/JointState` on `topics.joint_states`: encoders and joint torques.
    pub joint_states: RosPublisher<JointState>,
    /// `geometry_msgs/WrenchStamped` on `topics.wrench`: the wrist F/T sensor.
    pub wrench: RosPublisher<WrenchStamped>,
    /// `sensor_msgs/JointState` on `topics.gripper_state`.
    pub gripper_state: RosPublisher<JointState>,
    /// `geometry_msgs/PoseStamped` on `topics.part_pose`: the perceived foot.
    pub part_pose: RosPublisher<PoseStamped>,
    /// `geometry_msgs/PoseStamped` on `topics.garment_pose`: the perceived shoe.
    pub garment_pose: RosPublisher<PoseStamped>,
    /// `tf2_msgs/TFMessage` on `topics.tf`: the arm's links, the foot and the shoe.
    pub tf: RosPublisher<TFMessage>,
    /// `std_msgs/String` on `topics.heard`: what the speech recogniser heard the user say.
    pub heard: RosPublisher<StringMsg>,
    /// `std_msgs/Float64MultiArray` on `topics.torque_command`: joint torques, N m.
    pub torque_command: RosSubscription<Float64MultiArray>,
    /// `std_msgs/String` on `topics.gripper_command`: `open` or `close`.
    pub gripper_command: RosSubscription<StringMsg>,
    /// `std_msgs/String` on `topics.say`: what the robot's speaker says.
    pub say: RosSubscription<StringMsg>,
    /// `std_msgs/String` on `topics.status`: the executive's status (the robot node ends its
    /// episode when it says `finished`).
    pub status: RosSubscription<StringMsg>,
}

impl RobotTopics {
    /// Creates every publisher and subscription of the robot's side on `node`.
    pub fn new(node: &mut RosNode, config: &RosConfig) -> Result<RobotTopics, DdsError> {
        let t = &config.topics;
        Ok(RobotTopics {
            joint_states: node.publisher(&t.joint_states, Qos::SensorData)?,
            wrench: node.publisher(&t.wrench, Qos::SensorData)?,
            gripper_state: node.publisher(&t.gripper_state, Qos::SensorData)?,
            part_pose: node.publisher(&t.part_pose, Qos::SensorData)?,
            garment_pose: node.publisher(&t.garment_pose, Qos::SensorData)?,
            tf: node.publisher(&t.tf, Qos::Reliable)?,
            heard: node.publisher(&t.heard, Qos::Reliable)?,
            torque_command: node.subscription(&t.torque_command, Qos::Reliable)?,
            gripper_command: node.subscription(&t.gripper_command, Qos::Reliable)?,
            say: node.subscription(&t.say, Qos::Reliable)?,
            status: node.subscription(&t.status, Qos::Reliable)?,
        })
    }
}

/// The executive's side: the robot's sensor streams in, commands, speech, status and the
/// visualisation of the running primitive out.
pub struct ExecTopics {
    /// `sensor_msgs/JointState` from `topics.joint_states`.
    pub joint_states: RosSubscription<JointState>,
    /// `geometry_msgs/WrenchStamped` from `topics.wrench`.
    pub wrench: RosSubscription<WrenchStamped>,
    /// `sensor_msgs/JointState` from `topics.gripper_state`.
    pub gripper_state: RosSubscription<JointState>,
    /// `geometry_msgs/PoseStamped` from `topics.part_pose`.
    pub part_pose: RosSubscription<PoseStamped>,
    /// `geometry_msgs/PoseStamped` from `topics.garment_pose`.
    pub garment_pose: RosSubscription<PoseStamped>,
    /// `std_msgs/String` from `topics.heard`.
    pub heard: RosSubscription<StringMsg>,
    /// `std_msgs/Float64MultiArray` to `topics.torque_command`.
    pub torque_command: RosPublisher<Float64MultiArray>,
    /// `std_msgs/String` to `topics.gripper_command`.
    pub gripper_command: RosPublisher<StringMsg>,
    /// `std_msgs/String` to `topics.say`.
    pub say: RosPublisher<StringMsg>,
    /// `std_msgs/String` (one JSON object) to `topics.status`.
    pub status: RosPublisher<StringMsg>,
    /// `visualization_msgs/MarkerArray` to `topics.markers`: the HSMM product Gaussians.
    pub markers: RosPublisher<MarkerArray>,
    /// `nav_msgs/Path` to `topics.reference`: the LQT reference.
    pub reference: RosPublisher<Path>,
}

impl ExecTopics {
    /// Creates every publisher and subscription of the executive's side on `node`.
    pub fn new(node: &mut RosNode, config: &RosConfig) -> Result<ExecTopics, DdsError> {
        let t = &config.topics;
        Ok(ExecTopics {
            joint_states: node.subscription(&t.joint_states, Qos::SensorData)?,
            wrench: node.subscription(&t.wrench, Qos::SensorData)?,
            gripper_state: node.subscription(&t.gripper_state, Qos::SensorData)?,
            part_pose: node.subscription(&t.part_pose, Qos::SensorData)?,
            garment_pose: node.subscription(&t.garment_pose, Qos::SensorData)?,
            heard: node.subscription(&t.heard, Qos::Reliable)?,
            torque_command: node.publisher(&t.torque_command, Qos::Reliable)?,
            gripper_command: node.publisher(&t.gripper_command, Qos::Reliable)?,
            say: node.publisher(&t.say, Qos::Reliable)?,
            status: node.publisher(&t.status, Qos::Reliable)?,
            markers: node.publisher(&t.markers, Qos::Reliable)?,
            reference: node.publisher(&t.reference, Qos::Reliable)?,
        })
    }
}
