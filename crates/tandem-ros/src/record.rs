//! An episode as a rosbag2 bag: tandem's quantities on the configured ROS 2 topics.
//!
//! [`EpisodeRecorder`] takes what the executive sees and sends, in tandem's own types, and writes
//! them as the ROS 2 messages a robot running tandem would publish ([`RosConfig`]'s topics and
//! frames; every stamp and log time is the episode's clock, seconds → nanoseconds):
//!
//! | topic (default) | type | when |
//! | --- | --- | --- |
//! | `/joint_states` | `sensor_msgs/JointState` (names from the robot's chain; position, velocity, measured effort) | control rate |
//! | `/wrist_ft/wrench` | `geometry_msgs/WrenchStamped` (tool frame) | control rate |
//! | `/effort_controller/commands` | `std_msgs/Float64MultiArray` (the joint torques sent) | control rate |
//! | `/gripper/state` | `sensor_msgs/JointState` ([`gripper_state`]) | control rate |
//! | `/gripper/command` | `std_msgs/String` (`open`, `close`) | when the command changes |
//! | `/tf` | `tf2_msgs/TFMessage`: base → link1 → … → link*n* → tool from the forward kinematics of the controller's chain, base → foot and base → shoe (perceived, stamped at capture) | tf rate |
//! | `/perception/foot_pose`, `/perception/shoe_pose` | `geometry_msgs/PoseStamped` (stamp = capture time) | each new camera measurement |
//! | `/tts/say`, `/speech/heard` | `std_msgs/String` | each utterance |
//! | `/tandem/status` | `std_msgs/String`, one JSON [`Status`] | on change, and at the status rate |
//! | `/tandem/hsmm_gaussians` | `visualization_msgs/MarkerArray`: DELETEALL, then one ellipsoid per product Gaussian | each primitive (and re-planned targets) |
//! | `/tandem/lqt_reference` | `nav_msgs/Path` | with the Gaussians |
//!
//! **Rates.** The control loop runs at 1 kHz; the bag keeps joint states, wrench, torque command
//! and gripper state at [`RecorderOptions::control_rate`], 100 Hz by default (every 10th tick:
//! a tenth of the size, and still ten samples per 0.1 s of motion), `/tf` at the configured tf
//! rate (`rates.tf`, 50 Hz). Decimation keeps the first tick and then each tick at or after the
//! next multiple of the period (no drift; a gap restarts the grid).
//!
//! **Ellipsoids.** A Gaussian's position block Σ (3×3) is drawn as a `SPHERE` marker scaled to
//! the 2-sigma ellipsoid: Σ = V diag(λ) Vᵀ (symmetric eigen-decomposition), the marker's
//! orientation V (a proper rotation), its diameters 4√λᵢ (±2σ along each principal axis). For a
//! tracker target given by its precision Λ over [p, e, v, ω], Σ is the position marginal,
//! (Λ_pp − Λ_po Λ_oo⁺ Λ_op)⁻¹ (the Schur complement; Bishop, *PRML*, 2006, eq. 2.79 with 2.88),
//! Λ_oo⁺ the pseudo-inverse, as the velocity blocks of a target may carry no precision.

use crate::bag::{BagError, BagSummary, BagWriter, Qos};
use crate::config::RosConfig;
use crate::msg::{
    ColorRGBA, Float64MultiArray, Header, JointState, Marker, MarkerArray, Path as PathMsg, Pose,
    PoseStamped, StringMsg, TFMessage, Time, Transform, TransformStamped, Vector3, Wrench,
    WrenchStamped,
};
use nalgebra::{Isometry3, Matrix3, Rotation3, SMatrix, Translation3, UnitQuaternion};
use std::path::Path;
use tandem_control::{Chain, PoseTarget, Robot, Vector7, Workspace};
use tandem_sim::{GripperCommand, Observation};

pub use crate::link::Status;

/// How often the recorder writes what it is given every control tick.
#[derive(Clone, Debug, PartialEq)]
pub struct RecorderOptions {
    /// Joint states, wrench, torque command and gripper state, Hz (default 100).
    pub control_rate: f64,
    /// `/tf`, Hz (default: the configuration's `rates.tf`).
    pub tf_rate: f64,
    /// The status when unchanged, Hz (default: the configuration's `rates.status`).
    pub status_rate: f64,
}

