//! ROS 2 for tandem.
//!
//! - [`msg`]: the standard ROS 2 messages tandem speaks (`sensor_msgs/JointState`,
//!   `geometry_msgs/WrenchStamped`, `geometry_msgs/PoseStamped`, `tf2_msgs/TFMessage`,
//!   `std_msgs/Float64MultiArray`, `std_msgs/String`, `visualization_msgs/MarkerArray`,
//!   `nav_msgs/Path`) as serde types whose field order is the `.msg` definition's, so that
//!   serde's data model maps one to one onto OMG CDR (XCDR1, the encoding of every ROS 2 RMW),
//!   with their ROS 2 type names and `.msg` definitions (the schemas a rosbag2 MCAP file carries).
//! - [`config`]: topic and frame names, rates, watchdog and command limits (TOML, documented
//!   defaults).

pub mod bag;
pub mod config;
pub mod msg;
pub mod record;
