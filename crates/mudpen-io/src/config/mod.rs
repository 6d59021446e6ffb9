//! The input files: their TOML plumbing, their errors and one schema per file type, all under
//! one path, `mudpen_io::config`:
//!
//! - [`ScenarioError`], the key-path errors of every file;
//! - reading files and the one TOML deserialize with key-path errors ([`read_text`],
//!   [`load_scenario`], [`parse_scenario`]);
//! - constants files ([`PaperConstants`]);
//! - the scenario schema of `mudpen run` ([`ScenarioToml`] → [`Scenario`]).
//!
//! The wreck, ensemble and calibration schemas live beside the commands that read them
//! ([`crate::wreck`], [`crate::ensemble`], [`crate::calibrate`]) and embed these types.
//!
//! ```
//! use mudpen_io::config::parse_scenario;
//!
//! let sc = parse_scenario(
//!     r#"
//!     [stage]
//!     propulsion_n = 3000.0
//!     [plate]
//!     guiding_angle_deg = 30.0
//!     [seabed]
//!     soil = "paper-a"
//!     "#,
//! )
//! .unwrap();
//! assert_eq!(sc.spec, mudpen_core::stage::StageSpec::paper_baseline());
//!
//! let err = parse_scenario(
//!     "[stage]\npropulsion_n = 3000.0\n[plate]\nguiding_angle_deg = 90\n[seabed]\nsoil = \"soft\"\n",
//! )
//! .unwrap_err();
//! assert_eq!(err.key_path(), "plate.guiding_angle_deg");
//! assert_eq!(
//!     err.to_string(),
//!     "plate.guiding_angle_deg = 90: expected a guiding angle in (0, 90) degrees"
//! );
//! ```

mod bit;
mod constants;
mod error;
mod files;
mod stage;

pub use bit::*;
pub use constants::*;
pub use error::*;
pub use files::*;
pub use stage::*;
