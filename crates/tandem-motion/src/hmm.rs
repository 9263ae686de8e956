//! Hidden Markov models with Gaussian emissions on a feature [`Layout`]: initialisation (k-bins,
//! k-means++), Baum–Welch EM with the scaled forward–backward recursions, Viterbi, log-likelihood.
//!
//! References: Rabiner, "A tutorial on hidden Markov models and selected applications in speech
//! recognition", Proc. IEEE 77(2), 1989 (scaled forward-backward, eqs. 91-92; re-estimation,
//! eqs. 40 and 53); Calinon 2016 (task-parameterized models, k-bins initialisation).
//! The conventions of the reference implementation pbdlib-python (see `shared/golden/README.md`)
//! are followed where they affect numbers: k-bins transition matrix, regularisation added at each
//! M-step, log-likelihood taken in the E-step, stopping rule.

use crate::demo::{Demo, PackedDemos};
use crate::error::{MotionError, Result};
use crate::gaussian::{LN_2PI, make_spd, symmetrize};
use crate::layout::{Layout, Segment, unit};
use crate::quaternion::weighted_mean;
use nalgebra::{DMatrix, DVector, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// How the first model is built before EM.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// Time bins: each demo is cut into K equal bins (`round(linspace(0, T, K+1))`, ties to even);
    /// state i takes the pooled samples of bin i (Calinon 2016 §3; pbdlib `init_hmm_kbins`).
    KBins,
    /// k-means++ seeding (Arthur & Vassilvitskii 2007) and Lloyd iterations on all samples; the
    /// transitions and initial priors are counted from the cluster labels (add-one smoothing).
    KMeans {
        /// Seed of the random generator (reproducible).
        seed: u64,
    },
}

/// Shape constraint applied to every covariance at each M-step.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CovarianceStructure {
    /// Full covariances.
    Full,
    /// Diagonal covariances.
    Diagonal,
    /// Block-diagonal covariances with these block sizes (tangent coordinates, summing to the
    /// tangent dimension). Used for task-parameterized models whose likelihood is the product over
    /// frames (Calinon 2016, eq. 7): one block per frame.
    BlockDiagonal(Vec<usize>),
}

/// Options of Baum–Welch EM.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EmOptions {
    /// Number of hidden states K.
    pub n_states: usize,
    /// Initialisation.
    pub init: Init,
    /// Maximum number of EM iterations.
    pub max_iter: usize,
    /// EM stops at the first iteration index `it >= min_iter` (0-based) whose mean per-demo
    /// log-likelihood rose by less than `tol` over the previous iteration's (pbdlib's rule with
    /// `it > 2` for `min_iter = 3`).
    pub min_iter: usize,
    /// Convergence threshold on the gain of the mean per-demo log-likelihood (nats).
    pub tol: f64,
    /// Added to the diagonal of every covariance at each M-step (variance units; pbdlib's
    /// `reg = 1e-2` as a standard deviation is `1e-4` here).
    pub reg: f64,
    /// Added to the diagonal of the initial covariances.
    pub init_reg: f64,
    /// Covariance shape.
    pub covariance: CovarianceStructure,
    /// Transition re-estimation formula.
    pub trans_update: TransUpdate,
}

/// Which transition re-estimation formula the M-step uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TransUpdate {
    /// The Baum–Welch update `a_ij = Σ_t ξ_t(i,j) / Σ_t γ_t(i)` (Rabiner 1989 eq. 40b): rows
    /// sum to one. The default.
    #[default]
    Rabiner,
    /// The reference implementation's numerics: pbdlib-python divides the (K, K) matrix of
    /// `Σ_t ξ_t(i,j)` by the (K,) vector `Σ_t γ_t` with NumPy broadcasting, i.e. by `Σ_t γ_t(j)`
    /// (column-wise), so rows do not sum to one. Only for reproducing its figures: on letter C it
    /// stops at iteration 55 at -1562.065 per demo, where the correct update reaches -1561.85
    /// after 68 iterations.
    PbdlibCompat,
}

impl Default for EmOptions {
    fn default() -> Self {
        EmOptions {
            n_states: 5,
            init: Init::KBins,
            max_iter: 200,
            min_iter: 3,
            tol: 1e-4,
            reg: 1e-4,
            init_reg: 1e-8,
            covariance: CovarianceStructure::Full,
            trans_update: TransUpdate::Rabiner,
        }
    }
}

/// Relative tolerance of the symmetry check of covariances in model files
/// ([`Hmm::validate_strict`]).
pub const SYMMETRY_TOL: f64 = 1e-12;

/// Tolerance on probability vectors summing to 1 in model files ([`Hmm::validate_strict`]).
pub const PROB_SUM_TOL: f64 = 1e-6;

/// What EM did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EmReport {
    /// Number of EM iterations run (E-step + M-step each).
    pub iterations: usize,
    /// True when the stopping rule fired before `max_iter`: the last gain was below `tol`.
    pub converged: bool,
    /// Mean per-demo log-likelihood of each iteration's E-step (nats).
    pub loglik_history: Vec<f64>,
    /// The tolerance of the stopping rule (nats per demo, [`EmOptions::tol`]).
    pub tol: f64,
    /// The gain of the mean per-demo log-likelihood at the last iteration (nats; `None` with
    /// fewer than two iterations). EM converged to `tol` iff it is below `tol` after `min_iter`.
    pub last_gain: Option<f64>,
}

impl EmReport {
    /// A one-line account: iterations, converged or not, last gain against the tolerance.
    pub fn describe(&self) -> String {
        let gain = self
            .last_gain
            .map_or("n/a".to_string(), |g| format!("{g:.3e}"));
        format!(
            "{} iterations, {} (last log-likelihood gain {gain} nats/demo, tolerance {:.1e})",
            self.iterations,
            if self.converged {
                "converged"
            } else {
                "NOT converged"
            },
            self.tol
        )
    }
}

/// A hidden Markov model with one Gaussian per state (Rabiner 1989).
///
/// `mu[k]` is in ambient coordinates of `layout` (quaternions `[w, x, y, z]`), `sigma[k]` in
/// tangent coordinates. `trans[(i, j)]` = P(z_{t+1} = j | z_t = i); `init_priors[i]` = P(z_0 = i).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Hmm {
    /// Feature layout.
    pub layout: Layout,
    /// Initial state probabilities.
    #[serde(with = "crate::serde_rows::vector")]
    pub init_priors: DVector<f64>,
    /// Transition matrix (rows: from, columns: to).
    #[serde(with = "crate::serde_rows::matrix")]
    pub trans: DMatrix<f64>,
    /// State means (ambient coordinates).
    #[serde(with = "crate::serde_rows::vectors")]
    pub mu: Vec<DVector<f64>>,
    /// State covariances (tangent coordinates).
    #[serde(with = "crate::serde_rows::matrices")]
    pub sigma: Vec<DMatrix<f64>>,
}

