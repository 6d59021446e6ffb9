//! A bore schedule replayed in a sampled soil: open loop, and closed loop with noisy fixes
//! that re-plan the rest ([`BoreOutcome`]).

use nalgebra::Vector3;

use crate::bore::{
    attitude_from_axes, inc_azi, tangent, toolface_direction, BitPose, BoreRun, BoreStage,
    BoreStation, Detail, StageRecord, SteerSpan, Surfacing,
};
use crate::error::{ParamError, StageError};
use crate::planner::{SearchOptions, ValidWreckSpec, WreckSpec};

// ---------------------------------------------------------------------------------------------
// Bore outcomes
// ---------------------------------------------------------------------------------------------

/// The outcome of one bore in one sampled soil.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoreOutcome {
    /// The bore as drilled meets every constraint of the wreck, exactly as the planner judges
    /// a plan ([`crate::planner::assess`]): the stage count and propulsion limits, the
    /// clearance under the hull, the bend limit, staying in the soil, and the exit (a seabed
    /// exit must come back out of the seabed beyond the hull, within the exit tolerance).
    pub success: bool,
    /// Smallest clearance under the hull, m (`None`: the bore never passed under it).
    pub clearance_min_m: Option<f64>,
    /// The exit miss, m, as the planner measures it
    /// ([`crate::planner::BoreReport::exit_error_m`]): for a seabed exit, the horizontal
    /// distance from where the bore came out (or ended, if it did not) to the exit target.
    pub exit_error_m: f64,
    /// Bore length (final MD), m.
    pub bore_length_m: f64,
    /// Stages drilled.
    pub stages: usize,
    /// Re-plans made (0 in the open loop): repairs plus full searches.
    pub replans: usize,
    /// Re-plans answered by a repair of the remainder in hand
    /// ([`ValidWreckSpec::repair_from`]), without a search.
    pub repairs: usize,
}

impl BoreOutcome {
    /// Re-plans that ran the full search ([`ValidWreckSpec::plan_from`]).
    pub fn searches(&self) -> usize {
        self.replans - self.repairs
    }
}

/// Measures a bore as drilled, `drilled` (its stages as drilled) and `run` (its dense run),
/// against the wreck `w` exactly as the planner measures a plan ([`crate::planner::assess`]).
pub fn assess(w: &WreckSpec, drilled: &[BoreStage], run: &BoreRun, replans: usize) -> BoreOutcome {
    let a = crate::planner::assess(w, drilled, run);
    BoreOutcome {
        success: a.feasible(),
        clearance_min_m: a.clearance_min_m,
        exit_error_m: a.exit_error_m,
        bore_length_m: run.end.md_m,
        stages: drilled.len(),
        replans,
        repairs: 0,
    }
}

/// A job drilled stage by stage, put together as one dense run: the stations in MD order
/// (each stage's start station once), the stage records re-indexed in drilling order, and the
/// surfacing, if a stage came out of the seabed (the job ends there: the bit is out).
///
/// **A drill that follows a drill is the same stage.** A closed loop surveys and re-plans
/// after every stage it drills; when the re-plan after a drill begins with another drill, the
/// crew keeps rotating and pushing: one drilling stage with a survey in it, not two stages
/// of the budget. [`Drilled::push`] therefore lengthens the last drill record instead of
/// adding one, and [`Drilled::stages`] counts the stages as the crew drilled them. Drilling
/// rotates the bit, so a drill's path is the straight line along the axis, and one drill of
/// the summed length replays the two to rounding.
#[derive(Debug, Default)]
pub(super) struct Drilled {
    stages: Vec<BoreStage>,
    records: Vec<StageRecord>,
    pub(super) stations: Vec<BoreStation>,
    surfaced: Option<Surfacing>,
}

impl Drilled {
    /// Appends one stage's run (from the pose the job had reached); true when it surfaced.
    pub(super) fn push(&mut self, run: BoreRun) -> bool {
        let skip = usize::from(!self.stations.is_empty()); // the entry station repeats the last one
        self.stations
            .extend_from_slice(&run.stations[skip.min(run.stations.len())..]);
        for mut r in run.stages {
            if let (BoreStage::Drill { length_m: more }, Some(last)) =
                (r.stage, self.records.last_mut())
            {
                if let BoreStage::Drill { length_m } = last.stage {
                    // the drill goes on: one stage
                    let longer = BoreStage::Drill {
                        length_m: length_m + more,
                    };
                    last.stage = longer;
                    last.md_end_m = r.md_end_m;
                    last.surfaced = r.surfaced;
                    *self.stages.last_mut().expect("a stage per record") = longer;
                    continue;
                }
            }
            r.index = self.records.len();
            self.stages.push(r.stage);
            self.records.push(r);
        }
        if let Some(mut at) = run.surfaced {
            at.stage = self.records.len().saturating_sub(1);
            self.surfaced = Some(at);
        }
        self.surfaced.is_some()
    }

