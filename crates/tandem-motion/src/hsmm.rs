//! Hidden semi-Markov models: an [`Hmm`] learned by EM plus explicit duration models fitted from
//! the Viterbi paths; the forward variable with and without observations; the state sequence for
//! a horizon; speed scaling.
//!
//! The forward variable follows the explicit-duration recursion of Yu 2010 (§3.1) / Murphy 2002,
//! as used by Calinon 2016 (eq. 12) and pbdlib-python: with `P_i(d)` the duration pmf and
//! `ALPHA_t(i, d)` the probability of being in state i at step t with d further steps to go,
//!
//! ```text
//! ALPHA_0(i, d) = π_i P_i(d) B_0(i)
//! ALPHA_t(i, d) = [ S_{t-1}(i) P_i(d) + ALPHA_{t-1}(i, d+1) ] B_t(i),   S_t(i) = Σ_j ALPHA_t(j, 0) a^d_ji
//! h_t(i) ∝ Σ_d ALPHA_t(i, d)
//! ```
//!
//! with `B_t(i) = 1` for the durations-only variable. The duration support D is bounded by the
//! durations, not by the horizon: mean + 8 standard deviations of the longest state
//! ([`Durations::support_steps`], tail mass below 1e-15; pbdlib's `round(4 T / K)` grows with T and
//! made the recursion quadratic in the horizon), and a horizon shorter than D uses a ring of
//! `horizon` slots with the longer durations lumped into the last one (exact: that mass cannot
//! leave within the horizon). So the cost is O(T K D) time and O(K D) memory besides the output.
//! Implementation: one ring buffer per state (the shift is an index move), a lazy per-state scale
//! for the observation factor, and an O(1) running occupancy, so a step costs one vectorised `axpy`
//! of length D per entered state. Horizons are checked against [`MAX_HORIZON`] and the ring
//! against [`MAX_FORWARD_CELLS`] before anything is allocated.

use crate::demo::{Demo, PackedDemos};
use crate::duration::{DurationKind, Durations};
use crate::error::{MotionError, Result};
use crate::hmm::{EmOptions, EmReport, Hmm};
use crate::layout::Layout;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// Options of [`Hsmm::fit`]: EM options plus the duration model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HsmmOptions {
    /// Baum–Welch options (states, initialisation, regularisation, stopping rule).
    pub em: EmOptions,
    /// Duration density family.
    pub duration_kind: DurationKind,
    /// Added to every duration standard deviation (steps; pbdlib uses 2.0).
    pub dur_reg: f64,
}

impl Default for HsmmOptions {
    fn default() -> Self {
        HsmmOptions {
            em: EmOptions::default(),
            duration_kind: DurationKind::Gaussian,
            dur_reg: 2.0,
        }
    }
}

/// A hidden semi-Markov model: emissions, initial priors and (HMM) transitions in `hmm`,
/// per-state durations in `durations`, and the duration-level transition matrix `trans_d`
/// (no self-transitions except for a final absorbing state).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Hsmm {
    /// The underlying HMM (emissions `mu`/`sigma`, `init_priors`, `trans`).
    pub hmm: Hmm,
    /// Per-state duration densities (steps).
    pub durations: Durations,
    /// Transitions between state segments: `trans_d[(i, j)]` = P(next segment j | segment i ends).
    #[serde(with = "crate::serde_rows::matrix")]
    pub trans_d: DMatrix<f64>,
}

impl Hsmm {
    /// Fits an HSMM: EM on the HMM (see [`Hmm::fit`]), then durations counted on the Viterbi path
    /// of every demo ([`Durations::fit_from_paths`]).
    pub fn fit(demos: &[Demo], layout: &Layout, opts: &HsmmOptions) -> Result<(Hsmm, EmReport)> {
        Self::fit_with_progress(demos, layout, opts, &mut |_, _| {})
    }

    /// As [`Hsmm::fit`], reporting `(iteration, mean log-likelihood per demo)` after each EM step.
    pub fn fit_with_progress(
        demos: &[Demo],
        layout: &Layout,
        opts: &HsmmOptions,
        progress: &mut dyn FnMut(usize, f64),
    ) -> Result<(Hsmm, EmReport)> {
        let packed = PackedDemos::new(demos, layout)?;
        let mut hmm = Hmm::init(&packed, &opts.em)?;
        let report = hmm.em(&packed, &opts.em, progress)?;
        let hsmm = Self::from_hmm(hmm, demos, opts.duration_kind, opts.dur_reg)?;
        Ok((hsmm, report))
    }

