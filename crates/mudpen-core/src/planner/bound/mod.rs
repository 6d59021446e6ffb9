//! The planner's certificate: what every schedule of a wreck needs.
//!
//! Each number is labelled a **bound** (proven below, for every schedule the judge accepts) or
//! an **estimate** (derived under a simplification, used to order the search and to explain
//! a verdict, never to prove one). The best attempt's numbers are the search's, not these.
//! docs/wreck.md, "The certificate", has the proofs in full; this is their outline.
//!
//! # Assumptions on the capacity table ([`CapacityRow`])
//!
//! The table steers a horizontal bit at depths 0, 0.5 m, ... down to the search's depth, up
//! and down, at propulsion levels that span the limits. The bounds take it as the dynamics'
//! envelope:
//! - **A1.** At each depth a steer's deflection and translation do not fall as its propulsion
//!   grows (checked on the table: where it fails, A1 is not used).
//! - **A2.** Between two rows (and at any toolface, from any attitude) a steer's deflection at
//!   a propulsion is at least the smallest, and its translation at most the largest, of the
//!   two rows' values at both toolfaces.
//! - **A3.** Below the deepest row no steer translates more than the deepest row's largest
//!   translation (soils whose strength does not fall with depth).
//!
//! # Step 1: the bore of G against an axis path (every bound)
//!
//! Drills move G along the bit's axis. A steer moves G along the plate, whose direction stays
//! within α + θ of the axis the steer started with (α the guiding angle, θ its deflection),
//! over its translation S. Replace each steer by a straight segment of length S along its
//! starting axis followed by a kink of its deflection: the result A is a path along the axis,
//! and G differs from A, after n steers, by at most the sum of 2 S sin((α + θ)/2) over them
//! (|u − t| = 2 sin(β/2) for unit vectors an angle β apart). Every steer deflects at most
//! θ₁ = min(table, `bend_window_m / min_bend_radius_m`) (the judge's limit on one steer), so
//! by A1-A3 it translates at most T(θ₁) ([`translation_for`]) and moves G at most
//! e = 2 T(θ₁) sin((α + θ₁)/2) off A ([`SteerOffset`]): the offset is coupled to the
//! deflection the bend limit allows, not charged the table's largest translation.
//!
//! # The turn bound ([`Bounds::steers_lower_bound`], [`Bounds::stages_lower_bound`]), proven
//!
//! Claim: a schedule with n₁ steers before an envelope point (n_k, z_k) and n₂ after it turns
//! its axis by at least D_k(n₁e, n₂e) in all, and by at least D¹_k(n₁e) before the point.
//! Up to the point A gains at least z₁ = z_k − z₀ − n₁e in depth over at most
//! x₁ = n_k − n₀ + n₁e of north, so ∫(t_z − c₁ t_x) ds ≥ 0 with c₁ = z₁/x₁: somewhere before
//! the point its axis t lies in the hemisphere H₁ = {t_z ≥ c₁ t_x}. After it A rises at least
//! z₂ = z_k − z_e − n₂e over at most x₂ = n_e − n_k + n₂e, so later somewhere t lies in
//! H₂ = {−t_z ≥ c₂ t_x}. A's axis moves on the unit sphere only at kinks, each by its
//! deflection, so the turn Σθ is at least the least length of a path of directions from the
//! entry axis t₀ into H₁ and then into H₂: D_k = min over t₁ ∈ H₁ of d(t₀, t₁) + d(t₁, H₂)
//! (d the angle on the sphere; d(t, H) = max(0, −asin(t·m)) for a hemisphere of unit normal
//! m). This holds in 3D: a bore that wanders sideways still has to point into both
//! hemispheres. It is found by branch and bound on the great circle bounding H₁ (the sum is
//! 2-Lipschitz in its arc), as a lower bound within 1e-5 rad.
//! Each steer turns at most θ₁, so n steers give at most nθ₁: the fewest steers is the least n
//! such that every point has a split n₁ + n₂ = n with nθ₁ ≥ D_k(n₁e, n₂e) (the offsets grow
//! with n, so the condition only gets easier with n). Stages: at least the steers, and one
//! more (a drill) when that many steers, each moving G at most T(θ₁), cannot cover the
//! horizontal distance to the exit less its tolerance. **Binds** (`stage_count`) when more
//! stages than `max_stages` are needed.
//!
//! # The geometric bound ([`geometric_radius_bound`]), proven
//!
//! Claim: every schedule within the limits, with at most `max_stages` steers, whose bore of G
//! passes at or below the clearance envelope (each hull point's bottom plus `clearance_m`)
//! and reaches the exit, has a bend measure κ ≥ 1/R\*, R\* = `geometric_radius_m`. When
//! R\* < `min_bend_radius_m` no schedule is feasible.
//!
//! 2. **The turn of A.** Between two points of A a distance Δs apart, the axis turns by at
//!    most κ(Δs + W): group the kinks greedily into runs whose gap (the judge's measure) is at
//!    most W; each run turns at most κW, and the runs start more than W apart along A, so there
//!    are at most Δs/W + 1 of them. The gaps in A are the judge's gaps plus the inserted
//!    segments, so only longer. And n steers turn it at most nθ₁ in all.
//! 3. **Any direction, not only a vertical plane.** Let φ be the angle of A's axis from north
//!    (the crossing's direction). Then A moves north by cos φ and down by at most sin φ per
//!    metre, and φ changes no faster than the axis turns. So before a hull point, A is no
//!    deeper at each north than a path in a vertical plane with dip φ; after it, A rises no
//!    more than one with dip −φ. Up to the point, with n₁ steers before it, φ is at most the
//!    envelope min(φ₀ + κ(s + W), φ₀ + n₁θ₁): the deepest such a path can be at north
//!    distance d is one arc down as hard as allowed, then straight once it reaches the cap
//!    (a path under the envelope is never deeper: its φ at each north is at most the
//!    envelope path's), and it arrives with φ at most the envelope's g₁ there. After the point
//!    φ is at most min(g₁ + κ(u + W), g₁ + n₂θ₁) again, and it rises most along the same
//!    shape. A hull point (n_k, z_k) is passable only if, for some split n₁ + n₂ =
//!    `max_stages` whose turn the turn bound allows (n₁θ₁ ≥ D¹_k and `max_stages`·θ₁ ≥ D_k),
//!    A can gain z_k − z₀ − n₁e in depth over a north of n_k − n₀ + n₁e, and rise
//!    z_k − z_e − n₂e over n_e − n_k + n₂e, where n_e is the exit target's north plus the
//!    tolerance and z_e the exit's depth ([`exit_depth_m`]: for a seabed exit the deepest the
//!    mudline lies within the exit's tolerance circle, 0 on the flat seabed; the pit's depth
//!    plus the tolerance). (Fewer steers only shrink the caps and the offsets.)
//! 4. Passability only grows with κ, so the smallest κ that passes every hull point, found by
//!    bisection, is a lower bound on every such schedule's bend measure; R\* is its inverse.
//!
//! # Estimates
//!
//! - **The capacity of the dynamics** ([`Bounds::capacity`]): the largest deflection one
//!   steer stage gives at each depth, over the tabulated propulsions in the limits, per metre
//!   of its translation, and the largest translation. `dynamics` binds (an estimate) when no
//!   steer deflects more per metre than the geometric bound needs.
//! - **The vertical-plane steer estimate** ([`Bounds::steers_estimate`]): the turn bound in
//!   a vertical plane with the translations neglected; the search uses it only to order and
//!   skip its shapes.

