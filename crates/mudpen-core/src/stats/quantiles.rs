//! Quantiles: exact order statistics of a stream in three passes with bounded memory
//! ([`ExactQuantiles`]), and the type-7 quantile of a slice ([`quantile`]).

use super::Moments;

/// The probabilities of the reported quantiles p05, p25, p50, p75, p95.
pub const QUANTILES: [f64; 5] = [0.05, 0.25, 0.5, 0.75, 0.95];

/// Bins of the histogram pass of [`ExactQuantiles`].
pub const QUANTILE_BINS: usize = 4096;

/// Largest number of values kept for one bin in the refinement pass of [`ExactQuantiles`]:
/// 2²⁰ values (8 MiB). A bin holding more answers by interpolation inside the bin.
pub const QUANTILE_BIN_CAP: u64 = 1 << 20;

/// Exact quantiles of a stream in three passes with memory bounded independently of the
/// stream's length.
///
/// The quantile of probability p is the type-7 (linear) order-statistic estimate:
/// h = (n − 1) p, q = x₍⌊h⌋₎ + (h − ⌊h⌋)(x₍⌊h⌋+1₎ − x₍⌊h⌋₎), with x₍ᵢ₎ the 0-based order
/// statistics. The passes:
/// 1. [`Moments`] over the stream: n, exact min and max;
/// 2. [`ExactQuantiles::count`]: a histogram of [`QUANTILE_BINS`] equal bins over [min, max];
/// 3. [`ExactQuantiles::collect`]: the values of the (at most 10) bins that hold a needed
///    order statistic are kept, then sorted; each order statistic is read off exactly.
///
/// A bin holding more than [`QUANTILE_BIN_CAP`] values is not kept; its order statistics are
/// interpolated uniformly inside the bin, within one bin width (max − min)/4096 of the exact
/// value. The answer depends only on the multiset of values, not on their order.
#[derive(Debug, Clone)]
pub struct ExactQuantiles {
    n: u64,
    lo: f64,
    hi: f64,
    counts: Vec<u64>,
    /// Per needed order statistic: (rank r, bin b, rank within the bin).
    needed: Vec<(u64, usize, u64)>,
    /// Kept values per needed bin (sorted after pass 3).
    kept: Vec<(usize, Vec<f64>)>,
}

impl ExactQuantiles {
    /// Starts pass 2 from the pass-1 moments.
    pub fn new(m: &Moments) -> Self {
        Self {
            n: m.count(),
            lo: m.min().unwrap_or(0.0),
            hi: m.max().unwrap_or(0.0),
            counts: vec![0; if m.count() > 0 { QUANTILE_BINS } else { 0 }],
            needed: Vec::new(),
            kept: Vec::new(),
        }
    }

    fn bin(&self, x: f64) -> usize {
        if self.hi <= self.lo {
            return 0;
        }
        let f = (x - self.lo) / (self.hi - self.lo) * QUANTILE_BINS as f64;
        (f.max(0.0) as usize).min(QUANTILE_BINS - 1)
    }

    /// Pass 2: counts a finite value (the same values as pass 1).
    pub fn count(&mut self, x: f64) {
        if x.is_finite() && !self.counts.is_empty() {
            let b = self.bin(x);
            self.counts[b] += 1;
        }
    }

