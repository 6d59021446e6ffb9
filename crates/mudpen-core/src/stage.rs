//! The steering-stage simulator: the hybrid stick/slip machine of MODEL.md §7 driven event by
//! event on diffsol's adaptive Tsitouras 5(4) integrator.
//!
//! State y = (ξ, ζ, S, Ṡ, θ, q). Each degree of freedom is [`DofMode::Stuck`] or sliding; the
//! mode pair, the soil epoch (geology changes) and the current layer live in a small `Copy`
//! record that the right-hand side and the root functions read through a `Cell`, so the
//! integration loop allocates nothing.
//!
//! Events are diffsol root functions, located to the solver's tolerance, and the state *at the
//! event* is used (`state_mut_back`):
//! - g0, g1: a sliding DOF's velocity; a stuck DOF's |reaction| − capacity;
//! - g2, g3: the depth against the current layer's top and the next layer's top;
//! - scheduled geology changes and the time limit are stop times (`set_stop_time`).
//!
//! The stick/slip machine itself is hand-written: no ODE crate models Coulomb-type passive
//! soil. The driver reports samples and events to a [`StageObserver`]; [`run_stage`] is the
//! convenience driver that records a trajectory and a [`crate::summary::Summary`].

use std::cell::Cell;

use diffsol::{NalgebraMat, NalgebraVec, OdeBuilder, OdeSolverMethod, OdeSolverStopReason, Vector};

use crate::dynamics::{balance, Balance, DofMode, Loads, Modes, ReducedInertia};
use crate::error::{ParamError, StageError};
use crate::forces::{
    drive_torque_n_m, mobilised_reaction_from_modulus, pipe_torque_scaled_n_m,
    rotation_capacity_n_m, winkler_area_modulus_n_m, DepthScales, PlateCoefficients,
    SoilCoefficients, SoilForces,
};
use crate::params::{BitConstants, GuidingPlate};
use crate::params::{PlateReaction, RotationModel};
use crate::soil::{layer_index, Layer, Seabed};
use crate::summary::{Summary, SummaryBuilder};

type M = NalgebraMat<f64>;
type V = NalgebraVec<f64>;

/// Number of state variables.
pub const NSTATES: usize = 6;
const NROOTS: usize = 4;

/// Largest step-size growth per accepted step: 10, Hairer's DOPRI5 and scipy's RK45 bound.
/// diffsol's default (2) spends steps re-growing h after the start and after every event: the
/// baseline at rtol 1e-6 takes 31 steps with it, 26 with this.
const MAX_STEP_GROWTH: f64 = 10.0;
/// Smallest step-size factor after a rejection: 0.2, as in DOPRI5 and RK45 (diffsol: 0.5).
/// (Unlike those two, diffsol lets the step after a rejection grow again at once.)
const MIN_STEP_SHRINK: f64 = 0.2;

/// Integration and output settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Relative tolerance. Default 1e-8: halving it moves the final deflection by < 1e-6
    /// relative on the baseline.
    pub rtol: f64,
    /// Absolute tolerance (m, m/s, rad, rad/s alike). Default 1e-10.
    pub atol: f64,
    /// Time limit of the stage, s. Default 10 s, several times the paper's stages (≈ 1.4 s).
    pub t_max_s: f64,
    /// Output interval of the recorded trajectory, s; `None` records only events. Default 1 ms.
    pub output_interval_s: Option<f64>,
    /// Initial step size, s. Default 1e-4 s, well below the translation's half-period (0.11 s).
    pub initial_step_s: f64,
    /// Maximum number of hybrid events before the stage is declared chattering. Default 10 000.
    pub max_events: usize,
    /// Maximum number of accepted steps of one stage. Default 100 000: a stiff constant set
    /// (e.g. steep soil scaling at depth) then runs slowly rather than failing.
    pub max_steps: usize,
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
        }
    }
}

impl SolverOptions {
    /// Checks the ranges.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        if !(self.rtol.is_finite() && self.rtol > 0.0 && self.rtol < 1.0) {
            return Err(ParamError::new(
                format!("{prefix}.rtol"),
                self.rtol,
                "a relative tolerance in (0, 1)",
            ));
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return Err(ParamError::new(
                format!("{prefix}.atol"),
                self.atol,
                "an absolute tolerance > 0",
            ));
        }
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
    /// Propulsion F along the bit axis, N (≥ 0).
    pub propulsion_n: f64,
    /// Initial depth of G below the seabed, H0, m (≥ 0). MODEL.md §8 pins 1.0 m for the paper.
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

    /// Validates every input; error names use scenario-key spelling.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.constants.validate("bit")?;
        self.plate.validate("plate")?;
        if !(self.propulsion_n.is_finite() && self.propulsion_n >= 0.0) {
            return Err(ParamError::new(
                "stage.propulsion_n",
                self.propulsion_n,
                "a finite propulsion >= 0 N",
            ));
        }
        if !(self.initial_depth_m.is_finite() && self.initial_depth_m >= 0.0) {
            return Err(ParamError::new(
                "stage.initial_depth_m",
                self.initial_depth_m,
                "a finite depth >= 0 m below the seabed",
            ));
        }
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
    fn from_slice(y: &[f64]) -> Self {
        Self {
            xi_m: y[0],
            zeta_m: y[1],
            s_m: y[2],
            s_dot_m_s: y[3],
            theta_rad: y[4],
            q_rad_s: y[5],
        }
    }
    fn from_vec(y: &V) -> Self {
        Self {
            xi_m: y.get_index(0),
            zeta_m: y.get_index(1),
            s_m: y.get_index(2),
            s_dot_m_s: y.get_index(3),
            theta_rad: y.get_index(4),
            q_rad_s: y.get_index(5),
        }
    }
    fn is_finite(&self) -> bool {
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
    /// P1..P5 at this state (formula values, MODEL.md §7).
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
}

