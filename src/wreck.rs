//! Wreck scenarios: threading a salvage wire under a sunken hull (`mudpen plan`, `mudpen bore`).
//!
//! This module owns
//! - the **wreck file** (TOML, documented key by key in `docs/wreck.md`): the hull's bottom
//!   across the crossing, the layered seabed, the bit and plate, the entry, the exit target and
//!   the job's constraints. [`parse_wreck_in`] and [`load_wreck`] turn it into a validated
//!   [`WreckSpec`] for the planner, with errors that name the key path and the value
//!   ([`ScenarioError`]);
//! - the **schedule CSV** (`schedule.csv`): the stage-by-stage control programme an operator
//!   follows, written by `plan` and replayed by `bore` ([`schedule_csv`], [`parse_schedule`]),
//!   with errors that name the row and the column ([`ScheduleError`]);
//! - the **assessment** of a simulated bore against the constraints ([`BoreReport::assess`]),
//!   with the same measures as the planner's [`Plan`];
//! - the **outputs** of both commands: `plan.json` / `bore.json`, `schedule.csv`, `path.csv`,
//!   `survey.csv`, `hull.csv` and the figures of [`figures`].
//!
//! It implements no equation of the paper: the physics is the bore model of
//! [`mudpen_core::bore`] (the paper's IV.G chained stages) and the search is
//! [`mudpen_core::planner`]. The survey columns use [`mudpen_core::survey`] (minimum curvature,
//! dogleg severity, toolface).
//!
//! The scenario pieces are reused as they are: `[bit]`, `[plate]`, `[soils]`, `[seabed]`,
//! `[solver]` and the `[constants] file` include of [`crate::scenario`] read the same here,
//! except that a seabed may not change in time (`[[seabed.geology_change]]` is rejected) and the
//! solver's output interval defaults to [`DEFAULT_OUTPUT_INTERVAL_S`], which sets the station
//! density along steer stages.
//!
//! Every command validates all of its inputs and renders every output in memory before it
//! creates the output directory; each file is then written atomically. A rejected file leaves
//! nothing behind.
//!
//! ```
//! use mudpen::wreck::parse_wreck;
//!
//! let w = parse_wreck(
//!     r#"
//!     [plate]
//!     guiding_angle_deg = 30.0
//!     [seabed]
//!     soil = "paper-a"
//!     [hull]
//!     kind = "box"
//!     centre_north_m = 30.0
//!     beam_m = 22.0
//!     keel_tvd_m = 3.0
//!     bilge_radius_m = 2.0
//!     [entry]
//!     tvd_m = 1.0
//!     inclination_deg = 70.0
//!     [exit]
//!     north_m = 60.0
//!     tolerance_m = 0.5
//!     [constraints]
//!     clearance_m = 1.5
//!     min_bend_radius_m = 10.0
//!     max_stages = 25
//!     propulsion_min_n = 1500.0
//!     propulsion_max_n = 3500.0
//!     "#,
//! )
//! .unwrap();
//! assert_eq!(w.spec.hull.bottom_at(30.0), Some(3.0));
//! assert_eq!(w.spec.bend_window_m, 3.0); // the default
//! ```

pub use crate::figures::wreck as figures;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use mudpen_core::bore::{
    run_bore, BoreRun, BoreSpec, BoreStage, BoreStation, Detail, StageRecord, StationKind,
};
use mudpen_core::error::StageError;
use mudpen_core::params::BitConstants;
pub use mudpen_core::planner::BoreReport;
use mudpen_core::planner::{plan, ExitKind, HullProfile, Plan, SearchOptions, WreckSpec};
use mudpen_core::survey::{self, Position, Station};
use serde::{Deserialize, Serialize};

use crate::output::{ensure_dir, write_atomic};
use crate::scenario::{
    base_dir_of, from_toml_str, read_text, BitToml, ConstantsToml, OutputIntervalToml, PlateToml,
    ScenarioError, SeabedToml, SoilRef, SoilToml, Soils, SolverToml, DEFAULT_INITIAL_DEPTH_M,
};
use crate::studies::PaperConstants;

/// Output interval of steer stages when `solver.output_interval_s` is absent, s.
///
/// It sets the station spacing inside a steer stage (one station per sample while G moves).
/// A steer stage of the V1 bit lasts about a second and moves G by a few decimetres, so 10 ms
/// gives stations a few millimetres apart: dense enough that minimum curvature through the
/// survey reproduces the simulated positions to well under a millimetre, and ten times fewer
/// rows than the stage default of 1 ms.
pub const DEFAULT_OUTPUT_INTERVAL_S: f64 = 0.01;
/// Bend window when `constraints.bend_window_m` is absent, m: about the length of wire that
/// spans a kink, over which the bend radius is averaged.
pub const DEFAULT_BEND_WINDOW_M: f64 = 3.0;
/// Station spacing along drill stages when `bore.drill_station_spacing_m` is absent, m. Drill
/// stages are straight, so the spacing only sets how finely `path.csv` samples them.
pub const DEFAULT_DRILL_STATION_SPACING_M: f64 = 0.5;
/// The columns of `schedule.csv`, in order.
pub const SCHEDULE_COLUMNS: [&str; 8] = [
    "index",
    "kind",
    "toolface_deg",
    "propulsion_n",
    "drill_length_m",
    "md_start_m",
    "md_end_m",
    "deflection_deg",
];
/// The columns of `path.csv`, in order.
pub const PATH_COLUMNS: [&str; 8] = [
    "md_m", "north_m", "east_m", "tvd_m", "inc_deg", "azi_deg", "stage", "kind",
];
/// The columns of `survey.csv`, in order.
pub const SURVEY_COLUMNS: [&str; 6] = [
    "md_m",
    "inc_deg",
    "azi_deg",
    "dls_deg_30m",
    "toolface_deg",
    "kink_deg",
];
/// The columns of `hull.csv`, in order.
pub const HULL_COLUMNS: [&str; 2] = ["north_m", "bottom_tvd_m"];

// ---------------------------------------------------------------------------------------------
// Public entry points: wreck files
// ---------------------------------------------------------------------------------------------

/// A parsed and validated wreck file.
#[derive(Debug, Clone, PartialEq)]
pub struct WreckScenario {
    /// The optional `title` key.
    pub title: Option<String>,
    /// The validated job, ready for [`plan`].
    pub spec: WreckSpec,
    /// One label per seabed layer, top first: the soil's name (`"inline soil"` for an inline
    /// table). For the figures.
    pub layer_labels: Vec<String>,
}

/// Parses and validates a wreck file from TOML text. Pure: no I/O, so a file with a
/// `[constants]` include is rejected at `constants.file` (use [`parse_wreck_in`] or
/// [`load_wreck`]).
pub fn parse_wreck(text: &str) -> Result<WreckScenario, ScenarioError> {
    parse_wreck_in(text, None)
}