/// Reusable buffers of the E-step for one set of packed demos (no allocation per iteration).
#[derive(Clone, Debug)]
pub struct EmWorkspace {
    /// Emission likelihoods scaled by the per-sample maximum, N x K.
    b: Vec<f64>,
    /// ln of the per-sample scale of `b`.
    b_shift: Vec<f64>,
    alpha: Vec<f64>,
    beta: Vec<f64>,
    c: Vec<f64>,
    /// Posterior state probabilities, N x K.
    gamma: Vec<f64>,
    zeta_sum: Vec<f64>,
    gamma_trk: Vec<f64>,
    gamma_init: Vec<f64>,
    loglik: Vec<f64>,
    chol: Vec<f64>,
    inv_diag: Vec<f64>,
    log_norm: Vec<f64>,
    mu_flat: Vec<f64>,
    r: Vec<f64>,
    acc: Vec<f64>,
    /// Per-sample moment features `[1, y - c, upper((y - c)(y - c)ᵀ)]` (Euclidean layouts), built
    /// on the first M-step, and the centre `c` (mean of all samples).
    moments: Option<(Vec<f64>, Vec<f64>)>,
}

impl EmWorkspace {
    /// Buffers for `demos` and a model of `k` states.
    pub fn new(demos: &PackedDemos, k: usize) -> Self {
        let n = demos.n_samples();
        let tmax = (0..demos.n_demos())
            .map(|i| demos.demo_len(i))
            .max()
            .unwrap_or(0);
        let dt = demos.layout.tangent_dim();
        let da = demos.layout.ambient_dim();
        EmWorkspace {
            b: vec![0.0; n * k],
            b_shift: vec![0.0; n],
            alpha: vec![0.0; tmax * k],
            beta: vec![0.0; tmax * k],
            c: vec![0.0; tmax],
            gamma: vec![0.0; n * k],
            zeta_sum: vec![0.0; k * k],
            gamma_trk: vec![0.0; k],
            gamma_init: vec![0.0; k],
            loglik: vec![0.0; demos.n_demos()],
            chol: vec![0.0; k * dt * dt],
            inv_diag: vec![0.0; k * dt],
            log_norm: vec![0.0; k],
            mu_flat: vec![0.0; k * da],
            r: vec![0.0; dt],
            acc: vec![0.0; dt * dt],
            moments: None,
        }
    }

    /// Log-likelihood of each demo computed by the last E-step (nats).
    pub fn loglik_per_demo(&self) -> &[f64] {
        &self.loglik
    }

    /// Posterior state probabilities of the last E-step: row-major (total samples) x K.
    pub fn gamma(&self) -> &[f64] {
        &self.gamma
    }
}

/// Round half to even, as NumPy's `round` (used by the k-bins bin edges).
fn round_even(x: f64) -> usize {
    x.round_ties_even().max(0.0) as usize
}

impl Hmm {
    /// Number of states K.
    pub fn n_states(&self) -> usize {
        self.mu.len()
    }

