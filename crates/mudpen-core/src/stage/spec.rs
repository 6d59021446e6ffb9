//! The stage's inputs and outputs as values: the spec and its solver options, the state, the
//! samples and events the simulator emits, and the observer trait that receives them.

use crate::dynamics::{DofMode, Modes};
use crate::error::ParamError;
use crate::forces::SoilForces;
use crate::params::{
    BitConstants, GuidingPlate, Interval, ATOL, INITIAL_DEPTH_M, PROPULSION_N, RTOL,
};
use crate::soil::Seabed;

/// The largest deflection |θ| the model describes, rad: a right angle. Beyond it the bit
/// points along the seabed or back up, and neither the channel constraint nor the passive
/// stress at the bit's depth describes its motion (see [`super::EndReason::DeflectionLimit`]).
pub const MAX_DEFLECTION_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// Number of state variables.
pub const NSTATES: usize = 6;

/// Integration and output settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Relative tolerance, in [`RTOL`]. Default 1e-8: halving it moves the final deflection
    /// by < 1e-6 relative on the baseline.
    pub rtol: f64,
    /// Absolute tolerance (m, m/s, rad, rad/s alike), in [`ATOL`]. Default 1e-10.
    pub atol: f64,
    /// Time limit of the stage, s. Default 10 s, several times the paper's stages (≈ 1.4 s).
    pub t_max_s: f64,
    /// Output interval of the recorded trajectory, s; `None` records only events. Default 1 ms.
    pub output_interval_s: Option<f64>,
    /// Initial step size, s. Default 1e-4 s, well below the translation's half-period (0.11 s).
    /// Both engines choose the first step as diffsol does (Hairer, Nørsett and Wanner, I
    /// §II.4), capped at 100 × 1e-6 s when the initial state is zero: only this value's sign
    /// is used.
    pub initial_step_s: f64,
    /// Maximum number of hybrid events before the stage is declared chattering. Default 10 000.
    pub max_events: usize,
    /// Maximum number of accepted steps of one stage. Default 100 000: a stiff constant set
    /// (e.g. steep soil scaling at depth) then runs slowly rather than failing.
    pub max_steps: usize,
    /// The integrator. Both run the Tsitouras 5(4) pair with the same events and dense
    /// output; their error weights differ, so they take different steps; see [`Engine`].
    pub engine: Engine,
}

/// Which implementation of the Tsitouras 5(4) integrator drives a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Engine {
    /// The core's own fixed-size stepper on `[f64; 6]` (`solver.engine = "native"`): diffsol's
    /// tableau, dense output, initial step, step bounds and root finding, with error weights
    /// on the largest magnitude of each component over the stage so far (so a rate that
    /// passes through zero at a stop keeps its scale). It takes fewer steps than diffsol and
    /// meets the agreement rule of [`crate::stage::agreement`]. The default.
    #[default]
    Native,
    /// diffsol's `tsit45` (`solver.engine = "diffsol"`), kept as the reference.
    Diffsol,
}

impl Engine {
    /// `native` or `diffsol`, the scenario spelling.
    pub fn label(&self) -> &'static str {
        match self {
            Engine::Native => "native",
            Engine::Diffsol => "diffsol",
        }
    }
}

impl std::str::FromStr for Engine {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "native" => Ok(Engine::Native),
            "diffsol" => Ok(Engine::Diffsol),
            _ => Err(ParamError::new(
                "solver.engine",
                f64::NAN,
                "\"native\" or \"diffsol\"",
            )),
        }
    }
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            rtol: 1e-8,
            atol: 1e-10,
            t_max_s: 10.0,
            output_interval_s: Some(1e-3),
            initial_step_s: 1e-4,
            max_events: 10_000,
            max_steps: 100_000,
            engine: Engine::default(),
        }
    }
}