/// Parses and validates a wreck file from TOML text, resolving a `[constants] file` against
/// `base_dir` (the wreck file's directory); errors in the included file are reported at
/// `constants.file` with the file's own key path nested.
pub fn parse_wreck_in(text: &str, base_dir: Option<&Path>) -> Result<WreckScenario, ScenarioError> {
    let t: WreckToml = from_toml_str(text)?;
    let included = ConstantsToml::load_optional(t.constants.as_ref(), base_dir)?;
    t.to_wreck_with(included.as_ref())
}

/// Reads a wreck file and parses it with [`parse_wreck_in`], resolving a `[constants] file`
/// relative to the file's directory. Errors carry no file name: the caller adds it.
pub fn load_wreck(path: &Path) -> Result<WreckScenario, ScenarioError> {
    let text = read_text(path)?;
    parse_wreck_in(&text, Some(base_dir_of(path)))
}

// ---------------------------------------------------------------------------------------------
// The schema
// ---------------------------------------------------------------------------------------------

/// A whole wreck file, as written (before validation).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WreckToml {
    /// Optional title, for plot captions and the JSON outputs.
    pub title: Option<String>,
    /// `[constants]`: an included constants file whose `[bit]` and initial depth H0 become the
    /// defaults of `[bit]` and `entry.tvd_m`.
    pub constants: Option<ConstantsToml>,
    /// `[bit]`: as in run scenarios; absent keys take the included file's or V1's values.
    #[serde(default)]
    pub bit: BitToml,
    /// `[plate]`: the guiding plate, as in run scenarios.
    pub plate: PlateToml,
    /// `[soils.NAME]`: named user soils, as in run scenarios.
    #[serde(default)]
    pub soils: BTreeMap<String, SoilToml>,
    /// `[seabed]`: a uniform soil or layers, as in run scenarios; no geology changes.
    pub seabed: SeabedToml,
    /// `[hull]`: the hull's bottom across the crossing.
    pub hull: HullToml,
    /// `[entry]`: where and in which direction the bit starts.
    pub entry: EntryToml,
    /// `[exit]`: the exit target.
    pub exit: ExitToml,
    /// `[constraints]`: what a feasible bore must satisfy.
    pub constraints: ConstraintsToml,
    /// `[search]`: planner settings; absent keys take [`SearchOptions::default`].
    #[serde(default)]
    pub search: SearchToml,
    /// `[solver]`: steer-stage integration, as in run scenarios, but with an output interval
    /// of [`DEFAULT_OUTPUT_INTERVAL_S`] by default.
    #[serde(default)]
    pub solver: SolverToml,
    /// `[bore]`: station spacing along drill stages.
    #[serde(default)]
    pub bore: BoreToml,
}

/// How the hull's bottom is given (`hull.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HullKindToml {
    /// `"box"`: a flat bottom with bilge radii ([`HullProfile::boxed`]).
    Box,
    /// `"polyline"`: the `profile` points.
    Polyline,
}

/// `[hull]`: a box (`kind = "box"` with `centre_north_m`, `beam_m`, `keel_tvd_m`,
/// `bilge_radius_m`) or a polyline (`profile = [[north_m, bottom_tvd_m], ...]`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HullToml {
    /// `"box"` or `"polyline"`; default `"polyline"` when `profile` is given, else `"box"`.
    pub kind: Option<HullKindToml>,
    /// Box: north of the hull's centre line, m. Finite.
    pub centre_north_m: Option<f64>,
    /// Box: beam across the crossing, m. Finite, > 0.
    pub beam_m: Option<f64>,
    /// Box: TVD of the flat bottom (the keel) below the seabed, m. Finite (negative: the hull
    /// rests above the seabed).
    pub keel_tvd_m: Option<f64>,
    /// Box: bilge radius, m; the bottom rises by it at the sides. In [0, beam/2], default 0.
    pub bilge_radius_m: Option<f64>,
    /// Polyline: `[north_m, bottom_tvd_m]` points, north strictly increasing, at least two.
    /// There is no hull before the first north and after the last.
    pub profile: Option<Vec<Vec<f64>>>,
}

impl HullToml {
    /// Builds the profile; `path` is this table's key path.
    pub fn to_core(&self, path: &str) -> Result<HullProfile, ScenarioError> {
        let kind = self.kind.unwrap_or(if self.profile.is_some() {
            HullKindToml::Polyline
        } else {
            HullKindToml::Box
        });
        match kind {
            HullKindToml::Box => {
                if self.profile.is_some() {
                    return Err(ScenarioError::Conflict {
                        key_path: join(path, "profile"),
                        message: "a box hull is given by centre_north_m, beam_m, keel_tvd_m and \
                                  bilge_radius_m: remove `profile`, or set kind = \"polyline\""
                            .into(),
                    });
                }
                let need = |key: &str, v: Option<f64>| {
                    v.ok_or_else(|| ScenarioError::MissingKey {
                        key_path: join(path, key),
                    })
                };
                let centre = need("centre_north_m", self.centre_north_m)?;
                let beam = need("beam_m", self.beam_m)?;
                let keel = need("keel_tvd_m", self.keel_tvd_m)?;
                let bilge = self.bilge_radius_m.unwrap_or(0.0);
                check(
                    centre.is_finite(),
                    path,
                    "centre_north_m",
                    centre,
                    "a finite north",
                )?;
                check(
                    beam.is_finite() && beam > 0.0,
                    path,
                    "beam_m",
                    beam,
                    "a finite beam > 0 m",
                )?;
                check(
                    keel.is_finite(),
                    path,
                    "keel_tvd_m",
                    keel,
                    "a finite depth (m below the seabed)",
                )?;
                check(
                    bilge.is_finite() && bilge >= 0.0 && bilge <= 0.5 * beam,
                    path,
                    "bilge_radius_m",
                    bilge,
                    &format!("a radius in [0, beam_m / 2] = [0, {}] m", 0.5 * beam),
                )?;
                Ok(HullProfile::boxed(centre, beam, keel, bilge))
            }
            HullKindToml::Polyline => {
                for (key, given) in [
                    ("centre_north_m", self.centre_north_m.is_some()),
                    ("beam_m", self.beam_m.is_some()),
                    ("keel_tvd_m", self.keel_tvd_m.is_some()),
                    ("bilge_radius_m", self.bilge_radius_m.is_some()),
                ] {
                    if given {
                        return Err(ScenarioError::Conflict {
                            key_path: join(path, key),
                            message: "a polyline hull is given by `profile` only: remove this \
                                      key, or set kind = \"box\""
                                .into(),
                        });
                    }
                }
                let pp = join(path, "profile");
                let pts = self
                    .profile
                    .as_deref()
                    .ok_or_else(|| ScenarioError::MissingKey {
                        key_path: pp.clone(),
                    })?;
                if pts.len() < 2 {
                    return Err(ScenarioError::Conflict {
                        key_path: pp,
                        message: format!(
                            "{} point(s) given: a profile needs at least two [north_m, \
                             bottom_tvd_m] points",
                            pts.len()
                        ),
                    });
                }
                let mut last = f64::NEG_INFINITY;
                let mut points = Vec::with_capacity(pts.len());
                for (i, pt) in pts.iter().enumerate() {
                    let at = format!("{pp}[{i}]");
                    let &[north, bottom] = pt.as_slice() else {
                        return Err(ScenarioError::Conflict {
                            key_path: at,
                            message: format!(
                                "{} number(s) given: a point is [north_m, bottom_tvd_m]",
                                pt.len()
                            ),
                        });
                    };
                    let expected = if i == 0 {
                        "a finite north".to_owned()
                    } else {
                        format!(
                            "a finite north > the previous point's {last} m (strictly increasing)"
                        )
                    };
                    check(
                        north.is_finite() && north > last,
                        &at,
                        "north_m",
                        north,
                        &expected,
                    )?;
                    check(
                        bottom.is_finite(),
                        &at,
                        "bottom_tvd_m",
                        bottom,
                        "a finite depth (m below the seabed)",
                    )?;
                    last = north;
                    points.push((north, bottom));
                }
                Ok(HullProfile { points })
            }
        }
    }
}

