//! Kinematics and operational-space control of the simulated Panda.

use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;
use tandem_control::{
    ArmModel, ArmSim, ArmState, CartesianCommand, Osc, OscGains, PANDA_READY, Pose, Robot,
    TaskInertia, Vector7, arm_tick, exp_identity, log_map, pose_at,
};

fn q_within_limits() -> impl Strategy<Value = Vector7> {
    let lim = Robot::panda().limits;
    let ranges: Vec<_> = (0..7).map(|i| lim.q_min[i]..lim.q_max[i]).collect();
    ranges.prop_map(Vector7::from_iterator)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn jacobian_equals_finite_differences(q in q_within_limits()) {
        let mut model = ArmModel::new(Robot::panda());
        let kin = model.kinematics(&q, &Vector7::zeros());
        let h = 1e-6;
        for i in 0..7 {
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            let fp = model.tool_pose(&qp);
            let fm = model.tool_pose(&qm);
            let dp = (fp.translation.vector - fm.translation.vector) / (2.0 * h);
            // Angular velocity: rotation from the minus to the plus pose, world frame.
            let dw = log_map(&fm.rotation, &fp.rotation) / (2.0 * h);
            for r in 0..3 {
                prop_assert!((kin.jacobian[(r, i)] - dp[r]).abs() < 1e-6, "linear ({r},{i})");
                prop_assert!((kin.jacobian[(r + 3, i)] - dw[r]).abs() < 1e-6, "angular ({r},{i})");
            }
        }
    }
}

/// Runs the OSC to a fixed pose for `steps` ticks; returns the final sim and whether the joint
/// limits were always respected.
fn run_to(target: Pose, steps: usize, inertia: TaskInertia) -> (ArmSim, bool) {
    let q0 = Vector7::from(PANDA_READY);
    let mut sim = ArmSim::new(Robot::panda(), q0, 0.001).unwrap();
    let osc = Osc::new(OscGains::default(), inertia, q0).unwrap();
    let cmd = CartesianCommand::hold(target);
    let mut within = true;
    for _ in 0..steps {
        let (out, _) = arm_tick(&mut sim, &osc, &cmd);
        let lim = &sim.model.robot.limits;
        within &= lim.contains(&sim.state.q, 7);
        within &= (0..7)
            .all(|i| sim.state.dq[i].abs() <= lim.dq_max[i] && out.tau[i].abs() <= lim.tau_max[i]);
        assert!(out.tau.iter().all(|v| v.is_finite()));
    }
    (sim, within)
}

#[test]
fn osc_reaches_pose_within_1mm_and_1deg() {
    let start = ArmModel::new(Robot::panda()).tool_pose(&Vector7::from(PANDA_READY));
    let targets = [
        pose_at(
            start.translation.vector + Vector3::new(0.15, -0.2, -0.1),
            exp_identity(&Vector3::new(0.3, -0.2, 0.4)) * start.rotation,
        ),
        pose_at(
            Vector3::new(0.45, 0.25, 0.35),
            UnitQuaternion::from_euler_angles(3.0, 0.3, 0.5),
        ),
        pose_at(Vector3::new(0.3, -0.3, 0.6), start.rotation),
    ];
    // The paper's rigid-body approximation ignores the configuration-dependent inertia, so it
    // settles more slowly: give it 6 s instead of 3 s.
    let modes = [
        (TaskInertia::Operational, 3000),
        (
            TaskInertia::RigidBody {
                mass: 8.0,
                inertia: nalgebra::Matrix3::identity() * 0.3,
            },
            6000,
        ),
    ];
    for (inertia, steps) in modes {
        for target in &targets {
            let (mut sim, within) = run_to(*target, steps, inertia);
            let q = sim.state.q;
            let pose = sim.model.tool_pose(&q);
            let pos_err = (pose.translation.vector - target.translation.vector).norm();
            let ang_err = pose.rotation.angle_to(&target.rotation).to_degrees();
            eprintln!(
                "{inertia:?}: position error {:.3} mm, orientation error {:.3} deg",
                pos_err * 1e3,
                ang_err
            );
            assert!(pos_err < 1e-3, "position error {pos_err} m");
            assert!(ang_err < 1.0, "orientation error {ang_err} deg");
            assert!(within, "joint limits violated");
        }
    }
}

