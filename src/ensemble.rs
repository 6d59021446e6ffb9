//! `mudpen ensemble` and `mudpen merge`: Monte Carlo runs of a stage or a bore over uncertain
//! soils and constants, streamed to `samples.csv` and summarised in `summary.json`.
//!
//! This module owns the **ensemble file** (TOML, documented key by key in `docs/ensemble.md`),
//! the random draws, and the output directory:
//!
//! - an ensemble file names a base scenario (`[ensemble] base`: a run scenario for
//!   `kind = "stage"`, a wreck file for `kind = "bore"`) and the distributions of its uncertain
//!   inputs (`[[ensemble.vary]]`), addressed by key path
//!   ([`mudpen_core::ensemble::Target`]). [`load_ensemble`] validates it with errors that name
//!   the key path ([`ScenarioError`]); errors inside the base file are nested at
//!   `ensemble.base`;
//! - **sample i** draws its inputs from a xoshiro256++ stream seeded by
//!   [`mudpen_core::ensemble::sample_seed`]`(seed, i)` alone, in the declared order; the
//!   closed loop's position-fix noise comes from the same stream after a `jump()` (2¹²⁸ draws
//!   ahead), so adding a varied input does not change the noise. Normal deviates are
//!   Box-Muller, one per two uniforms (rand_distr is not a dependency; this is the only
//!   distribution code, a few lines);
//! - **truncation**: a draw outside `[min, max]` or outside the target's physical range (a
//!   negative cohesion, φ ≥ 90°) is drawn again, up to [`MAX_TRIES`] times, then clamped to
//!   `[min, max]` (`truncate = "resample"`, the default); `truncate = "clamp"` clamps at once.
//!   A sample whose inputs are still invalid (e.g. layers out of order) is kept as a row with
//!   its `error` and counted as failed;
//! - **streaming**: samples are computed in chunks of [`CHUNK_SAMPLES`] on a rayon pool of
//!   `threads` threads, and each chunk's rows are appended in index order and `fsync`ed by a
//!   writer thread while the next chunk is computed. Memory does not grow with N;
//! - **resume**: a killed run continues (`resume`) after the last complete row: the header
//!   and `ensemble.json` must match, a truncated final line is dropped;
//! - **shards**: shard K of N (1-based) computes the contiguous index block
//!   [`mudpen_core::ensemble::shard_range`]; [`merge_command`] concatenates complete shards;
//! - **summary**: `summary.json` is computed from `samples.csv` alone, in three streaming
//!   passes ([`mudpen_core::ensemble::ExactQuantiles`]), so a merged set of shards gives the
//!   same bytes as a single run.
//!
//! Every file is byte-identical at any thread count, across a resume and across shards: a
//! row depends only on (scenario, seed, index), floats use Rust's shortest round-trip
//! `Display`, and statistics are accumulated in index order.

use std::collections::BTreeMap;
use std::fmt;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use mudpen_core::bore::{validate_stage, BoreStage};
use mudpen_core::ensemble::{
    closed_loop, job_loop, open_loop, oracle, sample_seed, shard_range, ClosedLoop, ExactQuantiles,
    FixNoise, Moments, Replan, SurveyedLoop, Target, Z95,
};
use mudpen_core::learning::LearningOptions;
use mudpen_core::mwd::SurveyTool;
use mudpen_core::params::{BitConstants, NUMERIC_KEYS};
use mudpen_core::planner::{plan, WreckSpec};
use mudpen_core::soil::Layer;
use mudpen_core::stage::{stage_summary, StageSpec};
use rand::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::ser::{SerializeMap, Serializer};
use serde::{Deserialize, Serialize};

use crate::output::{ensure_dir, write_atomic};
use crate::scenario::{base_dir_of, from_toml_str, load_scenario, read_text, ScenarioError};
use crate::wreck::{load_wreck, parse_schedule, SearchToml};

/// Samples per chunk: computed in parallel, then appended and `fsync`ed together.
///
/// 1024 stage samples are about 20 ms of work on two threads, so the per-chunk `fsync` (which
/// the writer thread overlaps with the next chunk) costs little, and a kill loses at most one
/// chunk of work.
pub const CHUNK_SAMPLES: u64 = 1024;
/// Draws of one input before a truncated distribution falls back to clamping.
///
/// 64 misses in a row happen with probability < 10⁻³ unless `[min, max]` holds less than
/// about 10 % of the distribution, where clamping is the honest answer anyway.
pub const MAX_TRIES: u32 = 64;
/// The format tag of `ensemble.json` and `summary.json`.
pub const FORMAT: &str = "mudpen-ensemble/1";
/// The rows, one per sample.
pub const SAMPLES_CSV: &str = "samples.csv";
/// The statistics.
pub const SUMMARY_JSON: &str = "summary.json";
/// What was run: kind, seed, sample range, columns and a fingerprint of the scenario.
pub const MANIFEST_JSON: &str = "ensemble.json";

/// The numeric outcome columns of a stage ensemble (`summary.json` keys of the stage).
pub const STAGE_OUTCOMES: [&str; 12] = [
    "theta_final_deg",
    "s_final_m",
    "x_final_m",
    "z_final_m",
    "depth_final_m",
    "q_max_deg_s",
    "p1_max_n",
    "pipe_torque_max_n_m",
    "t_translation_stop_s",
    "t_rotation_start_s",
    "t_rotation_stop_s",
    "t_end_s",
];
/// The numeric outcome columns of one loop of a bore ensemble, after its `open_`/`closed_`
/// prefix; `success` (0 or 1) precedes them.
pub const BORE_OUTCOMES: [&str; 5] = [
    "clearance_min_m",
    "exit_error_m",
    "bore_length_m",
    "stages",
    "replans",
];

// ---------------------------------------------------------------------------------------------
// The ensemble file: serde types
// ---------------------------------------------------------------------------------------------

/// A whole ensemble file, as written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleFileToml {
    /// Optional title (default: the base scenario's).
    pub title: Option<String>,
    /// `[ensemble]`.
    pub ensemble: EnsembleToml,
}

/// `kind`: what one sample simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KindToml {
    /// One steering stage of a run scenario.
    Stage,
    /// A whole bore schedule of a wreck file.
    Bore,
}

/// `[ensemble]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleToml {
    /// `"stage"` or `"bore"`. Required.
    pub kind: KindToml,
    /// The base scenario, relative to the ensemble file: a run scenario (stage) or a wreck
    /// file (bore). Required.
    pub base: String,
    /// Bore only: the nominal schedule CSV (the format of `mudpen plan`'s `schedule.csv`),
    /// relative to the ensemble file. Default: planned on the nominal soil.
    pub schedule: Option<String>,
    /// `[[ensemble.vary]]`: the uncertain inputs, drawn in this order.
    #[serde(default)]
    pub vary: Vec<VaryToml>,
    /// Bore only: `[ensemble.closed_loop]`, the closed loop with noisy position fixes.
    pub closed_loop: Option<ClosedLoopToml>,
    /// `[ensemble.solver]`: integration tolerances for the ensemble, overriding the base's.
    pub solver: Option<EnsembleSolverToml>,
    /// Bore only: `[ensemble.robust]`, plan the nominal schedule robustly over this
    /// ensemble's own distributions (`mudpen plan --robust`), so that the open loop
    /// measures the robust plan.
    pub robust: Option<RobustToml>,
}

/// `[ensemble.robust]`: the robust nominal plan (see `crate::robust`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustToml {
    /// Scoring seabeds N, in [1, 100000]. Required.
    pub samples: i64,
    /// Seed of the scoring seabeds (salted apart from the ensemble's samples). Default 1.
    pub seed: Option<u64>,
    /// Seabeds that generate scenario candidates, in [0, 1000]. Default 6.
    pub generators: Option<i64>,
}

/// `[ensemble.solver]`: the tolerances of every simulated stage of the ensemble, key by key
/// over the base scenario's `[solver]`.
///
/// A Monte Carlo whose outcome spread is set by the soil rarely needs the base's tolerance:
/// for the paper baseline, rtol = 1e-6 moves the final deflection by about 2e-6 degrees and
/// halves the integration steps.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleSolverToml {
    /// Relative tolerance, in (0, 1).
    pub rtol: Option<f64>,
    /// Absolute tolerance, > 0.
    pub atol: Option<f64>,
}

impl EnsembleSolverToml {
    fn apply(&self, solver: &mut mudpen_core::stage::SolverOptions) -> Result<(), ScenarioError> {
        if let Some(r) = self.rtol {
            solver.rtol = r;
        }
        if let Some(a) = self.atol {
            solver.atol = a;
        }
        solver.validate("ensemble.solver")?;
        Ok(())
    }
}

/// `distribution`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DistributionToml {
    /// `mean` (default: the base value), `sd`.
    Normal,
    /// `median` (default: the base value), `sigma` (of ln x).
    Lognormal,
    /// `min`, `max`.
    Uniform,
}

/// `truncate`: what happens to a draw outside the bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TruncateToml {
    /// Draw again (up to [`MAX_TRIES`] times), then clamp. The default.
    #[default]
    Resample,
    /// Clamp to `[min, max]` at once.
    Clamp,
}

/// `[[ensemble.vary]]`: one uncertain input.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaryToml {
    /// Key path of the input: `seabed.layers[i].cohesion_pa`, `.friction_angle_deg`,
    /// `.unit_weight_n_m3`, `.top_depth_m` (i ≥ 1), or `bit.KEY`. Required.
    pub target: String,
    /// `"normal"`, `"lognormal"` or `"uniform"`. Required.
    pub distribution: DistributionToml,
    /// Normal: mean, in the target's unit; default the base value.
    pub mean: Option<f64>,
    /// Normal: standard deviation (≥ 0). Required for a normal.
    pub sd: Option<f64>,
    /// Lognormal: median (> 0); default the base value.
    pub median: Option<f64>,
    /// Lognormal: standard deviation of ln x (≥ 0). Required for a lognormal.
    pub sigma: Option<f64>,
    /// Lower bound (required for a uniform).
    pub min: Option<f64>,
    /// Upper bound (required for a uniform).
    pub max: Option<f64>,
    /// `"resample"` (default) or `"clamp"`; normal and lognormal only.
    pub truncate: Option<TruncateToml>,
}

