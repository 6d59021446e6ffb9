//! 3D bores: steering and drilling stages chained along the hole (the paper's IV.G).
//!
//! A bore is a sequence of [`BoreStage`]s:
//! - **steer**: push without rotating, at a toolface ω and a propulsion. It is simulated by
//!   the stage model ([`crate::stage`]) in the plane spanned by the bit axis t and the
//!   toolface direction d. G moves by ξ t + ζ d, and the axis turns by the deflection θ
//!   toward d.
//! - **drill**: push while rotating, straight along the axis for a given length.
//!
//! Frames: positions are (north, east, TVD) with TVD below the seabed, down positive. The
//! toolface ω is measured from the high side h, clockwise looking along the bore:
//! d = cos ω h + sin ω (t × h). So ω = 180° steers down, the paper's 2D case, and ω = 90°
//! steers right. For a vertical axis the high side is undefined, and north takes its place
//! (the magnetic-toolface convention).
//!
//! The attitude is a rotation ([`nalgebra::Rotation3`]) from the bit frame (x = axis, z = the
//! stage's steering direction) to (N, E, TVD). It equals J1(φ, θ_f, ψ) of Eq. (5), with roll
//! φ = ω − π, pitch θ_f = I − 90° and yaw ψ = A ([`attitude_from_survey`]).
//!
//! Each steer stage starts from the soil at the bit's current depth, with the layered seabed
//! and the stage-plane depth gradient [t·down, d·down]. At zero roll it reduces exactly to the
//! paper's 2D stage.
//!
//! The bore centreline is the path of G. Inside a steer stage G moves along the plate, at
//! β = α + θ to the initial axis. The path tangent therefore jumps by α when a steer stage
//! starts, and jumps back when drilling resumes along the deflected axis. Stations record both
//! sides of each jump at the same measured depth.
//!
//! **The mudline.** A bore validated with [`ValidBoreSpec::new`] lies under the flat seabed at
//! TVD 0: its soil depth is its TVD. One given a surveyed mudline
//! ([`ValidBoreSpec::with_mudline`], a [`ValidMudline`]) lies under that instead, its z the
//! depth below the mudline's datum: a steer stage starts at the soil depth below the mudline
//! at G, with the stage-plane depth gradient [t·down − ∇m·t_h, d·down − ∇m·d_h] (m the
//! mudline's depth, ∇m its horizontal gradient at G, t_h and d_h the horizontal parts of t and
//! d; the stage model takes the mudline as that plane over the stage), and the bore surfaces
//! where its path comes up to the mudline. On the flat seabed at depth 0 every one of these is
//! computed by the flat formulas, so a bore without a mudline is bit for bit what it was.
//!
//! Hand-written: no crate models this bit.

use nalgebra::{Rotation3, Unit, Vector3};

use crate::error::{ParamError, StageError};
use crate::params::{BitConstants, GuidingPlate};
use crate::site::grid::{Mudline, ValidMudline, MUDLINE_TOL_M};
use crate::site::measure::PathPoint;
use crate::soil::{validate_layers, Layer, Seabed};
use crate::stage::summary::Summary;
use crate::stage::{OutputGrid, SolverOptions, StageSpec, ValidStageSpec};

/// Unit vector pointing down (TVD) in (N, E, TVD).
pub const DOWN: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);
const NORTH: Vector3<f64> = Vector3::new(1.0, 0.0, 0.0);

/// One stage of a bore.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoreStage {
    /// Push without rotating: a steering stage at toolface ω.
    Steer {
        /// Toolface ω, rad (0 high side, π/2 right, π low side).
        toolface_rad: f64,
        /// Propulsion, N.
        propulsion_n: f64,
    },
    /// Push while rotating: straight along the axis.
    Drill {
        /// Length drilled, m.
        length_m: f64,
    },
}

/// Everything a bore needs besides its schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct BoreSpec {
    /// Bit constants.
    pub constants: BitConstants,
    /// Guiding plate.
    pub plate: GuidingPlate,
    /// The layered seabed (no geology changes in time).
    pub layers: Vec<Layer>,
    /// Entry position of G, (north, east, TVD) m.
    pub entry_m: Vector3<f64>,
    /// Entry inclination, rad (0 = vertically down, π/2 = horizontal).
    pub entry_inc_rad: f64,
    /// Entry azimuth, rad from north, clockwise.
    pub entry_azi_rad: f64,
    /// Integration settings of the steer stages (the output grid sets the station density).
    pub solver: SolverOptions,
    /// Largest station spacing along drill stages, m. Default 0.5 m.
    pub drill_station_spacing_m: f64,
}

impl BoreSpec {
    /// Validates the entry, the seabed and the shared stage inputs.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.constants.validate("bit")?;
        self.plate.validate("plate")?;
        // the seabed of every steer stage: these layers, no changes in time
        validate_layers(&self.layers, "seabed.layers")?;
        self.solver.validate("solver")?;
        for (i, v) in self.entry_m.iter().enumerate() {
            if !v.is_finite() {
                return Err(ParamError::new(
                    format!("entry.position_m[{i}]"),
                    *v,
                    "a finite coordinate",
                ));
            }
        }
        if self.entry_m.z < 0.0 {
            return Err(ParamError::new(
                "entry.tvd_m",
                self.entry_m.z,
                "a depth >= 0 m below the seabed",
            ));
        }
        if !(self.entry_inc_rad.is_finite()
            && (0.0..=std::f64::consts::PI).contains(&self.entry_inc_rad))
        {
            return Err(ParamError::new(
                "entry.inclination_deg",
                self.entry_inc_rad.to_degrees(),
                "an inclination in [0, 180] degrees",
            ));
        }
        if !self.entry_azi_rad.is_finite() {
            return Err(ParamError::new(
                "entry.azimuth_deg",
                self.entry_azi_rad.to_degrees(),
                "a finite azimuth",
            ));
        }
        if !(self.drill_station_spacing_m.is_finite() && self.drill_station_spacing_m > 0.0) {
            return Err(ParamError::new(
                "bore.drill_station_spacing_m",
                self.drill_station_spacing_m,
                "a spacing > 0 m",
            ));
        }
        Ok(())
    }
}

/// A [`BoreSpec`] whose inputs passed [`BoreSpec::validate`], with the stage spec its steer
/// stages share built (and validated) once.
///
/// The only way to get one is [`ValidBoreSpec::new`] (or `TryFrom<BoreSpec>`). Its runs
/// ([`ValidBoreSpec::run`], [`ValidBoreSpec::run_from`]) check only their schedule, and each
/// steer stage changes the shared stage spec's propulsion, depth and depth gradient in place:
/// no steer stage rebuilds, clones or re-validates the seabed. It reads as a [`BoreSpec`]
/// (`Deref`).
#[derive(Debug, Clone, PartialEq)]
pub struct ValidBoreSpec {
    spec: BoreSpec,
    /// The steer stages' spec: the bore's constants, plate, layers and solver.
    stage: ValidStageSpec,
    /// The mudline the bore lies under: the flat seabed at depth 0 unless given one.
    mudline: ValidMudline,
}