impl RecorderOptions {
    /// 100 Hz control data; tf and status at the configuration's rates.
    pub fn from_config(cfg: &RosConfig) -> RecorderOptions {
        RecorderOptions {
            control_rate: 100.0,
            tf_rate: cfg.rates.tf,
            status_rate: cfg.rates.status,
        }
    }

    fn check(&self) -> Result<(), String> {
        for (k, v) in [
            ("control_rate", self.control_rate),
            ("tf_rate", self.tf_rate),
            ("status_rate", self.status_rate),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 10_000.0) {
                return Err(format!("{k} must be in (0, 10000] Hz, not {v}"));
            }
        }
        Ok(())
    }
}

/// Keeps the first call and then each one at or after the next multiple of the period.
#[derive(Clone, Copy, Debug)]
struct Every {
    period: f64,
    next: f64,
}

impl Every {
    fn new(rate: f64) -> Every {
        Every {
            period: 1.0 / rate,
            next: f64::NEG_INFINITY,
        }
    }

    fn due(&mut self, t: f64) -> bool {
        // Half a microsecond of slack for the float clock (ticks are 1 ms apart).
        if t + 5e-7 < self.next {
            return false;
        }
        self.next += self.period;
        if self.next <= t {
            self.next = t + self.period;
        }
        true
    }
}

fn ns(t: f64) -> u64 {
    Time::from_secs(t).nanos()
}

/// The gripper as a `sensor_msgs/JointState` (the layout of `topics.gripper_state`, the robot
/// node's: [`crate::bridge::gripper_message`]).
pub fn gripper_state(obs: &Observation) -> JointState {
    crate::bridge::gripper_message(obs, Header::at(obs.t, ""))
}

/// The 2-sigma ellipsoid of a position Gaussian (see the module doc): its pose (centre `mean`,
/// axes the eigenvectors of `cov`) and diameters 4√λᵢ; `None` for a covariance that is not
/// finite, symmetric positive semi-definite.
pub fn ellipsoid(
    mean: &nalgebra::Vector3<f64>,
    cov: &Matrix3<f64>,
) -> Option<(Isometry3<f64>, nalgebra::Vector3<f64>)> {
    if !(mean.iter().all(|v| v.is_finite()) && cov.iter().all(|v| v.is_finite())) {
        return None;
    }
    let sym = (cov + cov.transpose()) * 0.5;
    let scale = sym.abs().max().max(f64::MIN_POSITIVE);
    if (cov - sym).abs().max() > 1e-9 * scale {
        return None;
    }
    let eig = sym.symmetric_eigen();
    if eig.eigenvalues.iter().any(|&l| l < -1e-12 * scale) {
        return None;
    }
    let mut v = eig.eigenvectors;
    if v.determinant() < 0.0 {
        v.set_column(2, &(-v.column(2)));
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(v));
    let d = eig.eigenvalues.map(|l| 4.0 * l.max(0.0).sqrt());
    Some((Isometry3::from_parts(Translation3::from(*mean), rot), d))
}

/// The position covariance of a tracker target: the marginal of its precision over [p, e, v, ω]
/// (see the module doc); `None` when the position is not constrained (singular Schur
/// complement).
pub fn target_position_covariance(t: &PoseTarget) -> Option<Matrix3<f64>> {
    let l = &t.lambda;
    let lpp: Matrix3<f64> = l.fixed_view::<3, 3>(0, 0).into_owned();
    let lpo: SMatrix<f64, 3, 9> = l.fixed_view::<3, 9>(0, 3).into_owned();
    let loo: SMatrix<f64, 9, 9> = l.fixed_view::<9, 9>(3, 3).into_owned();
    let loo = (loo + loo.transpose()) * 0.5;
    let eig = loo.symmetric_eigen();
    let top = eig.eigenvalues.abs().max();
    let mut pinv = SMatrix::<f64, 9, 9>::zeros();
    for i in 0..9 {
        let li = eig.eigenvalues[i];
        if li > 1e-12 * top && li > 0.0 {
            let u = eig.eigenvectors.column(i);
            pinv += u * u.transpose() / li;
        }
    }
    let s = lpp - lpo * pinv * lpo.transpose();
    let s = (s + s.transpose()) * 0.5;
    let se = s.symmetric_eigen();
    if se.eigenvalues.iter().any(|&x| !(x.is_finite() && x > 0.0)) {
        return None;
    }
    let inv = se.eigenvectors
        * Matrix3::from_diagonal(&se.eigenvalues.map(|x| 1.0 / x))
        * se.eigenvectors.transpose();
    Some(inv)
}

