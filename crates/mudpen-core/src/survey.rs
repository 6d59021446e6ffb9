//! Survey maths for 3D bores: minimum curvature, dogleg severity, toolface and the inverse
//! (positions → survey), with the standard directional-drilling conventions.
//!
//! This module owns the geometry of a bore as a driller records it: a list of survey
//! [`Station`]s (measured depth, inclination, azimuth) and the [`Position`]s they imply. It
//! takes data and returns data; the planner and clearance checks are meant to build on it.
//!
//! # Conventions
//! - **Frame**: north, east, TVD (true vertical depth, positive *down*, measured below the
//!   seabed here). All lengths are metres, all angles radians; degrees appear only in
//!   [`dls_deg_per_30m`].
//! - **Inclination** `I` ∈ [0, π]: 0 is vertically down, π/2 horizontal, beyond π/2 the hole
//!   climbs. **Azimuth** `A`: from north, clockwise looking down (east is π/2). Inputs may
//!   carry any finite azimuth (it is taken modulo 2π); outputs are in [0, 2π), and the
//!   azimuth of a vertical tangent is 0.
//! - **Unit tangent**: `t = (sin I cos A, sin I sin A, cos I)` in (N, E, TVD) ([`tangent`],
//!   inverted by [`inc_azi`]).
//! - **Minimum curvature**: consecutive stations are joined by the circular arc tangent to
//!   both station tangents. With dogleg β (angle between the tangents) and course length
//!   ΔMD, the chord is `ΔMD/2 · RF(β) · (t₁ + t₂)`, `RF = 2/β · tan(β/2)`
//!   ([`ratio_factor`]). The dogleg comes from the half-angle form
//!   `β = 2·atan2(|t₂ − t₁|, |t₂ + t₁|)`, which keeps full relative accuracy for tiny
//!   doglegs where `acos(t₁·t₂)` loses half the digits (a 1e-9 rad dogleg reads as 0 or
//!   1.5e-8 rad through `acos`).
//! - **Toolface** ω ∈ [0, 2π) of the dogleg, high-side referenced and clockwise looking down
//!   the hole: 0 builds (high side, up), π/2 turns right, π drops (low side), 3π/2 turns
//!   left. On an exactly vertical hole there is no high side, and ω is the *azimuth of the
//!   bend direction* from north (the magnetic-toolface convention), whatever azimuth the
//!   vertical station carries. See [`toolface_rad`].
//! - **Exact reversal** (β = π): the arc's plane is undefined. Positions then use the arc
//!   that bends towards the high side of the first tangent (towards north when vertical),
//!   so every finite input has an answer; [`toolface_rad`] reports `None`.
//!
//! All functions are total: they never panic, on any input. [`minimum_curvature`] and
//! [`stations_from_positions`] validate their inputs once and return a [`SurveyError`]
//! naming the offending station or position.
//!
//! # Why hand-written
//! `cargo search minimum curvature` could not be run when this was written (the registry
//! mirror answered its search API with 404), so crates.io was checked through the crates'
//! published documentation instead. What exists: `petekio` (a subsurface data-ingestion
//! layer: surfaces, wells, loading and statistics, with a minimum-curvature kernel inside),
//! `energyml-geometry` (EnergyML representations to points and a coordinate reference
//! system) and `petektools` (gridding kernels with Python bindings, where "minimum
//! curvature" is a *gridding* method, not a survey method). As far as their documentation
//! shows, none offers toolface or the positions → survey inverse; each would bring a
//! data-model or I/O layer into this pure core; and the whole subject is a page of textbook
//! formulas. Writing them by hand and testing them against hand calculations is cheaper
//! than any of those dependencies (STYLE.md, "Before you add a helper"). Vectors are
//! nalgebra's.
//!
//! ```
//! use mudpen_core::survey::{minimum_curvature, stations_from_positions, Position, Station};
//! use std::f64::consts::FRAC_PI_2;
//! // Build from vertical to horizontal, heading north, over a quarter circle of radius 100 m.
//! let r = 100.0;
//! let survey = [
//!     Station { md_m: 0.0, inc_rad: 0.0, azi_rad: 0.0 },
//!     Station { md_m: FRAC_PI_2 * r, inc_rad: FRAC_PI_2, azi_rad: 0.0 },
//! ];
//! let pos = minimum_curvature(Position::default(), &survey).unwrap();
//! assert!((pos[1].north_m - r).abs() < 1e-9 && (pos[1].tvd_m - r).abs() < 1e-9);
//! // And back: the positions and the first tangent give the survey again.
//! let back = stations_from_positions(&pos, (0.0, 0.0)).unwrap();
//! assert!((back[1].md_m - FRAC_PI_2 * r).abs() < 1e-9);
//! assert!((back[1].inc_rad - FRAC_PI_2).abs() < 1e-12);
//! ```

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::Vector3;
use thiserror::Error;

/// Below this |argument| (rad) `sin x / x` and `tan x / x` are taken from their Taylor series.
///
/// At 1e-4 the first dropped term is below 1e-26 relative, and above it the direct quotient
/// is accurate to a few ulp, so the switch is invisible.
const SERIES_BELOW: f64 = 1e-4;

/// Doglegs below this (rad) have no meaningful bend plane: [`toolface_rad`] returns `None`.
///
/// Two stations that differ only by round-off (an azimuth given as A and as A + 2π, say)
/// differ by ~1e-16 rad, and the direction of such a "dogleg" is noise. 1e-12 rad bends a
/// kilometre of hole by a nanometre, far below any survey tool's resolution.
const MIN_PLANE_DOGLEG_RAD: f64 = 1e-12;

/// Tangents whose dogleg is within this sine of π count as an exact reversal.
///
/// There the inputs' round-off (~1e-16) turns the bend plane by 1e-4 rad or more, so the
/// plane means nothing and the module's reversal convention applies instead (module doc).
const REVERSAL_SIN: f64 = 1e-12;

/// A survey station: measured depth and the hole's direction there.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Station {
    /// Measured depth along the hole, m. Non-decreasing along a survey.
    pub md_m: f64,
    /// Inclination from vertically down, rad, in [0, π] (π/2 is horizontal).
    pub inc_rad: f64,
    /// Azimuth from north, clockwise looking down, rad. Outputs are in [0, 2π); inputs may
    /// be any finite angle.
    pub azi_rad: f64,
}

/// A point of the bore in the (north, east, TVD) frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Position {
    /// Northing from the frame origin, m.
    pub north_m: f64,
    /// Easting from the frame origin, m.
    pub east_m: f64,
    /// True vertical depth below the seabed, m (positive down).
    pub tvd_m: f64,
}

impl From<Position> for Vector3<f64> {
    fn from(p: Position) -> Self {
        Vector3::new(p.north_m, p.east_m, p.tvd_m)
    }
}

impl From<Vector3<f64>> for Position {
    fn from(v: Vector3<f64>) -> Self {
        Position {
            north_m: v.x,
            east_m: v.y,
            tvd_m: v.z,
        }
    }
}

