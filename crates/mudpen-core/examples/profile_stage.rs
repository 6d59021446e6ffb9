//! Runs the baseline stage's fast path (no output grid) N times at a tolerance, for profiling
//! with instruction counts, which a shared machine cannot disturb:
//!
//! ```sh
//! cargo build --release --example profile_stage
//! valgrind --tool=callgrind target/release/examples/profile_stage 1e-6 200
//! ```
//!
//! Arguments: `rtol` (default 1e-8; atol = rtol/100) and the repeat count (default 2000).
//! Wall-clock figures belong to the criterion benchmarks in `benches/`.
use mudpen_core::stage::*;
fn main() {
    let mut spec = StageSpec::paper_baseline();
    spec.solver.output_interval_s = None;
    let rtol: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(1e-8);
    spec.solver.rtol = rtol;
    spec.solver.atol = rtol * 1e-2;
    let n: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(2000);
    let mut acc = 0.0;
    let t0 = std::time::Instant::now();
    let mut s = None;
    for _ in 0..n {
        let r = stage_summary(&spec).unwrap();
        acc += r.theta_final_deg;
        s = Some(r);
    }
    let s = s.unwrap();
    println!(
        "rtol {rtol}: {:.2} us/stage; steps {} rhs {} events {} theta {:.10} (acc {acc})",
        t0.elapsed().as_secs_f64() * 1e6 / n as f64,
        s.solver.steps,
        s.solver.rhs_evals,
        s.solver.events,
        s.theta_final_deg
    );
}
