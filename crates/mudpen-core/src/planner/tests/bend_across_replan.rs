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
use std::f64::consts::PI;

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

/// Drilled histories that end with a steer: from the entry, a drill of `a` m then one steer at
/// toolface `tf` (0: a build, π: a drop) with propulsion `f`.
fn histories() -> Vec<Vec<BoreStage>> {
    let mut out = Vec::new();
    for a in [1.0, 4.0] {
        for tf in [0.0, PI] {
            for f in [2500.0, 3500.0] {
                out.push(vec![
                    BoreStage::Drill { length_m: a },
                    BoreStage::Steer {
                        toolface_rad: tf,
                        propulsion_n: f,
                    },
                ]);
            }
        }
    }
    out
}

/// A seeded family of drilled histories ending with a steer (a drill, then a build or a
/// drop, gentle or hard; the pit wreck and the seabed-exit wreck), re-planned from the exact
/// pose at the steer's end:
/// - (a) the search without the history proposes remainders that the old judge (no drilled
///   steers) accepts and whose first steer breaks the bend limit across the junction (the
///   whole bore fails [`assess`]); the new judge refuses every one of them;
/// - (b) `plan_from` with the drilled steers returns, from most of those poses (all but at
///   most a quarter), a feasible remainder whose whole bore, drilled history first, meets
///   every constraint of [`assess`], the bend limit included, and which the new judge
///   accepts; from the others an infeasible verdict with a simulated best attempt, never a
///   remainder that breaks the limit.
#[test]
fn a_replan_after_a_steer_keeps_the_bend_limit_across_the_junction() {
    let (mut broken_before, mut replanned, mut not_replanned) = (0, 0, 0);
    for spec in [tests::wreck(), tests::seabed_wreck()] {
        let w = ValidWreckSpec::new(spec).unwrap();
        for done in histories() {
            let drilled = w.bore().run(&done, Detail::Stations).unwrap();
            let start = drilled.end;
            let left = w.max_stages - done.len();
            let steers: Vec<SteerSpan> = drilled.stages.iter().filter_map(SteerSpan::of).collect();
            let with = SoFar {
                stations: &drilled.stations,
                steers: &steers,
            };
            let without = SoFar {
                stations: &drilled.stations,
                steers: &[],
            };
            let old = w.plan_from(&start, left, &[]).unwrap();
            let (whole_s, whole) = joined(&drilled, &old.report.run);
            if !(old.report.feasible && bend_broken(&w, &whole_s, &whole)) {
                continue;
            }
            broken_before += 1;
            let rest = &old.report.schedule;
            assert!(
                remainder_feasible(&w, &start, rest, left, without).unwrap(),
                "after {done:?}: the old judge accepted it"
            );
            assert!(
                !remainder_feasible(&w, &start, rest, left, with).unwrap(),
                "after {done:?}: the new judge refuses it"
            );

            let new = w.plan_from(&start, left, &steers).unwrap();
            if !new.report.feasible {
                // no remainder within the bend limit found from this pose (the no-history
                // plan may be a level-hold-build shape whose first steers the junction's
                // window caps): an honest verdict, with a simulated attempt
                assert!(
                    !new.report.schedule.is_empty() && new.report.reason.contains("best"),
                    "after {done:?}: {}",
                    new.report.reason
                );
                not_replanned += 1;
                continue;
            }
            replanned += 1;
            let (whole_s, whole) = joined(&drilled, &new.report.run);
            let a = assess(&w, &whole_s, &whole);
            assert!(
                a.feasible(),
                "after {done:?}, the whole bore: {:?}",
                a.violations
            );
            assert!(remainder_feasible(&w, &start, &new.report.schedule, left, with).unwrap());
        }
    }
    assert!(
        broken_before >= 2,
        "only {broken_before} re-plans broke the bend limit without the history: the test tests little"
    );
    // most poses get a remainder within the bend limit (not every one since the
    // level-hold-build shapes: they find a no-history plan from a pose where the search
    // with the history finds none)
    assert!(
        replanned >= 2 && not_replanned * 4 <= broken_before,
        "{replanned} re-planned, {not_replanned} not, of {broken_before}"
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
    let run = w
        .bore()
        .run_from(&start, &[steer], Detail::StageEnds)
        .unwrap();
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
    assert_eq!(k(&[span(md0 - 4.0, 0.2), span(md0 - 3.6, 0.2)]), 0.15 / 3.0);
    assert_eq!(
        crate::bore::stage_bend_curvature(std::slice::from_ref(&rec), 3.0),
        k(&[])
    );
}
