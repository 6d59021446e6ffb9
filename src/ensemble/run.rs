//! The command: `mudpen ensemble` (chunks, shards, resume) and its report.

use super::*;
use crate::cancel::Cancel;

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
    /// `Some((K, N))`: compute only shard K of N, **1-based** (K in 1..=N): the contiguous
    /// block of indices [`shard_range`]`(samples, K, N)`.
    pub shard: Option<(u64, u64)>,
    /// Draw a progress bar on stderr (only when stderr is a terminal).
    pub progress: bool,
}

/// Parses `K/N` (1-based) for `--shard`.
///
/// ```
/// assert_eq!(mudpen::ensemble::parse_shard("2/4").unwrap(), (2, 4));
/// assert!(mudpen::ensemble::parse_shard("0/4").is_err());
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
    let manifest = Manifest {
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
        columns: prepared.columns(),
        context: prepared.context.clone(),
    };
    ensure_dir(out)?;
    let csv_path = out.join(SAMPLES_CSV);
    let header = prepared.layout.header();
    let (file, next, resumed_rows) = if opts.resume && csv_path.exists() {
        let old = Manifest::read(out).context("resuming")?;
        let grows = old.grows_into(&manifest);
        if old != manifest && !grows {
            bail!(
                "resuming {}: it holds a different ensemble ({}): run without --resume to \
                 start afresh, or choose another --out",
                out.display(),
                manifest_difference(&old, &manifest)
            );
        }
        let (file, next) = open_for_resume(&csv_path, &header, &range)?;
        if grows {
            // the rows check out: record the larger run before computing its new rows
            write_atomic(&out.join(MANIFEST_JSON), &manifest.bytes()?)?;
        }
        (file, next, Some(next - range.start))
    } else {
        remove_if_exists(&out.join(SUMMARY_JSON))?;
        write_atomic(&out.join(MANIFEST_JSON), &manifest.bytes()?)?;
        let mut file =
            File::create(&csv_path).with_context(|| format!("creating {}", csv_path.display()))?;
        file.write_all(format!("{header}\n").as_bytes())
            .and_then(|_| file.sync_all())
            .with_context(|| format!("writing {}", csv_path.display()))?;
        (file, range.start, None)
    };
    remove_if_exists(&out.join(SUMMARY_JSON))?;
    let computed = range.end - next;
    let bar = progress_bar(opts.progress, range.end - range.start, next - range.start);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .context("starting the worker threads")?;
    compute_rows(
        &prepared,
        opts.seed,
        next..range.end,
        &pool,
        file,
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

pub(crate) fn remove_if_exists(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e).with_context(|| format!("removing {}", path.display())),
    }
}

pub(crate) fn progress_bar(enabled: bool, len: u64, pos: u64) -> crate::progress::Progress {
    let bar = crate::progress::Progress::new(enabled, "mudpen ensemble", "samples", len);
    bar.set_position(pos);
    bar
}

/// Checks an interrupted `samples.csv` and opens it for appending after its last complete
/// row, dropping a truncated final line. Returns the file and the next sample index.
pub(crate) fn open_for_resume(
    path: &Path,
    header: &str,
    range: &Range<u64>,
) -> Result<(File, u64)> {
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .with_context(|| format!("opening {}", path.display()))?;
    let ncols = header.split(',').count();
    let mut reader = BufReader::new(&mut file);
    let mut line = Vec::new();
    let mut kept: u64 = 0; // bytes of complete lines
    let mut next = range.start;
    let mut lineno = 0u64;
    loop {
        line.clear();
        let n = reader
            .read_until(b'\n', &mut line)
            .with_context(|| format!("reading {}", path.display()))?;
        if n == 0 || line.last() != Some(&b'\n') {
            break; // end, or a truncated final line to drop
        }
        lineno += 1;
        let text = std::str::from_utf8(&line[..n - 1])
            .with_context(|| format!("{} line {lineno}: not UTF-8", path.display()))?;
        if lineno == 1 {
            if text != header {
                bail!(
                    "{} line 1: the header does not match this ensemble's columns: cannot \
                     resume (expected {header:?})",
                    path.display()
                );
            }
        } else {
            let fields = text.split(',').count();
            let index = text.split(',').next().and_then(|s| s.parse::<u64>().ok());
            if fields != ncols || index != Some(next) || next >= range.end {
                bail!(
                    "{} line {lineno}: expected the complete row of sample {next}: cannot resume",
                    path.display()
                );
            }
            next += 1;
        }
        kept += n as u64;
    }
    drop(reader);
    if lineno == 0 {
        // not even a complete header: start the file again
        file.set_len(0)?;
        file.seek(SeekFrom::Start(0))?;
        file.write_all(format!("{header}\n").as_bytes())?;
    } else {
        file.set_len(kept)?;
        file.seek(SeekFrom::Start(kept))?;
    }
    file.sync_all()?;
    Ok((file, next))
}

/// Computes the rows of `range` in chunks on `pool` and appends them in order;
/// a writer thread writes and `fsync`s each chunk while the next one is computed. Once
/// `cancel` is set no new sample starts; the chunk in progress is dropped, the finished ones
/// are written, and the result is [`Cancelled`](crate::cancel::Cancelled).
pub(crate) fn compute_rows(
    prepared: &PreparedEnsemble,
    seed: u64,
    range: Range<u64>,
    pool: &rayon::ThreadPool,
    mut file: File,
    bar: &crate::progress::Progress,
    cancel: &Cancel,
) -> Result<()> {
    if range.is_empty() {
        return Ok(());
    }
    std::thread::scope(|s| -> Result<()> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<u8>>(1);
        let writer = s.spawn(move || -> Result<()> {
            for buf in rx {
                file.write_all(&buf)?;
                file.sync_data()?;
            }
            Ok(())
        });
        let mut i = range.start;
        let mut cancelled = false;
        while i < range.end {
            let j = range.end.min(i + CHUNK_SAMPLES);
            let rows: Option<Vec<String>> = pool.install(|| {
                (i..j)
                    .into_par_iter()
                    .map(|k| (!cancel.is_cancelled()).then(|| prepared.row(seed, k)))
                    .collect()
            });
            let Some(rows) = rows else {
                cancelled = true;
                break;
            };
            let mut buf = Vec::with_capacity(rows.iter().map(|r| r.len() + 1).sum());
            for r in rows {
                buf.extend_from_slice(r.as_bytes());
                buf.push(b'\n');
            }
            if tx.send(buf).is_err() {
                break; // the writer failed: its error is reported below
            }
            bar.inc(j - i);
            i = j;
        }
        drop(tx);
        writer
            .join()
            .map_err(|_| anyhow::anyhow!("the writer thread panicked"))??;
        if cancelled {
            return Err(crate::cancel::Cancelled.into());
        }
        Ok(())
    })
}

// ---------------------------------------------------------------------------------------------
