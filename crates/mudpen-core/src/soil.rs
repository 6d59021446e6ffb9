//! Seabed soil: the Rankine passive state (paper Eqs. 10-13) and the layered seabed.
//!
//! This module owns the soil description (cohesion C, unit weight γ, internal friction angle φ,
//! passive pressure coefficient K_p), the passive stress σ(H) = γ H K_p + 2 C √K_p at a depth H,
//! the presets of the paper's Section IV, and the layered seabed with its scheduled geology
//! changes (study IV.B). It is hand-written because it is the paper's own soil law; no crate
//! models it.

use crate::error::ParamError;
use crate::params::Interval;

/// Reference passive stress σ_ref = 49 kPa: the paper-a soil at H = 1 m (docs/model.md §3).
///
/// The compaction resistances and the pipe torque scale with r = σ(H)/σ_ref.
pub const SIGMA_REF_PA: f64 = 49_000.0;

/// How the passive pressure coefficient K_p is obtained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PassiveCoefficient {
    /// K_p = tan²(45° + φ/2), the Rankine value of Eq. (10).
    Rankine,
    /// A stated value. The paper states K_p = 1 for its IV.A soil although Eq. (10) gives 1.97.
    Value(f64),
}

/// One soil: cohesion, unit weight, internal friction angle and passive pressure coefficient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Soil {
    /// Cohesion C, Pa. Must be ≥ 0.
    pub cohesion_pa: f64,
    /// Unit weight ("severity") γ, N/m³. Must be > 0; 19 kN/m³ is the paper's value.
    pub unit_weight_n_m3: f64,
    /// Internal friction angle φ, rad, in [0, π/2).
    pub friction_angle_rad: f64,
    /// Passive pressure coefficient rule.
    pub kp: PassiveCoefficient,
}

/// The soil presets of the paper (docs/model.md §2), all with K_p = 1.
pub const PRESET_NAMES: [&str; 4] = ["paper-a", "soft", "middle", "hard"];

impl Soil {
    /// Builds a soil, rejecting non-physical values. `prefix` is the key path used in errors.
    ///
    /// ```
    /// use mudpen_core::soil::{Soil, PassiveCoefficient};
    /// let s = Soil::new(15e3, 19e3, 19f64.to_radians(), PassiveCoefficient::Value(1.0), "soil").unwrap();
    /// assert_eq!(s.passive_stress_pa(1.0), 49_000.0);
    /// ```
    pub fn new(
        cohesion_pa: f64,
        unit_weight_n_m3: f64,
        friction_angle_rad: f64,
        kp: PassiveCoefficient,
        prefix: &str,
    ) -> Result<Self, ParamError> {
        let soil = Self {
            cohesion_pa,
            unit_weight_n_m3,
            friction_angle_rad,
            kp,
        };
        soil.validate(prefix)?;
        Ok(soil)
    }

    /// Valid cohesion C, Pa: 0 (a cohesionless sand) to 10 MPa, beyond the stiffest clays
    /// (about 1 MPa) and into soft rock.
    pub const COHESION_PA: Interval = Interval::closed(0.0, 1e7);
    /// Valid unit weight γ, N/m³: 1 kN/m³ (an extremely loose, buoyant mud) to 30 kN/m³
    /// (denser than any soil mineral mix).
    pub const UNIT_WEIGHT_N_M3: Interval = Interval::closed(1e3, 3e4);
    /// Valid stated passive pressure coefficient K_p: > 0 up to 100, beyond Rankine's
    /// tan²(45° + φ/2) for any φ < 80°.
    pub const KP: Interval = Interval::open_closed(0.0, 100.0);

