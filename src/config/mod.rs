//! The input files: their TOML plumbing, their errors and one schema per file type.
//!
//! - [`error`]: [`ScenarioError`](error::ScenarioError), the key-path errors of every file;
//! - [`files`]: reading files and the one TOML deserialize with key-path errors;
//! - [`constants`]: constants files ([`PaperConstants`](constants::PaperConstants));
//! - [`stage`]: the scenario schema of `mudpen run` (also re-exported as [`crate::scenario`]).
//!
//! The wreck, ensemble and calibration schemas live beside the commands that read them
//! ([`crate::wreck`], [`crate::ensemble`], [`crate::calibrate`]) and embed these types.

pub mod constants;
pub mod error;
pub mod files;
pub mod stage;
