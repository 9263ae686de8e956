//! The path an LQT controller tracks through a primitive's Gaussians, sampled at the control
//! rate: time, position, velocity (and orientation), what `tandem reproduce --trajectory` writes.
//!
//! - [`track_euclidean`]: per-step Gaussians over `[x; dx]` (or over `x` only) in n dimensions,
//!   tracked by the recursive LQT ([`crate::lqt::lqt_recursive`]) of a double integrator at the
//!   primitive's step `dt` (cost `Σ (x_t − mu_t)ᵀ Q_t (x_t − mu_t) + Σ u_tᵀ R u_t`, Q_t the
//!   precision of the state active at step t, R = r I), from rest at the first step's mean. The
//!   optimal accelerations are piecewise constant over a step (the zero-order hold the system is
//!   discretised with), so the path between steps at the control period is exact:
//!   `x(τ) = x_t + v_t τ + u_t τ² / 2`, `v(τ) = v_t + u_t τ`.
//! - [`track_pose`]: position + orientation targets ([`PoseTarget`], the executive's per-state
//!   targets) tracked by the executive's receding-horizon [`Tracker`] at the control period, with
//!   an ideal end-effector that realises the commanded acceleration (no arm dynamics, no limits),
//!   from rest at the first target's pose.
//!
//! Both return a [`TrackedPath`], one sample per control tick, with the active HSMM state.

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

use crate::error::{ControlError, Result};
use crate::lqt::lqt_recursive;
use crate::pose::{Pose, Twist, exp_identity, pose_at};
use crate::system::LinearSystem;
use crate::tracker::{CartesianState, PoseTarget, Tracker, TrackerConfig};

/// A tracked path sampled at the control period.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackedPath {
    /// Time of each sample, seconds from the start.
    pub t: Vec<f64>,
    /// Position (n values each).
    pub pos: Vec<Vec<f64>>,
    /// Velocity (n values each, units per second).
    pub vel: Vec<Vec<f64>>,
    /// Orientation of each sample, for pose primitives.
    pub quat: Option<Vec<UnitQuaternion<f64>>>,
    /// The HSMM state active at each sample.
    pub state: Vec<usize>,
}

/// Settings of the tracking.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackOptions {
    /// The primitive's step (its demonstrations' sample period), seconds.
    pub dt: f64,
    /// The control period, seconds (at most `dt`); the path is sampled at it.
    pub tick_dt: f64,
    /// Control cost r of R = r I (on accelerations).
    pub r: f64,
}

impl Default for TrackOptions {
    /// 10 ms steps, 1 kHz control, r = 1e-3 (the executive's tracker's defaults).
    fn default() -> Self {
        TrackOptions {
            dt: 0.01,
            tick_dt: 0.001,
            r: 1e-3,
        }
    }
}

impl TrackOptions {
    fn check(&self) -> Result<usize> {
        for (name, v) in [("dt", self.dt), ("tick_dt", self.tick_dt), ("r", self.r)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidParameter {
                    name,
                    reason: format!("must be finite and > 0, got {v}"),
                });
            }
        }
        let k = (self.dt / self.tick_dt).round();
        if k < 1.0 || ((k * self.tick_dt) - self.dt).abs() > 1e-6 * self.dt {
            return Err(ControlError::InvalidParameter {
                name: "tick_dt",
                reason: format!(
                    "the step dt = {} s must be a whole number of control periods of {} s",
                    self.dt, self.tick_dt
                ),
            });
        }
        if k > MAX_TICKS_PER_STEP as f64 {
            return Err(ControlError::InvalidParameter {
                name: "tick_dt",
                reason: format!(
                    "{k} control periods per step of {} s (at most {MAX_TICKS_PER_STEP}: check the \
                     model's dt and the control rate)",
                    self.dt
                ),
            });
        }
        Ok(k as usize)
    }
}

/// Most control periods per primitive step ([`TrackOptions::dt`] / [`TrackOptions::tick_dt`]).
pub const MAX_TICKS_PER_STEP: usize = 1_000_000;
/// Most samples of a tracked path (checked before anything is allocated).
pub const MAX_SAMPLES: usize = 10_000_000;

/// The number of samples of a path of `steps` primitive steps at `sub` control periods each,
/// or an error when it passes [`MAX_SAMPLES`].
fn samples(steps: usize, sub: usize) -> Result<usize> {
    steps
        .saturating_sub(1)
        .checked_mul(sub)
        .and_then(|n| n.checked_add(1))
        .filter(|n| *n <= MAX_SAMPLES)
        .ok_or_else(|| ControlError::InvalidParameter {
            name: "tick_dt",
            reason: format!(
                "{steps} steps of {sub} control periods each pass the {MAX_SAMPLES} samples a \
                 tracked path may have"
            ),
        })
}

