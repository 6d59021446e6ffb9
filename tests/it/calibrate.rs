//! `mudpen calibrate` end to end: config errors, determinism across thread counts, recovery of
//! known constants from synthetic records, and the output files.
//!
//! Budgets are tiny and the start constants use the reference closure (about 60 steps a
//! stage), so that these tests stay fast in debug builds.

use std::path::{Path, PathBuf};

use mudpen_io::calibrate::{
    calibrate, calibrate_command, load_config, CalibrateOptions, CalibrationConfig,
};
use mudpen_io::config::{load_scenario, ScenarioError};
use mudpen_io::studies::{paper_cases, records, summarise_cases, PaperConstants, ReferenceData};

/// A temporary directory with `start.toml` (the reference constants) and `calibration.toml`.
struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new(config: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("start.toml"),
            PaperConstants::reference().to_toml(),
        )
        .unwrap();
        std::fs::write(dir.path().join("calibration.toml"), config).unwrap();
        Self { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn write(&self, name: &str, text: &str) {
        std::fs::write(self.path(name), text).unwrap();
    }

    fn config(&self) -> PathBuf {
        self.path("calibration.toml")
    }

    #[track_caller]
    fn load_err(&self) -> ScenarioError {
        load_config(&self.config(), None).unwrap_err()
    }
}

const SWARM: &str = r#"
start = "start.toml"
studies = ["D", "E"]
exclude = ["E:hard:theta_final_deg"]
seed = 7
[optimizer]
method = "particle-swarm"
restarts = 2
particles = 4
iterations = 2
polish_iterations = 3
[[parameter]]
key = "k3_n_m"
min = 10000.0
max = 60000.0
scale = "log"
[[parameter]]
key = "c2_n_rad2"
min = 10000.0
max = 200000.0
scale = "log"
"#;

fn quiet(threads: usize) -> CalibrateOptions {
    CalibrateOptions {
        seed: None,
        threads: Some(threads),
        progress: false,
    }
}

mod config_errors {
    use super::*;

    #[test]
    fn an_unknown_key_is_named() {
        let fx = Fixture::new(&SWARM.replace("seed = 7", "sede = 7"));
        assert_eq!(fx.load_err().key_path(), "sede");
    }

    #[test]
    fn an_invalid_start_file_nests_its_key_path() {
        let fx = Fixture::new(SWARM);
        fx.write("start.toml", "[bit]\nmass_kg = -1\n");
        let e = fx.load_err();
        assert_eq!(e.key_path(), "start");
        assert_eq!(e.nested().map(ScenarioError::key_path), Some("bit.mass_kg"));
        assert_eq!(
            e.to_string(),
            "start = \"start.toml\": bit.mass_kg = -1: expected a value in [0.1, 10000] kg"
        );
    }

    #[test]
    fn a_missing_start_file_is_named() {
        let fx = Fixture::new(&SWARM.replace("start.toml", "nope.toml"));
        let e = fx.load_err();
        assert_eq!(e.key_path(), "start");
        assert!(
            matches!(e.nested(), Some(ScenarioError::Read { .. })),
            "{e}"
        );
    }

    #[test]
    fn a_bad_reference_file_is_named() {
        let fx = Fixture::new(&format!("reference = \"ref.json\"\n{SWARM}"));
        fx.write(
            "ref.json",
            "{\"records\": [{\"study\": \"D\", \"case\": 3}]}",
        );
        let e = fx.load_err();
        assert_eq!(e.key_path(), "reference");
        assert_eq!(
            e.nested().map(ScenarioError::key_path),
            Some("records[0].case")
        );
        fx.write("ref.json", "{");
        let e = fx.load_err();
        assert!(
            matches!(e.nested(), Some(ScenarioError::Syntax { .. })),
            "{e}"
        );
    }

    #[test]
    fn a_parameter_bound_outside_the_constants_range_is_named() {
        let fx = Fixture::new(&SWARM.replace(
            "key = \"c2_n_rad2\"\nmin = 10000.0",
            "key = \"c2_n_rad2\"\nmin = -10000.0",
        ));
        // Log scale needs min > 0: reported before the constant's own range.
        assert_eq!(fx.load_err().key_path(), "parameter[1].min");
    }

    #[test]
    fn the_command_names_the_config_file() {
        let fx = Fixture::new(&SWARM.replace("[\"D\", \"E\"]", "[\"F\"]"));
        let out = fx.path("out");
        let e = calibrate_command(&fx.config(), &out, &quiet(1)).unwrap_err();
        let chain = format!("{e:#}");
        assert!(chain.contains("calibration.toml"), "{chain}");
        assert!(chain.contains("studies[0] = \"F\""), "{chain}");
        assert!(!out.exists(), "nothing is written on a config error");
    }
}

