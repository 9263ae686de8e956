//! Discrete linear time-invariant systems x_{t+1} = A x_t + B u_t.
//!
//! [`LinearSystem`] holds dynamically sized matrices (any state and control dimension);
//! [`FixedSystem`] holds the same in fixed-size nalgebra matrices for the allocation-free solvers.
//! [`LinearSystem::integrator`] builds the exact zero-order-hold discretisation of a chain of
//! integrators (Calinon 2016, tutorial on task-parameterized movement learning, Sec. 4: the
//! "double integrator" used with LQT).

use nalgebra::{DMatrix, DVector, SMatrix, SVector};

use crate::error::{ControlError, Result, check_finite};

/// A discrete linear system x_{t+1} = A x_t + B u_t with dynamically sized matrices.
///
/// `a` is n x n, `b` is n x m (n = state dimension, m = control dimension).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearSystem {
    /// State transition matrix A (n x n).
    pub a: DMatrix<f64>,
    /// Control matrix B (n x m).
    pub b: DMatrix<f64>,
}

impl LinearSystem {
    /// A general system from A (n x n) and B (n x m); checks shapes and finiteness.
    pub fn new(a: DMatrix<f64>, b: DMatrix<f64>) -> Result<Self> {
        if a.nrows() == 0 || a.nrows() != a.ncols() {
            return Err(ControlError::Dimension {
                what: "A".into(),
                expected: "square, non-empty".into(),
                got: format!("{}x{}", a.nrows(), a.ncols()),
            });
        }
        if b.nrows() != a.nrows() || b.ncols() == 0 {
            return Err(ControlError::Dimension {
                what: "B".into(),
                expected: format!("{} x m (m >= 1)", a.nrows()),
                got: format!("{}x{}", b.nrows(), b.ncols()),
            });
        }
        check_finite(a.iter(), || "A".into())?;
        check_finite(b.iter(), || "B".into())?;
        Ok(Self { a, b })
    }

    /// Exact discretisation (zero-order hold on the highest derivative) of a chain of integrators
    /// of `order` r in `dim` d dimensions with time step `dt` (seconds).
    ///
    /// The state is [x, x', ..., x^(r-1)] (r blocks of d), the control is the r-th derivative.
    /// Block (i, j) of A is dt^(j-i)/(j-i)! I for j >= i, block i of B is dt^(r-i)/(r-i)! I.
    /// For r = 2: A = [[I, dt I], [0, I]], B = [[dt²/2 I], [dt I]].
    pub fn integrator(dim: usize, order: usize, dt: f64) -> Result<Self> {
        if dim == 0 {
            return Err(ControlError::InvalidParameter {
                name: "dim",
                reason: "must be at least 1".into(),
            });
        }
        if order == 0 {
            return Err(ControlError::InvalidParameter {
                name: "order",
                reason: "must be at least 1".into(),
            });
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "dt",
                reason: format!("must be finite and > 0, got {dt}"),
            });
        }
        let n = dim * order;
        let mut a = DMatrix::zeros(n, n);
        let mut b = DMatrix::zeros(n, dim);
        // coef(k) = dt^k / k!
        let coef = |k: usize| -> f64 {
            let mut c = 1.0;
            for i in 1..=k {
                c *= dt / i as f64;
            }
            c
        };
        for i in 0..order {
            for j in i..order {
                let c = coef(j - i);
                for d in 0..dim {
                    a[(i * dim + d, j * dim + d)] = c;
                }
            }
            let c = coef(order - i);
            for d in 0..dim {
                b[(i * dim + d, d)] = c;
            }
        }
        Ok(Self { a, b })
    }

    /// The default system: a double integrator (order 2) in `dim` dimensions with step `dt`.
    pub fn double_integrator(dim: usize, dt: f64) -> Result<Self> {
        Self::integrator(dim, 2, dt)
    }

    /// State dimension n.
    pub fn state_dim(&self) -> usize {
        self.a.nrows()
    }

    /// Control dimension m.
    pub fn control_dim(&self) -> usize {
        self.b.ncols()
    }

    /// One step: A x + B u.
    pub fn step(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        &self.a * x + &self.b * u
    }

    /// The same system in fixed-size matrices; errors if the sizes are not (N, M).
    pub fn to_fixed<const N: usize, const M: usize>(&self) -> Result<FixedSystem<N, M>> {
        if self.state_dim() != N || self.control_dim() != M {
            return Err(ControlError::FixedSize {
                expected: format!("({N}, {M})"),
                got: format!("({}, {})", self.state_dim(), self.control_dim()),
            });
        }
        Ok(FixedSystem {
            a: SMatrix::from_fn(|i, j| self.a[(i, j)]),
            b: SMatrix::from_fn(|i, j| self.b[(i, j)]),
        })
    }
}

