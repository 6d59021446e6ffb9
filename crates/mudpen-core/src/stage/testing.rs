//! Test support: the stage specs and the seeded uniform generator that the stage engine's
//! tests share (the unit tests of `stage::model` and of the reduced phase, and the
//! integration tests `tests/core_it/engines.rs` and `tests/alloc.rs`), written once.
//!
//! Built for the crate's own unit tests, and behind the `testing` feature, which the crate's
//! integration tests enable through a dev-dependency on the crate itself. It is not part of
//! the API otherwise.

pub use super::agreement;
use crate::params::{BitConstants, PipeLaw, PlateReaction, RotationModel, TorqueMode};
use crate::seed::splitmix64;
use crate::soil::{Layer, PassiveCoefficient, Seabed, Soil};
use crate::stage::StageSpec;
use crate::stats::unit_f64;

/// A preset soil by name.
fn preset(name: &str) -> Soil {
    Soil::preset(name).expect("a preset soil")
}

/// Two layers: soft soil over paper-a soil from 1.04 m down (the V1 stage starts at 1 m, in
/// the soft layer, and crosses into the other).
pub fn layered_seabed() -> Seabed {
    Seabed {
        layers: vec![
            Layer {
                top_depth_m: 0.0,
                soil: preset("soft"),
            },
            Layer {
                top_depth_m: 1.04,
                soil: preset("paper-a"),
            },
        ],
        changes: Vec::new(),
    }
}

/// The V1 baseline and the closures beside the reference, by name, in this order:
/// - `V1`: [`StageSpec::paper_baseline`];
/// - `layered`: V1 on [`layered_seabed`];
/// - `geology change`: V1 on paper-a soil that turns soft at 0.5 s;
/// - `viscous`: V1 with viscous rotation (c_q = 50 N·m·s/rad, q_ε = 1e-3 rad/s);
/// - `quasi-static`: the viscous one in the quasi-static rotation model (CG at G);
/// - `mobilised`: the quasi-static one with the shipped calibration's closure: the mobilised
///   plate reaction (k_s = 1.3e6 Pa/m), general exponents (n4, n5, n_M, n_q, n_ks) = (0.67,
///   0.68, 1.01, 0.3, 0.98), and the layered seabed turning soft at 0.2 s.
///
/// Each uses the default solver options; the tests set theirs.
pub fn closures() -> Vec<(&'static str, StageSpec)> {
    let base = StageSpec::paper_baseline();
    let mut layered = base.clone();
    layered.seabed = layered_seabed();
    let mut change = base.clone();
    change.seabed = Seabed::uniform(preset("paper-a")).with_change(0.5, preset("soft"));
    let mut viscous = base.clone();
    viscous.constants.rotation_viscosity_n_m_s_rad = 50.0;
    viscous.constants.creep_rate_rad_s = 1e-3;
    let mut quasi = viscous.clone();
    quasi.constants.rotation_model = RotationModel::QuasiStatic;
    quasi.constants.cg_x_m = 0.0;
    quasi.constants.cg_z_m = 0.0;
    let mut mobilised = quasi.clone();
    let c = &mut mobilised.constants;
    c.plate_reaction = PlateReaction::Mobilised;
    c.winkler_modulus_pa_m = 1.3e6;
    (c.n4, c.n5, c.n_m, c.n_q, c.n_ks) = (0.67, 0.68, 1.01, 0.3, 0.98);
    mobilised.seabed = layered_seabed().with_change(0.2, preset("soft"));
    vec![
        ("V1", base),
        ("layered", layered),
        ("geology change", change),
        ("viscous", viscous),
        ("quasi-static", quasi),
        ("mobilised", mobilised),
    ]
}

/// [`closures`] without the ones named in `skip`.
pub fn closures_except(skip: &[&str]) -> Vec<(&'static str, StageSpec)> {
    closures()
        .into_iter()
        .filter(|(name, _)| !skip.contains(name))
        .collect()
}

/// The verification cases V1-V5 of docs/model.md §11, by name.
pub fn verification_cases() -> Vec<(&'static str, StageSpec)> {
    let base = StageSpec::paper_baseline();
    let mut v2 = base.clone();
    v2.constants.pitch_inertia_kg_m2 = 20.0;
    v2.constants.cg_x_m = 0.05;
    v2.constants.cg_z_m = -0.03;
    let mut v3 = base.clone();
    v3.seabed = Seabed::uniform(preset("paper-a")).with_change(0.05, preset("middle"));
    let mut v4 = base.clone();
    v4.seabed = Seabed::uniform(preset("soft"));
    v4.propulsion_n = 3500.0;
    v4.plate.guiding_angle_rad = std::f64::consts::PI / 10.0;
    let mut v5 = base.clone();
    v5.constants = BitConstants {
        k1_n_m3: 2e5,
        k2_n_m2: 1e4,
        n4: 0.6,
        pipe_law: PipeLaw::Lateral,
        torque_mode: TorqueMode::Reaction,
        ..BitConstants::V1
    };
    v5.propulsion_n = 3500.0;
    v5.seabed = Seabed::uniform(
        Soil::new(
            15e3,
            19e3,
            19f64.to_radians(),
            PassiveCoefficient::Rankine,
            "soil",
        )
        .expect("a valid soil"),
    );
    vec![("V1", base), ("V2", v2), ("V3", v3), ("V4", v4), ("V5", v5)]
}

