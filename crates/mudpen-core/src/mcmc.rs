//! The affine-invariant ensemble sampler (Goodman & Weare 2010, the "stretch move" of emcee),
//! optionally mixed with differential-evolution moves (ter Braak 2006; emcee's `DEMove`,
//! Nelson et al. 2014). Its convergence diagnostics (the integrated autocorrelation time, the
//! effective sample size and the R-hats) are in [`crate::stats`], over [`Chain::traces`].
//!
//! Hand-written, because no maintained crate fits. The `emcee` crate (0.3, last released for
//! rand 0.4-era APIs) runs its walkers sequentially from one shared generator, so its result
//! depends on the order of the evaluations; `ganesh` brings a whole minimisation framework with
//! its own parameter types. Here the whole algorithm is about sixty lines, and the property the
//! project needs is in its structure: every random number a walker uses at an iteration comes
//! from its own stream, derived from `(seed, walker, iteration)` alone, and the walkers of one
//! half-ensemble are updated in parallel against a frozen copy of the other half. The chain is
//! therefore bit-identical on any thread count.
//!
//! The stretch move (Goodman & Weare 2010, Eq. 7): walker k of one half picks a walker j of the
//! other half uniformly, draws z from g(z) ∝ 1/√z on [1/a, a], proposes
//! y = x_j + z (x_k − x_j) and accepts with probability min(1, z^(d−1) p(y)/p(x_k)).
//!
//! The differential-evolution move (ter Braak 2006, the "DE-MC" of emcee's `DEMove`): walker k
//! picks two distinct walkers j₁, j₂ of the other half, proposes
//! y = x_k + γ (x_j₁ − x_j₂) and accepts with probability min(1, p(y)/p(x_k)). γ is
//! γ₀ (1 + 10⁻⁵ ε), ε ~ N(0, 1), with γ₀ = 2.38/√(2d), the optimal scale for a Gaussian target
//! (ter Braak's and emcee's default); with probability [`DE_MODE_HOP`] γ = 1 instead, which
//! swaps the walker between the modes of a multi-modal target (ter Braak's "every 10th
//! generation"). The proposal is symmetric given the frozen other half, as the stretch move's
//! is, so each half-update keeps the target invariant. Unlike the stretch move, whose steps
//! scale with the walker's distance to one partner, the DE move steps along the differences of
//! the other half, at the posterior's own scale in every direction: it mixes better along
//! narrow correlated directions in more than a few dimensions (ter Braak 2006, §4; emcee's
//! documentation of its moves).
//!
//! The snooker move (ter Braak & Vrugt 2008, §2.2; emcee's `DESnookerMove`): walker k picks
//! three distinct walkers z, z₁, z₂ of the other half and proposes a step along the line
//! through z and x_k, y = x_k + γ_s ((z₁ − z₂)·e) e with e = (x_k − z)/|x_k − z| and
//! γ_s = [`SNOOKER_GAMMA`], accepted with probability min(1, (|y − z|/|x_k − z|)^(d−1)
//! p(y)/p(x_k)). Its lines fan out from the other walkers, so on a curved ridge its steps
//! turn with the ridge where the DE move's stay parallel to the other walkers' differences.
//!
//! With `snooker_fraction` s and `de_fraction` f, every walker at every iteration makes a
//! snooker move with probability s, else a DE move with probability f, else a stretch move,
//! the choices drawn from its own stream. A mixture of moves that each keep the target
//! invariant keeps it invariant. With s = 0 (or f = 0) no such choice is drawn, so the chain
//! is the one the remaining moves give alone.
//!
//! Pure: no I/O. The log-density is any `Fn(&[f64]) -> f64 + Sync`; −∞ (or NaN) marks a point
//! outside the support.
//!
//! Early rejection ([`run_ensemble`]): a move's acceptance draw r is taken before its
//! proposal y is evaluated, so the threshold ln p(y) must beat, ln p(x) + ln r − ln J, is
//! known in advance. A log-density that is a sum of bounded terms (the posterior's, one term
//! per published number) can stop once its partial sum plus the largest values the remaining
//! terms can take falls below the threshold. This is exact, not an approximation (unlike
//! "delayed acceptance" with a surrogate): the rejected proposal's value is never stored, and
//! the decision is the one the full evaluation would have made, so the chain is unchanged bit
//! for bit. The random streams are unchanged too: r was already the move's last draw.

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

