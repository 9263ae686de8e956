//! TP-HSMM on 3-D reaches with orientation seen from three frames (world, start, goal), with
//! per-feature independent blocks (`FrameCoupling::IndependentFeatures`): the end dwell puts the
//! last state on the end point, local orientations are sign-continuous, and the speed-scaled
//! reproduction equals the product of the per-frame Gaussians scaled before the product.

use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use tandem_motion::quaternion::{exp_identity, log_map, quat_from_wxyz};
use tandem_motion::{
    Demo, Features, FitOptions, Frame, FrameCoupling, Layout, ManifoldGaussian, Segment, TpDemo,
    TpHsmm,
};

const N: usize = 60;
const DWELL: usize = 30;

fn frame(rotvec: Vector3<f64>, b: Vector3<f64>) -> Frame {
    Frame::with_orientation(
        None,
        DVector::from_column_slice(b.as_slice()),
        exp_identity(&rotvec),
    )
    .unwrap()
}

/// A reach from the start frame's origin to the goal frame's origin (smooth-step profile), the
/// orientation turning from the start frame's to the goal frame's; small noise on positions.
/// Frames: [world, start, goal].
fn reach(start: &Frame, goal: &Frame, rng: &mut StdRng) -> TpDemo {
    let noise = Normal::new(0.0, 1e-3).unwrap();
    let (x0, x1) = (
        Vector3::from_column_slice(start.b.as_slice()),
        Vector3::from_column_slice(goal.b.as_slice()),
    );
    let (q0, q1) = (start.q.unwrap(), goal.q.unwrap());
    let dt = 0.01;
    let rows: Vec<Vec<f64>> = (0..N)
        .map(|t| {
            let s = t as f64 / (N - 1) as f64;
            let h = s * s * (3.0 - 2.0 * s);
            let dh = 6.0 * s * (1.0 - s) / ((N - 1) as f64 * dt);
            let x = x0 + (x1 - x0) * h;
            let v = (x1 - x0) * dh;
            let q = q0.slerp(&q1, h);
            vec![
                x.x + noise.sample(rng),
                x.y + noise.sample(rng),
                x.z + noise.sample(rng),
                v.x,
                v.y,
                v.z,
                q.w,
                q.i,
                q.j,
                q.k,
            ]
        })
        .collect();
    TpDemo::with_constant_frames(
        Demo::from_rows(&rows).unwrap(),
        vec![Frame::identity(3), start.clone(), goal.clone()],
    )
}

fn scenes(rng: &mut StdRng, n: usize) -> Vec<(Frame, Frame)> {
    let u = Normal::new(0.0, 1.0).unwrap();
    (0..n)
        .map(|_| {
            let start = frame(
                Vector3::new(
                    0.3 * u.sample(rng),
                    0.3 * u.sample(rng),
                    0.5 * u.sample(rng),
                ),
                Vector3::new(
                    0.2 * u.sample(rng),
                    0.2 * u.sample(rng),
                    0.1 * u.sample(rng),
                ),
            );
            let goal = frame(
                Vector3::new(
                    0.3 * u.sample(rng),
                    0.3 * u.sample(rng),
                    1.0 + u.sample(rng),
                ),
                Vector3::new(
                    0.6 + 0.2 * u.sample(rng),
                    0.3 * u.sample(rng),
                    0.3 + 0.1 * u.sample(rng),
                ),
            );
            (start, goal)
        })
        .collect()
}

fn options() -> FitOptions {
    let mut o = FitOptions::new(Features::position_velocity_orientation(3), 5);
    o.coupling = FrameCoupling::IndependentFeatures;
    o.hsmm.em.reg = 1e-6;
    o.hsmm.em.init_reg = 1e-4;
    o
}