impl EndReason {
    /// `equilibrium` or `time_limit`.
    pub fn label(&self) -> &'static str {
        match self {
            EndReason::Equilibrium => "equilibrium",
            EndReason::TimeLimit => "time_limit",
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
}

/// The hybrid part of the state: modes, soil epoch and current layer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Hybrid {
    modes: Modes,
    epoch: usize,
    layer: usize,
    /// With viscous rotation: |q| has exceeded the creep rate since the slide began, so the
    /// next downward crossing of q_ε is a creep stop.
    rotation_armed: bool,
}

/// Everything evaluated at one state.
#[derive(Debug, Clone, Copy)]
struct Eval {
    depth_m: f64,
    forces: SoilForces,
    pipe_torque: f64,
    plate_normal_n: f64,
    loads: Loads,
    bal: Balance,
    /// Deflection rate q, rad/s (the state's, or the quasi-static rate).
    q_rad_s: f64,
}

/// Precomputed, immutable model context shared by the RHS and root closures.
struct Model<'a> {
    spec: &'a StageSpec,
    inertia: ReducedInertia,
    alpha: f64,
    /// F cos α, N.
    drive_force: f64,
    /// F sin α, N: the zero-offset channel constraint force.
    normal_force: f64,
    /// Plate coefficients of the force laws.
    plate: PlateCoefficients,
    /// The quasi-static (inertia-free) rotation model is in force.
    quasi_static: bool,
    /// Soil coefficients per epoch and layer (one allocation per stage, none per step).
    soils: Vec<Vec<SoilCoefficients>>,
    /// The last evaluation by the root function or a sample, keyed by the hybrid state and the
    /// bits of the continuous state: after an accepted step the root function and the summary
    /// sample evaluate the same end point. (The RHS does not fill it: copying an [`Eval`] out of
    /// every RHS call costs more than the two evaluations per step it would save.)
    cache: EvalCache,
    /// The soil-scaling factors of the last passive stress seen: up to five `powf` per
    /// evaluation otherwise, and the stress is constant while the translation is stuck.
    scales: Cell<Option<DepthScales>>,
}

/// A one-entry memo of [`Model::eval`].
struct EvalCache {
    hybrid: Cell<Option<Hybrid>>,
    key: Cell<[u64; NSTATES]>,
    eval: Cell<Option<Eval>>,
}

impl EvalCache {
    fn new() -> Self {
        Self {
            hybrid: Cell::new(None),
            key: Cell::new([0; NSTATES]),
            eval: Cell::new(None),
        }
    }

    #[inline]
    fn bits(y: &[f64]) -> [u64; NSTATES] {
        std::array::from_fn(|i| y[i].to_bits())
    }

    #[inline]
    fn get(&self, hy: &Hybrid, y: &[f64]) -> Option<Eval> {
        if self.hybrid.get() == Some(*hy) && self.key.get() == Self::bits(y) {
            self.eval.get()
        } else {
            None
        }
    }

    #[inline]
    fn put(&self, hy: &Hybrid, y: &[f64], e: Eval) {
        self.hybrid.set(Some(*hy));
        self.key.set(Self::bits(y));
        self.eval.set(Some(e));
    }
}

impl<'a> Model<'a> {
    fn new(spec: &'a StageSpec) -> Self {
        let alpha = spec.plate.guiding_angle_rad;
        Self {
            spec,
            inertia: ReducedInertia::new(&spec.constants, alpha),
            alpha,
            drive_force: spec.propulsion_n * alpha.cos(),
            normal_force: spec.propulsion_n * alpha.sin(),
            plate: PlateCoefficients::new(&spec.constants, &spec.plate),
            quasi_static: spec.constants.rotation_model == RotationModel::QuasiStatic,
            soils: (0..=spec.seabed.changes.len())
                .map(|epoch| {
                    spec.seabed
                        .layers_at(epoch)
                        .iter()
                        .map(|l| SoilCoefficients::new(&l.soil))
                        .collect()
                })
                .collect(),
            cache: EvalCache::new(),
            scales: Cell::new(None),
        }
    }

