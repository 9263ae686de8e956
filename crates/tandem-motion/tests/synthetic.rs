//! Synthetic checks: recovery of a known HSMM, frame transforms (scaling, shear, rotation),
#![allow(clippy::needless_range_loop)]
//! orientation features, speed scaling.

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use tandem_motion::quaternion::{exp_identity, log_map, quat_from_wxyz};
use tandem_motion::{
    Demo, EmOptions, Features, FitOptions, Frame, Hsmm, HsmmOptions, Init, Layout, Speed, TpDemo,
    TpHsmm,
};

/// Samples one demo from a left-to-right HSMM with Gaussian durations and isotropic emissions.
fn sample_demo(rng: &mut StdRng, means: &[[f64; 2]], durs: &[(f64, f64)], noise: f64) -> Demo {
    let mut rows = Vec::new();
    for (m, &(mu_d, sigma_d)) in means.iter().zip(durs) {
        let d = Normal::new(mu_d, sigma_d)
            .unwrap()
            .sample(rng)
            .round()
            .max(1.0) as usize;
        let n = Normal::new(0.0, noise).unwrap();
        for _ in 0..d {
            rows.push(vec![m[0] + n.sample(rng), m[1] + n.sample(rng)]);
        }
    }
    Demo::from_rows(&rows).unwrap()
}

#[test]
fn known_hsmm_is_recovered() {
    let mut rng = StdRng::seed_from_u64(7);
    let means = [[0.0, 0.0], [3.0, 1.0], [5.0, -2.0]];
    let durs = [(20.0, 2.0), (30.0, 3.0), (15.0, 2.0)];
    let demos: Vec<Demo> = (0..12)
        .map(|_| sample_demo(&mut rng, &means, &durs, 0.2))
        .collect();
    let mut opts = HsmmOptions::default();
    opts.em.n_states = 3;
    opts.dur_reg = 0.0;
    let (h, report) = Hsmm::fit(&demos, &Layout::euclidean(2).unwrap(), &opts).unwrap();
    assert!(report.converged);
    for k in 0..3 {
        for a in 0..2 {
            assert!(
                (h.hmm.mu[k][a] - means[k][a]).abs() < 0.1,
                "mean {k} {a}: {}",
                h.hmm.mu[k][a]
            );
        }
        assert!((h.hmm.sigma[k][(0, 0)] - 0.04).abs() < 0.02);
        assert!(
            (h.durations.mu_d[k] - durs[k].0).abs() < 2.0,
            "duration {k}: {}",
            h.durations.mu_d[k]
        );
        assert!(
            (h.durations.sigma_d[k] - durs[k].1).abs() < 2.0,
            "duration sd {k}: {}",
            h.durations.sigma_d[k]
        );
    }
    // The durations-only state sequence visits the states in order with about the right lengths.
    let seq = h.state_sequence(65, 1.0).unwrap();
    let first_1 = seq.iter().position(|&s| s == 1).unwrap();
    let first_2 = seq.iter().position(|&s| s == 2).unwrap();
    assert!((first_1 as f64 - 20.0).abs() <= 3.0, "{first_1}");
    assert!((first_2 as f64 - 50.0).abs() <= 4.0, "{first_2}");
    // Speed: slow makes every state last longer, quick shorter.
    let slow = h
        .state_sequence(100, Speed::Slow.duration_factor())
        .unwrap();
    let quick = h
        .state_sequence(100, Speed::Quick.duration_factor())
        .unwrap();
    let enter = |s: &[usize], k: usize| s.iter().position(|&x| x == k).unwrap_or(s.len());
    assert!(enter(&slow, 1) > first_1 && enter(&quick, 1) < first_1);
    // Forward variable with observations follows the demo.
    let fw = h.forward_variable_obs(&demos[0], 1.0).unwrap();
    let seq_obs = tandem_motion::hsmm::argmax_columns(&fw);
    let vit = h.hmm.viterbi(&demos[0]).unwrap();
    let agree = seq_obs.iter().zip(&vit).filter(|(a, b)| a == b).count();
    assert!(agree as f64 > 0.95 * vit.len() as f64);
    for v in fw.iter() {
        assert!(v.is_finite() && *v >= 0.0);
    }
}

