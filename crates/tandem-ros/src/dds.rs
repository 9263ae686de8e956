//! ROS 2 over DDS on this machine only: typed publishers and subscriptions for the messages of
//! [`crate::msg`], on `ros2-client` 0.12 (RustDDS 0.15, RTPS 2.5 in pure Rust).
//!
//! # Wire compatibility with a stock ROS 2 installation
//!
//! What `rmw_fastrtps`/`rmw_cyclonedds` put on the wire, so a ROS 2 node on the same host sees
//! tandem's topics as its own:
//! - **Topic names**: a ROS 2 topic `/a/b` is the DDS topic `rt/a/b` (the `rt` prefix of the
//!   ROS 2 "topic and service names" design; [`dds_topic_name`]).
//! - **Type names**: `pkg/msg/Name` is the DDS type `pkg::msg::dds_::Name_` (the IDL module
//!   `dds_` and trailing `_` of `rosidl_generator_dds_idl`; [`dds_type_name`]).
//! - **Encoding**: each sample is the OMG CDR (XCDR1) encoding of the message, little endian,
//!   after the RTPS encapsulation header `CDR_LE` (RTPS 2.5 §10.5; [`crate::msg`]). Samples in big
//!   endian CDR are read too.
//! - **Keys**: ROS 2 topics are keyless (`NO_KEY`), one instance per topic.
//! - **QoS** ([`Qos`]): sensor streams use ROS 2's `rmw_qos_profile_sensor_data` (best effort,
//!   keep last 5, volatile); commands, speech, status and visualisation are reliable, keep last
//!   10, volatile (ROS 2's default profile, and what ros2_control's forward command controller
//!   subscribes with). A best-effort subscription matches both kinds of publisher.
//! - **Graph**: each [`RosNode`] is a ROS 2 node (`ros_discovery_info` with 16-byte GIDs, the
//!   format of Iron and later), so `ros2 node list` and `ros2 topic info` show it.
//!
//! # Loopback only: what goes out, and why
//!
//! A hard rule of the project: discovery and traffic never leave the machine, and nothing is
//! multicast on a real interface. Every participant is built by [`loopback_participant`]:
//! `DomainParticipantBuilder::new(domain).with_only_networks([127.0.0.1])` with RustDDS's
//! same-host loopback transport on. Reading rustdds-0.15.1 (`src/network/udp_sender.rs`,
//! `udp_listener.rs`, `util.rs`, `src/dds/participant.rs`, `src/rtps/loopback_same_host_design.md`)
//! and checking what the sockets do gives:
//! - **Multicast**: RustDDS opens one multicast *sender* socket per interface that is in
//!   `only_networks` *and* has the `IFF_MULTICAST` flag, and joins `239.255.0.1` only on those.
//!   Linux's `lo` has no `IFF_MULTICAST` flag (`ip link show lo`: `<LOOPBACK,UP,LOWER_UP>`), so
//!   with `only_networks = [127.0.0.1]` there is no multicast socket at all: every send to the
//!   SPDP multicast locator loops over an empty list (`send_to_locator`, `try_send_to_locator`),
//!   and `/proc/net/igmp` shows no group joined by the process. (On a system whose `lo` does
//!   carry the flag, the multicast would go out on `lo` only, which still stays on the machine.)
//!   The multicast *listener* sockets still bind `0.0.0.0:7400+250·domain` (and `+1`): that
//!   receives, it sends nothing.
//! - **Discovery**: with `same_host_loopback` (RustDDS's default, kept on here), the SPDP writer
//!   also sends its announcements by unicast to `127.0.0.1` at the well-known SPDP unicast ports
//!   of participant ids 0..12 (`7410 + 250·domain + 2·id`), which is how two participants (or
//!   RustDDS and CycloneDDS configured with `<Peers><Peer address="127.0.0.1"/>`) find each other
//!   with no multicast anywhere.
//! - **Locators**: the participant advertises only `127.0.0.1` unicast locators (the
//!   `only_networks` filter applies to the advertised locators), so peers send their user data to
//!   `127.0.0.1`. The unicast sockets bind `0.0.0.0` (RustDDS has no bind-address knob): they
//!   accept datagrams on any local address, but the only addresses RustDDS sends to are the ones
//!   peers advertise, and a loopback peer is recognised as same-host and answered on `127.0.0.1`.
//! - **Checked**: under `strace -f -e trace=sendto,sendmsg,sendmmsg,setsockopt` the loopback
//!   tests of this module (`tests/dds_loopback.rs`, five tests, ten participants) made 4583 UDP
//!   sends, every one to `127.0.0.1`, none to `239.255.0.1`, and no `IP_ADD_MEMBERSHIP` (only the
//!   `IP_DROP_MEMBERSHIP` of the listeners' shutdown, which fails: nothing was joined). The test
//!   `shutdown_joins_the_spinner_and_only_loopback_is_advertised` asserts it from inside: every
//!   locator a peer advertises is `127.0.0.1` unicast, and `/proc/net/igmp` lists `239.255.0.1`
//!   on no interface but `lo`. The same trace of the CycloneDDS interop test shows tandem's side
//!   sending to `127.0.0.1` only; CycloneDDS itself, configured with `multicast="false"` and
//!   `AllowMulticast false`, still sends one 16-byte probe to `239.255.0.1` out of `lo` with
//!   TTL 0 when it starts (its test of whether multicast loops back on the loopback interface),
//!   which never leaves the host.
//! - **No network namespace is needed** (`unshare -n` works here as root, should a test ever
//!   want one): nothing above depends on which other interfaces the machine has.
//!
//! # Threads
//!
//! RustDDS runs its own event-loop and discovery threads per participant (joined when the
//! participant is dropped). `ros2-client`'s node needs its `Spinner` (ROS graph, `/clock`) polled:
//! [`RosNode`] runs it on one thread of its own, stopped and joined by [`RosNode::shutdown`] or on
//! drop. Subscriptions need no thread: [`RosSubscription::take`] reads what RustDDS has queued and
//! [`RosSubscription::recv_timeout`] parks the calling thread until RustDDS's waker unparks it.