/// The LQT's step-wise reference: the mean pose of the target of each step of the state sequence
/// (μ of `targets[seq[k]]`, k = 0, 1, …; indices out of range are skipped).
pub fn lqt_reference(targets: &[PoseTarget], seq: &[usize]) -> Vec<Isometry3<f64>> {
    seq.iter()
        .filter_map(|&k| targets.get(k))
        .map(|t| Isometry3::from_parts(Translation3::from(t.position), t.orientation))
        .collect()
}

/// Records an episode into a rosbag2 MCAP file (see the module doc).
pub struct EpisodeRecorder {
    bag: BagWriter,
    cfg: RosConfig,
    chain: Chain,
    tool: Isometry3<f64>,
    ws: Workspace,
    control: Every,
    tf_every: Every,
    status_every: Every,
    joints: JointState,
    tf: TFMessage,
    last_part: Option<f64>,
    last_garment: Option<f64>,
    last_gripper: GripperCommand,
    last_status: Option<String>,
}

impl EpisodeRecorder {
    /// Creates the bag at `path` (refused if it exists, unless `force`) for `robot`, with the
    /// topics and frames of `cfg`; every topic is declared up front with its QoS (sensor data for
    /// the sensors and the camera, tf2's for `/tf`, reliable for the rest), so a bag lists them
    /// all even when some never carried a message.
    pub fn create(
        path: &Path,
        force: bool,
        cfg: &RosConfig,
        robot: &Robot,
        opts: &RecorderOptions,
    ) -> Result<EpisodeRecorder, BagError> {
        opts.check().map_err(|what| BagError::Mcap {
            path: path.display().to_string(),
            what: format!("recorder options: {what}"),
        })?;
        let mut bag = BagWriter::create(path, force)?;
        let t = &cfg.topics;
        bag.declare::<JointState>(&t.joint_states, Qos::SENSOR_DATA)?;
        bag.declare::<WrenchStamped>(&t.wrench, Qos::SENSOR_DATA)?;
        bag.declare::<PoseStamped>(&t.part_pose, Qos::SENSOR_DATA)?;
        bag.declare::<PoseStamped>(&t.garment_pose, Qos::SENSOR_DATA)?;
        bag.declare::<JointState>(&t.gripper_state, Qos::SENSOR_DATA)?;
        bag.declare::<TFMessage>(&t.tf, Qos::TF)?;
        bag.declare::<Float64MultiArray>(&t.torque_command, Qos::RELIABLE)?;
        for s in [&t.gripper_command, &t.say, &t.heard, &t.status] {
            bag.declare::<StringMsg>(s, Qos::RELIABLE)?;
        }
        bag.declare::<MarkerArray>(&t.markers, Qos::RELIABLE)?;
        bag.declare::<PathMsg>(&t.reference, Qos::RELIABLE)?;
        let chain = robot.chain.clone();
        let n = chain.dof();
        let joints = JointState {
            header: Header::default(),
            name: chain.joint_names().iter().map(|s| s.to_string()).collect(),
            position: vec![0.0; n],
            velocity: vec![0.0; n],
            effort: vec![0.0; n],
        };
        let f = &cfg.frames;
        let link = |i: usize| format!("{}{}", f.link_prefix, i + 1);
        let mut transforms = Vec::with_capacity(n + 3);
        for i in 0..n {
            let parent = if i == 0 { f.base.clone() } else { link(i - 1) };
            transforms.push(TransformStamped {
                header: Header::at(0.0, &parent),
                child_frame_id: link(i),
                transform: Transform::default(),
            });
        }
        transforms.push(TransformStamped {
            header: Header::at(0.0, &link(n.saturating_sub(1))),
            child_frame_id: f.tool.clone(),
            transform: Transform::default(),
        });
        Ok(EpisodeRecorder {
            bag,
            cfg: cfg.clone(),
            ws: chain.workspace(),
            tool: robot.tool,
            chain,
            control: Every::new(opts.control_rate),
            tf_every: Every::new(opts.tf_rate),
            status_every: Every::new(opts.status_rate),
            joints,
            tf: TFMessage { transforms },
            last_part: None,
            last_garment: None,
            last_gripper: GripperCommand::Keep,
            last_status: None,
        })
    }

