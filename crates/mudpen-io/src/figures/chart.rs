//! The chart helper: [`line_chart`] and the frame that every x-y figure is drawn in (axis
//! ranges, ticks, the legend placed where no curve runs, headroom), with its error type.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters_backend::BackendCoord;
use thiserror::Error;

use super::style::*;
use super::theme::*;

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

impl PlotError {
    /// The error of a failed drawing call in the figure titled `figure`, for `map_err`.
    pub(crate) fn drawing(
        figure: &str,
    ) -> impl Fn(DrawingAreaErrorKind<std::io::Error>) -> PlotError + Copy + '_ {
        move |e| PlotError::Drawing {
            figure: figure.to_owned(),
            message: e.to_string(),
        }
    }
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

/// Renders a [`LineChart`] as an 800 × 500 px SVG document ([`line_chart_sized`] at the
/// figures' common size).
///
/// ```
/// use mudpen_io::figures::{line_chart, LineChart, Series};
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
/// # Ok::<(), mudpen_io::figures::PlotError>(())
/// ```
pub fn line_chart(chart: &LineChart) -> Result<String, PlotError> {
    line_chart_sized(chart, SIZE_PX)
}

/// Renders a [`LineChart`] as an SVG document of `size_px` (width, height) with the common
/// font sizes: a smaller chart has relatively larger text, for panels that are shown side by
/// side at the width of one figure.
///
/// ```
/// use mudpen_io::figures::{line_chart_sized, LineChart, Series};
/// let s = [Series::new("", vec![(0.0, 0.0), (1.0, 2.0)])];
/// let chart = LineChart {
///     title: "Deflection",
///     x_label: "t (s)",
///     y_label: "θ (deg)",
///     series: &s,
///     invert_y: false,
///     equal_aspect: false,
/// };
/// let svg = line_chart_sized(&chart, (600, 450))?;
/// assert!(svg.starts_with("<svg width=\"600\" height=\"450\""));
/// # Ok::<(), mudpen_io::figures::PlotError>(())
/// ```
pub fn line_chart_sized(chart: &LineChart, size_px: (u32, u32)) -> Result<String, PlotError> {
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
        size_px,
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

/// Legend texts: labels as given on a one-item figure, `"{fallback} N"` for empty labels when
/// there are several items.
pub(crate) fn legend_labels<'a>(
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

/// Titles, axis options and legend of a figure.
pub(crate) struct Frame<'a> {
    pub(super) title: &'a str,
    pub(super) x_label: &'a str,
    pub(super) y_label: &'a str,
    pub(super) invert_y: bool,
    pub(super) equal_aspect: bool,
    pub(super) pad_x: bool,
    /// Legend entries in series order; empty: no legend.
    pub(super) legend: Vec<String>,
    /// Polylines (data coordinates) the legend box must not cover.
    pub(super) obstacles: Vec<Vec<(f64, f64)>>,
    /// The figure's size, px (width, height).
    pub(super) size_px: (u32, u32),
}

/// The finite data extent seen so far.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Bounds {
    pub(super) x: Option<(f64, f64)>,
    pub(super) y: Option<(f64, f64)>,
}

impl Bounds {
    /// Adds the finite points; a point with a non-finite coordinate is ignored entirely.
    pub(super) fn extend(&mut self, points: impl IntoIterator<Item = (f64, f64)>) {
        for (x, y) in points {
            if x.is_finite() && y.is_finite() {
                self.x = Some(self.x.map_or((x, x), |(a, b)| (a.min(x), b.max(x))));
                self.y = Some(self.y.map_or((y, y), |(a, b)| (a.min(y), b.max(y))));
            }
        }
    }

