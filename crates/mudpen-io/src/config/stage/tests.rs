//! Tests of the scenario schema.

use super::*;
use crate::config::{format_number, line_column};
use mudpen_core::params::{PipeLaw, PlateReaction, TorqueMode};
use mudpen_core::stage::{run_stage, EventKind};

const BASELINE: &str = include_str!("../../../../../examples/paper-baseline.toml");
const LAYERED: &str = include_str!("../../../../../examples/layered-seabed.toml");
const GEOLOGY: &str = include_str!("../../../../../examples/geology-change.toml");

/// A minimal valid scenario; tests append or replace lines.
const MINIMAL: &str = "[stage]\npropulsion_n = 3000.0\n[plate]\nguiding_angle_deg = 30.0\n[seabed]\nsoil = \"paper-a\"\n";

fn preset(name: &str) -> Soil {
    Soil::preset(name).unwrap()
}

#[track_caller]
fn err(text: &str) -> ScenarioError {
    match parse_scenario(text) {
        Ok(sc) => panic!("expected an error, got {sc:?}\n--- input:\n{text}"),
        Err(e) => e,
    }
}

#[track_caller]
fn assert_path(text: &str, path: &str) -> ScenarioError {
    let e = err(text);
    assert_eq!(e.key_path(), path, "error was: {e}");
    e
}

fn with(prefix: &str, suffix: &str) -> String {
    format!("{prefix}{MINIMAL}{suffix}")
}

// --- the examples -------------------------------------------------------------------------

#[test]
fn minimal_scenario_is_the_paper_baseline() {
    let sc = parse_scenario(MINIMAL).unwrap();
    assert_eq!(sc.title, None);
    assert_eq!(sc.spec, StageSpec::paper_baseline());
}

#[test]
fn paper_baseline_example() {
    let sc = parse_scenario(BASELINE).unwrap();
    assert_eq!(sc.title.as_deref(), Some("Paper IV.A baseline"));
    // The explicit soil and the written-out V1 constants are exactly the core's baseline.
    assert_eq!(sc.spec, StageSpec::paper_baseline());
}

#[test]
fn layered_seabed_example() {
    let sc = parse_scenario(LAYERED).unwrap();
    let mut expected = StageSpec::paper_baseline();
    expected.seabed = Seabed {
        layers: vec![
            Layer {
                top_depth_m: 0.0,
                soil: preset("soft"),
            },
            Layer {
                top_depth_m: 1.04,
                soil: preset("paper-a"),
            },
        ],
        changes: vec![],
    };
    assert_eq!(sc.spec, expected);
}

#[test]
fn layered_seabed_example_crosses_its_boundary() {
    let sc = parse_scenario(LAYERED).unwrap();
    let run = run_stage(&sc.spec).unwrap();
    assert!(
        run.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::LayerCrossed { from: 0, to: 1 })),
        "no layer crossing; events: {:?}",
        run.events
            .iter()
            .map(|e| (e.t_s, e.kind))
            .collect::<Vec<_>>()
    );
}

#[test]
fn geology_change_example() {
    let sc = parse_scenario(GEOLOGY).unwrap();
    let mut expected = StageSpec::paper_baseline();
    expected.seabed = Seabed::uniform(preset("paper-a")).with_change(0.2, preset("middle"));
    assert_eq!(sc.spec, expected);
}

#[test]
fn load_scenario_reads_files_and_reports_the_path() {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join("examples");
    let sc = load_scenario(&dir.join("paper-baseline.toml")).unwrap();
    assert_eq!(sc.spec, StageSpec::paper_baseline());
    let missing = dir.join("no-such-scenario.toml");
    let e = load_scenario(&missing).unwrap_err();
    assert!(matches!(&e, ScenarioError::Read { path, .. } if *path == missing));
    assert!(e.to_string().contains("no-such-scenario.toml"), "{e}");
    assert_eq!(e.key_path(), "");
}

#[test]
fn complete_example_of_the_docs_parses() {
    let doc = include_str!("../../../../../docs/scenario.md");
    let section = doc.split("## A complete example").nth(1).unwrap();
    let block = section
        .split("```toml\n")
        .nth(1)
        .unwrap()
        .split("```")
        .next()
        .unwrap();
    let sc = parse_scenario(block).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sc.spec.seabed.layers.len(), 2);
    assert_eq!(
        sc.spec.seabed.changes[0].layers[1].soil.cohesion_pa,
        80_000.0
    );
}

