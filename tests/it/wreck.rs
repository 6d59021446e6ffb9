//! `mudpen plan` and `mudpen bore` through the library commands: the three shipped wreck
//! examples, the replay identity, independent checks of the clearance and of the survey, and
//! rejected inputs (which must name the key or the row and leave no outputs).
//!
//! Each example is planned once per test binary ([`planned`]) and its output directory is
//! shared by the tests that read it.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use mudpen_core::survey::{minimum_curvature, Position, Station};
use mudpen_io::config::ScenarioError;
use mudpen_io::wreck::{bore_command, load_wreck, plan_command, PlanOptions, ScheduleError};

const BOX: &str = "examples/wreck-box-22m.toml";
const LAYERED: &str = "examples/wreck-layered.toml";
const INFEASIBLE: &str = "examples/wreck-infeasible.toml";
const EXAMPLES: [&str; 3] = [BOX, LAYERED, INFEASIBLE];

/// A planned example: its output directory (kept for the whole test run) and plan.json.
struct Planned {
    _dir: tempfile::TempDir,
    out: PathBuf,
    json: serde_json::Value,
}

/// Plans `example` once (with plots) and returns its outputs.
fn planned(example: &'static str) -> &'static Planned {
    static CACHE: OnceLock<Mutex<HashMap<&'static str, &'static Planned>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    let mut map = cache.lock().unwrap_or_else(|e| e.into_inner());
    map.entry(example).or_insert_with(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("plan");
        plan_command(Path::new(example), &out, &PlanOptions { plots: true })
            .unwrap_or_else(|e| panic!("{example}: {e:#}"));
        let json = read_json(&out.join("plan.json"));
        Box::leak(Box::new(Planned {
            _dir: dir,
            out,
            json,
        }))
    })
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// A CSV file as its header and rows of fields.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(str::to_owned).collect())
        .collect();
    (header, rows)
}

/// The numeric columns `names` of a CSV file, one Vec per row.
fn columns(path: &Path, names: &[&str]) -> Vec<Vec<f64>> {
    let (header, rows) = read_csv(path);
    let idx: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .unwrap_or_else(|| panic!("{}: no column {n}", path.display()))
        })
        .collect();
    rows.iter()
        .map(|r| idx.iter().map(|&i| r[i].parse::<f64>().unwrap()).collect())
        .collect()
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number: {}", v[key]))
}

#[test]
fn the_examples_plan_as_expected() {
    for ex in [BOX, LAYERED] {
        let p = planned(ex);
        let j = &p.json;
        assert_eq!(j["feasible"], true, "{ex}: {}", j["reason"]);
        assert!(num(j, "clearance_min_m") >= num(j, "clearance_required_m"));
        assert!(num(j, "exit_error_m") <= num(j, "exit_tolerance_m"));
        assert!(num(j, "tightest_radius_m") >= num(j, "min_bend_radius_m"));
        let stages = j["stages"].as_u64().unwrap();
        assert!(stages >= 1 && stages <= j["max_stages"].as_u64().unwrap());
        let length = num(j, "bore_length_m");
        assert!(
            (20.0..=100.0).contains(&length),
            "{ex}: salvage scale, {length} m"
        );
        for f in [
            "plan.json",
            "schedule.csv",
            "path.csv",
            "survey.csv",
            "hull.csv",
            "plots/profile.svg",
            "plots/plan_view.svg",
        ] {
            assert!(p.out.join(f).is_file(), "{ex}: missing {f}");
        }
        let (_, sched) = read_csv(&p.out.join("schedule.csv"));
        assert_eq!(sched.len() as u64, stages);
    }

    // The layered example crosses at least two layer boundaries' worth of soil: the path's
    // depths span at least two layers.
    let w = load_wreck(Path::new(LAYERED)).unwrap();
    let tvd: Vec<f64> = columns(&planned(LAYERED).out.join("path.csv"), &["tvd_m"])
        .into_iter()
        .map(|r| r[0])
        .collect();
    let layer_of = |z: f64| {
        w.spec
            .bore
            .layers
            .iter()
            .rposition(|l| l.top_depth_m <= z)
            .unwrap_or(0)
    };
    let mut visited: Vec<usize> = tvd.iter().map(|&z| layer_of(z)).collect();
    visited.dedup();
    visited.sort_unstable();
    visited.dedup();
    assert!(visited.len() >= 2, "layers visited: {visited:?}");

    // The infeasible example says why, with numbers for the margins, and still writes its
    // best schedule.
    let p = planned(INFEASIBLE);
    let j = &p.json;
    assert_eq!(j["feasible"], false);
    let reason = j["reason"].as_str().unwrap();
    assert!(reason.starts_with("infeasible"), "{reason}");
    assert!(
        reason.contains("clearance") || reason.contains("exit miss") || reason.contains("radius"),
        "{reason}"
    );
    assert!(
        reason.contains(&format!("{:.3} m", num(j, "clearance_required_m")))
            || reason.contains(&format!("{:.3} m", num(j, "exit_tolerance_m")))
            || reason.contains(&format!("{:.1} m", num(j, "min_bend_radius_m"))),
        "the reason gives the limit it misses: {reason}"
    );
    assert!(
        reason.chars().filter(char::is_ascii_digit).count() >= 6,
        "{reason}"
    );
    assert!(p.out.join("schedule.csv").is_file());
}

