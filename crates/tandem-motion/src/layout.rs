//! Feature layouts mixing Euclidean coordinates and unit quaternions, and Gaussians on such
//! product manifolds (ℝⁿ × S³ × …) with the quaternion parts expressed in the tangent space at
//! their mean.
//!
//! A sample is stored in *ambient* coordinates (Euclidean values, quaternions as 4 numbers
//! `[w, x, y, z]`); differences `y ⊖ mu` and covariances live in *tangent* coordinates (Euclidean
//! values, 3 numbers per quaternion; see [`crate::quaternion`] for the tangent convention).
//! Reference: Zeestraten, Havoutis, Silvério, Calinon, Caldwell, "An approach for imitation learning
//! on Riemannian manifolds", IEEE RA-L 2017 (Gaussians on manifolds, product by iterated tangent
//! projection).

use crate::error::{MotionError, Result};
use crate::gaussian::{Gaussian, LN_2PI, matrix_to_rows, rows_to_matrix, symmetrize};
use crate::quaternion::{exp_map, log_map};
use nalgebra::{DMatrix, DVector, Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One block of a feature vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Segment {
    /// `dim` Euclidean coordinates (ambient = tangent = `dim`).
    Euclid(usize),
    /// One unit quaternion `[w, x, y, z]` (ambient 4, tangent 3).
    Quaternion,
}

/// An ordered list of [`Segment`]s describing a feature vector.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Segment>", into = "Vec<Segment>")]
pub struct Layout {
    segments: Vec<Segment>,
    ambient: usize,
    tangent: usize,
}

impl TryFrom<Vec<Segment>> for Layout {
    type Error = MotionError;
    fn try_from(s: Vec<Segment>) -> Result<Self> {
        Layout::new(s)
    }
}

impl From<Layout> for Vec<Segment> {
    fn from(l: Layout) -> Self {
        l.segments
    }
}

impl Layout {
    /// Builds a layout; adjacent Euclidean segments are merged, empty ones dropped. Fails when the
    /// layout has no dimension at all.
    pub fn new(segments: Vec<Segment>) -> Result<Self> {
        let mut merged: Vec<Segment> = Vec::new();
        for s in segments {
            match (merged.last_mut(), s) {
                (_, Segment::Euclid(0)) => {}
                (Some(Segment::Euclid(a)), Segment::Euclid(b)) => *a += b,
                _ => merged.push(s),
            }
        }
        let ambient = merged
            .iter()
            .map(|s| match s {
                Segment::Euclid(d) => *d,
                Segment::Quaternion => 4,
            })
            .sum();
        let tangent = merged
            .iter()
            .map(|s| match s {
                Segment::Euclid(d) => *d,
                Segment::Quaternion => 3,
            })
            .sum();
        if ambient == 0 {
            return Err(MotionError::InvalidArgument(
                "feature layout of dimension 0".into(),
            ));
        }
        Ok(Layout {
            segments: merged,
            ambient,
            tangent,
        })
    }

    /// A purely Euclidean layout of `dim` coordinates.
    pub fn euclidean(dim: usize) -> Result<Self> {
        Self::new(vec![Segment::Euclid(dim)])
    }

    /// The segments, in order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Number of stored numbers per sample (quaternions count 4).
    pub fn ambient_dim(&self) -> usize {
        self.ambient
    }

    /// Number of tangent coordinates per sample (quaternions count 3); the covariance size.
    pub fn tangent_dim(&self) -> usize {
        self.tangent
    }

    /// True when there is no quaternion segment (ambient = tangent coordinates).
    pub fn is_euclidean(&self) -> bool {
        self.segments
            .iter()
            .all(|s| matches!(s, Segment::Euclid(_)))
    }

    /// Tangent-coordinate indices of the Euclidean segments, in order.
    pub fn euclidean_tangent_indices(&self) -> Vec<usize> {
        let mut out = Vec::new();
        let mut t = 0;
        for s in &self.segments {
            match s {
                Segment::Euclid(d) => {
                    out.extend(t..t + d);
                    t += d;
                }
                Segment::Quaternion => t += 3,
            }
        }
        out
    }

    /// `out = y ⊖ mu` in tangent coordinates: Euclidean difference, and `Log_mu(q)` for quaternions.
    /// Quaternion blocks of `y` and `mu` must already be unit norm. Panics if a slice is shorter
    /// than the layout (a programming error, not a data error: callers check lengths).
    #[inline]
    pub fn residual(&self, y: &[f64], mu: &[f64], out: &mut [f64]) {
        let (mut a, mut t) = (0, 0);
        for s in &self.segments {
            match *s {
                Segment::Euclid(d) => {
                    for i in 0..d {
                        out[t + i] = y[a + i] - mu[a + i];
                    }
                    a += d;
                    t += d;
                }
                Segment::Quaternion => {
                    let u = log_map(&unit(&mu[a..a + 4]), &unit(&y[a..a + 4]));
                    out[t..t + 3].copy_from_slice(u.as_slice());
                    a += 4;
                    t += 3;
                }
            }
        }
    }

    /// `out = mu ⊕ delta`: Euclidean sum, and `Exp_mu(delta)` for quaternions. Panics if a slice is
    /// shorter than the layout.
    pub fn retract(&self, mu: &[f64], delta: &[f64], out: &mut [f64]) {
        let (mut a, mut t) = (0, 0);
        for s in &self.segments {
            match *s {
                Segment::Euclid(d) => {
                    for i in 0..d {
                        out[a + i] = mu[a + i] + delta[t + i];
                    }
                    a += d;
                    t += d;
                }
                Segment::Quaternion => {
                    let q = exp_map(
                        &unit(&mu[a..a + 4]),
                        &Vector3::new(delta[t], delta[t + 1], delta[t + 2]),
                    );
                    out[a..a + 4].copy_from_slice(&[q.w, q.i, q.j, q.k]);
                    a += 4;
                    t += 3;
                }
            }
        }
    }

    /// Normalises the quaternion blocks of an ambient vector in place; fails on non-finite values
    /// or a zero quaternion.
    pub fn normalize(&self, y: &mut [f64]) -> Result<()> {
        if y.len() != self.ambient {
            return Err(MotionError::DimensionMismatch {
                what: "sample vs layout".into(),
                expected: self.ambient,
                found: y.len(),
            });
        }
        let mut a = 0;
        for s in &self.segments {
            match *s {
                Segment::Euclid(d) => a += d,
                Segment::Quaternion => {
                    let q = crate::quaternion::quat_from_wxyz(&y[a..a + 4])?;
                    y[a..a + 4].copy_from_slice(&[q.w, q.i, q.j, q.k]);
                    a += 4;
                }
            }
        }
        Ok(())
    }
}

/// Interprets 4 numbers `[w, x, y, z]` (already unit norm) as a unit quaternion.
#[inline]
pub(crate) fn unit(v: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(v[0], v[1], v[2], v[3]))
}

