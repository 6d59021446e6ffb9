//! `mudpen replan WRECK.toml --done done.csv --survey survey.csv --out DIR`: what to do next on
//! a job in progress.
//!
//! Inputs:
//! - the wreck file (the nominal seabed, the hull, the exit and the constraints);
//! - `done.csv`: the stages executed so far, in `schedule.csv`'s columns (the MD and
//!   deflection columns may be left out or left as planned: they are not read);
//! - `survey.csv`: the survey stations measured so far, columns `md_m`, `inc_deg`, `azi_deg`
//!   (`survey.csv` of `mudpen plan`/`bore` is accepted as it is: its other columns are
//!   ignored). Inclination and azimuth are those of the hole (the path of G), the convention
//!   of `mudpen plan`'s `survey.csv`. The last station is taken at the bit, after the last
//!   executed stage. A first station at MD 0 is the entry (the launch frame); without one the
//!   entry is added.
//!
//! What it does:
//! 1. **checks** the survey against the executed stages ([`check_survey`]) and refuses, with
//!    the row and the values, an MD that goes backwards, a survey that ends far from the MD
//!    the executed stages reach, or a turn between two stations that neither the executed
//!    steer stages nor the survey tool's noise can explain;
//! 2. **estimates** the bit's pose by minimum curvature with its first-order uncertainty
//!    ([`mudpen_core::mwd::estimate`]);
//! 3. **updates the seabed**: each executed steer stage's observed advance (the tally) and
//!    deflection (the survey before and after it) refit per-layer strength factors
//!    ([`mudpen_core::learning::fit`]);
//! 4. **re-plans the rest** from the estimated pose on the updated seabed, within the stages
//!    left ([`mudpen_core::planner::plan_from`]), after the executed steer stages as observed
//!    in step 3 (MD span and deflection, [`SteerSpan`]): the bend limit holds across the
//!    junction, the first steers of the rest sharing their bend window with the steers just
//!    executed. With `--remainder` (the rest of the schedule
//!    in hand, e.g. the previous plan's `schedule.csv` without the stages done) it first
//!    judges that remainder from the estimate on the whole bore
//!    ([`mudpen_core::planner::remainder_feasible`]) and keeps it if it still meets every
//!    constraint (for a seabed exit, give the final drill past the seabed, as the planner
//!    schedules it: a final drill cut at the seabed on the old prediction usually stops
//!    short of it from the new estimate); otherwise it **repairs** it ([`ValidWreckSpec::repair_from`]: the same
//!    stages with the tangent, a toolface offset and the final drill re-solved) and runs the
//!    full search only when the judge refuses the repair. An infeasible search answer never
//!    replaces a feasible remainder ([`mudpen_core::ensemble::choose_remainder`]).
//!
//! Outputs, each written atomically: `pose.json` (the estimate with its standard deviations,
//! the updated seabed with each factor's interval, the next stage), and the files of
//! `mudpen plan` for the remainder: `plan.json` (measures of the remainder), `schedule.csv`
//! (the remainder, its stages numbered on from the executed ones, so the next stage's row
//! is the "stage k of n" printed, MDs continuing the job's), `path.csv`/`survey.csv` (the bore
//! so far as estimated from the survey, its stations numbered with the executed stage their
//! MD falls in, then the planned rest), `hull.csv` and `plots/{profile,plan_view}.svg` (the
//! bore drilled so far, the estimated bit with its 2σ uncertainty, and the planned rest, each
//! drawn in its own style).

use std::path::Path;

use anyhow::{bail, Context, Result};
use mudpen_core::bore::{
    BoreRun, BoreStage, BoreStation, Detail, StationKind, SteerSpan, Surfacing,
};
use mudpen_core::ensemble::{estimated_pose, next_remainder, Next, Taken};
use mudpen_core::learning::{fit, LearningOptions, Observation, SoilFactors};
use mudpen_core::mwd::{estimate, PoseEstimate, SurveyTool};
use mudpen_core::planner::{
    as_drilled, remainder_feasible, BoreReport, PlanMargins, SoFar, ValidWreckSpec, WreckSpec,
};
use mudpen_core::stats::Z95;
use mudpen_core::survey::{self, dogleg_rad, minimum_curvature, Position, Station};
use serde::Serialize;

use crate::wreck::figures::JobSoFar;
use crate::wreck::{load_schedule, load_wreck, ResultJson, WreckFiles, SURVEY_COLUMNS};

