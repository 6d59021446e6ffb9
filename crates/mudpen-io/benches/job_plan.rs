//! The shipped 6-wire job planned whole (issue 24, item 6: "a 6-wire job plans in ≤ 10 s on
//! two cores"): [`load_job`] once, then [`plan_job`] per iteration on the default rayon pool
//! (every wire planned alone in parallel, then judged among the bores before it, and the
//! covariances and separation factors of every pair).
//!
//! ```sh
//! cargo bench -p mudpen-io --bench job_plan
//! ```

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use mudpen_io::job::{load_job, plan_job};

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/job-barge/job.toml");
    let job = load_job(&path).expect("the example job loads");
    let plan = plan_job(&job).expect("the example job plans");
    assert!(plan.feasible, "the example job is feasible");
    eprintln!(
        "job-barge: {} wires, feasible {}, {} threads",
        plan.wires.len(),
        plan.feasible,
        rayon::current_num_threads()
    );
    let mut g = c.benchmark_group("job_plan");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    g.bench_function("job_barge_6_wires", |b| {
        b.iter(|| plan_job(black_box(&job)).expect("a plan"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
