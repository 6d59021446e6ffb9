//! The figures of a wreck crossing: the side profile and the plan view, as SVG text.
//!
//! - [`profile_svg`]: north against TVD (TVD down): the hull's bottom (filled, the hull being
//!   above it), the clearance envelope (bottom + required clearance, dashed), the seabed and the
//!   soil layer boundaries (labelled horizontal lines), the bore path (the path of G), the
//!   entry, and the exit target with its tolerance.
//! - [`plan_view_svg`]: north (right) against east (down the page), as seen from above, at
//!   equal scales: the bore path, the hull's north
//!   extent (shaded band), the entry, and the exit target with its tolerance circle.
//!
//! The look is the one theme of [`crate::figures::theme`] (font family, palette, text colours); these figures draw
//! filled polygons, dashed lines and text, which [`crate::plots::line_chart`] does not, so they
//! are rendered here with `plotters` directly. Nothing here touches the file system, and
//! non-finite points are dropped. Failures come back as [`PlotError::Drawing`].

use mudpen_core::bore::{BoreRun, BoreStage, StationKind};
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

/// Lays out title, mesh and axes over `x` × `y` (`y.0` at the bottom of the plot, `y.1` at the
/// top; `y.0 > y.1` turns the axis downward), lets
/// `draw` add the content, then the legend at `legend` and a frame.
fn render<F>(
    title: &str,
    labels: (&str, &str),
    x: (f64, f64),
    y: (f64, f64),
    legend: SeriesLabelPosition,
    draw: F,
) -> Result<String, PlotError>
where
    F: FnOnce(&mut Ctx<'_, '_>) -> DrawResult,
{
    let err = |e: DrawingAreaErrorKind<std::io::Error>| PlotError::Drawing {
        figure: title.to_owned(),
        message: e.to_string(),
    };
    let mut svg = String::new();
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
        draw(&mut ctx).map_err(err)?;
        ctx.configure_series_labels()
            .position(legend)
            .margin(8)
            .legend_area_size(30)
            .label_font((FONT, 15.0).into_font().color(&TEXT_COLOUR))
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(190, 190, 190).stroke_width(1))
            .draw()
            .map_err(err)?;
        ctx.plotting_area()
            .draw(&Rectangle::new(
                [(x.0, y.0), (x.1, y.1)],
                AXIS_COLOUR.stroke_width(1),
            ))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

fn swatch(colour: RGBColor, width: u32) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(width))
}

