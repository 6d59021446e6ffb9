//! Criterion benchmark of stage ensembles: 1000 samples of `examples/ensemble-stage.toml`
//! (the paper's baseline stage with C, φ and γ uncertain), at 1 and 2 worker threads.
//!
//! - `ensemble/stage_1000_samples/T`: the rows of samples 0..1000 (draws, stage simulation on
//!   the fast path, row text), computed on a rayon pool of T threads, as `mudpen ensemble`
//!   computes one chunk; throughput is reported in samples per second.
//!
//! - `ensemble/job_barge_4_sites/2`: the rows of sites 0..4 of `examples/job-barge/ensemble.toml`
//!   (each site: six wires drilled with the surveyed closed loop, again with learning across
//!   wires, and planned on the drawn seabed for the oracle), on a pool of 2 threads. Sites
//!   differ in cost, so 50 times its median only estimates a run of 200 sites on two cores
//!   (docs/job.md gives both).
//!
//! File output and the summary passes are not included; the end-to-end figure (10⁶ samples
//! with `samples.csv` and `summary.json`) is the ignored test `measure_stage_throughput` in
//! `tests/it/ensemble.rs`.

use std::path::Path;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mudpen_io::ensemble::PreparedEnsemble;
use rayon::prelude::*;

const SAMPLES: u64 = 1000;

/// A rayon pool of `threads` worker threads.
fn pool_of(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// The rows of samples 0..`n` under seed 1, computed on `pool` as `mudpen ensemble` computes
/// one chunk.
fn rows_on(pool: &rayon::ThreadPool, prepared: &PreparedEnsemble, n: u64) -> Vec<String> {
    pool.install(|| (0..n).into_par_iter().map(|i| prepared.row(1, i)).collect())
}

fn ensemble(c: &mut Criterion) {
    let prepared =
        PreparedEnsemble::load(Path::new("examples/ensemble-stage.toml")).expect("example loads");
    let mut g = c.benchmark_group("ensemble/stage_1000_samples");
    g.throughput(Throughput::Elements(SAMPLES));
    g.sample_size(10);
    for threads in [1usize, 2] {
        let pool = pool_of(threads);
        g.bench_with_input(BenchmarkId::from_parameter(threads), &threads, |b, _| {
            b.iter(|| rows_on(&pool, &prepared, SAMPLES))
        });
    }
    g.finish();
}

/// Sites 0..4 of the example job's ensemble on two threads.
fn job_ensemble(c: &mut Criterion) {
    const SITES: u64 = 4;
    let prepared = PreparedEnsemble::load(Path::new("examples/job-barge/ensemble.toml"))
        .expect("example loads");
    let pool = pool_of(2);
    let mut g = c.benchmark_group("ensemble/job_barge_4_sites");
    g.throughput(Throughput::Elements(SITES));
    g.sample_size(10)
        .measurement_time(std::time::Duration::from_secs(60));
    g.bench_with_input(BenchmarkId::from_parameter(2), &2, |b, _| {
        b.iter(|| rows_on(&pool, &prepared, SITES))
    });
    g.finish();
}

criterion_group!(benches, ensemble, job_ensemble);
criterion_main!(benches);
