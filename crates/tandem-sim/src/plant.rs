//! The simulated arm: a rigid-body plant that is *not* the controller's model.
//!
//! The plant integrates the forward dynamics (Featherstone's articulated-body algorithm, from
//! `tandem-control`'s [`tandem_control::rbd`]) of its *own* copy of the arm's chain, which differs
//! from the nominal model the controller gets, per episode, by [`PlantConfig::model_error`] = X:
//! - every body's mass and rotational inertia scaled by a factor in [1 − X, 1 + X], its centre of
//!   mass shifted by up to X × 3 cm per axis, and the armature scaled the same way;
//! - the shoe as a payload once grasped, of 0.55 ± (X / 0.15) × 0.25 kg (0.3–0.8 kg at the default
//!   X = 0.15), its centre of mass up to X × 3 cm off the nominal one;
//! - viscous (X / 0.15 × 0.05–0.3 N m s/rad) and smoothed Coulomb (X / 0.15 × 0.2–0.8 N m) joint
//!   friction, of the order identified for the Panda by Gaz et al. (RA-L 2019);
//! - joint-torque sensor bias (± X / 0.15 × 0.3 N m) and noise (X / 0.15 × 0.05 N m), wrist
//!   force/torque sensor bias (± X / 0.15 × 0.5 N, 0.02 N m);
//! - 1–2 ms of actuation latency (none at X = 0);
//! - an arm's counterbalance spring ([`tandem_control::Counterbalance`], Baxter's shoulder)
//!   stronger or weaker than the controller's model of it by a factor in [1 − X, 1 + X].
//!
//! X = 0 reproduces the exact model (no friction, latency or bias). An external wrench (the
//! shoe–foot contact) acts as Jᵀ w at the point where it is applied. Integration: semi-implicit
//! Euler (velocity first, then position) with `substeps` per tick, multirate: what depends on the
//! configuration alone (joint transforms, articulated inertias: most of ABA's cost) is evaluated
//! once per tick at its start, what depends on the velocity (Coriolis and centrifugal forces, the
//! steep smoothed Coulomb friction that the substeps are for) at every substep
//! ([`tandem_control::Chain::aba_same_configuration`]); joint velocity and position limits are
//! enforced by saturation, torques at the torque limits.

use crate::error::{SimError, check_range};
use nalgebra::{Isometry3, Matrix3, Vector3, Vector6};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use tandem_control::{ArmState, Chain, Jacobian, MAX_DOF, Pose, Robot, Twist, Vector7, Workspace};

/// Default spread of the plant's parameters around the controller's model.
pub const DEFAULT_MODEL_ERROR: f64 = 0.15;

/// How the plant differs from the controller's model (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// The spread X (0 = exact model; 0.15 by default).
    pub model_error: f64,
    /// Nominal mass of the shoe, kg.
    pub garment_mass: f64,
    /// Integration substeps per world tick.
    pub substeps: u32,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            model_error: DEFAULT_MODEL_ERROR,
            garment_mass: 0.55,
            substeps: 2,
        }
    }
}

impl PlantConfig {
    /// Validates the parameters.
    pub fn validate(&self) -> Result<(), SimError> {
        check_range("plant.model_error", self.model_error, 0.0, 0.9)?;
        check_range("plant.garment_mass", self.garment_mass, 0.0, 5.0)?;
        check_range("plant.substeps", self.substeps as f64, 1.0, 100.0)?;
        Ok(())
    }
}