/// The side profile: north against TVD, TVD down (see the module doc). Vertical scales are
/// exaggerated to fit the crossing's length. With the measures `json`, it also marks the
/// stage boundaries (steer stages drawn over the bore and their starts as triangles, drill
/// ends as dots), the point of minimum clearance, the surfacing point, the verdict in the
/// title and, for an infeasible bore, the stretch that violates the clearance.
pub fn profile_svg(
    title: &str,
    w: &WreckScenario,
    run: &BoreRun,
    json: Option<&ResultJson>,
) -> Result<String, PlotError> {
    let title = match json {
        Some(j) if j.feasible => format!("{title}: feasible"),
        Some(_) => format!("{title}: INFEASIBLE"),
        None => title.to_owned(),
    };
    let title = title.as_str();
    let s = &w.spec;
    let hull = &s.hull.points;
    let path = finite(
        run.stations
            .iter()
            .map(|st| (st.position_m.x, st.position_m.z)),
    );
    let entry = (s.bore.entry_m.x, s.bore.entry_m.z);
    let exit = (s.exit_m.x, s.exit_m.z);
    let tol = s.exit_tolerance_m;
    let hull_min = hull.iter().map(|p| p.1).fold(0.0_f64, f64::min);
    let hull_top = hull_min - 0.6;
    let envelope: Vec<(f64, f64)> = hull.iter().map(|&(n, z)| (n, z + s.clearance_m)).collect();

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
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    // room below the deepest point for the legend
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

    render(
        title,
        (
            "north (m)",
            "TVD below seabed (m, down; vertical scale exaggerated)",
        ),
        x,
        y,
        SeriesLabelPosition::LowerRight,
        |ctx| {
            // the hull: everything above its bottom
            let mut poly = hull.clone();
            poly.push((hull[hull.len() - 1].0, hull_top));
            poly.push((hull[0].0, hull_top));
            ctx.draw_series(std::iter::once(Polygon::new(
                finite(poly),
                HULL.mix(0.35).filled(),
            )))?;
            ctx.draw_series(LineSeries::new(
                finite(hull.iter().copied()),
                HULL.stroke_width(3),
            ))?
            .label("hull bottom")
            .legend(swatch(HULL, 3));
            ctx.draw_series(DashedLineSeries::new(
                finite(envelope.iter().copied()),
                8,
                5,
                ENVELOPE.stroke_width(2),
            ))?
            .label(format!("clearance envelope (bottom + {} m)", s.clearance_m))
            .legend(swatch(ENVELOPE, 2));
            // the seabed and the layer boundaries
            let label_style = (FONT, 14.0)
                .into_font()
                .color(&LAYER)
                .pos(Pos::new(HPos::Left, VPos::Bottom));
            for (i, (top, name)) in layers.iter().enumerate() {
                if !(top.is_finite() && *top < y.0) {
                    continue;
                }
                let line = ctx.draw_series(LineSeries::new(
                    vec![(x.0, *top), (x.1, *top)],
                    LAYER.mix(if i == 0 { 0.9 } else { 0.6 }).stroke_width(1),
                ))?;
                if i == 1 {
                    line.label("soil layer boundary").legend(swatch(LAYER, 1));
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
            draw_bore_entry_exit(ctx, &path, entry, exit, tol)?;
            draw_marks(ctx, s, run, json)
        },
    )
}

/// The profile's marks (see [`profile_svg`]).
fn draw_marks(
    ctx: &mut Ctx<'_, '_>,
    s: &WreckSpec,
    run: &BoreRun,
    json: Option<&ResultJson>,
) -> DrawResult {
    // steer stages over the bore, and the stage boundaries
    let mut first_steer = true;
    for rec in &run.stages {
        let pts = finite(
            run.stations
                .iter()
                .filter(|st| st.stage == rec.index && st.kind != StationKind::Entry)
                .map(|st| (st.position_m.x, st.position_m.z)),
        );
        match rec.stage {
            BoreStage::Steer { .. } => {
                if let Some(p) = pts.first() {
                    ctx.draw_series(std::iter::once(TriangleMarker::new(*p, 6, STEER.filled())))?;
                }
                let l = ctx.draw_series(LineSeries::new(pts, STEER.stroke_width(4)))?;
                if first_steer {
                    l.label("steer stage (start: triangle)")
                        .legend(swatch(STEER, 4));
                    first_steer = false;
                }
            }
            BoreStage::Drill { .. } => {
                if let Some(p) = pts.last() {
                    ctx.draw_series(std::iter::once(Circle::new(*p, 3, BORE.filled())))?;
                }
            }
        }
    }
    let Some(j) = json else { return Ok(()) };
    // the stretch under the hull that violates the clearance
    if !j.feasible {
        let mut seg: Vec<(f64, f64)> = Vec::new();
        let mut labelled = false;
        for st in &run.stations {
            let p = st.position_m;
            match s.hull.bottom_at(p.x) {
                Some(b) if p.z - b < s.clearance_m => seg.push((p.x, p.z)),
                _ => flush_violation(ctx, &mut seg, &mut labelled)?,
            }
        }
        flush_violation(ctx, &mut seg, &mut labelled)?;
    }
    if let Some(p) = j.clearance_min_at_m {
        ctx.draw_series(std::iter::once(Cross::new(
            (p[0], p[2]),
            7,
            MARK.stroke_width(3),
        )))?
        .label(format!(
            "minimum clearance {:.2} m",
            j.clearance_min_m.unwrap_or(f64::NAN)
        ))
        .legend(|(x, y)| Cross::new((x + 11, y), 6, MARK.stroke_width(3)));
    }
    if let Some(p) = j.surfacing_point_m {
        ctx.draw_series(std::iter::once(TriangleMarker::new(
            (p[0], p[2]),
            8,
            EXIT.filled(),
        )))?
        .label("surfacing point")
        .legend(|(x, y)| TriangleMarker::new((x + 11, y), 6, EXIT.filled()));
    }
    Ok(())
}

/// Draws a violating stretch `seg` (if it has two points or more) and empties it.
fn flush_violation(
    ctx: &mut Ctx<'_, '_>,
    seg: &mut Vec<(f64, f64)>,
    labelled: &mut bool,
) -> DrawResult {
    if seg.len() >= 2 {
        let l = ctx.draw_series(LineSeries::new(seg.clone(), VIOLATION.stroke_width(5)))?;
        if !*labelled {
            l.label("violates the clearance")
                .legend(swatch(VIOLATION, 5));
            *labelled = true;
        }
    }
    seg.clear();
    Ok(())
}

/// The bore's path, the entry point and the exit target with its tolerance circle, as both
/// views draw them.
fn draw_bore_entry_exit(
    ctx: &mut Ctx<'_, '_>,
    path: &[(f64, f64)],
    entry: (f64, f64),
    exit: (f64, f64),
    tol: f64,
) -> DrawResult {
    ctx.draw_series(LineSeries::new(path.iter().copied(), BORE.stroke_width(2)))?
        .label("bore (path of G)")
        .legend(swatch(BORE, 2));
    ctx.draw_series(std::iter::once(Circle::new(entry, 5, ENTRY.filled())))?
        .label("entry")
        .legend(|(x, y)| Circle::new((x + 11, y), 5, ENTRY.filled()));
    ctx.draw_series(LineSeries::new(circle(exit, tol), EXIT.stroke_width(2)))?
        .label(format!("exit target ± {tol} m"))
        .legend(swatch(EXIT, 2));
    ctx.draw_series(std::iter::once(Cross::new(exit, 5, EXIT.stroke_width(2))))?;
    Ok(())
}

/// The plan view: north against east at equal scales (see the module doc).
pub fn plan_view_svg(title: &str, s: &WreckSpec, run: &BoreRun) -> Result<String, PlotError> {
    let path = finite(
        run.stations
            .iter()
            .map(|st| (st.position_m.x, st.position_m.y)),
    );
    let entry = (s.bore.entry_m.x, s.bore.entry_m.y);
    let exit = (s.exit_m.x, s.exit_m.y);
    let tol = s.exit_tolerance_m;
    let (h0, h1) = s.hull.extent();
    let x = extent(
        path.iter()
            .map(|p| p.0)
            .chain([entry.0, exit.0 - tol, exit.0 + tol, h0, h1]),
        0.04,
        0.5,
    );
    let (ey0, ey1) = extent(
        path.iter()
            .map(|p| p.1)
            .chain([entry.1, exit.1 - tol, exit.1 + tol]),
        0.1,
        0.5,
    );
    // equal scales: the east range gets the plot's aspect of the north range
    let plot = (
        f64::from(WRECK_SIZE_PX.0 - 110),
        f64::from(WRECK_SIZE_PX.1 - 110),
    );
    let per_px = ((x.1 - x.0) / plot.0).max((ey1 - ey0) / plot.1);
    let c = 0.5 * (ey0 + ey1);
    let half = 0.5 * per_px * plot.1;
    // east grows down the page: the figure is the crossing seen from above, north to the right
    let y = (c + half, c - half);
    render(
        title,
        ("north (m)", "east (m)"),
        x,
        y,
        SeriesLabelPosition::UpperLeft,
        |ctx| {
            ctx.draw_series(std::iter::once(Rectangle::new(
                [(h0, y.0), (h1, y.1)],
                HULL.mix(0.2).filled(),
            )))?
            .label("hull (north extent)")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 22, y + 5)], HULL.mix(0.2).filled()));
            draw_bore_entry_exit(ctx, &path, entry, exit, tol)
        },
    )
}
