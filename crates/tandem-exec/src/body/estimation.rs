//! The body's estimation: the perceived foot (filtered pose, least-squares velocity, time
//! unseen), the shoe as the robot believes it, the distance to the foot, and the cues the
//! abstraction turns into predicates. Everything here reads sensed and perceived quantities only.

use super::*;

/// Foot perception bookkeeping: last measurement, filtered pose, velocity, time unseen, home pose.
///
/// The velocity is the least-squares slope of the last `VEL_WINDOW` camera positions (200 ms at
/// 100 Hz): with 2 mm measurement noise a plain finite difference would be ~0.3 m/s of noise, the
/// slope over the window ~0.01 m/s per axis.
#[derive(Clone, Debug, Default)]
pub(super) struct FootTrack {
    pub(super) last: Option<(Pose, f64)>,
    /// Low-pass filtered pose (per capture: 0.8 old + 0.2 new; ~50 ms at 100 Hz), for the frames.
    pub(super) filtered: Option<Pose>,
    pub(super) window: std::collections::VecDeque<(f64, Vector3<f64>)>,
    pub(super) speed: f64,
    /// Least-squares velocity over the window, m/s (zero with fewer than 5 samples).
    pub(super) vel: Vector3<f64>,
    pub(super) home: Option<Pose>,
    pub(super) unseen_since: Option<f64>,
}

/// Camera samples in the velocity window.
pub(super) const VEL_WINDOW: usize = 20;

impl FootTrack {
    /// Updates from an observation; returns seconds unseen.
    pub(super) fn update(&mut self, obs: &Observation) -> f64 {
        match obs.foot {
            Some(m) => {
                self.unseen_since = None;
                let new = self.last.is_none_or(|(_, st)| m.stamp > st + 1e-9);
                if new {
                    if self.window.len() == VEL_WINDOW {
                        self.window.pop_front();
                    }
                    // A gap (drop-out) restarts the window.
                    if self.window.back().is_some_and(|&(t, _)| m.stamp - t > 0.1) {
                        self.window.clear();
                    }
                    self.window.push_back((m.stamp, m.pose.translation.vector));
                    self.vel = self.slope_velocity();
                    self.speed = self.vel.norm();
                    self.last = Some((m.pose, m.stamp));
                    self.filtered = Some(match self.filtered {
                        Some(f) => {
                            let p = f.translation.vector * 0.8 + m.pose.translation.vector * 0.2;
                            let q = f.rotation.slerp(&m.pose.rotation, 0.2);
                            tandem_sim::geom::pose(p, q)
                        }
                        None => m.pose,
                    });
                    if self.home.is_none() {
                        self.home = Some(m.pose);
                    }
                }
                0.0
            }
            None => {
                let since = *self.unseen_since.get_or_insert(obs.t);
                obs.t - since
            }
        }
    }

    /// The least-squares velocity over the window (0 with fewer than 5 samples).
    fn slope_velocity(&self) -> Vector3<f64> {
        let n = self.window.len();
        if n < 5 {
            return Vector3::zeros();
        }
        let tm = self.window.iter().map(|w| w.0).sum::<f64>() / n as f64;
        let pm = self.window.iter().map(|w| w.1).sum::<Vector3<f64>>() / n as f64;
        let (mut stt, mut stp) = (0.0, Vector3::zeros());
        for (t, p) in &self.window {
            stt += (t - tm) * (t - tm);
            stp += (p - pm) * (t - tm);
        }
        if stt > 0.0 {
            stp / stt
        } else {
            Vector3::zeros()
        }
    }

    pub(super) fn pose(&self) -> Option<Pose> {
        self.last.map(|(p, _)| p)
    }

    pub(super) fn filtered(&self) -> Option<Pose> {
        self.filtered
    }
}

