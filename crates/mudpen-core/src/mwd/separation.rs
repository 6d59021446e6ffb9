//! Separation between bores, and clearance to fixed points, as distances and as separation
//! factors, from the position covariances of [`crate::mwd::uncertainty`].
//!
//! # Definitions
//! - A bore's **centreline** is the polyline of its [`StationCovariance`]s' positions
//!   (straight segments between consecutive stations; a single station is a point). Along a
//!   segment the point at fraction `s` has MD `md_i + s (md_{i+1} − md_i)` and covariance
//!   `(1 − s) C_i + s C_{i+1}` (linear in the fraction, as [`crate::mwd::uncertainty::covariance_at`]
//!   is in MD).
//! - The **closest approach** of two segments is the pair of points at least distance
//!   ([`crate::site::distance::closest_points_segments`]); of two bores, the least over all
//!   segment pairs. `n` is the unit vector from the point on bore A to the point on bore B.
//! - The **2σ radius** of a bore at a point along `n` is `r = 2 sqrt(nᵀ C n)`
//!   ([`SIGMA_SCALE`] = 2): the half-width of its ±2σ ellipsoid's extent along `n`.
//! - The **separation factor** there is `SF = d / (r_a + r_b)`, the centre-to-centre distance
//!   over the combined 2σ radii along it ([`separation_factor`]): SF > 1 means the ±2σ
//!   ellipsoids do not reach each other along the line of centres. A fixed point (a hull
//!   mesh vertex) has no covariance of its own: `SF = d / r_a`.
//! - SF = 0 where the centrelines meet (d = 0); SF = +∞ where d > 0 and both radii are 0
//!   (exact positions, as at the entries). Never NaN.
//! - The radii add as if the two bores' errors were independent. Global sources
//!   ([`crate::mwd::error_model::Mode::Global`]) correlate them, which makes the relative error
//!   smaller than this rule says; the rule is the conservative one
//!   ([`crate::mwd::uncertainty::cross_covariance_m2`] gives the correlation).
//!
//! [`separation`] reports two approaches: the **least distance** (with its SF) and the **least
//! SF** over the candidate approaches of every segment pair: the pair's closest approach and
//! each end station's closest approach to the other segment (parallel segments are equally
//! close all along, and their SF is least at an end). The two differ where the bores are
//! closest near their entries, where the radii are small. The least SF is the least over
//! these candidates, not over every pair of points (SF along a segment pair is not convex). [`separation_profile`] gives, for
//! every segment of bore A, its closest approach to bore B. Each is a brute-force pass over
//! the segment pairs, O(n_a · n_b) 3-vector operations: 40 000 pairs for two 200-station
//! bores.
//!
//! Hand-written: the definitions are the well-planning ones, over the crate's segment
//! distance ([`crate::site::distance`]) and nalgebra.

use nalgebra::Vector3;

use crate::mwd::uncertainty::StationCovariance;
use crate::site::distance::closest_points_segments;

/// The radii are this many standard deviations: 2σ, the usual well-planning choice.
pub const SIGMA_SCALE: f64 = 2.0;

/// The separation factor of a centre-to-centre distance `distance_m` and the two 2σ radii
/// along it: `d / (r_a + r_b)`; 0 when d = 0, +∞ when d > 0 and the radii are 0.
///
/// ```
/// use mudpen_core::mwd::separation::separation_factor;
/// assert_eq!(separation_factor(3.0, 1.0, 0.5), 2.0);
/// assert_eq!(separation_factor(0.0, 0.0, 0.0), 0.0);
/// assert_eq!(separation_factor(1.0, 0.0, 0.0), f64::INFINITY);
/// ```
pub fn separation_factor(distance_m: f64, radius_a_m: f64, radius_b_m: f64) -> f64 {
    let r = radius_a_m + radius_b_m;
    if distance_m <= 0.0 {
        0.0
    } else if r > 0.0 {
        distance_m / r
    } else {
        f64::INFINITY
    }
}

/// One point of a centreline: where it is on its bore.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnBore {
    /// The segment, from station `segment` to `segment + 1` (0 for a single station).
    pub segment: usize,
    /// MD of the point, m.
    pub md_m: f64,
    /// The point (north, east, TVD), m.
    pub point_m: Vector3<f64>,
    /// The 2σ radius along the line of centres, m.
    pub radius_m: f64,
}

