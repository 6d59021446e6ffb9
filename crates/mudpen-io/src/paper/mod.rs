//! `mudpen paper`: the reproduction of the paper's Section IV, studies A-F (docs/model.md §10).
//!
//! This module owns the *reproduction package*: it runs every case of
//! [`studies::paper_cases`](crate::studies::paper_cases) on one constant set, and writes, under
//! the output directory,
//! - `reproduction.json`: the constant set and one paper-vs-model record per case × reported
//!   quantity (docs/model.md §9);
//! - `<study>/<case dir>/{trajectory.csv, events.csv, summary.json}` for every case, with the
//!   case label mapped to a directory name by [`case_dir_name`];
//! - `figures/fig05_*.svg` .. `figures/fig17_*.svg`: the paper's Figs. 5-17, each overlaying the
//!   cases of its study ([`FIGURE_FILES`]);
//! - with a posterior sample, `figures/bands_<study>.svg`: every record of the study with its
//!   two 90 % bands, the *model band* (the model value's spread over the posterior sample) and
//!   the *predictive band* (where a published number should fall: the model value plus the
//!   error model's σ and rounding), and the published number ([`BAND_FIGURE_FILES`]);
//! - with a posterior sample, `figures/ppc_<study>.svg` for A, C, D and E (B and F print no
//!   number): the posterior predictive check, every published number's standardised residual
//!   against the ±1.645 band ([`PPC_FIGURE_FILES`]);
//! - `constants.toml`: the constant set, in the format `--constants` reads back;
//! - `report.html`: one self-contained page that opens with its verdict (the worst error per
//!   study, the published numbers inside each band, the paper's trends checked against the
//!   model), then every record, the figures inline, the files and, last, the constants; its
//!   skeleton is the template `crates/mudpen-io/src/paper/report.html`, its sections are rendered in `report`.
//!
//! Everything is rendered in memory and checked (finite numbers, unique directory names) before
//! the first file is written; each file is then written atomically
//! ([`output::write_atomic`](crate::output::write_atomic)), `report.html` last.
//!
//! Which numbers are fitting targets is a property of the study, not of this run
//! ([`StudyRole`]): A, C, D and E carry the published numbers that calibration fits; B reports
//! figures only; F's numbers are withheld by the paper, so the model's F values are predictions.
//!
//! The figures are drawn in [`paper::figures`](crate::paper::figures), from
//! [`figures::line_chart`](crate::figures::line_chart),
//! [`figures::path_with_poses`](crate::figures::path_with_poses) and
//! [`figures::band_chart`](crate::figures::band_chart). Figures with two quantities
//! (Figs. 10, 15, 16, 17) stack two charts as panels of one SVG document. Time histories are
//! thinned to at most [`MAX_FIGURE_POINTS`] points per curve, always keeping the first, the
//! last and every event sample, so that the inlined report stays small.

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use mudpen_core::params::NUMERIC_KEYS;
use serde::Serialize;

use crate::output::{ensure_dir, write_atomic, StageFiles};
use crate::posterior::{BandSource, RecordBand};
use crate::progress::Progress;
use crate::studies::{
    paper_cases, records, run_cases, CaseRun, PaperConstants, Record, ReferenceData, STUDIES,
};

pub(crate) mod report;

pub mod figures;

use figures::{band_figures, figures, ppc_figures};
pub use figures::{BAND_FIGURE_FILES, PPC_FIGURE_FILES};
use report::ReportPage;

/// The shipped constant set (`data/calibrated.toml`), built in so that `mudpen paper` works
/// from any directory.
pub const CALIBRATED_TOML: &str = include_str!("../../../../data/calibrated.toml");

/// Where [`CALIBRATED_TOML`] comes from, as the report names it.
pub const CALIBRATED_SOURCE: &str = "data/calibrated.toml (built into mudpen)";

