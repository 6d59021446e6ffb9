//! `mudpen calibrate`: seeded fitting of constants.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::{parse_count, Report, Threads};

/// The flags of `mudpen calibrate`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// Calibration config (see docs/calibration.md), e.g. data/calibration.toml.
    pub config: PathBuf,
    /// Output directory.
    #[arg(long, short, value_name = "DIR", default_value = "out/calibration")]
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

impl CalibrateArgs {
    /// Fits the constants, writes the files and prints the fit's cost.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let r = mudpen_io::calibrate::calibrate_command(
            &self.config,
            &self.out,
            &mudpen_io::calibrate::CalibrateOptions {
                seed: self.seed,
                threads: self.pool.threads,
                progress: !self.no_progress,
            },
        )?;
        writeln!(
            stdout,
            "calibrated (seed {}): cost {:.6}, rms relative error {:.2} %, {} evaluations\nwrote {}",
            r.seed,
            r.cost,
            100.0 * r.rms_rel_error,
            r.evaluations,
            self.out.display()
        )?;
        Ok(ExitCode::SUCCESS)
    }
}
