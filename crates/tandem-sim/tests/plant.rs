//! The plant against the controller's model: with no model error they are the same arm (the
//! counterbalance spring included), so the model's gravity torque holds the plant still; with an
//! error they differ, and the same torque lets the arm drift.

use nalgebra::Vector3;
use tandem_control::{ArmModel, Robot, Vector7};
use tandem_sim::{Plant, PlantConfig};

/// Largest joint excursion from home over `seconds` at 1 kHz, commanding the controller model's
/// gravity torque (no feedback).
fn drift_under_model_gravity(robot: &Robot, model_error: f64, seconds: f64) -> f64 {
    let cfg = PlantConfig {
        model_error,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(robot, &cfg, 1e-3, 7).unwrap();
    let mut model = ArmModel::new(robot.clone());
    let zero = Vector3::zeros();
    let mut worst: f64 = 0.0;
    for _ in 0..(seconds * 1000.0) as usize {
        let st = *plant.state();
        let g = model.kinematics(&st.q, &Vector7::zeros()).gravity;
        plant.step(&g, &zero, &zero, &zero);
        worst = worst.max((plant.state().q - robot.home).amax());
    }
    worst
}

#[test]
fn with_an_exact_model_the_models_gravity_torque_holds_every_arm_still() {
    for robot in [
        Robot::panda(),
        Robot::ur5().unwrap(),
        Robot::baxter_left().unwrap(),
    ] {
        let d = drift_under_model_gravity(&robot, 0.0, 1.0);
        assert!(d < 1e-6, "{}: drifted {d} rad", robot.chain.name);
    }
}

#[test]
fn baxters_counterbalance_is_in_the_plant_and_in_the_model() {
    let robot = Robot::baxter_left().unwrap();
    let cb = robot
        .counterbalance
        .expect("Baxter has a shoulder counterbalance");
    assert_eq!(cb.joint, 1);
    // A controller that ignores the spring is pushed up by it: the arm does not hold still.
    let mut blind = robot.clone();
    blind.counterbalance = None;
    let cfg = PlantConfig {
        model_error: 0.0,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&robot, &cfg, 1e-3, 7).unwrap();
    let mut model = ArmModel::new(blind);
    let zero = Vector3::zeros();
    for _ in 0..300 {
        let st = *plant.state();
        let g = model.kinematics(&st.q, &Vector7::zeros()).gravity;
        plant.step(&g, &zero, &zero, &zero);
    }
    let moved = (plant.state().q - robot.home).amax();
    assert!(
        moved > 1e-3,
        "the spring should have moved the arm: {moved} rad"
    );
    // And the spring's true strength is drawn per episode like the masses.
    let cfg = PlantConfig::default();
    let f: Vec<f64> = (0..8)
        .map(|s| {
            Plant::new(&robot, &cfg, 1e-3, s)
                .unwrap()
                .truth()
                .spring_factor
        })
        .collect();
    assert!(f.iter().all(|x| (0.85..=1.15).contains(x)), "{f:?}");
    assert!(f.iter().any(|x| (x - 1.0).abs() > 0.01), "{f:?}");
}

#[test]
fn with_model_error_the_same_torque_lets_the_arm_drift() {
    let d = drift_under_model_gravity(&Robot::panda(), 0.15, 0.5);
    assert!(
        d > 1e-3,
        "a perturbed plant should not hold still open-loop: {d} rad"
    );
}
