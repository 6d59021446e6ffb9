//! The planner's certificate: what every schedule of a wreck needs.
//!
//! Each number is labelled a **bound** (proven below, for every schedule the judge accepts) or
//! an **estimate** (derived under a simplification, used to order the search and to explain
//! a verdict, never to prove one). The best attempt's numbers are the search's, not these.
//!
//! # The geometric bound ([`geometric_radius_bound`]), proven
//!
//! Claim: every schedule with at most `max_stages` stages, each steer within the propulsion
//! limits and deflecting at most `bend_window_m / min_bend_radius_m` (the judge's limit on a
//! single steer), whose bore of G passes at or below the clearance envelope (each hull
//! point's bottom plus `clearance_m`) and reaches the exit, has a bend measure κ ≥ 1/R\*,
//! where R\* = `geometric_radius_m`. When R\* < `min_bend_radius_m` no schedule is feasible.
//! Sketch (docs/wreck.md, "The certificate", has it in full):
//!
//! 1. **The bore of G against an axis path.** Drills move G along the bit's axis. A steer
//!    moves G along the plate, whose direction stays within α + θ of the axis the steer
//!    started with (α the guiding angle, θ ≤ θ_max its deflection), over a path length of at
//!    most T (the largest translation of the capacity table, over its depths, both toolfaces
//!    and the propulsion levels, which span the limits). Replace each steer by a straight
//!    segment of the same length along its starting axis followed by a kink of its
//!    deflection: the result A is a path along the axis, and G differs from A, after n steers,
//!    by at most n·e in north and in depth, e = 2 T sin((α + θ_max)/2) (|u − t| = 2 sin(β/2)
//!    for unit vectors at an angle β). The same holds for the judge's polyline through the
//!    stations (a chord inside a steer lies in the same cone).
//! 2. **The turn of A.** Between two points of A a distance Δs apart, the axis turns by at
//!    most κ(Δs + W): group the kinks greedily into runs whose gap (the judge's measure) is at
//!    most W; each run turns at most κW, and the runs start more than W apart along A, so there
//!    are at most Δs/W + 1 of them. The gaps in A are the judge's gaps plus the inserted
//!    segments, so only longer.
//! 3. **Any direction, not only a vertical plane.** Let φ be the angle of A's axis from north
//!    (the crossing's direction). Then A moves north by cos φ and down by at most sin φ per
//!    metre, and φ changes no faster than the axis turns. So before a hull point, A is no
//!    deeper at each north than a path in a vertical plane with dip φ; after it, A rises no
//!    more than one with dip −φ. Up to the point, φ is at most the envelope φ₀ + κ(s + W):
//!    the deepest such a path can be at north distance d is one arc down as hard as allowed
//!    (a path that dives and turns back is never deeper), and it arrives with φ at most the
//!    arc's end dip g₁. After the point, run backwards from a free exit dip, φ is at most
//!    g₁ + κ(s + W) again (its own free turn at the point), and it rises most along one arc.
//!    A hull point (n_k, z_k) is passable only if, for some split n₁ + n₂ ≤
//!    `max_stages` of the steers before and after it, A can gain z_k − z₀ − n₁e in depth over
//!    a north of n_k − n₀ + n₁e, and rise z_k − z_e − n₂e over n_e − n_k + n₂e, where n_e is
//!    the exit target's north plus the tolerance and z_e the exit's depth (0 on the seabed,
//!    the pit's depth plus the tolerance).
//! 4. Passability only grows with κ, so the smallest κ that passes every hull point, found by
//!    bisection, is a lower bound on every such schedule's bend measure; R\* is its inverse.
//!
//! The translation T and the deflections come from the capacity table of the stage dynamics
//! (steers from a horizontal bit at depths 0, 0.5 m, ... the search's depth): the bound is as
//! sound as that table is a maximum, which it is for soils whose strength does not fall with
//! depth below the deepest row.
//!
//! # Estimates
//!
//! - **The capacity of the dynamics** ([`Bounds::capacity`]): the largest deflection one
//!   steer stage gives at each depth, over the tabulated propulsions in the limits, per metre
//!   of its translation, and the largest translation.
//! - **The turn needed** and **the steer-stage estimate**: for a bore in a vertical plane,
//!   neglecting the translations, the mean value theorem says the bore must somewhere dip at
//!   least as steeply as the line from the entry to each envelope point, and somewhere rise at
//!   least as steeply as the line from it to the exit; the dip must change by at least the
//!   sum, and each steer changes it by at most the largest deflection that fits the bend limit
//!   and the propulsion limits. A bore that wanders sideways is not bound by this (it can turn
//!   east and back up without changing its angle from north), so these are estimates; the
//!   search uses the steer-stage estimate only to order its shapes.