    /// Checks shapes, finiteness and SPD-ness of every parameter.
    pub fn validate(&self) -> Result<()> {
        let k = self.n_states();
        if k == 0 {
            return Err(MotionError::InvalidArgument("model has no state".into()));
        }
        let (da, dt) = (self.layout.ambient_dim(), self.layout.tangent_dim());
        let check = |what: &str, exp: usize, found: usize| {
            if exp != found {
                Err(MotionError::DimensionMismatch {
                    what: what.into(),
                    expected: exp,
                    found,
                })
            } else {
                Ok(())
            }
        };
        check("init_priors", k, self.init_priors.len())?;
        check("trans rows", k, self.trans.nrows())?;
        check("trans columns", k, self.trans.ncols())?;
        check("sigma count", k, self.sigma.len())?;
        for i in 0..k {
            check(&format!("mu[{i}]"), da, self.mu[i].len())?;
            check(&format!("sigma[{i}] rows"), dt, self.sigma[i].nrows())?;
            check(&format!("sigma[{i}] columns"), dt, self.sigma[i].ncols())?;
            if self.mu[i]
                .iter()
                .chain(self.sigma[i].iter())
                .any(|v| !v.is_finite())
            {
                return Err(MotionError::NonFiniteParameter {
                    what: format!("state {i}"),
                });
            }
            if symmetrize(&self.sigma[i]).cholesky().is_none() {
                return Err(MotionError::NotSpd {
                    what: format!("sigma[{i}]"),
                });
            }
        }
        let probs = self.init_priors.iter().chain(self.trans.iter());
        if probs.clone().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(MotionError::NonFiniteParameter {
                what: "init_priors/trans (must be finite and non-negative)".into(),
            });
        }
        Ok(())
    }

    /// [`Hmm::validate`] plus what a model *file* must satisfy: every covariance symmetric within
    /// [`SYMMETRY_TOL`] relative to its scale (`|s_ab - s_ba| <= 1e-12 max(|s_ab|, |s_ba|,
    /// sqrt(s_aa s_bb))`; an asymmetric matrix is an error, never symmetrised silently), the initial
    /// priors summing to 1 and every row of `trans` summing to 1 (or 0: a state never visited in
    /// training), within [`PROB_SUM_TOL`].
    pub fn validate_strict(&self) -> Result<()> {
        self.validate()?;
        for (k, s) in self.sigma.iter().enumerate() {
            let n = s.nrows();
            for a in 0..n {
                for b in 0..a {
                    let (x, y) = (s[(a, b)], s[(b, a)]);
                    let scale = x
                        .abs()
                        .max(y.abs())
                        .max((s[(a, a)] * s[(b, b)]).abs().sqrt());
                    if (x - y).abs() > SYMMETRY_TOL * scale {
                        return Err(MotionError::NotSpd {
                            what: format!(
                                "sigma[{k}] (not symmetric: entry ({a}, {b}) = {x}, ({b}, {a}) = {y})"
                            ),
                        });
                    }
                }
            }
        }
        let p: f64 = self.init_priors.sum();
        if (p - 1.0).abs() > PROB_SUM_TOL {
            return Err(MotionError::InvalidArgument(format!(
                "init_priors sum to {p}, not 1"
            )));
        }
        for i in 0..self.n_states() {
            let r: f64 = self.trans.row(i).sum();
            if (r - 1.0).abs() > PROB_SUM_TOL && r != 0.0 {
                return Err(MotionError::InvalidArgument(format!(
                    "trans row {i} sums to {r}, not 1"
                )));
            }
        }
        Ok(())
    }

    /// Builds a model from its parameters and validates it (see [`Hmm::validate`]).
    pub fn checked(
        layout: Layout,
        init_priors: DVector<f64>,
        trans: DMatrix<f64>,
        mu: Vec<DVector<f64>>,
        sigma: Vec<DMatrix<f64>>,
    ) -> Result<Hmm> {
        let hmm = Hmm {
            layout,
            init_priors,
            trans,
            mu,
            sigma,
        };
        hmm.validate()?;
        Ok(hmm)
    }

    /// k-bins initialisation (see [`Init::KBins`]) with pbdlib's transition matrix: every entry
    /// 0.01, then `a_ii = 1 - K/T`, `a_i,i+1 = K/T` for i < K-1 and `a_{K-1,K-1} = 1` (rows not
    /// renormalised), with T the mean demo length; uniform initial priors. Covariances are sample
    /// covariances (n-1 divisor) plus `init_reg * I`.
    pub fn init_kbins(demos: &PackedDemos, k: usize, init_reg: f64) -> Result<Hmm> {
        check_k(demos, k)?;
        let mut labels = vec![0usize; demos.n_samples()];
        for n in 0..demos.n_demos() {
            let t = demos.demo_len(n);
            if t < k {
                return Err(MotionError::DemoTooShort {
                    demo: n,
                    len: t,
                    states: k,
                });
            }
            let edges: Vec<usize> = (0..=k)
                .map(|i| round_even(i as f64 * t as f64 / k as f64))
                .collect();
            for i in 0..k {
                for s in edges[i]..edges[i + 1].min(t) {
                    labels[demos.offsets[n] + s] = i;
                }
            }
        }
        let (mu, sigma) = stats_from_labels(demos, &labels, k, init_reg)?;
        let tmean = demos.n_samples() as f64 / demos.n_demos() as f64;
        let mut trans = DMatrix::from_element(k, k, 0.01);
        for i in 0..k.saturating_sub(1) {
            trans[(i, i)] = 1.0 - k as f64 / tmean;
            trans[(i, i + 1)] = k as f64 / tmean;
        }
        trans[(k - 1, k - 1)] = 1.0;
        let init_priors = DVector::from_element(k, 1.0 / k as f64);
        Self::checked(demos.layout.clone(), init_priors, trans, mu, sigma)
    }

    /// k-means++ initialisation (see [`Init::KMeans`]).
    pub fn init_kmeans(demos: &PackedDemos, k: usize, init_reg: f64, seed: u64) -> Result<Hmm> {
        use rand::{RngExt, SeedableRng};
        check_k(demos, k)?;
        let n = demos.n_samples();
        let da = demos.layout.ambient_dim();
        let dist2 =
            |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut centres: Vec<Vec<f64>> = vec![demos.sample(rng.random_range(0..n)).to_vec()];
        let mut d2: Vec<f64> = (0..n)
            .map(|i| dist2(demos.sample(i), &centres[0]))
            .collect();
        while centres.len() < k {
            let total: f64 = d2.iter().sum();
            let pick = if total > 0.0 {
                let mut u = rng.random::<f64>() * total;
                let mut idx = n - 1;
                for (i, &w) in d2.iter().enumerate() {
                    if u < w {
                        idx = i;
                        break;
                    }
                    u -= w;
                }
                idx
            } else {
                rng.random_range(0..n)
            };
            let c = demos.sample(pick).to_vec();
            for (i, di) in d2.iter_mut().enumerate() {
                *di = di.min(dist2(demos.sample(i), &c));
            }
            centres.push(c);
        }
        let mut labels = vec![0usize; n];
        for _ in 0..100 {
            let mut changed = false;
            for (i, l) in labels.iter_mut().enumerate() {
                let s = demos.sample(i);
                let best = (0..k)
                    .min_by(|&a, &b| dist2(s, &centres[a]).total_cmp(&dist2(s, &centres[b])))
                    .unwrap_or(0);
                if best != *l {
                    *l = best;
                    changed = true;
                }
            }
            let mut sums = vec![vec![0.0; da]; k];
            let mut counts = vec![0usize; k];
            for (i, &l) in labels.iter().enumerate() {
                counts[l] += 1;
                for (a, v) in sums[l].iter_mut().zip(demos.sample(i)) {
                    *a += v;
                }
            }
            for j in 0..k {
                if counts[j] > 0 {
                    centres[j] = sums[j].iter().map(|v| v / counts[j] as f64).collect();
                }
            }
            if !changed {
                break;
            }
        }
        let (mu, sigma) = stats_from_labels(demos, &labels, k, init_reg)?;
        let mut trans = DMatrix::from_element(k, k, 1.0);
        let mut init_priors = DVector::from_element(k, 1.0);
        for nd in 0..demos.n_demos() {
            let (o, t) = (demos.offsets[nd], demos.demo_len(nd));
            init_priors[labels[o]] += 1.0;
            for s in 1..t {
                trans[(labels[o + s - 1], labels[o + s])] += 1.0;
            }
        }
        for i in 0..k {
            let rs: f64 = trans.row(i).sum();
            for j in 0..k {
                trans[(i, j)] /= rs;
            }
        }
        let ps = init_priors.sum();
        init_priors /= ps;
        Self::checked(demos.layout.clone(), init_priors, trans, mu, sigma)
    }

    /// Initialises (per `opts.init`) and runs EM on `demos` (see [`Hmm::em`]).
    pub fn fit(demos: &[Demo], layout: &Layout, opts: &EmOptions) -> Result<(Hmm, EmReport)> {
        Self::fit_with_progress(demos, layout, opts, &mut |_, _| {})
    }

    /// As [`Hmm::fit`], calling `progress(iteration, mean_loglik_per_demo)` after each iteration.
    pub fn fit_with_progress(
        demos: &[Demo],
        layout: &Layout,
        opts: &EmOptions,
        progress: &mut dyn FnMut(usize, f64),
    ) -> Result<(Hmm, EmReport)> {
        let packed = PackedDemos::new(demos, layout)?;
        let mut hmm = Self::init(&packed, opts)?;
        let report = hmm.em(&packed, opts, progress)?;
        Ok((hmm, report))
    }

    /// The initial model of `opts.init`.
    pub fn init(packed: &PackedDemos, opts: &EmOptions) -> Result<Hmm> {
        match opts.init {
            Init::KBins => Self::init_kbins(packed, opts.n_states, opts.init_reg),
            Init::KMeans { seed } => Self::init_kmeans(packed, opts.n_states, opts.init_reg, seed),
        }
    }

    /// Baum–Welch EM from the current parameters until the stopping rule of [`EmOptions`] or
    /// `max_iter`. Each iteration is one [`Hmm::em_iteration`].
    pub fn em(
        &mut self,
        demos: &PackedDemos,
        opts: &EmOptions,
        progress: &mut dyn FnMut(usize, f64),
    ) -> Result<EmReport> {
        check_opts(opts, self.n_states())?;
        if demos.layout != self.layout {
            return Err(MotionError::InvalidArgument(
                "demos and model have different layouts".into(),
            ));
        }
        let mut ws = EmWorkspace::new(demos, self.n_states());
        let mut hist = Vec::new();
        let mut converged = false;
        for it in 0..opts.max_iter {
            let ll = self.em_iteration(demos, &mut ws, opts)?;
            hist.push(ll);
            progress(it, ll);
            if it >= opts.min_iter && ll - hist[it - 1] < opts.tol {
                converged = true;
                break;
            }
        }
        let last_gain = (hist.len() >= 2).then(|| hist[hist.len() - 1] - hist[hist.len() - 2]);
        Ok(EmReport {
            iterations: hist.len(),
            converged,
            loglik_history: hist,
            tol: opts.tol,
            last_gain,
        })
    }

    /// One EM iteration: E-step (scaled forward–backward on every demo, Rabiner 1989 eqs. 91-92),
    /// then M-step (eqs. 40, 53 and the Gaussian updates, plus `opts.reg * I` on each covariance).
    /// Returns the mean per-demo log-likelihood of the E-step, i.e. of the model *before* the
    /// update (pbdlib's convention).
    pub fn em_iteration(
        &mut self,
        demos: &PackedDemos,
        ws: &mut EmWorkspace,
        opts: &EmOptions,
    ) -> Result<f64> {
        self.e_step(demos, ws)?;
        let ll = ws.loglik.iter().sum::<f64>() / demos.n_demos() as f64;
        self.m_step(demos, ws, opts)?;
        Ok(ll)
    }

    /// Precomputes per-state Cholesky factors and log-normalisers (repairs a non-SPD covariance
    /// with an eigenvalue floor, so it never fails on a finite model).
    fn prepare_emissions(&mut self, ws: &mut EmWorkspace) -> Result<()> {
        let dt = self.layout.tangent_dim();
        let da = self.layout.ambient_dim();
        for k in 0..self.n_states() {
            let chol = match symmetrize(&self.sigma[k]).cholesky() {
                Some(c) => c,
                None => {
                    self.sigma[k] = make_spd(&self.sigma[k], 1e-12, &format!("sigma[{k}]"))?;
                    self.sigma[k]
                        .clone()
                        .cholesky()
                        .ok_or_else(|| MotionError::NotSpd {
                            what: format!("sigma[{k}]"),
                        })?
                }
            };
            let l = chol.l();
            let mut log_det = 0.0;
            for i in 0..dt {
                ws.inv_diag[k * dt + i] = 1.0 / l[(i, i)];
                log_det += 2.0 * l[(i, i)].ln();
                for j in 0..=i {
                    ws.chol[k * dt * dt + i * dt + j] = l[(i, j)];
                }
            }
            ws.log_norm[k] = -0.5 * (dt as f64 * LN_2PI + log_det);
            ws.mu_flat[k * da..(k + 1) * da].copy_from_slice(self.mu[k].as_slice());
        }
        Ok(())
    }

    /// Emission log-likelihoods into `ws.b` (scaled) and `ws.b_shift`.
    fn emissions(&mut self, demos: &PackedDemos, ws: &mut EmWorkspace) -> Result<()> {
        self.prepare_emissions(ws)?;
        let k = self.n_states();
        let dt = self.layout.tangent_dim();
        let layout = if self.layout.is_euclidean() {
            None
        } else {
            Some(&self.layout)
        };
        // Specialise the hot loop for the common small dimensions (unrolled, no bounds checks).
        let f = match (layout.is_some(), dt) {
            (false, 2) => emissions_impl::<2>,
            (false, 3) => emissions_impl::<3>,
            (false, 4) => emissions_impl::<4>,
            (false, 6) => emissions_impl::<6>,
            (false, 8) => emissions_impl::<8>,
            _ => emissions_impl::<0>,
        };
        f(layout, dt, k, demos, ws)
    }

    /// E-step: emissions, scaled forward–backward per demo, posteriors, sufficient statistics of
    /// the transitions, log-likelihood per demo.
    fn e_step(&mut self, demos: &PackedDemos, ws: &mut EmWorkspace) -> Result<()> {
        self.emissions(demos, ws)?;
        let k = self.n_states();
        let trans: Vec<f64> = (0..k * k).map(|x| self.trans[(x / k, x % k)]).collect();
        ws.zeta_sum.iter_mut().for_each(|v| *v = 0.0);
        ws.gamma_trk.iter_mut().for_each(|v| *v = 0.0);
        ws.gamma_init.iter_mut().for_each(|v| *v = 0.0);
        for n in 0..demos.n_demos() {
            let (o, t_len) = (demos.offsets[n], demos.demo_len(n));
            let fb = match k {
                2 => forward_backward::<2>,
                3 => forward_backward::<3>,
                4 => forward_backward::<4>,
                5 => forward_backward::<5>,
                6 => forward_backward::<6>,
                7 => forward_backward::<7>,
                8 => forward_backward::<8>,
                _ => forward_backward::<0>,
            };
            ws.loglik[n] = fb(
                &trans,
                self.init_priors.as_slice(),
                &ws.b[o * k..(o + t_len) * k],
                &ws.b_shift[o..o + t_len],
                k,
                &mut ws.alpha[..t_len * k],
                &mut ws.beta[..t_len * k],
                &mut ws.c[..t_len],
                &mut ws.gamma[o * k..(o + t_len) * k],
                &mut ws.zeta_sum,
                &mut ws.gamma_trk,
                &mut ws.gamma_init,
            );
        }
        Ok(())
    }

    /// M-step from the posteriors in `ws`.
    fn m_step(
        &mut self,
        demos: &PackedDemos,
        ws: &mut EmWorkspace,
        opts: &EmOptions,
    ) -> Result<()> {
        let k = self.n_states();
        let nd = demos.n_demos() as f64;
        for i in 0..k {
            self.init_priors[i] = ws.gamma_init[i] / nd;
            for j in 0..k {
                let den = match opts.trans_update {
                    TransUpdate::Rabiner => ws.gamma_trk[i],
                    TransUpdate::PbdlibCompat => ws.gamma_trk[j],
                };
                self.trans[(i, j)] = ws.zeta_sum[i * k + j] / (den + f64::MIN_POSITIVE);
            }
        }
        if demos.layout.is_euclidean()
            && let Some((mu, sigma)) = moment_stats(demos, ws, k, opts)?
        {
            self.mu = mu;
            self.sigma = sigma;
            return Ok(());
        }
        let (mu, sigma) = weighted_stats(
            demos,
            &ws.gamma,
            k,
            &self.mu,
            &self.sigma,
            opts.reg,
            &opts.covariance,
            &mut ws.r,
            &mut ws.acc,
        )?;
        self.mu = mu;
        self.sigma = sigma;
        Ok(())
    }

    /// Log-likelihood of one demo (scaled forward pass), in nats.
    pub fn loglik(&self, demo: &Demo) -> Result<f64> {
        let packed = PackedDemos::new(std::slice::from_ref(demo), &self.layout)?;
        let mut ws = EmWorkspace::new(&packed, self.n_states());
        let mut m = self.clone();
        m.e_step(&packed, &mut ws)?;
        Ok(ws.loglik[0])
    }

    /// Log-likelihood of each demo (nats).
    pub fn loglik_per_demo(&self, demos: &[Demo]) -> Result<Vec<f64>> {
        let packed = PackedDemos::new(demos, &self.layout)?;
        let mut ws = EmWorkspace::new(&packed, self.n_states());
        let mut m = self.clone();
        m.e_step(&packed, &mut ws)?;
        Ok(ws.loglik)
    }

    /// Per-state emission log-densities of one demo, row-major T x K.
    pub fn emission_loglik(&self, demo: &Demo) -> Result<Vec<f64>> {
        let packed = PackedDemos::new(std::slice::from_ref(demo), &self.layout)?;
        let mut ws = EmWorkspace::new(&packed, self.n_states());
        let mut m = self.clone();
        m.emissions(&packed, &mut ws)?;
        let k = self.n_states();
        Ok(ws
            .b
            .iter()
            .enumerate()
            .map(|(x, v)| v.max(f64::MIN_POSITIVE).ln() + ws.b_shift[x / k])
            .collect())
    }

    /// Most likely state sequence of one demo (Viterbi, log domain; Rabiner 1989 §III-B).
    pub fn viterbi(&self, demo: &Demo) -> Result<Vec<usize>> {
        let k = self.n_states();
        let logb = self.emission_loglik(demo)?;
        let t_len = demo.len();
        let ln = |v: f64| if v > 0.0 { v.ln() } else { f64::NEG_INFINITY };
        let log_a: Vec<f64> = (0..k * k).map(|x| ln(self.trans[(x / k, x % k)])).collect();
        let mut delta: Vec<f64> = (0..k).map(|i| ln(self.init_priors[i]) + logb[i]).collect();
        let mut psi = vec![0usize; t_len * k];
        let mut next = vec![0.0; k];
        for t in 1..t_len {
            for j in 0..k {
                let (mut best, mut arg) = (f64::NEG_INFINITY, 0);
                for i in 0..k {
                    let v = delta[i] + log_a[i * k + j];
                    if v > best {
                        best = v;
                        arg = i;
                    }
                }
                psi[t * k + j] = arg;
                next[j] = best + logb[t * k + j];
            }
            if next.iter().all(|v| !v.is_finite()) {
                // No admissible path under the transitions: restart from the emissions alone.
                for j in 0..k {
                    next[j] = logb[t * k + j];
                    psi[t * k + j] = (0..k)
                        .max_by(|&a, &b| delta[a].total_cmp(&delta[b]))
                        .unwrap_or(0);
                }
            }
            std::mem::swap(&mut delta, &mut next);
        }
        let mut path = vec![0usize; t_len];
        path[t_len - 1] = (0..k)
            .max_by(|&a, &b| delta[a].total_cmp(&delta[b]))
            .unwrap_or(0);
        for t in (1..t_len).rev() {
            path[t - 1] = psi[t * k + path[t]];
        }
        Ok(path)
    }
}

