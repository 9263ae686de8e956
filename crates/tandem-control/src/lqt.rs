//! Linear quadratic tracking (LQT) with dynamically sized matrices: the batch solver (lifted least
//! squares) and a reference recursive solver (backward Riccati recursion with feed-forward term).
//!
//! Problem (Calinon 2016, "A tutorial on task-parameterized movement learning and retrieval",
//! Sec. 4, and the RCFS notes on LQT): minimise
//!
//! c = Σ_{t=0}^{T-1} (x_t − mu_t)ᵀ Q_t (x_t − mu_t) + Σ_{t=0}^{T-2} u_tᵀ R u_t
//!
//! subject to x_{t+1} = A x_t + B u_t and a given x_0. With an HSMM, mu_t and Q_t = sigma_{s_t}^-1
//! are the mean and precision of the state s_t active at step t. Q_t may be singular (partial
//! targets, e.g. position only); R must be positive definite. T states, T − 1 controls.
//!
//! For the allocation-free fixed-size solver used online see [`crate::riccati::Riccati`].

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

use crate::error::{ControlError, Result, check_finite};
use crate::system::LinearSystem;

/// The solution of an LQT problem.
#[derive(Debug, Clone, PartialEq)]
pub struct LqtSolution {
    /// Optimal states x_0 .. x_{T-1} (T vectors of dimension n).
    pub x: Vec<DVector<f64>>,
    /// Optimal controls u_0 .. u_{T-2} (T − 1 vectors of dimension m).
    pub u: Vec<DVector<f64>>,
    /// Feedback gains K_t (m x n), t = 0 .. T−2, of the law u_t = −K_t x_t + k_t
    /// (empty for the batch solver).
    pub gains: Vec<DMatrix<f64>>,
    /// Feed-forward terms k_t (m), t = 0 .. T−2 (empty for the batch solver).
    pub feedforward: Vec<DVector<f64>>,
    /// The value of the cost c at the solution.
    pub cost: f64,
}

/// Relative tolerance for the symmetry of weight matrices.
const SYM_TOL: f64 = 1e-8;

/// Checks that `m` is finite, symmetric and positive semi-definite (`definite = false`) or
/// positive definite (`definite = true`). Cost: one small Cholesky factorisation.
pub(crate) fn check_weight(
    m: &DMatrix<f64>,
    definite: bool,
    what: impl Fn() -> String,
) -> Result<()> {
    check_finite(m.iter(), &what)?;
    let scale = m.amax().max(1.0);
    let n = m.nrows();
    for i in 0..n {
        for j in 0..i {
            if (m[(i, j)] - m[(j, i)]).abs() > SYM_TOL * scale {
                return Err(ControlError::NotPositiveDefinite {
                    what: format!("{} (not symmetric at ({i}, {j}))", what()),
                    kind: if definite {
                        "definite"
                    } else {
                        "semi-definite"
                    },
                });
            }
        }
    }
    let max_diag = (0..n).map(|i| m[(i, i)].abs()).fold(0.0, f64::max);
    let jitter = if definite {
        0.0
    } else {
        1e-9 * max_diag.max(1e-300)
    };
    let mut shifted = m.clone();
    for i in 0..n {
        shifted[(i, i)] += jitter;
    }
    let ok = definite_min_diag(&shifted, definite) && Cholesky::new(shifted).is_some();
    if ok {
        Ok(())
    } else {
        Err(ControlError::NotPositiveDefinite {
            what: what(),
            kind: if definite {
                "definite"
            } else {
                "semi-definite"
            },
        })
    }
}

fn definite_min_diag(m: &DMatrix<f64>, definite: bool) -> bool {
    !definite || (0..m.nrows()).all(|i| m[(i, i)] > 0.0)
}