/// `[entry]`: the start of the bore (the position of G and the bit's direction).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntryToml {
    /// North, m. Finite; default 0.
    pub north_m: Option<f64>,
    /// East, m. Finite; default 0.
    pub east_m: Option<f64>,
    /// TVD of G below the seabed, m. Finite, ≥ 0; default the included constants file's
    /// initial depth H0, else 1 m (the paper's H0).
    pub tvd_m: Option<f64>,
    /// Inclination, degrees: 0 is vertically down, 90 horizontal. Required, in [0, 180].
    pub inclination_deg: f64,
    /// Azimuth, degrees from north, clockwise. Finite; default 0 (the crossing runs along
    /// +north).
    pub azimuth_deg: Option<f64>,
}

/// How the exit is judged (`exit.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ExitKindToml {
    /// `"seabed"` (the default): the bore ends where it returns to the seabed after the hull.
    Seabed,
    /// `"pit"`: an exit pit below the seabed, reached within the tolerance in 3D.
    Pit,
}

/// `[exit]`: the exit target and how close the bore must come out to it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExitToml {
    /// `"seabed"` (default) or `"pit"`.
    pub kind: Option<ExitKindToml>,
    /// North, m. Required, finite, beyond the hull.
    pub north_m: f64,
    /// East, m. Finite; default 0.
    pub east_m: Option<f64>,
    /// TVD below the seabed, m: a seabed exit is at 0 (the default); a pit needs it, > 0.
    pub tvd_m: Option<f64>,
    /// The largest exit miss, m: horizontal from the exit point (seabed), or 3D from the
    /// bore's end (pit). Required, finite, > 0.
    pub tolerance_m: f64,
}

/// `[constraints]`: what a feasible bore must satisfy.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstraintsToml {
    /// Required clearance between the bore and the hull's bottom, m. Required, finite, ≥ 0.
    pub clearance_m: f64,
    /// Minimum bend radius of the wire, m. Required, finite, > 0.
    pub min_bend_radius_m: f64,
    /// Length over which the bend radius is measured, m. Finite, > 0; default
    /// [`DEFAULT_BEND_WINDOW_M`].
    pub bend_window_m: Option<f64>,
    /// Largest number of stages (steer and drill). Required, an integer in [1, 1000].
    pub max_stages: i64,
    /// Smallest propulsion of a steer stage, N. Required, finite, > 0.
    pub propulsion_min_n: f64,
    /// Largest propulsion of a steer stage, N. Required, finite, ≥ `propulsion_min_n`.
    pub propulsion_max_n: f64,
}

/// `[search]`: planner settings, every key optional ([`SearchOptions::default`]).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchToml {
    /// Propulsion levels of the planner's response table, an integer in [1, 64]. Default 6.
    pub propulsion_levels: Option<i64>,
    /// Number of drill spacings tried between steer stages, an integer in [1, 32]: the
    /// bend-limited minimum times `spacing_growth^k`, k = 0..levels. Default 3.
    pub spacing_levels: Option<i64>,
    /// Ratio between successive spacings, finite, > 1. Default 1.5.
    pub spacing_growth: Option<f64>,
    /// Largest number of drop stages, an integer in [0, 10]. Default 3.
    pub max_drops: Option<i64>,
    /// Sampling step of the clearance check along straight segments, m. Finite, > 0;
    /// default 0.1 m.
    pub clearance_step_m: Option<f64>,
    /// Deepest TVD the search explores, m (> 0). Default: 2 × (deepest hull bottom +
    /// clearance) + 2 m.
    pub max_depth_m: Option<f64>,
}

impl SearchToml {
    /// Fills absent keys from [`SearchOptions::default`] and checks the ranges.
    pub fn to_core(&self, path: &str) -> Result<SearchOptions, ScenarioError> {
        let d = SearchOptions::default();
        let propulsion_levels = int_in(
            self.propulsion_levels,
            d.propulsion_levels,
            1,
            64,
            path,
            "propulsion_levels",
        )?;
        let max_drops = int_in(self.max_drops, d.max_drops, 0, 10, path, "max_drops")?;
        let spacing_levels = int_in(
            self.spacing_levels,
            d.spacing_levels,
            1,
            32,
            path,
            "spacing_levels",
        )?;
        let spacing_growth = self.spacing_growth.unwrap_or(d.spacing_growth);
        check(
            spacing_growth.is_finite() && spacing_growth > 1.0,
            path,
            "spacing_growth",
            spacing_growth,
            "a finite ratio > 1 between successive spacings",
        )?;
        let step = self.clearance_step_m.unwrap_or(d.clearance_step_m);
        check(
            step.is_finite() && step > 0.0,
            path,
            "clearance_step_m",
            step,
            "a finite step > 0 m",
        )?;
        Ok(SearchOptions {
            propulsion_levels,
            spacing_levels,
            spacing_growth,
            max_drops,
            clearance_step_m: step,
            max_depth_m: self.max_depth_m,
        })
    }
}

/// `[bore]`: how the bore is recorded.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoreToml {
    /// Largest station spacing along drill stages, m. Finite, > 0; default
    /// [`DEFAULT_DRILL_STATION_SPACING_M`].
    pub drill_station_spacing_m: Option<f64>,
}