#[test]
fn kmeans_init_also_recovers() {
    let mut rng = StdRng::seed_from_u64(3);
    let means = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]];
    let durs = [(15.0, 2.0), (15.0, 2.0), (15.0, 2.0)];
    let demos: Vec<Demo> = (0..6)
        .map(|_| sample_demo(&mut rng, &means, &durs, 0.2))
        .collect();
    let opts = EmOptions {
        n_states: 3,
        init: Init::KMeans { seed: 11 },
        ..EmOptions::default()
    };
    let (hmm, _) = tandem_motion::Hmm::fit(&demos, &Layout::euclidean(2).unwrap(), &opts).unwrap();
    for m in &means {
        let best = hmm
            .mu
            .iter()
            .map(|mu| ((mu[0] - m[0]).powi(2) + (mu[1] - m[1]).powi(2)).sqrt())
            .fold(f64::MAX, f64::min);
        assert!(best < 0.15, "{best}");
    }
}

/// A base 2-D reaching trajectory with velocities, `t` in 0..n.
fn base_traj(n: usize) -> Vec<[f64; 4]> {
    (0..n)
        .map(|t| {
            let s = t as f64 / (n - 1) as f64;
            let (x, y) = (4.0 * s, 2.0 * (std::f64::consts::PI * s).sin());
            let (dx, dy) = (
                4.0,
                2.0 * std::f64::consts::PI * (std::f64::consts::PI * s).cos(),
            );
            [x, y, dx / (n - 1) as f64, dy / (n - 1) as f64]
        })
        .collect()
}

/// The base trajectory mapped by frame (A, b): x -> A x + b, v -> A v, plus small noise.
fn demo_in_frame(f: &Frame, n: usize, rng: &mut StdRng) -> TpDemo {
    let noise = Normal::new(0.0, 0.01).unwrap();
    let rows: Vec<Vec<f64>> = base_traj(n)
        .iter()
        .map(|p| {
            let x = &f.a * DVector::from_row_slice(&p[0..2]) + &f.b;
            let v = &f.a * DVector::from_row_slice(&p[2..4]);
            vec![
                x[0] + noise.sample(rng),
                x[1] + noise.sample(rng),
                v[0],
                v[1],
            ]
        })
        .collect();
    TpDemo::with_constant_frames(Demo::from_rows(&rows).unwrap(), vec![f.clone()])
}

#[test]
fn demonstrations_rotated_by_a_frame_are_reproduced_rotated_and_sheared_frames_use_a_sigma_at() {
    let mut rng = StdRng::seed_from_u64(5);
    let frames: Vec<Frame> = (0..6)
        .map(|i| Frame::planar(0.4 * i as f64 - 1.0, [i as f64, -(i as f64) * 0.5]))
        .collect();
    let demos: Vec<TpDemo> = frames
        .iter()
        .map(|f| demo_in_frame(f, 60, &mut rng))
        .collect();
    let mut opts = FitOptions::new(Features::position_velocity(2), 4);
    opts.hsmm.em.reg = 1e-6;
    let model = TpHsmm::fit(&demos, &opts).unwrap();
    // Reproduce for a new rotated frame: every state's world mean is the rotated local mean.
    let new = Frame::planar(2.5, [10.0, -3.0]);
    let world = model.reproduce(std::slice::from_ref(&new)).unwrap();
    let hmm = &model.hsmm.hmm;
    for k in 0..4 {
        let local = &hmm.mu[k];
        let x = &new.a * local.rows(0, 2) + &new.b;
        let v = &new.a * local.rows(2, 2);
        assert!((world[k].mu().rows(0, 2) - x).norm() < 1e-9);
        assert!((world[k].mu().rows(2, 2) - v).norm() < 1e-9);
    }
    // A rotated demonstration is reproduced rotated: the held-out demo in the new frame passes
    // through the reproduced state means (its samples are within a few standard deviations).
    let test = demo_in_frame(&new, 60, &mut rng);
    let seq = model.state_sequence(60, 1.0).unwrap();
    for (t, &k) in seq.iter().enumerate() {
        let y = test.demo.sample(t);
        let m = world[k].mahalanobis_sq(y).unwrap();
        assert!(m < 60.0, "t={t} state {k}: squared Mahalanobis {m}");
    }
    // Non-orthonormal frame (scaling and shear): covariances transform as A Σ Aᵀ.
    let shear = Frame::new(
        DMatrix::from_row_slice(2, 2, &[2.0, 0.8, 0.0, 0.5]),
        DVector::from_row_slice(&[1.0, 2.0]),
    )
    .unwrap();
    let world = model.reproduce(std::slice::from_ref(&shear)).unwrap();
    let mut big = DMatrix::zeros(4, 4);
    big.view_mut((0, 0), (2, 2)).copy_from(&shear.a);
    big.view_mut((2, 2), (2, 2)).copy_from(&shear.a);
    for k in 0..4 {
        let expect = &big * &hmm.sigma[k] * big.transpose();
        assert!((world[k].sigma() - &expect).norm() < 1e-9 * expect.norm());
        let xm = &shear.a * hmm.mu[k].rows(0, 2) + &shear.b;
        assert!((world[k].mu().rows(0, 2) - xm).norm() < 1e-9);
    }
}

