//! Normalised local sensitivities S = ∂ ln y / ∂ ln p of a stage's outcomes y to its
//! parameters p, by central finite differences in ln p with a Richardson check.
//!
//! This module owns the parameter inventory of a [`StageSpec`] (every soil property of every
//! layer and geology epoch, every numeric bit constant, and the stage inputs, addressed by
//! their scenario key paths), the perturbation runs, and the error and event-sequence checks.
//! It implements no equation of the paper; it differentiates the whole stage model
//! (docs/model.md §1-§7) as a black box. It does no I/O.
//!
//! # The estimate
//!
//! For a parameter p and an outcome y (a [`Summary`] quantity),
//!
//! ```text
//! D(h) = [ln|y(p·e^h)| − ln|y(p·e^−h)|] / (2h)
//! ```
//!
//! is the central difference in ln p. It is exact for a power law y ∝ p^k (so the analytic
//! elasticities below come out to round-off) and, for a smooth y, D(h) = S + c h² + O(h⁴).
//! Each entry also computes D(h/2); their difference is Richardson's error estimate
//! of the reported D(h): |D(h) − S| ≈ (4/3)|D(h) − D(h/2)|, which is `estimate_error`.
//! A parameter that is zero has no ln p and is [skipped](SkipReason::Zero); a negative one
//! (a CG offset) is scaled the same way, p·e^{±h}, which is still d ln|y| / d ln|p|.
//!
//! # The step
//!
//! The step balances truncation against the simulation's own noise. The error of the central
//! difference is about |y'''| h²/6 + ε_sim/h, with y''' the third derivative in ln-ln variables
//! and ε_sim the relative noise of one stage, and it is smallest at
//! h* = (3 ε_sim / |y'''|)^(1/3). Every run uses rtol 10⁻¹⁰ and atol 10⁻¹² (in place of the
//! scenario's tolerances). The numbers below come from
//! `cargo test --release -p mudpen-core sensitivity::tests::step_study -- --ignored
//! --nocapture`: every parameter and default outcome of four scenarios (V1, V3's geology
//! change, V5, and a layered seabed that G crosses), 540 pairs.
//! - **ε_sim**, the rms residual of a quartic through y(p·e^δ) at 41 points δ ∈ ±10⁻³:
//!   median 8·10⁻¹⁶, max 4·10⁻¹³. That is far below rtol. Between changes of the step count
//!   the adaptive integrator's result is a smooth function of the parameters (its step sizes
//!   and the located events move continuously); a change of the step count by one, seen in
//!   the V5 and layered windows, shifts y by about 10⁻¹³ relative.
//! - **|y'''|**, from 6 [D(10⁻²) − D(10⁻³)] / (10⁻⁴ − 10⁻⁶): median 0.02, 90th percentile
//!   0.5, max 430. The largest is V3's deflection against F and A, where S ≈ ±5 because the
//!   geology change at 0.05 s cuts the translation short.
//! - **h\***, for the worst noise and a curvature of 1: (3 · 4·10⁻¹³)^(1/3) ≈ 1.1·10⁻⁴; over
//!   the pairs, median 6·10⁻⁵, 90th percentile 4·10⁻³.
//! - **Error of D(h)** against D(10⁻⁵): at h = 10⁻⁴, median 10⁻¹⁰, 90th percentile 10⁻⁹,
//!   max 7·10⁻⁷ (V3, the |y'''| = 430 pair); at h = 10⁻³, median 4·10⁻⁹, 90th percentile
//!   8·10⁻⁸, max 7·10⁻⁵.
//!
//! Hence the default h = 10⁻⁴ ([`DEFAULT_LOG_STEP`]), with the Richardson partner at
//! h/2 = 5·10⁻⁵: truncation ≈ 2·10⁻⁹ |y'''|, noise ≤ 4·10⁻⁹ (8·10⁻⁹ at h/2). A step of
//! 10⁻³, which a noise of the order of rtol (10⁻¹⁰) would suggest, is two orders less
//! accurate here and crosses kinks more often.
//!
//! # Flags
//!
//! An entry is [`Flag::StepDisagreement`] when D(h) and D(h/2) differ by more than
//! [`SensitivityOptions::disagreement_tolerance`] (1 %) of max(|D(h)|,
//! [`SensitivityOptions::negligible`]). The usual cause is a kink in y(p): a perturbation that
//! switches a stick/slip mode on or off, or moves G across a layer boundary. Those are caught
//! directly too: each run records its hybrid event sequence (the kind of every event, whether
//! it came from the initial mode decision at t = 0, and the end reason), and a parameter whose
//! perturbed runs do not all reproduce the base run's sequence flags all its entries
//! [`Flag::EventSequenceChanged`]. An outcome that is missing (a stop that never happens),
//! zero or changes sign under the perturbation has no logarithm: [`Flag::UndefinedOutcome`].
//!
//! ```
//! use mudpen_core::sensitivity::{sensitivities, Outcome, SensitivityOptions};
//! use mudpen_core::stage::StageSpec;
//!
//! let opts = SensitivityOptions { outcomes: vec![Outcome::P1InitialN], ..Default::default() };
//! let table = sensitivities(&StageSpec::paper_baseline(), &opts).unwrap();
//! // P1(t = 0) = σ(H0) · A: elasticity 1 with respect to the plate area.
//! let e = table.entry("plate.area_m2", Outcome::P1InitialN).unwrap();
//! assert!((e.value.unwrap() - 1.0).abs() < 1e-9);
//! ```

