//! The errors of every input file: [`ScenarioError`] (key path, value, what was expected) and
//! the plumbing that turns the `toml` crate's errors into it.

use std::path::PathBuf;

use mudpen_core::error::ParamError;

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

/// A core range error as a file's error: when it names `key_path`, the key whose value the core
/// checked after a unit conversion (degrees to radians and back), the value is `written`, the
/// number as the file gives it; any other key keeps the core's value.
pub(crate) fn as_written(e: ParamError, key_path: &str, written: f64) -> ScenarioError {
    let value = if e.name == key_path { written } else { e.value };
    ScenarioError::out_of_range(e.name.to_string(), value, e.expected)
}

/// Formats a number the way a user would write it in TOML: `nan`, `inf`, `-inf`, plain
/// decimals in the usual range, exponent notation for very small or large magnitudes.
pub(crate) fn format_number(v: f64) -> String {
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

pub(crate) fn syntax_error(text: &str, e: &toml::de::Error) -> ScenarioError {
    let (line, column) = e.span().map_or((1, 1), |s| line_column(text, s.start));
    ScenarioError::Syntax {
        line,
        column,
        message: e.message().trim().to_owned(),
    }
}

/// 1-based line and column (in characters) of byte offset `at`; never panics.
pub(crate) fn line_column(text: &str, at: usize) -> (usize, usize) {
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
pub(crate) fn value_text(text: &str, span: Option<std::ops::Range<usize>>) -> String {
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
pub(crate) fn quoted_words(message: &str, after: &str) -> Vec<String> {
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

pub(crate) fn join_path(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_owned()
    } else {
        format!("{path}.{key}")
    }
}

/// Turns a `toml` deserialization error at `path` into a [`ScenarioError`], recognising
/// serde's standard messages for unknown fields, missing fields and unknown variants.
pub(crate) fn data_error(text: &str, path: String, e: toml::de::Error) -> ScenarioError {
    let value = value_text(text, e.span());
    value_error(path, value, e)
}

/// As [`data_error`], with the value's text already known.
pub(crate) fn value_error(path: String, value: String, e: toml::de::Error) -> ScenarioError {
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

pub(crate) fn check(
    ok: bool,
    path: &str,
    key: &str,
    value: f64,
    expected: &str,
) -> Result<(), ScenarioError> {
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
