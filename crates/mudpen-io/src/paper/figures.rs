//! The figures of `mudpen paper`: the paper's Figs. 5-17, each overlaying the cases of its
//! study, and the records of every study with their model and predictive bands.

use anyhow::{bail, Context, Result};
use mudpen_core::stage::{Sample, SampleKind};

use super::sig;
use super::{StudyRole, FIGURE_FILES, MAX_FIGURE_POINTS};
use crate::figures::theme::SIZE_PX;
use crate::figures::{
    band_chart, line_chart, line_chart_sized, path_with_poses, poses_at_times, residual_chart,
    BandPanel, BandPoint, LineChart, PathCase, Pose, ResidualPoint, Series, Z90,
};
use crate::posterior::RecordBand;
use crate::studies::{CaseRun, Record};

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

/// The records of every study drawn with their model and predictive bands ([`band_chart`]),
/// one figure a study (in [`BAND_FIGURE_FILES`] order), one panel a quantity, one category a
/// case, in the records' order. `bands` is aligned with `recs`.
pub(crate) fn band_figures(recs: &[Record], bands: &[RecordBand]) -> Result<Vec<Figure>> {
    let mut out = Vec::new();
    for (study, file) in BAND_FIGURE_FILES {
        let rows: Vec<(&Record, &RecordBand)> = recs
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
                        band: (b.band.p05, b.band.p50, b.band.p95),
                        predictive: Some((b.predictive.p05, b.predictive.p95)),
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
        let title = format!("Study IV.{study}: model and predictive bands ({what})");
        let svg = band_chart(&title, &panels)?;
        if svg.contains("NaN") {
            bail!("figure {file} contains NaN");
        }
        out.push(Figure {
            file,
            caption: format!(
                "Study IV.{study}, {what}. Every record: the model band, the model value's \
                 p05-p95 over the posterior sample (bar; median, dot); the predictive band, \
                 p05-p95 of a published number under the error model (shaded box: the model \
                 value plus its σ and the rounding of the printed number); and the published \
                 number (cross), where the paper gives one (docs/calibration.md, \"Bands in \
                 mudpen paper\")."
            ),
            svg,
        });
    }
    Ok(out)
}

/// The posterior predictive check of each study with published numbers,
/// `figures/ppc_<study>.svg`. B (figures only) and F (numbers withheld) print no number, so they
/// have no residual and no figure.
pub const PPC_FIGURE_FILES: [(&str, &str); 4] = [
    ("A", "ppc_a.svg"),
    ("C", "ppc_c.svg"),
    ("D", "ppc_d.svg"),
    ("E", "ppc_e.svg"),
];

/// The label of a published number in its study's residual figure: the case (its legend
/// label) · the quantity.
pub(crate) fn residual_label(r: &Record) -> String {
    format!("{} · {}", legend_label(&r.case), r.quantity)
}

/// The standardised residual of every published number of a study
/// ([`RecordBand::standardised_residual`]) against the ±1.645 band ([`residual_chart`]), one
/// figure a study of [`PPC_FIGURE_FILES`], one row a published number in the records' order.
/// `bands` is aligned with `recs`.
pub(crate) fn ppc_figures(recs: &[Record], bands: &[RecordBand]) -> Result<Vec<Figure>> {
    let mut out = Vec::new();
    for (study, file) in PPC_FIGURE_FILES {
        let points: Vec<ResidualPoint> = recs
            .iter()
            .zip(bands)
            .filter(|(r, _)| r.study == study)
            .filter_map(|(r, b)| {
                b.standardised_residual().map(|residual| ResidualPoint {
                    label: residual_label(r),
                    residual,
                })
            })
            .collect();
        if points.is_empty() {
            continue;
        }
        let outside = points.iter().filter(|p| p.residual.abs() > Z90).count();
        let title = format!("Study IV.{study}: posterior predictive check");
        let svg = residual_chart(&title, &points)?;
        if svg.contains("NaN") {
            bail!("figure {file} contains NaN");
        }
        out.push(Figure {
            file,
            caption: format!(
                "Study IV.{study}: each published number's standardised residual r = \
                 (published − predictive median) / predictive sd. Under the error model r is \
                 about standard normal: 90 % of the numbers should fall in the shaded \
                 ±1.645 strip, scattered about the zero line; {outside} of {} fall outside \
                 (red triangles, value beside them). A residual far outside that no constant \
                 set of the posterior moves is structural, not noise (docs/calibration.md, \
                 \"Posterior predictive check\").",
                points.len()
            ),
            svg,
        });
    }
    Ok(out)
}

/// One rendered figure.
pub(crate) struct Figure {
    pub(crate) file: &'static str,
    pub(crate) caption: String,
    pub(crate) svg: String,
}

