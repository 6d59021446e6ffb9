//! mudpen-io's integration tests, one module per subject, in one test binary (one link instead
//! of one per file). Run one subject with `cargo test -p mudpen-io --test io_it site_family::`.

mod site_family;
mod site_horizons;
