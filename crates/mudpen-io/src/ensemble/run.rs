//! The command: `mudpen ensemble` (chunks, shards, resume) and its report.

use super::rows::PENDING_CSV;
use super::rows::{compute_rows, open_for_resume, read_pending};
use super::sampling::PreparedEnsemble;
use super::store::Manifest;
use super::summary::summarise;
use super::FORMAT;
use super::MANIFEST_JSON;
use super::SAMPLES_CSV;
use super::SUMMARY_JSON;
use crate::cancel::Cancel;
use crate::output::ensure_dir;
use crate::output::remove_if_exists;
use crate::output::write_atomic;
use anyhow::bail;
use anyhow::Context;
use anyhow::Result;
use mudpen_core::ensemble::shard_range;
use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::BufRead;
use std::io::BufReader;
use std::io::Write;
use std::ops::Range;
use std::path::Path;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `mudpen ensemble`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EnsembleOptions {
    /// Size N of the whole ensemble (all shards), ≥ 1.
    pub samples: u64,
    /// The ensemble seed; sample i uses the stream of (seed, i).
    pub seed: u64,
    /// Worker threads (`None`: rayon's default, one per core). The rows do not depend on it.
    pub threads: Option<usize>,
    /// Continue a killed run in the output directory instead of starting afresh.
    pub resume: bool,
    /// Start afresh even when the output directory holds samples of an earlier run (without
    /// it, and without `resume`, such a directory is refused).
    pub force: bool,
    /// `Some((K, N))`: compute only shard K of N, **1-based** (K in 1..=N): the contiguous
    /// block of indices [`shard_range`]`(samples, K, N)`.
    pub shard: Option<(u64, u64)>,
    /// Draw a progress bar on stderr (only when stderr is a terminal).
    pub progress: bool,
}

/// Parses `K/N` (1-based) for `--shard`.
///
/// ```
/// assert_eq!(mudpen_io::ensemble::parse_shard("2/4").unwrap(), (2, 4));
/// assert!(mudpen_io::ensemble::parse_shard("0/4").is_err());
/// ```
pub fn parse_shard(text: &str) -> Result<(u64, u64)> {
    let (k, n) = text
        .split_once('/')
        .with_context(|| format!("--shard {text:?}: expected K/N, e.g. 1/4"))?;
    let k: u64 = k
        .trim()
        .parse()
        .with_context(|| format!("--shard {text:?}: K is not an integer"))?;
    let n: u64 = n
        .trim()
        .parse()
        .with_context(|| format!("--shard {text:?}: N is not an integer"))?;
    check_shard(k, n)?;
    Ok((k, n))
}

pub(crate) fn check_shard(k: u64, n: u64) -> Result<()> {
    if n == 0 || k == 0 || k > n {
        bail!("--shard {k}/{n}: expected 1 <= K <= N (shards are numbered from 1)");
    }
    Ok(())
}

/// What `mudpen ensemble` or `mudpen merge` did.
#[derive(Debug, Clone)]
pub struct EnsembleReport {
    /// The output directory.
    pub out: PathBuf,
    /// `stage` or `bore`.
    pub kind: String,
    /// Size of the whole ensemble.
    pub samples: u64,
    /// The index range this directory holds.
    pub range: Range<u64>,
    /// Rows found complete on resume (`None`: not resumed).
    pub resumed_rows: Option<u64>,
    /// Rows computed by this call.
    pub computed: u64,
    /// Shards combined by `mudpen merge` (`None`: not a merge).
    pub merged_shards: Option<usize>,
    /// Rows with an error.
    pub failed: u64,
    /// Wall-clock time of the call, s.
    pub elapsed_s: f64,
    /// `summary.json`.
    pub summary: serde_json::Value,
}

impl fmt::Display for EnsembleReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (a, b) = (self.range.start, self.range.end);
        if let Some(n) = self.merged_shards {
            write!(
                f,
                "{} ensemble: samples {a}..{b} of {}, merged from {n} shards ({} failed) in \
                 {:.1} s",
                self.kind, self.samples, self.failed, self.elapsed_s
            )?;
        } else {
            write!(
                f,
                "{} ensemble: samples {a}..{b} of {} ({} computed",
                self.kind, self.samples, self.computed
            )?;
            if let Some(r) = self.resumed_rows {
                write!(f, ", {r} kept from the earlier run")?;
            }
            write!(f, ", {} failed) in {:.1} s", self.failed, self.elapsed_s)?;
        }
        let s = &self.summary;
        if self.kind == "stage" {
            if let Some(o) = s["outcomes"]["theta_final_deg"].as_object() {
                write!(
                    f,
                    "\n  theta_final_deg: mean {:.4}, sd {:.4}, p05 {:.4}, p95 {:.4}",
                    o["mean"].as_f64().unwrap_or(f64::NAN),
                    o["sd"].as_f64().unwrap_or(f64::NAN),
                    o["p05"].as_f64().unwrap_or(f64::NAN),
                    o["p95"].as_f64().unwrap_or(f64::NAN)
                )?;
            }
        } else {
            for g in ["oracle", "open_loop", "closed_loop", "closed_loop_learning"] {
                if let Some(o) = s[g].as_object() {
                    write!(
                        f,
                        "\n  {g}: success rate {:.3} (95 % CI {:.3}-{:.3}, {} of {})",
                        o["success_rate"].as_f64().unwrap_or(f64::NAN),
                        o["success_ci95"][0].as_f64().unwrap_or(f64::NAN),
                        o["success_ci95"][1].as_f64().unwrap_or(f64::NAN),
                        o["successes"],
                        o["evaluated"]
                    )?;
                }
            }
        }
        write!(f, "\nwrote {}", self.out.display())
    }
}

