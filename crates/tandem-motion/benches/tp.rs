//! Benchmarks (release) of the task-parameterized HSMM's reproduction, the executive's per-replan
//! cost: [`TpHsmm::reproduce_full_at`] for 3 frames with position, velocity and orientation
//! features (8 states, per-feature independent blocks, as the shoe-fitting primitives), and the
//! EM fit of such a model on 6 synthetic reaches of 110 samples each (60 + a 50-sample dwell).

use nalgebra::{DVector, Vector3};
use tandem_motion::quaternion::exp_identity;
use tandem_motion::{Demo, Features, FitOptions, Frame, FrameCoupling, TpDemo, TpHsmm};

fn frame(r: [f64; 3], b: [f64; 3]) -> Frame {
    Frame::with_orientation(
        None,
        DVector::from_row_slice(&b),
        exp_identity(&Vector3::from(r)),
    )
    .expect("frame")
}

/// Reach i: from a start frame to a goal frame (smooth step), orientation slerped between them.
fn reach(i: usize) -> TpDemo {
    let s = i as f64;
    let start = frame([0.1 * s, -0.1, 0.2 * s], [0.05 * s, 0.1, 0.0]);
    let goal = frame(
        [0.2, 0.1 * s, 1.0 - 0.2 * s],
        [0.6 - 0.03 * s, 0.1 * s - 0.2, 0.3],
    );
    let (x0, x1) = (
        Vector3::from_column_slice(start.b.as_slice()),
        Vector3::from_column_slice(goal.b.as_slice()),
    );
    let (q0, q1) = (start.q.expect("q"), goal.q.expect("q"));
    let n = 60;
    let rows: Vec<Vec<f64>> = (0..n)
        .map(|t| {
            let u = t as f64 / (n - 1) as f64;
            let h = u * u * (3.0 - 2.0 * u);
            let wob = 0.01 * (7.0 * u + s).sin();
            let x = x0 + (x1 - x0) * h + Vector3::new(wob, -wob, 0.5 * wob);
            let v = (x1 - x0) * (6.0 * u * (1.0 - u) / 0.59);
            let q = q0.slerp(&q1, h);
            vec![x.x, x.y, x.z, v.x, v.y, v.z, q.w, q.i, q.j, q.k]
        })
        .collect();
    TpDemo::with_constant_frames(
        Demo::from_rows(&rows).expect("rows"),
        vec![Frame::identity(3), start, goal],
    )
    .with_end_dwell(&Features::position_velocity_orientation(3), 50)
    .expect("dwell")
}

fn options() -> FitOptions {
    let mut o = FitOptions::new(Features::position_velocity_orientation(3), 8);
    o.coupling = FrameCoupling::IndependentFeatures;
    o.hsmm.em.reg = 4e-6;
    o.hsmm.em.max_iter = 30;
    o
}

#[divan::bench]
fn reproduce_full_at_3frames_pvo_8states(bencher: divan::Bencher) {
    let demos: Vec<TpDemo> = (0..6).map(reach).collect();
    let model = TpHsmm::fit(&demos, &options()).expect("fit");
    let frames = vec![
        Frame::identity(3),
        frame([0.3, 0.0, 0.1], [0.1, 0.0, 0.0]),
        frame([0.0, 0.2, 0.7], [0.55, 0.05, 0.3]),
    ];
    bencher.bench_local(|| model.reproduce_full_at(&frames, 1.5).expect("reproduce"));
}

#[divan::bench(sample_count = 10)]
fn fit_3frames_pvo_8states_6demos(bencher: divan::Bencher) {
    let demos: Vec<TpDemo> = (0..6).map(reach).collect();
    let o = options();
    bencher.bench_local(|| TpHsmm::fit(&demos, &o).expect("fit"));
}

fn main() {
    divan::main();
}
