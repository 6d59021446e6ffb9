//! SVG figures like the paper's, rendered with `plotters` into in-memory strings.
//!
//! One theme ([`theme`]: size, fonts, palette), one chart helper ([`chart`]: the frame of every
//! x-y figure, and [`line_chart`]), and the figures that need no domain types: [`stage`],
//! [`bands`] (the model and predictive bands of study records), [`residuals`] (their
//! standardised residuals, the posterior predictive check) and [`sensitivity`] (tornado
//! charts). The paper's Figs. 5-17 ([`crate::paper::figures`]) and a crossing's profile and plan view
//! ([`crate::wreck::figures`]) sit in their domains' folders, on this theme and these helpers,
//! so that no module imports one that imports it.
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

pub mod bands;
pub mod chart;
pub mod residuals;
pub mod sensitivity;
pub mod stage;
pub(crate) mod style;
pub mod theme;

pub use bands::{band_chart, BandPanel, BandPoint};
pub use chart::{line_chart, line_chart_sized, LineChart, PlotError, Series};
pub use residuals::{residual_chart, ResidualPoint, Z90};
pub use sensitivity::{tornado_chart, TornadoBar, TornadoPanel};
pub(crate) use stage::poses_at_times;
pub use stage::{path_with_poses, stage_figures, PathCase, Pose};

#[cfg(test)]
mod tests;
