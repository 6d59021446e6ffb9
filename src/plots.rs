//! SVG figures like the paper's, rendered with `plotters` into in-memory strings.
//!
//! This module owns the *look* of every mudpen figure and nothing else: it turns data into SVG
//! text and never touches the file system (callers write the strings). It provides
//! - [`line_chart`]: overlaid x-y series with a legend, optionally depth-down (`invert_y`) and
//!   with equal axis scales (`equal_aspect`): the building block for the paper's time-history
//!   figures (Figs. 6-8, 10-12, 14-17) and their multi-case overlays;
//! - [`path_with_poses`]: the path of G in the ξ-ζ plane with the bit's outline drawn at chosen
//!   poses, like the paper's Fig. 5 ("drill guiding motion diagram", poses A1..A4), for one or
//!   several cases (Figs. 9 and 13);
//! - [`stage_figures`]: the standard set of figures of one recorded stage.
//!
//! **Text.** plotters' SVG backend writes every text (title, axis descriptions, tick labels,
//! legend, pose labels) as an SVG `<text>` element in the generic `sans-serif` family, which the
//! viewer resolves. No font file, plotters font feature (`ttf`, `ab_glyph`) or system font is
//! needed to *produce* a figure; without those features plotters lays text out with its
//! built-in size estimate, which is all the legend box and label areas need.
//!
//! **Robustness.** Non-finite points are dropped (a line is broken where they were), empty and
//! constant series get a padded axis range, and no NaN or infinite coordinate reaches the SVG.
//! The legend goes into a corner that no curve crosses; when there is none, headroom is added
//! above the data. Failures come back as [`PlotError`]; nothing here panics on bad data.

use mudpen_core::stage::{Sample, StageRun};
use plotters::coord::types::RangedCoordf64;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters_backend::{BackendCoord, DrawingErrorKind};
use thiserror::Error;

/// Figure size, px.
const SIZE_PX: (u32, u32) = (800, 500);
/// Font family of all text; resolved by the SVG viewer.
const FONT: &str = "sans-serif";
/// Font sizes in plotters units (plotters' SVG backend writes `font-size` = size / 1.24).
const TITLE_SIZE: f64 = 27.0;
const AXIS_DESC_SIZE: f64 = 20.0;
const TICK_SIZE: f64 = 17.0;
const LEGEND_SIZE: f64 = 17.0;
const POSE_LABEL_SIZE: f64 = 18.0;
/// Legend box: inner margin and the width reserved for the line swatch, px.
const LEGEND_MARGIN_PX: u32 = 10;
const LEGEND_SWATCH_PX: u32 = 34;
/// Distance of the legend box from the plot frame, px (fixed by plotters).
const LEGEND_OFFSET_PX: f64 = 5.0;
/// Fraction of the data span added on each side of the value axes.
const PAD_FRACTION: f64 = 0.05;
/// Body length of the drawn bit as a multiple of the plate length L (schematic).
const BODY_LENGTH_PER_PLATE: f64 = 2.5;
/// Body width of the drawn bit as a multiple of the plate length L (schematic).
const BODY_WIDTH_PER_PLATE: f64 = 0.25;

/// A colour-blind-tolerant categorical palette (the "category10" set); series cycle through it.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];
const TEXT_COLOUR: RGBColor = RGBColor(20, 20, 20);
const AXIS_COLOUR: RGBColor = RGBColor(85, 85, 85);
const MESH_BOLD: RGBColor = RGBColor(220, 220, 220);
const MESH_LIGHT: RGBColor = RGBColor(242, 242, 242);
const LEGEND_BORDER: RGBColor = RGBColor(190, 190, 190);
const PLATE_COLOUR: RGBColor = RGBColor(40, 40, 40);

/// Why a figure could not be drawn.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlotError {
    /// plotters reported an error while drawing.
    #[error("figure `{figure}`: drawing failed: {message}")]
    Drawing {
        /// Title of the figure.
        figure: String,
        /// plotters' message.
        message: String,
    },
    /// A geometry parameter is out of range.
    #[error("figure `{figure}`: {name} = {value} is invalid, expected {expected}")]
    InvalidParameter {
        /// Title of the figure.
        figure: String,
        /// Parameter name, with its unit suffix.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The allowed range.
        expected: &'static str,
    },
    /// The finite data span a range too wide to represent (its width overflows f64).
    #[error("figure `{figure}`: the {axis} data range [{min}, {max}] is too wide to plot")]
    RangeTooWide {
        /// Title of the figure.
        figure: String,
        /// `"x"` or `"y"`.
        axis: &'static str,
        /// Smallest finite value.
        min: f64,
        /// Largest finite value.
        max: f64,
    },
}

/// One named curve of a [`LineChart`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text. An empty label gets no legend entry on a one-series chart and reads
    /// "series N" on a multi-series chart.
    pub label: String,
    /// (x, y) points in drawing order; non-finite points are skipped and break the line.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from a label and its points.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
        }
    }
}

/// An x-y line chart of overlaid series.
///
/// Series get distinct palette colours in order; a legend is drawn when there is more than one
/// series or any label is non-empty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineChart<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// x-axis description, with the unit, e.g. `"t (s)"`.
    pub x_label: &'a str,
    /// y-axis description, with the unit, e.g. `"θ (deg)"`.
    pub y_label: &'a str,
    /// The curves, overlaid.
    pub series: &'a [Series],
    /// Whether y grows downward (for depth-down plots such as ζ).
    pub invert_y: bool,
    /// Whether one unit has the same length on both axes (for paths).
    pub equal_aspect: bool,
}

/// Renders a [`LineChart`] as an 800 × 500 px SVG document.
///
/// ```
/// use mudpen::plots::{line_chart, LineChart, Series};
/// let s = [Series::new("", vec![(0.0, 0.0), (1.0, 2.0)])];
/// let svg = line_chart(&LineChart {
///     title: "Deflection",
///     x_label: "t (s)",
///     y_label: "θ (deg)",
///     series: &s,
///     invert_y: false,
///     equal_aspect: false,
/// })?;
/// assert!(svg.starts_with("<svg") && svg.contains("θ (deg)"));
/// # Ok::<(), mudpen::plots::PlotError>(())
/// ```
pub fn line_chart(chart: &LineChart) -> Result<String, PlotError> {
    let labels = legend_labels(chart.series.iter().map(|s| s.label.as_str()), "series");
    let mut bounds = Bounds::default();
    for s in chart.series {
        bounds.extend(s.points.iter().copied());
    }
    let paths: Vec<&[(f64, f64)]> = chart.series.iter().map(|s| s.points.as_slice()).collect();
    let labels = with_overlap_notes(labels, &paths, &bounds);
    let n = chart.series.len();
    let frame = Frame {
        title: chart.title,
        x_label: chart.x_label,
        y_label: chart.y_label,
        invert_y: chart.invert_y,
        equal_aspect: chart.equal_aspect,
        // Time-like x axes look best flush with the data; paths need room on all sides.
        pad_x: chart.equal_aspect,
        legend: labels.iter().filter(|l| !l.is_empty()).cloned().collect(),
        obstacles: chart.series.iter().map(|s| s.points.clone()).collect(),
    };
    render(&frame, bounds, |ctx| {
        for (i, (s, label)) in chart.series.iter().zip(&labels).enumerate() {
            draw_polyline(
                ctx,
                &s.points,
                label,
                PALETTE[i % PALETTE.len()],
                SeriesStyle::of(i, n),
            )?;
        }
        Ok(())
    })
}

/// A bit pose for path figures: position of G and deflection θ (the plate's path angle below
/// horizontal, α + θ, follows from the guiding angle α).
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// Horizontal position ξ of G, m.
    pub xi_m: f64,
    /// Vertical position ζ of G, m, down positive.
    pub zeta_m: f64,
    /// Deflection θ, rad; positive turns the nose downward.
    pub theta_rad: f64,
    /// Text drawn next to the outline, e.g. `"A1"`.
    pub label: String,
}

/// One case of a path figure: the path of G and the poses to outline on it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PathCase {
    /// Legend text. An empty label gets no legend entry in a one-case figure and reads
    /// "case N" in a multi-case figure.
    pub label: String,
    /// (ξ, ζ) of G in m, ζ down; non-finite points are skipped and break the line.
    pub path: Vec<(f64, f64)>,
    /// Poses to outline; poses with a non-finite field are skipped.
    pub poses: Vec<Pose>,
}

