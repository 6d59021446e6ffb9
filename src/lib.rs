//! # mudpen: simulator and planner for the steering of underwater mud-penetrators
//!
//! This crate is the I/O layer over the pure physics core [`mudpen_core`]: TOML scenarios,
//! CSV/JSON outputs and SVG plots. The `mudpen` binary is a thin shell over it.
//!
//! - [`scenario`]: TOML scenario files → validated [`mudpen_core::stage::StageSpec`], with
//!   errors that name the key path and the value;
//! - [`output`]: `trajectory.csv`, `summary.json`, atomic file writes;
//! - [`plots`]: SVG figures like the paper's;
//! - [`studies`]: the paper's Section IV studies as cases and paper-vs-model records;
//! - [`paper`]: `mudpen paper`, the reproduction of Section IV with its report;
//! - [`calibrate`]: `mudpen calibrate`, seeded global fitting of constants to reference data;
//! - [`progress`]: progress of the long commands, on a terminal or as log lines;
//! - [`posterior`]: `mudpen posterior`, the posterior of the calibrated constants (MCMC), its
//!   identifiability table and the model and predictive bands;
//! - [`app`]: what each CLI command does.
#![warn(missing_docs)]

pub use mudpen_core as core;

pub mod app;
pub mod calibrate;
pub mod cancel;
pub mod commands;
pub mod config;
pub mod ensemble;
pub mod figures;
pub mod output;
pub mod paper;
pub use figures as plots;
pub mod posterior;
pub mod progress;
pub mod replan;
pub mod robust;
pub mod scenario;
pub mod sensitivity;
pub mod site_view;
pub mod studies;
pub mod wreck;
