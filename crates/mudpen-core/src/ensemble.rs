//! Ensembles: the pure half of Monte Carlo runs over uncertain soils and constants.
//!
//! This module owns what an ensemble sample *is* and what its outcome is. Sampling (random streams, distributions) and files live in the
//! I/O layer (`mudpen_io::ensemble`); everything here takes data and returns data, and uses no
//! random numbers of its own:
//!
//! - [`Target`]: an uncertain input addressed by its scenario key path
//!   (`seabed.layers[1].top_depth_m`, `bit.k3_n_m`), read from and applied to the bit
//!   constants and the layers of a stage or a bore;
//! - [`sample_seed`]: the seed of sample i's random stream, a SplitMix64 mix of (seed, i)
//!   alone, so that a sample does not depend on the thread count, the shard or a resume;
//! - [`shard_range`]: the contiguous block of sample indices of shard K of N;
//! - [`open_loop`] and [`closed_loop`]: the outcome of a bore schedule replayed in a sampled
//!   soil ([`BoreOutcome`]), without and with noisy position fixes that re-plan the rest of
//!   the job with [`crate::planner::plan_from`].
//!
//! The streaming statistics that summarise many samples (moments, the Wilson interval, exact
//! quantiles) are [`crate::stats`].
//!
//! It implements no equation of the paper: the physics is [`crate::stage`], [`crate::bore`]
//! and [`crate::planner`]. The standard normal deviates of the closed loop come from the
//! caller.

use std::ops::Range;

use nalgebra::Vector3;

use crate::bore::{
    attitude_from_axes, inc_azi, tangent, toolface_direction, BitPose, BoreRun, BoreStage,
    BoreStation, Detail, StageRecord, SteerSpan, Surfacing,
};
use crate::error::{ParamError, StageError};
use crate::learning::{fit, fit_from, scaled_layers, LearningOptions, Observation, SoilFactors};
use crate::mwd::{estimate, measure, survey_points, PoseEstimate, SurveyTool};
use crate::params::key::{ParamKey, SoilProperty};
use crate::params::BitConstants;
use crate::planner::{PlanMargins, SearchOptions, SoFar, ValidWreckSpec, WreckSpec};
use crate::seed::splitmix64;
use crate::soil::Layer;
use crate::survey::{dogleg_rad, Station};

// ---------------------------------------------------------------------------------------------
// Targets
// ---------------------------------------------------------------------------------------------

/// A soil property of a layer that an ensemble can vary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LayerProperty {
    /// Cohesion C, Pa (`cohesion_pa`).
    Cohesion,
    /// Internal friction angle φ, degrees at the edge (`friction_angle_deg`).
    FrictionAngle,
    /// Unit weight γ, N/m³ (`unit_weight_n_m3`).
    UnitWeight,
    /// Depth of the layer's top below the seabed, m (`top_depth_m`).
    TopDepth,
}

impl LayerProperty {
    /// The scenario key of the property.
    pub fn key(&self) -> &'static str {
        match self {
            Self::Cohesion => "cohesion_pa",
            Self::FrictionAngle => "friction_angle_deg",
            Self::UnitWeight => "unit_weight_n_m3",
            Self::TopDepth => "top_depth_m",
        }
    }

    /// Every property, in key order.
    pub const ALL: [Self; 4] = [
        Self::Cohesion,
        Self::FrictionAngle,
        Self::UnitWeight,
        Self::TopDepth,
    ];
}

/// An uncertain input of an ensemble, addressed by its scenario key path.
///
/// Values are in the key's unit: degrees for `friction_angle_deg`, SI otherwise.
///
/// ```
/// use mudpen_core::ensemble::{LayerProperty, Target};
/// let t = Target::parse("seabed.layers[1].top_depth_m").unwrap();
/// assert_eq!(t, Target::Layer { index: 1, property: LayerProperty::TopDepth });
/// assert_eq!(t.key(), "seabed.layers[1].top_depth_m");
/// assert_eq!(Target::parse("bit.k3_n_m").unwrap().key(), "bit.k3_n_m");
/// assert!(Target::parse("bit.nope").is_none());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Target {
    /// A soil property of the initial seabed's layer `index` (0 = top).
    Layer {
        /// Layer index, top first.
        index: usize,
        /// The property.
        property: LayerProperty,
    },
    /// A numeric bit constant by its `[bit]` key (one of [`crate::params::NUMERIC_KEYS`]).
    Bit(&'static str),
}

impl Target {
    /// Parses a key path of the one key space ([`ParamKey`]) that an ensemble can vary:
    /// `seabed.layers[i].{cohesion_pa, friction_angle_deg, unit_weight_n_m3, top_depth_m}`
    /// (the soil properties also as `seabed.layers[i].soil.KEY`) or `bit.KEY` with KEY in
    /// [`crate::params::NUMERIC_KEYS`].
    pub fn parse(path: &str) -> Option<Self> {
        Self::from_param_key(&path.parse().ok()?)
    }

    /// The ensemble target of a [`ParamKey`], if an ensemble can vary it (bit constants and
    /// the initial seabed's layers, but not K_p).
    pub fn from_param_key(key: &ParamKey) -> Option<Self> {
        Some(match *key {
            ParamKey::Bit(k) => Self::Bit(k.name()),
            ParamKey::LayerTop { epoch: 0, layer } => Self::Layer {
                index: layer,
                property: LayerProperty::TopDepth,
            },
            ParamKey::Soil {
                epoch: 0,
                layer,
                property,
            } => Self::Layer {
                index: layer,
                property: match property {
                    SoilProperty::Cohesion => LayerProperty::Cohesion,
                    SoilProperty::FrictionAngle => LayerProperty::FrictionAngle,
                    SoilProperty::UnitWeight => LayerProperty::UnitWeight,
                    SoilProperty::PassiveCoefficient => return None,
                },
            },
            _ => return None,
        })
    }

    /// The target in the one key space.
    pub fn param_key(&self) -> ParamKey {
        ParamKey::from_path(self.key())
    }