/// A discrete linear system x_{t+1} = A x_t + B u_t with compile-time sizes N (state), M (control).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedSystem<const N: usize, const M: usize> {
    /// State transition matrix A (N x N).
    pub a: SMatrix<f64, N, N>,
    /// Control matrix B (N x M).
    pub b: SMatrix<f64, N, M>,
}

impl<const N: usize, const M: usize> FixedSystem<N, M> {
    /// Exact discretisation of a chain of integrators (see [`LinearSystem::integrator`]) with
    /// dim = M and order = N / M; errors if N is not a multiple of M.
    pub fn integrator(dt: f64) -> Result<Self> {
        if M == 0 || !N.is_multiple_of(M) {
            return Err(ControlError::FixedSize {
                expected: "N a multiple of M".into(),
                got: format!("({N}, {M})"),
            });
        }
        LinearSystem::integrator(M, N / M, dt)?.to_fixed()
    }

    /// One step: A x + B u.
    pub fn step(&self, x: &SVector<f64, N>, u: &SVector<f64, M>) -> SVector<f64, N> {
        self.a * x + self.b * u
    }

    /// The same system with dynamically sized matrices.
    pub fn to_dynamic(&self) -> LinearSystem {
        LinearSystem {
            a: DMatrix::from_fn(N, N, |i, j| self.a[(i, j)]),
            b: DMatrix::from_fn(N, M, |i, j| self.b[(i, j)]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integrator_matches_closed_form() {
        let dt = 0.01;
        let s = LinearSystem::double_integrator(2, dt).unwrap();
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            ],
        );
        let b = DMatrix::from_row_slice(
            4,
            2,
            &[dt * dt / 2.0, 0.0, 0.0, dt * dt / 2.0, dt, 0.0, 0.0, dt],
        );
        assert!((s.a - a).amax() < 1e-15);
        assert!((s.b - b).amax() < 1e-15);
    }

    #[test]
    fn triple_integrator_is_exact_for_constant_jerk() {
        // x(t) = j t^3 / 6 with x, x', x'' = 0 at t = 0: exact after any number of steps.
        let dt = 0.1;
        let s = LinearSystem::integrator(1, 3, dt).unwrap();
        let mut x = DVector::zeros(3);
        let u = DVector::from_element(1, 2.0);
        for _ in 0..10 {
            x = s.step(&x, &u);
        }
        let t: f64 = 1.0;
        assert!((x[0] - 2.0 * t.powi(3) / 6.0).abs() < 1e-12);
        assert!((x[1] - 2.0 * t * t / 2.0).abs() < 1e-12);
        assert!((x[2] - 2.0 * t).abs() < 1e-12);
    }

    #[test]
    fn bad_parameters_are_errors() {
        assert!(LinearSystem::integrator(0, 2, 0.1).is_err());
        assert!(LinearSystem::integrator(2, 0, 0.1).is_err());
        assert!(LinearSystem::integrator(2, 2, f64::NAN).is_err());
        assert!(LinearSystem::integrator(2, 2, -1.0).is_err());
        assert!(LinearSystem::new(DMatrix::zeros(2, 3), DMatrix::zeros(2, 1)).is_err());
        assert!(LinearSystem::new(DMatrix::zeros(2, 2), DMatrix::zeros(3, 1)).is_err());
        let mut a = DMatrix::zeros(2, 2);
        a[(0, 0)] = f64::INFINITY;
        assert!(LinearSystem::new(a, DMatrix::zeros(2, 1)).is_err());
        let s = LinearSystem::double_integrator(2, 0.1).unwrap();
        assert!(s.to_fixed::<4, 2>().is_ok());
        assert!(s.to_fixed::<6, 3>().is_err());
        assert!(FixedSystem::<5, 2>::integrator(0.1).is_err());
    }
}
