//! The objective: the weighted residuals of the fitted records, and the errors of the pure core.

use super::config::CalibrationConfig;
use super::config::RecordId;
use super::schema::Objective;
use super::OUT_OF_BOUNDS_WEIGHT;
use super::RECORD_PENALTY;
use crate::studies::paper_cases;
use crate::studies::quantity;
use crate::studies::Record;
use crate::studies::ReferenceData;
use argmin::core::CostFunction;
use mudpen_core::stage::stage_summary;
use mudpen_core::stage::summary::Summary;
use mudpen_core::StageError;
use rayon::prelude::*;
use std::sync::atomic::AtomicU64;
use std::sync::atomic::Ordering;

/// Why a calibration could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrateError {
    /// The start constants cannot build the studies' cases.
    #[error("the start constants cannot build the paper's cases: {0}")]
    Start(#[source] StageError),
    /// A reference record names no case or quantity of the paper's studies.
    #[error("reference record {index} ({id}) names no case and quantity of the paper's studies")]
    UnknownRecord {
        /// Index in the reference's `records`.
        index: usize,
        /// The record.
        id: RecordId,
    },
    /// A fitted record's paper value the objective cannot use.
    #[error("reference record {id}: paper value {paper} does not suit the {objective} objective, which needs a {need} value")]
    UnusableRecord {
        /// The record.
        id: RecordId,
        /// Its paper value.
        paper: f64,
        /// The objective's label.
        objective: &'static str,
        /// What the objective needs.
        need: &'static str,
    },
    /// No reference record is left to fit.
    #[error("nothing to fit: the reference has no record of studies {} that is not excluded", .studies.join(", "))]
    NoRecords {
        /// The fitted studies.
        studies: Vec<String>,
    },
    /// The optimiser reported an error.
    #[error("optimiser error: {message}")]
    Optimizer {
        /// argmin's message.
        message: String,
    },
}

// ---------------------------------------------------------------------------------------------
// The objective
// ---------------------------------------------------------------------------------------------

/// The cost of constant sets: the fitted records, the cases they need, and a counter.
pub(crate) struct Objectives<'a> {
    pub(crate) config: &'a CalibrationConfig,
    pub(crate) targets: Vec<FittedRecord>,
    /// Indices (into `paper_cases`) of the cases that have fitted records, in order.
    pub(crate) needed: Vec<usize>,
    pub(crate) evaluations: AtomicU64,
}

impl<'a> Objectives<'a> {
    pub(crate) fn new(
        config: &'a CalibrationConfig,
        reference: &ReferenceData,
    ) -> Result<Self, CalibrateError> {
        let need = match config.objective {
            Objective::Relative => "finite non-zero",
            Objective::Log => "finite positive",
        };
        let usable = |paper: f64| match config.objective {
            Objective::Relative => paper.is_finite() && paper != 0.0,
            Objective::Log => paper.is_finite() && paper > 0.0,
        };
        let fitted = fitted_records(config, reference, config.objective.label(), need, usable)?;
        let targets = fitted;
        if targets.is_empty() {
            return Err(CalibrateError::NoRecords {
                studies: config.studies.clone(),
            });
        }
        let mut needed: Vec<usize> = targets.iter().map(|t| t.case).collect();
        needed.dedup();
        Ok(Self {
            config,
            targets,
            needed,
            evaluations: AtomicU64::new(0),
        })
    }

    pub(crate) fn failed(&self) -> f64 {
        RECORD_PENALTY * self.targets.len() as f64
    }

