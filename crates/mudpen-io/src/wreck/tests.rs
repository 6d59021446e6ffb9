//! Unit tests of the wreck file, the schedule CSV and the output renderers.

use super::*;
use crate::config::DEFAULT_INITIAL_DEPTH_M;
use crate::figures::theme::{BORE, LEGEND_BORDER, PALETTE, STEER};
use mudpen_core::bore::StationKind;
use mudpen_core::bore::{entry_pose, run_bore, Detail, DOWN};
use mudpen_core::params::BitConstants;
use mudpen_core::planner::{ExitKind, HullProfile, SearchOptions};
use plotters::style::RGBColor;
use std::collections::HashMap;
use std::f64::consts::PI;

/// A minimal valid wreck file (no include); tests replace lines.
const MINIMAL: &str = r#"
[plate]
guiding_angle_deg = 30.0
[seabed]
soil = "paper-a"
[hull]
kind = "box"
centre_north_m = 30.0
beam_m = 22.0
keel_tvd_m = 3.0
bilge_radius_m = 2.0
[entry]
inclination_deg = 70.0
[exit]
kind = "pit"
north_m = 60.0
tvd_m = 1.0
tolerance_m = 0.5
[constraints]
clearance_m = 1.5
min_bend_radius_m = 10.0
max_stages = 25
propulsion_min_n = 1500.0
propulsion_max_n = 3500.0
"#;

#[track_caller]
fn err(text: &str) -> ScenarioError {
    match parse_wreck(text) {
        Ok(w) => panic!("expected an error, got {w:?}"),
        Err(e) => e,
    }
}

#[track_caller]
fn assert_path(text: &str, key_path: &str) -> String {
    let e = err(text);
    assert_eq!(e.key_path(), key_path, "{e}");
    e.to_string()
}

fn replace(from: &str, to: &str) -> String {
    assert!(MINIMAL.contains(from), "{from}");
    MINIMAL.replace(from, to)
}

#[test]
fn minimal_file_takes_the_documented_defaults() {
    let w = parse_wreck(MINIMAL).unwrap();
    let s = &w.spec;
    assert_eq!(w.title, None);
    assert_eq!(w.layer_labels, ["paper-a"]);
    assert_eq!(s.bore.entry_m.x, 0.0);
    assert_eq!(s.bore.entry_m.y, 0.0);
    assert_eq!(s.bore.entry_m.z, DEFAULT_INITIAL_DEPTH_M);
    assert_eq!(s.bore.entry_azi_rad, 0.0);
    assert_eq!(s.bore.entry_inc_rad, 70f64.to_radians());
    assert_eq!(s.exit_m.y, 0.0);
    assert_eq!(s.bend_window_m, DEFAULT_BEND_WINDOW_M);
    assert_eq!(
        s.bore.drill_station_spacing_m,
        DEFAULT_DRILL_STATION_SPACING_M
    );
    assert_eq!(
        s.bore.solver.output_interval_s,
        Some(DEFAULT_OUTPUT_INTERVAL_S)
    );
    assert_eq!(s.search, SearchOptions::default());
    assert_eq!(s.bore.constants, BitConstants::V1);
    assert_eq!(s.hull, HullProfile::boxed(30.0, 22.0, 3.0, 2.0));
}

#[test]
fn a_polyline_hull_is_taken_as_written() {
    let text = replace(
        "kind = \"box\"\ncentre_north_m = 30.0\nbeam_m = 22.0\nkeel_tvd_m = 3.0\nbilge_radius_m = 2.0",
        "profile = [[20.0, 1.0], [30, 3.5], [40.0, 1.0]]",
    );
    let w = parse_wreck(&text).unwrap();
    assert_eq!(w.spec.hull.points, [(20.0, 1.0), (30.0, 3.5), (40.0, 1.0)]);
    // kind = "polyline" may be written, and box keys may not be mixed in
    let explicit = text.replace("profile =", "kind = \"polyline\"\nprofile =");
    assert_eq!(parse_wreck(&explicit).unwrap().spec.hull, w.spec.hull);
    let mixed = text.replace("profile =", "beam_m = 20.0\nprofile =");
    assert_path(&mixed, "hull.beam_m");
    let boxed = text.replace("profile =", "kind = \"box\"\nprofile =");
    assert_path(&boxed, "hull.profile");
}

