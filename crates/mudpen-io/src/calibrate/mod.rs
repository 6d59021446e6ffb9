//! `mudpen calibrate`: seeded global fitting of constants to the paper's Section IV numbers.
//!
//! This module owns the calibration config schema (documented in `docs/calibration.md`), the
//! objective, the optimiser drivers and the three output files. It implements no equation of
//! the paper: every cost evaluation builds the Section IV cases with
//! [`studies::paper_cases`](crate::studies::paper_cases) and runs them with
//! [`stage_summary`](mudpen_core::stage::stage_summary), the same simulator as `mudpen run` and `mudpen paper`, so the residuals
//! it reports are exactly what `mudpen paper` reproduces with the calibrated constants.
//!
//! Layers, as in the rest of the crate:
//! - [`parse_config`] and [`CalibrationToml::to_config`] are pure: TOML text (and an already
//!   read start constant set) → a validated [`CalibrationConfig`], with errors at key paths
//!   ([`ScenarioError`]);
//! - [`calibrate`] is the pure core: config + reference data → [`CalibrationOutcome`]. It does
//!   no I/O and runs its evaluations on the current rayon pool;
//! - [`calibrate_command`] is `mudpen calibrate`: it reads the files, builds a pool of the
//!   requested size, draws the progress bar and writes `calibrated.toml`, `residuals.csv` and
//!   `calibration.json`.
//!
//! The optimisers are argmin's [`ParticleSwarm`](argmin::solver::particleswarm::ParticleSwarm) and [`NelderMead`](argmin::solver::neldermead::NelderMead), driven here step by step
//! through argmin's [`Solver`](argmin::core::Solver) trait (so that progress is reported per iteration without an
//! observer that would have to be `'static`). They search the unit cube: each fitted constant
//! is mapped from [0, 1] onto its bounds linearly or logarithmically ([`Scale`]).
//!
//! **Determinism.** Randomness lives only in the sequential solvers: the swarm takes
//! `Xoshiro256PlusPlus::seed_from_u64(seed)`, and the random Nelder-Mead restart points are
//! drawn from the same seed's `long_jump` stream, before any evaluation. The parallel code only
//! evaluates costs (particles and cases in parallel, results collected in order, sums taken in
//! a fixed order), so the same seed gives bit-identical constants at any thread count.
//!
//! **Robustness.** A constant set that the core rejects, a stage that fails (solver error,
//! chattering, non-finite state) and a non-finite or unusable model value each cost
//! [`RECORD_PENALTY`] per fitted record: large and finite, never a panic or a NaN.

mod config;
mod fit;
mod objective;
pub(crate) use objective::fitted_records;
mod schema;
#[cfg(test)]
mod tests;

pub use config::*;
pub use fit::*;
pub use objective::*;
pub use schema::*;

use std::path::Path;
use std::time::Instant;

use anyhow::Context;

use crate::config::{base_dir_of, load_constants_file, read_text, ScenarioError};
use crate::studies::{Record, ReferenceData};

/// The cost of one fitted record whose model value is missing or unusable (a rejected
/// constant set, a failed stage, a non-finite value, or a non-positive ratio under the `log`
/// objective): the squared relative error of a model 30 times off. Large, so a failure always
/// loses against any run that simulates, and finite, so that the optimisers stay well defined.
pub const RECORD_PENALTY: f64 = 1e3;

/// Weight of the squared distance outside the unit cube added to a Nelder-Mead point, which is
/// evaluated at its projection onto the bounds: it pulls the simplex back inside without
/// changing the cost on the bounds themselves.
const OUT_OF_BOUNDS_WEIGHT: f64 = 1e2;

