//! Benchmarks of the rigid-body algorithms (divan): RNEA, CRBA, ABA, forward kinematics and the
//! frame Jacobian, and the controller's one-sweep terms, on the Panda (7 DoF), UR5 (6 DoF) and Baxter's left arm (7 DoF), at one random
//! state each. Run with `cargo bench -p tandem-control --bench rbd`.

use divan::{Bencher, black_box};
use nalgebra::{Isometry3, Vector3};
use tandem_control::{Chain, ControlTerms};

fn main() {
    divan::main();
}

const ROBOTS: &[&str] = &["panda", "ur5", "baxter-left"];

fn chain(name: &str) -> Chain {
    match name {
        "panda" => Chain::panda(),
        "ur5" => Chain::ur5(),
        _ => Chain::baxter_left(),
    }
}

/// A fixed, non-special state: (q, v, a) with every joint moving.
fn state(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = (0..n).map(|i| 0.3 + 0.41 * i as f64).collect();
    let v = (0..n).map(|i| 0.5 - 0.23 * i as f64).collect();
    let a = (0..n).map(|i| -1.0 + 0.37 * i as f64).collect();
    (q, v, a)
}

#[divan::bench(args = ROBOTS)]
fn rnea(bencher: Bencher, robot: &str) {
    let c = chain(robot);
    let (q, v, a) = state(c.dof());
    let mut ws = c.workspace();
    let mut tau = vec![0.0; c.dof()];
    bencher.bench_local(|| {
        c.rnea(
            black_box(&q),
            black_box(&v),
            black_box(&a),
            &mut ws,
            &mut tau,
        );
        black_box(tau[0])
    });
}

#[divan::bench(args = ROBOTS)]
fn crba(bencher: Bencher, robot: &str) {
    let c = chain(robot);
    let (q, _, _) = state(c.dof());
    let mut ws = c.workspace();
    let mut m = vec![0.0; c.dof() * c.dof()];
    bencher.bench_local(|| {
        c.crba(black_box(&q), &mut ws, &mut m);
        black_box(m[0])
    });
}

#[divan::bench(args = ROBOTS)]
fn aba(bencher: Bencher, robot: &str) {
    let c = chain(robot);
    let (q, v, tau) = state(c.dof());
    let mut ws = c.workspace();
    let mut ddq = vec![0.0; c.dof()];
    bencher.bench_local(|| {
        c.aba(
            black_box(&q),
            black_box(&v),
            black_box(&tau),
            &mut ws,
            &mut ddq,
        );
        black_box(ddq[0])
    });
}

#[divan::bench(args = ROBOTS)]
fn forward_kinematics(bencher: Bencher, robot: &str) {
    let c = chain(robot);
    let (q, _, _) = state(c.dof());
    let mut ws = c.workspace();
    bencher.bench_local(|| black_box(c.forward_kinematics(black_box(&q), &mut ws)));
}

#[divan::bench(args = ROBOTS)]
fn frame_jacobian(bencher: Bencher, robot: &str) {
    let c = chain(robot);
    let (q, _, _) = state(c.dof());
    let mut ws = c.workspace();
    let tool = Isometry3::translation(0.0, 0.0, 0.1);
    let mut j = vec![0.0; 6 * c.dof()];
    bencher.bench_local(|| {
        c.frame_jacobian(black_box(&q), &tool, &mut ws, &mut j);
        black_box(j[0])
    });
}

#[divan::bench(args = ROBOTS)]
fn bias_acceleration(bencher: Bencher, robot: &str) {
    let c = chain(robot);
    let (q, v, _) = state(c.dof());
    let mut ws = c.workspace();
    let tool = Isometry3::translation(0.0, 0.0, 0.1);
    bencher.bench_local(|| {
        black_box(c.bias_acceleration(black_box(&q), black_box(&v), &tool, &mut ws))
    });
}

/// Pose, J, J̇ q̇, M, C q̇ + g and g in one sweep (what the controller evaluates every tick).
#[divan::bench(args = ROBOTS)]
fn control_terms(bencher: Bencher, robot: &str) {
    let c = chain(robot);
    let (q, v, _) = state(c.dof());
    let mut ws = c.workspace();
    let mut out = ControlTerms::new(c.dof());
    let tool = Isometry3::translation(0.0, 0.0, 0.1);
    bencher.bench_local(|| {
        black_box(c.control_terms(black_box(&q), black_box(&v), &tool, &mut ws, &mut out))
    });
}

/// Loading the Panda from the embedded URDF text (parse, tree, merging).
#[divan::bench]
fn load_panda_urdf() -> Chain {
    black_box(Chain::panda())
}

#[divan::bench]
fn with_payload(bencher: Bencher) {
    let c = Chain::panda();
    bencher.bench_local(|| {
        black_box(c.with_payload(
            0.5,
            Vector3::new(0.0, 0.0, 0.05),
            nalgebra::Matrix3::identity() * 1e-3,
        ))
    });
}
