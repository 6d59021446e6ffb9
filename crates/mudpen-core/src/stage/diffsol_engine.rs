//! diffsol's adaptive Tsitouras 5(4) integrator (`tsit45`) behind the [`Stepper`] seam: the
//! reference engine (`solver.engine = "diffsol"`).
//!
//! diffsol's problem holds the right-hand side and the root functions as closures that borrow
//! the [`System`], and its solver borrows the problem, so this engine is driven inside one
//! function scope ([`simulate`]) rather than owned by a [`super::StageSimulator`].

use diffsol::{
    NalgebraMat, NalgebraVec, OdeBuilder, OdeEquations, OdeSolverMethod, OdeSolverStopReason,
    Vector,
};

use super::dense::{Basis, Segment};
use super::model::{Hybrid, NROOTS};
use super::simulator::{drive, Machine};
use super::spec::{StageObserver, StageOutcome, StageSpec, NSTATES};
use super::stepper::{Stepper, StepperError, StopReason, System, MAX_STEP_GROWTH, MIN_STEP_SHRINK};
use crate::error::StageError;

type M = NalgebraMat<f64>;
type V = NalgebraVec<f64>;

fn other(e: impl std::fmt::Display) -> StepperError {
    StepperError::Other(e.to_string())
}

/// diffsol's step-size failures as the typed errors the machine explains.
fn step_failure(e: diffsol::error::DiffsolError) -> StepperError {
    use diffsol::error::{DiffsolError, OdeSolverError};
    match e {
        DiffsolError::OdeSolverError(OdeSolverError::TooManyTimesteps { time, num_steps }) => {
            StepperError::TooManySteps {
                time_s: time,
                steps: num_steps,
            }
        }
        DiffsolError::OdeSolverError(OdeSolverError::TooManyErrorTestFailures {
            time,
            num_failures,
        }) => StepperError::TooManyRejections {
            time_s: time,
            rejections: num_failures,
        },
        DiffsolError::OdeSolverError(OdeSolverError::StepSizeTooSmall { time }) => {
            StepperError::StepTooSmall { time_s: time }
        }
        e => other(e),
    }
}

/// Simulates one validated stage on diffsol, reporting to `observer`.
pub(crate) fn simulate<O: StageObserver>(
    spec: &StageSpec,
    observer: &mut O,
) -> Result<StageOutcome, StageError> {
    let (mut machine, sys) = Machine::new(spec);
    let opts = spec.solver;
    let problem = OdeBuilder::<M>::new()
        .t0(0.0)
        .h0(opts.initial_step_s)
        .rtol(opts.rtol)
        .atol([opts.atol; NSTATES])
        .rhs(|y: &[f64], _p: &[f64], _t: f64, dy: &mut [f64]| sys.rhs_slice(y, dy))
        .init(|_p: &[f64], _t: f64, y: &mut [f64]| y.fill(0.0), NSTATES)
        .root(
            |y: &[f64], _p: &[f64], _t: f64, g: &mut [f64]| sys.roots_slice(y, g),
            NROOTS,
        )
        .build()
        .map_err(|e| StageError::Solver {
            time_s: 0.0,
            depth_m: spec.initial_depth_m,
            message: e.to_string(),
        })?;
    let mut stepper = DiffsolStepper {
        problem: &problem,
        solver: None,
        buf: None,
        max_steps: opts.max_steps,
        end_t: 0.0,
        end_y: [0.0; NSTATES],
    };
    drive(&mut machine, &sys, &mut stepper, observer)
}

/// A lazily built diffsol solver: [`Stepper::init`] builds it, after the stage's first mode
/// decision, which its initial right-hand-side evaluations read.
struct DiffsolStepper<'p, Eqn: OdeEquations<V = V, T = f64, M = M, C = diffsol::NalgebraContext>> {
    problem: &'p diffsol::OdeSolverProblem<Eqn>,
    solver: Option<diffsol::ExplicitRk<'p, Eqn, M>>,
    /// Dense-output buffer, allocated once.
    buf: Option<V>,
    max_steps: usize,
    /// The end of the last accepted step.
    end_t: f64,
    end_y: [f64; NSTATES],
}

