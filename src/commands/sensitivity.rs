//! `mudpen sensitivity`: the local sensitivities of a stage's summary.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// Runs `mudpen sensitivity` and prints its report on `stdout`.
pub fn sensitivity(
    scenario: PathBuf,
    out: PathBuf,
    no_plots: bool,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let report = mudpen_io::sensitivity::sensitivity_command(
        &scenario,
        &out,
        &mudpen_io::sensitivity::SensitivityOptions {
            plots: !no_plots,
            ..Default::default()
        },
    )?;
    writeln!(stdout, "{report}")?;
    Ok(ExitCode::SUCCESS)
}
