//! Allocation-free recursive LQT with fixed-size matrices (backward Riccati recursion with a
//! feed-forward term), split into a gain pass and a feed-forward pass.
//!
//! The recursion is the one of [`crate::lqt::lqt_recursive`]:
//! H_t = R + Bᵀ P_{t+1} B, K_t = H_t^-1 Bᵀ P_{t+1} A, P_t = Q_t + Aᵀ P_{t+1} (A − B K_t)
//! (gains: depend only on A, B, Q_t, R), and
//! k_t = H_t^-1 Bᵀ p_{t+1}, p_t = Q_t mu_t + (A − B K_t)ᵀ p_{t+1} (feed-forward: linear in the
//! targets). When only the targets mu_t move (a task frame translates), the gains are reused and
//! only the O(T n²) feed-forward pass is recomputed. Buffers grow to the largest horizon seen and
//! are reused afterwards: no allocation per step or per re-solve.

use nalgebra::{SMatrix, SVector};

use crate::error::{ControlError, Result, check_finite};
use crate::system::FixedSystem;

/// Checks that a fixed-size weight matrix is finite, symmetric and positive semi-definite
/// (`definite = false`) or positive definite (`definite = true`).
pub(crate) fn check_weight_fixed<const N: usize>(
    m: &SMatrix<f64, N, N>,
    definite: bool,
    what: impl Fn() -> String,
) -> Result<()> {
    check_finite(m.iter(), &what)?;
    let kind = if definite {
        "definite"
    } else {
        "semi-definite"
    };
    let scale = m.amax().max(1.0);
    for i in 0..N {
        for j in 0..i {
            if (m[(i, j)] - m[(j, i)]).abs() > 1e-8 * scale {
                return Err(ControlError::NotPositiveDefinite {
                    what: format!("{} (not symmetric at ({i}, {j}))", what()),
                    kind,
                });
            }
        }
    }
    let max_diag = (0..N).map(|i| m[(i, i)].abs()).fold(0.0, f64::max);
    let jitter = if definite {
        0.0
    } else {
        1e-9 * max_diag.max(1e-300)
    };
    let mut shifted = *m;
    for i in 0..N {
        shifted[(i, i)] += jitter;
    }
    if shifted.cholesky().is_some() {
        Ok(())
    } else {
        Err(ControlError::NotPositiveDefinite { what: what(), kind })
    }
}

/// Where one Riccati step writes its results.
struct StepOut<'a, const N: usize, const M: usize> {
    k: &'a mut SMatrix<f64, M, N>,
    acl_t: &'a mut SMatrix<f64, N, N>,
    hinv_bt: &'a mut SMatrix<f64, M, N>,
}

/// One Riccati step for a general (A, B): P_{t+1} -> P_t in place, K_t, (A − B K_t)ᵀ and
/// H_t^-1 Bᵀ into `out`. False if H_t is not positive definite.
fn step_general<const N: usize, const M: usize>(
    sys: &FixedSystem<N, M>,
    r: &SMatrix<f64, M, M>,
    p: &mut SMatrix<f64, N, N>,
    q_t: &SMatrix<f64, N, N>,
    out: StepOut<'_, N, M>,
) -> bool {
    let (a, b) = (&sys.a, &sys.b);
    let bt = b.transpose();
    let pb = *p * b;
    let h = bt * pb + r;
    let Some(chol) = h.cholesky() else {
        return false;
    };
    *out.hinv_bt = chol.solve(&bt);
    let pa = *p * a;
    *out.k = *out.hinv_bt * pa;
    let acl = a - b * *out.k;
    let new_p = q_t + pa.transpose() * acl;
    *out.acl_t = acl.transpose();
    *p = (new_p + new_p.transpose()) * 0.5;
    true
}

