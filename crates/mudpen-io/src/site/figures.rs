//! The figures of a planned wire (plotters, SVG): the side profile along the wire (the hull's
//! section cut by the wire's vertical plane, the planner's conservative profile, the mudline
//! along the wire and the bore) and the plan view (the hull's footprint and the bore).

use contour::ContourBuilder;
use mudpen_core::site::grid::{Grid, Mudline};
use nalgebra::Vector3;
use plotters::prelude::*;

use super::plan::SitePlan;
use super::schema::{Site, Wire};

/// The most contour levels a plan view draws: the interval grows (1, 2, 5, 10, ... m) until
/// the mudline's range holds at most this many.
pub const MAX_CONTOUR_LEVELS: usize = 20;

/// The size of the side profile, px.
pub const SITE_FIGURE_PX: (u32, u32) = (1000, 520);

const HULL: RGBColor = RGBColor(120, 80, 50);
const PROFILE: RGBColor = RGBColor(190, 160, 130);
const MUD: RGBColor = RGBColor(90, 120, 60);
const BORE: RGBColor = RGBColor(30, 100, 200);
const MARK: RGBColor = RGBColor(215, 25, 28);

type Res = Result<String, anyhow::Error>;

fn draw_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing a site figure: {e:?}")
}

/// The segments where the plane y = 0 of the wire frame cuts the triangle `t` (x, z).
fn cut(t: &[Vector3<f64>; 3]) -> Option<((f64, f64), (f64, f64))> {
    let mut pts = Vec::with_capacity(2);
    for k in 0..3 {
        let (a, b) = (t[k], t[(k + 1) % 3]);
        if (a.y <= 0.0 && b.y > 0.0) || (a.y > 0.0 && b.y <= 0.0) {
            let p = a + (b - a) * (a.y / (a.y - b.y));
            pts.push((p.x, p.z));
        }
    }
    (pts.len() == 2).then(|| (pts[0], pts[1]))
}

/// What the side profile draws, in (along the wire, depth below the datum), m.
struct ProfileData {
    section: Vec<((f64, f64), (f64, f64))>,
    bore: Vec<(f64, f64)>,
    mud: Vec<(f64, f64)>,
    profile: Vec<(f64, f64)>,
    x: (f64, f64),
}

fn profile_data(w: &Wire, p: &SitePlan) -> ProfileData {
    let f = &p.frame;
    let z0 = f.origin_m.z;
    let mesh = w.site.hull.mesh();
    // the wire frame's depths are below the mudline at the entry: back to the datum's
    let section: Vec<_> = (0..mesh.triangles().len())
        .filter_map(|i| cut(&mesh.triangle(i).map(|v| f.to_wire(&v))))
        .map(|((xa, za), (xb, zb))| ((xa, za + z0), (xb, zb + z0)))
        .collect();
    let bore: Vec<(f64, f64)> = p
        .stations
        .iter()
        .map(|s| {
            let q = f.to_wire(&s.position_m);
            (q.x, q.z + z0)
        })
        .collect();
    let (x0, x1) = bore
        .iter()
        .map(|b| b.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    let (x0, x1) = (x0 - 3.0, x1 + 3.0);
    let n = ((x1 - x0) / 0.5).ceil() as usize;
    let mud: Vec<(f64, f64)> = (0..=n)
        .filter_map(|k| {
            let x = x0 + (x1 - x0) * k as f64 / n as f64;
            let s = f.to_site(&Vector3::new(x, 0.0, 0.0));
            w.site.mudline.depth_at(s.x, s.y).ok().map(|z| (x, z))
        })
        .collect();
    let profile = p
        .spec
        .hull
        .points
        .iter()
        .map(|&(x, z)| (x, z + z0))
        .collect();
    ProfileData {
        section,
        bore,
        mud,
        profile,
        x: (x0, x1),
    }
}

/// The side profile along the wire: distance along the wire from the entry against depth
/// below the datum, down (vertical scale exaggerated).
pub fn site_profile_svg(w: &Wire, p: &SitePlan) -> Res {
    let f = &p.frame;
    let z0 = f.origin_m.z;
    let ProfileData {
        section,
        bore,
        mud,
        profile,
        x: (x0, x1),
    } = profile_data(w, p);
    let depths = bore
        .iter()
        .chain(&mud)
        .map(|q| q.1)
        .chain(section.iter().flat_map(|(a, b)| [a.1, b.1]));
    let (top, deep) = depths.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| {
        (a.min(z), b.max(z))
    });
    let pad = 0.1 * (deep - top).max(1.0);
    let min_at = f.to_wire(&Vector3::from(p.judge.clearance_at_m));
    let title = format!(
        "{}: side profile along the wire ({})",
        w.toml.title.as_deref().unwrap_or("wire"),
        if p.feasible { "feasible" } else { "INFEASIBLE" }
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SITE_FIGURE_PX).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(x0..x1, (deep + pad)..(top - pad))
            .map_err(draw_err)?;
        c.configure_mesh()
            .x_desc("along the wire from the entry (m)")
            .y_desc(format!("depth below {} (m, down)", w.site.datum))
            .draw()
            .map_err(draw_err)?;
        c.draw_series(LineSeries::new(profile, PROFILE.stroke_width(2)))
            .map_err(draw_err)?
            .label("planner's profile (conservative)")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], PROFILE.stroke_width(2)));
        c.draw_series(
            section
                .iter()
                .map(|&(a, b)| PathElement::new([a, b], HULL.stroke_width(2))),
        )
        .map_err(draw_err)?
        .label("hull section in the wire's plane")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], HULL.stroke_width(2)));
        c.draw_series(LineSeries::new(mud, MUD.stroke_width(2)))
            .map_err(draw_err)?
            .label("mudline")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], MUD.stroke_width(2)));
        c.draw_series(LineSeries::new(bore, BORE.stroke_width(3)))
            .map_err(draw_err)?
            .label("bore")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BORE.stroke_width(3)));
        c.draw_series(std::iter::once(Circle::new(
            (min_at.x, min_at.z + z0),
            5,
            MARK.filled(),
        )))
        .map_err(draw_err)?
        .label(format!("min 3D clearance {:.2} m", p.judge.clearance_m))
        .legend(|(x, y)| Circle::new((x + 10, y), 5, MARK.filled()));
        c.configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

