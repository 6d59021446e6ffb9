//! The stage summary of docs/model.md §9 ([`Summary`], [`SummaryBuilder`]): its public path.
//!
//! The code lives in [`crate::stage::summary`], inside the stage module whose observer it is
//! built on, so that the stage and the summary do not import each other.

pub use crate::stage::summary::*;
