//! `mudpen posterior`: the set of constants consistent with the paper's Section IV numbers, as
//! a Bayesian posterior sampled by MCMC, with its identifiability table and the prediction
//! bands of every study (documented in `docs/calibration.md`).
//!
//! The posterior is over the constants that a calibration config (`data/calibration.toml`)
//! fits, with that config's studies and exclusions; nothing else is fitted, and in particular
//! nothing of IV.B or IV.F (the calibration config rejects F, and B has no published numbers).
//!
//! - **Priors** are the config's bounds: uniform in the parameter's search scale (log-uniform
//!   for `scale = "log"`). The sampler works in the same unit-cube coordinates as the
//!   optimiser, where the prior is flat on [0, 1]^d.
//! - **Error model** of a published number p_i against the model value m_i(θ):
//!   p_i = m_i(θ) + e_i, e_i ~ N(0, (σ p_i)² + δ_i²/12). σ is a relative model-error term, the
//!   same for every record, sampled with a log-uniform prior (or fixed in the config); δ_i is
//!   the unit of the last printed digit of p_i (see [`printed_unit`]), so δ_i²/12 is the
//!   variance of the rounding to the printed digits.
//! - **Likelihood evaluations** run the fitted cases on the one stage simulator with the
//!   summary fast path (no output grid), exactly as the calibration optimiser's do. A constant
//!   set the core rejects or whose stage fails has zero likelihood: the move is rejected.
//! - **Sampler**: the affine-invariant ensemble sampler of [`sampler`], parallel over the
//!   walkers of each half-ensemble; the chain is bit-identical on any thread count.
//!
//! Layers: [`PosteriorConfig`] is parsed and validated purely ([`PosteriorToml::to_config`]);
//! [`sample_posterior`] is the pure core (no I/O, the current rayon pool); [`bands`] and
//! [`identifiability`] are pure post-processing; [`posterior_command`] reads the files, draws
//! the progress bar and writes the outputs. [`PosteriorSets`] reads a shipped sample
//! (`data/posterior.csv`) back for `mudpen paper`.

pub mod sampler;

use std::io::IsTerminal;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Context;
use mudpen_core::stage::stage_summary;
use mudpen_core::summary::Summary;
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::calibrate::{
    load_config, CalibrateError, CalibrationConfig, Group, Parameter, RecordId, Scale,
};
use crate::scenario::{base_dir_of, from_toml_str, load_constants_file, read_text, ScenarioError};
use crate::studies::{paper_cases, quantity, unit_of, PaperConstants, Record, ReferenceData};
use sampler::{
    effective_sample_size, integrated_time, quantile, run_stretch, split_rhat, walker_rng, Chain,
    SamplerError, StretchSettings, DEFAULT_STRETCH,
};

/// Default iterations of the ensemble.
pub const DEFAULT_ITERATIONS: usize = 2000;
/// Default edge of the start ball around the `init` constants, in unit-cube coordinates: one
/// hundredth of each prior range, small enough to start inside the best basin, large enough
/// for the stretch move to expand from.
pub const DEFAULT_INIT_SPREAD: f64 = 0.01;
/// Default over-dispersion of the main run's start after a pilot: 1.5 × the pilot's sd in every
/// direction (the pilot has not spread fully along the weakly identified directions, and split
/// R-hat is only a test of convergence from an over-dispersed start).
pub const DEFAULT_PILOT_DISPERSION: f64 = 1.5;
/// Default number of constant sets kept for the bands (`posterior.csv`).
pub const DEFAULT_SETS: usize = 400;
/// Default log-uniform prior range of the relative model error σ: from 0.5 % (below the
/// rounding of most printed numbers) to 50 % (a model that explains nothing).
pub const DEFAULT_MODEL_ERROR_RANGE: (f64, f64) = (0.005, 0.5);
/// The name of the model-error column in the sample files.
pub const MODEL_ERROR_COLUMN: &str = "model_error_rel";
/// A constant is flagged when its 90 % interval spans more than this factor.
pub const WIDE_FACTOR: f64 = 2.0;
/// Step of the finite differences of [`identifiability`], unit-cube coordinates.
const FD_STEP: f64 = 1e-3;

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
    /// The error model.
    pub error: ErrorModel,
}

impl PosteriorConfig {
    /// The sampled dimension: the fitted constants, plus σ when it is sampled.
    pub fn dim(&self) -> usize {
        self.calibration.parameters.len() + usize::from(self.sampled_sigma())
    }

