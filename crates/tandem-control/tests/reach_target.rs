//! Leave-one-demo-out on shared/data/reach-target (issue 3): a TP-HSMM learned by tandem-motion on
//! 8 demos (4 states, k-bins, EM, covariance regularisation 1e-6) is reproduced for the 9th demo's
//! frames (product of the frames' Gaussians per state, Calinon 2016 eq. 5; state sequence from
//! the durations-only forward variable over the held-out demo's own length T), the control
//! crate's LQT (batch and recursive, R = 1e-4 I, dt = 0.05 s) turns it into a trajectory from the
//! held-out demo's first sample, and the end-point error (distance between the trajectory's last
//! position and the demo's last position, in the data's units) is measured.
//!
//! Why the plain TP-HSMM + LQT misses the held-out end point (leave-one-out median 3.70,
//! measured): the demonstrations do not stop at the target, they pass through it at 5-13 units/s
//! (0.25-0.65 units per step) along the target frame's y axis, and their end points in the target
//! frame spread over y = -3.8 .. 4.6. An HSMM state is a static Gaussian: the last state's mean
//! lies about 6 units before the target (the middle of the final ~20 steps), so where the LQT
//! ends depends on how many steps the forward variable gives the last state (7 for the 72-step
//! demo, 29 for the 92-step one: errors 15.4 and 10.5). Tracking the held-out demo's own Viterbi
//! path does not fix it (median 3.5), nor do 3-10 states, k-means++ initialisation, joint frame
//! coupling, regularisation 1e-4..1, durations rescaled to T, position-only tracking, a zero initial
//! velocity, or a heavier final step of the last state's Gaussian (medians 3.7-9.4). The product is
//! formed correctly (an independent `A Σ Aᵀ`, `A μ + b` product over blocks diag(A, A), with
//! velocities rotated but not translated, gives the same figures).
//!
//! The end of the motion is therefore modelled explicitly, task-parameterized like the states:
//! `tandem_motion::TpGaussian::fit_end_points`, a one-component TP-GMM of the training demos'
//! final samples (their mean and covariance in each frame, the same features, frame coupling and
//! regularisation as the HSMM), reproduced for the held-out frames by the same product (eq. 5).
//! It is equivalent to a terminal HSMM state fitted to the final sample of each demo, and enters
//! the LQT as its final-step cost: Q_{T-1} = w Σ̂_end⁻¹ with
//! w = 1e4, i.e. the end point is a via-point at step T-1 (the figures are identical for w from
//! 1e3 to 1e6; w = 1 gives 3.0, w = 100 gives 2.16). Measured: leave-one-out median 2.23 (errors
//! 0.85 to 5.79), the same within 0.01 for 3-8 states, k-bins or k-means++, independent or joint
//! frames; in-sample 1.78. For comparison, predicting each held-out end point as the mean of the
//! other demos' end points in the target frame (the information the data holds) scores 2.14.
//!
//! The reference's figure (pbdlib-python, median 2.4, range 0.9-12.2) is IN-sample: reproductions
//! for the demos' own frames by a model trained on all 9. The plain TP-HSMM + LQT here matches it
//! in-sample (median 2.35).

mod common;

use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use tandem_control::{LinearSystem, Riccati, lqt_batch};
use tandem_motion::{FitOptions, Frame, Gaussian, Init, TpDemo, TpGaussian, TpHsmm, io};

/// Time step of reach-target (README), seconds.
const DT: f64 = 0.05;
/// Control cost R = 1e-4 I (as the reference).
const R: f64 = 1e-4;
/// Weight w of the terminal cost Q_{T-1} = w Σ̂_end⁻¹ (a via-point at the last step).
const TERMINAL_WEIGHT: f64 = 1e4;
/// Covariance regularisation (as the reference).
const REG: f64 = 1e-6;

/// The terminal Gaussian for `frames`: the end-point model of the training demos (mean and
/// covariance + REG I of their final samples in each frame, with the model's features and frame
/// coupling), mapped to the world and multiplied over the frames (Calinon 2016 eq. 5).
fn terminal_gaussian(model: &TpHsmm, train: &[TpDemo], frames: &[Frame]) -> Gaussian {
    TpGaussian::fit_end_points(train, &model.features, model.coupling, REG)
        .expect("end-point model")
        .reproduce(frames)
        .expect("terminal product")
}

fn sym(m: DMatrix<f64>) -> DMatrix<f64> {
    (&m + m.transpose()) * 0.5
}

