//! `mudpen calibrate`: seeded global fitting of constants to the paper's Section IV numbers.
//!
//! This module owns the calibration config schema (documented in `docs/calibration.md`), the
//! objective, the optimiser drivers and the three output files. It implements no equation of
//! the paper: every cost evaluation builds the Section IV cases with
//! [`studies::paper_cases`](crate::studies::paper_cases) and runs them with
//! [`stage_summary`], the same simulator as `mudpen run` and `mudpen paper`, so the residuals
//! it reports are exactly what `mudpen paper` reproduces with the calibrated constants.
//!
//! Layers, as in the rest of the crate:
//! - [`parse_config`] and [`CalibrationToml::to_config`] are pure: TOML text (and an already
//!   read start constant set) → a validated [`CalibrationConfig`], with errors at key paths
//!   ([`ScenarioError`]);
//! - [`calibrate`] is the pure core: config + reference data → [`CalibrationOutcome`]. It does
//!   no I/O and runs its evaluations on the current rayon pool;
//! - [`calibrate_command`] is `mudpen calibrate`: it reads the files, builds a pool of the
//!   requested size, draws the progress bar and writes `calibrated.toml`, `residuals.csv` and
//!   `calibration.json`.
//!
//! The optimisers are argmin's [`ParticleSwarm`] and [`NelderMead`], driven here step by step
//! through argmin's [`Solver`] trait (so that progress is reported per iteration without an
//! observer that would have to be `'static`). They search the unit cube: each fitted constant
//! is mapped from [0, 1] onto its bounds linearly or logarithmically ([`Scale`]).
//!
//! **Determinism.** Randomness lives only in the sequential solvers: the swarm takes
//! `Xoshiro256PlusPlus::seed_from_u64(seed)`, and the random Nelder-Mead restart points are
//! drawn from the same seed's `long_jump` stream, before any evaluation. The parallel code only
//! evaluates costs (particles and cases in parallel, results collected in order, sums taken in
//! a fixed order), so the same seed gives bit-identical constants at any thread count.
//!
//! **Robustness.** A constant set that the core rejects, a stage that fails (solver error,
//! chattering, non-finite state) and a non-finite or unusable model value each cost
//! [`RECORD_PENALTY`] per fitted record: large and finite, never a panic or a NaN.

use std::collections::BTreeSet;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Context;
use argmin::core::{
    CostFunction, IterState, PopulationState, Problem, Solver, State, TerminationStatus,
};
use argmin::solver::neldermead::NelderMead;
use argmin::solver::particleswarm::{Particle, ParticleSwarm};
use mudpen_core::error::ParamError;
use mudpen_core::params::{BitKey, NUMERIC_KEYS};
use mudpen_core::stage::stage_summary;
use mudpen_core::summary::Summary;
use mudpen_core::StageError;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::scenario::{base_dir_of, from_toml_str, load_constants_file, read_text, ScenarioError};
use crate::studies::{paper_cases, quantity, records, Case, PaperConstants, Record, ReferenceData};

/// The cost of one fitted record whose model value is missing or unusable (a rejected
/// constant set, a failed stage, a non-finite value, or a non-positive ratio under the `log`
/// objective): the squared relative error of a model 30 times off. Large, so a failure always
/// loses against any run that simulates, and finite, so that the optimisers stay well defined.
pub const RECORD_PENALTY: f64 = 1e3;

/// Weight of the squared distance outside the unit cube added to a Nelder-Mead point, which is
/// evaluated at its projection onto the bounds: it pulls the simplex back inside without
/// changing the cost on the bounds themselves.
const OUT_OF_BOUNDS_WEIGHT: f64 = 1e2;

/// Default number of particles of the swarm: enough to cover a dozen constants.
pub const DEFAULT_PARTICLES: usize = 40;
/// Default iterations of the swarm, or of each Nelder-Mead run.
pub const DEFAULT_ITERATIONS: u64 = 150;
/// Default edge of the initial Nelder-Mead simplex, in unit-cube coordinates (a tenth of each
/// search range).
pub const DEFAULT_SIMPLEX_SIZE: f64 = 0.1;
/// Default Nelder-Mead stopping tolerance: the standard deviation of the simplex's costs.
pub const DEFAULT_TOLERANCE: f64 = 1e-12;

/// The studies that may be fitted. F is withheld: it is predicted, never fitted.
pub const FITTABLE_STUDIES: [&str; 5] = ["A", "B", "C", "D", "E"];

// ---------------------------------------------------------------------------------------------
// The config schema (serde types)
// ---------------------------------------------------------------------------------------------

/// A calibration config file, as written (see `docs/calibration.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationToml {
    /// The start constants file (a [`PaperConstants`] file), relative to the config: the fixed
    /// constants and closure options; the fitted keys are overwritten.
    pub start: String,
    /// Reference records (the JSON shape of `data/paper-iv.json`), relative to the config;
    /// default: the shipped published numbers.
    pub reference: Option<String>,
    /// The studies whose records are fitted, a subset of A-E.
    pub studies: Vec<String>,
    /// Records left out of the objective, as `"STUDY:CASE:QUANTITY"`.
    #[serde(default)]
    pub exclude: Vec<String>,
    /// Seed of every random stream. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// The objective. Default `"relative"`.
    #[serde(default)]
    pub objective: Objective,
    /// `[optimizer]`: the method and its budget.
    pub optimizer: OptimizerToml,
    /// `[[parameter]]`: the fitted constants and their bounds.
    #[serde(rename = "parameter")]
    pub parameters: Vec<ParameterToml>,
}

/// The objective: a sum over the fitted records of a squared error.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// Σ ((model − paper)/paper)²: every record counts by its relative error.
    #[default]
    Relative,
    /// Σ (ln(model/paper))²: symmetric in over- and under-prediction; needs positive values.
    Log,
}

impl Objective {
    /// The config spelling.
    pub fn label(self) -> &'static str {
        match self {
            Self::Relative => "relative",
            Self::Log => "log",
        }
    }

    /// The squared error of one record, or [`RECORD_PENALTY`] if it is unusable.
    pub fn term(self, model: Option<f64>, paper: f64) -> f64 {
        let Some(m) = model.filter(|m| m.is_finite()) else {
            return RECORD_PENALTY;
        };
        let e = match self {
            Self::Relative => (m - paper) / paper,
            Self::Log if m > 0.0 && paper > 0.0 => (m / paper).ln(),
            Self::Log => return RECORD_PENALTY,
        };
        let t = e * e;
        if t.is_finite() {
            t.min(RECORD_PENALTY)
        } else {
            RECORD_PENALTY
        }
    }
}

/// The optimisation method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// argmin's particle swarm, seeded; optionally polished by Nelder-Mead.
    ParticleSwarm,
    /// argmin's Nelder-Mead from the start constants, then restarts from seeded random points.
    NelderMead,
}

impl Method {
    /// The config spelling.
    pub fn label(self) -> &'static str {
        match self {
            Self::ParticleSwarm => "particle-swarm",
            Self::NelderMead => "nelder-mead",
        }
    }
}

/// `[optimizer]`, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerToml {
    /// `"particle-swarm"` or `"nelder-mead"`. Required.
    pub method: Method,
    /// Swarm size (particle-swarm only), ≥ 2. Default [`DEFAULT_PARTICLES`].
    pub particles: Option<usize>,
    /// Iterations of the swarm, or of each Nelder-Mead run. Default [`DEFAULT_ITERATIONS`].
    pub iterations: Option<u64>,
    /// Nelder-Mead polish of the swarm's best (particle-swarm only); 0 = none. Default 0.
    pub polish_iterations: Option<u64>,
    /// Independent runs, ≥ 1. particle-swarm: swarms, each from its own random stream
    /// (derived from the seed and the swarm's index); the best swarm is polished.
    /// nelder-mead: runs, the first from the start constants, the rest from seeded random
    /// points inside the bounds. Default 1.
    pub restarts: Option<usize>,
    /// Initial simplex edge in unit-cube coordinates, in (0, 1]. Default
    /// [`DEFAULT_SIMPLEX_SIZE`].
    pub simplex_size: Option<f64>,
    /// Nelder-Mead stop: standard deviation of the simplex's costs, > 0. Default
    /// [`DEFAULT_TOLERANCE`].
    pub tolerance: Option<f64>,
}