    /// The key path as ensemble outputs name the input (`seabed.layers[0].cohesion_pa`,
    /// `bit.k3_n_m`): the short spelling, without `.soil`, which the shipped ensemble files
    /// use and [`Target::parse`] accepts. [`Target::param_key`] gives the canonical key.
    pub fn key(&self) -> String {
        match self {
            Self::Layer { index, property } => format!("seabed.layers[{index}].{}", property.key()),
            Self::Bit(k) => format!("bit.{k}"),
        }
    }

    /// The target's value in `constants` and `layers`, in the key's unit; `None` for a layer
    /// index beyond the seabed.
    pub fn value(&self, constants: &BitConstants, layers: &[Layer]) -> Option<f64> {
        match *self {
            Self::Bit(k) => constants.get(k),
            Self::Layer { index, property } => {
                let l = layers.get(index)?;
                Some(match property {
                    LayerProperty::Cohesion => l.soil.cohesion_pa,
                    LayerProperty::FrictionAngle => l.soil.friction_angle_rad.to_degrees(),
                    LayerProperty::UnitWeight => l.soil.unit_weight_n_m3,
                    LayerProperty::TopDepth => l.top_depth_m,
                })
            }
        }
    }

    /// Sets the target to `value` (in the key's unit).
    ///
    /// A bit constant is re-validated with the whole set ([`BitConstants::set`]); a soil
    /// property is checked with its soil; a layer depth only for being finite and > 0 here,
    /// because the order of the layers is a property of the whole seabed, which the stage and
    /// bore validation check before anything is simulated.
    pub fn apply(
        &self,
        constants: &mut BitConstants,
        layers: &mut [Layer],
        value: f64,
    ) -> Result<(), ParamError> {
        match *self {
            Self::Bit(k) => constants.set(k, value),
            Self::Layer { index, property } => {
                let Some(l) = layers.get_mut(index) else {
                    return Err(ParamError::new(self.key(), value, "a layer of the seabed"));
                };
                let mut next = *l;
                match property {
                    LayerProperty::Cohesion => next.soil.cohesion_pa = value,
                    LayerProperty::FrictionAngle => {
                        next.soil.friction_angle_rad = value.to_radians()
                    }
                    LayerProperty::UnitWeight => next.soil.unit_weight_n_m3 = value,
                    LayerProperty::TopDepth => {
                        if index == 0 {
                            return Err(ParamError::new(
                                self.key(),
                                value,
                                "0 m for the first layer (the seabed): it cannot vary",
                            ));
                        }
                        if !(value.is_finite() && value > 0.0) {
                            return Err(ParamError::new(self.key(), value, "a finite depth > 0 m"));
                        }
                        next.top_depth_m = value;
                    }
                }
                next.soil
                    .validate_with(&|| format!("seabed.layers[{index}]"))?;
                *l = next;
                Ok(())
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Random streams and shards
// ---------------------------------------------------------------------------------------------

/// The 256-bit seed of sample `index`'s stream under the ensemble seed `seed`: four SplitMix64
/// outputs from a state that mixes both, little-endian. It depends on (seed, index) alone.
///
/// ```
/// use mudpen_core::ensemble::sample_seed;
/// assert_eq!(sample_seed(1, 5), sample_seed(1, 5));
/// assert_ne!(sample_seed(1, 5), sample_seed(1, 6));
/// assert_ne!(sample_seed(1, 5), sample_seed(2, 5));
/// ```
pub fn sample_seed(seed: u64, index: u64) -> [u8; 32] {
    // two rounds so that nearby (seed, index) pairs land far apart
    let mut s = seed;
    let a = splitmix64(&mut s);
    let mut state = a ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
    let _ = splitmix64(&mut state);
    let mut out = [0u8; 32];
    for chunk in out.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut state).to_le_bytes());
    }
    out
}

/// The contiguous block of sample indices of shard `k` of `n` (1-based: `k` in 1..=n) of an
/// ensemble of `samples`: `[⌊(k−1)·S/n⌋, ⌊k·S/n⌋)`. The blocks of k = 1..=n partition
/// `0..samples` in order, with sizes differing by at most one.
///
/// ```
/// use mudpen_core::ensemble::shard_range;
/// assert_eq!(shard_range(10, 1, 3), 0..3);
/// assert_eq!(shard_range(10, 2, 3), 3..6);
/// assert_eq!(shard_range(10, 3, 3), 6..10);
/// ```
pub fn shard_range(samples: u64, k: u64, n: u64) -> Range<u64> {
    assert!(
        n >= 1 && (1..=n).contains(&k),
        "shard {k}/{n}: expected 1 <= K <= N"
    );
    let at = |j: u64| ((j as u128 * samples as u128) / n as u128) as u64;
    at(k - 1)..at(k)
}

// ---------------------------------------------------------------------------------------------
// Bore outcomes
// ---------------------------------------------------------------------------------------------

/// The outcome of one bore in one sampled soil.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoreOutcome {
    /// The bore as drilled meets every constraint of the wreck, exactly as the planner judges
    /// a plan ([`crate::planner::assess`]): the stage count and propulsion limits, the
    /// clearance under the hull, the bend limit, staying in the soil, and the exit (a seabed
    /// exit must come back out of the seabed beyond the hull, within the exit tolerance).
    pub success: bool,
    /// Smallest clearance under the hull, m (`None`: the bore never passed under it).
    pub clearance_min_m: Option<f64>,
    /// The exit miss, m, as the planner measures it
    /// ([`crate::planner::BoreReport::exit_error_m`]): for a seabed exit, the horizontal
    /// distance from where the bore came out (or ended, if it did not) to the exit target.
    pub exit_error_m: f64,
    /// Bore length (final MD), m.
    pub bore_length_m: f64,
    /// Stages drilled.
    pub stages: usize,
    /// Re-plans made (0 in the open loop): repairs plus full searches.
    pub replans: usize,
    /// Re-plans answered by a repair of the remainder in hand
    /// ([`ValidWreckSpec::repair_from`]), without a search.
    pub repairs: usize,
}

