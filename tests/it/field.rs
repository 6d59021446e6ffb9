//! The field-job families ([`mudpen_core::field`]): the closed loop, with and without
//! learning, against the oracle, on generated crossings in an uncertain seabed.
//!
//! The full measurement (docs/ensemble.md, "Field jobs") is the ignored test:
//!
//! ```text
//! cargo test --release --test it field:: -- --ignored --nocapture
//! ```
//!
//! `FIELD_JOBS`, `FIELD_SAMPLES` and `FIELD_VARIANTS` (`layered,stiff`) override its 20 jobs
//! of 50 samples per variant. Every job uses the shipped calibrated constants and plate (those
//! of `examples/wreck-box-22m.toml`).

use std::path::Path;

use mudpen_core::field::{default_loop, field_job, run_sample, FieldJob, FieldTally, FieldVariant};
use mudpen_core::params::{BitConstants, GuidingPlate};
use rayon::prelude::*;

/// The shipped calibrated constants and plate.
fn shipped() -> (BitConstants, GuidingPlate) {
    let w = mudpen_io::wreck::load_wreck(Path::new("examples/wreck-box-22m.toml")).unwrap();
    let b = w.spec.into_inner().bore;
    (b.constants, b.plate)
}

/// The family seed of every measurement.
const SEED: u64 = 1;

fn env_or(key: &str, default: u64) -> u64 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Runs `samples` samples of each of `jobs` jobs of `variant`, printing one line per job and
/// the family's totals; returns the per-job tallies.
fn measure(variant: FieldVariant, jobs: u64, samples: u64) -> Vec<(FieldJob, FieldTally)> {
    let (c, p) = shipped();
    let verbose = std::env::var("FIELD_VERBOSE").is_ok();
    let out: Vec<(FieldJob, FieldTally)> = (0..jobs)
        .into_par_iter()
        .map(|j| {
            let job = field_job(j, variant, &c, &p).unwrap();
            let cfg = default_loop(job.wreck().search);
            let tallies: Vec<FieldTally> = (0..samples)
                .into_par_iter()
                .map(|i| {
                    let s = run_sample(&job, &cfg, SEED + j, i).unwrap();
                    if verbose && !(s.closed.success && s.learning.success) {
                        let c: Vec<f64> = s.layers.iter().map(|l| l.soil.cohesion_pa / 1e3).collect();
                        println!(
                            "  {} job {j} sample {i}: C {c:.1?} kPa oracle {} closed {} ({} st, {} replans) {:?} learning {} ({} st, {} replans) k {:.3?} {:?}",
                            variant.name(),
                            s.oracle.success,
                            s.closed.success,
                            s.closed.stages,
                            s.closed.replans,
                            s.closed_violations,
                            s.learning.success,
                            s.learning.stages,
                            s.learning.replans,
                            s.factors,
                            s.learning_violations,
                        );
                    }
                    let mut t = FieldTally::default();
                    t.add(&s);
                    t
                })
                .collect();
            let mut t = FieldTally::default();
            tallies.iter().for_each(|x| t.merge(x));
            (job, t)
        })
        .collect();
    let mut all = FieldTally::default();
    for (j, (job, t)) in out.iter().enumerate() {
        println!(
            "{} job {j:2} (crossing {:>20}, {} draws, {:2} stages): oracle {:2}/{} closed {:2} ({:5.1} %) learning {:2} ({:5.1} %) discordant +{} -{}",
            variant.name(),
            job.crossing.seed,
            job.draws,
            job.schedule.len(),
            t.oracle,
            t.samples,
            t.closed,
            100.0 * t.of_oracle(t.closed),
            t.learning,
            100.0 * t.of_oracle(t.learning),
            t.learning_only,
            t.closed_only,
        );
        all.merge(t);
    }
    let min = |f: &dyn Fn(&FieldTally) -> u64| {
        out.iter()
            .map(|(_, t)| t.of_oracle(f(t)))
            .fold(f64::INFINITY, f64::min)
    };
    println!(
        "{} family: {} jobs x {samples}: oracle {}/{} closed {} ({:.1} % of oracle, job min {:.1} %) learning {} ({:.1} %, job min {:.1} %); learning +{} -{} McNemar p = {:.3}",
        variant.name(),
        out.len(),
        all.oracle,
        all.samples,
        all.closed,
        100.0 * all.of_oracle(all.closed),
        100.0 * min(&|t| t.closed),
        all.learning,
        100.0 * all.of_oracle(all.learning),
        100.0 * min(&|t| t.learning),
        all.learning_only,
        all.closed_only,
        all.mcnemar_p(),
    );
    out
}