impl SolverOptions {
    /// Checks the ranges: `rtol` in [`RTOL`], `atol` in [`ATOL`], a finite time limit > 0,
    /// an output interval in (0, t_max_s] giving at most 10⁷ rows, a step budget ≥ 1 and an
    /// initial step > 0. Errors name `PREFIX.rtol`, `PREFIX.atol`, ….
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        RTOL.check_with(|| format!("{prefix}.rtol"), self.rtol, "")?;
        ATOL.check_with(|| format!("{prefix}.atol"), self.atol, "")?;
        if !(self.t_max_s.is_finite() && self.t_max_s > 0.0) {
            return Err(ParamError::new(
                format!("{prefix}.t_max_s"),
                self.t_max_s,
                "a finite time limit > 0 s",
            ));
        }
        if let Some(dt) = self.output_interval_s {
            if !(dt.is_finite() && dt > 0.0 && dt <= self.t_max_s) {
                return Err(ParamError::new(
                    format!("{prefix}.output_interval_s"),
                    dt,
                    "an output interval in (0, t_max_s]",
                ));
            }
            if self.t_max_s / dt > 1e7 {
                return Err(ParamError::new(
                    format!("{prefix}.output_interval_s"),
                    dt,
                    "at most 10^7 output rows (t_max_s / output_interval_s)",
                ));
            }
        }
        if self.max_steps == 0 {
            return Err(ParamError::new(
                format!("{prefix}.max_steps"),
                0.0,
                "at least one step",
            ));
        }
        if !(self.initial_step_s.is_finite() && self.initial_step_s > 0.0) {
            return Err(ParamError::new(
                format!("{prefix}.initial_step_s"),
                self.initial_step_s,
                "an initial step > 0 s",
            ));
        }
        Ok(())
    }
}

/// Everything one steering stage needs.
#[derive(Debug, Clone, PartialEq)]
pub struct StageSpec {
    /// Bit, pipe and compaction constants.
    pub constants: BitConstants,
    /// Guiding plate.
    pub plate: GuidingPlate,
    /// Propulsion F along the bit axis, N, in [`PROPULSION_N`] (0 to 1 MN).
    pub propulsion_n: f64,
    /// Initial depth of G below the seabed, H0, m, in [`INITIAL_DEPTH_M`]. docs/model.md §8 pins
    /// 1.0 m for the paper.
    pub initial_depth_m: f64,
    /// The seabed and its scheduled changes.
    pub seabed: Seabed,
    /// Integration settings.
    pub solver: SolverOptions,
    /// Depth gradient [∂H/∂ξ, ∂H/∂ζ] of the stage plane: H = H0 + g_ξ ξ + g_ζ ζ. Default
    /// [0, 1], the paper's 2D case (ξ horizontal, ζ down). A 3D bore stage whose axis t and
    /// steering direction d are inclined uses [t·down, d·down]; each component in [−1, 1].
    pub depth_gradient: [f64; 2],
}

impl StageSpec {
    /// The paper's IV.A/IV.D baseline with the V1 constants: paper-a soil, α = 30°,
    /// F = 3000 N, A = 0.025 m², H0 = 1 m.
    pub fn paper_baseline() -> Self {
        Self {
            constants: BitConstants::V1,
            plate: GuidingPlate {
                guiding_angle_rad: 30f64.to_radians(),
                area_m2: 0.025,
            },
            propulsion_n: 3000.0,
            initial_depth_m: 1.0,
            seabed: Seabed::uniform(crate::soil::Soil::preset("paper-a").expect("preset")),
            solver: SolverOptions::default(),
            depth_gradient: [0.0, 1.0],
        }
    }

    /// Checks what drives a stage and where it starts: the propulsion in [`PROPULSION_N`] and
    /// the initial depth in [`INITIAL_DEPTH_M`]. Errors name `PREFIX.propulsion_n` and
    /// `PREFIX.initial_depth_m`. Part of [`Self::validate`] (with `stage`); a scenario file's
    /// `[stage]` table calls it as it is read.
    ///
    /// ```
    /// use mudpen_core::stage::StageSpec;
    /// assert!(StageSpec::validate_drive("stage", 3000.0, 1.0).is_ok());
    /// let e = StageSpec::validate_drive("stage", 1e9, 1.0).unwrap_err();
    /// assert_eq!(e.to_string(), "stage.propulsion_n = 1000000000 is not allowed: expected a value in [0, 1e6] N");
    /// ```
    pub fn validate_drive(
        prefix: &str,
        propulsion_n: f64,
        initial_depth_m: f64,
    ) -> Result<(), ParamError> {
        Self::check_drive(prefix, propulsion_n, initial_depth_m, INITIAL_DEPTH_M)
    }