#[test]
fn bad_hulls_name_the_key_and_value() {
    let m = assert_path(&replace("beam_m = 22.0", "beam_m = -22.0"), "hull.beam_m");
    assert!(m.contains("-22"), "{m}");
    let m = assert_path(
        &replace("bilge_radius_m = 2.0", "bilge_radius_m = 12.0"),
        "hull.bilge_radius_m",
    );
    assert!(m.contains("[0, 11] m"), "{m}");
    assert_path(&replace("keel_tvd_m = 3.0\n", ""), "hull.keel_tvd_m");
    let poly = |p: &str| {
        replace(
            "kind = \"box\"\ncentre_north_m = 30.0\nbeam_m = 22.0\nkeel_tvd_m = 3.0\nbilge_radius_m = 2.0",
            &format!("profile = {p}"),
        )
    };
    let m = assert_path(
        &poly("[[20.0, 1.0], [30.0, 3.0], [29.0, 3.0], [40.0, 1.0]]"),
        "hull.profile[2].north_m",
    );
    assert!(
        m.contains("= 29") && m.contains("previous point's 30 m"),
        "{m}"
    );
    assert_path(
        &poly("[[20.0, 1.0], [30.0, nan]]"),
        "hull.profile[1].bottom_tvd_m",
    );
    assert_path(&poly("[[20.0, 1.0]]"), "hull.profile");
    let m = assert_path(&poly("[[20.0, 1.0, 2.0], [30.0, 3.0]]"), "hull.profile[0]");
    assert!(m.contains("3 number(s)"), "{m}");
    assert_path(
        &poly("[[20.0, 1.0], [30.0, \"deep\"]]"),
        "hull.profile[1][1]",
    );
}

#[test]
fn out_of_range_values_name_the_key_and_value() {
    let cases = [
        (
            "clearance_m = 1.5",
            "clearance_m = -0.5",
            "constraints.clearance_m",
            "-0.5",
        ),
        (
            "min_bend_radius_m = 10.0",
            "min_bend_radius_m = 0",
            "constraints.min_bend_radius_m",
            "0",
        ),
        (
            "max_stages = 25",
            "max_stages = -3",
            "constraints.max_stages",
            "-3",
        ),
        (
            "propulsion_max_n = 3500.0",
            "propulsion_max_n = 1000.0",
            "constraints.propulsion_max_n",
            "1000",
        ),
        (
            "propulsion_min_n = 1500.0",
            "propulsion_min_n = 0.0",
            "constraints.propulsion_min_n",
            "0",
        ),
        (
            "tolerance_m = 0.5",
            "tolerance_m = 0.0",
            "exit.tolerance_m",
            "0",
        ),
        ("tvd_m = 1.0", "tvd_m = -1.0", "exit.tvd_m", "-1"),
        (
            "inclination_deg = 70.0",
            "inclination_deg = -5.0",
            "entry.inclination_deg",
            "-5",
        ),
        (
            "inclination_deg = 70.0",
            "inclination_deg = 70.0\ntvd_m = inf",
            "entry.tvd_m",
            "inf",
        ),
        ("north_m = 60.0", "north_m = 41.0", "exit.north_m", "41"),
        (
            "inclination_deg = 70.0",
            "inclination_deg = 70.0\nnorth_m = 19.5",
            "entry.north_m",
            "19.5",
        ),
        (
            "guiding_angle_deg = 30.0",
            "guiding_angle_deg = 95.0",
            "plate.guiding_angle_deg",
            "95",
        ),
    ];
    for (from, to, key, value) in cases {
        let m = assert_path(&replace(from, to), key);
        assert!(m.contains(value), "{m}");
    }
}

#[test]
fn unknown_and_missing_keys_are_rejected() {
    assert_path(
        &replace("[entry]", "[entry]\ndepth_m = 1.0"),
        "entry.depth_m",
    );
    assert_path(
        &format!("{MINIMAL}\n[stage]\npropulsion_n = 3000.0\n"),
        "stage",
    );
    assert_path(&replace("tolerance_m = 0.5\n", ""), "exit.tolerance_m");
    assert_path(
        &replace("max_stages = 25", "max_stages = 2.5"),
        "constraints.max_stages",
    );
    assert_path(
        &format!("{MINIMAL}\n[search]\nspacing_factors = [1.0]\n"),
        "search.spacing_factors",
    );
}

