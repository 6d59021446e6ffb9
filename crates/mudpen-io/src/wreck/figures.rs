//! The figures of a wreck crossing: the side profile and the plan view, as SVG text.
//!
//! - [`profile_svg`]: north against TVD (TVD down): the hull's bottom (filled, the hull being
//!   above it), the clearance envelope (bottom + required clearance, dashed), the seabed and the
//!   soil layer boundaries (labelled horizontal lines), the bore path (the path of G), the
//!   entry, and the exit target with its tolerance. With the measures, the stages: steer
//!   stages drawn thick over the bore from a triangle at their start, drill stages thin to a
//!   dot at their end, every stage's number at its start (steers below the bore, drills above:
//!   the number of its `schedule.csv` row), and MD ticks along the bore.
//! - [`plan_view_svg`]: north (right) against east (down the page), as seen from above, the
//!   east axis zoomed to the bore's lateral extent (the exaggeration is in the axis title, and
//!   a scale bar under the plot gives both scales): the bore path with its stages, the hull's
//!   north extent (shaded band), the entry, and the exit target with its tolerance.
//!
//! A re-plan ([`JobSoFar`]) draws the bore drilled so far (as surveyed), the estimated bit with
//! its 2σ uncertainty ellipse, and the planned rest (dashed) each in its own style.
//!
//! **The legend never covers the data**: it is drawn by `render` itself, in the first corner
//! of the plot where its box is clear of every data point (the bore, the hull, the marks), and
//! where no corner is clear the value range is widened on the side the figure leaves free
//! (below the bore in the profile, down the page in the plan view) until one is.
//!
//! The look is the one theme of [`crate::figures::theme`] (font family, palette, text colours); these figures draw
//! filled polygons, dashed lines and text, which [`crate::figures::line_chart`] does not, so they
//! are rendered here with `plotters` directly. Nothing here touches the file system, and
//! non-finite points are dropped. Failures come back as [`PlotError::Drawing`].

use mudpen_core::bore::{BoreRun, BoreStage, BoreStation, StationKind};
use mudpen_core::planner::WreckSpec;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{ResultJson, WreckScenario};
use crate::figures::theme::*;
use crate::figures::PlotError;

type Ctx<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;

/// Finite extent of some points, padded by `pad` of the span (at least `min_half` each side).
fn extent(points: impl IntoIterator<Item = f64>, pad: f64, min_half: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in points.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return (0.0, 1.0);
    }
    let p = (pad * (hi - lo)).max(min_half);
    (lo - p, hi + p)
}

fn circle(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..=72)
        .map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / 72.0;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

fn finite(points: impl IntoIterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    points
        .into_iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect()
}

/// The job so far, for a re-plan's figures: the first `stations` stations of the run drawn
/// are the bore drilled so far (as surveyed); the bit's estimated position and its standard
/// deviations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JobSoFar {
    /// How many of the run's first stations are the bore drilled so far.
    pub stations: usize,
    /// The estimated bit, (north, east, TVD) m.
    pub bit_m: [f64; 3],
    /// Its standard deviations, (north, east, TVD) m.
    pub bit_sd_m: [f64; 3],
}

/// The colour of the bore drilled so far in a re-plan.
const DRILLED: RGBColor = PALETTE[7];
/// The colour of the estimated bit and its uncertainty.
const BIT: RGBColor = RGBColor(0, 0, 0);
/// Legend text size, px (plotters units).
const LEGEND_FONT: f64 = 15.0;
/// Height of one legend row, px.
const LEGEND_ROW_PX: i32 = 20;
/// Inner margin of the legend box, px.
const LEGEND_PAD_PX: i32 = 8;
/// A width per character that no sans-serif glyph of the legend exceeds on average, px: the
/// legend box is sized from it, so it holds its text.
const LEGEND_CHAR_PX: f64 = 8.0;
/// How far data points keep from the legend box, px (a marker's radius, a stage number).
const LEGEND_CLEAR_PX: i32 = 14;

/// How a legend entry is drawn: the same element as the data it names.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Swatch {
    /// A line of this colour and width.
    Line(RGBColor, u32),
    /// A dashed line of this colour and width.
    Dashed(RGBColor, u32),
    /// A filled band of this colour and opacity.
    Band(RGBColor, f64),
    /// A filled dot of this colour and radius.
    Dot(RGBColor, u32),
    /// A filled triangle of this colour and size.
    Triangle(RGBColor, u32),
    /// A cross of this colour and size.
    Cross(RGBColor, u32),
}

