//! A seeded family of field jobs: generated crossings drilled in an uncertain seabed, to
//! measure the surveyed closed loop ([`crate::ensemble::job_loop`]), with and without
//! learning, against the oracle ([`crate::ensemble::oracle`]) away from any one example.
//!
//! A **field job** ([`field_job`]) is a crossing of [`crate::crossing::generate`] (feasible
//! on its own nominal seabed by construction: a witness schedule threads it), the schedule
//! the planner finds for it on that nominal seabed, and the declared spreads ([`Spreads`]) of
//! the true seabed around it. A job whose nominal plan the planner does not find feasible is
//! no job a crew would start: the generator draws the next crossing (it counts them in
//! [`FieldJob::draws`]).
//!
//! A **sample** of a job ([`run_sample`]) draws a true seabed from the spreads
//! ([`FieldJob::draw_layers`]) and drills the job three ways in it, all with the default
//! settings of the surveyed loop ([`default_loop`]): the closed loop re-planning on the
//! nominal seabed, the same loop learning the seabed, with the same survey noise, and the
//! oracle that plans knowing the true seabed. The sample's stream depends on (seed, index)
//! alone ([`crate::ensemble::sample_seed`]).
//!
//! Two variants ([`FieldVariant`]): a layered seabed (the generator's two layers; each
//! boundary ±0.2 m, each cohesion lognormal σ 0.25, each friction angle ±2°), and a uniform
//! stiff clay (the preset `middle`, C = 50 kPa; its cohesion lognormal σ 0.25, its friction
//! angle ±2°), where the soil's strength, and so how far a steer bends, is what is uncertain.
//!
//! It implements no equation of the paper. Hand-written: the jobs are specific to this bit
//! and this loop.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::bore::BoreStage;
use crate::crossing::{generate, Crossing, GeneratorOptions, SeabedKind};
use crate::ensemble::{job_loop, oracle, sample_seed, BoreOutcome, SurveyedLoop};
use crate::error::StageError;
use crate::learning::LearningOptions;
use crate::mwd::SurveyTool;
use crate::params::{BitConstants, GuidingPlate};
use crate::planner::{PlanMargins, SearchOptions, ValidWreckSpec, WreckSpec};
use crate::seed::splitmix64;
use crate::soil::{Layer, Soil};
use crate::stats::standard_normal;

/// The seabed of a field family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldVariant {
    /// The generator's layered seabed ([`SeabedKind::Layered`]), every boundary, cohesion and
    /// friction angle uncertain.
    Layered,
    /// A uniform stiff clay ([`SeabedKind::Stiff`], C = 50 kPa), its cohesion and friction
    /// angle uncertain.
    Stiff,
}

impl FieldVariant {
    /// The variant's name: `layered` or `stiff`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Layered => "layered",
            Self::Stiff => "stiff",
        }
    }

    /// The declared spreads of the variant's true seabed around the nominal one.
    pub fn spreads(&self) -> Spreads {
        Spreads {
            layer_top_sd_m: 0.2,
            cohesion_ln_sd: 0.25,
            friction_sd_deg: 2.0,
        }
    }

    fn seabed(&self) -> SeabedKind {
        match self {
            Self::Layered => SeabedKind::Layered,
            Self::Stiff => SeabedKind::Stiff,
        }
    }
}

/// The declared spreads of a true seabed around the nominal one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spreads {
    /// Standard deviation of each layer boundary below the first (normal), m.
    pub layer_top_sd_m: f64,
    /// Standard deviation of ln C of each layer (lognormal around the nominal cohesion).
    pub cohesion_ln_sd: f64,
    /// Standard deviation of each layer's friction angle (normal), degrees.
    pub friction_sd_deg: f64,
}

/// Smallest thickness of a drawn layer, m: a boundary drawn closer than this to the one above
/// (or to the seabed) is drawn again.
pub const MIN_LAYER_THICKNESS_M: f64 = 0.1;

/// One field job.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldJob {
    /// The variant.
    pub variant: FieldVariant,
    /// The crossing, on its nominal seabed.
    pub crossing: Crossing,
    /// The planner's schedule on the nominal seabed (feasible there).
    pub schedule: Vec<BoreStage>,
    /// The spreads of the true seabed.
    pub spreads: Spreads,
    /// Crossings drawn until one had a feasible nominal plan (1: the first).
    pub draws: usize,
}

