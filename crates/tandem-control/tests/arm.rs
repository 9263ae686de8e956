//! Kinematics and operational-space control of the simulated Panda.

use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;
use tandem_control::{
    ArmSim, CartesianCommand, Osc, OscGains, PANDA_READY, Panda, Pose, TaskInertia, Vector7,
    arm_tick, log_map, rotvec_exp,
};

fn q_within_limits() -> impl Strategy<Value = Vector7> {
    let lim = Panda::new().limits;
    let ranges: Vec<_> = (0..7).map(|i| lim.q_min[i]..lim.q_max[i]).collect();
    ranges.prop_map(Vector7::from_iterator)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn jacobian_equals_finite_differences(q in q_within_limits()) {
        let panda = Panda::with_hand();
        let kin = panda.kinematics(&q);
        let h = 1e-6;
        for i in 0..7 {
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            let fp = panda.forward_kinematics(&qp);
            let fm = panda.forward_kinematics(&qm);
            let dp = (fp.position - fm.position) / (2.0 * h);
            // Angular velocity: rotation from the minus to the plus pose, world frame.
            let dw = log_map(&fm.orientation, &fp.orientation) / (2.0 * h);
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
    let panda = Panda::with_hand();
    let q0 = Vector7::from(PANDA_READY);
    let mut sim = ArmSim::new(panda, q0, 0.001).unwrap();
    let osc = Osc::new(OscGains::default(), inertia, q0).unwrap();
    let cmd = CartesianCommand::hold(target);
    let mut within = true;
    for _ in 0..steps {
        let (out, _) = arm_tick(&mut sim, &osc, &cmd);
        let lim = &sim.panda.limits;
        within &= lim.contains(&sim.state.q);
        within &= (0..7)
            .all(|i| sim.state.dq[i].abs() <= lim.dq_max[i] && out.tau[i].abs() <= lim.tau_max[i]);
        assert!(out.tau.iter().all(|v| v.is_finite()));
    }
    (sim, within)
}

#[test]
fn osc_reaches_pose_within_1mm_and_1deg() {
    let start = Panda::with_hand().forward_kinematics(&Vector7::from(PANDA_READY));
    let targets = [
        Pose::new(
            start.position + Vector3::new(0.15, -0.2, -0.1),
            rotvec_exp(&Vector3::new(0.3, -0.2, 0.4)) * start.orientation,
        ),
        Pose::new(
            Vector3::new(0.45, 0.25, 0.35),
            UnitQuaternion::from_euler_angles(3.0, 0.3, 0.5),
        ),
        Pose::new(Vector3::new(0.3, -0.3, 0.6), start.orientation),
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
            let (sim, within) = run_to(*target, steps, inertia);
            let pose = sim.panda.forward_kinematics(&sim.state.q);
            let pos_err = (pose.position - target.position).norm();
            let ang_err = pose.orientation.angle_to(&target.orientation).to_degrees();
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
    let target = Pose::new(Vector3::new(3.0, 0.5, 0.4), UnitQuaternion::identity());
    let (sim, within) = run_to(target, 3000, TaskInertia::Operational);
    assert!(within);
    assert!(
        sim.state
            .q
            .iter()
            .chain(sim.state.dq.iter())
            .all(|v| v.is_finite())
    );
    let pose = sim.panda.forward_kinematics(&sim.state.q);
    // It got closer than it started.
    assert!((pose.position - target.position).norm() < 2.8);
}

#[test]
fn singular_configuration_and_bad_commands_give_finite_torques() {
    let panda = Panda::with_hand();
    // q = 0 except joint 4 and 6 at their limits near zero: arm stretched up, wrist aligned.
    let q = Vector7::from([0.0, 0.0, 0.0, -0.0698, 0.0, -0.0175, 0.0]);
    let mut sim = ArmSim::new(panda, q, 0.001).unwrap();
    let osc = Osc::new(
        OscGains::default(),
        TaskInertia::Operational,
        Vector7::from(PANDA_READY),
    )
    .unwrap();
    let kin = panda.kinematics(&q);
    let far = CartesianCommand::hold(Pose::new(
        kin.pose.position + Vector3::new(0.0, 0.0, 0.5),
        kin.pose.orientation,
    ));
    for _ in 0..500 {
        let (out, _) = arm_tick(&mut sim, &osc, &far);
        assert!(out.tau.iter().all(|v| v.is_finite()));
    }
    let mut nan = CartesianCommand::hold(kin.pose);
    nan.accel.linear[1] = f64::NAN;
    let out = osc.torque(&panda, &panda.kinematics(&sim.state.q), &sim.state, &nan);
    assert!(out.fallback);
    assert!(out.tau.iter().all(|v| v.is_finite()));
    let mut inf = CartesianCommand::hold(kin.pose);
    inf.pose.position[0] = f64::INFINITY;
    assert!(
        osc.torque(&panda, &panda.kinematics(&sim.state.q), &sim.state, &inf)
            .fallback
    );
    // Bad configuration is an error, not a panic.
    assert!(ArmSim::new(panda, Vector7::from_element(f64::NAN), 0.001).is_err());
    assert!(ArmSim::new(panda, Vector7::from_element(3.5), 0.001).is_err());
    assert!(ArmSim::new(panda, q, 0.0).is_err());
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
    let mut sim2 = ArmSim::new(panda, Vector7::from(PANDA_READY), 0.001).unwrap();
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
        let tau_max = Panda::new().limits.tau_max;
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
    let panda = Panda::with_hand();
    let mut q = Vector7::from(PANDA_READY);
    q[1] = 0.6;
    q[3] = -1.4;
    let kin = panda.kinematics(&q);
    let tau_max = panda.limits.tau_max;
    let rest = Vector7::from([0.0, -80.0, 0.0, -40.0, 0.0, 5.0, 0.0]);
    let (tau, s) = tandem_control::scale_to_torque_limits(&kin.gravity, &rest, &tau_max);
    assert!(
        s < 1.0,
        "the request must be infeasible for this test (s = {s})"
    );
    // Joint accelerations are those of the unsaturated command scaled by s: M q'' = s * rest.
    for i in 0..7 {
        let ddq = (tau[i] - kin.gravity[i]) / kin.inertia_diag[i];
        let want = s * rest[i] / kin.inertia_diag[i];
        assert!((ddq - want).abs() < 1e-9, "joint {i}: {ddq} vs {want}");
    }
}
