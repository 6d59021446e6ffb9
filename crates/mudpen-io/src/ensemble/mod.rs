//! `mudpen ensemble` and `mudpen merge`: Monte Carlo runs of a stage or a bore over uncertain
//! soils and constants, streamed to `samples.csv` and summarised in `summary.json`.
//!
//! This module owns the **ensemble file** (TOML, documented key by key in `docs/ensemble.md`),
//! the random draws, and the output directory:
//!
//! - an ensemble file names a base scenario (`[ensemble] base`: a run scenario for
//!   `kind = "stage"`, a wreck file for `kind = "bore"`) and the distributions of its uncertain
//!   inputs (`[[ensemble.vary]]`), addressed by key path
//!   ([`mudpen_core::ensemble::varied_key`]). [`load_ensemble`] validates it with errors that name
//!   the key path ([`ScenarioError`](crate::config::ScenarioError)); errors inside the base file are nested at
//!   `ensemble.base`;
//! - **sample i** draws its inputs from a xoshiro256++ stream seeded by
//!   [`mudpen_core::ensemble::sample_seed`]`(seed, i)` alone, in the declared order; the
//!   closed loop's position-fix noise comes from the same stream after a `jump()` (2¹²⁸ draws
//!   ahead), so adding a varied input does not change the noise. Normal deviates are
//!   Box-Muller, two uniforms per draw ([`mudpen_core::stats::standard_normal`]). This is kept
//!   by choice, not for want of `rand_distr`: the sampled inputs are part of the reproducible
//!   output format (`samples.csv`, resumes and shards of a run must give the bytes an earlier
//!   run gave, and the golden outputs pin them), and `rand_distr::Normal`'s ziggurat would
//!   change every sampled number, and could change them again in a value-breaking release of
//!   that crate. Box-Muller is four lines whose output depends only on the xoshiro stream;
//! - **truncation**: a draw outside `[min, max]` or outside the target's physical range (a
//!   negative cohesion, φ ≥ 90°) is drawn again, up to [`MAX_TRIES`] times, then clamped to
//!   `[min, max]` (`truncate = "resample"`, the default); `truncate = "clamp"` clamps at once.
//!   A sample whose inputs are still invalid (e.g. layers out of order) is kept as a row with
//!   its `error` and counted as failed;
//! - **streaming** (`rows.rs`): workers on a rayon pool of `threads` threads take sample
//!   indices in order, in blocks of about [`BLOCK_SECONDS`] of work, and a writer thread
//!   appends every finished row to `samples.csv` as its turn comes (rows that finish early wait
//!   in [`PENDING_CSV`]), so every finished sample is on disk at once and `fsync`ed within
//!   [`SYNC_INTERVAL`]. Memory does not grow with N;
//! - **resume**: a killed run continues (`resume`) after the last complete row, keeping the
//!   pending rows: the header and `ensemble.json` must match, a truncated final line is
//!   dropped. Without `resume` or `force`, a folder that holds samples is refused;
//! - **shards**: shard K of N (1-based) computes the contiguous index block
//!   [`mudpen_core::ensemble::shard_range`]; [`merge_command`] concatenates complete shards;
//! - **summary**: `summary.json` is computed from `samples.csv` alone, in three streaming
//!   passes ([`mudpen_core::stats::ExactQuantiles`]), so a merged set of shards gives the
//!   same bytes as a single run.
//!
//! Every file is byte-identical at any thread count, across a resume and across shards: a
//! row depends only on (scenario, seed, index), floats use Rust's shortest round-trip
//! `Display`, and statistics are accumulated in index order.
//!
//! The module's parts: [`schema`](self) types of the file (`schema.rs`), the validated
//! ensemble (`scenario/`), sampling (`sampling.rs`), the directory layout and manifest
//! (`store.rs`), the command (`run.rs`), the summary passes (`summary.rs`) and the merge
//! (`merge.rs`).

use mudpen_core::stage::summary::Quantity;

mod job;
mod merge;
pub mod robust;
pub mod robust_wire;
mod rows;
mod run;
mod sampling;
mod scenario;
mod schema;
mod store;
mod summary;
#[cfg(test)]
mod tests;
mod wire;

pub use job::{job_sample, JobBase, JobOutcome};
pub use merge::*;
pub use rows::{BLOCK_SECONDS, MAX_BLOCK, PENDING_CSV, SYNC_INTERVAL};
pub use run::*;
pub use sampling::*;
pub use scenario::*;
pub use schema::*;
pub use wire::{wire_sample, WireOutcome};

/// Draws of one input before a truncated distribution falls back to clamping.
///
/// 64 misses in a row happen with probability < 10⁻³ unless `[min, max]` holds less than
/// about 10 % of the distribution, where clamping is the honest answer anyway.
pub const MAX_TRIES: u32 = 64;
/// The format tag of `ensemble.json` and `summary.json`.
pub const FORMAT: &str = "mudpen-ensemble/1";
/// The rows, one per sample.
pub const SAMPLES_CSV: &str = "samples.csv";
/// The statistics.
pub const SUMMARY_JSON: &str = "summary.json";
/// What was run: kind, seed, sample range, columns and a fingerprint of the scenario.
pub const MANIFEST_JSON: &str = "ensemble.json";

/// The numeric outcome columns of a stage ensemble, named by their `summary.json` keys; an
/// [`Edge::NullIfNever`](mudpen_core::stage::summary::Edge) quantity whose event never
/// happened is an empty cell.
pub const STAGE_OUTCOMES: [Quantity; 12] = [
    Quantity::ThetaFinalDeg,
    Quantity::SFinalM,
    Quantity::XFinalM,
    Quantity::ZFinalM,
    Quantity::DepthFinalM,
    Quantity::QMaxDegS,
    Quantity::P1MaxN,
    Quantity::PipeTorqueMaxNM,
    Quantity::TTranslationStopS,
    Quantity::TRotationStartS,
    Quantity::TRotationStopS,
    Quantity::TEndS,
];
/// The numeric outcome columns of one loop of a bore ensemble, after its `open_`/`closed_`
/// prefix; `success` (0 or 1) precedes them.
pub const BORE_OUTCOMES: [&str; 7] = [
    "clearance_min_m",
    "exit_error_m",
    "bore_length_m",
    "stages",
    "replans",
    "repairs",
    "searches",
];
