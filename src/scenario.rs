//! TOML scenario files → a validated [`ValidStageSpec`](mudpen_core::stage::ValidStageSpec).
//!
//! The public path of the scenario schema: the code lives in [`crate::config`] (errors in
//! [`crate::config::error`], file reading in [`crate::config::files`], the schema in
//! [`crate::config::stage`]); this module re-exports all of it under its old paths.
//!
//! This module owns the scenario schema (documented key by key in `docs/scenario.md`) and the
//! edge where user input becomes physics input: it deserializes the TOML into plain serde types
//! ([`ScenarioToml`] and its parts), turns degrees into radians, resolves soil names against the
//! presets of docs/model.md §2 and the user's `[soils]`, and validates every value once, reporting
//! the offending key path and value ([`ScenarioError`]). It implements no equation of the paper;
//! it only feeds docs/model.md §2 (soils, layers, geology changes) and §8 (constants, H0, plate area)
//! to [`mudpen_core`].
//!
//! Unknown keys are rejected everywhere. Deserialization errors get their key path from
//! `serde_path_to_error` and their value text from the span the `toml` crate reports; range
//! errors are raised by the `to_core` methods at the key where the value was written (a user
//! soil is checked where it is defined, e.g. `soils.my-clay.friction_angle_deg`), and
//! [`StageSpec::validate`](mudpen_core::stage::StageSpec::validate) runs last as a backstop. Nothing here panics on any input.
//!
//! The serde types and their `to_core` methods are public so that other file formats built on
//! scenarios (bores, ensembles) can embed them at another key path.
//!
//! ```
//! use mudpen::scenario::parse_scenario;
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
//! assert_eq!(sc.spec, mudpen::core::stage::StageSpec::paper_baseline());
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

pub use crate::config::error::*;
pub use crate::config::files::*;
pub use crate::config::stage::*;