/// Validates an LQT problem; returns the horizon T.
pub(crate) fn validate(
    sys: &LinearSystem,
    mu: &[DVector<f64>],
    q: &[DMatrix<f64>],
    r: &DMatrix<f64>,
    x0: &DVector<f64>,
) -> Result<usize> {
    let (n, m) = (sys.state_dim(), sys.control_dim());
    let t_len = mu.len();
    if t_len == 0 {
        return Err(ControlError::EmptyHorizon { what: "mu" });
    }
    if q.len() != t_len {
        return Err(ControlError::Dimension {
            what: "Q (number of time steps)".into(),
            expected: format!("{t_len} (as many as mu)"),
            got: q.len().to_string(),
        });
    }
    if x0.len() != n {
        return Err(ControlError::Dimension {
            what: "x0".into(),
            expected: n.to_string(),
            got: x0.len().to_string(),
        });
    }
    check_finite(x0.iter(), || "x0".into())?;
    if r.nrows() != m || r.ncols() != m {
        return Err(ControlError::Dimension {
            what: "R".into(),
            expected: format!("{m}x{m}"),
            got: format!("{}x{}", r.nrows(), r.ncols()),
        });
    }
    check_weight(r, true, || "R".into())?;
    for (t, (mu_t, q_t)) in mu.iter().zip(q).enumerate() {
        if mu_t.len() != n {
            return Err(ControlError::Dimension {
                what: format!("mu[{t}]"),
                expected: n.to_string(),
                got: mu_t.len().to_string(),
            });
        }
        check_finite(mu_t.iter(), || format!("mu[{t}]"))?;
        if q_t.nrows() != n || q_t.ncols() != n {
            return Err(ControlError::Dimension {
                what: format!("Q[{t}]"),
                expected: format!("{n}x{n}"),
                got: format!("{}x{}", q_t.nrows(), q_t.ncols()),
            });
        }
        // Consecutive steps of an HSMM sequence often share Q: check each distinct one once.
        if t == 0 || q_t != &q[t - 1] {
            check_weight(q_t, false, || format!("Q[{t}]"))?;
        }
    }
    Ok(t_len)
}

/// The LQT cost c of a trajectory (states `x`, controls `u`), see the module doc.
pub fn lqt_cost(
    x: &[DVector<f64>],
    u: &[DVector<f64>],
    mu: &[DVector<f64>],
    q: &[DMatrix<f64>],
    r: &DMatrix<f64>,
) -> f64 {
    let mut c = 0.0;
    for ((x_t, mu_t), q_t) in x.iter().zip(mu).zip(q) {
        let e = x_t - mu_t;
        c += e.dot(&(q_t * &e));
    }
    for u_t in u {
        c += u_t.dot(&(r * u_t));
    }
    c
}

fn rollout(sys: &LinearSystem, x0: &DVector<f64>, u: &[DVector<f64>]) -> Vec<DVector<f64>> {
    let mut x = Vec::with_capacity(u.len() + 1);
    x.push(x0.clone());
    for u_t in u {
        let next = sys.step(x.last().unwrap_or(x0), u_t);
        x.push(next);
    }
    x
}

