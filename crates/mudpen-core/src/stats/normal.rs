//! The standard normal distribution: uniform and normal draws from any generator, and the
//! quantile function Φ⁻¹.

use rand::RngCore;

/// z of a two-sided 95 % normal interval, Φ⁻¹(0.975).
pub const Z95: f64 = 1.959_963_984_540_054;

/// A uniform number in [0, 1) from the 53 high bits of one 64-bit output: `(bits >> 11) · 2⁻⁵³`.
///
/// This is the arithmetic of `rand`'s `StandardUniform` for `f64` (`rng.random::<f64>()`),
/// written out so that a stream that is not a [`RngCore`] (a bare SplitMix64 state) draws
/// the same numbers.
///
/// ```
/// use mudpen_core::stats::unit_f64;
/// assert_eq!(unit_f64(0), 0.0);
/// assert_eq!(unit_f64(u64::MAX), 1.0 - f64::EPSILON / 2.0);
/// ```
#[inline]
pub fn unit_f64(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal draw: Box-Muller, the cosine branch, two uniforms per draw
/// (u₁ ∈ (0, 1], u₂ ∈ [0, 1): √(−2 ln u₁) cos(2π u₂)).
///
/// The one normal deviate of the project: the ensembles' sampled inputs, the posterior's
/// dispersed start and differential-evolution jitter, and the tests' noise all draw it. Kept
/// instead of `rand_distr::Normal` (a ziggurat) because the draws are part of the reproducible
/// output format: `samples.csv`, its resumes and shards, and the posterior's chain must give
/// the bytes an earlier run gave, and this depends only on the generator's stream, never on a
/// distribution crate's version.
///
/// ```
/// use mudpen_core::seed::SplitMix64;
/// use mudpen_core::stats::standard_normal;
/// let mut rng = SplitMix64(7);
/// let n = 20_000;
/// let mean = (0..n).map(|_| standard_normal(&mut rng)).sum::<f64>() / n as f64;
/// assert!(mean.abs() < 0.03);
/// ```
#[inline]
pub fn standard_normal<R: RngCore + ?Sized>(rng: &mut R) -> f64 {
    let u1 = 1.0 - unit_f64(rng.next_u64()); // (0, 1]
    let u2 = unit_f64(rng.next_u64());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The standard normal quantile Φ⁻¹(p), p in (0, 1), by Acklam's rational approximation
/// (relative error < 1.2 × 10⁻⁹, ample for ranks). −∞ at 0, +∞ at 1, NaN outside [0, 1].
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const LOW: f64 = 0.024_25;
    if !(p > 0.0 && p < 1.0) {
        return if p == 0.0 {
            f64::NEG_INFINITY
        } else if p == 1.0 {
            f64::INFINITY
        } else {
            f64::NAN
        };
    }
    let tail = |q: f64| {
        let q = (-2.0 * q.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < LOW {
        tail(p)
    } else if p > 1.0 - LOW {
        -tail(1.0 - p)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::{splitmix64, SplitMix64};
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// The uniform is `rand`'s `random::<f64>()` to the bit, so the callers that drew with
    /// `rand` (the posterior) and those that drew by hand (the ensembles, the tests) draw the
    /// same numbers from the same stream.
    #[test]
    fn the_uniform_is_rands_standard_uniform() {
        let mut a = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut b = a.clone();
        for _ in 0..1000 {
            assert_eq!(
                a.random::<f64>().to_bits(),
                unit_f64(b.next_u64()).to_bits()
            );
        }
    }

    /// The draw is the Box-Muller written out in the tests before it was declared here (a
    /// division by 2⁵³ instead of a multiplication, `2π` instead of τ): the same bits.
    #[test]
    fn the_normal_is_the_written_out_box_muller() {
        let mut s = 11u64;
        let mut rng = SplitMix64(11);
        for _ in 0..1000 {
            let u = |s: &mut u64| (splitmix64(s) >> 11) as f64 / (1u64 << 53) as f64;
            let (u1, u2) = (1.0 - u(&mut s), u(&mut s));
            let want = (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
            assert_eq!(standard_normal(&mut rng).to_bits(), want.to_bits());
        }
    }

    #[test]
    fn the_normal_quantile_inverts_the_normal_cdf() {
        // Φ at a few points (tables): Φ(0) = 0.5, Φ(1) = 0.841_344_746, Φ(−2.5) = 0.006_209_665.
        assert_eq!(normal_quantile(0.5), 0.0);
        assert!((normal_quantile(0.841_344_746_068_543) - 1.0).abs() < 1e-8);
        assert!((normal_quantile(0.006_209_665_325_776) + 2.5).abs() < 1e-8);
        assert!((normal_quantile(0.975) - Z95).abs() < 1e-8);
        assert!((normal_quantile(1e-10) + 6.361_340_902_404_056).abs() < 1e-6);
        for p in [0.01, 0.1, 0.3, 0.7, 0.9, 0.99] {
            assert!((normal_quantile(p) + normal_quantile(1.0 - p)).abs() < 1e-9);
        }
        assert!(normal_quantile(f64::NAN).is_nan() && normal_quantile(0.0) == f64::NEG_INFINITY);
    }
}
