//! Tests of the search.

use super::*;
use nalgebra::{Rotation3, Vector3};

/// The steer memo answers only a steer simulated from the same pose, toolface and
/// propulsion: a pose, toolface or propulsion changed in any one component (by a bit, or
/// by a sign) is simulated afresh, and every answer is the fresh simulation's, to the bit.
#[test]
fn the_steer_memo_answers_only_the_same_steer() {
    let w = super::super::tests::wreck();
    let bore = ValidBoreSpec::new(w.bore.clone()).unwrap();
    let start = bore.entry_pose();
    let ctx = Ctx::new(&w, &bore, &start, &[]);
    let bump = |x: f64| f64::from_bits(x.to_bits() + 1);
    let mut poses = vec![start];
    let mut p = start;
    p.md_m = bump(p.md_m);
    poses.push(p);
    for i in 0..3 {
        let mut p = start;
        p.position_m[i] += 0.1;
        poses.push(p);
    }
    let tilt = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.05);
    poses.push(BitPose {
        attitude: tilt * start.attitude,
        ..start
    });
    let roll = Rotation3::from_axis_angle(&Vector3::x_axis(), 0.3);
    poses.push(BitPose {
        attitude: start.attitude * roll,
        ..start
    });
    let mut seen = 0;
    for _pass in 0..2 {
        for pose in &poses {
            for tf in [PI, PI - 0.2, 0.0] {
                for f in [1500.0, 2500.0] {
                    let stage = BoreStage::Steer {
                        toolface_rad: tf,
                        propulsion_n: f,
                    };
                    let memo = ctx.steer_run(pose, tf, f).unwrap();
                    let fresh = ctx
                        .fast_bore
                        .run_derived(pose, &[stage], Detail::StageEnds)
                        .unwrap();
                    assert_eq!(memo, fresh, "pose {pose:?}, toolface {tf}, {f} N");
                    seen += 1;
                }
            }
        }
    }
    let held = ctx.steers.lock().unwrap().len();
    assert_eq!(held, poses.len() * 6, "one entry per distinct steer");
    assert_eq!(seen, 2 * held);
}

/// Level-hold-build shapes on seeded V1 layered crossings: the descent solved for a hold
/// depth puts the bit there (to the solve's centimetre, or deeper at the shortest descent or
/// just past a jump of the depth; regression: a stalled regula falsi returned a descent
/// 4.35 m too deep for V1 layered seed 7000),
/// the level-off steers turn the bore towards level (within a degree on at least three
/// shapes), and every shot that does
/// not come out early has the shape's stage count.
#[test]
fn hold_shapes_level_off_at_their_depth() {
    use crate::crossing::{generate, GeneratorOptions, SeabedKind};
    let opts = GeneratorOptions::v1(SeabedKind::Layered, true);
    let (mut solved, mut levelled) = (0, 0);
    for seed in 0..3u64 {
        let c = generate(7000 + seed, &opts).unwrap();
        let w = &c.wreck;
        let bore = ValidBoreSpec::new(w.bore.clone()).unwrap();
        let start = bore.entry_pose();
        let ctx = Ctx::new(w, &bore, &start, &[]);
        let limits = Limits {
            judge: w,
            clear_m: 0.0,
            steers_estimate: 0,
            proven: false,
        };
        let envelope = w.hull.deepest_m() + w.clearance_m;
        let shapes = limits.hold_shapes(envelope);
        for shape in shapes.iter().filter(|s| s.drops == 0 && s.builds == 2) {
            assert!(shape.hold_depth_m > envelope, "{shape:?}");
            let Some(l1) = ctx.descent_m(shape).unwrap() else {
                continue;
            };
            let d = ctx
                .shoot_part(shape, l1, 0.0, 0.0, Part::Descent)
                .unwrap()
                .expect("the solved descent stays in the soil");
            let z = d.run.end.position_m.z;
            let lo = shape.shortest_solved_m();
            // or deeper, at the shortest descent or just past a jump of the depth (a
            // millimetre shorter leaves the bit above it)
            let jumped = || {
                let l0 = crate::programme::quantise_length_m(l1 - 0.001);
                ctx.shoot_part(shape, l0, 0.0, 0.0, Part::Descent)
                    .unwrap()
                    .is_some_and(|s| s.run.end.position_m.z < shape.hold_depth_m)
            };
            assert!(
                (z - shape.hold_depth_m).abs() < 0.01
                    || (z > shape.hold_depth_m && (l1 == lo || jumped())),
                "seed {seed}: depth {z} for {} at {l1} m, {shape:?}",
                shape.hold_depth_m
            );
            // the level-off steers turn the bore towards level (a shape with too few of them
            // for the entry's dip holds a shallower dip; the ones with enough level off)
            let dip = d.run.end.axis().z.asin().to_degrees();
            let entry_dip = start.axis().z.asin().to_degrees();
            assert!(dip < entry_dip, "seed {seed}: dip {dip} deg, {shape:?}");
            levelled += usize::from(dip.abs() < 1.0);
            // (a shot that came out before its last stage is cut there)
            for shot in ctx.solve(shape).unwrap() {
                let early = shot
                    .run
                    .surfaced
                    .is_some_and(|s| s.stage + 1 < shape.stage_count());
                assert!(
                    early || shot.schedule.len() == shape.stage_count(),
                    "{} stages, {shape:?}",
                    shot.schedule.len()
                );
            }
            solved += 1;
        }
    }
    assert!(solved >= 3, "only {solved} shapes reached their hold depth");
    assert!(
        levelled >= 3,
        "only {levelled} shapes levelled off within a degree"
    );
}

