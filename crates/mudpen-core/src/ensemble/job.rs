//! The surveyed job loop: drill, survey, estimate the pose, learn the seabed and re-plan the
//! rest ([`job_loop`]), and the oracle that plans on the true seabed.

use super::loops::{assess, break_out, BoreOutcome, Drilled, MAX_STAGES_DRILLED};
use crate::bore::{
    attitude_from_axes, toolface_direction, BitPose, BoreStage, BoreStation, Detail, SteerSpan,
};
use crate::error::{ParamError, StageError};
use crate::learning::{fit, fit_from, LearningOptions, Observation, SoilFactors};
use crate::mwd::{estimate, measure, survey_points, PoseEstimate, SurveyTool};
use crate::planner::{PlanMargins, SearchOptions, SoFar, ValidWreckSpec, WreckSpec};
use crate::survey::{dogleg_rad, Station};

// ---------------------------------------------------------------------------------------------
// The job loop: surveyed fixes, re-plans after every stage, learning the seabed
// ---------------------------------------------------------------------------------------------

/// Settings of the surveyed closed loop ([`job_loop`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyedLoop {
    /// The survey tool whose measurements give the estimated pose.
    pub tool: SurveyTool,
    /// The fit of the seabed, for the loop *with* learning.
    pub learning: LearningOptions,
    /// Planner settings of the re-plans.
    pub search: SearchOptions,
    /// After a stage, first check the remainder in hand from the new estimate (one dense
    /// run) and call the planner only when it no longer meets every constraint. `false`
    /// calls the planner after every stage. The check is what a re-plan's answer is judged
    /// by anyway ([`choose_remainder`]), and it costs one simulation instead of a search.
    pub replan_only_when_infeasible: bool,
    /// With [`Self::replan_only_when_infeasible`]: a remainder that fails the check is first
    /// repaired ([`ValidWreckSpec::repair_from`]: its stages kept, the tangent, a toolface
    /// offset and the final drill re-solved), and the full search runs only when the judge
    /// refuses the repair. `false`: the full search at once.
    pub repair: bool,
    /// The margins the re-plans keep inside the true constraints (the keep check, the
    /// repair and the search all judge with them); [`PlanMargins::NONE`] plans to the
    /// constraints themselves.
    pub margins: PlanMargins,
}

impl SurveyedLoop {
    /// Checks the ranges; names use the `[ensemble.closed_loop]` keys under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        self.tool.validate(&format!("{prefix}.survey_tool"))?;
        self.learning.validate(&format!("{prefix}.learning"))?;
        self.margins.validate(&format!("{prefix}.margins"))
    }
}

/// What a job loop did besides its outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct JobTrace {
    /// The outcome in the true seabed.
    pub outcome: BoreOutcome,
    /// The constraints the bore as drilled violates, in words with their margins
    /// ([`crate::planner::Assessment::violations`]); empty on success.
    pub violations: Vec<String>,
    /// Re-plans whose (infeasible) answer was refused because the remainder in hand was
    /// still feasible from the estimated pose.
    pub kept_remainders: usize,
    /// The last fitted strength factors (learning only).
    pub factors: Option<SoilFactors>,
    /// The estimated end pose (the crew's view).
    pub estimated_end: PoseEstimate,
    /// The true bore as drilled: its dense run's stations, in MD order.
    pub stations: Vec<BoreStation>,
}

/// The pose a planner can start from: the estimate's position, the MD of the tally, and the
/// attitude rebuilt from the estimated tangent at toolface 180° (the next stage's toolface
/// is referenced to the high side, so the roll does not matter).
pub fn estimated_pose(e: &PoseEstimate) -> BitPose {
    let t = e.tangent();
    let d = toolface_direction(&t, std::f64::consts::PI);
    BitPose {
        md_m: e.md_m,
        position_m: e.position_m,
        attitude: attitude_from_axes(&t, &d),
    }
}