/// The path of G in the ξ-ζ plane (ζ down, axes in m, equal aspect) with the bit's outline at
/// each pose, like the paper's Fig. 5.
///
/// At each pose the bit body is drawn as a slender rectangle, 2.5 L long and 0.25 L wide, along
/// the bit axis (cos θ, sin θ) behind G, and the guiding plate as a segment of length L from G
/// along its trace (cos(α + θ), sin(α + θ)), α being the guiding angle (docs/model.md §1; the plate
/// starts at G with its centroid L/2 ahead, as the P1·L/2 lever of the moment balance implies).
/// The pose label is written beyond the plate tip, pushed further out along the plate when it
/// would overlap another label, and kept inside the plot. Cases are overlaid in palette
/// colours, with a legend when there is more than one case or a label is non-empty.
///
/// Errors: [`PlotError::InvalidParameter`] unless α is finite and L is finite and > 0.
pub fn path_with_poses(
    title: &str,
    cases: &[PathCase],
    guiding_angle_rad: f64,
    plate_length_m: f64,
) -> Result<String, PlotError> {
    if !guiding_angle_rad.is_finite() {
        return Err(PlotError::InvalidParameter {
            figure: title.to_owned(),
            name: "guiding_angle_rad",
            value: guiding_angle_rad,
            expected: "a finite angle",
        });
    }
    if !(plate_length_m.is_finite() && plate_length_m > 0.0) {
        return Err(PlotError::InvalidParameter {
            figure: title.to_owned(),
            name: "plate_length_m",
            value: plate_length_m,
            expected: "a finite length > 0 m",
        });
    }
    let labels = legend_labels(cases.iter().map(|c| c.label.as_str()), "case");
    let n = cases.len();
    let outlines: Vec<Vec<Outline>> = cases
        .iter()
        .map(|c| {
            c.poses
                .iter()
                .filter_map(|p| Outline::new(p, guiding_angle_rad, plate_length_m))
                .collect()
        })
        .collect();
    let mut bounds = Bounds::default();
    let mut obstacles = Vec::new();
    for (case, outs) in cases.iter().zip(&outlines) {
        bounds.extend(case.path.iter().copied());
        obstacles.push(case.path.clone());
        for o in outs {
            bounds.extend(o.ring());
            bounds.extend([o.plate[1], o.label_at]);
            obstacles.push(o.ring().to_vec());
            obstacles.push(vec![o.plate[0], o.plate[1], o.label_at]);
        }
    }
    let paths: Vec<&[(f64, f64)]> = cases.iter().map(|c| c.path.as_slice()).collect();
    let labels = with_overlap_notes(labels, &paths, &bounds);
    let frame = Frame {
        title,
        x_label: "ξ (m)",
        y_label: "ζ (m, down)",
        invert_y: true,
        equal_aspect: true,
        pad_x: true,
        legend: labels.iter().filter(|l| !l.is_empty()).cloned().collect(),
        obstacles,
    };
    render(&frame, bounds, |ctx| {
        for (i, outs) in outlines.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            for o in outs {
                let body = o.ring();
                ctx.draw_series(std::iter::once(Polygon::new(
                    body[..4].to_vec(),
                    colour.mix(0.10).filled(),
                )))?;
                ctx.draw_series(std::iter::once(PathElement::new(
                    body.to_vec(),
                    colour.stroke_width(1),
                )))?;
                ctx.draw_series(std::iter::once(PathElement::new(
                    o.plate.to_vec(),
                    PLATE_COLOUR.stroke_width(3),
                )))?;
            }
        }
        for (i, (case, label)) in cases.iter().zip(&labels).enumerate() {
            draw_polyline(
                ctx,
                &case.path,
                label,
                PALETTE[i % PALETTE.len()],
                SeriesStyle::of(i, n),
            )?;
        }
        for (i, outs) in outlines.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            ctx.draw_series(outs.iter().map(|o| Circle::new(o.g, 3, colour.filled())))?;
        }
        draw_pose_labels(ctx, &outlines)
    })
}

/// The standard figures of one recorded stage, as `(file name, svg)` pairs, in this order:
/// - `path.svg`: [`path_with_poses`] with 4 poses evenly spread in time, labelled A1..A4
///   (the paper's Fig. 5);
/// - `deflection.svg`: θ in degrees against t;
/// - `angular_velocity.svg`: q in deg/s against t;
/// - `speeds.svg`: v_ξ and v_ζ in m/s against t;
/// - `resistances.svg`: P1..P5 in N against t;
/// - `pipe_torque.svg`: M in N·m against t.
///
/// An empty trajectory gives empty (but valid) figures. Errors as [`path_with_poses`].
pub fn stage_figures(
    run: &StageRun,
    guiding_angle_rad: f64,
    plate_length_m: f64,
) -> Result<Vec<(String, String)>, PlotError> {
    let traj = &run.trajectory;
    let path_case = PathCase {
        label: String::new(),
        path: traj
            .iter()
            .map(|s| (s.state.xi_m, s.state.zeta_m))
            .collect(),
        poses: poses_at_times(traj, &even_times(traj, 4)),
    };
    let path_title = if guiding_angle_rad.is_finite() {
        format!(
            "Guiding motion of the bit (α = {:.1}°)",
            guiding_angle_rad.to_degrees()
        )
    } else {
        "Guiding motion of the bit".to_owned()
    };
    let path = path_with_poses(&path_title, &[path_case], guiding_angle_rad, plate_length_m)?;

    let series = |label: &str, f: fn(&Sample) -> f64| Series {
        label: label.to_owned(),
        points: traj.iter().map(|s| (s.t_s, f(s))).collect(),
    };
    let time_chart = |title: &str, y_label: &str, series: &[Series]| {
        line_chart(&LineChart {
            title,
            x_label: "t (s)",
            y_label,
            series,
            invert_y: false,
            equal_aspect: false,
        })
    };
    let deflection = time_chart(
        "Deflection of the bit",
        "θ (deg)",
        &[series("", |s| s.state.theta_rad.to_degrees())],
    )?;
    let angular_velocity = time_chart(
        "Angular velocity of the bit",
        "q (deg/s)",
        &[series("", |s| s.state.q_rad_s.to_degrees())],
    )?;
    let speeds = time_chart(
        "Speed of the bit",
        "speed (m/s)",
        &[
            series("v_ξ (horizontal)", |s| s.v_xi_m_s),
            series("v_ζ (vertical, down)", |s| s.v_zeta_m_s),
        ],
    )?;
    let resistances = time_chart(
        "Soil resistances",
        "force (N)",
        &[
            series("P1 plate face", |s| s.forces.p1_n),
            series("P2 blade friction", |s| s.forces.p2_n),
            series("P3 blade edge", |s| s.forces.p3_n),
            series("P4 translational compaction", |s| s.forces.p4_n),
            series("P5 rotational compaction", |s| s.forces.p5_n),
        ],
    )?;
    let pipe_torque = time_chart(
        "Drill-pipe torque",
        "M (N·m)",
        &[series("", |s| s.pipe_torque_n_m)],
    )?;
    Ok(vec![
        ("path.svg".to_owned(), path),
        ("deflection.svg".to_owned(), deflection),
        ("angular_velocity.svg".to_owned(), angular_velocity),
        ("speeds.svg".to_owned(), speeds),
        ("resistances.svg".to_owned(), resistances),
        ("pipe_torque.svg".to_owned(), pipe_torque),
    ])
}

/// Legend texts: labels as given on a one-item figure, `"{fallback} N"` for empty labels when
/// there are several items.
fn legend_labels<'a>(
    labels: impl ExactSizeIterator<Item = &'a str>,
    fallback: &str,
) -> Vec<String> {
    let several = labels.len() > 1;
    labels
        .enumerate()
        .map(|(i, l)| {
            if l.is_empty() && several {
                format!("{fallback} {}", i + 1)
            } else {
                l.to_owned()
            }
        })
        .collect()
}

/// `n` times evenly spaced from the first to the last finite sample time.
fn even_times(traj: &[Sample], n: usize) -> Vec<f64> {
    let mut finite = traj.iter().map(|s| s.t_s).filter(|t| t.is_finite());
    let Some(t0) = finite.next() else {
        return Vec::new();
    };
    let t1 = finite.next_back().unwrap_or(t0);
    (0..n)
        .map(|k| {
            if n > 1 {
                t0 + (t1 - t0) * k as f64 / (n - 1) as f64
            } else {
                t0
            }
        })
        .collect()
}

/// The bit drawn at the sample nearest to each of `times` (finite sample times only, each
/// sample once), labelled A1, A2, ... in order.
pub(crate) fn poses_at_times(traj: &[Sample], times: &[f64]) -> Vec<Pose> {
    let mut picked: Vec<usize> = Vec::with_capacity(times.len());
    for &t in times {
        let nearest = (0..traj.len())
            .filter(|&i| traj[i].t_s.is_finite())
            .min_by(|&a, &b| (traj[a].t_s - t).abs().total_cmp(&(traj[b].t_s - t).abs()));
        if let Some(i) = nearest {
            if !picked.contains(&i) {
                picked.push(i);
            }
        }
    }
    picked
        .into_iter()
        .enumerate()
        .map(|(k, i)| Pose {
            xi_m: traj[i].state.xi_m,
            zeta_m: traj[i].state.zeta_m,
            theta_rad: traj[i].state.theta_rad,
            label: format!("A{}", k + 1),
        })
        .collect()
}

/// The drawn geometry of one pose, in (ξ, ζ) data coordinates.
struct Outline {
    /// G.
    g: (f64, f64),
    /// Body corners: rear-upper, front-upper, front-lower, rear-lower ("upper" for θ = 0).
    body: [(f64, f64); 4],
    /// Plate trace from G to its tip.
    plate: [(f64, f64); 2],
    label: String,
    /// A little beyond the plate tip: room kept in the axis range for the label.
    label_at: (f64, f64),
}

impl Outline {
    /// `None` when the pose has a non-finite field.
    fn new(p: &Pose, alpha: f64, plate_length: f64) -> Option<Self> {
        if !(p.xi_m.is_finite() && p.zeta_m.is_finite() && p.theta_rad.is_finite()) {
            return None;
        }
        let g = (p.xi_m, p.zeta_m);
        let (s, c) = p.theta_rad.sin_cos();
        let at =
            |along: f64, across: f64| (g.0 + along * c - across * s, g.1 + along * s + across * c);
        let len = BODY_LENGTH_PER_PLATE * plate_length;
        let half_w = 0.5 * BODY_WIDTH_PER_PLATE * plate_length;
        let body = [
            at(-len, -half_w),
            at(0.0, -half_w),
            at(0.0, half_w),
            at(-len, half_w),
        ];
        let (ps, pc) = (alpha + p.theta_rad).sin_cos();
        let tip = (g.0 + plate_length * pc, g.1 + plate_length * ps);
        let gap = 0.1 * plate_length;
        Some(Self {
            g,
            body,
            plate: [g, tip],
            label: p.label.clone(),
            label_at: (tip.0 + gap * pc, tip.1 + gap * ps),
        })
    }

    /// The body outline, closed.
    fn ring(&self) -> [(f64, f64); 5] {
        let b = self.body;
        [b[0], b[1], b[2], b[3], b[0]]
    }
}

