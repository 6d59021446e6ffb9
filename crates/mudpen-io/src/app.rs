//! Command orchestration: what each CLI command does, as library functions, and how an error
//! is told to the user.
//!
//! The binary only parses flags and calls these. Every input is validated before any output
//! file is created, so a rejected run leaves nothing behind. [`error_report`] turns an error
//! chain into the one line the binary prints, each piece of text once.

use std::path::Path;

use anyhow::{Context, Result};
use mudpen_core::stage::StageRun;

use crate::config::{load_scenario, Scenario};
use crate::output::{ensure_dir, StageFiles};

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
    let scenario = load_as(scenario_path, InputKind::Stage, load_scenario)?;
    let spec = &scenario.spec;
    // validated once, by the parse: it runs without being checked again
    let run = spec
        .run()
        .with_context(|| format!("simulating {}", scenario_path.display()))?;
    let mut files = StageFiles::render(&run)?;
    if opts.plots {
        let figs = crate::figures::stage_figures(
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
    if !opts.plots {
        remove_stale_plots(out)?;
    }
    files.write(out)?;
    Ok(RunReport { scenario, run })
}

/// Removes the `plots/*.svg` an earlier `run` left in `out`, and the `plots` folder if that
/// leaves it empty, so that a `--no-plots` run does not leave figures of another run beside
/// its own CSV and JSON. Other files in `plots/` are kept.
fn remove_stale_plots(out: &Path) -> Result<()> {
    let dir = out.join("plots");
    let entries = match std::fs::read_dir(&dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("reading {}", dir.display())),
    };
    for entry in entries {
        let path = entry
            .with_context(|| format!("reading {}", dir.display()))?
            .path();
        if path.extension().is_some_and(|x| x == "svg") && path.is_file() {
            std::fs::remove_file(&path)
                .with_context(|| format!("removing the stale plot {}", path.display()))?;
        }
    }
    // only succeeds when nothing else is left in it
    let _ = std::fs::remove_dir(&dir);
    Ok(())
}

/// The kinds of input file mudpen reads, each with the command that reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// One steering stage (`mudpen run`, `mudpen sensitivity`; docs/scenario.md).
    Stage,
    /// A threading job under a hull (`mudpen plan`, `mudpen bore`; docs/wreck.md).
    Wreck,
    /// An ensemble over uncertain soil (`mudpen ensemble`; docs/ensemble.md).
    Ensemble,
}

impl InputKind {
    /// Guesses what a TOML text is from its top-level tables: `[ensemble]` makes an ensemble
    /// file, any of `[hull]`, `[entry]`, `[exit]`, `[constraints]` a wreck scenario, `[stage]`
    /// a stage scenario. `None` when the text is not TOML or has none of these.
    pub fn of_toml(text: &str) -> Option<Self> {
        let table: toml::Table = text.parse().ok()?;
        if table.contains_key("ensemble") {
            Some(Self::Ensemble)
        } else if ["hull", "entry", "exit", "constraints"]
            .iter()
            .any(|k| table.contains_key(*k))
        {
            Some(Self::Wreck)
        } else if table.contains_key("stage") {
            Some(Self::Stage)
        } else {
            None
        }
    }

    fn describe(self, path: &Path) -> String {
        let p = path.display();
        match self {
            Self::Stage => format!("a stage scenario: simulate it with `mudpen run {p}`"),
            Self::Wreck => format!("a wreck scenario: plan it with `mudpen plan {p}`"),
            Self::Ensemble => {
                format!("an ensemble file: run it with `mudpen ensemble {p} --samples N`")
            }
        }
    }
}

/// Loads the input file at `path` with `load`. An error names the file and, when the file
/// looks like another kind of input (a stage file given to `plan`, a wreck file given to
/// `run`), the command that reads it.
pub fn load_as<T, E>(
    path: &Path,
    expected: InputKind,
    load: impl FnOnce(&Path) -> std::result::Result<T, E>,
) -> Result<T>
where
    E: std::error::Error + Send + Sync + 'static,
{
    load(path).map_err(|err| {
        let err = anyhow::Error::new(err);
        match other_command_for(path, expected) {
            Some(hint) => err.context(format!("{}: {hint}", path.display())),
            None => err.context(path.display().to_string()),
        }
    })
}

/// When the file at `path` failed to load as `expected` and looks like another kind of input,
/// the sentence that names that kind and the command to use; otherwise `None`.
pub fn other_command_for(path: &Path, expected: InputKind) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let kind = InputKind::of_toml(&text)?;
    (kind != expected).then(|| format!("this is {}", kind.describe(path)))
}

/// The error chain as one line, `outer: inner: …`, with every piece of text said once.
///
/// A context that the next error repeats in full (a file name that the I/O error names
/// again) is dropped, and so is a cause whose text an outer error already printed (an
/// error that embeds its source in its own message).
///
/// ```
/// use anyhow::Context;
/// let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file (os error 2)");
/// let err = Err::<(), _>(io)
///     .context("cannot read nope.toml: No such file (os error 2)")
///     .context("nope.toml")
///     .unwrap_err();
/// assert_eq!(
///     mudpen_io::app::error_report(&err),
///     "cannot read nope.toml: No such file (os error 2)"
/// );
/// ```
pub fn error_report(err: &anyhow::Error) -> String {
    join_error_parts(err.chain().map(|e| e.to_string()))
}

/// The pieces of an error chain (outermost first) joined as [`error_report`] joins them: each
/// piece once, `: ` between them, a piece left out when a later one already contains it. The
/// Python bindings use it so that their messages are the CLI's.
pub fn join_error_parts<I: IntoIterator<Item = String>>(parts: I) -> String {
    let parts: Vec<String> = parts.into_iter().collect();
    let mut out = String::new();
    for (i, part) in parts.iter().enumerate() {
        let part = part.trim();
        if part.is_empty() || out.contains(part) {
            continue;
        }
        if parts[i + 1..].iter().any(|later| later.contains(part)) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(part);
    }
    out
}
