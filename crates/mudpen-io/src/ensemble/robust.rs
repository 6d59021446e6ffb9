//! `mudpen plan WRECK.toml --robust N --ensemble ENSEMBLE.toml`: the plan that succeeds on the
//! most sampled seabeds ([`mudpen_core::robust`]).
//!
//! The soil distributions come from a bore ensemble file (`[[ensemble.vary]]`, see
//! `docs/ensemble.md`); its targets are applied to the wreck being planned. The seabeds are
//! drawn from streams seeded by [`mudpen_core::ensemble::sample_seed`]`(seed ^ ROBUST_SALT,
//! i)`: indices 0..N score the candidates, N..N+K generate the scenario candidates. The salt
//! keeps them apart from an ensemble run's own samples under the same seed, so an ensemble
//! that measures a robust plan does not measure it on the seabeds that chose it.
//!
//! `plan.json` gets a `robust` object: every candidate with its open-loop success rate and
//! Wilson 95 % interval over the same N seabeds, the chosen one, and the nominal optimum's
//! rate for comparison. The other files are those of `mudpen plan`, for the chosen schedule
//! replayed on the nominal seabed.

use mudpen_core::params::key::Units;
use std::path::Path;

use anyhow::{bail, Context, Result};
use mudpen_core::planner::{ValidWreckSpec, WreckSpec};
use mudpen_core::robust::{robust_plan, RobustOptions, RobustPlan};

use super::{load_ensemble, Base, EnsembleScenario};
use crate::wreck::{load_wreck, replay, BoreReport, ResultJson, WreckFiles, WreckScenario};

/// XORed into the seed of the robust planner's seabed streams (ASCII "ROBUST").
pub const ROBUST_SALT: u64 = 0x0000_524F_4255_5354;

/// Settings of a robust plan.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustSettings {
    /// Scoring seabeds N (≥ 1).
    pub samples: u64,
    /// Seabeds that generate scenario candidates K. Default 6.
    pub generators: u64,
    /// Seed of the seabed streams.
    pub seed: u64,
    /// Candidate generation.
    pub options: RobustOptions,
}

impl RobustSettings {
    /// N scoring seabeds under `seed`, with the default generators and options.
    pub fn new(samples: u64, seed: u64) -> Self {
        Self {
            samples,
            generators: 6,
            seed,
            options: RobustOptions::default(),
        }
    }
}

/// The ensemble's distributions applied to `wreck` (in place of the ensemble's own base):
/// every varied layer index must exist in the wreck's seabed.
pub fn uncertainty_for(
    mut ens: EnsembleScenario,
    wreck: &ValidWreckSpec,
) -> Result<EnsembleScenario> {
    let Base::Bore { wreck: w, .. } = &mut ens.base else {
        bail!("ensemble: a bore ensemble (kind = \"bore\") is needed for its soil distributions");
    };
    **w = wreck.clone();
    for (i, v) in ens.vary.iter().enumerate() {
        if v.target
            .value(&wreck.bore.constants, &wreck.bore.layers, Units::Key)
            .is_none()
        {
            bail!(
                "ensemble.vary[{i}].target = \"{}\": the wreck's seabed has no such layer",
                v.target.short_path()
            );
        }
    }
    Ok(ens)
}

/// Draws the scoring seabeds (indices 0..N) and the generators (N..N+K) and plans robustly.
/// Samples whose drawn inputs are invalid are skipped; their count is returned.
pub fn plan_robust(
    nominal: &WreckSpec,
    uncertainty: &EnsembleScenario,
    s: &RobustSettings,
) -> Result<(RobustPlan, u64)> {
    if s.samples == 0 {
        bail!("--robust 0: expected at least one seabed");
    }
    let seed = s.seed ^ ROBUST_SALT;
    let mut skipped = 0;
    let mut draw = |range: std::ops::Range<u64>| -> Vec<ValidWreckSpec> {
        range
            .filter_map(|i| match uncertainty.draw_wreck(seed, i) {
                Ok(w) => Some(w),
                Err(_) => {
                    skipped += 1;
                    None
                }
            })
            .collect()
    };
    let seabeds = draw(0..s.samples);
    let generators = draw(s.samples..s.samples + s.generators);
    let r = robust_plan(nominal, &generators, &seabeds, &s.options).context("planning robustly")?;
    Ok((r, skipped))
}

