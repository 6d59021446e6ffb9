//! Tests of the bore.

use super::*;
use crate::site::grid::Mudline;
use crate::soil::Soil;
use crate::stage::run_stage;
use std::f64::consts::{FRAC_PI_2, PI};

fn spec() -> BoreSpec {
    let base = StageSpec::paper_baseline();
    BoreSpec {
        constants: base.constants,
        plate: base.plate,
        layers: base.seabed.layers.clone(),
        entry_m: Vector3::new(0.0, 0.0, 1.0),
        entry_inc_rad: FRAC_PI_2,
        entry_azi_rad: 0.0,
        solver: base.solver,
        drill_station_spacing_m: 0.5,
    }
}

/// A bore validated once runs its steer stages on one shared stage spec, set in place per
/// stage: on a seeded family of schedules it gives, to the bit, the runs of stage specs
/// built and validated afresh for every steer stage (`steer_stage_spec` + `run_stage`).
#[test]
fn shared_steer_stage_spec_equals_fresh_specs() {
    use crate::seed::splitmix64;
    use crate::stats::unit_f64;
    let valid = ValidBoreSpec::new(spec()).unwrap();
    for seed in 0..6u64 {
        let mut s = seed;
        let mut u = || unit_f64(splitmix64(&mut s));
        let mut pose = valid.entry_pose();
        for _ in 0..3 {
            let stage = BoreStage::Steer {
                toolface_rad: 2.0 * PI * u(),
                propulsion_n: 1500.0 + 2000.0 * u(),
            };
            let BoreStage::Steer {
                toolface_rad,
                propulsion_n,
            } = stage
            else {
                unreachable!()
            };
            let (fresh, _, _) = steer_stage_spec(&spec(), &pose, toolface_rad, propulsion_n);
            let (shared, _, _) = valid.steer_stage(&pose, toolface_rad, propulsion_n);
            assert_eq!(shared, fresh, "seed {seed}");
            let run = valid.run_from(&pose, &[stage], Detail::Stations).unwrap();
            let summary = run_stage(&fresh).unwrap().summary;
            assert_eq!(
                run.stages[0].summary.as_ref(),
                Some(&summary),
                "seed {seed}"
            );
            for detail in [Detail::Stations, Detail::StageEnds] {
                let again = run_bore_from(&spec(), &pose, &[stage], detail).unwrap();
                let once = valid.run_from(&pose, &[stage], detail).unwrap();
                assert_eq!(again, once, "seed {seed}");
            }
            pose = run.end;
        }
    }
}

/// A bore validated once still checks every schedule it is given, with the key paths of
/// `run_bore`; and its spec is rejected with `BoreSpec::validate`'s error.
#[test]
fn a_valid_bore_checks_its_schedules() {
    let valid = ValidBoreSpec::new(spec()).unwrap();
    let bad = [
        BoreStage::Drill { length_m: 1.0 },
        BoreStage::Steer {
            toolface_rad: PI,
            propulsion_n: -1.0,
        },
    ];
    let e = valid.run(&bad, Detail::StageEnds).unwrap_err().to_string();
    assert!(e.contains("schedule[1].propulsion_n"), "{e}");
    let mut s = spec();
    s.layers.clear();
    assert_eq!(
        ValidBoreSpec::new(s.clone()).unwrap_err(),
        s.validate().unwrap_err()
    );
}

/// At zero roll (toolface 180°, horizontal entry) one steer stage is the paper's 2D stage.
#[test]
fn zero_roll_reduces_to_the_2d_stage() {
    let s = spec();
    let sched = [BoreStage::Steer {
        toolface_rad: PI,
        propulsion_n: 3000.0,
    }];
    let bore = run_bore(&s, &sched, Detail::Stations).unwrap();
    let two_d = run_stage(&StageSpec::paper_baseline()).unwrap().summary;
    let end = bore.end;
    assert!((end.position_m.x - two_d.x_final_m).abs() < 1e-12);
    assert!(end.position_m.y.abs() < 1e-12);
    assert!((end.position_m.z - (1.0 + two_d.z_final_m)).abs() < 1e-12);
    let (inc, azi) = inc_azi(&end.axis());
    assert!((inc - (FRAC_PI_2 - two_d.theta_final_deg().to_radians())).abs() < 1e-12);
    assert!(azi.abs() < 1e-12);
    assert!((end.md_m - two_d.s_final_m).abs() < 1e-12);
    // the fast path (no output grid) ends at the same pose, to the bit
    let fast = run_bore(&s, &sched, Detail::StageEnds).unwrap();
    assert_eq!(fast.end, end);
}