/// Options of `mudpen replan`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplanOptions {
    /// Draw the figures.
    pub plots: bool,
    /// The survey tool that measured `survey.csv` (its noise sets the checks and the
    /// uncertainty).
    pub tool: SurveyTool,
    /// Update the seabed from the executed steer stages (`None`: plan on the nominal one).
    pub learning: Option<LearningOptions>,
    /// How far inside the true constraints the re-plan aims (those of the ensemble's
    /// closed loop by default).
    pub margins: PlanMargins,
}

impl Default for ReplanOptions {
    fn default() -> Self {
        Self {
            plots: true,
            tool: SurveyTool::default(),
            learning: Some(LearningOptions::default()),
            margins: PlanMargins::default(),
        }
    }
}

/// Parses a survey CSV: `md_m`, `inc_deg` and `azi_deg` are required; the other columns of
/// `mudpen plan`'s `survey.csv` are allowed and ignored. Errors name the row and the column.
pub fn parse_survey(text: &str) -> Result<Vec<Station>> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let header = rdr.headers().context("survey header")?.clone();
    let mut col = [None; 3];
    for (i, name) in header.iter().enumerate() {
        match ["md_m", "inc_deg", "azi_deg"]
            .iter()
            .position(|c| *c == name)
        {
            Some(k) => {
                if col[k].is_some() {
                    bail!("header: column `{name}` appears twice");
                }
                col[k] = Some(i);
            }
            None if SURVEY_COLUMNS.contains(&name) => {}
            None => bail!(
                "header: unknown column `{name}` (expected md_m, inc_deg, azi_deg; the other \
                 columns of a plan's survey.csv are ignored)"
            ),
        }
    }
    let names = ["md_m", "inc_deg", "azi_deg"];
    let col: Vec<usize> = col
        .iter()
        .zip(names)
        .map(|(c, n)| c.ok_or_else(|| anyhow::anyhow!("header: missing column `{n}`")))
        .collect::<Result<_>>()?;
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let row = i + 1;
        let rec = rec.with_context(|| format!("row {row}"))?;
        let mut v = [0.0; 3];
        for (k, c) in col.iter().enumerate() {
            let s = rec.get(*c).unwrap_or("");
            v[k] = match s.parse::<f64>() {
                Ok(x) if x.is_finite() => x,
                _ => bail!(
                    "row {row}, column {} = \"{s}\": expected a finite number",
                    names[k]
                ),
            };
        }
        if !(0.0..=180.0).contains(&v[1]) {
            bail!(
                "row {row}, column inc_deg = {}: expected an inclination in [0, 180] degrees",
                v[1]
            );
        }
        if v[0] < 0.0 {
            bail!("row {row}, column md_m = {}: expected an MD >= 0 m", v[0]);
        }
        out.push(Station {
            md_m: v[0],
            inc_rad: v[1].to_radians(),
            azi_rad: v[2].to_radians(),
        });
    }
    if out.is_empty() {
        bail!("no stations: expected at least the station at the bit");
    }
    Ok(out)
}

/// The survey with the entry as its first station (the launch frame: a station at MD 0 is
/// replaced by it after checking that it agrees within the tool's noise).
fn with_entry(w: &WreckSpec, survey: &[Station], tool: &SurveyTool) -> Result<Vec<Station>> {
    let entry = Station {
        md_m: 0.0,
        inc_rad: w.bore.entry_inc_rad,
        azi_rad: w.bore.entry_azi_rad,
    };
    let mut out = vec![entry];
    let mut rest = survey;
    if let Some(first) = survey.first() {
        if first.md_m == 0.0 {
            let turn = dogleg_rad(&entry, first);
            let lim = 5.0 * (2f64).sqrt() * tool.inclination_sd_rad.max(tool.azimuth_sd_rad) + 1e-9;
            if turn > lim {
                bail!(
                    "row 1: the station at MD 0 (inc {:.2}°, azi {:.2}°) is {:.2}° from the \
                     entry (inc {:.2}°, azi {:.2}°): more than the survey tool's noise allows \
                     ({:.2}°)",
                    first.inc_rad.to_degrees(),
                    first.azi_rad.to_degrees(),
                    turn.to_degrees(),
                    entry.inc_rad.to_degrees(),
                    entry.azi_rad.to_degrees(),
                    lim.to_degrees()
                );
            }
            rest = &survey[1..];
        }
    }
    out.extend_from_slice(rest);
    Ok(out)
}

