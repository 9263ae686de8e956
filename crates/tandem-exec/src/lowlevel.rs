//! The robot's low level as a real arm's software runs it: the controller's *nominal* model of
//! the arm, operational-space control (`tandem-control`'s [`Osc`], full Λ, dynamically consistent
//! null space, Coriolis and gravity compensation), a generalized-momentum disturbance observer
//! that cancels model error, friction and sensor bias ([`DisturbanceObserver`]), the payload
//! estimated from the wrist force/torque sensor after a grasp, and the contact wrench sensed by
//! that sensor, tared while nothing touches the tool.
//!
//! Inputs are only what a robot's sensors give (joint encoders, the wrist force/torque sensor, the
//! gripper's state) and the torques it sent; the plant of the simulation is never read.

use nalgebra::Vector3;
use tandem_control::{
    ArmModel, ArmState, CartesianCommand, DisturbanceObserver, Kinematics, Osc, OscGains, Robot,
    TaskInertia, Vector7, estimate_payload,
};
use tandem_sim::world::Observation;

/// Bandwidth of the disturbance observer, 1/s.
pub const OBSERVER_GAIN: f64 = 40.0;
/// The observer's compensation is bounded per joint by this fraction of the torque limit.
pub const OBSERVER_MAX_FRACTION: f64 = 0.3;
/// Time constant of the payload and tare filters, seconds.
pub const SENSOR_FILTER_TAU: f64 = 0.05;

/// The low level (see the module doc).
#[derive(Debug, Clone)]
pub struct LowLevel {
    model: ArmModel,
    osc: Osc,
    observer: DisturbanceObserver,
    kin: Kinematics,
    dt: f64,
    tare: Vector3<f64>,
    tare_moment: Vector3<f64>,
    payload: Option<(f64, Vector3<f64>)>,
    contact_force: Vector3<f64>,
    contact_moment: Vector3<f64>,
    compensation: Vector7,
    sent: Vector7,
    prior: Option<(f64, Vector3<f64>)>,
    saturated: bool,
}

impl LowLevel {
    /// The low level of `robot` (the nominal model), ticking every `dt` seconds, at rest in `obs`.
    pub fn new(
        robot: Robot,
        dt: f64,
        obs: &Observation,
    ) -> Result<Self, tandem_control::ControlError> {
        let osc = Osc::new(
            OscGains::acceleration_only(),
            TaskInertia::Operational,
            robot.home,
        )?;
        let mut model = ArmModel::new(robot);
        let kin = model.kinematics(&obs.arm.q, &obs.arm.dq);
        Ok(Self {
            model,
            osc,
            observer: DisturbanceObserver::new(OBSERVER_GAIN, OBSERVER_MAX_FRACTION),
            kin,
            dt,
            tare: Vector3::zeros(),
            tare_moment: Vector3::zeros(),
            payload: None,
            contact_force: Vector3::zeros(),
            contact_moment: Vector3::zeros(),
            compensation: Vector7::zeros(),
            sent: kin.gravity,
            prior: None,
            saturated: false,
        })
    }

    /// The nominal model.
    pub fn robot(&self) -> &Robot {
        &self.model.robot
    }

    /// The model at the last sensed state.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The payload assumed for a held object until the wrist sensor has estimated it (the task's
    /// nominal object: mass kg, centre of mass in the tool frame): a grasp near the person (where
    /// a contact cannot be told from a weight) would otherwise read the weight as a contact.
    pub fn set_payload_prior(&mut self, prior: Option<(f64, Vector3<f64>)>) {
        self.prior = prior;
    }

    /// The estimated payload (mass kg, centre of mass in the tool frame), if one is held.
    pub fn payload(&self) -> Option<(f64, Vector3<f64>)> {
        self.payload
    }

    /// The sensed contact force (N, base frame): the tared wrist reading less the payload.
    pub fn contact_force(&self) -> Vector3<f64> {
        self.contact_force
    }

    /// The sensed contact moment about the tool point (N m, base frame).
    pub fn contact_moment(&self) -> Vector3<f64> {
        self.contact_moment
    }

    /// Its magnitude, N: what the force monitors check.
    pub fn contact(&self) -> f64 {
        self.contact_force.norm()
    }

