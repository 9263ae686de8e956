//! The simulated world as a robot on the far side of a [`RobotLink`]: its drivers, its camera,
//! its speaker, and the simulated user who hears it.
//!
//! Every tick (1 kHz of simulated time) the node applies the latest torque command — or, when
//! none has come for [`SimNodeOptions::driver_timeout`] of wall time, the driver's own hold (the
//! world's operational-space hold on the nominal model, as a real arm's driver holds when its
//! command stream stops) — steps the world, and publishes what a robot publishes: the camera's
//! foot and shoe poses when a new capture arrives (stamped with the capture time, so the
//! camera's latency, noise and drop-outs travel as they are), the wrist wrench, the gripper
//! state, what the user said (`heard`), `/tf` at its rate, and the joint states last, which
//! close the tick. What the robot says (`say`) reaches the simulated user: the asks by their
//! sentences, anything else as an inform.
//!
//! Pacing: in real time (the default) a tick takes `dt` of wall time; in lockstep the node waits
//! for the executive's command to each joint state (at most [`SimNodeOptions::lockstep_timeout`],
//! then the driver holds), so an episode runs as fast as the two processes can exchange
//! messages, and the same on a loaded machine.
//!
//! The node is also the simulation's evaluator: the world's ground truth (safety bounds, the
//! user's reactions) goes into its own episode log, and [`SimOutcome`] carries the verdict. The
//! episode ends when the executive's status says it has finished, when the link closes, when
//! the executive has sent no command for [`SimNodeOptions::executive_timeout`] (once it had
//! started), at the simulated-time budget, or on SIGINT.

use crate::bridge::{SensorMessages, joint_names};
use crate::config::RosConfig;
use crate::link::{LinkError, RobotLink, Status, ToExec, ToRobot};
use crate::msg::{Header, StringMsg, TFMessage, Transform, TransformStamped};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use tandem_control::Vector7;
use tandem_exec::log::EpisodeLog;
use tandem_exec::robot::{Evaluation, GroundTruth, Robot, SimRobot};
use tandem_exec::task::{Request, TaskPackage};
use tandem_sim::world::{ArmCommand, Command, GripperCommand, Utterance, World};

/// How the node runs.
#[derive(Clone, Debug)]
pub struct SimNodeOptions {
    /// Lockstep (wait for each command) instead of real time.
    pub lockstep: bool,
    /// In lockstep, how long to wait for a command before the driver holds.
    pub lockstep_timeout: Duration,
    /// Once the executive has commanded, how long the robot goes on (holding) without a word
    /// from it before it ends the episode ("the executive fell silent"): a robot does not wait
    /// forever for a controller that is gone.
    pub executive_timeout: Duration,
    /// With no command for this long (wall time), the driver holds.
    pub driver_timeout: Duration,
    /// Simulated-time budget, seconds.
    pub max_time: f64,
    /// Seed (for the outcome).
    pub seed: u64,
}

impl Default for SimNodeOptions {
    fn default() -> Self {
        SimNodeOptions {
            lockstep: false,
            lockstep_timeout: Duration::from_millis(200),
            executive_timeout: Duration::from_secs(3),
            driver_timeout: Duration::from_millis(20),
            max_time: 330.0,
            seed: 1,
        }
    }
}

/// How a robot node's episode ended, as its evaluator saw it (one JSON line on stdout).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimOutcome {
    /// Seed of the world and the user.
    pub seed: u64,
    /// The evaluator's verdict (ground truth: fitted, scares, pull-offs, safety), its fields
    /// inline in the JSON line.
    #[serde(flatten)]
    pub evaluation: Evaluation,
    /// Simulated time, seconds.
    pub sim_time: f64,
    /// Ticks on which the driver held (no command in time).
    pub driver_holds: u64,
    /// Commands and requests refused (wrong length, non-finite, unknown words).
    pub refused: u64,
    /// Why the node stopped.
    pub ended_by: String,
}