    fn sampled_sigma(&self) -> bool {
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
    fn sigma_unit(&self, sigma: f64) -> Option<f64> {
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
        let sets = s.sets.unwrap_or(DEFAULT_SETS);
        let draws = (iterations - burn_in) * walkers;
        if sets < 1 || sets > draws {
            return Err(ScenarioError::out_of_range(
                "sampler.sets",
                sets as f64,
                format!("between 1 and the {draws} post-burn-in draws"),
            ));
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
/// use mudpen::posterior::printed_unit;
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

/// One fitted record with its error-model terms.
#[derive(Debug, Clone)]
struct Target {
    case: usize,
    study: &'static str,
    quantity: &'static str,
    paper: f64,
    /// Rounding variance δ²/12 (0 without rounding).
    round_var: f64,
}

/// The log-posterior of a config on its data, in unit-cube coordinates.
pub struct Posterior<'a> {
    config: &'a PosteriorConfig,
    targets: Vec<Target>,
    needed: Vec<usize>,
    evaluations: AtomicU64,
    failures: AtomicU64,
}

/// Why a posterior could not be sampled.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PosteriorError {
    /// The data or the start constants (as for a calibration).
    #[error(transparent)]
    Data(#[from] CalibrateError),
    /// No start point with a finite posterior near the init constants.
    #[error("walker {walker}: no start point near the init constants simulates ({tries} tries)")]
    Start {
        /// The walker.
        walker: usize,
        /// Points tried.
        tries: usize,
    },
    /// The pilot's covariance is not positive definite (not a finite sample).
    #[error("the pilot run's covariance is not positive definite")]
    PilotCovariance,
    /// The sampler refused the ensemble.
    #[error(transparent)]
    Sampler(#[from] SamplerError),
}

impl<'a> Posterior<'a> {
    /// The fitted records of `reference` (as a calibration selects them) and their error terms.
    pub fn new(
        config: &'a PosteriorConfig,
        reference: &ReferenceData,
    ) -> Result<Self, PosteriorError> {
        let cal = &config.calibration;
        let cases = paper_cases(&cal.start).map_err(CalibrateError::Start)?;
        for (index, r) in reference.records.iter().enumerate() {
            let known = cases.iter().any(|c| {
                c.study == r.study
                    && c.label == r.case
                    && c.quantities.contains(&r.quantity.as_str())
            });
            if !known {
                return Err(CalibrateError::UnknownRecord {
                    index,
                    id: RecordId {
                        study: r.study.clone(),
                        case: r.case.clone(),
                        quantity: r.quantity.clone(),
                    },
                }
                .into());
            }
        }
        let mut targets = Vec::new();
        for (i, c) in cases.iter().enumerate() {
            for &q in c.quantities {
                let rec = Record {
                    study: c.study.into(),
                    case: c.label.clone(),
                    quantity: q.into(),
                    unit: String::new(),
                    model: None,
                    paper: reference.lookup(c.study, &c.label, q),
                };
                if !cal.is_fitted(&rec) {
                    continue;
                }
                let paper = rec.paper.unwrap_or(f64::NAN);
                if !(paper.is_finite() && paper != 0.0) {
                    return Err(CalibrateError::UnusableRecord {
                        id: RecordId {
                            study: rec.study,
                            case: rec.case,
                            quantity: rec.quantity,
                        },
                        paper,
                        objective: "posterior",
                        need: "finite non-zero",
                    }
                    .into());
                }
                let d = if config.error.rounding {
                    printed_unit(paper)
                } else {
                    0.0
                };
                targets.push(Target {
                    case: i,
                    study: c.study,
                    quantity: q,
                    paper,
                    round_var: d * d / 12.0,
                });
            }
        }
        if targets.is_empty() {
            return Err(CalibrateError::NoRecords {
                studies: cal.studies.clone(),
            }
            .into());
        }
        let mut needed: Vec<usize> = targets.iter().map(|t| t.case).collect();
        needed.dedup();
        Ok(Self {
            config,
            targets,
            needed,
            evaluations: AtomicU64::new(0),
            failures: AtomicU64::new(0),
        })
    }

    /// Number of fitted records.
    pub fn records(&self) -> usize {
        self.targets.len()
    }

    /// The model values of the fitted records at parameter values (fast path, sequential), or
    /// `None` if the set is rejected or a stage fails or gives a non-finite value.
    pub fn model_values(&self, values: &[f64]) -> Option<Vec<f64>> {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let out = (|| {
            let mut pc = self.config.calibration.constants_at(values).ok()?;
            pc.solver.output_interval_s = None;
            let cases = paper_cases(&pc).ok()?;
            let mut summaries: Vec<(usize, Summary)> = Vec::with_capacity(self.needed.len());
            for &i in &self.needed {
                summaries.push((i, stage_summary(&cases[i].spec).ok()?));
            }
            self.targets
                .iter()
                .map(|t| {
                    let s = &summaries.iter().find(|(i, _)| *i == t.case)?.1;
                    quantity(s, t.quantity).filter(|v| v.is_finite())
                })
                .collect::<Option<Vec<f64>>>()
        })();
        if out.is_none() {
            self.failures.fetch_add(1, Ordering::Relaxed);
        }
        out
    }

    /// ln L: Σ −½ [r²/v + ln v], r = m − p, v = (σ p)² + δ²/12 (constant terms dropped).
    fn log_likelihood(&self, model: &[f64], sigma: f64) -> f64 {
        self.targets
            .iter()
            .zip(model)
            .map(|(t, &m)| {
                let v = (sigma * t.paper).powi(2) + t.round_var;
                let r = m - t.paper;
                -0.5 * (r * r / v + v.ln())
            })
            .sum()
    }

    /// The log-posterior (up to a constant) at unit-cube coordinates: −∞ outside the prior's
    /// support [0, 1]^d or where the model cannot be simulated.
    pub fn log_posterior(&self, u: &[f64]) -> f64 {
        if u.iter().any(|x| !(0.0..=1.0).contains(x)) {
            return f64::NEG_INFINITY;
        }
        let (values, sigma) = self.config.values_at(u);
        match self.model_values(&values) {
            Some(m) => {
                let l = self.log_likelihood(&m, sigma);
                if l.is_finite() {
                    l
                } else {
                    f64::NEG_INFINITY
                }
            }
            None => f64::NEG_INFINITY,
        }
    }

    /// The start points: a ball of edge `init_spread` around the init constants (σ at the rms
    /// relative error there), each from its walker's start stream; a point that does not
    /// simulate is redrawn (at most 100 times).
    fn start_points(&self) -> Result<Vec<Vec<f64>>, PosteriorError> {
        let cfg = self.config;
        let cal = &cfg.calibration;
        let init: Vec<f64> = cal
            .parameters
            .iter()
            .map(|p| {
                let v = match (p.group, &cfg.init.group_abc) {
                    (Group::Abc, Some((k, v))) if k == &p.key => *v,
                    _ => cfg.init.bit.get(&p.key).unwrap_or(p.min),
                };
                p.unit_of(v)
            })
            .collect();
        let sigma_u = {
            let values: Vec<f64> = cal
                .parameters
                .iter()
                .zip(&init)
                .map(|(p, &u)| p.value_at(u))
                .collect();
            let rms = self.model_values(&values).map_or(0.05, |m| {
                let s: f64 = self
                    .targets
                    .iter()
                    .zip(&m)
                    .map(|(t, v)| ((v - t.paper) / t.paper).powi(2))
                    .sum();
                (s / m.len() as f64).sqrt()
            });
            cfg.sigma_unit(rms)
        };
        let centre: Vec<f64> = init.into_iter().chain(sigma_u).collect();
        const TRIES: usize = 100;
        (0..cfg.walkers)
            .into_par_iter()
            .map(|w| {
                for attempt in 0..TRIES {
                    let mut rng = walker_rng(cfg.seed, w as u64, u64::MAX - attempt as u64);
                    let p: Vec<f64> = centre
                        .iter()
                        .map(|&c| {
                            let x = c + cfg.init_spread * (rng.random::<f64>() - 0.5);
                            // Reflect into the open cube.
                            let x = if x < 0.0 { -x } else { x };
                            let x = if x > 1.0 { 2.0 - x } else { x };
                            x.clamp(1e-9, 1.0 - 1e-9)
                        })
                        .collect();
                    if self.log_posterior(&p).is_finite() {
                        return Ok(p);
                    }
                }
                Err(PosteriorError::Start {
                    walker: w,
                    tries: TRIES,
                })
            })
            .collect()
    }
}

impl Posterior<'_> {
    /// The main run's start after a pilot: walker w draws from N(m, k² Σ) truncated to the
    /// open prior box, with m and Σ the mean and covariance of the pilot's second half (all
    /// walkers) and k the config's `pilot_dispersion`, from the walker's own stream (so the
    /// start is thread-independent). A draw outside the box or that does not simulate is
    /// redrawn, at most 1000 times.
    fn dispersed_start(&self, pilot: &Chain) -> Result<Vec<Vec<f64>>, PosteriorError> {
        let cfg = self.config;
        let d = pilot.dim;
        let from = pilot.iterations / 2;
        let n = ((pilot.iterations - from) * pilot.walkers) as f64;
        let points = || {
            (from..pilot.iterations)
                .flat_map(move |t| (0..pilot.walkers).map(move |w| pilot.position(t, w)))
        };
        let mut mean = vec![0.0; d];
        for p in points() {
            for (m, x) in mean.iter_mut().zip(p) {
                *m += x / n;
            }
        }
        let mut cov = vec![vec![0.0; d]; d];
        for p in points() {
            for i in 0..d {
                for j in 0..=i {
                    cov[i][j] += (p[i] - mean[i]) * (p[j] - mean[j]) / (n - 1.0);
                }
            }
        }
        for (i, row) in cov.iter_mut().enumerate() {
            // A floor keeps the factorisation defined if a coordinate has not moved at all.
            row[i] += 1e-12;
        }
        let l = cholesky_lower(&cov).ok_or(PosteriorError::PilotCovariance)?;
        let k = cfg.pilot_dispersion;
        const TRIES: usize = 1000;
        (0..cfg.walkers)
            .into_par_iter()
            .map(|w| {
                let mut rng = walker_rng(pilot_seed(cfg.seed), w as u64, u64::MAX);
                for _ in 0..TRIES {
                    let z: Vec<f64> = (0..d).map(|_| standard_normal(&mut rng)).collect();
                    let p: Vec<f64> = (0..d)
                        .map(|i| mean[i] + k * (0..=i).map(|j| l[i][j] * z[j]).sum::<f64>())
                        .collect();
                    if p.iter().all(|x| *x > 0.0 && *x < 1.0) && self.log_posterior(&p).is_finite()
                    {
                        return Ok(p);
                    }
                }
                Err(PosteriorError::Start {
                    walker: w,
                    tries: TRIES,
                })
            })
            .collect()
    }
}

/// The lower Cholesky factor L (L Lᵀ = A) of a symmetric positive definite matrix, of which
/// only the lower triangle is read; `None` if it is not positive definite. Hand-written: the
/// root crate does not depend on a linear-algebra crate, and d is about 13.
fn cholesky_lower(a: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let d = a.len();
    let mut l = vec![vec![0.0; d]; d];
    for i in 0..d {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let v = a[i][i] - s;
                if !(v.is_finite() && v > 0.0) {
                    return None;
                }
                l[i][i] = v.sqrt();
            } else {
                l[i][j] = (a[i][j] - s) / l[j][j];
            }
        }
    }
    Some(l)
}

/// The seed of the pilot run's streams: another seed than the main run's, so the two runs
/// draw independent numbers.
fn pilot_seed(seed: u64) -> u64 {
    seed ^ 0x5049_4C4F_5452_554E // "PILOTRUN"
}

// ---------------------------------------------------------------------------------------------
// The result
// ---------------------------------------------------------------------------------------------

/// Convergence diagnostics of one sampled coordinate (post burn-in).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    /// Coordinate name.
    pub name: String,
    /// Integrated autocorrelation time, iterations.
    pub tau: f64,
    /// Whether the post-burn-in chain is longer than 50 τ.
    pub tau_reliable: bool,
    /// Effective sample size W n / τ.
    pub ess: f64,
    /// Split R-hat across the walkers' half-chains.
    pub split_rhat: f64,
}