/// `[ensemble.closed_loop]`: position fixes and re-plans.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClosedLoopToml {
    /// Standard deviation of each coordinate of a fix, m. Default 0.
    pub position_sd_m: Option<f64>,
    /// Standard deviation of the inclination of a fix, degrees. Default 0.
    pub inclination_sd_deg: Option<f64>,
    /// Standard deviation of the azimuth of a fix, degrees. Default 0.
    pub azimuth_sd_deg: Option<f64>,
    /// Re-plan after every k-th stage (steer or drill), k ≥ 1. Default: after every steer
    /// stage.
    pub replan_every_stages: Option<i64>,
    /// `[ensemble.closed_loop.search]`: planner settings of the re-plans, overriding the
    /// wreck file's `[search]` key by key.
    pub search: Option<SearchToml>,
    /// `[ensemble.closed_loop.survey_tool]`: fixes measured by a survey tool (inclination
    /// and azimuth with noise, MD from the pipe tally, positions by minimum curvature), and
    /// a re-plan after every stage. Replaces the noisy position fixes.
    pub survey_tool: Option<SurveyToolToml>,
    /// `[ensemble.closed_loop.learning]`: also run the surveyed closed loop with the
    /// seabed learnt from the stages drilled (needs `survey_tool`).
    pub learning: Option<LearningToml>,
    /// Also plan each sample knowing its true seabed: the oracle bound. Default false.
    pub oracle: Option<bool>,
    /// Surveyed loop: `"when_infeasible"` (default) checks the remainder in hand from the
    /// new estimate after every stage and calls the planner when it fails; `"every_stage"`
    /// calls the planner after every stage.
    pub replan: Option<String>,
}

/// `[ensemble.closed_loop.survey_tool]` (`mudpen_core::mwd::SurveyTool`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurveyToolToml {
    /// Standard deviation of a station's inclination, degrees. Default 0.1.
    pub inclination_sd_deg: Option<f64>,
    /// Standard deviation of a station's azimuth, degrees. Default 0.5.
    pub azimuth_sd_deg: Option<f64>,
    /// Standard deviation of a station's MD from the tally, m. Default 0.
    pub md_sd_m: Option<f64>,
    /// Largest station spacing along a drill stage, m. Default 1.
    pub station_interval_m: Option<f64>,
}

/// `[ensemble.closed_loop.learning]` (`mudpen_core::learning::LearningOptions`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearningToml {
    /// Standard deviation of ln k in the prior. Default 0.3.
    pub prior_ln_sd: Option<f64>,
    /// Standard deviation of an observed deflection, degrees. Default 0.15.
    pub deflection_sd_deg: Option<f64>,
    /// Standard deviation of an observed advance, m. Default 0.01.
    pub advance_sd_m: Option<f64>,
}

// ---------------------------------------------------------------------------------------------
// The validated ensemble
// ---------------------------------------------------------------------------------------------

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
    /// Draw again up to [`MAX_TRIES`] times, then clamp.
    Resample,
    /// Clamp at once.
    Clamp,
}

/// One validated uncertain input.
#[derive(Debug, Clone, PartialEq)]
pub struct Vary {
    /// What it sets.
    pub target: Target,
    /// Its distribution.
    pub distribution: Distribution,
    /// Bounds, in the target's unit (±∞ when not given).
    pub bounds: (f64, f64),
    /// Out-of-bounds handling.
    pub truncate: Truncation,
}

/// What one sample simulates.
// the bore variant carries the surveyed loop's settings inline (a few hundred bytes, one
// value per ensemble): boxing them would buy nothing
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Base {
    /// One steering stage (the run scenario's stage, on the fast path).
    Stage(Box<StageSpec>),
    /// A bore schedule through a wreck.
    Bore {
        /// The nominal wreck.
        wreck: Box<WreckSpec>,
        /// The nominal schedule from `ensemble.schedule` (`None`: plan it).
        schedule: Option<Vec<BoreStage>>,
        /// The closed loop, if configured.
        closed_loop: Option<ClosedLoop>,
        /// The surveyed closed loop (`[ensemble.closed_loop.survey_tool]`), which replaces
        /// `closed_loop`'s noisy fixes, with learning and the oracle bound as configured.
        job: Option<JobLoop>,
        /// `[ensemble.robust]`: (scoring seabeds, seed, generators) of a robust nominal plan.
        robust: Option<(u64, u64, u64)>,
    },
}

/// The surveyed closed loop of a bore ensemble.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JobLoop {
    /// Survey tool, learning settings and the re-plans' search.
    pub surveyed: SurveyedLoop,
    /// Also run the loop with learning.
    pub learning: bool,
    /// Also plan each sample on its true seabed.
    pub oracle: bool,
}

/// A parsed and validated ensemble file.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleScenario {
    /// Title (the ensemble file's, else the base's).
    pub title: Option<String>,
    /// The base.
    pub base: Base,
    /// The uncertain inputs, in draw order.
    pub vary: Vec<Vary>,
}

impl EnsembleScenario {
    /// The inputs of sample `index` under `seed`: the base's bit constants and layers with
    /// every `vary` input drawn, exactly as the sample's row draws them (the same stream and
    /// order), and the first input a target refused, if any.
    pub fn draw_inputs(&self, seed: u64, index: u64) -> (BitConstants, Vec<Layer>, Option<String>) {
        let mut rng = Xoshiro256PlusPlus::from_seed(sample_seed(seed, index));
        let (mut constants, mut layers) = self.base.inputs();
        let mut error = None;
        for v in &self.vary {
            let (_, e) = v.sample(&mut rng, &mut constants, &mut layers);
            if error.is_none() {
                error = e;
            }
        }
        (constants, layers, error)
    }

    /// The sampled wreck of sample `index` under `seed` (a bore ensemble): the nominal wreck
    /// with the drawn constants and seabed; `Err` with the reason for a sample whose inputs
    /// are invalid (as a row would record it).
    pub fn draw_wreck(&self, seed: u64, index: u64) -> Result<WreckSpec, String> {
        let Base::Bore { wreck, .. } = &self.base else {
            return Err("a stage ensemble has no wreck".into());
        };
        let (constants, layers, error) = self.draw_inputs(seed, index);
        if let Some(e) = error {
            return Err(e);
        }
        let mut w = (**wreck).clone();
        w.bore.constants = constants;
        w.bore.layers = layers;
        w.validate().map_err(|e| e.to_string())?;
        Ok(w)
    }
}

/// Reads and validates an ensemble file; the base and schedule files resolve relative to it.
pub fn load_ensemble(path: &Path) -> Result<EnsembleScenario, ScenarioError> {
    let text = read_text(path)?;
    parse_ensemble_in(&text, base_dir_of(path))
}

/// Parses and validates an ensemble file's text; `base_dir` resolves its file references.
/// The only I/O is reading the base scenario and the schedule.
pub fn parse_ensemble_in(text: &str, base_dir: &Path) -> Result<EnsembleScenario, ScenarioError> {
    let t: EnsembleFileToml = from_toml_str(text)?;
    let e = &t.ensemble;
    let base_path = base_dir.join(&e.base);
    let included = |source: ScenarioError| ScenarioError::Included {
        key_path: "ensemble.base".into(),
        file: e.base.clone(),
        path: base_path.clone(),
        source: Box::new(source),
    };
    let (base, base_title) = match e.kind {
        KindToml::Stage => {
            for (key, given) in [
                ("schedule", e.schedule.is_some()),
                ("closed_loop", e.closed_loop.is_some()),
                ("robust", e.robust.is_some()),
            ] {
                if given {
                    return Err(ScenarioError::Conflict {
                        key_path: format!("ensemble.{key}"),
                        message: "only a bore ensemble (kind = \"bore\") has a schedule and a \
                                  closed loop"
                            .into(),
                    });
                }
            }
            let sc = load_scenario(&base_path).map_err(included)?;
            let mut spec = sc.spec.into_inner();
            spec.solver.output_interval_s = None; // the fast path: no trajectory
            if let Some(o) = &e.solver {
                o.apply(&mut spec.solver)?;
            }
            (Base::Stage(Box::new(spec)), sc.title)
        }
        KindToml::Bore => {
            let mut w = load_wreck(&base_path).map_err(included)?;
            if let Some(o) = &e.solver {
                o.apply(&mut w.spec.bore.solver)?;
            }
            let schedule = match &e.schedule {
                None => None,
                Some(file) => Some(load_schedule_at(base_dir, file)?),
            };
            let closed_loop = match &e.closed_loop {
                None => None,
                Some(c) => Some(closed_loop_of(c, &w.spec)?),
            };
            let job = match (&e.closed_loop, &closed_loop) {
                (Some(c), Some(cl)) => job_loop_of(c, cl)?,
                _ => None,
            };
            let robust = match &e.robust {
                None => None,
                Some(r) => {
                    if e.schedule.is_some() {
                        return Err(ScenarioError::Conflict {
                            key_path: "ensemble.robust".into(),
                            message: "a robust plan replaces the planned nominal schedule: \
                                      remove ensemble.schedule or [ensemble.robust]"
                                .into(),
                        });
                    }
                    if !(1..=100_000).contains(&r.samples) {
                        return Err(ScenarioError::OutOfRange {
                            key_path: "ensemble.robust.samples".into(),
                            value: r.samples.to_string(),
                            expected: "an integer in [1, 100000]".into(),
                        });
                    }
                    let g = r.generators.unwrap_or(6);
                    if !(0..=1000).contains(&g) {
                        return Err(ScenarioError::OutOfRange {
                            key_path: "ensemble.robust.generators".into(),
                            value: g.to_string(),
                            expected: "an integer in [0, 1000]".into(),
                        });
                    }
                    Some((r.samples as u64, r.seed.unwrap_or(1), g as u64))
                }
            };
            (
                Base::Bore {
                    wreck: Box::new(w.spec),
                    schedule,
                    closed_loop,
                    job,
                    robust,
                },
                w.title,
            )
        }
    };
    let (constants, layers) = base.inputs();
    let mut vary: Vec<Vary> = Vec::with_capacity(e.vary.len());
    for (i, v) in e.vary.iter().enumerate() {
        let p = format!("ensemble.vary[{i}]");
        let item = vary_of(v, &p, &constants, &layers)?;
        if let Some(j) = vary.iter().position(|o| o.target == item.target) {
            return Err(ScenarioError::Conflict {
                key_path: format!("{p}.target"),
                message: format!(
                    "{} is already varied by ensemble.vary[{j}]",
                    item.target.key()
                ),
            });
        }
        vary.push(item);
    }
    Ok(EnsembleScenario {
        title: t.title.or(base_title),
        base,
        vary,
    })
}

fn load_schedule_at(base_dir: &Path, file: &str) -> Result<Vec<BoreStage>, ScenarioError> {
    let path = base_dir.join(file);
    let bad = |message: String| ScenarioError::InvalidValue {
        key_path: "ensemble.schedule".into(),
        value: format!("\"{file}\""),
        message,
    };
    let text = read_text(&path).map_err(|e| bad(e.to_string()))?;
    let schedule = parse_schedule(&text).map_err(|e| bad(e.to_string()))?;
    for (i, s) in schedule.iter().enumerate() {
        validate_stage(s, i).map_err(|e| bad(e.to_string()))?;
    }
    if schedule.is_empty() {
        return Err(bad("a schedule with at least one stage".into()));
    }
    Ok(schedule)
}