/// Checks a survey (entry first, as the entry-first survey gives it; row r of the file is index
/// r − 1 + `offset`) against the executed stages replayed on the nominal seabed (`nominal`,
/// dense). Refuses:
/// - an MD below the previous station's;
/// - a last MD farther from the replay's end than the steer stages' uncertain advance allows
///   (half of their predicted advance, plus 5 cm and 5 σ of the tally);
/// - a turn between consecutive stations beyond 5 σ of the tool's noise (both stations'),
///   plus, where the interval overlaps an executed steer stage's MD range (widened by the
///   MD tolerance), that stage's largest plausible turn: the guiding angle plus twice its
///   predicted deflection plus 5°.
pub fn check_survey(
    w: &WreckSpec,
    stations: &[Station],
    offset: usize,
    nominal: &BoreRun,
    tool: &SurveyTool,
) -> Result<()> {
    let row = |k: usize| k + 1 - offset;
    for k in 1..stations.len() {
        if stations[k].md_m < stations[k - 1].md_m {
            bail!(
                "row {}: md_m = {} goes backwards (the station before is at {} m): the survey \
                 contradicts the executed stages",
                row(k),
                stations[k].md_m,
                stations[k - 1].md_m
            );
        }
    }
    let steer_advance: f64 = nominal
        .stages
        .iter()
        .filter(|r| matches!(r.stage, BoreStage::Steer { .. }))
        .map(|r| r.md_end_m - r.md_start_m)
        .sum();
    let md_tol = 0.5 * steer_advance + 0.05 + 5.0 * tool.md_sd_m;
    let last = stations.last().expect("the entry");
    if (last.md_m - nominal.end.md_m).abs() > md_tol && stations.len() > 1 {
        bail!(
            "row {}: the survey ends at md_m = {} but the executed stages reach about {:.3} m \
             (more than {:.3} m away): the survey contradicts done.csv",
            row(stations.len() - 1),
            last.md_m,
            nominal.end.md_m,
            md_tol
        );
    }
    let alpha = w.bore.plate.guiding_angle_rad;
    let noise = 5.0 * (2f64).sqrt() * tool.inclination_sd_rad.hypot(tool.azimuth_sd_rad);
    for k in 1..stations.len() {
        let (a, b) = (&stations[k - 1], &stations[k]);
        let steer_turn: f64 = nominal
            .stages
            .iter()
            .filter(|r| matches!(r.stage, BoreStage::Steer { .. }))
            .filter(|r| r.md_start_m - md_tol <= b.md_m && a.md_m <= r.md_end_m + md_tol)
            .map(|r| alpha + 2.0 * r.deflection_rad.abs() + 5f64.to_radians())
            .sum();
        let allowed = noise + steer_turn + 1e-9;
        let turn = dogleg_rad(a, b);
        if turn > allowed {
            bail!(
                "rows {}-{}: the hole turns {:.2}° between md_m = {} and {} (inc {:.2}° → \
                 {:.2}°, azi {:.2}° → {:.2}°), but the executed stages there and the survey \
                 tool's noise allow at most {:.2}°: the survey contradicts done.csv",
                row(k - 1).max(1),
                row(k),
                turn.to_degrees(),
                a.md_m,
                b.md_m,
                a.inc_rad.to_degrees(),
                b.inc_rad.to_degrees(),
                a.azi_rad.to_degrees(),
                b.azi_rad.to_degrees(),
                allowed.to_degrees()
            );
        }
    }
    Ok(())
}