/// The legend's entries, collected while drawing.
#[derive(Debug, Default)]
pub struct Legend {
    entries: Vec<(String, Swatch)>,
}

impl Legend {
    fn add(&mut self, label: impl Into<String>, swatch: Swatch) {
        self.entries.push((label.into(), swatch));
    }

    /// The box's size, px.
    fn size(&self) -> (i32, i32) {
        let chars = self
            .entries
            .iter()
            .map(|(l, _)| l.chars().count())
            .max()
            .unwrap_or(0);
        let w = 2 * LEGEND_PAD_PX + 30 + (chars as f64 * LEGEND_CHAR_PX).ceil() as i32;
        let h = 2 * LEGEND_PAD_PX + LEGEND_ROW_PX * self.entries.len() as i32;
        (w, h)
    }
}

/// A data point to keep clear of the legend: a point, or a segment between two.
type Keep = Vec<(f64, f64)>;

/// Lays out title, mesh and axes over `x` × `y` (`y.0` at the bottom of the plot, `y.1` at the
/// top; `y.0 > y.1` turns the axis downward), lets `draw` add the content and its legend
/// entries, then draws the legend in the first corner (lower right, lower left, upper right,
/// upper left) whose box keeps clear of the polylines `keep` (data coordinates), and a frame.
/// When no corner is clear, `y.0` is moved away from `y.1` (the side the figure leaves free)
/// and the figure drawn again, up to four times; then the corner least in the way is taken.
/// `under` draws in pixels under the plot, given the chart (a scale bar).
fn render<F>(
    title: &str,
    labels: (&str, &str),
    x: (f64, f64),
    y: (f64, f64),
    keep: &[Keep],
    draw: F,
) -> Result<String, PlotError>
where
    F: Fn(&mut Ctx<'_, '_>, &mut Legend) -> DrawResult,
{
    let mut y = y;
    for attempt in 0..5 {
        let (svg, clear) = render_once(title, labels, x, y, keep, attempt == 4, &draw)?;
        if clear {
            return Ok(svg);
        }
        y.0 += 0.4 * (y.0 - y.1);
    }
    unreachable!("the last attempt always returns")
}

#[allow(clippy::too_many_arguments)] // one drawing of `render`
fn render_once<F>(
    title: &str,
    labels: (&str, &str),
    x: (f64, f64),
    y: (f64, f64),
    keep: &[Keep],
    last: bool,
    draw: &F,
) -> Result<(String, bool), PlotError>
where
    F: Fn(&mut Ctx<'_, '_>, &mut Legend) -> DrawResult,
{
    let err = PlotError::drawing(title);
    let mut svg = String::new();
    let clear;
    {
        let root = SVGBackend::with_string(&mut svg, WRECK_SIZE_PX).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let area = root
            .margin(8, 0, 0, 0)
            .titled(title, (FONT, 24.0).into_font().color(&TEXT_COLOUR))
            .map_err(err)?;
        let mut ctx = ChartBuilder::on(&area)
            .margin(10)
            .margin_right(30)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x.0..x.1, y.0..y.1)
            .map_err(err)?;
        ctx.configure_mesh()
            .bold_line_style(RGBColor(225, 225, 225).stroke_width(1))
            .light_line_style(RGBColor(245, 245, 245).stroke_width(1))
            .max_light_lines(2)
            .axis_style(AXIS_COLOUR.stroke_width(1))
            .label_style((FONT, 15.0).into_font().color(&AXIS_COLOUR))
            .axis_desc_style((FONT, 18.0).into_font().color(&TEXT_COLOUR))
            .x_desc(labels.0)
            .y_desc(labels.1)
            .draw()
            .map_err(err)?;
        let mut legend = Legend::default();
        draw(&mut ctx, &mut legend).map_err(err)?;
        // the data in pixels, and the legend's corner
        let px: Vec<Vec<(i32, i32)>> = keep
            .iter()
            .map(|l| l.iter().map(|p| ctx.backend_coord(p)).collect())
            .collect();
        let (lx, ly) = ctx.backend_coord(&(x.0, y.1));
        let (rx, ry) = ctx.backend_coord(&(x.1, y.0));
        let (w, h) = legend.size();
        let corners = [
            (rx - 8 - w, ry - 8 - h),
            (lx + 8, ry - 8 - h),
            (rx - 8 - w, ly + 8),
            (lx + 8, ly + 8),
        ];
        let in_way = |c: (i32, i32)| -> usize {
            let b = (
                c.0 - LEGEND_CLEAR_PX,
                c.1 - LEGEND_CLEAR_PX,
                c.0 + w + LEGEND_CLEAR_PX,
                c.1 + h + LEGEND_CLEAR_PX,
            );
            px.iter().map(|l| polyline_hits(l, b)).sum()
        };
        let counts: Vec<usize> = corners.iter().map(|c| in_way(*c)).collect();
        let best = (0..corners.len())
            .min_by_key(|&i| counts[i])
            .expect("four corners");
        clear = counts[best] == 0 || legend.entries.is_empty();
        if clear || last {
            draw_legend(&root, corners[best], (w, h), &legend).map_err(err)?;
        }
        ctx.plotting_area()
            .draw(&Rectangle::new(
                [(x.0, y.0), (x.1, y.1)],
                AXIS_COLOUR.stroke_width(1),
            ))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok((svg, clear))
}