use crate::seed::splitmix64;
use crate::stats::standard_normal;

/// Default stretch scale a of the proposal g(z) ∝ 1/√z on [1/a, a]: Goodman & Weare's value,
/// also emcee's default.
pub const DEFAULT_STRETCH: f64 = 2.0;

/// Probability that a differential-evolution move uses γ = 1 (a mode hop) instead of γ₀.
pub const DE_MODE_HOP: f64 = 0.1;

/// The snooker move's scale γ_s (emcee's `DESnookerMove` default; ter Braak & Vrugt 2008
/// draw it uniformly from [1.2, 2.2], of which it is the middle).
pub const SNOOKER_GAMMA: f64 = 1.7;

/// Relative jitter of the differential-evolution scale γ (emcee's `sigma`).
pub const DE_JITTER: f64 = 1e-5;
/// Relative margin by which the floor handed to an early-stopping log-density
/// ([`run_ensemble`]) lies below the acceptance threshold: far above the rounding error of the
/// acceptance test, so that a proposal stopped below the floor is one the exact test rejects.
pub const EARLY_REJECT_MARGIN: f64 = 1e-9;

/// Settings of one ensemble run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StretchSettings {
    /// Iterations (each moves every walker once).
    pub iterations: usize,
    /// Stretch scale a > 1 (default [`DEFAULT_STRETCH`]).
    pub stretch: f64,
    /// Probability in [0, 1] that a walker's move is a differential-evolution move rather than
    /// a stretch move (0: the plain stretch move), among the moves that are not snooker moves.
    pub de_fraction: f64,
    /// Probability in [0, 1] that a walker's move is a snooker move (0: none).
    pub snooker_fraction: f64,
    /// Seed of every walker's streams.
    pub seed: u64,
}

/// Why the sampler could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SamplerError {
    /// The ensemble must have an even number of walkers, at least twice the dimension.
    #[error("{walkers} walkers in {dim} dimensions: need an even number >= 2 x {dim}")]
    Walkers {
        /// Number of walkers given.
        walkers: usize,
        /// Dimension.
        dim: usize,
    },
    /// A start point has no finite log-density.
    #[error("walker {walker} starts where the log-density is {value}")]
    Start {
        /// The walker.
        walker: usize,
        /// Its log-density.
        value: f64,
    },
    /// Start points of different lengths.
    #[error("walker {walker} starts with {len} coordinates, walker 0 with {dim}")]
    Dimension {
        /// The walker.
        walker: usize,
        /// Its length.
        len: usize,
        /// Walker 0's length.
        dim: usize,
    },
    /// The stretch scale must be > 1.
    #[error("stretch scale a = {0}: must be finite and > 1")]
    Stretch(f64),
    /// The fraction of differential-evolution moves must lie in [0, 1], and the DE move
    /// needs at least two walkers in each half.
    #[error("differential-evolution fraction {fraction} with {walkers} walkers: need a fraction in [0, 1], and >= 4 walkers when it is > 0")]
    DeFraction {
        /// The fraction given.
        fraction: f64,
        /// Number of walkers.
        walkers: usize,
    },
    /// The fraction of snooker moves must lie in [0, 1], and the snooker move needs at least
    /// three walkers in each half.
    #[error("snooker fraction {fraction} with {walkers} walkers: need a fraction in [0, 1], and >= 6 walkers when it is > 0")]
    SnookerFraction {
        /// The fraction given.
        fraction: f64,
        /// Number of walkers.
        walkers: usize,
    },
}