// --- the optional keys --------------------------------------------------------------------

#[test]
fn user_soils_inline_soils_and_every_option() {
    let text = r#"
        title = "everything"
        [stage]
        propulsion_n = 2500
        initial_depth_m = 2.0
        [plate]
        guiding_angle_deg = 45
        area_m2 = 0.05
        [bit]
        mass_kg = 40.0
        pipe_law = "lateral"
        torque_mode = "reaction"
        rotation_viscosity_n_m_s_rad = 40.0
        n_q = 0.5
        creep_rate_rad_s = 1e-5
        plate_reaction = "mobilised"
        winkler_modulus_pa_m = 2e6
        n_ks = 1
        [soils.clay]
        cohesion_pa = 10000.0
        friction_angle_deg = 20.0
        [soils.stated]
        cohesion_pa = 0
        unit_weight_n_m3 = 18000.0
        friction_angle_deg = 0
        kp = 2
        [[seabed.layers]]
        top_depth_m = 0
        soil = "clay"
        [[seabed.layers]]
        top_depth_m = 1.5
        soil = { cohesion_pa = 5000.0, friction_angle_deg = 30.0, kp = "rankine" }
        [[seabed.geology_change]]
        time_s = 0.5
        soil = "stated"
        [[seabed.geology_change]]
        time_s = 0.7
        layers = [{ top_depth_m = 0.0, soil = "hard" }, { top_depth_m = 3.0, soil = "clay" }]
        [solver]
        rtol = 1e-6
        atol = 1e-9
        t_max_s = 5.0
        output_interval_s = "none"
        initial_step_s = 1e-5
        max_events = 100
    "#;
    let sc = parse_scenario(text).unwrap();
    let s = &sc.spec;
    assert_eq!(sc.title.as_deref(), Some("everything"));
    assert_eq!((s.propulsion_n, s.initial_depth_m), (2500.0, 2.0));
    assert_eq!(s.plate.guiding_angle_rad, 45f64.to_radians());
    assert_eq!(s.plate.area_m2, 0.05);
    assert_eq!(s.constants.mass_kg, 40.0);
    assert_eq!(s.constants.k3_n_m, BitConstants::V1.k3_n_m);
    assert_eq!(s.constants.pipe_law, PipeLaw::Lateral);
    assert_eq!(s.constants.torque_mode, TorqueMode::Reaction);
    assert_eq!(s.constants.plate_reaction, PlateReaction::Mobilised);
    let c = &s.constants;
    assert_eq!(
        (c.rotation_viscosity_n_m_s_rad, c.n_q, c.creep_rate_rad_s),
        (40.0, 0.5, 1e-5)
    );
    assert_eq!((c.winkler_modulus_pa_m, c.n_ks), (2e6, 1.0));
    let clay = Soil {
        cohesion_pa: 10_000.0,
        unit_weight_n_m3: 19_000.0,
        friction_angle_rad: 20f64.to_radians(),
        kp: PassiveCoefficient::Rankine,
    };
    assert_eq!(s.seabed.layers[0].soil, clay);
    assert_eq!(s.seabed.layers[1].top_depth_m, 1.5);
    assert_eq!(s.seabed.layers[1].soil.cohesion_pa, 5000.0);
    assert_eq!(s.seabed.changes.len(), 2);
    assert_eq!(
        s.seabed.changes[0].layers[0].soil,
        Soil {
            cohesion_pa: 0.0,
            unit_weight_n_m3: 18_000.0,
            friction_angle_rad: 0.0,
            kp: PassiveCoefficient::Value(2.0),
        }
    );
    assert_eq!(s.seabed.changes[1].layers[0].soil, preset("hard"));
    assert_eq!(s.seabed.changes[1].layers[1].soil, clay);
    assert_eq!(s.solver.output_interval_s, None);
    assert_eq!(s.solver.max_events, 100);
    assert_eq!(
        (s.solver.rtol, s.solver.atol, s.solver.t_max_s),
        (1e-6, 1e-9, 5.0)
    );
    assert_eq!(s.solver.initial_step_s, 1e-5);
}

// --- every class of bad input names its key -------------------------------------------------

#[test]
fn unknown_key_at_top_level() {
    let e = assert_path(&with("colour = \"red\"\n", ""), "colour");
    assert!(matches!(e, ScenarioError::UnknownKey { .. }));
    let msg = e.to_string();
    assert!(
        msg.starts_with("colour: unknown key (expected one of title, stage, plate"),
        "{msg}"
    );
}