/// How a fitted constant is searched between its bounds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// Uniform between min and max.
    #[default]
    Linear,
    /// Uniform in ln between min and max (> 0): for ranges spanning decades.
    Log,
}

/// Which constant set a fitted parameter belongs to.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Group {
    /// The main set, shared by every study.
    #[default]
    Main,
    /// The one declared A/B/C group constant (docs/model.md §8).
    Abc,
}

impl Group {
    /// The config spelling.
    pub fn label(self) -> &'static str {
        match self {
            Self::Main => "main",
            Self::Abc => "abc",
        }
    }
}

/// One `[[parameter]]`, as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterToml {
    /// A numeric `[bit]` key ([`NUMERIC_KEYS`]).
    pub key: String,
    /// Lower bound, in the key's unit.
    pub min: f64,
    /// Upper bound, in the key's unit (> min).
    pub max: f64,
    /// `"linear"` (default) or `"log"`.
    #[serde(default)]
    pub scale: Scale,
    /// `"main"` (default) or `"abc"`.
    #[serde(default)]
    pub group: Group,
}

// ---------------------------------------------------------------------------------------------
// The validated config
// ---------------------------------------------------------------------------------------------

/// A fitted constant: its key, bounds, scale and group.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// The `[bit]` key.
    pub key: String,
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
    /// Search scale.
    pub scale: Scale,
    /// Main set or the A/B/C group constant.
    pub group: Group,
}

impl Parameter {
    /// The value at unit-cube coordinate `u` (clamped to [0, 1]); always within the bounds.
    ///
    /// ```
    /// use mudpen::calibrate::{Group, Parameter, Scale};
    /// let p = Parameter {
    ///     key: "k3_n_m".into(),
    ///     min: 1e3,
    ///     max: 1e5,
    ///     scale: Scale::Log,
    ///     group: Group::Main,
    /// };
    /// assert!((p.value_at(0.5) - 1e4).abs() < 1e-8);
    /// assert_eq!(p.value_at(2.0), 1e5);
    /// assert!((p.unit_of(1e4) - 0.5).abs() < 1e-12);
    /// ```
    pub fn value_at(&self, u: f64) -> f64 {
        if u.is_nan() || u <= 0.0 {
            return self.min;
        }
        if u >= 1.0 {
            return self.max;
        }
        let v = match self.scale {
            Scale::Linear => self.min + u * (self.max - self.min),
            Scale::Log => (self.min.ln() + u * (self.max.ln() - self.min.ln())).exp(),
        };
        v.clamp(self.min, self.max)
    }

    /// The unit-cube coordinate of `value`, clamped to [0, 1].
    pub fn unit_of(&self, value: f64) -> f64 {
        let v = value.clamp(self.min, self.max);
        let u = match self.scale {
            Scale::Linear => (v - self.min) / (self.max - self.min),
            Scale::Log => (v.ln() - self.min.ln()) / (self.max.ln() - self.min.ln()),
        };
        if u.is_finite() {
            u.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// The parameter's name in reports: `k3_n_m`, or `group_abc.k3_n_m`.
    pub fn name(&self) -> String {
        match self.group {
            Group::Main => self.key.clone(),
            Group::Abc => format!("group_abc.{}", self.key),
        }
    }
}

/// The optimiser and its budget, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Optimizer {
    /// Particle swarms, then an optional Nelder-Mead polish of the best swarm's best.
    ParticleSwarm {
        /// Number of independent swarms (≥ 1).
        swarms: usize,
        /// Swarm size.
        particles: usize,
        /// Swarm iterations.
        iterations: u64,
        /// Nelder-Mead iterations from the swarm's best (0 = none).
        polish_iterations: u64,
        /// Initial simplex edge of the polish, unit-cube coordinates.
        simplex_size: f64,
        /// Polish stopping tolerance.
        tolerance: f64,
    },
    /// Nelder-Mead runs: from the start constants, then from seeded random points.
    NelderMead {
        /// Number of runs (≥ 1).
        restarts: usize,
        /// Iterations of each run.
        iterations: u64,
        /// Initial simplex edge, unit-cube coordinates.
        simplex_size: f64,
        /// Stopping tolerance.
        tolerance: f64,
    },
}

impl Optimizer {
    /// The method.
    pub fn method(&self) -> Method {
        match self {
            Self::ParticleSwarm { .. } => Method::ParticleSwarm,
            Self::NelderMead { .. } => Method::NelderMead,
        }
    }

    /// The iteration budget: the length of the progress bar.
    pub fn total_iterations(&self) -> u64 {
        match *self {
            Self::ParticleSwarm {
                swarms,
                iterations,
                polish_iterations,
                ..
            } => swarms as u64 * iterations + polish_iterations,
            Self::NelderMead {
                restarts,
                iterations,
                ..
            } => restarts as u64 * iterations,
        }
    }
}

/// One reference record addressed by study, case and quantity (`"D:F=3000N:x_final_m"`).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct RecordId {
    /// Study letter.
    pub study: String,
    /// Case label.
    pub case: String,
    /// Summary key.
    pub quantity: String,
}

impl RecordId {
    /// Whether `r` is this record.
    pub fn matches(&self, r: &Record) -> bool {
        r.study == self.study && r.case == self.case && r.quantity == self.quantity
    }
}

impl std::fmt::Display for RecordId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}:{}", self.study, self.case, self.quantity)
    }
}

/// A validated calibration config; [`calibrate`] runs it.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationConfig {
    /// The start constants: the fixed constants and closure options. The fitted keys'
    /// values here are only the first Nelder-Mead start point.
    pub start: PaperConstants,
    /// The fitted studies (a subset of A-E, in config order).
    pub studies: Vec<String>,
    /// Records left out of the objective.
    pub exclude: Vec<RecordId>,
    /// Seed of every random stream.
    pub seed: u64,
    /// The objective.
    pub objective: Objective,
    /// The optimiser and its budget.
    pub optimizer: Optimizer,
    /// The fitted constants.
    pub parameters: Vec<Parameter>,
}

/// Parses a calibration config's TOML text. Pure; errors name the key path.
pub fn parse_config(text: &str) -> Result<CalibrationToml, ScenarioError> {
    from_toml_str(text)
}

fn invalid(
    key_path: impl Into<String>,
    value: impl Into<String>,
    message: impl Into<String>,
) -> ScenarioError {
    ScenarioError::InvalidValue {
        key_path: key_path.into(),
        value: value.into(),
        message: message.into(),
    }
}

fn conflict(key_path: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Conflict {
        key_path: key_path.into(),
        message: message.into(),
    }
}

fn quoted(words: impl IntoIterator<Item = impl AsRef<str>>) -> String {
    words
        .into_iter()
        .map(|w| format!("\"{}\"", w.as_ref()))
        .collect::<Vec<_>>()
        .join(", ")
}

impl CalibrationToml {
    /// Validates the config against the already-read start constants. Pure; errors name the
    /// key path (`studies[2]`, `exclude[0]`, `parameter[1].max`, `optimizer.particles`).
    pub fn to_config(&self, start: PaperConstants) -> Result<CalibrationConfig, ScenarioError> {
        let studies = self.validate_studies()?;
        let exclude = self.validate_exclude()?;
        let optimizer = self.optimizer.to_core("optimizer")?;
        let parameters = self.validate_parameters(&start)?;
        Ok(CalibrationConfig {
            start,
            studies,
            exclude,
            seed: self.seed,
            objective: self.objective,
            optimizer,
            parameters,
        })
    }

