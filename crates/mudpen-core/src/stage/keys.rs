//! What a [`ParamKey`] reads and sets: the bit constants, the layers of a seabed and the inputs
//! of a [`StageSpec`].
//!
//! Ensembles vary the bit constants and the initial seabed's layers ([`ParamKey::value`],
//! [`ParamKey::apply`]), sensitivities scale any parameter of a whole stage
//! ([`ParamKey::value_in`], [`ParamKey::apply_to`]). Both name the [`Units`] of the value.
//!
//! ```
//! use mudpen_core::params::key::{ParamKey, Units};
//! use mudpen_core::stage::StageSpec;
//! let mut spec = StageSpec::paper_baseline();
//! let phi = ParamKey::from_path("seabed.layers[0].friction_angle_deg");
//! assert!((phi.value_in(&spec, Units::Key).unwrap() - 19.0).abs() < 1e-12);
//! phi.apply_to(&mut spec, 0.5, Units::Si).unwrap();
//! assert_eq!(spec.seabed.layers[0].soil.friction_angle_rad, 0.5);
//! assert!(phi.apply_to(&mut spec, 95.0, Units::Key).is_err());
//! ```

use super::spec::StageSpec;
use crate::error::ParamError;
use crate::params::key::{ParamKey, SoilProperty, Units};
use crate::params::BitConstants;
use crate::soil::{Layer, PassiveCoefficient};

/// An angle held in rad, in `units`.
fn from_rad(rad: f64, units: Units) -> f64 {
    match units {
        Units::Key => rad.to_degrees(),
        Units::Si => rad,
    }
}

/// An angle given in `units`, in rad.
fn to_rad(value: f64, units: Units) -> f64 {
    match units {
        Units::Key => value.to_radians(),
        Units::Si => value,
    }
}

impl ParamKey {
    /// The parameter's value in `constants` and the initial seabed's `layers`, in `units`.
    ///
    /// `None` for a layer index beyond `layers`, a Rankine K_p (it has no stated value), and
    /// the keys these do not hold: the stage and plate inputs, a later geology epoch's layers
    /// and [`ParamKey::Other`].
    pub fn value(&self, constants: &BitConstants, layers: &[Layer], units: Units) -> Option<f64> {
        match *self {
            Self::Bit(k) => Some(constants.value(k)),
            Self::Soil {
                epoch: 0,
                layer,
                property,
            } => soil_value(layers.get(layer)?, property, units),
            Self::LayerTop { epoch: 0, layer } => Some(layers.get(layer)?.top_depth_m),
            _ => None,
        }
    }

    /// Sets the parameter to `value` (in `units`) in `constants` and the initial seabed's
    /// `layers`; a rejected value changes nothing.
    ///
    /// A bit constant is re-validated with the whole set ([`BitConstants::set_value`]); a soil
    /// property is checked with its soil (errors name `seabed.layers[i].PROP`); a layer depth
    /// only for being finite and > 0 (and not the first layer's), because the order of the
    /// layers is a property of the whole seabed, which the stage and bore validation check
    /// before anything is simulated. A key these do not hold is an error naming it.
    pub fn apply(
        &self,
        constants: &mut BitConstants,
        layers: &mut [Layer],
        value: f64,
        units: Units,
    ) -> Result<(), ParamError> {
        match *self {
            Self::Bit(k) => constants.set_value(k, value),
            Self::Soil {
                epoch: 0, layer, ..
            }
            | Self::LayerTop { epoch: 0, layer } => {
                self.apply_to_layer(0, layer, layers, value, units)
            }
            _ => Err(ParamError::new(
                self.clone(),
                value,
                "a bit constant or a layer of the initial seabed",
            )),
        }
    }

    /// The parameter's value in `spec`, in `units`: [`ParamKey::value`] over the spec's
    /// constants and the layers of the key's epoch, and the stage and plate inputs. `None` for
    /// a layer or epoch beyond the seabed, a Rankine K_p and [`ParamKey::Other`].
    pub fn value_in(&self, spec: &StageSpec, units: Units) -> Option<f64> {
        match *self {
            Self::Bit(k) => Some(spec.constants.value(k)),
            Self::Propulsion => Some(spec.propulsion_n),
            Self::InitialDepth => Some(spec.initial_depth_m),
            Self::GuidingAngle => Some(from_rad(spec.plate.guiding_angle_rad, units)),
            Self::PlateArea => Some(spec.plate.area_m2),
            Self::Soil {
                epoch,
                layer,
                property,
            } => soil_value(epoch_layers(spec, epoch)?.get(layer)?, property, units),
            Self::LayerTop { epoch, layer } => {
                Some(epoch_layers(spec, epoch)?.get(layer)?.top_depth_m)
            }
            Self::Other(_) => None,
        }
    }

