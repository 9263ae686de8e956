//! Multivariate Gaussians: log-density through a cached Cholesky factor, product of Gaussians in
//! precision form, affine transforms, marginals, conditioning (GMR) and SPD regularisation.
//!
//! References: Calinon, "A tutorial on task-parameterized movement learning and retrieval",
//! Intelligent Service Robotics 9(1), 2016 (eq. 5 for the product; eq. 13-14 for conditioning);
//! Bishop, "Pattern Recognition and Machine Learning", 2006, §2.3.

use crate::error::{MotionError, Result};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// ln(2π).
pub const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// A multivariate Gaussian N(mu, sigma) with its lower Cholesky factor and log-determinant cached.
///
/// The fields are private so that the cache cannot go stale; build with [`Gaussian::new`] (checks
/// that sigma is symmetric positive definite) or [`Gaussian::new_regularized`] (repairs it).
/// Serialises as `{"mu": [...], "sigma": [[...], ...]}` (row-major).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(try_from = "GaussianRepr", into = "GaussianRepr")]
pub struct Gaussian {
    mu: DVector<f64>,
    sigma: DMatrix<f64>,
    chol: DMatrix<f64>,
    log_det: f64,
}

/// Serialised form of a [`Gaussian`]: mean and covariance as plain nested lists.
#[derive(Serialize, Deserialize)]
struct GaussianRepr {
    mu: Vec<f64>,
    sigma: Vec<Vec<f64>>,
}

impl TryFrom<GaussianRepr> for Gaussian {
    type Error = MotionError;
    fn try_from(r: GaussianRepr) -> Result<Self> {
        let d = r.mu.len();
        let sigma = rows_to_matrix(&r.sigma, d, d, "Gaussian sigma")?;
        Gaussian::new(DVector::from_vec(r.mu), sigma)
    }
}

impl From<Gaussian> for GaussianRepr {
    fn from(g: Gaussian) -> Self {
        GaussianRepr {
            mu: g.mu.iter().copied().collect(),
            sigma: matrix_to_rows(&g.sigma),
        }
    }
}

/// Converts nested rows into a `rows x cols` matrix, checking the shape.
pub(crate) fn rows_to_matrix(
    rows: &[Vec<f64>],
    nrows: usize,
    ncols: usize,
    what: &str,
) -> Result<DMatrix<f64>> {
    if rows.len() != nrows {
        return Err(MotionError::DimensionMismatch {
            what: format!("{what} (rows)"),
            expected: nrows,
            found: rows.len(),
        });
    }
    for r in rows {
        if r.len() != ncols {
            return Err(MotionError::DimensionMismatch {
                what: format!("{what} (columns)"),
                expected: ncols,
                found: r.len(),
            });
        }
    }
    Ok(DMatrix::from_fn(nrows, ncols, |i, j| rows[i][j]))
}

/// Converts a matrix into nested rows (row-major).
pub(crate) fn matrix_to_rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

/// Returns `(sigma + sigmaᵀ)/2`.
pub fn symmetrize(sigma: &DMatrix<f64>) -> DMatrix<f64> {
    (sigma + sigma.transpose()) * 0.5
}

/// Adds `lambda * I` to a square matrix in place (Tikhonov regularisation, variance units).
pub fn add_diagonal(sigma: &mut DMatrix<f64>, lambda: f64) {
    for i in 0..sigma.nrows().min(sigma.ncols()) {
        sigma[(i, i)] += lambda;
    }
}

/// Eigenvalue floor: returns the symmetric matrix with the same eigenvectors as `sigma` and
/// eigenvalues `max(λ_i, min_eig)`. Always SPD for `min_eig > 0` (and finite input).
pub fn eigen_floor(sigma: &DMatrix<f64>, min_eig: f64) -> DMatrix<f64> {
    let eig = symmetrize(sigma).symmetric_eigen();
    let vals = eig.eigenvalues.map(|l| {
        if l.is_finite() {
            l.max(min_eig)
        } else {
            min_eig
        }
    });
    let v = &eig.eigenvectors;
    symmetrize(&(v * DMatrix::from_diagonal(&vals) * v.transpose()))
}

