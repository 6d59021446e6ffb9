//! The `mudpen` command-line tool: a thin shell over the `mudpen` library.
//!
//! It parses flags, calls [`mudpen::app`], prints the error chain and exits with code 2 on
//! any error. A closed stdout (broken pipe) is not an error.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Simulator and planner for the steering of underwater mud-penetrators.
///
/// mudpen simulates the steering stage of a mud-penetrator drill bit pushed through seabed
/// soil with a slanted guiding plate (the model of MODEL.md: Rankine soil forces P1..P5, the
/// drill-pipe torque, Newton-Euler dynamics and passive stick/slip soil). Scenarios are TOML
/// files (see docs/scenario.md); outputs are CSV, JSON and SVG.
#[derive(Debug, Parser)]
#[command(name = "mudpen", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate one steering stage of a scenario file.
    ///
    /// Writes DIR/trajectory.csv (one row per output time and per event), DIR/events.csv,
    /// DIR/summary.json (final position and deflection, maxima, stop times, solver counts) and
    /// DIR/plots/*.svg (path with bit poses, deflection, angular velocity, speeds, resistances,
    /// pipe torque). The scenario is validated before anything is written: a rejected scenario
    /// exits with code 2 and leaves no files.
    Run {
        /// The scenario TOML file (see docs/scenario.md).
        scenario: PathBuf,
        /// Output directory (created if missing; files in it are replaced atomically).
        #[arg(long, short, default_value = "out")]
        out: PathBuf,
        /// Do not draw the SVG figures.
        #[arg(long)]
        no_plots: bool,
        /// Print nothing on success.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Reproduce the paper's Section IV (studies A-F) with one constant set.
    ///
    /// Runs every case of MODEL.md §10 and writes DIR/reproduction.json (one record per case
    /// and reported quantity, paper value or null), DIR/<study>/<case>/{trajectory.csv,
    /// summary.json, events.csv}, DIR/figures/fig05..fig17 SVGs like the paper's, and
    /// DIR/report.html: one self-contained page with the figures, the paper-vs-model table
    /// with relative errors, the fitted/predicted marks and the constant set used. Study F's
    /// published numbers are withheld: its records are predictions.
    Paper {
        /// Output directory.
        #[arg(long, short, default_value = "out/paper")]
        out: PathBuf,
        /// Constants file (default: the shipped calibrated set, data/calibrated.toml).
        #[arg(long)]
        constants: Option<PathBuf>,
        /// Do not draw a progress bar.
        #[arg(long)]
        no_progress: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            if is_broken_pipe(&err) {
                return ExitCode::SUCCESS;
            }
            eprintln!("error: {err:#}");
            ExitCode::from(2)
        }
    }
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn dispatch(cli: Cli) -> anyhow::Result<()> {
    let mut stdout = std::io::stdout().lock();
    match cli.command {
        Command::Run {
            scenario,
            out,
            no_plots,
            quiet,
        } => {
            let report = mudpen::app::run_command(
                &scenario,
                &out,
                mudpen::app::RunOptions { plots: !no_plots },
            )?;
            if !quiet {
                let s = &report.run.summary;
                writeln!(
                    stdout,
                    "{}: deflection {:.3} deg, translation {:.4} m, x {:.4} m, z {:.4} m; {} at t = {:.4} s \
                     ({} steps, {} RHS evaluations, {} events)\nwrote {}",
                    report.scenario.title.as_deref().unwrap_or_else(|| scenario.to_str().unwrap_or("scenario")),
                    s.theta_final_deg,
                    s.s_final_m,
                    s.x_final_m,
                    s.z_final_m,
                    s.end_reason,
                    s.t_end_s,
                    s.solver.steps,
                    s.solver.rhs_evals,
                    s.solver.events,
                    out.display()
                )?;
            }
        }
        Command::Paper {
            out,
            constants,
            no_progress,
        } => {
            let report = mudpen::paper::paper_command(
                &out,
                &mudpen::paper::PaperOptions {
                    constants,
                    progress: !no_progress,
                },
            )?;
            writeln!(stdout, "{report}")?;
        }
    }
    Ok(())
}
