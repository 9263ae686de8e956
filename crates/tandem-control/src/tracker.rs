//! Receding-horizon LQT tracking of a position + orientation primitive, called every control tick.
//!
//! The end-effector is modelled as a 6-D double integrator (Calinon 2016, Sec. 4) with state
//! x = [p (3, m), e (3, rad), v (3, m/s), ω (3, rad/s)], where e = log_{q_b}(q) is the orientation in
//! the tangent space of S³ at a base orientation q_b (rotation vector, see [`crate::pose`]), and
//! control u = [linear acceleration, angular acceleration]. A primitive is given as the Gaussians of
//! its HSMM states ([`PoseTarget`]: mean pose, mean twist, precision over x) and a state sequence at
//! the LQT time step; beyond its end the last target is held.
//!
//! Receding horizon: at the re-planning rate (every `replan_period` ticks) and whenever the targets
//! change, the tracker re-solves from the current state: the base q_b is set to the current
//! orientation, the targets are mapped to its tangent space and the feed-forward pass of the
//! Riccati solution is recomputed over the remaining window (O(T n²)). The gains depend only on
//! (A, B, Q_t, R): they are recomputed only when a precision changes (a frame rotates) or when the
//! window has slid by more than half a horizon. Between re-solves each tick applies the optimal
//! feedback u = −K_t x + k_t to the measured state. No allocation happens in [`Tracker::tick`].

use nalgebra::{SMatrix, SVector, UnitQuaternion, Vector3};

use crate::error::{ControlError, Result, check_finite, check_params};
use crate::osc::CartesianCommand;
use crate::pose::{Pose, Twist, exp_map, log_map, pose_at, pose_is_finite};
use crate::riccati::{Riccati, check_weight_fixed};
use crate::system::FixedSystem;

/// Dimension of the tracker's state [p, e, v, ω].
pub const POSE_STATE_DIM: usize = 12;
/// Precision matrix over the tracker's state [p, e, v, ω] (12 x 12).
pub type PosePrecision = SMatrix<f64, 12, 12>;

/// A Gaussian target of the pose tracker (one HSMM state, or one time step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseTarget {
    /// Mean position (m).
    pub position: Vector3<f64>,
    /// Mean orientation.
    pub orientation: UnitQuaternion<f64>,
    /// Mean linear velocity (m/s).
    pub velocity: Vector3<f64>,
    /// Mean angular velocity (rad/s).
    pub angular_velocity: Vector3<f64>,
    /// Precision (inverse covariance) over [p, e, v, ω]: symmetric positive semi-definite; the
    /// orientation block is in rotation-vector units (rad⁻²) in the tangent space at the mean.
    pub lambda: PosePrecision,
}

impl PoseTarget {
    /// A target at `pose` with zero velocities and a diagonal precision: `pos_precision` (1/m²) on
    /// the position, `rot_precision` (1/rad²) on the orientation, none on the velocities.
    pub fn at_pose(pose: &Pose, pos_precision: f64, rot_precision: f64) -> Self {
        let mut lambda = PosePrecision::zeros();
        for i in 0..3 {
            lambda[(i, i)] = pos_precision;
            lambda[(i + 3, i + 3)] = rot_precision;
        }
        Self {
            position: pose.translation.vector,
            orientation: pose.rotation,
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            lambda,
        }
    }

    /// A target from a Gaussian over [position (3), velocity (3), orientation tangent (3)] (the
    /// layout of a position-velocity-orientation product Gaussian): means, the orientation mean as
    /// a quaternion, and the 9 x 9 precision in that order (orientation block in rotation-vector
    /// units, world frame, as in tandem-motion's S³ maps). It is permuted to the tracker's
    /// [p, e, v, ω] order; the angular velocity gets `angular_velocity_precision` (often 0).
    pub fn from_pve(
        position: Vector3<f64>,
        velocity: Vector3<f64>,
        orientation: UnitQuaternion<f64>,
        lambda_pve: &nalgebra::DMatrix<f64>,
        angular_velocity_precision: f64,
    ) -> Result<Self> {
        check_shape(
            lambda_pve,
            9,
            "lambda_pve",
            "9x9 (position, velocity, orientation)",
        )?;
        // Source block order p, v, e -> tracker order p, e, v.
        let map = |i: usize| match i {
            0..=2 => i,
            3..=5 => i + 3,
            _ => i - 3,
        };
        let mut lambda = PosePrecision::zeros();
        for i in 0..9 {
            for j in 0..9 {
                lambda[(map(i), map(j))] = lambda_pve[(i, j)];
            }
        }
        for i in 9..12 {
            lambda[(i, i)] = angular_velocity_precision;
        }
        let t = Self {
            position,
            orientation,
            velocity,
            angular_velocity: Vector3::zeros(),
            lambda,
        };
        t.validate(0)?;
        Ok(t)
    }

