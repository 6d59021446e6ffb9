//! The mudline: a regular grid of surveyed depths with bilinear interpolation, or a flat
//! seabed.
//!
//! A [`Grid`] follows the survey's convention: x east (columns), y north (rows), the value the
//! depth of the mudline below the datum, down positive (the site frame's z). Node (row r,
//! col c) lies at east = `origin_east_m + c · cell_east_m`, north = `origin_north_m + r ·
//! cell_north_m`, and its value is `values[r · cols + c]`. A NaN value is nodata (a gap in the
//! survey); an infinite value is refused.
//!
//! Between nodes the depth is the bilinear interpolant of the cell's four nodes, which is
//! exact for any plane. Its gradient is the interpolant's derivative inside the cell, the
//! slope a steer stage's soil depth changes with. The covered region is the closed rectangle
//! of the nodes: a point outside it is [`SiteError::NotCovered`], and a point whose cell has a
//! nodata corner is [`SiteError::Nodata`], naming the node.
//!
//! Hand-written: bilinear interpolation on a regular grid is a few lines, and the errors name
//! the survey's nodes.

use std::sync::Arc;

use nalgebra::Vector3;

use crate::site::error::SiteError;

/// The depth tolerance of the mudline, m: a point less than this above the mudline is still
/// at it (in the soil), and a path coming up to within this of it has reached it. 1e-9 m: far
/// below any survey's resolution, far above the round-off of depths of tens of metres. The
/// bore's [`crate::bore::SURFACE_TOL_M`] is this tolerance.
pub const MUDLINE_TOL_M: f64 = 1e-9;

/// How far outside a grid's edge, in cells, a point still falls on the edge (the rounding of
/// the edge's coordinate).
pub const EDGE_TOL_CELLS: f64 = 1e-9;

/// The inputs of a [`Grid`] (see the module doc for the layout).
#[derive(Debug, Clone, PartialEq)]
pub struct GridSpec {
    /// East of node (0, 0), m.
    pub origin_east_m: f64,
    /// North of node (0, 0), m.
    pub origin_north_m: f64,
    /// Spacing of the columns (east), m; > 0.
    pub cell_east_m: f64,
    /// Spacing of the rows (north), m; > 0.
    pub cell_north_m: f64,
    /// Number of rows (north), at least 2.
    pub rows: usize,
    /// Number of columns (east), at least 2.
    pub cols: usize,
    /// Depths below the datum, m, row-major (`values[row · cols + col]`); NaN is nodata.
    pub values: Vec<f64>,
}

/// A validated regular grid of mudline depths.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    spec: GridSpec,
}

/// Where a point falls in a grid: its cell (lower-left node) and the fractions across it.
#[derive(Debug, Clone, Copy)]
struct CellAt {
    row: usize,
    col: usize,
    /// Fraction across the cell eastward, [0, 1].
    u: f64,
    /// Fraction across the cell northward, [0, 1].
    v: f64,
}

impl Grid {
    /// Validates `spec`: finite origin, cell sizes finite and > 0, at least 2 × 2 nodes,
    /// `rows · cols` values, none infinite ([`SiteError::GridParam`], [`SiteError::GridValue`]).
    ///
    /// ```
    /// use mudpen_core::site::grid::{Grid, GridSpec};
    /// // a plane 10 m below the datum, deepening by 1 m per 20 m eastward
    /// let values = (0..3).flat_map(|_| (0..3).map(|c| 10.0 + 5.0 * c as f64 / 20.0)).collect();
    /// let g = Grid::new(GridSpec {
    ///     origin_east_m: 0.0, origin_north_m: 0.0, cell_east_m: 5.0, cell_north_m: 5.0,
    ///     rows: 3, cols: 3, values,
    /// })
    /// .unwrap();
    /// assert!((g.depth_at(3.0, 7.5).unwrap() - 10.375).abs() < 1e-12);
    /// assert!(g.depth_at(3.0, 11.0).is_err()); // east of the grid
    /// ```
    pub fn new(spec: GridSpec) -> Result<Self, SiteError> {
        let param = |name, value, expected| {
            Err(SiteError::GridParam {
                name,
                value,
                expected,
            })
        };
        for (name, v) in [
            ("origin_east_m", spec.origin_east_m),
            ("origin_north_m", spec.origin_north_m),
        ] {
            if !v.is_finite() {
                return param(name, v, "a finite coordinate");
            }
        }
        for (name, v) in [
            ("cell_east_m", spec.cell_east_m),
            ("cell_north_m", spec.cell_north_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return param(name, v, "a finite cell size > 0 m");
            }
        }
        for (name, n) in [("rows", spec.rows), ("cols", spec.cols)] {
            if n < 2 {
                return param(name, n as f64, "at least 2 nodes");
            }
        }
        if spec.values.len() != spec.rows * spec.cols {
            return param("values.len", spec.values.len() as f64, "rows × cols values");
        }
        if let Some(i) = spec.values.iter().position(|v| v.is_infinite()) {
            return Err(SiteError::GridValue {
                row: i / spec.cols,
                col: i % spec.cols,
                value: spec.values[i],
            });
        }
        Ok(Self { spec })
    }

    /// The inputs.
    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// The covered rectangle: (north min, north max, east min, east max), m.
    pub fn extent(&self) -> (f64, f64, f64, f64) {
        let s = &self.spec;
        (
            s.origin_north_m,
            s.origin_north_m + (s.rows - 1) as f64 * s.cell_north_m,
            s.origin_east_m,
            s.origin_east_m + (s.cols - 1) as f64 * s.cell_east_m,
        )
    }

