//! The shoe: its geometry (where the gripper holds it, where its opening is) and the kinematic
//! insertion model with its contact-force proxy.
//!
//! Frames. The **foot frame** has its origin at the tip of the toes, x along the foot from heel to
//! toes, z up from the sole. The **shoe frame** has its origin at the inner toe end of the shoe, x
//! from the heel opening to the toe, z up from the sole; a fully fitted shoe has its frame equal to
//! the foot frame. The heel opening is at `-length` along the shoe's x.
//!
//! Insertion (a kinematic model, no rigid-body contact): with `rel = foot^-1 * shoe`, the axial offset
//! `s = rel.x` (metres; `s = length` when the opening is at the toes, 0 when fitted), the lateral
//! offset `|(rel.y, rel.z)|` and the angle of `rel.rotation`. The insertion depth is
//! `clamp(1 - s / length, 0, 1)`. The foot's cross-section is a disc of radius `r_f`
//! (`foot_radius`), the shoe's opening a ring of radius `r_s = r_f + tol_pos`. The shoe slides on
//! freely when it is aligned (the foot inside the ring) and pushed along the foot axis; otherwise
//! the ring's wall cuts into the foot by `pen_mis = max(0, r_f - |e - r_s|)`, with the effective
//! offset `e = lateral + lever * max(0, angle - tol_angle)` (zero up to `e = tol_pos`, largest when
//! the wall crosses the foot's axis, zero again once the shoe is off the foot, at
//! `e = tol_pos + 2 r_f`). The contact force proxy is stiffness times penetration,
//! `F = k_contact * (max(0, -s) + pen_mis)` (pushing beyond the full fit, or misaligned while
//! overlapping), plus a small sliding friction while the shoe moves along the foot.

use crate::error::{SimError, check_pos};
use crate::geom::{Pose, angle_between, pose};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Shoe geometry and the grasp handle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShoeGeometry {
    /// Inner length of the shoe (and of the foot), metres.
    pub length: f64,
    /// The end-effector pose in the shoe frame when the gripper holds the shoe by its heel loop.
    pub handle: Pose,
    /// Axial clearance between the heel opening and the toes at the entry pose, metres.
    pub entry_clearance: f64,
}

impl Default for ShoeGeometry {
    /// A 25 cm shoe held by a loop on the heel counter, 21 cm behind the toe end and 10 cm above the
    /// sole; the handle's orientation is chosen so that a shoe facing the robot (shoe x = -world x,
    /// yaw pi) is held with the end-effector orientation of the Panda's ready pose (gripper pointing
    /// down), which keeps the wrist far from its limits; entry clearance 2 cm.
    fn default() -> Self {
        let length = 0.25;
        let home = crate::world::home_pose().rotation;
        let facing = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        ShoeGeometry {
            length,
            handle: pose(
                Vector3::new(-0.85 * length, 0.0, 0.10),
                facing.inverse() * home,
            ),
            entry_clearance: 0.02,
        }
    }
}

impl ShoeGeometry {
    /// Validates the geometry.
    pub fn validate(&self) -> Result<(), SimError> {
        check_pos("shoe.length", self.length)?;
        check_pos("shoe.entry_clearance", self.entry_clearance)?;
        if !crate::geom::pose_is_finite(&self.handle) {
            return Err(SimError::InvalidConfig {
                field: "shoe.handle",
                value: f64::NAN,
                reason: "must be finite",
            });
        }
        Ok(())
    }

    /// The end-effector pose that holds a shoe at `shoe` (the grasp pose): `shoe * handle`.
    pub fn ee_for_shoe(&self, shoe: &Pose) -> Pose {
        shoe * self.handle
    }

    /// The pose of a shoe held by an end-effector at `ee`: `ee * handle^-1`.
    pub fn shoe_for_ee(&self, ee: &Pose) -> Pose {
        ee * self.handle.inverse()
    }

    /// The shoe pose in front of the foot, aligned with it, heel opening `entry_clearance` before the
    /// toes (the pose `approach_foot` ends in and `insert_foot` starts from).
    pub fn entry_shoe_pose(&self, foot: &Pose) -> Pose {
        foot * Translation3::new(self.length + self.entry_clearance, 0.0, 0.0)
    }

    /// The shoe pose when fully fitted (equal to the foot frame).
    pub fn fitted_shoe_pose(&self, foot: &Pose) -> Pose {
        *foot
    }

    /// Centre of the heel opening of a shoe at `shoe`, world coordinates.
    pub fn heel_opening(&self, shoe: &Pose) -> Vector3<f64> {
        shoe.transform_point(&nalgebra::Point3::new(-self.length, 0.0, 0.0))
            .coords
    }

