//! `mudpen plan`: a schedule under a wreck, nominal or robust over an ensemble.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::{print_bore, Report, Threads};

/// The flags of `mudpen plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// The wreck scenario (see docs/wreck.md), or a wire file under a surveyed site (a
    /// top-level `site = "site.toml"`; see docs/site.md).
    pub wreck: PathBuf,
    /// Output directory.
    #[arg(long, short, value_name = "DIR", default_value = "out/plan")]
    pub out: PathBuf,
    /// Do not draw the SVG figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Plan robustly: score candidate schedules by their open-loop success over N
    /// seabeds drawn from --ensemble's soil distributions (same seabeds for every
    /// candidate) and keep the most robust; plan.json gets its rate and the nominal
    /// optimum's, with Wilson 95 % intervals (docs/ensemble.md). A wire file's candidates
    /// are judged in 3D under its site.
    #[arg(long, value_name = "N", requires = "ensemble")]
    pub robust: Option<u64>,
    /// A bore ensemble file whose [[ensemble.vary]] give the soil distributions of --robust.
    #[arg(long, value_name = "ENSEMBLE.toml")]
    pub ensemble: Option<PathBuf>,
    /// Seed of --robust's seabeds.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub pool: Threads,
    #[command(flatten)]
    pub report: Report,
}

impl PlanArgs {
    /// Plans (nominally, or robustly with `--robust`), writes the files and prints the
    /// verdict; exit code 1 when no feasible schedule was found.
    pub fn run(self, stdout: &mut dyn Write) -> Result<ExitCode> {
        let plots = !self.no_plots;
        let (wreck, out) = (&self.wreck, &self.out);
        let is_wire =
            std::fs::read_to_string(wreck).is_ok_and(|t| mudpen_io::site::is_wire_toml(&t));
        if is_wire && self.robust.is_none() {
            let (_, json) = self
                .pool
                .install(|| mudpen_io::site::files::plan_wire_command(wreck, out))?;
            print_bore(
                stdout,
                json.feasible,
                &json.reason,
                json.stages,
                json.bore_length_m,
                out,
            )?;
            return Ok(super::verdict(json.feasible));
        }
        if let (true, Some(n), Some(ens)) = (is_wire, self.robust, &self.ensemble) {
            let settings = mudpen_io::ensemble::robust::RobustSettings::new(n, self.seed);
            let r = self.pool.install(|| {
                mudpen_io::ensemble::robust_wire::robust_plan_wire_command(
                    wreck, ens, &settings, out,
                )
            })?;
            let (c, s) = &r.scored[r.best];
            print_robust(
                stdout,
                "open-loop success in 3D",
                &c.label,
                s,
                &r.scored[0].1,
            )?;
            let j = &r.json;
            print_bore(
                stdout,
                j.feasible,
                &j.reason,
                j.stages,
                j.bore_length_m,
                out,
            )?;
            return Ok(super::verdict(j.feasible));
        }
        let report = match (self.robust, &self.ensemble) {
            (Some(n), Some(ens)) => {
                let settings = mudpen_io::ensemble::robust::RobustSettings::new(n, self.seed);
                let r = self.pool.install(|| {
                    mudpen_io::ensemble::robust::robust_plan_command(
                        wreck, ens, &settings, out, plots,
                    )
                })?;
                let (c, s) = r.robust.chosen();
                print_robust(
                    stdout,
                    "open-loop success",
                    &c.label,
                    s,
                    &r.robust.scored[0].1,
                )?;
                r.report
            }
            _ => {
                let opts = mudpen_io::wreck::PlanOptions { plots };
                self.pool
                    .install(|| mudpen_io::wreck::plan_command(wreck, out, &opts))?
                    .plan
                    .report
            }
        };
        print_bore(
            stdout,
            report.feasible,
            &report.reason,
            report.schedule.len(),
            report.bore_length_m,
            out,
        )?;
        Ok(super::verdict(report.feasible))
    }
}

/// The robust plan's line: the chosen candidate's `what` (its open-loop success) with its
/// Wilson 95 % interval, and the nominal optimum's.
fn print_robust(
    stdout: &mut dyn Write,
    what: &str,
    label: &str,
    s: &mudpen_core::robust::Score,
    nominal: &mudpen_core::robust::Score,
) -> Result<()> {
    let (lo, hi) = s.ci95();
    let (lo0, hi0) = nominal.ci95();
    writeln!(
        stdout,
        "robust plan ({label}): {what} {} of {} ({:.3}, 95 % CI {lo:.3}-{hi:.3}); nominal optimum {} of {} (95 % CI {lo0:.3}-{hi0:.3})",
        s.successes,
        s.evaluated,
        s.rate().unwrap_or(f64::NAN),
        nominal.successes,
        nominal.evaluated,
    )?;
    Ok(())
}