use rayon::prelude::*;

use crate::error::{ParamError, StageError};
use crate::params::key::{ParamKey, Units};
use crate::params::BitKey;
#[cfg(test)]
use crate::params::NUMERIC_KEYS;
use crate::soil::PassiveCoefficient;
use crate::stage::summary::{Summary, SummaryBuilder};
use crate::stage::{simulate_stage, EndReason, EventKind, StageEvent, StageObserver, StageSpec};

/// Default step h in ln p: 10⁻⁴, from the truncation/noise balance in the module doc.
pub const DEFAULT_LOG_STEP: f64 = 1e-4;
/// Default relative tolerance of the perturbation runs: 10⁻¹⁰, which keeps the stage noise
/// below 10⁻¹² relative (module doc), far below the differences of a step of 10⁻⁴.
pub const DEFAULT_RTOL: f64 = 1e-10;
/// Default absolute tolerance of the perturbation runs: 10⁻¹² (m, m/s, rad, rad/s).
pub const DEFAULT_ATOL: f64 = 1e-12;
/// Default disagreement between D(h) and D(h/2) that flags an entry: 1 %.
pub const DEFAULT_DISAGREEMENT: f64 = 0.01;
/// Default magnitude below which a sensitivity is negligible: 10⁻⁵. The disagreement test is
/// relative to max(|S|, this), so that the noise of D(h/2) (≤ 10⁻⁸) on a near-zero
/// sensitivity is not flagged.
pub const DEFAULT_NEGLIGIBLE: f64 = 1e-5;

/// A stage outcome y: any quantity of the stage summary, by its `summary.json` key.
pub use crate::stage::summary::Quantity as Outcome;

/// The outcomes of the `mudpen sensitivity` command: the final pose and the stop times.
pub const DEFAULT_OUTCOMES: [Outcome; 6] = [
    Outcome::ThetaFinalDeg,
    Outcome::SFinalM,
    Outcome::XFinalM,
    Outcome::ZFinalM,
    Outcome::TTranslationStopS,
    Outcome::TRotationStopS,
];

/// The outcomes the `mudpen sensitivity` command offers: [`DEFAULT_OUTCOMES`], then P1 at
/// t = 0 (σ(H0)·A, whose elasticities are known: the analytic checks), max P1, max P2 and
/// max |q|.
pub const OUTCOMES: [Outcome; 10] = {
    let more = [
        Outcome::P1InitialN,
        Outcome::P1MaxN,
        Outcome::P2MaxN,
        Outcome::QMaxDegS,
    ];
    let mut all = [Outcome::P1InitialN; 10];
    let mut i = 0;
    while i < all.len() {
        all[i] = if i < DEFAULT_OUTCOMES.len() {
            DEFAULT_OUTCOMES[i]
        } else {
            more[i - DEFAULT_OUTCOMES.len()]
        };
        i += 1;
    }
    all
};

/// A soil property that can be perturbed: the one of [`crate::params::key`]. The friction angle is
/// perturbed in rad (an elasticity is the same in degrees); a Rankine K_p follows φ and is
/// skipped.
pub use crate::params::key::SoilProperty;

/// One parameter of a stage: its key, which says what it changes, and its base value.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// The parameter's key; its [`std::fmt::Display`] is the scenario key path, e.g.
    /// `bit.k3_n_m`, `plate.guiding_angle_deg`, `seabed.layers[0].soil.cohesion_pa`,
    /// `seabed.geology_change[0].layers[0].soil.kp`. A uniform `[seabed] soil` is layer 0.
    pub key: ParamKey,
    /// Base value in SI units (angles in rad).
    pub value_si: f64,
}

impl Parameter {
    /// A short label for figures: the key without its table prefix
    /// (`k3_n_m`, `layers[0].cohesion_pa`, `change[0].layers[0].kp`).
    pub fn label(&self) -> String {
        match self.key {
            ParamKey::Soil {
                epoch: 0,
                layer,
                property,
            } => format!("layers[{layer}].{}", property.key()),
            ParamKey::Soil {
                epoch,
                layer,
                property,
            } => format!("change[{}].layers[{layer}].{}", epoch - 1, property.key()),
            _ => {
                let key = self.key.to_string();
                key.rsplit('.').next().unwrap_or(&key).to_owned()
            }
        }
    }

