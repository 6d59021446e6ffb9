//! The validated ensemble: [`EnsembleScenario`] from the ensemble file, with the base scenario or wreck, the varied inputs and the loop settings.

use super::job::JobBase;
use super::schema::ClosedLoopToml;
use super::schema::DistributionToml;
use super::schema::EnsembleFileToml;
use super::schema::KindToml;
use super::schema::TruncateToml;
use super::schema::VaryToml;
use crate::config::base_dir_of;
use crate::config::from_toml_str;
use crate::config::load_scenario;
use crate::config::read_text;
use crate::config::ScenarioError;
use crate::site::Wire;
use crate::wreck::load_wreck;
use crate::wreck::parse_schedule;
use anyhow::Result;
use mudpen_core::bore::validate_stage;
use mudpen_core::bore::BoreStage;
use mudpen_core::ensemble::sample_seed;
use mudpen_core::ensemble::varied_key;
use mudpen_core::ensemble::ClosedLoop;
use mudpen_core::ensemble::FixNoise;
use mudpen_core::ensemble::Replan;
use mudpen_core::ensemble::SurveyedLoop;
use mudpen_core::learning::LearningOptions;
use mudpen_core::mwd::SurveyTool;
use mudpen_core::params::key::{ParamKey, Units};
use mudpen_core::params::BitConstants;
use mudpen_core::params::NUMERIC_KEYS;
use mudpen_core::planner::PlanMargins;
use mudpen_core::planner::SearchOptions;
use mudpen_core::planner::ValidWreckSpec;
use mudpen_core::soil::Layer;
use mudpen_core::stage::StageSpec;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::fmt;
use std::path::Path;
use std::sync::Arc;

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
    /// Draw again up to [`MAX_TRIES`](super::MAX_TRIES) times, then clamp.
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
        wreck: Box<ValidWreckSpec>,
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
    /// Every wire of a lifting job, drilled in order on one drawn seabed.
    Job(Box<JobBase>),
    /// A bore ensemble of a wire file: the wire drilled under its site's hull mesh and
    /// mudline, judged in 3D (`kind = "bore"` with a wire file as the base).
    Wire(Box<WireBase>),
}

/// The base of a bore ensemble of a wire file.
#[derive(Clone)]
pub struct WireBase {
    /// The wire and its site.
    pub wire: Arc<Wire>,
    /// The nominal schedule from `ensemble.schedule` (`None`: planned under the site).
    pub schedule: Option<Vec<BoreStage>>,
    /// `[ensemble.robust]`: (scoring seabeds, seed, generators) of a robust nominal plan
    /// (`mudpen plan WIRE.toml --robust`), which the open loop drills.
    pub robust: Option<(u64, u64, u64)>,
    /// The surveyed closed loop, with learning and the oracle as configured (`None`: the
    /// open loop only).
    pub surveyed: Option<JobLoop>,
    /// The wire's bit constants (its wire-frame job's).
    pub constants: BitConstants,
    /// The wire's layers below the mudline.
    pub layers: Vec<Layer>,
}

impl fmt::Debug for WireBase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // the site by its files and seabed; its mesh enters the fingerprint as a digest
        f.debug_struct("WireBase")
            .field("wire", &self.wire.path)
            .field("toml", &self.wire.toml)
            .field("site", &self.wire.site.path)
            .field("seabed", &self.wire.site.seabed)
            .field("schedule", &self.schedule)
            .field("robust", &self.robust)
            .field("surveyed", &self.surveyed)
            .field("constants", &self.constants)
            .field("layers", &self.layers)
            .finish()
    }
}

