//! The user's body part ([`Part`]: the foot by default, the head in the hat's world): a 6-D pose
//! (tip position, unit quaternion; see [`crate::garment`] for the frame) that drifts and trembles
//! around where the user holds it, jerks away when the user is startled, sinks when the user
//! tires, and comes back when asked. The *decisions* (when to withdraw, return, drop, fidget) are
//! the simulated user's ([`crate::user`]); this module is the motion, with the amplitudes and
//! offsets of [`PartConfig`] (a task package's world file sets them for its part).
//!
//! Model: pose = anchor-following base + drift + tremor.
//! - The **base** follows the mode's anchor (rest pose, rest pose sunk by fatigue, withdrawn pose) as
//!   a critically damped second-order system `p'' = w^2 (anchor - p) - 2 w p'` (w per mode: fast when
//!   withdrawing, moderate when returning, slow when sinking); its orientation follows the anchor's
//!   the same way, on the rotation vector of the remaining turn.
//! - **Drift** and **tremor** are stochastic damped oscillators `x'' = -w^2 x - 2 zeta w x' + sigma dW`
//!   per axis (position and rotation vector), i.e. Ornstein-Uhlenbeck in velocity, so the part's
//!   velocity is continuous and its finite-difference speed is meaningful. `sigma` is chosen for a
//!   stationary standard deviation `std`: `Var(x) = sigma^2 / (4 zeta w^3)`. Drift is slow
//!   (w about 0.8 rad/s, several mm), tremor fast and small (w about 50 rad/s, 0.3 mm). Fidgeting (a
//!   tired user moving the part about) uses a larger, faster drift; holding still a smaller one;
//!   fatigue inflates the drift by `1 + fatigue / fatigue_drift_tau`.
//!
//! - **Yielding** to the garment's contact force: what holds the part as a mass-spring-damper
//!   about where the user holds it, `m x'' = f - k x - c x'` (`yield_stiffness`, `yield_mass`; the
//!   default is a relaxed, seated person's lower leg, about 1.5 kN/m: Rancourt & Hogan's and
//!   Tsuji's stiffness measurements of the human limbs are of that order), so the part is pushed
//!   by the contact and pushes back.
//!
//! Integration: semi-implicit Euler at the world's dt (1 ms); positions are clamped to `bounds`.

use crate::error::{SimError, check_pos, check_range};
use crate::geom::{Pose, angle_between, pose};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand::rngs::SmallRng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Duration of a foot jump of 4 cm ([`Foot::jump`]), seconds.
pub const JUMP_TIME: f64 = 0.05;

/// What the foot is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PartMode {
    /// Held out at the rest pose, drifting and trembling.
    Resting,
    /// Jerking away towards the withdrawn pose (after a scare or a pull-off).
    Withdrawing,
    /// Held at the withdrawn pose, out of reach.
    Withdrawn,
    /// Coming back to the rest pose (after being asked, or spontaneously).
    Returning,
    /// Sunk by fatigue below the rest pose.
    Dropped,
}

