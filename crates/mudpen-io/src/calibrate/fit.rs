//! The drivers (particle swarm, Nelder-Mead), the result and [`calibrate`].

use super::config::CalibrationConfig;
use super::config::Optimizer;
use super::objective::optimizer_error;
use super::objective::CalibrateError;
use super::objective::Objectives;
use super::objective::UnitCost;
use super::percent;
use super::schema::Group;
use super::schema::Method;
use super::schema::Objective;
use super::schema::Scale;
use crate::studies::paper_cases;
use crate::studies::records;
use crate::studies::PaperConstants;
use crate::studies::Record;
use crate::studies::ReferenceData;
use argmin::core::PopulationState;
use argmin::core::Problem;
use argmin::core::Solver;
use argmin::core::TerminationStatus;
use argmin::core::{CostFunction, IterState, State};
use argmin::solver::neldermead::NelderMead;
use argmin::solver::particleswarm::Particle;
use argmin::solver::particleswarm::ParticleSwarm;
use mudpen_core::stage::stage_summary;
use mudpen_core::stage::summary::Summary;
use mudpen_core::StageError;
use rand::Rng;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::Ordering;

/// Reports iterations with a running count across the optimiser's phases.
pub(crate) struct Progress<'a> {
    pub(crate) on_iter: &'a (dyn Fn(u64, f64) + Sync),
    pub(crate) done: u64,
    pub(crate) best: f64,
}

impl Progress<'_> {
    pub(crate) fn step(&mut self, cost: f64) {
        self.done += 1;
        self.best = self.best.min(cost);
        (self.on_iter)(self.done, self.best);
    }

    /// Skips to `done` (a run that stopped before its budget).
    pub(crate) fn skip_to(&mut self, done: u64) {
        if done > self.done {
            self.done = done;
            (self.on_iter)(self.done, self.best);
        }
    }
}

/// The random stream of swarm `index`: `seed_from_u64(seed)` advanced by `index` jumps of
/// 2^128 steps, so that swarms never share numbers and swarm 0 is the plain seed.
pub(crate) fn swarm_rng(seed: u64, index: usize) -> Xoshiro256PlusPlus {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    for _ in 0..index {
        rng.jump();
    }
    rng
}

/// One swarm: returns the best point in unit coordinates and its cost.
pub(crate) fn particle_swarm(
    obj: &Objectives<'_>,
    particles: usize,
    iterations: u64,
    rng: Xoshiro256PlusPlus,
    progress: &mut Progress<'_>,
) -> Result<(Vec<f64>, f64), CalibrateError> {
    let d = obj.config.parameters.len();
    let mut solver =
        ParticleSwarm::new((vec![0.0; d], vec![1.0; d]), particles).with_rng_generator(rng);
    let mut problem = Problem::new(UnitCost(obj));
    let state: PopulationState<Particle<Vec<f64>, f64>, f64> = PopulationState::new();
    let (mut state, _) = solver.init(&mut problem, state).map_err(optimizer_error)?;
    state.update();
    for _ in 0..iterations {
        let (next, _) = solver
            .next_iter(&mut problem, state)
            .map_err(optimizer_error)?;
        state = next;
        state.update();
        state.increment_iter();
        progress.step(state.get_best_cost());
    }
    let best = state
        .get_best_param()
        .map(|p| p.position.clone())
        .ok_or_else(|| CalibrateError::Optimizer {
            message: "the swarm has no best particle".into(),
        })?;
    Ok((best, state.get_best_cost()))
}

