//! Planner tests: the shipped-like crossings, and one regression test per cause of issue 9.

use super::*;
use crate::bore::{stage_bend_curvature, Detail};

mod bend_across_replan;
use crate::stage::StageSpec;
use std::f64::consts::PI;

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
        exit_kind: ExitKind::Pit,
        clearance_m: 1.5,
        min_bend_radius_m: 10.0,
        bend_window_m: 3.0,
        max_stages: 25,
        propulsion_min_n: 1500.0,
        propulsion_max_n: 3500.0,
        search: SearchOptions::default(),
    }
}

/// A V1 wreck with a seabed exit: the wire comes out where the bore returns to the seabed.
/// The V1 bit steers weakly below 5 m (under 5° a steer at 3500 N), so the hull is a little
/// shallower than the pit wreck's and the crossing longer.
pub(crate) fn seabed_wreck() -> WreckSpec {
    WreckSpec {
        hull: HullProfile::boxed(30.0, 22.0, 2.5, 2.0),
        clearance_m: 1.0,
        exit_m: Vector3::new(70.0, 0.0, 0.0),
        exit_kind: ExitKind::Seabed,
        ..wreck()
    }
}

/// Replays a plan's schedule with dense stations: the same run, to the bit.
fn assert_replays(w: &WreckSpec, p: &Plan) {
    let run = crate::bore::run_bore(&w.bore, &p.report.schedule, Detail::Stations).unwrap();
    assert_eq!(run, p.report.run, "replay identity");
    let r = BoreReport::assess(w, p.report.schedule.clone(), run);
    assert_eq!(r.feasible, p.report.feasible);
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
    let rest = plan_from(&w, &mid, w.max_stages - done.len(), &[]).unwrap();
    assert!(rest.report.feasible, "{}", rest.report.reason);
    assert!(rest.report.exit_error_m <= w.exit_tolerance_m);
    assert!((rest.report.run.stations[0].position_m - mid.position_m).norm() < 1e-12);
}