    /// The bag (for topics of the caller's own).
    pub fn bag(&mut self) -> &mut BagWriter {
        &mut self.bag
    }

    /// One control tick: what the robot sensed (`obs`) and what was sent (`torques`, `gripper`).
    /// Writes the control data and `/tf` when due, the camera's poses when new, the gripper
    /// command when it changes.
    pub fn tick(
        &mut self,
        obs: &Observation,
        torques: &Vector7,
        gripper: GripperCommand,
    ) -> Result<(), BagError> {
        let t = obs.t;
        let at = ns(t);
        if self.control.due(t) {
            self.write_control(obs, torques)?;
        }
        if gripper != GripperCommand::Keep && gripper != self.last_gripper {
            let data = if gripper == GripperCommand::Open {
                "open"
            } else {
                "close"
            };
            let topic = self.cfg.topics.gripper_command.clone();
            self.bag
                .write(&topic, at, &StringMsg { data: data.into() })?;
        }
        self.last_gripper = gripper;
        for (m, last, topic) in [
            (&obs.part, &mut self.last_part, &self.cfg.topics.part_pose),
            (
                &obs.garment,
                &mut self.last_garment,
                &self.cfg.topics.garment_pose,
            ),
        ] {
            if let Some(m) = m
                && *last != Some(m.stamp)
            {
                *last = Some(m.stamp);
                let msg = PoseStamped {
                    header: Header::at(m.stamp, &self.cfg.frames.base),
                    pose: Pose::from(&m.pose),
                };
                self.bag.write(topic, at, &msg)?;
            }
        }
        if self.tf_every.due(t) {
            self.write_tf(obs)?;
        }
        Ok(())
    }

    fn write_control(&mut self, obs: &Observation, torques: &Vector7) -> Result<(), BagError> {
        let at = ns(obs.t);
        let n = self.chain.dof();
        let topics = &self.cfg.topics;
        let j = &mut self.joints;
        j.header.stamp = Time::from_secs(obs.t);
        j.position.copy_from_slice(&obs.arm.q.as_slice()[..n]);
        j.velocity.copy_from_slice(&obs.arm.dq.as_slice()[..n]);
        j.effort.copy_from_slice(&obs.tau_measured.as_slice()[..n]);
        self.bag.write(&topics.joint_states, at, &self.joints)?;
        let w = WrenchStamped {
            header: Header::at(obs.t, &self.cfg.frames.tool),
            wrench: Wrench {
                force: Vector3::from(obs.wrist_force),
                torque: Vector3::from(obs.wrist_moment),
            },
        };
        self.bag.write(&topics.wrench, at, &w)?;
        let cmd = Float64MultiArray::vector("joint_efforts", torques.as_slice()[..n].to_vec());
        self.bag.write(&topics.torque_command, at, &cmd)?;
        self.bag
            .write(&topics.gripper_state, at, &gripper_state(obs))?;
        Ok(())
    }

    fn write_tf(&mut self, obs: &Observation) -> Result<(), BagError> {
        let n = self.chain.dof();
        let stamp = Time::from_secs(obs.t);
        let tool = self
            .chain
            .tool_pose(&obs.arm.q.as_slice()[..n], &self.tool, &mut self.ws);
        let mut prev = Isometry3::identity();
        for i in 0..n {
            let body = self.ws.body_pose(i);
            let tr = &mut self.tf.transforms[i];
            tr.header.stamp = stamp;
            tr.transform = Transform::from(&(prev.inverse() * body));
            prev = body;
        }
        let tr = &mut self.tf.transforms[n];
        tr.header.stamp = stamp;
        tr.transform = Transform::from(&(prev.inverse() * tool));
        self.tf.transforms.truncate(n + 1);
        let f = &self.cfg.frames;
        for (m, child) in [(&obs.part, &f.part), (&obs.garment, &f.garment)] {
            if let Some(m) = m {
                self.tf.transforms.push(TransformStamped {
                    header: Header::at(m.stamp, &f.base),
                    child_frame_id: child.clone(),
                    transform: Transform::from(&m.pose),
                });
            }
        }
        self.bag.write(&self.cfg.topics.tf, ns(obs.t), &self.tf)
    }