mod node;
mod topics;

pub use node::{
    RosNode, RosPublisher, RosSubscription, Sample, SubscriptionStats, TypeConflict,
    loopback_participant,
};
pub use topics::{ExecTopics, RobotTopics};

use ros2_client::{MessageTypeName, Name, NodeName};

/// The two QoS profiles tandem uses (RTPS/DDS QoS policies, ROS 2 profile names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Qos {
    /// ROS 2's `rmw_qos_profile_sensor_data`: best effort, keep last 5, volatile. For streams where
    /// the newest sample is all that matters (joint states, wrench, perceived poses, gripper
    /// state): a lost sample is never resent, and a best-effort subscription matches reliable and
    /// best-effort publishers alike.
    SensorData,
    /// Reliable, keep last 10, volatile (ROS 2's default profile, `rclcpp::QoS(10)`): commands,
    /// speech, status, tf and visualisation. A publisher never blocks: when 10 samples wait for
    /// an acknowledgement (a subscriber that stopped reading), [`RosPublisher::publish`] returns
    /// [`DdsError::WouldBlock`] at once instead of stalling a control loop.
    Reliable,
}

impl Qos {
    /// The history depth (KEEP_LAST).
    pub fn depth(self) -> usize {
        match self {
            Qos::SensorData => 5,
            Qos::Reliable => 10,
        }
    }

    /// The `ros2-client` profile.
    pub(crate) fn profile(self) -> ros2_client::QosProfile {
        use ros2_client::{
            QosProfile,
            qos::{Durability, History, Reliability, WhenFull},
        };
        let reliability = match self {
            Qos::SensorData => Reliability::BestEffort,
            Qos::Reliable => Reliability::Reliable {
                when_full: WhenFull::Fail,
            },
        };
        QosProfile::subscription_default()
            .reliability(reliability)
            .durability(Durability::Volatile)
            .history(History::KeepLast {
                depth: self.depth(),
            })
    }
}

/// Errors of the DDS transport; each names the topic and the ROS 2 type involved.
#[derive(Debug, Clone, thiserror::Error)]
pub enum DdsError {
    /// The DDS participant (UDP sockets, threads) could not be created.
    #[error("DDS domain {domain}: cannot create the participant: {reason}")]
    Participant {
        /// The DDS domain (ROS_DOMAIN_ID).
        domain: u16,
        /// What RustDDS said.
        reason: String,
    },
    /// The ROS 2 node could not be created (a bad name, or the spinner thread).
    #[error("ROS 2 node {name:?}: {reason}")]
    Node {
        /// The node's name.
        name: String,
        /// What went wrong.
        reason: String,
    },
    /// A topic name that is not an absolute ROS 2 name.
    #[error("topic {topic:?}: {reason}")]
    TopicName {
        /// The name given.
        topic: String,
        /// What is expected.
        reason: String,
    },
    /// A ROS 2 type name not of the form `package/msg/Name`.
    #[error("type {ty:?}: not a ROS 2 message type name package/msg/Name")]
    TypeName {
        /// The name.
        ty: String,
    },
    /// Creating the DDS topic, writer or reader failed.
    #[error("topic {topic} ({ty}): cannot create the {what}: {reason}")]
    Create {
        /// The ROS 2 topic.
        topic: String,
        /// The ROS 2 type.
        ty: &'static str,
        /// `publisher` or `subscription`.
        what: &'static str,
        /// What the middleware said.
        reason: String,
    },
    /// Writing a sample failed.
    #[error("topic {topic} ({ty}): publish failed: {reason}")]
    Publish {
        /// The ROS 2 topic.
        topic: String,
        /// The ROS 2 type.
        ty: &'static str,
        /// What the middleware said.
        reason: String,
    },
    /// A reliable publisher's window of unacknowledged samples is full (a subscriber stopped
    /// acknowledging); the sample was not sent.
    #[error(
        "topic {topic} ({ty}): {depth} samples unacknowledged by a reliable subscriber; \
         sample not sent"
    )]
    WouldBlock {
        /// The ROS 2 topic.
        topic: String,
        /// The ROS 2 type.
        ty: &'static str,
        /// The window (the history depth).
        depth: usize,
    },
    /// A received sample did not decode as the topic's type (a publisher of another type on the
    /// same topic name, or a corrupt payload). The sample is dropped.
    #[error("topic {topic}: a sample did not decode as {ty}: {reason}")]
    Decode {
        /// The ROS 2 topic.
        topic: String,
        /// The ROS 2 type expected.
        ty: &'static str,
        /// What the decoder said.
        reason: String,
    },
    /// Discovery shows remote endpoints on our topics with other types.
    #[error("{}", TypeConflict::describe_all(.0))]
    TypeConflict(Vec<TypeConflict>),
}

