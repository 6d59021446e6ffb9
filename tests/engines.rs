//! Every shipped example on both engines: the stage scenarios through `run_stage`, the wreck
//! jobs through the planner. The native engine must take diffsol's steps (same counts) and
//! agree with it to 1e-12 relative, and every stage example meets the agreement rule of
//! `mudpen_core::stage::agreement` at rtol 1e-6 and 1e-8 on both engines.

use std::path::Path;

use mudpen_core::planner::plan;
use mudpen_core::stage::{run_stage, Engine};
use mudpen_io::config::load_scenario;
use mudpen_io::wreck::load_wreck;

const REL: f64 = 1e-12;

fn close(a: f64, b: f64, scale: f64) -> bool {
    a == b || (a - b).abs() <= REL * a.abs().max(b.abs()).max(scale)
}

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

#[test]
fn stage_examples_agree_on_both_engines() {
    for ex in STAGE_EXAMPLES {
        let mut spec = load_scenario(Path::new(ex)).unwrap().spec.into_inner();
        spec.solver.engine = Engine::Diffsol;
        let d = run_stage(&spec).unwrap();
        spec.solver.engine = Engine::Native;
        let n = run_stage(&spec).unwrap();
        assert_eq!(d.outcome.stats, n.outcome.stats, "{ex}");
        assert_eq!(d.trajectory.len(), n.trajectory.len(), "{ex}");
        for (a, b) in d.trajectory.iter().zip(&n.trajectory) {
            let pairs = [
                (a.t_s, b.t_s),
                (a.state.xi_m, b.state.xi_m),
                (a.state.zeta_m, b.state.zeta_m),
                (a.state.theta_rad, b.state.theta_rad),
                (a.state.s_dot_m_s, b.state.s_dot_m_s),
                (a.state.q_rad_s, b.state.q_rad_s),
                (a.forces.p1_n, b.forces.p1_n),
                (a.pipe_torque_n_m, b.pipe_torque_n_m),
            ];
            for (x, y) in pairs {
                assert!(close(x, y, 1e-6), "{ex} at t = {}: {x} vs {y}", a.t_s);
            }
        }
        let (sd, sn) = (&d.summary, &n.summary);
        assert_eq!(sd.end_reason, sn.end_reason, "{ex}");
        for (x, y) in [
            (sd.theta_final_deg(), sn.theta_final_deg()),
            (sd.x_final_m, sn.x_final_m),
            (sd.v_xi_max_m_s, sn.v_xi_max_m_s),
            (sd.q_max_deg_s(), sn.q_max_deg_s()),
            (sd.p1_max_n, sn.p1_max_n),
            (sd.pipe_torque_max_n_m, sn.pipe_torque_max_n_m),
        ] {
            assert!(close(x, y, 1e-6), "{ex}: {x} vs {y}");
        }
    }
}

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
        assert_eq!(d.candidates, n.candidates, "{ex}: candidates");
        let (rd, rn) = (&d.report, &n.report);
        assert_eq!(rd.feasible, rn.feasible, "{ex}");
        assert_eq!(rd.schedule, rn.schedule, "{ex}: the same schedule");
        assert!(close(rd.bore_length_m, rn.bore_length_m, 1.0), "{ex}");
        assert!(close(rd.exit_error_m, rn.exit_error_m, 1.0), "{ex}");
        assert!(close(rd.max_dls_deg_30m, rn.max_dls_deg_30m, 1.0), "{ex}");
    }
}
