//! Speed and safety limiter for the end-effector: Cartesian speed, acceleration and jerk bounds,
//! tighter near a person.
//!
//! The bounds at a distance d from the person interpolate linearly between their "near" values
//! (d ≤ d_near) and "far" values (d ≥ d_far), in the spirit of speed and separation monitoring
//! (ISO/TS 15066). Per tick the commanded acceleration a is limited so that (1) the velocity
//! after the tick, v + a dt, stays within the speed bound, (2) |a| stays within the acceleration
//! bound and (3) |a − a_prev| ≤ j_max dt (jerk bound; a sudden change of the command, e.g. after
//! a re-plan, is spread over several ticks). Speed has priority over jerk: if smoothing would
//! exceed the speed bound, the speed bound wins. The desired twist is clipped to the speed bound.

use nalgebra::Vector3;

use crate::error::{ControlError, Result, check_params};
use crate::osc::CartesianCommand;
use crate::pose::Twist;

/// Settings of the [`SpeedLimiter`] (SI units: m, m/s, m/s², m/s³, rad/s, rad/s², rad/s³, s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimiterConfig {
    /// Linear speed bound far from the person (m/s).
    pub v_max_far: f64,
    /// Linear speed bound at or below `d_near` (m/s); may be 0 (stop).
    pub v_max_near: f64,
    /// Linear acceleration bound far from the person (m/s²).
    pub a_max_far: f64,
    /// Linear acceleration bound near the person (m/s²).
    pub a_max_near: f64,
    /// Angular speed bound far / near (rad/s).
    pub w_max_far: f64,
    /// Angular speed bound near the person (rad/s).
    pub w_max_near: f64,
    /// Angular acceleration bound (rad/s²), at any distance.
    pub alpha_max: f64,
    /// Linear jerk bound (m/s³); `f64::INFINITY` disables jerk limiting.
    pub jerk_max: f64,
    /// Angular jerk bound (rad/s³); `f64::INFINITY` disables it.
    pub angular_jerk_max: f64,
    /// Distance at or below which the "near" bounds apply (m).
    pub d_near: f64,
    /// Distance at or above which the "far" bounds apply (m).
    pub d_far: f64,
    /// Control tick (s).
    pub dt: f64,
}

impl Default for LimiterConfig {
    /// Far: 0.5 m/s, 5 m/s²; near (≤ 0.2 m): 0.1 m/s, 2 m/s²; ramp up to 0.6 m; jerk 200 m/s³;
    /// 1 kHz. (The Panda itself allows 1.7 m/s, 13 m/s² and 6500 m/s³ at the end-effector.)
    fn default() -> Self {
        Self {
            v_max_far: 0.5,
            v_max_near: 0.1,
            a_max_far: 5.0,
            a_max_near: 2.0,
            w_max_far: 1.5,
            w_max_near: 0.5,
            alpha_max: 6.0,
            jerk_max: 200.0,
            angular_jerk_max: 600.0,
            d_near: 0.2,
            d_far: 0.6,
            dt: 0.001,
        }
    }
}

/// The bounds in force at one distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Linear speed bound (m/s).
    pub v_max: f64,
    /// Linear acceleration bound (m/s²).
    pub a_max: f64,
    /// Angular speed bound (rad/s).
    pub w_max: f64,
    /// Angular acceleration bound (rad/s²).
    pub alpha_max: f64,
}

/// The result of [`SpeedLimiter::limit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limited {
    /// The limited command (finite).
    pub command: CartesianCommand,
    /// Whether anything was changed (speed, acceleration or jerk bound, or a non-finite value).
    pub clipped: bool,
    /// The bounds that were applied.
    pub bounds: Bounds,
}

/// Stateful Cartesian speed / acceleration / jerk limiter (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedLimiter {
    cfg: LimiterConfig,
    prev: Option<Twist>,
}

