//! Tracking a learned primitive with the simulated Panda: a TP-HSMM (tandem-motion) learned from
//! synthetic 3-D reaching demonstrations, reproduced for a new target frame, turned into per-state
//! pose targets, tracked by the receding-horizon LQT [`Tracker`] at 1 kHz through the
//! [`SpeedLimiter`] and the operational-space controller of the simulated arm.

use nalgebra::{DMatrix, DVector, SMatrix, SVector, UnitQuaternion, Vector3};
use tandem_control::*;
use tandem_motion::{Demo, Features, FitOptions, Frame, Speed, TpDemo, TpHsmm};

const DT: f64 = 0.01; // primitive / LQT step (s)
const STEPS: usize = 200; // 2 s demonstrations

fn start_pose() -> Pose {
    ArmModel::new(Robot::panda()).tool_pose(&Vector7::from(PANDA_READY))
}

/// Frame 1: at the target, rotated about z towards the approach direction.
fn target_frame(p0: &Vector3<f64>, target: &Vector3<f64>) -> Frame {
    let d = target - p0;
    let r =
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), d.y.atan2(d.x)).to_rotation_matrix();
    Frame::new(
        DMatrix::from_fn(3, 3, |i, j| r[(i, j)]),
        DVector::from_column_slice(target.as_slice()),
    )
    .unwrap()
}

/// A minimum-jerk reach from p0 to `target` with an upward arc of height `bump` (m).
fn demo(p0: &Vector3<f64>, target: &Vector3<f64>, bump: f64) -> TpDemo {
    let rows: Vec<Vec<f64>> = (0..STEPS)
        .map(|t| {
            let tf = (STEPS - 1) as f64 * DT;
            let s = t as f64 * DT / tf;
            let m = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
            let dm = (30.0 * s.powi(2) - 60.0 * s.powi(3) + 30.0 * s.powi(4)) / tf;
            let arc = bump * (std::f64::consts::PI * s).sin();
            let darc = bump * std::f64::consts::PI * (std::f64::consts::PI * s).cos() / tf;
            let p = p0 + (target - p0) * m + Vector3::z() * arc;
            let v = (target - p0) * dm + Vector3::z() * darc;
            vec![p.x, p.y, p.z, v.x, v.y, v.z]
        })
        .collect();
    let frames = vec![
        Frame::new(
            DMatrix::identity(3, 3),
            DVector::from_column_slice(p0.as_slice()),
        )
        .unwrap(),
        target_frame(p0, target),
    ];
    TpDemo::with_constant_frames(Demo::from_rows(&rows).unwrap(), frames)
}

fn learned_model() -> TpHsmm {
    let p0 = start_pose().translation.vector;
    let offsets = [
        (Vector3::new(0.25, 0.15, -0.10), 0.04),
        (Vector3::new(0.20, -0.20, -0.05), 0.05),
        (Vector3::new(0.30, 0.00, 0.05), 0.03),
        (Vector3::new(0.15, 0.25, -0.15), 0.045),
        (Vector3::new(0.25, -0.10, 0.10), 0.035),
        (Vector3::new(0.10, -0.25, 0.00), 0.04),
    ];
    let demos: Vec<TpDemo> = offsets
        .iter()
        .map(|(o, bump)| demo(&p0, &(p0 + o), *bump))
        .collect();
    let mut opts = FitOptions::new(Features::position_velocity(3), 6);
    opts.hsmm.em.reg = 1e-5;
    TpHsmm::fit(&demos, &opts).expect("TP-HSMM fit")
}

/// Per-state pose targets for the frames (orientation held at the start orientation).
fn targets(model: &TpHsmm, frames: &[Frame]) -> (Vec<PoseTarget>, Vec<usize>) {
    let rep = model
        .reproduce_for(frames, STEPS, Speed::Medium.duration_factor())
        .expect("reproduce");
    let q0 = start_pose().rotation;
    let states = rep
        .gaussians
        .iter()
        .map(|g| {
            let mu = g.mu();
            let l = g.lambda();
            let l = (&l + l.transpose()) * 0.5;
            PoseTarget::from_pv(
                Vector3::new(mu[0], mu[1], mu[2]),
                Vector3::new(mu[3], mu[4], mu[5]),
                &l,
                q0,
                1e3,
            )
            .expect("target")
        })
        .collect();
    (states, rep.state_seq)
}

