//! `mudpen bore`: a schedule replayed through the simulator.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::{print_bore, Report};

/// The flags of `mudpen bore`.
#[derive(Debug, clap::Args)]
pub struct BoreArgs {
    /// The wreck scenario, or a wire file under a surveyed site (docs/site.md).
    pub wreck: PathBuf,
    /// The schedule (a `plan` schedule.csv, or your own in the same columns).
    #[arg(long)]
    pub schedule: PathBuf,
    /// Output directory.
    #[arg(long, short, value_name = "DIR", default_value = "out/bore")]
    pub out: PathBuf,
    /// Do not draw the SVG figures.
    #[arg(long)]
    pub no_plots: bool,
    #[command(flatten)]
    pub report: Report,
}

impl BoreArgs {
    /// Replays the schedule, writes the files and prints the verdict; exit code 1 when the
    /// bore misses a constraint.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let is_wire =
            std::fs::read_to_string(&self.wreck).is_ok_and(|t| mudpen_io::site::is_wire_toml(&t));
        if is_wire {
            let (_, json) =
                mudpen_io::site::files::bore_wire_command(&self.wreck, &self.schedule, &self.out)?;
            print_bore(
                stdout,
                json.feasible,
                &json.reason,
                json.stages,
                json.bore_length_m,
                &self.out,
            )?;
            return Ok(super::verdict(json.feasible));
        }
        let b = mudpen_io::wreck::bore_command(
            &self.wreck,
            &self.schedule,
            &self.out,
            &mudpen_io::wreck::PlanOptions {
                plots: !self.no_plots,
            },
        )?
        .report;
        print_bore(
            stdout,
            b.feasible,
            &b.reason,
            b.schedule.len(),
            b.bore_length_m,
            &self.out,
        )?;
        Ok(super::verdict(b.feasible))
    }
}
