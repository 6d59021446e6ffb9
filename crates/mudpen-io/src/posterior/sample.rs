//! Sampling the posterior ([`sample_posterior`]): the start, the optional pilot run and the
//! main run of the ensemble sampler, and the outcome with its per-coordinate diagnostics and
//! kept sets.

use std::sync::atomic::Ordering;

use serde::Serialize;

use super::config::PosteriorConfig;
use super::error::PosteriorError;
use super::likelihood::Posterior;
use super::start::pilot_seed;
use crate::studies::ReferenceData;
use mudpen_core::mcmc::{run_ensemble, Chain, StretchSettings};
use mudpen_core::stats::{
    bulk_ess, effective_sample_size, integrated_time, rank_normalized_split_rhat, split_rhat,
    tail_ess,
};

/// Convergence diagnostics of one sampled coordinate (post burn-in).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    /// Coordinate name.
    pub name: String,
    /// Integrated autocorrelation time, iterations.
    pub tau: f64,
    /// Whether the post-burn-in chain is longer than 50 τ.
    pub tau_reliable: bool,
    /// Effective sample size W n / τ.
    pub ess: f64,
    /// Split R-hat across the walkers' half-chains.
    pub split_rhat: f64,
    /// Rank-normalised split R-hat (bulk and folded tails, the larger;
    /// [`mudpen_core::stats::rank_normalized_split_rhat`]).
    pub rank_rhat: f64,
    /// Bulk effective sample size ([`mudpen_core::stats::bulk_ess`]).
    pub bulk_ess: f64,
    /// Tail effective sample size ([`mudpen_core::stats::tail_ess`]).
    pub tail_ess: f64,
}

/// The largest rank-normalised split R-hat of a converged coordinate (Vehtari et al. 2021).
pub const CONVERGED_RHAT: f64 = 1.01;
/// The smallest bulk and tail effective sample size of a converged coordinate (Vehtari et al.
/// 2021).
pub const CONVERGED_ESS: f64 = 400.0;

impl Diagnostic {
    /// Whether this coordinate meets the convergence thresholds: rank-normalised split R-hat
    /// at most [`CONVERGED_RHAT`], bulk and tail ESS at least [`CONVERGED_ESS`] (false when
    /// any of them is not a number).
    pub fn converged(&self) -> bool {
        self.rank_rhat <= CONVERGED_RHAT
            && self.bulk_ess >= CONVERGED_ESS
            && self.tail_ess >= CONVERGED_ESS
    }
}

/// A posterior sample and how it was drawn.
#[derive(Debug, Clone)]
pub struct PosteriorOutcome {
    /// The sampled coordinates' names.
    pub names: Vec<String>,
    /// The full chain, unit-cube coordinates.
    pub chain: Chain,
    /// Burn-in iterations.
    pub burn_in: usize,
    /// The kept constant sets: parameter values then σ, with their log-posterior, walker and
    /// iteration.
    pub sets: Vec<KeptSet>,
    /// Diagnostics per coordinate.
    pub diagnostics: Vec<Diagnostic>,
    /// Likelihood evaluations, including the start points.
    pub evaluations: u64,
    /// Evaluations whose constants could not be simulated (among the cases an evaluation
    /// reached: one stopped early does not simulate the rest).
    pub failures: u64,
    /// Evaluations stopped early, their proposal proven rejected before every case was
    /// simulated ([`mudpen_core::mcmc::run_ensemble`]).
    pub stopped_early: u64,
    /// Stage simulations run, over all evaluations (at most the cases times the evaluations).
    pub stage_runs: u64,
    /// Fitted records.
    pub records: usize,
    /// The best draw (highest log-posterior), unit coordinates.
    pub best_unit: Vec<f64>,
    /// The pilot run's acceptance, when there was a pilot.
    pub pilot_acceptance: Option<f64>,
}

/// One kept posterior draw.
#[derive(Debug, Clone, PartialEq)]
pub struct KeptSet {
    /// Iteration (0-based, of the stored chain).
    pub iteration: usize,
    /// Walker.
    pub walker: usize,
    /// Log-posterior (up to a constant).
    pub log_posterior: f64,
    /// The fitted parameters' values, config order.
    pub values: Vec<f64>,
    /// The relative model error σ.
    pub model_error: f64,
}

/// Samples the posterior. Pure: no I/O; runs on the current rayon pool. `on_iter(iteration,
/// acceptance)` is called after every iteration from the calling thread. The same config gives
/// a bit-identical outcome at any thread count.
pub fn sample_posterior(
    config: &PosteriorConfig,
    reference: &ReferenceData,
    on_iter: &(dyn Fn(usize, f64) + Sync),
) -> Result<PosteriorOutcome, PosteriorError> {
    sample_posterior_cancellable(config, reference, on_iter, &crate::cancel::Cancel::new())
}