/// The observed steer stages of `done` in the survey (entry first): walking the stages
/// along the survey's MD, a drill stage ends at its length exactly (the tally); a steer
/// stage's end is the surveyed MD nearest to its predicted end (from the estimated start,
/// on the nominal seabed) within (start, start + 3 × predicted advance]. Its observed
/// deflection is the dogleg between the first station at its start and the last station at
/// its end (the bit axis on both sides), its advance the MD between them.
pub fn observations(
    w: &WreckSpec,
    done: &[BoreStage],
    stations: &[Station],
    tool: &SurveyTool,
) -> Result<Vec<Observation>> {
    let mut out = Vec::new();
    let mut md = 0.0;
    let eps = 1e-6;
    for stage in done {
        match *stage {
            BoreStage::Drill { length_m } => md += length_m,
            BoreStage::Steer { .. } => {
                let Some(i0) = stations.iter().position(|s| s.md_m >= md - eps) else {
                    break;
                };
                let upto: Vec<Station> = stations[..=i0].to_vec();
                let e =
                    estimate(w.bore.entry_m, &upto, tool).context("estimating a stage start")?;
                let start = estimated_pose(&PoseEstimate { md_m: md, ..e });
                let run =
                    mudpen_core::bore::run_bore_from(&w.bore, &start, &[*stage], Detail::StageEnds)
                        .context("predicting an executed steer stage")?;
                let adv = run.end.md_m - md;
                let target = md + adv;
                let end = stations
                    .iter()
                    .filter(|s| s.md_m > md + eps && s.md_m <= md + 3.0 * adv.max(0.01))
                    .map(|s| s.md_m)
                    .min_by(|a, b| (a - target).abs().total_cmp(&(b - target).abs()));
                let Some(end_md) = end else {
                    md = target;
                    continue;
                };
                let i1 = stations
                    .iter()
                    .rposition(|s| (s.md_m - end_md).abs() <= eps)
                    .expect("the station found above");
                out.push(Observation {
                    start,
                    stage: *stage,
                    deflection_rad: dogleg_rad(&stations[i0], &stations[i1]),
                    advance_m: end_md - md,
                });
                md = end_md;
            }
        }
    }
    Ok(out)
}

/// One layer of the updated seabed in `pose.json`.
#[derive(Debug, Clone, Serialize)]
pub struct LayerJson {
    /// Layer index (0 = top).
    pub layer: usize,
    /// Depth of the layer's top, m.
    pub top_depth_m: f64,
    /// Fitted strength factor k (on cohesion and unit weight).
    pub factor: f64,
    /// Standard deviation of ln k.
    pub ln_sd: f64,
    /// 95 % interval of k: k·exp(∓1.96 sd).
    pub factor_ci95: [f64; 2],
    /// Observed steer stages that informed the layer.
    pub observations: usize,
    /// The updated cohesion, Pa.
    pub cohesion_pa: f64,
    /// The updated unit weight, N/m³.
    pub unit_weight_n_m3: f64,
}

/// `pose.json`.
#[derive(Debug, Clone, Serialize)]
pub struct PoseJson {
    /// `"replan"`.
    pub command: &'static str,
    /// Stages executed (rows of `done.csv`).
    pub done_stages: usize,
    /// Stages left in the budget.
    pub stages_left: usize,
    /// Survey stations read (with the entry).
    pub survey_stations: usize,
    /// The estimated MD (the last station's), m.
    pub md_m: f64,
    /// The estimated position, (north, east, TVD) m.
    pub position_m: [f64; 3],
    /// Standard deviations of the position, m.
    pub position_sd_m: [f64; 3],
    /// Covariance of the position, m², row by row.
    pub position_cov_m2: [[f64; 3]; 3],
    /// The estimated inclination, degrees.
    pub inc_deg: f64,
    /// The estimated azimuth, degrees.
    pub azi_deg: f64,
    /// The survey tool assumed.
    pub survey_tool: serde_json::Value,
    /// Whether the seabed was updated from the executed stages.
    pub learning: bool,
    /// The margins the rest was planned within (the shares of the exit tolerance and of the
    /// bend limit's curvature).
    pub margins: serde_json::Value,
    /// The seabed the rest was planned on.
    pub seabed: Vec<LayerJson>,
    /// Whether the re-planned remainder meets every constraint.
    pub feasible: bool,
    /// With `--remainder`: what became of the remainder in hand ("kept": it still meets
    /// every constraint; "repaired"; "searched": the full search re-planned it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remainder_in_hand: Option<&'static str>,
    /// The next stage's command, as printed.
    pub next_command: String,
}

/// What `mudpen replan` found.
#[derive(Debug, Clone)]
pub struct ReplanReport {
    /// The estimated pose.
    pub estimate: PoseEstimate,
    /// The fitted seabed factors.
    pub factors: SoilFactors,
    /// The re-planned remainder, measured from the estimated pose.
    pub remainder: BoreReport,
    /// Candidate schedules simulated: the full search's, or the repair's shots (0 for a
    /// remainder kept as it was).
    pub candidates: usize,
    /// With a remainder in hand: whether it was "kept", "repaired" or "searched".
    pub remainder_in_hand: Option<&'static str>,
    /// Stages executed.
    pub done: usize,
    /// The next stage's command on one line.
    pub next_command: String,
}

