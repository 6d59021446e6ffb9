//! The threading planner: a stage-by-stage control programme that passes under a hull.
//!
//! Given a wreck ([`WreckSpec`]), the planner searches stage schedules and returns the best
//! feasible one. A feasible schedule keeps the required clearance under the hull everywhere,
//! stays within the minimum bend radius, and reaches the exit target within its tolerance.
//! Among feasible schedules it takes the fewest stages, then the shortest bore. Every
//! candidate is simulated with the stage dynamics ([`crate::bore::run_bore`]); no geometric arc
//! stands in for a steering stage.
//!
//! The search works in the vertical plane of the entry azimuth. Steer stages use toolface 180°
//! (drop: steeper) or 0° (build: flatter, then upward). A schedule has the shape
//!
//! ```text
//! [steer↓, drill d] × n_drop, drill L1, [steer↑, drill d] × (n_build − 1), steer↑, drill L2
//! ```
//!
//! The search enumerates n_drop, n_build, one propulsion for all steers (levels between the
//! limits) and the spacing d. The smallest d is the one that keeps the bend radius, measured
//! over the bend window ([`crate::bore::max_axis_curvature`]); wider spacings are tried too.
//! The tangent length L1 is solved so that the final straight line passes through the exit
//! (a secant iteration on the simulated bore), and L2 runs to the point nearest the target.
//! Candidates are tried in order of stage count, and the first count with a feasible schedule
//! ends the search.
//!
//! When nothing is feasible, the plan says why, with margins: the best clearance reached by a
//! schedule that reaches the exit, the tightest bend radius the bit would need, and the exit
//! miss. Hand-written: the problem is specific to this bit.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::bore::{
    entry_pose, max_axis_curvature, run_bore_from, BitPose, BoreRun, BoreSpec, BoreStage,
    BoreStation, Detail,
};
use crate::error::{ParamError, StageError};

/// The hull's bottom across the crossing: bottom TVD below the seabed against north.
#[derive(Debug, Clone, PartialEq)]
pub struct HullProfile {
    /// (north_m, bottom_tvd_m) points, north strictly increasing. Outside the first and last
    /// north there is no hull.
    pub points: Vec<(f64, f64)>,
}

impl HullProfile {
    /// A box hull of beam `beam_m` centred at `north_centre_m`, bottom at `keel_tvd_m`, with
    /// bilge radius `bilge_m` (the bottom rises by the radius at the sides), as a polyline.
    pub fn boxed(north_centre_m: f64, beam_m: f64, keel_tvd_m: f64, bilge_m: f64) -> Self {
        let half = 0.5 * beam_m;
        let r = bilge_m.clamp(0.0, half);
        let mut pts = Vec::new();
        let n = 12;
        // port bilge: from the side (north − half, keel − r) down to the flat bottom
        for k in 0..=n {
            let a = std::f64::consts::FRAC_PI_2 * k as f64 / n as f64;
            pts.push((
                north_centre_m - half + r - r * a.cos(),
                keel_tvd_m - r + r * a.sin(),
            ));
        }
        for k in 0..=n {
            let a = std::f64::consts::FRAC_PI_2 * k as f64 / n as f64;
            pts.push((
                north_centre_m + half - r + r * a.sin(),
                keel_tvd_m - r + r * a.cos(),
            ));
        }
        pts.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12);
        Self { points: pts }
    }

    /// Checks ordering and finiteness.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        if self.points.len() < 2 {
            return Err(ParamError::new(
                prefix,
                self.points.len() as f64,
                "at least two hull points",
            ));
        }
        let mut last = f64::NEG_INFINITY;
        for (i, (n, z)) in self.points.iter().enumerate() {
            if !(n.is_finite() && *n > last) {
                return Err(ParamError::new(
                    format!("{prefix}[{i}].north_m"),
                    *n,
                    "finite, strictly increasing north",
                ));
            }
            if !z.is_finite() {
                return Err(ParamError::new(
                    format!("{prefix}[{i}].bottom_tvd_m"),
                    *z,
                    "a finite depth",
                ));
            }
            last = *n;
        }
        Ok(())
    }

    /// The bottom TVD at `north`, or `None` outside the hull.
    pub fn bottom_at(&self, north: f64) -> Option<f64> {
        let pts = &self.points;
        let (first, last) = (pts.first()?, pts.last()?);
        if north < first.0 || north > last.0 {
            return None;
        }
        let i = pts
            .partition_point(|p| p.0 <= north)
            .clamp(1, pts.len() - 1);
        let (a, b) = (pts[i - 1], pts[i]);
        let w = (north - a.0) / (b.0 - a.0);
        Some(a.1 + w * (b.1 - a.1))
    }

    /// North extent of the hull.
    pub fn extent(&self) -> (f64, f64) {
        (self.points[0].0, self.points[self.points.len() - 1].0)
    }
}

