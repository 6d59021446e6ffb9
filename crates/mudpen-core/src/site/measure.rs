//! The judge's 3D measures of a bore against a surveyed site, on the points of its path: the
//! bore's stations ([`crate::bore::BoreStation`]) or plain [`Station`]s, through
//! [`PathPoint`] (positions in the site frame: north, east, depth below the datum). The trait
//! keeps this module from importing the bore, which imports the mudline.
//!
//! - **Clearance** ([`clearance`]): the smallest distance from the centreline to the hull
//!   mesh, minus the hole radius ([`crate::site::clearance`]).
//! - **In the soil** ([`first_above_mudline`]): every point of the centreline between the entry
//!   and a given MD (the exit) lies below the mudline; otherwise the first stretch above it,
//!   with its highest point and that point's height above the mudline.
//! - **The exit** ([`exit`]): where the path first comes up through the mudline beyond the
//!   hull's footprint, after passing under it, or why it does not.
//!
//! **Exactness.** Along a straight segment the mudline of a grid is bilinear in each cell, so
//! the depth below the mudline is a quadratic of the segment parameter between the points
//! where the segment crosses the grid's lines. The measures split each segment there
//! ([`Mudline::pieces`]) and are exact to round-off in each piece: the highest point of a
//! quadratic is at its ends or its vertex, and a crossing is bracketed and bisected to 1e-12
//! of the piece.
//! On a flat mudline a segment is one piece.

use nalgebra::{Vector2, Vector3};

use crate::site::clearance::{Clearance, IndexedMesh};
use crate::site::error::SiteError;
use crate::site::grid::{bisect_to_zero, quadratic_vertex, Mudline, MUDLINE_TOL_M};
use crate::site::mesh::Footprint;

/// A point of a bore's path: its measured depth and its position.
pub trait PathPoint {
    /// Measured depth along the path, m.
    fn md_m(&self) -> f64;
    /// Position (north, east, depth below the datum), m.
    fn position_m(&self) -> Vector3<f64>;
}

/// A plain point of a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Station {
    /// Measured depth, m.
    pub md_m: f64,
    /// Position (north, east, depth below the datum), m.
    pub position_m: Vector3<f64>,
}

impl PathPoint for Station {
    fn md_m(&self) -> f64 {
        self.md_m
    }
    fn position_m(&self) -> Vector3<f64> {
        self.position_m
    }
}

/// The centreline of `stations`: their positions, in order.
pub fn centreline<S: PathPoint>(stations: &[S]) -> Vec<Vector3<f64>> {
    stations.iter().map(|s| s.position_m()).collect()
}

/// The clearance of the bore's centreline from the hull (see [`IndexedMesh::clearance`]);
/// `None` for no stations.
pub fn clearance<S: PathPoint>(
    stations: &[S],
    hull: &IndexedMesh,
    hole_radius_m: f64,
) -> Option<Clearance> {
    hull.clearance(&centreline(stations), hole_radius_m)
}

/// The depth of `p` below the mudline, m (negative above it).
pub fn depth_below_mudline(p: &Vector3<f64>, mudline: &Mudline) -> Result<f64, SiteError> {
    Ok(p.z - mudline.depth_at(p.x, p.y)?)
}

/// A stretch of the centreline above the mudline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AboveMudline {
    /// The segment it lies on (stations `segment` to `segment + 1`).
    pub segment: usize,
    /// MD of its highest point, m.
    pub md_m: f64,
    /// Its highest point above the mudline (north, east, depth), m.
    pub position_m: Vector3<f64>,
    /// How far that point is above the mudline, m (> 0).
    pub height_m: f64,
}

/// The point at parameter `s` of the segment from station `a` to `b`: (MD, position).
fn at<S: PathPoint>(a: &S, b: &S, s: f64) -> (f64, Vector3<f64>) {
    let (pa, pb) = (a.position_m(), b.position_m());
    (a.md_m() + s * (b.md_m() - a.md_m()), pa + (pb - pa) * s)
}

