//! The posterior config file: as written ([`PosteriorToml`]), validated
//! ([`PosteriorConfig`]), loaded with its calibration and reference data.

use super::DEFAULT_INIT_SPREAD;
use super::DEFAULT_ITERATIONS;
use super::DEFAULT_MODEL_ERROR_RANGE;
use super::DEFAULT_PILOT_DISPERSION;
use super::DEFAULT_SETS;
use super::MODEL_ERROR_COLUMN;
use crate::calibrate::load_config;
use crate::calibrate::CalibrationConfig;
use crate::calibrate::Group;
use crate::calibrate::Parameter;
use crate::config::base_dir_of;
use crate::config::from_toml_str;
use crate::config::load_constants_file;
use crate::config::read_text;
use crate::config::ScenarioError;
use crate::studies::PaperConstants;
use crate::studies::ReferenceData;
use mudpen_core::mcmc::DEFAULT_STRETCH;
use serde::Deserialize;
use serde::Serialize;
use std::path::Path;

// ---------------------------------------------------------------------------------------------
// The config file
// ---------------------------------------------------------------------------------------------

/// A posterior config file, as written (see `docs/calibration.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PosteriorToml {
    /// The calibration config (relative to this file): its parameters and bounds are the
    /// priors, its studies and exclusions the data, its start file the fixed constants.
    pub calibration: String,
    /// A constants file (relative to this file) the walkers start around, normally the
    /// calibration's result `calibrated.toml`.
    pub init: String,
    /// Seed of every walker's streams. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// `[sampler]`.
    #[serde(default)]
    pub sampler: SamplerToml,
    /// `[error]`: the error model of the published numbers.
    #[serde(default)]
    pub error: ErrorToml,
}

/// `[sampler]`, as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplerToml {
    /// Walkers: even, ≥ 2 × dimension. Default: the smallest even number ≥ 2 × dimension + 2.
    pub walkers: Option<usize>,
    /// Iterations. Default [`DEFAULT_ITERATIONS`].
    pub iterations: Option<usize>,
    /// Iterations discarded as burn-in, < iterations. Default: half the iterations.
    pub burn_in: Option<usize>,
    /// Stretch scale a > 1. Default 2.
    pub stretch: Option<f64>,
    /// Edge of the start ball, unit-cube coordinates, in (0, 0.5]. Default
    /// [`DEFAULT_INIT_SPREAD`].
    pub init_spread: Option<f64>,
    /// Constant sets kept, evenly spaced over the post-burn-in draws, for `posterior.csv` and
    /// the bands; ≥ 1. Default [`DEFAULT_SETS`].
    pub sets: Option<usize>,
    /// Iterations of a pilot run from the start ball; 0 (the default) for none. With a pilot,
    /// the main run starts over-dispersed around the pilot's second half (see
    /// [`PosteriorConfig::pilot`]).
    pub pilot: Option<usize>,
    /// Over-dispersion of the main run's start: the pilot's covariance is scaled by its square.
    /// ≥ 1. Default [`DEFAULT_PILOT_DISPERSION`].
    pub pilot_dispersion: Option<f64>,
    /// The coordinates the walkers move in: `"unit"` (the prior box) or `"logit"` (unbounded).
    /// Default `"unit"`: on the shipped posterior the logit coordinates mixed no faster and
    /// cost more simulations (every proposal is inside the prior; docs/calibration.md).
    pub coordinates: Option<Coordinates>,
    /// Fraction in [0, 1] of differential-evolution moves, the rest stretch moves; > 0 needs at
    /// least 4 walkers. Default 0, the stretch move alone (emcee's default, good in a few
    /// dimensions); the shipped config sets 1, which mixed fastest on its 13-dimensional
    /// posterior (docs/calibration.md, "Choosing the moves").
    pub de_fraction: Option<f64>,
    /// Log-scale parameters (by [`Parameter::name`]) whose sampler coordinate is their value
    /// scaled linearly to [0, 1] over their bounds, s = (x − min)/(max − min), instead of their
    /// prior's log scale; the prior stays log-uniform (the log-density gains ln du/ds). Default
    /// none. A nonlinear change of coordinates: it straightens a trade-off that is linear in
    /// the values themselves (docs/calibration.md, "Straightening the ridge").
    pub linear: Option<Vec<String>>,
    /// Fraction in [0, 1] of snooker moves (ter Braak & Vrugt 2008; the rest split by
    /// `de_fraction`); > 0 needs at least 6 walkers. Default 0.
    pub snooker_fraction: Option<f64>,
}