fn closed_loop_of(c: &ClosedLoopToml, w: &WreckSpec) -> Result<ClosedLoop, ScenarioError> {
    let p = "ensemble.closed_loop";
    let sd = |key: &str, v: Option<f64>| -> Result<f64, ScenarioError> {
        let v = v.unwrap_or(0.0);
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(ScenarioError::out_of_range(
                format!("{p}.{key}"),
                v,
                "a finite standard deviation >= 0",
            ))
        }
    };
    let noise = FixNoise {
        position_sd_m: sd("position_sd_m", c.position_sd_m)?,
        inclination_sd_rad: sd("inclination_sd_deg", c.inclination_sd_deg)?.to_radians(),
        azimuth_sd_rad: sd("azimuth_sd_deg", c.azimuth_sd_deg)?.to_radians(),
    };
    let replan = match c.replan_every_stages {
        None => Replan::AfterSteer,
        Some(k) if (1..=1000).contains(&k) => Replan::EveryStages(k as usize),
        Some(k) => {
            return Err(ScenarioError::OutOfRange {
                key_path: format!("{p}.replan_every_stages"),
                value: k.to_string(),
                expected: "an integer in [1, 1000]".into(),
            })
        }
    };
    let mut search = w.search;
    if let Some(s) = &c.search {
        let given = s.to_core(&format!("{p}.search"))?;
        if s.propulsion_levels.is_some() {
            search.propulsion_levels = given.propulsion_levels;
        }
        if s.spacing_levels.is_some() {
            search.spacing_levels = given.spacing_levels;
        }
        if s.spacing_growth.is_some() {
            search.spacing_growth = given.spacing_growth;
        }
        if s.max_drops.is_some() {
            search.max_drops = given.max_drops;
        }
        if s.clearance_step_m.is_some() {
            search.clearance_step_m = given.clearance_step_m;
        }
    }
    Ok(ClosedLoop {
        noise,
        replan,
        search,
    })
}

/// The surveyed loop of `[ensemble.closed_loop]`, if it has a `survey_tool` table.
fn job_loop_of(c: &ClosedLoopToml, cl: &ClosedLoop) -> Result<Option<JobLoop>, ScenarioError> {
    let p = "ensemble.closed_loop";
    let Some(t) = &c.survey_tool else {
        for (key, given) in [
            ("learning", c.learning.is_some()),
            ("oracle", c.oracle == Some(true)),
            ("replan", c.replan.is_some()),
        ] {
            if given {
                return Err(ScenarioError::Conflict {
                    key_path: format!("{p}.{key}"),
                    message:
                        "needs the surveyed closed loop: add [ensemble.closed_loop.survey_tool]"
                            .into(),
                });
            }
        }
        return Ok(None);
    };
    for (key, given) in [
        ("position_sd_m", c.position_sd_m.is_some()),
        ("inclination_sd_deg", c.inclination_sd_deg.is_some()),
        ("azimuth_sd_deg", c.azimuth_sd_deg.is_some()),
        ("replan_every_stages", c.replan_every_stages.is_some()),
    ] {
        if given {
            return Err(ScenarioError::Conflict {
                key_path: format!("{p}.{key}"),
                message: "the surveyed closed loop ([ensemble.closed_loop.survey_tool]) \
                          measures its own fixes and re-plans after every stage"
                    .into(),
            });
        }
    }
    let d = SurveyTool::default();
    let deg = |v: Option<f64>, default_rad: f64| v.map_or(default_rad, f64::to_radians);
    let tool = SurveyTool {
        inclination_sd_rad: deg(t.inclination_sd_deg, d.inclination_sd_rad),
        azimuth_sd_rad: deg(t.azimuth_sd_deg, d.azimuth_sd_rad),
        md_sd_m: t.md_sd_m.unwrap_or(d.md_sd_m),
        station_interval_m: t.station_interval_m.unwrap_or(d.station_interval_m),
    };
    let dl = LearningOptions::default();
    let learning = match &c.learning {
        None => dl,
        Some(l) => LearningOptions {
            prior_ln_sd: l.prior_ln_sd.unwrap_or(dl.prior_ln_sd),
            deflection_sd_rad: deg(l.deflection_sd_deg, dl.deflection_sd_rad),
            advance_sd_m: l.advance_sd_m.unwrap_or(dl.advance_sd_m),
            ..dl
        },
    };
    let replan_only_when_infeasible = match c.replan.as_deref() {
        Some("every_stage") => false,
        None | Some("when_infeasible") => true,
        Some(other) => {
            return Err(ScenarioError::InvalidValue {
                key_path: format!("{p}.replan"),
                value: format!("\"{other}\""),
                message: "expected \"every_stage\" or \"when_infeasible\"".into(),
            })
        }
    };
    let surveyed = SurveyedLoop {
        tool,
        learning,
        search: cl.search,
        replan_only_when_infeasible,
    };
    surveyed.validate(p)?;
    Ok(Some(JobLoop {
        surveyed,
        learning: c.learning.is_some(),
        oracle: c.oracle == Some(true),
    }))
}

fn target_help() -> String {
    format!(
        "expected seabed.layers[i].cohesion_pa, seabed.layers[i].friction_angle_deg, \
         seabed.layers[i].unit_weight_n_m3, seabed.layers[i].top_depth_m (i >= 1) or bit.KEY \
         with KEY one of {}",
        NUMERIC_KEYS.join(", ")
    )
}

