//! World configuration ([`WorldConfig`]): the scene (where the body part rests, where the
//! garment's stand and the user's hand are), the ranges random scenes are drawn from (with a fixed
//! turn of the part after its yaw, pitch and roll, and of the garment after its yaw), and the
//! parameters of every part of the world (garment geometry, contact, the part's motion, camera,
//! gripper, plant).
//!
//! The defaults are the shoe's world (a foot, a shoe). Every struct is
//! `#[serde(default, deny_unknown_fields)]`, so a partial TOML is a world: the given values over
//! the defaults, an unknown key refused. A task package's world file is such a TOML
//! (`tasks/hat/world.toml`); a pose in it is `{ translation = [x, y, z], rotation = [i, j, k, w] }`.

use crate::error::{SimError, check_pos, check_prob, check_range};
use crate::garment::{ContactModel, GarmentGeometry};
use crate::geom::{Pose, pose, pose_is_finite, ypr};
use crate::part::PartConfig;
use crate::perception::PerceptionConfig;
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use rand::rngs::SmallRng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Where things are (world = robot base frame, metres).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    /// The foot frame (toe tip, x towards the toes, z up) when the user holds the foot out.
    pub part_rest: Pose,
    /// The shoe frame on its stand.
    pub garment_stand: Pose,
    /// The shoe frame when the user holds it out by their side (after picking it up, or a pull-off
    /// with the foot going away).
    pub user_hand: Pose,
}

impl Default for Scene {
    /// Foot toes at (0.42, 0.05, 0.22) pointing at the robot; stand at (0.32, -0.34, 0.10); the
    /// user's hand at (0.34, 0.32, 0.22); every shoe facing the robot (yaw pi).
    fn default() -> Self {
        Scene {
            part_rest: pose(Vector3::new(0.42, 0.05, 0.22), ypr(PI, 0.0, 0.0)),
            garment_stand: pose(Vector3::new(0.32, -0.34, 0.10), ypr(PI, 0.0, 0.0)),
            user_hand: pose(Vector3::new(0.34, 0.32, 0.22), ypr(PI, 0.0, 0.0)),
        }
    }
}

/// Ranges of random scenes (uniform), for the teacher and for randomised episodes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneRanges {
    /// Foot toe-tip position box: lower corner, metres.
    pub part_min: Vector3<f64>,
    /// Foot toe-tip position box: upper corner, metres.
    pub part_max: Vector3<f64>,
    /// Foot orientation: yaw about pi, pitch, roll half-ranges, radians.
    pub part_ypr: Vector3<f64>,
    /// Shoe stand position box: lower corner.
    pub stand_min: Vector3<f64>,
    /// Shoe stand position box: upper corner.
    pub stand_max: Vector3<f64>,
    /// Shoe stand yaw half-range about pi, radians.
    pub stand_yaw: f64,
    /// User's hand position box: lower corner.
    pub hand_min: Vector3<f64>,
    /// User's hand position box: upper corner.
    pub hand_max: Vector3<f64>,
    /// A fixed turn applied after the body part's yaw/pitch/roll, in its own frame (identity for
    /// the foot; a head whose frame has x up and z towards the robot: a half turn about
    /// (x + z)/sqrt 2, [0.7071068, 0, 0.7071068, 0]).
    pub part_tilt: UnitQuaternion<f64>,
    /// The same for the garment on its stand and in the user's hand.
    pub garment_tilt: UnitQuaternion<f64>,
}

impl Default for SceneRanges {
    /// Foot toes in [0.38, 0.46] x [-0.05, 0.15] x [0.18, 0.27] m, yaw +-0.3, pitch +-0.15,
    /// roll +-0.08 rad; stand in [0.28, 0.36] x [-0.40, -0.28] x [0.08, 0.14] m, yaw +-0.3 rad;
    /// hand in [0.30, 0.38] x [0.26, 0.36] x [0.18, 0.28] m.
    fn default() -> Self {
        SceneRanges {
            part_min: Vector3::new(0.38, -0.05, 0.18),
            part_max: Vector3::new(0.46, 0.15, 0.27),
            part_ypr: Vector3::new(0.3, 0.15, 0.08),
            stand_min: Vector3::new(0.28, -0.40, 0.08),
            stand_max: Vector3::new(0.36, -0.28, 0.14),
            stand_yaw: 0.3,
            hand_min: Vector3::new(0.30, 0.26, 0.18),
            hand_max: Vector3::new(0.38, 0.36, 0.28),
            part_tilt: UnitQuaternion::identity(),
            garment_tilt: UnitQuaternion::identity(),
        }
    }
}