/// A posterior sample and how it was drawn.
#[derive(Debug, Clone)]
pub struct PosteriorOutcome {
    /// The sampled coordinates' names.
    pub names: Vec<String>,
    /// The full chain, unit-cube coordinates.
    pub chain: Chain,
    /// Burn-in iterations.
    pub burn_in: usize,
    /// The kept constant sets: parameter values then σ, with their log-posterior, walker and
    /// iteration.
    pub sets: Vec<KeptSet>,
    /// Diagnostics per coordinate.
    pub diagnostics: Vec<Diagnostic>,
    /// Likelihood evaluations, including the start points.
    pub evaluations: u64,
    /// Evaluations whose constants could not be simulated.
    pub failures: u64,
    /// Fitted records.
    pub records: usize,
    /// The best draw (highest log-posterior), unit coordinates.
    pub best_unit: Vec<f64>,
    /// The pilot run's acceptance, when there was a pilot.
    pub pilot_acceptance: Option<f64>,
}

/// One kept posterior draw.
#[derive(Debug, Clone, PartialEq)]
pub struct KeptSet {
    /// Iteration (0-based, of the stored chain).
    pub iteration: usize,
    /// Walker.
    pub walker: usize,
    /// Log-posterior (up to a constant).
    pub log_posterior: f64,
    /// The fitted parameters' values, config order.
    pub values: Vec<f64>,
    /// The relative model error σ.
    pub model_error: f64,
}

/// Samples the posterior. Pure: no I/O; runs on the current rayon pool. `on_iter(iteration,
/// acceptance)` is called after every iteration from the calling thread. The same config gives
/// a bit-identical outcome at any thread count.
pub fn sample_posterior(
    config: &PosteriorConfig,
    reference: &ReferenceData,
    on_iter: &(dyn Fn(usize, f64) + Sync),
) -> Result<PosteriorOutcome, PosteriorError> {
    let post = Posterior::new(config, reference)?;
    let ball = post.start_points()?;
    let lp = |u: &[f64]| post.log_posterior(u);
    let (start, pilot_acceptance) = if config.pilot > 0 {
        let settings = StretchSettings {
            iterations: config.pilot,
            stretch: config.stretch,
            seed: pilot_seed(config.seed),
        };
        let pilot = run_stretch(&lp, &ball, &settings, on_iter)?;
        (post.dispersed_start(&pilot)?, Some(pilot.acceptance()))
    } else {
        (ball, None)
    };
    let settings = StretchSettings {
        iterations: config.iterations,
        stretch: config.stretch,
        seed: config.seed,
    };
    let offset = config.pilot;
    let main_iter = |i: usize, acc: f64| on_iter(offset + i, acc);
    let chain = run_stretch(&lp, &start, &settings, &main_iter)?;
    let names = config.coordinate_names();
    let burn = config.burn_in;
    let diagnostics = names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let (tau, tau_reliable) = integrated_time(&chain, i, burn);
            Diagnostic {
                name: name.clone(),
                tau,
                tau_reliable,
                ess: effective_sample_size(&chain, i, burn),
                split_rhat: split_rhat(&chain, i, burn),
            }
        })
        .collect();
    let draws = (config.iterations - burn) * config.walkers;
    let sets = (0..config.sets)
        .map(|k| {
            let idx = k * draws / config.sets;
            let (t, w) = (burn + idx / config.walkers, idx % config.walkers);
            let (values, model_error) = config.values_at(chain.position(t, w));
            KeptSet {
                iteration: t,
                walker: w,
                log_posterior: chain.log_prob_at(t, w),
                values,
                model_error,
            }
        })
        .collect();
    let mut best = (f64::NEG_INFINITY, 0, 0);
    for t in burn..chain.iterations {
        for w in 0..chain.walkers {
            let l = chain.log_prob_at(t, w);
            if l > best.0 {
                best = (l, t, w);
            }
        }
    }
    let best_unit = chain.position(best.1, best.2).to_vec();
    Ok(PosteriorOutcome {
        names,
        burn_in: burn,
        sets,
        diagnostics,
        evaluations: post.evaluations.load(Ordering::Relaxed),
        failures: post.failures.load(Ordering::Relaxed),
        records: post.records(),
        best_unit,
        pilot_acceptance,
        chain,
    })
}

// ---------------------------------------------------------------------------------------------
// Posterior sets on disk (`posterior.csv`)
// ---------------------------------------------------------------------------------------------

