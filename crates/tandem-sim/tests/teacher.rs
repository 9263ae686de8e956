//! The teacher's demonstrations: smooth (bounded jerk), varied (frames and paths differ between
//! demonstrations), reachable by the Panda, and consistent with the shoe geometry.

use tandem_control::{ArmModel, Robot};
use tandem_sim::reach::check_demo_reachable;
use tandem_sim::*;

fn teacher() -> Teacher {
    Teacher::new(
        TeacherConfig::default(),
        GarmentGeometry::default(),
        home_pose(),
    )
    .unwrap()
}

/// Largest finite-difference jerk along a demonstration, m/s^3.
fn max_jerk(d: &Demo) -> f64 {
    let dt3 = d.dt.powi(3);
    (0..d.len().saturating_sub(3))
        .map(|k| ((d.pos[k + 3] - d.pos[k + 2] * 3.0 + d.pos[k + 1] * 3.0 - d.pos[k]) / dt3).norm())
        .fold(0.0, f64::max)
}

#[test]
fn demos_are_smooth_varied_and_well_formed() {
    let t = teacher();
    for (prim, demos) in t.all_demos(5, 42).unwrap() {
        assert_eq!(demos.len(), 5);
        for d in &demos {
            let n = d.len();
            assert!(n > 50, "{}: {n} samples", prim.name());
            assert_eq!(d.pos.len(), n);
            assert_eq!(d.vel.len(), n);
            assert_eq!(d.quat.len(), n);
            assert_eq!(d.frames.len(), n);
            assert!((d.t[1] - d.t[0] - 0.01).abs() < 1e-12);
            let j = max_jerk(d);
            assert!(j < 60.0, "{}: jerk {j} m/s^3", prim.name());
            let pk = d.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
            eprintln!(
                "{}: duration {:.2} s, max jerk {j:.1} m/s^3, peak speed {pk:.3} m/s",
                prim.name(),
                d.duration()
            );
            // Orientation is sign-continuous and changes slowly.
            for k in 1..n {
                assert!(d.quat[k].coords.dot(&d.quat[k - 1].coords) > 0.99);
            }
            // Frames: A is a rotation equal to q, and constant in the demonstration.
            for f in &d.frames[0] {
                assert!((f.a - f.q.to_rotation_matrix().into_inner()).norm() < 1e-9);
                assert!((f.a.determinant() - 1.0).abs() < 1e-9);
            }
            assert_eq!(d.frames[0], d.frames[n - 1]);
            // Workspace: in front of the base, at table-to-chest height.
            for p in &d.pos {
                assert!(
                    p.x > 0.2 && p.x < 0.85 && p.y.abs() < 0.6 && p.z > 0.05 && p.z < 0.7,
                    "{}: {p}",
                    prim.name()
                );
            }
            let peak = d.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
            assert!(
                peak > 0.05 && peak < 0.5,
                "{}: peak speed {peak}",
                prim.name()
            );
        }
        // Variety: the foot frames and the durations differ between demonstrations.
        let part0 = demos[0].frames[0][1].b;
        assert!(
            demos[1..]
                .iter()
                .all(|d| (d.frames[0][1].b - part0).norm() > 1e-3)
        );
        let durs: Vec<f64> = demos.iter().map(|d| d.duration()).collect();
        let spread = durs.iter().cloned().fold(f64::MIN, f64::max)
            - durs.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread > 0.05, "{}: durations {durs:?}", prim.name());
    }
}

#[test]
fn demos_end_where_the_task_needs_them() {
    let t = teacher();
    let g = GarmentGeometry::default();
    let c = ContactModel::default();
    for d in t.demos(Primitive::Insert, 4, 5).unwrap() {
        let part = d.scene.part_rest;
        let n = d.len();
        let garment_end = g.garment_for_ee(&tandem_sim::geom::pose(d.pos[n - 1], d.quat[n - 1]));
        let ins = g.insertion(&garment_end, &part);
        assert!(c.is_fitted(&ins), "insert demo ends fitted: {ins:?}");
        // Along the way the shoe stays aligned: no force beyond a little friction.
        for k in 0..n {
            let s = g.garment_for_ee(&tandem_sim::geom::pose(d.pos[k], d.quat[k]));
            let f = c
                .wrench(&g, &s, &part, 0.0, &tandem_sim::Contact::default(), 1e-3)
                .magnitude();
            assert!(f < 1.0, "force {f} at step {k}");
        }
    }
    for d in t.demos(Primitive::Grasp, 4, 6).unwrap() {
        let target = g.ee_for_garment(&d.scene.garment_stand);
        let end = d.pos[d.len() - 1];
        assert!((end - target.translation.vector).norm() < 0.01);
    }
}

#[test]
fn demos_are_reachable_by_the_panda() {
    let mut panda = ArmModel::new(Robot::panda());
    let t = teacher();
    for (prim, demos) in t.all_demos(4, 9).unwrap() {
        for (i, d) in demos.iter().enumerate() {
            if let Err((j, r)) = check_demo_reachable(&mut panda, d, 10) {
                panic!("{} demo {i}: sample {j} unreachable: {r:?}", prim.name());
            }
        }
    }
}

/// Every demonstration of every primitive is reachable by `robot`.
fn demos_reachable_by(robot: Robot) {
    let name = robot.chain.name.clone();
    let mut arm = ArmModel::new(robot);
    let t = teacher();
    for (prim, demos) in t.all_demos(4, 9).unwrap() {
        for (i, d) in demos.iter().enumerate() {
            if let Err((j, r)) = check_demo_reachable(&mut arm, d, 10) {
                panic!(
                    "{name}: {} demo {i}: sample {j} unreachable: {r:?}",
                    prim.name()
                );
            }
        }
    }
}

#[test]
fn demos_are_reachable_by_the_ur5_and_baxter() {
    demos_reachable_by(Robot::ur5().unwrap());
    demos_reachable_by(Robot::baxter_left().unwrap());
}

#[test]
fn other_arms_start_at_the_pandas_home_tcp() {
    // The learned primitives' targets are absolute (world frame): every arm's home TCP is the
    // Panda's, position and orientation, and its home is the inverse kinematics of that pose.
    let h = home_pose();
    for robot in [Robot::ur5().unwrap(), Robot::baxter_left().unwrap()] {
        let name = robot.chain.name.clone();
        let home = robot.home;
        let mut m = ArmModel::new(robot);
        let p = m.tool_pose(&home);
        let dp = (p.translation.vector - h.translation.vector).norm();
        let da = p.rotation.angle_to(&h.rotation);
        assert!(
            dp < 2e-3 && da < 0.02,
            "{name}: home TCP off by {dp} m, {da} rad"
        );
        let ik = tandem_sim::reach::solve_ik(&mut m, &h, &home, 500, 0.05);
        assert!(ik.converged, "{name}: {ik:?}");
        let dq = (tandem_control::Vector7::from(ik.q) - home).amax();
        assert!(
            dq < 0.01,
            "{name}: IK of the home TCP moves the home by {dq} rad"
        );
    }
}

#[test]
fn demos_are_reproducible_from_the_seed() {
    let t = teacher();
    let a = t.demos(Primitive::Approach, 3, 1).unwrap();
    let b = t.demos(Primitive::Approach, 3, 1).unwrap();
    let c = t.demos(Primitive::Approach, 3, 2).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
}
