//! The scenario schema (`mudpen run` files): TOML → a validated [`ValidStageSpec`].
//!
//! This module owns the scenario schema (documented key by key in `docs/scenario.md`) and the
//! edge where user input becomes physics input: it deserializes the TOML into plain serde types
//! ([`ScenarioToml`] and its parts), turns degrees into radians, resolves soil names against the
//! presets of docs/model.md §2 and the user's `[soils]`, and validates every value once, reporting
//! the offending key path and value ([`ScenarioError`]). It implements no equation of the paper;
//! it only feeds docs/model.md §2 (soils, layers, geology changes) and §8 (constants, H0, plate area)
//! to [`mudpen_core`].
//!
//! Unknown keys are rejected everywhere. Deserialization errors get their key path from
//! `serde_path_to_error` and their value text from the span the `toml` crate reports; range
//! errors are raised by the `to_core` methods at the key where the value was written (a user
//! soil is checked where it is defined, e.g. `soils.my-clay.friction_angle_deg`), and
//! [`StageSpec::validate`] runs last as a backstop. Nothing here panics on any input.
//!
//! The serde types and their `to_core` methods are public so that other file formats built on
//! scenarios (bores, ensembles) can embed them at another key path.
//!
//! ```
//! use mudpen_io::config::parse_scenario;
//!
//! let sc = parse_scenario(
//!     r#"
//!     [stage]
//!     propulsion_n = 3000.0
//!     [plate]
//!     guiding_angle_deg = 30.0
//!     [seabed]
//!     soil = "paper-a"
//!     "#,
//! )
//! .unwrap();
//! assert_eq!(sc.spec, mudpen_core::stage::StageSpec::paper_baseline());
//!
//! let err = parse_scenario(
//!     "[stage]\npropulsion_n = 3000.0\n[plate]\nguiding_angle_deg = 90\n[seabed]\nsoil = \"soft\"\n",
//! )
//! .unwrap_err();
//! assert_eq!(err.key_path(), "plate.guiding_angle_deg");
//! assert_eq!(
//!     err.to_string(),
//!     "plate.guiding_angle_deg = 90: expected a guiding angle in (0, 90) degrees"
//! );
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use mudpen_core::params::{BitConstants, GuidingPlate};
use mudpen_core::soil::{GeologyChange, Layer, PassiveCoefficient, Seabed, Soil, PRESET_NAMES};
use mudpen_core::stage::{SolverOptions, StageSpec, ValidStageSpec};
use serde::de::{self, Deserializer, MapAccess, Unexpected, Visitor};
use serde::Deserialize;

use super::bit::BitTable;
use super::constants::{load_constants_file, PaperConstants};
use super::error::{as_written, check, join_path, ScenarioError};
use super::files::{base_dir_of, from_toml_str, read_text};

/// Unit weight of a user soil without `unit_weight_n_m3`, N/m³: the paper's 19 kN/m³.
pub const DEFAULT_UNIT_WEIGHT_N_M3: f64 = 19_000.0;
/// Initial depth H0 when `stage.initial_depth_m` is absent, m: docs/model.md §8 pins 1.0 m from
/// IV.A's starting P1 of 1225 N.
pub const DEFAULT_INITIAL_DEPTH_M: f64 = 1.0;
/// Plate area when `plate.area_m2` is absent, m²: docs/model.md §8's baseline, the middle of IV.F's
/// list, which makes IV.A's starting P1 exactly σ(H0)·A.
pub const DEFAULT_PLATE_AREA_M2: f64 = 0.025;
/// The spelling of `solver.output_interval_s` that records events only (no output grid).
pub const NO_OUTPUT_GRID: &str = "none";

// ---------------------------------------------------------------------------------------------
// Public entry points
// ---------------------------------------------------------------------------------------------

/// A parsed and validated scenario: one steering stage, ready for
/// [`mudpen_core::stage::run_stage`].
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The optional `title` key, for reports and plot captions.
    pub title: Option<String>,
    /// The validated stage (SI units, radians): it runs without being checked again
    /// ([`ValidStageSpec::run`]).
    pub spec: ValidStageSpec,
}

