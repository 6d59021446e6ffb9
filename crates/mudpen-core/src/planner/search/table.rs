//! The response table: a steer's deflection and translation against propulsion and depth,
//! per toolface, simulated from a horizontal bit and filled lazily.

use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::Mutex;

use nalgebra::Vector3;

use super::{DEPTH_CELL_M, PROPULSION_GRID_N};
use crate::bore::{attitude_from_axes, toolface_direction, BitPose, ValidBoreSpec};
use crate::error::StageError;
use crate::planner::bound::CapacityRow;
use crate::planner::WreckSpec;
use crate::programme::quantise_propulsion_n;
use crate::stage::OutputGrid;

/// (deflection rad, translation m) at each propulsion level of a response-table cell.
type Row = Vec<(f64, f64)>;

/// Deflections of one steer stage against propulsion and depth, per toolface (up or down),
/// simulated from a horizontal bit at the cell's depth and filled lazily.
pub struct ResponseTable {
    spec: WreckSpec,
    /// `spec.bore`, validated.
    bore: ValidBoreSpec,
    levels: Vec<f64>,
    cells: Mutex<HashMap<(bool, i64), Row>>,
}

impl ResponseTable {
    /// An empty table for `w` (its propulsion limits and `search.propulsion_levels`), whose
    /// bore `bore` is `w.bore` validated.
    pub fn new(w: &WreckSpec, bore: &ValidBoreSpec) -> Self {
        let n = w.search.propulsion_levels.max(2);
        let levels = (0..n)
            .map(|i| {
                w.propulsion_min_n
                    + (w.propulsion_max_n - w.propulsion_min_n) * i as f64 / (n - 1) as f64
            })
            .collect();
        Self {
            spec: w.clone(),
            bore: bore.clone(),
            levels,
            cells: Mutex::new(HashMap::new()),
        }
    }

    /// (deflection rad, translation m) at each propulsion level, at depth cell `iz`.
    fn cell(&self, up: bool, iz: i64) -> Result<Vec<(f64, f64)>, StageError> {
        if let Some(c) = self.cells.lock().expect("table lock").get(&(up, iz)) {
            return Ok(c.clone());
        }
        let depth = iz as f64 * DEPTH_CELL_M;
        let t = Vector3::new(1.0, 0.0, 0.0);
        let pose = BitPose {
            md_m: 0.0,
            position_m: Vector3::new(0.0, 0.0, depth),
            attitude: attitude_from_axes(&t, &toolface_direction(&t, PI)),
        };
        let tf = if up { 0.0 } else { PI };
        let mut row = Vec::with_capacity(self.levels.len());
        for &f in &self.levels {
            let (mut st, _, _) = self.bore.steer_stage(&pose, tf, f);
            st.set_output_grid(OutputGrid::None);
            let s = st.summary()?;
            row.push((s.theta_final_deg().to_radians(), s.s_final_m));
        }
        self.cells
            .lock()
            .expect("table lock")
            .insert((up, iz), row.clone());
        Ok(row)
    }

    /// The deflections at each level at `depth`, interpolated between cells.
    fn at(&self, up: bool, depth: f64) -> Result<Vec<(f64, f64)>, StageError> {
        let x = depth.max(0.0) / DEPTH_CELL_M;
        let iz = x.floor() as i64;
        let w = x - iz as f64;
        let (a, b) = (self.cell(up, iz)?, self.cell(up, iz + 1)?);
        Ok(a.iter()
            .zip(&b)
            .map(|(p, q)| (p.0 + w * (q.0 - p.0), p.1 + w * (q.1 - p.1)))
            .collect())
    }

    /// The largest propulsion (on the grid, within the limits) whose interpolated deflection
    /// at `depth` is at most `target` rad.
    pub(super) fn propulsion_for(
        &self,
        up: bool,
        depth: f64,
        target: f64,
    ) -> Result<f64, StageError> {
        let row = self.at(up, depth)?;
        let (lo, hi) = (self.spec.propulsion_min_n, self.spec.propulsion_max_n);
        let mut f = lo;
        for i in 0..row.len() {
            if row[i].0 <= target {
                f = self.levels[i];
                continue;
            }
            if i > 0 {
                let (a, b) = (row[i - 1].0, row[i].0);
                let w = if b > a { (target - a) / (b - a) } else { 0.0 };
                f = self.levels[i - 1] + w.clamp(0.0, 1.0) * (self.levels[i] - self.levels[i - 1]);
            }
            break;
        }
        Ok(grid(f, lo, hi))
    }

    /// The capacity of the dynamics at depths 0, 0.5 m, ... `max_depth_m`.
    pub fn capacity(&self, max_depth_m: f64) -> Result<Vec<CapacityRow>, StageError> {
        let mut rows = Vec::new();
        let n = (max_depth_m / (2.0 * DEPTH_CELL_M)).ceil().max(1.0) as i64;
        for k in 0..=n {
            let iz = 2 * k;
            let (d, u) = (self.cell(false, iz)?, self.cell(true, iz)?);
            let best = |r: &[(f64, f64)]| r.iter().map(|x| x.0).fold(0.0, f64::max);
            let per_m = d
                .iter()
                .chain(&u)
                .map(|x| if x.1 > 0.0 { x.0 / x.1 } else { 0.0 })
                .fold(0.0, f64::max);
            rows.push(CapacityRow {
                depth_m: iz as f64 * DEPTH_CELL_M,
                max_deflection_down_rad: best(&d),
                max_deflection_up_rad: best(&u),
                max_deflection_per_m: per_m,
                max_translation_m: d.iter().chain(&u).map(|x| x.1).fold(0.0, f64::max),
                down: d,
                up: u,
            });
        }
        Ok(rows)
    }
}

/// `f` rounded down to the propulsion grid and clamped to the limits, the limits taken to
/// the whole newtons inside them (a commanded propulsion is a whole number of newtons,
/// [`crate::programme::PROPULSION_QUANTUM_N`]).
pub(super) fn grid(f: f64, lo: f64, hi: f64) -> f64 {
    let (lo_q, hi_q) = (lo.ceil(), hi.floor());
    let (lo, hi) = if lo_q <= hi_q { (lo_q, hi_q) } else { (lo, hi) };
    quantise_propulsion_n(((f / PROPULSION_GRID_N).floor() * PROPULSION_GRID_N).clamp(lo, hi))
}
