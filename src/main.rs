//! The `mudpen` command-line tool: a thin shell over the `mudpen_io` library.
//!
//! It parses flags, calls `commands` (one file per subcommand), prints the error chain (each piece of text once,
//! [`mudpen_io::app::error_report`]) and exits with code 2 on any error. A closed stdout (broken
//! pipe) is not an error.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod bar;
mod commands;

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
    Run {
        /// The scenario TOML file (see docs/scenario.md).
        scenario: PathBuf,
        /// Output directory (created if missing; files in it are replaced atomically).
        #[arg(long, short, value_name = "DIR", default_value = "out")]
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
    /// Runs every case of docs/model.md §10 and writes DIR/reproduction.json (one record per case
    /// and reported quantity, paper value or null), DIR/<study>/<case>/{trajectory.csv,
    /// summary.json, events.csv}, DIR/figures/fig05..fig17 SVGs like the paper's, and
    /// DIR/report.html: one self-contained page with the figures, the paper-vs-model table
    /// with relative errors, the fitted/predicted marks and the constant set used. Study F's
    /// published numbers are withheld: its records are predictions.
    Paper {
        /// Output directory.
        #[arg(long, short, value_name = "DIR", default_value = "out/paper")]
        out: PathBuf,
        /// Constants file (default: the shipped calibrated set, data/calibrated.toml).
        #[arg(long)]
        constants: Option<PathBuf>,
        /// Posterior sample (a `posterior` posterior.csv) for the 90 % bands of every record: the
        /// model band (the model value over the sample) and the predictive band (where a
        /// published number should fall: the model value plus the error model's σ and rounding)
        /// (default: the shipped data/posterior.csv, used with the shipped constants).
        #[arg(long, conflicts_with = "no_bands")]
        posterior: Option<PathBuf>,
        /// Leave out the model and predictive bands.
        #[arg(long)]
        no_bands: bool,
        /// Do not draw a progress bar.
        #[arg(long)]
        no_progress: bool,
    },
    /// Fit chosen constants to reference data with a seeded global optimiser.
    ///
    /// CONFIG names the start constants, the reference records (default: the paper's published
    /// Section IV numbers), the studies to fit, the parameters with their bounds, and the
    /// optimiser (seeded particle swarm, then a Nelder-Mead polish). Every evaluation runs the
    /// same stage simulator as everything else. Writes DIR/calibrated.toml (a constants file
    /// that `paper --constants` and scenarios' [constants] file = ... read), DIR/residuals.csv
    /// and DIR/calibration.json. The same seed gives the same constants on any thread count.
    Calibrate {
        /// Calibration config (see docs/calibration.md), e.g. data/calibration.toml.
        config: PathBuf,
        /// Output directory.
        #[arg(long, short, value_name = "DIR", default_value = "out/calibration")]
        out: PathBuf,
        /// Seed (overrides the config's).
        #[arg(long, allow_negative_numbers = true, value_parser = parse_count::<u64>)]
        seed: Option<u64>,
        /// Worker threads (default: one per core; results do not depend on it).
        #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count::<usize>)]
        threads: Option<usize>,
        /// Do not draw a progress bar.
        #[arg(long)]
        no_progress: bool,
    },
    /// Sample the constants consistent with the paper's numbers (Bayesian posterior, MCMC).
    ///
    /// CONFIG names a calibration config (its bounds are the priors, its studies the data;
    /// IV.B and IV.F are never fitted) and the constants the walkers start around, plus the
    /// sampler and the error model of the published numbers (see docs/calibration.md). Writes
    /// DIR/chain.csv and DIR/posterior.csv (the draws, and the kept sets that `paper
    /// --posterior` reads), DIR/identifiability.csv, DIR/correlations.csv, DIR/bands.csv
    /// (p05/p50/p95 of every quantity of every study A-F) and DIR/posterior.json (R-hat, ESS).
    /// The same seed gives the same sample on any thread count.
    Posterior {
        /// Posterior config, e.g. data/posterior.toml.
        config: PathBuf,
        /// Output directory.
        #[arg(long, short, default_value = "out/posterior")]
        out: PathBuf,
        /// Seed (overrides the config's).
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (default: one per core; results do not depend on it).
        #[arg(long)]
        threads: Option<usize>,
        /// Do not draw a progress bar.
        #[arg(long)]
        no_progress: bool,
    },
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
    Plan {
        /// The wreck scenario (see docs/wreck.md).
        wreck: PathBuf,
        /// Output directory.
        #[arg(long, short, value_name = "DIR", default_value = "out/plan")]
        out: PathBuf,
        /// Do not draw the SVG figures.
        #[arg(long)]
        no_plots: bool,
        /// Plan robustly: score candidate schedules by their open-loop success over N
        /// seabeds drawn from --ensemble's soil distributions (same seabeds for every
        /// candidate) and keep the most robust; plan.json gets its rate and the nominal
        /// optimum's, with Wilson 95 % intervals (docs/ensemble.md).
        #[arg(long, value_name = "N", requires = "ensemble")]
        robust: Option<u64>,
        /// A bore ensemble file whose [[ensemble.vary]] give the soil distributions of --robust.
        #[arg(long, value_name = "ENSEMBLE.toml")]
        ensemble: Option<PathBuf>,
        /// Seed of --robust's seabeds.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Normalised local sensitivities ∂ln y/∂ln p of a stage's outcomes.
    ///
    /// For every soil parameter of every layer, every nonzero model constant and the stage
    /// inputs: central finite differences in ln p (step 10⁻⁴, solver at rtol 10⁻¹⁰), with a
    /// Richardson error estimate per entry, and flags where a perturbation changes the
    /// stick/slip event sequence. Writes DIR/sensitivity.csv, DIR/sensitivity.json and
    /// DIR/tornado.svg.
    Sensitivity {
        /// The stage scenario (as for `run`).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long, short, value_name = "DIR", default_value = "out/sensitivity")]
        out: PathBuf,
        /// Do not draw the tornado chart.
        #[arg(long)]
        no_plots: bool,
    },
    /// Monte Carlo over uncertain soil: a stage's spread, or a bore's threading success rate.
    ///
    /// The ensemble file declares distributions (normal, lognormal, uniform, with bounds) per
    /// soil layer and for model constants, over a base stage scenario or a wreck with a
    /// schedule. Sample i draws from a stream derived from (seed, i) alone, so DIR/samples.csv
    /// is byte-identical on any thread count, after --resume, and after merging --shard
    /// slices. Writes DIR/samples.csv (streamed, constant memory), DIR/summary.json (mean, sd,
    /// quantiles; for a bore the open- and closed-loop success rates with Wilson 95 %
    /// intervals) and DIR/ensemble.json. See docs/ensemble.md.
    Ensemble {
        /// The ensemble scenario (see docs/ensemble.md).
        scenario: PathBuf,
        /// Number of samples (at least 1).
        #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count::<u64>)]
        samples: u64,
        /// Seed of every sample's stream.
        #[arg(long, allow_negative_numbers = true, default_value = "1", value_parser = parse_count::<u64>)]
        seed: u64,
        /// Worker threads (default: one per core; results do not depend on it).
        #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = parse_count::<usize>)]
        threads: Option<usize>,
        /// Run only slice K of N (1-based, contiguous), for job arrays; combine with `merge`.
        #[arg(long, value_parser = parse_shard_arg)]
        shard: Option<(u64, u64)>,
        /// Continue a killed run in DIR without losing or duplicating samples; an unsharded run
        /// also grows to a larger --samples, keeping its rows.
        #[arg(long, conflicts_with = "force")]
        resume: bool,
        /// Start afresh in a DIR that holds samples of an earlier run, discarding them
        /// (without --resume or --force, such a DIR is refused).
        #[arg(long)]
        force: bool,
        /// Do not draw a progress bar.
        #[arg(long)]
        no_progress: bool,
        /// Output directory.
        #[arg(long, short, value_name = "DIR", default_value = "out/ensemble")]
        out: PathBuf,
    },
    /// Merge the output directories of `ensemble --shard K/N` runs into the single run's
    /// outputs, byte for byte.
    Merge {
        /// The shards' output directories, in any order.
        inputs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long, short, value_name = "DIR")]
        out: PathBuf,
    },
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
    Replan {
        /// The wreck scenario.
        wreck: PathBuf,
        /// The stages executed so far.
        #[arg(long)]
        done: PathBuf,
        /// The survey stations measured so far.
        #[arg(long)]
        survey: PathBuf,
        /// The rest of the schedule in hand (schedule.csv's columns): kept if it still meets
        /// every constraint from the estimate, else repaired (same stages, re-solved
        /// lengths and toolface), and searched anew only if the repair fails.
        #[arg(long)]
        remainder: Option<PathBuf>,
        /// Output directory.
        #[arg(long, short, default_value = "out/replan")]
        out: PathBuf,
        /// Do not draw the SVG figures.
        #[arg(long)]
        no_plots: bool,
        /// Plan the rest on the nominal seabed instead of the one learnt from the executed
        /// stages.
        #[arg(long)]
        no_learning: bool,
        /// Aim the rest's exit within this share of the exit tolerance, in [0.05, 1]; when
        /// nothing meets it, the tolerance itself decides. A remainder in hand is kept only
        /// if it meets the margins: a plan's own schedule, whose steers use 97 % of the bend
        /// budget, is then repaired or re-planned (give 1 and 1 to keep it).
        #[arg(long, default_value_t = 0.6, value_parser = share)]
        exit_tolerance_share: f64,
        /// Keep the rest's bend windows within this share of the bend limit's curvature, in
        /// [0.05, 1]; when nothing meets it, the limit itself decides.
        #[arg(long, default_value_t = 0.9, value_parser = share)]
        bend_curvature_share: f64,
    },
    /// Replay a schedule through the simulator (no search).
    ///
    /// Same outputs as `plan`, with DIR/bore.json in place of plan.json. Replaying a plan's
    /// schedule.csv reproduces its path.csv. Exits 1 if the bore misses a constraint.
    Bore {
        /// The wreck scenario.
        wreck: PathBuf,
        /// The schedule (a `plan` schedule.csv, or your own in the same columns).
        #[arg(long)]
        schedule: PathBuf,
        /// Output directory.
        #[arg(long, short, value_name = "DIR", default_value = "out/bore")]
        out: PathBuf,
        /// Do not draw the SVG figures.
        #[arg(long)]
        no_plots: bool,
    },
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