    /// A target from a Gaussian over [position (3), velocity (3)] (6 x 6 precision `lambda_pv`),
    /// with a fixed orientation held with precision `rot_precision` (1/rad²).
    pub fn from_pv(
        position: Vector3<f64>,
        velocity: Vector3<f64>,
        lambda_pv: &nalgebra::DMatrix<f64>,
        orientation: UnitQuaternion<f64>,
        rot_precision: f64,
    ) -> Result<Self> {
        check_shape(lambda_pv, 6, "lambda_pv", "6x6 (position, velocity)")?;
        let mut full = nalgebra::DMatrix::zeros(9, 9);
        full.view_mut((0, 0), (6, 6)).copy_from(lambda_pv);
        for i in 6..9 {
            full[(i, i)] = rot_precision;
        }
        Self::from_pve(position, velocity, orientation, &full, 0.0)
    }

    /// The mean as a tracker state vector, with the orientation mapped to the tangent at `base`.
    pub fn mean_at(&self, base: &UnitQuaternion<f64>) -> SVector<f64, 12> {
        let e = log_map(base, &self.orientation);
        let mut x = SVector::<f64, 12>::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&self.position);
        x.fixed_rows_mut::<3>(3).copy_from(&e);
        x.fixed_rows_mut::<3>(6).copy_from(&self.velocity);
        x.fixed_rows_mut::<3>(9).copy_from(&self.angular_velocity);
        x
    }

    fn validate(&self, k: usize) -> Result<()> {
        check_finite(
            self.position
                .iter()
                .chain(self.velocity.iter())
                .chain(self.angular_velocity.iter())
                .chain(self.orientation.coords.iter()),
            || format!("target {k} mean"),
        )?;
        check_weight_fixed(&self.lambda, false, || {
            format!("target {k} precision lambda")
        })
    }
}

fn check_shape(m: &nalgebra::DMatrix<f64>, n: usize, what: &str, expected: &str) -> Result<()> {
    if m.nrows() == n && m.ncols() == n {
        Ok(())
    } else {
        Err(ControlError::Dimension {
            what: what.into(),
            expected: expected.into(),
            got: format!("{}x{}", m.nrows(), m.ncols()),
        })
    }
}

/// The measured end-effector state given to [`Tracker::tick`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CartesianState {
    /// Pose (m, world frame).
    pub pose: Pose,
    /// Twist (m/s, rad/s, world frame).
    pub twist: Twist,
}

/// Settings of a [`Tracker`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    /// LQT time step (s), the step of the primitive's state sequence (e.g. 0.01).
    pub dt: f64,
    /// Control tick (s), e.g. 0.001 for 1 kHz.
    pub tick_dt: f64,
    /// LQT horizon (steps), e.g. 200.
    pub horizon: usize,
    /// Ticks between re-solves (e.g. 10 or 20 for 100 or 50 Hz at 1 kHz).
    pub replan_period: usize,
    /// Control cost on linear accelerations (R = r I, (m/s²)⁻²).
    pub r_linear: f64,
    /// Control cost on angular accelerations ((rad/s²)⁻²).
    pub r_angular: f64,
    /// Relative change of a state's precision (Frobenius norm) below which
    /// [`Tracker::update_targets`] keeps the gains: the re-solve is then the exact LQT for the
    /// new means with the precisions of the last gain pass. 0 (the default) re-solves the gains
    /// on any change; e.g. 0.05 saves full re-solves while a frame rotates slowly.
    pub gain_tolerance: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            dt: 0.01,
            tick_dt: 0.001,
            horizon: 200,
            replan_period: 20,
            r_linear: 1e-3,
            r_angular: 1e-3,
            gain_tolerance: 0.0,
        }
    }
}

