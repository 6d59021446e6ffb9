//! The log-posterior of a config on its data: the fitted records with their error terms
//! ([`Posterior`]), the model values at given constants (stopped early when the likelihood is
//! proven below a floor), the log-likelihood, and the log-posterior in unit-cube coordinates.

use std::sync::atomic::{AtomicU64, Ordering};

use mudpen_core::stage::stage_summary;

use super::config::{printed_unit, PosteriorConfig};
use super::error::PosteriorError;
use crate::calibrate::{CalibrateError, FittedRecord, Group};
use crate::studies::{paper_cases, quantity, ReferenceData};

/// One fitted record with its error-model terms.
#[derive(Debug, Clone)]
pub(super) struct FittedTerm {
    /// The published number, its case, study and quantity.
    pub(super) record: FittedRecord,
    /// Rounding variance δ²/12 (0 without rounding).
    pub(super) round_var: f64,
}

impl FittedTerm {
    /// The variance of the published number at relative model error `sigma`:
    /// v = (σ p)² + δ²/12.
    #[inline]
    pub(super) fn variance(&self, sigma: f64) -> f64 {
        (sigma * self.record.paper).powi(2) + self.round_var
    }

    /// The record's term of ln L at model value `model`: −½ [r²/v + ln v], r = m − p. At most
    /// −½ ln v, its value for an exact match.
    #[inline]
    pub(super) fn term(&self, model: f64, sigma: f64) -> f64 {
        let v = self.variance(sigma);
        let r = model - self.record.paper;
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
    pub(super) config: &'a PosteriorConfig,
    pub(super) targets: Vec<FittedTerm>,
    needed: Vec<usize>,
    /// For each entry of `needed`, the range of its records in `targets` (contiguous: the
    /// records are in case order).
    spans: Vec<std::ops::Range<usize>>,
    /// The order in which an evaluation simulates the cases (indices into `needed`): worst
    /// fitted at the init constants first, so that a proposal that loses likelihood is found
    /// out after as few stages as possible. Any order gives the same values and the same chain.
    pub(super) order: Vec<usize>,
    /// The init constants, unit coordinates.
    pub(super) init_unit: Vec<f64>,
    /// The model values at the init constants (`None` if they do not simulate).
    pub(super) init_model: Option<Vec<f64>>,
    pub(super) evaluations: AtomicU64,
    pub(super) failures: AtomicU64,
    /// Evaluations stopped early: rejected before every case was simulated.
    pub(super) stopped: AtomicU64,
    /// Stage simulations run.
    pub(super) stages: AtomicU64,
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
                    record: f,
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
        let mut needed: Vec<usize> = targets.iter().map(|t| t.record.case).collect();
        needed.dedup();
        let spans = needed
            .iter()
            .map(|&c| {
                let first = targets.iter().position(|t| t.record.case == c).unwrap_or(0);
                let n = targets.iter().filter(|t| t.record.case == c).count();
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
                        .map(|k| {
                            ((m[k] - post.targets[k].record.paper) / post.targets[k].record.paper)
                                .powi(2)
                        })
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
                    match quantity(&summary, t.record.quantity).filter(|v| v.is_finite()) {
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
    pub(super) fn log_likelihood(&self, model: &[f64], sigma: f64) -> f64 {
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