/// How many 1-px samples of the polyline `l` (px) fall in the box `b` = (x0, y0, x1, y1).
pub(crate) fn polyline_hits(l: &[(i32, i32)], b: (i32, i32, i32, i32)) -> usize {
    let inside = |x: f64, y: f64| {
        x >= f64::from(b.0) && x <= f64::from(b.2) && y >= f64::from(b.1) && y <= f64::from(b.3)
    };
    let mut n = 0;
    if let Some(p) = l.first() {
        n += usize::from(inside(f64::from(p.0), f64::from(p.1)));
    }
    for s in l.windows(2) {
        let (a, c) = (s[0], s[1]);
        let (dx, dy) = (f64::from(c.0 - a.0), f64::from(c.1 - a.1));
        let k = dx.abs().max(dy.abs()).ceil().max(1.0) as usize;
        for j in 1..=k {
            let t = j as f64 / k as f64;
            n += usize::from(inside(f64::from(a.0) + t * dx, f64::from(a.1) + t * dy));
        }
    }
    n
}

/// Draws the legend box at `at` (px, top left) with its entries.
fn draw_legend(
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    at: (i32, i32),
    (w, h): (i32, i32),
    legend: &Legend,
) -> DrawResult {
    root.draw(&Rectangle::new(
        [at, (at.0 + w, at.1 + h)],
        WHITE.mix(0.9).filled(),
    ))?;
    root.draw(&Rectangle::new(
        [at, (at.0 + w, at.1 + h)],
        LEGEND_BORDER.stroke_width(1),
    ))?;
    let font = (FONT, LEGEND_FONT)
        .into_font()
        .color(&TEXT_COLOUR)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (i, (label, swatch)) in legend.entries.iter().enumerate() {
        let cy = at.1 + LEGEND_PAD_PX + LEGEND_ROW_PX * i as i32 + LEGEND_ROW_PX / 2;
        let x0 = at.0 + LEGEND_PAD_PX;
        draw_swatch(root, (x0, cy), *swatch)?;
        root.draw(&Text::new(label.clone(), (x0 + 30, cy), font.clone()))?;
    }
    Ok(())
}

/// Draws `swatch` at the left of a legend row centred at `(x, y)`, px.
fn draw_swatch(
    root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    (x, y): (i32, i32),
    swatch: Swatch,
) -> DrawResult {
    match swatch {
        Swatch::Line(c, wd) => root.draw(&PathElement::new(
            vec![(x, y), (x + 22, y)],
            c.stroke_width(wd),
        )),
        Swatch::Dashed(c, wd) => {
            root.draw(&PathElement::new(
                vec![(x, y), (x + 8, y)],
                c.stroke_width(wd),
            ))?;
            root.draw(&PathElement::new(
                vec![(x + 13, y), (x + 22, y)],
                c.stroke_width(wd),
            ))
        }
        Swatch::Band(c, a) => root.draw(&Rectangle::new(
            [(x, y - 5), (x + 22, y + 5)],
            c.mix(a).filled(),
        )),
        Swatch::Dot(c, r) => root.draw(&Circle::new((x + 11, y), r, c.filled())),
        Swatch::Triangle(c, r) => root.draw(&TriangleMarker::new((x + 11, y), r, c.filled())),
        Swatch::Cross(c, r) => root.draw(&Cross::new((x + 11, y), r, c.stroke_width(3))),
    }
}