#[test]
fn unknown_key_nested() {
    let e = assert_path(&with("", "[bit]\nmas_kg = 36.0\n"), "bit.mas_kg");
    assert!(
        e.to_string()
            .starts_with("bit.mas_kg: unknown key (expected one of mass_kg, pitch_inertia_kg_m2,"),
        "{e}"
    );
    assert_path(
        &MINIMAL.replace(
            "soil = \"paper-a\"",
            "soil = { cohesion_pa = 1.0, friction_angle_deg = 10, colour = 1 }",
        ),
        "seabed.soil.colour",
    );
    assert_path(
        &MINIMAL.replace(
            "soil = \"paper-a\"",
            "[[seabed.layers]]\ntop_depth_m = 0\nsoil = \"soft\"\ndepth = 3",
        ),
        "seabed.layers[0].depth",
    );
    assert_path(
        &with(
            "",
            "[soils.x]\ncohesion_pa = 1\nfriction_angle_deg = 1\nphi = 2\n",
        ),
        "soils.x.phi",
    );
    assert_path(
        &with("", "[solver]\nrelative_tolerance = 1e-3\n"),
        "solver.relative_tolerance",
    );
}

#[test]
fn missing_required_keys() {
    let e = assert_path(
        &MINIMAL.replace("propulsion_n = 3000.0\n", ""),
        "stage.propulsion_n",
    );
    assert_eq!(e.to_string(), "stage.propulsion_n: missing required key");
    assert_path(
        &MINIMAL.replace("[plate]\nguiding_angle_deg = 30.0\n", ""),
        "plate",
    );
    assert_path(
        &with("", "[soils.x]\ncohesion_pa = 1\n"),
        "soils.x.friction_angle_deg",
    );
}

#[test]
fn wrong_type() {
    let e = assert_path(
        &with("", "").replace("[plate]\n", "[plate]\narea_m2 = \"big\"\n"),
        "plate.area_m2",
    );
    assert_eq!(e.value(), Some("\"big\""));
    assert_eq!(
        e.to_string(),
        "plate.area_m2 = \"big\": invalid type: string \"big\", expected a number"
    );
    let e = assert_path(
        &with("", "[solver]\nmax_events = 2.5\n"),
        "solver.max_events",
    );
    assert_eq!(e.value(), Some("2.5"));
    assert_path(&with("title = 3\n", ""), "title");
    assert_path(
        &MINIMAL.replace("soil = \"paper-a\"", "soil = 7"),
        "seabed.soil",
    );
    assert_path(&with("", "[bit]\nmass_kg = [1, 2]\n"), "bit.mass_kg");
}

#[test]
fn nan_and_infinities() {
    let e = assert_path(&MINIMAL.replace("3000.0", "nan"), "stage.propulsion_n");
    assert_eq!(e.value(), Some("nan"));
    assert_eq!(
        e.to_string(),
        "stage.propulsion_n = nan: expected a value in [0, 1e6] N"
    );
    let e = assert_path(&MINIMAL.replace("3000.0", "inf"), "stage.propulsion_n");
    assert_eq!(e.value(), Some("inf"));
    assert_path(&with("", "[bit]\nk3_n_m = -inf\n"), "bit.k3_n_m");
    assert_path(&with("", "[solver]\nt_max_s = +inf\n"), "solver.t_max_s");
    assert_path(&with("", "[bit]\nn5 = nan\n"), "bit.n5");
    assert_path(&MINIMAL.replace("30.0", "nan"), "plate.guiding_angle_deg");
}

#[test]
fn negative_mass() {
    let e = assert_path(&with("", "[bit]\nmass_kg = -36.0\n"), "bit.mass_kg");
    assert_eq!(
        e.to_string(),
        "bit.mass_kg = -36: expected a value in [0.1, 10000] kg"
    );
}

#[test]
fn zero_area_and_negative_depth() {
    let e = assert_path(
        &MINIMAL.replace("[plate]\n", "[plate]\narea_m2 = 0.0\n"),
        "plate.area_m2",
    );
    assert_eq!(e.value(), Some("0"));
    assert_path(
        &MINIMAL.replace("[stage]\n", "[stage]\ninitial_depth_m = -0.5\n"),
        "stage.initial_depth_m",
    );
}

