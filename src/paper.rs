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
//! - `constants.toml`: the constant set, in the format `--constants` reads back;
//! - `report.html`: one self-contained page with the constants, every record, the worst error
//!   per study, the paper's trends checked against the model, and the figures inline.
//!
//! Everything is rendered in memory and checked (finite numbers, unique directory names) before
//! the first file is written; each file is then written atomically
//! ([`output::write_atomic`](crate::output::write_atomic)), `report.html` last.
//!
//! Which numbers are fitting targets is a property of the study, not of this run
//! ([`StudyRole`]): A, C, D and E carry the published numbers that calibration fits; B reports
//! figures only; F's numbers are withheld by the paper, so the model's F values are predictions.
//!
//! The figures are built from [`plots::line_chart`](crate::plots::line_chart) and
//! [`plots::path_with_poses`](crate::plots::path_with_poses). Figures with two quantities
//! (Figs. 10, 15, 16, 17) stack two charts as panels of one SVG document. Time histories are
//! thinned to at most [`MAX_FIGURE_POINTS`] points per curve, always keeping the first, the
//! last and every event sample, so that the inlined report stays small.

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use mudpen_core::params::NUMERIC_KEYS;
use mudpen_core::stage::{Sample, SampleKind};
use serde::Serialize;

use crate::output::{ensure_dir, write_atomic, StageFiles};
use crate::plots::{
    band_chart, line_chart, path_with_poses, poses_at_times, BandPanel, BandPoint, LineChart,
    PathCase, Pose, Series,
};
use crate::posterior::{Band, BandSource};
use crate::progress::Progress;
use crate::studies::{
    paper_cases, records, run_cases, CaseRun, PaperConstants, Record, ReferenceData, STUDIES,
};

/// The shipped constant set (`data/calibrated.toml`), built in so that `mudpen paper` works
/// from any directory.
pub const CALIBRATED_TOML: &str = include_str!("../data/calibrated.toml");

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
    /// The 90 % prediction band of each record (same order), when a posterior sample was used.
    pub bands: Option<Vec<Band>>,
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
/// use mudpen::paper::case_dir_name;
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