/// How many crossings [`field_job`] draws before it gives up.
pub const MAX_DRAWS: usize = 16;

/// The field job of `seed` (see the module doc) for the bit `constants` with the guiding
/// `plate`: the crossings of the generator's seeds derived from `seed` in turn, until the
/// planner finds a feasible plan on one's nominal seabed.
///
/// The V1 reference constants ([`BitConstants::V1`]) barely steer in the stiff clay (no
/// deflection below about 3 kN of propulsion), so the generator rarely makes a stiff
/// crossing for them; the shipped calibrated set (`data/calibrated.toml`) turns 2-5° a
/// steer there.
pub fn field_job(
    seed: u64,
    variant: FieldVariant,
    constants: &BitConstants,
    plate: &GuidingPlate,
) -> Result<FieldJob, StageError> {
    let opts = GeneratorOptions {
        constants: *constants,
        plate: *plate,
        ..GeneratorOptions::v1(variant.seabed(), true)
    };
    let mut state = seed ^ 0x6669_656c_645f_6a6f; // "field_jo": apart from the crossings' own seeds
    for draw in 1..=MAX_DRAWS {
        let crossing = generate(splitmix64(&mut state), &opts)?;
        let plan = crate::planner::plan(&crossing.wreck)?;
        if plan.report.feasible {
            return Ok(FieldJob {
                variant,
                crossing,
                schedule: plan.report.schedule,
                spreads: variant.spreads(),
                draws: draw,
            });
        }
    }
    Err(StageError::Param(crate::error::ParamError::new(
        "field.seed",
        seed as f64,
        "a seed whose crossings the planner threads on the nominal seabed (16 draws failed)",
    )))
}

impl FieldJob {
    /// The job's nominal wreck (the planner's view before anything is drilled).
    pub fn wreck(&self) -> &WreckSpec {
        &self.crossing.wreck
    }

    /// A true seabed drawn from the spreads around the nominal one: each cohesion
    /// C₀·exp(σ Z) (at most [`Soil::COHESION_PA`]'s maximum), each friction angle φ₀ + sd·Z
    /// within [0°, 60°], each boundary below the first z₀ + sd·Z, drawn again (up to 64
    /// times, then kept at the nominal) while it is within [`MIN_LAYER_THICKNESS_M`] of the
    /// boundary above. The unit weights are kept.
    pub fn draw_layers<F: FnMut() -> f64>(&self, normal: &mut F) -> Vec<Layer> {
        let s = self.spreads;
        let mut out = self.crossing.wreck.bore.layers.clone();
        for i in 0..out.len() {
            if i > 0 {
                let z0 = out[i].top_depth_m;
                let above = out[i - 1].top_depth_m;
                out[i].top_depth_m = (0..64)
                    .map(|_| z0 + s.layer_top_sd_m * normal())
                    .find(|z| *z >= above + MIN_LAYER_THICKNESS_M)
                    .unwrap_or(z0);
            }
            let soil = &mut out[i].soil;
            soil.cohesion_pa =
                (soil.cohesion_pa * (s.cohesion_ln_sd * normal()).exp()).min(Soil::COHESION_PA.max);
            let phi = soil.friction_angle_rad.to_degrees() + s.friction_sd_deg * normal();
            soil.friction_angle_rad = phi.clamp(0.0, 60.0).to_radians();
        }
        out
    }
}

impl FieldJob {
    /// Sample `index`'s true wreck under the family seed `seed` (its seabed drawn by
    /// [`Self::draw_layers`] from the sample's stream, [`sample_seed`]) and the rest of that
    /// stream, which supplies the survey noise.
    pub fn draw_sample(
        &self,
        seed: u64,
        index: u64,
    ) -> Result<(ValidWreckSpec, Xoshiro256PlusPlus), StageError> {
        let mut rng = Xoshiro256PlusPlus::from_seed(sample_seed(seed, index));
        let layers = self.draw_layers(&mut || standard_normal(&mut rng));
        let nominal = self.wreck();
        let truth = ValidWreckSpec::new(WreckSpec {
            bore: crate::bore::BoreSpec {
                layers,
                ..nominal.bore.clone()
            },
            ..nominal.clone()
        })?;
        Ok((truth, rng))
    }
}

