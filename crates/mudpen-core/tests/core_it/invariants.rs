//! Invariants of the stage model: passivity, rest under zero drive, energy bookkeeping,
//! convergence under tolerance halving, event location, and the trends the reference closure
//! must show.

use mudpen_core::dynamics::DofMode;
use mudpen_core::soil::{Layer, Seabed, Soil};
use mudpen_core::stage::{
    run_stage, EndReason, EventKind, SampleKind, SolverOptions, StageRun, StageSpec,
};
use proptest::prelude::*;

fn baseline() -> StageSpec {
    StageSpec::paper_baseline()
}

fn with_solver(mut spec: StageSpec, rtol: f64, dt: Option<f64>) -> StageSpec {
    spec.solver = SolverOptions {
        rtol,
        atol: rtol * 1e-2,
        output_interval_s: dt,
        ..SolverOptions::default()
    };
    spec
}

fn assert_passive(run: &StageRun) {
    let mut last_s = f64::NEG_INFINITY;
    for s in &run.trajectory {
        assert!(
            s.state.s_dot_m_s >= -1e-9,
            "backward translation at t = {}: {}",
            s.t_s,
            s.state.s_dot_m_s
        );
        assert!(
            s.state.s_m >= last_s - 1e-12,
            "S decreased at t = {}",
            s.t_s
        );
        last_s = s.state.s_m;
        assert_ne!(
            s.modes.translation,
            DofMode::Backward,
            "translation slid backward at t = {}",
            s.t_s
        );
        // the soil resistance opposes the motion (or is a reaction when stuck)
        if s.modes.translation == DofMode::Forward {
            assert!(s.resistance_n >= 0.0);
        }
        if s.modes.translation == DofMode::Stuck {
            assert!(s.resistance_n.abs() <= s.translation_capacity_n * (1.0 + 1e-9) + 1e-9);
        }
    }
}

#[test]
fn baseline_never_moves_backward() {
    assert_passive(&run_stage(&baseline()).unwrap());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// Over a range of propulsions, angles, soils, areas and CG offsets, the passive soil never
    /// drives the translation backwards, and every stage ends at rest.
    #[test]
    fn passive_soil_never_drives_backwards(
        f in 0.0f64..6000.0, alpha_deg in 10.0f64..60.0, area in 0.005f64..0.06,
        soil in prop::sample::select(vec!["paper-a", "soft", "middle", "hard"]),
        xg in -0.05f64..0.05, zg in -0.05f64..0.05, iy in 20.0f64..900.0,
    ) {
        let mut spec = baseline();
        spec.propulsion_n = f;
        spec.plate.guiding_angle_rad = alpha_deg.to_radians();
        spec.plate.area_m2 = area;
        spec.seabed = Seabed::uniform(Soil::preset(soil).unwrap());
        spec.constants.cg_x_m = xg;
        spec.constants.cg_z_m = zg;
        spec.constants.pitch_inertia_kg_m2 = iy;
        let run = run_stage(&spec).unwrap();
        assert_passive(&run);
        prop_assert_eq!(run.summary.end_reason, EndReason::Equilibrium);
        for s in &run.trajectory {
            prop_assert!(s.depth_m.is_finite() && s.forces.p1_n.is_finite());
        }
    }
}

#[test]
fn zero_propulsion_means_no_motion() {
    let mut spec = baseline();
    spec.propulsion_n = 0.0;
    let run = run_stage(&spec).unwrap();
    let s = &run.summary;
    assert_eq!(s.end_reason, EndReason::Equilibrium);
    assert_eq!(s.t_end_s, 0.0);
    assert_eq!(
        (s.x_final_m, s.z_final_m, s.s_final_m, s.theta_final_deg()),
        (0.0, 0.0, 0.0, 0.0)
    );
    assert!(run.events.is_empty());
}