/// [`paper_command`] with the prediction bands of `bands` (see
/// [`posterior::paper_bands`](crate::posterior::paper_bands)): every record of
/// `reproduction.json` then carries `band: {p05, p50, p95}`, and the report shows them.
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
        .context("computing the prediction bands")?;

    let constants = constants_json(&pc)?;
    let reproduction = reproduction_bytes(&constants, &recs, bands.as_deref())?;

    // Per-case files.
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let mut case_dirs: Vec<CaseDir> = Vec::new();
    for r in &runs {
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

    let mut figures = figures(&runs).context("drawing the figures")?;
    if let Some(b) = bands.as_deref() {
        figures.extend(band_figures(&recs, b).context("drawing the band figures")?);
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
    let page = ReportPage {
        constants: &constants,
        pc: &pc,
        source: &source,
        records: &recs,
        bands: bands.as_deref(),
        worst: &worst,
        trends: &trends,
        case_dirs: &case_dirs,
        figures: &figures,
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    files.push(("report.html".into(), page.render().into_bytes()));

    if out.exists() && !out.is_dir() {
        bail!(
            "output path {} exists and is not a directory",
            out.display()
        );
    }
    ensure_dir(out)?;
    for (rel, bytes) in &files {
        let path = out.join(rel);
        if let Some(parent) = path.parent() {
            ensure_dir(parent)?;
        }
        write_atomic(&path, bytes)?;
    }

    Ok(PaperReport {
        records: recs,
        bands,
        elapsed_s: start.elapsed().as_secs_f64(),
        out: out.to_path_buf(),
        worst,
        trends,
        case_dirs,
        files: files.into_iter().map(|(p, _)| p).collect(),
    })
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
    bands: Option<&[Band]>,
) -> Result<Vec<u8>> {
    #[derive(Serialize)]
    struct Banded<'a> {
        #[serde(flatten)]
        record: &'a Record,
        #[serde(skip_serializing_if = "Option::is_none")]
        band: Option<&'a Band>,
    }
    #[derive(Serialize)]
    struct Reproduction<'a> {
        constants: &'a serde_json::Map<String, serde_json::Value>,
        records: Vec<Banded<'a>>,
    }
    let records = recs
        .iter()
        .enumerate()
        .map(|(i, record)| Banded {
            record,
            band: bands.and_then(|b| b.get(i)),
        })
        .collect();
    let mut bytes = serde_json::to_vec_pretty(&Reproduction { constants, records })?;
    bytes.push(b'\n');
    Ok(bytes)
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

// ---------------------------------------------------------------------------------------------
// Figures
// ---------------------------------------------------------------------------------------------

/// The band figure of each study, `figures/bands_<study>.svg`.
pub const BAND_FIGURE_FILES: [(&str, &str); 6] = [
    ("A", "bands_a.svg"),
    ("B", "bands_b.svg"),
    ("C", "bands_c.svg"),
    ("D", "bands_d.svg"),
    ("E", "bands_e.svg"),
    ("F", "bands_f.svg"),
];

/// The records of every study drawn with their prediction bands ([`band_chart`]), one figure a
/// study (in [`BAND_FIGURE_FILES`] order), one panel a quantity, one category a case, in the
/// records' order. `bands` is aligned with `recs`.
fn band_figures(recs: &[Record], bands: &[Band]) -> Result<Vec<Figure>> {
    let mut out = Vec::new();
    for (study, file) in BAND_FIGURE_FILES {
        let rows: Vec<(&Record, &Band)> = recs
            .iter()
            .zip(bands)
            .filter(|(r, _)| r.study == study)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let mut quantities: Vec<(&str, &str)> = Vec::new();
        for (r, _) in &rows {
            if !quantities.iter().any(|(q, _)| *q == r.quantity) {
                quantities.push((&r.quantity, &r.unit));
            }
        }
        let panels: Vec<BandPanel> = quantities
            .iter()
            .map(|&(q, unit)| BandPanel {
                y_label: format!("{q} ({unit})"),
                points: rows
                    .iter()
                    .filter(|(r, _)| r.quantity == q)
                    .map(|(r, b)| BandPoint {
                        label: legend_label(&r.case),
                        band: (b.p05, b.p50, b.p95),
                        paper: r.paper,
                    })
                    .collect(),
            })
            .collect();
        let role = StudyRole::of(study);
        let what = match role {
            StudyRole::Fitted => "fitted: the bands check the fit",
            _ => "never fitted: the bands are predictions",
        };
        let title = format!("Study IV.{study}: the model's 90 % bands ({what})");
        let svg = band_chart(&title, &panels)?;
        if svg.contains("NaN") {
            bail!("figure {file} contains NaN");
        }
        out.push(Figure {
            file,
            caption: format!(
                "Study IV.{study}, {what}. Every record: the model value's p05-p95 band over \
                 the posterior sample (bar; median, dot) and the published number (cross), \
                 where the paper gives one (docs/calibration.md, \"Bands in mudpen paper\")."
            ),
            svg,
        });
    }
    Ok(out)
}

/// One rendered figure.
struct Figure {
    file: &'static str,
    caption: String,
    svg: String,
}

/// The samples drawn for a trajectory: at most [`MAX_FIGURE_POINTS`], always keeping the
/// first, the last and every event sample.
fn thinned(traj: &[Sample]) -> Vec<&Sample> {
    let (Some(first), Some(last)) = (traj.first(), traj.last()) else {
        return Vec::new();
    };
    let span = last.t_s - first.t_s;
    if traj.len() <= MAX_FIGURE_POINTS || !(span.is_finite() && span > 0.0) {
        return traj.iter().collect();
    }
    let events = traj.iter().filter(|s| s.kind == SampleKind::Event).count();
    let budget = MAX_FIGURE_POINTS.saturating_sub(events + 2).max(2);
    let dt = span / budget as f64;
    let mut out = Vec::with_capacity(MAX_FIGURE_POINTS);
    let mut next_t = f64::NEG_INFINITY;
    for (i, s) in traj.iter().enumerate() {
        let keep = i == 0 || i + 1 == traj.len() || s.kind == SampleKind::Event || s.t_s >= next_t;
        if keep {
            out.push(s);
            if s.t_s >= next_t {
                next_t = s.t_s + dt;
            }
        }
    }
    out
}

fn time_series(label: impl Into<String>, run: &CaseRun, f: impl Fn(&Sample) -> f64) -> Series {
    time_series_until(label, run, f, f64::INFINITY)
}

/// The series of the samples with t ≤ `t_max_s`, thinned over that span (so a short window
/// keeps its full resolution).
fn time_series_until(
    label: impl Into<String>,
    run: &CaseRun,
    f: impl Fn(&Sample) -> f64,
    t_max_s: f64,
) -> Series {
    let traj = &run.run.trajectory;
    let end = traj.partition_point(|s| s.t_s <= t_max_s);
    Series::new(
        label,
        thinned(&traj[..end])
            .into_iter()
            .map(|s| (s.t_s, f(s)))
            .collect(),
    )
}

/// The legend text of a case: the paper's symbol with its unit (`α = π/4`, `F = 2500 N`,
/// `A = 0.00625 m²`), or the soil and the time of a geology change. Unknown labels are kept.
fn legend_label(label: &str) -> String {
    let soil = |name: &str| -> Option<&'static str> {
        // the presets of docs/model.md §2
        match name {
            "soft" => Some("soft (C = 2 kPa, φ = 36°)"),
            "middle" => Some("middle (C = 50 kPa, φ = 25°)"),
            "hard" => Some("hard (C = 100 kPa, φ = 16°)"),
            _ => None,
        }
    };
    if let Some(s) = soil(label) {
        return s.to_string();
    }
    if let Some(t) = label
        .strip_prefix("change-")
        .and_then(|r| r.strip_suffix('s'))
    {
        return format!("paper-a → middle at t = {t} s");
    }
    match label.split_once('=') {
        Some(("alpha", v)) => format!("α = {}", v.replace("pi", "π")),
        Some(("F", v)) => format!("F = {} N", v.trim_end_matches('N')),
        Some(("area", v)) => format!("A = {v} m²"),
        _ => label.to_string(),
    }
}