/// The plant's true parameters of one episode (drawn by [`Plant::new`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlantTruth {
    /// Mass (and inertia) factor of each body.
    pub mass_factors: Vec<f64>,
    /// Centre-of-mass shift of each body, body frame, metres.
    pub com_shifts: Vec<[f64; 3]>,
    /// The shoe's mass, kg.
    pub garment_mass: f64,
    /// The shoe's centre-of-mass offset from its nominal place, metres.
    pub garment_com_shift: [f64; 3],
    /// Viscous friction per joint, N m s/rad.
    pub viscous: Vector7,
    /// Coulomb friction per joint, N m.
    pub coulomb: Vector7,
    /// Joint-torque sensor bias, N m.
    pub tau_bias: Vector7,
    /// Joint-torque sensor noise std, N m.
    pub tau_sigma: f64,
    /// Actuation latency, ticks.
    pub latency_ticks: usize,
    /// Wrist force sensor bias, N (sensor frame).
    pub ft_force_bias: [f64; 3],
    /// Wrist moment sensor bias, N m (sensor frame).
    pub ft_moment_bias: [f64; 3],
    /// The true strength of the arm's counterbalance spring relative to the controller's model
    /// of it (1 when the arm has none).
    pub spring_factor: f64,
}

/// The simulated arm (see the module doc).
#[derive(Clone, Debug)]
pub struct Plant {
    nominal_tool: Isometry3<f64>,
    limits: tandem_control::JointLimits,
    body: Chain,
    chain: Chain,
    ws: Workspace,
    state: ArmState,
    truth: PlantTruth,
    dt: f64,
    substeps: u32,
    queue: [Vector7; 3],
    head: usize,
    applied: Vector7,
    measured: Vector7,
    rng: SmallRng,
    payload: Option<(f64, Vector3<f64>)>,
    jac: Vec<f64>,
    buf: Vec<f64>,
    pose: Pose,
    twist: Twist,
    jacobian: Jacobian,
    spring: Option<tandem_control::Counterbalance>,
}

fn sym(rng: &mut SmallRng) -> f64 {
    2.0 * rng.random::<f64>() - 1.0
}

impl Plant {
    /// The plant of `robot` (the controller's nominal model) at its home configuration, with
    /// parameters drawn from `cfg` by `seed`, time step `dt` seconds.
    pub fn new(robot: &Robot, cfg: &PlantConfig, dt: f64, seed: u64) -> Result<Self, SimError> {
        cfg.validate()?;
        let x = cfg.model_error;
        let s = x / DEFAULT_MODEL_ERROR;
        let mut rng = SmallRng::seed_from_u64(seed ^ 0x091a_77e5_70dd_ba11);
        let n = robot.dof();
        let mut chain = robot.chain.clone();
        let mut mass_factors = Vec::with_capacity(n);
        let mut com_shifts = Vec::with_capacity(n);
        for i in 0..n {
            let f = 1.0 + x * sym(&mut rng);
            let shift = Vector3::new(sym(&mut rng), sym(&mut rng), sym(&mut rng)) * (x * 0.03);
            chain.scale_body(i, f, shift);
            mass_factors.push(f);
            com_shifts.push([shift.x, shift.y, shift.z]);
        }
        let mut armature = vec![0.0; n];
        for (i, a) in armature.iter_mut().enumerate() {
            *a = robot.armature[i] * (1.0 + x * sym(&mut rng));
        }
        chain.armature = armature;
        chain
            .validate()
            .map_err(|e| SimError::Arm(format!("perturbed plant model: {e}")))?;
        let mut viscous = Vector7::zeros();
        let mut coulomb = Vector7::zeros();
        let mut tau_bias = Vector7::zeros();
        for i in 0..n {
            viscous[i] = s * (0.05 + 0.25 * rng.random::<f64>());
            coulomb[i] = s * (0.2 + 0.6 * rng.random::<f64>());
            tau_bias[i] = s * 0.3 * sym(&mut rng);
        }
        // The payload's spread scales with its mass (0.25 kg for the 0.55 kg shoe).
        let garment_mass =
            (cfg.garment_mass + s * 0.25 * (cfg.garment_mass / 0.55) * sym(&mut rng)).max(0.05);
        let garment_com_shift = [
            x * 0.03 * sym(&mut rng),
            x * 0.03 * sym(&mut rng),
            x * 0.03 * sym(&mut rng),
        ];
        let latency_ticks = if x > 0.0 {
            1 + (rng.random::<f64>() < 0.5) as usize
        } else {
            0
        };
        let ft_force_bias = [
            s * 0.5 * sym(&mut rng),
            s * 0.5 * sym(&mut rng),
            s * 0.5 * sym(&mut rng),
        ];
        let ft_moment_bias = [
            s * 0.02 * sym(&mut rng),
            s * 0.02 * sym(&mut rng),
            s * 0.02 * sym(&mut rng),
        ];
        // The spring's error is drawn from its own stream, so that arms without one keep the
        // draws above.
        let spring_factor = match robot.counterbalance {
            Some(_) => {
                let mut r = SmallRng::seed_from_u64(seed ^ 0x5b71_46c0_ffee_0001);
                1.0 + x * sym(&mut r)
            }
            None => 1.0,
        };
        let truth = PlantTruth {
            mass_factors,
            com_shifts,
            garment_mass,
            garment_com_shift,
            viscous,
            coulomb,
            tau_bias,
            tau_sigma: s * 0.05,
            latency_ticks,
            ft_force_bias,
            ft_moment_bias,
            spring_factor,
        };
        let ws = chain.workspace();
        let mut p = Plant {
            nominal_tool: robot.tool,
            limits: robot.limits,
            body: chain.clone(),
            chain,
            ws,
            state: ArmState {
                q: robot.home,
                dq: Vector7::zeros(),
            },
            truth,
            dt,
            substeps: cfg.substeps,
            queue: [Vector7::zeros(); 3],
            head: 0,
            applied: Vector7::zeros(),
            measured: Vector7::zeros(),
            rng,
            payload: None,
            jac: vec![0.0; 6 * n],
            buf: vec![0.0; 4 * n],
            pose: Pose::identity(),
            twist: Twist::default(),
            jacobian: Jacobian::zeros(),
            spring: robot.counterbalance.map(|c| c.scaled(spring_factor)),
        };
        // Start holding still: the first commands are the gravity torques of the true arm.
        let g = p.gravity_now();
        p.queue = [g; 3];
        p.applied = g;
        p.measured = g;
        p.update_kinematics();
        Ok(p)
    }