/// The figure files written under `figures/`, in the paper's order (Figs. 5-17).
pub const FIGURE_FILES: [&str; 13] = [
    "fig05_guiding_motion.svg",
    "fig06_geology_change_soil_resistance.svg",
    "fig07_geology_change_angular_velocity.svg",
    "fig08_guiding_angle_deflection.svg",
    "fig09_propulsion_path.svg",
    "fig10_propulsion_speed.svg",
    "fig11_propulsion_deflection.svg",
    "fig12_propulsion_angular_velocity.svg",
    "fig13_geology_path.svg",
    "fig14_geology_deflection.svg",
    "fig15_area_soil_resistance.svg",
    "fig16_area_position.svg",
    "fig17_area_rotation.svg",
];

/// Largest number of points drawn per curve (see the module doc). 800 points over a 1.4 s stage
/// is one point per 1.75 ms, finer than the 800 px figure can show.
pub const MAX_FIGURE_POINTS: usize = 800;

/// Relative error beyond which a number is called a miss in the report: 10 %.
pub const MISS_THRESHOLD: f64 = 0.10;

/// Options of `mudpen paper`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct PaperOptions {
    /// The constants file ([`PaperConstants::from_toml_str`] format). `None` uses the shipped
    /// `data/calibrated.toml` ([`CALIBRATED_TOML`]).
    pub constants: Option<PathBuf>,
    /// Show a progress bar on stderr, one tick per case. It stays hidden when stderr is not a
    /// terminal.
    pub progress: bool,
}

/// What a study's numbers are used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StudyRole {
    /// A, C, D, E: the published numbers are the calibration's fitting targets.
    Fitted,
    /// B: the paper shows figures only.
    FiguresOnly,
    /// F: the paper's numbers are withheld; the model's values are predictions.
    Predicted,
}

impl StudyRole {
    /// The role of a study letter (`"A"`..`"F"`).
    pub fn of(study: &str) -> Self {
        match study {
            "B" => Self::FiguresOnly,
            "F" => Self::Predicted,
            _ => Self::Fitted,
        }
    }

    /// How the report describes the role.
    pub fn label(self) -> &'static str {
        match self {
            Self::Fitted => "fitting target",
            Self::FiguresOnly => "figures only",
            Self::Predicted => "predicted (paper values withheld)",
        }
    }
}

/// The largest relative error of one study.
#[derive(Debug, Clone, PartialEq)]
pub struct WorstError {
    /// Case label.
    pub case: String,
    /// Summary key.
    pub quantity: String,
    /// The model's value.
    pub model: f64,
    /// The paper's value.
    pub paper: f64,
    /// (model − paper) / paper.
    pub rel_error: f64,
}

/// The worst relative error of a study, or `None` where the paper gives no number (B, F).
#[derive(Debug, Clone, PartialEq)]
pub struct StudyWorst {
    /// Study letter.
    pub study: &'static str,
    /// What the study's numbers are used for.
    pub role: StudyRole,
    /// The record with the largest |relative error|, if any has a paper value.
    pub worst: Option<WorstError>,
}

/// One value of a trend.
#[derive(Debug, Clone, PartialEq)]
pub struct TrendPoint {
    /// Case label.
    pub case: String,
    /// The model's final deflection, degrees.
    pub model_deg: f64,
    /// The paper's final deflection, degrees, where it gives one.
    pub paper_deg: Option<f64>,
}

/// A trend the paper states, checked on the model's final deflections.
#[derive(Debug, Clone, PartialEq)]
pub struct Trend {
    /// Study letter.
    pub study: &'static str,
    /// The paper's statement, e.g. "deflection grows with propulsion".
    pub statement: &'static str,
    /// The cases in the order of the varied input (as the study lists them).
    pub points: Vec<TrendPoint>,
    /// Whether the deflection must rise (`true`) or fall along `points`.
    pub rising: bool,
    /// Whether the model's deflections are strictly monotone in that sense.
    pub holds: bool,
}

/// Where one case's files went.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CaseDir {
    /// Study letter.
    pub study: String,
    /// The exact case label of docs/model.md §10.
    pub case: String,
    /// The directory relative to the output directory, e.g. `C/alpha=pi_4`.
    pub dir: PathBuf,
}

