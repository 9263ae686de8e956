//! The garment: its geometry (where the gripper holds it, where its opening is, its centre of
//! mass, the way the open gripper leaves it) and the kinematic insertion model with its
//! contact-force proxy. A garment is slid onto a body part along the part's x axis: a shoe onto
//! the foot (the defaults), a hat onto a head (a task package's world file, `tasks/hat/world.toml`).
//!
//! Frames. The **part frame** has its origin at the body part's tip, x along the part towards the
//! tip (the foot: at the tip of the toes, x from heel to toes, z up from the sole; the head: on the
//! crown, x up from chin to crown). The **garment frame** has its origin at the garment's closed
//! inner end, x from its opening towards that end (the shoe: the inner toe end, z up from the sole;
//! the hat: the inside of its crown); a garment fully on has its frame equal to the part frame. The
//! opening (a shoe's heel opening, a hat's rim) is at `-length` along the garment's x.
//!
//! Insertion geometry: with `rel = part^-1 * garment`, the axial offset `s = rel.x` (metres;
//! `s = length` when the opening is at the tip, 0 when on), the lateral offset
//! `|(rel.y, rel.z)|` and the angle of `rel.rotation`. The insertion depth is
//! `clamp(1 - s / length, 0, 1)`. The part's cross-section is a disc of radius `r_f`
//! (`part_radius`) all along its axis behind the tip (an infinite cylinder: for the foot, a leg),
//! the garment's opening a ring of radius `r_s = r_f + tol_pos`. The garment slides on freely when
//! it is aligned (the part inside the ring) and pushed along the part's axis; otherwise the ring's
//! wall cuts into the part by `pen_mis = max(0, r_f - |e - r_s|)`, with the effective offset
//! `e = lateral + lever * max(0, angle - tol_angle)` (zero up to `e = tol_pos`, largest when the
//! wall crosses the part's axis, zero again once the garment is off the part, at
//! `e = tol_pos + 2 r_f`). Pushing beyond the full fit (or against a blocked closed end, a shoe's
//! toe box) penetrates axially by `pen_ax = max(0, s_block - s)` while the part's axis is inside
//! the opening (`e < r_s`); a misaligned rim that has only just passed the tip (by less than
//! `pen_mis`) meets the tip head-on instead, with the axial penetration `length - s` (the penalty
//! contact takes the smaller penetration, so the force grows from zero).
//!
//! Contact ([`ContactModel::wrench`]): a compliant contact, penalty-based as in most robot
//! simulators (a Hunt–Crossley-like spring-damper that stiffens as soft tissue compresses onto
//! bone): each penetration `p` gives a normal force `k p (1 + p / p_stiff) + c min(1, p / p_stiff) p'`
//! (never pulling), along the part's axis for `pen_ax` and across it (towards or away from the
//! axis) for `pen_mis`; a Coulomb friction `slide_friction + mu |f_n|`, smoothed by
//! `tanh(v / v_slip)`, opposes the garment's axial sliding. The force acts on the garment (so on
//! the gripper and the arm, as `J^T f` at the opening) and, opposite, on the part, which yields
//! with the stiffness of what holds it ([`crate::part`]). There is no saturation: a misaligned push
//! can exceed any bound.

use crate::error::{SimError, check_pos, check_range};
use crate::geom::{Pose, angle_between, pose};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Shoe geometry and the grasp handle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GarmentGeometry {
    /// Inner length of the shoe (and of the foot), metres.
    pub length: f64,
    /// The end-effector pose in the shoe frame when the gripper holds the shoe by its heel loop.
    pub handle: Pose,
    /// Axial clearance between the heel opening and the toes at the entry pose, metres.
    pub entry_clearance: f64,
    /// The garment's centre of mass in its own frame, metres (its payload on the gripper).
    pub com: Vector3<f64>,
    /// The direction, in the body part's frame, the open gripper leaves the fitted garment by
    /// (the teacher's release): up off a shoe's heel loop (z), up off a hat's knob (x).
    pub release_dir: Vector3<f64>,
}

