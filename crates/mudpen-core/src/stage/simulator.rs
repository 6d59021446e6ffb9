//! The mode machine and the steppable simulator.
//!
//! `Machine` is the hybrid stick/slip machine of docs/model.md §7 over any `Stepper`: it
//! takes the first mode decision, steps the integrator, emits the output grid from the dense
//! output, and handles each root (a stop, a creep arming, a layer crossing) and each scheduled
//! geology change by re-deciding the stuck DOFs. It hands out one [`StageStep`] at a time, as
//! diffsol's own stepping API hands out its stop reasons; [`simulate_stage`](super::simulate_stage) and
//! [`StageSimulator`] are thin loops over it.

use crate::dynamics::{DofMode, Modes};
use crate::error::StageError;
use crate::soil::layer_index;

use super::model::{Hybrid, Model};
use super::peaks::{quantities, PeakFinder};
use super::spec::{
    EndReason, EventKind, Sample, SampleKind, SolverStats, StageEvent, StageObserver, StageOutcome,
    StageSpec, State, ValidStageSpec, NSTATES,
};
use super::stepper::{Stepper, StepperError, StopReason, System};
use super::tsit5::Tsit5;

/// What one call of [`StageSimulator::step`] produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StageStep {
    /// A sample: the initial state, a point of the output grid, an accepted step's end, the
    /// state after an event, or the final state (see [`Sample::kind`]).
    Sample(Sample),
    /// An event; the [`SampleKind::Event`] sample of the state after it follows.
    Event(StageEvent),
    /// The stage is over. Further calls return the same outcome.
    Done(StageOutcome),
}

/// A small fixed-capacity queue of the items one solver step produces (no allocation).
#[derive(Debug, Clone, Copy)]
struct Queue {
    items: [Option<StageStep>; 6],
    head: usize,
    len: usize,
}

impl Queue {
    fn new() -> Self {
        Self {
            items: [None; 6],
            head: 0,
            len: 0,
        }
    }
    fn push(&mut self, item: StageStep) {
        debug_assert!(self.len < self.items.len());
        let i = (self.head + self.len) % self.items.len();
        self.items[i] = Some(item);
        self.len += 1;
    }
    fn pop(&mut self) -> Option<StageStep> {
        if self.len == 0 {
            return None;
        }
        let item = self.items[self.head].take();
        self.head = (self.head + 1) % self.items.len();
        self.len -= 1;
        item
    }
}

/// Where the machine is. (`Done` is the large variant; a machine has one phase, so boxing
/// it would only add an allocation.)
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(clippy::large_enum_variant)]
enum Phase {
    /// Nothing decided yet.
    Start,
    /// The integrator needs setting up before the first step.
    Init,
    /// Stepping.
    Running,
    /// The stage ended for this reason; the final sample is still to come.
    Ending(EndReason),
    /// The outcome is known.
    Done(StageOutcome),
}

/// The hybrid machine over a [`Stepper`]. It owns no integrator and no model, so that an
/// integrator which borrows the model (diffsol's) can be driven from a function scope.
pub(crate) struct Machine {
    phase: Phase,
    queue: Queue,
    /// The solver step just taken, not yet handled (its grid samples come first).
    pending: Option<StopReason>,
    /// The stop armed in the integrator is reached at the current state without a step
    /// having stopped there (an event located within round-off of it, or a previous stop
    /// within round-off of it): it is handled next, and the integrator is never asked to stop
    /// where it already is.
    stop_due: bool,
    /// Output-grid samples are due up to this time.
    grid_to: Option<f64>,
    next_output_k: u64,
    stats: SolverStats,
    opts: super::spec::SolverOptions,
    n_changes: usize,
    /// Scheduled geology change times (first `n_changes`), copied so the machine borrows nothing.
    change_times: ChangeTimes,
    /// The maxima on the dense output.
    peaks: PeakFinder,
    /// Where the step being taken began.
    seg_t0: f64,
    seg_y0: [f64; NSTATES],
}

/// Geology change times without a borrow: inline for the usual few, else a boxed copy made at
/// set-up.
#[derive(Debug, Clone)]
enum ChangeTimes {
    Inline([f64; 4]),
    Boxed(Box<[f64]>),
}