/// Invalid survey input. Every variant names the station or position it was found at.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SurveyError {
    /// A station field is NaN or infinite. For [`stations_from_positions`], station 0 is the
    /// start tangent.
    #[error("station {index}: {field} = {value} is not finite")]
    NonFiniteStation {
        /// Index of the station in the input slice.
        index: usize,
        /// The field: `md_m`, `inc_rad` or `azi_rad`.
        field: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// An inclination outside [0, π].
    #[error("station {index}: inclination {inc_rad} rad is outside [0, π]")]
    InclinationOutOfRange {
        /// Index of the station in the input slice.
        index: usize,
        /// The rejected inclination, rad.
        inc_rad: f64,
    },
    /// A measured depth smaller than the previous station's.
    #[error("station {index}: measured depth {md_m} m is less than the previous station's {prev_md_m} m")]
    DecreasingMd {
        /// Index of the offending station (≥ 1).
        index: usize,
        /// Its measured depth, m.
        md_m: f64,
        /// The previous station's measured depth, m.
        prev_md_m: f64,
    },
    /// The start position of [`minimum_curvature`] is not finite.
    #[error("start position: {field} = {value} m is not finite")]
    NonFiniteStart {
        /// The field: `north_m`, `east_m` or `tvd_m`.
        field: &'static str,
        /// The rejected value, m.
        value: f64,
    },
    /// A position given to [`stations_from_positions`] is not finite.
    #[error("position {index}: {field} = {value} m is not finite")]
    NonFinitePosition {
        /// Index of the position in the input slice.
        index: usize,
        /// The field: `north_m`, `east_m` or `tvd_m`.
        field: &'static str,
        /// The rejected value, m.
        value: f64,
    },
    /// The chord to this position makes 90° or more with the incoming tangent, so no
    /// minimum-curvature arc (dogleg < 180°) reaches it: the positions are not a
    /// minimum-curvature path with that start tangent.
    #[error(
        "position {index}: the chord from the previous position leaves the incoming tangent at {angle_rad} rad (≥ π/2): no minimum-curvature arc reaches it"
    )]
    ChordBehindTangent {
        /// Index of the position the chord ends at (≥ 1).
        index: usize,
        /// Angle between the incoming tangent and the chord, rad.
        angle_rad: f64,
    },
}

/// Unit tangent in (N, E, TVD) for inclination `inc_rad` and azimuth `azi_rad`:
/// `(sin I cos A, sin I sin A, cos I)`.
///
/// ```
/// use mudpen_core::survey::tangent;
/// use std::f64::consts::FRAC_PI_2;
/// let t = tangent(FRAC_PI_2, FRAC_PI_2); // horizontal, heading east
/// assert!((t - nalgebra::Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
/// ```
pub fn tangent(inc_rad: f64, azi_rad: f64) -> Vector3<f64> {
    let (si, ci) = inc_rad.sin_cos();
    let (sa, ca) = azi_rad.sin_cos();
    Vector3::new(si * ca, si * sa, ci)
}

/// Inclination and azimuth (rad) of a direction `t` in (N, E, TVD); the inverse of
/// [`tangent`].
///
/// `t` need not be unit length. Inclination is in [0, π], azimuth in [0, 2π), and a vertical
/// `t` (no horizontal component) has azimuth 0 by convention. The zero vector gives (0, 0).
///
/// ```
/// use mudpen_core::survey::inc_azi;
/// let (inc, azi) = inc_azi(&nalgebra::Vector3::new(-1.0, -1.0, 0.0)); // horizontal, south-west
/// assert!((inc.to_degrees() - 90.0).abs() < 1e-12 && (azi.to_degrees() - 225.0).abs() < 1e-12);
/// ```
pub fn inc_azi(t: &Vector3<f64>) -> (f64, f64) {
    let horizontal = t.x.hypot(t.y);
    let inc = horizontal.atan2(t.z);
    // atan2(-0, -0) is -π, so test the vertical case explicitly rather than trust atan2.
    let azi = if horizontal == 0.0 {
        0.0
    } else {
        wrap_2pi(t.y.atan2(t.x))
    };
    (inc, azi)
}

/// Minimum-curvature ratio factor `RF(β) = 2/β · tan(β/2)`, its series
/// `1 + β²/12 + β⁴/120` for tiny β (RF(0) = 1).
///
/// Defined for |β| < π; returns `+∞` for |β| ≥ π (an exact reversal), where the chord formula
/// `ΔMD/2 · RF · (t₁ + t₂)` is the indeterminate ∞ · 0.
///
/// ```
/// use mudpen_core::survey::ratio_factor;
/// assert_eq!(ratio_factor(0.0), 1.0);
/// let b = std::f64::consts::FRAC_PI_2; // a quarter circle: RF = 4/π
/// assert!((ratio_factor(b) - 4.0 / std::f64::consts::PI).abs() < 1e-15);
/// ```
pub fn ratio_factor(beta_rad: f64) -> f64 {
    let b = beta_rad.abs();
    if b < SERIES_BELOW {
        let b2 = b * b;
        1.0 + b2 / 12.0 + b2 * b2 / 120.0
    } else if b >= PI {
        f64::INFINITY
    } else {
        2.0 / b * (0.5 * b).tan()
    }
}

/// Dogleg β (rad, in [0, π]) between the tangents of stations `a` and `b`, from the
/// half-angle form `2·atan2(|t_b − t_a|, |t_b + t_a|)`, accurate for tiny doglegs.
///
/// ```
/// use mudpen_core::survey::{dogleg_rad, Station};
/// let a = Station { md_m: 0.0, inc_rad: 0.5, azi_rad: 1.0 };
/// let b = Station { inc_rad: 0.5 + 1e-9, ..a };
/// assert!((dogleg_rad(&a, &b) - 1e-9).abs() < 1e-15);
/// ```
pub fn dogleg_rad(a: &Station, b: &Station) -> f64 {
    Arc::new(station_tangent(a), station_tangent(b)).beta
}

/// Dogleg severity from `a` to `b`, in degrees per 30 m of course length |ΔMD|; 0 for a zero
/// course length.
///
/// ```
/// use mudpen_core::survey::{dls_deg_per_30m, Station};
/// // 90° over 900 m: 3°/30 m.
/// let a = Station { md_m: 100.0, inc_rad: 0.0, azi_rad: 0.0 };
/// let b = Station { md_m: 1000.0, inc_rad: std::f64::consts::FRAC_PI_2, azi_rad: 0.0 };
/// assert!((dls_deg_per_30m(&a, &b) - 3.0).abs() < 1e-12);
/// ```
pub fn dls_deg_per_30m(a: &Station, b: &Station) -> f64 {
    let course_m = (b.md_m - a.md_m).abs();
    if course_m == 0.0 {
        0.0
    } else {
        dogleg_rad(a, b).to_degrees() * 30.0 / course_m
    }
}

/// Toolface ω (rad, in [0, 2π)) of the dogleg from `a` to `b`: the direction, seen looking
/// down the hole at `a`, in which the arc bends.
///
/// ω is measured clockwise (looking down the hole) from the high side of `a`'s tangent:
/// 0 is a pure build (towards the high side, up), π/2 a right turn, π a pure drop (low side)
/// and 3π/2 a left turn. The high side is `∂t/∂I = (cos I cos A, cos I sin A, −sin I)` and
/// the right-hand side `(−sin A, cos A, 0)`.
///
/// **Vertical hole** (`a` exactly vertical, I = 0 or a tangent with no horizontal part):
/// there is no high side, so ω is referenced to north instead (the magnetic-toolface
/// convention): ω is the azimuth of the direction the hole kicks off in, whatever azimuth
/// `a` carries. (For a vertically *up* tangent the same rule gives reference south, right
/// east.) Near vertical the gravity toolface is continuous but ill-conditioned: it jumps
/// by `a`'s azimuth between I = 0 and I = 0⁺, as it does on a rig.
///
/// Returns `None` when the bend plane is undefined: a dogleg below 1e-12 rad (straight hole,
/// or stations differing by round-off only) or an exact reversal (dogleg π).
///
/// ```
/// use mudpen_core::survey::{toolface_rad, Station};
/// use std::f64::consts::FRAC_PI_2;
/// let a = Station { md_m: 0.0, inc_rad: FRAC_PI_2, azi_rad: 0.0 }; // horizontal, north
/// let right = Station { md_m: 30.0, azi_rad: 0.1, ..a };
/// assert!((toolface_rad(&a, &right).unwrap() - FRAC_PI_2).abs() < 1e-12);
/// assert_eq!(toolface_rad(&a, &Station { md_m: 30.0, ..a }), None);
/// ```
pub fn toolface_rad(a: &Station, b: &Station) -> Option<f64> {
    let arc = Arc::new(station_tangent(a), station_tangent(b));
    if !arc.plane_defined {
        return None;
    }
    let (high, right) = high_side_frame(&arc.t1);
    let omega = arc.bend.dot(&right).atan2(arc.bend.dot(&high));
    Some(wrap_2pi(omega))
}