/// The highest point above the mudline of the piece [s0, s1] of a segment, where the depth
/// below the mudline `f` is a quadratic: (s, height above the mudline).
fn piece_peak(
    f: impl Fn(f64) -> Result<f64, SiteError>,
    s0: f64,
    s1: f64,
) -> Result<(f64, f64), SiteError> {
    let (f0, fm, f1) = (f(s0)?, f(0.5 * (s0 + s1))?, f(s1)?);
    let mut best = if f0 <= f1 { (s0, -f0) } else { (s1, -f1) };
    if let Some(u) = quadratic_vertex(f0, fm, f1) {
        let s = s0 + u * (s1 - s0);
        let h = -f(s)?;
        if h > best.1 {
            best = (s, h);
        }
    }
    Ok(best)
}

/// The first stretch of the centreline above the mudline (more than [`MUDLINE_TOL_M`] above
/// it) up to MD `until_md_m` (the exit; `f64::INFINITY` for the whole bore), or `None` if it
/// stays in the soil. Errors where the mudline is not known along the path.
pub fn first_above_mudline<S: PathPoint>(
    stations: &[S],
    mudline: &Mudline,
    until_md_m: f64,
) -> Result<Option<AboveMudline>, SiteError> {
    for (segment, w) in stations.windows(2).enumerate() {
        let (a, b) = (&w[0], &w[1]);
        if a.md_m() >= until_md_m {
            break;
        }
        // stop at the exit: the last piece ends at `until_md_m`
        let s_end = if b.md_m() > until_md_m && b.md_m() > a.md_m() {
            (until_md_m - a.md_m()) / (b.md_m() - a.md_m())
        } else {
            1.0
        };
        let f = |s: f64| depth_below_mudline(&at(a, b, s).1, mudline);
        let cuts = mudline.pieces(&a.position_m(), &b.position_m());
        for k in 1..cuts.len() {
            let (s0, s1) = (cuts[k - 1], cuts[k].min(s_end));
            if s0 > s1 {
                break;
            }
            let (s, height_m) = piece_peak(f, s0, s1)?;
            if height_m > MUDLINE_TOL_M {
                let (md_m, position_m) = at(a, b, s);
                return Ok(Some(AboveMudline {
                    segment,
                    md_m,
                    position_m,
                    height_m,
                }));
            }
        }
    }
    if let Some(s) = stations.first().filter(|_| stations.len() == 1) {
        let h = -depth_below_mudline(&s.position_m(), mudline)?;
        if h > MUDLINE_TOL_M {
            return Ok(Some(AboveMudline {
                segment: 0,
                md_m: s.md_m(),
                position_m: s.position_m(),
                height_m: h,
            }));
        }
    }
    Ok(None)
}

/// Where the bore comes out through the mudline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exit {
    /// The segment it lies on (stations `segment` to `segment + 1`).
    pub segment: usize,
    /// MD of the crossing, m.
    pub md_m: f64,
    /// The crossing point (north, east, depth ≈ the mudline's), m.
    pub position_m: Vector3<f64>,
}

/// Why a bore has no exit beyond the hull.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NoExit {
    /// The centreline never passes under the hull's footprint.
    #[error("the bore never passes under the hull's footprint")]
    NeverUnderHull,
    /// After passing under the hull it never comes up through the mudline outside the
    /// footprint.
    #[error("the bore does not come up through the mudline beyond the hull: it ends {end_depth_below_mudline_m:.3} m below it")]
    StaysInSoil {
        /// The last station's depth below the mudline, m.
        end_depth_below_mudline_m: f64,
    },
    /// The mudline is not known along the path.
    #[error(transparent)]
    Mudline(#[from] SiteError),
}

/// Whether the horizontal projection of the segment `a`-`b` meets the footprint.
fn passes_under(a: &Vector3<f64>, b: &Vector3<f64>, footprint: &Footprint) -> bool {
    let (p, q) = (Vector2::new(a.x, a.y), Vector2::new(b.x, b.y));
    if p == q {
        return footprint.contains(p.x, p.y);
    }
    let len = (q - p).norm();
    footprint
        .extent_along(p, q - p)
        .is_some_and(|(s0, s1)| s1 >= 0.0 && s0 <= len)
}

