//! The output files of `mudpen plan` and `mudpen bore`: path, survey and hull CSVs and `plan.json`.

use super::figures;
use super::format::{finite_or_bail, num};
use super::schedule::schedule_csv;
use super::WreckScenario;
use super::HULL_COLUMNS;
use super::PATH_COLUMNS;
use super::SURVEY_COLUMNS;
use crate::output::ensure_dir;
use crate::output::write_atomic;
use anyhow::Context;
use anyhow::Result;
use mudpen_core::bore::BoreRun;
use mudpen_core::bore::BoreStation;
use mudpen_core::bore::StationKind;
use mudpen_core::planner::BoreReport;
use mudpen_core::planner::ExitKind;
use mudpen_core::planner::HullProfile;
use mudpen_core::planner::Plan;
use mudpen_core::planner::WreckSpec;
use mudpen_core::survey;
use mudpen_core::survey::Station;
use serde::Serialize;
use std::path::Path;
use std::path::PathBuf;

/// One row of `path.csv`: a station of the bore.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathRow {
    /// Measured depth, m.
    pub md_m: f64,
    /// North, m.
    pub north_m: f64,
    /// East, m.
    pub east_m: f64,
    /// TVD, m.
    pub tvd_m: f64,
    /// Inclination of the path tangent, °.
    pub inc_deg: f64,
    /// Azimuth of the path tangent, °.
    pub azi_deg: f64,
    /// The stage's number from 1 (0 for the entry).
    pub stage: usize,
    /// `entry`, `drill`, `steer` or `kink` (the tangent jump at a steer stage's start or end,
    /// at the MD of the row before).
    pub kind: &'static str,
}

/// The rows of `path.csv`, one per station; inc/azi are those of the station's path tangent.
pub fn path_rows(stations: &[BoreStation]) -> Vec<PathRow> {
    stations
        .iter()
        .map(|s| {
            let (inc, azi) = survey::inc_azi(&s.tangent);
            let p = s.position_m;
            PathRow {
                md_m: s.md_m,
                north_m: p.x,
                east_m: p.y,
                tvd_m: p.z,
                inc_deg: inc.to_degrees(),
                azi_deg: azi.to_degrees(),
                // stages from 1; the entry belongs to none (0)
                stage: if s.kind == StationKind::Entry {
                    0
                } else {
                    s.stage + 1
                },
                kind: station_kind(s.kind),
            }
        })
        .collect()
}

/// Renders `path.csv`: the [`path_rows`] with [`PATH_COLUMNS`].
pub fn path_csv(stations: &[BoreStation]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(PATH_COLUMNS)?;
    for (i, r) in path_rows(stations).iter().enumerate() {
        let nums = [r.md_m, r.north_m, r.east_m, r.tvd_m, r.inc_deg, r.azi_deg];
        finite_or_bail(&nums, "station", i)?;
        let mut rec: Vec<String> = nums.iter().map(|v| num(*v)).collect();
        rec.push(r.stage.to_string());
        rec.push(r.kind.to_owned());
        w.write_record(&rec)?;
    }
    w.into_inner().context("flushing path CSV")
}

/// The name of a station's kind in `path.csv`.
pub fn station_kind(k: StationKind) -> &'static str {
    match k {
        StationKind::Entry => "entry",
        StationKind::Drill => "drill",
        StationKind::Steer => "steer",
        StationKind::Kink => "kink",
    }
}

/// The survey of a bore: one [`Station`] per bore station (MD and the path tangent's
/// inclination and azimuth).
pub fn survey_stations(stations: &[BoreStation]) -> Vec<Station> {
    stations
        .iter()
        .map(|s| {
            let (inc_rad, azi_rad) = survey::inc_azi(&s.tangent);
            Station {
                md_m: s.md_m,
                inc_rad,
                azi_rad,
            }
        })
        .collect()
}

/// One row of `survey.csv`: a station in survey terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyRow {
    /// Measured depth, m.
    pub md_m: f64,
    /// Inclination, °.
    pub inc_deg: f64,
    /// Azimuth, °.
    pub azi_deg: f64,
    /// Dogleg severity of the course ending here, °/30 m.
    pub dls_deg_30m: f64,
    /// Toolface of that course, °; `None` for a straight or zero-length course.
    pub toolface_deg: Option<f64>,
    /// The tangent jump at a zero-length course, ° (0 elsewhere).
    pub kink_deg: f64,
}

