//! Newton-Euler dynamics of the steering stage (paper Eq. 21, docs/model.md §5-§7).
//!
//! The printed Eq. (22) is not used: substituting the kinematics (Eq. 6) into Eq. (21) cancels
//! its −x4x6 and +x3x6 Coriolis terms exactly and flips the sign of its CG-offset terms. Instead,
//! the channel constraint (the bit translates along its plate, body velocity Ṡ·e) is eliminated
//! from Eq. (21) exactly, which leaves the 2×2 mass-matrix system of docs/model.md §6:
//!
//! ```text
//! [  m       −m c1 ] [ S̈ ]   [ F cos α − R + m c2 q² ]
//! [ −m c1     I_y  ] [ q̇ ] = [ T_d − T_r − m c2 q Ṡ ]
//! ```
//!
//! with c1 = z_G cos α − x_G sin α and c2 = x_G cos α + z_G sin α. [`full_newton_euler`] solves
//! the un-reduced 4×4 body-frame system (u̇, ẇ, q̇, λ) as an independent check.
//!
//! The soil is passive (docs/model.md §7): each degree of freedom is either sliding, when it feels
//! −sign(velocity)·capacity, or stuck, when it feels the reaction that keeps it at rest.
//! [`balance`] returns the accelerations and the reactions for a given pair of modes.

use nalgebra::{Matrix4, Vector4};

use crate::params::BitConstants;

/// The motion mode of one degree of freedom.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DofMode {
    /// At rest, held by the soil reaction.
    #[default]
    Stuck,
    /// Sliding with positive velocity (forward translation / deflection that steepens the path).
    Forward,
    /// Sliding with negative velocity.
    Backward,
}

impl DofMode {
    /// +1, −1, or 0 when stuck.
    #[inline]
    pub fn sign(self) -> f64 {
        match self {
            DofMode::Stuck => 0.0,
            DofMode::Forward => 1.0,
            DofMode::Backward => -1.0,
        }
    }

    /// The sliding mode in the direction of `x` (`x` ≠ 0).
    #[inline]
    pub fn sliding_towards(x: f64) -> Self {
        if x >= 0.0 {
            DofMode::Forward
        } else {
            DofMode::Backward
        }
    }

    /// Short label for outputs: `stuck`, `forward`, `backward`.
    pub fn label(self) -> &'static str {
        match self {
            DofMode::Stuck => "stuck",
            DofMode::Forward => "forward",
            DofMode::Backward => "backward",
        }
    }

    /// Mode code for CSV columns: 0 stuck, +1 forward, −1 backward.
    pub fn code(self) -> i8 {
        self.sign() as i8
    }
}

/// Modes of the translation and the rotation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Modes {
    /// Translation along the plate, S.
    pub translation: DofMode,
    /// Rotation (deflection), θ.
    pub rotation: DofMode,
}

impl Modes {
    /// Both degrees of freedom stuck.
    pub fn both_stuck(&self) -> bool {
        self.translation == DofMode::Stuck && self.rotation == DofMode::Stuck
    }
}

/// The reduced inertia of docs/model.md §6 for one bit and guiding angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReducedInertia {
    /// Mass m, kg.
    pub m: f64,
    /// Pitch inertia I_y, kg·m².
    pub iy: f64,
    /// c1 = z_G cos α − x_G sin α, m.
    pub c1: f64,
    /// c2 = x_G cos α + z_G sin α, m.
    pub c2: f64,
}

impl ReducedInertia {
    /// Builds the reduced inertia for guiding angle `alpha` (rad).
    pub fn new(c: &BitConstants, alpha: f64) -> Self {
        let (sa, ca) = alpha.sin_cos();
        Self {
            m: c.mass_kg,
            iy: c.pitch_inertia_kg_m2,
            c1: c.cg_z_m * ca - c.cg_x_m * sa,
            c2: c.cg_x_m * ca + c.cg_z_m * sa,
        }
    }
}

/// Accelerations and soil reactions for one state and pair of modes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Balance {
    /// Translational acceleration S̈, m/s².
    pub s_ddot: f64,
    /// Angular acceleration q̇, rad/s².
    pub q_dot: f64,
    /// Along-plate soil resistance R acting (sliding: sign·R_cap; stuck: the reaction), N.
    pub translation_resistance_n: f64,
    /// Resisting torque T_r acting (sliding: sign·T_cap; stuck: the reaction), N·m.
    pub rotation_resistance_n_m: f64,
}