impl WreckToml {
    /// Validates every table and builds the [`WreckScenario`]; ends with
    /// [`WreckSpec::validate`]. Pure; `included` is the already-read `constants.file`, and
    /// must be given exactly when the file has a `[constants]` table.
    pub fn to_wreck_with(
        &self,
        included: Option<&PaperConstants>,
    ) -> Result<WreckScenario, ScenarioError> {
        let (bit_defaults, depth_default) = match (&self.constants, included) {
            (None, None) => (BitConstants::V1, DEFAULT_INITIAL_DEPTH_M),
            (Some(c), Some(pc)) => c.defaults(pc, "constants")?,
            (Some(_), None) => {
                return Err(ScenarioError::Conflict {
                    key_path: "constants.file".into(),
                    message: "a constants file is included, which needs the wreck file's path \
                              to resolve it: load the file from disk (load_wreck or \
                              parse_wreck_in with a base directory)"
                        .into(),
                })
            }
            (None, Some(_)) => {
                return Err(ScenarioError::Conflict {
                    key_path: "constants".into(),
                    message: "included constants were given for a wreck file without a \
                              [constants] table"
                        .into(),
                })
            }
        };
        let plate = self.plate.to_core("plate")?;
        let constants = self.bit.to_core_over(&bit_defaults, "bit")?;
        let soils = Soils::from_toml(&self.soils, "soils")?;
        if !self.seabed.geology_change.is_empty() {
            return Err(ScenarioError::Conflict {
                key_path: "seabed.geology_change".into(),
                message: "a bore's seabed does not change in time: geology changes belong to \
                          single-stage run scenarios; give the layers the bore passes through \
                          instead"
                    .into(),
            });
        }
        let seabed = self.seabed.to_core("seabed", &soils)?;
        let solver = self.solver_with_default().to_core("solver")?;
        let hull = self.hull.to_core("hull")?;

        let e = &self.entry;
        let entry_north = e.north_m.unwrap_or(0.0);
        let entry_east = e.east_m.unwrap_or(0.0);
        let entry_tvd = e.tvd_m.unwrap_or(depth_default);
        let azimuth = e.azimuth_deg.unwrap_or(0.0);
        check(
            entry_north.is_finite(),
            "entry",
            "north_m",
            entry_north,
            "a finite north",
        )?;
        check(
            entry_east.is_finite(),
            "entry",
            "east_m",
            entry_east,
            "a finite east",
        )?;
        check(
            entry_tvd.is_finite() && entry_tvd >= 0.0,
            "entry",
            "tvd_m",
            entry_tvd,
            "a finite depth >= 0 m below the seabed",
        )?;
        check(
            e.inclination_deg.is_finite() && (0.0..=180.0).contains(&e.inclination_deg),
            "entry",
            "inclination_deg",
            e.inclination_deg,
            "an inclination in [0, 180] degrees (0 vertically down, 90 horizontal)",
        )?;
        check(
            azimuth.is_finite(),
            "entry",
            "azimuth_deg",
            azimuth,
            "a finite azimuth",
        )?;

        let x = &self.exit;
        let exit_east = x.east_m.unwrap_or(0.0);
        let exit_kind = match x.kind.unwrap_or(ExitKindToml::Seabed) {
            ExitKindToml::Seabed => ExitKind::Seabed,
            ExitKindToml::Pit => ExitKind::Pit,
        };
        let exit_tvd = match (exit_kind, x.tvd_m) {
            (ExitKind::Seabed, None) => 0.0,
            (ExitKind::Seabed, Some(z)) => {
                if z != 0.0 {
                    return Err(ScenarioError::OutOfRange {
                        key_path: "exit.tvd_m".into(),
                        value: z.to_string(),
                        expected: "0 for a seabed exit (the wire comes out where the bore \
                                   returns to the seabed): remove the key, or declare an exit \
                                   pit with kind = \"pit\""
                            .into(),
                    });
                }
                0.0
            }
            (ExitKind::Pit, None) => {
                return Err(ScenarioError::MissingKey {
                    key_path: "exit.tvd_m".into(),
                })
            }
            (ExitKind::Pit, Some(z)) => {
                check(
                    z.is_finite() && z > 0.0,
                    "exit",
                    "tvd_m",
                    z,
                    "a finite depth > 0 m below the seabed (an exit pit)",
                )?;
                z
            }
        };
        check(
            x.north_m.is_finite(),
            "exit",
            "north_m",
            x.north_m,
            "a finite north",
        )?;
        check(
            exit_east.is_finite(),
            "exit",
            "east_m",
            exit_east,
            "a finite east",
        )?;
        check(
            x.tolerance_m.is_finite() && x.tolerance_m > 0.0,
            "exit",
            "tolerance_m",
            x.tolerance_m,
            "a finite tolerance > 0 m",
        )?;

        let (hull_start, hull_end) = hull.extent();
        if entry_north >= hull_start {
            return Err(ScenarioError::OutOfRange {
                key_path: "entry.north_m".into(),
                value: entry_north.to_string(),
                expected: format!(
                    "a north before the hull, which starts at north {hull_start} m (the \
                     crossing runs along +north from the entry)"
                ),
            });
        }
        if x.north_m <= hull_end {
            return Err(ScenarioError::OutOfRange {
                key_path: "exit.north_m".into(),
                value: x.north_m.to_string(),
                expected: format!(
                    "a north beyond the hull, which ends at north {hull_end} m (the crossing \
                     runs along +north from the entry)"
                ),
            });
        }

        let c = &self.constraints;
        let p = "constraints";
        check(
            c.clearance_m.is_finite() && c.clearance_m >= 0.0,
            p,
            "clearance_m",
            c.clearance_m,
            "a finite clearance >= 0 m",
        )?;
        check(
            c.min_bend_radius_m.is_finite() && c.min_bend_radius_m > 0.0,
            p,
            "min_bend_radius_m",
            c.min_bend_radius_m,
            "a finite radius > 0 m",
        )?;
        let window = c.bend_window_m.unwrap_or(DEFAULT_BEND_WINDOW_M);
        check(
            window.is_finite() && window > 0.0,
            p,
            "bend_window_m",
            window,
            "a finite length > 0 m",
        )?;
        let max_stages = int_in(Some(c.max_stages), 0, 1, 1000, p, "max_stages")?;
        check(
            c.propulsion_min_n.is_finite() && c.propulsion_min_n > 0.0,
            p,
            "propulsion_min_n",
            c.propulsion_min_n,
            "a finite propulsion > 0 N",
        )?;
        check(
            c.propulsion_max_n.is_finite() && c.propulsion_max_n >= c.propulsion_min_n,
            p,
            "propulsion_max_n",
            c.propulsion_max_n,
            &format!(
                "a finite propulsion >= propulsion_min_n = {} N",
                c.propulsion_min_n
            ),
        )?;
        let search = self.search.to_core("search")?;
        let spacing = self
            .bore
            .drill_station_spacing_m
            .unwrap_or(DEFAULT_DRILL_STATION_SPACING_M);
        check(
            spacing.is_finite() && spacing > 0.0,
            "bore",
            "drill_station_spacing_m",
            spacing,
            "a finite spacing > 0 m",
        )?;

        let spec = WreckSpec {
            bore: BoreSpec {
                constants,
                plate,
                layers: seabed.layers,
                entry_m: Position {
                    north_m: entry_north,
                    east_m: entry_east,
                    tvd_m: entry_tvd,
                }
                .into(),
                entry_inc_rad: e.inclination_deg.to_radians(),
                entry_azi_rad: azimuth.to_radians(),
                solver,
                drill_station_spacing_m: spacing,
            },
            hull,
            exit_m: Position {
                north_m: x.north_m,
                east_m: exit_east,
                tvd_m: exit_tvd,
            }
            .into(),
            exit_tolerance_m: x.tolerance_m,
            exit_kind,
            clearance_m: c.clearance_m,
            min_bend_radius_m: c.min_bend_radius_m,
            bend_window_m: window,
            max_stages,
            propulsion_min_n: c.propulsion_min_n,
            propulsion_max_n: c.propulsion_max_n,
            search,
        };
        spec.validate()?;
        Ok(WreckScenario {
            title: self.title.clone(),
            spec,
            layer_labels: layer_labels(&self.seabed),
        })
    }

