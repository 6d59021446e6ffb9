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
    let lib = mudpen::core::stage::run_stage(&mudpen::core::stage::StageSpec::paper_baseline())
        .unwrap()
        .summary;
    assert_eq!(s["theta_final_deg"].as_f64().unwrap(), lib.theta_final_deg);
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
