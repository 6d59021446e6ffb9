//! Frame transforms of the paper's kinematics (Eqs. 4-9).
//!
//! The fixed frame E-ξηζ has ζ pointing down; the bit frame G-xyz has x along the bit axis.
//! J1 maps body linear velocities to the fixed frame (Eq. 4 gives its inverse, Eq. 5), and J2
//! maps body angular velocities to Euler-angle rates (Eq. 7 gives its inverse, Eq. 8).
//!
//! Euler angles (φ, θ_f, ψ) are roll, pitch and yaw in the z-y-x convention of Eq. (5), with the
//! pitch θ_f positive nose *up* in this ζ-down frame. The paper reports the deflection θ with
//! the opposite sense (positive steepens the path), so θ = −θ_f; [`deflection_to_pitch`]
//! states this once. Built on nalgebra's `Matrix3`.

use nalgebra::{Matrix3, Vector3};

/// J1(η2): body → fixed linear-velocity transform, the transpose of Eq. (5)'s J1⁻¹.
///
/// ```
/// use mudpen_core::kinematics::j1;
/// let j = j1(0.1, -0.2, 0.3);
/// assert!((j.transpose() * j - nalgebra::Matrix3::identity()).norm() < 1e-14);
/// ```
pub fn j1(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    j1_inverse(phi, theta, psi).transpose()
}

/// J1(η2)⁻¹ exactly as printed in Eq. (5): fixed → body linear velocities.
pub fn j1_inverse(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    Matrix3::new(
        ct * cp,
        ct * sp,
        -st,
        cp * st * sf - cf * sp,
        cf * cp + sf * st * sp,
        ct * sf,
        sf * sp + cf * st * cp,
        cf * st * sp - cp * sf,
        cf * ct,
    )
}

/// J2(η2)⁻¹ exactly as printed in Eq. (8): Euler rates → body angular velocities (p, q, r).
pub fn j2_inverse(phi: f64, theta: f64) -> Matrix3<f64> {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    Matrix3::new(1.0, 0.0, -st, 0.0, cf, ct * sf, 0.0, -sf, ct * cf)
}

/// J2(η2): body angular velocities → Euler rates. Singular at θ_f = ±90°; returns `None` there.
///
/// J2 is *not* orthonormal: it is the Euler-rate map, whose inverse is Eq. (8).
pub fn j2(phi: f64, theta: f64) -> Option<Matrix3<f64>> {
    j2_inverse(phi, theta).try_inverse()
}

/// The frame pitch θ_f for a paper deflection θ (θ = −θ_f).
#[inline]
pub fn deflection_to_pitch(theta: f64) -> f64 {
    -theta
}

/// Fixed-frame velocity (ξ̇, η̇, ζ̇) of G translating at `s_dot` along the plate trace
/// e = (cos α, 0, sin α) at deflection θ, via J1 (Eqs. 4-6).
pub fn plate_velocity_fixed(alpha: f64, theta: f64, s_dot: f64) -> Vector3<f64> {
    let body = Vector3::new(alpha.cos(), 0.0, alpha.sin()) * s_dot;
    j1(0.0, deflection_to_pitch(theta), 0.0) * body
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn j1_is_orthonormal(phi in -3.0f64..3.0, theta in -1.5f64..1.5, psi in -3.0f64..3.0) {
            let j = j1(phi, theta, psi);
            prop_assert!((j.transpose() * j - Matrix3::identity()).norm() < 1e-13);
            prop_assert!((j.determinant() - 1.0).abs() < 1e-13);
            let inv = j1_inverse(phi, theta, psi);
            prop_assert!((j.try_inverse().unwrap() - inv).norm() < 1e-12);
        }

        #[test]
        fn j2_inverts_eq8(phi in -3.0f64..3.0, theta in -1.4f64..1.4) {
            let j = j2(phi, theta).unwrap();
            prop_assert!((j * j2_inverse(phi, theta) - Matrix3::identity()).norm() < 1e-10);
        }

        /// In the pitch plane the transforms reduce to Eqs. (6) and (9) and to ξ̇ = Ṡ cos β,
        /// ζ̇ = Ṡ sin β with β = α + θ (docs/model.md §6).
        #[test]
        fn pitch_plane_reduces(alpha in 0.05f64..1.5, theta in -0.8f64..0.8, sd in -3.0f64..3.0) {
            let v = plate_velocity_fixed(alpha, theta, sd);
            let beta = alpha + theta;
            prop_assert!((v.x - sd * beta.cos()).abs() < 1e-12);
            prop_assert!(v.y.abs() < 1e-12);
            prop_assert!((v.z - sd * beta.sin()).abs() < 1e-12);
            // Eq. (6): u = cos θf ξ̇ − sin θf ζ̇, w = sin θf ξ̇ + cos θf ζ̇
            let tf = deflection_to_pitch(theta);
            let u = tf.cos() * v.x - tf.sin() * v.z;
            let w = tf.sin() * v.x + tf.cos() * v.z;
            prop_assert!((u - sd * alpha.cos()).abs() < 1e-12);
            prop_assert!((w - sd * alpha.sin()).abs() < 1e-12);
            // Eq. (9): with φ = 0, q = θ̇_f
            let rates = Vector3::new(0.0, 0.7, 0.0);
            let body = j2_inverse(0.0, tf) * rates;
            prop_assert!((body.y - 0.7).abs() < 1e-14);
        }
    }
}