/// The full family measurement (release: about an hour of CPU per variant).
#[test]
#[ignore]
fn field_family_against_the_oracle() {
    let jobs = env_or("FIELD_JOBS", 20);
    let samples = env_or("FIELD_SAMPLES", 50);
    let variants = std::env::var("FIELD_VARIANTS").unwrap_or_else(|_| "layered,stiff".into());
    for v in variants.split(',') {
        let variant = match v {
            "layered" => FieldVariant::Layered,
            "stiff" => FieldVariant::Stiff,
            other => panic!("FIELD_VARIANTS: unknown variant {other:?}"),
        };
        measure(variant, jobs, samples);
    }
}

/// Same seed, same stiff job; its nominal plan threads the 50 kPa clay it was generated on.
#[test]
fn stiff_jobs_are_seeded_and_plannable() {
    let (c, p) = shipped();
    for seed in 0..2 {
        let a = field_job(seed, FieldVariant::Stiff, &c, &p).unwrap();
        assert_eq!(a, field_job(seed, FieldVariant::Stiff, &c, &p).unwrap());
        let layers = &a.wreck().bore.layers;
        assert_eq!(layers.len(), 1);
        assert_eq!(layers[0].soil.cohesion_pa, 50_000.0);
        let run = mudpen_core::bore::run_bore(
            &a.wreck().bore,
            &a.schedule,
            mudpen_core::bore::Detail::Stations,
        )
        .unwrap();
        let r = mudpen_core::planner::BoreReport::assess(a.wreck(), a.schedule.clone(), run);
        assert!(r.feasible, "seed {seed}: {}", r.reason);
    }
}

/// On stiff jobs drilled in a clay 30 % weaker or 30 % stronger than the nominal one (its
/// cohesion scaled, nothing else), the loop with learning learns the strength factor on the
/// right side of 1, by more than 0.06 (the passive stress at 1-3 m depth scales by
/// 0.76-0.82 or 1.18-1.24).
#[test]
fn learning_finds_the_clay_weaker_or_stronger() {
    use mudpen_core::ensemble::job_loop;
    use mudpen_core::planner::ValidWreckSpec;
    use mudpen_core::seed::SplitMix64;
    use mudpen_core::stats::standard_normal;
    let (c, p) = shipped();
    for seed in 0..2 {
        let job = field_job(seed, FieldVariant::Stiff, &c, &p).unwrap();
        let cfg = default_loop(job.wreck().search);
        for scale in [0.7, 1.3f64] {
            let mut truth = job.wreck().clone();
            truth.bore.layers[0].soil.cohesion_pa *= scale;
            let truth = ValidWreckSpec::new(truth).unwrap();
            let mut n = SplitMix64(seed + 11);
            let t = job_loop(&truth, job.wreck(), &job.schedule, &cfg, true, &mut || {
                standard_normal(&mut n)
            })
            .unwrap();
            let k = t.factors.expect("steers were observed").factors[0];
            assert!(
                (k - 1.0).signum() == (scale - 1.0).signum() && (k - 1.0).abs() > 0.06,
                "seed {seed}, C x {scale}: k = {k}"
            );
        }
    }
}