mod geometry;
mod offset;
mod turn;

pub use offset::{translation_for, CapacityRow, SteerOffset};

use nalgebra::Vector3;

use super::{ExitKind, WreckSpec};
use crate::error::StageError;
use crate::site::grid::ValidMudline;

/// Which bound makes a wreck infeasible.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// The geometric bound (proven): every schedule needs a bend tighter than the minimum
    /// bend radius.
    Geometry,
    /// The turn bound (proven): every schedule needs more stages than `max_stages`.
    StageCount,
    /// The dynamics (estimate): no steer bends the bore as tightly per metre as the geometry
    /// needs.
    Dynamics,
    /// Nothing rules the wreck out: an infeasible verdict is only the best attempt's.
    None,
}

impl Binding {
    /// The name used in `plan.json`.
    pub fn name(self) -> &'static str {
        match self {
            Binding::Geometry => "geometry",
            Binding::StageCount => "stage_count",
            Binding::Dynamics => "dynamics",
            Binding::None => "none",
        }
    }

    /// Whether the binding is a proof that no schedule is feasible.
    pub fn is_proof(self) -> bool {
        matches!(self, Binding::Geometry | Binding::StageCount)
    }
}

/// The certificate of a wreck (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    /// Bound (proven, module doc): every schedule the judge accepts from the entry under the
    /// clearance envelope to the exit needs a bend radius of at most this somewhere, m
    /// (infinite: no bend needed).
    pub geometric_radius_m: f64,
    /// The steers' translation the bounds allow for.
    pub steer_offset: SteerOffset,
    /// Bound: the turn of the axis that `steers_lower_bound` steers must give, rad (any
    /// direction, the steers' offsets allowed for).
    pub turn_needed_rad: f64,
    /// The largest deflection one steer can give within both the bend limit and the
    /// propulsion limits, θ₁, rad (over the tabulated depths and propulsions).
    pub steer_max_rad: f64,
    /// Bound: the fewest steer stages of any feasible schedule (`max_stages + 1`: more than
    /// the budget).
    pub steers_lower_bound: usize,
    /// Bound: the fewest stages of any feasible schedule.
    pub stages_lower_bound: usize,
    /// Estimate: the fewest steer stages of a bore in a vertical plane, translations
    /// neglected (orders the search's shapes).
    pub steers_estimate: usize,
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
            Binding::StageCount => format!(
                "the stage budget binds: to pass under the clearance envelope and reach the exit, every schedule must turn its axis by at least {:.1} deg (bound), one steer turns it at most {:.1} deg, so it needs at least {} stages (bound) > max_stages {}",
                self.turn_needed_rad.to_degrees(),
                self.steer_max_rad.to_degrees(),
                self.stages_lower_bound,
                w.max_stages
            ),
            Binding::Dynamics => format!(
                "the dynamics may bind: no steer deflects more than {per_m:.4} rad/m (estimate, at the propulsion limits) < the {:.4} rad/m the geometry needs (bound)",
                1.0 / self.geometric_radius_m
            ),
            Binding::None => "no bound rules it out".to_owned(),
        };
        format!(
            "{lead}; geometric bound radius {radius} (bound, any bore of at most {} steers, each moving the bit up to {:.3} m off its axis: translation up to {:.3} m at the guiding angle and a deflection up to {:.1} deg); turn needed {:.1} deg, at least {} steer stages and {} stages (bounds, any direction)",
            o.steers,
            o.offset_m,
            o.translation_m,
            o.deflection_rad.to_degrees(),
            self.turn_needed_rad.to_degrees(),
            self.steers_lower_bound,
            self.stages_lower_bound
        )
    }
}