/// Drive and capacity inputs of [`balance`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Loads {
    /// Propulsion along the plate, F cos α, N.
    pub drive_force_n: f64,
    /// Drive torque T_d = F L/2 + M, N·m.
    pub drive_torque_n_m: f64,
    /// Translational capacity R_cap = P2 + P3 + P4, N.
    pub translation_capacity_n: f64,
    /// Rotational capacity T_cap, N·m.
    pub rotation_capacity_n_m: f64,
    /// Viscous rotational resistance coefficient c_q r^nq, N·m·s/rad (0 in the reference
    /// closure): a sliding rotation feels sign(q)·T_cap + c_q r^nq q.
    pub rotation_viscosity_n_m_s_rad: f64,
}

/// Solves the reduced system for the given modes (docs/model.md §6-§7).
///
/// A stuck DOF gets zero acceleration and the reaction that achieves it, given the other DOF's
/// mode; a sliding DOF gets −sign·capacity. The returned reaction of a stuck DOF is what
/// [`crate::stage`] compares with the capacity to decide a start.
#[inline]
pub fn balance(
    inertia: &ReducedInertia,
    modes: Modes,
    loads: &Loads,
    s_dot: f64,
    q: f64,
) -> Balance {
    let ReducedInertia { m, iy, c1, c2 } = *inertia;
    let a = loads.drive_force_n + m * c2 * q * q;
    let b = loads.drive_torque_n_m - m * c2 * q * s_dot;
    match (modes.translation, modes.rotation) {
        (DofMode::Stuck, DofMode::Stuck) => Balance {
            s_ddot: 0.0,
            q_dot: 0.0,
            translation_resistance_n: a,
            rotation_resistance_n_m: b,
        },
        (DofMode::Stuck, rot) => {
            let tr =
                rot.sign() * loads.rotation_capacity_n_m + loads.rotation_viscosity_n_m_s_rad * q;
            let q_dot = (b - tr) / iy;
            Balance {
                s_ddot: 0.0,
                q_dot,
                translation_resistance_n: a + m * c1 * q_dot,
                rotation_resistance_n_m: tr,
            }
        }
        (tr_mode, DofMode::Stuck) => {
            let r = tr_mode.sign() * loads.translation_capacity_n;
            let s_ddot = (a - r) / m;
            Balance {
                s_ddot,
                q_dot: 0.0,
                translation_resistance_n: r,
                rotation_resistance_n_m: b + m * c1 * s_ddot,
            }
        }
        (tr_mode, rot) => {
            let r = tr_mode.sign() * loads.translation_capacity_n;
            let tr =
                rot.sign() * loads.rotation_capacity_n_m + loads.rotation_viscosity_n_m_s_rad * q;
            // [m, −m c1; −m c1, I_y] x = [a − R; b − T_r], by Cramer's rule.
            let rhs1 = a - r;
            let rhs2 = b - tr;
            let mc1 = m * c1;
            let det = m * iy - mc1 * mc1;
            Balance {
                s_ddot: (iy * rhs1 + mc1 * rhs2) / det,
                q_dot: (mc1 * rhs1 + m * rhs2) / det,
                translation_resistance_n: r,
                rotation_resistance_n_m: tr,
            }
        }
    }
}

/// Solution of the full body-frame Eq. (21) under the channel constraint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullSolution {
    /// Body-frame acceleration u̇ along x, m/s².
    pub u_dot: f64,
    /// Body-frame acceleration ẇ along z, m/s².
    pub w_dot: f64,
    /// Deflection acceleration q̇ in the paper's sense, rad/s².
    pub q_dot: f64,
    /// Plate-normal constraint force λ, N (close to F sin α).
    pub lambda_n: f64,
}