    /// The value at node (row, col), m (NaN for nodata). Panics outside the grid.
    pub fn node(&self, row: usize, col: usize) -> f64 {
        self.spec.values[row * self.spec.cols + col]
    }

    /// The (north, east) of node (row, col), m.
    pub fn node_position(&self, row: usize, col: usize) -> (f64, f64) {
        let s = &self.spec;
        (
            s.origin_north_m + row as f64 * s.cell_north_m,
            s.origin_east_m + col as f64 * s.cell_east_m,
        )
    }

    fn not_covered(&self, north_m: f64, east_m: f64) -> SiteError {
        let (north_min_m, north_max_m, east_min_m, east_max_m) = self.extent();
        SiteError::NotCovered {
            north_m,
            east_m,
            north_min_m,
            north_max_m,
            east_min_m,
            east_max_m,
        }
    }

    fn nodata(&self, row: usize, col: usize) -> SiteError {
        let (north_m, east_m) = self.node_position(row, col);
        SiteError::Nodata {
            row,
            col,
            north_m,
            east_m,
        }
    }

    /// The cell of (north, east) and the fractions across it; a point on the far edge falls in
    /// the last cell. A point within [`EDGE_TOL_CELLS`] of a cell outside the edge is on it:
    /// the far edge of [`Self::extent`] (origin + (n − 1) · cell) can land a rounding error
    /// past n − 1 cells.
    fn cell_at(&self, north_m: f64, east_m: f64) -> Result<CellAt, SiteError> {
        let s = &self.spec;
        let x = (east_m - s.origin_east_m) / s.cell_east_m;
        let y = (north_m - s.origin_north_m) / s.cell_north_m;
        let (xmax, ymax) = ((s.cols - 1) as f64, (s.rows - 1) as f64);
        let tol = EDGE_TOL_CELLS;
        if !((-tol..=xmax + tol).contains(&x) && (-tol..=ymax + tol).contains(&y)) {
            return Err(self.not_covered(north_m, east_m));
        }
        let (x, y) = (x.clamp(0.0, xmax), y.clamp(0.0, ymax));
        let col = (x.floor() as usize).min(s.cols - 2);
        let row = (y.floor() as usize).min(s.rows - 2);
        Ok(CellAt {
            row,
            col,
            u: x - col as f64,
            v: y - row as f64,
        })
    }

    /// The four nodes of a cell: [(r, c), (r, c+1), (r+1, c), (r+1, c+1)], or the first nodata.
    fn corners(&self, c: &CellAt) -> Result<[f64; 4], SiteError> {
        let at = [
            (c.row, c.col),
            (c.row, c.col + 1),
            (c.row + 1, c.col),
            (c.row + 1, c.col + 1),
        ];
        let mut z = [0.0; 4];
        for (k, &(r, col)) in at.iter().enumerate() {
            z[k] = self.node(r, col);
            if z[k].is_nan() {
                return Err(self.nodata(r, col));
            }
        }
        Ok(z)
    }

    /// The mudline depth below the datum at (north, east), m: the bilinear interpolant.
    pub fn depth_at(&self, north_m: f64, east_m: f64) -> Result<f64, SiteError> {
        let c = self.cell_at(north_m, east_m)?;
        let [z00, z01, z10, z11] = self.corners(&c)?;
        let south = z00 + c.u * (z01 - z00);
        let north = z10 + c.u * (z11 - z10);
        Ok(south + c.v * (north - south))
    }

    /// The gradient of the mudline depth at (north, east), [∂z/∂north, ∂z/∂east] (m/m): the
    /// derivative of the cell's bilinear interpolant (on a cell edge, of the cell to its north
    /// or east, except at the grid's far edges).
    pub fn gradient_at(&self, north_m: f64, east_m: f64) -> Result<[f64; 2], SiteError> {
        let c = self.cell_at(north_m, east_m)?;
        let [z00, z01, z10, z11] = self.corners(&c)?;
        let d_east = ((1.0 - c.v) * (z01 - z00) + c.v * (z11 - z10)) / self.spec.cell_east_m;
        let d_north = ((1.0 - c.u) * (z10 - z00) + c.u * (z11 - z01)) / self.spec.cell_north_m;
        Ok([d_north, d_east])
    }

    /// Checks that the grid covers the rectangle north [`north_min_m`, `north_max_m`] × east
    /// [`east_min_m`, `east_max_m`] with data: its corners inside the grid
    /// ([`SiteError::NotCovered`], naming the first corner outside: SW, SE, NW, NE) and no nodata
    /// node in a cell that meets it ([`SiteError::Nodata`], naming the node).
    pub fn check_covers(
        &self,
        north_min_m: f64,
        north_max_m: f64,
        east_min_m: f64,
        east_max_m: f64,
    ) -> Result<(), SiteError> {
        let corners = [
            (north_min_m, east_min_m),
            (north_min_m, east_max_m),
            (north_max_m, east_min_m),
            (north_max_m, east_max_m),
        ];
        let mut cells = Vec::with_capacity(4);
        for (n, e) in corners {
            cells.push(self.cell_at(n, e)?);
        }
        let (r0, c0) = (cells[0].row, cells[0].col);
        let (r1, c1) = (cells[3].row + 1, cells[3].col + 1);
        for r in r0..=r1 {
            for c in c0..=c1 {
                if self.node(r, c).is_nan() {
                    return Err(self.nodata(r, c));
                }
            }
        }
        Ok(())
    }
}