impl<'p, Eqn> DiffsolStepper<'p, Eqn>
where
    Eqn: OdeEquations<V = V, T = f64, M = M, C = diffsol::NalgebraContext> + 'p,
{
    fn solver_mut(&mut self) -> &mut diffsol::ExplicitRk<'p, Eqn, M> {
        self.solver.as_mut().expect("initialised by Stepper::init")
    }
}

fn to_array(v: &V) -> [f64; NSTATES] {
    std::array::from_fn(|i| v.get_index(i))
}

impl<'p, Eqn> Stepper for DiffsolStepper<'p, Eqn>
where
    Eqn: OdeEquations<V = V, T = f64, M = M, C = diffsol::NalgebraContext> + 'p,
{
    fn init(&mut self, _sys: &System<'_>) -> Result<(), StepperError> {
        let mut solver = self.problem.tsit45().map_err(other)?;
        solver.config_mut().maximum_number_timesteps = self.max_steps;
        solver.config_mut().maximum_timestep_growth = MAX_STEP_GROWTH;
        solver.config_mut().minimum_timestep_shrink = MIN_STEP_SHRINK;
        self.buf = Some(solver.state().y.clone());
        self.solver = Some(solver);
        Ok(())
    }

    fn step(&mut self, _sys: &System<'_>) -> Result<StopReason, StepperError> {
        let reason = self.solver_mut().step().map_err(step_failure)?;
        // the step's end, before a root moves the state back
        self.end_t = self.t();
        self.end_y = self.y();
        match reason {
            OdeSolverStopReason::InternalTimestep => Ok(StopReason::Step),
            OdeSolverStopReason::TstopReached => Ok(StopReason::StopTime),
            OdeSolverStopReason::RootFound(t, idx) => Ok(StopReason::Root(t, idx)),
        }
    }

    fn t(&self) -> f64 {
        self.solver.as_ref().map_or(0.0, |s| s.state().t)
    }

    fn y(&self) -> [f64; NSTATES] {
        self.solver
            .as_ref()
            .map_or([0.0; NSTATES], |s| to_array(s.state().y))
    }

    fn interpolate(&mut self, t: f64) -> Result<[f64; NSTATES], StepperError> {
        let (Some(solver), Some(buf)) = (self.solver.as_ref(), self.buf.as_mut()) else {
            return Err(StepperError::Other(
                "interpolation before the first step".into(),
            ));
        };
        solver.interpolate_inplace(t, buf).map_err(other)?;
        Ok(to_array(buf))
    }

    fn state_mut_back(&mut self, t: f64) -> Result<(), StepperError> {
        self.solver_mut().state_mut_back(t).map_err(other)
    }

    fn set_state(&mut self, y: &[f64; NSTATES], dy: &[f64; NSTATES]) {
        let st = self.solver_mut().state_mut();
        for i in 0..NSTATES {
            st.y.set_index(i, y[i]);
            st.dy.set_index(i, dy[i]);
        }
    }

    fn set_stop_time(&mut self, t: f64) -> Result<(), StepperError> {
        self.solver_mut().set_stop_time(t).map_err(other)
    }

    fn h(&self) -> f64 {
        self.solver.as_ref().map_or(0.0, |s| s.state().h)
    }

    fn segment(
        &mut self,
        t0: f64,
        y0: &[f64; NSTATES],
        hybrid: Hybrid,
    ) -> Result<Segment, StepperError> {
        // diffsol keeps only the current step's interpolant: take the quartic through four
        // points of it (exact up to rounding, the interpolant being a quartic in θ)
        let t1 = self.end_t;
        let mut data = [[0.0; NSTATES]; 7];
        for (k, row) in data.iter_mut().take(4).enumerate() {
            let t = t0 + (t1 - t0) * (k + 1) as f64 / 4.0;
            let y = if k == 3 {
                self.end_y
            } else {
                self.interpolate(t)?
            };
            for i in 0..NSTATES {
                row[i] = y[i] - y0[i];
            }
        }
        Ok(Segment {
            t0,
            t1,
            y0: *y0,
            data,
            basis: Basis::Nodes,
            hybrid,
        })
    }

    fn steps(&self) -> usize {
        self.solver
            .as_ref()
            .map_or(0, |s| s.get_statistics().number_of_steps)
    }

    fn rejections(&self) -> usize {
        self.solver
            .as_ref()
            .map_or(0, |s| s.get_statistics().number_of_error_test_failures)
    }
}