    fn dof(&self) -> usize {
        self.chain.dof()
    }

    fn gravity_now(&mut self) -> Vector7 {
        let n = self.dof();
        let mut g = Vector7::zeros();
        self.chain.gravity_torque(
            &self.state.q.as_slice()[..n],
            &mut self.ws,
            &mut g.as_mut_slice()[..n],
        );
        g - self.passive_torque()
    }

    /// The counterbalance spring's torque at the current configuration (zero without one).
    fn passive_torque(&self) -> Vector7 {
        self.spring
            .map_or_else(Vector7::zeros, |c| c.torque(&self.state.q))
    }

    fn update_kinematics(&mut self) {
        let n = self.dof();
        let q = &self.state.q.as_slice()[..n];
        let iso = self
            .chain
            .frame_jacobian(q, &self.nominal_tool, &mut self.ws, &mut self.jac);
        self.jacobian = Jacobian::zeros();
        self.jacobian.as_mut_slice()[..6 * n].copy_from_slice(&self.jac);
        let v: Vector6<f64> = self.jacobian * self.state.dq;
        self.pose = iso;
        self.twist = Twist::new(
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        );
    }

    /// The true parameters of this episode.
    pub fn truth(&self) -> &PlantTruth {
        &self.truth
    }

    /// The joint state (the encoders: exact).
    pub fn state(&self) -> &ArmState {
        &self.state
    }

    /// The tool pose (true).
    pub fn tool_pose(&self) -> &Pose {
        &self.pose
    }

    /// The tool twist (true).
    pub fn tool_twist(&self) -> &Twist {
        &self.twist
    }

    /// The joint-torque sensors' reading of the last tick (applied torque, bias and noise).
    pub fn measured_torque(&self) -> &Vector7 {
        &self.measured
    }

