//! Task-parameterized conformance on shared/data/reach-target (pbdlib-python reference:
#![allow(clippy::needless_range_loop)]
//! -2154.17 per demo after EM with 4 states, position+velocity in 2 frames, reg 1e-6).

mod common;

use tandem_motion::{FitOptions, FrameCoupling, Init, TpDemo, TpHsmm, TransUpdate, io};

fn opts(features: tandem_motion::Features, coupling: FrameCoupling, compat: bool) -> FitOptions {
    let mut o = FitOptions::new(features, 4);
    o.hsmm.em.init = Init::KBins;
    o.hsmm.em.reg = 1e-6;
    o.coupling = coupling;
    if compat {
        o.hsmm.em.trans_update = TransUpdate::PbdlibCompat;
    }
    o
}

fn load(shared: &std::path::Path) -> (Vec<TpDemo>, tandem_motion::Features) {
    io::read_tp_json(&shared.join("data/reach-target/reach_target.json")).unwrap()
}

#[test]
fn reach_target_loglik_matches_reference() {
    let Some(shared) = common::shared_dir("reach_target_loglik_matches_reference") else {
        return;
    };
    let (demos, features) = load(&shared);
    assert_eq!(demos.len(), 9);
    assert_eq!(features.world_dim(), 4);
    // The reference's figure is reached at pbdlib's default cap of 40 EM iterations (its
    // log-likelihood gain is still > 1e-4 there; EM goes on improving to about -2139).
    let mut o = opts(features.clone(), FrameCoupling::Joint, true);
    o.hsmm.em.max_iter = 40;
    let (model, report) = TpHsmm::fit_with_progress(&demos, &o, &mut |_, _| {}).unwrap();
    let last = *report.loglik_history.last().unwrap();
    eprintln!(
        "reach-target (joint 8-D, pbdlib-compatible, 40 iterations): {last:.4} per demo (reference -2154.17)"
    );
    assert_eq!(report.iterations, 40);
    assert!((last - -2154.17).abs() < 0.01, "{last}");
    assert!(model.hsmm.validate().is_ok());
    // Run to convergence with the correct update: better than the reference.
    let o = opts(features.clone(), FrameCoupling::Joint, false);
    let (model, report) = TpHsmm::fit_with_progress(&demos, &o, &mut |_, _| {}).unwrap();
    let ll = model.loglik_per_demo(&demos).unwrap();
    let mean = ll.iter().sum::<f64>() / ll.len() as f64;
    eprintln!(
        "reach-target (joint, Rabiner, converged in {} iterations): {mean:.3} per demo",
        report.iterations
    );
    assert!(report.converged && mean > -2154.17);
}

/// Median over held-out demos of the distance between the last state's world product mean and
/// the held-out demo's end point, for models learned on the other 8 demos using `frames` only.
fn leave_one_out_median(
    demos: &[TpDemo],
    features: &tandem_motion::Features,
    frames: &[usize],
) -> f64 {
    let pick = |d: &TpDemo| TpDemo {
        demo: d.demo.clone(),
        frames: d
            .frames
            .iter()
            .map(|f| frames.iter().map(|&j| f[j].clone()).collect())
            .collect(),
    };
    let mut errs = Vec::new();
    for held in 0..demos.len() {
        let train: Vec<TpDemo> = demos
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != held)
            .map(|(_, d)| pick(d))
            .collect();
        let model = TpHsmm::fit(
            &train,
            &opts(features.clone(), FrameCoupling::Independent, false),
        )
        .unwrap();
        let test = pick(&demos[held]);
        let rep = model
            .reproduce_for(test.frames.last().unwrap(), test.demo.len(), 1.0)
            .unwrap();
        let g = &rep.gaussians[*rep.state_seq.last().unwrap()];
        let end = test.demo.sample(test.demo.len() - 1);
        errs.push(((g.mu()[0] - end[0]).powi(2) + (g.mu()[1] - end[1]).powi(2)).sqrt());
    }
    errs.sort_by(f64::total_cmp);
    eprintln!(
        "reach-target leave-one-out with frames {frames:?}: last-state mean to end point {errs:.2?}"
    );
    errs[errs.len() / 2]
}

#[test]
fn reach_target_leave_one_out_generalises_through_the_target_frame() {
    let Some(shared) =
        common::shared_dir("reach_target_leave_one_out_generalises_through_the_target_frame")
    else {
        return;
    };
    let (demos, features) = load(&shared);
    let both = leave_one_out_median(&demos, &features, &[0, 1]);
    let start_only = leave_one_out_median(&demos, &features, &[0]);
    // The target moves between demos: a model that sees only the start frame cannot follow it.
    assert!(
        both < 0.6 * start_only,
        "two frames {both:.2}, start frame only {start_only:.2}"
    );
    // The last state spans the final approach, so its mean lies a few units before the end point.
    assert!(both < 8.0, "{both}");
}