/// A Gaussian on a product manifold: mean `mu` in ambient coordinates, covariance `sigma` in the
/// tangent space at `mu` (Zeestraten et al. 2017). For a Euclidean layout this is an ordinary
/// [`Gaussian`] (see [`ManifoldGaussian::to_gaussian`]).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "ManifoldRepr", into = "ManifoldRepr")]
pub struct ManifoldGaussian {
    layout: Layout,
    mu: DVector<f64>,
    tangent: Gaussian,
}

#[derive(Serialize, Deserialize)]
struct ManifoldRepr {
    layout: Layout,
    mu: Vec<f64>,
    sigma: Vec<Vec<f64>>,
}

impl TryFrom<ManifoldRepr> for ManifoldGaussian {
    type Error = MotionError;
    fn try_from(r: ManifoldRepr) -> Result<Self> {
        let d = r.layout.tangent_dim();
        let sigma = rows_to_matrix(&r.sigma, d, d, "manifold Gaussian sigma")?;
        ManifoldGaussian::new(r.layout, DVector::from_vec(r.mu), sigma)
    }
}

impl From<ManifoldGaussian> for ManifoldRepr {
    fn from(g: ManifoldGaussian) -> Self {
        ManifoldRepr {
            mu: g.mu.iter().copied().collect(),
            sigma: matrix_to_rows(g.tangent.sigma()),
            layout: g.layout,
        }
    }
}

