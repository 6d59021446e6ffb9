//! Position uncertainty of a surveyed bore: the [`ErrorModel`]'s sources propagated through
//! minimum curvature to a 3×3 position covariance (north, east, TVD) at every survey station,
//! in the manner of the ISCWSA error models (Williamson 2000, SPE 67616).
//!
//! # The propagation
//! Station `k`'s position is the entry plus the chords of the courses before it,
//! `r_k = r₀ + Σ_{c ≤ k} Δ_c · g(t_{c−1}, t_c)`, with `Δ_c` the course length and
//! `g = (t₁ + t₂)/2 · RF(β)` ([`crate::survey::minimum_curvature`]). A measurement error at
//! station `j` changes its tangent (inclination, azimuth) or its MD, and so the two courses
//! that meet there: the one ending at `j` and the one starting at `j`. Per source with
//! standard deviation σ and weight `w_j` ([`crate::mwd::error_model::Quantity::weight`]):
//! - the **error vector** of station `j` on every later position is
//!   `e_j = σ (∂chord_j/∂p_j + ∂chord_{j+1}/∂p_j) w_j`;
//! - on the position of station `j` itself only the course ending there moves:
//!   `e*_j = σ ∂chord_j/∂p_j w_j`;
//! - a **random** source's covariance at `k` is `Σ_{j<k} e_j e_jᵀ + e*_k e*_kᵀ` (independent
//!   draws add in squares); a **systematic** or **global** one's is `s_k s_kᵀ` with
//!   `s_k = Σ_{j<k} e_j + e*_k` (one draw: the vectors add linearly, then square);
//! - independent sources add. The entry (station 0) is the launch frame: exact, zero
//!   covariance.
//!
//! Running sums over the stations give every station's covariance in O(stations × sources).
//!
//! # The derivatives
//! Analytic, not finite differences: exact to round-off at any dogleg, and one pass. With
//! `u = t₁ + t₂`, `cos β = t₁·t₂`, `h(β) = tan(β/2)/β` (so `g = u h`) and
//! `q(β) = h′(β)/sin β`:
//! `∂chord/∂t₂ · v = Δ (h v − q u (t₁·v))`, `∂chord/∂t₁ · v = Δ (h v − q u (t₂·v))`,
//! `∂chord/∂md_end = −∂chord/∂md_start = u h`; `∂t/∂I = (cos I cos A, cos I sin A, −sin I)`,
//! `∂t/∂A = (−sin I sin A, sin I cos A, 0)`. `q` is taken from its series
//! `1/12 + 11β²/360 + 419β⁴/60480` below β = 0.02 rad, where the direct quotient loses digits
//! (both agree there to ~1e-12). The tests check these against central differences of
//! [`crate::survey::minimum_curvature`]. A course whose dogleg exceeds 179° (a bore turning
//! back on itself within one course: the chord's derivative is unbounded at 180°) is an
//! [`UncertaintyError::Reversal`].
//!
//! # Between stations
//! [`covariance_at`] interpolates linearly in MD between the two stations around it (the
//! position on the minimum-curvature arc by [`crate::survey::interpolate`]). This is an
//! approximation (ISCWSA inserts an interpolated survey station), exact at the stations,
//! positive semi-definite everywhere (a convex sum), and close for the 1 m spacing of the
//! tool: a systematic term's σ grows linearly along a course, so the linear interpolation of
//! its variance over-states the midpoint's variance by `(σ_{k+1} − σ_k)²/4`, against
//! `((σ_k + σ_{k+1})/2)²`.
//! [`along_bore`] gives the covariance at every station of a simulated bore this way.
//!
//! Hand-written: no crate propagates survey errors; the algebra is a page of minimum
//! curvature's derivatives over [`crate::survey`], with nalgebra's small matrices.

use nalgebra::{Matrix3, Vector3};
use thiserror::Error;

use crate::bore::BoreStation;
use crate::error::ParamError;
use crate::mwd::error_model::{ErrorModel, ErrorSource, Mode};
use crate::mwd::{survey_points, SurveyTool};
use crate::survey::{
    inc_azi, interpolate, minimum_curvature, ratio_factor, tangent, Position, Station, SurveyError,
};

/// Doglegs of one course above this (rad, 179°) are rejected: the chord's derivative grows
/// without bound as the dogleg nears 180°, where the arc's plane is undefined.
pub const MAX_DOGLEG_RAD: f64 = 179.0 * std::f64::consts::PI / 180.0;