    /// The relative geometry of a shoe at `shoe` and a foot at `foot` (see the module doc).
    pub fn insertion(&self, shoe: &Pose, foot: &Pose) -> Insertion {
        let rel = foot.inverse() * shoe;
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

/// Parameters of the contact-force proxy and of the fit (see the module doc for the formula).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactModel {
    /// Contact stiffness k_contact, N/m.
    pub k_contact: f64,
    /// Lateral alignment tolerance tol_pos, metres.
    pub tol_pos: f64,
    /// Angular alignment tolerance tol_angle, radians.
    pub tol_angle: f64,
    /// Lever arm turning an angular misalignment into a penetration, metres per radian.
    pub lever: f64,
    /// Radius r_f of the foot's (round) cross-section, metres.
    pub foot_radius: f64,
    /// Sliding friction while the shoe moves along the foot (0 < depth < 1), N.
    pub slide_friction: f64,
    /// Depth at or above which an aligned shoe counts as fitted.
    pub fit_depth: f64,
    /// Depth at or above which a released shoe stays on the foot (below it, it falls off).
    pub stay_depth: f64,
}

impl Default for ContactModel {
    /// k = 600 N/m, tolerances 1.2 cm and 0.2 rad (11.5 deg), lever 8 cm/rad, foot radius 4 cm,
    /// friction 1 N, fitted at depth 0.9 (heel within 2.5 cm of home: the user's own push finishes it), a
    /// released shoe stays on from depth 0.3.
    fn default() -> Self {
        ContactModel {
            k_contact: 600.0,
            tol_pos: 0.012,
            tol_angle: 0.2,
            lever: 0.08,
            foot_radius: 0.04,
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
        check_pos("contact.tol_pos", self.tol_pos)?;
        check_pos("contact.tol_angle", self.tol_angle)?;
        crate::error::check_range("contact.lever", self.lever, 0.0, 10.0)?;
        check_pos("contact.foot_radius", self.foot_radius)?;
        crate::error::check_range("contact.slide_friction", self.slide_friction, 0.0, 1e3)?;
        crate::error::check_range("contact.fit_depth", self.fit_depth, 0.0, 1.0)?;
        crate::error::check_range("contact.stay_depth", self.stay_depth, 0.0, 1.0)?;
        Ok(())
    }

    /// The contact force proxy in newtons for the insertion geometry `ins` of a shoe of `length`,
    /// with `axial_speed` the rate of change of the axial offset (m/s).
    pub fn force(&self, ins: &Insertion, length: f64, axial_speed: f64) -> f64 {
        if ins.axial >= length {
            return 0.0;
        }
        let e = ins.lateral + self.lever * (ins.angle - self.tol_angle).max(0.0);
        if e >= self.capture_radius() {
            return 0.0;
        }
        let pen_axial = (-ins.axial).max(0.0);
        let r_s = self.foot_radius + self.tol_pos;
        let pen_mis = (self.foot_radius - (e - r_s).abs()).max(0.0);
        let friction = if ins.depth > 0.0 && ins.depth < 1.0 && axial_speed.abs() > 1e-3 {
            self.slide_friction
        } else {
            0.0
        };
        self.k_contact * (pen_axial + pen_mis) + friction
    }

    /// Effective lateral offset beyond which shoe and foot do not touch (the shoe is off the foot):
    /// `tol_pos + 2 foot_radius`, metres.
    pub fn capture_radius(&self) -> f64 {
        self.tol_pos + 2.0 * self.foot_radius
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
pub enum ShoePlace {
    /// On its stand, waiting to be picked up.
    OnStand,
    /// Held out by the user's hand (after a pull-off, or after picking it up from the floor).
    HeldByUser,
    /// In the gripper: moves rigidly with the end-effector.
    InGripper,
    /// On the foot (partly or fully): moves rigidly with the foot.
    OnFoot,
    /// Fell to the floor; the user picks it up and holds it out after a while.
    Fallen,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::ypr;

    fn foot() -> Pose {
        pose(
            Vector3::new(0.45, 0.05, 0.22),
            ypr(std::f64::consts::PI + 0.2, 0.1, 0.0),
        )
    }

    #[test]
    fn entry_and_fitted_depths() {
        let g = ShoeGeometry::default();
        let f = foot();
        let e = g.insertion(&g.entry_shoe_pose(&f), &f);
        assert_eq!(e.depth, 0.0);
        assert!((e.axial - (g.length + g.entry_clearance)).abs() < 1e-12);
        assert!(e.lateral < 1e-12 && e.angle < 1e-7);
        let fit = g.insertion(&g.fitted_shoe_pose(&f), &f);
        assert!((fit.depth - 1.0).abs() < 1e-12);
        let c = ContactModel::default();
        assert!(c.is_fitted(&fit));
        assert_eq!(c.force(&fit, g.length, 0.0), 0.0);
        assert_eq!(c.force(&e, g.length, 0.1), 0.0);
    }

    #[test]
    fn handle_round_trip() {
        let g = ShoeGeometry::default();
        let s = foot();
        let back = g.shoe_for_ee(&g.ee_for_shoe(&s));
        assert!((back.translation.vector - s.translation.vector).norm() < 1e-12);
        // The heel opening is one shoe length behind the toe end.
        assert!((g.heel_opening(&s) - s.translation.vector).norm() - g.length < 1e-12);
    }

    #[test]
    fn force_grows_with_push_and_misalignment() {
        let g = ShoeGeometry::default();
        let c = ContactModel::default();
        let f = foot();
        let over = g.insertion(&(f * Translation3::new(-0.01, 0.0, 0.0)), &f);
        assert!((c.force(&over, g.length, 0.0) - 6.0).abs() < 1e-9);
        let mis = g.insertion(&(f * Translation3::new(0.1, 0.03, 0.0)), &f);
        let fm = c.force(&mis, g.length, 0.0);
        assert!((fm - 600.0 * (0.03 - 0.012)).abs() < 1e-9, "{fm}");
        assert!(!c.is_fitted(&mis));
        let beside = g.insertion(&(f * Translation3::new(0.1, 0.2, 0.0)), &f);
        assert_eq!(c.force(&beside, g.length, 0.0), 0.0);
        // The wall's penetration is largest when it crosses the foot's axis and vanishes off the foot.
        let at = |y: f64| {
            c.force(
                &g.insertion(&(f * Translation3::new(0.1, y, 0.0)), &f),
                g.length,
                0.0,
            )
        };
        let r_s = c.foot_radius + c.tol_pos;
        assert!((at(r_s) - 600.0 * c.foot_radius).abs() < 1e-9);
        assert!(at(r_s + 0.02) < at(r_s) && at(r_s + 0.02) > 0.0);
        assert_eq!(at(c.capture_radius() + 1e-3), 0.0);
    }
}