    /// The stages drilled so far, a drill that followed a drill counted with it.
    pub(super) fn stages(&self) -> usize {
        self.stages.len()
    }

    /// The whole job's run, ending at `end`.
    pub(super) fn run(self, end: BitPose) -> (Vec<BoreStage>, BoreRun) {
        let run = BoreRun {
            stations: self.stations,
            stages: self.records,
            end,
            surfaced: self.surfaced,
        };
        (self.stages, run)
    }
}

/// How much further than planned a crew pushes the job's last drill to break out of the
/// seabed, at most, m: about three pipe lengths.
///
/// On a seabed exit the last drill is planned to the seabed from the pose the planner
/// believed; in the true seabed it may stop a few centimetres short. Nobody on a job stops
/// there: the crew keeps pushing the drill until the bit comes out. [`open_loop`] and the
/// closed loops therefore lengthen a last drill that ends underground while rising, by the
/// straight-line distance to the seabed, if that is at most this much; the bore is then cut
/// where it surfaces and judged there (the exit miss is measured at that point).
pub const BREAKOUT_MAX_M: f64 = 10.0;

/// How many stages a closed loop drills at most, as a multiple of the stage budget. A drill
/// that follows a drill costs no stage of the budget (it lengthens the drill), so a loop whose re-plans
/// kept answering with a short drill would spend no budget; this bounds its re-plans (each
/// such drill advances the bit by at least a millimetre, and a job that needs them all
/// has long failed).
pub const MAX_STAGES_DRILLED: usize = 4;

/// The last stage of a job pushed on to break out of the seabed ([`BREAKOUT_MAX_M`]): `run`
/// is `stage`'s run from `start`. Returns the run to keep: `run` itself unless `w` exits at
/// the seabed, `run` ended underground rising, and the seabed is at most [`BREAKOUT_MAX_M`]
/// further along the axis; then a last drill is lengthened by that distance, and a last
/// steer is followed by a drill of it (one more stage: a re-plan that ends with a steer
/// planned to surface, drilled in a soil where its translation falls a few centimetres short,
/// leaves the bit just under the seabed, and the crew drills it out).
pub(super) fn break_out(
    w: &ValidWreckSpec,
    start: &BitPose,
    stage: BoreStage,
    run: BoreRun,
) -> Result<BoreRun, StageError> {
    if w.spec().exit_kind != crate::planner::ExitKind::Seabed || run.surfaced.is_some() {
        return Ok(run);
    }
    let mudline = w.bore().mudline();
    let (end, axis) = (run.end.position_m, run.end.axis());
    let (below, rise) = (mudline.depth_below(&end), -axis.z);
    if !(below > 0.0 && rise > 1e-6) {
        return Ok(run);
    }
    // a centimetre past the mudline, so that the run crosses it and is cut there: on the flat
    // seabed straight along the axis; under a gridded mudline where the axis's line meets it
    // (it may slope up or down ahead)
    let extra = match mudline.mudline() {
        crate::site::grid::Mudline::Flat { .. } => below / rise + 0.01,
        crate::site::grid::Mudline::Grid(_) => {
            let far = end + axis * BREAKOUT_MAX_M;
            match mudline.first_exit(&end, &far) {
                Some(s) => s * BREAKOUT_MAX_M + 0.01,
                None => return Ok(run),
            }
        }
    };
    if extra > BREAKOUT_MAX_M {
        return Ok(run);
    }
    match stage {
        BoreStage::Drill { length_m } => {
            let longer = BoreStage::Drill {
                length_m: length_m + extra,
            };
            w.bore().run_from(start, &[longer], Detail::Stations)
        }
        BoreStage::Steer { .. } => {
            let out = BoreStage::Drill { length_m: extra };
            w.bore().run_from(start, &[stage, out], Detail::Stations)
        }
    }
}

/// Open loop: the schedule replayed as planned in the (sampled) wreck `truth`, from its entry,
/// its last drill pushed on to break out of the seabed ([`BREAKOUT_MAX_M`]), and judged as the
/// planner judges a plan ([`assess`]).
pub fn open_loop(
    truth: &ValidWreckSpec,
    schedule: &[BoreStage],
) -> Result<BoreOutcome, StageError> {
    open_loop_run(truth, schedule).map(|(o, _)| o)
}