fn vary_of(
    v: &VaryToml,
    p: &str,
    constants: &BitConstants,
    layers: &[Layer],
) -> Result<Vary, ScenarioError> {
    let target = Target::parse(&v.target).ok_or_else(|| ScenarioError::InvalidValue {
        key_path: format!("{p}.target"),
        value: format!("\"{}\"", v.target),
        message: format!("unknown target: {}", target_help()),
    })?;
    let Some(base_value) = target.value(constants, layers) else {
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
    if let Target::Layer {
        index: 0,
        property: mudpen_core::ensemble::LayerProperty::TopDepth,
    } = target
    {
        return Err(ScenarioError::InvalidValue {
            key_path: format!("{p}.target"),
            value: format!("\"{}\"", v.target),
            message: "the first layer's top is the seabed (0 m) and cannot vary".into(),
        });
    }
    let key = |k: &str| format!("{p}.{k}");
    let not_for = |k: &str, given: bool, what: &str| -> Result<(), ScenarioError> {
        if given {
            Err(ScenarioError::Conflict {
                key_path: key(k),
                message: format!("{what}: remove `{k}`"),
            })
        } else {
            Ok(())
        }
    };
    let finite = |k: &str, x: f64, expected: &str| -> Result<f64, ScenarioError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(ScenarioError::out_of_range(key(k), x, expected))
        }
    };
    // a value is admissible where the target accepts it in the base
    let admissible = |k: &str, x: f64| -> Result<(), ScenarioError> {
        let (mut c, mut l) = (*constants, layers.to_vec());
        target.apply(&mut c, &mut l, x).map_err(|e| {
            ScenarioError::out_of_range(
                key(k),
                x,
                format!("a value {} accepts: {}", target.key(), e.expected),
            )
        })
    };
    let min = v
        .min
        .map(|x| finite("min", x, "a finite bound"))
        .transpose()?;
    let max = v
        .max
        .map(|x| finite("max", x, "a finite bound"))
        .transpose()?;
    if let (Some(lo), Some(hi)) = (min, max) {
        if lo >= hi {
            return Err(ScenarioError::out_of_range(
                key("max"),
                hi,
                format!("a bound > min = {lo}"),
            ));
        }
    }
    for (k, b) in [("min", min), ("max", max)] {
        if let Some(b) = b {
            admissible(k, b)?;
        }
    }
    let within = |k: &str, x: f64| -> Result<(), ScenarioError> {
        if min.is_some_and(|lo| x < lo) || max.is_some_and(|hi| x > hi) {
            Err(ScenarioError::out_of_range(
                key(k),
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
    };
    let truncate = match v.truncate.unwrap_or_default() {
        TruncateToml::Resample => Truncation::Resample,
        TruncateToml::Clamp => Truncation::Clamp,
    };
    let distribution =
        match v.distribution {
            DistributionToml::Normal => {
                let what = "a normal distribution takes mean and sd";
                not_for("median", v.median.is_some(), what)?;
                not_for("sigma", v.sigma.is_some(), what)?;
                let sd = v.sd.ok_or_else(|| ScenarioError::MissingKey {
                    key_path: key("sd"),
                })?;
                if !(sd.is_finite() && sd >= 0.0) {
                    return Err(ScenarioError::out_of_range(
                        key("sd"),
                        sd,
                        "a finite standard deviation >= 0",
                    ));
                }
                let mean = finite("mean", v.mean.unwrap_or(base_value), "a finite mean")?;
                within(if v.mean.is_some() { "mean" } else { "target" }, mean)?;
                admissible("mean", mean)?;
                Distribution::Normal { mean, sd }
            }
            DistributionToml::Lognormal => {
                let what = "a lognormal distribution takes median and sigma";
                not_for("mean", v.mean.is_some(), what)?;
                not_for("sd", v.sd.is_some(), what)?;
                let sigma = v.sigma.ok_or_else(|| ScenarioError::MissingKey {
                    key_path: key("sigma"),
                })?;
                if !(sigma.is_finite() && sigma >= 0.0) {
                    return Err(ScenarioError::out_of_range(
                        key("sigma"),
                        sigma,
                        "a finite standard deviation of ln x >= 0",
                    ));
                }
                let median = v.median.unwrap_or(base_value);
                if !(median.is_finite() && median > 0.0) {
                    return Err(ScenarioError::out_of_range(
                    key(if v.median.is_some() { "median" } else { "target" }),
                    median,
                    "a finite median > 0 (a lognormal is positive; give `median` when the base \
                     value is 0)",
                ));
                }
                within(
                    if v.median.is_some() {
                        "median"
                    } else {
                        "target"
                    },
                    median,
                )?;
                admissible("median", median)?;
                Distribution::LogNormal { median, sigma }
            }
            DistributionToml::Uniform => {
                let what = "a uniform distribution takes min and max only";
                for (k, given) in [
                    ("mean", v.mean.is_some()),
                    ("sd", v.sd.is_some()),
                    ("median", v.median.is_some()),
                    ("sigma", v.sigma.is_some()),
                    ("truncate", v.truncate.is_some()),
                ] {
                    not_for(k, given, what)?;
                }
                let lo = min.ok_or_else(|| ScenarioError::MissingKey {
                    key_path: key("min"),
                })?;
                let hi = max.ok_or_else(|| ScenarioError::MissingKey {
                    key_path: key("max"),
                })?;
                Distribution::Uniform { min: lo, max: hi }
            }
        };
    Ok(Vary {
        target,
        distribution,
        bounds: (
            min.unwrap_or(f64::NEG_INFINITY),
            max.unwrap_or(f64::INFINITY),
        ),
        truncate,
    })
}

impl Base {
    /// The base's bit constants and layers (what the targets address).
    pub fn inputs(&self) -> (BitConstants, Vec<Layer>) {
        match self {
            Base::Stage(s) => (s.constants, s.seabed.layers.clone()),
            Base::Bore { wreck, .. } => (wreck.bore.constants, wreck.bore.layers.clone()),
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            Base::Stage(_) => "stage",
            Base::Bore { .. } => "bore",
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Sampling
// ---------------------------------------------------------------------------------------------

/// A uniform draw in [0, 1) from the top 53 bits of one output.
fn uniform(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal draw (Box-Muller, the cosine branch; two uniforms per draw).
fn standard_normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
    let u1 = 1.0 - uniform(rng); // (0, 1]
    let u2 = uniform(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

impl Distribution {
    /// One draw.
    fn draw(&self, rng: &mut Xoshiro256PlusPlus) -> f64 {
        match *self {
            Distribution::Normal { mean, sd } => mean + sd * standard_normal(rng),
            Distribution::LogNormal { median, sigma } => {
                median * (sigma * standard_normal(rng)).exp()
            }
            Distribution::Uniform { min, max } => {
                (min + (max - min) * uniform(rng)).clamp(min, max)
            }
        }
    }
}

impl Vary {
    /// Draws the input and applies it to `constants`/`layers`. Returns the value and, if the
    /// target refused it, why.
    fn sample(
        &self,
        rng: &mut Xoshiro256PlusPlus,
        constants: &mut BitConstants,
        layers: &mut [Layer],
    ) -> (f64, Option<String>) {
        let (lo, hi) = self.bounds;
        let tries = match self.truncate {
            Truncation::Resample => MAX_TRIES,
            Truncation::Clamp => 0,
        };
        for _ in 0..tries {
            let x = self.distribution.draw(rng);
            if x >= lo && x <= hi && self.target.apply(constants, layers, x).is_ok() {
                return (x, None);
            }
        }
        let x = self.distribution.draw(rng).clamp(lo, hi);
        match self.target.apply(constants, layers, x) {
            Ok(()) => (x, None),
            Err(e) => (x, Some(e.to_string())),
        }
    }
}

/// A prepared ensemble: the validated scenario with its nominal schedule planned, ready to
/// compute rows.
#[derive(Debug, Clone)]
pub struct PreparedEnsemble {
    /// The scenario.
    pub scenario: EnsembleScenario,
    /// Bore: the nominal schedule (from the file or planned); empty for a stage.
    pub schedule: Vec<BoreStage>,
    /// What `ensemble.json` records about the setup (copied into `summary.json`).
    pub context: serde_json::Value,
    layout: Layout,
    fingerprint: String,
}

impl PreparedEnsemble {
    /// Loads an ensemble file and plans the nominal schedule of a bore without one.
    pub fn load(path: &Path) -> Result<Self> {
        let sc = load_ensemble(path).with_context(|| path.display().to_string())?;
        Self::prepare(sc).with_context(|| format!("preparing {}", path.display()))
    }

    /// Plans the nominal schedule of a bore without one (on the nominal soil, with
    /// [`plan`]) and records the setup.
    pub fn prepare(scenario: EnsembleScenario) -> Result<Self> {
        let mut context = serde_json::Map::new();
        let mut schedule = Vec::new();
        if let Base::Bore {
            wreck,
            schedule: given,
            closed_loop: cl,
            job,
            robust,
        } = &scenario.base
        {
            let (source, nominal) = match given {
                Some(s) => {
                    let o = open_loop(wreck, s).context("replaying the nominal schedule")?;
                    ("schedule file", (s.clone(), o))
                }
                None => match robust {
                    None => {
                        let p = plan(wreck).context("planning on the nominal soil")?;
                        let o = open_loop(wreck, &p.report.schedule)
                            .context("replaying the nominal plan")?;
                        ("planned on the nominal soil", (p.report.schedule, o))
                    }
                    Some((n, seed, g)) => {
                        let settings = crate::robust::RobustSettings {
                            generators: *g,
                            ..crate::robust::RobustSettings::new(*n, *seed)
                        };
                        let (r, skipped) = crate::robust::plan_robust(wreck, &scenario, &settings)?;
                        context.insert(
                            "robust".into(),
                            crate::robust::robust_json(&r, &settings, skipped),
                        );
                        let s = r.chosen().0.schedule.clone();
                        let o = open_loop(wreck, &s).context("replaying the robust plan")?;
                        ("robust plan over the ensemble's distributions", (s, o))
                    }
                },
            };
            let (s, o) = nominal;
            context.insert(
                "nominal".into(),
                serde_json::json!({
                    "source": source,
                    "stages": s.len(),
                    "success": o.success,
                    "clearance_min_m": o.clearance_min_m,
                    "exit_error_m": o.exit_error_m,
                    "bore_length_m": o.bore_length_m,
                }),
            );
            context.insert(
                "constraints".into(),
                serde_json::json!({
                    "clearance_m": wreck.clearance_m,
                    "exit_tolerance_m": wreck.exit_tolerance_m,
                    "max_stages": wreck.max_stages,
                }),
            );
            if let Some(c) = cl {
                context.insert(
                    "closed_loop".into(),
                    serde_json::json!({
                        "position_sd_m": c.noise.position_sd_m,
                        "inclination_sd_deg": c.noise.inclination_sd_rad.to_degrees(),
                        "azimuth_sd_deg": c.noise.azimuth_sd_rad.to_degrees(),
                        "replan": match c.replan {
                            Replan::AfterSteer => "after every steer stage".to_owned(),
                            Replan::EveryStages(k) => format!("after every {k} stage(s)"),
                        },
                        "search": {
                            "propulsion_levels": c.search.propulsion_levels,
                            "spacing_levels": c.search.spacing_levels,
                            "spacing_growth": c.search.spacing_growth,
                            "max_drops": c.search.max_drops,
                            "clearance_step_m": c.search.clearance_step_m,
                        },
                    }),
                );
            }
            if let Some(j) = job {
                let t = &j.surveyed.tool;
                let l = &j.surveyed.learning;
                context.insert(
                    "survey_tool".into(),
                    serde_json::json!({
                        "inclination_sd_deg": t.inclination_sd_rad.to_degrees(),
                        "azimuth_sd_deg": t.azimuth_sd_rad.to_degrees(),
                        "md_sd_m": t.md_sd_m,
                        "station_interval_m": t.station_interval_m,
                        "replan": if j.surveyed.replan_only_when_infeasible {
                            "after every stage, when the remainder fails from the estimate"
                        } else {
                            "after every stage"
                        },
                        "learning": j.learning.then(|| serde_json::json!({
                            "prior_ln_sd": l.prior_ln_sd,
                            "deflection_sd_deg": l.deflection_sd_rad.to_degrees(),
                            "advance_sd_m": l.advance_sd_m,
                        })),
                        "oracle": j.oracle,
                    }),
                );
            }
            schedule = s;
        }
        let vary: Vec<serde_json::Value> = scenario
            .vary
            .iter()
            .map(|v| {
                let mut m = serde_json::Map::new();
                m.insert("target".into(), v.target.key().into());
                match v.distribution {
                    Distribution::Normal { mean, sd } => {
                        m.insert("distribution".into(), "normal".into());
                        m.insert("mean".into(), mean.into());
                        m.insert("sd".into(), sd.into());
                    }
                    Distribution::LogNormal { median, sigma } => {
                        m.insert("distribution".into(), "lognormal".into());
                        m.insert("median".into(), median.into());
                        m.insert("sigma".into(), sigma.into());
                    }
                    Distribution::Uniform { .. } => {
                        m.insert("distribution".into(), "uniform".into());
                    }
                }
                let (lo, hi) = v.bounds;
                m.insert("min".into(), lo.is_finite().then_some(lo).into());
                m.insert("max".into(), hi.is_finite().then_some(hi).into());
                m.insert(
                    "truncate".into(),
                    match v.truncate {
                        Truncation::Resample => "resample",
                        Truncation::Clamp => "clamp",
                    }
                    .into(),
                );
                serde_json::Value::Object(m)
            })
            .collect();
        context.insert("vary".into(), vary.into());
        let job = match &scenario.base {
            Base::Bore { job, .. } => *job,
            Base::Stage(_) => None,
        };
        let layout = Layout {
            kind: scenario.base.kind().to_owned(),
            inputs: scenario.vary.iter().map(|v| v.target.key()).collect(),
            closed_loop: matches!(
                scenario.base,
                Base::Bore {
                    closed_loop: Some(_),
                    ..
                }
            ),
            learning: job.is_some_and(|j| j.learning),
            oracle: job.is_some_and(|j| j.oracle),
        };
        // what a row depends on, besides (seed, index)
        let fingerprint = fnv1a(
            format!(
                "{FORMAT}\n{:?}\n{:?}\n{:?}\n{:?}",
                scenario.base,
                scenario.vary,
                schedule,
                layout.columns()
            )
            .as_bytes(),
        );
        Ok(Self {
            scenario,
            schedule,
            context: serde_json::Value::Object(context),
            layout,
            fingerprint: format!("{fingerprint:016x}"),
        })
    }

    /// The columns of `samples.csv`.
    pub fn columns(&self) -> Vec<String> {
        self.layout.columns()
    }

    /// The row of sample `index` under `seed` (without the newline). It depends on
    /// (scenario, seed, index) alone.
    pub fn row(&self, seed: u64, index: u64) -> String {
        let mut rng = Xoshiro256PlusPlus::from_seed(sample_seed(seed, index));
        let mut noise = rng.clone();
        noise.jump();
        let (mut constants, mut layers) = self.scenario.base.inputs();
        let mut row = index.to_string();
        let mut error: Option<String> = None;
        for v in &self.scenario.vary {
            let (x, e) = v.sample(&mut rng, &mut constants, &mut layers);
            push_num(&mut row, x);
            if error.is_none() {
                error = e;
            }
        }
        match &self.scenario.base {
            Base::Stage(base) => {
                let summary = if error.is_none() {
                    let spec = StageSpec {
                        constants,
                        seabed: mudpen_core::soil::Seabed {
                            layers,
                            changes: base.seabed.changes.clone(),
                        },
                        ..(**base).clone()
                    };
                    match stage_summary(&spec) {
                        Ok(s) => Some(s),
                        Err(e) => {
                            error = Some(e.to_string());
                            None
                        }
                    }
                } else {
                    None
                };
                for key in STAGE_OUTCOMES {
                    row.push(',');
                    if let Some(x) = summary
                        .as_ref()
                        .and_then(|s| crate::studies::quantity(s, key))
                    {
                        push_bare(&mut row, x);
                    }
                }
                row.push(',');
                if let Some(s) = &summary {
                    row.push_str(&s.end_reason);
                }
            }
            Base::Bore {
                wreck,
                closed_loop: cl,
                job,
                ..
            } => {
                let mut truth = (**wreck).clone();
                truth.bore.constants = constants;
                truth.bore.layers = layers;
                let mut outcomes = [None, None, None, None];
                if error.is_none() {
                    let r = open_loop(&truth, &self.schedule).and_then(|o| {
                        let mut out = [Some(o), None, None, None];
                        match (cl, job) {
                            (_, Some(j)) => {
                                // the loops with and without learning see the same noise
                                let fresh = noise.clone();
                                let mut n = fresh.clone();
                                out[1] = Some(
                                    job_loop(
                                        &truth,
                                        wreck,
                                        &self.schedule,
                                        &j.surveyed,
                                        false,
                                        &mut || standard_normal(&mut n),
                                    )?
                                    .outcome,
                                );
                                if j.learning {
                                    let mut n = fresh.clone();
                                    out[2] = Some(
                                        job_loop(
                                            &truth,
                                            wreck,
                                            &self.schedule,
                                            &j.surveyed,
                                            true,
                                            &mut || standard_normal(&mut n),
                                        )?
                                        .outcome,
                                    );
                                }
                                if j.oracle {
                                    out[3] = Some(oracle(&truth, &wreck.search)?);
                                }
                            }
                            (Some(cl), None) => {
                                out[1] = Some(closed_loop(
                                    &truth,
                                    wreck,
                                    &self.schedule,
                                    cl,
                                    &mut || standard_normal(&mut noise),
                                )?);
                            }
                            (None, None) => {}
                        }
                        Ok(out)
                    });
                    match r {
                        Ok(o) => outcomes = o,
                        Err(e) => error = Some(e.to_string()),
                    }
                }
                let mut groups = vec![&outcomes[0]];
                if cl.is_some() {
                    groups.push(&outcomes[1]);
                }
                if self.layout.learning {
                    groups.push(&outcomes[2]);
                }
                if self.layout.oracle {
                    groups.push(&outcomes[3]);
                }
                for o in groups {
                    match o {
                        Some(o) => {
                            row.push_str(if o.success { ",1" } else { ",0" });
                            row.push(',');
                            if let Some(c) = o.clearance_min_m {
                                push_bare(&mut row, c);
                            }
                            push_num(&mut row, o.exit_error_m);
                            push_num(&mut row, o.bore_length_m);
                            row.push_str(&format!(",{},{}", o.stages, o.replans));
                        }
                        None => row.push_str(",,,,,,"),
                    }
                }
            }
        }
        row.push(',');
        if let Some(e) = error {
            row.push_str(&sanitize(&e));
        }
        row
    }
}

fn push_num(row: &mut String, x: f64) {
    row.push(',');
    push_bare(row, x);
}

fn push_bare(row: &mut String, x: f64) {
    use std::fmt::Write as _;
    let _ = write!(row, "{x}");
}

/// An error message as one CSV field: no separators, quotes or line breaks.
fn sanitize(message: &str) -> String {
    let s: String = message
        .chars()
        .map(|c| match c {
            ',' => ';',
            '"' => '\'',
            '\n' | '\r' => ' ',
            c => c,
        })
        .collect();
    if s.is_empty() {
        "error".into()
    } else {
        s
    }
}

/// 64-bit FNV-1a.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

// ---------------------------------------------------------------------------------------------
// Layout and manifest
// ---------------------------------------------------------------------------------------------

/// The columns of `samples.csv`, and what each means to the summary.
#[derive(Debug, Clone, PartialEq)]
struct Layout {
    kind: String,
    inputs: Vec<String>,
    closed_loop: bool,
    /// The surveyed closed loop with learning (`learn_` columns).
    learning: bool,
    /// The oracle bound (`oracle_` columns).
    oracle: bool,
}

/// What a column contributes to the summary.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    Index,
    Input,
    /// A numeric outcome of group g (stage: 0; bore: 0 open, 1 closed).
    Outcome(usize),
    /// A 0/1 success flag of group g.
    Flag(usize),
    Label,
    Error,
}

impl Layout {
    fn loops(&self) -> Vec<&'static str> {
        if self.kind == "stage" {
            vec![]
        } else if self.closed_loop {
            let mut v = vec!["open", "closed"];
            if self.learning {
                v.push("learn");
            }
            if self.oracle {
                v.push("oracle");
            }
            v
        } else {
            vec!["open"]
        }
    }

    fn columns_with_roles(&self) -> Vec<(String, Role)> {
        let mut c = vec![("sample".to_owned(), Role::Index)];
        c.extend(self.inputs.iter().map(|k| (k.clone(), Role::Input)));
        if self.kind == "stage" {
            c.extend(
                STAGE_OUTCOMES
                    .iter()
                    .map(|k| (k.to_string(), Role::Outcome(0))),
            );
            c.push(("end_reason".into(), Role::Label));
        } else {
            for (g, prefix) in self.loops().into_iter().enumerate() {
                c.push((format!("{prefix}_success"), Role::Flag(g)));
                c.extend(
                    BORE_OUTCOMES
                        .iter()
                        .map(|k| (format!("{prefix}_{k}"), Role::Outcome(g))),
                );
            }
        }
        c.push(("error".into(), Role::Error));
        c
    }

    fn columns(&self) -> Vec<String> {
        self.columns_with_roles()
            .into_iter()
            .map(|(n, _)| n)
            .collect()
    }

    fn header(&self) -> String {
        self.columns().join(",")
    }
}

/// `ensemble.json`: what a directory holds. Equal manifests mean interchangeable rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    format: String,
    kind: String,
    title: Option<String>,
    seed: u64,
    samples: u64,
    /// [K, N] (1-based K) of a shard; `None` for a whole run or a merge.
    shard: Option<[u64; 2]>,
    first_sample: u64,
    end_sample: u64,
    fingerprint: String,
    inputs: Vec<String>,
    closed_loop: bool,
    #[serde(default, skip_serializing_if = "is_false")]
    learning: bool,
    #[serde(default, skip_serializing_if = "is_false")]
    oracle: bool,
    columns: Vec<String>,
    context: serde_json::Value,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl Manifest {
    /// `new` is this unsharded run grown to more samples, and otherwise the same. Sample i
    /// depends on (seed, i) alone, so the rows already written stay valid.
    fn grows_into(&self, new: &Manifest) -> bool {
        self.shard.is_none()
            && new.shard.is_none()
            && new.samples > self.samples
            && *new
                == Manifest {
                    samples: new.samples,
                    end_sample: new.end_sample,
                    ..self.clone()
                }
    }

    fn layout(&self) -> Layout {
        Layout {
            kind: self.kind.clone(),
            inputs: self.inputs.clone(),
            closed_loop: self.closed_loop,
            learning: self.learning,
            oracle: self.oracle,
        }
    }

    fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(MANIFEST_JSON);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let m: Self = serde_json::from_str(&text)
            .with_context(|| format!("{}: not an ensemble manifest", path.display()))?;
        if m.format != FORMAT {
            bail!(
                "{}: format {:?}, expected {FORMAT:?}",
                path.display(),
                m.format
            );
        }
        if m.columns != m.layout().columns() {
            bail!(
                "{}: the columns do not match kind and inputs",
                path.display()
            );
        }
        Ok(m)
    }

    fn bytes(&self) -> Result<Vec<u8>> {
        let mut v = serde_json::to_vec_pretty(self)?;
        v.push(b'\n');
        Ok(v)
    }
}

// ---------------------------------------------------------------------------------------------
// The command
// ---------------------------------------------------------------------------------------------

/// Options of `mudpen ensemble`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnsembleOptions {
    /// Size N of the whole ensemble (all shards), ≥ 1.
    pub samples: u64,
    /// The ensemble seed; sample i uses the stream of (seed, i).
    pub seed: u64,
    /// Worker threads (`None`: rayon's default, one per core). The rows do not depend on it.
    pub threads: Option<usize>,
    /// Continue a killed run in the output directory instead of starting afresh.
    pub resume: bool,
    /// `Some((K, N))`: compute only shard K of N, **1-based** (K in 1..=N): the contiguous
    /// block of indices [`shard_range`]`(samples, K, N)`.
    pub shard: Option<(u64, u64)>,
    /// Draw a progress bar on stderr (only when stderr is a terminal).
    pub progress: bool,
}

/// Parses `K/N` (1-based) for `--shard`.
///
/// ```
/// assert_eq!(mudpen::ensemble::parse_shard("2/4").unwrap(), (2, 4));
/// assert!(mudpen::ensemble::parse_shard("0/4").is_err());
/// ```
pub fn parse_shard(text: &str) -> Result<(u64, u64)> {
    let (k, n) = text
        .split_once('/')
        .with_context(|| format!("--shard {text:?}: expected K/N, e.g. 1/4"))?;
    let k: u64 = k
        .trim()
        .parse()
        .with_context(|| format!("--shard {text:?}: K is not an integer"))?;
    let n: u64 = n
        .trim()
        .parse()
        .with_context(|| format!("--shard {text:?}: N is not an integer"))?;
    check_shard(k, n)?;
    Ok((k, n))
}

fn check_shard(k: u64, n: u64) -> Result<()> {
    if n == 0 || k == 0 || k > n {
        bail!("--shard {k}/{n}: expected 1 <= K <= N (shards are numbered from 1)");
    }
    Ok(())
}

/// What `mudpen ensemble` or `mudpen merge` did.
#[derive(Debug, Clone)]
pub struct EnsembleReport {
    /// The output directory.
    pub out: PathBuf,
    /// `stage` or `bore`.
    pub kind: String,
    /// Size of the whole ensemble.
    pub samples: u64,
    /// The index range this directory holds.
    pub range: Range<u64>,
    /// Rows found complete on resume (`None`: not resumed).
    pub resumed_rows: Option<u64>,
    /// Rows computed by this call.
    pub computed: u64,
    /// Shards combined by `mudpen merge` (`None`: not a merge).
    pub merged_shards: Option<usize>,
    /// Rows with an error.
    pub failed: u64,
    /// Wall-clock time of the call, s.
    pub elapsed_s: f64,
    /// `summary.json`.
    pub summary: serde_json::Value,
}

impl fmt::Display for EnsembleReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (a, b) = (self.range.start, self.range.end);
        if let Some(n) = self.merged_shards {
            write!(
                f,
                "{} ensemble: samples {a}..{b} of {}, merged from {n} shards ({} failed) in \
                 {:.1} s",
                self.kind, self.samples, self.failed, self.elapsed_s
            )?;
        } else {
            write!(
                f,
                "{} ensemble: samples {a}..{b} of {} ({} computed",
                self.kind, self.samples, self.computed
            )?;
            if let Some(r) = self.resumed_rows {
                write!(f, ", {r} kept from the earlier run")?;
            }
            write!(f, ", {} failed) in {:.1} s", self.failed, self.elapsed_s)?;
        }
        let s = &self.summary;
        if self.kind == "stage" {
            if let Some(o) = s["outcomes"]["theta_final_deg"].as_object() {
                write!(
                    f,
                    "\n  theta_final_deg: mean {:.4}, sd {:.4}, p05 {:.4}, p95 {:.4}",
                    o["mean"].as_f64().unwrap_or(f64::NAN),
                    o["sd"].as_f64().unwrap_or(f64::NAN),
                    o["p05"].as_f64().unwrap_or(f64::NAN),
                    o["p95"].as_f64().unwrap_or(f64::NAN)
                )?;
            }
        } else {
            for g in ["oracle", "open_loop", "closed_loop", "closed_loop_learning"] {
                if let Some(o) = s[g].as_object() {
                    write!(
                        f,
                        "\n  {g}: success rate {:.3} (95 % CI {:.3}-{:.3}, {} of {})",
                        o["success_rate"].as_f64().unwrap_or(f64::NAN),
                        o["success_ci95"][0].as_f64().unwrap_or(f64::NAN),
                        o["success_ci95"][1].as_f64().unwrap_or(f64::NAN),
                        o["successes"],
                        o["evaluated"]
                    )?;
                }
            }
        }
        write!(f, "\nwrote {}", self.out.display())
    }
}

/// `mudpen ensemble SCENARIO --samples N --seed S [--threads T] [--shard K/N] [--resume]
/// --out DIR`: computes the samples of the (shard's) index range into `DIR/samples.csv`,
/// records the run in `DIR/ensemble.json` and writes `DIR/summary.json`.
///
/// The scenario is validated and a bore's nominal schedule planned before anything is
/// written. Without `resume` the directory's previous ensemble files are replaced.
pub fn ensemble_command(
    scenario: &Path,
    out: &Path,
    opts: &EnsembleOptions,
) -> Result<EnsembleReport> {
    let t0 = Instant::now();
    if opts.samples == 0 {
        bail!("--samples 0: expected at least one sample");
    }
    if opts.threads == Some(0) {
        bail!("--threads 0: expected at least one thread");
    }
    if let Some((k, n)) = opts.shard {
        check_shard(k, n)?;
    }
    let prepared = PreparedEnsemble::load(scenario)?;
    let range = match opts.shard {
        Some((k, n)) => shard_range(opts.samples, k, n),
        None => 0..opts.samples,
    };
    let manifest = Manifest {
        format: FORMAT.into(),
        kind: prepared.layout.kind.clone(),
        title: prepared.scenario.title.clone(),
        seed: opts.seed,
        samples: opts.samples,
        shard: opts.shard.map(|(k, n)| [k, n]),
        first_sample: range.start,
        end_sample: range.end,
        fingerprint: prepared.fingerprint.clone(),
        inputs: prepared.layout.inputs.clone(),
        closed_loop: prepared.layout.closed_loop,
        learning: prepared.layout.learning,
        oracle: prepared.layout.oracle,
        columns: prepared.columns(),
        context: prepared.context.clone(),
    };
    ensure_dir(out)?;
    let csv_path = out.join(SAMPLES_CSV);
    let header = prepared.layout.header();
    let (file, next, resumed_rows) = if opts.resume && csv_path.exists() {
        let old = Manifest::read(out).context("resuming")?;
        let grows = old.grows_into(&manifest);
        if old != manifest && !grows {
            bail!(
                "resuming {}: it holds a different ensemble ({}): run without --resume to \
                 start afresh, or choose another --out",
                out.display(),
                manifest_difference(&old, &manifest)
            );
        }
        let (file, next) = open_for_resume(&csv_path, &header, &range)?;
        if grows {
            // the rows check out: record the larger run before computing its new rows
            write_atomic(&out.join(MANIFEST_JSON), &manifest.bytes()?)?;
        }
        (file, next, Some(next - range.start))
    } else {
        remove_if_exists(&out.join(SUMMARY_JSON))?;
        write_atomic(&out.join(MANIFEST_JSON), &manifest.bytes()?)?;
        let mut file =
            File::create(&csv_path).with_context(|| format!("creating {}", csv_path.display()))?;
        file.write_all(format!("{header}\n").as_bytes())
            .and_then(|_| file.sync_all())
            .with_context(|| format!("writing {}", csv_path.display()))?;
        (file, range.start, None)
    };
    remove_if_exists(&out.join(SUMMARY_JSON))?;
    let computed = range.end - next;
    let bar = progress_bar(opts.progress, range.end - range.start, next - range.start);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .context("starting the worker threads")?;
    compute_rows(&prepared, opts.seed, next..range.end, &pool, file, &bar)
        .with_context(|| format!("writing {}", csv_path.display()))?;
    bar.finish();
    let (summary, failed) = pool.install(|| summarise(out))?;
    Ok(EnsembleReport {
        out: out.to_path_buf(),
        kind: manifest.kind,
        samples: opts.samples,
        range,
        resumed_rows,
        computed,
        merged_shards: None,
        failed,
        elapsed_s: t0.elapsed().as_secs_f64(),
        summary,
    })
}

fn manifest_difference(old: &Manifest, new: &Manifest) -> String {
    let mut d = Vec::new();
    if old.seed != new.seed {
        d.push(format!("seed {} there, {} now", old.seed, new.seed));
    }
    if old.samples != new.samples {
        let why = if new.samples < old.samples {
            " (a run can grow on resume, not shrink)"
        } else if old.shard.is_some() || new.shard.is_some() {
            " (a shard cannot grow: its block depends on --samples)"
        } else {
            ""
        };
        d.push(format!(
            "samples {} there, {} now{why}",
            old.samples, new.samples
        ));
    }
    if old.shard != new.shard {
        let shard = |s: Option<[u64; 2]>| s.map_or("none".to_string(), |[k, n]| format!("{k}/{n}"));
        d.push(format!(
            "shard {} there, {} now",
            shard(old.shard),
            shard(new.shard)
        ));
    }
    if old.fingerprint != new.fingerprint || old.columns != new.columns {
        d.push("the scenario differs".into());
    }
    if d.is_empty() {
        d.push("the recorded setup differs".into());
    }
    d.join("; ")
}

fn remove_if_exists(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e).with_context(|| format!("removing {}", path.display())),
    }
}