    fn validate_studies(&self) -> Result<Vec<String>, ScenarioError> {
        if self.studies.is_empty() {
            return Err(conflict(
                "studies",
                format!(
                    "name at least one study to fit, of {}",
                    quoted(FITTABLE_STUDIES)
                ),
            ));
        }
        let mut seen = BTreeSet::new();
        for (i, s) in self.studies.iter().enumerate() {
            let path = format!("studies[{i}]");
            if s == "F" {
                return Err(invalid(
                    path,
                    "\"F\"",
                    "study F is withheld and predicted, never fitted",
                ));
            }
            if !FITTABLE_STUDIES.contains(&s.as_str()) {
                return Err(invalid(
                    path,
                    format!("\"{s}\""),
                    format!("expected one of {}", quoted(FITTABLE_STUDIES)),
                ));
            }
            if !seen.insert(s.as_str()) {
                return Err(conflict(path, format!("study \"{s}\" is named twice")));
            }
        }
        Ok(self.studies.clone())
    }

    fn validate_exclude(&self) -> Result<Vec<RecordId>, ScenarioError> {
        // The case labels and quantities do not depend on the constants.
        let cases = paper_cases(&PaperConstants::reference()).expect("the reference builds");
        self.exclude
            .iter()
            .enumerate()
            .map(|(i, text)| parse_record_id(text, &cases, &format!("exclude[{i}]")))
            .collect()
    }

    fn validate_parameters(&self, start: &PaperConstants) -> Result<Vec<Parameter>, ScenarioError> {
        if self.parameters.is_empty() {
            return Err(conflict(
                "parameter",
                "give at least one [[parameter]] to fit",
            ));
        }
        let mut seen = BTreeSet::new();
        let mut abc: Option<usize> = None;
        let mut out = Vec::new();
        for (i, p) in self.parameters.iter().enumerate() {
            let path = format!("parameter[{i}]");
            if p.key.parse::<BitKey>().is_err() {
                return Err(invalid(
                    format!("{path}.key"),
                    format!("\"{}\"", p.key),
                    format!(
                        "expected a numeric [bit] key, one of {}",
                        NUMERIC_KEYS.join(", ")
                    ),
                ));
            }
            if !p.min.is_finite() {
                return Err(ScenarioError::out_of_range(
                    format!("{path}.min"),
                    p.min,
                    "a finite lower bound",
                ));
            }
            if !(p.max.is_finite() && p.max > p.min) {
                return Err(ScenarioError::out_of_range(
                    format!("{path}.max"),
                    p.max,
                    format!("a finite upper bound > min = {}", p.min),
                ));
            }
            if p.scale == Scale::Log && p.min <= 0.0 {
                return Err(ScenarioError::out_of_range(
                    format!("{path}.min"),
                    p.min,
                    "a lower bound > 0 for scale = \"log\"",
                ));
            }
            for (bound, v) in [("min", p.min), ("max", p.max)] {
                let mut c = start.bit;
                c.set(&p.key, v).map_err(|e| {
                    ScenarioError::out_of_range(format!("{path}.{bound}"), v, e.expected)
                })?;
            }
            if !seen.insert((p.key.as_str(), p.group)) {
                return Err(conflict(
                    format!("{path}.key"),
                    format!(
                        "\"{}\" is fitted twice in group \"{}\"",
                        p.key,
                        p.group.label()
                    ),
                ));
            }
            if p.group == Group::Abc {
                if let Some(j) = abc {
                    return Err(conflict(
                        format!("{path}.group"),
                        format!(
                            "parameter[{j}] is already the A/B/C group constant: at most one \
                             constant may differ between the groups (docs/model.md §8)"
                        ),
                    ));
                }
                abc = Some(i);
                if let Some((key, _)) = &start.group_abc {
                    if key != &p.key {
                        return Err(conflict(
                            format!("{path}.key"),
                            format!(
                                "the start file declares \"{key}\" as the A/B/C group constant; \
                                 fit that key in group \"abc\", or remove [group_abc] from the \
                                 start file"
                            ),
                        ));
                    }
                }
            }
            out.push(Parameter {
                key: p.key.clone(),
                min: p.min,
                max: p.max,
                scale: p.scale,
                group: p.group,
            });
        }
        Ok(out)
    }
}

/// Parses `"STUDY:CASE:QUANTITY"` found at `path`, checking it names a case and one of its
/// reported quantities.
fn parse_record_id(text: &str, cases: &[Case], path: &str) -> Result<RecordId, ScenarioError> {
    let value = format!("\"{text}\"");
    let mut parts = text.splitn(3, ':');
    let (Some(study), Some(case), Some(q)) = (parts.next(), parts.next(), parts.next()) else {
        return Err(invalid(
            path,
            value,
            "expected \"STUDY:CASE:QUANTITY\", e.g. \"A:baseline:p1_initial_n\"",
        ));
    };
    let of_study: Vec<&Case> = cases.iter().filter(|c| c.study == study).collect();
    if of_study.is_empty() {
        return Err(invalid(path, value, format!("unknown study \"{study}\"")));
    }
    let Some(c) = of_study.iter().find(|c| c.label == case) else {
        return Err(invalid(
            path,
            value,
            format!(
                "study {study} has no case \"{case}\" (its cases: {})",
                quoted(of_study.iter().map(|c| c.label.as_str()))
            ),
        ));
    };
    if !c.quantities.contains(&q) {
        return Err(invalid(
            path,
            value,
            format!(
                "case {study}:{case} reports no \"{q}\" (it reports {})",
                quoted(c.quantities.iter())
            ),
        ));
    }
    Ok(RecordId {
        study: study.into(),
        case: case.into(),
        quantity: q.into(),
    })
}

impl OptimizerToml {
    /// Fills the defaults and checks the ranges; keys of the other method are errors.
    pub fn to_core(&self, path: &str) -> Result<Optimizer, ScenarioError> {
        let key = |k: &str| format!("{path}.{k}");
        let simplex_size = self.simplex_size.unwrap_or(DEFAULT_SIMPLEX_SIZE);
        if !(simplex_size.is_finite() && simplex_size > 0.0 && simplex_size <= 1.0) {
            return Err(ScenarioError::out_of_range(
                key("simplex_size"),
                simplex_size,
                "a simplex edge in (0, 1] (unit-cube coordinates)",
            ));
        }
        let tolerance = self.tolerance.unwrap_or(DEFAULT_TOLERANCE);
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(ScenarioError::out_of_range(
                key("tolerance"),
                tolerance,
                "a finite tolerance > 0",
            ));
        }
        let iterations = self.iterations.unwrap_or(DEFAULT_ITERATIONS);
        let only = |k: &str, method: Method| {
            conflict(key(k), format!("only for method = \"{}\"", method.label()))
        };
        match self.method {
            Method::ParticleSwarm => {
                let swarms = self.restarts.unwrap_or(1);
                if swarms < 1 {
                    return Err(ScenarioError::out_of_range(
                        key("restarts"),
                        0.0,
                        "at least 1 swarm",
                    ));
                }
                let particles = self.particles.unwrap_or(DEFAULT_PARTICLES);
                if particles < 2 {
                    return Err(ScenarioError::out_of_range(
                        key("particles"),
                        particles as f64,
                        "a swarm of >= 2 particles",
                    ));
                }
                Ok(Optimizer::ParticleSwarm {
                    swarms,
                    particles,
                    iterations,
                    polish_iterations: self.polish_iterations.unwrap_or(0),
                    simplex_size,
                    tolerance,
                })
            }
            Method::NelderMead => {
                if self.particles.is_some() {
                    return Err(only("particles", Method::ParticleSwarm));
                }
                if self.polish_iterations.is_some() {
                    return Err(only("polish_iterations", Method::ParticleSwarm));
                }
                let restarts = self.restarts.unwrap_or(1);
                if restarts < 1 {
                    return Err(ScenarioError::out_of_range(
                        key("restarts"),
                        0.0,
                        "at least 1 Nelder-Mead run",
                    ));
                }
                Ok(Optimizer::NelderMead {
                    restarts,
                    iterations,
                    simplex_size,
                    tolerance,
                })
            }
        }
    }
}

impl CalibrationConfig {
    /// Parses and validates a config's TOML text, given its already-read start constants.
    /// Pure; errors name the key path.
    pub fn from_toml_str(text: &str, start: PaperConstants) -> Result<Self, ScenarioError> {
        parse_config(text)?.to_config(start)
    }

