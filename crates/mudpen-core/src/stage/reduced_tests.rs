//! The reduced phase against the full state: with the translation at rest the native stepper
//! steps only θ and q (`Tsit5::reduce`). Over the verification cases, the closures and a seeded
//! family of random stages, at three tolerances, with and without an output grid, both take the
//! same steps and RHS evaluations, and every sample (step ends included), event and summary
//! value agrees exactly (a reduced component differs from the full one at most in the sign of
//! a zero, which `==` does not see; the issue asks for 1e-12 relative).

use super::run::run_stage;
use super::simulator::{drive, Machine};
use super::spec::{Engine, EventKind, Sample, StageEvent, StageObserver, StageOutcome, StageSpec};
use super::tsit5::Tsit5;
use crate::error::StageError;
use crate::params::RotationModel;
use crate::soil::{Seabed, Soil};
use crate::stage::testing::{closures, Uniform};

#[derive(Default)]
struct All {
    samples: Vec<Sample>,
    events: Vec<StageEvent>,
}

impl StageObserver for All {
    fn on_sample(&mut self, s: &Sample) {
        self.samples.push(*s);
    }
    fn on_event(&mut self, e: &StageEvent) {
        self.events.push(*e);
    }
}

/// Runs `spec` on the native engine, reduced or not: the outcome, everything observed, and
/// the steps taken in the reduced phase.
fn run(spec: &StageSpec, reduce: bool) -> Result<(StageOutcome, All, usize), StageError> {
    spec.validate().unwrap();
    let (mut machine, sys) = Machine::new(spec);
    let mut stepper = Tsit5::new(&spec.solver);
    stepper.reduce = reduce;
    let mut all = All::default();
    let outcome = drive(&mut machine, &sys, &mut stepper, &mut all)?;
    Ok((outcome, all, stepper.reduced_steps))
}

fn values(s: &Sample) -> [f64; 17] {
    let st = &s.state;
    [
        s.t_s,
        st.xi_m,
        st.zeta_m,
        st.s_m,
        st.s_dot_m_s,
        st.theta_rad,
        st.q_rad_s,
        s.depth_m,
        s.forces.p1_n,
        s.forces.p4_n,
        s.forces.p5_n,
        s.pipe_torque_n_m,
        s.resistance_n,
        s.resisting_torque_n_m,
        s.plate_normal_n,
        s.v_xi_m_s,
        s.v_zeta_m_s,
    ]
}

/// Asserts that the reduced run equals the full one; returns its reduced steps.
fn same(name: &str, spec: &StageSpec) -> usize {
    let ((of, af, zero), (or, ar, reduced)) = match (run(spec, false), run(spec, true)) {
        (Ok(a), Ok(b)) => (a, b),
        (a, b) => panic!("{name}: full {:?} vs reduced {:?}", a.err(), b.err()),
    };
    assert_eq!(zero, 0, "{name}");
    assert_eq!(of, or, "{name}: outcome (final sample, stats, maxima)");
    assert_eq!(af.events, ar.events, "{name}: events");
    assert_eq!(af.samples.len(), ar.samples.len(), "{name}: samples");
    for (a, b) in af.samples.iter().zip(&ar.samples) {
        assert_eq!(
            (a.kind, a.modes, a.layer),
            (b.kind, b.modes, b.layer),
            "{name}"
        );
        for (x, y) in values(a).iter().zip(values(b).iter()) {
            assert!(x == y, "{name} at t = {}: {x} vs {y}", a.t_s);
        }
    }
    reduced
}

fn with(mut spec: StageSpec, rtol: f64, dt: Option<f64>) -> StageSpec {
    spec.solver.rtol = rtol;
    spec.solver.atol = rtol * 1e-2;
    spec.solver.output_interval_s = dt;
    spec
}

#[test]
fn reduced_phase_equals_the_full_state_on_the_closures() {
    for (name, spec) in closures() {
        for (rtol, dt) in [(1e-10, Some(1e-3)), (1e-8, None), (1e-6, None)] {
            let name = format!("{name} rtol {rtol:e}");
            // in each of these the translation stops before the rotation does
            let reduced = same(&name, &with(spec.clone(), rtol, dt));
            assert!(reduced > 0, "{name}: no reduced step");
        }
    }
}

