//! Constants files (`data/calibrated.toml`, a scenario's `[constants] file`): one constant
//! set for the paper's studies and at most one declared A/B/C group constant.

use mudpen_core::params::BitConstants;
use mudpen_core::stage::SolverOptions;
use mudpen_core::StageError;
use serde::Deserialize;
use std::path::Path;

use super::error::ScenarioError;
use super::files::read_text;

/// One constant set for every study, plus at most one declared group constant for A, B, C.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperConstants {
    /// The constants of studies D, E and F (and A, B, C but for the group constant).
    pub bit: BitConstants,
    /// The one extra constant of the A/B/C group: a `[bit]` key and its value.
    pub group_abc: Option<(String, f64)>,
    /// Initial depth H0, m (docs/model.md §8 pins 1.0 m from IV.A's 1225 N).
    pub initial_depth_m: f64,
    /// Integration settings of every case.
    pub solver: SolverOptions,
}

impl PaperConstants {
    /// The reference closure with the V1 constants and no group constant.
    pub fn reference() -> Self {
        Self {
            bit: BitConstants::V1,
            group_abc: None,
            initial_depth_m: 1.0,
            solver: SolverOptions::default(),
        }
    }

    /// The constants of a study (`"A"`..`"F"`): the group constant applies to A, B and C.
    pub fn for_study(&self, study: &str) -> Result<BitConstants, StageError> {
        let mut c = self.bit;
        if matches!(study, "A" | "B" | "C") {
            if let Some((key, value)) = &self.group_abc {
                c.set(key, *value)?;
            }
        }
        Ok(c)
    }
}

/// The on-disk form of a [`PaperConstants`] set (`data/calibrated.toml`).
///
/// ```toml
/// initial_depth_m = 1.0          # H0, m
/// [bit]                          # every [bit] key of a scenario; absent keys take V1
/// k3_n_m = 27700.0
/// [group_abc]                    # at most one key: the declared A/B/C group constant
/// k3_n_m = 9000.0
/// ```
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperConstantsToml {
    /// Initial depth H0, m. Default 1.0.
    pub initial_depth_m: Option<f64>,
    /// The constant set (scenario `[bit]` keys).
    #[serde(default)]
    pub bit: super::bit::BitTable,
    /// The one declared A/B/C group constant.
    #[serde(default)]
    pub group_abc: std::collections::BTreeMap<String, f64>,
}

impl PaperConstants {
    /// Parses a constants file (see [`PaperConstantsToml`]); errors name the key path.
    pub fn from_toml_str(text: &str) -> Result<Self, super::error::ScenarioError> {
        use super::error::ScenarioError;
        let t: PaperConstantsToml = super::files::from_toml_str(text)?;
        let bit = t.bit.to_core("bit")?;
        let h0 = t.initial_depth_m.unwrap_or(1.0);
        if !(h0.is_finite() && h0 >= 0.0) {
            return Err(ScenarioError::out_of_range(
                "initial_depth_m",
                h0,
                "a finite depth >= 0 m",
            ));
        }
        if t.group_abc.len() > 1 {
            return Err(ScenarioError::out_of_range(
                "group_abc",
                t.group_abc.len() as f64,
                "at most one declared A/B/C group constant (docs/model.md §8)",
            ));
        }
        let group_abc = t.group_abc.into_iter().next();
        if let Some((key, value)) = &group_abc {
            let mut c = bit;
            c.set(key, *value).map_err(|e| {
                ScenarioError::out_of_range(format!("group_abc.{key}"), e.value, e.expected)
            })?;
        }
        Ok(Self {
            bit,
            group_abc,
            initial_depth_m: h0,
            solver: SolverOptions::default(),
        })
    }

    /// Renders the set as a constants file that [`Self::from_toml_str`] reads back exactly:
    /// every `[bit]` key of [`BitConstants::entries`], numbers in Rust's round-trip spelling.
    pub fn to_toml(&self) -> String {
        use mudpen_core::params::BitValue;
        let mut out = format!("initial_depth_m = {:?}\n\n[bit]\n", self.initial_depth_m);
        for (key, value) in self.bit.entries() {
            match value {
                BitValue::Number(v) => out.push_str(&format!("{key} = {v:?}\n")),
                BitValue::Option(s) => out.push_str(&format!("{key} = \"{s}\"\n")),
            }
        }
        if let Some((key, value)) = &self.group_abc {
            out.push_str(&format!("\n[group_abc]\n{key} = {value:?}\n"));
        }
        out
    }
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
