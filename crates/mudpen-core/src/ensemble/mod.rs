//! Ensembles: the pure half of Monte Carlo runs over uncertain soils and constants.
//!
//! This module owns what an ensemble sample *is* and what its outcome is. Sampling (random streams, distributions) and files live in the
//! I/O layer (`mudpen_io::ensemble`); everything here takes data and returns data, and uses no
//! random numbers of its own:
//!
//! - [`varied_key`]: an uncertain input, a [`crate::params::key::ParamKey`]
//!   (`seabed.layers[1].top_depth_m`, `bit.k3_n_m`) read from and applied to the bit
//!   constants and the layers of a stage or a bore;
//! - [`sample_seed`]: the seed of sample i's random stream, a SplitMix64 mix of (seed, i)
//!   alone, so that a sample does not depend on the thread count, the shard or a resume;
//! - [`shard_range`]: the contiguous block of sample indices of shard K of N;
//! - [`open_loop`] and [`closed_loop`]: the outcome of a bore schedule replayed in a sampled
//!   soil ([`BoreOutcome`]), without and with noisy position fixes that re-plan the rest of
//!   the job with [`crate::planner::plan_from`].
//!
//! The streaming statistics that summarise many samples (moments, the Wilson interval, exact
//! quantiles) are [`crate::stats`].
//!
//! It implements no equation of the paper: the physics is [`crate::stage`], [`crate::bore`]
//! and [`crate::planner`]. The standard normal deviates of the closed loop come from the
//! caller.

use std::ops::Range;

use crate::seed::splitmix64;

mod job;
mod loops;
mod vary;

pub use job::*;
pub use loops::*;
pub use vary::*;

// ---------------------------------------------------------------------------------------------
// Random streams and shards
// ---------------------------------------------------------------------------------------------

/// The 256-bit seed of sample `index`'s stream under the ensemble seed `seed`: four SplitMix64
/// outputs from a state that mixes both, little-endian. It depends on (seed, index) alone.
///
/// ```
/// use mudpen_core::ensemble::sample_seed;
/// assert_eq!(sample_seed(1, 5), sample_seed(1, 5));
/// assert_ne!(sample_seed(1, 5), sample_seed(1, 6));
/// assert_ne!(sample_seed(1, 5), sample_seed(2, 5));
/// ```
pub fn sample_seed(seed: u64, index: u64) -> [u8; 32] {
    // two rounds so that nearby (seed, index) pairs land far apart
    let mut s = seed;
    let a = splitmix64(&mut s);
    let mut state = a ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
    let _ = splitmix64(&mut state);
    let mut out = [0u8; 32];
    for chunk in out.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut state).to_le_bytes());
    }
    out
}