impl SpeedLimiter {
    /// A limiter; every bound must be ≥ 0 (accelerations > 0), d_near ≤ d_far, dt > 0.
    pub fn new(cfg: LimiterConfig) -> Result<Self> {
        let nonneg = [
            ("v_max_far", cfg.v_max_far),
            ("v_max_near", cfg.v_max_near),
            ("w_max_far", cfg.w_max_far),
            ("w_max_near", cfg.w_max_near),
            ("d_near", cfg.d_near),
            ("d_far", cfg.d_far),
        ];
        check_params(&nonneg, false)?;
        let pos = [
            ("a_max_far", cfg.a_max_far),
            ("a_max_near", cfg.a_max_near),
            ("alpha_max", cfg.alpha_max),
            ("dt", cfg.dt),
        ];
        check_params(&pos, true)?;
        for (name, v) in [
            ("jerk_max", cfg.jerk_max),
            ("angular_jerk_max", cfg.angular_jerk_max),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(ControlError::InvalidParameter {
                    name,
                    reason: format!("must be > 0 (or infinite), got {v}"),
                });
            }
        }
        if cfg.d_near > cfg.d_far {
            return Err(ControlError::InvalidParameter {
                name: "d_near",
                reason: format!("must not exceed d_far ({} > {})", cfg.d_near, cfg.d_far),
            });
        }
        Ok(Self { cfg, prev: None })
    }

    /// The settings.
    pub fn config(&self) -> &LimiterConfig {
        &self.cfg
    }

    /// Forgets the previous acceleration (the next command is not jerk-limited against it).
    pub fn reset(&mut self) {
        self.prev = None;
    }

    /// Sets the previous acceleration (e.g. the arm's current one when the limiter takes over).
    pub fn set_previous(&mut self, accel: Twist) {
        self.prev = if accel.is_finite() { Some(accel) } else { None };
    }

    /// The bounds at `distance` (m) from the person. A non-finite or negative distance is treated
    /// as 0 (the tightest bounds).
    pub fn bounds_at(&self, distance: f64) -> Bounds {
        let c = &self.cfg;
        let d = if distance.is_finite() {
            distance.max(0.0)
        } else if distance == f64::INFINITY {
            c.d_far
        } else {
            0.0
        };
        let s = if c.d_far > c.d_near {
            ((d - c.d_near) / (c.d_far - c.d_near)).clamp(0.0, 1.0)
        } else if d >= c.d_far {
            1.0
        } else {
            0.0
        };
        let lerp = |near: f64, far: f64| near + s * (far - near);
        Bounds {
            v_max: lerp(c.v_max_near, c.v_max_far),
            a_max: lerp(c.a_max_near, c.a_max_far),
            w_max: lerp(c.w_max_near, c.w_max_far),
            alpha_max: c.alpha_max,
        }
    }

    /// Limits `cmd` given the measured end-effector twist `current` and the distance to the person
    /// (m). Allocation-free; the returned command is finite.
    pub fn limit(&mut self, cmd: &CartesianCommand, current: &Twist, distance: f64) -> Limited {
        let b = self.bounds_at(distance);
        let dt = self.cfg.dt;
        let mut clipped = false;
        let mut out = *cmd;
        let cur = if current.is_finite() {
            *current
        } else {
            Twist::default()
        };
        clipped |= !current.is_finite();
        let prev = self.prev.unwrap_or_default();
        let (lin, c1) = limit_axis(
            cmd.accel.linear,
            cur.linear,
            prev.linear,
            b.v_max,
            b.a_max,
            self.cfg.jerk_max,
            dt,
            self.prev.is_some(),
        );
        let (ang, c2) = limit_axis(
            cmd.accel.angular,
            cur.angular,
            prev.angular,
            b.w_max,
            b.alpha_max,
            self.cfg.angular_jerk_max,
            dt,
            self.prev.is_some(),
        );
        out.accel = Twist::new(lin, ang);
        let (tl, c3) = clip_norm(cmd.twist.linear, b.v_max);
        let (ta, c4) = clip_norm(cmd.twist.angular, b.w_max);
        out.twist = Twist::new(tl, ta);
        clipped |= c1 || c2 || c3 || c4;
        if !crate::pose::pose_is_finite(&out.pose) {
            out.pose = crate::pose::Pose::identity();
            clipped = true;
        }
        self.prev = Some(out.accel);
        Limited {
            command: out,
            clipped,
            bounds: b,
        }
    }
}

/// Clips the norm of `v` to `max`; non-finite becomes 0. Returns (vector, clipped).
fn clip_norm(v: Vector3<f64>, max: f64) -> (Vector3<f64>, bool) {
    if !v.iter().all(|x| x.is_finite()) {
        return (Vector3::zeros(), true);
    }
    let n = v.norm();
    if n > max {
        (
            if n > 0.0 {
                v * (max / n)
            } else {
                Vector3::zeros()
            },
            true,
        )
    } else {
        (v, false)
    }
}

/// Acceleration `a` such that |v + a dt| ≤ v_max (decelerating if already faster).
fn speed_bound(a: Vector3<f64>, v: Vector3<f64>, v_max: f64, dt: f64) -> (Vector3<f64>, bool) {
    let next = v + a * dt;
    let n = next.norm();
    if n > v_max {
        let target = if n > 0.0 {
            next * (v_max / n)
        } else {
            Vector3::zeros()
        };
        ((target - v) / dt, true)
    } else {
        (a, false)
    }
}