/// Parameters of the foot's motion (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PartConfig {
    /// Drift: stationary std per axis, metres.
    pub drift_std: f64,
    /// Drift: natural frequency, rad/s.
    pub drift_omega: f64,
    /// Drift of the orientation: stationary std per axis of the rotation vector, radians.
    pub rot_drift_std: f64,
    /// Tremor: stationary std per axis, metres.
    pub tremor_std: f64,
    /// Tremor: natural frequency, rad/s.
    pub tremor_omega: f64,
    /// Tremor: damping ratio (below 1: oscillatory).
    pub tremor_zeta: f64,
    /// Tremor of the orientation: std per axis, radians.
    pub rot_tremor_std: f64,
    /// Fidgeting: drift std per axis while the user fidgets, metres.
    pub fidget_std: f64,
    /// Fidgeting: drift natural frequency, rad/s.
    pub fidget_omega: f64,
    /// Fidgeting: orientation drift std, radians.
    pub rot_fidget_std: f64,
    /// Fatigue inflates the drift std by `1 + fatigue / fatigue_drift_tau` (fatigue in seconds).
    pub fatigue_drift_tau: f64,
    /// Holding still multiplies drift and tremor std by this gain (0..1).
    pub hold_still_gain: f64,
    /// Withdrawn pose = rest pose translated by this (world frame), metres.
    pub withdraw_offset: Vector3<f64>,
    /// Withdrawn pose: extra pitch of the foot (toes down), radians.
    pub withdraw_pitch: f64,
    /// Base natural frequency when withdrawing (fast), rad/s.
    pub withdraw_omega: f64,
    /// Base natural frequency when returning, rad/s.
    pub return_omega: f64,
    /// Base natural frequency at rest (settling, after a jump), rad/s.
    pub rest_omega: f64,
    /// Dropped pose = rest pose translated by this (world frame), metres.
    pub drop_offset: Vector3<f64>,
    /// Base natural frequency when sinking (slow), rad/s.
    pub drop_omega: f64,
    /// Foot positions are clamped to this box (world frame, metres): lower corner.
    pub bounds_min: Vector3<f64>,
    /// Upper corner of the box.
    pub bounds_max: Vector3<f64>,
    /// Stiffness with which the body part, held by the person, yields to a contact force (the
    /// leg holding a foot; the neck and upper body holding a head), N/m.
    pub yield_stiffness: f64,
    /// Effective mass moved by a contact force (the foot and lower leg), kg.
    pub yield_mass: f64,
    /// Damping ratio of the yielding.
    pub yield_damping_ratio: f64,
}

impl Default for PartConfig {
    /// Drift 6 mm / 0.8 rad/s / 2 deg; tremor 0.3 mm / 50 rad/s / zeta 0.3 / 0.3 deg; fidget 3 cm at
    /// 2.5 rad/s / 6 deg; withdrawn 28 cm back and 6 cm down (w = 10 rad/s); return at 3.5 rad/s;
    /// dropped 4 cm back and 12 cm down, sinking at 1.2 rad/s; the leg yields to a contact force
    /// with 1.5 kN/m, 3 kg, damping ratio 0.8.
    fn default() -> Self {
        PartConfig {
            drift_std: 0.006,
            drift_omega: 0.8,
            rot_drift_std: 0.035,
            tremor_std: 0.0003,
            tremor_omega: 50.0,
            tremor_zeta: 0.3,
            rot_tremor_std: 0.005,
            fidget_std: 0.03,
            fidget_omega: 2.5,
            rot_fidget_std: 0.1,
            fatigue_drift_tau: 20.0,
            hold_still_gain: 0.3,
            withdraw_offset: Vector3::new(0.28, 0.0, -0.06),
            withdraw_pitch: 0.25,
            withdraw_omega: 10.0,
            return_omega: 3.5,
            rest_omega: 3.0,
            drop_offset: Vector3::new(0.04, 0.0, -0.12),
            drop_omega: 1.2,
            bounds_min: Vector3::new(0.15, -0.45, 0.0),
            bounds_max: Vector3::new(1.2, 0.45, 0.6),
            yield_stiffness: 1500.0,
            yield_mass: 3.0,
            yield_damping_ratio: 0.8,
        }
    }
}