impl BoreOutcome {
    /// Re-plans that ran the full search ([`ValidWreckSpec::plan_from`]).
    pub fn searches(&self) -> usize {
        self.replans - self.repairs
    }
}

/// Measures a bore as drilled, `drilled` (its stages as drilled) and `run` (its dense run),
/// against the wreck `w` exactly as the planner measures a plan ([`crate::planner::assess`]).
pub fn assess(w: &WreckSpec, drilled: &[BoreStage], run: &BoreRun, replans: usize) -> BoreOutcome {
    let a = crate::planner::assess(w, drilled, run);
    BoreOutcome {
        success: a.feasible(),
        clearance_min_m: a.clearance_min_m,
        exit_error_m: a.exit_error_m,
        bore_length_m: run.end.md_m,
        stages: drilled.len(),
        replans,
        repairs: 0,
    }
}

/// A job drilled stage by stage, put together as one dense run: the stations in MD order
/// (each stage's start station once), the stage records re-indexed in drilling order, and the
/// surfacing, if a stage came out of the seabed (the job ends there: the bit is out).
#[derive(Debug, Default)]
struct Drilled {
    stages: Vec<BoreStage>,
    records: Vec<StageRecord>,
    stations: Vec<BoreStation>,
    surfaced: Option<Surfacing>,
}

impl Drilled {
    /// Appends one stage's run (from the pose the job had reached); true when it surfaced.
    fn push(&mut self, run: BoreRun) -> bool {
        let skip = usize::from(!self.stations.is_empty()); // the entry station repeats the last one
        self.stations
            .extend_from_slice(&run.stations[skip.min(run.stations.len())..]);
        for mut r in run.stages {
            r.index = self.records.len();
            self.stages.push(r.stage);
            self.records.push(r);
        }
        if let Some(mut at) = run.surfaced {
            at.stage = self.records.len().saturating_sub(1);
            self.surfaced = Some(at);
        }
        self.surfaced.is_some()
    }

    /// The whole job's run, ending at `end`.
    fn run(self, end: BitPose) -> (Vec<BoreStage>, BoreRun) {
        let run = BoreRun {
            stations: self.stations,
            stages: self.records,
            end,
            surfaced: self.surfaced,
        };
        (self.stages, run)
    }
}

/// How much further than planned a crew pushes the job's last drill to break out of the
/// seabed, at most, m: about three pipe lengths.
///
/// On a seabed exit the last drill is planned to the seabed from the pose the planner
/// believed; in the true seabed it may stop a few centimetres short. Nobody on a job stops
/// there: the crew keeps pushing the drill until the bit comes out. [`open_loop`] and the
/// closed loops therefore lengthen a last drill that ends underground while rising, by the
/// straight-line distance to the seabed, if that is at most this much; the bore is then cut
/// where it surfaces and judged there (the exit miss is measured at that point).
pub const BREAKOUT_MAX_M: f64 = 10.0;

/// The last drill of a job lengthened to break out of the seabed ([`BREAKOUT_MAX_M`]): `run`
/// is the drill `stage`'s run from `start`. Returns the run to keep: `run` itself unless `w`
/// exits at the seabed, `stage` is a drill, `run` ended underground rising, and the seabed is
/// at most [`BREAKOUT_MAX_M`] further along the axis.
fn break_out(
    w: &ValidWreckSpec,
    start: &BitPose,
    stage: BoreStage,
    run: BoreRun,
) -> Result<BoreRun, StageError> {
    let BoreStage::Drill { length_m } = stage else {
        return Ok(run);
    };
    if w.spec().exit_kind != crate::planner::ExitKind::Seabed || run.surfaced.is_some() {
        return Ok(run);
    }
    let (depth, rise) = (run.end.position_m.z, -run.end.axis().z);
    if !(depth > 0.0 && rise > 1e-6) {
        return Ok(run);
    }
    // a centimetre past the seabed's plane, so that the run crosses it and is cut there
    let extra = depth / rise + 0.01;
    if extra > BREAKOUT_MAX_M {
        return Ok(run);
    }
    let longer = BoreStage::Drill {
        length_m: length_m + extra,
    };
    w.bore().run_from(start, &[longer], Detail::Stations)
}

/// Open loop: the schedule replayed as planned in the (sampled) wreck `truth`, from its entry,
/// its last drill pushed on to break out of the seabed ([`BREAKOUT_MAX_M`]), and judged as the
/// planner judges a plan ([`assess`]).
pub fn open_loop(
    truth: &ValidWreckSpec,
    schedule: &[BoreStage],
) -> Result<BoreOutcome, StageError> {
    let bore = truth.bore();
    let Some((&last, head)) = schedule.split_last() else {
        let run = bore.run(&[], Detail::Stations)?;
        return Ok(assess(truth, &[], &run, 0));
    };
    // the schedule up to its last stage, then the last stage (a last drill pushed on to
    // break out of the seabed, [`break_out`]): the same stage ends as one run of it all
    let mut drilled = Drilled::default();
    let before = bore.run(head, Detail::Stations)?;
    let mut end = before.end;
    if !drilled.push(before) {
        let run = bore.run_from(&end, &[last], Detail::Stations)?;
        let run = break_out(truth, &end, last, run)?;
        end = run.end;
        drilled.push(run);
    }
    let (stages, run) = drilled.run(end);
    Ok(assess(truth, &stages, &run, 0))
}

/// The noise of a position fix: independent normal errors with these standard deviations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixNoise {
    /// Standard deviation of each position coordinate (north, east, TVD), m (≥ 0).
    pub position_sd_m: f64,
    /// Standard deviation of the inclination, rad (≥ 0).
    pub inclination_sd_rad: f64,
    /// Standard deviation of the azimuth, rad (≥ 0).
    pub azimuth_sd_rad: f64,
}

