//! The quasi-static rotation model against the full inertial one (docs/model.md §13): with a
//! physical inertia (I_y = 3 kg·m²) and viscous rotation, I_y/c_q ≈ 1 ms against a stage of
//! about 1 s, so the inertia-free limit must agree closely. The bound asserted here is the
//! measured error, rounded up.

use mudpen_core::params::{PlateReaction, RotationModel};
use mudpen_core::soil::{Seabed, Soil};
use mudpen_core::stage::{stage_summary, SolverOptions, StageSpec};

fn spec(f: f64, soil: &str, alpha_div: f64) -> StageSpec {
    let mut s = StageSpec::paper_baseline();
    let c = &mut s.constants;
    c.pitch_inertia_kg_m2 = 3.0;
    c.rotation_viscosity_n_m_s_rad = 3000.0;
    c.c1_n_rad = 1000.0;
    c.plate_reaction = PlateReaction::Mobilised;
    c.winkler_modulus_pa_m = 1e6;
    s.propulsion_n = f;
    s.seabed = Seabed::uniform(Soil::preset(soil).unwrap());
    s.plate.guiding_angle_rad = std::f64::consts::PI / alpha_div;
    s.solver = SolverOptions {
        rtol: 1e-9,
        atol: 1e-11,
        output_interval_s: None,
        ..SolverOptions::default()
    };
    s
}

#[test]
fn quasi_static_rotation_matches_the_inertial_model() {
    let mut worst: f64 = 0.0;
    for (f, soil, a) in [
        (3000.0, "paper-a", 6.0),
        (2500.0, "paper-a", 6.0),
        (3500.0, "soft", 6.0),
        (3500.0, "hard", 6.0),
        (3000.0, "paper-a", 4.0),
        (3000.0, "paper-a", 10.0),
    ] {
        let full = stage_summary(&spec(f, soil, a)).unwrap();
        let mut qs = spec(f, soil, a);
        qs.constants.rotation_model = RotationModel::QuasiStatic;
        let quick = stage_summary(&qs).unwrap();
        let d_theta = (quick.theta_final_deg() - full.theta_final_deg()).abs();
        let d_x = (quick.x_final_m - full.x_final_m).abs() / full.x_final_m;
        eprintln!(
            "F {f} {soil} pi/{a}: theta {:.5} vs {:.5} deg (diff {d_theta:.2e}), x rel diff {d_x:.2e}; steps {} vs {}",
            quick.theta_final_deg(), full.theta_final_deg(), quick.solver.steps, full.solver.steps
        );
        worst = worst.max(d_theta);
        assert!(d_x < 5e-4, "x differs by {d_x:e}");
        assert!(
            quick.solver.steps * 3 < full.solver.steps,
            "the quasi-static model is not stiff"
        );
    }
    assert!(worst < 5e-4, "worst deflection difference {worst} deg");
}

#[test]
fn quasi_static_needs_viscosity_and_a_centred_cg() {
    let mut s = spec(3000.0, "paper-a", 6.0);
    s.constants.rotation_model = RotationModel::QuasiStatic;
    s.constants.cg_x_m = 0.01;
    assert_eq!(s.validate().unwrap_err().name, "bit.cg_x_m");
    s.constants.cg_x_m = 0.0;
    s.constants.rotation_viscosity_n_m_s_rad = 0.0;
    assert_eq!(
        s.validate().unwrap_err().name,
        "bit.rotation_viscosity_n_m_s_rad"
    );
}