/// Makes `sigma` SPD: symmetrises it, and if its Cholesky factorisation fails applies an eigenvalue
/// floor of `max(min_eig, 1e-12 * mean diagonal)`. Returns an error only for non-finite input.
pub fn make_spd(sigma: &DMatrix<f64>, min_eig: f64, what: &str) -> Result<DMatrix<f64>> {
    if sigma.iter().any(|v| !v.is_finite()) {
        return Err(MotionError::NonFiniteParameter {
            what: what.to_string(),
        });
    }
    let s = symmetrize(sigma);
    if s.clone().cholesky().is_some() {
        return Ok(s);
    }
    let d = s.nrows().max(1) as f64;
    let scale = (s.trace().abs() / d).max(1e-300);
    let floor = min_eig.max(1e-12 * scale).max(1e-300);
    let f = eigen_floor(&s, floor);
    if f.clone().cholesky().is_some() {
        Ok(f)
    } else {
        Err(MotionError::NotSpd {
            what: what.to_string(),
        })
    }
}

impl Gaussian {
    /// Builds N(mu, sigma). `sigma` is symmetrised; fails if shapes disagree, a value is not finite,
    /// or sigma is not positive definite.
    pub fn new(mu: DVector<f64>, sigma: DMatrix<f64>) -> Result<Self> {
        let d = mu.len();
        if d == 0 {
            return Err(MotionError::InvalidArgument(
                "Gaussian of dimension 0".into(),
            ));
        }
        if sigma.nrows() != d || sigma.ncols() != d {
            return Err(MotionError::DimensionMismatch {
                what: "Gaussian sigma vs mu".into(),
                expected: d,
                found: if sigma.nrows() != d {
                    sigma.nrows()
                } else {
                    sigma.ncols()
                },
            });
        }
        if mu.iter().any(|v| !v.is_finite()) {
            return Err(MotionError::NonFiniteParameter {
                what: "Gaussian mu".into(),
            });
        }
        if sigma.iter().any(|v| !v.is_finite()) {
            return Err(MotionError::NonFiniteParameter {
                what: "Gaussian sigma".into(),
            });
        }
        let sigma = symmetrize(&sigma);
        let chol = sigma
            .clone()
            .cholesky()
            .ok_or_else(|| MotionError::NotSpd {
                what: "Gaussian sigma".into(),
            })?;
        let l = chol.l();
        let log_det = 2.0 * l.diagonal().iter().map(|v| v.ln()).sum::<f64>();
        if !log_det.is_finite() {
            return Err(MotionError::NotSpd {
                what: "Gaussian sigma (log-determinant)".into(),
            });
        }
        Ok(Gaussian {
            mu,
            sigma,
            chol: l,
            log_det,
        })
    }

    /// Builds N(mu, sigma + lambda I), repairing a non-SPD sigma with an eigenvalue floor
    /// (see [`make_spd`]).
    pub fn new_regularized(mu: DVector<f64>, mut sigma: DMatrix<f64>, lambda: f64) -> Result<Self> {
        if sigma.nrows() == sigma.ncols() {
            add_diagonal(&mut sigma, lambda);
        }
        let s = if sigma.nrows() == sigma.ncols() {
            make_spd(&sigma, lambda.max(0.0), "Gaussian sigma")?
        } else {
            sigma
        };
        Self::new(mu, s)
    }

    /// Dimension of the Gaussian.
    pub fn dim(&self) -> usize {
        self.mu.len()
    }

    /// The mean mu.
    pub fn mu(&self) -> &DVector<f64> {
        &self.mu
    }

    /// The covariance sigma (symmetric positive definite).
    pub fn sigma(&self) -> &DMatrix<f64> {
        &self.sigma
    }