impl RobotBody<'_> {
    /// The shoe pose as the robot believes it: the held shoe from the gripper pose, else the
    /// camera's last measurement.
    pub(super) fn shoe_estimate(&mut self, obs: &Observation) -> Option<Pose> {
        let g = &self.info.shoe;
        if obs.holding {
            self.last_shoe = Some(g.shoe_for_ee(&obs.ee_pose));
            self.shoe_stamp = None;
        } else if let Some(m) = obs.shoe
            && self.shoe_stamp.is_none_or(|s| m.stamp > s + 1e-9)
        {
            // Low-pass filter over new camera captures (0.8 old + 0.2 new), restarted when the shoe
            // jumped (picked up, pulled off: more than 3 cm).
            let prev = self
                .last_shoe
                .filter(|p| (p.translation.vector - m.pose.translation.vector).norm() < 0.03);
            self.last_shoe = Some(match (prev, self.shoe_stamp) {
                (Some(f), Some(_)) => tandem_sim::geom::pose(
                    f.translation.vector * 0.8 + m.pose.translation.vector * 0.2,
                    f.rotation.slerp(&m.pose.rotation, 0.2),
                ),
                _ => m.pose,
            });
            self.shoe_stamp = Some(m.stamp);
        }
        self.last_shoe
    }

    /// Distance from the gripper (and the held shoe) to the perceived foot, metres.
    pub(super) fn perceived_dist(&self, obs: &Observation) -> f64 {
        let Some(fp) = self.foot.pose() else {
            return f64::INFINITY;
        };
        let g = &self.info.shoe;
        let toe = fp.translation.vector;
        let heel = toe - fp.rotation * Vector3::x() * g.length;
        let mut d = point_segment_distance(&obs.ee_pose.translation.vector, &toe, &heel);
        if obs.holding {
            let s = g.shoe_for_ee(&obs.ee_pose);
            d = d
                .min(point_segment_distance(&g.heel_opening(&s), &toe, &heel))
                .min(point_segment_distance(&s.translation.vector, &toe, &heel));
        }
        d
    }

    pub(super) fn cues(&mut self, obs: &Observation, unseen: f64) -> Cues {
        let g = self.info.shoe;
        let shoe = self.shoe_estimate(obs);
        let foot = self.foot.pose();
        let foot_dist_home = match (foot, self.foot.home) {
            (Some(f), Some(h)) => (f.translation.vector - h.translation.vector).norm(),
            _ => f64::INFINITY,
        };
        let shoe_to_entry = match (shoe, foot) {
            (Some(s), Some(f)) => {
                let e = g.entry_shoe_pose(&f);
                let d = (s.translation.vector - e.translation.vector).norm();
                // An orientation error counts like a position error (8 cm per radian).
                let d_entry = d + 0.08 * angle_between(&s.rotation, &e.rotation);
                // A shoe already partly on the foot, aligned with it, is "at the foot" too: the
                // insertion continues from there (an approach would drag it sideways).
                let ins = g.insertion(&s, &f);
                let partly_on =
                    ins.depth > 0.0 && ins.depth < 0.95 && ins.lateral < 0.02 && ins.angle < 0.2;
                if partly_on { d_entry.min(0.0) } else { d_entry }
            }
            _ => f64::INFINITY,
        };
        // Insertion depth from the perceived foot and the believed shoe pose; a shoe that is not
        // around the foot (laterally off, misaligned, or beyond the toes) counts as depth 0.
        if let (Some(s), Some(f)) = (shoe, foot) {
            let ins = g.insertion(&s, &f);
            self.last_depth = if ins.lateral < 0.02 && ins.angle < 0.3 && ins.axial > -0.05 {
                ins.depth
            } else {
                0.0
            };
        }
        let gripper_to_shoe = if obs.holding {
            0.0
        } else {
            match shoe {
                Some(s) => {
                    (g.ee_for_shoe(&s).translation.vector - obs.ee_pose.translation.vector).norm()
                }
                None => f64::INFINITY,
            }
        };
        Cues {
            foot_unseen_for: unseen,
            foot_dist_home,
            foot_speed: self.foot.speed,
            holding: obs.holding,
            gripper_to_shoe,
            shoe_to_entry,
            fit_depth: self.last_depth,
            gripper_open: matches!(obs.gripper, GripperState::Open | GripperState::Opening),
        }
    }
}
