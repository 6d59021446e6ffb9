//! A surveyed site's files and planning under its hull mesh (`mudpen plan WIRE.toml`,
//! `docs/site.md`).
//!
//! This module owns
//! - [`readers`]: the survey files: hull meshes (STL with `stl_io`, OBJ with `tobj`) and
//!   mudline grids (ESRI ASCII grid, XYZ CSV), and the written `hull.stl` and `mudline.asc`;
//! - [`geotiff`]: GeoTIFF mudline rasters (the `tiff` crate), georeferenced without rotation;
//! - [`schema`]: the site file (hull mesh, units, pose, mudline, seabed) and the wire file
//!   (entry, exit target, constraints; the wreck file's shared tables), validated into a
//!   [`Wire`];
//! - [`plan`]: the wire frame, the conservative 2D profile of the mesh, the 2D planner under
//!   the resampled mudline, and the 3D judge of its choice ([`plan_wire`]);
//! - [`family`]: a seeded family of wires under generated sites, feasible by construction
//!   around a witness schedule (for the planner's tests and `benches/site_plan.rs`);
//! - [`figures`]: the side profile along the wire and the plan view (SVG);
//! - [`files`]: the outputs ([`files::site_files`]) and the command
//!   ([`files::plan_wire_command`]);
//! - [`replan`]: the rest of a wire re-planned from its survey
//!   ([`replan::replan_wire_command`], `mudpen replan WIRE.toml`).
//!
//! The geometry (mesh, pose, grid, exact clearance, the 3D measures) is the core's
//! [`mudpen_core::site`]; this module reads, transforms and writes. It implements no equation
//! of the paper.

pub mod family;
pub mod figures;
pub mod files;
pub mod geotiff;
pub mod judge;
pub mod plan;
pub mod readers;
pub mod replan;
pub mod schema;

pub use plan::{plan_wire, SitePlan};
pub use schema::{is_wire_toml, load_site, load_wire, HorizonGrid, Site, Wire};
