//! TOML scenario files → a validated [`StageSpec`].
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
//! use mudpen::scenario::parse_scenario;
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
//! assert_eq!(sc.spec, mudpen::core::stage::StageSpec::paper_baseline());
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
use std::path::{Path, PathBuf};

use mudpen_core::error::ParamError;
use mudpen_core::params::{BitConstants, GuidingPlate};
use mudpen_core::soil::{GeologyChange, Layer, PassiveCoefficient, Seabed, Soil, PRESET_NAMES};
use mudpen_core::stage::{SolverOptions, StageSpec, ValidStageSpec};

use crate::studies::PaperConstants;
use serde::de::{self, DeserializeOwned, Deserializer, MapAccess, Unexpected, Visitor};
use serde::Deserialize;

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
/// use mudpen::scenario::parse_scenario_in;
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

/// Reads a UTF-8 text file, or gives [`ScenarioError::Read`] with the path.
pub fn read_text(path: &Path) -> Result<String, ScenarioError> {
    std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// The directory a file's relative references resolve against: its parent, or `.` for a bare
/// file name.
pub fn base_dir_of(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| Path::new("."))
}

/// Reads and parses a constants file ([`PaperConstants`]) written at key `key_path` as `file`,
/// relative to `base_dir`. Any failure is a [`ScenarioError::Included`] at `key_path`, nesting
/// the read error or the file's own key-path error.
///
/// This is how a scenario's `constants.file` and a calibration's `start` are read.
pub fn load_constants_file(
    key_path: &str,
    file: &str,
    base_dir: &Path,
) -> Result<PaperConstants, ScenarioError> {
    let path = base_dir.join(file);
    read_text(&path)
        .and_then(|text| PaperConstants::from_toml_str(&text))
        .map_err(|e| ScenarioError::Included {
            key_path: key_path.to_owned(),
            file: file.to_owned(),
            path,
            source: Box::new(e),
        })
}

/// Deserializes TOML text into any serde type, mapping syntax errors, unknown keys, missing
/// keys and wrong types into [`ScenarioError`] with the key path and value text.
///
/// This is the first half of [`parse_scenario`], public for other file formats that embed the
/// scenario types. Types should use `#[serde(deny_unknown_fields)]`.
pub fn from_toml_str<T: DeserializeOwned>(text: &str) -> Result<T, ScenarioError> {
    let de = toml::Deserializer::parse(text).map_err(|e| syntax_error(text, &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let path = if path == "." { String::new() } else { path };
        data_error(text, path, e.into_inner())
    })
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// Why a scenario was rejected.
///
/// Every variant about the content carries the dotted key path in scenario spelling
/// ([`ScenarioError::key_path`], e.g. `seabed.layers[1].soil.friction_angle_deg`), and where
/// there is one, the offending value as text ([`ScenarioError::value`]). The message reads
/// `key.path = value: what was expected`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScenarioError {
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML.
    #[error("TOML syntax error at line {line}, column {column}: {message}")]
    Syntax {
        /// 1-based line of the error.
        line: usize,
        /// 1-based column (in characters) of the error.
        column: usize,
        /// The `toml` crate's description.
        message: String,
    },
    /// A key that the schema does not know (often a typo).
    #[error("{key_path}: unknown key (expected one of {})", expected.join(", "))]
    UnknownKey {
        /// Path of the unknown key itself, e.g. `bit.mas_kg`.
        key_path: String,
        /// The keys allowed at that place.
        expected: Vec<String>,
    },
    /// A required key is absent.
    #[error("{key_path}: missing required key")]
    MissingKey {
        /// Path of the missing key, e.g. `stage.propulsion_n`.
        key_path: String,
    },
    /// A value of the wrong type, or a string that is not one of the accepted words.
    #[error("{key_path} = {value}: {message}")]
    InvalidValue {
        /// Key path.
        key_path: String,
        /// The value as written in the file.
        value: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// A number outside its physical or numerical range (including NaN and infinities).
    #[error("{key_path} = {value}: expected {expected}")]
    OutOfRange {
        /// Key path.
        key_path: String,
        /// The rejected number, in the key's unit (`nan`, `inf` as TOML spells them).
        value: String,
        /// The accepted range, in words.
        expected: String,
    },
    /// A soil name that is neither a preset nor defined under `[soils]`.
    #[error("{key_path} = \"{name}\": unknown soil (known soils: {})", known.join(", "))]
    UnknownSoil {
        /// Path of the key that names the soil, e.g. `seabed.layers[1].soil`.
        key_path: String,
        /// The unknown name.
        name: String,
        /// The names that would have been accepted: presets first, then `[soils]`.
        known: Vec<String>,
    },
    /// Keys that contradict each other or a required choice left open (e.g. a seabed with both
    /// `soil` and `layers`, or neither).
    #[error("{key_path}: {message}")]
    Conflict {
        /// Path of the table (or key) at fault.
        key_path: String,
        /// What to do instead.
        message: String,
    },
    /// A file named at `key_path` (a scenario's `constants.file`, a calibration's `start`) could
    /// not be read or is invalid. The message nests the file's own error, with its key path:
    /// `constants.file = "fit.toml": bit.mass_kg = -1: expected a value in [0.1, 10000] kg`.
    #[error("{key_path} = \"{file}\": {source}")]
    Included {
        /// Path of the key that names the file, e.g. `constants.file`.
        key_path: String,
        /// The file as written in the key.
        file: String,
        /// The file as resolved (relative to the including file's directory).
        path: PathBuf,
        /// The error in (or reading) the included file; its key path is the file's own.
        source: Box<ScenarioError>,
    },
}

impl ScenarioError {
    /// Dotted key path of the fault in scenario spelling, e.g.
    /// `seabed.layers[1].soil.friction_angle_deg`; empty for read and syntax errors.
    pub fn key_path(&self) -> &str {
        match self {
            Self::Read { .. } | Self::Syntax { .. } => "",
            Self::UnknownKey { key_path, .. }
            | Self::MissingKey { key_path }
            | Self::InvalidValue { key_path, .. }
            | Self::OutOfRange { key_path, .. }
            | Self::UnknownSoil { key_path, .. }
            | Self::Conflict { key_path, .. }
            | Self::Included { key_path, .. } => key_path,
        }
    }

    /// The error inside an included file ([`ScenarioError::Included`]), whose key path is the
    /// included file's own.
    pub fn nested(&self) -> Option<&ScenarioError> {
        match self {
            Self::Included { source, .. } => Some(source),
            _ => None,
        }
    }

    /// The offending value as text, where there is one: the source text for wrong types, the
    /// number for range errors, the name for unknown soils.
    pub fn value(&self) -> Option<&str> {
        match self {
            Self::InvalidValue { value, .. } | Self::OutOfRange { value, .. } => Some(value),
            Self::UnknownSoil { name, .. } => Some(name),
            Self::Included { file, .. } => Some(file),
            _ => None,
        }
    }

    /// The 1-based (line, column) of a syntax error.
    pub fn line_column(&self) -> Option<(usize, usize)> {
        match self {
            Self::Syntax { line, column, .. } => Some((*line, *column)),
            _ => None,
        }
    }

    /// A range error for `key_path`, formatting `value` as TOML would.
    pub fn out_of_range(
        key_path: impl Into<String>,
        value: f64,
        expected: impl Into<String>,
    ) -> Self {
        Self::OutOfRange {
            key_path: key_path.into(),
            value: format_number(value),
            expected: expected.into(),
        }
    }
}

impl From<ParamError> for ScenarioError {
    /// The core's parameter names are already in scenario spelling.
    fn from(e: ParamError) -> Self {
        Self::out_of_range(e.name.to_string(), e.value, e.expected)
    }
}

/// Formats a number the way a user would write it in TOML: `nan`, `inf`, `-inf`, plain
/// decimals in the usual range, exponent notation for very small or large magnitudes.
fn format_number(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else if v == 0.0 || (1e-4..1e16).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

fn syntax_error(text: &str, e: &toml::de::Error) -> ScenarioError {
    let (line, column) = e.span().map_or((1, 1), |s| line_column(text, s.start));
    ScenarioError::Syntax {
        line,
        column,
        message: e.message().trim().to_owned(),
    }
}

/// 1-based line and column (in characters) of byte offset `at`; never panics.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let bytes = text.as_bytes();
    let at = at.min(bytes.len());
    let before = &bytes[..at];
    let line = 1 + before.iter().filter(|&&b| b == b'\n').count();
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    let column = 1 + String::from_utf8_lossy(&before[line_start..])
        .chars()
        .count();
    (line, column)
}

/// The source text of a value, on one line and at most 60 characters.
fn value_text(text: &str, span: Option<std::ops::Range<usize>>) -> String {
    let raw = span.and_then(|s| text.get(s)).unwrap_or("").trim();
    let one_line: String = raw.split_whitespace().collect::<Vec<_>>().join(" ");
    if one_line.chars().count() > 60 {
        let mut s: String = one_line.chars().take(57).collect();
        s.push_str("...");
        s
    } else {
        one_line
    }
}

/// The backtick-quoted words of a serde message after `after`.
fn quoted_words(message: &str, after: &str) -> Vec<String> {
    message
        .split_once(after)
        .map(|(_, rest)| {
            rest.split('`')
                .skip(1)
                .step_by(2)
                .map(str::to_owned)
                .collect()
        })
        .unwrap_or_default()
}

fn join_path(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_owned()
    } else {
        format!("{path}.{key}")
    }
}

