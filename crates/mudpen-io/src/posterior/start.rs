//! The walkers' start points: a small ball around the init constants, or, after a pilot run,
//! a draw from the pilot's second-half moments, over-dispersed.

use rand::Rng;
use rayon::prelude::*;

use mudpen_core::mcmc::{walker_rng, Chain};
use mudpen_core::stats::{cholesky_lower, standard_normal};

use super::config::Coordinates;
use super::error::PosteriorError;
use super::likelihood::Posterior;

impl Posterior<'_> {
    /// The start points: a ball of edge `init_spread` around the init constants (σ at the rms
    /// relative error there), each from its walker's start stream; a point that does not
    /// simulate is redrawn (at most 100 times).
    pub(super) fn start_points(&self) -> Result<Vec<Vec<f64>>, PosteriorError> {
        let cfg = self.config;
        let init = self.init_unit.clone();
        let sigma_u = {
            let rms = self.init_model.as_ref().map_or(0.05, |m| {
                let s: f64 = self
                    .targets
                    .iter()
                    .zip(m)
                    .map(|(t, v)| ((v - t.record.paper) / t.record.paper).powi(2))
                    .sum();
                (s / m.len() as f64).sqrt()
            });
            cfg.sigma_unit(rms)
        };
        let centre: Vec<f64> = init.into_iter().chain(sigma_u).collect();
        const TRIES: usize = 100;
        (0..cfg.walkers)
            .into_par_iter()
            .map(|w| {
                for attempt in 0..TRIES {
                    let mut rng = walker_rng(cfg.seed, w as u64, u64::MAX - attempt as u64);
                    let p: Vec<f64> = centre
                        .iter()
                        .map(|&c| {
                            let x = c + cfg.init_spread * (rng.random::<f64>() - 0.5);
                            // Reflect into the open cube.
                            let x = if x < 0.0 { -x } else { x };
                            let x = if x > 1.0 { 2.0 - x } else { x };
                            x.clamp(1e-9, 1.0 - 1e-9)
                        })
                        .collect();
                    let p = self.to_sampler(p);
                    if self.log_density(&p).is_finite() {
                        return Ok(p);
                    }
                }
                Err(PosteriorError::Start {
                    walker: w,
                    tries: TRIES,
                })
            })
            .collect()
    }

    /// The main run's start after a pilot: walker w draws from N(m, k² Σ) truncated to the
    /// open prior box, with m and Σ the mean and covariance of the pilot's second half (all
    /// walkers, sampler coordinates) and k the config's `pilot_dispersion`, from the walker's
    /// own stream (so the start is thread-independent). A draw outside the box (unit
    /// coordinates; logit coordinates have none) or that does not simulate is redrawn, at most
    /// 1000 times.
    pub(super) fn dispersed_start(&self, pilot: &Chain) -> Result<Vec<Vec<f64>>, PosteriorError> {
        let cfg = self.config;
        let d = pilot.dim;
        let (mean, cov) = pilot_moments(pilot);
        let l = cholesky_lower(&cov).ok_or(PosteriorError::PilotCovariance)?;
        let k = cfg.pilot_dispersion;
        const TRIES: usize = 1000;
        (0..cfg.walkers)
            .into_par_iter()
            .map(|w| {
                let mut rng = walker_rng(pilot_seed(cfg.seed), w as u64, u64::MAX);
                for _ in 0..TRIES {
                    let z: Vec<f64> = (0..d).map(|_| standard_normal(&mut rng)).collect();
                    let p: Vec<f64> = (0..d)
                        .map(|i| mean[i] + k * (0..=i).map(|j| l[i][j] * z[j]).sum::<f64>())
                        .collect();
                    let inside = match cfg.coordinates {
                        Coordinates::Unit => p.iter().all(|x| *x > 0.0 && *x < 1.0),
                        Coordinates::Logit => true,
                    };
                    if inside && self.log_density(&p).is_finite() {
                        return Ok(p);
                    }
                }
                Err(PosteriorError::Start {
                    walker: w,
                    tries: TRIES,
                })
            })
            .collect()
    }
}

/// The mean and covariance (lower triangle, with a 1e-12 floor on the diagonal) of the pilot's
/// second half: all walkers, sampler coordinates.
pub(super) fn pilot_moments(pilot: &Chain) -> (Vec<f64>, Vec<Vec<f64>>) {
    let d = pilot.dim;
    let from = pilot.iterations / 2;
    let n = ((pilot.iterations - from) * pilot.walkers) as f64;
    let points = || {
        (from..pilot.iterations)
            .flat_map(move |t| (0..pilot.walkers).map(move |w| pilot.position(t, w)))
    };
    let mut mean = vec![0.0; d];
    for p in points() {
        for (m, x) in mean.iter_mut().zip(p) {
            *m += x / n;
        }
    }
    let mut cov = vec![vec![0.0; d]; d];
    for p in points() {
        for i in 0..d {
            for j in 0..=i {
                cov[i][j] += (p[i] - mean[i]) * (p[j] - mean[j]) / (n - 1.0);
            }
        }
    }
    for (i, row) in cov.iter_mut().enumerate() {
        // A floor keeps the factorisation defined if a coordinate has not moved at all.
        row[i] += 1e-12;
    }
    (mean, cov)
}

/// The seed of the pilot run's streams: another seed than the main run's, so the two runs
/// draw independent numbers.
pub(super) fn pilot_seed(seed: u64) -> u64 {
    seed ^ 0x5049_4C4F_5452_554E // "PILOTRUN"
}