/// [`open_loop`] with the bore as drilled: its outcome and its dense run (the stages as
/// drilled, the last drill pushed on to break out), for a judge that measures the run itself
/// (a wire under a hull mesh is judged in 3D on its stations).
pub fn open_loop_run(
    truth: &ValidWreckSpec,
    schedule: &[BoreStage],
) -> Result<(BoreOutcome, BoreRun), StageError> {
    let bore = truth.bore();
    let Some((&last, head)) = schedule.split_last() else {
        let run = bore.run(&[], Detail::Stations)?;
        return Ok((assess(truth, &[], &run, 0), run));
    };
    // the schedule up to its last stage, then the last stage (a last drill pushed on to
    // break out of the seabed, [`break_out`]): the same stage ends as one run of it all
    let mut drilled = Drilled::default();
    let before = bore.run(head, Detail::Stations)?;
    let mut end = before.end;
    if !drilled.push(before) {
        let run = bore.run_from(&end, &[last], Detail::Stations)?;
        let run = break_out(truth, &end, last, run)?;
        end = run.end;
        drilled.push(run);
    }
    let (stages, run) = drilled.run(end);
    Ok((assess(truth, &stages, &run, 0), run))
}

/// The noise of a position fix: independent normal errors with these standard deviations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixNoise {
    /// Standard deviation of each position coordinate (north, east, TVD), m (≥ 0).
    pub position_sd_m: f64,
    /// Standard deviation of the inclination, rad (≥ 0).
    pub inclination_sd_rad: f64,
    /// Standard deviation of the azimuth, rad (≥ 0).
    pub azimuth_sd_rad: f64,
}

/// When the closed loop takes a fix and re-plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replan {
    /// After every steer stage (a drill stage is straight: a fix after it adds little).
    AfterSteer,
    /// After every k-th stage, steer or drill (k ≥ 1).
    EveryStages(usize),
}

/// Closed-loop settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoop {
    /// Noise of each position fix.
    pub noise: FixNoise,
    /// When to re-plan.
    pub replan: Replan,
    /// Planner settings of the re-plans (a coarser search than the nominal plan's keeps the
    /// closed loop affordable).
    pub search: SearchOptions,
}

impl ClosedLoop {
    /// Checks the ranges; names use the `[ensemble.closed_loop]` keys under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        for (k, v) in [
            ("position_sd_m", self.noise.position_sd_m),
            (
                "inclination_sd_deg",
                self.noise.inclination_sd_rad.to_degrees(),
            ),
            ("azimuth_sd_deg", self.noise.azimuth_sd_rad.to_degrees()),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError::new(
                    format!("{prefix}.{k}"),
                    v,
                    "a finite standard deviation >= 0",
                ));
            }
        }
        if self.replan == Replan::EveryStages(0) {
            return Err(ParamError::new(
                format!("{prefix}.replan_every_stages"),
                0.0,
                "an integer >= 1",
            ));
        }
        Ok(())
    }
}

/// A noisy fix of `pose`: each position coordinate plus an N(0, σ_p²) error, the inclination
/// and the azimuth each plus an N(0, σ²) error, and the MD exact (the pipe length is known).
///
/// It draws five standard normal deviates from `standard_normal`, always in the order north,
/// east, TVD, inclination, azimuth. The estimated attitude is rebuilt from the noisy
/// inclination and azimuth at toolface 180°: the next stage's toolface is referenced to the
/// high side, so the roll of a fix does not matter.
pub fn noisy_fix<F: FnMut() -> f64>(
    pose: &BitPose,
    noise: &FixNoise,
    standard_normal: &mut F,
) -> BitPose {
    let mut p = pose.position_m;
    for i in 0..3 {
        p[i] += noise.position_sd_m * standard_normal();
    }
    let (inc, azi) = inc_azi(&pose.axis());
    let inc = (inc + noise.inclination_sd_rad * standard_normal()).clamp(0.0, std::f64::consts::PI);
    let azi = azi + noise.azimuth_sd_rad * standard_normal();
    let t = tangent(inc, azi);
    let d = toolface_direction(&t, std::f64::consts::PI);
    BitPose {
        md_m: pose.md_m,
        position_m: Vector3::new(p[0], p[1], p[2]),
        attitude: attitude_from_axes(&t, &d),
    }
}