impl ChangeTimes {
    fn get(&self, i: usize) -> f64 {
        match self {
            ChangeTimes::Inline(a) => a[i],
            ChangeTimes::Boxed(b) => b[i],
        }
    }
}

impl Machine {
    /// A machine and its system for a validated spec.
    pub(crate) fn new(spec: &StageSpec) -> (Self, System<'_>) {
        (Self::blank(spec), Self::system(spec))
    }

    /// The system of a validated spec: its model, in the hybrid state at the start.
    pub(crate) fn system(spec: &StageSpec) -> System<'_> {
        let model = Model::new(spec);
        let hy = Hybrid {
            modes: Modes::default(),
            epoch: 0,
            layer: layer_index(&spec.seabed.layers, model.depth(0.0, 0.0)),
            rotation_armed: false,
        };
        System::new(model, hy)
    }

    /// The machine of a validated spec before its first step. (Built apart from the system:
    /// the machine is 3.6 kB, and the pair `(Self, System)` was copied out of its tuple once
    /// per stage.)
    pub(crate) fn blank(spec: &StageSpec) -> Self {
        let changes = &spec.seabed.changes;
        let change_times = if changes.len() <= 4 {
            let mut a = [0.0; 4];
            for (x, c) in a.iter_mut().zip(changes) {
                *x = c.time_s;
            }
            ChangeTimes::Inline(a)
        } else {
            ChangeTimes::Boxed(changes.iter().map(|c| c.time_s).collect())
        };
        Self {
            phase: Phase::Start,
            queue: Queue::new(),
            pending: None,
            stop_due: false,
            grid_to: None,
            next_output_k: 1,
            stats: SolverStats::default(),
            opts: spec.solver,
            n_changes: changes.len(),
            change_times,
            peaks: PeakFinder::default(),
            seg_t0: 0.0,
            seg_y0: [0.0; NSTATES],
        }
    }

    /// The next stop time after epoch `epoch` began: the next geology change or the limit.
    fn next_stop(&self, epoch: usize) -> f64 {
        if epoch < self.n_changes {
            self.change_times.get(epoch).min(self.opts.t_max_s)
        } else {
            self.opts.t_max_s
        }
    }

    fn event(&mut self, t_s: f64, kind: EventKind, y: &[f64; NSTATES]) {
        self.stats.events += 1;
        self.queue.push(StageStep::Event(StageEvent {
            t_s,
            kind,
            state: State::from_slice(y),
        }));
    }

    /// Re-decides stuck DOFs and queues the starts; says whether the stage is in final
    /// equilibrium.
    fn handle_modes(
        &mut self,
        model: &Model<'_>,
        hy: &mut Hybrid,
        y: &[f64; NSTATES],
        t: f64,
        pending_changes: usize,
        crossed: [bool; 2],
    ) -> bool {
        for kind in model.decide(hy, y, crossed).into_iter().flatten() {
            self.event(t, kind, y);
        }
        hy.modes.both_stuck() && pending_changes == 0
    }

    /// The next item of the stage.
    pub(crate) fn step<S: Stepper>(
        &mut self,
        sys: &System<'_>,
        stepper: &mut S,
    ) -> Result<StageStep, StageError> {
        let model = &sys.model;
        loop {
            if let Some(item) = self.queue.pop() {
                return Ok(item);
            }
            match self.phase {
                Phase::Done(outcome) => return Ok(StageStep::Done(outcome)),
                Phase::Start => self.start(sys),
                Phase::Init => self.init(sys, stepper)?,
                Phase::Ending(end_reason) => self.end(sys, stepper, end_reason),
                Phase::Running => {
                    if let Some(t_to) = self.grid_to {
                        if let Some(s) = self.next_grid_sample(sys, stepper, t_to)? {
                            return Ok(StageStep::Sample(s));
                        }
                        self.grid_to = None;
                    }
                    if let Some(reason) = self.pending.take() {
                        self.handle(sys, stepper, reason)?;
                        continue;
                    }
                    if self.stop_due {
                        self.stop_due = false;
                        self.stop_reached(sys, stepper)?;
                        continue;
                    }
                    self.seg_t0 = stepper.t();
                    self.seg_y0 = stepper.y();
                    let reason = stepper
                        .step(sys)
                        .map_err(|e| step_error(model, stepper.t(), &stepper.y(), e))?;
                    // output-grid samples up to the step's end, or up to the event (before
                    // stepping back)
                    if self.opts.output_interval_s.is_some() {
                        self.grid_to = Some(match reason {
                            StopReason::Root(t_root, _) => t_root,
                            _ => stepper.t(),
                        });
                    } else if reason == StopReason::Step {
                        // the usual step, without a grid: its one sample is the next item
                        // (the queue is empty), handed out without a round trip through it
                        if let Some(s) = self.step_sample(sys, stepper)? {
                            return Ok(StageStep::Sample(s));
                        }
                        continue;
                    }
                    self.pending = Some(reason);
                }
            }
        }
    }

    /// The start: the initial mode decision at t = 0 and its events, the initial sample, and
    /// the end at once if both DOFs stay stuck with no geology change to come.
    fn start(&mut self, sys: &System<'_>) {
        let model = &sys.model;
        let y0 = [0.0; NSTATES];
        let mut hy = sys.hybrid.get();
        for kind in model.decide(&mut hy, &y0, [false; 2]).into_iter().flatten() {
            self.event(0.0, kind, &y0);
        }
        sys.hybrid.set(hy);
        let first = model.sample(&hy, 0.0, &y0, SampleKind::Initial);
        self.peaks.restart(0.0, quantities(&first));
        self.queue.push(StageStep::Sample(first));
        if hy.modes.both_stuck() && self.n_changes == 0 {
            let final_sample = Sample {
                kind: SampleKind::Final,
                ..first
            };
            self.queue.push(StageStep::Sample(final_sample));
            self.phase = Phase::Done(StageOutcome {
                final_sample,
                end_reason: EndReason::Equilibrium,
                stats: self.stats,
                peaks: self.peaks.peaks(),
            });
        } else {
            self.phase = Phase::Init;
        }
    }

    /// Starts the integrator and arms the first stop (or marks it due at once).
    fn init<S: Stepper>(&mut self, sys: &System<'_>, stepper: &mut S) -> Result<(), StageError> {
        let depth0 = sys.model.spec.initial_depth_m;
        let at_start = |e: StepperError| solver_error(0.0, depth0, e);
        stepper.init(sys).map_err(at_start)?;
        self.stop_due = stepper.at_stop_time(self.next_stop(0));
        if !self.stop_due {
            stepper.set_stop_time(self.next_stop(0)).map_err(at_start)?;
        }
        self.phase = Phase::Running;
        Ok(())
    }

    /// The end for `end_reason`: the final sample and the solver statistics.
    fn end<S: Stepper>(&mut self, sys: &System<'_>, stepper: &mut S, end_reason: EndReason) {
        let hy = sys.hybrid.get();
        let final_sample = sys
            .model
            .sample(&hy, stepper.t(), &stepper.y(), SampleKind::Final);
        self.peaks.observe(&quantities(&final_sample));
        self.queue.push(StageStep::Sample(final_sample));
        self.stats.steps = stepper.steps();
        self.stats.error_test_failures = stepper.rejections();
        self.stats.rhs_evals = sys.rhs_evals.get();
        self.phase = Phase::Done(StageOutcome {
            final_sample,
            end_reason,
            stats: self.stats,
            peaks: self.peaks.peaks(),
        });
    }

    /// The next output-grid sample in (last, t_to], if any.
    fn next_grid_sample<S: Stepper>(
        &mut self,
        sys: &System<'_>,
        stepper: &mut S,
        t_to: f64,
    ) -> Result<Option<Sample>, StageError> {
        let Some(dt) = self.opts.output_interval_s else {
            return Ok(None);
        };
        let t = self.next_output_k as f64 * dt;
        if t > t_to * (1.0 + 1e-14) {
            return Ok(None);
        }
        let y = stepper
            .interpolate(t.min(t_to))
            .map_err(|e| solver_error(t, f64::NAN, e))?;
        self.next_output_k += 1;
        let s = sys
            .model
            .sample(&sys.hybrid.get(), t, &y, SampleKind::Output);
        self.peaks.observe(&quantities(&s));
        Ok(Some(s))
    }

    /// The sample at the end of an ordinary step, after the maxima have seen the step; `None`
    /// if the stage ends there instead (above the seabed without a located crossing).
    fn step_sample<S: Stepper>(
        &mut self,
        sys: &System<'_>,
        stepper: &mut S,
    ) -> Result<Option<Sample>, StageError> {
        let model = &sys.model;
        let hy_now = sys.hybrid.get();
        let t = stepper.t();
        let y = stepper.y();
        let st = State::from_slice(&y);
        if !st.is_finite() {
            return Err(StageError::NonFinite {
                time_s: t,
                depth_m: model.depth(st.xi_m, st.zeta_m),
            });
        }
        if model.raw_depth(y[0], y[1]) < 0.0 {
            // above the seabed without a located crossing (a stage that starts on the
            // seabed, H0 = 0, and moves up at once)
            self.phase = Phase::Ending(EndReason::Surfaced);
            return Ok(None);
        }
        let s = model.sample(&hy_now, t, &y, SampleKind::Step);
        stepper
            .segment_into(self.seg_t0, &self.seg_y0, hy_now, self.peaks.slot())
            .map_err(|e| solver_error(t, model.depth(y[0], y[1]), e))?;
        self.peaks.step_end(model, t, quantities(&s));
        Ok(Some(s))
    }

    /// Handles the stop reason of the step just taken: queues its samples and events.
    fn handle<S: Stepper>(
        &mut self,
        sys: &System<'_>,
        stepper: &mut S,
        reason: StopReason,
    ) -> Result<(), StageError> {
        let model = &sys.model;
        let hy_now = sys.hybrid.get();
        match reason {
            StopReason::Step => {
                if let Some(s) = self.step_sample(sys, stepper)? {
                    self.queue.push(StageStep::Sample(s));
                }
            }
            StopReason::StopTime => {
                let t = stepper.t();
                let y = stepper.y();
                stepper
                    .segment_into(self.seg_t0, &self.seg_y0, hy_now, self.peaks.slot())
                    .map_err(|e| solver_error(t, model.depth(y[0], y[1]), e))?;
                let pre = model.quantities(&hy_now, &y);
                self.peaks.step_end(model, t, pre);
                self.peaks.chain_end(model, t);
                self.stop_reached(sys, stepper)?;
            }
            StopReason::Root(t_root, idx) => {
                stepper
                    .segment_into(self.seg_t0, &self.seg_y0, hy_now, self.peaks.slot())
                    .map_err(|e| solver_error(t_root, f64::NAN, e))?;
                stepper
                    .state_mut_back(t_root)
                    .map_err(|e| solver_error(t_root, f64::NAN, e))?;
                let mut y = stepper.y();
                // the partial step up to the event, valued before the event changes the modes
                let pre = model.quantities(&hy_now, &y);
                self.peaks.step_end(model, t_root, pre);
                self.peaks.chain_end(model, t_root);
                let mut hy = hy_now;
                // a stuck DOF's start function located crossing (see `Model::decide`)
                let crossed = [
                    idx == 0 && hy.modes.translation == DofMode::Stuck,
                    idx == 1 && hy.modes.rotation == DofMode::Stuck,
                ];
                if idx == 4 || idx == 5 {
                    // the stage leaves the model's validity: it ends at the crossing
                    self.phase = Phase::Ending(if idx == 4 {
                        EndReason::Surfaced
                    } else {
                        EndReason::DeflectionLimit
                    });
                    return Ok(());
                }
                self.crossing(model, &mut hy, &mut y, t_root, idx);
                let pending = self.n_changes > hy.epoch;
                let done =
                    self.handle_modes(model, &mut hy, &y, t_root, usize::from(pending), crossed);
                sys.hybrid.set(hy);
                stepper.set_state(&y, &sys.derivative(&y));
                let ev = model.sample(&hy, t_root, &y, SampleKind::Event);
                self.peaks.restart(t_root, quantities(&ev));
                self.queue.push(StageStep::Sample(ev));
                if done {
                    self.phase = Phase::Ending(EndReason::Equilibrium);
                    return Ok(());
                }
                if self.stats.events > self.opts.max_events {
                    return Err(StageError::Chattering {
                        time_s: t_root,
                        limit: self.opts.max_events,
                    });
                }
                // An event located within round-off of the stop time is at it: the stop
                // (a geology change, or the time limit) takes effect next, at the event's
                // time, after the event.
                self.stop_due = stepper.at_stop_time(self.next_stop(hy.epoch));
            }
        }
        Ok(())
    }

    /// The state and mode change of a located crossing of event function `idx` (0-3) at
    /// `t_root`: a stop of the translation or the rotation (or the arming of the creep
    /// stop), or a layer boundary crossed.
    fn crossing(
        &mut self,
        model: &Model<'_>,
        hy: &mut Hybrid,
        y: &mut [f64; NSTATES],
        t_root: f64,
        idx: usize,
    ) {
        match idx {
            0 if hy.modes.translation != DofMode::Stuck => {
                let at = *y;
                y[3] = 0.0;
                hy.modes.translation = DofMode::Stuck;
                self.event(t_root, EventKind::TranslationStop, &at);
            }
            1 if hy.modes.rotation != DofMode::Stuck
                && model.viscous_rotation()
                && !hy.rotation_armed =>
            {
                // |q| rose through q_ε: arm the creep stop; no mode change.
                hy.rotation_armed = true;
            }
            1 if hy.modes.rotation != DofMode::Stuck => {
                let at = *y;
                y[5] = 0.0;
                hy.modes.rotation = DofMode::Stuck;
                self.event(t_root, EventKind::RotationStop, &at);
            }
            2 | 3 => {
                let from = hy.layer;
                let to = if idx == 2 {
                    from.saturating_sub(1)
                } else {
                    from + 1
                };
                hy.layer = to;
                self.event(t_root, EventKind::LayerCrossed { from, to }, y);
            }
            _ => {}
        }
    }

    /// The stop time armed in the integrator is reached, at the current state: ends the stage
    /// at the time limit, or applies the scheduled geology change and arms the next stop. A
    /// next stop within the integrator's round-off of this one is reached too, as the next
    /// item ([`Machine::stop_due`]).
    fn stop_reached<S: Stepper>(
        &mut self,
        sys: &System<'_>,
        stepper: &mut S,
    ) -> Result<(), StageError> {
        let model = &sys.model;
        let t = stepper.t();
        let y = stepper.y();
        let mut hy = sys.hybrid.get();
        if self.next_stop(hy.epoch) >= self.opts.t_max_s {
            self.phase = Phase::Ending(EndReason::TimeLimit);
            return Ok(());
        }
        // A scheduled geology change.
        hy.epoch += 1;
        hy.layer = layer_index(model.layers(&hy), model.depth(y[0], y[1]));
        self.event(t, EventKind::GeologyChange(hy.epoch), &y);
        let remaining = self.n_changes - hy.epoch;
        let done = self.handle_modes(model, &mut hy, &y, t, remaining, [false; 2]);
        sys.hybrid.set(hy);
        stepper.set_state(&y, &sys.derivative(&y));
        let ev = model.sample(&hy, t, &y, SampleKind::Event);
        self.peaks.restart(t, quantities(&ev));
        self.queue.push(StageStep::Sample(ev));
        if done {
            self.phase = Phase::Ending(EndReason::Equilibrium);
            return Ok(());
        }
        let next = self.next_stop(hy.epoch);
        self.stop_due = stepper.at_stop_time(next);
        if self.stop_due {
            return Ok(());
        }
        stepper
            .set_stop_time(next)
            .map_err(|e| solver_error(t, model.depth(y[0], y[1]), e))
    }
}