/// Where the path first comes up through the mudline (from below it to within
/// [`MUDLINE_TOL_M`] of it or above it) outside the hull's `footprint`, after the centreline
/// has passed under the footprint; the crossing is interpolated on the segment (exactly, see
/// the module doc). Up-crossings inside the footprint are passed over (the bit would be in
/// the hull: [`first_above_mudline`] reports them).
pub fn exit<S: PathPoint>(
    stations: &[S],
    mudline: &Mudline,
    footprint: &Footprint,
) -> Result<Exit, NoExit> {
    let mut under = false;
    for (segment, w) in stations.windows(2).enumerate() {
        let (a, b) = (&w[0], &w[1]);
        under = under || passes_under(&a.position_m(), &b.position_m(), footprint);
        if !under {
            continue;
        }
        // reaching the mudline to within the bore's tolerance is coming up through it
        let f = |s: f64| Ok(depth_below_mudline(&at(a, b, s).1, mudline)? - MUDLINE_TOL_M);
        let cuts = mudline.pieces(&a.position_m(), &b.position_m());
        for k in 1..cuts.len() {
            let (s0, s1) = (cuts[k - 1], cuts[k]);
            let (f0, f1) = (f(s0)?, f(s1)?);
            if f0 <= 0.0 {
                continue;
            }
            // the first point at or above the mudline in the piece: its end, or the vertex of
            // the quadratic if it dips there
            let (sp, hp) = piece_peak(f, s0, s1)?;
            let s_up = if f1 <= 0.0 {
                s1
            } else if hp >= 0.0 {
                sp
            } else {
                continue;
            };
            let s = bisect_to_zero(&f, s0, s_up)?;
            let (md_m, position_m) = at(a, b, s);
            if !footprint.contains(position_m.x, position_m.y) {
                return Ok(Exit {
                    segment,
                    md_m,
                    position_m,
                });
            }
        }
    }
    match (under, stations.last()) {
        (true, Some(last)) => Err(NoExit::StaysInSoil {
            end_depth_below_mudline_m: depth_below_mudline(&last.position_m(), mudline)?,
        }),
        _ => Err(NoExit::NeverUnderHull),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::site::clearance::{clearance_brute, HOLE_RADIUS_M};
    use crate::site::generate::{generate_site, SiteOptions};
    use crate::site::grid::{Grid, GridSpec};
    use std::sync::Arc;

    /// Stations through `points`, MD the length along them.
    fn stations(points: &[[f64; 3]]) -> Vec<Station> {
        let mut md = 0.0;
        let mut out: Vec<Station> = Vec::new();
        for p in points {
            let p = Vector3::from(*p);
            if let Some(last) = out.last() {
                md += (p - last.position_m).norm();
            }
            out.push(Station {
                md_m: md,
                position_m: p,
            });
        }
        out
    }

    fn square(n0: f64, n1: f64, e0: f64, e1: f64) -> Footprint {
        Footprint::of_points(
            [(n0, e0), (n0, e1), (n1, e0), (n1, e1)].map(|(n, e)| Vector2::new(n, e)),
        )
    }

    fn grid(values: Vec<f64>, rows: usize, cols: usize, cell: f64) -> Mudline {
        Mudline::Grid(Arc::new(
            Grid::new(GridSpec {
                origin_east_m: 0.0,
                origin_north_m: 0.0,
                cell_east_m: cell,
                cell_north_m: cell,
                rows,
                cols,
                values,
            })
            .unwrap(),
        ))
    }

    #[test]
    fn the_exit_on_a_flat_and_on_a_tilted_mudline() {
        let hull = square(20.0, 40.0, -5.0, 5.0);
        let flat = Mudline::Flat { depth_m: 10.0 };
        let path = stations(&[
            [0.0, 0.0, 10.0],
            [10.0, 0.0, 15.0],
            [50.0, 0.0, 15.0],
            [60.0, 0.0, 10.0],
            [62.0, 0.0, 9.0],
        ]);
        let e = exit(&path, &flat, &hull).unwrap();
        assert_eq!(e.segment, 2);
        // within the surfacing tolerance (1e-9 m of depth) of the station on the mudline
        assert!(
            (e.position_m - Vector3::new(60.0, 0.0, 10.0)).norm() < 1e-8,
            "{e:?}"
        );
        assert!((e.md_m - path[3].md_m).abs() < 1e-8);
        assert_eq!(first_above_mudline(&path, &flat, e.md_m).unwrap(), None);
        assert!(
            first_above_mudline(&path, &flat, f64::INFINITY)
                .unwrap()
                .is_some(),
            "past the exit it is out"
        );
        // the mudline z = 10 + north / 20, on a 5 m grid: the up-leg (50, 0, 15) → (70, 0, 5)
        // crosses it at s = 2.5 / 11
        let values = (0..21)
            .flat_map(|r| (0..3).map(move |_| 10.0 + 5.0 * r as f64 / 20.0))
            .collect();
        let tilted = grid(values, 21, 3, 5.0);
        let path = stations(&[
            [0.0, 2.0, 10.0],
            [10.0, 2.0, 15.0],
            [50.0, 2.0, 15.0],
            [70.0, 2.0, 5.0],
        ]);
        let e = exit(&path, &tilted, &hull).unwrap();
        let s = 2.5 / 11.0;
        let want = Vector3::new(50.0 + 20.0 * s, 2.0, 15.0 - 10.0 * s);
        assert!(
            (e.position_m - want).norm() < 1e-8,
            "{:?} vs {want:?}",
            e.position_m
        );
        assert_eq!(first_above_mudline(&path, &tilted, e.md_m).unwrap(), None);
    }

    #[test]
    fn why_there_is_no_exit() {
        let hull = square(20.0, 40.0, -5.0, 5.0);
        let flat = Mudline::Flat { depth_m: 10.0 };
        let beside = stations(&[[0.0, 20.0, 10.0], [30.0, 20.0, 15.0], [60.0, 20.0, 9.0]]);
        assert_eq!(exit(&beside, &flat, &hull), Err(NoExit::NeverUnderHull));
        let deep = stations(&[[0.0, 0.0, 10.0], [30.0, 0.0, 15.0], [60.0, 0.0, 13.0]]);
        let e = exit(&deep, &flat, &hull).unwrap_err();
        assert_eq!(
            e,
            NoExit::StaysInSoil {
                end_depth_below_mudline_m: 3.0
            }
        );
        assert!(e.to_string().contains("ends 3.000 m below it"), "{e}");
        // up inside the footprint only: no exit beyond the hull
        let inside = stations(&[[0.0, 0.0, 10.0], [25.0, 0.0, 15.0], [30.0, 0.0, 9.0]]);
        assert!(matches!(
            exit(&inside, &flat, &hull),
            Err(NoExit::StaysInSoil { .. })
        ));
        let off = stations(&[[0.0, 0.0, 10.0], [30.0, 0.0, 15.0], [90.0, 0.0, 9.0]]);
        let e = exit(&off, &grid(vec![10.0; 4], 2, 2, 50.0), &hull).unwrap_err();
        assert!(
            matches!(e, NoExit::Mudline(SiteError::NotCovered { .. })),
            "{e}"
        );
    }

    #[test]
    fn the_first_stretch_above_the_mudline_is_found_between_stations() {
        let flat = Mudline::Flat { depth_m: 10.0 };
        let path = stations(&[
            [0.0, 0.0, 10.0],
            [10.0, 0.0, 12.0],
            [20.0, 0.0, 9.0],
            [30.0, 0.0, 12.0],
        ]);
        let a = first_above_mudline(&path, &flat, f64::INFINITY)
            .unwrap()
            .unwrap();
        assert_eq!(a.segment, 1);
        assert!((a.height_m - 1.0).abs() < 1e-12 && a.position_m == path[2].position_m);
        // a pit node (north 10, east 10) 2 m deeper: a path 1 m below the rim, passing over it
        // along the grid line east = 10, is 1 m above the pit's bottom
        let mut v = vec![10.0; 9];
        v[4] = 12.0;
        let pit = grid(v, 3, 3, 10.0);
        let path = stations(&[[0.0, 10.0, 11.0], [20.0, 10.0, 11.0]]);
        let a = first_above_mudline(&path, &pit, f64::INFINITY)
            .unwrap()
            .unwrap();
        assert!((a.height_m - 1.0).abs() < 1e-12, "{a:?}");
        assert!((a.position_m - Vector3::new(10.0, 10.0, 11.0)).norm() < 1e-12);
        // across a cell's anti-diagonal the mudline 10 + 2 s (1 − s) peaks mid-cell: a path at
        // 10.3 is 0.2 m above it there, and 0.3 m below it at both stations
        let bump = grid(vec![10.0, 10.0, 10.0, 12.0], 2, 2, 10.0);
        let path = stations(&[[10.0, 0.0, 10.3], [0.0, 10.0, 10.3]]);
        let a = first_above_mudline(&path, &bump, f64::INFINITY)
            .unwrap()
            .unwrap();
        assert!((a.height_m - 0.2).abs() < 1e-12, "{a:?}");
        assert!((a.position_m - Vector3::new(5.0, 5.0, 10.3)).norm() < 1e-12);
        let deeper = stations(&[[10.0, 0.0, 10.6], [0.0, 10.0, 10.6]]);
        assert_eq!(
            first_above_mudline(&deeper, &bump, f64::INFINITY).unwrap(),
            None
        );
    }

    /// Across generated sites: a bore under the hull, 2 m below its lowest point, has the
    /// brute force's clearance, at least 2 m minus the hole; it stays in the soil up to its
    /// exit, which lies beyond the footprint on the mudline.
    #[test]
    fn a_bore_under_generated_sites() {
        for seed in 0..6 {
            let site = generate_site(seed, &SiteOptions::default()).unwrap();
            let hull = IndexedMesh::new(site.mesh.clone());
            let (lo, hi) = site.mesh.bounding_box();
            let p = site.pose.position_m;
            let (s, c) = site.pose.heading_rad.sin_cos();
            let across = Vector2::new(-s, c); // to starboard
            let half = 0.5 * (hi - lo).xy().norm() + 8.0;
            let at = |k: f64| Vector2::new(p.x, p.y) + across * k;
            let mud = |q: Vector2<f64>| site.grid.depth_at(q.x, q.y).unwrap();
            let keel = hi.z + 2.0;
            let (a, b) = (at(-half), at(half));
            let pts: Vec<[f64; 3]> = (0..=80)
                .map(|i| {
                    let k = -half + 2.0 * half * i as f64 / 80.0;
                    let q = at(k);
                    // down from the mudline at the ends, flat at `keel` under the hull
                    let w = ((half - k.abs()) / 6.0).min(1.0);
                    [q.x, q.y, mud(q) + w * (keel - mud(q)).max(0.0)]
                })
                .collect();
            let path = stations(&pts);
            assert!(
                (path[0].position_m.z - mud(a)).abs() < 1e-12
                    && (path[80].position_m.z - mud(b)).abs() < 1e-12
            );
            let c = clearance(&path, &hull, HOLE_RADIUS_M).unwrap();
            let brute = clearance_brute(&site.mesh, &centreline(&path), HOLE_RADIUS_M).unwrap();
            assert!(
                (c.distance_m - brute.distance_m).abs() < 1e-9,
                "seed {seed}"
            );
            assert!(
                c.clearance_m >= 2.0 - HOLE_RADIUS_M - 1e-9,
                "seed {seed}: {c:?}"
            );
            let e = exit(&path, &site.mudline(), &site.mesh.footprint()).unwrap();
            assert!(!site
                .mesh
                .footprint()
                .contains(e.position_m.x, e.position_m.y));
            assert!(
                e.md_m > path[40].md_m,
                "seed {seed}: the exit is past the hull"
            );
            assert!((depth_below_mudline(&e.position_m, &site.mudline()).unwrap()).abs() < 1e-9);
            assert_eq!(
                first_above_mudline(&path, &site.mudline(), e.md_m).unwrap(),
                None,
                "seed {seed}"
            );
        }
    }
}
