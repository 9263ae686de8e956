//! The robot boundary's two ends over ROS 2: [`DdsExecLink`] (the executive's node) and
//! [`DdsRobotLink`] (the robot's node), each a [`crate::dds::RosNode`] with the topic bundle of
//! its side ([`crate::dds::ExecTopics`], [`crate::dds::RobotTopics`]).
//!
//! Receiving: every call takes what all of the side's subscriptions hold, the joint states
//! (executive) or the torque commands (robot) last, since they close a tick; when nothing is
//! there it parks on that pacing stream until a sample arrives or the timeout passes. Sending:
//! a reliable publisher whose window is full ([`crate::dds::DdsError::WouldBlock`]: the other
//! side stopped acknowledging) drops that sample and counts it, so a control loop never stalls on
//! the network; any other failure is an error.
//!
//! One peer: every 100 ms each end checks, from discovery, that one participant publishes its
//! pacing stream (the joint states, the torque commands); a second robot on the executive's
//! domain, or a second executive on the robot's, is a link error that halts the episode (two
//! streams mixed into one would drive the arm from the wrong robot's state).

use crate::config::RosConfig;
use crate::dds::{DdsError, ExecTopics, RobotTopics, RosNode};
use crate::link::{ExecLink, LinkError, RobotLink, ToExec, ToRobot};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Samples dropped because a reliable window was full, over every link of the process.
pub static DROPPED: AtomicU64 = AtomicU64::new(0);

fn sent(r: Result<(), DdsError>) -> Result<(), LinkError> {
    match r {
        Ok(()) => Ok(()),
        Err(DdsError::WouldBlock { .. }) => {
            DROPPED.fetch_add(1, Ordering::Relaxed);
            Ok(())
        }
        Err(e) => Err(LinkError::Transport(e.to_string())),
    }
}

/// How often a link checks, from discovery, that it talks to one peer.
const PEER_CHECK: Duration = Duration::from_millis(100);

/// `Err` when more than one participant publishes on `topic`: two robots on one executive (or
/// two executives on one robot) would mix their streams, a fault no controller can ride out.
fn one_publisher<T: crate::msg::RosMessage>(
    node: &RosNode,
    topic: &str,
    who: &str,
    last: &mut Option<std::time::Instant>,
) -> Result<(), LinkError> {
    if last.is_some_and(|t| t.elapsed() < PEER_CHECK) {
        return Ok(());
    }
    *last = Some(std::time::Instant::now());
    let n = node.remote_publishers::<T>(topic);
    if n > 1 {
        return Err(LinkError::Transport(format!(
            "{n} publishers on {topic}: {who} (is another node on this domain? give each pair its own --domain)"
        )));
    }
    Ok(())
}

/// The executive's end over ROS 2.
pub struct DdsExecLink {
    topics: ExecTopics,
    buf: VecDeque<ToExec>,
    joint_states: String,
    checked: Option<std::time::Instant>,
    // Kept last: dropped after the topics (the node outlives its endpoints).
    node: RosNode,
}

impl DdsExecLink {
    /// A node named `name` with the executive's topics of `cfg`.
    pub fn new(name: &str, cfg: &RosConfig) -> Result<DdsExecLink, DdsError> {
        let mut node = RosNode::new(name, cfg)?;
        let topics = ExecTopics::new(&mut node, cfg)?;
        Ok(DdsExecLink {
            topics,
            buf: VecDeque::new(),
            joint_states: cfg.topics.joint_states.clone(),
            checked: None,
            node,
        })
    }

    /// The node (for discovery: waiting for the robot, the type check).
    pub fn node(&self) -> &RosNode {
        &self.node
    }

    /// The topics (to publish markers and the reference path).
    pub fn topics(&self) -> &ExecTopics {
        &self.topics
    }

    fn poll(&mut self) {
        let t = &self.topics;
        let b = &mut self.buf;
        b.extend(t.wrench.take().into_iter().map(|s| ToExec::Wrench(s.msg)));
        b.extend(
            t.gripper_state
                .take()
                .into_iter()
                .map(|s| ToExec::Gripper(s.msg)),
        );
        b.extend(t.part_pose.take().into_iter().map(|s| ToExec::Part(s.msg)));
        b.extend(
            t.garment_pose
                .take()
                .into_iter()
                .map(|s| ToExec::Garment(s.msg)),
        );
        b.extend(t.heard.take().into_iter().map(|s| ToExec::Heard(s.msg)));
        b.extend(
            t.joint_states
                .take()
                .into_iter()
                .map(|s| ToExec::JointState(s.msg)),
        );
    }
}

