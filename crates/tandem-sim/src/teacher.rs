//! A teacher that gives "kinesthetic" demonstrations of each motion primitive, the way a person
//! guiding the arm by hand would: a few demonstrations per primitive (3-6), each in a different
//! situation (foot pose, shoe stand pose), with human-like variability of the path (noisy via
//! points) and of the timing (duration jitter, uneven segment timing).
//!
//! A path goes through key points (start, via points, end) in the world frame; between consecutive
//! key points it is a quintic Hermite segment with zero acceleration at the key points and the
//! Catmull-Rom velocity `v_i = (p_{i+1} - p_{i-1}) / (t_{i+1} - t_{i-1})` at the interior ones (zero at
//! start and end), so the motion is C2, smooth as a minimum-jerk motion and does not stop at via
//! points. The orientation goes from the start to the end orientation by a geodesic (slerp) with a
//! minimum-jerk time scaling `s = 10 tau^3 - 15 tau^4 + 6 tau^5` (Flash & Hogan 1985), plus a small
//! smooth random deviation `exp(w sin^2(pi t / T))` that vanishes at both ends.
//!
//! Each demonstration is sampled at `demo_dt` (100 Hz) and carries the task frames {A, b} of the
//! robot base, the foot and the shoe at every step (see [`Demo::frames`]).

use crate::config::{Scene, SceneRanges};
use crate::error::{SimError, check_pos, check_range};
use crate::garment::GarmentGeometry;
use crate::geom::{FramePose, Pose};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Number of task frames in each demonstration step.
pub const N_FRAMES: usize = 3;

/// Names of the task frames, in the order of [`Demo::frames`].
pub const FRAME_NAMES: [&str; N_FRAMES] = ["robot", "part", "garment"];

/// The roles of the motion primitives the teacher demonstrates: a task package names its own
/// primitives and gives each one of these roles (the shoe's `grasp_shoe` is a `grasp`, a hat's
/// `grasp_hat` too); the role says what the teacher shows and what the executive expects of it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Primitive {
    /// From the home pose to the garment's grasp pose (on its stand), via a pre-grasp point above
    /// it (the shoe's `grasp_shoe`, the hat's `grasp_hat`).
    Grasp,
    /// From the grasp pose (stand or the user's hand) to the entry pose of the body part (in
    /// front of the foot, above the head).
    Approach,
    /// From the entry pose along the part's axis until the garment is on.
    Insert,
    /// After opening the gripper: off the garment along `GarmentGeometry::release_dir` (up off a
    /// shoe's heel loop, up off a hat's knob) and back.
    Release,
    /// From the released pose back home.
    Retreat,
}

impl Primitive {
    /// All primitives in task order.
    pub const ALL: [Primitive; 5] = [
        Primitive::Grasp,
        Primitive::Approach,
        Primitive::Insert,
        Primitive::Release,
        Primitive::Retreat,
    ];

    /// The role's name, as a task package's `[primitives]` table names it.
    pub fn name(self) -> &'static str {
        match self {
            Primitive::Grasp => "grasp",
            Primitive::Approach => "approach",
            Primitive::Insert => "insert",
            Primitive::Release => "release",
            Primitive::Retreat => "retreat",
        }
    }

    /// Parses [`Primitive::name`].
    pub fn from_name(s: &str) -> Option<Primitive> {
        Primitive::ALL.into_iter().find(|p| p.name() == s)
    }

    /// Nominal (medium-speed) duration of a demonstration, seconds.
    pub fn nominal_duration(self) -> f64 {
        match self {
            Primitive::Grasp => 3.0,
            Primitive::Approach => 4.5,
            Primitive::Insert => 2.5,
            Primitive::Release => 1.4,
            Primitive::Retreat => 2.5,
        }
    }
}