/// Below this dogleg (rad) `q(β) = h′(β)/sin β` comes from its series (module doc).
const Q_SERIES_BELOW: f64 = 0.02;

/// Why a survey's uncertainty could not be propagated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum UncertaintyError {
    /// The error model has a standard deviation that is negative or not finite.
    #[error(transparent)]
    Model(#[from] ParamError),
    /// The survey is invalid (a non-finite field, an MD going backwards, ...).
    #[error(transparent)]
    Survey(#[from] SurveyError),
    /// A course turns back on itself (dogleg above [`MAX_DOGLEG_RAD`]).
    #[error("course to station {index}: dogleg {dogleg_rad} rad is above 179°, where the position's derivative is unbounded")]
    Reversal {
        /// The index of the station the course ends at.
        index: usize,
        /// Its dogleg, rad.
        dogleg_rad: f64,
    },
}

/// The position and its covariance at one station (or an interpolated point) of a bore.
#[derive(Debug, Clone, PartialEq)]
pub struct StationCovariance {
    /// The survey station: MD, inclination and azimuth.
    pub station: Station,
    /// Position (north, east, TVD), m.
    pub position_m: Vector3<f64>,
    /// The position covariance, m²: the sum of the three parts below.
    pub covariance_m2: Matrix3<f64>,
    /// The part from the random sources, m².
    pub random_m2: Matrix3<f64>,
    /// The part from the per-bore systematic sources, m².
    pub systematic_m2: Matrix3<f64>,
    /// The part from the global sources, m².
    pub global_m2: Matrix3<f64>,
    /// Each global source's error vector (σ-scaled, m), one per global source of
    /// [`ErrorModel::sources`] in its order: the position moves by `Σ z_s · global_error_m[s]`
    /// for the job's deviates `z_s`. [`cross_covariance_m2`] correlates two bores with it.
    pub global_error_m: Vec<Vector3<f64>>,
}

impl StationCovariance {
    /// Standard deviations of (north, east, TVD), m.
    pub fn sd_m(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| self.covariance_m2[(i, i)].max(0.0).sqrt())
    }

    /// The standard deviation along the unit vector `n`, m: `sqrt(nᵀ C n)`.
    pub fn sd_along_m(&self, n: &Vector3<f64>) -> f64 {
        n.dot(&(self.covariance_m2 * n)).max(0.0).sqrt()
    }
}

/// The covariance between the position errors of two stations, `a` on one bore and `b` on
/// another (or the same) bore, measured in the same job: the global sources are the only
/// ones they share, so it is `Σ_s a.global_error_m[s] · b.global_error_m[s]ᵀ`. Both must come
/// from the same [`ErrorModel`] (the lists are matched by position).
pub fn cross_covariance_m2(a: &StationCovariance, b: &StationCovariance) -> Matrix3<f64> {
    a.global_error_m
        .iter()
        .zip(&b.global_error_m)
        .fold(Matrix3::zeros(), |m, (x, y)| m + x * y.transpose())
}

/// One minimum-curvature course and the pieces of its chord's derivatives (module doc).
struct Course {
    delta_m: f64,
    t1: Vector3<f64>,
    t2: Vector3<f64>,
    /// `u = t₁ + t₂`.
    u: Vector3<f64>,
    /// `u · h`: the chord per metre of course, `∂chord/∂md_end`.
    per_m: Vector3<f64>,
    h: f64,
    q: f64,
}

impl Course {
    fn new(index: usize, a: &Station, b: &Station) -> Result<Self, UncertaintyError> {
        let t1 = tangent(a.inc_rad, a.azi_rad);
        let t2 = tangent(b.inc_rad, b.azi_rad);
        let beta = 2.0 * (t2 - t1).norm().atan2((t2 + t1).norm());
        if beta > MAX_DOGLEG_RAD {
            return Err(UncertaintyError::Reversal {
                index,
                dogleg_rad: beta,
            });
        }
        let h = 0.5 * ratio_factor(beta);
        Ok(Course {
            delta_m: b.md_m - a.md_m,
            t1,
            t2,
            u: t1 + t2,
            per_m: (t1 + t2) * h,
            h,
            q: q_of(beta),
        })
    }

    /// The chord's change per unit change `v` of the end tangent.
    fn d_end(&self, v: &Vector3<f64>) -> Vector3<f64> {
        (v * self.h - self.u * (self.q * self.t1.dot(v))) * self.delta_m
    }

