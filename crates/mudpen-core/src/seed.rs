//! SplitMix64, the seeding generator of every random stream in the core (the ensembles'
//! sample seeds, the test families of the survey tool and the learner).
//!
//! A module of its own so that the modules that only need the generator (`mwd` and `learning`
//! in their tests) do not import [`crate::ensemble`], which imports them.
//!
//! Hand-written: eight lines, and the published constants must not change with a crate's
//! version (the seeds are part of the reproducible output format).

/// One step of SplitMix64 (Steele, Lea & Flood 2014): advances `state` and returns the mixed
/// output. It is the seeding generator recommended for the xoshiro family.
#[inline]
pub fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