/// The result of [`paper_command`].
#[derive(Debug, Clone, PartialEq)]
pub struct PaperReport {
    /// Every case × reported quantity, as written to `reproduction.json`.
    pub records: Vec<Record>,
    /// The model and predictive bands of each record (same order), when a posterior sample
    /// was used.
    pub bands: Option<Vec<RecordBand>>,
    /// Per study A-F, the published numbers inside each band (empty without bands).
    pub band_counts: Vec<BandCount>,
    /// Wall time of the whole command, s.
    pub elapsed_s: f64,
    /// The output directory.
    pub out: PathBuf,
    /// The worst relative error per study, in study order A-F.
    pub worst: Vec<StudyWorst>,
    /// The paper's deflection trends (C, D, E, F), checked on the model.
    pub trends: Vec<Trend>,
    /// The case → directory mapping ([`case_dir_name`]).
    pub case_dirs: Vec<CaseDir>,
    /// Every file written, relative to `out`, in write order.
    pub files: Vec<PathBuf>,
}

impl fmt::Display for PaperReport {
    /// A short plain-text summary for the terminal.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "Section IV reproduced: {} cases, {} records, {} files in {} ({:.1} s)",
            self.case_dirs.len(),
            self.records.len(),
            self.files.len(),
            self.out.display(),
            self.elapsed_s
        )?;
        for w in &self.worst {
            match &w.worst {
                Some(e) => writeln!(
                    f,
                    "  {}: worst error {:+.1} % ({} {})",
                    w.study,
                    e.rel_error * 100.0,
                    e.case,
                    e.quantity
                )?,
                None => writeln!(f, "  {}: {}", w.study, w.role.label())?,
            }
        }
        for c in self.band_counts.iter().filter(|c| c.published > 0) {
            writeln!(
                f,
                "  {}: published numbers inside the model band {}/{}, inside the predictive band {}/{}",
                c.study, c.inside_model, c.published, c.inside_predictive, c.published
            )?;
        }
        for t in &self.trends {
            writeln!(
                f,
                "  trend {}: {}: {}",
                t.study,
                t.statement,
                if t.holds { "holds" } else { "FAILS" }
            )?;
        }
        write!(f, "  report: {}", self.out.join("report.html").display())
    }
}

/// Maps a case label to a directory name, deterministically: ASCII letters, digits and
/// `= - . _ +` are kept, every other character (`/` above all) becomes `_`.
///
/// ```
/// use mudpen_io::paper::case_dir_name;
/// assert_eq!(case_dir_name("alpha=pi/4"), "alpha=pi_4");
/// assert_eq!(case_dir_name("F=2500N"), "F=2500N");
/// assert_eq!(case_dir_name("area=0.00625"), "area=0.00625");
/// ```
pub fn case_dir_name(label: &str) -> String {
    let name: String = label
        .chars()
        .map(|c| match c {
            'a'..='z' | 'A'..='Z' | '0'..='9' | '=' | '-' | '.' | '_' | '+' => c,
            _ => '_',
        })
        .collect();
    if name.is_empty() || name.chars().all(|c| c == '.') {
        // "", "." and ".." are not usable directory names.
        format!("_{name}")
    } else {
        name
    }
}

/// `mudpen paper --out DIR [--constants FILE]`: runs every study of Section IV (docs/model.md §10,
/// A-F) and writes the reproduction package described in the [module doc](self) under `out`.
///
/// Errors: an unreadable or invalid constants file (naming the file and the key path), a
/// failed stage (naming the study and case), a non-finite result, or an I/O failure. Nothing is
/// written unless every case ran and every file rendered.
pub fn paper_command(out: &Path, opts: &PaperOptions) -> Result<PaperReport> {
    paper_command_with_bands(out, opts, &BandSource::Auto)
}