    /// The chord's change per unit change `v` of the start tangent.
    fn d_start(&self, v: &Vector3<f64>) -> Vector3<f64> {
        (v * self.h - self.u * (self.q * self.t2.dot(v))) * self.delta_m
    }
}

/// `q(β) = h′(β)/sin β` with `h = tan(β/2)/β`; its series below [`Q_SERIES_BELOW`].
fn q_of(beta: f64) -> f64 {
    if beta < Q_SERIES_BELOW {
        let b2 = beta * beta;
        1.0 / 12.0 + b2 * (11.0 / 360.0 + b2 * 419.0 / 60480.0)
    } else {
        let half = 0.5 * beta;
        let c = half.cos();
        let dh = (0.5 * beta / (c * c) - half.tan()) / (beta * beta);
        dh / beta.sin()
    }
}

/// The unit-deviate change of station `s`'s tangent and MD for a source (σ included).
fn perturbation(src: &ErrorSource, s: &Station, md0: f64) -> (Vector3<f64>, f64) {
    let [di, da, dmd] = src.quantity.weight(s.md_m - md0);
    let (si, ci) = s.inc_rad.sin_cos();
    let (sa, ca) = s.azi_rad.sin_cos();
    let dt_di = Vector3::new(ci * ca, ci * sa, -si);
    let dt_da = Vector3::new(-si * sa, si * ca, 0.0);
    ((dt_di * di + dt_da * da) * src.sd, dmd * src.sd)
}

/// The error vectors of station `j` for one source: `e*_j` (on its own position) and `e_j`
/// (on every later one), m.
fn error_vectors(
    src: &ErrorSource,
    j: usize,
    stations: &[Station],
    courses: &[Course],
) -> (Vector3<f64>, Vector3<f64>) {
    let (dt, dmd) = perturbation(src, &stations[j], stations[0].md_m);
    let end = &courses[j - 1];
    let own = end.d_end(&dt) + end.per_m * dmd;
    let later = match courses.get(j) {
        Some(next) => own + next.d_start(&dt) - next.per_m * dmd,
        None => own,
    };
    (own, later)
}

/// The position covariance at every station of `stations` (a survey from the entry, whose
/// position is `entry_m`), propagated from `model`'s sources (module doc). One
/// [`StationCovariance`] per station, positions by minimum curvature; the entry's covariance
/// is zero.
///
/// ```
/// use mudpen_core::mwd::error_model::ErrorModel;
/// use mudpen_core::mwd::uncertainty::propagate;
/// use mudpen_core::survey::Station;
/// use std::f64::consts::FRAC_PI_2;
/// // 100 m heading north, horizontal, with a 0.5° systematic azimuth error
/// let s = |k: usize| Station { md_m: k as f64, inc_rad: FRAC_PI_2, azi_rad: 0.0 };
/// let survey: Vec<Station> = (0..=100).map(s).collect();
/// let model = ErrorModel { azimuth_systematic_rad: 0.5f64.to_radians(), ..ErrorModel::zero() };
/// let cov = propagate(nalgebra::Vector3::zeros(), &survey, &model).unwrap();
/// // lateral (east) σ = σ_A · (L − Δ/2): the entry's direction is known
/// let sd = 0.5f64.to_radians() * 99.5;
/// assert!((cov[100].sd_m()[1] - sd).abs() < 1e-9 * sd);
/// ```
pub fn propagate(
    entry_m: Vector3<f64>,
    stations: &[Station],
    model: &ErrorModel,
) -> Result<Vec<StationCovariance>, UncertaintyError> {
    model.validate("survey_error")?;
    let positions = minimum_curvature(Position::from(entry_m), stations)?;
    let courses = stations
        .windows(2)
        .enumerate()
        .map(|(c, w)| Course::new(c + 1, &w[0], &w[1]))
        .collect::<Result<Vec<_>, _>>()?;
    let sources: Vec<ErrorSource> = model.sources();
    let n_global = sources.iter().filter(|s| s.mode == Mode::Global).count();
    // running sums over the stations before k: Σ e eᵀ of the random sources, Σ e per source
    let mut random_sum = Matrix3::zeros();
    let mut linear_sum = vec![Vector3::zeros(); sources.len()];
    let mut out = Vec::with_capacity(stations.len());
    for (k, (s, p)) in stations.iter().zip(&positions).enumerate() {
        let mut here = StationCovariance {
            station: *s,
            position_m: Vector3::from(*p),
            covariance_m2: Matrix3::zeros(),
            random_m2: Matrix3::zeros(),
            systematic_m2: Matrix3::zeros(),
            global_m2: Matrix3::zeros(),
            global_error_m: vec![Vector3::zeros(); n_global],
        };
        if k == 0 {
            out.push(here);
            continue;
        }
        here.random_m2 = random_sum;
        let mut g = 0;
        for (src, sum) in sources.iter().zip(linear_sum.iter_mut()) {
            if src.sd == 0.0 {
                g += usize::from(src.mode == Mode::Global);
                continue;
            }
            let (own, later) = error_vectors(src, k, stations, &courses);
            match src.mode {
                Mode::Random => {
                    here.random_m2 += own * own.transpose();
                    random_sum += later * later.transpose();
                }
                Mode::Systematic | Mode::Global => {
                    let e = *sum + own;
                    if src.mode == Mode::Global {
                        here.global_m2 += e * e.transpose();
                        here.global_error_m[g] = e;
                        g += 1;
                    } else {
                        here.systematic_m2 += e * e.transpose();
                    }
                    *sum += later;
                }
            }
        }
        here.covariance_m2 = here.random_m2 + here.systematic_m2 + here.global_m2;
        out.push(here);
    }
    Ok(out)
}

