use mudpen_core::stage::{stage_summary, StageSpec};
use std::time::Instant;
fn main() {
    for (rtol, atol) in [(1e-6, 1e-8), (1e-6, 1e-10)] {
        let mut s = StageSpec::paper_baseline();
        s.solver.rtol = rtol; s.solver.atol = atol; s.solver.output_interval_s = None;
        let r = stage_summary(&s).unwrap();
        println!("rtol {rtol} atol {atol}: {} steps {} rhs {} events theta {:.7}", r.solver.steps, r.solver.rhs_evals, r.solver.events, r.theta_final_deg);
        let mut times = Vec::new();
        for _ in 0..7 {
            let n = 20000;
            let t0 = Instant::now();
            for _ in 0..n { std::hint::black_box(stage_summary(std::hint::black_box(&s)).unwrap()); }
            times.push(t0.elapsed().as_secs_f64() / n as f64 * 1e6);
        }
        times.sort_by(f64::total_cmp);
        println!("  median {:.2} us per stage (min {:.2})", times[3], times[0]);
    }
    // sensitivity command cost
    let t0 = Instant::now();
    let t = mudpen_core::sensitivity::sensitivities(&StageSpec::paper_baseline(), &Default::default()).unwrap();
    println!("sensitivities: {} stages in {:.1} ms", t.stages_run, t0.elapsed().as_secs_f64()*1e3);
}