    /// The data spans (x, y), 1 where a span is empty or zero.
    pub(super) fn spans(&self) -> (f64, f64) {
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
pub(crate) struct Ranges {
    pub(super) x: (f64, f64),
    pub(super) y: (f64, f64),
}

/// Widens a degenerate (empty or zero-width) range and adds `pad` of the span on each side.
pub(crate) fn axis_range(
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
pub(crate) fn equalize(r: Ranges, plot_px: (u32, u32)) -> Ranges {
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
pub(crate) fn tick_label(v: f64, span: f64) -> String {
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
pub(crate) fn legend_box(corner: usize, size_px: (f64, f64), plot_px: (f64, f64)) -> [f64; 4] {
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
pub(crate) fn corner_hits(
    frame: &Frame,
    r: &Ranges,
    plot_px: (f64, f64),
    size_px: (f64, f64),
) -> [usize; 4] {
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
pub(crate) fn legend_style() -> TextStyle<'static> {
    (FONT, LEGEND_SIZE).into_font().color(&TEXT_COLOUR)
}

/// The legend box size, px, as plotters will lay it out.
pub(crate) fn legend_size_px(labels: &[String]) -> (f64, f64) {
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

pub(crate) type Ctx<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
pub(crate) type DrawResult = Result<(), DrawingAreaErrorKind<std::io::Error>>;

/// A curve counts as lying on another when this fraction of its points is within
/// [`OVERLAP_TOLERANCE`] of it.
pub(crate) const OVERLAP_FRACTION: f64 = 0.95;
/// Distance, in units of the axis spans, under which a point lies on a curve (about 2 px).
pub(crate) const OVERLAP_TOLERANCE: f64 = 0.004;

/// Appends a note to the label of every curve drawn on top of another over its whole length,
/// so that the legend says why a case seems to be missing: "(coincides with X)" when the two
/// lie on each other (on the later of the two), "(lies on X)" when this one is a part of X.
pub(crate) fn with_overlap_notes(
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
pub(crate) fn draw_polyline(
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

/// The SVG text of a figure of `size` px: a white page titled `title`, on which `draw(root,
/// area)` draws (`area`: the page below the title); then the page is presented. A failed
/// drawing call names the figure.
pub(crate) fn titled_svg<F>(title: &str, size: (u32, u32), draw: F) -> Result<String, PlotError>
where
    F: FnOnce(
        &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
        DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    ) -> Result<(), PlotError>,
{
    let err = PlotError::drawing(title);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let area = root
            .margin(8, 0, 0, 0)
            .titled(title, (FONT, TITLE_SIZE).into_font().color(&TEXT_COLOUR))
            .map_err(err)?;
        draw(&root, area)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Lays out the figure (title, mesh, axes), lets `draw` add the content, adds the legend and a
/// frame, and returns the SVG text.
pub(crate) fn render<F>(frame: &Frame, bounds: Bounds, draw: F) -> Result<String, PlotError>
where
    F: FnOnce(&mut Ctx<'_, '_>) -> DrawResult,
{
    let figure = frame.title;
    let err = PlotError::drawing(figure);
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
        let root = SVGBackend::with_string(&mut svg, frame.size_px).into_drawing_area();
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
        let legend_pos = legend_position(frame, &mut ranges, plot_px);
        let y_range = if frame.invert_y {
            ranges.y.1..ranges.y.0
        } else {
            ranges.y.0..ranges.y.1
        };
        let mut ctx = builder()
            .build_cartesian_2d(ranges.x.0..ranges.x.1, y_range)
            .map_err(err)?;
        draw_mesh(&mut ctx, frame, &ranges).map_err(err)?;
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

/// Where the legend goes: the first corner whose box no data crosses, or the upper right
/// with the range stretched at the screen top so that the data clears the box; `None`
/// without a legend.
fn legend_position(
    frame: &Frame,
    ranges: &mut Ranges,
    plot_px: (u32, u32),
) -> Option<SeriesLabelPosition> {
    if frame.legend.is_empty() {
        None
    } else {
        let plot = (f64::from(plot_px.0), f64::from(plot_px.1));
        let size = legend_size_px(&frame.legend);
        let hits = corner_hits(frame, ranges, plot, size);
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
                *ranges = equalize(*ranges, plot_px);
            }
        }
        Some(match free {
            Some(1) => SeriesLabelPosition::UpperLeft,
            Some(2) => SeriesLabelPosition::LowerRight,
            Some(3) => SeriesLabelPosition::LowerLeft,
            _ => SeriesLabelPosition::UpperRight,
        })
    }
}

/// The mesh, tick labels and axis descriptions.
fn draw_mesh(ctx: &mut Ctx<'_, '_>, frame: &Frame, ranges: &Ranges) -> DrawResult {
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
        .draw()?;
    Ok(())
}
