//! The validated uncertain inputs: [`Vary`], its [`Distribution`] and [`Truncation`], and the
//! `Debug` form the ensemble's fingerprint hashes.

use mudpen_core::params::key::ParamKey;
use std::fmt;

/// A validated distribution, in the target's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// N(mean, sd²).
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (≥ 0).
        sd: f64,
    },
    /// exp(N(ln median, sigma²)).
    LogNormal {
        /// Median (> 0).
        median: f64,
        /// Standard deviation of ln x (≥ 0).
        sigma: f64,
    },
    /// U(min, max).
    Uniform {
        /// Lower end.
        min: f64,
        /// Upper end (> min).
        max: f64,
    },
}

/// How draws outside the bounds are handled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Truncation {
    /// Draw again up to [`MAX_TRIES`](crate::ensemble::MAX_TRIES) times, then clamp.
    Resample,
    /// Clamp at once.
    Clamp,
}

/// One validated uncertain input.
///
/// Its [`fmt::Debug`] form, which the ensemble's fingerprint hashes, writes the target as the
/// first release did (`Layer { index: 0, property: Cohesion }`, `Bit("k3_n_m")`), so that
/// shards and resumes of earlier runs still match.
#[derive(Clone, PartialEq)]
pub struct Vary {
    /// What it sets.
    pub target: ParamKey,
    /// Its distribution.
    pub distribution: Distribution,
    /// Bounds, in the target's unit (±∞ when not given).
    pub bounds: (f64, f64),
    /// Out-of-bounds handling.
    pub truncate: Truncation,
}

impl fmt::Debug for Vary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Vary")
            .field("target", &FirstReleaseTarget(&self.target))
            .field("distribution", &self.distribution)
            .field("bounds", &self.bounds)
            .field("truncate", &self.truncate)
            .finish()
    }
}

/// A varied key in the `Debug` form of the first release's ensemble target.
struct FirstReleaseTarget<'a>(&'a ParamKey);

impl fmt::Debug for FirstReleaseTarget<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let layer = |f: &mut fmt::Formatter<'_>, index: usize, property: &str| {
            f.debug_struct("Layer")
                .field("index", &index)
                .field("property", &format_args!("{property}"))
                .finish()
        };
        match self.0 {
            ParamKey::Bit(k) => f.debug_tuple("Bit").field(&k.name()).finish(),
            ParamKey::Soil {
                layer: index,
                property,
                ..
            } => layer(f, *index, &format!("{property:?}")),
            ParamKey::LayerTop { layer: index, .. } => layer(f, *index, "TopDepth"),
            other => fmt::Debug::fmt(other, f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mudpen_core::ensemble::varied_key;

    /// The fingerprint hashes this form: it must stay the first release's.
    #[test]
    fn varied_keys_debug_as_the_first_release_targets() {
        for (path, want) in [
            (
                "seabed.layers[0].cohesion_pa",
                "Layer { index: 0, property: Cohesion }",
            ),
            (
                "seabed.layers[2].soil.friction_angle_deg",
                "Layer { index: 2, property: FrictionAngle }",
            ),
            (
                "seabed.layers[1].unit_weight_n_m3",
                "Layer { index: 1, property: UnitWeight }",
            ),
            (
                "seabed.layers[1].top_depth_m",
                "Layer { index: 1, property: TopDepth }",
            ),
            ("bit.k3_n_m", "Bit(\"k3_n_m\")"),
        ] {
            let key = varied_key(path).unwrap();
            assert_eq!(format!("{:?}", FirstReleaseTarget(&key)), want);
        }
    }
}
