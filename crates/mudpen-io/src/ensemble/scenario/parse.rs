//! Reading an ensemble file: [`load_ensemble`] and [`parse_ensemble_in`] build the base and the
//! varied inputs and check them against each other.

use super::base::{Base, EnsembleScenario};
use super::bases::{bore_base_of, is_wire_file, job_base_of, stage_base_of, wire_base_of};
use super::vary::Vary;
use super::vary_check::vary_of;
use crate::config::base_dir_of;
use crate::config::from_toml_str;
use crate::config::read_text;
use crate::config::ScenarioError;
use crate::ensemble::schema::EnsembleFileToml;
use crate::ensemble::schema::KindToml;
use anyhow::Result;
use mudpen_core::params::key::ParamKey;
use std::path::Path;

/// Reads and validates an ensemble file; the base and schedule files resolve relative to it.
pub fn load_ensemble(path: &Path) -> Result<EnsembleScenario, ScenarioError> {
    let text = read_text(path)?;
    parse_ensemble_in(&text, base_dir_of(path))
}

/// Parses and validates an ensemble file's text; `base_dir` resolves its file references.
/// The only I/O is reading the base scenario and the schedule.
pub fn parse_ensemble_in(text: &str, base_dir: &Path) -> Result<EnsembleScenario, ScenarioError> {
    let t: EnsembleFileToml = from_toml_str(text)?;
    let e = &t.ensemble;
    let base_path = base_dir.join(&e.base);
    let included = |source: ScenarioError| ScenarioError::Included {
        key_path: "ensemble.base".into(),
        file: e.base.clone(),
        path: base_path.clone(),
        source: Box::new(source),
    };
    let (base, base_title) = match e.kind {
        KindToml::Stage => stage_base_of(e, &base_path, &included)?,
        KindToml::Job => (Base::Job(Box::new(job_base_of(e, &base_path)?)), None),
        KindToml::Bore if is_wire_file(&base_path) => (
            Base::Wire(Box::new(wire_base_of(e, base_dir, &base_path)?)),
            None,
        ),
        KindToml::Bore => bore_base_of(e, base_dir, &base_path, &included)?,
    };
    let (constants, layers) = base.inputs();
    if !matches!(e.kind, KindToml::Job) && e.job.is_some() {
        return Err(ScenarioError::Conflict {
            key_path: "ensemble.job".into(),
            message: "only a job ensemble (kind = \"job\") has [ensemble.job]".into(),
        });
    }
    let mut vary: Vec<Vary> = Vec::with_capacity(e.vary.len());
    for (i, v) in e.vary.iter().enumerate() {
        let p = format!("ensemble.vary[{i}]");
        let item = vary_of(v, &p, &constants, &layers)?;
        if let Some(j) = vary.iter().position(|o| o.target == item.target) {
            return Err(ScenarioError::Conflict {
                key_path: format!("{p}.target"),
                message: format!(
                    "{} is already varied by ensemble.vary[{j}]",
                    item.target.short_path()
                ),
            });
        }
        vary.push(item);
    }
    refuse_horizon_tops(&base, &vary)?;
    Ok(EnsembleScenario {
        title: t.title.or(base_title),
        base,
        vary,
    })
}

/// Refuses `[[ensemble.vary]]` targets `seabed.layers[i].top_depth_m` of a site layer whose
/// top is a horizon grid (`seabed.layers[i].horizon`): the grid is that layer's top, and its
/// `top_depth_m` is a placeholder that nothing reads, so varying it would vary nothing.
pub(crate) fn refuse_horizon_tops(base: &Base, vary: &[Vary]) -> Result<(), ScenarioError> {
    let site = match base {
        Base::Job(j) => &j.job.site,
        Base::Wire(w) => &w.wire.site,
        Base::Stage(_) | Base::Bore { .. } => return Ok(()),
    };
    for (k, v) in vary.iter().enumerate() {
        let ParamKey::LayerTop {
            epoch: 0,
            layer: index,
        } = v.target
        else {
            continue;
        };
        if let Some(Some(h)) = site.horizons.get(index) {
            return Err(ScenarioError::InvalidValue {
                key_path: format!("ensemble.vary[{k}].target"),
                value: format!("\"{}\"", v.target.short_path()),
                message: format!(
                    "the site ({}) gives seabed.layers[{index}]'s top as a horizon grid \
                     (horizon = \"{}\"), not a depth below the mudline: its top_depth_m \
                     cannot vary; vary the layer's soil (cohesion_pa, friction_angle_deg, \
                     unit_weight_n_m3), or give the layer a top_depth_m instead of the \
                     horizon in the site file",
                    site.path.display(),
                    h.file
                ),
            });
        }
    }
    Ok(())
}