    /// Attaches the shoe as a payload: `com` is its nominal centre of mass in the tool frame
    /// (metres); the plant adds its own mass and offset ([`PlantTruth`]). The payload is a point
    /// mass with the rotational inertia of a 25 cm × 10 cm × 10 cm box.
    pub fn grasp_payload(&mut self, com_in_tool: &Vector3<f64>) {
        let m = self.truth.garment_mass;
        let c_tool = com_in_tool + Vector3::from(self.truth.garment_com_shift);
        let c_tip = self.nominal_tool.transform_point(&c_tool.into()).coords;
        let (a, b, c) = (0.25, 0.1, 0.1);
        let inertia = Matrix3::from_diagonal(&Vector3::new(
            m * (b * b + c * c) / 12.0,
            m * (a * a + c * c) / 12.0,
            m * (a * a + b * b) / 12.0,
        ));
        self.chain = self.body.with_payload(m, c_tip, inertia);
        self.payload = Some((m, c_tool));
    }

    /// Drops the payload.
    pub fn release_payload(&mut self) {
        self.chain = self.body.clone();
        self.payload = None;
    }

    /// The payload's true mass (kg) and centre of mass in the tool frame, if one is held.
    pub fn payload(&self) -> Option<(f64, Vector3<f64>)> {
        self.payload
    }

    /// The wrist force/torque sensor's reading (tool frame: force N, moment N m about the tool
    /// point) of the external wrench `force`, `moment` (base frame) at `point` and of the
    /// payload's weight, with bias and noise `sigma` (N; a tenth of it in N m).
    pub fn wrist_reading(
        &mut self,
        force: &Vector3<f64>,
        moment: &Vector3<f64>,
        point: &Vector3<f64>,
        sigma: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let p = self.pose.translation.vector;
        let mut f = *force;
        let mut m = (point - p).cross(force) + moment;
        if let Some((mass, c_tool)) = self.payload {
            let w = self.chain.gravity * mass;
            let c = self.pose.rotation * c_tool;
            f += w;
            m += c.cross(&w);
        }
        let r_inv = self.pose.rotation.inverse();
        let mut f_s = r_inv * f + Vector3::from(self.truth.ft_force_bias);
        let mut m_s = r_inv * m + Vector3::from(self.truth.ft_moment_bias);
        for i in 0..3 {
            let nf: f64 = self.rng.sample(StandardNormal);
            let nm: f64 = self.rng.sample(StandardNormal);
            f_s[i] += sigma * nf;
            m_s[i] += 0.1 * sigma * nm;
        }
        (f_s, m_s)
    }

