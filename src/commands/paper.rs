//! `mudpen paper`: the reproduction of the paper's Section IV.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::{Report, Threads};

/// The flags of `mudpen paper`.
#[derive(Debug, clap::Args)]
pub struct PaperArgs {
    /// Output directory.
    #[arg(long, short, value_name = "DIR", default_value = "out/paper")]
    pub out: PathBuf,
    /// Constants file (default: the shipped calibrated set, data/calibrated.toml).
    #[arg(long)]
    pub constants: Option<PathBuf>,
    /// Posterior sample (a `posterior` posterior.csv) for the 90 % bands of every record: the
    /// model band (the model value over the sample) and the predictive band (where a
    /// published number should fall: the model value plus the error model's σ and rounding)
    /// (default: the shipped data/posterior.csv, used with the shipped constants).
    #[arg(long, conflicts_with = "no_bands")]
    pub posterior: Option<PathBuf>,
    /// Leave out the model and predictive bands.
    #[arg(long)]
    pub no_bands: bool,
    /// Do not draw a progress bar.
    #[arg(long)]
    pub no_progress: bool,
    #[command(flatten)]
    pub pool: Threads,
    #[command(flatten)]
    pub report: Report,
}

impl PaperArgs {
    /// Runs every study, writes the files and the report, and prints the summary.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let bands = match (self.posterior, self.no_bands) {
            (_, true) => mudpen_io::posterior::BandSource::Off,
            (Some(file), false) => mudpen_io::posterior::BandSource::File(file),
            (None, false) => mudpen_io::posterior::BandSource::Auto,
        };
        let opts = mudpen_io::paper::PaperOptions {
            constants: self.constants,
            progress: !self.no_progress,
        };
        let out = self.out;
        let report = self
            .pool
            .install(|| mudpen_io::paper::paper_command_with_bands(&out, &opts, &bands))?;
        writeln!(stdout, "{report}")?;
        Ok(ExitCode::SUCCESS)
    }
}
