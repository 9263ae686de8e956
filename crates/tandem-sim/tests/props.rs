//! Property tests: the insertion geometry and the compliant contact are well-behaved for any
//! shoe and foot poses; the world stays finite under arbitrary (even non-finite) commands.

use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;
use tandem_control::Vector7;
use tandem_sim::geom::pose;
use tandem_sim::*;

fn any_pose() -> impl Strategy<Value = Pose> {
    (
        prop::array::uniform3(-1.0f64..1.0),
        prop::array::uniform3(-4.0f64..4.0),
    )
        .prop_map(|(p, r)| {
            pose(
                Vector3::from(p),
                UnitQuaternion::from_scaled_axis(Vector3::from(r)),
            )
        })
}

proptest! {
    #[test]
    fn insertion_and_force_are_finite_and_vanish_off_the_part(garment in any_pose(), part in any_pose(), v in -5.0f64..5.0) {
        let g = GarmentGeometry::default();
        let c = ContactModel::default();
        let ins = g.insertion(&garment, &part);
        prop_assert!((0.0..=1.0).contains(&ins.depth));
        prop_assert!(ins.lateral >= 0.0 && ins.angle >= 0.0 && ins.angle <= std::f64::consts::PI + 1e-9);
        // The previous tick a little further along the foot axis: a sliding, penetrating contact.
        let before = garment * nalgebra::Translation3::new(v * 1e-3, 0.0, 0.0);
        let prev = c.wrench(&g, &before, &part, 0.0, &Contact::default(), 1e-3);
        let w = c.wrench(&g, &garment, &part, 0.0, &prev, 1e-3);
        let f = w.magnitude();
        prop_assert!(f.is_finite() && f >= 0.0 && w.point.iter().all(|x| x.is_finite()));
        // Off the foot there is no force.
        if ins.lateral >= c.capture_radius() || ins.axial >= g.length {
            prop_assert_eq!(f, 0.0);
        }
        // The grasp handle is a rigid transform: round trip.
        let back = g.garment_for_ee(&g.ee_for_garment(&garment));
        prop_assert!((back.translation.vector - garment.translation.vector).norm() < 1e-9);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]
    #[test]
    fn the_world_stays_finite_under_arbitrary_torques(
        taus in prop::collection::vec(prop::array::uniform7(prop_oneof![
            -200.0f64..200.0,
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
        ]), 1..20),
        seed in 0u64..1000,
    ) {
        let mut w = World::new(WorldConfig::default(), UserProfile::default(), UserParams::default(), Faults::default(), seed).unwrap();
        for tau in &taus {
            let g = if seed % 2 == 0 { GripperCommand::Close } else { GripperCommand::Open };
            for _ in 0..50 {
                let r = w.step(&Command { arm: ArmCommand::Torques(Vector7::from(*tau)), gripper: g });
                prop_assert!(r.ee_speed.is_finite() && r.dist_to_part.is_finite() && r.contact_force.is_finite());
            }
        }
        let o = w.observe();
        prop_assert!(o.arm.q.iter().chain(o.arm.dq.iter()).all(|x| x.is_finite()));
        prop_assert!(o.ee_pose.translation.vector.iter().all(|x| x.is_finite()));
        prop_assert!(w.part_pose().translation.vector.iter().all(|x| x.is_finite()));
    }
}
