//! Tests of the search.

use super::*;
use nalgebra::Rotation3;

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
