//! The `mudpen` command-line tool: a thin shell over the `mudpen_io` library.
//!
//! It parses flags, calls `commands` (one file per subcommand), prints the error chain (each piece of text once,
//! [`mudpen_io::app::error_report`]) and exits with code 2 on any error. A closed stdout (broken
//! pipe) is not an error.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod bar;
mod commands;

use commands as c;

/// Simulator and planner for the steering of underwater mud-penetrators.
///
/// mudpen simulates the steering stage of a mud-penetrator drill bit pushed through seabed
/// soil with a slanted guiding plate (the model of docs/model.md: Rankine soil forces P1..P5, the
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
    Run(c::run::RunArgs),
    /// Reproduce the paper's Section IV (studies A-F) with one constant set.
    ///
    /// Runs every case of docs/model.md §10 and writes DIR/reproduction.json (one record per case
    /// and reported quantity, paper value or null), DIR/<study>/<case>/{trajectory.csv,
    /// summary.json, events.csv}, DIR/figures/fig05..fig17 SVGs like the paper's, and
    /// DIR/report.html: one self-contained page with the figures, the paper-vs-model table
    /// with relative errors, the fitted/predicted marks and the constant set used. Study F's
    /// published numbers are withheld: its records are predictions.
    Paper(c::paper::PaperArgs),
    /// Fit chosen constants to reference data with a seeded global optimiser.
    ///
    /// CONFIG names the start constants, the reference records (default: the paper's published
    /// Section IV numbers), the studies to fit, the parameters with their bounds, and the
    /// optimiser (seeded particle swarm, then a Nelder-Mead polish). Every evaluation runs the
    /// same stage simulator as everything else. Writes DIR/calibrated.toml (a constants file
    /// that `paper --constants` and scenarios' [constants] file = ... read), DIR/residuals.csv
    /// and DIR/calibration.json. The same seed gives the same constants on any thread count.
    Calibrate(c::calibrate::CalibrateArgs),
    /// Sample the constants consistent with the paper's numbers (Bayesian posterior, MCMC).
    ///
    /// CONFIG names a calibration config (its bounds are the priors, its studies the data;
    /// IV.B and IV.F are never fitted) and the constants the walkers start around, plus the
    /// sampler and the error model of the published numbers (see docs/calibration.md). Writes
    /// DIR/chain.csv and DIR/posterior.csv (the draws, and the kept sets that `paper
    /// --posterior` reads), DIR/identifiability.csv, DIR/correlations.csv, DIR/bands.csv
    /// (p05/p50/p95 of every quantity of every study A-F) and DIR/posterior.json (R-hat, ESS).
    /// The same seed gives the same sample on any thread count.
    Posterior(c::posterior::PosteriorArgs),
    /// Plan a stage-by-stage control programme that threads under a hull.
    ///
    /// Searches schedules of steer (toolface, propulsion) and drill (length) stages, simulated
    /// with the stage dynamics, for one that keeps the required clearance under the hull,
    /// stays within the bend radius and reaches the exit target; then the fewest stages and
    /// the shortest bore. Writes DIR/plan.json (feasible, reason with margins, measures),
    /// DIR/schedule.csv (the control programme), DIR/path.csv, DIR/survey.csv, DIR/hull.csv
    /// and DIR/plots/{profile,plan_view}.svg. See docs/wreck.md. Exits 0 with a feasible
    /// plan, 1 when none exists (the outputs then hold the best attempt and plan.json says
    /// why, with margins), and 2 on an error.
    Plan(c::plan::PlanArgs),
    /// Plan every wire of a lift under a surveyed hull, each clear of the bores before it.
    ///
    /// Reads a job file (the site, the separation between bores, the drilling order, and each
    /// wire's lift station, entry side, entry and exit offsets and overrides of the limits).
    /// Plans the wires in the drilling order, each keeping the separation from the bores
    /// planned before it, and measures every pair of bores. Writes DIR/job.json (each wire's
    /// verdict, margins, binding constraint and least separation to every other bore; the
    /// job's verdict), DIR/wires/NAME/ (each wire's `plan` outputs), DIR/plots/plan_view.svg
    /// and the 3D view of every bore (DIR/view.html, DIR/scene.glb). See docs/job.md. Exits 0
    /// when every wire is planned, 1 when one is not, and 2 on an error.
    Job(c::job::JobArgs),
    /// Normalised local sensitivities ∂ln y/∂ln p of a stage's outcomes.
    ///
    /// For every soil parameter of every layer, every nonzero model constant and the stage
    /// inputs: central finite differences in ln p (step 10⁻⁴, solver at rtol 10⁻¹⁰), with a
    /// Richardson error estimate per entry, and flags where a perturbation changes the
    /// stick/slip event sequence. Writes DIR/sensitivity.csv, DIR/sensitivity.json and
    /// DIR/tornado.svg.
    Sensitivity(c::sensitivity::SensitivityArgs),
    /// Monte Carlo over uncertain soil: a stage's spread, or a bore's threading success rate.
    ///
    /// The ensemble file declares distributions (normal, lognormal, uniform, with bounds) per
    /// soil layer and for model constants, over a base stage scenario or a wreck with a
    /// schedule. Sample i draws from a stream derived from (seed, i) alone, so DIR/samples.csv
    /// is byte-identical on any thread count, after --resume, and after merging --shard
    /// slices. Writes DIR/samples.csv (streamed, constant memory), DIR/summary.json (mean, sd,
    /// quantiles; for a bore the open- and closed-loop success rates with Wilson 95 %
    /// intervals) and DIR/ensemble.json. See docs/ensemble.md.
    Ensemble(c::ensemble::EnsembleArgs),
    /// Merge the output directories of `ensemble --shard K/N` runs into the single run's
    /// outputs, byte for byte.
    ///
    /// Give every shard's DIR, in any order: together they must cover 1..N exactly once, with
    /// the same ensemble file, seed and sample count (ensemble.json says so; a gap, an overlap
    /// or a mismatch is refused with exit code 2 and nothing written). Writes DIR/samples.csv
    /// (the shards' rows in sample order), DIR/summary.json and DIR/ensemble.json, identical to
    /// one unsharded run's. See docs/ensemble.md.
    Merge(c::merge::MergeArgs),
    /// What to do next on a job in progress: estimate the bit from the surveys, update the
    /// seabed, re-plan the rest.
    ///
    /// Reads the stages executed so far (done.csv, in schedule.csv's columns) and the survey
    /// stations measured so far (survey.csv: md_m, inc_deg, azi_deg). Refuses, with exit code
    /// 2, surveys that contradict the executed stages (MD going backwards, a turn beyond the
    /// survey tool's noise). Writes DIR/pose.json (the estimated pose with its standard
    /// deviations, the updated seabed with intervals), DIR/schedule.csv and DIR/plan.json (the
    /// re-planned remainder), DIR/path.csv and DIR/plots (the bore so far and the rest), and
    /// prints the next stage's command on one line. Exits 1 if no feasible remainder exists.
    Replan(c::replan::ReplanArgs),
    /// Replay a schedule through the simulator (no search).
    ///
    /// Same outputs as `plan`, with DIR/bore.json in place of plan.json. Replaying a plan's
    /// schedule.csv reproduces its path.csv. Exits 1 if the bore misses a constraint.
    Bore(c::bore::BoreArgs),
}