    /// The observer's compensating torque of the last tick (N m).
    pub fn compensation(&self) -> &Vector7 {
        &self.compensation
    }

    /// Takes in the sensors of one tick: the model at the new state, the observer (with the
    /// measured joint torques of the tick), the tare of the wrist sensor (free and slow: not
    /// holding, moving slower than 3 cm/s, farther than `free_distance`... i.e. `free` is true
    /// when nothing can touch the tool), the payload (holding, slow and free) and the contact.
    pub fn sense(&mut self, obs: &Observation, free: bool) {
        let st = obs.arm;
        self.kin = self.model.kinematics(&st.q, &st.dq);
        // The observer takes the torque that was commanded, not the joint-torque sensors' reading:
        // a sensor's bias would enter the loop through the compensation and push the arm by it
        // (measured here: a 0.3 N m wrist bias turned the gripper 50 degrees off the shoe's
        // handle); a commanded torque's delay (1-2 ms) is a disturbance like any other.
        let lim = &self.model.robot.limits;
        let at_limit = (0..self.kin.dof)
            .any(|i| st.q[i] <= lim.q_min[i] + 0.01 || st.q[i] >= lim.q_max[i] - 0.01);
        if at_limit || self.saturated {
            self.observer.hold(&self.kin, &st.dq);
        } else {
            self.observer.update(&self.kin, &st.dq, &self.sent, self.dt);
        }
        let a = (self.dt / SENSOR_FILTER_TAU).min(1.0);
        let slow = obs.ee_vel.norm() < 0.03;
        if !(obs
            .wrist_force
            .iter()
            .chain(obs.wrist_moment.iter())
            .all(|v| v.is_finite()))
        {
            return;
        }
        if !obs.holding {
            if self.payload.take().is_some() {
                self.model.set_payload(None);
            }
            if free && slow {
                self.tare += (obs.wrist_force - self.tare) * a;
                self.tare_moment += (obs.wrist_moment - self.tare_moment) * a;
            }
        }
        let r = obs.ee_pose.rotation;
        let f = r * (obs.wrist_force - self.tare);
        let m = r * (obs.wrist_moment - self.tare_moment);
        let g = self.model.robot.chain.gravity;
        if obs.holding
            && free
            && slow
            && let Some((mass, c_world)) = estimate_payload(&f, &m, &g)
        {
            let c_tool = r.inverse() * c_world;
            let next = match self.payload {
                Some((m0, c0)) => (m0 + (mass - m0) * a, c0 + (c_tool - c0) * a),
                None => (mass, c_tool),
            };
            let changed = self
                .model
                .payload()
                .is_none_or(|(m0, _)| (m0 - next.0).abs() > 0.01);
            self.payload = Some(next);
            if changed {
                self.model.set_payload(Some(next));
            }
        }
        if obs.holding
            && self.payload.is_none()
            && let Some(p) = self.prior
        {
            self.payload = Some(p);
            self.model.set_payload(Some(p));
        }
        let (mut fc, mut mc) = (f, m);
        if let Some((mass, c_tool)) = self.payload {
            let w = g * mass;
            fc -= w;
            mc -= (r * c_tool).cross(&w);
        }
        self.contact_force = fc;
        self.contact_moment = mc;
        self.compensation = self.observer.compensation(
            &self.kin.jacobian,
            &self.contact_force,
            &self.contact_moment,
            &self.model.robot.limits.tau_max,
        );
    }

    /// Records the joint torque sent to the arm this tick (the observer's input), and whether it
    /// was at a torque limit (then the observer holds: anti-windup).
    pub fn sent(&mut self, tau: &Vector7) {
        self.sent = *tau;
        let lim = &self.model.robot.limits.tau_max;
        self.saturated = (0..self.kin.dof).any(|i| tau[i].abs() >= 0.999 * lim[i]);
    }

    /// The joint torques realising the Cartesian command at the sensed state.
    pub fn torque(&self, state: &ArmState, cmd: &CartesianCommand) -> Vector7 {
        self.osc
            .torque(
                &self.model.robot.limits,
                &self.kin,
                state,
                cmd,
                &self.compensation,
            )
            .tau
    }
}