use nalgebra::Vector3;

use super::{ExitKind, WreckSpec};
use crate::error::StageError;

/// One row of the capacity of the dynamics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CapacityRow {
    /// Depth of the steer's start, m.
    pub depth_m: f64,
    /// Largest deflection of a steer down (toolface 180°) over the propulsion limits, rad.
    pub max_deflection_down_rad: f64,
    /// Largest deflection of a steer up (toolface 0°), rad.
    pub max_deflection_up_rad: f64,
    /// The larger of the two per metre of the stage's translation, rad/m.
    pub max_deflection_per_m: f64,
    /// Largest translation of G along the plate of one steer (either toolface), m.
    pub max_translation_m: f64,
}

/// Which bound makes a wreck infeasible.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// The geometric bound (proven): every schedule needs a bend tighter than the minimum
    /// bend radius.
    Geometry,
    /// The dynamics (estimate): no steer bends the bore as tightly per metre as the geometry
    /// needs.
    Dynamics,
    /// The stage budget (estimate): the turn needed takes more steer stages than
    /// `max_stages`.
    StageCount,
    /// Nothing rules the wreck out: an infeasible verdict is only the best attempt's.
    None,
}

impl Binding {
    /// The name used in `plan.json`.
    pub fn name(self) -> &'static str {
        match self {
            Binding::Geometry => "geometry",
            Binding::Dynamics => "dynamics",
            Binding::StageCount => "stage_count",
            Binding::None => "none",
        }
    }

    /// Whether the binding is a proof that no schedule is feasible.
    pub fn is_proof(self) -> bool {
        self == Binding::Geometry
    }
}

/// The steers' translation as the geometric bound uses it (see the module doc, step 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerOffset {
    /// Largest translation of G along the plate in one steer, T, m.
    pub translation_m: f64,
    /// Largest deflection of one steer the bound allows, θ_max, rad: the smaller of the
    /// table's and the judge's single-steer limit.
    pub deflection_rad: f64,
    /// How far one steer can move G off the axis path, e = 2 T sin((α + θ_max)/2), m.
    pub offset_m: f64,
    /// Most steers of a schedule: the stage budget.
    pub steers: usize,
}

impl SteerOffset {
    /// The offset of `w`'s steers from its capacity table.
    pub fn of(w: &WreckSpec, capacity: &[CapacityRow]) -> Self {
        let translation_m = capacity
            .iter()
            .map(|r| r.max_translation_m)
            .fold(0.0, f64::max);
        let table = capacity
            .iter()
            .map(|r| r.max_deflection_down_rad.max(r.max_deflection_up_rad))
            .fold(0.0, f64::max);
        let deflection_rad = table.min(w.bend_window_m / w.min_bend_radius_m);
        let beta = (w.bore.plate.guiding_angle_rad.abs() + deflection_rad).min(PI);
        Self {
            translation_m,
            deflection_rad,
            offset_m: 2.0 * translation_m * (0.5 * beta).sin(),
            steers: w.max_stages,
        }
    }
}

