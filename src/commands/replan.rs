//! `mudpen replan`: the rest of a job re-planned from its survey.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::{share, Report, Threads};

/// The flags of `mudpen replan`.
#[derive(Debug, clap::Args)]
pub struct ReplanArgs {
    /// The wreck scenario, or a wire file under a surveyed site (docs/site.md; the survey's
    /// azimuths from north in the site frame).
    pub wreck: PathBuf,
    /// The stages executed so far.
    #[arg(long)]
    pub done: PathBuf,
    /// The survey stations measured so far.
    #[arg(long)]
    pub survey: PathBuf,
    /// The rest of the schedule in hand (schedule.csv's columns): kept if it still meets
    /// every constraint from the estimate, else repaired (same stages, re-solved
    /// lengths and toolface), and searched anew only if the repair fails.
    #[arg(long)]
    pub remainder: Option<PathBuf>,
    /// Output directory.
    #[arg(long, short, value_name = "DIR", default_value = "out/replan")]
    pub out: PathBuf,
    /// Do not draw the SVG figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Plan the rest on the nominal seabed instead of the one learnt from the executed
    /// stages.
    #[arg(long)]
    pub no_learning: bool,
    /// Aim the rest's exit within this share of the exit tolerance, in [0.05, 1]; when
    /// nothing meets it, the tolerance itself decides. A remainder in hand is kept only
    /// if it meets the margins: a plan's own schedule, whose steers use 97 % of the bend
    /// budget, is then repaired or re-planned (give 1 and 1 to keep it).
    #[arg(long, default_value_t = 0.6, value_parser = share)]
    pub exit_tolerance_share: f64,
    /// Keep the rest's bend windows within this share of the bend limit's curvature, in
    /// [0.05, 1]; when nothing meets it, the limit itself decides.
    #[arg(long, default_value_t = 0.9, value_parser = share)]
    pub bend_curvature_share: f64,
    #[command(flatten)]
    pub pool: Threads,
    #[command(flatten)]
    pub report: Report,
}

impl ReplanArgs {
    /// Estimates the bit, re-plans the rest, writes the files and prints the next command;
    /// exit code 1 when no feasible remainder exists.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let r = self.pool.install(|| {
            mudpen_io::replan::replan_command(
                &self.wreck,
                &self.done,
                &self.survey,
                self.remainder.as_deref(),
                &self.out,
                &mudpen_io::replan::ReplanOptions {
                    plots: !self.no_plots,
                    learning: (!self.no_learning).then(Default::default),
                    margins: mudpen_core::planner::PlanMargins {
                        exit_tolerance_share: self.exit_tolerance_share,
                        bend_curvature_share: self.bend_curvature_share,
                    },
                    ..Default::default()
                },
            )
        })?;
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
            self.out.display()
        )?;
        Ok(super::verdict(r.remainder.feasible))
    }
}