/// The ends and the slack of the bounds' test of one hull point.
#[derive(Debug, Clone, Copy)]
struct Ends {
    /// Start: north, depth and the axis's angle from north φ₀.
    n0: f64,
    z0: f64,
    phi0: f64,
    /// The exit's largest north and depth.
    ne: f64,
    ze: f64,
    /// The offset per steer, m, the most steers, and the largest deflection of one, rad.
    offset: f64,
    steers: usize,
    theta1: f64,
}

/// The envelope points (north, depth) and the ends of the bounds.
fn geometry_of(
    w: &WreckSpec,
    start_m: &Vector3<f64>,
    axis: &Vector3<f64>,
    offset: &SteerOffset,
    ze: f64,
) -> (Ends, Vec<(f64, f64)>) {
    let pts: Vec<(f64, f64)> = w
        .hull
        .points
        .iter()
        .map(|&(n, b)| (n, b + w.clearance_m))
        .collect();
    let ends = Ends {
        n0: start_m.x,
        z0: start_m.z,
        phi0: (axis.x / axis.norm()).clamp(-1.0, 1.0).acos(),
        ne: w.exit_m.x + w.exit_tolerance_m,
        ze,
        offset: offset.offset_m,
        steers: offset.steers,
        theta1: offset.deflection_rad,
    };
    (ends, pts)
}

/// The turn bound's verdict on each envelope point and split n₁ of `ends.steers` steers:
/// whether the split gives the point the turn it needs (module doc, step 3).
fn turn_verdicts(turns: &turn::Turns, ends: &Ends, points: usize) -> Vec<Vec<bool>> {
    let n = ends.steers;
    let have = |m: usize| m as f64 * ends.theta1 * (1.0 + 1e-9);
    (0..points)
        .map(|k| {
            (0..=n)
                .map(|n1| {
                    let (all, before) = turns.at(k, n1, n - n1);
                    all <= have(n) && before <= have(n1)
                })
                .collect()
        })
        .collect()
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
    let ze = exit_depth_m(w, &ValidMudline::default());
    let (ends, pts) = geometry_of(w, start_m, axis, &offset, ze);
    let turns = turn::Turns::new(&ends, axis, &pts);
    let verdicts = turn_verdicts(&turns, &ends, pts.len());
    geometry::radius(&ends, w.bend_window_m, &pts, &verdicts)
}