    /// What the robot says (`topics.say`).
    pub fn say(&mut self, t: f64, text: &str) -> Result<(), BagError> {
        let topic = self.cfg.topics.say.clone();
        self.bag
            .write(&topic, ns(t), &StringMsg { data: text.into() })
    }

    /// What the user said (`topics.heard`).
    pub fn heard(&mut self, t: f64, text: &str) -> Result<(), BagError> {
        let topic = self.cfg.topics.heard.clone();
        self.bag
            .write(&topic, ns(t), &StringMsg { data: text.into() })
    }

    /// The status: written when it differs from the last one written, and otherwise at the
    /// status rate.
    pub fn status(&mut self, t: f64, status: &Status) -> Result<(), BagError> {
        let json = serde_json::to_string(status).map_err(|e| BagError::Mcap {
            path: self.bag.path().display().to_string(),
            what: format!("status as JSON: {e}"),
        })?;
        // Changed: anything but the clock.
        let key = serde_json::to_string(&Status {
            t: 0.0,
            ..status.clone()
        })
        .unwrap_or_default();
        let changed = self.last_status.as_deref() != Some(key.as_str());
        if !(self.status_every.due(t) || changed) {
            return Ok(());
        }
        let topic = self.cfg.topics.status.clone();
        self.bag.write(&topic, ns(t), &StringMsg { data: json })?;
        self.last_status = Some(key);
        Ok(())
    }

    /// A primitive's product Gaussians (`targets`, one ellipsoid each; targets whose position is
    /// unconstrained are skipped) and its LQT reference (`reference`, poses `dt` seconds apart
    /// from `t`; see [`lqt_reference`]).
    pub fn primitive(
        &mut self,
        t: f64,
        targets: &[PoseTarget],
        reference: &[Isometry3<f64>],
        dt: f64,
    ) -> Result<(), BagError> {
        let at = ns(t);
        let base = self.cfg.frames.base.clone();
        let header = Header::at(t, &base);
        let mut markers = vec![Marker {
            header: header.clone(),
            ns: "hsmm".into(),
            action: Marker::DELETEALL,
            ..Marker::default()
        }];
        let last = targets.len().saturating_sub(1).max(1) as f32;
        for (i, g) in targets.iter().enumerate() {
            let Some((pose, d)) =
                target_position_covariance(g).and_then(|c| ellipsoid(&g.position, &c))
            else {
                continue;
            };
            let s = i as f32 / last;
            markers.push(Marker {
                header: header.clone(),
                ns: "hsmm".into(),
                id: i as i32,
                kind: Marker::SPHERE,
                action: Marker::ADD,
                pose: Pose::from(&pose),
                scale: Vector3::from(d),
                color: ColorRGBA {
                    r: s,
                    g: 0.4,
                    b: 1.0 - s,
                    a: 0.35,
                },
                ..Marker::default()
            });
        }
        let topics = self.cfg.topics.clone();
        self.bag
            .write(&topics.markers, at, &MarkerArray { markers })?;
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let path = PathMsg {
            header,
            poses: reference
                .iter()
                .enumerate()
                .map(|(k, p)| PoseStamped {
                    header: Header::at(t + k as f64 * dt, &base),
                    pose: Pose::from(p),
                })
                .collect(),
        };
        self.bag.write(&topics.reference, at, &path)
    }

    /// Closes the current chunk and flushes the file (bounds what a killed process loses).
    pub fn flush(&mut self) -> Result<(), BagError> {
        self.bag.flush()
    }

    /// Finishes the bag (summary and index); see [`BagWriter::finish`].
    pub fn finish(&mut self) -> Result<BagSummary, BagError> {
        self.bag.finish()
    }
}

