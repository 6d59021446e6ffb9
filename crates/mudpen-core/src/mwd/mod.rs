//! The survey tool: how a job measures where the bit is (measurement while drilling, MWD).
//!
//! A directional survey tool does not measure a position. It measures, at a *station*, the
//! hole's inclination and azimuth, and the crew knows the station's measured depth (MD) from
//! the pipe tally (the sum of the lengths of the pipe pushed in). Positions then come from the
//! survey by the minimum-curvature method ([`crate::survey::minimum_curvature`]) from the
//! known entry, so every station's angular error moves every later position: the position
//! error grows along the bore, as it does on a real job.
//!
//! This module owns that measurement model, [`SurveyTool`]:
//! - each station's inclination and azimuth get independent normal errors of standard
//!   deviations [`SurveyTool::inclination_sd_rad`] and [`SurveyTool::azimuth_sd_rad`]
//!   (defaults 0.1° and 0.5°, the order of an MWD-grade tool's published accuracy);
//! - the MD of a station is the pipe tally, exact by default ([`SurveyTool::md_sd_m`] adds a
//!   normal error per station, which is *not* cumulative: the tally is re-read, not summed
//!   from noisy steps);
//! - the entry (station 0) is the launch frame: its position and direction are known.
//!
//! [`measure`] draws a measured survey from a true one; [`estimate`] turns a measured survey
//! into the estimated bit position and direction, with their standard deviations propagated
//! to first order through minimum curvature ([`PoseEstimate`]); [`contradiction`] checks a
//! measured survey against what the executed stages allow (MD going backwards, an angle jump
//! beyond the noise model).
//!
//! Stations here are those of the hole's path (the path of G, [`crate::bore::BoreStation`]'s
//! tangent), as `survey.csv` of `mudpen plan` lists them; a steer stage's start and end carry
//! the tangent jump as two stations at the same MD, which minimum curvature joins with a zero
//! course.
//!
//! Position uncertainty as well planning states it lives in three submodules:
//! [`error_model`] (the error sources, each random, systematic or global, on inclination,
//! azimuth, MD and MD scale: [`error_model::ErrorModel`], whose default is this tool's),
//! [`uncertainty`] (their propagation through minimum curvature to a position covariance at
//! every station, ISCWSA style) and [`separation`] (the separation factor between bores and to
//! fixed points). `docs/error-model.md` is their reference.
//!
//! It implements no equation of the paper. Hand-written: the noise model is three lines of
//! arithmetic over [`crate::survey`], and the first-order propagation is a finite-difference
//! Jacobian of [`crate::survey::minimum_curvature`], which no crate offers for this frame.

pub mod error_model;
pub mod separation;
pub mod uncertainty;
#[cfg(test)]
mod uncertainty_tests;

use nalgebra::{Matrix3, Vector3};

use crate::bore::{BoreStation, StationKind};
use crate::error::ParamError;
use crate::survey::{inc_azi, minimum_curvature, tangent, Position, Station, SurveyError};

/// A survey tool's measurement model (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyTool {
    /// Standard deviation of a station's inclination, rad (≥ 0). Default 0.1°: an MWD-grade
    /// accelerometer package's inclination accuracy.
    pub inclination_sd_rad: f64,
    /// Standard deviation of a station's azimuth, rad (≥ 0). Default 0.5°: an MWD-grade
    /// magnetic azimuth away from steel (a hull nearby makes it worse; raise it there).
    pub azimuth_sd_rad: f64,
    /// Standard deviation of a station's MD read from the pipe tally, m (≥ 0). Default 0:
    /// the tally counts whole pipe lengths that were measured on deck.
    pub md_sd_m: f64,
    /// Largest spacing of survey stations along a drill stage, m (> 0). Default 1 m: one
    /// station per pipe length. Steer stages are surveyed at their start and end.
    pub station_interval_m: f64,
}

impl Default for SurveyTool {
    fn default() -> Self {
        Self {
            inclination_sd_rad: 0.1f64.to_radians(),
            azimuth_sd_rad: 0.5f64.to_radians(),
            md_sd_m: 0.0,
            station_interval_m: 1.0,
        }
    }
}