/// A threading job: the bore, the hull and the constraints.
#[derive(Debug, Clone, PartialEq)]
pub struct WreckSpec {
    /// The bit, seabed, entry and solver.
    pub bore: BoreSpec,
    /// The hull's bottom.
    pub hull: HullProfile,
    /// Exit target (north, east, TVD), m.
    pub exit_m: Vector3<f64>,
    /// Exit tolerance: the largest miss distance, m.
    pub exit_tolerance_m: f64,
    /// Required clearance under the hull, m.
    pub clearance_m: f64,
    /// Minimum bend radius of the wire or pipe, m.
    pub min_bend_radius_m: f64,
    /// Length over which the bend radius is measured, m (the wire spans it).
    pub bend_window_m: f64,
    /// Largest number of stages.
    pub max_stages: usize,
    /// Smallest propulsion, N.
    pub propulsion_min_n: f64,
    /// Largest propulsion, N.
    pub propulsion_max_n: f64,
    /// Search settings.
    pub search: SearchOptions,
}

/// Search settings of the planner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchOptions {
    /// Number of propulsion levels between the limits. Default 4.
    pub propulsion_levels: usize,
    /// Number of spacings tried: the bend-limited minimum times `spacing_growth^k`,
    /// k = 0..levels. Default 8.
    pub spacing_levels: usize,
    /// Ratio between successive spacings. Default 1.5 (the ladder spans ×17).
    pub spacing_growth: f64,
    /// Largest number of drop stages. Default 2.
    pub max_drops: usize,
    /// Sampling step for the clearance check along drill segments, m. Default 0.1 m.
    pub clearance_step_m: f64,
    /// Deepest TVD the search explores, m. Default `None`: 2 × (deepest hull bottom +
    /// clearance) + 2 m, and at least 2 m below the entry and the exit. Deeper candidates are
    /// pointless and, with depth-scaled soil laws, expensive to simulate.
    pub max_depth_m: Option<f64>,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            propulsion_levels: 4,
            spacing_levels: 8,
            spacing_growth: 1.5,
            max_drops: 2,
            clearance_step_m: 0.1,
            max_depth_m: None,
        }
    }
}

impl WreckSpec {
    /// The deepest TVD the search explores, m (see [`SearchOptions::max_depth_m`]).
    pub fn search_max_depth_m(&self) -> f64 {
        self.search.max_depth_m.unwrap_or_else(|| {
            let keel = self
                .hull
                .points
                .iter()
                .map(|p| p.1)
                .fold(f64::NEG_INFINITY, f64::max);
            (2.0 * (keel + self.clearance_m) + 2.0)
                .max(self.bore.entry_m.z + 2.0)
                .max(self.exit_m.z + 2.0)
        })
    }