/// A mudline of the plane depth = `slope` · north (rising northwards for a negative slope),
/// on a grid over north −10..110 m and east −20..20 m.
fn sloping_mudline(slope: f64) -> crate::site::grid::ValidMudline {
    crate::site::grid::north_sloping_mudline(0.0, slope, (-10.0, 121), (-20.0, 41), 1.0)
}

/// Regression (the job ensemble of `examples/job-barge`): the final drill of every shot and
/// repair was solved to depth 0, the entry's mudline, so on a site whose mudline rises
/// towards the exit (a 1:50 slope: 0.5-1.2 m above the entry's at the exit) the drill ended
/// 0.3-0.6 m under the mudline, and every re-plan's repair and most of its shots were
/// refused ("the bore ends underground"). The final drill now runs to the mudline itself:
/// on mudlines sloping either way, from rising poses at several dips, it comes up through
/// the mudline within the overshoot of the crossing; on the flat seabed it is the closed
/// form it was.
#[test]
fn the_final_drill_runs_to_the_mudline_not_to_depth_zero() {
    let w = super::super::tests::seabed_wreck();
    let flat = ValidBoreSpec::new(w.bore.clone()).unwrap();
    let mut crossed = 0;
    for slope in [-0.03, -0.02, 0.0, 0.02, 0.03] {
        let bore = flat.clone().with_mudline(sloping_mudline(slope)).unwrap();
        for (north, below, dip_deg) in [(40.0, 3.0, -8.0), (50.0, 2.0, -12.0), (55.0, 1.0, -5.0)] {
            let depth = slope * north + below;
            let dip = f64::to_radians(dip_deg);
            let t = Vector3::new(dip.cos(), 0.0, dip.sin());
            let pose = BitPose {
                md_m: 0.0,
                position_m: Vector3::new(north, 0.0, depth),
                attitude: crate::bore::attitude_from_axes(
                    &t,
                    &crate::bore::toolface_direction(&t, std::f64::consts::PI),
                ),
            };
            let l = final_drill_m(&w, &bore, &pose).expect("a rising bore comes out");
            // the plane's crossing: depth + s t.z = slope (north + s t.x), looked for up to
            // the exit's tolerance circle
            let s = (depth - slope * north) / (slope * t.x - t.z);
            let max_m = (w.exit_m.x - north + w.exit_tolerance_m) / t.x;
            assert!(
                (l - SEABED_OVERSHOOT_M - s.min(max_m)).abs() < 1e-6,
                "slope {slope}: drill {l} for a crossing at {s} (circle at {max_m})"
            );
            let run = bore
                .run_from(&pose, &[BoreStage::Drill { length_m: l }], Detail::Stations)
                .unwrap();
            if s <= max_m {
                crossed += 1;
                let up = run
                    .surfaced
                    .expect("the final drill comes up through the mudline");
                assert!((up.md_m - s).abs() < 1e-6, "{up:?} against {s}");
            } else {
                assert!(
                    run.surfaced.is_none(),
                    "beyond the circle it ends underground"
                );
            }
            if slope == 0.0 {
                // the flat seabed's closed form, which the level grid bisects to 1e-12
                let closed = final_drill_m(&w, &flat, &pose).unwrap();
                assert_eq!(closed, depth / -t.z + SEABED_OVERSHOOT_M);
                assert!((closed - l).abs() < 1e-9, "{closed} against {l}");
            }
        }
    }
    assert!(crossed >= 12, "{crossed} of 15 cross within the circle");
    // a drill that would come up beyond the exit's tolerance circle is followed only to it
    let bore = flat.clone().with_mudline(sloping_mudline(0.02)).unwrap();
    let t = Vector3::new(1.0, 0.0, -0.001).normalize();
    let pose = BitPose {
        md_m: 0.0,
        position_m: Vector3::new(40.0, 0.0, 3.0),
        attitude: crate::bore::attitude_from_axes(
            &t,
            &crate::bore::toolface_direction(&t, std::f64::consts::PI),
        ),
    };
    let reach = w.exit_m.x - 40.0 + w.exit_tolerance_m;
    let l = final_drill_m(&w, &bore, &pose).unwrap();
    assert!((l - SEABED_OVERSHOOT_M - reach / t.x).abs() < 1e-9, "{l}");
}

/// On a mudline rising 1:50 towards the exit the planner plans the seabed wreck, and its
/// bore comes up through the mudline (before the fix above its shots ended underground).
#[test]
fn a_crossing_whose_mudline_rises_to_the_exit_plans() {
    let w = super::super::tests::seabed_wreck();
    let v = crate::planner::ValidWreckSpec::new(w)
        .unwrap()
        .with_mudline(sloping_mudline(-0.02))
        .unwrap();
    let p = v.plan().unwrap();
    assert!(p.report.feasible, "{}", p.report.reason);
    let up = p
        .report
        .run
        .surfaced
        .expect("it comes up through the mudline");
    assert!(v.bore().mudline().depth_below(&up.position_m).abs() < 1e-6);
}
