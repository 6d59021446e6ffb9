//! `[bit]` tables: bit constants as written, merged over defaults before one deserialize.

use mudpen_core::params::BitConstants;
use serde::Deserialize;

use super::error::{join_path, value_error, ScenarioError};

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
