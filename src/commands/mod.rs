//! The subcommands of the `mudpen` tool, one file each: each runs its command through the
//! library and prints its report. `src/main.rs` only parses the flags and calls these.
//!
//! Each returns the process exit code of a command that ran: success, or 1 for a valid answer
//! that is not a success (no feasible schedule). Errors are returned to `main`, which prints
//! them and exits with code 2.

use std::io::Write;

pub mod bore;
pub mod calibrate;
pub mod ensemble;
pub mod merge;
pub mod paper;
pub mod plan;
pub mod posterior;
pub mod replan;
pub mod run;
pub mod sensitivity;

/// Prints a plan's or a replay's verdict once: `feasible: N stages, bore length L m`, then the
/// reason's margins without repeating the verdict and the stage count it starts with.
pub(crate) fn print_bore(
    out: &mut impl Write,
    feasible: bool,
    reason: &str,
    stages: usize,
    length_m: f64,
    dir: &std::path::Path,
) -> std::io::Result<()> {
    let verdict = if feasible { "feasible" } else { "infeasible" };
    let detail = reason
        .strip_prefix(verdict)
        .and_then(|r| r.strip_prefix(':'))
        .map(str::trim_start)
        .unwrap_or(reason);
    let detail = detail
        .strip_prefix(&format!("{stages} stages"))
        .map(|r| r.trim_start_matches([',', ';', ' ']))
        .unwrap_or(detail);
    writeln!(
        out,
        "{verdict}: {stages} stages, bore length {length_m:.2} m\n{detail}\nwrote {}",
        dir.display()
    )
}
