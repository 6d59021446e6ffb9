//! `mudpen ensemble`: a Monte Carlo ensemble of a stage or a bore.

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;

use mudpen_io::ensemble::EnsembleOptions;

/// Runs `mudpen ensemble` and prints its report on `stdout`.
pub fn ensemble(
    scenario: &Path,
    out: &Path,
    opts: &EnsembleOptions,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let report = mudpen_io::ensemble::ensemble_command(scenario, out, opts)?;
    writeln!(stdout, "{report}")?;
    Ok(ExitCode::SUCCESS)
}