#[allow(clippy::too_many_arguments)]
fn limit_axis(
    a_cmd: Vector3<f64>,
    v: Vector3<f64>,
    a_prev: Vector3<f64>,
    v_max: f64,
    a_max: f64,
    jerk_max: f64,
    dt: f64,
    have_prev: bool,
) -> (Vector3<f64>, bool) {
    let mut clipped = false;
    let mut a = if a_cmd.iter().all(|x| x.is_finite()) {
        a_cmd
    } else {
        clipped = true;
        Vector3::zeros()
    };
    let (a1, c) = speed_bound(a, v, v_max, dt);
    a = a1;
    clipped |= c;
    let (a2, c) = clip_norm(a, a_max);
    a = a2;
    clipped |= c;
    if have_prev && jerk_max.is_finite() {
        let step = jerk_max * dt;
        let d = a - a_prev;
        let n = d.norm();
        if n > step {
            a = a_prev + d * (step / n);
            clipped = true;
            // Speed has priority over smoothness.
            let (a3, c) = speed_bound(a, v, v_max, dt);
            if c {
                let (a4, _) = clip_norm(a3, a_max);
                a = a4;
            }
        }
    }
    (a, clipped)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::Pose;

    fn cmd_acc(a: Vector3<f64>) -> CartesianCommand {
        CartesianCommand {
            pose: Pose::identity(),
            twist: Twist::default(),
            accel: Twist::new(a, Vector3::zeros()),
        }
    }

    #[test]
    fn bounds_ramp_with_distance() {
        let l = SpeedLimiter::new(LimiterConfig::default()).unwrap();
        assert_eq!(l.bounds_at(0.0).v_max, 0.1);
        assert_eq!(l.bounds_at(0.2).v_max, 0.1);
        assert!((l.bounds_at(0.4).v_max - 0.3).abs() < 1e-12);
        assert_eq!(l.bounds_at(5.0).v_max, 0.5);
        assert_eq!(l.bounds_at(f64::NAN).v_max, 0.1);
        assert_eq!(l.bounds_at(-1.0).v_max, 0.1);
    }

    #[test]
    fn speed_acceleration_and_jerk_are_bounded() {
        let cfg = LimiterConfig::default();
        let mut l = SpeedLimiter::new(cfg).unwrap();
        let mut v = Vector3::zeros();
        let mut a_prev = Vector3::zeros();
        for k in 0..3000 {
            let dist = if k < 1500 { 2.0 } else { 0.1 };
            // A wild command: large, alternating, sometimes NaN.
            let a_cmd = if k % 97 == 0 {
                Vector3::new(f64::NAN, 0.0, 0.0)
            } else {
                Vector3::new(50.0, -20.0 * ((k / 50) % 2) as f64, 5.0)
            };
            let out = l.limit(&cmd_acc(a_cmd), &Twist::new(v, Vector3::zeros()), dist);
            let a = out.command.accel.linear;
            assert!(a.iter().all(|x| x.is_finite()));
            assert!(a.norm() <= out.bounds.a_max + 1e-9);
            v += a * cfg.dt;
            if k > 0 && k != 1500 {
                // Jerk bound except where the speed bound forced a faster change.
                let jerk_ok = (a - a_prev).norm() <= cfg.jerk_max * cfg.dt + 1e-9;
                assert!(jerk_ok || v.norm() >= out.bounds.v_max - 1e-9, "tick {k}");
            }
            // Once the bound tightened, the speed comes down at the acceleration bound.
            if !(1500..=2000).contains(&k) {
                assert!(
                    v.norm() <= out.bounds.v_max + 1e-9,
                    "tick {k}: {}",
                    v.norm()
                );
            }
            a_prev = a;
        }
        assert!(v.norm() <= 0.1 + 1e-9);
    }

    #[test]
    fn small_commands_pass_unchanged() {
        let mut l = SpeedLimiter::new(LimiterConfig::default()).unwrap();
        let c = cmd_acc(Vector3::new(0.05, 0.0, 0.0));
        let out = l.limit(&c, &Twist::default(), 1.0);
        assert!(!out.clipped);
        assert_eq!(out.command, c);
    }

    #[test]
    fn bad_config_is_an_error() {
        let d = LimiterConfig::default();
        let bad = [
            LimiterConfig {
                a_max_far: 0.0,
                ..d
            },
            LimiterConfig {
                v_max_far: f64::NAN,
                ..d
            },
            LimiterConfig {
                d_near: 1.0,
                d_far: 0.5,
                ..d
            },
            LimiterConfig {
                jerk_max: -1.0,
                ..d
            },
        ];
        for c in bad {
            assert!(SpeedLimiter::new(c).is_err(), "{c:?}");
        }
        assert!(
            SpeedLimiter::new(LimiterConfig {
                jerk_max: f64::INFINITY,
                ..d
            })
            .is_ok()
        );
    }
}
