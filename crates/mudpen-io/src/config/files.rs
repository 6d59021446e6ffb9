//! Reading input files: text, the directory relative references resolve against, the one
//! TOML deserialize with key-path errors, and included constants files.

use std::path::Path;

use serde::de::DeserializeOwned;

use super::error::{data_error, syntax_error, ScenarioError};

/// Reads a UTF-8 text file, or gives [`ScenarioError::Read`] with the path.
pub fn read_text(path: &Path) -> Result<String, ScenarioError> {
    read_utf8(path).map_err(|source| ScenarioError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads a text file. A file that is not UTF-8 is an [`InvalidData`](std::io::ErrorKind)
/// error that says where: the byte offset, and the line and column (1-based) of the first
/// byte that is not UTF-8.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("latin1.toml");
/// std::fs::write(&path, b"title = \"ok\"\nname = \"caf\xe9\"\n").unwrap();
/// let e = mudpen_io::config::read_utf8(&path).unwrap_err();
/// assert_eq!(
///     e.to_string(),
///     "not UTF-8 at byte 24 (line 2, column 12): the file must be UTF-8 text"
/// );
/// ```
pub fn read_utf8(path: &Path) -> std::io::Result<String> {
    let bytes = std::fs::read(path)?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let before = &e.as_bytes()[..at];
        let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
        let start = before
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1);
        // the column counts characters: the bytes before `at` are valid UTF-8
        let column = std::str::from_utf8(&before[start..]).map_or(0, |t| t.chars().count()) + 1;
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 at byte {at} (line {line}, column {column}): the file must be UTF-8 \
                 text"
            ),
        )
    })
}

/// The directory a file's relative references resolve against: its parent, or `.` for a bare
/// file name.
pub fn base_dir_of(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| Path::new("."))
}

/// Deserializes TOML text into any serde type, mapping syntax errors, unknown keys, missing
/// keys and wrong types into [`ScenarioError`] with the key path and value text.
///
/// This is the first half of [`parse_scenario`](super::stage::parse_scenario), public for other file formats that embed the
/// scenario types. Types should use `#[serde(deny_unknown_fields)]`.
pub fn from_toml_str<T: DeserializeOwned>(text: &str) -> Result<T, ScenarioError> {
    let de = toml::Deserializer::parse(text).map_err(|e| syntax_error(text, &e))?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let path = if path == "." { String::new() } else { path };
        data_error(text, path, e.into_inner())
    })
}