    /// Checks the physical ranges; `prefix` names the soil in the error.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        self.validate_with(&|| prefix.to_owned())
    }

    /// [`Self::validate`] with the prefix built only for an error (a valid soil, the usual
    /// case, formats nothing).
    pub(crate) fn validate_with(&self, prefix: &dyn Fn() -> String) -> Result<(), ParamError> {
        Self::COHESION_PA.check_with(
            || format!("{}.cohesion_pa", prefix()),
            self.cohesion_pa,
            "Pa",
        )?;
        Self::UNIT_WEIGHT_N_M3.check_with(
            || format!("{}.unit_weight_n_m3", prefix()),
            self.unit_weight_n_m3,
            "N/m³",
        )?;
        let phi = self.friction_angle_rad;
        if !(phi.is_finite() && (0.0..std::f64::consts::FRAC_PI_2).contains(&phi)) {
            return Err(ParamError::new(
                format!("{}.friction_angle_deg", prefix()),
                phi.to_degrees(),
                "an internal friction angle in [0, 90) degrees",
            ));
        }
        if let PassiveCoefficient::Value(kp) = self.kp {
            if !Self::KP.contains(kp) {
                return Err(ParamError::new(
                    format!("{}.kp", prefix()),
                    kp,
                    "a passive pressure coefficient in (0, 100], or \"rankine\"",
                ));
            }
        }
        Ok(())
    }

    /// A preset of the paper's Section IV by name (`paper-a`, `soft`, `middle`, `hard`).
    ///
    /// The paper gives no γ for the IV.E soils; 19 kN/m³ is assumed. K_p = 1 for all presets,
    /// because Eq. (10) fitted the paper's forces much worse (docs/model.md §2).
    pub fn preset(name: &str) -> Option<Self> {
        let (c, phi_deg) = match name {
            "paper-a" => (15_000.0, 19.0),
            "soft" => (2_000.0, 36.0),
            "middle" => (50_000.0, 25.0),
            "hard" => (100_000.0, 16.0),
            _ => return None,
        };
        Some(Self {
            cohesion_pa: c,
            unit_weight_n_m3: 19_000.0,
            friction_angle_rad: f64::to_radians(phi_deg),
            kp: PassiveCoefficient::Value(1.0),
        })
    }

    /// The passive pressure coefficient K_p (Eq. 10 or the stated value).
    #[inline]
    pub fn kp(&self) -> f64 {
        match self.kp {
            PassiveCoefficient::Rankine => {
                let t = (std::f64::consts::FRAC_PI_4 + 0.5 * self.friction_angle_rad).tan();
                t * t
            }
            PassiveCoefficient::Value(v) => v,
        }
    }

    /// Passive stress σ(H) = γ H K_p + 2 C √K_p, Pa, at depth `depth_m` below the seabed
    /// (the corrected bracket of Eqs. 11 and 13).
    #[inline]
    pub fn passive_stress_pa(&self, depth_m: f64) -> f64 {
        let kp = self.kp();
        self.unit_weight_n_m3 * depth_m * kp + 2.0 * self.cohesion_pa * kp.sqrt()
    }

    /// The bracket of Eq. (12): γ H (K_p + 3 tan φ) + 2 C √K_p, Pa.
    #[inline]
    pub fn friction_stress_pa(&self, depth_m: f64) -> f64 {
        let kp = self.kp();
        self.unit_weight_n_m3 * depth_m * (kp + 3.0 * self.friction_angle_rad.tan())
            + 2.0 * self.cohesion_pa * kp.sqrt()
    }
}

/// A soil layer of a layered seabed, from `top_depth_m` down to the next layer's top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layer {
    /// Depth of the layer's top below the seabed, m. The first layer's top must be 0.
    pub top_depth_m: f64,
    /// The layer's soil.
    pub soil: Soil,
}

/// A scheduled geology change (paper IV.B): at `time_s` the whole seabed is replaced.
#[derive(Debug, Clone, PartialEq)]
pub struct GeologyChange {
    /// Time of the change since the stage start, s (> 0).
    pub time_s: f64,
    /// The layers in force after the change.
    pub layers: Vec<Layer>,
}

/// A layered seabed with optional geology changes in time.
#[derive(Debug, Clone, PartialEq)]
pub struct Seabed {
    /// Layers, top first, with strictly increasing top depths and the first at 0 m.
    pub layers: Vec<Layer>,
    /// Scheduled changes, strictly increasing in time.
    pub changes: Vec<GeologyChange>,
}

impl Seabed {
    /// A uniform seabed of one soil.
    pub fn uniform(soil: Soil) -> Self {
        Self {
            layers: vec![Layer {
                top_depth_m: 0.0,
                soil,
            }],
            changes: Vec::new(),
        }
    }

    /// Adds a geology change to a uniform soil at `time_s`.
    pub fn with_change(mut self, time_s: f64, soil: Soil) -> Self {
        self.changes.push(GeologyChange {
            time_s,
            layers: vec![Layer {
                top_depth_m: 0.0,
                soil,
            }],
        });
        self
    }

    /// Checks layer ordering, soils and change times.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        validate_layers_with(&self.layers, &|| format!("{prefix}.layers"))?;
        let mut last_t = 0.0;
        for (i, ch) in self.changes.iter().enumerate() {
            let p = || format!("{prefix}.geology_change[{i}]");
            if !(ch.time_s.is_finite() && ch.time_s > last_t) {
                return Err(ParamError::new(
                    format!("{}.time_s", p()),
                    ch.time_s,
                    "a finite time > 0 s, later than the previous change",
                ));
            }
            last_t = ch.time_s;
            validate_layers_with(&ch.layers, &|| format!("{}.layers", p()))?;
        }
        Ok(())
    }

    /// The layers in force at `epoch` (0 = initial, k = after the k-th change).
    #[inline]
    pub fn layers_at(&self, epoch: usize) -> &[Layer] {
        if epoch == 0 {
            &self.layers
        } else {
            &self.changes[epoch - 1].layers
        }
    }
}

