//! What the data say about each fitted constant: marginal intervals, contraction, the
//! conditional and marginal sds, which study pins it, and its most correlated partner.

use super::bands::Band;
use super::config::PosteriorConfig;
use super::error::PosteriorError;
use super::likelihood::Posterior;
use super::sample::PosteriorOutcome;
use super::FD_STEP;
use super::WIDE_FACTOR;
use crate::calibrate::Scale;
use crate::studies::ReferenceData;
use rayon::prelude::*;
use serde::Serialize;

// ---------------------------------------------------------------------------------------------
// Identifiability
// ---------------------------------------------------------------------------------------------

/// What the data say about one fitted constant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identifiability {
    /// Parameter name.
    pub name: String,
    /// Search scale of the prior.
    pub scale: Scale,
    /// Prior lower bound.
    pub min: f64,
    /// Prior upper bound.
    pub max: f64,
    /// The marginal 90 % interval and median.
    pub interval: Band,
    /// p95/p05 (∞ when p05 ≤ 0).
    pub factor: f64,
    /// Whether the interval spans more than a factor of [`WIDE_FACTOR`].
    pub wide: bool,
    /// 1 − posterior variance / prior variance, in unit coordinates: 0 = the data say nothing,
    /// 1 = pinned.
    pub contraction: f64,
    /// Posterior sd in unit coordinates (marginal, every other constant free).
    pub sd_marginal: f64,
    /// Local sd in unit coordinates if every other constant were fixed at the best draw:
    /// 1/√I_kk of the Fisher information there.
    pub sd_conditional: f64,
    /// Each fitted study's share of I_kk (same order as the calibration's studies).
    pub study_share: Vec<(String, f64)>,
    /// The constant most correlated with this one, and the correlation (unit coordinates).
    pub most_correlated: Option<(String, f64)>,
    /// `"alone"` when sd_marginal ≤ 2 sd_conditional (the studies pin it by itself),
    /// `"combination"` when it is pinned only jointly with the others.
    pub pinned: &'static str,
}

/// The identifiability table and the correlation matrix (unit coordinates, over the
/// post-burn-in chain). The Fisher information is that of the scaled residuals
/// (m_i − p_i)/s_i at the best draw, by central differences of step 10⁻³ in unit coordinates.
pub fn identifiability(
    config: &PosteriorConfig,
    reference: &ReferenceData,
    outcome: &PosteriorOutcome,
) -> Result<(Vec<Identifiability>, Vec<Vec<f64>>), PosteriorError> {
    let post = Posterior::new(config, reference)?;
    let params = &config.calibration.parameters;
    let d = outcome.names.len();
    let (cov, corr) = chain_covariance(outcome, d);
    let grads = scaled_gradients(config, &post, outcome);
    let studies = &config.calibration.studies;
    let mut table = Vec::new();
    for (k, p) in params.iter().enumerate() {
        let values: Vec<f64> = outcome.sets.iter().map(|s| s.values[k]).collect();
        let interval = Band::of(&values);
        let factor = if interval.p05 > 0.0 {
            interval.p95 / interval.p05
        } else {
            f64::INFINITY
        };
        let (info, shares) = match &grads[k] {
            Some(g) => study_information(studies, &post, g),
            None => (f64::NAN, vec![f64::NAN; studies.len()]),
        };
        let sd_marginal = cov[k][k].sqrt();
        let sd_conditional = 1.0 / info.sqrt();
        let most_correlated = (0..d)
            .filter(|&j| j != k)
            .max_by(|&a, &b| corr[k][a].abs().total_cmp(&corr[k][b].abs()))
            .map(|j| (outcome.names[j].clone(), corr[k][j]));
        table.push(Identifiability {
            name: p.name(),
            scale: p.scale,
            min: p.min,
            max: p.max,
            interval,
            factor,
            wide: factor.is_nan() || factor > WIDE_FACTOR,
            contraction: 1.0 - 12.0 * cov[k][k],
            sd_marginal,
            sd_conditional,
            study_share: studies.iter().cloned().zip(shares).collect(),
            most_correlated,
            pinned: if sd_marginal <= 2.0 * sd_conditional {
                "alone"
            } else {
                "combination"
            },
        });
    }
    Ok((table, corr))
}

/// The covariance and the correlation matrix of the post-burn-in draws (unit coordinates).
fn chain_covariance(outcome: &PosteriorOutcome, d: usize) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let chain = &outcome.chain;
    let burn = outcome.burn_in;
    let n = ((chain.iterations - burn) * chain.walkers) as f64;
    let draws = || {
        (burn..chain.iterations)
            .flat_map(move |t| (0..chain.walkers).map(move |w| chain.position(t, w)))
    };
    let mut mean = vec![0.0; d];
    for p in draws() {
        for i in 0..d {
            mean[i] += p[i] / n;
        }
    }
    let mut cov = vec![vec![0.0; d]; d];
    for p in draws() {
        for i in 0..d {
            for j in 0..d {
                cov[i][j] += (p[i] - mean[i]) * (p[j] - mean[j]) / (n - 1.0);
            }
        }
    }
    let corr: Vec<Vec<f64>> = (0..d)
        .map(|i| {
            (0..d)
                .map(|j| cov[i][j] / (cov[i][i] * cov[j][j]).sqrt())
                .collect()
        })
        .collect();
    (cov, corr)
}

/// The local sensitivities at the best draw: for each parameter, the central-difference
/// derivative of every target's model value in unit coordinates, over the target's
/// likelihood scale; `None` where a model value fails.
fn scaled_gradients(
    config: &PosteriorConfig,
    post: &Posterior<'_>,
    outcome: &PosteriorOutcome,
) -> Vec<Option<Vec<f64>>> {
    let (_, sigma) = config.values_at(&outcome.best_unit);
    let scale: Vec<f64> = post
        .targets
        .iter()
        .map(|t| t.variance(sigma).sqrt())
        .collect();
    (0..config.calibration.parameters.len())
        .into_par_iter()
        .map(|k| {
            let at = |h: f64| {
                let mut u = outcome.best_unit.clone();
                u[k] = (u[k] + h).clamp(0.0, 1.0);
                let (v, _) = config.values_at(&u);
                post.model_values(&v).map(|m| (m, u[k]))
            };
            let (hi, uh) = at(FD_STEP)?;
            let (lo, ul) = at(-FD_STEP)?;
            Some(
                hi.iter()
                    .zip(&lo)
                    .zip(&scale)
                    .map(|((a, b), s)| (a - b) / (uh - ul) / s)
                    .collect(),
            )
        })
        .collect()
}

/// A parameter's Fisher information from its scaled gradient `g`, and each study's share.
fn study_information(studies: &[String], post: &Posterior<'_>, g: &[f64]) -> (f64, Vec<f64>) {
    let per: Vec<f64> = studies
        .iter()
        .map(|s| {
            post.targets
                .iter()
                .zip(g)
                .filter(|(t, _)| t.record.study == s)
                .map(|(_, v)| v * v)
                .sum()
        })
        .collect();
    let total: f64 = per.iter().sum();
    (total, per.iter().map(|v| v / total).collect::<Vec<_>>())
}
