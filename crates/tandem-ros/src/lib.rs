//! ROS 2 for tandem.
//!
//! - [`msg`]: the standard ROS 2 messages tandem speaks (`sensor_msgs/JointState`,
//!   `geometry_msgs/WrenchStamped`, `geometry_msgs/PoseStamped`, `tf2_msgs/TFMessage`,
//!   `std_msgs/Float64MultiArray`, `std_msgs/String`, `visualization_msgs/MarkerArray`,
//!   `nav_msgs/Path`) as serde types whose field order is the `.msg` definition's, so that
//!   serde's data model maps one to one onto OMG CDR (XCDR1, the encoding of every ROS 2 RMW),
//!   with their ROS 2 type names and `.msg` definitions (the schemas a rosbag2 MCAP file carries).
//! - [`bridge`]: one sensor snapshot as the messages a ROS 2 arm publishes, and the executive's
//!   observation rebuilt from those messages alone (nominal forward kinematics and Jacobian).
//! - [`config`]: topic and frame names, rates, watchdog and command limits (TOML, documented
//!   defaults).
//! - [`dds`]: the ROS 2 transport (DDS/RTPS via `ros2-client` and RustDDS) on the loopback
//!   interface only: typed publishers and subscriptions, the robot's and the executive's topic
//!   bundles, and the type check of discovery.
//! - [`bag`]: rosbag2 bags as one MCAP file ([`bag::BagWriter`]: `ros2` profile, `ros2msg`
//!   schemas, `cdr` channels with their offered QoS, typed writes, summary and index on finish
//!   or drop; [`bag::BagReader`]: topics, types, counts, span, typed messages, never a panic on a
//!   damaged file), readable by `ros2 bag play`, Foxglove and the `rosbags` library.
//! - [`record`]: [`record::EpisodeRecorder`], an episode onto the configured topics: joint
//!   states, wrench, torque commands and gripper at a decimated control rate, `/tf` of the arm's
//!   links (forward kinematics), the perceived foot and shoe, speech, status, and a primitive's
//!   HSMM product Gaussians as ellipsoid markers with its LQT reference as a path;
//!   [`record::BagRecording`] feeds it from the executive's control loop and log.
//! - [`link`]: the robot boundary as messages ([`link::ToExec`], [`link::ToRobot`]), the two
//!   ends' traits, an in-memory pair, and the status the executive publishes.
//! - [`dds_link`]: the two ends over ROS 2 (the [`dds`] topic bundles).
//! - [`exec_node`]: the executive as a node: [`exec_node::LinkRobot`], a
//!   [`tandem_exec::robot::Robot`] whose control thread commands every tick (the executive's
//!   torques or a hold on the nominal model), enforces the command limits and runs the watchdog;
//!   [`exec_node::run_exec_node`] runs an episode through it.
//! - [`tf_demo`]: kinesthetic demonstrations from a bag's `/tf`: the pose of a tip link over
//!   time in named task frames, composed along the tf tree ([`tf_demo::read_bag_demo`]).
//! - [`sim_node`]: the simulated world as a robot node (drivers, camera, speaker, the user and
//!   the evaluator's ground truth, which never crosses the link).

pub mod bag;
pub mod bridge;
pub mod config;
pub mod dds;
pub mod dds_link;
pub mod exec_node;
pub mod link;
pub mod msg;
pub mod record;
pub mod sim_node;
pub mod tf_demo;