impl PartConfig {
    /// Validates the parameters.
    pub fn validate(&self) -> Result<(), SimError> {
        check_range("part.drift_std", self.drift_std, 0.0, 0.2)?;
        check_pos("part.drift_omega", self.drift_omega)?;
        check_range("part.rot_drift_std", self.rot_drift_std, 0.0, 1.0)?;
        check_range("part.tremor_std", self.tremor_std, 0.0, 0.05)?;
        check_range("part.tremor_omega", self.tremor_omega, 1e-3, 300.0)?;
        check_range("part.tremor_zeta", self.tremor_zeta, 0.05, 5.0)?;
        check_range("part.rot_tremor_std", self.rot_tremor_std, 0.0, 0.5)?;
        check_range("part.fidget_std", self.fidget_std, 0.0, 0.2)?;
        check_pos("part.fidget_omega", self.fidget_omega)?;
        check_range("part.rot_fidget_std", self.rot_fidget_std, 0.0, 1.0)?;
        check_pos("part.fatigue_drift_tau", self.fatigue_drift_tau)?;
        check_range("part.hold_still_gain", self.hold_still_gain, 0.0, 1.0)?;
        check_range("part.withdraw_pitch", self.withdraw_pitch, -1.5, 1.5)?;
        check_range("part.withdraw_omega", self.withdraw_omega, 1e-3, 100.0)?;
        check_range("part.return_omega", self.return_omega, 1e-3, 100.0)?;
        check_range("part.rest_omega", self.rest_omega, 1e-3, 100.0)?;
        check_range("part.drop_omega", self.drop_omega, 1e-3, 100.0)?;
        check_pos("part.yield_stiffness", self.yield_stiffness)?;
        check_pos("part.yield_mass", self.yield_mass)?;
        check_range(
            "part.yield_damping_ratio",
            self.yield_damping_ratio,
            0.0,
            10.0,
        )?;
        for i in 0..3 {
            check_range("part.withdraw_offset", self.withdraw_offset[i], -1.0, 1.0)?;
            check_range("part.drop_offset", self.drop_offset[i], -1.0, 1.0)?;
            check_range("part.bounds_min", self.bounds_min[i], -5.0, 5.0)?;
            check_range(
                "part.bounds_max",
                self.bounds_max[i],
                self.bounds_min[i],
                5.0,
            )?;
        }
        Ok(())
    }
}

/// A stochastic damped oscillator per axis, `x'' = -w^2 x - 2 zeta w x' + sigma dW` (see the module
/// doc), integrated by semi-implicit Euler.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Osc3 {
    x: Vector3<f64>,
    v: Vector3<f64>,
}

impl Osc3 {
    /// One step with natural frequency `w`, damping `zeta`, stationary std `std` and standard
    /// normal noise `n`.
    #[inline]
    fn step(&mut self, w: f64, zeta: f64, std: f64, dt: f64, n: &Vector3<f64>) {
        let sigma = std * (4.0 * zeta * w * w * w).sqrt();
        self.v += (self.x * (-w * w) - self.v * (2.0 * zeta * w)) * dt + n * (sigma * dt.sqrt());
        self.x += self.v * dt;
    }
}

/// The foot's state (see the module doc).
#[derive(Clone, Debug)]
pub struct Part {
    cfg: PartConfig,
    rest: Pose,
    mode: PartMode,
    base_p: Vector3<f64>,
    base_v: Vector3<f64>,
    base_q: UnitQuaternion<f64>,
    base_w: Vector3<f64>,
    drift: Osc3,
    rot_drift: Osc3,
    tremor: Osc3,
    rot_tremor: Osc3,
    fidget: bool,
    hold_still: bool,
    fatigue: f64,
    yield_x: Vector3<f64>,
    yield_v: Vector3<f64>,
    rigid: bool,
    withdraw_offset: Option<Vector3<f64>>,
    jump_left: Vector3<f64>,
    pose: Pose,
    vel: Vector3<f64>,
}

#[inline]
fn randn3(rng: &mut SmallRng) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    )
}

impl Part {
    /// A foot resting at `rest` (the toe-tip pose, foot frame as in [`crate::shoe`]).
    pub fn new(cfg: PartConfig, rest: Pose) -> Part {
        Part {
            cfg,
            rest,
            mode: PartMode::Resting,
            base_p: rest.translation.vector,
            base_v: Vector3::zeros(),
            base_q: rest.rotation,
            base_w: Vector3::zeros(),
            drift: Osc3::default(),
            rot_drift: Osc3::default(),
            tremor: Osc3::default(),
            rot_tremor: Osc3::default(),
            fidget: false,
            hold_still: false,
            fatigue: 0.0,
            yield_x: Vector3::zeros(),
            yield_v: Vector3::zeros(),
            rigid: false,
            withdraw_offset: None,
            jump_left: Vector3::zeros(),
            pose: rest,
            vel: Vector3::zeros(),
        }
    }