/// When the closed loop takes a fix and re-plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replan {
    /// After every steer stage (a drill stage is straight: a fix after it adds little).
    AfterSteer,
    /// After every k-th stage, steer or drill (k ≥ 1).
    EveryStages(usize),
}

/// Closed-loop settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosedLoop {
    /// Noise of each position fix.
    pub noise: FixNoise,
    /// When to re-plan.
    pub replan: Replan,
    /// Planner settings of the re-plans (a coarser search than the nominal plan's keeps the
    /// closed loop affordable).
    pub search: SearchOptions,
}

impl ClosedLoop {
    /// Checks the ranges; names use the `[ensemble.closed_loop]` keys under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        for (k, v) in [
            ("position_sd_m", self.noise.position_sd_m),
            (
                "inclination_sd_deg",
                self.noise.inclination_sd_rad.to_degrees(),
            ),
            ("azimuth_sd_deg", self.noise.azimuth_sd_rad.to_degrees()),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError::new(
                    format!("{prefix}.{k}"),
                    v,
                    "a finite standard deviation >= 0",
                ));
            }
        }
        if self.replan == Replan::EveryStages(0) {
            return Err(ParamError::new(
                format!("{prefix}.replan_every_stages"),
                0.0,
                "an integer >= 1",
            ));
        }
        Ok(())
    }
}

/// A noisy fix of `pose`: each position coordinate plus an N(0, σ_p²) error, the inclination
/// and the azimuth each plus an N(0, σ²) error, and the MD exact (the pipe length is known).
///
/// It draws five standard normal deviates from `standard_normal`, always in the order north,
/// east, TVD, inclination, azimuth. The estimated attitude is rebuilt from the noisy
/// inclination and azimuth at toolface 180°: the next stage's toolface is referenced to the
/// high side, so the roll of a fix does not matter.
pub fn noisy_fix<F: FnMut() -> f64>(
    pose: &BitPose,
    noise: &FixNoise,
    standard_normal: &mut F,
) -> BitPose {
    let mut p = pose.position_m;
    for i in 0..3 {
        p[i] += noise.position_sd_m * standard_normal();
    }
    let (inc, azi) = inc_azi(&pose.axis());
    let inc = (inc + noise.inclination_sd_rad * standard_normal()).clamp(0.0, std::f64::consts::PI);
    let azi = azi + noise.azimuth_sd_rad * standard_normal();
    let t = tangent(inc, azi);
    let d = toolface_direction(&t, std::f64::consts::PI);
    BitPose {
        md_m: pose.md_m,
        position_m: Vector3::new(p[0], p[1], p[2]),
        attitude: attitude_from_axes(&t, &d),
    }
}

/// Closed loop: the job drilled stage by stage in the (sampled) wreck `truth`, starting with
/// `schedule` (the nominal plan). After each stage selected by `cl.replan`, a noisy fix of the
/// true pose ([`noisy_fix`]) is handed to the planner, which sees the *nominal* wreck
/// `nominal` (with `cl.search`) and the *estimated* pose and re-plans the rest of the job
/// ([`ValidWreckSpec::plan_from`], with the stage budget left, after the steers drilled: this
/// loop has no survey, so they are given as drilled, a fix's noise being on the pose). The
/// true bore continues from the true pose with the re-planned stages. A re-plan that returns an empty schedule keeps the remaining
/// stages. The job ends when the schedule is exhausted or the stage budget
/// (`nominal.max_stages`) is spent.
///
/// `standard_normal` supplies the N(0, 1) deviates of the fixes (five per fix); the caller
/// derives it from the sample's own random stream.
pub fn closed_loop<F: FnMut() -> f64>(
    truth: &ValidWreckSpec,
    nominal: &WreckSpec,
    schedule: &[BoreStage],
    cl: &ClosedLoop,
    standard_normal: &mut F,
) -> Result<BoreOutcome, StageError> {
    cl.validate("ensemble.closed_loop")?;
    // validated once: every re-plan below plans on it without checking again
    let planner_view = ValidWreckSpec::new(WreckSpec {
        search: cl.search,
        ..nominal.clone()
    })?;
    let budget = nominal.max_stages;
    let truth_bore = truth.bore();
    let mut pose = truth_bore.entry_pose();
    let mut remaining: Vec<BoreStage> = schedule.to_vec();
    remaining.reverse(); // pop from the back
    let mut drilled = Drilled::default();
    let (mut done, mut replans) = (0usize, 0usize);
    while let Some(stage) = remaining.pop() {
        if done >= budget {
            break;
        }
        let mut run = truth_bore.run_from(&pose, &[stage], Detail::Stations)?;
        if remaining.is_empty() {
            run = break_out(truth, &pose, stage, run)?;
        }
        pose = run.end;
        done += 1;
        if drilled.push(run) {
            break; // out of the seabed: the job is over
        }
        let due = match cl.replan {
            Replan::AfterSteer => matches!(stage, BoreStage::Steer { .. }),
            Replan::EveryStages(k) => done % k == 0,
        };
        if due && !remaining.is_empty() && done < budget {
            let fix = noisy_fix(&pose, &cl.noise, standard_normal);
            let steers: Vec<SteerSpan> = drilled.records.iter().filter_map(SteerSpan::of).collect();
            let p = planner_view.plan_from(&fix, budget - done, &steers)?;
            replans += 1;
            if !p.report.schedule.is_empty() {
                remaining = p.report.schedule;
                remaining.reverse();
            }
        }
    }
    if drilled.stations.is_empty() {
        drilled.push(truth_bore.run_from(&pose, &[], Detail::Stations)?);
    }
    let (stages, run) = drilled.run(pose);
    Ok(assess(truth, &stages, &run, replans))
}

// ---------------------------------------------------------------------------------------------
// The job loop: surveyed fixes, re-plans after every stage, learning the seabed
// ---------------------------------------------------------------------------------------------