#[test]
fn plan_json_has_the_documented_keys() {
    let j = &planned(BOX).json;
    for k in [
        "feasible",
        "reason",
        "stages",
        "bore_length_m",
        "clearance_required_m",
        "clearance_min_m",
        "exit_error_m",
        "exit_tolerance_m",
        "max_dls_deg_30m",
        "min_bend_radius_m",
        "tightest_radius_m",
        "candidates",
        "planning_time_s",
        "exit_kind",
        "exit_point_m",
        "surfaced",
        "surfacing_point_m",
        "clearance_min_at_m",
        "binding_constraint",
        "binding_margin_rel",
        "clearance_margin_m",
        "bend_radius_margin_m",
        "exit_margin_m",
        "steer_stages",
        "bounds",
    ] {
        assert!(j.get(k).is_some(), "plan.json lacks {k}");
    }
    let (header, _) = read_csv(&planned(BOX).out.join("schedule.csv"));
    assert_eq!(
        header,
        [
            "stage",
            "kind",
            "toolface_deg",
            "propulsion_n",
            "drill_length_m",
            "md_start_m",
            "md_end_m",
            "deflection_deg"
        ]
    );
    let (header, _) = read_csv(&planned(BOX).out.join("path.csv"));
    assert_eq!(
        &header[..6],
        ["md_m", "north_m", "east_m", "tvd_m", "inc_deg", "azi_deg"]
    );
    let (header, _) = read_csv(&planned(BOX).out.join("survey.csv"));
    assert_eq!(
        &header[..5],
        ["md_m", "inc_deg", "azi_deg", "dls_deg_30m", "toolface_deg"]
    );
    let (header, _) = read_csv(&planned(BOX).out.join("hull.csv"));
    assert_eq!(header, ["north_m", "bottom_tvd_m"]);
}

/// plan → schedule.csv → bore reproduces path.csv (to 1e-6 m; in fact exactly) and the
/// measures of plan.json.
#[test]
fn replaying_a_plan_reproduces_its_path() {
    for ex in EXAMPLES {
        let p = planned(ex);
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("bore");
        let report = bore_command(
            Path::new(ex),
            &p.out.join("schedule.csv"),
            &out,
            &PlanOptions { plots: false },
        )
        .unwrap();
        let cols = ["md_m", "north_m", "east_m", "tvd_m"];
        let planned_path = columns(&p.out.join("path.csv"), &cols);
        let replayed = columns(&out.join("path.csv"), &cols);
        assert_eq!(planned_path.len(), replayed.len(), "{ex}: station count");
        for (i, (a, b)) in planned_path.iter().zip(&replayed).enumerate() {
            let d = (a[1] - b[1]).hypot(a[2] - b[2]).hypot(a[3] - b[3]);
            assert!(d <= 1e-6, "{ex}: station {i} moved by {d} m");
            assert!((a[0] - b[0]).abs() <= 1e-6, "{ex}: station {i} MD");
        }
        let j = read_json(&out.join("bore.json"));
        assert_eq!(j["command"], "bore");
        assert_eq!(j["feasible"], p.json["feasible"], "{ex}: {}", j["reason"]);
        assert_eq!(
            report.report.feasible,
            p.json["feasible"].as_bool().unwrap()
        );
        for k in [
            "stages",
            "bore_length_m",
            "clearance_min_m",
            "exit_error_m",
            "max_dls_deg_30m",
            "tightest_radius_m",
        ] {
            assert_eq!(j[k], p.json[k], "{ex}: {k}");
        }
        assert!(j.get("candidates").is_none() && j.get("planning_time_s").is_none());
        assert_eq!(
            std::fs::read(out.join("schedule.csv")).unwrap(),
            std::fs::read(p.out.join("schedule.csv")).unwrap(),
            "{ex}: the replay's schedule.csv is the plan's"
        );
    }
}

/// Issue 28: the control programme was printed with floating-point noise
/// (`drill_length_m = 6.7500089999999995`, propulsion `2833.3333333333335` N) and numbered
/// its stages from 0. The plan must print lengths to the millimetre, forces to the newton and
/// angles to 0.1°, simulate exactly those values (so `bore` on the printed file gives the plan's
/// files byte for byte), number the stages from 1, and give each stage's start MD.
#[test]
fn issue_28_the_printed_programme_is_the_plan() {
    let p = planned(BOX);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bore");
    bore_command(
        Path::new(BOX),
        &p.out.join("schedule.csv"),
        &out,
        &PlanOptions { plots: false },
    )
    .unwrap();
    for f in ["schedule.csv", "path.csv", "survey.csv", "hull.csv"] {
        assert!(
            std::fs::read(out.join(f)).unwrap() == std::fs::read(p.out.join(f)).unwrap(),
            "the replay's {f} is not the plan's, byte for byte"
        );
    }
    let (header, rows) = read_csv(&p.out.join("schedule.csv"));
    let col = |n: &str| header.iter().position(|h| h == n).unwrap();
    let decimals = |v: &str| v.split_once('.').map_or(0, |(_, d)| d.len());
    let max_decimals = [
        ("toolface_deg", 1),
        ("propulsion_n", 0),
        ("drill_length_m", 3),
        ("md_start_m", 3),
        ("md_end_m", 3),
        ("deflection_deg", 1),
    ];
    let mut md_end_before = 0.0;
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[col("stage")], (i + 1).to_string(), "stages count from 1");
        for (c, d) in max_decimals {
            let v = &r[col(c)];
            assert!(
                decimals(v) <= d,
                "row {}: {c} = {v} has more than {d} decimals",
                i + 1
            );
            assert!(v.is_empty() || v.parse::<f64>().is_ok(), "{c} = {v}");
        }
        let md0: f64 = r[col("md_start_m")].parse().unwrap();
        let md1: f64 = r[col("md_end_m")].parse().unwrap();
        assert!(
            (md0 - md_end_before).abs() < 1e-9,
            "row {}: starts where the last ended",
            i + 1
        );
        if r[col("kind")] == "drill" {
            let len: f64 = r[col("drill_length_m")].parse().unwrap();
            let last = i + 1 == rows.len();
            // each MD is rounded to the millimetre; the last drill is cut at the seabed
            assert!(
                (md1 - md0 - len).abs() <= 0.0015 || (last && md1 - md0 <= len + 0.0015),
                "row {}: a drill of {len} m from MD {md0} to {md1}",
                i + 1
            );
        }
        md_end_before = md1;
    }
    assert!(rows.iter().all(|r| !r[col("propulsion_n")].contains('.')));
    let path = read_csv(&p.out.join("path.csv")).1;
    assert_eq!(path[0][6], "0", "the entry belongs to no stage");
    assert_eq!(
        path[1][6], "1",
        "the first station after the entry is stage 1's"
    );
}