    /// Sets the parameter to `value` (in `units`) in `spec`; a rejected value changes nothing.
    ///
    /// Bit constants and layers are checked as [`ParamKey::apply`] checks them (a later
    /// epoch's soil errors name `seabed.geology_change[k].layers[i].PROP`, as the stage's own
    /// validation does); the stage and plate inputs are set as they are and checked by the
    /// stage's validation ([`StageSpec::validate`]) before it runs. A plate area keeps L and
    /// changes B (docs/model.md §2). [`ParamKey::Other`] and a layer or epoch beyond the
    /// seabed are errors naming the key.
    pub fn apply_to(
        &self,
        spec: &mut StageSpec,
        value: f64,
        units: Units,
    ) -> Result<(), ParamError> {
        match *self {
            Self::Bit(k) => return spec.constants.set_value(k, value),
            Self::Propulsion => spec.propulsion_n = value,
            Self::InitialDepth => spec.initial_depth_m = value,
            Self::GuidingAngle => spec.plate.guiding_angle_rad = to_rad(value, units),
            Self::PlateArea => spec.plate.area_m2 = value,
            Self::Soil { epoch, layer, .. } | Self::LayerTop { epoch, layer } => {
                let layers = match epoch {
                    0 => Some(&mut spec.seabed.layers),
                    k => spec.seabed.changes.get_mut(k - 1).map(|c| &mut c.layers),
                };
                let Some(layers) = layers else {
                    return Err(ParamError::new(
                        self.clone(),
                        value,
                        "a layer of the seabed",
                    ));
                };
                return self.apply_to_layer(epoch, layer, layers, value, units);
            }
            Self::Other(_) => {
                return Err(ParamError::new(
                    self.clone(),
                    value,
                    "a parameter of the stage",
                ))
            }
        }
        Ok(())
    }

    /// Sets a soil property or a layer top of layer `layer` of epoch `epoch`'s `layers`.
    fn apply_to_layer(
        &self,
        epoch: usize,
        layer: usize,
        layers: &mut [Layer],
        value: f64,
        units: Units,
    ) -> Result<(), ParamError> {
        let Some(l) = layers.get_mut(layer) else {
            return Err(ParamError::new(
                self.clone(),
                value,
                "a layer of the seabed",
            ));
        };
        let mut next = *l;
        match *self {
            Self::Soil { property, .. } => {
                let soil = &mut next.soil;
                match property {
                    SoilProperty::Cohesion => soil.cohesion_pa = value,
                    SoilProperty::FrictionAngle => soil.friction_angle_rad = to_rad(value, units),
                    SoilProperty::UnitWeight => soil.unit_weight_n_m3 = value,
                    SoilProperty::PassiveCoefficient => {
                        soil.kp = PassiveCoefficient::Value(value);
                    }
                }
            }
            _ => {
                if layer == 0 {
                    return Err(ParamError::new(
                        self.clone(),
                        value,
                        "0 m for the first layer (the seabed): it cannot vary",
                    ));
                }
                if !(value.is_finite() && value > 0.0) {
                    return Err(ParamError::new(self.clone(), value, "a finite depth > 0 m"));
                }
                next.top_depth_m = value;
            }
        }
        next.soil
            .validate_with(&|| ParamKey::layer_path(epoch, layer))?;
        *l = next;
        Ok(())
    }
}

/// The layers of `epoch` (0 = the initial seabed), if the seabed has that epoch.
fn epoch_layers(spec: &StageSpec, epoch: usize) -> Option<&[Layer]> {
    match epoch {
        0 => Some(&spec.seabed.layers),
        k => spec.seabed.changes.get(k - 1).map(|c| c.layers.as_slice()),
    }
}