/// The one-line command of the next stage (`stage` is its 0-based index in the whole job).
pub fn command_line(next: Option<&BoreStage>, stage: usize, total: usize) -> String {
    match next {
        None => "next: nothing: no stage left to drill".to_owned(),
        Some(BoreStage::Steer {
            toolface_rad,
            propulsion_n,
        }) => format!(
            "next: stage {} of {total}: steer at toolface {:.1} deg with propulsion {:.0} N",
            stage + 1,
            toolface_rad.to_degrees(),
            propulsion_n
        ),
        Some(BoreStage::Drill { length_m }) => format!(
            "next: stage {} of {total}: drill {:.3} m",
            stage + 1,
            length_m
        ),
    }
}

/// The two CSV inputs of `mudpen replan`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CsvKind {
    /// Stages (`--done`, `--remainder`): `schedule.csv`'s columns.
    Schedule,
    /// Survey stations (`--survey`): `md_m`, `inc_deg`, `azi_deg`.
    Survey,
}

impl CsvKind {
    /// What the header of `text` (after its `#` comments) looks like, if either.
    fn of(text: &str) -> Option<Self> {
        let header = text.lines().map(str::trim).find(|l| !l.starts_with('#'))?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols.contains(&"md_m") && cols.contains(&"inc_deg") {
            Some(Self::Survey)
        } else if cols.contains(&"kind") && cols.contains(&"drill_length_m") {
            Some(Self::Schedule)
        } else {
            None
        }
    }
}

/// `err` loading `path` as `expected`; when the file is the other kind of input (`--done` and
/// `--survey` swapped), the error says so first.
fn swapped(err: anyhow::Error, path: &Path, expected: CsvKind) -> anyhow::Error {
    let found = std::fs::read_to_string(path)
        .ok()
        .and_then(|t| CsvKind::of(&t));
    match found {
        Some(CsvKind::Survey) if expected == CsvKind::Schedule => err.context(format!(
            "{}: this is a survey (md_m, inc_deg, azi_deg): pass it as --survey, and the \
             stages drilled as --done",
            path.display()
        )),
        Some(CsvKind::Schedule) if expected == CsvKind::Survey => err.context(format!(
            "{}: this is a schedule of stages: pass it as --done, and the survey stations as \
             --survey",
            path.display()
        )),
        _ => err,
    }
}

/// `mudpen replan` (see the module doc). Every input is checked before anything is written.
/// `remainder_csv`: the rest of the schedule in hand (`schedule.csv`'s columns), to keep or
/// repair before searching.
pub fn replan_command(
    wreck_toml: &Path,
    done_csv: &Path,
    survey_csv: &Path,
    remainder_csv: Option<&Path>,
    out: &Path,
    opts: &ReplanOptions,
) -> Result<ReplanReport> {
    opts.tool.validate("survey_tool")?;
    opts.margins.validate("margins")?;
    if std::fs::read_to_string(wreck_toml).is_ok_and(|t| crate::site::is_wire_toml(&t)) {
        return crate::site::replan::replan_wire_command(
            wreck_toml,
            done_csv,
            survey_csv,
            remainder_csv,
            out,
            opts,
        );
    }
    let w = crate::app::load_as(wreck_toml, crate::app::InputKind::Wreck, load_wreck)?;
    let inputs = ReplanInputs::load(done_csv, survey_csv, remainder_csv)?;
    let r = replan_in(&w.spec, inputs, opts)?;
    let mut json = ResultJson::from_report("replan", w.title.clone(), &r.view, &r.rest);
    json.candidates = Some(r.candidates);
    let job = JobSoFar {
        stations: r.drilled_stations,
        bit_m: [r.est.position_m.x, r.est.position_m.y, r.est.position_m.z],
        bit_sd_m: r.est.position_sd_m(),
    };
    let files = WreckFiles::render("plan.json", &json, &w, &r.run, Some(&job), opts.plots)?;
    let pose = r.pose_json(opts, &r.est);
    let pose_bytes = crate::output::json_bytes(&pose)?;
    files.write(out)?;
    crate::output::write_atomic(&out.join("pose.json"), &pose_bytes)?;
    Ok(r.report(r.est))
}

/// The CSV inputs of `mudpen replan`, read and parsed (not yet checked against the job).
pub(crate) struct ReplanInputs<'a> {
    /// `--done`.
    pub(crate) done: Vec<BoreStage>,
    /// `--remainder`.
    pub(crate) in_hand: Option<Vec<BoreStage>>,
    /// `--survey`, as written.
    pub(crate) survey: Vec<Station>,
    /// The `--done` file, for messages.
    pub(crate) done_csv: &'a Path,
    /// The `--survey` file, for messages.
    pub(crate) survey_csv: &'a Path,
}

