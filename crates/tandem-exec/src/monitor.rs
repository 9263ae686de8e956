//! Monitors that watch a motion while it runs and stop it safely.
//!
//! Each control tick the executive feeds a [`MonitorInput`] to [`Monitors::check`]; the first
//! monitor that trips returns a [`Trip`], the executive then decelerates the arm to a hold and hands
//! over to replanning. The monitors (bounds in [`MonitorConfig`]):
//!
//! - **part lost** (`part_lost`): perception has not seen the task's body part for longer than
//!   `lost_after` seconds;
//! - **part moving fast** (`part_fast`): its filtered speed exceeds `part_fast` (m/s) while the
//!   garment is near it (closer than `near_radius`);
//! - **garment slipping** (`garment_slip`): the garment should be held but it is farther than
//!   `slip_dist` from the gripper;
//! - **safety**: the end-effector speed near the body part exceeds `trip_fraction` of the safety bound
//!   `ee_speed_bound`, or the contact-force proxy exceeds `force_trip_fraction` of `force_bound`.
//!
//! The safety monitor trips *below* the bounds, so that the bounds themselves are never crossed;
//! [`SafetyCheck`] records any actual crossing of the bounds as a violation, which fails the
//! experiments.

use serde::{Deserialize, Serialize};

/// Bounds of the monitors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonitorConfig {
    /// Body part unseen for longer than this trips `part_lost`, seconds.
    pub lost_after: f64,
    /// Body-part speed above this trips `part_fast`, m/s.
    pub part_fast: f64,
    /// Shoe farther than this from the gripper while it should be held trips `shoe_slip`, metres.
    pub slip_dist: f64,
    /// "Near the body part": end-effector (or held garment) closer than this to it, metres.
    pub near_radius: f64,
    /// Safety bound on the end-effector speed near the body part, m/s.
    pub ee_speed_bound: f64,
    /// Safety bound on the shoe-foot contact-force proxy, newtons.
    pub force_bound: f64,
    /// The speed monitor trips at this fraction of the speed bound (< 1).
    pub trip_fraction: f64,
    /// The force monitor trips at this fraction of the force bound (< 1; lower than the speed's,
    /// because a user moving the foot into the shoe raises the force faster than the arm can yield).
    pub force_trip_fraction: f64,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig {
            lost_after: 0.3,
            part_fast: 0.25,
            slip_dist: 0.04,
            near_radius: 0.20,
            ee_speed_bound: 0.25,
            force_bound: 30.0,
            trip_fraction: 0.9,
            force_trip_fraction: 0.7,
        }
    }
}

/// What the monitors look at, each tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MonitorInput {
    /// Seconds since perception last saw the foot.
    pub part_unseen_for: f64,
    /// Filtered foot speed, m/s.
    pub part_speed: f64,
    /// Whether the motion requires the shoe to be held.
    pub expect_holding: bool,
    /// Distance between gripper and shoe, metres.
    pub gripper_to_garment: f64,
    /// End-effector speed, m/s.
    pub ee_speed: f64,
    /// Distance of the end-effector (or the held shoe) to the foot, metres.
    pub dist_to_part: f64,
    /// Contact-force proxy between shoe and foot, newtons.
    pub force: f64,
    /// Whether the foot matters for this motion (approach, insert): enables foot monitors.
    pub part_relevant: bool,
}

/// Which monitor tripped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MonitorKind {
    /// The foot has not been seen for too long.
    PartLost,
    /// The foot moves fast near the shoe.
    PartFast,
    /// The held shoe slipped out of the gripper.
    GarmentSlip,
    /// End-effector speed near the foot approaching its bound.
    SafetySpeed,
    /// Contact force approaching its bound.
    SafetyForce,
}

impl MonitorKind {
    /// The name used in the log.
    pub fn name(self) -> &'static str {
        match self {
            MonitorKind::PartLost => "part_lost",
            MonitorKind::PartFast => "part_fast",
            MonitorKind::GarmentSlip => "garment_slip",
            MonitorKind::SafetySpeed => "safety_speed",
            MonitorKind::SafetyForce => "safety_force",
        }
    }
}

/// A monitor trip: which monitor, the value and the bound it crossed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trip {
    /// The monitor.
    pub kind: MonitorKind,
    /// The measured value.
    pub value: f64,
    /// The bound crossed.
    pub bound: f64,
}

impl Trip {
    /// Human-readable description with units.
    pub fn describe(&self) -> String {
        match self.kind {
            MonitorKind::PartLost => format!(
                "body part not seen for {:.2} s (> {:.2} s)",
                self.value, self.bound
            ),
            MonitorKind::PartFast => format!(
                "body part moving at {:.2} m/s (> {:.2} m/s)",
                self.value, self.bound
            ),
            MonitorKind::GarmentSlip => {
                format!(
                    "garment {:.3} m from the gripper (> {:.3} m): slipping",
                    self.value, self.bound
                )
            }
            MonitorKind::SafetySpeed => format!(
                "end-effector at {:.3} m/s near the body part (> {:.3} m/s)",
                self.value, self.bound
            ),
            MonitorKind::SafetyForce => {
                format!("contact force {:.1} N (> {:.1} N)", self.value, self.bound)
            }
        }
    }
}

