//! `mudpen sensitivity` end to end: the files, analytic elasticities, determinism, the flags
//! on engineered event-sequence changes, and rejected input.

use std::path::{Path, PathBuf};

use mudpen_core::forces::SoilForces;
use mudpen_core::sensitivity::{sensitivities, Flag, Outcome, SensitivityTable};
use mudpen_core::stage::StageSpec;
use mudpen_io::config::parse_scenario;
use mudpen_io::sensitivity::{sensitivity_command, SensitivityOptions};

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn analysis(outcomes: &[Outcome]) -> mudpen_core::sensitivity::SensitivityOptions {
    mudpen_core::sensitivity::SensitivityOptions {
        outcomes: outcomes.to_vec(),
        ..Default::default()
    }
}

fn value(t: &SensitivityTable, key: &str, o: Outcome) -> f64 {
    let e = t
        .entry(key, o)
        .unwrap_or_else(|| panic!("no entry {key} / {}", o.key()));
    assert!(e.is_sound(), "{key} / {}: {:?}", o.key(), e.flags);
    e.value.unwrap()
}

/// A scenario with the baseline's inputs except `propulsion_n`.
fn scenario_with_propulsion(f: f64) -> String {
    format!(
        "title = \"threshold\"\n[stage]\npropulsion_n = {f:?}\ninitial_depth_m = 1.0\n\
         [plate]\nguiding_angle_deg = 30.0\narea_m2 = 0.025\n[seabed]\nsoil = \"paper-a\"\n"
    )
}

