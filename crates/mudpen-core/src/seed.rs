//! SplitMix64, the seeding generator of every random stream in the project (the ensembles'
//! sample seeds, the posterior sampler's walker streams, the test families of the survey tool
//! and the learner), as a step function ([`splitmix64`]) and as a generator ([`SplitMix64`]).
//!
//! A module of its own so that the modules that only need the generator (`mwd` and `learning`
//! in their tests) do not import [`crate::ensemble`], which imports them.
//!
//! Hand-written: eight lines, and the published constants must not change with a crate's
//! version (the seeds are part of the reproducible output format).

use rand::RngCore;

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

/// SplitMix64 as a generator: the state is the field, and each `next_u64` is one
/// [`splitmix64`] step. For the tests' seeded families, so that they draw
/// [`crate::stats::standard_normal`] and `rand`'s uniforms from the stream they always used.
///
/// ```
/// use mudpen_core::seed::{splitmix64, SplitMix64};
/// use rand::RngCore;
/// let (mut state, mut rng) = (5u64, SplitMix64(5));
/// assert_eq!(rng.next_u64(), splitmix64(&mut state));
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64(pub u64);

impl RngCore for SplitMix64 {
    fn next_u32(&mut self) -> u32 {
        (self.next_u64() >> 32) as u32
    }

    fn next_u64(&mut self) -> u64 {
        splitmix64(&mut self.0)
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        rand::rand_core::impls::fill_bytes_via_next(self, dst)
    }
}
