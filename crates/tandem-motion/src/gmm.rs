//! Gaussian mixture models: EM (Bishop 2006 §9.2.2) and Gaussian mixture regression (GMR;
//! Calinon 2016 eqs. 13-14, moment matching of the conditional mixture).

use crate::demo::{Demo, PackedDemos};
use crate::error::{MotionError, Result};
use crate::gaussian::{Gaussian, make_spd};
use crate::hmm::{EmOptions, EmReport, Hmm, weighted_stats};
use crate::layout::Layout;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// A Gaussian mixture model over Euclidean features.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Gmm {
    /// Mixing weights (sum to one).
    pub priors: Vec<f64>,
    /// Components.
    pub components: Vec<Gaussian>,
}

impl Gmm {
    /// Fits a GMM by EM on all samples of `demos` (time order ignored). Initialisation as in
    /// [`EmOptions::init`]; `reg` is added to every covariance at each M-step; stops when the mean
    /// per-demo log-likelihood gain falls below `tol` after `min_iter` iterations.
    pub fn fit(demos: &[Demo], opts: &EmOptions) -> Result<(Gmm, EmReport)> {
        let dim = demos
            .first()
            .map(|d| d.dim())
            .ok_or_else(|| MotionError::NoData("no demonstrations".into()))?;
        let layout = Layout::euclidean(dim)?;
        let packed = PackedDemos::new(demos, &layout)?;
        let init = Hmm::init(&packed, opts)?;
        let k = opts.n_states;
        let n = packed.n_samples();
        let mut priors = vec![1.0 / k as f64; k];
        let (mut mu, mut sigma) = (init.mu, init.sigma);
        let mut resp = vec![0.0; n * k];
        let mut hist: Vec<f64> = Vec::new();
        let mut converged = false;
        let mut r = vec![0.0; dim];
        let mut acc = vec![0.0; dim * dim];
        for it in 0..opts.max_iter {
            let comps = mu
                .iter()
                .zip(&sigma)
                .map(|(m, s)| Gaussian::new(m.clone(), s.clone()))
                .collect::<Result<Vec<_>>>()?;
            let mut ll = 0.0;
            for i in 0..n {
                let y = packed.sample(i);
                let row = &mut resp[i * k..(i + 1) * k];
                for (j, c) in comps.iter().enumerate() {
                    row[j] = priors[j].max(f64::MIN_POSITIVE).ln() + c.log_pdf(y)?;
                }
                let mx = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let s: f64 = row.iter().map(|v| (v - mx).exp()).sum();
                let lse = mx + s.ln();
                ll += lse;
                row.iter_mut().for_each(|v| *v = (*v - lse).exp());
            }
            let ll = ll / packed.n_demos() as f64;
            hist.push(ll);
            for j in 0..k {
                priors[j] = (0..n).map(|i| resp[i * k + j]).sum::<f64>() / n as f64;
            }
            let (m2, s2) = weighted_stats(
                &packed,
                &resp,
                k,
                &mu,
                &sigma,
                opts.reg,
                &opts.covariance,
                &mut r,
                &mut acc,
            )?;
            mu = m2;
            sigma = s2;
            if it >= opts.min_iter && ll - hist[it - 1] < opts.tol {
                converged = true;
                break;
            }
        }
        let components = mu
            .into_iter()
            .zip(sigma)
            .map(|(m, s)| Gaussian::new(m, s))
            .collect::<Result<Vec<_>>>()?;
        Ok((
            Gmm { priors, components },
            EmReport {
                iterations: hist.len(),
                converged,
                last_gain: (hist.len() >= 2).then(|| hist[hist.len() - 1] - hist[hist.len() - 2]),
                loglik_history: hist,
                tol: opts.tol,
            },
        ))
    }

    /// Gaussian mixture regression: p(x_out | x_in) approximated by one Gaussian (moment matching of
    /// the mixture of the components' conditionals weighted by their responsibilities for x_in;
    /// Calinon 2016 eqs. 13-14).
    pub fn regress(&self, in_idx: &[usize], out_idx: &[usize], x_in: &[f64]) -> Result<Gaussian> {
        if self.components.is_empty() {
            return Err(MotionError::InvalidArgument("empty mixture".into()));
        }
        let mut logw = Vec::with_capacity(self.components.len());
        let mut conds = Vec::with_capacity(self.components.len());
        for (p, c) in self.priors.iter().zip(&self.components) {
            let marg = c.marginal(in_idx)?;
            logw.push(p.max(f64::MIN_POSITIVE).ln() + marg.log_pdf(x_in)?);
            conds.push(c.condition(in_idx, out_idx, x_in)?);
        }
        let mx = logw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = logw.iter().map(|l| (l - mx).exp()).collect();
        let ws: f64 = w.iter().sum();
        let d = out_idx.len();
        let mut mu = DVector::zeros(d);
        for (wi, c) in w.iter().zip(&conds) {
            mu += c.mu() * (wi / ws);
        }
        let mut sigma = DMatrix::zeros(d, d);
        for (wi, c) in w.iter().zip(&conds) {
            let dm = c.mu() - &mu;
            sigma += (c.sigma() + &dm * dm.transpose()) * (wi / ws);
        }
        Gaussian::new(mu, make_spd(&sigma, 1e-12, "GMR covariance")?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hmm::Init;

    #[test]
    fn gmm_recovers_two_clusters_and_regresses() {
        // y = 2 x on x in [0, 1] and y = -x + 5 on x in [3, 4]: two clusters.
        let mut rows = Vec::new();
        for i in 0..50 {
            let x = i as f64 / 49.0;
            rows.push(vec![x, 2.0 * x + 0.01 * (i % 3) as f64]);
        }
        for i in 0..50 {
            let x = 3.0 + i as f64 / 49.0;
            rows.push(vec![x, -x + 5.0 + 0.01 * (i % 3) as f64]);
        }
        let demo = Demo::from_rows(&rows).unwrap();
        let opts = EmOptions {
            n_states: 2,
            init: Init::KMeans { seed: 1 },
            reg: 1e-6,
            ..EmOptions::default()
        };
        let (gmm, rep) = Gmm::fit(&[demo], &opts).unwrap();
        assert!(rep.iterations >= 1);
        let g = gmm.regress(&[0], &[1], &[0.5]).unwrap();
        assert!((g.mu()[0] - 1.0).abs() < 0.05, "{}", g.mu()[0]);
        let g = gmm.regress(&[0], &[1], &[3.5]).unwrap();
        assert!((g.mu()[0] - 1.5).abs() < 0.05, "{}", g.mu()[0]);
    }
}