/// The covariance at MD `md_m` of a propagated survey `covs` (in MD order): linear in MD
/// between the two stations around it, the position on their minimum-curvature arc (module
/// doc, "Between stations"). `md_m` is clamped to the survey's MD range; a NaN reads as the
/// first MD. `None` for an empty survey. At a station's MD the station itself is returned
/// (the later of two stations at the same MD).
pub fn covariance_at(covs: &[StationCovariance], md_m: f64) -> Option<StationCovariance> {
    let first = covs.first()?;
    let md = if md_m.is_nan() {
        first.station.md_m
    } else {
        md_m
    };
    // the first station beyond md: covs[k - 1].md <= md < covs[k].md
    let k = covs.partition_point(|c| c.station.md_m <= md);
    if k == 0 {
        return Some(first.clone());
    }
    let (a, Some(b)) = (&covs[k - 1], covs.get(k)) else {
        return covs.last().cloned();
    };
    let f = (md - a.station.md_m) / (b.station.md_m - a.station.md_m);
    let (p, station) = interpolate((&a.station, &Position::from(a.position_m)), &b.station, md);
    let lerp = |x: &Matrix3<f64>, y: &Matrix3<f64>| x * (1.0 - f) + y * f;
    Some(StationCovariance {
        station,
        position_m: Vector3::from(p),
        covariance_m2: lerp(&a.covariance_m2, &b.covariance_m2),
        random_m2: lerp(&a.random_m2, &b.random_m2),
        systematic_m2: lerp(&a.systematic_m2, &b.systematic_m2),
        global_m2: lerp(&a.global_m2, &b.global_m2),
        global_error_m: a
            .global_error_m
            .iter()
            .zip(&b.global_error_m)
            .map(|(x, y)| x * (1.0 - f) + y * f)
            .collect(),
    })
}

/// The covariance at every station of a simulated bore (`bore`, a dense run's stations in MD
/// order, [`crate::bore::Detail::Stations`]), as the survey tool `tool` would survey it:
/// the tool's stations ([`survey_points`]) are propagated from the bore's entry by `model`
/// ([`propagate`]) and interpolated to each bore station's MD ([`covariance_at`]). Each
/// result carries the bore station's own position and tangent, so the centreline is the
/// bore's. Empty for an empty bore.
pub fn along_bore(
    bore: &[BoreStation],
    tool: &SurveyTool,
    model: &ErrorModel,
) -> Result<Vec<StationCovariance>, UncertaintyError> {
    let Some(entry) = bore.first() else {
        return Ok(Vec::new());
    };
    let survey = survey_points(bore, tool);
    let covs = propagate(entry.position_m, &survey, model)?;
    Ok(bore
        .iter()
        .filter_map(|b| {
            let mut c = covariance_at(&covs, b.md_m)?;
            let (inc_rad, azi_rad) = inc_azi(&b.tangent);
            c.station = Station {
                md_m: b.md_m,
                inc_rad,
                azi_rad,
            };
            c.position_m = b.position_m;
            Some(c)
        })
        .collect())
}