#[test]
fn baseline_writes_csv_json_and_tornado() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sens");
    let report = sensitivity_command(
        &repo("examples/paper-baseline.toml"),
        &out,
        &SensitivityOptions::default(),
    )
    .unwrap();
    let t = &report.table;
    // 4 stage inputs + 4 soil properties + 12 nonzero V1 constants, 6 outcomes.
    assert_eq!(t.parameters.len(), 20);
    assert_eq!(t.entries.len(), 120);
    assert_eq!(t.stages_run, 81);

    let csv = std::fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "parameter,outcome,value,estimate_error,flag"
    );
    assert_eq!(lines.clone().count(), 120);
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), 5, "{line}");
        assert_eq!(cells[4], "ok", "{line}");
        let v: f64 = cells[2].parse().unwrap();
        let err: f64 = cells[3].parse().unwrap();
        assert!(v.is_finite() && err.is_finite() && err >= 0.0, "{line}");
        // The step study of the core module: below 1e-7 on the baseline.
        assert!(err < 1e-7, "{line}");
    }
    assert!(!csv.contains("NaN") && !csv.contains("inf"));

    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("sensitivity.json")).unwrap()).unwrap();
    assert_eq!(json["method"]["log_step"], 1e-4);
    assert_eq!(json["method"]["stages_run"], 81);
    assert_eq!(json["entries"].as_array().unwrap().len(), 120);
    assert_eq!(json["parameters"].as_array().unwrap().len(), 20);
    let skipped = json["skipped"].as_array().unwrap();
    assert!(skipped
        .iter()
        .any(|s| s["key"] == "bit.k1_n_m3" && s["reason"] == "zero_value"));
    assert!(skipped.iter().all(|s| s["value_si"] == 0.0));
    assert_eq!(
        json["base_events"],
        "translation_start@0 rotation_start@0 translation_stop rotation_stop; equilibrium"
    );
    assert!((json["base"]["theta_final_deg"].as_f64().unwrap() - 11.1434).abs() < 1e-3);

    let svg = std::fs::read_to_string(out.join("tornado.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(!svg.contains("NaN") && !svg.to_lowercase().contains("inf"));
    for text in [
        "S = ∂ln y / ∂ln p",
        "theta_final_deg",
        "t_rotation_stop_s",
        "propulsion_n",
        "layers[0].cohesion_pa",
        "Paper IV.A baseline",
    ] {
        assert!(svg.contains(text), "tornado.svg lacks {text}");
    }
    assert!(svg.matches("<rect").count() >= 120, "bars missing");

    assert_eq!(report.files.len(), 3);
    let text = report.to_string();
    assert!(text.contains("0 of 120 entries flagged"), "{text}");
    assert!(text.contains("bit.k1_n_m3"), "{text}");
}

#[test]
fn analytic_elasticities_on_the_baseline() {
    let t = sensitivities(
        &StageSpec::paper_baseline(),
        &analysis(&[
            Outcome::P1InitialN,
            Outcome::SFinalM,
            Outcome::TTranslationStopS,
        ]),
    )
    .unwrap();
    let p1 = |k: &str| value(&t, k, Outcome::P1InitialN);
    // P1(0) = σ(H0) A exactly: a power law in A, linear in C, γ, H0 through σ = 19 + 30 kPa.
    assert!((p1("plate.area_m2") - 1.0).abs() < 1e-10);
    let sigma = 49_000.0;
    assert!((p1("seabed.layers[0].soil.cohesion_pa") - 30_000.0 / sigma).abs() < 1e-7);
    assert!((p1("seabed.layers[0].soil.unit_weight_n_m3") - 19_000.0 / sigma).abs() < 1e-7);
    assert!((p1("stage.initial_depth_m") - 19_000.0 / sigma).abs() < 1e-7);
    assert_eq!(p1("stage.propulsion_n"), 0.0);

    // The translation is a mass on the linear P4 spring starting from rest against a nearly
    // constant resistance R0 = P2 + P3: S_final ≈ 2 (F cos α − R0)/k3 and the stop comes
    // after half a period, t ≈ π √(m/k3). R grows a little with depth, hence the tolerances.
    let s = |k: &str| value(&t, k, Outcome::SFinalM);
    assert!((s("bit.k3_n_m") + 1.0).abs() < 0.01, "{}", s("bit.k3_n_m"));
    let spec = StageSpec::paper_baseline();
    let soil = spec.seabed.layers[0].soil;
    let f0 = SoilForces::at(&soil, &spec.constants, &spec.plate, 1.0, 0.0, 0.0);
    let drive = spec.propulsion_n * spec.plate.guiding_angle_rad.cos();
    let r0 = f0.p2_n + f0.p3_n;
    let want = drive / (drive - r0);
    assert!(
        (s("stage.propulsion_n") / want - 1.0).abs() < 0.02,
        "{} vs {want}",
        s("stage.propulsion_n")
    );
    let tt = |k: &str| value(&t, k, Outcome::TTranslationStopS);
    assert!(
        (tt("bit.mass_kg") - 0.5).abs() < 1e-4,
        "{}",
        tt("bit.mass_kg")
    );
    assert!(
        (tt("bit.k3_n_m") + 0.5).abs() < 0.01,
        "{}",
        tt("bit.k3_n_m")
    );
    // With zero CG offset the translation is decoupled from the rotation except through the
    // depth (ζ̇ = Ṡ sin(α + θ)), so I_y hardly moves its stop time.
    let ti = tt("bit.pitch_inertia_kg_m2");
    assert!(ti.abs() < 1e-4, "{ti}");
}

#[test]
fn results_are_finite_and_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let opts = SensitivityOptions {
        plots: false,
        ..Default::default()
    };
    let scenario = repo("examples/layered-seabed.toml");
    let a = sensitivity_command(&scenario, &dir.path().join("a"), &opts).unwrap();
    let b = sensitivity_command(&scenario, &dir.path().join("b"), &opts).unwrap();
    assert_eq!(a.table, b.table);
    for name in ["sensitivity.csv", "sensitivity.json"] {
        assert_eq!(
            std::fs::read(dir.path().join("a").join(name)).unwrap(),
            std::fs::read(dir.path().join("b").join(name)).unwrap(),
            "{name}"
        );
    }
    assert!(!dir.path().join("a/tornado.svg").exists());
    // Two layers: 2 × 4 soil parameters.
    assert_eq!(a.table.parameters.len(), 24);
    for e in &a.table.entries {
        if let Some(v) = e.value {
            assert!(
                v.is_finite() && e.estimate_error.unwrap().is_finite(),
                "{e:?}"
            );
        }
    }
}

#[test]
fn a_translation_that_starts_or_not_is_flagged() {
    // F cos α just above R_cap = P2 + P3 at H0: the base run slides a few µm, but F·e^−h
    // falls below the threshold and the translation never starts (stick/slip disappears).
    let spec = StageSpec::paper_baseline();
    let soil = spec.seabed.layers[0].soil;
    let f0 = SoilForces::at(&soil, &spec.constants, &spec.plate, 1.0, 0.0, 0.0);
    let h = mudpen_core::sensitivity::DEFAULT_LOG_STEP;
    let threshold = (f0.p2_n + f0.p3_n) / spec.plate.guiding_angle_rad.cos();
    let sc = parse_scenario(&scenario_with_propulsion(threshold * (0.75 * h).exp())).unwrap();
    let t = sensitivities(
        &sc.spec,
        &analysis(&mudpen_core::sensitivity::DEFAULT_OUTCOMES),
    )
    .unwrap();
    assert!(
        t.base.s_final_m > 0.0 && t.base.s_final_m < 1e-4,
        "{}",
        t.base.s_final_m
    );
    let p = t.parameter("stage.propulsion_n").unwrap();
    assert!(p.event_sequence_changed);
    let note = p.event_change.as_deref().unwrap();
    assert!(note.starts_with("at ln-step -1e-4: no events"), "{note}");
    let e = t.entry("stage.propulsion_n", Outcome::SFinalM).unwrap();
    assert!(e.flags.contains(&Flag::EventSequenceChanged), "{e:?}");
    assert!(e.flags.contains(&Flag::UndefinedOutcome), "{e:?}");
    assert_eq!(e.value, None);
    // The rotation never starts: no deflection to take the logarithm of.
    let e = t.entry("bit.k3_n_m", Outcome::ThetaFinalDeg).unwrap();
    assert!(e.flags.contains(&Flag::UndefinedOutcome), "{e:?}");
}