/// The planner's judge of a remainder, which also judges a repair: whether `remainder`, drilled
/// from `start` with a budget of `stages_left`, meets every constraint on the whole bore
/// (`so_far`: the estimated stations drilled, followed by the remainder's, for the clearance;
/// the steers drilled, followed by the remainder's, for the bend limit).
pub use crate::planner::remainder_feasible;

/// The rule for a re-plan's answer: a feasible plan replaces the remainder; an infeasible
/// one never replaces a remainder that is still feasible from the estimated pose, and
/// otherwise replaces it (it is the planner's best attempt) unless it is empty. Returns the
/// new remainder and whether the answer was refused.
pub fn choose_remainder(
    view: &ValidWreckSpec,
    start: &BitPose,
    remainder: Vec<BoreStage>,
    replanned: &crate::planner::Plan,
    stages_left: usize,
    so_far: SoFar<'_>,
) -> Result<(Vec<BoreStage>, bool), StageError> {
    // judged on the whole bore (see remainder_feasible): past the hull, the planner's own
    // judge sees a remainder that "never passes under the hull"
    if replanned.report.feasible
        || remainder_feasible(view, start, &replanned.report.schedule, stages_left, so_far)?
    {
        return Ok((replanned.report.schedule.clone(), false));
    }
    if replanned.report.schedule.is_empty()
        || remainder_feasible(view, start, &remainder, stages_left, so_far)?
    {
        return Ok((remainder, true));
    }
    Ok((replanned.report.schedule.clone(), false))
}

/// How many candidate schedules a re-plan's search within the margins simulates before it
/// gives up ([`ValidWreckSpec::plan_from_within`]). On `examples/ensemble-bore.toml` 99 % of
/// the searches that found a remainder within the margins found it in fewer than 2 500,
/// while those that found none spent 2 000 - 13 000 (median 4 500) before saying so.
pub const MARGIN_SEARCH_BUDGET: usize = 3000;

/// `schedule` without its drills shorter than a millimetre: a planned tangent of zero length
/// is no stage on the job, and drilling it would spend the budget on nothing.
fn without_empty_drills(mut schedule: Vec<BoreStage>) -> Vec<BoreStage> {
    schedule.retain(|s| !matches!(s, BoreStage::Drill { length_m } if *length_m < 1e-3));
    schedule
}

/// Which remainder [`within_constraints`] took.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Taken {
    /// The re-plan, which meets the true constraints.
    Replan,
    /// The repair of the remainder in hand, which meets them.
    Repair,
    /// The remainder in hand: it meets them, or the re-plan is empty.
    InHand,
    /// The re-plan's best attempt: nothing meets them.
    BestAttempt,
}

/// The rule for a re-plan's answer when nothing met the margins ([`SurveyedLoop::margins`]):
/// judged on the true constraints (`view`), the re-plan if it meets them, else the repair
/// (`repaired`, if one was tried), else the remainder in hand (`remainder`, empty for none);
/// when none does, the re-plan's best attempt, unless it is empty. An infeasible re-plan
/// thus never replaces a remainder that meets the true constraints.
pub fn within_constraints(
    view: &ValidWreckSpec,
    start: &BitPose,
    remainder: Vec<BoreStage>,
    repaired: Option<Vec<BoreStage>>,
    replanned: &crate::planner::Plan,
    stages_left: usize,
    so_far: SoFar<'_>,
) -> Result<(Vec<BoreStage>, Taken), StageError> {
    let planned = &replanned.report.schedule;
    if remainder_feasible(view, start, planned, stages_left, so_far)? {
        return Ok((planned.clone(), Taken::Replan));
    }
    if let Some(r) = repaired {
        if remainder_feasible(view, start, &r, stages_left, so_far)? {
            return Ok((r, Taken::Repair));
        }
    }
    if remainder_feasible(view, start, &remainder, stages_left, so_far)? || planned.is_empty() {
        return Ok((remainder, Taken::InHand));
    }
    Ok((planned.clone(), Taken::BestAttempt))
}