    /// The spec with this parameter multiplied by `factor`, in SI units (a friction or
    /// guiding angle in rad; an elasticity is the same in degrees): [`ParamKey::apply_to`],
    /// which validates a bit constant with its set and a soil with its layer (the errors name
    /// the key's path); the stage and plate inputs are validated by the run.
    pub fn scaled(&self, spec: &StageSpec, factor: f64) -> Result<StageSpec, ParamError> {
        let mut s = spec.clone();
        let v = self.key.value_in(spec, Units::Si).unwrap_or(0.0);
        self.key.apply_to(&mut s, v * factor, Units::Si)?;
        Ok(s)
    }
}

/// Why a parameter was left out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkipReason {
    /// Its value is 0: ln p is undefined.
    Zero,
    /// A Rankine K_p, which follows from φ (perturb the friction angle instead).
    RankineKp,
}

impl SkipReason {
    /// Stable label for outputs.
    pub fn label(self) -> &'static str {
        match self {
            SkipReason::Zero => "zero_value",
            SkipReason::RankineKp => "rankine_kp_follows_friction_angle",
        }
    }
}

/// A parameter left out, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    /// The parameter's key.
    pub key: ParamKey,
    /// Base value in SI units (angles in rad); NaN for a Rankine K_p (no stated value).
    pub value_si: f64,
    /// Why.
    pub reason: SkipReason,
}

/// Every parameter of `spec` in a fixed order (stage inputs, soils epoch by epoch and layer by
/// layer, bit constants in [`crate::params::NUMERIC_KEYS`] order), and the ones skipped.
pub fn parameters(spec: &StageSpec) -> (Vec<Parameter>, Vec<Skipped>) {
    let mut params = Vec::new();
    let mut skipped = Vec::new();
    let mut push = |key: ParamKey| {
        let value = key.value_in(spec, Units::Si).unwrap_or(0.0);
        if value == 0.0 {
            skipped.push(Skipped {
                key,
                value_si: value,
                reason: SkipReason::Zero,
            });
        } else {
            params.push(Parameter {
                key,
                value_si: value,
            });
        }
    };
    push(ParamKey::Propulsion);
    push(ParamKey::GuidingAngle);
    push(ParamKey::PlateArea);
    push(ParamKey::InitialDepth);
    let mut rankine = Vec::new();
    for epoch in 0..=spec.seabed.changes.len() {
        for (layer, l) in spec.seabed.layers_at(epoch).iter().enumerate() {
            for property in SoilProperty::ALL {
                let key = ParamKey::Soil {
                    epoch,
                    layer,
                    property,
                };
                match (property, l.soil.kp) {
                    (SoilProperty::PassiveCoefficient, PassiveCoefficient::Rankine) => {
                        rankine.push(key)
                    }
                    _ => push(key),
                }
            }
        }
    }
    for &key in BitKey::ALL {
        push(ParamKey::Bit(key));
    }
    skipped.extend(rankine.into_iter().map(|key| Skipped {
        key,
        value_si: f64::NAN,
        reason: SkipReason::RankineKp,
    }));
    (params, skipped)
}

/// Settings of a sensitivity analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct SensitivityOptions {
    /// Step h in ln p, in (0, 0.1]. Default [`DEFAULT_LOG_STEP`] (10⁻⁴): the truncation/noise
    /// balance of the module doc. Each parameter costs four runs, at ±h and ±h/2.
    pub log_step: f64,
    /// Relative tolerance of every run (replaces the scenario's). Default 10⁻¹⁰.
    pub rtol: f64,
    /// Absolute tolerance of every run (replaces the scenario's). Default 10⁻¹².
    pub atol: f64,
    /// Relative disagreement of D(h) and D(h/2) that flags an entry, in (0, 1). Default 0.01.
    pub disagreement_tolerance: f64,
    /// Sensitivity magnitude below which the disagreement test turns absolute, ≥ 0. Default
    /// 10⁻⁵.
    pub negligible: f64,
    /// The outcomes to differentiate, at least one. Default [`DEFAULT_OUTCOMES`].
    pub outcomes: Vec<Outcome>,
}

impl Default for SensitivityOptions {
    fn default() -> Self {
        Self {
            log_step: DEFAULT_LOG_STEP,
            rtol: DEFAULT_RTOL,
            atol: DEFAULT_ATOL,
            disagreement_tolerance: DEFAULT_DISAGREEMENT,
            negligible: DEFAULT_NEGLIGIBLE,
            outcomes: DEFAULT_OUTCOMES.to_vec(),
        }
    }
}