impl ValidBoreSpec {
    /// Validates `spec` ([`BoreSpec::validate`]).
    pub fn new(spec: BoreSpec) -> Result<Self, ParamError> {
        spec.validate()?;
        let stage = ValidStageSpec::derived(StageSpec {
            constants: spec.constants,
            plate: spec.plate,
            propulsion_n: 0.0,
            initial_depth_m: spec.entry_m.z.max(0.0),
            seabed: Seabed {
                layers: spec.layers.clone(),
                changes: vec![],
            },
            solver: spec.solver,
            depth_gradient: [0.0, 1.0],
        });
        Ok(Self {
            spec,
            stage,
            mudline: ValidMudline::default(),
        })
    }

    /// The bore under `mudline` instead of the flat seabed at TVD 0 (see the module doc): its
    /// positions' z are then depths below the mudline's datum. The entry must lie in the soil,
    /// at or below the mudline (`entry.depth_below_mudline_m`).
    pub fn with_mudline(mut self, mudline: ValidMudline) -> Result<Self, ParamError> {
        let below = mudline.depth_below(&self.spec.entry_m);
        if below < -SURFACE_TOL_M {
            return Err(ParamError::new(
                "entry.depth_below_mudline_m",
                below,
                "an entry at or below the mudline",
            ));
        }
        self.mudline = mudline;
        Ok(self)
    }

    /// The mudline the bore lies under.
    pub fn mudline(&self) -> &ValidMudline {
        &self.mudline
    }

    /// The spec.
    pub fn spec(&self) -> &BoreSpec {
        &self.spec
    }

    /// The spec, to change it (it must be validated again to run, and given its mudline
    /// again: the spec does not hold it).
    pub fn into_inner(self) -> BoreSpec {
        self.spec
    }

    /// The entry pose.
    pub fn entry_pose(&self) -> BitPose {
        entry_pose(&self.spec)
    }

    /// Simulates a bore schedule from the entry; checks the schedule ([`validate_stage`]).
    pub fn run(&self, schedule: &[BoreStage], detail: Detail) -> Result<BoreRun, StageError> {
        self.run_from(&self.entry_pose(), schedule, detail)
    }

    /// Simulates a bore schedule from an arbitrary pose (e.g. a position fix during a job);
    /// checks the schedule ([`validate_stage`]). Stage indices in the records count from 0 at
    /// `start`.
    pub fn run_from(
        &self,
        start: &BitPose,
        schedule: &[BoreStage],
        detail: Detail,
    ) -> Result<BoreRun, StageError> {
        for (i, s) in schedule.iter().enumerate() {
            validate_stage(s, i)?;
        }
        self.run_checked(start, schedule, detail)
    }

    /// [`Self::run_from`] of a schedule the crate built from validated inputs (the planner's
    /// shots: toolfaces it chose, propulsions between validated limits, finite lengths ≥ 0);
    /// debug builds check the claim.
    pub(crate) fn run_derived(
        &self,
        start: &BitPose,
        schedule: &[BoreStage],
        detail: Detail,
    ) -> Result<BoreRun, StageError> {
        debug_assert!(schedule
            .iter()
            .enumerate()
            .all(|(i, s)| validate_stage(s, i).is_ok()));
        self.run_checked(start, schedule, detail)
    }

    /// The stage spec of a steer stage from `pose`, with the steer's axis t and toolface
    /// direction d. `propulsion_n` must be valid (finite, ≥ 0); debug builds check it.
    pub(crate) fn steer_stage(
        &self,
        pose: &BitPose,
        toolface_rad: f64,
        propulsion_n: f64,
    ) -> (ValidStageSpec, Vector3<f64>, Vector3<f64>) {
        let mut stage = self.stage.clone();
        let (t, d) = set_steer(&mut stage, &self.mudline, pose, toolface_rad, propulsion_n);
        (stage, t, d)
    }

    /// The bore with its solver tolerances loosened to at least `rtol` and `atol` (valid
    /// tolerances themselves): the planner's search copy.
    pub(crate) fn loosened(&self, rtol: f64, atol: f64) -> Self {
        let mut out = self.clone();
        out.spec.solver.rtol = out.spec.solver.rtol.max(rtol);
        out.spec.solver.atol = out.spec.solver.atol.max(atol);
        out.stage.loosen_tolerances(rtol, atol);
        out
    }

    fn run_checked(
        &self,
        start: &BitPose,
        schedule: &[BoreStage],
        detail: Detail,
    ) -> Result<BoreRun, StageError> {
        let mut stage_spec = self.stage.clone();
        run_schedule(self, &mut stage_spec, start, schedule, detail)
    }
}

impl std::ops::Deref for ValidBoreSpec {
    type Target = BoreSpec;
    fn deref(&self) -> &BoreSpec {
        &self.spec
    }
}

impl TryFrom<BoreSpec> for ValidBoreSpec {
    type Error = ParamError;
    fn try_from(spec: BoreSpec) -> Result<Self, ParamError> {
        Self::new(spec)
    }
}

/// Points the shared steer-stage spec at a steer from `pose` under `mudline`; returns (t, d).
fn set_steer(
    stage: &mut ValidStageSpec,
    mudline: &ValidMudline,
    pose: &BitPose,
    toolface_rad: f64,
    propulsion_n: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let t = pose.axis();
    let d = toolface_direction(&t, toolface_rad);
    let p = pose.position_m;
    stage.set_steer(
        propulsion_n,
        soil_depth(mudline, &p).max(0.0),
        [
            depth_rate(mudline, &p, &t).clamp(-1.0, 1.0),
            depth_rate(mudline, &p, &d).clamp(-1.0, 1.0),
        ],
    );
    (t, d)
}

/// The soil depth of `p`: its depth below the mudline (its TVD on the flat seabed at 0).
fn soil_depth(mudline: &ValidMudline, p: &Vector3<f64>) -> f64 {
    match mudline.mudline() {
        Mudline::Flat { depth_m } => p.z - depth_m,
        Mudline::Grid(_) => mudline.depth_below(p),
    }
}

/// How fast the soil depth grows along the unit direction `v` at `p`: v·down on a flat
/// mudline, v·down − ∇m·v_h under a sloping one.
fn depth_rate(mudline: &ValidMudline, p: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
    match mudline.mudline() {
        Mudline::Flat { .. } => v.dot(&DOWN),
        Mudline::Grid(_) => {
            let [gn, ge] = mudline.gradient_at(p.x, p.y);
            v.dot(&DOWN) - (gn * v.x + ge * v.y)
        }
    }
}