/// The end of the translation phase in a set of runs, for a figure's first panel: 1.25 × the
/// latest translation stop (or a tenth of the longest stage if none stops), so that the
/// translation has its own time scale beside the whole stage's.
fn translation_window_s(runs: &[&CaseRun]) -> f64 {
    let stop = runs
        .iter()
        .filter_map(|r| r.run.summary.t_translation_stop_s)
        .filter(|t| t.is_finite() && *t > 0.0)
        .fold(f64::NAN, f64::max);
    if stop.is_finite() {
        return 1.25 * stop;
    }
    0.1 * runs
        .iter()
        .map(|r| r.run.summary.t_end_s)
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max)
}

/// One row of a figure: the translation phase (t ≤ `window_s`) on the left, the whole stage
/// on the right, same series and y quantity.
fn phase_row(
    title: &str,
    y_label: &str,
    window_s: f64,
    series: impl Fn(f64) -> Vec<Series>,
) -> Result<String> {
    beside(&[
        time_chart(
            &format!("{title}: translation, t ≤ {} s", sig(window_s, 2)),
            y_label,
            &series(window_s),
        )?,
        time_chart(
            &format!("{title}: whole stage"),
            y_label,
            &series(f64::INFINITY),
        )?,
    ])
}

fn path_series(label: impl Into<String>, run: &CaseRun) -> Series {
    Series::new(
        label,
        thinned(&run.run.trajectory)
            .into_iter()
            .map(|s| (s.state.xi_m, s.state.zeta_m))
            .collect(),
    )
}

fn time_chart(title: &str, y_label: &str, series: &[Series]) -> Result<String> {
    Ok(line_chart(&LineChart {
        title,
        x_label: "t (s)",
        y_label,
        series,
        invert_y: false,
        equal_aspect: false,
    })?)
}

fn path_chart(title: &str, series: &[Series]) -> Result<String> {
    Ok(line_chart(&LineChart {
        title,
        x_label: "ξ (m)",
        y_label: "ζ (m, down)",
        series,
        invert_y: true,
        equal_aspect: true,
    })?)
}

/// One series per case of a study, labelled with the paper's symbol and unit.
fn per_case(runs: &[&CaseRun], f: impl Fn(&Sample) -> f64 + Copy) -> Vec<Series> {
    per_case_until(runs, f, f64::INFINITY)
}

/// [`per_case`] over t ≤ `t_max_s`.
fn per_case_until(
    runs: &[&CaseRun],
    f: impl Fn(&Sample) -> f64 + Copy,
    t_max_s: f64,
) -> Vec<Series> {
    runs.iter()
        .map(|r| time_series_until(legend_label(&r.case.label), r, f, t_max_s))
        .collect()
}

/// Places SVG documents side by side, left to right, in one SVG document.
fn beside(panels: &[String]) -> Result<String> {
    let mut body = String::new();
    let (mut width, mut height) = (0.0_f64, 0.0_f64);
    for p in panels {
        let (_, w, h) = svg_size(p)?;
        body.push_str(&format!("<svg x=\"{width}\" y=\"0\"{}", &p[4..]));
        body.push('\n');
        width += w;
        height = height.max(h);
    }
    Ok(format!(
        "<svg width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\" \
         xmlns=\"http://www.w3.org/2000/svg\">\n{body}</svg>\n"
    ))
}

/// The opening tag of an SVG document and its width and height attributes.
fn svg_size(p: &str) -> Result<(&str, f64, f64)> {
    let open_end = p.find('>').context("panel without an <svg> tag")?;
    let open = &p[..open_end];
    if !open.starts_with("<svg") {
        bail!("panel is not an SVG document");
    }
    let attr = |name: &str| -> Result<f64> {
        let key = format!(" {name}=\"");
        let at = open
            .find(&key)
            .with_context(|| format!("panel <svg> without {name}"))?
            + key.len();
        let len = open[at..].find('"').context("unterminated attribute")?;
        Ok(open[at..at + len].parse()?)
    };
    Ok((open, attr("width")?, attr("height")?))
}