/// The bottom TVD of a polyline hull at `north` (linear between points), `None` outside it.
fn bottom_at(hull: &[(f64, f64)], north: f64) -> Option<f64> {
    let first = hull.first()?;
    let last = hull.last()?;
    if north < first.0 || north > last.0 {
        return None;
    }
    hull.windows(2).find_map(|w| {
        let (a, b) = (w[0], w[1]);
        (a.0 <= north && north <= b.0).then(|| a.1 + (b.1 - a.1) * (north - a.0) / (b.0 - a.0))
    })
}

/// The smallest (TVD − bottom) along the piecewise-linear path under the piecewise-linear
/// hull. Between consecutive breakpoints (path stations and hull vertices) both are linear in
/// north, so the minimum lies at a breakpoint.
fn clearance(path: &[(f64, f64)], hull: &[(f64, f64)]) -> Option<f64> {
    let mut best: Option<f64> = None;
    let mut visit = |north: f64, tvd: f64| {
        if let Some(b) = bottom_at(hull, north) {
            best = Some(best.map_or(tvd - b, |c: f64| c.min(tvd - b)));
        }
    };
    for &(n, z) in path {
        visit(n, z);
    }
    for w in path.windows(2) {
        let (a, b) = (w[0], w[1]);
        for &(hn, _) in hull {
            if a.0 < hn && hn < b.0 {
                visit(hn, a.1 + (b.1 - a.1) * (hn - a.0) / (b.0 - a.0));
            }
        }
    }
    best
}

#[test]
fn clearance_from_the_output_files_meets_the_requirement() {
    for ex in EXAMPLES {
        let p = planned(ex);
        let path: Vec<(f64, f64)> = columns(&p.out.join("path.csv"), &["north_m", "tvd_m"])
            .into_iter()
            .map(|r| (r[0], r[1]))
            .collect();
        let hull: Vec<(f64, f64)> = columns(&p.out.join("hull.csv"), &["north_m", "bottom_tvd_m"])
            .into_iter()
            .map(|r| (r[0], r[1]))
            .collect();
        let c = clearance(&path, &hull).expect("the bore passes under the hull");
        let reported = num(&p.json, "clearance_min_m");
        assert!(
            (c - reported).abs() < 1e-6,
            "{ex}: independent clearance {c} m vs plan.json {reported} m"
        );
        if p.json["feasible"] == true {
            assert!(c >= num(&p.json, "clearance_required_m"), "{ex}: {c} m");
        }
    }
}

/// Minimum curvature through survey.csv from the entry gives path.csv back to < 1 mm: the
/// stations are dense enough to describe the bore.
#[test]
fn minimum_curvature_through_the_survey_gives_the_path() {
    for ex in EXAMPLES {
        let p = planned(ex);
        let survey: Vec<Station> =
            columns(&p.out.join("survey.csv"), &["md_m", "inc_deg", "azi_deg"])
                .into_iter()
                .map(|r| Station {
                    md_m: r[0],
                    inc_rad: r[1].to_radians(),
                    azi_rad: r[2].to_radians(),
                })
                .collect();
        let path = columns(
            &p.out.join("path.csv"),
            &["md_m", "north_m", "east_m", "tvd_m"],
        );
        assert_eq!(survey.len(), path.len());
        let start = Position {
            north_m: path[0][1],
            east_m: path[0][2],
            tvd_m: path[0][3],
        };
        let mc = minimum_curvature(start, &survey).unwrap();
        let mut worst: f64 = 0.0;
        for (q, r) in mc.iter().zip(&path) {
            let d = (q.north_m - r[1])
                .hypot(q.east_m - r[2])
                .hypot(q.tvd_m - r[3]);
            worst = worst.max(d);
        }
        assert!(worst < 1e-3, "{ex}: minimum curvature is off by {worst} m");
    }
}

