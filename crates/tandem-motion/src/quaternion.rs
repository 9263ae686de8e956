//! Unit quaternions on the sphere S³: logarithmic and exponential maps at a base point, hemisphere
//! alignment (q and −q are the same rotation), weighted means in the tangent space, frame rotation.
//!
//! Convention (stated once, used everywhere): quaternions are stored scalar first, `[w, x, y, z]`.
//! The tangent space at a base `p` is ℝ³ in *world* coordinates (left perturbation):
//! `q = Exp(u) ⊗ p`, `u = Log_p(q) = Log(q ⊗ p⁻¹)`, where `Log` returns the rotation vector
//! (angle × axis, radians, |u| ≤ π) of the shortest rotation. With this convention a frame rotation
//! `Q` maps `Exp(u) ⊗ p` to `Exp(R(Q) u) ⊗ (Q ⊗ p)`: tangent covariances transform as `R Σ Rᵀ`,
//! exactly like positions (see Calinon 2016 §4 and Zeestraten et al., "An approach for imitation
//! learning on Riemannian manifolds", RA-L 2017, for the Riemannian view).

use crate::error::{MotionError, Result};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Builds a unit quaternion from `[w, x, y, z]`, normalising it. Fails on non-finite or
/// (near-)zero input.
pub fn quat_from_wxyz(v: &[f64]) -> Result<UnitQuaternion<f64>> {
    if v.len() != 4 {
        return Err(MotionError::DimensionMismatch {
            what: "quaternion [w, x, y, z]".into(),
            expected: 4,
            found: v.len(),
        });
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(MotionError::NonFiniteParameter {
            what: "quaternion".into(),
        });
    }
    let q = Quaternion::new(v[0], v[1], v[2], v[3]);
    let n = q.norm();
    if n < 1e-9 {
        return Err(MotionError::InvalidArgument(
            "quaternion of (near) zero norm".into(),
        ));
    }
    Ok(UnitQuaternion::new_unchecked(q / n))
}

/// The `[w, x, y, z]` components of a unit quaternion.
pub fn quat_to_wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Returns `q` or `−q`, whichever lies in the same hemisphere as `reference` (non-negative dot
/// product). Resolves the q/−q ambiguity before averaging or differencing.
pub fn align_hemisphere(
    reference: &UnitQuaternion<f64>,
    q: &UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    if reference.coords.dot(&q.coords) < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        *q
    }
}

/// Logarithm at the identity: the rotation vector (angle × axis, radians) of the shortest rotation
/// represented by `q` (so `q` and `−q` give the same result).
pub fn log_identity(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (mut w, mut v) = (q.w, q.imag());
    if w < 0.0 {
        w = -w;
        v = -v;
    }
    let s = v.norm();
    if s < 1e-12 {
        // angle = 2 atan2(s, w) ≈ 2 s / w; u = angle * v / s ≈ 2 v / w.
        return v * (2.0 / w.max(1e-300));
    }
    let angle = 2.0 * s.atan2(w);
    v * (angle / s)
}

/// Exponential at the identity: the unit quaternion of the rotation vector `u` (radians).
pub fn exp_identity(u: &Vector3<f64>) -> UnitQuaternion<f64> {
    let theta = u.norm();
    if theta < 1e-12 {
        let q = Quaternion::new(1.0, 0.5 * u.x, 0.5 * u.y, 0.5 * u.z);
        return UnitQuaternion::new_normalize(q);
    }
    let h = 0.5 * theta;
    let k = h.sin() / theta;
    UnitQuaternion::new_unchecked(Quaternion::new(h.cos(), k * u.x, k * u.y, k * u.z))
}

/// Logarithmic map at `base`: `Log_base(q) = Log(q ⊗ base⁻¹)`, in world coordinates (radians).
pub fn log_map(base: &UnitQuaternion<f64>, q: &UnitQuaternion<f64>) -> Vector3<f64> {
    log_identity(&(q * base.inverse()))
}

/// Exponential map at `base`: `Exp_base(u) = Exp(u) ⊗ base`. Inverse of [`log_map`] for |u| < π.
pub fn exp_map(base: &UnitQuaternion<f64>, u: &Vector3<f64>) -> UnitQuaternion<f64> {
    exp_identity(u) * base
}

/// Weighted Karcher (Fréchet) mean on S³ by the tangent-space fixed point
/// `m ← Exp_m(Σ w_i Log_m(q_i) / Σ w_i)`, started at `init`, until the step is below 1e-12 rad or
/// after 50 iterations. Weights must be non-negative with a positive sum; otherwise `init` is
/// returned unchanged.
pub fn weighted_mean(
    qs: &[UnitQuaternion<f64>],
    weights: &[f64],
    init: UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    let wsum: f64 = weights.iter().sum();
    if !(wsum > 0.0) || qs.len() != weights.len() {
        return init;
    }
    let mut m = init;
    for _ in 0..50 {
        let mut acc = Vector3::zeros();
        for (q, &w) in qs.iter().zip(weights) {
            acc += log_map(&m, q) * w;
        }
        let step = acc / wsum;
        m = exp_map(&m, &step);
        if step.norm() < 1e-12 {
            break;
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn log_exp_round_trip(
            bw in -1.0f64..1.0, bx in -1.0f64..1.0, by in -1.0f64..1.0, bz in -1.0f64..1.0,
            ux in -1.5f64..1.5, uy in -1.5f64..1.5, uz in -1.5f64..1.5,
        ) {
            prop_assume!((bw * bw + bx * bx + by * by + bz * bz) > 1e-3);
            let base = quat_from_wxyz(&[bw, bx, by, bz]).unwrap();
            let u = Vector3::new(ux, uy, uz);
            prop_assume!(u.norm() < std::f64::consts::PI - 1e-6);
            let q = exp_map(&base, &u);
            let back = log_map(&base, &q);
            prop_assert!((back - u).norm() < 1e-9, "u {u:?} back {back:?}");
            // -q is the same rotation
            let qn = UnitQuaternion::new_unchecked(-q.into_inner());
            prop_assert!((log_map(&base, &qn) - u).norm() < 1e-9);
        }
    }

    #[test]
    fn frame_rotation_maps_tangent_vectors() {
        let p = quat_from_wxyz(&[0.9, 0.1, -0.3, 0.2]).unwrap();
        let rot = quat_from_wxyz(&[0.5, 0.5, 0.1, -0.4]).unwrap();
        let u = Vector3::new(0.2, -0.1, 0.3);
        let q = exp_map(&p, &u);
        let u2 = log_map(&(rot * p), &(rot * q));
        assert_relative_eq!(u2, rot.to_rotation_matrix() * u, epsilon = 1e-12);
    }

    #[test]
    fn mean_of_symmetric_set_is_centre() {
        let c = quat_from_wxyz(&[0.8, 0.2, 0.3, -0.1]).unwrap();
        let d = Vector3::new(0.3, 0.0, 0.1);
        let qs = [exp_map(&c, &d), exp_map(&c, &-d)];
        // flip one sign: must not matter
        let qs = [qs[0], UnitQuaternion::new_unchecked(-qs[1].into_inner())];
        let m = weighted_mean(&qs, &[1.0, 1.0], UnitQuaternion::identity());
        assert!(log_map(&c, &m).norm() < 1e-6);
    }
}
