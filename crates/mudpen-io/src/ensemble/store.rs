//! The output directory: its layout and the manifest `ensemble.json` that a resume or a merge checks.

use super::BORE_OUTCOMES;
use super::FORMAT;
use super::MANIFEST_JSON;
use super::STAGE_OUTCOMES;
use anyhow::bail;
use anyhow::Context;
use anyhow::Result;
use serde::Deserialize;
use serde::Serialize;
use std::path::Path;

/// The columns of `samples.csv`, and what each means to the summary.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Layout {
    pub(crate) kind: String,
    pub(crate) inputs: Vec<String>,
    pub(crate) closed_loop: bool,
    /// The surveyed closed loop with learning (`learn_` columns).
    pub(crate) learning: bool,
    /// The oracle bound (`oracle_` columns).
    pub(crate) oracle: bool,
    /// Job: the wires' names, in `[[wires]]` order.
    pub(crate) wires: Vec<String>,
}

/// What a column contributes to the summary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Role {
    Index,
    Input,
    /// A numeric outcome of group g (stage: 0; bore: 0 open, 1 closed).
    Outcome(usize),
    /// A 0/1 success flag of group g.
    Flag(usize),
    Label,
    Error,
}

impl Layout {
    pub(crate) fn loops(&self) -> Vec<&'static str> {
        if self.kind == "job" {
            let mut v = vec!["closed"];
            if self.learning {
                v.push("learn");
            }
            if self.oracle {
                v.push("oracle");
            }
            v
        } else if self.kind == "stage" {
            vec![]
        } else if self.closed_loop {
            let mut v = vec!["open", "closed"];
            if self.learning {
                v.push("learn");
            }
            if self.oracle {
                v.push("oracle");
            }
            v
        } else {
            vec!["open"]
        }
    }

    pub(crate) fn columns_with_roles(&self) -> Vec<(String, Role)> {
        let mut c = vec![("sample".to_owned(), Role::Index)];
        c.extend(self.inputs.iter().map(|k| (k.clone(), Role::Input)));
        if self.kind == "job" {
            for (g, prefix) in self.loops().into_iter().enumerate() {
                c.push((format!("{prefix}_all"), Role::Flag(g)));
                c.push((format!("{prefix}_threaded"), Role::Outcome(g)));
                if prefix != "oracle" {
                    c.push((format!("{prefix}_redrills"), Role::Outcome(g)));
                }
                c.extend(
                    self.wires
                        .iter()
                        .map(|w| (format!("{prefix}_wire_{w}"), Role::Outcome(g))),
                );
            }
        } else if self.kind == "stage" {
            c.extend(
                STAGE_OUTCOMES
                    .iter()
                    .map(|q| (q.key().to_owned(), Role::Outcome(0))),
            );
            c.push(("end_reason".into(), Role::Label));
        } else {
            for (g, prefix) in self.loops().into_iter().enumerate() {
                c.push((format!("{prefix}_success"), Role::Flag(g)));
                c.extend(
                    BORE_OUTCOMES
                        .iter()
                        .map(|k| (format!("{prefix}_{k}"), Role::Outcome(g))),
                );
            }
        }
        c.push(("error".into(), Role::Error));
        c
    }

    pub(crate) fn columns(&self) -> Vec<String> {
        self.columns_with_roles()
            .into_iter()
            .map(|(n, _)| n)
            .collect()
    }

    pub(crate) fn header(&self) -> String {
        self.columns().join(",")
    }
}

/// `ensemble.json`: what a directory holds. Equal manifests mean interchangeable rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Manifest {
    pub(crate) format: String,
    pub(crate) kind: String,
    pub(crate) title: Option<String>,
    pub(crate) seed: u64,
    pub(crate) samples: u64,
    /// [K, N] (1-based K) of a shard; `None` for a whole run or a merge.
    pub(crate) shard: Option<[u64; 2]>,
    pub(crate) first_sample: u64,
    pub(crate) end_sample: u64,
    pub(crate) fingerprint: String,
    pub(crate) inputs: Vec<String>,
    pub(crate) closed_loop: bool,
    #[serde(default, skip_serializing_if = "is_false")]
    pub(crate) learning: bool,
    #[serde(default, skip_serializing_if = "is_false")]
    pub(crate) oracle: bool,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(crate) wires: Vec<String>,
    pub(crate) columns: Vec<String>,
    pub(crate) context: serde_json::Value,
}

pub(crate) fn is_false(b: &bool) -> bool {
    !*b
}

impl Manifest {
    /// `new` is this unsharded run grown to more samples, and otherwise the same. Sample i
    /// depends on (seed, i) alone, so the rows already written stay valid.
    pub(crate) fn grows_into(&self, new: &Manifest) -> bool {
        self.shard.is_none()
            && new.shard.is_none()
            && new.samples > self.samples
            && *new
                == Manifest {
                    samples: new.samples,
                    end_sample: new.end_sample,
                    ..self.clone()
                }
    }

    pub(crate) fn layout(&self) -> Layout {
        Layout {
            kind: self.kind.clone(),
            inputs: self.inputs.clone(),
            closed_loop: self.closed_loop,
            learning: self.learning,
            oracle: self.oracle,
            wires: self.wires.clone(),
        }
    }

    pub(crate) fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(MANIFEST_JSON);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let m: Self = serde_json::from_str(&text)
            .with_context(|| format!("{}: not an ensemble manifest", path.display()))?;
        if m.format != FORMAT {
            bail!(
                "{}: format {:?}, expected {FORMAT:?}",
                path.display(),
                m.format
            );
        }
        if m.columns != m.layout().columns() {
            bail!(
                "{}: the columns do not match kind and inputs",
                path.display()
            );
        }
        Ok(m)
    }

    pub(crate) fn bytes(&self) -> Result<Vec<u8>> {
        let mut v = serde_json::to_vec_pretty(self)?;
        v.push(b'\n');
        Ok(v)
    }
}

// ---------------------------------------------------------------------------------------------