/// Regression: re-planning from a fix about 2 m from the exit (closer than the shortest
/// tangent of a shape with drops, one bend window) panicked in the shooting's clamp of the
/// tangent (its upper end, twice the distance, was below its lower end). It now plans: an
/// answer, feasible or not, with a finite miss.
#[test]
fn replans_close_to_the_exit() {
    let w = wreck();
    let p = plan(&w).unwrap();
    let run = &p.report.run;
    let near = run
        .stations
        .iter()
        .rev()
        .find(|s| (s.position_m - w.exit_m).norm() > 2.0)
        .unwrap();
    let pose = crate::bore::BitPose {
        md_m: near.md_m,
        position_m: near.position_m,
        attitude: crate::bore::attitude_from_axes(
            &near.axis,
            &crate::bore::toolface_direction(&near.axis, PI),
        ),
    };
    let rest = plan_from(&w, &pose, 6, &[]).unwrap();
    assert!(rest.report.exit_error_m.is_finite());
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

/// Issue 9, cause 1: one propulsion for every steer, sized at the entry where the soil is
/// weakest. Now each steer picks its own: the plan's steers do not all push alike, none
/// overshoots its bend share, and the deep ones push harder than the shallowest.
#[test]
fn cause1_propulsion_per_stage() {
    // a bit that could push far harder than a 20 m bend radius allows near the seabed
    let w = WreckSpec {
        propulsion_max_n: 8000.0,
        min_bend_radius_m: 20.0,
        ..seabed_wreck()
    };
    let p = plan(&w).unwrap();
    assert!(p.report.feasible, "{}", p.report.reason);
    assert_replays(&w, &p);
    let cap = w.bend_window_m / w.min_bend_radius_m;
    let steers: Vec<(f64, f64, f64)> = p
        .report
        .run
        .stages
        .iter()
        .filter_map(|r| match r.stage {
            BoreStage::Steer { propulsion_n, .. } => {
                Some((r.depth_start_m, propulsion_n, r.deflection_rad))
            }
            _ => None,
        })
        .collect();
    assert!(steers.len() >= 2);
    let fs: Vec<f64> = steers.iter().map(|s| s.1).collect();
    assert!(
        fs.iter().any(|f| (f - fs[0]).abs() > 1.0),
        "one propulsion for all: {fs:?}"
    );
    for &(z, f, th) in &steers {
        assert!((w.propulsion_min_n..=w.propulsion_max_n).contains(&f));
        assert!(th <= cap * (1.0 + 1e-9), "{th} > {cap}");
        assert!(((f / 10.0).round() * 10.0 - f).abs() < 1e-9, "grid: {f}");
        // each steer fills its bend share, or pushes as hard as it may
        assert!(
            f == w.propulsion_max_n || th >= 0.5 * cap,
            "depth {z}: {f} N, {th} rad"
        );
    }
}

/// Issue 9, cause 2: the search checked bends more loosely than the judge (18.75 m accepted
/// against a 20 m limit). There is now one measure, on stage records: a stage-end run and the
/// dense run of the same schedule give the same value to the bit, and it bounds the dense
/// axis measure from above, so no accepted schedule can fail the dense check.
#[test]
fn cause2_one_bend_measure() {
    let w = seabed_wreck();
    let p = plan(&w).unwrap();
    let mut schedules = vec![p.report.schedule.clone()];
    // and a family of hand schedules with close and far steers, mixed toolfaces
    for (gap, tf) in [(0.5, 0.0), (1.0, 1.0), (2.9, 3.0), (3.1, 0.3), (0.0, 2.0)] {
        schedules.push(vec![
            BoreStage::Steer {
                toolface_rad: PI,
                propulsion_n: 2500.0,
            },
            BoreStage::Drill { length_m: gap },
            BoreStage::Steer {
                toolface_rad: tf,
                propulsion_n: 3000.0,
            },
            BoreStage::Drill { length_m: gap },
            BoreStage::Steer {
                toolface_rad: tf,
                propulsion_n: 2000.0,
            },
            BoreStage::Drill { length_m: 4.0 },
        ]);
    }
    for s in schedules {
        let dense = crate::bore::run_bore(&w.bore, &s, Detail::Stations).unwrap();
        let fast = crate::bore::run_bore(&w.bore, &s, Detail::StageEnds).unwrap();
        let k_dense = stage_bend_curvature(&dense.stages, w.bend_window_m);
        let k_fast = stage_bend_curvature(&fast.stages, w.bend_window_m);
        assert_eq!(k_dense, k_fast);
        let axis = crate::bore::max_axis_curvature(&dense.stations, w.bend_window_m);
        assert!(axis <= k_dense * (1.0 + 1e-9), "{axis} > {k_dense}");
    }
}

/// Issue 9, cause 3: the search stayed in the vertical plane of the entry azimuth, so a
/// target off it was out of reach. A target 10 % of the crossing's length east is planned.
#[test]
fn cause3_target_off_the_entry_plane() {
    for east in [7.0, -7.0] {
        let w = WreckSpec {
            exit_m: Vector3::new(70.0, east, 0.0),
            ..seabed_wreck()
        };
        let p = plan(&w).unwrap();
        assert!(p.report.feasible, "east {east}: {}", p.report.reason);
        let x = p.report.exit_point_m.unwrap();
        assert!(((x.x - 70.0).powi(2) + (x.y - east).powi(2)).sqrt() <= w.exit_tolerance_m);
        assert!(p.report.schedule.iter().any(|s| matches!(s,
            BoreStage::Steer { toolface_rad, .. } if toolface_rad.sin().abs() > 1e-6)));
        assert_replays(&w, &p);
    }
}

/// Issue 9, cause 4: a plan steered up at the entry and lifted the bit 7-11 mm out of the
/// seabed. A stage that would lift G out now ends `surfaced` at the seabed and ends the bore,
/// and the planner treats that as a constraint: from an entry on the seabed its plan stays in
/// the soil until it has passed the hull.
#[test]
fn cause4_no_lift_out_at_the_entry() {
    let mut w = seabed_wreck();
    w.bore.entry_m.z = 0.0;
    w.hull = HullProfile::boxed(30.0, 22.0, 2.0, 2.0);
    let up = [
        BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 10.0 },
    ];
    for detail in [Detail::Stations, Detail::StageEnds] {
        let run = crate::bore::run_bore(&w.bore, &up, detail).unwrap();
        let s = run.surfaced.expect("an up-steer at the seabed surfaces");
        assert_eq!(s.stage, 0);
        assert!(run.stages[0].surfaced && run.stages.len() == 1);
        assert!(run
            .stations
            .iter()
            .all(|st| st.position_m.z >= -crate::bore::SURFACE_TOL_M));
    }
    let p = plan(&w).unwrap();
    assert!(p.report.feasible, "{}", p.report.reason);
    let s = p.report.surfaced.unwrap();
    assert!(s.position_m.x > w.hull.extent().1);
    assert!(p
        .report
        .run
        .stations
        .iter()
        .all(|st| st.position_m.z >= -crate::bore::SURFACE_TOL_M));
    assert_replays(&w, &p);
}

