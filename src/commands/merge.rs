//! `mudpen merge`: complete ensemble shards merged into one.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// Runs `mudpen merge` and prints its report on `stdout`.
pub fn merge(inputs: Vec<PathBuf>, out: PathBuf, stdout: &mut impl Write) -> Result<ExitCode> {
    let report = mudpen_io::ensemble::merge_command(&inputs, &out)?;
    writeln!(stdout, "{report}")?;
    Ok(ExitCode::SUCCESS)
}