#[test]
fn geology_changes_are_rejected() {
    let text = format!("{MINIMAL}\n[[seabed.geology_change]]\ntime_s = 0.5\nsoil = \"soft\"\n");
    let m = assert_path(&text, "seabed.geology_change");
    assert!(m.contains("does not change in time"), "{m}");
}

#[test]
fn search_solver_and_bore_tables() {
    let text = format!(
        "{MINIMAL}\n[search]\npropulsion_levels = 2\nspacing_levels = 3\nspacing_growth = 2.0\n\
         max_drops = 1\nclearance_step_m = 0.05\n[solver]\noutput_interval_s = 0.005\n\
         [bore]\ndrill_station_spacing_m = 0.25\n"
    );
    let s = parse_wreck(&text).unwrap().spec;
    assert_eq!(
        s.search,
        SearchOptions {
            propulsion_levels: 2,
            spacing_levels: 3,
            spacing_growth: 2.0,
            max_drops: 1,
            clearance_step_m: 0.05,
            max_depth_m: None,
        }
    );
    assert_eq!(s.bore.solver.output_interval_s, Some(0.005));
    assert_eq!(s.bore.drill_station_spacing_m, 0.25);
    assert_path(
        &format!("{MINIMAL}\n[search]\npropulsion_levels = 0\n"),
        "search.propulsion_levels",
    );
    assert_path(
        &format!("{MINIMAL}\n[search]\nspacing_growth = 1.0\n"),
        "search.spacing_growth",
    );
    assert_path(
        &format!("{MINIMAL}\n[search]\nclearance_step_m = -1\n"),
        "search.clearance_step_m",
    );
    assert_path(
        &format!("{MINIMAL}\n[bore]\ndrill_station_spacing_m = 0\n"),
        "bore.drill_station_spacing_m",
    );
    assert_path(&format!("{MINIMAL}\n[solver]\nrtol = 2.0\n"), "solver.rtol");
}

#[test]
fn an_include_needs_a_directory_and_sets_the_entry_depth() {
    let text = format!("[constants]\nfile = \"c.toml\"\n{MINIMAL}");
    assert_path(&text, "constants.file");
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("c.toml"),
        "initial_depth_m = 1.25\n[bit]\nmass_kg = 40.0\n",
    )
    .unwrap();
    let w = parse_wreck_in(&text, Some(dir.path())).unwrap();
    assert_eq!(
        w.spec.bore.entry_m.z, 1.25,
        "H0 of the file is the entry depth"
    );
    assert_eq!(w.spec.bore.constants.mass_kg, 40.0);
    // an explicit entry depth wins
    let text = text.replace(
        "inclination_deg = 70.0",
        "inclination_deg = 70.0\ntvd_m = 0.8",
    );
    assert_eq!(
        parse_wreck_in(&text, Some(dir.path()))
            .unwrap()
            .spec
            .bore
            .entry_m
            .z,
        0.8
    );
}

#[test]
fn layer_labels_name_the_soils() {
    let text = replace(
        "[seabed]\nsoil = \"paper-a\"",
        "[[seabed.layers]]\ntop_depth_m = 0.0\nsoil = \"soft\"\n\
         [[seabed.layers]]\ntop_depth_m = 2.0\nsoil = { cohesion_pa = 9000.0, friction_angle_deg = 20.0 }",
    );
    let w = parse_wreck(&text).unwrap();
    assert_eq!(w.layer_labels, ["soft", "inline soil"]);
    assert_eq!(w.spec.bore.layers.len(), 2);
}

// --- schedule CSV ----------------------------------------------------------------------------

const HEADER: &str = "kind,toolface_deg,propulsion_n,drill_length_m\n";

#[track_caller]
fn sched_err(text: &str) -> ScheduleError {
    parse_schedule(text).expect_err("expected a schedule error")
}