/// The surveyed loop with every setting at its default, as `mudpen ensemble` runs it without
/// any key of `[ensemble.closed_loop]` but the survey tool's table: the default survey tool
/// (MWD-grade, one station per metre), the default learning, the re-plans with `search` (the
/// wreck's own), re-planning when the remainder in hand fails, repairing first, and the
/// default margins.
pub fn default_loop(search: SearchOptions) -> SurveyedLoop {
    SurveyedLoop {
        tool: SurveyTool::default(),
        learning: LearningOptions::default(),
        search,
        replan_only_when_infeasible: true,
        repair: true,
        margins: PlanMargins::default(),
    }
}

/// One sample of a field job: the three policies in the same true seabed.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldSample {
    /// The true seabed drawn.
    pub layers: Vec<Layer>,
    /// The closed loop re-planning on the nominal seabed.
    pub closed: BoreOutcome,
    /// The same loop learning the seabed, with the same survey noise.
    pub learning: BoreOutcome,
    /// The oracle: planned knowing the true seabed.
    pub oracle: BoreOutcome,
    /// The constraints the closed loop's bore breaks, in words (empty on success).
    pub closed_violations: Vec<String>,
    /// The constraints the learning loop's bore breaks, in words (empty on success).
    pub learning_violations: Vec<String>,
    /// The learning loop's last strength factors (empty: it observed no steer).
    pub factors: Vec<f64>,
}

/// Sample `index` of `job` under the family seed `seed` (see the module doc), with the loop
/// settings `cfg` (normally [`default_loop`]).
pub fn run_sample(
    job: &FieldJob,
    cfg: &SurveyedLoop,
    seed: u64,
    index: u64,
) -> Result<FieldSample, StageError> {
    let (truth, noise) = job.draw_sample(seed, index)?;
    let layers = truth.spec().bore.layers.clone();
    let nominal = job.wreck();
    // both loops see the same survey noise: they differ by the learning alone
    let mut n = noise.clone();
    let closed = job_loop(&truth, nominal, &job.schedule, cfg, false, &mut || {
        standard_normal(&mut n)
    })?;
    let mut n = noise;
    let learning = job_loop(&truth, nominal, &job.schedule, cfg, true, &mut || {
        standard_normal(&mut n)
    })?;
    let oracle = oracle(&truth, &nominal.search)?;
    Ok(FieldSample {
        layers,
        closed: closed.outcome,
        learning: learning.outcome,
        oracle,
        closed_violations: closed.violations,
        learning_violations: learning.violations,
        factors: learning.factors.map(|f| f.factors).unwrap_or_default(),
    })
}

/// The successes of one job's samples, and the discordant pairs of learning against none.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FieldTally {
    /// Samples run.
    pub samples: u64,
    /// Closed-loop successes.
    pub closed: u64,
    /// Successes with learning.
    pub learning: u64,
    /// Oracle successes.
    pub oracle: u64,
    /// Samples learning threaded and the closed loop did not.
    pub learning_only: u64,
    /// Samples the closed loop threaded and learning did not.
    pub closed_only: u64,
}

impl FieldTally {
    /// Adds a sample.
    pub fn add(&mut self, s: &FieldSample) {
        let (c, l) = (s.closed.success, s.learning.success);
        self.samples += 1;
        self.closed += u64::from(c);
        self.learning += u64::from(l);
        self.oracle += u64::from(s.oracle.success);
        self.learning_only += u64::from(l && !c);
        self.closed_only += u64::from(c && !l);
    }

    /// Adds another tally.
    pub fn merge(&mut self, o: &FieldTally) {
        self.samples += o.samples;
        self.closed += o.closed;
        self.learning += o.learning;
        self.oracle += o.oracle;
        self.learning_only += o.learning_only;
        self.closed_only += o.closed_only;
    }

    /// `successes` as a share of the oracle's (1 when the oracle threads none and neither
    /// does the loop; 0 when it threads none and the loop does, which cannot happen when
    /// the oracle's planner finds every plan there is).
    pub fn of_oracle(&self, successes: u64) -> f64 {
        if self.oracle == 0 {
            return if successes == 0 { 1.0 } else { 0.0 };
        }
        successes as f64 / self.oracle as f64
    }

