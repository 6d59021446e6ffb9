//! `mudpen posterior`: reads the config, draws the progress bar, samples, and writes the
//! outputs atomically.

use super::bands;
use super::bands::sets_csv;
use super::bands::write_sets_csv;
use super::bands::Band;
use super::bands::PosteriorSets;
use super::bands::RecordBand;
use super::config::load_posterior;
use super::config::LoadedPosterior;
use super::config::ModelError;
use super::config::PosteriorConfig;
use super::error::PosteriorError;
use super::identifiability;
use super::identifiability::Identifiability;
use super::sample::sample_posterior_cancellable;
use super::sample::KeptSet;
use super::sample::PosteriorOutcome;
use crate::calibrate::Parameter;
use crate::calibrate::Scale;
use crate::studies::Record;
use anyhow::Context;
use std::path::Path;
use std::time::Instant;

// ---------------------------------------------------------------------------------------------
// `mudpen posterior`: files, pool, progress
// ---------------------------------------------------------------------------------------------

/// Options of `mudpen posterior` that are not in the config file: the same seed override,
/// pool size and progress switch as `mudpen calibrate`'s, so one type serves both.
pub type PosteriorOptions = crate::calibrate::CalibrateOptions;

/// What `mudpen posterior` found, for the terminal line.
#[derive(Debug, Clone)]
pub struct PosteriorReport {
    /// Seed used.
    pub seed: u64,
    /// Acceptance fraction.
    pub acceptance: f64,
    /// Smallest effective sample size over the coordinates.
    pub min_ess: f64,
    /// Largest split R-hat.
    pub max_rhat: f64,
    /// Largest rank-normalised split R-hat.
    pub max_rank_rhat: f64,
    /// Smallest bulk effective sample size over the coordinates.
    pub min_bulk_ess: f64,
    /// Smallest tail effective sample size over the coordinates.
    pub min_tail_ess: f64,
    /// Whether every coordinate meets the convergence thresholds
    /// ([`super::sample::Diagnostic::converged`]).
    pub converged: bool,
    /// Evaluations.
    pub evaluations: u64,
    /// Wall time, s.
    pub elapsed_s: f64,
    /// Published numbers of the fitted studies outside their predictive bands.
    pub outside: Vec<String>,
}

impl std::fmt::Display for PosteriorReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "posterior (seed {}): acceptance {:.2}, min ESS {:.0} (bulk {:.0}, tail {:.0}), max \
             split R-hat {:.3} (rank-normalised {:.3}): {}; {} evaluations in {:.0} s; {} fitted \
             numbers outside their 90 % predictive band",
            self.seed,
            self.acceptance,
            self.min_ess,
            self.min_bulk_ess,
            self.min_tail_ess,
            self.max_rhat,
            self.max_rank_rhat,
            if self.converged {
                "converged"
            } else {
                "not converged"
            },
            self.evaluations,
            self.elapsed_s,
            self.outside.len()
        )?;
        for o in &self.outside {
            write!(f, "\n  {o}")?;
        }
        Ok(())
    }
}

/// `mudpen posterior CONFIG --out DIR`: samples the posterior and writes `chain.csv`,
/// `posterior.csv`, `identifiability.csv`, `correlations.csv`, `bands.csv` and
/// `posterior.json` under `out` (each atomically).
pub fn posterior_command(
    config: &Path,
    out: &Path,
    opts: &PosteriorOptions,
) -> anyhow::Result<PosteriorReport> {
    posterior_command_cancellable(config, out, opts, &crate::cancel::Cancel::new())
}

