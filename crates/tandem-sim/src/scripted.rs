//! A simple scripted controller for tests and benchmarks: it fits the shoe with straight-line
//! minimum-jerk moves between key poses, tracked by the world's operational-space controller.
//! It is NOT the executive (no planning, no learned primitives, no recovery beyond re-trying);
//! it reads the perceived foot pose at the start of each move and otherwise ground truth.

use crate::geom::{Pose, pose};
use crate::teacher::min_jerk;
use crate::world::{Command, GripperCommand, World};
use nalgebra::Vector3;
use tandem_control::{CartesianCommand, Twist};

/// Phases of the scripted fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Move above the shoe.
    PreGrasp,
    /// Descend onto the handle.
    Descend,
    /// Close the gripper.
    Close,
    /// Lift the shoe.
    Lift,
    /// Bring it to the entry pose in front of the foot.
    Approach,
    /// Slide it on.
    Insert,
    /// Open the gripper.
    Open,
    /// Move up and off the shoe.
    Release,
    /// Go home.
    Retreat,
    /// Finished.
    Done,
}

/// A minimum-jerk straight-line move in position (Flash & Hogan 1985), slerp with the same time
/// scaling in orientation, as a Cartesian command (pose, twist, feed-forward acceleration).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MinJerkMove {
    /// Start pose.
    pub from: Pose,
    /// End pose.
    pub to: Pose,
    /// Start time, seconds.
    pub t0: f64,
    /// Duration, seconds (> 0).
    pub duration: f64,
}

impl MinJerkMove {
    /// The command at time `t` (held at the ends outside [t0, t0 + duration]).
    pub fn command(&self, t: f64) -> CartesianCommand {
        let tau = ((t - self.t0) / self.duration.max(1e-6)).clamp(0.0, 1.0);
        let s = min_jerk(tau);
        let ds = if tau < 1.0 {
            30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / self.duration
        } else {
            0.0
        };
        let dds = if tau < 1.0 {
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (self.duration * self.duration)
        } else {
            0.0
        };
        let p0 = self.from.translation.vector;
        let d = self.to.translation.vector - p0;
        let q = self.from.rotation.slerp(&self.to.rotation, s);
        let w = (self.from.rotation.rotation_to(&self.to.rotation)).scaled_axis();
        let target = pose(p0 + d * s, q);
        CartesianCommand {
            pose: target,
            twist: Twist::new(d * ds, w * ds),
            accel: Twist::new(d * dds, w * dds),
        }
    }

    /// Whether the move is over (plus 0.2 s of settling).
    pub fn done(&self, t: f64) -> bool {
        t >= self.t0 + self.duration + 0.2
    }
}

/// The scripted controller (see the module doc).
#[derive(Clone, Debug)]
pub struct Scripted {
    /// Peak-speed-setting nominal speed of the moves, m/s (the move duration is
    /// `max(1 s, 1.875 * distance / speed)`, so the min-jerk peak speed is about `speed`).
    pub speed: f64,
    phase: Phase,
    mv: Option<MinJerkMove>,
    wait_until: f64,
    attempts: u32,
}