/// The length after which a drill of `length_m` along `t` from `p0` reaches the mudline, if it
/// comes out of the soil (more than [`SURFACE_TOL_M`] above it) within that length.
fn drill_cut(
    mudline: &ValidMudline,
    p0: &Vector3<f64>,
    t: &Vector3<f64>,
    length_m: f64,
) -> Option<f64> {
    match mudline.mudline() {
        Mudline::Flat { .. } => {
            let z0 = soil_depth(mudline, p0);
            (t.z < 0.0 && z0 + t.z * length_m < -SURFACE_TOL_M)
                .then(|| (z0.max(0.0) / -t.z).clamp(0.0, length_m))
        }
        Mudline::Grid(_) => mudline
            .first_exit(p0, &(p0 + t * length_m))
            .map(|s| (s * length_m).clamp(0.0, length_m)),
    }
}

/// Validates one stage of a schedule: a finite toolface, a propulsion in
/// [`crate::params::PROPULSION_N`], a finite drill length ≥ 0; `index` names it in errors.
pub fn validate_stage(stage: &BoreStage, index: usize) -> Result<(), ParamError> {
    match *stage {
        BoreStage::Steer {
            toolface_rad,
            propulsion_n,
        } => {
            if !toolface_rad.is_finite() {
                return Err(ParamError::new(
                    format!("schedule[{index}].toolface_deg"),
                    toolface_rad.to_degrees(),
                    "a finite toolface",
                ));
            }
            crate::params::PROPULSION_N.check_with(
                || format!("schedule[{index}].propulsion_n"),
                propulsion_n,
                "N",
            )?;
        }
        BoreStage::Drill { length_m } => {
            if !(length_m.is_finite() && length_m >= 0.0) {
                return Err(ParamError::new(
                    format!("schedule[{index}].drill_length_m"),
                    length_m,
                    "a finite length >= 0 m",
                ));
            }
        }
    }
    Ok(())
}

pub use crate::survey::{inc_azi, tangent};

/// The high side of axis `t`: the unit vector ⊥ t pointing most upward; north-referenced for a
/// vertical axis.
pub fn high_side(t: &Vector3<f64>) -> Vector3<f64> {
    let up = -DOWN;
    let h = up - t * up.dot(t);
    if h.norm() > 1e-9 {
        h.normalize()
    } else {
        let h = NORTH - t * NORTH.dot(t);
        h.normalize()
    }
}

/// The toolface direction d(ω) = cos ω h + sin ω (t × h) for axis `t`.
pub fn toolface_direction(t: &Vector3<f64>, toolface_rad: f64) -> Vector3<f64> {
    let h = high_side(t);
    let r = t.cross(&h);
    (h * toolface_rad.cos() + r * toolface_rad.sin()).normalize()
}

/// The attitude whose x column is the axis `t` and whose z column is the steering direction `d`.
pub fn attitude_from_axes(t: &Vector3<f64>, d: &Vector3<f64>) -> Rotation3<f64> {
    let y = d.cross(t);
    Rotation3::from_basis_unchecked(&[*t, y, *d])
}

/// J1(ω − π, I − π/2, A) of Eq. (5) as a rotation: the attitude of a bit at inclination I,
/// azimuth A, rolled to toolface ω.
pub fn attitude_from_survey(inc: f64, azi: f64, toolface_rad: f64) -> Rotation3<f64> {
    let m = crate::kinematics::j1(
        toolface_rad - std::f64::consts::PI,
        inc - std::f64::consts::FRAC_PI_2,
        azi,
    );
    Rotation3::from_matrix_unchecked(m)
}

/// What a station marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StationKind {
    /// The bore entry.
    Entry,
    /// Inside or at the end of a drill stage.
    Drill,
    /// Inside a steer stage (G moving along the plate).
    Steer,
    /// The tangent jump where a steer stage begins or ends (same MD as the previous station).
    Kink,
}

/// A point of the bore centreline (the path of G).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoreStation {
    /// Measured depth along the path of G, m.
    pub md_m: f64,
    /// Position (north, east, TVD), m.
    pub position_m: Vector3<f64>,
    /// Unit tangent of the path here (the direction of G's motion).
    pub tangent: Vector3<f64>,
    /// Unit bit axis here.
    pub axis: Vector3<f64>,
    /// Index of the stage this station belongs to.
    pub stage: usize,
    /// Toolface of that stage, rad (steer stages; `None` for drill stages and the entry).
    pub toolface_rad: Option<f64>,
    /// What it marks.
    pub kind: StationKind,
}

/// The record of one stage of a bore run.
#[derive(Debug, Clone, PartialEq)]
pub struct StageRecord {
    /// Index in the schedule.
    pub index: usize,
    /// The stage as drilled: the scheduled one, except that a drill cut at the seabed has its
    /// cut length (replaying it gives the same stage end, to the bit).
    pub stage: BoreStage,
    /// MD at the stage start, m.
    pub md_start_m: f64,
    /// MD at the stage end, m.
    pub md_end_m: f64,
    /// Deflection of the axis over the stage, rad (0 for drill stages).
    pub deflection_rad: f64,
    /// Depth of G at the stage start, m: its TVD, or its depth below the mudline for a bore
    /// given one.
    pub depth_start_m: f64,
    /// The stage summary (steer stages).
    pub summary: Option<Summary>,
    /// End reason `surfaced`: the path of G reached the seabed (TVD 0) moving up during this
    /// stage, and the stage was cut there ([`Surfacing`]). The bore ends with this stage.
    pub surfaced: bool,
}

/// Where a bore came out of the seabed: the first point after the start where the path of G
/// reaches TVD 0 (the mudline, for a bore given one) moving up. The stage that reaches it is cut there and the bore ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surfacing {
    /// Index of the stage that surfaced (counted from the run's start).
    pub stage: usize,
    /// MD of the surfacing point, m.
    pub md_m: f64,
    /// The surfacing point (north, east, TVD ≈ 0, or ≈ the mudline's depth), m.
    pub position_m: Vector3<f64>,
}

impl PathPoint for BoreStation {
    fn md_m(&self) -> f64 {
        self.md_m
    }
    fn position_m(&self) -> Vector3<f64> {
        self.position_m
    }
}

/// The state of the bit between stages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BitPose {
    /// MD, m.
    pub md_m: f64,
    /// Position of G, (N, E, TVD) m.
    pub position_m: Vector3<f64>,
    /// Attitude (x column = axis).
    pub attitude: Rotation3<f64>,
}

impl BitPose {
    /// The bit axis.
    pub fn axis(&self) -> Vector3<f64> {
        self.attitude * Vector3::x()
    }
}

/// A simulated bore.
#[derive(Debug, Clone, PartialEq)]
pub struct BoreRun {
    /// Stations along the path of G, in MD order.
    pub stations: Vec<BoreStation>,
    /// One record per stage.
    pub stages: Vec<StageRecord>,
    /// The final pose.
    pub end: BitPose,
    /// Where the bore reached the seabed and ended, if it did ([`SURFACE_TOL_M`]); the stages
    /// after the surfacing one were not drilled and have no record.
    pub surfaced: Option<Surfacing>,
}