/// [`posterior_command`], stopping with [`Cancelled`](crate::cancel::Cancelled) soon after
/// `cancel` is set (in the sampler, or between the sampler, the bands and the
/// identifiability table); nothing is written then. A flag never set changes nothing.
pub fn posterior_command_cancellable(
    config: &Path,
    out: &Path,
    opts: &PosteriorOptions,
    cancel: &crate::cancel::Cancel,
) -> anyhow::Result<PosteriorReport> {
    let stopped = || -> anyhow::Result<()> {
        if cancel.is_cancelled() {
            Err(crate::cancel::Cancelled.into())
        } else {
            Ok(())
        }
    };
    let loaded = load_posterior(config, opts.seed).with_context(|| config.display().to_string())?;
    let cfg = &loaded.config;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .context("building the thread pool")?;
    let bar = crate::progress::Progress::new(
        opts.progress,
        "mudpen posterior",
        "iterations",
        (cfg.pilot + cfg.iterations) as u64,
    );
    let on_iter = |i: usize, acc: f64| {
        bar.set_position(i as u64);
        bar.set_message(format!("acceptance {acc:.2}"));
    };
    let started = Instant::now();
    let outcome =
        pool.install(|| sample_posterior_cancellable(cfg, &loaded.reference, &on_iter, cancel));
    bar.finish();
    if let Err(PosteriorError::Cancelled(c)) = outcome {
        return Err(c.into());
    }
    let outcome =
        outcome.with_context(|| format!("sampling the posterior of {}", config.display()))?;
    let sets = PosteriorSets::of(cfg, &outcome);
    let bands = pool.install(|| {
        bands(
            &cfg.calibration.start,
            &sets,
            &loaded.reference,
            cfg.error.rounding,
        )
    })?;
    stopped()?;
    let (table, corr) = pool.install(|| identifiability(cfg, &loaded.reference, &outcome))?;
    stopped()?;
    let elapsed_s = started.elapsed().as_secs_f64();

    let fitted = |b: &RecordBand| band_is_fitted(cfg, b);
    let outside: Vec<String> = bands
        .iter()
        .filter(|b| fitted(b) && b.paper.is_some_and(|p| !b.predictive.contains(p)))
        .map(|b| {
            format!(
                "{}:{}:{} paper {} vs predictive [{}, {}] {}",
                b.study,
                b.case,
                b.quantity,
                b.paper.unwrap_or(f64::NAN),
                sig4(b.predictive.p05),
                sig4(b.predictive.p95),
                b.unit
            )
        })
        .collect();

    let param_names: Vec<String> = cfg
        .calibration
        .parameters
        .iter()
        .map(Parameter::name)
        .collect();
    write_tables(out, cfg, &outcome, &param_names, &table, &corr, &bands)?;
    let report = PosteriorReport::of(&outcome, cfg.seed, elapsed_s, outside);
    let json = posterior_json(
        config,
        &loaded,
        &outcome,
        &report,
        &param_names,
        pool.current_num_threads(),
    );
    let mut bytes = serde_json::to_vec_pretty(&json)?;
    bytes.push(b'\n');
    crate::output::write_atomic(&out.join("posterior.json"), &bytes)?;
    Ok(report)
}

impl PosteriorReport {
    /// The summary of a sampled posterior: acceptance, the worst diagnostics, the verdict.
    fn of(outcome: &PosteriorOutcome, seed: u64, elapsed_s: f64, outside: Vec<String>) -> Self {
        let d = &outcome.diagnostics;
        let least = |f: fn(&super::sample::Diagnostic) -> f64| {
            d.iter().map(f).fold(f64::INFINITY, f64::min)
        };
        let most = |f: fn(&super::sample::Diagnostic) -> f64| {
            d.iter().map(f).fold(f64::NEG_INFINITY, f64::max)
        };
        PosteriorReport {
            seed,
            acceptance: outcome.chain.acceptance(),
            min_ess: least(|d| d.ess),
            max_rhat: most(|d| d.split_rhat),
            max_rank_rhat: most(|d| d.rank_rhat),
            min_bulk_ess: least(|d| d.bulk_ess),
            min_tail_ess: least(|d| d.tail_ess),
            converged: outcome
                .diagnostics
                .iter()
                .all(super::sample::Diagnostic::converged),
            evaluations: outcome.evaluations,
            elapsed_s,
            outside,
        }
    }
}

/// Whether a band's record is one the calibration fits (the others are predictions).
fn band_is_fitted(cfg: &PosteriorConfig, b: &RecordBand) -> bool {
    cfg.calibration.is_fitted(&Record {
        study: b.study.clone(),
        case: b.case.clone(),
        quantity: b.quantity.clone(),
        unit: b.unit.clone(),
        model: None,
        paper: b.paper,
    })
}

