//! Why a posterior could not be sampled: [`PosteriorError`].

use crate::calibrate::CalibrateError;
use mudpen_core::mcmc::SamplerError;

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
    /// The host cancelled the run ([`super::sample_posterior_cancellable`]).
    #[error(transparent)]
    Cancelled(#[from] crate::cancel::Cancelled),
}
