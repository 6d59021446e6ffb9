//! Soil forces P1..P5 (paper Eqs. 11-15), the drill-pipe torque M (§II, docs/model.md §4) and the
//! soil capacities of the moment balance (Eq. 18, docs/model.md §5).
//!
//! Hand-written: these are the paper's own laws. All functions are pure and allocation-free;
//! they run inside the integrator's right-hand side.

use crate::params::{BitConstants, GuidingPlate, PipeLaw, TorqueMode};
use crate::soil::{Soil, SIGMA_REF_PA};

/// The five soil resistances at one state, N, plus the depth scaling they used.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SoilForces {
    /// P1: passive pressure on the plate face, σ(H)·A (Eq. 11 corrected), N.
    pub p1_n: f64,
    /// P2: blade friction, μ A / cos²α · [γH(K_p + 3 tan φ) + 2C√K_p] (Eq. 12 corrected), N.
    pub p2_n: f64,
    /// P3: passive pressure on the blade edge, σ(H)·B h (Eq. 13 corrected), N.
    pub p3_n: f64,
    /// P4: translational compaction, r^n4 (k1 S³ + k2 S² + k3 S) (Eq. 14), N.
    pub p4_n: f64,
    /// P5: rotational compaction, r^n5 (c2 θ² + c1 |θ|) (Eq. 15), N.
    pub p5_n: f64,
    /// Passive stress σ(H), Pa.
    pub sigma_pa: f64,
    /// Soil scaling r = σ(H)/σ_ref.
    pub r: f64,
}

/// The soil constants the force laws need, precomputed once per soil (no `tan` or `sqrt` in
/// the integration loop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoilCoefficients {
    /// γ, N/m³.
    pub unit_weight_n_m3: f64,
    /// K_p.
    pub kp: f64,
    /// 2 C √K_p, Pa.
    pub cohesion_term_pa: f64,
    /// K_p + 3 tan φ.
    pub friction_factor: f64,
}

impl SoilCoefficients {
    /// Precomputes the coefficients of `soil`.
    pub fn new(soil: &Soil) -> Self {
        let kp = soil.kp();
        Self {
            unit_weight_n_m3: soil.unit_weight_n_m3,
            kp,
            cohesion_term_pa: 2.0 * soil.cohesion_pa * kp.sqrt(),
            friction_factor: kp + 3.0 * soil.friction_angle_rad.tan(),
        }
    }
}

/// The plate constants the force laws need, precomputed once per stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateCoefficients {
    /// A, m².
    pub area_m2: f64,
    /// B h = (A / L) h, m².
    pub edge_area_m2: f64,
    /// μ A / cos²α, m².
    pub friction_area_m2: f64,
}

impl PlateCoefficients {
    /// Precomputes the coefficients of `plate` on a bit with constants `c`.
    pub fn new(c: &BitConstants, plate: &GuidingPlate) -> Self {
        let ca = plate.guiding_angle_rad.cos();
        Self {
            area_m2: plate.area_m2,
            edge_area_m2: plate.area_m2 / c.plate_length_m * c.blade_thickness_m,
            friction_area_m2: c.friction_coefficient * plate.area_m2 / (ca * ca),
        }
    }
}

/// The soil-scaling factors r^n of one passive stress σ (r = σ/σ_ref), for every law that
/// scales with the soil: P4, P5, the pipe torque, the rotational viscosity and the Winkler
/// modulus. Each is a `powf` in general, and all depend on the depth alone, so the stage
/// simulator computes them once per depth rather than once per use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthScales {
    /// Passive stress σ(H), Pa.
    pub sigma_pa: f64,
    /// r = σ/σ_ref.
    pub r: f64,
    /// r^n4 (P4).
    pub p4: f64,
    /// r^n5 (P5).
    pub p5: f64,
    /// r^nM (pipe torque).
    pub pipe: f64,
    /// r^nq (rotational viscosity).
    pub viscosity: f64,
    /// r^nks (Winkler modulus).
    pub winkler: f64,
}