/// A round step for about `n` ticks over `span`: 1, 2 or 5 times a power of ten.
fn round_step(span: f64, n: f64) -> f64 {
    let raw = (span / n).max(1e-9);
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|k| k * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

/// The position (north, east, TVD) at MD `md` along `stations` (MD order), interpolated.
fn at_md(stations: &[BoreStation], md: f64) -> Option<[f64; 3]> {
    let i = stations.partition_point(|s| s.md_m < md);
    let b = stations.get(i)?;
    let a = stations.get(i.checked_sub(1)?)?;
    let t = if b.md_m > a.md_m {
        (md - a.md_m) / (b.md_m - a.md_m)
    } else {
        0.0
    };
    let p = a.position_m + (b.position_m - a.position_m) * t;
    Some([p.x, p.y, p.z])
}

/// A station's position, (north, east, TVD) m.
fn xyz(st: &BoreStation) -> [f64; 3] {
    [st.position_m.x, st.position_m.y, st.position_m.z]
}

/// The side profile: north against TVD, TVD down (see the module doc). Vertical scales are
/// exaggerated to fit the crossing's length. With the measures `json`, it also marks the
/// point of minimum clearance, the surfacing point, the verdict in the title and, for an
/// infeasible bore, the stretch that violates the clearance. With `job`, the bore so far, the
/// estimated bit and the planned rest are drawn apart.
pub fn profile_svg(
    title: &str,
    w: &WreckScenario,
    run: &BoreRun,
    json: Option<&ResultJson>,
    job: Option<&JobSoFar>,
) -> Result<String, PlotError> {
    let title = match json {
        Some(j) if j.feasible => format!("{title}: feasible"),
        Some(_) => format!("{title}: INFEASIBLE"),
        None => title.to_owned(),
    };
    let title = title.as_str();
    let s = &w.spec;
    let hull = &s.hull.points;
    let view = |p: &[f64; 3]| (p[0], p[2]);
    let path = finite(run.stations.iter().map(|st| view(&xyz(st))));
    let entry = (s.bore.entry_m.x, s.bore.entry_m.z);
    let exit = (s.exit_m.x, s.exit_m.z);
    let tol = s.exit_tolerance_m;
    let hull_min = hull.iter().map(|p| p.1).fold(0.0_f64, f64::min);
    let hull_top = hull_min - 0.6;
    let envelope: Vec<(f64, f64)> = hull.iter().map(|&(n, z)| (n, z + s.clearance_m)).collect();
    let bit = job.map(|j| {
        (
            (j.bit_m[0], j.bit_m[2]),
            (2.0 * j.bit_sd_m[0], 2.0 * j.bit_sd_m[2]),
        )
    });

    let x = extent(
        path.iter()
            .map(|p| p.0)
            .chain(hull.iter().map(|p| p.0))
            .chain([entry.0, exit.0 - tol, exit.0 + tol]),
        0.03,
        0.5,
    );
    let deepest = path
        .iter()
        .map(|p| p.1)
        .chain(envelope.iter().map(|p| p.1))
        .chain([entry.1, exit.1 + tol])
        .chain(bit.map(|(c, r)| c.1 + r.1))
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    // room below the deepest point for the legend (more if it needs it: see `render`)
    let span = deepest - hull_top;
    let y = (deepest + 0.45 * span, hull_top - 0.05 * span);

    let layers: Vec<(f64, String)> = s
        .bore
        .layers
        .iter()
        .zip(
            w.layer_labels
                .iter()
                .chain(std::iter::repeat(&String::new())),
        )
        .map(|(l, name)| (l.top_depth_m, name.clone()))
        .collect();
    let mut keep: Vec<Keep> = vec![path.clone(), hull.clone(), envelope.clone()];
    keep.push(circle(exit, tol));
    keep.push(vec![entry]);
    if let Some((c, r)) = bit {
        keep.push(ellipse(c, r));
    }

    render(
        title,
        (
            "north (m)",
            "TVD below seabed (m, down; vertical scale exaggerated)",
        ),
        x,
        y,
        &keep,
        |ctx, legend| {
            draw_hull(ctx, legend, hull, &envelope, hull_top, s.clearance_m)?;
            draw_layers(ctx, legend, &layers, x, y.0)?;
            draw_bore(ctx, legend, run, job, view)?;
            draw_entry_exit(ctx, legend, entry, exit, tol)?;
            if let Some((c, r)) = bit {
                draw_bit(ctx, legend, c, r)?;
            }
            draw_marks(ctx, legend, s, run, json)
        },
    )
}

/// The hull (filled above its bottom, up to `hull_top`) and its clearance envelope.
fn draw_hull(
    ctx: &mut Ctx<'_, '_>,
    legend: &mut Legend,
    hull: &[(f64, f64)],
    envelope: &[(f64, f64)],
    hull_top: f64,
    clearance_m: f64,
) -> DrawResult {
    // the hull: everything above its bottom
    let mut poly = hull.to_vec();
    poly.push((hull[hull.len() - 1].0, hull_top));
    poly.push((hull[0].0, hull_top));
    ctx.draw_series(std::iter::once(Polygon::new(
        finite(poly),
        HULL.mix(0.35).filled(),
    )))?;
    ctx.draw_series(LineSeries::new(
        finite(hull.iter().copied()),
        HULL.stroke_width(3),
    ))?;
    legend.add("hull bottom", Swatch::Line(HULL, 3));
    ctx.draw_series(DashedLineSeries::new(
        finite(envelope.iter().copied()),
        8,
        5,
        ENVELOPE.stroke_width(2),
    ))?;
    legend.add(
        format!("clearance envelope (bottom + {clearance_m} m)"),
        Swatch::Dashed(ENVELOPE, 2),
    );
    Ok(())
}

/// The seabed and the layer boundaries above the view's bottom `y_bottom`, labelled.
fn draw_layers(
    ctx: &mut Ctx<'_, '_>,
    legend: &mut Legend,
    layers: &[(f64, String)],
    x: (f64, f64),
    y_bottom: f64,
) -> DrawResult {
    // the seabed and the layer boundaries
    let label_style = (FONT, 14.0)
        .into_font()
        .color(&LAYER)
        .pos(Pos::new(HPos::Left, VPos::Bottom));
    for (i, (top, name)) in layers.iter().enumerate() {
        if !(top.is_finite() && *top < y_bottom) {
            continue;
        }
        ctx.draw_series(LineSeries::new(
            vec![(x.0, *top), (x.1, *top)],
            LAYER.mix(if i == 0 { 0.9 } else { 0.6 }).stroke_width(1),
        ))?;
        if i == 1 {
            legend.add("soil layer boundary", Swatch::Line(LAYER, 1));
        }
        let text = if i == 0 {
            format!("seabed; layer 0: {name}")
        } else {
            format!("layer {i}: {name} (from {top} m)")
        };
        let dx = 0.01 * (x.1 - x.0);
        ctx.draw_series(std::iter::once(Text::new(
            text,
            (x.0 + dx, *top),
            label_style.clone(),
        )))?;
    }
    Ok(())
}

/// The 2σ ellipse of the estimated bit: centre `c`, semi-axes `r`, in the view's coordinates.
fn ellipse(c: (f64, f64), r: (f64, f64)) -> Vec<(f64, f64)> {
    (0..=72)
        .map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / 72.0;
            (c.0 + r.0 * a.cos(), c.1 + r.1 * a.sin())
        })
        .collect()
}

