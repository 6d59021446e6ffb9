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
//! **Layer horizons.** A bore given horizons ([`ValidBoreSpec::with_horizons`]) starts each
//! steer stage with the layers at G ([`LayerHorizons::layers_at`]: a layer's top at its
//! horizon's depth below the mudline there), which hold over the stage.
//!
//! Hand-written: no crate models this bit.

use nalgebra::Vector3;

use crate::error::{ParamError, StageError};
use crate::params::{BitConstants, GuidingPlate};
use crate::site::grid::ValidMudline;
use crate::site::horizon::LayerHorizons;
use crate::soil::{validate_layers, Layer, Seabed};
use crate::stage::{SolverOptions, StageSpec, ValidStageSpec};
use run::run_schedule;
use steer::set_steer;

mod bend;
mod frame;
mod records;
mod run;
mod steer;
#[cfg(test)]
mod tests;

pub use bend::{bend_curvature_after, max_axis_curvature, stage_bend_curvature, SteerSpan};
pub use frame::{attitude_from_axes, attitude_from_survey, high_side, toolface_direction};
pub use records::{
    BitPose, BoreRun, BoreStation, Detail, StageRecord, StationKind, Surfacing, SURFACE_TOL_M,
};
pub use run::{entry_pose, run_bore, run_bore_from, steer_stage_spec};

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
    /// The layers' horizons, empty unless given ([`Self::with_horizons`]).
    horizons: LayerHorizons,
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
            horizons: LayerHorizons::default(),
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

    /// The bore with some of its layers' tops given as surfaces below the mudline's datum
    /// ([`LayerHorizons`], one entry per layer of `seabed.layers`): each steer stage takes the
    /// layers at its start point ([`LayerHorizons::layers_at`]) instead of the seabed's
    /// `top_depth_m` below the mudline. Horizons without a surface (none given, or all
    /// `None`) leave the bore as it was.
    pub fn with_horizons(mut self, horizons: LayerHorizons) -> Result<Self, ParamError> {
        if !horizons.any() {
            self.horizons = LayerHorizons::default();
            return Ok(self);
        }
        if horizons.len() != self.spec.layers.len() {
            return Err(ParamError::new(
                "seabed.layers",
                horizons.len() as f64,
                "one horizon entry per layer",
            ));
        }
        self.horizons = horizons;
        Ok(self)
    }

    /// The layers' horizons (empty when the layers follow the mudline).
    pub fn horizons(&self) -> &LayerHorizons {
        &self.horizons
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
        let (t, d) = set_steer(&mut stage, self, pose, toolface_rad, propulsion_n);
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