/// [`paper_command`] with the bands of `bands` (see
/// [`posterior::paper_bands`](crate::posterior::paper_bands)): every record of
/// `reproduction.json` then carries the model band `band: {p05, p50, p95}` and the predictive
/// band `predictive: {p05, p50, p95}` with its sd `predictive_sd`, `standardised_residual`
/// (null where the paper gives no number), and, where the paper gives a number,
/// `inside_model` and `inside_predictive`; the report and the band figures show both bands,
/// the residual figures the residuals.
pub fn paper_command_with_bands(
    out: &Path,
    opts: &PaperOptions,
    bands: &BandSource,
) -> Result<PaperReport> {
    let start = Instant::now();
    let (pc, source) = load_constants(opts)?;
    let cases = paper_cases(&pc).context("building the Section IV cases")?;
    let labels: Vec<String> = cases
        .iter()
        .map(|c| format!("{}/{}", c.study, c.label))
        .collect();

    let bar = Progress::new(opts.progress, "mudpen paper", "cases", cases.len() as u64);
    let runs = run_all(cases, &labels, &bar)?;
    bar.finish();

    let reference = ReferenceData::published();
    let pairs: Vec<_> = runs.iter().map(|r| (&r.case, &r.run.summary)).collect();
    let recs = records(&pairs, &reference);
    check_records(&recs)?;
    let bands = crate::posterior::paper_bands(&pc, bands, opts.constants.is_none(), &recs)
        .context("computing the model and predictive bands")?;

    let constants = constants_json(&pc)?;
    let reproduction = reproduction_bytes(&constants, &recs, bands.as_deref())?;

    let (mut files, case_dirs) = case_files(&runs)?;

    let mut figures = figures(&runs).context("drawing the figures")?;
    if let Some(b) = bands.as_deref() {
        figures.extend(band_figures(&recs, b).context("drawing the band figures")?);
        figures.extend(ppc_figures(&recs, b).context("drawing the residual figures")?);
    }
    for fig in &figures {
        files.push((
            PathBuf::from("figures").join(fig.file),
            fig.svg.clone().into_bytes(),
        ));
    }
    files.push(("reproduction.json".into(), reproduction));
    files.push(("constants.toml".into(), pc.to_toml().into_bytes()));

    let worst = worst_errors(&recs);
    let trends = trends(&recs);
    let band_counts = bands.as_deref().map_or_else(Vec::new, band_counts);
    let page = ReportPage {
        constants: &constants,
        pc: &pc,
        source: &source,
        records: &recs,
        bands: bands.as_deref(),
        worst: &worst,
        band_counts: &band_counts,
        trends: &trends,
        case_dirs: &case_dirs,
        figures: &figures,
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    files.push(("report.html".into(), page.render().into_bytes()));

    write_files(out, &files)?;

    Ok(PaperReport {
        records: recs,
        bands,
        band_counts,
        elapsed_s: start.elapsed().as_secs_f64(),
        out: out.to_path_buf(),
        worst,
        trends,
        case_dirs,
        files: files.into_iter().map(|(p, _)| p).collect(),
    })
}

/// An output file: its path under the output directory, and its bytes.
type OutFile = (PathBuf, Vec<u8>);

/// Each case's stage files, under `<study>/<case>/`, and the directory of each case.
fn case_files(runs: &[CaseRun]) -> Result<(Vec<OutFile>, Vec<CaseDir>)> {
    let mut files: Vec<OutFile> = Vec::new();
    let mut case_dirs: Vec<CaseDir> = Vec::new();
    for r in runs {
        let dir = PathBuf::from(r.case.study).join(case_dir_name(&r.case.label));
        if let Some(other) = case_dirs.iter().find(|d| d.dir == dir) {
            bail!(
                "cases {}/{} and {}/{} map to the same directory {}",
                other.study,
                other.case,
                r.case.study,
                r.case.label,
                dir.display()
            );
        }
        let rendered = StageFiles::render(&r.run)
            .with_context(|| format!("rendering the files of {}/{}", r.case.study, r.case.label))?;
        for (name, bytes) in rendered.files {
            files.push((dir.join(name), bytes));
        }
        case_dirs.push(CaseDir {
            study: r.case.study.to_string(),
            case: r.case.label.clone(),
            dir,
        });
    }

    Ok((files, case_dirs))
}

/// Writes every file under `out` (a directory, made if absent), each atomically.
fn write_files(out: &Path, files: &[OutFile]) -> Result<()> {
    if out.exists() && !out.is_dir() {
        bail!(
            "output path {} exists and is not a directory",
            out.display()
        );
    }
    ensure_dir(out)?;
    for (rel, bytes) in files {
        let path = out.join(rel);
        if let Some(parent) = path.parent() {
            ensure_dir(parent)?;
        }
        write_atomic(&path, bytes)?;
    }

    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Constants, running, records
// ---------------------------------------------------------------------------------------------

fn load_constants(opts: &PaperOptions) -> Result<(PaperConstants, String)> {
    match &opts.constants {
        None => {
            let pc = PaperConstants::from_toml_str(CALIBRATED_TOML)
                .with_context(|| format!("constants file {CALIBRATED_SOURCE}"))?;
            Ok((pc, CALIBRATED_SOURCE.to_string()))
        }
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading constants file {}", path.display()))?;
            let pc = PaperConstants::from_toml_str(&text)
                .with_context(|| format!("constants file {}", path.display()))?;
            Ok((pc, path.display().to_string()))
        }
    }
}

/// Runs the cases in parallel, one [`run_cases`] call per case so that the progress message
/// can name the case that finished; results keep the case order.
fn run_all(
    cases: Vec<crate::studies::Case>,
    labels: &[String],
    bar: &Progress,
) -> Result<Vec<CaseRun>> {
    use rayon::prelude::*;
    cases
        .into_par_iter()
        .zip(labels.par_iter())
        .map(|(case, label)| {
            let tick = || {
                bar.set_message(label.clone());
                bar.inc(1);
            };
            let mut done =
                run_cases(vec![case], &tick).with_context(|| format!("simulating {label}"))?;
            done.pop()
                .with_context(|| format!("simulating {label}: no result"))
        })
        .collect()
}

/// Every record must carry a finite model value (the six keys of docs/model.md §9).
fn check_records(recs: &[Record]) -> Result<()> {
    for r in recs {
        let what = || format!("{}/{} {}", r.study, r.case, r.quantity);
        match r.model {
            Some(v) if v.is_finite() => {}
            Some(v) => bail!("{} = {v}: non-finite model value", what()),
            None => bail!("{}: the model gives no value", what()),
        }
        if let Some(p) = r.paper {
            if !p.is_finite() {
                bail!("{} = {p}: non-finite paper value", what());
            }
        }
    }
    Ok(())
}

/// The `constants` object of `reproduction.json`: every `[bit]` key with its value (closure
/// options as strings), `initial_depth_m`, and `group_abc` as `{key: value}` or null.
///
/// It is read back from [`PaperConstants::to_toml`], so that it lists exactly the keys of the
/// constants-file format, including options added later.
fn constants_json(pc: &PaperConstants) -> Result<serde_json::Map<String, serde_json::Value>> {
    use serde_json::Value as J;
    let table: toml::Table = toml::from_str(&pc.to_toml())
        .context("the constant set does not render as TOML (a non-finite constant?)")?;
    let to_json = |path: &str, v: &toml::Value| -> Result<J> {
        let num = |x: f64| -> Result<J> {
            serde_json::Number::from_f64(x)
                .map(J::Number)
                .with_context(|| format!("constants: {path} = {x} is not finite"))
        };
        match v {
            toml::Value::Float(x) => num(*x),
            toml::Value::Integer(i) => num(*i as f64),
            toml::Value::String(s) => Ok(J::String(s.clone())),
            toml::Value::Boolean(b) => Ok(J::Bool(*b)),
            other => bail!("constants: {path} has an unexpected value {other}"),
        }
    };
    let mut m = serde_json::Map::new();
    if let Some(bit) = table.get("bit").and_then(toml::Value::as_table) {
        for (k, v) in bit {
            m.insert(k.clone(), to_json(&format!("bit.{k}"), v)?);
        }
    }
    for k in NUMERIC_KEYS {
        if !m.contains_key(k) {
            bail!("constants: bit.{k} is missing from the rendered set");
        }
    }
    let h0 = table
        .get("initial_depth_m")
        .context("constants: initial_depth_m is missing")?;
    m.insert("initial_depth_m".into(), to_json("initial_depth_m", h0)?);
    let group = match &pc.group_abc {
        Some((k, v)) => {
            let mut g = serde_json::Map::new();
            g.insert(
                k.clone(),
                to_json(&format!("group_abc.{k}"), &toml::Value::Float(*v))?,
            );
            J::Object(g)
        }
        None => J::Null,
    };
    m.insert("group_abc".into(), group);
    Ok(m)
}

/// `reproduction.json` as pretty JSON with a final newline (the format of
/// [`output::json_bytes`](crate::output::json_bytes)).
///
/// Not written through `json_bytes` itself: it rejects every null but a fixed list of optional
/// keys, and `group_abc` may be null here. Finiteness is checked before, in [`check_records`]
/// and [`constants_json`], so no NaN can reach the file.
fn reproduction_bytes(
    constants: &serde_json::Map<String, serde_json::Value>,
    recs: &[Record],
    bands: Option<&[RecordBand]>,
) -> Result<Vec<u8>> {
    /// One record of `reproduction.json` with its bands.
    #[derive(Serialize)]
    struct Banded<'a> {
        #[serde(flatten)]
        record: &'a Record,
        /// The model band: the model value's 90 % band over the posterior sample.
        #[serde(skip_serializing_if = "Option::is_none")]
        band: Option<&'a crate::posterior::Band>,
        /// The predictive band: the 90 % band of a published number (the model value plus
        /// the error model's σ and, for a published number, its rounding).
        #[serde(skip_serializing_if = "Option::is_none")]
        predictive: Option<&'a crate::posterior::Band>,
        /// The sd of the predictive distribution.
        #[serde(skip_serializing_if = "Option::is_none")]
        predictive_sd: Option<f64>,
        /// (paper − predictive.p50) / predictive_sd; null where the paper gives no number.
        #[serde(skip_serializing_if = "Option::is_none")]
        standardised_residual: Option<Option<f64>>,
        /// Whether the paper's number lies in the model band (only where the paper gives one).
        #[serde(skip_serializing_if = "Option::is_none")]
        inside_model: Option<bool>,
        /// Whether the paper's number lies in the predictive band (only where the paper gives
        /// one).
        #[serde(skip_serializing_if = "Option::is_none")]
        inside_predictive: Option<bool>,
    }
    #[derive(Serialize)]
    struct Reproduction<'a> {
        constants: &'a serde_json::Map<String, serde_json::Value>,
        records: Vec<Banded<'a>>,
    }
    let records = recs
        .iter()
        .enumerate()
        .map(|(i, record)| {
            let b = bands.and_then(|b| b.get(i));
            let inside = |band: &crate::posterior::Band| record.paper.map(|p| band.contains(p));
            Banded {
                record,
                band: b.map(|b| &b.band),
                predictive: b.map(|b| &b.predictive),
                predictive_sd: b.map(|b| b.predictive_sd),
                standardised_residual: b.map(RecordBand::standardised_residual),
                inside_model: b.and_then(|b| inside(&b.band)),
                inside_predictive: b.and_then(|b| inside(&b.predictive)),
            }
        })
        .collect();
    let mut bytes = serde_json::to_vec_pretty(&Reproduction { constants, records })?;
    bytes.push(b'\n');
    Ok(bytes)
}