#[test]
fn two_frame_reproduction_follows_new_start_and_goal() {
    // Demos start at frame 0's origin and end at frame 1's origin (frames move between demos).
    let mut rng = StdRng::seed_from_u64(9);
    let noise = Normal::new(0.0, 0.02).unwrap();
    let mut demos = Vec::new();
    for i in 0..6 {
        let start = [i as f64 * 0.3, 0.0];
        let goal = [5.0 + i as f64 * 0.2, 3.0 - i as f64 * 0.5];
        let rows: Vec<Vec<f64>> = (0..50)
            .map(|t| {
                let s = t as f64 / 49.0;
                vec![
                    start[0] + s * (goal[0] - start[0]) + noise.sample(&mut rng),
                    start[1] + s * (goal[1] - start[1]) + noise.sample(&mut rng),
                    (goal[0] - start[0]) / 49.0,
                    (goal[1] - start[1]) / 49.0,
                ]
            })
            .collect();
        let frames = vec![Frame::planar(0.0, start), Frame::planar(0.0, goal)];
        demos.push(TpDemo::with_constant_frames(
            Demo::from_rows(&rows).unwrap(),
            frames,
        ));
    }
    let mut opts = FitOptions::new(Features::position_velocity(2), 4);
    opts.hsmm.em.reg = 1e-5;
    let model = TpHsmm::fit(&demos, &opts).unwrap();
    let (start, goal) = ([-10.0, 10.0], [-4.5, 9.0]);
    let rep = model
        .reproduce_for(
            &[Frame::planar(0.0, start), Frame::planar(0.0, goal)],
            50,
            1.0,
        )
        .unwrap();
    let first = &rep.gaussians[rep.state_seq[0]];
    let last = &rep.gaussians[*rep.state_seq.last().unwrap()];
    let d = |g: &tandem_motion::Gaussian, p: [f64; 2]| {
        ((g.mu()[0] - p[0]).powi(2) + (g.mu()[1] - p[1]).powi(2)).sqrt()
    };
    // Far from every training frame, the first state's mean sits near the new start and the last
    // near the new goal (each state spans about 1/4 of the motion, so its mean is 1/8 of the way
    // in, pulled by both frames).
    assert!(
        d(first, start) < 0.4 * d(first, goal),
        "{} {}",
        d(first, start),
        d(first, goal)
    );
    assert!(
        d(last, goal) < 0.4 * d(last, start),
        "{} {}",
        d(last, goal),
        d(last, start)
    );
}