    /// McNemar's exact p-value of learning against the loop without it
    /// ([`crate::stats::mcnemar_exact_p`]).
    pub fn mcnemar_p(&self) -> f64 {
        crate::stats::mcnemar_exact_p(self.learning_only, self.closed_only)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::SplitMix64;

    fn v1() -> (BitConstants, GuidingPlate) {
        let o = GeneratorOptions::v1(SeabedKind::Layered, true);
        (o.constants, o.plate)
    }

    /// Same seed, same job; every job's nominal plan threads its nominal seabed (the V1
    /// constants: the stiff variant with the shipped ones is tested in `tests/it/field.rs`).
    #[test]
    fn jobs_are_seeded_and_plannable() {
        let (c, p) = v1();
        {
            let variant = FieldVariant::Layered;
            for seed in 0..2 {
                let a = field_job(seed, variant, &c, &p).unwrap();
                assert_eq!(a, field_job(seed, variant, &c, &p).unwrap());
                let run = crate::bore::run_bore(
                    &a.wreck().bore,
                    &a.schedule,
                    crate::bore::Detail::Stations,
                )
                .unwrap();
                let r = crate::planner::BoreReport::assess(a.wreck(), a.schedule.clone(), run);
                assert!(r.feasible, "{variant:?} seed {seed}: {}", r.reason);
                let layers = &a.wreck().bore.layers;
                assert_eq!(layers.len(), 2);
            }
        }
    }

    /// The tally counts the discordant pairs both ways, and its shares of the oracle are
    /// those of the counts.
    #[test]
    fn the_tally_pairs_the_samples() {
        let ok = BoreOutcome {
            success: true,
            clearance_min_m: None,
            exit_error_m: 0.0,
            bore_length_m: 1.0,
            stages: 1,
            replans: 0,
            repairs: 0,
        };
        let bad = BoreOutcome {
            success: false,
            ..ok
        };
        let sample = |c: BoreOutcome, l: BoreOutcome, o: BoreOutcome| FieldSample {
            layers: Vec::new(),
            closed: c,
            learning: l,
            oracle: o,
            closed_violations: Vec::new(),
            learning_violations: Vec::new(),
            factors: Vec::new(),
        };
        let mut t = FieldTally::default();
        for s in [
            sample(ok, ok, ok),
            sample(bad, ok, ok),
            sample(bad, ok, ok),
            sample(ok, bad, ok),
            sample(bad, bad, bad),
        ] {
            t.add(&s);
        }
        assert_eq!((t.samples, t.closed, t.learning, t.oracle), (5, 2, 3, 4));
        assert_eq!((t.learning_only, t.closed_only), (2, 1));
        assert_eq!(t.of_oracle(t.closed), 0.5);
        assert_eq!(t.mcnemar_p(), crate::stats::mcnemar_exact_p(2, 1));
        let mut both = t;
        both.merge(&t);
        assert_eq!(both.samples, 10);
        assert_eq!(both.learning_only, 4);
        assert_eq!(FieldTally::default().of_oracle(0), 1.0);
    }

    /// The drawn seabeds have the declared spreads (over 4000 draws: the sd of ln C and of
    /// φ, and of a boundary, within 5 % of the declared ones, their means within 4 standard
    /// errors), and every draw is a valid seabed.
    #[test]
    fn draws_have_the_declared_spreads() {
        let (c, p) = v1();
        let job = field_job(0, FieldVariant::Layered, &c, &p).unwrap();
        let nominal = job.wreck().bore.layers.clone();
        let s = job.spreads;
        let mut rng = SplitMix64(7);
        let n = 4000;
        let (mut lc, mut phi, mut top) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..n {
            let l = job.draw_layers(&mut || standard_normal(&mut rng));
            crate::soil::validate_layers(&l, "seabed").unwrap();
            lc.push((l[1].soil.cohesion_pa / nominal[1].soil.cohesion_pa).ln());
            phi.push(
                (l[0].soil.friction_angle_rad - nominal[0].soil.friction_angle_rad).to_degrees(),
            );
            top.push(l[1].top_depth_m - nominal[1].top_depth_m);
        }
        for (name, x, sd) in [
            ("ln C", &lc, s.cohesion_ln_sd),
            ("phi", &phi, s.friction_sd_deg),
            ("top", &top, s.layer_top_sd_m),
        ] {
            let m = x.iter().sum::<f64>() / n as f64;
            let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1) as f64;
            assert!(
                (v.sqrt() / sd - 1.0).abs() < 0.05,
                "{name}: sd {}",
                v.sqrt()
            );
            assert!(m.abs() < 4.0 * sd / (n as f64).sqrt(), "{name}: mean {m}");
        }
    }
}
