//! Wreck scenarios: threading a salvage wire under a sunken hull (`mudpen plan`, `mudpen bore`).
//!
//! This module owns
//! - the **wreck file** (TOML, documented key by key in `docs/wreck.md`): the hull's bottom
//!   across the crossing, the layered seabed, the bit and plate, the entry, the exit target and
//!   the job's constraints. [`parse_wreck_in`] and [`load_wreck`] turn it into a validated
//!   [`WreckSpec`](mudpen_core::planner::WreckSpec) for the planner, with errors that name the key path and the value
//!   ([`ScenarioError`]);
//! - the **schedule CSV** (`schedule.csv`): the stage-by-stage control programme an operator
//!   follows, written by `plan` and replayed by `bore` ([`schedule_csv`], [`parse_schedule`]),
//!   with errors that name the row and the column ([`ScheduleError`]);
//! - the **assessment** of a simulated bore against the constraints ([`BoreReport::assess`]),
//!   with the same measures as the planner's [`Plan`];
//! - the **outputs** of both commands: `plan.json` / `bore.json`, `schedule.csv`, `path.csv`,
//!   `survey.csv`, `hull.csv` and the figures of [`figures`].
//!
//! It implements no equation of the paper: the physics is the bore model of
//! [`mudpen_core::bore`] (the paper's IV.G chained stages) and the search is
//! [`mudpen_core::planner`]. The survey columns use [`mudpen_core::survey`] (minimum curvature,
//! dogleg severity, toolface).
//!
//! The scenario pieces are reused as they are: `[bit]`, `[plate]`, `[soils]`, `[seabed]`,
//! `[solver]` and the `[constants] file` include of [`crate::config`] read the same here,
//! except that a seabed may not change in time (`[[seabed.geology_change]]` is rejected) and the
//! solver's output interval defaults to [`DEFAULT_OUTPUT_INTERVAL_S`], which sets the station
//! density along steer stages.
//!
//! Every command validates all of its inputs and renders every output in memory before it
//! creates the output directory; each file is then written atomically. A rejected file leaves
//! nothing behind.
//!
//! ```
//! use mudpen_io::wreck::parse_wreck;
//!
//! let w = parse_wreck(
//!     r#"
//!     [plate]
//!     guiding_angle_deg = 30.0
//!     [seabed]
//!     soil = "paper-a"
//!     [hull]
//!     kind = "box"
//!     centre_north_m = 30.0
//!     beam_m = 22.0
//!     keel_tvd_m = 3.0
//!     bilge_radius_m = 2.0
//!     [entry]
//!     tvd_m = 1.0
//!     inclination_deg = 70.0
//!     [exit]
//!     north_m = 60.0
//!     tolerance_m = 0.5
//!     [constraints]
//!     clearance_m = 1.5
//!     min_bend_radius_m = 10.0
//!     max_stages = 25
//!     propulsion_min_n = 1500.0
//!     propulsion_max_n = 3500.0
//!     "#,
//! )
//! .unwrap();
//! assert_eq!(w.spec.hull.bottom_at(30.0), Some(3.0));
//! assert_eq!(w.spec.bend_window_m, 3.0); // the default
//! ```

pub mod figures;
mod files;
mod format;
mod schedule;
mod schema;

pub use files::*;
pub use schedule::*;
pub use schema::*;

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use mudpen_core::bore::BoreStage;
use mudpen_core::error::StageError;
pub use mudpen_core::planner::BoreReport;
use mudpen_core::planner::{Plan, ValidWreckSpec};

use crate::config::{base_dir_of, from_toml_str, read_text, ConstantsToml, ScenarioError};

/// Output interval of steer stages when `solver.output_interval_s` is absent, s.
///
/// It sets the station spacing inside a steer stage (one station per sample while G moves).
/// A steer stage of the V1 bit lasts about a second and moves G by a few decimetres, so 10 ms
/// gives stations a few millimetres apart: dense enough that minimum curvature through the
/// survey reproduces the simulated positions to well under a millimetre, and ten times fewer
/// rows than the stage default of 1 ms.
pub const DEFAULT_OUTPUT_INTERVAL_S: f64 = 0.01;
/// Bend window when `constraints.bend_window_m` is absent, m: about the length of wire that
/// spans a kink, over which the bend radius is averaged.
pub const DEFAULT_BEND_WINDOW_M: f64 = 3.0;
/// Station spacing along drill stages when `bore.drill_station_spacing_m` is absent, m. Drill
/// stages are straight, so the spacing only sets how finely `path.csv` samples them.
pub const DEFAULT_DRILL_STATION_SPACING_M: f64 = 0.5;
/// The columns of `schedule.csv`, in order.
pub const SCHEDULE_COLUMNS: [&str; 8] = [
    "stage",
    "kind",
    "toolface_deg",
    "propulsion_n",
    "drill_length_m",
    "md_start_m",
    "md_end_m",
    "deflection_deg",
];
/// The columns of `path.csv`, in order.
pub const PATH_COLUMNS: [&str; 8] = [
    "md_m", "north_m", "east_m", "tvd_m", "inc_deg", "azi_deg", "stage", "kind",
];
/// The columns of `survey.csv`, in order.
pub const SURVEY_COLUMNS: [&str; 6] = [
    "md_m",
    "inc_deg",
    "azi_deg",
    "dls_deg_30m",
    "toolface_deg",
    "kink_deg",
];
/// The columns of `hull.csv`, in order.
pub const HULL_COLUMNS: [&str; 2] = ["north_m", "bottom_tvd_m"];