    /// `[solver]` with the wreck default of the output interval filled in.
    fn solver_with_default(&self) -> SolverToml {
        let mut s = self.solver.clone();
        if s.output_interval_s.is_none() {
            s.output_interval_s = Some(OutputIntervalToml::Every(DEFAULT_OUTPUT_INTERVAL_S));
        }
        s
    }
}

fn layer_labels(seabed: &SeabedToml) -> Vec<String> {
    let name = |s: &SoilRef| match s {
        SoilRef::Name(n) => n.clone(),
        SoilRef::Inline(_) => "inline soil".to_owned(),
    };
    match (&seabed.soil, &seabed.layers) {
        (Some(s), _) => vec![name(s)],
        (None, Some(layers)) => layers.iter().map(|l| name(&l.soil)).collect(),
        (None, None) => vec![],
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_owned()
    } else {
        format!("{path}.{key}")
    }
}

fn check(ok: bool, path: &str, key: &str, value: f64, expected: &str) -> Result<(), ScenarioError> {
    if ok {
        Ok(())
    } else {
        Err(ScenarioError::out_of_range(
            join(path, key),
            value,
            expected,
        ))
    }
}

/// An optional integer key in [lo, hi], or `default`.
fn int_in(
    v: Option<i64>,
    default: usize,
    lo: i64,
    hi: i64,
    path: &str,
    key: &str,
) -> Result<usize, ScenarioError> {
    match v {
        None => Ok(default),
        Some(n) if (lo..=hi).contains(&n) => Ok(n as usize),
        Some(n) => Err(ScenarioError::OutOfRange {
            key_path: join(path, key),
            value: n.to_string(),
            expected: format!("an integer in [{lo}, {hi}]"),
        }),
    }
}

// ---------------------------------------------------------------------------------------------
// Schedule CSV
// ---------------------------------------------------------------------------------------------

/// Why a schedule CSV was rejected. Errors in a row name the row (1-based, header excluded),
/// its line in the file and the column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScheduleError {
    /// The text is not well-formed CSV (e.g. a row with a different number of fields).
    #[error("line {line}: {message}")]
    Malformed {
        /// 1-based line of the fault.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// The header names a column the schedule does not have.
    #[error("header: unknown column `{column}` (expected columns: {})", SCHEDULE_COLUMNS.join(", "))]
    UnknownColumn {
        /// The unknown column.
        column: String,
    },
    /// The header lacks a required column, or names one twice.
    #[error("header: {message}")]
    Header {
        /// What is wrong.
        message: String,
    },
    /// A field with a bad value.
    #[error("row {row} (line {line}), column {column} = \"{value}\": expected {expected}")]
    Field {
        /// 1-based data row (stage `row - 1`).
        row: usize,
        /// 1-based line in the file.
        line: u64,
        /// The column.
        column: &'static str,
        /// The field as written.
        value: String,
        /// What was expected.
        expected: String,
    },
}

impl ScheduleError {
    /// The 1-based data row of a field error.
    pub fn row(&self) -> Option<usize> {
        match self {
            Self::Field { row, .. } => Some(*row),
            _ => None,
        }
    }

    /// The column of a field error (or the unknown column).
    pub fn column(&self) -> Option<&str> {
        match self {
            Self::Field { column, .. } => Some(column),
            Self::UnknownColumn { column } => Some(column),
            _ => None,
        }
    }
}

/// Renders `schedule.csv`: one row per stage with [`SCHEDULE_COLUMNS`], from the stage records
/// of a run. Floats use Rust's shortest round-trip formatting, so [`parse_schedule`] gives the
/// schedule back bit for bit; fields that do not apply to a stage's kind are empty.
pub fn schedule_csv(records: &[StageRecord]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(SCHEDULE_COLUMNS)?;
    for r in records {
        let (kind, tf, f, len) = match r.stage {
            BoreStage::Steer {
                toolface_rad,
                propulsion_n,
            } => (
                "steer",
                num(toolface_rad.to_degrees()),
                num(propulsion_n),
                String::new(),
            ),
            BoreStage::Drill { length_m } => ("drill", String::new(), String::new(), num(length_m)),
        };
        let nums = [r.md_start_m, r.md_end_m, r.deflection_rad.to_degrees()];
        finite_or_bail(&nums, "schedule row", r.index)?;
        w.write_record([
            r.index.to_string(),
            kind.to_owned(),
            tf,
            f,
            len,
            num(r.md_start_m),
            num(r.md_end_m),
            num(r.deflection_rad.to_degrees()),
        ])?;
    }
    w.into_inner().context("flushing schedule CSV")
}

