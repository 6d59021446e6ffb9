//! The bit's frame: the high side, a toolface's direction and the attitude from axes or a survey.

use nalgebra::{Rotation3, Vector3};

use super::{DOWN, NORTH};

/// The high side of axis `t`: the unit vector ⊥ t pointing most upward; north-referenced for a
/// vertical axis.
pub fn high_side(t: &Vector3<f64>) -> Vector3<f64> {
    let up = -DOWN;
    let h = up - t * up.dot(t);
    if h.norm() > 1e-9 {
        h.normalize()
    } else {
        let h = NORTH - t * NORTH.dot(t);
        h.normalize()
    }
}

/// The toolface direction d(ω) = cos ω h + sin ω (t × h) for axis `t`.
pub fn toolface_direction(t: &Vector3<f64>, toolface_rad: f64) -> Vector3<f64> {
    let h = high_side(t);
    let r = t.cross(&h);
    (h * toolface_rad.cos() + r * toolface_rad.sin()).normalize()
}

/// The attitude whose x column is the axis `t` and whose z column is the steering direction `d`.
pub fn attitude_from_axes(t: &Vector3<f64>, d: &Vector3<f64>) -> Rotation3<f64> {
    let y = d.cross(t);
    Rotation3::from_basis_unchecked(&[*t, y, *d])
}

/// J1(ω − π, I − π/2, A) of Eq. (5) as a rotation: the attitude of a bit at inclination I,
/// azimuth A, rolled to toolface ω.
pub fn attitude_from_survey(inc: f64, azi: f64, toolface_rad: f64) -> Rotation3<f64> {
    let m = crate::kinematics::j1(
        toolface_rad - std::f64::consts::PI,
        inc - std::f64::consts::FRAC_PI_2,
        azi,
    );
    Rotation3::from_matrix_unchecked(m)
}