/// One demonstration: end-effector trajectory and task frames, sampled every `dt` seconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Demo {
    /// Which primitive.
    pub primitive: Primitive,
    /// Sample period, seconds.
    pub dt: f64,
    /// Sample times, seconds from the start (t[0] = 0).
    pub t: Vec<f64>,
    /// End-effector position, world frame, metres.
    pub pos: Vec<Vector3<f64>>,
    /// End-effector linear velocity, m/s.
    pub vel: Vec<Vector3<f64>>,
    /// End-effector orientation (sign-continuous along the demonstration).
    pub quat: Vec<UnitQuaternion<f64>>,
    /// Task frames at each step, in the order of [`FRAME_NAMES`]: the robot base (identity), the
    /// foot (toe-tip frame, see [`crate::shoe`]), and the shoe *where it was when the primitive
    /// started* (for grasp_shoe the shoe on its stand; afterwards the held shoe's initial pose,
    /// i.e. a start frame). The frames are constant during one demonstration (the teacher
    /// demonstrates with a still foot) but stored per step, as the models expect.
    pub frames: Vec<[FramePose; N_FRAMES]>,
    /// The scene the demonstration was given in.
    pub scene: Scene,
}

impl Demo {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Duration, seconds.
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }
}

/// Parameters of the teacher's variability.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TeacherConfig {
    /// Sample period of the demonstrations, seconds.
    pub demo_dt: f64,
    /// Relative duration jitter: durations are nominal * (1 + U(-j, j)).
    pub duration_jitter: f64,
    /// Relative jitter of each segment's share of the duration.
    pub segment_jitter: f64,
    /// Std of via-point noise per axis, metres.
    pub via_noise: f64,
    /// Std of start-point noise per axis (where the hand starts), metres.
    pub start_noise: f64,
    /// Std of end-point noise per axis at contact poses (grasp, entry, fit), metres.
    pub end_noise: f64,
    /// Std of the orientation deviation per axis, radians.
    pub orientation_noise: f64,
    /// The ranges the scenes are drawn from.
    pub ranges: SceneRanges,
}

impl Default for TeacherConfig {
    /// 100 Hz, +-15 % durations, +-20 % segment shares, via points 1.2 cm, start 1.5 cm, contact
    /// poses 1.5 mm, orientation 0.04 rad; default scene ranges.
    fn default() -> Self {
        TeacherConfig {
            demo_dt: 0.01,
            duration_jitter: 0.15,
            segment_jitter: 0.2,
            via_noise: 0.012,
            start_noise: 0.015,
            end_noise: 0.0015,
            orientation_noise: 0.04,
            ranges: SceneRanges::default(),
        }
    }
}

impl TeacherConfig {
    /// Validates the parameters.
    pub fn validate(&self) -> Result<(), SimError> {
        check_range("teacher.demo_dt", self.demo_dt, 1e-4, 0.1)?;
        check_range("teacher.duration_jitter", self.duration_jitter, 0.0, 0.5)?;
        check_range("teacher.segment_jitter", self.segment_jitter, 0.0, 0.5)?;
        check_range("teacher.via_noise", self.via_noise, 0.0, 0.05)?;
        check_range("teacher.start_noise", self.start_noise, 0.0, 0.05)?;
        check_range("teacher.end_noise", self.end_noise, 0.0, 0.01)?;
        check_range(
            "teacher.orientation_noise",
            self.orientation_noise,
            0.0,
            0.3,
        )?;
        Ok(())
    }
}

/// The demonstrating teacher.
#[derive(Clone, Debug)]
pub struct Teacher {
    cfg: TeacherConfig,
    garment: GarmentGeometry,
    home: Pose,
}

fn randn3(rng: &mut SmallRng, s: f64) -> Vector3<f64> {
    Vector3::new(
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
        rng.sample(StandardNormal),
    ) * s
}

/// Key points of one demonstration before sampling.
struct Keys {
    points: Vec<Vector3<f64>>,
    q0: UnitQuaternion<f64>,
    q1: UnitQuaternion<f64>,
    /// Fraction of the duration by which the orientation reaches q1.
    orient_frac: f64,
    garment_frame: Pose,
}

