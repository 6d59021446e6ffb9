//! The validated calibration config ([`CalibrationConfig`]) and the reference data files.

use super::schema::CalibrationToml;
use super::schema::Group;
use super::schema::Method;
use super::schema::Objective;
use super::schema::OptimizerToml;
use super::schema::Scale;
use super::DEFAULT_ITERATIONS;
use super::DEFAULT_PARTICLES;
use super::DEFAULT_SIMPLEX_SIZE;
use super::DEFAULT_TOLERANCE;
use super::FITTABLE_STUDIES;
use crate::config::from_toml_str;
use crate::config::read_text;
use crate::config::ScenarioError;
use crate::studies::paper_cases;
use crate::studies::Case;
use crate::studies::PaperConstants;
use crate::studies::Record;
use crate::studies::ReferenceData;
use mudpen_core::error::ParamError;
use mudpen_core::params::BitKey;
use mudpen_core::params::NUMERIC_KEYS;
use std::collections::BTreeSet;
use std::path::Path;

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
    /// use mudpen_io::calibrate::{Group, Parameter, Scale};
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

/// A validated calibration config; [`calibrate`](super::calibrate) runs it.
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

pub(crate) fn invalid(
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

pub(crate) fn conflict(key_path: impl Into<String>, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Conflict {
        key_path: key_path.into(),
        message: message.into(),
    }
}

pub(crate) fn quoted(words: impl IntoIterator<Item = impl AsRef<str>>) -> String {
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

    pub(crate) fn validate_studies(&self) -> Result<Vec<String>, ScenarioError> {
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

    pub(crate) fn validate_exclude(&self) -> Result<Vec<RecordId>, ScenarioError> {
        // The case labels and quantities do not depend on the constants.
        let cases = paper_cases(&PaperConstants::reference()).expect("the reference builds");
        self.exclude
            .iter()
            .enumerate()
            .map(|(i, text)| parse_record_id(text, &cases, &format!("exclude[{i}]")))
            .collect()
    }

    pub(crate) fn validate_parameters(
        &self,
        start: &PaperConstants,
    ) -> Result<Vec<Parameter>, ScenarioError> {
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
pub(crate) fn parse_record_id(
    text: &str,
    cases: &[Case],
    path: &str,
) -> Result<RecordId, ScenarioError> {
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