impl Default for GarmentGeometry {
    /// A 25 cm shoe held by a loop on the heel counter, 21 cm behind the toe end and 10 cm above the
    /// sole; the handle's orientation is chosen so that a shoe facing the robot (shoe x = -world x,
    /// yaw pi) is held with the end-effector orientation of the Panda's ready pose (gripper pointing
    /// down), which keeps the wrist far from its limits; entry clearance 2 cm.
    fn default() -> Self {
        let length = 0.25;
        let home = crate::world::home_pose().rotation;
        let facing = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        GarmentGeometry {
            length,
            handle: pose(
                Vector3::new(-0.85 * length, 0.0, 0.10),
                facing.inverse() * home,
            ),
            entry_clearance: 0.02,
            com: Vector3::new(-0.12, 0.0, 0.04),
            release_dir: Vector3::z(),
        }
    }
}

impl GarmentGeometry {
    /// The shoe's nominal centre of mass in the tool frame, metres: 12 cm from the toe end
    /// towards the heel, 4 cm above the sole, seen from the handle.
    pub fn com_in_tool(&self) -> Vector3<f64> {
        self.handle
            .inverse_transform_point(&nalgebra::Point3::from(self.com))
            .coords
    }

    /// Validates the geometry.
    pub fn validate(&self) -> Result<(), SimError> {
        check_pos("garment.length", self.length)?;
        check_pos("garment.entry_clearance", self.entry_clearance)?;
        if !crate::geom::pose_is_finite(&self.handle) {
            return Err(SimError::InvalidConfig {
                field: "garment.handle",
                value: f64::NAN,
                reason: "must be finite",
            });
        }
        crate::config::check_unit("garment.handle", &self.handle.rotation)?;
        for i in 0..3 {
            check_range("garment.com", self.com[i], -1.0, 1.0)?;
        }
        let n = self.release_dir.norm();
        if !(n.is_finite() && n > 0.1) {
            return Err(SimError::InvalidConfig {
                field: "garment.release_dir",
                value: n,
                reason: "must be a finite direction (norm > 0.1)",
            });
        }
        Ok(())
    }

    /// The end-effector pose that holds a shoe at `shoe` (the grasp pose): `shoe * handle`.
    pub fn ee_for_garment(&self, garment: &Pose) -> Pose {
        garment * self.handle
    }

    /// The pose of a shoe held by an end-effector at `ee`: `ee * handle^-1`.
    pub fn garment_for_ee(&self, ee: &Pose) -> Pose {
        ee * self.handle.inverse()
    }

    /// The shoe pose in front of the foot, aligned with it, heel opening `entry_clearance` before the
    /// toes (the pose `approach_foot` ends in and `insert_foot` starts from).
    pub fn entry_garment_pose(&self, part: &Pose) -> Pose {
        part * Translation3::new(self.length + self.entry_clearance, 0.0, 0.0)
    }

    /// The shoe pose when fully fitted (equal to the foot frame).
    pub fn fitted_garment_pose(&self, part: &Pose) -> Pose {
        *part
    }

    /// Centre of the heel opening of a shoe at `shoe`, world coordinates.
    pub fn heel_opening(&self, garment: &Pose) -> Vector3<f64> {
        garment
            .transform_point(&nalgebra::Point3::new(-self.length, 0.0, 0.0))
            .coords
    }

    /// The relative geometry of a shoe at `shoe` and a foot at `foot` (see the module doc).
    pub fn insertion(&self, garment: &Pose, part: &Pose) -> Insertion {
        let rel = part.inverse() * garment;
        let t = rel.translation.vector;
        Insertion {
            depth: (1.0 - t.x / self.length).clamp(0.0, 1.0),
            axial: t.x,
            lateral: (t.y * t.y + t.z * t.z).sqrt(),
            angle: angle_between(&rel.rotation, &UnitQuaternion::identity()),
        }
    }
}

/// Where the shoe is relative to the foot (see the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Insertion {
    /// Insertion depth, 0 (opening at the toes or further) to 1 (fully on).
    pub depth: f64,
    /// Axial offset s of the shoe's toe end ahead of the toes along the foot axis, metres
    /// (`length` at the entrance, 0 fitted, negative when pushed beyond the fit).
    pub axial: f64,
    /// Lateral offset from the foot axis, metres.
    pub lateral: f64,
    /// Orientation error between shoe and foot, radians.
    pub angle: f64,
}

