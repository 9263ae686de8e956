//! Benchmarks of the control crate (divan): recursive and batch LQT, receding-horizon re-solves,
//! and one 1 kHz arm tick. Run with `cargo bench -p tandem-control`.

use divan::{Bencher, black_box};
use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector3};
use tandem_control::*;

fn main() {
    divan::main();
}

/// A letter-C-like problem: 5 Gaussians over [x, y, dx, dy] in sequence, T = 200, dt = 0.01.
fn letter_like() -> (Vec<SMatrix<f64, 4, 4>>, Vec<SVector<f64, 4>>) {
    let mut q = Vec::new();
    let mut mu = Vec::new();
    for t in 0..200 {
        let s = t / 40;
        let a = s as f64;
        let mut m = SMatrix::<f64, 4, 4>::identity() * (1.0 + a);
        m[(0, 2)] = 0.1;
        m[(2, 0)] = 0.1;
        m[(2, 2)] = 0.05;
        m[(3, 3)] = 0.05;
        q.push(m);
        mu.push(SVector::from([
            a.cos() * 5.0,
            a.sin() * 5.0,
            -a.sin(),
            a.cos(),
        ]));
    }
    (q, mu)
}

#[divan::bench]
fn recursive_lqt_t200_4d(bencher: Bencher) {
    let (q, mu) = letter_like();
    let sys = FixedSystem::<4, 2>::integrator(0.01).unwrap();
    let mut ric = Riccati::new(sys, SMatrix::<f64, 2, 2>::identity() * 1e-4)
        .unwrap()
        .with_capacity(200);
    let mut xs = vec![SVector::<f64, 4>::zeros(); 200];
    let mut us = vec![SVector::<f64, 2>::zeros(); 199];
    let x0 = SVector::from([5.0, 0.0, 0.0, 0.0]);
    bencher.bench_local(|| {
        ric.solve_gains(black_box(&q)).unwrap();
        ric.solve_feedforward(black_box(&mu)).unwrap();
        ric.rollout(&x0, &mut xs, &mut us);
        black_box(xs[199])
    });
}

#[divan::bench]
fn batch_lqt_t200_4d(bencher: Bencher) {
    let (q, mu) = letter_like();
    let sys = LinearSystem::double_integrator(2, 0.01).unwrap();
    let dq: Vec<DMatrix<f64>> = q
        .iter()
        .map(|m| DMatrix::from_column_slice(4, 4, m.as_slice()))
        .collect();
    let dmu: Vec<DVector<f64>> = mu
        .iter()
        .map(|m| DVector::from_column_slice(m.as_slice()))
        .collect();
    let r = DMatrix::identity(2, 2) * 1e-4;
    let x0 = DVector::from_vec(vec![5.0, 0.0, 0.0, 0.0]);
    bencher.bench_local(|| black_box(lqt_batch(&sys, &dmu, &dq, &r, &x0).unwrap().cost));
}

fn pose_plan() -> (Vec<PoseTarget>, Vec<usize>, CartesianState) {
    let start = ArmModel::new(Robot::panda()).tool_pose(&Vector7::from(PANDA_READY));
    let states: Vec<PoseTarget> = (0..6)
        .map(|k| {
            let mut p = start;
            p.translation.vector +=
                Vector3::new(0.03 * k as f64, -0.02 * k as f64, -0.01 * k as f64);
            p.rotation =
                exp_identity(&Vector3::new(0.05 * k as f64, 0.0, 0.1 * k as f64)) * p.rotation;
            let mut t = PoseTarget::at_pose(&p, 1e4 * (1.0 + k as f64), 1e3);
            t.lambda[(0, 1)] = 500.0;
            t.lambda[(1, 0)] = 500.0;
            for i in 6..12 {
                t.lambda[(i, i)] = 10.0;
            }
            t
        })
        .collect();
    let seq: Vec<usize> = (0..300).map(|t| (t / 50).min(5)).collect();
    let state = CartesianState {
        pose: start,
        twist: Twist::default(),
    };
    (states, seq, state)
}

/// Riccati gain + feed-forward pass for position + orientation (12-dim state), horizon 200.
#[divan::bench]
fn resolve_pose_full_h200(bencher: Bencher) {
    let (states, seq, _) = pose_plan();
    let sys = FixedSystem::<12, 6>::integrator(0.01).unwrap();
    let mut ric = Riccati::new(sys, SMatrix::<f64, 6, 6>::identity() * 1e-3)
        .unwrap()
        .with_capacity(200);
    let base = states[0].orientation;
    let qmu: Vec<SVector<f64, 12>> = states.iter().map(|s| s.lambda * s.mean_at(&base)).collect();
    bencher.bench_local(|| {
        ric.solve_gains_with(200, |t| states[seq[t]].lambda)
            .unwrap();
        ric.solve_feedforward_with(|t| qmu[seq[t]]).unwrap();
        black_box(*ric.feedforward(0))
    });
}

