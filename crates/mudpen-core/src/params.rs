//! Model constants, the guiding plate, and closure options (MODEL.md §3-§5, §8).
//!
//! The paper gives none of these constants; the defaults are the reference set V1 of MODEL.md
//! §8, which the verification cases of §11 use. Every field carries its unit in its name.

use crate::error::ParamError;

/// The drill-pipe bending law g(α) of the pipe torque M (MODEL.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PipeLaw {
    /// g = 1: the bending follows the translation along the path.
    Path,
    /// g = sin α / sin 30°: the bending is set by the lateral offset S sin α.
    Lateral,
}

/// How the P2-P4 terms enter the soil's resisting-torque capacity (MODEL.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TorqueMode {
    /// The P2-P4 terms always use the formula values.
    Capacity,
    /// While the translation is stuck the P2-P4 terms are scaled by
    /// clamp(F cos α, 0, R_cap) / R_cap: the soil only carries the reaction it is asked for.
    Reaction,
}

/// How the plate-normal load enters the soil's resisting-torque capacity (MODEL.md §13).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlateReaction {
    /// The reference closure: the Rankine P1 always acts in full, P1·L/2.
    Rankine,
    /// The mobilised reaction N = min(λ + k_s r^nks A |θ| L/2, P1) replaces P1: the plate slides
    /// along itself, so it carries only the normal load equilibrium needs (λ, the channel
    /// constraint force), plus the Winkler reaction that a rotation θ about G mobilises by
    /// pushing the plate centroid θ·L/2 into the soil. The Rankine P1 is its limit.
    Mobilised,
}

/// How the deflection rate follows from the moment balance (MODEL.md §13).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotationModel {
    /// The reference: I_y q̇ = T_d − T_r, q integrated.
    Inertial,
    /// The inertia-free limit of viscous rotation: while sliding, q is the rate at which
    /// c_q r^nq q balances T_d − sign(q)·T_cap. Not stiff, so it is the fast path with viscous
    /// rotation. Needs c_q > 0 and a CG at G (x_G = z_G = 0).
    QuasiStatic,
}