#[test]
fn end_dwell_appends_rest_and_rejects_bad_input() {
    let mut rng = StdRng::seed_from_u64(3);
    let (s, g) = scenes(&mut rng, 1).remove(0);
    let d = reach(&s, &g, &mut rng);
    let f = Features::position_velocity_orientation(3);
    let held = d.with_end_dwell(&f, DWELL).unwrap();
    assert_eq!(held.demo.len(), N + DWELL);
    assert_eq!(held.frames, d.frames);
    let last = d.demo.sample(N - 1);
    for t in N..N + DWELL {
        let y = held.demo.sample(t);
        assert_eq!(&y[0..3], &last[0..3]);
        assert_eq!(&y[3..6], &[0.0; 3]);
        assert_eq!(&y[6..10], &last[6..10]);
    }
    for t in 0..N {
        assert_eq!(held.demo.sample(t), d.demo.sample(t));
    }
    // Per-step frames are extended with the last step's frames.
    let per_step = TpDemo {
        demo: d.demo.clone(),
        frames: vec![d.frames[0].clone(); N],
    };
    let h2 = per_step.with_end_dwell(&f, 5).unwrap();
    assert_eq!(h2.frames.len(), N + 5);
    // Wrong feature layout, wrong frame count.
    assert!(
        d.with_end_dwell(&Features::position_velocity(3), 5)
            .is_err()
    );
    let bad = TpDemo {
        demo: d.demo.clone(),
        frames: vec![d.frames[0].clone(); 3],
    };
    assert!(bad.with_end_dwell(&f, 5).is_err());
    // No dwell: unchanged.
    assert_eq!(d.with_end_dwell(&f, 0).unwrap(), d);
}

#[test]
fn local_orientations_are_sign_continuous() {
    let mut rng = StdRng::seed_from_u64(5);
    let (s, g) = scenes(&mut rng, 1).remove(0);
    let d = reach(&s, &g, &mut rng);
    // The same demo with every other world quaternion negated (the same rotations).
    let mut flipped = Vec::new();
    for t in 0..N {
        let mut y = d.demo.sample(t).to_vec();
        if t % 2 == 1 {
            y[6..10].iter_mut().for_each(|v| *v = -*v);
        }
        flipped.push(y);
    }
    let df = TpDemo {
        demo: Demo::from_rows(&flipped).unwrap(),
        frames: d.frames.clone(),
    };
    let model = TpHsmm::fit(
        &[d.clone(), df.clone(), reach(&s, &g, &mut rng)],
        &options(),
    )
    .unwrap();
    let (a, b) = (
        model.local_demo(&d).unwrap(),
        model.local_demo(&df).unwrap(),
    );
    for t in 0..N {
        assert_eq!(a.sample(t), b.sample(t), "step {t}");
        if t > 0 {
            for j in 0..3 {
                let o = j * 10 + 6;
                let dot: f64 = (0..4)
                    .map(|c| a.sample(t)[o + c] * a.sample(t - 1)[o + c])
                    .sum();
                assert!(dot >= 0.0, "frame {j}, step {t}: {dot}");
            }
        }
    }
}

/// Fits on 6 reaches (with or without a dwell) and returns the median distance between the last
/// state's reproduced position and the end point of 5 held-out reaches (metres).
fn held_out_end_error(dwell: usize) -> f64 {
    let mut rng = StdRng::seed_from_u64(11);
    let f = Features::position_velocity_orientation(3);
    let train: Vec<TpDemo> = scenes(&mut rng, 6)
        .iter()
        .map(|(s, g)| reach(s, g, &mut rng).with_end_dwell(&f, dwell).unwrap())
        .collect();
    let model = TpHsmm::fit(&train, &options()).unwrap();
    let mut errs: Vec<f64> = scenes(&mut rng, 5)
        .iter()
        .map(|(s, g)| {
            let frames = vec![Frame::identity(3), s.clone(), g.clone()];
            let rep = model.reproduce_full(&frames).unwrap();
            let seq = model.state_sequence(N + dwell, 1.0).unwrap();
            let last = &rep[*seq.last().unwrap()];
            (last.mu().rows(0, 3) - &g.b).norm()
        })
        .collect();
    errs.sort_by(f64::total_cmp);
    errs[errs.len() / 2]
}

#[test]
fn end_dwell_puts_the_last_state_on_the_end_point() {
    let with = held_out_end_error(DWELL);
    let without = held_out_end_error(0);
    eprintln!("median held-out end-point error: {with:.4} m with dwell, {without:.4} m without");
    assert!(with < 5e-3, "{with}");
    assert!(without > 2.0 * with, "{without} vs {with}");
}

