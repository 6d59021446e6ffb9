//! `mudpen bore`: a schedule replayed under a wreck, and its verdict.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::print_bore;

/// Runs `mudpen bore` and prints its report on `stdout`.
pub fn bore(
    wreck: PathBuf,
    schedule: PathBuf,
    out: PathBuf,
    no_plots: bool,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let b = mudpen_io::wreck::bore_command(
        &wreck,
        &schedule,
        &out,
        &mudpen_io::wreck::PlanOptions { plots: !no_plots },
    )?
    .report;
    print_bore(
        stdout,
        b.feasible,
        &b.reason,
        b.schedule.len(),
        b.bore_length_m,
        &out,
    )?;
    if !b.feasible {
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
