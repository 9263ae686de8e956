//! The body's safety layer: the workspace clamps, the contact-force limiting of every tracked
//! command, the emergency brake, the yield trigger, and the limiter's and monitors' bounds (see
//! ARCHITECTURE.md, *Safety*, for the layers from slow to fast).

use super::*;

/// Centre of the reachable workspace: the Panda's shoulder (joint 2 axis), base frame, metres.
/// The body uses its robot's ([`tandem_control::Robot::shoulder`]); this is the Panda's.
pub const SHOULDER: [f64; 3] = [0.0, 0.0, 0.333];
/// Targets farther than this from the shoulder are pulled back onto this sphere (metres): beyond
/// it the arm is nearly stretched, close to the elbow singularity, where small end-effector speeds
/// need large joint speeds and braking is slow. The Panda's; the body uses its robot's
/// ([`tandem_control::Robot::reach`], scaled by the arm's length).
pub const REACH: f64 = 0.70;

/// Reach allowed for grasping the shoe (metres from the shoulder): a grasp happens at the stand
/// or at the user's hand, with the arm slow and settling, so it may go closer to the Panda's
/// limit (0.855 m) than [`REACH`]; a stand placed 0.70-0.75 m away is otherwise never grasped
/// (the servo stops short of the handle and every retry fails the same way).
pub const GRASP_REACH: f64 = 0.76;

/// Pulls every target position back into the reachable workspace (see [`REACH`]).
pub fn clamp_to_workspace(targets: &mut [PoseTarget]) {
    clamp_to_reach(targets, REACH);
}

/// Pulls every target position back onto the sphere of radius `reach` (metres) around the
/// Panda's shoulder.
pub fn clamp_to_reach(targets: &mut [PoseTarget], reach: f64) {
    clamp_around(targets, &Vector3::from(SHOULDER), reach);
}

/// Pulls every target position back onto the sphere of radius `reach` (metres) around `c` (a
/// robot's shoulder).
pub fn clamp_around(targets: &mut [PoseTarget], c: &Vector3<f64>, reach: f64) {
    let c = *c;
    for t in targets {
        let d = t.position - c;
        let n = d.norm();
        if n > reach {
            t.position = c + d * (reach / n);
        }
    }
}

/// Unit vector from `p` to its closest point on the foot segment (toe to heel, `length` metres
/// along the foot's -x axis from the toe tip); `None` closer than 5 mm.
pub(super) fn towards_part(part: &Pose, length: f64, p: &Vector3<f64>) -> Option<Vector3<f64>> {
    let toe = part.translation.vector;
    let heel = toe - part.rotation * Vector3::x() * length;
    let axis = toe - heel;
    let s = ((p - heel).dot(&axis) / axis.norm_squared()).clamp(0.0, 1.0);
    let r = heel + axis * s - p;
    let d = r.norm();
    (d >= 0.005).then(|| r / d)
}

/// Distance from the gripper at `ee` (and, when `holding`, from the held shoe's centre and heel
/// opening) to the foot's toe-to-heel segment of the foot pose `foot`, metres: the distance the
/// speed bound near the foot is measured with (the body's brake and monitors, and the boundary's
/// speed guard, `tandem_ros::exec_node`).
pub fn dist_to_part(
    garment: &tandem_sim::GarmentGeometry,
    part: &Pose,
    ee: &Pose,
    holding: bool,
) -> f64 {
    let toe = part.translation.vector;
    let heel = toe - part.rotation * Vector3::x() * garment.length;
    let mut d = point_segment_distance(&ee.translation.vector, &toe, &heel);
    if holding {
        let s = garment.garment_for_ee(ee);
        d = d
            .min(point_segment_distance(
                &garment.heel_opening(&s),
                &toe,
                &heel,
            ))
            .min(point_segment_distance(&s.translation.vector, &toe, &heel));
    }
    d
}

/// Perceived distance to the foot beyond which nothing can touch the tool (the wrist sensor is
/// tared there), metres.
pub const FREE_DISTANCE: f64 = 0.15;
/// The same while holding the shoe (whose weight is estimated there): the shoe's length farther.
pub const HELD_FREE_DISTANCE: f64 = 0.40;

