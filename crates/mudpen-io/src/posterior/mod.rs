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
//! Files: `config` (the config file), `likelihood` (the fitted records, their error terms and
//! the log-posterior), `density` (the density in the sampler's coordinates), `start` (the
//! walkers' start points), `sample` ([`sample_posterior`] and its outcome), `error`, `bands`
//! (sets on disk and the bands), `identifiability`, `command` (the CLI's outputs) and
//! `pointwise` (each published number's log-likelihood at given draws). The sampler is the
//! core's [`mudpen_core::mcmc`]; its diagnostics, the normal draws and the pilot covariance's
//! Cholesky factor are [`mudpen_core::stats`].

mod bands;
mod command;
mod config;
mod coordinates;
mod density;
mod error;
mod identifiability;
mod likelihood;
mod pointwise;
mod sample;
mod start;
#[cfg(test)]
mod tests;

pub use bands::*;
pub use command::*;
pub use config::*;
pub use coordinates::*;
pub use error::PosteriorError;
pub use identifiability::*;
pub use likelihood::Posterior;
pub use pointwise::*;
pub use sample::*;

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