/// Constants of the bit, the drill pipe and the compaction laws.
///
/// Defaults are MODEL.md §8's reference set V1, chosen to reproduce the verification cases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BitConstants {
    /// Bit mass m, kg (> 0). Default 36 kg: IV.D's peak speed over travel (13.9 s⁻¹) with the
    /// 2.8·10⁴ N/m P4 spring.
    pub mass_kg: f64,
    /// Pitch moment of inertia I_y about G, kg·m² (> 0). Default 900 kg·m²: not physical, it
    /// only reproduces the paper's slow rotation under the reference closure (MODEL.md §8).
    pub pitch_inertia_kg_m2: f64,
    /// Centre-of-gravity offset x_G along the bit axis, m. Default 0.
    pub cg_x_m: f64,
    /// Centre-of-gravity offset z_G across the bit axis, m. Default 0.
    pub cg_z_m: f64,
    /// Guiding-plate length L, m (> 0). Default 0.4 m.
    pub plate_length_m: f64,
    /// Blade thickness h, m (> 0). Default 0.01 m.
    pub blade_thickness_m: f64,
    /// Steel-soil friction coefficient μ (≥ 0). Default 0.1387, pinned by IV.A's 1412 N / 387 N.
    pub friction_coefficient: f64,
    /// k1 of P4 = r^n4 (k1 S³ + k2 S² + k3 S), N/m³. Default 0.
    pub k1_n_m3: f64,
    /// k2 of P4, N/m². Default 0.
    pub k2_n_m2: f64,
    /// k3 of P4, N/m. Default 27 700 N/m (IV.D's linear spring).
    pub k3_n_m: f64,
    /// Soil-scaling exponent n4 of P4. Default 0.
    pub n4: f64,
    /// c1 of P5 = r^n5 (c2 θ² + c1 |θ|), N/rad. Default 0.
    pub c1_n_rad: f64,
    /// c2 of P5, N/rad². Default 50 000.
    pub c2_n_rad2: f64,
    /// Soil-scaling exponent n5 of P5. Default 0.5.
    pub n5: f64,
    /// Pipe bending stiffness k_MS of M = k_MS g(α) r^nM S − k_Mθ θ, N·m/m. Default 600.
    pub k_ms_n: f64,
    /// Pipe relief stiffness k_Mθ, N·m/rad. Default 3000.
    pub k_mtheta_n_m_rad: f64,
    /// Soil-scaling exponent nM of the pipe torque. Default 0.5.
    pub n_m: f64,
    /// Pipe bending law. Default [`PipeLaw::Path`].
    pub pipe_law: PipeLaw,
    /// Torque mode. Default [`TorqueMode::Capacity`].
    pub torque_mode: TorqueMode,
    /// Viscous rotational soil resistance c_q of T_r = T_cap·sign(q) + c_q r^nq q while the
    /// rotation slides, N·m·s/rad (≥ 0). Default 0: the reference (rate-independent) closure.
    /// Underwater mud is rate-sensitive, close to a Bingham material (MODEL.md §13).
    pub rotation_viscosity_n_m_s_rad: f64,
    /// Soil-scaling exponent nq of the viscous term. Default 0.
    pub n_q: f64,
    /// Creep-stop rate q_ε, rad/s (> 0). With c_q > 0 a sliding rotation ends when |q| falls
    /// below q_ε after having exceeded it, and a stuck one restarts only if its quasi-static
    /// creep rate (|T_req| − T_cap)/c_q would exceed q_ε. Default 2·10⁻⁵ rad/s: dividing it by
    /// 10 moves final angles by < 0.001° (MODEL.md §13). Unused when c_q = 0.
    pub creep_rate_rad_s: f64,
    /// Plate-normal load in the moment. Default [`PlateReaction::Rankine`].
    pub plate_reaction: PlateReaction,
    /// Winkler modulus k_s of the mobilised plate reaction, Pa/m (≥ 0). Default 0.
    pub winkler_modulus_pa_m: f64,
    /// Soil-scaling exponent nks of the Winkler modulus. Default 0.
    pub n_ks: f64,
    /// Rotation model. Default [`RotationModel::Inertial`].
    pub rotation_model: RotationModel,
}

impl Default for BitConstants {
    fn default() -> Self {
        Self::V1
    }
}

impl BitConstants {
    /// MODEL.md §8's reference constants V1.
    pub const V1: Self = Self {
        mass_kg: 36.0,
        pitch_inertia_kg_m2: 900.0,
        cg_x_m: 0.0,
        cg_z_m: 0.0,
        plate_length_m: 0.4,
        blade_thickness_m: 0.01,
        friction_coefficient: 0.1387,
        k1_n_m3: 0.0,
        k2_n_m2: 0.0,
        k3_n_m: 27_700.0,
        n4: 0.0,
        c1_n_rad: 0.0,
        c2_n_rad2: 50_000.0,
        n5: 0.5,
        k_ms_n: 600.0,
        k_mtheta_n_m_rad: 3000.0,
        n_m: 0.5,
        pipe_law: PipeLaw::Path,
        torque_mode: TorqueMode::Capacity,
        rotation_viscosity_n_m_s_rad: 0.0,
        n_q: 0.0,
        creep_rate_rad_s: 2e-5,
        plate_reaction: PlateReaction::Rankine,
        winkler_modulus_pa_m: 0.0,
        n_ks: 0.0,
        rotation_model: RotationModel::Inertial,
    };

