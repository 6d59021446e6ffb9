//! The seam between the mode machine and an integrator.
//!
//! The machine ([`super::simulator`]) drives a [`Stepper`]: it takes one accepted step at a
//! time, reads the dense output between steps, steps back to a located root, overwrites the
//! state after an event and sets the next stop time. Two steppers implement it with the same
//! method and the same step-size control: [`super::tsit5::Tsit5`], the core's own, and
//! [`super::diffsol_engine`], diffsol's `tsit45`.
//!
//! The right-hand side and the root functions read the hybrid state (modes, epoch, layer)
//! through a `Cell` in [`System`], so that an integrator can hold them as plain closures.

use std::cell::Cell;

use super::dense::Segment;
use super::model::{Hybrid, Model, NROOTS};
use super::spec::NSTATES;

/// Largest step-size growth per accepted step: 10, Hairer's DOPRI5 and scipy's RK45 bound.
/// diffsol's default (2) spends steps re-growing h after the start and after every event: the
/// baseline at rtol 1e-6 takes 31 steps with it, 26 with this.
pub(crate) const MAX_STEP_GROWTH: f64 = 10.0;
/// Smallest step-size factor after a rejection: 0.2, as in DOPRI5 and RK45 (diffsol: 0.5).
/// (Unlike those two, diffsol lets the step after a rejection grow again at once.)
pub(crate) const MIN_STEP_SHRINK: f64 = 0.2;

/// The continuous system an integrator steps: the model at the current hybrid state.
pub(crate) struct System<'a> {
    /// The model.
    pub(crate) model: Model<'a>,
    /// The hybrid state in force.
    pub(crate) hybrid: Cell<Hybrid>,
    /// Right-hand-side evaluations made by the integrator so far.
    pub(crate) rhs_evals: Cell<usize>,
}

impl<'a> System<'a> {
    pub(crate) fn new(model: Model<'a>, hybrid: Hybrid) -> Self {
        Self {
            model,
            hybrid: Cell::new(hybrid),
            rhs_evals: Cell::new(0),
        }
    }

    /// The right-hand side at `y` (counted).
    #[inline]
    pub(crate) fn rhs(&self, y: &[f64; NSTATES], dy: &mut [f64; NSTATES]) {
        self.rhs_evals.set(self.rhs_evals.get() + 1);
        self.model.rhs(&self.hybrid.get(), y, dy);
    }

    /// θ̇ and q̇ at `y` in the reduced phase (counted); `dy`'s other components are left as
    /// they were.
    #[inline]
    pub(crate) fn rhs_rotation(&self, y: &[f64; NSTATES], dy: &mut [f64; NSTATES]) {
        self.rhs_evals.set(self.rhs_evals.get() + 1);
        self.model.rhs_rotation(&self.hybrid.get(), y, dy);
    }

    /// [`Self::rhs`] at the step's last stage (its end): the evaluation is memoised for the
    /// root functions and the sample there.
    #[inline]
    pub(crate) fn rhs_last(&self, y: &[f64; NSTATES], dy: &mut [f64; NSTATES]) {
        self.rhs_evals.set(self.rhs_evals.get() + 1);
        self.model.rhs_memo(&self.hybrid.get(), y, dy);
    }

    /// [`Self::rhs_rotation`] at the step's last stage, memoised as [`Self::rhs_last`] is.
    #[inline]
    pub(crate) fn rhs_rotation_last(&self, y: &[f64; NSTATES], dy: &mut [f64; NSTATES]) {
        self.rhs_evals.set(self.rhs_evals.get() + 1);
        self.model.rhs_rotation_memo(&self.hybrid.get(), y, dy);
    }

    /// The root functions at `y`.
    #[inline]
    pub(crate) fn roots(&self, y: &[f64; NSTATES], g: &mut [f64; NROOTS]) {
        self.model.roots(&self.hybrid.get(), y, g);
    }

    /// [`Self::rhs`] on slices of length [`NSTATES`], as diffsol's closures pass them.
    #[inline]
    pub(crate) fn rhs_slice(&self, y: &[f64], dy: &mut [f64]) {
        let mut out = [0.0; NSTATES];
        self.rhs(&std::array::from_fn(|i| y[i]), &mut out);
        dy.copy_from_slice(&out);
    }

    /// [`Self::roots`] on slices of lengths [`NSTATES`] and [`NROOTS`], as diffsol's closures
    /// pass them.
    #[inline]
    pub(crate) fn roots_slice(&self, y: &[f64], g: &mut [f64]) {
        let mut out = [0.0; NROOTS];
        self.roots(&std::array::from_fn(|i| y[i]), &mut out);
        g.copy_from_slice(&out);
    }