impl SensitivityOptions {
    /// Checks the ranges; names are `sensitivity.<field>`.
    pub fn validate(&self) -> Result<(), ParamError> {
        let h = self.log_step;
        if !(h.is_finite() && h > 0.0 && h <= 0.1) {
            return Err(ParamError::new(
                "sensitivity.log_step",
                h,
                "a step in ln p in (0, 0.1]",
            ));
        }
        if !(self.rtol.is_finite() && self.rtol > 0.0 && self.rtol < 1.0) {
            return Err(ParamError::new(
                "sensitivity.rtol",
                self.rtol,
                "a relative tolerance in (0, 1)",
            ));
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return Err(ParamError::new(
                "sensitivity.atol",
                self.atol,
                "an absolute tolerance > 0",
            ));
        }
        let d = self.disagreement_tolerance;
        if !(d.is_finite() && d > 0.0 && d < 1.0) {
            return Err(ParamError::new(
                "sensitivity.disagreement_tolerance",
                d,
                "a relative disagreement in (0, 1)",
            ));
        }
        if !(self.negligible.is_finite() && self.negligible >= 0.0) {
            return Err(ParamError::new(
                "sensitivity.negligible",
                self.negligible,
                "a finite magnitude >= 0",
            ));
        }
        if self.outcomes.is_empty() {
            return Err(ParamError::new(
                "sensitivity.outcomes",
                0.0,
                "at least one outcome",
            ));
        }
        Ok(())
    }
}

/// Why an entry is not to be trusted as it stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Flag {
    /// D(h) and D(h/2) disagree by more than the tolerance.
    StepDisagreement,
    /// A perturbed run's hybrid event sequence differs from the base run's.
    EventSequenceChanged,
    /// The outcome is missing, zero, or changes sign in some run: no logarithm.
    UndefinedOutcome,
    /// A perturbed run was rejected or failed (see [`ParameterReport::failure`]).
    RunFailed,
}

impl Flag {
    /// Stable label for outputs.
    pub fn label(self) -> &'static str {
        match self {
            Flag::StepDisagreement => "step_disagreement",
            Flag::EventSequenceChanged => "event_sequence_changed",
            Flag::UndefinedOutcome => "undefined_outcome",
            Flag::RunFailed => "run_failed",
        }
    }
}

/// One sensitivity: a parameter, an outcome, the estimate and its check.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The parameter's key path.
    pub parameter: String,
    /// The outcome.
    pub outcome: Outcome,
    /// S = D(h), or `None` when undefined.
    pub value: Option<f64>,
    /// D(h/2), or `None` when undefined.
    pub value_half_step: Option<f64>,
    /// Richardson's error estimate of `value`, (4/3)|D(h) − D(h/2)|.
    pub estimate_error: Option<f64>,
    /// Flags; empty when the entry is sound.
    pub flags: Vec<Flag>,
}

impl Entry {
    /// Whether no flag is set.
    pub fn is_sound(&self) -> bool {
        self.flags.is_empty()
    }
}

/// The hybrid event sequence of one run: the event kinds in order, each marked whether it came
/// from the initial mode decision (t = 0), and the end reason.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct EventSequence {
    /// (kind, at t = 0) for every event.
    pub events: Vec<(EventKind, bool)>,
    /// How the stage ended.
    pub end_reason: Option<EndReason>,
}

impl EventSequence {
    /// A compact text form, e.g. `translation_start@0 rotation_start@0 translation_stop
    /// rotation_stop; equilibrium`.
    pub fn describe(&self) -> String {
        let mut s: Vec<String> = self
            .events
            .iter()
            .map(|(k, at0)| {
                let mut t = k.label().to_owned();
                if *at0 {
                    t.push_str("@0");
                }
                t
            })
            .collect();
        if s.is_empty() {
            s.push("no events".into());
        }
        let end = self.end_reason.map_or("?", |r| r.label());
        format!("{}; {end}", s.join(" "))
    }
}

impl StageObserver for EventSequence {
    fn on_sample(&mut self, _sample: &crate::stage::Sample) {}
    fn on_event(&mut self, e: &StageEvent) {
        self.events.push((e.kind, e.t_s == 0.0));
    }
}

/// What happened to one parameter's perturbation runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterReport {
    /// The parameter.
    pub parameter: Parameter,
    /// Whether some perturbed run's event sequence differs from the base run's.
    pub event_sequence_changed: bool,
    /// The first differing sequence, described, with its ln-step (e.g. `at −0.001: …`).
    pub event_change: Option<String>,
    /// The first run failure, with its ln-step and the error.
    pub failure: Option<String>,
}