/// Reproduces `model` for `test`'s frames over its length with the batch LQT (and checks the
/// recursive solver against it). With `terminal`, the last step's target is that Gaussian with
/// weight TERMINAL_WEIGHT. Returns the end-point error and the final position.
fn reproduce(model: &TpHsmm, test: &TpDemo, terminal: Option<&Gaussian>) -> (f64, [f64; 2]) {
    let sys = LinearSystem::double_integrator(2, DT).expect("system");
    let t_len = test.demo.len();
    let frames = test.frames.last().expect("frames");
    let rep = model
        .reproduce_for(frames, t_len, 1.0)
        .expect("reproduction");
    let lambda: Vec<DMatrix<f64>> = rep.gaussians.iter().map(|g| sym(g.lambda())).collect();
    let mut mu: Vec<DVector<f64>> = rep
        .state_seq
        .iter()
        .map(|&s| rep.gaussians[s].mu().clone())
        .collect();
    let mut q: Vec<DMatrix<f64>> = rep.state_seq.iter().map(|&s| lambda[s].clone()).collect();
    if let Some(g) = terminal {
        mu[t_len - 1] = g.mu().clone();
        q[t_len - 1] = sym(g.lambda()) * TERMINAL_WEIGHT;
    }
    let x0 = DVector::from_column_slice(test.demo.sample(0));
    let r = DMatrix::identity(2, 2) * R;
    let batch = lqt_batch(&sys, &mu, &q, &r, &x0).expect("batch LQT");
    // The online (fixed-size recursive) solver gives the same trajectory.
    let fsys = sys.to_fixed::<4, 2>().expect("4x2");
    let mut ric = Riccati::new(fsys, SMatrix::<f64, 2, 2>::identity() * R).expect("solver");
    let qf: Vec<SMatrix<f64, 4, 4>> = q
        .iter()
        .map(|m| SMatrix::from_fn(|i, j| m[(i, j)]))
        .collect();
    let muf: Vec<SVector<f64, 4>> = mu.iter().map(|m| SVector::from_fn(|i, _| m[i])).collect();
    ric.solve_gains(&qf).expect("gains");
    ric.solve_feedforward(&muf).expect("feed-forward");
    let mut xs = vec![SVector::<f64, 4>::zeros(); t_len];
    let mut us = vec![SVector::<f64, 2>::zeros(); t_len - 1];
    ric.rollout(&SVector::from_fn(|i, _| x0[i]), &mut xs, &mut us);
    let last = &batch.x[t_len - 1];
    for i in 0..4 {
        let scale = 1.0 + last[i].abs();
        assert!(
            (xs[t_len - 1][i] - last[i]).abs() < 1e-6 * scale,
            "recursive vs batch LQT at the end, coordinate {i}: {} vs {}",
            xs[t_len - 1][i],
            last[i]
        );
    }
    let end = test.demo.sample(t_len - 1);
    let err = ((last[0] - end[0]).powi(2) + (last[1] - end[1]).powi(2)).sqrt();
    assert!(err.is_finite(), "end-point error is not finite");
    (err, [last[0], last[1]])
}

fn fit(train: &[TpDemo], features: &tandem_motion::Features) -> TpHsmm {
    let mut opts = FitOptions::new(features.clone(), 4);
    opts.hsmm.em.init = Init::KBins;
    opts.hsmm.em.reg = REG;
    TpHsmm::fit(train, &opts).expect("TP-HSMM fit")
}

fn median(mut v: Vec<f64>) -> (f64, Vec<f64>) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v)
}

#[test]
fn reach_target_leave_one_out_end_point() {
    let Some(shared) = common::shared_dir("reach_target_leave_one_out_end_point") else {
        return;
    };
    let (demos, features) = io::read_tp_json(&shared.join("data/reach-target/reach_target.json"))
        .expect("reach-target JSON");
    assert_eq!(demos.len(), 9);
    let (mut loo_plain, mut loo_terminal) = (Vec::new(), Vec::new());
    for held in 0..demos.len() {
        let train: Vec<TpDemo> = demos
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != held)
            .map(|(_, d)| d.clone())
            .collect();
        let model = fit(&train, &features);
        let test = &demos[held];
        loo_plain.push(reproduce(&model, test, None).0);
        let term = terminal_gaussian(&model, &train, test.frames.last().expect("frames"));
        let (err, end) = reproduce(&model, test, Some(&term));
        // The LQT honours the terminal cost: it ends at the terminal Gaussian's mean.
        let miss = ((end[0] - term.mu()[0]).powi(2) + (end[1] - term.mu()[1]).powi(2)).sqrt();
        assert!(
            miss < 0.05,
            "demo {held}: LQT ends {miss} from the terminal mean"
        );
        loo_terminal.push(err);
    }
    // In-sample (the reference's setting): one model on all 9 demos, reproduced for each.
    let model = fit(&demos, &features);
    let (mut in_plain, mut in_terminal) = (Vec::new(), Vec::new());
    for test in &demos {
        in_plain.push(reproduce(&model, test, None).0);
        let term = terminal_gaussian(&model, &demos, test.frames.last().expect("frames"));
        in_terminal.push(reproduce(&model, test, Some(&term)).0);
    }
    let mut medians = Vec::new();
    for (kind, errs) in [
        ("leave-one-out, TP-HSMM + terminal TP-GMM", loo_terminal),
        ("leave-one-out, plain TP-HSMM", loo_plain),
        ("in-sample, TP-HSMM + terminal TP-GMM", in_terminal),
        ("in-sample, plain TP-HSMM", in_plain),
    ] {
        let (m, sorted) = median(errs);
        eprintln!(
            "reach-target {kind}: end-point errors {sorted:.2?}, median {m:.2} (reference: median 2.4 in-sample)"
        );
        medians.push(m);
    }
    // Measured: 2.23, 3.70, 1.78, 2.35.
    assert!(
        medians[0] < 2.4,
        "leave-one-out median {} (TP-HSMM + terminal) not below the reference's 2.4",
        medians[0]
    );
    assert!(
        medians[1] < 4.5,
        "plain TP-HSMM leave-one-out median {}",
        medians[1]
    );
    assert!(
        medians[2] < 2.4,
        "in-sample median {} (terminal)",
        medians[2]
    );
    assert!(medians[3] < 2.6, "plain in-sample median {}", medians[3]);
}
