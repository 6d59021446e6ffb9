//! The wreck's pose: where the hull lies and how it is turned, as a rigid transform from the
//! hull frame to the site frame.
//!
//! **Hull frame.** x toward the bow, y to starboard, z down (a ship's body axes). Its origin is
//! wherever the hull mesh puts it; the generated hulls ([`crate::site::generate`]) put it on the
//! keel, midships.
//!
//! **Site frame.** x north, y east, z depth below the datum, down positive
//! ([`crate::site`]).
//!
//! **The pose** ([`WreckPose`]):
//! - `position_m`: the site position (north, east, depth) of the hull frame's origin;
//! - `heading_rad`: the bow's direction, from north clockwise seen from above (0 = bow north,
//!   π/2 = bow east);
//! - `heel_rad`: rotation about the hull's x axis, positive lowers the starboard side;
//! - `trim_rad`: rotation about the hull's y axis, positive lowers the bow.
//!
//! A point `p` of the hull frame lies at `position_m + R p` in the site frame, with
//! `R = Rz(heading) · Ry(−trim) · Rx(heel)`, each `R•(a)` the right-handed rotation by `a`
//! about that axis of a frame whose z points down: heel is applied first (about the hull's own
//! x), then trim (about its own y), then heading (about the vertical). With all three zero the
//! hull's x, y, z are north, east and down. The signs: `Rx(heel)` takes starboard (+y) to
//! (0, cos, sin), down for a positive heel; `Ry(−trim)` takes the bow (+x) to (cos, 0, sin), down
//! for a positive trim (a ship's pitch, positive bow up, is −trim); `Rz(heading)` takes the bow
//! to (cos, sin, 0), east for π/2. It is [`nalgebra::Rotation3::from_euler_angles`]`(heel,
//! −trim, heading)`, the roll-pitch-yaw convention of a north-east-down frame.

use nalgebra::{Rotation3, Vector3};

use crate::site::error::SiteError;
use crate::site::mesh::Mesh;

/// The wreck's pose in the site frame (see the module doc for the convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WreckPose {
    /// Position of the hull frame's origin, (north, east, depth below the datum) m.
    pub position_m: Vector3<f64>,
    /// Heading of the bow, rad from north, clockwise seen from above.
    pub heading_rad: f64,
    /// Heel, rad: positive lowers the starboard side. Valid range (−π/2, π/2): a wreck on its
    /// beam ends or beyond is a different hull to survey.
    pub heel_rad: f64,
    /// Trim, rad: positive lowers the bow. Valid range (−π/2, π/2).
    pub trim_rad: f64,
}

impl WreckPose {
    /// Checks the pose: finite position and heading, heel and trim in (−π/2, π/2)
    /// ([`SiteError::Param`]).
    pub fn validate(&self) -> Result<(), SiteError> {
        let checks: [(&'static str, f64, bool, &'static str); 6] = [
            (
                "pose.north_m",
                self.position_m.x,
                self.position_m.x.is_finite(),
                "a finite north",
            ),
            (
                "pose.east_m",
                self.position_m.y,
                self.position_m.y.is_finite(),
                "a finite east",
            ),
            (
                "pose.depth_m",
                self.position_m.z,
                self.position_m.z.is_finite(),
                "a finite depth",
            ),
            (
                "pose.heading_rad",
                self.heading_rad,
                self.heading_rad.is_finite(),
                "a finite heading",
            ),
            (
                "pose.heel_rad",
                self.heel_rad,
                self.heel_rad.abs() < std::f64::consts::FRAC_PI_2,
                "a heel in (-pi/2, pi/2) rad",
            ),
            (
                "pose.trim_rad",
                self.trim_rad,
                self.trim_rad.abs() < std::f64::consts::FRAC_PI_2,
                "a trim in (-pi/2, pi/2) rad",
            ),
        ];
        match checks.iter().find(|c| !c.2) {
            Some(&(name, value, _, expected)) => Err(SiteError::Param {
                name,
                value,
                expected,
            }),
            None => Ok(()),
        }
    }