    /// Validates every input.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.bore.validate()?;
        self.hull.validate("hull.profile")?;
        for (i, v) in self.exit_m.iter().enumerate() {
            if !v.is_finite() {
                return Err(ParamError::new(
                    format!("exit.position[{i}]"),
                    *v,
                    "a finite coordinate",
                ));
            }
        }
        let pos: [(&str, f64); 4] = [
            ("exit.tolerance_m", self.exit_tolerance_m),
            ("constraints.min_bend_radius_m", self.min_bend_radius_m),
            ("constraints.bend_window_m", self.bend_window_m),
            ("constraints.propulsion_max_n", self.propulsion_max_n),
        ];
        for (k, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::new(k, v, "a finite value > 0"));
            }
        }
        if !(self.clearance_m.is_finite() && self.clearance_m >= 0.0) {
            return Err(ParamError::new(
                "constraints.clearance_m",
                self.clearance_m,
                "a finite clearance >= 0 m",
            ));
        }
        if !(self.propulsion_min_n.is_finite()
            && self.propulsion_min_n > 0.0
            && self.propulsion_min_n <= self.propulsion_max_n)
        {
            return Err(ParamError::new(
                "constraints.propulsion_min_n",
                self.propulsion_min_n,
                "a propulsion in (0, propulsion_max_n]",
            ));
        }
        if self.max_stages == 0 {
            return Err(ParamError::new(
                "constraints.max_stages",
                0.0,
                "at least one stage",
            ));
        }
        if self.search.propulsion_levels == 0 {
            return Err(ParamError::new(
                "search.propulsion_levels",
                0.0,
                "at least one level",
            ));
        }
        Ok(())
    }
}

/// A simulated bore measured against a wreck's constraints ([`BoreReport::assess`]): the
/// measures of a [`Plan`], and of any replayed schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct BoreReport {
    /// Whether every constraint holds: stage count, propulsion limits, clearance, bend radius
    /// and exit tolerance.
    pub feasible: bool,
    /// Why, in words, with margins.
    pub reason: String,
    /// The schedule.
    pub schedule: Vec<BoreStage>,
    /// The simulated bore with dense stations (empty schedule: entry only).
    pub run: BoreRun,
    /// Bore length (final MD), m.
    pub bore_length_m: f64,
    /// Smallest clearance under the hull, m (`None` if the bore never passes under it).
    pub clearance_min_m: Option<f64>,
    /// Distance from the bore's end to the exit target, m.
    pub exit_error_m: f64,
    /// Largest dogleg severity of the bit axis over the bend window, °/30 m.
    pub max_dls_deg_30m: f64,
    /// The bend radius the bore needs (the inverse of its tightest axis curvature over the
    /// bend window), m; infinite for a straight bore.
    pub tightest_radius_m: f64,
}

impl BoreReport {
    /// Measures `run` (the dense run of `schedule`) against `w` with [`assess`].
    pub fn assess(w: &WreckSpec, schedule: Vec<BoreStage>, run: BoreRun) -> Self {
        let a = assess(w, &schedule, &run);
        Self::from_assessment(w, &a, schedule, run)
    }

    /// The report of an [`Assessment`] `a` of `run` (the dense run of `schedule`).
    pub fn from_assessment(
        w: &WreckSpec,
        a: &Assessment,
        schedule: Vec<BoreStage>,
        run: BoreRun,
    ) -> Self {
        let feasible = a.feasible();
        let reason = if feasible {
            a.feasible_text(w, schedule.len())
        } else {
            format!("infeasible: {}", a.violations.join("; "))
        };
        Self {
            feasible,
            reason,
            bore_length_m: run.end.md_m,
            clearance_min_m: a.clearance_min_m,
            exit_error_m: a.exit_error_m,
            max_dls_deg_30m: a.max_dls_deg_30m,
            tightest_radius_m: a.tightest_radius_m,
            schedule,
            run,
        }
    }
}

/// The planner's answer: the chosen schedule's dense run, measured, and the search's size.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The best schedule found, feasible or not, measured on its dense run. When it is
    /// infeasible the reason says what the search could not meet.
    pub report: BoreReport,
    /// Candidate schedules simulated.
    pub candidates: usize,
}