/// Draws the pose labels just beyond the plate tips, along the plate trace. A label that would
/// overlap one already placed is pushed further out (with a thin leader line to its tip), and
/// every label is kept inside the plotting area.
fn draw_pose_labels(ctx: &mut Ctx<'_, '_>, outlines: &[Vec<Outline>]) -> DrawResult {
    const GAP_PX: f64 = 4.0;
    let area = ctx.plotting_area().strip_coord_spec();
    let base = area.get_base_pixel();
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (f64::from(w), f64::from(h));
    let font_px = POSE_LABEL_SIZE / 1.24;
    let half_h = 0.5 * font_px + 1.0;
    let mut placed: Vec<(f64, f64, f64)> = Vec::new(); // centre x, centre y, half width, px
    for (i, outs) in outlines.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let style = TextStyle::from((FONT, POSE_LABEL_SIZE).into_font())
            .color(&colour)
            .pos(Pos::new(HPos::Center, VPos::Center));
        for o in outs.iter().filter(|o| !o.label.is_empty()) {
            let px = |p: (f64, f64)| {
                let (x, y) = ctx.backend_coord(&p);
                (f64::from(x - base.0), f64::from(y - base.1))
            };
            let (root, tip) = (px(o.plate[0]), px(o.plate[1]));
            let (dx, dy) = (tip.0 - root.0, tip.1 - root.1);
            let norm = dx.hypot(dy);
            let dir = if norm > 0.5 {
                (dx / norm, dy / norm)
            } else {
                (0.0, 1.0)
            };
            let half_w = 0.35 * font_px * o.label.chars().count() as f64 + 2.0;
            // Distance from the label centre to its box edge along `dir`.
            let to_edge = (half_w / dir.0.abs().max(1e-9)).min(half_h / dir.1.abs().max(1e-9));
            let along = |d: f64| (tip.0 + d * dir.0, tip.1 + d * dir.1);
            let inside = |(x, y): (f64, f64)| {
                (
                    x.clamp(half_w + 2.0, (w - half_w - 2.0).max(half_w + 2.0)),
                    y.clamp(half_h + 2.0, (h - half_h - 2.0).max(half_h + 2.0)),
                )
            };
            let clashes = |(x, y): (f64, f64)| {
                placed.iter().any(|&(px, py, pw)| {
                    (x - px).abs() < half_w + pw && (y - py).abs() < 2.0 * half_h
                })
            };
            let mut d = to_edge + GAP_PX;
            let mut at = inside(along(d));
            for _ in 0..60 {
                if !clashes(at) {
                    break;
                }
                d += 3.0;
                at = inside(along(d));
            }
            placed.push((at.0, at.1, half_w));
            if d > to_edge + GAP_PX {
                let end = (at.0 - to_edge * dir.0, at.1 - to_edge * dir.1);
                area.draw(&PathElement::new(
                    vec![
                        (tip.0.round() as i32, tip.1.round() as i32),
                        (end.0.round() as i32, end.1.round() as i32),
                    ],
                    colour.mix(0.6).stroke_width(1),
                ))?;
            }
            // A translucent white backing keeps the label legible over outlines.
            let corner = |sx: f64, sy: f64| {
                (
                    (at.0 + sx * (half_w - 1.0)).round() as i32,
                    (at.1 + sy * half_h).round() as i32,
                )
            };
            area.draw(&Rectangle::new(
                [corner(-1.0, -1.0), corner(1.0, 1.0)],
                WHITE.mix(0.75).filled(),
            ))?;
            area.draw_text(&o.label, &style, (at.0.round() as i32, at.1.round() as i32))?;
        }
    }
    Ok(())
}

/// Titles, axis options and legend of a figure.
struct Frame<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    invert_y: bool,
    equal_aspect: bool,
    pad_x: bool,
    /// Legend entries in series order; empty: no legend.
    legend: Vec<String>,
    /// Polylines (data coordinates) the legend box must not cover.
    obstacles: Vec<Vec<(f64, f64)>>,
}

/// The finite data extent seen so far.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Bounds {
    x: Option<(f64, f64)>,
    y: Option<(f64, f64)>,
}

impl Bounds {
    /// Adds the finite points; a point with a non-finite coordinate is ignored entirely.
    fn extend(&mut self, points: impl IntoIterator<Item = (f64, f64)>) {
        for (x, y) in points {
            if x.is_finite() && y.is_finite() {
                self.x = Some(self.x.map_or((x, x), |(a, b)| (a.min(x), b.max(x))));
                self.y = Some(self.y.map_or((y, y), |(a, b)| (a.min(y), b.max(y))));
            }
        }
    }

    /// The data spans (x, y), 1 where a span is empty or zero.
    fn spans(&self) -> (f64, f64) {
        let span = |r: Option<(f64, f64)>| {
            r.map(|(a, b)| b - a)
                .filter(|w| w.is_finite() && *w > 0.0)
                .unwrap_or(1.0)
        };
        (span(self.x), span(self.y))
    }
}

/// Axis ranges (min < max, both finite) ready for plotters.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ranges {
    x: (f64, f64),
    y: (f64, f64),
}

/// Widens a degenerate (empty or zero-width) range and adds `pad` of the span on each side.
fn axis_range(
    figure: &str,
    axis: &'static str,
    data: Option<(f64, f64)>,
    pad: f64,
) -> Result<(f64, f64), PlotError> {
    let Some((lo, hi)) = data else {
        return Ok((0.0, 1.0));
    };
    let span = hi - lo;
    let mag = lo.abs().max(hi.abs());
    let (lo2, hi2) = if span <= 1e-9 * mag || span == 0.0 {
        let half = if mag > 0.0 { 0.05 * mag } else { 1.0 };
        (lo - half, hi + half)
    } else {
        (lo - pad * span, hi + pad * span)
    };
    if lo2.is_finite() && hi2.is_finite() && (hi2 - lo2).is_finite() && hi2 > lo2 {
        Ok((lo2, hi2))
    } else {
        Err(PlotError::RangeTooWide {
            figure: figure.to_owned(),
            axis,
            min: lo,
            max: hi,
        })
    }
}

/// Grows one of the ranges about its centre so that a data unit has the same pixel length on
/// both axes of a `plot_px` plotting area.
fn equalize(r: Ranges, plot_px: (u32, u32)) -> Ranges {
    let (w, h) = (f64::from(plot_px.0.max(1)), f64::from(plot_px.1.max(1)));
    let per_px = ((r.x.1 - r.x.0) / w).max((r.y.1 - r.y.0) / h);
    let grow = |(lo, hi): (f64, f64), span: f64| {
        let c = 0.5 * (lo + hi);
        let (a, b) = (c - 0.5 * span, c + 0.5 * span);
        if a.is_finite() && b.is_finite() && b > a {
            (a.min(lo), b.max(hi))
        } else {
            (lo, hi)
        }
    };
    Ranges {
        x: grow(r.x, per_px * w),
        y: grow(r.y, per_px * h),
    }
}

/// Formats a tick value with a precision suited to the axis span.
fn tick_label(v: f64, span: f64) -> String {
    let step = span / 10.0;
    if !(v.is_finite() && step.is_finite() && step > 0.0) {
        return String::new();
    }
    let zero_like = |s: &str| {
        s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
    };
    let mag = v.abs().max(span);
    if !(1e-3..1e6).contains(&mag) {
        if v.abs() < 1e-3 * step {
            return "0".to_owned();
        }
        let decimals =
            (v.abs().log10().floor() - step.log10().floor() + 1.0).clamp(0.0, 6.0) as usize;
        return format!("{v:.decimals$e}");
    }
    let decimals = ((-step.log10()).ceil().max(0.0) as usize).min(8);
    let s = format!("{v:.decimals$}");
    if zero_like(&s) {
        s.trim_start_matches('-').to_owned()
    } else {
        s
    }
}

/// The plotting-area pixel box of a legend of `size_px` in `corner` (0 UR, 1 UL, 2 LR, 3 LL).
fn legend_box(corner: usize, size_px: (f64, f64), plot_px: (f64, f64)) -> [f64; 4] {
    let x0 = if corner % 2 == 0 {
        plot_px.0 - size_px.0 - LEGEND_OFFSET_PX
    } else {
        LEGEND_OFFSET_PX
    };
    let y0 = if corner < 2 {
        LEGEND_OFFSET_PX
    } else {
        plot_px.1 - size_px.1 - LEGEND_OFFSET_PX
    };
    [x0, y0, x0 + size_px.0, y0 + size_px.1]
}

/// Samples of the obstacle polylines, in plotting-area pixels, that fall in each legend corner
/// box (0 UR, 1 UL, 2 LR, 3 LL), with a few pixels of clearance.
fn corner_hits(frame: &Frame, r: &Ranges, plot_px: (f64, f64), size_px: (f64, f64)) -> [usize; 4] {
    const CLEARANCE_PX: f64 = 6.0;
    let boxes: Vec<[f64; 4]> = (0..4).map(|c| legend_box(c, size_px, plot_px)).collect();
    let to_px = |(x, y): (f64, f64)| {
        let u = (x - r.x.0) / (r.x.1 - r.x.0);
        let v = (y - r.y.0) / (r.y.1 - r.y.0);
        (
            u * plot_px.0,
            if frame.invert_y { v } else { 1.0 - v } * plot_px.1,
        )
    };
    let mut hits = [0usize; 4];
    let mut hit = |(px, py): (f64, f64)| {
        for (h, b) in hits.iter_mut().zip(&boxes) {
            let inside = px > b[0] - CLEARANCE_PX
                && px < b[2] + CLEARANCE_PX
                && py > b[1] - CLEARANCE_PX
                && py < b[3] + CLEARANCE_PX;
            *h += usize::from(inside);
        }
    };
    for line in &frame.obstacles {
        for run in line.split(|(x, y)| !(x.is_finite() && y.is_finite())) {
            if let [only] = run {
                hit(to_px(*only));
            }
            for pair in run.windows(2) {
                let (a, b) = (to_px(pair[0]), to_px(pair[1]));
                let n = ((b.0 - a.0).hypot(b.1 - a.1) / 3.0)
                    .ceil()
                    .clamp(1.0, 2000.0) as usize;
                for k in 0..=n {
                    let f = k as f64 / n as f64;
                    hit((a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1)));
                }
            }
        }
    }
    hits
}