/// What a re-solve recomputed (see [`Tracker::last_solve`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SolveKind {
    /// Nothing solved yet.
    #[default]
    None,
    /// Feed-forward pass only (gains reused).
    FeedForward,
    /// Gains and feed-forward.
    Full,
}

/// Receding-horizon LQT tracker of a pose primitive (see the module doc).
#[derive(Debug, Clone)]
pub struct Tracker {
    cfg: TrackerConfig,
    ric: Riccati<12, 6>,
    /// Tick model (exact double integrator at tick_dt) for the reference roll-out.
    tick_sys: FixedSystem<12, 6>,
    states: Vec<PoseTarget>,
    /// The precisions used by the last gain pass (one per state).
    gain_lambdas: Vec<PosePrecision>,
    seq: Vec<usize>,
    qmu: Vec<SVector<f64, 12>>,
    base: UnitQuaternion<f64>,
    /// Plan step where the gain window starts, and its length.
    gains_start: usize,
    window: usize,
    gains_valid: bool,
    targets_dirty: bool,
    ticks: u64,
    since_replan: usize,
    /// Reference state (rolled out from the last re-solve at the tick rate).
    reference: SVector<f64, 12>,
    last_solve: SolveKind,
    solves_full: u64,
    solves_ff: u64,
}

impl Tracker {
    /// A tracker with the given settings; buffers for the whole horizon are allocated here.
    pub fn new(cfg: TrackerConfig) -> Result<Self> {
        check_params(
            &[
                ("dt", cfg.dt),
                ("tick_dt", cfg.tick_dt),
                ("r_linear", cfg.r_linear),
                ("r_angular", cfg.r_angular),
            ],
            true,
        )?;
        check_params(&[("gain_tolerance", cfg.gain_tolerance)], false)?;
        if cfg.horizon < 2 {
            return Err(ControlError::InvalidParameter {
                name: "horizon",
                reason: format!("must be at least 2 steps, got {}", cfg.horizon),
            });
        }
        if cfg.replan_period == 0 {
            return Err(ControlError::InvalidParameter {
                name: "replan_period",
                reason: "must be at least 1 tick".into(),
            });
        }
        if cfg.tick_dt > cfg.dt {
            return Err(ControlError::InvalidParameter {
                name: "tick_dt",
                reason: "must not exceed the LQT step dt".into(),
            });
        }
        let sys = FixedSystem::<12, 6>::integrator(cfg.dt)?;
        let tick_sys = FixedSystem::<12, 6>::integrator(cfg.tick_dt)?;
        let mut r = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            r[(i, i)] = cfg.r_linear;
            r[(i + 3, i + 3)] = cfg.r_angular;
        }
        let window = cfg.horizon + cfg.horizon / 2;
        let ric = Riccati::new(sys, r)?.with_capacity(window);
        Ok(Self {
            cfg,
            ric,
            tick_sys,
            states: Vec::new(),
            gain_lambdas: Vec::new(),
            seq: Vec::new(),
            qmu: Vec::new(),
            base: UnitQuaternion::identity(),
            gains_start: 0,
            window,
            gains_valid: false,
            targets_dirty: false,
            ticks: 0,
            since_replan: 0,
            reference: SVector::zeros(),
            last_solve: SolveKind::None,
            solves_full: 0,
            solves_ff: 0,
        })
    }

    /// The settings.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// Starts a new primitive: per-state Gaussian targets and the state sequence (one state index
    /// per LQT step; the plan starts at the next tick). Errors on an empty sequence, indices out of
    /// range, non-finite means or non-PSD precisions.
    pub fn set_plan(&mut self, states: &[PoseTarget], seq: &[usize]) -> Result<()> {
        if seq.is_empty() {
            return Err(ControlError::EmptyHorizon {
                what: "state sequence",
            });
        }
        if states.is_empty() {
            return Err(ControlError::EmptyHorizon { what: "targets" });
        }
        if let Some((t, &s)) = seq.iter().enumerate().find(|&(_, &s)| s >= states.len()) {
            return Err(ControlError::Dimension {
                what: format!("state sequence at step {t}"),
                expected: format!("a state index < {}", states.len()),
                got: s.to_string(),
            });
        }
        for (k, s) in states.iter().enumerate() {
            s.validate(k)?;
        }
        self.states.clear();
        self.states.extend_from_slice(states);
        self.seq.clear();
        self.seq.extend_from_slice(seq);
        self.qmu.clear();
        self.qmu.resize(states.len(), SVector::zeros());
        self.gains_valid = false;
        self.targets_dirty = true;
        self.ticks = 0;
        self.since_replan = 0;
        self.last_solve = SolveKind::None;
        Ok(())
    }

    /// Replaces the targets of the current primitive (same number of states), e.g. the new product
    /// Gaussians after a task frame moved; the plan's clock is kept. If only the means changed the
    /// next re-solve reuses the gains (feed-forward only); if a precision changed the gains are
    /// recomputed. The re-solve happens at the next tick. Returns whether the gains must be redone.
    pub fn update_targets(&mut self, states: &[PoseTarget]) -> Result<bool> {
        if states.len() != self.states.len() {
            return Err(ControlError::Dimension {
                what: "updated targets".into(),
                expected: format!("{} states (as in set_plan)", self.states.len()),
                got: states.len().to_string(),
            });
        }
        for (k, s) in states.iter().enumerate() {
            s.validate(k)?;
        }
        let tol = self.cfg.gain_tolerance;
        let precision_changed = !self.gains_valid
            || states.iter().zip(&self.gain_lambdas).any(|(a, old)| {
                if tol == 0.0 {
                    a.lambda != *old
                } else {
                    (a.lambda - old).norm() > tol * old.norm()
                }
            });
        self.states.copy_from_slice(states);
        if precision_changed {
            self.gains_valid = false;
        }
        self.targets_dirty = true;
        Ok(precision_changed)
    }

    /// Drops the current plan: [`Tracker::tick`] then holds the measured pose (zero acceleration)
    /// until the next [`Tracker::set_plan`].
    pub fn clear_plan(&mut self) {
        self.states.clear();
        self.seq.clear();
        self.qmu.clear();
        self.gains_valid = false;
        self.targets_dirty = false;
        self.ticks = 0;
        self.since_replan = 0;
        self.last_solve = SolveKind::None;
    }

    /// Whether a plan has been set.
    pub fn has_plan(&self) -> bool {
        !self.seq.is_empty()
    }

    /// The current LQT step of the plan (time since the plan started / dt).
    pub fn step(&self) -> usize {
        ((self.ticks as f64 * self.cfg.tick_dt) / self.cfg.dt + 1e-9).floor() as usize
    }

    /// Whether the plan's clock has passed the end of its state sequence (the last target is held).
    pub fn plan_finished(&self) -> bool {
        self.has_plan() && self.step() + 1 >= self.seq.len()
    }

    /// What the last re-solve recomputed.
    pub fn last_solve(&self) -> SolveKind {
        self.last_solve
    }

    /// Numbers of full and feed-forward-only re-solves since creation.
    pub fn solve_counts(&self) -> (u64, u64) {
        (self.solves_full, self.solves_ff)
    }

    fn measured(&self, s: &CartesianState) -> SVector<f64, 12> {
        let e = log_map(&self.base, &s.pose.rotation);
        let mut x = SVector::<f64, 12>::zeros();
        x.fixed_rows_mut::<3>(0)
            .copy_from(&s.pose.translation.vector);
        x.fixed_rows_mut::<3>(3).copy_from(&e);
        x.fixed_rows_mut::<3>(6).copy_from(&s.twist.linear);
        x.fixed_rows_mut::<3>(9).copy_from(&s.twist.angular);
        x
    }

    /// Re-solves from the current state now (also done automatically by [`Tracker::tick`]).
    /// Returns what was recomputed.
    pub fn resolve(&mut self, state: &CartesianState) -> Result<SolveKind> {
        if !self.has_plan() {
            return Ok(SolveKind::None);
        }
        let step = self.step();
        let plan_len = self.seq.len();
        let mut kind = SolveKind::FeedForward;
        let slid = step + self.cfg.horizon > self.gains_start + self.window;
        if slid && self.gains_valid && self.gains_start + 1 >= plan_len {
            // The whole window holds the last target: Q is constant, the stored gains (indexed
            // by steps to go) are those of the shifted window.
            self.gains_start = step;
        } else if !self.gains_valid || slid {
            self.gains_start = step;
            let start = step;
            let seq = &self.seq;
            let states = &self.states;
            let res = self.ric.solve_gains_with(self.window, |t| {
                states[seq[(start + t).min(plan_len - 1)]].lambda
            });
            if let Err(e) = res {
                self.gains_valid = false;
                return Err(e);
            }
            self.gains_valid = true;
            self.gain_lambdas.clear();
            self.gain_lambdas
                .extend(self.states.iter().map(|s| s.lambda));
            kind = SolveKind::Full;
        }
        self.base = state.pose.rotation;
        for (k, s) in self.states.iter().enumerate() {
            self.qmu[k] = self.gain_lambdas[k] * s.mean_at(&self.base);
        }
        let start = self.gains_start;
        let (seq, qmu) = (&self.seq, &self.qmu);
        self.ric
            .solve_feedforward_from(step - start, |t| qmu[seq[(start + t).min(plan_len - 1)]])?;
        self.reference = self.measured(state);
        self.targets_dirty = false;
        self.since_replan = 0;
        self.last_solve = kind;
        match kind {
            SolveKind::Full => self.solves_full += 1,
            _ => self.solves_ff += 1,
        }
        Ok(kind)
    }

    /// One control tick: re-solves if due, then returns the Cartesian command: the LQT's optimal
    /// acceleration for the measured `state` (feedback u = −K_t x + k_t) as feed-forward, and the
    /// reference pose and twist rolled out from the last re-solve. Allocation-free. Without a plan,
    /// or if a re-solve fails, or for a non-finite state, the command holds the measured pose
    /// (zero acceleration) — never NaN.
    pub fn tick(&mut self, state: &CartesianState) -> CartesianCommand {
        let hold = CartesianCommand {
            pose: if pose_is_finite(&state.pose) {
                state.pose
            } else {
                Pose::identity()
            },
            ..Default::default()
        };
        if !self.has_plan() || !pose_is_finite(&state.pose) || !state.twist.is_finite() {
            return hold;
        }
        let due = self.targets_dirty
            || self.since_replan >= self.cfg.replan_period
            || !self.ric.is_ready();
        if due && self.resolve(state).is_err() {
            self.ticks += 1;
            return hold;
        }
        let local = self.step() - self.gains_start;
        let x = self.measured(state);
        let u = self.ric.control(local, &x);
        let u_ref = self.ric.control(local, &self.reference);
        let cmd = CartesianCommand {
            pose: pose_at(
                self.reference.fixed_rows::<3>(0).into_owned(),
                exp_map(&self.base, &self.reference.fixed_rows::<3>(3).into_owned()),
            ),
            twist: Twist::new(
                self.reference.fixed_rows::<3>(6).into_owned(),
                self.reference.fixed_rows::<3>(9).into_owned(),
            ),
            accel: Twist::new(
                u.fixed_rows::<3>(0).into_owned(),
                u.fixed_rows::<3>(3).into_owned(),
            ),
        };
        self.reference = self.tick_sys.step(&self.reference, &u_ref);
        self.ticks += 1;
        self.since_replan += 1;
        if cmd.is_finite() { cmd } else { hold }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::exp_identity;

    /// Integrates the commanded acceleration perfectly (an ideal end-effector).
    fn integrate(s: &mut CartesianState, cmd: &CartesianCommand, dt: f64) {
        s.twist.linear += cmd.accel.linear * dt;
        s.twist.angular += cmd.accel.angular * dt;
        s.pose.translation.vector += s.twist.linear * dt;
        s.pose.rotation = exp_identity(&(s.twist.angular * dt)) * s.pose.rotation;
    }

    #[test]
    fn reaches_a_pose_target_with_an_ideal_plant() {
        let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
        let goal = pose_at(
            Vector3::new(0.4, -0.1, 0.3),
            exp_identity(&Vector3::new(0.0, 1.0, 0.5)),
        );
        tr.set_plan(&[PoseTarget::at_pose(&goal, 1e4, 1e3)], &[0; 150])
            .unwrap();
        let mut s = CartesianState::default();
        for _ in 0..2000 {
            let cmd = tr.tick(&s);
            integrate(&mut s, &cmd, 0.001);
        }
        assert!(
            (s.pose.translation.vector - goal.translation.vector).norm() < 2e-3,
            "{}",
            s.pose.translation.vector
        );
        assert!(s.pose.rotation.angle_to(&goal.rotation) < 0.01);
        let (full, ff) = tr.solve_counts();
        assert!(full >= 1 && ff >= 50, "{full} {ff}");
    }

    #[test]
    fn translation_reuses_gains_rotation_of_precision_does_not() {
        let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
        let goal = pose_at(Vector3::new(0.4, 0.0, 0.3), UnitQuaternion::identity());
        let t0 = PoseTarget::at_pose(&goal, 1e4, 1e3);
        tr.set_plan(&[t0], &[0; 100]).unwrap();
        let s = CartesianState::default();
        tr.tick(&s);
        assert_eq!(tr.last_solve(), SolveKind::Full);
        let mut moved = t0;
        moved.position.x += 0.05;
        assert!(!tr.update_targets(&[moved]).unwrap());
        tr.tick(&s);
        assert_eq!(tr.last_solve(), SolveKind::FeedForward);
        moved.lambda[(0, 1)] = 10.0;
        moved.lambda[(1, 0)] = 10.0;
        assert!(tr.update_targets(&[moved]).unwrap());
        tr.tick(&s);
        assert_eq!(tr.last_solve(), SolveKind::Full);
        // With a tolerance, a 1 % change of a precision keeps the gains.
        let cfg = TrackerConfig {
            gain_tolerance: 0.05,
            ..Default::default()
        };
        let mut tr = Tracker::new(cfg).unwrap();
        tr.set_plan(&[t0], &[0; 100]).unwrap();
        tr.tick(&s);
        let mut slightly = t0;
        slightly.lambda *= 1.01;
        assert!(!tr.update_targets(&[slightly]).unwrap());
        tr.tick(&s);
        assert_eq!(tr.last_solve(), SolveKind::FeedForward);
        slightly.lambda *= 1.2;
        assert!(tr.update_targets(&[slightly]).unwrap());
        assert!(
            Tracker::new(TrackerConfig {
                gain_tolerance: -1.0,
                ..Default::default()
            })
            .is_err()
        );
    }

    #[test]
    fn bad_inputs_are_errors_and_ticks_never_nan() {
        let d = TrackerConfig::default();
        let bad_configs = [
            TrackerConfig { horizon: 0, ..d },
            TrackerConfig { dt: f64::NAN, ..d },
            TrackerConfig { r_linear: 0.0, ..d },
            TrackerConfig {
                replan_period: 0,
                ..d
            },
            TrackerConfig { tick_dt: 0.1, ..d },
        ];
        for c in bad_configs {
            assert!(Tracker::new(c).is_err(), "{c:?}");
        }
        let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
        let mut t = PoseTarget::at_pose(&Pose::identity(), 1.0, 1.0);
        assert!(tr.set_plan(&[t], &[]).is_err());
        assert!(tr.set_plan(&[t], &[0, 1]).is_err());
        t.lambda[(2, 2)] = -1.0;
        assert!(tr.set_plan(&[t], &[0]).is_err());
        t.lambda[(2, 2)] = f64::NAN;
        assert!(tr.set_plan(&[t], &[0]).is_err());
        // No plan (or a cleared one): hold.
        let s = CartesianState::default();
        tr.set_plan(
            &[PoseTarget::at_pose(&Pose::identity(), 1.0, 1.0)],
            &[0; 10],
        )
        .unwrap();
        tr.clear_plan();
        assert!(!tr.has_plan());
        let c = tr.tick(&s);
        assert!(c.is_finite() && c.accel.linear.norm() == 0.0);
        // NaN state: hold, finite.
        tr.set_plan(
            &[PoseTarget::at_pose(&Pose::identity(), 1.0, 1.0)],
            &[0; 10],
        )
        .unwrap();
        let mut bad = s;
        bad.twist.linear.x = f64::NAN;
        assert!(tr.tick(&bad).is_finite());
    }
}
