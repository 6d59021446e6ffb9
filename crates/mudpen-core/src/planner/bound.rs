//! The planner's certificate: estimates of what every schedule of a wreck needs.
//!
//! **Not yet proven bounds.** Each number below is derived for the path of the bit's axis.
//! A steer also translates G a few decimetres along the plate, at the guiding angle to the
//! axis, which moves the path deeper (or higher) than its turning alone allows. That term is
//! neglected, so the numbers can be optimistic: generated crossings that a simulated witness
//! schedule threads were labelled `geometry` with radii of 6.5 m and 7.6 m against a 10 m
//! limit. The text therefore calls every number an *estimate*. The search uses them only to
//! order and prune candidates; every plan it returns is verified by the full simulation, so no
//! false "feasible" can come from them, but a "binds" verdict is not a proof of infeasibility.
//!
//! - **The geometric bound** ([`geometric_radius_bound`]). Along any bore the dip γ (the angle
//!   of the path below horizontal) changes no faster than the path turns. The bend measure
//!   allows at most κ·W of turn within a window W, so between two points Δs apart the dip
//!   changes by at most κ(Δs + W). For a bore in a vertical plane (north progress cos γ per
//!   metre), the deepest it can be at north n, arriving with dip γ, is reached by turning down
//!   as hard as allowed and then up as hard as allowed (a free turn of κ·W at each end), which
//!   has a closed form. The bore must be at or below the clearance envelope at every hull
//!   point, having come from the entry and being able to go on to the exit; the smallest κ for
//!   which some dip at the hull point allows both is found by bisection. Its inverse is the
//!   largest bend radius any such bore can keep: **every** bore in a vertical plane needs a
//!   bend at least that tight somewhere. The bound assumes a bore in a vertical plane (a bore
//!   that wanders sideways gains depth per metre of north faster than this allows, a helix
//!   being the extreme), which is what a threading job drills.
//! - **The capacity of the dynamics** ([`Bounds::capacity`]): the largest deflection one steer
//!   stage gives at each depth, over the tabulated propulsions in the limits, and per metre of
//!   its translation.
//! - **The turn needed** and **the steer-stage lower bound**: by the mean value theorem the bore
//!   must somewhere dip at least as steeply as the line from the entry to each envelope point,
//!   and somewhere rise at least as steeply as the line from it to the exit; the dip must
//!   change by at least the sum, and each steer changes it by at most the largest deflection
//!   that fits the bend limit and the propulsion limits.
//!
//! Every number is such an estimate unless it is named as the best attempt.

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
}

/// Which bound makes a wreck infeasible.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// The geometric bound: every bore needs a bend tighter than the minimum bend radius.
    Geometry,
    /// The dynamics: no steer bends the bore as tightly per metre as the geometry needs.
    Dynamics,
    /// The stage budget: the turn needed takes more steer stages than `max_stages`.
    StageCount,
    /// No bound rules the wreck out: an infeasible verdict is only the best attempt's.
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
}

/// The certificate of a wreck (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    /// Bound: every bore in a vertical plane from the entry under the clearance envelope to
    /// the exit needs a bend radius of at most this somewhere, m (infinite: no bend needed).
    pub geometric_radius_m: f64,
    /// Bound: the total change of dip any bore needs, rad.
    pub turn_needed_rad: f64,
    /// The largest deflection one steer can give within both the bend limit and the
    /// propulsion limits, rad (over the tabulated depths and propulsions).
    pub steer_max_rad: f64,
    /// Bound: the fewest steer stages any feasible schedule has.
    pub steers_lower_bound: usize,
    /// The capacity of the dynamics, by depth.
    pub capacity: Vec<CapacityRow>,
    /// Which bound rules the wreck out, if any.
    pub binding: Binding,
}

impl Bounds {
    /// The certificate in words, each number labelled as a bound.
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
        let lead = match self.binding {
            Binding::Geometry => format!(
                "the geometry binds: to pass under the clearance envelope and reach the exit, a bore of the bit's axis needs a bend radius of at most {radius} (estimate) < minimum {:.1} m",
                w.min_bend_radius_m
            ),
            Binding::Dynamics => format!(
                "the dynamics bind: no steer deflects more than {per_m:.4} rad/m (estimate, at the propulsion limits) < the {:.4} rad/m the geometry needs (estimate)",
                1.0 / self.geometric_radius_m
            ),
            Binding::StageCount => format!(
                "the stage budget binds: to pass under the clearance envelope and reach the exit, the bore must turn its dip by at least {:.1} deg (estimate), one steer turns it at most {:.1} deg (estimate), so it needs at least {} steer stages (estimate) > max_stages {}",
                self.turn_needed_rad.to_degrees(),
                self.steer_max_rad.to_degrees(),
                self.steers_lower_bound,
                w.max_stages
            ),
            Binding::None => "no estimate rules it out".to_owned(),
        };
        format!(
            "{lead}; geometric bound radius {radius}, turn needed {:.1} deg, at least {} steer stages (estimates, neglecting the steers' translation)",
            self.turn_needed_rad.to_degrees(),
            self.steers_lower_bound
        )
    }
}