/// The published numbers of one study inside each of its records' bands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BandCount {
    /// Study letter.
    pub study: &'static str,
    /// Records of the study with a published number.
    pub published: usize,
    /// Published numbers inside their model band.
    pub inside_model: usize,
    /// Published numbers inside their predictive band.
    pub inside_predictive: usize,
}

/// [`BandCount`] per study A-F; `bands` is aligned with the records it was computed for.
fn band_counts(bands: &[RecordBand]) -> Vec<BandCount> {
    STUDIES
        .iter()
        .map(|&study| {
            let published: Vec<(&RecordBand, f64)> = bands
                .iter()
                .filter(|b| b.study == study)
                .filter_map(|b| b.paper.map(|p| (b, p)))
                .collect();
            BandCount {
                study,
                published: published.len(),
                inside_model: published
                    .iter()
                    .filter(|(b, p)| b.band.contains(*p))
                    .count(),
                inside_predictive: published
                    .iter()
                    .filter(|(b, p)| b.predictive.contains(*p))
                    .count(),
            }
        })
        .collect()
}

fn worst_errors(recs: &[Record]) -> Vec<StudyWorst> {
    STUDIES
        .iter()
        .map(|&study| {
            let worst = recs
                .iter()
                .filter(|r| r.study == study)
                .filter_map(|r| {
                    Some(WorstError {
                        case: r.case.clone(),
                        quantity: r.quantity.clone(),
                        model: r.model?,
                        paper: r.paper?,
                        rel_error: r.rel_error()?,
                    })
                })
                .max_by(|a, b| a.rel_error.abs().total_cmp(&b.rel_error.abs()));
            StudyWorst {
                study,
                role: StudyRole::of(study),
                worst,
            }
        })
        .collect()
}