/// Clearance of a bore under a hull: the smallest (TVD − bottom) over the stations and over
/// points every `step_m` along the straight segments between them, where the hull exists.
pub fn clearance_min(stations: &[BoreStation], hull: &HullProfile, step_m: f64) -> Option<f64> {
    let mut best: Option<f64> = None;
    let mut visit = |p: &Vector3<f64>| {
        if let Some(b) = hull.bottom_at(p.x) {
            let c = p.z - b;
            best = Some(best.map_or(c, |x: f64| x.min(c)));
        }
    };
    if let Some(first) = stations.first() {
        visit(&first.position_m);
    }
    for w in stations.windows(2) {
        let (a, b) = (w[0].position_m, w[1].position_m);
        let len = (b - a).norm();
        let n = (len / step_m).ceil().max(1.0) as usize;
        for k in 1..=n {
            visit(&(a + (b - a) * (k as f64 / n as f64)));
        }
    }
    // hull vertices between path points (a keel point can poke between samples)
    for (north, bottom) in &hull.points {
        for w in stations.windows(2) {
            let (a, b) = (w[0].position_m, w[1].position_m);
            if (a.x - north) * (b.x - north) <= 0.0 && (b.x - a.x).abs() > 1e-12 {
                let s = (north - a.x) / (b.x - a.x);
                let z = a.z + s * (b.z - a.z);
                let c = z - bottom;
                best = Some(best.map_or(c, |x: f64| x.min(c)));
            }
        }
    }
    best
}

/// A bore measured against a wreck's constraints: what `plan` reports for its choice and
/// what a replayed schedule is judged by.
#[derive(Debug, Clone, PartialEq)]
pub struct Assessment {
    /// Smallest clearance under the hull, m (`None` if the bore never passes under it).
    pub clearance_min_m: Option<f64>,
    /// Distance from the bore's end to the exit target, m.
    pub exit_error_m: f64,
    /// Tightest curvature of the bit axis over the bend window, rad/m.
    pub curvature_rad_m: f64,
    /// The same as a dogleg severity, °/30 m.
    pub max_dls_deg_30m: f64,
    /// The bend radius the bore needs (1 / curvature), m; infinite for a straight bore.
    pub tightest_radius_m: f64,
    /// Every violated constraint, in words with its margin; empty when feasible.
    pub violations: Vec<String>,
}

impl Assessment {
    /// Whether every constraint holds.
    pub fn feasible(&self) -> bool {
        self.violations.is_empty()
    }

    /// The feasible-case summary with margins.
    pub fn feasible_text(&self, w: &WreckSpec, stages: usize) -> String {
        let c = self.clearance_min_m.unwrap_or(f64::NAN);
        format!(
            "feasible: {stages} stages, clearance {c:.3} m >= {:.3} m (margin {:.3} m), bend radius {} >= {:.1} m, exit miss {:.3} m <= {:.3} m (margin {:.3} m)",
            w.clearance_m,
            c - w.clearance_m,
            if self.tightest_radius_m.is_finite() {
                format!("{:.1} m", self.tightest_radius_m)
            } else {
                "infinite (straight)".to_string()
            },
            w.min_bend_radius_m,
            self.exit_error_m,
            w.exit_tolerance_m,
            w.exit_tolerance_m - self.exit_error_m
        )
    }
}