/// The same step exploiting the structure of the double integrator A = [[I, dt I], [0, I]],
/// B = [[dt²/2 I], [dt I]] (N = 2M): P A, Aᵀ P A and P B cost O(N²), and
/// P_t = Q_t + Aᵀ P A − (Bᵀ P A)ᵀ K_t.
fn step_double_integrator<const N: usize, const M: usize>(
    sys: &FixedSystem<N, M>,
    r: &SMatrix<f64, M, M>,
    p: &mut SMatrix<f64, N, N>,
    q_t: &SMatrix<f64, N, N>,
    dt: f64,
    out: StepOut<'_, N, M>,
) -> bool {
    let c = 0.5 * dt * dt;
    // P B = c P[:, :M] + dt P[:, M:]
    let pb: SMatrix<f64, N, M> = p.fixed_columns::<M>(0) * c + p.fixed_columns::<M>(M) * dt;
    // H = Bᵀ P B + R
    let h: SMatrix<f64, M, M> = pb.fixed_rows::<M>(0) * c + pb.fixed_rows::<M>(M) * dt + r;
    let Some(chol) = h.cholesky() else {
        return false;
    };
    let hinv = chol.inverse();
    // G = Bᵀ P A = (P B)ᵀ A: the second column block gets dt times the first.
    let mut ga: SMatrix<f64, M, N> = pb.transpose();
    let g1 = ga.fixed_columns::<M>(0).into_owned();
    let mut g2 = ga.fixed_columns_mut::<M>(M);
    g2 += g1 * dt;
    out.k.gemm(1.0, &hinv, &ga, 0.0);
    // P <- Aᵀ P A (in place), then P_t = Q_t + Aᵀ P A − Gᵀ K.
    let c1 = p.fixed_columns::<M>(0).into_owned();
    let mut c2 = p.fixed_columns_mut::<M>(M);
    c2 += c1 * dt;
    let r1 = p.fixed_rows::<M>(0).into_owned();
    let mut r2 = p.fixed_rows_mut::<M>(M);
    r2 += r1 * dt;
    *p += q_t;
    p.gemm_tr(-1.0, &ga, &*out.k, 1.0);
    let pt = p.transpose();
    *p += pt;
    *p *= 0.5;
    // (A − B K)ᵀ
    *out.acl_t = sys.a.transpose();
    for i in 0..N {
        for j in 0..M {
            out.acl_t[(i, j)] -= c * out.k[(j, i)];
            out.acl_t[(i, j + M)] -= dt * out.k[(j, i)];
        }
    }
    // H^-1 Bᵀ = [c H^-1, dt H^-1]
    for i in 0..M {
        for j in 0..M {
            out.hinv_bt[(i, j)] = c * hinv[(i, j)];
            out.hinv_bt[(i, j + M)] = dt * hinv[(i, j)];
        }
    }
    true
}

/// Some(dt) if `sys` is exactly the double integrator with step dt (N = 2M).
fn detect_double_integrator<const N: usize, const M: usize>(
    sys: &FixedSystem<N, M>,
) -> Option<f64> {
    if N != 2 * M || M == 0 {
        return None;
    }
    let dt = sys.a[(0, M)];
    if !(dt.is_finite() && dt > 0.0) {
        return None;
    }
    let reference = FixedSystem::<N, M>::integrator(dt).ok()?;
    let same = |x: f64, y: f64| (x - y).abs() <= 1e-15 * (1.0 + y.abs());
    let a_ok = sys
        .a
        .iter()
        .zip(reference.a.iter())
        .all(|(&x, &y)| same(x, y));
    let b_ok = sys
        .b
        .iter()
        .zip(reference.b.iter())
        .all(|(&x, &y)| same(x, y));
    (a_ok && b_ok).then_some(dt)
}

/// Recursive LQT solver for a state of dimension N and a control of dimension M.
///
/// Typical use: [`Riccati::solve_gains`] with the precisions Q_t, then
/// [`Riccati::solve_feedforward`] with the targets mu_t, then [`Riccati::control`] online
/// (u_t = −K_t x_t + k_t) or [`Riccati::rollout`].
#[derive(Debug, Clone)]
pub struct Riccati<const N: usize, const M: usize> {
    sys: FixedSystem<N, M>,
    r: SMatrix<f64, M, M>,
    /// Some(dt) when (A, B) is exactly the double integrator of step dt (structured fast path).
    integrator_dt: Option<f64>,
    horizon: usize,
    gains_ready: bool,
    ff_ready: bool,
    /// Q_t (symmetrised), t < T.
    q: Vec<SMatrix<f64, N, N>>,
    /// K_t, t < T − 1.
    gain: Vec<SMatrix<f64, M, N>>,
    /// (A − B K_t)ᵀ, t < T − 1.
    acl_t: Vec<SMatrix<f64, N, N>>,
    /// H_t^-1 Bᵀ, t < T − 1.
    hinv_bt: Vec<SMatrix<f64, M, N>>,
    /// k_t, t < T − 1.
    ff: Vec<SVector<f64, M>>,
}

