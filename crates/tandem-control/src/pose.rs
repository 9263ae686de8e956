//! Poses, twists and the unit-quaternion maps used for orientation control.
//!
//! Orientation tangent vectors in this crate are rotation vectors (angle × axis, radians, world
//! frame): the log map at base q_b is log_{q_b}(q) = rotvec(q q_b^-1), the exp map is
//! exp_{q_b}(e) = exp(e) q_b. This is twice the quaternion logarithm of Calinon's S³ tangent space
//! (which uses the half angle): a covariance given in that half-angle convention must be multiplied
//! by 4 (a precision divided by 4) before it is used here; tandem-motion's S³ maps use the same
//! rotation-vector convention as this crate (no conversion). The q / −q ambiguity is resolved by
//! always taking the shorter rotation (angle in [0, π]).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// A Cartesian pose: position (metres, world frame) and orientation (unit quaternion, world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position in metres.
    pub position: Vector3<f64>,
    /// Orientation.
    pub orientation: UnitQuaternion<f64>,
}

impl Pose {
    /// A pose from a position and an orientation.
    pub fn new(position: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Self {
        Self {
            position,
            orientation,
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position.iter().all(|v| v.is_finite())
            && self.orientation.coords.iter().all(|v| v.is_finite())
    }
}

impl Default for Pose {
    fn default() -> Self {
        Self {
            position: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
        }
    }
}

/// A twist (linear m/s and angular rad/s, world frame) or, in a command, a Cartesian acceleration
/// (linear m/s² and angular rad/s²).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Linear part.
    pub linear: Vector3<f64>,
    /// Angular part.
    pub angular: Vector3<f64>,
}

impl Twist {
    /// A twist from its linear and angular parts.
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.linear
            .iter()
            .chain(self.angular.iter())
            .all(|v| v.is_finite())
    }
}

/// Rotation vector (angle × axis, angle in [0, π]) of a unit quaternion: 2 log(q), with q and −q
/// identified (the shorter rotation is taken). Accurate near the identity (series expansion).
pub fn rotvec_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let c = q.as_ref().coords; // (i, j, k, w)
    let (mut w, mut v) = (c[3], Vector3::new(c[0], c[1], c[2]));
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let s = v.norm();
    if s < 1e-9 {
        // 2 atan2(s, w) / s ≈ 2 / w (1 − s² / (3 w²))
        return v * (2.0 / w) * (1.0 - s * s / (3.0 * w * w));
    }
    v * (2.0 * s.atan2(w) / s)
}

/// Unit quaternion of a rotation vector e (angle |e|, axis e / |e|): exp(e / 2).
pub fn rotvec_exp(e: &Vector3<f64>) -> UnitQuaternion<f64> {
    let theta = e.norm();
    let (w, k) = if theta < 1e-6 {
        (1.0 - theta * theta / 8.0, 0.5 - theta * theta / 48.0)
    } else {
        ((0.5 * theta).cos(), (0.5 * theta).sin() / theta)
    };
    UnitQuaternion::new_normalize(Quaternion::new(w, k * e[0], k * e[1], k * e[2]))
}

/// Log map of S³ at base `base` (world-frame rotation vector): rotvec(q base⁻¹).
pub fn log_map(base: &UnitQuaternion<f64>, q: &UnitQuaternion<f64>) -> Vector3<f64> {
    rotvec_log(&(q * base.inverse()))
}

/// Exp map of S³ at base `base`: exp(e) base.
pub fn exp_map(base: &UnitQuaternion<f64>, e: &Vector3<f64>) -> UnitQuaternion<f64> {
    rotvec_exp(e) * base
}

/// Orientation error of `current` with respect to `target` as a world-frame rotation vector:
/// the rotation that brings `current` to `target` (log_{current}(target)).
pub fn orientation_error(
    target: &UnitQuaternion<f64>,
    current: &UnitQuaternion<f64>,
) -> Vector3<f64> {
    log_map(current, target)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_exp_round_trip_and_sign_ambiguity() {
        for &(x, y, z) in &[
            (0.1, -0.2, 0.3),
            (1.0, 2.0, -0.5),
            (1e-12, 0.0, 0.0),
            (0.0, 3.1, 0.0),
        ] {
            let e = Vector3::new(x, y, z);
            let q = rotvec_exp(&e);
            let back = rotvec_log(&q);
            assert!((back - e).norm() < 1e-10, "{e} {back}");
            let neg = UnitQuaternion::new_unchecked(-q.into_inner());
            assert!((rotvec_log(&neg) - e).norm() < 1e-10);
            // Agrees with nalgebra's scaled axis.
            assert!((q.scaled_axis() - e).norm() < 1e-9);
        }
        let base = rotvec_exp(&Vector3::new(0.3, 0.1, -0.7));
        let e = Vector3::new(0.2, -0.4, 0.1);
        assert!((log_map(&base, &exp_map(&base, &e)) - e).norm() < 1e-12);
    }

    #[test]
    fn orientation_error_rotates_current_onto_target() {
        let cur = rotvec_exp(&Vector3::new(0.5, 0.2, 0.0));
        let tgt = rotvec_exp(&Vector3::new(-0.1, 0.9, 0.4));
        let e = orientation_error(&tgt, &cur);
        assert!(rotvec_exp(&e).angle_to(&(tgt * cur.inverse())) < 1e-12);
        assert!((rotvec_exp(&e) * cur).angle_to(&tgt) < 1e-12);
    }
}