#[test]
fn speed_scaled_reproduction_equals_product_of_scaled_frame_gaussians() {
    let mut rng = StdRng::seed_from_u64(13);
    let f = Features::position_velocity_orientation(3);
    let train: Vec<TpDemo> = scenes(&mut rng, 5)
        .iter()
        .map(|(s, g)| reach(s, g, &mut rng).with_end_dwell(&f, 10).unwrap())
        .collect();
    let model = TpHsmm::fit(&train, &options()).unwrap();
    let hmm = &model.hsmm.hmm;
    // Independent features: no cross terms between position, velocity and orientation blocks.
    for s in &hmm.sigma {
        for j in 0..3 {
            let o = 9 * j;
            assert_eq!(s[(o, o + 3)], 0.0);
            assert_eq!(s[(o + 3, o + 6)], 0.0);
            assert_eq!(s[(o, o + 6)], 0.0);
        }
    }
    let (s, g) = scenes(&mut rng, 1).remove(0);
    let frames = vec![Frame::identity(3), s, g];
    let local = Layout::new(vec![Segment::Euclid(6), Segment::Quaternion]).unwrap();
    for factor in [0.7, 1.0, 1.5] {
        let got = model.reproduce_full_at(&frames, factor).unwrap();
        for (k, gk) in got.iter().enumerate() {
            // Reference: each frame's Gaussian mapped to the world with T = blockdiag(A, A / f, R)
            // and multiplied.
            let world: Vec<ManifoldGaussian> = frames
                .iter()
                .enumerate()
                .map(|(j, fr)| {
                    let mu = hmm.mu[k].rows(10 * j, 10);
                    let a = Matrix3::from_fn(|r, c| fr.a[(r, c)]);
                    let r =
                        fr.q.map_or(Matrix3::identity(), |q| q.to_rotation_matrix().into_inner());
                    let p = a * Vector3::new(mu[0], mu[1], mu[2])
                        + Vector3::from_column_slice(fr.b.as_slice());
                    let v = a * Vector3::new(mu[3], mu[4], mu[5]) / factor;
                    let q = fr.q.unwrap_or_else(UnitQuaternion::identity)
                        * quat_from_wxyz(&mu.as_slice()[6..10]).unwrap();
                    let mut t = DMatrix::zeros(9, 9);
                    t.view_mut((0, 0), (3, 3)).copy_from(&a);
                    t.view_mut((3, 3), (3, 3)).copy_from(&(a / factor));
                    t.view_mut((6, 6), (3, 3)).copy_from(&r);
                    let sig = &t * hmm.sigma[k].view((9 * j, 9 * j), (9, 9)) * t.transpose();
                    let m =
                        DVector::from_vec(vec![p.x, p.y, p.z, v.x, v.y, v.z, q.w, q.i, q.j, q.k]);
                    ManifoldGaussian::new(local.clone(), m, sig).unwrap()
                })
                .collect();
            let want = ManifoldGaussian::product(&world).unwrap();
            let (gm, wm) = (gk.mu(), want.mu());
            assert!(
                (gm.rows(0, 6) - wm.rows(0, 6)).norm() < 1e-9,
                "factor {factor}, state {k}"
            );
            let (gq, wq) = (
                quat_from_wxyz(&gm.as_slice()[6..10]).unwrap(),
                quat_from_wxyz(&wm.as_slice()[6..10]).unwrap(),
            );
            assert!(log_map(&wq, &gq).norm() < 1e-9);
            let scale = want.sigma().norm();
            assert!((gk.sigma() - want.sigma()).norm() < 1e-9 * scale);
        }
    }
    let plain = model.reproduce_full(&frames).unwrap();
    let at_one = model.reproduce_full_at(&frames, 1.0).unwrap();
    for (a, b) in plain.iter().zip(&at_one) {
        assert_eq!(a.mu(), b.mu());
        assert_eq!(a.sigma(), b.sigma());
    }
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(model.reproduce_full_at(&frames, bad).is_err(), "{bad}");
    }
}