/// Nelder-Mead from `x0` (unit coordinates) for at most `iterations` iterations. When the
/// simplex collapses before the budget is spent, it is rebuilt around the best point and the
/// search goes on, until a rebuilt simplex no longer improves. Returns the best point (inside
/// the cube) and its cost.
pub(crate) fn nelder_mead(
    obj: &Objectives<'_>,
    x0: Vec<f64>,
    iterations: u64,
    simplex_size: f64,
    tolerance: f64,
    progress: &mut Progress<'_>,
) -> Result<(Vec<f64>, f64), CalibrateError> {
    let end = progress.done + iterations;
    let mut best: Vec<f64> = x0.iter().map(|x| x.clamp(0.0, 1.0)).collect();
    let mut best_cost = f64::INFINITY;
    let mut used = 0u64;
    while used < iterations {
        let simplex = simplex_around(&best, simplex_size);
        let mut solver = NelderMead::new(simplex)
            .with_sd_tolerance(tolerance)
            .map_err(optimizer_error)?;
        let mut problem = Problem::new(UnitCost(obj));
        let state: NmState = IterState::new();
        let (mut state, _) = solver.init(&mut problem, state).map_err(optimizer_error)?;
        state.update();
        while used < iterations {
            let status = <NelderMead<Vec<f64>, f64> as Solver<UnitCost, NmState>>::terminate(
                &mut solver,
                &state,
            );
            if let TerminationStatus::Terminated(_) = status {
                break;
            }
            let (next, _) = solver
                .next_iter(&mut problem, state)
                .map_err(optimizer_error)?;
            state = next;
            state.update();
            state.increment_iter();
            used += 1;
            progress.step(state.get_best_cost());
        }
        let run_cost = state.get_best_cost();
        let improved = run_cost < best_cost - tolerance;
        if run_cost < best_cost {
            if let Some(p) = state.get_best_param() {
                best = p.iter().map(|x| x.clamp(0.0, 1.0)).collect();
                best_cost = run_cost;
            }
        }
        if !improved {
            break;
        }
    }
    progress.skip_to(end);
    if !best_cost.is_finite() {
        best_cost = UnitCost(obj).cost(&best).map_err(optimizer_error)?;
    }
    Ok((best, best_cost))
}

/// The state of argmin's Nelder-Mead on unit-cube coordinates.
pub(crate) type NmState = IterState<Vec<f64>, (), (), (), (), f64>;

/// A right-angled simplex of edge `size` at `x`, each edge pointing into the unit cube.
pub(crate) fn simplex_around(x: &[f64], size: f64) -> Vec<Vec<f64>> {
    let mut simplex = vec![x.to_vec()];
    for i in 0..x.len() {
        let mut v = x.to_vec();
        v[i] = if x[i] + size <= 1.0 {
            x[i] + size
        } else {
            x[i] - size
        };
        simplex.push(v);
    }
    simplex
}

// ---------------------------------------------------------------------------------------------
// The result
// ---------------------------------------------------------------------------------------------

/// A fitted constant's value and where it sits in its range.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FittedParameter {
    /// The `[bit]` key.
    pub key: String,
    /// `main` or `abc`.
    pub group: Group,
    /// The fitted value.
    pub value: f64,
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
    /// Search scale.
    pub scale: Scale,
    /// Whether the value is within 0.1 % of the range (in the search scale) of a bound: a
    /// constant on its bound is not determined by the data, or wants a wider range.
    pub at_bound: bool,
}

/// What a calibration found.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationOutcome {
    /// The calibrated set: the start constants with the fitted values.
    pub constants: PaperConstants,
    /// The fitted constants, in config order.
    pub parameters: Vec<FittedParameter>,
    /// The objective at the calibrated set.
    pub cost: f64,
    /// Cost evaluations (each runs the fitted studies' cases once).
    pub evaluations: u64,
    /// Optimiser iterations counted against the budget.
    pub iterations: u64,
    /// The best cost of each independent run (swarm or Nelder-Mead run), before any polish:
    /// runs that end far apart found different basins.
    pub run_costs: Vec<f64>,
    /// Every paper-vs-model record of every study A-F at the calibrated set (F is predicted;
    /// B and F have no paper values).
    pub residuals: Vec<Record>,
    /// Whether each residual (same index) entered the objective.
    pub fitted: Vec<bool>,
    /// Root mean square of the fitted records' relative errors (model − paper)/paper.
    pub rms_rel_error: f64,
    /// The fitted record with the largest |relative error|.
    pub worst: Option<Record>,
    /// The seed used.
    pub seed: u64,
    /// The objective used.
    pub objective: Objective,
    /// The method used.
    pub method: Method,
}