// ---------------------------------------------------------------------------------------------
// Public entry points: wreck files
// ---------------------------------------------------------------------------------------------

/// A parsed and validated wreck file.
#[derive(Debug, Clone, PartialEq)]
pub struct WreckScenario {
    /// The optional `title` key.
    pub title: Option<String>,
    /// The validated job, ready for [`ValidWreckSpec::plan`] and [`replay`]: nothing checks it
    /// again.
    pub spec: ValidWreckSpec,
    /// One label per seabed layer, top first: the soil's name (`"inline soil"` for an inline
    /// table). For the figures.
    pub layer_labels: Vec<String>,
}

/// Parses and validates a wreck file from TOML text. Pure: no I/O, so a file with a
/// `[constants]` include is rejected at `constants.file` (use [`parse_wreck_in`] or
/// [`load_wreck`]).
pub fn parse_wreck(text: &str) -> Result<WreckScenario, ScenarioError> {
    parse_wreck_in(text, None)
}

/// Parses and validates a wreck file from TOML text, resolving a `[constants] file` against
/// `base_dir` (the wreck file's directory); errors in the included file are reported at
/// `constants.file` with the file's own key path nested.
pub fn parse_wreck_in(text: &str, base_dir: Option<&Path>) -> Result<WreckScenario, ScenarioError> {
    let t: WreckToml = from_toml_str(text)?;
    let included = ConstantsToml::load_optional(t.constants.as_ref(), base_dir)?;
    t.to_wreck_with(included.as_ref())
}

/// Reads a wreck file and parses it with [`parse_wreck_in`], resolving a `[constants] file`
/// relative to the file's directory. Errors carry no file name: the caller adds it.
pub fn load_wreck(path: &Path) -> Result<WreckScenario, ScenarioError> {
    let text = read_text(path)?;
    parse_wreck_in(&text, Some(base_dir_of(path)))
}

// ---------------------------------------------------------------------------------------------
// Assessing a bore against the constraints
// ---------------------------------------------------------------------------------------------

/// Simulates `schedule` for `w` with dense stations and assesses it
/// ([`ValidWreckSpec::replay`]: only the schedule is checked). Pure: no I/O.
pub fn replay(w: &ValidWreckSpec, schedule: &[BoreStage]) -> Result<BoreReport, StageError> {
    w.replay(schedule)
}

// ---------------------------------------------------------------------------------------------

// Commands
// ---------------------------------------------------------------------------------------------

/// Options of `mudpen plan` and `mudpen bore`.
#[derive(Debug, Clone, Copy)]
pub struct PlanOptions {
    /// Write `plots/profile.svg` and `plots/plan_view.svg`.
    pub plots: bool,
}

/// A planned wreck: everything `mudpen plan` computes, before anything is written.
///
/// ```
/// use mudpen_io::wreck::{parse_wreck, plan_wreck};
///
/// let wreck = parse_wreck(
///     r#"
///     [plate]
///     guiding_angle_deg = 30.0
///     [seabed]
///     soil = "paper-a"
///     [hull]
///     kind = "box"
///     centre_north_m = 12.0
///     beam_m = 6.0
///     keel_tvd_m = 1.5
///     bilge_radius_m = 1.0
///     [entry]
///     inclination_deg = 70.0
///     [exit]
///     kind = "pit"
///     north_m = 24.0
///     tvd_m = 1.0
///     tolerance_m = 1.0
///     [constraints]
///     clearance_m = 0.5
///     min_bend_radius_m = 10.0
///     max_stages = 12
///     propulsion_min_n = 1500.0
///     propulsion_max_n = 3500.0
///     "#,
/// )
/// .unwrap();
/// let planned = plan_wreck(&wreck).unwrap();
/// // the verdict and the margins are values: nothing is written
/// let r = &planned.result;
/// assert_eq!(r.feasible, planned.plan.report.feasible);
/// if r.feasible {
///     assert!(r.clearance_margin_m.unwrap() >= 0.0);
///     assert!(r.exit_margin_m >= 0.0);
/// }
/// assert_eq!(r.stages, planned.plan.report.schedule.len());
/// ```
#[derive(Debug, Clone)]
pub struct WreckPlan {
    /// The planner's answer: the best schedule found, its dense run and assessment, the bounds.
    pub plan: Plan,
    /// What `plan.json` holds: the verdict, the margins and the certificate.
    pub result: ResultJson,
}