/// The coordinates the walkers move in.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Coordinates {
    /// The unit cube of the prior box, u in [0, 1]^d, where the prior is flat: a proposal
    /// outside the box is rejected.
    #[default]
    Unit,
    /// z = logit(u) = ln(u / (1 − u)) in every coordinate, unbounded: no proposal leaves the
    /// prior, and the log-density gains the log-Jacobian ln u + ln(1 − u) of u(z).
    Logit,
}

/// `[error]`, as written.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ErrorToml {
    /// A fixed relative model error σ in (0, 1); absent: σ is sampled.
    pub model_error: Option<f64>,
    /// Lower end of σ's log-uniform prior, > 0. Default 0.005.
    pub model_error_min: Option<f64>,
    /// Upper end of σ's log-uniform prior, ≤ 1. Default 0.5.
    pub model_error_max: Option<f64>,
    /// Include the rounding of the published numbers to their printed digits. Default true.
    pub rounding: Option<bool>,
}

/// The relative model error σ: fixed, or sampled with a log-uniform prior.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModelError {
    /// σ fixed at this value.
    Fixed(f64),
    /// σ sampled, log-uniform on [min, max].
    Sampled {
        /// Lower end.
        min: f64,
        /// Upper end.
        max: f64,
    },
}

/// The error model of the published numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorModel {
    /// The relative model-error term.
    pub model_error: ModelError,
    /// Whether the rounding to the printed digits is included.
    pub rounding: bool,
}

/// A validated posterior config.
#[derive(Debug, Clone, PartialEq)]
pub struct PosteriorConfig {
    /// The calibration config: priors, data, fixed constants.
    pub calibration: CalibrationConfig,
    /// The constants the walkers start around.
    pub init: PaperConstants,
    /// Seed.
    pub seed: u64,
    /// Walkers.
    pub walkers: usize,
    /// Iterations.
    pub iterations: usize,
    /// Burn-in iterations.
    pub burn_in: usize,
    /// Stretch scale a.
    pub stretch: f64,
    /// Start-ball edge, unit-cube coordinates.
    pub init_spread: f64,
    /// Constant sets kept.
    pub sets: usize,
    /// Pilot iterations (0: none). The pilot runs from the start ball; the main run's walkers
    /// then start at independent draws from a normal with the mean and `pilot_dispersion`² ×
    /// the covariance of the pilot's second half (unit-cube coordinates), truncated to the
    /// prior box: an over-dispersed start, as split R-hat wants (BDA3 §11.4).
    pub pilot: usize,
    /// Over-dispersion factor of the main run's start, ≥ 1 (a factor on the pilot's sd).
    pub pilot_dispersion: f64,
    /// The coordinates the walkers move in.
    pub coordinates: Coordinates,
    /// Fraction of differential-evolution moves, among those that are not snooker moves.
    pub de_fraction: f64,
    /// Fraction of snooker moves.
    pub snooker_fraction: f64,
    /// Per fitted parameter (config order): whether its sampler coordinate is its linear
    /// value over the bounds rather than its log scale (`sampler.linear`; only log-scale
    /// parameters).
    pub linear: Vec<bool>,
    /// The error model.
    pub error: ErrorModel,
}