    /// Whether a record enters the objective: its study is fitted, it has a paper value, and
    /// it is not excluded.
    pub fn is_fitted(&self, r: &Record) -> bool {
        r.paper.is_some()
            && self.studies.iter().any(|s| s == &r.study)
            && !self.exclude.iter().any(|x| x.matches(r))
    }

    /// The constant set at the given parameter values (each clamped to its bounds first).
    pub fn constants_at(&self, values: &[f64]) -> Result<PaperConstants, ParamError> {
        let mut pc = self.start.clone();
        for (p, &v) in self.parameters.iter().zip(values) {
            let v = if v.is_nan() {
                p.min
            } else {
                v.clamp(p.min, p.max)
            };
            match p.group {
                Group::Main => pc.bit.set(&p.key, v)?,
                Group::Abc => pc.group_abc = Some((p.key.clone(), v)),
            }
        }
        if let Some((key, v)) = &pc.group_abc {
            let mut c = pc.bit;
            c.set(key, *v)?;
        }
        Ok(pc)
    }

    /// The fitted parameters' values in the start constants (the first Nelder-Mead point).
    pub fn start_values(&self) -> Vec<f64> {
        self.parameters
            .iter()
            .map(|p| match (p.group, &self.start.group_abc) {
                (Group::Abc, Some((_, v))) => *v,
                _ => self.start.bit.get(&p.key).unwrap_or(p.min),
            })
            .collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Reference data files
// ---------------------------------------------------------------------------------------------

/// Reads a reference-data JSON file named at `key_path` as `file`, relative to `base_dir`.
/// Errors are [`ScenarioError::Included`] at `key_path`, nesting the JSON error with its own
/// path (`records[3].paper`) or line and column.
pub fn load_reference(
    key_path: &str,
    file: &str,
    base_dir: &Path,
) -> Result<ReferenceData, ScenarioError> {
    let path = base_dir.join(file);
    read_text(&path)
        .and_then(|text| parse_reference(&text))
        .map_err(|e| ScenarioError::Included {
            key_path: key_path.to_owned(),
            file: file.to_owned(),
            path,
            source: Box::new(e),
        })
}

/// Parses reference-data JSON text (the shape of `data/paper-iv.json`). Pure.
pub fn parse_reference(text: &str) -> Result<ReferenceData, ScenarioError> {
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if inner.is_syntax() || inner.is_eof() {
            ScenarioError::Syntax {
                line: inner.line(),
                column: inner.column(),
                message: inner.to_string(),
            }
        } else {
            let path = if path == "." { String::new() } else { path };
            conflict(path, inner.to_string())
        }
    })
}

// ---------------------------------------------------------------------------------------------
// Errors of the pure core
// ---------------------------------------------------------------------------------------------

/// Why a calibration could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrateError {
    /// The start constants cannot build the studies' cases.
    #[error("the start constants cannot build the paper's cases: {0}")]
    Start(#[source] StageError),
    /// A reference record names no case or quantity of the paper's studies.
    #[error("reference record {index} ({id}) names no case and quantity of the paper's studies")]
    UnknownRecord {
        /// Index in the reference's `records`.
        index: usize,
        /// The record.
        id: RecordId,
    },
    /// A fitted record's paper value the objective cannot use.
    #[error("reference record {id}: paper value {paper} does not suit the {objective} objective, which needs a {need} value")]
    UnusableRecord {
        /// The record.
        id: RecordId,
        /// Its paper value.
        paper: f64,
        /// The objective's label.
        objective: &'static str,
        /// What the objective needs.
        need: &'static str,
    },
    /// No reference record is left to fit.
    #[error("nothing to fit: the reference has no record of studies {} that is not excluded", .studies.join(", "))]
    NoRecords {
        /// The fitted studies.
        studies: Vec<String>,
    },
    /// The optimiser reported an error.
    #[error("optimiser error: {message}")]
    Optimizer {
        /// argmin's message.
        message: String,
    },
}

// ---------------------------------------------------------------------------------------------
// The objective
// ---------------------------------------------------------------------------------------------

/// One fitted record: which case, which quantity, the paper's value.
#[derive(Debug, Clone)]
struct Target {
    case: usize,
    quantity: &'static str,
    paper: f64,
}

/// The cost of constant sets: the fitted records, the cases they need, and a counter.
struct Objectives<'a> {
    config: &'a CalibrationConfig,
    targets: Vec<Target>,
    /// Indices (into `paper_cases`) of the cases that have fitted records, in order.
    needed: Vec<usize>,
    evaluations: AtomicU64,
}

impl<'a> Objectives<'a> {
    fn new(
        config: &'a CalibrationConfig,
        reference: &ReferenceData,
    ) -> Result<Self, CalibrateError> {
        let cases = paper_cases(&config.start).map_err(CalibrateError::Start)?;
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
                });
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
                if !config.is_fitted(&rec) {
                    continue;
                }
                let paper = rec.paper.unwrap_or(f64::NAN);
                let usable = match config.objective {
                    Objective::Relative => paper.is_finite() && paper != 0.0,
                    Objective::Log => paper.is_finite() && paper > 0.0,
                };
                if !usable {
                    return Err(CalibrateError::UnusableRecord {
                        id: RecordId {
                            study: rec.study,
                            case: rec.case,
                            quantity: rec.quantity,
                        },
                        paper,
                        objective: config.objective.label(),
                        need: match config.objective {
                            Objective::Relative => "finite non-zero",
                            Objective::Log => "finite positive",
                        },
                    });
                }
                targets.push(Target {
                    case: i,
                    quantity: q,
                    paper,
                });
            }
        }
        if targets.is_empty() {
            return Err(CalibrateError::NoRecords {
                studies: config.studies.clone(),
            });
        }
        let mut needed: Vec<usize> = targets.iter().map(|t| t.case).collect();
        needed.dedup();
        Ok(Self {
            config,
            targets,
            needed,
            evaluations: AtomicU64::new(0),
        })
    }

    fn failed(&self) -> f64 {
        RECORD_PENALTY * self.targets.len() as f64
    }

    /// The objective at parameter values (in the parameters' units). Runs the needed cases in
    /// parallel; the sum is taken in record order.
    ///
    /// The stages run without the output grid (the summary fast path, about 30 % faster with
    /// the stiff viscous rotation): the maxima then come from the accepted steps and events,
    /// refined by a parabola, and differ from the 1 ms grid's by < 1e-5 relative on the paper's
    /// cases. The reported residuals are recomputed with the start file's solver settings.
    fn cost(&self, values: &[f64]) -> f64 {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let Ok(mut pc) = self.config.constants_at(values) else {
            return self.failed();
        };
        pc.solver.output_interval_s = None;
        let Ok(cases) = paper_cases(&pc) else {
            return self.failed();
        };
        let summaries: Vec<Option<Summary>> = self
            .needed
            .par_iter()
            .map(|&i| stage_summary(&cases[i].spec).ok())
            .collect();
        let by_case = |case: usize| -> Option<&Summary> {
            let k = self.needed.iter().position(|&i| i == case)?;
            summaries[k].as_ref()
        };
        let mut total = 0.0;
        for t in &self.targets {
            let model = by_case(t.case).and_then(|s| quantity(s, t.quantity));
            total += self.config.objective.term(model, t.paper);
        }
        total
    }

    /// The objective at unit-cube coordinates.
    fn cost_at_unit(&self, u: &[f64]) -> f64 {
        let values: Vec<f64> = self
            .config
            .parameters
            .iter()
            .zip(u)
            .map(|(p, &x)| p.value_at(x))
            .collect();
        self.cost(&values)
    }
}

/// argmin's view of the objective: unit-cube coordinates → cost. Points outside the cube (only
/// Nelder-Mead makes them) are evaluated at their projection plus a distance penalty.
struct UnitCost<'a, 'b>(&'b Objectives<'a>);

impl CostFunction for UnitCost<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let outside: f64 = u
            .iter()
            .map(|&x| {
                let d = if x.is_nan() {
                    1.0
                } else {
                    x - x.clamp(0.0, 1.0)
                };
                d * d
            })
            .sum();
        Ok(self.0.cost_at_unit(u) + OUT_OF_BOUNDS_WEIGHT * outside)
    }
}