/// Stacks SVG documents vertically into one SVG document (nested `<svg>` panels).
fn stack(panels: &[String]) -> Result<String> {
    let mut body = String::new();
    let (mut width, mut height) = (0.0_f64, 0.0_f64);
    for p in panels {
        let (_, w, h) = svg_size(p)?;
        body.push_str(&format!("<svg x=\"0\" y=\"{height}\"{}", &p[4..]));
        body.push('\n');
        width = width.max(w);
        height += h;
    }
    Ok(format!(
        "<svg width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\" \
         xmlns=\"http://www.w3.org/2000/svg\">\n{body}</svg>\n"
    ))
}

/// The four poses of Fig. 5: start, half-way to the translation stop, the translation stop, and
/// the end (where the rotation has finished). Without a translation stop: evenly in time.
fn fig5_poses(run: &CaseRun) -> Vec<Pose> {
    let traj = &run.run.trajectory;
    let (Some(first), Some(last)) = (traj.first(), traj.last()) else {
        return Vec::new();
    };
    let (t0, t1) = (first.t_s, last.t_s);
    let times: [f64; 4] = match run.run.summary.t_translation_stop_s {
        Some(ts) if ts > t0 && ts < t1 => [t0, 0.5 * (t0 + ts), ts, t1],
        _ => [t0, t0 + (t1 - t0) / 3.0, t0 + 2.0 * (t1 - t0) / 3.0, t1],
    };
    poses_at_times(traj, &times)
}