/// Turns a `toml` deserialization error at `path` into a [`ScenarioError`], recognising
/// serde's standard messages for unknown fields, missing fields and unknown variants.
fn data_error(text: &str, path: String, e: toml::de::Error) -> ScenarioError {
    let value = value_text(text, e.span());
    value_error(path, value, e)
}

/// As [`data_error`], with the value's text already known.
fn value_error(path: String, value: String, e: toml::de::Error) -> ScenarioError {
    let message = e.message().trim();
    if message.starts_with("unknown field `") {
        return ScenarioError::UnknownKey {
            key_path: path,
            expected: quoted_words(message, "expected"),
        };
    }
    if let Some(rest) = message.strip_prefix("missing field `") {
        let key = rest.split('`').next().unwrap_or("");
        return ScenarioError::MissingKey {
            key_path: join_path(&path, key),
        };
    }
    if message.starts_with("unknown variant `") {
        let words: Vec<String> = quoted_words(message, "expected")
            .into_iter()
            .map(|w| format!("\"{w}\""))
            .collect();
        return ScenarioError::InvalidValue {
            key_path: path,
            value,
            message: format!("expected one of {}", words.join(", ")),
        };
    }
    let message = message
        .replace("expected f64", "expected a number")
        .replace("expected i64", "expected an integer");
    ScenarioError::InvalidValue {
        key_path: path,
        value,
        message,
    }
}

// ---------------------------------------------------------------------------------------------
// Small checks shared by the `to_core` methods
// ---------------------------------------------------------------------------------------------

fn check(ok: bool, path: &str, key: &str, value: f64, expected: &str) -> Result<(), ScenarioError> {
    if ok {
        Ok(())
    } else {
        Err(ScenarioError::out_of_range(
            join_path(path, key),
            value,
            expected,
        ))
    }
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
    /// Checks the ranges; returns (propulsion F in N, initial depth H0 in m).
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
        use mudpen_core::params::{INITIAL_DEPTH_M, PROPULSION_N};
        let f = self.propulsion_n;
        PROPULSION_N.check(join_path(path, "propulsion_n"), f, "N")?;
        let h0 = self.initial_depth_m.unwrap_or(default_depth_m);
        INITIAL_DEPTH_M.check(join_path(path, "initial_depth_m"), h0, "m below the seabed")?;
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
    /// Checks the ranges and converts the angle to radians.
    pub fn to_core(&self, path: &str) -> Result<GuidingPlate, ScenarioError> {
        let a = self.guiding_angle_deg;
        check(
            a.is_finite() && a > 0.0 && a < 90.0,
            path,
            "guiding_angle_deg",
            a,
            "a guiding angle in (0, 90) degrees",
        )?;
        let plate = GuidingPlate {
            guiding_angle_rad: a.to_radians(),
            area_m2: self.area_m2.unwrap_or(DEFAULT_PLATE_AREA_M2),
        };
        plate.validate(path)?;
        Ok(plate)
    }
}