/// The legend text style.
fn legend_style() -> TextStyle<'static> {
    (FONT, LEGEND_SIZE).into_font().color(&TEXT_COLOUR)
}

/// The legend box size, px, as plotters will lay it out.
fn legend_size_px(labels: &[String]) -> (f64, f64) {
    let style = legend_style();
    let mut text = MultiLineText::<(i32, i32), &str>::new((0, 0), &style);
    for l in labels {
        text.push_line(l.as_str());
    }
    let lines = labels.len() as i32;
    let (w, h) = text.estimate_dimension().unwrap_or((200, 20 * lines));
    let m = 2 * LEGEND_MARGIN_PX as i32;
    (f64::from(w + LEGEND_SWATCH_PX as i32 + m), f64::from(h + m))
}

type Ctx<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;

/// How a series is told apart from the others of its figure besides its colour: a dash
/// pattern and a marker shape, so that curves drawn on top of each other stay visible (and
/// readable in grey). The first series of a figure is solid; a figure with one series has no
/// markers.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SeriesStyle {
    /// (dash, gap) lengths in px; `None` is a solid line.
    dash: Option<(u32, u32)>,
    /// Marker shape, `None` for no markers.
    marker: Option<MarkerShape>,
    /// Where along the curve the first marker sits, as a fraction of the marker spacing, so
    /// that the markers of coinciding curves do not cover each other.
    phase: f64,
}

/// Marker shapes, in the order the series of a figure take them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum MarkerShape {
    Circle,
    Triangle,
    Square,
    Cross,
    Diamond,
}

/// Dash patterns, in the order the series of a figure take them.
const DASHES: [Option<(u32, u32)>; 5] = [
    None,
    Some((10, 5)),
    Some((3, 4)),
    Some((16, 5)),
    Some((7, 3)),
];
const MARKERS: [MarkerShape; 5] = [
    MarkerShape::Circle,
    MarkerShape::Triangle,
    MarkerShape::Square,
    MarkerShape::Cross,
    MarkerShape::Diamond,
];
/// Markers per curve, spread evenly along its length on screen.
const MARKERS_PER_SERIES: usize = 8;
/// Marker half-size, px.
const MARKER_PX: i32 = 4;

impl SeriesStyle {
    /// The style of series `i` of `n`.
    fn of(i: usize, n: usize) -> Self {
        if n <= 1 {
            return Self {
                dash: None,
                marker: None,
                phase: 0.0,
            };
        }
        Self {
            dash: DASHES[i % DASHES.len()],
            marker: Some(MARKERS[i % MARKERS.len()]),
            phase: (i as f64 + 0.5) / n as f64,
        }
    }
}

/// Draws a marker centred on `(x, y)` (backend pixels).
fn draw_marker<DB: DrawingBackend>(
    backend: &mut DB,
    (x, y): BackendCoord,
    shape: MarkerShape,
    colour: RGBColor,
) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
    let r = MARKER_PX;
    let line = colour.stroke_width(2);
    let fill = colour.filled();
    match shape {
        MarkerShape::Circle => backend.draw_circle((x, y), r as u32, &line, false),
        MarkerShape::Square => backend.draw_rect((x - r, y - r), (x + r, y + r), &fill, true),
        MarkerShape::Triangle => backend.fill_polygon(
            vec![(x, y - r - 1), (x + r + 1, y + r), (x - r - 1, y + r)],
            &fill,
        ),
        MarkerShape::Diamond => backend.fill_polygon(
            vec![
                (x, y - r - 1),
                (x + r + 1, y),
                (x, y + r + 1),
                (x - r - 1, y),
            ],
            &fill,
        ),
        MarkerShape::Cross => {
            backend.draw_line((x - r, y - r), (x + r, y + r), &line)?;
            backend.draw_line((x - r, y + r), (x + r, y - r), &line)
        }
    }
}

/// A marker at a data point.
struct Marker {
    at: (f64, f64),
    shape: MarkerShape,
    colour: RGBColor,
}

impl<'a> PointCollection<'a, (f64, f64)> for &'a Marker {
    type Point = &'a (f64, f64);
    type IntoIter = std::iter::Once<&'a (f64, f64)>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<DB: DrawingBackend> Drawable<DB> for Marker {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut pos: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        match pos.next() {
            Some(c) => draw_marker(backend, c, self.shape, self.colour),
            None => Ok(()),
        }
    }
}

/// The legend swatch of a series: its line, with its dash pattern, and its marker.
struct Swatch {
    at: BackendCoord,
    style: SeriesStyle,
    colour: RGBColor,
}

impl<'a> PointCollection<'a, BackendCoord> for &'a Swatch {
    type Point = &'a BackendCoord;
    type IntoIter = std::iter::Once<&'a BackendCoord>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<DB: DrawingBackend> Drawable<DB> for Swatch {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut pos: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = pos.next() else {
            return Ok(());
        };
        let len = LEGEND_SWATCH_PX as i32 - 8;
        let line = self.colour.stroke_width(2);
        match self.style.dash {
            None => backend.draw_line((x, y), (x + len, y), &line)?,
            Some((dash, gap)) => {
                let (dash, gap) = (dash.max(1) as i32, gap as i32);
                let mut a = 0;
                while a < len {
                    backend.draw_line((x + a, y), (x + (a + dash).min(len), y), &line)?;
                    a += dash + gap;
                }
            }
        }
        if let Some(shape) = self.style.marker {
            draw_marker(backend, (x + len / 2, y), shape, self.colour)?;
        }
        Ok(())
    }
}

/// Indices of `MARKERS_PER_SERIES` points spread evenly along the polyline's length, measured
/// in units of the axis spans (so, on screen, up to the aspect ratio), shifted by `phase`.
fn marker_points(points: &[(f64, f64)], spans: (f64, f64), phase: f64) -> Vec<(f64, f64)> {
    along_length(points, spans, phase, MARKERS_PER_SERIES)
}

/// `count` points spread evenly along the polyline's length (in units of the axis spans),
/// shifted by `phase` of the spacing; each is the first vertex at or past its arc length.
fn along_length(
    points: &[(f64, f64)],
    spans: (f64, f64),
    phase: f64,
    count: usize,
) -> Vec<(f64, f64)> {
    let finite: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    let (sx, sy) = (
        spans.0.max(f64::MIN_POSITIVE),
        spans.1.max(f64::MIN_POSITIVE),
    );
    let mut cum = Vec::with_capacity(finite.len());
    let mut total = 0.0;
    for (k, p) in finite.iter().enumerate() {
        if k > 0 {
            let q = finite[k - 1];
            total += ((p.0 - q.0) / sx).hypot((p.1 - q.1) / sy);
        }
        cum.push(total);
    }
    if finite.is_empty() || !(total.is_finite() && total > 0.0) {
        return finite.first().copied().into_iter().collect();
    }
    let step = total / count as f64;
    let mut out = Vec::with_capacity(count);
    let mut k = 0;
    for m in 0..count {
        let target = (m as f64 + phase) * step;
        while k + 1 < cum.len() && cum[k] < target {
            k += 1;
        }
        out.push(finite[k]);
    }
    out
}

