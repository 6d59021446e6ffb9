//! The subcommands of the `mudpen` tool, one file each: each holds its flags as a
//! `clap::Args` struct, converts them into the library's options, runs the command through
//! the library and prints its report. `src/main.rs` only parses and dispatches.
//!
//! One convention for every command: `--out <DIR>` with a default, `-q/--quiet` ([`Report`]),
//! `--threads <N>` wherever the work is parallel (given to the library, or as a rayon pool,
//! [`Threads`]), `--no-progress` wherever there is progress to draw.
//!
//! Each returns the process exit code of a command that ran: success, or 1 for a valid answer
//! that is not a success (no feasible schedule). Errors are returned to `main`, which prints
//! them and exits with code 2.

use std::io::Write;
use std::process::ExitCode;

pub mod bore;
pub mod calibrate;
pub mod ensemble;
pub mod job;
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
    out: &mut dyn Write,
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

/// What a command prints: every command has `-q/--quiet`.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct Report {
    /// Print nothing on success (errors still go to stderr).
    #[arg(long, short)]
    pub quiet: bool,
}

/// `--threads <N>` of a command whose library call has no thread option: it runs in a rayon
/// pool of that size.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct Threads {
    /// Worker threads (default: one per core; results do not depend on it).
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count::<usize>)]
    pub threads: Option<usize>,
}

impl Threads {
    /// Runs `f` in a pool of the requested size (the global pool without `--threads`).
    pub fn install<T>(self, f: impl FnOnce() -> anyhow::Result<T> + Send) -> anyhow::Result<T>
    where
        T: Send,
    {
        match self.threads {
            None => f(),
            Some(n) => rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| anyhow::anyhow!("building a pool of {n} threads: {e}"))?
                .install(f),
        }
    }
}

/// The exit code of a verdict: success, or 1 for a valid answer that is not a success.
pub(crate) fn verdict(feasible: bool) -> ExitCode {
    if feasible {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// A margin's share on the command line: a number in [0.05, 1].
pub(crate) fn share(text: &str) -> Result<f64, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("expected a number, got \"{text}\""))?;
    mudpen_core::planner::PlanMargins::check_share(v)
        .map(|()| v)
        .map_err(|expected| format!("{v} is not allowed: expected {expected}"))
}

/// A whole number ≥ 0 for a count flag. A negative value reaches here (the flags allow
/// negative numbers) so that the message says what is wrong with it, instead of clap's tip to
/// pass it after `--`.
pub(crate) fn parse_count<T: std::str::FromStr>(s: &str) -> Result<T, String> {
    let t = s.trim();
    if t.starts_with('-') {
        return Err(format!(
            "{s}: expected a whole number >= 0, not a negative one"
        ));
    }
    t.parse()
        .map_err(|_| format!("{s}: expected a whole number >= 0"))
}

pub(crate) fn parse_shard_arg(s: &str) -> Result<(u64, u64), String> {
    mudpen_io::ensemble::parse_shard(s).map_err(|e| e.to_string())
}