/// The estimated bit and its 2σ ellipse.
fn draw_bit(
    ctx: &mut Ctx<'_, '_>,
    legend: &mut Legend,
    c: (f64, f64),
    r: (f64, f64),
) -> DrawResult {
    ctx.draw_series(LineSeries::new(ellipse(c, r), BIT.stroke_width(1)))?;
    ctx.draw_series(std::iter::once(Circle::new(c, 4, BIT.filled())))?;
    legend.add("estimated bit", Swatch::Dot(BIT, 4));
    legend.add("bit uncertainty (2 sd)", Swatch::Line(BIT, 1));
    Ok(())
}

/// The bore and its stages, in the view `view` ((north, TVD) or (north, east)): the path of G
/// (a re-plan: the bore so far, then the planned rest dashed), every steer stage thick from a
/// triangle at its start, every drill stage's end a dot, every stage's number at its start
/// (steers below the bore, drills above), and MD ticks every round step with their MD.
fn draw_bore(
    ctx: &mut Ctx<'_, '_>,
    legend: &mut Legend,
    run: &BoreRun,
    job: Option<&JobSoFar>,
    view: impl Fn(&[f64; 3]) -> (f64, f64),
) -> DrawResult {
    let pts = |sts: &[BoreStation]| finite(sts.iter().map(|st| view(&xyz(st))));
    let first = job.map_or(0, |j| j.stations.min(run.stations.len()).saturating_sub(1));
    match job {
        None => {
            ctx.draw_series(LineSeries::new(pts(&run.stations), BORE.stroke_width(2)))?;
            legend.add("drill stage (end: dot)", Swatch::Line(BORE, 2));
        }
        Some(_) => {
            ctx.draw_series(LineSeries::new(
                pts(&run.stations[..=first]),
                DRILLED.stroke_width(4),
            ))?;
            legend.add("drilled so far (survey)", Swatch::Line(DRILLED, 4));
            ctx.draw_series(DashedLineSeries::new(
                pts(&run.stations[first..]),
                7,
                4,
                BORE.stroke_width(2),
            ))?;
            legend.add("planned drill stage (end: dot)", Swatch::Dashed(BORE, 2));
        }
    }
    let planned = &run.stations[first..];
    let number = |n: usize, at: (f64, f64), colour: RGBColor, dy: i32| {
        EmptyElement::at(at)
            + Text::new(
                n.to_string(),
                (0, dy),
                (FONT, 13.0)
                    .into_font()
                    .color(&colour)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            )
    };
    let mut steered = false;
    for rec in &run.stages {
        // the stage's stations, from where the one before ended
        let start = planned
            .iter()
            .rposition(|st| st.md_m <= rec.md_start_m && st.stage < rec.index)
            .or_else(|| planned.iter().position(|st| st.stage == rec.index));
        let Some(start) = start else { continue };
        let line = finite(
            std::iter::once(&planned[start])
                .chain(
                    planned[start + 1..]
                        .iter()
                        .filter(|st| st.stage == rec.index && st.kind != StationKind::Entry),
                )
                .map(|st| view(&xyz(st))),
        );
        let (Some(&a), Some(&b)) = (line.first(), line.last()) else {
            continue;
        };
        match rec.stage {
            BoreStage::Steer { .. } => {
                ctx.draw_series(LineSeries::new(line, STEER.stroke_width(4)))?;
                ctx.draw_series(std::iter::once(TriangleMarker::new(a, 6, STEER.filled())))?;
                ctx.draw_series(std::iter::once(number(rec.index + 1, a, STEER, 15)))?;
                steered = true;
            }
            BoreStage::Drill { .. } => {
                ctx.draw_series(std::iter::once(Circle::new(b, 3, BORE.filled())))?;
                ctx.draw_series(std::iter::once(number(rec.index + 1, a, BORE, -13)))?;
            }
        }
    }
    if steered {
        legend.add("steer stage (start: triangle)", Swatch::Triangle(STEER, 6));
    }
    legend.add(
        "stage number: steer below, drill above",
        Swatch::Line(STEER, 4),
    );
    draw_md_ticks(ctx, legend, run, planned, &view)
}

