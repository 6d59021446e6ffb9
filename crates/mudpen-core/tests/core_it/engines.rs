//! The native engine against diffsol's: every verification case of docs/model.md §11, the
//! closure variants (layers, viscous and quasi-static rotation, geology changes) and a seeded
//! family of random constant sets, at rtol 1e-6 and 1e-8, with and without an output grid.
//! The engines take different steps (their error weights differ, see `stage::tsit5`); what
//! they share is the answer: the same events, and the native engine as close to the tight
//! reference of `stage::agreement` as diffsol is (within a factor of 3, or the rule's bound),
//! at the events, the end and the maxima and on the output grid.

use mudpen_core::soil::{Seabed, Soil};
use mudpen_core::stage::{
    run_stage, Engine, Sample, SampleKind, SolverOptions, StageRun, StageSimulator, StageSpec,
    StageStep,
};
use mudpen_core::testing::{self, agreement, Uniform};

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

fn sample_values(s: &Sample) -> [(&'static str, f64); 11] {
    [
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

/// The worst difference of `run`'s grid samples from `reference`'s at the same times,
/// relative to each quantity's largest magnitude over the reference's trajectory, leaving
/// out samples within 10 × rtol of the stage's duration of a reference event (there a run
/// may sit on either side of a mode switch). Panics when a grid time before both ends is
/// missing from `run`, or when the modes differ away from events.
fn grid_error(name: &str, run: &StageRun, reference: &StageRun, rtol: f64) -> f64 {
    let window = agreement::FACTOR * rtol * reference.outcome.final_sample.t_s;
    let near_event = |t: f64| reference.events.iter().any(|e| (e.t_s - t).abs() <= window);
    let grid = |r: &StageRun| -> Vec<Sample> {
        let grid = r.trajectory.iter().filter(|s| s.kind == SampleKind::Output);
        grid.copied().collect()
    };
    let (gr, gn) = (grid(reference), grid(run));
    let mut scale = [0.0f64; 11];
    for s in &reference.trajectory {
        for (m, (_, v)) in scale.iter_mut().zip(sample_values(s)) {
            *m = m.max(v.abs());
        }
    }
    let t_end = reference
        .outcome
        .final_sample
        .t_s
        .min(run.outcome.final_sample.t_s);
    let mut worst = 0.0f64;
    for a in &gr {
        let Some(b) = gn.iter().find(|b| b.t_s == a.t_s) else {
            // the grid is the spec's: every time before both ends is on both
            assert!(a.t_s >= t_end, "{name}: no sample at {}", a.t_s);
            continue;
        };
        if near_event(a.t_s) {
            continue;
        }
        assert_eq!(
            (a.modes, a.layer),
            (b.modes, b.layer),
            "{name} at {}",
            a.t_s
        );
        for (((_, x), (_, y)), m) in sample_values(a).iter().zip(sample_values(b)).zip(scale) {
            if *x != y {
                worst = worst.max((x - y).abs() / m);
            }
        }
    }
    worst
}

/// Runs `spec` (its tolerance and grid) on both engines and on the reference
/// (`agreement::reference`, on the same grid): the same event kinds and end reason on both
/// engines, and the native engine no further from the reference than diffsol is, within a
/// factor of 3 or the rule's bound 10 × rtol, both in the rule's measure (events, the end,
/// the maxima: `tests/core_it/agreement.rs` asserts the rule itself) and on the grid samples (a
/// sample between events carries the global error of the steps before it). Returns the native run, or `None` when either run
/// restarts its rotation right after a creep stop (decided by rounding, see
/// `stage::agreement`).
fn agree(name: &str, spec: &StageSpec) -> Option<StageRun> {
    let rtol = spec.solver.rtol;
    let mut d = spec.clone();
    d.solver.engine = Engine::Diffsol;
    let mut n = spec.clone();
    n.solver.engine = Engine::Native;
    let (rd, rn) = match (run_stage(&d), run_stage(&n)) {
        (Ok(a), Ok(b)) => (a, b),
        (a, b) => panic!("{name}: diffsol {:?} vs native {:?}", a.err(), b.err()),
    };
    if agreement::restarts_after_creep(spec, &rd) || agreement::restarts_after_creep(spec, &rn) {
        return None;
    }
    let kinds = |r: &StageRun| r.events.iter().map(|e| e.kind).collect::<Vec<_>>();
    assert_eq!(kinds(&rd), kinds(&rn), "{name}: events");
    assert_eq!(rd.outcome.end_reason, rn.outcome.end_reason, "{name}");
    let mut r = spec.clone();
    r.solver.engine = Engine::Diffsol;
    r.solver.rtol = agreement::REFERENCE_RTOL;
    r.solver.atol = agreement::REFERENCE_ATOL;
    r.solver.max_steps = r.solver.max_steps.max(1_000_000);
    let reference = run_stage(&r).unwrap();
    let bound = |diffsol: f64| (3.0 * diffsol).max(agreement::FACTOR * rtol);
    let [ed, en] = [&rd, &rn].map(|run| {
        agreement::measure(spec, run, &reference).unwrap_or_else(|m| panic!("{name}: {m}"))
    });
    assert!(
        en.worst() <= bound(ed.worst()),
        "{name}: native {en:?}, diffsol {ed:?}"
    );
    if spec.solver.output_interval_s.is_some() {
        let (ed, en) = (
            grid_error(name, &rd, &reference, rtol),
            grid_error(name, &rn, &reference, rtol),
        );
        if std::env::var("MUDPEN_PRINT_GRID").is_ok() {
            println!(
                "{name}: grid error / rtol diffsol {:.2} native {:.2}",
                ed / rtol,
                en / rtol
            );
        }
        assert!(
            en <= bound(ed),
            "{name}: grid error native {en:.2e}, diffsol {ed:.2e}"
        );
    }
    Some(rn)
}

fn verification_specs() -> Vec<(&'static str, StageSpec)> {
    testing::verification_cases()
}

/// The closures beside the reference: layers, viscous and quasi-static rotation, and the
/// shipped calibration's mobilised reaction with a geology change.
fn closure_specs() -> Vec<(&'static str, StageSpec)> {
    testing::closures_except(&["V1", "geology change"])
}

/// The verification cases and closures that `agree` compares (all but a rounding-decided
/// restart after a creep stop, which the mobilised closure has).
fn compared(name: &str, spec: &StageSpec) -> usize {
    usize::from(agree(name, spec).is_some())
}

#[test]
fn verification_cases_agree_on_both_engines() {
    let mut n = 0;
    for (name, spec) in verification_specs().into_iter().chain(closure_specs()) {
        for (rtol, dt) in [(1e-8, Some(1e-3)), (1e-6, None), (1e-6, Some(1e-3))] {
            n += compared(
                &format!("{name} rtol {rtol:e}"),
                &with(spec.clone(), rtol, dt, Engine::Native),
            );
        }
    }
    assert!(n >= 24, "{n} compared");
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
    let rtol = [1e-6, 1e-8][(r.unit() * 2.0) as usize];
    let dt = if r.unit() < 0.5 { None } else { Some(1e-3) };
    with(spec, rtol, dt, Engine::Native)
}

/// 40 random stages on both engines, less those whose course after a creep stop is decided
/// by rounding (`agreement::restarts_after_creep` on either engine's run; at least 30 are
/// compared).
#[test]
fn a_seeded_family_of_random_stages_agrees_on_both_engines() {
    let mut n = 0;
    for seed in 0..40 {
        let spec = random_spec(seed);
        spec.validate().unwrap();
        n += compared(&format!("seed {seed}"), &spec);
    }
    assert!(n >= 30, "{n} compared");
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
