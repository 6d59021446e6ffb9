//! The uncertain inputs of an ensemble: the [`ParamKey`]s it can vary.

use crate::params::key::{ParamKey, SoilProperty};

/// Whether an ensemble can vary `key`: a numeric bit constant, or the cohesion, friction
/// angle, unit weight or top depth of a layer of the initial seabed (not K_p, the stage and
/// plate inputs, nor a later geology epoch). Its values are read and set with
/// [`ParamKey::value`] and [`ParamKey::apply`], in [`crate::params::key::Units::Key`] (degrees
/// for `friction_angle_deg`).
pub fn is_varied(key: &ParamKey) -> bool {
    match key {
        ParamKey::Bit(_) | ParamKey::LayerTop { epoch: 0, .. } => true,
        ParamKey::Soil {
            epoch: 0, property, ..
        } => *property != SoilProperty::PassiveCoefficient,
        _ => false,
    }
}

/// Parses the key path of an input an ensemble can vary ([`is_varied`]):
/// `seabed.layers[i].{cohesion_pa, friction_angle_deg, unit_weight_n_m3, top_depth_m}` (the
/// soil properties also as `seabed.layers[i].soil.KEY`) or `bit.KEY` with KEY in
/// [`crate::params::NUMERIC_KEYS`]. Ensemble outputs name it by [`ParamKey::short_path`].
///
/// ```
/// use mudpen_core::ensemble::varied_key;
/// use mudpen_core::params::key::ParamKey;
/// let k = varied_key("seabed.layers[1].top_depth_m").unwrap();
/// assert_eq!(k, ParamKey::LayerTop { epoch: 0, layer: 1 });
/// assert_eq!(k.short_path(), "seabed.layers[1].top_depth_m");
/// assert_eq!(varied_key("bit.k3_n_m").unwrap().short_path(), "bit.k3_n_m");
/// assert!(varied_key("bit.nope").is_none());
/// assert!(varied_key("seabed.layers[0].kp").is_none());
/// ```
pub fn varied_key(path: &str) -> Option<ParamKey> {
    path.parse().ok().filter(is_varied)
}