/// Parses a schedule CSV (the format of [`schedule_csv`]).
///
/// The columns `kind` (`steer` or `drill`), `toolface_deg`, `propulsion_n` and
/// `drill_length_m` are required; `index`, `md_start_m`, `md_end_m` and `deflection_deg` may be
/// left out. A steer row needs `toolface_deg` and `propulsion_n` and an empty
/// `drill_length_m`; a drill row the reverse. `index`, where given, must count the rows from 0.
/// The MD and deflection columns are results of a simulation, not inputs: where given they
/// must be numbers, and are otherwise ignored. Fields are trimmed; lines starting with `#` are
/// comments. Column order is free.
///
/// ```
/// use mudpen::wreck::{parse_schedule, ScheduleError};
/// let s = parse_schedule("kind,toolface_deg,propulsion_n,drill_length_m\nsteer,180,3000,\ndrill,,,4.5\n").unwrap();
/// assert_eq!(s.len(), 2);
/// let e = parse_schedule("kind,toolface_deg,propulsion_n,drill_length_m\ndrill,,,-1\n").unwrap_err();
/// assert_eq!((e.row(), e.column()), (Some(1), Some("drill_length_m")));
/// ```
pub fn parse_schedule(text: &str) -> Result<Vec<BoreStage>, ScheduleError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let malformed = |e: csv::Error| ScheduleError::Malformed {
        line: e.position().map_or(1, |p| p.line()),
        message: match e.kind() {
            csv::ErrorKind::UnequalLengths {
                expected_len, len, ..
            } => format!("{len} field(s), but the header has {expected_len}"),
            _ => e.to_string(),
        },
    };
    let header = rdr.headers().map_err(malformed)?.clone();
    let mut col: [Option<usize>; 8] = [None; 8];
    for (i, name) in header.iter().enumerate() {
        let Some(k) = SCHEDULE_COLUMNS.iter().position(|c| *c == name) else {
            return Err(ScheduleError::UnknownColumn {
                column: name.to_owned(),
            });
        };
        if col[k].is_some() {
            return Err(ScheduleError::Header {
                message: format!("column `{name}` appears twice"),
            });
        }
        col[k] = Some(i);
    }
    for k in 1..=4 {
        if col[k].is_none() {
            return Err(ScheduleError::Header {
                message: format!(
                    "missing column `{}` (required: kind, toolface_deg, propulsion_n, drill_length_m)",
                    SCHEDULE_COLUMNS[k]
                ),
            });
        }
    }
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(malformed)?;
        let row = i + 1;
        let line = rec.position().map_or(row as u64 + 1, |p| p.line());
        let field = |k: usize| col[k].and_then(|c| rec.get(c)).unwrap_or("");
        let bad = |k: usize, expected: String| ScheduleError::Field {
            row,
            line,
            column: SCHEDULE_COLUMNS[k],
            value: field(k).to_owned(),
            expected,
        };
        let number = |k: usize| -> Result<Option<f64>, ScheduleError> {
            let s = field(k);
            if s.is_empty() {
                return Ok(None);
            }
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(bad(k, "a finite number".into())),
            }
        };
        if col[0].is_some() && !field(0).is_empty() && field(0) != i.to_string() {
            return Err(bad(
                0,
                format!("{i}: rows count the stages from 0, in order"),
            ));
        }
        for k in 5..=7 {
            number(k)?;
        }
        let stage = match field(1) {
            "steer" => {
                let tf = number(2)?
                    .ok_or_else(|| bad(2, "a toolface in degrees for a steer stage".into()))?;
                let f = number(3)?
                    .ok_or_else(|| bad(3, "a propulsion in N for a steer stage".into()))?;
                if f < 0.0 {
                    return Err(bad(3, "a propulsion >= 0 N".into()));
                }
                if !field(4).is_empty() {
                    return Err(bad(
                        4,
                        "an empty field: a steer stage has no drill length".into(),
                    ));
                }
                BoreStage::Steer {
                    toolface_rad: tf.to_radians(),
                    propulsion_n: f,
                }
            }
            "drill" => {
                let len =
                    number(4)?.ok_or_else(|| bad(4, "a length in m for a drill stage".into()))?;
                if len < 0.0 {
                    return Err(bad(4, "a length >= 0 m".into()));
                }
                for k in [2, 3] {
                    if !field(k).is_empty() {
                        return Err(bad(
                            k,
                            "an empty field: a drill stage has no toolface or propulsion".into(),
                        ));
                    }
                }
                BoreStage::Drill { length_m: len }
            }
            _ => return Err(bad(1, "\"steer\" or \"drill\"".into())),
        };
        out.push(stage);
    }
    Ok(out)
}

/// Reads and parses a schedule file; errors name the file, the row and the column.
pub fn load_schedule(path: &Path) -> Result<Vec<BoreStage>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    parse_schedule(&text).with_context(|| path.display().to_string())
}

// ---------------------------------------------------------------------------------------------
// Assessing a bore against the constraints
// ---------------------------------------------------------------------------------------------

/// Simulates `schedule` for `w` with dense stations and assesses it. Pure: no I/O.
pub fn replay(w: &WreckSpec, schedule: &[BoreStage]) -> Result<BoreReport, StageError> {
    let run = run_bore(&w.bore, schedule, Detail::Stations)?;
    Ok(BoreReport::assess(w, schedule.to_vec(), run))
}

// ---------------------------------------------------------------------------------------------
// Output files
// ---------------------------------------------------------------------------------------------

fn num(v: f64) -> String {
    format!("{v}")
}

fn finite_or_bail(nums: &[f64], what: &str, index: usize) -> Result<()> {
    if let Some(v) = nums.iter().find(|v| !v.is_finite()) {
        anyhow::bail!("non-finite value {v} in {what} {index}: refusing to write it");
    }
    Ok(())
}

/// Renders `path.csv`: one row per station with [`PATH_COLUMNS`]; inc/azi are those of the
/// station's path tangent, `kind` is `entry`, `drill`, `steer` or `kink` (the tangent jump at
/// a steer stage's start or end, at the MD of the row before).
pub fn path_csv(stations: &[BoreStation]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(PATH_COLUMNS)?;
    for (i, s) in stations.iter().enumerate() {
        let (inc, azi) = survey::inc_azi(&s.tangent);
        let p = s.position_m;
        let nums = [s.md_m, p.x, p.y, p.z, inc.to_degrees(), azi.to_degrees()];
        finite_or_bail(&nums, "station", i)?;
        let mut rec: Vec<String> = nums.iter().map(|v| num(*v)).collect();
        rec.push(s.stage.to_string());
        rec.push(station_kind(s.kind).to_owned());
        w.write_record(&rec)?;
    }
    w.into_inner().context("flushing path CSV")
}

fn station_kind(k: StationKind) -> &'static str {
    match k {
        StationKind::Entry => "entry",
        StationKind::Drill => "drill",
        StationKind::Steer => "steer",
        StationKind::Kink => "kink",
    }
}

/// The survey of a bore: one [`Station`] per bore station (MD and the path tangent's
/// inclination and azimuth).
pub fn survey_stations(stations: &[BoreStation]) -> Vec<Station> {
    stations
        .iter()
        .map(|s| {
            let (inc_rad, azi_rad) = survey::inc_azi(&s.tangent);
            Station {
                md_m: s.md_m,
                inc_rad,
                azi_rad,
            }
        })
        .collect()
}

