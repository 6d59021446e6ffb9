//! `mudpen ensemble`: a Monte Carlo ensemble of a stage or a bore.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// Runs `mudpen ensemble` and prints its report on `stdout`.
#[allow(clippy::too_many_arguments)]
pub fn ensemble(
    scenario: PathBuf,
    samples: u64,
    seed: u64,
    threads: Option<usize>,
    shard: Option<(u64, u64)>,
    resume: bool,
    no_progress: bool,
    out: PathBuf,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let report = crate::ensemble::ensemble_command(
        &scenario,
        &out,
        &crate::ensemble::EnsembleOptions {
            samples,
            seed,
            threads,
            resume,
            shard,
            progress: !no_progress,
        },
    )?;
    writeln!(stdout, "{report}")?;
    Ok(ExitCode::SUCCESS)
}