fn solver_error(time_s: f64, depth_m: f64, e: StepperError) -> StageError {
    StageError::Solver {
        time_s,
        depth_m,
        message: e.to_string(),
    }
}

/// A failed step as an error: a step-size failure names the parameters behind the stage's
/// shortest time scales ([`StageError::Stiff`]); anything else keeps the integrator's words.
fn step_error(model: &Model<'_>, time_s: f64, y: &[f64; NSTATES], e: StepperError) -> StageError {
    let depth_m = model.depth(y[0], y[1]);
    let cause = match &e {
        StepperError::TooManySteps { steps, .. } => {
            format!("the step budget solver.max_steps = {steps} is spent")
        }
        StepperError::TooManyRejections { rejections, .. } => {
            format!("one step was rejected {rejections} times")
        }
        StepperError::StepTooSmall { .. } => "the step size fell below machine precision".into(),
        StepperError::Other(_) => return solver_error(time_s, depth_m, e),
    };
    StageError::Stiff {
        time_s,
        depth_m,
        cause,
        scales: time_scales(model.spec, depth_m),
    }
}

/// The stage's time scales at depth `depth_m` and the parameters behind each, shortest first:
/// the translation's spring period, the rotation's two spring periods, its viscous relaxation,
/// the time the propulsion takes to push the bit one plate length, and the tolerance's.
pub(crate) fn time_scales(spec: &StageSpec, depth_m: f64) -> Vec<crate::error::TimeScale> {
    use crate::error::TimeScale;
    let c = &spec.constants;
    let tau = std::f64::consts::TAU;
    let soil = &spec.seabed.layers[layer_index(&spec.seabed.layers, depth_m)].soil;
    let r = crate::forces::DepthScales::new(
        c,
        crate::forces::SoilCoefficients::new(soil).passive_stress_pa(depth_m),
    );
    let mut v = vec![
        TimeScale {
            what: "translation spring period 2π√(m / (k3 r^n4))",
            seconds: tau * (c.mass_kg / (c.k3_n_m * r.p4)).sqrt(),
            parameters: vec![("bit.k3_n_m", c.k3_n_m), ("bit.mass_kg", c.mass_kg)],
        },
        TimeScale {
            what: "rotation pipe-relief period 2π√(I_y / k_Mθ)",
            seconds: tau * (c.pitch_inertia_kg_m2 / c.k_mtheta_n_m_rad).sqrt(),
            parameters: vec![
                ("bit.k_mtheta_n_m_rad", c.k_mtheta_n_m_rad),
                ("bit.pitch_inertia_kg_m2", c.pitch_inertia_kg_m2),
            ],
        },
        TimeScale {
            what: "rotation soil-spring period 2π√(I_y / ((c1 + c2) r^n5 L))",
            seconds: tau
                * (c.pitch_inertia_kg_m2 / ((c.c1_n_rad + c.c2_n_rad2) * r.p5 * c.plate_length_m))
                    .sqrt(),
            parameters: vec![
                ("bit.c1_n_rad", c.c1_n_rad),
                ("bit.c2_n_rad2", c.c2_n_rad2),
                ("bit.plate_length_m", c.plate_length_m),
                ("bit.pitch_inertia_kg_m2", c.pitch_inertia_kg_m2),
            ],
        },
        TimeScale {
            what: "plate transit under propulsion √(2 m L / F)",
            seconds: (2.0 * c.mass_kg * c.plate_length_m / spec.propulsion_n).sqrt(),
            parameters: vec![
                ("stage.propulsion_n", spec.propulsion_n),
                ("bit.mass_kg", c.mass_kg),
                ("bit.plate_length_m", c.plate_length_m),
            ],
        },
        TimeScale {
            what: "pipe bending period 2π√(I_y / (k_MS L))",
            seconds: tau * (c.pitch_inertia_kg_m2 / (c.k_ms_n * c.plate_length_m)).sqrt(),
            parameters: vec![
                ("bit.k_ms_n", c.k_ms_n),
                ("bit.pitch_inertia_kg_m2", c.pitch_inertia_kg_m2),
            ],
        },
    ];
    if c.rotation_viscosity_n_m_s_rad > 0.0 {
        v.push(TimeScale {
            what: "rotation viscous relaxation I_y / (c_q r^nq)",
            seconds: c.pitch_inertia_kg_m2 / (c.rotation_viscosity_n_m_s_rad * r.viscosity),
            parameters: vec![
                (
                    "bit.rotation_viscosity_n_m_s_rad",
                    c.rotation_viscosity_n_m_s_rad,
                ),
                ("bit.pitch_inertia_kg_m2", c.pitch_inertia_kg_m2),
            ],
        });
    }
    v.retain(|s| s.seconds.is_finite() && s.seconds > 0.0);
    v.sort_by(|a, b| a.seconds.total_cmp(&b.seconds));
    v.truncate(3);
    v
}

