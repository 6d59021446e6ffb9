//! The log-likelihood of each fitted published number at given posterior draws, for the
//! pointwise tools of ArviZ (`log_likelihood` group: LOO, WAIC) and for checking a chain.
//!
//! The sampler does not keep the model values of the draws it accepts, so these are computed
//! again from the draws: one likelihood evaluation per draw (every fitted case simulated, no
//! early stop), on the current rayon pool. The stage simulations are deterministic, so a draw
//! of a chain gets the terms it was accepted with: their sum plus n ln(2π)/2 is the chain's
//! `log_posterior` (the prior is flat in unit-cube coordinates).

use super::config::ModelError;
use super::config::PosteriorConfig;
use super::error::PosteriorError;
use super::likelihood::Posterior;
use crate::calibrate::CalibrateError;
use crate::calibrate::RecordId;
use crate::cancel::{Cancel, Cancelled};
use crate::studies::paper_cases;
use crate::studies::unit_of;
use crate::studies::ReferenceData;
use rayon::prelude::*;

/// One published number a posterior fits, in the likelihood's order.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedNumber {
    /// Study, case and quantity (`"D:F=3000N:x_final_m"`).
    pub id: RecordId,
    /// Unit of the number (`"m"`, `"N"`, `"deg"`).
    pub unit: &'static str,
    /// The published value.
    pub paper: f64,
}

/// Why the pointwise log-likelihood could not be computed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PointwiseError {
    /// The posterior's data (as for sampling).
    #[error(transparent)]
    Posterior(#[from] PosteriorError),
    /// A draw does not have one value per sampled coordinate.
    #[error("draw {draw}: {got} values, expected {expected} (one per sampled coordinate)")]
    DrawLength {
        /// The draw (0-based).
        draw: usize,
        /// Values given.
        got: usize,
        /// The config's sampled dimension.
        expected: usize,
    },
    /// The host cancelled the computation.
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

impl Posterior<'_> {
    /// The published numbers this posterior fits, in the order of its likelihood's terms.
    pub fn fitted_numbers(&self) -> Result<Vec<FittedNumber>, PosteriorError> {
        let cases = paper_cases(&self.config.calibration.start).map_err(CalibrateError::Start)?;
        Ok(self
            .targets
            .iter()
            .map(|t| FittedNumber {
                id: RecordId {
                    study: t.record.study.into(),
                    case: cases[t.record.case].label.clone(),
                    quantity: t.record.quantity.into(),
                },
                unit: unit_of(t.record.quantity),
                paper: t.record.paper,
            })
            .collect())
    }

    /// ln N(p_i | m_i, (σ p_i)² + δ_i²/12) of every fitted number i at parameter values
    /// `values` (config order) and model error `sigma`: the likelihood's terms with the
    /// normalising −½ ln 2π each. `None` when the constants are rejected or a stage fails.
    pub fn record_log_densities(&self, values: &[f64], sigma: f64) -> Option<Vec<f64>> {
        let model = self.model_values(values)?;
        let half_ln_tau = 0.5 * std::f64::consts::TAU.ln();
        Some(
            self.targets
                .iter()
                .zip(&model)
                .map(|(t, &m)| t.term(m, sigma) - half_ln_tau)
                .collect(),
        )
    }
}

/// The fitted numbers of `config` and, for every draw, the log-density of each of them
/// ([`Posterior::record_log_densities`]); a row of NaN for a draw that does not simulate.
///
/// A draw holds the sampled coordinates' values in [`PosteriorConfig::coordinate_names`]
/// order: the parameters' values in their units, then σ when it is sampled (the columns of
/// `chain.csv` and `posterior.csv`). Runs on the current rayon pool, one evaluation of every
/// fitted case per draw; the result does not depend on the thread count. `cancel` is looked
/// at before each draw.
pub fn pointwise_log_likelihood(
    config: &PosteriorConfig,
    reference: &ReferenceData,
    draws: &[Vec<f64>],
    cancel: &Cancel,
) -> Result<(Vec<FittedNumber>, Vec<Vec<f64>>), PointwiseError> {
    let dim = config.dim();
    if let Some((draw, d)) = draws.iter().enumerate().find(|(_, d)| d.len() != dim) {
        return Err(PointwiseError::DrawLength {
            draw,
            got: d.len(),
            expected: dim,
        });
    }
    let post = Posterior::new(config, reference)?;
    let numbers = post.fitted_numbers()?;
    let n_par = config.calibration.parameters.len();
    let rows: Vec<Vec<f64>> = draws
        .par_iter()
        .map(|d| {
            if cancel.is_cancelled() {
                return vec![f64::NAN; numbers.len()];
            }
            let sigma = match config.error.model_error {
                ModelError::Fixed(s) => s,
                ModelError::Sampled { .. } => d[n_par],
            };
            post.record_log_densities(&d[..n_par], sigma)
                .unwrap_or_else(|| vec![f64::NAN; numbers.len()])
        })
        .collect();
    if cancel.is_cancelled() {
        return Err(Cancelled.into());
    }
    Ok((numbers, rows))
}
