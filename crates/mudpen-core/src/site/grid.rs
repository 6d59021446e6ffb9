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

use crate::site::error::SiteError;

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
    /// the last cell.
    fn cell_at(&self, north_m: f64, east_m: f64) -> Result<CellAt, SiteError> {
        let s = &self.spec;
        let x = (east_m - s.origin_east_m) / s.cell_east_m;
        let y = (north_m - s.origin_north_m) / s.cell_north_m;
        let (xmax, ymax) = ((s.cols - 1) as f64, (s.rows - 1) as f64);
        if !((0.0..=xmax).contains(&x) && (0.0..=ymax).contains(&y)) {
            return Err(self.not_covered(north_m, east_m));
        }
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
}