fn optimizer_error(e: argmin::core::Error) -> CalibrateError {
    CalibrateError::Optimizer {
        message: e.to_string(),
    }
}

// ---------------------------------------------------------------------------------------------
// The drivers
// ---------------------------------------------------------------------------------------------

/// Reports iterations with a running count across the optimiser's phases.
struct Progress<'a> {
    on_iter: &'a (dyn Fn(u64, f64) + Sync),
    done: u64,
    best: f64,
}

impl Progress<'_> {
    fn step(&mut self, cost: f64) {
        self.done += 1;
        self.best = self.best.min(cost);
        (self.on_iter)(self.done, self.best);
    }

    /// Skips to `done` (a run that stopped before its budget).
    fn skip_to(&mut self, done: u64) {
        if done > self.done {
            self.done = done;
            (self.on_iter)(self.done, self.best);
        }
    }
}

/// The random stream of swarm `index`: `seed_from_u64(seed)` advanced by `index` jumps of
/// 2^128 steps, so that swarms never share numbers and swarm 0 is the plain seed.
fn swarm_rng(seed: u64, index: usize) -> Xoshiro256PlusPlus {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    for _ in 0..index {
        rng.jump();
    }
    rng
}

/// One swarm: returns the best point in unit coordinates and its cost.
fn particle_swarm(
    obj: &Objectives<'_>,
    particles: usize,
    iterations: u64,
    rng: Xoshiro256PlusPlus,
    progress: &mut Progress<'_>,
) -> Result<(Vec<f64>, f64), CalibrateError> {
    let d = obj.config.parameters.len();
    let mut solver =
        ParticleSwarm::new((vec![0.0; d], vec![1.0; d]), particles).with_rng_generator(rng);
    let mut problem = Problem::new(UnitCost(obj));
    let state: PopulationState<Particle<Vec<f64>, f64>, f64> = PopulationState::new();
    let (mut state, _) = solver.init(&mut problem, state).map_err(optimizer_error)?;
    state.update();
    for _ in 0..iterations {
        let (next, _) = solver
            .next_iter(&mut problem, state)
            .map_err(optimizer_error)?;
        state = next;
        state.update();
        state.increment_iter();
        progress.step(state.get_best_cost());
    }
    let best = state
        .get_best_param()
        .map(|p| p.position.clone())
        .ok_or_else(|| CalibrateError::Optimizer {
            message: "the swarm has no best particle".into(),
        })?;
    Ok((best, state.get_best_cost()))
}

/// Nelder-Mead from `x0` (unit coordinates) for at most `iterations` iterations. When the
/// simplex collapses before the budget is spent, it is rebuilt around the best point and the
/// search goes on, until a rebuilt simplex no longer improves. Returns the best point (inside
/// the cube) and its cost.
fn nelder_mead(
    obj: &Objectives<'_>,
    x0: Vec<f64>,
    iterations: u64,
    simplex_size: f64,
    tolerance: f64,
    progress: &mut Progress<'_>,
) -> Result<(Vec<f64>, f64), CalibrateError> {
    let end = progress.done + iterations;
    let mut best: Vec<f64> = x0.iter().map(|x| x.clamp(0.0, 1.0)).collect();
    let mut best_cost = f64::INFINITY;
    let mut used = 0u64;
    while used < iterations {
        let simplex = simplex_around(&best, simplex_size);
        let mut solver = NelderMead::new(simplex)
            .with_sd_tolerance(tolerance)
            .map_err(optimizer_error)?;
        let mut problem = Problem::new(UnitCost(obj));
        let state: NmState = IterState::new();
        let (mut state, _) = solver.init(&mut problem, state).map_err(optimizer_error)?;
        state.update();
        while used < iterations {
            let status = <NelderMead<Vec<f64>, f64> as Solver<UnitCost, NmState>>::terminate(
                &mut solver,
                &state,
            );
            if let TerminationStatus::Terminated(_) = status {
                break;
            }
            let (next, _) = solver
                .next_iter(&mut problem, state)
                .map_err(optimizer_error)?;
            state = next;
            state.update();
            state.increment_iter();
            used += 1;
            progress.step(state.get_best_cost());
        }
        let run_cost = state.get_best_cost();
        let improved = run_cost < best_cost - tolerance;
        if run_cost < best_cost {
            if let Some(p) = state.get_best_param() {
                best = p.iter().map(|x| x.clamp(0.0, 1.0)).collect();
                best_cost = run_cost;
            }
        }
        if !improved {
            break;
        }
    }
    progress.skip_to(end);
    if !best_cost.is_finite() {
        best_cost = UnitCost(obj).cost(&best).map_err(optimizer_error)?;
    }
    Ok((best, best_cost))
}

/// The state of argmin's Nelder-Mead on unit-cube coordinates.
type NmState = IterState<Vec<f64>, (), (), (), (), f64>;

/// A right-angled simplex of edge `size` at `x`, each edge pointing into the unit cube.
fn simplex_around(x: &[f64], size: f64) -> Vec<Vec<f64>> {
    let mut simplex = vec![x.to_vec()];
    for i in 0..x.len() {
        let mut v = x.to_vec();
        v[i] = if x[i] + size <= 1.0 {
            x[i] + size
        } else {
            x[i] - size
        };
        simplex.push(v);
    }
    simplex
}

// ---------------------------------------------------------------------------------------------
// The result
// ---------------------------------------------------------------------------------------------

/// A fitted constant's value and where it sits in its range.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FittedParameter {
    /// The `[bit]` key.
    pub key: String,
    /// `main` or `abc`.
    pub group: Group,
    /// The fitted value.
    pub value: f64,
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
    /// Search scale.
    pub scale: Scale,
    /// Whether the value is within 0.1 % of the range (in the search scale) of a bound: a
    /// constant on its bound is not determined by the data, or wants a wider range.
    pub at_bound: bool,
}

/// What a calibration found.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationOutcome {
    /// The calibrated set: the start constants with the fitted values.
    pub constants: PaperConstants,
    /// The fitted constants, in config order.
    pub parameters: Vec<FittedParameter>,
    /// The objective at the calibrated set.
    pub cost: f64,
    /// Cost evaluations (each runs the fitted studies' cases once).
    pub evaluations: u64,
    /// Optimiser iterations counted against the budget.
    pub iterations: u64,
    /// The best cost of each independent run (swarm or Nelder-Mead run), before any polish:
    /// runs that end far apart found different basins.
    pub run_costs: Vec<f64>,
    /// Every paper-vs-model record of every study A-F at the calibrated set (F is predicted;
    /// B and F have no paper values).
    pub residuals: Vec<Record>,
    /// Whether each residual (same index) entered the objective.
    pub fitted: Vec<bool>,
    /// Root mean square of the fitted records' relative errors (model − paper)/paper.
    pub rms_rel_error: f64,
    /// The fitted record with the largest |relative error|.
    pub worst: Option<Record>,
    /// The seed used.
    pub seed: u64,
    /// The objective used.
    pub objective: Objective,
    /// The method used.
    pub method: Method,
}

impl CalibrationOutcome {
    /// One line for the terminal: cost, rms and worst relative error, evaluations.
    pub fn summary(&self) -> String {
        let worst = self.worst.as_ref().map_or(String::new(), |w| {
            format!(
                ", worst {} ({}:{}:{})",
                percent(w),
                w.study,
                w.case,
                w.quantity
            )
        });
        format!(
            "cost {:.6e}, rms relative error {:.2} %{worst}, {} evaluations",
            self.cost,
            100.0 * self.rms_rel_error,
            self.evaluations
        )
    }

    /// The fitted records with their relative errors.
    pub fn fitted_records(&self) -> impl Iterator<Item = &Record> {
        self.residuals
            .iter()
            .zip(&self.fitted)
            .filter(|(_, &f)| f)
            .map(|(r, _)| r)
    }
}