/// A bore of a plan view: its label, its centreline (site frame) and its exit target with the
/// tolerance, m.
#[derive(Debug, Clone)]
pub struct PlanViewBore {
    /// The legend's label.
    pub label: String,
    /// The centreline's (north, east, depth) points, m.
    pub points: Vec<Vector3<f64>>,
    /// The exit target (north, east), m.
    pub target_m: (f64, f64),
    /// The exit tolerance, m.
    pub tolerance_m: f64,
}

/// The plan view: east against north, the hull's footprint and the bore, with the entry, the
/// exit target and its tolerance; for a gridded mudline, its contours ([`mudline_contours`]).
pub fn site_plan_view_svg(w: &Wire, p: &SitePlan) -> Res {
    let bore = PlanViewBore {
        label: "bore".into(),
        points: p.stations.iter().map(|s| s.position_m).collect(),
        target_m: (w.exit_m.x, w.exit_m.y),
        tolerance_m: w.toml.exit.tolerance_m,
    };
    let title = format!("{}: plan view", w.toml.title.as_deref().unwrap_or("wire"));
    plan_view_svg(&w.site, &title, &[bore])
}

/// The bores' colours in a plan view of several: a qualitative palette (Okabe-Ito).
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
];

/// The plan view of a site with any number of bores (see [`site_plan_view_svg`]); one bore is
/// drawn in the bore colour, several in a qualitative palette, each with its label.
pub fn plan_view_svg(site: &Site, title: &str, bores: &[PlanViewBore]) -> Res {
    let fp = site.hull.mesh().footprint();
    let mut outline: Vec<(f64, f64)> = fp.corners().iter().map(|c| (c.y, c.x)).collect();
    outline.push(outline[0]);
    let lines: Vec<Vec<(f64, f64)>> = bores
        .iter()
        .map(|b| b.points.iter().map(|v| (v.y, v.x)).collect())
        .collect();
    let (e0, e1, n0, n1) = square_view(outline.iter().chain(lines.iter().flatten()));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (700, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(e0..e1, n0..n1)
            .map_err(draw_err)?;
        c.configure_mesh()
            .x_desc("east (m)")
            .y_desc("north (m)")
            .draw()
            .map_err(draw_err)?;
        if let Mudline::Grid(g) = &site.mudline {
            let (step, lines) = mudline_contours(g);
            let grey = RGBColor(150, 150, 150);
            let mut first = true;
            for line in lines {
                let series = c
                    .draw_series(LineSeries::new(line.points, grey.stroke_width(1)))
                    .map_err(draw_err)?;
                if first {
                    series
                        .label(format!("mudline contours every {step} m below the datum"))
                        .legend(move |(x, y)| {
                            PathElement::new([(x, y), (x + 20, y)], grey.stroke_width(1))
                        });
                    first = false;
                }
            }
        }
        c.draw_series(std::iter::once(Polygon::new(
            outline.clone(),
            HULL.mix(0.3).filled(),
        )))
        .map_err(draw_err)?;
        c.draw_series(LineSeries::new(outline, HULL.stroke_width(2)))
            .map_err(draw_err)?
            .label("hull footprint")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], HULL.stroke_width(2)));
        for (k, (b, line)) in bores.iter().zip(lines).enumerate() {
            let colour = if bores.len() == 1 {
                BORE
            } else {
                PALETTE[k % PALETTE.len()]
            };
            c.draw_series(LineSeries::new(line, colour.stroke_width(3)))
                .map_err(draw_err)?
                .label(b.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(3))
                });
        }
        for (k, b) in bores.iter().enumerate() {
            let (target, tol) = ((b.target_m.1, b.target_m.0), b.tolerance_m);
            let ring: Vec<(f64, f64)> = (0..=48)
                .map(|j| {
                    let a = std::f64::consts::TAU * j as f64 / 48.0;
                    (target.0 + tol * a.cos(), target.1 + tol * a.sin())
                })
                .collect();
            let series = c
                .draw_series(LineSeries::new(ring, MARK.stroke_width(1)))
                .map_err(draw_err)?;
            if k == 0 {
                series
                    .label("exit target and tolerance")
                    .legend(|(x, y)| Circle::new((x + 10, y), 5, MARK.stroke_width(1)));
            }
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

/// A square view (equal scales: the wider span sets both) around `points` (east, north),
/// with 5 m to spare: (east min, east max, north min, north max).
fn square_view<'a>(points: impl Iterator<Item = &'a (f64, f64)>) -> (f64, f64, f64, f64) {
    let (mut e0, mut e1, mut n0, mut n1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(e, n) in points {
        (e0, e1, n0, n1) = (e0.min(e), e1.max(e), n0.min(n), n1.max(n));
    }
    // equal scales: the wider span sets both
    let half = 0.5 * (e1 - e0).max(n1 - n0) + 5.0;
    let (ce, cn) = (0.5 * (e0 + e1), 0.5 * (n0 + n1));
    (ce - half, ce + half, cn - half, cn + half)
}

/// A contour of the mudline: its depth below the datum and its polyline (east, north), m.
#[derive(Debug, Clone, PartialEq)]
pub struct ContourLine {
    /// The depth below the datum, m.
    pub level_m: f64,
    /// The vertices, (east, north), m.
    pub points: Vec<(f64, f64)>,
}

/// The mudline's contours, traced by marching squares (the `contour` crate) on the grid's
/// bilinear surface: at whole multiples of the interval (1 m, or 2, 5, 10, ... m, so that at
/// most [`MAX_CONTOUR_LEVELS`] levels fall in the grid's range). Each vertex lies on a grid
/// edge where the linear interpolation between its two nodes equals the level, so it is on
/// the bilinear mudline. Returns the interval, m, and the polylines, cut where they leave the
/// grid's nodes or meet nodata.
pub fn mudline_contours(g: &Grid) -> (f64, Vec<ContourLine>) {
    let s = g.spec();
    let finite = s.values.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return (1.0, Vec::new());
    }
    let count = |step: f64| (hi / step).floor() - (lo / step).ceil() + 1.0;
    let step = (0..)
        .map(|k| [1.0, 2.0, 5.0][k % 3] * 10f64.powi((k / 3) as i32))
        .find(|&step| count(step) <= MAX_CONTOUR_LEVELS as f64)
        .expect("a large enough interval");
    let levels: Vec<f64> = (((lo / step).ceil() as i64)..=((hi / step).floor() as i64))
        .map(|k| k as f64 * step)
        .collect();
    // d3-contour's convention: value i sits at the centre of pixel i, i.e. at i + 0.5
    let builder = ContourBuilder::new(s.cols, s.rows, true)
        .x_origin(s.origin_east_m - 0.5 * s.cell_east_m)
        .y_origin(s.origin_north_m - 0.5 * s.cell_north_m)
        .x_step(s.cell_east_m)
        .y_step(s.cell_north_m);
    let Ok(lines) = builder.lines(&s.values, &levels) else {
        return (step, Vec::new());
    };
    let (north_min, north_max, east_min, east_max) = g.extent();
    let tol_e = 1e-9 * s.cell_east_m.max(1.0);
    let tol_n = 1e-9 * s.cell_north_m.max(1.0);
    let inside = |e: f64, n: f64| {
        e.is_finite()
            && n.is_finite()
            && (east_min - tol_e..=east_max + tol_e).contains(&e)
            && (north_min - tol_n..=north_max + tol_n).contains(&n)
    };
    let mut out = Vec::new();
    let mut keep = |level_m: f64, run: &mut Vec<(f64, f64)>| {
        if run.len() >= 2 {
            out.push(ContourLine {
                level_m,
                points: std::mem::take(run),
            });
        }
        run.clear();
    };
    for line in &lines {
        let level = line.threshold();
        for ls in line.geometry() {
            let mut run: Vec<(f64, f64)> = Vec::new();
            for p in ls.points() {
                if inside(p.x(), p.y()) {
                    run.push((p.x(), p.y()));
                } else {
                    keep(level, &mut run);
                }
            }
            keep(level, &mut run);
        }
    }
    (step, out)
}