impl CalibrationOutcome {
    /// One line for the terminal: cost, rms and worst relative error, evaluations.
    pub fn summary(&self) -> String {
        let worst = self.worst.as_ref().map_or(String::new(), |w| {
            format!(
                ", worst {} ({}:{}:{})",
                percent(w),
                w.study,
                w.case,
                w.quantity
            )
        });
        format!(
            "cost {:.6e}, rms relative error {:.2} %{worst}, {} evaluations",
            self.cost,
            100.0 * self.rms_rel_error,
            self.evaluations
        )
    }

    /// The fitted records with their relative errors.
    pub fn fitted_records(&self) -> impl Iterator<Item = &Record> {
        self.residuals
            .iter()
            .zip(&self.fitted)
            .filter(|(_, &f)| f)
            .map(|(r, _)| r)
    }
}

/// Runs a calibration. Pure: no I/O; the evaluations run on the current rayon pool (wrap the
/// call in `ThreadPool::install` to choose its size). `on_iter(iteration, best_cost)` is called
/// after every optimiser iteration, from the calling thread, with iterations counted from 1 up
/// to [`Optimizer::total_iterations`].
///
/// The same config gives bit-identical results at any thread count.
pub fn calibrate(
    config: &CalibrationConfig,
    reference: &ReferenceData,
    on_iter: &(dyn Fn(u64, f64) + Sync),
) -> Result<CalibrationOutcome, CalibrateError> {
    let obj = Objectives::new(config, reference)?;
    let mut progress = Progress {
        on_iter,
        done: 0,
        best: f64::INFINITY,
    };
    let mut run_costs = Vec::new();
    let (best, _) = optimise(config, &obj, &mut progress, &mut run_costs)?;
    let values: Vec<f64> = config
        .parameters
        .iter()
        .zip(&best)
        .map(|(p, &u)| p.value_at(u))
        .collect();
    let constants = config
        .constants_at(&values)
        .map_err(|e| CalibrateError::Start(StageError::Param(e)))?;
    let parameters = fitted_parameters(config, &values, &best);
    let (residuals, fitted) = residuals_at(config, &constants, reference)?;
    let (cost, rms_rel_error, worst) = fit_quality(config, &residuals, &fitted);
    Ok(CalibrationOutcome {
        constants,
        parameters,
        cost,
        evaluations: obj.evaluations.load(Ordering::Relaxed),
        iterations: progress.done,
        run_costs,
        residuals,
        fitted,
        rms_rel_error,
        worst,
        seed: config.seed,
        objective: config.objective,
        method: config.optimizer.method(),
    })
}

/// Runs the configured optimiser from the config's start (in unit coordinates): the best
/// point and its cost; each run's best cost is pushed to `run_costs`.
fn optimise(
    config: &CalibrationConfig,
    obj: &Objectives<'_>,
    progress: &mut Progress<'_>,
    run_costs: &mut Vec<f64>,
) -> Result<(Vec<f64>, f64), CalibrateError> {
    let start_unit: Vec<f64> = config
        .parameters
        .iter()
        .zip(config.start_values())
        .map(|(p, v)| p.unit_of(v))
        .collect();
    Ok(match config.optimizer {
        Optimizer::ParticleSwarm {
            swarms,
            particles,
            iterations,
            polish_iterations,
            simplex_size,
            tolerance,
        } => {
            let mut best: Option<(Vec<f64>, f64)> = None;
            for i in 0..swarms {
                let rng = swarm_rng(config.seed, i);
                let (x, c) = particle_swarm(obj, particles, iterations, rng, progress)?;
                run_costs.push(c);
                if best.as_ref().is_none_or(|(_, b)| c < *b) {
                    best = Some((x, c));
                }
            }
            let (x, c) = best.expect("at least one swarm");
            if polish_iterations > 0 {
                let (y, d) = nelder_mead(
                    obj,
                    x.clone(),
                    polish_iterations,
                    simplex_size,
                    tolerance,
                    progress,
                )?;
                if d < c {
                    (y, d)
                } else {
                    (x, c)
                }
            } else {
                (x, c)
            }
        }
        Optimizer::NelderMead {
            restarts,
            iterations,
            simplex_size,
            tolerance,
        } => {
            // Every start point is drawn before any evaluation, from its own stream.
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(config.seed);
            rng.long_jump();
            let d = config.parameters.len();
            let mut starts = vec![start_unit.clone()];
            for _ in 1..restarts {
                starts.push((0..d).map(|_| rng.random::<f64>()).collect());
            }
            let mut best: Option<(Vec<f64>, f64)> = None;
            for x0 in starts {
                let (x, c) = nelder_mead(obj, x0, iterations, simplex_size, tolerance, progress)?;
                run_costs.push(c);
                if best.as_ref().is_none_or(|(_, b)| c < *b) {
                    best = Some((x, c));
                }
            }
            best.expect("at least one run")
        }
    })
}