/// Closed loop: the job drilled stage by stage in the (sampled) wreck `truth`, starting with
/// `schedule` (the nominal plan). After each stage selected by `cl.replan`, a noisy fix of the
/// true pose ([`noisy_fix`]) is handed to the planner, which sees the *nominal* wreck
/// `nominal` (with `cl.search`) and the *estimated* pose and re-plans the rest of the job
/// ([`ValidWreckSpec::plan_from`], with the stage budget left, after the steers drilled: this
/// loop has no survey, so they are given as drilled, a fix's noise being on the pose). The
/// true bore continues from the true pose with the re-planned stages. A re-plan that returns an empty schedule keeps the remaining
/// stages. The job ends when the schedule is exhausted or the stage budget
/// (`nominal.max_stages`) is spent; a drill after a drill is the same stage (it lengthens
/// the drill, bounded by [`MAX_STAGES_DRILLED`]).
///
/// `standard_normal` supplies the N(0, 1) deviates of the fixes (five per fix); the caller
/// derives it from the sample's own random stream.
pub fn closed_loop<F: FnMut() -> f64>(
    truth: &ValidWreckSpec,
    nominal: &WreckSpec,
    schedule: &[BoreStage],
    cl: &ClosedLoop,
    standard_normal: &mut F,
) -> Result<BoreOutcome, StageError> {
    cl.validate("ensemble.closed_loop")?;
    // validated once: every re-plan below plans on it without checking again
    let planner_view = ValidWreckSpec::new(WreckSpec {
        search: cl.search,
        ..nominal.clone()
    })?;
    let budget = nominal.max_stages;
    let truth_bore = truth.bore();
    let mut pose = truth_bore.entry_pose();
    let mut remaining: Vec<BoreStage> = schedule.to_vec();
    remaining.reverse(); // pop from the back
    let mut drilled = Drilled::default();
    let (mut done, mut replans, mut drilled_stages) = (0usize, 0usize, 0usize);
    while let Some(stage) = remaining.pop() {
        if done >= budget || drilled_stages >= MAX_STAGES_DRILLED * budget {
            break;
        }
        let mut run = truth_bore.run_from(&pose, &[stage], Detail::Stations)?;
        if remaining.is_empty() {
            run = break_out(truth, &pose, stage, run)?;
        }
        pose = run.end;
        drilled_stages += 1;
        let surfaced = drilled.push(run);
        done = drilled.stages();
        if surfaced {
            break; // out of the seabed: the job is over
        }
        let due = match cl.replan {
            Replan::AfterSteer => matches!(stage, BoreStage::Steer { .. }),
            Replan::EveryStages(k) => drilled_stages % k == 0,
        };
        if due && !remaining.is_empty() && done < budget {
            let fix = noisy_fix(&pose, &cl.noise, standard_normal);
            let steers: Vec<SteerSpan> = drilled.records.iter().filter_map(SteerSpan::of).collect();
            let p = planner_view.plan_from(&fix, budget - done, &steers)?;
            replans += 1;
            if !p.report.schedule.is_empty() {
                remaining = p.report.schedule;
                remaining.reverse();
            }
        }
    }
    if drilled.stations.is_empty() {
        drilled.push(truth_bore.run_from(&pose, &[], Detail::Stations)?);
    }
    let (stages, run) = drilled.run(pose);
    Ok(assess(truth, &stages, &run, replans))
}

#[cfg(test)]
mod tests {
    use super::{break_out, Drilled};
    use crate::bore::{BoreStage, Detail};
    use crate::planner::ValidWreckSpec;
    use crate::site::grid::{Grid, GridSpec, Mudline, ValidMudline};

