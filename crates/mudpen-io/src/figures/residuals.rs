//! The posterior predictive check of study records: each published number's standardised
//! residual against the ±1.645 band, the 90 % interval of a standard normal
//! (docs/calibration.md, "Posterior predictive check").

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::chart::*;
use super::style::*;
use super::theme::*;

/// z of the 95th percentile of the standard normal: ±`Z90` holds 90 % of it.
pub const Z90: f64 = 1.644_853_626_951_472_2;

/// One row of a [`residual_chart`]: a published number's label and standardised residual.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualPoint {
    /// The row's label (case · quantity).
    pub label: String,
    /// The standardised residual r = (published − predictive median) / predictive sd.
    pub residual: f64,
}

/// Height of the residual chart's x-axis area, px.
const X_AXIS_PX: u32 = 62;

/// The standardised residuals of a study's published numbers: one row per point, top to
/// bottom in the given order, r along the x axis, a zero line and the ±[`Z90`] strip shaded
/// in the predictive band's colour. A point inside the strip is a blue dot; one outside is a
/// larger red triangle with its value written beside it. A key under the title names the
/// marks. 900 px wide, 34 px a row. Non-finite residuals are not drawn (their label stays).
///
/// ```
/// use mudpen_io::figures::{residual_chart, ResidualPoint};
/// let pts = [
///     ResidualPoint { label: "soft · z_final_m".into(), residual: -4.0 },
///     ResidualPoint { label: "hard · z_final_m".into(), residual: 0.5 },
/// ];
/// let svg = residual_chart("Study IV.E", &pts)?;
/// assert!(svg.contains("soft · z_final_m") && svg.contains("r = -4.0"));
/// # Ok::<(), mudpen_io::figures::PlotError>(())
/// ```
pub fn residual_chart(title: &str, points: &[ResidualPoint]) -> Result<String, PlotError> {
    const WIDTH_PX: u32 = 900;
    const ROW_PX: u32 = 34;
    const TITLE_PX: u32 = 110;
    let err = PlotError::drawing(title);
    let n = points.len().max(1) as i32;
    let size = (WIDTH_PX, TITLE_PX + X_AXIS_PX + 20 + n as u32 * ROW_PX);
    let finite: Vec<(usize, f64)> = points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.residual.is_finite())
        .map(|(k, p)| (k, p.residual))
        .collect();
    // Symmetric about 0, and always showing the strip with room to spare.
    let reach = finite
        .iter()
        .map(|&(_, r)| r.abs())
        .fold(2.0 * Z90, f64::max);
    let (x0, x1) = axis_range(title, "x", Some((-reach, reach)), PAD_FRACTION * 2.0)?;
    titled_svg(title, size, |root, area| {
        draw_key(root, size.0).map_err(err)?;
        let area = area.margin(TITLE_PX - 45, 0, 0, 0);
        residual_rows(&area, points, &finite, (x0, x1)).map_err(err)
    })
}

/// The rows of [`residual_chart`] on `area`: the 90 % strip, the zero line, each finite
/// residual (inside the strip a dot, outside a triangle with its value written), on an x
/// range `x`.
fn residual_rows(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    points: &[ResidualPoint],
    finite: &[(usize, f64)],
    (x0, x1): (f64, f64),
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    use plotters::coord::combinators::BindKeyPoints;
    let n = points.len().max(1) as i32;
    // Row k (from the top) spans [100 (n − 1 − k), 100 (n − k)] of an integer axis.
    let centre = |k: usize| 100 * (n - 1 - k as i32) + 50;
    let centres: Vec<i32> = (0..points.len()).map(centre).collect();
    let mut ctx = ChartBuilder::on(area)
        .margin_top(4)
        .margin_bottom(10)
        .margin_left(10)
        .margin_right(30)
        .x_label_area_size(X_AXIS_PX)
        .y_label_area_size(360)
        .build_cartesian_2d(x0..x1, (0..100 * n).with_key_points(centres.clone()))?;
    let span = x1 - x0;
    let fx = move |v: &f64| tick_label(*v, span);
    let fy = |v: &i32| {
        centres
            .iter()
            .position(|c| c == v)
            .map(|k| points[k].label.clone())
            .unwrap_or_default()
    };
    themed_mesh(&mut ctx.configure_mesh())
        .disable_y_mesh()
        .x_labels(9)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_desc("r = (published − predictive median) / predictive sd")
        .draw()?;
    ctx.draw_series([Rectangle::new(
        [(-Z90, 0), (Z90, 100 * n)],
        PREDICTIVE_FILL.filled(),
    )])?;
    ctx.draw_series([PathElement::new(
        vec![(0.0, 0), (0.0, 100 * n)],
        TEXT_COLOUR.stroke_width(1),
    )])?;
    let (inside, outside): (Vec<_>, Vec<_>) = finite.iter().partition(|&&(_, r)| r.abs() <= Z90);
    ctx.draw_series(
        inside
            .iter()
            .map(|&(k, r)| Circle::new((r, centre(k)), MARKER_PX + 1, PALETTE[0].filled())),
    )?;
    ctx.draw_series(
        outside
            .iter()
            .map(|&(k, r)| TriangleMarker::new((r, centre(k)), MARKER_PX + 3, VIOLATION.filled())),
    )?;
    let label = TextStyle::from((FONT, LEGEND_SIZE).into_font()).color(&VIOLATION);
    ctx.draw_series(outside.iter().map(|&(k, r)| {
        // Written on the side of the zero line, so that it stays inside the frame.
        let pos = if r > 0.0 {
            Pos::new(HPos::Right, VPos::Center)
        } else {
            Pos::new(HPos::Left, VPos::Center)
        };
        let dx = if r > 0.0 { -0.025 * span } else { 0.025 * span };
        Text::new(
            format!("r = {r:+.1}"),
            (r + dx, centre(k)),
            label.clone().pos(pos),
        )
    }))?;
    Ok(())
}

/// The key of [`residual_chart`], one line under the title: the strip, the two marks.
fn draw_key<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    width_px: u32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let text = TextStyle::from((FONT, LEGEND_SIZE).into_font())
        .color(&TEXT_COLOUR)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let x0 = (width_px as i32 / 2 - 400).max(10);
    let y = 58;
    root.draw(&Rectangle::new(
        [(x0, y - 8), (x0 + 20, y + 8)],
        PREDICTIVE_FILL.filled(),
    ))?;
    root.draw(&Text::new(
        "|r| ≤ 1.645: the 90 % predictive interval",
        (x0 + 28, y),
        text.clone(),
    ))?;
    let x1 = x0 + 400;
    root.draw(&Circle::new((x1, y), MARKER_PX + 1, PALETTE[0].filled()))?;
    root.draw(&Text::new("inside", (x1 + 12, y), text.clone()))?;
    let x2 = x1 + 90;
    root.draw(&TriangleMarker::new(
        (x2, y),
        MARKER_PX + 3,
        VIOLATION.filled(),
    ))?;
    root.draw(&Text::new("outside (value beside it)", (x2 + 14, y), text))
}