    /// Adds the pass-2 counts of another part of the stream (started from the same moments).
    pub fn merge_counts(&mut self, o: &Self) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
    }

    /// Adds the values that another part of the stream kept in pass 3 (a clone of this one,
    /// taken after [`Self::plan_refinement`]). The order does not matter: kept values are
    /// sorted at the end.
    pub fn merge_kept(&mut self, o: Self) {
        for ((_, a), (_, b)) in self.kept.iter_mut().zip(o.kept) {
            a.extend(b);
        }
    }

    /// An empty copy for a part of the stream in pass 3: the plan without kept values.
    pub fn part(&self) -> Self {
        Self {
            kept: self.kept.iter().map(|(b, _)| (*b, Vec::new())).collect(),
            ..self.clone()
        }
    }

    /// Ends pass 2: finds the bins of the needed order statistics. Returns whether pass 3 is
    /// needed (false for no values or a constant stream).
    pub fn plan_refinement(&mut self) -> bool {
        if self.n == 0 || self.hi <= self.lo {
            return false;
        }
        let mut ranks = Vec::new();
        for p in QUANTILES {
            let h = (self.n - 1) as f64 * p;
            let r = h.floor() as u64;
            ranks.push(r);
            ranks.push((r + 1).min(self.n - 1));
        }
        ranks.sort_unstable();
        ranks.dedup();
        let mut cum = 0u64;
        let mut b = 0usize;
        for r in ranks {
            while b + 1 < self.counts.len() && cum + self.counts[b] <= r {
                cum += self.counts[b];
                b += 1;
            }
            self.needed.push((r, b, r - cum));
            if self.counts[b] <= QUANTILE_BIN_CAP && !self.kept.iter().any(|(k, _)| *k == b) {
                self.kept.push((b, Vec::new()));
            }
        }
        !self.kept.is_empty()
    }

    /// Pass 3: keeps a finite value that falls in a needed bin.
    pub fn collect(&mut self, x: f64) {
        if !x.is_finite() || self.kept.is_empty() {
            return;
        }
        let b = self.bin(x);
        if let Some((_, v)) = self.kept.iter_mut().find(|(k, _)| *k == b) {
            v.push(x);
        }
    }

    /// The order statistic of rank `r` (0-based).
    fn order_stat(&self, r: u64) -> f64 {
        let &(_, b, within) = self
            .needed
            .iter()
            .find(|(rr, _, _)| *rr == r)
            .expect("a planned rank");
        if let Some((_, v)) = self.kept.iter().find(|(k, _)| *k == b) {
            if let Some(x) = v.get(within as usize) {
                return *x;
            }
        }
        // the bin was too full to keep: interpolate inside it
        let w = (self.hi - self.lo) / QUANTILE_BINS as f64;
        let c = self.counts[b].max(1) as f64;
        self.lo + w * (b as f64 + (within as f64 + 0.5) / c)
    }

    /// The quantiles of [`QUANTILES`], after the passes; `None` without values.
    pub fn finish(mut self) -> Option<[f64; 5]> {
        if self.n == 0 {
            return None;
        }
        if self.hi <= self.lo {
            return Some([self.lo; 5]);
        }
        for (_, v) in &mut self.kept {
            v.sort_unstable_by(f64::total_cmp);
        }
        let mut out = [0.0; 5];
        for (q, p) in out.iter_mut().zip(QUANTILES) {
            let h = (self.n - 1) as f64 * p;
            let r = h.floor() as u64;
            let a = self.order_stat(r);
            let b = self.order_stat((r + 1).min(self.n - 1));
            *q = a + (h - r as f64) * (b - a);
        }
        Some(out)
    }
}

/// The `q`-quantile (0 ≤ q ≤ 1) of `values` by linear interpolation between order statistics
/// (type 7, numpy's default; the estimate [`ExactQuantiles`] makes of a stream). NaN for an
/// empty slice.
///
/// ```
/// use mudpen_core::stats::quantile;
/// assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), 2.0);
/// assert_eq!(quantile(&[1.0, 2.0], 0.25), 1.25);
/// ```
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let h = (v.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::splitmix64;
    use crate::stats::unit_f64;

    fn type7(sorted: &[f64], p: f64) -> f64 {
        let h = (sorted.len() - 1) as f64 * p;
        let r = h.floor() as usize;
        let b = sorted[(r + 1).min(sorted.len() - 1)];
        sorted[r] + (h - r as f64) * (b - sorted[r])
    }

    fn three_passes(xs: &[f64]) -> Option<[f64; 5]> {
        let mut m = Moments::default();
        xs.iter().for_each(|x| m.push(*x));
        let mut q = ExactQuantiles::new(&m);
        xs.iter().for_each(|x| q.count(*x));
        if q.plan_refinement() {
            xs.iter().for_each(|x| q.collect(*x));
        }
        q.finish()
    }

    #[test]
    fn quantiles_are_exact_order_statistics() {
        let mut s = 12345u64;
        for n in [1usize, 2, 3, 10, 101, 5000] {
            let xs: Vec<f64> = (0..n)
                .map(|_| {
                    let u = unit_f64(splitmix64(&mut s));
                    (u * 7.0).exp() // skewed
                })
                .collect();
            let got = three_passes(&xs).unwrap();
            let mut sorted = xs.clone();
            sorted.sort_by(f64::total_cmp);
            for (g, p) in got.iter().zip(QUANTILES) {
                assert_eq!(*g, type7(&sorted, p), "n = {n}, p = {p}");
                assert_eq!(quantile(&xs, p), *g, "n = {n}, p = {p}");
            }
        }
        assert_eq!(three_passes(&[3.0; 7]), Some([3.0; 5]));
        assert_eq!(three_passes(&[]), None);
    }
}
