//! Runs one stage's fast path (no output grid) N times at a tolerance, for profiling with
//! instruction counts, which a shared machine cannot disturb:
//!
//! ```sh
//! cargo build --release --example profile_stage
//! valgrind --tool=callgrind target/release/examples/profile_stage 1e-6 200
//! valgrind --tool=callgrind target/release/examples/profile_stage 1e-6 200 examples/paper-baseline-calibrated.toml
//! ```
//!
//! Arguments: `rtol` (default 1e-8; atol = rtol/100), the repeat count (default 2000), a
//! scenario file (default, or `-`: the V1 baseline of docs/model.md §11), and the engine
//! (`native`, the default, or `diffsol`). Wall-clock figures belong to the criterion
//! benchmarks in `benches/`; the one printed here is for `tools/scipy_reference/back_to_back.py`.
use mudpen_core::stage::{stage_summary, StageSpec};
use mudpen_io::config::load_scenario;
use std::path::Path;

fn main() {
    let arg = |i: usize| std::env::args().nth(i);
    let rtol: f64 = arg(1).map(|s| s.parse().expect("rtol")).unwrap_or(1e-8);
    let n: usize = arg(2).map(|s| s.parse().expect("count")).unwrap_or(2000);
    let mut spec = match arg(3).filter(|p| p != "-") {
        Some(path) => match load_scenario(Path::new(&path)) {
            Ok(sc) => sc.spec.into_inner(),
            Err(e) => {
                eprintln!("{path}: {e}");
                std::process::exit(2);
            }
        },
        None => StageSpec::paper_baseline(),
    };
    if let Some(e) = arg(4) {
        spec.solver.engine = e.parse().unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2);
        });
    }
    spec.solver.output_interval_s = None;
    spec.solver.rtol = rtol;
    spec.solver.atol = rtol * 1e-2;
    let mut acc = 0.0;
    let t0 = std::time::Instant::now();
    let mut s = None;
    for _ in 0..n.max(1) {
        let r = stage_summary(&spec).expect("the stage runs");
        acc += r.theta_final_deg();
        s = Some(r);
    }
    let s = s.expect("at least one run");
    println!(
        "rtol {rtol}: {:.2} us/stage; steps {} rhs {} events {} theta {:.10} (acc {acc})",
        t0.elapsed().as_secs_f64() * 1e6 / n.max(1) as f64,
        s.solver.steps,
        s.solver.rhs_evals,
        s.solver.events,
        s.theta_final_deg()
    );
}