#[cfg(test)]
mod tests {
    use super::{mudline_contours, MAX_CONTOUR_LEVELS};
    use mudpen_core::site::grid::{Grid, GridSpec};
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// On seeded grids (a slope, a scour pit and noise, some with nodata), every contour
    /// vertex lies on the bilinear mudline at its level, inside the grid, and every level in
    /// the range is traced; the interval keeps the levels at most `MAX_CONTOUR_LEVELS`.
    #[test]
    fn contour_vertices_lie_on_the_mudline_at_their_level() {
        for seed in 0..12u64 {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            let (rows, cols) = (rng.random_range(3..30), rng.random_range(3..30));
            let (ce, cn) = (rng.random_range(0.5..5.0), rng.random_range(0.5..5.0));
            let slope = rng.random_range(0.0..0.3);
            let depth = rng.random_range(5.0..40.0);
            let mut values = Vec::with_capacity(rows * cols);
            for r in 0..rows {
                for c in 0..cols {
                    let (n, e) = (r as f64 * cn, c as f64 * ce);
                    let pit = 2.0 * (-((n - 20.0).powi(2) + (e - 15.0).powi(2)) / 80.0).exp();
                    values.push(depth + slope * n + pit + rng.random_range(-0.3..0.3));
                }
            }
            if seed % 4 == 3 {
                values[rows * cols / 2] = f64::NAN;
            }
            let g = Grid::new(GridSpec {
                origin_east_m: rng.random_range(-50.0..50.0),
                origin_north_m: rng.random_range(-50.0..50.0),
                cell_east_m: ce,
                cell_north_m: cn,
                rows,
                cols,
                values: values.clone(),
            })
            .unwrap();
            let (step, lines) = mudline_contours(&g);
            let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
            let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let levels = (hi / step).floor() - (lo / step).ceil() + 1.0;
            assert!(
                levels <= MAX_CONTOUR_LEVELS as f64,
                "seed {seed}: {levels} levels"
            );
            for l in &lines {
                assert!(l.points.len() >= 2);
                for &(e, n) in &l.points {
                    // a cell with a nodata corner has no bilinear depth (its edges between
                    // two data nodes still carry contours)
                    let z = match g.depth_at(n, e) {
                        Ok(z) => z,
                        Err(_) if seed % 4 == 3 => continue,
                        Err(err) => panic!("seed {seed}: vertex ({e}, {n}): {err}"),
                    };
                    assert!(
                        (z - l.level_m).abs() < 1e-9 * depth,
                        "seed {seed}: vertex ({e}, {n}) at {z} m on the {} m contour",
                        l.level_m
                    );
                }
            }
            // every level strictly inside the range is traced somewhere
            let mut k = (lo / step).ceil() as i64;
            while (k as f64) * step < hi {
                let level = k as f64 * step;
                if level > lo {
                    assert!(
                        lines.iter().any(|l| l.level_m == level),
                        "seed {seed}: no {level} m contour in [{lo}, {hi}]"
                    );
                }
                k += 1;
            }
        }
    }
}