impl PartialEq for WireBase {
    fn eq(&self, o: &Self) -> bool {
        self.wire.path == o.wire.path
            && self.wire.toml == o.wire.toml
            && self.wire.site.path == o.wire.site.path
            && self.wire.site.seabed == o.wire.site.seabed
            && self.schedule == o.schedule
            && self.robust == o.robust
            && self.surveyed == o.surveyed
            && self.constants == o.constants
            && self.layers == o.layers
    }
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
    pub fn draw_wreck(&self, seed: u64, index: u64) -> Result<ValidWreckSpec, String> {
        let Base::Bore { wreck, .. } = &self.base else {
            return Err("a stage ensemble has no wreck".into());
        };
        let (constants, layers, error) = self.draw_inputs(seed, index);
        if let Some(e) = error {
            return Err(e);
        }
        let mut w = wreck.spec().clone();
        w.bore.constants = constants;
        w.bore.layers = layers;
        ValidWreckSpec::new(w).map_err(|e| e.to_string())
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
        KindToml::Stage => stage_base_of(e, &base_path, &included)?,
        KindToml::Job => (Base::Job(Box::new(job_base_of(e, &base_path)?)), None),
        KindToml::Bore if is_wire_file(&base_path) => (
            Base::Wire(Box::new(wire_base_of(e, base_dir, &base_path)?)),
            None,
        ),
        KindToml::Bore => bore_base_of(e, base_dir, &base_path, &included)?,
    };
    let (constants, layers) = base.inputs();
    if !matches!(e.kind, KindToml::Job) && e.job.is_some() {
        return Err(ScenarioError::Conflict {
            key_path: "ensemble.job".into(),
            message: "only a job ensemble (kind = \"job\") has [ensemble.job]".into(),
        });
    }
    let mut vary: Vec<Vary> = Vec::with_capacity(e.vary.len());
    for (i, v) in e.vary.iter().enumerate() {
        let p = format!("ensemble.vary[{i}]");
        let item = vary_of(v, &p, &constants, &layers)?;
        if let Some(j) = vary.iter().position(|o| o.target == item.target) {
            return Err(ScenarioError::Conflict {
                key_path: format!("{p}.target"),
                message: format!(
                    "{} is already varied by ensemble.vary[{j}]",
                    item.target.short_path()
                ),
            });
        }
        vary.push(item);
    }
    refuse_horizon_tops(&base, &vary)?;
    Ok(EnsembleScenario {
        title: t.title.or(base_title),
        base,
        vary,
    })
}

/// The base of a stage ensemble: the run scenario's stage, on the fast path (no trajectory),
/// with the solver override; a stage has no schedule, closed loop or robust plan.
fn stage_base_of(
    e: &super::schema::EnsembleToml,
    base_path: &Path,
    included: &dyn Fn(ScenarioError) -> ScenarioError,
) -> Result<(Base, Option<String>), ScenarioError> {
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
    let sc = load_scenario(base_path).map_err(included)?;
    let mut spec = sc.spec.into_inner();
    spec.solver.output_interval_s = None; // the fast path: no trajectory
    if let Some(o) = &e.solver {
        o.apply(&mut spec.solver)?;
    }
    Ok((Base::Stage(Box::new(spec)), sc.title))
}

/// The base of a bore ensemble: the wreck (with the solver override), its schedule file,
/// closed loop and robust plan.
fn bore_base_of(
    e: &super::schema::EnsembleToml,
    base_dir: &Path,
    base_path: &Path,
    included: &dyn Fn(ScenarioError) -> ScenarioError,
) -> Result<(Base, Option<String>), ScenarioError> {
    let mut w = load_wreck(base_path).map_err(included)?;
    if let Some(o) = &e.solver {
        // an override changes the validated job: validate the changed one
        let mut spec = w.spec.into_inner();
        o.apply(&mut spec.bore.solver)?;
        w.spec = ValidWreckSpec::new(spec)?;
    }
    let schedule = match &e.schedule {
        None => None,
        Some(file) => Some(load_schedule_at(base_dir, file)?),
    };
    let closed_loop = match &e.closed_loop {
        None => None,
        Some(c) => Some(closed_loop_of(c, w.spec.search)?),
    };
    let job = match (&e.closed_loop, &closed_loop) {
        (Some(c), Some(cl)) => job_loop_of(c, cl)?,
        _ => None,
    };
    let robust = e.robust.as_ref().map(|r| robust_of(e, r)).transpose()?;
    Ok((
        Base::Bore {
            wreck: Box::new(w.spec),
            schedule,
            closed_loop,
            job,
            robust,
        },
        w.title,
    ))
}

/// Whether `path` holds a wire file (a top-level `site` string, `docs/site.md`); an unreadable
/// file is not, and is reported by the wreck loader.
fn is_wire_file(path: &Path) -> bool {
    std::fs::read_to_string(path).is_ok_and(|t| crate::site::is_wire_toml(&t))
}