#[test]
fn friction_angle_of_90_degrees() {
    let e = assert_path(
        &with(
            "",
            "[soils.my-clay]\ncohesion_pa = 15000.0\nfriction_angle_deg = 90.0\n",
        ),
        "soils.my-clay.friction_angle_deg",
    );
    assert_eq!(
        e.to_string(),
        "soils.my-clay.friction_angle_deg = 90: expected an internal friction angle in [0, 90) degrees"
    );
    let layered = MINIMAL.replace(
        "soil = \"paper-a\"",
        "[[seabed.layers]]\ntop_depth_m = 0\nsoil = \"soft\"\n[[seabed.layers]]\ntop_depth_m = 2\n\
         soil = { cohesion_pa = 1.0, friction_angle_deg = 95 }",
    );
    let e = assert_path(&layered, "seabed.layers[1].soil.friction_angle_deg");
    assert_eq!(
        e.to_string(),
        "seabed.layers[1].soil.friction_angle_deg = 95: expected an internal friction angle in [0, 90) degrees"
    );
    // A soil's other ranges are checked at its definition too.
    assert_path(
        &with("", "[soils.x]\ncohesion_pa = -1\nfriction_angle_deg = 10\n"),
        "soils.x.cohesion_pa",
    );
    assert_path(
        &with(
            "",
            "[soils.x]\ncohesion_pa = 1\nfriction_angle_deg = 10\nunit_weight_n_m3 = 0\n",
        ),
        "soils.x.unit_weight_n_m3",
    );
    assert_path(
        &with(
            "",
            "[soils.x]\ncohesion_pa = 1\nfriction_angle_deg = 10\nkp = 0\n",
        ),
        "soils.x.kp",
    );
}

#[test]
fn guiding_angle_of_0_and_90_degrees() {
    for a in ["0", "0.0", "90", "90.0", "-30", "120"] {
        let e = assert_path(&MINIMAL.replace("30.0", a), "plate.guiding_angle_deg");
        assert!(matches!(e, ScenarioError::OutOfRange { .. }), "{e}");
    }
}

#[test]
fn unknown_soil_name() {
    let text = with(
        "",
        "[soils.my-clay]\ncohesion_pa = 1\nfriction_angle_deg = 10\n",
    )
    .replace("soil = \"paper-a\"", "soil = \"paper-b\"");
    let e = assert_path(&text, "seabed.soil");
    assert_eq!(e.value(), Some("paper-b"));
    assert_eq!(
        e.to_string(),
        "seabed.soil = \"paper-b\": unknown soil (known soils: paper-a, soft, middle, hard, my-clay)"
    );
    let in_change = with(
        "",
        "[[seabed.geology_change]]\ntime_s = 0.2\nsoil = \"mid\"\n",
    );
    assert_path(&in_change, "seabed.geology_change[0].soil");
    let in_change_layer = with(
        "",
        "[[seabed.geology_change]]\ntime_s = 0.2\nlayers = [{ top_depth_m = 0, soil = \"soft\" }, \
         { top_depth_m = 1, soil = \"nope\" }]\n",
    );
    assert_path(&in_change_layer, "seabed.geology_change[0].layers[1].soil");
}

#[test]
fn user_soil_may_not_shadow_a_preset() {
    let e = assert_path(
        &with(
            "",
            "[soils.soft]\ncohesion_pa = 1\nfriction_angle_deg = 10\n",
        ),
        "soils.soft",
    );
    assert!(matches!(e, ScenarioError::Conflict { .. }));
}

#[test]
fn both_soil_and_layers_or_neither() {
    let both = with("", "[[seabed.layers]]\ntop_depth_m = 0\nsoil = \"soft\"\n");
    let e = assert_path(&both, "seabed");
    assert!(e.to_string().contains("not both"), "{e}");
    let neither = MINIMAL.replace("soil = \"paper-a\"\n", "");
    let e = assert_path(&neither, "seabed");
    assert!(e.to_string().contains("no soil given"), "{e}");
    let change_both = with(
        "",
        "[[seabed.geology_change]]\ntime_s = 0.2\nsoil = \"soft\"\nlayers = [{ top_depth_m = 0, soil = \"hard\" }]\n",
    );
    assert_path(&change_both, "seabed.geology_change[0]");
    assert_path(
        &with("", "[[seabed.geology_change]]\ntime_s = 0.2\n"),
        "seabed.geology_change[0]",
    );
    assert_path(
        &MINIMAL.replace("soil = \"paper-a\"", "layers = []"),
        "seabed.layers",
    );
    assert_path(
        &MINIMAL.replace("[seabed]\nsoil = \"paper-a\"\n", ""),
        "seabed",
    );
}