    /// Regression: a closed loop re-plans after every stage, and a re-plan after a drill
    /// often begins with a few more centimetres of drill. Each was counted as a stage of the
    /// budget, so the site wires of a job ran out of stages (24 of 25 spent on a 17-stage
    /// plan) and ended underground. A drill after a drill now lengthens it: one stage, and
    /// the same path as the single drill of the summed length.
    #[test]
    fn a_drill_after_a_drill_is_one_stage() {
        let w = ValidWreckSpec::new(crate::planner::tests::seabed_wreck()).unwrap();
        let bore = w.bore();
        let steer = w.plan().unwrap().report.schedule[..]
            .iter()
            .copied()
            .find(|s| matches!(s, BoreStage::Steer { .. }))
            .expect("the plan steers");
        let mut pose = bore.entry_pose();
        let mut drilled = Drilled::default();
        for stage in [
            BoreStage::Drill { length_m: 2.0 },
            BoreStage::Drill { length_m: 0.03 },
            BoreStage::Drill { length_m: 1.0 },
            steer,
            BoreStage::Drill { length_m: 0.5 },
        ] {
            let run = bore.run_from(&pose, &[stage], Detail::Stations).unwrap();
            pose = run.end;
            assert!(!drilled.push(run));
        }
        assert_eq!(drilled.stages(), 3);
        let (stages, run) = drilled.run(pose);
        assert!(
            matches!(stages[0], BoreStage::Drill { length_m } if (length_m - 3.03).abs() < 1e-12),
            "{stages:?}"
        );
        assert_eq!(stages[1], steer);
        assert_eq!(stages[2], BoreStage::Drill { length_m: 0.5 });
        let ids: Vec<usize> = run.stages.iter().map(|r| r.index).collect();
        assert_eq!(ids, [0, 1, 2]);
        assert!(
            (run.stages[0].md_end_m - 3.03).abs() < 1e-9,
            "{:?}",
            run.stages[0]
        );
        assert_eq!(run.stages[0].md_end_m, run.stages[1].md_start_m);
        // the merged schedule replays to the same end, to rounding
        let replay = bore.run(&stages, Detail::Stations).unwrap();
        assert!((replay.end.position_m - run.end.position_m).norm() < 1e-9);
    }

    /// Regression: the last drill's break-out took the seabed for the plane at depth 0, so
    /// under a gridded mudline shallower than that ahead a bore that ended 0.3 m below the
    /// mudline, rising, was left underground. It now runs on to where it meets the mudline.
    #[test]
    fn a_last_drill_breaks_out_through_a_gridded_mudline() {
        let flat = ValidWreckSpec::new(crate::planner::tests::seabed_wreck()).unwrap();
        let schedule = flat.plan().unwrap().report.schedule;
        let (last, before) = schedule.split_last().unwrap();
        assert!(matches!(last, BoreStage::Drill { .. }), "{schedule:?}");
        let bore = flat.bore();
        let start = bore
            .run_from(&bore.entry_pose(), before, Detail::Stations)
            .unwrap()
            .end;
        let end = bore
            .run_from(&start, &[*last], Detail::Stations)
            .unwrap()
            .end;
        // the mudline 0.3 m above where the last drill ends, from just behind its start on
        let shallow = end.position_m.z - 0.3;
        let (n0, cell) = (-20.0, 1.0);
        let rows = 160;
        let values: Vec<f64> = (0..rows)
            .flat_map(|r| {
                let north = n0 + r as f64 * cell;
                let z = if north >= start.position_m.x - 1.0 {
                    shallow
                } else {
                    0.0
                };
                [z; 41]
            })
            .collect();
        let grid = Grid::new(GridSpec {
            origin_east_m: -20.0,
            origin_north_m: n0,
            cell_east_m: 1.0,
            cell_north_m: cell,
            rows,
            cols: 41,
            values,
        })
        .unwrap();
        let mudline = ValidMudline::new(Mudline::Grid(std::sync::Arc::new(grid))).unwrap();
        let gridded = flat.clone().with_mudline(mudline.clone()).unwrap();
        let run = gridded
            .bore()
            .run_from(&start, &[*last], Detail::Stations)
            .unwrap();
        assert!(run.surfaced.is_none(), "the planned drill ends underground");
        assert!(mudline.depth_below(&run.end.position_m) > 0.29);
        let out = break_out(&gridded, &start, *last, run).unwrap();
        let at = out
            .surfaced
            .expect("the drill is pushed on through the mudline");
        assert!(out.end.md_m > end.md_m, "{at:?}");
    }