    /// The rest pose the user holds the foot at.
    pub fn rest_pose(&self) -> Pose {
        self.rest
    }

    /// The withdrawn pose.
    pub fn withdrawn_pose(&self) -> Pose {
        let q = self.rest.rotation
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.cfg.withdraw_pitch);
        let offset = self.withdraw_offset.unwrap_or(self.cfg.withdraw_offset);
        pose(self.rest.translation.vector + offset, q)
    }

    /// Withdraws along `offset` (world frame, metres) instead of the configured way: a foot in a
    /// shoe that the robot holds comes out along the shoe's axis (the shoe guides it).
    pub fn withdraw_along(&mut self, offset: Vector3<f64>) {
        self.withdraw();
        self.withdraw_offset = Some(offset);
    }

    /// The pose the foot sinks to when dropped.
    pub fn dropped_pose(&self) -> Pose {
        let q = self.rest.rotation
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.5 * self.cfg.withdraw_pitch);
        pose(self.rest.translation.vector + self.cfg.drop_offset, q)
    }

    /// The current mode.
    pub fn mode(&self) -> PartMode {
        self.mode
    }

    /// The current true pose (toe tip, foot frame).
    pub fn pose(&self) -> &Pose {
        &self.pose
    }

    /// The current true linear velocity of the toe tip, m/s (finite difference over one tick).
    pub fn velocity(&self) -> Vector3<f64> {
        self.vel
    }

    /// Whether the user is fidgeting (moving the foot about).
    pub fn fidgeting(&self) -> bool {
        self.fidget
    }

    /// Whether the user is deliberately holding the foot still.
    pub fn holding_still(&self) -> bool {
        self.hold_still
    }

    /// Starts jerking the foot away (no effect if already withdrawing or withdrawn).
    pub fn withdraw(&mut self) {
        if !matches!(self.mode, PartMode::Withdrawing | PartMode::Withdrawn) {
            self.mode = PartMode::Withdrawing;
            self.fidget = false;
            self.hold_still = false;
        }
    }

    /// Starts bringing the foot back to the rest pose (from any mode but resting).
    pub fn come_back(&mut self) {
        self.withdraw_offset = None;
        if self.mode != PartMode::Resting {
            self.mode = PartMode::Returning;
        }
    }

    /// Starts sinking (fatigue); only from rest.
    pub fn drop_down(&mut self) {
        if self.mode == PartMode::Resting {
            self.mode = PartMode::Dropped;
            self.hold_still = false;
        }
    }

    /// Sets fidgeting on or off (fidgeting ends holding still).
    pub fn set_fidget(&mut self, on: bool) {
        self.fidget = on;
        if on {
            self.hold_still = false;
        }
    }

    /// Sets deliberate holding still on or off (holding still ends fidgeting).
    pub fn set_hold_still(&mut self, on: bool) {
        self.hold_still = on;
        if on {
            self.fidget = false;
        }
    }

    /// Sets the fatigue (seconds of accumulated tiring) that inflates the drift.
    pub fn set_fatigue(&mut self, fatigue: f64) {
        self.fatigue = fatigue.max(0.0);
    }

    /// A sudden jump of the foot by `offset` (world frame, metres): the drift is displaced over
    /// [`JUMP_TIME`] (a jerk of the leg, continuous: a foot does not teleport) and settles back
    /// over about a second.
    pub fn jump(&mut self, offset: &Vector3<f64>) {
        self.jump_left = *offset;
    }

    /// Makes the foot rigid against contact forces (held against something: it cannot yield), or
    /// compliant again.
    pub fn set_rigid(&mut self, rigid: bool) {
        self.rigid = rigid;
        if rigid {
            self.yield_x = Vector3::zeros();
            self.yield_v = Vector3::zeros();
        }
    }

    /// How far the contact force has pushed the foot (world frame, metres).
    pub fn yielded(&self) -> Vector3<f64> {
        self.yield_x
    }

    /// One step of `dt` seconds with `force` (newtons, world frame) pushing on the foot.
    pub fn step_pushed(&mut self, dt: f64, force: &Vector3<f64>, rng: &mut SmallRng) {
        if !self.rigid {
            let c = &self.cfg;
            let w = (c.yield_stiffness / c.yield_mass).sqrt();
            let acc = force / c.yield_mass
                - self.yield_x * (w * w)
                - self.yield_v * (2.0 * c.yield_damping_ratio * w);
            self.yield_v += acc * dt;
            self.yield_x += self.yield_v * dt;
        }
        self.step(dt, rng);
    }

    /// One step of `dt` seconds.
    pub fn step(&mut self, dt: f64, rng: &mut SmallRng) {
        let c = &self.cfg;
        let (anchor, omega) = match self.mode {
            PartMode::Resting => (self.rest, c.rest_omega),
            PartMode::Returning => (self.rest, c.return_omega),
            PartMode::Withdrawing | PartMode::Withdrawn => {
                (self.withdrawn_pose(), c.withdraw_omega)
            }
            PartMode::Dropped => (self.dropped_pose(), c.drop_omega),
        };
        // Base: critically damped follower of the anchor.
        let acc = (anchor.translation.vector - self.base_p) * (omega * omega)
            - self.base_v * (2.0 * omega);
        self.base_v += acc * dt;
        self.base_p += self.base_v * dt;
        self.base_p = self.base_p.sup(&c.bounds_min).inf(&c.bounds_max);
        // The orientation follows the anchor's as a critically damped second-order system too
        // (a first-order step would start turning the foot at full speed at once).
        let err = self.base_q.rotation_to(&anchor.rotation).scaled_axis();
        self.base_w += (err * (omega * omega) - self.base_w * (2.0 * omega)) * dt;
        self.base_q = UnitQuaternion::from_scaled_axis(self.base_w * dt) * self.base_q;
        // Mode transitions once the anchor is reached.
        let close = (anchor.translation.vector - self.base_p).norm() < 0.01
            && angle_between(&anchor.rotation, &self.base_q) < 0.05;
        match self.mode {
            PartMode::Withdrawing if close => self.mode = PartMode::Withdrawn,
            PartMode::Returning if close => self.mode = PartMode::Resting,
            _ => {}
        }
        // A jump in progress moves the drift at |offset| / JUMP_TIME.
        if self.jump_left.norm_squared() > 0.0 {
            let step = self.jump_left.norm().min(dt / JUMP_TIME * 0.04);
            let d = self.jump_left.normalize() * step;
            self.drift.x += d;
            self.jump_left -= d;
            if self.jump_left.norm() < 1e-9 {
                self.jump_left = Vector3::zeros();
            }
        }
        // Drift and tremor.
        let gain = if self.hold_still {
            c.hold_still_gain
        } else {
            1.0
        };
        let fat = 1.0 + self.fatigue / c.fatigue_drift_tau;
        let (dw, ds, drs) = if self.fidget {
            (c.fidget_omega, c.fidget_std, c.rot_fidget_std)
        } else if self.hold_still {
            (
                c.drift_omega.max(3.0),
                c.drift_std * gain,
                c.rot_drift_std * gain,
            )
        } else {
            (c.drift_omega, c.drift_std * fat, c.rot_drift_std * fat)
        };
        self.drift.step(dw, 1.0, ds, dt, &randn3(rng));
        self.rot_drift.step(dw, 1.0, drs, dt, &randn3(rng));
        self.tremor.step(
            c.tremor_omega,
            c.tremor_zeta,
            c.tremor_std * gain,
            dt,
            &randn3(rng),
        );
        self.rot_tremor.step(
            c.tremor_omega,
            c.tremor_zeta,
            c.rot_tremor_std * gain,
            dt,
            &randn3(rng),
        );
        let p = (self.base_p + self.drift.x + self.tremor.x + self.yield_x)
            .sup(&c.bounds_min)
            .inf(&c.bounds_max);
        let q =
            self.base_q * UnitQuaternion::from_scaled_axis(self.rot_drift.x + self.rot_tremor.x);
        self.vel = (p - self.pose.translation.vector) / dt;
        self.pose = pose(p, q);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::ypr;
    use rand::SeedableRng;

    fn rest() -> Pose {
        pose(
            Vector3::new(0.45, 0.05, 0.22),
            ypr(std::f64::consts::PI, 0.0, 0.0),
        )
    }

    #[test]
    fn drift_has_the_configured_spread_and_a_continuous_velocity() {
        let cfg = PartConfig::default();
        let mut f = Part::new(cfg, rest());
        let mut rng = SmallRng::seed_from_u64(3);
        let (mut s2, mut n, mut vsum) = (0.0, 0.0, 0.0f64);
        for k in 0..200_000 {
            f.step(1e-3, &mut rng);
            if k > 5000 {
                let d = f.pose().translation.vector - rest().translation.vector;
                s2 += d.x * d.x;
                n += 1.0;
                vsum += f.velocity().norm();
            }
        }
        let std = (s2 / n).sqrt();
        assert!(
            std > 0.5 * cfg.drift_std && std < 2.0 * cfg.drift_std,
            "std {std}"
        );
        // Resting feet are slow: on average well below a "moving" threshold of 0.1 m/s.
        let vmean = vsum / n;
        assert!(vmean < 0.05, "mean speed {vmean}");
    }

    #[test]
    fn fidgeting_is_visibly_faster_than_resting_and_holding_still_calmer() {
        let mean_speed = |fidget: bool, hold: bool| {
            let mut f = Part::new(PartConfig::default(), rest());
            let mut rng = SmallRng::seed_from_u64(8);
            f.set_fidget(fidget);
            f.set_hold_still(hold);
            let (mut s, mut n) = (0.0, 0.0);
            for k in 0..30_000 {
                f.step(1e-3, &mut rng);
                if k > 2000 {
                    s += f.velocity().norm();
                    n += 1.0;
                }
            }
            s / n
        };
        let (rest_v, fidget_v, still_v) = (
            mean_speed(false, false),
            mean_speed(true, false),
            mean_speed(false, true),
        );
        assert!(fidget_v > 0.1, "fidget {fidget_v}");
        assert!(
            rest_v < 0.05 && still_v < rest_v,
            "rest {rest_v}, still {still_v}"
        );
    }

    #[test]
    fn withdraw_and_come_back() {
        let mut f = Part::new(PartConfig::default(), rest());
        let mut rng = SmallRng::seed_from_u64(4);
        f.withdraw();
        let mut vpeak = 0.0f64;
        for _ in 0..2000 {
            f.step(1e-3, &mut rng);
            vpeak = vpeak.max(f.velocity().norm());
        }
        assert_eq!(f.mode(), PartMode::Withdrawn);
        assert!(vpeak > 0.5, "withdrawal is quick: {vpeak}");
        let d = (f.pose().translation.vector - f.withdrawn_pose().translation.vector).norm();
        assert!(d < 0.03, "{d}");
        f.come_back();
        for _ in 0..4000 {
            f.step(1e-3, &mut rng);
        }
        assert_eq!(f.mode(), PartMode::Resting);
        assert!((f.pose().translation.vector - rest().translation.vector).norm() < 0.03);
    }

    #[test]
    fn the_leg_yields_to_a_push_with_its_stiffness() {
        let cfg = PartConfig {
            drift_std: 0.0,
            tremor_std: 0.0,
            rot_drift_std: 0.0,
            rot_tremor_std: 0.0,
            ..PartConfig::default()
        };
        let mut part = Part::new(cfg, rest());
        let mut rng = SmallRng::seed_from_u64(3);
        let push = Vector3::new(30.0, 0.0, 0.0);
        for _ in 0..3000 {
            part.step_pushed(1e-3, &push, &mut rng);
        }
        // Static deflection f / k = 30 / 1500 = 2 cm.
        let d = part.pose().translation.vector - rest().translation.vector;
        assert!((d.x - 0.02).abs() < 1e-4, "{d}");
        part.set_rigid(true);
        part.step_pushed(1e-3, &push, &mut rng);
        let d = part.pose().translation.vector - rest().translation.vector;
        assert!(d.norm() < 1e-3, "a rigid foot does not yield: {d}");
    }
}
