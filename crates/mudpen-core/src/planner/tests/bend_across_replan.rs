//! Regression: the bend limit broken across a re-plan.
//!
//! The bug: a remainder re-planned on the job (`plan_from`, `repair_from`) was judged by the
//! bend measure of its own stage records only. A re-plan made right after a steer starts, in
//! every shape with drops, with a steer at the start, and that steer shares its bend window
//! with the steer just drilled: each fitted its own share of the budget, but together they
//! bent the wire tighter than the minimum bend radius. The judge accepted the remainder, and
//! the whole bore as drilled failed the planner's own judge (`assess`). In a diagnostic of
//! 100 samples of `examples/ensemble-bore.toml`, 10 of the 18 closed-loop failures were this.
//!
//! The remainder is now judged with the steers drilled ([`SoFar::steers`], measured by
//! [`assess_after`]), and the search leaves their share of the window to them.

use super::super::*;
use crate::bore::{BoreRun, Detail, SteerSpan};

/// The whole bore: the drilled run followed by the remainder's run from its end, its stage
/// records re-indexed and its stations after the junction appended.
fn joined(drilled: &BoreRun, rest: &BoreRun) -> (Vec<BoreStage>, BoreRun) {
    let mut run = drilled.clone();
    for r in &rest.stages {
        let mut r = r.clone();
        r.index += drilled.stages.len();
        run.stages.push(r);
    }
    run.stations.extend_from_slice(&rest.stations[1..]);
    run.end = rest.end;
    run.surfaced = rest.surfaced;
    (as_drilled(&run), run)
}

/// Whether the whole bore breaks the bend limit ([`assess`]'s own test).
fn bend_broken(w: &WreckSpec, schedule: &[BoreStage], run: &BoreRun) -> bool {
    assess(w, schedule, run).curvature_rad_m > (1.0 / w.min_bend_radius_m) * (1.0 + 1e-9)
}

/// The plan's steer ends with a drill next: the drilled history ends with a steer, and the
/// remainder in hand starts with the drill that kept the next steer out of its window.
fn junctions(w: &ValidWreckSpec, p: &Plan) -> Vec<(usize, BoreRun)> {
    let sched = &p.report.schedule;
    (1..sched.len() - 1)
        .filter(|&k| {
            matches!(sched[k - 1], BoreStage::Steer { .. })
                && matches!(sched[k], BoreStage::Drill { .. })
        })
        .map(|k| (k, w.bore().run(&sched[..k], Detail::Stations).unwrap()))
        .collect()
}

/// From an exact pose right after each drilled steer of the planned crossing (the pit wreck
/// and the seabed-exit wreck), the search without the drilled history proposes remainders
/// that the old judge (no drilled steers) accepts but that break the bend limit across the
/// junction: the new judge refuses every one of them, and the remainder in hand (the plan's
/// own rest) is still accepted by it. `plan_from` with the drilled steers then returns a
/// feasible remainder whose whole bore, drilled history first, meets every constraint of
/// [`assess`], the bend limit included.
#[test]
fn a_replan_after_a_steer_keeps_the_bend_limit_across_the_junction() {
    let mut broken_before = 0;
    for spec in [tests::wreck(), tests::seabed_wreck()] {
        let w = ValidWreckSpec::new(spec).unwrap();
        let p = w.plan().unwrap();
        assert!(p.report.feasible, "{}", p.report.reason);
        for (k, drilled) in junctions(&w, &p) {
            let start = drilled.end;
            let left = w.max_stages - k;
            let steers: Vec<SteerSpan> = drilled.stages.iter().filter_map(SteerSpan::of).collect();
            let with = SoFar {
                stations: &drilled.stations,
                steers: &steers,
            };
            let without = SoFar {
                stations: &drilled.stations,
                steers: &[],
            };
            // the remainder in hand is the plan's own rest: both judges accept it
            let hand = &p.report.schedule[k..];
            assert!(remainder_feasible(&w, &start, hand, left, with).unwrap());
            assert!(remainder_feasible(&w, &start, hand, left, without).unwrap());

            let old = w.plan_from(&start, left, &[]).unwrap();
            let (whole_s, whole) = joined(&drilled, &old.report.run);
            if old.report.feasible && bend_broken(&w, &whole_s, &whole) {
                broken_before += 1;
                let rest = &old.report.schedule;
                assert!(
                    remainder_feasible(&w, &start, rest, left, without).unwrap(),
                    "after {k} stages: the old judge accepted it"
                );
                assert!(
                    !remainder_feasible(&w, &start, rest, left, with).unwrap(),
                    "after {k} stages: the new judge refuses it"
                );
            }

            let new = w.plan_from(&start, left, &steers).unwrap();
            assert!(new.report.feasible, "after {k} stages: {}", new.report.reason);
            let (whole_s, whole) = joined(&drilled, &new.report.run);
            let a = assess(&w, &whole_s, &whole);
            assert!(
                a.feasible(),
                "after {k} stages, the whole bore: {:?}",
                a.violations
            );
            assert!(remainder_feasible(&w, &start, &new.report.schedule, left, with).unwrap());
        }
    }
    assert!(
        broken_before >= 2,
        "only {broken_before} re-plans broke the bend limit without the history: the test tests little"
    );
}

/// The junction's bend measure, by hand: a drilled steer of 0.2 rad ending 1 m before the
/// start and a remainder steer of 0.15 rad starting there share a 3 m window (0.35 / 3 rad/m);
/// a drilled steer ending 3.5 m before the start does not join (the remainder's own 0.05 rad/m);
/// and a run of drilled steers alone is not the remainder's to answer for.
#[test]
fn the_junction_bend_measure_by_hand() {
    let w = ValidWreckSpec::new(tests::wreck()).unwrap();
    let start = w.bore().entry_pose();
    let steer = BoreStage::Steer {
        toolface_rad: 0.0,
        propulsion_n: 2500.0,
    };
    let run = w.bore().run_from(&start, &[steer], Detail::StageEnds).unwrap();
    let mut rec = run.stages[0].clone();
    rec.deflection_rad = 0.15;
    let md0 = rec.md_start_m;
    let span = |end: f64, d: f64| SteerSpan {
        md_start_m: end - 0.5,
        md_end_m: end,
        deflection_rad: d,
    };
    let k = |drilled: &[SteerSpan]| {
        crate::bore::bend_curvature_after(drilled, std::slice::from_ref(&rec), 3.0)
    };
    assert_eq!(k(&[]), 0.15 / 3.0);
    assert_eq!(k(&[span(md0 - 1.0, -0.2)]), (0.2 + 0.15) / 3.0);
    assert_eq!(k(&[span(md0 - 3.5, 0.2)]), 0.15 / 3.0);
    // two drilled steers of 0.4 rad between them: their own window is not counted
    assert_eq!(
        k(&[span(md0 - 4.0, 0.2), span(md0 - 3.6, 0.2)]),
        0.15 / 3.0
    );
    assert_eq!(
        crate::bore::stage_bend_curvature(std::slice::from_ref(&rec), 3.0),
        k(&[])
    );
}
