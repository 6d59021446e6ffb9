//! The `mudpen` binary end to end: the shipped examples, the outputs' shape, and bad input.
//!
//! Every rejected scenario must exit with code 2, name the key path and the value, and leave
//! no output files behind.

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

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn help_explains_the_commands() {
    let o = run(&["--help"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("run"), "{text}");
    let o = run(&["run", "--help"]);
    let text = String::from_utf8_lossy(&o.stdout);
    for word in ["trajectory.csv", "summary.json", "--out", "code 2"] {
        assert!(text.contains(word), "run --help lacks {word}: {text}");
    }
}

#[test]
fn examples_run_end_to_end() {
    for example in ["paper-baseline", "layered-seabed", "geology-change"] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let scenario = repo(&format!("examples/{example}.toml"));
        let o = run(&[
            "run",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{example}: {}", stderr(&o));
        let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        for col in [
            "t_s",
            "xi_m",
            "zeta_m",
            "s_m",
            "theta_deg",
            "v_xi_m_s",
            "v_zeta_m_s",
            "q_deg_s",
            "depth_m",
            "p1_n",
            "p2_n",
            "p3_n",
            "p4_n",
            "p5_n",
            "pipe_torque_n_m",
        ] {
            assert!(header.contains(&col), "{example}: no column {col}");
        }
        assert!(!csv.contains("NaN") && !csv.contains("inf"));
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["end_reason"], "equilibrium", "{example}");
        assert!(summary["theta_final_deg"].as_f64().unwrap() > 0.0);
        for fig in [
            "path",
            "deflection",
            "angular_velocity",
            "speeds",
            "resistances",
        ] {
            let svg = std::fs::read_to_string(out.join(format!("plots/{fig}.svg"))).unwrap();
            assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{fig}");
        }
        // no temporary files left behind
        for entry in std::fs::read_dir(&out).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            assert!(!name.ends_with(".tmp"), "{name}");
        }
    }
}

#[test]
fn baseline_example_matches_the_library() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&[
        "run",
        repo("examples/paper-baseline.toml").to_str().unwrap(),
        "--out",
        dir.path().to_str().unwrap(),
        "--no-plots",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    let lib = mudpen_core::stage::run_stage(&mudpen_core::stage::StageSpec::paper_baseline())
        .unwrap()
        .summary;
    assert_eq!(
        s["theta_final_deg"].as_f64().unwrap(),
        lib.theta_final_deg()
    );
    assert!(!dir.path().join("plots").exists());
}

/// (file contents, key path that must be named, value text that must be named)
const BAD: &[(&str, &str, &str)] = &[
    ("[stage]\npropulsion_n = 3000\n[plate]\nguiding_angle_deg = 30\n[seabed]\nsoil = \"paper-a\"\n[bit]\nmass_kg = -3\n", "bit.mass_kg", "-3"),
    ("[stage]\npropulsion_n = 3000\n[plate]\nguiding_angle_deg = 30\narea_m2 = 0\n[seabed]\nsoil = \"paper-a\"\n", "plate.area_m2", "0"),
    ("[stage]\npropulsion_n = nan\n[plate]\nguiding_angle_deg = 30\n[seabed]\nsoil = \"paper-a\"\n", "stage.propulsion_n", "nan"),
    ("[stage]\npropulsion_n = 3000\n[plate]\nguiding_angle_deg = 30\n[seabed]\nsoil = { cohesion_pa = 1000, friction_angle_deg = 95 }\n", "seabed.soil.friction_angle_deg", "95"),
    ("[stage]\npropulsion_n = 3000\n[plate]\nguiding_angle_deg = 30\n[seabed]\nsoil = \"clay\"\n", "seabed.soil", "clay"),
    ("[stage]\npropulsion_n = 3000\npropulsion = 1\n[plate]\nguiding_angle_deg = 30\n[seabed]\nsoil = \"paper-a\"\n", "stage.propulsion", ""),
    ("[stage]\npropulsion_n = \"lots\"\n[plate]\nguiding_angle_deg = 30\n[seabed]\nsoil = \"paper-a\"\n", "stage.propulsion_n", "lots"),
    ("[stage]\npropulsion_n = 3000\n[plate]\nguiding_angle_deg = 90\n[seabed]\nsoil = \"paper-a\"\n", "plate.guiding_angle_deg", "90"),
    ("[stage]\npropulsion_n = 3000\n[plate]\nguiding_angle_deg = 30\n[seabed]\nsoil = \"paper-a\"\n[solver]\nrtol = inf\n", "solver.rtol", "inf"),
];

