//! `mudpen sensitivity`: normalised local sensitivities of a scenario's stage outcomes, as
//! files.
//!
//! This module is the I/O side of [`mudpen_core::sensitivity`]: it loads the scenario, runs the
//! analysis (central differences in ln p with a Richardson check, see the core module for the
//! step choice and the flags), and writes
//! - `sensitivity.csv`: one row per parameter and outcome, with the columns
//!   `parameter, outcome, value, estimate_error, flag` (an undefined value or error is an empty
//!   cell; `flag` is `ok` or the flag labels joined by `;`);
//! - `sensitivity.json`: the method and its settings, the base run's summary and event
//!   sequence, every parameter with its base value and its event-sequence or run-failure note,
//!   the skipped parameters with the reason, and every entry (including D(h/2));
//! - `tornado.svg`: one panel per outcome, bars sorted by |S| (unless plots are off).
//!
//! Everything is computed and rendered before the first file is written; each file is written
//! atomically. It implements no equation of the paper.

use std::fmt;
use std::path::Path;

use anyhow::{Context, Result};
use mudpen_core::sensitivity::{sensitivities, Entry, Flag, SensitivityTable};
use serde::Serialize;

use crate::config::{load_scenario, Scenario};
use crate::figures::{tornado_chart, TornadoBar, TornadoPanel};
use crate::output::{ensure_dir, json_bytes, write_atomic};

/// Bars per tornado panel: every parameter of a one-layer scenario (20 with V1) fits.
pub const TORNADO_MAX_BARS: usize = 24;

/// Options of `mudpen sensitivity`.
#[derive(Debug, Clone, PartialEq)]
pub struct SensitivityOptions {
    /// The analysis settings (step, tolerances, flag thresholds, outcomes). Default: the core
    /// defaults, h = 10⁻⁴ in ln p at rtol 10⁻¹⁰, the six outcomes of
    /// [`mudpen_core::sensitivity::DEFAULT_OUTCOMES`].
    pub analysis: mudpen_core::sensitivity::SensitivityOptions,
    /// Write `tornado.svg`. Default true.
    pub plots: bool,
}

impl Default for SensitivityOptions {
    fn default() -> Self {
        Self {
            analysis: Default::default(),
            plots: true,
        }
    }
}

/// The result of `mudpen sensitivity`.
#[derive(Debug, Clone)]
pub struct SensitivityReport {
    /// The parsed scenario.
    pub scenario: Scenario,
    /// The analysis.
    pub table: SensitivityTable,
    /// The files written, in order.
    pub files: Vec<std::path::PathBuf>,
}

/// `mudpen sensitivity SCENARIO --out DIR`: writes `sensitivity.csv`, `sensitivity.json` and
/// `tornado.svg` under `out`.
///
/// Errors name the scenario file and the key path (a rejected scenario, or an analysis option
/// as `sensitivity.<field>`); nothing is written then. A perturbed run that fails does not stop
/// the analysis: its entries are flagged `run_failed` and the JSON names the parameter's key
/// and the error.
pub fn sensitivity_command(
    scenario: &Path,
    out: &Path,
    opts: &SensitivityOptions,
) -> Result<SensitivityReport> {
    let sc = load_scenario(scenario).with_context(|| scenario.display().to_string())?;
    let table = sensitivities(&sc.spec, &opts.analysis)
        .with_context(|| format!("sensitivities of {}", scenario.display()))?;
    let mut files = vec![
        ("sensitivity.csv", sensitivity_csv(&table)?),
        (
            "sensitivity.json",
            sensitivity_json(&table, sc.title.as_deref())?,
        ),
    ];
    if opts.plots {
        let title = match &sc.title {
            Some(t) => format!("Sensitivities S = ∂ln y/∂ln p: {t}"),
            None => "Sensitivities S = ∂ln y/∂ln p".to_owned(),
        };
        let svg = tornado_svg(&table, &title).context("drawing tornado.svg")?;
        files.push(("tornado.svg", svg.into_bytes()));
    }
    ensure_dir(out)?;
    let mut written = Vec::new();
    for (name, bytes) in files {
        let path = out.join(name);
        write_atomic(&path, &bytes)?;
        written.push(path);
    }
    Ok(SensitivityReport {
        scenario: sc,
        table,
        files: written,
    })
}

/// The `flag` cell of an entry: `ok`, or the labels joined by `;`.
pub fn flag_cell(flags: &[Flag]) -> String {
    if flags.is_empty() {
        "ok".to_owned()
    } else {
        flags
            .iter()
            .map(|f| f.label())
            .collect::<Vec<_>>()
            .join(";")
    }
}

/// Renders `sensitivity.csv`: `parameter, outcome, value, estimate_error, flag`.
pub fn sensitivity_csv(table: &SensitivityTable) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["parameter", "outcome", "value", "estimate_error", "flag"])?;
    let cell = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    for e in &table.entries {
        w.write_record([
            e.parameter.clone(),
            e.outcome.key().to_owned(),
            cell(e.value),
            cell(e.estimate_error),
            flag_cell(&e.flags),
        ])?;
    }
    w.into_inner().context("flushing sensitivity.csv")
}

#[derive(Serialize)]
struct MethodJson {
    estimate: &'static str,
    estimate_error: &'static str,
    log_step: f64,
    half_step: f64,
    rtol: f64,
    atol: f64,
    disagreement_tolerance: f64,
    negligible: f64,
    outcomes: Vec<&'static str>,
    stages_run: usize,
}

#[derive(Serialize)]
struct ParameterJson<'a> {
    key: String,
    value_si: f64,
    event_sequence_changed: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    event_change: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    failure: Option<&'a str>,
}