    /// The right-hand side at `y` for a state overwritten by the machine (not counted, as
    /// diffsol's own count does not see it).
    #[inline]
    pub(crate) fn derivative(&self, y: &[f64; NSTATES]) -> [f64; NSTATES] {
        let mut dy = [0.0; NSTATES];
        self.model.rhs_memo(&self.hybrid.get(), y, &mut dy);
        dy
    }
}

/// Why a step returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum StopReason {
    /// An ordinary accepted step.
    Step,
    /// The stop time was reached.
    StopTime,
    /// Root function `.1` crossed zero at time `.0`, inside the last step.
    Root(f64, usize),
}

/// An integrator failure, with the data that explains it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum StepperError {
    /// The step budget is spent.
    TooManySteps {
        /// Time reached, s.
        time_s: f64,
        /// Accepted steps.
        steps: usize,
    },
    /// One step was rejected too often.
    TooManyRejections {
        /// Time of the step, s.
        time_s: f64,
        /// Rejections of that step.
        rejections: usize,
    },
    /// The step size fell below machine precision.
    StepTooSmall {
        /// Time of the step, s.
        time_s: f64,
    },
    /// Anything else, with the integrator's message.
    Other(String),
}

impl std::fmt::Display for StepperError {
    // The texts are diffsol's, so that both engines report a failure the same way.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StepperError::TooManySteps { time_s, steps } => write!(
                f,
                "ODE solver error: Reached maximum number of timesteps ({steps}) at time = {time_s}"
            ),
            StepperError::TooManyRejections { time_s, rejections } => write!(
                f,
                "ODE solver error: Exceeded maximum number of error test failures ({rejections}) at time = {time_s}"
            ),
            StepperError::StepTooSmall { time_s } => {
                write!(f, "ODE solver error: Step size is too small at time = {time_s}")
            }
            StepperError::Other(m) => f.write_str(m),
        }
    }
}

/// One adaptive integrator as the mode machine drives it.
pub(crate) trait Stepper {
    /// Sets up the integrator at t = 0, y = 0 (evaluating the right-hand side as it needs).
    fn init(&mut self, sys: &System<'_>) -> Result<(), StepperError>;
    /// Takes one accepted step, or returns at a root or the stop time.
    fn step(&mut self, sys: &System<'_>) -> Result<StopReason, StepperError>;
    /// Current time, s.
    fn t(&self) -> f64;
    /// Current state.
    fn y(&self) -> [f64; NSTATES];
    /// The dense output at `t`, within the last step.
    fn interpolate(&mut self, t: f64) -> Result<[f64; NSTATES], StepperError>;
    /// Moves the current state back to `t` within the last step (a located root).
    fn state_mut_back(&mut self, t: f64) -> Result<(), StepperError>;
    /// Overwrites the current state and its derivative (after an event).
    fn set_state(&mut self, y: &[f64; NSTATES], dy: &[f64; NSTATES]);
    /// Sets the time the integrator must stop at.
    fn set_stop_time(&mut self, t: f64) -> Result<(), StepperError>;
    /// The size of the next step, s.
    fn h(&self) -> f64;
    /// Whether the current time is within the integrator's round-off of `tstop`: the test
    /// (diffsol's) by which it reports a stop time as reached, and by which
    /// [`Stepper::set_stop_time`] refuses a stop time already reached.
    fn at_stop_time(&self, tstop: f64) -> bool {
        let t = self.t();
        (t - tstop).abs() <= 100.0 * f64::EPSILON * (t.abs() + self.h().abs())
    }
    /// The dense output of the last accepted step, which began at `t0` in state `y0`, with
    /// the hybrid state `hybrid` it was integrated in.
    fn segment(
        &mut self,
        t0: f64,
        y0: &[f64; NSTATES],
        hybrid: Hybrid,
    ) -> Result<Segment, StepperError>;
    /// [`Stepper::segment`] written into `out`.
    fn segment_into(
        &mut self,
        t0: f64,
        y0: &[f64; NSTATES],
        hybrid: Hybrid,
        out: &mut Segment,
    ) -> Result<(), StepperError> {
        *out = self.segment(t0, y0, hybrid)?;
        Ok(())
    }
    /// Accepted steps so far.
    fn steps(&self) -> usize;
    /// Rejected step attempts so far.
    fn rejections(&self) -> usize;
}