/// Measures a simulated bore (`run`, the dense run of `schedule`) against `w`: stage count,
/// propulsion limits, clearance ([`clearance_min`] at the search's step), bend radius
/// ([`max_axis_curvature`] over the bend window) and exit tolerance.
pub fn assess(w: &WreckSpec, schedule: &[BoreStage], run: &BoreRun) -> Assessment {
    let clearance = clearance_min(&run.stations, &w.hull, w.search.clearance_step_m);
    let curvature = max_axis_curvature(&run.stations, w.bend_window_m);
    let exit_error = (run.end.position_m - w.exit_m).norm();
    let tightest = if curvature > 0.0 {
        1.0 / curvature
    } else {
        f64::INFINITY
    };
    let mut why = Vec::new();
    if schedule.len() > w.max_stages {
        why.push(format!(
            "{} stages > max_stages {} (by {})",
            schedule.len(),
            w.max_stages,
            schedule.len() - w.max_stages
        ));
    }
    for (i, s) in schedule.iter().enumerate() {
        if let BoreStage::Steer { propulsion_n, .. } = *s {
            if propulsion_n < w.propulsion_min_n || propulsion_n > w.propulsion_max_n {
                why.push(format!(
                    "stage {i}: propulsion {propulsion_n} N outside [{}, {}] N",
                    w.propulsion_min_n, w.propulsion_max_n
                ));
            }
        }
    }
    if exit_error > w.exit_tolerance_m {
        why.push(format!(
            "exit miss {:.3} m > tolerance {:.3} m (by {:.3} m)",
            exit_error,
            w.exit_tolerance_m,
            exit_error - w.exit_tolerance_m
        ));
    }
    match clearance {
        Some(c) if c < w.clearance_m => why.push(format!(
            "clearance {:.3} m < required {:.3} m (short by {:.3} m)",
            c,
            w.clearance_m,
            w.clearance_m - c
        )),
        None => why.push("the bore never passes under the hull".to_owned()),
        _ => {}
    }
    if curvature > (1.0 / w.min_bend_radius_m) * (1.0 + 1e-9) {
        why.push(format!(
            "needs a bend radius of {:.2} m < minimum {:.1} m (short by {:.2} m)",
            tightest,
            w.min_bend_radius_m,
            w.min_bend_radius_m - tightest
        ));
    }
    Assessment {
        clearance_min_m: clearance,
        exit_error_m: exit_error,
        curvature_rad_m: curvature,
        max_dls_deg_30m: curvature.to_degrees() * 30.0,
        tightest_radius_m: tightest,
        violations: why,
    }
}

/// Relative tolerance of the candidate search (looser than a scenario's default 1e-8).
const SEARCH_RTOL: f64 = 1e-6;

/// A candidate's template parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Template {
    drops: usize,
    builds: usize,
    propulsion_n: f64,
    spacing_m: f64,
}

impl Template {
    fn stage_count(&self) -> usize {
        2 * self.drops + 1 + 2 * self.builds
    }

    fn schedule(&self, l1: f64, l2: f64) -> Vec<BoreStage> {
        let steer = |tf: f64| BoreStage::Steer {
            toolface_rad: tf,
            propulsion_n: self.propulsion_n,
        };
        let mut s = Vec::new();
        for _ in 0..self.drops {
            s.push(steer(std::f64::consts::PI));
            s.push(BoreStage::Drill {
                length_m: self.spacing_m,
            });
        }
        s.push(BoreStage::Drill { length_m: l1 });
        for k in 0..self.builds {
            s.push(steer(0.0));
            if k + 1 < self.builds {
                s.push(BoreStage::Drill {
                    length_m: self.spacing_m,
                });
            }
        }
        s.push(BoreStage::Drill { length_m: l2 });
        s
    }
}

/// A simulated candidate and its measures.
#[derive(Debug, Clone)]
struct Evaluated {
    schedule: Vec<BoreStage>,
    length_m: f64,
    exit_error_m: f64,
    clearance_m: Option<f64>,
    curvature: f64,
}

/// Simulates `[template with L1, L2 = 0]` and returns the signed perpendicular miss of the
/// final line through the exit, the along-line distance L2, and the run.
fn shoot(
    w: &WreckSpec,
    start: &BitPose,
    t: &Template,
    l1: f64,
) -> Result<(f64, f64, BoreRun), StageError> {
    let sched = t.schedule(l1, 0.0);
    let run = run_bore_from(&w.bore, start, &sched[..sched.len() - 1], Detail::StageEnds)?;
    let axis = run.end.axis();
    let to_exit = w.exit_m - run.end.position_m;
    let l2 = to_exit.dot(&axis);
    // signed miss in the vertical plane: positive when the exit lies below the line
    let normal = axis.cross(&Vector3::new(0.0, 1.0, 0.0)).normalize();
    let miss = -to_exit.dot(&normal);
    Ok((miss, l2, run))
}

