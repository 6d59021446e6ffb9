//! The survey error model: the sources of a survey's position error, in the manner of the
//! ISCWSA error models (Williamson 2000, "Accuracy prediction for directional measurement
//! while drilling", SPE 67616).
//!
//! An error *source* is one physical cause of a measurement error. It has
//! - a **quantity** it acts on ([`Quantity`]): a station's inclination, its azimuth, its
//!   measured depth (MD, an additive error), or its MD in proportion to the length surveyed
//!   from the entry (a depth scale error, as a stretched tally or a mis-measured pipe length);
//! - a **standard deviation** `sd` (rad, m, or dimensionless for the scale);
//! - a **propagation mode** ([`Mode`]): *random* (an independent draw at every station),
//!   *systematic* (one draw for the whole survey of a bore, the same at every station) or
//!   *global* (one draw shared by every bore of a job, as ISCWSA's global terms; inside one
//!   bore it acts as a systematic term).
//!
//! [`ErrorModel`] is the fixed table of the sources mudpen knows, one field each, with its key
//! under `survey_error` (degrees for the angles, `_m` for depths, a plain ratio for the scale).
//! [`ErrorModel::sources`] lists them as [`ErrorSource`]s for the propagation
//! ([`crate::mwd::uncertainty`]), and [`ErrorModel::measure`] draws a measured survey from a
//! true one by the same model, for Monte Carlo checks and for the job's ensembles.
//!
//! The entry (station 0) is the launch frame: its position, direction and MD are known, as in
//! [`crate::mwd::SurveyTool`], so no source acts on it. A depth scale error acts on
//! `md − md₀`, the length surveyed from the entry.
//!
//! Hand-written: the table is a `macro_rules!` over plain fields (STYLE.md, one declaration
//! per concept); the draws are a sum of products.

use std::f64::consts::{PI, TAU};

use crate::error::ParamError;
use crate::mwd::SurveyTool;
use crate::survey::Station;

/// The measured quantity an error source acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// A station's inclination, rad.
    Inclination,
    /// A station's azimuth, rad.
    Azimuth,
    /// A station's MD, m (additive).
    Depth,
    /// A station's MD in proportion to the length surveyed from the entry, `md − md₀`
    /// (dimensionless: 1e-3 is 1 mm per metre).
    DepthScale,
}

impl Quantity {
    /// The factor from the internal SI value to the value in the key's unit (degrees for the
    /// angles).
    pub fn key_per_si(self) -> f64 {
        match self {
            Quantity::Inclination | Quantity::Azimuth => 180.0 / PI,
            Quantity::Depth | Quantity::DepthScale => 1.0,
        }
    }

    /// The change of (inclination rad, azimuth rad, MD m) of a station `md_from_entry_m`
    /// along the hole from the entry, per unit error of this quantity.
    pub fn weight(self, md_from_entry_m: f64) -> [f64; 3] {
        match self {
            Quantity::Inclination => [1.0, 0.0, 0.0],
            Quantity::Azimuth => [0.0, 1.0, 0.0],
            Quantity::Depth => [0.0, 0.0, 1.0],
            Quantity::DepthScale => [0.0, 0.0, md_from_entry_m],
        }
    }
}

/// How an error source's draws are shared between stations and bores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// An independent draw at every station: its position errors add in squares.
    Random,
    /// One draw for the whole survey of a bore: its position errors add linearly along the
    /// bore, then square.
    Systematic,
    /// One draw for every bore of a job: systematic inside a bore, and the same draw in every
    /// other bore (the errors of two bores are correlated through it).
    Global,
}

/// One error source of an [`ErrorModel`] (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSource {
    /// Its key under `survey_error` (with the key's unit).
    pub key: &'static str,
    /// The quantity it acts on.
    pub quantity: Quantity,
    /// How its draws are shared.
    pub mode: Mode,
    /// Its standard deviation in SI (rad, m, or a ratio for [`Quantity::DepthScale`]).
    pub sd: f64,
}

