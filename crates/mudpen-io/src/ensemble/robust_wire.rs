//! `mudpen plan WIRE.toml --robust N --ensemble ENSEMBLE.toml`: the schedule for a wire under
//! a surveyed site that succeeds blind on the most sampled seabeds, judged in 3D.
//!
//! The method is the wreck file's ([`super::robust`], [`mudpen_core::robust`]) with the site's
//! planner and judge:
//! - the seabeds: `[[ensemble.vary]]` of the ensemble file (a bore ensemble, of a wreck or of
//!   a wire) applied to the wire's seabed, drawn from the streams of
//!   `sample_seed(seed ^ ROBUST_SALT, i)`: indices 0..N score, N..N+K generate;
//! - the candidates: the nominal optimum (`mudpen plan WIRE.toml`), the plans with the
//!   clearance raised by each margin and the exit tolerance scaled
//!   ([`RobustOptions`](mudpen_core::robust::RobustOptions)), and the plan under the site on
//!   each generating seabed; repeated and empty schedules are dropped;
//! - the score: each candidate drilled open loop on each scoring seabed, its last drill pushed
//!   on to break out, and judged in 3D: the clearance to the hull mesh, the exit through the
//!   mudline within the tolerance, and in the wire frame the stage, propulsion, bend and
//!   in-soil checks (as the open loop of a bore ensemble of the wire judges it);
//! - the choice: most successes, then the nominal optimum, then fewer stages, then less
//!   drilled length.
//!
//! The files are those of `mudpen plan WIRE.toml` for the chosen schedule replayed under the
//! site on the nominal seabed, with the `robust` object in `plan.json`.

use std::path::Path;

use anyhow::{bail, Context, Result};
use mudpen_core::params::key::Units;
use mudpen_core::params::BitConstants;
use mudpen_core::robust::{most_robust, Candidate, Score};
use mudpen_core::soil::Layer;
use rayon::prelude::*;

use super::job::drawn_truth;
use super::load_ensemble;
use super::robust::{robust_json_of, with_robust, RobustSettings, ROBUST_SALT};
use super::scenario::WireBase;
use super::scenario::{refuse_horizon_tops, Base, EnsembleScenario};
use super::wire::open_in_3d;
use crate::site::files::{site_files, SitePlanJson};
use crate::site::plan::{plan_wire_with, replay_wire, Obstacles, SeabedOverride, SitePlan};
use crate::site::{plan_wire, Wire};

/// The result of [`robust_plan_wire_command`].
pub struct WireRobustReport {
    /// The chosen schedule replayed under the site on the nominal seabed.
    pub plan: SitePlan,
    /// Its `plan.json`, without the `robust` object.
    pub json: SitePlanJson,
    /// Every candidate with its score, the nominal optimum first.
    pub scored: Vec<(Candidate, Score)>,
    /// The index of the chosen candidate in `scored`.
    pub best: usize,
    /// `plan.json`'s `robust` object.
    pub robust: serde_json::Value,
}

/// The ensemble's distributions on the wire's seabed: every varied layer must exist in the
/// site's seabed, and no `top_depth_m` of a layer whose top is a horizon grid.
fn uncertainty_for_wire(ens: EnsembleScenario, w: &Wire) -> Result<EnsembleScenario> {
    if !matches!(ens.base, Base::Bore { .. } | Base::Wire(_)) {
        bail!("ensemble: a bore ensemble (kind = \"bore\") is needed for its soil distributions");
    }
    let spec = crate::site::plan::wire_spec(w)?;
    let base = Base::Wire(Box::new(WireBase {
        wire: std::sync::Arc::new(w.clone()),
        schedule: None,
        robust: None,
        surveyed: None,
        constants: spec.bore().spec().constants,
        layers: spec.bore().spec().layers.clone(),
    }));
    let (constants, layers) = base.inputs();
    for (i, v) in ens.vary.iter().enumerate() {
        if v.target.value(&constants, &layers, Units::Key).is_none() {
            bail!(
                "ensemble.vary[{i}].target = \"{}\": the site's seabed ({}) has no such layer",
                v.target.short_path(),
                w.site.path.display()
            );
        }
    }
    refuse_horizon_tops(&base, &ens.vary)?;
    Ok(EnsembleScenario { base, ..ens })
}

/// A candidate generator: a margin plan or a generating seabed's plan.
enum Generator<'a> {
    Margin(f64),
    Seabed(usize, &'a (BitConstants, Vec<Layer>)),
}

