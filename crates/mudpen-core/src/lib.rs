//! # mudpen-core: the physics of an underwater mud-penetrator's steering stage
//!
//! The pure physics core of mudpen. It implements the model of `docs/model.md` (the restated and
//! well-posed Eqs. 5-22 of the source paper): Rankine soil forces P1..P5, the drill-pipe torque
//! M, the Newton-Euler dynamics with the channel constraint, and the passive stick/slip soil,
//! integrated by the native Tsitouras 5(4) stepper (diffsol selectable as the reference). It does no I/O: it takes data and returns data.
//!
//! Module map:
//! - [`soil`]: soils, presets, layered seabed, geology changes (Eqs. 10-13);
//! - [`params`]: bit constants, guiding plate, closure options (docs/model.md §8), and in
//!   [`params::key`] the one key space ([`params::key::ParamKey`]) with its error;
//! - [`error`]: the typed errors;
//! - [`forces`]: P1..P5, pipe torque, capacities (Eqs. 11-18);
//! - [`kinematics`]: J1 and J2 frame transforms (Eqs. 5-9);
//! - [`dynamics`]: reduced Newton-Euler system and the 4×4 check (Eq. 21);
//! - [`stage`]: the event-driven stage simulator (docs/model.md §7), [`stage::ValidStageSpec`]
//!   and the steppable [`stage::StageSimulator`];
//! - [`stage::summary`]: the `summary.json` quantities (docs/model.md §9);
//! - [`bore`]: 3D bores of steer and drill stages (the paper's IV.G), [`bore::ValidBoreSpec`];
//! - [`survey`]: minimum-curvature surveys of a bore;
//! - [`planner`]: the schedule search under a hull, with its bounds;
//! - [`programme`]: the printed control programme's precision, at which every plan is built;
//! - [`crossing`]: a seeded family of generated crossings (the planner's test family);
//! - [`mwd`]: the survey tool's noise model and position fixes, the survey error model, position
//!   covariances and separation factors;
//! - [`learning`]: the seabed factors learned from a job's surveyed stages;
//! - [`ensemble`]: open and closed loops of a job and sample seeds;
//! - [`field`]: a seeded family of field jobs (generated crossings in an uncertain seabed)
//!   measuring the closed loop, with and without learning, against the oracle;
//! - [`robust`]: the plan that succeeds on the most sampled seabeds;
//! - [`sensitivity`]: local sensitivities of a stage's summary;
//! - [`site`]: the surveyed site: the hull mesh and its pose, the mudline grid, and the 3D
//!   clearance, soil and exit measures of a bore against them;
//! - [`seed`]: SplitMix64, the seeding generator;
//! - [`stats`]: the one declaration of each statistic and random draw (normal deviates,
//!   moments, the Wilson interval, quantiles, the chains' diagnostics, a covariance's factor);
//! - [`mcmc`]: the affine-invariant ensemble sampler (stretch and differential-evolution
//!   moves), bit-identical on any thread count.
//!
//! A stage, a bore and a plan from plain Rust values, each validated once:
//!
//! ```
//! use mudpen_core::bore::{BoreSpec, BoreStage, Detail, ValidBoreSpec};
//! use mudpen_core::params::{BitConstants, GuidingPlate};
//! use mudpen_core::planner::{plan, ExitKind, HullProfile, SearchOptions, WreckSpec};
//! use mudpen_core::soil::{Layer, Seabed, Soil};
//! use mudpen_core::stage::{SolverOptions, StageSpec, ValidStageSpec};
//! use nalgebra::Vector3;
//!
//! let soil = Soil::preset("paper-a").unwrap();
//! let plate = GuidingPlate { guiding_angle_rad: 30f64.to_radians(), area_m2: 0.025 };
//!
//! // one steering stage: the paper's baseline, written out
//! let stage = ValidStageSpec::new(StageSpec {
//!     constants: BitConstants::V1,
//!     plate,
//!     propulsion_n: 3000.0,
//!     initial_depth_m: 1.0,
//!     seabed: Seabed::uniform(soil),
//!     solver: SolverOptions::default(),
//!     depth_gradient: [0.0, 1.0],
//! })
//! .unwrap();
//! let run = stage.run().unwrap();
//! assert_eq!(run.summary.end_reason.label(), "equilibrium");
//! assert!(run.summary.theta_final_deg() > 5.0);
//!
//! // a bore: a steer down, then 3 m of drilling
//! let bore = BoreSpec {
//!     constants: BitConstants::V1,
//!     plate,
//!     layers: vec![Layer { top_depth_m: 0.0, soil }],
//!     entry_m: Vector3::new(0.0, 0.0, 1.0),
//!     entry_inc_rad: 70f64.to_radians(),
//!     entry_azi_rad: 0.0,
//!     solver: SolverOptions { output_interval_s: Some(0.01), ..SolverOptions::default() },
//!     drill_station_spacing_m: 0.5,
//! };
//! let valid = ValidBoreSpec::new(bore.clone()).unwrap();
//! let schedule = [
//!     BoreStage::Steer { toolface_rad: std::f64::consts::PI, propulsion_n: 3000.0 },
//!     BoreStage::Drill { length_m: 3.0 },
//! ];
//! let drilled = valid.run(&schedule, Detail::Stations).unwrap();
//! assert_eq!(drilled.stages.len(), 2);
//! assert!(drilled.end.md_m > 3.0); // the steer translates G, then the drill adds 3 m
//!
//! // a plan: thread under a small hull to an exit pit
//! let job = WreckSpec {
//!     bore,
//!     hull: HullProfile::boxed(12.0, 6.0, 1.5, 1.0),
//!     exit_m: Vector3::new(24.0, 0.0, 1.0),
//!     exit_tolerance_m: 1.0,
//!     exit_kind: ExitKind::Pit,
//!     clearance_m: 0.5,
//!     min_bend_radius_m: 10.0,
//!     bend_window_m: 3.0,
//!     max_stages: 12,
//!     propulsion_min_n: 1500.0,
//!     propulsion_max_n: 3500.0,
//!     search: SearchOptions::default(),
//! };
//! let p = plan(&job).unwrap();
//! assert!(p.report.schedule.len() <= job.max_stages);
//! println!("{}", p.report.reason);
//! ```
#![warn(missing_docs)]

pub mod bore;
pub mod crossing;
pub mod dynamics;
pub mod ensemble;
pub mod error;
pub mod field;
pub mod forces;
pub mod kinematics;
pub mod learning;
pub mod mcmc;
pub mod mwd;
pub mod params;
pub mod planner;
pub mod programme;
pub mod robust;
pub mod seed;
pub mod sensitivity;
pub mod site;
pub mod soil;
pub mod stage;
pub mod stats;
pub mod survey;
#[cfg(any(test, feature = "testing"))]
pub use stage::testing;

pub use error::{ParamError, StageError};