/// Positions of every station by the minimum-curvature method, `start` being the position of
/// `stations[0]`.
///
/// Each course is the circular arc tangent to both station tangents; its chord is
/// `ΔMD/2 · RF(β) · (t₁ + t₂)` (see [`ratio_factor`]), evaluated in a form that stays exact at
/// β → 0 and finite at β = π (module doc, "Exact reversal"). A zero course length is allowed
/// (the position repeats; the tangent may kink).
///
/// # Errors
/// - [`SurveyError::NonFiniteStart`] for a NaN or infinite start coordinate;
/// - [`SurveyError::NonFiniteStation`] for a NaN or infinite station field;
/// - [`SurveyError::InclinationOutOfRange`] for an inclination outside [0, π];
/// - [`SurveyError::DecreasingMd`] when a measured depth is below the previous one.
///
/// Stations are checked in order and the first problem is reported. An empty survey gives an
/// empty list (after checking `start`).
///
/// ```
/// use mudpen_core::survey::{minimum_curvature, Position, Station, SurveyError};
/// let s = |md_m| Station { md_m, inc_rad: 0.3, azi_rad: 2.0 };
/// let err = minimum_curvature(Position::default(), &[s(10.0), s(20.0), s(15.0)]).unwrap_err();
/// assert!(matches!(err, SurveyError::DecreasingMd { index: 2, .. }));
/// ```
pub fn minimum_curvature(
    start: Position,
    stations: &[Station],
) -> Result<Vec<Position>, SurveyError> {
    check_position(&start)
        .map_err(|(field, value)| SurveyError::NonFiniteStart { field, value })?;
    for (index, s) in stations.iter().enumerate() {
        check_station(index, s)?;
        if index > 0 {
            let prev_md_m = stations[index - 1].md_m;
            if s.md_m < prev_md_m {
                return Err(SurveyError::DecreasingMd {
                    index,
                    md_m: s.md_m,
                    prev_md_m,
                });
            }
        }
    }

    let mut out = Vec::with_capacity(stations.len());
    let Some(first) = stations.first() else {
        return Ok(out);
    };
    let mut p: Vector3<f64> = start.into();
    let mut t1 = station_tangent(first);
    let mut md_m = first.md_m;
    out.push(start);
    for s in &stations[1..] {
        let t2 = station_tangent(s);
        let (chord, _) = Arc::new(t1, t2).at(s.md_m - md_m, 1.0);
        p += chord;
        out.push(p.into());
        t1 = t2;
        md_m = s.md_m;
    }
    Ok(out)
}

/// The survey of a minimum-curvature path from its positions and its tangent at the first
/// one, `start_tangent = (inc_rad, azi_rad)`: the inverse of [`minimum_curvature`].
///
/// Each course is the circular arc that leaves `positions[k]` along the tangent `t_k` and
/// passes through `positions[k + 1]`. With `c` the unit chord, the arrival tangent is the
/// reflection of `t_k` about the chord, `t_{k+1} = 2 (t_k·c) c − t_k`, the dogleg is twice the
/// angle θ between `t_k` and `c`, and the course length is `|chord| · θ / sin θ` (series-safe).
///
/// The first station has MD 0 and the start tangent (azimuth wrapped to [0, 2π)): add your
/// own MD datum. A repeated position (zero chord) keeps the tangent and the MD, so a kink
/// at zero course length, which no position can show, is not recovered.
///
/// # Errors
/// - [`SurveyError::NonFiniteStation`] (index 0) or [`SurveyError::InclinationOutOfRange`]
///   (index 0) for a bad start tangent;
/// - [`SurveyError::NonFinitePosition`] for a NaN or infinite coordinate;
/// - [`SurveyError::ChordBehindTangent`] when a chord makes 90° or more with the incoming
///   tangent, which no minimum-curvature course (dogleg < 180°) can do.
///
/// ```
/// use mudpen_core::survey::{stations_from_positions, Position};
/// use std::f64::consts::FRAC_PI_2;
/// // A horizontal hole heading north, straight for 50 m.
/// let p = [Position::default(), Position { north_m: 50.0, ..Position::default() }];
/// let s = stations_from_positions(&p, (FRAC_PI_2, 0.0)).unwrap();
/// assert!((s[1].md_m - 50.0).abs() < 1e-12 && (s[1].inc_rad - FRAC_PI_2).abs() < 1e-12);
/// ```
pub fn stations_from_positions(
    positions: &[Position],
    start_tangent: (f64, f64),
) -> Result<Vec<Station>, SurveyError> {
    let (inc0, azi0) = start_tangent;
    let first = Station {
        md_m: 0.0,
        inc_rad: inc0,
        azi_rad: azi0,
    };
    check_station(0, &first)?;
    for (index, p) in positions.iter().enumerate() {
        check_position(p).map_err(|(field, value)| SurveyError::NonFinitePosition {
            index,
            field,
            value,
        })?;
    }

    let mut out = Vec::with_capacity(positions.len());
    if positions.is_empty() {
        return Ok(out);
    }
    out.push(Station {
        azi_rad: wrap_2pi(azi0),
        ..first
    });
    let mut t = tangent(inc0, azi0);
    let mut md_m = 0.0;
    for (k, pair) in positions.windows(2).enumerate() {
        let index = k + 1;
        let v = Vector3::from(pair[1]) - Vector3::from(pair[0]);
        let chord_m = v.norm();
        if chord_m > 0.0 {
            let c = v / chord_m;
            let theta = half_angle(&t, &c);
            if theta.is_nan() || theta >= FRAC_PI_2 {
                return Err(SurveyError::ChordBehindTangent {
                    index,
                    angle_rad: theta,
                });
            }
            md_m += chord_m / sinc(theta);
            let reflected = c * (2.0 * t.dot(&c)) - t;
            // Reflection keeps |t| = 1 in exact arithmetic; renormalise against drift.
            t = reflected / reflected.norm();
        }
        let (inc_rad, azi_rad) = inc_azi(&t);
        out.push(Station {
            md_m,
            inc_rad,
            azi_rad,
        });
    }
    Ok(out)
}

/// Position and station at measured depth `md` on the minimum-curvature arc from station
/// `a` (at position `a.1`) to station `b`; for dense clearance checks.
///
/// `md` is clamped to `[a.md_m, b.md_m]` (a NaN `md` reads as `a.md_m`). At the ends the
/// given stations are returned exactly, and the position at `b.md_m` is bit-for-bit the one
/// [`minimum_curvature`] gives. For a zero (or negative) course length the arc is a point:
/// the position is `a`'s and the station is `b`. The returned inclination and azimuth follow
/// [`inc_azi`]'s conventions.
///
/// Splitting a course at an interpolated station does not move the rest of the path: the
/// two sub-arcs are the minimum-curvature courses between their ends.
///
/// ```
/// use mudpen_core::survey::{interpolate, Position, Station};
/// use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
/// let r = 100.0;
/// let a = Station { md_m: 0.0, inc_rad: 0.0, azi_rad: 0.0 };
/// let b = Station { md_m: FRAC_PI_2 * r, inc_rad: FRAC_PI_2, azi_rad: 0.0 };
/// let (p, s) = interpolate((&a, &Position::default()), &b, FRAC_PI_4 * r);
/// assert!((s.inc_rad - FRAC_PI_4).abs() < 1e-12);
/// assert!((p.tvd_m - r * FRAC_PI_4.sin()).abs() < 1e-9);
/// ```
pub fn interpolate(a: (&Station, &Position), b: &Station, md: f64) -> (Position, Station) {
    let (sa, pa) = a;
    let course_m = b.md_m - sa.md_m;
    if course_m.is_nan() || course_m <= 0.0 {
        return (*pa, *b);
    }
    let f = (md - sa.md_m) / course_m;
    if f.is_nan() || f <= 0.0 {
        return (*pa, *sa);
    }
    let f = f.min(1.0);
    let (chord, t) = Arc::new(station_tangent(sa), station_tangent(b)).at(course_m, f);
    let p = Position::from(Vector3::from(*pa) + chord);
    if f == 1.0 {
        return (p, *b);
    }
    let (inc_rad, azi_rad) = inc_azi(&t);
    let station = Station {
        md_m: sa.md_m + f * course_m,
        inc_rad,
        azi_rad,
    };
    (p, station)
}