/// Depth tolerance of the seabed, m: G is out of the soil when its TVD (its depth below the
/// mudline) is below −`SURFACE_TOL_M`, and a stage that ends moving up within `SURFACE_TOL_M`
/// of TVD 0 has reached the seabed. A drill cut at the seabed and written with the shortest
/// round-trip decimal lands within 1e-15 m of TVD 0 on replay, far inside it. It is the
/// mudline's tolerance, [`MUDLINE_TOL_M`] (1e-9 m).
pub const SURFACE_TOL_M: f64 = MUDLINE_TOL_M;

/// How much of a bore to record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Detail {
    /// Stations at every output-grid sample of steer stages and along drill stages.
    Stations,
    /// One station per stage end, with summaries from the fast path (for planning): no output
    /// grid, so a summary's maxima come from the accepted steps and events only. The stage
    /// ends are bit for bit those of [`Detail::Stations`].
    StageEnds,
}

/// The entry pose of a bore.
pub fn entry_pose(spec: &BoreSpec) -> BitPose {
    let t = tangent(spec.entry_inc_rad, spec.entry_azi_rad);
    let d = toolface_direction(&t, std::f64::consts::PI);
    BitPose {
        md_m: 0.0,
        position_m: spec.entry_m,
        attitude: attitude_from_axes(&t, &d),
    }
}

/// Simulates a bore schedule from the entry.
///
/// Validates `spec` and the schedule first. A bore run more than once (a planner, an ensemble)
/// validates its spec once instead, as a [`ValidBoreSpec`], and runs through
/// [`ValidBoreSpec::run`].
pub fn run_bore(
    spec: &BoreSpec,
    schedule: &[BoreStage],
    detail: Detail,
) -> Result<BoreRun, StageError> {
    run_bore_from(spec, &entry_pose(spec), schedule, detail)
}

/// Simulates a bore schedule from an arbitrary pose (e.g. a position fix during a job).
/// Stage indices in the records count from 0 at `start`. Validates `spec` and the schedule
/// first (see [`run_bore`]).
pub fn run_bore_from(
    spec: &BoreSpec,
    start: &BitPose,
    schedule: &[BoreStage],
    detail: Detail,
) -> Result<BoreRun, StageError> {
    ValidBoreSpec::new(spec.clone())?.run_from(start, schedule, detail)
}

fn run_schedule(
    spec: &ValidBoreSpec,
    stage_spec: &mut ValidStageSpec,
    start: &BitPose,
    schedule: &[BoreStage],
    detail: Detail,
) -> Result<BoreRun, StageError> {
    let mut pose = *start;
    let mut stations = vec![BoreStation {
        md_m: pose.md_m,
        position_m: pose.position_m,
        tangent: pose.axis(),
        axis: pose.axis(),
        stage: 0,
        toolface_rad: None,
        kind: StationKind::Entry,
    }];
    let mut stages = Vec::with_capacity(schedule.len());
    let mut surfaced = None;
    for (index, stage) in schedule.iter().enumerate() {
        let (next, record) = advance(spec, stage_spec, &pose, index, stage, detail, &mut stations)?;
        let (depth_next, depth_pose) = (
            soil_depth(&spec.mudline, &next.position_m),
            soil_depth(&spec.mudline, &pose.position_m),
        );
        let reached_seabed = record.surfaced
            || (depth_next <= SURFACE_TOL_M
                && depth_next < depth_pose
                && record.md_end_m > record.md_start_m);
        if detail == Detail::StageEnds {
            stations.push(BoreStation {
                md_m: next.md_m,
                position_m: next.position_m,
                tangent: next.axis(),
                axis: next.axis(),
                stage: index,
                toolface_rad: match stage {
                    BoreStage::Steer { toolface_rad, .. } => Some(*toolface_rad),
                    BoreStage::Drill { .. } => None,
                },
                kind: match stage {
                    BoreStage::Steer { .. } => StationKind::Steer,
                    BoreStage::Drill { .. } => StationKind::Drill,
                },
            });
        }
        stages.push(record);
        pose = next;
        if reached_seabed {
            surfaced = Some(Surfacing {
                stage: index,
                md_m: next.md_m,
                position_m: next.position_m,
            });
            if let Some(r) = stages.last_mut() {
                r.surfaced = true;
            }
            break;
        }
    }
    // MD is non-decreasing by construction up to round-off (ξ/ζ samples and the summary's
    // S_final are the same numbers reached by different sums); make it exact.
    for i in 1..stations.len() {
        if stations[i].md_m < stations[i - 1].md_m {
            stations[i].md_m = stations[i - 1].md_m;
        }
    }
    Ok(BoreRun {
        stations,
        stages,
        end: pose,
        surfaced,
    })
}

/// The stage spec of a steer stage from `pose` under the flat seabed at TVD 0 (exposed for
/// tests and sensitivities; a bore given a mudline builds its own, [`ValidBoreSpec`]). It is
/// not validated: a run of it validates it ([`crate::stage::run_stage`]); inside the crate a
/// bore's steer stages come from [`ValidBoreSpec`] and are not checked again.
pub fn steer_stage_spec(
    spec: &BoreSpec,
    pose: &BitPose,
    toolface_rad: f64,
    propulsion_n: f64,
) -> (StageSpec, Vector3<f64>, Vector3<f64>) {
    let t = pose.axis();
    let d = toolface_direction(&t, toolface_rad);
    let stage = StageSpec {
        constants: spec.constants,
        plate: spec.plate,
        propulsion_n,
        initial_depth_m: pose.position_m.z.max(0.0),
        seabed: Seabed {
            layers: spec.layers.clone(),
            changes: vec![],
        },
        solver: spec.solver,
        depth_gradient: [t.dot(&DOWN).clamp(-1.0, 1.0), d.dot(&DOWN).clamp(-1.0, 1.0)],
    };
    (stage, t, d)
}