/// An episode's recorder shared between the executive's control loop (a
/// [`tandem_exec::robot::Tap`]: every tick, every primitive's targets) and its log (a listener:
/// speech, what was heard, status), for `tandem run --bag` and `tandem ros exec --bag`.
///
/// The first write error is kept and ends the recording (the episode goes on; the bag holds what
/// came before it); [`BagRecording::finish`] reports it. The file is flushed once per simulated
/// second, so a process that is killed loses at most the last second (the reader keeps what
/// precedes a damage).
#[derive(Clone)]
pub struct BagRecording {
    inner: std::sync::Arc<std::sync::Mutex<Shared>>,
}

struct Shared {
    rec: Option<EpisodeRecorder>,
    error: Option<BagError>,
    dt: f64,
    status: Status,
    next_flush: f64,
}

impl Shared {
    fn keep(&mut self, r: Result<(), BagError>) {
        if let Err(e) = r {
            self.rec = None;
            self.error.get_or_insert(e);
        }
    }
}

fn lock(m: &std::sync::Mutex<Shared>) -> std::sync::MutexGuard<'_, Shared> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl BagRecording {
    /// Records through `rec` (made by [`EpisodeRecorder::create`]); `dt` is the control period
    /// (the LQT reference's step).
    pub fn new(rec: EpisodeRecorder, dt: f64) -> BagRecording {
        BagRecording {
            inner: std::sync::Arc::new(std::sync::Mutex::new(Shared {
                rec: Some(rec),
                error: None,
                dt,
                status: Status::default(),
                next_flush: 1.0,
            })),
        }
    }

    /// The control loop's side.
    pub fn tap(&self) -> Box<dyn tandem_exec::robot::Tap + Send> {
        Box::new(self.clone())
    }

    /// The log's side: utterances on `topics.say`, what was heard on `topics.heard`, the status
    /// (as the status topic carries it) on `topics.status`.
    pub fn listener(&self) -> impl FnMut(&tandem_exec::log::LogLine) + Send + 'static {
        let me = self.clone();
        move |line| {
            use tandem_exec::log::Record;
            let mut g = lock(&me.inner);
            let t = line.t_sim;
            let changed = g.status.update(line);
            let status = g.status.clone();
            let Some(rec) = g.rec.as_mut() else { return };
            let r = match &line.record {
                Record::Utterance { text, .. } | Record::Question { text, .. } => rec.say(t, text),
                Record::Heard { text, .. } => rec.heard(t, text),
                _ if changed => rec.status(t, &status),
                _ => Ok(()),
            };
            g.keep(r);
        }
    }

    /// Finishes the bag: its summary, or the first error met while recording.
    pub fn finish(&self) -> Result<BagSummary, BagError> {
        let mut g = lock(&self.inner);
        if let Some(e) = g.error.take() {
            return Err(e);
        }
        match g.rec.as_mut() {
            Some(rec) => rec.finish(),
            None => Err(BagError::Mcap {
                path: String::new(),
                what: "the bag was already finished".into(),
            }),
        }
    }
}

impl tandem_exec::robot::Tap for BagRecording {
    fn tick(&mut self, obs: &Observation, tau: &Vector7, gripper: GripperCommand) {
        let mut g = lock(&self.inner);
        let flush = obs.t >= g.next_flush;
        if flush {
            g.next_flush = obs.t.floor() + 1.0;
        }
        let Some(rec) = g.rec.as_mut() else { return };
        let mut r = rec.tick(obs, tau, gripper);
        if flush && r.is_ok() {
            r = rec.flush();
        }
        g.keep(r);
    }

