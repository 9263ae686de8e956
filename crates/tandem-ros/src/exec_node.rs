//! The executive's side of the boundary: [`LinkRobot`], a [`tandem_exec::robot::Robot`] whose
//! sensors and actuators are the messages of an [`ExecLink`] (ROS 2 topics, or an in-process
//! pair), with its own control thread.
//!
//! The control thread owns the link. For every joint state it receives (the robot's control tick)
//! it rebuilds the observation ([`crate::bridge::Assembler`]), wakes the executive, and waits up
//! to the command deadline for the executive's torques computed from that observation; when none
//! come in time — the executive is planning, logging, or gone — it sends a hold instead (gravity
//! compensation and a joint-space PD towards where the arm was when the hold began, on the
//! nominal model), so the arm is commanded every tick whatever the executive does. Every command
//! goes through the limits of [`crate::config::Limits`] first: a command with a non-finite torque
//! is refused and the hold sent instead ([`LoopStats::refused`]), each joint is clamped to its
//! share of the model's torque limit and to the largest step from the previous command
//! ([`LoopStats::limited`]), and the message carries exactly the arm's joints (a 6-joint arm's
//! command never has a seventh value).
//!
//! The overrun guard: a command that comes after its tick's deadline is dropped (the hold went
//! instead); when [`OVERRUN_LATE`] of the last [`OVERRUN_WINDOW`] commands came late the robot
//! halts ([`RobotError::Overrun`]): an executive that keeps missing its deadline computes from
//! stale states while its arm alternates between its torques and the hold. What was applied on
//! each tick is reported back ([`Robot::applied`]), so the executive's disturbance observer is
//! fed the torque the arm got.
//!
//! The speed guard ([`crate::config::Limits::guard_speed`]): on every joint state the control
//! thread itself computes the end-effector speed on the nominal model and the distance to the
//! last perceived foot (as the body's brake measures it, [`tandem_exec::body::dist_to_part`]);
//! above the guard speed near the foot it brakes the arm ([`GUARD_DAMPING`]) in place of the
//! executive's torques or the hold, latched as the body's brake is (released below
//! [`tandem_exec::body::BRAKE_RELEASE`] of the guard speed, not before
//! [`tandem_exec::body::BRAKE_MIN_ENGAGED`]). The body brakes earlier (its monitor trips at
//! 0.36 m/s); the guard is for when the executive's brake cannot act in time: its commands late,
//! computed from stale states, or dropped. The foot is the last one the camera gave, however old;
//! until one has been seen, only the bound anywhere ([`GUARD_FAR_SPEED`]) applies. The guard runs
//! in the executive's process: when that process itself is starved of CPU, the robot's own
//! driver (its hold on a stale command stream) is what acts. (Measured before the guard: with
//! the host taking CPU from the nodes, the arm alternating between late commands and holds
//! passed the 0.40 m/s bound by 1 %.)
//!
//! The watchdog: no joint state for `watchdog.joint_states_ms` (or no wrench for
//! `watchdog.wrench_ms`), or none at all within `watchdog.startup_ms` of the start, halts the
//! robot: the executive's next [`Robot::step`] returns [`RobotError::Silent`], the episode ends
//! with that reason in the log, and the control thread keeps sending the hold.

use crate::bridge::Assembler;
use crate::config::RosConfig;
use crate::link::{ExecLink, LinkError, ToExec, ToRobot};
use crate::msg::{Float64MultiArray, StringMsg};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tandem_control::{ArmModel, Vector7};
use tandem_exec::robot::{Robot, RobotError, RobotInfo};
use tandem_sim::UserRemark;
use tandem_sim::world::{GripperCommand, Observation, Utterance};

/// Gain of the hold's PD, 1/s² (times the mass matrix: about 2.5 Hz on every joint).
pub const HOLD_KP: f64 = 250.0;
/// Damping of the hold's PD, 1/s (about critical for [`HOLD_KP`]).
pub const HOLD_KD: f64 = 30.0;

