//! Every shipped example on both engines: the stage scenarios through `run_stage`, the wreck
//! jobs through the planner. Every stage example meets the agreement rule of
//! `mudpen_core::stage::agreement` at rtol 1e-6 and 1e-8 on both engines, and at its own
//! settings the engines (which take different steps) see the same events and agree within
//! twice the rule's bound; every wreck job gets the same verdict from both.

use std::path::Path;

use mudpen_core::planner::plan;
use mudpen_core::stage::{run_stage, Engine};
use mudpen_io::config::load_scenario;
use mudpen_io::wreck::load_wreck;

#[test]
fn stage_examples_meet_the_agreement_rule() {
    use mudpen_core::stage::agreement;
    for ex in STAGE_EXAMPLES {
        let spec = load_scenario(Path::new(ex)).unwrap().spec.into_inner();
        for engine in [Engine::Native, Engine::Diffsol] {
            if let Err(m) = agreement::check(ex, &spec, engine, &[1e-6, 1e-8]) {
                panic!("{m}");
            }
        }
    }
}

const STAGE_EXAMPLES: [&str; 4] = [
    "examples/paper-baseline.toml",
    "examples/paper-baseline-calibrated.toml",
    "examples/layered-seabed.toml",
    "examples/geology-change.toml",
];

/// At the example's own solver settings: the same events and end reason on both engines, and
/// the summary within 2 × `agreement::FACTOR` × rtol relative (each engine is within the
/// rule's bound of the reference); the end time only where the stage has no creep stop.
#[test]
fn stage_examples_agree_on_both_engines() {
    use mudpen_core::stage::agreement::FACTOR;
    for ex in STAGE_EXAMPLES {
        let mut spec = load_scenario(Path::new(ex)).unwrap().spec.into_inner();
        spec.solver.engine = Engine::Diffsol;
        let d = run_stage(&spec).unwrap();
        spec.solver.engine = Engine::Native;
        let n = run_stage(&spec).unwrap();
        let kinds =
            |r: &mudpen_core::stage::StageRun| r.events.iter().map(|e| e.kind).collect::<Vec<_>>();
        assert_eq!(kinds(&d), kinds(&n), "{ex}");
        let (sd, sn) = (&d.summary, &n.summary);
        assert_eq!(sd.end_reason, sn.end_reason, "{ex}");
        let limit = 2.0 * FACTOR * spec.solver.rtol;
        let c = &spec.constants;
        let creep = c.rotation_viscosity_n_m_s_rad > 0.0
            || c.rotation_model == mudpen_core::params::RotationModel::QuasiStatic;
        let mut pairs = vec![
            ("theta_final", sd.theta_final_deg(), sn.theta_final_deg()),
            ("x_final", sd.x_final_m, sn.x_final_m),
            ("z_final", sd.z_final_m, sn.z_final_m),
            ("v_xi_max", sd.v_xi_max_m_s, sn.v_xi_max_m_s),
            ("q_max", sd.q_max_deg_s(), sn.q_max_deg_s()),
            ("p1_max", sd.p1_max_n, sn.p1_max_n),
            (
                "pipe_torque_max",
                sd.pipe_torque_max_n_m,
                sn.pipe_torque_max_n_m,
            ),
        ];
        // a stage that ends at a creep stop has an ill-conditioned end time (the rule checks
        // its state instead, see `stage::agreement`)
        if !creep {
            pairs.push(("t_end", sd.t_end_s, sn.t_end_s));
        }
        for (k, x, y) in pairs {
            let rel = (x - y).abs() / x.abs().max(y.abs()).max(f64::MIN_POSITIVE);
            assert!(rel <= limit, "{ex}: {k} {x} vs {y} ({rel:.2e})");
        }
    }
}