/// Parses and validates a scenario from TOML text. Pure: no I/O.
///
/// Errors name the key path and the offending value; see [`ScenarioError`]. A scenario that
/// includes a constants file (`[constants] file = ...`) needs a directory to resolve the file
/// against, and is rejected here with an error at `constants.file`: use [`load_scenario`] or
/// [`parse_scenario_in`].
pub fn parse_scenario(text: &str) -> Result<Scenario, ScenarioError> {
    parse_scenario_in(text, None)
}

/// Parses and validates a scenario from TOML text, resolving a `[constants] file` against
/// `base_dir` (the scenario file's directory).
///
/// With `base_dir = None` this is [`parse_scenario`], and does no I/O. With a directory, the
/// only I/O is reading the included constants file; its errors are reported at
/// `constants.file` with the nested error's own key path ([`ScenarioError::Included`]).
///
/// ```
/// use mudpen_io::config::parse_scenario_in;
///
/// let dir = tempfile::tempdir().unwrap();
/// std::fs::write(dir.path().join("fitted.toml"), "[bit]\nmass_kg = 20.0\nk3_n_m = 9000.0\n").unwrap();
/// let text = "[constants]\nfile = \"fitted.toml\"\n\
///             [stage]\npropulsion_n = 3000.0\n[plate]\nguiding_angle_deg = 30.0\n\
///             [seabed]\nsoil = \"paper-a\"\n[bit]\nmass_kg = 25.0\n";
/// let sc = parse_scenario_in(text, Some(dir.path())).unwrap();
/// assert_eq!(sc.spec.constants.mass_kg, 25.0); // the scenario's own [bit] key wins
/// assert_eq!(sc.spec.constants.k3_n_m, 9000.0); // the file's key is the default
/// ```
pub fn parse_scenario_in(text: &str, base_dir: Option<&Path>) -> Result<Scenario, ScenarioError> {
    let t: ScenarioToml = from_toml_str(text)?;
    let included = ConstantsToml::load_optional(t.constants.as_ref(), base_dir)?;
    t.to_scenario_with(included.as_ref())
}

/// Reads a scenario file and parses it with [`parse_scenario_in`], resolving a
/// `[constants] file` relative to the scenario file's directory.
///
/// A file that cannot be read (or is not UTF-8) gives [`ScenarioError::Read`], carrying the
/// path. Errors in the content are returned as [`parse_scenario`] gives them, without the file
/// name: the caller adds it as context.
pub fn load_scenario(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = read_text(path)?;
    parse_scenario_in(&text, Some(base_dir_of(path)))
}

// ---------------------------------------------------------------------------------------------
// The schema: serde types
// ---------------------------------------------------------------------------------------------

/// A whole scenario file, as written (before validation).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioToml {
    /// Optional title.
    pub title: Option<String>,
    /// `[stage]`: propulsion and initial depth.
    pub stage: StageToml,
    /// `[plate]`: the guiding plate.
    pub plate: PlateToml,
    /// `[bit]`: bit, pipe and compaction constants; absent keys take docs/model.md §8's V1 values.
    #[serde(default)]
    pub bit: BitTable,
    /// `[soils.NAME]`: named user soils, referable by name wherever a soil is expected.
    #[serde(default)]
    pub soils: BTreeMap<String, SoilToml>,
    /// `[seabed]`: the soil (uniform or layered) and its geology changes.
    pub seabed: SeabedToml,
    /// `[solver]`: integration settings; absent keys take [`SolverOptions::default`].
    #[serde(default)]
    pub solver: SolverToml,
    /// `[constants]`: an included constants file whose `[bit]` and initial depth become the
    /// defaults of this scenario.
    pub constants: Option<ConstantsToml>,
}

