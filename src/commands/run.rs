//! `mudpen run`: one steering stage.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::Report;

/// The flags of `mudpen run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The scenario TOML file (see docs/scenario.md).
    pub scenario: PathBuf,
    /// Output directory (created if missing; files in it are replaced atomically).
    #[arg(long, short, value_name = "DIR", default_value = "out")]
    pub out: PathBuf,
    /// Do not draw the SVG figures.
    #[arg(long)]
    pub no_plots: bool,
    #[command(flatten)]
    pub report: Report,
}

impl RunArgs {
    /// Simulates the stage, writes its files and prints its summary line.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let report = mudpen_io::app::run_command(
            &self.scenario,
            &self.out,
            mudpen_io::app::RunOptions {
                plots: !self.no_plots,
            },
        )?;
        let s = &report.run.summary;
        writeln!(
            stdout,
            "{}: deflection {:.3} deg, translation {:.4} m, x {:.4} m, z {:.4} m; {} at t = {:.4} s \
             ({} steps, {} RHS evaluations, {} events)\nwrote {}",
            report
                .scenario
                .title
                .as_deref()
                .unwrap_or_else(|| self.scenario.to_str().unwrap_or("scenario")),
            s.theta_final_deg(),
            s.s_final_m,
            s.x_final_m,
            s.z_final_m,
            s.end_reason.label(),
            s.t_end_s,
            s.solver.steps,
            s.solver.rhs_evals,
            s.solver.events,
            self.out.display()
        )?;
        Ok(ExitCode::SUCCESS)
    }
}