/// Batch LQT by lifted least squares (Calinon 2016, Eq. 40-ish "batch" form):
/// x = Sx x0 + Su u, u = (Suᵀ Q Su + R)^-1 Suᵀ Q (mu − Sx x0), solved with a Cholesky factor.
///
/// `mu` and `q` have one entry per time step (T ≥ 1), `r` is the m x m control cost, `x0` the
/// initial state. The normal matrix Suᵀ Q Su is assembled from the block-Toeplitz structure of
/// Su (O(T n³ + T² m² n) instead of O(T³ n m²)); the cost is then dominated by the dense Cholesky
/// factorisation of the (T−1) m square normal matrix. Returns states, controls and cost (no gains).
pub fn lqt_batch(
    sys: &LinearSystem,
    mu: &[DVector<f64>],
    q: &[DMatrix<f64>],
    r: &DMatrix<f64>,
    x0: &DVector<f64>,
) -> Result<LqtSolution> {
    let t_len = validate(sys, mu, q, r, x0)?;
    let (n, m) = (sys.state_dim(), sys.control_dim());
    if t_len == 1 {
        let x = vec![x0.clone()];
        let cost = lqt_cost(&x, &[], mu, q, r);
        return Ok(LqtSolution {
            x,
            u: vec![],
            gains: vec![],
            feedforward: vec![],
            cost,
        });
    }
    let nu = m * (t_len - 1);
    // A^k B for k = 0 .. T-2 (the blocks of Su: block (t, s) = A^{t-1-s} B for s < t).
    let mut powers: Vec<DMatrix<f64>> = Vec::with_capacity(t_len - 1);
    powers.push(sys.b.clone());
    for k in 1..t_len - 1 {
        let next = &sys.a * &powers[k - 1];
        powers.push(next);
    }
    // The normal matrix H = Suᵀ Q Su + blockdiag(R) and g = Suᵀ Q (mu − Sx x0) without forming
    // Su: with Z_s = Σ_{t>s} (A^{t-1-s})ᵀ Q_t A^{t-1-s} (Z_{T-1} = 0, Z_s = Q_{s+1} + Aᵀ Z_{s+1} A)
    // block (s1, s2), s1 <= s2, of Suᵀ Q Su is (A^{s2-s1} B)ᵀ Z_{s2} B; likewise
    // g_s = Bᵀ z_s with z_s = Q_{s+1} e_{s+1} + Aᵀ z_{s+1}, e_t = mu_t − A^t x0.
    let mut e: Vec<DVector<f64>> = Vec::with_capacity(t_len);
    let mut ax = x0.clone();
    for mu_t in mu {
        e.push(mu_t - &ax);
        ax = &sys.a * &ax;
    }
    let at = sys.a.transpose();
    let bt = sys.b.transpose();
    let mut h = DMatrix::<f64>::zeros(nu, nu);
    let mut g = DVector::<f64>::zeros(nu);
    let mut z = DMatrix::<f64>::zeros(n, n);
    let mut zv = DVector::<f64>::zeros(n);
    for s2 in (0..t_len - 1).rev() {
        z = &q[s2 + 1] + &at * &z * &sys.a;
        zv = &q[s2 + 1] * &e[s2 + 1] + &at * &zv;
        let zb = &z * &sys.b; // n x m
        g.rows_mut(s2 * m, m).copy_from(&(&bt * &zv));
        for s1 in 0..=s2 {
            // Upper block (s1, s2) = (A^{s2-s1} B)ᵀ Z_{s2} B (m x m, no allocation).
            h.view_mut((s1 * m, s2 * m), (m, m))
                .gemm_tr(1.0, &powers[s2 - s1], &zb, 0.0);
        }
        let mut d = h.view_mut((s2 * m, s2 * m), (m, m));
        d += r;
    }
    // Mirror the upper triangle (the Cholesky factorisation reads the lower one).
    for j in 0..nu {
        for i in j + 1..nu {
            h[(i, j)] = h[(j, i)];
        }
    }
    let chol = Cholesky::<f64, Dyn>::new(h).ok_or_else(|| ControlError::NotPositiveDefinite {
        what: "Suᵀ Q Su + R (batch normal matrix; check the scale of Q and R)".into(),
        kind: "definite",
    })?;
    let u_all = chol.solve(&g);
    check_finite(u_all.iter(), || {
        "batch LQT controls (ill-conditioned problem)".into()
    })?;
    let u: Vec<DVector<f64>> = (0..t_len - 1)
        .map(|s| u_all.rows(s * m, m).into_owned())
        .collect();
    let x = rollout(sys, x0, &u);
    let cost = lqt_cost(&x, &u, mu, q, r);
    Ok(LqtSolution {
        x,
        u,
        gains: vec![],
        feedforward: vec![],
        cost,
    })
}