/// A margin's share on the command line: a number in [0.05, 1].
fn share(text: &str) -> Result<f64, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("expected a number, got \"{text}\""))?;
    mudpen_core::planner::PlanMargins::check_share(v)
        .map(|()| v)
        .map_err(|expected| format!("{v} is not allowed: expected {expected}"))
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Runs a command (`commands`). `Ok(1)` is a valid answer that is not a success: no
/// feasible schedule.
fn dispatch(cli: Cli) -> anyhow::Result<ExitCode> {
    use commands as c;
    let mut stdout = std::io::stdout().lock();
    let o = &mut stdout;
    match cli.command {
        Command::Run {
            scenario,
            out,
            no_plots,
            quiet,
        } => c::run::run(scenario, out, no_plots, quiet, o),
        Command::Paper {
            out,
            constants,
            posterior,
            no_bands,
            no_progress,
        } => c::paper::paper(out, constants, posterior, no_bands, no_progress, o),
        Command::Calibrate {
            config,
            out,
            seed,
            threads,
            no_progress,
        } => c::calibrate::calibrate(config, out, seed, threads, no_progress, o),
        Command::Posterior {
            config,
            out,
            seed,
            threads,
            no_progress,
        } => c::posterior::posterior(config, out, seed, threads, no_progress, o),
        Command::Ensemble {
            scenario,
            samples,
            seed,
            threads,
            shard,
            resume,
            force,
            no_progress,
            out,
        } => c::ensemble::ensemble(
            &scenario,
            &out,
            &mudpen_io::ensemble::EnsembleOptions {
                samples,
                seed,
                threads,
                resume,
                force,
                shard,
                progress: !no_progress,
            },
            o,
        ),
        Command::Merge { inputs, out } => c::merge::merge(inputs, out, o),
        Command::Sensitivity {
            scenario,
            out,
            no_plots,
        } => c::sensitivity::sensitivity(scenario, out, no_plots, o),
        Command::Plan {
            wreck,
            out,
            no_plots,
            robust: Some(n),
            ensemble: Some(ens),
            seed,
        } => c::plan::robust_plan(wreck, out, no_plots, n, ens, seed, o),
        Command::Replan {
            wreck,
            done,
            survey,
            remainder,
            out,
            no_plots,
            no_learning,
            exit_tolerance_share,
            bend_curvature_share,
        } => c::replan::replan(
            wreck,
            done,
            survey,
            remainder,
            out,
            no_plots,
            no_learning,
            mudpen_core::planner::PlanMargins {
                exit_tolerance_share,
                bend_curvature_share,
            },
            o,
        ),
        Command::Plan {
            wreck,
            out,
            no_plots,
            ..
        } => c::plan::plan(wreck, out, no_plots, o),
        Command::Bore {
            wreck,
            schedule,
            out,
            no_plots,
        } => c::bore::bore(wreck, schedule, out, no_plots, o),
    }
}

/// A whole number ≥ 0 for a count flag. A negative value reaches here (the flags allow
/// negative numbers) so that the message says what is wrong with it, instead of clap's tip to
/// pass it after `--`.
fn parse_count<T: std::str::FromStr>(s: &str) -> Result<T, String> {
    let t = s.trim();
    if t.starts_with('-') {
        return Err(format!(
            "{s}: expected a whole number >= 0, not a negative one"
        ));
    }
    t.parse()
        .map_err(|_| format!("{s}: expected a whole number >= 0"))
}

fn parse_shard_arg(s: &str) -> Result<(u64, u64), String> {
    mudpen_io::ensemble::parse_shard(s).map_err(|e| e.to_string())
}