fn uniform_box(rng: &mut SmallRng, lo: &Vector3<f64>, hi: &Vector3<f64>) -> Vector3<f64> {
    Vector3::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * rng.random::<f64>())
}

fn sym(rng: &mut SmallRng, half: f64) -> f64 {
    half * (2.0 * rng.random::<f64>() - 1.0)
}

impl SceneRanges {
    /// Draws a scene uniformly from the ranges.
    pub fn sample(&self, rng: &mut SmallRng) -> Scene {
        let fp = uniform_box(rng, &self.part_min, &self.part_max);
        let fq = ypr(
            PI + sym(rng, self.part_ypr.x),
            sym(rng, self.part_ypr.y),
            sym(rng, self.part_ypr.z),
        ) * self.part_tilt;
        let sp = uniform_box(rng, &self.stand_min, &self.stand_max);
        let sq = ypr(PI + sym(rng, self.stand_yaw), 0.0, 0.0) * self.garment_tilt;
        let hp = uniform_box(rng, &self.hand_min, &self.hand_max);
        let hq = ypr(PI + sym(rng, self.stand_yaw), 0.0, 0.0) * self.garment_tilt;
        Scene {
            part_rest: pose(fp, fq),
            garment_stand: pose(sp, sq),
            user_hand: pose(hp, hq),
        }
    }
}

/// A rotation read from a file is a unit quaternion `[i, j, k, w]` (nalgebra takes it as it is).
pub fn check_unit(field: &'static str, q: &UnitQuaternion<f64>) -> Result<(), SimError> {
    let n = q.quaternion().norm();
    if !(n.is_finite() && (n - 1.0).abs() < 1e-3) {
        return Err(SimError::InvalidConfig {
            field,
            value: n,
            reason: "a rotation must be a unit quaternion [i, j, k, w] (its norm is this value)",
        });
    }
    Ok(())
}

impl SceneRanges {
    /// Validates the ranges: finite boxes with min <= max, half-ranges in [0, pi], unit tilts.
    pub fn validate(&self) -> Result<(), SimError> {
        for (lo_f, hi_f, lo, hi) in [
            (
                "ranges.part_min",
                "ranges.part_max",
                &self.part_min,
                &self.part_max,
            ),
            (
                "ranges.stand_min",
                "ranges.stand_max",
                &self.stand_min,
                &self.stand_max,
            ),
            (
                "ranges.hand_min",
                "ranges.hand_max",
                &self.hand_min,
                &self.hand_max,
            ),
        ] {
            for i in 0..3 {
                check_range(lo_f, lo[i], -5.0, 5.0)?;
                check_range(hi_f, hi[i], lo[i], 5.0)?;
            }
        }
        for i in 0..3 {
            check_range("ranges.part_ypr", self.part_ypr[i], 0.0, PI)?;
        }
        check_range("ranges.stand_yaw", self.stand_yaw, 0.0, PI)?;
        check_unit("ranges.part_tilt", &self.part_tilt)?;
        check_unit("ranges.garment_tilt", &self.garment_tilt)?;
        Ok(())
    }

    /// Whether a scene's body part, stand and hand lie in these ranges' boxes (positions).
    pub fn contains(&self, scene: &Scene) -> Option<&'static str> {
        let inside = |p: &Vector3<f64>, lo: &Vector3<f64>, hi: &Vector3<f64>| {
            (0..3).all(|i| p[i] >= lo[i] - 1e-9 && p[i] <= hi[i] + 1e-9)
        };
        if !inside(
            &scene.part_rest.translation.vector,
            &self.part_min,
            &self.part_max,
        ) {
            return Some("scene.part_rest");
        }
        if !inside(
            &scene.garment_stand.translation.vector,
            &self.stand_min,
            &self.stand_max,
        ) {
            return Some("scene.garment_stand");
        }
        if !inside(
            &scene.user_hand.translation.vector,
            &self.hand_min,
            &self.hand_max,
        ) {
            return Some("scene.user_hand");
        }
        None
    }
}

/// Gripper and grasp parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GripperConfig {
    /// Time to close or open, seconds.
    pub move_time: f64,
    /// The grasp succeeds when the end-effector is within this distance of the grasp pose, metres.
    pub grasp_pos_tol: f64,
    /// ... and within this angle of it, radians.
    pub grasp_angle_tol: f64,
    /// ... and slower than this, m/s.
    pub grasp_max_speed: f64,
    /// Probability that an otherwise good grasp slips (natural failures).
    pub grasp_slip_prob: f64,
    /// Contact force above which the shoe slips in the gripper, N.
    pub slip_force: f64,
    /// Slipping for this long (accumulated) makes the gripper lose the shoe, seconds.
    pub slip_time: f64,
}