    /// Checks every constant's range; names use scenario spelling under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        let pos: [(&str, f64); 4] = [
            ("mass_kg", self.mass_kg),
            ("pitch_inertia_kg_m2", self.pitch_inertia_kg_m2),
            ("plate_length_m", self.plate_length_m),
            ("blade_thickness_m", self.blade_thickness_m),
        ];
        for (k, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::new(
                    format!("{prefix}.{k}"),
                    v,
                    "a finite value > 0",
                ));
            }
        }
        let nonneg: [(&str, f64); 10] = [
            (
                "rotation_viscosity_n_m_s_rad",
                self.rotation_viscosity_n_m_s_rad,
            ),
            ("winkler_modulus_pa_m", self.winkler_modulus_pa_m),
            ("friction_coefficient", self.friction_coefficient),
            ("k1_n_m3", self.k1_n_m3),
            ("k2_n_m2", self.k2_n_m2),
            ("k3_n_m", self.k3_n_m),
            ("c1_n_rad", self.c1_n_rad),
            ("c2_n_rad2", self.c2_n_rad2),
            ("k_ms_n", self.k_ms_n),
            ("k_mtheta_n_m_rad", self.k_mtheta_n_m_rad),
        ];
        for (k, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError::new(
                    format!("{prefix}.{k}"),
                    v,
                    "a finite value >= 0",
                ));
            }
        }
        let exps: [(&str, f64); 5] = [
            ("n4", self.n4),
            ("n5", self.n5),
            ("n_m", self.n_m),
            ("n_q", self.n_q),
            ("n_ks", self.n_ks),
        ];
        for (k, v) in exps {
            if !(v.is_finite() && (0.0..=4.0).contains(&v)) {
                return Err(ParamError::new(
                    format!("{prefix}.{k}"),
                    v,
                    "a soil-scaling exponent in [0, 4]",
                ));
            }
        }
        if !(self.creep_rate_rad_s.is_finite() && self.creep_rate_rad_s > 0.0) {
            return Err(ParamError::new(
                format!("{prefix}.creep_rate_rad_s"),
                self.creep_rate_rad_s,
                "a finite creep-stop rate > 0 rad/s",
            ));
        }
        if self.rotation_model == RotationModel::QuasiStatic {
            if self.rotation_viscosity_n_m_s_rad <= 0.0 {
                return Err(ParamError::new(
                    format!("{prefix}.rotation_viscosity_n_m_s_rad"),
                    self.rotation_viscosity_n_m_s_rad,
                    "a viscosity > 0 with rotation_model = \"quasi-static\"",
                ));
            }
            for (k, v) in [("cg_x_m", self.cg_x_m), ("cg_z_m", self.cg_z_m)] {
                if v != 0.0 {
                    return Err(ParamError::new(
                        format!("{prefix}.{k}"),
                        v,
                        "0 with rotation_model = \"quasi-static\" (the inertia-free limit needs the CG at G)",
                    ));
                }
            }
        }
        for (k, v) in [("cg_x_m", self.cg_x_m), ("cg_z_m", self.cg_z_m)] {
            if !(v.is_finite() && v.abs() <= self.plate_length_m * 10.0) {
                return Err(ParamError::new(
                    format!("{prefix}.{k}"),
                    v,
                    "a finite offset within 10 plate lengths of G",
                ));
            }
        }
        Ok(())
    }
}

/// The guiding plate: its angle α and area A = L·B (MODEL.md §2, §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuidingPlate {
    /// Guiding angle α, rad, in (0, π/2).
    pub guiding_angle_rad: f64,
    /// Plate area A, m² (> 0). A change of area keeps L and changes the width B.
    pub area_m2: f64,
}

impl GuidingPlate {
    /// Checks the ranges.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        let a = self.guiding_angle_rad;
        if !(a.is_finite() && a > 0.0 && a < std::f64::consts::FRAC_PI_2) {
            return Err(ParamError::new(
                format!("{prefix}.guiding_angle_deg"),
                a.to_degrees(),
                "a guiding angle in (0, 90) degrees",
            ));
        }
        if !(self.area_m2.is_finite() && self.area_m2 > 0.0) {
            return Err(ParamError::new(
                format!("{prefix}.area_m2"),
                self.area_m2,
                "a finite plate area > 0 m^2",
            ));
        }
        Ok(())
    }
}