/// MD ticks along the planned part of the bore, at a round step (about eight of them).
fn draw_md_ticks(
    ctx: &mut Ctx<'_, '_>,
    legend: &mut Legend,
    run: &BoreRun,
    planned: &[BoreStation],
    view: &impl Fn(&[f64; 3]) -> (f64, f64),
) -> DrawResult {
    let (md0, md1) = (
        planned.first().map_or(0.0, |s| s.md_m),
        run.stations.last().map_or(0.0, |s| s.md_m),
    );
    let step = round_step(md1 - md0, 8.0);
    let mut md = (md0 / step).floor() * step + step;
    let tick_style = (FONT, 12.0)
        .into_font()
        .color(&AXIS_COLOUR)
        .pos(Pos::new(HPos::Center, VPos::Center));
    let mut ticked = false;
    while md < md1 {
        if let Some(p) = at_md(planned, md) {
            let at = view(&p);
            if at.0.is_finite() && at.1.is_finite() {
                ctx.draw_series(std::iter::once(
                    EmptyElement::at(at)
                        + PathElement::new(vec![(0, -5), (0, 5)], AXIS_COLOUR.stroke_width(2))
                        + Text::new(format!("{md:.0} m"), (0, -30), tick_style.clone()),
                ))?;
                ticked = true;
            }
        }
        md += step;
    }
    if ticked {
        legend.add(
            format!("MD tick every {step} m"),
            Swatch::Line(AXIS_COLOUR, 2),
        );
    }
    Ok(())
}

