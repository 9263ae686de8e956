//! Poses, twists and the unit-quaternion maps used for orientation control.
//!
//! Orientation tangent vectors in this crate are rotation vectors (angle × axis, radians, world
//! frame): the log map at base q_b is log_{q_b}(q) = rotvec(q q_b^-1), the exp map is
//! exp_{q_b}(e) = exp(e) q_b. This is twice the quaternion logarithm of Calinon's S³ tangent space
//! (which uses the half angle): a covariance given in that half-angle convention must be multiplied
//! by 4 (a precision divided by 4) before it is used here; tandem-motion's S³ maps use the same
//! rotation-vector convention as this crate (no conversion). The q / −q ambiguity is resolved by
//! always taking the shorter rotation (angle in [0, π]).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A Cartesian pose (world frame): nalgebra's rigid transform, `translation.vector` the position in
/// metres and `rotation` the orientation. The same type as `tandem_sim::Pose`, so that the
/// simulation, the executive and the controller exchange poses without conversion.
pub type Pose = Isometry3<f64>;

/// The pose at `position` with `orientation`.
pub fn pose_at(position: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Pose {
    Isometry3::from_parts(Translation3::from(position), orientation)
}

/// Whether every component of a pose is finite.
pub fn pose_is_finite(p: &Pose) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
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

pub use tandem_motion::quaternion::{exp_identity, exp_map, log_identity, log_map};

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
            let q = exp_identity(&e);
            let back = log_identity(&q);
            assert!((back - e).norm() < 1e-10, "{e} {back}");
            let neg = UnitQuaternion::new_unchecked(-q.into_inner());
            assert!((log_identity(&neg) - e).norm() < 1e-10);
            // Agrees with nalgebra's scaled axis.
            assert!((q.scaled_axis() - e).norm() < 1e-9);
        }
        let base = exp_identity(&Vector3::new(0.3, 0.1, -0.7));
        let e = Vector3::new(0.2, -0.4, 0.1);
        assert!((log_map(&base, &exp_map(&base, &e)) - e).norm() < 1e-12);
    }

    #[test]
    fn orientation_error_rotates_current_onto_target() {
        let cur = exp_identity(&Vector3::new(0.5, 0.2, 0.0));
        let tgt = exp_identity(&Vector3::new(-0.1, 0.9, 0.4));
        let e = orientation_error(&tgt, &cur);
        assert!(exp_identity(&e).angle_to(&(tgt * cur.inverse())) < 1e-12);
        assert!((exp_identity(&e) * cur).angle_to(&tgt) < 1e-12);
    }
}