/// Renders `survey.csv`: one row per station with [`SURVEY_COLUMNS`]. `dls_deg_30m` and
/// `toolface_deg` are those of the course ending at the station ([`survey::dls_deg_per_30m`],
/// [`survey::toolface_rad`]); a zero course length (the first station, and the tangent jumps
/// at steer-stage starts and ends) has DLS 0, an empty toolface and its tangent jump in
/// `kink_deg` (0 elsewhere). A straight course has an empty toolface.
pub fn survey_csv(stations: &[BoreStation]) -> Result<Vec<u8>> {
    let survey = survey_stations(stations);
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(SURVEY_COLUMNS)?;
    for (i, s) in survey.iter().enumerate() {
        let (dls, tf, kink) = match i.checked_sub(1).map(|j| &survey[j]) {
            None => (0.0, None, 0.0),
            Some(prev) if s.md_m == prev.md_m => {
                (0.0, None, survey::dogleg_rad(prev, s).to_degrees())
            }
            Some(prev) => (
                survey::dls_deg_per_30m(prev, s),
                survey::toolface_rad(prev, s).map(f64::to_degrees),
                0.0,
            ),
        };
        let nums = [
            s.md_m,
            s.inc_rad.to_degrees(),
            s.azi_rad.to_degrees(),
            dls,
            tf.unwrap_or(0.0),
            kink,
        ];
        finite_or_bail(&nums, "station", i)?;
        w.write_record([
            num(nums[0]),
            num(nums[1]),
            num(nums[2]),
            num(dls),
            tf.map(num).unwrap_or_default(),
            num(kink),
        ])?;
    }
    w.into_inner().context("flushing survey CSV")
}

/// Renders `hull.csv`: the hull profile's points with [`HULL_COLUMNS`].
pub fn hull_csv(hull: &HullProfile) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(HULL_COLUMNS)?;
    for (i, (n, z)) in hull.points.iter().enumerate() {
        finite_or_bail(&[*n, *z], "hull point", i)?;
        w.write_record([num(*n), num(*z)])?;
    }
    w.into_inner().context("flushing hull CSV")
}

/// The content of `plan.json` and `bore.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultJson {
    /// `"plan"` or `"bore"`.
    pub command: &'static str,
    /// The wreck file's title.
    pub title: Option<String>,
    /// Whether every constraint holds.
    pub feasible: bool,
    /// Why, with margins.
    pub reason: String,
    /// Number of stages of the schedule.
    pub stages: usize,
    /// Bore length (final MD), m.
    pub bore_length_m: f64,
    /// Required clearance, m.
    pub clearance_required_m: f64,
    /// Smallest clearance under the hull, m; `null` if the bore never passes under it.
    pub clearance_min_m: Option<f64>,
    /// Distance from the bore's end to the exit target, m.
    pub exit_error_m: f64,
    /// Exit tolerance, m.
    pub exit_tolerance_m: f64,
    /// Largest dogleg severity of the bit axis over the bend window, °/30 m.
    pub max_dls_deg_30m: f64,
    /// Minimum bend radius allowed, m.
    pub min_bend_radius_m: f64,
    /// The bend radius the bore needs, m; `null` for a straight bore.
    pub tightest_radius_m: Option<f64>,
    /// Bend window, m.
    pub bend_window_m: f64,
    /// Largest number of stages allowed.
    pub max_stages: usize,
    /// The bore's end, (north, east, TVD) m.
    pub end_position_m: [f64; 3],
    /// The exit target, (north, east, TVD) m.
    pub exit_target_m: [f64; 3],
    /// `"seabed"` or `"pit"`.
    pub exit_kind: &'static str,
    /// The exit point: where the bore returned to the seabed after the hull (seabed exit), or
    /// the bore's end (pit); `null` when a seabed exit was not reached.
    pub exit_point_m: Option<[f64; 3]>,
    /// Whether the bore reached the seabed (end reason `surfaced` of its last stage).
    pub surfaced: bool,
    /// Where it reached the seabed; `null` if it did not.
    pub surfacing_point_m: Option<[f64; 3]>,
    /// Where the smallest clearance is; `null` if the bore never passes under the hull.
    pub clearance_min_at_m: Option<[f64; 3]>,
    /// The constraint with the smallest relative margin: `clearance`, `bend radius` or `exit`.
    pub binding_constraint: String,
    /// Its relative margin (negative: violated).
    pub binding_margin: f64,
    /// Steer stages of the schedule.
    pub steer_stages: usize,
    /// `plan.json` only: the certificate (bounds that hold for every schedule).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bounds: Option<BoundsJson>,
    /// Candidate schedules the planner simulated (`plan.json` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub candidates: Option<usize>,
    /// Wall-clock planning time, s (`plan.json` only; not reproducible).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub planning_time_s: Option<f64>,
}

/// The certificate in `plan.json` (`mudpen_core::planner::Bounds`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoundsJson {
    /// Which bound rules the wreck out: `geometry`, `dynamics`, `stage_count` or `none`.
    pub binding: &'static str,
    /// Bound: every bore in a vertical plane needs a bend radius of at most this, m; `null`
    /// when no bend is needed.
    pub geometric_radius_m: Option<f64>,
    /// Bound: the change of dip any bore needs, °.
    pub turn_needed_deg: f64,
    /// The largest deflection of one steer within the bend and propulsion limits, °.
    pub steer_max_deg: f64,
    /// Bound: the fewest steer stages of any feasible schedule.
    pub steers_lower_bound: usize,
    /// The plan's steer stages minus that bound.
    pub steers_above_bound: i64,
    /// The capacity of the dynamics: `[depth_m, max_deflection_down_deg,
    /// max_deflection_up_deg, max_deflection_per_m_deg]` rows.
    pub capacity: Vec<[f64; 4]>,
    /// The certificate in words.
    pub text: String,
}

impl BoundsJson {
    /// The certificate of a plan.
    pub fn from_plan(w: &WreckSpec, p: &Plan) -> Self {
        let b = &p.bounds;
        let steers = mudpen_core::planner::search::steers(&p.report.schedule);
        Self {
            binding: b.binding.name(),
            geometric_radius_m: Some(b.geometric_radius_m).filter(|v| v.is_finite()),
            turn_needed_deg: b.turn_needed_rad.to_degrees(),
            steer_max_deg: b.steer_max_rad.to_degrees(),
            steers_lower_bound: b.steers_lower_bound,
            steers_above_bound: steers as i64 - b.steers_lower_bound.min(i64::MAX as usize) as i64,
            capacity: b
                .capacity
                .iter()
                .map(|r| {
                    [
                        r.depth_m,
                        r.max_deflection_down_rad.to_degrees(),
                        r.max_deflection_up_rad.to_degrees(),
                        r.max_deflection_per_m.to_degrees(),
                    ]
                })
                .collect(),
            text: b.text(w),
        }
    }
}