/// Feed-forward pass only (targets translated, gains reused), horizon 200.
#[divan::bench]
fn resolve_pose_feedforward_h200(bencher: Bencher) {
    let (states, seq, _) = pose_plan();
    let sys = FixedSystem::<12, 6>::integrator(0.01).unwrap();
    let mut ric = Riccati::new(sys, SMatrix::<f64, 6, 6>::identity() * 1e-3)
        .unwrap()
        .with_capacity(200);
    ric.solve_gains_with(200, |t| states[seq[t]].lambda)
        .unwrap();
    let base = states[0].orientation;
    let qmu: Vec<SVector<f64, 12>> = states.iter().map(|s| s.lambda * s.mean_at(&base)).collect();
    bencher.bench_local(|| {
        ric.solve_feedforward_with(|t| qmu[seq[t]]).unwrap();
        black_box(*ric.feedforward(0))
    });
}

/// The Tracker's own re-solve (window of 1.5 horizons = 300 steps for the gains), full and
/// feed-forward only (what happens at 50-100 Hz when a frame translates).
#[divan::bench(args = [true, false])]
fn tracker_resolve(bencher: Bencher, full: bool) {
    let (states, seq, state) = pose_plan();
    let mut tr = Tracker::new(TrackerConfig::default()).unwrap();
    tr.set_plan(&states, &seq).unwrap();
    tr.resolve(&state).unwrap();
    let mut moved = states.clone();
    bencher.bench_local(|| {
        if full {
            moved[0].lambda[(2, 2)] += 1.0;
        } else {
            moved[0].position.x += 1e-4;
        }
        tr.update_targets(&moved).unwrap();
        black_box(tr.resolve(&state).unwrap())
    });
}

/// One tick of the tracker alone (no re-solve due).
#[divan::bench]
fn tracker_tick(bencher: Bencher) {
    let (states, seq, state) = pose_plan();
    let mut tr = Tracker::new(TrackerConfig {
        replan_period: usize::MAX,
        ..Default::default()
    })
    .unwrap();
    tr.set_plan(&states, &seq).unwrap();
    tr.tick(&state);
    bencher.bench_local(|| black_box(tr.tick(black_box(&state))));
}

/// The controller's model at the ready pose (moving): tool pose, J, J̇ q̇, M (CRBA), C q̇ + g and
/// g (RNEA) of the Panda.
#[divan::bench]
fn model_kinematics_panda(bencher: Bencher) {
    let mut model = ArmModel::new(Robot::panda());
    let q = Vector7::from(PANDA_READY);
    let dq = Vector7::from([0.1, -0.2, 0.15, 0.3, -0.1, 0.2, -0.25]);
    bencher.bench_local(|| black_box(model.kinematics(black_box(&q), black_box(&dq))));
}

/// One 1 kHz arm tick: the model (pose, J, J̇ q̇, M, C q̇ + g), OSC torque, one dynamics step.
#[divan::bench]
fn arm_tick_1khz(bencher: Bencher) {
    let q0 = Vector7::from(PANDA_READY);
    let mut sim = ArmSim::new(Robot::panda(), q0, 0.001).unwrap();
    let osc = Osc::new(OscGains::default(), TaskInertia::Operational, q0).unwrap();
    let mut target = sim.model.tool_pose(&q0);
    target.translation.vector.x += 0.05;
    let cmd = CartesianCommand::hold(target);
    bencher.bench_local(|| black_box(arm_tick(&mut sim, &osc, black_box(&cmd))));
}

/// The limiter alone.
#[divan::bench]
fn limiter_tick(bencher: Bencher) {
    let mut l = SpeedLimiter::new(LimiterConfig::default()).unwrap();
    let mut cmd = CartesianCommand::default();
    cmd.accel.linear = Vector3::new(3.0, 1.0, -2.0);
    let v = Twist::new(Vector3::new(0.2, 0.1, 0.0), Vector3::zeros());
    bencher.bench_local(|| black_box(l.limit(black_box(&cmd), &v, 0.4)));
}

/// The whole 1 kHz chain per tick, averaged over 1 s of simulated time (1000 ticks, with the
/// tracker's 50 Hz feed-forward re-solves and its first full solve): tracker, limiter, OSC and
/// one arm dynamics step. Divide by 1000 for the per-tick cost.
#[divan::bench]
fn chain_1s_of_ticks(bencher: Bencher) {
    let (states, seq, _) = pose_plan();
    let robot = Robot::panda();
    let q0 = Vector7::from(PANDA_READY);
    let osc = Osc::new(OscGains::acceleration_only(), TaskInertia::Operational, q0).unwrap();
    let lim = robot.limits;
    bencher.bench_local(|| {
        let mut sim = ArmSim::new(robot.clone(), q0, 0.001).unwrap();
        let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
        tracker.set_plan(&states, &seq).unwrap();
        let mut limiter = SpeedLimiter::new(LimiterConfig::default()).unwrap();
        for _ in 0..1000 {
            let kin = sim.kinematics();
            let state = CartesianState {
                pose: kin.pose,
                twist: Osc::twist(&kin, &sim.state.dq),
            };
            let cmd = tracker.tick(&state);
            let limited = limiter.limit(&cmd, &state.twist, 1.0);
            let tau = osc.torque(&lim, &kin, &sim.state, &limited.command, &Vector7::zeros());
            sim.step_with(&kin, &tau.tau);
        }
        black_box(sim.state.q)
    });
}
