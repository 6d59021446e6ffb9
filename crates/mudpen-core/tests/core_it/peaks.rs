//! The summary's maxima are the maxima of the integrator's dense output (docs/model.md §9):
//! the fast path (no output grid) must match the maximum over a 10 µs grid on the same steps,
//! also where the peak falls in the partial step that ends at an event, and never overshoot
//! it. Regression for the maxima taken from step samples with a parabola, which missed peaks
//! before an event and did not converge with rtol.

use mudpen_core::soil::{Seabed, Soil};
use mudpen_core::stage::summary::Summary;
use mudpen_core::stage::{
    run_stage, stage_summary, Sample, SampleKind, SolverOptions, StageSimulator, StageSpec,
    StageStep,
};

fn solver(rtol: f64, dt: Option<f64>) -> SolverOptions {
    SolverOptions {
        rtol,
        atol: rtol * 1e-2,
        output_interval_s: dt,
        ..SolverOptions::default()
    }
}

type Pick = fn(&Sample) -> f64;
type PickSummary = fn(&Summary) -> f64;

const KEYS: [(&str, Pick, PickSummary); 5] = [
    ("v_xi", |s| s.v_xi_m_s.abs(), |s| s.v_xi_max_m_s),
    ("v_zeta", |s| s.v_zeta_m_s.abs(), |s| s.v_zeta_max_m_s),
    (
        "q",
        |s| s.state.q_rad_s.abs().to_degrees(),
        |s| s.q_max_deg_s(),
    ),
    ("p1", |s| s.forces.p1_n, |s| s.p1_max_n),
    (
        "pipe",
        |s| s.pipe_torque_n_m.abs(),
        |s| s.pipe_torque_max_n_m,
    ),
];

fn cases() -> Vec<(&'static str, StageSpec)> {
    let base = StageSpec::paper_baseline();
    let mut change = base.clone();
    change.seabed = Seabed::uniform(Soil::preset("paper-a").unwrap())
        .with_change(0.06, Soil::preset("middle").unwrap())
        .with_change(0.9, Soil::preset("soft").unwrap());
    let mut soft = base.clone();
    soft.seabed = Seabed::uniform(Soil::preset("soft").unwrap());
    soft.propulsion_n = 3500.0;
    let mut offset = base.clone();
    offset.constants.pitch_inertia_kg_m2 = 20.0;
    offset.constants.cg_x_m = 0.05;
    offset.constants.cg_z_m = -0.03;
    vec![
        ("V1", base),
        ("changes at 0.06 s and 0.9 s", change),
        ("soft", soft),
        ("cg offset", offset),
    ]
}

/// Fast-path maxima against a 10 µs grid on the same steps, at three tolerances.
#[test]
fn maxima_are_those_of_the_dense_output() {
    for (name, spec) in cases() {
        for rtol in [1e-6, 1e-8, 1e-10] {
            let fast = stage_summary(&StageSpec {
                solver: solver(rtol, None),
                ..spec.clone()
            })
            .unwrap();
            let fine = run_stage(&StageSpec {
                solver: solver(rtol, Some(1e-5)),
                ..spec.clone()
            })
            .unwrap();
            assert_eq!(fast.solver, fine.summary.solver, "{name}: the same steps");
            for (key, pick, pick_summary) in KEYS {
                let grid = fine.trajectory.iter().map(pick).fold(0.0, f64::max);
                let got = pick_summary(&fast);
                let rel = (got - grid) / grid;
                // the grid misses a smooth peak by at most ~(5 µs / 0.1 s)² relative
                assert!(
                    (-1e-10..=1e-8).contains(&rel),
                    "{name} rtol {rtol:e}: {key} max {got} vs grid {grid} ({rel:.2e})"
                );
            }
        }
    }
}

/// Peaks that fall inside the partial step ending at an event (after the last accepted step,
/// before the event): the fast path must find them on that step's dense output. The family of
/// cases and quantities must contain such peaks, or the test proves nothing.
#[test]
fn a_peak_just_before_an_event_is_found() {
    let mut found = Vec::new();
    for (name, spec) in cases() {
        for rtol in [1e-6, 1e-8] {
            let spec = StageSpec {
                solver: solver(rtol, None),
                ..spec.clone()
            };
            let fast = stage_summary(&spec).unwrap();
            // the accepted steps' ends and the events, from the simulator itself
            let mut sim = StageSimulator::new(&spec).unwrap();
            let (mut step_ends, mut events) = (vec![0.0], Vec::new());
            loop {
                match sim.step().unwrap() {
                    StageStep::Sample(s) if s.kind == SampleKind::Step => step_ends.push(s.t_s),
                    StageStep::Event(e) => events.push(e.t_s),
                    StageStep::Done(_) => break,
                    _ => {}
                }
            }
            let fine = run_stage(&StageSpec {
                solver: solver(rtol, Some(1e-6)),
                ..spec.clone()
            })
            .unwrap();
            for (key, pick, pick_summary) in KEYS {
                let (t_peak, grid) = fine
                    .trajectory
                    .iter()
                    .map(|s| (s.t_s, pick(s)))
                    .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
                let Some(&t_event) = events.iter().find(|&&t| t >= t_peak) else {
                    continue;
                };
                let last_step = step_ends.iter().rev().find(|&&t| t <= t_peak).copied();
                let next_step = step_ends.iter().find(|&&t| t > t_peak).copied();
                let inside = last_step.is_some_and(|t0| t0 < t_peak)
                    && t_peak < t_event - 2e-6
                    && next_step.is_none_or(|t1| t1 > t_event);
                if !inside {
                    continue;
                }
                let got = pick_summary(&fast);
                let rel = (got - grid) / grid;
                assert!(
                    (-1e-12..=1e-9).contains(&rel),
                    "{name} rtol {rtol:e}: {key} peak at {t_peak} s before the event at \
                     {t_event} s: {got} vs {grid} ({rel:.2e})"
                );
                found.push(format!("{name} {rtol:e} {key}"));
            }
        }
    }
    assert!(!found.is_empty(), "no peak before an event in the family");
}

/// The maxima converge with the tolerance towards a tight reference.
#[test]
fn maxima_converge_with_rtol() {
    for (name, spec) in cases() {
        let at = |rtol: f64| {
            stage_summary(&StageSpec {
                solver: solver(rtol, None),
                ..spec.clone()
            })
            .unwrap()
        };
        let reference = at(1e-12);
        let (loose, tight) = (at(1e-7), at(1e-10));
        for (key, _, pick) in KEYS {
            let r = pick(&reference);
            let (e_loose, e_tight) = ((pick(&loose) - r).abs() / r, (pick(&tight) - r).abs() / r);
            assert!(
                e_tight <= e_loose.max(1e-9) && e_tight < 1e-7,
                "{name}: {key}: error {e_loose:.2e} at rtol 1e-7, {e_tight:.2e} at 1e-10"
            );
        }
    }
}
