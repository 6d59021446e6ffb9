//! The agreement rule of issue 27 (`mudpen_core::testing::agreement`): at rtol 1e-6 and 1e-8,
//! each engine agrees with the same stage integrated at rtol 1e-12 within 10 × rtol: the same
//! event sequence, the states at every event and at the end, the maxima, and the event times
//! (relative to the stage's duration; for the rotation's creep stop, whose switching function
//! crosses zero at a shallow slope, the state is checked instead of the time).
//!
//! Checked on every verification case of docs/model.md §11, the closures beside the reference
//! (layers, geology changes, viscous and quasi-static rotation, the calibrated closure's
//! mobilised reaction) and a seeded family of random stages (`testing::family_member`): 24
//! members here, 400 in the `#[ignore]`d test (`cargo test --release -- --ignored`). The
//! shipped stage examples are checked in the workspace's `tests/engines.rs`.

use mudpen_core::stage::Engine;
use mudpen_core::testing::{self, agreement};

const RTOLS: [f64; 2] = [1e-6, 1e-8];

fn assert_rule(name: &str, spec: &mudpen_core::stage::StageSpec, engine: Engine) {
    spec.validate().unwrap();
    if let Err(m) = agreement::check(name, spec, engine, &RTOLS) {
        panic!("{m}");
    }
}

#[test]
fn verification_cases_and_closures_meet_the_rule_on_the_native_engine() {
    let cases = testing::verification_cases()
        .into_iter()
        .chain(testing::closures_except(&["V1"]));
    for (name, spec) in cases {
        assert_rule(name, &spec, Engine::Native);
    }
}

#[test]
fn verification_cases_meet_the_rule_on_diffsol() {
    for (name, spec) in testing::verification_cases() {
        assert_rule(name, &spec, Engine::Diffsol);
    }
}

#[test]
fn a_seeded_family_meets_the_rule_on_the_native_engine() {
    for seed in 0..24 {
        let spec = testing::family_member(seed);
        assert_rule(&format!("family member {seed}"), &spec, Engine::Native);
    }
}

#[test]
#[ignore = "400 stages: run in release with --ignored"]
fn a_large_seeded_family_meets_the_rule_on_the_native_engine() {
    for seed in 0..400 {
        let spec = testing::family_member(seed);
        assert_rule(&format!("family member {seed}"), &spec, Engine::Native);
    }
}

/// The rule can fail: a run at rtol 1e-3 is measured against the reference and misses the
/// 1e-6 limit on V1 (the measure is not blind to a loose answer).
#[test]
fn a_loose_run_misses_the_rule() {
    let spec = mudpen_core::stage::StageSpec::paper_baseline();
    let reference = agreement::reference(&spec).unwrap();
    let e = agreement::measure_at(&spec, &reference, Engine::Native, 1e-3).unwrap();
    assert!(e.worst() > agreement::FACTOR * 1e-6, "{e:?}");
}

#[test]
#[ignore]
fn debug_case() {
    use mudpen_core::stage::run_stage;
    let want = std::env::var("CASE").unwrap();
    let spec = testing::verification_cases()
        .into_iter()
        .chain(testing::closures())
        .find(|(n, _)| *n == want)
        .map(|x| x.1)
        .unwrap_or_else(|| testing::family_member(want.parse().unwrap()));
    for engine in [Engine::Native, Engine::Diffsol] {
        for rtol in [1e-6, 1e-8, 1e-12] {
            for dt in [None, Some(1e-5)] {
                let mut s = agreement::at(&spec, engine, rtol, rtol * 1e-2);
                s.solver.output_interval_s = dt;
                let r = run_stage(&s).unwrap();
                println!("{engine:?} {rtol:e} {dt:?} {:?}", r.outcome.peaks);
            }
        }
    }
    if let Ok(w) = std::env::var("WINDOW") {
        let w: Vec<f64> = w.split(',').map(|x| x.parse().unwrap()).collect();
        for rtol in [1e-8, 1e-12] {
            let mut s = agreement::at(&spec, Engine::Native, rtol, rtol * 1e-2);
            s.solver.output_interval_s = Some(w[2]);
            let r = run_stage(&s).unwrap();
            let c = &spec.constants;
            let mut best = f64::NEG_INFINITY;
            for x in r.trajectory.iter().filter(|x| x.t_s >= w[0] && x.t_s <= w[1]) {
                let g = x.resisting_torque_n_m.abs() - x.rotation_capacity_n_m;
                let g = g - c.rotation_viscosity_n_m_s_rad * c.creep_rate_rad_s;
                if g > best {
                    best = g;
                    println!("{rtol:e} t {} g {g:e} cap {}", x.t_s, x.rotation_capacity_n_m);
                }
            }
        }
    }
    for rtol in [1e-6, 1e-8, 1e-12] {
        let r = run_stage(&agreement::at(&spec, Engine::Native, rtol, rtol * 1e-2)).unwrap();
        for e in &r.events {
            println!("{rtol:e} {} {:?}", e.t_s, e.kind);
        }
    }
}
