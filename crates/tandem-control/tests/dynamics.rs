//! Rigid-body kinematics and dynamics (`tandem_control::rbd`) of the shipped robots:
//! conformance with Pinocchio 4.1.0 ($TANDEM_SHARED/golden/dynamics-pinocchio.json, conventions in
//! its README-dynamics.md) and property tests of the algorithms' identities (M symmetric
//! positive definite, ABA ∘ RNEA = id, CRBA·a + nle = RNEA, Jacobian and J̇ against finite
//! differences, energy conservation of the free motion).

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use serde::Deserialize;
use tandem_control::{Chain, ControlTerms, Workspace};

#[derive(Deserialize)]
struct Golden {
    gravity: [f64; 3],
    robots: BTreeMap<String, Robot>,
}

#[derive(Deserialize)]
struct Robot {
    urdf: String,
    root: String,
    tip: String,
    joints: Vec<String>,
    dof: usize,
    samples: Vec<Sample>,
}

#[derive(Deserialize)]
#[allow(non_snake_case)]
struct Sample {
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    tau_in: Vec<f64>,
    M: Vec<Vec<f64>>,
    nle: Vec<f64>,
    g: Vec<f64>,
    tau: Vec<f64>,
    ddq: Vec<f64>,
    tip_position: Vec<f64>,
    tip_rotation: Vec<Vec<f64>>,
    J: Vec<Vec<f64>>,
}

/// Finds `name` in `dir` or one level below it (`robots/panda/panda.urdf`).
fn find_file(dir: &Path, name: &str) -> Option<PathBuf> {
    let direct = dir.join(name);
    if direct.is_file() {
        return Some(direct);
    }
    std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.path().join(name))
        .find(|p| p.is_file())
}

/// Worst error of `got` against `want`, relative to max(1, max |want|).
fn rel_err(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    let scale = want.iter().fold(1.0f64, |s, v| s.max(v.abs()));
    got.iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0, f64::max)
        / scale
}

fn shipped(name: &str) -> Chain {
    match name {
        "panda" => Chain::panda(),
        "ur5" => Chain::ur5(),
        "baxter-left" => Chain::baxter_left(),
        other => panic!("unknown robot {other} in the golden file"),
    }
}

/// Worst relative error per quantity over all samples.
fn conformance(chain: &Chain, robot: &Robot) -> BTreeMap<&'static str, f64> {
    let n = chain.dof();
    let mut ws = chain.workspace();
    let mut worst: BTreeMap<&'static str, f64> = BTreeMap::new();
    let mut note = |k: &'static str, e: f64| {
        let w = worst.entry(k).or_insert(0.0);
        *w = w.max(e);
    };
    let mut buf = vec![0.0; n];
    let mut m = vec![0.0; n * n];
    let mut j = vec![0.0; 6 * n];
    for s in &robot.samples {
        let pose = chain.forward_kinematics(&s.q, &mut ws);
        note(
            "tip_position",
            rel_err(pose.translation.vector.as_slice(), &s.tip_position),
        );
        let r = pose.rotation.to_rotation_matrix().into_inner();
        let r_rows: Vec<f64> = (0..3)
            .flat_map(|i| (0..3).map(move |k| r[(i, k)]))
            .collect();
        let want: Vec<f64> = s.tip_rotation.iter().flatten().copied().collect();
        note("tip_rotation", rel_err(&r_rows, &want));
        chain.frame_jacobian(&s.q, &Isometry3::identity(), &mut ws, &mut j);
        let want = DMatrix::from_fn(6, n, |i, k| s.J[i][k]);
        note("J", rel_err(&j, want.as_slice()));
        chain.crba(&s.q, &mut ws, &mut m);
        let want = DMatrix::from_fn(n, n, |i, k| s.M[i][k]);
        note("M", rel_err(&m, want.as_slice()));
        chain.nonlinear_effects(&s.q, &s.v, &mut ws, &mut buf);
        note("nle", rel_err(&buf, &s.nle));
        chain.gravity_torque(&s.q, &mut ws, &mut buf);
        note("g", rel_err(&buf, &s.g));
        chain.rnea(&s.q, &s.v, &s.a, &mut ws, &mut buf);
        note("tau", rel_err(&buf, &s.tau));
        chain.aba(&s.q, &s.v, &s.tau_in, &mut ws, &mut buf);
        note("ddq", rel_err(&buf, &s.ddq));
    }
    worst
}

