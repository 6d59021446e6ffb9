//! `mudpen posterior`: the set of constants consistent with the paper's Section IV numbers, as
//! a Bayesian posterior sampled by MCMC, with its identifiability table and the model and
//! predictive bands of every study (documented in `docs/calibration.md`).
//!
//! The posterior is over the constants that a calibration config (`data/calibration.toml`)
//! fits, with that config's studies and exclusions; nothing else is fitted, and in particular
//! nothing of IV.B or IV.F (the calibration config rejects F, and B has no published numbers).
//!
//! - **Priors** are the config's bounds: uniform in the parameter's search scale (log-uniform
//!   for `scale = "log"`). The sampler works in the same unit-cube coordinates as the
//!   optimiser, where the prior is flat on [0, 1]^d.
//! - **Error model** of a published number p_i against the model value m_i(θ):
//!   p_i = m_i(θ) + e_i, e_i ~ N(0, (σ p_i)² + δ_i²/12). σ is a relative model-error term, the
//!   same for every record, sampled with a log-uniform prior (or fixed in the config); δ_i is
//!   the unit of the last printed digit of p_i (see [`printed_unit`]), so δ_i²/12 is the
//!   variance of the rounding to the printed digits.
//! - **Likelihood evaluations** run the fitted cases on the one stage simulator with the
//!   summary fast path (no output grid), exactly as the calibration optimiser's do. A constant
//!   set the core rejects or whose stage fails has zero likelihood: the move is rejected.
//! - **Sampler**: the affine-invariant ensemble sampler of [`mudpen_core::mcmc`] (stretch moves, mixed
//!   with a config's fractions of differential-evolution and snooker moves), parallel over the
//!   walkers of each half-ensemble; the chain is bit-identical on any thread count. The walkers
//!   move in the unit cube, or (`coordinates = "logit"`) in z = logit(u), unbounded, with the
//!   log-Jacobian of u(z) added to the log-posterior ([`logistic`], [`logit`]); the
//!   parameters listed in `sampler.linear` move in their value scaled linearly over their
//!   bounds instead of their log scale, again with the log-Jacobian added. The outcome's
//!   chain is always given in unit-cube coordinates.
//! - **Diagnostics** per coordinate ([`Diagnostic`]): τ and ESS, split and rank-normalised
//!   R-hat, bulk and tail ESS, and the [`Diagnostic::converged`] verdict against
//!   [`CONVERGED_RHAT`] and [`CONVERGED_ESS`].
//!
//! Layers: [`PosteriorConfig`] is parsed and validated purely ([`PosteriorToml::to_config`]);
//! [`sample_posterior`] is the pure core (no I/O, the current rayon pool); [`bands`] and
//! [`identifiability`] are pure post-processing; [`posterior_command`] reads the files, draws
//! the progress bar and writes the outputs. [`PosteriorSets`] reads a shipped sample
//! (`data/posterior.csv`) back for `mudpen paper`.
//!
//! Files: this module (the log-posterior and [`sample_posterior`]), `config` (the config
//! file), `bands` (sets on disk and the bands), `identifiability`, `command` (the CLI's
//! outputs) and `pointwise` (each published number's log-likelihood at given draws). The
//! sampler is the core's [`mudpen_core::mcmc`]; its diagnostics, the normal draws and the
//! pilot covariance's Cholesky factor are [`mudpen_core::stats`].

mod bands;
mod command;
mod config;
mod coordinates;
mod identifiability;
mod pointwise;

pub use bands::*;
pub use command::*;
pub use config::*;
pub use coordinates::*;
pub use identifiability::*;
pub use pointwise::*;

use std::sync::atomic::{AtomicU64, Ordering};

use mudpen_core::stage::stage_summary;
use rand::Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::calibrate::{CalibrateError, Group};
use crate::studies::{paper_cases, quantity, ReferenceData};
use mudpen_core::mcmc::{run_ensemble, walker_rng, Chain, SamplerError, StretchSettings};
use mudpen_core::stats::{
    bulk_ess, cholesky_lower, effective_sample_size, integrated_time, rank_normalized_split_rhat,
    split_rhat, standard_normal, tail_ess,
};

/// Default iterations of the ensemble.
pub const DEFAULT_ITERATIONS: usize = 2000;
/// Default edge of the start ball around the `init` constants, in unit-cube coordinates: one
/// hundredth of each prior range, small enough to start inside the best basin, large enough
/// for the stretch move to expand from.
pub const DEFAULT_INIT_SPREAD: f64 = 0.01;
/// Default over-dispersion of the main run's start after a pilot: 1.5 × the pilot's sd in every
/// direction (the pilot has not spread fully along the weakly identified directions, and split
/// R-hat is only a test of convergence from an over-dispersed start).
pub const DEFAULT_PILOT_DISPERSION: f64 = 1.5;
/// Default number of constant sets kept for the bands (`posterior.csv`).
pub const DEFAULT_SETS: usize = 400;
/// Default log-uniform prior range of the relative model error σ: from 0.5 % (below the
/// rounding of most printed numbers) to 50 % (a model that explains nothing).
pub const DEFAULT_MODEL_ERROR_RANGE: (f64, f64) = (0.005, 0.5);
/// The name of the model-error column in the sample files.
pub const MODEL_ERROR_COLUMN: &str = "model_error_rel";
/// A constant is flagged when its 90 % interval spans more than this factor.
pub const WIDE_FACTOR: f64 = 2.0;
/// Step of the finite differences of [`identifiability`], unit-cube coordinates.
const FD_STEP: f64 = 1e-3;

