//! The calibration config as written: its serde types.

use super::RECORD_PENALTY;
use serde::Deserialize;
use serde::Serialize;

/// A calibration config file, as written (see `docs/calibration.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationToml {
    /// The start constants file (a [`PaperConstants`](crate::config::PaperConstants) file), relative to the config: the fixed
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
    /// Swarm size (particle-swarm only), ≥ 2. Default [`DEFAULT_PARTICLES`](super::DEFAULT_PARTICLES).
    pub particles: Option<usize>,
    /// Iterations of the swarm, or of each Nelder-Mead run. Default [`DEFAULT_ITERATIONS`](super::DEFAULT_ITERATIONS).
    pub iterations: Option<u64>,
    /// Nelder-Mead polish of the swarm's best (particle-swarm only); 0 = none. Default 0.
    pub polish_iterations: Option<u64>,
    /// Independent runs, ≥ 1. particle-swarm: swarms, each from its own random stream
    /// (derived from the seed and the swarm's index); the best swarm is polished.
    /// nelder-mead: runs, the first from the start constants, the rest from seeded random
    /// points inside the bounds. Default 1.
    pub restarts: Option<usize>,
    /// Initial simplex edge in unit-cube coordinates, in (0, 1]. Default
    /// [`DEFAULT_SIMPLEX_SIZE`](super::DEFAULT_SIMPLEX_SIZE).
    pub simplex_size: Option<f64>,
    /// Nelder-Mead stop: standard deviation of the simplex's costs, > 0. Default
    /// [`DEFAULT_TOLERANCE`](super::DEFAULT_TOLERANCE).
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
    /// A numeric `[bit]` key ([`NUMERIC_KEYS`](mudpen_core::params::NUMERIC_KEYS)).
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