/// A closest approach between two centrelines (or a centreline and a fixed point), with its
/// separation factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Approach {
    /// The centre-to-centre distance, m.
    pub distance_m: f64,
    /// `distance_m / (a.radius_m + b.radius_m)` ([`separation_factor`]).
    pub separation_factor: f64,
    /// The unit vector from `a.point_m` to `b.point_m` (zero where they meet).
    pub direction: Vector3<f64>,
    /// The point on bore A.
    pub a: OnBore,
    /// The point on bore B; for a fixed point, segment 0, MD 0 and radius 0.
    pub b: OnBore,
}

/// The separation of two bores: the least distance and the least separation factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Separation {
    /// The closest approach (least distance), with its SF.
    pub closest: Approach,
    /// The approach of least SF among every segment pair's closest approach.
    pub least_factor: Approach,
}

/// A centreline's segments as (index, start, end); a single station is one point segment.
fn segments(c: &[StationCovariance]) -> impl Iterator<Item = Segment<'_>> {
    let single = (c.len() == 1).then(|| (0, &c[0], &c[0]));
    single
        .into_iter()
        .chain(c.windows(2).enumerate().map(|(i, w)| (i, &w[0], &w[1])))
}

/// The point at fraction `s` of a segment, with its 2σ radius along `n`.
fn on_segment(
    i: usize,
    a: &StationCovariance,
    b: &StationCovariance,
    s: f64,
    point_m: Vector3<f64>,
    n: &Vector3<f64>,
) -> OnBore {
    let c = a.covariance_m2 * (1.0 - s) + b.covariance_m2 * s;
    OnBore {
        segment: i,
        md_m: a.station.md_m + s * (b.station.md_m - a.station.md_m),
        point_m,
        radius_m: SIGMA_SCALE * n.dot(&(c * n)).max(0.0).sqrt(),
    }
}

/// A segment of a centreline: (index, start station, end station).
type Segment<'a> = (usize, &'a StationCovariance, &'a StationCovariance);

/// The approach of the points at fractions `s` of segment `sa` and `t` of segment `sb`.
fn approach_at(sa: Segment, sb: Segment, (s, t): (f64, f64)) -> Approach {
    let (i, a0, a1) = sa;
    let (j, b0, b1) = sb;
    let pa = a0.position_m + (a1.position_m - a0.position_m) * s;
    let pb = b0.position_m + (b1.position_m - b0.position_m) * t;
    let d = (pb - pa).norm();
    let n = if d > 0.0 {
        (pb - pa) / d
    } else {
        Vector3::zeros()
    };
    let a = on_segment(i, a0, a1, s, pa, &n);
    let b = on_segment(j, b0, b1, t, pb, &n);
    Approach {
        distance_m: d,
        separation_factor: separation_factor(d, a.radius_m, b.radius_m),
        direction: n,
        a,
        b,
    }
}

/// The closest approach of segment `sa` of bore A and segment `sb` of bore B.
fn segment_approach(sa: Segment, sb: Segment) -> Approach {
    let (s, t, _, _) = closest_points_segments(
        &sa.1.position_m,
        &sa.2.position_m,
        &sb.1.position_m,
        &sb.2.position_m,
    );
    approach_at(sa, sb, (s, t))
}

/// The candidates for the least SF of a segment pair: the segments' closest approach, and
/// each of the four end stations' closest approach to the other segment (parallel segments
/// are equally close all along, and their SF is least at an end).
fn factor_candidates(sa: Segment, sb: Segment) -> [Approach; 5] {
    let (pa, qa, pb, qb) = (
        &sa.1.position_m,
        &sa.2.position_m,
        &sb.1.position_m,
        &sb.2.position_m,
    );
    let on_b = |p: &Vector3<f64>| closest_points_segments(p, p, pb, qb).1;
    let on_a = |p: &Vector3<f64>| closest_points_segments(p, p, pa, qa).1;
    [
        segment_approach(sa, sb),
        approach_at(sa, sb, (0.0, on_b(pa))),
        approach_at(sa, sb, (1.0, on_b(qa))),
        approach_at(sa, sb, (on_a(pb), 0.0)),
        approach_at(sa, sb, (on_a(qb), 1.0)),
    ]
}