/// `mudpen ensemble SCENARIO --samples N --seed S [--threads T] [--shard K/N] [--resume]
/// --out DIR`: computes the samples of the (shard's) index range into `DIR/samples.csv`,
/// records the run in `DIR/ensemble.json` and writes `DIR/summary.json`.
///
/// The scenario is validated and a bore's nominal schedule planned before anything is
/// written. Without `resume` the directory's previous ensemble files are replaced.
pub fn ensemble_command(
    scenario: &Path,
    out: &Path,
    opts: &EnsembleOptions,
) -> Result<EnsembleReport> {
    ensemble_command_cancellable(scenario, out, opts, &Cancel::new())
}

/// [`ensemble_command`], stopping with [`Cancelled`](crate::cancel::Cancelled) soon after
/// `cancel` is set: no new sample starts, the samples in flight finish, and every finished
/// chunk stays in `samples.csv`, so `resume` continues from it. The summary is not written.
pub fn ensemble_command_cancellable(
    scenario: &Path,
    out: &Path,
    opts: &EnsembleOptions,
    cancel: &Cancel,
) -> Result<EnsembleReport> {
    let t0 = Instant::now();
    if opts.samples == 0 {
        bail!("--samples 0: expected at least one sample");
    }
    if opts.threads == Some(0) {
        bail!("--threads 0: expected at least one thread");
    }
    if let Some((k, n)) = opts.shard {
        check_shard(k, n)?;
    }
    let prepared = PreparedEnsemble::load(scenario)?;
    let range = match opts.shard {
        Some((k, n)) => shard_range(opts.samples, k, n),
        None => 0..opts.samples,
    };
    let manifest = manifest_of(&prepared, opts, &range);
    ensure_dir(out)?;
    let csv_path = out.join(SAMPLES_CSV);
    let pending_path = out.join(PENDING_CSV);
    let header = prepared.layout.header();
    let Opened {
        file,
        next,
        held,
        resumed_rows,
    } = open_samples(out, opts, &manifest, &header, &range)?;
    remove_if_exists(&out.join(SUMMARY_JSON))?;
    let kept = next - range.start + held.len() as u64;
    let computed = range.end - range.start - kept;
    let bar = progress_bar(opts.progress, range.end - range.start, kept);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .context("starting the worker threads")?;
    compute_rows(
        &prepared,
        opts.seed,
        next..range.end,
        held,
        &pool,
        file,
        &pending_path,
        &bar,
        cancel,
    )
    .with_context(|| format!("writing {}", csv_path.display()))?;
    bar.finish();
    let (summary, failed) = pool.install(|| summarise(out))?;
    Ok(EnsembleReport {
        out: out.to_path_buf(),
        kind: manifest.kind,
        samples: opts.samples,
        range,
        resumed_rows,
        computed,
        merged_shards: None,
        failed,
        elapsed_s: t0.elapsed().as_secs_f64(),
        summary,
    })
}

/// The manifest of this run (or shard) of the prepared ensemble.
fn manifest_of(
    prepared: &PreparedEnsemble,
    opts: &EnsembleOptions,
    range: &Range<u64>,
) -> Manifest {
    Manifest {
        format: FORMAT.into(),
        kind: prepared.layout.kind.clone(),
        title: prepared.scenario.title.clone(),
        seed: opts.seed,
        samples: opts.samples,
        shard: opts.shard.map(|(k, n)| [k, n]),
        first_sample: range.start,
        end_sample: range.end,
        fingerprint: prepared.fingerprint.clone(),
        inputs: prepared.layout.inputs.clone(),
        closed_loop: prepared.layout.closed_loop,
        learning: prepared.layout.learning,
        oracle: prepared.layout.oracle,
        wires: prepared.layout.wires.clone(),
        columns: prepared.columns(),
        context: prepared.context.clone(),
    }
}

/// samples.csv opened for appending, with what it already holds.
struct Opened {
    file: File,
    /// The next sample to compute.
    next: u64,
    /// Pending rows past `next`, computed out of order before a stop.
    held: BTreeMap<u64, String>,
    /// The rows a resumed run kept.
    resumed_rows: Option<u64>,
}