impl<const N: usize, const M: usize> Riccati<N, M> {
    /// A solver for system `sys` with control cost `r` (M x M, symmetric positive definite).
    pub fn new(sys: FixedSystem<N, M>, r: SMatrix<f64, M, M>) -> Result<Self> {
        check_finite(sys.a.iter().chain(sys.b.iter()), || "A or B".into())?;
        check_weight_fixed(&r, true, || "R".into())?;
        Ok(Self {
            sys,
            r: (r + r.transpose()) * 0.5,
            integrator_dt: detect_double_integrator(&sys),
            horizon: 0,
            gains_ready: false,
            ff_ready: false,
            q: Vec::new(),
            gain: Vec::new(),
            acl_t: Vec::new(),
            hinv_bt: Vec::new(),
            ff: Vec::new(),
        })
    }

    /// Pre-allocates buffers for horizons up to `horizon` steps.
    pub fn with_capacity(mut self, horizon: usize) -> Self {
        self.ensure_capacity(horizon);
        self
    }

    fn ensure_capacity(&mut self, horizon: usize) {
        if self.q.len() < horizon {
            self.q.resize(horizon, SMatrix::zeros());
            let h1 = horizon.saturating_sub(1);
            self.gain.resize(h1, SMatrix::zeros());
            self.acl_t.resize(h1, SMatrix::zeros());
            self.hinv_bt.resize(h1, SMatrix::zeros());
            self.ff.resize(h1, SVector::zeros());
        }
    }

    /// The system.
    pub fn system(&self) -> &FixedSystem<N, M> {
        &self.sys
    }

    /// The horizon T (number of states) of the last gain pass (0 before the first).
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Whether both passes have been run and [`Riccati::control`] is meaningful.
    pub fn is_ready(&self) -> bool {
        self.gains_ready && self.ff_ready
    }

    /// Gain pass for precisions Q_t given as a slice (T = `q.len()`). See [`Riccati::solve_gains_with`].
    pub fn solve_gains(&mut self, q: &[SMatrix<f64, N, N>]) -> Result<()> {
        self.solve_gains_with(q.len(), |t| q[t])
    }

    /// Gain pass for a horizon of `horizon` states with Q_t = `q_of(t)` (symmetric positive
    /// semi-definite, N x N). Each distinct consecutive Q_t is validated (finite, symmetric, PSD).
    /// Invalidates the feed-forward pass. O(T N³), no allocation once the buffers are large enough.
    pub fn solve_gains_with(
        &mut self,
        horizon: usize,
        mut q_of: impl FnMut(usize) -> SMatrix<f64, N, N>,
    ) -> Result<()> {
        self.gains_ready = false;
        self.ff_ready = false;
        if horizon == 0 {
            return Err(ControlError::EmptyHorizon { what: "Q" });
        }
        self.ensure_capacity(horizon);
        // Consecutive steps of an HSMM state sequence share Q: validate and symmetrise each
        // distinct one once.
        let mut prev: Option<SMatrix<f64, N, N>> = None;
        for t in 0..horizon {
            let q_t = q_of(t);
            if prev.as_ref() == Some(&q_t) {
                self.q[t] = self.q[t - 1];
                continue;
            }
            check_weight_fixed(&q_t, false, || format!("Q[{t}]"))?;
            self.q[t] = (q_t + q_t.transpose()) * 0.5;
            prev = Some(q_t);
        }
        let mut p = self.q[horizon - 1];
        let integrator_dt = self.integrator_dt;
        for t in (0..horizon - 1).rev() {
            let out = StepOut {
                k: &mut self.gain[t],
                acl_t: &mut self.acl_t[t],
                hinv_bt: &mut self.hinv_bt[t],
            };
            let ok = match integrator_dt {
                Some(dt) => step_double_integrator(&self.sys, &self.r, &mut p, &self.q[t], dt, out),
                None => step_general(&self.sys, &self.r, &mut p, &self.q[t], out),
            };
            if !ok {
                return Err(ControlError::NotPositiveDefinite {
                    what: format!("R + Bᵀ P B at step {t} (check the scale of Q and R)"),
                    kind: "definite",
                });
            }
        }
        check_finite(p.iter(), || {
            "Riccati matrix P_0 (ill-conditioned Q or R)".into()
        })?;
        self.horizon = horizon;
        self.gains_ready = true;
        Ok(())
    }