fn two_layers(top0: &str, top1: &str) -> String {
    MINIMAL.replace(
        "soil = \"paper-a\"",
        &format!(
            "[[seabed.layers]]\ntop_depth_m = {top0}\nsoil = \"soft\"\n\
             [[seabed.layers]]\ntop_depth_m = {top1}\nsoil = \"hard\""
        ),
    )
}

#[test]
fn non_increasing_layers() {
    assert!(parse_scenario(&two_layers("0", "1.04")).is_ok());
    let e = assert_path(&two_layers("0", "0"), "seabed.layers[1].top_depth_m");
    assert_eq!(e.value(), Some("0"));
    assert_path(&two_layers("0", "-1"), "seabed.layers[1].top_depth_m");
    assert_path(&two_layers("0", "nan"), "seabed.layers[1].top_depth_m");
}

#[test]
fn first_layer_not_at_the_seabed() {
    let e = assert_path(&two_layers("0.5", "1.0"), "seabed.layers[0].top_depth_m");
    assert_eq!(
        e.to_string(),
        "seabed.layers[0].top_depth_m = 0.5: expected 0 m for the first layer (the seabed)"
    );
}

#[test]
fn geology_change_times_not_increasing() {
    let changes = |t0: &str, t1: &str| {
        with(
            "",
            &format!(
                "[[seabed.geology_change]]\ntime_s = {t0}\nsoil = \"middle\"\n\
                 [[seabed.geology_change]]\ntime_s = {t1}\nsoil = \"hard\"\n"
            ),
        )
    };
    assert!(parse_scenario(&changes("0.2", "0.5")).is_ok());
    assert_path(&changes("0.5", "0.2"), "seabed.geology_change[1].time_s");
    assert_path(&changes("0.2", "0.2"), "seabed.geology_change[1].time_s");
    assert_path(&changes("0", "0.2"), "seabed.geology_change[0].time_s");
}

#[test]
fn rtol_of_one_or_more() {
    for v in ["1.0", "1", "2.5", "0", "-1e-3", "0.2", "1e-15"] {
        let e = assert_path(&with("", &format!("[solver]\nrtol = {v}\n")), "solver.rtol");
        assert!(
            e.to_string().contains("expected a value in [1e-14, 0.1]"),
            "{e}"
        );
    }
}

#[test]
fn other_solver_ranges() {
    let e = assert_path(&with("", "[solver]\nmax_events = 0\n"), "solver.max_events");
    assert_eq!(
        e.to_string(),
        "solver.max_events = 0: expected an event budget >= 1"
    );
    assert_path(
        &with("", "[solver]\nmax_events = -5\n"),
        "solver.max_events",
    );
    assert_path(
        &with("", "[solver]\noutput_interval_s = 0\n"),
        "solver.output_interval_s",
    );
    let e = assert_path(
        &with("", "[solver]\noutput_interval_s = false\n"),
        "solver.output_interval_s",
    );
    assert!(e.to_string().contains("\"none\""), "{e}");
    let e = assert_path(
        &with("", "[solver]\noutput_interval_s = \"off\"\n"),
        "solver.output_interval_s",
    );
    assert_eq!(e.value(), Some("\"off\""));
    assert_path(
        &with("", "[solver]\ninitial_step_s = 0\n"),
        "solver.initial_step_s",
    );
}

#[test]
fn bad_pipe_law_string() {
    let e = assert_path(&with("", "[bit]\npipe_law = \"bent\"\n"), "bit.pipe_law");
    assert_eq!(
        e.to_string(),
        "bit.pipe_law = \"bent\": expected one of \"path\", \"lateral\""
    );
    assert_path(
        &with("", "[bit]\ntorque_mode = \"Capacity\"\n"),
        "bit.torque_mode",
    );
}

#[test]
fn bad_kp_string() {
    let e = assert_path(
        &with(
            "",
            "[soils.x]\ncohesion_pa = 1\nfriction_angle_deg = 10\nkp = \"Rankin\"\n",
        ),
        "soils.x.kp",
    );
    assert_eq!(e.value(), Some("\"Rankin\""));
    assert!(e.to_string().contains("or the string \"rankine\""), "{e}");
}

