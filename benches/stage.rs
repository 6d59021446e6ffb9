//! Criterion benchmarks of one steering stage (the paper's baseline, V1 constants).
//!
//! - `stage/summary_only`: the fast path used by planners and ensembles (no output grid);
//! - `stage/summary_only_rtol_1e-6`: the same at rtol 1e-6 (scipy RK45's comparison point);
//! - `stage/recorded_1ms`: the `mudpen run` path with a 1 ms output grid and a stored
//!   trajectory;
//! - `stage/calibrated_rtol_1e-6`: `examples/paper-baseline-calibrated.toml`, the baseline
//!   stage with the shipped calibrated constants (mobilised plate reaction, quasi-static
//!   viscous rotation, general soil-scaling exponents), on the fast path at rtol 1e-6.
//!
//! Solver counts per stage (steps, RHS evaluations, events) are printed once at start-up.

use criterion::{criterion_group, criterion_main, Criterion};
use mudpen_core::stage::{run_stage, stage_summary, StageSpec};
use mudpen_io::config::load_scenario;
use std::hint::black_box;
use std::path::Path;

fn stage(c: &mut Criterion) {
    let mut fast = StageSpec::paper_baseline();
    fast.solver.output_interval_s = None;
    let s = stage_summary(&fast).expect("baseline runs");
    eprintln!(
        "baseline stage: {} steps, {} RHS evaluations, {} events, theta_final = {:.4} deg",
        s.solver.steps,
        s.solver.rhs_evals,
        s.solver.events,
        s.theta_final_deg()
    );
    let mut loose = fast.clone();
    loose.solver.rtol = 1e-6;
    loose.solver.atol = 1e-8;
    let s6 = stage_summary(&loose).expect("baseline runs");
    eprintln!(
        "baseline stage at rtol 1e-6: {} steps, {} RHS evaluations, {} events, theta_final = {:.6} deg",
        s6.solver.steps, s6.solver.rhs_evals, s6.solver.events, s6.theta_final_deg()
    );
    let mut calibrated = load_scenario(Path::new("examples/paper-baseline-calibrated.toml"))
        .expect("calibrated baseline loads")
        .spec
        .into_inner();
    calibrated.solver = loose.solver;
    let sc = stage_summary(&calibrated).expect("calibrated baseline runs");
    eprintln!(
        "calibrated baseline at rtol 1e-6: {} steps, {} RHS evaluations, {} events, theta_final = {:.6} deg",
        sc.solver.steps, sc.solver.rhs_evals, sc.solver.events, sc.theta_final_deg()
    );
    let recorded = StageSpec::paper_baseline();
    let mut g = c.benchmark_group("stage");
    g.bench_function("summary_only", |b| {
        b.iter(|| stage_summary(black_box(&fast)).unwrap())
    });
    g.bench_function("summary_only_rtol_1e-6", |b| {
        b.iter(|| stage_summary(black_box(&loose)).unwrap())
    });
    g.bench_function("calibrated_rtol_1e-6", |b| {
        b.iter(|| stage_summary(black_box(&calibrated)).unwrap())
    });
    g.bench_function("recorded_1ms", |b| {
        b.iter(|| run_stage(black_box(&recorded)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, stage);
criterion_main!(benches);
