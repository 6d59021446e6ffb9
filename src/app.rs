//! Command orchestration: what each CLI command does, as library functions.
//!
//! The binary only parses flags and calls these. Every input is validated before any output
//! file is created, so a rejected run leaves nothing behind.

use std::path::Path;

use anyhow::{Context, Result};
use mudpen_core::stage::{run_stage, StageRun};

use crate::output::{ensure_dir, StageFiles};
use crate::scenario::{load_scenario, Scenario};

/// Options of `mudpen run`.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Write `plots/*.svg`.
    pub plots: bool,
}

/// The result of `mudpen run`: the scenario and its recorded stage.
pub struct RunReport {
    /// The parsed scenario.
    pub scenario: Scenario,
    /// The recorded stage.
    pub run: StageRun,
}

/// `mudpen run SCENARIO --out DIR`: simulates one steering stage and writes
/// `trajectory.csv`, `events.csv`, `summary.json` and `plots/*.svg` under `out`.
pub fn run_command(scenario_path: &Path, out: &Path, opts: RunOptions) -> Result<RunReport> {
    let scenario =
        load_scenario(scenario_path).with_context(|| scenario_path.display().to_string())?;
    let spec = &scenario.spec;
    let run = run_stage(spec).with_context(|| format!("simulating {}", scenario_path.display()))?;
    let mut files = StageFiles::render(&run)?;
    if opts.plots {
        let figs = crate::plots::stage_figures(
            &run,
            spec.plate.guiding_angle_rad,
            spec.constants.plate_length_m,
        )
        .context("drawing the figures")?;
        for (name, svg) in figs {
            files.push(format!("plots/{name}"), svg.into_bytes());
        }
    }
    ensure_dir(out)?;
    files.write(out)?;
    Ok(RunReport { scenario, run })
}
