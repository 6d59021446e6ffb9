//! Criterion benchmark of the threading planner on the generated family of crossings
//! (`mudpen_core::crossing`): one benchmark per crossing, `planner/feasible/SEED` and
//! `planner/infeasible/SEED`, each the wall-clock time of one `plan` call (the search, the
//! dense judge of its choice and the certificate).
//!
//! The family's plan-time median and p95 are the median and the 95th percentile of these
//! per-crossing medians. Select fewer crossings with criterion's filter, e.g.
//! `cargo bench --bench planner -- planner/feasible/1`. The success rate and the stage-count
//! gap come from the ignored test `generated_family_full` in `tests/it/wreck.rs`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mudpen_core::crossing::{generate, GeneratorOptions, SeabedKind};
use mudpen_core::planner::plan;
use mudpen_io::wreck::load_wreck;

/// Crossings per kind in the benchmark (the family's first seeds of each kind).
const FEASIBLE: u64 = 24;
const INFEASIBLE: u64 = 8;

fn options(feasible: bool) -> Vec<GeneratorOptions> {
    let shipped = load_wreck(Path::new("examples/wreck-box-22m.toml"))
        .expect("the box example loads")
        .spec
        .into_inner()
        .bore;
    let mut out = Vec::new();
    for seabed in [SeabedKind::Uniform, SeabedKind::Layered] {
        out.push(GeneratorOptions::v1(seabed, feasible));
        out.push(GeneratorOptions {
            constants: shipped.constants,
            plate: shipped.plate,
            ..GeneratorOptions::v1(seabed, feasible)
        });
    }
    out
}

fn planner(c: &mut Criterion) {
    let mut g = c.benchmark_group("planner");
    g.sample_size(10);
    for (kind, feasible, seeds) in [
        ("feasible", true, 0..FEASIBLE),
        ("infeasible", false, 1000..1000 + INFEASIBLE),
    ] {
        let opts = options(feasible);
        for seed in seeds {
            let o = &opts[(seed % opts.len() as u64) as usize];
            let crossing = generate(seed, o).expect("a crossing");
            g.bench_with_input(BenchmarkId::new(kind, seed), &crossing.wreck, |b, w| {
                b.iter(|| plan(w).expect("plans"))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, planner);
criterion_main!(benches);
