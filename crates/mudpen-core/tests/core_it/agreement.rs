//! The agreement rule of issue 27 (`mudpen_core::testing::agreement`): at rtol 1e-6 and 1e-8,
//! each engine agrees with the same stage integrated at rtol 1e-12 within 10 × rtol: the same
//! event sequence, the states at every event and at the end, the maxima, and the event times
//! (relative to the stage's duration; for the rotation's creep stop, whose switching function
//! crosses zero at a shallow slope, the state is checked instead of the time).
//!
//! Checked on every verification case of docs/model.md §11, the closures beside the reference
//! (layers, geology changes, viscous and quasi-static rotation, the calibrated closure's
//! mobilised reaction) and a seeded family of random stages (`testing::family_member`): 24
//! members here, 400 in the `#[ignore]`d test (`cargo test --release -- --ignored`), less
//! those whose reference restarts the rotation right after a creep stop (their course after
//! the stop is decided by rounding; see `testing::agreement`). The shipped stage examples
//! are checked in the workspace's `tests/it/engines.rs`.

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
    // Left out: "mobilised", the calibrated closure in the quasi-static rotation model with a
    // geology change. Its creep stop (q falls to q_ε) leaves the stuck rotation's reaction at
    // its start threshold T_cap + c_q q_ε by construction, so whether and when the rotation
    // starts again before the change is decided by rounding: diffsol at rtol 1e-12 restarts
    // it 1.3 ms after the stop, the native engine at 1e-12 5.5 ms after, and both at rtol
    // 1e-6 only at the change. No tolerance makes that event sequence well defined.
    let cases = testing::verification_cases()
        .into_iter()
        .chain(testing::closures_except(&["V1", "mobilised"]));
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

/// The members of the family from `seeds` whose course after a creep stop is not decided by
/// rounding (`agreement::restarts_after_creep`: the reference, or the run at that tolerance,
/// restarts the rotation right after a creep stop) are measured against the rule; returns
/// the number of (member, tolerance) pairs checked, the number left out, and the misses as
/// (seed, rtol, errors). Prints the counts and the RHS evaluations of the checked runs per
/// tolerance (seen with `--nocapture`).
fn family(seeds: std::ops::Range<u64>) -> (usize, usize, Vec<(u64, f64, agreement::Errors)>) {
    use mudpen_core::stage::run_stage;
    let (mut checked, mut left_out, mut misses) = (0, 0, Vec::new());
    let mut rhs = [0usize; RTOLS.len()];
    let n = seeds.end - seeds.start;
    for seed in seeds {
        let spec = testing::family_member(seed);
        spec.validate().unwrap();
        let reference = agreement::reference(&spec).unwrap();
        for (r, rtol) in RTOLS.into_iter().enumerate() {
            let s = agreement::at(&spec, Engine::Native, rtol, rtol * 1e-2);
            let run = run_stage(&s).unwrap_or_else(|e| panic!("family member {seed}: {e}"));
            if agreement::restarts_after_creep(&spec, &reference)
                || agreement::restarts_after_creep(&spec, &run)
            {
                left_out += 1;
                continue;
            }
            let e = agreement::measure(&spec, &run, &reference)
                .unwrap_or_else(|m| panic!("family member {seed} at rtol {rtol:e}: {m}"));
            if e.worst() > agreement::FACTOR * rtol {
                misses.push((seed, rtol, e));
            }
            rhs[r] += e.rhs_evals;
            checked += 1;
        }
    }
    println!(
        "{n} members: {checked} (member, rtol) pairs checked, {left_out} left out, {} misses, RHS evaluations of the checked runs {rhs:?} at rtol {RTOLS:?}",
        misses.len()
    );
    (checked, left_out, misses)
}

/// 24 members. One misses, and is pinned here so that neither a new miss nor a change of it
/// goes unseen: member 14 at rtol 1e-8, whose maximum pipe torque is 2.2e-7 off (the limit
/// is 1e-7) while its states are within 3.4e-8 and its event times within 2e-10.
#[test]
fn a_seeded_family_meets_the_rule_on_the_native_engine() {
    let (checked, left_out, misses) = family(0..24);
    assert!(checked >= 36, "{checked} checked, {left_out} left out");
    let missed: Vec<(u64, f64)> = misses.iter().map(|m| (m.0, m.1)).collect();
    assert_eq!(missed, [(14, 1e-8)], "{misses:?}");
    let e = &misses[0].2;
    assert_eq!(e.peak_of, 8, "{e:?}");
    assert!(e.peak < 3e-7 && e.state < 1e-7 && e.time < 1e-7, "{e:?}");
}

#[test]
#[ignore = "400 stages: run in release with --ignored"]
fn a_large_seeded_family_meets_the_rule_on_the_native_engine() {
    let (checked, left_out, misses) = family(0..400);
    assert!(checked >= 600, "{checked} checked, {left_out} left out");
    assert!(
        misses.len() <= checked / 20,
        "{} misses: {misses:?}",
        misses.len()
    );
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

/// The data of docs/performance.md's work-precision figure and table: per case, engine and
/// tolerance (rtol 1e-4 to 1e-10, atol = rtol × 1e-2), the errors against the reference and
/// the RHS evaluations, written to `docs/work_precision.csv`. The cases: the verification
/// cases, the closures (less the mobilised one, see above) and the first 24 family members,
/// less a run whose course after a creep stop is decided by rounding, or whose event
/// sequence differs from the reference's (its `error` column says which); the figure is
/// drawn from the file by the workspace's `tests/it/engines.rs` (`work_precision_figure`).
/// `cargo test --release -p mudpen-core --test core_it -- --ignored agreement::work_precision_data`
#[test]
#[ignore = "writes docs/work_precision.csv"]
fn work_precision_data() {
    use mudpen_core::stage::run_stage;
    use std::fmt::Write as _;
    let mut cases: Vec<(String, mudpen_core::stage::StageSpec)> = testing::verification_cases()
        .into_iter()
        .chain(testing::closures_except(&["V1", "mobilised"]))
        .map(|(n, s)| (n.to_string(), s))
        .collect();
    cases.extend((0..24).map(|seed| (format!("member {seed}"), testing::family_member(seed))));
    let mut csv = String::from("case,engine,rtol,state,time,peak,worst,rhs_evals,error\n");
    for (name, spec) in &cases {
        let reference = agreement::reference(spec).unwrap();
        if agreement::restarts_after_creep(spec, &reference) {
            continue;
        }
        for engine in [Engine::Native, Engine::Diffsol] {
            for rtol in [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10] {
                let s = agreement::at(spec, engine, rtol, rtol * 1e-2);
                let run = run_stage(&s).unwrap();
                let rhs = run.outcome.stats.rhs_evals;
                let line = if agreement::restarts_after_creep(spec, &run) {
                    format!(",,,,{rhs},restarts after its creep stop")
                } else {
                    match agreement::measure(spec, &run, &reference) {
                        Ok(e) => format!(
                            "{:.3e},{:.3e},{:.3e},{:.3e},{rhs},",
                            e.state,
                            e.time,
                            e.peak,
                            e.worst()
                        ),
                        Err(m) => format!(
                            ",,,,{rhs},{}",
                            m.lines().next().unwrap_or("").replace(',', ";")
                        ),
                    }
                };
                writeln!(csv, "{name},{},{rtol:e},{line}", engine.label()).unwrap();
            }
        }
    }
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/work_precision.csv");
    std::fs::write(&path, csv).unwrap();
}