/// The rows of `survey.csv`, one per station. `dls_deg_30m` and `toolface_deg` are those of the
/// course ending at the station ([`survey::dls_deg_per_30m`], [`survey::toolface_rad`]); a
/// zero course length (the first station, and the tangent jumps at steer-stage starts and
/// ends) has DLS 0, no toolface and its tangent jump in `kink_deg` (0 elsewhere). A straight
/// course has no toolface.
pub fn survey_rows(stations: &[BoreStation]) -> Vec<SurveyRow> {
    let survey = survey_stations(stations);
    survey
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let (dls, tf, kink) = match i.checked_sub(1).map(|j| &survey[j]) {
                None => (0.0, None, 0.0),
                Some(prev) if s.md_m == prev.md_m => {
                    (0.0, None, survey::dogleg_rad(prev, s).to_degrees())
                }
                Some(prev) => (
                    survey::dls_deg_per_30m(prev, s),
                    survey::toolface_rad(prev, s).map(f64::to_degrees),
                    0.0,
                ),
            };
            SurveyRow {
                md_m: s.md_m,
                inc_deg: s.inc_rad.to_degrees(),
                azi_deg: s.azi_rad.to_degrees(),
                dls_deg_30m: dls,
                toolface_deg: tf,
                kink_deg: kink,
            }
        })
        .collect()
}

/// Renders `survey.csv`: the [`survey_rows`] with [`SURVEY_COLUMNS`]; no toolface is an empty
/// field.
pub fn survey_csv(stations: &[BoreStation]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(SURVEY_COLUMNS)?;
    for (i, r) in survey_rows(stations).iter().enumerate() {
        let nums = [
            r.md_m,
            r.inc_deg,
            r.azi_deg,
            r.dls_deg_30m,
            r.toolface_deg.unwrap_or(0.0),
            r.kink_deg,
        ];
        finite_or_bail(&nums, "station", i)?;
        w.write_record([
            num(r.md_m),
            num(r.inc_deg),
            num(r.azi_deg),
            num(r.dls_deg_30m),
            r.toolface_deg.map(num).unwrap_or_default(),
            num(r.kink_deg),
        ])?;
    }
    w.into_inner().context("flushing survey CSV")
}

/// Renders `hull.csv`: the hull profile's points with [`HULL_COLUMNS`].
pub fn hull_csv(hull: &HullProfile) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(HULL_COLUMNS)?;
    for (i, (n, z)) in hull.points.iter().enumerate() {
        finite_or_bail(&[*n, *z], "hull point", i)?;
        w.write_record([num(*n), num(*z)])?;
    }
    w.into_inner().context("flushing hull CSV")
}

/// The content of `plan.json` and `bore.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultJson {
    /// `"plan"` or `"bore"`.
    pub command: &'static str,
    /// The wreck file's title.
    pub title: Option<String>,
    /// Whether every constraint holds.
    pub feasible: bool,
    /// Why, with margins.
    pub reason: String,
    /// Number of stages of the schedule.
    pub stages: usize,
    /// `plan.json` only: the fewest stages of any feasible schedule (a proven bound, the
    /// certificate's `stages_lower_bound`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stages_lower_bound: Option<usize>,
    /// Bore length (final MD), m.
    pub bore_length_m: f64,
    /// Required clearance, m.
    pub clearance_required_m: f64,
    /// Smallest clearance under the hull, m; `null` if the bore never passes under it.
    pub clearance_min_m: Option<f64>,
    /// Distance from the bore's end to the exit target, m.
    pub exit_error_m: f64,
    /// Exit tolerance, m.
    pub exit_tolerance_m: f64,
    /// Largest dogleg severity of the bit axis over the bend window, °/30 m.
    pub max_dls_deg_30m: f64,
    /// Minimum bend radius allowed, m.
    pub min_bend_radius_m: f64,
    /// The bend radius the bore needs, m; `null` for a straight bore.
    pub tightest_radius_m: Option<f64>,
    /// Bend window, m.
    pub bend_window_m: f64,
    /// Largest number of stages allowed.
    pub max_stages: usize,
    /// The bore's end, (north, east, TVD) m.
    pub end_position_m: [f64; 3],
    /// The exit target, (north, east, TVD) m.
    pub exit_target_m: [f64; 3],
    /// `"seabed"` or `"pit"`.
    pub exit_kind: &'static str,
    /// The exit point: where the bore returned to the seabed after the hull (seabed exit), or
    /// the bore's end (pit); `null` when a seabed exit was not reached.
    pub exit_point_m: Option<[f64; 3]>,
    /// Whether the bore reached the seabed (end reason `surfaced` of its last stage).
    pub surfaced: bool,
    /// Where it reached the seabed; `null` if it did not.
    pub surfacing_point_m: Option<[f64; 3]>,
    /// Where the smallest clearance is; `null` if the bore never passes under the hull.
    pub clearance_min_at_m: Option<[f64; 3]>,
    /// The constraint with the smallest relative margin: `clearance`, `bend radius` or `exit`.
    pub binding_constraint: String,
    /// Its relative margin, dimensionless (negative: violated): clearance
    /// (c − required) / max(required, 0.1 m), bend 1 − R_min / R, exit 1 − miss / tolerance.
    pub binding_margin_rel: f64,
    /// Clearance margin, m: smallest clearance − required (negative: violated); `null` if the
    /// bore never passes under the hull.
    pub clearance_margin_m: Option<f64>,
    /// Bend radius margin, m: the bend radius the bore needs − the minimum (negative:
    /// violated); `null` for a straight bore.
    pub bend_radius_margin_m: Option<f64>,
    /// Exit margin, m: tolerance − exit miss (negative: violated).
    pub exit_margin_m: f64,
    /// Steer stages of the schedule.
    pub steer_stages: usize,
    /// `plan.json` only: the certificate (bounds that hold for every schedule).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bounds: Option<BoundsJson>,
    /// Candidate schedules the planner simulated (`plan.json` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub candidates: Option<usize>,
    /// Wall-clock planning time, s (`plan.json` only; not reproducible).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub planning_time_s: Option<f64>,
}