/// Plans `w` ([`ValidWreckSpec::plan`]) and measures the answer. Pure: no I/O. An infeasible
/// plan is a value, not an error: its result says why, with margins.
pub fn plan_wreck(w: &WreckScenario) -> Result<WreckPlan, StageError> {
    let t0 = Instant::now();
    let plan = w.spec.plan()?;
    let elapsed = t0.elapsed().as_secs_f64();
    let mut result = ResultJson::from_report("plan", w.title.clone(), &w.spec, &plan.report);
    result.candidates = Some(plan.candidates);
    result.bounds = Some(BoundsJson::from_plan(&w.spec, &plan));
    result.stages_lower_bound = Some(plan.bounds.stages_lower_bound);
    result.planning_time_s = Some(elapsed);
    Ok(WreckPlan { plan, result })
}

impl WreckPlan {
    /// The files of `mudpen plan`: `plan.json`, `schedule.csv`, `path.csv`, `survey.csv`,
    /// `hull.csv` and, with `plots`, the side profile and the plan view.
    pub fn files(&self, w: &WreckScenario, plots: bool) -> Result<WreckFiles> {
        WreckFiles::render(
            "plan.json",
            &self.result,
            w,
            &self.plan.report.run,
            None,
            plots,
        )
    }
}

/// A replayed schedule: everything `mudpen bore` computes, before anything is written.
#[derive(Debug, Clone)]
pub struct WreckBore {
    /// The schedule's dense run and its assessment.
    pub report: BoreReport,
    /// What `bore.json` holds: the verdict and the margins.
    pub result: ResultJson,
}

/// Replays `schedule` for `w` ([`replay`]) and measures it. Pure: no I/O.
pub fn bore_wreck(w: &WreckScenario, schedule: &[BoreStage]) -> Result<WreckBore, StageError> {
    let report = replay(&w.spec, schedule)?;
    let result = ResultJson::from_report("bore", w.title.clone(), &w.spec, &report);
    Ok(WreckBore { report, result })
}

impl WreckBore {
    /// The files of `mudpen bore`: `bore.json` and the rest as [`WreckPlan::files`].
    pub fn files(&self, w: &WreckScenario, plots: bool) -> Result<WreckFiles> {
        WreckFiles::render("bore.json", &self.result, w, &self.report.run, None, plots)
    }
}

/// `mudpen plan WRECK.toml --out DIR`: plans a schedule ([`plan_wreck`]) and writes its files
/// ([`WreckPlan::files`]) under `out`.
///
/// An infeasible plan is not an error: its files are written (the best schedule found) and
/// `plan.json` says why, with margins. The planner searches on stage-end positions and judges
/// its choice on the dense run's stations ([`BoreReport::assess`]).
pub fn plan_command(wreck_toml: &Path, out: &Path, opts: &PlanOptions) -> Result<WreckPlan> {
    let w = crate::app::load_as(wreck_toml, crate::app::InputKind::Wreck, load_wreck)?;
    let p = plan_wreck(&w).with_context(|| format!("planning {}", wreck_toml.display()))?;
    p.files(&w, opts.plots)?.write(out)?;
    Ok(p)
}

/// `mudpen bore WRECK.toml --schedule schedule.csv --out DIR`: replays a schedule through the
/// simulator ([`bore_wreck`]) and writes `bore.json` (the measures of `plan.json`, with
/// `feasible` evaluated against the constraints), `schedule.csv` (with the replay's MDs and
/// deflections), `path.csv`, `survey.csv`, `hull.csv` and the plots under `out`. Both inputs
/// are validated before anything is simulated or written.
pub fn bore_command(
    wreck_toml: &Path,
    schedule_csv: &Path,
    out: &Path,
    opts: &PlanOptions,
) -> Result<WreckBore> {
    let w = crate::app::load_as(wreck_toml, crate::app::InputKind::Wreck, load_wreck)?;
    let schedule = load_schedule(schedule_csv)?;
    let b = bore_wreck(&w, &schedule)
        .with_context(|| format!("simulating {}", schedule_csv.display()))?;
    b.files(&w, opts.plots)?.write(out)?;
    Ok(b)
}

#[cfg(test)]
mod tests;