#[test]
fn toml_syntax_error_has_line_and_column() {
    let e = err("[stage]\npropulsion_n = \n");
    assert_eq!(e.key_path(), "");
    assert_eq!(e.line_column(), Some((2, 16)));
    assert!(
        e.to_string()
            .starts_with("TOML syntax error at line 2, column 16: "),
        "{e}"
    );
    let dup = err("[stage]\npropulsion_n = 1\npropulsion_n = 2\n");
    assert_eq!(dup.line_column().map(|(l, _)| l), Some(3), "{dup}");
}

#[test]
fn number_formatting() {
    assert_eq!(format_number(95.0), "95");
    assert_eq!(format_number(0.025), "0.025");
    assert_eq!(format_number(-36.0), "-36");
    assert_eq!(format_number(1e-8), "1e-8");
    assert_eq!(format_number(f64::NEG_INFINITY), "-inf");
    assert_eq!(format_number(0.0), "0");
}

#[test]
fn line_column_never_panics() {
    assert_eq!(line_column("", 10), (1, 1));
    assert_eq!(line_column("ab\ncdé\nx", 7), (2, 4));
    assert_eq!(line_column("ab\ncdé\nx", 8), (3, 1));
    assert_eq!(line_column("ab\ncdé\nx", 6), (2, 4)); // inside 'é'
    assert_eq!(line_column("é", 1), (1, 2));
}

// --- [constants]: an included constants file ----------------------------------------------

/// A scenario that includes `file` (and `group`, if given) and writes `extra` after MINIMAL.
fn including(file: &str, group: Option<&str>, extra: &str) -> String {
    let group = group.map_or(String::new(), |g| format!("group = \"{g}\"\n"));
    format!("[constants]\nfile = \"{file}\"\n{group}{MINIMAL}{extra}")
}

const FITTED: &str = "initial_depth_m = 1.2\n[bit]\nmass_kg = 20.0\nk3_n_m = 30000.0\n\
                      plate_reaction = \"mobilised\"\nwinkler_modulus_pa_m = 1e6\n\
                      [group_abc]\nk3_n_m = 9000.0\n";

/// A temporary directory holding `data/fitted.toml` and an empty `scenarios/`.
fn constants_dir(content: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("data")).unwrap();
    std::fs::create_dir(dir.path().join("scenarios")).unwrap();
    std::fs::write(dir.path().join("data/fitted.toml"), content).unwrap();
    dir
}

#[test]
fn included_constants_are_defaults_and_the_scenario_overrides_them() {
    let dir = constants_dir(FITTED);
    let scenario = dir.path().join("scenarios/s.toml");
    std::fs::write(
        &scenario,
        including("../data/fitted.toml", None, "[bit]\nmass_kg = 25.0\n"),
    )
    .unwrap();
    let sc = load_scenario(&scenario).unwrap();
    let c = sc.spec.constants;
    assert_eq!(c.mass_kg, 25.0, "the scenario's own key wins");
    assert_eq!(c.k3_n_m, 30_000.0, "group main ignores [group_abc]");
    assert_eq!(c.plate_reaction, PlateReaction::Mobilised);
    assert_eq!(c.winkler_modulus_pa_m, 1e6);
    assert_eq!(
        c.c2_n_rad2,
        BitConstants::V1.c2_n_rad2,
        "absent in both: V1"
    );
    assert_eq!(sc.spec.initial_depth_m, 1.2, "the file's H0");

    // The same through parse_scenario_in, and [stage] overriding H0.
    let text = including("data/fitted.toml", Some("main"), "")
        .replace("[stage]\n", "[stage]\ninitial_depth_m = 0.8\n");
    let sc = parse_scenario_in(&text, Some(dir.path())).unwrap();
    assert_eq!(sc.spec.initial_depth_m, 0.8);
    assert_eq!(sc.spec.constants.mass_kg, 20.0);
}

#[test]
fn group_abc_applies_the_declared_group_constant() {
    let dir = constants_dir(FITTED);
    let sc = parse_scenario_in(
        &including("data/fitted.toml", Some("abc"), ""),
        Some(dir.path()),
    )
    .unwrap();
    assert_eq!(sc.spec.constants.k3_n_m, 9000.0);
    assert_eq!(sc.spec.constants.mass_kg, 20.0);
    // A scenario key still overrides the group constant.
    let text = including("data/fitted.toml", Some("abc"), "[bit]\nk3_n_m = 1.0\n");
    let sc = parse_scenario_in(&text, Some(dir.path())).unwrap();
    assert_eq!(sc.spec.constants.k3_n_m, 1.0);
    // A file without a group constant: "abc" is its main set.
    let dir = constants_dir("[bit]\nk3_n_m = 5.0\n");
    let sc = parse_scenario_in(
        &including("data/fitted.toml", Some("abc"), ""),
        Some(dir.path()),
    )
    .unwrap();
    assert_eq!(sc.spec.constants.k3_n_m, 5.0);
}

