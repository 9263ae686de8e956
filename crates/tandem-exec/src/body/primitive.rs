//! The body's primitive runner: the task frames now, one primitive from its TP-HSMM's product
//! Gaussians through the receding-horizon LQT to joint torques, and its motion-quality record.

use super::*;

/// The motion-quality record scores the tracked path every this many demonstration steps, with
/// the HSMM's durations divided by it (a quarter of the cost of every step, the forward variable's
/// durations support a quarter as long: 1.9 % of an episode's time instead of 6.3 %, by perf).
pub const QUALITY_STRIDE: usize = 4;

/// A garment perceived farther than this (metres) from where the gripper last held it has moved
/// since the release (fallen, taken): the release and the retreat are then seen from where it was.
pub const RELEASE_FRAME_JUMP: f64 = 0.05;

/// One sample `[x; v; q]` of the end effector from the encoders (the demonstrations' features),
/// the quaternion on the hemisphere of `hint` (the target orientation) when one is given.
fn path_sample(obs: &Observation, hint: Option<nalgebra::UnitQuaternion<f64>>) -> Vec<f64> {
    let (x, v) = (obs.ee_pose.translation.vector, obs.ee_vel);
    let mut q = *obs.ee_pose.rotation.quaternion();
    if hint.is_some_and(|h| h.quaternion().dot(&q) < 0.0) {
        q = -q;
    }
    vec![x.x, x.y, x.z, v.x, v.y, v.z, q.w, q.i, q.j, q.k]
}

