//! mudpen-core's integration tests, one module per subject, in one test binary (one link
//! instead of one per file). The allocation test (`tests/alloc.rs`) is its own binary: it
//! installs a counting global allocator, which would be every other test's allocator here.
//! Run one subject with `cargo test -p mudpen-core --test core_it engines::`.

mod agreement;
mod engines;
mod invariants;
mod peaks;
mod quasi_static;
mod regression_geology_change_at_rest;
mod regression_start_at_an_exact_zero;
mod validity;
mod verification;