fn advance(
    spec: &ValidBoreSpec,
    stage_spec: &mut ValidStageSpec,
    pose: &BitPose,
    index: usize,
    stage: &BoreStage,
    detail: Detail,
    stations: &mut Vec<BoreStation>,
) -> Result<(BitPose, StageRecord), StageError> {
    let (next, deflection_rad, summary, surfaced, drilled) = match *stage {
        BoreStage::Drill { length_m } => {
            let t = pose.axis();
            // a drill that would lift G out of the soil is cut where it reaches the seabed
            let cut = drill_cut(&spec.mudline, &pose.position_m, &t, length_m);
            let length_m = cut.unwrap_or(length_m);
            if detail == Detail::Stations {
                let n = (length_m / spec.drill_station_spacing_m).ceil().max(1.0) as usize;
                for k in 1..=n {
                    let s = length_m * k as f64 / n as f64;
                    stations.push(BoreStation {
                        md_m: pose.md_m + s,
                        position_m: pose.position_m + t * s,
                        tangent: t,
                        axis: t,
                        stage: index,
                        toolface_rad: None,
                        kind: StationKind::Drill,
                    });
                }
            }
            let next = BitPose {
                md_m: pose.md_m + length_m,
                position_m: pose.position_m + t * length_m,
                attitude: pose.attitude,
            };
            (
                next,
                0.0,
                None,
                cut.is_some(),
                BoreStage::Drill { length_m },
            )
        }
        BoreStage::Steer {
            toolface_rad,
            propulsion_n,
        } => {
            let (t, d) = set_steer(stage_spec, &spec.mudline, pose, toolface_rad, propulsion_n);
            let soil = |p: Vector3<f64>| soil_depth(&spec.mudline, &p);
            // under a gridded mudline the soil depth along the plate need not be monotone
            let flat = matches!(spec.mudline.mudline(), Mudline::Flat { .. });
            let alpha = spec.plate.guiding_angle_rad;
            let place = |xi: f64, zeta: f64| pose.position_m + t * xi + d * zeta;
            let dir = |beta: f64| t * beta.cos() + d * beta.sin();
            // The dense run is needed for the stations, and to locate a surfacing point; both
            // detail levels locate it on the same dense run, so their stage ends agree.
            let (summary, dense) = match detail {
                Detail::StageEnds => {
                    // no output grid: the stage end is the same to the bit, and a grid the
                    // caller never sees cost 59 % of a closed-loop sample's instructions
                    let grid = stage_spec.solver.output_interval_s;
                    stage_spec.set_output_grid(OutputGrid::None);
                    let summary = stage_spec.summary();
                    stage_spec.set_output_grid(OutputGrid::Restore(grid));
                    let summary = summary?;
                    let theta = summary.theta_final_deg().to_radians();
                    let end_z = soil(place(summary.x_final_m, summary.z_final_m));
                    // G's height along the plate is monotone unless its direction turns from
                    // up to down inside the stage (then it can poke out and back)
                    let hump = !flat || (dir(alpha).z < 0.0 && dir(alpha + theta).z > 0.0);
                    if end_z < -SURFACE_TOL_M || hump {
                        let run = stage_spec.run()?;
                        (run.summary.clone(), Some(run))
                    } else {
                        (summary, None)
                    }
                }
                Detail::Stations => {
                    let run = stage_spec.run()?;
                    (run.summary.clone(), Some(run))
                }
            };
            // (S, ξ, ζ, θ) at the stage end, or at the surfacing point
            let mut end = (
                summary.s_final_m,
                summary.x_final_m,
                summary.z_final_m,
                summary.theta_final_deg().to_radians(),
            );
            let mut cut_at = None;
            if let Some(run) = &dense {
                let z_of = |st: &crate::stage::State| soil(place(st.xi_m, st.zeta_m));
                for k in 1..run.trajectory.len() {
                    let (a, b) = (&run.trajectory[k - 1].state, &run.trajectory[k].state);
                    let (za, zb) = (z_of(a), z_of(b));
                    if zb < -SURFACE_TOL_M {
                        let w = if za > zb {
                            (za.max(0.0) / (za - zb)).clamp(0.0, 1.0)
                        } else {
                            0.0
                        };
                        let lerp = |x: f64, y: f64| x + w * (y - x);
                        end = (
                            lerp(a.s_m, b.s_m),
                            lerp(a.xi_m, b.xi_m),
                            lerp(a.zeta_m, b.zeta_m),
                            lerp(a.theta_rad, b.theta_rad),
                        );
                        cut_at = Some(k);
                        break;
                    }
                }
            }
            if detail == Detail::Stations {
                let run = dense.as_ref().expect("the dense run of a recorded stage");
                // the tangent jumps from the axis to the plate direction
                stations.push(BoreStation {
                    md_m: pose.md_m,
                    position_m: pose.position_m,
                    tangent: dir(alpha),
                    axis: t,
                    stage: index,
                    toolface_rad: Some(toolface_rad),
                    kind: StationKind::Kink,
                });
                let mut last_s = 0.0;
                let samples = &run.trajectory[..cut_at.unwrap_or(run.trajectory.len())];
                for s in samples {
                    let st = &s.state;
                    if st.s_m <= last_s {
                        continue; // G at rest: no new point of the centreline
                    }
                    last_s = st.s_m;
                    stations.push(BoreStation {
                        md_m: pose.md_m + st.s_m,
                        position_m: place(st.xi_m, st.zeta_m),
                        tangent: dir(alpha + st.theta_rad),
                        axis: t * st.theta_rad.cos() + d * st.theta_rad.sin(),
                        stage: index,
                        toolface_rad: Some(toolface_rad),
                        kind: StationKind::Steer,
                    });
                }
                if cut_at.is_some() {
                    stations.push(BoreStation {
                        md_m: pose.md_m + end.0,
                        position_m: place(end.1, end.2),
                        tangent: dir(alpha + end.3),
                        axis: t * end.3.cos() + d * end.3.sin(),
                        stage: index,
                        toolface_rad: Some(toolface_rad),
                        kind: StationKind::Steer,
                    });
                }
            }
            let theta = end.3;
            let axis = Unit::new_normalize(t.cross(&d));
            let rot = Rotation3::from_axis_angle(&axis, theta);
            let attitude = rot * attitude_from_axes(&t, &d);
            let next = BitPose {
                md_m: pose.md_m + end.0,
                position_m: place(end.1, end.2),
                attitude,
            };
            if detail == Detail::Stations {
                let new_axis = next.axis();
                if let Some(last) = stations.last_mut() {
                    // the last steer station is G's final position; make it exact
                    if last.kind == StationKind::Steer {
                        last.position_m = next.position_m;
                        last.md_m = next.md_m;
                    }
                }
                stations.push(BoreStation {
                    md_m: next.md_m,
                    position_m: next.position_m,
                    tangent: new_axis,
                    axis: new_axis,
                    stage: index,
                    toolface_rad: Some(toolface_rad),
                    kind: StationKind::Kink,
                });
            }
            (next, theta, Some(summary), cut_at.is_some(), *stage)
        }
    };
    Ok((
        next,
        StageRecord {
            index,
            stage: drilled,
            md_start_m: pose.md_m,
            md_end_m: next.md_m,
            deflection_rad,
            depth_start_m: soil_depth(&spec.mudline, &pose.position_m),
            summary,
            surfaced,
        },
    ))
}

/// The bend measure of a bore, shared by the planner's search and its judge: the largest sum
/// of the deflections of the steer stages i..=j, over every run of consecutive steers whose
/// gap (MD from the end of stage i to the start of stage j) is at most `window_m`, divided by
/// `window_m`, rad/m. The bend radius is its inverse.
///
/// It depends only on the stage records, so a stage-end run ([`Detail::StageEnds`]) and the
/// dense run of the same schedule give the same value to the bit. It bounds the axis measure
/// [`max_axis_curvature`] from above: two stations at most a window apart lie in or between
/// steers i..=j whose gap is at most the window, and the axis turns monotonically inside a
/// steer, so the angle between their axes is at most the sum of those deflections.
pub fn stage_bend_curvature(stages: &[StageRecord], window_m: f64) -> f64 {
    bend_curvature_after(&[], stages, window_m)
}