    /// Adds durations to a learned HMM from the Viterbi paths of `demos`.
    pub fn from_hmm(hmm: Hmm, demos: &[Demo], kind: DurationKind, dur_reg: f64) -> Result<Hsmm> {
        let paths = demos
            .iter()
            .map(|d| hmm.viterbi(d))
            .collect::<Result<Vec<_>>>()?;
        let (durations, trans_d) =
            Durations::fit_from_paths(&paths, hmm.n_states(), kind, dur_reg)?;
        let h = Hsmm {
            hmm,
            durations,
            trans_d,
        };
        h.validate()?;
        Ok(h)
    }

    /// Checks shapes and values of every parameter.
    pub fn validate(&self) -> Result<()> {
        self.hmm.validate()?;
        let k = self.n_states();
        if self.durations.mu_d.len() != k || self.durations.sigma_d.len() != k {
            return Err(MotionError::DimensionMismatch {
                what: "durations vs states".into(),
                expected: k,
                found: self.durations.mu_d.len().min(self.durations.sigma_d.len()),
            });
        }
        if self.trans_d.nrows() != k || self.trans_d.ncols() != k {
            return Err(MotionError::DimensionMismatch {
                what: "trans_d".into(),
                expected: k,
                found: self.trans_d.nrows(),
            });
        }
        let d = &self.durations;
        if d.mu_d.iter().chain(&d.sigma_d).any(|v| !v.is_finite()) {
            return Err(MotionError::NonFiniteParameter {
                what: "durations".into(),
            });
        }
        d.validate()?;
        if self.trans_d.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(MotionError::NonFiniteParameter {
                what: "trans_d".into(),
            });
        }
        Ok(())
    }

    /// [`Hsmm::validate`] plus what a model *file* must satisfy (see [`Hmm::validate_strict`]):
    /// every row of `trans_d` sums to 1 within [`crate::hmm::PROB_SUM_TOL`].
    pub fn validate_strict(&self) -> Result<()> {
        self.validate()?;
        self.hmm.validate_strict()?;
        for i in 0..self.n_states() {
            let r: f64 = self.trans_d.row(i).sum();
            if (r - 1.0).abs() > crate::hmm::PROB_SUM_TOL {
                return Err(MotionError::InvalidArgument(format!(
                    "trans_d row {i} sums to {r}, not 1"
                )));
            }
        }
        Ok(())
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.hmm.n_states()
    }

    /// The duration support D (steps) of the forward variable at `speed_factor`
    /// ([`Durations::support_steps`] of the scaled durations: mean + 8 standard deviations,
    /// bounded). It does not grow with the horizon, so the forward variable costs
    /// O(horizon x K x D) (`horizon` is kept for the signature; pbdlib's `round(4 T / K)` made the
    /// cost quadratic in the horizon, for tail mass below 1e-15).
    pub fn max_duration(&self, horizon: usize, speed_factor: f64) -> usize {
        let _ = horizon;
        self.durations
            .scaled(speed_factor)
            .unwrap_or_else(|_| self.durations.clone())
            .support_steps()
    }

    /// The forward machinery for `horizon` steps: limits checked before anything is allocated,
    /// then a ring of `min(D, horizon)` slots per state (the mass of durations longer than the
    /// horizon lumped into the last slot, which is exact: it cannot leave within the horizon).
    fn forward_for(&self, horizon: usize, speed_factor: f64) -> Result<ForwardVariable> {
        check_horizon(horizon)?;
        self.validate()?;
        let d = self.max_duration(horizon, speed_factor);
        ForwardVariable::truncated(self, d, d.min(horizon.max(1)), speed_factor)
    }

    /// The HSMM forward variable from durations alone (no observations) for `horizon` steps, with
    /// every duration scaled by `speed_factor` (see [`crate::Speed::duration_factor`]):
    /// a K x horizon matrix whose column t is P(z_t = i), starting from `init_priors`.
    pub fn forward_variable(&self, horizon: usize, speed_factor: f64) -> Result<DMatrix<f64>> {
        self.forward_for(horizon, speed_factor)?.run(horizon, None)
    }

    /// The forward variable with observations: B_t(i) is the emission likelihood of sample t of
    /// `demo` in state i (Yu 2010 eq. 3.1). Column t is P(z_t = i | y_0..y_t).
    pub fn forward_variable_obs(&self, demo: &Demo, speed_factor: f64) -> Result<DMatrix<f64>> {
        let mut fw = self.forward_for(demo.len(), speed_factor)?;
        let logb = self.hmm.emission_loglik(demo)?;
        fw.run(demo.len(), Some(&logb))
    }

    /// The log-likelihood of `demo` under the HSMM (durations scaled by `speed_factor`), from the
    /// forward variable with observations ([`ForwardVariable::loglik`]), nats.
    pub fn loglik_obs(&self, demo: &Demo, speed_factor: f64) -> Result<f64> {
        let mut fw = self.forward_for(demo.len(), speed_factor)?;
        let logb = self.hmm.emission_loglik(demo)?;
        fw.run_with(demo.len(), Some(&logb), &mut |_, _| {})?;
        Ok(fw.loglik())
    }

    /// The most likely state at each of `horizon` steps under the durations-only forward variable
    /// (argmax over states of each column; Calinon 2016 §3.2), with durations scaled by
    /// `speed_factor`.
    pub fn state_sequence(&self, horizon: usize, speed_factor: f64) -> Result<Vec<usize>> {
        let mut fw = self.forward_for(horizon, speed_factor)?;
        let mut seq = Vec::with_capacity(horizon);
        fw.run_with(horizon, None, &mut |_, col| {
            seq.push(
                (0..col.len())
                    .max_by(|&a, &b| col[a].total_cmp(&col[b]))
                    .unwrap_or(0),
            )
        })?;
        Ok(seq)
    }
}

