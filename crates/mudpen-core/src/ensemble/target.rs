//! Uncertain inputs of an ensemble, addressed by their scenario key path ([`Target`]).

use crate::error::ParamError;
use crate::params::key::{ParamKey, SoilProperty};
use crate::params::BitConstants;
use crate::soil::Layer;

// ---------------------------------------------------------------------------------------------
// Targets
// ---------------------------------------------------------------------------------------------

/// A soil property of a layer that an ensemble can vary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LayerProperty {
    /// Cohesion C, Pa (`cohesion_pa`).
    Cohesion,
    /// Internal friction angle φ, degrees at the edge (`friction_angle_deg`).
    FrictionAngle,
    /// Unit weight γ, N/m³ (`unit_weight_n_m3`).
    UnitWeight,
    /// Depth of the layer's top below the seabed, m (`top_depth_m`).
    TopDepth,
}

impl LayerProperty {
    /// The scenario key of the property.
    pub fn key(&self) -> &'static str {
        match self {
            Self::Cohesion => "cohesion_pa",
            Self::FrictionAngle => "friction_angle_deg",
            Self::UnitWeight => "unit_weight_n_m3",
            Self::TopDepth => "top_depth_m",
        }
    }

    /// Every property, in key order.
    pub const ALL: [Self; 4] = [
        Self::Cohesion,
        Self::FrictionAngle,
        Self::UnitWeight,
        Self::TopDepth,
    ];
}

/// An uncertain input of an ensemble, addressed by its scenario key path.
///
/// Values are in the key's unit: degrees for `friction_angle_deg`, SI otherwise.
///
/// ```
/// use mudpen_core::ensemble::{LayerProperty, Target};
/// let t = Target::parse("seabed.layers[1].top_depth_m").unwrap();
/// assert_eq!(t, Target::Layer { index: 1, property: LayerProperty::TopDepth });
/// assert_eq!(t.key(), "seabed.layers[1].top_depth_m");
/// assert_eq!(Target::parse("bit.k3_n_m").unwrap().key(), "bit.k3_n_m");
/// assert!(Target::parse("bit.nope").is_none());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// A soil property of the initial seabed's layer `index` (0 = top).
    Layer {
        /// Layer index, top first.
        index: usize,
        /// The property.
        property: LayerProperty,
    },
    /// A numeric bit constant by its `[bit]` key (one of [`crate::params::NUMERIC_KEYS`]).
    Bit(&'static str),
}

impl Target {
    /// Parses a key path of the one key space ([`ParamKey`]) that an ensemble can vary:
    /// `seabed.layers[i].{cohesion_pa, friction_angle_deg, unit_weight_n_m3, top_depth_m}`
    /// (the soil properties also as `seabed.layers[i].soil.KEY`) or `bit.KEY` with KEY in
    /// [`crate::params::NUMERIC_KEYS`].
    pub fn parse(path: &str) -> Option<Self> {
        Self::from_param_key(&path.parse().ok()?)
    }

    /// The ensemble target of a [`ParamKey`], if an ensemble can vary it (bit constants and
    /// the initial seabed's layers, but not K_p).
    pub fn from_param_key(key: &ParamKey) -> Option<Self> {
        Some(match *key {
            ParamKey::Bit(k) => Self::Bit(k.name()),
            ParamKey::LayerTop { epoch: 0, layer } => Self::Layer {
                index: layer,
                property: LayerProperty::TopDepth,
            },
            ParamKey::Soil {
                epoch: 0,
                layer,
                property,
            } => Self::Layer {
                index: layer,
                property: match property {
                    SoilProperty::Cohesion => LayerProperty::Cohesion,
                    SoilProperty::FrictionAngle => LayerProperty::FrictionAngle,
                    SoilProperty::UnitWeight => LayerProperty::UnitWeight,
                    SoilProperty::PassiveCoefficient => return None,
                },
            },
            _ => return None,
        })
    }

    /// The target in the one key space.
    pub fn param_key(&self) -> ParamKey {
        ParamKey::from_path(self.key())
    }

    /// The key path as ensemble outputs name the input (`seabed.layers[0].cohesion_pa`,
    /// `bit.k3_n_m`): the short spelling, without `.soil`, which the shipped ensemble files
    /// use and [`Target::parse`] accepts. [`Target::param_key`] gives the canonical key.
    pub fn key(&self) -> String {
        match self {
            Self::Layer { index, property } => format!("seabed.layers[{index}].{}", property.key()),
            Self::Bit(k) => format!("bit.{k}"),
        }
    }

    /// The target's value in `constants` and `layers`, in the key's unit; `None` for a layer
    /// index beyond the seabed.
    pub fn value(&self, constants: &BitConstants, layers: &[Layer]) -> Option<f64> {
        match *self {
            Self::Bit(k) => constants.get(k),
            Self::Layer { index, property } => {
                let l = layers.get(index)?;
                Some(match property {
                    LayerProperty::Cohesion => l.soil.cohesion_pa,
                    LayerProperty::FrictionAngle => l.soil.friction_angle_rad.to_degrees(),
                    LayerProperty::UnitWeight => l.soil.unit_weight_n_m3,
                    LayerProperty::TopDepth => l.top_depth_m,
                })
            }
        }
    }

    /// Sets the target to `value` (in the key's unit).
    ///
    /// A bit constant is re-validated with the whole set ([`BitConstants::set`]); a soil
    /// property is checked with its soil; a layer depth only for being finite and > 0 here,
    /// because the order of the layers is a property of the whole seabed, which the stage and
    /// bore validation check before anything is simulated.
    pub fn apply(
        &self,
        constants: &mut BitConstants,
        layers: &mut [Layer],
        value: f64,
    ) -> Result<(), ParamError> {
        match *self {
            Self::Bit(k) => constants.set(k, value),
            Self::Layer { index, property } => {
                let Some(l) = layers.get_mut(index) else {
                    return Err(ParamError::new(self.key(), value, "a layer of the seabed"));
                };
                let mut next = *l;
                match property {
                    LayerProperty::Cohesion => next.soil.cohesion_pa = value,
                    LayerProperty::FrictionAngle => {
                        next.soil.friction_angle_rad = value.to_radians()
                    }
                    LayerProperty::UnitWeight => next.soil.unit_weight_n_m3 = value,
                    LayerProperty::TopDepth => {
                        if index == 0 {
                            return Err(ParamError::new(
                                self.key(),
                                value,
                                "0 m for the first layer (the seabed): it cannot vary",
                            ));
                        }
                        if !(value.is_finite() && value > 0.0) {
                            return Err(ParamError::new(self.key(), value, "a finite depth > 0 m"));
                        }
                        next.top_depth_m = value;
                    }
                }
                next.soil
                    .validate_with(&|| format!("seabed.layers[{index}]"))?;
                *l = next;
                Ok(())
            }
        }
    }
}