impl Command {
    /// The command's `-q/--quiet`.
    fn quiet(&self) -> bool {
        match self {
            Command::Run(a) => a.report.quiet,
            Command::Paper(a) => a.report.quiet,
            Command::Calibrate(a) => a.report.quiet,
            Command::Posterior(a) => a.report.quiet,
            Command::Plan(a) => a.report.quiet,
            Command::Job(a) => a.report.quiet,
            Command::Sensitivity(a) => a.report.quiet,
            Command::Ensemble(a) => a.report.quiet,
            Command::Merge(a) => a.report.quiet,
            Command::Replan(a) => a.report.quiet,
            Command::Bore(a) => a.report.quiet,
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    bar::install();
    match dispatch(cli) {
        Ok(code) => code,
        Err(err) => {
            if is_broken_pipe(&err) {
                return ExitCode::SUCCESS;
            }
            eprintln!("error: {}", mudpen_io::app::error_report(&err));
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

/// Runs a command (`commands`), its report on stdout unless `--quiet`. `Ok(1)` is a valid
/// answer that is not a success: no feasible schedule.
fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    let mut stdout = std::io::stdout().lock();
    let mut sink = std::io::sink();
    let o: &mut dyn std::io::Write = if cli.command.quiet() {
        &mut sink
    } else {
        &mut stdout
    };
    match cli.command {
        Command::Run(a) => a.run(o),
        Command::Paper(a) => a.run(o),
        Command::Calibrate(a) => a.run(o),
        Command::Posterior(a) => a.run(o),
        Command::Plan(a) => a.run(o),
        Command::Job(a) => a.run(o),
        Command::Sensitivity(a) => a.run(o),
        Command::Ensemble(a) => a.run(o),
        Command::Merge(a) => a.run(o),
        Command::Replan(a) => a.run(o),
        Command::Bore(a) => a.run(o),
    }
}