impl DepthScales {
    /// The factors at passive stress `sigma_pa` with the exponents of `c`.
    ///
    /// The powers share one logarithm: r^n = exp(n ln r), one `exp` each in place of a
    /// `powf` (the calibrated constants have five general exponents, and in a sliding
    /// translation the stress changes at every right-hand-side evaluation), each bit for bit
    /// [`pow_scale`]'s. The logarithm is taken only when an exponent needs it (V1's are 0,
    /// 1/2 and 1, which [`pow_scale`] computes without it).
    #[inline]
    pub fn new(c: &BitConstants, sigma_pa: f64) -> Self {
        let r = sigma_pa / SIGMA_REF_PA;
        let general = |n: f64| n != 0.0 && n != 1.0 && n != 0.5;
        let exponents = [c.n4, c.n5, c.n_m, c.n_q, c.n_ks];
        let ln_r = if exponents.into_iter().any(general) {
            ln_scale(r)
        } else {
            f64::NAN
        };
        let scale = |n: f64| pow_from_ln(r, ln_r, n);
        Self {
            sigma_pa,
            r,
            p4: scale(c.n4),
            p5: scale(c.n5),
            pipe: scale(c.n_m),
            viscosity: scale(c.n_q),
            winkler: scale(c.n_ks),
        }
    }
}

impl SoilCoefficients {
    /// Passive stress σ(H) = γ H K_p + 2 C √K_p at depth `depth_m`, Pa.
    #[inline]
    pub fn passive_stress_pa(&self, depth_m: f64) -> f64 {
        self.unit_weight_n_m3 * depth_m * self.kp + self.cohesion_term_pa
    }
}

impl SoilForces {
    /// [`SoilForces::at`] with precomputed coefficients: the form used inside the integrator.
    #[inline]
    pub fn from_coefficients(
        soil: &SoilCoefficients,
        c: &BitConstants,
        plate: &PlateCoefficients,
        depth_m: f64,
        s_m: f64,
        theta_rad: f64,
    ) -> Self {
        let scales = DepthScales::new(c, soil.passive_stress_pa(depth_m));
        Self::from_scales(soil, c, plate, depth_m, &scales, s_m, theta_rad)
    }

    /// [`SoilForces::from_coefficients`] with the depth's scaling factors supplied; `scales`
    /// must be those of `soil` at `depth_m`.
    #[inline]
    pub fn from_scales(
        soil: &SoilCoefficients,
        c: &BitConstants,
        plate: &PlateCoefficients,
        depth_m: f64,
        scales: &DepthScales,
        s_m: f64,
        theta_rad: f64,
    ) -> Self {
        let gh = soil.unit_weight_n_m3 * depth_m;
        let sigma = scales.sigma_pa;
        let p1 = sigma * plate.area_m2;
        let p2 = plate.friction_area_m2 * (gh * soil.friction_factor + soil.cohesion_term_pa);
        let p3 = sigma * plate.edge_area_m2;
        let s = s_m.max(0.0);
        let p4 = scales.p4 * (s * (c.k3_n_m + s * (c.k2_n_m2 + s * c.k1_n_m3)));
        let th = theta_rad.abs();
        let p5 = scales.p5 * (th * (c.c1_n_rad + th * c.c2_n_rad2));
        Self {
            p1_n: p1,
            p2_n: p2,
            p3_n: p3,
            p4_n: p4,
            p5_n: p5,
            sigma_pa: sigma,
            r: scales.r,
        }
    }

    /// Evaluates P1..P5 at depth `depth_m` (already clamped ≥ 0), translation `s_m` and
    /// deflection `theta_rad`.
    ///
    /// ```
    /// use mudpen_core::{forces::SoilForces, params::{BitConstants, GuidingPlate}, soil::Soil};
    /// let soil = Soil::preset("paper-a").unwrap();
    /// let plate = GuidingPlate { guiding_angle_rad: 30f64.to_radians(), area_m2: 0.025 };
    /// let f = SoilForces::at(&soil, &BitConstants::V1, &plate, 1.0, 0.0, 0.0);
    /// assert!((f.p1_n - 1225.0).abs() < 1e-9);
    /// ```
    #[inline]
    pub fn at(
        soil: &Soil,
        c: &BitConstants,
        plate: &GuidingPlate,
        depth_m: f64,
        s_m: f64,
        theta_rad: f64,
    ) -> Self {
        Self::from_coefficients(
            &SoilCoefficients::new(soil),
            c,
            &PlateCoefficients::new(c, plate),
            depth_m,
            s_m,
            theta_rad,
        )
    }