    /// One tick of `dt` under the commanded joint torque `tau_cmd` (N m; non-finite entries count
    /// as 0) with the external `force` (N, base frame) and `moment` (N m) applied at `point`. Returns
    /// whether a torque, velocity or position limit was hit.
    pub fn step(
        &mut self,
        tau_cmd: &Vector7,
        force: &Vector3<f64>,
        moment: &Vector3<f64>,
        point: &Vector3<f64>,
    ) -> bool {
        let n = self.dof();
        let lim = self.limits;
        let mut clipped = false;
        // Actuation latency: a ring of the last commands.
        let lat = self.truth.latency_ticks;
        self.queue[self.head] = *tau_cmd;
        let idx = (self.head + self.queue.len() - lat) % self.queue.len();
        let mut tau = self.queue[idx];
        self.head = (self.head + 1) % self.queue.len();
        for i in 0..MAX_DOF {
            if i >= n || !tau[i].is_finite() {
                clipped |= i < n;
                tau[i] = 0.0;
            }
            if tau[i].abs() > lim.tau_max[i] {
                tau[i] = tau[i].signum() * lim.tau_max[i];
                clipped = true;
            }
        }
        self.applied = tau;
        for i in 0..n {
            let noise: f64 = self.rng.sample(StandardNormal);
            self.measured[i] = tau[i] + self.truth.tau_bias[i] + self.truth.tau_sigma * noise;
        }
        // External wrench at the tool point: τ_ext = Jᵀ [f; (point − p) × f].
        let mut tau_ext = Vector7::zeros();
        if force.norm_squared() + moment.norm_squared() > 0.0 {
            let m = (point - self.pose.translation.vector).cross(force) + moment;
            let w = Vector6::new(force.x, force.y, force.z, m.x, m.y, m.z);
            tau_ext = self.jacobian.transpose() * w;
        }
        let h = self.dt / self.substeps as f64;
        let mut buf = std::mem::take(&mut self.buf);
        let (v, rest) = buf.split_at_mut(n);
        let (tq, ddq) = rest.split_at_mut(n);
        for sub in 0..self.substeps {
            let passive = self.passive_torque();
            for i in 0..n {
                let dq = self.state.dq[i];
                let friction =
                    self.truth.viscous[i] * dq + self.truth.coulomb[i] * (dq / 0.01).tanh();
                tq[i] = tau[i] + tau_ext[i] + passive[i] - friction;
                v[i] = dq;
            }
            if sub == 0 {
                // The workspace holds the joint transforms at this q (`update_kinematics` of the
                // last tick, or of `new`; nothing since changed q).
                self.chain
                    .aba_at_last_kinematics(v, tq, &mut self.ws, &mut ddq[..n]);
            } else {
                // The configuration-dependent terms (transforms, articulated inertias) stay those
                // of the tick's start; the velocity-dependent ones (bias forces, friction) are
                // new each substep.
                self.chain
                    .aba_same_configuration(v, tq, &mut self.ws, &mut ddq[..n]);
            }
            let q_old = self.state.q;
            for (i, &a) in ddq.iter().enumerate().take(n) {
                let mut dq = self.state.dq[i] + h * a;
                if !dq.is_finite() {
                    dq = 0.0;
                    clipped = true;
                }
                if dq.abs() > lim.dq_max[i] {
                    dq = dq.signum() * lim.dq_max[i];
                    clipped = true;
                }
                self.state.dq[i] = dq;
            }
            // Joint stops: a joint running into its position limit stops there by a plastic
            // impact through the arm's inertia (Δq̇ = λ M⁻¹ e_i with λ such that q̇_i = 0), so the
            // other joints feel the stop as a real arm does; zeroing q̇_i alone would leave them
            // moving as if the joint were free (seen: an arm at its elbow stop falling at 1.2 m/s).
            let mut stops = [false; MAX_DOF];
            for i in 0..n {
                let q = q_old[i] + h * self.state.dq[i];
                stops[i] = (q < lim.q_min[i] && self.state.dq[i] < 0.0)
                    || (q > lim.q_max[i] && self.state.dq[i] > 0.0);
            }
            if stops.iter().any(|&s| s) {
                clipped = true;
                self.impact(&stops);
            }
            for i in 0..n {
                let q = (q_old[i] + h * self.state.dq[i]).clamp(lim.q_min[i], lim.q_max[i]);
                self.state.q[i] = q;
            }
        }
        self.buf = buf;
        self.update_kinematics();
        clipped
    }

    /// Plastic impacts at the joint stops `stops`: for each stopped joint i in turn, q̇ += λ M⁻¹ e_i
    /// with λ = −q̇_i / (M⁻¹)_ii (the impulse that stops joint i, distributed by the true inertia).
    fn impact(&mut self, stops: &[bool; MAX_DOF]) {
        let n = self.dof();
        let mut m = vec![0.0; n * n];
        // Its own workspace: `ws` keeps the tick's ABA for the substeps that follow.
        let mut ws = self.chain.workspace();
        self.chain
            .crba(&self.state.q.as_slice()[..n], &mut ws, &mut m);
        let mut mm = tandem_control::MassMatrix::identity();
        for c in 0..n {
            for r in 0..n {
                mm[(r, c)] = m[c * n + r];
            }
        }
        let Some(chol) = mm.cholesky() else {
            for (i, &s) in stops.iter().enumerate() {
                if s {
                    self.state.dq[i] = 0.0;
                }
            }
            return;
        };
        for (i, &s) in stops.iter().enumerate().take(n) {
            if !s {
                continue;
            }
            let mut e = Vector7::zeros();
            e[i] = 1.0;
            let x = chol.solve(&e);
            if x[i] > 0.0 {
                let lambda = -self.state.dq[i] / x[i];
                self.state.dq += x * lambda;
            }
            self.state.dq[i] = 0.0;
        }
    }
}