fn evaluate(w: &WreckSpec, start: &BitPose, t: &Template) -> Result<Option<Evaluated>, StageError> {
    let scale = (w.exit_m - start.position_m).norm().max(1.0);
    // the tangent length may not take the bit below the search's depth limit
    let drops = &t.schedule(0.0, 0.0)[..2 * t.drops];
    let after_drops = run_bore_from(&w.bore, start, drops, Detail::StageEnds)?.end;
    let tz = after_drops.axis().z;
    let room = w.search_max_depth_m() - after_drops.position_m.z;
    if room < 0.0 {
        return Ok(None);
    }
    let l1_max = if tz > 1e-9 {
        (room / tz).min(4.0 * scale)
    } else {
        4.0 * scale
    };
    // secant iteration on L1 for a zero perpendicular miss
    let (mut a, mut fa) = (0.0, shoot(w, start, t, 0.0)?.0);
    let b0 = (0.25 * scale).min(l1_max);
    let (mut b, mut fb) = (b0, shoot(w, start, t, b0)?.0);
    let mut l1 = if fa.abs() < fb.abs() { a } else { b };
    for _ in 0..12 {
        if (fb - fa).abs() < 1e-14 {
            break;
        }
        let c = (b - fb * (b - a) / (fb - fa)).clamp(0.0, l1_max);
        let fc = shoot(w, start, t, c)?.0;
        a = b;
        fa = fb;
        b = c;
        fb = fc;
        l1 = c;
        if fc.abs() < 1e-4 * w.exit_tolerance_m {
            break;
        }
    }
    let (_, l2, _) = shoot(w, start, t, l1)?;
    if l2 < 0.0 {
        return Ok(None); // the exit lies behind the end of the build
    }
    let schedule = t.schedule(l1, l2);
    let run = run_bore_from(&w.bore, start, &schedule, Detail::StageEnds)?;
    Ok(Some(Evaluated {
        length_m: run.end.md_m,
        exit_error_m: (run.end.position_m - w.exit_m).norm(),
        clearance_m: clearance_min(&run.stations, &w.hull, w.search.clearance_step_m),
        curvature: max_axis_curvature(&run.stations, w.bend_window_m),
        schedule,
    }))
}

/// Lexicographic rank of an infeasible candidate (lower is better): class, then measure.
fn infeasible_score(w: &WreckSpec, e: &Evaluated, kmax: f64) -> (u8, f64) {
    let bend_ok = e.curvature <= kmax * (1.0 + 1e-9);
    let exit_ok = e.exit_error_m <= w.exit_tolerance_m;
    match (exit_ok, bend_ok) {
        (true, true) => (0, -e.clearance_m.unwrap_or(f64::NEG_INFINITY).max(-1e12)),
        (false, true) => (1, e.exit_error_m),
        (_, false) => (2, e.curvature),
    }
}

/// Deflection of one steer stage at `propulsion_n` from the entry pose (the bend budget).
fn single_deflection(
    w: &WreckSpec,
    start: &BitPose,
    propulsion_n: f64,
) -> Result<(f64, f64), StageError> {
    let run = run_bore_from(
        &w.bore,
        start,
        &[BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n,
        }],
        Detail::StageEnds,
    )?;
    Ok((run.stages[0].deflection_rad, run.end.md_m - start.md_m))
}

/// Plans a schedule for `w` from its entry (see the module doc).
pub fn plan(w: &WreckSpec) -> Result<Plan, StageError> {
    plan_from(w, &entry_pose(&w.bore), w.max_stages)
}

