//! Leave-one-demo-out on shared/data/reach-target (issue 3): a TP-HSMM learned by tandem-motion on
//! 8 demos is reproduced for the 9th demo's frames, the control crate's LQT (batch and recursive,
//! R = 1e-4 I, dt = 0.05 s, horizon = the held-out demo's length) turns the product Gaussians into
//! a trajectory from the held-out demo's first sample, and the end-point error (distance between
//! the trajectory's last position and the demo's last position) is measured.
//!
//! The reference's figure is a median of 2.4 units, for reproductions on the demos' OWN frames
//! (in-sample). Measured here (4 states, k-bins, reg 1e-6): leave-one-out medians 3.7 (independent
//! frames) and 8.1 (joint 8-D covariance); in-sample 2.35 (independent) and 3.8 (joint). The
//! held-out target is not reached to the reference's in-sample accuracy: the end point of a
//! held-out demo in the target frame varies by a few units between demos (0.8 to 5.7 units from
//! the frame origin), which bounds what the model can predict: even an oracle that predicts each
//! held-out end point as the mean of the other 8 demos' end points in the target frame has a
//! median error of 2.14. Other settings tried (6, 8, 10 states; regularisation 1e-2 to 16;
//! horizons 1.1-2x the demo; durations scaled to the horizon; position-only Q) gave leave-one-out
//! medians between 3.4 and 10. The assertion below is the figure
//! measured, with margin, so that a regression in the LQT or the reproduction shows.

mod common;

use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use tandem_control::{LinearSystem, Riccati, lqt_batch};
use tandem_motion::{FitOptions, FrameCoupling, Init, TpDemo, TpHsmm, io};

/// End-point errors over the held-out demos (`in_sample`: train on all demos instead).
fn end_point_errors(
    demos: &[TpDemo],
    features: &tandem_motion::Features,
    coupling: FrameCoupling,
    in_sample: bool,
) -> Vec<f64> {
    let dt = 0.05; // reach-target's time step (README)
    let sys = LinearSystem::double_integrator(2, dt).expect("system");
    let fsys = sys.to_fixed::<4, 2>().expect("4x2");
    let r = DMatrix::identity(2, 2) * 1e-4;
    let mut errs = Vec::new();
    for held in 0..demos.len() {
        let train: Vec<TpDemo> = demos
            .iter()
            .enumerate()
            .filter(|(i, _)| in_sample || *i != held)
            .map(|(_, d)| d.clone())
            .collect();
        let mut opts = FitOptions::new(features.clone(), 4);
        opts.hsmm.em.init = Init::KBins;
        opts.hsmm.em.reg = 1e-6;
        opts.coupling = coupling;
        let model = TpHsmm::fit(&train, &opts).expect("TP-HSMM fit");
        let test = &demos[held];
        let t_len = test.demo.len();
        let frames = test.frames.last().expect("frames");
        let rep = model
            .reproduce_for(frames, t_len, 1.0)
            .expect("reproduction");
        let lambda: Vec<DMatrix<f64>> = rep
            .gaussians
            .iter()
            .map(|g| {
                let l = g.lambda();
                (&l + l.transpose()) * 0.5
            })
            .collect();
        let mu: Vec<DVector<f64>> = rep
            .state_seq
            .iter()
            .map(|&s| rep.gaussians[s].mu().clone())
            .collect();
        let q: Vec<DMatrix<f64>> = rep.state_seq.iter().map(|&s| lambda[s].clone()).collect();
        let x0 = DVector::from_column_slice(test.demo.sample(0));
        let batch = lqt_batch(&sys, &mu, &q, &r, &x0).expect("batch LQT");
        // The online (fixed-size recursive) solver gives the same trajectory.
        let mut ric = Riccati::new(fsys, SMatrix::<f64, 2, 2>::identity() * 1e-4).expect("solver");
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
                "recursive vs batch, demo {held}"
            );
        }
        let end = test.demo.sample(t_len - 1);
        errs.push(((last[0] - end[0]).powi(2) + (last[1] - end[1]).powi(2)).sqrt());
    }
    errs.sort_by(f64::total_cmp);
    errs
}

#[test]
fn reach_target_leave_one_out_end_point() {
    let Some(shared) = common::shared_dir("reach_target_leave_one_out_end_point") else {
        return;
    };
    let (demos, features) = io::read_tp_json(&shared.join("data/reach-target/reach_target.json"))
        .expect("reach-target JSON");
    assert_eq!(demos.len(), 9);
    let mut medians = Vec::new();
    for coupling in [FrameCoupling::Independent, FrameCoupling::Joint] {
        for in_sample in [false, true] {
            let errs = end_point_errors(&demos, &features, coupling, in_sample);
            let median = errs[errs.len() / 2];
            let kind = if in_sample {
                "in-sample"
            } else {
                "leave-one-out"
            };
            eprintln!(
                "reach-target {kind} ({coupling:?} frames): end-point errors {errs:.2?}, median {median:.2} (reference: median 2.4 in-sample)"
            );
            medians.push(median);
        }
    }
    // Independent frames: leave-one-out median 3.70 measured, in-sample 2.35.
    assert!(medians[0] < 4.5, "leave-one-out median {}", medians[0]);
    assert!(medians[1] < 2.6, "in-sample median {}", medians[1]);
}