/// A schedule at the programme's precision is written exactly (3, 0 and 1 decimals) and read
/// back to the same bits; one finer than it is quantised when read, and refused when written.
#[test]
fn schedule_round_trips_bit_for_bit() {
    let w = parse_wreck(MINIMAL).unwrap();
    let fine = [
        BoreStage::Drill {
            length_m: 4.938983372574031,
        },
        BoreStage::Steer {
            toolface_rad: PI,
            propulsion_n: 2833.3333333333335,
        },
        BoreStage::Steer {
            toolface_rad: 0.1 + 0.2,
            propulsion_n: 3500.0,
        },
        BoreStage::Drill { length_m: 0.0 },
    ];
    let fine_run = run_bore(&w.spec.bore, &fine, Detail::StageEnds).unwrap();
    let e = schedule_csv(&fine_run.stages).unwrap_err();
    assert!(format!("{e}").contains("stage 1"), "{e}");
    let schedule: Vec<BoreStage> = fine.iter().map(|s| s.quantised()).collect();
    let run = run_bore(&w.spec.bore, &schedule, Detail::StageEnds).unwrap();
    let text = String::from_utf8(schedule_csv(&run.stages).unwrap()).unwrap();
    assert!(text.starts_with(&SCHEDULE_COLUMNS.join(",")));
    assert!(
        text.contains("\n1,drill,,,4.939,0.000,4.939,0.0\n"),
        "{text}"
    );
    assert!(text.contains("\n2,steer,180.0,2833,,4.939,"), "{text}");
    assert!(text.contains("\n3,steer,17.2,3500,,"), "{text}");
    let back = parse_schedule(&text).unwrap();
    assert_eq!(back, schedule);
    // read, a finer programme is the quantised one
    assert_eq!(
        parse_schedule(&format!(
            "{HEADER}drill,,,4.938983372574031\nsteer,180,2833.3333333333335,\n"
        ))
        .unwrap(),
        schedule[..2]
    );
}

#[test]
fn schedule_accepts_comments_spaces_and_any_column_order() {
    let text = "# a hand-written programme\n drill_length_m , kind ,propulsion_n,toolface_deg\n\
                5 , drill ,,\n,steer, 3000 ,90\n";
    let s = parse_schedule(text).unwrap();
    assert_eq!(
        s,
        [
            BoreStage::Drill { length_m: 5.0 },
            BoreStage::Steer {
                toolface_rad: 90f64.to_radians(),
                propulsion_n: 3000.0
            }
        ]
    );
    assert!(parse_schedule(HEADER).unwrap().is_empty());
}

#[test]
fn schedule_errors_name_the_row_and_column() {
    let cases: [(&str, usize, &str); 8] = [
        ("steer,,3000,\n", 1, "toolface_deg"),
        ("drill,,,1\nsteer,0,,\n", 2, "propulsion_n"),
        ("steer,0,3000,2\n", 1, "drill_length_m"),
        ("drill,0,,2\n", 1, "toolface_deg"),
        ("drill,,,nan\n", 1, "drill_length_m"),
        ("drill,,,1\ndrill,,,1\nDrill,,,1\n", 3, "kind"),
        ("steer,inf,3000,\n", 1, "toolface_deg"),
        ("drill,,,-0.5\n", 1, "drill_length_m"),
    ];
    for (rows, row, column) in cases {
        let e = sched_err(&format!("{HEADER}{rows}"));
        assert_eq!((e.row(), e.column()), (Some(row), Some(column)), "{e}");
        let m = e.to_string();
        assert!(
            m.starts_with(&format!("row {row} (line {}), column {column} = ", row + 1)),
            "{m}"
        );
    }
    // stage numbers count from 1 (or on from a job's done stages), row by row; the result
    // columns must be numbers where given
    let e = sched_err(
        "stage,kind,toolface_deg,propulsion_n,drill_length_m\n1,drill,,,1\n3,drill,,,1\n",
    );
    assert_eq!((e.row(), e.column()), (Some(2), Some("stage")), "{e}");
    let e = sched_err("stage,kind,toolface_deg,propulsion_n,drill_length_m\n0,drill,,,1\n");
    assert_eq!((e.row(), e.column()), (Some(1), Some("stage")), "{e}");
    let rest = "stage,kind,toolface_deg,propulsion_n,drill_length_m\n9,drill,,,1\n10,drill,,,1\n";
    assert_eq!(parse_schedule(rest).unwrap().len(), 2);
    let e = sched_err("kind,toolface_deg,propulsion_n,drill_length_m,md_end_m\ndrill,,,1,x\n");
    assert_eq!((e.row(), e.column()), (Some(1), Some("md_end_m")), "{e}");
}