/// The generalised forces do all the work: with the bit at rest at both ends,
/// ∫ (F cos α − R) Ṡ dt + ∫ (T_d − T_r) q dt = ΔKE = 0. The c2 terms are gyroscopic and do
/// no work. Trapezoidal quadrature on a 10 µs grid.
#[test]
fn energy_bookkeeping_closes() {
    for (xg, zg, iy) in [(0.0, 0.0, 900.0), (0.05, -0.03, 20.0)] {
        let mut spec = with_solver(baseline(), 1e-10, Some(1e-5));
        spec.constants.cg_x_m = xg;
        spec.constants.cg_z_m = zg;
        spec.constants.pitch_inertia_kg_m2 = iy;
        let run = run_stage(&spec).unwrap();
        let fcos = spec.propulsion_n * spec.plate.guiding_angle_rad.cos();
        let power = |s: &mudpen_core::stage::Sample| {
            (fcos - s.resistance_n) * s.state.s_dot_m_s
                + (s.drive_torque_n_m - s.resisting_torque_n_m) * s.state.q_rad_s
        };
        let (mut net, mut gross) = (0.0, 0.0);
        let (mut drive_work, mut soil_work) = (0.0, 0.0);
        for w in run.trajectory.windows(2) {
            let dt = w[1].t_s - w[0].t_s;
            net += 0.5 * dt * (power(&w[0]) + power(&w[1]));
            gross += 0.5 * dt * (power(&w[0]).abs() + power(&w[1]).abs());
            let pd = |s: &mudpen_core::stage::Sample| {
                fcos * s.state.s_dot_m_s + s.drive_torque_n_m * s.state.q_rad_s
            };
            let ps = |s: &mudpen_core::stage::Sample| {
                s.resistance_n * s.state.s_dot_m_s + s.resisting_torque_n_m * s.state.q_rad_s
            };
            drive_work += 0.5 * dt * (pd(&w[0]) + pd(&w[1]));
            soil_work += 0.5 * dt * (ps(&w[0]) + ps(&w[1]));
        }
        assert!(soil_work > 0.0, "the soil dissipates");
        assert!(
            net.abs() < 1e-4 * gross,
            "net work {net} J of gross {gross} J (x_G = {xg})"
        );
        assert!((drive_work - soil_work).abs() < 1e-4 * drive_work);
    }
}

/// Issue 2: halving the tolerance changes the final deflection by < 1e-4 relative.
#[test]
fn convergence_under_tolerance_halving() {
    for rtol in [1e-6, 1e-8] {
        for spec in [baseline(), {
            let mut s = baseline();
            s.seabed = Seabed::uniform(Soil::preset("paper-a").unwrap())
                .with_change(0.05, Soil::preset("middle").unwrap());
            s
        }] {
            let a = run_stage(&with_solver(spec.clone(), rtol, None))
                .unwrap()
                .summary;
            let b = run_stage(&with_solver(spec, rtol / 2.0, None))
                .unwrap()
                .summary;
            let rel = (a.theta_final_deg() - b.theta_final_deg()).abs() / b.theta_final_deg().abs();
            assert!(
                rel < 1e-4,
                "rtol {rtol}: θ {} vs {} (rel {rel:e})",
                a.theta_final_deg(),
                b.theta_final_deg()
            );
            let rel_x = (a.x_final_m - b.x_final_m).abs() / b.x_final_m;
            assert!(rel_x < 1e-4, "rtol {rtol}: x rel {rel_x:e}");
        }
    }
}