/// The emission loop; `D > 0` fixes the tangent dimension at compile time (`D = 0`: runtime `dt`).
/// `layout` is `None` for Euclidean features (plain differences).
fn emissions_impl<const D: usize>(
    layout: Option<&Layout>,
    dt_rt: usize,
    k: usize,
    demos: &PackedDemos,
    ws: &mut EmWorkspace,
) -> Result<()> {
    let dt = if D > 0 { D } else { dt_rt };
    let da = demos.layout.ambient_dim();
    let EmWorkspace {
        b,
        b_shift,
        chol,
        inv_diag,
        log_norm,
        mu_flat,
        r,
        ..
    } = ws;
    let r = &mut r[..dt];
    for i in 0..demos.n_samples() {
        let y = demos.sample(i);
        let row = &mut b[i * k..(i + 1) * k];
        let mut mx = f64::NEG_INFINITY;
        for s in 0..k {
            let mu = &mu_flat[s * da..(s + 1) * da];
            match layout {
                None => {
                    for a in 0..dt {
                        r[a] = y[a] - mu[a];
                    }
                }
                Some(l) => l.residual(y, mu, r),
            }
            let l = &chol[s * dt * dt..(s + 1) * dt * dt];
            let inv = &inv_diag[s * dt..(s + 1) * dt];
            let mut m = 0.0;
            for a in 0..dt {
                let mut acc = r[a];
                for c in 0..a {
                    acc -= l[a * dt + c] * r[c];
                }
                let z = acc * inv[a];
                r[a] = z;
                m += z * z;
            }
            let lb = log_norm[s] - 0.5 * m;
            row[s] = lb;
            if lb > mx {
                mx = lb;
            }
        }
        if !mx.is_finite() {
            return Err(MotionError::NonFiniteParameter {
                what: format!("emission log-likelihood at sample {i}"),
            });
        }
        b_shift[i] = mx;
        for v in row.iter_mut() {
            let x = *v - mx;
            // exp underflows to exactly 0 below -745.2: skip the call.
            *v = if x < -746.0 { 0.0 } else { x.exp() };
        }
    }
    Ok(())
}