#[test]
fn toolface_directions() {
    let t = tangent(FRAC_PI_2, 0.0); // horizontal, north
    let close = |a: Vector3<f64>, b: Vector3<f64>| (a - b).norm() < 1e-12;
    assert!(close(toolface_direction(&t, 0.0), -DOWN), "high side is up");
    assert!(close(toolface_direction(&t, PI), DOWN), "low side is down");
    assert!(
        close(
            toolface_direction(&t, FRAC_PI_2),
            Vector3::new(0.0, 1.0, 0.0)
        ),
        "right is east"
    );
    assert!(
        close(
            toolface_direction(&t, 1.5 * PI),
            Vector3::new(0.0, -1.0, 0.0)
        ),
        "left is west"
    );
}

/// The attitude carried by the bore equals J1(ω − π, I − π/2, A) of Eq. (5).
#[test]
fn attitude_is_j1() {
    for (inc, azi, tf) in [
        (1.2, 0.3, 0.0),
        (0.4, 2.0, 1.0),
        (2.0, 4.0, 3.5),
        (FRAC_PI_2, 0.0, PI),
    ] {
        let t = tangent(inc, azi);
        let d = toolface_direction(&t, tf);
        let a = attitude_from_axes(&t, &d);
        let b = attitude_from_survey(inc, azi, tf);
        assert!((a.matrix() - b.matrix()).norm() < 1e-12, "{inc} {azi} {tf}");
    }
}

#[test]
fn right_turn_goes_east_and_drill_is_straight() {
    let s = spec();
    let sched = [
        BoreStage::Drill { length_m: 2.0 },
        BoreStage::Steer {
            toolface_rad: FRAC_PI_2,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 5.0 },
    ];
    let bore = run_bore(&s, &sched, Detail::Stations).unwrap();
    let (inc, azi) = inc_azi(&bore.end.axis());
    assert!(
        (inc - FRAC_PI_2).abs() < 1e-9,
        "a right turn keeps a horizontal bore horizontal"
    );
    assert!(azi > 0.1 && azi < 0.5, "azimuth turned right: {azi}");
    assert!(bore.end.position_m.y > 0.5);
    assert!((bore.end.position_m.z - 1.0).abs() < 1e-9);
    // MD is non-decreasing and stations are finite
    assert!(bore.stations.windows(2).all(|w| w[1].md_m >= w[0].md_m));
    let layered = BoreSpec {
        layers: vec![
            Layer {
                top_depth_m: 0.0,
                soil: Soil::preset("soft").unwrap(),
            },
            Layer {
                top_depth_m: 3.0,
                soil: Soil::preset("hard").unwrap(),
            },
        ],
        ..s
    };
    let down = [
        BoreStage::Steer {
            toolface_rad: PI,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 10.0 },
        BoreStage::Steer {
            toolface_rad: PI,
            propulsion_n: 3000.0,
        },
    ];
    let b = run_bore(&layered, &down, Detail::StageEnds).unwrap();
    assert!(
        b.stages[2].depth_start_m > 3.0,
        "second steer starts in the hard layer"
    );
    assert!(
        b.stages[2].deflection_rad < b.stages[0].deflection_rad,
        "hard soil deflects less"
    );
}

#[test]
fn bend_measure() {
    let s = spec();
    let sched = [
        BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 3.0 },
    ];
    let bore = run_bore(&s, &sched, Detail::Stations).unwrap();
    let theta = bore.stages[0].deflection_rad;
    let k = max_axis_curvature(&bore.stations, 1.0);
    assert!((k - theta / 1.0).abs() < 1e-9, "{k} vs {theta}");
}