/// The stored chain: every walker's position and log-density at every iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Dimension d.
    pub dim: usize,
    /// Number of walkers W.
    pub walkers: usize,
    /// Number of stored iterations n (the start is not stored).
    pub iterations: usize,
    /// Positions, `[iteration][walker][coordinate]` flattened.
    pub positions: Vec<f64>,
    /// Log-densities, `[iteration][walker]` flattened.
    pub log_prob: Vec<f64>,
    /// Accepted moves per walker.
    pub accepted: Vec<u64>,
    /// Log-density evaluations (one per walker and iteration).
    pub evaluations: u64,
}

impl Chain {
    /// The position of `walker` at `iteration`.
    pub fn position(&self, iteration: usize, walker: usize) -> &[f64] {
        let at = (iteration * self.walkers + walker) * self.dim;
        &self.positions[at..at + self.dim]
    }

    /// The log-density of `walker` at `iteration`.
    pub fn log_prob_at(&self, iteration: usize, walker: usize) -> f64 {
        self.log_prob[iteration * self.walkers + walker]
    }

    /// Coordinate `i` of `walker` at iterations `from..`.
    pub fn trace(&self, walker: usize, i: usize, from: usize) -> Vec<f64> {
        (from..self.iterations)
            .map(|t| self.position(t, walker)[i])
            .collect()
    }

    /// Coordinate `i` of every walker at iterations `from..`: one trace per walker, the input
    /// of the convergence diagnostics ([`crate::stats::integrated_time`] and the R-hats).
    pub fn traces(&self, i: usize, from: usize) -> Vec<Vec<f64>> {
        (0..self.walkers).map(|w| self.trace(w, i, from)).collect()
    }

    /// Fraction of accepted moves over all walkers.
    pub fn acceptance(&self) -> f64 {
        let total = (self.walkers * self.iterations) as f64;
        if total == 0.0 {
            return 0.0;
        }
        self.accepted.iter().sum::<u64>() as f64 / total
    }
}

/// SplitMix64's output function of `z` ([`splitmix64`] from the state `z`): a bijective mix of
/// 64 bits.
fn mix(mut z: u64) -> u64 {
    splitmix64(&mut z)
}

/// The random stream of `walker` at `iteration`, from `(seed, walker, iteration)` alone.
/// `iteration = u64::MAX` is reserved for the start points.
pub fn walker_rng(seed: u64, walker: u64, iteration: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(mix(mix(mix(seed) ^ walker) ^ iteration))
}