/// The longest horizon (steps) accepted by the forward variable (checked before allocating).
pub const MAX_HORIZON: usize = 10_000_000;

/// The most cells (states x ring slots) the forward variable allocates (2^25: 256 MiB).
pub const MAX_FORWARD_CELLS: usize = 1 << 25;

fn check_horizon(horizon: usize) -> Result<()> {
    if horizon > MAX_HORIZON {
        return Err(MotionError::InvalidArgument(format!(
            "horizon of {horizon} steps exceeds the limit of {MAX_HORIZON} (MAX_HORIZON)"
        )));
    }
    Ok(())
}

/// Argmax over rows of each column.
pub fn argmax_columns(h: &DMatrix<f64>) -> Vec<usize> {
    (0..h.ncols())
        .map(|t| {
            (0..h.nrows())
                .max_by(|&a, &b| h[(a, t)].total_cmp(&h[(b, t)]))
                .unwrap_or(0)
        })
        .collect()
}

/// Reusable state of the HSMM forward recursion (see the module doc). Build once with
/// [`ForwardVariable::new`], call [`ForwardVariable::run`] as often as needed.
#[derive(Clone, Debug)]
pub struct ForwardVariable {
    k: usize,
    d: usize,
    /// Duration pmfs, K x D.
    pd: Vec<f64>,
    priors: Vec<f64>,
    trans_d: Vec<f64>,
    ring: Vec<f64>,
    head: Vec<usize>,
    scale: Vec<f64>,
    occ: Vec<f64>,
    s: Vec<f64>,
    end: Vec<f64>,
    /// log P(y_0..y_t) of the last run with observations (0 without).
    loglik: f64,
}

impl ForwardVariable {
    /// Precomputes the duration pmfs (scaled by `speed_factor`) with maximum duration `d` steps
    /// (the pmf normalised over `0..d`, pbdlib's convention).
    pub fn new(h: &Hsmm, d: usize, speed_factor: f64) -> Result<Self> {
        Self::truncated(h, d, d, speed_factor)
    }

