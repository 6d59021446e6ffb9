//! [`ParamKey`]: one key space for every parameter a study can address.
//!
//! Ensembles (`[[ensemble.vary]] target`), sensitivities, calibration and every
//! [`ParamError`] name a parameter by its key path in scenario
//! spelling, parsed and printed by this one type:
//!
//! | key | parameter |
//! |---|---|
//! | `bit.KEY` | a numeric bit constant ([`BitKey`]) |
//! | `stage.propulsion_n`, `stage.initial_depth_m` | propulsion F, initial depth H0 |
//! | `plate.guiding_angle_deg`, `plate.area_m2` | guiding angle α, plate area A |
//! | `seabed.layers[i].soil.PROP` | a soil property of layer i of the initial seabed |
//! | `seabed.geology_change[k].layers[i].soil.PROP` | the same after the k-th geology change |
//! | `seabed.layers[i].top_depth_m` | the depth of layer i's top |
//!
//! with PROP one of `cohesion_pa`, `friction_angle_deg`, `unit_weight_n_m3`, `kp`. The
//! `.soil` may be left out (`seabed.layers[0].cohesion_pa`, the spelling of the first
//! ensemble files); [`fmt::Display`] always writes it, [`ParamKey::short_path`] never. Any
//! other key path (a solver setting, a named soil, the wreck's geometry) is
//! [`ParamKey::Other`], kept verbatim.
//!
//! A key also reads and sets its parameter: `ParamKey::value` and `ParamKey::apply` over the
//! bit constants and the initial seabed's layers (an ensemble's inputs), `ParamKey::value_in`
//! and `ParamKey::apply_to` over a whole [`crate::stage::StageSpec`] (a sensitivity's), each in
//! the [`Units`] the caller names. They live with the stage spec (`stage::keys`), which owns
//! the types they touch.
//!
//! ```
//! use mudpen_core::params::key::{ParamKey, SoilProperty};
//! let k: ParamKey = "seabed.layers[1].cohesion_pa".parse().unwrap();
//! assert_eq!(k, ParamKey::Soil { epoch: 0, layer: 1, property: SoilProperty::Cohesion });
//! assert_eq!(k.to_string(), "seabed.layers[1].soil.cohesion_pa");
//! assert_eq!("bit.k3_n_m".parse::<ParamKey>().unwrap().to_string(), "bit.k3_n_m");
//! assert!("bit.nope".parse::<ParamKey>().is_err());
//! ```

use std::fmt;
use std::str::FromStr;

use super::BitKey;
use std::borrow::Cow;

use thiserror::Error;

/// A parameter outside its physical range, found while validating core inputs.
///
/// `name` is the parameter's key path in scenario spelling (e.g. `bit.mass_kg`), so that the
/// I/O layer can report it verbatim; see [`ParamKey`].
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{name} = {value} is not allowed: expected {expected}")]
pub struct ParamError {
    /// The parameter's key path.
    pub name: ParamKey,
    /// The rejected value, as given (SI or degrees, matching the key).
    pub value: f64,
    /// The accepted range, in words.
    pub expected: Cow<'static, str>,
}

impl ParamError {
    /// Builds a parameter error; a text key is parsed with [`ParamKey::from_path`].
    pub fn new(
        name: impl Into<ParamKey>,
        value: f64,
        expected: impl Into<Cow<'static, str>>,
    ) -> Self {
        Self {
            name: name.into(),
            value,
            expected: expected.into(),
        }
    }
}

/// A soil property that a study can address.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SoilProperty {
    /// Cohesion C, Pa (`cohesion_pa`).
    Cohesion,
    /// Internal friction angle φ, degrees at the edge (`friction_angle_deg`).
    FrictionAngle,
    /// Unit weight γ, N/m³ (`unit_weight_n_m3`).
    UnitWeight,
    /// Passive pressure coefficient K_p (`kp`).
    PassiveCoefficient,
}

impl SoilProperty {
    /// Every property, in key order.
    pub const ALL: [Self; 4] = [
        Self::Cohesion,
        Self::FrictionAngle,
        Self::UnitWeight,
        Self::PassiveCoefficient,
    ];

    /// The soil key, in scenario spelling.
    pub fn key(self) -> &'static str {
        match self {
            Self::Cohesion => "cohesion_pa",
            Self::FrictionAngle => "friction_angle_deg",
            Self::UnitWeight => "unit_weight_n_m3",
            Self::PassiveCoefficient => "kp",
        }
    }
}

/// The unit a parameter's value is read and set in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Units {
    /// The key's own unit: degrees for the `_deg` keys (`friction_angle_deg`,
    /// `plate.guiding_angle_deg`), SI otherwise. Ensembles sample in these units.
    Key,
    /// SI throughout, angles in rad. Sensitivities scale in these units.
    Si,
}