/// The profile's marks (see [`profile_svg`]).
fn draw_marks(
    ctx: &mut Ctx<'_, '_>,
    legend: &mut Legend,
    s: &WreckSpec,
    run: &BoreRun,
    json: Option<&ResultJson>,
) -> DrawResult {
    let Some(j) = json else { return Ok(()) };
    // the stretch under the hull that violates the clearance
    if !j.feasible {
        let mut seg: Vec<(f64, f64)> = Vec::new();
        let mut labelled = false;
        for st in &run.stations {
            let p = st.position_m;
            match s.hull.bottom_at(p.x) {
                Some(b) if p.z - b < s.clearance_m => seg.push((p.x, p.z)),
                _ => flush_violation(ctx, legend, &mut seg, &mut labelled)?,
            }
        }
        flush_violation(ctx, legend, &mut seg, &mut labelled)?;
    }
    if let Some(p) = j.clearance_min_at_m {
        ctx.draw_series(std::iter::once(Cross::new(
            (p[0], p[2]),
            7,
            MARK.stroke_width(3),
        )))?;
        legend.add(
            format!(
                "minimum clearance {:.2} m",
                j.clearance_min_m.unwrap_or(f64::NAN)
            ),
            Swatch::Cross(MARK, 6),
        );
    }
    if let Some(p) = j.surfacing_point_m {
        ctx.draw_series(std::iter::once(TriangleMarker::new(
            (p[0], p[2]),
            8,
            EXIT.filled(),
        )))?;
        legend.add("surfacing point", Swatch::Triangle(EXIT, 6));
    }
    Ok(())
}

/// Draws a violating stretch `seg` (if it has two points or more) and empties it.
fn flush_violation(
    ctx: &mut Ctx<'_, '_>,
    legend: &mut Legend,
    seg: &mut Vec<(f64, f64)>,
    labelled: &mut bool,
) -> DrawResult {
    if seg.len() >= 2 {
        ctx.draw_series(LineSeries::new(seg.clone(), VIOLATION.stroke_width(5)))?;
        if !*labelled {
            legend.add("violates the clearance", Swatch::Line(VIOLATION, 5));
            *labelled = true;
        }
    }
    seg.clear();
    Ok(())
}

/// The entry point and the exit target with its tolerance circle, as both views draw them.
fn draw_entry_exit(
    ctx: &mut Ctx<'_, '_>,
    legend: &mut Legend,
    entry: (f64, f64),
    exit: (f64, f64),
    tol: f64,
) -> DrawResult {
    ctx.draw_series(std::iter::once(Circle::new(entry, 5, ENTRY.filled())))?;
    legend.add("entry", Swatch::Dot(ENTRY, 5));
    ctx.draw_series(LineSeries::new(circle(exit, tol), EXIT.stroke_width(2)))?;
    legend.add(format!("exit target ± {tol} m"), Swatch::Line(EXIT, 2));
    ctx.draw_series(std::iter::once(Cross::new(exit, 5, EXIT.stroke_width(2))))?;
    Ok(())
}