#[derive(Serialize)]
struct SkippedJson {
    key: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    value_si: Option<f64>,
    reason: &'static str,
}

#[derive(Serialize)]
struct EntryJson<'a> {
    parameter: &'a str,
    outcome: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    value: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    value_half_step: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    estimate_error: Option<f64>,
    flags: Vec<&'static str>,
}

#[derive(Serialize)]
struct SensitivityJson<'a> {
    #[serde(skip_serializing_if = "Option::is_none")]
    title: Option<&'a str>,
    method: MethodJson,
    base: crate::output::SummaryJson,
    base_events: String,
    parameters: Vec<ParameterJson<'a>>,
    skipped: Vec<SkippedJson>,
    entries: Vec<EntryJson<'a>>,
}

/// Renders `sensitivity.json`. Undefined numbers are left out (never `null` or NaN).
pub fn sensitivity_json(table: &SensitivityTable, title: Option<&str>) -> Result<Vec<u8>> {
    let o = &table.options;
    let doc = SensitivityJson {
        title,
        method: MethodJson {
            estimate:
                "D(h) = [ln|y(p e^h)| - ln|y(p e^-h)|] / (2h), the central difference in ln p",
            estimate_error: "4/3 |D(h) - D(h/2)| (Richardson)",
            log_step: o.log_step,
            half_step: 0.5 * o.log_step,
            rtol: o.rtol,
            atol: o.atol,
            disagreement_tolerance: o.disagreement_tolerance,
            negligible: o.negligible,
            outcomes: o.outcomes.iter().map(|o| o.key()).collect(),
            stages_run: table.stages_run,
        },
        base: (&table.base).into(),
        base_events: table.base_events.describe(),
        parameters: table
            .parameters
            .iter()
            .map(|p| ParameterJson {
                key: p.parameter.key.to_string(),
                value_si: p.parameter.value_si,
                event_sequence_changed: p.event_sequence_changed,
                event_change: p.event_change.as_deref(),
                failure: p.failure.as_deref(),
            })
            .collect(),
        skipped: table
            .skipped
            .iter()
            .map(|s| SkippedJson {
                key: s.key.to_string(),
                value_si: s.value_si.is_finite().then_some(s.value_si),
                reason: s.reason.label(),
            })
            .collect(),
        entries: table
            .entries
            .iter()
            .map(|e| EntryJson {
                parameter: &e.parameter,
                outcome: e.outcome.key(),
                value: e.value,
                value_half_step: e.value_half_step,
                estimate_error: e.estimate_error,
                flags: e.flags.iter().map(|f| f.label()).collect(),
            })
            .collect(),
    };
    json_bytes(&doc)
}

/// Draws `tornado.svg`: one panel per outcome of the analysis.
pub fn tornado_svg(table: &SensitivityTable, title: &str) -> Result<String> {
    let label = |key: &str| {
        table
            .parameter(key)
            .map(|p| p.parameter.label())
            .unwrap_or_else(|| key.to_owned())
    };
    let panels: Vec<TornadoPanel> = table
        .options
        .outcomes
        .iter()
        .map(|&o| TornadoPanel {
            title: o.key().to_owned(),
            bars: table
                .entries
                .iter()
                .filter(|e| e.outcome == o)
                .filter_map(|e: &Entry| {
                    e.value.map(|v| TornadoBar {
                        label: label(&e.parameter),
                        value: v,
                        flagged: !e.is_sound(),
                    })
                })
                .collect(),
        })
        .collect();
    Ok(tornado_chart(
        title,
        "S = ∂ln y / ∂ln p",
        &panels,
        TORNADO_MAX_BARS,
    )?)
}

impl fmt::Display for SensitivityReport {
    /// A short text report: per outcome, the three largest |S|; then the flags and skips.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = &self.table;
        let name = self.scenario.title.as_deref().unwrap_or("scenario");
        writeln!(
            f,
            "{name}: {} parameters x {} outcomes, {} stages at rtol {:e}, ln-step {:e}",
            t.parameters.len(),
            t.options.outcomes.len(),
            t.stages_run,
            t.options.rtol,
            t.options.log_step
        )?;
        for &o in &t.options.outcomes {
            let top: Vec<String> = t
                .ranked(o)
                .iter()
                .take(3)
                .map(|e| {
                    let lbl = t
                        .parameter(&e.parameter)
                        .map(|p| p.parameter.label())
                        .unwrap_or_default();
                    format!("{lbl} {:+.4}", e.value.unwrap_or(0.0))
                })
                .collect();
            let top = if top.is_empty() {
                "undefined".to_owned()
            } else {
                top.join(", ")
            };
            writeln!(f, "  {:22} {top}", o.key())?;
        }
        let flagged = t.entries.iter().filter(|e| !e.is_sound()).count();
        let max_err = t
            .entries
            .iter()
            .filter(|e| e.is_sound())
            .filter_map(|e| e.estimate_error)
            .fold(0.0, f64::max);
        writeln!(
            f,
            "  {flagged} of {} entries flagged; largest estimated error of the others {max_err:.1e}",
            t.entries.len()
        )?;
        if !t.skipped.is_empty() {
            let keys: Vec<String> = t.skipped.iter().map(|s| s.key.to_string()).collect();
            writeln!(f, "  skipped (zero or derived): {}", keys.join(", "))?;
        }
        let files: Vec<String> = self.files.iter().map(|p| p.display().to_string()).collect();
        write!(f, "wrote {}", files.join(", "))
    }
}

/// The outcome keys `mudpen sensitivity` accepts (for flag parsing in the binary).
pub fn outcome_keys() -> Vec<&'static str> {
    mudpen_core::sensitivity::OUTCOMES
        .iter()
        .map(|o| o.key())
        .collect()
}