/// The mudline: the seabed's surface, as a depth below the datum at every (north, east).
#[derive(Debug, Clone, PartialEq)]
pub enum Mudline {
    /// A flat seabed at `depth_m` below the datum. The bore's own frame is the flat seabed at
    /// depth 0 (TVD below the seabed).
    Flat {
        /// Depth of the seabed below the datum, m.
        depth_m: f64,
    },
    /// A surveyed grid, shared (a site's grid is large and read by every query).
    Grid(Arc<Grid>),
}

impl Default for Mudline {
    /// The flat seabed at depth 0: the bore's TVD is the depth below it.
    fn default() -> Self {
        Mudline::Flat { depth_m: 0.0 }
    }
}

impl Mudline {
    /// The mudline depth below the datum at (north, east), m.
    pub fn depth_at(&self, north_m: f64, east_m: f64) -> Result<f64, SiteError> {
        match self {
            Mudline::Flat { depth_m } => Ok(*depth_m),
            Mudline::Grid(g) => g.depth_at(north_m, east_m),
        }
    }

    /// The gradient of the mudline depth at (north, east), [∂z/∂north, ∂z/∂east] (m/m).
    pub fn gradient_at(&self, north_m: f64, east_m: f64) -> Result<[f64; 2], SiteError> {
        match self {
            Mudline::Flat { .. } => Ok([0.0, 0.0]),
            Mudline::Grid(g) => g.gradient_at(north_m, east_m),
        }
    }

    /// The segment parameters in [0, 1] at which the segment `a`-`b` crosses the mudline's grid
    /// lines, with 0 and 1, sorted: between two of them the mudline is one bilinear patch.
    pub fn pieces(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> Vec<f64> {
        let mut s = vec![0.0, 1.0];
        if let Mudline::Grid(g) = self {
            let spec = g.spec();
            let lines = [
                (a.y, b.y, spec.origin_east_m, spec.cell_east_m, spec.cols),
                (a.x, b.x, spec.origin_north_m, spec.cell_north_m, spec.rows),
            ];
            for (from, to, origin, cell, n) in lines {
                if from == to {
                    continue;
                }
                let (lo, hi) = (from.min(to), from.max(to));
                let k0 = ((lo - origin) / cell).ceil().max(0.0) as usize;
                let k1 = ((hi - origin) / cell).floor().min((n - 1) as f64);
                let mut k = k0;
                while (k as f64) <= k1 {
                    let x = origin + k as f64 * cell;
                    let t = (x - from) / (to - from);
                    if t > 0.0 && t < 1.0 {
                        s.push(t);
                    }
                    k += 1;
                }
            }
            s.sort_by(f64::total_cmp);
            s.dedup();
        }
        s
    }
}

/// A mudline a bore can follow everywhere: a flat one at a finite depth, or a grid with data
/// at every node, extended beyond its edges.
///
/// Beyond the grid the depth is that of the nearest point of its edge (the survey continued
/// level outward), and the gradient has no component across the edge there. So its depth and
/// gradient are defined at every (north, east), and a bore that wanders off the survey keeps
/// a mudline, which its judge ([`crate::site::measure`], on the grid itself) will refuse.
///
/// It also holds a bound of its slope ([`Self::slope_bound`]), so that a bore can tell, from a
/// stage's length alone, that the stage cannot reach the mudline.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ValidMudline(Mudline, f64);

impl ValidMudline {
    /// Validates `mudline`: a flat depth must be finite ([`SiteError::Param`]), a grid must
    /// have no nodata node ([`SiteError::Nodata`], naming the first).
    pub fn new(mudline: Mudline) -> Result<Self, SiteError> {
        match &mudline {
            Mudline::Flat { depth_m } if !depth_m.is_finite() => {
                return Err(SiteError::Param {
                    name: "mudline.depth_m",
                    value: *depth_m,
                    expected: "a finite depth",
                })
            }
            Mudline::Flat { .. } => {}
            Mudline::Grid(g) => {
                if let Some(i) = g.spec.values.iter().position(|v| v.is_nan()) {
                    return Err(g.nodata(i / g.spec.cols, i % g.spec.cols));
                }
            }
        }
        let slope = match &mudline {
            Mudline::Flat { .. } => 0.0,
            Mudline::Grid(g) => g.slope_bound(),
        };
        Ok(Self(mudline, slope))
    }

    /// The mudline.
    pub fn mudline(&self) -> &Mudline {
        &self.0
    }

    /// A bound L of the mudline's slope: |m(p) − m(q)| ≤ L · |p − q| for any two horizontal
    /// positions p, q, m the depth of [`Self::depth_at`] (0 for a flat mudline). In a cell the
    /// bilinear depth's ∂m/∂north is a weighted mean of the cell's two north-going edge
    /// differences, and ∂m/∂east of its two east-going ones, so |∇m| ≤ √(Gn² + Ge²), Gn and Ge
    /// the largest edge differences over the grid divided by the cell; the depth is continuous
    /// across cells, and beyond the grid (the edge's depth continued outward) it varies less.
    pub fn slope_bound(&self) -> f64 {
        self.1
    }

    /// The depth of the mudline below the datum at (north, east), m, extended beyond a grid.
    pub fn depth_at(&self, north_m: f64, east_m: f64) -> f64 {
        match &self.0 {
            Mudline::Flat { depth_m } => *depth_m,
            Mudline::Grid(g) => {
                let (n, e, _, _) = g.clamp(north_m, east_m);
                // inside the grid with data at every node: cannot fail
                g.depth_at(n, e).unwrap_or(f64::NAN)
            }
        }
    }