/// The control thread's timing figures.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoopStats {
    /// Joint states received (control ticks).
    pub ticks: u64,
    /// Ticks on which the executive's command came in time.
    pub commanded: u64,
    /// Ticks on which the hold was sent instead (the command was late, or refused).
    pub held: u64,
    /// Commands of the executive refused (a non-finite torque): the hold was sent instead
    /// (counted in `held` too).
    pub refused: u64,
    /// Commands changed by the limits.
    pub limited: u64,
    /// Messages that did not decode or were refused by the bridge.
    pub bad_messages: u64,
    /// Largest interval between two joint states, milliseconds.
    pub max_gap_ms: f64,
    /// Commands of the executive that came after their tick's deadline (dropped; the hold went
    /// instead).
    pub late: u64,
    /// Ticks on which the speed guard braked the arm in place of any other command (a subset of
    /// `commanded` + `held`: the tick is counted by the command that came, or the hold, which
    /// the brake then replaced).
    pub guarded: u64,
    /// Times the speed guard engaged.
    pub guard_engaged: u64,
}

/// Joint-space deceleration of the speed guard's brake, 1/s: q̈ = −k q̇ on the nominal model
/// (computed-torque damping, so every joint slows at the same rate and the end-effector velocity
/// J q̇ falls with them, in about 1/k).
pub const GUARD_DAMPING: f64 = 30.0;

/// The speed guard also brakes above this end-effector speed anywhere, m/s (the body's brake's
/// bound far from the foot); it is the only bound while no foot has been perceived.
pub const GUARD_FAR_SPEED: f64 = 0.6;

/// The overrun guard's window, ticks.
pub const OVERRUN_WINDOW: u32 = 100;
/// The overrun guard trips when this many of the last [`OVERRUN_WINDOW`] commands came late: an
/// executive that keeps missing its deadline computes from stale states, and its arm alternates
/// between its torques and the hold (cf. libfranka's `communication_constraints_violation`).
pub const OVERRUN_LATE: u32 = 20;

struct Cmd {
    seq: u64,
    tau: Vector7,
    gripper: GripperCommand,
}

struct Shared {
    obs: Observation,
    seq: u64,
    cmd: Option<Cmd>,
    outbox: Vec<ToRobot>,
    heard: Vec<(f64, UserRemark)>,
    halted: Option<RobotError>,
    stop: bool,
    stats: LoopStats,
    /// The torques sent on the last few ticks, by the tick's sequence number.
    applied: std::collections::VecDeque<(u64, Vector7)>,
    /// The episode is over: the watchdog no longer halts (the robot may stop publishing).
    ended: bool,
}

type Sync = Arc<(Mutex<Shared>, Condvar)>;

fn lock(s: &Sync) -> MutexGuard<'_, Shared> {
    // A poisoned lock means the other thread panicked; its data is still the last consistent one.
    s.0.lock().unwrap_or_else(|e| e.into_inner())
}

/// The robot on the other side of an [`ExecLink`] (see the module doc).
pub struct LinkRobot {
    info: RobotInfo,
    shared: Sync,
    thread: Option<JoinHandle<()>>,
    interrupt: &'static AtomicBool,
    step_timeout: Duration,
    /// The tick the executive's last command was for.
    commanded_seq: Option<u64>,
    /// The tick of the last observation the executive read (its next command is computed from
    /// it, and is late if that tick's deadline has passed); 0: none since the last step.
    observed_seq: std::sync::atomic::AtomicU64,
}

