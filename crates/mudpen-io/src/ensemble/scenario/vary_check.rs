//! The checks of one `[[ensemble.vary]]` entry against its target in the base: the key, the
//! bounds and the distribution's parameters, giving a validated [`Vary`].

use super::vary::{Distribution, Truncation, Vary};
use crate::config::ScenarioError;
use crate::ensemble::schema::DistributionToml;
use crate::ensemble::schema::TruncateToml;
use crate::ensemble::schema::VaryToml;
use anyhow::Result;
use mudpen_core::ensemble::varied_key;
use mudpen_core::params::key::{ParamKey, Units};
use mudpen_core::params::BitConstants;
use mudpen_core::params::NUMERIC_KEYS;
use mudpen_core::soil::Layer;

fn target_help() -> String {
    format!(
        "expected seabed.layers[i].cohesion_pa, seabed.layers[i].friction_angle_deg, \
         seabed.layers[i].unit_weight_n_m3, seabed.layers[i].top_depth_m (i >= 1) or bit.KEY \
         with KEY one of {}",
        NUMERIC_KEYS.join(", ")
    )
}

/// The validated input of the `[[ensemble.vary]]` entry `v` at key path `p`, against the base's
/// bit constants and layers.
pub(super) fn vary_of(
    v: &VaryToml,
    p: &str,
    constants: &BitConstants,
    layers: &[Layer],
) -> Result<Vary, ScenarioError> {
    let target = varied_key(&v.target).ok_or_else(|| ScenarioError::InvalidValue {
        key_path: format!("{p}.target"),
        value: format!("\"{}\"", v.target),
        message: format!("unknown target: {}", target_help()),
    })?;
    let Some(base_value) = target.value(constants, layers, Units::Key) else {
        return Err(ScenarioError::InvalidValue {
            key_path: format!("{p}.target"),
            value: format!("\"{}\"", v.target),
            message: format!(
                "the base seabed has {} layer(s): indices 0 to {}",
                layers.len(),
                layers.len().saturating_sub(1)
            ),
        });
    };
    if let ParamKey::LayerTop { epoch: 0, layer: 0 } = target {
        return Err(ScenarioError::InvalidValue {
            key_path: format!("{p}.target"),
            value: format!("\"{}\"", v.target),
            message: "the first layer's top is the seabed (0 m) and cannot vary".into(),
        });
    }
    let mut c = VaryCheck {
        v,
        p,
        target: &target,
        constants,
        layers,
        min: None,
        max: None,
    };
    c.bounds()?;
    let truncate = match v.truncate.unwrap_or_default() {
        TruncateToml::Resample => Truncation::Resample,
        TruncateToml::Clamp => Truncation::Clamp,
    };
    let distribution = match v.distribution {
        DistributionToml::Normal => c.normal(base_value)?,
        DistributionToml::Lognormal => c.lognormal(base_value)?,
        DistributionToml::Uniform => c.uniform()?,
    };
    let bounds = (
        c.min.unwrap_or(f64::NEG_INFINITY),
        c.max.unwrap_or(f64::INFINITY),
    );
    Ok(Vary {
        target,
        distribution,
        bounds,
        truncate,
    })
}

/// The checks of one `[[vary]]` entry at key path `p`, against its target in the base.
struct VaryCheck<'a> {
    v: &'a VaryToml,
    p: &'a str,
    target: &'a ParamKey,
    constants: &'a BitConstants,
    layers: &'a [Layer],
    /// The entry's `min`, once checked.
    min: Option<f64>,
    /// The entry's `max`, once checked.
    max: Option<f64>,
}

