//! The one key space of the core: [`ParamKey`], the key path of every varied, fitted or
//! rejected parameter in scenario spelling, and [`ParamError`] that names one.
//!
//! The code lives in [`crate::params::key`], beside the constants table that generates the
//! bit keys, so that the table, the keys and the error do not import each other in a cycle;
//! this is its public path.

pub use crate::params::key::*;