impl<'a> ReplanInputs<'a> {
    /// Reads the stages done, the remainder in hand and the survey; a `--done` and a
    /// `--survey` given the other's file are named as swapped.
    pub(crate) fn load(
        done_csv: &'a Path,
        survey_csv: &'a Path,
        remainder_csv: Option<&Path>,
    ) -> Result<Self> {
        let done = load_schedule(done_csv).map_err(|e| swapped(e, done_csv, CsvKind::Schedule))?;
        let in_hand = remainder_csv.map(load_schedule).transpose()?;
        let text = crate::config::read_utf8(survey_csv)
            .with_context(|| format!("cannot read {}", survey_csv.display()))?;
        let survey = parse_survey(&text)
            .with_context(|| survey_csv.display().to_string())
            .map_err(|e| swapped(e, survey_csv, CsvKind::Survey))?;
        Ok(Self {
            done,
            in_hand,
            survey,
            done_csv,
            survey_csv,
        })
    }
}

/// A re-plan of the rest of a job in the 2D job's frame ([`replan_in`]).
pub(crate) struct Replanned {
    /// The estimated pose.
    pub(crate) est: PoseEstimate,
    /// The fitted seabed factors.
    pub(crate) factors: SoilFactors,
    /// The job on the updated seabed.
    pub(crate) view: ValidWreckSpec,
    /// The rest, measured from the estimate.
    pub(crate) rest: BoreReport,
    /// The bore so far as the survey puts it, then the planned rest (its stages numbered on).
    pub(crate) run: BoreRun,
    /// How many of `run`'s stations are the survey's.
    pub(crate) drilled_stations: usize,
    /// Candidates simulated.
    pub(crate) candidates: usize,
    /// "kept", "repaired" or "searched", with a remainder in hand.
    pub(crate) remainder_in_hand: Option<&'static str>,
    /// Stages done, stages left and the survey's stations (the entry included).
    pub(crate) counts: (usize, usize, usize),
    /// The next stage's command.
    pub(crate) next_command: String,
}

impl Replanned {
    /// `pose.json`, with the estimate `est` (the frame's, or the site's for a wire).
    pub(crate) fn pose_json(&self, opts: &ReplanOptions, est: &PoseEstimate) -> PoseJson {
        pose_json(
            opts,
            self.counts,
            est,
            seabed_json(&self.view, &self.factors),
            (self.rest.feasible, self.remainder_in_hand),
            self.next_command.clone(),
        )
    }

    /// The command's report, with the estimate `est` and the verdict of `feasible`.
    pub(crate) fn report(&self, est: PoseEstimate) -> ReplanReport {
        ReplanReport {
            estimate: est,
            factors: self.factors.clone(),
            remainder: self.rest.clone(),
            candidates: self.candidates,
            remainder_in_hand: self.remainder_in_hand,
            done: self.counts.0,
            next_command: self.next_command.clone(),
        }
    }
}