/// One minimum-curvature course, reduced to what the formulas need.
struct Arc {
    /// Start tangent (unit).
    t1: Vector3<f64>,
    /// Dogleg, rad, in [0, π].
    beta: f64,
    /// Unit vector perpendicular to `t1`, in the arc's plane, towards the end tangent; the
    /// zero vector for a straight course. For a reversal, the high side of `t1`.
    bend: Vector3<f64>,
    /// False when the plane is set by convention or round-off (tiny dogleg, reversal).
    plane_defined: bool,
}

impl Arc {
    fn new(t1: Vector3<f64>, t2: Vector3<f64>) -> Self {
        let d = t2 - t1;
        let beta = 2.0 * d.norm().atan2((t2 + t1).norm());
        // The part of t2 − t1 across t1: |w| = sin β, accurate to round-off for small β.
        let w = d - t1 * t1.dot(&d);
        let w_norm = w.norm();
        let (bend, plane_defined) = if beta > FRAC_PI_2 && w_norm < REVERSAL_SIN {
            (high_side_frame(&t1).0, false)
        } else if w_norm > 0.0 {
            (w / w_norm, beta >= MIN_PLANE_DOGLEG_RAD)
        } else {
            (Vector3::zeros(), false)
        };
        Arc {
            t1,
            beta,
            bend,
            plane_defined,
        }
    }

    /// Chord from the start and tangent after the fraction `f` ∈ [0, 1] of a course of
    /// length `course_m`.
    ///
    /// With φ = fβ and the arc `r(φ) = R sin φ · t1 + R (1 − cos φ) · bend`, R = ΔMD/β:
    /// chord = f·ΔMD · (sinc φ · t1 + φ/2 · sinc²(φ/2) · bend). At f = 1 this equals the
    /// textbook `ΔMD/2 · RF(β) · (t1 + t2)`, without its 0/0 at β = 0 or ∞·0 at β = π.
    fn at(&self, course_m: f64, f: f64) -> (Vector3<f64>, Vector3<f64>) {
        let phi = f * self.beta;
        let half = 0.5 * phi;
        let s_half = sinc(half);
        let chord = (self.t1 * sinc(phi) + self.bend * (half * s_half * s_half)) * (f * course_m);
        let (s, c) = phi.sin_cos();
        let t = self.t1 * c + self.bend * s;
        (chord, t)
    }
}

/// `sin x / x`, with its series for tiny x (sinc 0 = 1).
fn sinc(x: f64) -> f64 {
    if x.abs() < SERIES_BELOW {
        let x2 = x * x;
        1.0 - x2 / 6.0 + x2 * x2 / 120.0
    } else {
        x.sin() / x
    }
}

/// Angle between two unit vectors by the half-angle form, accurate at both ends of [0, π].
fn half_angle(u: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
    2.0 * (v - u).norm().atan2((v + u).norm())
}

/// High-side and right-hand unit vectors at tangent `t` (need not be unit): the frame of
/// [`toolface_rad`]. A vertical `t` takes azimuth 0, so high side is north for a hole
/// pointing down (south for one pointing up) and right is east.
fn high_side_frame(t: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (inc, azi) = inc_azi(t);
    let (si, ci) = inc.sin_cos();
    let (sa, ca) = azi.sin_cos();
    (
        Vector3::new(ci * ca, ci * sa, -si),
        Vector3::new(-sa, ca, 0.0),
    )
}

fn station_tangent(s: &Station) -> Vector3<f64> {
    tangent(s.inc_rad, s.azi_rad)
}

/// `x` wrapped to [0, 2π). `rem_euclid` alone can return 2π itself for tiny negative x.
fn wrap_2pi(x: f64) -> f64 {
    let w = x.rem_euclid(TAU);
    if w >= TAU {
        0.0
    } else {
        w
    }
}

fn check_position(p: &Position) -> Result<(), (&'static str, f64)> {
    for (field, value) in [
        ("north_m", p.north_m),
        ("east_m", p.east_m),
        ("tvd_m", p.tvd_m),
    ] {
        if !value.is_finite() {
            return Err((field, value));
        }
    }
    Ok(())
}