impl ManifoldGaussian {
    /// Builds a manifold Gaussian; `mu` has `layout.ambient_dim()` entries (quaternions are
    /// normalised), `sigma` is `tangent_dim` square and SPD.
    pub fn new(layout: Layout, mut mu: DVector<f64>, sigma: DMatrix<f64>) -> Result<Self> {
        layout.normalize(mu.as_mut_slice())?;
        let tangent = Gaussian::new(DVector::zeros(layout.tangent_dim()), sigma)?;
        Ok(ManifoldGaussian {
            layout,
            mu,
            tangent,
        })
    }

    /// Wraps a Euclidean Gaussian.
    pub fn from_gaussian(g: &Gaussian) -> Result<Self> {
        Self::new(
            Layout::euclidean(g.dim())?,
            g.mu().clone(),
            g.sigma().clone(),
        )
    }

    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The mean in ambient coordinates (quaternions `[w, x, y, z]`).
    pub fn mu(&self) -> &DVector<f64> {
        &self.mu
    }

    /// The covariance in tangent coordinates at the mean.
    pub fn sigma(&self) -> &DMatrix<f64> {
        self.tangent.sigma()
    }

    /// The precision lambda = sigma⁻¹ in tangent coordinates (symmetric, from the cached Cholesky
    /// factor, [`Gaussian::lambda`]).
    pub fn lambda(&self) -> DMatrix<f64> {
        self.tangent.lambda()
    }

    /// log density of an ambient point: log N(x ⊖ mu | 0, sigma).
    pub fn log_pdf(&self, x: &[f64]) -> Result<f64> {
        if x.len() != self.layout.ambient_dim() {
            return Err(MotionError::DimensionMismatch {
                what: "point vs manifold Gaussian".into(),
                expected: self.layout.ambient_dim(),
                found: x.len(),
            });
        }
        let mut xn = x.to_vec();
        self.layout.normalize(&mut xn)?;
        let mut r = vec![0.0; self.layout.tangent_dim()];
        self.layout.residual(&xn, self.mu.as_slice(), &mut r);
        let m = self.tangent.mahalanobis_sq(&r)?;
        Ok(-0.5 * (r.len() as f64 * LN_2PI + self.tangent.log_det() + m))
    }

    /// The Euclidean Gaussian, if the layout has no quaternion; otherwise an error.
    pub fn to_gaussian(&self) -> Result<Gaussian> {
        if !self.layout.is_euclidean() {
            return Err(MotionError::InvalidArgument(
                "manifold Gaussian has orientation blocks; use euclidean_marginal()".into(),
            ));
        }
        Gaussian::new(self.mu.clone(), self.tangent.sigma().clone())
    }

    /// Marginal over the Euclidean blocks only (drops the orientation blocks).
    pub fn euclidean_marginal(&self) -> Result<Gaussian> {
        let tan_idx = self.layout.euclidean_tangent_indices();
        if tan_idx.is_empty() {
            return Err(MotionError::InvalidArgument(
                "layout has no Euclidean block".into(),
            ));
        }
        // The Euclidean tangent and ambient coordinates appear in the same order.
        let mut amb = Vec::new();
        let mut a = 0;
        for s in self.layout.segments() {
            match *s {
                Segment::Euclid(d) => {
                    amb.extend(a..a + d);
                    a += d;
                }
                Segment::Quaternion => a += 4,
            }
        }
        let mu = DVector::from_fn(amb.len(), |i, _| self.mu[amb[i]]);
        let s = self.tangent.sigma();
        let sigma = DMatrix::from_fn(tan_idx.len(), tan_idx.len(), |i, j| {
            s[(tan_idx[i], tan_idx[j])]
        });
        Gaussian::new(mu, sigma)
    }

