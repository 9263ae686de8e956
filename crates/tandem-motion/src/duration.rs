//! Explicit state-duration models of a hidden semi-Markov model, fitted after EM from Viterbi
//! paths, and speed scaling.
//!
//! Durations are in time steps (one step = one sample of the demonstrations). References: Yu,
//! "Hidden semi-Markov models", Artificial Intelligence 174(2), 2010; Calinon 2016 §3.2.

use crate::error::{MotionError, Result};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// The family of the per-state duration density.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DurationKind {
    /// Gaussian over the duration in steps: `mu_d`, `sigma_d` in steps.
    #[default]
    Gaussian,
    /// Log-normal: `mu_d`, `sigma_d` are the mean and standard deviation of ln(steps).
    LogNormal,
}

/// Per-state duration densities (Yu 2010 §2.2), in steps (or ln steps for log-normal).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Durations {
    /// Density family.
    pub kind: DurationKind,
    /// Per-state mean (steps, or ln steps).
    pub mu_d: Vec<f64>,
    /// Per-state standard deviation (steps, or ln steps), > 0.
    pub sigma_d: Vec<f64>,
}

/// The planner's speed levels and the factor each applies to durations (a factor > 1 makes the
/// motion slower: every state lasts longer).
///
/// | speed | factor on durations |
/// |---|---|
/// | `Slow` | 1.5 |
/// | `Medium` | 1.0 |
/// | `Quick` | 0.7 |
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Speed {
    /// Durations × 1.5.
    Slow,
    /// Durations × 1.0 (as demonstrated).
    Medium,
    /// Durations × 0.7.
    Quick,
}

impl Speed {
    /// All speeds, slowest first.
    pub const ALL: [Speed; 3] = [Speed::Slow, Speed::Medium, Speed::Quick];

    /// Position in [`Speed::ALL`]: 0 slow, 1 medium, 2 quick (per-speed arrays and speed steps).
    pub fn index(self) -> usize {
        match self {
            Speed::Slow => 0,
            Speed::Medium => 1,
            Speed::Quick => 2,
        }
    }

    /// The factor applied to the durations (see the table on [`Speed`]).
    pub fn duration_factor(self) -> f64 {
        match self {
            Speed::Slow => 1.5,
            Speed::Medium => 1.0,
            Speed::Quick => 0.7,
        }
    }

    /// The lower-case name, as the planning domain spells its `speed` constants.
    pub fn name(self) -> &'static str {
        match self {
            Speed::Slow => "slow",
            Speed::Medium => "medium",
            Speed::Quick => "quick",
        }
    }

    /// The speed whose [`Speed::name`] is exactly `s` (strict, unlike the lenient [`FromStr`],
    /// which also takes upper case and "fast").
    pub fn from_name(s: &str) -> Option<Speed> {
        Speed::ALL.into_iter().find(|v| v.name() == s)
    }
}

impl std::fmt::Display for Speed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Speed {
    type Err = MotionError;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "slow" => Ok(Speed::Slow),
            "medium" => Ok(Speed::Medium),
            "quick" | "fast" => Ok(Speed::Quick),
            other => Err(MotionError::InvalidArgument(format!(
                "unknown speed {other:?} (expected slow, medium or quick)"
            ))),
        }
    }
}

/// The longest mean state duration accepted, in steps (10^5: at 100 samples per second, a state
/// of a primitive lasting 1000 s). A model whose durations exceed it is refused on load.
pub const MAX_DURATION_STEPS: f64 = 1e5;

/// Tail cut of the duration densities in the forward variable: the support of state i ends at
/// `mean + DURATION_SUPPORT_Z * sd` (Gaussian; the same quantile of ln steps for log-normal),
/// where the Gaussian tail mass is below 1e-15 (and at [`MAX_DURATION_STEPS`] at most).
pub const DURATION_SUPPORT_Z: f64 = 8.0;

