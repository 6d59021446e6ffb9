//! Criterion benchmarks of the two engines on one stage's fast path (no output grid), in the
//! same run, and of the right-hand side alone:
//!
//! - `engine/{v1,calibrated}_rtol_1e-6/{native,diffsol}`: the V1 baseline and
//!   `examples/paper-baseline-calibrated.toml` at rtol 1e-6, atol 1e-8;
//! - `engine/v1_rtol_1e-8/{native,diffsol}`: the V1 baseline at the default tolerance;
//! - `rhs/{v1,calibrated}`: one right-hand-side call, averaged over the states of the stage's
//!   accepted steps (in their modes). The RHS bound of a stage is its RHS count times this.
//!
//! Solver counts are printed at start-up, per engine (the engines take different steps).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mudpen_core::stage::{
    stage_summary, Engine, RhsProbe, Sample, SampleKind, StageSimulator, StageSpec, StageStep,
};
use mudpen_io::config::load_scenario;
use std::hint::black_box;
use std::path::Path;

fn specs() -> Vec<(&'static str, StageSpec)> {
    let mut v1 = StageSpec::paper_baseline();
    v1.solver.output_interval_s = None;
    v1.solver.rtol = 1e-6;
    v1.solver.atol = 1e-8;
    let mut calibrated = load_scenario(Path::new("examples/paper-baseline-calibrated.toml"))
        .expect("calibrated baseline loads")
        .spec
        .into_inner();
    calibrated.solver = v1.solver;
    let mut v1_8 = StageSpec::paper_baseline();
    v1_8.solver.output_interval_s = None;
    vec![
        ("v1_rtol_1e-6", v1),
        ("calibrated_rtol_1e-6", calibrated),
        ("v1_rtol_1e-8", v1_8),
    ]
}

/// The states of a stage's accepted steps.
fn step_states(spec: &StageSpec) -> Vec<Sample> {
    let mut sim = StageSimulator::new(spec).expect("valid");
    let mut out = Vec::new();
    loop {
        match sim.step().expect("runs") {
            StageStep::Sample(s) if s.kind == SampleKind::Step => out.push(s),
            StageStep::Done(_) => return out,
            _ => {}
        }
    }
}

fn engines(c: &mut Criterion) {
    let mut g = c.benchmark_group("engine");
    for (name, spec) in specs() {
        for engine in [Engine::Native, Engine::Diffsol] {
            let mut s = spec.clone();
            s.solver.engine = engine;
            let sum = stage_summary(&s).expect("runs");
            eprintln!(
                "{name}/{}: {} steps, {} RHS evaluations, {} events, theta_final = {:.9} deg",
                engine.label(),
                sum.solver.steps,
                sum.solver.rhs_evals,
                sum.solver.events,
                sum.theta_final_deg()
            );
            g.bench_with_input(BenchmarkId::new(name, engine.label()), &s, |b, s| {
                b.iter(|| stage_summary(black_box(s)).unwrap())
            });
        }
    }
    g.finish();

    let mut g = c.benchmark_group("rhs");
    for (name, spec) in specs().into_iter().take(2) {
        let states = step_states(&spec);
        let probe = RhsProbe::new(&spec).expect("valid");
        g.throughput(Throughput::Elements(states.len() as u64));
        eprintln!("rhs/{name}: {} states per iteration", states.len());
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for s in &states {
                    acc += probe.rhs(black_box(s))[3];
                }
                acc
            })
        });
    }
    g.finish();
}

criterion_group!(benches, engines);
criterion_main!(benches);
