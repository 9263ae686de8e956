//! The body's estimation: the perceived foot (filtered pose, least-squares velocity, time
//! unseen), the shoe as the robot believes it, the distance to the foot, and the cues the
//! abstraction turns into predicates. Everything here reads sensed and perceived quantities only.

use super::*;

/// Foot perception bookkeeping: last measurement, filtered pose, velocity, time unseen, home pose.
///
/// The velocity is the least-squares slope of the camera positions of the last 200 ms (20 at
/// 100 Hz, 6 at 30 Hz; at least 5): with 2 mm measurement noise a plain finite difference would be ~0.3 m/s of noise, the
/// slope over the window ~0.01 m/s per axis.
#[derive(Clone, Debug, Default)]
pub(super) struct PartTrack {
    pub(super) last: Option<(Pose, f64)>,
    /// Low-pass filtered pose (a first-order filter of time constant 45 ms: per 10 ms capture
    /// 0.8 old + 0.2 new, per 33 ms capture 0.48 old + 0.52 new), for the frames.
    pub(super) filtered: Option<Pose>,
    pub(super) window: std::collections::VecDeque<(f64, Vector3<f64>)>,
    pub(super) speed: f64,
    /// Least-squares velocity over the window, m/s (zero with fewer than 5 samples).
    pub(super) vel: Vector3<f64>,
    pub(super) home: Option<Pose>,
    pub(super) unseen_since: Option<f64>,
    /// Samples in the velocity window.
    pub(super) window_len: usize,
    /// The weight of a new capture in the filter ([`capture_weight`]).
    pub(super) alpha: f64,
}

/// Scalar cues computed from one observation (the package's signals are read from them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Cues {
    /// Seconds since the foot was last seen by perception (0 when seen now).
    pub(super) part_unseen_for: f64,
    /// Distance of the (last seen) foot from its rest pose, metres.
    pub(super) part_dist_home: f64,
    /// Filtered foot speed, metres per second.
    pub(super) part_speed: f64,
    /// Whether the gripper is closed on an object (finger width says something is between them).
    pub(super) holding: bool,
    /// Distance between the gripper and the shoe's grasp pose, metres (0 while held).
    pub(super) gripper_to_garment: f64,
    /// Distance of the shoe from the foot's entry pose (in front of the toes, aligned), metres.
    pub(super) garment_to_entry: f64,
    /// Fraction of the foot inside the shoe, 0 (off) to 1 (fully on).
    pub(super) insertion_depth: f64,
    /// Whether the gripper is open.
    pub(super) gripper_open: bool,
    /// The end effector's pose (forward kinematics of the joint states).
    pub(super) ee: Pose,
    /// The perceived body part's pose (last seen), if ever seen.
    pub(super) part: Option<Pose>,
    /// The object's pose as the robot believes it, if known.
    pub(super) object: Option<Pose>,
    /// The wrist sensor's contact force, N.
    pub(super) force: f64,
}

/// The weight of a new capture in the foot's and the shoe's low-pass filters, for a camera of
/// capture period `period` s: 1 − 0.8^(period / 10 ms), a first-order filter of time constant
/// 10 ms / ln 1.25 ≈ 45 ms whatever the rate (exactly 0.2 at the simulation's 100 Hz).
pub(super) fn capture_weight(period: f64) -> f64 {
    let n = (period / 0.01 * 1e6).round() / 1e6;
    if n == 1.0 || !(n.is_finite() && n > 0.0) {
        0.2
    } else {
        1.0 - 0.8f64.powf(n)
    }
}

impl PartTrack {
    /// A track for a camera of capture period `period` seconds, the velocity fitted over
    /// `window` seconds (the package's speed signal's; its sample count is set by the period).
    pub(super) fn new(period: f64, window: f64) -> PartTrack {
        let n = (window / period).round();
        PartTrack {
            window_len: if n.is_finite() {
                (n as usize).max(5)
            } else {
                5
            },
            alpha: capture_weight(period),
            ..PartTrack::default()
        }
    }

