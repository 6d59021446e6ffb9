//! `mudpen calibrate`: fits the constants to the paper's numbers.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// Runs `mudpen calibrate` and prints its report on `stdout`.
pub fn calibrate(
    config: PathBuf,
    out: PathBuf,
    seed: Option<u64>,
    threads: Option<usize>,
    no_progress: bool,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let r = mudpen_io::calibrate::calibrate_command(
        &config,
        &out,
        &mudpen_io::calibrate::CalibrateOptions {
            seed,
            threads,
            progress: !no_progress,
        },
    )?;
    writeln!(
        stdout,
        "calibrated (seed {}): cost {:.6}, rms relative error {:.2} %, {} evaluations\nwrote {}",
        r.seed,
        r.cost,
        100.0 * r.rms_rel_error,
        r.evaluations,
        out.display()
    )?;
    Ok(ExitCode::SUCCESS)
}