/// Writes the CSV tables: the kept chain (streamed), the posterior sets, identifiability,
/// the correlations and the bands.
fn write_tables(
    out: &Path,
    cfg: &PosteriorConfig,
    outcome: &PosteriorOutcome,
    param_names: &[String],
    table: &[Identifiability],
    corr: &[Vec<f64>],
    bands: &[RecordBand],
) -> anyhow::Result<()> {
    let fitted = |b: &RecordBand| band_is_fitted(cfg, b);
    crate::output::ensure_dir(out)?;
    // streamed: the chain's text (about 300 bytes a set, a million sets) is never held whole
    let kept = (outcome.burn_in..outcome.chain.iterations)
        .flat_map(|t| (0..outcome.chain.walkers).map(move |w| (t, w)))
        .map(|(t, w)| {
            let (values, model_error) = cfg.values_at(outcome.chain.position(t, w));
            KeptSet {
                iteration: t,
                walker: w,
                log_posterior: outcome.chain.log_prob_at(t, w),
                values,
                model_error,
            }
        });
    crate::output::write_atomic_with(&out.join("chain.csv"), |w| {
        write_sets_csv(w, param_names, kept)
    })?;
    crate::output::write_atomic(
        &out.join("posterior.csv"),
        &sets_csv(param_names, &outcome.sets)?,
    )?;
    crate::output::write_atomic(
        &out.join("identifiability.csv"),
        &identifiability_csv(table)?,
    )?;
    crate::output::write_atomic(
        &out.join("correlations.csv"),
        &correlations_csv(&outcome.names, corr)?,
    )?;
    crate::output::write_atomic(&out.join("bands.csv"), &bands_csv(bands, &fitted)?)?;
    Ok(())
}

/// posterior.json: the config as read, the chain's settings and diagnostics, the verdict,
/// the best set and the records outside their predictive band.
fn posterior_json(
    config: &Path,
    loaded: &LoadedPosterior,
    outcome: &PosteriorOutcome,
    report: &PosteriorReport,
    param_names: &[String],
    threads: usize,
) -> serde_json::Value {
    let cfg = &loaded.config;
    let elapsed_s = report.elapsed_s;
    let finite = |x: f64| if x.is_finite() { Some(x) } else { None };
    serde_json::json!({
        "config_file": config.display().to_string(),
        "config": loaded.toml,
        "seed": cfg.seed,
        "walkers": cfg.walkers,
        "iterations": cfg.iterations,
        "burn_in": cfg.burn_in,
        "pilot": cfg.pilot,
        "pilot_dispersion": cfg.pilot_dispersion,
        "pilot_acceptance": outcome.pilot_acceptance,
        "coordinates": cfg.coordinates,
        "de_fraction": cfg.de_fraction,
        "snooker_fraction": cfg.snooker_fraction,
        "linear": param_names.iter().zip(&cfg.linear).filter(|(_, l)| **l)
            .map(|(n, _)| n.clone()).collect::<Vec<_>>(),
        "sets": cfg.sets,
        "fitted_records": outcome.records,
        "error_model": {
            "model_error": match cfg.error.model_error {
                ModelError::Fixed(s) => serde_json::json!({"fixed": s}),
                ModelError::Sampled { min, max } => serde_json::json!({"log_uniform": [min, max]}),
            },
            "rounding": cfg.error.rounding,
        },
        "acceptance": report.acceptance,
        "evaluations": outcome.evaluations,
        "failed_evaluations": outcome.failures,
        "stopped_early": outcome.stopped_early,
        "stage_simulations": outcome.stage_runs,
        "elapsed_s": elapsed_s,
        "threads": threads,
        "diagnostics": outcome.diagnostics.iter().map(|d| serde_json::json!({
            "name": d.name, "tau": finite(d.tau), "tau_reliable": d.tau_reliable,
            "ess": finite(d.ess), "split_rhat": finite(d.split_rhat),
            "rank_split_rhat": finite(d.rank_rhat),
            "bulk_ess": finite(d.bulk_ess), "tail_ess": finite(d.tail_ess),
            "converged": d.converged(),
        })).collect::<Vec<_>>(),
        "converged": {
            "verdict": report.converged,
            "max_rank_split_rhat": super::sample::CONVERGED_RHAT,
            "min_bulk_ess": super::sample::CONVERGED_ESS,
            "min_tail_ess": super::sample::CONVERGED_ESS,
            "not_converged": outcome.diagnostics.iter().filter(|d| !d.converged())
                .map(|d| d.name.clone()).collect::<Vec<_>>(),
        },
        "best": outcome.names.iter().zip(cfg.values_at(&outcome.best_unit).0.iter().chain([cfg.values_at(&outcome.best_unit).1].iter()))
            .map(|(n, v)| (n.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        "outside_predictive_band": report.outside,
    })
}

pub(super) fn sig4(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

pub(super) fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:?}")
    } else {
        String::new()
    }
}