/// The certificate in `plan.json` (`mudpen_core::planner::Bounds`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoundsJson {
    /// Which bound rules the wreck out: `geometry`, `stage_count` (proofs), `dynamics` (an
    /// estimate) or `none`.
    pub binding: &'static str,
    /// Bound: every feasible schedule needs a bend radius of at most this, m; `null` when no
    /// bend is needed.
    pub geometric_radius_m: Option<f64>,
    /// Bound: the turn of the axis the fewest steers must give, °.
    pub turn_needed_deg: f64,
    /// The largest deflection of one steer within the bend and propulsion limits, °.
    pub steer_max_deg: f64,
    /// Bound: the fewest steer stages of any feasible schedule.
    pub steers_lower_bound: usize,
    /// The plan's steer stages minus that bound.
    pub steers_above_bound: i64,
    /// Bound: the fewest stages of any feasible schedule.
    pub stages_lower_bound: usize,
    /// The plan's stages minus that bound.
    pub stages_above_bound: i64,
    /// Estimate: the fewest steer stages of a bore in a vertical plane, translations
    /// neglected (orders the search).
    pub steers_estimate: usize,
    /// The capacity of the dynamics: `[depth_m, max_deflection_down_deg,
    /// max_deflection_up_deg, max_deflection_per_m_deg]` rows.
    pub capacity: Vec<[f64; 4]>,
    /// The certificate in words.
    pub text: String,
}

impl BoundsJson {
    /// The certificate of a plan.
    pub fn from_plan(w: &WreckSpec, p: &Plan) -> Self {
        let b = &p.bounds;
        let steers = mudpen_core::planner::search::steers(&p.report.schedule);
        let above = |have: usize, bound: usize| {
            have.min(i64::MAX as usize) as i64 - bound.min(i64::MAX as usize) as i64
        };
        Self {
            binding: b.binding.name(),
            geometric_radius_m: Some(b.geometric_radius_m).filter(|v| v.is_finite()),
            turn_needed_deg: b.turn_needed_rad.to_degrees(),
            steer_max_deg: b.steer_max_rad.to_degrees(),
            steers_lower_bound: b.steers_lower_bound,
            steers_above_bound: above(steers, b.steers_lower_bound),
            stages_lower_bound: b.stages_lower_bound,
            stages_above_bound: above(p.report.schedule.len(), b.stages_lower_bound),
            steers_estimate: b.steers_estimate,
            capacity: b
                .capacity
                .iter()
                .map(|r| {
                    [
                        r.depth_m,
                        r.max_deflection_down_rad.to_degrees(),
                        r.max_deflection_up_rad.to_degrees(),
                        r.max_deflection_per_m.to_degrees(),
                    ]
                })
                .collect(),
            text: b.text(w),
        }
    }
}