/// Runs a calibration. Pure: no I/O; the evaluations run on the current rayon pool (wrap the
/// call in `ThreadPool::install` to choose its size). `on_iter(iteration, best_cost)` is called
/// after every optimiser iteration, from the calling thread, with iterations counted from 1 up
/// to [`Optimizer::total_iterations`].
///
/// The same config gives bit-identical results at any thread count.
pub fn calibrate(
    config: &CalibrationConfig,
    reference: &ReferenceData,
    on_iter: &(dyn Fn(u64, f64) + Sync),
) -> Result<CalibrationOutcome, CalibrateError> {
    let obj = Objectives::new(config, reference)?;
    let mut progress = Progress {
        on_iter,
        done: 0,
        best: f64::INFINITY,
    };
    let start_unit: Vec<f64> = config
        .parameters
        .iter()
        .zip(config.start_values())
        .map(|(p, v)| p.unit_of(v))
        .collect();
    let mut run_costs = Vec::new();
    let (best, _) = match config.optimizer {
        Optimizer::ParticleSwarm {
            swarms,
            particles,
            iterations,
            polish_iterations,
            simplex_size,
            tolerance,
        } => {
            let mut best: Option<(Vec<f64>, f64)> = None;
            for i in 0..swarms {
                let rng = swarm_rng(config.seed, i);
                let (x, c) = particle_swarm(&obj, particles, iterations, rng, &mut progress)?;
                run_costs.push(c);
                if best.as_ref().is_none_or(|(_, b)| c < *b) {
                    best = Some((x, c));
                }
            }
            let (x, c) = best.expect("at least one swarm");
            if polish_iterations > 0 {
                let (y, d) = nelder_mead(
                    &obj,
                    x.clone(),
                    polish_iterations,
                    simplex_size,
                    tolerance,
                    &mut progress,
                )?;
                if d < c {
                    (y, d)
                } else {
                    (x, c)
                }
            } else {
                (x, c)
            }
        }
        Optimizer::NelderMead {
            restarts,
            iterations,
            simplex_size,
            tolerance,
        } => {
            // Every start point is drawn before any evaluation, from its own stream.
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(config.seed);
            rng.long_jump();
            let d = config.parameters.len();
            let mut starts = vec![start_unit.clone()];
            for _ in 1..restarts {
                starts.push((0..d).map(|_| rng.random::<f64>()).collect());
            }
            let mut best: Option<(Vec<f64>, f64)> = None;
            for x0 in starts {
                let (x, c) =
                    nelder_mead(&obj, x0, iterations, simplex_size, tolerance, &mut progress)?;
                run_costs.push(c);
                if best.as_ref().is_none_or(|(_, b)| c < *b) {
                    best = Some((x, c));
                }
            }
            best.expect("at least one run")
        }
    };
    let values: Vec<f64> = config
        .parameters
        .iter()
        .zip(&best)
        .map(|(p, &u)| p.value_at(u))
        .collect();
    let constants = config
        .constants_at(&values)
        .map_err(|e| CalibrateError::Start(StageError::Param(e)))?;
    let parameters = config
        .parameters
        .iter()
        .zip(&values)
        .zip(&best)
        .map(|((p, &value), &u)| FittedParameter {
            key: p.key.clone(),
            group: p.group,
            value,
            min: p.min,
            max: p.max,
            scale: p.scale,
            at_bound: !(1e-3..=1.0 - 1e-3).contains(&u),
        })
        .collect();
    let (residuals, fitted) = residuals_at(config, &constants, reference)?;
    // The objective at the calibrated set, from the reported records (the optimiser's own
    // value comes from the fast path without output grid, and may include the out-of-bounds
    // penalty of a point it then projected).
    let cost: f64 = residuals
        .iter()
        .zip(&fitted)
        .filter(|(_, &f)| f)
        .map(|(r, _)| config.objective.term(r.model, r.paper.unwrap_or(f64::NAN)))
        .sum();
    let errors: Vec<(f64, &Record)> = residuals
        .iter()
        .zip(&fitted)
        .filter(|(_, &f)| f)
        .filter_map(|(r, _)| r.rel_error().map(|e| (e, r)))
        .collect();
    let rms_rel_error = if errors.is_empty() {
        f64::NAN
    } else {
        (errors.iter().map(|(e, _)| e * e).sum::<f64>() / errors.len() as f64).sqrt()
    };
    let worst = errors
        .iter()
        .fold(None::<(f64, &Record)>, |acc, &(e, r)| match acc {
            Some((a, _)) if a.abs() >= e.abs() => acc,
            _ => Some((e, r)),
        })
        .map(|(_, r)| r.clone());
    Ok(CalibrationOutcome {
        constants,
        parameters,
        cost,
        evaluations: obj.evaluations.load(Ordering::Relaxed),
        iterations: progress.done,
        run_costs,
        residuals,
        fitted,
        rms_rel_error,
        worst,
        seed: config.seed,
        objective: config.objective,
        method: config.optimizer.method(),
    })
}

/// Every record of every study at `constants`, with its own solver settings (a stage that
/// fails leaves its model values empty), and whether each is fitted.
fn residuals_at(
    config: &CalibrationConfig,
    constants: &PaperConstants,
    reference: &ReferenceData,
) -> Result<(Vec<Record>, Vec<bool>), CalibrateError> {
    let cases = paper_cases(constants).map_err(CalibrateError::Start)?;
    let summaries: Vec<Option<Summary>> = cases
        .par_iter()
        .map(|c| stage_summary(&c.spec).ok())
        .collect();
    let mut out = Vec::new();
    for (case, summary) in cases.iter().zip(&summaries) {
        match summary {
            Some(s) => out.extend(records(&[(case, s)], reference)),
            None => out.extend(case.quantities.iter().map(|q| Record {
                study: case.study.into(),
                case: case.label.clone(),
                quantity: (*q).into(),
                unit: crate::studies::unit_of(q).into(),
                model: None,
                paper: reference.lookup(case.study, &case.label, q),
            })),
        }
    }
    let fitted = out.iter().map(|r| config.is_fitted(r)).collect();
    Ok((out, fitted))
}

// ---------------------------------------------------------------------------------------------
// `mudpen calibrate`: files, pool, progress
// ---------------------------------------------------------------------------------------------

/// Options of `mudpen calibrate` that are not in the config file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CalibrateOptions {
    /// Overrides the config's seed.
    pub seed: Option<u64>,
    /// Size of the rayon pool; `None` uses one thread per core. Results do not depend on it.
    pub threads: Option<usize>,
    /// Draw a progress bar on stderr (only if stderr is a terminal).
    pub progress: bool,
}

/// A config file read with everything it names: the validated config, the reference data, and
/// the config as written (for the echo in `calibration.json`).
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    /// The config as written, with the seed override applied.
    pub toml: CalibrationToml,
    /// The validated config.
    pub config: CalibrationConfig,
    /// The reference records.
    pub reference: ReferenceData,
}

/// Reads a config file and the files it names (`start`, `reference`, relative to it).
/// Errors name the key path; the caller adds the config file name.
pub fn load_config(path: &Path, seed: Option<u64>) -> Result<LoadedConfig, ScenarioError> {
    let text = read_text(path)?;
    let mut toml = parse_config(&text)?;
    if let Some(s) = seed {
        toml.seed = s;
    }
    let dir = base_dir_of(path);
    let start = load_constants_file("start", &toml.start, dir)?;
    let reference = match &toml.reference {
        Some(file) => load_reference("reference", file, dir)?,
        None => ReferenceData::published(),
    };
    let config = toml.to_config(start)?;
    Ok(LoadedConfig {
        toml,
        config,
        reference,
    })
}