impl LinkRobot {
    /// Starts the control thread on `link` and waits for the first joint state (at most
    /// `watchdog.startup_ms`); `info` is the nominal knowledge of the arm and the task;
    /// `deadline` is how long the control thread waits for the executive's command each tick
    /// before holding; `interrupt` (SIGINT) stops it.
    pub fn start(
        link: Box<dyn ExecLink>,
        info: RobotInfo,
        cfg: &RosConfig,
        deadline: Duration,
        interrupt: &'static AtomicBool,
    ) -> Result<LinkRobot, RobotError> {
        let asm = Assembler::new(info.robot.clone(), info.garment, 2.5 / cfg.rates.camera);
        let shared: Sync = Arc::new((
            Mutex::new(Shared {
                obs: asm.observation(),
                seq: 0,
                cmd: None,
                outbox: Vec::new(),
                heard: Vec::new(),
                halted: None,
                stop: false,
                stats: LoopStats::default(),
                applied: std::collections::VecDeque::with_capacity(8),
                ended: false,
            }),
            Condvar::new(),
        ));
        let ctl = Control {
            link,
            asm,
            model: ArmModel::new(info.robot.clone()),
            shared: shared.clone(),
            cfg: cfg.clone(),
            deadline,
            tau_max: info.robot.limits.tau_max,
            dof: info.robot.dof(),
            last_tau: None,
            hold_at: None,
            gripper: GripperCommand::Keep,
            interrupt,
            late_window: std::collections::VecDeque::with_capacity(OVERRUN_WINDOW as usize),
            guard: Guard::default(),
            garment: info.garment,
        };
        let thread = std::thread::Builder::new()
            .name("tandem-control".into())
            .spawn(move || ctl.run())
            .map_err(|e| RobotError::Link(format!("cannot start the control thread: {e}")))?;
        let step_timeout = Duration::from_secs_f64(
            (2.0 * cfg.watchdog.joint_states_ms.max(cfg.watchdog.wrench_ms)) / 1000.0,
        );
        let r = LinkRobot {
            info,
            shared,
            thread: Some(thread),
            interrupt,
            step_timeout,
            commanded_seq: None,
            observed_seq: std::sync::atomic::AtomicU64::new(0),
        };
        // Wait for the first joint state (the control thread's startup watchdog ends the wait).
        let mut g = lock(&r.shared);
        while g.seq == 0 && g.halted.is_none() {
            g = r.shared.1.wait(g).unwrap_or_else(|e| e.into_inner());
        }
        if let Some(e) = g.halted.clone() {
            drop(g);
            return Err(e);
        }
        drop(g);
        Ok(r)
    }

    /// The control thread's figures so far.
    pub fn stats(&self) -> LoopStats {
        lock(&self.shared).stats
    }

    /// Publishes a status (or anything else) to the robot side, from any thread.
    pub fn sender(&self) -> StatusSender {
        StatusSender {
            shared: self.shared.clone(),
        }
    }

    /// The episode is over: from now on the watchdog and the overrun guard no longer halt (the
    /// robot may stop publishing once it has the final status); the hold goes on.
    pub fn end_episode(&self) {
        lock(&self.shared).ended = true;
    }

    /// Stops the control thread (after it has sent what is queued) and returns its figures.
    pub fn shutdown(mut self) -> LoopStats {
        self.stop_thread();
        self.stats()
    }