/// A steer stage as the bend measure ([`stage_bend_curvature`]) sees it: its MD span and its
/// deflection. A bore re-planned on the job carries the steers already drilled this way
/// (from the tally and the survey), so that the remainder's bend is measured across the
/// junction ([`bend_curvature_after`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteerSpan {
    /// MD at the steer's start, m.
    pub md_start_m: f64,
    /// MD at the steer's end, m.
    pub md_end_m: f64,
    /// Deflection of the axis over the steer, rad (its magnitude counts).
    pub deflection_rad: f64,
}

impl SteerSpan {
    /// The span of a steer stage's record; `None` for a drill stage.
    pub fn of(record: &StageRecord) -> Option<Self> {
        matches!(record.stage, BoreStage::Steer { .. }).then_some(Self {
            md_start_m: record.md_start_m,
            md_end_m: record.md_end_m,
            deflection_rad: record.deflection_rad,
        })
    }
}

/// The bend measure of a bore that continues past the steers `drilled` (MD order, each
/// ending at or before the first of `stages` starts) with the stage records `stages`:
/// [`stage_bend_curvature`] of the steers of both, drilled first, over only the runs of
/// steers i..=j that end at a steer of `stages` (i may be a drilled one), rad/m.
///
/// It is the share of the whole bore's bend measure that the continuation can change: a run
/// of drilled steers alone is the drilled bore's, which nothing after it can mend, and a
/// judge that counted it would refuse every continuation alike. Only drilled steers whose
/// end lies within `window_m` of the continuation's first steer can join one of its runs.
/// With `drilled` empty it is [`stage_bend_curvature`] of `stages`, to the bit.
pub fn bend_curvature_after(drilled: &[SteerSpan], stages: &[StageRecord], window_m: f64) -> f64 {
    let mut steers: Vec<SteerSpan> = drilled.to_vec();
    let first = steers.len();
    steers.extend(stages.iter().filter_map(SteerSpan::of));
    let mut worst: f64 = 0.0;
    for i in 0..steers.len() {
        let mut sum = 0.0;
        for j in i..steers.len() {
            if j > i && steers[j].md_start_m - steers[i].md_end_m > window_m {
                break;
            }
            sum += steers[j].deflection_rad.abs();
            if j >= first {
                worst = worst.max(sum / window_m);
            }
        }
    }
    worst
}

