//! `mudpen paper`: the paper's Section IV studies and the report.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// Runs `mudpen paper` and prints its report on `stdout`.
pub fn paper(
    out: PathBuf,
    constants: Option<PathBuf>,
    posterior: Option<PathBuf>,
    no_bands: bool,
    no_progress: bool,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let bands = match (posterior, no_bands) {
        (_, true) => mudpen_io::posterior::BandSource::Off,
        (Some(file), false) => mudpen_io::posterior::BandSource::File(file),
        (None, false) => mudpen_io::posterior::BandSource::Auto,
    };
    let report = mudpen_io::paper::paper_command_with_bands(
        &out,
        &mudpen_io::paper::PaperOptions {
            constants,
            progress: !no_progress,
        },
        &bands,
    )?;
    writeln!(stdout, "{report}")?;
    Ok(ExitCode::SUCCESS)
}