/// One move of walker `k` against the other half `other`: a differential-evolution move with
/// probability `de_fraction`, else a stretch move. Returns the new position and log-density
/// and whether the move was accepted.
fn ensemble_move(
    x: &[f64],
    lp: f64,
    other: &[Vec<f64>],
    settings: &StretchSettings,
    rng: &mut Xoshiro256PlusPlus,
    log_prob: &(dyn Fn(&[f64], f64) -> f64 + Sync),
) -> (Vec<f64>, f64, bool) {
    let d = x.len();
    // With no snooker (or no DE) moves, no choice is drawn: the stream is the other moves'.
    let snooker =
        settings.snooker_fraction > 0.0 && rng.random::<f64>() < settings.snooker_fraction;
    let de = !snooker && settings.de_fraction > 0.0 && rng.random::<f64>() < settings.de_fraction;
    let (y, ln_jacobian): (Vec<f64>, f64) = if snooker {
        let n = other.len();
        // Three distinct walkers: j0, then j1 among the rest, then j2 among the remaining.
        let j0 = rng.random_range(0..n);
        let j1 = (j0 + rng.random_range(1..n)) % n;
        let mut j2 = rng.random_range(0..n - 2);
        for j in [j0.min(j1), j0.max(j1)] {
            if j2 >= j {
                j2 += 1;
            }
        }
        let z = &other[j0];
        let dist = |p: &[f64]| {
            p.iter()
                .zip(z)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let r = dist(x);
        if !(r > 0.0 && r.is_finite()) {
            // On the anchor itself: no line to move along, the move is a rejection.
            let _: f64 = rng.random();
            return (x.to_vec(), lp, false);
        }
        let proj: f64 = x
            .iter()
            .zip(z)
            .zip(other[j1].iter().zip(&other[j2]))
            .map(|((xk, zk), (a, b))| (a - b) * (xk - zk) / r)
            .sum();
        let y: Vec<f64> = x
            .iter()
            .zip(z)
            .map(|(xk, zk)| xk + SNOOKER_GAMMA * proj * (xk - zk) / r)
            .collect();
        let ry = dist(&y);
        (y, (d as f64 - 1.0) * (ry.ln() - r.ln()))
    } else if de {
        let j1 = rng.random_range(0..other.len());
        let j2 = (j1 + rng.random_range(1..other.len())) % other.len();
        let gamma = if rng.random::<f64>() < DE_MODE_HOP {
            1.0
        } else {
            2.38 / (2.0 * d as f64).sqrt() * (1.0 + DE_JITTER * standard_normal(rng))
        };
        let y = x
            .iter()
            .zip(other[j1].iter().zip(&other[j2]))
            .map(|(xk, (a, b))| xk + gamma * (a - b))
            .collect();
        (y, 0.0)
    } else {
        let a = settings.stretch;
        let j = rng.random_range(0..other.len());
        let u: f64 = rng.random();
        // Inverse CDF of g(z) ∝ 1/√z on [1/a, a].
        let z = ((a - 1.0) * u + 1.0).powi(2) / a;
        let y = other[j]
            .iter()
            .zip(x)
            .map(|(xj, xk)| xj + z * (xk - xj))
            .collect();
        (y, (d as f64 - 1.0) * z.ln())
    };
    // The acceptance draw is the move's last draw; it is taken before the evaluation so that
    // the log-density can stop as soon as it knows the proposal is rejected.
    let r: f64 = rng.random();
    let floor = lp + r.ln() - ln_jacobian - EARLY_REJECT_MARGIN * (1.0 + lp.abs());
    let lp_y = log_prob(&y, floor);
    let lp_y = if lp_y.is_nan() {
        f64::NEG_INFINITY
    } else {
        lp_y
    };
    let ln_ratio = ln_jacobian + lp_y - lp;
    if lp_y > f64::NEG_INFINITY && r.ln() < ln_ratio {
        (y, lp_y, true)
    } else {
        (x.to_vec(), lp, false)
    }
}

/// Runs the ensemble from `start` (one point per walker) for `settings.iterations`
/// iterations on the current rayon pool, with stretch moves mixed with a fraction
/// `settings.de_fraction` of differential-evolution moves. `on_iter(iteration, acceptance_so_far)` is called
/// after each iteration from the calling thread.
///
/// Each iteration updates the first half of the walkers (in parallel) against the second, then
/// the second half against the updated first. Walker k's random numbers at iteration t come
/// from [`walker_rng`]`(seed, k, t)`, so the chain does not depend on the thread count.
///
/// ```
/// use mudpen_core::mcmc::{run_stretch, StretchSettings};
/// let log_prob = |x: &[f64]| -0.5 * x.iter().map(|v| v * v).sum::<f64>();
/// let start: Vec<Vec<f64>> = (0..8).map(|k| vec![0.1 * k as f64, -0.05 * k as f64]).collect();
/// let s = StretchSettings { iterations: 200, stretch: 2.0, de_fraction: 0.0, snooker_fraction: 0.0, seed: 1 };
/// let chain = run_stretch(&log_prob, &start, &s, &|_, _| {}).unwrap();
/// assert_eq!(chain.iterations, 200);
/// assert!(chain.acceptance() > 0.2);
/// ```
pub fn run_stretch(
    log_prob: &(dyn Fn(&[f64]) -> f64 + Sync),
    start: &[Vec<f64>],
    settings: &StretchSettings,
    on_iter: &(dyn Fn(usize, f64) + Sync),
) -> Result<Chain, SamplerError> {
    run_ensemble(&|x, _| log_prob(x), start, settings, on_iter)
}

/// [`run_stretch`] with a log-density that may stop early: `log_prob(y, floor)` returns the
/// log-density at y, or any value ≤ `floor` (−∞, say) once it knows that the log-density is
/// below `floor`. The move rejects every proposal whose log-density is below `floor`
/// (`floor` is the acceptance threshold, lowered by [`EARLY_REJECT_MARGIN`] relative), so the
/// chain is bit-identical to [`run_stretch`]'s with the exact log-density: only the work spent
/// on proposals that are rejected anyway is saved. The start points are evaluated with
/// `floor` = −∞.
///
/// ```
/// use mudpen_core::mcmc::{run_ensemble, run_stretch, StretchSettings};
/// // A sum of non-positive terms: a partial sum bounds the whole from above.
/// let exact = |x: &[f64]| -0.5 * x.iter().map(|v| v * v).sum::<f64>();
/// let early = |x: &[f64], floor: f64| {
///     let mut partial = 0.0;
///     for v in x {
///         partial -= 0.5 * v * v;
///         if partial < floor {
///             return f64::NEG_INFINITY;
///         }
///     }
///     exact(x)
/// };
/// let start: Vec<Vec<f64>> = (0..8).map(|k| vec![0.1 * k as f64, -0.05 * k as f64]).collect();
/// let s = StretchSettings { iterations: 200, stretch: 2.0, de_fraction: 0.5, snooker_fraction: 0.0, seed: 1 };
/// let a = run_stretch(&exact, &start, &s, &|_, _| {}).unwrap();
/// let b = run_ensemble(&early, &start, &s, &|_, _| {}).unwrap();
/// assert_eq!(a, b);
/// ```
pub fn run_ensemble(
    log_prob: &(dyn Fn(&[f64], f64) -> f64 + Sync),
    start: &[Vec<f64>],
    settings: &StretchSettings,
    on_iter: &(dyn Fn(usize, f64) + Sync),
) -> Result<Chain, SamplerError> {
    let walkers = start.len();
    let dim = start.first().map_or(0, Vec::len);
    if walkers % 2 != 0 || walkers < 2 * dim.max(1) {
        return Err(SamplerError::Walkers { walkers, dim });
    }
    if let Some((walker, p)) = start.iter().enumerate().find(|(_, p)| p.len() != dim) {
        return Err(SamplerError::Dimension {
            walker,
            len: p.len(),
            dim,
        });
    }
    let a = settings.stretch;
    if !(a.is_finite() && a > 1.0) {
        return Err(SamplerError::Stretch(a));
    }
    let f = settings.de_fraction;
    if !((0.0..=1.0).contains(&f) && (f == 0.0 || walkers >= 4)) {
        return Err(SamplerError::DeFraction {
            fraction: f,
            walkers,
        });
    }
    let s = settings.snooker_fraction;
    if !((0.0..=1.0).contains(&s) && (s == 0.0 || walkers >= 6)) {
        return Err(SamplerError::SnookerFraction {
            fraction: s,
            walkers,
        });
    }
    let mut x: Vec<Vec<f64>> = start.to_vec();
    let mut lp: Vec<f64> = x
        .par_iter()
        .map(|p| log_prob(p, f64::NEG_INFINITY))
        .collect();
    if let Some((walker, &value)) = lp.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(SamplerError::Start { walker, value });
    }
    let n = settings.iterations;
    let half = walkers / 2;
    let mut positions = Vec::with_capacity(n * walkers * dim);
    let mut log_probs = Vec::with_capacity(n * walkers);
    let mut accepted = vec![0u64; walkers];
    for t in 0..n {
        for (lo, hi, olo, ohi) in [(0, half, half, walkers), (half, walkers, 0, half)] {
            let other: Vec<Vec<f64>> = x[olo..ohi].to_vec();
            // One walker per task: with early rejection a move costs from one case to all of
            // them, and rayon's default leaves of several walkers would leave a thread idle
            // while the other finishes a leaf.
            let moved: Vec<(Vec<f64>, f64, bool)> = (lo..hi)
                .into_par_iter()
                .with_max_len(1)
                .map(|k| {
                    let mut rng = walker_rng(settings.seed, k as u64, t as u64);
                    ensemble_move(&x[k], lp[k], &other, settings, &mut rng, log_prob)
                })
                .collect();
            for (k, (y, l, acc)) in (lo..hi).zip(moved) {
                x[k] = y;
                lp[k] = l;
                accepted[k] += u64::from(acc);
            }
        }
        for (p, l) in x.iter().zip(&lp) {
            positions.extend_from_slice(p);
            log_probs.push(*l);
        }
        let acc = accepted.iter().sum::<u64>() as f64 / ((t + 1) * walkers) as f64;
        on_iter(t + 1, acc);
    }
    Ok(Chain {
        dim,
        walkers,
        iterations: n,
        positions,
        log_prob: log_probs,
        accepted,
        evaluations: (walkers + n * walkers) as u64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::{integrated_time, split_rhat};

    /// A correlated 3-D Gaussian: mean μ, covariance Σ = L Lᵀ with L lower triangular.
    struct Gaussian {
        mean: [f64; 3],
        l: [[f64; 3]; 3],
        cov: [[f64; 3]; 3],
    }

    fn gaussian() -> Gaussian {
        // Scales spanning two decades and correlations of about 0.9 and -0.5.
        let l = [[1.0, 0.0, 0.0], [0.09, 0.0436, 0.0], [0.0, -11.5, 5.0]];
        let mut cov = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] = (0..3).map(|k| l[i][k] * l[j][k]).sum();
            }
        }
        Gaussian {
            mean: [2.0, -1.0, 30.0],
            l,
            cov,
        }
    }

    impl Gaussian {
        /// −½ |L⁻¹ (x − μ)|², by forward substitution.
        fn log_prob(&self, x: &[f64]) -> f64 {
            let mut z = [0.0; 3];
            for i in 0..3 {
                let s: f64 = (0..i).map(|k| self.l[i][k] * z[k]).sum();
                z[i] = (x[i] - self.mean[i] - s) / self.l[i][i];
            }
            -0.5 * z.iter().map(|v| v * v).sum::<f64>()
        }
    }

    fn start(walkers: usize, seed: u64) -> Vec<Vec<f64>> {
        (0..walkers)
            .map(|k| {
                let mut rng = walker_rng(seed, k as u64, u64::MAX);
                // A small ball far from the mode: burn-in must find it.
                vec![
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                ]
            })
            .collect()
    }

    #[test]
    fn recovers_a_correlated_gaussian_within_its_monte_carlo_error() {
        recovers_the_gaussian(0.0, 0.0, [1, 2, 3]);
    }

    #[test]
    fn recovers_the_gaussian_with_snooker_moves() {
        // Mixed with DE moves, and snooker moves alone.
        recovers_the_gaussian(1.0, 0.3, [8, 9]);
        recovers_the_gaussian(0.0, 1.0, [10, 11]);
    }

    #[test]
    fn recovers_the_gaussian_with_differential_evolution_moves() {
        // Mixed with stretch moves, and DE moves alone.
        recovers_the_gaussian(0.5, 0.0, [4, 5]);
        recovers_the_gaussian(1.0, 0.0, [6, 7]);
    }

    #[allow(clippy::needless_range_loop)] // i, j index a covariance matrix
    fn recovers_the_gaussian<const N: usize>(
        de_fraction: f64,
        snooker_fraction: f64,
        seeds: [u64; N],
    ) {
        let g = gaussian();
        let lp = |x: &[f64]| g.log_prob(x);
        let burn = 1000;
        for seed in seeds {
            let s = StretchSettings {
                iterations: 6000,
                stretch: DEFAULT_STRETCH,
                de_fraction,
                snooker_fraction,
                seed,
            };
            let chain = run_stretch(&lp, &start(24, seed), &s, &|_, _| {}).unwrap();
            let acc = chain.acceptance();
            assert!((0.2..0.8).contains(&acc), "acceptance {acc}");
            let n = chain.iterations - burn;
            let samples = (chain.walkers * n) as f64;
            let mean = |i: usize| {
                (0..chain.walkers)
                    .flat_map(|w| chain.trace(w, i, burn))
                    .sum::<f64>()
                    / samples
            };
            let m: Vec<f64> = (0..3).map(mean).collect();
            for i in 0..3 {
                let (tau, reliable) = integrated_time(&chain.traces(i, burn));
                assert!(reliable, "seed {seed}: tau {tau} for {n} iterations");
                assert!(tau > 1.0 && tau < 200.0, "tau {tau}");
                let rhat = split_rhat(&chain.traces(i, burn));
                assert!((rhat - 1.0).abs() < 0.02, "R-hat {rhat}");
                // Monte Carlo standard error of the mean: sd √(τ / (W n)).
                let se = (g.cov[i][i] * tau / samples).sqrt();
                assert!(
                    (m[i] - g.mean[i]).abs() < 4.0 * se,
                    "seed {seed} mean[{i}] = {} vs {} (se {se})",
                    m[i],
                    g.mean[i]
                );
            }
            // Covariances: relative MC error of a variance is about √(2τ/N); of a
            // correlation, (1-ρ²)√(τ/N). Use 5 such errors.
            for i in 0..3 {
                for j in 0..3 {
                    let c = (0..chain.walkers)
                        .flat_map(|w| {
                            let xi = chain.trace(w, i, burn);
                            let xj = chain.trace(w, j, burn);
                            xi.into_iter()
                                .zip(xj)
                                .map(|(a, b)| (a - m[i]) * (b - m[j]))
                                .collect::<Vec<_>>()
                        })
                        .sum::<f64>()
                        / samples;
                    let (tau, _) = integrated_time(&chain.traces(i, burn));
                    let scale = (g.cov[i][i] * g.cov[j][j]).sqrt();
                    let tol = 5.0 * (2.0 * tau / samples).sqrt() * scale;
                    assert!(
                        (c - g.cov[i][j]).abs() < tol,
                        "seed {seed} cov[{i}][{j}] = {c} vs {} (tol {tol})",
                        g.cov[i][j]
                    );
                }
            }
        }
    }

    /// An early-stopping log-density (a sum of non-positive terms, stopped once the partial
    /// sum is below the floor) leaves the chain bit-identical, for both moves and any thread
    /// count, and is stopped on most rejected proposals.
    #[test]
    fn early_rejection_leaves_the_chain_unchanged() {
        let scales = [1.0, 0.5, 2.0];
        let exact = |x: &[f64]| {
            x.iter()
                .zip(scales)
                .map(|(v, s)| -0.5 * (v / s).powi(2))
                .sum::<f64>()
        };
        let stopped = std::sync::atomic::AtomicU64::new(0);
        let early = |x: &[f64], floor: f64| {
            let mut partial = 0.0;
            for (v, s) in x.iter().zip(scales) {
                partial += -0.5 * (v / s).powi(2);
                if partial < floor {
                    stopped.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    return f64::NEG_INFINITY;
                }
            }
            exact(x)
        };
        for (de_fraction, snooker_fraction) in [(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (0.5, 0.4)] {
            let s = StretchSettings {
                iterations: 400,
                stretch: DEFAULT_STRETCH,
                de_fraction,
                snooker_fraction,
                seed: 3,
            };
            let on = |threads: usize, f: &(dyn Fn(&[f64], f64) -> f64 + Sync)| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| run_ensemble(f, &start(12, 3), &s, &|_, _| {}).unwrap())
            };
            let reference = run_stretch(&exact, &start(12, 3), &s, &|_, _| {}).unwrap();
            let before = stopped.load(std::sync::atomic::Ordering::Relaxed);
            assert_eq!(on(1, &early), reference, "DE fraction {de_fraction}");
            assert_eq!(on(3, &early), reference, "DE fraction {de_fraction}");
            let n = stopped.load(std::sync::atomic::Ordering::Relaxed) - before;
            let rejected =
                2 * (s.iterations * 12) as u64 - 2 * reference.accepted.iter().sum::<u64>();
            assert!(n > rejected / 4, "{n} stopped of {rejected} rejected");
        }
    }

    #[test]
    fn the_chain_does_not_depend_on_the_thread_count() {
        let g = gaussian();
        let lp = |x: &[f64]| g.log_prob(x);
        let s = StretchSettings {
            iterations: 300,
            stretch: DEFAULT_STRETCH,
            de_fraction: 0.0,
            snooker_fraction: 0.0,
            seed: 9,
        };
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| run_stretch(&lp, &start(16, 9), &s, &|_, _| {}).unwrap())
        };
        let one = run(1);
        assert_eq!(one, run(3));
        assert_eq!(one, run(8));
        let de = StretchSettings {
            de_fraction: 0.5,
            snooker_fraction: 0.0,
            ..s
        };
        let run_de = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| run_stretch(&lp, &start(16, 9), &de, &|_, _| {}).unwrap())
        };
        let mixed = run_de(1);
        assert_eq!(mixed, run_de(3));
        assert_ne!(mixed.positions, one.positions);
        let sn = StretchSettings {
            snooker_fraction: 0.3,
            ..de
        };
        let run_sn = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| run_stretch(&lp, &start(16, 9), &sn, &|_, _| {}).unwrap())
        };
        let snooked = run_sn(1);
        assert_eq!(snooked, run_sn(4));
        assert_ne!(snooked.positions, mixed.positions);
        let other = run_stretch(
            &lp,
            &start(16, 9),
            &StretchSettings { seed: 10, ..s },
            &|_, _| {},
        )
        .unwrap();
        assert_ne!(one.positions, other.positions);
    }

    #[test]
    fn bad_ensembles_are_rejected() {
        let lp = |x: &[f64]| if x[0] > 0.0 { 0.0 } else { f64::NEG_INFINITY };
        let s = StretchSettings {
            iterations: 10,
            stretch: 2.0,
            de_fraction: 0.0,
            snooker_fraction: 0.0,
            seed: 0,
        };
        let pts = |k: usize| (0..k).map(|i| vec![1.0 + i as f64]).collect::<Vec<_>>();
        assert!(matches!(
            run_stretch(&lp, &pts(3), &s, &|_, _| {}),
            Err(SamplerError::Walkers { .. })
        ));
        let mut bad = pts(4);
        bad[2][0] = -1.0;
        assert_eq!(
            run_stretch(&lp, &bad, &s, &|_, _| {}),
            Err(SamplerError::Start {
                walker: 2,
                value: f64::NEG_INFINITY
            })
        );
        let s1 = StretchSettings { stretch: 1.0, ..s };
        assert!(matches!(
            run_stretch(&lp, &pts(4), &s1, &|_, _| {}),
            Err(SamplerError::Stretch(_))
        ));
        for (f, k) in [(1.5, 4), (-0.1, 4), (f64::NAN, 4), (0.5, 2)] {
            let sf = StretchSettings {
                de_fraction: f,
                snooker_fraction: 0.0,
                ..s
            };
            assert!(
                matches!(
                    run_stretch(&lp, &pts(k), &sf, &|_, _| {}),
                    Err(SamplerError::DeFraction { .. })
                ),
                "{f} {k}"
            );
        }
        for (f, k) in [(1.5, 6), (-0.1, 6), (f64::NAN, 6), (0.5, 4)] {
            let sf = StretchSettings {
                snooker_fraction: f,
                ..s
            };
            assert!(
                matches!(
                    run_stretch(&lp, &pts(k), &sf, &|_, _| {}),
                    Err(SamplerError::SnookerFraction { .. })
                ),
                "{f} {k}"
            );
        }
        // Snooker moves never leave the support either.
        let ss = StretchSettings {
            snooker_fraction: 1.0,
            ..s
        };
        let chain = run_stretch(&lp, &pts(6), &ss, &|_, _| {}).unwrap();
        assert!(chain.positions.iter().all(|&v| v > 0.0));
        // DE moves never leave the support either.
        let sd = StretchSettings {
            de_fraction: 1.0,
            snooker_fraction: 0.0,
            ..s
        };
        let chain = run_stretch(&lp, &pts(4), &sd, &|_, _| {}).unwrap();
        assert!(chain.positions.iter().all(|&v| v > 0.0));
        // Walkers never leave the support.
        let chain = run_stretch(&lp, &pts(4), &s, &|_, _| {}).unwrap();
        assert!(chain.positions.iter().all(|&v| v > 0.0));
    }
}
