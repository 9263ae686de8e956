//! Bad input: a clear error or a regularised model, never NaN parameters, never a panic.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use tandem_motion::{
    Demo, EmOptions, Features, FitOptions, Frame, Hmm, Hsmm, HsmmOptions, Init, Layout, Model,
    MotionError, TpDemo, TpHsmm, io, model_file,
};

fn line(n: usize, dim: usize) -> Demo {
    let rows: Vec<Vec<f64>> = (0..n)
        .map(|t| {
            (0..dim)
                .map(|a| (t * (a + 1)) as f64 * 0.1 + (t % 3) as f64 * 0.01)
                .collect()
        })
        .collect();
    Demo::from_rows(&rows).unwrap()
}

fn hsmm_opts(k: usize) -> HsmmOptions {
    let mut o = HsmmOptions::default();
    o.em.n_states = k;
    o
}

fn assert_finite(h: &Hsmm) {
    h.validate().unwrap();
    for k in 0..h.n_states() {
        assert!(
            h.hmm.mu[k]
                .iter()
                .chain(h.hmm.sigma[k].iter())
                .all(|v| v.is_finite())
        );
    }
    assert!(
        h.hmm
            .trans
            .iter()
            .chain(h.hmm.init_priors.iter())
            .all(|v| v.is_finite())
    );
    assert!(
        h.durations
            .mu_d
            .iter()
            .chain(&h.durations.sigma_d)
            .all(|v| v.is_finite())
    );
}

#[test]
fn nan_and_infinite_samples_are_located() {
    let l = Layout::euclidean(2).unwrap();
    let mut rows: Vec<Vec<f64>> = (0..20).map(|t| vec![t as f64, 1.0]).collect();
    rows[7][1] = f64::NAN;
    let bad = Demo::from_rows(&rows).unwrap();
    let err = Hsmm::fit(&[line(20, 2), bad], &l, &hsmm_opts(3)).unwrap_err();
    match err {
        MotionError::NonFinite {
            demo: 1,
            sample: 7,
            column: 1,
            ..
        } => {}
        e => panic!("unexpected {e}"),
    }
    rows[7][1] = f64::INFINITY;
    let bad = Demo::from_rows(&rows).unwrap();
    let msg = Hsmm::fit(&[bad], &l, &hsmm_opts(3))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("demo 0, sample 7, column 1"), "{msg}");
}

#[test]
fn short_demos_and_too_many_states() {
    let l = Layout::euclidean(2).unwrap();
    let err = Hsmm::fit(&[line(20, 2), line(2, 2)], &l, &hsmm_opts(3)).unwrap_err();
    assert!(
        matches!(
            err,
            MotionError::DemoTooShort {
                demo: 1,
                len: 2,
                states: 3
            }
        ),
        "{err}"
    );
    let mut o = hsmm_opts(50);
    o.em.init = Init::KMeans { seed: 1 };
    let err = Hsmm::fit(&[line(20, 2)], &l, &o).unwrap_err();
    assert!(err.to_string().contains("more states"), "{err}");
    assert!(Hsmm::fit(&[line(20, 2)], &l, &hsmm_opts(0)).is_err());
    assert!(Hsmm::fit(&[], &l, &hsmm_opts(2)).is_err());
    // k-means with duplicated points: more states than distinct samples -> error, not NaN.
    let same = Demo::from_rows(&vec![vec![1.0, 1.0]; 10]).unwrap();
    let mut o = hsmm_opts(3);
    o.em.init = Init::KMeans { seed: 2 };
    match Hsmm::fit(&[same], &l, &o) {
        Ok((h, _)) => assert_finite(&h),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

#[test]
fn mismatched_dimensions() {
    let l = Layout::euclidean(2).unwrap();
    let err = Hsmm::fit(&[line(20, 2), line(20, 3)], &l, &hsmm_opts(2)).unwrap_err();
    assert!(
        matches!(
            err,
            MotionError::DimensionMismatch {
                expected: 2,
                found: 3,
                ..
            }
        ),
        "{err}"
    );
    assert!(Demo::from_rows(&[vec![1.0, 2.0], vec![1.0]]).is_err());
    // TP: wrong number of frames at one step, frame of the wrong size, singular frame.
    let feats = Features::position_velocity(2);
    let opts = FitOptions::new(feats, 2);
    let d = line(20, 4);
    let mut frames = vec![vec![Frame::identity(2), Frame::identity(2)]; 20];
    frames[5].pop();
    let err = TpHsmm::fit(
        &[TpDemo {
            demo: d.clone(),
            frames,
        }],
        &opts,
    )
    .unwrap_err();
    assert!(err.to_string().contains("step 5"), "{err}");
    let err = TpHsmm::fit(
        &[TpDemo::with_constant_frames(
            d.clone(),
            vec![Frame::identity(3)],
        )],
        &opts,
    )
    .unwrap_err();
    assert!(err.to_string().contains("dimension"), "{err}");
    let singular = Frame {
        a: DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]),
        b: DVector::zeros(2),
        q: None,
    };
    let err = TpHsmm::fit(
        &[TpDemo::with_constant_frames(
            d.clone(),
            vec![singular.clone()],
        )],
        &opts,
    )
    .unwrap_err();
    assert!(matches!(err, MotionError::SingularFrame { .. }), "{err}");
    let model = TpHsmm::fit(
        &[TpDemo::with_constant_frames(d, vec![Frame::identity(2)])],
        &opts,
    )
    .unwrap();
    assert!(model.reproduce(&[singular]).is_err());
    assert!(
        model
            .reproduce(&[Frame::identity(2), Frame::identity(2)])
            .is_err()
    );
}