    /// Feed-forward pass for targets mu_t (one per step of the gain pass). O(T N²).
    pub fn solve_feedforward(&mut self, mu: &[SVector<f64, N>]) -> Result<()> {
        if mu.len() != self.horizon {
            self.ff_ready = false;
            return Err(ControlError::Dimension {
                what: "mu (number of time steps)".into(),
                expected: self.horizon.to_string(),
                got: mu.len().to_string(),
            });
        }
        for (t, m) in mu.iter().enumerate() {
            check_finite(m.iter(), || format!("mu[{t}]"))?;
        }
        let q = &self.q;
        // Borrow-splitting: compute Q_t mu_t in the closure from a local reference.
        let qmu: &dyn Fn(usize) -> SVector<f64, N> = &|t| q[t] * mu[t];
        let (horizon, acl_t, hinv_bt, ff) =
            (self.horizon, &self.acl_t, &self.hinv_bt, &mut self.ff);
        let ok = Self::ff_pass(horizon, 0, acl_t, hinv_bt, ff, qmu);
        self.ff_ready = ok && self.gains_ready;
        if ok {
            Ok(())
        } else {
            Err(ControlError::NonFinite {
                what: "feed-forward terms".into(),
            })
        }
    }

    /// Feed-forward pass with the products Q_t mu_t given directly by `qmu_of(t)` (saves the
    /// products when the caller caches them per HSMM state). Returns an error if the result is
    /// not finite.
    pub fn solve_feedforward_with(
        &mut self,
        qmu_of: impl Fn(usize) -> SVector<f64, N>,
    ) -> Result<()> {
        self.solve_feedforward_from(0, qmu_of)
    }

    /// Like [`Riccati::solve_feedforward_with`] but stops at step `from`: only the feed-forward
    /// terms k_t for t ≥ `from` are recomputed (a receding-horizon re-solve from step `from`).
    pub fn solve_feedforward_from(
        &mut self,
        from: usize,
        qmu_of: impl Fn(usize) -> SVector<f64, N>,
    ) -> Result<()> {
        if !self.gains_ready {
            return Err(ControlError::InvalidParameter {
                name: "feed-forward pass",
                reason: "run the gain pass first".into(),
            });
        }
        let ok = Self::ff_pass(
            self.horizon,
            from,
            &self.acl_t,
            &self.hinv_bt,
            &mut self.ff,
            &qmu_of,
        );
        self.ff_ready = ok;
        if ok {
            Ok(())
        } else {
            Err(ControlError::NonFinite {
                what: "feed-forward terms (targets)".into(),
            })
        }
    }

    fn ff_pass(
        horizon: usize,
        from: usize,
        acl_t: &[SMatrix<f64, N, N>],
        hinv_bt: &[SMatrix<f64, M, N>],
        ff: &mut [SVector<f64, M>],
        qmu_of: &dyn Fn(usize) -> SVector<f64, N>,
    ) -> bool {
        if horizon == 0 {
            return false;
        }
        let mut p = qmu_of(horizon - 1);
        for t in (from.min(horizon - 1)..horizon - 1).rev() {
            ff[t] = hinv_bt[t] * p;
            if t > from {
                p = qmu_of(t) + acl_t[t] * p;
            }
        }
        let first_ok = horizon < 2 || ff[from.min(horizon - 2)].iter().all(|v| v.is_finite());
        first_ok && p.iter().all(|v| v.is_finite())
    }