/// The survey's kink column holds the tangent jumps at steer-stage starts and ends: at a
/// start the path turns by the guiding angle.
#[test]
fn survey_marks_the_tangent_jumps() {
    let p = planned(BOX);
    let rows = columns(
        &p.out.join("survey.csv"),
        &["md_m", "dls_deg_30m", "kink_deg"],
    );
    let (_, sched) = read_csv(&p.out.join("schedule.csv"));
    let steers = sched.iter().filter(|r| r[1] == "steer").count();
    let kinks: Vec<f64> = rows.iter().map(|r| r[2]).filter(|k| *k > 0.0).collect();
    assert_eq!(
        kinks.len(),
        2 * steers,
        "a jump at each steer start and end"
    );
    let w = load_wreck(Path::new(BOX)).unwrap();
    let alpha = w.spec.bore.plate.guiding_angle_rad.to_degrees();
    assert!(
        (kinks[0] - alpha).abs() < 1e-9,
        "{} vs α = {alpha}",
        kinks[0]
    );
    for pair in rows.windows(2) {
        if pair[1][0] == pair[0][0] {
            assert_eq!(pair[1][1], 0.0, "no DLS over a zero course length");
        }
    }
}

// --- rejected inputs -------------------------------------------------------------------------

/// A copy of the box example with `edit` applied, written next to a copy of the constants
/// file so that its `[constants] file` include resolves.
fn edited(edit: impl Fn(&str) -> String) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("data")).unwrap();
    std::fs::create_dir(dir.path().join("examples")).unwrap();
    std::fs::copy(
        "data/calibrated.toml",
        dir.path().join("data/calibrated.toml"),
    )
    .unwrap();
    let text = edit(&std::fs::read_to_string(BOX).unwrap());
    let path = dir.path().join("examples/wreck.toml");
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

/// Runs `plan` on an edited example; it must fail at `key_path` with `value`, and leave no
/// output directory.
#[track_caller]
fn rejected(edit: impl Fn(&str) -> String, key_path: &str, value: &str) -> String {
    let (dir, path) = edited(edit);
    let out = dir.path().join("out");
    let err = plan_command(&path, &out, &PlanOptions { plots: true }).unwrap_err();
    let msg = format!("{err:#}");
    let scenario = err
        .chain()
        .find_map(|e| e.downcast_ref::<ScenarioError>())
        .unwrap_or_else(|| panic!("not a scenario error: {msg}"));
    assert_eq!(scenario.key_path(), key_path, "{msg}");
    assert!(msg.contains(key_path) && msg.contains(value), "{msg}");
    assert!(!out.exists(), "a rejected file wrote outputs");
    msg
}

#[test]
fn bad_wreck_files_name_the_key_and_write_nothing() {
    rejected(
        |t| t.replace("keel_tvd_m = 3.0", "keel_tvd_m = 3.0\nkeel_depth_m = 3.0"),
        "hull.keel_depth_m",
        "unknown key",
    );
    rejected(
        |t| t.replace("clearance_m = 1.5", "clearance_m = -1.5"),
        "constraints.clearance_m",
        "-1.5",
    );
    let msg = rejected(
        |t| {
            t.replace(
                "kind = \"box\"\ncentre_north_m = 30.0\nbeam_m = 22.0\nkeel_tvd_m = 3.0\nbilge_radius_m = 2.0",
                "profile = [[19.0, 1.0], [25.0, 3.0], [25.0, 3.0], [41.0, 1.0]]",
            )
        },
        "hull.profile[2].north_m",
        "25",
    );
    assert!(msg.contains("strictly increasing"), "{msg}");
    rejected(
        |t| format!("{t}\n[[seabed.geology_change]]\ntime_s = 1.0\nsoil = \"soft\"\n"),
        "seabed.geology_change",
        "does not change in time",
    );
    rejected(
        |t| t.replace("max_stages = 25", "max_stages = 0"),
        "constraints.max_stages",
        "0",
    );
    rejected(
        |t| t.replace("inclination_deg = 70.0", "inclination_deg = 190.0"),
        "entry.inclination_deg",
        "190",
    );
    rejected(
        |t| t.replace("north_m = 60.0", "north_m = 35.0"),
        "exit.north_m",
        "35",
    );
    // an error inside the included constants file nests its own key path
    let (dir, path) = edited(|t| t.to_owned());
    std::fs::write(
        dir.path().join("data/calibrated.toml"),
        "[bit]\nmass_kg = -1.0\n",
    )
    .unwrap();
    let err = plan_command(
        &path,
        &dir.path().join("out"),
        &PlanOptions { plots: false },
    )
    .unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("constants.file") && msg.contains("bit.mass_kg = -1"),
        "{msg}"
    );
    assert!(!dir.path().join("out").exists());
}