#[test]
fn bad_input_exits_2_names_the_key_and_leaves_nothing() {
    for (text, key, value) in BAD {
        let dir = tempfile::tempdir().unwrap();
        let scenario = dir.path().join("bad.toml");
        std::fs::write(&scenario, text).unwrap();
        let out = dir.path().join("out");
        let o = run(&[
            "run",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        assert!(err.contains(key), "message does not name {key}: {err}");
        assert!(
            err.contains(value),
            "message does not name the value {value}: {err}"
        );
        assert!(
            err.contains("bad.toml"),
            "message does not name the file: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists(), "{key}: a rejected run left {out:?}");
    }
}

#[test]
fn missing_file_and_syntax_error_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&[
        "run",
        dir.path().join("nope.toml").to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nope.toml"));
    let bad = dir.path().join("syntax.toml");
    std::fs::write(&bad, "[stage\npropulsion_n = 1").unwrap();
    let o = run(&[
        "run",
        bad.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("line 1"), "{}", stderr(&o));
    assert!(!dir.path().join("o").exists());
}

#[test]
fn unknown_flag_is_a_usage_error() {
    let o = run(&["run", "x.toml", "--bogus"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn paper_command_writes_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let o = run(&["paper", "--out", out.to_str().unwrap(), "--no-progress"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(page.contains("<svg"));
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("reproduction.json")).unwrap())
            .unwrap();
    assert!(rep["records"].as_array().unwrap().len() >= 58);
}

#[test]
fn plan_exit_codes_and_replay() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plan");
    let wreck = repo("examples/wreck-box-22m.toml");
    let o = run(&[
        "plan",
        wreck.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for f in [
        "plan.json",
        "schedule.csv",
        "path.csv",
        "survey.csv",
        "hull.csv",
        "plots/profile.svg",
        "plots/plan_view.svg",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // replay through the binary reproduces the path
    let replay = dir.path().join("bore");
    let o = run(&[
        "bore",
        wreck.to_str().unwrap(),
        "--schedule",
        out.join("schedule.csv").to_str().unwrap(),
        "--out",
        replay.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let a = std::fs::read_to_string(out.join("path.csv")).unwrap();
    let b = std::fs::read_to_string(replay.join("path.csv")).unwrap();
    assert_eq!(a, b, "a replayed plan reproduces its path");

    let infeasible = repo("examples/wreck-infeasible.toml");
    let o = run(&[
        "plan",
        infeasible.to_str().unwrap(),
        "--out",
        dir.path().join("inf").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "no feasible plan exits 1");
    assert!(String::from_utf8_lossy(&o.stdout).contains("infeasible"));
}

#[test]
fn bad_wreck_exits_2_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo("examples/wreck-box-22m.toml")).unwrap();
    let bad = text.replacen("[constraints]", "[constraints]\nclearence_m = 1.0", 1);
    assert_ne!(bad, text);
    let path = dir.path().join("bad-wreck.toml");
    // the example includes ../data/calibrated.toml relative to itself
    let text = bad.replace(
        "../data/calibrated.toml",
        repo("data/calibrated.toml").to_str().unwrap(),
    );
    std::fs::write(&path, text).unwrap();
    let out = dir.path().join("o");
    let o = run(&[
        "plan",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("constraints.clearence_m"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

// ---------------------------------------------------------------------------------------------
// Issue 13: what a new user saw
// ---------------------------------------------------------------------------------------------

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Regression (issue 13): `mudpen run nope.toml` printed the OS error twice.
#[test]
fn a_missing_file_is_reported_once() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.toml");
    let o = run(&["run", missing.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    assert_eq!(err.matches("nope.toml").count(), 1, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

/// Regression (issue 13): an ensemble file without `base =` printed the error three times.
#[test]
fn an_ensemble_without_base_is_reported_once() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo("examples/ensemble-stage.toml")).unwrap();
    let no_base: String = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("base"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(no_base, text);
    let path = dir.path().join("no-base.toml");
    std::fs::write(&path, no_base).unwrap();
    let o = run(&[
        "ensemble",
        path.to_str().unwrap(),
        "--samples",
        "2",
        "--no-progress",
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("base"), "{err}");
    assert_eq!(err.matches("missing").count(), 1, "{err}");
}

/// Regression (issue 13): `run`, `plan` and `ensemble --out FILE` said "creating output
/// directory …: File exists", while `paper` said "exists and is not a directory".
#[test]
fn an_output_path_that_is_a_file_gets_one_message_from_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("taken");
    std::fs::write(&file, "x").unwrap();
    let f = file.to_str().unwrap();
    let baseline = repo("examples/paper-baseline.toml");
    let wreck = repo("examples/wreck-box-22m.toml");
    let ens = repo("examples/ensemble-stage.toml");
    let commands: [Vec<&str>; 4] = [
        vec!["run", baseline.to_str().unwrap(), "--out", f],
        vec!["plan", wreck.to_str().unwrap(), "--out", f],
        vec![
            "ensemble",
            ens.to_str().unwrap(),
            "--samples",
            "2",
            "--no-progress",
            "--out",
            f,
        ],
        vec!["paper", "--no-progress", "--out", f],
    ];
    for args in commands {
        let o = run(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(&format!("output path {f} exists and is not a directory")),
            "{args:?}: {err}"
        );
        assert!(!err.contains("File exists"), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
}

/// Regression (issue 13): a wreck file given to `run` said only "constraints: unknown key".
#[test]
fn a_wreck_file_given_to_run_suggests_plan() {
    let wreck = repo("examples/wreck-box-22m.toml");
    let dir = tempfile::tempdir().unwrap();
    let o = run(&[
        "run",
        wreck.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("mudpen plan"), "{err}");
    assert!(err.contains("wreck scenario"), "{err}");
    let ens = repo("examples/ensemble-stage.toml");
    let o = run(&[
        "run",
        ens.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert!(stderr(&o).contains("mudpen ensemble"), "{}", stderr(&o));
    assert!(!dir.path().join("o").exists());
}

/// Regression (issue 28): `plan` (and `bore`, `ensemble`) on a file of another kind said only
/// `stage: unknown key`; they now name the kind and the command, as `run` does.
#[test]
fn a_stage_file_given_to_plan_suggests_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let stage = repo("examples/paper-baseline.toml");
    let wreck = repo("examples/wreck-box-22m.toml");
    for args in [
        vec!["plan", stage.to_str().unwrap()],
        vec!["bore", stage.to_str().unwrap(), "--schedule", "x.csv"],
    ] {
        let o = run(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("this is a stage scenario: simulate it with `mudpen run"),
            "{args:?}: {err}"
        );
    }
    let o = run(&[
        "ensemble",
        wreck.to_str().unwrap(),
        "--samples",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("this is a wreck scenario: plan it with `mudpen plan"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

/// Regression (issue 28): `--done` and `--survey` swapped said only `unknown column md_m`.
#[test]
fn swapped_done_and_survey_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let job = |f: &str| repo(&format!("examples/job-in-progress/{f}"));
    let replan = |done: &str, survey: &str| {
        let o = run(&[
            "replan",
            job("wreck.toml").to_str().unwrap(),
            "--done",
            job(done).to_str().unwrap(),
            "--survey",
            job(survey).to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        stderr(&o)
    };
    let err = replan("survey.csv", "done.csv");
    assert!(
        err.contains("survey.csv: this is a survey (md_m, inc_deg, azi_deg): pass it as --survey"),
        "{err}"
    );
    let err = replan("done.csv", "done.csv");
    assert!(
        err.contains("done.csv: this is a schedule of stages: pass it as --done"),
        "{err}"
    );
    assert!(!out.exists());
}

/// Regression (issue 28): a file that is not UTF-8 said only "stream did not contain valid
/// UTF-8"; the error now gives the byte, line and column, for every kind of input.
#[test]
fn a_file_that_is_not_utf8_says_where() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("latin1.toml");
    std::fs::write(&bad, b"title = \"x\"\nname = \"caf\xe9\"\n").unwrap();
    let out = dir.path().join("o");
    let want = "not UTF-8 at byte 23 (line 2, column 12)";
    for cmd in ["run", "plan"] {
        let o = run(&[cmd, bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains(want), "{cmd}: {}", stderr(&o));
    }
    let wreck = repo("examples/wreck-box-22m.toml");
    let o = run(&[
        "bore",
        wreck.to_str().unwrap(),
        "--schedule",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains(want), "{}", stderr(&o));
    assert!(!out.exists());
}

/// Regression (issue 13): `run --no-plots` into an earlier run's folder left the old plots.
#[test]
fn run_without_plots_removes_stale_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o_str = out.to_str().unwrap();
    let baseline = repo("examples/paper-baseline.toml");
    let o = run(&["run", baseline.to_str().unwrap(), "--out", o_str, "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("plots/path.svg").exists());
    // a file of the user's own in plots/ is kept
    std::fs::write(out.join("plots/notes.txt"), "mine").unwrap();
    let o = run(&[
        "run",
        baseline.to_str().unwrap(),
        "--out",
        o_str,
        "--quiet",
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let left: Vec<_> = std::fs::read_dir(out.join("plots"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["notes.txt"]);
    std::fs::remove_file(out.join("plots/notes.txt")).unwrap();
    let o = run(&[
        "run",
        baseline.to_str().unwrap(),
        "--out",
        o_str,
        "--quiet",
        "--no-plots",
    ]);
    assert!(o.status.success());
    assert!(out.join("trajectory.csv").exists());
}

/// Regression (issue 13): `--samples -5` got clap's tip to write `-- -5`.
#[test]
fn a_negative_count_is_explained() {
    let ens = repo("examples/ensemble-stage.toml");
    for flag in ["--samples", "--threads", "--seed"] {
        let mut args = vec!["ensemble", ens.to_str().unwrap(), flag, "-5"];
        if flag != "--samples" {
            args.extend(["--samples", "2"]);
        }
        let o = run(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flag}: {err}");
        assert!(!err.contains("-- -5"), "{flag}: {err}");
        assert!(
            err.contains("-5: expected a whole number >= 0"),
            "{flag}: {err}"
        );
    }
}

/// Regression (issue 13): the help said `DIR/…` while the placeholder read `<OUT>`.
#[test]
fn help_placeholders_match_the_text() {
    for cmd in [
        "run",
        "paper",
        "calibrate",
        "posterior",
        "plan",
        "sensitivity",
        "ensemble",
        "merge",
        "replan",
        "bore",
    ] {
        let o = run(&[cmd, "--help"]);
        let text = stdout(&o);
        assert!(!text.contains("<OUT>"), "{cmd}: {text}");
        assert!(text.contains("--out <DIR>"), "{cmd}: {text}");
        assert!(
            !text.contains("MODEL.md"),
            "{cmd} --help cites a file users do not have"
        );
    }
    assert!(!stdout(&run(&["--help"])).contains("MODEL.md"));
}

/// Regression (issue 13): `plan` printed "feasible: 11 stages" twice.
#[test]
fn plan_says_its_verdict_once() {
    let dir = tempfile::tempdir().unwrap();
    let wreck = repo("examples/wreck-box-22m.toml");
    let o = run(&[
        "plan",
        wreck.to_str().unwrap(),
        "--out",
        dir.path().join("p").to_str().unwrap(),
    ]);
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(out.matches("feasible").count(), 1, "{out}");
    // the verdict "feasible: N stages, bore length …" once (the margins line may count steer
    // stages against their lower bound)
    assert_eq!(out.matches(" stages, bore length").count(), 1, "{out}");
    assert!(out.contains("clearance"), "{out}");
}

/// Regression (issue 13): `merge` reported "(0 computed, 0 failed)", and shards of different
/// seeds printed `shard Some([1, 4]) there, Some([2, 4]) now`.
#[test]
fn merge_reports_what_it_merged_and_a_mismatch_without_debug_output() {
    let dir = tempfile::tempdir().unwrap();
    let ens = repo("examples/ensemble-stage.toml");
    let shard = |k: &str, seed: &str| {
        let out = dir.path().join(format!("s{k}-{seed}"));
        let o = run(&[
            "ensemble",
            ens.to_str().unwrap(),
            "--samples",
            "40",
            "--seed",
            seed,
            "--shard",
            &format!("{k}/2"),
            "--no-progress",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    };
    let (a, b, c) = (shard("1", "7"), shard("2", "7"), shard("2", "8"));
    let merged = dir.path().join("m");
    let o = run(&[
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    let out = stdout(&o);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.contains("merged from 2 shards"), "{out}");
    assert!(!out.contains("computed"), "{out}");
    let o = run(&[
        "merge",
        a.to_str().unwrap(),
        c.to_str().unwrap(),
        "--out",
        dir.path().join("m2").to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("seed 7 there, 8 now"), "{err}");
    assert!(!err.contains("Some("), "{err}");
    assert!(
        !err.contains("there, 2/2 now"),
        "shards differ by design: {err}"
    );
}

/// Off a terminal, a long command prints a log line with the count every interval.
#[test]
fn progress_off_a_terminal_is_logged() {
    let dir = tempfile::tempdir().unwrap();
    let ens = repo("examples/ensemble-stage.toml");
    let o = mudpen()
        .args([
            "ensemble",
            ens.to_str().unwrap(),
            "--samples",
            "3000",
            "--out",
            dir.path().join("e").to_str().unwrap(),
        ])
        .env("MUDPEN_PROGRESS_INTERVAL_S", "0")
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let last = err.lines().last().unwrap_or("");
    assert!(
        last.starts_with("mudpen ensemble: 3000/3000 samples (100.0 %)"),
        "{err}"
    );
    assert!(last.contains("samples/s"), "{err}");
    let o = mudpen()
        .args([
            "ensemble",
            ens.to_str().unwrap(),
            "--samples",
            "50",
            "--no-progress",
            "--out",
            dir.path().join("f").to_str().unwrap(),
        ])
        .env("MUDPEN_PROGRESS_INTERVAL_S", "0")
        .output()
        .unwrap();
    assert!(
        stderr(&o).is_empty(),
        "--no-progress is silent: {}",
        stderr(&o)
    );
}

/// One convention for every command (issue 22): `--out <DIR>` with a default, `-q/--quiet`,
/// `--threads <N>` where the work is parallel, `--no-progress` where progress is drawn, and a
/// long help that says what the command writes.
#[test]
fn every_command_follows_one_flag_convention() {
    let parallel = [
        "paper",
        "calibrate",
        "posterior",
        "plan",
        "sensitivity",
        "ensemble",
        "replan",
    ];
    let progress = ["paper", "calibrate", "posterior", "ensemble"];
    for cmd in [
        "run",
        "paper",
        "calibrate",
        "posterior",
        "plan",
        "sensitivity",
        "ensemble",
        "merge",
        "replan",
        "bore",
    ] {
        let text = stdout(&run(&[cmd, "--help"]));
        assert!(text.contains("-o, --out <DIR>"), "{cmd}: {text}");
        assert!(
            text.contains("[default: out"),
            "{cmd}: --out has no default: {text}"
        );
        assert!(text.contains("-q, --quiet"), "{cmd}: {text}");
        assert_eq!(
            text.contains("--threads <N>"),
            parallel.contains(&cmd),
            "{cmd}: {text}"
        );
        assert_eq!(
            text.contains("--no-progress"),
            progress.contains(&cmd),
            "{cmd}: {text}"
        );
        assert!(
            text.contains("DIR/"),
            "{cmd}: the long help names no output file: {text}"
        );
        assert!(
            !text.contains("<OUT>") && !text.contains("<THREADS>"),
            "{cmd}: {text}"
        );
    }
}

/// `-q` prints nothing on success, and the files are the same as without it.
#[test]
fn quiet_prints_nothing_and_writes_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let ex = repo("examples/wreck-box-22m.toml");
    let ex = ex.to_str().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let loud = run(&["plan", ex, "--no-plots", "--out", a.to_str().unwrap()]);
    let quiet = run(&["plan", ex, "--no-plots", "-q", "--out", b.to_str().unwrap()]);
    assert!(loud.status.success() && quiet.status.success());
    assert!(!stdout(&loud).is_empty());
    assert_eq!(stdout(&quiet), "");
    for f in ["schedule.csv", "path.csv", "survey.csv"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
}