/// Issue 9, cause 5: the exit was a 3D distance from the bore's end, and drills were not cut
/// at the seabed: a bore that surfaced 2.6 m short was reported as a 1.07 m miss, and a plan
/// that ended 0.82 m underground was marked feasible. Now the last drill is cut where the bore
/// returns to the seabed, the exit miss is that point's horizontal distance from the target,
/// and a bore that ends underground does not meet a seabed exit.
#[test]
fn cause5_exit_is_where_the_wire_comes_out() {
    let w = seabed_wreck();
    let p = plan(&w).unwrap();
    // drill on past the exit: the replay is cut at the seabed, at the same point
    let mut long = p.report.schedule.clone();
    if let Some(BoreStage::Drill { length_m }) = long.last_mut() {
        *length_m += 5.0;
    }
    let run = crate::bore::run_bore(&w.bore, &long, Detail::Stations).unwrap();
    let s = run.surfaced.unwrap();
    assert!(s.position_m.z.abs() < 1e-9);
    assert!((s.position_m - p.report.exit_point_m.unwrap()).norm() < 1e-9);
    // a bore that surfaces short: the miss is horizontal, from the surfacing point
    let short = vec![
        BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 3.5 },
        BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 3.5 },
        BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 100.0 },
    ];
    let run = crate::bore::run_bore(&w.bore, &short, Detail::Stations).unwrap();
    let r = BoreReport::assess(&w, as_drilled(&run), run.clone());
    let out = run.surfaced.unwrap().position_m;
    let want = ((out.x - 70.0).powi(2) + out.y.powi(2)).sqrt();
    assert!((r.exit_error_m - want).abs() < 1e-12);
    assert!(!r.feasible);
    // a bore that ends underground does not come out
    let under = vec![BoreStage::Drill { length_m: 20.0 }];
    let run = crate::bore::run_bore(&w.bore, &under, Detail::Stations).unwrap();
    let r = BoreReport::assess(&w, under, run);
    assert!(r.reason.contains("ends underground"), "{}", r.reason);
    assert!(r.exit_point_m.is_none());
}

/// Issue 9, cause 6: "needs a bend radius of 19.73 m" was only how tight one attempt bent.
/// An infeasible plan now carries bounds that hold for every schedule, says which binds, and
/// labels each number as a bound or as the best attempt's. Generated infeasible crossings
/// (hull deepened until the geometric bound is below the limit) are ruled out by the geometry;
/// keel 9 m down in 7 stages is a case no bound rules out, and the reason says so.
#[test]
fn cause6_infeasible_with_a_certificate() {
    // the generated infeasible crossings of this test are in `crate::crossing`'s tests
    // (`generated_infeasible_crossings_are_ruled_out_by_the_geometry`): the generator is built
    // on the planner, so the planner's tests do not import it
    let mut w = seabed_wreck();
    w.hull = HullProfile::boxed(30.0, 22.0, 9.0, 2.0);
    w.max_stages = 7;
    let p = plan(&w).unwrap();
    assert!(!p.report.feasible);
    let r = &p.report.reason;
    assert!(
        r.contains("no bound rules it out")
            && r.contains("(bound,")
            && r.contains("(bounds, any direction)")
            && r.contains("best attempt"),
        "{r}"
    );
}

/// The geometric bound holds for every feasible plan: a plan never bends more gently than it.
#[test]
fn feasible_plans_respect_the_geometric_bound() {
    for w in [seabed_wreck(), wreck()] {
        let p = plan(&w).unwrap();
        assert!(p.report.feasible, "{}", p.report.reason);
        assert!(p.report.tightest_radius_m <= p.bounds.geometric_radius_m * (1.0 + 1e-6));
        assert!(super::search::steers(&p.report.schedule) >= p.bounds.steers_lower_bound);
        assert_replays(&w, &p);
    }
}