struct Run {
    /// End-effector position at each tick.
    positions: Vec<Vector3<f64>>,
    /// Limited commanded linear acceleration at each tick.
    accels: Vec<Vector3<f64>>,
    /// Raw (tracker) commanded linear acceleration at each tick.
    raw_accels: Vec<Vector3<f64>>,
    /// Whether the limiter clipped, per tick.
    clipped: Vec<bool>,
    within_limits: bool,
    /// End-effector pose after the last tick.
    final_pose: Pose,
}

/// Runs the chain for `ticks`; `on_tick(k, tracker)` may update the targets.
fn run(
    states: &[PoseTarget],
    seq: &[usize],
    ticks: usize,
    mut on_tick: impl FnMut(usize, &mut Tracker),
) -> Run {
    let q0 = Vector7::from(PANDA_READY);
    let mut sim = ArmSim::new(Robot::panda(), q0, 0.001).unwrap();
    let lim = sim.model.robot.limits;
    let osc = Osc::new(OscGains::acceleration_only(), TaskInertia::Operational, q0).unwrap();
    let mut tracker = Tracker::new(TrackerConfig {
        dt: DT,
        ..Default::default()
    })
    .unwrap();
    tracker.set_plan(states, seq).unwrap();
    let mut limiter = SpeedLimiter::new(LimiterConfig::default()).unwrap();
    let mut out = Run {
        positions: vec![],
        accels: vec![],
        raw_accels: vec![],
        clipped: vec![],
        within_limits: true,
        final_pose: Pose::identity(),
    };
    for k in 0..ticks {
        on_tick(k, &mut tracker);
        let kin = sim.kinematics();
        let state = CartesianState {
            pose: kin.pose,
            twist: Osc::twist(&kin, &sim.state.dq),
        };
        let cmd = tracker.tick(&state);
        let limited = limiter.limit(&cmd, &state.twist, 1.0);
        let tau = osc.torque(&lim, &kin, &sim.state, &limited.command, &Vector7::zeros());
        sim.step_with(&kin, &tau.tau);
        assert!(tau.tau.iter().all(|v| v.is_finite()));
        out.within_limits &=
            lim.contains(&sim.state.q, 7) && (0..7).all(|i| sim.state.dq[i].abs() <= lim.dq_max[i]);
        out.positions.push(kin.pose.translation.vector);
        out.accels.push(limited.command.accel.linear);
        out.raw_accels.push(cmd.accel.linear);
        out.clipped.push(limited.clipped);
    }
    let q = sim.state.q;
    out.final_pose = sim.model.tool_pose(&q);
    out
}

/// The offline LQT solution (same model and weights as the tracker) from the start state.
fn offline_reference(states: &[PoseTarget], seq: &[usize], len: usize) -> Vec<SVector<f64, 12>> {
    let cfg = TrackerConfig {
        dt: DT,
        ..Default::default()
    };
    let sys = FixedSystem::<12, 6>::integrator(DT).unwrap();
    let mut r = SMatrix::<f64, 6, 6>::identity() * cfg.r_linear;
    for i in 3..6 {
        r[(i, i)] = cfg.r_angular;
    }
    let mut ric = Riccati::new(sys, r).unwrap();
    let at = |t: usize| &states[seq[t.min(seq.len() - 1)]];
    let q0 = start_pose().rotation;
    ric.solve_gains_with(len, |t| at(t).lambda).unwrap();
    ric.solve_feedforward_with(|t| at(t).lambda * at(t).mean_at(&q0))
        .unwrap();
    let mut x0 = SVector::<f64, 12>::zeros();
    x0.fixed_rows_mut::<3>(0)
        .copy_from(&start_pose().translation.vector);
    let mut xs = vec![SVector::zeros(); len];
    let mut us = vec![SVector::zeros(); len - 1];
    ric.rollout(&x0, &mut xs, &mut us);
    xs
}