impl PosteriorConfig {
    /// The sampled dimension: the fitted constants, plus σ when it is sampled.
    pub fn dim(&self) -> usize {
        self.calibration.parameters.len() + usize::from(self.sampled_sigma())
    }

    pub(super) fn sampled_sigma(&self) -> bool {
        matches!(self.error.model_error, ModelError::Sampled { .. })
    }

    /// The names of the sampled coordinates: the parameters' names
    /// ([`Parameter::name`]), then [`MODEL_ERROR_COLUMN`] when σ is sampled.
    pub fn coordinate_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self
            .calibration
            .parameters
            .iter()
            .map(Parameter::name)
            .collect();
        if self.sampled_sigma() {
            names.push(MODEL_ERROR_COLUMN.into());
        }
        names
    }

    /// The parameter values and σ at unit-cube coordinates `u`.
    pub fn values_at(&self, u: &[f64]) -> (Vec<f64>, f64) {
        let values = self
            .calibration
            .parameters
            .iter()
            .zip(u)
            .map(|(p, &x)| p.value_at(x))
            .collect();
        let sigma = match self.error.model_error {
            ModelError::Fixed(s) => s,
            ModelError::Sampled { min, max } => {
                let x = u.get(self.calibration.parameters.len()).copied();
                let x = x.unwrap_or(0.5).clamp(0.0, 1.0);
                (min.ln() + x * (max.ln() - min.ln())).exp()
            }
        };
        (values, sigma)
    }

    /// The unit coordinate of σ (sampled σ only).
    pub(super) fn sigma_unit(&self, sigma: f64) -> Option<f64> {
        match self.error.model_error {
            ModelError::Fixed(_) => None,
            ModelError::Sampled { min, max } => {
                let s = sigma.clamp(min, max);
                Some((s.ln() - min.ln()) / (max.ln() - min.ln()))
            }
        }
    }
}