/// A plane mudline m = `depth` + `gn` · north on a grid over the bores of these tests.
fn plane_mudline(depth: f64, gn: f64) -> ValidMudline {
    // depth + gn · north over north −20..100 m, east −10..10 m
    crate::site::grid::north_sloping_mudline(depth, gn, (-20.0, 61), (-10.0, 11), 2.0)
}

fn schedules() -> Vec<Vec<BoreStage>> {
    let steer = |tf: f64| BoreStage::Steer {
        toolface_rad: tf,
        propulsion_n: 3000.0,
    };
    vec![
        vec![
            steer(PI),
            BoreStage::Drill { length_m: 4.0 },
            steer(FRAC_PI_2),
        ],
        vec![steer(0.0), steer(0.0), BoreStage::Drill { length_m: 30.0 }],
        vec![BoreStage::Drill { length_m: 2.0 }, steer(1.0), steer(5.5)],
    ]
}

/// Under a gridded mudline that is the flat seabed at depth 0, and under a flat one
/// 7 m below the datum with the entry 7 m deeper, a bore runs as on the flat seabed (to
/// round-off: these go through the mudline's own formulas), surfacings included.
#[test]
fn a_level_mudline_gives_the_flat_seabed_bore() {
    let flat = ValidBoreSpec::new(spec()).unwrap();
    let gridded = flat.clone().with_mudline(plane_mudline(0.0, 0.0)).unwrap();
    let mut deeper_spec = spec();
    deeper_spec.entry_m.z += 7.0;
    let deeper = ValidBoreSpec::new(deeper_spec)
        .unwrap()
        .with_mudline(ValidMudline::new(Mudline::Flat { depth_m: 7.0 }).unwrap())
        .unwrap();
    let same = flat.clone().with_mudline(ValidMudline::default()).unwrap();
    for sched in schedules() {
        for detail in [Detail::Stations, Detail::StageEnds] {
            let a = flat.run(&sched, detail).unwrap();
            assert_eq!(
                same.run(&sched, detail).unwrap(),
                a,
                "the default is the flat seabed"
            );
            let shift = Vector3::new(0.0, 0.0, 7.0);
            for (b, dz) in [
                (gridded.run(&sched, detail).unwrap(), Vector3::zeros()),
                (deeper.run(&sched, detail).unwrap(), shift),
            ] {
                assert_eq!(a.surfaced.is_some(), b.surfaced.is_some(), "{sched:?}");
                assert!(
                    (a.end.position_m + dz - b.end.position_m).norm() < 1e-9,
                    "{sched:?}"
                );
                assert_eq!(a.stages.len(), b.stages.len());
                for (x, y) in a.stages.iter().zip(&b.stages) {
                    assert!((x.depth_start_m - y.depth_start_m).abs() < 1e-9);
                }
            }
        }
    }
    assert!(schedules()
        .iter()
        .any(|s| flat.run(s, Detail::StageEnds).unwrap().surfaced.is_some()));
}