/// The samples drawn for a trajectory: at most [`MAX_FIGURE_POINTS`], always keeping the
/// first, the last and every event sample.
pub(crate) fn thinned(traj: &[Sample]) -> Vec<&Sample> {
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

pub(crate) fn time_series(
    label: impl Into<String>,
    run: &CaseRun,
    f: impl Fn(&Sample) -> f64,
) -> Series {
    time_series_until(label, run, f, f64::INFINITY)
}

/// The series of the samples with t ≤ `t_max_s`, thinned over that span (so a short window
/// keeps its full resolution).
pub(crate) fn time_series_until(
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
pub(crate) fn legend_label(label: &str) -> String {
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
pub(crate) fn translation_window_s(runs: &[&CaseRun]) -> f64 {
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

/// The size of each panel of a [`phase_row`], px: smaller than a single figure's 800 × 500 at
/// the same font sizes, so that the two panels side by side (1520 px) show their text at 0.9
/// of the single figures' size in a 1400 px window (the report's column is at most 90rem).
/// 760 px is about the narrowest panel whose plot (640 px) holds the widest legend, Fig. 6's
/// with its overlap note, as a browser draws it.
pub(crate) const PHASE_PANEL_PX: (u32, u32) = (760, 460);

/// One row of a figure: the translation phase (t ≤ `window_s`) on the left, the whole stage
/// on the right, same series and y quantity, each panel [`PHASE_PANEL_PX`].
pub(crate) fn phase_row(
    title: &str,
    y_label: &str,
    window_s: f64,
    series: impl Fn(f64) -> Vec<Series>,
) -> Result<String> {
    let panel =
        |title: &str, series: &[Series]| time_chart_sized(title, y_label, series, PHASE_PANEL_PX);
    beside(&[
        panel(
            &format!("{title}: translation, t ≤ {} s", sig(window_s, 2)),
            &series(window_s),
        )?,
        panel(&format!("{title}: whole stage"), &series(f64::INFINITY))?,
    ])
}

pub(crate) fn path_series(label: impl Into<String>, run: &CaseRun) -> Series {
    Series::new(
        label,
        thinned(&run.run.trajectory)
            .into_iter()
            .map(|s| (s.state.xi_m, s.state.zeta_m))
            .collect(),
    )
}

pub(crate) fn time_chart(title: &str, y_label: &str, series: &[Series]) -> Result<String> {
    time_chart_sized(title, y_label, series, SIZE_PX)
}

/// A chart of `series` against time, `size_px` (width, height).
fn time_chart_sized(
    title: &str,
    y_label: &str,
    series: &[Series],
    size_px: (u32, u32),
) -> Result<String> {
    let chart = LineChart {
        title,
        x_label: "t (s)",
        y_label,
        series,
        invert_y: false,
        equal_aspect: false,
    };
    Ok(line_chart_sized(&chart, size_px)?)
}

pub(crate) fn path_chart(title: &str, series: &[Series]) -> Result<String> {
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
pub(crate) fn per_case(runs: &[&CaseRun], f: impl Fn(&Sample) -> f64 + Copy) -> Vec<Series> {
    per_case_until(runs, f, f64::INFINITY)
}

/// [`per_case`] over t ≤ `t_max_s`.
pub(crate) fn per_case_until(
    runs: &[&CaseRun],
    f: impl Fn(&Sample) -> f64 + Copy,
    t_max_s: f64,
) -> Vec<Series> {
    runs.iter()
        .map(|r| time_series_until(legend_label(&r.case.label), r, f, t_max_s))
        .collect()
}

/// Places SVG documents side by side, left to right, in one SVG document.
pub(crate) fn beside(panels: &[String]) -> Result<String> {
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
pub(crate) fn svg_size(p: &str) -> Result<(&str, f64, f64)> {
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
pub(crate) fn stack(panels: &[String]) -> Result<String> {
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
pub(crate) fn fig5_poses(run: &CaseRun) -> Vec<Pose> {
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

/// θ of a sample, °.
fn theta(s: &Sample) -> f64 {
    s.state.theta_rad.to_degrees()
}

/// q of a sample, °/s.
fn q(s: &Sample) -> f64 {
    s.state.q_rad_s.to_degrees()
}

/// Fig. 5: the baseline's guiding motion with bit poses A1..A4.
fn fig5(base: &CaseRun, figs: &mut Vec<Figure>) -> Result<()> {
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
    Ok(())
}

/// Figs. 6, 7: geology change (B), with the unchanged baseline (A) as reference.
fn figs_b(base: &CaseRun, b: &[&CaseRun], figs: &mut Vec<Figure>) -> Result<()> {
    let mut push =
        |file: &'static str, caption: String, svg: String| figs.push(Figure { file, caption, svg });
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
        p1.extend(per_case_until(b, |s| s.forces.p1_n, t_max));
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
    qs.extend(per_case(b, q));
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
    Ok(())
}

/// Fig. 8: guiding angles (C).
fn fig_c(c: &[&CaseRun], figs: &mut Vec<Figure>) -> Result<()> {
    let mut push =
        |file: &'static str, caption: String, svg: String| figs.push(Figure { file, caption, svg });
    // Fig. 8: guiding angles (C).
    push(
        FIGURE_FILES[3],
        "Fig. 8. Deflection θ of the bit for the guiding angles π/4, π/6 and π/10 (study C)."
            .into(),
        time_chart(
            "Fig. 8  Deflection for different guiding angles (C)",
            "θ (deg)",
            &per_case(c, theta),
        )?,
    );
    Ok(())
}

/// Figs. 9-12: propulsion (D).
fn figs_d(d: &[&CaseRun], figs: &mut Vec<Figure>) -> Result<()> {
    let mut push =
        |file: &'static str, caption: String, svg: String| figs.push(Figure { file, caption, svg });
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
    let wd = translation_window_s(d);
    let speeds = stack(&[
        phase_row("Fig. 10  Horizontal speed (D)", "v_ξ (m/s)", wd, |t| {
            per_case_until(d, |s| s.v_xi_m_s, t)
        })?,
        phase_row("Fig. 10  Vertical speed (D)", "v_ζ (m/s, down)", wd, |t| {
            per_case_until(d, |s| s.v_zeta_m_s, t)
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
            &per_case(d, theta),
        )?,
    );
    push(
        FIGURE_FILES[7],
        "Fig. 12. Angular velocity q under different propulsive forces (study D).".into(),
        time_chart(
            "Fig. 12  Angular velocity, different propulsive forces (D)",
            "q (deg/s)",
            &per_case(d, q),
        )?,
    );
    Ok(())
}

/// Figs. 13, 14: geology (E).
fn figs_e(e: &[&CaseRun], figs: &mut Vec<Figure>) -> Result<()> {
    let mut push =
        |file: &'static str, caption: String, svg: String| figs.push(Figure { file, caption, svg });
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
            &per_case(e, theta),
        )?,
    );
    Ok(())
}

/// Figs. 15-17: plate area (F).
fn figs_f(f: &[&CaseRun], figs: &mut Vec<Figure>) -> Result<()> {
    let mut push =
        |file: &'static str, caption: String, svg: String| figs.push(Figure { file, caption, svg });
    // Figs. 15-17: plate area (F).
    let wf = translation_window_s(f);
    push(
        FIGURE_FILES[10],
        "Fig. 15. Soil resistance P1 (top) and blade friction P2 (bottom) for the plate \
         areas 0.00625-0.05 m² (study F; predicted, the paper's numbers are withheld); the \
         translation phase on its own time scale (left) and the whole stage (right)."
            .into(),
        stack(&[
            phase_row("Fig. 15  Soil resistance (F)", "P1 (N)", wf, |t| {
                per_case_until(f, |s| s.forces.p1_n, t)
            })?,
            phase_row("Fig. 15  Friction (F)", "P2 (N)", wf, |t| {
                per_case_until(f, |s| s.forces.p2_n, t)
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
                per_case_until(f, |s| s.state.xi_m, t)
            })?,
            phase_row("Fig. 16  Vertical position (F)", "ζ (m, down)", wf, |t| {
                per_case_until(f, |s| s.state.zeta_m, t)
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
                &per_case(f, theta),
            )?,
            time_chart(
                "Fig. 17  Angular velocity, different plate areas (F)",
                "q (deg/s)",
                &per_case(f, q),
            )?,
        ])?,
    );
    Ok(())
}

pub(crate) fn figures(runs: &[CaseRun]) -> Result<Vec<Figure>> {
    let study = |s: &str| -> Vec<&CaseRun> { runs.iter().filter(|r| r.case.study == s).collect() };
    let base = *study("A").first().context("study A has no case")?;
    let mut figs = Vec::new();
    fig5(base, &mut figs)?;
    figs_b(base, &study("B"), &mut figs)?;
    fig_c(&study("C"), &mut figs)?;
    figs_d(&study("D"), &mut figs)?;
    figs_e(&study("E"), &mut figs)?;
    figs_f(&study("F"), &mut figs)?;
    for fig in &figs {
        if fig.svg.contains("NaN") {
            bail!("figure {} contains NaN", fig.file);
        }
    }
    Ok(figs)
}
