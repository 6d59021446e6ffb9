//! `mudpen merge`: shards of an ensemble into the single run's outputs.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::Report;

/// The flags of `mudpen merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shards' output directories, in any order.
    #[arg(required = true, value_name = "SHARD_DIR")]
    pub inputs: Vec<PathBuf>,
    /// Output directory (created if missing; files in it are replaced atomically).
    #[arg(long, short, value_name = "DIR", default_value = "out/merged")]
    pub out: PathBuf,
    #[command(flatten)]
    pub report: Report,
}

impl MergeArgs {
    /// Merges the shards, writes the files and prints the summary.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let report = mudpen_io::ensemble::merge_command(&self.inputs, &self.out)?;
        writeln!(stdout, "{report}")?;
        Ok(ExitCode::SUCCESS)
    }
}
