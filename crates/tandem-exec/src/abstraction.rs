//! The abstraction function: the task's signals -> the domain's observable predicates.
//!
//! The body turns what the robot perceives (the perceived frames from noisy, delayed,
//! drop-out-prone perception; the gripper's proprioception) into the scalar *signals* the task
//! package declares (`crate::task::Signal`), and each observable predicate of the package is decided
//! from them ([`Abstractor`], generic over the package's `crate::task::PredicateSpec`s): a
//! conjunction of terms (yes/no signals, earlier predicates, thresholds), or of an alternative
//! conjunction. A threshold has **hysteresis**: it turns on when its signal crosses the `on` value
//! and off again only when it crosses the `off` value (its state is the predicate's last value), so
//! sensor noise near a threshold does not make the symbolic state flicker (which would make the
//! planner replan for nothing). A confirmation time makes a predicate true only once its terms held
//! that long.
//!
//! The shoe package's predicates (`tasks/shoe/task.toml`):
//!
//! | predicate | signal | on | off |
//! |---|---|---|---|
//! | `(shoe-grasped)` | gripper closed on an object and shoe within `gripper_to_shoe` of the grasp pose | 0.03 m | 0.05 m |
//! | `(at-foot)` | held shoe's distance to the foot's entry pose | < 0.03 m | > 0.06 m |
//! | `(foot-away)` | foot's distance from its rest pose (a dropped foot is 12.6 cm from it), or unseen for longer than 0.5 s | > 0.11 m | < 0.07 m (and seen) |
//! | `(foot-moving)` | foot speed (least-squares slope over 200 ms of camera samples; kept while unseen) | > 0.07 m/s | < 0.035 m/s |
//! | `(shoe-fitted)` | fraction of the foot inside the shoe (perceived; the world's own fit depth is 0.90, perception adds ~1 % of noise) | > 0.92 | < 0.60 |
//! | `(shoe-released)` | gripper open, shoe fitted and the gripper at least this far from the grasp pose | 0.05 m | 0.03 m |
//! | `(shoe-near-foot)` | shoe not held, not fitted, its distance to the foot's entry pose (foot not away) | < 0.10 m | > 0.14 m |
//!
//! The memory predicates `(informed)`, `(failed)`, `(repeated-failure)` are not observable: the
//! executive keeps them (see `Executive`).

use crate::task::{PredicateSpec, Term};
use serde::{Deserialize, Serialize};

/// The observable predicates' values, one bit per predicate of the package (its order).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Predicates(pub u64);

impl Predicates {
    /// Most observable predicates of a package.
    pub const MAX: usize = 64;

    /// The value of predicate `i`.
    pub fn get(self, i: usize) -> bool {
        i < Self::MAX && self.0 >> i & 1 == 1
    }

    /// Sets predicate `i`.
    pub fn set(&mut self, i: usize, v: bool) {
        if i < Self::MAX {
            if v {
                self.0 |= 1 << i;
            } else {
                self.0 &= !(1 << i);
            }
        }
    }

    /// The value of the predicate of `fact` in `pkg` (false if it has none).
    pub fn fact(self, pkg: &crate::task::TaskPackage, fact: &str) -> bool {
        pkg.predicate(fact).is_some_and(|i| self.get(i))
    }

    /// Predicates with the named facts of `pkg` true (unknown names are ignored).
    pub fn with(pkg: &crate::task::TaskPackage, facts: &[&str]) -> Predicates {
        let mut p = Predicates::default();
        for f in facts {
            if let Some(i) = pkg.predicate(f) {
                p.set(i, true);
            }
        }
        p
    }
}

/// The sense of a threshold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SchmittSense {
    /// True above `on`, false again below `off` (`off <= on`).
    Above,
    /// True below `on`, false again above `off` (`off >= on`).
    Below,
}

/// A Schmitt trigger: the threshold of `sense` with state `prev`.
pub fn schmitt(prev: bool, x: f64, sense: SchmittSense, on: f64, off: f64) -> bool {
    match (sense, prev) {
        (SchmittSense::Above, true) => x > off,
        (SchmittSense::Above, false) => x > on,
        (SchmittSense::Below, true) => x < off,
        (SchmittSense::Below, false) => x < on,
    }
}