/// How [`next_remainder`] answered.
#[derive(Debug, Clone, PartialEq)]
pub enum Next {
    /// The remainder in hand meets the margins: it stays.
    Kept,
    /// Its repair meets them.
    Repaired {
        /// The repaired remainder, as drilled.
        schedule: Vec<BoreStage>,
        /// The repair's shots.
        shots: usize,
    },
    /// The search within the margins answered, taken by [`choose_remainder`]'s rule.
    Searched {
        /// The new remainder.
        schedule: Vec<BoreStage>,
        /// Candidates the search simulated.
        candidates: usize,
        /// The search's (infeasible) answer was refused: the remainder in hand stays.
        refused: bool,
    },
    /// The search found nothing within the margins: the true constraints chose
    /// ([`within_constraints`]).
    Decided {
        /// The new remainder.
        schedule: Vec<BoreStage>,
        /// Candidates the search simulated.
        candidates: usize,
        /// Which one was taken.
        taken: Taken,
    },
}

/// The re-plan of the rest of a job from `start`, as both the closed loop ([`job_loop`]) and
/// the job site's `mudpen replan` make it. Within the margins (`view` tightened by
/// `margins`, [`ValidWreckSpec::tightened`]), judged on the whole bore so far (`so_far`)
/// with `stages_left` stages:
/// 1. with `keep`, the remainder in hand `hand` (empty for none) stays if it meets them;
/// 2. with `repair`, its repair replaces it if that meets them;
/// 3. the search runs ([`ValidWreckSpec::plan_from_within`], on [`MARGIN_SEARCH_BUDGET`]
///    candidates unless there are no margins), and its answer replaces the remainder by
///    [`choose_remainder`]'s rule; when it found nothing within the margins, the true
///    constraints (`view`) choose among the re-plan, the repair and the remainder in hand
///    ([`within_constraints`]).
#[allow(clippy::too_many_arguments)] // the start, the rest in hand, the two rules and the bore so far
pub fn next_remainder(
    view: &ValidWreckSpec,
    margins: &PlanMargins,
    start: &BitPose,
    hand: &[BoreStage],
    keep: bool,
    repair: bool,
    stages_left: usize,
    so_far: SoFar<'_>,
) -> Result<Next, StageError> {
    let tight = view.tightened(margins);
    let mut repaired = None;
    if keep && remainder_feasible(&tight, start, hand, stages_left, so_far)? {
        return Ok(Next::Kept);
    }
    if keep && repair {
        // only a repair the judge accepts replaces the remainder (an infeasible one is no
        // answer, but the true constraints may still take it below)
        if let Some(r) = tight.repair_from(start, hand, stages_left, so_far)? {
            if r.feasible {
                return Ok(Next::Repaired {
                    schedule: r.schedule,
                    shots: r.shots,
                });
            }
            repaired = Some(r.schedule);
        }
    }
    // within the margins, on a budget: a search that finds them out of reach gives up, and
    // the true constraints decide
    let budget = (!margins.is_none()).then_some(MARGIN_SEARCH_BUDGET);
    let p = tight.plan_from_within(start, stages_left, so_far.steers, budget)?;
    let candidates = p.candidates;
    if p.report.feasible || margins.is_none() {
        let (schedule, refused) =
            choose_remainder(&tight, start, hand.to_vec(), &p, stages_left, so_far)?;
        return Ok(Next::Searched {
            schedule,
            candidates,
            refused,
        });
    }
    let (schedule, taken) = within_constraints(
        view,
        start,
        hand.to_vec(),
        repaired,
        &p,
        stages_left,
        so_far,
    )?;
    Ok(Next::Decided {
        schedule,
        candidates,
        taken,
    })
}

/// The oracle bound of a sampled seabed: the job planned knowing `truth` ([`crate::planner::plan`] with the
/// search `search`), drilled open loop in `truth`. Its success is whether a feasible plan
/// exists there at all (as far as the planner finds): no policy that learns the seabed can
/// beat that fraction of samples.
pub fn oracle(truth: &ValidWreckSpec, search: &SearchOptions) -> Result<BoreOutcome, StageError> {
    let w = WreckSpec {
        search: *search,
        ..truth.spec().clone()
    };
    let p = crate::planner::plan(&w)?;
    // the planner's verdict on its own (dense) run of the plan in `truth`
    let mut o = assess(truth, &p.report.schedule, &p.report.run, 0);
    o.success = p.report.feasible;
    Ok(o)
}