    /// Updates from an observation; returns seconds unseen.
    pub(super) fn update(&mut self, obs: &Observation) -> f64 {
        match obs.part {
            Some(m) => {
                self.unseen_since = None;
                let new = self.last.is_none_or(|(_, st)| m.stamp > st + 1e-9);
                if new {
                    if self.window.len() >= self.window_len {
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
                            let a = self.alpha;
                            let p =
                                f.translation.vector * (1.0 - a) + m.pose.translation.vector * a;
                            let q = f.rotation.slerp(&m.pose.rotation, a);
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
    pub(super) fn garment_estimate(&mut self, obs: &Observation) -> Option<Pose> {
        let g = &self.info.garment;
        if obs.holding {
            self.last_garment = Some(g.garment_for_ee(&obs.ee_pose));
            self.last_held = self.last_garment;
            self.garment_stamp = None;
        } else if let Some(m) = obs.garment
            && self.garment_stamp.is_none_or(|s| m.stamp > s + 1e-9)
        {
            // Low-pass filter over new camera captures (the foot's: `capture_weight`), restarted
            // when the shoe jumped (picked up, pulled off: more than 3 cm).
            let prev = self
                .last_garment
                .filter(|p| (p.translation.vector - m.pose.translation.vector).norm() < 0.03);
            self.last_garment = Some(match (prev, self.garment_stamp) {
                (Some(f), Some(_)) => {
                    let a = self.part.alpha;
                    tandem_sim::geom::pose(
                        f.translation.vector * (1.0 - a) + m.pose.translation.vector * a,
                        f.rotation.slerp(&m.pose.rotation, a),
                    )
                }
                _ => m.pose,
            });
            self.garment_stamp = Some(m.stamp);
        }
        self.last_garment
    }

    /// Distance from the gripper (and the held shoe) to the perceived foot, metres.
    pub(super) fn perceived_dist(&self, obs: &Observation) -> f64 {
        let Some(fp) = self.part.pose() else {
            return f64::INFINITY;
        };
        dist_to_part(&self.info.garment, &fp, &obs.ee_pose, obs.holding)
    }

    pub(super) fn cues(&mut self, obs: &Observation, unseen: f64) -> Cues {
        let g = self.info.garment;
        let garment = self.garment_estimate(obs);
        let part = self.part.pose();
        let part_dist_home = match (part, self.part.home) {
            (Some(f), Some(h)) => (f.translation.vector - h.translation.vector).norm(),
            _ => f64::INFINITY,
        };
        let garment_to_entry = match (garment, part) {
            (Some(s), Some(f)) => {
                let e = g.entry_garment_pose(&f);
                let d = (s.translation.vector - e.translation.vector).norm();
                // An orientation error counts like a position error (the package's
                // angle_weight, 8 cm per radian for the shoe).
                let d_entry = d + self.entry_angle_weight * angle_between(&s.rotation, &e.rotation);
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
        if let (Some(s), Some(f)) = (garment, part) {
            let ins = g.insertion(&s, &f);
            self.last_depth = if ins.lateral < 0.02 && ins.angle < 0.3 && ins.axial > -0.05 {
                ins.depth
            } else {
                0.0
            };
        }
        let gripper_to_garment = if obs.holding {
            0.0
        } else {
            match garment {
                Some(s) => (g.ee_for_garment(&s).translation.vector
                    - obs.ee_pose.translation.vector)
                    .norm(),
                None => f64::INFINITY,
            }
        };
        Cues {
            part_unseen_for: unseen,
            part_dist_home,
            part_speed: self.part.speed,
            holding: obs.holding,
            gripper_to_garment,
            garment_to_entry,
            insertion_depth: self.last_depth,
            gripper_open: matches!(obs.gripper, GripperState::Open | GripperState::Opening),
            ee: obs.ee_pose,
            part,
            object: garment,
            force: self.low.contact(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_filters_are_set_by_time_not_by_samples() {
        // The simulation's 100 Hz camera keeps its weights exactly.
        assert_eq!(capture_weight(0.01), 0.2);
        assert_eq!(PartTrack::new(0.01, 0.2).window_len, 20);
        // Two 10 ms captures forget as much as one 20 ms capture: the same time constant.
        let keep10 = 1.0 - capture_weight(0.01);
        let keep20 = 1.0 - capture_weight(0.02);
        assert!((keep20 - keep10 * keep10).abs() < 1e-12, "{keep20}");
        // 30 Hz: about half of each capture, and the 200 ms window holds 6 of them.
        let a30 = capture_weight(1.0 / 30.0);
        assert!(
            (a30 - (1.0 - 0.8f64.powf(10.0 / 3.0))).abs() < 1e-6,
            "{a30}"
        );
        assert_eq!(PartTrack::new(1.0 / 30.0, 0.2).window_len, 6);
        // A slow camera still fits a line through 5 samples; nonsense periods fall back.
        assert_eq!(PartTrack::new(0.5, 0.2).window_len, 5);
        assert_eq!(capture_weight(f64::NAN), 0.2);
    }
}
