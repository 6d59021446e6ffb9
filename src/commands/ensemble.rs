//! `mudpen ensemble`: Monte Carlo over uncertain soil.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::{parse_count, parse_shard_arg, Report, Threads};

/// The flags of `mudpen ensemble`.
#[derive(Debug, clap::Args)]
pub struct EnsembleArgs {
    /// The ensemble scenario (see docs/ensemble.md).
    pub scenario: PathBuf,
    /// Number of samples (at least 1).
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count::<u64>)]
    pub samples: u64,
    /// Seed of every sample's stream.
    #[arg(long, value_name = "N", allow_negative_numbers = true, default_value = "1", value_parser = parse_count::<u64>)]
    pub seed: u64,
    #[command(flatten)]
    pub pool: Threads,
    /// Run only slice K of N (1-based, contiguous), for job arrays; combine with `merge`.
    #[arg(long, value_parser = parse_shard_arg)]
    pub shard: Option<(u64, u64)>,
    /// Continue a killed run in DIR without losing or duplicating samples; an unsharded run
    /// also grows to a larger --samples, keeping its rows.
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
    /// Start afresh in a DIR that holds samples of an earlier run, discarding them
    /// (without --resume or --force, such a DIR is refused).
    #[arg(long)]
    pub force: bool,
    /// Do not draw a progress bar.
    #[arg(long)]
    pub no_progress: bool,
    /// Output directory.
    #[arg(long, short, value_name = "DIR", default_value = "out/ensemble")]
    pub out: PathBuf,
    #[command(flatten)]
    pub report: Report,
}

impl EnsembleArgs {
    /// Runs the ensemble (or its shard), writes the files and prints the summary.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let opts = mudpen_io::ensemble::EnsembleOptions {
            samples: self.samples,
            seed: self.seed,
            threads: self.pool.threads,
            resume: self.resume,
            force: self.force,
            shard: self.shard,
            progress: !self.no_progress,
        };
        let report = mudpen_io::ensemble::ensemble_command(&self.scenario, &self.out, &opts)?;
        writeln!(stdout, "{report}")?;
        Ok(ExitCode::SUCCESS)
    }
}