/// Tracks per-step Gaussians (see the module doc): `mu[t]`, `sigma[t]` over `[x; dx]` (2n
/// values) when `with_velocity`, else over `x` (n values, the velocity unweighted). One entry per
/// primitive step; `state[t]` is the active HSMM state (reported per sample).
pub fn track_euclidean(
    mu: &[DVector<f64>],
    sigma: &[DMatrix<f64>],
    state: &[usize],
    with_velocity: bool,
    opts: &TrackOptions,
) -> Result<TrackedPath> {
    let sub = opts.check()?;
    let t_len = mu.len();
    if t_len == 0 || sigma.len() != t_len || state.len() != t_len {
        return Err(ControlError::EmptyHorizon {
            what: "per-step Gaussians (mu, sigma and states, one each per step)",
        });
    }
    let d = mu[0].len();
    let n = if with_velocity { d / 2 } else { d };
    if n == 0 || (with_velocity && !d.is_multiple_of(2)) {
        return Err(ControlError::Dimension {
            what: "Gaussian over [x; dx]".into(),
            expected: "an even dimension 2n".into(),
            got: d.to_string(),
        });
    }
    let sys = LinearSystem::double_integrator(n, opts.dt)?;
    let mut mus = Vec::with_capacity(t_len);
    let mut qs = Vec::with_capacity(t_len);
    let mut last: Option<(&DMatrix<f64>, DMatrix<f64>)> = None;
    for (m, s) in mu.iter().zip(sigma) {
        if m.len() != d || s.nrows() != d || s.ncols() != d {
            return Err(ControlError::Dimension {
                what: "per-step Gaussian".into(),
                expected: format!("{d} values and {d}x{d}"),
                got: format!("{} and {}x{}", m.len(), s.nrows(), s.ncols()),
            });
        }
        let q = match &last {
            Some((prev, q)) if *prev == s => q.clone(),
            _ => {
                let inv = s.clone().cholesky().map(|c| c.inverse()).ok_or_else(|| {
                    ControlError::NotPositiveDefinite {
                        what: "a state covariance".into(),
                        kind: "definite",
                    }
                })?;
                let mut q = DMatrix::zeros(2 * n, 2 * n);
                q.view_mut((0, 0), (d, d)).copy_from(&inv);
                q = (&q + q.transpose()) * 0.5;
                last = Some((s, q.clone()));
                q
            }
        };
        let mut target = DVector::zeros(2 * n);
        target.rows_mut(0, d).copy_from(m);
        mus.push(target);
        qs.push(q);
    }
    let r = DMatrix::identity(n, n) * opts.r;
    let mut x0 = DVector::zeros(2 * n);
    x0.rows_mut(0, n).copy_from(&mu[0].rows(0, n));
    let sol = lqt_recursive(&sys, &mus, &qs, &r, &x0)?;
    let mut out = TrackedPath {
        t: Vec::with_capacity(samples(t_len, sub)?),
        pos: Vec::new(),
        vel: Vec::new(),
        quat: None,
        state: Vec::new(),
    };
    for (step, &st) in state.iter().enumerate() {
        let x = &sol.x[step];
        let u = sol.u.get(step);
        let ticks = if u.is_some() { sub } else { 1 };
        for k in 0..ticks {
            let tau = k as f64 * opts.tick_dt;
            let (p, v): (Vec<f64>, Vec<f64>) = (0..n)
                .map(|i| {
                    let a = u.map(|u| u[i]).unwrap_or(0.0);
                    (
                        x[i] + x[n + i] * tau + 0.5 * a * tau * tau,
                        x[n + i] + a * tau,
                    )
                })
                .unzip();
            out.t.push(step as f64 * opts.dt + tau);
            out.pos.push(p);
            out.vel.push(v);
            out.state.push(st);
        }
    }
    Ok(out)
}