/// The result of [`sensitivities`].
#[derive(Debug, Clone, PartialEq)]
pub struct SensitivityTable {
    /// The base run's summary (at the analysis tolerances).
    pub base: Summary,
    /// The base run's event sequence.
    pub base_events: EventSequence,
    /// One report per perturbed parameter, in [`parameters`] order.
    pub parameters: Vec<ParameterReport>,
    /// Parameters left out.
    pub skipped: Vec<Skipped>,
    /// Entries, parameter-major in [`parameters`] order, then in `options.outcomes` order.
    pub entries: Vec<Entry>,
    /// The options used.
    pub options: SensitivityOptions,
    /// Stage simulations run (1 + 4 per parameter).
    pub stages_run: usize,
}

impl SensitivityTable {
    /// The entry of a parameter key and an outcome.
    pub fn entry(&self, parameter: &str, outcome: Outcome) -> Option<&Entry> {
        self.entries
            .iter()
            .find(|e| e.parameter == parameter && e.outcome == outcome)
    }

    /// The defined entries of one outcome, by decreasing |S| (ties by key, for determinism).
    pub fn ranked(&self, outcome: Outcome) -> Vec<&Entry> {
        let mut v: Vec<&Entry> = self
            .entries
            .iter()
            .filter(|e| e.outcome == outcome && e.value.is_some())
            .collect();
        v.sort_by(|a, b| {
            let (x, y) = (a.value.unwrap_or(0.0).abs(), b.value.unwrap_or(0.0).abs());
            y.total_cmp(&x).then_with(|| a.parameter.cmp(&b.parameter))
        });
        v
    }

    /// The report of a parameter key.
    pub fn parameter(&self, key: &str) -> Option<&ParameterReport> {
        self.parameters.iter().find(|p| p.parameter.key == key)
    }
}