#[test]
fn same_seed_gives_identical_files_at_one_and_two_threads() {
    let fx = Fixture::new(SWARM);
    let one = fx.path("one");
    let two = fx.path("two");
    let a = calibrate_command(&fx.config(), &one, &quiet(1)).unwrap();
    let b = calibrate_command(&fx.config(), &two, &quiet(2)).unwrap();
    assert_eq!(a, b);
    for file in ["calibrated.toml", "residuals.csv"] {
        let x = std::fs::read_to_string(one.join(file)).unwrap();
        let y = std::fs::read_to_string(two.join(file)).unwrap();
        assert_eq!(x, y, "{file} differs between 1 and 2 threads");
    }
    // The evaluation count is part of the determinism: two swarms of 4 particles, each with
    // 2 iterations of 4, and the polish's simplex (3 points) plus its iterations.
    assert!(a.evaluations >= 2 * (4 + 8) + 3, "{}", a.evaluations);
    assert_eq!(a.iterations, 2 * 2 + 3);
    assert_eq!(a.run_costs.len(), 2);
    assert_ne!(
        a.run_costs[0], a.run_costs[1],
        "the swarms draw different numbers"
    );
    assert!(a.cost <= a.run_costs[0].min(a.run_costs[1]));
    // Another seed explores other points.
    let c = calibrate_command(
        &fx.config(),
        &fx.path("three"),
        &CalibrateOptions {
            seed: Some(8),
            ..quiet(2)
        },
    )
    .unwrap();
    assert_eq!(c.seed, 8);
    assert_ne!(c.constants, a.constants);
}

#[test]
fn output_files_are_complete_and_includable() {
    let fx = Fixture::new(SWARM);
    let out = fx.path("out");
    let o = calibrate_command(&fx.config(), &out, &quiet(2)).unwrap();

    // calibrated.toml reads back as the calibrated set, and a scenario can include it.
    let text = std::fs::read_to_string(out.join("calibrated.toml")).unwrap();
    assert!(text.starts_with("# Calibrated constants"), "{text}");
    assert!(text.contains("# seed: 7, method: particle-swarm, objective: relative"));
    assert_eq!(PaperConstants::from_toml_str(&text).unwrap(), o.constants);
    fx.write(
        "scenario.toml",
        "[constants]\nfile = \"out/calibrated.toml\"\n[stage]\npropulsion_n = 3000\n\
         [plate]\nguiding_angle_deg = 30\n[seabed]\nsoil = \"paper-a\"\n",
    );
    let sc = load_scenario(&fx.path("scenario.toml")).unwrap();
    assert_eq!(sc.spec.constants, o.constants.bit);

    // residuals.csv: every record of every case A-F; the fitted ones flagged.
    let mut rd = csv::Reader::from_path(out.join("residuals.csv")).unwrap();
    assert_eq!(
        rd.headers().unwrap(),
        vec![
            "study",
            "case",
            "quantity",
            "unit",
            "paper",
            "model",
            "rel_error",
            "fitted"
        ]
    );
    let rows: Vec<csv::StringRecord> = rd.records().map(Result::unwrap).collect();
    let cases = paper_cases(&o.constants).unwrap();
    let total: usize = cases.iter().map(|c| c.quantities.len()).sum();
    assert_eq!(rows.len(), total);
    let published = ReferenceData::published();
    let expected_fitted: Vec<String> = published
        .records
        .iter()
        .filter(|r| (r.study == "D" || r.study == "E") && r.paper.is_some())
        .filter(|r| !(r.case == "hard" && r.quantity == "theta_final_deg"))
        .map(|r| format!("{}:{}:{}", r.study, r.case, r.quantity))
        .collect();
    let fitted: Vec<String> = rows
        .iter()
        .filter(|r| &r[7] == "true")
        .map(|r| format!("{}:{}:{}", &r[0], &r[1], &r[2]))
        .collect();
    assert_eq!(fitted, expected_fitted);
    assert_eq!(fitted.len(), 18 + 8);
    for r in rows.iter().filter(|r| &r[7] == "true") {
        let paper: f64 = r[4].parse().unwrap();
        let model: f64 = r[5].parse().unwrap();
        let rel: f64 = r[6].parse().unwrap();
        assert!(((model - paper) / paper - rel).abs() < 1e-12);
    }
    // F is predicted: model values, no paper values, never fitted.
    let f_rows: Vec<_> = rows.iter().filter(|r| &r[0] == "F").collect();
    assert_eq!(f_rows.len(), 25);
    assert!(f_rows
        .iter()
        .all(|r| r[4].is_empty() && !r[5].is_empty() && &r[7] == "false"));

    // calibration.json echoes the config and carries the run's numbers.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("calibration.json")).unwrap())
            .unwrap();
    assert_eq!(json["seed"], 7);
    assert_eq!(json["config"]["studies"], serde_json::json!(["D", "E"]));
    assert_eq!(json["evaluations"], o.evaluations);
    assert!(json["elapsed_s"].as_f64().unwrap() >= 0.0);
    assert_eq!(json["parameters"][0]["key"], "k3_n_m");
    assert_eq!(json["parameters"][0]["value"], o.constants.bit.k3_n_m);
    assert_eq!(json["fitted_records"], 26);
    let rms = json["rms_rel_error"].as_f64().unwrap();
    assert!((rms - o.rms_rel_error).abs() < 1e-15);
    assert!(json["worst"]["rel_error"].as_f64().unwrap().abs() >= rms);
}