/// The shoe–foot contact of one tick ([`ContactModel::wrench`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// Force of the foot on the shoe, world frame, newtons (the foot feels the opposite).
    pub force: Vector3<f64>,
    /// Moment of the foot on the shoe about [`Contact::point`], world frame, N m.
    pub moment: Vector3<f64>,
    /// Where it acts: the heel opening, world frame, metres.
    pub point: Vector3<f64>,
    /// Whether shoe and foot overlap (the state below is meaningful).
    pub engaged: bool,
    /// Axial offset s, metres.
    pub axial: f64,
    /// Axial penetration, metres.
    pub pen_axial: f64,
    /// Penetration of the misaligned wall, metres.
    pub pen_mis: f64,
}

impl Contact {
    /// The magnitude of the contact force, newtons (the safety bound's quantity).
    pub fn magnitude(&self) -> f64 {
        self.force.norm()
    }
}

/// Parameters of the compliant shoe–foot contact and of the fit (see the module doc for the formula).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactModel {
    /// Contact stiffness k_contact at small penetrations, N/m.
    pub k_contact: f64,
    /// Penetration at which the stiffness has doubled (tissue compressed onto bone), metres.
    pub stiffening_depth: f64,
    /// Contact damping while penetrating, N s/m.
    pub damping: f64,
    /// Coulomb friction coefficient of the shoe's lining on the foot.
    pub mu: f64,
    /// Sliding speed over which the friction reaches its full value (tanh smoothing), m/s.
    pub slip_speed: f64,
    /// Lateral alignment tolerance tol_pos, metres.
    pub tol_pos: f64,
    /// Angular alignment tolerance tol_angle, radians.
    pub tol_angle: f64,
    /// Lever arm turning an angular misalignment into a penetration, metres per radian.
    pub lever: f64,
    /// Radius r_f of the foot's (round) cross-section, metres.
    pub part_radius: f64,
    /// Sliding friction of the shoe along the foot without any normal load (0 < depth < 1), N.
    pub slide_friction: f64,
    /// Depth at or above which an aligned shoe counts as fitted.
    pub fit_depth: f64,
    /// Depth at or above which a released shoe stays on the foot (below it, it falls off).
    pub stay_depth: f64,
}

impl Default for ContactModel {
    /// k = 600 N/m doubling at 1.5 cm, damping 20 N s/m, mu 0.3 (smoothed over 1 cm/s),
    /// tolerances 1.2 cm and 0.2 rad (11.5 deg), lever 8 cm/rad, foot radius 4 cm, friction 1 N
    /// unloaded, fitted at depth 0.9 (heel within 2.5 cm of home: the user's own push finishes
    /// it), a released shoe stays on from depth 0.3.
    fn default() -> Self {
        ContactModel {
            k_contact: 600.0,
            stiffening_depth: 0.015,
            damping: 20.0,
            mu: 0.3,
            slip_speed: 0.01,
            tol_pos: 0.012,
            tol_angle: 0.2,
            lever: 0.08,
            part_radius: 0.04,
            slide_friction: 1.0,
            fit_depth: 0.9,
            stay_depth: 0.3,
        }
    }
}

impl ContactModel {
    /// Validates the parameters.
    pub fn validate(&self) -> Result<(), SimError> {
        check_pos("contact.k_contact", self.k_contact)?;
        check_pos("contact.stiffening_depth", self.stiffening_depth)?;
        crate::error::check_range("contact.damping", self.damping, 0.0, 1e4)?;
        crate::error::check_range("contact.mu", self.mu, 0.0, 2.0)?;
        check_pos("contact.slip_speed", self.slip_speed)?;
        check_pos("contact.tol_pos", self.tol_pos)?;
        check_pos("contact.tol_angle", self.tol_angle)?;
        crate::error::check_range("contact.lever", self.lever, 0.0, 10.0)?;
        check_pos("contact.part_radius", self.part_radius)?;
        crate::error::check_range("contact.slide_friction", self.slide_friction, 0.0, 1e3)?;
        crate::error::check_range("contact.fit_depth", self.fit_depth, 0.0, 1.0)?;
        crate::error::check_range("contact.stay_depth", self.stay_depth, 0.0, 1.0)?;
        Ok(())
    }