impl Scripted {
    /// A scripted controller moving at about `speed` m/s peak.
    pub fn new(speed: f64) -> Scripted {
        Scripted {
            speed: speed.max(0.01),
            phase: Phase::PreGrasp,
            mv: None,
            wait_until: 0.0,
            attempts: 0,
        }
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    fn start(&mut self, w: &World, to: Pose) {
        let from = w.ee_pose();
        let dist = (to.translation.vector - from.translation.vector).norm();
        let duration = (1.875 * dist / self.speed).max(1.0);
        self.mv = Some(MinJerkMove {
            from,
            to,
            t0: w.time(),
            duration,
        });
    }

    fn part_seen(w: &World) -> Pose {
        w.observe()
            .part
            .map(|m| m.pose)
            .unwrap_or_else(|| w.part_rest_pose())
    }

    /// The command for this tick (call once per tick, before `world.step`).
    pub fn command(&mut self, w: &World) -> Command {
        let t = w.time();
        let g = w.config().garment;
        if self.mv.is_none() {
            let up = Vector3::new(0.0, 0.0, 0.10);
            match self.phase {
                Phase::PreGrasp => {
                    let gp = w.grasp_pose();
                    self.start(w, pose(gp.translation.vector + up, gp.rotation));
                }
                Phase::Descend => self.start(w, w.grasp_pose()),
                Phase::Lift => {
                    let e = w.ee_pose();
                    self.start(w, pose(e.translation.vector + up, e.rotation));
                }
                Phase::Approach => {
                    // 6 cm beyond the entry pose, so that the straight path does not cut
                    // through the toes (the contact pushes back).
                    let f = Self::part_seen(w);
                    let out =
                        g.entry_garment_pose(&f) * nalgebra::Translation3::new(0.06, 0.0, 0.0);
                    self.start(w, g.ee_for_garment(&out));
                }
                Phase::Insert => {
                    let f = Self::part_seen(w);
                    self.start(
                        w,
                        g.ee_for_garment(&(f * nalgebra::Translation3::new(0.005, 0.0, 0.0))),
                    );
                }
                Phase::Release => {
                    let e = w.ee_pose();
                    let fx = w.part_pose().rotation * Vector3::x();
                    self.start(
                        w,
                        pose(
                            e.translation.vector + Vector3::z() * 0.08 + fx * 0.08,
                            e.rotation,
                        ),
                    );
                }
                Phase::Retreat => self.start(w, w.home_pose()),
                Phase::Close | Phase::Open | Phase::Done => {}
            }
        }
        let mut gripper = GripperCommand::Keep;
        match self.phase {
            Phase::Close => {
                if self.wait_until == 0.0 {
                    self.wait_until = t + 0.4;
                    gripper = GripperCommand::Close;
                } else if t >= self.wait_until {
                    self.wait_until = 0.0;
                    if w.observe().holding {
                        self.phase = Phase::Lift;
                    } else {
                        self.attempts += 1;
                        gripper = GripperCommand::Open;
                        self.phase = if self.attempts > 5 {
                            Phase::Done
                        } else {
                            Phase::PreGrasp
                        };
                    }
                }
            }
            Phase::Open => {
                if self.wait_until == 0.0 {
                    self.wait_until = t + 0.4;
                    gripper = GripperCommand::Open;
                } else if t >= self.wait_until {
                    self.wait_until = 0.0;
                    self.phase = Phase::Release;
                }
            }
            _ => {}
        }
        let arm = match &self.mv {
            Some(m) => {
                let c = m.command(t);
                if m.done(t) {
                    self.mv = None;
                    self.phase = match self.phase {
                        Phase::PreGrasp => Phase::Descend,
                        Phase::Descend => Phase::Close,
                        Phase::Lift => Phase::Approach,
                        Phase::Approach => Phase::Insert,
                        Phase::Insert => Phase::Open,
                        Phase::Release => Phase::Retreat,
                        Phase::Retreat => Phase::Done,
                        p => p,
                    };
                }
                crate::world::ArmCommand::Cartesian(c)
            }
            None => crate::world::ArmCommand::Hold,
        };
        Command { arm, gripper }
    }
}

/// Replays a demonstration as a Cartesian command, time-scaled by a duration factor (`factor` > 1
/// is slower: the demonstration takes `factor` times its duration, velocities are divided by it).
/// Positions and velocities are interpolated linearly between samples, orientations by slerp, and
/// the feed-forward acceleration is the finite difference of the velocities.
#[derive(Clone, Debug)]
pub struct DemoReplay<'a> {
    /// The demonstration.
    pub demo: &'a crate::teacher::Demo,
    /// Start time, seconds.
    pub t0: f64,
    /// Duration factor (> 0).
    pub factor: f64,
}

impl DemoReplay<'_> {
    /// The command at time `t` (held at the last sample after the end).
    pub fn command(&self, t: f64) -> CartesianCommand {
        let d = self.demo;
        let n = d.len();
        if n == 0 {
            return CartesianCommand::default();
        }
        let f = self.factor.max(1e-3);
        let s = ((t - self.t0) / f).max(0.0) / d.dt;
        let k = (s.floor() as usize).min(n - 1);
        let k1 = (k + 1).min(n - 1);
        let a = (s - k as f64).clamp(0.0, 1.0);
        let p = d.pos[k] * (1.0 - a) + d.pos[k1] * a;
        let v = (d.vel[k] * (1.0 - a) + d.vel[k1] * a) / f;
        let q = d.quat[k].slerp(&d.quat[k1], a);
        let acc = if k1 > k {
            (d.vel[k1] - d.vel[k]) / (d.dt * f * f)
        } else {
            Vector3::zeros()
        };
        let w = if k1 > k {
            d.quat[k].rotation_to(&d.quat[k1]).scaled_axis() / (d.dt * f)
        } else {
            Vector3::zeros()
        };
        CartesianCommand {
            pose: pose(p, q),
            twist: Twist::new(v, w),
            accel: Twist::new(acc, Vector3::zeros()),
        }
    }

    /// Whether the replay is over.
    pub fn done(&self, t: f64) -> bool {
        t >= self.t0 + self.factor * self.demo.duration()
    }
}
