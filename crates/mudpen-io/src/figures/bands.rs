//! The model and predictive bands of study records, like the paper's figures
//! (docs/calibration.md, "Bands in mudpen paper").

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::chart::*;
use super::style::*;
use super::theme::*;

/// One category of a [`BandPanel`]: the model band (p05, p50, p95), the predictive band
/// (p05, p95) and, where there is one, the published number.
#[derive(Debug, Clone, PartialEq)]
pub struct BandPoint {
    /// The category's tick label (a case).
    pub label: String,
    /// The model band: 5th percentile, median and 95th percentile of the model value over the
    /// posterior.
    pub band: (f64, f64, f64),
    /// The predictive band, 5th and 95th percentiles: where a published number should fall
    /// (the model value plus the error model's noise). `None`: not drawn.
    pub predictive: Option<(f64, f64)>,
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

/// The model and predictive bands of study records, like the paper's figures: one panel per
/// quantity, the cases along the x axis, the predictive p05-p95 band as a shaded box behind the
/// model band's p05-p95 error bar with its median as a dot, and the published number as a
/// black cross (a cross outside the shaded box is a number the error model does not explain;
/// outside only the bar, one that differs from the model value by about the model error). A
/// key above the panels names the three marks. Two panels a row; 760 px wide per panel.
/// Non-finite values are not drawn.
///
/// ```
/// use mudpen_io::figures::{band_chart, BandPanel, BandPoint};
/// let p = BandPanel {
///     y_label: "θ (deg)".into(),
///     points: vec![BandPoint {
///         label: "F = 2500 N".into(),
///         band: (9.0, 10.0, 12.0),
///         predictive: Some((8.0, 13.5)),
///         paper: Some(11.0),
///     }],
/// };
/// let svg = band_chart("Study D", &[p])?;
/// assert!(svg.starts_with("<svg") && svg.contains("F = 2500 N"));
/// assert!(svg.contains("model band") && svg.contains("predictive band"));
/// # Ok::<(), mudpen_io::figures::PlotError>(())
/// ```
pub fn band_chart(title: &str, panels: &[BandPanel]) -> Result<String, PlotError> {
    // 760 px a panel, as the report's two-panel figures (`paper::figures::PHASE_PANEL_PX`):
    // two side by side show their text at 0.9 of a single figure's in a 1400 px window.
    const PANEL_PX: (u32, u32) = (760, 380);
    const TITLE_PX: u32 = 130;
    let err = PlotError::drawing(title);
    let cols = if panels.len() > 1 { 2 } else { 1 };
    let rows = panels.len().div_ceil(cols).max(1);
    let size = (
        cols as u32 * PANEL_PX.0,
        TITLE_PX + rows as u32 * PANEL_PX.1,
    );
    titled_svg(title, size, |root, area| {
        draw_key(root, size.0).map_err(err)?;
        let area = area.margin(80, 0, 0, 0);
        let cells = area.split_evenly((rows, cols));
        for (panel, cell) in panels.iter().zip(&cells) {
            band_panel(title, cell, panel)?;
        }
        Ok(())
    })
}

/// One panel of [`band_chart`] in its cell: the predictive boxes, the bands with their
/// medians, and the paper's values.
fn band_panel(
    title: &str,
    cell: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    panel: &BandPanel,
) -> Result<(), PlotError> {
    use plotters::coord::combinators::BindKeyPoints;
    const CAP_HALF: i32 = 12;
    // Half-width of the predictive box, in the x axis' units (a category spans 100).
    const BOX_HALF: i32 = 24;
    let err = PlotError::drawing(title);
    // Category k spans [100 k, 100 k + 100] of an integer axis (exact ticks).
    let n = panel.points.len().max(1) as i32;
    let centres: Vec<i32> = (0..panel.points.len() as i32)
        .map(|k| 100 * k + 50)
        .collect();
    let mut bounds = Bounds::default();
    for p in &panel.points {
        let (lo, mid, hi) = p.band;
        bounds.extend([(0.0, lo), (0.0, mid), (0.0, hi)]);
        if let Some((plo, phi)) = p.predictive {
            bounds.extend([(0.0, plo), (0.0, phi)]);
        }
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
    themed_mesh(&mut ctx.configure_mesh())
        .disable_x_mesh()
        .y_labels(6)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .y_desc(panel.y_label.as_str())
        .draw()
        .map_err(err)?;
    let finite = |p: &&BandPoint| {
        let (lo, mid, hi) = p.band;
        lo.is_finite() && mid.is_finite() && hi.is_finite()
    };
    let boxes = panel.points.iter().zip(&centres).filter_map(|(p, &c)| {
        p.predictive
            .filter(|(lo, hi)| lo.is_finite() && hi.is_finite())
            .map(|(lo, hi)| {
                Rectangle::new(
                    [(c - BOX_HALF, lo), (c + BOX_HALF, hi)],
                    PREDICTIVE_FILL.filled(),
                )
            })
    });
    ctx.draw_series(boxes).map_err(err)?;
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
    ctx.draw_series(bars.map(|(p, &c)| Circle::new((c, p.band.1), MARKER_PX, PALETTE[0].filled())))
        .map_err(err)?;
    let papers: Vec<(i32, f64)> = panel
        .points
        .iter()
        .zip(&centres)
        .filter_map(|(p, &c)| p.paper.filter(|v| v.is_finite()).map(|v| (c, v)))
        .collect();
    if !papers.is_empty() {
        ctx.draw_series(
            papers
                .iter()
                .map(|&(c, v)| Cross::new((c, v), MARKER_PX + 1, TEXT_COLOUR.stroke_width(2))),
        )
        .map_err(err)?;
    }
    Ok(())
}

/// The key of [`band_chart`], three lines under the title, each a swatch and its meaning.
fn draw_key<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    width_px: u32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let text = TextStyle::from((FONT, LEGEND_SIZE).into_font())
        .color(&TEXT_COLOUR)
        .pos(Pos::new(HPos::Left, VPos::Center));
    // Centred on a line of about 62 characters of 8 px.
    let x0 = (width_px as i32 / 2 - 270).max(10);
    let (sx, tx) = (x0 + 14, x0 + 40);
    let rows = [52, 78, 104];
    root.draw(&Rectangle::new(
        [(sx - 10, rows[0] - 8), (sx + 10, rows[0] + 8)],
        PREDICTIVE_FILL.filled(),
    ))?;
    root.draw(&Text::new(
        "predictive band (90 %): where a published number should fall",
        (tx, rows[0]),
        text.clone(),
    ))?;
    root.draw(&Rectangle::new(
        [(sx - 1, rows[1] - 9), (sx + 1, rows[1] + 9)],
        PALETTE[0].filled(),
    ))?;
    root.draw(&Text::new(
        "model band (90 %): the model value over the posterior; dot: median",
        (tx, rows[1]),
        text.clone(),
    ))?;
    root.draw(&Cross::new(
        (sx, rows[2]),
        MARKER_PX + 1,
        TEXT_COLOUR.stroke_width(2),
    ))?;
    root.draw(&Text::new(
        "\u{d7}: the published number, where the paper gives one",
        (tx, rows[2]),
        text,
    ))
}