/// `[bit]` as written: a TOML table of bit constants, every key optional.
///
/// It is kept as a table so that layered defaults merge key by key *before* the one
/// deserialize into [`BitConstants`] (whose serde form, with the TOML spellings, units and
/// ranges, is declared once in [`mudpen_core::params`]): [`Self::to_core_over`] writes the
/// defaults (V1, or an included constants file's set) as a table, lays this table over it,
/// deserializes once and validates the ranges.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(transparent)]
pub struct BitTable(pub toml::Table);

/// The former name of [`BitTable`], kept so that code written against it still compiles.
pub type BitToml = BitTable;

impl BitTable {
    /// Fills absent keys from [`BitConstants::V1`] and checks the ranges.
    pub fn to_core(&self, path: &str) -> Result<BitConstants, ScenarioError> {
        self.to_core_over(&BitConstants::V1, path)
    }

    /// Fills absent keys from `defaults` (e.g. an included constants file) and checks the
    /// ranges of the result. `path` is this table's key path (`bit`).
    pub fn to_core_over(
        &self,
        defaults: &BitConstants,
        path: &str,
    ) -> Result<BitConstants, ScenarioError> {
        let mut merged = toml::Table::try_from(defaults).map_err(|e| ScenarioError::Conflict {
            key_path: path.to_owned(),
            message: format!("the default constants cannot be written as TOML: {e}"),
        })?;
        for (k, v) in &self.0 {
            merged.insert(k.clone(), v.clone());
        }
        let c: BitConstants = serde_path_to_error::deserialize(toml::Value::Table(merged))
            .map_err(|e| {
                let key = e.path().to_string();
                let value = self
                    .0
                    .get(&key)
                    .map(ToString::to_string)
                    .unwrap_or_default();
                value_error(join_path(path, &key), value, e.into_inner())
            })?;
        c.validate(path)?;
        Ok(c)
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
        mudpen_core::params::RTOL.check(join_path(path, "rtol"), s.rtol, "")?;
        mudpen_core::params::ATOL.check(join_path(path, "atol"), s.atol, "")?;
        s.validate(path)?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mudpen_core::params::{PipeLaw, PlateReaction, TorqueMode};
    use mudpen_core::stage::{run_stage, EventKind};

    const BASELINE: &str = include_str!("../examples/paper-baseline.toml");
    const LAYERED: &str = include_str!("../examples/layered-seabed.toml");
    const GEOLOGY: &str = include_str!("../examples/geology-change.toml");

    /// A minimal valid scenario; tests append or replace lines.
    const MINIMAL: &str = "[stage]\npropulsion_n = 3000.0\n[plate]\nguiding_angle_deg = 30.0\n[seabed]\nsoil = \"paper-a\"\n";

    fn preset(name: &str) -> Soil {
        Soil::preset(name).unwrap()
    }

    #[track_caller]
    fn err(text: &str) -> ScenarioError {
        match parse_scenario(text) {
            Ok(sc) => panic!("expected an error, got {sc:?}\n--- input:\n{text}"),
            Err(e) => e,
        }
    }

    #[track_caller]
    fn assert_path(text: &str, path: &str) -> ScenarioError {
        let e = err(text);
        assert_eq!(e.key_path(), path, "error was: {e}");
        e
    }

    fn with(prefix: &str, suffix: &str) -> String {
        format!("{prefix}{MINIMAL}{suffix}")
    }

    // --- the examples -------------------------------------------------------------------------

    #[test]
    fn minimal_scenario_is_the_paper_baseline() {
        let sc = parse_scenario(MINIMAL).unwrap();
        assert_eq!(sc.title, None);
        assert_eq!(sc.spec, StageSpec::paper_baseline());
    }

    #[test]
    fn paper_baseline_example() {
        let sc = parse_scenario(BASELINE).unwrap();
        assert_eq!(sc.title.as_deref(), Some("Paper IV.A baseline"));
        // The explicit soil and the written-out V1 constants are exactly the core's baseline.
        assert_eq!(sc.spec, StageSpec::paper_baseline());
    }

    #[test]
    fn layered_seabed_example() {
        let sc = parse_scenario(LAYERED).unwrap();
        let mut expected = StageSpec::paper_baseline();
        expected.seabed = Seabed {
            layers: vec![
                Layer {
                    top_depth_m: 0.0,
                    soil: preset("soft"),
                },
                Layer {
                    top_depth_m: 1.04,
                    soil: preset("paper-a"),
                },
            ],
            changes: vec![],
        };
        assert_eq!(sc.spec, expected);
    }

    #[test]
    fn layered_seabed_example_crosses_its_boundary() {
        let sc = parse_scenario(LAYERED).unwrap();
        let run = run_stage(&sc.spec).unwrap();
        assert!(
            run.events
                .iter()
                .any(|e| matches!(e.kind, EventKind::LayerCrossed { from: 0, to: 1 })),
            "no layer crossing; events: {:?}",
            run.events
                .iter()
                .map(|e| (e.t_s, e.kind))
                .collect::<Vec<_>>()
        );
    }

    #[test]
    fn geology_change_example() {
        let sc = parse_scenario(GEOLOGY).unwrap();
        let mut expected = StageSpec::paper_baseline();
        expected.seabed = Seabed::uniform(preset("paper-a")).with_change(0.2, preset("middle"));
        assert_eq!(sc.spec, expected);
    }

    #[test]
    fn load_scenario_reads_files_and_reports_the_path() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
        let sc = load_scenario(&dir.join("paper-baseline.toml")).unwrap();
        assert_eq!(sc.spec, StageSpec::paper_baseline());
        let missing = dir.join("no-such-scenario.toml");
        let e = load_scenario(&missing).unwrap_err();
        assert!(matches!(&e, ScenarioError::Read { path, .. } if *path == missing));
        assert!(e.to_string().contains("no-such-scenario.toml"), "{e}");
        assert_eq!(e.key_path(), "");
    }

    #[test]
    fn complete_example_of_the_docs_parses() {
        let doc = include_str!("../docs/scenario.md");
        let section = doc.split("## A complete example").nth(1).unwrap();
        let block = section
            .split("```toml\n")
            .nth(1)
            .unwrap()
            .split("```")
            .next()
            .unwrap();
        let sc = parse_scenario(block).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(sc.spec.seabed.layers.len(), 2);
        assert_eq!(
            sc.spec.seabed.changes[0].layers[1].soil.cohesion_pa,
            80_000.0
        );
    }