fn check_station(index: usize, s: &Station) -> Result<(), SurveyError> {
    for (field, value) in [
        ("md_m", s.md_m),
        ("inc_rad", s.inc_rad),
        ("azi_rad", s.azi_rad),
    ] {
        if !value.is_finite() {
            return Err(SurveyError::NonFiniteStation {
                index,
                field,
                value,
            });
        }
    }
    if !(0.0..=PI).contains(&s.inc_rad) {
        return Err(SurveyError::InclinationOutOfRange {
            index,
            inc_rad: s.inc_rad,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_4};

    fn st(md_m: f64, inc_deg: f64, azi_deg: f64) -> Station {
        Station {
            md_m,
            inc_rad: inc_deg.to_radians(),
            azi_rad: azi_deg.to_radians(),
        }
    }

    fn origin() -> Position {
        Position::default()
    }

    fn last(stations: &[Station]) -> Position {
        *minimum_curvature(origin(), stations)
            .unwrap()
            .last()
            .unwrap()
    }

    fn dist(a: &Position, b: &Position) -> f64 {
        (Vector3::from(*a) - Vector3::from(*b)).norm()
    }

    /// Smallest absolute difference of two angles on the circle.
    fn angle_diff(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(TAU);
        d.min(TAU - d)
    }

    // ---- tangent and inc_azi ----

    #[test]
    fn tangent_axes_and_quadrants() {
        let close = |t: Vector3<f64>, n: f64, e: f64, v: f64| {
            assert!((t - Vector3::new(n, e, v)).norm() < 1e-15, "{t:?}");
        };
        close(tangent(0.0, 1.234), 0.0, 0.0, 1.0);
        close(tangent(PI, 0.0), 0.0, 0.0, -1.0);
        close(tangent(FRAC_PI_2, 0.0), 1.0, 0.0, 0.0);
        close(tangent(FRAC_PI_2, FRAC_PI_2), 0.0, 1.0, 0.0);
        close(tangent(FRAC_PI_2, PI), -1.0, 0.0, 0.0);
        close(tangent(FRAC_PI_2, 1.5 * PI), 0.0, -1.0, 0.0);
        for (n, e, azi_deg) in [
            (1.0, 1.0, 45.0),
            (-1.0, 1.0, 135.0),
            (-1.0, -1.0, 225.0),
            (1.0, -1.0, 315.0),
        ] {
            let (inc, azi) = inc_azi(&Vector3::new(n, e, 0.0));
            assert_relative_eq!(inc, FRAC_PI_2, epsilon = 1e-15);
            assert_relative_eq!(azi.to_degrees(), azi_deg, epsilon = 1e-12);
        }
    }

    #[test]
    fn inc_azi_vertical_conventions() {
        assert_eq!(inc_azi(&Vector3::new(0.0, 0.0, 1.0)), (0.0, 0.0));
        // Negative zeros: atan2(-0, -0) would say -π.
        assert_eq!(inc_azi(&Vector3::new(-0.0, -0.0, 1.0)), (0.0, 0.0));
        assert_eq!(inc_azi(&Vector3::new(0.0, 0.0, -1.0)), (PI, 0.0));
        assert_eq!(inc_azi(&Vector3::zeros()), (0.0, 0.0));
        // Scale-free.
        let (i, a) = inc_azi(&Vector3::new(0.0, 5.0, 5.0));
        assert_relative_eq!(i, FRAC_PI_4, epsilon = 1e-15);
        assert_relative_eq!(a, FRAC_PI_2, epsilon = 1e-15);
    }

    #[test]
    fn azimuth_just_west_of_north_stays_below_two_pi() {
        let (_, azi) = inc_azi(&Vector3::new(1.0, -1e-300, 0.0));
        assert!((0.0..TAU).contains(&azi), "{azi}");
        assert_eq!(wrap_2pi(-1e-17), 0.0);
        assert_eq!(wrap_2pi(TAU), 0.0);
    }

    // ---- ratio factor and dogleg ----

    #[test]
    fn ratio_factor_series_joins_the_closed_form() {
        let b = SERIES_BELOW;
        let closed = 2.0 / b * (0.5 * b).tan();
        assert_relative_eq!(
            ratio_factor(b * (1.0 - 1e-12)),
            closed,
            max_relative = 1e-15
        );
        assert_relative_eq!(ratio_factor(b), closed, max_relative = 1e-15);
        assert_eq!(ratio_factor(0.0), 1.0);
        assert_relative_eq!(ratio_factor(FRAC_PI_2), 4.0 / PI, max_relative = 1e-15);
        assert_eq!(ratio_factor(PI), f64::INFINITY);
        assert_eq!(ratio_factor(-0.3), ratio_factor(0.3));
    }

    #[test]
    fn tiny_doglegs_keep_full_relative_accuracy() {
        let a = Station {
            md_m: 0.0,
            inc_rad: 0.5,
            azi_rad: 1.0,
        };
        // Pure inclination change.
        let b = Station {
            inc_rad: 0.5 + 1e-9,
            ..a
        };
        assert_relative_eq!(dogleg_rad(&a, &b), 1e-9, max_relative = 1e-6);
        // Pure azimuth change: β = sin I · ΔA to first order.
        let c = Station {
            azi_rad: 1.0 + 1e-9,
            ..a
        };
        assert_relative_eq!(dogleg_rad(&a, &c), 0.5f64.sin() * 1e-9, max_relative = 1e-6);
        // The acos form fails here, which is why it is not used.
        let acos_form = station_tangent(&a)
            .dot(&station_tangent(&b))
            .clamp(-1.0, 1.0)
            .acos();
        assert!((acos_form - 1e-9).abs() > 1e-10, "acos gave {acos_form}");
        assert_eq!(dogleg_rad(&a, &a), 0.0);
    }

    #[test]
    fn dogleg_of_a_reversal_is_pi() {
        let down = st(0.0, 0.0, 0.0);
        let up = st(10.0, 180.0, 0.0);
        assert_relative_eq!(dogleg_rad(&down, &up), PI, epsilon = 1e-15);
    }

    // ---- minimum curvature, hand-computed cases ----

    #[test]
    fn quarter_circle_build_from_vertical_to_horizontal() {
        let r = 250.0;
        for (azi_deg, n, e) in [
            (0.0, 1.0, 0.0),
            (90.0, 0.0, 1.0),
            (225.0, -FRAC_1_SQRT_2, -FRAC_1_SQRT_2),
        ] {
            let p = last(&[st(0.0, 0.0, azi_deg), st(FRAC_PI_2 * r, 90.0, azi_deg)]);
            assert_relative_eq!(p.north_m, n * r, epsilon = 1e-9);
            assert_relative_eq!(p.east_m, e * r, epsilon = 1e-9);
            assert_relative_eq!(p.tvd_m, r, epsilon = 1e-9);
        }
    }

    #[test]
    fn straight_hole_at_30_inc_45_azi() {
        let l = 120.0;
        let p = minimum_curvature(
            Position {
                north_m: 1.0,
                east_m: 2.0,
                tvd_m: 3.0,
            },
            &[st(500.0, 30.0, 45.0), st(500.0 + l, 30.0, 45.0)],
        )
        .unwrap();
        let h = l * 0.5 * FRAC_1_SQRT_2; // L sin 30° cos 45°
        assert_relative_eq!(p[1].north_m, 1.0 + h, epsilon = 1e-12);
        assert_relative_eq!(p[1].east_m, 2.0 + h, epsilon = 1e-12);
        assert_relative_eq!(p[1].tvd_m, 3.0 + l * 3f64.sqrt() / 2.0, epsilon = 1e-12);
    }

    #[test]
    fn horizontal_turn_from_north_to_east() {
        let r = 80.0;
        let p = last(&[st(0.0, 90.0, 0.0), st(FRAC_PI_2 * r, 90.0, 90.0)]);
        assert_relative_eq!(p.north_m, r, epsilon = 1e-9);
        assert_relative_eq!(p.east_m, r, epsilon = 1e-9);
        assert_relative_eq!(p.tvd_m, 0.0, epsilon = 1e-9);
        // Half-way round: azimuth 45°, on the circle centred at (0, R).
        let (q, s) = interpolate(
            (&st(0.0, 90.0, 0.0), &origin()),
            &st(FRAC_PI_2 * r, 90.0, 90.0),
            FRAC_PI_4 * r,
        );
        assert_relative_eq!(s.azi_rad, FRAC_PI_4, epsilon = 1e-12);
        assert_relative_eq!(s.inc_rad, FRAC_PI_2, epsilon = 1e-12);
        assert_relative_eq!(q.north_m, r * FRAC_1_SQRT_2, epsilon = 1e-9);
        assert_relative_eq!(q.east_m, r * (1.0 - FRAC_1_SQRT_2), epsilon = 1e-9);
    }

    /// The textbook example: (MD 3500 ft, I 15°, A 20°) → (MD 3600 ft, I 19°, A 25°).
    /// Minimum curvature is scale-free, so feet in, feet out.
    #[test]
    fn textbook_example_against_the_closed_form() {
        let (i1, a1, i2, a2) = (
            15f64.to_radians(),
            20f64.to_radians(),
            19f64.to_radians(),
            25f64.to_radians(),
        );
        let dmd = 100.0;
        // Independent closed form: cos β = cos(I2 − I1) − sin I1 sin I2 (1 − cos(A2 − A1)).
        let beta = ((i2 - i1).cos() - i1.sin() * i2.sin() * (1.0 - (a2 - a1).cos())).acos();
        let rf = 2.0 / beta * (beta / 2.0).tan();
        let dn = dmd / 2.0 * (i1.sin() * a1.cos() + i2.sin() * a2.cos()) * rf;
        let de = dmd / 2.0 * (i1.sin() * a1.sin() + i2.sin() * a2.sin()) * rf;
        let dv = dmd / 2.0 * (i1.cos() + i2.cos()) * rf;

        let a = st(3500.0, 15.0, 20.0);
        let b = st(3600.0, 19.0, 25.0);
        let p = last(&[a, b]);
        assert_relative_eq!(p.north_m, dn, max_relative = 1e-12);
        assert_relative_eq!(p.east_m, de, max_relative = 1e-12);
        assert_relative_eq!(p.tvd_m, dv, max_relative = 1e-12);
        // The published figures, by hand: ΔN 26.93 ft, ΔE 11.31 ft, ΔTVD 95.62 ft,
        // dogleg 4.255° (4.255°/100 ft), RF 1.00046.
        assert_relative_eq!(p.north_m, 26.926, epsilon = 1e-3);
        assert_relative_eq!(p.east_m, 11.311, epsilon = 1e-3);
        assert_relative_eq!(p.tvd_m, 95.616, epsilon = 1e-3);
        assert_relative_eq!(dogleg_rad(&a, &b).to_degrees(), 4.2552, epsilon = 1e-4);
        assert_relative_eq!(ratio_factor(beta), 1.000_46, epsilon = 1e-5);
        // °/100 ft = (°/30 length units) · 30/100.
        assert_relative_eq!(
            dls_deg_per_30m(&a, &b) * 100.0 / 30.0,
            4.2552,
            epsilon = 1e-4
        );
    }

    #[test]
    fn reversal_bends_towards_the_high_side() {
        // Vertical down to vertical up over a semicircle of radius R: the convention bends
        // north (high side of a vertical hole), giving chord 2R due north.
        let r = 10.0;
        let p = last(&[st(0.0, 0.0, 123.0), st(PI * r, 180.0, 0.0)]);
        assert_relative_eq!(p.north_m, 2.0 * r, epsilon = 1e-9);
        assert_relative_eq!(p.east_m, 0.0, epsilon = 1e-9);
        assert_relative_eq!(p.tvd_m, 0.0, epsilon = 1e-9);
        assert_eq!(toolface_rad(&st(0.0, 0.0, 0.0), &st(1.0, 180.0, 0.0)), None);
    }

    #[test]
    fn zero_course_length_repeats_the_position() {
        let p = minimum_curvature(
            origin(),
            &[
                st(0.0, 10.0, 10.0),
                st(0.0, 50.0, 300.0),
                st(10.0, 50.0, 300.0),
            ],
        )
        .unwrap();
        assert_eq!(p[1], p[0]);
        let t = tangent(50f64.to_radians(), 300f64.to_radians()) * 10.0;
        assert!(dist(&p[2], &Position::from(t)) < 1e-12);
    }

    // ---- dogleg severity ----

    #[test]
    fn dls_of_a_known_arc() {
        // 3°/30 m is a radius of 30 m / 3° = 572.96 m; any part of that arc reads 3°/30 m.
        let r = 30.0 / 3f64.to_radians();
        let a = st(200.0, 10.0, 70.0);
        let b = Station {
            md_m: 200.0 + r * 20f64.to_radians(),
            ..st(0.0, 30.0, 70.0)
        };
        assert_relative_eq!(dls_deg_per_30m(&a, &b), 3.0, max_relative = 1e-12);
        assert_relative_eq!(dls_deg_per_30m(&b, &a), 3.0, max_relative = 1e-12);
        assert_eq!(dls_deg_per_30m(&a, &Station { md_m: 200.0, ..b }), 0.0);
    }

    // ---- toolface ----

    #[test]
    fn toolface_of_build_drop_and_turns_on_a_horizontal_hole() {
        let a = st(1000.0, 90.0, 0.0);
        let tf = |inc_deg, azi_deg| toolface_rad(&a, &st(1030.0, inc_deg, azi_deg)).unwrap();
        assert!(angle_diff(tf(93.0, 0.0), 0.0) < 1e-12); // build (nose up)
        assert!(angle_diff(tf(87.0, 0.0), PI) < 1e-12); // drop
        assert!(angle_diff(tf(90.0, 3.0), FRAC_PI_2) < 1e-12); // right turn
        assert!(angle_diff(tf(90.0, 357.0), 1.5 * PI) < 1e-12); // left turn
                                                                // A build-and-right mix lands in the first quadrant.
        let mixed = tf(92.0, 2.0);
        assert!(mixed > 0.0 && mixed < FRAC_PI_2, "{mixed}");
        // Straight ahead: no toolface.
        assert_eq!(toolface_rad(&a, &st(1030.0, 90.0, 0.0)), None);
    }

    #[test]
    fn toolface_in_other_directions_and_below_horizontal() {
        // A 40° hole heading south-west: build, drop and turns keep their meaning.
        let a = st(0.0, 40.0, 225.0);
        let tf = |inc_deg, azi_deg| toolface_rad(&a, &st(30.0, inc_deg, azi_deg)).unwrap();
        // A pure build may read as 2π − ε: compare on the circle.
        assert!(angle_diff(tf(43.0, 225.0), 0.0) < 1e-12);
        assert!(angle_diff(tf(37.0, 225.0), PI) < 1e-12);
        // Pure azimuth changes also drop slightly (the great circle), so only the sign of the
        // turn is exact: right turns lie in (0, π), left turns in (π, 2π).
        let right = tf(40.0, 228.0);
        let left = tf(40.0, 222.0);
        assert!(right > FRAC_PI_2 && right < PI, "{right}");
        assert!(left > PI && left < 1.5 * PI, "{left}");
    }

    #[test]
    fn toolface_of_a_vertical_hole_is_the_kickoff_azimuth() {
        for azi_a in [0.0, 77.0, 300.0] {
            for azi_b in [0.0, 30.0, 135.0, 200.0, 359.0] {
                let w = toolface_rad(&st(0.0, 0.0, azi_a), &st(30.0, 5.0, azi_b)).unwrap();
                assert!(
                    angle_diff(w, f64::to_radians(azi_b)) < 1e-12,
                    "{azi_a} {azi_b}: {w}"
                );
            }
        }
    }

    // ---- interpolation ----

    #[test]
    fn interpolate_clamps_and_returns_the_ends_exactly() {
        let a = st(100.0, 20.0, 350.0);
        let b = st(160.0, 35.0, 20.0);
        let pa = Position {
            north_m: 5.0,
            east_m: -3.0,
            tvd_m: 90.0,
        };
        assert_eq!(interpolate((&a, &pa), &b, 50.0), (pa, a));
        assert_eq!(interpolate((&a, &pa), &b, f64::NAN), (pa, a));
        let pb = minimum_curvature(pa, &[a, b]).unwrap()[1];
        assert_eq!(interpolate((&a, &pa), &b, 160.0), (pb, b));
        assert_eq!(interpolate((&a, &pa), &b, 1e9), (pb, b));
        // A collapsed course: the point, with b's station.
        let b0 = Station { md_m: 100.0, ..b };
        assert_eq!(interpolate((&a, &pa), &b0, 100.0), (pa, b0));
    }

    // ---- inverse ----

    #[test]
    fn inverse_of_the_quarter_circle() {
        let r = 300.0;
        let p = [
            origin(),
            Position {
                north_m: 0.0,
                east_m: r,
                tvd_m: r,
            },
        ];
        let s = stations_from_positions(&p, (0.0, 0.0)).unwrap();
        assert_relative_eq!(s[1].md_m, FRAC_PI_2 * r, epsilon = 1e-9);
        assert_relative_eq!(s[1].inc_rad, FRAC_PI_2, epsilon = 1e-12);
        assert_relative_eq!(s[1].azi_rad, FRAC_PI_2, epsilon = 1e-12);
    }

    #[test]
    fn inverse_keeps_the_tangent_over_a_repeated_position() {
        let p = [
            origin(),
            origin(),
            Position {
                tvd_m: 7.0,
                ..origin()
            },
        ];
        let s = stations_from_positions(&p, (0.0, 4.0)).unwrap();
        assert_eq!(s[0].azi_rad, 4.0);
        assert_eq!(s[1].md_m, 0.0);
        assert_eq!((s[1].inc_rad, s[1].azi_rad), (0.0, 0.0));
        assert_relative_eq!(s[2].md_m, 7.0, epsilon = 1e-12);
        assert_eq!(stations_from_positions(&[], (0.0, 0.0)).unwrap(), vec![]);
        assert_eq!(minimum_curvature(origin(), &[]).unwrap(), vec![]);
    }

    /// Straight and near-straight holes: the ratio factor's 0/0 and the chord reflection at
    /// θ → 0 must both be exact.
    #[test]
    fn round_trip_on_straight_and_near_straight_segments() {
        for d in [0.0, 1e-15, 1e-12, 1e-10, 1e-7, 1e-4] {
            let stations = [
                Station {
                    md_m: 12.0,
                    inc_rad: 1.1,
                    azi_rad: 5.9,
                },
                Station {
                    md_m: 112.0,
                    inc_rad: 1.1 + d,
                    azi_rad: 5.9,
                },
                Station {
                    md_m: 312.0,
                    inc_rad: 1.1 + d,
                    azi_rad: 5.9 - d,
                },
                Station {
                    md_m: 313.0,
                    inc_rad: 1.1 + d,
                    azi_rad: 5.9 - d,
                },
            ];
            check_round_trip(&stations, 1e-9);
        }
    }

    // ---- errors ----

    #[test]
    fn errors_name_the_station() {
        let ok = st(0.0, 10.0, 10.0);
        let mc = |s: &[Station]| minimum_curvature(origin(), s).unwrap_err();
        assert!(matches!(
            mc(&[ok, ok, Station { md_m: f64::NAN, ..ok }]),
            SurveyError::NonFiniteStation { index: 2, field: "md_m", value } if value.is_nan()
        ));
        assert!(matches!(
            mc(&[
                ok,
                Station {
                    inc_rad: f64::INFINITY,
                    ..ok
                }
            ]),
            SurveyError::NonFiniteStation {
                index: 1,
                field: "inc_rad",
                ..
            }
        ));
        assert!(matches!(
            mc(&[Station {
                azi_rad: f64::NEG_INFINITY,
                ..ok
            }]),
            SurveyError::NonFiniteStation {
                index: 0,
                field: "azi_rad",
                ..
            }
        ));
        assert_eq!(
            mc(&[
                ok,
                Station {
                    inc_rad: -0.1,
                    ..ok
                }
            ]),
            SurveyError::InclinationOutOfRange {
                index: 1,
                inc_rad: -0.1
            }
        );
        assert_eq!(
            mc(&[
                st(10.0, 0.0, 0.0),
                st(20.0, 0.0, 0.0),
                st(30.0, 0.0, 0.0),
                st(29.0, 0.0, 0.0)
            ]),
            SurveyError::DecreasingMd {
                index: 3,
                md_m: 29.0,
                prev_md_m: 30.0
            }
        );
        assert!(matches!(
            minimum_curvature(
                Position {
                    east_m: f64::NAN,
                    ..origin()
                },
                &[ok]
            )
            .unwrap_err(),
            SurveyError::NonFiniteStart {
                field: "east_m",
                ..
            }
        ));
        let msg = mc(&[st(10.0, 0.0, 0.0), st(9.0, 0.0, 0.0)]).to_string();
        assert_eq!(
            msg,
            "station 1: measured depth 9 m is less than the previous station's 10 m"
        );
    }

    #[test]
    fn inverse_errors_name_the_position() {
        let p = |n, e, v| Position {
            north_m: n,
            east_m: e,
            tvd_m: v,
        };
        assert!(matches!(
            stations_from_positions(&[p(0.0, 0.0, 0.0), p(0.0, f64::NAN, 1.0)], (0.0, 0.0)),
            Err(SurveyError::NonFinitePosition {
                index: 1,
                field: "east_m",
                ..
            })
        ));
        assert!(matches!(
            stations_from_positions(&[p(0.0, 0.0, 0.0)], (f64::NAN, 0.0)),
            Err(SurveyError::NonFiniteStation {
                index: 0,
                field: "inc_rad",
                ..
            })
        ));
        assert_eq!(
            stations_from_positions(&[p(0.0, 0.0, 0.0)], (4.0, 0.0)),
            Err(SurveyError::InclinationOutOfRange {
                index: 0,
                inc_rad: 4.0
            })
        );
        // Going down, then a point straight back up: behind the tangent.
        let err = stations_from_positions(
            &[p(0.0, 0.0, 0.0), p(0.0, 0.0, 10.0), p(1.0, 0.0, 5.0)],
            (0.0, 0.0),
        )
        .unwrap_err();
        match err {
            SurveyError::ChordBehindTangent { index, angle_rad } => {
                assert_eq!(index, 2);
                assert!(angle_rad > FRAC_PI_2);
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    // ---- round trip and properties ----

    /// stations → positions → stations → positions, compared at `tol` (m, and rad for the
    /// tangents).
    fn check_round_trip(stations: &[Station], tol: f64) {
        let start = Position {
            north_m: -40.0,
            east_m: 25.0,
            tvd_m: 3.0,
        };
        let p = minimum_curvature(start, stations).unwrap();
        let s0 = stations[0];
        let back = stations_from_positions(&p, (s0.inc_rad, s0.azi_rad)).unwrap();
        assert_eq!(back.len(), stations.len());
        for (k, (orig, rec)) in stations.iter().zip(&back).enumerate() {
            let md_err = (rec.md_m - (orig.md_m - s0.md_m)).abs();
            let t_err = (station_tangent(orig) - station_tangent(rec)).norm();
            assert!(md_err < tol, "station {k}: MD off by {md_err:e}");
            assert!(t_err < tol, "station {k}: tangent off by {t_err:e}");
            assert!((0.0..TAU).contains(&rec.azi_rad) && (0.0..=PI).contains(&rec.inc_rad));
        }
        let p2 = minimum_curvature(start, &back).unwrap();
        for (k, (a, b)) in p.iter().zip(&p2).enumerate() {
            let e = dist(a, b);
            assert!(e < tol, "position {k}: off by {e:e} m");
        }
    }

    /// A steered path: a random walk in inclination (near-vertical to 138°) and azimuth (all
    /// quadrants, wrapping through north), courses 0.5-300 m.
    fn steered_path() -> impl Strategy<Value = Vec<Station>> {
        (
            0.0..TAU,
            1e-3..2.4f64,
            -1e3..1e3f64,
            prop::collection::vec((0.5..300.0f64, -0.6..0.6f64, -1.5..1.5f64), 1..12),
        )
            .prop_map(|(azi0, inc0, md0, steps)| {
                let mut s = Station {
                    md_m: md0,
                    inc_rad: inc0,
                    azi_rad: azi0,
                };
                let mut out = vec![s];
                for (course, d_inc, d_azi) in steps {
                    let mut inc = s.inc_rad + d_inc;
                    if !(1e-3..=2.4).contains(&inc) {
                        inc = s.inc_rad - d_inc; // reflect off the bounds
                    }
                    s = Station {
                        md_m: s.md_m + course,
                        inc_rad: inc,
                        azi_rad: (s.azi_rad + d_azi).rem_euclid(TAU),
                    };
                    out.push(s);
                }
                out
            })
    }

    /// Independent stations, vertical ones included, doglegs up to 3 rad.
    fn wild_path() -> impl Strategy<Value = Vec<Station>> {
        prop::collection::vec(
            (0.5..300.0f64, prop_oneof![Just(0.0), 0.0..2.6f64], 0.0..TAU),
            2..8,
        )
        .prop_map(|v| {
            let mut md = 0.0;
            v.into_iter()
                .map(|(course, inc_rad, azi_rad)| {
                    md += course;
                    Station {
                        md_m: md,
                        inc_rad,
                        azi_rad,
                    }
                })
                .collect::<Vec<_>>()
        })
        .prop_filter("doglegs below 3 rad", |s| {
            s.windows(2).all(|w| dogleg_rad(&w[0], &w[1]) < 3.0)
        })
    }

    /// Straight or nearly straight paths: doglegs from 0 to ~1e-8 rad.
    fn near_straight_path() -> impl Strategy<Value = Vec<Station>> {
        let tiny = prop_oneof![Just(0.0), -1e-8..1e-8f64];
        (
            0.0..TAU,
            1e-3..2.4f64,
            prop::collection::vec((0.5..300.0f64, tiny.clone(), tiny), 1..10),
        )
            .prop_map(|(azi0, inc0, steps)| {
                let mut s = Station {
                    md_m: 0.0,
                    inc_rad: inc0,
                    azi_rad: azi0,
                };
                let mut out = vec![s];
                for (course, di, da) in steps {
                    s = Station {
                        md_m: s.md_m + course,
                        inc_rad: s.inc_rad + di,
                        azi_rad: s.azi_rad + da,
                    };
                    out.push(s);
                }
                out
            })
    }

    fn any_station() -> impl Strategy<Value = Station> {
        (any::<f64>(), any::<f64>(), any::<f64>()).prop_map(|(md_m, inc_rad, azi_rad)| Station {
            md_m,
            inc_rad,
            azi_rad,
        })
    }

    proptest! {
        #[test]
        fn round_trip_on_steered_paths(stations in steered_path()) {
            check_round_trip(&stations, 1e-9);
        }

        #[test]
        fn round_trip_on_wild_paths(stations in wild_path()) {
            check_round_trip(&stations, 1e-9);
        }

        #[test]
        fn round_trip_on_near_straight_paths(stations in near_straight_path()) {
            check_round_trip(&stations, 1e-9);
        }

        #[test]
        fn tangent_and_inc_azi_invert(inc in 1e-6..PI - 1e-6, azi in 0.0..TAU) {
            let t = tangent(inc, azi);
            prop_assert!((t.norm() - 1.0).abs() < 1e-15);
            let (i, a) = inc_azi(&t);
            prop_assert!((i - inc).abs() < 1e-12);
            prop_assert!(angle_diff(a, azi) * inc.sin() < 1e-12);
            prop_assert!((0.0..TAU).contains(&a));
        }

        /// Steer from `a` by a known dogleg β at a known toolface ω (frame built here from
        /// trig, independently of the module's), and read both back.
        #[test]
        fn toolface_and_dogleg_read_back_the_steer(
            inc in 0.05..3.0f64,
            azi in 0.0..TAU,
            beta in 1e-6..2.5f64,
            omega in 0.0..TAU,
        ) {
            let (si, ci) = inc.sin_cos();
            let (sa, ca) = azi.sin_cos();
            let high = Vector3::new(ci * ca, ci * sa, -si);
            let right = Vector3::new(-sa, ca, 0.0);
            let dir = high * omega.cos() + right * omega.sin();
            let t2 = tangent(inc, azi) * beta.cos() + dir * beta.sin();
            let (i2, a2) = inc_azi(&t2);
            let a = Station { md_m: 0.0, inc_rad: inc, azi_rad: azi };
            let b = Station { md_m: 30.0, inc_rad: i2, azi_rad: a2 };
            prop_assert!((dogleg_rad(&a, &b) - beta).abs() < 1e-12);
            let w = toolface_rad(&a, &b).unwrap();
            prop_assert!(angle_diff(w, omega) < 1e-9, "omega {} got {}", omega, w);
            prop_assert!((0.0..TAU).contains(&w));
        }

        /// The vertical-hole convention, the same way: ω is the kick-off azimuth.
        #[test]
        fn vertical_toolface_is_the_kickoff_azimuth(
            azi_a in 0.0..TAU,
            beta in 1e-6..2.5f64,
            omega in 0.0..TAU,
        ) {
            let t2 = Vector3::new(omega.cos() * beta.sin(), omega.sin() * beta.sin(), beta.cos());
            let (i2, a2) = inc_azi(&t2);
            let a = Station { md_m: 0.0, inc_rad: 0.0, azi_rad: azi_a };
            let b = Station { md_m: 30.0, inc_rad: i2, azi_rad: a2 };
            let w = toolface_rad(&a, &b).unwrap();
            prop_assert!(angle_diff(w, omega) < 1e-9, "omega {} got {}", omega, w);
        }

        /// The chord kernel equals the textbook ΔMD/2 · RF · (t1 + t2) away from reversal.
        #[test]
        fn chord_matches_the_ratio_factor_form(path in wild_path()) {
            let p = minimum_curvature(origin(), &path).unwrap();
            for (k, w) in path.windows(2).enumerate() {
                let (t1, t2) = (station_tangent(&w[0]), station_tangent(&w[1]));
                let beta = dogleg_rad(&w[0], &w[1]);
                let textbook = (t1 + t2) * ((w[1].md_m - w[0].md_m) / 2.0 * ratio_factor(beta));
                let ours = Vector3::from(p[k + 1]) - Vector3::from(p[k]);
                // RF's tan(β/2) conditioning near π sets the tolerance, not the kernel.
                prop_assert!((ours - textbook).norm() < 1e-9 * (1.0 + ratio_factor(beta)));
            }
        }

        /// Splitting a course at an interpolated station changes nothing downstream, the
        /// split station lies on the arc (same toolface, dogleg in proportion), and
        /// interpolating at b's MD gives minimum curvature's position.
        #[test]
        fn interpolation_splits_the_arc(path in steered_path(), f in 0.0..1.0f64) {
            let (a, b) = (path[0], path[1]);
            let pa = Position { north_m: 3.0, east_m: -2.0, tvd_m: 1.0 };
            let md = a.md_m + f * (b.md_m - a.md_m);
            let (pm, sm) = interpolate((&a, &pa), &b, md);
            prop_assert!((sm.md_m - md).abs() < 1e-9);
            let whole = minimum_curvature(pa, &[a, b]).unwrap()[1];
            let split = minimum_curvature(pa, &[a, sm, b]).unwrap();
            prop_assert!(dist(&split[1], &pm) < 1e-9);
            prop_assert!(dist(&split[2], &whole) < 1e-9);
            let beta = dogleg_rad(&a, &b);
            prop_assert!((dogleg_rad(&a, &sm) - f * beta).abs() < 1e-9);
            prop_assert!((dogleg_rad(&sm, &b) - (1.0 - f) * beta).abs() < 1e-9);
            if beta > 1e-6 && f > 1e-3 {
                let (w_ab, w_am) = (toolface_rad(&a, &b).unwrap(), toolface_rad(&a, &sm).unwrap());
                prop_assert!(angle_diff(w_ab, w_am) < 1e-6);
            }
            prop_assert_eq!(interpolate((&a, &pa), &b, b.md_m).0, whole);
        }

        /// No panic on any input at all, finite or not.
        #[test]
        fn never_panics(
            a in any_station(),
            b in any_station(),
            c in any_station(),
            p in (any::<f64>(), any::<f64>(), any::<f64>()),
            q in (any::<f64>(), any::<f64>(), any::<f64>()),
            md in any::<f64>(),
        ) {
            let p = Position { north_m: p.0, east_m: p.1, tvd_m: p.2 };
            let q = Position { north_m: q.0, east_m: q.1, tvd_m: q.2 };
            let _ = minimum_curvature(p, &[a, b, c]);
            let _ = stations_from_positions(&[p, q, p], (a.inc_rad, a.azi_rad));
            let _ = stations_from_positions(&[p, q], (0.5, 1.0));
            let _ = (dogleg_rad(&a, &b), dls_deg_per_30m(&a, &b), toolface_rad(&a, &b));
            let _ = interpolate((&a, &p), &b, md);
            let _ = inc_azi(&Vector3::new(p.north_m, p.east_m, p.tvd_m));
            let _ = ratio_factor(md);
        }
    }
}
