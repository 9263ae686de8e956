//! Robustness to model error: a generalized-momentum disturbance observer and a payload estimate.
//!
//! **Disturbance observer** (De Luca & Mattone, "Sensorless robot collision detection and hybrid
//! force/motion control", ICRA 2005; De Luca, Albu-Schäffer, Haddadin, Hirzinger, "Collision
//! detection and safe reaction with the DLR-III lightweight manipulator arm", IROS 2006; the same
//! residual is what Franka's controller reports as its external torque estimate). With the
//! generalized momentum p = M(q) q̇ of the controller's model, its rate is ṗ = τ + Cᵀ q̇ − g + τ_d,
//! where τ_d gathers everything the model misses: contact, payload, friction, torque-sensor bias,
//! mass and inertia errors. The residual
//!
//! r(t) = K_O ( p(t) − p(0) − ∫₀ᵗ (τ + Cᵀ q̇ − g + r) ds )
//!
//! obeys ṙ = K_O (τ_d − r): a first-order low-pass of τ_d with bandwidth K_O, computed from joint
//! positions, velocities and the *measured* joint torques only (no acceleration). Cᵀ q̇ is taken
//! as Ṁ q̇ − C q̇ (since Ṁ = C + Cᵀ), with Ṁ from the change of M over one tick.
//!
//! The compensation the controller adds ([`DisturbanceObserver::compensation`]) is −(r − Jᵀ f̂_c),
//! the observed disturbance *less* the contact wrench measured by the wrist force/torque sensor:
//! model error, friction and bias are cancelled, the contact is left to act (the arm stays
//! compliant to the person), and the contact-force monitors read the sensor.
//!
//! **Payload** ([`estimate_payload`]): a held object's mass and centre of mass from a static wrist
//! force/torque reading, f = m g and τ = c × f (the minimum-norm c, i.e. its part across gravity).

use nalgebra::Vector3;

use crate::robot::{Jacobian, Kinematics, MAX_DOF, MassMatrix, Vector7};

/// The generalized-momentum observer (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceObserver {
    /// Bandwidth K_O, 1/s.
    pub gain: f64,
    /// Each joint's compensation is bounded by this fraction of its torque limit.
    pub max_fraction: f64,
    p0: Vector7,
    integral: Vector7,
    r: Vector7,
    prev_mass: Option<MassMatrix>,
}

impl DisturbanceObserver {
    /// An observer with bandwidth `gain` (1/s), compensation bounded by `max_fraction` of the
    /// torque limits.
    pub fn new(gain: f64, max_fraction: f64) -> Self {
        Self {
            gain,
            max_fraction,
            p0: Vector7::zeros(),
            integral: Vector7::zeros(),
            r: Vector7::zeros(),
            prev_mass: None,
        }
    }

    /// Forgets everything (the next update starts a new integral).
    pub fn reset(&mut self) {
        self.prev_mass = None;
        self.r = Vector7::zeros();
        self.integral = Vector7::zeros();
    }

    /// The residual r: the estimate of τ_d (Nm).
    pub fn residual(&self) -> &Vector7 {
        &self.r
    }

    /// One update at the joint velocity `dq` with the model `kin` evaluated at the current state,
    /// given the measured joint torque `tau` applied over the last tick of `dt` seconds.
    /// Non-finite inputs reset the observer instead of poisoning it.
    pub fn update(&mut self, kin: &Kinematics, dq: &Vector7, tau: &Vector7, dt: f64) {
        let ok = dq.iter().chain(tau.iter()).all(|v| v.is_finite())
            && kin.mass.iter().all(|v| v.is_finite());
        if !ok {
            self.reset();
            return;
        }
        let p = kin.mass * dq;
        let Some(prev) = self.prev_mass else {
            self.p0 = p;
            self.integral = Vector7::zeros();
            self.r = Vector7::zeros();
            self.prev_mass = Some(kin.mass);
            return;
        };
        if dt <= 0.0 {
            self.prev_mass = Some(kin.mass);
            return;
        }
        // β = Cᵀ q̇ − g = Ṁ q̇ − (C q̇ + g).
        let m_dot_v = (kin.mass - prev) * dq / dt;
        let beta = m_dot_v - kin.nle;
        self.integral += (tau + beta + self.r) * dt;
        self.r = (p - self.p0 - self.integral) * self.gain;
        for i in kin.dof..MAX_DOF {
            self.r[i] = 0.0;
        }
        self.prev_mass = Some(kin.mass);
    }