impl VaryCheck<'_> {
    fn key(&self, k: &str) -> String {
        format!("{}.{k}", self.p)
    }

    /// `k` must not be given for this distribution (`what` says what it takes).
    fn not_for(&self, k: &str, given: bool, what: &str) -> Result<(), ScenarioError> {
        if given {
            Err(ScenarioError::Conflict {
                key_path: self.key(k),
                message: format!("{what}: remove `{k}`"),
            })
        } else {
            Ok(())
        }
    }

    fn finite(&self, k: &str, x: f64, expected: &str) -> Result<f64, ScenarioError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(ScenarioError::out_of_range(self.key(k), x, expected))
        }
    }

    /// A value is admissible where the target accepts it in the base.
    fn admissible(&self, k: &str, x: f64) -> Result<(), ScenarioError> {
        let (mut c, mut l) = (*self.constants, self.layers.to_vec());
        self.target
            .apply(&mut c, &mut l, x, Units::Key)
            .map_err(|e| {
                ScenarioError::out_of_range(
                    self.key(k),
                    x,
                    format!(
                        "a value {} accepts: {}",
                        self.target.short_path(),
                        e.expected
                    ),
                )
            })
    }

    /// `min` and `max`: finite, ordered, and admissible.
    fn bounds(&mut self) -> Result<(), ScenarioError> {
        let v = self.v;
        self.min = v
            .min
            .map(|x| self.finite("min", x, "a finite bound"))
            .transpose()?;
        self.max = v
            .max
            .map(|x| self.finite("max", x, "a finite bound"))
            .transpose()?;
        if let (Some(lo), Some(hi)) = (self.min, self.max) {
            if lo >= hi {
                return Err(ScenarioError::out_of_range(
                    self.key("max"),
                    hi,
                    format!("a bound > min = {lo}"),
                ));
            }
        }
        for (k, b) in [("min", self.min), ("max", self.max)] {
            if let Some(b) = b {
                self.admissible(k, b)?;
            }
        }
        Ok(())
    }

    /// `x` (given as `k`) lies within [min, max].
    fn within(&self, k: &str, x: f64) -> Result<(), ScenarioError> {
        let (min, max) = (self.min, self.max);
        if min.is_some_and(|lo| x < lo) || max.is_some_and(|hi| x > hi) {
            Err(ScenarioError::out_of_range(
                self.key(k),
                x,
                format!(
                    "a value in [min, max] = [{}, {}]",
                    min.unwrap_or(f64::NEG_INFINITY),
                    max.unwrap_or(f64::INFINITY)
                ),
            ))
        } else {
            Ok(())
        }
    }

    /// A normal distribution: `sd` required, `mean` defaulting to the base value.
    fn normal(&self, base_value: f64) -> Result<Distribution, ScenarioError> {
        let v = self.v;
        let what = "a normal distribution takes mean and sd";
        self.not_for("median", v.median.is_some(), what)?;
        self.not_for("sigma", v.sigma.is_some(), what)?;
        let sd = v.sd.ok_or_else(|| ScenarioError::MissingKey {
            key_path: self.key("sd"),
        })?;
        if !(sd.is_finite() && sd >= 0.0) {
            return Err(ScenarioError::out_of_range(
                self.key("sd"),
                sd,
                "a finite standard deviation >= 0",
            ));
        }
        let mean = self.finite("mean", v.mean.unwrap_or(base_value), "a finite mean")?;
        self.within(if v.mean.is_some() { "mean" } else { "target" }, mean)?;
        self.admissible("mean", mean)?;
        Ok(Distribution::Normal { mean, sd })
    }

    /// A lognormal distribution: `sigma` required, `median` defaulting to the base value.
    fn lognormal(&self, base_value: f64) -> Result<Distribution, ScenarioError> {
        let v = self.v;
        let what = "a lognormal distribution takes median and sigma";
        self.not_for("mean", v.mean.is_some(), what)?;
        self.not_for("sd", v.sd.is_some(), what)?;
        let sigma = v.sigma.ok_or_else(|| ScenarioError::MissingKey {
            key_path: self.key("sigma"),
        })?;
        if !(sigma.is_finite() && sigma >= 0.0) {
            return Err(ScenarioError::out_of_range(
                self.key("sigma"),
                sigma,
                "a finite standard deviation of ln x >= 0",
            ));
        }
        let median = v.median.unwrap_or(base_value);
        let given_as = if v.median.is_some() {
            "median"
        } else {
            "target"
        };
        if !(median.is_finite() && median > 0.0) {
            return Err(ScenarioError::out_of_range(
                self.key(given_as),
                median,
                "a finite median > 0 (a lognormal is positive; give `median` when the base \
                 value is 0)",
            ));
        }
        self.within(given_as, median)?;
        self.admissible("median", median)?;
        Ok(Distribution::LogNormal { median, sigma })
    }

    /// A uniform distribution: `min` and `max` only.
    fn uniform(&self) -> Result<Distribution, ScenarioError> {
        let v = self.v;
        let what = "a uniform distribution takes min and max only";
        for (k, given) in [
            ("mean", v.mean.is_some()),
            ("sd", v.sd.is_some()),
            ("median", v.median.is_some()),
            ("sigma", v.sigma.is_some()),
            ("truncate", v.truncate.is_some()),
        ] {
            self.not_for(k, given, what)?;
        }
        let lo = self.min.ok_or_else(|| ScenarioError::MissingKey {
            key_path: self.key("min"),
        })?;
        let hi = self.max.ok_or_else(|| ScenarioError::MissingKey {
            key_path: self.key("max"),
        })?;
        Ok(Distribution::Uniform { min: lo, max: hi })
    }
}