    /// Normal force (N, >= 0) of a penetration `pen` (m) growing at `rate` (m/s): the stiffening
    /// spring-damper of the module doc.
    pub fn normal_force(&self, pen: f64, rate: f64) -> f64 {
        if pen <= 0.0 {
            return 0.0;
        }
        let spring = self.k_contact * pen * (1.0 + pen / self.stiffening_depth);
        // Hunt–Crossley-like damping: it vanishes with the penetration (no jump at the onset of
        // contact) and counts penetration rates up to 0.3 m/s (faster ones are the penalty
        // contact switching its normal, not a motion of the bodies).
        let scale = (pen / self.stiffening_depth).min(1.0);
        (spring + self.damping * scale * rate.clamp(-0.3, 0.3)).max(0.0)
    }

    /// The penetrations of the insertion geometry `ins` of a shoe of `length`: `(axial,
    /// misalignment, effective offset e)` in metres; `block_axial` is the axial offset below which
    /// the toe box is blocked (0 for the full fit; larger for a shoe caught part-way).
    pub fn penetrations(&self, ins: &Insertion, length: f64, block_axial: f64) -> (f64, f64, f64) {
        if ins.axial >= length {
            return (0.0, 0.0, f64::INFINITY);
        }
        let e = ins.lateral + self.lever * (ins.angle - self.tol_angle).max(0.0);
        if e >= self.capture_radius() {
            return (0.0, 0.0, e);
        }
        let r_s = self.part_radius + self.tol_pos;
        // The toe box holds the toes only while the foot's axis is inside the opening; a shoe
        // beside the foot does not push along it (faded in over the last centimetre, so that the
        // force has no jump when the foot's axis enters the opening).
        let inside = ((r_s - e) / 0.01).clamp(0.0, 1.0);
        let pen_axial = inside * (block_axial - ins.axial).max(0.0);
        let pen_mis = (self.part_radius - (e - r_s).abs()).max(0.0);
        // A rim that has just passed the toe tip has gone into the toes by no more than its
        // overlap along the axis: there the contact is the toes pushing the rim back out (the
        // penalty contact takes the smaller penetration), so the force grows from zero.
        // The change from the wall to the rim is blended over 5 mm of penetration difference, so
        // that the force has no jump where the two meet.
        let front = length - ins.axial;
        if pen_mis > front {
            let b = ((pen_mis - front) / 0.005).min(1.0);
            (pen_axial.max(b * front), (1.0 - b) * pen_mis, e)
        } else {
            (pen_axial, pen_mis, e)
        }
    }

    /// The contact between a shoe at `shoe` and a foot at `foot` (see the module doc), given the
    /// previous tick's penetrations `prev` (for the damping and the sliding speed) and the tick
    /// `dt`. The force is the one the foot exerts on the shoe, world frame; the foot feels its
    /// opposite.
    pub fn wrench(
        &self,
        geom: &GarmentGeometry,
        garment: &Pose,
        part: &Pose,
        block_axial: f64,
        prev: &Contact,
        dt: f64,
    ) -> Contact {
        let ins = geom.insertion(garment, part);
        let (pen_axial, pen_mis, e) = self.penetrations(&ins, geom.length, block_axial);
        let axial_speed = if prev.engaged {
            (ins.axial - prev.axial) / dt
        } else {
            0.0
        };
        let rate = |p: f64, p0: f64| {
            if prev.engaged && p0 > 0.0 {
                (p - p0) / dt
            } else {
                0.0
            }
        };
        let x_part = part.rotation * Vector3::x();
        let rel = part.inverse() * garment;
        let lat = Vector3::new(0.0, rel.translation.vector.y, rel.translation.vector.z);
        // Direction across the axis, in the foot frame: the lateral offset, or the way the shoe's
        // axis tilts when it is centred but turned.
        let across = if lat.norm() > 1e-6 {
            lat / lat.norm()
        } else {
            let tilt = rel.rotation * Vector3::x();
            let t = Vector3::new(0.0, tilt.y, tilt.z);
            if t.norm() > 1e-9 {
                t / t.norm()
            } else {
                Vector3::y()
            }
        };
        let f_ax = self.normal_force(pen_axial, rate(pen_axial, prev.pen_axial));
        let f_mis = self.normal_force(pen_mis, rate(pen_mis, prev.pen_mis));
        // Below r_s the wall pushes the shoe back towards the foot axis; beyond it, off the foot.
        let r_s = self.part_radius + self.tol_pos;
        let side = if e < r_s { -1.0 } else { 1.0 };
        // The part of the wall's penetration due to the shoe being turned against the foot acts as
        // a moment that turns it back into line (lever x force about the axis of the residual
        // rotation); the part due to the lateral offset, as a force across the axis.
        let turned = self.lever * (ins.angle - self.tol_angle).max(0.0);
        let w_ang = if e > 0.0 && side < 0.0 {
            (turned / e).min(1.0)
        } else {
            0.0
        };
        let back = (part.rotation * garment.rotation.inverse()).scaled_axis();
        let moment = if back.norm() > 1e-9 {
            back / back.norm() * (self.lever * w_ang * f_mis)
        } else {
            Vector3::zeros()
        };
        let mut f = x_part * f_ax + part.rotation * (across * (side * f_mis * (1.0 - w_ang)));
        let overlapping =
            f_ax + f_mis > 0.0 || (ins.depth > 0.0 && e < self.part_radius + self.tol_pos);
        if overlapping {
            // Friction opposes the shoe's axial sliding relative to the foot.
            let fr = (self.slide_friction + self.mu * (f_ax + f_mis))
                * (axial_speed / self.slip_speed).tanh();
            f -= x_part * fr;
        }
        Contact {
            force: f,
            moment,
            point: geom.heel_opening(garment),
            engaged: overlapping || pen_axial > 0.0,
            axial: ins.axial,
            pen_axial,
            pen_mis,
        }
    }