    /// The soil-scaling factors at passive stress `sigma_pa`, memoised on its bits.
    #[inline]
    fn scales(&self, sigma_pa: f64) -> DepthScales {
        match self.scales.get() {
            Some(s) if s.sigma_pa.to_bits() == sigma_pa.to_bits() => s,
            _ => {
                let s = DepthScales::new(&self.spec.constants, sigma_pa);
                self.scales.set(Some(s));
                s
            }
        }
    }

    /// [`Self::eval`], memoised on the last state evaluated.
    #[inline]
    fn eval_cached(&self, hy: &Hybrid, y: &[f64]) -> Eval {
        if let Some(e) = self.cache.get(hy, y) {
            return e;
        }
        let e = self.eval(hy, y);
        self.cache.put(hy, y, e);
        e
    }

    #[inline]
    fn layers(&self, hy: &Hybrid) -> &'a [Layer] {
        self.spec.seabed.layers_at(hy.epoch)
    }

    #[inline]
    fn depth(&self, xi: f64, zeta: f64) -> f64 {
        let [gx, gz] = self.spec.depth_gradient;
        (self.spec.initial_depth_m + gx * xi + gz * zeta).max(0.0)
    }

    #[inline]
    fn eval(&self, hy: &Hybrid, y: &[f64]) -> Eval {
        let c = &self.spec.constants;
        let depth = self.depth(y[0], y[1]);
        let soil = &self.soils[hy.epoch][hy.layer];
        let scales = self.scales(soil.passive_stress_pa(depth));
        let forces = SoilForces::from_scales(soil, c, &self.plate, depth, &scales, y[2], y[4]);
        let pipe = pipe_torque_scaled_n_m(c, &self.spec.plate, scales.pipe, y[2], y[4]);
        let stuck = hy.modes.translation == DofMode::Stuck;
        let plate = &self.spec.plate;
        let capacity = |normal: f64| {
            rotation_capacity_n_m(&forces, c, plate, self.spec.propulsion_n, normal, stuck)
        };
        let mut loads = Loads {
            drive_force_n: self.drive_force,
            drive_torque_n_m: drive_torque_n_m(c, self.spec.propulsion_n, pipe),
            translation_capacity_n: forces.translation_capacity_n(),
            rotation_capacity_n_m: capacity(forces.p1_n),
            rotation_viscosity_n_m_s_rad: if c.rotation_viscosity_n_m_s_rad > 0.0 {
                c.rotation_viscosity_n_m_s_rad * scales.viscosity
            } else {
                0.0
            },
        };
        // The deflection rate: the state's q, or in the quasi-static rotation model the rate
        // at which the viscous resistance balances the drive (two fixed-point passes, since
        // the mobilised reaction depends on q through λ).
        let sliding_qs = self.quasi_static && hy.modes.rotation != DofMode::Stuck;
        let mut q = y[5];
        let winkler = winkler_area_modulus_n_m(c, plate, scales.winkler);
        let mut out = self.balance_at(hy, &forces, winkler, &mut loads, y, q, &capacity);
        if sliding_qs {
            let sigma = hy.modes.rotation.sign();
            for _ in 0..2 {
                q = (out.1.drive_torque_n_m - sigma * out.1.rotation_capacity_n_m)
                    / loads.rotation_viscosity_n_m_s_rad;
                out = self.balance_at(hy, &forces, winkler, &mut loads, y, q, &capacity);
            }
        }
        let (plate_normal, loads, bal) = out;
        Eval {
            depth_m: depth,
            forces,
            pipe_torque: pipe,
            plate_normal_n: plate_normal,
            loads,
            bal,
            q_rad_s: q,
        }
    }

    /// The plate-normal load, the loads and the balance at deflection rate `q`; `winkler` is
    /// the mobilised reaction's k_s r^nks A at this depth, N/m.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn balance_at(
        &self,
        hy: &Hybrid,
        forces: &SoilForces,
        winkler: f64,
        loads: &mut Loads,
        y: &[f64],
        q: f64,
        capacity: &impl Fn(f64) -> f64,
    ) -> (f64, Loads, Balance) {
        let c = &self.spec.constants;
        let sd = y[3];
        match c.plate_reaction {
            PlateReaction::Rankine => {
                loads.rotation_capacity_n_m = capacity(forces.p1_n);
                (
                    forces.p1_n,
                    *loads,
                    balance(&self.inertia, hy.modes, loads, sd, q),
                )
            }
            PlateReaction::Mobilised => {
                // λ from the plate-normal projection of Eq. (21):
                // λ = F sin α + m (q Ṡ − c1 q² + c2 q̇). The q̇ term needs the balance, so it
                // is added in one correction pass (exact when c2 = 0).
                let ReducedInertia { m, c1, c2, .. } = self.inertia;
                let lambda0 = self.normal_force + m * (q * sd - c1 * q * q);
                let mut normal = mobilised_reaction_from_modulus(forces, c, winkler, lambda0, y[4]);
                loads.rotation_capacity_n_m = capacity(normal);
                let mut bal = balance(&self.inertia, hy.modes, loads, sd, q);
                if c2 != 0.0 {
                    let lambda1 = lambda0 + m * c2 * bal.q_dot;
                    normal = mobilised_reaction_from_modulus(forces, c, winkler, lambda1, y[4]);
                    loads.rotation_capacity_n_m = capacity(normal);
                    bal = balance(&self.inertia, hy.modes, loads, sd, q);
                }
                (normal, *loads, bal)
            }
        }
    }

    /// The torque a stuck rotation must exceed to start: T_cap, plus c_q q_ε with viscous
    /// rotation (its quasi-static creep rate must exceed q_ε).
    #[inline]
    fn rotation_start_threshold(&self, e: &Eval) -> f64 {
        e.loads.rotation_capacity_n_m
            + e.loads.rotation_viscosity_n_m_s_rad * self.spec.constants.creep_rate_rad_s
    }

    #[inline]
    fn viscous_rotation(&self) -> bool {
        self.spec.constants.rotation_viscosity_n_m_s_rad > 0.0
    }

    #[inline]
    fn rhs(&self, hy: &Hybrid, y: &[f64], dy: &mut [f64]) {
        let e = self.eval(hy, y);
        let beta = self.alpha + y[4];
        let (sb, cb) = beta.sin_cos();
        dy[0] = y[3] * cb;
        dy[1] = y[3] * sb;
        dy[2] = y[3];
        dy[3] = e.bal.s_ddot;
        dy[4] = e.q_rad_s;
        dy[5] = if self.quasi_static { 0.0 } else { e.bal.q_dot };
    }

    #[inline]
    fn roots(&self, hy: &Hybrid, y: &[f64], g: &mut [f64]) {
        // Sliding DOFs cross zero on a state component: the force balance is needed only for
        // a stuck DOF (break-out) or the quasi-static rate.
        let stuck = hy.modes.translation == DofMode::Stuck || hy.modes.rotation == DofMode::Stuck;
        let e = (stuck || self.quasi_static).then(|| self.eval_cached(hy, y));
        g[0] = match (hy.modes.translation, &e) {
            (DofMode::Stuck, Some(e)) => {
                e.bal.translation_resistance_n.abs() - e.loads.translation_capacity_n
            }
            _ => y[3],
        };
        g[1] = match (hy.modes.rotation, &e) {
            (DofMode::Stuck, Some(e)) => {
                e.bal.rotation_resistance_n_m.abs() - self.rotation_start_threshold(e)
            }
            (mode, Some(e)) if self.quasi_static => {
                mode.sign() * e.q_rad_s - self.spec.constants.creep_rate_rad_s
            }
            (mode, _) if self.viscous_rotation() => {
                mode.sign() * y[5] - self.spec.constants.creep_rate_rad_s
            }
            _ => y[5],
        };
        let depth = match &e {
            Some(e) => e.depth_m,
            None => self.depth(y[0], y[1]),
        };
        let layers = self.layers(hy);
        g[2] = if hy.layer > 0 {
            depth - layers[hy.layer].top_depth_m
        } else {
            1.0
        };
        g[3] = match layers.get(hy.layer + 1) {
            Some(next) => next.top_depth_m - depth,
            None => 1.0,
        };
    }

    fn sample(&self, hy: &Hybrid, t: f64, y: &[f64], kind: SampleKind) -> Sample {
        let e = self.eval_cached(hy, y);
        let beta = self.alpha + y[4];
        Sample {
            t_s: t,
            state: State {
                q_rad_s: e.q_rad_s,
                ..State::from_slice(y)
            },
            depth_m: e.depth_m,
            forces: e.forces,
            pipe_torque_n_m: e.pipe_torque,
            drive_torque_n_m: e.loads.drive_torque_n_m,
            resistance_n: e.bal.translation_resistance_n,
            resisting_torque_n_m: e.bal.rotation_resistance_n_m,
            translation_capacity_n: e.loads.translation_capacity_n,
            rotation_capacity_n_m: e.loads.rotation_capacity_n_m,
            plate_normal_n: e.plate_normal_n,
            v_xi_m_s: y[3] * beta.cos(),
            v_zeta_m_s: y[3] * beta.sin(),
            modes: hy.modes,
            layer: hy.layer,
            kind,
        }
    }

    /// Decides the stuck DOFs in turn until neither changes (MODEL.md §7). Returns the starts.
    fn decide(&self, hy: &mut Hybrid, y: &[f64]) -> [Option<EventKind>; 2] {
        let mut started = [None, None];
        for _pass in 0..3 {
            let mut changed = false;
            if hy.modes.translation == DofMode::Stuck {
                let e = self.eval(hy, y);
                let req = e.bal.translation_resistance_n;
                if req.abs() > e.loads.translation_capacity_n {
                    let mode = DofMode::sliding_towards(req);
                    hy.modes.translation = mode;
                    started[0] = Some(EventKind::TranslationStart(mode));
                    changed = true;
                }
            }
            if hy.modes.rotation == DofMode::Stuck {
                let e = self.eval(hy, y);
                let req = e.bal.rotation_resistance_n_m;
                if req.abs() > self.rotation_start_threshold(&e) {
                    let mode = DofMode::sliding_towards(req);
                    hy.modes.rotation = mode;
                    // the quasi-static rate starts above q_ε: the creep stop is armed at once
                    hy.rotation_armed = self.quasi_static;
                    started[1] = Some(EventKind::RotationStart(mode));
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        started
    }
}

/// Simulates one steering stage, reporting samples and events to `observer`.
///
/// Validates `spec` first; nothing is integrated if it is rejected.
pub fn simulate_stage<O: StageObserver>(
    spec: &StageSpec,
    observer: &mut O,
) -> Result<StageOutcome, StageError> {
    spec.validate()?;
    let model = Model::new(spec);
    let opts = spec.solver;
    let changes = &spec.seabed.changes;

    let y0 = [0.0; NSTATES];
    let mut hy = Hybrid {
        modes: Modes::default(),
        epoch: 0,
        layer: layer_index(&spec.seabed.layers, model.depth(0.0, 0.0)),
        rotation_armed: false,
    };
    let mut stats = SolverStats::default();
    let starts = model.decide(&mut hy, &y0);
    for kind in starts.into_iter().flatten() {
        stats.events += 1;
        observer.on_event(&StageEvent {
            t_s: 0.0,
            kind,
            state: State::default(),
        });
    }
    let first = model.sample(&hy, 0.0, &y0, SampleKind::Initial);
    observer.on_sample(&first);
    if hy.modes.both_stuck() && changes.is_empty() {
        let final_sample = Sample {
            kind: SampleKind::Final,
            ..first
        };
        observer.on_sample(&final_sample);
        return Ok(StageOutcome {
            final_sample,
            end_reason: EndReason::Equilibrium,
            stats,
        });
    }

    let cell = Cell::new(hy);
    let rhs_count = Cell::new(0usize);
    let problem = OdeBuilder::<M>::new()
        .t0(0.0)
        .h0(opts.initial_step_s)
        .rtol(opts.rtol)
        .atol([opts.atol; NSTATES])
        .rhs(|y: &[f64], _p: &[f64], _t: f64, dy: &mut [f64]| {
            rhs_count.set(rhs_count.get() + 1);
            model.rhs(&cell.get(), y, dy);
        })
        .init(|_p: &[f64], _t: f64, y: &mut [f64]| y.fill(0.0), NSTATES)
        .root(
            |y: &[f64], _p: &[f64], _t: f64, g: &mut [f64]| model.roots(&cell.get(), y, g),
            NROOTS,
        )
        .build()
        .map_err(|e| solver_error(0.0, spec.initial_depth_m, e))?;
    let mut solver = problem
        .tsit45()
        .map_err(|e| solver_error(0.0, spec.initial_depth_m, e))?;
    solver.config_mut().maximum_number_timesteps = opts.max_steps;
    solver.config_mut().maximum_timestep_growth = MAX_STEP_GROWTH;
    solver.config_mut().minimum_timestep_shrink = MIN_STEP_SHRINK;

    let mut buf = solver.state().y.clone();
    let mut slice = [0.0; NSTATES];
    let mut next_output_k: u64 = 1;
    let next_stop = |epoch: usize| -> f64 {
        changes
            .get(epoch)
            .map(|c| c.time_s.min(opts.t_max_s))
            .unwrap_or(opts.t_max_s)
    };
    let mut stop_t = next_stop(0);
    solver
        .set_stop_time(stop_t)
        .map_err(|e| solver_error(0.0, spec.initial_depth_m, e))?;

    // Emits output-grid samples in (t_from, t_to].
    let emit_outputs = |solver: &diffsol::ExplicitRk<'_, _, _>,
                        hy: &Hybrid,
                        k: &mut u64,
                        t_to: f64,
                        buf: &mut V,
                        slice: &mut [f64; NSTATES],
                        observer: &mut O|
     -> Result<(), StageError> {
        let Some(dt) = opts.output_interval_s else {
            return Ok(());
        };
        loop {
            let t = *k as f64 * dt;
            if t > t_to * (1.0 + 1e-14) {
                break;
            }
            solver
                .interpolate_inplace(t.min(t_to), buf)
                .map_err(|e| solver_error(t, f64::NAN, e))?;
            for (i, s) in slice.iter_mut().enumerate() {
                *s = buf.get_index(i);
            }
            observer.on_sample(&model.sample(hy, t, slice, SampleKind::Output));
            *k += 1;
        }
        Ok(())
    };

    let end_reason = loop {
        let reason = solver.step().map_err(|e| {
            let st = State::from_vec(solver.state().y);
            solver_error(solver.state().t, model.depth(st.xi_m, st.zeta_m), e)
        })?;
        let hy_now = cell.get();
        // output-grid samples up to the step's end, or up to the event (before stepping back)
        let t_to = match reason {
            OdeSolverStopReason::RootFound(t_root, _) => t_root,
            _ => solver.state().t,
        };
        emit_outputs(
            &solver,
            &hy_now,
            &mut next_output_k,
            t_to,
            &mut buf,
            &mut slice,
            observer,
        )?;
        match reason {
            OdeSolverStopReason::InternalTimestep => {
                let t = solver.state().t;
                let st = State::from_vec(solver.state().y);
                if !st.is_finite() {
                    return Err(StageError::NonFinite {
                        time_s: t,
                        depth_m: model.depth(st.xi_m, st.zeta_m),
                    });
                }
                copy_state(solver.state().y, &mut slice);
                observer.on_sample(&model.sample(&hy_now, t, &slice, SampleKind::Step));
            }
            OdeSolverStopReason::TstopReached => {
                let t = solver.state().t;
                copy_state(solver.state().y, &mut slice);
                if t >= opts.t_max_s {
                    break EndReason::TimeLimit;
                }
                // A scheduled geology change.
                let mut hy = hy_now;
                hy.epoch += 1;
                hy.layer = layer_index(model.layers(&hy), model.depth(slice[0], slice[1]));
                stats.events += 1;
                observer.on_event(&StageEvent {
                    t_s: t,
                    kind: EventKind::GeologyChange(hy.epoch),
                    state: State::from_slice(&slice),
                });
                let remaining = changes.len() - hy.epoch;
                let done =
                    handle_modes(&model, &mut hy, &slice, t, remaining, &mut stats, observer);
                cell.set(hy);
                refresh_derivative(&mut solver, &model, &hy, &slice);
                observer.on_sample(&model.sample(&hy, t, &slice, SampleKind::Event));
                if done {
                    break EndReason::Equilibrium;
                }
                stop_t = next_stop(hy.epoch);
                solver
                    .set_stop_time(stop_t)
                    .map_err(|e| solver_error(t, model.depth(slice[0], slice[1]), e))?;
            }
            OdeSolverStopReason::RootFound(t_root, idx) => {
                solver
                    .state_mut_back(t_root)
                    .map_err(|e| solver_error(t_root, f64::NAN, e))?;
                copy_state(solver.state().y, &mut slice);
                let mut hy = hy_now;
                let st = State::from_slice(&slice);
                match idx {
                    0 if hy.modes.translation != DofMode::Stuck => {
                        slice[3] = 0.0;
                        hy.modes.translation = DofMode::Stuck;
                        stats.events += 1;
                        observer.on_event(&StageEvent {
                            t_s: t_root,
                            kind: EventKind::TranslationStop,
                            state: st,
                        });
                    }
                    1 if hy.modes.rotation != DofMode::Stuck
                        && model.viscous_rotation()
                        && !hy.rotation_armed =>
                    {
                        // |q| rose through q_ε: arm the creep stop; no mode change.
                        hy.rotation_armed = true;
                    }
                    1 if hy.modes.rotation != DofMode::Stuck => {
                        slice[5] = 0.0;
                        hy.modes.rotation = DofMode::Stuck;
                        stats.events += 1;
                        observer.on_event(&StageEvent {
                            t_s: t_root,
                            kind: EventKind::RotationStop,
                            state: st,
                        });
                    }
                    2 | 3 => {
                        let from = hy.layer;
                        let to = if idx == 2 {
                            from.saturating_sub(1)
                        } else {
                            from + 1
                        };
                        hy.layer = to;
                        stats.events += 1;
                        observer.on_event(&StageEvent {
                            t_s: t_root,
                            kind: EventKind::LayerCrossed { from, to },
                            state: st,
                        });
                    }
                    _ => {}
                }
                let pending = changes.len() > hy.epoch;
                let done = handle_modes(
                    &model,
                    &mut hy,
                    &slice,
                    t_root,
                    usize::from(pending),
                    &mut stats,
                    observer,
                );
                cell.set(hy);
                set_state(&mut solver, &slice);
                refresh_derivative(&mut solver, &model, &hy, &slice);
                observer.on_sample(&model.sample(&hy, t_root, &slice, SampleKind::Event));
                if done {
                    break EndReason::Equilibrium;
                }
                if stats.events > opts.max_events {
                    return Err(StageError::Chattering {
                        time_s: t_root,
                        limit: opts.max_events,
                    });
                }
            }
        }
    };

    let hy = cell.get();
    let t_end = solver.state().t;
    copy_state(solver.state().y, &mut slice);
    let final_sample = model.sample(&hy, t_end, &slice, SampleKind::Final);
    observer.on_sample(&final_sample);
    let st = solver.get_statistics();
    stats.steps = st.number_of_steps;
    stats.error_test_failures = st.number_of_error_test_failures;
    stats.rhs_evals = rhs_count.get();
    Ok(StageOutcome {
        final_sample,
        end_reason,
        stats,
    })
}

/// Re-decides stuck DOFs, reports starts, and says whether the stage is in final equilibrium.
fn handle_modes<O: StageObserver>(
    model: &Model<'_>,
    hy: &mut Hybrid,
    y: &[f64; NSTATES],
    t: f64,
    pending_changes: usize,
    stats: &mut SolverStats,
    observer: &mut O,
) -> bool {
    for kind in model.decide(hy, y).into_iter().flatten() {
        stats.events += 1;
        observer.on_event(&StageEvent {
            t_s: t,
            kind,
            state: State::from_slice(y),
        });
    }
    hy.modes.both_stuck() && pending_changes == 0
}

fn copy_state(y: &V, out: &mut [f64; NSTATES]) {
    for (i, s) in out.iter_mut().enumerate() {
        *s = y.get_index(i);
    }
}

fn set_state<'a, Eqn, S: OdeSolverMethod<'a, Eqn>>(solver: &mut S, y: &[f64; NSTATES])
where
    Eqn: diffsol::OdeEquations<V = V, T = f64> + 'a,
{
    let st = solver.state_mut();
    for (i, v) in y.iter().enumerate() {
        st.y.set_index(i, *v);
    }
}

fn refresh_derivative<'a, Eqn, S: OdeSolverMethod<'a, Eqn>>(
    solver: &mut S,
    model: &Model<'_>,
    hy: &Hybrid,
    y: &[f64; NSTATES],
) where
    Eqn: diffsol::OdeEquations<V = V, T = f64> + 'a,
{
    let mut dy = [0.0; NSTATES];
    model.rhs(hy, y, &mut dy);
    let st = solver.state_mut();
    for (i, v) in dy.iter().enumerate() {
        st.dy.set_index(i, *v);
    }
}

fn solver_error(time_s: f64, depth_m: f64, e: impl std::fmt::Display) -> StageError {
    StageError::Solver {
        time_s,
        depth_m,
        message: e.to_string(),
    }
}

/// A recorded stage: trajectory rows, events and the MODEL.md §9 summary.
#[derive(Debug, Clone)]
pub struct StageRun {
    /// Initial, output-grid, event and final samples in time order.
    pub trajectory: Vec<Sample>,
    /// Every event, in order.
    pub events: Vec<StageEvent>,
    /// The summary.
    pub summary: Summary,
    /// The outcome.
    pub outcome: StageOutcome,
}

/// Records trajectory rows and events.
#[derive(Debug, Default, Clone)]
pub struct Recorder {
    /// Samples kept (all kinds except [`SampleKind::Step`]).
    pub samples: Vec<Sample>,
    /// Events.
    pub events: Vec<StageEvent>,
}

impl StageObserver for Recorder {
    fn on_sample(&mut self, s: &Sample) {
        if s.kind == SampleKind::Step {
            return;
        }
        if let Some(last) = self.samples.last_mut() {
            if last.t_s == s.t_s && last.state == s.state {
                *last = *s;
                return;
            }
        }
        self.samples.push(*s);
    }
    fn on_event(&mut self, e: &StageEvent) {
        self.events.push(*e);
    }
}

/// Runs a stage, recording its trajectory, events and summary.
///
/// ```
/// use mudpen_core::stage::{run_stage, StageSpec};
/// let run = run_stage(&StageSpec::paper_baseline()).unwrap();
/// assert_eq!(run.summary.end_reason, "equilibrium");
/// assert!(run.summary.theta_final_deg > 5.0);
/// ```
pub fn run_stage(spec: &StageSpec) -> Result<StageRun, StageError> {
    let mut obs = (Recorder::default(), SummaryBuilder::default());
    let outcome = simulate_stage(spec, &mut obs)?;
    let (rec, sb) = obs;
    let summary = sb.finish(&outcome);
    Ok(StageRun {
        trajectory: rec.samples,
        events: rec.events,
        summary,
        outcome,
    })
}

/// Runs a stage without recording a trajectory: only the summary.
///
/// An output grid in `spec.solver` is still interpolated, because its samples feed the
/// summary's maxima (so that they equal [`run_stage`]'s). The fast path that ensembles, the
/// planner and the calibration's optimiser use sets `solver.output_interval_s = None`. The
/// stage's end does not depend on the grid.
pub fn stage_summary(spec: &StageSpec) -> Result<Summary, StageError> {
    let mut sb = SummaryBuilder::default();
    let outcome = simulate_stage(spec, &mut sb)?;
    Ok(sb.finish(&outcome))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::soil::Soil;

    /// The root functions as first written: every component from [`Model::eval`] on a fresh
    /// model (empty memos).
    fn roots_reference(model: &Model<'_>, hy: &Hybrid, y: &[f64]) -> [f64; NROOTS] {
        let model = &Model::new(model.spec);
        let e = model.eval(hy, y);
        let g0 = match hy.modes.translation {
            DofMode::Stuck => e.bal.translation_resistance_n.abs() - e.loads.translation_capacity_n,
            _ => y[3],
        };
        let g1 = match hy.modes.rotation {
            DofMode::Stuck => {
                e.bal.rotation_resistance_n_m.abs() - model.rotation_start_threshold(&e)
            }
            mode if model.quasi_static => {
                mode.sign() * e.q_rad_s - model.spec.constants.creep_rate_rad_s
            }
            mode if model.viscous_rotation() => {
                mode.sign() * y[5] - model.spec.constants.creep_rate_rad_s
            }
            _ => y[5],
        };
        let layers = model.layers(hy);
        let g2 = if hy.layer > 0 {
            e.depth_m - layers[hy.layer].top_depth_m
        } else {
            1.0
        };
        let g3 = layers
            .get(hy.layer + 1)
            .map_or(1.0, |next| next.top_depth_m - e.depth_m);
        [g0, g1, g2, g3]
    }

    fn specs() -> Vec<StageSpec> {
        let base = StageSpec::paper_baseline();
        let mut layered = base.clone();
        layered.seabed = Seabed {
            layers: vec![
                Layer {
                    top_depth_m: 0.0,
                    soil: Soil::preset("soft").unwrap(),
                },
                Layer {
                    top_depth_m: 1.04,
                    soil: Soil::preset("paper-a").unwrap(),
                },
            ],
            changes: Vec::new(),
        };
        let mut viscous = base.clone();
        viscous.constants.rotation_viscosity_n_m_s_rad = 50.0;
        viscous.constants.creep_rate_rad_s = 1e-3;
        let mut quasi = viscous.clone();
        quasi.constants.rotation_model = RotationModel::QuasiStatic;
        quasi.constants.cg_x_m = 0.0;
        quasi.constants.cg_z_m = 0.0;
        // the shipped calibration's closure: mobilised reaction, general exponents, and a
        // geology change (a second epoch)
        let mut mobilised = quasi.clone();
        let c = &mut mobilised.constants;
        c.plate_reaction = PlateReaction::Mobilised;
        c.winkler_modulus_pa_m = 1.3e6;
        (c.n4, c.n5, c.n_m, c.n_q, c.n_ks) = (0.67, 0.68, 1.01, 0.3, 0.98);
        mobilised.seabed = layered
            .seabed
            .clone()
            .with_change(0.2, Soil::preset("soft").unwrap());
        vec![base, layered, viscous, quasi, mobilised]
    }

    /// The memoised, lazily evaluated root functions agree bit for bit with fresh evaluations,
    /// in every mode pair and layer, whatever was evaluated (and cached) before.
    #[test]
    fn memoised_roots_match_fresh_evaluations() {
        let modes = [DofMode::Stuck, DofMode::Forward, DofMode::Backward];
        let next = |m: DofMode| match m {
            DofMode::Stuck => DofMode::Forward,
            DofMode::Forward => DofMode::Backward,
            DofMode::Backward => DofMode::Stuck,
        };
        let states = [
            [0.0; NSTATES],
            [0.05, 0.03, 0.06, 0.4, 0.05, 0.2],
            [0.14, 0.08, 0.16, 0.0, 0.19, -0.1],
        ];
        let mut checked = 0;
        for spec in specs() {
            spec.validate().unwrap();
            let model = Model::new(&spec);
            for epoch in 0..=spec.seabed.changes.len() {
                for layer in 0..spec.seabed.layers_at(epoch).len() {
                    for &translation in &modes {
                        for &rotation in &modes {
                            let hy = Hybrid {
                                modes: Modes {
                                    translation,
                                    rotation,
                                },
                                epoch,
                                layer,
                                rotation_armed: false,
                            };
                            for y in &states {
                                // poison the cache at the same state with another mode pair,
                                // and the depth-scale memo with another depth
                                let other = Hybrid {
                                    modes: Modes {
                                        translation: next(translation),
                                        rotation,
                                    },
                                    ..hy
                                };
                                let _ = model.eval_cached(&other, y);
                                let _ = model.eval(&hy, &[1.0, 2.0, 0.1, 0.0, 0.0, 0.0]);
                                let mut g = [0.0; NROOTS];
                                model.roots(&hy, y, &mut g);
                                let want = roots_reference(&model, &hy, y);
                                assert_eq!(
                                    g.map(f64::to_bits),
                                    want.map(f64::to_bits),
                                    "{hy:?} at {y:?}: {g:?} vs {want:?}"
                                );
                                let s = model.sample(&hy, 0.0, y, SampleKind::Step);
                                let e = Model::new(&spec).eval(&hy, y);
                                assert_eq!(s.forces, e.forces);
                                assert_eq!(
                                    s.resistance_n.to_bits(),
                                    e.bal.translation_resistance_n.to_bits()
                                );
                                assert_eq!(s.plate_normal_n.to_bits(), e.plate_normal_n.to_bits());
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(checked, 3 * 9 * (1 + 2 + 1 + 1 + (2 + 1)));
    }
}