#[test]
fn a_rotation_onset_that_leaves_t0_is_flagged() {
    // F L/2 just above T_cap(0) = P1 L/2 + P2 h + P3 h/2: the rotation starts at t = 0 in the
    // base run; with F·e^−h it starts only once the pipe torque has built up to the
    // threshold, while the translation slides: the onset moves off the initial decision, a
    // kink in θ_final(F). (Before the start root located at an exact zero started its DOF,
    // that crossing was lost and the rotation started only when the translation stopped.)
    let spec = StageSpec::paper_baseline();
    let c = spec.constants;
    let soil = spec.seabed.layers[0].soil;
    let f0 = SoilForces::at(&soil, &c, &spec.plate, 1.0, 0.0, 0.0);
    let half_l = 0.5 * c.plate_length_m;
    let t_cap =
        f0.p1_n * half_l + f0.p2_n * c.blade_thickness_m + f0.p3_n * c.blade_thickness_m / 2.0;
    let h = mudpen_core::sensitivity::DEFAULT_LOG_STEP;
    let sc = parse_scenario(&scenario_with_propulsion(t_cap / half_l * (0.75 * h).exp())).unwrap();
    let t = sensitivities(
        &sc.spec,
        &analysis(&mudpen_core::sensitivity::DEFAULT_OUTCOMES),
    )
    .unwrap();
    assert_eq!(t.base.t_rotation_start_s, Some(0.0));
    let p = t.parameter("stage.propulsion_n").unwrap();
    assert!(p.event_sequence_changed, "{p:?}");
    let note = p.event_change.as_deref().unwrap();
    assert!(
        note.starts_with("at ln-step -1e-4: translation_start@0 rotation_start translation_stop "),
        "{note}"
    );
    let e = t
        .entry("stage.propulsion_n", Outcome::ThetaFinalDeg)
        .unwrap();
    assert!(e.flags.contains(&Flag::EventSequenceChanged), "{e:?}");
    // The onset leaves t = 0 continuously (the start time grows from 0 with the shortfall of
    // F L/2 below T_cap(0)), so θ_final(F) has a kink of slope only: the Richardson check
    // agrees, D(h) and D(h/2) within 0.1 %.
    assert!(!e.flags.contains(&Flag::StepDisagreement), "{e:?}");
    assert!(
        e.estimate_error.unwrap() < 1e-3 * e.value.unwrap().abs(),
        "{e:?}"
    );
    // Parameters that do not move the threshold by a full step keep their sequence.
    let e = t
        .entry("bit.k_mtheta_n_m_rad", Outcome::ThetaFinalDeg)
        .unwrap();
    assert!(e.is_sound(), "{e:?}");
}

#[test]
fn a_rejected_scenario_names_the_file_and_key_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        scenario_with_propulsion(3000.0)
            .replace("guiding_angle_deg = 30.0", "guiding_angle_deg = 95.0"),
    )
    .unwrap();
    let out = dir.path().join("out");
    let err = sensitivity_command(&bad, &out, &SensitivityOptions::default()).unwrap_err();
    let msg = format!("{err:#}");
    assert!(msg.contains("bad.toml"), "{msg}");
    assert!(msg.contains("plate.guiding_angle_deg = 95"), "{msg}");
    assert!(!out.exists(), "a rejected scenario leaves no output");

    let missing = dir.path().join("missing.toml");
    let msg = format!(
        "{:#}",
        sensitivity_command(&missing, &out, &SensitivityOptions::default()).unwrap_err()
    );
    assert!(msg.contains("missing.toml"), "{msg}");
    assert!(!out.exists());
}

#[test]
fn a_rejected_option_names_its_key_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let opts = SensitivityOptions {
        analysis: mudpen_core::sensitivity::SensitivityOptions {
            log_step: 0.5,
            ..Default::default()
        },
        plots: true,
    };
    let msg = format!(
        "{:#}",
        sensitivity_command(&repo("examples/paper-baseline.toml"), &out, &opts).unwrap_err()
    );
    assert!(msg.contains("sensitivity.log_step = 0.5"), "{msg}");
    assert!(!out.exists());
}