/// The largest depth gain over north distance `d` (> 0) of a vertical-plane path with bend
/// radius `r`, from dip `g0` to dip `g1` (both already with their free end turns): `None` when
/// the dips cannot be joined, infinite when it can turn vertical.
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

use std::f64::consts::FRAC_PI_2;

/// Whether a vertical-plane path with bend measure ≤ `kappa` over window `window` can start at
/// (`n0`, `z0`) with dip `g0`, be at or below `zk` at north `nk`, and end at depth `ze` at
/// north `ne` with any dip.
#[allow(clippy::too_many_arguments)] // the nine numbers of one necessary condition
fn passes(
    kappa: f64,
    window: f64,
    n0: f64,
    z0: f64,
    g0: f64,
    nk: f64,
    zk: f64,
    ne: f64,
    ze: f64,
) -> bool {
    let (d1, d2) = (nk - n0, ne - nk);
    if d1 <= 0.0 || d2 <= 0.0 {
        return true; // the point is not between entry and exit: it constrains nothing here
    }
    let r = 1.0 / kappa;
    let k = kappa * window;
    let g0k = (g0 + k).min(FRAC_PI_2);
    let fwd = |g: f64| max_depth_gain(d1, g0k, (g + k).min(FRAC_PI_2), r).map(|x| z0 + x);
    let bwd = |g: f64| ze + max_depth_gain_free(d2, (-g + k).min(FRAC_PI_2), r);
    // B is non-increasing in the dip at the point: the largest dip with B ≥ zk
    if bwd(-FRAC_PI_2) < zk {
        return false;
    }
    let gb = if bwd(FRAC_PI_2) >= zk {
        FRAC_PI_2
    } else {
        let (mut lo, mut hi) = (-FRAC_PI_2, FRAC_PI_2);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if bwd(mid) >= zk {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    };
    // F is defined where sin(g + k) lies within d1/r of sin(g0k), and non-decreasing there:
    // the best dip is the largest defined one not above gb
    let s0 = g0k.sin();
    let hi_s = s0 + d1 / r;
    let g_hi = if hi_s >= 1.0 {
        FRAC_PI_2
    } else {
        hi_s.asin() - k
    };
    let g_lo = (s0 - d1 / r).max(-1.0).asin() - k;
    let g = gb.min(g_hi);
    if g < g_lo - 1e-12 {
        return false;
    }
    let g = g.max(g_lo);
    fwd(g).is_some_and(|z| z >= zk)
}

/// The envelope points and the end conditions of the geometric bound, in the vertical plane
/// of the start: (n0, z0, dip0, points (north, depth), exit north, exit depth).
#[allow(clippy::type_complexity)]
fn geometry(
    w: &WreckSpec,
    start_m: &Vector3<f64>,
    axis: &Vector3<f64>,
) -> (f64, f64, f64, Vec<(f64, f64)>, f64, f64) {
    let dip0 = axis.z.clamp(-1.0, 1.0).asin();
    let pts: Vec<(f64, f64)> = w
        .hull
        .points
        .iter()
        .map(|&(n, b)| (n, b + w.clearance_m))
        .collect();
    let ne = w.exit_m.x + w.exit_tolerance_m;
    let ze = match w.exit_kind {
        ExitKind::Seabed => 0.0,
        ExitKind::Pit => w.exit_m.z + w.exit_tolerance_m,
    };
    (start_m.x, start_m.z, dip0, pts, ne, ze)
}

/// The geometric bound (see the module doc), m: infinite when a straight enough bore passes.
pub fn geometric_radius_bound(w: &WreckSpec, start_m: &Vector3<f64>, axis: &Vector3<f64>) -> f64 {
    let (n0, z0, g0, pts, ne, ze) = geometry(w, start_m, axis);
    let window = w.bend_window_m;
    let ok = |kappa: f64| {
        pts.iter()
            .all(|&(nk, zk)| passes(kappa, window, n0, z0, g0, nk, zk, ne, ze))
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

/// Bound: the total change of dip any bore needs, rad (see the module doc).
pub fn turn_needed(w: &WreckSpec, start_m: &Vector3<f64>, axis: &Vector3<f64>) -> f64 {
    let (n0, z0, g0, pts, ne, ze) = geometry(w, start_m, axis);
    let mut worst: f64 = match w.exit_kind {
        // a seabed exit must end rising
        ExitKind::Seabed => 0.0,
        ExitKind::Pit => 0.0,
    };
    for (nk, zk) in pts {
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
    let radius = geometric_radius_bound(w, start_m, axis);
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

    /// The bound is monotone: a deeper envelope point needs a tighter bend.
    #[test]
    fn deeper_needs_tighter() {
        let mut last = f64::INFINITY;
        for zk in [1.5, 3.0, 5.0, 8.0, 12.0] {
            let r = {
                let ok = |kappa: f64| passes(kappa, 3.0, 0.0, 1.0, 0.35, 30.0, zk, 60.0, 0.0);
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
            };
            assert!(r <= last * (1.0 + 1e-9), "{zk}: {r} > {last}");
            last = r;
        }
    }
}