    /// [`Self::validate_drive`] with the initial depth in `depths`.
    fn check_drive(
        prefix: &str,
        propulsion_n: f64,
        initial_depth_m: f64,
        depths: Interval,
    ) -> Result<(), ParamError> {
        PROPULSION_N.check_with(|| format!("{prefix}.propulsion_n"), propulsion_n, "N")?;
        depths.check_with(
            || format!("{prefix}.initial_depth_m"),
            initial_depth_m,
            "m below the seabed",
        )
    }

    /// Validates every input against the core's declared ranges ([`BitConstants::validate`],
    /// [`GuidingPlate::validate`], [`Self::validate_drive`], the seabed,
    /// [`SolverOptions::validate`], the depth gradient); error names use scenario-key
    /// spelling (`stage.propulsion_n`, `solver.rtol`).
    pub fn validate(&self) -> Result<(), ParamError> {
        self.validate_within(INITIAL_DEPTH_M)
    }

    /// [`Self::validate`] with the initial depth in `depths` rather than [`INITIAL_DEPTH_M`].
    fn validate_within(&self, depths: Interval) -> Result<(), ParamError> {
        self.constants.validate("bit")?;
        self.plate.validate("plate")?;
        Self::check_drive("stage", self.propulsion_n, self.initial_depth_m, depths)?;
        self.seabed.validate("seabed")?;
        self.solver.validate("solver")?;
        for (i, g) in self.depth_gradient.iter().enumerate() {
            if !(g.is_finite() && g.abs() <= 1.0 + 1e-12) {
                return Err(ParamError::new(
                    format!("stage.depth_gradient[{i}]"),
                    *g,
                    "a direction cosine in [-1, 1]",
                ));
            }
        }
        Ok(())
    }
}

/// The initial depths, m, of the stage specs the crate derives (a bore's steer stages): any
/// finite depth ≥ 0. A steer stage starts wherever the bore has reached, which the bore's own
/// validation bounds ([`crate::bore::BoreSpec::validate`]: an entry at or below the seabed),
/// not the [`INITIAL_DEPTH_M`] a stage of one's own may start at.
const DERIVED_DEPTH_M: Interval = Interval::closed_open(0.0, f64::INFINITY);

/// A [`StageSpec`] whose every input has passed [`StageSpec::validate`].
///
/// The only ways to get one are [`ValidStageSpec::new`] (or `TryFrom<StageSpec>`), which
/// validate, and the crate's own derivations from an already valid spec (a bore's steer stage,
/// whose new inputs come from a validated bore and schedule). The simulator, [`run`] and the
/// bore, planner and ensemble fast paths take it and never check again: a stage is validated
/// once where its inputs are parsed, not at every run.
///
/// It reads as a [`StageSpec`] (`Deref`); to change a field, take the spec out with
/// [`ValidStageSpec::into_inner`] and validate the result again.
///
/// ```
/// use mudpen_core::stage::{StageSpec, ValidStageSpec};
/// let valid = ValidStageSpec::new(StageSpec::paper_baseline()).unwrap();
/// assert_eq!(valid.run().unwrap().summary.end_reason.label(), "equilibrium");
/// let mut bad = StageSpec::paper_baseline();
/// bad.propulsion_n = -1.0;
/// assert_eq!(ValidStageSpec::new(bad).unwrap_err().name, "stage.propulsion_n");
/// ```
///
/// [`run`]: ValidStageSpec::run
#[derive(Debug, Clone, PartialEq)]
pub struct ValidStageSpec(StageSpec);

impl ValidStageSpec {
    /// Validates `spec` ([`StageSpec::validate`]; errors use scenario-key spelling).
    pub fn new(spec: StageSpec) -> Result<Self, ParamError> {
        spec.validate()?;
        Ok(Self(spec))
    }

    /// The spec.
    pub fn spec(&self) -> &StageSpec {
        &self.0
    }

    /// The spec, to change it (it must be validated again to run).
    pub fn into_inner(self) -> StageSpec {
        self.0
    }