/// A soil property of `layer`, in `units`; `None` for a Rankine K_p.
fn soil_value(layer: &Layer, property: SoilProperty, units: Units) -> Option<f64> {
    let soil = &layer.soil;
    Some(match property {
        SoilProperty::Cohesion => soil.cohesion_pa,
        SoilProperty::FrictionAngle => from_rad(soil.friction_angle_rad, units),
        SoilProperty::UnitWeight => soil.unit_weight_n_m3,
        SoilProperty::PassiveCoefficient => match soil.kp {
            PassiveCoefficient::Value(v) => v,
            PassiveCoefficient::Rankine => return None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::key::keys_over;
    use crate::soil::{GeologyChange, Seabed, Soil};

    /// A seeded family of stages: one to three layers, zero to two geology changes.
    fn family() -> Vec<StageSpec> {
        let mut out = Vec::new();
        let soils = ["paper-a", "soft", "middle", "hard"];
        for seed in 0..12usize {
            let mut s = StageSpec::paper_baseline();
            let n = 1 + seed % 3;
            let layers = |shift: usize| -> Vec<Layer> {
                (0..n)
                    .map(|i| Layer {
                        top_depth_m: 0.4 * i as f64,
                        soil: Soil::preset(soils[(i + shift) % 4]).unwrap(),
                    })
                    .collect()
            };
            s.seabed = Seabed {
                layers: layers(seed),
                changes: Vec::new(),
            };
            for k in 0..seed % 3 {
                s.seabed.changes.push(GeologyChange {
                    time_s: 0.1 * (k + 1) as f64,
                    layers: layers(seed + k + 1),
                });
            }
            out.push(s);
        }
        out
    }

    fn keys(spec: &StageSpec) -> Vec<ParamKey> {
        let epochs = 0..=spec.seabed.changes.len();
        keys_over(epochs.flat_map(|e| (0..spec.seabed.layers_at(e).len()).map(move |l| (e, l))))
    }

    #[test]
    fn a_value_set_reads_back_and_changes_nothing_else() {
        for spec in family() {
            for k in keys(&spec) {
                let Some(v) = k.value_in(&spec, Units::Si) else {
                    continue;
                };
                if matches!(k, ParamKey::LayerTop { layer: 0, .. }) {
                    continue;
                }
                let deg = k.value_in(&spec, Units::Key).unwrap();
                if k.in_degrees() {
                    assert_eq!(deg, v.to_degrees(), "{k}");
                } else {
                    assert_eq!(deg, v, "{k}");
                }
                let mut s = spec.clone();
                let x = if v == 0.0 { 1e-3 } else { v * 0.97 };
                k.apply_to(&mut s, x, Units::Si).unwrap();
                assert_eq!(k.value_in(&s, Units::Si), Some(x), "{k}");
                for other in keys(&spec).into_iter().filter(|o| *o != k) {
                    assert_eq!(
                        other.value_in(&s, Units::Si),
                        other.value_in(&spec, Units::Si)
                    );
                }
                k.apply_to(&mut s, v, Units::Si).unwrap();
                assert_eq!(s, spec, "{k}");
            }
        }
    }

    #[test]
    fn the_initial_seabed_forms_agree_with_the_spec_forms() {
        for spec in family() {
            for k in keys(&spec) {
                let (c, l) = (spec.constants, spec.seabed.layers.clone());
                let on_layers = k.value(&c, &l, Units::Key);
                let held = matches!(
                    k,
                    ParamKey::Bit(_)
                        | ParamKey::Soil { epoch: 0, .. }
                        | ParamKey::LayerTop { epoch: 0, .. }
                );
                if held {
                    assert_eq!(on_layers, k.value_in(&spec, Units::Key), "{k}");
                } else {
                    assert_eq!(on_layers, None, "{k}");
                }
            }
        }
    }

    /// A soil value the soil rejects is rejected by `apply_to` with the error the stage's
    /// own validation gives, so a sensitivity's failure reads the same either way.
    #[test]
    fn rejected_soils_are_named_as_the_stage_validation_names_them() {
        let bad = [
            (SoilProperty::Cohesion, -1.0),
            (SoilProperty::FrictionAngle, 2.0),
            (SoilProperty::UnitWeight, 1e9),
            (SoilProperty::PassiveCoefficient, 0.0),
        ];
        for spec in family() {
            for epoch in 0..=spec.seabed.changes.len() {
                for layer in 0..spec.seabed.layers_at(epoch).len() {
                    for (property, x) in bad {
                        let k = ParamKey::Soil {
                            epoch,
                            layer,
                            property,
                        };
                        let mut s = spec.clone();
                        let e = k.apply_to(&mut s, x, Units::Si).unwrap_err();
                        assert_eq!(s, spec);
                        let mut direct = spec.clone();
                        let layers = match epoch {
                            0 => &mut direct.seabed.layers,
                            e => &mut direct.seabed.changes[e - 1].layers,
                        };
                        let soil = &mut layers[layer].soil;
                        match property {
                            SoilProperty::Cohesion => soil.cohesion_pa = x,
                            SoilProperty::FrictionAngle => soil.friction_angle_rad = x,
                            SoilProperty::UnitWeight => soil.unit_weight_n_m3 = x,
                            SoilProperty::PassiveCoefficient => {
                                soil.kp = PassiveCoefficient::Value(x)
                            }
                        }
                        assert_eq!(direct.validate().unwrap_err(), e, "{k}");
                    }
                }
            }
        }
    }

    #[test]
    fn keys_outside_the_inputs_are_errors_that_name_them() {
        let spec = StageSpec::paper_baseline();
        let mut s = spec.clone();
        let (mut c, mut l) = (spec.constants, spec.seabed.layers.clone());
        for k in [
            ParamKey::Other("solver.rtol".into()),
            ParamKey::LayerTop { epoch: 0, layer: 4 },
            ParamKey::Soil {
                epoch: 3,
                layer: 0,
                property: SoilProperty::Cohesion,
            },
        ] {
            assert_eq!(k.value_in(&spec, Units::Si), None);
            assert_eq!(k.apply_to(&mut s, 1.0, Units::Si).unwrap_err().name, k);
            assert_eq!(
                k.apply(&mut c, &mut l, 1.0, Units::Key).unwrap_err().name,
                k
            );
        }
        assert_eq!(s, spec);
        let e = ParamKey::Propulsion
            .apply(&mut c, &mut l, 1.0, Units::Key)
            .unwrap_err();
        assert_eq!(e.name, "stage.propulsion_n");
    }
}