impl PosteriorToml {
    /// Validates against the already-loaded calibration config and init constants. Pure;
    /// errors name the key path (`sampler.walkers`, `error.model_error`).
    pub fn to_config(
        &self,
        calibration: CalibrationConfig,
        init: PaperConstants,
    ) -> Result<PosteriorConfig, ScenarioError> {
        let e = &self.error;
        let model_error = match e.model_error {
            Some(s) => {
                if !(s.is_finite() && s > 0.0 && s < 1.0) {
                    return Err(ScenarioError::out_of_range(
                        "error.model_error",
                        s,
                        "a relative error in (0, 1)",
                    ));
                }
                for (k, v) in [
                    ("model_error_min", e.model_error_min),
                    ("model_error_max", e.model_error_max),
                ] {
                    if v.is_some() {
                        return Err(ScenarioError::Conflict {
                            key_path: format!("error.{k}"),
                            message: "a prior range only applies when error.model_error is \
                                      absent (sampled)"
                                .into(),
                        });
                    }
                }
                ModelError::Fixed(s)
            }
            None => {
                let min = e.model_error_min.unwrap_or(DEFAULT_MODEL_ERROR_RANGE.0);
                let max = e.model_error_max.unwrap_or(DEFAULT_MODEL_ERROR_RANGE.1);
                if !(min.is_finite() && min > 0.0) {
                    return Err(ScenarioError::out_of_range(
                        "error.model_error_min",
                        min,
                        "a finite relative error > 0",
                    ));
                }
                if !(max.is_finite() && max > min && max <= 1.0) {
                    return Err(ScenarioError::out_of_range(
                        "error.model_error_max",
                        max,
                        format!("a relative error in ({min}, 1]"),
                    ));
                }
                ModelError::Sampled { min, max }
            }
        };
        let dim = calibration.parameters.len() + usize::from(e.model_error.is_none());
        let s = &self.sampler;
        let default_walkers = 2 * dim + 2;
        let walkers = s.walkers.unwrap_or(default_walkers);
        if walkers % 2 != 0 || walkers < 2 * dim {
            return Err(ScenarioError::out_of_range(
                "sampler.walkers",
                walkers as f64,
                format!("an even number >= 2 x {dim} (the sampled dimension)"),
            ));
        }
        let iterations = s.iterations.unwrap_or(DEFAULT_ITERATIONS);
        if iterations < 4 {
            return Err(ScenarioError::out_of_range(
                "sampler.iterations",
                iterations as f64,
                "at least 4 iterations",
            ));
        }
        let burn_in = s.burn_in.unwrap_or(iterations / 2);
        if iterations - burn_in.min(iterations) < 4 {
            return Err(ScenarioError::out_of_range(
                "sampler.burn_in",
                burn_in as f64,
                format!("at most {} (iterations - 4)", iterations - 4),
            ));
        }
        let stretch = s.stretch.unwrap_or(DEFAULT_STRETCH);
        if !(stretch.is_finite() && stretch > 1.0) {
            return Err(ScenarioError::out_of_range(
                "sampler.stretch",
                stretch,
                "a finite stretch scale > 1",
            ));
        }
        let init_spread = s.init_spread.unwrap_or(DEFAULT_INIT_SPREAD);
        if !(init_spread.is_finite() && init_spread > 0.0 && init_spread <= 0.5) {
            return Err(ScenarioError::out_of_range(
                "sampler.init_spread",
                init_spread,
                "a ball edge in (0, 0.5] (unit-cube coordinates)",
            ));
        }
        let pilot = s.pilot.unwrap_or(0);
        if pilot != 0 && pilot < 4 {
            return Err(ScenarioError::out_of_range(
                "sampler.pilot",
                pilot as f64,
                "0 (no pilot) or at least 4 iterations",
            ));
        }
        let pilot_dispersion = s.pilot_dispersion.unwrap_or(DEFAULT_PILOT_DISPERSION);
        if !(pilot_dispersion.is_finite() && (1.0..=10.0).contains(&pilot_dispersion)) {
            return Err(ScenarioError::out_of_range(
                "sampler.pilot_dispersion",
                pilot_dispersion,
                "a factor on the pilot's sd in [1, 10]",
            ));
        }
        let de_fraction = s.de_fraction.unwrap_or(0.0);
        if !(0.0..=1.0).contains(&de_fraction) {
            return Err(ScenarioError::out_of_range(
                "sampler.de_fraction",
                de_fraction,
                "a fraction of differential-evolution moves in [0, 1]",
            ));
        }
        if de_fraction > 0.0 && walkers < 4 {
            return Err(ScenarioError::Conflict {
                key_path: "sampler.de_fraction".into(),
                message: format!(
                    "differential-evolution moves need at least 4 walkers (sampler.walkers = \
                     {walkers})"
                ),
            });
        }
        let snooker_fraction = s.snooker_fraction.unwrap_or(0.0);
        if !(0.0..=1.0).contains(&snooker_fraction) {
            return Err(ScenarioError::out_of_range(
                "sampler.snooker_fraction",
                snooker_fraction,
                "a fraction of snooker moves in [0, 1]",
            ));
        }
        if snooker_fraction > 0.0 && walkers < 6 {
            return Err(ScenarioError::Conflict {
                key_path: "sampler.snooker_fraction".into(),
                message: format!(
                    "snooker moves need at least 6 walkers (sampler.walkers = {walkers})"
                ),
            });
        }
        let sets = s.sets.unwrap_or(DEFAULT_SETS);
        let draws = (iterations - burn_in) * walkers;
        if sets < 1 || sets > draws {
            return Err(ScenarioError::out_of_range(
                "sampler.sets",
                sets as f64,
                format!("between 1 and the {draws} post-burn-in draws"),
            ));
        }
        let names: Vec<String> = calibration.parameters.iter().map(Parameter::name).collect();
        let mut linear = vec![false; names.len()];
        for n in s.linear.iter().flatten() {
            let Some(i) = names.iter().position(|m| m == n) else {
                return Err(ScenarioError::Conflict {
                    key_path: "sampler.linear".into(),
                    message: format!("{n} is not a fitted parameter ({})", names.join(", ")),
                });
            };
            if calibration.parameters[i].scale != crate::calibrate::Scale::Log {
                return Err(ScenarioError::Conflict {
                    key_path: "sampler.linear".into(),
                    message: format!("{n} has a linear scale already"),
                });
            }
            if linear[i] {
                return Err(ScenarioError::Conflict {
                    key_path: "sampler.linear".into(),
                    message: format!("{n} is listed twice"),
                });
            }
            linear[i] = true;
        }
        if let Some((key, _)) = &init.group_abc {
            if !calibration
                .parameters
                .iter()
                .any(|p| p.group == Group::Abc && &p.key == key)
            {
                return Err(ScenarioError::Conflict {
                    key_path: "init".into(),
                    message: format!(
                        "the init file declares group_abc.{key}, which the calibration does \
                         not fit"
                    ),
                });
            }
        }
        Ok(PosteriorConfig {
            calibration,
            init,
            seed: self.seed,
            walkers,
            iterations,
            burn_in,
            stretch,
            init_spread,
            sets,
            pilot,
            pilot_dispersion,
            coordinates: s.coordinates.unwrap_or_default(),
            de_fraction,
            snooker_fraction,
            linear,
            error: ErrorModel {
                model_error,
                rounding: e.rounding.unwrap_or(true),
            },
        })
    }
}

