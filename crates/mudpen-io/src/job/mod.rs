//! A lifting job (`mudpen job JOB.toml`, `docs/job.md`): every wire of a lift under one
//! surveyed hull, planned in the drilling order, each keeping clear of the bores before it.
//!
//! This module owns
//! - [`schema`]: the job file (the site, the shared tables, the separation, the drilling
//!   order, and each wire's station, side, entry and exit offsets and overrides), validated
//!   into a [`Job`] whose wires are wire files' [`crate::site::Wire`]s;
//! - [`plan`]: [`plan_job`], every wire planned among the earlier bores
//!   ([`crate::site::plan::plan_wire_among`]) and every pair's closest approach;
//! - [`family`]: a generated job ([`crate::site::family::generate_job_family`]) as a [`Job`];
//! - [`files`]: `job.json`, a folder per wire, the plan view and the 3D view of every bore
//!   ([`files::job_command`]).
//!
//! The geometry (the separation of two centrelines) is the core's
//! [`mudpen_core::site::separation`]; this module reads, plans and writes. It implements no
//! equation of the paper.

pub mod family;
pub mod files;
pub mod plan;
pub mod schema;

pub use files::{job_command, JobJson};
pub use plan::{plan_job, JobPlan};
pub use schema::{is_job_toml, load_job, Job};
