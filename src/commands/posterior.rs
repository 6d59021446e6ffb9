//! `mudpen posterior`: the Bayesian posterior of the constants.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// Runs `mudpen posterior` and prints its report on `stdout`.
pub fn posterior(
    config: PathBuf,
    out: PathBuf,
    seed: Option<u64>,
    threads: Option<usize>,
    no_progress: bool,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let report = mudpen_io::posterior::posterior_command(
        &config,
        &out,
        &mudpen_io::posterior::PosteriorOptions {
            seed,
            threads,
            progress: !no_progress,
        },
    )?;
    writeln!(stdout, "{report}\nwrote {}", out.display())?;
    Ok(ExitCode::SUCCESS)
}