    /// Translational capacity R_cap = P2 + P3 + P4, N: the largest along-plate resistance.
    #[inline]
    pub fn translation_capacity_n(&self) -> f64 {
        self.p2_n + self.p3_n + self.p4_n
    }

    /// Rotational capacity T_cap = N L/2 + w (P2 h + P3 h/2 + P4 h/2) + P5 L/2, N·m (Eq. 18).
    ///
    /// `plate_normal_n` is N: P1 in the reference closure, or the mobilised reaction.
    /// `blade_weight` is 1 in [`TorqueMode::Capacity`]; [`rotation_capacity_n_m`] computes it for
    /// [`TorqueMode::Reaction`].
    #[inline]
    pub fn rotation_capacity_weighted(
        &self,
        c: &BitConstants,
        plate_normal_n: f64,
        blade_weight: f64,
    ) -> f64 {
        let l2 = 0.5 * c.plate_length_m;
        let h = c.blade_thickness_m;
        plate_normal_n * l2
            + blade_weight * (self.p2_n * h + 0.5 * h * (self.p3_n + self.p4_n))
            + self.p5_n * l2
    }
}

/// r^n with r ≥ 0; r^0 = 1 even at r = 0: exp(n ln r), exact for n = 0, 1/2 and 1 (a
/// negative r counts as 0).
#[inline]
pub fn pow_scale(r: f64, n: f64) -> f64 {
    pow_from_ln(r, ln_scale(r), n)
}

/// ln r for [`pow_from_ln`]: −∞ at r ≤ 0.
#[inline]
fn ln_scale(r: f64) -> f64 {
    if r > 0.0 {
        r.ln()
    } else {
        f64::NEG_INFINITY
    }
}

/// [`pow_scale`] from `ln_r` = [`ln_scale`]`(r)`, so that several powers of one r share it.
#[inline]
fn pow_from_ln(r: f64, ln_r: f64, n: f64) -> f64 {
    if n == 0.0 {
        1.0
    } else if n == 1.0 {
        r.max(0.0)
    } else if n == 0.5 {
        r.max(0.0).sqrt()
    } else {
        (n * ln_r).exp()
    }
}

/// Rotational capacity T_cap, N·m, in the bit's torque mode, with plate-normal load
/// `plate_normal_n` (P1 in the reference closure).
///
/// In [`TorqueMode::Reaction`], while the translation is stuck the P2-P4 terms are scaled by
/// clamp(F cos α, 0, R_cap)/R_cap (docs/model.md §5).
#[inline]
pub fn rotation_capacity_n_m(
    f: &SoilForces,
    c: &BitConstants,
    plate: &GuidingPlate,
    propulsion_n: f64,
    plate_normal_n: f64,
    translation_stuck: bool,
) -> f64 {
    let drive = match (c.torque_mode, translation_stuck) {
        (TorqueMode::Reaction, true) => propulsion_n * plate.guiding_angle_rad.cos(),
        _ => 0.0,
    };
    rotation_capacity_from_drive_n_m(f, c, drive, plate_normal_n, translation_stuck)
}

/// [`rotation_capacity_n_m`] with the propulsion's along-plate part F cos α,
/// `drive_force_n`, computed once per stage: the same value, bit for bit, without a `cos`
/// per evaluation (the compiler hoists it out of the branch that needs it).
#[inline]
pub fn rotation_capacity_from_drive_n_m(
    f: &SoilForces,
    c: &BitConstants,
    drive_force_n: f64,
    plate_normal_n: f64,
    translation_stuck: bool,
) -> f64 {
    let w = match (c.torque_mode, translation_stuck) {
        (TorqueMode::Reaction, true) => {
            let cap = f.translation_capacity_n();
            if cap > 0.0 {
                drive_force_n.clamp(0.0, cap) / cap
            } else {
                0.0
            }
        }
        _ => 1.0,
    };
    f.rotation_capacity_weighted(c, plate_normal_n, w)
}