/// The surveyed closed loop: the job drilled stage by stage in the (sampled) wreck `truth`,
/// starting with `schedule`. After **every** stage, steer or drill:
/// 1. the survey tool reads the stage's stations ([`crate::mwd::survey_points`]) with its
///    noise ([`crate::mwd::measure`]); the pose is estimated from the whole survey by minimum
///    curvature from the entry ([`crate::mwd::estimate`]), so its error accumulates; a steer
///    stage's MD span (the tally) and observed deflection (the dogleg between the measured
///    axes before and after it) join the drilled steers ([`SteerSpan`]);
/// 2. with `learn`, a steer stage's observed deflection (the dogleg between the measured
///    axes before and after it) and advance (the tally) join the observations, and the
///    planner's seabed, its layer factors and boundaries, is refitted
///    ([`crate::learning::fit`], [`SoilFactors::layers`]);
/// 3. the rest of the job is re-planned from the estimated pose on the planner's seabed
///    ([`ValidWreckSpec::plan_from`], with the stage budget left, after the drilled steers,
///    so that the bend limit holds across the junction); every remainder, in hand, repaired
///    or re-planned, is judged on the whole bore so far ([`SoFar`]: the surveyed stations
///    and the drilled steers); the answer is taken by
///    [`choose_remainder`]: an infeasible re-plan never replaces a feasible remainder. With
///    [`SurveyedLoop::replan_only_when_infeasible`], the planner is called only when the
///    remainder in hand fails the check from the new estimate.
///
/// The check, the repair and the search judge within the margins
/// ([`SurveyedLoop::margins`], [`next_remainder`]); the search within them gives up after
/// [`MARGIN_SEARCH_BUDGET`] candidates. When nothing meets the margins, the true constraints
/// decide ([`within_constraints`]). The sample is judged on the true ones.
///
/// The true bore goes on from the true pose. The job ends when the schedule is exhausted or
/// the stage budget (`nominal.max_stages`) is spent; a drill after a drill is the same stage
/// (the loop's drilled record, bounded by [`MAX_STAGES_DRILLED`]). `standard_normal` supplies the survey
/// noise (three deviates per station, [`crate::mwd::measure`]).
pub fn job_loop<F: FnMut() -> f64>(
    truth: &ValidWreckSpec,
    nominal: &WreckSpec,
    schedule: &[BoreStage],
    cfg: &SurveyedLoop,
    learn: bool,
    standard_normal: &mut F,
) -> Result<JobTrace, StageError> {
    cfg.validate("ensemble.closed_loop")?;
    // validated once, and again only when learning changes its seabed: the re-plans below
    // plan on it without checking again
    let mut view = surveyed_view(
        WreckSpec {
            search: cfg.search,
            ..nominal.clone()
        },
        truth,
    )?;
    let budget = nominal.max_stages;
    let truth_bore = truth.bore();
    let mut pose = truth_bore.entry_pose();
    let mut survey = CrewSurvey::new(nominal, &cfg.tool);
    let mut observations: Vec<Observation> = Vec::new();
    let mut factors: Option<SoilFactors> = None;
    let mut remaining: Vec<BoreStage> = schedule.to_vec();
    let mut drilled = Drilled::default();
    // the steers drilled as the crew knows them: the tally's MD span, the survey's deflection
    let mut steers: Vec<SteerSpan> = Vec::new();
    let (mut done, mut replans, mut kept, mut repairs) = (0usize, 0usize, 0usize, 0usize);
    let mut drilled_stages = 0usize;
    while !remaining.is_empty() && done < budget && drilled_stages < MAX_STAGES_DRILLED * budget {
        let stage = remaining.remove(0);
        let mut run = truth_bore.run_from(&pose, &[stage], Detail::Stations)?;
        if remaining.is_empty() {
            run = break_out(truth, &pose, stage, run)?;
        }
        pose = run.end;
        drilled_stages += 1;
        // survey the stage: its stations after the start (already surveyed)
        let points = survey_points(&run.stations, &cfg.tool);
        let span = run.stages.first().and_then(SteerSpan::of);
        let surfaced = drilled.push(run);
        done = drilled.stages(); // a drill after a drill goes on: no stage of the budget
        let start_est = survey.pose;
        let observed = survey.read(&points, &cfg.tool, pose.md_m, standard_normal)?;
        if surfaced {
            break; // out of the seabed: the job is over
        }
        if let Some(s) = span {
            steers.push(SteerSpan {
                deflection_rad: observed,
                ..s
            });
        }
        if learn && matches!(stage, BoreStage::Steer { .. }) {
            observations.push(Observation {
                start: start_est,
                stage,
                deflection_rad: observed,
                advance_m: pose.md_m - start_est.md_m,
            });
            let f = learnt(nominal, &observations, cfg, factors.as_ref())?;
            let mut learned = view.into_inner();
            learned.bore.layers = f.layers(&nominal.bore.layers);
            view = surveyed_view(learned, truth)?;
            factors = Some(f);
        }
        if !remaining.is_empty() && done < budget {
            let next = survey.replan(&view, cfg, &remaining, budget - done, &steers)?;
            let Some(next) = take_remainder(next, &mut repairs, &mut kept) else {
                continue;
            };
            replans += 1;
            // a planned tangent of zero length is no stage on the job; drilling it would
            // spend the budget on nothing (and, re-planned after every stage, forever)
            remaining = without_empty_drills(next);
        }
    }
    if drilled.stations.is_empty() {
        drilled.push(truth_bore.run_from(&pose, &[], Detail::Stations)?);
    }
    let (stages, run) = drilled.run(pose);
    Ok(JobTrace {
        outcome: BoreOutcome {
            repairs,
            ..assess(truth, &stages, &run, replans)
        },
        violations: crate::planner::assess(truth, &stages, &run).violations,
        kept_remainders: kept,
        factors,
        estimated_end: survey.estimate,
        stations: run.stations,
    })
}