/// The DDS topic of an absolute ROS 2 topic name: `/a/b` → `rt/a/b` (ROS 2 design article
/// "Topic and Service name mapping to DDS": prefix `rt` for topics). Checked with the rules of
/// [`crate::config::check_topic_name`] and `ros2-client`'s `Name` (no `__`).
pub fn dds_topic_name(topic: &str) -> Result<String, DdsError> {
    let bad = |reason: String| DdsError::TopicName {
        topic: topic.to_string(),
        reason,
    };
    crate::config::check_topic_name(topic).map_err(bad)?;
    let name = Name::parse(topic).map_err(|e| bad(format!("not a ROS 2 name: {e:?}")))?;
    // An absolute name does not depend on the node's namespace.
    let root = NodeName::new("/", "tandem").map_err(|e| bad(format!("{e:?}")))?;
    Ok(name.to_dds_name("rt", &root, ""))
}

/// Splits a ROS 2 type name `package/msg/Name` into `ros2-client`'s [`MessageTypeName`].
pub(crate) fn message_type_name(ty: &str) -> Result<MessageTypeName, DdsError> {
    let ok_part = |s: &str| {
        !s.is_empty()
            && s.starts_with(|c: char| c.is_ascii_alphabetic())
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    match ty.split('/').collect::<Vec<_>>()[..] {
        [pkg, "msg", name] if ok_part(pkg) && ok_part(name) => Ok(MessageTypeName::new(pkg, name)),
        _ => Err(DdsError::TypeName { ty: ty.to_string() }),
    }
}

/// The DDS type name of a ROS 2 message type: `sensor_msgs/msg/JointState` →
/// `sensor_msgs::msg::dds_::JointState_` (the IDL that `rosidl_generator_dds_idl` generates).
pub fn dds_type_name(ty: &str) -> Result<String, DdsError> {
    Ok(message_type_name(ty)?.dds_msg_type())
}

/// The ROS 2 form of a DDS type name (`pkg::msg::dds_::Name_` → `pkg/msg/Name`), or the DDS name
/// itself when it is not a ROS 2 type (for messages).
pub fn ros_type_name(dds: &str) -> String {
    let parts: Vec<&str> = dds.split("::").collect();
    match parts[..] {
        [pkg, kind, "dds_", name] if name.ends_with('_') && name.len() > 1 => {
            format!("{pkg}/{kind}/{}", &name[..name.len() - 1])
        }
        _ => dds.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_map_as_ros2_maps_them() {
        assert_eq!(dds_topic_name("/joint_states").unwrap(), "rt/joint_states");
        assert_eq!(
            dds_topic_name("/wrist_ft/wrench").unwrap(),
            "rt/wrist_ft/wrench"
        );
        assert!(matches!(
            dds_topic_name("joint_states"),
            Err(DdsError::TopicName { .. })
        ));
        let e = dds_topic_name("/a__b").unwrap_err().to_string();
        assert!(e.contains("/a__b"), "{e}");
        assert_eq!(
            dds_type_name("sensor_msgs/msg/JointState").unwrap(),
            "sensor_msgs::msg::dds_::JointState_"
        );
        assert_eq!(
            dds_type_name("std_msgs/msg/String").unwrap(),
            "std_msgs::msg::dds_::String_"
        );
        assert!(dds_type_name("std_msgs/String").is_err());
        assert!(dds_type_name("std_msgs/msg/").is_err());
        assert_eq!(
            ros_type_name("geometry_msgs::msg::dds_::PoseStamped_"),
            "geometry_msgs/msg/PoseStamped"
        );
        assert_eq!(ros_type_name("ShapeType"), "ShapeType");
    }

    #[test]
    fn handles_move_to_the_threads_that_use_them() {
        fn send<T: Send>() {}
        send::<RosNode>();
        send::<RosPublisher<crate::msg::JointState>>();
        send::<RosSubscription<crate::msg::JointState>>();
        send::<RobotTopics>();
        send::<ExecTopics>();
        send::<DdsError>();
    }

    #[test]
    fn qos_profiles_are_the_documented_ones() {
        use ros2_client::qos::{History, Reliability};
        let s = Qos::SensorData.profile();
        assert_eq!(s.reliability, Reliability::BestEffort);
        assert_eq!(s.history, History::KeepLast { depth: 5 });
        let r = Qos::Reliable.profile();
        assert!(matches!(r.reliability, Reliability::Reliable { .. }));
        assert_eq!(r.history, History::KeepLast { depth: 10 });
    }
}