/// The certificate of a wreck (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    /// Bound (proven, module doc): every schedule the judge accepts from the entry under the
    /// clearance envelope to the exit needs a bend radius of at most this somewhere, m
    /// (infinite: no bend needed).
    pub geometric_radius_m: f64,
    /// The steers' translation that bound allows for.
    pub steer_offset: SteerOffset,
    /// Estimate: the total change of dip a bore in a vertical plane needs, rad.
    pub turn_needed_rad: f64,
    /// The largest deflection one steer can give within both the bend limit and the
    /// propulsion limits, rad (over the tabulated depths and propulsions).
    pub steer_max_rad: f64,
    /// Estimate: the fewest steer stages a feasible schedule in a vertical plane has.
    pub steers_lower_bound: usize,
    /// The capacity of the dynamics, by depth.
    pub capacity: Vec<CapacityRow>,
    /// Which bound rules the wreck out, if any.
    pub binding: Binding,
}

impl Bounds {
    /// The certificate in words, each number labelled as a bound or an estimate.
    pub fn text(&self, w: &WreckSpec) -> String {
        let radius = if self.geometric_radius_m.is_finite() {
            format!("{:.2} m", self.geometric_radius_m)
        } else {
            "infinite".to_owned()
        };
        let per_m = self
            .capacity
            .iter()
            .map(|r| r.max_deflection_per_m)
            .fold(0.0, f64::max);
        let o = &self.steer_offset;
        let lead = match self.binding {
            Binding::Geometry => format!(
                "the geometry binds: to pass under the clearance envelope and reach the exit, every schedule within the limits needs a bend radius of at most {radius} (bound) < minimum {:.1} m",
                w.min_bend_radius_m
            ),
            Binding::Dynamics => format!(
                "the dynamics may bind: no steer deflects more than {per_m:.4} rad/m (estimate, at the propulsion limits) < the {:.4} rad/m the geometry needs (bound)",
                1.0 / self.geometric_radius_m
            ),
            Binding::StageCount => format!(
                "the stage budget may bind: to pass under the clearance envelope and reach the exit, a bore in a vertical plane must turn its dip by at least {:.1} deg (estimate), one steer turns it at most {:.1} deg, so it needs at least {} steer stages (estimate) > max_stages {}",
                self.turn_needed_rad.to_degrees(),
                self.steer_max_rad.to_degrees(),
                self.steers_lower_bound,
                w.max_stages
            ),
            Binding::None => "no bound rules it out".to_owned(),
        };
        format!(
            "{lead}; geometric bound radius {radius} (bound, any bore of at most {} steers, each moving the bit up to {:.3} m off its axis: translation up to {:.3} m at the guiding angle); turn needed {:.1} deg, at least {} steer stages (estimates, a bore in a vertical plane, translations neglected)",
            o.steers,
            o.offset_m,
            o.translation_m,
            self.turn_needed_rad.to_degrees(),
            self.steers_lower_bound
        )
    }
}

/// The largest depth gain over north distance `d` (> 0) of a vertical-plane path with bend
/// radius `r`, from dip `g0` to dip `g1` (both already with their free end turns): `None` when
/// the dips cannot be joined, infinite when it can turn vertical. The bound needs only its
/// largest value over `g1`, the single arc (see `passes`); the tests check that claim on it.
#[cfg(test)]
fn max_depth_gain(d: f64, g0: f64, g1: f64, r: f64) -> Option<f64> {
    let (s0, s1) = (g0.sin(), g1.sin());
    if d < r * (2.0 * s0.max(s1) - s0 - s1) {
        return None;
    }
    let sm = 0.5 * (d / r + s0 + s1);
    if sm >= 1.0 {
        return Some(f64::INFINITY);
    }
    Some(r * (g0.cos() + g1.cos() - 2.0 * (1.0 - sm * sm).sqrt()))
}

/// As [`max_depth_gain`] with a free starting dip (the exit side, run backwards): the best is
/// one arc into `g1` from as steep a start as the distance allows.
fn max_depth_gain_free(d: f64, g1: f64, r: f64) -> f64 {
    let s0 = g1.sin() + d / r;
    if s0 >= 1.0 {
        f64::INFINITY
    } else {
        r * (g1.cos() - (1.0 - s0 * s0).sqrt())
    }
}

use std::f64::consts::{FRAC_PI_2, PI};

/// The ends and the slack of the geometric bound's test of one hull point.
#[derive(Debug, Clone, Copy)]
struct Ends {
    /// Start: north, depth and the axis's angle from north φ₀.
    n0: f64,
    z0: f64,
    phi0: f64,
    /// The exit's largest north and depth.
    ne: f64,
    ze: f64,
    /// The offset per steer, m, and the most steers.
    offset: f64,
    steers: usize,
}