/// Plans the rest of a job from `start` (a position fix), with at most `max_stages` stages.
/// The returned run starts at `start`; MD continues from `start.md_m`.
pub fn plan_from(w: &WreckSpec, start: &BitPose, max_stages: usize) -> Result<Plan, StageError> {
    w.validate()?;
    let judge = &WreckSpec {
        max_stages,
        ..w.clone()
    };
    // Candidates are searched at a tolerance of at most 1e-6 (stage ends move by < 1e-5 m);
    // the chosen schedule is then re-simulated and judged at the scenario's own tolerance.
    let mut fast = judge.clone();
    fast.bore.solver.rtol = fast.bore.solver.rtol.max(SEARCH_RTOL);
    fast.bore.solver.atol = fast.bore.solver.atol.max(SEARCH_RTOL * 1e-2);
    let w = &fast;
    let kmax = 1.0 / w.min_bend_radius_m;
    let levels = w.search.propulsion_levels;
    let mut templates = Vec::new();
    let mut tightest_single = f64::INFINITY;
    for i in 0..levels {
        let f = if levels == 1 {
            w.propulsion_max_n
        } else {
            w.propulsion_max_n
                - (w.propulsion_max_n - w.propulsion_min_n) * i as f64 / (levels - 1) as f64
        };
        let (theta, steer_len) = single_deflection(w, start, f)?;
        if theta <= 0.0 {
            continue;
        }
        // one steer turns θ within any window that holds it: θ / window ≤ 1/R_min
        let single_k = theta / w.bend_window_m;
        tightest_single = tightest_single.min(1.0 / single_k);
        let per_window = (w.bend_window_m * kmax / theta).floor();
        if per_window < 1.0 {
            continue;
        }
        let min_spacing = (w.bend_window_m / per_window - steer_len).max(0.0) * (1.0 + 1e-6) + 1e-6;
        for k in 0..w.search.spacing_levels {
            let factor = w.search.spacing_growth.powi(k as i32);
            for drops in 0..=w.search.max_drops {
                for builds in 1..=w.max_stages {
                    let t = Template {
                        drops,
                        builds,
                        propulsion_n: f,
                        spacing_m: min_spacing * factor,
                    };
                    if t.stage_count() <= w.max_stages {
                        templates.push(t);
                    }
                }
            }
        }
    }
    templates.sort_by(|a, b| {
        a.stage_count()
            .cmp(&b.stage_count())
            .then(b.propulsion_n.total_cmp(&a.propulsion_n))
            .then(a.spacing_m.total_cmp(&b.spacing_m))
    });

    let mut candidates = 0;
    let mut best_feasible: Option<Evaluated> = None;
    let mut best_any: Option<((u8, f64), Evaluated)> = None;
    let mut i = 0;
    while i < templates.len() {
        let count = templates[i].stage_count();
        let group_end = templates[i..]
            .iter()
            .position(|t| t.stage_count() != count)
            .map_or(templates.len(), |k| i + k);
        // in parallel, collected in order: the result does not depend on the thread count
        let results: Vec<Result<Option<Evaluated>, StageError>> = templates[i..group_end]
            .par_iter()
            .map(|t| evaluate(w, start, t))
            .collect();
        for r in results {
            candidates += 1;
            let Some(e) = r? else { continue };
            let ok_exit = e.exit_error_m <= w.exit_tolerance_m;
            let ok_clear = e.clearance_m.is_some_and(|c| c >= w.clearance_m);
            let ok_bend = e.curvature <= kmax * (1.0 + 1e-9);
            if ok_exit && ok_clear && ok_bend {
                if best_feasible
                    .as_ref()
                    .is_none_or(|b| e.length_m < b.length_m)
                {
                    best_feasible = Some(e);
                }
            } else {
                // The most informative infeasible attempt: one that reaches the exit and keeps
                // the bend radius, with the most clearance; failing that, the one that gets
                // nearest to the exit within the bend radius; failing that, the least bent.
                let score = infeasible_score(w, &e, kmax);
                if best_any.as_ref().is_none_or(|(bv, _)| score < *bv) {
                    best_any = Some((score, e));
                }
            }
        }
        if best_feasible.is_some() {
            break;
        }
        i = group_end;
    }

    let (feasible, chosen) = match (best_feasible, best_any) {
        (Some(e), _) => (true, Some(e)),
        (None, Some((_, e))) => (false, Some(e)),
        (None, None) => (false, None),
    };
    let schedule = chosen
        .as_ref()
        .map(|e| e.schedule.clone())
        .unwrap_or_default();
    let w = judge;
    let run = run_bore_from(&w.bore, start, &schedule, Detail::Stations)?;
    // the search decides on stage ends; the dense run is the judge
    let a = assess(w, &schedule, &run);
    let mut report = BoreReport::from_assessment(w, &a, schedule, run);
    if !(feasible && report.feasible) {
        report.feasible = false;
        report.reason = if chosen.is_none() {
            format!(
                "infeasible: no propulsion in [{:.0}, {:.0}] N steers within the bend radius: one steer stage already needs a radius of {:.2} m over the {:.2} m bend window (minimum {:.1} m)",
                w.propulsion_min_n, w.propulsion_max_n, tightest_single, w.bend_window_m, w.min_bend_radius_m
            )
        } else {
            format!(
                "infeasible within {} stages: {} (best of {} candidate schedules)",
                w.max_stages,
                a.violations.join("; "),
                candidates
            )
        };
    }
    Ok(Plan { report, candidates })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stage::StageSpec;

    pub(crate) fn wreck() -> WreckSpec {
        let base = StageSpec::paper_baseline();
        let inc = 70f64.to_radians();
        WreckSpec {
            bore: BoreSpec {
                constants: base.constants,
                plate: base.plate,
                layers: base.seabed.layers.clone(),
                entry_m: Vector3::new(0.0, 0.0, 1.0),
                entry_inc_rad: inc,
                entry_azi_rad: 0.0,
                solver: crate::stage::SolverOptions {
                    output_interval_s: Some(0.01),
                    ..base.solver
                },
                drill_station_spacing_m: 0.5,
            },
            hull: HullProfile::boxed(30.0, 22.0, 3.0, 2.0),
            exit_m: Vector3::new(60.0, 0.0, 1.0),
            exit_tolerance_m: 0.5,
            clearance_m: 1.5,
            min_bend_radius_m: 10.0,
            bend_window_m: 3.0,
            max_stages: 25,
            propulsion_min_n: 1500.0,
            propulsion_max_n: 3500.0,
            search: SearchOptions::default(),
        }
    }

    #[test]
    fn hull_profile_lookup() {
        let h = HullProfile::boxed(30.0, 22.0, 3.0, 2.0);
        assert_eq!(h.bottom_at(10.0), None);
        assert!((h.bottom_at(30.0).unwrap() - 3.0).abs() < 1e-12);
        assert!(
            (h.bottom_at(19.0).unwrap() - 1.0).abs() < 1e-9,
            "the side is bilge-radius above the keel"
        );
        assert!(h.validate("hull").is_ok());
    }

    #[test]
    fn plans_under_a_22m_hull() {
        let w = wreck();
        let p = plan(&w).unwrap();
        assert!(p.report.feasible, "{}", p.report.reason);
        assert!(p.report.clearance_min_m.unwrap() >= w.clearance_m);
        assert!(p.report.exit_error_m <= w.exit_tolerance_m);
        assert!(p.report.tightest_radius_m >= w.min_bend_radius_m);
        assert!(p.report.schedule.len() <= w.max_stages);
    }

    /// Re-planning from a pose on the planned path, with the stages already done, gives the
    /// rest of the same kind of plan: still feasible. Regression: the steer length of the bend
    /// budget was the absolute MD of the stage end, so every spacing collapsed to zero when
    /// the start was not at MD 0.
    #[test]
    fn replans_from_a_position_fix() {
        let w = wreck();
        let p = plan(&w).unwrap();
        let done = &p.report.schedule[..3];
        let mid = crate::bore::run_bore(&w.bore, done, Detail::StageEnds)
            .unwrap()
            .end;
        let rest = plan_from(&w, &mid, w.max_stages - done.len()).unwrap();
        assert!(rest.report.feasible, "{}", rest.report.reason);
        assert!(rest.report.exit_error_m <= w.exit_tolerance_m);
        assert!((rest.report.run.stations[0].position_m - mid.position_m).norm() < 1e-12);
    }

    #[test]
    fn impossible_clearance_is_explained() {
        let mut w = wreck();
        w.hull = HullProfile::boxed(30.0, 22.0, 40.0, 2.0); // keel 40 m down
        w.max_stages = 9;
        let p = plan(&w).unwrap();
        assert!(!p.report.feasible);
        assert!(
            p.report.reason.contains("clearance") || p.report.reason.contains("exit"),
            "{}",
            p.report.reason
        );
    }
}