/// The monitors.
#[derive(Clone, Copy, Debug, Default)]
pub struct Monitors {
    /// Their bounds.
    pub cfg: MonitorConfig,
}

impl Monitors {
    /// Checks all monitors; returns the first trip (safety first, then slip, then foot).
    pub fn check(&self, m: &MonitorInput) -> Option<Trip> {
        let c = &self.cfg;
        let near = m.dist_to_part < c.near_radius;
        let v_trip = c.trip_fraction * c.ee_speed_bound;
        if near && m.ee_speed > v_trip {
            return Some(Trip {
                kind: MonitorKind::SafetySpeed,
                value: m.ee_speed,
                bound: v_trip,
            });
        }
        let f_trip = c.force_trip_fraction * c.force_bound;
        if m.force > f_trip {
            return Some(Trip {
                kind: MonitorKind::SafetyForce,
                value: m.force,
                bound: f_trip,
            });
        }
        if m.expect_holding && m.gripper_to_garment > c.slip_dist {
            return Some(Trip {
                kind: MonitorKind::GarmentSlip,
                value: m.gripper_to_garment,
                bound: c.slip_dist,
            });
        }
        if m.part_relevant {
            if m.part_unseen_for > c.lost_after {
                return Some(Trip {
                    kind: MonitorKind::PartLost,
                    value: m.part_unseen_for,
                    bound: c.lost_after,
                });
            }
            if near && m.part_unseen_for == 0.0 && m.part_speed > c.part_fast {
                return Some(Trip {
                    kind: MonitorKind::PartFast,
                    value: m.part_speed,
                    bound: c.part_fast,
                });
            }
        }
        None
    }
}

/// Records crossings of the safety bounds themselves (ground truth, every tick).
#[derive(Clone, Debug, Default)]
pub struct SafetyCheck {
    /// Highest end-effector speed seen near the foot, m/s.
    pub max_speed_near_part: f64,
    /// Highest contact force seen, N.
    pub max_force: f64,
    /// Ticks on which a bound was crossed.
    pub violations: usize,
}

impl SafetyCheck {
    /// Checks one tick against the bounds of `cfg`; returns `Some((what, value, bound))` when a
    /// bound is crossed.
    pub fn check(
        &mut self,
        cfg: &MonitorConfig,
        ee_speed: f64,
        dist_to_part: f64,
        force: f64,
    ) -> Option<(&'static str, f64, f64)> {
        if dist_to_part < cfg.near_radius {
            self.max_speed_near_part = self.max_speed_near_part.max(ee_speed);
            if ee_speed > cfg.ee_speed_bound {
                self.violations += 1;
                return Some(("ee_speed_near_part", ee_speed, cfg.ee_speed_bound));
            }
        }
        self.max_force = self.max_force.max(force);
        if force > cfg.force_bound {
            self.violations += 1;
            return Some(("contact_force", force, cfg.force_bound));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet() -> MonitorInput {
        MonitorInput {
            part_unseen_for: 0.0,
            part_speed: 0.0,
            expect_holding: true,
            gripper_to_garment: 0.0,
            ee_speed: 0.05,
            dist_to_part: 0.1,
            force: 1.0,
            part_relevant: true,
        }
    }

    #[test]
    fn quiet_motion_does_not_trip() {
        assert_eq!(Monitors::default().check(&quiet()), None);
    }

    #[test]
    fn each_monitor_trips_on_its_cue() {
        let m = Monitors::default();
        let mut i = quiet();
        i.ee_speed = 0.24; // above 0.9 * 0.25 near the foot
        assert_eq!(m.check(&i).map(|t| t.kind), Some(MonitorKind::SafetySpeed));
        i.dist_to_part = 0.5; // far from the foot: fast is fine
        assert_eq!(m.check(&i), None);
        let mut i = quiet();
        i.force = 22.0;
        assert_eq!(m.check(&i).map(|t| t.kind), Some(MonitorKind::SafetyForce));
        let mut i = quiet();
        i.gripper_to_garment = 0.05;
        assert_eq!(m.check(&i).map(|t| t.kind), Some(MonitorKind::GarmentSlip));
        i.expect_holding = false;
        assert_eq!(m.check(&i), None);
        let mut i = quiet();
        i.part_unseen_for = 0.4;
        assert_eq!(m.check(&i).map(|t| t.kind), Some(MonitorKind::PartLost));
        i.part_relevant = false;
        assert_eq!(m.check(&i), None);
        let mut i = quiet();
        i.part_speed = 0.3;
        let t = m.check(&i).unwrap();
        assert_eq!(t.kind, MonitorKind::PartFast);
        assert!(t.describe().contains("m/s"));
    }

    #[test]
    fn safety_check_counts_only_real_crossings() {
        let cfg = MonitorConfig::default();
        let mut s = SafetyCheck::default();
        assert!(s.check(&cfg, 0.24, 0.1, 5.0).is_none());
        assert!(s.check(&cfg, 0.5, 0.5, 5.0).is_none(), "far from the foot");
        assert!(s.check(&cfg, 0.26, 0.1, 5.0).is_some());
        assert!(s.check(&cfg, 0.1, 0.1, 31.0).is_some());
        assert_eq!(s.violations, 2);
    }
}
