//! `mudpen job`: every wire of a lift under a surveyed hull.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::{Report, Threads};

/// The flags of `mudpen job`.
#[derive(Debug, clap::Args)]
pub struct JobArgs {
    /// The job file (see docs/job.md).
    pub job: PathBuf,
    /// Output directory.
    #[arg(long, short, value_name = "DIR", default_value = "out/job")]
    pub out: PathBuf,
    #[command(flatten)]
    pub pool: Threads,
    #[command(flatten)]
    pub report: Report,
}

impl JobArgs {
    /// Plans every wire, writes the files and prints a line per wire and the job's verdict;
    /// exit code 1 when a wire cannot be planned or two bores come too close.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let (_, json) = self
            .pool
            .install(|| mudpen_io::job::job_command(&self.job, &self.out))?;
        for w in &json.wires {
            let least = w
                .separations
                .iter()
                .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m))
                .map_or(String::new(), |s| {
                    format!(", {:.2} m from {}", s.distance_m, s.to)
                });
            writeln!(
                stdout,
                "{} (drilled {}): {}; {} stages, {:.2} m, clearance {:.3} m, binding {}{least}",
                w.name,
                w.drilled,
                if w.feasible { "feasible" } else { "infeasible" },
                w.stages,
                w.bore_length_m,
                w.clearance_min_m,
                w.binding_constraint,
            )?;
        }
        writeln!(stdout, "{}\nwrote {}", json.reason, self.out.display())?;
        Ok(super::verdict(json.feasible))
    }
}