/// Tracks pose targets with the executive's [`Tracker`] and an ideal end-effector (see the module
/// doc): `targets[k]` is HSMM state k, `seq` the state of each primitive step.
pub fn track_pose(
    targets: &[PoseTarget],
    seq: &[usize],
    opts: &TrackOptions,
) -> Result<TrackedPath> {
    let sub = opts.check()?;
    let first = seq
        .first()
        .and_then(|&s| targets.get(s))
        .ok_or(ControlError::EmptyHorizon {
            what: "state sequence",
        })?;
    let mut tr = Tracker::new(TrackerConfig {
        dt: opts.dt,
        tick_dt: opts.tick_dt,
        r_linear: opts.r,
        r_angular: opts.r,
        ..TrackerConfig::default()
    })?;
    tr.set_plan(targets, seq)?;
    let mut s = CartesianState {
        pose: pose_at(first.position, first.orientation),
        twist: Twist::new(Vector3::zeros(), Vector3::zeros()),
    };
    let n_ticks = samples(seq.len(), sub)?;
    let mut out = TrackedPath {
        t: Vec::with_capacity(n_ticks),
        pos: Vec::with_capacity(n_ticks),
        vel: Vec::with_capacity(n_ticks),
        quat: Some(Vec::with_capacity(n_ticks)),
        state: Vec::with_capacity(n_ticks),
    };
    for k in 0..n_ticks {
        let p: &Pose = &s.pose;
        out.t.push(k as f64 * opts.tick_dt);
        out.pos.push(p.translation.vector.iter().copied().collect());
        out.vel.push(s.twist.linear.iter().copied().collect());
        if let Some(q) = &mut out.quat {
            q.push(p.rotation);
        }
        out.state.push(seq[(k / sub).min(seq.len() - 1)]);
        let cmd = tr.tick(&s);
        s.twist.linear += cmd.accel.linear * opts.tick_dt;
        s.twist.angular += cmd.accel.angular * opts.tick_dt;
        s.pose.translation.vector += s.twist.linear * opts.tick_dt;
        s.pose.rotation = exp_identity(&(s.twist.angular * opts.tick_dt)) * s.pose.rotation;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A step of hours at a fast control rate, or a path of too many samples, is refused before
    /// anything is allocated.
    #[test]
    fn paths_too_long_to_allocate_are_refused() {
        let huge = TrackOptions {
            dt: 1.0e4,
            tick_dt: 1e-3,
            r: 1e-3,
        };
        assert!(huge.check().is_err());
        let ok = TrackOptions {
            dt: 1.0,
            tick_dt: 1e-3,
            r: 1e-3,
        };
        assert_eq!(ok.check().unwrap(), 1000);
        assert_eq!(samples(3, 1000).unwrap(), 2001);
        assert!(samples(MAX_SAMPLES, 1000).is_err());
        assert!(samples(usize::MAX, 2).is_err());
    }

    /// Two states along x: the tracked path starts at rest on the first mean, moves to the second
    /// and the samples between steps follow the exact integrator (positions consistent with the
    /// velocities).
    #[test]
    fn euclidean_tracking_reaches_the_targets_at_the_control_rate() {
        let seq: Vec<usize> = (0..100).map(|t| usize::from(t >= 40)).collect();
        let means = [
            DVector::from_vec(vec![0.0, 0.0]),
            DVector::from_vec(vec![1.0, 0.0]),
        ];
        let mu: Vec<DVector<f64>> = seq.iter().map(|&s| means[s].clone()).collect();
        let sigma: Vec<DMatrix<f64>> = seq
            .iter()
            .map(|_| DMatrix::from_diagonal(&DVector::from_vec(vec![1e-4, 1.0])))
            .collect();
        let opts = TrackOptions::default();
        let p = track_euclidean(&mu, &sigma, &seq, true, &opts).unwrap();
        assert_eq!(p.t.len(), 99 * 10 + 1);
        assert!((p.t[1] - 0.001).abs() < 1e-12);
        assert!(p.pos[0][0].abs() < 1e-12 && p.vel[0][0] == 0.0);
        assert!(
            (p.pos.last().unwrap()[0] - 1.0).abs() < 0.02,
            "{:?}",
            p.pos.last()
        );
        for k in 1..p.t.len() {
            let mid = 0.5 * (p.vel[k][0] + p.vel[k - 1][0]) * 0.001;
            assert!(
                (p.pos[k][0] - p.pos[k - 1][0] - mid).abs() < 1e-6,
                "tick {k}"
            );
        }
        assert_eq!(p.state[500], 1);
        // Bad rates are errors.
        let bad = TrackOptions {
            tick_dt: 0.003,
            ..opts
        };
        assert!(track_euclidean(&mu, &sigma, &seq, true, &bad).is_err());
    }

    #[test]
    fn pose_tracking_turns_and_moves_to_the_target() {
        let a = PoseTarget::at_pose(&Pose::identity(), 1e4, 1e3);
        let goal = pose_at(
            Vector3::new(0.2, 0.0, 0.1),
            exp_identity(&Vector3::new(0.0, 0.0, 0.5)),
        );
        let b = PoseTarget::at_pose(&goal, 1e4, 1e3);
        let seq: Vec<usize> = (0..150).map(|t| usize::from(t >= 30)).collect();
        let p = track_pose(&[a, b], &seq, &TrackOptions::default()).unwrap();
        let end = p.pos.last().unwrap();
        assert!(
            (end[0] - 0.2).abs() < 0.01 && (end[2] - 0.1).abs() < 0.01,
            "{end:?}"
        );
        let q = p.quat.as_ref().unwrap().last().unwrap();
        assert!(q.angle_to(&goal.rotation) < 0.02);
    }
}