/// Steps 1-4 of the module doc on the job `spec` (its frame is the survey's): the checks, the
/// estimate, the updated seabed (under `spec`'s mudline and layer horizons) and the rest.
pub(crate) fn replan_in(
    spec: &ValidWreckSpec,
    inputs: ReplanInputs,
    opts: &ReplanOptions,
) -> Result<Replanned> {
    let ReplanInputs {
        done,
        in_hand,
        survey,
        done_csv,
        survey_csv,
    } = inputs;
    if done.len() > spec.max_stages {
        bail!(
            "{}: {} stages done, more than constraints.max_stages = {}",
            done_csv.display(),
            done.len(),
            spec.max_stages
        );
    }
    let stations =
        with_entry(spec, &survey, &opts.tool).with_context(|| survey_csv.display().to_string())?;
    let offset = usize::from(survey[0].md_m != 0.0);
    let nominal = spec
        .bore()
        .run(&done, Detail::Stations)
        .with_context(|| format!("replaying {}", done_csv.display()))?;
    check_survey(spec, &stations, offset, &nominal, &opts.tool)
        .with_context(|| survey_csv.display().to_string())?;
    let est = estimate(spec.bore.entry_m, &stations, &opts.tool)
        .with_context(|| survey_csv.display().to_string())?;
    // the executed steer stages as the survey observes them: what the seabed is fitted to,
    // and the steers whose bend window the rest's first steers share
    let obs = observations(spec, &done, &stations, &opts.tool)?;
    let steers: Vec<SteerSpan> = obs.iter().map(drilled_steer).collect();
    let factors = match &opts.learning {
        Some(l) => fit(&spec.bore, &obs, l).context("fitting the seabed to the executed stages")?,
        None => SoilFactors::nominal(spec.bore.layers.len(), &LearningOptions::default()),
    };
    let mut view = spec.spec().clone();
    view.bore.layers = factors.layers(&spec.bore.layers);
    // the seabed's geometry (a gridded mudline, the layers' horizons) is surveyed: kept
    let view = ValidWreckSpec::new(view)
        .and_then(|v| v.with_mudline(spec.bore().mudline().clone()))
        .and_then(|v| v.with_horizons(spec.bore().horizons().clone()))
        .context("the updated seabed")?;
    let start = estimated_pose(&est);
    let left = spec.max_stages - done.len();

    // the bore so far as the survey puts it
    let positions = minimum_curvature(Position::from(spec.bore.entry_m), &stations)
        .context("positions of the survey")?;
    let so_far = surveyed_stations(&stations, &positions, &nominal, done.len());
    let whole = SoFar {
        stations: &so_far,
        steers: &steers,
    };
    let (rest, candidates, remainder_in_hand) =
        keep_repair_or_search(&view, &opts.margins, &start, in_hand, left, whole)
            .context("re-planning the rest of the job")?;
    let next_command = command_line(
        rest.schedule.first(),
        done.len(),
        done.len() + rest.schedule.len(),
    );
    // the bore so far, then the planned rest, its stages numbered on from the executed ones
    let drilled_stations = so_far.len();
    let shift = done.len();
    let run = job_run(so_far, &rest.run, shift);
    Ok(Replanned {
        est,
        factors,
        view,
        rest,
        run,
        drilled_stations,
        candidates,
        remainder_in_hand,
        counts: (done.len(), left, stations.len()),
        next_command,
    })
}

/// pose.json: where the bit is estimated to be, with what the re-plan used and decided.
/// `counts` are the stages done, the stages left and the survey's stations; `verdict` is
/// whether the rest is feasible and whether it was the remainder in hand.
fn pose_json(
    opts: &ReplanOptions,
    (done_stages, stages_left, survey_stations): (usize, usize, usize),
    est: &PoseEstimate,
    seabed: Vec<LayerJson>,
    (feasible, remainder_in_hand): (bool, Option<&'static str>),
    next_command: String,
) -> PoseJson {
    let sd = est.position_sd_m();
    let c = est.position_cov_m2;
    PoseJson {
        command: "replan",
        done_stages,
        stages_left,
        survey_stations,
        md_m: est.md_m,
        position_m: [est.position_m.x, est.position_m.y, est.position_m.z],
        position_sd_m: sd,
        position_cov_m2: [0, 1, 2].map(|r| [c[(r, 0)], c[(r, 1)], c[(r, 2)]]),
        inc_deg: est.inc_rad.to_degrees(),
        azi_deg: est.azi_rad.to_degrees(),
        survey_tool: serde_json::json!({
            "inclination_sd_deg": opts.tool.inclination_sd_rad.to_degrees(),
            "azimuth_sd_deg": opts.tool.azimuth_sd_rad.to_degrees(),
            "md_sd_m": opts.tool.md_sd_m,
        }),
        learning: opts.learning.is_some(),
        margins: serde_json::json!({
            "exit_tolerance_share": opts.margins.exit_tolerance_share,
            "bend_curvature_share": opts.margins.bend_curvature_share,
        }),
        seabed,
        feasible,
        remainder_in_hand,
        next_command,
    }
}

/// The survey's stations as bore stations, each in the executed stage its MD falls in on the
/// nominal replay `nominal` of the `done` stages.
fn surveyed_stations(
    stations: &[Station],
    positions: &[Position],
    nominal: &BoreRun,
    done: usize,
) -> Vec<BoreStation> {
    stations
        .iter()
        .zip(positions)
        .enumerate()
        .map(|(i, (s, p))| {
            let t = survey::tangent(s.inc_rad, s.azi_rad);
            // the executed stage the station's MD falls in, on the nominal replay
            let stage = nominal
                .stages
                .iter()
                .position(|r| s.md_m <= r.md_end_m + 1e-6)
                .unwrap_or(done.saturating_sub(1));
            BoreStation {
                md_m: s.md_m,
                position_m: (*p).into(),
                tangent: t,
                axis: t,
                stage,
                toolface_rad: None,
                kind: if i == 0 {
                    StationKind::Entry
                } else {
                    StationKind::Drill
                },
            }
        })
        .collect()
}

/// The bore so far (`so_far`), then the planned rest `rest`, its stages numbered on by
/// `shift` (the executed stages).
fn job_run(so_far: Vec<BoreStation>, rest: &BoreRun, shift: usize) -> BoreRun {
    let mut combined = so_far;
    combined.extend(rest.stations[1..].iter().map(|s| BoreStation {
        stage: s.stage + shift,
        ..*s
    }));
    BoreRun {
        stations: combined,
        stages: rest
            .stages
            .iter()
            .cloned()
            .map(|mut r| {
                r.index += shift;
                r
            })
            .collect(),
        end: rest.end,
        surfaced: rest.surfaced.map(|s| Surfacing {
            stage: s.stage + shift,
            ..s
        }),
    }
}

/// The updated seabed of `pose.json`: each layer's factor with its interval.
fn seabed_json(view: &ValidWreckSpec, factors: &SoilFactors) -> Vec<LayerJson> {
    view.bore
        .layers
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let k = factors.factors[i];
            let s = factors.ln_sd[i];
            LayerJson {
                layer: i,
                top_depth_m: l.top_depth_m,
                factor: k,
                ln_sd: s,
                factor_ci95: [k * (-Z95 * s).exp(), k * (Z95 * s).exp()],
                observations: factors.observations[i],
                cohesion_pa: l.soil.cohesion_pa,
                unit_weight_n_m3: l.soil.unit_weight_n_m3,
            }
        })
        .collect()
}