    /// The lower Cholesky factor L with L Lᵀ = sigma.
    pub fn cholesky_l(&self) -> &DMatrix<f64> {
        &self.chol
    }

    /// ln det sigma.
    pub fn log_det(&self) -> f64 {
        self.log_det
    }

    /// The precision lambda = sigma⁻¹ (computed from the cached Cholesky factor).
    pub fn lambda(&self) -> DMatrix<f64> {
        let linv = self
            .chol
            .solve_lower_triangular(&DMatrix::identity(self.dim(), self.dim()))
            .unwrap_or_else(|| DMatrix::identity(self.dim(), self.dim()));
        symmetrize(&(linv.transpose() * linv))
    }

    /// Squared Mahalanobis distance (x - mu)ᵀ sigma⁻¹ (x - mu). `x.len()` must equal `dim()`.
    pub fn mahalanobis_sq(&self, x: &[f64]) -> Result<f64> {
        let d = self.dim();
        if x.len() != d {
            return Err(MotionError::DimensionMismatch {
                what: "point vs Gaussian".into(),
                expected: d,
                found: x.len(),
            });
        }
        let mut z = vec![0.0; d];
        for i in 0..d {
            z[i] = x[i] - self.mu[i];
        }
        Ok(forward_sub_sq(&self.chol, &mut z))
    }

    /// log N(x | mu, sigma) = -½ (d ln 2π + ln det sigma + (x-mu)ᵀ sigma⁻¹ (x-mu)).
    pub fn log_pdf(&self, x: &[f64]) -> Result<f64> {
        let m = self.mahalanobis_sq(x)?;
        Ok(-0.5 * (self.dim() as f64 * LN_2PI + self.log_det + m))
    }

    /// N(x | mu, sigma).
    pub fn pdf(&self, x: &[f64]) -> Result<f64> {
        Ok(self.log_pdf(x)?.exp())
    }

    /// Product of Gaussians (Calinon 2016, eq. 5), in precision form:
    /// Σ̂ = (Σ_j Σ_j⁻¹)⁻¹, μ̂ = Σ̂ Σ_j Σ_j⁻¹ μ_j. The result is normalised (a Gaussian, not the
    /// unnormalised product of densities).
    pub fn product(gs: &[Gaussian]) -> Result<Gaussian> {
        let first = gs
            .first()
            .ok_or_else(|| MotionError::InvalidArgument("product of zero Gaussians".into()))?;
        let d = first.dim();
        let mut lambda_sum = DMatrix::zeros(d, d);
        let mut eta = DVector::zeros(d);
        for (j, g) in gs.iter().enumerate() {
            if g.dim() != d {
                return Err(MotionError::DimensionMismatch {
                    what: format!("Gaussian {j} in product"),
                    expected: d,
                    found: g.dim(),
                });
            }
            let lam = g.lambda();
            eta += &lam * &g.mu;
            lambda_sum += lam;
        }
        let chol = symmetrize(&lambda_sum)
            .cholesky()
            .ok_or_else(|| MotionError::NotSpd {
                what: "sum of precisions in product".into(),
            })?;
        let sigma = chol.inverse();
        let mu = chol.solve(&eta);
        Gaussian::new(mu, sigma)
    }

    /// Affine transform of the random variable: x ↦ A x + b gives N(A mu + b, A sigma Aᵀ).
    /// `A` may be any matrix of full row rank (rotation, scaling, shear, projection).
    pub fn transform(&self, a: &DMatrix<f64>, b: &DVector<f64>) -> Result<Gaussian> {
        if a.ncols() != self.dim() {
            return Err(MotionError::DimensionMismatch {
                what: "transform A columns vs Gaussian".into(),
                expected: self.dim(),
                found: a.ncols(),
            });
        }
        if b.len() != a.nrows() {
            return Err(MotionError::DimensionMismatch {
                what: "transform b vs A rows".into(),
                expected: a.nrows(),
                found: b.len(),
            });
        }
        let mu = a * &self.mu + b;
        let sigma = a * &self.sigma * a.transpose();
        Gaussian::new(mu, sigma)
    }

