//! The one look of every mudpen figure: sizes, fonts and colours.
//!
//! Every figure module draws with these constants, so that all figures share the size, the
//! font family and the palette.

use plotters::prelude::*;

/// Figure size, px.
pub(crate) const SIZE_PX: (u32, u32) = (800, 500);
/// Font family of all text; resolved by the SVG viewer.
pub(crate) const FONT: &str = "sans-serif";
/// Font sizes in plotters units (plotters' SVG backend writes `font-size` = size / 1.24).
pub(crate) const TITLE_SIZE: f64 = 27.0;
pub(crate) const AXIS_DESC_SIZE: f64 = 20.0;
pub(crate) const TICK_SIZE: f64 = 17.0;
pub(crate) const LEGEND_SIZE: f64 = 17.0;
pub(crate) const POSE_LABEL_SIZE: f64 = 18.0;
/// Legend box: inner margin and the width reserved for the line swatch, px.
pub(crate) const LEGEND_MARGIN_PX: u32 = 10;
pub(crate) const LEGEND_SWATCH_PX: u32 = 34;
/// Distance of the legend box from the plot frame, px (fixed by plotters).
pub(crate) const LEGEND_OFFSET_PX: f64 = 5.0;
/// Fraction of the data span added on each side of the value axes.
pub(crate) const PAD_FRACTION: f64 = 0.05;
/// Body length of the drawn bit as a multiple of the plate length L (schematic).
pub(crate) const BODY_LENGTH_PER_PLATE: f64 = 2.5;
/// Body width of the drawn bit as a multiple of the plate length L (schematic).
pub(crate) const BODY_WIDTH_PER_PLATE: f64 = 0.25;

/// A colour-blind-tolerant categorical palette (the "category10" set); series cycle through it.
pub(crate) const PALETTE: [RGBColor; 10] = [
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
pub(crate) const TEXT_COLOUR: RGBColor = RGBColor(20, 20, 20);
pub(crate) const AXIS_COLOUR: RGBColor = RGBColor(85, 85, 85);
pub(crate) const MESH_BOLD: RGBColor = RGBColor(220, 220, 220);
pub(crate) const MESH_LIGHT: RGBColor = RGBColor(242, 242, 242);
pub(crate) const LEGEND_BORDER: RGBColor = RGBColor(190, 190, 190);
pub(crate) const PLATE_COLOUR: RGBColor = RGBColor(40, 40, 40);

/// Size of the crossing figures (profile and plan view), px: wider than the others, for a
/// crossing's length.
pub(crate) const WRECK_SIZE_PX: (u32, u32) = (900, 520);
/// Colours of the crossing figures' elements, from the palette where one fits.
pub(crate) const BORE: RGBColor = PALETTE[0];
pub(crate) const HULL: RGBColor = RGBColor(90, 90, 90);
pub(crate) const ENVELOPE: RGBColor = PALETTE[3];
pub(crate) const LAYER: RGBColor = PALETTE[5];
pub(crate) const ENTRY: RGBColor = PALETTE[2];
pub(crate) const EXIT: RGBColor = PALETTE[1];
pub(crate) const STEER: RGBColor = PALETTE[4];
pub(crate) const VIOLATION: RGBColor = RGBColor(200, 0, 0);
pub(crate) const MARK: RGBColor = PALETTE[9];
/// The fill of a predictive band (the band figures' boxes, the residual figures' ±1.645
/// strip): the palette's orange, light enough for the marks drawn over it to show through.
pub(crate) const PREDICTIVE_FILL: RGBAColor = RGBAColor(255, 127, 14, 0.3);

/// The theme's mesh: grid lines, axis, tick and axis-description styles, one light line
/// between bold ones. The caller adds its own labels, formatters and descriptions.
pub(crate) fn themed_mesh<'m, 'a, 'b, X, Y, DB>(
    mesh: &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>,
) -> &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>
where
    X: plotters::coord::ranged1d::Ranged,
    Y: plotters::coord::ranged1d::Ranged,
    DB: DrawingBackend,
{
    mesh.bold_line_style(MESH_BOLD.stroke_width(1))
        .light_line_style(MESH_LIGHT.stroke_width(1))
        .max_light_lines(1)
        .axis_style(AXIS_COLOUR.stroke_width(1))
        .label_style((FONT, TICK_SIZE).into_font().color(&AXIS_COLOUR))
        .axis_desc_style((FONT, AXIS_DESC_SIZE).into_font().color(&TEXT_COLOUR))
}