impl SurveyTool {
    /// Checks the ranges; names use the keys `inclination_sd_deg`, `azimuth_sd_deg`,
    /// `md_sd_m` and `station_interval_m` under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        for (k, v) in [
            ("inclination_sd_deg", self.inclination_sd_rad.to_degrees()),
            ("azimuth_sd_deg", self.azimuth_sd_rad.to_degrees()),
            ("md_sd_m", self.md_sd_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError::new(
                    format!("{prefix}.{k}"),
                    v,
                    "a finite standard deviation >= 0",
                ));
            }
        }
        if !(self.station_interval_m.is_finite() && self.station_interval_m > 0.0) {
            return Err(ParamError::new(
                format!("{prefix}.station_interval_m"),
                self.station_interval_m,
                "a finite spacing > 0 m",
            ));
        }
        Ok(())
    }
}

/// The true survey stations of a simulated bore that a tool with `tool`'s station interval
/// reads: the entry, every kink (both sides of a steer stage's tangent jumps), every stage
/// end, and along drill stages at most `station_interval_m` apart. `stations` are a dense
/// run's ([`crate::bore::Detail::Stations`]), in MD order.
pub fn survey_points(stations: &[BoreStation], tool: &SurveyTool) -> Vec<Station> {
    let mut out: Vec<Station> = Vec::new();
    let mut last_md = f64::NEG_INFINITY;
    for (i, s) in stations.iter().enumerate() {
        let next_stage = stations.get(i + 1).map(|n| n.stage);
        let stage_end = next_stage.is_none_or(|n| n != s.stage);
        let keep = match s.kind {
            StationKind::Entry | StationKind::Kink => true,
            // a steer stage is surveyed at its end (the stations inside are the model's)
            StationKind::Steer => {
                stage_end
                    || stations
                        .get(i + 1)
                        .is_some_and(|n| n.kind == StationKind::Kink)
            }
            StationKind::Drill => {
                stage_end || s.md_m - last_md >= tool.station_interval_m * (1.0 - 1e-9)
            }
        };
        if keep {
            let (inc_rad, azi_rad) = inc_azi(&s.tangent);
            out.push(Station {
                md_m: s.md_m,
                inc_rad,
                azi_rad,
            });
            last_md = s.md_m;
        }
    }
    out
}

/// A measured survey: `truth` with each station's inclination, azimuth and (if
/// `md_sd_m > 0`) MD plus a normal error from `standard_normal`, which is called three
/// times per station after the first, in the order inclination, azimuth, MD. The first
/// station (the entry, the launch frame) is exact. Inclinations are reflected into [0, π];
/// MDs are kept non-decreasing (a tally is never read backwards).
pub fn measure<F: FnMut() -> f64>(
    truth: &[Station],
    tool: &SurveyTool,
    standard_normal: &mut F,
) -> Vec<Station> {
    let mut out = Vec::with_capacity(truth.len());
    for (i, s) in truth.iter().enumerate() {
        if i == 0 {
            out.push(*s);
            continue;
        }
        let mut inc = s.inc_rad + tool.inclination_sd_rad * standard_normal();
        if inc < 0.0 {
            inc = -inc;
        }
        if inc > std::f64::consts::PI {
            inc = std::f64::consts::TAU - inc;
        }
        let azi = s.azi_rad + tool.azimuth_sd_rad * standard_normal();
        let dmd = tool.md_sd_m * standard_normal();
        let prev: f64 = out.last().map_or(f64::NEG_INFINITY, |p: &Station| p.md_m);
        out.push(Station {
            md_m: (s.md_m + dmd).max(prev),
            inc_rad: inc,
            azi_rad: azi,
        });
    }
    out
}

/// The bit's estimated position and direction from a measured survey, with first-order
/// standard deviations from the tool's noise model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    /// MD of the last station, m.
    pub md_m: f64,
    /// Position by minimum curvature, (north, east, TVD) m.
    pub position_m: Vector3<f64>,
    /// Inclination of the last station, rad.
    pub inc_rad: f64,
    /// Azimuth of the last station, rad.
    pub azi_rad: f64,
    /// Covariance of the position, m² (north, east, TVD).
    pub position_cov_m2: Matrix3<f64>,
}