/// A posterior config read with everything it names.
#[derive(Debug, Clone)]
pub struct LoadedPosterior {
    /// The file as written (seed override applied).
    pub toml: PosteriorToml,
    /// The validated config.
    pub config: PosteriorConfig,
    /// The reference records (the calibration's).
    pub reference: ReferenceData,
}

/// Reads a posterior config and the files it names. Errors name the key path; an error inside
/// the calibration config is nested at `calibration`.
pub fn load_posterior(path: &Path, seed: Option<u64>) -> Result<LoadedPosterior, ScenarioError> {
    let text = read_text(path)?;
    let mut toml: PosteriorToml = from_toml_str(&text)?;
    if let Some(s) = seed {
        toml.seed = s;
    }
    let dir = base_dir_of(path);
    let cal_path = dir.join(&toml.calibration);
    let cal = load_config(&cal_path, None).map_err(|e| ScenarioError::Included {
        key_path: "calibration".into(),
        file: toml.calibration.clone(),
        path: cal_path.clone(),
        source: Box::new(e),
    })?;
    let init = load_constants_file("init", &toml.init, dir)?;
    let config = toml.to_config(cal.config, init)?;
    Ok(LoadedPosterior {
        toml,
        config,
        reference: cal.reference,
    })
}

// ---------------------------------------------------------------------------------------------
// The error model and the likelihood
// ---------------------------------------------------------------------------------------------

/// The unit of the last printed digit of a published number: the last digit of its shortest
/// decimal form, but at most a tenth of its leading digit's unit (at least two significant
/// digits, since the paper prints 2-4 and a data file drops trailing zeros: "0.90" is stored
/// as 0.9).
///
/// ```
/// use mudpen_io::posterior::printed_unit;
/// assert_eq!(printed_unit(1412.0), 1.0);
/// assert!((printed_unit(0.112) - 0.001).abs() < 1e-15);
/// assert!((printed_unit(0.9) - 0.01).abs() < 1e-15);
/// assert!((printed_unit(15.6) - 0.1).abs() < 1e-12);
/// ```
pub fn printed_unit(p: f64) -> f64 {
    if !(p.is_finite() && p != 0.0) {
        return 0.0;
    }
    let text = format!("{}", p.abs());
    let decimals = text.split_once('.').map_or(0, |(_, f)| f.len()) as i32;
    let last = 10f64.powi(-decimals);
    let two_sig = 10f64.powf(p.abs().log10().floor() - 1.0);
    last.min(two_sig)
}
