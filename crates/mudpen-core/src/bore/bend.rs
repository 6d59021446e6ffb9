//! The bend measure: the curvature of the steers within a bend window, and after drilled steers.

use super::records::{BoreStation, StageRecord};
use super::BoreStage;

/// The bend measure of a bore, shared by the planner's search and its judge: the largest sum
/// of the deflections of the steer stages i..=j, over every run of consecutive steers whose
/// gap (MD from the end of stage i to the start of stage j) is at most `window_m`, divided by
/// `window_m`, rad/m. The bend radius is its inverse.
///
/// It depends only on the stage records, so a stage-end run ([`Detail::StageEnds`](super::Detail::StageEnds)) and the
/// dense run of the same schedule give the same value to the bit. It bounds the axis measure
/// [`max_axis_curvature`] from above: two stations at most a window apart lie in or between
/// steers i..=j whose gap is at most the window, and the axis turns monotonically inside a
/// steer, so the angle between their axes is at most the sum of those deflections.
pub fn stage_bend_curvature(stages: &[StageRecord], window_m: f64) -> f64 {
    bend_curvature_after(&[], stages, window_m)
}

/// A steer stage as the bend measure ([`stage_bend_curvature`]) sees it: its MD span and its
/// deflection. A bore re-planned on the job carries the steers already drilled this way
/// (from the tally and the survey), so that the remainder's bend is measured across the
/// junction ([`bend_curvature_after`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerSpan {
    /// MD at the steer's start, m.
    pub md_start_m: f64,
    /// MD at the steer's end, m.
    pub md_end_m: f64,
    /// Deflection of the axis over the steer, rad (its magnitude counts).
    pub deflection_rad: f64,
}

impl SteerSpan {
    /// The span of a steer stage's record; `None` for a drill stage.
    pub fn of(record: &StageRecord) -> Option<Self> {
        matches!(record.stage, BoreStage::Steer { .. }).then_some(Self {
            md_start_m: record.md_start_m,
            md_end_m: record.md_end_m,
            deflection_rad: record.deflection_rad,
        })
    }
}

/// The bend measure of a bore that continues past the steers `drilled` (MD order, each
/// ending at or before the first of `stages` starts) with the stage records `stages`:
/// [`stage_bend_curvature`] of the steers of both, drilled first, over only the runs of
/// steers i..=j that end at a steer of `stages` (i may be a drilled one), rad/m.
///
/// It is the share of the whole bore's bend measure that the continuation can change: a run
/// of drilled steers alone is the drilled bore's, which nothing after it can mend, and a
/// judge that counted it would refuse every continuation alike. Only drilled steers whose
/// end lies within `window_m` of the continuation's first steer can join one of its runs.
/// With `drilled` empty it is [`stage_bend_curvature`] of `stages`, to the bit.
pub fn bend_curvature_after(drilled: &[SteerSpan], stages: &[StageRecord], window_m: f64) -> f64 {
    let mut steers: Vec<SteerSpan> = drilled.to_vec();
    let first = steers.len();
    steers.extend(stages.iter().filter_map(SteerSpan::of));
    let mut worst: f64 = 0.0;
    for i in 0..steers.len() {
        let mut sum = 0.0;
        for j in i..steers.len() {
            if j > i && steers[j].md_start_m - steers[i].md_end_m > window_m {
                break;
            }
            sum += steers[j].deflection_rad.abs();
            if j >= first {
                worst = worst.max(sum / window_m);
            }
        }
    }
    worst
}

/// The tightest bend of the bit axis: the largest angle between the axes at two stations at
/// most `window_m` apart in MD, divided by `window_m`, rad/m. The wire spans `window_m`, so
/// kinks shorter than the window are averaged over it. The bend radius is its inverse.
pub fn max_axis_curvature(stations: &[BoreStation], window_m: f64) -> f64 {
    let mut worst: f64 = 0.0;
    let mut j = 0;
    for i in 0..stations.len() {
        if j < i {
            j = i;
        }
        while j + 1 < stations.len() && stations[j + 1].md_m - stations[i].md_m <= window_m {
            j += 1;
        }
        for k in i + 1..=j {
            let c = stations[i].axis.dot(&stations[k].axis).clamp(-1.0, 1.0);
            let ang = stations[i].axis.cross(&stations[k].axis).norm().atan2(c);
            worst = worst.max(ang / window_m);
        }
    }
    worst
}