/// Runs a machine to its end, reporting to `observer`.
pub(crate) fn drive<S: Stepper, O: StageObserver>(
    machine: &mut Machine,
    sys: &System<'_>,
    stepper: &mut S,
    observer: &mut O,
) -> Result<StageOutcome, StageError> {
    loop {
        match machine.step(sys, stepper)? {
            StageStep::Sample(s) => observer.on_sample(&s),
            StageStep::Event(e) => observer.on_event(&e),
            StageStep::Done(outcome) => return Ok(outcome),
        }
    }
}

/// A steering stage that can be stepped: each [`step`](Self::step) returns the next sample,
/// event, or the outcome, as diffsol's own stepping API returns its stop reasons.
///
/// It integrates on the native engine whatever `spec.solver.engine` says (diffsol's solver
/// borrows its problem, so it cannot live inside a value that is handed around);
/// [`simulate_stage`](super::simulate_stage) honours the option.
///
/// ```
/// use mudpen_core::stage::{StageSimulator, StageSpec, StageStep};
/// let spec = StageSpec::paper_baseline();
/// let mut sim = StageSimulator::new(&spec).unwrap();
/// let mut events = 0;
/// let outcome = loop {
///     match sim.step().unwrap() {
///         StageStep::Sample(_) => {}
///         StageStep::Event(_) => events += 1,
///         StageStep::Done(outcome) => break outcome,
///     }
/// };
/// assert_eq!(events, outcome.stats.events);
/// assert_eq!(outcome.end_reason.label(), "equilibrium");
/// ```
pub struct StageSimulator<'a> {
    machine: Machine,
    sys: System<'a>,
    stepper: Tsit5,
}