fn figures(runs: &[CaseRun]) -> Result<Vec<Figure>> {
    let study = |s: &str| -> Vec<&CaseRun> { runs.iter().filter(|r| r.case.study == s).collect() };
    let (a, b, c, d, e, f) = (
        study("A"),
        study("B"),
        study("C"),
        study("D"),
        study("E"),
        study("F"),
    );
    let base = *a.first().context("study A has no case")?;
    let theta = |s: &Sample| s.state.theta_rad.to_degrees();
    let q = |s: &Sample| s.state.q_rad_s.to_degrees();
    let mut figs = Vec::new();
    let mut push =
        |file: &'static str, caption: String, svg: String| figs.push(Figure { file, caption, svg });

    // Fig. 5: the baseline's guiding motion with bit poses A1..A4.
    let poses = fig5_poses(base);
    let fig5 = path_with_poses(
        "Fig. 5  Drill guiding motion (A, baseline)",
        &[PathCase {
            label: base.case.label.clone(),
            path: path_series("", base).points,
            poses,
        }],
        base.case.spec.plate.guiding_angle_rad,
        base.case.spec.constants.plate_length_m,
    )?;
    push(
        FIGURE_FILES[0],
        "Fig. 5. Drill guiding motion diagram (study A, baseline): the path of G, ζ down, \
         with the bit outline and guiding plate at A1 (start), A2 (half-way to the \
         translation stop), A3 (translation stop) and A4 (end of the rotation). The bit \
         outline is schematic (2.5 L long)."
            .into(),
        fig5,
    );

    // Figs. 6, 7: geology change (B), with the unchanged baseline (A) as reference.
    let reference_label = "baseline (A, no change)";
    let mut ab = vec![base];
    ab.extend(b.iter().copied());
    let p1 = |t_max: f64| {
        let mut p1 = vec![time_series_until(
            reference_label,
            base,
            |s| s.forces.p1_n,
            t_max,
        )];
        p1.extend(per_case_until(&b, |s| s.forces.p1_n, t_max));
        p1
    };
    push(
        FIGURE_FILES[1],
        "Fig. 6. Influence of a geological change (paper-a → middle soil at 0.2 s or 0.5 s, \
         study B) on the soil resistance P1, with the unchanged baseline of study A \
         (same constants) as reference. Left: the translation phase on its own time scale; \
         right: the whole stage."
            .into(),
        phase_row(
            "Fig. 6  Geology change: soil resistance (B)",
            "P1 (N)",
            translation_window_s(&ab),
            p1,
        )?,
    );
    let mut qs = vec![time_series(reference_label, base, q)];
    qs.extend(per_case(&b, q));
    push(
        FIGURE_FILES[2],
        "Fig. 7. Influence of a geological change (study B) on the angular velocity q of the \
         bit, with the unchanged baseline of study A as reference."
            .into(),
        time_chart(
            "Fig. 7  Geology change: angular velocity (B)",
            "q (deg/s)",
            &qs,
        )?,
    );

    // Fig. 8: guiding angles (C).
    push(
        FIGURE_FILES[3],
        "Fig. 8. Deflection θ of the bit for the guiding angles π/4, π/6 and π/10 (study C)."
            .into(),
        time_chart(
            "Fig. 8  Deflection for different guiding angles (C)",
            "θ (deg)",
            &per_case(&c, theta),
        )?,
    );

    // Figs. 9-12: propulsion (D).
    let paths: Vec<Series> = d
        .iter()
        .map(|r| path_series(legend_label(&r.case.label), r))
        .collect();
    push(
        FIGURE_FILES[4],
        "Fig. 9. Path of G in the ξ-ζ plane (ζ down, equal scales) under the propulsive \
         forces 2500 N, 3000 N and 3500 N (study D). The paths lie on one line (ζ/ξ = \
         tan α while the bit translates) and differ in length: dashes and markers keep each \
         visible, and the legend says which path lies on another."
            .into(),
        path_chart("Fig. 9  Path under different propulsive forces (D)", &paths)?,
    );
    let wd = translation_window_s(&d);
    let speeds = stack(&[
        phase_row("Fig. 10  Horizontal speed (D)", "v_ξ (m/s)", wd, |t| {
            per_case_until(&d, |s| s.v_xi_m_s, t)
        })?,
        phase_row("Fig. 10  Vertical speed (D)", "v_ζ (m/s, down)", wd, |t| {
            per_case_until(&d, |s| s.v_zeta_m_s, t)
        })?,
    ])?;
    push(
        FIGURE_FILES[5],
        "Fig. 10. Speed of the bit under different propulsive forces (study D): horizontal \
         v_ξ (top) and vertical v_ζ, down positive (bottom); the translation phase on its own \
         time scale (left) and the whole stage (right)."
            .into(),
        speeds,
    );
    push(
        FIGURE_FILES[6],
        "Fig. 11. Deflection θ under different propulsive forces (study D).".into(),
        time_chart(
            "Fig. 11  Deflection, different propulsive forces (D)",
            "θ (deg)",
            &per_case(&d, theta),
        )?,
    );
    push(
        FIGURE_FILES[7],
        "Fig. 12. Angular velocity q under different propulsive forces (study D).".into(),
        time_chart(
            "Fig. 12  Angular velocity, different propulsive forces (D)",
            "q (deg/s)",
            &per_case(&d, q),
        )?,
    );

    // Figs. 13, 14: geology (E).
    let paths: Vec<Series> = e
        .iter()
        .map(|r| path_series(legend_label(&r.case.label), r))
        .collect();
    push(
        FIGURE_FILES[8],
        "Fig. 13. Path of G (ζ down, equal scales) in soft, middle and hard soil at \
         F = 3500 N (study E). Dashes and markers keep coinciding paths visible, and the \
         legend says which path lies on another."
            .into(),
        path_chart("Fig. 13  Path under different geology (E)", &paths)?,
    );
    push(
        FIGURE_FILES[9],
        "Fig. 14. Deflection θ in soft, middle and hard soil at F = 3500 N (study E).".into(),
        time_chart(
            "Fig. 14  Deflection under different geology (E)",
            "θ (deg)",
            &per_case(&e, theta),
        )?,
    );

    // Figs. 15-17: plate area (F).
    let wf = translation_window_s(&f);
    push(
        FIGURE_FILES[10],
        "Fig. 15. Soil resistance P1 (top) and blade friction P2 (bottom) for the plate \
         areas 0.00625-0.05 m² (study F; predicted, the paper's numbers are withheld); the \
         translation phase on its own time scale (left) and the whole stage (right)."
            .into(),
        stack(&[
            phase_row("Fig. 15  Soil resistance (F)", "P1 (N)", wf, |t| {
                per_case_until(&f, |s| s.forces.p1_n, t)
            })?,
            phase_row("Fig. 15  Friction (F)", "P2 (N)", wf, |t| {
                per_case_until(&f, |s| s.forces.p2_n, t)
            })?,
        ])?,
    );
    push(
        FIGURE_FILES[11],
        "Fig. 16. Position of G for the plate areas of study F: ξ (top) and ζ, down \
         positive (bottom), against time; the translation phase on its own time scale (left) \
         and the whole stage (right)."
            .into(),
        stack(&[
            phase_row("Fig. 16  Horizontal position (F)", "ξ (m)", wf, |t| {
                per_case_until(&f, |s| s.state.xi_m, t)
            })?,
            phase_row("Fig. 16  Vertical position (F)", "ζ (m, down)", wf, |t| {
                per_case_until(&f, |s| s.state.zeta_m, t)
            })?,
        ])?,
    );
    push(
        FIGURE_FILES[12],
        "Fig. 17. Rotation of the bit for the plate areas of study F: deflection θ (top) and \
         angular velocity q (bottom)."
            .into(),
        stack(&[
            time_chart(
                "Fig. 17  Deflection, different plate areas (F)",
                "θ (deg)",
                &per_case(&f, theta),
            )?,
            time_chart(
                "Fig. 17  Angular velocity, different plate areas (F)",
                "q (deg/s)",
                &per_case(&f, q),
            )?,
        ])?,
    );

    for fig in &figs {
        if fig.svg.contains("NaN") {
            bail!("figure {} contains NaN", fig.file);
        }
    }
    Ok(figs)
}