/// `mudpen calibrate CONFIG --out DIR`: runs the calibration of `config` and writes
/// `calibrated.toml`, `residuals.csv` and `calibration.json` under `out` (created if needed;
/// every file written atomically).
pub fn calibrate_command(
    config: &Path,
    out: &Path,
    opts: &CalibrateOptions,
) -> anyhow::Result<CalibrationOutcome> {
    let loaded = load_config(config, opts.seed).with_context(|| config.display().to_string())?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .context("building the thread pool")?;
    let total = loaded.config.optimizer.total_iterations();
    let bar =
        crate::progress::Progress::new(opts.progress, "mudpen calibrate", "iterations", total);
    let on_iter = |i: u64, cost: f64| {
        bar.set_position(i);
        bar.set_message(format!("best cost {cost:.6e}"));
    };
    let started = Instant::now();
    let outcome = pool
        .install(|| calibrate(&loaded.config, &loaded.reference, &on_iter))
        .with_context(|| format!("calibrating with {}", config.display()))?;
    let elapsed_s = started.elapsed().as_secs_f64();
    bar.finish();

    crate::output::ensure_dir(out)?;
    let toml = calibrated_toml(&outcome, config);
    crate::output::write_atomic(&out.join("calibrated.toml"), toml.as_bytes())?;
    crate::output::write_atomic(&out.join("residuals.csv"), &residuals_csv(&outcome)?)?;
    let json = calibration_json(
        &loaded.toml,
        config,
        &outcome,
        elapsed_s,
        pool.current_num_threads(),
    );
    let mut bytes = serde_json::to_vec_pretty(&json)?;
    bytes.push(b'\n');
    crate::output::write_atomic(&out.join("calibration.json"), &bytes)?;
    Ok(outcome)
}

fn percent(r: &Record) -> String {
    r.rel_error()
        .map_or("n/a".into(), |e| format!("{:+.2} %", 100.0 * e))
}

/// `calibrated.toml`: the constants file with a comment header. Contains nothing that depends
/// on the machine or the thread count.
pub fn calibrated_toml(o: &CalibrationOutcome, config: &Path) -> String {
    let mut h = String::new();
    h.push_str(
        "# Calibrated constants, written by `mudpen calibrate`. A constants file: a scenario\n",
    );
    h.push_str(
        "# includes it with [constants] file = \"...\" (group = \"abc\" for studies A, B, C).\n",
    );
    h.push_str(&format!("# config: {}\n", config.display()));
    h.push_str(&format!(
        "# seed: {}, method: {}, objective: {}\n",
        o.seed,
        o.method.label(),
        o.objective.label()
    ));
    h.push_str(&format!(
        "# cost: {:e}, rms relative error: {:.3} %, evaluations: {}\n",
        o.cost,
        100.0 * o.rms_rel_error,
        o.evaluations
    ));
    if let Some(w) = &o.worst {
        h.push_str(&format!(
            "# worst relative error: {} ({}:{}:{}, model {} {}, paper {} {})\n",
            percent(w),
            w.study,
            w.case,
            w.quantity,
            w.model.map_or("n/a".into(), |m| format!("{m:.6}")),
            w.unit,
            w.paper.map_or("n/a".into(), |p| format!("{p}")),
            w.unit,
        ));
    }
    h.push_str("# fitted:");
    for p in &o.parameters {
        let name = match p.group {
            Group::Main => p.key.clone(),
            Group::Abc => format!("group_abc.{}", p.key),
        };
        let flag = if p.at_bound { " (on its bound)" } else { "" };
        h.push_str(&format!(
            "\n#   {name} = {:?} in [{:?}, {:?}]{flag}",
            p.value, p.min, p.max
        ));
    }
    h.push_str("\n\n");
    h.push_str(&o.constants.to_toml());
    h
}

/// `residuals.csv`: study, case, quantity, unit, paper, model, rel_error, fitted.
pub fn residuals_csv(o: &CalibrationOutcome) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "study",
        "case",
        "quantity",
        "unit",
        "paper",
        "model",
        "rel_error",
        "fitted",
    ])?;
    let num = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:?}"));
    for (r, &f) in o.residuals.iter().zip(&o.fitted) {
        w.write_record([
            r.study.as_str(),
            r.case.as_str(),
            r.quantity.as_str(),
            r.unit.as_str(),
            &num(r.paper),
            &num(r.model),
            &num(r.rel_error()),
            if f { "true" } else { "false" },
        ])?;
    }
    Ok(w.into_inner()?)
}