    fn stop_thread(&mut self) {
        lock(&self.shared).stop = true;
        self.shared.1.notify_all();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for LinkRobot {
    fn drop(&mut self) {
        self.stop_thread();
    }
}

/// Queues messages for the robot side from another thread (the log listener's status).
#[derive(Clone)]
pub struct StatusSender {
    shared: Sync,
}

impl StatusSender {
    /// Queues `m`; the control thread sends it within a millisecond.
    pub fn send(&self, m: ToRobot) {
        lock(&self.shared).outbox.push(m);
    }
}

impl Robot for LinkRobot {
    fn info(&self) -> &RobotInfo {
        &self.info
    }

    fn time(&self) -> f64 {
        lock(&self.shared).obs.t
    }

    fn observe(&self) -> Observation {
        let g = lock(&self.shared);
        self.observed_seq.store(g.seq, Ordering::Relaxed);
        g.obs
    }

    fn step(&mut self, tau: &Vector7, gripper: GripperCommand) -> Result<(), RobotError> {
        if self.interrupt.load(Ordering::Relaxed) {
            return Err(RobotError::Interrupted);
        }
        let mut g = lock(&self.shared);
        if let Some(e) = &g.halted {
            return Err(e.clone());
        }
        let now = g.seq;
        // The command is for the tick it was computed from (the last observation read), so a
        // command that took longer than its deadline is recognised as late.
        let seq = match self.observed_seq.swap(0, Ordering::Relaxed) {
            0 => now,
            s => s.min(now),
        };
        self.commanded_seq = Some(seq);
        g.cmd = Some(Cmd {
            seq,
            tau: *tau,
            gripper,
        });
        self.shared.1.notify_all();
        let t0 = Instant::now();
        while g.seq == now && g.halted.is_none() {
            let left = self.step_timeout.saturating_sub(t0.elapsed());
            if left.is_zero() {
                return Err(RobotError::Silent {
                    ms: t0.elapsed().as_secs_f64() * 1000.0,
                    what: "no joint state after a command".into(),
                });
            }
            g = self
                .shared
                .1
                .wait_timeout(g, left)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        match &g.halted {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }

    fn say(&mut self, u: &Utterance) {
        let text = match u {
            Utterance::Inform { text } => text.clone(),
            Utterance::AskToBringBack => ask_text(tandem_exec::task::Request::BringBack),
            Utterance::AskToHoldStill => ask_text(tandem_exec::task::Request::HoldStill),
            Utterance::Question(q) => q.text().to_string(),
        };
        lock(&self.shared)
            .outbox
            .push(ToRobot::Say(StringMsg { data: text }));
    }

    fn heard(&mut self) -> Vec<(f64, UserRemark)> {
        std::mem::take(&mut lock(&self.shared).heard)
    }

    fn applied(&self) -> Option<Vector7> {
        // What went out on the tick the last command was for (or the one after, when the
        // command was in time only for that one).
        let want = self.commanded_seq?;
        let g = lock(&self.shared);
        g.applied
            .iter()
            .find(|(s, _)| *s == want)
            .or_else(|| g.applied.iter().find(|(s, _)| *s == want + 1))
            .map(|(_, t)| *t)
    }
}

/// The remark a recognised sentence is, if it is one of [`UserRemark::ALL`] (case and
/// surrounding space ignored).
pub fn remark_of(text: &str) -> Option<UserRemark> {
    let t = text.trim();
    UserRemark::ALL
        .into_iter()
        .find(|r| r.text().eq_ignore_ascii_case(t))
}

struct Control {
    link: Box<dyn ExecLink>,
    asm: Assembler,
    model: ArmModel,
    shared: Sync,
    cfg: RosConfig,
    deadline: Duration,
    tau_max: Vector7,
    dof: usize,
    last_tau: Option<Vector7>,
    hold_at: Option<Vector7>,
    gripper: GripperCommand,
    interrupt: &'static AtomicBool,
    /// Per tick of the last [`OVERRUN_WINDOW`]: did a command come late?
    late_window: std::collections::VecDeque<bool>,
    /// The speed guard's state.
    guard: Guard,
    /// The shoe's geometry (for the distance to the foot).
    garment: tandem_sim::GarmentGeometry,
}

/// The speed guard (see the module doc).
#[derive(Default)]
struct Guard {
    /// The last perceived foot (the camera's poses come at 30 Hz, with gaps).
    part: Option<tandem_sim::Pose>,
    /// When (robot time) the engaged guard engaged.
    engaged_at: Option<f64>,
}

impl Guard {
    /// Whether the guard brakes on this observation (engages, or stays engaged).
    fn brakes(
        &mut self,
        obs: &Observation,
        info: &tandem_sim::GarmentGeometry,
        l: &crate::config::Limits,
    ) -> (bool, bool) {
        if let Some(m) = obs.part {
            self.part = Some(m.pose);
        }
        let v = obs.ee_vel.norm();
        let near = self.part.is_some_and(|f| {
            tandem_exec::body::dist_to_part(info, &f, &obs.ee_pose, obs.holding) < l.guard_distance
        });
        let engage = (near && v > l.guard_speed) || v > GUARD_FAR_SPEED;
        let newly = engage && self.engaged_at.is_none();
        if newly {
            self.engaged_at = Some(obs.t);
        }
        // Released on speed, not before BRAKE_MIN_ENGAGED of the robot's time (or at once if
        // its stamps went backwards: a latch that never releases would lock the executive out).
        let bound = if near { l.guard_speed } else { GUARD_FAR_SPEED };
        if let Some(t0) = self.engaged_at
            && v < tandem_exec::body::BRAKE_RELEASE * bound
            && (obs.t - t0 >= tandem_exec::body::BRAKE_MIN_ENGAGED || obs.t < t0)
        {
            self.engaged_at = None;
        }
        (self.engaged_at.is_some(), newly)
    }
}

impl Control {
    fn halt(&mut self, e: RobotError) {
        let mut g = lock(&self.shared);
        if g.halted.is_none() {
            tracing::warn!("{e}");
            g.halted = Some(e);
        }
        drop(g);
        self.shared.1.notify_all();
    }

    fn run(mut self) {
        let start = Instant::now();
        let mut last_js: Option<Instant> = None;
        let mut last_wrench: Option<Instant> = None;
        let w = self.cfg.watchdog.clone();
        let ms = |d: Duration| d.as_secs_f64() * 1000.0;
        loop {
            let stop = lock(&self.shared).stop;
            if stop {
                self.flush();
                break;
            }
            let now = Instant::now();
            let (halted, ended) = {
                let g = lock(&self.shared);
                (g.halted.is_some(), g.ended)
            };
            if !halted && !ended {
                match last_js {
                    Some(t) if ms(now - t) > w.joint_states_ms => self.halt(RobotError::Silent {
                        ms: ms(now - t),
                        what: "no joint state".into(),
                    }),
                    None if ms(now - start) > w.startup_ms => self.halt(RobotError::Silent {
                        ms: ms(now - start),
                        what: "no joint state since the start".into(),
                    }),
                    _ => {}
                }
                if let (Some(_), Some(t)) = (last_js, last_wrench)
                    && ms(now - t) > w.wrench_ms
                {
                    self.halt(RobotError::Silent {
                        ms: ms(now - t),
                        what: "no wrist wrench".into(),
                    });
                }
                if self.interrupt.load(Ordering::Relaxed) {
                    self.halt(RobotError::Interrupted);
                }
            }
            match self.link.recv(Duration::from_millis(1)) {
                Ok(Some(m)) => {
                    let r = match m {
                        ToExec::JointState(js) => match self.asm.joint_state(&js) {
                            Ok(()) => {
                                let t = Instant::now();
                                if let Some(p) = last_js {
                                    let mut g = lock(&self.shared);
                                    g.stats.max_gap_ms = g.stats.max_gap_ms.max(ms(t - p));
                                }
                                last_js = Some(t);
                                last_wrench.get_or_insert(t);
                                self.tick();
                                Ok(())
                            }
                            Err(e) => Err(e.to_string()),
                        },
                        ToExec::Wrench(m) => {
                            last_wrench = Some(Instant::now());
                            self.asm.wrench(&m).map_err(|e| e.to_string())
                        }
                        ToExec::Gripper(m) => self.asm.gripper(&m).map_err(|e| e.to_string()),
                        ToExec::Part(m) => self.asm.part(&m).map_err(|e| e.to_string()),
                        ToExec::Garment(m) => self.asm.garment(&m).map_err(|e| e.to_string()),
                        ToExec::Tf(_) => Ok(()),
                        ToExec::Heard(s) => {
                            match remark_of(&s.data) {
                                Some(r) => {
                                    let mut g = lock(&self.shared);
                                    let t = g.obs.t;
                                    g.heard.push((t, r));
                                }
                                None => tracing::info!("heard {:?} (not a known remark)", s.data),
                            }
                            Ok(())
                        }
                    };
                    if let Err(e) = r {
                        tracing::warn!("refused a message: {e}");
                        lock(&self.shared).stats.bad_messages += 1;
                    }
                }
                Ok(None) => {}
                Err(LinkError::Closed) => {
                    self.halt(RobotError::Link("the link closed".into()));
                    break;
                }
                Err(e) => self.halt(RobotError::Link(e.to_string())),
            }
            self.flush();
        }
    }

    /// Sends what is queued (speech, status).
    fn flush(&mut self) {
        let out = std::mem::take(&mut lock(&self.shared).outbox);
        for m in out {
            if let Err(e) = self.link.send(m) {
                tracing::warn!("cannot send: {e}");
            }
        }
    }

    /// One control tick: publish the observation, wait for the executive's command, send it
    /// (or the hold) through the limits.
    fn tick(&mut self) {
        let obs = self.asm.observation();
        let mut g = lock(&self.shared);
        g.obs = obs;
        g.seq += 1;
        g.stats.ticks += 1;
        let seq = g.seq;
        self.shared.1.notify_all();
        let t0 = Instant::now();
        // The executive's command computed from this observation (or from the one just before,
        // when it was computed while this joint state was on its way).
        let fresh = |g: &Shared| g.cmd.as_ref().is_some_and(|c| c.seq + 1 >= seq);
        while !fresh(&g) && g.halted.is_none() && !g.stop {
            let left = self.deadline.saturating_sub(t0.elapsed());
            if left.is_zero() {
                break;
            }
            g = self
                .shared
                .1
                .wait_timeout(g, left)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        let cmd = if fresh(&g) && g.halted.is_none() {
            g.cmd.take()
        } else {
            None
        };
        // A command for an older tick came after its deadline: its torques are dropped (its
        // gripper command is kept), and it is counted.
        let stale = g.cmd.take();
        let late = stale.as_ref().is_some_and(|c| c.seq + 1 < seq);
        let stale_gripper = stale.map_or(GripperCommand::Keep, |c| c.gripper);
        if late {
            g.stats.late += 1;
        }
        if self.late_window.len() == OVERRUN_WINDOW as usize {
            self.late_window.pop_front();
        }
        self.late_window.push_back(late);
        let n_late = self.late_window.iter().filter(|l| **l).count() as u32;
        let overrun = n_late >= OVERRUN_LATE && g.halted.is_none() && !g.ended;
        let refused = cmd
            .as_ref()
            .is_some_and(|c| !c.tau.iter().all(|v| v.is_finite()));
        if cmd.is_some() && !refused {
            g.stats.commanded += 1;
        } else {
            g.stats.held += 1;
        }
        if refused {
            g.stats.refused += 1;
            // Once: a broken executive would otherwise log every tick.
            if g.stats.refused == 1 {
                tracing::warn!("refused a non-finite torque command of the executive (holding)");
            }
        }
        drop(g);
        let (guarded, newly) = self.guard.brakes(&obs, &self.garment, &self.cfg.limits);
        let (tau, gripper) = match cmd {
            Some(c) if c.tau.iter().all(|v| v.is_finite()) => {
                self.hold_at = None;
                (c.tau, c.gripper)
            }
            // While the guard brakes, the hold is not computed (the brake replaces it).
            Some(c) if guarded => (Vector7::zeros(), c.gripper),
            None if guarded => (Vector7::zeros(), stale_gripper),
            Some(c) => (self.hold(&obs), c.gripper),
            None => (self.hold(&obs), stale_gripper),
        };
        let tau = if guarded {
            if newly {
                tracing::warn!(
                    "speed guard: the end effector at {:.3} m/s near the perceived foot (above {:.2}); braking",
                    obs.ee_vel.norm(),
                    self.cfg.limits.guard_speed
                );
            }
            self.hold_at = None;
            self.brake(&obs)
        } else {
            tau
        };
        // The brake has its own clipping (never the gravity compensation) and is not
        // rate-limited: it must take over at once.
        let (tau, limited) = if guarded {
            (tau, false)
        } else {
            self.limit(tau)
        };
        {
            let mut g = lock(&self.shared);
            if guarded {
                g.stats.guarded += 1;
                g.stats.guard_engaged += u64::from(newly);
            }
            if limited {
                g.stats.limited += 1;
            }
            if g.applied.len() == 8 {
                g.applied.pop_front();
            }
            g.applied.push_back((seq, tau));
        }
        if overrun {
            self.halt(RobotError::Overrun {
                late: n_late,
                of: OVERRUN_WINDOW,
            });
        }
        self.last_tau = Some(tau);
        let n = self.dof;
        let msg = Float64MultiArray::vector("joints", tau.as_slice()[..n].to_vec());
        let mut err = self.link.send(ToRobot::Torque(msg)).err();
        if gripper != GripperCommand::Keep && gripper != self.gripper {
            let word = if gripper == GripperCommand::Open {
                "open"
            } else {
                "close"
            };
            err = err.or(self
                .link
                .send(ToRobot::Gripper(StringMsg { data: word.into() }))
                .err());
        }
        if gripper != GripperCommand::Keep {
            self.gripper = gripper;
        }
        if let Some(e) = err {
            self.halt(RobotError::Link(format!("cannot send the command: {e}")));
        }
    }

    /// The hold: gravity and a PD towards where the hold began, on the nominal model.
    fn hold(&mut self, obs: &Observation) -> Vector7 {
        let q_h = *self.hold_at.get_or_insert(obs.arm.q);
        let k = self.model.kinematics(&obs.arm.q, &obs.arm.dq);
        let acc = (q_h - obs.arm.q) * HOLD_KP - obs.arm.dq * HOLD_KD;
        self.arm_only(k.gravity + k.mass * acc)
            .unwrap_or_else(Vector7::zeros)
    }

    /// `tau` with the joints the arm does not have zeroed, if every value is finite.
    fn arm_only(&self, mut tau: Vector7) -> Option<Vector7> {
        for i in self.dof..tau.len() {
            tau[i] = 0.0;
        }
        tau.iter().all(|v| v.is_finite()).then_some(tau)
    }

    /// The speed guard's brake: q̈ = −[`GUARD_DAMPING`] q̇ on the nominal model (τ = M q̈ + C q̇ + g).
    /// Per joint only the damping part is clipped, so that the torque stays within the
    /// `limits.torque_fraction` share of the effort limit without ever cutting C q̇ + g (a
    /// clipped shoulder would let the arm fall).
    fn brake(&mut self, obs: &Observation) -> Vector7 {
        let k = self.model.kinematics(&obs.arm.q, &obs.arm.dq);
        let damp = -(k.mass * (obs.arm.dq * GUARD_DAMPING));
        let mut tau = k.nle;
        for i in 0..self.dof {
            let m = self.cfg.limits.torque_fraction * self.tau_max[i];
            let (lo, hi) = ((-m - k.nle[i]).min(0.0), (m - k.nle[i]).max(0.0));
            tau[i] += damp[i].clamp(lo, hi);
        }
        match self.arm_only(tau) {
            Some(t) => t,
            None => self.hold(obs),
        }
    }

    /// The limits: each joint within its share of the torque limit and within the largest step
    /// from the previous command. Returns the command and whether it was changed.
    fn limit(&self, tau: Vector7) -> (Vector7, bool) {
        let l = &self.cfg.limits;
        let mut out = tau;
        for i in 0..self.dof {
            let m = l.torque_fraction * self.tau_max[i];
            out[i] = out[i].clamp(-m, m);
            if let Some(p) = self.last_tau {
                out[i] = out[i].clamp(p[i] - l.max_torque_step, p[i] + l.max_torque_step);
            }
        }
        (out, out != tau)
    }
}

/// How the executive node runs an episode.
#[derive(Clone, Debug)]
pub struct ExecNodeOptions {
    /// The planner's model of the user.
    pub user_model: tandem_exec::user::UserModel,
    /// Seed (for the log).
    pub seed: u64,
    /// The arm (its URDF model is the controller's).
    pub robot: tandem_control::RobotSpec,
    /// Simulated-time budget, seconds.
    pub max_time: f64,
    /// Action budget.
    pub max_actions: usize,
    /// Replan on unexpected outcomes.
    pub replanning: bool,
    /// How long the control thread waits for the executive's command each tick before holding.
    pub deadline: Duration,
    /// After an episode that ended by itself, how long the node goes on holding the arm (and
    /// sending) so that the final status reaches the robot before the node leaves (a reliable
    /// sample needs the reader's acknowledgement); none after a halt on a silent robot.
    pub linger: Duration,
}

impl Default for ExecNodeOptions {
    fn default() -> Self {
        ExecNodeOptions {
            user_model: tandem_exec::user::UserModel::default(),
            seed: 1,
            robot: tandem_control::RobotSpec::Panda,
            max_time: 300.0,
            max_actions: 200,
            replanning: true,
            deadline: Duration::from_micros(900),
            linger: Duration::from_millis(200),
        }
    }
}

/// What the executive node's episode gave.
#[derive(Debug)]
pub struct ExecOutcome {
    /// The episode's summary (no ground truth: `fitted` is what the robot perceived).
    pub summary: tandem_exec::stats::EpisodeSummary,
    /// The control thread's figures.
    pub stats: LoopStats,
    /// The episode log's lines.
    pub log: Vec<tandem_exec::log::LogLine>,
    /// A write error of the log file, if one happened.
    pub log_error: Option<tandem_exec::log::LogError>,
}

/// Errors of the executive node.
#[derive(Debug, thiserror::Error)]
pub enum ExecNodeError {
    /// The robot never answered, or the link failed before the episode started.
    #[error("robot: {0}")]
    Robot(#[from] RobotError),
    /// The arm's model could not be built.
    #[error("robot model: {0}")]
    Model(#[from] tandem_control::urdf::UrdfError),
    /// The planner failed.
    #[error("planner: {0}")]
    Planner(#[from] tandem_exec::planner::PlannerError),
    /// The body could not be built.
    #[error("{0}")]
    Body(#[from] tandem_exec::body::BodyError),
}

/// Runs one episode of the executive against the robot on `link` (see the module doc): the
/// told user model's policy (`opts.user_model`), or, when `adaptive` is given, the adaptive
/// planner (issue 12), which learns the person from what the robot perceives through the
/// messages (outcomes, what the person says on the speech topic, their answers to its preference
/// questions, asked on the say topic), so a robot that serves the same person again can keep its
/// belief between episodes ([`tandem_exec::belief::UserFile`]); the learned primitives of `lib`;
/// the status on the status topic at every action, replan and end; `tap` sees every tick and
/// primitive (a bag); `log` is the episode log (the same records as in-process, but for the
/// simulation's ground truth, which stays on the robot's side).
#[allow(clippy::too_many_arguments)]
pub fn run_exec_node(
    lib: &tandem_exec::skills::PrimitiveLibrary,
    link: Box<dyn ExecLink>,
    cfg: &RosConfig,
    opts: &ExecNodeOptions,
    log: tandem_exec::log::EpisodeLog,
    tap: Option<Box<dyn tandem_exec::robot::Tap>>,
    interrupt: &'static AtomicBool,
    adaptive: Option<&mut tandem_exec::belief::AdaptivePlanner>,
) -> Result<ExecOutcome, ExecNodeError> {
    use tandem_exec::executive::{ExecConfig, Planner, run_episode_with};
    let robot = tandem_control::Robot::from_spec(&opts.robot)?;
    let mut info = RobotInfo::nominal(robot, &tandem_sim::WorldConfig::default());
    // The camera's rate is the configuration's (the robot node publishes at it).
    info.camera_period = 1.0 / cfg.rates.camera;
    let mut told = None;
    let planner = match adaptive {
        Some(a) => Planner::Adaptive(a),
        None => Planner::Told(told.insert(tandem_exec::planner::solve(opts.user_model)?)),
    };
    let mut link_robot = LinkRobot::start(link, info, cfg, opts.deadline, interrupt)?;
    let sender = link_robot.sender();
    let mut status = crate::link::Status::default();
    let mut log = log.with_listener(move |line| {
        if status.update(line)
            && let Ok(text) = serde_json::to_string(&status)
        {
            sender.send(ToRobot::Status(StringMsg { data: text }));
        }
    });
    let summary = {
        let mut body = tandem_exec::body::RobotBody::with_robot(
            Box::new(&mut link_robot),
            lib,
            tandem_exec::speech::Speaker::new(false),
            false,
            &tandem_exec::task::TaskPackage::embedded(),
        )?;
        if let Some(tap) = tap {
            body.set_tap(tap);
        }
        let ec = ExecConfig {
            user_model: opts.user_model,
            // The person is on the robot's side: the executive does not know who they are.
            user_true: None,
            seed: opts.seed,
            replanning: opts.replanning,
            max_actions: opts.max_actions,
            max_time: opts.max_time,
            ..ExecConfig::default()
        };
        let summary = run_episode_with(planner, &mut body, &ec, &mut log);
        (
            summary,
            tandem_exec::executive::Body::halted(&body).is_some(),
        )
    };
    let (summary, halted) = summary;
    link_robot.end_episode();
    if !halted {
        std::thread::sleep(opts.linger);
    }
    let stats = link_robot.shutdown();
    Ok(ExecOutcome {
        summary,
        stats,
        log_error: log.take_error(),
        log: log.lines().to_vec(),
    })
}

/// The shoe package's text of the ask that makes `r`.
fn ask_text(r: tandem_exec::task::Request) -> String {
    tandem_exec::task::TaskPackage::embedded()
        .ask_text(r)
        .unwrap_or_default()
        .to_string()
}