/// samples.csv opened for appending, and what it already holds: a resumed run's rows checked
/// against the manifest (and the pending rows past them), or a new file with its header.
fn open_samples(
    out: &Path,
    opts: &EnsembleOptions,
    manifest: &Manifest,
    header: &str,
    range: &Range<u64>,
) -> Result<Opened> {
    let csv_path = out.join(SAMPLES_CSV);
    let pending_path = out.join(PENDING_CSV);
    Ok(if opts.resume && csv_path.exists() {
        let old = Manifest::read(out).context("resuming")?;
        let grows = old.grows_into(manifest);
        if old != *manifest && !grows {
            bail!(
                "resuming {}: it holds a different ensemble ({}): pass --force without \
                 --resume to discard it and start afresh, or choose another --out",
                out.display(),
                manifest_difference(&old, manifest)
            );
        }
        let (file, next) = open_for_resume(&csv_path, header, range)?;
        let held = read_pending(&pending_path, header, next, range)?;
        if grows {
            // the rows check out: record the larger run before computing its new rows
            write_atomic(&out.join(MANIFEST_JSON), &manifest.bytes()?)?;
        }
        let kept = next - range.start + held.len() as u64;
        Opened {
            file,
            next,
            held,
            resumed_rows: Some(kept),
        }
    } else {
        if !opts.force {
            refuse_to_overwrite(out, &csv_path, &pending_path)?;
        }
        remove_if_exists(&out.join(SUMMARY_JSON))?;
        remove_if_exists(&pending_path)?;
        write_atomic(&out.join(MANIFEST_JSON), &manifest.bytes()?)?;
        let mut file =
            File::create(&csv_path).with_context(|| format!("creating {}", csv_path.display()))?;
        file.write_all(format!("{header}\n").as_bytes())
            .and_then(|_| file.sync_all())
            .with_context(|| format!("writing {}", csv_path.display()))?;
        Opened {
            file,
            next: range.start,
            held: BTreeMap::new(),
            resumed_rows: None,
        }
    })
}

pub(crate) fn manifest_difference(old: &Manifest, new: &Manifest) -> String {
    let mut d = Vec::new();
    if old.seed != new.seed {
        d.push(format!("seed {} there, {} now", old.seed, new.seed));
    }
    if old.samples != new.samples {
        let why = if new.samples < old.samples {
            " (a run can grow on resume, not shrink)"
        } else if old.shard.is_some() || new.shard.is_some() {
            " (a shard cannot grow: its block depends on --samples)"
        } else {
            ""
        };
        d.push(format!(
            "samples {} there, {} now{why}",
            old.samples, new.samples
        ));
    }
    if old.shard != new.shard {
        let shard = |s: Option<[u64; 2]>| s.map_or("none".to_string(), |[k, n]| format!("{k}/{n}"));
        d.push(format!(
            "shard {} there, {} now",
            shard(old.shard),
            shard(new.shard)
        ));
    }
    if old.fingerprint != new.fingerprint || old.columns != new.columns {
        d.push("the scenario differs".into());
    }
    if d.is_empty() {
        d.push("the recorded setup differs".into());
    }
    d.join("; ")
}

/// The progress of a run of `len` samples of which `kept` are on disk from an earlier run:
/// its rate counts only this run's samples.
pub(crate) fn progress_bar(enabled: bool, len: u64, kept: u64) -> crate::progress::Progress {
    let bar = crate::progress::Progress::new(enabled, "mudpen ensemble", "samples", len);
    bar.resume_at(kept);
    bar
}

/// Refuses to start afresh in a folder that holds samples of an earlier run: they are work
/// that a resume keeps, and a rerun would lose them silently.
fn refuse_to_overwrite(out: &Path, csv_path: &Path, pending_path: &Path) -> Result<()> {
    let rows = line_count(csv_path)?.saturating_sub(1); // after the header
    let pending = line_count(pending_path)?;
    if rows == 0 && pending == 0 {
        return Ok(());
    }
    let what = if out.join(SUMMARY_JSON).exists() && pending == 0 {
        format!("a finished ensemble run ({rows} samples)")
    } else {
        format!(
            "an unfinished ensemble run ({} samples on disk)",
            rows + pending
        )
    };
    bail!(
        "{} holds {what}: pass --resume to continue it (or to grow it to a larger \
         --samples), or --force to discard it and start afresh",
        out.display()
    )
}

/// The lines in `path`, a cut final line included (a missing file has none).
fn line_count(path: &Path) -> Result<u64> {
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e).with_context(|| format!("opening {}", path.display())),
    };
    let mut reader = BufReader::new(file);
    let (mut n, mut line) = (0u64, Vec::new());
    while reader
        .read_until(b'\n', &mut line)
        .with_context(|| format!("reading {}", path.display()))?
        > 0
    {
        n += 1;
        line.clear();
    }
    Ok(n)
}

// ---------------------------------------------------------------------------------------------