/// `plan` (a plan.json) as pretty JSON with the `robust` object added. The robust object
/// holds counts, rates in [0, 1] and a null rate only when no seabed could be evaluated; the
/// plan's own numbers are checked by whoever rendered it.
pub(crate) fn with_robust<T: serde::Serialize>(
    plan: &T,
    robust: &serde_json::Value,
) -> Result<Vec<u8>> {
    let mut v = serde_json::to_value(plan)?;
    if let serde_json::Value::Object(m) = &mut v {
        m.insert("robust".into(), robust.clone());
    }
    let mut bytes = serde_json::to_vec_pretty(&v)?;
    bytes.push(b'\n');
    Ok(bytes)
}

/// The `robust` object of `plan.json`.
pub fn robust_json(r: &RobustPlan, s: &RobustSettings, skipped: u64) -> serde_json::Value {
    robust_json_of(&r.scored, r.best, s, skipped)
}

/// The `robust` object of `plan.json` for the candidates `scored` of which `best` was chosen.
pub(crate) fn robust_json_of(
    scored: &[(mudpen_core::robust::Candidate, mudpen_core::robust::Score)],
    best: usize,
    s: &RobustSettings,
    skipped: u64,
) -> serde_json::Value {
    let one = |c: &mudpen_core::robust::Candidate, sc: &mudpen_core::robust::Score| {
        let (lo, hi) = sc.ci95();
        serde_json::json!({
            "label": c.label,
            "stages": c.schedule.len(),
            "feasible_as_planned": c.feasible_as_planned,
            "evaluated": sc.evaluated,
            "successes": sc.successes,
            "failed": sc.failed,
            "success_rate": sc.rate(),
            "success_ci95": [lo, hi],
        })
    };
    let (c, sc) = &scored[best];
    let (c0, s0) = &scored[0];
    serde_json::json!({
        "samples": s.samples,
        "generators": s.generators,
        "seed": s.seed,
        "stream_seed": s.seed ^ ROBUST_SALT,
        "skipped_samples": skipped,
        "rule": "most open-loop successes over the same seabeds (common random numbers); ties: the nominal optimum, then fewer stages, then less drilled length",
        "chosen": one(c, sc),
        "nominal_optimum": one(c0, s0),
        "candidates": scored.iter().map(|(c, s)| one(c, s)).collect::<Vec<_>>(),
    })
}

/// The result of [`robust_plan_command`].
pub struct RobustPlanReport {
    /// The chosen schedule replayed on the nominal seabed.
    pub report: BoreReport,
    /// The robust plan with every candidate's score.
    pub robust: RobustPlan,
    /// `plan.json`'s `robust` object.
    pub json: serde_json::Value,
}

/// `mudpen plan WRECK.toml --robust N --ensemble ENSEMBLE.toml --out DIR`: writes the files of
/// `mudpen plan` for the most robust schedule, with the `robust` object in `plan.json`.
/// Returns the replay of the chosen schedule on the nominal seabed.
pub fn robust_plan_command(
    wreck_toml: &Path,
    ensemble_toml: &Path,
    settings: &RobustSettings,
    out: &Path,
    plots: bool,
) -> Result<RobustPlanReport> {
    let w: WreckScenario =
        crate::app::load_as(wreck_toml, crate::app::InputKind::Wreck, load_wreck)?;
    let ens = crate::app::load_as(
        ensemble_toml,
        crate::app::InputKind::Ensemble,
        load_ensemble,
    )?;
    let ens = uncertainty_for(ens, &w.spec).with_context(|| ensemble_toml.display().to_string())?;
    let t0 = std::time::Instant::now();
    let (r, skipped) = plan_robust(&w.spec, &ens, settings)?;
    let elapsed = t0.elapsed().as_secs_f64();
    let chosen = r.chosen().0.schedule.clone();
    let report = replay(&w.spec, &chosen).context("replaying the robust plan")?;
    let mut json = ResultJson::from_report("plan", w.title.clone(), &w.spec, &report);
    json.candidates = Some(r.nominal.candidates);
    json.planning_time_s = Some(elapsed);
    let mut files = WreckFiles::render("plan.json", &json, &w, &report.run, None, plots)?;
    let robust = robust_json(&r, settings, skipped);
    // render() has checked the plan's numbers
    files.files[0].1 = with_robust(&json, &robust)?;
    files.write(out)?;
    Ok(RobustPlanReport {
        report,
        robust: r,
        json: robust,
    })
}