/// Quintic Hermite basis (zero end accelerations) and its derivative at tau in [0, 1].
fn hermite5(tau: f64) -> ([f64; 4], [f64; 4]) {
    let t2 = tau * tau;
    let t3 = t2 * tau;
    let t4 = t3 * tau;
    let t5 = t4 * tau;
    (
        [
            1.0 - 10.0 * t3 + 15.0 * t4 - 6.0 * t5,
            tau - 6.0 * t3 + 8.0 * t4 - 3.0 * t5,
            10.0 * t3 - 15.0 * t4 + 6.0 * t5,
            -4.0 * t3 + 7.0 * t4 - 3.0 * t5,
        ],
        [
            -30.0 * t2 + 60.0 * t3 - 30.0 * t4,
            1.0 - 18.0 * t2 + 32.0 * t3 - 15.0 * t4,
            30.0 * t2 - 60.0 * t3 + 30.0 * t4,
            -12.0 * t2 + 28.0 * t3 - 15.0 * t4,
        ],
    )
}

/// Minimum-jerk time scaling s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1] (clamped).
pub fn min_jerk(tau: f64) -> f64 {
    let x = tau.clamp(0.0, 1.0);
    x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
}

impl Teacher {
    /// A teacher for a shoe of geometry `shoe`, with the robot's home end-effector pose `home`
    /// (where grasp_shoe starts and retreat ends).
    pub fn new(
        cfg: TeacherConfig,
        garment: GarmentGeometry,
        home: Pose,
    ) -> Result<Teacher, SimError> {
        cfg.validate()?;
        garment.validate()?;
        if !crate::geom::pose_is_finite(&home) {
            return Err(SimError::Teacher("home pose is not finite".into()));
        }
        Ok(Teacher { cfg, garment, home })
    }

    /// The teacher's configuration.
    pub fn config(&self) -> &TeacherConfig {
        &self.cfg
    }

    fn keys(&self, prim: Primitive, scene: &Scene, rng: &mut SmallRng) -> Keys {
        let c = &self.cfg;
        let g = &self.garment;
        let part = scene.part_rest;
        let entry = g.ee_for_garment(&g.entry_garment_pose(&part));
        let fitted_garment = part * Translation3::new(0.005, 0.0, 0.0);
        let fitted = g.ee_for_garment(&fitted_garment);
        let up = Vector3::z();
        let x_f = part.rotation * Vector3::x();
        let z_s = part.rotation * g.release_dir.normalize();
        let lateral = |rng: &mut SmallRng, s: f64| {
            let n = randn3(rng, s);
            n - x_f * n.dot(&x_f)
        };
        let release_end = |rng: &mut SmallRng| {
            fitted.translation.vector + z_s * 0.08 + x_f * 0.08 + randn3(rng, 0.005)
        };
        let qn = |rng: &mut SmallRng, q: &UnitQuaternion<f64>, s: f64| {
            q * UnitQuaternion::from_scaled_axis(randn3(rng, s))
        };
        match prim {
            Primitive::Grasp => {
                let grasp = g.ee_for_garment(&scene.garment_stand);
                let gp = grasp.translation.vector;
                Keys {
                    points: vec![
                        self.home.translation.vector + randn3(rng, c.start_noise),
                        gp + up * 0.10 + randn3(rng, c.via_noise),
                        gp + randn3(rng, c.end_noise),
                    ],
                    q0: qn(rng, &self.home.rotation, 0.03),
                    q1: qn(rng, &grasp.rotation, 0.01),
                    orient_frac: 0.75,
                    garment_frame: scene.garment_stand,
                }
            }
            Primitive::Approach => {
                let from_hand = rng.random::<f64>() < 0.3;
                let garment0 = if from_hand {
                    scene.user_hand
                } else {
                    scene.garment_stand
                };
                let s = g.ee_for_garment(&garment0);
                let sp = s.translation.vector;
                let ep = entry.translation.vector;
                Keys {
                    points: vec![
                        sp + randn3(rng, c.end_noise),
                        sp + up * 0.10 + randn3(rng, c.via_noise),
                        ep + x_f * 0.08 + up * 0.03 + randn3(rng, c.via_noise),
                        ep + lateral(rng, c.end_noise),
                    ],
                    q0: s.rotation,
                    q1: qn(rng, &entry.rotation, 0.01),
                    orient_frac: 0.8,
                    garment_frame: garment0,
                }
            }
            Primitive::Insert => {
                let a = entry.translation.vector + lateral(rng, c.end_noise);
                let b = fitted.translation.vector + lateral(rng, 0.5 * c.end_noise);
                Keys {
                    points: vec![a, (a + b) * 0.5 + lateral(rng, c.end_noise), b],
                    q0: entry.rotation,
                    q1: qn(rng, &fitted.rotation, 0.005),
                    orient_frac: 1.0,
                    garment_frame: g.entry_garment_pose(&part),
                }
            }
            Primitive::Release => {
                let a = fitted.translation.vector;
                Keys {
                    points: vec![
                        a,
                        a + z_s * 0.05 + randn3(rng, 0.3 * c.via_noise),
                        release_end(rng),
                    ],
                    q0: fitted.rotation,
                    q1: qn(rng, &fitted.rotation, 0.01),
                    orient_frac: 1.0,
                    garment_frame: fitted_garment,
                }
            }
            Primitive::Retreat => {
                let a = release_end(rng);
                let h = self.home.translation.vector + randn3(rng, c.start_noise);
                Keys {
                    points: vec![a, (a + h) * 0.5 + up * 0.05 + randn3(rng, c.via_noise), h],
                    q0: fitted.rotation,
                    q1: qn(rng, &self.home.rotation, 0.03),
                    orient_frac: 1.0,
                    garment_frame: fitted_garment,
                }
            }
        }
    }