impl ScenarioToml {
    /// Validates every table and builds the [`Scenario`]; ends with [`StageSpec::validate`].
    ///
    /// Pure: a scenario with a `[constants]` table is rejected at `constants.file`, because
    /// the file must be read first; see [`Self::to_scenario_with`].
    pub fn to_scenario(&self) -> Result<Scenario, ScenarioError> {
        self.to_scenario_with(None)
    }

    /// As [`Self::to_scenario`], with `included` the already-read content of the
    /// `constants.file`: its `[bit]` (with the `constants.group` constant applied) and its
    /// initial depth become the defaults that this scenario's `[bit]` and `[stage]` override
    /// key by key. `included` must be given exactly when the scenario has a `[constants]`
    /// table.
    pub fn to_scenario_with(
        &self,
        included: Option<&PaperConstants>,
    ) -> Result<Scenario, ScenarioError> {
        let (bit_defaults, depth_default) = match (&self.constants, included) {
            (None, None) => (BitConstants::V1, DEFAULT_INITIAL_DEPTH_M),
            (Some(c), Some(pc)) => c.defaults(pc, "constants")?,
            (Some(_), None) => {
                return Err(ScenarioError::Conflict {
                    key_path: "constants.file".into(),
                    message: "a constants file is included, which needs the scenario's file \
                              path to resolve it: load the scenario from its file \
                              (load_scenario or parse_scenario_in with a base directory)"
                        .into(),
                })
            }
            (None, Some(_)) => {
                return Err(ScenarioError::Conflict {
                    key_path: "constants".into(),
                    message: "included constants were given for a scenario without a \
                              [constants] table"
                        .into(),
                })
            }
        };
        let (propulsion_n, initial_depth_m) =
            self.stage.to_core_with_default("stage", depth_default)?;
        let plate = self.plate.to_core("plate")?;
        let constants = self.bit.to_core_over(&bit_defaults, "bit")?;
        let soils = Soils::from_toml(&self.soils, "soils")?;
        let seabed = self.seabed.to_core("seabed", &soils)?;
        let solver = self.solver.to_core("solver")?;
        let spec = StageSpec {
            constants,
            plate,
            propulsion_n,
            initial_depth_m,
            seabed,
            solver,
            depth_gradient: [0.0, 1.0],
        };
        Ok(Scenario {
            title: self.title.clone(),
            spec: ValidStageSpec::new(spec)?,
        })
    }
}

/// Which constant set of an included constants file a scenario takes (`constants.group`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ConstantsGroupToml {
    /// `"main"`: the file's `[bit]` as it is (the constants of the paper's studies D, E, F).
    #[default]
    Main,
    /// `"abc"`: the file's `[bit]` with its `[group_abc]` constant applied (the constants of
    /// the paper's studies A, B, C; docs/model.md §8). A file without a group constant gives the
    /// main set.
    Abc,
}

/// `[constants]`: include a constants file (the format of `data/calibrated.toml`, see
/// [`PaperConstants::from_toml_str`]) as the scenario's defaults.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantsToml {
    /// The constants file, relative to the scenario file's directory. Required.
    pub file: String,
    /// Which set of the file: `"main"` (default) or `"abc"`.
    #[serde(default)]
    pub group: ConstantsGroupToml,
}

impl ConstantsToml {
    /// The include of a file in `base_dir`, read: `None` without an include or a directory
    /// (the pure parse, which rejects an include later, at `constants.file`).
    pub fn load_optional(
        include: Option<&Self>,
        base_dir: Option<&Path>,
    ) -> Result<Option<PaperConstants>, ScenarioError> {
        match (include, base_dir) {
            (Some(c), Some(dir)) => c.load(dir).map(Some),
            _ => Ok(None),
        }
    }

    /// Reads the file relative to `base_dir`; errors are at `constants.file`.
    pub fn load(&self, base_dir: &Path) -> Result<PaperConstants, ScenarioError> {
        load_constants_file("constants.file", &self.file, base_dir)
    }

