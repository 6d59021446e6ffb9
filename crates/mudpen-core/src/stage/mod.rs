//! The steering-stage simulator: the hybrid stick/slip machine of docs/model.md §7, driven
//! event by event on an adaptive Tsitouras 5(4) integrator.
//!
//! State y = (ξ, ζ, S, Ṡ, θ, q). Each degree of freedom is [`DofMode::Stuck`] or sliding; the
//! mode pair, the soil epoch (geology changes) and the current layer live in a small `Copy`
//! record that the right-hand side and the root functions read through a `Cell`, so the
//! integration loop allocates nothing.
//!
//! Events are root functions, located to the solver's tolerance, and the state *at the
//! event* is used:
//! - g0, g1: a sliding DOF's velocity; a stuck DOF's |reaction| − capacity;
//! - g2, g3: the depth against the current layer's top and the next layer's top;
//! - scheduled geology changes and the time limit are stop times.
//!
//! The module tree:
//! - [`spec`]: inputs and outputs as values ([`StageSpec`], [`SolverOptions`], [`Sample`],
//!   [`StageEvent`], [`StageObserver`], …);
//! - `model`: the right-hand side, roots, samples and mode decisions;
//! - `stepper`: the seam between the machine and an integrator;
//! - `tsit5`: the native fixed-size Tsitouras 5(4) stepper (the default engine), with the
//!   reduced phase: while the translation is at rest, only θ and q are stepped;
//! - `diffsol_engine`: diffsol's `tsit45` behind the same seam (the reference engine);
//! - [`simulator`]: the mode machine and [`StageSimulator`];
//! - [`run`]: [`simulate_stage`] (either engine), [`run_stage`] (trajectory and summary) and the
//!   fast path [`stage_summary`];
//! - [`agreement`]: the agreement rule, an engine measured against a tight reference;
//! - [`summary`]: the docs/model.md §9 summary, built from the samples and events (its public
//!   path is also `crate::summary`).
//!
//! The stick/slip machine itself is hand-written: no ODE crate models Coulomb-type passive
//! soil. So is the native stepper: diffsol's generic stepper costs about 0.3 µs per step
//! before the model runs, which is as much as the model itself on this 6-state problem
//! (docs/performance.md); the native one runs the same pair on `[f64; 6]`, with its own error
//! weights, and meets the agreement rule of [`agreement`].
//!
//! [`DofMode::Stuck`]: crate::dynamics::DofMode::Stuck

pub mod agreement;
mod dense;
mod diffsol_engine;
mod keys;
mod model;
mod peaks;
#[cfg(test)]
mod reduced_tests;
pub mod run;
pub mod simulator;
pub mod spec;
mod stepper;
pub mod summary;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
mod tsit5;

pub use run::{run_stage, simulate_stage, stage_summary, Recorder, StageRun};
pub use simulator::{RhsProbe, StageSimulator, StageStep};
pub(crate) use spec::OutputGrid;
pub use spec::{
    EndReason, Engine, EventKind, Peaks, Sample, SampleKind, SolverOptions, SolverStats,
    StageEvent, StageObserver, StageOutcome, StageSpec, State, ValidStageSpec, MAX_DEFLECTION_RAD,
    NSTATES,
};