/// The same verdict from both engines on every shipped wreck job, and when both find the same
/// schedule, the same bore length, exit error and dogleg within 1e-4 (relative, or metres
/// and degrees below 1).
#[test]
fn wreck_plans_agree_on_both_engines() {
    for ex in [
        "examples/wreck-box-22m.toml",
        "examples/wreck-layered.toml",
        "examples/wreck-infeasible.toml",
    ] {
        let mut w = load_wreck(Path::new(ex)).unwrap().spec.into_inner();
        w.bore.solver.engine = Engine::Diffsol;
        let d = plan(&w).unwrap();
        w.bore.solver.engine = Engine::Native;
        let n = plan(&w).unwrap();
        let (rd, rn) = (&d.report, &n.report);
        assert_eq!(rd.feasible, rn.feasible, "{ex}");
        let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs()).max(1.0);
        if rd.schedule == rn.schedule {
            // the same schedule simulated on either engine: the same bore to the tolerance
            assert!(rel(rd.bore_length_m, rn.bore_length_m) < 1e-4, "{ex}");
            assert!(rel(rd.exit_error_m, rn.exit_error_m) < 1e-4, "{ex}");
            assert!(rel(rd.max_dls_deg_30m, rn.max_dls_deg_30m) < 1e-4, "{ex}");
        }
    }
}

/// docs/performance.md's work-precision figure (`docs/work_precision.svg`) and table, from
/// `docs/work_precision.csv` (written by mudpen-core's `work_precision_data`): per engine and
/// tolerance, the worst and the median error over the cases against the median RHS
/// evaluations, on log₁₀ axes; the table is printed as markdown.
/// `cargo test --release --test it -- --ignored engines::work_precision_figure --nocapture`
#[test]
#[ignore = "writes docs/work_precision.svg from docs/work_precision.csv"]
fn work_precision_figure() {
    use mudpen_io::figures::{line_chart, LineChart, Series};
    let csv = std::fs::read_to_string("docs/work_precision.csv").unwrap();
    // (engine, rtol) -> (errors, RHS evaluations, runs outside the rule's event sequences)
    type Cell = (Vec<f64>, Vec<usize>, usize);
    let mut cells: Vec<((String, f64), Cell)> = Vec::new();
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let key = (f[1].to_string(), f[2].parse::<f64>().unwrap());
        let i = match cells.iter().position(|(k, _)| *k == key) {
            Some(i) => i,
            None => {
                cells.push((key, (Vec::new(), Vec::new(), 0)));
                cells.len() - 1
            }
        };
        let cell = &mut cells[i].1;
        cell.1.push(f[7].parse().unwrap());
        match f[6].parse::<f64>() {
            Ok(worst) => cell.0.push(worst),
            Err(_) => cell.2 += 1,
        }
    }
    let mut series = Vec::new();
    println!(
        "| engine | rtol | worst error | median error | RHS evaluations: median (range) | left out |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: |");
    for engine in ["native", "diffsol"] {
        let (mut worst, mut median) = (Vec::new(), Vec::new());
        for ((e, rtol), (errors, rhs, out)) in &cells {
            if e != engine {
                continue;
            }
            let mut sorted = errors.clone();
            sorted.sort_by(f64::total_cmp);
            let w = sorted.last().copied().unwrap_or(f64::NAN);
            let m = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
            let mut rhs = rhs.clone();
            rhs.sort_unstable();
            let mid = rhs[rhs.len() / 2] as f64;
            let (lo, hi) = (rhs[0], rhs[rhs.len() - 1]);
            println!("| {engine} | {rtol:e} | {w:.1e} | {m:.1e} | {mid:.0} ({lo}-{hi}) | {out} |");
            worst.push((mid.log10(), w.log10()));
            median.push((mid.log10(), m.log10()));
        }
        series.push(Series::new(format!("{engine}, worst"), worst));
        series.push(Series::new(format!("{engine}, median"), median));
    }
    let svg = line_chart(&LineChart {
        title: "Error against a tight reference vs work (rtol 1e-4 to 1e-10)",
        x_label: "log10 median RHS evaluations per stage",
        y_label: "log10 error (relative)",
        series: &series,
        invert_y: false,
        equal_aspect: false,
    })
    .unwrap();
    std::fs::write("docs/work_precision.svg", svg).unwrap();
}