    /// As [`ForwardVariable::new`] with support `d` but a ring of `slots <= d` entries per state:
    /// the pmf mass of durations `slots..d` is lumped into the last slot. Exact for horizons up to
    /// `slots` steps (that mass cannot leave its state within the horizon), and then the cost per
    /// step is O(K x slots).
    pub fn truncated(h: &Hsmm, d: usize, slots: usize, speed_factor: f64) -> Result<Self> {
        h.validate()?;
        if d == 0 || slots == 0 || slots > d {
            return Err(MotionError::InvalidArgument(format!(
                "duration support {d} and ring size {slots} must satisfy 1 <= ring <= support"
            )));
        }
        let k = h.n_states();
        if k.saturating_mul(slots) > MAX_FORWARD_CELLS || d > 10 * MAX_FORWARD_CELLS {
            return Err(MotionError::InvalidArgument(format!(
                "the forward variable would need {k} states x {slots} duration steps, above the \
                 limit of {MAX_FORWARD_CELLS} cells (MAX_FORWARD_CELLS)"
            )));
        }
        let durs = h.durations.scaled(speed_factor)?;
        let mut pd = vec![0.0; k * slots];
        let mut full = vec![0.0; d];
        for i in 0..k {
            durs.pmf_into(i, &mut full);
            let row = &mut pd[i * slots..(i + 1) * slots];
            row.copy_from_slice(&full[..slots]);
            row[slots - 1] += full[slots..].iter().sum::<f64>();
        }
        let d = slots;
        let trans_d = (0..k * k).map(|x| h.trans_d[(x / k, x % k)]).collect();
        Ok(ForwardVariable {
            k,
            d,
            pd,
            priors: h.hmm.init_priors.iter().copied().collect(),
            trans_d,
            ring: vec![0.0; k * d],
            head: vec![0; k],
            scale: vec![1.0; k],
            occ: vec![0.0; k],
            s: vec![0.0; k],
            end: vec![0.0; k],
            loglik: 0.0,
        })
    }

    /// Injects `w * P_i(·)` into state i's ring (logical index d ↦ physical (head + d) mod D).
    #[inline]
    fn inject(&mut self, i: usize, w: f64) {
        let d = self.d;
        let h = self.head[i];
        let ring = &mut self.ring[i * d..(i + 1) * d];
        let pd = &self.pd[i * d..(i + 1) * d];
        let (lo, hi) = ring.split_at_mut(h);
        let (p_hi, p_lo) = pd.split_at(d - h);
        for (r, p) in hi.iter_mut().zip(p_hi) {
            *r += w * p;
        }
        for (r, p) in lo.iter_mut().zip(p_lo) {
            *r += w * p;
        }
    }

    /// Runs `horizon` steps; `logb` (horizon x K, row-major) gives observation log-likelihoods,
    /// `None` for the durations-only variable. Returns the K x horizon matrix of normalised state
    /// probabilities.
    pub fn run(&mut self, horizon: usize, logb: Option<&[f64]>) -> Result<DMatrix<f64>> {
        check_horizon(horizon)?;
        if self.k.saturating_mul(horizon) > MAX_FORWARD_CELLS {
            return Err(MotionError::InvalidArgument(format!(
                "a {} x {horizon} forward-variable matrix is above the limit of {MAX_FORWARD_CELLS} \
                 cells (MAX_FORWARD_CELLS); use ForwardVariable::run_with or Hsmm::state_sequence",
                self.k
            )));
        }
        let mut out = DMatrix::zeros(self.k, horizon);
        self.run_with(horizon, logb, &mut |t, col| {
            out.column_mut(t).copy_from_slice(col)
        })?;
        Ok(out)
    }

    /// The log-likelihood log p(y_0..y_{T-1}) = Σ_t log p(y_t | y_0..y_{t-1}) of the observations
    /// of the last run (the sum of the forward recursion's log normalisers; Rabiner 1989 §V-A's
    /// scaling, for the explicit-duration forward variable of Yu 2010 §3.1); 0 after a run
    /// without observations.
    pub fn loglik(&self) -> f64 {
        self.loglik
    }