#[test]
fn dynamics_match_pinocchio() {
    let test = "dynamics_match_pinocchio";
    let Some(shared) = common::shared_dir(test) else {
        return;
    };
    let path = shared.join("golden/dynamics-pinocchio.json");
    let Ok(text) = std::fs::read_to_string(&path) else {
        eprintln!("SKIPPED ({} missing): {test}", path.display());
        return;
    };
    let golden: Golden = serde_json::from_str(&text).expect("golden json parses");
    assert_eq!(golden.gravity, [0.0, 0.0, -9.81]);
    assert_eq!(golden.robots.len(), 3);
    let mut failures = Vec::new();
    for (name, robot) in &golden.robots {
        let file = find_file(&shared.join("robots"), &robot.urdf)
            .unwrap_or_else(|| panic!("{} not found under the shared robots folder", robot.urdf));
        let chain =
            Chain::from_urdf_file(&file, &robot.root, &robot.tip).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(chain.dof(), robot.dof, "{name}");
        assert_eq!(chain.joint_names(), robot.joints, "{name}");
        let ship = shipped(name);
        assert_eq!(
            ship.joints, chain.joints,
            "{name}: shipped copy differs (joints)"
        );
        assert_eq!(
            ship.bodies, chain.bodies,
            "{name}: shipped copy differs (bodies)"
        );
        assert_eq!(
            ship.tip_offset, chain.tip_offset,
            "{name}: shipped copy differs (tip)"
        );
        assert_eq!(robot.samples.len(), 20);
        for (label, c) in [("shared", &chain), ("shipped", &ship)] {
            let worst = conformance(c, robot);
            let line: Vec<String> = worst.iter().map(|(k, e)| format!("{k} {e:.1e}")).collect();
            eprintln!(
                "{name} ({label}): worst relative error: {}",
                line.join(", ")
            );
            for (k, e) in worst {
                if e.is_nan() || e > 1e-9 {
                    failures.push(format!("{name} ({label}) {k}: {e:e}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "beyond 1e-9 relative: {failures:?}");
}

// ---------------------------------------------------------------------------------------------
// Properties.

fn robots() -> Vec<Chain> {
    vec![Chain::panda(), Chain::ur5(), Chain::baxter_left()]
}

/// A random robot index, state and tool frame.
fn state() -> impl Strategy<Value = (usize, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>)> {
    (
        0usize..3,
        prop::collection::vec(-3.2f64..3.2, 7),
        prop::collection::vec(-2.0f64..2.0, 7),
        prop::collection::vec(-5.0f64..5.0, 7),
        prop::collection::vec(-0.2f64..0.2, 6),
    )
}

fn tool(t: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(t[3], t[4], t[5]) * 5.0),
    )
}

fn mass_matrix(c: &Chain, q: &[f64], ws: &mut Workspace) -> DMatrix<f64> {
    let n = c.dof();
    let mut m = DMatrix::zeros(n, n);
    c.crba(q, ws, m.as_mut_slice());
    m
}

fn jacobian(c: &Chain, q: &[f64], t: &Isometry3<f64>, ws: &mut Workspace) -> DMatrix<f64> {
    let mut j = DMatrix::zeros(6, c.dof());
    c.frame_jacobian(q, t, ws, j.as_mut_slice());
    j
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn identities_of_rnea_crba_aba((k, q, v, a, t) in state(), arm in prop::collection::vec(0.0f64..0.5, 7)) {
        let mut c = robots().swap_remove(k);
        let n = c.dof();
        let (q, v, a) = (&q[..n], &v[..n], &a[..n]);
        // Half the cases with an armature.
        if t[0] > 0.0 {
            c.armature = arm[..n].to_vec();
        }
        let mut ws = c.workspace();
        let m = mass_matrix(&c, q, &mut ws);
        let asym = (&m - m.transpose()).amax();
        prop_assert!(asym <= 1e-12 * m.amax(), "M not symmetric: {asym:e}");
        prop_assert!(m.clone().cholesky().is_some(), "M not positive definite");
        let mut tau = vec![0.0; n];
        c.rnea(q, v, a, &mut ws, &mut tau);
        let mut nle = vec![0.0; n];
        c.nonlinear_effects(q, v, &mut ws, &mut nle);
        let lhs = &m * DVector::from_column_slice(a) + DVector::from_column_slice(&nle);
        let scale = tau.iter().fold(1.0f64, |s, x| s.max(x.abs()));
        prop_assert!((lhs - DVector::from_column_slice(&tau)).amax() <= 1e-10 * scale);
        // Energies: ½ q̇ᵀ M q̇, and g(q) = ∂V/∂q.
        let vd = DVector::from_column_slice(v);
        let ke = c.kinetic_energy(q, v, &mut ws);
        let want = 0.5 * vd.dot(&(&m * &vd));
        prop_assert!((ke - want).abs() <= 1e-12 * want.abs().max(1.0), "KE {ke} vs {want}");
        let mut g = vec![0.0; n];
        c.gravity_torque(q, &mut ws, &mut g);
        for i in 0..n {
            let h = 1e-6;
            let mut qp = q.to_vec();
            let mut qm = q.to_vec();
            qp[i] += h;
            qm[i] -= h;
            let d = (c.potential_energy(&qp, &mut ws) - c.potential_energy(&qm, &mut ws)) / (2.0 * h);
            prop_assert!((d - g[i]).abs() < 1e-6, "dV/dq_{i} {d} vs g {}", g[i]);
        }
        let mut ddq = vec![0.0; n];
        c.aba(q, v, &tau, &mut ws, &mut ddq);
        let err = ddq.iter().zip(a).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        prop_assert!(err <= 1e-8 * 5.0, "ABA(RNEA(a)) - a = {err:e}");
    }

    #[test]
    fn control_terms_equal_the_separate_algorithms((k, q, v, _a, t) in state(), arm in prop::collection::vec(0.0f64..0.5, 7)) {
        let mut c = robots().swap_remove(k);
        let n = c.dof();
        let (q, v) = (&q[..n], &v[..n]);
        if t[1] > 0.0 {
            c.armature = arm[..n].to_vec();
        }
        let tl = tool(&t);
        let mut ws = c.workspace();
        let mut out = ControlTerms::new(n);
        let pose = c.control_terms(q, v, &tl, &mut ws, &mut out);
        let want_pose = c.tool_pose(q, &tl, &mut ws);
        prop_assert!((pose.translation.vector - want_pose.translation.vector).norm() < 1e-14);
        prop_assert!(pose.rotation.angle_to(&want_pose.rotation) < 1e-12);
        let close = |name: &str, got: &[f64], want: &[f64]| -> Result<(), TestCaseError> {
            let e = rel_err(got, want);
            prop_assert!(e < 1e-12, "{name}: relative error {e:e}");
            Ok(())
        };
        close("J", &out.jacobian, jacobian(&c, q, &tl, &mut ws).as_slice())?;
        close("M", &out.mass, mass_matrix(&c, q, &mut ws).as_slice())?;
        let mut want = vec![0.0; n];
        c.nonlinear_effects(q, v, &mut ws, &mut want);
        close("nle", &out.nle, &want)?;
        c.gravity_torque(q, &mut ws, &mut want);
        close("g", &out.gravity, &want)?;
        let b = c.bias_acceleration(q, v, &tl, &mut ws);
        close("J̇q̇", out.bias.as_slice(), b.as_slice())?;
    }

    #[test]
    fn aba_reusing_the_configuration_equals_aba((k, q, v, a, t) in state()) {
        let c = robots().swap_remove(k);
        let n = c.dof();
        let (q, v, a) = (&q[..n], &v[..n], &a[..n]);
        let tau: Vec<f64> = a.iter().map(|x| 10.0 * x).collect();
        let v2: Vec<f64> = v.iter().zip(a).map(|(x, y)| x - 0.5 * y).collect();
        let mut ws = c.workspace();
        let (mut want, mut got) = (vec![0.0; n], vec![0.0; n]);
        // After a kinematics call at q: the transforms are reused (the workspace held another
        // configuration's before, so a reuse of stale ones would show).
        c.aba(q, v, &tau, &mut ws, &mut want);
        let other: Vec<f64> = q.iter().map(|x| x + 0.7).collect();
        c.aba(&other, v, &tau, &mut ws, &mut got);
        c.frame_jacobian(q, &tool(&t), &mut ws, &mut vec![0.0; 6 * n]);
        c.aba_at_last_kinematics(v, &tau, &mut ws, &mut got);
        prop_assert!(rel_err(&got, &want) < 1e-12, "at last kinematics: {:e}", rel_err(&got, &want));
        // After an ABA at q: the articulated inertias are reused for new velocities and torques.
        c.aba(q, &v2, a, &mut ws, &mut want);
        c.aba(q, v, &tau, &mut ws, &mut got);
        c.aba_same_configuration(&v2, a, &mut ws, &mut got);
        prop_assert!(rel_err(&got, &want) < 1e-12, "same configuration: {:e}", rel_err(&got, &want));
    }

    #[test]
    fn jacobian_matches_finite_differences((k, q, _v, _a, t) in state()) {
        let c = robots().swap_remove(k);
        let n = c.dof();
        let q = &q[..n];
        let tl = tool(&t);
        let mut ws = c.workspace();
        let j = jacobian(&c, q, &tl, &mut ws);
        let h = 1e-6;
        for i in 0..n {
            let mut qp = q.to_vec();
            let mut qm = q.to_vec();
            qp[i] += h;
            qm[i] -= h;
            let tp = c.tool_pose(&qp, &tl, &mut ws);
            let tm = c.tool_pose(&qm, &tl, &mut ws);
            let dp = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let dr = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
            for r in 0..3 {
                prop_assert!((j[(r, i)] - dp[r]).abs() < 1e-7, "J lin ({r},{i}) {} vs {}", j[(r, i)], dp[r]);
                prop_assert!((j[(r + 3, i)] - dr[r]).abs() < 1e-7, "J ang ({r},{i}) {} vs {}", j[(r + 3, i)], dr[r]);
            }
        }
    }

    #[test]
    fn jacobian_dot_matches_finite_differences((k, q, v, _a, t) in state()) {
        let c = robots().swap_remove(k);
        let n = c.dof();
        let (q, v) = (&q[..n], &v[..n]);
        let tl = tool(&t);
        let mut ws = c.workspace();
        let mut jd = DMatrix::zeros(6, n);
        c.jacobian_dot(q, v, &tl, &mut ws, jd.as_mut_slice());
        let h = 1e-6;
        let qp: Vec<f64> = q.iter().zip(v).map(|(x, y)| x + h * y).collect();
        let qm: Vec<f64> = q.iter().zip(v).map(|(x, y)| x - h * y).collect();
        let fd = (jacobian(&c, &qp, &tl, &mut ws) - jacobian(&c, &qm, &tl, &mut ws)) / (2.0 * h);
        prop_assert!((&jd - &fd).amax() < 1e-6, "J̇ vs FD: {:e}", (&jd - &fd).amax());
        let bias = c.bias_acceleration(q, v, &tl, &mut ws);
        let jdv = &jd * DVector::from_column_slice(v);
        prop_assert!((DVector::from_column_slice(bias.as_slice()) - jdv).amax() < 1e-10);
        // The tool point's classical acceleration at q̈ = 0, by differences of the linear velocity
        // J(q(t)) q̇ along q(t) = q + t q̇.
        let jp = jacobian(&c, &qp, &tl, &mut ws) * DVector::from_column_slice(v);
        let jm = jacobian(&c, &qm, &tl, &mut ws) * DVector::from_column_slice(v);
        let acc = (jp - jm) / (2.0 * h);
        prop_assert!((DVector::from_column_slice(bias.as_slice()) - acc).amax() < 1e-6);
    }
}

/// Total energy of the free motion (τ = 0) integrated by RK4 at 1 kHz for 10 s: drift relative to
/// the initial total energy.
fn energy_drift(c: &Chain, q0: &[f64], v0: &[f64]) -> f64 {
    let n = c.dof();
    let mut ws = c.workspace();
    let zero = vec![0.0; n];
    let dt = 1e-3;
    let energy = |q: &[f64], v: &[f64], ws: &mut Workspace| {
        c.kinetic_energy(q, v, ws) + c.potential_energy(q, ws)
    };
    let mut q = q0.to_vec();
    let mut v = v0.to_vec();
    let e0 = energy(&q, &v, &mut ws);
    let mut worst: f64 = 0.0;
    let (mut k1, mut k2, mut k3, mut k4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut qt, mut vt) = (vec![0.0; n], vec![0.0; n]);
    let (mut v2, mut v3, mut v4) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for step in 0..10_000 {
        c.aba(&q, &v, &zero, &mut ws, &mut k1);
        for i in 0..n {
            qt[i] = q[i] + 0.5 * dt * v[i];
            vt[i] = v[i] + 0.5 * dt * k1[i];
        }
        v2.copy_from_slice(&vt);
        c.aba(&qt, &vt, &zero, &mut ws, &mut k2);
        for i in 0..n {
            qt[i] = q[i] + 0.5 * dt * v2[i];
            vt[i] = v[i] + 0.5 * dt * k2[i];
        }
        v3.copy_from_slice(&vt);
        c.aba(&qt, &vt, &zero, &mut ws, &mut k3);
        for i in 0..n {
            qt[i] = q[i] + dt * v3[i];
            vt[i] = v[i] + dt * k3[i];
        }
        v4.copy_from_slice(&vt);
        c.aba(&qt, &vt, &zero, &mut ws, &mut k4);
        for i in 0..n {
            q[i] += dt / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            v[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        if step % 10 == 9 {
            worst = worst.max((energy(&q, &v, &mut ws) - e0).abs());
        }
    }
    worst / e0.abs()
}

#[test]
#[should_panic(expected = "no ABA at the current configuration")]
fn reusing_an_aba_after_another_algorithm_is_refused() {
    let c = Chain::panda();
    let mut ws = c.workspace();
    let (q, v) = (vec![0.3; 7], vec![0.1; 7]);
    let mut out = vec![0.0; 7];
    c.aba(&q, &v, &v, &mut ws, &mut out);
    c.gravity_torque(&q, &mut ws, &mut out);
    c.aba_same_configuration(&v, &v, &mut ws, &mut out);
}

#[test]
fn free_motion_conserves_energy() {
    // A few starting states (deterministic pseudo-random), Panda and UR5.
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for c in [Chain::panda(), Chain::ur5()] {
        for _ in 0..3 {
            let q: Vec<f64> = (0..c.dof()).map(|_| (next() - 0.5) * 4.0).collect();
            let v: Vec<f64> = (0..c.dof()).map(|_| (next() - 0.5) * 2.0).collect();
            let drift = energy_drift(&c, &q, &v);
            eprintln!(
                "{}: energy drift over 10 s at 1 kHz (RK4): {drift:.2e} relative",
                c.name
            );
            assert!(drift < 1e-3, "{}: energy drift {drift:e}", c.name);
        }
    }
}

#[test]
fn armature_adds_to_the_mass_matrix_diagonal() {
    let c = Chain::panda();
    let mut ca = c.clone();
    ca.armature = vec![0.1; 7];
    let q = [0.1, -0.4, 0.3, -2.0, 0.2, 1.5, 0.7];
    let mut ws = c.workspace();
    let m = mass_matrix(&c, &q, &mut ws);
    let ma = mass_matrix(&ca, &q, &mut ws);
    assert!((ma - m - DMatrix::identity(7, 7) * 0.1).amax() < 1e-14);
}

#[test]
fn payload_and_scaling_perturb_consistently() {
    let c = Chain::panda();
    let q = [0.1, -0.4, 0.3, -2.0, 0.2, 1.5, 0.7];
    let mut ws = c.workspace();
    let mut g = vec![0.0; 7];
    c.gravity_torque(&q, &mut ws, &mut g);
    // A 1 kg point-like payload at the tip link origin: g changes by J_linᵀ (0, 0, 9.81 m).
    let inertia = Matrix3::identity() * 1e-6;
    let p = c.with_payload(1.0, Vector3::zeros(), inertia);
    p.validate().unwrap();
    let mut gp = vec![0.0; 7];
    p.gravity_torque(&q, &mut ws, &mut gp);
    let j = jacobian(&c, &q, &Isometry3::identity(), &mut ws);
    let expect = j.rows(0, 3).transpose() * Vector3::new(0.0, 0.0, 9.81);
    for i in 0..7 {
        assert!((gp[i] - g[i] - expect[i]).abs() < 1e-9, "joint {i}");
    }
    let mut s = c.clone();
    s.scale_body(3, 1.2, Vector3::new(0.01, 0.0, 0.0));
    s.validate().unwrap();
    assert!((s.bodies[3].mass - 1.2 * c.bodies[3].mass).abs() < 1e-12);
    // Scaling every body by the same factor scales M and g.
    let mut all = c.clone();
    for i in 0..7 {
        all.scale_body(i, 2.0, Vector3::zeros());
    }
    let m = mass_matrix(&c, &q, &mut ws);
    let m2 = mass_matrix(&all, &q, &mut ws);
    assert!((m2 - m * 2.0).amax() < 1e-12);
}

#[test]
fn body_poses_chain_to_the_tip() {
    for c in robots() {
        let mut ws = c.workspace();
        let q: Vec<f64> = (0..c.dof()).map(|i| 0.3 * i as f64 - 0.5).collect();
        let tip = c.forward_kinematics(&q, &mut ws);
        let last = ws.body_pose(c.dof() - 1) * c.tip_offset;
        assert!((last.translation.vector - tip.translation.vector).norm() < 1e-12);
        assert!(last.rotation.angle_to(&tip.rotation) < 1e-12);
    }
}

// ---------------------------------------------------------------------------------------------
// No algorithm call allocates: a counting allocator (per thread, so parallel tests do not
// interfere) around one call of each.

struct Counting;

thread_local! {
    static ALLOCATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { std::alloc::System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: `ptr` came from `alloc` above, i.e. from the system allocator.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn algorithms_do_not_allocate() {
    // The counter sees allocations at all.
    let before = ALLOCATIONS.with(|c| c.get());
    let probe = std::hint::black_box(vec![1u8; 16]);
    assert!(ALLOCATIONS.with(|c| c.get()) > before);
    drop(probe);
    for c in robots() {
        let n = c.dof();
        let mut ws = c.workspace();
        let q: Vec<f64> = (0..n).map(|i| 0.2 * i as f64).collect();
        let v = vec![0.5; n];
        let mut out = vec![0.0; n];
        let mut m = vec![0.0; n * n];
        let mut j = vec![0.0; 6 * n];
        let tool = Isometry3::translation(0.0, 0.0, 0.1);
        let mut terms = ControlTerms::new(n);
        let before = ALLOCATIONS.with(|c| c.get());
        let mut sink = 0.0;
        sink += c.forward_kinematics(&q, &mut ws).translation.x;
        sink += c.tool_pose(&q, &tool, &mut ws).translation.y;
        c.frame_jacobian(&q, &tool, &mut ws, &mut j);
        c.jacobian_dot(&q, &v, &tool, &mut ws, &mut j);
        sink += c.bias_acceleration(&q, &v, &tool, &mut ws)[0];
        c.rnea(&q, &v, &v, &mut ws, &mut out);
        c.nonlinear_effects(&q, &v, &mut ws, &mut out);
        c.gravity_torque(&q, &mut ws, &mut out);
        c.crba(&q, &mut ws, &mut m);
        c.aba(&q, &v, &v, &mut ws, &mut out);
        c.aba_same_configuration(&v, &v, &mut ws, &mut out);
        c.aba_at_last_kinematics(&v, &v, &mut ws, &mut out);
        sink += c
            .control_terms(&q, &v, &tool, &mut ws, &mut terms)
            .translation
            .x;
        sink += c.kinetic_energy(&q, &v, &mut ws) + c.potential_energy(&q, &mut ws);
        sink += ws.body_pose(n - 1).translation.z;
        let after = ALLOCATIONS.with(|c| c.get());
        assert!(sink.is_finite());
        assert_eq!(after, before, "{}: {} allocations", c.name, after - before);
    }
}
