//! `mudpen run`: one steering stage of a scenario file, and its one-line report.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// Runs `mudpen run` and prints its report on `stdout`.
pub fn run(
    scenario: PathBuf,
    out: PathBuf,
    no_plots: bool,
    quiet: bool,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let report = mudpen_io::app::run_command(
        &scenario,
        &out,
        mudpen_io::app::RunOptions { plots: !no_plots },
    )?;
    if !quiet {
        let s = &report.run.summary;
        writeln!(
            stdout,
            "{}: deflection {:.3} deg, translation {:.4} m, x {:.4} m, z {:.4} m; {} at t = {:.4} s \
             ({} steps, {} RHS evaluations, {} events)\nwrote {}",
            report.scenario.title.as_deref().unwrap_or_else(|| scenario.to_str().unwrap_or("scenario")),
            s.theta_final_deg(),
            s.s_final_m,
            s.x_final_m,
            s.z_final_m,
            s.end_reason.label(),
            s.t_end_s,
            s.solver.steps,
            s.solver.rhs_evals,
            s.solver.events,
            out.display()
        )?;
    }
    Ok(ExitCode::SUCCESS)
}