#[test]
fn arm_follows_lqt_reference_of_learned_primitive() {
    let model = learned_model();
    let p0 = start_pose().translation.vector;
    // A new target, not among the demonstrations.
    let target = p0 + Vector3::new(0.22, 0.08, -0.05);
    let frames = vec![
        Frame::new(
            DMatrix::identity(3, 3),
            DVector::from_column_slice(p0.as_slice()),
        )
        .unwrap(),
        target_frame(&p0, &target),
    ];
    let (states, seq) = targets(&model, &frames);
    let window = TrackerConfig::default().horizon * 3 / 2;
    let reference = offline_reference(&states, &seq, window);
    let r = run(&states, &seq, 2500, |_, _| {});
    // Compare at every LQT step of the motion (2 s).
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for (k, x) in reference.iter().enumerate().take(STEPS) {
        let e = (r.positions[k * 10] - x.fixed_rows::<3>(0)).norm();
        sum += e;
        max = max.max(e);
    }
    let mean = sum / STEPS as f64;
    let end = r.positions.last().unwrap();
    let peak_speed = r
        .positions
        .windows(2)
        .map(|w| (w[1] - w[0]).norm() / 0.001)
        .fold(0.0, f64::max);
    eprintln!(
        "tracking a learned primitive (medium speed, peak {peak_speed:.2} m/s): mean error to the LQT reference {:.2} mm, max {:.2} mm; end {:.1} mm from the target",
        mean * 1e3,
        max * 1e3,
        (end - target).norm() * 1e3
    );
    assert!(mean < 0.01, "mean tracking error {mean} m");
    assert!(r.within_limits);
    assert!(peak_speed > 0.1, "not a medium-speed motion: {peak_speed}");
    assert!(
        (end - target).norm() < 0.02,
        "end {} mm from the target",
        (end - target).norm() * 1e3
    );
}

#[test]
fn moving_the_target_frame_mid_motion_bends_the_motion_smoothly() {
    let model = learned_model();
    let p0 = start_pose().translation.vector;
    let target = p0 + Vector3::new(0.22, 0.08, -0.05);
    let moved = target + Vector3::new(0.0, 0.06, 0.02);
    let frame0 = Frame::new(
        DMatrix::identity(3, 3),
        DVector::from_column_slice(p0.as_slice()),
    )
    .unwrap();
    let (states, seq) = targets(&model, &[frame0.clone(), target_frame(&p0, &target)]);
    // The foot moves at t = 1 s: the frame translates (its rotation is kept), so the product
    // Gaussians translate and the tracker reuses its gains.
    let mut frame1 = target_frame(&p0, &target);
    frame1.b = DVector::from_column_slice(moved.as_slice());
    let (moved_states, _) = targets(&model, &[frame0, frame1]);
    let mut full_resolve = None;
    let r = run(&states, &seq, 3000, |k, tr| {
        if k == 1000 {
            full_resolve = Some(tr.update_targets(&moved_states).unwrap());
        }
    });
    assert_eq!(
        full_resolve,
        Some(false),
        "a translation must reuse the gains"
    );
    let cfg = LimiterConfig::default();
    let bound = cfg.a_max_far;
    let jerk_step = cfg.jerk_max * cfg.dt;
    let mut max_jump: f64 = 0.0;
    for k in 1..r.accels.len() {
        assert!(
            r.accels[k].norm() <= bound + 1e-9,
            "tick {k}: |a| = {}",
            r.accels[k].norm()
        );
        max_jump = max_jump.max((r.accels[k] - r.accels[k - 1]).norm());
    }
    let raw_jump = (r.raw_accels[1000] - r.raw_accels[999]).norm();
    let end = r.positions.last().unwrap();
    eprintln!(
        "target moved by 6.3 cm at t = 1 s: tracker acceleration jump {raw_jump:.3} m/s² at the switch, after the limiter max jump per tick {max_jump:.3} m/s² (bound {jerk_step:.3}); |a| <= {bound} m/s²; {} of 3000 ticks clipped; end {:.1} mm from the moved target",
        r.clipped.iter().filter(|&&c| c).count(),
        (end - moved).norm() * 1e3
    );
    assert!(
        max_jump <= jerk_step + 1e-9,
        "acceleration jump {max_jump} per tick"
    );
    assert!(
        (end - moved).norm() < 0.02,
        "end {} mm from the moved target",
        (end - moved).norm() * 1e3
    );
    assert!(r.within_limits);
    // The path bends: halfway between the switch and the end it is already off the old path.
    let unmoved = run(&states, &seq, 3000, |_, _| {});
    assert!((r.positions[1500] - unmoved.positions[1500]).norm() > 0.01);
    assert!((r.positions[999] - unmoved.positions[999]).norm() < 1e-9);
}

