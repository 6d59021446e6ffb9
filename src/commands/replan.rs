//! `mudpen replan`: the rest of a job re-planned from its survey.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

/// Runs `mudpen replan` and prints its report on `stdout`.
#[allow(clippy::too_many_arguments)] // one per flag of the subcommand
pub fn replan(
    wreck: PathBuf,
    done: PathBuf,
    survey: PathBuf,
    remainder: Option<PathBuf>,
    out: PathBuf,
    no_plots: bool,
    no_learning: bool,
    margins: mudpen_core::planner::PlanMargins,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let r = mudpen_io::replan::replan_command(
        &wreck,
        &done,
        &survey,
        remainder.as_deref(),
        &out,
        &mudpen_io::replan::ReplanOptions {
            plots: !no_plots,
            learning: (!no_learning).then(Default::default),
            margins,
            ..Default::default()
        },
    )?;
    let sd = r.estimate.position_sd_m();
    writeln!(
        stdout,
        "{}\nestimated bit at MD {:.2} m: north {:.3} ± {:.3} m, east {:.3} ± {:.3} m, TVD {:.3} ± {:.3} m (1 sd)\n{}: {} stages left planned{}\nwrote {}",
        r.next_command,
        r.estimate.md_m,
        r.estimate.position_m.x,
        sd[0],
        r.estimate.position_m.y,
        sd[1],
        r.estimate.position_m.z,
        sd[2],
        if r.remainder.feasible { "feasible" } else { "infeasible" },
        r.remainder.schedule.len(),
        match r.remainder_in_hand {
            Some("kept") => " (the remainder in hand, kept)",
            Some("repaired") => " (the remainder in hand, repaired)",
            Some(_) => " (the remainder in hand failed and could not be repaired: searched)",
            None => "",
        },
        out.display()
    )?;
    if !r.remainder.feasible {
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