/// Posterior constant sets as read back from a `posterior.csv`: one column per fitted
/// parameter (`mass_kg`, `group_abc.k3_n_m`), the model error σ, and bookkeeping columns.
#[derive(Debug, Clone, PartialEq)]
pub struct PosteriorSets {
    /// The parameter columns: (key, group).
    pub parameters: Vec<(String, Group)>,
    /// One row per set: the parameters' values.
    pub values: Vec<Vec<f64>>,
    /// σ per set.
    pub model_error: Vec<f64>,
}

/// Bookkeeping columns of `posterior.csv` that are not constants.
const BOOK_COLUMNS: [&str; 3] = ["iteration", "walker", "log_posterior"];

impl PosteriorSets {
    /// The sets of an outcome.
    pub fn of(config: &PosteriorConfig, outcome: &PosteriorOutcome) -> Self {
        Self {
            parameters: config
                .calibration
                .parameters
                .iter()
                .map(|p| (p.key.clone(), p.group))
                .collect(),
            values: outcome.sets.iter().map(|s| s.values.clone()).collect(),
            model_error: outcome.sets.iter().map(|s| s.model_error).collect(),
        }
    }

    /// Parses `posterior.csv` text. Errors name the line and column.
    pub fn from_csv(text: &str) -> anyhow::Result<Self> {
        let mut r = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .from_reader(text.as_bytes());
        let header = r.headers()?.clone();
        let mut parameters = Vec::new();
        let mut cols = Vec::new();
        let mut sigma_col = None;
        for (i, h) in header.iter().enumerate() {
            if h == MODEL_ERROR_COLUMN {
                sigma_col = Some(i);
            } else if !BOOK_COLUMNS.contains(&h) {
                let (key, group) = match h.strip_prefix("group_abc.") {
                    Some(k) => (k, Group::Abc),
                    None => (h, Group::Main),
                };
                if !mudpen_core::params::NUMERIC_KEYS.contains(&key) {
                    anyhow::bail!("column {} = \"{h}\": not a numeric [bit] key", i + 1);
                }
                parameters.push((key.to_string(), group));
                cols.push(i);
            }
        }
        let sigma_col = sigma_col
            .with_context(|| format!("no \"{MODEL_ERROR_COLUMN}\" column in the header"))?;
        let mut values = Vec::new();
        let mut model_error = Vec::new();
        for (n, row) in r.records().enumerate() {
            let row = row?;
            let num = |i: usize| -> anyhow::Result<f64> {
                let cell = row.get(i).unwrap_or("");
                let v: f64 = cell.trim().parse().with_context(|| {
                    format!("row {} column {} = \"{cell}\": not a number", n + 1, i + 1)
                })?;
                if !v.is_finite() {
                    anyhow::bail!("row {} column {} = {v}: not finite", n + 1, i + 1);
                }
                Ok(v)
            };
            values.push(
                cols.iter()
                    .map(|&i| num(i))
                    .collect::<anyhow::Result<_>>()?,
            );
            model_error.push(num(sigma_col)?);
        }
        if values.is_empty() {
            anyhow::bail!("no posterior sets");
        }
        Ok(Self {
            parameters,
            values,
            model_error,
        })
    }

    /// Constant set `k` over `base`: the columns' values set on the main set or as the A/B/C
    /// group constant.
    pub fn constants(&self, base: &PaperConstants, k: usize) -> Result<PaperConstants, String> {
        let mut pc = base.clone();
        for ((key, group), &v) in self.parameters.iter().zip(&self.values[k]) {
            match group {
                Group::Main => pc.bit.set(key, v).map_err(|e| e.to_string())?,
                Group::Abc => {
                    if let Some((k0, _)) = &base.group_abc {
                        if k0 != key {
                            return Err(format!(
                                "the sets vary group_abc.{key}, the constants declare \
                                 group_abc.{k0}"
                            ));
                        }
                    }
                    pc.group_abc = Some((key.clone(), v));
                }
            }
        }
        if let Some((key, v)) = &pc.group_abc {
            let mut c = pc.bit;
            c.set(key, *v).map_err(|e| e.to_string())?;
        }
        Ok(pc)
    }
}

/// `posterior.csv` (and `chain.csv`): iteration, walker, log_posterior, the parameters, σ.
fn sets_csv(names: &[String], rows: &[KeptSet]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header: Vec<&str> = BOOK_COLUMNS.to_vec();
    header.extend(names.iter().map(String::as_str));
    if !names.iter().any(|n| n == MODEL_ERROR_COLUMN) {
        header.push(MODEL_ERROR_COLUMN);
    }
    w.write_record(&header)?;
    for s in rows {
        let mut row = vec![
            s.iteration.to_string(),
            s.walker.to_string(),
            format!("{:?}", s.log_posterior),
        ];
        row.extend(s.values.iter().map(|v| format!("{v:?}")));
        row.push(format!("{:?}", s.model_error));
        w.write_record(&row)?;
    }
    Ok(w.into_inner()?)
}

// ---------------------------------------------------------------------------------------------
// Prediction bands
// ---------------------------------------------------------------------------------------------

/// A 90 % band: the 5th, 50th and 95th percentiles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// 5th percentile.
    pub p05: f64,
    /// Median.
    pub p50: f64,
    /// 95th percentile.
    pub p95: f64,
}

impl Band {
    /// The band of `values` (NaN if empty).
    pub fn of(values: &[f64]) -> Self {
        Self {
            p05: quantile(values, 0.05),
            p50: quantile(values, 0.5),
            p95: quantile(values, 0.95),
        }
    }

    /// Whether `v` lies in [p05, p95].
    pub fn contains(&self, v: f64) -> bool {
        (self.p05..=self.p95).contains(&v)
    }
}

/// The bands of one record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordBand {
    /// Study.
    pub study: String,
    /// Case label.
    pub case: String,
    /// Quantity.
    pub quantity: String,
    /// Unit.
    pub unit: String,
    /// Paper value, if any.
    pub paper: Option<f64>,
    /// The model value's band over the posterior sets (parameter uncertainty).
    pub band: Band,
    /// The predictive band of a published number: the model value plus the error model's
    /// noise (σ and the rounding).
    pub predictive: Band,
    /// Sets whose stage failed for this case (left out of the band).
    pub failed_sets: usize,
}

/// Number of noise draws per set and record in the predictive band.
const NOISE_DRAWS: usize = 16;