/// The re-plans' margins: shares outside [0.05, 1] are refused by name; no margins leave the
/// wreck as it is, to the bit; a plan within the default margins meets the tightened exit
/// and bend limits, and so the true ones.
#[test]
fn margins_tighten_the_judge_and_none_changes_nothing() {
    let w = wreck();
    assert_eq!(PlanMargins::NONE.apply(&w), w);
    assert!(PlanMargins::NONE.is_none() && !PlanMargins::default().is_none());
    PlanMargins::default().validate("m").unwrap();
    for (bad, key) in [
        (
            PlanMargins {
                exit_tolerance_share: 0.0,
                ..PlanMargins::default()
            },
            "m.exit_tolerance_share",
        ),
        (
            PlanMargins {
                bend_curvature_share: 1.2,
                ..PlanMargins::default()
            },
            "m.bend_curvature_share",
        ),
        (
            PlanMargins {
                bend_curvature_share: f64::NAN,
                ..PlanMargins::default()
            },
            "m.bend_curvature_share",
        ),
        (
            PlanMargins {
                bend_curvature_share: 1e-310,
                ..PlanMargins::default()
            },
            "m.bend_curvature_share",
        ),
    ] {
        let e = bad.validate("m").unwrap_err();
        assert_eq!(e.name.to_string(), key, "{e}");
    }
    let m = PlanMargins::default();
    let t = m.apply(&w);
    assert_eq!(
        t.exit_tolerance_m,
        w.exit_tolerance_m * m.exit_tolerance_share
    );
    assert_eq!(
        t.min_bend_radius_m,
        w.min_bend_radius_m / m.bend_curvature_share
    );
    let valid = ValidWreckSpec::new(w.clone()).unwrap();
    let p = valid.tightened(&m).plan().unwrap();
    assert!(p.report.feasible, "{}", p.report.reason);
    assert!(p.report.exit_error_m <= t.exit_tolerance_m);
    assert!(p.report.tightest_radius_m >= t.min_bend_radius_m);
    let on_the_constraints = BoreReport::assess(&w, p.report.schedule.clone(), p.report.run);
    assert!(on_the_constraints.feasible, "{}", on_the_constraints.reason);
}

/// A search on a candidate budget: on a wreck the search finds no schedule for (the pit
/// wreck within 8 stages, which the geometric bound does not rule out), it gives up after
/// the stage count at which the budget is spent (fewer candidates than the full search), and
/// says so; on a feasible wreck a budget it never reaches changes nothing.
#[test]
fn a_search_on_a_budget_gives_up_and_says_so() {
    let mut w = wreck();
    w.max_stages = 8;
    let valid = ValidWreckSpec::new(w.clone()).unwrap();
    let start = valid.bore().entry_pose();
    let full = valid.plan_from(&start, w.max_stages, &[]).unwrap();
    let within = valid
        .plan_from_within(&start, w.max_stages, &[], Some(1))
        .unwrap();
    assert!(!full.report.feasible && !within.report.feasible);
    if full.report.reason.contains("given up") {
        panic!("no budget, no giving up: {}", full.report.reason);
    }
    assert!(
        within.candidates < full.candidates,
        "{} against {}: the budget must stop the search early",
        within.candidates,
        full.candidates
    );
    assert!(
        within
            .report
            .reason
            .contains("given up: the budget of 1 spent at"),
        "{}",
        within.report.reason
    );
    let w = wreck();
    let valid = ValidWreckSpec::new(w.clone()).unwrap();
    let start = valid.bore().entry_pose();
    let free = valid.plan_from(&start, w.max_stages, &[]).unwrap();
    let ample = valid
        .plan_from_within(&start, w.max_stages, &[], Some(free.candidates))
        .unwrap();
    assert_eq!(free.report.schedule, ample.report.schedule);
    assert_eq!(free.candidates, ample.candidates);
}

/// Issue 28: a bore that ends 18 m underground reported "exit miss 2.412 m", the horizontal
/// part only. The exit miss of a seabed exit that is never reached is the 3D distance from the
/// bore's end to the target.
#[test]
fn issue_28_the_miss_of_a_bore_that_never_surfaces_is_3d() {
    let w = seabed_wreck();
    let bore = ValidBoreSpec::new(w.bore.clone()).unwrap();
    // straight down the entry's line, far past the exit's north: it never comes out
    let schedule = [BoreStage::Drill { length_m: 70.0 }];
    let run = bore.run(&schedule, Detail::Stations).unwrap();
    assert!(run.surfaced.is_none());
    let a = assess(&w, &schedule, &run);
    let end = run.end.position_m;
    assert!(end.z > 10.0, "ends {} m underground", end.z);
    assert_eq!(a.exit_error_m, (end - w.exit_m).norm());
    assert!(a.exit_error_m > end.z, "{} m", a.exit_error_m);
}

/// Issue 28: the programme is judged at the precision it is printed at: every stage of a
/// plan is quantised (1 mm, 1 N, 0.1°; a seabed exit's last drill the next millimetre past its
/// cut), and replaying it gives the plan's run, to the bit.
#[test]
fn issue_28_plans_are_quantised() {
    let w = seabed_wreck();
    let p = plan(&w).unwrap();
    assert!(p.report.feasible, "{}", p.report.reason);
    for s in &p.report.schedule {
        assert_eq!(s.quantised(), *s, "{s:?}");
    }
    let bore = ValidBoreSpec::new(w.bore.clone()).unwrap();
    let replay = bore.run(&p.report.schedule, Detail::Stations).unwrap();
    assert_eq!(replay, p.report.run);
}