/// The separation of bores `a` and `b` (each a propagated survey or
/// [`crate::mwd::uncertainty::along_bore`]'s stations): the least distance with its SF, and
/// the least SF over the candidate approaches (module doc). `None` when
/// either is empty. Ties keep the first pair in order (A's segments, then B's).
///
/// ```
/// use mudpen_core::mwd::error_model::ErrorModel;
/// use mudpen_core::mwd::separation::separation;
/// use mudpen_core::mwd::uncertainty::propagate;
/// use mudpen_core::survey::Station;
/// use nalgebra::Vector3;
/// use std::f64::consts::FRAC_PI_2;
/// // two parallel horizontal bores heading north, 10 m apart
/// let s = |k: usize| Station { md_m: k as f64, inc_rad: FRAC_PI_2, azi_rad: 0.0 };
/// let survey: Vec<Station> = (0..=50).map(s).collect();
/// let model = ErrorModel { azimuth_systematic_rad: 0.01, ..ErrorModel::zero() };
/// let a = propagate(Vector3::new(0.0, 0.0, 5.0), &survey, &model).unwrap();
/// let b = propagate(Vector3::new(0.0, 10.0, 5.0), &survey, &model).unwrap();
/// let sep = separation(&a, &b).unwrap();
/// assert!((sep.closest.distance_m - 10.0).abs() < 1e-9);
/// // least SF at the far ends: 10 / (2 · 2 · 0.01 · 49.5)
/// assert!((sep.least_factor.separation_factor - 10.0 / (4.0 * 0.01 * 49.5)).abs() < 1e-9);
/// assert_eq!(sep.least_factor.a.segment, 49);
/// ```
pub fn separation(a: &[StationCovariance], b: &[StationCovariance]) -> Option<Separation> {
    let mut best: Option<Separation> = None;
    for sa in segments(a) {
        for sb in segments(b) {
            let c = factor_candidates(sa, sb);
            let s = best.get_or_insert(Separation {
                closest: c[0],
                least_factor: c[0],
            });
            if c[0].distance_m < s.closest.distance_m {
                s.closest = c[0];
            }
            for x in c {
                if x.separation_factor < s.least_factor.separation_factor {
                    s.least_factor = x;
                }
            }
        }
    }
    best
}

/// For every segment of bore `a` (in order), its closest approach to bore `b`, with the SF
/// there. Empty when either is empty.
pub fn separation_profile(a: &[StationCovariance], b: &[StationCovariance]) -> Vec<Approach> {
    segments(a)
        .filter_map(|sa| {
            segments(b)
                .map(|sb| segment_approach(sa, sb))
                .reduce(|x, y| if y.distance_m < x.distance_m { y } else { x })
        })
        .collect()
}

/// The clearance of bore `a` to the fixed point `target_m` (exact: no covariance of its own),
/// with `SF = d / r_a`: the least distance and the least SF over the bore's segments, as
/// [`separation`] gives them; in each, `b` is the point (segment 0, MD 0, radius 0). `None`
/// for an empty bore.
pub fn clearance_to_point(a: &[StationCovariance], target_m: &Vector3<f64>) -> Option<Separation> {
    separation(a, std::slice::from_ref(&point_bore(target_m)))
}

/// The closest approach of bore `a` to a set of fixed points (the vertices of a hull mesh,
/// say): the least distance and the least SF over every point's closest approach, as
/// [`separation`] gives them. `None` when either is empty.
pub fn clearance_to_points(
    a: &[StationCovariance],
    targets_m: &[Vector3<f64>],
) -> Option<Separation> {
    let mut best: Option<Separation> = None;
    for t in targets_m {
        let Some(x) = clearance_to_point(a, t) else {
            continue;
        };
        match &mut best {
            None => best = Some(x),
            Some(s) => {
                if x.closest.distance_m < s.closest.distance_m {
                    s.closest = x.closest;
                }
                if x.least_factor.separation_factor < s.least_factor.separation_factor {
                    s.least_factor = x.least_factor;
                }
            }
        }
    }
    best
}

/// A fixed point as a one-station bore with zero covariance.
fn point_bore(p: &Vector3<f64>) -> StationCovariance {
    StationCovariance {
        station: crate::survey::Station::default(),
        position_m: *p,
        covariance_m2: nalgebra::Matrix3::zeros(),
        random_m2: nalgebra::Matrix3::zeros(),
        systematic_m2: nalgebra::Matrix3::zeros(),
        global_m2: nalgebra::Matrix3::zeros(),
        global_error_m: Vec::new(),
    }
}
