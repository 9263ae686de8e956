//! The abstraction function: continuous observations -> the shoe domain's predicates.
//!
//! The executive turns what it perceives (the foot pose from noisy, delayed, drop-out-prone
//! perception; the gripper's proprioception; the shoe pose) into a few scalar *cues* ([`Cues`]), and
//! each fluent predicate of the domain is a threshold on one cue **with hysteresis**: a predicate
//! becomes true when its cue crosses the `on` threshold and false again only when it crosses the `off`
//! threshold, so sensor noise near a threshold does not make the symbolic state flicker (which would
//! make the planner replan for nothing). The thresholds ([`Thresholds`]) and their defaults:
//!
//! | predicate | cue | on | off |
//! |---|---|---|---|
//! | `(shoe-grasped)` | gripper closed on an object and shoe within `grasp_dist` of the gripper | 0.03 m | 0.05 m |
//! | `(at-foot)` | held shoe's distance to the foot's entry pose | < 0.03 m | > 0.06 m |
//! | `(foot-away)` | foot's distance from its home region (a dropped foot is 12.6 cm from it), or unseen for longer than `lost_after` | > 0.11 m (or unseen 0.5 s) | < 0.07 m (and seen) |
//! | `(foot-moving)` | foot speed (least-squares slope over 200 ms of camera samples) | > 0.07 m/s | < 0.035 m/s |
//! | `(shoe-fitted)` | fraction of the foot inside the shoe (perceived; the world's own fit depth is 0.90, perception adds ~1 % of noise) | > 0.92 | < 0.60 |
//! | `(shoe-released)` | gripper open, shoe fitted and the gripper at least `release_dist` from the shoe | 0.05 m | 0.03 m |
//! | `(shoe-near-foot)` | shoe not held, not fitted, its distance to the foot's entry pose (foot not away) | < 0.10 m | > 0.14 m |
//!
//! The memory predicates `(informed)`, `(failed)`, `(repeated-failure)` are not observable: the
//! executive keeps them (see `Executive`).

use serde::{Deserialize, Serialize};

/// Scalar cues computed from one observation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cues {
    /// Seconds since the foot was last seen by perception (0 when seen now).
    pub foot_unseen_for: f64,
    /// Distance of the (last seen) foot from its home region, metres.
    pub foot_dist_home: f64,
    /// Filtered foot speed, metres per second.
    pub foot_speed: f64,
    /// Whether the gripper is closed on an object (finger width says something is between them).
    pub holding: bool,
    /// Distance between the gripper and the shoe, metres.
    pub gripper_to_shoe: f64,
    /// Distance of the shoe from the foot's entry pose (in front of the toes, aligned), metres.
    pub shoe_to_entry: f64,
    /// Fraction of the foot inside the shoe, 0 (off) to 1 (fully on).
    pub fit_depth: f64,
    /// Whether the gripper is open.
    pub gripper_open: bool,
}

/// Hysteresis thresholds of the abstraction (see the module doc for the defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// Grasp: shoe-gripper distance below which a closed, holding gripper has the shoe (on), metres.
    pub grasp_on: f64,
    /// Grasp: distance above which the shoe is lost (off), metres.
    pub grasp_off: f64,
    /// At-foot: entry-pose distance below which the shoe is at the foot (on), metres.
    pub at_foot_on: f64,
    /// At-foot: distance above which it is not any more (off), metres.
    pub at_foot_off: f64,
    /// Foot-away: distance from home above which the foot is away (on), metres.
    pub away_on: f64,
    /// Foot-away: distance below which the foot is back (off), metres.
    pub away_off: f64,
    /// Foot-away: unseen longer than this counts as away, seconds.
    pub lost_after: f64,
    /// Foot-moving: speed above which the foot moves (on), m/s.
    pub moving_on: f64,
    /// Foot-moving: speed below which it is still (off), m/s.
    pub moving_off: f64,
    /// Fitted: depth fraction above which the shoe is on (on).
    pub fitted_on: f64,
    /// Fitted: depth fraction below which it is off again (off).
    pub fitted_off: f64,
    /// Released: gripper-shoe distance above which an open gripper has released (on), metres.
    pub release_on: f64,
    /// Released: distance below which it has not (off), metres.
    pub release_off: f64,
    /// Shoe-near-foot: a loose shoe closer than this to the entry pose is near the foot (on), metres.
    pub near_on: f64,
    /// Shoe-near-foot: farther than this it is not (off), metres.
    pub near_off: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            grasp_on: 0.03,
            grasp_off: 0.05,
            at_foot_on: 0.03,
            at_foot_off: 0.06,
            away_on: 0.11,
            away_off: 0.07,
            lost_after: 0.5,
            moving_on: 0.07,
            moving_off: 0.035,
            fitted_on: 0.92,
            fitted_off: 0.60,
            release_on: 0.05,
            release_off: 0.03,
            near_on: 0.10,
            near_off: 0.14,
        }
    }
}

/// The observable predicates of the shoe domain.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Predicates {
    /// `(shoe-grasped)`.
    pub shoe_grasped: bool,
    /// `(at-foot)`.
    pub at_foot: bool,
    /// `(foot-away)`.
    pub foot_away: bool,
    /// `(foot-moving)`.
    pub foot_moving: bool,
    /// `(shoe-fitted)`.
    pub shoe_fitted: bool,
    /// `(shoe-released)`.
    pub shoe_released: bool,
    /// `(shoe-near-foot)`: the loose shoe lies (or is held by the user) right in front of the foot.
    pub shoe_near_foot: bool,
}