    /// A spec the crate derived from validated inputs only (see the type's doc); debug builds
    /// check the claim, with the initial depth in [`DERIVED_DEPTH_M`].
    pub(crate) fn derived(spec: StageSpec) -> Self {
        debug_assert_eq!(spec.validate_within(DERIVED_DEPTH_M), Ok(()));
        Self(spec)
    }

    /// Sets the inputs that a bore's steer stage changes from one stage to the next; the
    /// rest of the spec stays as validated. `propulsion_n` comes from a validated schedule or
    /// from between validated propulsion limits, `initial_depth_m` is a finite depth ≥ 0 and
    /// `depth_gradient` holds direction cosines (debug builds check all three).
    pub(crate) fn set_steer(
        &mut self,
        propulsion_n: f64,
        initial_depth_m: f64,
        depth_gradient: [f64; 2],
    ) {
        self.0.propulsion_n = propulsion_n;
        self.0.initial_depth_m = initial_depth_m;
        self.0.depth_gradient = depth_gradient;
        debug_assert_eq!(self.0.validate_within(DERIVED_DEPTH_M), Ok(()));
    }

    /// Sets the seabed's layers of a bore's steer stage at a point under horizons
    /// ([`crate::site::horizon::LayerHorizons::layers_at`]: tops strictly increasing from 0,
    /// the soils validated with the bore's; debug builds check it).
    pub(crate) fn set_layers(&mut self, layers: Vec<crate::soil::Layer>) {
        self.0.seabed.layers = layers;
        debug_assert_eq!(self.0.validate_within(DERIVED_DEPTH_M), Ok(()));
    }

    /// Sets the output grid to `None` (events only), which is always valid, or back to the
    /// validated spec's own grid.
    pub(crate) fn set_output_grid(&mut self, grid: OutputGrid) {
        self.0.solver.output_interval_s = match grid {
            OutputGrid::None => None,
            OutputGrid::Restore(dt) => dt,
        };
        debug_assert_eq!(self.0.solver.validate("solver"), Ok(()));
    }

    /// The solver tolerances loosened to at least `rtol` and `atol`, which stay valid when
    /// these are valid tolerances themselves (the planner's search tolerance).
    pub(crate) fn loosen_tolerances(&mut self, rtol: f64, atol: f64) {
        self.0.solver.rtol = self.0.solver.rtol.max(rtol);
        self.0.solver.atol = self.0.solver.atol.max(atol);
        debug_assert_eq!(self.0.solver.validate("solver"), Ok(()));
    }
}

/// What [`ValidStageSpec::set_output_grid`] sets.
#[derive(Debug, Clone, Copy)]
pub(crate) enum OutputGrid {
    /// No output grid.
    None,
    /// A grid the spec was validated with.
    Restore(Option<f64>),
}

impl std::ops::Deref for ValidStageSpec {
    type Target = StageSpec;
    fn deref(&self) -> &StageSpec {
        &self.0
    }
}

impl TryFrom<StageSpec> for ValidStageSpec {
    type Error = ParamError;
    fn try_from(spec: StageSpec) -> Result<Self, ParamError> {
        Self::new(spec)
    }
}

impl From<ValidStageSpec> for StageSpec {
    fn from(v: ValidStageSpec) -> StageSpec {
        v.0
    }
}

impl PartialEq<StageSpec> for ValidStageSpec {
    fn eq(&self, other: &StageSpec) -> bool {
        self.0 == *other
    }
}

/// The mechanical state of the bit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Horizontal position ξ of G, m.
    pub xi_m: f64,
    /// Vertical position ζ of G, m, down positive.
    pub zeta_m: f64,
    /// Translation S along the plate, m.
    pub s_m: f64,
    /// Translation speed Ṡ, m/s.
    pub s_dot_m_s: f64,
    /// Deflection θ, rad (positive steepens the path).
    pub theta_rad: f64,
    /// Deflection rate q = θ̇, rad/s.
    pub q_rad_s: f64,
}

