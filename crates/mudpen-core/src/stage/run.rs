//! The recorded trajectory and the summary, built on the simulator: [`run_stage`] and the fast
//! path [`stage_summary`].

use super::summary::{Summary, SummaryBuilder};
use crate::error::StageError;

use super::simulator::{drive, Machine};
use super::spec::{
    Engine, Sample, SampleKind, StageEvent, StageObserver, StageOutcome, StageSpec, ValidStageSpec,
};
use super::tsit5::Tsit5;

/// A recorded stage: trajectory rows, events and the docs/model.md §9 summary.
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
/// assert_eq!(run.summary.end_reason.label(), "equilibrium");
/// assert!(run.summary.theta_final_deg() > 5.0);
/// ```
pub fn run_stage(spec: &StageSpec) -> Result<StageRun, StageError> {
    spec.validate()?;
    run_unchecked(spec)
}

fn run_unchecked(spec: &StageSpec) -> Result<StageRun, StageError> {
    let mut obs = (Recorder::default(), SummaryBuilder::default());
    let outcome = simulate_unchecked(spec, &mut obs)?;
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
    spec.validate()?;
    summary_unchecked(spec)
}

fn summary_unchecked(spec: &StageSpec) -> Result<Summary, StageError> {
    let mut sb = SummaryBuilder::default();
    let outcome = simulate_unchecked(spec, &mut sb)?;
    Ok(sb.finish(&outcome))
}

/// The simulator's entry points for a spec validated once: none of them checks it again.
impl ValidStageSpec {
    /// [`run_stage`] without the check.
    pub fn run(&self) -> Result<StageRun, StageError> {
        run_unchecked(self.spec())
    }

    /// [`stage_summary`] without the check.
    pub fn summary(&self) -> Result<Summary, StageError> {
        summary_unchecked(self.spec())
    }

    /// [`super::simulate_stage`] without the check.
    pub fn simulate<O: StageObserver>(&self, observer: &mut O) -> Result<StageOutcome, StageError> {
        simulate_unchecked(self.spec(), observer)
    }
}

/// Simulates one steering stage, reporting samples and events to `observer`, on the engine
/// `spec.solver.engine` names.
///
/// Validates `spec` first; nothing is integrated if it is rejected. A spec validated once
/// ([`ValidStageSpec`]) runs through [`ValidStageSpec::simulate`] without the check.
pub fn simulate_stage<O: StageObserver>(
    spec: &StageSpec,
    observer: &mut O,
) -> Result<StageOutcome, StageError> {
    spec.validate()?;
    simulate_unchecked(spec, observer)
}

/// [`simulate_stage`] of a spec the caller has validated.
pub(crate) fn simulate_unchecked<O: StageObserver>(
    spec: &StageSpec,
    observer: &mut O,
) -> Result<StageOutcome, StageError> {
    match spec.solver.engine {
        Engine::Native => {
            let sys = Machine::system(spec);
            let mut machine = Machine::blank(spec);
            let mut stepper = Tsit5::new(&spec.solver);
            drive(&mut machine, &sys, &mut stepper, observer)
        }
        Engine::Diffsol => super::diffsol_engine::simulate(spec, observer),
    }
}