/// Why an analysis could not run at all.
#[derive(Debug, thiserror::Error)]
pub enum SensitivityError {
    /// An option is out of range.
    #[error(transparent)]
    Options(#[from] ParamError),
    /// The base run was rejected or failed.
    #[error("the base run failed: {0}")]
    Base(#[source] StageError),
}

/// One run: its summary and event sequence.
struct Probe {
    summary: Summary,
    events: EventSequence,
}

fn probe(spec: &StageSpec) -> Result<Probe, StageError> {
    let mut obs = (SummaryBuilder::default(), EventSequence::default());
    let outcome = simulate_stage(spec, &mut obs)?;
    let (sb, mut events) = obs;
    events.end_reason = Some(outcome.end_reason);
    Ok(Probe {
        summary: sb.finish(&outcome),
        events,
    })
}

/// The spec at the analysis tolerances, with no output grid (the summary-only fast path).
fn analysis_spec(spec: &StageSpec, opts: &SensitivityOptions) -> StageSpec {
    let mut s = spec.clone();
    s.solver.rtol = opts.rtol;
    s.solver.atol = opts.atol;
    s.solver.output_interval_s = None;
    s
}

/// The ln-steps of the four perturbation runs, in run order.
fn run_steps(h: f64) -> [f64; 4] {
    [h, -h, 0.5 * h, -0.5 * h]
}

/// Computes S = ∂ ln y / ∂ ln p for every parameter of `spec` ([`parameters`]) and every
/// outcome of `opts`, with the checks of the module doc.
///
/// Every run uses `opts.rtol`/`opts.atol` in place of the scenario's tolerances. Runs are
/// independent and deterministic, so the result does not depend on the thread count (they are
/// spread over rayon's pool). A perturbed run that is rejected (e.g. φ·e^h ≥ 90°) or fails
/// flags its parameter's entries [`Flag::RunFailed`]; only a failing base run is an error.
pub fn sensitivities(
    spec: &StageSpec,
    opts: &SensitivityOptions,
) -> Result<SensitivityTable, SensitivityError> {
    opts.validate()?;
    let base_spec = analysis_spec(spec, opts);
    let base = probe(&base_spec).map_err(SensitivityError::Base)?;
    let (params, skipped) = parameters(&base_spec);
    let h = opts.log_step;
    let per_param: Vec<(ParameterReport, Vec<Entry>)> = params
        .into_par_iter()
        .map(|p| {
            let runs: Vec<Result<Probe, StageError>> = run_steps(h)
                .iter()
                .map(|&d| {
                    p.scaled(&base_spec, d.exp())
                        .map_err(StageError::from)
                        .and_then(|s| probe(&s))
                })
                .collect();
            assess(p, &base, &runs, opts)
        })
        .collect();
    let stages_run = 1 + 4 * per_param.len();
    let mut parameters = Vec::with_capacity(per_param.len());
    let mut entries = Vec::new();
    for (report, es) in per_param {
        parameters.push(report);
        entries.extend(es);
    }
    Ok(SensitivityTable {
        base: base.summary,
        base_events: base.events,
        parameters,
        skipped,
        entries,
        options: opts.clone(),
        stages_run,
    })
}

/// The central difference of ln|y| between two runs at ln-steps ±d, or `None` when y is
/// missing, zero or changes sign.
fn log_difference(y0: f64, plus: Option<f64>, minus: Option<f64>, d: f64) -> Option<f64> {
    let (yp, ym) = (plus?, minus?);
    let same_sign = |y: f64| y != 0.0 && y.is_finite() && (y > 0.0) == (y0 > 0.0);
    if !(same_sign(y0) && same_sign(yp) && same_sign(ym)) {
        return None;
    }
    let v = (yp.abs().ln() - ym.abs().ln()) / (2.0 * d);
    v.is_finite().then_some(v)
}

fn assess(
    parameter: Parameter,
    base: &Probe,
    runs: &[Result<Probe, StageError>],
    opts: &SensitivityOptions,
) -> (ParameterReport, Vec<Entry>) {
    let steps = run_steps(opts.log_step);
    let mut failure = None;
    let mut event_change = None;
    for (d, run) in steps.iter().zip(runs) {
        match run {
            Err(e) => {
                failure.get_or_insert_with(|| format!("at ln-step {d:+e}: {e}"));
            }
            Ok(r) if r.events != base.events => {
                event_change.get_or_insert_with(|| {
                    format!(
                        "at ln-step {d:+e}: {} (base: {})",
                        r.events.describe(),
                        base.events.describe()
                    )
                });
            }
            Ok(_) => {}
        }
    }
    let value_at = |i: usize, o: Outcome| runs[i].as_ref().ok().and_then(|r| o.of(&r.summary));
    let entries = opts
        .outcomes
        .iter()
        .map(|&o| {
            let mut flags = Vec::new();
            if failure.is_some() {
                flags.push(Flag::RunFailed);
            }
            if event_change.is_some() {
                flags.push(Flag::EventSequenceChanged);
            }
            let y0 = o.of(&base.summary);
            let (value, half) = match y0 {
                Some(y0) => (
                    log_difference(y0, value_at(0, o), value_at(1, o), steps[0]),
                    log_difference(y0, value_at(2, o), value_at(3, o), steps[2]),
                ),
                None => (None, None),
            };
            let (value, half, err) = match (value, half) {
                (Some(v), Some(w)) => {
                    let diff = (v - w).abs();
                    if diff > opts.disagreement_tolerance * v.abs().max(opts.negligible) {
                        flags.push(Flag::StepDisagreement);
                    }
                    (Some(v), Some(w), Some(4.0 / 3.0 * diff))
                }
                _ => {
                    if failure.is_none() {
                        flags.push(Flag::UndefinedOutcome);
                    }
                    (None, None, None)
                }
            };
            Entry {
                parameter: parameter.key.to_string(),
                outcome: o,
                value,
                value_half_step: half,
                estimate_error: err,
                flags,
            }
        })
        .collect();
    (
        ParameterReport {
            event_sequence_changed: event_change.is_some(),
            parameter,
            event_change,
            failure,
        },
        entries,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stage::stage_summary;

    fn opts(outcomes: &[Outcome]) -> SensitivityOptions {
        SensitivityOptions {
            outcomes: outcomes.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn inventory_of_the_baseline() {
        let (params, skipped) = parameters(&StageSpec::paper_baseline());
        let keys: Vec<String> = params.iter().map(|p| p.key.to_string()).collect();
        assert_eq!(
            &keys[..8],
            [
                "stage.propulsion_n",
                "plate.guiding_angle_deg",
                "plate.area_m2",
                "stage.initial_depth_m",
                "seabed.layers[0].soil.cohesion_pa",
                "seabed.layers[0].soil.friction_angle_deg",
                "seabed.layers[0].soil.unit_weight_n_m3",
                "seabed.layers[0].soil.kp",
            ]
        );
        // V1's nonzero constants: m, I_y, L, h, μ, k3, c2, n5, k_MS, k_Mθ, nM, q_ε.
        assert_eq!(params.len(), 8 + 12, "{keys:?}");
        assert!(skipped
            .iter()
            .all(|s| s.reason == SkipReason::Zero && matches!(s.key, ParamKey::Bit(_))));
        assert_eq!(skipped.len(), NUMERIC_KEYS.len() - 12);
        assert!(skipped.iter().any(|s| s.key == "bit.k1_n_m3"));
        assert_eq!(params[4].label(), "layers[0].cohesion_pa");
        assert_eq!(params[0].label(), "propulsion_n");
    }

    #[test]
    fn scaling_changes_only_its_parameter() {
        let spec = StageSpec::paper_baseline();
        let (params, _) = parameters(&spec);
        // halving keeps every parameter of the baseline in range (scaling validates a bit
        // constant with its set and a soil with its layer), and doubling is then exact
        for p in &params {
            let s = p.scaled(&spec, 0.5).unwrap();
            assert_ne!(s, spec, "{}", p.key);
            let back = p.scaled(&s, 2.0).unwrap();
            assert_eq!(back, spec, "{}", p.key);
        }
    }

    #[test]
    fn p1_initial_has_the_elasticities_of_sigma_times_area() {
        // P1(0) = σ(H0)·A with σ = γ H0 K_p + 2 C √K_p = 19000 + 30000 Pa (paper-a, K_p = 1).
        let t = sensitivities(&StageSpec::paper_baseline(), &opts(&[Outcome::P1InitialN])).unwrap();
        let s = |k: &str| t.entry(k, Outcome::P1InitialN).unwrap().value.unwrap();
        let sigma = 49_000.0;
        let cases = [
            ("plate.area_m2", 1.0),
            ("seabed.layers[0].soil.cohesion_pa", 30_000.0 / sigma),
            ("seabed.layers[0].soil.unit_weight_n_m3", 19_000.0 / sigma),
            ("stage.initial_depth_m", 19_000.0 / sigma),
            // ∂ln σ/∂ln K_p = (γ H0 K_p + C √K_p)/σ
            ("seabed.layers[0].soil.kp", 34_000.0 / sigma),
            ("stage.propulsion_n", 0.0),
            ("bit.k3_n_m", 0.0),
        ];
        for (k, want) in cases {
            let got = s(k);
            // A power law is exact in ln-ln; σ is linear in C, γ, H0, so O(h²) only.
            assert!((got - want).abs() < 1e-6, "{k}: {got} vs {want}");
            assert!(t.entry(k, Outcome::P1InitialN).unwrap().is_sound(), "{k}");
        }
        assert!((s("plate.area_m2") - 1.0).abs() < 1e-9);
    }

    #[test]
    fn results_are_deterministic() {
        let spec = StageSpec::paper_baseline();
        let o = opts(&[Outcome::ThetaFinalDeg]);
        let a = sensitivities(&spec, &o).unwrap();
        let b = sensitivities(&spec, &o).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn options_are_validated() {
        let spec = StageSpec::paper_baseline();
        for (o, key) in [
            (
                SensitivityOptions {
                    log_step: 0.0,
                    ..Default::default()
                },
                "sensitivity.log_step",
            ),
            (
                SensitivityOptions {
                    outcomes: vec![],
                    ..Default::default()
                },
                "sensitivity.outcomes",
            ),
            (
                SensitivityOptions {
                    disagreement_tolerance: f64::NAN,
                    ..Default::default()
                },
                "sensitivity.disagreement_tolerance",
            ),
        ] {
            match sensitivities(&spec, &o) {
                Err(SensitivityError::Options(e)) => assert_eq!(e.name, key),
                other => panic!("{key}: {other:?}"),
            }
        }
        let mut bad = spec.clone();
        bad.constants.mass_kg = -1.0;
        assert!(matches!(
            sensitivities(&bad, &SensitivityOptions::default()),
            Err(SensitivityError::Base(StageError::Param(ParamError { ref name, .. }))) if name == "bit.mass_kg"
        ));
    }

    #[test]
    fn out_of_range_perturbation_is_flagged_not_fatal() {
        // n5 at the top of its range [0, 4]: n5·e^h is rejected by the run's validation.
        let mut spec = StageSpec::paper_baseline();
        spec.constants.n5 = 4.0;
        let t = sensitivities(&spec, &opts(&[Outcome::ThetaFinalDeg])).unwrap();
        let e = t.entry("bit.n5", Outcome::ThetaFinalDeg).unwrap();
        assert!(e.flags.contains(&Flag::RunFailed), "{e:?}");
        let f = t.parameter("bit.n5").unwrap().failure.as_deref().unwrap();
        assert!(f.contains("bit.n5"), "{f}");
        assert!(t
            .entry("bit.k3_n_m", Outcome::ThetaFinalDeg)
            .unwrap()
            .is_sound());
    }

    /// Residual rms of a least-squares quartic through (u, y), relative to |mean y|.
    fn quartic_residual(u: &[f64], y: &[f64]) -> f64 {
        let n = u.len();
        let ym = y.iter().sum::<f64>() / n as f64;
        let a = nalgebra::DMatrix::from_fn(n, 5, |i, j| u[i].powi(j as i32));
        let b = nalgebra::DVector::from_iterator(n, y.iter().map(|v| v - ym));
        let svd = a.clone().svd(true, true);
        let c = svd.solve(&b, 1e-14).expect("least squares");
        let r = &b - &a * c;
        (r.norm_squared() / (n - 5) as f64).sqrt() / ym.abs()
    }

    /// The step study of the module doc. For every parameter and default outcome of four
    /// scenarios (the V1 baseline, V3's geology change, V5, and a layered seabed that G
    /// crosses):
    /// - ε_sim: the residual rms of a quartic through y(p·e^δ) at 41 points δ in ±10⁻³,
    ///   relative to y: the stage's noise as a function of the parameter, including the jumps
    ///   where the integrator's step count changes (the number of distinct step counts in the
    ///   window is printed as `nsteps`);
    /// - |y'''|: 6 (D(10⁻²) − D(10⁻³)) / (10⁻⁴ − 10⁻⁶), the ln-ln third derivative;
    /// - h* = (3 ε_sim / |y'''|)^(1/3), and the errors of D at h = 10⁻³ and 10⁻⁴ against D(10⁻⁵).
    ///
    /// Run with `cargo test --release -p mudpen-core sensitivity::tests::step_study --
    /// --ignored --nocapture`.
    #[test]
    #[ignore]
    fn step_study() {
        use crate::params::{PipeLaw, TorqueMode};
        use crate::soil::{Layer, Seabed, Soil};
        let base = StageSpec::paper_baseline();
        let mut v3 = base.clone();
        v3.seabed = Seabed::uniform(Soil::preset("paper-a").unwrap())
            .with_change(0.05, Soil::preset("middle").unwrap());
        let mut v5 = base.clone();
        v5.constants.k1_n_m3 = 2e5;
        v5.constants.k2_n_m2 = 1e4;
        v5.constants.n4 = 0.6;
        v5.constants.pipe_law = PipeLaw::Lateral;
        v5.constants.torque_mode = TorqueMode::Reaction;
        v5.propulsion_n = 3500.0;
        v5.seabed = Seabed::uniform(
            Soil::new(
                15e3,
                19e3,
                19f64.to_radians(),
                PassiveCoefficient::Rankine,
                "s",
            )
            .unwrap(),
        );
        let mut layered = base.clone();
        layered.seabed.layers = vec![
            Layer {
                top_depth_m: 0.0,
                soil: Soil::preset("soft").unwrap(),
            },
            Layer {
                top_depth_m: 1.04,
                soil: Soil::preset("paper-a").unwrap(),
            },
        ];
        let mut all = Vec::new();
        for (name, spec) in [("V1", base), ("V3", v3), ("V5", v5), ("layered", layered)] {
            let spec = analysis_spec(&spec, &SensitivityOptions::default());
            let (params, _) = parameters(&spec);
            println!("== {name}");
            for p in &params {
                let run = |d: f64| stage_summary(&p.scaled(&spec, d.exp()).unwrap()).unwrap();
                let us: Vec<f64> = (-20..=20).map(|k| k as f64 / 20.0).collect();
                let near: Vec<Summary> = us.iter().map(|u| run(u * 1e-3)).collect();
                let mut counts: Vec<usize> = near.iter().map(|s| s.solver.steps).collect();
                counts.sort_unstable();
                counts.dedup();
                let far: Vec<(f64, Summary, Summary)> = [1e-2, 1e-3, 1e-4, 1e-5]
                    .iter()
                    .map(|&h| (h, run(h), run(-h)))
                    .collect();
                for o in DEFAULT_OUTCOMES {
                    let ys: Vec<f64> = near.iter().filter_map(|s| o.of(s)).collect();
                    if ys.len() != near.len() || ys.contains(&0.0) {
                        continue;
                    }
                    let eps = quartic_residual(&us, &ys);
                    let d: Vec<f64> = far
                        .iter()
                        .map(|(h, a, b)| {
                            (o.of(a).unwrap().abs().ln() - o.of(b).unwrap().abs().ln()) / (2.0 * h)
                        })
                        .collect();
                    let y3 = (6.0 * (d[0] - d[1]) / (1e-4 - 1e-6)).abs();
                    let hopt = (3.0 * eps / y3.max(1e-30)).cbrt();
                    let (e3, e4) = ((d[1] - d[3]).abs(), (d[2] - d[3]).abs());
                    println!(
                        "  {:42} {:22} S={:+.6} eps={eps:.1e} y3={y3:.1e} h*={hopt:.1e} \
                         err(1e-3)={e3:.1e} err(1e-4)={e4:.1e} nsteps={}",
                        p.key,
                        o.key(),
                        d[2],
                        counts.len()
                    );
                    all.push([eps, y3, hopt, e3, e4]);
                }
            }
        }
        for (i, name) in ["eps_sim", "|y'''|", "h*", "err D(1e-3)", "err D(1e-4)"]
            .iter()
            .enumerate()
        {
            let mut v: Vec<f64> = all.iter().map(|t| t[i]).filter(|v| v.is_finite()).collect();
            v.sort_by(f64::total_cmp);
            let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
            println!(
                "{name:12} min {:.1e}  p10 {:.1e}  median {:.1e}  p90 {:.1e}  max {:.1e}",
                q(0.0),
                q(0.1),
                q(0.5),
                q(0.9),
                q(1.0)
            );
        }
    }
}