fn progress_bar(enabled: bool, len: u64, pos: u64) -> crate::progress::Progress {
    let bar = crate::progress::Progress::new(enabled, "mudpen ensemble", "samples", len);
    bar.set_position(pos);
    bar
}

/// Checks an interrupted `samples.csv` and opens it for appending after its last complete
/// row, dropping a truncated final line. Returns the file and the next sample index.
fn open_for_resume(path: &Path, header: &str, range: &Range<u64>) -> Result<(File, u64)> {
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .with_context(|| format!("opening {}", path.display()))?;
    let ncols = header.split(',').count();
    let mut reader = BufReader::new(&mut file);
    let mut line = Vec::new();
    let mut kept: u64 = 0; // bytes of complete lines
    let mut next = range.start;
    let mut lineno = 0u64;
    loop {
        line.clear();
        let n = reader
            .read_until(b'\n', &mut line)
            .with_context(|| format!("reading {}", path.display()))?;
        if n == 0 || line.last() != Some(&b'\n') {
            break; // end, or a truncated final line to drop
        }
        lineno += 1;
        let text = std::str::from_utf8(&line[..n - 1])
            .with_context(|| format!("{} line {lineno}: not UTF-8", path.display()))?;
        if lineno == 1 {
            if text != header {
                bail!(
                    "{} line 1: the header does not match this ensemble's columns: cannot \
                     resume (expected {header:?})",
                    path.display()
                );
            }
        } else {
            let fields = text.split(',').count();
            let index = text.split(',').next().and_then(|s| s.parse::<u64>().ok());
            if fields != ncols || index != Some(next) || next >= range.end {
                bail!(
                    "{} line {lineno}: expected the complete row of sample {next}: cannot resume",
                    path.display()
                );
            }
            next += 1;
        }
        kept += n as u64;
    }
    drop(reader);
    if lineno == 0 {
        // not even a complete header: start the file again
        file.set_len(0)?;
        file.seek(SeekFrom::Start(0))?;
        file.write_all(format!("{header}\n").as_bytes())?;
    } else {
        file.set_len(kept)?;
        file.seek(SeekFrom::Start(kept))?;
    }
    file.sync_all()?;
    Ok((file, next))
}

