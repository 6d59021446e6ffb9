//! # mudpen-core: the physics of an underwater mud-penetrator's steering stage
//!
//! The pure physics core of mudpen. It implements the model of `docs/model.md` (the restated and
//! well-posed Eqs. 5-22 of the source paper): Rankine soil forces P1..P5, the drill-pipe torque
//! M, the Newton-Euler dynamics with the channel constraint, and the passive stick/slip soil,
//! integrated with diffsol. It does no I/O: it takes data and returns data.
//!
//! Module map:
//! - [`soil`]: soils, presets, layered seabed, geology changes (Eqs. 10-13);
//! - [`params`]: bit constants, guiding plate, closure options (docs/model.md §8);
//! - [`key`]: [`key::ParamKey`], the one key space of ensembles, sensitivities and errors;
//! - [`forces`]: P1..P5, pipe torque, capacities (Eqs. 11-18);
//! - [`kinematics`]: J1 and J2 frame transforms (Eqs. 5-9);
//! - [`dynamics`]: reduced Newton-Euler system and the 4×4 check (Eq. 21);
//! - [`stage`]: the event-driven stage simulator (docs/model.md §7);
//! - [`summary`]: the `summary.json` quantities (docs/model.md §9).
//!
//! ```
//! use mudpen_core::stage::{run_stage, StageSpec};
//! let run = run_stage(&StageSpec::paper_baseline()).unwrap();
//! println!("deflection {:.2} deg after {:.3} s", run.summary.theta_final_deg, run.summary.t_end_s);
//! ```
#![warn(missing_docs)]

pub mod bore;
pub mod crossing;
pub mod dynamics;
pub mod ensemble;
pub mod error;
pub mod forces;
pub mod key;
pub mod kinematics;
pub mod learning;
pub mod mwd;
pub mod params;
pub mod planner;
pub mod robust;
pub mod seed;
pub mod sensitivity;
pub mod soil;
pub mod stage;
pub mod summary;
pub mod survey;

pub use error::{ParamError, StageError};