    /// One demonstration of `prim` in `scene`, with variability drawn from `rng`.
    pub fn demonstrate(
        &self,
        prim: Primitive,
        scene: &Scene,
        rng: &mut SmallRng,
    ) -> Result<Demo, SimError> {
        let c = &self.cfg;
        let k = self.keys(prim, scene, rng);
        let dt = c.demo_dt;
        let jit = 1.0 + c.duration_jitter * (2.0 * rng.random::<f64>() - 1.0);
        let n = ((prim.nominal_duration() * jit / dt).round() as usize).max(2) + 1;
        let total = (n - 1) as f64 * dt;
        // Knot times: segment shares proportional to chord length (plus a floor), jittered.
        let m = k.points.len() - 1;
        let mut share: Vec<f64> = (0..m)
            .map(|i| {
                let len = (k.points[i + 1] - k.points[i]).norm() + 0.06;
                len * (1.0 + c.segment_jitter * (2.0 * rng.random::<f64>() - 1.0))
            })
            .collect();
        let sum: f64 = share.iter().sum();
        for s in &mut share {
            *s *= total / sum;
        }
        let mut knots = vec![0.0; m + 1];
        for i in 0..m {
            knots[i + 1] = knots[i] + share[i];
        }
        knots[m] = total;
        let mut kv = vec![Vector3::zeros(); m + 1];
        for i in 1..m {
            kv[i] = (k.points[i + 1] - k.points[i - 1]) / (knots[i + 1] - knots[i - 1]);
        }
        // Near contact the teacher keeps the shoe aligned with the foot: a quarter of the deviation.
        let careful = matches!(prim, Primitive::Insert | Primitive::Release);
        let w = randn3(rng, c.orientation_noise * if careful { 0.25 } else { 1.0 });
        let mut demo = Demo {
            primitive: prim,
            dt,
            t: Vec::with_capacity(n),
            pos: Vec::with_capacity(n),
            vel: Vec::with_capacity(n),
            quat: Vec::with_capacity(n),
            frames: Vec::with_capacity(n),
            scene: *scene,
        };
        let frames = [
            FramePose::from_pose(&Pose::identity()),
            FramePose::from_pose(&scene.part_rest),
            FramePose::from_pose(&k.garment_frame),
        ];
        let mut seg = 0;
        let mut prev_q: Option<UnitQuaternion<f64>> = None;
        for j in 0..n {
            let t = j as f64 * dt;
            while seg + 1 < m && t > knots[seg + 1] {
                seg += 1;
            }
            let h = knots[seg + 1] - knots[seg];
            let tau = ((t - knots[seg]) / h).clamp(0.0, 1.0);
            let (b, db) = hermite5(tau);
            let (p0, p1, v0, v1) = (k.points[seg], k.points[seg + 1], kv[seg], kv[seg + 1]);
            let p = p0 * b[0] + v0 * (h * b[1]) + p1 * b[2] + v1 * (h * b[3]);
            let v = (p0 * db[0] + p1 * db[2]) / h + v0 * db[1] + v1 * db[3];
            let s = min_jerk(t / (k.orient_frac * total));
            let bump = (std::f64::consts::PI * t / total).sin().powi(2);
            let mut q = k.q0.slerp(&k.q1, s) * UnitQuaternion::from_scaled_axis(w * bump);
            if let Some(pq) = prev_q
                && pq.coords.dot(&q.coords) < 0.0
            {
                q = UnitQuaternion::new_unchecked(-q.into_inner());
            }
            prev_q = Some(q);
            if !(p.iter().chain(v.iter()).all(|x| x.is_finite())
                && q.coords.iter().all(|x| x.is_finite()))
            {
                return Err(SimError::Teacher(format!(
                    "non-finite sample at step {j} of {}",
                    prim.name()
                )));
            }
            demo.t.push(t);
            demo.pos.push(p);
            demo.vel.push(v);
            demo.quat.push(q);
            demo.frames.push(frames);
        }
        Ok(demo)
    }