/// Member `seed` of the seeded family, if it is a valid stage.
fn family_spec(seed: u64) -> Option<StageSpec> {
    let closures = closures();
    let presets = ["paper-a", "soft", "middle"];
    {
        let mut r = Uniform(seed);
        let mut spec = closures[(r.unit() * closures.len() as f64) as usize]
            .1
            .clone();
        spec.propulsion_n = r.range(1500.0, 5000.0);
        spec.plate.guiding_angle_rad = r.range(10.0, 45.0).to_radians();
        spec.plate.area_m2 = r.range(0.006, 0.05);
        spec.initial_depth_m = r.range(0.5, 3.0);
        spec.constants.mass_kg *= r.range(0.7, 1.4);
        if spec.constants.rotation_model != RotationModel::QuasiStatic {
            spec.constants.pitch_inertia_kg_m2 *= r.range(0.7, 1.4);
            spec.constants.cg_x_m = r.range(-0.05, 0.05);
            spec.constants.cg_z_m = r.range(-0.03, 0.03);
        }
        if r.unit() < 0.5 {
            spec.seabed =
                Seabed::uniform(Soil::preset(presets[(r.unit() * 3.0) as usize]).unwrap());
        }
        let rtol = [1e-6, 1e-8, 1e-10][(r.unit() * 3.0) as usize];
        let dt = if r.unit() < 0.5 { None } else { Some(1e-3) };
        let spec = with(spec, rtol, dt);
        spec.validate().is_ok().then_some(spec)
    }
}

#[test]
fn reduced_phase_equals_the_full_state_on_a_seeded_family() {
    let mut reduced_total = 0;
    for seed in 0..48u64 {
        if let Some(spec) = family_spec(seed) {
            reduced_total += same(&format!("seed {seed}"), &spec);
        }
    }
    assert!(
        reduced_total > 100,
        "{reduced_total} reduced steps in the family"
    );
}

/// Runs `spec` on both engines (the native one reduced, as it runs in production): on each
/// the stage must not fail, and the geology change at `t_change` must take effect once,
/// within round-off of its time (the root located there, at rtol 1e-10, is one that changes
/// no mode: it records no event).
fn event_at_the_change(name: &str, spec: &StageSpec, t_change: f64) {
    let mut runs = Vec::new();
    for engine in [Engine::Native, Engine::Diffsol] {
        let mut spec = spec.clone();
        spec.solver.engine = engine;
        let run = run_stage(&spec).unwrap_or_else(|e| panic!("{name}, {engine:?}: {e}"));
        runs.push(run);
    }
    for run in &runs {
        let change = run
            .events
            .iter()
            .position(|e| matches!(e.kind, EventKind::GeologyChange(1)))
            .unwrap_or_else(|| panic!("{name}: no geology change"));
        let at = run.events[change].t_s;
        assert!((at - t_change).abs() < 1e-12, "{name}: change at {at}");
        // the change is applied once, and the stage goes on past it
        assert_eq!(
            run.events
                .iter()
                .filter(|e| matches!(e.kind, EventKind::GeologyChange(_)))
                .count(),
            spec.seabed.changes.len(),
            "{name}"
        );
        assert!(run.outcome.final_sample.t_s > at, "{name}");
    }
}

/// Regression: the mobilised closure with a change at 0.2 s, at rtol 1e-10 on a 1 ms grid,
/// locates an event within round-off of the change, and failed on both engines with "Stop
/// time is at the current state time".
#[test]
fn an_event_at_a_geology_change_mobilised_closure() {
    let (name, spec) = closures().into_iter().nth(5).unwrap();
    assert_eq!(name, "mobilised");
    let spec = with(spec, 1e-10, Some(1e-3));
    event_at_the_change(name, &spec, 0.2);
    same(name, &spec);
}

/// Regression: member 44 of the seeded family failed the same way.
#[test]
fn an_event_at_a_geology_change_seed_44() {
    let spec = family_spec(44).unwrap();
    let t_change = spec.seabed.changes[0].time_s;
    event_at_the_change("seed 44", &spec, t_change);
    same("seed 44", &spec);
}