impl State {
    pub(crate) fn from_slice(y: &[f64]) -> Self {
        Self {
            xi_m: y[0],
            zeta_m: y[1],
            s_m: y[2],
            s_dot_m_s: y[3],
            theta_rad: y[4],
            q_rad_s: y[5],
        }
    }
    pub(crate) fn is_finite(&self) -> bool {
        [
            self.xi_m,
            self.zeta_m,
            self.s_m,
            self.s_dot_m_s,
            self.theta_rad,
            self.q_rad_s,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// Why a sample was emitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleKind {
    /// The initial state, after the first mode decision.
    Initial,
    /// A point of the output grid.
    Output,
    /// An accepted integrator step (not recorded in trajectories; used for maxima).
    Step,
    /// The state right after an event was handled.
    Event,
    /// The final state.
    Final,
}

/// The state and every derived output quantity at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time since the stage start, s.
    pub t_s: f64,
    /// Mechanical state.
    pub state: State,
    /// Depth H of G below the seabed, m (clamped ≥ 0).
    pub depth_m: f64,
    /// P1..P5 at this state (formula values, docs/model.md §7).
    pub forces: SoilForces,
    /// Drill-pipe torque M, N·m.
    pub pipe_torque_n_m: f64,
    /// Drive torque T_d = F L/2 + M, N·m.
    pub drive_torque_n_m: f64,
    /// Along-plate soil resistance R acting on the translation, N (sliding: ±R_cap; stuck:
    /// the reaction).
    pub resistance_n: f64,
    /// Resisting torque T_r acting on the rotation, N·m (sliding: ±T_cap; stuck: the reaction).
    pub resisting_torque_n_m: f64,
    /// Translational capacity R_cap = P2 + P3 + P4, N.
    pub translation_capacity_n: f64,
    /// Rotational capacity T_cap, N·m.
    pub rotation_capacity_n_m: f64,
    /// Plate-normal load N in the moment, N: P1 in the reference closure, the mobilised
    /// reaction with [`crate::params::PlateReaction::Mobilised`].
    pub plate_normal_n: f64,
    /// Horizontal speed ξ̇, m/s.
    pub v_xi_m_s: f64,
    /// Vertical speed ζ̇, m/s.
    pub v_zeta_m_s: f64,
    /// Stick/slip modes in force.
    pub modes: Modes,
    /// Index of the soil layer containing G.
    pub layer: usize,
    /// Why it was emitted.
    pub kind: SampleKind,
}

/// What happened at an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// The translation started sliding in the given mode.
    TranslationStart(DofMode),
    /// The translation's velocity reached zero and it stuck.
    TranslationStop,
    /// The rotation started sliding in the given mode.
    RotationStart(DofMode),
    /// The rotation's velocity reached zero and it stuck.
    RotationStop,
    /// G crossed from one layer into another.
    LayerCrossed {
        /// Layer left.
        from: usize,
        /// Layer entered.
        to: usize,
    },
    /// A scheduled geology change took effect (1-based change index).
    GeologyChange(usize),
}

impl EventKind {
    /// Stable label for outputs.
    pub fn label(&self) -> &'static str {
        match self {
            EventKind::TranslationStart(_) => "translation_start",
            EventKind::TranslationStop => "translation_stop",
            EventKind::RotationStart(_) => "rotation_start",
            EventKind::RotationStop => "rotation_stop",
            EventKind::LayerCrossed { .. } => "layer_crossed",
            EventKind::GeologyChange(_) => "geology_change",
        }
    }
}

/// An event as a value: when, what, and the state after it was handled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageEvent {
    /// Event time, s.
    pub t_s: f64,
    /// What happened.
    pub kind: EventKind,
    /// State at the event.
    pub state: State,
}

/// Why the stage ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// Both DOFs stuck and no scheduled change remains.
    Equilibrium,
    /// The time limit was reached first.
    TimeLimit,
    /// G reached the seabed from below (depth H = 0 with the bit moving up): the soil model
    /// holds only below the seabed, so the stage ends there, at the crossing.
    Surfaced,
    /// The deflection |θ| reached [`MAX_DEFLECTION_RAD`] (a right angle), beyond which the
    /// channel constraint and the passive stress at the bit's depth no longer describe the
    /// bit; the stage ends at the crossing.
    DeflectionLimit,
}