    /// The defaults the included set `pc` gives a scenario: the `[bit]` constants of the
    /// chosen group and the initial depth H0, m. `path` is this table's key path.
    pub fn defaults(
        &self,
        pc: &PaperConstants,
        path: &str,
    ) -> Result<(BitConstants, f64), ScenarioError> {
        let study = match self.group {
            ConstantsGroupToml::Main => "D",
            ConstantsGroupToml::Abc => "A",
        };
        let bit = pc.for_study(study).map_err(|e| match e {
            mudpen_core::StageError::Param(p) => ScenarioError::out_of_range(
                join_path(path, "group"),
                p.value,
                format!(
                    "a group constant that is valid: {} must be {}",
                    p.name, p.expected
                ),
            ),
            other => ScenarioError::Conflict {
                key_path: join_path(path, "group"),
                message: other.to_string(),
            },
        })?;
        Ok((bit, pc.initial_depth_m))
    }
}

/// `[stage]`: what drives the stage and where it starts.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageToml {
    /// Propulsion F along the bit axis, N. Required, finite, ≥ 0.
    pub propulsion_n: f64,
    /// Initial depth H0 of G below the seabed, m. Finite, ≥ 0; default
    /// [`DEFAULT_INITIAL_DEPTH_M`].
    pub initial_depth_m: Option<f64>,
}

impl StageToml {
    /// Checks the ranges ([`StageSpec::validate_drive`]); returns (propulsion F in N, initial
    /// depth H0 in m).
    pub fn to_core(&self, path: &str) -> Result<(f64, f64), ScenarioError> {
        self.to_core_with_default(path, DEFAULT_INITIAL_DEPTH_M)
    }

    /// As [`Self::to_core`], with `default_depth_m` for an absent `initial_depth_m` (an
    /// included constants file's H0).
    pub fn to_core_with_default(
        &self,
        path: &str,
        default_depth_m: f64,
    ) -> Result<(f64, f64), ScenarioError> {
        let f = self.propulsion_n;
        let h0 = self.initial_depth_m.unwrap_or(default_depth_m);
        // The core's ranges, checked here so that a file's errors come in the order of its
        // tables.
        StageSpec::validate_drive(path, f, h0)?;
        Ok((f, h0))
    }
}

/// `[plate]`: the guiding plate.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlateToml {
    /// Guiding angle α, degrees. Required, in (0, 90).
    pub guiding_angle_deg: f64,
    /// Plate area A = L·B, m². Finite, > 0; default [`DEFAULT_PLATE_AREA_M2`]. A change of area
    /// keeps the length `bit.plate_length_m` and changes the width.
    pub area_m2: Option<f64>,
}

impl PlateToml {
    /// Converts the angle to radians and checks the ranges ([`GuidingPlate::validate`]); an
    /// error at the angle shows it in degrees as written.
    pub fn to_core(&self, path: &str) -> Result<GuidingPlate, ScenarioError> {
        let a = self.guiding_angle_deg;
        let plate = GuidingPlate {
            guiding_angle_rad: a.to_radians(),
            area_m2: self.area_m2.unwrap_or(DEFAULT_PLATE_AREA_M2),
        };
        let angle = join_path(path, "guiding_angle_deg");
        plate.validate(path).map_err(|e| as_written(e, &angle, a))?;
        Ok(plate)
    }
}

/// The passive pressure coefficient of a user soil: a number, or `"rankine"` for Eq. (10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KpToml {
    /// `kp = "rankine"`: K_p = tan²(45° + φ/2).
    Rankine,
    /// `kp = 1.0`: a stated value (> 0).
    Value(f64),
}