/// Whether an axis path with bend measure ≤ `kappa` over window `window`, with the steers
/// split n₁ before and n₂ after, can pass the envelope point (`nk`, `zk`) (module doc, step 3).
fn passes(kappa: f64, window: f64, e: &Ends, nk: f64, zk: f64) -> bool {
    if nk - e.n0 <= 0.0 || e.ne - nk <= 0.0 {
        return true; // the point is not between entry and exit: it constrains nothing here
    }
    let r = 1.0 / kappa;
    let k = kappa * window;
    let g0k = (e.phi0 + k).min(FRAC_PI_2);
    // the half before the point: gain `need` over north `d`, arriving as steep as it can
    // (the closed form of `max_depth_gain` at the steepest arrival: one arc, written out so
    // that rounding cannot reject the arc that defines it)
    let fwd = |d: f64, need: f64| {
        let hi_s = g0k.sin() + d / r;
        if hi_s >= 1.0 {
            return (FRAC_PI_2, true); // it can turn vertical and dive as deep as it likes
        }
        let g1 = hi_s.asin();
        // the arrival dip φ is at most g1: the envelope's dip where it reaches the point
        (g1, r * (g0k.cos() - g1.cos()) >= need)
    };
    for n1 in 0..=e.steers {
        let n2 = e.steers - n1;
        let slack1 = n1 as f64 * e.offset;
        let slack2 = n2 as f64 * e.offset;
        let (g1, ok1) = fwd(nk - e.n0 + slack1, zk - e.z0 - slack1);
        if !ok1 {
            continue;
        }
        // the half after, run backwards: it arrives at the point with dip φ ≤ g1 (the
        // forward envelope there), plus its own free turn k
        let rise = max_depth_gain_free(e.ne - nk + slack2, (g1 + k).min(FRAC_PI_2), r);
        if rise >= zk - e.ze - slack2 {
            return true;
        }
    }
    false
}

/// The envelope points (north, depth) and the ends of the geometric bound.
fn geometry(
    w: &WreckSpec,
    start_m: &Vector3<f64>,
    axis: &Vector3<f64>,
    offset: &SteerOffset,
) -> (Ends, Vec<(f64, f64)>) {
    let pts: Vec<(f64, f64)> = w
        .hull
        .points
        .iter()
        .map(|&(n, b)| (n, b + w.clearance_m))
        .collect();
    let ze = match w.exit_kind {
        ExitKind::Seabed => 0.0,
        ExitKind::Pit => w.exit_m.z + w.exit_tolerance_m,
    };
    let ends = Ends {
        n0: start_m.x,
        z0: start_m.z,
        phi0: (axis.x / axis.norm()).clamp(-1.0, 1.0).acos(),
        ne: w.exit_m.x + w.exit_tolerance_m,
        ze,
        offset: offset.offset_m,
        steers: offset.steers,
    };
    (ends, pts)
}