/// Distance from `p` to the polyline `line`, in units of the axis spans.
fn distance_to_polyline(p: (f64, f64), line: &[(f64, f64)], spans: (f64, f64)) -> f64 {
    let (sx, sy) = (
        spans.0.max(f64::MIN_POSITIVE),
        spans.1.max(f64::MIN_POSITIVE),
    );
    let n = |(x, y): (f64, f64)| (x / sx, y / sy);
    let p = n(p);
    let mut best = f64::INFINITY;
    let mut prev: Option<(f64, f64)> = None;
    for &q in line {
        if !(q.0.is_finite() && q.1.is_finite()) {
            prev = None;
            continue;
        }
        let b = n(q);
        let d = match prev {
            None => (p.0 - b.0).hypot(p.1 - b.1),
            Some(a) => {
                let (dx, dy) = (b.0 - a.0, b.1 - a.1);
                let len2 = dx * dx + dy * dy;
                let t = if len2 > 0.0 {
                    (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
            }
        };
        best = best.min(d);
        prev = Some(b);
    }
    best
}

/// A curve counts as lying on another when this fraction of its points is within
/// [`OVERLAP_TOLERANCE`] of it.
const OVERLAP_FRACTION: f64 = 0.95;
/// Distance, in units of the axis spans, under which a point lies on a curve (about 2 px).
const OVERLAP_TOLERANCE: f64 = 0.004;

/// Appends a note to the label of every curve drawn on top of another over its whole length,
/// so that the legend says why a case seems to be missing: "(coincides with X)" when the two
/// lie on each other (on the later of the two), "(lies on X)" when this one is a part of X.
fn with_overlap_notes(
    labels: Vec<String>,
    paths: &[&[(f64, f64)]],
    bounds: &Bounds,
) -> Vec<String> {
    let spans = bounds.spans();
    let n = paths.len();
    if n < 2 || labels.iter().any(String::is_empty) {
        return labels;
    }
    // 200 points of each curve, evenly along its length on screen (so that a long flat tail
    // that every case shares does not make them "coincide")
    let samples: Vec<Vec<(f64, f64)>> = paths
        .iter()
        .map(|p| along_length(p, spans, 0.5, 200))
        .collect();
    let lies_on = |j: usize, i: usize| -> bool {
        let sample = &samples[j];
        if i == j || sample.len() < 2 {
            return false;
        }
        let near = sample
            .iter()
            .filter(|&&p| distance_to_polyline(p, paths[i], spans) <= OVERLAP_TOLERANCE)
            .count();
        near as f64 >= OVERLAP_FRACTION * sample.len() as f64
    };
    let on: Vec<Vec<bool>> = (0..n)
        .map(|j| (0..n).map(|i| lies_on(j, i)).collect())
        .collect();
    // a note names the other curve by its label's head, before any parenthesis
    let short: Vec<&str> = labels
        .iter()
        .map(|l| l.split(" (").next().unwrap_or(l).trim())
        .collect();
    (0..n)
        .map(|j| {
            let coincides: Vec<&str> = (0..j)
                .filter(|&i| on[j][i] && on[i][j])
                .map(|i| short[i])
                .collect();
            let part_of: Vec<&str> = (0..n)
                .filter(|&i| on[j][i] && !on[i][j])
                .map(|i| short[i])
                .collect();
            let mut label = labels[j].clone();
            if !coincides.is_empty() {
                label.push_str(&format!(" (coincides with {})", coincides.join(", ")));
            }
            if !part_of.is_empty() {
                label.push_str(&format!(" (lies on {})", part_of.join(", ")));
            }
            label
        })
        .collect()
}

/// Draws one series as lines broken at non-finite points, in its dash pattern, with its
/// markers; isolated points become dots. The first drawn piece carries the legend entry (also
/// when the series has no finite point).
fn draw_polyline(
    ctx: &mut Ctx<'_, '_>,
    points: &[(f64, f64)],
    label: &str,
    colour: RGBColor,
    style: SeriesStyle,
) -> DrawResult {
    let swatch = move |at: BackendCoord| Swatch { at, style, colour };
    let mut labelled = label.is_empty();
    for run in points.split(|(x, y)| !(x.is_finite() && y.is_finite())) {
        let anno = match (run, style.dash) {
            ([], _) => continue,
            ([only], _) => {
                ctx.draw_series(std::iter::once(Circle::new(*only, 2, colour.filled())))?
            }
            (_, None) => {
                ctx.draw_series(LineSeries::new(run.iter().copied(), colour.stroke_width(2)))?
            }
            (_, Some((dash, gap))) => ctx.draw_series(DashedLineSeries::new(
                run.iter().copied(),
                dash,
                gap,
                colour.stroke_width(2),
            ))?,
        };
        if !labelled {
            anno.label(label).legend(swatch);
            labelled = true;
        }
    }
    if !labelled {
        ctx.draw_series(LineSeries::new(std::iter::empty(), colour.stroke_width(2)))?
            .label(label)
            .legend(swatch);
    }
    if let Some(shape) = style.marker {
        let (xr, yr) = (ctx.x_range(), ctx.y_range());
        let spans = ((xr.end - xr.start).abs(), (yr.end - yr.start).abs());
        let at = marker_points(points, spans, style.phase);
        ctx.draw_series(at.into_iter().map(|at| Marker { at, shape, colour }))?;
    }
    Ok(())
}

/// Lays out the figure (title, mesh, axes), lets `draw` add the content, adds the legend and a
/// frame, and returns the SVG text.
fn render<F>(frame: &Frame, bounds: Bounds, draw: F) -> Result<String, PlotError>
where
    F: FnOnce(&mut Ctx<'_, '_>) -> DrawResult,
{
    let figure = frame.title;
    let err = |e: DrawingAreaErrorKind<std::io::Error>| PlotError::Drawing {
        figure: figure.to_owned(),
        message: e.to_string(),
    };
    let mut ranges = Ranges {
        x: axis_range(
            figure,
            "x",
            bounds.x,
            if frame.pad_x { PAD_FRACTION } else { 0.0 },
        )?,
        y: axis_range(figure, "y", bounds.y, PAD_FRACTION)?,
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE_PX).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let area = root
            .margin(8, 0, 0, 0)
            .titled(
                frame.title,
                (FONT, TITLE_SIZE).into_font().color(&TEXT_COLOUR),
            )
            .map_err(err)?;
        let builder = || {
            let mut b = ChartBuilder::on(&area);
            b.margin_top(8)
                .margin_bottom(8)
                .margin_left(10)
                .margin_right(30)
                .x_label_area_size(56)
                .y_label_area_size(80);
            b
        };
        // Building only splits the area; the probe draws nothing.
        let plot_px = builder()
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)
            .map_err(err)?
            .plotting_area()
            .dim_in_pixel();
        if frame.equal_aspect {
            ranges = equalize(ranges, plot_px);
        }
        let legend_pos = if frame.legend.is_empty() {
            None
        } else {
            let plot = (f64::from(plot_px.0), f64::from(plot_px.1));
            let size = legend_size_px(&frame.legend);
            let hits = corner_hits(frame, &ranges, plot, size);
            let free = (0..4).find(|&c| hits[c] == 0);
            if free.is_none() {
                // Headroom: stretch the range at the screen top so that the data clears the box.
                let f = ((size.1 + 2.0 * LEGEND_OFFSET_PX + 6.0) / plot.1).clamp(0.0, 0.6);
                let span = (ranges.y.1 - ranges.y.0) / (1.0 - f);
                if frame.invert_y {
                    ranges.y.0 = ranges.y.1 - span;
                } else {
                    ranges.y.1 = ranges.y.0 + span;
                }
                if frame.equal_aspect {
                    ranges = equalize(ranges, plot_px);
                }
            }
            Some(match free {
                Some(1) => SeriesLabelPosition::UpperLeft,
                Some(2) => SeriesLabelPosition::LowerRight,
                Some(3) => SeriesLabelPosition::LowerLeft,
                _ => SeriesLabelPosition::UpperRight,
            })
        };
        let y_range = if frame.invert_y {
            ranges.y.1..ranges.y.0
        } else {
            ranges.y.0..ranges.y.1
        };
        let mut ctx = builder()
            .build_cartesian_2d(ranges.x.0..ranges.x.1, y_range)
            .map_err(err)?;
        let (x_span, y_span) = (ranges.x.1 - ranges.x.0, ranges.y.1 - ranges.y.0);
        let fx = move |v: &f64| tick_label(*v, x_span);
        let fy = move |v: &f64| tick_label(*v, y_span);
        ctx.configure_mesh()
            .bold_line_style(MESH_BOLD.stroke_width(1))
            .light_line_style(MESH_LIGHT.stroke_width(1))
            .max_light_lines(2)
            .axis_style(AXIS_COLOUR.stroke_width(1))
            .x_labels(10)
            .y_labels(8)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style((FONT, TICK_SIZE).into_font().color(&AXIS_COLOUR))
            .axis_desc_style((FONT, AXIS_DESC_SIZE).into_font().color(&TEXT_COLOUR))
            .x_desc(frame.x_label)
            .y_desc(frame.y_label)
            .draw()
            .map_err(err)?;
        draw(&mut ctx).map_err(err)?;
        if let Some(pos) = legend_pos {
            ctx.configure_series_labels()
                .position(pos)
                .margin(LEGEND_MARGIN_PX)
                .legend_area_size(LEGEND_SWATCH_PX)
                .label_font(legend_style())
                .background_style(WHITE.mix(0.92))
                .border_style(LEGEND_BORDER.stroke_width(1))
                .draw()
                .map_err(err)?;
        }
        let (xr, yr) = (ctx.x_range(), ctx.y_range());
        ctx.plotting_area()
            .draw(&Rectangle::new(
                [(xr.start, yr.start), (xr.end, yr.end)],
                AXIS_COLOUR.stroke_width(1),
            ))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_chart_draws_bars_and_paper_crosses_and_drops_non_finite_values() {
        let point = |label: &str, band: (f64, f64, f64), paper: Option<f64>| BandPoint {
            label: label.into(),
            band,
            paper,
        };
        let panels = [
            BandPanel {
                y_label: "X (m)".into(),
                points: vec![
                    point("case one", (0.1, 0.12, 0.13), Some(0.125)),
                    point("case two", (f64::NAN, 0.2, 0.3), Some(f64::INFINITY)),
                ],
            },
            BandPanel {
                y_label: "θ (deg)".into(),
                points: vec![point("case three", (5.0, 6.0, 7.0), None)],
            },
        ];
        let svg = band_chart("bands", &panels).unwrap();
        assert!(svg.starts_with("<svg"));
        for text in ["case one", "case two", "case three", "X (m)", "θ (deg)"] {
            assert!(svg.contains(text), "{text}");
        }
        assert!(!svg.contains("NaN") && !svg.contains("inf"));
        // Two finite bands of three polylines each with a median dot, and one cross of two
        // lines (the paper's colour).
        let count = |tag: &str, colour: &str| {
            svg.split('<')
                .filter(|e| e.starts_with(tag) && e.contains(colour))
                .count()
        };
        assert_eq!(count("polyline", "#1F77B4"), 6);
        assert_eq!(count("circle", "#1F77B4"), 2);
        assert_eq!(count("line ", "#141414"), 2);
        // An empty figure still renders.
        assert!(band_chart("empty", &[]).unwrap().starts_with("<svg"));
    }

    fn assert_valid_svg(svg: &str, must_contain: &[&str]) {
        assert!(
            svg.starts_with("<svg"),
            "not an SVG document: {}",
            &svg[..svg.len().min(80)]
        );
        assert!(svg.trim_end().ends_with("</svg>"));
        assert!(!svg.contains("NaN"), "NaN in SVG");
        assert!(!svg.to_lowercase().contains("inf"), "inf in SVG");
        for s in must_contain {
            assert!(svg.contains(s), "missing text {s:?}");
        }
    }

    #[test]
    fn coinciding_and_contained_curves_are_named_in_the_legend() {
        let line = |n: usize, end: f64| -> Vec<(f64, f64)> {
            (0..=n)
                .map(|i| (end * i as f64 / n as f64, 0.5 * end * i as f64 / n as f64))
                .collect()
        };
        let (long, same, short) = (line(100, 1.0), line(37, 1.0), line(50, 0.4));
        let off: Vec<(f64, f64)> = long.iter().map(|&(x, y)| (x, y + 0.2)).collect();
        let paths: Vec<&[(f64, f64)]> = vec![&long, &same, &short, &off];
        let mut b = Bounds::default();
        for p in &paths {
            b.extend(p.iter().copied());
        }
        let labels = ["A (long)", "B", "C", "D"].map(String::from).to_vec();
        let out = with_overlap_notes(labels, &paths, &b);
        assert_eq!(
            out[0], "A (long)",
            "the first of two coinciding curves has no note"
        );
        assert_eq!(out[1], "B (coincides with A)");
        assert_eq!(out[2], "C (lies on A, B)");
        assert_eq!(out[3], "D");
    }

    #[test]
    fn every_series_of_a_multi_series_chart_has_its_own_dash_and_marker() {
        let styles: Vec<SeriesStyle> = (0..5).map(|i| SeriesStyle::of(i, 5)).collect();
        for (i, a) in styles.iter().enumerate() {
            for b in &styles[i + 1..] {
                assert!(a.dash != b.dash && a.marker != b.marker, "{a:?} {b:?}");
            }
        }
        assert_eq!(
            SeriesStyle::of(0, 1).marker,
            None,
            "a lone curve has no markers"
        );
        let s = [
            Series::new("a", vec![(0.0, 0.0), (1.0, 1.0)]),
            Series::new("b", vec![(0.0, 0.0), (1.0, 1.0)]),
        ];
        let svg = line_chart(&chart("two", &s)).unwrap();
        assert!(svg.contains("b (coincides with a)"), "{svg}");
    }

    fn chart<'a>(title: &'a str, series: &'a [Series]) -> LineChart<'a> {
        LineChart {
            title,
            x_label: "t (s)",
            y_label: "θ (deg)",
            series,
            invert_y: false,
            equal_aspect: false,
        }
    }

    #[test]
    fn line_chart_renders_title_labels_ticks_and_legend() {
        let s = [
            Series::new(
                "α = π/4",
                (0..50)
                    .map(|i| (i as f64 * 0.03, (i as f64 * 0.1).sin()))
                    .collect(),
            ),
            Series::new(
                "α = π/6",
                (0..50)
                    .map(|i| (i as f64 * 0.03, (i as f64 * 0.1).cos()))
                    .collect(),
            ),
        ];
        let svg = line_chart(&chart("Deflection", &s)).unwrap();
        assert_valid_svg(
            &svg,
            &[
                "Deflection",
                "t (s)",
                "θ (deg)",
                "α = π/4",
                "α = π/6",
                "\n0.5\n",
                "<polyline",
            ],
        );
        assert!(svg.matches("<text").count() > 10, "tick labels missing");
    }

    #[test]
    fn text_is_xml_escaped() {
        let s = [Series::new("a < b & c", vec![(0.0, 1.0), (1.0, 2.0)])];
        let svg = line_chart(&chart("P1 < P2 & more", &s)).unwrap();
        assert_valid_svg(&svg, &["P1 &lt; P2 &amp; more", "a &lt; b &amp; c"]);
    }

    #[test]
    fn empty_inputs_do_not_panic() {
        assert_valid_svg(
            &line_chart(&chart("No series", &[])).unwrap(),
            &["No series"],
        );
        let empty = [Series::new("nothing", vec![])];
        assert_valid_svg(
            &line_chart(&chart("Empty", &empty)).unwrap(),
            &["Empty", "nothing"],
        );
        let svg = path_with_poses("No cases", &[], 0.5, 0.4).unwrap();
        assert_valid_svg(&svg, &["No cases", "ξ (m)", "ζ (m, down)"]);
        let svg = path_with_poses("Empty case", &[PathCase::default()], 0.5, 0.4).unwrap();
        assert_valid_svg(&svg, &["Empty case"]);
    }

    #[test]
    fn constant_and_single_point_series_get_padded_ranges() {
        for pts in [
            vec![(0.0, 5.0), (1.0, 5.0)],
            vec![(2.0, 0.0), (2.0, 0.0)],
            vec![(3.0, -1e-7)],
        ] {
            let s = [Series::new("", pts)];
            let svg = line_chart(&chart("Constant", &s)).unwrap();
            assert_valid_svg(&svg, &["Constant"]);
        }
        assert_eq!(
            axis_range("f", "y", Some((5.0, 5.0)), 0.05).unwrap(),
            (4.75, 5.25)
        );
        assert_eq!(
            axis_range("f", "y", Some((0.0, 0.0)), 0.05).unwrap(),
            (-1.0, 1.0)
        );
        assert_eq!(axis_range("f", "y", None, 0.05).unwrap(), (0.0, 1.0));
    }

    #[test]
    fn non_finite_points_are_dropped() {
        let s = [
            Series::new(
                "gappy",
                vec![
                    (0.0, 1.0),
                    (1.0, f64::NAN),
                    (2.0, 3.0),
                    (3.0, 4.0),
                    (f64::INFINITY, 1.0),
                ],
            ),
            Series::new(
                "all bad",
                vec![(f64::NAN, f64::NAN), (1.0, f64::NEG_INFINITY)],
            ),
        ];
        let svg = line_chart(&chart("Gaps", &s)).unwrap();
        assert_valid_svg(&svg, &["Gaps", "gappy", "all bad"]);
        let case = PathCase {
            label: String::new(),
            path: vec![(0.0, 0.0), (f64::NAN, 0.1), (0.1, 0.05)],
            poses: vec![Pose {
                xi_m: f64::NAN,
                zeta_m: 0.0,
                theta_rad: 0.0,
                label: "bad".into(),
            }],
        };
        let svg = path_with_poses("Gappy path", &[case], 0.5, 0.4).unwrap();
        assert_valid_svg(&svg, &["Gappy path"]);
        assert!(!svg.contains("\nbad\n"));
    }

    #[test]
    fn huge_ranges_are_typed_errors() {
        let s = [Series::new("", vec![(0.0, -f64::MAX), (1.0, f64::MAX)])];
        let err = line_chart(&chart("Huge", &s)).unwrap_err();
        assert!(
            matches!(err, PlotError::RangeTooWide { axis: "y", .. }),
            "{err}"
        );
    }

    #[test]
    fn invalid_geometry_is_a_typed_error() {
        let err = path_with_poses("Bad", &[], 0.5, 0.0).unwrap_err();
        assert!(matches!(
            err,
            PlotError::InvalidParameter {
                name: "plate_length_m",
                ..
            }
        ));
        let err = path_with_poses("Bad", &[], f64::NAN, 0.4).unwrap_err();
        assert!(matches!(
            err,
            PlotError::InvalidParameter {
                name: "guiding_angle_rad",
                ..
            }
        ));
    }

    #[test]
    fn equalize_gives_equal_units_per_pixel() {
        let r = equalize(
            Ranges {
                x: (0.0, 2.0),
                y: (-1.0, 0.0),
            },
            (600, 300),
        );
        let (ux, uy) = ((r.x.1 - r.x.0) / 600.0, (r.y.1 - r.y.0) / 300.0);
        assert!((ux - uy).abs() < 1e-12 * ux);
        assert!(r.x.0 <= 0.0 && r.x.1 >= 2.0 && r.y.0 <= -1.0 && r.y.1 >= 0.0);
    }

    #[test]
    fn tick_labels_are_tidy() {
        assert_eq!(tick_label(0.2, 1.6), "0.2");
        assert_eq!(tick_label(-0.0, 0.16), "0.00");
        assert_eq!(tick_label(0.04, 0.16), "0.04");
        assert_eq!(tick_label(1500.0, 2000.0), "1500");
        assert_eq!(tick_label(2.5e-5, 1e-4), "2.5e-5");
    }

    #[test]
    fn pose_outline_follows_the_sign_conventions() {
        let p = Pose {
            xi_m: 1.0,
            zeta_m: 2.0,
            theta_rad: 0.1,
            label: "A1".into(),
        };
        let o = Outline::new(&p, 0.5, 0.4).unwrap();
        // Plate tip ahead and below G (ζ down), along α + θ.
        let d = (o.plate[1].0 - 1.0, o.plate[1].1 - 2.0);
        assert!((d.1.atan2(d.0) - 0.6).abs() < 1e-12);
        assert!((d.0.hypot(d.1) - 0.4).abs() < 1e-12);
        // Body behind G along the axis: its rear is higher (smaller ζ) for θ > 0.
        assert!(o.body[0].0 < 1.0 && o.body[0].1 < 2.0);
    }

    #[test]
    fn stage_figures_on_the_baseline() {
        let spec = mudpen_core::stage::StageSpec::paper_baseline();
        let run = mudpen_core::stage::run_stage(&spec).unwrap();
        let figs = stage_figures(
            &run,
            spec.plate.guiding_angle_rad,
            spec.constants.plate_length_m,
        )
        .unwrap();
        let names: Vec<&str> = figs.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "path.svg",
                "deflection.svg",
                "angular_velocity.svg",
                "speeds.svg",
                "resistances.svg",
                "pipe_torque.svg"
            ]
        );
        let expect: [&[&str]; 6] = [
            &[
                "ξ (m)",
                "ζ (m, down)",
                "\nA1\n",
                "\nA2\n",
                "\nA3\n",
                "\nA4\n",
                "α = 30.0°",
            ],
            &["t (s)", "θ (deg)"],
            &["t (s)", "q (deg/s)"],
            &["speed (m/s)", "v_ξ (horizontal)", "v_ζ (vertical, down)"],
            &["force (N)", "P1 plate face", "P5 rotational compaction"],
            &["M (N·m)"],
        ];
        for ((_, svg), texts) in figs.iter().zip(expect) {
            assert_valid_svg(svg, texts);
        }
        let empty = StageRun {
            trajectory: Vec::new(),
            ..run
        };
        let figs = stage_figures(&empty, 0.5, 0.4).unwrap();
        assert_eq!(figs.len(), 6);
        for (_, svg) in &figs {
            assert_valid_svg(svg, &[]);
        }
    }

    #[test]
    fn unlabelled_overlays_get_numbered_legend_entries() {
        let s = [
            Series::new("", vec![(0.0, 0.0), (1.0, 1.0)]),
            Series::new("", vec![(0.0, 1.0), (1.0, 0.0)]),
        ];
        let svg = line_chart(&chart("Two", &s)).unwrap();
        assert_valid_svg(&svg, &["\nseries 1\n", "\nseries 2\n"]);
        let one = [Series::new("", vec![(0.0, 0.0), (1.0, 1.0)])];
        let svg = line_chart(&chart("One", &one)).unwrap();
        assert!(!svg.contains("series 1"));
    }

    #[test]
    fn legend_avoids_the_curves() {
        // A rising line leaves the upper-left and lower-right corners free.
        let f = |label: &str| Frame {
            title: "t",
            x_label: "x",
            y_label: "y",
            invert_y: false,
            equal_aspect: false,
            pad_x: false,
            legend: vec![label.to_owned()],
            obstacles: vec![vec![(0.0, 0.0), (1.0, 1.0)]],
        };
        let r = Ranges {
            x: (0.0, 1.0),
            y: (0.0, 1.0),
        };
        let hits = corner_hits(&f("short"), &r, (600.0, 400.0), (120.0, 40.0));
        assert!(
            hits[0] > 0 && hits[1] == 0 && hits[2] == 0 && hits[3] > 0,
            "{hits:?}"
        );
        // With y inverted the same data falls (on screen) from upper left to lower right.
        let inv = Frame {
            invert_y: true,
            ..f("short")
        };
        let hits = corner_hits(&inv, &r, (600.0, 400.0), (120.0, 40.0));
        assert!(
            hits[0] == 0 && hits[1] > 0 && hits[2] > 0 && hits[3] == 0,
            "{hits:?}"
        );
    }

    /// Writes the baseline figures to `$TMPDIR/mudpen-plots/` for eyeballing:
    /// `cargo test -p mudpen --lib plots::tests::write_baseline_figures -- --ignored`.
    #[test]
    #[ignore = "writes files for manual inspection"]
    fn write_baseline_figures() {
        let spec = mudpen_core::stage::StageSpec::paper_baseline();
        let run = mudpen_core::stage::run_stage(&spec).unwrap();
        let dir = std::env::temp_dir().join("mudpen-plots");
        std::fs::create_dir_all(&dir).unwrap();
        for (name, svg) in stage_figures(
            &run,
            spec.plate.guiding_angle_rad,
            spec.constants.plate_length_m,
        )
        .unwrap()
        {
            std::fs::write(dir.join(name), svg).unwrap();
        }
        // Multi-case overlays, as for the paper's Figs. 9 (paths) and 11 (deflection).
        let mut series = Vec::new();
        let mut cases = Vec::new();
        for f in [2500.0, 3000.0, 3500.0] {
            let spec = mudpen_core::stage::StageSpec {
                propulsion_n: f,
                ..spec.clone()
            };
            let run = mudpen_core::stage::run_stage(&spec).unwrap();
            let label = format!("F = {f} N");
            let traj = &run.trajectory;
            series.push(Series::new(
                label.clone(),
                traj.iter()
                    .map(|s| (s.t_s, s.state.theta_rad.to_degrees()))
                    .collect(),
            ));
            let last = traj.last().unwrap().state;
            cases.push(PathCase {
                label,
                path: traj
                    .iter()
                    .map(|s| (s.state.xi_m, s.state.zeta_m))
                    .collect(),
                poses: vec![Pose {
                    xi_m: last.xi_m,
                    zeta_m: last.zeta_m,
                    theta_rad: last.theta_rad,
                    label: format!("{f} N"),
                }],
            });
        }
        let svg = line_chart(&LineChart {
            title: "Deflection under different propulsive forces",
            x_label: "t (s)",
            y_label: "θ (deg)",
            series: &series,
            invert_y: false,
            equal_aspect: false,
        })
        .unwrap();
        std::fs::write(dir.join("overlay_deflection.svg"), svg).unwrap();
        let alpha = spec.plate.guiding_angle_rad;
        let svg = path_with_poses(
            "Paths under different propulsive forces",
            &cases,
            alpha,
            0.4,
        );
        std::fs::write(dir.join("overlay_path.svg"), svg.unwrap()).unwrap();
        let paths: Vec<Series> = cases
            .iter()
            .map(|c| Series::new(c.label.clone(), c.path.clone()))
            .collect();
        let svg = line_chart(&LineChart {
            title: "Path of G",
            x_label: "ξ (m)",
            y_label: "ζ (m, down)",
            series: &paths,
            invert_y: true,
            equal_aspect: true,
        })
        .unwrap();
        std::fs::write(dir.join("overlay_path_lines.svg"), svg).unwrap();
    }
}