/// The base of a bore ensemble of a wire file: the wire and its site, the schedule file, and
/// the robust plan and the surveyed closed loop (the only closed loop a wire is drilled with).
/// A wire has no noisy-fix loop or solver override.
fn wire_base_of(
    e: &super::schema::EnsembleToml,
    base_dir: &Path,
    path: &Path,
) -> Result<WireBase, ScenarioError> {
    let conflict = |key: &str, message: &str| ScenarioError::Conflict {
        key_path: format!("ensemble.{key}"),
        message: format!("ensemble.base = \"{}\" is a wire file: {message}", e.base),
    };
    let robust = e.robust.as_ref().map(|r| robust_of(e, r)).transpose()?;
    if e.solver.is_some() {
        return Err(conflict("solver", "set [solver] in the wire file"));
    }
    let bad = |message: String| ScenarioError::InvalidValue {
        key_path: "ensemble.base".into(),
        value: format!("\"{}\"", e.base),
        message,
    };
    let wire = crate::site::load_wire(path).map_err(|err| bad(format!("{err:#}")))?;
    let spec = crate::site::plan::wire_spec(&wire).map_err(|err| bad(format!("{err:#}")))?;
    let schedule = match &e.schedule {
        None => None,
        Some(file) => Some(load_schedule_at(base_dir, file)?),
    };
    let surveyed = match &e.closed_loop {
        None => None,
        Some(c) => {
            let cl = closed_loop_of(c, spec.search)?;
            let Some(j) = job_loop_of(c, &cl)? else {
                return Err(conflict(
                    "closed_loop",
                    "a wire is drilled with the surveyed closed loop: add \
                     [ensemble.closed_loop.survey_tool] (the noisy position fixes are for a \
                     wreck file)",
                ));
            };
            Some(j)
        }
    };
    Ok(WireBase {
        constants: spec.bore().spec().constants,
        layers: spec.bore().spec().layers.clone(),
        wire: std::sync::Arc::new(wire),
        schedule,
        robust,
        surveyed,
    })
}

/// Refuses `[[ensemble.vary]]` targets `seabed.layers[i].top_depth_m` of a site layer whose
/// top is a horizon grid (`seabed.layers[i].horizon`): the grid is that layer's top, and its
/// `top_depth_m` is a placeholder that nothing reads, so varying it would vary nothing.
pub(crate) fn refuse_horizon_tops(base: &Base, vary: &[Vary]) -> Result<(), ScenarioError> {
    let site = match base {
        Base::Job(j) => &j.job.site,
        Base::Wire(w) => &w.wire.site,
        Base::Stage(_) | Base::Bore { .. } => return Ok(()),
    };
    for (k, v) in vary.iter().enumerate() {
        let ParamKey::LayerTop {
            epoch: 0,
            layer: index,
        } = v.target
        else {
            continue;
        };
        if let Some(Some(h)) = site.horizons.get(index) {
            return Err(ScenarioError::InvalidValue {
                key_path: format!("ensemble.vary[{k}].target"),
                value: format!("\"{}\"", v.target.short_path()),
                message: format!(
                    "the site ({}) gives seabed.layers[{index}]'s top as a horizon grid \
                     (horizon = \"{}\"), not a depth below the mudline: its top_depth_m \
                     cannot vary; vary the layer's soil (cohesion_pa, friction_angle_deg, \
                     unit_weight_n_m3), or give the layer a top_depth_m instead of the \
                     horizon in the site file",
                    site.path.display(),
                    h.file
                ),
            });
        }
    }
    Ok(())
}

/// `[ensemble.robust]`: (scoring seabeds, seed, generators), without a schedule file.
fn robust_of(
    e: &super::schema::EnsembleToml,
    r: &super::schema::RobustToml,
) -> Result<(u64, u64, u64), ScenarioError> {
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
    Ok((r.samples as u64, r.seed.unwrap_or(1), g as u64))
}

