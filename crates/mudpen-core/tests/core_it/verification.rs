//! docs/model.md §11: the verification cases of the independent implementation (reference closure,
//! tolerance ≤ 1e-12), matched to 4 significant digits (V2 to 3).

use mudpen_core::params::{BitConstants, PipeLaw, TorqueMode};
use mudpen_core::soil::{PassiveCoefficient, Seabed, Soil};
use mudpen_core::stage::summary::Summary;
use mudpen_core::stage::{run_stage, SolverOptions, StageSpec};

fn tight(mut spec: StageSpec) -> StageSpec {
    spec.solver = SolverOptions {
        rtol: 1e-12,
        atol: 1e-14,
        output_interval_s: Some(1e-4),
        ..SolverOptions::default()
    };
    spec
}

/// The columns of §11, in order.
struct Expected {
    x: f64,
    z: f64,
    s: f64,
    theta: f64,
    vxi: f64,
    vzeta: f64,
    q: f64,
    p1i: f64,
    p1m: f64,
    p2m: f64,
    t_tr: f64,
    t_rot: f64,
}

fn check(name: &str, got: &Summary, e: &Expected, rel: f64) {
    let pairs = [
        ("x_final_m", got.x_final_m, e.x),
        ("z_final_m", got.z_final_m, e.z),
        ("s_final_m", got.s_final_m, e.s),
        ("theta_final_deg", got.theta_final_deg(), e.theta),
        ("v_xi_max_m_s", got.v_xi_max_m_s, e.vxi),
        ("v_zeta_max_m_s", got.v_zeta_max_m_s, e.vzeta),
        ("q_max_deg_s", got.q_max_deg_s(), e.q),
        ("p1_initial_n", got.p1_initial_n, e.p1i),
        ("p1_max_n", got.p1_max_n, e.p1m),
        ("p2_max_n", got.p2_max_n, e.p2m),
        (
            "t_translation_stop_s",
            got.t_translation_stop_s.unwrap(),
            e.t_tr,
        ),
        ("t_rotation_stop_s", got.t_rotation_stop_s.unwrap(), e.t_rot),
    ];
    let mut bad = Vec::new();
    for (k, g, x) in pairs {
        let err = (g - x).abs() / x.abs();
        if err > rel {
            bad.push(format!("{k}: got {g:.7}, expected {x}, rel err {err:.2e}"));
        }
    }
    assert!(bad.is_empty(), "{name}:\n{}", bad.join("\n"));
    assert_eq!(
        got.t_rotation_start_s,
        Some(0.0),
        "{name}: rotation starts at t = 0"
    );
    assert_eq!(
        got.end_reason.label(),
        "equilibrium",
        "{name}: both DOFs end stuck"
    );
}

/// docs/model.md asks for 4 significant digits (V2: 3). The reference values are printed to 6 (V2:
/// 5) digits, and this implementation matches them to their printed rounding, so the test
/// holds it to 2e-5 relative (V2: 2e-4), tighter than required.
const SIG4: f64 = 2e-5;
const SIG3: f64 = 2e-4;

#[test]
fn v1_as_is() {
    let run = run_stage(&tight(StageSpec::paper_baseline())).unwrap();
    check(
        "V1",
        &run.summary,
        &Expected {
            x: 0.140156,
            z: 0.0810620,
            s: 0.161910,
            theta: 11.1434,
            vxi: 1.94737,
            vzeta: 1.12597,
            q: 13.1217,
            p1i: 1225.00,
            p1m: 1263.50,
            p2m: 331.760,
            t_tr: 0.113062,
            t_rot: 1.34967,
        },
        SIG4,
    );
}

#[test]
fn v2_cg_offset() {
    let mut spec = StageSpec::paper_baseline();
    spec.constants.pitch_inertia_kg_m2 = 20.0;
    spec.constants.cg_x_m = 0.05;
    spec.constants.cg_z_m = -0.03;
    let run = run_stage(&tight(spec)).unwrap();
    check(
        "V2",
        &run.summary,
        &Expected {
            x: 0.13647,
            z: 0.083425,
            s: 0.15998,
            theta: 11.386,
            vxi: 1.9031,
            vzeta: 1.1521,
            q: 92.56,
            p1i: 1225.0,
            p1m: 1264.6,
            p2m: 332.18,
            t_tr: 0.11305,
            t_rot: 0.2134,
        },
        SIG3,
    );
}

#[test]
fn v3_geology_change() {
    let mut spec = StageSpec::paper_baseline();
    spec.seabed = Seabed::uniform(Soil::preset("paper-a").unwrap())
        .with_change(0.05, Soil::preset("middle").unwrap());
    let run = run_stage(&tight(spec)).unwrap();
    check(
        "V3",
        &run.summary,
        &Expected {
            x: 0.126521,
            z: 0.0731502,
            s: 0.146145,
            theta: 3.46112,
            vxi: 1.91556,
            vzeta: 1.10722,
            q: 3.67604,
            p1i: 1225.00,
            p1m: 3009.75,
            p2m: 688.478,
            t_tr: 0.106604,
            t_rot: 1.40110,
        },
        SIG4,
    );
}

#[test]
fn v4_soft_soil() {
    let mut spec = StageSpec::paper_baseline();
    spec.seabed = Seabed::uniform(Soil::preset("soft").unwrap());
    spec.propulsion_n = 3500.0;
    spec.plate.guiding_angle_rad = std::f64::consts::PI / 10.0;
    let run = run_stage(&tight(spec)).unwrap();
    check(
        "V4",
        &run.summary,
        &Expected {
            x: 0.209975,
            z: 0.0685148,
            s: 0.220871,
            theta: 16.7329,
            vxi: 2.91640,
            vzeta: 0.950961,
            q: 19.8704,
            p1i: 575.000,
            p1m: 607.545,
            p2m: 262.800,
            t_tr: 0.113102,
            t_rot: 1.33489,
        },
        SIG4,
    );
}

#[test]
fn v5_nonlinear_lateral_reaction_rankine() {
    let mut spec = StageSpec::paper_baseline();
    spec.constants = BitConstants {
        k1_n_m3: 2e5,
        k2_n_m2: 1e4,
        n4: 0.6,
        pipe_law: PipeLaw::Lateral,
        torque_mode: TorqueMode::Reaction,
        ..BitConstants::V1
    };
    spec.propulsion_n = 3500.0;
    spec.seabed = Seabed::uniform(
        Soil::new(
            15e3,
            19e3,
            19f64.to_radians(),
            PassiveCoefficient::Rankine,
            "soil",
        )
        .unwrap(),
    );
    let run = run_stage(&tight(spec)).unwrap();
    check(
        "V5",
        &run.summary,
        &Expected {
            x: 0.107184,
            z: 0.0619439,
            s: 0.123796,
            theta: 9.57124,
            vxi: 1.85558,
            vzeta: 1.07225,
            q: 11.4765,
            p1i: 1985.05,
            p1m: 2042.88,
            p2m: 474.159,
            t_tr: 0.0905826,
            t_rot: 1.32777,
        },
        SIG4,
    );
}