    /// `n` demonstrations of `prim`, each in its own random scene, reproducible from `seed`.
    pub fn demos(&self, prim: Primitive, n: usize, seed: u64) -> Result<Vec<Demo>, SimError> {
        check_pos("teacher: number of demonstrations", n as f64)?;
        let mut rng =
            SmallRng::seed_from_u64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ prim as u64);
        (0..n)
            .map(|_| {
                let scene = self.cfg.ranges.sample(&mut rng);
                self.demonstrate(prim, &scene, &mut rng)
            })
            .collect()
    }

    /// `n` demonstrations of every primitive, in task order.
    pub fn all_demos(&self, n: usize, seed: u64) -> Result<Vec<(Primitive, Vec<Demo>)>, SimError> {
        Primitive::ALL
            .into_iter()
            .map(|p| Ok((p, self.demos(p, n, seed)?)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_basis_end_conditions() {
        let (b0, d0) = hermite5(0.0);
        let (b1, d1) = hermite5(1.0);
        assert_eq!(b0, [1.0, 0.0, 0.0, 0.0]);
        assert!(
            (b1[2] - 1.0).abs() < 1e-12
                && b1[0].abs() < 1e-12
                && b1[1].abs() < 1e-12
                && b1[3].abs() < 1e-12
        );
        assert!((d0[1] - 1.0).abs() < 1e-12 && (d1[3] - 1.0).abs() < 1e-12);
        assert!(d0[0].abs() < 1e-12 && d1[2].abs() < 1e-12);
        assert_eq!(min_jerk(0.0), 0.0);
        assert!((min_jerk(1.0) - 1.0).abs() < 1e-12);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn velocity_is_the_derivative_of_position() {
        let t = Teacher::new(
            TeacherConfig::default(),
            GarmentGeometry::default(),
            crate::world::home_pose(),
        )
        .unwrap();
        for p in Primitive::ALL {
            let d = &t.demos(p, 2, 7).unwrap()[0];
            for j in 1..d.len() - 1 {
                let fd = (d.pos[j + 1] - d.pos[j - 1]) / (2.0 * d.dt);
                assert!(
                    (fd - d.vel[j]).norm() < 0.01,
                    "{} step {j}: {fd} vs {}",
                    p.name(),
                    d.vel[j]
                );
            }
            assert!(d.vel[0].norm() < 1e-9 && d.vel[d.len() - 1].norm() < 1e-9);
        }
    }
}
