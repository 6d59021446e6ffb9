//! # mudpen-io: mudpen's library over the physics core
//!
//! The operations of mudpen as library functions over the pure physics core [`mudpen_core`]:
//! TOML scenarios, wreck, bore and ensemble files, CSV/JSON outputs and SVG plots. The `mudpen`
//! binary (clap flags, progress bars) and the Python package are front ends over this crate.
//!
//! - [`config`]: TOML scenario files → validated [`mudpen_core::stage::StageSpec`], with
//!   errors that name the key path and the value;
//! - [`output`]: `trajectory.csv`, `summary.json`, atomic file writes;
//! - [`figures`]: SVG figures like the paper's;
//! - [`studies`]: the paper's Section IV studies as cases and paper-vs-model records;
//! - [`paper`]: `mudpen paper`, the reproduction of Section IV with its report;
//! - [`calibrate`]: `mudpen calibrate`, seeded global fitting of constants to reference data;
//! - [`progress`]: progress of the long operations, as log lines or through a front end's view;
//! - [`posterior`]: `mudpen posterior`, the posterior of the calibrated constants (MCMC), its
//!   identifiability table and the model and predictive bands;
//! - [`wreck`]: wreck files, `mudpen plan` and `mudpen bore`;
//! - [`site`]: a surveyed site (hull mesh, mudline grid) and wires planned under it;
//! - [`job`]: `mudpen job`, every wire of a lift, each clear of the bores before it;
//! - [`ensemble`]: `mudpen ensemble` and `mudpen merge`, threading success under uncertainty;
//! - [`replan`]: `mudpen replan`, re-planning on the job from surveys;
//! - [`sensitivity`]: `mudpen sensitivity`;
//! - [`site_view`]: a site's 3D scene as one self-contained HTML page and as binary glTF;
//! - [`app`]: what each command does, and how an error is told to the user.
#![warn(missing_docs)]

pub mod app;
pub mod calibrate;
pub mod cancel;
pub mod config;
pub mod ensemble;
pub mod figures;
pub mod job;
pub mod output;
pub mod paper;
pub mod posterior;
pub mod progress;
pub mod replan;
pub mod sensitivity;
pub mod site;
pub mod site_view;
pub mod studies;
pub mod wreck;
