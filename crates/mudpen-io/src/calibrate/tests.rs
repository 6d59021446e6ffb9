//! Tests of the calibration.

use super::*;
use crate::config::PaperConstants;

const CONFIG: &str = r#"
start = "start.toml"
studies = ["D"]
seed = 3
[optimizer]
method = "nelder-mead"
iterations = 5
[[parameter]]
key = "k3_n_m"
min = 1000.0
max = 100000.0
scale = "log"
"#;

fn config(text: &str) -> Result<CalibrationConfig, ScenarioError> {
    CalibrationConfig::from_toml_str(text, PaperConstants::reference())
}

#[track_caller]
fn err_at(text: &str, path: &str) -> ScenarioError {
    let e = config(text).unwrap_err();
    assert_eq!(e.key_path(), path, "{e}");
    e
}

#[test]
fn the_example_config_is_valid() {
    let c = config(CONFIG).unwrap();
    assert_eq!(c.seed, 3);
    assert_eq!(c.objective, Objective::Relative);
    assert_eq!(
        c.optimizer,
        Optimizer::NelderMead {
            restarts: 1,
            iterations: 5,
            simplex_size: DEFAULT_SIMPLEX_SIZE,
            tolerance: DEFAULT_TOLERANCE
        }
    );
    assert_eq!(c.parameters[0].scale, Scale::Log);
    assert_eq!(c.start_values(), vec![27_700.0]);
}

#[test]
fn scales_map_the_unit_interval_onto_the_bounds() {
    let lin = Parameter {
        key: "n5".into(),
        min: 0.0,
        max: 2.0,
        scale: Scale::Linear,
        group: Group::Main,
    };
    assert_eq!(lin.value_at(0.25), 0.5);
    assert_eq!(lin.value_at(-1.0), 0.0);
    assert_eq!(lin.value_at(f64::NAN), 0.0);
    assert_eq!(lin.unit_of(5.0), 1.0);
    let log = Parameter {
        scale: Scale::Log,
        min: 10.0,
        max: 1000.0,
        ..lin
    };
    assert!((log.value_at(0.5) - 100.0).abs() < 1e-9);
    assert_eq!(log.value_at(1.0), 1000.0);
    for u in [0.0, 0.1, 0.5, 0.9, 1.0] {
        assert!((log.unit_of(log.value_at(u)) - u).abs() < 1e-12);
    }
}

#[test]
fn objective_terms_are_finite() {
    assert!((Objective::Relative.term(Some(1.1), 1.0) - 0.01).abs() < 1e-15);
    assert!((Objective::Log.term(Some(std::f64::consts::E), 1.0) - 1.0).abs() < 1e-12);
    assert_eq!(Objective::Log.term(Some(0.0), 1.0), RECORD_PENALTY);
    assert_eq!(Objective::Relative.term(None, 1.0), RECORD_PENALTY);
    assert_eq!(
        Objective::Relative.term(Some(f64::NAN), 1.0),
        RECORD_PENALTY
    );
    assert_eq!(Objective::Relative.term(Some(1e300), 1.0), RECORD_PENALTY);
}

#[test]
fn config_errors_name_the_key() {
    let e = err_at(
        &CONFIG.replace("studies = [\"D\"]", "studies = [\"D\", \"F\"]"),
        "studies[1]",
    );
    assert!(e.to_string().contains("withheld"), "{e}");
    err_at(&CONFIG.replace("[\"D\"]", "[\"G\"]"), "studies[0]");
    err_at(&CONFIG.replace("[\"D\"]", "[\"D\", \"D\"]"), "studies[1]");
    err_at(&CONFIG.replace("[\"D\"]", "[]"), "studies");
    err_at(&CONFIG.replace("seed = 3", "seed = -3"), "seed");
    err_at(&CONFIG.replace("seed = 3", "sed = 3"), "sed");
    err_at(
        &CONFIG.replace("seed = 3", "objective = \"squared\""),
        "objective",
    );
    err_at(
        &CONFIG.replace("\"nelder-mead\"", "\"simplex\""),
        "optimizer.method",
    );
    err_at(
        &CONFIG.replace("iterations = 5", "particles = 5"),
        "optimizer.particles",
    );
    err_at(
        &CONFIG.replace("iterations = 5", "restarts = 0"),
        "optimizer.restarts",
    );
    err_at(
        &CONFIG.replace("iterations = 5", "tolerance = 0"),
        "optimizer.tolerance",
    );
    err_at(
        &CONFIG.replace("iterations = 5", "simplex_size = 1.5"),
        "optimizer.simplex_size",
    );
    err_at(
        &CONFIG.replace("iterations = 5", "iterations = -5"),
        "optimizer.iterations",
    );
    err_at(
        &CONFIG.replace("\"nelder-mead\"", "\"particle-swarm\"\nparticles = 1"),
        "optimizer.particles",
    );
    err_at(
        &CONFIG.replace("\"k3_n_m\"", "\"k4_n_m\""),
        "parameter[0].key",
    );
    err_at(
        &CONFIG.replace("\"k3_n_m\"", "\"pipe_law\""),
        "parameter[0].key",
    );
    err_at(
        &CONFIG.replace("max = 100000.0", "max = 10.0"),
        "parameter[0].max",
    );
    err_at(
        &CONFIG.replace("max = 100000.0", "max = nan"),
        "parameter[0].max",
    );
    err_at(
        &CONFIG.replace("min = 1000.0", "min = 0.0"),
        "parameter[0].min",
    );
    err_at(
        &CONFIG.replace("scale = \"log\"", "scale = \"ln\""),
        "parameter[0].scale",
    );
    err_at(
        &CONFIG.replace("scale = \"log\"", "group = \"ab\""),
        "parameter[0].group",
    );
    err_at(
        &CONFIG.replace("scale = \"log\"", "sclae = \"log\""),
        "parameter[0].sclae",
    );
    err_at(
        &CONFIG.replace("[[parameter]]\nkey = \"k3_n_m\"\n", "[[parameter]]\n"),
        "parameter[0].key",
    );
    let e = err_at(
        &CONFIG
            .replace("key = \"k3_n_m\"\nmin = 1000.0", "key = \"n5\"\nmin = -1.0")
            .replace("scale = \"log\"", ""),
        "parameter[0].min",
    );
    assert!(e.to_string().contains("a value in [0, 4]"), "{e}");
    let twice = format!("{CONFIG}[[parameter]]\nkey = \"k3_n_m\"\nmin = 1.0\nmax = 2.0\n");
    err_at(&twice, "parameter[1].key");
    let two_abc = format!(
        "{CONFIG}[[parameter]]\nkey = \"k3_n_m\"\nmin = 1.0\nmax = 2.0\ngroup = \"abc\"\n\
         [[parameter]]\nkey = \"c2_n_rad2\"\nmin = 1.0\nmax = 2.0\ngroup = \"abc\"\n"
    );
    err_at(&two_abc, "parameter[2].group");
    let no_params = CONFIG.split("[[parameter]]").next().unwrap().to_string();
    err_at(&no_params, "parameter");
    err_at(&CONFIG.replace("start = \"start.toml\"\n", ""), "start");
}

