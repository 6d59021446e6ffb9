//! The root package's integration tests, one module per subject, in one test binary: one link
//! instead of one per file (the CLI's tests run the `mudpen` binary, the rest the library
//! crates directly). Run one subject with `cargo test --test it wreck::`, one test with its
//! path, e.g. `cargo test --test it wreck::generated_family_subset`.

mod calibrate;
mod cli;
mod docs;
mod engines;
mod ensemble;
mod field;
mod fuzz;
mod job;
mod kill;
mod mutation;
mod paper;
mod posterior;
mod replan;
mod sensitivity;
mod site;
mod site_wires;
mod wreck;