/// The fitted parameters at `values` (unit coordinates `unit`), flagged where they sit
/// within 1e-3 of a bound.
fn fitted_parameters(
    config: &CalibrationConfig,
    values: &[f64],
    unit: &[f64],
) -> Vec<FittedParameter> {
    config
        .parameters
        .iter()
        .zip(values)
        .zip(unit)
        .map(|((p, &value), &u)| FittedParameter {
            key: p.key.clone(),
            group: p.group,
            value,
            min: p.min,
            max: p.max,
            scale: p.scale,
            at_bound: !(1e-3..=1.0 - 1e-3).contains(&u),
        })
        .collect()
}

/// The objective over the fitted records, their RMS relative error and the worst record.
fn fit_quality(
    config: &CalibrationConfig,
    residuals: &[Record],
    fitted: &[bool],
) -> (f64, f64, Option<Record>) {
    // The objective at the calibrated set, from the reported records (the optimiser's own
    // value comes from the fast path without output grid, and may include the out-of-bounds
    // penalty of a point it then projected).
    let cost: f64 = residuals
        .iter()
        .zip(fitted)
        .filter(|(_, &f)| f)
        .map(|(r, _)| config.objective.term(r.model, r.paper.unwrap_or(f64::NAN)))
        .sum();
    let errors: Vec<(f64, &Record)> = residuals
        .iter()
        .zip(fitted)
        .filter(|(_, &f)| f)
        .filter_map(|(r, _)| r.rel_error().map(|e| (e, r)))
        .collect();
    let rms_rel_error = if errors.is_empty() {
        f64::NAN
    } else {
        (errors.iter().map(|(e, _)| e * e).sum::<f64>() / errors.len() as f64).sqrt()
    };
    let worst = errors
        .iter()
        .fold(None::<(f64, &Record)>, |acc, &(e, r)| match acc {
            Some((a, _)) if a.abs() >= e.abs() => acc,
            _ => Some((e, r)),
        })
        .map(|(_, r)| r.clone());
    (cost, rms_rel_error, worst)
}

/// Every record of every study at `constants`, with its own solver settings (a stage that
/// fails leaves its model values empty), and whether each is fitted.
pub(crate) fn residuals_at(
    config: &CalibrationConfig,
    constants: &PaperConstants,
    reference: &ReferenceData,
) -> Result<(Vec<Record>, Vec<bool>), CalibrateError> {
    let cases = paper_cases(constants).map_err(CalibrateError::Start)?;
    let summaries: Vec<Option<Summary>> = cases
        .par_iter()
        .map(|c| stage_summary(&c.spec).ok())
        .collect();
    let mut out = Vec::new();
    for (case, summary) in cases.iter().zip(&summaries) {
        match summary {
            Some(s) => out.extend(records(&[(case, s)], reference)),
            None => out.extend(case.quantities.iter().map(|q| Record {
                study: case.study.into(),
                case: case.label.clone(),
                quantity: (*q).into(),
                unit: crate::studies::unit_of(q).into(),
                model: None,
                paper: reference.lookup(case.study, &case.label, q),
            })),
        }
    }
    let fitted = out.iter().map(|r| config.is_fitted(r)).collect();
    Ok((out, fitted))
}