/// One bar of a [`tornado_chart`] panel.
#[derive(Debug, Clone, PartialEq)]
pub struct TornadoBar {
    /// Text on the category axis, e.g. a parameter name.
    pub label: String,
    /// Bar length and sign; a non-finite value is left out.
    pub value: f64,
    /// Whether the value is questionable: drawn pale, its label marked with `*`.
    pub flagged: bool,
}

/// One panel of a [`tornado_chart`]: a title and its bars, in any order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TornadoPanel {
    /// Panel title, e.g. the outcome.
    pub title: String,
    /// The bars.
    pub bars: Vec<TornadoBar>,
}

/// A multi-panel tornado chart: in each panel, horizontal bars from 0 sorted by |value|, the
/// largest on top, at most `max_bars` of them, with the value written at each bar's end.
/// Positive bars are blue, negative ones red; flagged bars are pale and their labels end in
/// `*` (the x-axis description says so when any bar is flagged). Panels are laid out in two
/// columns (one for a single panel); each panel's x range is symmetric about 0.
///
/// ```
/// use mudpen::plots::{tornado_chart, TornadoBar, TornadoPanel};
/// let panel = TornadoPanel {
///     title: "theta_final_deg".into(),
///     bars: vec![
///         TornadoBar { label: "k3_n_m".into(), value: -0.4, flagged: false },
///         TornadoBar { label: "propulsion_n".into(), value: 1.2, flagged: false },
///     ],
/// };
/// let svg = tornado_chart("Sensitivities", "S = ∂ln y / ∂ln p", &[panel], 20)?;
/// assert!(svg.contains("propulsion_n") && svg.contains("∂ln y"));
/// # Ok::<(), mudpen::plots::PlotError>(())
/// ```
pub fn tornado_chart(
    title: &str,
    x_label: &str,
    panels: &[TornadoPanel],
    max_bars: usize,
) -> Result<String, PlotError> {
    use plotters::coord::combinators::BindKeyPoints;
    const PANEL_W_PX: u32 = 720;
    const BAR_PX: u32 = 24;
    const PANEL_EXTRA_PX: u32 = 130;
    const TITLE_PX: u32 = 50;
    let err = |e: DrawingAreaErrorKind<std::io::Error>| PlotError::Drawing {
        figure: title.to_owned(),
        message: e.to_string(),
    };
    // Each panel's bars: finite, largest |value| first, at most max_bars.
    let sorted: Vec<Vec<&TornadoBar>> = panels
        .iter()
        .map(|p| {
            let mut bars: Vec<&TornadoBar> =
                p.bars.iter().filter(|b| b.value.is_finite()).collect();
            bars.sort_by(|a, b| {
                b.value
                    .abs()
                    .total_cmp(&a.value.abs())
                    .then_with(|| a.label.cmp(&b.label))
            });
            bars.truncate(max_bars.max(1));
            bars
        })
        .collect();
    let any_flag = sorted.iter().flatten().any(|b| b.flagged);
    let x_desc = if any_flag {
        format!("{x_label}   (* flagged)")
    } else {
        x_label.to_owned()
    };
    let label_of = |b: &TornadoBar| {
        if b.flagged {
            format!("{} *", b.label)
        } else {
            b.label.clone()
        }
    };
    let longest = sorted
        .iter()
        .flatten()
        .map(|b| label_of(b).chars().count())
        .max()
        .unwrap_or(4);
    // plotters' SVG text is TICK_SIZE / 1.24 px; about 0.6 em per character.
    let label_area_px = ((longest as f64 * 0.6 * TICK_SIZE / 1.24) as u32 + 16).clamp(60, 360);
    let cols = if panels.len() > 1 { 2 } else { 1 };
    let rows = panels.len().div_ceil(cols).max(1);
    let rows_bars = sorted.iter().map(Vec::len).max().unwrap_or(0).max(1) as u32;
    let panel_h = PANEL_EXTRA_PX + BAR_PX * rows_bars;
    let size = (
        cols as u32 * (PANEL_W_PX + label_area_px),
        TITLE_PX + rows as u32 * panel_h,
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let area = root
            .margin(8, 0, 0, 0)
            .titled(title, (FONT, TITLE_SIZE).into_font().color(&TEXT_COLOUR))
            .map_err(err)?;
        let cells = area.split_evenly((rows, cols));
        for ((panel, bars), cell) in panels.iter().zip(&sorted).zip(&cells) {
            // The category axis is in hundredths of a bar slot (integer coordinates, so that
            // plotters' default formatting applies): slot k spans [100 k, 100 k + 100].
            let n = bars.len().max(1) as i32;
            let m = bars.iter().map(|b| b.value.abs()).fold(0.0, f64::max);
            let m = if m > 0.0 && m.is_finite() { m } else { 1.0 };
            // Room for the value text beyond the longest bar.
            let xr = 1.35 * m;
            // Category k (0 = largest) sits in slot n − 1 − k, so the largest is on top.
            let centres: Vec<i32> = (0..bars.len() as i32)
                .map(|k| 100 * (n - 1 - k) + 50)
                .collect();
            let names: Vec<String> = bars.iter().map(|b| label_of(b)).collect();
            let mut ctx = ChartBuilder::on(cell)
                .caption(
                    panel.title.as_str(),
                    (FONT, AXIS_DESC_SIZE).into_font().color(&TEXT_COLOUR),
                )
                .margin_top(4)
                .margin_bottom(8)
                .margin_left(10)
                .margin_right(30)
                .x_label_area_size(50)
                .y_label_area_size(label_area_px)
                .build_cartesian_2d(-xr..xr, (0..100 * n).with_key_points(centres.clone()))
                .map_err(err)?;
            let x_span = 2.0 * xr;
            let fx = move |v: &f64| tick_label(*v, x_span);
            let fy = |v: &i32| {
                centres
                    .iter()
                    .position(|c| c == v)
                    .map(|k| names[k].clone())
                    .unwrap_or_default()
            };
            ctx.configure_mesh()
                .disable_y_mesh()
                .bold_line_style(MESH_BOLD.stroke_width(1))
                .light_line_style(MESH_LIGHT.stroke_width(1))
                .max_light_lines(1)
                .axis_style(AXIS_COLOUR.stroke_width(1))
                .x_labels(7)
                .x_label_formatter(&fx)
                .y_label_formatter(&fy)
                .label_style((FONT, TICK_SIZE).into_font().color(&AXIS_COLOUR))
                .axis_desc_style((FONT, AXIS_DESC_SIZE).into_font().color(&TEXT_COLOUR))
                .x_desc(x_desc.as_str())
                .draw()
                .map_err(err)?;
            let half = 36;
            ctx.draw_series(bars.iter().zip(&centres).map(|(b, &c)| {
                let colour = if b.value >= 0.0 {
                    PALETTE[0]
                } else {
                    PALETTE[3]
                };
                let fill = if b.flagged {
                    colour.mix(0.3).filled()
                } else {
                    colour.mix(0.85).filled()
                };
                Rectangle::new([(0.0, c - half), (b.value, c + half)], fill)
            }))
            .map_err(err)?;
            ctx.draw_series(std::iter::once(PathElement::new(
                vec![(0.0, 0), (0.0, 100 * n)],
                AXIS_COLOUR.stroke_width(1),
            )))
            .map_err(err)?;
            let text = |anchor: HPos| {
                TextStyle::from((FONT, TICK_SIZE).into_font())
                    .color(&TEXT_COLOUR)
                    .pos(Pos::new(anchor, VPos::Center))
            };
            ctx.draw_series(bars.iter().zip(&centres).map(|(b, &c)| {
                let (anchor, gap) = if b.value >= 0.0 {
                    (HPos::Left, 0.02 * xr)
                } else {
                    (HPos::Right, -0.02 * xr)
                };
                let v = b.value;
                let shown = if v == 0.0 {
                    "0".to_owned()
                } else if v.abs() < 1e-3 {
                    format!("{v:+.1e}")
                } else {
                    format!("{v:+.3}")
                };
                Text::new(shown, (v + gap, c), text(anchor))
            }))
            .map_err(err)?;
            ctx.plotting_area()
                .draw(&Rectangle::new(
                    [(-xr, 0), (xr, 100 * n)],
                    AXIS_COLOUR.stroke_width(1),
                ))
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// One category of a [`BandPanel`]: the model value's band (p05, p50, p95) and, where there is
/// one, the published number.
#[derive(Debug, Clone, PartialEq)]
pub struct BandPoint {
    /// The category's tick label (a case).
    pub label: String,
    /// 5th percentile, median and 95th percentile of the model value.
    pub band: (f64, f64, f64),
    /// The published number, if any.
    pub paper: Option<f64>,
}

/// One quantity of a [`band_chart`]: its categories, left to right.
#[derive(Debug, Clone, PartialEq)]
pub struct BandPanel {
    /// The value axis' description (quantity and unit).
    pub y_label: String,
    /// The categories.
    pub points: Vec<BandPoint>,
}

/// The prediction bands of study records, like the paper's figures: one panel per quantity,
/// the cases along the x axis, the model value's p05-p95 band as an error bar with its median
/// as a dot, and the published number as a black cross (a cross outside its bar is a number
/// the model's band misses). Two panels a row; 800 px wide per panel. Non-finite values are
/// not drawn.
///
/// ```
/// use mudpen::plots::{band_chart, BandPanel, BandPoint};
/// let p = BandPanel {
///     y_label: "θ (deg)".into(),
///     points: vec![BandPoint { label: "F = 2500 N".into(), band: (9.0, 10.0, 12.0), paper: Some(11.0) }],
/// };
/// let svg = band_chart("Study D", &[p])?;
/// assert!(svg.starts_with("<svg") && svg.contains("F = 2500 N"));
/// # Ok::<(), mudpen::plots::PlotError>(())
/// ```
pub fn band_chart(title: &str, panels: &[BandPanel]) -> Result<String, PlotError> {
    use plotters::coord::combinators::BindKeyPoints;
    const PANEL_PX: (u32, u32) = (SIZE_PX.0, 380);
    const TITLE_PX: u32 = 80;
    const CAP_HALF: i32 = 12;
    let err = |e: DrawingAreaErrorKind<std::io::Error>| PlotError::Drawing {
        figure: title.to_owned(),
        message: e.to_string(),
    };
    let cols = if panels.len() > 1 { 2 } else { 1 };
    let rows = panels.len().div_ceil(cols).max(1);
    let size = (
        cols as u32 * PANEL_PX.0,
        TITLE_PX + rows as u32 * PANEL_PX.1,
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let area = root
            .margin(8, 0, 0, 0)
            .titled(title, (FONT, TITLE_SIZE).into_font().color(&TEXT_COLOUR))
            .map_err(err)?;
        // The key, once for the figure (a legend in a panel would cover a case).
        let key = TextStyle::from((FONT, LEGEND_SIZE).into_font())
            .color(&TEXT_COLOUR)
            .pos(Pos::new(HPos::Center, VPos::Center));
        root.draw(&Text::new(
            "bar: the model value's 90 % band (p05-p95)   ·   dot: its median   ·   \u{d7}: the published number",
            (size.0 as i32 / 2, 52),
            key,
        ))
        .map_err(err)?;
        let area = area.margin(30, 0, 0, 0);
        let cells = area.split_evenly((rows, cols));
        for (panel, cell) in panels.iter().zip(&cells) {
            // Category k spans [100 k, 100 k + 100] of an integer axis (exact ticks).
            let n = panel.points.len().max(1) as i32;
            let centres: Vec<i32> = (0..panel.points.len() as i32)
                .map(|k| 100 * k + 50)
                .collect();
            let mut bounds = Bounds::default();
            for p in &panel.points {
                let (lo, mid, hi) = p.band;
                bounds.extend([(0.0, lo), (0.0, mid), (0.0, hi)]);
                if let Some(v) = p.paper {
                    bounds.extend([(0.0, v)]);
                }
            }
            let (y0, y1) = axis_range(title, "y", bounds.y, PAD_FRACTION * 2.0)?;
            let mut ctx = ChartBuilder::on(cell)
                .margin_top(10)
                .margin_bottom(8)
                .margin_left(10)
                .margin_right(20)
                .x_label_area_size(45)
                .y_label_area_size(80)
                .build_cartesian_2d((0..100 * n).with_key_points(centres.clone()), y0..y1)
                .map_err(err)?;
            let span = y1 - y0;
            let fy = move |v: &f64| tick_label(*v, span);
            let fx = |v: &i32| {
                centres
                    .iter()
                    .position(|c| c == v)
                    .map(|k| panel.points[k].label.clone())
                    .unwrap_or_default()
            };
            ctx.configure_mesh()
                .disable_x_mesh()
                .bold_line_style(MESH_BOLD.stroke_width(1))
                .light_line_style(MESH_LIGHT.stroke_width(1))
                .max_light_lines(1)
                .axis_style(AXIS_COLOUR.stroke_width(1))
                .y_labels(6)
                .x_label_formatter(&fx)
                .y_label_formatter(&fy)
                .label_style((FONT, TICK_SIZE).into_font().color(&AXIS_COLOUR))
                .axis_desc_style((FONT, AXIS_DESC_SIZE).into_font().color(&TEXT_COLOUR))
                .y_desc(panel.y_label.as_str())
                .draw()
                .map_err(err)?;
            let finite = |p: &&BandPoint| {
                let (lo, mid, hi) = p.band;
                lo.is_finite() && mid.is_finite() && hi.is_finite()
            };
            let line = PALETTE[0].stroke_width(2);
            let bars = panel.points.iter().zip(&centres).filter(|(p, _)| finite(p));
            ctx.draw_series(bars.clone().flat_map(|(p, &c)| {
                let (lo, _, hi) = p.band;
                [
                    PathElement::new(vec![(c, lo), (c, hi)], line),
                    PathElement::new(vec![(c - CAP_HALF, lo), (c + CAP_HALF, lo)], line),
                    PathElement::new(vec![(c - CAP_HALF, hi), (c + CAP_HALF, hi)], line),
                ]
            }))
            .map_err(err)?;
            ctx.draw_series(
                bars.map(|(p, &c)| Circle::new((c, p.band.1), MARKER_PX, PALETTE[0].filled())),
            )
            .map_err(err)?;
            let papers: Vec<(i32, f64)> = panel
                .points
                .iter()
                .zip(&centres)
                .filter_map(|(p, &c)| p.paper.filter(|v| v.is_finite()).map(|v| (c, v)))
                .collect();
            if !papers.is_empty() {
                ctx.draw_series(
                    papers.iter().map(|&(c, v)| {
                        Cross::new((c, v), MARKER_PX + 1, TEXT_COLOUR.stroke_width(2))
                    }),
                )
                .map_err(err)?;
            }
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}
