//! The native engine against diffsol's: every verification case of docs/model.md §11, the
//! closure variants (layers, viscous and quasi-static rotation, mobilised reaction, geology
//! changes) and a seeded family of random constant sets, at several tolerances, with and
//! without an output grid. Both engines must take the same steps (accepted, rejected, RHS
//! evaluations, events) and agree to 1e-12 relative in every sample and summary value.

use mudpen_core::soil::{Seabed, Soil};
use mudpen_core::stage::{
    run_stage, Engine, Sample, SolverOptions, StageRun, StageSimulator, StageSpec, StageStep,
};
use mudpen_core::testing::{self, Uniform};

/// Agreement required between the engines, relative.
const REL: f64 = 1e-12;

fn close(a: f64, b: f64, scale: f64) -> bool {
    a == b || (a - b).abs() <= REL * a.abs().max(b.abs()).max(scale)
}

fn with(mut spec: StageSpec, rtol: f64, dt: Option<f64>, engine: Engine) -> StageSpec {
    spec.solver = SolverOptions {
        rtol,
        atol: rtol * 1e-2,
        output_interval_s: dt,
        engine,
        ..SolverOptions::default()
    };
    spec
}

fn sample_values(s: &Sample) -> [(&'static str, f64); 12] {
    [
        ("t", s.t_s),
        ("xi", s.state.xi_m),
        ("zeta", s.state.zeta_m),
        ("s", s.state.s_m),
        ("s_dot", s.state.s_dot_m_s),
        ("theta", s.state.theta_rad),
        ("q", s.state.q_rad_s),
        ("p1", s.forces.p1_n),
        ("p2", s.forces.p2_n),
        ("pipe", s.pipe_torque_n_m),
        ("resistance", s.resistance_n),
        ("torque", s.resisting_torque_n_m),
    ]
}

/// Runs `spec` on both engines and checks that they agree; returns the native run.
fn agree(name: &str, spec: &StageSpec) -> StageRun {
    let mut d = spec.clone();
    d.solver.engine = Engine::Diffsol;
    let mut n = spec.clone();
    n.solver.engine = Engine::Native;
    let (rd, rn) = match (run_stage(&d), run_stage(&n)) {
        (Ok(a), Ok(b)) => (a, b),
        (a, b) => panic!("{name}: diffsol {:?} vs native {:?}", a.err(), b.err()),
    };
    assert_eq!(rd.outcome.stats, rn.outcome.stats, "{name}: solver counts");
    assert_eq!(rd.outcome.end_reason, rn.outcome.end_reason, "{name}");
    assert_eq!(rd.trajectory.len(), rn.trajectory.len(), "{name}: rows");
    assert_eq!(rd.events.len(), rn.events.len(), "{name}: events");
    for (a, b) in rd.events.iter().zip(&rn.events) {
        assert_eq!(a.kind, b.kind, "{name}");
        assert!(close(a.t_s, b.t_s, 1e-3), "{name}: event {a:?} vs {b:?}");
    }
    for (a, b) in rd.trajectory.iter().zip(&rn.trajectory) {
        assert_eq!(
            (a.kind, a.modes, a.layer),
            (b.kind, b.modes, b.layer),
            "{name}"
        );
        for ((k, x), (_, y)) in sample_values(a).iter().zip(sample_values(b).iter()) {
            // lengths ~0.1 m, angles ~0.1 rad, forces ~1e3 N: a floor well under each
            let scale = match *k {
                "p1" | "p2" | "resistance" | "pipe" | "torque" => 1e-3,
                _ => 1e-6,
            };
            assert!(
                close(*x, *y, scale),
                "{name}: {k} at t = {}: {x} vs {y}",
                a.t_s
            );
        }
    }
    let (sd, sn) = (&rd.summary, &rn.summary);
    let pairs = [
        (sd.x_final_m, sn.x_final_m),
        (sd.z_final_m, sn.z_final_m),
        (sd.theta_final_deg(), sn.theta_final_deg()),
        (sd.v_xi_max_m_s, sn.v_xi_max_m_s),
        (sd.q_max_deg_s(), sn.q_max_deg_s()),
        (sd.p1_max_n, sn.p1_max_n),
        (sd.pipe_torque_max_n_m, sn.pipe_torque_max_n_m),
        (sd.t_end_s, sn.t_end_s),
    ];
    for (i, (a, b)) in pairs.into_iter().enumerate() {
        assert!(close(a, b, 1e-6), "{name}: summary value {i}: {a} vs {b}");
    }
    rn
}

fn verification_specs() -> Vec<(&'static str, StageSpec)> {
    testing::verification_cases()
}

/// The closures beside the reference: layers, viscous and quasi-static rotation, and the
/// shipped calibration's mobilised reaction with a geology change.
fn closure_specs() -> Vec<(&'static str, StageSpec)> {
    testing::closures_except(&["V1", "geology change"])
}

#[test]
fn verification_cases_agree_on_both_engines() {
    for (name, spec) in verification_specs().into_iter().chain(closure_specs()) {
        for (rtol, dt) in [(1e-12, Some(1e-4)), (1e-8, Some(1e-3)), (1e-6, None)] {
            agree(
                &format!("{name} rtol {rtol:e}"),
                &with(spec.clone(), rtol, dt, Engine::Native),
            );
        }
    }
}

/// A random but physical stage: constants, plate, soil, depth, closure and tolerance.
fn random_spec(seed: u64) -> StageSpec {
    let mut r = Uniform(seed);
    let presets = ["paper-a", "soft", "middle"];
    let mut spec = testing::varied_v1(&mut r);
    let soil = |r: &mut Uniform| Soil::preset(presets[(r.unit() * 3.0) as usize]).unwrap();
    spec.seabed = Seabed::uniform(soil(&mut r));
    if r.unit() < 0.3 {
        let t = r.range(0.02, 0.5);
        spec.seabed = spec.seabed.clone().with_change(t, soil(&mut r));
    }
    let rtol = [1e-6, 1e-8, 1e-10][(r.unit() * 3.0) as usize];
    let dt = if r.unit() < 0.5 { None } else { Some(1e-3) };
    with(spec, rtol, dt, Engine::Native)
}

#[test]
fn a_seeded_family_of_random_stages_agrees_on_both_engines() {
    for seed in 0..40 {
        let spec = random_spec(seed);
        spec.validate().unwrap();
        agree(&format!("seed {seed}"), &spec);
    }
}

/// Stepping the simulator by hand gives what the observer-driven run records.
#[test]
fn stepping_by_hand_matches_run_stage() {
    for (name, spec) in verification_specs().into_iter().chain(closure_specs()) {
        let spec = with(spec, 1e-8, Some(1e-3), Engine::Native);
        let run = run_stage(&spec).unwrap();
        let mut sim = StageSimulator::new(&spec).unwrap();
        let (mut samples, mut events) = (0, 0);
        let outcome = loop {
            match sim.step().unwrap() {
                StageStep::Sample(_) => samples += 1,
                StageStep::Event(_) => events += 1,
                StageStep::Done(o) => break o,
            }
        };
        assert_eq!(outcome, run.outcome, "{name}");
        assert_eq!(events, run.events.len(), "{name}");
        assert!(samples >= run.trajectory.len(), "{name}");
        assert_eq!(
            sim.step().unwrap(),
            StageStep::Done(outcome),
            "{name}: Done repeats"
        );
    }
}