/// The crew's view of the job `spec` in `truth`'s site: the seabed's geometry (the mudline,
/// the layers' horizons) is surveyed, so the view has the true one.
fn surveyed_view(spec: WreckSpec, truth: &ValidWreckSpec) -> Result<ValidWreckSpec, StageError> {
    Ok(ValidWreckSpec::new(spec)?
        .with_mudline(truth.bore().mudline().clone())?
        .with_horizons(truth.bore().horizons().clone())?)
}

/// What the crew knows of the bore: the measured survey stations, entry first, and the
/// estimate of the bit from them, as a pose estimate and as a pose.
struct CrewSurvey {
    measured: Vec<Station>,
    estimate: PoseEstimate,
    pose: BitPose,
    /// The tool without noise: the loop needs the estimate, not its covariance.
    quiet: SurveyTool,
    entry_m: nalgebra::Vector3<f64>,
}

impl CrewSurvey {
    /// At the nominal entry, before any stage.
    fn new(nominal: &WreckSpec, tool: &SurveyTool) -> Self {
        let b = &nominal.bore;
        CrewSurvey {
            measured: vec![Station {
                md_m: 0.0,
                inc_rad: b.entry_inc_rad,
                azi_rad: b.entry_azi_rad,
            }],
            estimate: PoseEstimate {
                md_m: 0.0,
                position_m: b.entry_m,
                inc_rad: b.entry_inc_rad,
                azi_rad: b.entry_azi_rad,
                position_cov_m2: nalgebra::Matrix3::zeros(),
            },
            pose: crate::bore::entry_pose(b),
            quiet: SurveyTool {
                inclination_sd_rad: 0.0,
                azimuth_sd_rad: 0.0,
                md_sd_m: 0.0,
                ..*tool
            },
            entry_m: b.entry_m,
        }
    }