/// Speed of the yield (on top of the foot's own velocity) when the contact force rises, m/s.
pub const YIELD_SPEED: f64 = 0.15;
/// Acceleration bound of the yield, m/s^2 (a retreat from the person; the Panda allows 13).
pub const YIELD_ACCEL: f64 = 8.0;
/// Speed bound of the yield, m/s: below the speed monitor's trip (0.9 x 0.40 m/s near the foot),
/// so that a yield never crosses the near-foot speed bound (which limits the full speed).
pub const YIELD_V_MAX: f64 = 0.22;
/// Contact force (fraction of the force bound) from which a *rising* force makes the arm yield.
pub const YIELD_FORCE_FRACTION: f64 = 0.4;
/// Rate of rise of the contact force (N/s) that, above [`YIELD_FORCE_FRACTION`], makes the arm
/// yield: the foot pushes into the shoe at more than ~3 cm/s (k_contact = 600 N/m).
pub const YIELD_FORCE_RATE: f64 = 20.0;

/// Contact force (N, sensed) above which a tracked motion stops pushing into the contact.
pub const FORCE_SOFT: f64 = 8.0;
/// Admittance of a tracked motion in contact: yield velocity per newton above [`FORCE_SOFT`],
/// m/s per N.
pub const FORCE_ADMITTANCE: f64 = 0.02;
/// Contact moment (N m, sensed, about the tool point) above which a tracked motion stops turning
/// into it.
pub const MOMENT_SOFT: f64 = 0.5;
/// Angular admittance: yield angular velocity per N m above [`MOMENT_SOFT`], rad/s per N m.
pub const MOMENT_ADMITTANCE: f64 = 1.0;
/// Admittance of the yield ([`RobotBody::back_off`]): velocity along the sensed force, m/s per N.
pub const YIELD_ADMITTANCE: f64 = 0.015;

/// Power and force limiting of a tracked command (in the spirit of ISO/TS 15066): with the
/// sensed contact force `f` (N, base frame, the push of the person on the tool) above
/// [`FORCE_SOFT`], the command's velocity and acceleration lose their component into the contact
/// (along −f), and along f the arm is servoed (gain 30 /s, at most 10 m/s²) to an admittance
/// velocity of [`FORCE_ADMITTANCE`] per newton above it, at most [`YIELD_V_MAX`]: the arm gives way
/// instead of pressing harder, at a bounded speed. The sensed moment `moment` (N m) does the same
/// for the orientation above [`MOMENT_SOFT`] ([`MOMENT_ADMITTANCE`], at most 1 rad/s). Below them
/// the command is unchanged; `velocity` and `omega` are the end effector's.
pub fn limit_contact_force(
    mut cmd: tandem_control::CartesianCommand,
    f: &Vector3<f64>,
    moment: &Vector3<f64>,
    velocity: &Vector3<f64>,
    omega: &Vector3<f64>,
) -> tandem_control::CartesianCommand {
    struct Yield {
        soft: f64,
        admittance: f64,
        v_max: f64,
        a_max: f64,
    }
    fn give_way(
        v: &mut Vector3<f64>,
        a: &mut Vector3<f64>,
        w: &Vector3<f64>,
        now: &Vector3<f64>,
        y: &Yield,
    ) {
        let m = w.norm();
        if m <= y.soft || !m.is_finite() {
            return;
        }
        let n = w / m;
        let into = v.dot(&n);
        if into < 0.0 {
            *v -= n * into;
        }
        let into = a.dot(&n);
        if into < 0.0 {
            *a -= n * into;
        }
        let v_yield = (y.admittance * (m - y.soft)).min(y.v_max);
        *v += n * v_yield;
        *a += n * (30.0 * (v_yield - now.dot(&n))).clamp(-y.a_max, y.a_max);
    }
    let lin = Yield {
        soft: FORCE_SOFT,
        admittance: FORCE_ADMITTANCE,
        v_max: YIELD_V_MAX,
        a_max: 10.0,
    };
    give_way(
        &mut cmd.twist.linear,
        &mut cmd.accel.linear,
        f,
        velocity,
        &lin,
    );
    let ang = Yield {
        soft: MOMENT_SOFT,
        admittance: MOMENT_ADMITTANCE,
        v_max: 1.0,
        a_max: 20.0,
    };
    give_way(
        &mut cmd.twist.angular,
        &mut cmd.accel.angular,
        moment,
        omega,
        &ang,
    );
    cmd
}