pub(super) fn identifiability_csv(table: &[Identifiability]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let studies: Vec<String> = table
        .first()
        .map(|t| {
            t.study_share
                .iter()
                .map(|(s, _)| format!("share_{s}"))
                .collect()
        })
        .unwrap_or_default();
    let mut header: Vec<String> = [
        "parameter",
        "scale",
        "min",
        "max",
        "p05",
        "p50",
        "p95",
        "factor_p95_p05",
        "wider_than_2x",
        "contraction",
        "sd_marginal_unit",
        "sd_conditional_unit",
        "pinned",
    ]
    .map(String::from)
    .to_vec();
    header.extend(studies);
    header.extend(["most_correlated".into(), "correlation".into()]);
    w.write_record(&header)?;
    for t in table {
        let mut row = vec![
            t.name.clone(),
            match t.scale {
                Scale::Linear => "linear".into(),
                Scale::Log => "log".into(),
            },
            num(t.min),
            num(t.max),
            num(t.interval.p05),
            num(t.interval.p50),
            num(t.interval.p95),
            num(t.factor),
            t.wide.to_string(),
            num(t.contraction),
            num(t.sd_marginal),
            num(t.sd_conditional),
            t.pinned.into(),
        ];
        row.extend(t.study_share.iter().map(|(_, v)| num(*v)));
        match &t.most_correlated {
            Some((n, c)) => row.extend([n.clone(), num(*c)]),
            None => row.extend([String::new(), String::new()]),
        }
        w.write_record(&row)?;
    }
    Ok(w.into_inner()?)
}

pub(super) fn correlations_csv(names: &[String], corr: &[Vec<f64>]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let mut header = vec![String::new()];
    header.extend(names.iter().cloned());
    w.write_record(&header)?;
    for (n, row) in names.iter().zip(corr) {
        let mut r = vec![n.clone()];
        r.extend(row.iter().map(|v| num(*v)));
        w.write_record(&r)?;
    }
    Ok(w.into_inner()?)
}

pub(super) fn bands_csv(
    bands: &[RecordBand],
    fitted: &dyn Fn(&RecordBand) -> bool,
) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "study",
        "case",
        "quantity",
        "unit",
        "paper",
        "fitted",
        "p05",
        "p50",
        "p95",
        "predictive_p05",
        "predictive_p95",
        "paper_in_band",
        "paper_in_predictive",
        "failed_sets",
    ])?;
    let opt = |v: Option<f64>| v.map_or(String::new(), num);
    for b in bands {
        let inside = |band: &Band| {
            b.paper
                .map_or(String::new(), |p| band.contains(p).to_string())
        };
        w.write_record([
            b.study.clone(),
            b.case.clone(),
            b.quantity.clone(),
            b.unit.clone(),
            opt(b.paper),
            fitted(b).to_string(),
            num(b.band.p05),
            num(b.band.p50),
            num(b.band.p95),
            num(b.predictive.p05),
            num(b.predictive.p95),
            inside(&b.band),
            inside(&b.predictive),
            b.failed_sets.to_string(),
        ])?;
    }
    Ok(w.into_inner()?)
}