/// The geometric bound R\* (module doc), m: infinite when a straight enough bore passes, 0
/// when no bend radius does. `capacity` is the table of the dynamics ([`SteerOffset::of`]).
pub fn geometric_radius_bound(
    w: &WreckSpec,
    start_m: &Vector3<f64>,
    axis: &Vector3<f64>,
    capacity: &[CapacityRow],
) -> f64 {
    let offset = SteerOffset::of(w, capacity);
    let (ends, pts) = geometry(w, start_m, axis, &offset);
    let window = w.bend_window_m;
    let ok = |kappa: f64| {
        pts.iter()
            .all(|&(nk, zk)| passes(kappa, window, &ends, nk, zk))
    };
    let (mut lo, mut hi) = (1e-6, 1e3);
    if ok(lo) {
        return f64::INFINITY;
    }
    if !ok(hi) {
        return 0.0;
    }
    for _ in 0..100 {
        let mid = (lo * hi).sqrt();
        if ok(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
        if hi / lo < 1.0 + 1e-10 {
            break;
        }
    }
    1.0 / hi
}

/// Estimate: the total change of dip a bore in a vertical plane needs, rad, neglecting the
/// steers' translation (see the module doc).
pub fn turn_needed(w: &WreckSpec, start_m: &Vector3<f64>, axis: &Vector3<f64>) -> f64 {
    let g0 = axis.z.clamp(-1.0, 1.0).asin();
    let (n0, z0) = (start_m.x, start_m.z);
    let ne = w.exit_m.x + w.exit_tolerance_m;
    let ze = match w.exit_kind {
        ExitKind::Seabed => 0.0,
        ExitKind::Pit => w.exit_m.z + w.exit_tolerance_m,
    };
    let mut worst: f64 = 0.0;
    for &(nk, b) in &w.hull.points {
        let zk = b + w.clearance_m;
        let (d1, d2) = (nk - n0, ne - nk);
        if d1 <= 0.0 || d2 <= 0.0 {
            continue;
        }
        let gd = ((zk - z0) / d1).atan();
        let gu = ((zk - ze) / d2).atan();
        let down = (gd - g0).max(0.0);
        let up = (g0.max(gd) + gu).max(0.0);
        worst = worst.max(down + up);
    }
    worst
}

/// The certificate of `w` from a start position and axis; `capacity` is the table of the
/// dynamics (from the planner's response table).
pub fn bounds(
    w: &WreckSpec,
    start_m: &Vector3<f64>,
    axis: &Vector3<f64>,
    capacity: Vec<CapacityRow>,
) -> Result<Bounds, StageError> {
    let radius = geometric_radius_bound(w, start_m, axis, &capacity);
    let steer_offset = SteerOffset::of(w, &capacity);
    let turn = turn_needed(w, start_m, axis);
    let bend_cap = w.bend_window_m / w.min_bend_radius_m;
    let dyn_cap = capacity
        .iter()
        .map(|r| r.max_deflection_down_rad.max(r.max_deflection_up_rad))
        .fold(0.0, f64::max);
    let steer_max = bend_cap.min(dyn_cap);
    let steers = if turn <= 0.0 {
        0
    } else if steer_max <= 0.0 {
        usize::MAX
    } else {
        (turn / steer_max - 1e-9).ceil().max(0.0) as usize
    };
    let per_m = capacity
        .iter()
        .map(|r| r.max_deflection_per_m)
        .fold(0.0, f64::max);
    let binding = if radius < w.min_bend_radius_m * (1.0 - 1e-9) {
        Binding::Geometry
    } else if radius.is_finite() && per_m < 1.0 / radius {
        Binding::Dynamics
    } else if steers > w.max_stages {
        Binding::StageCount
    } else {
        Binding::None
    };
    Ok(Bounds {
        geometric_radius_m: radius,
        steer_offset,
        turn_needed_rad: turn,
        steer_max_rad: steer_max,
        steers_lower_bound: steers,
        capacity,
        binding,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight line needs no bend: the gain along a constant dip is d·tan γ at any radius
    /// large enough, and the bang-bang formula reduces to it as the radius grows.
    #[test]
    fn depth_gain_hand_calcs() {
        // turning from horizontal to horizontal over d with radius r: two arcs, sin γm = d/2r,
        // depth 2 r (1 − cos γm)
        let (d, r) = (10.0_f64, 20.0_f64);
        let sm = d / (2.0 * r);
        let want = 2.0 * r * (1.0 - (1.0 - sm * sm).sqrt());
        assert!((max_depth_gain(d, 0.0, 0.0, r).unwrap() - want).abs() < 1e-12);
        // d ≥ 2r: it can turn vertical and go as deep as it likes
        assert_eq!(max_depth_gain(40.0, 0.0, 0.0, 20.0), Some(f64::INFINITY));
        // from 30° down to 30° up needs north r (sin 30 + sin 30) = r at least
        assert!(max_depth_gain(
            10.1,
            std::f64::consts::FRAC_PI_6,
            -std::f64::consts::FRAC_PI_6,
            10.0
        )
        .is_some());
        assert!(max_depth_gain(
            9.9,
            std::f64::consts::FRAC_PI_6,
            -std::f64::consts::FRAC_PI_6,
            10.0
        )
        .is_none());
        // free start: one arc into g1 over d
        let g1 = -0.2_f64;
        let s0 = g1.sin() + 3.0 / 20.0;
        let want = 20.0 * (g1.cos() - (1.0 - s0 * s0).sqrt());
        assert!((max_depth_gain_free(3.0, g1, 20.0) - want).abs() < 1e-12);
    }

    fn radius(e: &Ends, nk: f64, zk: f64) -> f64 {
        let ok = |kappa: f64| passes(kappa, 3.0, e, nk, zk);
        let (mut lo, mut hi) = (1e-6_f64, 1e3_f64);
        for _ in 0..200 {
            let mid = (lo * hi).sqrt();
            if ok(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        1.0 / hi
    }

    fn ends(offset: f64, steers: usize) -> Ends {
        Ends {
            n0: 0.0,
            z0: 1.0,
            phi0: 0.35,
            ne: 60.0,
            ze: 0.0,
            offset,
            steers,
        }
    }

    /// Step 3 of the proof: over the arrival dips a path can reach, the deepest point comes
    /// with the steepest arrival (one arc down), on a grid of starts, distances and radii.
    #[test]
    fn the_steepest_arrival_is_deepest() {
        for g0 in [0.0, 0.2, 0.5, 1.0] {
            for d in [0.5, 2.0, 5.0, 12.0] {
                for r in [3.0, 10.0, 30.0] {
                    let hi_s = f64::sin(g0) + d / r;
                    if hi_s >= 1.0 {
                        continue;
                    }
                    let g1 = hi_s.asin();
                    let arc = r * (f64::cos(g0) - g1.cos());
                    for i in 0..=200 {
                        let g = -FRAC_PI_2 + (g1 + FRAC_PI_2) * i as f64 / 200.0;
                        if let Some(x) = max_depth_gain(d, g0, g, r) {
                            assert!(x <= arc + 1e-9, "{g0} {d} {r} {g}: {x} > {arc}");
                        }
                    }
                }
            }
        }
    }

    /// The bound is monotone: a deeper envelope point needs a tighter bend.
    #[test]
    fn deeper_needs_tighter() {
        let mut last = f64::INFINITY;
        for zk in [1.5, 3.0, 5.0, 8.0, 12.0] {
            let r = radius(&ends(0.0, 0), 30.0, zk);
            assert!(r <= last * (1.0 + 1e-9), "{zk}: {r} > {last}");
            last = r;
        }
    }

    /// Allowing for the steers' translation only loosens the bound: more offset per steer, or
    /// more steers, never makes the radius every bore needs tighter.
    #[test]
    fn translation_loosens() {
        for zk in [3.0, 6.0, 10.0] {
            let mut last = 0.0;
            for (offset, steers) in [(0.0, 0), (0.05, 5), (0.1, 5), (0.1, 20), (0.3, 20)] {
                let r = radius(&ends(offset, steers), 4.0, zk);
                assert!(
                    r >= last * (1.0 - 1e-9),
                    "{zk} {offset} {steers}: {r} < {last}"
                );
                last = r;
            }
        }
    }

    /// Hand calc, no slack: a point just after the start needs the bore to dive from φ₀ in
    /// one arc. From φ₀ = 0 (plus the free turn k = 3κ) over d = 4 m to a depth gain h, the
    /// arc's gain r (cos g₀ − cos g₁) with sin g₁ = sin g₀ + d/r must reach h: the bisection
    /// finds that r, and the exit side (60 m away) does not bind.
    #[test]
    fn one_arc_hand_calc() {
        let e = Ends {
            phi0: 0.0,
            ..ends(0.0, 0)
        };
        let h = 2.0;
        let r = radius(&e, 4.0, 1.0 + h);
        let k = 3.0 / r;
        let g0 = k;
        let g1 = (g0.sin() + 4.0 / r).asin();
        let gain = r * (g0.cos() - g1.cos());
        assert!((gain - h).abs() < 1e-6, "{r}: gain {gain}");
    }
}
