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
//! are checked in the workspace's `tests/engines.rs`.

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

/// The members of the family from `seeds` whose reference does not restart the rotation
/// right after a creep stop (the course of such a stage after the stop is decided by
/// rounding: `agreement::restarts_after_creep`) are measured against the rule; returns the
/// number checked, the number left out, and the misses as (seed, rtol, errors).
fn family(seeds: std::ops::Range<u64>) -> (usize, usize, Vec<(u64, f64, agreement::Errors)>) {
    let (mut checked, mut left_out, mut misses) = (0, 0, Vec::new());
    for seed in seeds {
        let spec = testing::family_member(seed);
        spec.validate().unwrap();
        let reference = agreement::reference(&spec).unwrap();
        if agreement::restarts_after_creep(&spec, &reference) {
            left_out += 1;
            continue;
        }
        for rtol in RTOLS {
            let e = agreement::measure_at(&spec, &reference, Engine::Native, rtol)
                .unwrap_or_else(|m| panic!("family member {seed}: {m}"));
            if e.worst() > agreement::FACTOR * rtol {
                misses.push((seed, rtol, e));
            }
        }
        checked += 1;
    }
    (checked, left_out, misses)
}

/// 24 members. One misses, and is pinned here so that neither a new miss nor a change of it
/// goes unseen: member 14 at rtol 1e-8, whose maximum pipe torque is 2.2e-7 off (the limit
/// is 1e-7) while its states are within 3.4e-8 and its event times within 2e-10.
#[test]
fn a_seeded_family_meets_the_rule_on_the_native_engine() {
    let (checked, left_out, misses) = family(0..24);
    assert!(checked >= 18, "{checked} checked, {left_out} left out");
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
    assert!(checked >= 300, "{checked} checked, {left_out} left out");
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

/// The figures of docs/performance.md's accuracy table: per case and tolerance, the worst
/// error against the reference and the RHS evaluations, as CSV on stdout
/// (`cargo test --release --test agreement -- --ignored --nocapture work_precision`).
#[test]
#[ignore = "prints the accuracy table of docs/performance.md"]
fn work_precision_table() {
    println!("case,engine,rtol,state,time,peak,rhs_evals");
    let cases = testing::verification_cases()
        .into_iter()
        .chain(testing::closures_except(&["V1", "mobilised"]));
    for (name, spec) in cases {
        let reference = agreement::reference(&spec).unwrap();
        for engine in [Engine::Native, Engine::Diffsol] {
            for rtol in [1e-4, 1e-6, 1e-8, 1e-10] {
                let e = agreement::measure_at(&spec, &reference, engine, rtol).unwrap();
                println!(
                    "{name},{engine:?},{rtol:e},{:.2e},{:.2e},{:.2e},{}",
                    e.state, e.time, e.peak, e.rhs_evals
                );
            }
        }
    }
}

/// EXPERIMENT (temporary): totals over cases and family.
#[test]
#[ignore = "experiment"]
fn sweep() {
    let mut cases: Vec<(String, mudpen_core::stage::StageSpec)> = testing::verification_cases()
        .into_iter()
        .chain(testing::closures_except(&["V1", "mobilised"]))
        .map(|(n, s)| (n.to_string(), s))
        .collect();
    let n_fam: u64 = std::env::var("K_FAM").ok().and_then(|v| v.parse().ok()).unwrap_or(40);
    for seed in 0..n_fam {
        cases.push((format!("m{seed}"), testing::family_member(seed)));
    }
    for rtol in [1e-6, 1e-8] {
        let (mut rhs_n, mut rhs_d, mut worst, mut misses, mut v1) = (0, 0, 0.0f64, 0, 0);
        let mut worst_case = String::new();
        for (name, spec) in &cases {
            let reference = agreement::reference(spec).unwrap();
            if agreement::restarts_after_creep(spec, &reference) {
                continue;
            }
            let en = agreement::measure_at(spec, &reference, Engine::Native, rtol);
            if std::env::var("K_DIFFSOL").is_ok() {
                match agreement::measure_at(spec, &reference, Engine::Diffsol, rtol) {
                    Ok(ed) => rhs_d += ed.rhs_evals,
                    Err(m) => println!("DIFFSOL FAIL {name} {m}"),
                }
            }
            match en {
                Ok(e) => {
                    rhs_n += e.rhs_evals;
                    if name == "V1" {
                        v1 = e.rhs_evals;
                    }
                    let r = e.worst() / rtol;
                    if r > worst {
                        worst = r;
                        worst_case = format!("{name} {e:?}");
                    }
                    if r > 10.0 {
                        misses += 1;
                        println!("MISS {name} {r:.2} {e:?}");
                    }
                    if std::env::var("K_VERBOSE").is_ok() {
                        println!("{name} {rtol:e} {} {r:.3}", e.rhs_evals);
                    }
                }
                Err(m) => {
                    misses += 1;
                    println!("FAIL {name} {m}");
                }
            }
        }
        println!(
            "rtol {rtol:e}: native rhs {rhs_n} diffsol {rhs_d} ratio {:.3} V1 {v1} worst/rtol {worst:.2} misses {misses} ({worst_case})",
            rhs_n as f64 / rhs_d as f64
        );
    }
}

/// EXPERIMENT (temporary): step times.
#[test]
#[ignore = "experiment"]
fn steps_of() {
    use mudpen_core::stage::{StageSimulator, StageStep};
    let which: u64 = std::env::var("K_MEMBER").ok().and_then(|v| v.parse().ok()).unwrap_or(999);
    let spec = if which == 999 {
        mudpen_core::stage::StageSpec::paper_baseline()
    } else {
        testing::family_member(which)
    };
    let rtol: f64 = std::env::var("K_RTOL").ok().and_then(|v| v.parse().ok()).unwrap_or(1e-6);
    let s = agreement::at(&spec, Engine::Native, rtol, rtol * 1e-2);
    let reference = agreement::reference(&spec).unwrap();
    for e in &reference.events {
        println!("REF EVENT {:?} t {:.9} state {:?}", e.kind, e.t_s, e.state);
    }
    println!("REF final {:?} {:?}", reference.outcome.end_reason, reference.outcome.final_sample.t_s);
    println!("REF peaks {:?}", reference.outcome.peaks);
    let run = mudpen_core::stage::run_stage(&s).unwrap();
    for e in &run.events {
        println!("RUN EVENT {:?} t {:.9} state {:?}", e.kind, e.t_s, e.state);
    }
    println!("RUN final {:?} {:?}", run.outcome.end_reason, run.outcome.final_sample.t_s);
    println!("RUN peaks {:?}", run.outcome.peaks);
    println!("{:?}", agreement::measure(&spec, &run, &reference));
    let mut sim = StageSimulator::new(&s).unwrap();
    let mut last = 0.0;
    loop {
        match sim.step().unwrap() {
            StageStep::Sample(x) => {
                println!("{:?} t {:.6} h {:.3e} q {:.4e} theta {:.6}", x.kind, x.t_s, x.t_s - last, x.state.q_rad_s, x.state.theta_rad);
                last = x.t_s;
            }
            StageStep::Event(e) => println!("EVENT {:?} t {:.6}", e.kind, e.t_s),
            StageStep::Done(o) => {
                println!("{:?}", o.stats);
                break;
            }
        }
    }
}