/// A held shoe pressing harder than this fraction of the force bound is released.
pub const RELEASE_FORCE_FRACTION: f64 = 0.85;

/// Joint damping of the emergency brake, N m s / rad (clipped per joint around the gravity
/// torque at the torque limits).
pub const BRAKE_DAMPING: f64 = 30.0;
/// Gain of the Cartesian brake (deceleration per unit speed), 1/s.
pub const BRAKE_CARTESIAN_GAIN: f64 = 40.0;
/// Largest deceleration of the Cartesian brake, m/s².
pub const BRAKE_CARTESIAN_ACCEL: f64 = 10.0;
/// The brake also engages when a joint exceeds this fraction of its velocity limit.
pub const BRAKE_JOINT_SPEED: f64 = 0.8;
/// The engaged brake is released when the speed has come down to this fraction of the bound that
/// engaged it.
pub const BRAKE_RELEASE: f64 = 0.6;
/// The brake stays engaged at least this long (s), so that it and the OSC do not take turns.
pub const BRAKE_MIN_ENGAGED: f64 = 0.05;
/// The foot frame must move this far (metres) before the targets are recomputed.
pub const RETARGET_SHIFT: f64 = 0.005;
/// ... and turn this far (radians) before the precisions (hence the LQT gains) are recomputed.
pub const RETARGET_TURN: f64 = 0.1;
/// Hold time after a monitor trip, seconds.
pub const STOP_HOLD: f64 = 0.3;

/// The limiter's bounds used by the executive: near the foot (d <= 0.25 m) at most 0.33 m/s, far
/// (d >= 0.55 m) 0.5 m/s, so that the monitor (trips at 0.36 m/s within 0.2 m) and the safety bound
/// (0.40 m/s) are not reached by a tracked motion, even when the foot comes towards the arm.
pub fn limiter_config(dt: f64) -> LimiterConfig {
    LimiterConfig {
        v_max_far: 0.5,
        v_max_near: 0.33,
        a_max_far: 4.0,
        a_max_near: 3.0,
        d_near: 0.25,
        d_far: 0.55,
        dt,
        ..LimiterConfig::default()
    }
}

/// The monitor bounds used by the executive (see [`MonitorConfig`]): speed bound 0.40 m/s within
/// 0.20 m of the foot, force bound 30 N.
pub fn monitor_config() -> MonitorConfig {
    MonitorConfig {
        ee_speed_bound: 0.40,
        force_bound: 30.0,
        ..MonitorConfig::default()
    }
}