impl<'a> StageSimulator<'a> {
    /// Validates `spec` and sets the stage up; nothing is integrated yet.
    pub fn new(spec: &'a StageSpec) -> Result<Self, StageError> {
        spec.validate()?;
        Ok(Self::set_up(spec))
    }

    /// Sets an already validated stage up, without checking it again.
    pub fn from_valid(spec: &'a ValidStageSpec) -> Self {
        Self::set_up(spec.spec())
    }

    fn set_up(spec: &'a StageSpec) -> Self {
        let (machine, sys) = Machine::new(spec);
        Self {
            machine,
            sys,
            stepper: Tsit5::new(&spec.solver),
        }
    }

    /// The next sample, event or the outcome.
    pub fn step(&mut self) -> Result<StageStep, StageError> {
        self.machine.step(&self.sys, &mut self.stepper)
    }
}

/// A stage's right-hand side on its own, to measure what one evaluation costs: the RHS bound
/// of docs/performance.md is the stage's RHS count times this cost.
pub struct RhsProbe<'a> {
    model: Model<'a>,
}

impl<'a> RhsProbe<'a> {
    /// Validates `spec` and sets its model up.
    pub fn new(spec: &'a StageSpec) -> Result<Self, StageError> {
        spec.validate()?;
        Ok(Self {
            model: Model::new(spec),
        })
    }

    /// The right-hand side at a sample's state, modes and layer (first soil epoch).
    pub fn rhs(&self, sample: &Sample) -> [f64; NSTATES] {
        let hy = Hybrid {
            modes: sample.modes,
            epoch: 0,
            layer: sample.layer,
            rotation_armed: false,
        };
        let s = &sample.state;
        let y = [s.xi_m, s.zeta_m, s.s_m, s.s_dot_m_s, s.theta_rad, s.q_rad_s];
        let mut dy = [0.0; NSTATES];
        self.model.rhs(&hy, &y, &mut dy);
        dy
    }
}