/// Solves Eq. (21) in the body frame with the constraint n·(u̇, ẇ) = 0, as a 4×4 system in
/// (u̇, ẇ, q̇_f, λ). `resistance_n` and `resisting_torque_n_m` are R and T_r.
///
/// The frame's pitch rate is q_f = −q (see [`crate::kinematics`]) and its moment is
/// τ_M = −(T_d − T_r), the paper's Eq. (18) sign. Used to verify [`balance`] and to obtain λ.
#[allow(clippy::too_many_arguments)]
pub fn full_newton_euler(
    c: &BitConstants,
    alpha: f64,
    propulsion_n: f64,
    resistance_n: f64,
    drive_torque_n_m: f64,
    resisting_torque_n_m: f64,
    s_dot: f64,
    q: f64,
) -> Option<FullSolution> {
    let (sa, ca) = alpha.sin_cos();
    let m = c.mass_kg;
    let (xg, zg) = (c.cg_x_m, c.cg_z_m);
    let qf = -q;
    let u = s_dot * ca;
    let w = s_dot * sa;
    #[rustfmt::skip]
    let a = Matrix4::new(
        m,       0.0,      m * zg,                 sa,
        0.0,     m,        -m * xg,                -ca,
        m * zg,  -m * xg,  c.pitch_inertia_kg_m2,  0.0,
        -sa,     ca,       0.0,                    0.0,
    );
    let rhs = Vector4::new(
        propulsion_n - resistance_n * ca - m * w * qf + m * xg * qf * qf,
        -resistance_n * sa + m * u * qf + m * zg * qf * qf,
        -(drive_torque_n_m - resisting_torque_n_m) - m * zg * qf * w - m * xg * qf * u,
        0.0,
    );
    let x = a.lu().solve(&rhs)?;
    Some(FullSolution {
        u_dot: x[0],
        w_dot: x[1],
        q_dot: -x[2],
        lambda_n: x[3],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn loads(f: f64, td: f64, rc: f64, tc: f64) -> Loads {
        Loads {
            drive_force_n: f,
            drive_torque_n_m: td,
            translation_capacity_n: rc,
            rotation_capacity_n_m: tc,
            rotation_viscosity_n_m_s_rad: 0.0,
        }
    }

    proptest! {
        /// The reduced 2×2 system equals the full 4×4 body-frame Eq. (21) to round-off, for
        /// any CG offset, and λ stays close to F sin α.
        #[test]
        fn reduced_matches_full_eq21(
            xg in -0.1f64..0.1, zg in -0.1f64..0.1, iy in 1.0f64..1000.0,
            alpha in 0.1f64..1.4, f in 0.0f64..5000.0, sd in -3.0f64..3.0, q in -2.0f64..2.0,
            rcap in 0.0f64..3000.0, tcap in 0.0f64..1000.0, td in -500.0f64..1500.0,
        ) {
            let c = BitConstants { cg_x_m: xg, cg_z_m: zg, pitch_inertia_kg_m2: iy, ..BitConstants::V1 };
            let inertia = ReducedInertia::new(&c, alpha);
            let modes = Modes { translation: DofMode::Forward, rotation: DofMode::Backward };
            let l = loads(f * alpha.cos(), td, rcap, tcap);
            let b = balance(&inertia, modes, &l, sd, q);
            let full = full_newton_euler(&c, alpha, f, b.translation_resistance_n, td,
                b.rotation_resistance_n_m, sd, q).unwrap();
            let scale = 1.0 + b.s_ddot.abs();
            prop_assert!((full.u_dot - b.s_ddot * alpha.cos()).abs() < 1e-9 * scale);
            prop_assert!((full.w_dot - b.s_ddot * alpha.sin()).abs() < 1e-9 * scale);
            prop_assert!((full.q_dot - b.q_dot).abs() < 1e-9 * (1.0 + b.q_dot.abs()));
            if xg == 0.0 && zg == 0.0 {
                prop_assert!((full.lambda_n - f * alpha.sin()).abs() < 1e-9 * (1.0 + f));
            }
        }

        /// Stuck reactions make the stuck DOF's acceleration zero in the full system too.
        #[test]
        fn stuck_reaction_holds_in_full_system(
            xg in -0.1f64..0.1, zg in -0.1f64..0.1, alpha in 0.1f64..1.4,
            f in 0.0f64..5000.0, q in -2.0f64..2.0, td in -500.0f64..1500.0, tcap in 0.0f64..800.0,
        ) {
            let c = BitConstants { cg_x_m: xg, cg_z_m: zg, pitch_inertia_kg_m2: 20.0, ..BitConstants::V1 };
            let inertia = ReducedInertia::new(&c, alpha);
            let modes = Modes { translation: DofMode::Stuck, rotation: DofMode::Forward };
            let b = balance(&inertia, modes, &loads(f * alpha.cos(), td, 1e9, tcap), 0.0, q);
            let full = full_newton_euler(&c, alpha, f, b.translation_resistance_n, td,
                b.rotation_resistance_n_m, 0.0, q).unwrap();
            prop_assert!(full.u_dot.abs() < 1e-8 * (1.0 + f));
            prop_assert!((full.q_dot - b.q_dot).abs() < 1e-9 * (1.0 + b.q_dot.abs()));
        }
    }

    /// With x_G = z_G = 0 the system decouples: m S̈ = F cos α − R and I_y q̇ = T_d − T_r.
    #[test]
    fn zero_offset_decouples() {
        let c = BitConstants::V1;
        let inertia = ReducedInertia::new(&c, 0.5);
        let modes = Modes {
            translation: DofMode::Forward,
            rotation: DofMode::Forward,
        };
        let b = balance(
            &inertia,
            modes,
            &loads(2000.0, 600.0, 500.0, 250.0),
            1.0,
            0.3,
        );
        assert!((b.s_ddot - 1500.0 / 36.0).abs() < 1e-12);
        assert!((b.q_dot - 350.0 / 900.0).abs() < 1e-14);
    }
}