impl PoseEstimate {
    /// Standard deviations of (north, east, TVD), m.
    pub fn position_sd_m(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| self.position_cov_m2[(i, i)].max(0.0).sqrt())
    }

    /// The unit tangent of the last station.
    pub fn tangent(&self) -> Vector3<f64> {
        tangent(self.inc_rad, self.azi_rad)
    }
}

/// Estimates the pose at the end of `measured` (a survey from the entry, station 0 exact)
/// by minimum curvature from `entry_m`. The covariance propagates independent station errors
/// of the tool's standard deviations (the MD error as a shift of the station along the hole)
/// through a central-difference Jacobian of the end position with respect to each station's
/// inclination, azimuth and MD.
///
/// ```
/// use mudpen_core::mwd::{estimate, SurveyTool};
/// use mudpen_core::survey::Station;
/// use std::f64::consts::FRAC_PI_2;
/// let s = |md_m| Station { md_m, inc_rad: FRAC_PI_2, azi_rad: 0.0 };
/// let e = estimate(nalgebra::Vector3::zeros(), &[s(0.0), s(10.0), s(20.0)], &SurveyTool::default()).unwrap();
/// assert!((e.position_m.x - 20.0).abs() < 1e-9);
/// // TVD error from two noisy inclinations: 5 m·σ (last) and 10 m·σ (middle)
/// let sd = 0.1f64.to_radians() * (25.0f64 + 100.0).sqrt();
/// assert!((e.position_sd_m()[2] - sd).abs() < 1e-6 * sd);
/// ```
pub fn estimate(
    entry_m: Vector3<f64>,
    measured: &[Station],
    tool: &SurveyTool,
) -> Result<PoseEstimate, SurveyError> {
    let end = |s: &[Station]| -> Result<Vector3<f64>, SurveyError> {
        let p = minimum_curvature(Position::from(entry_m), s)?;
        Ok(p.last().map_or(entry_m, |q| (*q).into()))
    };
    let position_m = end(measured)?;
    let last = measured.last().copied().unwrap_or_default();
    let mut cov = Matrix3::zeros();
    let mut work = measured.to_vec();
    for i in 1..measured.len() {
        for (field, sd) in [
            (0, tool.inclination_sd_rad),
            (1, tool.azimuth_sd_rad),
            (2, tool.md_sd_m),
        ] {
            if sd == 0.0 {
                continue;
            }
            // the MD of a station moves it along the hole: shift it and every later station
            let h = match field {
                0 | 1 => 1e-6,
                _ => 1e-5,
            };
            let shifted = |sign: f64, w: &mut Vec<Station>| -> Result<Vector3<f64>, SurveyError> {
                w.copy_from_slice(measured);
                match field {
                    0 => w[i].inc_rad = (w[i].inc_rad + sign * h).clamp(0.0, std::f64::consts::PI),
                    1 => w[i].azi_rad += sign * h,
                    _ => {
                        for s in &mut w[i..] {
                            s.md_m += sign * h;
                        }
                        if w[i].md_m < w[i - 1].md_m {
                            w[i].md_m = w[i - 1].md_m;
                        }
                    }
                }
                end(w)
            };
            let plus = shifted(1.0, &mut work)?;
            let minus = shifted(-1.0, &mut work)?;
            let j = (plus - minus) / (2.0 * h);
            cov += j * j.transpose() * (sd * sd);
        }
    }
    Ok(PoseEstimate {
        md_m: last.md_m,
        position_m,
        inc_rad: last.inc_rad,
        azi_rad: last.azi_rad,
        position_cov_m2: cov,
    })
}