    fn primitive(&mut self, t: f64, _name: &str, targets: &[PoseTarget], seq: &[usize]) {
        let mut g = lock(&self.inner);
        let dt = g.dt;
        let Some(rec) = g.rec.as_mut() else { return };
        let reference = lqt_reference(targets, seq);
        let r = rec.primitive(t, targets, &reference, dt);
        g.keep(r);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3 as V3;

    #[test]
    fn decimation_keeps_the_grid_without_drift() {
        let mut e = Every::new(100.0);
        let kept: Vec<u64> = (0..1000u64).filter(|&k| e.due(k as f64 * 1e-3)).collect();
        assert_eq!(kept.len(), 100);
        assert!(kept.iter().enumerate().all(|(i, &k)| k == 10 * i as u64));
        // A gap restarts the grid at the next tick.
        let mut e = Every::new(100.0);
        assert!(e.due(0.0) && !e.due(0.005) && e.due(0.5) && !e.due(0.505) && e.due(0.51));
    }

    #[test]
    fn ellipsoid_axes_and_two_sigma_diameters() {
        // σ = (0.01, 0.02, 0.03) along the axes rotated 30° about z.
        let r = Rotation3::from_axis_angle(&V3::z_axis(), 0.5);
        let d = Matrix3::from_diagonal(&V3::new(1e-4, 4e-4, 9e-4));
        let cov = r.matrix() * d * r.matrix().transpose();
        let mean = V3::new(0.1, 0.2, 0.3);
        let (pose, diam) = ellipsoid(&mean, &cov).unwrap();
        assert!((pose.translation.vector - mean).norm() < 1e-12);
        // Each axis k of the marker's frame, scaled by its variance, reproduces Σ.
        let rot = pose.rotation.to_rotation_matrix();
        let back = rot.matrix()
            * Matrix3::from_diagonal(&diam.map(|x| (x / 4.0).powi(2)))
            * rot.matrix().transpose();
        assert!((back - cov).abs().max() < 1e-12, "{back}");
        let mut sorted: Vec<f64> = diam.iter().copied().collect();
        sorted.sort_by(f64::total_cmp);
        for (a, b) in sorted.iter().zip([0.04, 0.08, 0.12]) {
            assert!((a - b).abs() < 1e-12, "{sorted:?}");
        }
        assert!(rot.matrix().determinant() > 0.0);
        assert!(ellipsoid(&mean, &Matrix3::from_diagonal(&V3::new(1.0, -1.0, 1.0))).is_none());
        assert!(ellipsoid(&mean, &(Matrix3::identity() * f64::NAN)).is_none());
    }

    #[test]
    fn target_covariance_is_the_position_marginal() {
        // A 12-D precision with position–velocity coupling and no ω precision: the marginal of
        // the position is the top-left block of the inverse of the 9-D part.
        let mut a = SMatrix::<f64, 9, 9>::identity();
        for i in 0..9 {
            for j in 0..9 {
                a[(i, j)] += 0.1 * ((i * 7 + j * 3) % 5) as f64;
            }
        }
        let sigma9 = a * a.transpose() * 1e-4;
        let lam9 = sigma9.try_inverse().unwrap();
        let mut lambda = tandem_control::PosePrecision::zeros();
        lambda.fixed_view_mut::<9, 9>(0, 0).copy_from(&lam9);
        let t = PoseTarget {
            position: V3::zeros(),
            orientation: UnitQuaternion::identity(),
            velocity: V3::zeros(),
            angular_velocity: V3::zeros(),
            lambda,
        };
        let c = target_position_covariance(&t).unwrap();
        let want: Matrix3<f64> = sigma9.fixed_view::<3, 3>(0, 0).into_owned();
        assert!(
            (c - want).abs().max() < 1e-9 * want.abs().max(),
            "{c} vs {want}"
        );
        let iso = Isometry3::identity();
        let at = PoseTarget::at_pose(&iso, 1e4, 1e3);
        let c = target_position_covariance(&at).unwrap();
        assert!((c - Matrix3::identity() * 1e-4).abs().max() < 1e-15);
        let free = PoseTarget::at_pose(&iso, 0.0, 1e3);
        assert!(target_position_covariance(&free).is_none());
    }

    #[test]
    fn reference_follows_the_state_sequence() {
        let iso = |z: f64| Isometry3::translation(0.0, 0.0, z);
        let ts = [
            PoseTarget::at_pose(&iso(0.0), 1.0, 1.0),
            PoseTarget::at_pose(&iso(1.0), 1.0, 1.0),
        ];
        let r = lqt_reference(&ts, &[0, 0, 1, 7]);
        let z: Vec<f64> = r.iter().map(|p| p.translation.vector.z).collect();
        assert_eq!(z, [0.0, 0.0, 1.0]);
    }
}