/// Estimate: the total change of dip a bore in a vertical plane needs, rad, neglecting the
/// steers' translation (see the module doc).
pub fn turn_needed(w: &WreckSpec, start_m: &Vector3<f64>, axis: &Vector3<f64>) -> f64 {
    turn_needed_to(w, start_m, axis, exit_depth_m(w, &ValidMudline::default()))
}

/// The depth z_e that a bore must rise to at its exit, m (the module doc): for a seabed exit
/// the deepest the mudline `mudline` lies within the exit's tolerance circle (0 on the flat
/// seabed), for a pit the pit's depth plus the tolerance.
pub fn exit_depth_m(w: &WreckSpec, mudline: &ValidMudline) -> f64 {
    match w.exit_kind {
        ExitKind::Seabed => mudline.deepest_within(w.exit_m.x, w.exit_m.y, w.exit_tolerance_m),
        ExitKind::Pit => w.exit_m.z + w.exit_tolerance_m,
    }
}

/// [`turn_needed`] to the exit depth `ze`.
fn turn_needed_to(w: &WreckSpec, start_m: &Vector3<f64>, axis: &Vector3<f64>, ze: f64) -> f64 {
    let g0 = axis.z.clamp(-1.0, 1.0).asin();
    let (n0, z0) = (start_m.x, start_m.z);
    let ne = w.exit_m.x + w.exit_tolerance_m;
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
/// The certificate of `w` from a start position and axis on the flat seabed; `capacity` is
/// the table of the dynamics (from the planner's response table).
pub fn bounds(
    w: &WreckSpec,
    start_m: &Vector3<f64>,
    axis: &Vector3<f64>,
    capacity: Vec<CapacityRow>,
) -> Result<Bounds, StageError> {
    bounds_under(w, &ValidMudline::default(), start_m, axis, capacity)
}

/// [`bounds`] under the mudline `mudline` (a site's, in the bore's frame): a seabed exit's
/// bore rises to the deepest the mudline lies within the exit's tolerance circle
/// ([`exit_depth_m`]), which every bore that comes up there reaches.
pub fn bounds_under(
    w: &WreckSpec,
    mudline: &ValidMudline,
    start_m: &Vector3<f64>,
    axis: &Vector3<f64>,
    capacity: Vec<CapacityRow>,
) -> Result<Bounds, StageError> {
    let steer_offset = SteerOffset::of(w, &capacity);
    let ze = exit_depth_m(w, mudline);
    let (ends, pts) = geometry_of(w, start_m, axis, &steer_offset, ze);
    let turns = turn::Turns::new(&ends, axis, &pts);
    let verdicts = turn_verdicts(&turns, &ends, pts.len());
    let radius = geometry::radius(&ends, w.bend_window_m, &pts, &verdicts);
    let steer_max = steer_offset.deflection_rad;
    let (steers, turn) = turns.steers_needed(steer_max, w.max_stages);
    let distance = (w.exit_m.xy() - start_m.xy()).norm() - w.exit_tolerance_m;
    let stages = turn::stages_needed(steers, steer_offset.translation_m, distance);
    let estimate_turn = turn_needed_to(w, start_m, axis, ze);
    let steers_estimate = if estimate_turn <= 0.0 {
        0
    } else if steer_max <= 0.0 {
        usize::MAX
    } else {
        (estimate_turn / steer_max - 1e-9).ceil().max(0.0) as usize
    };
    let per_m = capacity
        .iter()
        .map(|r| r.max_deflection_per_m)
        .fold(0.0, f64::max);
    let binding = if radius < w.min_bend_radius_m * (1.0 - 1e-9) {
        Binding::Geometry
    } else if stages > w.max_stages {
        Binding::StageCount
    } else if radius.is_finite() && per_m < 1.0 / radius {
        Binding::Dynamics
    } else {
        Binding::None
    };
    Ok(Bounds {
        geometric_radius_m: radius,
        steer_offset,
        turn_needed_rad: turn,
        steer_max_rad: steer_max,
        steers_lower_bound: steers,
        stages_lower_bound: stages,
        steers_estimate,
        capacity,
        binding,
    })
}