#[test]
fn the_shipped_constants_file_can_be_included() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let text = including("data/calibrated.toml", None, "");
    let sc = parse_scenario_in(&text, Some(root)).unwrap();
    let pc = PaperConstants::from_toml_str(
        &std::fs::read_to_string(root.join("data/calibrated.toml")).unwrap(),
    )
    .unwrap();
    assert_eq!(sc.spec.constants, pc.bit);
    assert_eq!(sc.spec.initial_depth_m, pc.initial_depth_m);
}

#[test]
fn a_pure_parse_cannot_include_a_file() {
    let e = assert_path(&including("data/fitted.toml", None, ""), "constants.file");
    assert!(matches!(e, ScenarioError::Conflict { .. }), "{e}");
    assert!(e.to_string().contains("file path"), "{e}");
    let t: ScenarioToml = from_toml_str(&including("x.toml", None, "")).unwrap();
    assert_eq!(t.to_scenario().unwrap_err().key_path(), "constants.file");
    // Given constants without a [constants] table is a caller's mistake, also reported.
    let t: ScenarioToml = from_toml_str(MINIMAL).unwrap();
    let pc = PaperConstants::reference();
    assert_eq!(
        t.to_scenario_with(Some(&pc)).unwrap_err().key_path(),
        "constants"
    );
}

#[test]
fn an_unreadable_constants_file_is_an_error_at_constants_file() {
    let dir = constants_dir(FITTED);
    let e =
        parse_scenario_in(&including("data/missing.toml", None, ""), Some(dir.path())).unwrap_err();
    assert_eq!(e.key_path(), "constants.file");
    assert_eq!(e.value(), Some("data/missing.toml"));
    assert!(
        matches!(e.nested(), Some(ScenarioError::Read { .. })),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.starts_with("constants.file = \"data/missing.toml\": cannot read "),
        "{msg}"
    );
    let scenario = dir.path().join("scenarios/s.toml");
    std::fs::write(&scenario, including("fitted.toml", None, "")).unwrap();
    let e = load_scenario(&scenario).unwrap_err();
    assert_eq!(
        e.key_path(),
        "constants.file",
        "resolved beside the scenario: {e}"
    );
}

#[test]
fn an_invalid_constants_file_nests_its_key_path() {
    let dir = constants_dir("[bit]\nmass_kg = -1\n");
    let e =
        parse_scenario_in(&including("data/fitted.toml", None, ""), Some(dir.path())).unwrap_err();
    assert_eq!(e.key_path(), "constants.file");
    assert_eq!(e.nested().map(ScenarioError::key_path), Some("bit.mass_kg"));
    assert_eq!(
        e.to_string(),
        "constants.file = \"data/fitted.toml\": bit.mass_kg = -1: expected a value in [0.1, 10000] kg"
    );
    for (content, nested) in [
        ("[bit]\nmas_kg = 1\n", "bit.mas_kg"),
        ("initial_depth_m = -2\n", "initial_depth_m"),
        ("[group_abc]\nk3_n_m = -5\n", "group_abc.k3_n_m"),
        ("[bit\n", ""),
    ] {
        let dir = constants_dir(content);
        let e = parse_scenario_in(&including("data/fitted.toml", None, ""), Some(dir.path()))
            .unwrap_err();
        assert_eq!(e.key_path(), "constants.file", "{e}");
        assert_eq!(e.nested().map(ScenarioError::key_path), Some(nested), "{e}");
    }
}