impl EndReason {
    /// `equilibrium`, `time_limit`, `surfaced` or `deflection_limit`.
    pub fn label(&self) -> &'static str {
        match self {
            EndReason::Equilibrium => "equilibrium",
            EndReason::TimeLimit => "time_limit",
            EndReason::Surfaced => "surfaced",
            EndReason::DeflectionLimit => "deflection_limit",
        }
    }
}

/// Solver statistics of one stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolverStats {
    /// Accepted integrator steps.
    pub steps: usize,
    /// Right-hand-side evaluations.
    pub rhs_evals: usize,
    /// Hybrid events handled (mode switches, layer crossings, geology changes).
    pub events: usize,
    /// Rejected step attempts.
    pub error_test_failures: usize,
}

/// Receives the samples and events of a stage as they happen.
pub trait StageObserver {
    /// Called for every sample, in time order.
    fn on_sample(&mut self, sample: &Sample);
    /// Called for every event, before its [`SampleKind::Event`] sample.
    fn on_event(&mut self, _event: &StageEvent) {}
}

/// An observer that ignores everything.
impl StageObserver for () {
    fn on_sample(&mut self, _sample: &Sample) {}
}

impl<A: StageObserver, B: StageObserver> StageObserver for (A, B) {
    fn on_sample(&mut self, sample: &Sample) {
        self.0.on_sample(sample);
        self.1.on_sample(sample);
    }
    fn on_event(&mut self, event: &StageEvent) {
        self.0.on_event(event);
        self.1.on_event(event);
    }
}

/// The end of a stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageOutcome {
    /// The final sample.
    pub final_sample: Sample,
    /// Why it ended.
    pub end_reason: EndReason,
    /// Solver statistics.
    pub stats: SolverStats,
    /// The maxima of docs/model.md §9, found on the dense output.
    pub peaks: Peaks,
}

/// Tracked quantities: |ξ̇|, |ζ̇|, |q|, P1..P5, |M|.
pub(crate) const NQ: usize = 9;

/// The maxima of one stage, of absolute values, found on the dense output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Peaks {
    /// max |ξ̇|, m/s.
    pub v_xi_m_s: f64,
    /// max |ζ̇|, m/s.
    pub v_zeta_m_s: f64,
    /// max |q|, rad/s.
    pub q_rad_s: f64,
    /// max P1..P5, N.
    pub p_n: [f64; 5],
    /// max |M|, N·m.
    pub pipe_torque_n_m: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Rust caller's spec is held to the ranges the core declares, not only a TOML file's:
    /// 1e9 N, or a tolerance outside [`RTOL`] / [`ATOL`], is refused with the key path and
    /// the value.
    #[test]
    fn a_rust_callers_spec_is_held_to_the_declared_ranges() {
        let refused = |edit: &dyn Fn(&mut StageSpec)| {
            let mut spec = StageSpec::paper_baseline();
            edit(&mut spec);
            spec.validate().unwrap_err()
        };
        let e = refused(&|s| s.propulsion_n = 1e9);
        assert_eq!(
            (e.name.to_string(), e.value),
            ("stage.propulsion_n".into(), 1e9)
        );
        assert_eq!(e.expected, "a value in [0, 1e6] N");
        let e = refused(&|s| s.initial_depth_m = 2000.0);
        assert_eq!(e.name, "stage.initial_depth_m");
        for rtol in [0.5, 1e-15, 0.0, f64::NAN] {
            let e = refused(&|s| s.solver.rtol = rtol);
            assert_eq!(e.name, "solver.rtol");
            assert_eq!(e.value.to_bits(), rtol.to_bits());
            assert_eq!(e.expected, "a value in [1e-14, 0.1]");
        }
        for atol in [1e-2, 1e-17, -1.0] {
            let e = refused(&|s| s.solver.atol = atol);
            assert_eq!((e.name.to_string(), e.value), ("solver.atol".into(), atol));
        }
        // The ends of the ranges are allowed.
        let mut spec = StageSpec::paper_baseline();
        (spec.propulsion_n, spec.solver.rtol, spec.solver.atol) = (1e6, 0.1, 1e-3);
        assert!(spec.validate().is_ok());
    }
}
