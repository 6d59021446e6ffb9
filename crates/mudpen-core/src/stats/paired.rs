//! McNemar's exact test of two success rates measured on the same samples.
//!
//! Two policies run on the same samples (the same seabeds and the same survey noise) succeed
//! or fail together on most of them; only the discordant samples tell them apart: `b` where
//! the first succeeds and the second fails, `c` the other way. Under the null hypothesis that
//! the two rates are equal, each discordant sample is a fair coin, so `b ~ Binomial(b + c,
//! 1/2)`. The exact two-sided p-value is twice the smaller tail, capped at 1.
//!
//! Hand-written: the binomial tail is a ten-line sum (in logarithms, so that any count is
//! exact to rounding), and no statistics crate in the dependency tree offers it.

/// The exact two-sided p-value of McNemar's test on the discordant counts `b` (first
/// succeeds, second fails) and `c` (first fails, second succeeds): `min(1, 2 P(X ≤ min(b,
/// c)))` for `X ~ Binomial(b + c, 1/2)`; 1 when there are no discordant samples.
///
/// ```
/// use mudpen_core::stats::mcnemar_exact_p;
/// assert_eq!(mcnemar_exact_p(0, 0), 1.0);
/// // ten discordant samples, all one way: 2 / 2^10
/// assert!((mcnemar_exact_p(10, 0) - 2.0 / 1024.0).abs() < 1e-15);
/// assert_eq!(mcnemar_exact_p(3, 7), mcnemar_exact_p(7, 3));
/// ```
pub fn mcnemar_exact_p(b: u64, c: u64) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    let k = b.min(c);
    // ln P(X = j), from ln P(X = 0) = −n ln 2 by the ratio (n − j) / (j + 1)
    let mut ln_p = -(n as f64) * std::f64::consts::LN_2;
    let mut tail = 0.0;
    for j in 0..=k {
        tail += ln_p.exp();
        ln_p += ((n - j) as f64).ln() - ((j + 1) as f64).ln();
    }
    (2.0 * tail).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::mcnemar_exact_p;

    /// The tail against a direct sum of binomial coefficients (exact in u128 up to n = 60).
    #[test]
    fn the_tail_matches_exact_binomial_sums() {
        let choose = |n: u64, k: u64| -> u128 {
            (0..k).fold(1u128, |acc, i| acc * (n - i) as u128 / (i + 1) as u128)
        };
        for n in 1..=60u64 {
            for b in 0..=n {
                let c = n - b;
                let k = b.min(c);
                let tail: u128 = (0..=k).map(|j| choose(n, j)).sum();
                let exact = (2.0 * tail as f64 / 2f64.powi(n as i32)).min(1.0);
                let p = mcnemar_exact_p(b, c);
                assert!(
                    (p - exact).abs() <= 1e-12 * exact.max(1e-300),
                    "{b} {c}: {p} {exact}"
                );
            }
        }
    }

    /// Large counts stay finite and in (0, 1]: 600 to 400 is a strong effect, 500 to 500 none.
    #[test]
    fn large_counts_are_finite() {
        let p = mcnemar_exact_p(600, 400);
        assert!(p > 0.0 && p < 1e-9, "{p}");
        assert_eq!(mcnemar_exact_p(500, 500), 1.0);
    }
}
