//! `mudpen sensitivity`: normalised local sensitivities of a stage.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::{Report, Threads};

/// The flags of `mudpen sensitivity`.
#[derive(Debug, clap::Args)]
pub struct SensitivityArgs {
    /// The stage scenario (as for `run`).
    pub scenario: PathBuf,
    /// Output directory.
    #[arg(long, short, value_name = "DIR", default_value = "out/sensitivity")]
    pub out: PathBuf,
    /// Do not draw the tornado chart.
    #[arg(long)]
    pub no_plots: bool,
    #[command(flatten)]
    pub pool: Threads,
    #[command(flatten)]
    pub report: Report,
}

impl SensitivityArgs {
    /// Computes the sensitivities, writes the files and prints the table's summary.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let opts = mudpen_io::sensitivity::SensitivityOptions {
            plots: !self.no_plots,
            ..Default::default()
        };
        let (scenario, out) = (self.scenario, self.out);
        let report = self
            .pool
            .install(|| mudpen_io::sensitivity::sensitivity_command(&scenario, &out, &opts))?;
        writeln!(stdout, "{report}")?;
        Ok(ExitCode::SUCCESS)
    }
}