    /// An upper bound on the mudline's depth over the disc of `radius_m` around (north,
    /// east), m: a flat mudline's depth; on a grid the deepest node of every cell the disc's
    /// bounding square touches (a bilinear cell lies within its nodes' range, and beyond the
    /// grid the mudline is its edge's).
    pub fn deepest_within(&self, north_m: f64, east_m: f64, radius_m: f64) -> f64 {
        let g = match &self.0 {
            Mudline::Flat { depth_m } => return *depth_m,
            Mudline::Grid(g) => g,
        };
        let s = &g.spec;
        let index = |x: f64, origin: f64, cell: f64, n: usize| {
            let last = (n - 1) as f64;
            let lo = ((x - radius_m - origin) / cell).floor().clamp(0.0, last) as usize;
            let hi = ((x + radius_m - origin) / cell).ceil().clamp(0.0, last) as usize;
            (lo, hi)
        };
        let (r0, r1) = index(north_m, s.origin_north_m, s.cell_north_m, s.rows);
        let (c0, c1) = index(east_m, s.origin_east_m, s.cell_east_m, s.cols);
        let mut deepest = f64::NEG_INFINITY;
        for r in r0..=r1 {
            for c in c0..=c1 {
                deepest = deepest.max(g.node(r, c));
            }
        }
        deepest
    }

    /// The depth of `p` (north, east, depth) below the mudline, m (negative above it).
    pub fn depth_below(&self, p: &Vector3<f64>) -> f64 {
        p.z - self.depth_at(p.x, p.y)
    }