fn check_k(demos: &PackedDemos, k: usize) -> Result<()> {
    if k == 0 {
        return Err(MotionError::InvalidArgument(
            "number of states must be at least 1".into(),
        ));
    }
    if demos.n_samples() < k {
        return Err(MotionError::InvalidArgument(format!(
            "more states ({k}) than samples ({})",
            demos.n_samples()
        )));
    }
    Ok(())
}

fn check_opts(opts: &EmOptions, k: usize) -> Result<()> {
    if opts.n_states != k {
        return Err(MotionError::InvalidArgument(format!(
            "options ask for {} states, the model has {k}",
            opts.n_states
        )));
    }
    if !(opts.reg >= 0.0 && opts.reg.is_finite() && opts.tol.is_finite()) {
        return Err(MotionError::InvalidArgument(
            "reg must be finite and >= 0, tol finite".into(),
        ));
    }
    Ok(())
}

/// Scaled forward–backward on one demo (Rabiner 1989 eqs. 91-92): fills `gamma`, accumulates the
/// transition statistics, returns the log-likelihood `-Σ ln c_t + Σ shift_t`.
/// `K > 0` fixes the number of states at compile time (`K = 0`: runtime `k_rt`).
#[allow(clippy::too_many_arguments)]
fn forward_backward<const K: usize>(
    trans: &[f64],
    priors: &[f64],
    b: &[f64],
    shift: &[f64],
    k_rt: usize,
    alpha: &mut [f64],
    beta: &mut [f64],
    c: &mut [f64],
    gamma: &mut [f64],
    zeta_sum: &mut [f64],
    gamma_trk: &mut [f64],
    gamma_init: &mut [f64],
) -> f64 {
    let k = if K > 0 { K } else { k_rt };
    let trans = &trans[..k * k];
    let t_len = shift.len();
    let (b, alpha, beta, gamma, c) = (
        &b[..t_len * k],
        &mut alpha[..t_len * k],
        &mut beta[..t_len * k],
        &mut gamma[..t_len * k],
        &mut c[..t_len],
    );
    let (zeta_sum, gamma_trk, gamma_init) = (
        &mut zeta_sum[..k * k],
        &mut gamma_trk[..k],
        &mut gamma_init[..k],
    );
    // Penalty (per sample) when no state can explain a sample under the transitions.
    const FLOOR: f64 = 1e-300;
    // forward: alpha_t = (alpha_{t-1}ᵀ A) ∘ B_t, scaled by c_t = 1 / Σ alpha_t
    let mut sum = 0.0;
    for i in 0..k {
        alpha[i] = priors[i] * b[i];
        sum += alpha[i];
    }
    if !(sum > FLOOR) {
        alpha[..k].copy_from_slice(&b[..k]);
        sum = b[..k].iter().sum::<f64>() / FLOOR;
    }
    c[0] = 1.0 / sum;
    for v in &mut alpha[..k] {
        *v *= c[0];
    }
    for t in 1..t_len {
        let (prev, cur) = alpha.split_at_mut(t * k);
        let prev = &prev[(t - 1) * k..];
        let cur = &mut cur[..k];
        let bt = &b[t * k..(t + 1) * k];
        cur.fill(0.0);
        for (p, row) in prev.iter().zip(trans.chunks_exact(k)) {
            if *p != 0.0 {
                for (cj, aij) in cur.iter_mut().zip(row) {
                    *cj += p * aij;
                }
            }
        }
        let mut sum = 0.0;
        for (cj, bj) in cur.iter_mut().zip(bt) {
            *cj *= bj;
            sum += *cj;
        }
        if !(sum > FLOOR) {
            cur.copy_from_slice(bt);
            sum = bt.iter().sum::<f64>() / FLOOR;
        }
        let ct = 1.0 / sum;
        c[t] = ct;
        for v in cur.iter_mut() {
            *v *= ct;
        }
    }
    let mut ll = 0.0;
    for t in 0..t_len {
        ll += shift[t] - c[t].ln();
    }
    // backward: beta_t = c_t A (beta_{t+1} ∘ B_{t+1}); transition statistics
    // xi_t(i, j) = alpha_t(i) a_ij b_j(t+1) beta_{t+1}(j) (already normalised by the scaling).
    beta[(t_len - 1) * k..].fill(c[t_len - 1]);
    let mut tmp_arr = [0.0f64; 16];
    let mut zacc_arr = [0.0f64; 256];
    let (mut tmp_vec, mut zacc_vec) = (Vec::new(), Vec::new());
    let (tmp, zacc): (&mut [f64], &mut [f64]) = if k <= 16 {
        (&mut tmp_arr[..k], &mut zacc_arr[..k * k])
    } else {
        tmp_vec.resize(k, 0.0);
        zacc_vec.resize(k * k, 0.0);
        (&mut tmp_vec, &mut zacc_vec)
    };
    for t in (0..t_len.saturating_sub(1)).rev() {
        let (cur, next) = beta.split_at_mut((t + 1) * k);
        let cur = &mut cur[t * k..];
        let next = &next[..k];
        let bn = &b[(t + 1) * k..(t + 2) * k];
        for ((x, n), bj) in tmp.iter_mut().zip(next).zip(bn) {
            *x = n * bj;
        }
        let at = &alpha[t * k..(t + 1) * k];
        let ct = c[t];
        for (bi, row) in cur.iter_mut().zip(trans.chunks_exact(k)) {
            let mut s = 0.0;
            for (aij, x) in row.iter().zip(tmp.iter()) {
                s += aij * x;
            }
            *bi = (s * ct).min(f64::MAX);
        }
        // Σ_t alpha_t(i) tmp_t(j); the factor a_ij is applied once after the loop. Rows with
        // alpha_t(i) = 0 exactly (states not reachable yet) contribute nothing and are skipped.
        for (ai, zrow) in at.iter().zip(zacc.chunks_exact_mut(k)) {
            if *ai != 0.0 {
                for (z, x) in zrow.iter_mut().zip(tmp.iter()) {
                    *z += ai * x;
                }
            }
        }
    }
    for ((z, a), acc) in zeta_sum.iter_mut().zip(trans).zip(zacc.iter()) {
        *z += a * acc;
    }
    // gamma_t = alpha_t ∘ beta_t / Σ
    for (t, (g, (at, bt))) in gamma
        .chunks_exact_mut(k)
        .zip(alpha.chunks_exact(k).zip(beta.chunks_exact(k)))
        .enumerate()
    {
        let mut s = 0.0;
        for ((gi, ai), bi) in g.iter_mut().zip(at).zip(bt) {
            *gi = ai * bi;
            s += *gi;
        }
        let inv = 1.0 / (s + f64::MIN_POSITIVE);
        for v in g.iter_mut() {
            *v *= inv;
        }
        if t + 1 < t_len {
            for (acc, gi) in gamma_trk.iter_mut().zip(g.iter()) {
                *acc += gi;
            }
        }
    }
    for i in 0..k {
        gamma_init[i] += gamma[i];
    }
    ll
}