/// Recursive LQT (backward Riccati recursion with a feed-forward term) for any dimension, with
/// dynamically sized matrices (allocates; for online use prefer [`crate::riccati::Riccati`]).
///
/// With V_t(x) = xᵀ P_t x − 2 p_tᵀ x + const, P_{T-1} = Q_{T-1}, p_{T-1} = Q_{T-1} mu_{T-1}, and for
/// t = T−2 .. 0: H_t = R + Bᵀ P_{t+1} B, K_t = H_t^-1 Bᵀ P_{t+1} A, k_t = H_t^-1 Bᵀ p_{t+1},
/// P_t = Q_t + Aᵀ P_{t+1} (A − B K_t), p_t = Q_t mu_t + (A − B K_t)ᵀ p_{t+1}.
/// The optimal control is u_t = −K_t x_t + k_t.
pub fn lqt_recursive(
    sys: &LinearSystem,
    mu: &[DVector<f64>],
    q: &[DMatrix<f64>],
    r: &DMatrix<f64>,
    x0: &DVector<f64>,
) -> Result<LqtSolution> {
    let t_len = validate(sys, mu, q, r, x0)?;
    let (a, b) = (&sys.a, &sys.b);
    let sym = |m: &DMatrix<f64>| (m + m.transpose()) * 0.5;
    let mut p_mat = sym(&q[t_len - 1]);
    let mut p_vec = &p_mat * &mu[t_len - 1];
    let mut gains = vec![DMatrix::zeros(0, 0); t_len - 1];
    let mut feedforward = vec![DVector::zeros(0); t_len - 1];
    let bt = b.transpose();
    for t in (0..t_len - 1).rev() {
        let h = &bt * &p_mat * b + r;
        let chol = Cholesky::new(h).ok_or_else(|| ControlError::NotPositiveDefinite {
            what: format!("R + Bᵀ P B at step {t}"),
            kind: "definite",
        })?;
        let hinv_bt = chol.solve(&bt);
        let pa = &p_mat * a;
        let k = &hinv_bt * &pa;
        let kff = &hinv_bt * &p_vec;
        let acl = a - b * &k;
        let q_t = sym(&q[t]);
        let new_p = &q_t + pa.transpose() * &acl;
        p_vec = &q_t * &mu[t] + acl.transpose() * &p_vec;
        p_mat = sym(&new_p);
        gains[t] = k;
        feedforward[t] = kff;
    }
    let mut x = Vec::with_capacity(t_len);
    let mut u = Vec::with_capacity(t_len - 1);
    x.push(x0.clone());
    for t in 0..t_len - 1 {
        let u_t = &feedforward[t] - &gains[t] * &x[t];
        let next = sys.step(&x[t], &u_t);
        u.push(u_t);
        x.push(next);
    }
    check_finite(x.iter().flat_map(|v| v.iter()), || {
        "recursive LQT states (ill-conditioned problem)".into()
    })?;
    let cost = lqt_cost(&x, &u, mu, q, r);
    Ok(LqtSolution {
        x,
        u,
        gains,
        feedforward,
        cost,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    type Problem = (
        LinearSystem,
        Vec<DVector<f64>>,
        Vec<DMatrix<f64>>,
        DMatrix<f64>,
        DVector<f64>,
    );

    fn problem(t_len: usize) -> Problem {
        let sys = LinearSystem::double_integrator(2, 0.01).unwrap();
        let mu: Vec<_> = (0..t_len)
            .map(|t| {
                let s = t as f64 / t_len as f64;
                DVector::from_vec(vec![s.cos(), s.sin(), 0.0, 0.0])
            })
            .collect();
        let q: Vec<_> = (0..t_len)
            .map(|t| {
                let mut m = DMatrix::<f64>::identity(4, 4) * (100.0 + t as f64);
                m[(0, 1)] = 10.0;
                m[(1, 0)] = 10.0;
                m[(2, 2)] = 1.0;
                m[(3, 3)] = 1.0;
                m
            })
            .collect();
        let r = DMatrix::identity(2, 2) * 1e-3;
        let x0 = DVector::from_vec(vec![0.5, -0.2, 0.1, 0.0]);
        (sys, mu, q, r, x0)
    }

    #[test]
    fn batch_and_recursive_agree() {
        let (sys, mu, q, r, x0) = problem(60);
        let b = lqt_batch(&sys, &mu, &q, &r, &x0).unwrap();
        let rec = lqt_recursive(&sys, &mu, &q, &r, &x0).unwrap();
        for (xb, xr) in b.x.iter().zip(&rec.x) {
            assert!((xb - xr).amax() < 1e-9, "{}", (xb - xr).amax());
        }
        assert!((b.cost - rec.cost).abs() < 1e-9 * b.cost.max(1.0));
    }

    #[test]
    fn solution_is_a_minimum() {
        // Perturbing the optimal controls can only raise the cost.
        let (sys, mu, q, r, x0) = problem(30);
        let s = lqt_batch(&sys, &mu, &q, &r, &x0).unwrap();
        for k in 0..s.u.len() {
            let mut u = s.u.clone();
            u[k][0] += 0.1;
            let x = rollout(&sys, &x0, &u);
            assert!(lqt_cost(&x, &u, &mu, &q, &r) > s.cost);
        }
    }

    #[test]
    fn partial_targets_position_only() {
        let (sys, mu, mut q, r, x0) = problem(80);
        for q_t in q.iter_mut() {
            *q_t = DMatrix::zeros(4, 4);
            q_t[(0, 0)] = 1e4;
            q_t[(1, 1)] = 1e4;
        }
        let b = lqt_batch(&sys, &mu, &q, &r, &x0).unwrap();
        let rec = lqt_recursive(&sys, &mu, &q, &r, &x0).unwrap();
        for (xb, xr) in b.x.iter().zip(&rec.x) {
            assert!((xb - xr).amax() < 1e-8);
        }
        // Position converges to the moving target.
        let last = b.x.last().unwrap();
        assert!((last[0] - mu[79][0]).abs() < 0.05);
    }

    #[test]
    fn bad_input_is_an_error() {
        let (sys, mu, q, r, x0) = problem(10);
        assert!(matches!(
            lqt_batch(&sys, &[], &[], &r, &x0),
            Err(ControlError::EmptyHorizon { .. })
        ));
        assert!(lqt_recursive(&sys, &[], &[], &r, &x0).is_err());
        let mut qn = q.clone();
        qn[3][(0, 0)] = f64::NAN;
        assert!(matches!(
            lqt_batch(&sys, &mu, &qn, &r, &x0),
            Err(ControlError::NonFinite { .. })
        ));
        let mut qneg = q.clone();
        qneg[5][(0, 0)] = -5.0;
        let e = lqt_recursive(&sys, &mu, &qneg, &r, &x0).unwrap_err();
        assert!(e.to_string().contains("Q[5]"), "{e}");
        let mut qasym = q.clone();
        qasym[2][(0, 3)] = 7.0;
        assert!(lqt_batch(&sys, &mu, &qasym, &r, &x0).is_err());
        let r0 = DMatrix::zeros(2, 2);
        assert!(lqt_batch(&sys, &mu, &q, &r0, &x0).is_err());
        assert!(lqt_batch(&sys, &mu, &q[..9], &r, &x0).is_err());
        let mut mun = mu.clone();
        mun[0][1] = f64::INFINITY;
        assert!(lqt_recursive(&sys, &mun, &q, &r, &x0).is_err());
        let s1 = lqt_batch(&sys, &mu[..1], &q[..1], &r, &x0).unwrap();
        assert_eq!(s1.x.len(), 1);
        assert!(s1.u.is_empty());
    }
}