impl RobotBody<'_> {
    /// Whether the held shoe presses on the foot so that the arm, holding still (stopped or
    /// waiting), must yield: the measured force is above `force_trip_fraction` of the bound, or
    /// above [`YIELD_FORCE_FRACTION`] of it and rising faster than [`YIELD_FORCE_RATE`] (the user
    /// moves the foot into the still shoe: yielding early keeps the force under the bound although
    /// the foot may move at 0.4 m/s). During a motion the force monitor of [`Monitors`] applies.
    pub(super) fn must_yield(&self, obs: &Observation) -> Option<f64> {
        let c = &self.monitors.cfg;
        let f = self.low.contact();
        let trip = f > c.force_trip_fraction * c.force_bound
            || (f > YIELD_FORCE_FRACTION * c.force_bound && self.force_rate > YIELD_FORCE_RATE);
        (obs.holding && trip).then_some(YIELD_FORCE_FRACTION * c.force_bound)
    }

    /// The emergency brake (1 kHz safety layer under the limiter), given the observation the
    /// next command was computed from: joint-damping torques while it is engaged, else `None`.
    ///
    /// It engages when the arm moves faster than the monitor's trip speed near the foot (or than
    /// 0.6 m/s anywhere) - which a limited command cannot cause, but a stretched or near-singular
    /// arm can - or when a joint exceeds [`BRAKE_JOINT_SPEED`] of its velocity limit (a
    /// near-singular wrist spinning up while the end effector barely turns: at the limit the motor
    /// clamps the joint speed, the operational-space model no longer holds and the end effector
    /// goes where the command does not say). It is latched with hysteresis and released below
    /// [`BRAKE_RELEASE`] of what engaged it, and not before [`BRAKE_MIN_ENGAGED`]: a brake released
    /// at once would alternate with the tracker tick by tick and hold the speed at the bound
    /// instead of bringing it down. While engaged its torques replace every command, yields
    /// included (they resume after it). Per
    /// joint, the damping torque is clipped around the gravity torque at the torque limits (never
    /// the gravity compensation itself: a clipped shoulder would let the arm fall).
    pub(super) fn brake(&mut self, pre: &Observation) -> Option<Vector7> {
        let v = pre.ee_vel.norm();
        let near = self.perceived_dist(pre) < self.monitors.cfg.near_radius + 0.05;
        let v_trip = self.monitors.cfg.trip_fraction * self.monitors.cfg.ee_speed_bound;
        let dq = pre.arm.dq;
        let lim = self.low.robot().limits;
        let joint_ratio = (0..self.low.robot().dof())
            .map(|i| dq[i].abs() / lim.dq_max[i])
            .fold(0.0, f64::max);
        let engage = (near && v > v_trip) || v > 0.6 || joint_ratio > BRAKE_JOINT_SPEED;
        // Released on speed and only after BRAKE_MIN_ENGAGED: released as soon as the speed fell,
        // the brake and the OSC took turns every 20-40 ms on Baxter's stretched arm (joint speeds
        // swinging by ±1 rad/s), and the end effector peaked at 0.46 m/s near the foot.
        let release = (v < BRAKE_RELEASE * v_trip || (!near && v < BRAKE_RELEASE * 0.6))
            && joint_ratio < BRAKE_RELEASE * BRAKE_JOINT_SPEED
            && pre.t - self.brake_engaged_at >= BRAKE_MIN_ENGAGED;
        if engage && !self.braking {
            self.brake_engaged_at = pre.t;
        }
        self.braking = engage || (self.braking && !release);
        if !self.braking {
            return None;
        }
        self.brakes += 1;
        // Decelerate the end effector itself (operational space, on the model with the
        // observer's compensation), so that its speed falls monotonically: damping every joint
        // slows them unequally and, on a stretched arm, let the end-effector speed rise by 15 %
        // before it fell (measured); and it let an arm whose gravity model is off sag. A joint
        // spinning up (a near-singular wrist) is damped on top, that joint alone.
        let mut a = -pre.ee_vel * BRAKE_CARTESIAN_GAIN;
        if a.norm() > BRAKE_CARTESIAN_ACCEL {
            a *= BRAKE_CARTESIAN_ACCEL / a.norm();
        }
        let mut w = -pre.ee_omega * BRAKE_CARTESIAN_GAIN;
        if w.norm() > 4.0 * BRAKE_CARTESIAN_ACCEL {
            w *= 4.0 * BRAKE_CARTESIAN_ACCEL / w.norm();
        }
        let cmd = tandem_control::CartesianCommand {
            pose: pre.ee_pose,
            twist: Twist::default(),
            accel: Twist::new(a, w),
        };
        let mut tau = self.low.torque(&pre.arm, &cmd);
        for i in 0..self.low.robot().dof() {
            if dq[i].abs() > BRAKE_RELEASE * BRAKE_JOINT_SPEED * lim.dq_max[i] {
                let t = tau[i] - BRAKE_DAMPING * dq[i];
                tau[i] = t.clamp(-lim.tau_max[i], lim.tau_max[i]);
            }
        }
        Some(tau)
    }
}