    /// Product of manifold Gaussians of one layout: the Euclidean blocks by the precision-form
    /// product (Calinon 2016 eq. 5); the quaternion blocks by iterating that product in the tangent
    /// space of the current estimate and moving the estimate by the exponential map
    /// (Zeestraten et al. 2017, Algorithm 1, with the first-order approximation that each factor's
    /// covariance is used unchanged at the new base point). Converges in one step for a Euclidean
    /// layout.
    pub fn product(gs: &[ManifoldGaussian]) -> Result<ManifoldGaussian> {
        let first = gs
            .first()
            .ok_or_else(|| MotionError::InvalidArgument("product of zero Gaussians".into()))?;
        let layout = first.layout.clone();
        for (j, g) in gs.iter().enumerate() {
            if g.layout != layout {
                return Err(MotionError::InvalidArgument(format!(
                    "Gaussian {j} of the product has a different layout"
                )));
            }
        }
        let lambdas: Vec<DMatrix<f64>> = gs.iter().map(|g| g.tangent.lambda()).collect();
        let dt = layout.tangent_dim();
        let mut lam_sum = DMatrix::zeros(dt, dt);
        for l in &lambdas {
            lam_sum += l;
        }
        let chol = symmetrize(&lam_sum)
            .cholesky()
            .ok_or_else(|| MotionError::NotSpd {
                what: "sum of precisions in product".into(),
            })?;
        let mut base = first.mu.clone();
        let mut r = vec![0.0; dt];
        let iters = if layout.is_euclidean() { 1 } else { 50 };
        for _ in 0..iters {
            let mut eta = DVector::zeros(dt);
            for (g, l) in gs.iter().zip(&lambdas) {
                layout.residual(g.mu.as_slice(), base.as_slice(), &mut r);
                eta += l * DVector::from_column_slice(&r);
            }
            let delta = chol.solve(&eta);
            let mut next = base.clone();
            layout.retract(base.as_slice(), delta.as_slice(), next.as_mut_slice());
            base = next;
            if delta.norm() < 1e-12 * (1.0 + base.norm()) {
                break;
            }
        }
        ManifoldGaussian::new(layout, base, chol.inverse())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quaternion::{exp_identity, quat_to_wxyz};
    use approx::assert_relative_eq;

    #[test]
    fn layout_dims_and_merge() {
        let l = Layout::new(vec![
            Segment::Euclid(2),
            Segment::Euclid(1),
            Segment::Quaternion,
        ])
        .unwrap();
        assert_eq!(l.segments().len(), 2);
        assert_eq!(l.ambient_dim(), 7);
        assert_eq!(l.tangent_dim(), 6);
        assert!(Layout::new(vec![]).is_err());
    }

    #[test]
    fn product_of_orientation_gaussians_with_equal_covariances_is_midpoint() {
        let l = Layout::new(vec![Segment::Quaternion]).unwrap();
        let q1 = exp_identity(&Vector3::new(0.0, 0.0, 0.4));
        let q2 = exp_identity(&Vector3::new(0.0, 0.0, -0.2));
        let s = DMatrix::identity(3, 3) * 0.01;
        let g1 = ManifoldGaussian::new(
            l.clone(),
            DVector::from_row_slice(&quat_to_wxyz(&q1)),
            s.clone(),
        )
        .unwrap();
        let g2 = ManifoldGaussian::new(l, DVector::from_row_slice(&quat_to_wxyz(&q2)), s).unwrap();
        let p = ManifoldGaussian::product(&[g1, g2]).unwrap();
        let mid = exp_identity(&Vector3::new(0.0, 0.0, 0.1));
        let got = unit(p.mu().as_slice());
        assert!(log_map(&mid, &got).norm() < 1e-9);
        assert_relative_eq!(p.sigma()[(0, 0)], 0.005, epsilon = 1e-12);
    }
}
