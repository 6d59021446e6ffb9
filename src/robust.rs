//! `mudpen plan WRECK.toml --robust N --ensemble ENSEMBLE.toml`: the plan that succeeds on the
//! most sampled seabeds; its public path.
//!
//! The code lives in [`crate::ensemble::robust`]: it is built on the ensemble's distributions,
//! and an ensemble's `[ensemble.robust]` nominal plan uses it, so it sits inside the ensemble
//! module rather than importing it from beside it.

pub use crate::ensemble::robust::*;
