//! The validated ensemble: [`EnsembleScenario`] from the ensemble file, with the base scenario
//! or wreck, the varied inputs and the loop settings.
//!
//! Its parts: the validated inputs (`vary.rs`) and their checks (`vary_check.rs`), the base
//! and the scenario (`base.rs`), each kind's base from the file (`bases.rs`), the closed loops
//! (`closed_loop.rs`) and the reading of the file (`parse.rs`).

mod base;
mod bases;
mod closed_loop;
mod parse;
mod vary;
mod vary_check;

pub use base::{Base, EnsembleScenario, JobLoop, WireBase};
pub(crate) use parse::refuse_horizon_tops;
pub use parse::{load_ensemble, parse_ensemble_in};
pub use vary::{Distribution, Truncation, Vary};