/// A parameter's key path, in scenario spelling; see the module doc.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParamKey {
    /// `bit.KEY`: a numeric bit constant.
    Bit(BitKey),
    /// `stage.propulsion_n`: propulsion F, N.
    Propulsion,
    /// `stage.initial_depth_m`: initial depth H0, m.
    InitialDepth,
    /// `plate.guiding_angle_deg`: guiding angle α, degrees at the edge.
    GuidingAngle,
    /// `plate.area_m2`: plate area A, m².
    PlateArea,
    /// A soil property of one layer in one geology epoch.
    Soil {
        /// Geology epoch: 0 is the initial seabed, k the seabed after the k-th change.
        epoch: usize,
        /// Layer index in that epoch, top first.
        layer: usize,
        /// The property.
        property: SoilProperty,
    },
    /// The depth of a layer's top below the seabed, m.
    LayerTop {
        /// Geology epoch, as for [`ParamKey::Soil`].
        epoch: usize,
        /// Layer index in that epoch, top first.
        layer: usize,
    },
    /// Any other key path, verbatim (e.g. `solver.rtol`, `soils.my-clay.cohesion_pa`).
    Other(String),
}

/// Why a text is not a [`ParamKey`] of a study's parameter space.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("not a parameter key: {0}")]
pub struct KeyError(pub String);

impl FromStr for ParamKey {
    type Err = KeyError;

    /// Parses a key of the parameter space (never [`ParamKey::Other`]); see the module doc.
    fn from_str(s: &str) -> Result<Self, KeyError> {
        let bad = || KeyError(s.to_owned());
        if let Some(k) = s.strip_prefix("bit.") {
            return k.parse::<BitKey>().map(Self::Bit).map_err(|_| bad());
        }
        match s {
            "stage.propulsion_n" => return Ok(Self::Propulsion),
            "stage.initial_depth_m" => return Ok(Self::InitialDepth),
            "plate.guiding_angle_deg" => return Ok(Self::GuidingAngle),
            "plate.area_m2" => return Ok(Self::PlateArea),
            _ => {}
        }
        let rest = s.strip_prefix("seabed.").ok_or_else(bad)?;
        let (epoch, rest) = match rest.strip_prefix("geology_change[") {
            Some(r) => {
                let (k, r) = index_then(r).ok_or_else(bad)?;
                (k + 1, r.strip_prefix(".").ok_or_else(bad)?)
            }
            None => (0, rest),
        };
        let rest = rest.strip_prefix("layers[").ok_or_else(bad)?;
        let (layer, rest) = index_then(rest).ok_or_else(bad)?;
        let prop = rest.strip_prefix('.').ok_or_else(bad)?;
        if prop == "top_depth_m" {
            return Ok(Self::LayerTop { epoch, layer });
        }
        let prop = prop.strip_prefix("soil.").unwrap_or(prop);
        let property = SoilProperty::ALL
            .into_iter()
            .find(|p| p.key() == prop)
            .ok_or_else(bad)?;
        Ok(Self::Soil {
            epoch,
            layer,
            property,
        })
    }
}

/// `12]rest` → (12, rest): a decimal index without a leading zero, then `]`.
fn index_then(s: &str) -> Option<(usize, &str)> {
    let (index, rest) = s.split_once(']')?;
    if index.is_empty() || !index.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    if index.len() > 1 && index.starts_with('0') {
        return None;
    }
    Some((index.parse().ok()?, rest))
}

impl fmt::Display for ParamKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let layers = |f: &mut fmt::Formatter<'_>, epoch: usize, layer: usize| {
            f.write_str(&Self::layer_path(epoch, layer))
        };
        match self {
            Self::Bit(k) => write!(f, "bit.{}", k.name()),
            Self::Propulsion => f.write_str("stage.propulsion_n"),
            Self::InitialDepth => f.write_str("stage.initial_depth_m"),
            Self::GuidingAngle => f.write_str("plate.guiding_angle_deg"),
            Self::PlateArea => f.write_str("plate.area_m2"),
            Self::Soil {
                epoch,
                layer,
                property,
            } => {
                layers(f, *epoch, *layer)?;
                write!(f, ".soil.{}", property.key())
            }
            Self::LayerTop { epoch, layer } => {
                layers(f, *epoch, *layer)?;
                f.write_str(".top_depth_m")
            }
            Self::Other(s) => f.write_str(s),
        }
    }
}

impl ParamKey {
    /// Whether the key's own unit is degrees (the parameter is an angle held in rad).
    pub fn in_degrees(&self) -> bool {
        matches!(
            self,
            Self::GuidingAngle
                | Self::Soil {
                    property: SoilProperty::FrictionAngle,
                    ..
                }
        )
    }