/// A steer stage under a sloping mudline starts at the depth below it, and its soil
/// depth changes along t and d by t·down − ∇m·t_h and d·down − ∇m·d_h.
#[test]
fn a_sloping_mudline_sets_the_steer_stage_depth_and_gradient() {
    let valid = ValidBoreSpec::new(spec())
        .unwrap()
        .with_mudline(plane_mudline(0.0, 0.05))
        .unwrap();
    let mut pose = valid.entry_pose();
    pose.position_m = Vector3::new(5.0, 0.0, 1.0); // the mudline is 0.25 m deep here
    let (stage, t, d) = valid.steer_stage(&pose, PI, 3000.0);
    assert!((stage.initial_depth_m - 0.75).abs() < 1e-12);
    assert!((t - Vector3::x()).norm() < 1e-12 && (d - DOWN).norm() < 1e-12);
    let [gt, gd] = stage.depth_gradient;
    assert!(
        (gt + 0.05).abs() < 1e-12 && (gd - 1.0).abs() < 1e-12,
        "{gt} {gd}"
    );
    let e = ValidBoreSpec::new(spec())
        .unwrap()
        .with_mudline(plane_mudline(3.0, 0.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("entry.depth_below_mudline_m = -2"), "{e}");
}

/// A drill rising 5° toward a seabed that rises 1:20 northward comes out where the line
/// meets the plane, 1 / (sin 5° − 0.05 cos 5°) m on (11.5 m on the flat seabed); a steer
/// up ends the bore on the mudline.
#[test]
fn a_bore_surfaces_on_a_sloping_mudline() {
    let mut s = spec();
    s.entry_inc_rad = FRAC_PI_2 + 5f64.to_radians();
    let valid = ValidBoreSpec::new(s)
        .unwrap()
        .with_mudline(plane_mudline(0.0, -0.05))
        .unwrap();
    let run = valid
        .run(&[BoreStage::Drill { length_m: 40.0 }], Detail::Stations)
        .unwrap();
    let (si, co) = 5f64.to_radians().sin_cos();
    let want = 1.0 / (si - 0.05 * co);
    let out = run.surfaced.expect("surfaced");
    assert!((out.md_m - want).abs() < 1e-9, "{} vs {want}", out.md_m);
    assert!(valid.mudline().depth_below(&out.position_m).abs() < 1e-9);
    let up = [
        BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 60.0 },
    ];
    for detail in [Detail::Stations, Detail::StageEnds] {
        let run = valid.run(&up, detail).unwrap();
        let out = run.surfaced.expect("surfaced");
        assert!(
            valid.mudline().depth_below(&out.position_m).abs() < 1e-9,
            "{detail:?}"
        );
        assert!(
            out.position_m.z < 0.0,
            "out where the seabed has risen above the datum"
        );
    }
}

/// On seeded sloping mudlines (up to 1:20, any direction) and seeded schedules, a bore
/// stays in the soil up to its end (the site's judge, between stations too), ends on the
/// mudline when it surfaces, and its stage-end run ends where its dense run does, to the
/// bit.
#[test]
fn bores_under_seeded_sloping_mudlines_stay_in_the_soil() {
    use crate::seed::splitmix64;
    use crate::site::grid::{Grid, GridSpec};
    use crate::site::measure::first_above_mudline;
    let mut surfaced = 0;
    for seed in 0..8u64 {
        let mut st = seed;
        let mut u = || (splitmix64(&mut st) >> 11) as f64 / (1u64 << 53) as f64;
        let (slope, dir) = (0.05 * u(), 2.0 * PI * u());
        let (gn, ge) = (slope * dir.cos(), slope * dir.sin());
        let values = (0..41)
            .flat_map(|r| (0..41).map(move |c| (r, c)))
            .map(|(r, c)| 20.0 + gn * (-40.0 + 2.0 * r as f64) + ge * (-40.0 + 2.0 * c as f64))
            .collect();
        let grid = Grid::new(GridSpec {
            origin_east_m: -40.0,
            origin_north_m: -40.0,
            cell_east_m: 2.0,
            cell_north_m: 2.0,
            rows: 41,
            cols: 41,
            values,
        })
        .unwrap();
        let mudline = Mudline::Grid(std::sync::Arc::new(grid));
        let mut s = spec();
        s.entry_m.z = 21.0;
        let valid = ValidBoreSpec::new(s)
            .unwrap()
            .with_mudline(ValidMudline::new(mudline.clone()).unwrap())
            .unwrap();
        let mut sched: Vec<BoreStage> = (0..3)
            .map(|_| BoreStage::Steer {
                toolface_rad: 2.0 * PI * u(),
                propulsion_n: 1500.0 + 2000.0 * u(),
            })
            .collect();
        sched.push(BoreStage::Drill { length_m: 25.0 });
        let dense = valid.run(&sched, Detail::Stations).unwrap();
        let ends = valid.run(&sched, Detail::StageEnds).unwrap();
        assert_eq!(dense.end, ends.end, "seed {seed}");
        let above = first_above_mudline(&dense.stations, &mudline, f64::INFINITY).unwrap();
        assert_eq!(above, None, "seed {seed}");
        if let Some(out) = dense.surfaced {
            assert!(
                valid.mudline().depth_below(&out.position_m).abs() < 1e-9,
                "seed {seed}"
            );
            surfaced += 1;
        }
    }
    assert!(surfaced >= 2, "the family surfaces: {surfaced} of 8");
}