    // --- the optional keys --------------------------------------------------------------------

    #[test]
    fn user_soils_inline_soils_and_every_option() {
        let text = r#"
            title = "everything"
            [stage]
            propulsion_n = 2500
            initial_depth_m = 2.0
            [plate]
            guiding_angle_deg = 45
            area_m2 = 0.05
            [bit]
            mass_kg = 40.0
            pipe_law = "lateral"
            torque_mode = "reaction"
            rotation_viscosity_n_m_s_rad = 40.0
            n_q = 0.5
            creep_rate_rad_s = 1e-5
            plate_reaction = "mobilised"
            winkler_modulus_pa_m = 2e6
            n_ks = 1
            [soils.clay]
            cohesion_pa = 10000.0
            friction_angle_deg = 20.0
            [soils.stated]
            cohesion_pa = 0
            unit_weight_n_m3 = 18000.0
            friction_angle_deg = 0
            kp = 2
            [[seabed.layers]]
            top_depth_m = 0
            soil = "clay"
            [[seabed.layers]]
            top_depth_m = 1.5
            soil = { cohesion_pa = 5000.0, friction_angle_deg = 30.0, kp = "rankine" }
            [[seabed.geology_change]]
            time_s = 0.5
            soil = "stated"
            [[seabed.geology_change]]
            time_s = 0.7
            layers = [{ top_depth_m = 0.0, soil = "hard" }, { top_depth_m = 3.0, soil = "clay" }]
            [solver]
            rtol = 1e-6
            atol = 1e-9
            t_max_s = 5.0
            output_interval_s = "none"
            initial_step_s = 1e-5
            max_events = 100
        "#;
        let sc = parse_scenario(text).unwrap();
        let s = &sc.spec;
        assert_eq!(sc.title.as_deref(), Some("everything"));
        assert_eq!((s.propulsion_n, s.initial_depth_m), (2500.0, 2.0));
        assert_eq!(s.plate.guiding_angle_rad, 45f64.to_radians());
        assert_eq!(s.plate.area_m2, 0.05);
        assert_eq!(s.constants.mass_kg, 40.0);
        assert_eq!(s.constants.k3_n_m, BitConstants::V1.k3_n_m);
        assert_eq!(s.constants.pipe_law, PipeLaw::Lateral);
        assert_eq!(s.constants.torque_mode, TorqueMode::Reaction);
        assert_eq!(s.constants.plate_reaction, PlateReaction::Mobilised);
        let c = &s.constants;
        assert_eq!(
            (c.rotation_viscosity_n_m_s_rad, c.n_q, c.creep_rate_rad_s),
            (40.0, 0.5, 1e-5)
        );
        assert_eq!((c.winkler_modulus_pa_m, c.n_ks), (2e6, 1.0));
        let clay = Soil {
            cohesion_pa: 10_000.0,
            unit_weight_n_m3: 19_000.0,
            friction_angle_rad: 20f64.to_radians(),
            kp: PassiveCoefficient::Rankine,
        };
        assert_eq!(s.seabed.layers[0].soil, clay);
        assert_eq!(s.seabed.layers[1].top_depth_m, 1.5);
        assert_eq!(s.seabed.layers[1].soil.cohesion_pa, 5000.0);
        assert_eq!(s.seabed.changes.len(), 2);
        assert_eq!(
            s.seabed.changes[0].layers[0].soil,
            Soil {
                cohesion_pa: 0.0,
                unit_weight_n_m3: 18_000.0,
                friction_angle_rad: 0.0,
                kp: PassiveCoefficient::Value(2.0),
            }
        );
        assert_eq!(s.seabed.changes[1].layers[0].soil, preset("hard"));
        assert_eq!(s.seabed.changes[1].layers[1].soil, clay);
        assert_eq!(s.solver.output_interval_s, None);
        assert_eq!(s.solver.max_events, 100);
        assert_eq!(
            (s.solver.rtol, s.solver.atol, s.solver.t_max_s),
            (1e-6, 1e-9, 5.0)
        );
        assert_eq!(s.solver.initial_step_s, 1e-5);
    }

    // --- every class of bad input names its key -------------------------------------------------

    #[test]
    fn unknown_key_at_top_level() {
        let e = assert_path(&with("colour = \"red\"\n", ""), "colour");
        assert!(matches!(e, ScenarioError::UnknownKey { .. }));
        let msg = e.to_string();
        assert!(
            msg.starts_with("colour: unknown key (expected one of title, stage, plate"),
            "{msg}"
        );
    }

    #[test]
    fn unknown_key_nested() {
        let e = assert_path(&with("", "[bit]\nmas_kg = 36.0\n"), "bit.mas_kg");
        assert!(
            e.to_string().starts_with(
                "bit.mas_kg: unknown key (expected one of mass_kg, pitch_inertia_kg_m2,"
            ),
            "{e}"
        );
        assert_path(
            &MINIMAL.replace(
                "soil = \"paper-a\"",
                "soil = { cohesion_pa = 1.0, friction_angle_deg = 10, colour = 1 }",
            ),
            "seabed.soil.colour",
        );
        assert_path(
            &MINIMAL.replace(
                "soil = \"paper-a\"",
                "[[seabed.layers]]\ntop_depth_m = 0\nsoil = \"soft\"\ndepth = 3",
            ),
            "seabed.layers[0].depth",
        );
        assert_path(
            &with(
                "",
                "[soils.x]\ncohesion_pa = 1\nfriction_angle_deg = 1\nphi = 2\n",
            ),
            "soils.x.phi",
        );
        assert_path(
            &with("", "[solver]\nrelative_tolerance = 1e-3\n"),
            "solver.relative_tolerance",
        );
    }

    #[test]
    fn missing_required_keys() {
        let e = assert_path(
            &MINIMAL.replace("propulsion_n = 3000.0\n", ""),
            "stage.propulsion_n",
        );
        assert_eq!(e.to_string(), "stage.propulsion_n: missing required key");
        assert_path(
            &MINIMAL.replace("[plate]\nguiding_angle_deg = 30.0\n", ""),
            "plate",
        );
        assert_path(
            &with("", "[soils.x]\ncohesion_pa = 1\n"),
            "soils.x.friction_angle_deg",
        );
    }

