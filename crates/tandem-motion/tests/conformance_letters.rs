//! Conformance with the pbdlib-python reference on the 2D letters (shared/golden/README.md).
#![allow(clippy::needless_range_loop)]

mod common;

use nalgebra::{DMatrix, DVector};
use tandem_motion::{
    Demo, DurationKind, Durations, EmOptions, Hmm, Hsmm, Init, Layout, PackedDemos, TransUpdate, io,
};

fn letter(shared: &std::path::Path, name: &str) -> Vec<Demo> {
    let demos =
        io::read_npy(&shared.join(format!("data/letters/{name}.npy"))).expect("read letters");
    demos
        .iter()
        .map(|d| d.select_columns(&[0, 1, 2, 3]).expect("columns"))
        .collect()
}

fn golden(shared: &std::path::Path) -> serde_json::Value {
    common::read_json(&shared.join("golden/letter-C-hsmm5.json"))
}

fn compat(k: usize) -> EmOptions {
    EmOptions {
        n_states: k,
        init: Init::KBins,
        trans_update: TransUpdate::PbdlibCompat,
        ..EmOptions::default()
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn letter_c_kbins_init_matches_reference() {
    let Some(shared) = common::shared_dir("letter_c_kbins_init_matches_reference") else {
        return;
    };
    let g = golden(&shared);
    let demos = letter(&shared, "C");
    assert_eq!(demos.len(), 14);
    let packed = PackedDemos::new(&demos, &Layout::euclidean(4).unwrap()).unwrap();
    let init = Hmm::init_kbins(&packed, 5, 1e-8).unwrap();
    let (mu0, sigma0, trans0) = (
        common::vec2(&g["mu0"]),
        &g["sigma0"],
        common::vec2(&g["trans0"]),
    );
    for k in 0..5 {
        let s0 = common::vec2(&sigma0[k]);
        for a in 0..4 {
            assert!((init.mu[k][a] - mu0[k][a]).abs() < 1e-9, "mu0[{k}][{a}]");
            for b in 0..4 {
                assert!(
                    (init.sigma[k][(a, b)] - s0[a][b]).abs() < 1e-8 * (1.0 + s0[a][b].abs()),
                    "sigma0"
                );
            }
        }
        for j in 0..5 {
            assert!((init.trans[(k, j)] - trans0[k][j]).abs() < 1e-12, "trans0");
        }
    }
    let ll0 = mean(&init.loglik_per_demo(&demos).unwrap());
    eprintln!("letter C k-bins initial log-lik per demo: {ll0:.4} (reference -1631.1931)");
    assert!((ll0 - -1631.1931).abs() < 1e-3, "initial {ll0}");
}

#[test]
fn letter_c_em_matches_reference() {
    let Some(shared) = common::shared_dir("letter_c_em_matches_reference") else {
        return;
    };
    let g = golden(&shared);
    let demos = letter(&shared, "C");
    let layout = Layout::euclidean(4).unwrap();
    let (hmm, report) = Hmm::fit(&demos, &layout, &compat(5)).unwrap();
    let last = *report.loglik_history.last().unwrap();
    let per_demo = hmm.loglik_per_demo(&demos).unwrap();
    eprintln!(
        "letter C EM (pbdlib-compatible): {} iterations, last E-step {last:.4}, final model {:.4} (reference -1562.0649)",
        report.iterations,
        mean(&per_demo)
    );
    assert!(report.converged);
    assert_eq!(report.iterations, 55, "reference stopped at iteration 55");
    assert!((last - -1562.0649).abs() < 0.01);
    let ref_ll = common::vec1(&g["loglik_per_demo"]);
    for (a, b) in per_demo.iter().zip(&ref_ll) {
        assert!((a - b).abs() < 0.05, "per-demo {a} vs {b}");
    }
    let mu = common::vec2(&g["mu"]);
    for k in 0..5 {
        for a in 0..4 {
            assert!(
                (hmm.mu[k][a] - mu[k][a]).abs() < 1e-3 * (1.0 + mu[k][a].abs()),
                "mu[{k}][{a}]"
            );
        }
    }
    // The correct (row-normalised) Baum-Welch update must do at least as well.
    let opts = EmOptions {
        trans_update: TransUpdate::Rabiner,
        ..compat(5)
    };
    let (hmm2, rep2) = Hmm::fit(&demos, &layout, &opts).unwrap();
    let ll2 = mean(&hmm2.loglik_per_demo(&demos).unwrap());
    eprintln!(
        "letter C EM (Rabiner update): {} iterations, {ll2:.4} per demo",
        rep2.iterations
    );
    assert!(ll2 > mean(&per_demo));
    for i in 0..5 {
        assert!((hmm2.trans.row(i).sum() - 1.0).abs() < 1e-9);
    }
    // Durations from the Viterbi paths.
    let hsmm = Hsmm::from_hmm(hmm, &demos, DurationKind::Gaussian, 2.0).unwrap();
    let (mu_d, sigma_d) = (common::vec1(&g["mu_d"]), common::vec1(&g["sigma_d"]));
    eprintln!(
        "durations mu_d {:?} sigma_d {:?}",
        hsmm.durations.mu_d, hsmm.durations.sigma_d
    );
    for k in 0..5 {
        assert!((hsmm.durations.mu_d[k] - mu_d[k]).abs() < 1.0, "mu_d[{k}]");
        assert!(
            (hsmm.durations.sigma_d[k] - sigma_d[k]).abs() < 1.0,
            "sigma_d[{k}]"
        );
    }
    let trans_d = common::vec2(&g["trans_d"]);
    for i in 0..5 {
        for j in 0..5 {
            assert!(
                (hsmm.trans_d[(i, j)] - trans_d[i][j]).abs() < 1e-12,
                "trans_d"
            );
        }
    }
}

/// The reference's own model and durations, as an [`Hsmm`].
fn reference_hsmm(g: &serde_json::Value) -> Hsmm {
    let mu = common::vec2(&g["mu"]);
    let sigma: Vec<DMatrix<f64>> = (0..5)
        .map(|k| {
            let s = common::vec2(&g["sigma"][k]);
            DMatrix::from_fn(4, 4, |a, b| s[a][b])
        })
        .collect();
    let tr = common::vec2(&g["trans"]);
    let td = common::vec2(&g["trans_d"]);
    let hmm = Hmm {
        layout: Layout::euclidean(4).unwrap(),
        init_priors: DVector::from_vec(common::vec1(&g["init_priors"])),
        trans: DMatrix::from_fn(5, 5, |i, j| tr[i][j]),
        mu: mu.into_iter().map(DVector::from_vec).collect(),
        sigma,
    };
    Hsmm {
        hmm,
        // pbdlib uses sigma_d as a variance in its duration pdf (see Durations::from_pbdlib).
        durations: Durations::from_pbdlib(common::vec1(&g["mu_d"]), common::vec1(&g["sigma_d"])),
        trans_d: DMatrix::from_fn(5, 5, |i, j| td[i][j]),
    }
}

#[test]
fn letter_c_forward_variable_matches_reference() {
    let Some(shared) = common::shared_dir("letter_c_forward_variable_matches_reference") else {
        return;
    };
    let g = golden(&shared);
    let hsmm = reference_hsmm(&g);
    // pbdlib's duration support is round(4 T / K) = 160 steps, which grows with the horizon; ours is
    // mean + 8 sd of the longest state (independent of the horizon), the tail beyond it below 1e-15.
    let d = hsmm.max_duration(200, 1.0);
    assert!((60..=80).contains(&d), "support {d}");
    assert_eq!(hsmm.max_duration(100_000, 1.0), d);
    let alpha = hsmm.forward_variable(200, 1.0).unwrap();
    let ref_alpha = common::vec2(&g["alpha_fwd"]);
    let mut max_err: f64 = 0.0;
    for i in 0..5 {
        for t in 0..200 {
            max_err = max_err.max((alpha[(i, t)] - ref_alpha[i][t]).abs());
        }
    }
    eprintln!("letter C forward variable: max abs error vs reference {max_err:.3e}");
    assert!(max_err < 1e-9);
    let seq = hsmm.state_sequence(200, 1.0).unwrap();
    let ref_seq: Vec<usize> = g["state_seq"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(seq, ref_seq);
    // The reference's per-demo log-likelihoods under its final model.
    let demos = letter(&shared, "C");
    let ll = hsmm.hmm.loglik_per_demo(&demos).unwrap();
    for (a, b) in ll.iter().zip(common::vec1(&g["loglik_per_demo"])) {
        assert!((a - b).abs() < 0.05, "{a} vs {b}");
    }
}

#[test]
fn letter_g_em_matches_reference() {
    let Some(shared) = common::shared_dir("letter_g_em_matches_reference") else {
        return;
    };
    let demos = letter(&shared, "G");
    assert_eq!(demos.len(), 13);
    let (hmm, report) = Hmm::fit(&demos, &Layout::euclidean(4).unwrap(), &compat(6)).unwrap();
    let last = *report.loglik_history.last().unwrap();
    eprintln!(
        "letter G EM (pbdlib-compatible): {} iterations, last E-step {last:.4} (reference -1728.27 at 21)",
        report.iterations
    );
    assert!((last - -1728.27).abs() < 0.01);
    assert_eq!(report.iterations, 21);
    assert!(hmm.validate().is_ok());
}