#[test]
fn schedule_header_and_shape_errors() {
    let e = sched_err("kind,toolface_deg,propulsion_n\n");
    assert!(matches!(e, ScheduleError::Header { .. }), "{e}");
    assert!(e.to_string().contains("drill_length_m"), "{e}");
    let e = sched_err("kind,toolface,propulsion_n,drill_length_m\n");
    assert_eq!(e.column(), Some("toolface"), "{e}");
    let e = sched_err("kind,kind,toolface_deg,propulsion_n,drill_length_m\n");
    assert!(e.to_string().contains("twice"), "{e}");
    let e = sched_err(&format!("{HEADER}drill,,,1\ndrill,,1\n"));
    assert_eq!(
        e,
        ScheduleError::Malformed {
            line: 3,
            message: "3 field(s), but the header has 4".into()
        }
    );
}

// --- assessment and outputs ------------------------------------------------------------------

#[test]
fn assessment_lists_every_violation_with_margins() {
    let w = parse_wreck(&replace("max_stages = 25", "max_stages = 2")).unwrap();
    let schedule = [
        BoreStage::Drill { length_m: 5.0 },
        BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n: 4000.0,
        },
        BoreStage::Drill { length_m: 5.0 },
    ];
    let r = replay(&w.spec, &schedule).unwrap();
    assert!(!r.feasible);
    for part in [
        "3 stages > max_stages 2 (by 1)",
        "stage 2: propulsion 4000 N outside [1500, 3500] N",
        "exit miss",
        "the bore never passes under the hull",
    ] {
        assert!(r.reason.contains(part), "{part}: {}", r.reason);
    }
    assert_eq!(r.clearance_min_m, None);
    // the straight entry-only bore has no bend
    let r = replay(&w.spec, &[]).unwrap();
    assert_eq!(r.tightest_radius_m, f64::INFINITY);
    let j = ResultJson::from_report("bore", None, &w.spec, &r);
    assert_eq!(j.tightest_radius_m, None);
    let v: serde_json::Value = serde_json::from_slice(&j.to_bytes().unwrap()).unwrap();
    assert!(v["clearance_min_m"].is_null() && v["tightest_radius_m"].is_null());
    let bad = ResultJson {
        exit_error_m: f64::NAN,
        ..j
    };
    assert!(bad.to_bytes().is_err(), "a NaN measure is refused");
}

#[test]
fn survey_rows_follow_the_stations() {
    let w = parse_wreck(MINIMAL).unwrap();
    let schedule = [
        BoreStage::Drill { length_m: 1.0 },
        BoreStage::Steer {
            toolface_rad: PI,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 1.0 },
    ];
    let run = run_bore(&w.spec.bore, &schedule, Detail::Stations).unwrap();
    let text = String::from_utf8(survey_csv(&run.stations).unwrap()).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), run.stations.len());
    assert_eq!(rows[0], ["0", "70", "0", "0", "", "0"]);
    // the steer starts with a kink of the guiding angle, then drops (toolface 180°)
    let k = run
        .stations
        .iter()
        .position(|s| s.kind == StationKind::Kink)
        .unwrap();
    let kink: f64 = rows[k][5].parse().unwrap();
    assert!((kink - 30.0).abs() < 1e-9, "{kink}");
    assert_eq!(rows[k][3], "0");
    assert_eq!(rows[k][4], "");
    let tf: f64 = rows[k + 1][4].parse().unwrap();
    assert!((tf - 180.0).abs() < 1e-6, "{tf}");
    // a drill course is straight: no toolface
    assert_eq!(rows[1][4], "");
    // path.csv has one row per station too, with its kind
    let path = String::from_utf8(path_csv(&run.stations).unwrap()).unwrap();
    assert_eq!(path.lines().count(), run.stations.len() + 1);
    assert!(path.lines().nth(1).unwrap().ends_with(",0,entry"));
    assert_eq!(
        path.lines().filter(|l| l.ends_with(",kink")).count(),
        2,
        "one jump at the steer start and one at its end"
    );
    let start = entry_pose(&w.spec.bore);
    assert!((start.axis().dot(&DOWN) - 70f64.to_radians().cos()).abs() < 1e-15);
}