#[test]
fn bad_schedule_rows_name_the_row_and_column_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "stage,kind,toolface_deg,propulsion_n,drill_length_m\n1,drill,,,5\n2,steer,0,-3000,\n",
            Some(2),
            "propulsion_n",
        ),
        (
            "kind,toolface_deg,propulsion_n,drill_length_m\ndrill,,,five\n",
            Some(1),
            "drill_length_m",
        ),
        (
            "kind,toolface_deg,propulsion_n,drill_length_m\nturn,0,3000,\n",
            Some(1),
            "kind",
        ),
        (
            "kind,toolface_deg,propulsion_n,drill_length_m,speed\ndrill,,,5,1\n",
            None,
            "speed",
        ),
    ];
    for (text, row, column) in cases {
        let sched = dir.path().join("schedule.csv");
        std::fs::write(&sched, text).unwrap();
        let out = dir.path().join("out");
        let err =
            bore_command(Path::new(BOX), &sched, &out, &PlanOptions { plots: true }).unwrap_err();
        let msg = format!("{err:#}");
        let e = err
            .chain()
            .find_map(|e| e.downcast_ref::<ScheduleError>())
            .unwrap_or_else(|| panic!("not a schedule error: {msg}"));
        assert_eq!(e.row(), row, "{msg}");
        assert_eq!(e.column(), Some(column), "{msg}");
        assert!(
            msg.contains("schedule.csv") && msg.contains(column),
            "{msg}"
        );
        if let Some(r) = row {
            assert!(msg.contains(&format!("row {r}")), "{msg}");
        }
        assert!(!out.exists(), "a rejected schedule wrote outputs");
    }
}