impl Durations {
    /// Checks that the durations are finite and physically meaningful: per state a standard
    /// deviation `sigma_d > 0`; Gaussian: `0 < mu_d <= MAX_DURATION_STEPS` and
    /// `sigma_d <= MAX_DURATION_STEPS`; log-normal (ln steps): `0 <= mu_d <= ln MAX_DURATION_STEPS`
    /// (a median of at least one step) and `sigma_d <= ln MAX_DURATION_STEPS`.
    pub fn validate(&self) -> Result<()> {
        if self.mu_d.len() != self.sigma_d.len() {
            return Err(MotionError::DimensionMismatch {
                what: "durations: sigma_d vs mu_d".into(),
                expected: self.mu_d.len(),
                found: self.sigma_d.len(),
            });
        }
        let ln_max = MAX_DURATION_STEPS.ln();
        for (i, (&m, &s)) in self.mu_d.iter().zip(&self.sigma_d).enumerate() {
            let (ok_m, ok_s, unit) = match self.kind {
                DurationKind::Gaussian => (
                    m > 0.0 && m <= MAX_DURATION_STEPS,
                    s > 0.0 && s <= MAX_DURATION_STEPS,
                    format!("in (0, {MAX_DURATION_STEPS:e}] steps"),
                ),
                DurationKind::LogNormal => (
                    (0.0..=ln_max).contains(&m),
                    s > 0.0 && s <= ln_max,
                    format!("ln steps, mu_d in [0, {ln_max:.3}], sigma_d in (0, {ln_max:.3}]"),
                ),
            };
            if !(ok_m && ok_s) {
                return Err(MotionError::InvalidArgument(format!(
                    "state {i}: duration mu_d {m}, sigma_d {s} out of range ({:?} durations: {unit}; \
                     MAX_DURATION_STEPS = {MAX_DURATION_STEPS:e})",
                    self.kind
                )));
            }
        }
        Ok(())
    }

    /// The duration support (steps) of the forward variable at this scaling: the largest over
    /// states of `ceil(mean + DURATION_SUPPORT_Z sd) + 1` (Gaussian; log-normal:
    /// `exp(mu_d + DURATION_SUPPORT_Z sigma_d)`), at least 1 and at most [`MAX_DURATION_STEPS`]
    /// times the largest speed factor (1.5).
    pub fn support_steps(&self) -> usize {
        let cap = 1.5 * MAX_DURATION_STEPS;
        let q = (0..self.n_states())
            .map(|i| {
                let (m, s) = (self.mu_d[i], self.sigma_d[i]);
                match self.kind {
                    DurationKind::Gaussian => m + DURATION_SUPPORT_Z * s,
                    DurationKind::LogNormal => (m + DURATION_SUPPORT_Z * s).exp(),
                }
            })
            .fold(0.0, f64::max);
        if q.is_nan() {
            return 1;
        }
        (q.min(cap).ceil() as usize + 1).max(1)
    }

    /// Gaussian durations from the `mu_d`, `sigma_d` of a pbdlib-python model. pbdlib evaluates its
    /// duration pdf with `sigma_d` passed as a *variance* (although it is fitted as a standard
    /// deviation + 2); this constructor takes the square root so that the forward variable of this
    /// crate reproduces pbdlib's exactly (checked against `shared/golden`).
    pub fn from_pbdlib(mu_d: Vec<f64>, sigma_d: Vec<f64>) -> Durations {
        Durations {
            kind: DurationKind::Gaussian,
            mu_d,
            sigma_d: sigma_d.iter().map(|v| v.abs().sqrt()).collect(),
        }
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.mu_d.len()
    }

    /// Fits durations from state paths (one per demo; Viterbi paths after EM) by counting the
    /// lengths of the runs of each state: `mu_d` = mean run length, `sigma_d` = population standard
    /// deviation + `dur_reg` (pbdlib adds 2.0 steps). Log-normal: the same on ln(run length), with
    /// `dur_reg` added in ln units scaled by 1/mean (so 2 steps at the mean duration). Also returns the
    /// duration-level transition matrix `trans_d` (counts of run-to-run changes, rows normalised; a
    /// state never left gets a self-transition of 1). A state that never appears gets duration
    /// 1 step.
    pub fn fit_from_paths(
        paths: &[Vec<usize>],
        k: usize,
        kind: DurationKind,
        dur_reg: f64,
    ) -> Result<(Durations, DMatrix<f64>)> {
        if !(dur_reg.is_finite() && dur_reg >= 0.0) {
            return Err(MotionError::InvalidArgument(
                "duration regularisation must be >= 0".into(),
            ));
        }
        let mut runs: Vec<Vec<f64>> = vec![Vec::new(); k];
        let mut counts = DMatrix::zeros(k, k);
        for p in paths {
            let mut t = 0;
            while t < p.len() {
                let s = p[t];
                if s >= k {
                    return Err(MotionError::InvalidArgument(format!(
                        "state {s} in path, model has {k}"
                    )));
                }
                let mut e = t;
                while e < p.len() && p[e] == s {
                    e += 1;
                }
                runs[s].push((e - t) as f64);
                if e < p.len() {
                    counts[(s, p[e])] += 1.0;
                }
                t = e;
            }
        }
        let mut mu_d = vec![1.0; k];
        let mut sigma_d = vec![dur_reg.max(1e-3); k];
        for s in 0..k {
            if runs[s].is_empty() {
                continue;
            }
            let xs: Vec<f64> = match kind {
                DurationKind::Gaussian => runs[s].clone(),
                DurationKind::LogNormal => runs[s].iter().map(|d| d.ln()).collect(),
            };
            let n = xs.len() as f64;
            let m = xs.iter().sum::<f64>() / n;
            let var = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
            mu_d[s] = m;
            let reg = match kind {
                DurationKind::Gaussian => dur_reg,
                DurationKind::LogNormal => dur_reg / m.exp().max(1.0),
            };
            sigma_d[s] = (var.sqrt() + reg).max(1e-3);
        }
        let mut trans_d = counts;
        for s in 0..k {
            let r: f64 = trans_d.row(s).sum();
            if r > 0.0 {
                for j in 0..k {
                    trans_d[(s, j)] /= r;
                }
            } else {
                trans_d[(s, s)] = 1.0;
            }
        }
        Ok((
            Durations {
                kind,
                mu_d,
                sigma_d,
            },
            trans_d,
        ))
    }