#[test]
fn figures_render_without_non_finite_numbers() {
    let w = parse_wreck(MINIMAL).unwrap();
    let run = run_bore(
        &w.spec.bore,
        &[
            BoreStage::Drill { length_m: 3.0 },
            BoreStage::Steer {
                toolface_rad: 0.0,
                propulsion_n: 3000.0,
            },
        ],
        Detail::Stations,
    )
    .unwrap();
    let profile = figures::profile_svg("profile", &w, &run, None, None).unwrap();
    let plan_view = figures::plan_view_svg("plan view", &w.spec, &run, None).unwrap();
    for svg in [&profile, &plan_view] {
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(!svg.contains("NaN") && !svg.to_lowercase().contains("inf"));
    }
    for text in [
        "hull bottom",
        "clearance envelope",
        "drill stage (end: dot)",
        "exit target",
        "seabed",
    ] {
        assert!(profile.contains(text), "{text}");
    }
    assert!(plan_view.contains("hull (north extent)"));
    let files = WreckFiles::render(
        "plan.json",
        &ResultJson::from_report(
            "plan",
            None,
            &w.spec,
            &BoreReport::assess(&w.spec, vec![], run.clone()),
        ),
        &w,
        &run,
        None,
        false,
    )
    .unwrap();
    let names: Vec<&str> = files.files.iter().map(|f| f.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "plan.json",
            "schedule.csv",
            "path.csv",
            "survey.csv",
            "hull.csv"
        ]
    );
}

/// Issue 9: the exit is where the wire comes out. Without `kind` the exit is on the seabed,
/// where `tvd_m` may only be 0; a pit needs its depth. Errors name the key and the value.
#[test]
fn exit_kinds() {
    let seabed = replace(
        "kind = \"pit\"\nnorth_m = 60.0\ntvd_m = 1.0\n",
        "north_m = 60.0\n",
    );
    let w = parse_wreck(&seabed).unwrap();
    assert_eq!(w.spec.exit_kind, ExitKind::Seabed);
    assert_eq!(w.spec.exit_m.z, 0.0);
    let e = err(&replace("kind = \"pit\"\n", ""));
    assert_eq!(e.key_path(), "exit.tvd_m");
    assert!(e.to_string().contains("kind = \"pit\""), "{e}");
    let e = err(&replace("tvd_m = 1.0\n", ""));
    assert_eq!(e.key_path(), "exit.tvd_m");
    let e = err(&replace("tvd_m = 1.0", "tvd_m = 0.0"));
    assert_eq!(e.key_path(), "exit.tvd_m");
    let e = err(&replace("kind = \"pit\"", "kind = \"hole\""));
    assert!(e.to_string().contains("exit.kind"), "{e}");
    assert_eq!(parse_wreck(MINIMAL).unwrap().spec.exit_kind, ExitKind::Pit);
}

/// The schedule is read by header name: a missing required column is named.
#[test]
fn a_missing_column_is_named() {
    for (missing, header) in [
        ("kind", "toolface_deg,propulsion_n,drill_length_m\n"),
        ("toolface_deg", "kind,propulsion_n,drill_length_m\n"),
        ("propulsion_n", "kind,toolface_deg,drill_length_m\n"),
        ("drill_length_m", "kind,toolface_deg,propulsion_n\n"),
    ] {
        let e = sched_err(header).to_string();
        assert!(e.contains(&format!("missing column `{missing}`")), "{e}");
    }
    // the survey's columns: tests/it/replan.rs (the wreck module does not import replan)
}

/// The parse carries a `ValidWreckSpec`: it holds the parsed job unchanged, and building one
/// from a broken job fails with exactly the error of `WreckSpec::validate`, on a seeded family
/// of single-field breakages.
#[test]
fn parse_returns_a_valid_wreck_spec_with_validates_errors() {
    let w = parse_wreck(MINIMAL).unwrap();
    let spec = w.spec.spec().clone();
    assert_eq!(spec.validate(), Ok(()));
    assert_eq!(&ValidWreckSpec::new(spec.clone()).unwrap(), &w.spec);
    assert_eq!(w.spec.bore().spec(), &spec.bore);
    let mut seed = 11u64;
    for i in 0..40 {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let bad = [f64::NAN, -1.0, 0.0, f64::INFINITY][(seed >> 60) as usize % 4];
        let mut s = spec.clone();
        match i % 8 {
            0 => s.exit_tolerance_m = bad,
            1 => s.min_bend_radius_m = bad,
            2 => s.bend_window_m = bad,
            3 => s.propulsion_max_n = bad,
            4 => s.clearance_m = if bad == 0.0 { -0.5 } else { bad },
            5 => s.exit_m.x = f64::NAN,
            6 => s.max_stages = 0,
            _ => s.bore.entry_inc_rad = f64::NAN,
        }
        // compared as text: a NaN value never equals itself
        let want = s.validate().unwrap_err().to_string();
        assert_eq!(
            ValidWreckSpec::new(s).unwrap_err().to_string(),
            want,
            "case {i}"
        );
    }
}