/// [`sample_posterior`], stopping with [`PosteriorError::Cancelled`] soon after `cancel` is
/// set: from then on every log-density is −∞ without a simulation, so the remaining
/// iterations reject every proposal at the cost of the random draws alone, and the outcome is
/// dropped. A flag that is never set changes nothing, the chain included.
pub fn sample_posterior_cancellable(
    config: &PosteriorConfig,
    reference: &ReferenceData,
    on_iter: &(dyn Fn(usize, f64) + Sync),
    cancel: &crate::cancel::Cancel,
) -> Result<PosteriorOutcome, PosteriorError> {
    let stopped = || -> Result<(), PosteriorError> {
        if cancel.is_cancelled() {
            Err(crate::cancel::Cancelled.into())
        } else {
            Ok(())
        }
    };
    let post = Posterior::new(config, reference)?;
    let ball = post.start_points();
    stopped()?;
    let ball = ball?;
    let lp = |x: &[f64], floor: f64| {
        if cancel.is_cancelled() {
            f64::NEG_INFINITY
        } else {
            post.log_density_above(x, floor)
        }
    };
    let (start, pilot_acceptance) = if config.pilot > 0 {
        let settings = StretchSettings {
            iterations: config.pilot,
            stretch: config.stretch,
            de_fraction: config.de_fraction,
            snooker_fraction: config.snooker_fraction,
            seed: pilot_seed(config.seed),
        };
        let pilot = run_ensemble(&lp, &ball, &settings, on_iter);
        stopped()?;
        let pilot = pilot?;
        let start = post.dispersed_start(&pilot);
        stopped()?;
        (start?, Some(pilot.acceptance()))
    } else {
        (ball, None)
    };
    let settings = StretchSettings {
        iterations: config.iterations,
        stretch: config.stretch,
        de_fraction: config.de_fraction,
        snooker_fraction: config.snooker_fraction,
        seed: config.seed,
    };
    let offset = config.pilot;
    let main_iter = |i: usize, acc: f64| on_iter(offset + i, acc);
    let chain = run_ensemble(&lp, &start, &settings, &main_iter);
    stopped()?;
    let mut chain = chain?;
    post.chain_to_unit(&mut chain);
    let names = config.coordinate_names();
    let burn = config.burn_in;
    let diagnostics = diagnostics_of(&chain, &names, burn);
    let sets = kept_sets(config, &chain);
    let best_unit = best_draw(&chain, burn);
    Ok(PosteriorOutcome {
        names,
        burn_in: burn,
        sets,
        diagnostics,
        evaluations: post.evaluations.load(Ordering::Relaxed),
        failures: post.failures.load(Ordering::Relaxed),
        stopped_early: post.stopped.load(Ordering::Relaxed),
        stage_runs: post.stages.load(Ordering::Relaxed),
        records: post.records(),
        best_unit,
        pilot_acceptance,
        chain,
    })
}

/// Each coordinate's diagnostics over the post-burn-in iterations.
fn diagnostics_of(chain: &Chain, names: &[String], burn: usize) -> Vec<Diagnostic> {
    names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let traces = chain.traces(i, burn);
            let (tau, tau_reliable) = integrated_time(&traces);
            Diagnostic {
                name: name.clone(),
                tau,
                tau_reliable,
                ess: effective_sample_size(&traces),
                split_rhat: split_rhat(&traces),
                rank_rhat: rank_normalized_split_rhat(&traces),
                bulk_ess: bulk_ess(&traces),
                tail_ess: tail_ess(&traces),
            }
        })
        .collect()
}

/// The `config.sets` kept sets, spread evenly over the post-burn-in draws.
fn kept_sets(config: &PosteriorConfig, chain: &Chain) -> Vec<KeptSet> {
    let burn = config.burn_in;
    let draws = (config.iterations - burn) * config.walkers;
    (0..config.sets)
        .map(|k| {
            let idx = k * draws / config.sets;
            let (t, w) = (burn + idx / config.walkers, idx % config.walkers);
            let (values, model_error) = config.values_at(chain.position(t, w));
            KeptSet {
                iteration: t,
                walker: w,
                log_posterior: chain.log_prob_at(t, w),
                values,
                model_error,
            }
        })
        .collect()
}

/// The post-burn-in draw of the highest log posterior (the first of equals), in unit
/// coordinates.
fn best_draw(chain: &Chain, burn: usize) -> Vec<f64> {
    let mut best = (f64::NEG_INFINITY, 0, 0);
    for t in burn..chain.iterations {
        for w in 0..chain.walkers {
            let l = chain.log_prob_at(t, w);
            if l > best.0 {
                best = (l, t, w);
            }
        }
    }
    chain.position(best.1, best.2).to_vec()
}