/// Computes the rows of `range` in chunks on `pool` and appends them in order;
/// a writer thread writes and `fsync`s each chunk while the next one is computed.
fn compute_rows(
    prepared: &PreparedEnsemble,
    seed: u64,
    range: Range<u64>,
    pool: &rayon::ThreadPool,
    mut file: File,
    bar: &crate::progress::Progress,
) -> Result<()> {
    if range.is_empty() {
        return Ok(());
    }
    std::thread::scope(|s| -> Result<()> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<u8>>(1);
        let writer = s.spawn(move || -> Result<()> {
            for buf in rx {
                file.write_all(&buf)?;
                file.sync_data()?;
            }
            Ok(())
        });
        let mut i = range.start;
        while i < range.end {
            let j = range.end.min(i + CHUNK_SAMPLES);
            let rows: Vec<String> = pool.install(|| {
                (i..j)
                    .into_par_iter()
                    .map(|k| prepared.row(seed, k))
                    .collect()
            });
            let mut buf = Vec::with_capacity(rows.iter().map(|r| r.len() + 1).sum());
            for r in rows {
                buf.extend_from_slice(r.as_bytes());
                buf.push(b'\n');
            }
            if tx.send(buf).is_err() {
                break; // the writer failed: its error is reported below
            }
            bar.inc(j - i);
            i = j;
        }
        drop(tx);
        writer
            .join()
            .map_err(|_| anyhow::anyhow!("the writer thread panicked"))?
    })
}

// ---------------------------------------------------------------------------------------------
// The summary: three streaming passes over samples.csv
// ---------------------------------------------------------------------------------------------

/// Statistics of one column.
#[derive(Debug, Clone, Serialize)]
struct Stats {
    count: u64,
    mean: Option<f64>,
    sd: Option<f64>,
    min: Option<f64>,
    max: Option<f64>,
    p05: Option<f64>,
    p25: Option<f64>,
    p50: Option<f64>,
    p75: Option<f64>,
    p95: Option<f64>,
}

/// An ordered map for JSON (keys in column order).
#[derive(Debug, Clone)]
struct Ordered<V>(Vec<(String, V)>);

impl<V: Serialize> Serialize for Ordered<V> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

#[derive(Debug, Clone, Serialize)]
struct LoopJson {
    evaluated: u64,
    successes: u64,
    success_rate: Option<f64>,
    success_ci95: [f64; 2],
    outcomes: Ordered<Stats>,
}

#[derive(Debug, Clone, Serialize)]
struct Failure {
    sample: u64,
    error: String,
}