impl ResultJson {
    /// The measures of a report.
    pub fn from_report(
        command: &'static str,
        title: Option<String>,
        w: &WreckSpec,
        r: &BoreReport,
    ) -> Self {
        let e = r.run.end.position_m;
        Self {
            command,
            title,
            feasible: r.feasible,
            reason: r.reason.clone(),
            stages: r.schedule.len(),
            bore_length_m: r.bore_length_m,
            clearance_required_m: w.clearance_m,
            clearance_min_m: r.clearance_min_m,
            exit_error_m: r.exit_error_m,
            exit_tolerance_m: w.exit_tolerance_m,
            max_dls_deg_30m: r.max_dls_deg_30m,
            min_bend_radius_m: w.min_bend_radius_m,
            tightest_radius_m: Some(r.tightest_radius_m).filter(|v| v.is_finite()),
            bend_window_m: w.bend_window_m,
            max_stages: w.max_stages,
            end_position_m: [e.x, e.y, e.z],
            exit_target_m: [w.exit_m.x, w.exit_m.y, w.exit_m.z],
            exit_kind: match w.exit_kind {
                ExitKind::Seabed => "seabed",
                ExitKind::Pit => "pit",
            },
            exit_point_m: r.exit_point_m.map(|p| [p.x, p.y, p.z]),
            surfaced: r.surfaced.is_some(),
            surfacing_point_m: r
                .surfaced
                .map(|s| [s.position_m.x, s.position_m.y, s.position_m.z]),
            clearance_min_at_m: r.clearance_min_at_m.map(|p| [p.x, p.y, p.z]),
            binding_constraint: r.binding.0.clone(),
            binding_margin: r.binding.1,
            steer_stages: mudpen_core::planner::search::steers(&r.schedule),
            bounds: None,
            candidates: None,
            planning_time_s: None,
        }
    }

    /// Pretty JSON; refuses non-finite numbers (which serde_json would write as `null`) in
    /// every key but the optional ones.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        const NULLABLE: [&str; 6] = [
            "title",
            "clearance_min_m",
            "tightest_radius_m",
            "exit_point_m",
            "surfacing_point_m",
            "clearance_min_at_m",
        ];
        let v = serde_json::to_value(self)?;
        if let serde_json::Value::Object(map) = &v {
            for (k, child) in map {
                let bad_number = child.is_null() && !NULLABLE.contains(&k.as_str());
                let bad_item = child
                    .as_array()
                    .is_some_and(|a| a.iter().any(serde_json::Value::is_null));
                if bad_number || bad_item {
                    anyhow::bail!("non-finite number at {k}: refusing to write it");
                }
            }
        }
        let mut out = serde_json::to_vec_pretty(&v)?;
        out.push(b'\n');
        Ok(out)
    }
}

/// Every output file of a plan or a bore, rendered in memory before anything is written.
pub struct WreckFiles {
    /// (relative path, contents), in write order.
    pub files: Vec<(String, Vec<u8>)>,
}

impl WreckFiles {
    /// Renders `<json_name>`, `schedule.csv`, `path.csv`, `survey.csv`, `hull.csv` and, with
    /// `plots`, `plots/profile.svg` and `plots/plan_view.svg`.
    pub fn render(
        json_name: &str,
        json: &ResultJson,
        w: &WreckScenario,
        run: &BoreRun,
        plots: bool,
    ) -> Result<Self> {
        let mut files = vec![
            (json_name.to_owned(), json.to_bytes()?),
            ("schedule.csv".to_owned(), schedule_csv(&run.stages)?),
            ("path.csv".to_owned(), path_csv(&run.stations)?),
            ("survey.csv".to_owned(), survey_csv(&run.stations)?),
            ("hull.csv".to_owned(), hull_csv(&w.spec.hull)?),
        ];
        if plots {
            let caption = w.title.as_deref().unwrap_or("wreck crossing");
            files.push((
                "plots/profile.svg".to_owned(),
                figures::profile_svg(&format!("{caption}: side profile"), w, run, Some(json))
                    .context("drawing the side profile")?
                    .into_bytes(),
            ));
            files.push((
                "plots/plan_view.svg".to_owned(),
                figures::plan_view_svg(&format!("{caption}: plan view"), &w.spec, run)
                    .context("drawing the plan view")?
                    .into_bytes(),
            ));
        }
        Ok(Self { files })
    }

    /// Creates `dir` and writes every file under it, each atomically.
    pub fn write(&self, dir: &Path) -> Result<()> {
        ensure_dir(dir)?;
        for (rel, bytes) in &self.files {
            let path: PathBuf = dir.join(rel);
            if let Some(parent) = path.parent() {
                ensure_dir(parent)?;
            }
            write_atomic(&path, bytes)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Commands
// ---------------------------------------------------------------------------------------------

/// Options of `mudpen plan` and `mudpen bore`.
#[derive(Debug, Clone, Copy)]
pub struct PlanOptions {
    /// Write `plots/profile.svg` and `plots/plan_view.svg`.
    pub plots: bool,
}

/// `mudpen plan WRECK.toml --out DIR`: plans a schedule and writes `plan.json`,
/// `schedule.csv`, `path.csv`, `survey.csv`, `hull.csv` and the plots under `out`.
///
/// An infeasible plan is not an error: its files are written (the best schedule found) and
/// `plan.json` says why, with margins. The planner searches on stage-end positions and judges
/// its choice on the dense run's stations ([`BoreReport::assess`]).
pub fn plan_command(wreck_toml: &Path, out: &Path, opts: &PlanOptions) -> Result<Plan> {
    let w = load_wreck(wreck_toml).with_context(|| wreck_toml.display().to_string())?;
    let t0 = Instant::now();
    let p = plan(&w.spec).with_context(|| format!("planning {}", wreck_toml.display()))?;
    let elapsed = t0.elapsed().as_secs_f64();
    let mut json = ResultJson::from_report("plan", w.title.clone(), &w.spec, &p.report);
    json.candidates = Some(p.candidates);
    json.bounds = Some(BoundsJson::from_plan(&w.spec, &p));
    json.planning_time_s = Some(elapsed);
    let files = WreckFiles::render("plan.json", &json, &w, &p.report.run, opts.plots)?;
    files.write(out)?;
    Ok(p)
}

/// `mudpen bore WRECK.toml --schedule schedule.csv --out DIR`: replays a schedule through the
/// simulator and writes `bore.json` (the measures of `plan.json`, with `feasible` evaluated
/// against the constraints), `schedule.csv` (with the replay's MDs and deflections),
/// `path.csv`, `survey.csv`, `hull.csv` and the plots under `out`. Both inputs are validated
/// before anything is simulated or written.
pub fn bore_command(
    wreck_toml: &Path,
    schedule_csv: &Path,
    out: &Path,
    opts: &PlanOptions,
) -> Result<BoreReport> {
    let w = load_wreck(wreck_toml).with_context(|| wreck_toml.display().to_string())?;
    let schedule = load_schedule(schedule_csv)?;
    let report = replay(&w.spec, &schedule)
        .with_context(|| format!("simulating {}", schedule_csv.display()))?;
    let json = ResultJson::from_report("bore", w.title.clone(), &w.spec, &report);
    let files = WreckFiles::render("bore.json", &json, &w, &report.run, opts.plots)?;
    files.write(out)?;
    Ok(report)
}

#[cfg(test)]
mod tests;