#[test]
fn exclusions_name_a_case_and_quantity() {
    let with = |x: &str| CONFIG.replace("seed = 3", &format!("exclude = [\"{x}\"]"));
    let c = config(&with("A:baseline:p1_initial_n")).unwrap();
    assert_eq!(c.exclude[0].to_string(), "A:baseline:p1_initial_n");
    for bad in [
        "A:baseline",
        "Z:baseline:p1_max_n",
        "D:F=3001N:x_final_m",
        "D:F=3000N:p1_max_n",
    ] {
        let e = err_at(&with(bad), "exclude[0]");
        assert_eq!(e.value(), Some(format!("\"{bad}\"").as_str()));
    }
}

#[test]
fn the_group_constant_must_match_the_start_file() {
    let mut start = PaperConstants::reference();
    start.group_abc = Some(("k_ms_n".into(), 100.0));
    let text = CONFIG.replace("scale = \"log\"", "scale = \"log\"\ngroup = \"abc\"");
    let e = CalibrationConfig::from_toml_str(&text, start.clone()).unwrap_err();
    assert_eq!(e.key_path(), "parameter[0].key");
    start.group_abc = Some(("k3_n_m".into(), 9000.0));
    let c = CalibrationConfig::from_toml_str(&text, start).unwrap();
    assert_eq!(c.start_values(), vec![9000.0]);
    let pc = c.constants_at(&[5000.0]).unwrap();
    assert_eq!(pc.group_abc, Some(("k3_n_m".into(), 5000.0)));
    assert_eq!(pc.bit.k3_n_m, 27_700.0);
}

#[test]
fn values_are_clamped_to_the_bounds() {
    let c = config(CONFIG).unwrap();
    assert_eq!(c.constants_at(&[-5.0]).unwrap().bit.k3_n_m, 1000.0);
    assert_eq!(c.constants_at(&[1e9]).unwrap().bit.k3_n_m, 100_000.0);
    assert_eq!(c.constants_at(&[f64::NAN]).unwrap().bit.k3_n_m, 1000.0);
}

#[test]
fn a_failing_simulation_costs_a_finite_penalty() {
    let mut start = PaperConstants::reference();
    start.solver.max_events = 1; // every stage "chatters" at once
    let c = CalibrationConfig::from_toml_str(CONFIG, start).unwrap();
    let obj = Objectives::new(&c, &ReferenceData::published()).unwrap();
    assert_eq!(obj.targets.len(), 18);
    let cost = obj.cost(&[27_700.0]);
    assert!(cost.is_finite());
    assert_eq!(cost, 18.0 * RECORD_PENALTY);
}

#[test]
fn reference_records_must_name_cases() {
    let c = config(CONFIG).unwrap();
    let mut reference = ReferenceData::published();
    reference.records[0].case = "nope".into();
    let e = calibrate(&c, &reference, &|_, _| {}).unwrap_err();
    assert!(
        matches!(e, CalibrateError::UnknownRecord { index: 0, .. }),
        "{e}"
    );
    let mut reference = ReferenceData::published();
    reference.records.retain(|r| r.study != "D");
    let e = calibrate(&c, &reference, &|_, _| {}).unwrap_err();
    assert!(matches!(e, CalibrateError::NoRecords { .. }), "{e}");
    let mut reference = ReferenceData::published();
    reference
        .records
        .iter_mut()
        .find(|r| r.study == "D")
        .unwrap()
        .paper = Some(0.0);
    let e = calibrate(&c, &reference, &|_, _| {}).unwrap_err();
    assert!(matches!(e, CalibrateError::UnusableRecord { .. }), "{e}");
}

#[test]
fn reference_json_errors_have_paths() {
    let e = parse_reference("{\"records\": [{\"study\": \"A\"}]}").unwrap_err();
    assert_eq!(e.key_path(), "records[0]", "{e}");
    let e = parse_reference("{\"records\": [").unwrap_err();
    assert!(e.line_column().is_some(), "{e}");
    assert_eq!(
        parse_reference(crate::studies::PAPER_DATA_JSON).unwrap(),
        ReferenceData::published()
    );
}