/// `calibration.json`: the config echo, the run's numbers and the fitted values.
pub fn calibration_json(
    toml: &CalibrationToml,
    config_file: &Path,
    o: &CalibrationOutcome,
    elapsed_s: f64,
    threads: usize,
) -> serde_json::Value {
    let worst = o.worst.as_ref().map(|w| {
        serde_json::json!({
            "study": w.study, "case": w.case, "quantity": w.quantity, "unit": w.unit,
            "paper": w.paper, "model": w.model, "rel_error": w.rel_error(),
        })
    });
    let finite = |x: f64| if x.is_finite() { Some(x) } else { None };
    serde_json::json!({
        "config_file": config_file.display().to_string(),
        "config": toml,
        "seed": o.seed,
        "method": o.method.label(),
        "objective": o.objective.label(),
        "cost": finite(o.cost),
        "evaluations": o.evaluations,
        "iterations": o.iterations,
        "run_costs": o.run_costs,
        "elapsed_s": elapsed_s,
        "threads": threads,
        "parameters": o.parameters,
        "group_abc": o
            .constants
            .group_abc
            .as_ref()
            .map(|(k, v)| serde_json::json!({ "key": k, "value": v })),
        "rms_rel_error": finite(o.rms_rel_error),
        "worst": worst,
        "fitted_records": o.fitted.iter().filter(|&&f| f).count(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const CONFIG: &str = r#"
start = "start.toml"
studies = ["D"]
seed = 3
[optimizer]
method = "nelder-mead"
iterations = 5
[[parameter]]
key = "k3_n_m"
min = 1000.0
max = 100000.0
scale = "log"
"#;

    fn config(text: &str) -> Result<CalibrationConfig, ScenarioError> {
        CalibrationConfig::from_toml_str(text, PaperConstants::reference())
    }

    #[track_caller]
    fn err_at(text: &str, path: &str) -> ScenarioError {
        let e = config(text).unwrap_err();
        assert_eq!(e.key_path(), path, "{e}");
        e
    }

    #[test]
    fn the_example_config_is_valid() {
        let c = config(CONFIG).unwrap();
        assert_eq!(c.seed, 3);
        assert_eq!(c.objective, Objective::Relative);
        assert_eq!(
            c.optimizer,
            Optimizer::NelderMead {
                restarts: 1,
                iterations: 5,
                simplex_size: DEFAULT_SIMPLEX_SIZE,
                tolerance: DEFAULT_TOLERANCE
            }
        );
        assert_eq!(c.parameters[0].scale, Scale::Log);
        assert_eq!(c.start_values(), vec![27_700.0]);
    }

    #[test]
    fn scales_map_the_unit_interval_onto_the_bounds() {
        let lin = Parameter {
            key: "n5".into(),
            min: 0.0,
            max: 2.0,
            scale: Scale::Linear,
            group: Group::Main,
        };
        assert_eq!(lin.value_at(0.25), 0.5);
        assert_eq!(lin.value_at(-1.0), 0.0);
        assert_eq!(lin.value_at(f64::NAN), 0.0);
        assert_eq!(lin.unit_of(5.0), 1.0);
        let log = Parameter {
            scale: Scale::Log,
            min: 10.0,
            max: 1000.0,
            ..lin
        };
        assert!((log.value_at(0.5) - 100.0).abs() < 1e-9);
        assert_eq!(log.value_at(1.0), 1000.0);
        for u in [0.0, 0.1, 0.5, 0.9, 1.0] {
            assert!((log.unit_of(log.value_at(u)) - u).abs() < 1e-12);
        }
    }

    #[test]
    fn objective_terms_are_finite() {
        assert!((Objective::Relative.term(Some(1.1), 1.0) - 0.01).abs() < 1e-15);
        assert!((Objective::Log.term(Some(std::f64::consts::E), 1.0) - 1.0).abs() < 1e-12);
        assert_eq!(Objective::Log.term(Some(0.0), 1.0), RECORD_PENALTY);
        assert_eq!(Objective::Relative.term(None, 1.0), RECORD_PENALTY);
        assert_eq!(
            Objective::Relative.term(Some(f64::NAN), 1.0),
            RECORD_PENALTY
        );
        assert_eq!(Objective::Relative.term(Some(1e300), 1.0), RECORD_PENALTY);
    }

    #[test]
    fn config_errors_name_the_key() {
        let e = err_at(
            &CONFIG.replace("studies = [\"D\"]", "studies = [\"D\", \"F\"]"),
            "studies[1]",
        );
        assert!(e.to_string().contains("withheld"), "{e}");
        err_at(&CONFIG.replace("[\"D\"]", "[\"G\"]"), "studies[0]");
        err_at(&CONFIG.replace("[\"D\"]", "[\"D\", \"D\"]"), "studies[1]");
        err_at(&CONFIG.replace("[\"D\"]", "[]"), "studies");
        err_at(&CONFIG.replace("seed = 3", "seed = -3"), "seed");
        err_at(&CONFIG.replace("seed = 3", "sed = 3"), "sed");
        err_at(
            &CONFIG.replace("seed = 3", "objective = \"squared\""),
            "objective",
        );
        err_at(
            &CONFIG.replace("\"nelder-mead\"", "\"simplex\""),
            "optimizer.method",
        );
        err_at(
            &CONFIG.replace("iterations = 5", "particles = 5"),
            "optimizer.particles",
        );
        err_at(
            &CONFIG.replace("iterations = 5", "restarts = 0"),
            "optimizer.restarts",
        );
        err_at(
            &CONFIG.replace("iterations = 5", "tolerance = 0"),
            "optimizer.tolerance",
        );
        err_at(
            &CONFIG.replace("iterations = 5", "simplex_size = 1.5"),
            "optimizer.simplex_size",
        );
        err_at(
            &CONFIG.replace("iterations = 5", "iterations = -5"),
            "optimizer.iterations",
        );
        err_at(
            &CONFIG.replace("\"nelder-mead\"", "\"particle-swarm\"\nparticles = 1"),
            "optimizer.particles",
        );
        err_at(
            &CONFIG.replace("\"k3_n_m\"", "\"k4_n_m\""),
            "parameter[0].key",
        );
        err_at(
            &CONFIG.replace("\"k3_n_m\"", "\"pipe_law\""),
            "parameter[0].key",
        );
        err_at(
            &CONFIG.replace("max = 100000.0", "max = 10.0"),
            "parameter[0].max",
        );
        err_at(
            &CONFIG.replace("max = 100000.0", "max = nan"),
            "parameter[0].max",
        );
        err_at(
            &CONFIG.replace("min = 1000.0", "min = 0.0"),
            "parameter[0].min",
        );
        err_at(
            &CONFIG.replace("scale = \"log\"", "scale = \"ln\""),
            "parameter[0].scale",
        );
        err_at(
            &CONFIG.replace("scale = \"log\"", "group = \"ab\""),
            "parameter[0].group",
        );
        err_at(
            &CONFIG.replace("scale = \"log\"", "sclae = \"log\""),
            "parameter[0].sclae",
        );
        err_at(
            &CONFIG.replace("[[parameter]]\nkey = \"k3_n_m\"\n", "[[parameter]]\n"),
            "parameter[0].key",
        );
        let e = err_at(
            &CONFIG
                .replace("key = \"k3_n_m\"\nmin = 1000.0", "key = \"n5\"\nmin = -1.0")
                .replace("scale = \"log\"", ""),
            "parameter[0].min",
        );
        assert!(e.to_string().contains("a value in [0, 4]"), "{e}");
        let twice = format!("{CONFIG}[[parameter]]\nkey = \"k3_n_m\"\nmin = 1.0\nmax = 2.0\n");
        err_at(&twice, "parameter[1].key");
        let two_abc = format!(
            "{CONFIG}[[parameter]]\nkey = \"k3_n_m\"\nmin = 1.0\nmax = 2.0\ngroup = \"abc\"\n\
             [[parameter]]\nkey = \"c2_n_rad2\"\nmin = 1.0\nmax = 2.0\ngroup = \"abc\"\n"
        );
        err_at(&two_abc, "parameter[2].group");
        let no_params = CONFIG.split("[[parameter]]").next().unwrap().to_string();
        err_at(&no_params, "parameter");
        err_at(&CONFIG.replace("start = \"start.toml\"\n", ""), "start");
    }

    #[test]
    fn exclusions_name_a_case_and_quantity() {
        let with = |x: &str| CONFIG.replace("seed = 3", &format!("exclude = [\"{x}\"]"));
        let c = config(&with("A:baseline:p1_initial_n")).unwrap();
        assert_eq!(c.exclude[0].to_string(), "A:baseline:p1_initial_n");
        for bad in [
            "A:baseline",
            "Z:baseline:p1_max_n",
            "D:F=3001N:x_final_m",
            "D:F=3000N:p1_max_n",
        ] {
            let e = err_at(&with(bad), "exclude[0]");
            assert_eq!(e.value(), Some(format!("\"{bad}\"").as_str()));
        }
    }

    #[test]
    fn the_group_constant_must_match_the_start_file() {
        let mut start = PaperConstants::reference();
        start.group_abc = Some(("k_ms_n".into(), 100.0));
        let text = CONFIG.replace("scale = \"log\"", "scale = \"log\"\ngroup = \"abc\"");
        let e = CalibrationConfig::from_toml_str(&text, start.clone()).unwrap_err();
        assert_eq!(e.key_path(), "parameter[0].key");
        start.group_abc = Some(("k3_n_m".into(), 9000.0));
        let c = CalibrationConfig::from_toml_str(&text, start).unwrap();
        assert_eq!(c.start_values(), vec![9000.0]);
        let pc = c.constants_at(&[5000.0]).unwrap();
        assert_eq!(pc.group_abc, Some(("k3_n_m".into(), 5000.0)));
        assert_eq!(pc.bit.k3_n_m, 27_700.0);
    }

    #[test]
    fn values_are_clamped_to_the_bounds() {
        let c = config(CONFIG).unwrap();
        assert_eq!(c.constants_at(&[-5.0]).unwrap().bit.k3_n_m, 1000.0);
        assert_eq!(c.constants_at(&[1e9]).unwrap().bit.k3_n_m, 100_000.0);
        assert_eq!(c.constants_at(&[f64::NAN]).unwrap().bit.k3_n_m, 1000.0);
    }

    #[test]
    fn a_failing_simulation_costs_a_finite_penalty() {
        let mut start = PaperConstants::reference();
        start.solver.max_events = 1; // every stage "chatters" at once
        let c = CalibrationConfig::from_toml_str(CONFIG, start).unwrap();
        let obj = Objectives::new(&c, &ReferenceData::published()).unwrap();
        assert_eq!(obj.targets.len(), 18);
        let cost = obj.cost(&[27_700.0]);
        assert!(cost.is_finite());
        assert_eq!(cost, 18.0 * RECORD_PENALTY);
    }

    #[test]
    fn reference_records_must_name_cases() {
        let c = config(CONFIG).unwrap();
        let mut reference = ReferenceData::published();
        reference.records[0].case = "nope".into();
        let e = calibrate(&c, &reference, &|_, _| {}).unwrap_err();
        assert!(
            matches!(e, CalibrateError::UnknownRecord { index: 0, .. }),
            "{e}"
        );
        let mut reference = ReferenceData::published();
        reference.records.retain(|r| r.study != "D");
        let e = calibrate(&c, &reference, &|_, _| {}).unwrap_err();
        assert!(matches!(e, CalibrateError::NoRecords { .. }), "{e}");
        let mut reference = ReferenceData::published();
        reference
            .records
            .iter_mut()
            .find(|r| r.study == "D")
            .unwrap()
            .paper = Some(0.0);
        let e = calibrate(&c, &reference, &|_, _| {}).unwrap_err();
        assert!(matches!(e, CalibrateError::UnusableRecord { .. }), "{e}");
    }

    #[test]
    fn reference_json_errors_have_paths() {
        let e = parse_reference("{\"records\": [{\"study\": \"A\"}]}").unwrap_err();
        assert_eq!(e.key_path(), "records[0]", "{e}");
        let e = parse_reference("{\"records\": [").unwrap_err();
        assert!(e.line_column().is_some(), "{e}");
        assert_eq!(
            parse_reference(crate::studies::PAPER_DATA_JSON).unwrap(),
            ReferenceData::published()
        );
    }
}
