//! The tornado chart of a sensitivity study.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::chart::*;
use super::theme::*;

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
/// use mudpen_io::figures::{tornado_chart, TornadoBar, TornadoPanel};
/// let panel = TornadoPanel {
///     title: "theta_final_deg".into(),
///     bars: vec![
///         TornadoBar { label: "k3_n_m".into(), value: -0.4, flagged: false },
///         TornadoBar { label: "propulsion_n".into(), value: 1.2, flagged: false },
///     ],
/// };
/// let svg = tornado_chart("Sensitivities", "S = ∂ln y / ∂ln p", &[panel], 20)?;
/// assert!(svg.contains("propulsion_n") && svg.contains("∂ln y"));
/// # Ok::<(), mudpen_io::figures::PlotError>(())
/// ```
pub fn tornado_chart(
    title: &str,
    x_label: &str,
    panels: &[TornadoPanel],
    max_bars: usize,
) -> Result<String, PlotError> {
    const PANEL_W_PX: u32 = 720;
    const BAR_PX: u32 = 24;
    const PANEL_EXTRA_PX: u32 = 130;
    const TITLE_PX: u32 = 50;
    let err = PlotError::drawing(title);
    let sorted = sorted_bars(panels, max_bars);
    let any_flag = sorted.iter().flatten().any(|b| b.flagged);
    let x_desc = if any_flag {
        format!("{x_label}   (* flagged)")
    } else {
        x_label.to_owned()
    };
    let longest = sorted
        .iter()
        .flatten()
        .map(|b| bar_label(b).chars().count())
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
    titled_svg(title, size, |_, area| {
        let cells = area.split_evenly((rows, cols));
        for ((panel, bars), cell) in panels.iter().zip(&sorted).zip(&cells) {
            tornado_panel(cell, panel, bars, label_area_px, &x_desc).map_err(err)?;
        }
        Ok(())
    })
}

/// Each panel's bars: finite, largest |value| first (ties by label), at most `max_bars`.
fn sorted_bars(panels: &[TornadoPanel], max_bars: usize) -> Vec<Vec<&TornadoBar>> {
    panels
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
        .collect()
}

/// A bar's category label: flagged bars end in `*`.
fn bar_label(b: &TornadoBar) -> String {
    if b.flagged {
        format!("{} *", b.label)
    } else {
        b.label.clone()
    }
}

/// The value written at a bar's end: signed, 3 decimals, or in exponent form below 1e-3.
fn bar_value_text(v: f64) -> String {
    if v == 0.0 {
        "0".to_owned()
    } else if v.abs() < 1e-3 {
        format!("{v:+.1e}")
    } else {
        format!("{v:+.3}")
    }
}

/// One panel of the tornado chart in its cell.
fn tornado_panel(
    cell: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    panel: &TornadoPanel,
    bars: &[&TornadoBar],
    label_area_px: u32,
    x_desc: &str,
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    use plotters::coord::combinators::BindKeyPoints;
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
    let names: Vec<String> = bars.iter().map(|b| bar_label(b)).collect();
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
        .build_cartesian_2d(-xr..xr, (0..100 * n).with_key_points(centres.clone()))?;
    let x_span = 2.0 * xr;
    let fx = move |v: &f64| tick_label(*v, x_span);
    let fy = |v: &i32| {
        centres
            .iter()
            .position(|c| c == v)
            .map(|k| names[k].clone())
            .unwrap_or_default()
    };
    themed_mesh(&mut ctx.configure_mesh())
        .disable_y_mesh()
        .x_labels(7)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .x_desc(x_desc)
        .draw()?;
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
    }))?;
    ctx.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, 0), (0.0, 100 * n)],
        AXIS_COLOUR.stroke_width(1),
    )))?;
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
        let shown = bar_value_text(v);
        Text::new(shown, (v + gap, c), text(anchor))
    }))?;
    ctx.plotting_area().draw(&Rectangle::new(
        [(-xr, 0), (xr, 100 * n)],
        AXIS_COLOUR.stroke_width(1),
    ))?;
    Ok(())
}