/// The bands of every record of every study A-F (in [`paper_cases`] order) over the sets, each
/// over `base`. Every set runs every case on the fast path; sets run in parallel. The
/// predictive noise is drawn from streams of (seed, set, record), so the result does not
/// depend on the thread count.
pub fn bands(
    base: &PaperConstants,
    sets: &PosteriorSets,
    reference: &ReferenceData,
    rounding: bool,
    seed: u64,
) -> anyhow::Result<Vec<RecordBand>> {
    let template = paper_cases(base).context("building the cases")?;
    let per_set: Vec<Vec<Option<f64>>> = (0..sets.values.len())
        .into_par_iter()
        .map(|k| -> anyhow::Result<Vec<Option<f64>>> {
            let mut pc = sets
                .constants(base, k)
                .map_err(|e| anyhow::anyhow!("posterior set {}: {e}", k + 1))?;
            pc.solver.output_interval_s = None;
            let cases = paper_cases(&pc).context("building the cases")?;
            let mut out = Vec::new();
            for c in &cases {
                let s = stage_summary(&c.spec).ok();
                for q in c.quantities {
                    out.push(
                        s.as_ref()
                            .and_then(|s| quantity(s, q))
                            .filter(|v| v.is_finite()),
                    );
                }
            }
            Ok(out)
        })
        .collect::<anyhow::Result<_>>()?;
    let mut out = Vec::new();
    let mut i = 0;
    for c in &template {
        for q in c.quantities {
            let paper = reference.lookup(c.study, &c.label, q);
            let vals: Vec<f64> = per_set.iter().filter_map(|v| v[i]).collect();
            let mut noisy = Vec::with_capacity(vals.len() * NOISE_DRAWS);
            for (k, v) in per_set.iter().enumerate() {
                let Some(m) = v[i] else { continue };
                let sigma = sets.model_error[k];
                let scale = paper.unwrap_or(m).abs();
                let d = match paper {
                    Some(p) if rounding => printed_unit(p),
                    _ => 0.0,
                };
                let sd = ((sigma * scale).powi(2) + d * d / 12.0).sqrt();
                let mut rng = walker_rng(seed, k as u64, i as u64);
                for _ in 0..NOISE_DRAWS {
                    noisy.push(m + sd * standard_normal(&mut rng));
                }
            }
            out.push(RecordBand {
                study: c.study.into(),
                case: c.label.clone(),
                quantity: (*q).into(),
                unit: unit_of(q).into(),
                paper,
                band: Band::of(&vals),
                predictive: Band::of(&noisy),
                failed_sets: per_set.len() - vals.len(),
            });
            i += 1;
        }
    }
    Ok(out)
}

/// A standard normal draw (Box-Muller).
fn standard_normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

// ---------------------------------------------------------------------------------------------
// Identifiability
// ---------------------------------------------------------------------------------------------

/// What the data say about one fitted constant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identifiability {
    /// Parameter name.
    pub name: String,
    /// Search scale of the prior.
    pub scale: Scale,
    /// Prior lower bound.
    pub min: f64,
    /// Prior upper bound.
    pub max: f64,
    /// The marginal 90 % interval and median.
    pub interval: Band,
    /// p95/p05 (∞ when p05 ≤ 0).
    pub factor: f64,
    /// Whether the interval spans more than a factor of [`WIDE_FACTOR`].
    pub wide: bool,
    /// 1 − posterior variance / prior variance, in unit coordinates: 0 = the data say nothing,
    /// 1 = pinned.
    pub contraction: f64,
    /// Posterior sd in unit coordinates (marginal, every other constant free).
    pub sd_marginal: f64,
    /// Local sd in unit coordinates if every other constant were fixed at the best draw:
    /// 1/√I_kk of the Fisher information there.
    pub sd_conditional: f64,
    /// Each fitted study's share of I_kk (same order as the calibration's studies).
    pub study_share: Vec<(String, f64)>,
    /// The constant most correlated with this one, and the correlation (unit coordinates).
    pub most_correlated: Option<(String, f64)>,
    /// `"alone"` when sd_marginal ≤ 2 sd_conditional (the studies pin it by itself),
    /// `"combination"` when it is pinned only jointly with the others.
    pub pinned: &'static str,
}

/// The identifiability table and the correlation matrix (unit coordinates, over the
/// post-burn-in chain). The Fisher information is that of the scaled residuals
/// (m_i − p_i)/s_i at the best draw, by central differences of step 10⁻³ in unit coordinates.
pub fn identifiability(
    config: &PosteriorConfig,
    reference: &ReferenceData,
    outcome: &PosteriorOutcome,
) -> Result<(Vec<Identifiability>, Vec<Vec<f64>>), PosteriorError> {
    let post = Posterior::new(config, reference)?;
    let params = &config.calibration.parameters;
    let d = outcome.names.len();
    let chain = &outcome.chain;
    let burn = outcome.burn_in;
    let n = ((chain.iterations - burn) * chain.walkers) as f64;
    let draws = || {
        (burn..chain.iterations)
            .flat_map(move |t| (0..chain.walkers).map(move |w| chain.position(t, w)))
    };
    let mut mean = vec![0.0; d];
    for p in draws() {
        for i in 0..d {
            mean[i] += p[i] / n;
        }
    }
    let mut cov = vec![vec![0.0; d]; d];
    for p in draws() {
        for i in 0..d {
            for j in 0..d {
                cov[i][j] += (p[i] - mean[i]) * (p[j] - mean[j]) / (n - 1.0);
            }
        }
    }
    let corr: Vec<Vec<f64>> = (0..d)
        .map(|i| {
            (0..d)
                .map(|j| cov[i][j] / (cov[i][i] * cov[j][j]).sqrt())
                .collect()
        })
        .collect();
    // Local sensitivities at the best draw.
    let (_, sigma) = config.values_at(&outcome.best_unit);
    let scale: Vec<f64> = post
        .targets
        .iter()
        .map(|t| ((sigma * t.paper).powi(2) + t.round_var).sqrt())
        .collect();
    let grads: Vec<Option<Vec<f64>>> = (0..params.len())
        .into_par_iter()
        .map(|k| {
            let at = |h: f64| {
                let mut u = outcome.best_unit.clone();
                u[k] = (u[k] + h).clamp(0.0, 1.0);
                let (v, _) = config.values_at(&u);
                post.model_values(&v).map(|m| (m, u[k]))
            };
            let (hi, uh) = at(FD_STEP)?;
            let (lo, ul) = at(-FD_STEP)?;
            Some(
                hi.iter()
                    .zip(&lo)
                    .zip(&scale)
                    .map(|((a, b), s)| (a - b) / (uh - ul) / s)
                    .collect(),
            )
        })
        .collect();
    let studies = &config.calibration.studies;
    let mut table = Vec::new();
    for (k, p) in params.iter().enumerate() {
        let values: Vec<f64> = outcome.sets.iter().map(|s| s.values[k]).collect();
        let interval = Band::of(&values);
        let factor = if interval.p05 > 0.0 {
            interval.p95 / interval.p05
        } else {
            f64::INFINITY
        };
        let (info, shares) = match &grads[k] {
            Some(g) => {
                let per: Vec<f64> = studies
                    .iter()
                    .map(|s| {
                        post.targets
                            .iter()
                            .zip(g)
                            .filter(|(t, _)| t.study == s)
                            .map(|(_, v)| v * v)
                            .sum()
                    })
                    .collect();
                let total: f64 = per.iter().sum();
                (total, per.iter().map(|v| v / total).collect::<Vec<_>>())
            }
            None => (f64::NAN, vec![f64::NAN; studies.len()]),
        };
        let sd_marginal = cov[k][k].sqrt();
        let sd_conditional = 1.0 / info.sqrt();
        let most_correlated = (0..d)
            .filter(|&j| j != k)
            .max_by(|&a, &b| corr[k][a].abs().total_cmp(&corr[k][b].abs()))
            .map(|j| (outcome.names[j].clone(), corr[k][j]));
        table.push(Identifiability {
            name: p.name(),
            scale: p.scale,
            min: p.min,
            max: p.max,
            interval,
            factor,
            wide: factor.is_nan() || factor > WIDE_FACTOR,
            contraction: 1.0 - 12.0 * cov[k][k],
            sd_marginal,
            sd_conditional,
            study_share: studies.iter().cloned().zip(shares).collect(),
            most_correlated,
            pinned: if sd_marginal <= 2.0 * sd_conditional {
                "alone"
            } else {
                "combination"
            },
        });
    }
    Ok((table, corr))
}