/// Declares [`ErrorModel`] from one table: field, key, quantity, mode, default; the doc
/// comment of each row gives the unit, the default and why.
macro_rules! error_model {
    ($( $(#[doc = $doc:literal])+ $field:ident: $key:literal, $quantity:ident, $mode:ident,
        default $default:expr; )+) => {
        /// The survey error model: one standard deviation per error source (module doc), in SI
        /// inside (rad, m, a ratio); keys carry the unit (`_deg`, `_m`).
        ///
        /// The default is the existing [`SurveyTool`] default as a model: random inclination
        /// 0.1° and azimuth 0.5° per station, an exact tally, and no systematic or global
        /// term (the closed loop of the ensembles draws independent station errors; a job
        /// that knows its tool's bias terms sets them).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct ErrorModel {
            $( $(#[doc = $doc])+ pub $field: f64, )+
        }

        impl Default for ErrorModel {
            fn default() -> Self {
                Self { $( $field: $default, )+ }
            }
        }

        impl ErrorModel {
            /// Every key, in the table's order (the order of [`ErrorModel::sources`]).
            pub const KEYS: &'static [&'static str] = &[$( $key ),+];

            /// The sources, one per key in the table's order, with their SI standard
            /// deviations (zeros included).
            pub fn sources(&self) -> Vec<ErrorSource> {
                vec![$( ErrorSource {
                    key: $key,
                    quantity: Quantity::$quantity,
                    mode: Mode::$mode,
                    sd: self.$field,
                } ),+]
            }

            fn field_mut(&mut self, key: &str) -> Option<(&mut f64, Quantity)> {
                match key {
                    $( $key => Some((&mut self.$field, Quantity::$quantity)), )+
                    _ => None,
                }
            }
        }
    };
}

error_model! {
    /// Random inclination error per station, rad (≥ 0); key `inclination_random_deg`.
    /// Default 0.1°, [`SurveyTool`]'s: an MWD-grade accelerometer package's accuracy.
    inclination_random_rad: "inclination_random_deg", Inclination, Random,
        default 0.1f64.to_radians();
    /// Random azimuth error per station, rad (≥ 0); key `azimuth_random_deg`. Default 0.5°,
    /// [`SurveyTool`]'s: a magnetic azimuth away from steel.
    azimuth_random_rad: "azimuth_random_deg", Azimuth, Random, default 0.5f64.to_radians();
    /// Random MD error per station, m (≥ 0); key `md_random_m`. Default 0, [`SurveyTool`]'s:
    /// the tally counts pipe lengths measured on deck, re-read at each station (not summed).
    md_random_m: "md_random_m", Depth, Random, default 0.0;
    /// Systematic inclination error of a bore's survey, rad (≥ 0); key
    /// `inclination_systematic_deg` (a sensor misalignment or a sag of the tool in the hole).
    /// Default 0: not in the existing tool model.
    inclination_systematic_rad: "inclination_systematic_deg", Inclination, Systematic,
        default 0.0;
    /// Systematic azimuth error of a bore's survey, rad (≥ 0); key `azimuth_systematic_deg`
    /// (a magnetic interference of the drill string, as a hull's steel nearby). Default 0.
    azimuth_systematic_rad: "azimuth_systematic_deg", Azimuth, Systematic, default 0.0;
    /// Systematic depth scale error of a bore's tally, a ratio (≥ 0); key
    /// `md_scale_systematic` (1e-3 is 1 mm per metre drilled). Default 0.
    md_scale_systematic: "md_scale_systematic", DepthScale, Systematic, default 0.0;
    /// Global inclination error shared by every bore of a job, rad (≥ 0); key
    /// `inclination_global_deg` (one tool's misalignment used on every wire). Default 0.
    inclination_global_rad: "inclination_global_deg", Inclination, Global, default 0.0;
    /// Global azimuth error shared by every bore of a job, rad (≥ 0); key
    /// `azimuth_global_deg` (the declination, or the launch frame's heading reference).
    /// Default 0.
    azimuth_global_rad: "azimuth_global_deg", Azimuth, Global, default 0.0;
    /// Global depth scale error shared by every bore of a job, a ratio (≥ 0); key
    /// `md_scale_global` (one pipe's mis-measured length). Default 0.
    md_scale_global: "md_scale_global", DepthScale, Global, default 0.0;
}

impl ErrorModel {
    /// A model with no error at all (every standard deviation 0).
    pub fn zero() -> Self {
        let mut m = Self::default();
        for k in Self::KEYS {
            if let Some((v, _)) = m.field_mut(k) {
                *v = 0.0;
            }
        }
        m
    }

    /// The survey tool's noise as a model: its inclination, azimuth and MD standard
    /// deviations as random sources, nothing systematic. `ErrorModel::from_tool(&SurveyTool::default())`
    /// is `ErrorModel::default()`.
    pub fn from_tool(tool: &SurveyTool) -> Self {
        Self {
            inclination_random_rad: tool.inclination_sd_rad,
            azimuth_random_rad: tool.azimuth_sd_rad,
            md_random_m: tool.md_sd_m,
            ..Self::zero()
        }
    }

    /// The value of `key` in the key's unit (degrees for the angles), or `None` for an
    /// unknown key.
    pub fn get(&self, key: &str) -> Option<f64> {
        let mut copy = *self;
        copy.field_mut(key).map(|(v, q)| *v * q.key_per_si())
    }

    /// Sets `key` to `value` given in the key's unit (degrees for the angles). An unknown key
    /// or a value that is not a finite standard deviation ≥ 0 is an error naming
    /// `prefix.key` and the value.
    pub fn set(&mut self, prefix: &str, key: &str, value: f64) -> Result<(), ParamError> {
        let Some((v, q)) = self.field_mut(key) else {
            return Err(ParamError::new(
                format!("{prefix}.{key}"),
                value,
                "a key of the survey error model (an unknown key)",
            ));
        };
        check(prefix, key, value)?;
        *v = value / q.key_per_si();
        Ok(())
    }

    /// Checks that every standard deviation is finite and ≥ 0; an error names the key under
    /// `prefix` (e.g. `survey_error.azimuth_systematic_deg`) and the value in the key's unit.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        for s in self.sources() {
            check(prefix, s.key, s.sd * s.quantity.key_per_si())?;
        }
        Ok(())
    }

    /// A measured survey drawn from `truth` by this model.
    ///
    /// Deviates come from `standard_normal` in this order: first one per *systematic* source
    /// with a non-zero standard deviation (table order), then, at every station after the
    /// entry, one per *random* source (table order: inclination, azimuth, MD), zeros
    /// included. Global sources take their deviates from `global` (the same for every bore of
    /// a job). So a model with only random terms draws exactly the stream of
    /// [`crate::mwd::measure`], and [`ErrorModel::from_tool`] measures bit-identically to it.
    ///
    /// Station `j`'s inclination, azimuth and MD get the sum over the sources of
    /// `sd · z · weight` ([`Quantity::weight`], with `md_j − md₀` for a scale term). The entry
    /// is exact; as in [`crate::mwd::measure`], inclinations are reflected into [0, π] and
    /// MDs kept non-decreasing (which the first-order propagation does not model: keep random
    /// MD errors well below the station spacing).
    pub fn measure<F: FnMut() -> f64>(
        &self,
        truth: &[Station],
        global: &GlobalDraw,
        standard_normal: &mut F,
    ) -> Vec<Station> {
        let sources = self.sources();
        let mut global_z = global.0.iter();
        let z_bore: Vec<f64> = sources
            .iter()
            .map(|s| match s.mode {
                Mode::Systematic if s.sd != 0.0 => standard_normal(),
                Mode::Global => global_z.next().copied().unwrap_or(0.0),
                _ => 0.0,
            })
            .collect();
        let md0 = truth.first().map_or(0.0, |s| s.md_m);
        let mut out: Vec<Station> = Vec::with_capacity(truth.len());
        for (i, s) in truth.iter().enumerate() {
            if i == 0 {
                out.push(*s);
                continue;
            }
            let mut d = [0.0; 3];
            for (src, zb) in sources.iter().zip(&z_bore) {
                let z = match src.mode {
                    Mode::Random => standard_normal(),
                    _ => *zb,
                };
                let w = src.quantity.weight(s.md_m - md0);
                for (dk, wk) in d.iter_mut().zip(w) {
                    *dk += src.sd * z * wk;
                }
            }
            let mut inc = s.inc_rad + d[0];
            if inc < 0.0 {
                inc = -inc;
            }
            if inc > PI {
                inc = TAU - inc;
            }
            let prev = out.last().map_or(f64::NEG_INFINITY, |p| p.md_m);
            out.push(Station {
                md_m: (s.md_m + d[2]).max(prev),
                inc_rad: inc,
                azi_rad: s.azi_rad + d[1],
            });
        }
        out
    }
}

