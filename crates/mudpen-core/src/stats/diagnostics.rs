//! Convergence diagnostics of Markov chains: the integrated autocorrelation time, the
//! effective sample size, the split R-hat, the rank-normalised split R-hat and the bulk and
//! tail effective sample sizes of Vehtari et al. (2021).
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

/// The bulk effective sample size of equal-length `traces` (Vehtari, Gelman, Simpson,
/// Carpenter & Bürkner 2021, §4.3): the multi-chain effective sample size
/// ([`split_chain_ess`]) of the rank-normalised draws, z = Φ⁻¹((r − 3/8)/(S + 1/4)), with
/// every walker's trace split in two halves. It measures how well the centre of the
/// distribution is sampled, for any marginal (ranks are invariant to monotone changes of
/// scale). NaN for fewer than four draws per walker.
pub fn bulk_ess(traces: &[Vec<f64>]) -> f64 {
    split_chain_ess(&split_halves(&rank_normalize(traces)))
}

/// The tail effective sample size of equal-length `traces` (Vehtari et al. 2021, §4.3): the
/// smaller of the multi-chain effective sample sizes ([`split_chain_ess`]) of the indicators
/// I(x ≤ q₀₅) and I(x ≤ q₉₅), q the 5 % and 95 % quantiles of all draws (type 7), every
/// walker's trace split in two halves: how well the 90 % interval's ends are sampled. NaN for
/// fewer than four draws per walker.
pub fn tail_ess(traces: &[Vec<f64>]) -> f64 {
    let all: Vec<f64> = traces.iter().flatten().copied().collect();
    if all.is_empty() {
        return f64::NAN;
    }
    let halves = split_halves(traces);
    [0.05, 0.95]
        .into_iter()
        .map(|p| {
            let q = quantile(&all, p);
            let ind: Vec<Vec<f64>> = halves
                .iter()
                .map(|x| x.iter().map(|&v| f64::from(u8::from(v <= q))).collect())
                .collect();
            split_chain_ess(&ind)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Every trace's first and last ⌊n/2⌋ draws as two chains (the middle draw of an odd n is
/// dropped), as the split R-hat and the split-chain ESS compare them.
fn split_halves(traces: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = traces.first().map_or(0, Vec::len);
    let m = n / 2;
    traces
        .iter()
        .flat_map(|x| [x[..m].to_vec(), x[n - m..].to_vec()])
        .collect()
}

/// The multi-chain effective sample size of M equal-length `chains` of N draws (Vehtari et
/// al. 2021, §3.2; BDA3 §11.5; the `ess` of Stan and of the R package `posterior`):
/// ρ̂_t = 1 − (W − C_t)/var⁺, with C_t the autocovariance at lag t averaged over the chains
/// (each about its own mean, divided by N), W their mean variance and var⁺ = (N − 1)/N W + B/N
/// the pooled variance; τ̂ = −1 + 2 Σ ρ̂_t over Geyer's initial positive sequence of pair sums
/// ρ̂_2k + ρ̂_2k+1, made monotone, plus the next even lag's ρ̂ when positive; ESS = M N / τ̂,
/// with τ̂ at least 1/log₁₀(M N). A chain set that does not vary has no ESS (NaN), nor do
/// chains of fewer than three draws.
pub fn split_chain_ess(chains: &[Vec<f64>]) -> f64 {
    let n = chains.first().map_or(0, Vec::len);
    let mc = chains.len();
    if n < 3 || mc == 0 {
        return f64::NAN;
    }
    // Autocovariances of every chain at every lag, averaged (FFT, zero-padded to ≥ 2N).
    let mut acov = vec![0.0; n];
    let mut means = Vec::with_capacity(mc);
    for x in chains {
        let mean = x.iter().sum::<f64>() / n as f64;
        means.push(mean);
        for (a, c) in acov.iter_mut().zip(autocovariance(x, mean)) {
            *a += c / mc as f64;
        }
    }
    // W: the chains' mean sample variance (denominator N − 1).
    let mean_var = acov[0] * n as f64 / (n as f64 - 1.0);
    let mut var_plus = mean_var * (n as f64 - 1.0) / n as f64;
    if mc > 1 {
        let grand = means.iter().sum::<f64>() / mc as f64;
        var_plus += means.iter().map(|m| (m - grand).powi(2)).sum::<f64>() / (mc as f64 - 1.0);
    }
    if !(var_plus > 0.0 && var_plus.is_finite()) {
        return f64::NAN;
    }
    let rho = |t: usize| 1.0 - (mean_var - acov[t]) / var_plus;
    // Geyer's initial positive sequence.
    let mut r = vec![0.0; n];
    r[0] = 1.0;
    r[1] = rho(1);
    let mut t = 0;
    let (mut even, mut odd) = (1.0, r[1]);
    while t + 5 < n && even + odd > 0.0 {
        t += 2;
        even = rho(t);
        odd = rho(t + 1);
        if even + odd >= 0.0 {
            r[t] = even;
            r[t + 1] = odd;
        }
    }
    let max_t = t;
    if even > 0.0 {
        r[max_t] = even;
    }
    // Geyer's initial monotone sequence.
    let mut t = 0;
    while t + 4 <= max_t {
        t += 2;
        if r[t] + r[t + 1] > r[t - 2] + r[t - 1] {
            r[t] = (r[t - 2] + r[t - 1]) / 2.0;
            r[t + 1] = r[t];
        }
    }
    let total = (mc * n) as f64;
    let tau = -1.0 + 2.0 * r[..max_t].iter().sum::<f64>() + r[max_t];
    total / tau.max(1.0 / total.log10())
}

/// The autocovariance of `x` about `mean` at every lag 0..N, Σ (x_i − mean)(x_{i+t} − mean)/N,
/// by a zero-padded FFT.
fn autocovariance(x: &[f64], mean: f64) -> Vec<f64> {
    let n = x.len();
    let size = (2 * n).next_power_of_two();
    let mut re = vec![0.0; size];
    let mut im = vec![0.0; size];
    for (r, v) in re.iter_mut().zip(x) {
        *r = v - mean;
    }
    fft(&mut re, &mut im, false);
    for (r, i) in re.iter_mut().zip(im.iter_mut()) {
        *r = *r * *r + *i * *i;
        *i = 0.0;
    }
    fft(&mut re, &mut im, true);
    re.truncate(n);
    for v in &mut re {
        *v /= (size * n) as f64;
    }
    re
}

/// In-place iterative radix-2 FFT of a power-of-two length (unscaled; `inverse` flips the
/// sign of the exponent).
fn fft(re: &mut [f64], im: &mut [f64], inverse: bool) {
    let n = re.len();
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let sign = if inverse { 1.0 } else { -1.0 };
    let mut len = 2;
    while len <= n {
        let ang = sign * 2.0 * std::f64::consts::PI / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (s, c) = (ang * k as f64).sin_cos();
                let (a, b) = (start + k, start + k + len / 2);
                let tr = re[b] * c - im[b] * s;
                let ti = re[b] * s + im[b] * c;
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
            }
        }
        len <<= 1;
    }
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
        // Bulk ESS: about W n for white noise, about W n / 19 for the AR(1) chain; tail ESS
        // of white noise about W n too.
        let total = (walkers * n) as f64;
        let b = bulk_ess(&white);
        assert!((b / total - 1.0).abs() < 0.1, "bulk ESS {b}");
        let t = tail_ess(&white);
        assert!((t / total - 1.0).abs() < 0.15, "tail ESS {t}");
        let b = bulk_ess(&ar);
        assert!((total / b - 19.0).abs() < 4.0, "AR(1) bulk ESS {b}");
        assert!(tail_ess(&ar) < total / 5.0);
        // Monotone changes of scale leave both unchanged (ranks and quantile indicators).
        let cubed: Vec<Vec<f64>> = ar
            .iter()
            .map(|x| x.iter().map(|v| v * v * v + 2.0 * v).collect())
            .collect();
        assert!((bulk_ess(&cubed) - bulk_ess(&ar)).abs() < 1e-6 * bulk_ess(&ar));
        assert!((tail_ess(&cubed) - tail_ess(&ar)).abs() < 1e-6 * tail_ess(&ar));
        // A walker whose second half is shifted: the split chains disagree, the ESS drops.
        assert!(bulk_ess(&shifted) < 0.5 * total);
        // Too short, or never moving: no estimate.
        assert!(bulk_ess(&[vec![1.0, 2.0]]).is_nan());
        assert!(split_chain_ess(&[vec![2.0; 10], vec![2.0; 10]]).is_nan());
        assert!(integrated_time(&[vec![1.0]]).0.is_nan());
        assert_eq!(integrated_time(&[vec![2.0; 10]]), (f64::INFINITY, false));
    }

    /// The FFT autocovariance is the direct sum.
    #[test]
    fn the_fft_autocovariance_is_the_direct_sum() {
        let x: Vec<f64> = (0..37)
            .map(|i| ((i * 7919) % 23) as f64 - 0.3 * i as f64)
            .collect();
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let fast = autocovariance(&x, mean);
        for (t, f) in fast.iter().enumerate() {
            let direct: f64 = (0..x.len() - t)
                .map(|i| (x[i] - mean) * (x[i + t] - mean))
                .sum::<f64>()
                / x.len() as f64;
            assert!((f - direct).abs() < 1e-9, "lag {t}: {f} vs {direct}");
        }
    }
}
