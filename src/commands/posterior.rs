//! `mudpen posterior`: the posterior of the calibrated constants.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::{parse_count, Report, Threads};

/// The flags of `mudpen posterior`.
#[derive(Debug, clap::Args)]
pub struct PosteriorArgs {
    /// Posterior config, e.g. data/posterior.toml.
    pub config: PathBuf,
    /// Output directory.
    #[arg(long, short, value_name = "DIR", default_value = "out/posterior")]
    pub out: PathBuf,
    /// Seed (overrides the config's).
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count::<u64>)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub pool: Threads,
    /// Do not draw a progress bar.
    #[arg(long)]
    pub no_progress: bool,
    #[command(flatten)]
    pub report: Report,
}

impl PosteriorArgs {
    /// Samples the posterior, writes the files and prints the diagnostics.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let report = mudpen_io::posterior::posterior_command(
            &self.config,
            &self.out,
            &mudpen_io::posterior::PosteriorOptions {
                seed: self.seed,
                threads: self.pool.threads,
                progress: !self.no_progress,
            },
        )?;
        writeln!(stdout, "{report}\nwrote {}", self.out.display())?;
        Ok(ExitCode::SUCCESS)
    }
}