// ---------------------------------------------------------------------------------------------
// `mudpen posterior`: files, pool, progress
// ---------------------------------------------------------------------------------------------

/// Options of `mudpen posterior` that are not in the config file: the same seed override,
/// pool size and progress switch as `mudpen calibrate`'s, so one type serves both.
pub type PosteriorOptions = crate::calibrate::CalibrateOptions;

/// What `mudpen posterior` found, for the terminal line.
#[derive(Debug, Clone)]
pub struct PosteriorReport {
    /// Seed used.
    pub seed: u64,
    /// Acceptance fraction.
    pub acceptance: f64,
    /// Smallest effective sample size over the coordinates.
    pub min_ess: f64,
    /// Largest split R-hat.
    pub max_rhat: f64,
    /// Evaluations.
    pub evaluations: u64,
    /// Wall time, s.
    pub elapsed_s: f64,
    /// Published numbers of the fitted studies outside their predictive bands.
    pub outside: Vec<String>,
}

impl std::fmt::Display for PosteriorReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "posterior (seed {}): acceptance {:.2}, min ESS {:.0}, max split R-hat {:.3}, {} \
             evaluations in {:.0} s; {} fitted numbers outside their 90 % predictive band",
            self.seed,
            self.acceptance,
            self.min_ess,
            self.max_rhat,
            self.evaluations,
            self.elapsed_s,
            self.outside.len()
        )?;
        for o in &self.outside {
            write!(f, "\n  {o}")?;
        }
        Ok(())
    }
}

/// `mudpen posterior CONFIG --out DIR`: samples the posterior and writes `chain.csv`,
/// `posterior.csv`, `identifiability.csv`, `correlations.csv`, `bands.csv` and
/// `posterior.json` under `out` (each atomically).
pub fn posterior_command(
    config: &Path,
    out: &Path,
    opts: &PosteriorOptions,
) -> anyhow::Result<PosteriorReport> {
    let loaded = load_posterior(config, opts.seed).with_context(|| config.display().to_string())?;
    let cfg = &loaded.config;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .context("building the thread pool")?;
    let bar = if opts.progress && std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new((cfg.pilot + cfg.iterations) as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} iterations (eta {eta})  {msg}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let on_iter = |i: usize, acc: f64| {
        bar.set_position(i as u64);
        bar.set_message(format!("acceptance {acc:.2}"));
    };
    let started = Instant::now();
    let outcome = pool
        .install(|| sample_posterior(cfg, &loaded.reference, &on_iter))
        .with_context(|| format!("sampling the posterior of {}", config.display()))?;
    bar.finish_and_clear();
    let sets = PosteriorSets::of(cfg, &outcome);
    let bands = pool.install(|| {
        bands(
            &cfg.calibration.start,
            &sets,
            &loaded.reference,
            cfg.error.rounding,
            cfg.seed,
        )
    })?;
    let (table, corr) = pool.install(|| identifiability(cfg, &loaded.reference, &outcome))?;
    let elapsed_s = started.elapsed().as_secs_f64();

    let fitted = |b: &RecordBand| {
        cfg.calibration.is_fitted(&Record {
            study: b.study.clone(),
            case: b.case.clone(),
            quantity: b.quantity.clone(),
            unit: b.unit.clone(),
            model: None,
            paper: b.paper,
        })
    };
    let outside: Vec<String> = bands
        .iter()
        .filter(|b| fitted(b) && b.paper.is_some_and(|p| !b.predictive.contains(p)))
        .map(|b| {
            format!(
                "{}:{}:{} paper {} vs predictive [{}, {}] {}",
                b.study,
                b.case,
                b.quantity,
                b.paper.unwrap_or(f64::NAN),
                sig4(b.predictive.p05),
                sig4(b.predictive.p95),
                b.unit
            )
        })
        .collect();

    crate::output::ensure_dir(out)?;
    let all: Vec<KeptSet> = (outcome.burn_in..outcome.chain.iterations)
        .flat_map(|t| (0..outcome.chain.walkers).map(move |w| (t, w)))
        .map(|(t, w)| {
            let (values, model_error) = cfg.values_at(outcome.chain.position(t, w));
            KeptSet {
                iteration: t,
                walker: w,
                log_posterior: outcome.chain.log_prob_at(t, w),
                values,
                model_error,
            }
        })
        .collect();
    let param_names: Vec<String> = cfg
        .calibration
        .parameters
        .iter()
        .map(Parameter::name)
        .collect();
    crate::output::write_atomic(&out.join("chain.csv"), &sets_csv(&param_names, &all)?)?;
    crate::output::write_atomic(
        &out.join("posterior.csv"),
        &sets_csv(&param_names, &outcome.sets)?,
    )?;
    crate::output::write_atomic(
        &out.join("identifiability.csv"),
        &identifiability_csv(&table)?,
    )?;
    crate::output::write_atomic(
        &out.join("correlations.csv"),
        &correlations_csv(&outcome.names, &corr)?,
    )?;
    crate::output::write_atomic(&out.join("bands.csv"), &bands_csv(&bands, &fitted)?)?;
    let report = PosteriorReport {
        seed: cfg.seed,
        acceptance: outcome.chain.acceptance(),
        min_ess: outcome
            .diagnostics
            .iter()
            .map(|d| d.ess)
            .fold(f64::INFINITY, f64::min),
        max_rhat: outcome
            .diagnostics
            .iter()
            .map(|d| d.split_rhat)
            .fold(f64::NEG_INFINITY, f64::max),
        evaluations: outcome.evaluations,
        elapsed_s,
        outside,
    };
    let finite = |x: f64| if x.is_finite() { Some(x) } else { None };
    let json = serde_json::json!({
        "config_file": config.display().to_string(),
        "config": loaded.toml,
        "seed": cfg.seed,
        "walkers": cfg.walkers,
        "iterations": cfg.iterations,
        "burn_in": cfg.burn_in,
        "pilot": cfg.pilot,
        "pilot_dispersion": cfg.pilot_dispersion,
        "pilot_acceptance": outcome.pilot_acceptance,
        "sets": cfg.sets,
        "fitted_records": outcome.records,
        "error_model": {
            "model_error": match cfg.error.model_error {
                ModelError::Fixed(s) => serde_json::json!({"fixed": s}),
                ModelError::Sampled { min, max } => serde_json::json!({"log_uniform": [min, max]}),
            },
            "rounding": cfg.error.rounding,
        },
        "acceptance": report.acceptance,
        "evaluations": outcome.evaluations,
        "failed_evaluations": outcome.failures,
        "elapsed_s": elapsed_s,
        "threads": pool.current_num_threads(),
        "diagnostics": outcome.diagnostics.iter().map(|d| serde_json::json!({
            "name": d.name, "tau": finite(d.tau), "tau_reliable": d.tau_reliable,
            "ess": finite(d.ess), "split_rhat": finite(d.split_rhat),
        })).collect::<Vec<_>>(),
        "best": outcome.names.iter().zip(cfg.values_at(&outcome.best_unit).0.iter().chain([cfg.values_at(&outcome.best_unit).1].iter()))
            .map(|(n, v)| (n.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        "outside_predictive_band": report.outside,
    });
    let mut bytes = serde_json::to_vec_pretty(&json)?;
    bytes.push(b'\n');
    crate::output::write_atomic(&out.join("posterior.json"), &bytes)?;
    Ok(report)
}

fn sig4(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else {
        String::new()
    }
}

fn identifiability_csv(table: &[Identifiability]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let studies: Vec<String> = table
        .first()
        .map(|t| {
            t.study_share
                .iter()
                .map(|(s, _)| format!("share_{s}"))
                .collect()
        })
        .unwrap_or_default();
    let mut header: Vec<String> = [
        "parameter",
        "scale",
        "min",
        "max",
        "p05",
        "p50",
        "p95",
        "factor_p95_p05",
        "wider_than_2x",
        "contraction",
        "sd_marginal_unit",
        "sd_conditional_unit",
        "pinned",
    ]
    .map(String::from)
    .to_vec();
    header.extend(studies);
    header.extend(["most_correlated".into(), "correlation".into()]);
    w.write_record(&header)?;
    for t in table {
        let mut row = vec![
            t.name.clone(),
            match t.scale {
                Scale::Linear => "linear".into(),
                Scale::Log => "log".into(),
            },
            num(t.min),
            num(t.max),
            num(t.interval.p05),
            num(t.interval.p50),
            num(t.interval.p95),
            num(t.factor),
            t.wide.to_string(),
            num(t.contraction),
            num(t.sd_marginal),
            num(t.sd_conditional),
            t.pinned.into(),
        ];
        row.extend(t.study_share.iter().map(|(_, v)| num(*v)));
        match &t.most_correlated {
            Some((n, c)) => row.extend([n.clone(), num(*c)]),
            None => row.extend([String::new(), String::new()]),
        }
        w.write_record(&row)?;
    }
    Ok(w.into_inner()?)
}

fn correlations_csv(names: &[String], corr: &[Vec<f64>]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec![String::new()];
    header.extend(names.iter().cloned());
    w.write_record(&header)?;
    for (n, row) in names.iter().zip(corr) {
        let mut r = vec![n.clone()];
        r.extend(row.iter().map(|v| num(*v)));
        w.write_record(&r)?;
    }
    Ok(w.into_inner()?)
}

fn bands_csv(
    bands: &[RecordBand],
    fitted: &dyn Fn(&RecordBand) -> bool,
) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "study",
        "case",
        "quantity",
        "unit",
        "paper",
        "fitted",
        "p05",
        "p50",
        "p95",
        "predictive_p05",
        "predictive_p95",
        "paper_in_band",
        "paper_in_predictive",
        "failed_sets",
    ])?;
    let opt = |v: Option<f64>| v.map_or(String::new(), num);
    for b in bands {
        let inside = |band: &Band| {
            b.paper
                .map_or(String::new(), |p| band.contains(p).to_string())
        };
        w.write_record([
            b.study.clone(),
            b.case.clone(),
            b.quantity.clone(),
            b.unit.clone(),
            opt(b.paper),
            fitted(b).to_string(),
            num(b.band.p05),
            num(b.band.p50),
            num(b.band.p95),
            num(b.predictive.p05),
            num(b.predictive.p95),
            inside(&b.band),
            inside(&b.predictive),
            b.failed_sets.to_string(),
        ])?;
    }
    Ok(w.into_inner()?)
}