/// Uniform numbers in [0, 1) from SplitMix64 ([`splitmix64`]): the 53 high bits of each
/// output. The seeded test families draw their members from it.
#[derive(Debug, Clone)]
pub struct Uniform(pub u64);

impl Uniform {
    /// The next number in [0, 1).
    pub fn unit(&mut self) -> f64 {
        unit_f64(splitmix64(&mut self.0))
    }

    /// The next number in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// V1's baseline stage with its constants, plate, propulsion, depth and closure drawn from
/// `r` as [`family_member`] draws them (the seabed is left to the caller).
pub fn varied_v1(r: &mut Uniform) -> StageSpec {
    let mut spec = StageSpec::paper_baseline();
    spec.propulsion_n = r.range(1500.0, 5000.0);
    spec.plate.guiding_angle_rad = r.range(10.0, 45.0).to_radians();
    spec.plate.area_m2 = r.range(0.006, 0.05);
    spec.initial_depth_m = r.range(0.5, 3.0);
    let c = &mut spec.constants;
    c.mass_kg *= r.range(0.7, 1.4);
    c.pitch_inertia_kg_m2 *= r.range(0.7, 1.4);
    c.cg_x_m = r.range(-0.05, 0.05);
    c.cg_z_m = r.range(-0.03, 0.03);
    let closure = (r.unit() * 4.0) as usize;
    if closure >= 1 {
        c.rotation_viscosity_n_m_s_rad = r.range(10.0, 100.0);
        c.creep_rate_rad_s = 1e-3;
    }
    if closure >= 2 {
        c.rotation_model = RotationModel::QuasiStatic;
        c.cg_x_m = 0.0;
        c.cg_z_m = 0.0;
    }
    if closure == 3 {
        c.plate_reaction = PlateReaction::Mobilised;
        c.winkler_modulus_pa_m = r.range(0.5e6, 2e6);
        (c.n4, c.n5, c.n_m, c.n_q, c.n_ks) = (
            r.range(0.5, 1.0),
            r.range(0.5, 1.0),
            r.range(0.9, 1.1),
            r.range(0.1, 0.5),
            r.range(0.8, 1.1),
        );
    }
    spec
}

/// Member `seed` of the seeded family of random but physical stages the agreement rule is
/// checked on: V1's constants varied (mass, inertia, CG offsets, plate, propulsion, depth),
/// one of four closures (the reference; viscous rotation; quasi-static rotation; the
/// calibrated closure's mobilised reaction with general exponents), a uniform or a layered
/// seabed of the presets, and in about a third of the members a geology change.
pub fn family_member(seed: u64) -> StageSpec {
    let mut r = Uniform(seed);
    let presets = ["paper-a", "soft", "middle"];
    let mut spec = varied_v1(&mut r);
    let soil = |r: &mut Uniform| preset(presets[(r.unit() * 3.0) as usize]);
    spec.seabed = if r.unit() < 0.3 {
        let top = spec.initial_depth_m + r.range(0.01, 0.1);
        Seabed {
            layers: vec![
                Layer {
                    top_depth_m: 0.0,
                    soil: soil(&mut r),
                },
                Layer {
                    top_depth_m: top,
                    soil: soil(&mut r),
                },
            ],
            changes: Vec::new(),
        }
    } else {
        Seabed::uniform(soil(&mut r))
    };
    if r.unit() < 0.3 {
        let t = r.range(0.02, 0.5);
        spec.seabed = spec.seabed.clone().with_change(t, soil(&mut r));
    }
    spec
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generator is the one the families were first drawn with: SplitMix64 written out.
    #[test]
    fn uniform_is_the_written_out_splitmix64() {
        let mut state = 44u64;
        let mut u = Uniform(44);
        for _ in 0..100 {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            let want = ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64;
            assert_eq!(u.unit().to_bits(), want.to_bits());
        }
    }

    #[test]
    fn every_spec_is_valid() {
        let all = closures().into_iter().chain(verification_cases());
        for (name, spec) in all {
            assert_eq!(spec.validate(), Ok(()), "{name}");
        }
        assert_eq!(closures_except(&["V1", "geology change"]).len(), 4);
    }
}