impl Default for GripperConfig {
    /// 0.2 s to close/open; grasp within 2 cm, 15 deg, below 0.05 m/s; 3 % natural slips; slips
    /// above 25 N, lost after 0.3 s of slipping.
    fn default() -> Self {
        GripperConfig {
            move_time: 0.2,
            grasp_pos_tol: 0.02,
            grasp_angle_tol: 15f64.to_radians(),
            grasp_max_speed: 0.05,
            grasp_slip_prob: 0.03,
            slip_force: 25.0,
            slip_time: 0.3,
        }
    }
}

impl GripperConfig {
    /// Validates the parameters.
    pub fn validate(&self) -> Result<(), SimError> {
        check_pos("gripper.move_time", self.move_time)?;
        check_pos("gripper.grasp_pos_tol", self.grasp_pos_tol)?;
        check_pos("gripper.grasp_angle_tol", self.grasp_angle_tol)?;
        check_pos("gripper.grasp_max_speed", self.grasp_max_speed)?;
        check_prob("gripper.grasp_slip_prob", self.grasp_slip_prob)?;
        check_pos("gripper.slip_force", self.slip_force)?;
        check_pos("gripper.slip_time", self.slip_time)?;
        Ok(())
    }
}

/// Everything about the world except the user and the faults.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// Simulation time step, seconds (1 ms: the 1 kHz control rate).
    pub dt: f64,
    /// Where things are.
    pub scene: Scene,
    /// Where things may be: the ranges random scenes are drawn from ([`WorldConfig::randomized`]).
    pub ranges: SceneRanges,
    /// Shoe geometry and grasp handle.
    pub garment: GarmentGeometry,
    /// Contact-force proxy and fit.
    pub contact: ContactModel,
    /// Foot motion.
    pub part: PartConfig,
    /// Camera.
    pub perception: PerceptionConfig,
    /// Gripper.
    pub gripper: GripperConfig,
    /// Time after which the user picks a fallen shoe up and holds it out, seconds.
    pub pick_up_delay: f64,
    /// How the simulated arm differs from the controller's model.
    pub plant: crate::plant::PlantConfig,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            dt: 1e-3,
            scene: Scene::default(),
            ranges: SceneRanges::default(),
            garment: GarmentGeometry::default(),
            contact: ContactModel::default(),
            part: PartConfig::default(),
            perception: PerceptionConfig::default(),
            gripper: GripperConfig::default(),
            pick_up_delay: 3.0,
            plant: crate::plant::PlantConfig::default(),
        }
    }
}

impl WorldConfig {
    /// The default configuration with a scene drawn from [`SceneRanges::default`] by `seed`.
    pub fn with_random_scene(seed: u64) -> WorldConfig {
        WorldConfig::default().randomized(seed)
    }

    /// This configuration with a scene drawn from its own [`WorldConfig::ranges`] by `seed`.
    pub fn randomized(&self, seed: u64) -> WorldConfig {
        use rand::SeedableRng;
        let mut rng = SmallRng::seed_from_u64(seed ^ 0x5ce9_e5ce_9e5c_e9e5);
        WorldConfig {
            scene: self.ranges.sample(&mut rng),
            ..*self
        }
    }

    /// Validates every part; the error names the field.
    pub fn validate(&self) -> Result<(), SimError> {
        check_range("dt", self.dt, 1e-5, 0.01)?;
        for (f, p) in [
            ("scene.part_rest", &self.scene.part_rest),
            ("scene.garment_stand", &self.scene.garment_stand),
            ("scene.user_hand", &self.scene.user_hand),
        ] {
            if !pose_is_finite(p) {
                return Err(SimError::InvalidConfig {
                    field: f,
                    value: f64::NAN,
                    reason: "must be finite",
                });
            }
            check_unit(f, &p.rotation)?;
        }
        self.ranges.validate()?;
        self.garment.validate()?;
        self.contact.validate()?;
        self.part.validate()?;
        self.perception.validate()?;
        self.gripper.validate()?;
        check_range("pick_up_delay", self.pick_up_delay, 0.0, 1e4)?;
        self.plant.validate()?;
        Ok(())
    }

    /// The shoe pose the user holds out in front of the foot after pulling it off with the foot
    /// staying close: the entry pose, 1.5 cm further out (close enough that
    /// grasping it there leaves the shoe at the foot, ready for insertion).
    pub fn garment_in_front_of(&self, part: &Pose) -> Pose {
        let e = self.garment.entry_garment_pose(part);
        e * nalgebra::Translation3::new(0.015, 0.0, 0.0)
    }
}