/// Why a measured survey contradicts the executed stages, or `None` when it does not.
///
/// `measured[k]` is compared with `expected[k]` (the stations the executed stages should
/// give, same length): an MD below the previous station's, an MD more than `md_tolerance_m`
/// plus 5 σ of the tally away from the expected, or an inclination or azimuth more than
/// `angle_tolerance_rad` plus 5 σ of the tool away from the expected one (the stage model
/// plus the tool's noise cannot explain it). The message names the 1-based data row.
pub fn contradiction(
    measured: &[Station],
    expected: &[Station],
    tool: &SurveyTool,
    md_tolerance_m: f64,
    angle_tolerance_rad: f64,
) -> Option<String> {
    for (k, m) in measured.iter().enumerate() {
        if k > 0 && m.md_m < measured[k - 1].md_m {
            return Some(format!(
                "row {}: md_m = {} goes backwards (the previous station is at {} m)",
                k + 1,
                m.md_m,
                measured[k - 1].md_m
            ));
        }
        let Some(e) = expected.get(k) else { continue };
        let md_lim = md_tolerance_m + 5.0 * tool.md_sd_m;
        if (m.md_m - e.md_m).abs() > md_lim {
            return Some(format!(
                "row {}: md_m = {} but the executed stages put this station at {:.3} m (more than {:.3} m away)",
                k + 1,
                m.md_m,
                e.md_m,
                md_lim
            ));
        }
        let inc_lim = angle_tolerance_rad + 5.0 * tool.inclination_sd_rad;
        if (m.inc_rad - e.inc_rad).abs() > inc_lim {
            return Some(format!(
                "row {}: inc_deg = {} but the executed stages give {:.2}° (a jump beyond {:.2}°, the noise model's 5 σ plus the model tolerance)",
                k + 1,
                m.inc_rad.to_degrees(),
                e.inc_rad.to_degrees(),
                inc_lim.to_degrees()
            ));
        }
        // azimuth differences wrap; a near-vertical station has no meaningful azimuth
        let d_azi = (m.azi_rad - e.azi_rad + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let azi_lim = angle_tolerance_rad / e.inc_rad.sin().max(1e-3) + 5.0 * tool.azimuth_sd_rad;
        if e.inc_rad.sin() > 0.05 && d_azi.abs() > azi_lim {
            return Some(format!(
                "row {}: azi_deg = {} but the executed stages give {:.2}° (a jump beyond {:.2}°)",
                k + 1,
                m.azi_rad.to_degrees(),
                e.azi_rad.to_degrees(),
                azi_lim.to_degrees()
            ));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::SplitMix64;
    use crate::stats::standard_normal;
    use std::f64::consts::FRAC_PI_2;

    /// Standard normal deviates from a SplitMix64 stream (the tests' own deviates).
    fn normals(seed: u64) -> impl FnMut() -> f64 {
        let mut rng = SplitMix64(seed);
        move || standard_normal(&mut rng)
    }

    fn straight(n: usize, ds: f64, inc: f64) -> Vec<Station> {
        (0..=n)
            .map(|k| Station {
                md_m: k as f64 * ds,
                inc_rad: inc,
                azi_rad: 0.3,
            })
            .collect()
    }

    /// The measured angles' errors have the tool's means (0) and standard deviations, and
    /// the MD is exact by default.
    #[test]
    fn station_noise_has_the_tools_statistics() {
        let tool = SurveyTool::default();
        let truth = straight(20_000, 1.0, 1.2);
        let m = measure(&truth, &tool, &mut normals(7));
        let n = (m.len() - 1) as f64;
        let (mut si, mut si2, mut sa, mut sa2) = (0.0, 0.0, 0.0, 0.0);
        for (a, b) in m[1..].iter().zip(&truth[1..]) {
            assert_eq!(a.md_m, b.md_m);
            let di = a.inc_rad - b.inc_rad;
            let da = a.azi_rad - b.azi_rad;
            si += di;
            si2 += di * di;
            sa += da;
            sa2 += da * da;
        }
        let sd_i = (si2 / n - (si / n).powi(2)).sqrt();
        let sd_a = (sa2 / n - (sa / n).powi(2)).sqrt();
        // sd of a sample sd is σ/√(2n) ≈ 0.5 %: allow 3 %
        assert!(
            (sd_i / tool.inclination_sd_rad - 1.0).abs() < 0.03,
            "{sd_i}"
        );
        assert!((sd_a / tool.azimuth_sd_rad - 1.0).abs() < 0.03, "{sd_a}");
        // the mean is within 4 standard errors of 0
        assert!((si / n).abs() < 4.0 * tool.inclination_sd_rad / n.sqrt());
        assert!((sa / n).abs() < 4.0 * tool.azimuth_sd_rad / n.sqrt());
        assert_eq!(m[0], truth[0], "the entry is the launch frame");
    }

    /// The position error accumulates along the hole as the analytic random walk of a
    /// straight hole says: with n courses of length Δs at inclination I, the TVD error is
    /// Σ Δs/2·sin I·(δI_k + δI_{k+1}) with station 0 exact, so
    /// Var = σ²(Δs/2)² sin²I (1 + 4(n − 1)). The sampled variance over many surveys, and the
    /// first-order covariance of [`estimate`], both match it.
    #[test]
    fn position_error_accumulates_as_predicted() {
        let tool = SurveyTool {
            inclination_sd_rad: 0.2f64.to_radians(),
            ..SurveyTool::default()
        };
        let inc = 1.3;
        for n in [4usize, 16, 64] {
            let ds = 1.0;
            let truth = straight(n, ds, inc);
            let exact = estimate(Vector3::zeros(), &truth, &tool).unwrap();
            let var = tool.inclination_sd_rad.powi(2)
                * (ds / 2.0).powi(2)
                * inc.sin().powi(2)
                * (1.0 + 4.0 * (n as f64 - 1.0));
            let predicted = exact.position_cov_m2[(2, 2)];
            assert!((predicted / var - 1.0).abs() < 1e-4, "{predicted} vs {var}");
            let mut rng = normals(n as u64);
            let trials = 4000;
            let mut m2 = 0.0;
            for _ in 0..trials {
                let m = measure(&truth, &tool, &mut rng);
                // the estimate alone (a noiseless tool skips the covariance)
                let quiet = SurveyTool {
                    inclination_sd_rad: 0.0,
                    azimuth_sd_rad: 0.0,
                    ..tool
                };
                let e = estimate(Vector3::zeros(), &m, &quiet).unwrap();
                m2 += (e.position_m.z - exact.position_m.z).powi(2);
            }
            let sampled = m2 / trials as f64;
            // the sd of a variance estimate from 4000 draws is √(2/4000) ≈ 2.2 %: allow 10 %
            assert!(
                (sampled / var - 1.0).abs() < 0.1,
                "n = {n}: {sampled} vs {var}"
            );
        }
        // and the error grows with the length surveyed
        let sd = |n| {
            estimate(Vector3::zeros(), &straight(n, 1.0, inc), &tool)
                .unwrap()
                .position_sd_m()[2]
        };
        assert!(sd(4) < sd(16) && sd(16) < sd(64));
    }

    #[test]
    fn contradictions_are_named() {
        let tool = SurveyTool::default();
        let truth = straight(5, 1.0, FRAC_PI_2);
        assert_eq!(contradiction(&truth, &truth, &tool, 0.05, 0.01), None);
        let mut back = truth.clone();
        back[3].md_m = 1.5;
        let e = contradiction(&back, &truth, &tool, 0.05, 0.01).unwrap();
        assert!(e.contains("row 4") && e.contains("backwards"), "{e}");
        let mut jump = truth.clone();
        jump[2].inc_rad += 5f64.to_radians();
        let e = contradiction(&jump, &truth, &tool, 0.05, 0.01).unwrap();
        assert!(e.contains("row 3") && e.contains("inc_deg"), "{e}");
        // within the noise model: accepted
        let mut small = truth.clone();
        small[2].inc_rad += 0.2f64.to_radians();
        assert_eq!(contradiction(&small, &truth, &tool, 0.05, 0.01), None);
    }

    #[test]
    fn tool_ranges_are_checked() {
        let bad = SurveyTool {
            azimuth_sd_rad: -1.0,
            ..SurveyTool::default()
        };
        assert_eq!(
            bad.validate("x").unwrap_err().name,
            "x.azimuth_sd_deg".to_string()
        );
        assert!(SurveyTool::default().validate("x").is_ok());
    }
}
