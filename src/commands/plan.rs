//! `mudpen plan`: a schedule under a wreck, nominal or robust over an ensemble.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::print_bore;

/// Runs `mudpen plan` (the nominal plan) and prints its verdict on `stdout`; exit code 1 when
/// no feasible schedule was found.
pub fn plan(
    wreck: PathBuf,
    out: PathBuf,
    no_plots: bool,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let p = mudpen_io::wreck::plan_command(
        &wreck,
        &out,
        &mudpen_io::wreck::PlanOptions { plots: !no_plots },
    )?
    .plan;
    print_bore(
        stdout,
        p.report.feasible,
        &p.report.reason,
        p.report.schedule.len(),
        p.report.bore_length_m,
        &out,
    )?;
    if !p.report.feasible {
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `mudpen plan --robust N --ensemble FILE` and prints its verdict on `stdout`; exit code
/// 1 when no feasible schedule was found.
pub fn robust_plan(
    wreck: PathBuf,
    out: PathBuf,
    no_plots: bool,
    n: u64,
    ens: PathBuf,
    seed: u64,
    stdout: &mut impl Write,
) -> Result<ExitCode> {
    let r = mudpen_io::ensemble::robust::robust_plan_command(
        &wreck,
        &ens,
        &mudpen_io::ensemble::robust::RobustSettings::new(n, seed),
        &out,
        !no_plots,
    )?;
    let (c, s) = r.robust.chosen();
    let (lo, hi) = s.ci95();
    let (lo0, hi0) = r.robust.scored[0].1.ci95();
    writeln!(
        stdout,
        "robust plan ({}): open-loop success {} of {} ({:.3}, 95 % CI {lo:.3}-{hi:.3}); nominal optimum {} of {} (95 % CI {lo0:.3}-{hi0:.3})",
        c.label,
        s.successes,
        s.evaluated,
        s.rate().unwrap_or(f64::NAN),
        r.robust.scored[0].1.successes,
        r.robust.scored[0].1.evaluated,
    )?;
    print_bore(
        stdout,
        r.report.feasible,
        &r.report.reason,
        r.report.schedule.len(),
        r.report.bore_length_m,
        &out,
    )?;
    if !r.report.feasible {
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