    /// Holds the residual where it is for this tick (anti-windup): while a joint is stopped by its
    /// position or velocity limit, or the torque command saturated, the arm does not move as the
    /// model says for reasons the compensation cannot help with, and integrating them would wind
    /// the residual up (seen: a saturated compensation that drove the arm at 1.2 m/s). The
    /// integral is re-anchored so that the observer resumes from the held residual.
    pub fn hold(&mut self, kin: &Kinematics, dq: &Vector7) {
        if !(dq.iter().all(|v| v.is_finite()) && kin.mass.iter().all(|v| v.is_finite())) {
            self.reset();
            return;
        }
        if self.prev_mass.is_none() || self.gain <= 0.0 {
            self.update(kin, dq, &Vector7::zeros(), 0.0);
            return;
        }
        let p = kin.mass * dq;
        self.integral = p - self.p0 - self.r / self.gain;
        self.prev_mass = Some(kin.mass);
    }

    /// The compensating torque −(r − Jᵀ f̂_c), with `contact` the sensed contact wrench at the tool
    /// (force N and moment N m, base frame), bounded per joint by `max_fraction` of `tau_max`.
    pub fn compensation(
        &self,
        jacobian: &Jacobian,
        contact_force: &Vector3<f64>,
        contact_moment: &Vector3<f64>,
        tau_max: &Vector7,
    ) -> Vector7 {
        let w = nalgebra::Vector6::new(
            contact_force.x,
            contact_force.y,
            contact_force.z,
            contact_moment.x,
            contact_moment.y,
            contact_moment.z,
        );
        let mut c = -(self.r - jacobian.transpose() * w);
        for i in 0..MAX_DOF {
            let b = self.max_fraction * tau_max[i];
            c[i] = c[i].clamp(-b, b);
        }
        c
    }
}

/// A payload's mass (kg) and centre of mass (metres, the minimum-norm lever: its part across
/// gravity) from a static wrist reading: `force` and `moment` of the payload on the sensor, both in
/// the base frame, about the tool point, with gravity `g` (m/s², base frame). `None` if the reading
/// is not a downward pull of at least 50 g.
pub fn estimate_payload(
    force: &Vector3<f64>,
    moment: &Vector3<f64>,
    g: &Vector3<f64>,
) -> Option<(f64, Vector3<f64>)> {
    let gn = g.norm();
    if gn <= 0.0 {
        return None;
    }
    let m = force.dot(g) / (gn * gn);
    if !(m.is_finite() && m >= 0.05) {
        return None;
    }
    let f2 = force.norm_squared();
    // τ = c × f  ⇒  the c ⊥ f solving it is (f × τ) / |f|².
    let c = force.cross(moment) / f2;
    Some((m, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_from_a_static_reading() {
        let g = Vector3::new(0.0, 0.0, -9.81);
        let m = 0.6;
        let c = Vector3::new(0.05, -0.02, 0.0);
        let f = g * m;
        let tau = c.cross(&f);
        let (m_hat, c_hat) = estimate_payload(&f, &tau, &g).unwrap();
        assert!((m_hat - m).abs() < 1e-12);
        assert!((c_hat - c).norm() < 1e-12, "{c_hat}");
        assert!(estimate_payload(&Vector3::zeros(), &Vector3::zeros(), &g).is_none());
        assert!(
            estimate_payload(&(-f), &tau, &g).is_none(),
            "an upward pull is no payload"
        );
    }
}