/// One fitted record with its error-model terms.
#[derive(Debug, Clone)]
struct FittedTerm {
    case: usize,
    study: &'static str,
    quantity: &'static str,
    paper: f64,
    /// Rounding variance δ²/12 (0 without rounding).
    round_var: f64,
}

impl FittedTerm {
    /// The variance of the published number at relative model error `sigma`:
    /// v = (σ p)² + δ²/12.
    #[inline]
    fn variance(&self, sigma: f64) -> f64 {
        (sigma * self.paper).powi(2) + self.round_var
    }

    /// The record's term of ln L at model value `model`: −½ [r²/v + ln v], r = m − p. At most
    /// −½ ln v, its value for an exact match.
    #[inline]
    fn term(&self, model: f64, sigma: f64) -> f64 {
        let v = self.variance(sigma);
        let r = model - self.paper;
        -0.5 * (r * r / v + v.ln())
    }
}

/// What [`Posterior::evaluate`] found.
enum Evaluated {
    /// Every record's model value.
    Values(Vec<f64>),
    /// The constants are rejected, or a stage failed or gave a non-finite value.
    Failed,
    /// The log-likelihood is proven below the floor: the evaluation stopped early.
    Below,
}

/// The log-posterior of a config on its data, in unit-cube coordinates.
pub struct Posterior<'a> {
    config: &'a PosteriorConfig,
    targets: Vec<FittedTerm>,
    needed: Vec<usize>,
    /// For each entry of `needed`, the range of its records in `targets` (contiguous: the
    /// records are in case order).
    spans: Vec<std::ops::Range<usize>>,
    /// The order in which an evaluation simulates the cases (indices into `needed`): worst
    /// fitted at the init constants first, so that a proposal that loses likelihood is found
    /// out after as few stages as possible. Any order gives the same values and the same chain.
    order: Vec<usize>,
    /// The init constants, unit coordinates.
    init_unit: Vec<f64>,
    /// The model values at the init constants (`None` if they do not simulate).
    init_model: Option<Vec<f64>>,
    evaluations: AtomicU64,
    failures: AtomicU64,
    /// Evaluations stopped early: rejected before every case was simulated.
    stopped: AtomicU64,
    /// Stage simulations run.
    stages: AtomicU64,
}