impl ResultJson {
    /// The measures of a report.
    pub fn from_report(
        command: &'static str,
        title: Option<String>,
        w: &WreckSpec,
        r: &BoreReport,
    ) -> Self {
        let e = r.run.end.position_m;
        Self {
            command,
            title,
            feasible: r.feasible,
            reason: r.reason.clone(),
            stages: r.schedule.len(),
            stages_lower_bound: None,
            bore_length_m: r.bore_length_m,
            clearance_required_m: w.clearance_m,
            clearance_min_m: r.clearance_min_m,
            exit_error_m: r.exit_error_m,
            exit_tolerance_m: w.exit_tolerance_m,
            max_dls_deg_30m: r.max_dls_deg_30m,
            min_bend_radius_m: w.min_bend_radius_m,
            tightest_radius_m: Some(r.tightest_radius_m).filter(|v| v.is_finite()),
            bend_window_m: w.bend_window_m,
            max_stages: w.max_stages,
            end_position_m: [e.x, e.y, e.z],
            exit_target_m: [w.exit_m.x, w.exit_m.y, w.exit_m.z],
            exit_kind: match w.exit_kind {
                ExitKind::Seabed => "seabed",
                ExitKind::Pit => "pit",
            },
            exit_point_m: r.exit_point_m.map(|p| [p.x, p.y, p.z]),
            surfaced: r.surfaced.is_some(),
            surfacing_point_m: r
                .surfaced
                .map(|s| [s.position_m.x, s.position_m.y, s.position_m.z]),
            clearance_min_at_m: r.clearance_min_at_m.map(|p| [p.x, p.y, p.z]),
            binding_constraint: r.binding_margin_rel.0.clone(),
            binding_margin_rel: r.binding_margin_rel.1,
            clearance_margin_m: r.clearance_min_m.map(|c| c - w.clearance_m),
            bend_radius_margin_m: Some(r.tightest_radius_m - w.min_bend_radius_m)
                .filter(|v| v.is_finite()),
            exit_margin_m: w.exit_tolerance_m - r.exit_error_m,
            steer_stages: mudpen_core::planner::search::steers(&r.schedule),
            bounds: None,
            candidates: None,
            planning_time_s: None,
        }
    }

    /// Pretty JSON; refuses non-finite numbers (which serde_json would write as `null`) in
    /// every key but the optional ones.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        const NULLABLE: [&str; 8] = [
            "title",
            "clearance_min_m",
            "clearance_margin_m",
            "bend_radius_margin_m",
            "tightest_radius_m",
            "exit_point_m",
            "surfacing_point_m",
            "clearance_min_at_m",
        ];
        let v = serde_json::to_value(self)?;
        if let serde_json::Value::Object(map) = &v {
            for (k, child) in map {
                let bad_number = child.is_null() && !NULLABLE.contains(&k.as_str());
                let bad_item = child
                    .as_array()
                    .is_some_and(|a| a.iter().any(serde_json::Value::is_null));
                if bad_number || bad_item {
                    anyhow::bail!("non-finite number at {k}: refusing to write it");
                }
            }
        }
        let mut out = serde_json::to_vec_pretty(&v)?;
        out.push(b'\n');
        Ok(out)
    }
}

/// Every output file of a plan or a bore, rendered in memory before anything is written.
pub struct WreckFiles {
    /// (relative path, contents), in write order.
    pub files: Vec<(String, Vec<u8>)>,
}

impl WreckFiles {
    /// Renders `<json_name>`, `schedule.csv`, `path.csv`, `survey.csv`, `hull.csv` and, with
    /// `plots`, `plots/profile.svg` and `plots/plan_view.svg`.
    pub fn render(
        json_name: &str,
        json: &ResultJson,
        w: &WreckScenario,
        run: &BoreRun,
        job: Option<&figures::JobSoFar>,
        plots: bool,
    ) -> Result<Self> {
        let mut files = vec![
            (json_name.to_owned(), json.to_bytes()?),
            ("schedule.csv".to_owned(), schedule_csv(&run.stages)?),
            ("path.csv".to_owned(), path_csv(&run.stations)?),
            ("survey.csv".to_owned(), survey_csv(&run.stations)?),
            ("hull.csv".to_owned(), hull_csv(&w.spec.hull)?),
        ];
        if plots {
            let caption = w.title.as_deref().unwrap_or("wreck crossing");
            files.push((
                "plots/profile.svg".to_owned(),
                figures::profile_svg(&format!("{caption}: side profile"), w, run, Some(json), job)
                    .context("drawing the side profile")?
                    .into_bytes(),
            ));
            files.push((
                "plots/plan_view.svg".to_owned(),
                figures::plan_view_svg(&format!("{caption}: plan view"), &w.spec, run, job)
                    .context("drawing the plan view")?
                    .into_bytes(),
            ));
        }
        Ok(Self { files })
    }

    /// Creates `dir` and writes every file under it, each atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        ensure_dir(dir)?;
        for (rel, bytes) in &self.files {
            let path: PathBuf = dir.join(rel);
            if let Some(parent) = path.parent() {
                ensure_dir(parent)?;
            }
            write_atomic(&path, bytes)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
