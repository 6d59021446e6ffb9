//! What a bore run records: stations, stage records, the surfacing point, the bit's pose and the run.

use nalgebra::{Rotation3, Vector3};

use super::BoreStage;
use crate::site::grid::MUDLINE_TOL_M;
use crate::site::measure::PathPoint;
use crate::stage::summary::Summary;

/// What a station marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StationKind {
    /// The bore entry.
    Entry,
    /// Inside or at the end of a drill stage.
    Drill,
    /// Inside a steer stage (G moving along the plate).
    Steer,
    /// The tangent jump where a steer stage begins or ends (same MD as the previous station).
    Kink,
}

/// A point of the bore centreline (the path of G).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoreStation {
    /// Measured depth along the path of G, m.
    pub md_m: f64,
    /// Position (north, east, TVD), m.
    pub position_m: Vector3<f64>,
    /// Unit tangent of the path here (the direction of G's motion).
    pub tangent: Vector3<f64>,
    /// Unit bit axis here.
    pub axis: Vector3<f64>,
    /// Index of the stage this station belongs to.
    pub stage: usize,
    /// Toolface of that stage, rad (steer stages; `None` for drill stages and the entry).
    pub toolface_rad: Option<f64>,
    /// What it marks.
    pub kind: StationKind,
}

impl BoreStation {
    /// The entry station of a run from `pose`: the pose's point, with the axis as the tangent.
    pub fn entry(pose: &BitPose) -> Self {
        Self {
            md_m: pose.md_m,
            position_m: pose.position_m,
            tangent: pose.axis(),
            axis: pose.axis(),
            stage: 0,
            toolface_rad: None,
            kind: StationKind::Entry,
        }
    }
}

/// The record of one stage of a bore run.
#[derive(Debug, Clone, PartialEq)]
pub struct StageRecord {
    /// Index in the schedule.
    pub index: usize,
    /// The stage as drilled: the scheduled one, except that a drill cut at the seabed has its
    /// cut length (replaying it gives the same stage end, to the bit).
    pub stage: BoreStage,
    /// MD at the stage start, m.
    pub md_start_m: f64,
    /// MD at the stage end, m.
    pub md_end_m: f64,
    /// Deflection of the axis over the stage, rad (0 for drill stages).
    pub deflection_rad: f64,
    /// Depth of G at the stage start, m: its TVD, or its depth below the mudline for a bore
    /// given one.
    pub depth_start_m: f64,
    /// The stage summary (steer stages).
    pub summary: Option<Summary>,
    /// End reason `surfaced`: the path of G reached the seabed (TVD 0) moving up during this
    /// stage, and the stage was cut there ([`Surfacing`]). The bore ends with this stage.
    pub surfaced: bool,
}

/// Where a bore came out of the seabed: the first point after the start where the path of G
/// reaches TVD 0 (the mudline, for a bore given one) moving up. The stage that reaches it is cut there and the bore ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surfacing {
    /// Index of the stage that surfaced (counted from the run's start).
    pub stage: usize,
    /// MD of the surfacing point, m.
    pub md_m: f64,
    /// The surfacing point (north, east, TVD ≈ 0, or ≈ the mudline's depth), m.
    pub position_m: Vector3<f64>,
}

impl PathPoint for BoreStation {
    fn md_m(&self) -> f64 {
        self.md_m
    }
    fn position_m(&self) -> Vector3<f64> {
        self.position_m
    }
}

/// The state of the bit between stages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BitPose {
    /// MD, m.
    pub md_m: f64,
    /// Position of G, (N, E, TVD) m.
    pub position_m: Vector3<f64>,
    /// Attitude (x column = axis).
    pub attitude: Rotation3<f64>,
}

impl BitPose {
    /// The bit axis.
    pub fn axis(&self) -> Vector3<f64> {
        self.attitude * Vector3::x()
    }
}

/// A simulated bore.
#[derive(Debug, Clone, PartialEq)]
pub struct BoreRun {
    /// Stations along the path of G, in MD order.
    pub stations: Vec<BoreStation>,
    /// One record per stage.
    pub stages: Vec<StageRecord>,
    /// The final pose.
    pub end: BitPose,
    /// Where the bore reached the seabed and ended, if it did ([`SURFACE_TOL_M`]); the stages
    /// after the surfacing one were not drilled and have no record.
    pub surfaced: Option<Surfacing>,
}

/// Depth tolerance of the seabed, m: G is out of the soil when its TVD (its depth below the
/// mudline) is below −`SURFACE_TOL_M`, and a stage that ends moving up within `SURFACE_TOL_M`
/// of TVD 0 has reached the seabed. A drill cut at the seabed and written with the shortest
/// round-trip decimal lands within 1e-15 m of TVD 0 on replay, far inside it. It is the
/// mudline's tolerance, [`MUDLINE_TOL_M`] (1e-9 m).
pub const SURFACE_TOL_M: f64 = MUDLINE_TOL_M;

/// How much of a bore to record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Detail {
    /// Stations at every output-grid sample of steer stages and along drill stages.
    Stations,
    /// One station per stage end, with summaries from the fast path (for planning): no output
    /// grid, so a summary's maxima come from the accepted steps and events only. The stage
    /// ends are bit for bit those of [`Detail::Stations`].
    StageEnds,
}