#[derive(Debug, Clone, Serialize)]
struct SummaryJson {
    format: &'static str,
    kind: String,
    title: Option<String>,
    seed: u64,
    samples: u64,
    evaluated: u64,
    failed: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    first_failure: Option<Failure>,
    quantiles: &'static str,
    inputs: Ordered<Stats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    outcomes: Option<Ordered<Stats>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    end_reason: Option<BTreeMap<String, u64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    open_loop: Option<LoopJson>,
    #[serde(skip_serializing_if = "Option::is_none")]
    closed_loop: Option<LoopJson>,
    /// The surveyed closed loop with learning.
    #[serde(skip_serializing_if = "Option::is_none")]
    closed_loop_learning: Option<LoopJson>,
    /// The oracle bound: plans on the true seabed.
    #[serde(skip_serializing_if = "Option::is_none")]
    oracle: Option<LoopJson>,
    context: serde_json::Value,
}

const QUANTILE_NOTE: &str = "exact type-7 order statistics (h = (n-1)p, linear between \
    neighbours), found by a 4096-bin histogram over [min, max] and a pass that keeps only the \
    bins holding the needed ranks; a bin with more than 2^20 values is interpolated, within \
    (max-min)/4096";

/// Bytes per block of the summary passes (each block is read and parsed by one worker).
const BLOCK_BYTES: u64 = 4 << 20;

/// The data rows of a `samples.csv`, cut into line-aligned blocks of about [`BLOCK_BYTES`].
///
/// The cuts depend only on the file's bytes, and partial results are merged in block order,
/// so a pass gives the same bits at any thread count, and the same for a merged directory as
/// for a single run (their files are identical).
struct RowBlocks {
    path: PathBuf,
    ranges: Vec<Range<u64>>,
    ncols: usize,
    first_sample: u64,
}

impl RowBlocks {
    /// Checks the header and that the file ends with a complete row, and cuts the blocks.
    fn open(path: &Path, header: &str, first_sample: u64, block_bytes: u64) -> Result<Self> {
        let mut file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
        let len = file.metadata()?.len();
        let mut line = Vec::new();
        BufReader::new(&mut file).read_until(b'\n', &mut line)?;
        if line.last() != Some(&b'\n') || &line[..line.len() - 1] != header.as_bytes() {
            bail!(
                "{} line 1: the header does not match the manifest",
                path.display()
            );
        }
        let start = line.len() as u64;
        if len > start {
            let mut last = [0u8];
            file.seek(SeekFrom::Start(len - 1))?;
            file.read_exact(&mut last)?;
            if last[0] != b'\n' {
                bail!(
                    "{}: the last row is truncated (an interrupted run: finish it with --resume)",
                    path.display()
                );
            }
        }
        let mut ranges = Vec::new();
        let mut a = start;
        while a < len {
            let target = a + block_bytes.max(1);
            let b = if target >= len {
                len
            } else {
                // the end of the line holding byte target - 1
                file.seek(SeekFrom::Start(target - 1))?;
                let mut rest = Vec::new();
                BufReader::with_capacity(64 << 10, &mut file).read_until(b'\n', &mut rest)?;
                target - 1 + rest.len() as u64
            };
            ranges.push(a..b);
            a = b;
        }
        Ok(Self {
            path: path.to_path_buf(),
            ranges,
            ncols: header.split(',').count(),
            first_sample,
        })
    }

    /// One pass: `row` sees the fields of every row of a block, with a fresh `init()` per
    /// block; returns the blocks' results in order and the row count, after checking that the
    /// rows are the consecutive samples from `first_sample`.
    fn pass<P: Send>(
        &self,
        init: impl Fn() -> P + Sync,
        row: impl Fn(&mut P, &[&str]) + Sync,
    ) -> Result<(Vec<P>, u64)> {
        let parts: Vec<Result<(P, Option<u64>, u64)>> = self
            .ranges
            .par_iter()
            .map(|r| {
                let mut buf = vec![0u8; (r.end - r.start) as usize];
                let mut f = File::open(&self.path)?;
                f.seek(SeekFrom::Start(r.start))?;
                f.read_exact(&mut buf)?;
                let text = std::str::from_utf8(&buf)
                    .with_context(|| format!("{}: not UTF-8", self.path.display()))?;
                let mut p = init();
                let mut fields: Vec<&str> = Vec::with_capacity(self.ncols);
                let (mut first, mut count) = (None, 0u64);
                for line in text.split_terminator('\n') {
                    fields.clear();
                    fields.extend(line.split(','));
                    let index = fields[0].parse::<u64>().ok();
                    let expected = first.map(|f: u64| f + count);
                    if fields.len() != self.ncols
                        || index.is_none()
                        || (expected.is_some() && index != expected)
                    {
                        bail!(
                            "{}: a malformed row after sample {} (expected {} fields and \
                             consecutive sample indices)",
                            self.path.display(),
                            expected.map_or("(block start)".to_owned(), |e| format!("{}", e - 1)),
                            self.ncols
                        );
                    }
                    first = first.or(index);
                    row(&mut p, &fields);
                    count += 1;
                }
                Ok((p, first, count))
            })
            .collect();
        let mut next = self.first_sample;
        let mut out = Vec::with_capacity(parts.len());
        for part in parts {
            let (p, first, count) = part?;
            if count > 0 && first != Some(next) {
                bail!(
                    "{}: expected the row of sample {next}, found sample {}",
                    self.path.display(),
                    first.unwrap_or(0)
                );
            }
            next += count;
            out.push(p);
        }
        Ok((out, next - self.first_sample))
    }
}

fn parse_field(s: &str) -> Option<f64> {
    if s.is_empty() {
        None
    } else {
        s.parse().ok()
    }
}

/// Pass-1 results of a block.
#[derive(Debug, Clone, Default)]
struct Pass1 {
    moments: Vec<Moments>,
    /// (evaluated, successes) per loop.
    flags: [(u64, u64); 4],
    labels: BTreeMap<String, u64>,
    failed: u64,
    first_failure: Option<Failure>,
}

/// Writes `dir/summary.json` from `dir/ensemble.json` and `dir/samples.csv`; returns it and
/// the number of failed rows. The directory must hold every row of its manifest's range.
fn summarise(dir: &Path) -> Result<(serde_json::Value, u64)> {
    summarise_with(dir, BLOCK_BYTES)
}

fn summarise_with(dir: &Path, block_bytes: u64) -> Result<(serde_json::Value, u64)> {
    let m = Manifest::read(dir)?;
    let layout = m.layout();
    let cols = layout.columns_with_roles();
    let header = layout.header();
    let path = dir.join(SAMPLES_CSV);
    let numeric: Vec<usize> = cols
        .iter()
        .enumerate()
        .filter(|(_, (_, r))| matches!(r, Role::Input | Role::Outcome(_)))
        .map(|(i, _)| i)
        .collect();
    let error_col = cols.len() - 1;
    let blocks = RowBlocks::open(&path, &header, m.first_sample, block_bytes)?;

    // pass 1: moments, flags, labels, failures
    let (parts, rows) = blocks.pass(
        || Pass1 {
            moments: vec![Moments::default(); cols.len()],
            ..Pass1::default()
        },
        |p, f| {
            let ok = f[error_col].is_empty();
            if !ok {
                p.failed += 1;
                if p.first_failure.is_none() {
                    p.first_failure = Some(Failure {
                        sample: f[0].parse().unwrap_or(0),
                        error: f[error_col].to_owned(),
                    });
                }
            }
            for &i in &numeric {
                if let Some(x) = parse_field(f[i]) {
                    p.moments[i].push(x);
                }
            }
            if ok {
                for (i, (_, role)) in cols.iter().enumerate() {
                    match role {
                        Role::Flag(g) => {
                            p.flags[*g].0 += 1;
                            p.flags[*g].1 += u64::from(f[i] == "1");
                        }
                        Role::Label => *p.labels.entry(f[i].to_owned()).or_default() += 1,
                        _ => {}
                    }
                }
            }
        },
    )?;
    let mut moments = vec![Moments::default(); cols.len()];
    let mut flags = [(0u64, 0u64); 4];
    let mut labels: BTreeMap<String, u64> = BTreeMap::new();
    let mut failed = 0u64;
    let mut first_failure = None;
    for p in parts {
        for (a, b) in moments.iter_mut().zip(&p.moments) {
            a.merge(b);
        }
        for (a, b) in flags.iter_mut().zip(p.flags) {
            a.0 += b.0;
            a.1 += b.1;
        }
        for (k, v) in p.labels {
            *labels.entry(k).or_default() += v;
        }
        failed += p.failed;
        first_failure = first_failure.or(p.first_failure);
    }
    let expected = m.end_sample - m.first_sample;
    if rows != expected {
        bail!(
            "{}: {rows} of {expected} rows (samples {}..{}): the run is incomplete; finish it \
             with --resume",
            path.display(),
            m.first_sample,
            m.end_sample
        );
    }
    // pass 2: histograms over [min, max]
    let template: Vec<Option<ExactQuantiles>> = (0..cols.len())
        .map(|i| {
            numeric
                .contains(&i)
                .then(|| ExactQuantiles::new(&moments[i]))
        })
        .collect();
    let (parts, _) = blocks.pass(
        || template.clone(),
        |q, f| {
            for &i in &numeric {
                if let (Some(x), Some(q)) = (parse_field(f[i]), q[i].as_mut()) {
                    q.count(x);
                }
            }
        },
    )?;
    let mut quant = template;
    for p in &parts {
        for (a, b) in quant.iter_mut().zip(p) {
            if let (Some(a), Some(b)) = (a.as_mut(), b.as_ref()) {
                a.merge_counts(b);
            }
        }
    }
    drop(parts);
    // pass 3: the values of the bins that hold the needed order statistics
    let refine: Vec<usize> = numeric
        .iter()
        .copied()
        .filter(|&i| quant[i].as_mut().is_some_and(|q| q.plan_refinement()))
        .collect();
    if !refine.is_empty() {
        let empty: Vec<Option<ExactQuantiles>> = quant
            .iter()
            .enumerate()
            .map(|(i, q)| q.as_ref().filter(|_| refine.contains(&i)).map(|q| q.part()))
            .collect();
        let (parts, _) = blocks.pass(
            || empty.clone(),
            |q, f| {
                for &i in &refine {
                    if let (Some(x), Some(q)) = (parse_field(f[i]), q[i].as_mut()) {
                        q.collect(x);
                    }
                }
            },
        )?;
        for p in parts {
            for (a, b) in quant.iter_mut().zip(p) {
                if let (Some(a), Some(b)) = (a.as_mut(), b) {
                    a.merge_kept(b);
                }
            }
        }
    }
    let mut stats: Vec<Option<Stats>> = vec![None; cols.len()];
    for &i in &numeric {
        let mm = &moments[i];
        let q = quant[i].take().and_then(|q| q.finish());
        stats[i] = Some(Stats {
            count: mm.count(),
            mean: mm.mean(),
            sd: mm.sd(),
            min: mm.min(),
            max: mm.max(),
            p05: q.map(|q| q[0]),
            p25: q.map(|q| q[1]),
            p50: q.map(|q| q[2]),
            p75: q.map(|q| q[3]),
            p95: q.map(|q| q[4]),
        });
    }
    let group = |want: Role, strip: &str| -> Ordered<Stats> {
        Ordered(
            cols.iter()
                .enumerate()
                .filter(|(_, (_, r))| *r == want)
                .filter_map(|(i, (name, _))| {
                    let key = name.strip_prefix(strip).unwrap_or(name).to_owned();
                    stats[i].clone().map(|s| (key, s))
                })
                .collect(),
        )
    };
    let loop_json = |g: usize, prefix: &str| -> LoopJson {
        let (n, k) = flags[g];
        let (lo, hi) = mudpen_core::ensemble::wilson_interval(k, n, Z95);
        LoopJson {
            evaluated: n,
            successes: k,
            success_rate: (n > 0).then(|| k as f64 / n as f64),
            success_ci95: [lo, hi],
            outcomes: group(Role::Outcome(g), prefix),
        }
    };
    let is_stage = layout.kind == "stage";
    let loops = layout.loops();
    let summary = SummaryJson {
        format: FORMAT,
        kind: m.kind.clone(),
        title: m.title.clone(),
        seed: m.seed,
        samples: rows,
        evaluated: rows - failed,
        failed,
        first_failure,
        quantiles: QUANTILE_NOTE,
        inputs: group(Role::Input, ""),
        outcomes: is_stage.then(|| group(Role::Outcome(0), "")),
        end_reason: is_stage.then_some(labels),
        open_loop: (!is_stage).then(|| loop_json(0, "open_")),
        closed_loop: (loops.len() > 1).then(|| loop_json(1, "closed_")),
        closed_loop_learning: loops
            .iter()
            .position(|l| *l == "learn")
            .map(|g| loop_json(g, "learn_")),
        oracle: loops
            .iter()
            .position(|l| *l == "oracle")
            .map(|g| loop_json(g, "oracle_")),
        context: m.context.clone(),
    };
    let mut bytes = serde_json::to_vec_pretty(&summary)?;
    bytes.push(b'\n');
    write_atomic(&dir.join(SUMMARY_JSON), &bytes)?;
    Ok((serde_json::to_value(&summary)?, failed))
}