    /// The objective at parameter values (in the parameters' units). Runs the needed cases in
    /// parallel; the sum is taken in record order.
    ///
    /// The stages run without the output grid (the summary fast path, about 30 % faster with
    /// the stiff viscous rotation): the maxima then come from the accepted steps and events,
    /// refined by a parabola, and differ from the 1 ms grid's by < 1e-5 relative on the paper's
    /// cases. The reported residuals are recomputed with the start file's solver settings.
    pub(crate) fn cost(&self, values: &[f64]) -> f64 {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let Ok(mut pc) = self.config.constants_at(values) else {
            return self.failed();
        };
        pc.solver.output_interval_s = None;
        let Ok(cases) = paper_cases(&pc) else {
            return self.failed();
        };
        let summaries: Vec<Option<Summary>> = self
            .needed
            .par_iter()
            .map(|&i| stage_summary(&cases[i].spec).ok())
            .collect();
        let by_case = |case: usize| -> Option<&Summary> {
            let k = self.needed.iter().position(|&i| i == case)?;
            summaries[k].as_ref()
        };
        let mut total = 0.0;
        for t in &self.targets {
            let model = by_case(t.case).and_then(|s| quantity(s, t.quantity));
            total += self.config.objective.term(model, t.paper);
        }
        total
    }

    /// The objective at unit-cube coordinates.
    pub(crate) fn cost_at_unit(&self, u: &[f64]) -> f64 {
        let values: Vec<f64> = self
            .config
            .parameters
            .iter()
            .zip(u)
            .map(|(p, &x)| p.value_at(x))
            .collect();
        self.cost(&values)
    }
}

/// argmin's view of the objective: unit-cube coordinates → cost. Points outside the cube (only
/// Nelder-Mead makes them) are evaluated at their projection plus a distance penalty.
pub(crate) struct UnitCost<'a, 'b>(pub(crate) &'b Objectives<'a>);

impl CostFunction for UnitCost<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let outside: f64 = u
            .iter()
            .map(|&x| {
                let d = if x.is_nan() {
                    1.0
                } else {
                    x - x.clamp(0.0, 1.0)
                };
                d * d
            })
            .sum();
        Ok(self.0.cost_at_unit(u) + OUT_OF_BOUNDS_WEIGHT * outside)
    }
}

pub(crate) fn optimizer_error(e: argmin::core::Error) -> CalibrateError {
    CalibrateError::Optimizer {
        message: e.to_string(),
    }
}

// ---------------------------------------------------------------------------------------------

/// One fitted published number: the index of its case in [`paper_cases`], its study and
/// quantity, and the paper's value.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FittedRecord {
    pub(crate) case: usize,
    pub(crate) study: &'static str,
    pub(crate) quantity: &'static str,
    pub(crate) paper: f64,
}

/// The records the config fits, in the order of the paper's cases at its start constants. Every reference record must name a known case and quantity, and every fitted
/// number must pass `usable` (else `UnusableRecord`, naming `objective` and `need`). Shared by
/// the calibration's objective and the posterior's likelihood.
pub(crate) fn fitted_records(
    config: &CalibrationConfig,
    reference: &ReferenceData,
    objective: &'static str,
    need: &'static str,
    usable: impl Fn(f64) -> bool,
) -> Result<Vec<FittedRecord>, CalibrateError> {
    let cases = paper_cases(&config.start).map_err(CalibrateError::Start)?;
    for (index, r) in reference.records.iter().enumerate() {
        let known = cases.iter().any(|c| {
            c.study == r.study && c.label == r.case && c.quantities.contains(&r.quantity.as_str())
        });
        if !known {
            return Err(CalibrateError::UnknownRecord {
                index,
                id: RecordId {
                    study: r.study.clone(),
                    case: r.case.clone(),
                    quantity: r.quantity.clone(),
                },
            });
        }
    }
    let mut fitted = Vec::new();
    for (i, c) in cases.iter().enumerate() {
        for &q in c.quantities {
            let rec = Record {
                study: c.study.into(),
                case: c.label.clone(),
                quantity: q.into(),
                unit: String::new(),
                model: None,
                paper: reference.lookup(c.study, &c.label, q),
            };
            if !config.is_fitted(&rec) {
                continue;
            }
            let paper = rec.paper.unwrap_or(f64::NAN);
            if !usable(paper) {
                return Err(CalibrateError::UnusableRecord {
                    id: RecordId {
                        study: rec.study,
                        case: rec.case,
                        quantity: rec.quantity,
                    },
                    paper,
                    objective,
                    need,
                });
            }
            fitted.push(FittedRecord {
                case: i,
                study: c.study,
                quantity: q,
                paper,
            });
        }
    }
    Ok(fitted)
}