#[test]
fn unreachable_target_saturates_safely() {
    // 3 m away: beyond the Panda's reach (~0.86 m). The arm stretches out, torques saturate,
    // nothing becomes NaN and the limits hold.
    let target = pose_at(Vector3::new(3.0, 0.5, 0.4), UnitQuaternion::identity());
    let (mut sim, within) = run_to(target, 3000, TaskInertia::Operational);
    assert!(within);
    assert!(
        sim.state
            .q
            .iter()
            .chain(sim.state.dq.iter())
            .all(|v| v.is_finite())
    );
    let q = sim.state.q;
    let pose = sim.model.tool_pose(&q);
    // It moved towards the target: at least 0.3 m closer than the ready pose (which is already
    // under 2.8 m away, so a bound on the distance alone would hold without any motion).
    let start = ArmModel::new(Robot::panda()).tool_pose(&Vector7::from(PANDA_READY));
    let (d0, d1) = (
        (start.translation.vector - target.translation.vector).norm(),
        (pose.translation.vector - target.translation.vector).norm(),
    );
    assert!(d1 < d0 - 0.3, "start {d0} m, end {d1} m");
}

#[test]
fn singular_configuration_and_bad_commands_give_finite_torques() {
    // q = 0 except joint 4 and 6 at their limits near zero: arm stretched up, wrist aligned.
    let q = Vector7::from([0.0, 0.0, 0.0, -0.0698, 0.0, -0.0175, 0.0]);
    let mut sim = ArmSim::new(Robot::panda(), q, 0.001).unwrap();
    let osc = Osc::new(
        OscGains::default(),
        TaskInertia::Operational,
        Vector7::from(PANDA_READY),
    )
    .unwrap();
    let kin = sim.kinematics();
    let far = CartesianCommand::hold(pose_at(
        kin.pose.translation.vector + Vector3::new(0.0, 0.0, 0.5),
        kin.pose.rotation,
    ));
    for _ in 0..500 {
        let (out, _) = arm_tick(&mut sim, &osc, &far);
        assert!(out.tau.iter().all(|v| v.is_finite()));
    }
    let mut nan = CartesianCommand::hold(kin.pose);
    nan.accel.linear[1] = f64::NAN;
    let lim = sim.model.robot.limits;
    let zero = Vector7::zeros();
    let out = osc.torque(&lim, &sim.kinematics(), &sim.state, &nan, &zero);
    assert!(out.fallback);
    assert!(out.tau.iter().all(|v| v.is_finite()));
    let mut inf = CartesianCommand::hold(kin.pose);
    inf.pose.translation.vector[0] = f64::INFINITY;
    assert!(
        osc.torque(&lim, &sim.kinematics(), &sim.state, &inf, &zero)
            .fallback
    );
    // Bad configuration is an error, not a panic.
    assert!(ArmSim::new(Robot::panda(), Vector7::from_element(f64::NAN), 0.001).is_err());
    assert!(ArmSim::new(Robot::panda(), Vector7::from_element(3.5), 0.001).is_err());
    assert!(ArmSim::new(Robot::panda(), q, 0.0).is_err());
    let bad_gains = OscGains {
        kp_pos: -1.0,
        ..OscGains::default()
    };
    assert!(Osc::new(bad_gains, TaskInertia::Operational, q).is_err());
    assert!(
        Osc::new(
            OscGains::default(),
            TaskInertia::RigidBody {
                mass: 0.0,
                inertia: nalgebra::Matrix3::identity()
            },
            q
        )
        .is_err()
    );
    // A NaN torque in the simulator is replaced, not propagated.
    let mut sim2 = ArmSim::new(Robot::panda(), Vector7::from(PANDA_READY), 0.001).unwrap();
    let flags = sim2.step(&Vector7::from_element(f64::NAN));
    assert!(flags.torque_clipped);
    assert!(sim2.state.q.iter().all(|v| v.is_finite()));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// Torque-feasible scaling keeps every joint within its limit (when gravity alone is), keeps
    /// gravity, scales the rest uniformly (same direction), and leaves feasible torques alone.
    #[test]
    fn torque_scaling_keeps_gravity_and_direction(
        g in proptest::collection::vec(-60.0..60.0f64, 7),
        rest in proptest::collection::vec(-200.0..200.0f64, 7),
    ) {
        let tau_max = Robot::panda().limits.tau_max;
        let mut g = Vector7::from_iterator(g);
        for i in 4..7 {
            g[i] *= 0.15; // wrist gravity within the 12 Nm limits
        }
        let rest = Vector7::from_iterator(rest);
        let (tau, s) = tandem_control::scale_to_torque_limits(&g, &rest, &tau_max);
        prop_assert!((0.0..=1.0).contains(&s));
        for i in 0..7 {
            prop_assert!(tau[i].abs() <= tau_max[i] + 1e-9, "joint {i}: {} > {}", tau[i], tau_max[i]);
        }
        let back = (tau - g) / s.max(1e-300);
        if s > 0.0 {
            prop_assert!((back - rest).norm() <= 1e-9 * rest.norm().max(1.0));
        }
        let feasible = (0..7).all(|i| (g[i] + rest[i]).abs() <= tau_max[i]);
        prop_assert_eq!(feasible, s == 1.0);
    }
}