/// Synthetic records of study D from known constants: the fit of two constants from a shifted
/// start must recover them.
#[test]
fn nelder_mead_recovers_known_constants_from_synthetic_records() {
    let mut truth = PaperConstants::reference();
    truth.bit.k3_n_m = 21_000.0;
    truth.bit.c2_n_rad2 = 80_000.0;
    let cases: Vec<_> = paper_cases(&truth)
        .unwrap()
        .into_iter()
        .filter(|c| c.study == "D")
        .collect();
    let summaries = summarise_cases(&cases).unwrap();
    let pairs: Vec<_> = cases.iter().zip(&summaries).collect();
    let empty = ReferenceData {
        source: String::new(),
        records: vec![],
    };
    let mut synthetic = records(&pairs, &empty);
    for r in &mut synthetic {
        r.paper = r.model.take();
    }
    let reference = ReferenceData {
        source: "synthetic: the reference closure with k3 = 21000, c2 = 80000".into(),
        records: synthetic,
    };

    let config = r#"
start = "start.toml"
studies = ["D"]
[optimizer]
method = "nelder-mead"
iterations = 120
simplex_size = 0.1
tolerance = 1e-14
[[parameter]]
key = "k3_n_m"
min = 5000.0
max = 80000.0
scale = "log"
[[parameter]]
key = "c2_n_rad2"
min = 1000.0
max = 1000000.0
scale = "log"
"#;
    // The start (V1: k3 = 27 700, c2 = 50 000) is shifted from the truth by +32 % and −38 %.
    let cfg = CalibrationConfig::from_toml_str(config, PaperConstants::reference()).unwrap();
    let calls = std::sync::atomic::AtomicU64::new(0);
    let o = calibrate(&cfg, &reference, &|i, cost| {
        assert!(cost.is_finite());
        calls.store(i, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(calls.into_inner(), o.iterations);
    assert_eq!(o.run_costs.len(), 1);
    let k3 = o.constants.bit.k3_n_m;
    let c2 = o.constants.bit.c2_n_rad2;
    assert!((k3 / 21_000.0 - 1.0).abs() < 0.01, "k3 = {k3}, {o:#?}");
    assert!((c2 / 80_000.0 - 1.0).abs() < 0.01, "c2 = {c2}");
    assert!(o.rms_rel_error < 1e-3, "rms {}", o.rms_rel_error);
    // Every fitted record is in the residuals, and only D's.
    let fitted: Vec<_> = o.fitted_records().collect();
    assert_eq!(fitted.len(), 3 * 6);
    assert!(fitted.iter().all(|r| r.study == "D"));
    assert!(!o.parameters.iter().any(|p| p.at_bound));
}

#[test]
fn the_shipped_calibration_config_is_valid() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let loaded = load_config(&root.join("data/calibration.toml"), None).unwrap();
    let c = &loaded.config;
    assert!(!c.studies.iter().any(|s| s == "F"));
    assert_eq!(loaded.reference, ReferenceData::published());
    assert!(
        c.parameters
            .iter()
            .filter(|p| p.group == mudpen_io::calibrate::Group::Abc)
            .count()
            <= 1
    );
    // Fixed by docs/model.md §13: I_y = 3 kg·m², L = 0.4 m, h = 0.01 m; the §13 closure options.
    assert_eq!(c.start.bit.pitch_inertia_kg_m2, 3.0);
    assert_eq!(c.start.bit.plate_length_m, 0.4);
    assert_eq!(c.start.bit.blade_thickness_m, 0.01);
    assert_eq!(
        c.start.bit.plate_reaction,
        mudpen_core::params::PlateReaction::Mobilised
    );
    assert_eq!(c.start.bit.pipe_law, mudpen_core::params::PipeLaw::Path);
    for fixed in ["pitch_inertia_kg_m2", "plate_length_m", "blade_thickness_m"] {
        assert!(
            !c.parameters.iter().any(|p| p.key == fixed),
            "{fixed} is fixed"
        );
    }
}