#[test]
fn zero_variance_dimensions_give_a_regularised_model() {
    // Column 1 constant, and reg = 0: covariances are repaired (eigenvalue floor), never NaN.
    let rows: Vec<Vec<f64>> = (0..30)
        .map(|t| vec![t as f64 * 0.1, 2.0, (t as f64 * 0.3).sin()])
        .collect();
    let d = Demo::from_rows(&rows).unwrap();
    let l = Layout::euclidean(3).unwrap();
    for reg in [0.0, 1e-4] {
        let mut o = hsmm_opts(3);
        o.em.reg = reg;
        o.em.init_reg = 0.0;
        let (h, _) = Hsmm::fit(&[d.clone(), d.clone()], &l, &o).unwrap();
        assert_finite(&h);
        let ll = h.hmm.loglik(&d).unwrap();
        assert!(ll.is_finite(), "{ll}");
        assert!(h.state_sequence(30, 1.0).unwrap().len() == 30);
    }
    // A Gmm too.
    let (g, _) = tandem_motion::Gmm::fit(
        &[d],
        &EmOptions {
            n_states: 2,
            reg: 0.0,
            ..EmOptions::default()
        },
    )
    .unwrap();
    assert!(
        g.components
            .iter()
            .all(|c| c.sigma().iter().all(|v| v.is_finite()))
    );
}

#[test]
fn bad_model_files_and_options() {
    let dir = std::env::temp_dir().join(format!("tandem-motion-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("m.json");
    let (h, _) = Hsmm::fit(
        &[line(30, 2)],
        &Layout::euclidean(2).unwrap(),
        &hsmm_opts(2),
    )
    .unwrap();
    model_file::save_model(&p, &Model::Hsmm(h.clone())).unwrap();
    let back = model_file::load_model(&p).unwrap();
    assert_eq!(back.hsmm().hmm.mu, h.hmm.mu);
    let text = std::fs::read_to_string(&p).unwrap();
    for (from, to, expect) in [
        ("\"version\": 2", "\"version\": 3", "version 3"),
        ("\"tandem-hsmm\"", "\"other\"", "format"),
    ] {
        std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
        let e = model_file::load_model(&p).unwrap_err().to_string();
        assert!(e.contains(expect), "{e}");
    }
    // A covariance that is not SPD is refused at load time.
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let mut v2 = v.clone();
    v2["primitives"][0]["model"]["hmm"]["sigma"][0][0][0] = serde_json::json!(-1.0);
    std::fs::write(&p, v2.to_string()).unwrap();
    let e = model_file::load_model(&p).unwrap_err().to_string();
    assert!(e.contains("sigma"), "{e}");
    std::fs::write(&p, "{ not json").unwrap();
    assert!(model_file::load_model(&p).is_err());
    assert!(
        model_file::load_model(&dir.join("missing.json"))
            .unwrap_err()
            .to_string()
            .contains("missing.json")
    );
    // Bad speed factor and horizon.
    assert!(h.state_sequence(10, 0.0).is_err());
    assert!(h.state_sequence(10, f64::NAN).is_err());
    assert!(h.state_sequence(0, 1.0).unwrap().is_empty());
    // Malformed .npy
    let npy = dir.join("x.npy");
    std::fs::write(&npy, b"not an npy").unwrap();
    assert!(
        io::read_npy(&npy)
            .unwrap_err()
            .to_string()
            .contains("x.npy")
    );
    std::fs::remove_dir_all(&dir).ok();
    // Options mismatch.
    let packed =
        tandem_motion::PackedDemos::new(&[line(30, 2)], &Layout::euclidean(2).unwrap()).unwrap();
    let mut hmm: Hmm = h.hmm.clone();
    let bad = EmOptions {
        n_states: 5,
        ..EmOptions::default()
    };
    assert!(hmm.em(&packed, &bad, &mut |_, _| {}).is_err());
}