    /// The rotation from the hull frame to the site frame, `Rz(heading) · Ry(−trim) · Rx(heel)`.
    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::from_euler_angles(self.heel_rad, -self.trim_rad, self.heading_rad)
    }

    /// The site position of the hull-frame point `p`, m.
    pub fn to_site(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.position_m + self.rotation() * p
    }

    /// The hull-frame position of the site point `q`, m (the inverse of [`Self::to_site`]).
    pub fn to_hull(&self, q: &Vector3<f64>) -> Vector3<f64> {
        self.rotation().inverse() * (q - self.position_m)
    }

    /// The hull mesh (in the hull frame) placed in the site frame.
    ///
    /// ```
    /// use mudpen_core::site::{mesh::Mesh, pose::WreckPose};
    /// use nalgebra::Vector3;
    /// let hull = Mesh::new(
    ///     vec![Vector3::zeros(), Vector3::new(10.0, 0.0, 0.0), Vector3::new(0.0, 2.0, 0.0)],
    ///     vec![[0, 1, 2]],
    /// )
    /// .unwrap();
    /// let pose = WreckPose {
    ///     position_m: Vector3::new(100.0, 50.0, 30.0),
    ///     heading_rad: std::f64::consts::FRAC_PI_2, // bow east
    ///     heel_rad: 0.0,
    ///     trim_rad: 0.0,
    /// };
    /// let bow = pose.place(&hull).vertices()[1];
    /// assert!((bow - Vector3::new(100.0, 60.0, 30.0)).norm() < 1e-12);
    /// ```
    pub fn place(&self, hull: &Mesh) -> Mesh {
        let r = self.rotation();
        hull.map_vertices(|p| self.position_m + r * p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::FRAC_PI_2;

    fn pose(heading: f64, heel: f64, trim: f64) -> WreckPose {
        WreckPose {
            position_m: Vector3::new(10.0, -5.0, 20.0),
            heading_rad: heading,
            heel_rad: heel,
            trim_rad: trim,
        }
    }

    #[test]
    fn zero_pose_maps_bow_starboard_down_to_north_east_down() {
        let p = pose(0.0, 0.0, 0.0);
        let r = p.rotation();
        assert!((r * Vector3::x() - Vector3::x()).norm() < 1e-15);
        assert!((r * Vector3::y() - Vector3::y()).norm() < 1e-15);
        assert!((r * Vector3::z() - Vector3::z()).norm() < 1e-15);
    }

    #[test]
    fn heading_90_points_the_bow_east() {
        let r = pose(FRAC_PI_2, 0.0, 0.0).rotation();
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-15, "bow east");
        assert!(
            (r * Vector3::y() + Vector3::x()).norm() < 1e-15,
            "starboard south"
        );
    }

    #[test]
    fn heel_lowers_starboard_and_trim_lowers_the_bow() {
        for heading in [0.0, 1.0, 4.0] {
            let heeled = pose(heading, 0.1, 0.0);
            let stbd = heeled.to_site(&Vector3::new(0.0, 5.0, 0.0));
            let port = heeled.to_site(&Vector3::new(0.0, -5.0, 0.0));
            assert!(
                stbd.z > port.z,
                "starboard deeper: {} vs {}",
                stbd.z,
                port.z
            );
            assert!((stbd.z - 20.0 - 5.0 * 0.1f64.sin()).abs() < 1e-12);
            let trimmed = pose(heading, 0.0, 0.05);
            let bow = trimmed.to_site(&Vector3::new(30.0, 0.0, 0.0));
            let stern = trimmed.to_site(&Vector3::new(-30.0, 0.0, 0.0));
            assert!(bow.z > stern.z, "bow deeper");
            assert!((bow.z - 20.0 - 30.0 * 0.05f64.sin()).abs() < 1e-12);
        }
    }

    #[test]
    fn an_out_of_range_pose_is_named() {
        let e = pose(0.0, 2.0, 0.0).validate().unwrap_err().to_string();
        assert!(e.contains("pose.heel_rad = 2"), "{e}");
        let mut p = pose(0.0, 0.0, 0.0);
        p.position_m.z = f64::NAN;
        assert!(p
            .validate()
            .unwrap_err()
            .to_string()
            .contains("pose.depth_m"));
        assert!(pose(5.0, 0.2, -0.1).validate().is_ok());
    }

    proptest! {
        /// The transform is rigid (distances kept, orthonormal, right-handed) and `to_hull`
        /// inverts `to_site`.
        #[test]
        fn pose_is_rigid_and_invertible(
            heading in -7.0..7.0f64,
            heel in -1.5..1.5f64,
            trim in -1.5..1.5f64,
            a in proptest::array::uniform3(-60.0..60.0f64),
            b in proptest::array::uniform3(-60.0..60.0f64),
        ) {
            let p = pose(heading, heel, trim);
            let (a, b) = (Vector3::from(a), Vector3::from(b));
            let (sa, sb) = (p.to_site(&a), p.to_site(&b));
            prop_assert!(((sa - sb).norm() - (a - b).norm()).abs() < 1e-11);
            prop_assert!((p.to_hull(&sa) - a).norm() < 1e-11);
            let m = p.rotation().into_inner();
            prop_assert!((m.transpose() * m - nalgebra::Matrix3::identity()).norm() < 1e-14);
            prop_assert!((m.determinant() - 1.0).abs() < 1e-14);
        }
    }
}
