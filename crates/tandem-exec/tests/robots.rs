//! The same learned primitives (world frame) on other arms: a seeded episode on the UR5 and on
//! Baxter's left arm, each placed to reach the scene, ends with the shoe fitted with no safety
//! violation.

mod common;
use common::lib;
use tandem_control::RobotSpec;
use tandem_exec::system::{Scenario, run_scenario};

/// Runs one seeded episode on `robot`; asserts the fit and returns the safety violations.
fn fits_on(robot: RobotSpec, seed: u64) -> usize {
    let sc = Scenario {
        label: robot.to_string(),
        robot: robot.clone(),
        ..Scenario::default()
    };
    sc.validate().unwrap();
    let out = run_scenario(lib(), &sc, seed, None).unwrap();
    let s = &out.summary;
    assert!(s.fitted, "{robot}, seed {seed}: not fitted: {:?}", s.reason);
    eprintln!("{robot}, seed {seed}: {} safety violations", s.violations);
    s.violations
}

#[test]
fn the_garment_is_fitted_by_the_ur5() {
    assert_eq!(fits_on(RobotSpec::Ur5, 3), 0, "UR5: safety violations");
}

#[test]
fn the_garment_is_fitted_by_baxters_left_arm() {
    // Baxter's shoulder (s1, 50 N m) holds the stretched arm only with its counterbalance springs
    // (tandem_control::Counterbalance): without them this episode ended with violations.
    assert_eq!(
        fits_on(RobotSpec::BaxterLeft, 2),
        0,
        "Baxter: safety violations"
    );
}

#[test]
fn a_garment_resting_on_the_part_is_not_taken_for_payload() {
    // UR5 seed 64 with these primitives (seed 46 with the CLI's): after a pull-off the
    // re-grasped shoe's sole rested on the foot 0.16 m from it, the weight estimate took the
    // contact for payload, and the arm then yielded to a phantom upward force: 46 violations
    // with the free distance at 0.15 m while holding (body::HELD_FREE_DISTANCE).
    assert_eq!(
        fits_on(RobotSpec::Ur5, 64),
        0,
        "UR5 seed 64: safety violations"
    );
}

#[test]
fn a_bad_robot_file_is_an_error() {
    let sc = Scenario {
        robot: "no/such/arm.urdf:base:tool".parse().unwrap(),
        ..Scenario::default()
    };
    let e = sc.validate().unwrap_err().to_string();
    assert!(e.contains("no/such/arm.urdf"), "{e}");
}
