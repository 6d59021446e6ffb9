//! The ensemble file as written: its serde types.

use crate::config::ScenarioError;
use crate::wreck::SearchToml;
use anyhow::Result;
use serde::Deserialize;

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
    /// Every wire of a lifting job (`docs/job.md`), drilled in order on one drawn seabed.
    Job,
}

/// `[ensemble]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnsembleToml {
    /// `"stage"`, `"bore"` or `"job"`. Required.
    pub kind: KindToml,
    /// The base scenario, relative to the ensemble file: a run scenario (stage), a wreck
    /// file (bore) or a job file (job). Required.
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
    /// Job only: `[ensemble.job]`, the re-drills.
    pub job: Option<JobEnsembleToml>,
}

/// `[ensemble.job]`: how a job ensemble drills its wires.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobEnsembleToml {
    /// How many times a wire that fails is drilled again from its entry, in [0, 10].
    /// Default 1.
    pub redrills: Option<i64>,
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
    /// Relative tolerance, in [`mudpen_core::params::RTOL`] (the base's range).
    pub rtol: Option<f64>,
    /// Absolute tolerance, in [`mudpen_core::params::ATOL`] (the base's range).
    pub atol: Option<f64>,
}

impl EnsembleSolverToml {
    pub(crate) fn apply(
        &self,
        solver: &mut mudpen_core::stage::SolverOptions,
    ) -> Result<(), ScenarioError> {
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
    /// Draw again (up to [`MAX_TRIES`](super::MAX_TRIES) times), then clamp. The default.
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
    /// Surveyed loop with `replan = "when_infeasible"`: repair a remainder that fails the
    /// check (its stages kept, the tangent, a toolface offset and the final drill re-solved)
    /// before calling the full search. Default true; false calls the search at once.
    pub repair: Option<bool>,
    /// `[ensemble.closed_loop.margins]`: how far inside the true constraints the surveyed
    /// loop's re-plans aim.
    pub margins: Option<MarginsToml>,
}

/// `[ensemble.closed_loop.margins]` (`mudpen_core::planner::PlanMargins`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarginsToml {
    /// Share of the exit tolerance a re-plan aims within, in [0.05, 1]. Default 0.6.
    pub exit_tolerance_share: Option<f64>,
    /// Share of the bend limit's curvature a re-plan's bend windows stay within, in [0.05, 1].
    /// Default 0.9.
    pub bend_curvature_share: Option<f64>,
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
    /// Standard deviation of each layer boundary's depth below the first, m. Default 0.3.
    pub boundary_sd_m: Option<f64>,
}

// ---------------------------------------------------------------------------------------------
