//! Convergence diagnostics of Markov chains: the integrated autocorrelation time, the
//! effective sample size, the split R-hat and the rank-normalised split R-hat.
//!
//! Each takes the traces of one coordinate, one per walker (or chain), all of one length:
//! [`crate::mcmc::Chain::traces`] gives them for the ensemble sampler's chain.

use super::{normal_quantile, quantile};

/// Window constant of the automatic windowing of [`integrated_time`] (Sokal): the sum of the
/// autocorrelation function stops at the first lag M ≥ 5 τ(M), emcee's choice.
pub const WINDOW_C: f64 = 5.0;

/// The integrated autocorrelation time of equal-length `traces` (one per walker): the
/// autocorrelation function is computed per walker (about its own mean), averaged over the
/// walkers, and summed, τ(M) = 1 + 2 Σ_{t=1..M} ρ(t), up to the first window M ≥
/// [`WINDOW_C`] τ(M) (Sokal's automatic windowing, as in emcee).
///
/// Returns `(tau, reliable)`; `reliable` is false when the chain is shorter than 50 τ, the
/// length below which the estimate itself is unreliable (emcee's criterion).
pub fn integrated_time(traces: &[Vec<f64>]) -> (f64, bool) {
    let n = traces.first().map_or(0, Vec::len);
    if n < 2 {
        return (f64::NAN, false);
    }
    let traces: Vec<Vec<f64>> = traces
        .iter()
        .map(|x| {
            let m = x.iter().sum::<f64>() / n as f64;
            x.iter().map(|v| v - m).collect()
        })
        .collect();
    let acov = |lag: usize| -> f64 {
        traces
            .iter()
            .map(|x| {
                x[..n - lag]
                    .iter()
                    .zip(&x[lag..])
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                    / n as f64
            })
            .sum::<f64>()
            / traces.len() as f64
    };
    let c0 = acov(0);
    if c0 <= 0.0 || !c0.is_finite() {
        // A coordinate that never moved: no information on its mixing.
        return (f64::INFINITY, false);
    }
    let mut tau = 1.0;
    for lag in 1..n {
        tau += 2.0 * acov(lag) / c0;
        if lag as f64 >= WINDOW_C * tau {
            break;
        }
    }
    let tau = tau.max(1.0);
    (tau, n as f64 >= 50.0 * tau)
}

/// Effective sample size of equal-length `traces` (W walkers of n draws): W n / τ, τ the
/// [`integrated_time`].
pub fn effective_sample_size(traces: &[Vec<f64>]) -> f64 {
    let n = traces.first().map_or(0, Vec::len);
    let (tau, _) = integrated_time(traces);
    (traces.len() * n) as f64 / tau
}

/// Split R-hat of equal-length `traces` (Gelman et al., BDA3 §11.4): every walker's chain is
/// split in two halves, and the 2W half-chains are compared by the potential scale reduction
/// √(var⁺/W) with var⁺ = (m−1)/m W + B/m (m the half length). Near 1 when the walkers sample
/// one distribution; values above about 1.01-1.1 mean not converged.
///
/// The walkers of an ensemble sampler are not independent chains, so this is a check that no
/// walker or half of the run is stuck elsewhere, not an independence test.
pub fn split_rhat(traces: &[Vec<f64>]) -> f64 {
    let n = traces.first().map_or(0, Vec::len);
    let m = n / 2;
    if m < 2 {
        return f64::NAN;
    }
    let mut means = Vec::new();
    let mut vars = Vec::new();
    for x in traces {
        for part in [&x[..m], &x[n - m..]] {
            let mean = part.iter().sum::<f64>() / m as f64;
            let var = part.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (m - 1) as f64;
            means.push(mean);
            vars.push(var);
        }
    }
    let k = means.len() as f64;
    let grand = means.iter().sum::<f64>() / k;
    let b = m as f64 * means.iter().map(|v| (v - grand).powi(2)).sum::<f64>() / (k - 1.0);
    let w = vars.iter().sum::<f64>() / k;
    if w <= 0.0 {
        return f64::NAN;
    }
    let var_plus = (m as f64 - 1.0) / m as f64 * w + b / m as f64;
    (var_plus / w).sqrt()
}