pub(crate) fn load_schedule_at(
    base_dir: &Path,
    file: &str,
) -> Result<Vec<BoreStage>, ScenarioError> {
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

/// The base of a job ensemble: the job file at `path`, its wires' seabed, and the surveyed
/// closed loop every wire is drilled with (required).
fn job_base_of(e: &super::schema::EnsembleToml, path: &Path) -> Result<JobBase, ScenarioError> {
    for (key, given) in [
        ("schedule", e.schedule.is_some()),
        ("robust", e.robust.is_some()),
        ("solver", e.solver.is_some()),
    ] {
        if given {
            return Err(ScenarioError::Conflict {
                key_path: format!("ensemble.{key}"),
                message: "a job ensemble plans every wire of its job file (set [solver] \
                          and [search] there)"
                    .into(),
            });
        }
    }
    let bad = |message: String| ScenarioError::InvalidValue {
        key_path: "ensemble.base".into(),
        value: format!("\"{}\"", e.base),
        message,
    };
    let job = crate::job::load_job(path).map_err(|err| bad(format!("{err:#}")))?;
    let first = &job.wires[0].wire;
    let spec = crate::site::plan::wire_spec(first).map_err(|err| bad(format!("{err:#}")))?;
    let Some(c) = &e.closed_loop else {
        return Err(ScenarioError::MissingKey {
            key_path: "ensemble.closed_loop.survey_tool".into(),
        });
    };
    let cl = closed_loop_of(c, spec.search)?;
    let Some(surveyed) = job_loop_of(c, &cl)? else {
        return Err(ScenarioError::MissingKey {
            key_path: "ensemble.closed_loop.survey_tool".into(),
        });
    };
    let redrills = e.job.as_ref().and_then(|j| j.redrills).unwrap_or(1);
    if !(0..=10).contains(&redrills) {
        return Err(ScenarioError::OutOfRange {
            key_path: "ensemble.job.redrills".into(),
            value: redrills.to_string(),
            expected: "an integer in [0, 10]".into(),
        });
    }
    Ok(JobBase {
        constants: spec.bore().spec().constants,
        layers: spec.bore().spec().layers.clone(),
        job: std::sync::Arc::new(job),
        surveyed: surveyed.surveyed,
        learning: surveyed.learning,
        oracle: surveyed.oracle,
        redrills: redrills as u32,
    })
}

pub(crate) fn closed_loop_of(
    c: &ClosedLoopToml,
    base_search: SearchOptions,
) -> Result<ClosedLoop, ScenarioError> {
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
    let mut search = base_search;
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
pub(crate) fn job_loop_of(
    c: &ClosedLoopToml,
    cl: &ClosedLoop,
) -> Result<Option<JobLoop>, ScenarioError> {
    let p = "ensemble.closed_loop";
    let Some(t) = &c.survey_tool else {
        for (key, given) in [
            ("learning", c.learning.is_some()),
            ("oracle", c.oracle == Some(true)),
            ("replan", c.replan.is_some()),
            ("repair", c.repair.is_some()),
            ("margins", c.margins.is_some()),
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
            boundary_sd_m: l.boundary_sd_m.unwrap_or(dl.boundary_sd_m),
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
    if !replan_only_when_infeasible && c.repair == Some(true) {
        return Err(ScenarioError::Conflict {
            key_path: format!("{p}.repair"),
            message:
                "repairs a remainder that fails the check: it needs replan = \"when_infeasible\""
                    .into(),
        });
    }
    let dm = PlanMargins::default();
    let margins = c.margins.as_ref().map_or(dm, |m| PlanMargins {
        exit_tolerance_share: m.exit_tolerance_share.unwrap_or(dm.exit_tolerance_share),
        bend_curvature_share: m.bend_curvature_share.unwrap_or(dm.bend_curvature_share),
    });
    let surveyed = SurveyedLoop {
        tool,
        learning,
        search: cl.search,
        replan_only_when_infeasible,
        repair: replan_only_when_infeasible && c.repair != Some(false),
        margins,
    };
    surveyed.validate(p)?;
    Ok(Some(JobLoop {
        surveyed,
        learning: c.learning.is_some(),
        oracle: c.oracle == Some(true),
    }))
}

pub(crate) fn target_help() -> String {
    format!(
        "expected seabed.layers[i].cohesion_pa, seabed.layers[i].friction_angle_deg, \
         seabed.layers[i].unit_weight_n_m3, seabed.layers[i].top_depth_m (i >= 1) or bit.KEY \
         with KEY one of {}",
        NUMERIC_KEYS.join(", ")
    )
}

pub(crate) fn vary_of(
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

impl Base {
    /// The base's bit constants and layers (what the targets address).
    pub fn inputs(&self) -> (BitConstants, Vec<Layer>) {
        match self {
            Base::Stage(s) => (s.constants, s.seabed.layers.clone()),
            Base::Bore { wreck, .. } => (wreck.bore.constants, wreck.bore.layers.clone()),
            Base::Job(j) => (j.constants, j.layers.clone()),
            Base::Wire(w) => (w.constants, w.layers.clone()),
        }
    }

    pub(crate) fn kind(&self) -> &'static str {
        match self {
            Base::Stage(_) => "stage",
            Base::Bore { .. } | Base::Wire(_) => "bore",
            Base::Job(_) => "job",
        }
    }
}

// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod debug_tests {
    use super::*;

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