/// Settings of the surveyed closed loop ([`job_loop`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyedLoop {
    /// The survey tool whose measurements give the estimated pose.
    pub tool: SurveyTool,
    /// The fit of the seabed, for the loop *with* learning.
    pub learning: LearningOptions,
    /// Planner settings of the re-plans.
    pub search: SearchOptions,
    /// After a stage, first check the remainder in hand from the new estimate (one dense
    /// run) and call the planner only when it no longer meets every constraint. `false`
    /// calls the planner after every stage. The check is what a re-plan's answer is judged
    /// by anyway ([`choose_remainder`]), and it costs one simulation instead of a search.
    pub replan_only_when_infeasible: bool,
    /// With [`Self::replan_only_when_infeasible`]: a remainder that fails the check is first
    /// repaired ([`ValidWreckSpec::repair_from`]: its stages kept, the tangent, a toolface
    /// offset and the final drill re-solved), and the full search runs only when the judge
    /// refuses the repair. `false`: the full search at once.
    pub repair: bool,
    /// The margins the re-plans keep inside the true constraints (the keep check, the
    /// repair and the search all judge with them); [`PlanMargins::NONE`] plans to the
    /// constraints themselves.
    pub margins: PlanMargins,
}

impl SurveyedLoop {
    /// Checks the ranges; names use the `[ensemble.closed_loop]` keys under `prefix`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        self.tool.validate(&format!("{prefix}.survey_tool"))?;
        self.learning.validate(&format!("{prefix}.learning"))?;
        self.margins.validate(&format!("{prefix}.margins"))
    }
}

/// What a job loop did besides its outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct JobTrace {
    /// The outcome in the true seabed.
    pub outcome: BoreOutcome,
    /// The constraints the bore as drilled violates, in words with their margins
    /// ([`crate::planner::Assessment::violations`]); empty on success.
    pub violations: Vec<String>,
    /// Re-plans whose (infeasible) answer was refused because the remainder in hand was
    /// still feasible from the estimated pose.
    pub kept_remainders: usize,
    /// The last fitted strength factors (learning only).
    pub factors: Option<SoilFactors>,
    /// The estimated end pose (the crew's view).
    pub estimated_end: PoseEstimate,
}

/// The pose a planner can start from: the estimate's position, the MD of the tally, and the
/// attitude rebuilt from the estimated tangent at toolface 180° (the next stage's toolface
/// is referenced to the high side, so the roll does not matter).
pub fn estimated_pose(e: &PoseEstimate) -> BitPose {
    let t = e.tangent();
    let d = toolface_direction(&t, std::f64::consts::PI);
    BitPose {
        md_m: e.md_m,
        position_m: e.position_m,
        attitude: attitude_from_axes(&t, &d),
    }
}

/// The planner's judge of a remainder, which also judges a repair: whether `remainder`, drilled
/// from `start` with a budget of `stages_left`, meets every constraint on the whole bore
/// (`so_far`: the estimated stations drilled, followed by the remainder's, for the clearance;
/// the steers drilled, followed by the remainder's, for the bend limit).
pub use crate::planner::remainder_feasible;

/// The rule for a re-plan's answer: a feasible plan replaces the remainder; an infeasible
/// one never replaces a remainder that is still feasible from the estimated pose, and
/// otherwise replaces it (it is the planner's best attempt) unless it is empty. Returns the
/// new remainder and whether the answer was refused.
pub fn choose_remainder(
    view: &ValidWreckSpec,
    start: &BitPose,
    remainder: Vec<BoreStage>,
    replanned: &crate::planner::Plan,
    stages_left: usize,
    so_far: SoFar<'_>,
) -> Result<(Vec<BoreStage>, bool), StageError> {
    // judged on the whole bore (see remainder_feasible): past the hull, the planner's own
    // judge sees a remainder that "never passes under the hull"
    if replanned.report.feasible
        || remainder_feasible(view, start, &replanned.report.schedule, stages_left, so_far)?
    {
        return Ok((replanned.report.schedule.clone(), false));
    }
    if replanned.report.schedule.is_empty()
        || remainder_feasible(view, start, &remainder, stages_left, so_far)?
    {
        return Ok((remainder, true));
    }
    Ok((replanned.report.schedule.clone(), false))
}

/// How many candidate schedules a re-plan's search within the margins simulates before it
/// gives up ([`ValidWreckSpec::plan_from_within`]). On `examples/ensemble-bore.toml` 99 % of
/// the searches that found a remainder within the margins found it in fewer than 2 500,
/// while those that found none spent 2 000 - 13 000 (median 4 500) before saying so.
pub const MARGIN_SEARCH_BUDGET: usize = 3000;

/// `schedule` without its drills shorter than a millimetre: a planned tangent of zero length
/// is no stage on the job, and drilling it would spend the budget on nothing.
fn without_empty_drills(mut schedule: Vec<BoreStage>) -> Vec<BoreStage> {
    schedule.retain(|s| !matches!(s, BoreStage::Drill { length_m } if *length_m < 1e-3));
    schedule
}

/// Which remainder [`within_constraints`] took.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Taken {
    /// The re-plan, which meets the true constraints.
    Replan,
    /// The repair of the remainder in hand, which meets them.
    Repair,
    /// The remainder in hand: it meets them, or the re-plan is empty.
    InHand,
    /// The re-plan's best attempt: nothing meets them.
    BestAttempt,
}