/// The rank-normalised split R-hat of equal-length `traces` (Vehtari,
/// Gelman, Simpson, Carpenter & Bürkner 2021, "Rank-normalization, folding, and
/// localization", Bayesian Analysis 16, §4.2): the larger of the split R-hat of the
/// rank-normalised draws, z = Φ⁻¹((r − 3/8)/(S + 1/4)) with r the rank of a draw among all S
/// draws of all walkers, and of the rank-normalised folded draws |x − median| (a check of the
/// tails' scale). Unlike the classic [`split_rhat`], it is defined for any marginal and not
/// inflated by heavy tails: a rare excursion into a long tail counts by its rank, not its
/// distance. Ties share their mean rank.
pub fn rank_normalized_split_rhat(traces: &[Vec<f64>]) -> f64 {
    let all: Vec<f64> = traces.iter().flatten().copied().collect();
    if all.len() < 4 {
        return f64::NAN;
    }
    let median = quantile(&all, 0.5);
    let folded: Vec<Vec<f64>> = traces
        .iter()
        .map(|x| x.iter().map(|v| (v - median).abs()).collect())
        .collect();
    let bulk = split_rhat(&rank_normalize(traces));
    let tail = split_rhat(&rank_normalize(&folded));
    bulk.max(tail)
}

/// Rank-normalises traces jointly: every value replaced by Φ⁻¹((r − 3/8)/(S + 1/4)), r its
/// (mean, for ties) rank among all S values, 1-based.
fn rank_normalize(traces: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = traces.first().map_or(0, Vec::len);
    let mut order: Vec<(f64, usize)> = traces
        .iter()
        .flatten()
        .copied()
        .enumerate()
        .map(|(k, v)| (v, k))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let s = order.len();
    let mut rank = vec![0.0; s];
    let mut lo = 0;
    while lo < s {
        let mut hi = lo;
        while hi + 1 < s && order[hi + 1].0 == order[lo].0 {
            hi += 1;
        }
        // 1-based ranks lo+1..=hi+1 share their mean.
        let r = (lo + hi) as f64 / 2.0 + 1.0;
        for item in &order[lo..=hi] {
            rank[item.1] = r;
        }
        lo = hi + 1;
    }
    rank.chunks(n.max(1))
        .map(|c| {
            c.iter()
                .map(|&r| normal_quantile((r - 0.375) / (s as f64 + 0.25)))
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcmc::walker_rng;
    use rand::Rng;

    /// `walkers` traces of `n` uniform draws, draw t of walker w from `walker_rng(seed, w, t)`.
    fn traces(seed: u64, walkers: usize, n: usize) -> Vec<Vec<f64>> {
        (0..walkers)
            .map(|w| {
                (0..n)
                    .map(|t| walker_rng(seed, w as u64, t as u64).random::<f64>())
                    .collect()
            })
            .collect()
    }

    #[test]
    fn diagnostics_of_independent_draws() {
        // White noise: τ ≈ 1, R-hat ≈ 1.
        let (walkers, n) = (10, 2000);
        let white = traces(5, walkers, n);
        let (tau, reliable) = integrated_time(&white);
        assert!((tau - 1.0).abs() < 0.15 && reliable, "tau {tau}");
        assert!((effective_sample_size(&white) - (walkers * n) as f64 / tau).abs() < 1e-9);
        assert!((split_rhat(&white) - 1.0).abs() < 0.01);
        assert!((rank_normalized_split_rhat(&white) - 1.0).abs() < 0.01);
        // One walker's second half shifted: both R-hats see it.
        let mut shifted = white.clone();
        for v in &mut shifted[3][n / 2..] {
            *v += 1.0;
        }
        assert!(split_rhat(&shifted) > 1.05);
        assert!(rank_normalized_split_rhat(&shifted) > 1.05);
        // A heavy tail (Cauchy draws, independent): the rank-normalised R-hat stays near 1.
        let cauchy: Vec<Vec<f64>> = white
            .iter()
            .map(|x| {
                x.iter()
                    .map(|u| (std::f64::consts::PI * (u - 0.5)).tan())
                    .collect()
            })
            .collect();
        let r = rank_normalized_split_rhat(&cauchy);
        assert!((r - 1.0).abs() < 0.01, "{r}");
        // An AR(1) chain with ρ = 0.9 has τ = (1 + ρ)/(1 − ρ) = 19.
        let ar: Vec<Vec<f64>> = traces(6, walkers, n)
            .into_iter()
            .map(|e| {
                let mut v = 0.0;
                e.into_iter()
                    .map(|u| {
                        v = 0.9 * v + (u - 0.5);
                        v
                    })
                    .collect()
            })
            .collect();
        let (tau, _) = integrated_time(&ar);
        assert!((tau - 19.0).abs() < 4.0, "tau {tau}");
        // Too short, or never moving: no estimate.
        assert!(integrated_time(&[vec![1.0]]).0.is_nan());
        assert_eq!(integrated_time(&[vec![2.0; 10]]), (f64::INFINITY, false));
    }
}