/// The plan view: north against east, the east axis zoomed to the bore's lateral extent (see
/// the module doc), with a scale bar under the plot.
pub fn plan_view_svg(
    title: &str,
    s: &WreckSpec,
    run: &BoreRun,
    job: Option<&JobSoFar>,
) -> Result<String, PlotError> {
    let view = |p: &[f64; 3]| (p[0], p[1]);
    let path = finite(run.stations.iter().map(|st| view(&xyz(st))));
    let entry = (s.bore.entry_m.x, s.bore.entry_m.y);
    let exit = (s.exit_m.x, s.exit_m.y);
    let tol = s.exit_tolerance_m;
    let bit = job.map(|j| {
        (
            (j.bit_m[0], j.bit_m[1]),
            (2.0 * j.bit_sd_m[0], 2.0 * j.bit_sd_m[1]),
        )
    });
    let (h0, h1) = s.hull.extent();
    let x = extent(
        path.iter()
            .map(|p| p.0)
            .chain([entry.0, exit.0 - tol, exit.0 + tol, h0, h1]),
        0.04,
        0.5,
    );
    // the bore's lateral extent (with the target's tolerance and the bit's uncertainty)
    let (ey0, ey1) = extent(
        path.iter()
            .map(|p| p.1)
            .chain([entry.1, exit.1 - tol, exit.1 + tol])
            .chain(bit.iter().flat_map(|(c, r)| [c.1 - r.1, c.1 + r.1])),
        0.15,
        0.25,
    );
    // east grows down the page: the figure is the crossing seen from above, north to the right
    let y = (ey1, ey0);
    let plot = (
        f64::from(WRECK_SIZE_PX.0 - 110),
        f64::from(WRECK_SIZE_PX.1 - 110),
    );
    let exaggeration = ((x.1 - x.0) / plot.0) / ((ey1 - ey0) / plot.1);
    let label = format!("east (m; scale ×{:.0} the north's)", exaggeration.max(1.0));
    let mut keep: Vec<Keep> = vec![path.clone(), circle(exit, tol), vec![entry]];
    if let Some((c, r)) = bit {
        keep.push(ellipse(c, r));
    }
    render(title, ("north (m)", &label), x, y, &keep, |ctx, legend| {
        let (ya, yb) = (ctx.y_range().start, ctx.y_range().end);
        ctx.draw_series(std::iter::once(Rectangle::new(
            [(h0, ya), (h1, yb)],
            HULL.mix(0.2).filled(),
        )))?;
        legend.add("hull (north extent)", Swatch::Band(HULL, 0.2));
        draw_bore(ctx, legend, run, job, view)?;
        draw_entry_exit(ctx, legend, entry, exit, tol)?;
        if let Some((c, r)) = bit {
            draw_bit(ctx, legend, c, r)?;
        }
        draw_scale_bar(ctx)
    })
}

/// A scale bar under the plot's lower left corner: a round north length and a round east
/// length, each drawn at the plot's scale and labelled.
fn draw_scale_bar(ctx: &mut Ctx<'_, '_>) -> DrawResult {
    let (xr, yr) = (ctx.x_range(), ctx.y_range());
    let (x0, y0) = ctx.backend_coord(&(xr.start, yr.start));
    let (x1, y1) = ctx.backend_coord(&(xr.end, yr.end));
    let _ = (x0, y0);
    let north_per_px = (xr.end - xr.start) / f64::from((x1 - x0).max(1));
    let east_per_px = (yr.start - yr.end).abs() / f64::from((y0 - y1).abs().max(1));
    let ln = round_step(120.0 * north_per_px, 1.0) / 2.0;
    let le = round_step(24.0 * east_per_px, 1.0) / 2.0;
    let (wn, he) = (
        (ln / north_per_px).round() as i32,
        (le / east_per_px).round() as i32,
    );
    // under the plot's lower left corner, left of the axis title (px of the plotting area)
    let area = ctx.plotting_area().strip_coord_spec();
    let (ox, oy) = (-60, area.dim_in_pixel().1 as i32 + 38);
    let bar = TEXT_COLOUR.stroke_width(2);
    area.draw(&PathElement::new(vec![(ox, oy), (ox + wn, oy)], bar))?;
    area.draw(&PathElement::new(vec![(ox, oy - he), (ox, oy)], bar))?;
    area.draw(&Text::new(
        format!("scale: {ln} m north, {le} m east"),
        (ox + wn + 8, oy - he / 2),
        (FONT, 12.0)
            .into_font()
            .color(&TEXT_COLOUR)
            .pos(Pos::new(HPos::Left, VPos::Center)),
    ))?;
    Ok(())
}