    /// Gain K_t (t < T − 1); the last one is used beyond the end.
    pub fn gain(&self, t: usize) -> &SMatrix<f64, M, N> {
        &self.gain[t.min(self.horizon.saturating_sub(2))]
    }

    /// Feed-forward term k_t (t < T − 1); the last one is used beyond the end.
    pub fn feedforward(&self, t: usize) -> &SVector<f64, M> {
        &self.ff[t.min(self.horizon.saturating_sub(2))]
    }

    /// The optimal control at step t for state x: u_t = −K_t x + k_t. Zero if the solver is not
    /// ready or the horizon has a single step; steps past the end reuse the last gains.
    pub fn control(&self, t: usize, x: &SVector<f64, N>) -> SVector<f64, M> {
        if !self.is_ready() || self.horizon < 2 {
            return SVector::zeros();
        }
        let t = t.min(self.horizon - 2);
        self.ff[t] - self.gain[t] * x
    }

    /// Rolls the closed loop out from `x0`: fills `xs[0..T]` and `us[0..T-1]` (as many as fit).
    pub fn rollout(
        &self,
        x0: &SVector<f64, N>,
        xs: &mut [SVector<f64, N>],
        us: &mut [SVector<f64, M>],
    ) {
        let mut x = *x0;
        for t in 0..self.horizon {
            if t < xs.len() {
                xs[t] = x;
            }
            if t + 1 == self.horizon {
                break;
            }
            let u = self.control(t, &x);
            if t < us.len() {
                us[t] = u;
            }
            x = self.sys.step(&x, &u);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lqt::{lqt_batch, lqt_recursive};
    use nalgebra::{DMatrix, DVector};

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn fixed_matches_dynamic_and_batch() {
        let sys = FixedSystem::<4, 2>::integrator(0.05).unwrap();
        let t_len = 50;
        let mu: Vec<SVector<f64, 4>> = (0..t_len)
            .map(|t| SVector::from([(t as f64 * 0.1).sin(), 1.0, 0.0, 0.0]))
            .collect();
        let q: Vec<SMatrix<f64, 4, 4>> = (0..t_len)
            .map(|t| {
                let mut m = SMatrix::<f64, 4, 4>::identity() * if t < 25 { 10.0 } else { 100.0 };
                m[(2, 2)] = 0.0;
                m[(3, 3)] = 0.0;
                m
            })
            .collect();
        let r = SMatrix::<f64, 2, 2>::identity() * 1e-2;
        let x0 = SVector::from([0.0, 0.0, 0.5, 0.0]);
        let mut ric = Riccati::new(sys, r).unwrap();
        ric.solve_gains(&q).unwrap();
        ric.solve_feedforward(&mu).unwrap();
        let mut xs = vec![SVector::zeros(); t_len];
        let mut us = vec![SVector::zeros(); t_len - 1];
        ric.rollout(&x0, &mut xs, &mut us);
        let dsys = sys.to_dynamic();
        let dmu: Vec<DVector<f64>> = mu
            .iter()
            .map(|m| DVector::from_column_slice(m.as_slice()))
            .collect();
        let dq: Vec<DMatrix<f64>> = q
            .iter()
            .map(|m| DMatrix::from_column_slice(4, 4, m.as_slice()))
            .collect();
        let dr = DMatrix::from_column_slice(2, 2, r.as_slice());
        let dx0 = DVector::from_column_slice(x0.as_slice());
        let b = lqt_batch(&dsys, &dmu, &dq, &dr, &dx0).unwrap();
        let rec = lqt_recursive(&dsys, &dmu, &dq, &dr, &dx0).unwrap();
        for t in 0..t_len {
            for i in 0..4 {
                assert!((xs[t][i] - b.x[t][i]).abs() < 1e-9);
                assert!((xs[t][i] - rec.x[t][i]).abs() < 1e-11);
            }
        }
        // Feed-forward only after moving the targets equals a full re-solve.
        let mu2: Vec<SVector<f64, 4>> = mu
            .iter()
            .map(|m| m + SVector::from([0.3, -0.2, 0.0, 0.0]))
            .collect();
        ric.solve_feedforward(&mu2).unwrap();
        let mut full = Riccati::new(sys, r).unwrap();
        full.solve_gains(&q).unwrap();
        full.solve_feedforward(&mu2).unwrap();
        for t in 0..t_len - 1 {
            assert!((ric.feedforward(t) - full.feedforward(t)).amax() < 1e-12);
        }
    }

    #[test]
    fn structured_and_general_steps_agree() {
        // A damped double integrator takes the general path; the plain one the structured path.
        let plain = FixedSystem::<6, 3>::integrator(0.02).unwrap();
        assert!(detect_double_integrator(&plain).is_some());
        let mut damped = plain;
        damped.a[(3, 3)] = 0.99;
        assert!(detect_double_integrator(&damped).is_none());
        let r = SMatrix::<f64, 3, 3>::identity() * 1e-3;
        let q: Vec<SMatrix<f64, 6, 6>> = (0..80)
            .map(|t| {
                let mut m = SMatrix::<f64, 6, 6>::identity() * (1.0 + (t / 20) as f64);
                m[(0, 4)] = 0.3;
                m[(4, 0)] = 0.3;
                m
            })
            .collect();
        let mut fast = Riccati::new(plain, r).unwrap();
        fast.solve_gains(&q).unwrap();
        let mut slow = Riccati::new(plain, r).unwrap();
        slow.integrator_dt = None;
        slow.solve_gains(&q).unwrap();
        for t in 0..79 {
            let scale = 1.0 + slow.gain(t).amax();
            assert!(
                (fast.gain(t) - slow.gain(t)).amax() < 1e-10 * scale,
                "step {t}"
            );
            assert!((fast.acl_t[t] - slow.acl_t[t]).amax() < 1e-10 * scale);
            assert!((fast.hinv_bt[t] - slow.hinv_bt[t]).amax() < 1e-12);
        }
        let mut general = Riccati::new(damped, r).unwrap();
        general.solve_gains(&q).unwrap();
        let dq: Vec<DMatrix<f64>> = q
            .iter()
            .map(|m| DMatrix::from_column_slice(6, 6, m.as_slice()))
            .collect();
        let dmu = vec![DVector::from_element(6, 0.5); 80];
        let dr = DMatrix::from_column_slice(3, 3, r.as_slice());
        let rec = lqt_recursive(&damped.to_dynamic(), &dmu, &dq, &dr, &DVector::zeros(6)).unwrap();
        for t in 0..79 {
            let g = DMatrix::from_column_slice(3, 6, general.gain(t).as_slice());
            assert!((g - &rec.gains[t]).amax() < 1e-9);
        }
    }

    #[test]
    fn bad_weights_are_errors_and_control_stays_finite() {
        let sys = FixedSystem::<2, 1>::integrator(0.1).unwrap();
        assert!(Riccati::new(sys, SMatrix::<f64, 1, 1>::new(0.0)).is_err());
        assert!(Riccati::new(sys, SMatrix::<f64, 1, 1>::new(f64::NAN)).is_err());
        let mut ric = Riccati::new(sys, SMatrix::<f64, 1, 1>::new(1.0)).unwrap();
        assert!(ric.solve_gains(&[]).is_err());
        let bad = SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, -1.0);
        assert!(ric.solve_gains(&[bad; 3]).is_err());
        assert!(!ric.is_ready());
        let u = ric.control(0, &SVector::from([1.0, 2.0]));
        assert_eq!(u, SVector::<f64, 1>::zeros());
        ric.solve_gains(&[SMatrix::identity(); 3]).unwrap();
        assert!(ric.solve_feedforward(&[SVector::zeros(); 2]).is_err());
        assert!(
            ric.solve_feedforward(&[SVector::from([f64::NAN, 0.0]); 3])
                .is_err()
        );
    }
}