    #[test]
    fn wrong_type() {
        let e = assert_path(
            &with("", "").replace("[plate]\n", "[plate]\narea_m2 = \"big\"\n"),
            "plate.area_m2",
        );
        assert_eq!(e.value(), Some("\"big\""));
        assert_eq!(
            e.to_string(),
            "plate.area_m2 = \"big\": invalid type: string \"big\", expected a number"
        );
        let e = assert_path(
            &with("", "[solver]\nmax_events = 2.5\n"),
            "solver.max_events",
        );
        assert_eq!(e.value(), Some("2.5"));
        assert_path(&with("title = 3\n", ""), "title");
        assert_path(
            &MINIMAL.replace("soil = \"paper-a\"", "soil = 7"),
            "seabed.soil",
        );
        assert_path(&with("", "[bit]\nmass_kg = [1, 2]\n"), "bit.mass_kg");
    }

    #[test]
    fn nan_and_infinities() {
        let e = assert_path(&MINIMAL.replace("3000.0", "nan"), "stage.propulsion_n");
        assert_eq!(e.value(), Some("nan"));
        assert_eq!(
            e.to_string(),
            "stage.propulsion_n = nan: expected a value in [0, 1e6] N"
        );
        let e = assert_path(&MINIMAL.replace("3000.0", "inf"), "stage.propulsion_n");
        assert_eq!(e.value(), Some("inf"));
        assert_path(&with("", "[bit]\nk3_n_m = -inf\n"), "bit.k3_n_m");
        assert_path(&with("", "[solver]\nt_max_s = +inf\n"), "solver.t_max_s");
        assert_path(&with("", "[bit]\nn5 = nan\n"), "bit.n5");
        assert_path(&MINIMAL.replace("30.0", "nan"), "plate.guiding_angle_deg");
    }

    #[test]
    fn negative_mass() {
        let e = assert_path(&with("", "[bit]\nmass_kg = -36.0\n"), "bit.mass_kg");
        assert_eq!(
            e.to_string(),
            "bit.mass_kg = -36: expected a value in [0.1, 10000] kg"
        );
    }

    #[test]
    fn zero_area_and_negative_depth() {
        let e = assert_path(
            &MINIMAL.replace("[plate]\n", "[plate]\narea_m2 = 0.0\n"),
            "plate.area_m2",
        );
        assert_eq!(e.value(), Some("0"));
        assert_path(
            &MINIMAL.replace("[stage]\n", "[stage]\ninitial_depth_m = -0.5\n"),
            "stage.initial_depth_m",
        );
    }

    #[test]
    fn friction_angle_of_90_degrees() {
        let e = assert_path(
            &with(
                "",
                "[soils.my-clay]\ncohesion_pa = 15000.0\nfriction_angle_deg = 90.0\n",
            ),
            "soils.my-clay.friction_angle_deg",
        );
        assert_eq!(
            e.to_string(),
            "soils.my-clay.friction_angle_deg = 90: expected an internal friction angle in [0, 90) degrees"
        );
        let layered = MINIMAL.replace(
            "soil = \"paper-a\"",
            "[[seabed.layers]]\ntop_depth_m = 0\nsoil = \"soft\"\n[[seabed.layers]]\ntop_depth_m = 2\n\
             soil = { cohesion_pa = 1.0, friction_angle_deg = 95 }",
        );
        let e = assert_path(&layered, "seabed.layers[1].soil.friction_angle_deg");
        assert_eq!(
            e.to_string(),
            "seabed.layers[1].soil.friction_angle_deg = 95: expected an internal friction angle in [0, 90) degrees"
        );
        // A soil's other ranges are checked at its definition too.
        assert_path(
            &with("", "[soils.x]\ncohesion_pa = -1\nfriction_angle_deg = 10\n"),
            "soils.x.cohesion_pa",
        );
        assert_path(
            &with(
                "",
                "[soils.x]\ncohesion_pa = 1\nfriction_angle_deg = 10\nunit_weight_n_m3 = 0\n",
            ),
            "soils.x.unit_weight_n_m3",
        );
        assert_path(
            &with(
                "",
                "[soils.x]\ncohesion_pa = 1\nfriction_angle_deg = 10\nkp = 0\n",
            ),
            "soils.x.kp",
        );
    }

    #[test]
    fn guiding_angle_of_0_and_90_degrees() {
        for a in ["0", "0.0", "90", "90.0", "-30", "120"] {
            let e = assert_path(&MINIMAL.replace("30.0", a), "plate.guiding_angle_deg");
            assert!(matches!(e, ScenarioError::OutOfRange { .. }), "{e}");
        }
    }

    #[test]
    fn unknown_soil_name() {
        let text = with(
            "",
            "[soils.my-clay]\ncohesion_pa = 1\nfriction_angle_deg = 10\n",
        )
        .replace("soil = \"paper-a\"", "soil = \"paper-b\"");
        let e = assert_path(&text, "seabed.soil");
        assert_eq!(e.value(), Some("paper-b"));
        assert_eq!(
            e.to_string(),
            "seabed.soil = \"paper-b\": unknown soil (known soils: paper-a, soft, middle, hard, my-clay)"
        );
        let in_change = with(
            "",
            "[[seabed.geology_change]]\ntime_s = 0.2\nsoil = \"mid\"\n",
        );
        assert_path(&in_change, "seabed.geology_change[0].soil");
        let in_change_layer = with(
            "",
            "[[seabed.geology_change]]\ntime_s = 0.2\nlayers = [{ top_depth_m = 0, soil = \"soft\" }, \
             { top_depth_m = 1, soil = \"nope\" }]\n",
        );
        assert_path(&in_change_layer, "seabed.geology_change[0].layers[1].soil");
    }

    #[test]
    fn user_soil_may_not_shadow_a_preset() {
        let e = assert_path(
            &with(
                "",
                "[soils.soft]\ncohesion_pa = 1\nfriction_angle_deg = 10\n",
            ),
            "soils.soft",
        );
        assert!(matches!(e, ScenarioError::Conflict { .. }));
    }