/// Weighted means and covariances of the packed samples (weights `w`, N x K row-major), plus
/// `reg * I`, shaped by `structure`. A state whose total weight is below 1e-10 keeps its previous
/// parameters. Quaternion means are weighted Karcher means started at the previous mean.
#[allow(clippy::too_many_arguments)]
pub(crate) fn weighted_stats(
    demos: &PackedDemos,
    w: &[f64],
    k: usize,
    prev_mu: &[DVector<f64>],
    prev_sigma: &[DMatrix<f64>],
    reg: f64,
    structure: &CovarianceStructure,
    r: &mut [f64],
    acc: &mut [f64],
) -> Result<(Vec<DVector<f64>>, Vec<DMatrix<f64>>)> {
    let layout = &demos.layout;
    let (da, dt) = (layout.ambient_dim(), layout.tangent_dim());
    let n = demos.n_samples();
    let euclid = layout.is_euclidean();
    if euclid {
        let f = match dt {
            2 => weighted_stats_euclid::<2>,
            3 => weighted_stats_euclid::<3>,
            4 => weighted_stats_euclid::<4>,
            6 => weighted_stats_euclid::<6>,
            8 => weighted_stats_euclid::<8>,
            _ => weighted_stats_euclid::<0>,
        };
        return f(demos, w, k, prev_mu, prev_sigma, reg, structure);
    }
    let mut mus = Vec::with_capacity(k);
    let mut sigmas = Vec::with_capacity(k);
    for s in 0..k {
        let wsum: f64 = (0..n).map(|i| w[i * k + s]).sum();
        if !(wsum > 1e-10) {
            mus.push(prev_mu[s].clone());
            sigmas.push(prev_sigma[s].clone());
            continue;
        }
        let mut mu = vec![0.0; da];
        for i in 0..n {
            let wi = w[i * k + s];
            for (m, y) in mu.iter_mut().zip(demos.sample(i)) {
                *m += wi * y;
            }
        }
        for m in mu.iter_mut() {
            *m /= wsum;
        }
        if !euclid {
            let mut a = 0;
            for seg in layout.segments() {
                match *seg {
                    Segment::Euclid(d) => a += d,
                    Segment::Quaternion => {
                        let qs: Vec<UnitQuaternion<f64>> =
                            (0..n).map(|i| unit(&demos.sample(i)[a..a + 4])).collect();
                        let ws: Vec<f64> = (0..n).map(|i| w[i * k + s]).collect();
                        let init = unit(&prev_mu[s].as_slice()[a..a + 4]);
                        let q = weighted_mean(&qs, &ws, init);
                        mu[a..a + 4].copy_from_slice(&[q.w, q.i, q.j, q.k]);
                        a += 4;
                    }
                }
            }
        }
        acc.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..n {
            let wi = w[i * k + s];
            if wi == 0.0 {
                continue;
            }
            let y = demos.sample(i);
            if euclid {
                for a in 0..dt {
                    r[a] = y[a] - mu[a];
                }
            } else {
                layout.residual(y, &mu, r);
            }
            for a in 0..dt {
                let wa = wi * r[a];
                let row = &mut acc[a * dt..a * dt + dt];
                for b in a..dt {
                    row[b] += wa * r[b];
                }
            }
        }
        let mut sigma = DMatrix::from_fn(dt, dt, |a, b| {
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            acc[lo * dt + hi] / wsum
        });
        apply_structure(&mut sigma, structure)?;
        for a in 0..dt {
            sigma[(a, a)] += reg;
        }
        let sigma = make_spd(&sigma, 1e-12, &format!("sigma[{s}]"))?;
        mus.push(DVector::from_vec(mu));
        sigmas.push(sigma);
    }
    Ok((mus, sigmas))
}