// ---------------------------------------------------------------------------------------------
// report.html
// ---------------------------------------------------------------------------------------------

/// Escapes text for HTML element content and attribute values.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// A number to `sig` significant digits, in plain notation in the usual range.
fn sig(v: f64, sig: usize) -> String {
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

/// A constant for the report's table: 5 significant digits, trailing zeros dropped (the exact
/// values are in `reproduction.json` and `constants.toml`).
fn constant(v: f64) -> String {
    let s = sig(v, 5);
    let trim = |m: &str| -> String {
        if m.contains('.') {
            m.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            m.to_string()
        }
    };
    match s.split_once('e') {
        Some((mantissa, exp)) => format!("{}e{exp}", trim(mantissa)),
        None => trim(&s),
    }
}

fn pct(e: f64) -> String {
    format!("{:+.1} %", e * 100.0)
}

fn record_use(r: &Record) -> &'static str {
    match StudyRole::of(&r.study) {
        StudyRole::Fitted if r.paper.is_none() => "not reported by the paper",
        role => role.label(),
    }
}

fn is_miss(r: &Record) -> bool {
    r.rel_error().is_some_and(|e| e.abs() > MISS_THRESHOLD)
}

const CSS: &str = "body{font-family:system-ui,sans-serif;max-width:62rem;margin:2rem auto;\
padding:0 1rem;color:#222;line-height:1.45}h1{font-size:1.6rem}h2{margin-top:2.2rem;\
border-bottom:1px solid #ddd}table{border-collapse:collapse;margin:.8rem 0;font-size:.92rem}\
th,td{border:1px solid #ccc;padding:.2rem .5rem;text-align:left;vertical-align:top}\
th{background:#f4f4f4}td.n{text-align:right;font-variant-numeric:tabular-nums}\
tr.miss td{background:#fdecea}tr.group td{background:#eef4fb}.pass{color:#1a7f37;\
font-weight:bold}.fail{color:#c62828;font-weight:bold}figure{margin:1.6rem 0}\
figure svg{max-width:100%;height:auto;display:block}figcaption{font-size:.9rem;color:#444}\
code{background:#f3f3f3;padding:0 .2rem}.meta{color:#555}";

struct ReportPage<'a> {
    constants: &'a serde_json::Map<String, serde_json::Value>,
    pc: &'a PaperConstants,
    source: &'a str,
    records: &'a [Record],
    bands: Option<&'a [Band]>,
    worst: &'a [StudyWorst],
    trends: &'a [Trend],
    case_dirs: &'a [CaseDir],
    figures: &'a [Figure],
    elapsed_s: f64,
}