// ---------------------------------------------------------------------------------------------
// Bands for `mudpen paper`
// ---------------------------------------------------------------------------------------------

/// The shipped posterior sample (`data/posterior.csv`, written by `mudpen posterior
/// data/posterior.toml`), built in so that `mudpen paper` works from any directory. It is a
/// sample over the shipped constant set's closure and fixed constants (`data/calibrated.toml`).
pub const POSTERIOR_CSV: &str = include_str!("../data/posterior.csv");

/// Where the prediction bands of `mudpen paper` come from.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum BandSource {
    /// The shipped sample ([`POSTERIOR_CSV`]) when the shipped constants are used; no bands
    /// with another constants file (the sample's fixed constants would not be its own).
    #[default]
    Auto,
    /// A `posterior.csv` file, its sets applied over the constants in use.
    File(std::path::PathBuf),
    /// No bands.
    Off,
}

/// The 90 % band of every record (same order), over the sets of `source` applied to `pc`, or
/// `None` when there is no sample to use. `shipped_constants` says whether `pc` is the shipped
/// set (for [`BandSource::Auto`]).
pub fn paper_bands(
    pc: &PaperConstants,
    source: &BandSource,
    shipped_constants: bool,
    records: &[Record],
) -> anyhow::Result<Option<Vec<Band>>> {
    let sets = match source {
        BandSource::Off => return Ok(None),
        BandSource::Auto if !shipped_constants => return Ok(None),
        BandSource::Auto => PosteriorSets::from_csv(POSTERIOR_CSV)
            .context("the built-in posterior sample data/posterior.csv")?,
        BandSource::File(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading posterior sample {}", path.display()))?;
            PosteriorSets::from_csv(&text)
                .with_context(|| format!("posterior sample {}", path.display()))?
        }
    };
    let all = bands(pc, &sets, &ReferenceData::published(), true, 0)?;
    records
        .iter()
        .map(|r| {
            let b = all
                .iter()
                .find(|b| b.study == r.study && b.case == r.case && b.quantity == r.quantity)
                .with_context(|| format!("no band for {}:{}:{}", r.study, r.case, r.quantity))?;
            if !(b.band.p05.is_finite() && b.band.p95.is_finite()) {
                anyhow::bail!(
                    "{}:{}:{}: no posterior set simulates this case",
                    r.study,
                    r.case,
                    r.quantity
                );
            }
            Ok(b.band)
        })
        .collect::<anyhow::Result<Vec<_>>>()
        .map(Some)
}

/// The band column header of the report's records table (empty without bands).
pub fn band_header(with_bands: bool) -> &'static str {
    if with_bands {
        "<th>90 % band (p05 – p95, median)</th>"
    } else {
        ""
    }
}