/// The deviates of a model's global sources for one job: one standard normal per global
/// source, in table order; every bore of the job is measured with the same draw.
#[derive(Debug, Clone, PartialEq)]
pub struct GlobalDraw(pub Vec<f64>);

impl GlobalDraw {
    /// Draws one deviate per global source of `model` with a non-zero standard deviation
    /// (zero for the others, which draw nothing), in table order.
    pub fn draw<F: FnMut() -> f64>(model: &ErrorModel, standard_normal: &mut F) -> Self {
        GlobalDraw(
            model
                .sources()
                .iter()
                .filter(|s| s.mode == Mode::Global)
                .map(|s| if s.sd != 0.0 { standard_normal() } else { 0.0 })
                .collect(),
        )
    }
}

fn check(prefix: &str, key: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            format!("{prefix}.{key}"),
            value,
            "a finite standard deviation >= 0",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mwd::measure;
    use crate::seed::SplitMix64;
    use crate::stats::standard_normal;

    fn survey() -> Vec<Station> {
        (0..=30)
            .map(|k| Station {
                md_m: k as f64,
                inc_rad: 1.2 + 0.01 * k as f64,
                azi_rad: 0.3,
            })
            .collect()
    }

    /// The tool's own model draws the tool's own stream: `from_tool` measures as
    /// [`crate::mwd::measure`] does, to the bit, with an MD error too.
    #[test]
    fn from_tool_measures_as_the_tool() {
        let tool = SurveyTool {
            md_sd_m: 0.01,
            ..SurveyTool::default()
        };
        let model = ErrorModel::from_tool(&tool);
        assert_eq!(
            ErrorModel::from_tool(&SurveyTool::default()),
            ErrorModel::default()
        );
        let (mut a, mut b) = (SplitMix64(3), SplitMix64(3));
        let mut na = || standard_normal(&mut a);
        let g = GlobalDraw::draw(&model, &mut na);
        assert_eq!(g.0, vec![0.0; 3], "no global source draws nothing");
        let ours = model.measure(&survey(), &g, &mut na);
        let theirs = measure(&survey(), &tool, &mut || standard_normal(&mut b));
        assert_eq!(ours, theirs);
    }

    /// A systematic source moves every station by the same draw; a scale source in
    /// proportion to the length from the entry.
    #[test]
    fn systematic_draws_are_shared() {
        let model = ErrorModel {
            azimuth_systematic_rad: 0.01,
            md_scale_systematic: 1e-3,
            ..ErrorModel::zero()
        };
        let mut rng = SplitMix64(9);
        let mut n = || standard_normal(&mut rng);
        let g = GlobalDraw::draw(&model, &mut n);
        let truth = survey();
        let m = model.measure(&truth, &g, &mut n);
        let d_azi = m[1].azi_rad - truth[1].azi_rad;
        let scale = (m[1].md_m - truth[1].md_m) / truth[1].md_m;
        assert!(d_azi != 0.0 && scale != 0.0);
        for (a, b) in m.iter().zip(&truth).skip(1) {
            assert!((a.azi_rad - b.azi_rad - d_azi).abs() < 1e-15);
            assert!((a.md_m - b.md_m - scale * b.md_m).abs() < 1e-12);
            assert_eq!(a.inc_rad, b.inc_rad);
        }
        assert_eq!(m[0], truth[0]);
    }

    #[test]
    fn keys_are_checked_and_named() {
        let bad = ErrorModel {
            azimuth_systematic_rad: -0.01,
            ..ErrorModel::default()
        };
        let e = bad.validate("survey_error").unwrap_err();
        assert_eq!(e.name, "survey_error.azimuth_systematic_deg");
        assert!(e.to_string().contains("-0.57"), "{e}");
        assert!(ErrorModel::default().validate("survey_error").is_ok());
        let mut m = ErrorModel::zero();
        m.set("survey_error", "azimuth_systematic_deg", 0.5)
            .unwrap();
        assert!((m.azimuth_systematic_rad - 0.5f64.to_radians()).abs() < 1e-15);
        assert!((m.get("azimuth_systematic_deg").unwrap() - 0.5).abs() < 1e-12);
        let e = m.set("survey_error", "md_random_m", f64::NAN).unwrap_err();
        assert_eq!(e.name, "survey_error.md_random_m");
        let e = m.set("survey_error", "azimuth_bias_deg", 1.0).unwrap_err();
        assert_eq!(e.name, "survey_error.azimuth_bias_deg");
        assert_eq!(m.get("nope"), None);
        assert_eq!(ErrorModel::KEYS.len(), m.sources().len());
        assert!(ErrorModel::zero().sources().iter().all(|s| s.sd == 0.0));
    }
}
