//! A stage that leaves the model's validity ends with its own `end_reason`, at the crossing:
//! `surfaced` when G reaches the seabed from below, `deflection_limit` when |θ| reaches a right
//! angle (docs/model.md §7), never `equilibrium` with an absurd state. And a stiff constant
//! set fails naming the parameters behind its shortest time scale.

use mudpen_core::stage::{stage_summary, EndReason, Engine, StageSpec, MAX_DEFLECTION_RAD};
use mudpen_core::StageError;

fn fast(mut spec: StageSpec, engine: Engine) -> StageSpec {
    spec.solver.output_interval_s = None;
    spec.solver.engine = engine;
    spec
}

#[test]
fn a_bit_rising_through_the_seabed_ends_surfaced() {
    for engine in [Engine::Native, Engine::Diffsol] {
        // the stage plane tilted so that the bit's travel raises it: H = H0 − ζ
        let mut spec = fast(StageSpec::paper_baseline(), engine);
        spec.initial_depth_m = 0.05;
        spec.depth_gradient = [0.0, -1.0];
        let s = stage_summary(&spec).unwrap();
        assert_eq!(s.end_reason, EndReason::Surfaced, "{engine:?}: {s:?}");
        assert!(
            s.depth_final_m.abs() < 1e-9,
            "{engine:?}: {}",
            s.depth_final_m
        );
        assert!(
            s.z_final_m > 0.049 && s.z_final_m < 0.051,
            "{engine:?}: {}",
            s.z_final_m
        );
        // and starting on the seabed, it surfaces at the first step
        spec.initial_depth_m = 0.0;
        let s = stage_summary(&spec).unwrap();
        assert_eq!(s.end_reason, EndReason::Surfaced, "{engine:?} from H0 = 0");
    }
}

/// The largest propulsion the core allows (1 MN, [`mudpen_core::params::PROPULSION_N`]) ends
/// surfaced or at the deflection limit; beyond it the spec is refused before the solver starts
/// (it once ran 1e9 N to the same end).
#[test]
fn absurd_propulsion_never_ends_in_equilibrium() {
    for engine in [Engine::Native, Engine::Diffsol] {
        for f in [1e7, 1e9] {
            let mut spec = fast(StageSpec::paper_baseline(), engine);
            spec.propulsion_n = f;
            match stage_summary(&spec) {
                Err(StageError::Param(e)) => assert_eq!(e.name, "stage.propulsion_n"),
                other => panic!("{engine:?} F = {f}: expected a range error, got {other:?}"),
            }
        }
        let f = 1e6;
        let mut spec = fast(StageSpec::paper_baseline(), engine);
        spec.propulsion_n = f;
        match stage_summary(&spec) {
            Ok(s) => {
                assert!(
                    matches!(
                        s.end_reason,
                        EndReason::Surfaced | EndReason::DeflectionLimit
                    ),
                    "{engine:?} F = {f}: {}",
                    s.end_reason.label()
                );
                assert!(
                    s.theta_final_deg().abs() <= MAX_DEFLECTION_RAD.to_degrees() + 1e-6,
                    "{engine:?} F = {f}: θ = {}",
                    s.theta_final_deg()
                );
            }
            Err(e) => panic!("{engine:?} F = {f}: {e}"),
        }
    }
}

#[test]
fn a_stiff_constant_set_names_its_parameters() {
    for engine in [Engine::Native, Engine::Diffsol] {
        // An absurd stiffness is refused before the solver starts, naming the key and range.
        let mut absurd = fast(StageSpec::paper_baseline(), engine);
        absurd.constants.k3_n_m = 1e300;
        match stage_summary(&absurd) {
            Err(e @ StageError::Param(_)) => {
                let text = e.to_string();
                assert!(
                    text.contains("k3_n_m") && text.contains("[0, 1e8]"),
                    "{text}"
                );
            }
            other => panic!("{engine:?}: expected a range error, got {other:?}"),
        }
        // Within the ranges, the stiffest spring on the lightest bit (period ~0.2 ms) spends a
        // small step budget, and the failure names the parameters behind the time scale.
        let mut spec = fast(StageSpec::paper_baseline(), engine);
        spec.constants.k3_n_m = 1e8;
        spec.constants.mass_kg = 0.1;
        spec.solver.max_steps = 5;
        match stage_summary(&spec) {
            Err(e @ StageError::Stiff { .. }) => {
                let text = e.to_string();
                assert!(text.contains("bit.k3_n_m"), "{engine:?}: {text}");
            }
            other => panic!("{engine:?}: expected a stiff failure, got {other:?}"),
        }
    }
}