/// Euclidean M-step as one matrix product: the weighted moments of all states are
/// `Γᵀ V` with Γ the N x K posteriors and V the N x (1 + d + d(d+1)/2) per-sample features
/// `[1, y - c, upper((y - c)(y - c)ᵀ)]` (built once per fit, `c` the mean of all samples). Returns
/// `None` when a state's mean is so far from `c` relative to its spread that the moment formula
/// would lose precision (ratio² > 1e8); the caller then uses the shifted two-pass formula.
fn moment_stats(
    demos: &PackedDemos,
    ws: &mut EmWorkspace,
    k: usize,
    opts: &EmOptions,
) -> Result<Option<(Vec<DVector<f64>>, Vec<DMatrix<f64>>)>> {
    let d = demos.layout.ambient_dim();
    let n = demos.n_samples();
    let nf = 1 + d + d * (d + 1) / 2;
    if ws.moments.as_ref().is_none_or(|(v, _)| v.len() != n * nf) {
        let mut c = vec![0.0; d];
        for i in 0..n {
            for (a, y) in demos.sample(i).iter().enumerate() {
                c[a] += y / n as f64;
            }
        }
        let mut v = vec![0.0; n * nf];
        for i in 0..n {
            let y = demos.sample(i);
            let row = &mut v[i * nf..(i + 1) * nf];
            row[0] = 1.0;
            let mut col = 1 + d;
            for a in 0..d {
                let ra = y[a] - c[a];
                row[1 + a] = ra;
                for b in a..d {
                    row[col] = ra * (y[b] - c[b]);
                    col += 1;
                }
            }
        }
        ws.moments = Some((v, c));
    }
    let Some((v, c)) = &ws.moments else {
        return Ok(None);
    };
    // acc[s] = Σ_i γ_i(s) V_i: one contiguous axpy of length nf per (sample, state) with γ > 0.
    let mut acc_flat = vec![0.0; k * nf];
    for (g, vi) in ws.gamma.chunks_exact(k).zip(v.chunks_exact(nf)) {
        for (s, &gs) in g.iter().enumerate() {
            if gs != 0.0 {
                for (a, x) in acc_flat[s * nf..(s + 1) * nf].iter_mut().zip(vi) {
                    *a += gs * x;
                }
            }
        }
    }
    let acc = DMatrix::from_row_slice(k, nf, &acc_flat);
    let mut mus = Vec::with_capacity(k);
    let mut sigmas = Vec::with_capacity(k);
    for s in 0..k {
        let w = acc[(s, 0)];
        if !(w > 1e-10) {
            return Ok(None);
        }
        let m1: Vec<f64> = (0..d).map(|a| acc[(s, 1 + a)] / w).collect();
        let mut sigma = DMatrix::zeros(d, d);
        let mut col = 1 + d;
        for a in 0..d {
            for b in a..d {
                let v = acc[(s, col)] / w - m1[a] * m1[b];
                sigma[(a, b)] = v;
                sigma[(b, a)] = v;
                col += 1;
            }
        }
        for a in 0..d {
            let var = sigma[(a, a)];
            if !(var > 0.0) || m1[a] * m1[a] > 1e8 * var {
                return Ok(None);
            }
        }
        apply_structure(&mut sigma, &opts.covariance)?;
        for a in 0..d {
            sigma[(a, a)] += opts.reg;
        }
        sigmas.push(make_spd(&sigma, 1e-12, &format!("sigma[{s}]"))?);
        mus.push(DVector::from_fn(d, |a, _| c[a] + m1[a]));
    }
    Ok(Some((mus, sigmas)))
}