/// The contiguous block of sample indices of shard `k` of `n` (1-based: `k` in 1..=n) of an
/// ensemble of `samples`: `[⌊(k−1)·S/n⌋, ⌊k·S/n⌋)`. The blocks of k = 1..=n partition
/// `0..samples` in order, with sizes differing by at most one.
///
/// ```
/// use mudpen_core::ensemble::shard_range;
/// assert_eq!(shard_range(10, 1, 3), 0..3);
/// assert_eq!(shard_range(10, 2, 3), 3..6);
/// assert_eq!(shard_range(10, 3, 3), 6..10);
/// ```
pub fn shard_range(samples: u64, k: u64, n: u64) -> Range<u64> {
    assert!(
        n >= 1 && (1..=n).contains(&k),
        "shard {k}/{n}: expected 1 <= K <= N"
    );
    let at = |j: u64| ((j as u128 * samples as u128) / n as u128) as u64;
    at(k - 1)..at(k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bore::{BoreStage, Detail};
    use crate::params::key::Units;
    use crate::planner::ValidWreckSpec;
    use crate::stage::StageSpec;

    /// Regression: the ensembles once counted as a success a seabed-exit bore that ended
    /// underground near the target (the 3D distance of its end within the exit tolerance),
    /// and drilled on after a bore had surfaced. A bore is now judged as the planner judges
    /// a plan, and a last drill that stops short of the seabed is pushed on to break out.
    #[test]
    fn bores_are_judged_as_the_planner_judges_them() {
        let w = crate::planner::tests::seabed_wreck();
        let p = crate::planner::plan(&w).unwrap();
        assert!(p.report.feasible, "{}", p.report.reason);
        let truth = ValidWreckSpec::new(w.clone()).unwrap();
        let planned = &p.report.schedule;
        let o = open_loop(&truth, planned).unwrap();
        assert!(o.success);
        assert!((o.exit_error_m - p.report.exit_error_m).abs() < 1e-9);
        assert_eq!(o.stages, planned.len());

        // the last drill 0.3 m short: underground, so not a success, however near
        let mut short = planned.clone();
        let Some(BoreStage::Drill { length_m }) = short.last_mut() else {
            panic!("a seabed exit's plan ends with a drill: {planned:?}");
        };
        *length_m -= 0.3;
        let run = truth.bore().run(&short, Detail::Stations).unwrap();
        assert!(run.surfaced.is_none() && run.end.position_m.z > 0.0);
        assert!(!assess(&w, &short, &run, 0).success);

        // pushed on to break out, it comes out where the plan did
        let o = open_loop(&truth, &short).unwrap();
        assert!(o.success);
        assert!((o.exit_error_m - p.report.exit_error_m).abs() < 1e-6);
    }

    #[test]
    fn targets_parse_and_round_trip() {
        for p in [
            "seabed.layers[0].cohesion_pa",
            "seabed.layers[12].friction_angle_deg",
            "seabed.layers[1].unit_weight_n_m3",
            "seabed.layers[1].top_depth_m",
            "bit.mass_kg",
            "bit.n_ks",
        ] {
            assert_eq!(varied_key(p).unwrap().short_path(), p);
        }
        for p in [
            "seabed.layers[].cohesion_pa",
            "seabed.layers[01].cohesion_pa",
            "seabed.layers[-1].cohesion_pa",
            "seabed.layers[0].kp",
            "seabed.layer[0].cohesion_pa",
            "bit.pipe_law",
            "stage.propulsion_n",
            "",
        ] {
            assert!(varied_key(p).is_none(), "{p}");
        }
    }

    #[test]
    fn targets_apply_in_key_units() {
        let base = StageSpec::paper_baseline();
        let mut c = base.constants;
        let mut layers = base.seabed.layers.clone();
        let key = Units::Key;
        let phi = varied_key("seabed.layers[0].friction_angle_deg").unwrap();
        assert!((phi.value(&c, &layers, key).unwrap() - 19.0).abs() < 1e-12);
        phi.apply(&mut c, &mut layers, 25.0, key).unwrap();
        assert!((layers[0].soil.friction_angle_rad - 25f64.to_radians()).abs() < 1e-15);
        let e = phi.apply(&mut c, &mut layers, 95.0, key).unwrap_err();
        // the error names the canonical key (with `.soil`), as a scenario's errors do
        assert_eq!(e.name, "seabed.layers[0].soil.friction_angle_deg");
        assert!((layers[0].soil.friction_angle_rad - 25f64.to_radians()).abs() < 1e-15);
        let top = varied_key("seabed.layers[0].top_depth_m").unwrap();
        assert!(top.apply(&mut c, &mut layers, 1.0, key).is_err());
        let k3 = varied_key("bit.k3_n_m").unwrap();
        k3.apply(&mut c, &mut layers, 1.0e4, key).unwrap();
        assert_eq!(c.k3_n_m, 1.0e4);
        assert!(k3.apply(&mut c, &mut layers, -1.0, key).is_err());
        let far = varied_key("seabed.layers[3].cohesion_pa").unwrap();
        assert!(far.value(&c, &layers, key).is_none());
        assert!(far.apply(&mut c, &mut layers, 1.0, key).is_err());
    }

    #[test]
    fn shards_partition_the_samples() {
        for total in [0u64, 1, 7, 1000, u64::MAX / 3] {
            for n in 1..=9u64 {
                let mut next = 0;
                for k in 1..=n {
                    let r = shard_range(total, k, n);
                    assert_eq!(r.start, next);
                    next = r.end;
                }
                assert_eq!(next, total);
            }
        }
    }
}