    /// Marginal over the dimensions `idx` (in that order).
    pub fn marginal(&self, idx: &[usize]) -> Result<Gaussian> {
        self.check_idx(idx)?;
        let mu = DVector::from_fn(idx.len(), |i, _| self.mu[idx[i]]);
        let sigma = DMatrix::from_fn(idx.len(), idx.len(), |i, j| self.sigma[(idx[i], idx[j])]);
        Gaussian::new(mu, sigma)
    }

    fn check_idx(&self, idx: &[usize]) -> Result<()> {
        if idx.is_empty() {
            return Err(MotionError::InvalidArgument("empty index set".into()));
        }
        if let Some(&bad) = idx.iter().find(|&&i| i >= self.dim()) {
            return Err(MotionError::InvalidArgument(format!(
                "index {bad} out of range for a Gaussian of dimension {}",
                self.dim()
            )));
        }
        Ok(())
    }

    /// Conditional p(x_out | x_in) (Gaussian conditioning, the core of GMR; Calinon 2016 eq. 13):
    /// mu = mu_o + Σ_oi Σ_ii⁻¹ (x_in - mu_i), sigma = Σ_oo - Σ_oi Σ_ii⁻¹ Σ_io.
    pub fn condition(&self, in_idx: &[usize], out_idx: &[usize], x_in: &[f64]) -> Result<Gaussian> {
        self.check_idx(in_idx)?;
        self.check_idx(out_idx)?;
        if x_in.len() != in_idx.len() {
            return Err(MotionError::DimensionMismatch {
                what: "conditioning input".into(),
                expected: in_idx.len(),
                found: x_in.len(),
            });
        }
        let s_ii = DMatrix::from_fn(in_idx.len(), in_idx.len(), |i, j| {
            self.sigma[(in_idx[i], in_idx[j])]
        });
        let s_oi = DMatrix::from_fn(out_idx.len(), in_idx.len(), |i, j| {
            self.sigma[(out_idx[i], in_idx[j])]
        });
        let s_oo = DMatrix::from_fn(out_idx.len(), out_idx.len(), |i, j| {
            self.sigma[(out_idx[i], out_idx[j])]
        });
        let dx = DVector::from_fn(in_idx.len(), |i, _| x_in[i] - self.mu[in_idx[i]]);
        let chol = s_ii.cholesky().ok_or_else(|| MotionError::NotSpd {
            what: "input block of sigma".into(),
        })?;
        let k = chol.solve(&s_oi.transpose()).transpose(); // Σ_oi Σ_ii⁻¹
        let mu = DVector::from_fn(out_idx.len(), |i, _| self.mu[out_idx[i]]) + &k * dx;
        let sigma = s_oo - &k * s_oi.transpose();
        let sigma = make_spd(&sigma, 1e-12, "conditional sigma")?;
        Gaussian::new(mu, sigma)
    }

    /// Draws one sample mu + L z with z ~ N(0, I).
    pub fn sample<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> DVector<f64> {
        use rand_distr::{Distribution, StandardNormal};
        let z = DVector::from_fn(self.dim(), |_, _| StandardNormal.sample(rng));
        &self.mu + &self.chol * z
    }
}

