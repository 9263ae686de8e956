//! Small geometric helpers shared by the world and the teacher: poses, task frames {A, b},
//! point-to-segment distances and quaternion maps.
//!
//! Conventions: world frame = robot base frame, x forward (towards the user), y left, z up;
//! metres and radians throughout.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid pose in the world frame (metres; orientation as a unit quaternion): the controller's
/// pose type, nalgebra's `Isometry3<f64>`; `pose(p, q)` builds one.
pub use tandem_control::{Pose, pose_at as pose, pose_is_finite};

/// A task frame as used by task-parameterized models (Calinon 2016, eq. 1): a point `y` seen from
/// the frame is `A^-1 (y - b)`. Here `A` is a rotation matrix (orthonormal, det = +1), `b` the origin
/// in metres, and `q` the same rotation as a unit quaternion (for the orientation part, `q^-1 * q_y`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FramePose {
    /// Rotation matrix A of the frame (columns = the frame's axes in world coordinates).
    pub a: Matrix3<f64>,
    /// Origin b of the frame, world coordinates, metres.
    pub b: Vector3<f64>,
    /// The frame's orientation as a unit quaternion (the same rotation as `a`).
    pub q: UnitQuaternion<f64>,
}

impl FramePose {
    /// The frame {A, b, q} of a pose.
    pub fn from_pose(p: &Pose) -> FramePose {
        FramePose {
            a: p.rotation.to_rotation_matrix().into_inner(),
            b: p.translation.vector,
            q: p.rotation,
        }
    }

    /// The pose of this frame.
    pub fn to_pose(&self) -> Pose {
        pose(self.b, self.q)
    }
}

/// Distance (metres) from point `p` to the segment `[a, b]`.
pub fn point_segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 1e-12 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).norm()
}

/// The rotation angle (radians, in [0, pi]) between two orientations, q and -q being the same.
pub fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let d = a.coords.dot(&b.coords).abs().min(1.0);
    2.0 * d.acos()
}

/// Exponential map at `q`: `q * exp(w)` for a rotation vector `w` (radians) expressed in q's frame.
pub fn perturb_local(q: &UnitQuaternion<f64>, w: &Vector3<f64>) -> UnitQuaternion<f64> {
    q * UnitQuaternion::from_scaled_axis(*w)
}

/// Rotation about z by `yaw`, then y by `pitch`, then x by `roll` (intrinsic z-y-x), radians.
pub fn ypr(yaw: f64, pitch: f64, roll: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distance_cases() {
        let a = Vector3::zeros();
        let b = Vector3::new(1.0, 0.0, 0.0);
        assert!((point_segment_distance(&Vector3::new(0.5, 2.0, 0.0), &a, &b) - 2.0).abs() < 1e-12);
        assert!(
            (point_segment_distance(&Vector3::new(-3.0, 4.0, 0.0), &a, &b) - 5.0).abs() < 1e-12
        );
        assert!((point_segment_distance(&Vector3::new(2.0, 0.0, 0.0), &a, &a) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn frame_round_trip_and_angle() {
        let q = ypr(0.3, -0.2, 0.1);
        let p = pose(Vector3::new(0.1, 0.2, 0.3), q);
        let f = FramePose::from_pose(&p);
        assert!((f.a - q.to_rotation_matrix().into_inner()).norm() < 1e-12);
        let back = f.to_pose();
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-12);
        assert!(angle_between(&back.rotation, &q) < 1e-7);
        let q2 = perturb_local(&q, &Vector3::new(0.0, 0.0, 0.25));
        assert!((angle_between(&q, &q2) - 0.25).abs() < 1e-9);
        let neg = UnitQuaternion::new_unchecked(-q.into_inner());
        assert!(angle_between(&q, &neg) < 1e-7);
    }
}