#[test]
fn orientation_features_rotate_with_the_frame() {
    // Position (3-D) + velocity + orientation; each demo is a base motion seen through a frame
    // with orientation Q (positions rotated by R(Q), orientations left-multiplied by Q).
    let mut rng = StdRng::seed_from_u64(21);
    let n = 40;
    let base: Vec<(Vector3<f64>, Vector3<f64>, UnitQuaternion<f64>)> = (0..n)
        .map(|t| {
            let s = t as f64 / (n - 1) as f64;
            let x = Vector3::new(s, 0.5 * s * s, 0.2 * s);
            let v = Vector3::new(1.0, s, 0.2) / (n - 1) as f64;
            let q = exp_identity(&Vector3::new(0.0, 0.0, 1.2 * s));
            (x, v, q)
        })
        .collect();
    let noise = Normal::new(0.0, 0.005).unwrap();
    let mut demos = Vec::new();
    let make_frame = |axis: Vector3<f64>, b: Vector3<f64>| {
        let q = exp_identity(&axis);
        Frame::with_orientation(None, DVector::from_column_slice(b.as_slice()), q).unwrap()
    };
    for i in 0..6 {
        let f = make_frame(
            Vector3::new(0.3 * i as f64, -0.2, 0.1 * i as f64),
            Vector3::new(i as f64, 1.0, -0.5),
        );
        let r = f.q.unwrap().to_rotation_matrix();
        let rows: Vec<Vec<f64>> = base
            .iter()
            .map(|(x, v, q)| {
                let xw = r * x + Vector3::new(f.b[0], f.b[1], f.b[2]);
                let vw = r * v;
                let jitter = exp_identity(&Vector3::new(
                    noise.sample(&mut rng),
                    noise.sample(&mut rng),
                    noise.sample(&mut rng),
                ));
                let mut qw = jitter * f.q.unwrap() * q;
                if i % 2 == 1 {
                    qw = UnitQuaternion::new_unchecked(-qw.into_inner()); // sign flips must not matter
                }
                vec![
                    xw.x + noise.sample(&mut rng),
                    xw.y,
                    xw.z,
                    vw.x,
                    vw.y,
                    vw.z,
                    qw.w,
                    qw.i,
                    qw.j,
                    qw.k,
                ]
            })
            .collect();
        demos.push(TpDemo::with_constant_frames(
            Demo::from_rows(&rows).unwrap(),
            vec![f],
        ));
    }
    let mut opts = FitOptions::new(Features::position_velocity_orientation(3), 3);
    opts.hsmm.em.reg = 1e-6;
    let model = TpHsmm::fit(&demos, &opts).unwrap();
    let new = make_frame(Vector3::new(-0.7, 0.4, 0.9), Vector3::new(0.0, -2.0, 3.0));
    let full = model.reproduce_full(std::slice::from_ref(&new)).unwrap();
    let hmm = &model.hsmm.hmm;
    for k in 0..3 {
        let local_q = quat_from_wxyz(&hmm.mu[k].as_slice()[6..10]).unwrap();
        let world_q = quat_from_wxyz(&full[k].mu().as_slice()[6..10]).unwrap();
        assert!(log_map(&(new.q.unwrap() * local_q), &world_q).norm() < 1e-9);
        // The state's local orientation is the base orientation of its segment (about 1.2 s rad
        // about z, averaged over the segment).
        let angle = log_map(&UnitQuaternion::identity(), &local_q);
        assert!(angle.x.abs() < 0.02 && angle.y.abs() < 0.02, "{angle:?}");
        assert!(angle.z > 0.0 && angle.z < 1.2);
        // Tangent covariance rotated: R Σ Rᵀ on the orientation block.
        let r = new.q.unwrap().to_rotation_matrix().into_inner();
        let local_s = hmm.sigma[k].view((6, 6), (3, 3)).into_owned();
        let world_s = full[k].sigma().view((6, 6), (3, 3)).into_owned();
        let expect = r * local_s * r.transpose();
        assert!((world_s - expect).norm() < 1e-9 * expect.norm().max(1e-12));
        assert!(full[k].euclidean_marginal().unwrap().dim() == 6);
    }
    // The model survives a save/load round trip (versioned JSON) bit for bit.
    let path = std::env::temp_dir().join(format!("tandem-motion-tp-{}.json", std::process::id()));
    tandem_motion::save_model(&path, &tandem_motion::Model::TpHsmm(model.clone())).unwrap();
    let back = match tandem_motion::load_model(&path).unwrap() {
        tandem_motion::Model::TpHsmm(m) => m,
        other => panic!("loaded {other:?}"),
    };
    std::fs::remove_file(&path).ok();
    let again = back.reproduce_full(std::slice::from_ref(&new)).unwrap();
    for (a, b) in again.iter().zip(&full) {
        assert_eq!(a.mu(), b.mu());
        assert_eq!(a.sigma(), b.sigma());
    }
    // Demo 0's first sample is likely under the reproduction for its own frame, not for the new one.
    let own = model.reproduce_full(&demos[0].frames[0]).unwrap();
    let y0 = demos[0].demo.sample(0);
    let (lp_own, lp_new) = (own[0].log_pdf(y0).unwrap(), full[0].log_pdf(y0).unwrap());
    assert!(lp_own > lp_new + 10.0, "{lp_own} vs {lp_new}");
}