/// The mobilised plate reaction N = clamp(λ + k_s r^nks A |θ| L/2, 0, P1), N (docs/model.md §13).
#[inline]
pub fn mobilised_plate_reaction_n(
    f: &SoilForces,
    c: &BitConstants,
    plate: &GuidingPlate,
    lambda_n: f64,
    theta_rad: f64,
) -> f64 {
    let modulus = winkler_area_modulus_n_m(c, plate, pow_scale(f.r, c.n_ks));
    mobilised_reaction_from_modulus(f, c, modulus, lambda_n, theta_rad)
}

/// The Winkler term's depth-dependent factor k_s r^nks A, N/m, from r^nks.
#[inline]
pub fn winkler_area_modulus_n_m(c: &BitConstants, plate: &GuidingPlate, r_pow_nks: f64) -> f64 {
    c.winkler_modulus_pa_m * r_pow_nks * plate.area_m2
}

/// [`mobilised_plate_reaction_n`] from k_s r^nks A ([`winkler_area_modulus_n_m`]), evaluated in
/// the same order, so bit for bit the same.
#[inline]
pub fn mobilised_reaction_from_modulus(
    f: &SoilForces,
    c: &BitConstants,
    modulus_n_m: f64,
    lambda_n: f64,
    theta_rad: f64,
) -> f64 {
    let winkler = modulus_n_m * theta_rad.abs() * 0.5 * c.plate_length_m;
    (lambda_n + winkler).clamp(0.0, f.p1_n)
}

/// Drill-pipe torque M = k_MS g(α) r^nM S − k_Mθ θ, N·m (docs/model.md §4).
///
/// The translation bends the pipe; the bit's rotation relieves it.
#[inline]
pub fn pipe_torque_n_m(
    c: &BitConstants,
    plate: &GuidingPlate,
    r: f64,
    s_m: f64,
    theta_rad: f64,
) -> f64 {
    pipe_torque_scaled_n_m(c, plate, pow_scale(r, c.n_m), s_m, theta_rad)
}

/// [`pipe_torque_n_m`] from r^nM.
#[inline]
pub fn pipe_torque_scaled_n_m(
    c: &BitConstants,
    plate: &GuidingPlate,
    r_pow_nm: f64,
    s_m: f64,
    theta_rad: f64,
) -> f64 {
    let g = match c.pipe_law {
        PipeLaw::Path => 1.0,
        PipeLaw::Lateral => plate.guiding_angle_rad.sin() / 0.5,
    };
    c.k_ms_n * g * r_pow_nm * s_m - c.k_mtheta_n_m_rad * theta_rad
}