/// An observed steer stage as the bend measure sees it: from its start's MD over its observed
/// advance, with its observed deflection.
pub fn drilled_steer(o: &Observation) -> SteerSpan {
    SteerSpan {
        md_start_m: o.start.md_m,
        md_end_m: o.start.md_m + o.advance_m,
        deflection_rad: o.deflection_rad,
    }
}

/// The rest of the job from `start`, re-planned exactly as the ensemble's closed loop does
/// ([`next_remainder`]: within the margins, the remainder in hand `hand`, if any, kept, else
/// repaired, else searched; the true constraints deciding when nothing meets the margins),
/// on the whole bore drilled so far (`so_far`). Returns the remainder measured from
/// `start` on the true constraints (its `feasible` is the judge's verdict on the whole bore),
/// the candidates simulated, and, with a remainder in hand, which of "kept", "repaired" and
/// "searched" it was.
pub fn keep_repair_or_search(
    view: &ValidWreckSpec,
    margins: &PlanMargins,
    start: &mudpen_core::bore::BitPose,
    hand: Option<Vec<BoreStage>>,
    left: usize,
    so_far: SoFar<'_>,
) -> Result<(BoreReport, usize, Option<&'static str>)> {
    let judge = WreckSpec {
        max_stages: left,
        ..view.spec().clone()
    };
    // as drilled, as a plan's schedule (a seabed exit's final drill cut where it comes out),
    // measured on the true constraints
    let measured = |schedule: Vec<BoreStage>, feasible: bool| -> Result<BoreReport> {
        let run = view.bore().run_from(start, &schedule, Detail::Stations)?;
        let mut r = BoreReport::assess_after(&judge, as_drilled(&run), run, so_far.steers);
        r.feasible = feasible;
        Ok(r)
    };
    let given = hand.is_some();
    let hand = hand.unwrap_or_default();
    let next = next_remainder(view, margins, start, &hand, given, true, left, so_far)?;
    let (next, candidates, how) = match next {
        // within the margins is within the constraints
        Next::Kept => return Ok((measured(hand, true)?, 0, Some("kept"))),
        Next::Repaired { schedule, shots } => {
            return Ok((measured(schedule, true)?, shots, Some("repaired")))
        }
        Next::Searched {
            schedule,
            candidates,
            ..
        } => (schedule, candidates, "searched"),
        Next::Decided {
            schedule,
            candidates,
            taken,
        } => {
            let how = match taken {
                Taken::Repair => "repaired",
                Taken::InHand => "kept",
                Taken::Replan | Taken::BestAttempt => "searched",
            };
            (schedule, candidates, how)
        }
    };
    let feasible = remainder_feasible(view, start, &next, left, so_far)?;
    Ok((measured(next, feasible)?, candidates, given.then_some(how)))
}