/// The tightest bend of the bit axis: the largest angle between the axes at two stations at
/// most `window_m` apart in MD, divided by `window_m`, rad/m. The wire spans `window_m`, so
/// kinks shorter than the window are averaged over it. The bend radius is its inverse.
pub fn max_axis_curvature(stations: &[BoreStation], window_m: f64) -> f64 {
    let mut worst: f64 = 0.0;
    let mut j = 0;
    for i in 0..stations.len() {
        if j < i {
            j = i;
        }
        while j + 1 < stations.len() && stations[j + 1].md_m - stations[i].md_m <= window_m {
            j += 1;
        }
        for k in i + 1..=j {
            let c = stations[i].axis.dot(&stations[k].axis).clamp(-1.0, 1.0);
            let ang = stations[i].axis.cross(&stations[k].axis).norm().atan2(c);
            worst = worst.max(ang / window_m);
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::soil::Soil;
    use crate::stage::run_stage;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn spec() -> BoreSpec {
        let base = StageSpec::paper_baseline();
        BoreSpec {
            constants: base.constants,
            plate: base.plate,
            layers: base.seabed.layers.clone(),
            entry_m: Vector3::new(0.0, 0.0, 1.0),
            entry_inc_rad: FRAC_PI_2,
            entry_azi_rad: 0.0,
            solver: base.solver,
            drill_station_spacing_m: 0.5,
        }
    }

    /// A bore validated once runs its steer stages on one shared stage spec, set in place per
    /// stage: on a seeded family of schedules it gives, to the bit, the runs of stage specs
    /// built and validated afresh for every steer stage (`steer_stage_spec` + `run_stage`).
    #[test]
    fn shared_steer_stage_spec_equals_fresh_specs() {
        use crate::seed::splitmix64;
        use crate::stats::unit_f64;
        let valid = ValidBoreSpec::new(spec()).unwrap();
        for seed in 0..6u64 {
            let mut s = seed;
            let mut u = || unit_f64(splitmix64(&mut s));
            let mut pose = valid.entry_pose();
            for _ in 0..3 {
                let stage = BoreStage::Steer {
                    toolface_rad: 2.0 * PI * u(),
                    propulsion_n: 1500.0 + 2000.0 * u(),
                };
                let BoreStage::Steer {
                    toolface_rad,
                    propulsion_n,
                } = stage
                else {
                    unreachable!()
                };
                let (fresh, _, _) = steer_stage_spec(&spec(), &pose, toolface_rad, propulsion_n);
                let (shared, _, _) = valid.steer_stage(&pose, toolface_rad, propulsion_n);
                assert_eq!(shared, fresh, "seed {seed}");
                let run = valid.run_from(&pose, &[stage], Detail::Stations).unwrap();
                let summary = run_stage(&fresh).unwrap().summary;
                assert_eq!(
                    run.stages[0].summary.as_ref(),
                    Some(&summary),
                    "seed {seed}"
                );
                for detail in [Detail::Stations, Detail::StageEnds] {
                    let again = run_bore_from(&spec(), &pose, &[stage], detail).unwrap();
                    let once = valid.run_from(&pose, &[stage], detail).unwrap();
                    assert_eq!(again, once, "seed {seed}");
                }
                pose = run.end;
            }
        }
    }

    /// A bore validated once still checks every schedule it is given, with the key paths of
    /// `run_bore`; and its spec is rejected with `BoreSpec::validate`'s error.
    #[test]
    fn a_valid_bore_checks_its_schedules() {
        let valid = ValidBoreSpec::new(spec()).unwrap();
        let bad = [
            BoreStage::Drill { length_m: 1.0 },
            BoreStage::Steer {
                toolface_rad: PI,
                propulsion_n: -1.0,
            },
        ];
        let e = valid.run(&bad, Detail::StageEnds).unwrap_err().to_string();
        assert!(e.contains("schedule[1].propulsion_n"), "{e}");
        let mut s = spec();
        s.layers.clear();
        assert_eq!(
            ValidBoreSpec::new(s.clone()).unwrap_err(),
            s.validate().unwrap_err()
        );
    }

    /// At zero roll (toolface 180°, horizontal entry) one steer stage is the paper's 2D stage.
    #[test]
    fn zero_roll_reduces_to_the_2d_stage() {
        let s = spec();
        let sched = [BoreStage::Steer {
            toolface_rad: PI,
            propulsion_n: 3000.0,
        }];
        let bore = run_bore(&s, &sched, Detail::Stations).unwrap();
        let two_d = run_stage(&StageSpec::paper_baseline()).unwrap().summary;
        let end = bore.end;
        assert!((end.position_m.x - two_d.x_final_m).abs() < 1e-12);
        assert!(end.position_m.y.abs() < 1e-12);
        assert!((end.position_m.z - (1.0 + two_d.z_final_m)).abs() < 1e-12);
        let (inc, azi) = inc_azi(&end.axis());
        assert!((inc - (FRAC_PI_2 - two_d.theta_final_deg().to_radians())).abs() < 1e-12);
        assert!(azi.abs() < 1e-12);
        assert!((end.md_m - two_d.s_final_m).abs() < 1e-12);
        // the fast path (no output grid) ends at the same pose, to the bit
        let fast = run_bore(&s, &sched, Detail::StageEnds).unwrap();
        assert_eq!(fast.end, end);
    }

    #[test]
    fn toolface_directions() {
        let t = tangent(FRAC_PI_2, 0.0); // horizontal, north
        let close = |a: Vector3<f64>, b: Vector3<f64>| (a - b).norm() < 1e-12;
        assert!(close(toolface_direction(&t, 0.0), -DOWN), "high side is up");
        assert!(close(toolface_direction(&t, PI), DOWN), "low side is down");
        assert!(
            close(
                toolface_direction(&t, FRAC_PI_2),
                Vector3::new(0.0, 1.0, 0.0)
            ),
            "right is east"
        );
        assert!(
            close(
                toolface_direction(&t, 1.5 * PI),
                Vector3::new(0.0, -1.0, 0.0)
            ),
            "left is west"
        );
    }

    /// The attitude carried by the bore equals J1(ω − π, I − π/2, A) of Eq. (5).
    #[test]
    fn attitude_is_j1() {
        for (inc, azi, tf) in [
            (1.2, 0.3, 0.0),
            (0.4, 2.0, 1.0),
            (2.0, 4.0, 3.5),
            (FRAC_PI_2, 0.0, PI),
        ] {
            let t = tangent(inc, azi);
            let d = toolface_direction(&t, tf);
            let a = attitude_from_axes(&t, &d);
            let b = attitude_from_survey(inc, azi, tf);
            assert!((a.matrix() - b.matrix()).norm() < 1e-12, "{inc} {azi} {tf}");
        }
    }

    #[test]
    fn right_turn_goes_east_and_drill_is_straight() {
        let s = spec();
        let sched = [
            BoreStage::Drill { length_m: 2.0 },
            BoreStage::Steer {
                toolface_rad: FRAC_PI_2,
                propulsion_n: 3000.0,
            },
            BoreStage::Drill { length_m: 5.0 },
        ];
        let bore = run_bore(&s, &sched, Detail::Stations).unwrap();
        let (inc, azi) = inc_azi(&bore.end.axis());
        assert!(
            (inc - FRAC_PI_2).abs() < 1e-9,
            "a right turn keeps a horizontal bore horizontal"
        );
        assert!(azi > 0.1 && azi < 0.5, "azimuth turned right: {azi}");
        assert!(bore.end.position_m.y > 0.5);
        assert!((bore.end.position_m.z - 1.0).abs() < 1e-9);
        // MD is non-decreasing and stations are finite
        assert!(bore.stations.windows(2).all(|w| w[1].md_m >= w[0].md_m));
        let layered = BoreSpec {
            layers: vec![
                Layer {
                    top_depth_m: 0.0,
                    soil: Soil::preset("soft").unwrap(),
                },
                Layer {
                    top_depth_m: 3.0,
                    soil: Soil::preset("hard").unwrap(),
                },
            ],
            ..s
        };
        let down = [
            BoreStage::Steer {
                toolface_rad: PI,
                propulsion_n: 3000.0,
            },
            BoreStage::Drill { length_m: 10.0 },
            BoreStage::Steer {
                toolface_rad: PI,
                propulsion_n: 3000.0,
            },
        ];
        let b = run_bore(&layered, &down, Detail::StageEnds).unwrap();
        assert!(
            b.stages[2].depth_start_m > 3.0,
            "second steer starts in the hard layer"
        );
        assert!(
            b.stages[2].deflection_rad < b.stages[0].deflection_rad,
            "hard soil deflects less"
        );
    }

    #[test]
    fn bend_measure() {
        let s = spec();
        let sched = [
            BoreStage::Steer {
                toolface_rad: 0.0,
                propulsion_n: 3000.0,
            },
            BoreStage::Drill { length_m: 3.0 },
        ];
        let bore = run_bore(&s, &sched, Detail::Stations).unwrap();
        let theta = bore.stages[0].deflection_rad;
        let k = max_axis_curvature(&bore.stations, 1.0);
        assert!((k - theta / 1.0).abs() < 1e-9, "{k} vs {theta}");
    }

    /// A plane mudline m = `depth` + `gn` · north on a grid over the bores of these tests.
    fn plane_mudline(depth: f64, gn: f64) -> ValidMudline {
        use crate::site::grid::{Grid, GridSpec};
        let (rows, cols, cell) = (61, 11, 2.0);
        let values = (0..rows)
            .flat_map(|r| (0..cols).map(move |_| depth + gn * (-20.0 + cell * r as f64)))
            .collect();
        let grid = Grid::new(GridSpec {
            origin_east_m: -10.0,
            origin_north_m: -20.0,
            cell_east_m: cell,
            cell_north_m: cell,
            rows,
            cols,
            values,
        })
        .unwrap();
        ValidMudline::new(Mudline::Grid(std::sync::Arc::new(grid))).unwrap()
    }

    fn schedules() -> Vec<Vec<BoreStage>> {
        let steer = |tf: f64| BoreStage::Steer {
            toolface_rad: tf,
            propulsion_n: 3000.0,
        };
        vec![
            vec![
                steer(PI),
                BoreStage::Drill { length_m: 4.0 },
                steer(FRAC_PI_2),
            ],
            vec![steer(0.0), steer(0.0), BoreStage::Drill { length_m: 30.0 }],
            vec![BoreStage::Drill { length_m: 2.0 }, steer(1.0), steer(5.5)],
        ]
    }

    /// Under a gridded mudline that is the flat seabed at depth 0, and under a flat one
    /// 7 m below the datum with the entry 7 m deeper, a bore runs as on the flat seabed (to
    /// round-off: these go through the mudline's own formulas), surfacings included.
    #[test]
    fn a_level_mudline_gives_the_flat_seabed_bore() {
        let flat = ValidBoreSpec::new(spec()).unwrap();
        let gridded = flat.clone().with_mudline(plane_mudline(0.0, 0.0)).unwrap();
        let mut deeper_spec = spec();
        deeper_spec.entry_m.z += 7.0;
        let deeper = ValidBoreSpec::new(deeper_spec)
            .unwrap()
            .with_mudline(ValidMudline::new(Mudline::Flat { depth_m: 7.0 }).unwrap())
            .unwrap();
        let same = flat.clone().with_mudline(ValidMudline::default()).unwrap();
        for sched in schedules() {
            for detail in [Detail::Stations, Detail::StageEnds] {
                let a = flat.run(&sched, detail).unwrap();
                assert_eq!(
                    same.run(&sched, detail).unwrap(),
                    a,
                    "the default is the flat seabed"
                );
                let shift = Vector3::new(0.0, 0.0, 7.0);
                for (b, dz) in [
                    (gridded.run(&sched, detail).unwrap(), Vector3::zeros()),
                    (deeper.run(&sched, detail).unwrap(), shift),
                ] {
                    assert_eq!(a.surfaced.is_some(), b.surfaced.is_some(), "{sched:?}");
                    assert!(
                        (a.end.position_m + dz - b.end.position_m).norm() < 1e-9,
                        "{sched:?}"
                    );
                    assert_eq!(a.stages.len(), b.stages.len());
                    for (x, y) in a.stages.iter().zip(&b.stages) {
                        assert!((x.depth_start_m - y.depth_start_m).abs() < 1e-9);
                    }
                }
            }
        }
        assert!(schedules().iter().any(|s| flat
            .run(s, Detail::StageEnds)
            .unwrap()
            .surfaced
            .is_some()));
    }

    /// A steer stage under a sloping mudline starts at the depth below it, and its soil
    /// depth changes along t and d by t·down − ∇m·t_h and d·down − ∇m·d_h.
    #[test]
    fn a_sloping_mudline_sets_the_steer_stage_depth_and_gradient() {
        let valid = ValidBoreSpec::new(spec())
            .unwrap()
            .with_mudline(plane_mudline(0.0, 0.05))
            .unwrap();
        let mut pose = valid.entry_pose();
        pose.position_m = Vector3::new(5.0, 0.0, 1.0); // the mudline is 0.25 m deep here
        let (stage, t, d) = valid.steer_stage(&pose, PI, 3000.0);
        assert!((stage.initial_depth_m - 0.75).abs() < 1e-12);
        assert!((t - Vector3::x()).norm() < 1e-12 && (d - DOWN).norm() < 1e-12);
        let [gt, gd] = stage.depth_gradient;
        assert!(
            (gt + 0.05).abs() < 1e-12 && (gd - 1.0).abs() < 1e-12,
            "{gt} {gd}"
        );
        let e = ValidBoreSpec::new(spec())
            .unwrap()
            .with_mudline(plane_mudline(3.0, 0.0))
            .unwrap_err()
            .to_string();
        assert!(e.contains("entry.depth_below_mudline_m = -2"), "{e}");
    }

    /// A drill rising 5° toward a seabed that rises 1:20 northward comes out where the line
    /// meets the plane, 1 / (sin 5° − 0.05 cos 5°) m on (11.5 m on the flat seabed); a steer
    /// up ends the bore on the mudline.
    #[test]
    fn a_bore_surfaces_on_a_sloping_mudline() {
        let mut s = spec();
        s.entry_inc_rad = FRAC_PI_2 + 5f64.to_radians();
        let valid = ValidBoreSpec::new(s)
            .unwrap()
            .with_mudline(plane_mudline(0.0, -0.05))
            .unwrap();
        let run = valid
            .run(&[BoreStage::Drill { length_m: 40.0 }], Detail::Stations)
            .unwrap();
        let (si, co) = 5f64.to_radians().sin_cos();
        let want = 1.0 / (si - 0.05 * co);
        let out = run.surfaced.expect("surfaced");
        assert!((out.md_m - want).abs() < 1e-9, "{} vs {want}", out.md_m);
        assert!(valid.mudline().depth_below(&out.position_m).abs() < 1e-9);
        let up = [
            BoreStage::Steer {
                toolface_rad: 0.0,
                propulsion_n: 3000.0,
            },
            BoreStage::Drill { length_m: 60.0 },
        ];
        for detail in [Detail::Stations, Detail::StageEnds] {
            let run = valid.run(&up, detail).unwrap();
            let out = run.surfaced.expect("surfaced");
            assert!(
                valid.mudline().depth_below(&out.position_m).abs() < 1e-9,
                "{detail:?}"
            );
            assert!(
                out.position_m.z < 0.0,
                "out where the seabed has risen above the datum"
            );
        }
    }

    /// On seeded sloping mudlines (up to 1:20, any direction) and seeded schedules, a bore
    /// stays in the soil up to its end (the site's judge, between stations too), ends on the
    /// mudline when it surfaces, and its stage-end run ends where its dense run does, to the
    /// bit.
    #[test]
    fn bores_under_seeded_sloping_mudlines_stay_in_the_soil() {
        use crate::seed::splitmix64;
        use crate::site::grid::{Grid, GridSpec};
        use crate::site::measure::first_above_mudline;
        let mut surfaced = 0;
        for seed in 0..8u64 {
            let mut st = seed;
            let mut u = || (splitmix64(&mut st) >> 11) as f64 / (1u64 << 53) as f64;
            let (slope, dir) = (0.05 * u(), 2.0 * PI * u());
            let (gn, ge) = (slope * dir.cos(), slope * dir.sin());
            let values = (0..41)
                .flat_map(|r| (0..41).map(move |c| (r, c)))
                .map(|(r, c)| 20.0 + gn * (-40.0 + 2.0 * r as f64) + ge * (-40.0 + 2.0 * c as f64))
                .collect();
            let grid = Grid::new(GridSpec {
                origin_east_m: -40.0,
                origin_north_m: -40.0,
                cell_east_m: 2.0,
                cell_north_m: 2.0,
                rows: 41,
                cols: 41,
                values,
            })
            .unwrap();
            let mudline = Mudline::Grid(std::sync::Arc::new(grid));
            let mut s = spec();
            s.entry_m.z = 21.0;
            let valid = ValidBoreSpec::new(s)
                .unwrap()
                .with_mudline(ValidMudline::new(mudline.clone()).unwrap())
                .unwrap();
            let mut sched: Vec<BoreStage> = (0..3)
                .map(|_| BoreStage::Steer {
                    toolface_rad: 2.0 * PI * u(),
                    propulsion_n: 1500.0 + 2000.0 * u(),
                })
                .collect();
            sched.push(BoreStage::Drill { length_m: 25.0 });
            let dense = valid.run(&sched, Detail::Stations).unwrap();
            let ends = valid.run(&sched, Detail::StageEnds).unwrap();
            assert_eq!(dense.end, ends.end, "seed {seed}");
            let above = first_above_mudline(&dense.stations, &mudline, f64::INFINITY).unwrap();
            assert_eq!(above, None, "seed {seed}");
            if let Some(out) = dense.surfaced {
                assert!(
                    valid.mudline().depth_below(&out.position_m).abs() < 1e-9,
                    "seed {seed}"
                );
                surfaced += 1;
            }
        }
        assert!(surfaced >= 2, "the family surfaces: {surfaced} of 8");
    }
}
