//! What an ensemble's samples simulate: the [`Base`] (a stage, a wreck's bore, a wire or a
//! job), its surveyed loop, and the validated [`EnsembleScenario`] with the draws of a sample's
//! inputs.

use super::vary::Vary;
use crate::ensemble::job::JobBase;
use crate::site::Wire;
use anyhow::Result;
use mudpen_core::bore::BoreStage;
use mudpen_core::ensemble::sample_seed;
use mudpen_core::ensemble::ClosedLoop;
use mudpen_core::ensemble::SurveyedLoop;
use mudpen_core::params::BitConstants;
use mudpen_core::planner::ValidWreckSpec;
use mudpen_core::soil::Layer;
use mudpen_core::stage::StageSpec;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::fmt;
use std::sync::Arc;

/// What one sample simulates.
// the bore variant carries the surveyed loop's settings inline (a few hundred bytes, one
// value per ensemble): boxing them would buy nothing
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Base {
    /// One steering stage (the run scenario's stage, on the fast path).
    Stage(Box<StageSpec>),
    /// A bore schedule through a wreck.
    Bore {
        /// The nominal wreck.
        wreck: Box<ValidWreckSpec>,
        /// The nominal schedule from `ensemble.schedule` (`None`: plan it).
        schedule: Option<Vec<BoreStage>>,
        /// The closed loop, if configured.
        closed_loop: Option<ClosedLoop>,
        /// The surveyed closed loop (`[ensemble.closed_loop.survey_tool]`), which replaces
        /// `closed_loop`'s noisy fixes, with learning and the oracle bound as configured.
        job: Option<JobLoop>,
        /// `[ensemble.robust]`: (scoring seabeds, seed, generators) of a robust nominal plan.
        robust: Option<(u64, u64, u64)>,
    },
    /// Every wire of a lifting job, drilled in order on one drawn seabed.
    Job(Box<JobBase>),
    /// A bore ensemble of a wire file: the wire drilled under its site's hull mesh and
    /// mudline, judged in 3D (`kind = "bore"` with a wire file as the base).
    Wire(Box<WireBase>),
}

/// The base of a bore ensemble of a wire file.
#[derive(Clone)]
pub struct WireBase {
    /// The wire and its site.
    pub wire: Arc<Wire>,
    /// The nominal schedule from `ensemble.schedule` (`None`: planned under the site).
    pub schedule: Option<Vec<BoreStage>>,
    /// `[ensemble.robust]`: (scoring seabeds, seed, generators) of a robust nominal plan
    /// (`mudpen plan WIRE.toml --robust`), which the open loop drills.
    pub robust: Option<(u64, u64, u64)>,
    /// The surveyed closed loop, with learning and the oracle as configured (`None`: the
    /// open loop only).
    pub surveyed: Option<JobLoop>,
    /// The wire's bit constants (its wire-frame job's).
    pub constants: BitConstants,
    /// The wire's layers below the mudline.
    pub layers: Vec<Layer>,
}

impl fmt::Debug for WireBase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // the site by its files and seabed; its mesh enters the fingerprint as a digest
        f.debug_struct("WireBase")
            .field("wire", &self.wire.path)
            .field("toml", &self.wire.toml)
            .field("site", &self.wire.site.path)
            .field("seabed", &self.wire.site.seabed)
            .field("schedule", &self.schedule)
            .field("robust", &self.robust)
            .field("surveyed", &self.surveyed)
            .field("constants", &self.constants)
            .field("layers", &self.layers)
            .finish()
    }
}

impl PartialEq for WireBase {
    fn eq(&self, o: &Self) -> bool {
        self.wire.path == o.wire.path
            && self.wire.toml == o.wire.toml
            && self.wire.site.path == o.wire.site.path
            && self.wire.site.seabed == o.wire.site.seabed
            && self.schedule == o.schedule
            && self.robust == o.robust
            && self.surveyed == o.surveyed
            && self.constants == o.constants
            && self.layers == o.layers
    }
}

/// The surveyed closed loop of a bore ensemble.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JobLoop {
    /// Survey tool, learning settings and the re-plans' search.
    pub surveyed: SurveyedLoop,
    /// Also run the loop with learning.
    pub learning: bool,
    /// Also plan each sample on its true seabed.
    pub oracle: bool,
}

/// A parsed and validated ensemble file.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleScenario {
    /// Title (the ensemble file's, else the base's).
    pub title: Option<String>,
    /// The base.
    pub base: Base,
    /// The uncertain inputs, in draw order.
    pub vary: Vec<Vary>,
}

impl EnsembleScenario {
    /// The inputs of sample `index` under `seed`: the base's bit constants and layers with
    /// every `vary` input drawn, exactly as the sample's row draws them (the same stream and
    /// order), and the first input a target refused, if any.
    pub fn draw_inputs(&self, seed: u64, index: u64) -> (BitConstants, Vec<Layer>, Option<String>) {
        let mut rng = Xoshiro256PlusPlus::from_seed(sample_seed(seed, index));
        let (mut constants, mut layers) = self.base.inputs();
        let mut error = None;
        for v in &self.vary {
            let (_, e) = v.sample(&mut rng, &mut constants, &mut layers);
            if error.is_none() {
                error = e;
            }
        }
        (constants, layers, error)
    }

    /// The sampled wreck of sample `index` under `seed` (a bore ensemble): the nominal wreck
    /// with the drawn constants and seabed; `Err` with the reason for a sample whose inputs
    /// are invalid (as a row would record it).
    pub fn draw_wreck(&self, seed: u64, index: u64) -> Result<ValidWreckSpec, String> {
        let Base::Bore { wreck, .. } = &self.base else {
            return Err("a stage ensemble has no wreck".into());
        };
        let (constants, layers, error) = self.draw_inputs(seed, index);
        if let Some(e) = error {
            return Err(e);
        }
        let mut w = wreck.spec().clone();
        w.bore.constants = constants;
        w.bore.layers = layers;
        ValidWreckSpec::new(w).map_err(|e| e.to_string())
    }
}

impl Base {
    /// The base's bit constants and layers (what the targets address).
    pub fn inputs(&self) -> (BitConstants, Vec<Layer>) {
        match self {
            Base::Stage(s) => (s.constants, s.seabed.layers.clone()),
            Base::Bore { wreck, .. } => (wreck.bore.constants, wreck.bore.layers.clone()),
            Base::Job(j) => (j.constants, j.layers.clone()),
            Base::Wire(w) => (w.constants, w.layers.clone()),
        }
    }

    pub(crate) fn kind(&self) -> &'static str {
        match self {
            Base::Stage(_) => "stage",
            Base::Bore { .. } | Base::Wire(_) => "bore",
            Base::Job(_) => "job",
        }
    }
}