/// Solves L z = r in place (forward substitution, L lower triangular) and returns |z|².
fn forward_sub_sq(l: &DMatrix<f64>, r: &mut [f64]) -> f64 {
    let d = r.len();
    let mut acc = 0.0;
    for i in 0..d {
        let mut s = r[i];
        for k in 0..i {
            s -= l[(i, k)] * r[k];
        }
        let zi = s / l[(i, i)];
        r[i] = zi;
        acc += zi * zi;
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn g(mu: &[f64], s: &[f64]) -> Gaussian {
        let d = mu.len();
        Gaussian::new(
            DVector::from_column_slice(mu),
            DMatrix::from_row_slice(d, d, s),
        )
        .unwrap()
    }

    #[test]
    fn log_pdf_matches_closed_form_1d() {
        let a = g(&[1.0], &[4.0]);
        let x = 2.0f64;
        let expect = -0.5 * (LN_2PI + 4f64.ln() + (x - 1.0).powi(2) / 4.0);
        assert_relative_eq!(a.log_pdf(&[x]).unwrap(), expect, epsilon = 1e-12);
    }

    #[test]
    fn product_equals_closed_form_1d_and_2d() {
        // 1-D: mu = (m1/s1 + m2/s2)/(1/s1+1/s2).
        let p = Gaussian::product(&[g(&[0.0], &[1.0]), g(&[3.0], &[2.0])]).unwrap();
        assert_relative_eq!(p.sigma()[(0, 0)], 2.0 / 3.0, epsilon = 1e-12);
        assert_relative_eq!(p.mu()[0], (0.0 + 3.0 / 2.0) * 2.0 / 3.0, epsilon = 1e-12);
        // 2-D against an explicit inverse computation.
        let a = g(&[1.0, 2.0], &[2.0, 0.3, 0.3, 1.0]);
        let b = g(&[-1.0, 0.5], &[0.5, -0.1, -0.1, 3.0]);
        let p = Gaussian::product(&[a.clone(), b.clone()]).unwrap();
        let la = a.sigma().clone().try_inverse().unwrap();
        let lb = b.sigma().clone().try_inverse().unwrap();
        let s = (&la + &lb).try_inverse().unwrap();
        let m = &s * (&la * a.mu() + &lb * b.mu());
        assert_relative_eq!(p.sigma(), &s, epsilon = 1e-10);
        assert_relative_eq!(p.mu(), &m, epsilon = 1e-10);
    }

    #[test]
    fn transform_with_shear_and_scaling() {
        let a = g(&[1.0, -1.0], &[1.0, 0.2, 0.2, 0.5]);
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 0.7, 0.0, 0.3]);
        let b = DVector::from_column_slice(&[0.5, 4.0]);
        let t = a.transform(&m, &b).unwrap();
        assert_relative_eq!(
            t.sigma(),
            &(&m * a.sigma() * m.transpose()),
            epsilon = 1e-12
        );
        assert_relative_eq!(t.mu(), &(&m * a.mu() + &b), epsilon = 1e-12);
    }

    #[test]
    fn conditioning_matches_bivariate_formula() {
        let a = g(&[0.0, 1.0], &[2.0, 0.8, 0.8, 1.0]);
        let c = a.condition(&[0], &[1], &[1.0]).unwrap();
        assert_relative_eq!(c.mu()[0], 1.0 + 0.8 / 2.0 * 1.0, epsilon = 1e-12);
        assert_relative_eq!(c.sigma()[(0, 0)], 1.0 - 0.64 / 2.0, epsilon = 1e-12);
    }

    #[test]
    fn non_spd_rejected_and_repaired() {
        let mu = DVector::from_column_slice(&[0.0, 0.0]);
        let bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(Gaussian::new(mu.clone(), bad.clone()).is_err());
        let r = Gaussian::new_regularized(mu.clone(), bad, 1e-6).unwrap();
        assert!(r.sigma().clone().cholesky().is_some());
        let nan = DMatrix::from_row_slice(2, 2, &[f64::NAN, 0.0, 0.0, 1.0]);
        assert!(Gaussian::new(mu, nan).is_err());
    }

    #[test]
    fn serde_round_trip() {
        let a = g(&[1.0, 2.0], &[2.0, 0.3, 0.3, 1.0]);
        let s = serde_json::to_string(&a).unwrap();
        let b: Gaussian = serde_json::from_str(&s).unwrap();
        assert_relative_eq!(a.sigma(), b.sigma());
        assert!(serde_json::from_str::<Gaussian>(r#"{"mu":[0],"sigma":[[-1]]}"#).is_err());
    }
}