impl RobotBody<'_> {
    /// The task frames now: robot base, perceived foot (or its last pose), the shoe where it is.
    pub(super) fn frames(&mut self, obs: &Observation) -> [FramePose; 3] {
        let part = self.part.filtered().unwrap_or(self.info.part_rest);
        let garment = self
            .garment_estimate(obs)
            .unwrap_or(self.info.garment_stand);
        [
            FramePose::from_pose(&Pose::identity()),
            FramePose::from_pose(&part),
            FramePose::from_pose(&garment),
        ]
    }

    /// Runs one primitive; returns a trip if a monitor stopped it.
    pub(super) fn run_primitive(
        &mut self,
        prim: Primitive,
        speed: Speed,
        log: &mut EpisodeLog,
        action: &str,
    ) -> Result<Option<crate::monitor::Trip>, String> {
        let dt = self.info.dt;
        let factor = speed.duration_factor();
        let r = self.low.robot();
        let (shoulder, reach) = if prim == Primitive::Grasp {
            (r.shoulder(), r.grasp_reach())
        } else {
            (r.shoulder(), r.reach())
        };
        let obs = self.robot.observe();
        if prim == Primitive::Grasp {
            // A new grasp: the garment's last hold is over.
            self.last_held = None;
        }
        let mut frames = self.frames(&obs);
        if matches!(prim, Primitive::Release | Primitive::Retreat)
            && let Some(held) = self.last_held
            && (held.translation.vector - frames[2].b).norm() > RELEASE_FRAME_JUMP
        {
            // The release and the retreat are demonstrated from the garment where the gripper
            // let go of it: a garment that fell or was taken since is not where they leave from
            // (seen from the fallen garment, the reproduction would head for it).
            frames[2] = FramePose::from_pose(&held);
        }
        let mut targets = self
            .lib
            .targets_at(prim, &frames, factor)
            .map_err(|e| format!("reproducing {}: {e}", self.lib.name(prim)))?;
        clamp_around(&mut targets, &shoulder, reach);
        let mut current = targets.clone();
        let mut lambda_q = frames[1].q;
        let seq = self
            .lib
            .sequence(prim, factor)
            .map_err(|e| format!("state sequence of {}: {e}", self.lib.name(prim)))?;
        self.current_seq = seq.clone();
        self.tracker
            .set_plan(&targets, &seq)
            .map_err(|e| format!("tracker rejected the plan of {}: {e}", self.lib.name(prim)))?;
        if let Some(tap) = &mut self.tap {
            tap.primitive(obs.t, self.lib.name(prim), &targets, &seq);
        }
        self.limiter.reset();
        let plan_time = seq.len() as f64 * self.lib.dt();
        let t0 = self.robot.time();
        let t_end = t0 + plan_time + 2.0;
        let goal = seq.last().and_then(|&k| targets.get(k)).map(|t| t.position);
        let expect_holding = matches!(prim, Primitive::Approach | Primitive::Insert);
        let part_relevant = matches!(prim, Primitive::Approach | Primitive::Insert);
        let mut k: u64 = 0;
        let mut obs = obs;
        // The tracked path every QUALITY_STRIDE demonstration steps, for the motion-quality record.
        let stride = ((self.lib.dt() / dt).round() as u64).max(1) * QUALITY_STRIDE as u64;
        let mut path: Vec<Vec<f64>> = Vec::new();
        loop {
            if k.is_multiple_of(stride) {
                let hint = seq
                    .get((path.len() * QUALITY_STRIDE).min(seq.len().saturating_sub(1)))
                    .and_then(|&i| targets.get(i))
                    .map(|t| t.orientation);
                path.push(path_sample(&obs, hint));
            }
            let unseen = self.part.update(&obs);
            if k.is_multiple_of(REFRAME_TICKS) && k > 0 {
                let fresh = self.frames(&obs);
                // The foot frame (index 1) is the one that moves; the shoe frame is a start frame.
                let turned = angle_between(&fresh[1].q, &lambda_q) > RETARGET_TURN;
                let moved = (fresh[1].b - frames[1].b).norm() > RETARGET_SHIFT
                    || angle_between(&fresh[1].q, &frames[1].q) > 0.03;
                if moved {
                    frames[1] = fresh[1];
                    if let Ok(mut t) = self.lib.targets_at(prim, &frames, factor) {
                        clamp_around(&mut t, &shoulder, reach);
                        if turned {
                            // The frame turned: the precisions change, the gains are redone.
                            lambda_q = fresh[1].q;
                        } else {
                            // Small turn: keep the precisions, so the tracker's re-solve is a
                            // feed-forward pass only (the gains depend on the precisions alone).
                            for (n, o) in t.iter_mut().zip(&current) {
                                n.lambda = o.lambda;
                            }
                        }
                        if self.tracker.update_targets(&t).is_ok() {
                            if let Some(tap) = &mut self.tap {
                                tap.primitive(obs.t, self.lib.name(prim), &t, &seq);
                            }
                            current = t;
                        }
                    }
                }
            }
            let (cmd, dist) = self.tracked_command(&obs);
            let mi = MonitorInput {
                part_unseen_for: unseen,
                part_speed: self.part.speed,
                expect_holding,
                gripper_to_garment: if obs.holding && !obs.slipping {
                    0.0
                } else if obs.holding {
                    1.0
                } else {
                    f64::INFINITY
                },
                ee_speed: obs.ee_vel.norm(),
                dist_to_part: dist,
                force: self.low.contact(),
                part_relevant,
            };
            // During the insertion a fast-rising force (the foot moving into the shoe) trips the
            // force monitor at half the bound already: the moving arm needs longer to yield.
            let c = &self.monitors.cfg;
            let early = (prim == Primitive::Insert
                && obs.holding
                && self.low.contact() > 0.5 * c.force_bound
                && self.force_rate > 2.0 * YIELD_FORCE_RATE)
                .then_some(crate::monitor::Trip {
                    kind: crate::monitor::MonitorKind::SafetyForce,
                    value: self.low.contact(),
                    bound: 0.5 * c.force_bound,
                });
            if let Some(trip) = early.or_else(|| self.monitors.check(&mi)) {
                log.push(
                    obs.t,
                    Record::MonitorTrip {
                        monitor: trip.kind.name().to_string(),
                        value: trip.value,
                        bound: trip.bound,
                        detail: trip.describe(),
                        action: action.to_string(),
                    },
                );
                use crate::monitor::MonitorKind;
                if matches!(
                    trip.kind,
                    MonitorKind::SafetyForce | MonitorKind::GarmentSlip
                ) && obs.holding
                {
                    // Yield: slide the shoe 6 cm back out along the foot axis, then hold.
                    self.back_off(0.06, log);
                } else {
                    self.hold_here();
                    self.run_for(STOP_HOLD, GripperCommand::Keep, log);
                }
                self.log_quality(prim, speed, &frames, &path, log, action);
                return Ok(Some(trip));
            }
            obs = self.tick(&obs, &Command::cartesian(cmd), log, Some((prim, factor)));
            if let Some(e) = &self.halted {
                return Err(e.to_string());
            }
            k += 1;
            if self.tracker.plan_finished() {
                let settled = goal
                    .is_none_or(|g| (obs.ee_pose.translation.vector - g).norm() < 0.006)
                    && obs.ee_vel.norm() < 0.03;
                if settled || obs.t > t_end {
                    break;
                }
            }
            let _ = dt;
        }
        self.log_quality(prim, speed, &frames, &path, log, action);
        Ok(None)
    }

    /// Logs how well the tracked path fits the primitive's HSMM ([`Record::MotionQuality`]);
    /// nothing when it cannot be scored (too short, or no state explains it).
    pub(super) fn log_quality(
        &self,
        prim: Primitive,
        speed: Speed,
        frames: &[FramePose; 3],
        path: &[Vec<f64>],
        log: &mut EpisodeLog,
        action: &str,
    ) {
        if path.len() < 2 {
            return;
        }
        // Durations in the coarser steps of the path.
        let factor = speed.duration_factor() / QUALITY_STRIDE as f64;
        if let Ok(ll) = self.lib.path_loglik(prim, frames, factor, path) {
            let per_step = ll / path.len() as f64;
            if per_step.is_finite() {
                log.push(
                    self.robot.time(),
                    Record::MotionQuality {
                        action: format!("{action} {}", speed.name()),
                        speed: speed.name().to_string(),
                        primitive: self.lib.name(prim).to_string(),
                        steps: path.len(),
                        loglik_per_step: per_step,
                    },
                );
            }
        }
    }
}