/// Under a horizon that rises 0.2 m per m northward relative to a sloping mudline, each
/// steer stage of seeded northward schedules meets the layers a hand calculation gives at its
/// start point G: the second layer's top 3 − 0.2 · north below the mudline (the horizon
/// 23 − 0.18 · north, the mudline 20 + 0.02 · north; the first layer gone where that is ≤ 0,
/// north of 15 m).
/// The stage run alone from the same pose on a seabed with those layers ends where the
/// horizon bore's stage ends, to 1e-9 m (the grids' bilinear planes round differently from
/// the hand's), and the family meets soil that the layers at the entry would not give.
#[test]
fn a_tilted_horizon_gives_each_steer_stage_the_layers_at_its_start() {
    use crate::seed::splitmix64;
    use crate::site::horizon::LayerHorizons;
    let layers = |top: f64| {
        let (a, b) = (
            Soil::preset("paper-a").unwrap(),
            Soil::preset("middle").unwrap(),
        );
        if top > 0.0 {
            vec![
                Layer {
                    top_depth_m: 0.0,
                    soil: a,
                },
                Layer {
                    top_depth_m: top,
                    soil: b,
                },
            ]
        } else {
            vec![Layer {
                top_depth_m: 0.0,
                soil: b,
            }]
        }
    };
    let mudline = plane_mudline(20.0, 0.02);
    let bore = |top: f64| {
        let mut s = spec();
        s.layers = layers(top);
        s.entry_m = Vector3::new(0.0, 0.0, 21.5);
        ValidBoreSpec::new(s)
            .unwrap()
            .with_mudline(mudline.clone())
            .unwrap()
    };
    let tilted = bore(3.0)
        .with_horizons(LayerHorizons::new(vec![
            None,
            Some(plane_mudline(23.0, -0.18)),
        ]))
        .unwrap();
    let nominal = bore(3.0);
    let (mut differs, mut cropped) = (0, 0);
    for seed in 0..6u64 {
        let mut st = seed;
        let mut u = || (splitmix64(&mut st) >> 11) as f64 / (1u64 << 53) as f64;
        let mut pose = tilted.entry_pose();
        for k in 0..8 {
            let steer = BoreStage::Steer {
                toolface_rad: PI + (u() - 0.5),
                propulsion_n: 2000.0 + 1500.0 * u(),
            };
            let top = 3.0 - 0.2 * pose.position_m.x;
            cropped += usize::from(top <= 0.0);
            let got = tilted.run_from(&pose, &[steer], Detail::StageEnds).unwrap();
            let hand = bore(top)
                .run_from(&pose, &[steer], Detail::StageEnds)
                .unwrap();
            let (a, b) = (got.end.position_m, hand.end.position_m);
            assert!(
                (a - b).norm() < 1e-9,
                "seed {seed} stage {k} at north {:.2}: {a:?} vs the hand's {b:?}",
                pose.position_m.x
            );
            let fixed = nominal
                .run_from(&pose, &[steer], Detail::StageEnds)
                .unwrap();
            differs += usize::from((fixed.end.position_m - a).norm() > 1e-6);
            if got.surfaced.is_some() {
                break;
            }
            let drill = BoreStage::Drill {
                length_m: 2.0 + 4.0 * u(),
            };
            pose = tilted
                .run_from(&got.end, &[drill], Detail::StageEnds)
                .unwrap()
                .end;
            if pose.position_m.x > 95.0 {
                break;
            }
        }
    }
    assert!(
        differs >= 6,
        "the horizon changes the soil met: {differs} stages"
    );
    eprintln!("{differs} stages differ from the layers at the entry, {cropped} start where the first layer has cropped out");
}
