//! The two ends of the robot boundary as message streams.
//!
//! [`ToExec`] is what a robot and its sensors send the executive, [`ToRobot`] what the executive
//! sends back; an [`ExecLink`] is the executive's end, a [`RobotLink`] the robot's. The ROS 2
//! transport (`crate::dds`) is one implementation, each variant a topic of
//! [`crate::config::Topics`]; [`memory_pair`] is another, two in-process channels, which the nodes'
//! tests use to run both ends without a network.

use crate::msg::{Float64MultiArray, JointState, PoseStamped, StringMsg, TFMessage, WrenchStamped};
use serde::{Deserialize, Serialize};
use std::sync::mpsc;
use std::time::Duration;

/// Robot → executive.
#[derive(Clone, Debug, PartialEq)]
pub enum ToExec {
    /// `joint_states`.
    JointState(JointState),
    /// `wrench`.
    Wrench(WrenchStamped),
    /// `gripper_state`.
    Gripper(JointState),
    /// `foot_pose`.
    Part(PoseStamped),
    /// `shoe_pose`.
    Garment(PoseStamped),
    /// `heard`: what the speech recognizer heard the user say.
    Heard(StringMsg),
    /// `tf`: the tool, the perceived foot and shoe (the executive does not need it).
    Tf(TFMessage),
}

/// Executive → robot (and whoever listens).
#[derive(Clone, Debug, PartialEq)]
pub enum ToRobot {
    /// `torque_command`: joint torques, N m, in the order of the joint states.
    Torque(Float64MultiArray),
    /// `gripper_command`: `open` or `close`.
    Gripper(StringMsg),
    /// `say`: what the robot says.
    Say(StringMsg),
    /// `status`: one JSON object ([`Status`]).
    Status(StringMsg),
}

/// Errors of a link.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// The other end is gone (the channel closed, the transport shut down).
    #[error("the link is closed")]
    Closed,
    /// The transport failed.
    #[error("{0}")]
    Transport(String),
}

/// The executive's end of the boundary.
pub trait ExecLink: Send {
    /// The next message, waiting at most `timeout`; `Ok(None)` when nothing came.
    fn recv(&mut self, timeout: Duration) -> Result<Option<ToExec>, LinkError>;
    /// Sends a message.
    fn send(&mut self, m: ToRobot) -> Result<(), LinkError>;
}

/// The robot's end of the boundary.
pub trait RobotLink: Send {
    /// The next message, waiting at most `timeout`; `Ok(None)` when nothing came.
    fn recv(&mut self, timeout: Duration) -> Result<Option<ToRobot>, LinkError>;
    /// Sends a message.
    fn send(&mut self, m: ToExec) -> Result<(), LinkError>;
}

/// The executive's end of an in-process pair.
pub struct MemoryExecLink {
    rx: mpsc::Receiver<ToExec>,
    tx: mpsc::Sender<ToRobot>,
}

/// The robot's end of an in-process pair.
pub struct MemoryRobotLink {
    rx: mpsc::Receiver<ToRobot>,
    tx: mpsc::Sender<ToExec>,
}

/// Two connected in-process ends.
pub fn memory_pair() -> (MemoryExecLink, MemoryRobotLink) {
    let (to_exec_tx, to_exec_rx) = mpsc::channel();
    let (to_robot_tx, to_robot_rx) = mpsc::channel();
    (
        MemoryExecLink {
            rx: to_exec_rx,
            tx: to_robot_tx,
        },
        MemoryRobotLink {
            rx: to_robot_rx,
            tx: to_exec_tx,
        },
    )
}

fn recv_from<T>(rx: &mpsc::Receiver<T>, timeout: Duration) -> Result<Option<T>, LinkError> {
    match rx.recv_timeout(timeout) {
        Ok(m) => Ok(Some(m)),
        Err(mpsc::RecvTimeoutError::Timeout) => Ok(None),
        Err(mpsc::RecvTimeoutError::Disconnected) => Err(LinkError::Closed),
    }
}

impl ExecLink for MemoryExecLink {
    fn recv(&mut self, timeout: Duration) -> Result<Option<ToExec>, LinkError> {
        recv_from(&self.rx, timeout)
    }
    fn send(&mut self, m: ToRobot) -> Result<(), LinkError> {
        self.tx.send(m).map_err(|_| LinkError::Closed)
    }
}

impl RobotLink for MemoryRobotLink {
    fn recv(&mut self, timeout: Duration) -> Result<Option<ToRobot>, LinkError> {
        recv_from(&self.rx, timeout)
    }
    fn send(&mut self, m: ToExec) -> Result<(), LinkError> {
        self.tx.send(m).map_err(|_| LinkError::Closed)
    }
}

/// The executive's status message (one JSON object on the status topic).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// Simulated time, seconds.
    pub t: f64,
    /// `running` or `finished`.
    pub state: String,
    /// The current action (ground name), if any.
    pub action: Option<String>,
    /// Index of the current action in the episode.
    pub index: usize,
    /// The motion primitives it runs.
    pub primitives: Vec<String>,
    /// The next actions the policy plans after a replan (the plan from the observed state).
    pub plan: Vec<String>,
    /// Replans so far.
    pub replans: usize,
    /// At the end: whether the executive believes the shoe is fitted.
    pub fitted: Option<bool>,
    /// At the end: why the episode ended.
    pub reason: Option<String>,
}

impl Status {
    /// Takes one episode-log line: the clock always, and the action, plan, replans or end it
    /// reports; `true` when the line changed anything but the clock (a status worth sending).
    pub fn update(&mut self, line: &tandem_exec::log::LogLine) -> bool {
        let st = self;
        use tandem_exec::log::Record;
        st.t = line.t_sim;
        match &line.record {
            Record::EpisodeStart { .. } => st.state = "running".into(),
            Record::Action {
                step,
                action,
                primitives,
                ..
            } => {
                st.index = *step;
                st.action = Some(action.clone());
                st.primitives = primitives.clone();
                if st.plan.first() == Some(action) {
                    st.plan.remove(0);
                }
            }
            Record::Replan { next_action, .. } => {
                st.replans += 1;
                st.plan = next_action.iter().cloned().collect();
            }
            Record::EpisodeEnd { fitted, detail, .. } => {
                st.state = "finished".into();
                st.fitted = Some(*fitted);
                st.reason = Some(detail.clone());
                st.action = None;
            }
            _ => return false,
        }
        true
    }
}