/// A `ValidWreckSpec` prints as its `WreckSpec`: the ensemble fingerprint (the `Debug` text of
/// the inputs) of a bore ensemble does not change with the validated wrapper.
#[test]
fn a_valid_wreck_spec_prints_as_its_spec() {
    let w = parse_wreck(MINIMAL).unwrap();
    assert_eq!(format!("{:?}", w.spec), format!("{:?}", w.spec.spec()));
}

/// One element of an SVG as plotters writes it: its tag and attributes.
struct SvgElement {
    tag: String,
    attrs: HashMap<String, String>,
}

impl SvgElement {
    fn get(&self, k: &str) -> &str {
        self.attrs.get(k).map_or("", String::as_str)
    }

    fn num(&self, k: &str) -> f64 {
        self.get(k).parse().unwrap_or(f64::NAN)
    }

    /// Its points, px (polylines and polygons: every vertex; circles: the centre; rects: the
    /// four corners).
    fn points(&self) -> Vec<(f64, f64)> {
        match self.tag.as_str() {
            "polyline" | "polygon" => self
                .get("points")
                .split_whitespace()
                .filter_map(|p| p.split_once(','))
                .map(|(x, y)| (x.parse().unwrap(), y.parse().unwrap()))
                .collect(),
            "circle" => vec![(self.num("cx"), self.num("cy"))],
            "rect" => {
                let (x, y) = (self.num("x"), self.num("y"));
                let (w, h) = (self.num("width"), self.num("height"));
                vec![(x, y), (x + w, y), (x, y + h), (x + w, y + h)]
            }
            "line" => vec![
                (self.num("x1"), self.num("y1")),
                (self.num("x2"), self.num("y2")),
            ],
            _ => vec![],
        }
    }
}

fn svg_elements(svg: &str) -> Vec<SvgElement> {
    svg.split('<')
        .skip(1)
        .filter(|c| !c.starts_with('/') && !c.starts_with('?'))
        .map(|chunk| {
            let head = chunk.split('>').next().unwrap_or("");
            let tag: String = head
                .chars()
                .take_while(|c| !c.is_whitespace() && *c != '/')
                .collect();
            let mut attrs = HashMap::new();
            let mut rest = &head[tag.len()..];
            while let Some(eq) = rest.find("=\"") {
                let key = rest[..eq].trim().to_owned();
                let after = &rest[eq + 2..];
                let end = after.find('"').unwrap_or(after.len());
                attrs.insert(key, after[..end].to_owned());
                rest = &after[(end + 1).min(after.len())..];
            }
            SvgElement { tag, attrs }
        })
        .collect()
}

/// The legend's box in `svg` (the rect with the legend's border colour), px.
fn legend_box(els: &[SvgElement]) -> (f64, f64, f64, f64) {
    let border = format!(
        "#{:02X}{:02X}{:02X}",
        LEGEND_BORDER.0, LEGEND_BORDER.1, LEGEND_BORDER.2
    );
    let r = els
        .iter()
        .find(|e| e.tag == "rect" && e.get("stroke").eq_ignore_ascii_case(&border))
        .expect("a legend box");
    let (x, y) = (r.num("x"), r.num("y"));
    (x, y, x + r.num("width"), y + r.num("height"))
}

fn inside(b: (f64, f64, f64, f64), p: (f64, f64)) -> bool {
    p.0 >= b.0 && p.0 <= b.2 && p.1 >= b.1 && p.1 <= b.3
}