#[test]
fn constants_table_errors() {
    let dir = constants_dir(FITTED);
    let parse = |text: &str| parse_scenario_in(text, Some(dir.path())).unwrap_err();
    let e = parse(&including("data/fitted.toml", Some("ABC"), ""));
    assert_eq!(e.key_path(), "constants.group");
    assert_eq!(
        e.to_string(),
        "constants.group = \"ABC\": expected one of \"main\", \"abc\""
    );
    let e = parse(&format!("[constants]\n{MINIMAL}"));
    assert_eq!(e.key_path(), "constants.file");
    assert!(matches!(e, ScenarioError::MissingKey { .. }), "{e}");
    let e = parse(&format!("[constants]\nfile = \"x\"\nfiles = 1\n{MINIMAL}"));
    assert_eq!(e.key_path(), "constants.files");
    let e = parse(&format!("[constants]\nfile = 3\n{MINIMAL}"));
    assert_eq!(e.key_path(), "constants.file");
    // The overriding [bit] is checked against the included defaults, at its own key.
    let e = parse(&including("data/fitted.toml", None, "[bit]\nk3_n_m = -1\n"));
    assert_eq!(e.key_path(), "bit.k3_n_m");
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    /// Tokens that stress the parser and the validation: literals TOML treats specially,
    /// structure characters, extreme numbers, and keys of the schema.
    const TOKENS: &[&str] = &[
        "nan",
        "-inf",
        "inf",
        "1e308",
        "-0",
        "0",
        "-1",
        "\"",
        "'",
        "[",
        "]",
        "[[",
        "]]",
        "{",
        "}",
        "=",
        ",",
        ".",
        "\n",
        "#",
        "\\",
        "\"\"\"",
        "soil",
        "layers",
        "kp",
        "\"rankine\"",
        "\"none\"",
        "true",
        "9223372036854775807",
        "-9223372036854775808",
        "1979-05-27",
        "é",
        "\u{0}",
    ];

    fn mutate(base: &str, edits: &[(usize, u8, usize)]) -> String {
        let mut chars: Vec<char> = base.chars().collect();
        for &(pos, op, tok) in edits {
            let at = if chars.is_empty() {
                0
            } else {
                pos % (chars.len() + 1)
            };
            let token: Vec<char> = TOKENS[tok % TOKENS.len()].chars().collect();
            match op % 3 {
                0 => {
                    chars.splice(at..at, token);
                }
                1 => {
                    let end = (at + 1 + tok % 8).min(chars.len());
                    if at < end {
                        chars.drain(at..end);
                    }
                }
                _ => {
                    let end = (at + token.len()).min(chars.len());
                    chars.splice(at..end, token);
                }
            }
        }
        chars.into_iter().collect()
    }

    proptest! {
        #[test]
        fn never_panics_on_arbitrary_text(text in any::<String>()) {
            let _ = parse_scenario(&text);
        }

        #[test]
        fn never_panics_on_toml_like_text(text in "[a-z_\\[\\]=\" .0-9\n{},-]{0,200}") {
            let _ = parse_scenario(&text);
        }

        #[test]
        fn never_panics_on_mutated_examples(
            which in 0usize..3,
            edits in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<usize>()), 1..6),
        ) {
            let base = [BASELINE, LAYERED, GEOLOGY][which];
            let text = mutate(base, &edits);
            if let Err(e) = parse_scenario(&text) {
                // Every content error names a key; only read/syntax errors may not.
                let keyless = matches!(e, ScenarioError::Syntax { .. } | ScenarioError::Read { .. });
                prop_assert!(keyless || !e.key_path().is_empty(),
                    "error without a key path: {e}");
                let _ = e.to_string();
            }
        }
    }
}

/// `docs/scenario.md`'s `[bit]` table is the one generated from the constants' single
/// declaration. `MUDPEN_BLESS_DOCS=1 cargo test --lib bit_docs_table` rewrites it.
#[test]
fn bit_docs_table_is_generated_from_the_table() {
    const BEGIN: &str =
        "<!-- bit-constants:begin (generated by mudpen_core::params::bit_constants_markdown) -->\n";
    const END: &str = "<!-- bit-constants:end -->";
    let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .join("docs/scenario.md");
    let doc = std::fs::read_to_string(&path).unwrap();
    let a = doc.find(BEGIN).expect("begin marker") + BEGIN.len();
    let b = doc.find(END).expect("end marker");
    let table = mudpen_core::params::bit_constants_markdown();
    if std::env::var_os("MUDPEN_BLESS_DOCS").is_some() {
        let blessed = format!("{}{table}{}", &doc[..a], &doc[b..]);
        std::fs::write(&path, blessed).unwrap();
        return;
    }
    assert_eq!(&doc[a..b], table, "regenerate with MUDPEN_BLESS_DOCS=1");
    for key in mudpen_core::params::NUMERIC_KEYS {
        assert!(table.contains(&format!("| `{key}` |")), "{key}");
    }
}