/// A schedule that breaks the constraints replays fine and is reported infeasible, with the
/// violated limits.
#[test]
fn replaying_an_infeasible_schedule_reports_the_violations() {
    let dir = tempfile::tempdir().unwrap();
    let sched = dir.path().join("schedule.csv");
    std::fs::write(
        &sched,
        "kind,toolface_deg,propulsion_n,drill_length_m\ndrill,,,10\nsteer,0,5000,\ndrill,,,10\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let r = bore_command(Path::new(BOX), &sched, &out, &PlanOptions { plots: true }).unwrap();
    assert!(!r.report.feasible);
    assert!(
        r.report
            .reason
            .contains("propulsion 5000 N outside [1500, 3500] N"),
        "{}",
        r.report.reason
    );
    assert!(r.report.reason.contains("exit miss"), "{}", r.report.reason);
    let j = read_json(&out.join("bore.json"));
    assert_eq!(j["feasible"], false);
    assert!(out.join("plots/profile.svg").is_file());
}

// --- the generated family (issue 9) ----------------------------------------------------------

use std::collections::BTreeMap;

use mudpen_core::bore::{run_bore, stage_bend_curvature, Detail};
use mudpen_core::crossing::{generate, Crossing, GeneratorOptions, SeabedKind};
use mudpen_core::planner::plan;

/// The generator options of the family: the shipped calibrated constants (from the box
/// example's include) and the V1 constants, each on uniform and layered seabeds.
fn family_options(feasible: bool) -> Vec<(&'static str, GeneratorOptions)> {
    let shipped = load_wreck(Path::new(BOX)).unwrap().spec.into_inner().bore;
    let mut out = Vec::new();
    for (names, seabed) in [
        (["V1 uniform", "shipped uniform"], SeabedKind::Uniform),
        (["V1 layered", "shipped layered"], SeabedKind::Layered),
    ] {
        out.push((names[0], GeneratorOptions::v1(seabed, feasible)));
        out.push((
            names[1],
            GeneratorOptions {
                constants: shipped.constants,
                plate: shipped.plate,
                ..GeneratorOptions::v1(seabed, feasible)
            },
        ));
    }
    out
}

/// Tallies of a family run.
#[derive(Debug, Default)]
struct Tally {
    feasible_total: usize,
    feasible_solved: usize,
    within_witness_stages: usize,
    stage_gap: Vec<i64>,
    /// Feasible crossings whose witness bends more gently than the geometric bound allows,
    /// or has fewer stages or steers than the turn bound's (a bound would be false): must
    /// stay 0.
    bound_violated: usize,
    /// Feasible crossings the certificate calls infeasible: must stay 0.
    certified_infeasible: usize,
    infeasible_total: usize,
    infeasible_claimed: usize,
    failures: Vec<String>,
}

impl Tally {
    fn line(&self) -> String {
        let mut gaps = self.stage_gap.clone();
        gaps.sort_unstable();
        format!(
            "feasible solved {}/{} ({:.1} %), no more stages than the witness {}/{} ({:.1} %), stage gap median {} min {} max {}, bound above a witness {}, feasible certified infeasible {}; infeasible claimed feasible {}/{}",
            self.feasible_solved,
            self.feasible_total,
            100.0 * self.feasible_solved as f64 / self.feasible_total.max(1) as f64,
            self.within_witness_stages,
            self.feasible_solved,
            100.0 * self.within_witness_stages as f64 / self.feasible_solved.max(1) as f64,
            gaps.get(gaps.len() / 2).copied().unwrap_or(0),
            gaps.first().copied().unwrap_or(0),
            gaps.last().copied().unwrap_or(0),
            self.bound_violated,
            self.certified_infeasible,
            self.infeasible_claimed,
            self.infeasible_total
        )
    }
}

/// Plans each crossing, checks the replay identity of every plan and the geometric bound
/// against every witness, and tallies by variant and in all (key `all`).
fn run_family(crossings: &[(&'static str, Crossing)], t: &mut BTreeMap<&'static str, Tally>) {
    for (name, c) in crossings {
        let p = plan(&c.wreck).unwrap();
        let run = run_bore(&c.wreck.bore, &p.report.schedule, Detail::Stations).unwrap();
        assert_eq!(run, p.report.run, "seed {}: replay identity", c.seed);
        for key in [*name, "all"] {
            let t = t.entry(key).or_default();
            match &c.witness {
                Some(w) => {
                    t.feasible_total += 1;
                    let wr = run_bore(&c.wreck.bore, w, Detail::StageEnds).unwrap();
                    let kappa = stage_bend_curvature(&wr.stages, c.wreck.bend_window_m);
                    if kappa * p.bounds.geometric_radius_m < 1.0 - 1e-9
                        || p.bounds.stages_lower_bound > w.len()
                        || p.bounds.steers_lower_bound > steers(w)
                    {
                        t.bound_violated += 1;
                    }
                    if p.bounds.binding.is_proof() {
                        t.certified_infeasible += 1;
                    }
                    if p.report.feasible {
                        t.feasible_solved += 1;
                        let gap = p.report.schedule.len() as i64 - w.len() as i64;
                        t.stage_gap.push(gap);
                        if gap <= 0 {
                            t.within_witness_stages += 1;
                        }
                    } else {
                        t.failures
                            .push(format!("seed {}: {}", c.seed, p.report.reason));
                    }
                }
                None => {
                    t.infeasible_total += 1;
                    if p.report.feasible {
                        t.infeasible_claimed += 1;
                    }
                }
            }
        }
    }
}

fn family(seeds: std::ops::Range<u64>, feasible: bool) -> Vec<(&'static str, Crossing)> {
    let opts = family_options(feasible);
    seeds
        .map(|s| {
            let (name, o) = &opts[(s % opts.len() as u64) as usize];
            (*name, generate(s, o).unwrap())
        })
        .collect()
}

/// The `cargo test` subset of the family: 8 feasible crossings (two of each constants ×
/// seabed) and 4 infeasible ones.
#[test]
fn generated_family_subset() {
    let mut t = BTreeMap::new();
    run_family(&family(0..8, true), &mut t);
    run_family(&family(1000..1004, false), &mut t);
    let all = &t["all"];
    assert_eq!(all.infeasible_claimed, 0, "{all:?}");
    assert_eq!(all.bound_violated, 0, "{all:?}");
    assert_eq!(all.certified_infeasible, 0, "{all:?}");
    assert!(all.feasible_solved + 1 >= all.feasible_total, "{all:?}");
}

/// The full family: 200 feasible and 50 infeasible crossings, 50 + 12 or 13 of each variant.
/// Run with `cargo test --test it wreck::generated_family_full -- --ignored --nocapture`.
#[test]
#[ignore]
fn generated_family_full() {
    let mut t = BTreeMap::new();
    run_family(&family(0..200, true), &mut t);
    run_family(&family(1000..1050, false), &mut t);
    for (name, v) in &t {
        println!("{name}: {}", v.line());
    }
    let all = &t["all"];
    for f in &all.failures {
        println!("unsolved: {f}");
    }
    let solved = all.feasible_solved as f64 / all.feasible_total as f64;
    let within = all.within_witness_stages as f64 / all.feasible_solved.max(1) as f64;
    assert_eq!(all.infeasible_claimed, 0);
    assert_eq!(all.bound_violated, 0);
    assert_eq!(all.certified_infeasible, 0);
    assert!(solved >= 0.98, "{solved}");
    assert!(within >= 0.90, "{within}");
}

/// Regression (issue 25): the two crossings of the family that the planner left unsolved,
/// seeds 34 and 86 (V1 constants, layered seabed). Their witnesses level off under the hull,
/// hold 15-20 m and build again; the best drop-tangent-build attempts came out 7.9 m past the
/// exit (34) or 0.12 m short of the clearance (86). A level-hold-build shape threads both.
#[test]
fn issue_25_layered_v1_crossings_that_hold_level_are_solved() {
    let opts = family_options(true);
    for seed in [34u64, 86] {
        let (name, o) = &opts[(seed % opts.len() as u64) as usize];
        assert_eq!(*name, "V1 layered");
        let c = generate(seed, o).unwrap();
        let p = plan(&c.wreck).unwrap();
        assert!(p.report.feasible, "seed {seed}: {}", p.report.reason);
        let run = run_bore(&c.wreck.bore, &p.report.schedule, Detail::Stations).unwrap();
        assert_eq!(run, p.report.run, "seed {seed}: replay identity");
    }
}

/// The first `n` crossings of the V1 layered family: the V1 constants on a soft layer over
/// a stiffer one, from the seeds 5000 on (none of them in the mixed family above) that make a
/// crossing (some draw none in the generator's 200 tries). Many of their witnesses level off
/// under the hull and hold a long tangent before they build again.
fn v1_layered_family(n: usize) -> Vec<(&'static str, Crossing)> {
    let o = GeneratorOptions::v1(SeabedKind::Layered, true);
    (5000..)
        .filter_map(|s| generate(s, &o).ok())
        .take(n)
        .map(|c| ("V1 layered", c))
        .collect()
}

/// The `cargo test` subset of the V1 layered family: its first 4 crossings.
#[test]
fn v1_layered_family_subset() {
    let mut t = BTreeMap::new();
    run_family(&v1_layered_family(4), &mut t);
    let all = &t["all"];
    assert_eq!(all.bound_violated, 0, "{all:?}");
    assert_eq!(all.certified_infeasible, 0, "{all:?}");
    assert_eq!(all.feasible_solved, all.feasible_total, "{all:?}");
}

/// The V1 layered family: 120 feasible crossings, solved at 98 % or more.
/// Run with
/// `cargo test --release --test it wreck::v1_layered_family_full -- --ignored --nocapture`.
#[test]
#[ignore]
fn v1_layered_family_full() {
    let mut t = BTreeMap::new();
    run_family(&v1_layered_family(120), &mut t);
    let all = &t["all"];
    println!("V1 layered family: {}", all.line());
    for f in &all.failures {
        println!("unsolved: {f}");
    }
    let solved = all.feasible_solved as f64 / all.feasible_total as f64;
    assert_eq!(all.bound_violated, 0);
    assert_eq!(all.certified_infeasible, 0);
    assert!(solved >= 0.98, "{solved}");
}

/// Regression (issue 28): an exit 600 m away, beyond any shape the search tries, said
/// "no attempt was simulated (best of 0 candidate schedules)". An infeasible verdict now
/// always says what was tried and reports a simulated best attempt.
#[test]
fn issue_28_an_unreachable_exit_says_what_was_tried() {
    // 600 m away within 6 stages: the level-hold-build shapes reach it in 9
    let (dir, path) = edited(|t| {
        t.replace("north_m = 60.0", "north_m = 600.0")
            .replace("max_stages = 25", "max_stages = 6")
    });
    let out = dir.path().join("plan");
    let p = plan_command(&path, &out, &PlanOptions { plots: false })
        .unwrap()
        .plan;
    let reason = &p.report.reason;
    assert!(!p.report.feasible, "{reason}");
    assert!(!reason.contains("no attempt was simulated"), "{reason}");
    assert!(!reason.contains("best of 0 candidate"), "{reason}");
    assert!(reason.contains("best attempt"), "{reason}");
    assert!(
        !p.report.schedule.is_empty(),
        "the best attempt is simulated"
    );
    let json = read_json(&out.join("plan.json"));
    assert_eq!(json["feasible"], false);
    assert!(
        num(&json, "exit_error_m") > 500.0,
        "the miss is the 3D distance to a target 600 m away: {}",
        json["exit_error_m"]
    );
}

/// A stage budget that no shape of the search fits (2 stages: a shape needs a steer between
/// drills): the verdict still reports a simulated best attempt, the straight drill along the
/// entry's axis, never "best of 0 candidate schedules".
#[test]
fn issue_25_a_budget_no_shape_fits_still_reports_a_simulated_attempt() {
    let (dir, path) = edited(|t| t.replace("max_stages = 25", "max_stages = 2"));
    let out = dir.path().join("plan");
    let p = plan_command(&path, &out, &PlanOptions { plots: false })
        .unwrap()
        .plan;
    let reason = &p.report.reason;
    assert!(!p.report.feasible, "{reason}");
    assert!(!reason.contains("best of 0 candidate"), "{reason}");
    assert!(
        reason.contains("best attempt, one straight drill"),
        "{reason}"
    );
    assert_eq!(p.report.schedule.len(), 1, "{reason}");
    assert!(!p.report.run.stations.is_empty());
}

/// The box example's exit moved from 60 m to 600 m: a bore that descends, holds a level
/// tangent of over 500 m and builds to the exit, within the example's 25 stages (issue 25's
/// level-hold-build shapes; before them the search's shapes did not reach it).
#[test]
fn issue_25_a_far_exit_is_reached_by_a_long_level_hold() {
    let (dir, path) = edited(|t| t.replace("north_m = 60.0", "north_m = 600.0"));
    let out = dir.path().join("plan");
    let p = plan_command(&path, &out, &PlanOptions { plots: false })
        .unwrap()
        .plan;
    assert!(p.report.feasible, "{}", p.report.reason);
    let json = read_json(&out.join("plan.json"));
    assert!(
        num(&json, "bore_length_m") > 590.0,
        "{}",
        json["bore_length_m"]
    );
    assert!(
        num(&json, "exit_error_m") <= 0.5,
        "{}",
        json["exit_error_m"]
    );
}

// --- the hardened family (issue 25): realistic crossings made harder ----------------------

use mudpen_core::crossing::{generate_hardened, Hardened, Hardening};
use mudpen_core::planner::search::steers;

/// Tallies of a hardened family run, by kind of hardening and in all.
#[derive(Debug, Default)]
struct Hard {
    total: usize,
    planned: usize,
    unplanned: usize,
    proven: usize,
    /// Plan times of the hardened crossings, s.
    times: Vec<f64>,
}

/// Checks every bound against what threads it, on the hardened family: the base crossing
/// (threaded by its witness) and a planned hardened one are never proven infeasible, and
/// their stage and steer bounds never pass the witness's or the plan's counts. An
/// unplanned one reports a simulated best attempt. Tallies by kind and in all.
fn run_hardened(crossings: &[Hardened], t: &mut BTreeMap<&'static str, Hard>) {
    for h in crossings {
        let base = plan(&h.base.wreck).unwrap();
        let witness = h.base.witness.as_ref().unwrap();
        let b = &base.bounds;
        assert!(
            !b.binding.is_proof(),
            "seed {}: base proven: {}",
            h.seed,
            base.report.reason
        );
        assert!(
            b.stages_lower_bound <= witness.len() && b.steers_lower_bound <= steers(witness),
            "seed {}: bounds {} stages {} steers above the witness's {} {}",
            h.seed,
            b.stages_lower_bound,
            b.steers_lower_bound,
            witness.len(),
            steers(witness)
        );
        let t0 = std::time::Instant::now();
        let p = plan(&h.wreck).unwrap();
        let secs = t0.elapsed().as_secs_f64();
        let kind = match h.hardening {
            Hardening::BendLimit(_) => "bend limit",
            Hardening::DeeperHull(_) => "deeper hull",
            Hardening::StageBudget(_) => "stage budget",
        };
        let proven = p.bounds.binding.is_proof();
        if p.report.feasible {
            assert!(
                !proven,
                "seed {}: planned yet proven: {}",
                h.seed, p.report.reason
            );
            assert!(
                p.bounds.stages_lower_bound <= p.report.schedule.len()
                    && p.bounds.steers_lower_bound <= steers(&p.report.schedule),
                "seed {}: {}",
                h.seed,
                p.report.reason
            );
        } else {
            let reason = &p.report.reason;
            assert!(!p.report.schedule.is_empty(), "seed {}: {reason}", h.seed);
            assert!(!reason.contains("no attempt was simulated"), "{reason}");
            assert!(reason.contains("best attempt"), "seed {}: {reason}", h.seed);
        }
        for key in [kind, "all"] {
            let e = t.entry(key).or_default();
            e.total += 1;
            e.times.push(secs);
            if p.report.feasible {
                e.planned += 1;
            } else {
                e.unplanned += 1;
                e.proven += usize::from(proven);
            }
        }
    }
}

fn hardened(seeds: std::ops::Range<u64>) -> Vec<Hardened> {
    let opts = family_options(true);
    seeds
        .map(|s| {
            generate_hardened(s, &opts[(s % opts.len() as u64) as usize].1)
                .unwrap_or_else(|e| panic!("seed {s}: {e}"))
        })
        .collect()
}

fn hard_line(h: &Hard) -> String {
    let mut times = h.times.clone();
    times.sort_by(f64::total_cmp);
    format!(
        "{} crossings: planned {}, not planned {}, of those proven infeasible {} ({:.1} %); plan time median {:.2} s, max {:.2} s",
        h.total,
        h.planned,
        h.unplanned,
        h.proven,
        100.0 * h.proven as f64 / h.unplanned.max(1) as f64,
        times.get(times.len() / 2).copied().unwrap_or(0.0),
        times.last().copied().unwrap_or(0.0)
    )
}

/// The `cargo test` subset of the hardened family: the soundness checks on 6 crossings.
#[test]
fn hardened_family_subset() {
    let mut t = BTreeMap::new();
    run_hardened(&hardened(0..6), &mut t);
    assert_eq!(t["all"].total, 6);
}

/// The full hardened family: 120 crossings, 30 of each constants × seabed variant, about a
/// third of each hardening. Prints the share of the unplanned ones the certificate proves.
/// Run with `cargo test --release --test it wreck::hardened_family_full -- --ignored --nocapture`.
#[test]
#[ignore]
fn hardened_family_full() {
    let mut t = BTreeMap::new();
    run_hardened(&hardened(0..120), &mut t);
    for (name, h) in &t {
        println!("{name}: {}", hard_line(h));
    }
    assert_eq!(t["all"].total, 120);
}

/// Every bound against every witness of a wider feasible family, without planning: 400
/// crossings (100 of each constants × seabed variant, seeds 0-399), each with its witness.
/// No bound may prove a witnessed crossing infeasible, and the stage and steer bounds and the
/// geometric radius may never pass the witness's. Prints the tally. Run with
/// `cargo test --release --test it wreck::witness_bounds_sweep -- --ignored --nocapture`.
#[test]
#[ignore]
fn witness_bounds_sweep() {
    use mudpen_core::bore::entry_pose;
    use mudpen_core::planner::bound::bounds;
    use mudpen_core::planner::search::capacity_of;
    let opts = family_options(true);
    let (mut checked, mut stages_tight) = (0, 0);
    for s in 0..400u64 {
        let (name, o) = &opts[(s % opts.len() as u64) as usize];
        let c = generate(s, o).unwrap();
        let w = &c.wreck;
        let witness = c.witness.as_ref().unwrap();
        let start = entry_pose(&w.bore);
        let b = bounds(w, &start.position_m, &start.axis(), capacity_of(w).unwrap()).unwrap();
        let run = run_bore(&w.bore, witness, Detail::StageEnds).unwrap();
        let kappa = stage_bend_curvature(&run.stages, w.bend_window_m);
        assert!(
            !b.binding.is_proof(),
            "seed {s} ({name}): a witnessed crossing proven infeasible: {}",
            b.text(w)
        );
        assert!(
            kappa * b.geometric_radius_m >= 1.0 - 1e-9
                && b.stages_lower_bound <= witness.len()
                && b.steers_lower_bound <= steers(witness),
            "seed {s} ({name}): a bound passes the witness ({} stages, {} steers, bend radius \
             {:.2} m): {}",
            witness.len(),
            steers(witness),
            1.0 / kappa,
            b.text(w)
        );
        checked += 1;
        stages_tight += usize::from(b.stages_lower_bound == witness.len());
    }
    println!(
        "{checked} witnessed crossings: none proven infeasible, no bound above its witness; \
         stage bound equal to the witness's count on {stages_tight}"
    );
}