/// The stateful abstraction: the package's predicates, and their previous values for hysteresis
/// and confirmation.
#[derive(Clone, Debug, Default)]
pub struct Abstractor {
    specs: Vec<PredicateSpec>,
    /// The terms' conjunction last time (the thresholds' state).
    raw: Predicates,
    /// Since when each predicate's terms have held (for `confirm`).
    since: Vec<Option<f64>>,
    prev: Predicates,
}

impl Abstractor {
    /// A new abstraction over `specs` (a package's predicates); all predicates start false.
    pub fn new(specs: &[PredicateSpec]) -> Self {
        Abstractor {
            specs: specs.to_vec(),
            raw: Predicates::default(),
            since: vec![None; specs.len()],
            prev: Predicates::default(),
        }
    }

    /// The last predicates computed.
    pub fn current(&self) -> Predicates {
        self.prev
    }

    /// Updates the predicates from the signals at time `t` (seconds), in the package's order.
    pub fn update(&mut self, signals: &[f64], t: f64) -> Predicates {
        let mut out = Predicates::default();
        let mut raw = Predicates::default();
        for (i, spec) in self.specs.iter().enumerate() {
            let prev = self.raw.get(i);
            let eval = |terms: &[Term], out: &Predicates| -> bool {
                terms.iter().all(|term| match *term {
                    Term::Signal { signal, negate } => {
                        (signals.get(signal).copied().unwrap_or(0.0) > 0.5) != negate
                    }
                    Term::Predicate { predicate, negate } => out.get(predicate) != negate,
                    Term::Threshold {
                        signal,
                        sense,
                        on,
                        off,
                        hold_while_unseen,
                    } => {
                        // An unseen frame's signal is unknown: keep the previous verdict.
                        if hold_while_unseen
                            .is_some_and(|u| signals.get(u).copied().unwrap_or(0.0) > 0.0)
                        {
                            prev
                        } else {
                            let x = signals.get(signal).copied().unwrap_or(f64::NAN);
                            schmitt(prev, x, sense, on, off)
                        }
                    }
                })
            };
            let r =
                eval(&spec.when, &out) || (!spec.or_when.is_empty() && eval(&spec.or_when, &out));
            raw.set(i, r);
            let v = if spec.confirm > 0.0 {
                let since = if r {
                    *self.since[i].get_or_insert(t)
                } else {
                    self.since[i] = None;
                    t
                };
                r && t - since >= spec.confirm - 1e-9
            } else {
                r
            };
            out.set(i, v);
        }
        self.raw = raw;
        self.prev = out;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::TaskPackage;

    /// The shoe package's signals, by name.
    struct Sig {
        v: Vec<f64>,
        names: Vec<String>,
    }

    impl Sig {
        fn new() -> Sig {
            let pkg = TaskPackage::embedded();
            let names: Vec<String> = pkg.signals.iter().map(|(n, _)| n.clone()).collect();
            let mut s = Sig {
                v: vec![0.0; names.len()],
                names,
            };
            s.set("gripper_to_shoe", 0.3);
            s.set("shoe_to_entry", 0.5);
            s.set("gripper_open", 1.0);
            s
        }
        fn set(&mut self, n: &str, x: f64) {
            let i = self.names.iter().position(|m| m == n).expect(n);
            self.v[i] = x;
        }
    }

    fn garment() -> (Abstractor, std::sync::Arc<TaskPackage>) {
        let pkg = TaskPackage::embedded();
        (Abstractor::new(&pkg.predicates), pkg)
    }

    #[test]
    fn hysteresis_keeps_predicates_stable_between_thresholds() {
        let (mut a, pkg) = garment();
        let mut c = Sig::new();
        let moving = |p: Predicates| p.fact(&pkg, "foot-moving");
        c.set("foot_speed", 0.05); // between off (0.035) and on (0.07)
        assert!(!moving(a.update(&c.v, 0.0)));
        c.set("foot_speed", 0.08);
        assert!(moving(a.update(&c.v, 0.0)));
        c.set("foot_speed", 0.05); // still between: stays true
        assert!(moving(a.update(&c.v, 0.0)));
        c.set("foot_speed", 0.03);
        assert!(!moving(a.update(&c.v, 0.0)));
    }

    #[test]
    fn grasp_at_part_fitted_released_sequence() {
        let (mut a, pkg) = garment();
        let f = |p: Predicates, n: &str| p.fact(&pkg, n);
        let mut c = Sig::new();
        c.set("holding", 1.0);
        c.set("gripper_open", 0.0);
        c.set("gripper_to_shoe", 0.01);
        let p = a.update(&c.v, 0.0);
        assert!(f(p, "shoe-grasped") && !f(p, "at-foot"));
        c.set("shoe_to_entry", 0.02);
        assert!(f(a.update(&c.v, 0.0), "at-foot"));
        c.set("shoe_to_entry", 0.05); // within hysteresis band
        assert!(f(a.update(&c.v, 0.0), "at-foot"));
        c.set("fit_depth", 0.97);
        assert!(f(a.update(&c.v, 0.0), "shoe-fitted"));
        c.set("holding", 0.0);
        c.set("gripper_open", 1.0);
        c.set("gripper_to_shoe", 0.04); // open but not far enough yet
        let p = a.update(&c.v, 0.0);
        assert!(
            !f(p, "shoe-grasped")
                && !f(p, "at-foot")
                && !f(p, "shoe-released")
                && f(p, "shoe-fitted")
        );
        c.set("gripper_to_shoe", 0.08);
        assert!(f(a.update(&c.v, 0.0), "shoe-released"));
        // User pulls the shoe off: fitted and released drop.
        c.set("fit_depth", 0.1);
        let p = a.update(&c.v, 0.0);
        assert!(!f(p, "shoe-fitted") && !f(p, "shoe-released"));
    }

    #[test]
    fn unseen_part_becomes_away_and_keeps_moving_verdict() {
        let (mut a, pkg) = garment();
        let f = |p: Predicates, n: &str| p.fact(&pkg, n);
        let mut c = Sig::new();
        c.set("foot_speed", 0.08);
        assert!(f(a.update(&c.v, 0.0), "foot-moving"));
        c.set("foot_unseen", 0.2);
        c.set("foot_speed", 0.0);
        let p = a.update(&c.v, 0.0);
        assert!(!f(p, "foot-away"), "short drop-out is tolerated");
        assert!(
            f(p, "foot-moving"),
            "an unseen foot keeps its moving verdict"
        );
        c.set("foot_unseen", 0.6);
        assert!(f(a.update(&c.v, 0.0), "foot-away"));
        c.set("foot_unseen", 0.0);
        c.set("foot_from_rest", 0.15); // seen, but in the hysteresis band of away
        assert!(f(a.update(&c.v, 0.0), "foot-away"));
        c.set("foot_from_rest", 0.05);
        assert!(!f(a.update(&c.v, 0.0), "foot-away"));
    }

    #[test]
    fn open_gripper_never_holds() {
        let (mut a, pkg) = garment();
        let mut c = Sig::new();
        c.set("holding", 1.0);
        c.set("gripper_open", 1.0);
        c.set("gripper_to_shoe", 0.0);
        assert!(!a.update(&c.v, 0.0).fact(&pkg, "shoe-grasped"));
    }

    #[test]
    fn confirmation_time_delays_the_rising_edge_only() {
        let mut pkg = (*TaskPackage::embedded()).clone();
        let i = pkg.predicate("shoe-fitted").unwrap();
        pkg.predicates[i].confirm = 0.5;
        let mut a = Abstractor::new(&pkg.predicates);
        let mut c = Sig::new();
        c.set("fit_depth", 0.97);
        assert!(!a.update(&c.v, 1.0).get(i));
        assert!(!a.update(&c.v, 1.4).get(i));
        assert!(a.update(&c.v, 1.5).get(i));
        c.set("fit_depth", 0.1);
        assert!(!a.update(&c.v, 1.6).get(i));
    }
}