impl ReportPage<'_> {
    fn render(&self) -> String {
        let mut h = String::new();
        h.push_str(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
             <title>mudpen: reproduction of Section IV</title>\n",
        );
        h.push_str(&format!("<style>{CSS}</style>\n</head>\n<body>\n"));
        h.push_str(
            "<h1>Reproduction of Section IV: <i>Nonlinear Dynamics Modeling and Analysis of \
             Underwater Mud-Penetrator Steering System</i></h1>\n",
        );
        h.push_str(&format!(
            "<p class=\"meta\">mudpen {} · {} cases, {} records · simulated and rendered in \
             {:.2} s · constants: <code>{}</code></p>\n",
            esc(env!("CARGO_PKG_VERSION")),
            self.case_dirs.len(),
            self.records.len(),
            self.elapsed_s,
            esc(self.source)
        ));
        h.push_str(
            "<p>Every study of the paper's Section IV (docs/model.md §10, A-F) is run on one \
             constant set; studies A, B and C may differ from it in one declared group \
             constant (docs/model.md §8). The published numbers of A, C, D and E are the fitting \
             targets; B reports figures only; F's numbers are withheld by the paper, so the \
             model's F values are predictions.</p>\n",
        );
        self.contents(&mut h);
        self.constants_section(&mut h);
        self.worst_section(&mut h);
        self.trends_section(&mut h);
        self.records_section(&mut h);
        self.figures_section(&mut h);
        self.files_section(&mut h);
        h.push_str(&format!(
            "<hr>\n<p class=\"meta\">Generated by mudpen {} in {:.2} s.</p>\n</body>\n</html>\n",
            esc(env!("CARGO_PKG_VERSION")),
            self.elapsed_s
        ));
        h
    }

    fn contents(&self, h: &mut String) {
        h.push_str(
            "<nav><a href=\"#constants\">Constants</a> · <a href=\"#worst\">Worst error per \
             study</a> · <a href=\"#trends\">Trends</a> · <a href=\"#records\">Paper vs \
             model</a> · <a href=\"#figures\">Figures</a> · <a href=\"#files\">Files</a></nav>\n",
        );
    }

    fn constants_section(&self, h: &mut String) {
        h.push_str("<h2 id=\"constants\">Constant set and closure options</h2>\n");
        match &self.pc.group_abc {
            Some((k, v)) => h.push_str(&format!(
                "<p>Declared A/B/C group constant: <code>{}</code> = {} in studies A, B and \
                 C; D, E and F use {} (highlighted row).</p>\n",
                esc(k),
                esc(&constant(*v)),
                esc(&self.pc.bit.get(k).map_or("?".into(), constant)),
            )),
            None => h.push_str(
                "<p>No group constant is declared: all six studies use the same set.</p>\n",
            ),
        }
        h.push_str(
            "<table>\n<tr><th>key (unit in the name)</th><th>value (D, E, F)</th>\
             <th>value in A, B, C</th></tr>\n",
        );
        let mut keys: Vec<&str> = NUMERIC_KEYS
            .iter()
            .copied()
            .filter(|k| self.constants.contains_key(*k))
            .collect();
        for k in self.constants.keys() {
            if !keys.contains(&k.as_str()) && k != "group_abc" {
                keys.push(k);
            }
        }
        for k in keys {
            let v = &self.constants[k];
            let shown = match v {
                serde_json::Value::String(s) => format!("<code>{}</code>", esc(s)),
                serde_json::Value::Number(n) => esc(&n.as_f64().map_or(n.to_string(), constant)),
                other => esc(&other.to_string()),
            };
            let group = self.pc.group_abc.as_ref().filter(|(g, _)| g == k);
            let (class, abc) = match group {
                Some((_, gv)) => (
                    " class=\"group\"",
                    format!("{} (declared group constant)", esc(&constant(*gv))),
                ),
                None => ("", "same".to_string()),
            };
            h.push_str(&format!(
                "<tr{class}><td><code>{}</code></td><td class=\"n\">{shown}</td><td>{abc}</td></tr>\n",
                esc(k)
            ));
        }
        h.push_str("</table>\n");
    }

    fn worst_section(&self, h: &mut String) {
        h.push_str("<h2 id=\"worst\">Worst relative error per study</h2>\n<table>\n");
        h.push_str(
            "<tr><th>study</th><th>use of the paper's numbers</th><th>worst error</th>\
             <th>where</th><th>model vs paper</th></tr>\n",
        );
        for w in self.worst {
            match &w.worst {
                Some(e) => h.push_str(&format!(
                    "<tr><td>{}</td><td>{}</td><td class=\"n\">{}</td><td>{} · <code>{}</code></td>\
                     <td class=\"n\">{} vs {}</td></tr>\n",
                    esc(w.study),
                    esc(w.role.label()),
                    esc(&pct(e.rel_error)),
                    esc(&e.case),
                    esc(&e.quantity),
                    esc(&sig(e.model, 4)),
                    esc(&e.paper.to_string()),
                )),
                None => h.push_str(&format!(
                    "<tr><td>{}</td><td>{}</td><td>no paper value to compare</td><td></td>\
                     <td></td></tr>\n",
                    esc(w.study),
                    esc(w.role.label())
                )),
            }
        }
        h.push_str("</table>\n");
        let compared: Vec<&Record> = self
            .records
            .iter()
            .filter(|r| r.rel_error().is_some())
            .collect();
        let misses: Vec<&&Record> = compared.iter().filter(|r| is_miss(r)).collect();
        if misses.is_empty() {
            h.push_str(&format!(
                "<p>All {} numbers with a paper value are within {:.0} % of the paper.</p>\n",
                compared.len(),
                MISS_THRESHOLD * 100.0
            ));
        } else {
            h.push_str(&format!(
                "<p><b>{} of the {} numbers with a paper value miss it by more than {:.0} %.</b> \
                 They are stated here and highlighted in the table below, not hidden:</p>\n<ul>\n",
                misses.len(),
                compared.len(),
                MISS_THRESHOLD * 100.0
            ));
            for r in misses {
                h.push_str(&format!(
                    "<li>{} · {} · <code>{}</code>: model {} against paper {} {} ({})</li>\n",
                    esc(&r.study),
                    esc(&r.case),
                    esc(&r.quantity),
                    esc(&sig(r.model.unwrap_or(f64::NAN), 4)),
                    esc(&r.paper.map_or(String::new(), |p| p.to_string())),
                    esc(&r.unit),
                    esc(&r.rel_error().map_or(String::new(), pct)),
                ));
            }
            h.push_str("</ul>\n");
        }
    }

    fn trends_section(&self, h: &mut String) {
        h.push_str(
            "<h2 id=\"trends\">Trends</h2>\n<p>The paper's stated trends of the final \
             deflection θ, checked on the model's records (strictly monotone along the \
             cases, in the order listed).</p>\n<table>\n<tr><th>study</th><th>the paper \
             states</th><th>model θ (deg)</th><th>paper θ (deg)</th><th>result</th></tr>\n",
        );
        for t in self.trends {
            let arrow = |vals: Vec<String>| vals.join(" → ");
            let model = arrow(
                t.points
                    .iter()
                    .map(|p| format!("{}: {}", esc(&p.case), esc(&sig(p.model_deg, 3))))
                    .collect(),
            );
            let paper = if t.points.iter().any(|p| p.paper_deg.is_some()) {
                arrow(
                    t.points
                        .iter()
                        .map(|p| p.paper_deg.map_or("–".into(), |v| esc(&v.to_string())))
                        .collect(),
                )
            } else {
                "withheld".to_string()
            };
            let result = if t.holds {
                "<span class=\"pass\">pass</span>"
            } else {
                "<span class=\"fail\">FAIL</span>"
            };
            h.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td>{model}</td><td>{paper}</td><td>{result}</td></tr>\n",
                esc(t.study),
                esc(t.statement)
            ));
        }
        h.push_str("</table>\n");
    }

    fn records_section(&self, h: &mut String) {
        h.push_str(&format!(
            "<h2 id=\"records\">Paper vs model: every record</h2>\n<p>One row per case × \
             reported quantity, as in <code>reproduction.json</code>. Rows missing the paper by \
             more than {:.0} % are highlighted.</p>\n<table>\n<tr><th>study</th><th>case</th>\
             <th>quantity</th><th>unit</th><th>paper</th><th>model</th><th>error</th>\
             <th>use</th>{}</tr>\n",
            MISS_THRESHOLD * 100.0,
            crate::posterior::band_header(self.bands.is_some()),
        ));
        for (i, r) in self.records.iter().enumerate() {
            let class = if is_miss(r) { " class=\"miss\"" } else { "" };
            h.push_str(&format!(
                "<tr{class}><td>{}</td><td>{}</td><td><code>{}</code></td><td>{}</td>\
                 <td class=\"n\">{}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
                 <td>{}</td>{}</tr>\n",
                esc(&r.study),
                esc(&r.case),
                esc(&r.quantity),
                esc(&r.unit),
                esc(&r.paper.map_or("–".into(), |p| p.to_string())),
                esc(&r.model.map_or("–".into(), |m| sig(m, 4))),
                esc(&r.rel_error().map_or("–".into(), pct)),
                esc(record_use(r)),
                crate::posterior::band_cell(self.bands.and_then(|b| b.get(i)), r.paper),
            ));
        }
        h.push_str("</table>\n");
    }

    fn figures_section(&self, h: &mut String) {
        h.push_str(
            "<h2 id=\"figures\">Figures</h2>\n<p>The paper's Figs. 5-17, each overlaying the \
             cases of its study (legend: the case labels). Also written to \
             <code>figures/</code>.</p>\n",
        );
        if self.bands.is_some() {
            h.push_str(
                "<p>After them, the records of every study with the model value's 90 % band \
                 over the posterior sample (<code>figures/bands_&lt;study&gt;.svg</code>): \
                 for A, C, D and E a check of the fit, for B and F predictions.</p>\n",
            );
        }
        for f in self.figures {
            h.push_str("<figure>\n");
            h.push_str(&f.svg);
            h.push_str(&format!(
                "<figcaption>{} <code>figures/{}</code></figcaption>\n</figure>\n",
                esc(&f.caption),
                esc(f.file)
            ));
        }
    }

    fn files_section(&self, h: &mut String) {
        h.push_str(
            "<h2 id=\"files\">Files</h2>\n<p>Each case's <code>trajectory.csv</code>, \
             <code>events.csv</code> and <code>summary.json</code> are in \
             <code>&lt;study&gt;/&lt;case directory&gt;/</code>. Case labels are mapped to \
             directory names by keeping ASCII letters, digits and <code>= - . _ +</code> and \
             replacing every other character (such as <code>/</code>) by <code>_</code>. \
             <code>reproduction.json</code> holds the constants and every record; \
             <code>constants.toml</code> is the constant set in the format \
             <code>--constants</code> reads.</p>\n<table>\n<tr><th>study</th><th>case label</th>\
             <th>directory</th></tr>\n",
        );
        for d in self.case_dirs {
            h.push_str(&format!(
                "<tr><td>{}</td><td>{}</td><td><code>{}/</code></td></tr>\n",
                esc(&d.study),
                esc(&d.case),
                esc(&d.dir.to_string_lossy().replace('\\', "/"))
            ));
        }
        h.push_str("</table>\n");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
            esc("<a href=\"x\">&'"),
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
        assert_eq!(pct(-0.1234), "-12.3 %");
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