/// Euclidean case of [`weighted_stats`] in one pass over the samples for all states, with moments
/// accumulated about the previous means (shifted sums: numerically as stable as two passes).
/// `D > 0` fixes the dimension at compile time.
fn weighted_stats_euclid<const D: usize>(
    demos: &PackedDemos,
    w: &[f64],
    k: usize,
    prev_mu: &[DVector<f64>],
    prev_sigma: &[DMatrix<f64>],
    reg: f64,
    structure: &CovarianceStructure,
) -> Result<(Vec<DVector<f64>>, Vec<DMatrix<f64>>)> {
    let d = if D > 0 { D } else { demos.layout.ambient_dim() };
    let n = demos.n_samples();
    let shift: Vec<f64> = prev_mu.iter().flat_map(|m| m.iter().copied()).collect();
    let mut wsum = vec![0.0; k];
    let mut s1 = vec![0.0; k * d];
    let mut s2 = vec![0.0; k * d * d];
    let mut r = vec![0.0; d];
    for i in 0..n {
        let y = &demos.data[i * d..(i + 1) * d];
        let wi = &w[i * k..(i + 1) * k];
        for s in 0..k {
            let g = wi[s];
            if g == 0.0 {
                continue;
            }
            let c = &shift[s * d..(s + 1) * d];
            for a in 0..d {
                r[a] = y[a] - c[a];
            }
            wsum[s] += g;
            let s1s = &mut s1[s * d..(s + 1) * d];
            let s2s = &mut s2[s * d * d..(s + 1) * d * d];
            for a in 0..d {
                let ga = g * r[a];
                s1s[a] += ga;
                for b in a..d {
                    s2s[a * d + b] += ga * r[b];
                }
            }
        }
    }
    let mut mus = Vec::with_capacity(k);
    let mut sigmas = Vec::with_capacity(k);
    for s in 0..k {
        let ws = wsum[s];
        if !(ws > 1e-10) {
            mus.push(prev_mu[s].clone());
            sigmas.push(prev_sigma[s].clone());
            continue;
        }
        let m1: Vec<f64> = (0..d).map(|a| s1[s * d + a] / ws).collect();
        let mu = DVector::from_fn(d, |a, _| shift[s * d + a] + m1[a]);
        let mut sigma = DMatrix::from_fn(d, d, |a, b| {
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            s2[s * d * d + lo * d + hi] / ws - m1[a] * m1[b]
        });
        apply_structure(&mut sigma, structure)?;
        for a in 0..d {
            sigma[(a, a)] += reg;
        }
        sigmas.push(make_spd(&sigma, 1e-12, &format!("sigma[{s}]"))?);
        mus.push(mu);
    }
    Ok((mus, sigmas))
}

/// Zeroes the entries of `sigma` outside the allowed structure.
pub(crate) fn apply_structure(
    sigma: &mut DMatrix<f64>,
    structure: &CovarianceStructure,
) -> Result<()> {
    let d = sigma.nrows();
    match structure {
        CovarianceStructure::Full => {}
        CovarianceStructure::Diagonal => {
            for a in 0..d {
                for b in 0..d {
                    if a != b {
                        sigma[(a, b)] = 0.0;
                    }
                }
            }
        }
        CovarianceStructure::BlockDiagonal(blocks) => {
            if blocks.iter().sum::<usize>() != d {
                return Err(MotionError::DimensionMismatch {
                    what: "sum of covariance block sizes".into(),
                    expected: d,
                    found: blocks.iter().sum(),
                });
            }
            let mut id = vec![0usize; d];
            let mut a = 0;
            for (bi, &bs) in blocks.iter().enumerate() {
                for x in id.iter_mut().skip(a).take(bs) {
                    *x = bi;
                }
                a += bs;
            }
            for a in 0..d {
                for b in 0..d {
                    if id[a] != id[b] {
                        sigma[(a, b)] = 0.0;
                    }
                }
            }
        }
    }
    Ok(())
}

/// Means and covariances (n-1 divisor, plus `init_reg * I`) of hard-labelled samples.
fn stats_from_labels(
    demos: &PackedDemos,
    labels: &[usize],
    k: usize,
    init_reg: f64,
) -> Result<(Vec<DVector<f64>>, Vec<DMatrix<f64>>)> {
    let n = demos.n_samples();
    let layout = &demos.layout;
    let (da, dt) = (layout.ambient_dim(), layout.tangent_dim());
    let mut w = vec![0.0; n * k];
    let mut counts = vec![0usize; k];
    for (i, &l) in labels.iter().enumerate() {
        w[i * k + l] = 1.0;
        counts[l] += 1;
    }
    if let Some(empty) = counts.iter().position(|&c| c == 0) {
        return Err(MotionError::InvalidArgument(format!(
            "initialisation left state {empty} without samples (too many states for the data)"
        )));
    }
    // Previous means for the Karcher iteration: the first sample of each state.
    let prev_mu: Vec<DVector<f64>> = (0..k)
        .map(|s| {
            let i = labels.iter().position(|&l| l == s).unwrap_or(0);
            DVector::from_column_slice(demos.sample(i))
        })
        .collect();
    let prev_sigma = vec![DMatrix::identity(dt, dt); k];
    let mut r = vec![0.0; dt];
    let mut acc = vec![0.0; dt * dt];
    let (mu, mut sigma) = weighted_stats(
        demos,
        &w,
        k,
        &prev_mu,
        &prev_sigma,
        0.0,
        &CovarianceStructure::Full,
        &mut r,
        &mut acc,
    )?;
    for s in 0..k {
        // weighted_stats divides by n; the sample covariance divides by n - 1.
        let c = counts[s] as f64;
        let f = if counts[s] > 1 { c / (c - 1.0) } else { 1.0 };
        // Undo the 1e-12 floor scaling is unnecessary: the floor only acts on singular matrices.
        sigma[s] *= f;
        for a in 0..dt {
            sigma[s][(a, a)] += init_reg;
        }
        sigma[s] = make_spd(
            &sigma[s],
            init_reg.max(1e-12),
            &format!("initial sigma[{s}]"),
        )?;
    }
    let _ = da;
    Ok((mu, sigma))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_even_matches_numpy() {
        assert_eq!(round_even(18.5), 18);
        assert_eq!(round_even(55.5), 56);
        assert_eq!(round_even(40.0), 40);
    }

    #[test]
    fn block_structure_zeroes_cross_terms() {
        let mut s = DMatrix::from_element(4, 4, 1.0);
        apply_structure(&mut s, &CovarianceStructure::BlockDiagonal(vec![2, 2])).unwrap();
        assert_eq!(s[(0, 2)], 0.0);
        assert_eq!(s[(1, 1)], 1.0);
        assert!(apply_structure(&mut s, &CovarianceStructure::BlockDiagonal(vec![3])).is_err());
    }
}