/// Checks a layer list (ordering, tops, soils); `prefix` names the list (`seabed.layers`).
pub(crate) fn validate_layers(layers: &[Layer], prefix: &str) -> Result<(), ParamError> {
    validate_layers_with(layers, &|| prefix.to_owned())
}

/// [`validate_layers`] with the prefix built only for an error: a stage is validated before
/// every run, and a valid seabed (the usual case) then formats no key path.
fn validate_layers_with(layers: &[Layer], prefix: &dyn Fn() -> String) -> Result<(), ParamError> {
    if layers.is_empty() {
        return Err(ParamError::new(prefix(), 0.0, "at least one soil layer"));
    }
    let mut last = f64::NEG_INFINITY;
    for (i, layer) in layers.iter().enumerate() {
        let p = || format!("{}[{i}]", prefix());
        let top = layer.top_depth_m;
        if i == 0 && top != 0.0 {
            return Err(ParamError::new(
                format!("{}.top_depth_m", p()),
                top,
                "0 m for the first layer (the seabed)",
            ));
        }
        if !(top.is_finite() && top > last) {
            return Err(ParamError::new(
                format!("{}.top_depth_m", p()),
                top,
                "a finite depth, deeper than the layer above",
            ));
        }
        last = top;
        layer.soil.validate_with(&p)?;
    }
    Ok(())
}

/// Index of the layer containing depth `h` (the last layer whose top is ≤ h).
#[inline]
pub fn layer_index(layers: &[Layer], h: f64) -> usize {
    let mut idx = 0;
    for (i, l) in layers.iter().enumerate() {
        if l.top_depth_m <= h {
            idx = i;
        }
    }
    idx
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn rankine_kp_hand_calculation() {
        // φ = 19°: tan(45° + 9.5°)² = tan(54.5°)² = 1.40195...² = 1.96546
        let s = Soil {
            kp: PassiveCoefficient::Rankine,
            ..Soil::preset("paper-a").unwrap()
        };
        assert_relative_eq!(s.kp(), 1.965_46, max_relative = 1e-5);
        // φ = 0: K_p = 1
        let s0 = Soil {
            friction_angle_rad: 0.0,
            ..s
        };
        assert_relative_eq!(s0.kp(), 1.0, max_relative = 1e-14);
        // φ = 30°: tan(60°)² = 3
        let s30 = Soil {
            friction_angle_rad: 30f64.to_radians(),
            ..s
        };
        assert_relative_eq!(s30.kp(), 3.0, max_relative = 1e-12);
    }

    #[test]
    fn passive_stress_hand_calculation() {
        let s = Soil::preset("paper-a").unwrap();
        // 19000·1·1 + 2·15000·1 = 49000 Pa at H = 1 m: σ_ref by construction.
        assert_eq!(s.passive_stress_pa(1.0), SIGMA_REF_PA);
        // at H = 1.5 m: 28500 + 30000
        assert_relative_eq!(s.passive_stress_pa(1.5), 58_500.0, max_relative = 1e-14);
        let r = Soil {
            kp: PassiveCoefficient::Rankine,
            ..s
        };
        let kp = r.kp();
        assert_relative_eq!(
            r.passive_stress_pa(2.0),
            19_000.0 * 2.0 * kp + 30_000.0 * kp.sqrt(),
            max_relative = 1e-14
        );
    }

    #[test]
    fn rejects_non_physical_soils() {
        let p = PassiveCoefficient::Value(1.0);
        assert!(Soil::new(-1.0, 19e3, 0.3, p, "s").is_err());
        assert!(Soil::new(1.0, 0.0, 0.3, p, "s").is_err());
        let e = Soil::new(1.0, 19e3, 1.6, p, "soil").unwrap_err();
        assert_eq!(e.name, "soil.friction_angle_deg");
        assert!(Soil::new(1.0, 19e3, f64::NAN, p, "s").is_err());
        assert!(Soil::new(1.0, 19e3, 0.3, PassiveCoefficient::Value(-2.0), "s").is_err());
    }

    #[test]
    fn layer_lookup() {
        let a = Soil::preset("soft").unwrap();
        let b = Soil::preset("hard").unwrap();
        let layers = [
            Layer {
                top_depth_m: 0.0,
                soil: a,
            },
            Layer {
                top_depth_m: 1.2,
                soil: b,
            },
        ];
        assert_eq!(layer_index(&layers, 0.5), 0);
        assert_eq!(layer_index(&layers, 1.2), 1);
        assert_eq!(layer_index(&layers, 5.0), 1);
        let bad = Seabed {
            layers: vec![layers[1], layers[0]],
            changes: vec![],
        };
        assert!(bad.validate("seabed").is_err());
    }
}