/// Every legend swatch (an element inside the legend box) is drawn outside it too, with the
/// same element, stroke and fill; and no polyline of the bore (its colours) passes through
/// the box.
fn assert_legend_is_honest_and_clear(svg: &str, bore_colours: &[RGBColor]) {
    let els = svg_elements(svg);
    let b = legend_box(&els);
    let key = |e: &SvgElement| {
        (
            e.tag.clone(),
            e.get("stroke").to_ascii_uppercase(),
            e.get("fill").to_ascii_uppercase(),
        )
    };
    let swatches: Vec<&SvgElement> = els
        .iter()
        .filter(|e| e.tag != "text")
        // the box itself: its white background and its border
        .filter(|e| {
            let fill = e.get("fill");
            !(e.tag == "rect" && (fill.eq_ignore_ascii_case("#FFFFFF") || fill == "none"))
        })
        .filter(|e| {
            let p = e.points();
            !p.is_empty() && p.iter().all(|q| inside(b, *q))
        })
        .collect();
    assert!(
        swatches.len() >= 5,
        "legend swatches found: {}",
        swatches.len()
    );
    for s in &swatches {
        let drawn = els
            .iter()
            .any(|e| key(e) == key(s) && e.points().iter().any(|q| !inside(b, *q)));
        assert!(
            drawn,
            "legend swatch {:?} is drawn nowhere in the figure",
            key(s)
        );
    }
    let hex = |c: &RGBColor| format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
    let colours: Vec<String> = bore_colours.iter().map(hex).collect();
    for e in els.iter().filter(|e| e.tag == "polyline") {
        if !colours.contains(&e.get("stroke").to_ascii_uppercase()) {
            continue;
        }
        let pts = e.points();
        if pts.iter().all(|q| inside(b, *q)) {
            continue; // a swatch
        }
        let px: Vec<(i32, i32)> = pts.iter().map(|p| (p.0 as i32, p.1 as i32)).collect();
        let hits = figures::polyline_hits(&px, (b.0 as i32, b.1 as i32, b.2 as i32, b.3 as i32));
        assert_eq!(
            hits,
            0,
            "the legend box {b:?} covers the bore ({})",
            e.get("stroke")
        );
    }
}

/// Issue 28: the re-plan profile's legend named a triangle that was never drawn, and its box
/// covered the bore; drilled, estimated bit and remainder were one style. Every legend entry
/// must be drawn, and the box must keep clear of the bore, in the plan's and the re-plan's
/// figures alike.
#[test]
fn issue_28_legends_name_what_is_drawn_and_cover_no_bore() {
    let w = parse_wreck(MINIMAL).unwrap();
    let schedule = [
        BoreStage::Drill { length_m: 3.0 },
        BoreStage::Steer {
            toolface_rad: PI,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 6.0 },
        BoreStage::Steer {
            toolface_rad: 0.0,
            propulsion_n: 3000.0,
        },
        BoreStage::Drill { length_m: 20.0 },
    ];
    let run = run_bore(&w.spec.bore, &schedule, Detail::Stations).unwrap();
    let report = BoreReport::assess(&w.spec, schedule.to_vec(), run.clone());
    let json = ResultJson::from_report("plan", None, &w.spec, &report);
    let k = run.stations.iter().position(|s| s.stage == 2).unwrap();
    let bit = run.stations[k].position_m;
    let job = figures::JobSoFar {
        stations: k + 1,
        bit_m: [bit.x, bit.y, bit.z],
        bit_sd_m: [0.3, 0.2, 0.15],
    };
    let bore = [BORE, STEER, PALETTE[7]];
    for job in [None, Some(&job)] {
        let profile = figures::profile_svg("profile", &w, &run, Some(&json), job).unwrap();
        if let Ok(d) = std::env::var("MUDPEN_FIGURE_DUMP") {
            let n = if job.is_some() { "replan" } else { "plan" };
            std::fs::write(format!("{d}/{n}-profile.svg"), &profile).unwrap();
        }
        assert_legend_is_honest_and_clear(&profile, &bore);
        assert!(profile.contains("steer stage (start: triangle)"));
        let plan_view = figures::plan_view_svg("plan view", &w.spec, &run, job).unwrap();
        assert_legend_is_honest_and_clear(&plan_view, &bore);
        assert!(plan_view.contains("scale: "), "a scale bar");
        if job.is_some() {
            for text in [
                "drilled so far",
                "estimated bit",
                "bit uncertainty",
                "planned drill stage",
            ] {
                assert!(profile.contains(text), "{text}");
            }
        }
        // stage numbers at every boundary (of the planned stages: a re-plan's run holds only
        // the rest's records)
        let from = if job.is_some() { 3 } else { 1 };
        for n in from..=schedule.len() {
            assert!(
                profile.contains(&format!(">\n{n}\n</text>")),
                "stage number {n}"
            );
        }
    }
}
