//! The schedule shapes the search tries, and the lists of them it tries in turn: the
//! drop-tangent-build shapes first, then, when none of them comes out feasible, the
//! level-hold-build shapes (see the module doc of [`crate::planner`]).

use crate::planner::WreckSpec;
use crate::programme::quantise_length_up_m;

/// How far below the clearance envelope's deepest point a level-hold-build shape levels
/// off, m. A level hold must pass under the whole hull, so it runs just below the envelope;
/// the steps give room for the hold's small residual dip (the last level-off steer's
/// propulsion is on the grid) and for a hull whose bilge sides the descent or the rise
/// meets lower than the keel.
pub(super) const HOLD_MARGINS_M: [f64; 3] = [0.1, 0.3, 0.6];
/// Most level-off steers of a level-hold-build shape.
pub(super) const MAX_LEVELS: usize = 3;
/// Most builds of a level-hold-build shape after its hold.
pub(super) const MAX_HOLD_BUILDS: usize = 6;

/// A schedule shape (see the module doc of [`crate::planner`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Shape {
    pub(super) drops: usize,
    pub(super) builds: usize,
    /// At most this many steers in a bend window.
    pub(super) per_window: usize,
    /// The drops aim at this share of their bend budget.
    pub(super) drop_share: f64,
    /// The builds aim at this share of their bend budget: gentle builds keep a bore that
    /// must stay in a thin band (under the hull, above a stiff layer) from diving through it.
    pub(super) build_share: f64,
    /// Drill between steers, m.
    pub(super) spacing_m: f64,
    /// A drill before the first drop, m (0: none), or with no drops the tangent's shortest
    /// length: it takes the shape's steers out of the bend window of the steers drilled
    /// before the start.
    pub(super) lead_m: f64,
    /// Level-off steers after the descent (0: a drop-tangent-build shape). They share out the
    /// dip left after the descent, so that the bore holds level after the last of them.
    pub(super) levels: usize,
    /// The depth (TVD) the descent's tangent is solved for, at the end of the last level-off
    /// steer, m (level-hold-build shapes only).
    pub(super) hold_depth_m: f64,
}

impl Shape {
    /// The shape's number of stages.
    pub(super) fn stage_count(&self) -> usize {
        let lead = usize::from(self.lead_m > 0.0);
        // each level-off steer is followed by a drill (the last one by the hold)
        let levels = 2 * self.levels;
        if self.drops == 0 {
            // the lead is the tangent's own length
            1 + levels + 2 * self.builds
        } else {
            lead + 2 * self.drops + levels + 2 * self.builds
        }
    }

    /// The shortest length of the shape's solved drill (the tangent, or a level-hold-build
    /// shape's hold), m.
    pub(super) fn shortest_solved_m(&self) -> f64 {
        if self.levels > 0 || self.drops > 0 {
            self.spacing_m
        } else {
            self.lead_m
        }
    }
}

/// What every list of shapes is built from.
pub(super) struct Limits<'a> {
    /// The wreck with the plan's stage budget.
    pub(super) judge: &'a WreckSpec,
    /// The lead drill that clears the drilled steers' bend window, m (0: none needed).
    pub(super) clear_m: f64,
    /// The certificate's estimate of the fewest steer stages.
    pub(super) steers_estimate: usize,
    /// The certificate proves the wreck infeasible (the shapes are for a best attempt).
    pub(super) proven: bool,
}

impl Limits<'_> {
    /// The spacing of `per_window` steers to a window at level `k`: the shortest that keeps
    /// at most that many in a window, times `spacing_growth^k`, up to the millimetre (a
    /// spacing shortened by rounding would put one steer more in a window than the shape
    /// allows).
    fn spacing_m(&self, per_window: usize, k: usize) -> f64 {
        let w = self.judge;
        let d0 = w.bend_window_m / per_window as f64 * (1.0 + 1e-6) + 1e-6;
        quantise_length_up_m(d0 * w.search.spacing_growth.powi(k as i32))
    }

    /// The leads a shape is tried behind: none, and when drilled steers are within reach of
    /// the start one that clears their window (without drops: a tangent at least as long).
    fn leads(&self) -> Vec<f64> {
        if self.clear_m > 0.0 {
            vec![0.0, self.clear_m]
        } else {
            vec![0.0]
        }
    }

    /// Whether `s` fits the stage budget and has at least the estimated fewest steers.
    fn admits(&self, s: &Shape) -> bool {
        s.stage_count() <= self.judge.max_stages
            && (self.proven || s.drops + s.levels + s.builds >= self.steers_estimate)
    }

    /// The drop-tangent-build shapes, by stage count.
    pub(super) fn tangent_shapes(&self) -> Vec<Shape> {
        let w = self.judge;
        let mut shapes = Vec::new();
        for per_window in 1..=2usize {
            for k in 0..w.search.spacing_levels.max(1) {
                let spacing_m = self.spacing_m(per_window, k);
                for drops in 0..=w.search.max_drops {
                    let shares: &[f64] = if drops == 0 { &[1.0] } else { &[1.0, 0.6, 0.3] };
                    // gentle builds only one to a window (two to a window are gentle already)
                    let build_shares: &[f64] = if per_window == 1 {
                        &[1.0, 0.6, 0.35]
                    } else {
                        &[1.0]
                    };
                    for &drop_share in shares {
                        for &build_share in build_shares {
                            for lead_m in self.leads() {
                                for builds in 1..=w.max_stages {
                                    let s = Shape {
                                        drops,
                                        builds,
                                        per_window,
                                        drop_share,
                                        build_share,
                                        spacing_m,
                                        lead_m,
                                        levels: 0,
                                        hold_depth_m: 0.0,
                                    };
                                    if self.admits(&s) {
                                        shapes.push(s);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        shapes.sort_by_key(Shape::stage_count);
        shapes
    }

    /// The level-hold-build shapes, by stage count: drops at full share, a descent tangent
    /// solved for each hold depth of [`HOLD_MARGINS_M`] below the envelope's deepest point
    /// (`envelope_m`), 1 to [`MAX_LEVELS`] level-off steers, the hold, and 1 to
    /// [`MAX_HOLD_BUILDS`] builds at full or gentle share, all at the shortest spacing of
    /// one or two steers to a window.
    pub(super) fn hold_shapes(&self, envelope_m: f64) -> Vec<Shape> {
        let w = self.judge;
        let mut shapes = Vec::new();
        for per_window in 1..=2usize {
            let spacing_m = self.spacing_m(per_window, 0);
            let build_shares: &[f64] = if per_window == 1 { &[1.0, 0.6] } else { &[1.0] };
            for drops in 0..=w.search.max_drops {
                for levels in 1..=MAX_LEVELS {
                    for &build_share in build_shares {
                        for lead_m in self.leads() {
                            for margin in HOLD_MARGINS_M {
                                for builds in 1..=MAX_HOLD_BUILDS {
                                    let s = Shape {
                                        drops,
                                        builds,
                                        per_window,
                                        drop_share: 1.0,
                                        build_share,
                                        spacing_m,
                                        lead_m,
                                        levels,
                                        hold_depth_m: envelope_m + margin,
                                    };
                                    if self.admits(&s) {
                                        shapes.push(s);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        shapes.sort_by_key(Shape::stage_count);
        shapes
    }
}