/// The paper's deflection trends, in study order (C, D, E, F) and in the case order of each
/// study.
fn trends(recs: &[Record]) -> Vec<Trend> {
    // in study order, A-F
    const SPECS: [(&str, &str, bool); 4] = [
        ("C", "deflection grows as the guiding angle falls", true),
        ("D", "deflection grows with propulsion", true),
        ("E", "deflection falls as the soil hardens", false),
        ("F", "deflection falls as the plate area grows", false),
    ];
    SPECS
        .iter()
        .map(|&(study, statement, rising)| {
            let points: Vec<TrendPoint> = recs
                .iter()
                .filter(|r| r.study == study && r.quantity == "theta_final_deg")
                .filter_map(|r| {
                    Some(TrendPoint {
                        case: r.case.clone(),
                        model_deg: r.model?,
                        paper_deg: r.paper,
                    })
                })
                .collect();
            let holds = points.len() >= 2
                && points.windows(2).all(|w| {
                    if rising {
                        w[1].model_deg > w[0].model_deg
                    } else {
                        w[1].model_deg < w[0].model_deg
                    }
                });
            Trend {
                study,
                statement,
                points,
                rising,
                holds,
            }
        })
        .collect()
}

/// A number to `sig` significant digits, in plain notation in the usual range.
pub(crate) fn sig(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{:.*e}", sig.saturating_sub(1), v);
    }
    let decimals = (sig as i32 - 1 - mag).max(0) as usize;
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::figures::*;
    use super::report::*;
    use super::*;
    use crate::figures::Series;

    #[test]
    fn the_report_template_fills_its_slots_once() {
        let slots = [("a", "1".to_string()), ("b", "{{a}}".to_string())];
        assert_eq!(
            crate::output::fill_template("x{{a}}y{{b}}z{{c}}{{", &slots),
            "x1y{{a}}z{{c}}{{"
        );
        // Every slot of the shipped template is filled.
        let page = crate::output::fill_template(
            include_str!("report.html"),
            &[
                "version", "cases", "records", "elapsed", "source", "sections",
            ]
            .map(|n| (n, String::new())),
        );
        assert!(!page.contains("{{"), "{page}");
    }

    #[test]
    fn case_labels_map_to_safe_unique_names() {
        let cases = paper_cases(&PaperConstants::reference()).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for c in &cases {
            let name = case_dir_name(&c.label);
            assert!(!name.contains('/') && !name.contains('\\'), "{name}");
            assert!(
                seen.insert(format!("{}/{name}", c.study)),
                "duplicate {name}"
            );
        }
        assert_eq!(case_dir_name("alpha=pi/10"), "alpha=pi_10");
        assert_eq!(case_dir_name("change-0.2s"), "change-0.2s");
        assert_eq!(case_dir_name(".."), "_..");
        assert_eq!(case_dir_name("a b:c"), "a_b_c");
    }

    #[test]
    fn html_is_escaped() {
        assert_eq!(
            crate::output::escape_html("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn numbers_are_tidy() {
        assert_eq!(sig(1412.345, 4), "1412");
        assert_eq!(sig(0.14016, 4), "0.1402");
        assert_eq!(sig(12.4999, 3), "12.5");
        assert_eq!(sig(0.0, 4), "0");
        assert_eq!(sig(2.5e-6, 2), "2.5e-6");
        assert_eq!(pct(-0.1234), "-12.3\u{a0}%");
    }

    #[test]
    fn stacked_panels_are_one_svg_document() {
        let s = [Series::new("", vec![(0.0, 0.0), (1.0, 1.0)])];
        let one = time_chart("one", "y", &s).unwrap();
        let svg = stack(&[one.clone(), one]).unwrap();
        assert!(svg.starts_with("<svg width=\"800\" height=\"1000\""));
        assert_eq!(svg.matches("<svg").count(), 3);
        assert_eq!(svg.matches("</svg>").count(), 3);
        assert!(svg.contains("<svg x=\"0\" y=\"500\" width=\"800\""));
    }

    #[test]
    fn legends_use_the_paper_symbols_and_units() {
        assert_eq!(legend_label("alpha=pi/4"), "α = π/4");
        assert_eq!(legend_label("F=2500N"), "F = 2500 N");
        assert_eq!(legend_label("area=0.00625"), "A = 0.00625 m²");
        assert_eq!(legend_label("change-0.2s"), "paper-a → middle at t = 0.2 s");
        assert_eq!(legend_label("soft"), "soft (C = 2 kPa, φ = 36°)");
        assert_eq!(legend_label("baseline"), "baseline");
    }

    #[test]
    fn constants_show_five_significant_digits() {
        assert_eq!(constant(0.138_700_000_000_000_01), "0.1387");
        assert_eq!(constant(6_689.123_456_789), "6689.1");
        assert_eq!(constant(28_469.0), "28469");
        assert_eq!(constant(3.0), "3");
        assert_eq!(constant(2e-5), "2e-5");
        assert_eq!(constant(1_307_812.5), "1.3078e6");
    }

    #[test]
    fn panels_side_by_side_add_their_widths() {
        let panel = "<svg width=\"800\" height=\"500\" viewBox=\"0 0 800 500\"></svg>".to_string();
        let two = beside(&[panel.clone(), panel]).unwrap();
        assert!(
            two.starts_with("<svg width=\"1600\" height=\"500\""),
            "{two}"
        );
        assert!(two.contains("<svg x=\"800\" y=\"0\""), "{two}");
    }

    #[test]
    fn trends_are_in_study_order() {
        let t = trends(&[]);
        let order: Vec<&str> = t.iter().map(|t| t.study).collect();
        assert_eq!(order, ["C", "D", "E", "F"]);
    }

    #[test]
    fn trends_check_the_direction() {
        let rec = |study: &str, case: &str, model: f64| Record {
            study: study.into(),
            case: case.into(),
            quantity: "theta_final_deg".into(),
            unit: "deg".into(),
            model: Some(model),
            paper: None,
        };
        let t = trends(&[
            rec("D", "a", 1.0),
            rec("D", "b", 2.0),
            rec("E", "a", 3.0),
            rec("E", "b", 3.0),
        ]);
        let d = t.iter().find(|t| t.study == "D").unwrap();
        assert!(d.holds && d.rising);
        let e = t.iter().find(|t| t.study == "E").unwrap();
        assert!(!e.holds, "a flat trend does not fall");
        assert!(
            !t.iter().find(|t| t.study == "C").unwrap().holds,
            "no points"
        );
    }
}