#[test]
fn saturated_braking_does_not_let_the_arm_fall() {
    // An outstretched arm moving forward and down is decelerated hard: per-joint clipping at the
    // shoulder's limit would drop the gravity compensation; the scaled torque never does.
    let mut model = ArmModel::new(Robot::panda());
    let mut q = Vector7::from(PANDA_READY);
    q[1] = 0.6;
    q[3] = -1.4;
    let kin = model.kinematics(&q, &Vector7::zeros());
    let tau_max = model.robot.limits.tau_max;
    let rest = Vector7::from([0.0, -80.0, 0.0, -40.0, 0.0, 5.0, 0.0]);
    let (tau, s) = tandem_control::scale_to_torque_limits(&kin.gravity, &rest, &tau_max);
    assert!(
        s < 1.0,
        "the request must be infeasible for this test (s = {s})"
    );
    // Joint accelerations are those of the unsaturated command scaled by s: M q'' = s * rest
    // (at rest, so C q' + g = g), with the full mass matrix of the model.
    let chol = kin.mass.cholesky().unwrap();
    let ddq = chol.solve(&(tau - kin.nle));
    let want = chol.solve(&(rest * s));
    for i in 0..7 {
        assert!(
            (ddq[i] - want[i]).abs() < 1e-9,
            "joint {i}: {} vs {}",
            ddq[i],
            want[i]
        );
    }
}

/// A small deterministic generator (xorshift64*) for the random configurations below.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
}

/// `count` configurations of the Panda at least `margin` (rad) inside the joint limits (so the
/// joint-limit repulsion is off) whose J M⁻¹ Jᵀ has its smallest eigenvalue above 0.03, three
/// times the OSC's singularity threshold (so the singularity damping is off: every Cholesky pivot
/// is at least the smallest eigenvalue). About 40% of the Panda's configurations qualify; the
/// largest smallest eigenvalue is about 0.06.
fn regular_configurations(
    model: &mut ArmModel,
    rng: &mut Rng,
    count: usize,
    margin: f64,
) -> Vec<Vector7> {
    let lim = model.robot.limits;
    let mut out = Vec::new();
    for _ in 0..100 * count {
        if out.len() == count {
            break;
        }
        let q = Vector7::from_fn(|i, _| rng.range(lim.q_min[i] + margin, lim.q_max[i] - margin));
        let kin = model.kinematics(&q, &Vector7::zeros());
        let m_inv_jt = kin
            .mass
            .cholesky()
            .unwrap()
            .solve(&kin.jacobian.transpose());
        let jmj = kin.jacobian * m_inv_jt;
        if jmj.symmetric_eigenvalues().min() > 0.03 {
            out.push(q);
        }
    }
    assert_eq!(out.len(), count, "too few regular configurations");
    out
}

#[test]
fn null_space_torque_causes_no_task_acceleration() {
    // The posture torque τ0 is projected by N = I − Jᵀ J̄ᵀ with J̄ = M⁻¹ Jᵀ Λ (dynamically
    // consistent): holding the current pose at rest with the posture far from q_null, the whole
    // torque beyond C q̇ + g is N τ0, and J M⁻¹ N τ0 = 0.
    let mut model = ArmModel::new(Robot::panda());
    let lim = model.robot.limits;
    let mut rng = Rng(0x5eed_1234_abcd_0001);
    let osc = Osc::new(
        OscGains::default(),
        TaskInertia::Operational,
        Vector7::from(PANDA_READY),
    )
    .unwrap();
    let mut worst: f64 = 0.0;
    for q in regular_configurations(&mut model, &mut rng, 8, 0.2) {
        let dist = (q - osc.q_null()).norm();
        assert!(dist > 0.5, "posture too close to q_null: {dist}");
        let state = ArmState {
            q,
            dq: Vector7::zeros(),
        };
        let kin = model.kinematics(&q, &state.dq);
        let cmd = CartesianCommand::hold(kin.pose);
        let out = osc.torque(&lim, &kin, &state, &cmd, &Vector7::zeros());
        assert!(!out.fallback && !out.saturated, "{out:?}");
        let chol = kin.mass.cholesky().unwrap();
        let ddq = chol.solve(&(out.tau - kin.nle));
        // The posture does act on the joints (a meaningful test) ...
        assert!(ddq.norm() > 1.0, "posture acceleration {}", ddq.norm());
        // ... but not on the task.
        let task = kin.jacobian * ddq;
        worst = worst.max(task.norm());
        assert!(task.norm() < 1e-6, "task acceleration {task} at {q}");
    }
    eprintln!("null space: largest task acceleration {worst:.2e}");
}