/// `mudpen plan WIRE.toml --robust N --ensemble ENSEMBLE.toml --out DIR` (see the module doc).
/// Nothing is written when an input is rejected.
pub fn robust_plan_wire_command(
    wire_toml: &Path,
    ensemble_toml: &Path,
    settings: &RobustSettings,
    out: &Path,
) -> Result<WireRobustReport> {
    let w = crate::site::load_wire(wire_toml)?;
    let ens = crate::app::load_as(
        ensemble_toml,
        crate::app::InputKind::Ensemble,
        load_ensemble,
    )?;
    let ens = uncertainty_for_wire(ens, &w).with_context(|| ensemble_toml.display().to_string())?;
    let t0 = std::time::Instant::now();
    let WireRobust {
        nominal,
        scored,
        best,
        skipped,
    } = plan_robust_wire(&w, &ens, settings)?;
    let plan = replay_wire(&w, &scored[best].0.schedule).context("replaying the robust plan")?;
    let mut json = SitePlanJson::new("plan", &w, &plan);
    json.candidates = nominal.candidates;
    json.planning_time_s = t0.elapsed().as_secs_f64();
    let mut files = site_files(&json, &w, &plan)?;
    let robust = robust_json_of(&scored, best, settings, skipped);
    // site_files() has checked the plan's numbers
    files.files[0].1 = with_robust(&json, &robust)?;
    files.write(out)?;
    Ok(WireRobustReport {
        plan,
        json,
        scored,
        best,
        robust,
    })
}

/// A robust plan of a wire ([`plan_robust_wire`]).
pub(crate) struct WireRobust {
    /// The nominal optimum (`mudpen plan WIRE.toml`).
    pub(crate) nominal: SitePlan,
    /// Every candidate with its score, the nominal optimum first.
    pub(crate) scored: Vec<(Candidate, Score)>,
    /// The index of the chosen candidate.
    pub(crate) best: usize,
    /// Seabeds whose drawn inputs were invalid, skipped.
    pub(crate) skipped: u64,
}

/// The candidates of the module doc for `w`, scored over the seabeds `ens` (an ensemble whose
/// base is the wire) draws under `settings`, and the choice. Pure: no I/O.
pub(crate) fn plan_robust_wire(
    w: &Wire,
    ens: &EnsembleScenario,
    settings: &RobustSettings,
) -> Result<WireRobust> {
    if settings.samples == 0 {
        bail!("--robust 0: expected at least one seabed");
    }
    let nominal = plan_wire(w)?;
    let seed = settings.seed ^ ROBUST_SALT;
    let mut skipped = 0;
    let mut draw = |range: std::ops::Range<u64>| -> Vec<(BitConstants, Vec<Layer>)> {
        range
            .filter_map(|i| match ens.draw_inputs(seed, i) {
                (c, l, None) => Some((c, l)),
                (_, _, Some(_)) => {
                    skipped += 1;
                    None
                }
            })
            .collect()
    };
    let n = settings.samples;
    let seabeds = draw(0..n);
    let generating = draw(n..n + settings.generators);
    let o = &settings.options;
    let mut gens: Vec<Generator> = o
        .clearance_margins_m
        .iter()
        .map(|m| Generator::Margin(*m))
        .collect();
    gens.extend(
        generating
            .iter()
            .enumerate()
            .map(|(i, g)| Generator::Seabed(i, g)),
    );
    let plans: Vec<(String, SitePlan)> = gens
        .par_iter()
        .map(|g| match g {
            Generator::Margin(m) => {
                let mut wm = w.clone();
                wm.toml.constraints.clearance_m += m;
                wm.toml.exit.tolerance_m *= o.exit_tolerance_factor;
                plan_wire(&wm).map(|p| (format!("margin +{m} m"), p))
            }
            Generator::Seabed(i, (c, l)) => {
                let seabed = SeabedOverride {
                    constants: c,
                    layers: l,
                };
                plan_wire_with(w, &Obstacles::default(), Some(seabed))
                    .map(|p| (format!("seabed {i}"), p))
            }
        })
        .collect::<Result<_>>()
        .context("planning the candidates")?;
    let mut cands = vec![Candidate {
        label: "nominal".into(),
        schedule: nominal.report.schedule.clone(),
        feasible_as_planned: nominal.feasible,
    }];
    for (label, p) in plans {
        let s = p.report.schedule;
        if s.is_empty() || cands.iter().any(|c| c.schedule == s) {
            continue;
        }
        cands.push(Candidate {
            label,
            schedule: s,
            feasible_as_planned: p.feasible,
        });
    }
    // each scoring seabed's wire-frame job, validated once
    let truths: Vec<Option<_>> = seabeds
        .par_iter()
        .map(|(c, l)| drawn_truth(&nominal, c, l).ok())
        .collect();
    let scored: Vec<(Candidate, Score)> = cands
        .into_iter()
        .map(|c| {
            let outcomes: Vec<Option<bool>> = truths
                .par_iter()
                .map(|t| {
                    let t = t.as_ref()?;
                    open_in_3d(w, &nominal, t, &c.schedule)
                        .ok()
                        .map(|o| o.success)
                })
                .collect();
            (c, Score::of_outcomes(outcomes))
        })
        .collect();
    let best = most_robust(&scored);
    Ok(WireRobust {
        nominal,
        scored,
        best,
        skipped,
    })
}