    /// As [`ForwardVariable::run`], handing each column (the K state probabilities at step t) to
    /// `f(t, column)` instead of storing the matrix: memory O(K x D) whatever the horizon.
    pub fn run_with(
        &mut self,
        horizon: usize,
        logb: Option<&[f64]>,
        f: &mut dyn FnMut(usize, &[f64]),
    ) -> Result<()> {
        let (k, d) = (self.k, self.d);
        check_horizon(horizon)?;
        if let Some(lb) = logb
            && lb.len() != horizon * k
        {
            return Err(MotionError::DimensionMismatch {
                what: "observation log-likelihoods".into(),
                expected: horizon * k,
                found: lb.len(),
            });
        }
        self.ring.iter_mut().for_each(|v| *v = 0.0);
        self.head.iter_mut().for_each(|v| *v = 0);
        self.scale.iter_mut().for_each(|v| *v = 1.0);
        self.occ.iter_mut().for_each(|v| *v = 0.0);
        self.loglik = 0.0;
        let mut bt = vec![1.0; k];
        for t in 0..horizon {
            let mut shift = 0.0;
            if let Some(lb) = logb {
                let row = &lb[t * k..(t + 1) * k];
                let mx = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if mx.is_finite() {
                    shift = mx;
                }
                for i in 0..k {
                    bt[i] = if mx.is_finite() {
                        (row[i] - mx).exp()
                    } else {
                        1.0
                    };
                }
            }
            if t == 0 {
                for i in 0..k {
                    let w = self.priors[i];
                    if w > 0.0 {
                        self.inject(i, w);
                        self.occ[i] += w;
                    }
                }
            } else {
                // Entering mass S_{t-1}(i) = Σ_j ALPHA_{t-1}(j, 0) a^d_ji, computed before the shift.
                for i in 0..k {
                    self.end[i] = self.ring[i * d + self.head[i]] * self.scale[i];
                }
                for i in 0..k {
                    let mut s = 0.0;
                    for j in 0..k {
                        s += self.end[j] * self.trans_d[j * k + i];
                    }
                    self.s[i] = s;
                }
                for i in 0..k {
                    // Shift: the logical entry 0 leaves; its slot becomes logical D-1 (empty).
                    let h = self.head[i];
                    self.occ[i] -= self.end[i];
                    self.ring[i * d + h] = 0.0;
                    self.head[i] = (h + 1) % d;
                    if self.s[i] > 0.0 {
                        let w = self.s[i] / self.scale[i];
                        self.inject(i, w);
                        self.occ[i] += self.s[i];
                    }
                }
            }
            // Observation factor, lazily on the scale. With observations the occupancy is summed
            // exactly (the running update loses relative precision when most of a state's mass
            // leaves and the rest is then re-weighted by the observations).
            let mut total = 0.0;
            for i in 0..k {
                if logb.is_some() {
                    self.scale[i] *= bt[i];
                    let ring_sum: f64 = self.ring[i * d..(i + 1) * d].iter().sum();
                    self.occ[i] = ring_sum * self.scale[i];
                }
                self.occ[i] = self.occ[i].max(0.0);
                total += self.occ[i];
            }
            if !(total > 0.0 && total.is_finite()) {
                return Err(MotionError::InvalidArgument(format!(
                    "HSMM forward variable vanished at step {t}: no state can explain the observations"
                )));
            }
            // The predicted occupancy sums to 1, so total e^shift = p(y_t | y_0..y_{t-1}).
            self.loglik += total.ln() + shift;
            for i in 0..k {
                self.scale[i] /= total;
                self.occ[i] /= total;
                // Keep the lazy scale in range by folding it into the ring.
                let sc = self.scale[i];
                if !(1e-150..=1e150).contains(&sc) {
                    self.ring[i * d..(i + 1) * d]
                        .iter_mut()
                        .for_each(|v| *v *= sc);
                    self.scale[i] = 1.0;
                    if sc == 0.0 {
                        self.occ[i] = 0.0;
                    }
                }
            }
            f(t, &self.occ);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    fn model(kind: DurationKind) -> Hsmm {
        let hmm = Hmm {
            layout: Layout::euclidean(1).unwrap(),
            init_priors: DVector::from_vec(vec![0.7, 0.2, 0.1]),
            trans: DMatrix::from_row_slice(3, 3, &[0.9, 0.1, 0.0, 0.0, 0.9, 0.1, 0.0, 0.0, 1.0]),
            mu: vec![
                DVector::from_vec(vec![0.0]),
                DVector::from_vec(vec![1.0]),
                DVector::from_vec(vec![2.0]),
            ],
            sigma: vec![DMatrix::from_element(1, 1, 0.3); 3],
        };
        let (mu_d, sigma_d) = match kind {
            DurationKind::Gaussian => (vec![4.0, 6.0, 3.0], vec![1.5, 2.0, 1.0]),
            DurationKind::LogNormal => (vec![1.4, 1.8, 1.1], vec![0.3, 0.4, 0.3]),
        };
        Hsmm {
            hmm,
            durations: Durations {
                kind,
                mu_d,
                sigma_d,
            },
            trans_d: DMatrix::from_row_slice(3, 3, &[0.0, 0.8, 0.2, 0.1, 0.0, 0.9, 0.5, 0.5, 0.0]),
        }
    }

    /// The explicit-duration recursion written out naively (no ring buffer, no lazy scaling), and
    /// the sum of its log normalisers (the log-likelihood of the observations).
    fn naive(h: &Hsmm, d: usize, logb: Option<&[f64]>, t_len: usize) -> (DMatrix<f64>, f64) {
        let k = h.n_states();
        let mut pd = vec![0.0; k * d];
        for i in 0..k {
            h.durations.pmf_into(i, &mut pd[i * d..(i + 1) * d]);
        }
        let b = |t: usize, i: usize| logb.map(|l| l[t * k + i].exp()).unwrap_or(1.0);
        let mut alpha = vec![0.0; k * d];
        let mut out = DMatrix::zeros(k, t_len);
        let mut loglik = 0.0;
        for t in 0..t_len {
            let mut next = vec![0.0; k * d];
            for i in 0..k {
                let s: f64 = if t == 0 {
                    h.hmm.init_priors[i]
                } else {
                    (0..k).map(|j| alpha[j * d] * h.trans_d[(j, i)]).sum()
                };
                for dd in 0..d {
                    let stay = if t > 0 && dd + 1 < d {
                        alpha[i * d + dd + 1]
                    } else {
                        0.0
                    };
                    next[i * d + dd] = (s * pd[i * d + dd] + stay) * b(t, i);
                }
            }
            let total: f64 = next.iter().sum();
            loglik += total.ln();
            next.iter_mut().for_each(|v| *v /= total);
            alpha = next;
            for i in 0..k {
                out[(i, t)] = alpha[i * d..(i + 1) * d].iter().sum();
            }
        }
        (out, loglik)
    }

    #[test]
    fn ring_buffer_forward_matches_naive_recursion() {
        for kind in [DurationKind::Gaussian, DurationKind::LogNormal] {
            let h = model(kind);
            let d = 12;
            let mut fw = ForwardVariable::new(&h, d, 1.0).unwrap();
            let a = fw.run(40, None).unwrap();
            let (n, ll0) = naive(&h, d, None, 40);
            assert!((a - n).abs().max() < 1e-12, "{kind:?} durations only");
            assert!(
                ll0.abs() < 1e-12 && fw.loglik().abs() < 1e-12,
                "{ll0} {}",
                fw.loglik()
            );
            let logb: Vec<f64> = (0..40 * 3)
                .map(|x| -0.5 * (((x / 3) as f64 / 10.0) - (x % 3) as f64).powi(2))
                .collect();
            let a = fw.run(40, Some(&logb)).unwrap();
            let (n, ll) = naive(&h, d, Some(&logb), 40);
            // The log-likelihood is the sum of the normalisers, with the max-shift undone.
            assert!(
                (fw.loglik() - ll).abs() < 1e-9 * ll.abs().max(1.0),
                "{} vs {ll}",
                fw.loglik()
            );
            let diff = (&a - &n).abs();
            let bad = (0..40).find(|&t| diff.column(t).max() > 1e-12);
            assert!(
                bad.is_none(),
                "{kind:?} with observations: first bad step {bad:?} ours {:?} naive {:?}",
                a.column(bad.unwrap_or(0)).iter().collect::<Vec<_>>(),
                n.column(bad.unwrap_or(0)).iter().collect::<Vec<_>>()
            );
        }
    }

    #[test]
    fn lognormal_durations_fit_and_scale() {
        let paths = vec![vec![0; 10], vec![0; 20]];
        let (d, _) = Durations::fit_from_paths(&paths, 1, DurationKind::LogNormal, 0.0).unwrap();
        let m = (10f64.ln() + 20f64.ln()) / 2.0;
        assert!((d.mu_d[0] - m).abs() < 1e-12);
        let s = d.scaled(2.0).unwrap();
        assert!((s.mu_d[0] - m - 2f64.ln()).abs() < 1e-12);
        let mut p = vec![0.0; 50];
        d.pmf_into(0, &mut p);
        assert_eq!(p[0], 0.0);
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