/// Events are located, and the state at the event is used: the velocity that triggered a
/// stop is zero to the solver's tolerance, a layer crossing happens at the boundary depth,
/// and a geology change at its scheduled time.
#[test]
fn events_are_located() {
    let mut spec = with_solver(baseline(), 1e-10, Some(1e-3));
    spec.seabed = Seabed {
        layers: vec![
            Layer {
                top_depth_m: 0.0,
                soil: Soil::preset("paper-a").unwrap(),
            },
            Layer {
                top_depth_m: 1.04,
                soil: Soil::preset("middle").unwrap(),
            },
        ],
        changes: vec![],
    };
    let run = run_stage(&spec).unwrap();
    let stop = run
        .events
        .iter()
        .find(|e| e.kind == EventKind::TranslationStop)
        .unwrap();
    assert!(
        stop.state.s_dot_m_s.abs() < 1e-6,
        "Ṡ at stop: {}",
        stop.state.s_dot_m_s
    );
    let cross = run
        .events
        .iter()
        .find(|e| matches!(e.kind, EventKind::LayerCrossed { from: 0, to: 1 }))
        .unwrap();
    let depth = spec.initial_depth_m + cross.state.zeta_m;
    assert!((depth - 1.04).abs() < 1e-8, "crossing depth {depth}");
    // samples after the crossing see the new soil
    let after = run
        .trajectory
        .iter()
        .find(|s| s.t_s > cross.t_s + 1e-3)
        .unwrap();
    assert_eq!(after.layer, 1);
    // the event rows are recorded
    assert!(run
        .trajectory
        .iter()
        .any(|s| s.kind == SampleKind::Event && s.t_s == stop.t_s));

    let mut spec = baseline();
    spec.seabed = Seabed::uniform(Soil::preset("paper-a").unwrap())
        .with_change(0.2, Soil::preset("middle").unwrap());
    let run = run_stage(&spec).unwrap();
    let ch = run
        .events
        .iter()
        .find(|e| e.kind == EventKind::GeologyChange(1))
        .unwrap();
    assert_eq!(ch.t_s, 0.2);
}

#[test]
fn time_limit_is_reported() {
    let mut spec = baseline();
    spec.solver.t_max_s = 0.3;
    let run = run_stage(&spec).unwrap();
    assert_eq!(run.summary.end_reason, EndReason::TimeLimit);
    assert!((run.summary.t_end_s - 0.3).abs() < 1e-12);
    assert!(run.summary.t_rotation_stop_s.is_none());
}

/// Trends of the reference closure that the paper also reports: deflection grows with
/// propulsion, falls as the soil hardens and falls with plate area.
#[test]
fn reference_closure_trends() {
    let theta = |f: &dyn Fn(&mut StageSpec)| {
        let mut s = baseline();
        f(&mut s);
        run_stage(&s).unwrap().summary.theta_final_deg()
    };
    let by_f: Vec<f64> = [2500.0, 3000.0, 3500.0]
        .iter()
        .map(|&p| theta(&|s| s.propulsion_n = p))
        .collect();
    assert!(by_f[0] < by_f[1] && by_f[1] < by_f[2], "{by_f:?}");
    let by_soil: Vec<f64> = ["soft", "middle", "hard"]
        .iter()
        .map(|&n| {
            theta(&|s| {
                s.propulsion_n = 3500.0;
                s.seabed = Seabed::uniform(Soil::preset(n).unwrap());
            })
        })
        .collect();
    assert!(
        by_soil[0] > by_soil[1] && by_soil[1] >= by_soil[2],
        "{by_soil:?}"
    );
    let by_area: Vec<f64> = [0.00625, 0.0125, 0.025, 0.0375, 0.05]
        .iter()
        .map(|&a| theta(&|s| s.plate.area_m2 = a))
        .collect();
    assert!(by_area.windows(2).all(|w| w[0] > w[1]), "{by_area:?}");
}

/// Solver counts of the baseline at the default tolerance, as a snapshot: a change in the
/// integrator or the event logic shows up here, not as a timing.
#[test]
fn baseline_solver_counts() {
    let s = run_stage(&with_solver(baseline(), 1e-8, None))
        .unwrap()
        .summary;
    insta::assert_snapshot!(
        format!("steps={} rhs_evals={} events={}", s.solver.steps, s.solver.rhs_evals, s.solver.events),
        @"steps=54 rhs_evals=326 events=4"
    );
    // the benchmarks' and the scipy comparison's tolerance (rtol 1e-6, atol 1e-8)
    let s = run_stage(&with_solver(baseline(), 1e-6, None))
        .unwrap()
        .summary;
    insta::assert_snapshot!(
        format!("steps={} rhs_evals={} events={}", s.solver.steps, s.solver.rhs_evals, s.solver.events),
        @"steps=24 rhs_evals=146 events=4"
    );
}