    /// Reads a stage's survey `points` (its first, the stage's start, already surveyed) with
    /// the tool's noise, and re-estimates the bit, at the tally's MD `md_m`. Returns the
    /// deflection the survey measured across the stage.
    fn read<F: FnMut() -> f64>(
        &mut self,
        points: &[Station],
        tool: &SurveyTool,
        md_m: f64,
        standard_normal: &mut F,
    ) -> Result<f64, StageError> {
        let before = *self.measured.last().expect("the entry station");
        let mut read = vec![before];
        read.extend_from_slice(&points[1..]);
        let new = measure(&read, tool, standard_normal);
        self.measured.extend_from_slice(&new[1..]);
        self.estimate = estimate(self.entry_m, &self.measured, &self.quiet)
            .map_err(|_| ParamError::new("survey", md_m, "a finite survey station"))?;
        self.estimate.md_m = md_m; // the tally
        self.pose = estimated_pose(&self.estimate);
        Ok(dogleg_rad(
            &before,
            self.measured.last().expect("a station"),
        ))
    }

    /// The re-plan of the rest `remaining` from the estimated pose ([`next_remainder`] with
    /// `cfg`'s rules in `view`), with `stages_left` stages, on the bore so far as the survey
    /// puts it (its stations placed by minimum curvature) after the drilled `steers`.
    fn replan(
        &self,
        view: &ValidWreckSpec,
        cfg: &SurveyedLoop,
        remaining: &[BoreStage],
        stages_left: usize,
        steers: &[SteerSpan],
    ) -> Result<Next, StageError> {
        let stations = surveyed_stations(self.entry_m, &self.measured, self.estimate.md_m)?;
        let so_far = SoFar {
            stations: &stations,
            steers,
        };
        next_remainder(
            view,
            &cfg.margins,
            &self.pose,
            remaining,
            cfg.replan_only_when_infeasible,
            cfg.repair,
            stages_left,
            so_far,
        )
    }
}

/// The surveyed bore so far as stations: the measured stations placed by minimum curvature
/// from the entry (`md_m`, the bit's, names an error).
fn surveyed_stations(
    entry_m: nalgebra::Vector3<f64>,
    measured: &[Station],
    md_m: f64,
) -> Result<Vec<BoreStation>, StageError> {
    let positions = crate::survey::minimum_curvature(entry_m.into(), measured)
        .map_err(|_| ParamError::new("survey", md_m, "a finite survey station"))?;
    Ok(measured
        .iter()
        .zip(&positions)
        .map(|(s, p)| {
            let t = crate::survey::tangent(s.inc_rad, s.azi_rad);
            BoreStation {
                md_m: s.md_m,
                position_m: (*p).into(),
                tangent: t,
                axis: t,
                stage: 0,
                toolface_rad: None,
                kind: crate::bore::StationKind::Drill,
            }
        })
        .collect())
}

/// The schedule a re-plan decided on (`None`: the remainder in hand is kept), counting the
/// repairs and the remainders kept after a refused search.
fn take_remainder(next: Next, repairs: &mut usize, kept: &mut usize) -> Option<Vec<BoreStage>> {
    Some(match next {
        Next::Kept => return None,
        Next::Repaired { schedule, .. } => {
            *repairs += 1;
            schedule
        }
        Next::Searched {
            schedule, refused, ..
        } => {
            *kept += usize::from(refused);
            schedule
        }
        Next::Decided {
            schedule, taken, ..
        } => {
            *repairs += usize::from(taken == Taken::Repair);
            *kept += usize::from(taken == Taken::InHand);
            schedule
        }
    })
}

/// The seabed fitted to the observed steers: afresh, or from the last fit's factors.
fn learnt(
    nominal: &WreckSpec,
    observations: &[Observation],
    cfg: &SurveyedLoop,
    last: Option<&SoilFactors>,
) -> Result<SoilFactors, StageError> {
    Ok(match last {
        Some(prev) => fit_from(&nominal.bore, observations, &cfg.learning, prev)?,
        None => fit(&nominal.bore, observations, &cfg.learning)?,
    })
}