/// The numeric constants of [`BitConstants`] by scenario key (the `[bit]` table), for
/// calibration, sensitivities and ensembles that address constants by name.
pub const NUMERIC_KEYS: [&str; 22] = [
    "mass_kg",
    "pitch_inertia_kg_m2",
    "cg_x_m",
    "cg_z_m",
    "plate_length_m",
    "blade_thickness_m",
    "friction_coefficient",
    "k1_n_m3",
    "k2_n_m2",
    "k3_n_m",
    "n4",
    "c1_n_rad",
    "c2_n_rad2",
    "n5",
    "k_ms_n",
    "k_mtheta_n_m_rad",
    "n_m",
    "rotation_viscosity_n_m_s_rad",
    "n_q",
    "creep_rate_rad_s",
    "winkler_modulus_pa_m",
    "n_ks",
];

impl BitConstants {
    fn field_mut(&mut self, key: &str) -> Option<&mut f64> {
        Some(match key {
            "mass_kg" => &mut self.mass_kg,
            "pitch_inertia_kg_m2" => &mut self.pitch_inertia_kg_m2,
            "cg_x_m" => &mut self.cg_x_m,
            "cg_z_m" => &mut self.cg_z_m,
            "plate_length_m" => &mut self.plate_length_m,
            "blade_thickness_m" => &mut self.blade_thickness_m,
            "friction_coefficient" => &mut self.friction_coefficient,
            "k1_n_m3" => &mut self.k1_n_m3,
            "k2_n_m2" => &mut self.k2_n_m2,
            "k3_n_m" => &mut self.k3_n_m,
            "n4" => &mut self.n4,
            "c1_n_rad" => &mut self.c1_n_rad,
            "c2_n_rad2" => &mut self.c2_n_rad2,
            "n5" => &mut self.n5,
            "k_ms_n" => &mut self.k_ms_n,
            "k_mtheta_n_m_rad" => &mut self.k_mtheta_n_m_rad,
            "n_m" => &mut self.n_m,
            "rotation_viscosity_n_m_s_rad" => &mut self.rotation_viscosity_n_m_s_rad,
            "n_q" => &mut self.n_q,
            "creep_rate_rad_s" => &mut self.creep_rate_rad_s,
            "winkler_modulus_pa_m" => &mut self.winkler_modulus_pa_m,
            "n_ks" => &mut self.n_ks,
            _ => return None,
        })
    }

    /// The value of a numeric constant by its `[bit]` key, or `None` for an unknown key.
    ///
    /// ```
    /// use mudpen_core::params::BitConstants;
    /// assert_eq!(BitConstants::V1.get("k3_n_m"), Some(27_700.0));
    /// ```
    pub fn get(&self, key: &str) -> Option<f64> {
        let mut copy = *self;
        copy.field_mut(key).map(|v| *v)
    }

    /// Sets a numeric constant by its `[bit]` key and re-validates the set.
    pub fn set(&mut self, key: &str, value: f64) -> Result<(), ParamError> {
        let mut next = *self;
        match next.field_mut(key) {
            Some(v) => *v = value,
            None => {
                return Err(ParamError::new(
                    format!("bit.{key}"),
                    value,
                    "a known constant key",
                ))
            }
        }
        next.validate("bit")?;
        *self = next;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_numeric_key_round_trips() {
        for key in NUMERIC_KEYS {
            let mut c = BitConstants::V1;
            let v = c.get(key).unwrap_or_else(|| panic!("{key}"));
            c.set(key, v * 0.5 + 0.25).unwrap();
            assert_eq!(c.get(key), Some(v * 0.5 + 0.25), "{key}");
        }
        let mut c = BitConstants::V1;
        assert!(c.set("mass_kg", -1.0).is_err());
        assert_eq!(
            c,
            BitConstants::V1,
            "a rejected set leaves the constants unchanged"
        );
        assert!(c.set("nope", 1.0).is_err());
    }
}