    #[test]
    fn both_soil_and_layers_or_neither() {
        let both = with("", "[[seabed.layers]]\ntop_depth_m = 0\nsoil = \"soft\"\n");
        let e = assert_path(&both, "seabed");
        assert!(e.to_string().contains("not both"), "{e}");
        let neither = MINIMAL.replace("soil = \"paper-a\"\n", "");
        let e = assert_path(&neither, "seabed");
        assert!(e.to_string().contains("no soil given"), "{e}");
        let change_both = with(
            "",
            "[[seabed.geology_change]]\ntime_s = 0.2\nsoil = \"soft\"\nlayers = [{ top_depth_m = 0, soil = \"hard\" }]\n",
        );
        assert_path(&change_both, "seabed.geology_change[0]");
        assert_path(
            &with("", "[[seabed.geology_change]]\ntime_s = 0.2\n"),
            "seabed.geology_change[0]",
        );
        assert_path(
            &MINIMAL.replace("soil = \"paper-a\"", "layers = []"),
            "seabed.layers",
        );
        assert_path(
            &MINIMAL.replace("[seabed]\nsoil = \"paper-a\"\n", ""),
            "seabed",
        );
    }

    fn two_layers(top0: &str, top1: &str) -> String {
        MINIMAL.replace(
            "soil = \"paper-a\"",
            &format!(
                "[[seabed.layers]]\ntop_depth_m = {top0}\nsoil = \"soft\"\n\
                 [[seabed.layers]]\ntop_depth_m = {top1}\nsoil = \"hard\""
            ),
        )
    }

    #[test]
    fn non_increasing_layers() {
        assert!(parse_scenario(&two_layers("0", "1.04")).is_ok());
        let e = assert_path(&two_layers("0", "0"), "seabed.layers[1].top_depth_m");
        assert_eq!(e.value(), Some("0"));
        assert_path(&two_layers("0", "-1"), "seabed.layers[1].top_depth_m");
        assert_path(&two_layers("0", "nan"), "seabed.layers[1].top_depth_m");
    }

    #[test]
    fn first_layer_not_at_the_seabed() {
        let e = assert_path(&two_layers("0.5", "1.0"), "seabed.layers[0].top_depth_m");
        assert_eq!(
            e.to_string(),
            "seabed.layers[0].top_depth_m = 0.5: expected 0 m for the first layer (the seabed)"
        );
    }

    #[test]
    fn geology_change_times_not_increasing() {
        let changes = |t0: &str, t1: &str| {
            with(
                "",
                &format!(
                    "[[seabed.geology_change]]\ntime_s = {t0}\nsoil = \"middle\"\n\
                     [[seabed.geology_change]]\ntime_s = {t1}\nsoil = \"hard\"\n"
                ),
            )
        };
        assert!(parse_scenario(&changes("0.2", "0.5")).is_ok());
        assert_path(&changes("0.5", "0.2"), "seabed.geology_change[1].time_s");
        assert_path(&changes("0.2", "0.2"), "seabed.geology_change[1].time_s");
        assert_path(&changes("0", "0.2"), "seabed.geology_change[0].time_s");
    }

    #[test]
    fn rtol_of_one_or_more() {
        for v in ["1.0", "1", "2.5", "0", "-1e-3", "0.2", "1e-15"] {
            let e = assert_path(&with("", &format!("[solver]\nrtol = {v}\n")), "solver.rtol");
            assert!(
                e.to_string().contains("expected a value in [1e-14, 0.1]"),
                "{e}"
            );
        }
    }

    #[test]
    fn other_solver_ranges() {
        let e = assert_path(&with("", "[solver]\nmax_events = 0\n"), "solver.max_events");
        assert_eq!(
            e.to_string(),
            "solver.max_events = 0: expected an event budget >= 1"
        );
        assert_path(
            &with("", "[solver]\nmax_events = -5\n"),
            "solver.max_events",
        );
        assert_path(
            &with("", "[solver]\noutput_interval_s = 0\n"),
            "solver.output_interval_s",
        );
        let e = assert_path(
            &with("", "[solver]\noutput_interval_s = false\n"),
            "solver.output_interval_s",
        );
        assert!(e.to_string().contains("\"none\""), "{e}");
        let e = assert_path(
            &with("", "[solver]\noutput_interval_s = \"off\"\n"),
            "solver.output_interval_s",
        );
        assert_eq!(e.value(), Some("\"off\""));
        assert_path(
            &with("", "[solver]\ninitial_step_s = 0\n"),
            "solver.initial_step_s",
        );
    }

    #[test]
    fn bad_pipe_law_string() {
        let e = assert_path(&with("", "[bit]\npipe_law = \"bent\"\n"), "bit.pipe_law");
        assert_eq!(
            e.to_string(),
            "bit.pipe_law = \"bent\": expected one of \"path\", \"lateral\""
        );
        assert_path(
            &with("", "[bit]\ntorque_mode = \"Capacity\"\n"),
            "bit.torque_mode",
        );
    }

    #[test]
    fn bad_kp_string() {
        let e = assert_path(
            &with(
                "",
                "[soils.x]\ncohesion_pa = 1\nfriction_angle_deg = 10\nkp = \"Rankin\"\n",
            ),
            "soils.x.kp",
        );
        assert_eq!(e.value(), Some("\"Rankin\""));
        assert!(e.to_string().contains("or the string \"rankine\""), "{e}");
    }

    #[test]
    fn toml_syntax_error_has_line_and_column() {
        let e = err("[stage]\npropulsion_n = \n");
        assert_eq!(e.key_path(), "");
        assert_eq!(e.line_column(), Some((2, 16)));
        assert!(
            e.to_string()
                .starts_with("TOML syntax error at line 2, column 16: "),
            "{e}"
        );
        let dup = err("[stage]\npropulsion_n = 1\npropulsion_n = 2\n");
        assert_eq!(dup.line_column().map(|(l, _)| l), Some(3), "{dup}");
    }

    #[test]
    fn number_formatting() {
        assert_eq!(format_number(95.0), "95");
        assert_eq!(format_number(0.025), "0.025");
        assert_eq!(format_number(-36.0), "-36");
        assert_eq!(format_number(1e-8), "1e-8");
        assert_eq!(format_number(f64::NEG_INFINITY), "-inf");
        assert_eq!(format_number(0.0), "0");
    }