/// The band cell of one record in the report's table: `p05 – p95 (p50)`, marked when the
/// paper's value lies outside (empty without bands).
pub fn band_cell(band: Option<&Band>, paper: Option<f64>) -> String {
    let Some(b) = band else {
        return String::new();
    };
    let outside = paper.is_some_and(|p| !b.contains(p));
    format!(
        "<td class=\"n{}\">{} – {} ({}){}</td>",
        if outside { " fail" } else { "" },
        sig4(b.p05),
        sig4(b.p95),
        sig4(b.p50),
        if outside { " paper outside" } else { "" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(error: &str) -> PosteriorConfig {
        let cal = CalibrationConfig::from_toml_str(
            "start = \"s.toml\"\nstudies = [\"D\"]\n[optimizer]\nmethod = \"nelder-mead\"\n\
             [[parameter]]\nkey = \"k3_n_m\"\nmin = 1000.0\nmax = 100000.0\nscale = \"log\"\n",
            PaperConstants::reference(),
        )
        .unwrap();
        let t: PosteriorToml = from_toml_str(&format!(
            "calibration = \"c.toml\"\ninit = \"i.toml\"\n[sampler]\nwalkers = 4\n\
             iterations = 20\nsets = 5\n{error}"
        ))
        .unwrap();
        t.to_config(cal, PaperConstants::reference()).unwrap()
    }

    #[test]
    fn the_cholesky_factor_rebuilds_its_matrix() {
        let a = vec![
            vec![4.0, 1.2, -0.8],
            vec![1.2, 2.0, 0.3],
            vec![-0.8, 0.3, 1.5],
        ];
        let l = cholesky_lower(&a).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let llt: f64 = (0..3).map(|k| l[i][k] * l[j][k]).sum();
                assert!((llt - a[i][j]).abs() < 1e-12, "{i} {j}: {llt}");
                if j > i {
                    assert_eq!(l[i][j], 0.0);
                }
            }
        }
        // Not positive definite: None.
        assert!(cholesky_lower(&[vec![1.0, 2.0], vec![2.0, 1.0]]).is_none());
        assert!(cholesky_lower(&[vec![f64::NAN]]).is_none());
    }

    #[test]
    fn the_likelihood_is_the_stated_error_model() {
        let cfg = config("");
        assert_eq!(cfg.dim(), 2);
        assert_eq!(cfg.coordinate_names(), ["k3_n_m", MODEL_ERROR_COLUMN]);
        // σ's unit coordinate is log-uniform over [0.005, 0.5]: its middle is 0.05.
        let (v, s) = cfg.values_at(&[0.5, 0.5]);
        assert!(
            (v[0] - 1e4).abs() < 1e-6 && (s - 0.05).abs() < 1e-12,
            "{v:?} {s}"
        );
        assert!((cfg.sigma_unit(0.05).unwrap() - 0.5).abs() < 1e-12);
        let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
        assert_eq!(post.records(), 18);
        // Hand calculation on the first two records of D (x = 0.112 m, z = 0.065 m): model
        // values 10 % high, σ = 0.05.
        let t = &post.targets;
        assert_eq!((t[0].paper, t[1].paper), (0.112, 0.065));
        assert!((t[0].round_var - 1e-6 / 12.0).abs() < 1e-20);
        let mut model: Vec<f64> = t.iter().map(|t| t.paper).collect();
        model[0] *= 1.1;
        model[1] *= 1.1;
        let expect: f64 = t
            .iter()
            .zip(&model)
            .map(|(t, m)| {
                let v = (0.05 * t.paper).powi(2) + t.round_var;
                -0.5 * ((m - t.paper).powi(2) / v + v.ln())
            })
            .sum();
        let l = post.log_likelihood(&model, 0.05);
        assert!((l - expect).abs() < 1e-9 * expect.abs());
        // Both 10 % misses: r²/v ≈ (0.1/0.05)² = 4 each, less the rounding's share.
        let exact: Vec<f64> = t.iter().map(|t| t.paper).collect();
        let d = post.log_likelihood(&exact, 0.05) - l;
        assert!(d > 3.8 && d < 4.0, "{d}");
        // Outside the prior: −∞.
        assert_eq!(post.log_posterior(&[1.2, 0.5]), f64::NEG_INFINITY);
        assert_eq!(post.log_posterior(&[0.5, -0.1]), f64::NEG_INFINITY);
        assert!(post.log_posterior(&[0.5, 0.5]).is_finite());
    }

    #[test]
    fn a_fixed_model_error_is_not_sampled() {
        let cfg = config("[error]\nmodel_error = 0.1\nrounding = false\n");
        assert_eq!(cfg.dim(), 1);
        assert_eq!(cfg.values_at(&[0.0]).1, 0.1);
        let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
        assert!(post.targets.iter().all(|t| t.round_var == 0.0));
    }

    #[test]
    fn bands_and_cells() {
        let b = Band::of(&(0..=100).map(f64::from).collect::<Vec<_>>());
        assert_eq!((b.p05, b.p50, b.p95), (5.0, 50.0, 95.0));
        assert!(b.contains(5.0) && !b.contains(95.5));
        assert!(band_cell(Some(&b), Some(96.0)).contains("fail"));
        assert!(!band_cell(Some(&b), Some(50.0)).contains("fail"));
        assert!(band_cell(None, Some(1.0)).is_empty());
        assert_eq!(band_header(false), "");
        assert_eq!(printed_unit(1225.0), 1.0);
        assert!((printed_unit(0.13) - 0.01).abs() < 1e-15);
        assert!((printed_unit(3.3) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn sets_csv_round_trips() {
        let names = vec!["k3_n_m".to_string(), "group_abc.k3_n_m".to_string()];
        let rows = vec![
            KeptSet {
                iteration: 3,
                walker: 1,
                log_posterior: -1.5,
                values: vec![20_000.0, 7000.0],
                model_error: 0.04,
            },
            KeptSet {
                iteration: 4,
                walker: 0,
                log_posterior: -1.25,
                values: vec![30_000.0, 6000.0],
                model_error: 0.06,
            },
        ];
        let text = String::from_utf8(sets_csv(&names, &rows).unwrap()).unwrap();
        let sets = PosteriorSets::from_csv(&text).unwrap();
        assert_eq!(
            sets.parameters,
            [
                ("k3_n_m".to_string(), Group::Main),
                ("k3_n_m".to_string(), Group::Abc)
            ]
        );
        assert_eq!(sets.model_error, [0.04, 0.06]);
        let pc = sets.constants(&PaperConstants::reference(), 1).unwrap();
        assert_eq!(pc.bit.k3_n_m, 30_000.0);
        assert_eq!(pc.group_abc, Some(("k3_n_m".into(), 6000.0)));
        let mut other = PaperConstants::reference();
        other.group_abc = Some(("c2_n_rad2".into(), 1.0));
        assert!(sets.constants(&other, 0).is_err());
        assert!(PosteriorSets::from_csv("iteration,walker,k4\n").is_err());
        assert!(PosteriorSets::from_csv("k3_n_m,model_error_rel\n").is_err());
        assert!(PosteriorSets::from_csv("k3_n_m,model_error_rel\nnan,0.1\n").is_err());
    }
}