/// Drive torque T_d = F L/2 + M, N·m (Eq. 18, deflection sense positive).
#[inline]
pub fn drive_torque_n_m(c: &BitConstants, propulsion_n: f64, pipe_torque_n_m: f64) -> f64 {
    propulsion_n * 0.5 * c.plate_length_m + pipe_torque_n_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::soil::PassiveCoefficient;
    use approx::assert_relative_eq;

    fn plate() -> GuidingPlate {
        GuidingPlate {
            guiding_angle_rad: 30f64.to_radians(),
            area_m2: 0.025,
        }
    }

    /// Hand calculation for the paper-a soil at H = 1.2 m, S = 0.1 m, θ = 0.1 rad with the
    /// V1 constants:
    ///   σ = 19000·1.2 + 30000 = 52800 Pa, r = 52800/49000 = 1.077551
    ///   P1 = 52800·0.025 = 1320 N
    ///   P2 = 0.1387·0.025/0.75 · [19000·1.2·(1 + 3 tan19°) + 30000]
    ///      = 0.00462333 · [22800·2.0329828 + 30000] = 0.00462333 · 76352.009 = 353.0008 N
    ///   P3 = 52800 · 0.0625 · 0.01 = 33 N
    ///   P4 = 27700 · 0.1 = 2770 N (n4 = 0)
    ///   P5 = √1.077551 · 50000 · 0.01 = 1.038052 · 500 = 519.026 N
    #[test]
    fn p1_to_p5_hand_calculation() {
        let soil = Soil::preset("paper-a").unwrap();
        let c = BitConstants::V1;
        let f = SoilForces::at(&soil, &c, &plate(), 1.2, 0.1, -0.1);
        assert_relative_eq!(f.sigma_pa, 52_800.0, max_relative = 1e-14);
        assert_relative_eq!(f.p1_n, 1320.0, max_relative = 1e-14);
        let tan19 = 19f64.to_radians().tan();
        let p2 = 0.1387 * 0.025 / 0.75 * (22_800.0 * (1.0 + 3.0 * tan19) + 30_000.0);
        assert_relative_eq!(f.p2_n, p2, max_relative = 1e-13);
        assert_relative_eq!(f.p2_n, 353.0008, max_relative = 1e-6);
        assert_relative_eq!(f.p3_n, 33.0, max_relative = 1e-13);
        assert_relative_eq!(f.p4_n, 2770.0, max_relative = 1e-13);
        assert_relative_eq!(f.p5_n, 519.026, max_relative = 1e-5);
    }

    /// IV.A's published starting P1 of 1225 N is σ(H0 = 1 m)·A with K_p = 1 (docs/model.md §8), and
    /// P2 at the start is 317.3 N.
    #[test]
    fn paper_initial_forces() {
        let soil = Soil::preset("paper-a").unwrap();
        let f = SoilForces::at(&soil, &BitConstants::V1, &plate(), 1.0, 0.0, 0.0);
        assert_relative_eq!(f.p1_n, 1225.0, max_relative = 1e-14);
        assert_relative_eq!(f.p2_n, 317.2840, max_relative = 1e-6);
        assert_eq!(f.p4_n, 0.0);
        assert_eq!(f.p5_n, 0.0);
    }

    #[test]
    fn rankine_soil_uses_eq10() {
        let soil = Soil {
            kp: PassiveCoefficient::Rankine,
            ..Soil::preset("paper-a").unwrap()
        };
        let kp = soil.kp();
        let f = SoilForces::at(&soil, &BitConstants::V1, &plate(), 1.0, 0.0, 0.0);
        assert_relative_eq!(
            f.p1_n,
            (19_000.0 * kp + 30_000.0 * kp.sqrt()) * 0.025,
            max_relative = 1e-14
        );
    }

    #[test]
    fn compaction_clamps_negative_translation() {
        let soil = Soil::preset("paper-a").unwrap();
        let f = SoilForces::at(&soil, &BitConstants::V1, &plate(), 1.0, -0.2, 0.0);
        assert_eq!(f.p4_n, 0.0);
    }

    /// General exponents through [`DepthScales`], by hand at σ = 98 000 Pa (r = 2):
    ///   r^0.75 = 1.681793, r^1.5 = 2.828427, r^1.25 = 2.378414, r^2 = 4, r^0.5 = 1.414214;
    ///   P4 = 1.681793 · 27700 · 0.1 = 4658.566 N; P5 = 2.828427 · 50000 · 0.01 = 1414.214 N;
    ///   M = 600 · 2.378414 · 0.1 − 3000 · 0.1 = −157.295 N·m;
    ///   k_s r^nks A = 1e6 · 1.414214 · 0.025 = 35355.34 N/m, so with λ = 100 N and θ = 0.1:
    ///   N = 100 + 35355.34 · 0.1 · 0.2 = 807.1068 N, and P1 = 98 000 · 0.025 = 2450 N caps it.
    #[test]
    fn depth_scales_and_mobilised_reaction_by_hand() {
        let c = BitConstants {
            n4: 0.75,
            n5: 1.5,
            n_m: 1.25,
            n_q: 2.0,
            n_ks: 0.5,
            winkler_modulus_pa_m: 1e6,
            ..BitConstants::V1
        };
        let sc = DepthScales::new(&c, 98_000.0);
        assert_relative_eq!(sc.r, 2.0, max_relative = 1e-15);
        assert_relative_eq!(sc.p4, 1.681_792_830_507_429, max_relative = 1e-14);
        assert_relative_eq!(sc.p5, 2.828_427_124_746_19, max_relative = 1e-14);
        assert_relative_eq!(sc.pipe, 2.378_414_230_005_442, max_relative = 1e-14);
        assert_relative_eq!(sc.viscosity, 4.0, max_relative = 1e-15);
        assert_relative_eq!(sc.winkler, std::f64::consts::SQRT_2, max_relative = 1e-15);

        let soil = SoilCoefficients {
            unit_weight_n_m3: 0.0,
            kp: 1.0,
            cohesion_term_pa: 98_000.0,
            friction_factor: 1.0,
        };
        let pc = PlateCoefficients::new(&c, &plate());
        let f = SoilForces::from_scales(&soil, &c, &pc, 1.0, &sc, 0.1, 0.1);
        assert_eq!(
            f,
            SoilForces::from_coefficients(&soil, &c, &pc, 1.0, 0.1, 0.1)
        );
        assert_relative_eq!(f.p4_n, 4_658.566_140_505_578, max_relative = 1e-12);
        assert_relative_eq!(f.p5_n, 1_414.213_562_373_095, max_relative = 1e-12);
        assert_relative_eq!(
            pipe_torque_scaled_n_m(&c, &plate(), sc.pipe, 0.1, 0.1),
            pipe_torque_n_m(&c, &plate(), sc.r, 0.1, 0.1),
            max_relative = 1e-15
        );
        assert_relative_eq!(
            pipe_torque_n_m(&c, &plate(), sc.r, 0.1, 0.1),
            -157.295_146_199_673_5,
            max_relative = 1e-12
        );
        let k = winkler_area_modulus_n_m(&c, &plate(), sc.winkler);
        assert_relative_eq!(k, 35_355.339_059_327_38, max_relative = 1e-12);
        let n = mobilised_plate_reaction_n(&f, &c, &plate(), 100.0, -0.1);
        assert_relative_eq!(n, 807.106_781_186_547_6, max_relative = 1e-12);
        assert_eq!(
            mobilised_reaction_from_modulus(&f, &c, k, 100.0, -0.1).to_bits(),
            n.to_bits()
        );
        // capped by P1 = 2450 N, floored at 0
        assert_eq!(
            mobilised_plate_reaction_n(&f, &c, &plate(), 5000.0, 0.1),
            f.p1_n
        );
        assert_eq!(
            mobilised_plate_reaction_n(&f, &c, &plate(), -5000.0, 0.1),
            0.0
        );
    }

    #[test]
    fn pipe_torque_and_capacity() {
        let c = BitConstants::V1;
        let p = plate();
        // r = 1: M = 600·0.1 − 3000·0.02 = 0
        assert_relative_eq!(
            pipe_torque_n_m(&c, &p, 1.0, 0.1, 0.02),
            0.0,
            epsilon = 1e-12
        );
        let lateral = BitConstants {
            pipe_law: PipeLaw::Lateral,
            ..c
        };
        // g(30°) = 1
        assert_relative_eq!(
            pipe_torque_n_m(&lateral, &p, 1.0, 0.1, 0.0),
            60.0,
            max_relative = 1e-12
        );
        assert_relative_eq!(
            drive_torque_n_m(&c, 3000.0, 10.0),
            610.0,
            max_relative = 1e-14
        );

        let soil = Soil::preset("paper-a").unwrap();
        let f = SoilForces::at(&soil, &c, &p, 1.0, 0.05, 0.1);
        let full = f.p1_n * 0.2 + f.p2_n * 0.01 + (f.p3_n + f.p4_n) * 0.005 + f.p5_n * 0.2;
        assert_relative_eq!(
            rotation_capacity_n_m(&f, &c, &p, 3000.0, f.p1_n, true),
            full,
            max_relative = 1e-14
        );
        let reaction = BitConstants {
            torque_mode: TorqueMode::Reaction,
            ..c
        };
        // F cos α = 2598 N exceeds R_cap, so the weight clamps to 1.
        assert_relative_eq!(
            rotation_capacity_n_m(&f, &reaction, &p, 3000.0, f.p1_n, true),
            full,
            max_relative = 1e-14
        );
        // F = 0: the blade terms vanish while stuck.
        assert_relative_eq!(
            rotation_capacity_n_m(&f, &reaction, &p, 0.0, f.p1_n, true),
            f.p1_n * 0.2 + f.p5_n * 0.2,
            max_relative = 1e-14
        );
    }
}
