//! The wreck file's schema: its serde types and their validation into a [`WreckSpec`](mudpen_core::planner::WreckSpec).

use super::WreckScenario;
use super::DEFAULT_BEND_WINDOW_M;
use super::DEFAULT_DRILL_STATION_SPACING_M;
use super::DEFAULT_OUTPUT_INTERVAL_S;
use crate::config::BitTable;
use crate::config::ConstantsToml;
use crate::config::OutputIntervalToml;
use crate::config::PlateToml;
use crate::config::ScenarioError;
use crate::config::SeabedToml;
use crate::config::SoilRef;
use crate::config::SoilToml;
use crate::config::Soils;
use crate::config::SolverToml;
use crate::config::DEFAULT_INITIAL_DEPTH_M;
use crate::config::{check, join_path as join};
use crate::studies::PaperConstants;
use anyhow::Result;
use mudpen_core::bore::BoreSpec;
use mudpen_core::params::BitConstants;
use mudpen_core::planner::ExitKind;
use mudpen_core::planner::HullProfile;
use mudpen_core::planner::SearchOptions;
use mudpen_core::planner::ValidWreckSpec;
use mudpen_core::planner::WreckSpec;
use mudpen_core::survey::Position;
use serde::Deserialize;
use std::collections::BTreeMap;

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
    pub bit: BitTable,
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
            HullKindToml::Box => self.boxed(path),
            HullKindToml::Polyline => self.polyline(path),
        }
    }

    /// A box hull: centre, beam, keel and bilge radius, and no profile.
    fn boxed(&self, path: &str) -> Result<HullProfile, ScenarioError> {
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

    /// A polyline hull: the profile's points, strictly increasing in north, and no box keys.
    fn polyline(&self, path: &str) -> Result<HullProfile, ScenarioError> {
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
                format!("a finite north > the previous point's {last} m (strictly increasing)")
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
    /// [`ValidWreckSpec::new`] (the core's [`WreckSpec::validate`]). Pure; `included` is the already-read `constants.file`, and
    /// must be given exactly when the file has a `[constants]` table.
    pub fn to_wreck_with(
        &self,
        included: Option<&PaperConstants>,
    ) -> Result<WreckScenario, ScenarioError> {
        let (bit_defaults, depth_default) = self.bit_defaults(included)?;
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
        let entry = self.entry.to_core(depth_default)?;
        let exit = self.exit.to_core()?;
        hull_between(&hull, entry.north_m, exit.position.north_m)?;
        let c = self.constraints.to_core()?;
        let search = self.search.to_core("search")?;
        let spacing = self.bore.spacing()?;

        let spec = WreckSpec {
            bore: BoreSpec {
                constants,
                plate,
                layers: seabed.layers,
                entry_m: Position {
                    north_m: entry.north_m,
                    east_m: entry.east_m,
                    tvd_m: entry.tvd_m,
                }
                .into(),
                entry_inc_rad: entry.inclination_rad,
                entry_azi_rad: entry.azimuth_rad,
                solver,
                drill_station_spacing_m: spacing,
            },
            hull,
            exit_m: exit.position.into(),
            exit_tolerance_m: exit.tolerance_m,
            exit_kind: exit.kind,
            clearance_m: c.clearance_m,
            min_bend_radius_m: c.min_bend_radius_m,
            bend_window_m: c.bend_window_m,
            max_stages: c.max_stages,
            propulsion_min_n: c.propulsion_min_n,
            propulsion_max_n: c.propulsion_max_n,
            search,
        };
        let spec = ValidWreckSpec::new(spec)?;
        Ok(WreckScenario {
            title: self.title.clone(),
            spec,
            layer_labels: layer_labels(&self.seabed),
        })
    }

    /// The bit constants and the entry depth that absent keys default to: V1 and the paper's
    /// H0 without a `[constants]` table, else the included constants file's.
    fn bit_defaults(
        &self,
        included: Option<&PaperConstants>,
    ) -> Result<(BitConstants, f64), ScenarioError> {
        match (&self.constants, included) {
            (None, None) => Ok((BitConstants::V1, DEFAULT_INITIAL_DEPTH_M)),
            (Some(c), Some(pc)) => c.defaults(pc, "constants"),
            (Some(_), None) => Err(ScenarioError::Conflict {
                key_path: "constants.file".into(),
                message: "a constants file is included, which needs the wreck file's path \
                              to resolve it: load the file from disk (load_wreck or \
                              parse_wreck_in with a base directory)"
                    .into(),
            }),
            (None, Some(_)) => Err(ScenarioError::Conflict {
                key_path: "constants".into(),
                message: "included constants were given for a wreck file without a \
                              [constants] table"
                    .into(),
            }),
        }
    }

    /// `[solver]` with the wreck default of the output interval filled in.
    pub(crate) fn solver_with_default(&self) -> SolverToml {
        let mut s = self.solver.clone();
        if s.output_interval_s.is_none() {
            s.output_interval_s = Some(OutputIntervalToml::Every(DEFAULT_OUTPUT_INTERVAL_S));
        }
        s
    }
}
/// `[entry]` validated, angles in radians.
struct Entry {
    north_m: f64,
    east_m: f64,
    tvd_m: f64,
    inclination_rad: f64,
    azimuth_rad: f64,
}

impl EntryToml {
    /// Fills the defaults (`depth_default` for the TVD) and checks every key.
    fn to_core(&self, depth_default: f64) -> Result<Entry, ScenarioError> {
        let e = self;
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

        Ok(Entry {
            north_m: entry_north,
            east_m: entry_east,
            tvd_m: entry_tvd,
            inclination_rad: e.inclination_deg.to_radians(),
            azimuth_rad: azimuth.to_radians(),
        })
    }
}

/// `[exit]` validated.
struct Exit {
    position: Position,
    kind: ExitKind,
    tolerance_m: f64,
}

impl ExitToml {
    /// Fills the defaults and checks every key (a pit needs its depth, a seabed exit is at 0).
    fn to_core(&self) -> Result<Exit, ScenarioError> {
        let x = self;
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

        Ok(Exit {
            position: Position {
                north_m: x.north_m,
                east_m: exit_east,
                tvd_m: exit_tvd,
            },
            kind: exit_kind,
            tolerance_m: x.tolerance_m,
        })
    }
}

/// The crossing runs along +north: the entry before the hull, the exit beyond it.
fn hull_between(
    hull: &HullProfile,
    entry_north: f64,
    exit_north: f64,
) -> Result<(), ScenarioError> {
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
    if exit_north <= hull_end {
        return Err(ScenarioError::OutOfRange {
            key_path: "exit.north_m".into(),
            value: exit_north.to_string(),
            expected: format!(
                "a north beyond the hull, which ends at north {hull_end} m (the crossing \
                     runs along +north from the entry)"
            ),
        });
    }

    Ok(())
}

/// `[constraints]` validated, the bend window's default filled in.
struct Constraints {
    clearance_m: f64,
    min_bend_radius_m: f64,
    bend_window_m: f64,
    max_stages: usize,
    propulsion_min_n: f64,
    propulsion_max_n: f64,
}

impl ConstraintsToml {
    /// Checks every key.
    fn to_core(&self) -> Result<Constraints, ScenarioError> {
        let c = self;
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
        Ok(Constraints {
            clearance_m: c.clearance_m,
            min_bend_radius_m: c.min_bend_radius_m,
            bend_window_m: window,
            max_stages,
            propulsion_min_n: c.propulsion_min_n,
            propulsion_max_n: c.propulsion_max_n,
        })
    }
}

impl BoreToml {
    /// The drill-station spacing, its default filled in and checked.
    fn spacing(&self) -> Result<f64, ScenarioError> {
        let spacing = self
            .drill_station_spacing_m
            .unwrap_or(DEFAULT_DRILL_STATION_SPACING_M);
        check(
            spacing.is_finite() && spacing > 0.0,
            "bore",
            "drill_station_spacing_m",
            spacing,
            "a finite spacing > 0 m",
        )?;

        Ok(spacing)
    }
}

pub(crate) fn layer_labels(seabed: &SeabedToml) -> Vec<String> {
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

/// An optional integer key in [lo, hi], or `default`.
pub(crate) fn int_in(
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
