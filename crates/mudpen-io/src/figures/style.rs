//! How the series of one figure are told apart besides their colour: dash patterns and
//! markers, spread along each curve, and the legend swatches that show them.

use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};

use super::theme::*;

/// How a series is told apart from the others of its figure besides its colour: a dash
/// pattern and a marker shape, so that curves drawn on top of each other stay visible (and
/// readable in grey). The first series of a figure is solid; a figure with one series has no
/// markers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SeriesStyle {
    /// (dash, gap) lengths in px; `None` is a solid line.
    pub(super) dash: Option<(u32, u32)>,
    /// Marker shape, `None` for no markers.
    pub(super) marker: Option<MarkerShape>,
    /// Where along the curve the first marker sits, as a fraction of the marker spacing, so
    /// that the markers of coinciding curves do not cover each other.
    pub(super) phase: f64,
}

/// Marker shapes, in the order the series of a figure take them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum MarkerShape {
    Circle,
    Triangle,
    Square,
    Cross,
    Diamond,
}

/// Dash patterns, in the order the series of a figure take them.
pub(crate) const DASHES: [Option<(u32, u32)>; 5] = [
    None,
    Some((10, 5)),
    Some((3, 4)),
    Some((16, 5)),
    Some((7, 3)),
];
pub(crate) const MARKERS: [MarkerShape; 5] = [
    MarkerShape::Circle,
    MarkerShape::Triangle,
    MarkerShape::Square,
    MarkerShape::Cross,
    MarkerShape::Diamond,
];
/// Markers per curve, spread evenly along its length on screen.
pub(crate) const MARKERS_PER_SERIES: usize = 8;
/// Marker half-size, px.
pub(crate) const MARKER_PX: i32 = 4;

impl SeriesStyle {
    /// The style of series `i` of `n`.
    pub(super) fn of(i: usize, n: usize) -> Self {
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
pub(crate) fn draw_marker<DB: DrawingBackend>(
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
pub(crate) struct Marker {
    pub(super) at: (f64, f64),
    pub(super) shape: MarkerShape,
    pub(super) colour: RGBColor,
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
pub(crate) struct Swatch {
    pub(super) at: BackendCoord,
    pub(super) style: SeriesStyle,
    pub(super) colour: RGBColor,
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
pub(crate) fn marker_points(
    points: &[(f64, f64)],
    spans: (f64, f64),
    phase: f64,
) -> Vec<(f64, f64)> {
    along_length(points, spans, phase, MARKERS_PER_SERIES)
}

/// `count` points spread evenly along the polyline's length (in units of the axis spans),
/// shifted by `phase` of the spacing; each is the first vertex at or past its arc length.
pub(crate) fn along_length(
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
pub(crate) fn distance_to_polyline(p: (f64, f64), line: &[(f64, f64)], spans: (f64, f64)) -> f64 {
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