/// A Schmitt trigger: true above `on`, false below `off` (for `on > off`); for `on < off` the
/// sense is reversed (true below `on`, false above `off`).
fn schmitt(prev: bool, x: f64, on: f64, off: f64) -> bool {
    if on >= off {
        if prev { x > off } else { x > on }
    } else if prev {
        x < off
    } else {
        x < on
    }
}

/// The stateful abstraction: remembers the previous predicates for hysteresis.
#[derive(Clone, Debug, Default)]
pub struct Abstractor {
    /// The thresholds.
    pub th: Thresholds,
    prev: Predicates,
}

impl Abstractor {
    /// A new abstraction with the given thresholds; all predicates start false.
    pub fn new(th: Thresholds) -> Self {
        Abstractor {
            th,
            prev: Predicates::default(),
        }
    }

    /// The last predicates computed.
    pub fn current(&self) -> Predicates {
        self.prev
    }

    /// Updates the predicates from new cues (see the module doc for the rules).
    pub fn update(&mut self, c: &Cues) -> Predicates {
        let th = &self.th;
        let p = self.prev;
        let shoe_grasped = c.holding
            && !c.gripper_open
            && schmitt(p.shoe_grasped, c.gripper_to_shoe, th.grasp_on, th.grasp_off);
        let at_foot =
            shoe_grasped && schmitt(p.at_foot, c.shoe_to_entry, th.at_foot_on, th.at_foot_off);
        let lost = c.foot_unseen_for > th.lost_after;
        let far = schmitt(p.foot_away, c.foot_dist_home, th.away_on, th.away_off);
        let foot_away = lost || far;
        // An unseen foot's speed is unknown: keep the previous verdict.
        let foot_moving = if c.foot_unseen_for > 0.0 {
            p.foot_moving
        } else {
            schmitt(p.foot_moving, c.foot_speed, th.moving_on, th.moving_off)
        };
        let shoe_fitted = schmitt(p.shoe_fitted, c.fit_depth, th.fitted_on, th.fitted_off);
        let shoe_released = shoe_fitted
            && c.gripper_open
            && schmitt(
                p.shoe_released,
                c.gripper_to_shoe,
                th.release_on,
                th.release_off,
            );
        let shoe_near_foot = !shoe_grasped
            && !shoe_fitted
            && !foot_away
            && schmitt(p.shoe_near_foot, c.shoe_to_entry, th.near_on, th.near_off);
        self.prev = Predicates {
            shoe_near_foot,
            shoe_grasped,
            at_foot: at_foot && !foot_away,
            foot_away,
            foot_moving: foot_moving && !foot_away,
            shoe_fitted,
            shoe_released,
        };
        self.prev
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Cues {
        Cues {
            foot_unseen_for: 0.0,
            foot_dist_home: 0.0,
            foot_speed: 0.0,
            holding: false,
            gripper_to_shoe: 0.3,
            shoe_to_entry: 0.5,
            fit_depth: 0.0,
            gripper_open: true,
        }
    }

    #[test]
    fn hysteresis_keeps_predicates_stable_between_thresholds() {
        let mut a = Abstractor::default();
        let mut c = base();
        c.foot_speed = 0.05; // between off (0.035) and on (0.07)
        assert!(!a.update(&c).foot_moving);
        c.foot_speed = 0.08;
        assert!(a.update(&c).foot_moving);
        c.foot_speed = 0.05; // still between: stays true
        assert!(a.update(&c).foot_moving);
        c.foot_speed = 0.03;
        assert!(!a.update(&c).foot_moving);
    }

    #[test]
    fn grasp_at_foot_fitted_released_sequence() {
        let mut a = Abstractor::default();
        let mut c = base();
        c.holding = true;
        c.gripper_open = false;
        c.gripper_to_shoe = 0.01;
        let p = a.update(&c);
        assert!(p.shoe_grasped && !p.at_foot);
        c.shoe_to_entry = 0.02;
        assert!(a.update(&c).at_foot);
        c.shoe_to_entry = 0.05; // within hysteresis band
        assert!(a.update(&c).at_foot);
        c.fit_depth = 0.97;
        assert!(a.update(&c).shoe_fitted);
        c.holding = false;
        c.gripper_open = true;
        c.gripper_to_shoe = 0.04; // open but not far enough yet
        let p = a.update(&c);
        assert!(!p.shoe_grasped && !p.at_foot && !p.shoe_released && p.shoe_fitted);
        c.gripper_to_shoe = 0.08;
        assert!(a.update(&c).shoe_released);
        // User pulls the shoe off: fitted and released drop.
        c.fit_depth = 0.1;
        let p = a.update(&c);
        assert!(!p.shoe_fitted && !p.shoe_released);
    }

    #[test]
    fn unseen_foot_becomes_away_and_keeps_moving_verdict() {
        let mut a = Abstractor::default();
        let mut c = base();
        c.foot_unseen_for = 0.2;
        let p = a.update(&c);
        assert!(!p.foot_away, "short drop-out is tolerated");
        c.foot_unseen_for = 0.6;
        assert!(a.update(&c).foot_away);
        c.foot_unseen_for = 0.0;
        c.foot_dist_home = 0.15; // seen, but in the hysteresis band of away
        assert!(a.update(&c).foot_away);
        c.foot_dist_home = 0.05;
        assert!(!a.update(&c).foot_away);
    }

    #[test]
    fn open_gripper_never_holds() {
        let mut a = Abstractor::default();
        let mut c = base();
        c.holding = true;
        c.gripper_open = true;
        c.gripper_to_shoe = 0.0;
        assert!(!a.update(&c).shoe_grasped);
    }
}