    /// Durations scaled by `factor` (> 0): a Gaussian's mean and standard deviation are multiplied
    /// by it; a log-normal's log-mean is shifted by ln(factor).
    pub fn scaled(&self, factor: f64) -> Result<Durations> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(MotionError::InvalidArgument(format!(
                "speed factor {factor} must be > 0"
            )));
        }
        let mut d = self.clone();
        match self.kind {
            DurationKind::Gaussian => {
                d.mu_d.iter_mut().for_each(|m| *m *= factor);
                d.sigma_d.iter_mut().for_each(|s| *s *= factor);
            }
            DurationKind::LogNormal => d.mu_d.iter_mut().for_each(|m| *m += factor.ln()),
        }
        Ok(d)
    }

    /// The duration density of `state` evaluated at d = 0..max_d-1 and normalised to sum to one
    /// (pbdlib's convention, see `shared/golden/README.md`; entry d is the probability that the
    /// state lasts d+1 more steps once entered). Writes into `out` (length `max_d`).
    pub fn pmf_into(&self, state: usize, out: &mut [f64]) {
        let (m, s) = (self.mu_d[state], self.sigma_d[state]);
        for (d, o) in out.iter_mut().enumerate() {
            let x = d as f64;
            *o = match self.kind {
                DurationKind::Gaussian => (-0.5 * ((x - m) / s).powi(2)).exp() / s,
                DurationKind::LogNormal => {
                    if d == 0 {
                        0.0
                    } else {
                        (-0.5 * ((x.ln() - m) / s).powi(2)).exp() / (s * x)
                    }
                }
            };
        }
        let sum: f64 = out.iter().sum();
        if sum > 0.0 && sum.is_finite() {
            out.iter_mut().for_each(|v| *v /= sum);
        } else {
            // Density mass entirely beyond max_d: put it on the longest duration.
            out.iter_mut().for_each(|v| *v = 0.0);
            if let Some(l) = out.last_mut() {
                *l = 1.0;
            }
        }
    }

    /// The mean duration of `state` in steps.
    pub fn mean_steps(&self, state: usize) -> f64 {
        match self.kind {
            DurationKind::Gaussian => self.mu_d[state],
            DurationKind::LogNormal => (self.mu_d[state] + 0.5 * self.sigma_d[state].powi(2)).exp(),
        }
    }

    /// A duration (steps) above which the density is negligible: mean + 4 standard deviations.
    pub fn upper_steps(&self, state: usize) -> f64 {
        match self.kind {
            DurationKind::Gaussian => self.mu_d[state] + 4.0 * self.sigma_d[state],
            DurationKind::LogNormal => (self.mu_d[state] + 4.0 * self.sigma_d[state]).exp(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_counts_runs() {
        let paths = vec![vec![0, 0, 0, 1, 1, 2], vec![0, 1, 1, 1, 2, 2]];
        let (d, t) = Durations::fit_from_paths(&paths, 3, DurationKind::Gaussian, 0.0).unwrap();
        assert_eq!(d.mu_d, vec![2.0, 2.5, 1.5]);
        assert_eq!(t[(0, 1)], 1.0);
        assert_eq!(t[(2, 2)], 1.0);
    }

    #[test]
    fn speed_scaling() {
        let d = Durations {
            kind: DurationKind::Gaussian,
            mu_d: vec![10.0],
            sigma_d: vec![2.0],
        };
        let s = d.scaled(Speed::Slow.duration_factor()).unwrap();
        assert_eq!(s.mu_d[0], 15.0);
        assert!(d.scaled(0.0).is_err());
        assert_eq!("quick".parse::<Speed>().unwrap(), Speed::Quick);
        assert!("warp".parse::<Speed>().is_err());
    }
}