/// Errors of the robot node.
#[derive(Debug, thiserror::Error)]
pub enum SimNodeError {
    /// The link failed.
    #[error("link: {0}")]
    Link(#[from] LinkError),
}

/// Runs the world `world` as a robot on `link` until the episode ends; the evaluator's records
/// go to `log`.
pub fn run_sim_node(
    world: World,
    link: &mut dyn RobotLink,
    cfg: &RosConfig,
    opts: &SimNodeOptions,
    log: &mut EpisodeLog,
    interrupt: &AtomicBool,
) -> Result<SimOutcome, SimNodeError> {
    let mut sim = SimRobot::for_task(world, &tandem_exec::task::TaskPackage::embedded());
    let names = joint_names(&sim.info().robot);
    let dof = names.len();
    let dt = sim.info().dt;
    let tf_every = ((1.0 / cfg.rates.tf) / dt).round().max(1.0) as u64;
    let js_every = ((1.0 / cfg.rates.joint_states) / dt).round().max(1.0) as u64;
    let garment = TaskPackage::embedded();
    let ask_bring = garment
        .ask_text(Request::BringBack)
        .unwrap_or_default()
        .to_string();
    let ask_still = garment
        .ask_text(Request::HoldStill)
        .unwrap_or_default()
        .to_string();
    let mut tau: Option<(Vector7, Instant)> = None;
    let mut fresh_cmd = false;
    let mut gripper = GripperCommand::Keep;
    let mut holds = 0u64;
    let refused = std::cell::Cell::new(0u64);
    let (mut last_part, mut last_garment) = (None::<f64>, None::<f64>);
    let start = Instant::now();
    let mut k: u64 = 0;
    let mut ended_by: String;
    // Handles one incoming message; returns Some(reason) when the episode is over.
    let handle = |m: ToRobot,
                  sim: &mut SimRobot,
                  tau: &mut Option<(Vector7, Instant)>,
                  fresh: &mut bool,
                  gripper: &mut GripperCommand|
     -> Option<String> {
        match m {
            ToRobot::Torque(a) => {
                if a.data.len() != dof || a.data.iter().any(|v| !v.is_finite()) {
                    refused.set(refused.get() + 1);
                    tracing::warn!(
                        "refused a torque command of {} values (expected {dof} finite ones)",
                        a.data.len()
                    );
                } else {
                    let mut t = Vector7::zeros();
                    t.as_mut_slice()[..dof].copy_from_slice(&a.data);
                    *tau = Some((t, Instant::now()));
                    *fresh = true;
                }
            }
            ToRobot::Gripper(s) => match s.data.trim() {
                "open" => *gripper = GripperCommand::Open,
                "close" => *gripper = GripperCommand::Close,
                other => {
                    refused.set(refused.get() + 1);
                    tracing::warn!("refused the gripper command {other:?} (open or close)");
                }
            },
            ToRobot::Say(s) => {
                let u = if s.data == ask_bring {
                    Utterance::AskToBringBack
                } else if s.data == ask_still {
                    Utterance::AskToHoldStill
                } else if let Some(q) = tandem_sim::Question::of_text(&s.data) {
                    Utterance::Question(q)
                } else {
                    Utterance::Inform { text: s.data }
                };
                sim.say(&u);
            }
            ToRobot::Status(s) => {
                if let Ok(st) = serde_json::from_str::<Status>(&s.data)
                    && st.state == "finished"
                {
                    return Some(format!(
                        "the executive finished ({})",
                        st.reason.unwrap_or_default()
                    ));
                }
            }
        }
        None
    };
    // Receives one message within `wait` and handles it: whether one came, or why the episode
    // is over.
    let recv_one = |link: &mut dyn RobotLink,
                    wait: Duration,
                    sim: &mut SimRobot,
                    tau: &mut Option<(Vector7, Instant)>,
                    fresh: &mut bool,
                    gripper: &mut GripperCommand|
     -> Result<bool, String> {
        match link.recv(wait) {
            Ok(Some(m)) => handle(m, sim, tau, fresh, gripper).map_or(Ok(true), Err),
            Ok(None) => Ok(false),
            Err(LinkError::Closed) => Err("the link closed".into()),
            Err(e) => Err(format!("the link failed: {e}")),
        }
    };
    'episode: loop {
        if let Some((_, at)) = tau
            && at.elapsed() > opts.executive_timeout
        {
            ended_by = format!(
                "the executive fell silent for {:.1} s",
                at.elapsed().as_secs_f64()
            );
            break;
        }
        if interrupt.load(Ordering::Relaxed) {
            ended_by = "interrupted".into();
            break;
        }
        if sim.time() >= opts.max_time {
            ended_by = format!("the simulated-time budget ({:.0} s) ran out", opts.max_time);
            break;
        }
        // Everything that has arrived.
        loop {
            match recv_one(
                link,
                Duration::ZERO,
                &mut sim,
                &mut tau,
                &mut fresh_cmd,
                &mut gripper,
            ) {
                Ok(true) => {}
                Ok(false) => break,
                Err(why) => {
                    ended_by = why;
                    break 'episode;
                }
            }
        }
        // Pacing.
        if opts.lockstep && k > 0 {
            let t0 = Instant::now();
            while !fresh_cmd && t0.elapsed() < opts.lockstep_timeout {
                let wait = Duration::from_millis(1);
                if let Err(why) =
                    recv_one(link, wait, &mut sim, &mut tau, &mut fresh_cmd, &mut gripper)
                {
                    ended_by = why;
                    break 'episode;
                }
                if interrupt.load(Ordering::Relaxed) {
                    break;
                }
            }
        } else if !opts.lockstep {
            let due = start + Duration::from_secs_f64(k as f64 * dt);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        // The command: the latest torques, or the driver's hold.
        let arm = match tau {
            Some((t, at)) if at.elapsed() <= opts.driver_timeout => ArmCommand::Torques(t),
            _ => {
                holds += 1;
                ArmCommand::Hold
            }
        };
        fresh_cmd = false;
        sim.step_world(&Command { arm, gripper });
        gripper = GripperCommand::Keep;
        sim.log_tick(log);
        k += 1;
        // Publish: the camera (new captures only), the wrench, the gripper, what was heard, tf;
        // the joint states last (they close the tick).
        let sent = publish(
            link,
            &mut sim,
            cfg,
            &names,
            k,
            (tf_every, js_every),
            (&mut last_part, &mut last_garment),
        );
        match sent {
            Ok(()) => {}
            Err(LinkError::Closed) => {
                ended_by = "the link closed".into();
                break;
            }
            Err(e) => {
                ended_by = format!("the link failed: {e}");
                break;
            }
        }
    }
    // The executive's last words may be waiting.
    while let Ok(Some(m)) = link.recv(Duration::ZERO) {
        if let ToRobot::Status(s) = m
            && let Ok(st) = serde_json::from_str::<Status>(&s.data)
            && st.state == "finished"
        {
            ended_by = format!("the executive finished ({})", st.reason.unwrap_or_default());
        }
    }
    Ok(SimOutcome {
        seed: opts.seed,
        evaluation: sim.evaluation(),
        sim_time: sim.time(),
        driver_holds: holds,
        refused: refused.get(),
        ended_by,
    })
}

/// Publishes one tick's messages (see the module doc).
fn publish(
    link: &mut dyn RobotLink,
    sim: &mut SimRobot,
    cfg: &RosConfig,
    names: &[String],
    k: u64,
    (tf_every, js_every): (u64, u64),
    (last_part, last_garment): (&mut Option<f64>, &mut Option<f64>),
) -> Result<(), LinkError> {
    let obs = sim.observe();
    let msgs = SensorMessages::of(&obs, names, &cfg.frames);
    if let Some(f) = msgs.part.clone()
        && *last_part != obs.part.map(|m| m.stamp)
    {
        *last_part = obs.part.map(|m| m.stamp);
        link.send(ToExec::Part(f))?;
    }
    if let Some(s) = msgs.garment.clone()
        && *last_garment != obs.garment.map(|m| m.stamp)
    {
        *last_garment = obs.garment.map(|m| m.stamp);
        link.send(ToExec::Garment(s))?;
    }
    for (_, r) in sim.heard() {
        link.send(ToExec::Heard(StringMsg {
            data: r.text().into(),
        }))?;
    }
    if k.is_multiple_of(tf_every) {
        let mut tf = TFMessage::default();
        let mut put = |child: &str, p: &tandem_sim::Pose, t: f64| {
            tf.transforms.push(TransformStamped {
                header: Header::at(t, &cfg.frames.base),
                child_frame_id: child.into(),
                transform: Transform::from(p),
            });
        };
        put(&cfg.frames.tool, &obs.ee_pose, obs.t);
        if let Some(m) = obs.part {
            put(&cfg.frames.part, &m.pose, m.stamp);
        }
        if let Some(m) = obs.garment {
            put(&cfg.frames.garment, &m.pose, m.stamp);
        }
        link.send(ToExec::Tf(tf))?;
    }
    if k.is_multiple_of(js_every) {
        link.send(ToExec::Wrench(msgs.wrench))?;
        link.send(ToExec::Gripper(msgs.gripper))?;
        link.send(ToExec::JointState(msgs.joint_state))?;
    }
    Ok(())
}