#[test]
fn unreachable_and_degenerate_targets_stay_safe() {
    // A primitive whose targets are 2 m away (beyond the Panda's reach) with very high precision:
    // the limiter bounds the command, the torques saturate, nothing is NaN, the limits hold.
    let far = pose_at(Vector3::new(2.0, 1.0, 0.2), start_pose().rotation);
    let states = [PoseTarget::at_pose(&far, 1e8, 1e6)];
    let r = run(&states, &[0; 50], 1500, |_, _| {});
    assert!(r.within_limits);
    assert!(r.positions.iter().all(|p| p.iter().all(|v| v.is_finite())));
    let bound = LimiterConfig::default().a_max_far;
    assert!(r.accels.iter().all(|a| a.norm() <= bound + 1e-9));
    // A target with zero precision everywhere (nothing to track): the arm just stays put.
    let none = [PoseTarget::at_pose(&start_pose(), 0.0, 0.0)];
    let r = run(&none, &[0; 50], 500, |_, _| {});
    assert!((r.positions[499] - start_pose().translation.vector).norm() < 1e-3);
    // Updating with a NaN target is refused and the tracker keeps its plan.
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    tracker.set_plan(&states, &[0; 10]).unwrap();
    let mut bad = states;
    bad[0].position.x = f64::NAN;
    assert!(tracker.update_targets(&bad).is_err());
    assert!(tracker.update_targets(&[states[0], states[0]]).is_err());
    assert!(tracker.has_plan());
}

#[test]
fn position_and_orientation_tracked_together() {
    // A primitive of 10 states that moves 12 cm and turns the hand by 40 degrees about a tilted
    // axis; the tracker's LQT works in the tangent space of S³ at the current orientation.
    let start = start_pose();
    let axis = Vector3::new(0.3, -0.5, 1.0).normalize();
    let states: Vec<PoseTarget> = (0..=10)
        .map(|i| {
            let s = i as f64 / 10.0;
            let p = pose_at(
                start.translation.vector + Vector3::new(0.08, -0.06, 0.06) * s,
                exp_identity(&(axis * 40f64.to_radians() * s)) * start.rotation,
            );
            PoseTarget::at_pose(&p, 1e4, 3e3)
        })
        .collect();
    let seq: Vec<usize> = (0..150).map(|t| (t / 14).min(10)).collect();
    let r = run(&states, &seq, 3000, |_, _| {});
    assert!(r.within_limits);
    let goal = states[10];
    let end = r.positions.last().unwrap();
    let pose = r.final_pose;
    let ang = pose.rotation.angle_to(&goal.orientation).to_degrees();
    eprintln!(
        "position + orientation: end {:.2} mm and {ang:.3} deg from the goal",
        (end - goal.position).norm() * 1e3
    );
    assert!((end - goal.position).norm() < 2e-3);
    assert!(ang < 1.0);
}