/// The rule for a re-plan's answer when nothing met the margins ([`SurveyedLoop::margins`]):
/// judged on the true constraints (`view`), the re-plan if it meets them, else the repair
/// (`repaired`, if one was tried), else the remainder in hand (`remainder`, empty for none);
/// when none does, the re-plan's best attempt, unless it is empty. An infeasible re-plan
/// thus never replaces a remainder that meets the true constraints.
pub fn within_constraints(
    view: &ValidWreckSpec,
    start: &BitPose,
    remainder: Vec<BoreStage>,
    repaired: Option<Vec<BoreStage>>,
    replanned: &crate::planner::Plan,
    stages_left: usize,
    so_far: SoFar<'_>,
) -> Result<(Vec<BoreStage>, Taken), StageError> {
    let planned = &replanned.report.schedule;
    if remainder_feasible(view, start, planned, stages_left, so_far)? {
        return Ok((planned.clone(), Taken::Replan));
    }
    if let Some(r) = repaired {
        if remainder_feasible(view, start, &r, stages_left, so_far)? {
            return Ok((r, Taken::Repair));
        }
    }
    if remainder_feasible(view, start, &remainder, stages_left, so_far)? || planned.is_empty() {
        return Ok((remainder, Taken::InHand));
    }
    Ok((planned.clone(), Taken::BestAttempt))
}

/// How [`next_remainder`] answered.
#[derive(Debug, Clone, PartialEq)]
pub enum Next {
    /// The remainder in hand meets the margins: it stays.
    Kept,
    /// Its repair meets them.
    Repaired {
        /// The repaired remainder, as drilled.
        schedule: Vec<BoreStage>,
        /// The repair's shots.
        shots: usize,
    },
    /// The search within the margins answered, taken by [`choose_remainder`]'s rule.
    Searched {
        /// The new remainder.
        schedule: Vec<BoreStage>,
        /// Candidates the search simulated.
        candidates: usize,
        /// The search's (infeasible) answer was refused: the remainder in hand stays.
        refused: bool,
    },
    /// The search found nothing within the margins: the true constraints chose
    /// ([`within_constraints`]).
    Decided {
        /// The new remainder.
        schedule: Vec<BoreStage>,
        /// Candidates the search simulated.
        candidates: usize,
        /// Which one was taken.
        taken: Taken,
    },
}

/// The re-plan of the rest of a job from `start`, as both the closed loop ([`job_loop`]) and
/// the job site's `mudpen replan` make it. Within the margins (`view` tightened by
/// `margins`, [`ValidWreckSpec::tightened`]), judged on the whole bore so far (`so_far`)
/// with `stages_left` stages:
/// 1. with `keep`, the remainder in hand `hand` (empty for none) stays if it meets them;
/// 2. with `repair`, its repair replaces it if that meets them;
/// 3. the search runs ([`ValidWreckSpec::plan_from_within`], on [`MARGIN_SEARCH_BUDGET`]
///    candidates unless there are no margins), and its answer replaces the remainder by
///    [`choose_remainder`]'s rule; when it found nothing within the margins, the true
///    constraints (`view`) choose among the re-plan, the repair and the remainder in hand
///    ([`within_constraints`]).
#[allow(clippy::too_many_arguments)] // the start, the rest in hand, the two rules and the bore so far
pub fn next_remainder(
    view: &ValidWreckSpec,
    margins: &PlanMargins,
    start: &BitPose,
    hand: &[BoreStage],
    keep: bool,
    repair: bool,
    stages_left: usize,
    so_far: SoFar<'_>,
) -> Result<Next, StageError> {
    let tight = view.tightened(margins);
    let mut repaired = None;
    if keep && remainder_feasible(&tight, start, hand, stages_left, so_far)? {
        return Ok(Next::Kept);
    }
    if keep && repair {
        // only a repair the judge accepts replaces the remainder (an infeasible one is no
        // answer, but the true constraints may still take it below)
        if let Some(r) = tight.repair_from(start, hand, stages_left, so_far)? {
            if r.feasible {
                return Ok(Next::Repaired {
                    schedule: r.schedule,
                    shots: r.shots,
                });
            }
            repaired = Some(r.schedule);
        }
    }
    // within the margins, on a budget: a search that finds them out of reach gives up, and
    // the true constraints decide
    let budget = (!margins.is_none()).then_some(MARGIN_SEARCH_BUDGET);
    let p = tight.plan_from_within(start, stages_left, so_far.steers, budget)?;
    let candidates = p.candidates;
    if p.report.feasible || margins.is_none() {
        let (schedule, refused) =
            choose_remainder(&tight, start, hand.to_vec(), &p, stages_left, so_far)?;
        return Ok(Next::Searched {
            schedule,
            candidates,
            refused,
        });
    }
    let (schedule, taken) = within_constraints(
        view,
        start,
        hand.to_vec(),
        repaired,
        &p,
        stages_left,
        so_far,
    )?;
    Ok(Next::Decided {
        schedule,
        candidates,
        taken,
    })
}

/// The oracle bound of a sampled seabed: the job planned knowing `truth` ([`crate::planner::plan`] with the
/// search `search`), drilled open loop in `truth`. Its success is whether a feasible plan
/// exists there at all (as far as the planner finds): no policy that learns the seabed can
/// beat that fraction of samples.
pub fn oracle(truth: &ValidWreckSpec, search: &SearchOptions) -> Result<BoreOutcome, StageError> {
    let w = WreckSpec {
        search: *search,
        ..truth.spec().clone()
    };
    let p = crate::planner::plan(&w)?;
    // the planner's verdict on its own (dense) run of the plan in `truth`
    let mut o = assess(truth, &p.report.schedule, &p.report.run, 0);
    o.success = p.report.feasible;
    Ok(o)
}