    #[test]
    fn line_column_never_panics() {
        assert_eq!(line_column("", 10), (1, 1));
        assert_eq!(line_column("ab\ncdé\nx", 7), (2, 4));
        assert_eq!(line_column("ab\ncdé\nx", 8), (3, 1));
        assert_eq!(line_column("ab\ncdé\nx", 6), (2, 4)); // inside 'é'
        assert_eq!(line_column("é", 1), (1, 2));
    }

    // --- [constants]: an included constants file ----------------------------------------------

    /// A scenario that includes `file` (and `group`, if given) and writes `extra` after MINIMAL.
    fn including(file: &str, group: Option<&str>, extra: &str) -> String {
        let group = group.map_or(String::new(), |g| format!("group = \"{g}\"\n"));
        format!("[constants]\nfile = \"{file}\"\n{group}{MINIMAL}{extra}")
    }

    const FITTED: &str = "initial_depth_m = 1.2\n[bit]\nmass_kg = 20.0\nk3_n_m = 30000.0\n\
                          plate_reaction = \"mobilised\"\nwinkler_modulus_pa_m = 1e6\n\
                          [group_abc]\nk3_n_m = 9000.0\n";

    /// A temporary directory holding `data/fitted.toml` and an empty `scenarios/`.
    fn constants_dir(content: &str) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("data")).unwrap();
        std::fs::create_dir(dir.path().join("scenarios")).unwrap();
        std::fs::write(dir.path().join("data/fitted.toml"), content).unwrap();
        dir
    }

    #[test]
    fn included_constants_are_defaults_and_the_scenario_overrides_them() {
        let dir = constants_dir(FITTED);
        let scenario = dir.path().join("scenarios/s.toml");
        std::fs::write(
            &scenario,
            including("../data/fitted.toml", None, "[bit]\nmass_kg = 25.0\n"),
        )
        .unwrap();
        let sc = load_scenario(&scenario).unwrap();
        let c = sc.spec.constants;
        assert_eq!(c.mass_kg, 25.0, "the scenario's own key wins");
        assert_eq!(c.k3_n_m, 30_000.0, "group main ignores [group_abc]");
        assert_eq!(c.plate_reaction, PlateReaction::Mobilised);
        assert_eq!(c.winkler_modulus_pa_m, 1e6);
        assert_eq!(
            c.c2_n_rad2,
            BitConstants::V1.c2_n_rad2,
            "absent in both: V1"
        );
        assert_eq!(sc.spec.initial_depth_m, 1.2, "the file's H0");

        // The same through parse_scenario_in, and [stage] overriding H0.
        let text = including("data/fitted.toml", Some("main"), "")
            .replace("[stage]\n", "[stage]\ninitial_depth_m = 0.8\n");
        let sc = parse_scenario_in(&text, Some(dir.path())).unwrap();
        assert_eq!(sc.spec.initial_depth_m, 0.8);
        assert_eq!(sc.spec.constants.mass_kg, 20.0);
    }

    #[test]
    fn group_abc_applies_the_declared_group_constant() {
        let dir = constants_dir(FITTED);
        let sc = parse_scenario_in(
            &including("data/fitted.toml", Some("abc"), ""),
            Some(dir.path()),
        )
        .unwrap();
        assert_eq!(sc.spec.constants.k3_n_m, 9000.0);
        assert_eq!(sc.spec.constants.mass_kg, 20.0);
        // A scenario key still overrides the group constant.
        let text = including("data/fitted.toml", Some("abc"), "[bit]\nk3_n_m = 1.0\n");
        let sc = parse_scenario_in(&text, Some(dir.path())).unwrap();
        assert_eq!(sc.spec.constants.k3_n_m, 1.0);
        // A file without a group constant: "abc" is its main set.
        let dir = constants_dir("[bit]\nk3_n_m = 5.0\n");
        let sc = parse_scenario_in(
            &including("data/fitted.toml", Some("abc"), ""),
            Some(dir.path()),
        )
        .unwrap();
        assert_eq!(sc.spec.constants.k3_n_m, 5.0);
    }

    #[test]
    fn the_shipped_constants_file_can_be_included() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let text = including("data/calibrated.toml", None, "");
        let sc = parse_scenario_in(&text, Some(root)).unwrap();
        let pc = PaperConstants::from_toml_str(
            &std::fs::read_to_string(root.join("data/calibrated.toml")).unwrap(),
        )
        .unwrap();
        assert_eq!(sc.spec.constants, pc.bit);
        assert_eq!(sc.spec.initial_depth_m, pc.initial_depth_m);
    }

    #[test]
    fn a_pure_parse_cannot_include_a_file() {
        let e = assert_path(&including("data/fitted.toml", None, ""), "constants.file");
        assert!(matches!(e, ScenarioError::Conflict { .. }), "{e}");
        assert!(e.to_string().contains("file path"), "{e}");
        let t: ScenarioToml = from_toml_str(&including("x.toml", None, "")).unwrap();
        assert_eq!(t.to_scenario().unwrap_err().key_path(), "constants.file");
        // Given constants without a [constants] table is a caller's mistake, also reported.
        let t: ScenarioToml = from_toml_str(MINIMAL).unwrap();
        let pc = PaperConstants::reference();
        assert_eq!(
            t.to_scenario_with(Some(&pc)).unwrap_err().key_path(),
            "constants"
        );
    }

    #[test]
    fn an_unreadable_constants_file_is_an_error_at_constants_file() {
        let dir = constants_dir(FITTED);
        let e = parse_scenario_in(&including("data/missing.toml", None, ""), Some(dir.path()))
            .unwrap_err();
        assert_eq!(e.key_path(), "constants.file");
        assert_eq!(e.value(), Some("data/missing.toml"));
        assert!(
            matches!(e.nested(), Some(ScenarioError::Read { .. })),
            "{e}"
        );
        let msg = e.to_string();
        assert!(
            msg.starts_with("constants.file = \"data/missing.toml\": cannot read "),
            "{msg}"
        );
        let scenario = dir.path().join("scenarios/s.toml");
        std::fs::write(&scenario, including("fitted.toml", None, "")).unwrap();
        let e = load_scenario(&scenario).unwrap_err();
        assert_eq!(
            e.key_path(),
            "constants.file",
            "resolved beside the scenario: {e}"
        );
    }

    #[test]
    fn an_invalid_constants_file_nests_its_key_path() {
        let dir = constants_dir("[bit]\nmass_kg = -1\n");
        let e = parse_scenario_in(&including("data/fitted.toml", None, ""), Some(dir.path()))
            .unwrap_err();
        assert_eq!(e.key_path(), "constants.file");
        assert_eq!(e.nested().map(ScenarioError::key_path), Some("bit.mass_kg"));
        assert_eq!(
            e.to_string(),
            "constants.file = \"data/fitted.toml\": bit.mass_kg = -1: expected a value in [0.1, 10000] kg"
        );
        for (content, nested) in [
            ("[bit]\nmas_kg = 1\n", "bit.mas_kg"),
            ("initial_depth_m = -2\n", "initial_depth_m"),
            ("[group_abc]\nk3_n_m = -5\n", "group_abc.k3_n_m"),
            ("[bit\n", ""),
        ] {
            let dir = constants_dir(content);
            let e = parse_scenario_in(&including("data/fitted.toml", None, ""), Some(dir.path()))
                .unwrap_err();
            assert_eq!(e.key_path(), "constants.file", "{e}");
            assert_eq!(e.nested().map(ScenarioError::key_path), Some(nested), "{e}");
        }
    }

    #[test]
    fn constants_table_errors() {
        let dir = constants_dir(FITTED);
        let parse = |text: &str| parse_scenario_in(text, Some(dir.path())).unwrap_err();
        let e = parse(&including("data/fitted.toml", Some("ABC"), ""));
        assert_eq!(e.key_path(), "constants.group");
        assert_eq!(
            e.to_string(),
            "constants.group = \"ABC\": expected one of \"main\", \"abc\""
        );
        let e = parse(&format!("[constants]\n{MINIMAL}"));
        assert_eq!(e.key_path(), "constants.file");
        assert!(matches!(e, ScenarioError::MissingKey { .. }), "{e}");
        let e = parse(&format!("[constants]\nfile = \"x\"\nfiles = 1\n{MINIMAL}"));
        assert_eq!(e.key_path(), "constants.files");
        let e = parse(&format!("[constants]\nfile = 3\n{MINIMAL}"));
        assert_eq!(e.key_path(), "constants.file");
        // The overriding [bit] is checked against the included defaults, at its own key.
        let e = parse(&including("data/fitted.toml", None, "[bit]\nk3_n_m = -1\n"));
        assert_eq!(e.key_path(), "bit.k3_n_m");
    }

    mod properties {
        use super::*;
        use proptest::prelude::*;

        /// Tokens that stress the parser and the validation: literals TOML treats specially,
        /// structure characters, extreme numbers, and keys of the schema.
        const TOKENS: &[&str] = &[
            "nan",
            "-inf",
            "inf",
            "1e308",
            "-0",
            "0",
            "-1",
            "\"",
            "'",
            "[",
            "]",
            "[[",
            "]]",
            "{",
            "}",
            "=",
            ",",
            ".",
            "\n",
            "#",
            "\\",
            "\"\"\"",
            "soil",
            "layers",
            "kp",
            "\"rankine\"",
            "\"none\"",
            "true",
            "9223372036854775807",
            "-9223372036854775808",
            "1979-05-27",
            "é",
            "\u{0}",
        ];

        fn mutate(base: &str, edits: &[(usize, u8, usize)]) -> String {
            let mut chars: Vec<char> = base.chars().collect();
            for &(pos, op, tok) in edits {
                let at = if chars.is_empty() {
                    0
                } else {
                    pos % (chars.len() + 1)
                };
                let token: Vec<char> = TOKENS[tok % TOKENS.len()].chars().collect();
                match op % 3 {
                    0 => {
                        chars.splice(at..at, token);
                    }
                    1 => {
                        let end = (at + 1 + tok % 8).min(chars.len());
                        if at < end {
                            chars.drain(at..end);
                        }
                    }
                    _ => {
                        let end = (at + token.len()).min(chars.len());
                        chars.splice(at..end, token);
                    }
                }
            }
            chars.into_iter().collect()
        }

        proptest! {
            #[test]
            fn never_panics_on_arbitrary_text(text in any::<String>()) {
                let _ = parse_scenario(&text);
            }

            #[test]
            fn never_panics_on_toml_like_text(text in "[a-z_\\[\\]=\" .0-9\n{},-]{0,200}") {
                let _ = parse_scenario(&text);
            }

            #[test]
            fn never_panics_on_mutated_examples(
                which in 0usize..3,
                edits in proptest::collection::vec((any::<usize>(), any::<u8>(), any::<usize>()), 1..6),
            ) {
                let base = [BASELINE, LAYERED, GEOLOGY][which];
                let text = mutate(base, &edits);
                if let Err(e) = parse_scenario(&text) {
                    // Every content error names a key; only read/syntax errors may not.
                    let keyless = matches!(e, ScenarioError::Syntax { .. } | ScenarioError::Read { .. });
                    prop_assert!(keyless || !e.key_path().is_empty(),
                        "error without a key path: {e}");
                    let _ = e.to_string();
                }
            }
        }
    }

    /// `docs/scenario.md`'s `[bit]` table is the one generated from the constants' single
    /// declaration. `MUDPEN_BLESS_DOCS=1 cargo test --lib bit_docs_table` rewrites it.
    #[test]
    fn bit_docs_table_is_generated_from_the_table() {
        const BEGIN: &str =
            "<!-- bit-constants:begin (generated by mudpen_core::params::bit_constants_markdown) -->\n";
        const END: &str = "<!-- bit-constants:end -->";
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/scenario.md");
        let doc = std::fs::read_to_string(&path).unwrap();
        let a = doc.find(BEGIN).expect("begin marker") + BEGIN.len();
        let b = doc.find(END).expect("end marker");
        let table = mudpen_core::params::bit_constants_markdown();
        if std::env::var_os("MUDPEN_BLESS_DOCS").is_some() {
            let blessed = format!("{}{table}{}", &doc[..a], &doc[b..]);
            std::fs::write(&path, blessed).unwrap();
            return;
        }
        assert_eq!(&doc[a..b], table, "regenerate with MUDPEN_BLESS_DOCS=1");
        for key in mudpen_core::params::NUMERIC_KEYS {
            assert!(table.contains(&format!("| `{key}` |")), "{key}");
        }
    }
}
