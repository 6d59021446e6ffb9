//! Streaming moments (Welford, with Chan, Golub & LeVeque's merge) and the Wilson score
//! interval of a binomial proportion.

/// Streaming count, mean, standard deviation, minimum and maximum (Welford's algorithm).
///
/// The result depends on the order of the values, so callers feed them in sample-index order:
/// a merged set of shards then gives the same bits as a single run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Moments {
    count: u64,
    mean: f64,
    m2: f64,
    min: f64,
    max: f64,
}

impl Moments {
    /// Adds a finite value (non-finite values are ignored).
    pub fn push(&mut self, x: f64) {
        if !x.is_finite() {
            return;
        }
        self.count += 1;
        if self.count == 1 {
            self.mean = x;
            self.min = x;
            self.max = x;
            return;
        }
        let d = x - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (x - self.mean);
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    /// Combines the moments of a following stretch of the stream (Chan, Golub & LeVeque's
    /// pairwise update). The result depends on how the stream was cut, so callers cut it at
    /// fixed places (e.g. fixed byte blocks of a file) and merge in stream order.
    pub fn merge(&mut self, o: &Moments) {
        if o.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = *o;
            return;
        }
        let (na, nb) = (self.count as f64, o.count as f64);
        let n = na + nb;
        let d = o.mean - self.mean;
        self.mean += d * (nb / n);
        self.m2 += o.m2 + d * d * (na * nb / n);
        self.count += o.count;
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
    }

    /// Number of values.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Mean, or `None` without values.
    pub fn mean(&self) -> Option<f64> {
        (self.count > 0).then_some(self.mean)
    }

    /// Sample standard deviation (n − 1 in the denominator); 0 for one value, `None` for none.
    pub fn sd(&self) -> Option<f64> {
        match self.count {
            0 => None,
            1 => Some(0.0),
            n => Some((self.m2.max(0.0) / (n - 1) as f64).sqrt()),
        }
    }

    /// Smallest value.
    pub fn min(&self) -> Option<f64> {
        (self.count > 0).then_some(self.min)
    }

    /// Largest value.
    pub fn max(&self) -> Option<f64> {
        (self.count > 0).then_some(self.max)
    }
}

/// The Wilson score interval of a binomial proportion: `successes` of `n`, at normal quantile
/// `z` ([`Z95`](super::Z95) for 95 %). `(0, 1)` for n = 0.
///
/// ```
/// use mudpen_core::stats::{wilson_interval, Z95};
/// let (lo, hi) = wilson_interval(8, 10, Z95);
/// assert!((lo - 0.4902).abs() < 1e-4 && (hi - 0.9433).abs() < 1e-4);
/// ```
pub fn wilson_interval(successes: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let nf = n as f64;
    let p = successes as f64 / nf;
    let z2 = z * z;
    let denom = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / denom;
    let half = z / denom * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    // the ends are exactly 0 and 1 at k = 0 and k = n (rounding would leave 1 − ε)
    let lo = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if successes >= n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::Z95;

    #[test]
    fn moments_hand_check() {
        let mut m = Moments::default();
        for x in [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0, f64::NAN] {
            m.push(x);
        }
        assert_eq!(m.count(), 8);
        assert_eq!(m.mean(), Some(5.0));
        // population sd 2, sample sd sqrt(32/7)
        assert!((m.sd().unwrap() - (32.0f64 / 7.0).sqrt()).abs() < 1e-14);
        assert_eq!((m.min(), m.max()), (Some(2.0), Some(9.0)));
        assert_eq!(Moments::default().mean(), None);
        // merging the two halves gives the same moments (to rounding)
        let xs = [2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0];
        let (mut a, mut b) = (Moments::default(), Moments::default());
        xs[..3].iter().for_each(|x| a.push(*x));
        xs[3..].iter().for_each(|x| b.push(*x));
        a.merge(&b);
        assert_eq!(a.count(), 8);
        assert!((a.mean().unwrap() - 5.0).abs() < 1e-15);
        assert!((a.sd().unwrap() - m.sd().unwrap()).abs() < 1e-14);
        assert_eq!((a.min(), a.max()), (Some(2.0), Some(9.0)));
    }

    #[test]
    fn wilson_hand_check() {
        // 8/10: p = 0.8, z² = 3.8415; centre = (0.8 + 0.19207)/1.38415 = 0.71678,
        // half = 1.95996/1.38415·sqrt(0.016 + 0.0096037) = 0.22658
        let (lo, hi) = wilson_interval(8, 10, Z95);
        assert!((lo - 0.490_16).abs() < 5e-5, "{lo}");
        assert!((hi - 0.943_32).abs() < 5e-5, "{hi}");
        let (lo, hi) = wilson_interval(10, 10, Z95);
        assert!((lo - 0.722_46).abs() < 5e-5 && hi == 1.0, "{lo} {hi}");
        let (lo, hi) = wilson_interval(0, 20, Z95);
        assert_eq!(lo, 0.0);
        assert!(hi > 0.13 && hi < 0.17);
        assert_eq!(wilson_interval(0, 0, Z95), (0.0, 1.0));
    }
}