    /// Regression (the field family, `crate::field`): a job whose last stage was a steer,
    /// planned to surface, that ended a few centimetres under the seabed in the true soil was
    /// left there ("the bore ends underground at TVD 0.014 m"); only a last drill was pushed
    /// on. A last steer that ends underground rising is now followed by a drill to the
    /// seabed, and the bore surfaces; one that ends descending is kept as it is.
    #[test]
    fn a_last_steer_that_ends_underground_is_drilled_out() {
        let w = ValidWreckSpec::new(crate::planner::tests::seabed_wreck()).unwrap();
        let schedule = w.plan().unwrap().report.schedule;
        let (last, before) = schedule.split_last().unwrap();
        let BoreStage::Drill { length_m } = *last else {
            panic!("a seabed exit's plan ends with a drill: {schedule:?}");
        };
        // the last drill stopped 1.5 m short: the bit rising, under the seabed
        let mut head = before.to_vec();
        head.push(BoreStage::Drill {
            length_m: length_m - 1.5,
        });
        let bore = w.bore();
        let start = bore
            .run_from(&bore.entry_pose(), &head, Detail::Stations)
            .unwrap()
            .end;
        assert!(
            start.axis().z < 0.0 && start.position_m.z > 0.05,
            "{start:?}"
        );
        for propulsion_n in [1600.0, 2000.0, 2600.0] {
            let steer = BoreStage::Steer {
                toolface_rad: 0.0,
                propulsion_n,
            };
            let run = bore.run_from(&start, &[steer], Detail::Stations).unwrap();
            assert!(run.surfaced.is_none(), "the steer ends underground");
            assert!(run.end.axis().z < 0.0, "rising");
            let end_md = run.end.md_m;
            let out = break_out(&w, &start, steer, run).unwrap();
            assert_eq!(out.stages.len(), 2);
            assert_eq!(out.stages[0].stage, steer);
            assert!(matches!(out.stages[1].stage, BoreStage::Drill { .. }));
            assert!(out.surfaced.is_some(), "drilled out of the seabed");
            assert!(out.end.md_m > end_md);
        }
        // a steer that turns the bore down is not pushed on
        let mut down = start;
        let t = nalgebra::Vector3::new(1.0, 0.0, 0.3).normalize();
        let d = crate::bore::toolface_direction(&t, std::f64::consts::PI);
        down.attitude = crate::bore::attitude_from_axes(&t, &d);
        let steer = BoreStage::Steer {
            toolface_rad: std::f64::consts::PI,
            propulsion_n: 2000.0,
        };
        let run = bore.run_from(&down, &[steer], Detail::Stations).unwrap();
        assert!(run.end.axis().z > 0.0);
        let out = break_out(&w, &down, steer, run.clone()).unwrap();
        assert_eq!(out.stages.len(), 1);
        assert!(out.surfaced.is_none());
    }

    /// Regression: the surveyed loop re-planned on a view of the wreck without its gridded
    /// mudline (a flat seabed at depth 0). With a noiseless survey tool on the nominal soil
    /// under a sloping mudline, the loop must now drill the plan made under that mudline
    /// exactly as the open loop does: the remainder in hand stays feasible on the crew's view.
    #[test]
    fn the_surveyed_loop_plans_under_the_truth_s_gridded_mudline() {
        use crate::ensemble::{job_loop, SurveyedLoop};
        use crate::mwd::SurveyTool;
        // the seabed falling away 0.5 m every 100 m ahead
        let (rows, cols) = (141, 21);
        let values: Vec<f64> = (0..rows)
            .flat_map(|r| [0.005 * (r as f64 - 20.0); 21])
            .collect();
        let grid = Grid::new(GridSpec {
            origin_east_m: -10.0,
            origin_north_m: -20.0,
            cell_east_m: 1.0,
            cell_north_m: 1.0,
            rows,
            cols,
            values,
        })
        .unwrap();
        let mudline = ValidMudline::new(Mudline::Grid(std::sync::Arc::new(grid))).unwrap();
        let mut w = crate::planner::tests::seabed_wreck();
        w.exit_m.z = mudline.depth_at(w.exit_m.x, w.exit_m.y); // the target on the mudline
        let truth = ValidWreckSpec::new(w)
            .unwrap()
            .with_mudline(mudline)
            .unwrap();
        let plan = truth.plan().unwrap();
        assert!(plan.report.feasible, "{}", plan.report.reason);
        let schedule = plan.report.schedule;
        let open = super::open_loop(&truth, &schedule).unwrap();
        let quiet = SurveyTool {
            inclination_sd_rad: 0.0,
            azimuth_sd_rad: 0.0,
            ..SurveyTool::default()
        };
        let cfg = SurveyedLoop {
            tool: quiet,
            learning: Default::default(),
            search: truth.spec().search,
            replan_only_when_infeasible: true,
            repair: true,
            margins: crate::planner::PlanMargins::NONE,
        };
        let t = job_loop(&truth, truth.spec(), &schedule, &cfg, false, &mut || 0.0).unwrap();
        assert_eq!(t.outcome.replans, 0, "{:?}", t.violations);
        assert!(t.outcome.success && open.success, "{:?}", t.violations);
        assert_eq!(t.outcome.bore_length_m, open.bore_length_m);
    }
}