#[test]
fn moving_frames_are_followed_step_by_step() {
    let mut rng = StdRng::seed_from_u64(17);
    let frames: Vec<Frame> = (0..5)
        .map(|i| Frame::planar(0.3 * i as f64, [i as f64, 1.0]))
        .collect();
    let demos: Vec<TpDemo> = frames
        .iter()
        .map(|f| demo_in_frame(f, 40, &mut rng))
        .collect();
    let mut opts = FitOptions::new(Features::position_velocity(2), 3);
    opts.hsmm.em.reg = 1e-5;
    let model = TpHsmm::fit(&demos, &opts).unwrap();
    let seq = model.state_sequence(40, 1.0).unwrap();
    // The frame jumps at step 20: targets after the jump are those of the new frame.
    let (a, b) = (
        Frame::planar(0.0, [0.0, 0.0]),
        Frame::planar(1.0, [5.0, 5.0]),
    );
    let per_step: Vec<Vec<Frame>> = (0..40)
        .map(|t| vec![if t < 20 { a.clone() } else { b.clone() }])
        .collect();
    let targets = model.reproduce_steps(&per_step, &seq).unwrap();
    let ga = model.reproduce(std::slice::from_ref(&a)).unwrap();
    let gb = model.reproduce(std::slice::from_ref(&b)).unwrap();
    for t in 0..40 {
        let expect = if t < 20 { &ga[seq[t]] } else { &gb[seq[t]] };
        assert!((targets[t].mu() - expect.mu()).norm() < 1e-12);
    }
    assert!(model.reproduce_steps(&per_step[..3], &seq).is_err());
    assert!(model.reproduce_steps(&per_step, &[7]).is_err());
}

#[test]
fn speed_scales_velocity_targets_and_feature_blocks_are_independent() {
    let mut rng = StdRng::seed_from_u64(23);
    let frames: Vec<Frame> = (0..4)
        .map(|i| Frame::planar(0.5 * i as f64, [0.0, i as f64]))
        .collect();
    let demos: Vec<TpDemo> = frames
        .iter()
        .map(|f| demo_in_frame(f, 40, &mut rng))
        .collect();
    let mut opts = FitOptions::new(Features::position_velocity(2), 3);
    opts.coupling = tandem_motion::FrameCoupling::IndependentFeatures;
    let model = TpHsmm::fit(&demos, &opts).unwrap();
    for k in 0..3 {
        let s = &model.hsmm.hmm.sigma[k];
        assert_eq!(s[(0, 2)], 0.0);
        assert_eq!(s[(1, 3)], 0.0);
    }
    let f = Frame::planar(0.2, [1.0, 1.0]);
    let medium = model
        .reproduce_for(std::slice::from_ref(&f), 40, 1.0)
        .unwrap();
    let slow = model
        .reproduce_for(std::slice::from_ref(&f), 60, 1.5)
        .unwrap();
    for k in 0..3 {
        let (m, s) = (&medium.gaussians[k], &slow.gaussians[k]);
        assert!((s.mu().rows(0, 2) - m.mu().rows(0, 2)).norm() < 1e-12);
        assert!((s.mu().rows(2, 2) * 1.5 - m.mu().rows(2, 2)).norm() < 1e-12);
        assert!(
            (s.sigma()[(2, 2)] * 2.25 - m.sigma()[(2, 2)]).abs()
                < 1e-12 * m.sigma()[(2, 2)].abs().max(1e-300)
        );
    }
    assert!(
        model
            .reproduce_for(std::slice::from_ref(&f), 40, 0.0)
            .is_err()
    );
}