/// The surveyed closed loop: the job drilled stage by stage in the (sampled) wreck `truth`,
/// starting with `schedule`. After **every** stage, steer or drill:
/// 1. the survey tool reads the stage's stations ([`crate::mwd::survey_points`]) with its
///    noise ([`crate::mwd::measure`]); the pose is estimated from the whole survey by minimum
///    curvature from the entry ([`crate::mwd::estimate`]), so its error accumulates; a steer
///    stage's MD span (the tally) and observed deflection (the dogleg between the measured
///    axes before and after it) join the drilled steers ([`SteerSpan`]);
/// 2. with `learn`, a steer stage's observed deflection (the dogleg between the measured
///    axes before and after it) and advance (the tally) join the observations, and the
///    planner's seabed is refitted ([`crate::learning::fit`]);
/// 3. the rest of the job is re-planned from the estimated pose on the planner's seabed
///    ([`ValidWreckSpec::plan_from`], with the stage budget left, after the drilled steers,
///    so that the bend limit holds across the junction); every remainder, in hand, repaired
///    or re-planned, is judged on the whole bore so far ([`SoFar`]: the surveyed stations
///    and the drilled steers); the answer is taken by
///    [`choose_remainder`]: an infeasible re-plan never replaces a feasible remainder. With
///    [`SurveyedLoop::replan_only_when_infeasible`], the planner is called only when the
///    remainder in hand fails the check from the new estimate.
///
/// The check, the repair and the search judge within the margins
/// ([`SurveyedLoop::margins`], [`next_remainder`]); the search within them gives up after
/// [`MARGIN_SEARCH_BUDGET`] candidates. When nothing meets the margins, the true constraints
/// decide ([`within_constraints`]). The sample is judged on the true ones.
///
/// The true bore goes on from the true pose. The job ends when the schedule is exhausted or
/// the stage budget (`nominal.max_stages`) is spent. `standard_normal` supplies the survey
/// noise (three deviates per station, [`crate::mwd::measure`]).
pub fn job_loop<F: FnMut() -> f64>(
    truth: &ValidWreckSpec,
    nominal: &WreckSpec,
    schedule: &[BoreStage],
    cfg: &SurveyedLoop,
    learn: bool,
    standard_normal: &mut F,
) -> Result<JobTrace, StageError> {
    cfg.validate("ensemble.closed_loop")?;
    // validated once, and again only when learning changes its seabed: the re-plans below
    // plan on it without checking again
    let mut view = ValidWreckSpec::new(WreckSpec {
        search: cfg.search,
        ..nominal.clone()
    })?;
    let budget = nominal.max_stages;
    let truth_bore = truth.bore();
    let mut pose = truth_bore.entry_pose();
    let entry = crate::bore::entry_pose(&nominal.bore);
    let mut est = PoseEstimate {
        md_m: 0.0,
        position_m: nominal.bore.entry_m,
        inc_rad: nominal.bore.entry_inc_rad,
        azi_rad: nominal.bore.entry_azi_rad,
        position_cov_m2: nalgebra::Matrix3::zeros(),
    };
    let mut est_pose = entry;
    let mut measured: Vec<Station> = vec![Station {
        md_m: 0.0,
        inc_rad: nominal.bore.entry_inc_rad,
        azi_rad: nominal.bore.entry_azi_rad,
    }];
    let mut observations: Vec<Observation> = Vec::new();
    let quiet = SurveyTool {
        inclination_sd_rad: 0.0,
        azimuth_sd_rad: 0.0,
        md_sd_m: 0.0,
        ..cfg.tool
    };
    let mut factors: Option<SoilFactors> = None;
    let mut remaining: Vec<BoreStage> = schedule.to_vec();
    let mut drilled = Drilled::default();
    // the steers drilled as the crew knows them: the tally's MD span, the survey's deflection
    let mut steers: Vec<SteerSpan> = Vec::new();
    let (mut done, mut replans, mut kept, mut repairs) = (0usize, 0usize, 0usize, 0usize);
    while !remaining.is_empty() && done < budget {
        let stage = remaining.remove(0);
        let mut run = truth_bore.run_from(&pose, &[stage], Detail::Stations)?;
        if remaining.is_empty() {
            run = break_out(truth, &pose, stage, run)?;
        }
        pose = run.end;
        done += 1;
        // survey the stage: its stations after the start (already surveyed)
        let points = survey_points(&run.stations, &cfg.tool);
        let span = run.stages.first().and_then(SteerSpan::of);
        let surfaced = drilled.push(run);
        let before = *measured.last().expect("the entry station");
        let mut read = vec![before];
        read.extend_from_slice(&points[1..]);
        let new = measure(&read, &cfg.tool, standard_normal);
        measured.extend_from_slice(&new[1..]);
        let start_est = est_pose;
        // the loop needs the estimate, not its covariance: a noiseless tool skips it
        est = estimate(nominal.bore.entry_m, &measured, &quiet)
            .map_err(|_| ParamError::new("survey", pose.md_m, "a finite survey station"))?;
        est.md_m = pose.md_m; // the tally
        est_pose = estimated_pose(&est);
        if surfaced {
            break; // out of the seabed: the job is over
        }
        let observed = dogleg_rad(&before, measured.last().expect("a station"));
        if let Some(s) = span {
            steers.push(SteerSpan {
                deflection_rad: observed,
                ..s
            });
        }
        if learn && matches!(stage, BoreStage::Steer { .. }) {
            observations.push(Observation {
                start: start_est,
                stage,
                deflection_rad: observed,
                advance_m: pose.md_m - start_est.md_m,
            });
            let f = match &factors {
                Some(prev) => fit_from(&nominal.bore, &observations, &cfg.learning, prev)?,
                None => fit(&nominal.bore, &observations, &cfg.learning)?,
            };
            let mut learned = view.into_inner();
            learned.bore.layers = scaled_layers(&nominal.bore.layers, &f.factors);
            view = ValidWreckSpec::new(learned)?;
            factors = Some(f);
        }
        if !remaining.is_empty() && done < budget {
            let left = budget - done;
            // the bore so far as the survey puts it
            let positions =
                crate::survey::minimum_curvature(nominal.bore.entry_m.into(), &measured)
                    .map_err(|_| ParamError::new("survey", pose.md_m, "a finite survey station"))?;
            let so_far: Vec<BoreStation> = measured
                .iter()
                .zip(&positions)
                .map(|(s, p)| {
                    let t = crate::survey::tangent(s.inc_rad, s.azi_rad);
                    BoreStation {
                        md_m: s.md_m,
                        position_m: (*p).into(),
                        tangent: t,
                        axis: t,
                        stage: 0,
                        toolface_rad: None,
                        kind: crate::bore::StationKind::Drill,
                    }
                })
                .collect();
            let so_far = SoFar {
                stations: &so_far,
                steers: &steers,
            };
            let next = next_remainder(
                &view,
                &cfg.margins,
                &est_pose,
                &remaining,
                cfg.replan_only_when_infeasible,
                cfg.repair,
                left,
                so_far,
            )?;
            let next = match next {
                Next::Kept => continue,
                Next::Repaired { schedule, .. } => {
                    repairs += 1;
                    schedule
                }
                Next::Searched {
                    schedule, refused, ..
                } => {
                    kept += usize::from(refused);
                    schedule
                }
                Next::Decided {
                    schedule, taken, ..
                } => {
                    repairs += usize::from(taken == Taken::Repair);
                    kept += usize::from(taken == Taken::InHand);
                    schedule
                }
            };
            replans += 1;
            // a planned tangent of zero length is no stage on the job; drilling it would
            // spend the budget on nothing (and, re-planned after every stage, forever)
            remaining = without_empty_drills(next);
        }
    }
    if drilled.stations.is_empty() {
        drilled.push(truth_bore.run_from(&pose, &[], Detail::Stations)?);
    }
    let (stages, run) = drilled.run(pose);
    Ok(JobTrace {
        outcome: BoreOutcome {
            repairs,
            ..assess(truth, &stages, &run, replans)
        },
        violations: crate::planner::assess(truth, &stages, &run).violations,
        kept_remainders: kept,
        factors,
        estimated_end: est,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stage::StageSpec;

    /// Regression: the ensembles once counted as a success a seabed-exit bore that ended
    /// underground near the target (the 3D distance of its end within the exit tolerance),
    /// and drilled on after a bore had surfaced. A bore is now judged as the planner judges
    /// a plan, and a last drill that stops short of the seabed is pushed on to break out.
    #[test]
    fn bores_are_judged_as_the_planner_judges_them() {
        let w = crate::planner::tests::seabed_wreck();
        let p = crate::planner::plan(&w).unwrap();
        assert!(p.report.feasible, "{}", p.report.reason);
        let truth = ValidWreckSpec::new(w.clone()).unwrap();
        let planned = &p.report.schedule;
        let o = open_loop(&truth, planned).unwrap();
        assert!(o.success);
        assert!((o.exit_error_m - p.report.exit_error_m).abs() < 1e-9);
        assert_eq!(o.stages, planned.len());

        // the last drill 0.3 m short: underground, so not a success, however near
        let mut short = planned.clone();
        let Some(BoreStage::Drill { length_m }) = short.last_mut() else {
            panic!("a seabed exit's plan ends with a drill: {planned:?}");
        };
        *length_m -= 0.3;
        let run = truth.bore().run(&short, Detail::Stations).unwrap();
        assert!(run.surfaced.is_none() && run.end.position_m.z > 0.0);
        assert!(!assess(&w, &short, &run, 0).success);

        // pushed on to break out, it comes out where the plan did
        let o = open_loop(&truth, &short).unwrap();
        assert!(o.success);
        assert!((o.exit_error_m - p.report.exit_error_m).abs() < 1e-6);
    }

    #[test]
    fn targets_parse_and_round_trip() {
        for p in [
            "seabed.layers[0].cohesion_pa",
            "seabed.layers[12].friction_angle_deg",
            "seabed.layers[1].unit_weight_n_m3",
            "seabed.layers[1].top_depth_m",
            "bit.mass_kg",
            "bit.n_ks",
        ] {
            assert_eq!(Target::parse(p).unwrap().key(), p);
        }
        for p in [
            "seabed.layers[].cohesion_pa",
            "seabed.layers[01].cohesion_pa",
            "seabed.layers[-1].cohesion_pa",
            "seabed.layers[0].kp",
            "seabed.layer[0].cohesion_pa",
            "bit.pipe_law",
            "stage.propulsion_n",
            "",
        ] {
            assert!(Target::parse(p).is_none(), "{p}");
        }
    }

    #[test]
    fn targets_apply_in_key_units() {
        let base = StageSpec::paper_baseline();
        let mut c = base.constants;
        let mut layers = base.seabed.layers.clone();
        let phi = Target::parse("seabed.layers[0].friction_angle_deg").unwrap();
        assert!((phi.value(&c, &layers).unwrap() - 19.0).abs() < 1e-12);
        phi.apply(&mut c, &mut layers, 25.0).unwrap();
        assert!((layers[0].soil.friction_angle_rad - 25f64.to_radians()).abs() < 1e-15);
        let e = phi.apply(&mut c, &mut layers, 95.0).unwrap_err();
        // the error names the canonical key (with `.soil`), as a scenario's errors do
        assert_eq!(e.name, "seabed.layers[0].soil.friction_angle_deg");
        assert!((layers[0].soil.friction_angle_rad - 25f64.to_radians()).abs() < 1e-15);
        let top = Target::parse("seabed.layers[0].top_depth_m").unwrap();
        assert!(top.apply(&mut c, &mut layers, 1.0).is_err());
        let k3 = Target::parse("bit.k3_n_m").unwrap();
        k3.apply(&mut c, &mut layers, 1.0e4).unwrap();
        assert_eq!(c.k3_n_m, 1.0e4);
        assert!(k3.apply(&mut c, &mut layers, -1.0).is_err());
        let far = Target::parse("seabed.layers[3].cohesion_pa").unwrap();
        assert!(far.value(&c, &layers).is_none());
        assert!(far.apply(&mut c, &mut layers, 1.0).is_err());
    }

    #[test]
    fn shards_partition_the_samples() {
        for total in [0u64, 1, 7, 1000, u64::MAX / 3] {
            for n in 1..=9u64 {
                let mut next = 0;
                for k in 1..=n {
                    let r = shard_range(total, k, n);
                    assert_eq!(r.start, next);
                    next = r.end;
                }
                assert_eq!(next, total);
            }
        }
    }
}