/// Why a posterior could not be sampled.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PosteriorError {
    /// The data or the start constants (as for a calibration).
    #[error(transparent)]
    Data(#[from] CalibrateError),
    /// No start point with a finite posterior near the init constants.
    #[error("walker {walker}: no start point near the init constants simulates ({tries} tries)")]
    Start {
        /// The walker.
        walker: usize,
        /// Points tried.
        tries: usize,
    },
    /// The pilot's covariance is not positive definite (not a finite sample).
    #[error("the pilot run's covariance is not positive definite")]
    PilotCovariance,
    /// The sampler refused the ensemble.
    #[error(transparent)]
    Sampler(#[from] SamplerError),
    /// The host cancelled the run ([`sample_posterior_cancellable`]).
    #[error(transparent)]
    Cancelled(#[from] crate::cancel::Cancelled),
}

impl<'a> Posterior<'a> {
    /// The fitted records of `reference` (as a calibration selects them) and their error terms.
    pub fn new(
        config: &'a PosteriorConfig,
        reference: &ReferenceData,
    ) -> Result<Self, PosteriorError> {
        let cal = &config.calibration;
        let fitted = crate::calibrate::fitted_records(
            cal,
            reference,
            "posterior",
            "finite non-zero",
            |paper| paper.is_finite() && paper != 0.0,
        )?;
        let targets: Vec<FittedTerm> = fitted
            .into_iter()
            .map(|f| {
                let d = if config.error.rounding {
                    printed_unit(f.paper)
                } else {
                    0.0
                };
                FittedTerm {
                    case: f.case,
                    study: f.study,
                    quantity: f.quantity,
                    paper: f.paper,
                    round_var: d * d / 12.0,
                }
            })
            .collect();
        if targets.is_empty() {
            return Err(CalibrateError::NoRecords {
                studies: cal.studies.clone(),
            }
            .into());
        }
        let mut needed: Vec<usize> = targets.iter().map(|t| t.case).collect();
        needed.dedup();
        let spans = needed
            .iter()
            .map(|&c| {
                let first = targets.iter().position(|t| t.case == c).unwrap_or(0);
                let n = targets.iter().filter(|t| t.case == c).count();
                first..first + n
            })
            .collect();
        let mut post = Self {
            config,
            targets,
            order: (0..needed.len()).collect(),
            needed,
            spans,
            init_unit: init_unit(config),
            init_model: None,
            evaluations: AtomicU64::new(0),
            failures: AtomicU64::new(0),
            stopped: AtomicU64::new(0),
            stages: AtomicU64::new(0),
        };
        let values: Vec<f64> = cal
            .parameters
            .iter()
            .zip(&post.init_unit)
            .map(|(p, &u)| p.value_at(u))
            .collect();
        post.init_model = post.model_values(&values);
        if let Some(m) = &post.init_model {
            // Σ ((m − p)/p)² of each case at the init constants; the stable sort keeps the
            // paper's order between equals.
            let misfit: Vec<f64> = post
                .spans
                .iter()
                .map(|span| {
                    span.clone()
                        .map(|k| ((m[k] - post.targets[k].paper) / post.targets[k].paper).powi(2))
                        .sum()
                })
                .collect();
            post.order.sort_by(|&a, &b| misfit[b].total_cmp(&misfit[a]));
        }
        Ok(post)
    }

    /// Number of fitted records.
    pub fn records(&self) -> usize {
        self.targets.len()
    }

    /// The model values of the fitted records at parameter values (fast path, sequential), or
    /// `None` if the set is rejected or a stage fails or gives a non-finite value.
    pub fn model_values(&self, values: &[f64]) -> Option<Vec<f64>> {
        match self.evaluate(values, None) {
            Evaluated::Values(m) => Some(m),
            Evaluated::Failed | Evaluated::Below => None,
        }
    }

    /// The model values at parameter values, case by case in `needed` order. With
    /// `bound = Some((sigma, floor))` the evaluation stops, as [`Evaluated::Below`], after the
    /// first case at which the log-likelihood at model error `sigma` is proven below `floor`:
    /// the terms of the records simulated so far plus the largest value each remaining term
    /// can take, −½ ln v (a record matched exactly), are below it. The bound is exact, so no
    /// stop is ever wrong; the margin of the sampler's floor covers the rounding of this sum.
    fn evaluate(&self, values: &[f64], bound: Option<(f64, f64)>) -> Evaluated {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let out = (|| {
            let Ok(mut pc) = self.config.calibration.constants_at(values) else {
                return Evaluated::Failed;
            };
            pc.solver.output_interval_s = None;
            let Ok(cases) = paper_cases(&pc) else {
                return Evaluated::Failed;
            };
            // The largest value the terms of the cases not yet simulated can reach.
            let (mut rest, scale): (f64, f64) = match bound {
                Some((sigma, _)) => self.targets.iter().fold((0.0, 0.0), |(r, a), t| {
                    let cap = -0.5 * t.variance(sigma).ln();
                    (r + cap, a + cap.abs())
                }),
                None => (0.0, 0.0),
            };
            let mut partial = 0.0;
            let mut model = vec![f64::NAN; self.targets.len()];
            for &o in &self.order {
                let (i, span) = (self.needed[o], &self.spans[o]);
                self.stages.fetch_add(1, Ordering::Relaxed);
                let Ok(summary) = stage_summary(&cases[i].spec) else {
                    return Evaluated::Failed;
                };
                for k in span.clone() {
                    let t = &self.targets[k];
                    match quantity(&summary, t.quantity).filter(|v| v.is_finite()) {
                        Some(v) => model[k] = v,
                        None => return Evaluated::Failed,
                    }
                    if let Some((sigma, _)) = bound {
                        partial += t.term(model[k], sigma);
                        rest -= -0.5 * t.variance(sigma).ln();
                    }
                }
                if let Some((_, floor)) = bound {
                    // Stop only clear of the rounding of the running sums.
                    if partial + rest < floor - 1e-12 * (scale + partial.abs()) {
                        return Evaluated::Below;
                    }
                }
            }
            Evaluated::Values(model)
        })();
        match out {
            Evaluated::Failed => {
                self.failures.fetch_add(1, Ordering::Relaxed);
            }
            Evaluated::Below => {
                self.stopped.fetch_add(1, Ordering::Relaxed);
            }
            Evaluated::Values(_) => {}
        }
        out
    }

    /// ln L: Σ −½ [r²/v + ln v], r = m − p, v = (σ p)² + δ²/12 (constant terms dropped).
    fn log_likelihood(&self, model: &[f64], sigma: f64) -> f64 {
        self.targets
            .iter()
            .zip(model)
            .map(|(t, &m)| t.term(m, sigma))
            .sum()
    }

    /// The log-posterior (up to a constant) at unit-cube coordinates: −∞ outside the prior's
    /// support [0, 1]^d or where the model cannot be simulated.
    pub fn log_posterior(&self, u: &[f64]) -> f64 {
        self.log_posterior_above(u, f64::NEG_INFINITY)
    }

    /// [`Self::log_posterior`], or −∞ as soon as it is proven below `floor` (the simulation
    /// of the remaining cases is then skipped; see [`mudpen_core::mcmc::run_ensemble`]).
    pub fn log_posterior_above(&self, u: &[f64], floor: f64) -> f64 {
        if u.iter().any(|x| !(0.0..=1.0).contains(x)) {
            return f64::NEG_INFINITY;
        }
        let (values, sigma) = self.config.values_at(u);
        let bound = (floor > f64::NEG_INFINITY).then_some((sigma, floor));
        match self.evaluate(&values, bound) {
            Evaluated::Values(m) => {
                let l = self.log_likelihood(&m, sigma);
                if l.is_finite() {
                    l
                } else {
                    f64::NEG_INFINITY
                }
            }
            Evaluated::Failed | Evaluated::Below => f64::NEG_INFINITY,
        }
    }

    /// The log-density the walkers sample, at the config's sampler coordinates `x`: the
    /// log-posterior at u = x (unit coordinates), or at u = logistic(x) plus the log-Jacobian
    /// Σ ln(u (1 − u)) (logit coordinates), so that the density of x is the posterior's.
    pub fn log_density(&self, x: &[f64]) -> f64 {
        self.log_density_above(x, f64::NEG_INFINITY)
    }

    /// [`Self::log_density`], or −∞ as soon as it is proven below `floor`.
    pub fn log_density_above(&self, x: &[f64], floor: f64) -> f64 {
        if !self.config.linear.contains(&true) {
            return match self.config.coordinates {
                Coordinates::Unit => self.log_posterior_above(x, floor),
                Coordinates::Logit => {
                    let jacobian: f64 = x.iter().map(|&v| logit_log_jacobian(v)).sum();
                    in_logit_coordinates(&|u| self.log_posterior_above(u, floor - jacobian), x)
                }
            };
        }
        // Sampler coordinates → the linear-or-log coordinates s (logistic, or as they are) →
        // the unit cube u, each step's log-Jacobian added.
        let (s, logit_jacobian): (Vec<f64>, f64) = match self.config.coordinates {
            Coordinates::Unit => (x.to_vec(), 0.0),
            Coordinates::Logit => (
                x.iter().map(|&v| logistic(v)).collect(),
                x.iter().map(|&v| logit_log_jacobian(v)).sum(),
            ),
        };
        if s.iter().any(|v| !(0.0..=1.0).contains(v)) {
            return f64::NEG_INFINITY;
        }
        let (u, linear_jacobian) = self.linear_to_unit(&s);
        let jacobian = logit_jacobian + linear_jacobian;
        let lp = self.log_posterior_above(&u, floor - jacobian);
        if lp.is_finite() && jacobian.is_finite() {
            lp + jacobian
        } else {
            f64::NEG_INFINITY
        }
    }

    /// The unit-cube point of coordinates `s` in [0, 1]^d, in which every `sampler.linear`
    /// parameter is its value scaled linearly over its bounds (the others are their unit
    /// coordinates already), and ln |du/ds| of the map: for such a parameter,
    /// x = min + s (max − min), u = ln(x/min)/ln(max/min), ln du/ds = ln((max − min)/(x ln(max/min))).
    fn linear_to_unit(&self, s: &[f64]) -> (Vec<f64>, f64) {
        let mut jacobian = 0.0;
        let mut u = s.to_vec();
        for ((p, lin), (ui, &si)) in self
            .config
            .calibration
            .parameters
            .iter()
            .zip(&self.config.linear)
            .zip(u.iter_mut().zip(s))
        {
            if *lin {
                let span = p.max - p.min;
                let log_ratio = (p.max / p.min).ln();
                let x = p.min + si * span;
                *ui = ((x / p.min).ln() / log_ratio).clamp(0.0, 1.0);
                jacobian += (span / (x * log_ratio)).ln();
            }
        }
        (u, jacobian)
    }

    /// The inverse of [`Self::linear_to_unit`]: the coordinates s of a unit-cube point.
    fn unit_to_linear(&self, mut u: Vec<f64>) -> Vec<f64> {
        for ((p, lin), ui) in self
            .config
            .calibration
            .parameters
            .iter()
            .zip(&self.config.linear)
            .zip(u.iter_mut())
        {
            if *lin {
                let x = p.min * (*ui * (p.max / p.min).ln()).exp();
                *ui = ((x - p.min) / (p.max - p.min)).clamp(0.0, 1.0);
            }
        }
        u
    }

    /// Sampler coordinates of a unit-cube point (inside the open cube).
    fn to_sampler(&self, u: Vec<f64>) -> Vec<f64> {
        let s = if self.config.linear.contains(&true) {
            self.unit_to_linear(u)
        } else {
            u
        };
        match self.config.coordinates {
            Coordinates::Unit => s,
            Coordinates::Logit => s.into_iter().map(logit).collect(),
        }
    }

    /// Maps a chain run in the sampler's coordinates to unit-cube coordinates, in place: every
    /// position to u, every log-density to the unit cube's (the log-Jacobians removed).
    fn chain_to_unit(&self, chain: &mut Chain) {
        if self.config.coordinates == Coordinates::Logit {
            logit_chain_to_unit(chain);
        }
        let d = chain.dim;
        if d == 0 || !self.config.linear.contains(&true) {
            return;
        }
        for (p, l) in chain.positions.chunks_mut(d).zip(chain.log_prob.iter_mut()) {
            let (u, jacobian) = self.linear_to_unit(p);
            *l -= jacobian;
            p.copy_from_slice(&u);
        }
    }

    /// The start points: a ball of edge `init_spread` around the init constants (σ at the rms
    /// relative error there), each from its walker's start stream; a point that does not
    /// simulate is redrawn (at most 100 times).
    fn start_points(&self) -> Result<Vec<Vec<f64>>, PosteriorError> {
        let cfg = self.config;
        let init = self.init_unit.clone();
        let sigma_u = {
            let rms = self.init_model.as_ref().map_or(0.05, |m| {
                let s: f64 = self
                    .targets
                    .iter()
                    .zip(m)
                    .map(|(t, v)| ((v - t.paper) / t.paper).powi(2))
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
}

impl Posterior<'_> {
    /// The main run's start after a pilot: walker w draws from N(m, k² Σ) truncated to the
    /// open prior box, with m and Σ the mean and covariance of the pilot's second half (all
    /// walkers, sampler coordinates) and k the config's `pilot_dispersion`, from the walker's
    /// own stream (so the start is thread-independent). A draw outside the box (unit
    /// coordinates; logit coordinates have none) or that does not simulate is redrawn, at most
    /// 1000 times.
    fn dispersed_start(&self, pilot: &Chain) -> Result<Vec<Vec<f64>>, PosteriorError> {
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

/// The init constants of `config` in the unit coordinates of its calibration's parameters.
fn init_unit(config: &PosteriorConfig) -> Vec<f64> {
    config
        .calibration
        .parameters
        .iter()
        .map(|p| {
            let v = match (p.group, &config.init.group_abc) {
                (Group::Abc, Some((k, v))) if k == &p.key => *v,
                _ => config.init.bit.get(&p.key).unwrap_or(p.min),
            };
            p.unit_of(v)
        })
        .collect()
}

/// The mean and covariance (lower triangle, with a 1e-12 floor on the diagonal) of the pilot's
/// second half: all walkers, sampler coordinates.
fn pilot_moments(pilot: &Chain) -> (Vec<f64>, Vec<Vec<f64>>) {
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
fn pilot_seed(seed: u64) -> u64 {
    seed ^ 0x5049_4C4F_5452_554E // "PILOTRUN"
}

// ---------------------------------------------------------------------------------------------
// The result
// ---------------------------------------------------------------------------------------------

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::CalibrationConfig;
    use crate::config::{from_toml_str, PaperConstants};
    use mudpen_core::mcmc::{run_stretch, DEFAULT_STRETCH};
    use mudpen_core::stats::quantile;
    use std::path::Path;

    fn config(error: &str) -> PosteriorConfig {
        let cal = CalibrationConfig::from_toml_str(
            "start = \"s.toml\"\nstudies = [\"D\"]\n[optimizer]\nmethod = \"nelder-mead\"\n\
             [[parameter]]\nkey = \"k3_n_m\"\nmin = 1000.0\nmax = 100000.0\nscale = \"log\"\n",
            PaperConstants::reference(),
        )
        .unwrap();
        let t: PosteriorToml = from_toml_str(&format!(
            "calibration = \"c.toml\"\ninit = \"i.toml\"\n[sampler]\nwalkers = 4\n\
             iterations = 20\nsets = 5\n{error}"
        ))
        .unwrap();
        t.to_config(cal, PaperConstants::reference()).unwrap()
    }

    #[test]
    fn the_logit_jacobian_is_the_derivative_of_the_logistic() {
        for z in [-5.0, -0.7, 0.0, 0.3, 4.0] {
            let h = 1e-6;
            let fd = (logistic(z + h) - logistic(z - h)) / (2.0 * h);
            let j = logit_log_jacobian(z).exp();
            assert!((fd - j).abs() < 1e-6 * j, "z {z}: {fd} vs {j}");
            assert!((logit(logistic(z)) - z).abs() < 1e-9, "z {z}");
        }
        // Far out, where a difference of u near 1 cancels: u(1 − u) = e^(−|z|)/(1 + e^(−|z|))².
        for z in [-30.0, 25.0, 300.0] {
            let e = f64::exp(-f64::abs(z));
            let exact = e.ln() - 2.0 * e.ln_1p();
            assert!((logit_log_jacobian(z) - exact).abs() < 1e-12, "z {z}");
        }
        // No overflow far out: a finite Jacobian, u on the closed cube.
        assert!(logit_log_jacobian(1e4).is_finite() && logit_log_jacobian(-1e4).is_finite());
        assert_eq!((logistic(-1e4), logistic(1e4)), (0.0, 1.0));
    }

    /// A posterior piled against a bound of its box, and a flat one (the prior alone, as n5 and
    /// n_ks are in the shipped posterior), sampled in logit coordinates with stretch and DE
    /// moves, then mapped back: u₀ is a truncated exponential of scale λ = 0.05 (mean ≈ λ, its
    /// mode on the bound u₀ = 0), u₁ uniform on [0, 1].
    #[test]
    fn logit_coordinates_recover_a_posterior_piled_at_a_bound() {
        let lambda = 0.05;
        let log_unit = |u: &[f64]| {
            if u.iter().all(|x| (0.0..=1.0).contains(x)) {
                -u[0] / lambda
            } else {
                f64::NEG_INFINITY
            }
        };
        let lp = |z: &[f64]| in_logit_coordinates(&log_unit, z);
        let burn = 1000;
        for (seed, de_fraction) in [(1, 0.0), (2, 0.5)] {
            let start: Vec<Vec<f64>> = (0..16)
                .map(|k| {
                    let mut rng = walker_rng(seed, k, u64::MAX);
                    vec![
                        logit(0.4 + 0.02 * rng.random::<f64>()),
                        logit(0.5 + 0.02 * rng.random::<f64>()),
                    ]
                })
                .collect();
            let s = StretchSettings {
                iterations: 8000,
                stretch: DEFAULT_STRETCH,
                de_fraction,
                snooker_fraction: 0.0,
                seed,
            };
            let mut chain = run_stretch(&lp, &start, &s, &|_, _| {}).unwrap();
            logit_chain_to_unit(&mut chain);
            assert!(chain.positions.iter().all(|u| (0.0..=1.0).contains(u)));
            // The stored density is the unit cube's again.
            let p = chain.position(100, 3).to_vec();
            assert!((chain.log_prob_at(100, 3) - log_unit(&p)).abs() < 1e-9);
            let n = (chain.walkers * (chain.iterations - burn)) as f64;
            // (mean, sd, p05, p95) of each marginal.
            let exact = [
                (
                    lambda,
                    lambda,
                    -lambda * 0.95f64.ln(),
                    -lambda * 0.05f64.ln(),
                ),
                (0.5, (1.0f64 / 12.0).sqrt(), 0.05, 0.95),
            ];
            for (i, (mean, sd, p05, p95)) in exact.into_iter().enumerate() {
                let x: Vec<f64> = (0..chain.walkers)
                    .flat_map(|w| chain.trace(w, i, burn))
                    .collect();
                let (tau, reliable) = integrated_time(&chain.traces(i, burn));
                assert!(reliable, "seed {seed} coordinate {i}: tau {tau}");
                let rhat = split_rhat(&chain.traces(i, burn));
                assert!((rhat - 1.0).abs() < 0.02, "R-hat {rhat}");
                let se = sd * (tau / n).sqrt();
                let m = x.iter().sum::<f64>() / n;
                assert!(
                    (m - mean).abs() < 4.0 * se,
                    "seed {seed} mean[{i}] {m} vs {mean} (se {se})"
                );
                // A quantile's MC error is about √(q (1 − q) τ / N) / density there; allow
                // 5 of them in probability: F(p̂) within 5 √(q (1 − q) τ / N) of q.
                for (q, exact_q) in [(0.05, p05), (0.95, p95)] {
                    let got = quantile(&x, q);
                    let cdf = |v: f64| {
                        if i == 0 {
                            1.0 - (-v / lambda).exp()
                        } else {
                            v
                        }
                    };
                    let tol = 5.0 * (q * (1.0 - q) * tau / n).sqrt();
                    assert!(
                        (cdf(got) - q).abs() < tol,
                        "seed {seed} q{q}[{i}] {got} vs {exact_q} (tol {tol} in probability)"
                    );
                }
            }
        }
    }

    #[test]
    fn the_cholesky_factor_rebuilds_its_matrix() {
        let a = vec![
            vec![4.0, 1.2, -0.8],
            vec![1.2, 2.0, 0.3],
            vec![-0.8, 0.3, 1.5],
        ];
        let l = cholesky_lower(&a).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let llt: f64 = (0..3).map(|k| l[i][k] * l[j][k]).sum();
                assert!((llt - a[i][j]).abs() < 1e-12, "{i} {j}: {llt}");
                if j > i {
                    assert_eq!(l[i][j], 0.0);
                }
            }
        }
        // Not positive definite: None.
        assert!(cholesky_lower(&[vec![1.0, 2.0], vec![2.0, 1.0]]).is_none());
        assert!(cholesky_lower(&[vec![f64::NAN]]).is_none());
    }

    #[test]
    fn the_likelihood_is_the_stated_error_model() {
        let cfg = config("");
        assert_eq!(cfg.dim(), 2);
        assert_eq!(cfg.coordinate_names(), ["k3_n_m", MODEL_ERROR_COLUMN]);
        // σ's unit coordinate is log-uniform over [0.005, 0.5]: its middle is 0.05.
        let (v, s) = cfg.values_at(&[0.5, 0.5]);
        assert!(
            (v[0] - 1e4).abs() < 1e-6 && (s - 0.05).abs() < 1e-12,
            "{v:?} {s}"
        );
        assert!((cfg.sigma_unit(0.05).unwrap() - 0.5).abs() < 1e-12);
        let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
        assert_eq!(post.records(), 18);
        // Hand calculation on the first two records of D (x = 0.112 m, z = 0.065 m): model
        // values 10 % high, σ = 0.05.
        let t = &post.targets;
        assert_eq!((t[0].paper, t[1].paper), (0.112, 0.065));
        assert!((t[0].round_var - 1e-6 / 12.0).abs() < 1e-20);
        let mut model: Vec<f64> = t.iter().map(|t| t.paper).collect();
        model[0] *= 1.1;
        model[1] *= 1.1;
        let expect: f64 = t
            .iter()
            .zip(&model)
            .map(|(t, m)| {
                let v = (0.05 * t.paper).powi(2) + t.round_var;
                -0.5 * ((m - t.paper).powi(2) / v + v.ln())
            })
            .sum();
        let l = post.log_likelihood(&model, 0.05);
        assert!((l - expect).abs() < 1e-9 * expect.abs());
        // Both 10 % misses: r²/v ≈ (0.1/0.05)² = 4 each, less the rounding's share.
        let exact: Vec<f64> = t.iter().map(|t| t.paper).collect();
        let d = post.log_likelihood(&exact, 0.05) - l;
        assert!(d > 3.8 && d < 4.0, "{d}");
        // Outside the prior: −∞.
        assert_eq!(post.log_posterior(&[1.2, 0.5]), f64::NEG_INFINITY);
        assert_eq!(post.log_posterior(&[0.5, -0.1]), f64::NEG_INFINITY);
        assert!(post.log_posterior(&[0.5, 0.5]).is_finite());
    }

    /// Early rejection: the log-density that stops once it is proven below the floor gives the
    /// exact value above the floor, −∞ only below it, and the same chain as the exact one,
    /// while simulating fewer stages. Study D's three cases, k3 and σ sampled.
    #[test]
    fn early_rejection_changes_nothing_but_the_work() {
        let cfg = config("[error]\nmodel_error_min = 0.02\nmodel_error_max = 0.3\n");
        let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
        assert_eq!(post.order.len(), 3);
        for u in [[0.3, 0.4], [0.55, 0.2], [0.8, 0.7], [0.05, 0.9]] {
            let exact = post.log_posterior(&u);
            assert!(exact.is_finite(), "{u:?}");
            for floor in [exact - 50.0, exact - 1.0, exact - 1e-6] {
                assert_eq!(post.log_posterior_above(&u, floor), exact, "{u:?} {floor}");
            }
            // Far above the value: stopped (after fewer than the three cases, or after the
            // last one, which the bound then equals).
            let above = post.log_posterior_above(&u, exact + 1e3);
            assert_eq!(above, f64::NEG_INFINITY, "{u:?}");
        }
        let start: Vec<Vec<f64>> = (0..6)
            .map(|k| vec![0.5 + 0.02 * k as f64, 0.45 - 0.015 * k as f64])
            .collect();
        let s = StretchSettings {
            iterations: 60,
            stretch: 2.0,
            de_fraction: 0.5,
            snooker_fraction: 0.0,
            seed: 7,
        };
        let before = post.stages.load(Ordering::Relaxed);
        let a = run_stretch(&|x| post.log_density(x), &start, &s, &|_, _| {}).unwrap();
        let mid = post.stages.load(Ordering::Relaxed);
        let stopped = post.stopped.load(Ordering::Relaxed);
        let b = run_ensemble(
            &|x, floor| post.log_density_above(x, floor),
            &start,
            &s,
            &|_, _| {},
        )
        .unwrap();
        let after = post.stages.load(Ordering::Relaxed);
        assert_eq!(a, b);
        assert!(post.stopped.load(Ordering::Relaxed) > stopped);
        assert!(
            after - mid < mid - before,
            "{} stages with early rejection, {} without",
            after - mid,
            mid - before
        );
    }

    /// `sampler.linear`: the map from a parameter's linear coordinate to its log-scale unit
    /// coordinate, its inverse and its log-Jacobian, and the log-density it gives.
    #[test]
    fn linear_coordinates_are_a_change_of_variables() {
        let cfg = config("linear = [\"k3_n_m\"]\n");
        assert_eq!(cfg.linear, [true]);
        let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
        for s0 in [0.0, 0.01, 0.2, 0.73, 1.0] {
            let (u, j) = post.linear_to_unit(&[s0, 0.4]);
            // k3 = 1000 + s (99 000) N/m; u its log-scale coordinate on [1e3, 1e5].
            let x = 1000.0 + s0 * 99_000.0;
            assert!(
                (u[0] - (x / 1000.0).log10() / 2.0).abs() < 1e-12,
                "{s0}: {u:?}"
            );
            assert_eq!(u[1], 0.4);
            let back = post.unit_to_linear(u.clone());
            assert!(
                (back[0] - s0).abs() < 1e-12 && back[1] == 0.4,
                "{s0}: {back:?}"
            );
            if s0 > 0.0 && s0 < 1.0 {
                let h = 1e-7;
                let fd = (post.linear_to_unit(&[s0 + h, 0.4]).0[0]
                    - post.linear_to_unit(&[s0 - h, 0.4]).0[0])
                    / (2.0 * h);
                assert!((fd.ln() - j).abs() < 1e-6, "{s0}: {fd} vs {}", j.exp());
                let lp = post.log_density(&[s0, 0.4]);
                assert!((lp - (post.log_posterior(&u) + j)).abs() < 1e-9 * lp.abs());
            }
        }
        assert_eq!(post.log_density(&[1.01, 0.4]), f64::NEG_INFINITY);
        // Only fitted log-scale parameters, each once.
        let cal = CalibrationConfig::from_toml_str(
            "start = \"s.toml\"\nstudies = [\"D\"]\n[optimizer]\nmethod = \"nelder-mead\"\n\
             [[parameter]]\nkey = \"n4\"\nmin = 0.0\nmax = 2.0\n",
            PaperConstants::reference(),
        )
        .unwrap();
        for (list, needle) in [
            ("[\"n4\"]", "linear scale already"),
            ("[\"k4\"]", "not a fitted parameter"),
        ] {
            let t: PosteriorToml = from_toml_str(&format!(
                "calibration = \"c.toml\"\ninit = \"i.toml\"\n[sampler]\nwalkers = 4\n\
                 linear = {list}\n"
            ))
            .unwrap();
            let e = t
                .to_config(cal.clone(), PaperConstants::reference())
                .unwrap_err()
                .to_string();
            assert!(e.contains("sampler.linear") && e.contains(needle), "{e}");
        }
        let t: PosteriorToml = from_toml_str(
            "calibration = \"c.toml\"\ninit = \"i.toml\"\n[sampler]\nwalkers = 4\n\
             linear = [\"k3_n_m\", \"k3_n_m\"]\n",
        )
        .unwrap();
        let k3 = config("").calibration;
        let e = t.to_config(k3, PaperConstants::reference()).unwrap_err();
        assert!(e.to_string().contains("listed twice"), "{e}");
    }

    #[test]
    fn a_fixed_model_error_is_not_sampled() {
        let cfg = config("[error]\nmodel_error = 0.1\nrounding = false\n");
        assert_eq!(cfg.dim(), 1);
        assert_eq!(cfg.values_at(&[0.0]).1, 0.1);
        let post = Posterior::new(&cfg, &ReferenceData::published()).unwrap();
        assert!(post.targets.iter().all(|t| t.round_var == 0.0));
    }

    #[test]
    fn bands_and_printed_units() {
        let b = Band::of(&(0..=100).map(f64::from).collect::<Vec<_>>());
        assert_eq!((b.p05, b.p50, b.p95), (5.0, 50.0, 95.0));
        assert!(b.contains(5.0) && !b.contains(95.5));
        assert_eq!(printed_unit(1225.0), 1.0);
        assert!((printed_unit(0.13) - 0.01).abs() < 1e-15);
        assert!((printed_unit(3.3) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn sets_csv_round_trips() {
        let names = vec!["k3_n_m".to_string(), "group_abc.k3_n_m".to_string()];
        let rows = vec![
            KeptSet {
                iteration: 3,
                walker: 1,
                log_posterior: -1.5,
                values: vec![20_000.0, 7000.0],
                model_error: 0.04,
            },
            KeptSet {
                iteration: 4,
                walker: 0,
                log_posterior: -1.25,
                values: vec![30_000.0, 6000.0],
                model_error: 0.06,
            },
        ];
        let text = String::from_utf8(sets_csv(&names, &rows).unwrap()).unwrap();
        let sets = PosteriorSets::from_csv(&text).unwrap();
        assert_eq!(
            sets.parameters,
            [
                ("k3_n_m".to_string(), Group::Main),
                ("k3_n_m".to_string(), Group::Abc)
            ]
        );
        assert_eq!(sets.model_error, [0.04, 0.06]);
        let pc = sets.constants(&PaperConstants::reference(), 1).unwrap();
        assert_eq!(pc.bit.k3_n_m, 30_000.0);
        assert_eq!(pc.group_abc, Some(("k3_n_m".into(), 6000.0)));
        let mut other = PaperConstants::reference();
        other.group_abc = Some(("c2_n_rad2".into(), 1.0));
        assert!(sets.constants(&other, 0).is_err());
        assert!(PosteriorSets::from_csv("iteration,walker,k4\n").is_err());
        assert!(PosteriorSets::from_csv("k3_n_m,model_error_rel\n").is_err());
        assert!(PosteriorSets::from_csv("k3_n_m,model_error_rel\nnan,0.1\n").is_err());
    }

    /// Measures what `nalgebra::Cholesky` would do to the shipped posterior: the shipped
    /// pilot's covariance (`data/posterior.toml`: 32 walkers, 2000 iterations) factored by
    /// [`cholesky_lower`] and by nalgebra. The factors agree to rounding; the count of entries
    /// that differ in some bit is printed (measured: 44 of the 91 entries of the 13 × 13
    /// factor). Any difference moves every walker's dispersed start, hence the whole chain and
    /// `data/posterior.csv`, which is why the hand factor stays. Ignored: the pilot takes
    /// about 10 s in the dev profile.
    /// `cargo test -p mudpen-io --lib shipped_pilot -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn the_shipped_pilots_factor_against_nalgebras() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/posterior.toml");
        let loaded = load_posterior(&root, None).unwrap();
        let cfg = &loaded.config;
        let post = Posterior::new(cfg, &loaded.reference).unwrap();
        let settings = StretchSettings {
            iterations: cfg.pilot,
            stretch: cfg.stretch,
            de_fraction: cfg.de_fraction,
            snooker_fraction: cfg.snooker_fraction,
            seed: pilot_seed(cfg.seed),
        };
        let lp = |x: &[f64], floor: f64| post.log_density_above(x, floor);
        let start = post.start_points().unwrap();
        let pilot = run_ensemble(&lp, &start, &settings, &|_, _| {}).unwrap();
        let (_, cov) = pilot_moments(&pilot);
        let d = cov.len();
        let ours = cholesky_lower(&cov).unwrap();
        let m = nalgebra::DMatrix::from_fn(d, d, |i, j| cov[i.max(j)][i.min(j)]);
        let theirs = nalgebra::Cholesky::new(m).unwrap().l();
        let mut differ = 0;
        for i in 0..d {
            for j in 0..=i {
                let e = (ours[i][j] - theirs[(i, j)]).abs();
                assert!(e <= 1e-10 * cov[i][i].sqrt(), "L[{i}][{j}]: {e}");
                differ += usize::from(ours[i][j].to_bits() != theirs[(i, j)].to_bits());
            }
        }
        println!(
            "shipped pilot ({d} x {d}): {differ} of {} entries of L differ from nalgebra's",
            d * (d + 1) / 2
        );
    }
}