impl<'de> Deserialize<'de> for KpToml {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = KpToml;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a passive pressure coefficient > 0 or the string \"rankine\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<KpToml, E> {
                Ok(KpToml::Value(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<KpToml, E> {
                Ok(KpToml::Value(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<KpToml, E> {
                Ok(KpToml::Value(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<KpToml, E> {
                if v == "rankine" {
                    Ok(KpToml::Rankine)
                } else {
                    Err(E::invalid_value(Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// A user soil, as written under `[soils.NAME]` or inline where a soil is expected.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoilToml {
    /// Cohesion C, Pa. Required, finite, ≥ 0.
    pub cohesion_pa: f64,
    /// Unit weight γ, N/m³. Finite, > 0; default [`DEFAULT_UNIT_WEIGHT_N_M3`].
    pub unit_weight_n_m3: Option<f64>,
    /// Internal friction angle φ, degrees. Required, in [0, 90).
    pub friction_angle_deg: f64,
    /// Passive pressure coefficient; default `"rankine"` (Eq. 10). Note that the presets use
    /// K_p = 1 (docs/model.md §2).
    pub kp: Option<KpToml>,
}

impl SoilToml {
    /// Checks the ranges at `path` (the soil's own table) and converts φ to radians.
    pub fn to_core(&self, path: &str) -> Result<Soil, ScenarioError> {
        let phi = self.friction_angle_deg;
        check(
            phi.is_finite() && (0.0..90.0).contains(&phi),
            path,
            "friction_angle_deg",
            phi,
            "an internal friction angle in [0, 90) degrees",
        )?;
        let soil = Soil {
            cohesion_pa: self.cohesion_pa,
            unit_weight_n_m3: self.unit_weight_n_m3.unwrap_or(DEFAULT_UNIT_WEIGHT_N_M3),
            friction_angle_rad: phi.to_radians(),
            kp: match self.kp {
                None | Some(KpToml::Rankine) => PassiveCoefficient::Rankine,
                Some(KpToml::Value(v)) => PassiveCoefficient::Value(v),
            },
        };
        soil.validate(path)?;
        Ok(soil)
    }
}

/// The soils a scenario can name: the presets of docs/model.md §2 and the validated `[soils]`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Soils {
    user: BTreeMap<String, Soil>,
}

impl Soils {
    /// Only the presets ([`PRESET_NAMES`]).
    pub fn presets_only() -> Self {
        Self::default()
    }

    /// Validates the user soils of a `[soils]` table found at `path` (each at `path.NAME`).
    /// A user soil may not reuse a preset's name.
    pub fn from_toml(defs: &BTreeMap<String, SoilToml>, path: &str) -> Result<Self, ScenarioError> {
        let mut user = BTreeMap::new();
        for (name, def) in defs {
            let p = join_path(path, name);
            if PRESET_NAMES.contains(&name.as_str()) {
                return Err(ScenarioError::Conflict {
                    key_path: p,
                    message: format!(
                        "\"{name}\" is a preset soil; give the user soil another name"
                    ),
                });
            }
            user.insert(name.clone(), def.to_core(&p)?);
        }
        Ok(Self { user })
    }

    /// The soil called `name`: a user soil or a preset.
    pub fn get(&self, name: &str) -> Option<Soil> {
        self.user.get(name).copied().or_else(|| Soil::preset(name))
    }

    /// Every name [`Soils::get`] accepts: presets first, then user soils in name order.
    pub fn names(&self) -> Vec<String> {
        PRESET_NAMES
            .iter()
            .map(|s| (*s).to_owned())
            .chain(self.user.keys().cloned())
            .collect()
    }

    /// Resolves a name found at key `path`, or reports it with the known names.
    pub fn resolve(&self, name: &str, path: &str) -> Result<Soil, ScenarioError> {
        self.get(name).ok_or_else(|| ScenarioError::UnknownSoil {
            key_path: path.to_owned(),
            name: name.to_owned(),
            known: self.names(),
        })
    }
}

/// A reference to a soil: `soil = "name"` or `soil = { cohesion_pa = ..., ... }`.
#[derive(Debug, Clone, PartialEq)]
pub enum SoilRef {
    /// A preset or a `[soils]` name.
    Name(String),
    /// An inline soil table.
    Inline(SoilToml),
}

impl<'de> Deserialize<'de> for SoilRef {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SoilRef;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a soil name (string) or an inline soil table")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<SoilRef, E> {
                Ok(SoilRef::Name(v.to_owned()))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<SoilRef, A::Error> {
                SoilToml::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(SoilRef::Inline)
            }
        }
        d.deserialize_any(V)
    }
}

impl SoilRef {
    /// Resolves the reference found at key `path` (e.g. `seabed.layers[1].soil`); an inline
    /// soil is validated there.
    pub fn to_core(&self, path: &str, named: &Soils) -> Result<Soil, ScenarioError> {
        match self {
            SoilRef::Name(name) => named.resolve(name, path),
            SoilRef::Inline(soil) => soil.to_core(path),
        }
    }
}

/// One `[[seabed.layers]]` entry.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerToml {
    /// Depth of the layer's top below the seabed, m. The first layer's is 0; then strictly
    /// increasing.
    pub top_depth_m: f64,
    /// The layer's soil.
    pub soil: SoilRef,
}

impl LayerToml {
    /// Resolves the soil (at `path.soil`); the ordering is checked by the list's owner.
    pub fn to_core(&self, path: &str, named: &Soils) -> Result<Layer, ScenarioError> {
        Ok(Layer {
            top_depth_m: self.top_depth_m,
            soil: self.soil.to_core(&join_path(path, "soil"), named)?,
        })
    }
}

/// Builds the layers of a table that has either `soil` (uniform) or `layers`.
fn layers_of(
    soil: Option<&SoilRef>,
    layers: Option<&[LayerToml]>,
    path: &str,
    named: &Soils,
) -> Result<Vec<Layer>, ScenarioError> {
    match (soil, layers) {
        (Some(_), Some(_)) => Err(ScenarioError::Conflict {
            key_path: path.to_owned(),
            message: "give either `soil` (a uniform seabed) or `layers`, not both".into(),
        }),
        (None, None) => Err(ScenarioError::Conflict {
            key_path: path.to_owned(),
            message: "no soil given: add `soil = \"NAME\"` (uniform) or a list of `layers`".into(),
        }),
        (Some(soil), None) => Ok(vec![Layer {
            top_depth_m: 0.0,
            soil: soil.to_core(&join_path(path, "soil"), named)?,
        }]),
        (None, Some([])) => Err(ScenarioError::Conflict {
            key_path: join_path(path, "layers"),
            message:
                "the list of layers is empty: give at least one layer, the first at top_depth_m = 0"
                    .into(),
        }),
        (None, Some(list)) => {
            let lp = join_path(path, "layers");
            list.iter()
                .enumerate()
                .map(|(i, l)| l.to_core(&format!("{lp}[{i}]"), named))
                .collect()
        }
    }
}

/// One `[[seabed.geology_change]]` entry: at `time_s` the whole seabed is replaced.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeologyChangeToml {
    /// Time of the change since the stage start, s. Finite, > 0, later than the previous one.
    pub time_s: f64,
    /// The new uniform soil (either this or `layers`).
    pub soil: Option<SoilRef>,
    /// The new layers (either this or `soil`).
    pub layers: Option<Vec<LayerToml>>,
}

impl GeologyChangeToml {
    /// Resolves the soils; the time ordering is checked by [`SeabedToml::to_core`].
    pub fn to_core(&self, path: &str, named: &Soils) -> Result<GeologyChange, ScenarioError> {
        Ok(GeologyChange {
            time_s: self.time_s,
            layers: layers_of(self.soil.as_ref(), self.layers.as_deref(), path, named)?,
        })
    }
}

/// `[seabed]`: a uniform soil or layers, and optional geology changes.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeabedToml {
    /// A uniform soil (either this or `layers`).
    pub soil: Option<SoilRef>,
    /// Layers, top first (either this or `soil`).
    pub layers: Option<Vec<LayerToml>>,
    /// Scheduled geology changes, in time order.
    #[serde(default)]
    pub geology_change: Vec<GeologyChangeToml>,
}

impl SeabedToml {
    /// Resolves every soil and checks layer depths and change times (at `path.layers[i]`,
    /// `path.geology_change[i]`).
    pub fn to_core(&self, path: &str, named: &Soils) -> Result<Seabed, ScenarioError> {
        let layers = layers_of(self.soil.as_ref(), self.layers.as_deref(), path, named)?;
        let gp = join_path(path, "geology_change");
        let changes = self
            .geology_change
            .iter()
            .enumerate()
            .map(|(i, c)| c.to_core(&format!("{gp}[{i}]"), named))
            .collect::<Result<Vec<_>, _>>()?;
        let seabed = Seabed { layers, changes };
        seabed.validate(path)?;
        Ok(seabed)
    }
}

/// `solver.output_interval_s`: a number of seconds, or `"none"` for events only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutputIntervalToml {
    /// Record a sample every this many seconds (> 0, ≤ `t_max_s`).
    Every(f64),
    /// `"none"`: record only the events (and the start and end).
    None,
}

impl<'de> Deserialize<'de> for OutputIntervalToml {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = OutputIntervalToml;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(
                    f,
                    "an output interval > 0 s, or the string \"{NO_OUTPUT_GRID}\""
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<OutputIntervalToml, E> {
                Ok(OutputIntervalToml::Every(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<OutputIntervalToml, E> {
                Ok(OutputIntervalToml::Every(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<OutputIntervalToml, E> {
                Ok(OutputIntervalToml::Every(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<OutputIntervalToml, E> {
                if v == NO_OUTPUT_GRID {
                    Ok(OutputIntervalToml::None)
                } else {
                    Err(E::invalid_value(Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// `[solver]`: every key optional, defaulting to [`SolverOptions::default`].
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverToml {
    /// Relative tolerance, in (0, 1).
    pub rtol: Option<f64>,
    /// Absolute tolerance, > 0.
    pub atol: Option<f64>,
    /// Time limit of the stage, s, > 0.
    pub t_max_s: Option<f64>,
    /// Output interval, s, in (0, t_max_s], or `"none"`.
    pub output_interval_s: Option<OutputIntervalToml>,
    /// Initial step, s, > 0.
    pub initial_step_s: Option<f64>,
    /// Event budget before the stage is declared chattering, an integer ≥ 1.
    pub max_events: Option<i64>,
    /// Step budget of one stage, an integer ≥ 1.
    pub max_steps: Option<i64>,
    /// The integrator, `"native"` or `"diffsol"` (see [`mudpen_core::stage::Engine`]).
    pub engine: Option<mudpen_core::stage::Engine>,
}

impl SolverToml {
    /// Fills absent keys from [`SolverOptions::default`] and checks the ranges.
    pub fn to_core(&self, path: &str) -> Result<SolverOptions, ScenarioError> {
        let d = SolverOptions::default();
        let max_events = match self.max_events {
            None => d.max_events,
            Some(n) => usize::try_from(n).ok().filter(|&n| n >= 1).ok_or_else(|| {
                ScenarioError::OutOfRange {
                    key_path: join_path(path, "max_events"),
                    value: n.to_string(),
                    expected: "an event budget >= 1".into(),
                }
            })?,
        };
        let max_steps = match self.max_steps {
            None => d.max_steps,
            Some(n) => usize::try_from(n).ok().filter(|&n| n >= 1).ok_or_else(|| {
                ScenarioError::OutOfRange {
                    key_path: join_path(path, "max_steps"),
                    value: n.to_string(),
                    expected: "a step budget >= 1".into(),
                }
            })?,
        };
        let s = SolverOptions {
            rtol: self.rtol.unwrap_or(d.rtol),
            atol: self.atol.unwrap_or(d.atol),
            t_max_s: self.t_max_s.unwrap_or(d.t_max_s),
            output_interval_s: match self.output_interval_s {
                None => d.output_interval_s,
                Some(OutputIntervalToml::None) => None,
                Some(OutputIntervalToml::Every(dt)) => Some(dt),
            },
            initial_step_s: self.initial_step_s.unwrap_or(d.initial_step_s),
            max_events,
            max_steps,
            engine: self.engine.unwrap_or(d.engine),
        };
        s.validate(path)?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests;