    /// Where the straight path from `a` to `b` (starting in the soil) comes up to the
    /// mudline: the first parameter s in [0, 1] at which its depth below the mudline is ≤ 0,
    /// in the first stretch ([`Mudline::pieces`]) that rises more than [`MUDLINE_TOL_M`]
    /// above it; `None` if it never does. In a stretch the depth below the mudline is a
    /// quadratic of s, so its lowest point is found exactly and the crossing is bisected to
    /// 1e-12 of the stretch.
    ///
    /// A path that cannot reach the mudline is told from its two ends alone: with the slope
    /// bound L, the depth below the mudline f(s) changes by at most D = |Δz| + L |Δ(north,
    /// east)| per unit of s, so min f ≥ (f(0) + f(1) − D) / 2; when that is above the
    /// tolerance (with half of it to spare for rounding), no stretch can cross and none is
    /// walked. The answer is the same as the walk's.
    pub fn first_exit(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> Option<f64> {
        let f = |s: f64| self.depth_below(&(a + (b - a) * s));
        let d = b - a;
        let reach = d.z.abs() + self.1 * d.x.hypot(d.y);
        if 0.5 * (f(0.0) + f(1.0) - reach) > -0.5 * MUDLINE_TOL_M {
            return None;
        }
        self.walk_exit(a, b)
    }

    /// The distance along the unit direction `t` from `p` (in the soil) to where the straight
    /// line first comes up through the mudline, m, looked for up to `max_m` along it (`max_m`
    /// when it does not come up by then); `None` when `t` does not rise (`t.z` ≥ 0). A flat
    /// mudline at depth d gives (p.z − d)⁺ / (−t.z) whatever `max_m`; on a grid the crossing
    /// is [`Self::first_exit`]'s on the line's first `max_m`, which is first cut to where
    /// the slope bound L shows the line has come up: the depth below the mudline falls by at
    /// least −t.z − L |t_h| a metre, so no later than (depth below + 1 m) / (−t.z − L |t_h|)
    /// when that rate is positive.
    pub fn distance_up(&self, p: &Vector3<f64>, t: &Vector3<f64>, max_m: f64) -> Option<f64> {
        if t.z >= 0.0 {
            return None;
        }
        if let Mudline::Flat { .. } = self.0 {
            return Some(self.depth_below(p).max(0.0) / -t.z);
        }
        let rate = -t.z - self.1 * t.x.hypot(t.y);
        let f0 = self.depth_below(p).max(0.0);
        let max_m = if rate > 0.0 {
            max_m.min((f0 + 1.0) / rate)
        } else {
            max_m
        };
        let end = p + t * max_m;
        Some(self.first_exit(p, &end).map_or(max_m, |u| u * max_m))
    }

    /// [`Self::first_exit`] by walking the stretches of the path in order, skipping every run
    /// of them that the slope bound shows cannot reach the mudline: on [s_i, s_j] the depth
    /// below the mudline f is at least (f(s_i) + f(s_j) − D (s_j − s_i)) / 2 (D as in
    /// [`Self::first_exit`]), so a run whose bound is above half the tolerance holds no
    /// stretch the walk would stop in. Runs are halved until they are skipped or are one
    /// stretch, which is walked as [`Self::walk_every`] walks it: the same answer, with
    /// about a logarithm of the evaluations on a long path that stays deep.
    fn walk_exit(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> Option<f64> {
        let f = |s: f64| self.depth_below(&(a + (b - a) * s));
        let d = b - a;
        let reach = d.z.abs() + self.1 * d.x.hypot(d.y);
        let cuts = self.0.pieces(a, b);
        // runs of stretches [i, j] (cut indices) still to look at, the first on top
        let mut runs = vec![(0usize, cuts.len() - 1, f(cuts[0]), f(cuts[cuts.len() - 1]))];
        while let Some((i, j, fi, fj)) = runs.pop() {
            if j <= i || 0.5 * (fi + fj - reach * (cuts[j] - cuts[i])) > -0.5 * MUDLINE_TOL_M {
                continue;
            }
            if j == i + 1 {
                if let Some(s) = self.exit_in(&f, cuts[i], cuts[j]) {
                    return Some(s);
                }
                continue;
            }
            let m = (i + j) / 2;
            let fm = f(cuts[m]);
            runs.push((m, j, fm, fj));
            runs.push((i, m, fi, fm));
        }
        None
    }

    /// [`Self::first_exit`] by walking every stretch of the path (the reference of
    /// [`Self::walk_exit`]).
    #[cfg(test)]
    fn walk_every(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> Option<f64> {
        let f = |s: f64| self.depth_below(&(a + (b - a) * s));
        let cuts = self.0.pieces(a, b);
        (1..cuts.len()).find_map(|k| self.exit_in(&f, cuts[k - 1], cuts[k]))
    }

    /// Where the path comes up to the mudline in the stretch [`s0`, `s1`] (f, the depth below
    /// the mudline, a quadratic of s there): `None` unless it rises more than
    /// [`MUDLINE_TOL_M`] above it; `s0` when it starts at or above it; else the crossing
    /// before the stretch's lowest point, bisected to 1e-12 of the stretch.
    fn exit_in(&self, f: &impl Fn(f64) -> f64, s0: f64, s1: f64) -> Option<f64> {
        let (f0, fm, f1) = (f(s0), f(0.5 * (s0 + s1)), f(s1));
        let (mut s_lo, mut f_lo) = if f1 < f0 { (s1, f1) } else { (s0, f0) };
        if let Some(u) = quadratic_vertex(f0, fm, f1) {
            let s = s0 + u * (s1 - s0);
            if f(s) < f_lo {
                (s_lo, f_lo) = (s, f(s));
            }
        }
        if f_lo >= -MUDLINE_TOL_M {
            return None;
        }
        if f0 <= 0.0 {
            return Some(s0);
        }
        let Ok(crossing) = bisect_to_zero(|s| Ok::<_, std::convert::Infallible>(f(s)), s0, s_lo);
        Some(crossing)
    }

    /// The gradient [∂z/∂north, ∂z/∂east] (m/m) of [`Self::depth_at`].
    pub fn gradient_at(&self, north_m: f64, east_m: f64) -> [f64; 2] {
        match &self.0 {
            Mudline::Flat { .. } => [0.0, 0.0],
            Mudline::Grid(g) => {
                let (n, e, off_n, off_e) = g.clamp(north_m, east_m);
                let [gn, ge] = g.gradient_at(n, e).unwrap_or([f64::NAN; 2]);
                [if off_n { 0.0 } else { gn }, if off_e { 0.0 } else { ge }]
            }
        }
    }
}

/// The first parameter in [`lo`, `hi`] where `f` (positive at `lo`, ≤ 0 at `hi`) reaches 0,
/// bisected to 1e-12 of the interval, or until the midpoint rounds onto an end (a short
/// interval far from 0, narrower than 1e12 ulps, cannot be halved that far): the `hi` end,
/// where `f` ≤ 0.
pub(crate) fn bisect_to_zero<E>(
    mut f: impl FnMut(f64) -> Result<f64, E>,
    mut lo: f64,
    mut hi: f64,
) -> Result<f64, E> {
    let tol = 1e-12 * (hi - lo);
    while hi - lo > tol {
        let m = 0.5 * (lo + hi);
        if m <= lo || m >= hi {
            break;
        }
        if f(m)? > 0.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    Ok(hi)
}

/// The vertex u in (0, 1) of the quadratic through (0, `f0`), (½, `fm`), (1, `f1`), if it
/// is a minimum inside the interval: f(u) = f0 + b u + c u², b = 4 fm − 3 f0 − f1,
/// c = 2 (f0 + f1 − 2 fm).
pub(crate) fn quadratic_vertex(f0: f64, fm: f64, f1: f64) -> Option<f64> {
    let (b, c) = (4.0 * fm - 3.0 * f0 - f1, 2.0 * (f0 + f1 - 2.0 * fm));
    let u = -b / (2.0 * c);
    (c > 0.0 && u > 0.0 && u < 1.0).then_some(u)
}

impl Grid {
    /// The slope bound of [`ValidMudline::slope_bound`] of a grid with data at every node.
    fn slope_bound(&self) -> f64 {
        let s = &self.spec;
        let v = |r: usize, c: usize| s.values[r * s.cols + c];
        let (mut gn, mut ge) = (0.0f64, 0.0f64);
        for r in 0..s.rows {
            for c in 0..s.cols {
                if r + 1 < s.rows {
                    gn = gn.max((v(r + 1, c) - v(r, c)).abs());
                }
                if c + 1 < s.cols {
                    ge = ge.max((v(r, c + 1) - v(r, c)).abs());
                }
            }
        }
        (gn / s.cell_north_m).hypot(ge / s.cell_east_m)
    }

    /// (north, east) moved onto the covered rectangle, and whether each was moved.
    fn clamp(&self, north_m: f64, east_m: f64) -> (f64, f64, bool, bool) {
        let (n0, n1, e0, e1) = self.extent();
        let (n, e) = (north_m.clamp(n0, n1), east_m.clamp(e0, e1));
        (n, e, n != north_m, e != east_m)
    }
}

/// For the tests: the mudline of the plane depth = `depth_m` + `slope` · north (deeper
/// northwards for a positive slope), gridded with square cells of `cell_m` from
/// (`north0_m`, `east0_m`) over `rows` × `cols` nodes.
#[cfg(test)]
pub(crate) fn north_sloping_mudline(
    depth_m: f64,
    slope: f64,
    (north0_m, rows): (f64, usize),
    (east0_m, cols): (f64, usize),
    cell_m: f64,
) -> ValidMudline {
    let values = (0..rows)
        .flat_map(|r| (0..cols).map(move |_| depth_m + slope * (north0_m + cell_m * r as f64)))
        .collect();
    let grid = Grid::new(GridSpec {
        origin_east_m: east0_m,
        origin_north_m: north0_m,
        cell_east_m: cell_m,
        cell_north_m: cell_m,
        rows,
        cols,
        values,
    })
    .expect("a valid test grid");
    ValidMudline::new(Mudline::Grid(Arc::new(grid))).expect("a valid test mudline")
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A grid of the plane z = a + b·east + c·north.
    fn plane(a: f64, b: f64, c: f64, rows: usize, cols: usize) -> Grid {
        let (dx, dy, x0, y0) = (2.5, 4.0, -10.0, 30.0);
        let values = (0..rows)
            .flat_map(|r| {
                (0..cols).map(move |k| a + b * (x0 + k as f64 * dx) + c * (y0 + r as f64 * dy))
            })
            .collect();
        Grid::new(GridSpec {
            origin_east_m: x0,
            origin_north_m: y0,
            cell_east_m: dx,
            cell_north_m: dy,
            rows,
            cols,
            values,
        })
        .unwrap()
    }

    /// Regression: a crossing in a stretch narrower than 1e12 ulps of its parameter (two grid
    /// lines cut the path almost at one point, far along it) was bisected forever: the
    /// tolerance, 1e-12 of the stretch, lay below the spacing of the doubles there. It now
    /// ends at a parameter where the path is at or above the mudline, inside the stretch.
    #[test]
    fn a_crossing_in_a_stretch_narrower_than_its_ulps_is_found() {
        for (s0, width) in [(0.9, 1e-9), (0.5, 3e-14), (0.999_999, 1e-7), (0.25, 1e-3)] {
            let s1 = s0 + width;
            let root = s0 + 0.37 * (s1 - s0);
            let f = |s: f64| root - s;
            let s = bisect_to_zero(|s| Ok::<_, ()>(f(s)), s0, s1).unwrap();
            assert!(s >= s0 && s <= s1 && f(s) <= 0.0, "{s0} + {width}: {s}");
            assert!(
                (s - root).abs() <= 1e-12 * width + 4.0 * f64::EPSILON,
                "{s} vs {root}"
            );
            let m = ValidMudline::new(Mudline::Flat { depth_m: 0.0 }).unwrap();
            let g = |s: f64| 1e-6 * (root - s) / width;
            let e = m.exit_in(&g, s0, s1).unwrap();
            assert!(e >= s0 && e <= s1 && g(e) <= 0.0, "{s0} + {width}: {e}");
        }
    }

    #[test]
    fn a_flat_grid_is_flat() {
        let g = plane(12.5, 0.0, 0.0, 4, 5);
        for (n, e) in [(30.0, -10.0), (33.3, -4.1), (42.0, 0.0)] {
            assert_eq!(g.depth_at(n, e).unwrap(), 12.5);
            assert_eq!(g.gradient_at(n, e).unwrap(), [0.0, 0.0]);
        }
        let m = Mudline::Flat { depth_m: 3.0 };
        assert_eq!(m.depth_at(1e6, -1e6).unwrap(), 3.0);
    }

    #[test]
    fn the_far_edges_are_covered_and_beyond_them_is_not() {
        let g = plane(1.0, 0.1, -0.2, 3, 4);
        let (n0, n1, e0, e1) = g.extent();
        assert_eq!((n0, n1, e0, e1), (30.0, 38.0, -10.0, -2.5));
        assert!((g.depth_at(n1, e1).unwrap() - (1.0 - 0.25 - 7.6)).abs() < 1e-12);
        let e = g.depth_at(38.5, -3.0).unwrap_err().to_string();
        assert!(
            e.contains("does not cover (north 38.500, east -3.000)"),
            "{e}"
        );
        let e = g
            .check_covers(31.0, 37.0, -9.0, 0.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("(north 31.000, east 0.000)"),
            "names the SE corner: {e}"
        );
        assert!(g.check_covers(31.0, 37.0, -9.0, -3.0).is_ok());
    }

    #[test]
    fn nodata_is_named_by_its_node() {
        let mut spec = plane(5.0, 0.0, 0.0, 4, 4).spec().clone();
        spec.values[2 * 4 + 1] = f64::NAN; // row 2, col 1
        let g = Grid::new(spec.clone()).unwrap();
        assert_eq!(g.depth_at(30.5, -9.0).unwrap(), 5.0, "far from the gap");
        let e = g.depth_at(37.0, -8.0).unwrap_err();
        assert_eq!(
            e,
            SiteError::Nodata {
                row: 2,
                col: 1,
                north_m: 38.0,
                east_m: -7.5
            }
        );
        assert!(e.to_string().contains("no data at node (row 2, col 1)"));
        assert!(g.check_covers(30.0, 41.0, -10.0, -2.5).is_err());
        spec.values[0] = f64::INFINITY;
        let e = Grid::new(spec).unwrap_err().to_string();
        assert!(e.contains("(row 0, col 0) has the infinite depth"), "{e}");
    }

    #[test]
    fn bad_grid_parameters_are_named() {
        let mut spec = plane(5.0, 0.0, 0.0, 3, 3).spec().clone();
        spec.cell_east_m = 0.0;
        let e = Grid::new(spec.clone()).unwrap_err().to_string();
        assert!(e.contains("grid cell_east_m = 0"), "{e}");
        spec.cell_east_m = 1.0;
        spec.values.pop();
        let e = Grid::new(spec.clone()).unwrap_err().to_string();
        assert!(e.contains("grid values.len = 8"), "{e}");
        spec.rows = 1;
        let e = Grid::new(spec).unwrap_err().to_string();
        assert!(e.contains("grid rows = 1"), "{e}");
    }

    proptest! {
        /// A tilted plane is interpolated exactly (to round-off), and its gradient is the
        /// plane's slope, everywhere in the grid.
        #[test]
        fn a_tilted_plane_is_interpolated_exactly(
            a in -50.0..50.0f64, b in -0.1..0.1f64, c in -0.1..0.1f64,
            fe in 0.0..=1.0f64, fn_ in 0.0..=1.0f64,
        ) {
            let g = plane(a, b, c, 5, 7);
            let (n0, n1, e0, e1) = g.extent();
            let (n, e) = (n0 + fn_ * (n1 - n0), e0 + fe * (e1 - e0));
            let z = g.depth_at(n, e).unwrap();
            prop_assert!((z - (a + b * e + c * n)).abs() < 1e-12, "{z}");
            let [gn, ge] = g.gradient_at(n, e).unwrap();
            prop_assert!((gn - c).abs() < 1e-12 && (ge - b).abs() < 1e-12);
        }

        /// On a general grid the interpolant passes through the nodes and stays between the
        /// smallest and the largest corner of its cell.
        #[test]
        fn the_interpolant_is_bounded_by_its_cell(
            vals in proptest::collection::vec(-5.0..5.0f64, 12),
            fe in 0.0..=1.0f64, fn_ in 0.0..=1.0f64,
        ) {
            let g = Grid::new(GridSpec {
                origin_east_m: 0.0, origin_north_m: 0.0, cell_east_m: 1.0, cell_north_m: 2.0,
                rows: 3, cols: 4, values: vals.clone(),
            }).unwrap();
            let (n, e) = (fn_ * 4.0, fe * 3.0);
            let c = g.cell_at(n, e).unwrap();
            let z = g.corners(&c).unwrap();
            let v = g.depth_at(n, e).unwrap();
            let lo = z.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            prop_assert!(v >= lo - 1e-12 && v <= hi + 1e-12);
            let (r, k) = ((fn_ * 2.0).round() as usize, (fe * 3.0).round() as usize);
            let (nn, ne) = g.node_position(r, k);
            prop_assert!((g.depth_at(nn, ne).unwrap() - vals[r * 4 + k]).abs() < 1e-12);
        }
    }

    /// On seeded bumpy grids (a slope and random node noise), the slope bound holds between
    /// random pairs of points, inside the grid and beyond it, and is nearly reached.
    #[test]
    fn the_slope_bound_bounds_every_difference_of_depth() {
        let mut st = 17u64;
        let mut u = || (crate::seed::splitmix64(&mut st) >> 11) as f64 / (1u64 << 53) as f64;
        for _ in 0..20 {
            let (rows, cols) = (3 + (8.0 * u()) as usize, 3 + (8.0 * u()) as usize);
            let (cn, ce) = (0.5 + 2.0 * u(), 0.5 + 2.0 * u());
            let values = (0..rows * cols)
                .map(|i| 0.05 * (i / cols) as f64 * cn + 0.5 * u())
                .collect();
            let g = Grid::new(GridSpec {
                origin_east_m: -3.0,
                origin_north_m: 4.0,
                cell_east_m: ce,
                cell_north_m: cn,
                rows,
                cols,
                values,
            })
            .unwrap();
            let m = ValidMudline::new(Mudline::Grid(Arc::new(g.clone()))).unwrap();
            let l = m.slope_bound();
            let (n0, n1, e0, e1) = g.extent();
            let mut largest = 0.0f64;
            for _ in 0..400 {
                let mut at = || {
                    (
                        n0 - 2.0 + (n1 - n0 + 4.0) * u(),
                        e0 - 2.0 + (e1 - e0 + 4.0) * u(),
                    )
                };
                let ((pn, pe), (qn, qe)) = (at(), at());
                let d = (pn - qn).hypot(pe - qe);
                let dz = (m.depth_at(pn, pe) - m.depth_at(qn, qe)).abs();
                assert!(dz <= l * d + 1e-12, "{dz} > {l} x {d}");
                if d > 0.0 {
                    largest = largest.max(dz / d);
                }
            }
            assert!(largest > 0.2 * l, "the bound is loose: {largest} vs {l}");
        }
        assert_eq!(ValidMudline::default().slope_bound(), 0.0);
    }

    /// A grid of `rows` × `cols` nodes `values` with cells (north, east) `cell`, from (east
    /// −3, north 4), and its mudline.
    fn seeded_grid(
        rows: usize,
        cols: usize,
        cell: (f64, f64),
        values: Vec<f64>,
    ) -> (Grid, ValidMudline) {
        let g = Grid::new(GridSpec {
            origin_east_m: -3.0,
            origin_north_m: 4.0,
            cell_east_m: cell.1,
            cell_north_m: cell.0,
            rows,
            cols,
            values,
        })
        .unwrap();
        let m = ValidMudline::new(Mudline::Grid(Arc::new(g.clone()))).unwrap();
        (g, m)
    }

    /// `deepest_within` bounds the mudline over the disc from above, on seeded bumpy grids,
    /// for discs inside, across and beyond the grid, and stays within the grid's range; a flat
    /// mudline gives its depth.
    #[test]
    fn deepest_within_bounds_the_mudline_over_the_disc() {
        let mut st = 7u64;
        let mut u = || (crate::seed::splitmix64(&mut st) >> 11) as f64 / (1u64 << 53) as f64;
        for _ in 0..20 {
            let (rows, cols) = (3 + (12.0 * u()) as usize, 3 + (12.0 * u()) as usize);
            let (cn, ce) = (0.5 + 2.0 * u(), 0.5 + 2.0 * u());
            let values = (0..rows * cols).map(|_| 5.0 + 2.0 * u()).collect();
            let (g, m) = seeded_grid(rows, cols, (cn, ce), values);
            let (n0, n1, e0, e1) = g.extent();
            for _ in 0..40 {
                let (n, e) = (
                    n0 - 3.0 + (n1 - n0 + 6.0) * u(),
                    e0 - 3.0 + (e1 - e0 + 6.0) * u(),
                );
                let r = 3.0 * u();
                let bound = m.deepest_within(n, e, r);
                for _ in 0..400 {
                    let (a, rho) = (std::f64::consts::TAU * u(), r * u().sqrt());
                    let d = m.depth_at(n + rho * a.cos(), e + rho * a.sin());
                    assert!(d <= bound + 1e-12, "{d} above the bound {bound}");
                }
                assert!(bound.is_finite() && bound <= 7.0, "{bound}");
            }
        }
        let flat = ValidMudline::new(Mudline::Flat { depth_m: 2.5 }).unwrap();
        assert_eq!(flat.deepest_within(1.0, 2.0, 3.0), 2.5);
    }

    /// The slope bound's shortcuts in `first_exit` (the whole path) and `walk_exit` (runs of
    /// stretches) give the answer of the walk of every stretch: on seeded bumpy
    /// grids (a slope, node noise and a pit), for paths that stay deep, graze the mudline,
    /// cross it or start above it, inside the grid and beyond it, and that it is taken for
    /// most deep paths.
    #[test]
    fn first_exit_answers_as_the_walk_does() {
        let mut st = 23u64;
        let mut u = || (crate::seed::splitmix64(&mut st) >> 11) as f64 / (1u64 << 53) as f64;
        let (mut paths, mut short_cut) = (0, 0);
        for _ in 0..12 {
            let (rows, cols) = (4 + (10.0 * u()) as usize, 4 + (10.0 * u()) as usize);
            let (cn, ce) = (0.5 + 2.0 * u(), 0.5 + 2.0 * u());
            let pit = (rows as f64 * 0.5, cols as f64 * 0.5);
            let values = (0..rows * cols)
                .map(|i| {
                    let (r, c) = ((i / cols) as f64, (i % cols) as f64);
                    let dip = (1.0 - ((r - pit.0).powi(2) + (c - pit.1).powi(2)) / 9.0).max(0.0);
                    10.0 + 0.02 * r * cn + dip + 0.3 * u()
                })
                .collect();
            let (g, m) = seeded_grid(rows, cols, (cn, ce), values);
            let (n0, n1, e0, e1) = g.extent();
            for _ in 0..300 {
                let (da, db) = (4.0 * u() - 0.5, 4.0 * u() - 1.0);
                let mut at = |depth: f64| {
                    let (n, e) = (
                        n0 - 2.0 + (n1 - n0 + 4.0) * u(),
                        e0 - 2.0 + (e1 - e0 + 4.0) * u(),
                    );
                    Vector3::new(n, e, m.depth_at(n, e) + depth)
                };
                let (a, b) = (at(da), at(db));
                let walked = m.walk_every(&a, &b);
                assert_eq!(m.walk_exit(&a, &b), walked, "{a:?} -> {b:?}");
                assert_eq!(m.first_exit(&a, &b), walked, "{a:?} -> {b:?}");
                paths += 1;
                let f = |p: &Vector3<f64>| m.depth_below(p);
                let reach = (b - a).z.abs() + m.slope_bound() * (b - a).xy().norm();
                short_cut += usize::from(0.5 * (f(&a) + f(&b) - reach) > 0.0);
            }
        }
        assert!(
            short_cut > paths / 10,
            "the shortcut was taken {short_cut} of {paths} times"
        );
    }

    #[test]
    fn a_valid_mudline_extends_the_grid_level_beyond_its_edges() {
        let g = Arc::new(plane(10.0, 0.05, -0.02, 4, 5));
        let m = ValidMudline::new(Mudline::Grid(g.clone())).unwrap();
        let (n0, n1, e0, e1) = g.extent();
        assert_eq!(m.depth_at(35.0, -6.0), g.depth_at(35.0, -6.0).unwrap());
        assert_eq!(m.depth_at(n1 + 50.0, -6.0), g.depth_at(n1, -6.0).unwrap());
        assert_eq!(m.depth_at(n0 - 1.0, e1 + 3.0), g.depth_at(n0, e1).unwrap());
        let [gn, ge] = m.gradient_at(35.0, e0 - 2.0);
        assert_eq!(gn, g.gradient_at(35.0, e0).unwrap()[0]);
        assert_eq!(ge, 0.0, "level across the edge");
        let mut spec = g.spec().clone();
        spec.values[7] = f64::NAN;
        let holed = Mudline::Grid(Arc::new(Grid::new(spec).unwrap()));
        let e = ValidMudline::new(holed).unwrap_err();
        assert!(matches!(e, SiteError::Nodata { row: 1, col: 2, .. }), "{e}");
        assert!(ValidMudline::new(Mudline::Flat { depth_m: f64::NAN }).is_err());
        assert_eq!(ValidMudline::default().depth_at(1.0, 2.0), 0.0);
    }
}