/// Default number of particles of the swarm: enough to cover a dozen constants.
pub const DEFAULT_PARTICLES: usize = 40;
/// Default iterations of the swarm, or of each Nelder-Mead run.
pub const DEFAULT_ITERATIONS: u64 = 150;
/// Default edge of the initial Nelder-Mead simplex, in unit-cube coordinates (a tenth of each
/// search range).
pub const DEFAULT_SIMPLEX_SIZE: f64 = 0.1;
/// Default Nelder-Mead stopping tolerance: the standard deviation of the simplex's costs.
pub const DEFAULT_TOLERANCE: f64 = 1e-12;

/// The studies that may be fitted. F is withheld: it is predicted, never fitted.
pub const FITTABLE_STUDIES: [&str; 5] = ["A", "B", "C", "D", "E"];

// ---------------------------------------------------------------------------------------------

/// Options of `mudpen calibrate` that are not in the config file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CalibrateOptions {
    /// Overrides the config's seed.
    pub seed: Option<u64>,
    /// Size of the rayon pool; `None` uses one thread per core. Results do not depend on it.
    pub threads: Option<usize>,
    /// Draw a progress bar on stderr (only if stderr is a terminal).
    pub progress: bool,
}

/// A config file read with everything it names: the validated config, the reference data, and
/// the config as written (for the echo in `calibration.json`).
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    /// The config as written, with the seed override applied.
    pub toml: CalibrationToml,
    /// The validated config.
    pub config: CalibrationConfig,
    /// The reference records.
    pub reference: ReferenceData,
}

/// Reads a config file and the files it names (`start`, `reference`, relative to it).
/// Errors name the key path; the caller adds the config file name.
pub fn load_config(path: &Path, seed: Option<u64>) -> Result<LoadedConfig, ScenarioError> {
    let text = read_text(path)?;
    let mut toml = parse_config(&text)?;
    if let Some(s) = seed {
        toml.seed = s;
    }
    let dir = base_dir_of(path);
    let start = load_constants_file("start", &toml.start, dir)?;
    let reference = match &toml.reference {
        Some(file) => load_reference("reference", file, dir)?,
        None => ReferenceData::published(),
    };
    let config = toml.to_config(start)?;
    Ok(LoadedConfig {
        toml,
        config,
        reference,
    })
}

/// `mudpen calibrate CONFIG --out DIR`: runs the calibration of `config` and writes
/// `calibrated.toml`, `residuals.csv` and `calibration.json` under `out` (created if needed;
/// every file written atomically).
pub fn calibrate_command(
    config: &Path,
    out: &Path,
    opts: &CalibrateOptions,
) -> anyhow::Result<CalibrationOutcome> {
    let loaded = load_config(config, opts.seed).with_context(|| config.display().to_string())?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .context("building the thread pool")?;
    let total = loaded.config.optimizer.total_iterations();
    let bar =
        crate::progress::Progress::new(opts.progress, "mudpen calibrate", "iterations", total);
    let on_iter = |i: u64, cost: f64| {
        bar.set_position(i);
        bar.set_message(format!("best cost {cost:.6e}"));
    };
    let started = Instant::now();
    let outcome = pool
        .install(|| calibrate(&loaded.config, &loaded.reference, &on_iter))
        .with_context(|| format!("calibrating with {}", config.display()))?;
    let elapsed_s = started.elapsed().as_secs_f64();
    bar.finish();

    crate::output::ensure_dir(out)?;
    let toml = calibrated_toml(&outcome, config);
    crate::output::write_atomic(&out.join("calibrated.toml"), toml.as_bytes())?;
    crate::output::write_atomic(&out.join("residuals.csv"), &residuals_csv(&outcome)?)?;
    let json = calibration_json(
        &loaded.toml,
        config,
        &outcome,
        elapsed_s,
        pool.current_num_threads(),
    );
    let mut bytes = serde_json::to_vec_pretty(&json)?;
    bytes.push(b'\n');
    crate::output::write_atomic(&out.join("calibration.json"), &bytes)?;
    Ok(outcome)
}

pub(crate) fn percent(r: &Record) -> String {
    r.rel_error()
        .map_or("n/a".into(), |e| format!("{:+.2} %", 100.0 * e))
}