    /// Effective lateral offset beyond which shoe and foot do not touch (the shoe is off the foot):
    /// `tol_pos + 2 foot_radius`, metres.
    pub fn capture_radius(&self) -> f64 {
        self.tol_pos + 2.0 * self.part_radius
    }

    /// Whether the geometry counts as a fitted shoe: deep enough and aligned within twice the
    /// tolerances.
    pub fn is_fitted(&self, ins: &Insertion) -> bool {
        ins.depth >= self.fit_depth
            && ins.lateral <= 2.0 * self.tol_pos
            && ins.angle <= 2.0 * self.tol_angle
    }
}

/// Where the shoe is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GarmentPlace {
    /// On its stand, waiting to be picked up.
    OnStand,
    /// Held out by the user's hand (after a pull-off, or after picking it up from the floor).
    HeldByUser,
    /// In the gripper: moves rigidly with the end-effector.
    InGripper,
    /// On the foot (partly or fully): moves rigidly with the foot.
    OnPart,
    /// Fell to the floor; the user picks it up and holds it out after a while.
    Fallen,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::ypr;

    fn part() -> Pose {
        pose(
            Vector3::new(0.45, 0.05, 0.22),
            ypr(std::f64::consts::PI + 0.2, 0.1, 0.0),
        )
    }

    #[test]
    fn entry_and_fitted_depths() {
        let g = GarmentGeometry::default();
        let f = part();
        let e = g.insertion(&g.entry_garment_pose(&f), &f);
        assert_eq!(e.depth, 0.0);
        assert!((e.axial - (g.length + g.entry_clearance)).abs() < 1e-12);
        assert!(e.lateral < 1e-12 && e.angle < 1e-7);
        let fit = g.insertion(&g.fitted_garment_pose(&f), &f);
        assert!((fit.depth - 1.0).abs() < 1e-12);
        let c = ContactModel::default();
        assert!(c.is_fitted(&fit));
        let none = Contact::default();
        let w = |s: &Pose| c.wrench(&g, s, &f, 0.0, &none, 1e-3);
        assert_eq!(w(&g.fitted_garment_pose(&f)).magnitude(), 0.0);
        assert_eq!(w(&g.entry_garment_pose(&f)).magnitude(), 0.0);
    }

    #[test]
    fn handle_round_trip() {
        let g = GarmentGeometry::default();
        let s = part();
        let back = g.garment_for_ee(&g.ee_for_garment(&s));
        assert!((back.translation.vector - s.translation.vector).norm() < 1e-12);
        // The heel opening is one shoe length behind the toe end.
        assert!((g.heel_opening(&s) - s.translation.vector).norm() - g.length < 1e-12);
    }

    #[test]
    fn force_grows_with_push_and_misalignment() {
        let g = GarmentGeometry::default();
        let c = ContactModel::default();
        let f = part();
        let none = Contact::default();
        let w = |s: Pose| c.wrench(&g, &s, &f, 0.0, &none, 1e-3);
        let x_part = f.rotation * Vector3::x();
        // Pushed 1 cm beyond the fit: the foot pushes the shoe back out along its axis, with the
        // stiffening spring k p (1 + p / p_s).
        let over = w(f * Translation3::new(-0.01, 0.0, 0.0));
        let expect = 600.0 * 0.01 * (1.0 + 0.01 / 0.015);
        assert!(
            (over.force.dot(&x_part) - expect).abs() < 1e-9,
            "{}",
            over.force
        );
        assert!((over.magnitude() - expect).abs() < 1e-9);
        // 3 cm off the axis (beyond the 1.2 cm tolerance): the wall pushes the shoe back towards it.
        let mis = w(f * Translation3::new(0.1, 0.03, 0.0));
        let pen = 0.04 - (0.03 - 0.052f64).abs();
        let fm = 600.0 * pen * (1.0 + pen / 0.015);
        assert!((mis.magnitude() - fm).abs() < 1e-9, "{}", mis.magnitude());
        let y_part = f.rotation * Vector3::y();
        assert!(mis.force.dot(&y_part) < 0.0, "pushed back towards the axis");
        assert!(!c.is_fitted(&g.insertion(&(f * Translation3::new(0.1, 0.03, 0.0)), &f)));
        assert_eq!(w(f * Translation3::new(0.1, 0.2, 0.0)).magnitude(), 0.0);
        // The wall's penetration is largest when it crosses the foot's axis, vanishes off the
        // foot, and the force is not capped: at the crossing it is far above the 30 N bound.
        let at = |y: f64| w(f * Translation3::new(0.1, y, 0.0)).magnitude();
        let r_s = c.part_radius + c.tol_pos;
        assert!(at(r_s) > 80.0, "{}", at(r_s));
        assert!(at(r_s + 0.02) < at(r_s) && at(r_s + 0.02) > 0.0);
        assert_eq!(at(c.capture_radius() + 1e-3), 0.0);
        // A toe box blocked part-way (axial offset 0.1 m) stops the shoe there.
        let blocked = c.wrench(
            &g,
            &(f * Translation3::new(0.09, 0.0, 0.0)),
            &f,
            0.1,
            &none,
            1e-3,
        );
        assert!(blocked.force.dot(&x_part) > 0.0 && blocked.pen_axial > 0.0099);
    }

    #[test]
    fn friction_opposes_sliding_and_damping_adds_while_penetrating() {
        let g = GarmentGeometry::default();
        let c = ContactModel::default();
        let f = part();
        let x_part = f.rotation * Vector3::x();
        let s0 = f * Translation3::new(0.1, 0.0, 0.0);
        let c0 = c.wrench(&g, &s0, &f, 0.0, &Contact::default(), 1e-3);
        // Sliding on (axial offset decreasing at 5 cm/s): friction pushes the shoe back out.
        let s1 = f * Translation3::new(0.1 - 5e-5, 0.0, 0.0);
        let c1 = c.wrench(&g, &s1, &f, 0.0, &c0, 1e-3);
        let fr = c1.force.dot(&x_part);
        assert!(fr > 0.0 && fr <= c.slide_friction + 1e-12, "{fr}");
        // Penetrating beyond the fit at 1 cm/s costs damping on top of the spring.
        let p0 = c.wrench(
            &g,
            &(f * Translation3::new(-0.005, 0.0, 0.0)),
            &f,
            0.0,
            &c0,
            1e-3,
        );
        let p1 = c.wrench(
            &g,
            &(f * Translation3::new(-0.00501, 0.0, 0.0)),
            &f,
            0.0,
            &p0,
            1e-3,
        );
        let spring = c.normal_force(0.00501, 0.0);
        assert!(
            p1.force.dot(&x_part) > spring,
            "{} vs {spring}",
            p1.force.dot(&x_part)
        );
    }
}