    /// The key path without the `.soil` of a soil property (`seabed.layers[0].cohesion_pa`),
    /// the spelling of the first ensemble files, which ensemble outputs keep; every other key
    /// as [`fmt::Display`] writes it.
    ///
    /// ```
    /// use mudpen_core::params::key::ParamKey;
    /// let k = ParamKey::from_path("seabed.layers[1].soil.kp");
    /// assert_eq!(k.short_path(), "seabed.layers[1].kp");
    /// assert_eq!(ParamKey::from_path("bit.k3_n_m").short_path(), "bit.k3_n_m");
    /// ```
    pub fn short_path(&self) -> String {
        match self {
            Self::Soil {
                epoch,
                layer,
                property,
            } => format!("{}.{}", Self::layer_path(*epoch, *layer), property.key()),
            _ => self.to_string(),
        }
    }

    /// `seabed.layers[i]` (epoch 0) or `seabed.geology_change[k-1].layers[i]`: the key path
    /// of a layer, the prefix of its keys and of its soil's validation errors.
    pub fn layer_path(epoch: usize, layer: usize) -> String {
        if epoch == 0 {
            format!("seabed.layers[{layer}]")
        } else {
            format!("seabed.geology_change[{}].layers[{layer}]", epoch - 1)
        }
    }

    /// A key path as given: a key of the parameter space if it parses, else
    /// [`ParamKey::Other`] verbatim. Used for error names, which may be any key path.
    pub fn from_path(path: impl Into<String>) -> Self {
        let path = path.into();
        match path.parse() {
            Ok(k) => k,
            Err(_) => Self::Other(path),
        }
    }
}

/// Every key of the parameter space over the (epoch, layer) pairs `layers`: the bit
/// constants, the stage and plate inputs, then each layer's top and soil properties.
#[cfg(test)]
pub(crate) fn keys_over(layers: impl IntoIterator<Item = (usize, usize)>) -> Vec<ParamKey> {
    let mut keys: Vec<ParamKey> = BitKey::ALL.iter().map(|&k| ParamKey::Bit(k)).collect();
    keys.extend([
        ParamKey::Propulsion,
        ParamKey::InitialDepth,
        ParamKey::GuidingAngle,
        ParamKey::PlateArea,
    ]);
    for (epoch, layer) in layers {
        keys.push(ParamKey::LayerTop { epoch, layer });
        for property in SoilProperty::ALL {
            keys.push(ParamKey::Soil {
                epoch,
                layer,
                property,
            });
        }
    }
    keys
}

impl From<BitKey> for ParamKey {
    fn from(k: BitKey) -> Self {
        Self::Bit(k)
    }
}

impl From<&str> for ParamKey {
    fn from(s: &str) -> Self {
        Self::from_path(s)
    }
}

impl From<String> for ParamKey {
    fn from(s: String) -> Self {
        Self::from_path(s)
    }
}

impl From<&String> for ParamKey {
    fn from(s: &String) -> Self {
        Self::from_path(s.as_str())
    }
}

impl PartialEq<str> for ParamKey {
    fn eq(&self, other: &str) -> bool {
        let text = self.to_string();
        text == other
    }
}

impl PartialEq<&str> for ParamKey {
    fn eq(&self, other: &&str) -> bool {
        <Self as PartialEq<str>>::eq(self, other)
    }
}

impl PartialEq<String> for ParamKey {
    fn eq(&self, other: &String) -> bool {
        <Self as PartialEq<str>>::eq(self, other.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_round_trips_in_canonical_spelling() {
        let pairs = [0, 1, 12]
            .into_iter()
            .flat_map(|e| [0, 3, 10].map(|l| (e, l)));
        let keys = keys_over(pairs);
        for k in keys {
            let text = k.to_string();
            assert_eq!(text.parse::<ParamKey>().unwrap(), k, "{text}");
            assert_eq!(k, text.as_str());
        }
    }

    #[test]
    fn legacy_spellings_and_rejections() {
        let k: ParamKey = "seabed.geology_change[0].layers[2].kp".parse().unwrap();
        assert_eq!(k.to_string(), "seabed.geology_change[0].layers[2].soil.kp");
        for bad in [
            "seabed.layers[].cohesion_pa",
            "seabed.layers[01].cohesion_pa",
            "seabed.layers[-1].cohesion_pa",
            "seabed.layers[0].soil.top_depth_m",
            "seabed.layers[0]",
            "bit.nope",
            "bit.pipe_law",
            "k3_n_m",
            "stage.depth_gradient[0]",
            "",
        ] {
            assert!(bad.parse::<ParamKey>().is_err(), "{bad}");
            assert_eq!(ParamKey::from_path(bad), ParamKey::Other(bad.into()));
        }
    }
}