/// `calibrated.toml`: the constants file with a comment header. Contains nothing that depends
/// on the machine or the thread count.
pub fn calibrated_toml(o: &CalibrationOutcome, config: &Path) -> String {
    let mut h = String::new();
    h.push_str(
        "# Calibrated constants, written by `mudpen calibrate`. A constants file: a scenario\n",
    );
    h.push_str(
        "# includes it with [constants] file = \"...\" (group = \"abc\" for studies A, B, C).\n",
    );
    h.push_str(&format!("# config: {}\n", config.display()));
    h.push_str(&format!(
        "# seed: {}, method: {}, objective: {}\n",
        o.seed,
        o.method.label(),
        o.objective.label()
    ));
    h.push_str(&format!(
        "# cost: {:e}, rms relative error: {:.3} %, evaluations: {}\n",
        o.cost,
        100.0 * o.rms_rel_error,
        o.evaluations
    ));
    if let Some(w) = &o.worst {
        h.push_str(&format!(
            "# worst relative error: {} ({}:{}:{}, model {} {}, paper {} {})\n",
            percent(w),
            w.study,
            w.case,
            w.quantity,
            w.model.map_or("n/a".into(), |m| format!("{m:.6}")),
            w.unit,
            w.paper.map_or("n/a".into(), |p| format!("{p}")),
            w.unit,
        ));
    }
    h.push_str("# fitted:");
    for p in &o.parameters {
        let name = match p.group {
            Group::Main => p.key.clone(),
            Group::Abc => format!("group_abc.{}", p.key),
        };
        let flag = if p.at_bound { " (on its bound)" } else { "" };
        h.push_str(&format!(
            "\n#   {name} = {:?} in [{:?}, {:?}]{flag}",
            p.value, p.min, p.max
        ));
    }
    h.push_str("\n\n");
    h.push_str(&o.constants.to_toml());
    h
}

/// `residuals.csv`: study, case, quantity, unit, paper, model, rel_error, fitted.
pub fn residuals_csv(o: &CalibrationOutcome) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "study",
        "case",
        "quantity",
        "unit",
        "paper",
        "model",
        "rel_error",
        "fitted",
    ])?;
    let num = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:?}"));
    for (r, &f) in o.residuals.iter().zip(&o.fitted) {
        w.write_record([
            r.study.as_str(),
            r.case.as_str(),
            r.quantity.as_str(),
            r.unit.as_str(),
            &num(r.paper),
            &num(r.model),
            &num(r.rel_error()),
            if f { "true" } else { "false" },
        ])?;
    }
    Ok(w.into_inner()?)
}

/// `calibration.json`: the config echo, the run's numbers and the fitted values.
pub fn calibration_json(
    toml: &CalibrationToml,
    config_file: &Path,
    o: &CalibrationOutcome,
    elapsed_s: f64,
    threads: usize,
) -> serde_json::Value {
    let worst = o.worst.as_ref().map(|w| {
        serde_json::json!({
            "study": w.study, "case": w.case, "quantity": w.quantity, "unit": w.unit,
            "paper": w.paper, "model": w.model, "rel_error": w.rel_error(),
        })
    });
    let finite = |x: f64| if x.is_finite() { Some(x) } else { None };
    serde_json::json!({
        "config_file": config_file.display().to_string(),
        "config": toml,
        "seed": o.seed,
        "method": o.method.label(),
        "objective": o.objective.label(),
        "cost": finite(o.cost),
        "evaluations": o.evaluations,
        "iterations": o.iterations,
        "run_costs": o.run_costs,
        "elapsed_s": elapsed_s,
        "threads": threads,
        "parameters": o.parameters,
        "group_abc": o
            .constants
            .group_abc
            .as_ref()
            .map(|(k, v)| serde_json::json!({ "key": k, "value": v })),
        "rms_rel_error": finite(o.rms_rel_error),
        "worst": worst,
        "fitted_records": o.fitted.iter().filter(|&&f| f).count(),
    })
}