#[test]
fn acceleration_only_realises_the_commanded_cartesian_acceleration() {
    // With no Cartesian gains, F = Λ (a* − J̇ q̇) and C q̇ + g compensated: on the model itself
    // J q̈ + J̇ q̇ = a* (the posture acts in the null space). Checked without trusting the model's
    // J̇ q̇: the end-effector twist J(q(t)) q̇(t) along q(t) = q + t q̇ + t²/2 q̈ is differentiated
    // numerically. The joint damping D_j q̇ of the gains is joint-space damping applied outside
    // the null space (the module's formula), so it is set to zero for the exact identity and its
    // leak J M⁻¹ D_j q̇ checked separately.
    let mut model = ArmModel::new(Robot::panda());
    let lim = model.robot.limits;
    let mut rng = Rng(0x0dd_ba11_cafe_0002);
    let exact = OscGains {
        joint_damping: 0.0,
        ..OscGains::acceleration_only()
    };
    let osc = Osc::new(exact, TaskInertia::Operational, Vector7::from(PANDA_READY)).unwrap();
    let damped = Osc::new(
        OscGains::acceleration_only(),
        TaskInertia::Operational,
        Vector7::from(PANDA_READY),
    )
    .unwrap();
    let mut worst: f64 = 0.0;
    for q in regular_configurations(&mut model, &mut rng, 8, 0.2) {
        let dq = Vector7::from_fn(|_, _| rng.range(-0.6, 0.6));
        let state = ArmState { q, dq };
        let kin = model.kinematics(&q, &dq);
        let mut cmd = CartesianCommand::hold(kin.pose);
        for i in 0..3 {
            cmd.accel.linear[i] = rng.range(-2.0, 2.0);
            cmd.accel.angular[i] = rng.range(-3.0, 3.0);
        }
        let want = nalgebra::Vector6::new(
            cmd.accel.linear.x,
            cmd.accel.linear.y,
            cmd.accel.linear.z,
            cmd.accel.angular.x,
            cmd.accel.angular.y,
            cmd.accel.angular.z,
        );
        let out = osc.torque(&lim, &kin, &state, &cmd, &Vector7::zeros());
        assert!(!out.fallback && !out.saturated, "{out:?}");
        let chol = kin.mass.cholesky().unwrap();
        let ddq = chol.solve(&(out.tau - kin.nle));
        // With the model's own J̇ q̇.
        let got = kin.jacobian * ddq + kin.bias_accel;
        assert!((got - want).norm() < 1e-6, "{got} vs {want}");
        // Independently: central difference of the twist along the motion.
        let h = 1e-5;
        let mut twist_at = |t: f64| {
            let qt = q + dq * t + ddq * (0.5 * t * t);
            let (_, j) = model.pose_and_jacobian(&qt);
            j * (dq + ddq * t)
        };
        let numeric = (twist_at(h) - twist_at(-h)) / (2.0 * h);
        worst = worst.max((numeric - want).norm());
        assert!((numeric - want).norm() < 1e-5, "{numeric} vs {want}");
        // The default joint damping leaks exactly − J M⁻¹ D_j q̇ into the task.
        let out_d = damped.torque(&lim, &kin, &state, &cmd, &Vector7::zeros());
        assert!(!out_d.saturated);
        let ddq_d = chol.solve(&(out_d.tau - kin.nle));
        let leak = -(kin.jacobian * chol.solve(&(dq * damped.gains().joint_damping)));
        let got_d = kin.jacobian * ddq_d + kin.bias_accel;
        assert!(
            (got_d - want - leak).norm() < 1e-6,
            "{got_d} vs {want} + {leak}"
        );
    }
    eprintln!("realised Cartesian acceleration: largest error (numerical J̇ q̇) {worst:.2e}");
}
