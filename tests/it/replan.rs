//! `mudpen replan` end to end: the job in progress, against `mudpen plan` and `mudpen bore`.
//!
//! - replaying `done.csv` and then the printed remainder (`schedule.csv` of the replan)
//!   with `mudpen bore` gives the bore the replan planned: the same end, feasible;
//! - surveys that contradict the executed stages exit 2 with the row named, and write
//!   nothing;
//! - the shipped `examples/job-in-progress/` gives its next stage;
//! - a remainder in hand (`--remainder`) is kept when it still fits and repaired when it
//!   does not, and the repaired job replays;
//! - the surveyed bore ensemble (with its repairs) is identical at 1 and 2 threads.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mudpen() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mudpen"))
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn run(args: &[&str]) -> Output {
    mudpen().args(args).output().expect("mudpen runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The first `k` data rows of a CSV (with its header).
fn head(path: &Path, k: usize) -> String {
    let t = std::fs::read_to_string(path).unwrap();
    let mut lines = t.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for l in lines.take(k) {
        out.push_str(l);
        out.push('\n');
    }
    out
}

/// A planned job, drilled for `k` stages: (tempdir, plan dir, done.csv, survey.csv).
fn job(wreck: &Path, k: usize) -> (tempfile::TempDir, PathBuf, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = |s: &str| dir.path().join(s);
    let o = run(&[
        "plan",
        wreck.to_str().unwrap(),
        "--no-plots",
        "--out",
        p("plan").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    std::fs::write(p("done.csv"), head(&p("plan").join("schedule.csv"), k)).unwrap();
    // the survey of the stages done: `mudpen bore` on done.csv
    let o = run(&[
        "bore",
        wreck.to_str().unwrap(),
        "--schedule",
        p("done.csv").to_str().unwrap(),
        "--no-plots",
        "--out",
        p("done").to_str().unwrap(),
    ]);
    // the partial bore is not a crossing yet: exit 1 is expected
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let (plan, done, survey) = (p("plan"), p("done.csv"), p("done").join("survey.csv"));
    (dir, plan, done, survey)
}

#[test]
fn replaying_done_then_the_remainder_reproduces_the_planned_bore() {
    let wreck = repo("examples/wreck-box-22m.toml");
    let (dir, _plan, done, survey) = job(&wreck, 4);
    let out = dir.path().join("replan");
    let o = run(&[
        "replan",
        wreck.to_str().unwrap(),
        "--done",
        done.to_str().unwrap(),
        "--survey",
        survey.to_str().unwrap(),
        "--no-plots",
        "--no-learning",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let first = String::from_utf8_lossy(&o.stdout)
        .lines()
        .next()
        .unwrap()
        .to_owned();
    assert!(first.starts_with("next: stage 5 of "), "{first}");
    let pose = json(&out.join("pose.json"));
    assert_eq!(pose["done_stages"], 4);
    assert_eq!(pose["next_command"].as_str().unwrap(), first);
    // done + remainder, replayed from the entry
    let rest = std::fs::read_to_string(out.join("schedule.csv")).unwrap();
    let mut all = std::fs::read_to_string(&done).unwrap();
    for l in rest.lines().skip(1) {
        // the remainder's stages are numbered on from the done stages': 5, 6, ...
        all.push_str(l);
        all.push('\n');
    }
    // the estimate from a dense exact survey is the true pose to minimum curvature's error
    // (well under a centimetre)
    assert_replays(&wreck, dir.path(), &all, &out, "replanned");
}

#[test]
fn contradicting_surveys_exit_2_and_write_nothing() {
    let wreck = repo("examples/wreck-box-22m.toml");
    let (dir, _plan, done, survey) = job(&wreck, 4);
    let rows: Vec<String> = std::fs::read_to_string(&survey)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect();
    type Edit = Box<dyn Fn(&mut Vec<Vec<String>>)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "backwards",
            Box::new(|r: &mut Vec<Vec<String>>| {
                let n = r.len();
                r[n - 2][0] = "0.5".into();
            }),
            "goes backwards",
        ),
        (
            "jump",
            Box::new(|r: &mut Vec<Vec<String>>| {
                let n = r.len();
                let inc: f64 = r[n - 1][1].parse().unwrap();
                r[n - 1][1] = format!("{}", inc - 25.0);
            }),
            "turns",
        ),
        (
            "too far",
            Box::new(|r: &mut Vec<Vec<String>>| {
                let n = r.len();
                let md: f64 = r[n - 1][0].parse().unwrap();
                r[n - 1][0] = format!("{}", md + 30.0);
            }),
            "contradicts done.csv",
        ),
    ];
    for (name, edit, expect) in cases {
        let mut table: Vec<Vec<String>> = rows[1..]
            .iter()
            .map(|l| l.split(',').map(str::to_owned).collect())
            .collect();
        edit(&mut table);
        let mut t = format!("{}\n", rows[0]);
        for r in &table {
            t.push_str(&r.join(","));
            t.push('\n');
        }
        let bad = dir.path().join(format!("{name}.csv"));
        std::fs::write(&bad, t).unwrap();
        let out = dir.path().join(format!("out-{name}"));
        let o = run(&[
            "replan",
            wreck.to_str().unwrap(),
            "--done",
            done.to_str().unwrap(),
            "--survey",
            bad.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", text(&o));
        let msg = text(&o);
        assert!(msg.contains(expect) && msg.contains("row"), "{name}: {msg}");
        assert!(!out.exists(), "{name}: nothing written");
    }
}

/// `mudpen replan` on the shipped `examples/job-in-progress/`, with the flags `extra`,
/// writing to `out`.
fn replan_shipped_job(out: &Path, extra: &[&str]) -> Output {
    let d = repo("examples/job-in-progress");
    let files = [
        d.join("wreck.toml"),
        d.join("done.csv"),
        d.join("survey.csv"),
    ];
    let [wreck, done, survey] = files.each_ref().map(|p| p.to_str().unwrap());
    let mut args = vec!["replan", wreck, "--done", done, "--survey", survey];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    run(&args)
}

#[test]
fn the_shipped_job_in_progress_gives_its_next_stage() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = replan_shipped_job(&out, &[]);
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(1),
        "{}",
        text(&o)
    );
    let first = String::from_utf8_lossy(&o.stdout)
        .lines()
        .next()
        .unwrap()
        .to_owned();
    assert!(first.starts_with("next: stage "), "{first}");
    let pose = json(&out.join("pose.json"));
    for s in pose["position_sd_m"].as_array().unwrap() {
        assert!(
            s.as_f64().unwrap() > 0.0,
            "a noisy survey has an uncertainty"
        );
    }
    for f in [
        "schedule.csv",
        "plan.json",
        "path.csv",
        "plots/profile.svg",
        "plots/plan_view.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // planned within the closed loop's default margins, and says so
    assert_eq!(pose["margins"]["exit_tolerance_share"], 0.6);
    assert_eq!(pose["margins"]["bend_curvature_share"], 0.9);
}

/// A margin outside [0.05, 1] is refused with exit code 2, naming the flag and its value,
/// and nothing is written.
#[test]
fn a_margin_outside_zero_to_one_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, value) in [
        ("--exit-tolerance-share", "1.5"),
        ("--exit-tolerance-share", "0"),
        ("--exit-tolerance-share", "1e-310"),
        ("--bend-curvature-share", "-0.2"),
        ("--bend-curvature-share", "NaN"),
    ] {
        let out = dir.path().join("out");
        let given = format!("{flag}={value}");
        let o = replan_shipped_job(&out, &[&given]);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(flag), "{flag} {value}: {err}");
        assert!(err.contains(value), "{flag} {value}: {err}");
        assert!(err.contains("[0.05, 1]"), "{flag} {value}: {err}");
        assert!(!out.exists(), "{flag} {value}: nothing written");
    }
}

/// The surveyed closed loop, with learning and the oracle, gives the same `samples.csv` and
/// `summary.json` at 1 and 2 threads: every sample's survey noise comes from its own stream,
/// and the planner collects its parallel candidates in order.
#[test]
fn surveyed_bore_ensemble_is_identical_at_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let wreck = repo("examples/wreck-box-22m.toml");
    let ens = dir.path().join("ens.toml");
    std::fs::write(
        &ens,
        format!(
            r#"
[ensemble]
kind = "bore"
base = "{}"

[[ensemble.vary]]
target = "seabed.layers[0].cohesion_pa"
distribution = "lognormal"
sigma = 0.2

[ensemble.closed_loop]
oracle = true

[ensemble.closed_loop.survey_tool]
inclination_sd_deg = 0.1
azimuth_sd_deg = 0.5

[ensemble.closed_loop.learning]

[ensemble.closed_loop.search]
propulsion_levels = 1
spacing_levels = 2
"#,
            wreck.display()
        ),
    )
    .unwrap();
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}"));
        let o = run(&[
            "ensemble",
            ens.to_str().unwrap(),
            "--samples",
            "2",
            "--seed",
            "5",
            "--threads",
            threads,
            "--no-progress",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        outs.push(out);
    }
    for f in ["samples.csv", "summary.json"] {
        let a = std::fs::read(outs[0].join(f)).unwrap();
        let b = std::fs::read(outs[1].join(f)).unwrap();
        assert_eq!(a, b, "{f} differs between 1 and 2 threads");
    }
    let s = json(&outs[0].join("summary.json"));
    for g in ["oracle", "open_loop", "closed_loop", "closed_loop_learning"] {
        assert_eq!(s[g]["evaluated"], 2, "{g}: {}", s[g]);
        assert!(s[g]["success_ci95"][1].as_f64().unwrap() > 0.0);
    }
    let header = std::fs::read_to_string(outs[0].join("samples.csv")).unwrap();
    let header = header.lines().next().unwrap();
    for c in ["closed_success", "learn_success", "oracle_success"] {
        assert!(header.contains(c), "{header}");
    }
    // the repair path ran (at both thread counts: the files are identical), and every
    // re-plan is a repair or a search
    let t = std::fs::read_to_string(outs[0].join("samples.csv")).unwrap();
    let cols: Vec<&str> = header.split(',').collect();
    let at = |name: &str| cols.iter().position(|c| *c == name).unwrap();
    let mut repairs = 0;
    for row in t.lines().skip(1) {
        let v: Vec<&str> = row.split(',').collect();
        for g in ["closed", "learn"] {
            let n = |c: &str| v[at(&format!("{g}_{c}"))].parse::<usize>().unwrap();
            assert_eq!(n("replans"), n("repairs") + n("searches"), "{row}");
            repairs += n("repairs");
        }
    }
    assert!(repairs > 0, "no re-plan was a repair:\n{t}");
}

/// `--remainder`: the rest of the schedule in hand is kept when it still meets every
/// constraint from the estimate, and repaired when it does not. Here the remainder is the
/// plan's own after 4 stages, drilled exactly (kept as it is), and the same with its next
/// drill 0.6 m longer and its final drill 1 m short (the exit is missed): the repair keeps
/// its stages, re-solves the lengths and the toolface, and replaying done.csv and then the
/// repaired remainder with `mudpen bore` reproduces the bore the replan planned.
#[test]
fn a_remainder_in_hand_is_kept_or_repaired_and_replays() {
    let wreck = repo("examples/wreck-box-22m.toml");
    let k = 4;
    let (dir, plan, done, survey) = job(&wreck, k);
    let planned = std::fs::read_to_string(plan.join("schedule.csv")).unwrap();
    let mut lines = planned.lines();
    let header = lines.next().unwrap().to_owned();
    let rest: Vec<Vec<String>> = lines
        .skip(k)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    let drill = |r: &[String]| -> f64 { r[4].parse().unwrap() };
    let write = |name: &str, rows: &[Vec<String>]| {
        let mut t = format!("{header}\n");
        // the rest in hand, numbered on from the k stages done
        for (i, r) in (k + 1..).zip(rows) {
            t.push_str(&format!("{i},{}\n", r[1..].join(",")));
        }
        let p = dir.path().join(name);
        std::fs::write(&p, t).unwrap();
        p
    };
    let replan = |remainder: &Path, out: &Path| {
        let o = run(&[
            "replan",
            wreck.to_str().unwrap(),
            "--done",
            done.to_str().unwrap(),
            "--survey",
            survey.to_str().unwrap(),
            "--remainder",
            remainder.to_str().unwrap(),
            "--no-plots",
            "--no-learning",
            // the keep and the repair at the constraints themselves: the plan's remainder
            // aims its steers at 97 % of the bend budget, outside the default margins
            "--exit-tolerance-share",
            "1",
            "--bend-curvature-share",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        o
    };
    // the plan's own remainder, from an exact survey, its final drill scheduled 1 m past
    // the seabed (the planner's cut length stops a hair short of the seabed from any other
    // estimate): kept as it is, the final drill cut where it comes out
    let mut long = rest.clone();
    let n = long.len();
    long[n - 1][4] = format!("{}", drill(&long[n - 1]) + 1.0);
    let exact = write("exact.csv", &long);
    let out = dir.path().join("kept");
    let o = replan(&exact, &out);
    assert!(
        text(&o).contains("(the remainder in hand, kept)"),
        "{}",
        text(&o)
    );
    assert_eq!(json(&out.join("pose.json"))["remainder_in_hand"], "kept");
    let kept = std::fs::read_to_string(out.join("schedule.csv")).unwrap();
    let kept: Vec<&str> = kept.lines().skip(1).collect();
    assert_eq!(kept.len(), rest.len());
    for (a, b) in kept.iter().zip(&rest) {
        let a: Vec<&str> = a.split(',').collect();
        assert_eq!(a[1..4], b[1..4], "kept stage for stage");
        let (x, y): (f64, f64) = (a[4].parse().unwrap_or(0.0), b[4].parse().unwrap_or(0.0));
        assert!(
            (x - y).abs() < 0.05,
            "the drill lengths as planned: {x} against {y}"
        );
    }

    // the next drill 0.6 m longer, the final drill 1 m short: repaired
    let mut off = rest.clone();
    assert_eq!(off[0][1], "drill");
    off[0][4] = format!("{}", drill(&off[0]) + 0.6);
    let n = off.len();
    off[n - 1][4] = format!("{}", drill(&off[n - 1]) - 1.0);
    let off = write("off.csv", &off);
    let out = dir.path().join("repaired");
    let o = replan(&off, &out);
    assert!(
        text(&o).contains("(the remainder in hand, repaired)"),
        "{}",
        text(&o)
    );
    let pose = json(&out.join("pose.json"));
    assert_eq!(pose["remainder_in_hand"], "repaired");
    assert_eq!(pose["feasible"], true);
    let fixed: Vec<Vec<String>> = std::fs::read_to_string(out.join("schedule.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    assert_eq!(fixed.len(), rest.len(), "the same stages");
    for (a, b) in fixed.iter().zip(&rest) {
        assert_eq!(a[1], b[1], "the same kind");
        assert_eq!(a[3], b[3], "the same propulsion");
    }
    // done + the repaired remainder, replayed from the entry
    let mut all = std::fs::read_to_string(&done).unwrap();
    for (i, r) in (k + 1..).zip(&fixed) {
        all.push_str(&format!("{i},{}\n", r[1..].join(",")));
    }
    assert_replays(&wreck, dir.path(), &all, &out, "repaired");
}

/// The survey is read by header name: a missing required column is named.
#[test]
fn a_missing_survey_column_is_named() {
    for (missing, header) in [
        ("md_m", "inc_deg,azi_deg\n"),
        ("inc_deg", "md_m,azi_deg\n"),
        ("azi_deg", "inc_deg,md_m\n"),
    ] {
        let e = mudpen_io::replan::parse_survey(header)
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("missing column `{missing}`")), "{e}");
    }
}

/// Replays `schedule` (the done stages and the remainder, in schedule.csv's columns) with
/// `mudpen bore` in `dir` and checks that it is feasible and ends within 1 cm of the end
/// that `replan` wrote to `out/plan.json` (`what`: how the remainder came about).
fn assert_replays(wreck: &Path, dir: &Path, schedule: &str, out: &Path, what: &str) {
    let full = dir.join("full.csv");
    std::fs::write(&full, schedule).unwrap();
    let o = run(&[
        "bore",
        wreck.to_str().unwrap(),
        "--schedule",
        full.to_str().unwrap(),
        "--no-plots",
        "--out",
        dir.join("full").to_str().unwrap(),
    ]);
    assert!(
        o.status.success(),
        "the replayed job is feasible: {}",
        text(&o)
    );
    let bore = json(&dir.join("full").join("bore.json"));
    let planned = json(&out.join("plan.json"));
    for i in 0..3 {
        let a = bore["end_position_m"][i].as_f64().unwrap();
        let b = planned["end_position_m"][i].as_f64().unwrap();
        assert!(
            (a - b).abs() < 0.01,
            "end coordinate {i}: replayed {a}, {what} {b}"
        );
    }
}