impl ExecLink for DdsExecLink {
    fn recv(&mut self, timeout: Duration) -> Result<Option<ToExec>, LinkError> {
        one_publisher::<crate::msg::JointState>(
            &self.node,
            &self.joint_states,
            "one executive drives one robot",
            &mut self.checked,
        )?;
        if self.buf.is_empty() {
            self.poll();
        }
        if self.buf.is_empty()
            && let Some(s) = self.topics.joint_states.recv_timeout(timeout)
        {
            // What arrived with it goes first, then this joint state, then any newer ones (a
            // tick never goes back in time).
            self.poll();
            let at = self
                .buf
                .iter()
                .position(|m| matches!(m, ToExec::JointState(_)))
                .unwrap_or(self.buf.len());
            self.buf.insert(at, ToExec::JointState(s.msg));
        }
        Ok(self.buf.pop_front())
    }

    fn send(&mut self, m: ToRobot) -> Result<(), LinkError> {
        let t = &self.topics;
        sent(match m {
            ToRobot::Torque(x) => t.torque_command.publish(x),
            ToRobot::Gripper(x) => t.gripper_command.publish(x),
            ToRobot::Say(x) => t.say.publish(x),
            ToRobot::Status(x) => t.status.publish(x),
        })
    }
}

/// The robot's end over ROS 2.
pub struct DdsRobotLink {
    topics: RobotTopics,
    buf: VecDeque<ToRobot>,
    torque_command: String,
    checked: Option<std::time::Instant>,
    node: RosNode,
}

impl DdsRobotLink {
    /// A node named `name` with the robot's topics of `cfg`.
    pub fn new(name: &str, cfg: &RosConfig) -> Result<DdsRobotLink, DdsError> {
        let mut node = RosNode::new(name, cfg)?;
        let topics = RobotTopics::new(&mut node, cfg)?;
        Ok(DdsRobotLink {
            topics,
            buf: VecDeque::new(),
            torque_command: cfg.topics.torque_command.clone(),
            checked: None,
            node,
        })
    }

    /// The node.
    pub fn node(&self) -> &RosNode {
        &self.node
    }

    fn poll(&mut self) {
        let t = &self.topics;
        let b = &mut self.buf;
        b.extend(
            t.gripper_command
                .take()
                .into_iter()
                .map(|s| ToRobot::Gripper(s.msg)),
        );
        b.extend(t.say.take().into_iter().map(|s| ToRobot::Say(s.msg)));
        b.extend(t.status.take().into_iter().map(|s| ToRobot::Status(s.msg)));
        b.extend(
            t.torque_command
                .take()
                .into_iter()
                .map(|s| ToRobot::Torque(s.msg)),
        );
    }
}

impl RobotLink for DdsRobotLink {
    fn recv(&mut self, timeout: Duration) -> Result<Option<ToRobot>, LinkError> {
        one_publisher::<crate::msg::Float64MultiArray>(
            &self.node,
            &self.torque_command,
            "one robot takes commands from one executive",
            &mut self.checked,
        )?;
        if self.buf.is_empty() {
            self.poll();
        }
        if self.buf.is_empty()
            && !timeout.is_zero()
            && let Some(s) = self.topics.torque_command.recv_timeout(timeout)
        {
            self.poll();
            let at = self
                .buf
                .iter()
                .position(|m| matches!(m, ToRobot::Torque(_)))
                .unwrap_or(self.buf.len());
            self.buf.insert(at, ToRobot::Torque(s.msg));
        }
        Ok(self.buf.pop_front())
    }

    fn send(&mut self, m: ToExec) -> Result<(), LinkError> {
        let t = &self.topics;
        sent(match m {
            ToExec::JointState(x) => t.joint_states.publish(x),
            ToExec::Wrench(x) => t.wrench.publish(x),
            ToExec::Gripper(x) => t.gripper_state.publish(x),
            ToExec::Part(x) => t.part_pose.publish(x),
            ToExec::Garment(x) => t.garment_pose.publish(x),
            ToExec::Heard(x) => t.heard.publish(x),
            ToExec::Tf(x) => t.tf.publish(x),
        })
    }
}