// ---------------------------------------------------------------------------------------------
// Merge
// ---------------------------------------------------------------------------------------------

/// `mudpen merge DIR... --out DIR`: combines the output directories of complete shards of one
/// ensemble (same scenario, seed and size; index ranges that tile 0..N, in any order) into
/// one directory whose `samples.csv`, `ensemble.json` and `summary.json` are byte-identical to
/// those of a single unsharded run. Nothing is written unless every input checks out.
pub fn merge_command(inputs: &[PathBuf], out: &Path) -> Result<EnsembleReport> {
    let t0 = Instant::now();
    if inputs.is_empty() {
        bail!("merge: no input directories");
    }
    let mut parts = Vec::new();
    for dir in inputs {
        let m = Manifest::read(dir).with_context(|| format!("merging {}", dir.display()))?;
        parts.push((dir.clone(), m));
    }
    parts.sort_by_key(|(_, m)| m.first_sample);
    let first = parts[0].1.clone();
    let mut next = 0u64;
    for (dir, m) in &parts {
        let same = m.kind == first.kind
            && m.seed == first.seed
            && m.samples == first.samples
            && m.fingerprint == first.fingerprint
            && m.columns == first.columns
            && m.title == first.title
            && m.context == first.context;
        if !same {
            bail!(
                "merging {}: not a shard of the same ensemble as {} ({})",
                dir.display(),
                parts[0].0.display(),
                // shards differ in their shard by design: compare the rest
                manifest_difference(
                    &first,
                    &Manifest {
                        shard: first.shard,
                        ..m.clone()
                    }
                )
            );
        }
        if m.first_sample != next {
            bail!(
                "merging: the shards do not tile 0..{}: {} starts at sample {} but {} was \
                 expected (a missing or overlapping shard)",
                first.samples,
                dir.display(),
                m.first_sample,
                next
            );
        }
        next = m.end_sample;
    }
    if next != first.samples {
        bail!(
            "merging: the shards end at sample {next}, not at {}: a shard is missing",
            first.samples
        );
    }
    let out_abs = std::fs::canonicalize(out).ok();
    for (dir, _) in &parts {
        if out_abs.is_some() && std::fs::canonicalize(dir).ok() == out_abs {
            bail!("merge: --out {} is one of the inputs", out.display());
        }
    }
    let layout = first.layout();
    let header = layout.header();
    // check every shard completely before writing anything
    for (dir, m) in &parts {
        let blocks = RowBlocks::open(&dir.join(SAMPLES_CSV), &header, m.first_sample, BLOCK_BYTES)
            .with_context(|| format!("merging {}", dir.display()))?;
        let (_, rows) = blocks
            .pass(|| (), |_, _| {})
            .with_context(|| format!("merging {}", dir.display()))?;
        if rows != m.end_sample - m.first_sample {
            bail!(
                "merging {}: {rows} of {} rows: the shard is incomplete; finish it with \
                 --resume",
                dir.display(),
                m.end_sample - m.first_sample
            );
        }
    }
    ensure_dir(out)?;
    remove_if_exists(&out.join(SUMMARY_JSON))?;
    let merged = Manifest {
        shard: None,
        first_sample: 0,
        end_sample: first.samples,
        ..first.clone()
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".mudpen-")
        .suffix(".tmp")
        .tempfile_in(out)
        .with_context(|| format!("creating a temporary file in {}", out.display()))?;
    {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, tmp.as_file_mut());
        w.write_all(format!("{header}\n").as_bytes())?;
        for (dir, _) in &parts {
            let mut r = BufReader::new(File::open(dir.join(SAMPLES_CSV))?);
            let mut first_line = String::new();
            r.read_line(&mut first_line)?;
            std::io::copy(&mut r, &mut w)?;
        }
        w.flush()?;
    }
    tmp.as_file().sync_all()?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))?;
    }
    tmp.persist(out.join(SAMPLES_CSV))
        .map_err(|e| e.error)
        .with_context(|| format!("writing {}", out.join(SAMPLES_CSV).display()))?;
    write_atomic(&out.join(MANIFEST_JSON), &merged.bytes()?)?;
    let (summary, failed) = summarise(out)?;
    Ok(EnsembleReport {
        out: out.to_path_buf(),
        kind: merged.kind,
        samples: merged.samples,
        range: 0..merged.samples,
        resumed_rows: None,
        computed: 0,
        merged_shards: Some(parts.len()),
        failed,
        elapsed_s: t0.elapsed().as_secs_f64(),
        summary,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_draws_have_the_right_moments() {
        let mut rng = Xoshiro256PlusPlus::from_seed(sample_seed(3, 0));
        let mut m = Moments::default();
        for _ in 0..200_000 {
            m.push(standard_normal(&mut rng));
        }
        assert!(m.mean().unwrap().abs() < 0.01);
        assert!((m.sd().unwrap() - 1.0).abs() < 0.01);
    }

    #[test]
    fn sanitized_errors_are_one_field() {
        assert_eq!(sanitize("a, \"b\"\nc"), "a; 'b' c");
        assert_eq!(sanitize(""), "error");
    }

    /// The summary passes cut the file into blocks: with blocks of a few rows, at 1 and 3
    /// threads, the summary is the same bytes, and its counts, extremes and quantiles equal
    /// those of one block (the mean and sd to rounding: the blocks are merged pairwise).
    #[test]
    fn summary_blocks_do_not_depend_on_threads() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout {
            kind: "stage".into(),
            inputs: vec!["bit.k3_n_m".into()],
            closed_loop: false,
            learning: false,
            oracle: false,
        };
        let m = Manifest {
            format: FORMAT.into(),
            kind: "stage".into(),
            title: None,
            seed: 1,
            samples: 3000,
            shard: None,
            first_sample: 0,
            end_sample: 3000,
            fingerprint: "0".into(),
            inputs: layout.inputs.clone(),
            closed_loop: false,
            learning: false,
            oracle: false,
            columns: layout.columns(),
            context: serde_json::json!({}),
        };
        std::fs::write(dir.path().join(MANIFEST_JSON), m.bytes().unwrap()).unwrap();
        let mut text = format!("{}\n", layout.header());
        let mut rng = Xoshiro256PlusPlus::from_seed(sample_seed(9, 9));
        for i in 0..3000u64 {
            let mut row = i.to_string();
            push_num(&mut row, 1e4 * (1.0 + uniform(&mut rng)));
            for (k, _) in STAGE_OUTCOMES.iter().enumerate() {
                row.push(',');
                if k != 9 || i % 3 != 0 {
                    push_bare(&mut row, standard_normal(&mut rng).exp());
                }
            }
            row.push_str(if i % 7 == 0 {
                ",time_limit,"
            } else {
                ",equilibrium,"
            });
            if i % 11 == 5 {
                row.push_str("boom");
            }
            text.push_str(&row);
            text.push('\n');
        }
        std::fs::write(dir.path().join(SAMPLES_CSV), &text).unwrap();
        let run = |threads: usize, block: u64| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| summarise_with(dir.path(), block)).unwrap();
            std::fs::read(dir.path().join(SUMMARY_JSON)).unwrap()
        };
        let small = run(1, 2000);
        assert_eq!(small, run(3, 2000));
        let one: serde_json::Value = serde_json::from_slice(&run(2, BLOCK_BYTES)).unwrap();
        let small: serde_json::Value = serde_json::from_slice(&small).unwrap();
        assert_eq!(small["failed"], 273);
        assert_eq!(small["first_failure"]["sample"], 5);
        assert_eq!(small["end_reason"], one["end_reason"]);
        for (k, a) in small["outcomes"].as_object().unwrap() {
            let b = &one["outcomes"][k];
            for q in ["count", "min", "max", "p05", "p25", "p50", "p75", "p95"] {
                assert_eq!(a[q], b[q], "{k} {q}");
            }
            for q in ["mean", "sd"] {
                let (x, y) = (a[q].as_f64().unwrap(), b[q].as_f64().unwrap());
                assert!((x - y).abs() <= 1e-12 * y.abs(), "{k} {q}: {x} vs {y}");
            }
        }
        // a shuffled row is caught wherever the cut falls
        let bad = text.replacen("\n1500,", "\n1499,", 1);
        std::fs::write(dir.path().join(SAMPLES_CSV), bad).unwrap();
        assert!(summarise_with(dir.path(), 2000).is_err());
        assert!(summarise_with(dir.path(), BLOCK_BYTES).is_err());
    }

    #[test]
    fn fnv_reference_values() {
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
