//! Streaming the rows of `samples.csv`: every finished sample on disk at once, in index order.
//!
//! Workers take sample indices in order from a shared counter, in small blocks whose size
//! adapts to the cost of a sample (one bore sample at a time, a few thousand stage samples at a
//! time: [`BLOCK_SECONDS`] of work), and hand each block's rows to one writer thread. The
//! writer appends to `samples.csv` every row whose turn has come. A row that finished before
//! an earlier one (another worker is still on it) is appended at once to
//! [`PENDING_CSV`] and held until its turn. So every finished sample is written (`write(2)`,
//! safe against a kill of the process) as soon as the writer has it, and `fsync`ed within
//! [`SYNC_INTERVAL`] (safe against a crash of the machine), whatever its kind:
//!
//! - `samples.csv` only ever grows by complete rows in index order, so the file is always the
//!   prefix of the finished run, but for a final line a kill may cut, which a resume drops;
//! - `samples.pending.csv` holds the finished rows past that prefix, in the order they
//!   finished. A row there may also be in `samples.csv` already (the writer empties the file
//!   only now and then, after `samples.csv` is synced), and a resume ignores such rows;
//! - a resume ([`open_for_resume`], [`read_pending`]) keeps the prefix and every pending row,
//!   and computes only the samples in neither. The finished run's `samples.csv` is the same,
//!   byte for byte, as an uninterrupted run's.
//!
//! The dispatch is written here because no crate streams a rayon computation's results in
//! index order with a bounded reorder buffer; rayon's `par_iter` hands a thread half the range
//! at once, which would keep half the run out of order until the end.

use std::collections::{BTreeMap, HashSet};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::ops::Range;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

use super::PreparedEnsemble;
use crate::cancel::Cancel;
use crate::output::remove_if_exists;
use crate::output::write_atomic;
use crate::progress::Progress;

/// The finished rows past the prefix of `samples.csv`, kept until their turn.
pub const PENDING_CSV: &str = "samples.pending.csv";
/// The longest a written row waits for its `fsync`.
///
/// A kill of the process loses nothing once a row is written; only a crash of the machine can
/// lose what was not yet synced. One second keeps that loss small at a cost of about one
/// `fsync` per second per file.
pub const SYNC_INTERVAL: Duration = Duration::from_secs(1);
/// The work a worker takes at a time, s.
///
/// Short enough that progress and the files move several times a second, long enough that
/// the hand-off to the writer (a channel message per block) costs nothing next to the
/// samples: a stage sample takes about 20 µs, a bore sample about a second (a block of one).
pub const BLOCK_SECONDS: f64 = 0.05;
/// The most samples a worker takes at a time.
pub const MAX_BLOCK: u64 = 4096;
/// The size past which the pending file is emptied, once nothing is held, bytes.
const PENDING_COMPACT_BYTES: u64 = 1 << 20;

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
            if row_index(text, ncols) != Some(next) || next >= range.end {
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

/// The sample index of a complete row with `ncols` fields, or `None`.
fn row_index(text: &str, ncols: usize) -> Option<u64> {
    if text.split(',').count() != ncols {
        return None;
    }
    text.split(',').next().and_then(|s| s.parse::<u64>().ok())
}

/// The rows of the pending file at `path` that a resume keeps: complete rows of samples in
/// `next..range.end` (rows before `next` are in `samples.csv` already; a truncated final line
/// is dropped). A missing file holds none. The file is then rewritten with exactly those rows.
pub(crate) fn read_pending(
    path: &Path,
    header: &str,
    next: u64,
    range: &Range<u64>,
) -> Result<BTreeMap<u64, String>> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeMap::new()),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let ncols = header.split(',').count();
    let mut held = BTreeMap::new();
    let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    for (i, line) in bytes[..complete].split(|&b| b == b'\n').enumerate() {
        if line.is_empty() {
            continue;
        }
        let lineno = i + 1;
        let text = std::str::from_utf8(line)
            .with_context(|| format!("{} line {lineno}: not UTF-8", path.display()))?;
        let Some(k) = row_index(text, ncols) else {
            bail!(
                "{} line {lineno}: not a complete row of this ensemble: cannot resume",
                path.display()
            );
        };
        if k >= range.end || k < range.start {
            bail!(
                "{} line {lineno}: sample {k} is outside this run's samples {}..{}: cannot resume",
                path.display(),
                range.start,
                range.end
            );
        }
        if k >= next {
            held.insert(k, text.to_owned());
        }
    }
    let mut kept = Vec::new();
    for row in held.values() {
        kept.extend_from_slice(row.as_bytes());
        kept.push(b'\n');
    }
    write_atomic(path, &kept)?;
    Ok(held)
}

/// Computes the rows of `range` that `held` does not hold, on `pool`, and appends every row to
/// `csv` in index order as its turn comes, holding the others in `held` and in the pending
/// file `pending_path` (see the module doc). `bar` moves as rows are written.
///
/// Once `cancel` is set no new sample starts; the samples in flight finish and are written,
/// and the result is [`Cancelled`](crate::cancel::Cancelled). On success the pending file is
/// removed.
#[allow(clippy::too_many_arguments)]
pub(crate) fn compute_rows(
    prepared: &PreparedEnsemble,
    seed: u64,
    range: Range<u64>,
    held: BTreeMap<u64, String>,
    pool: &rayon::ThreadPool,
    csv: File,
    pending_path: &Path,
    bar: &Progress,
    cancel: &Cancel,
) -> Result<()> {
    let pending = OpenOptions::new()
        .create(true)
        .append(true)
        .open(pending_path)
        .with_context(|| format!("opening {}", pending_path.display()))?;
    let pending_bytes = pending
        .metadata()
        .with_context(|| format!("reading {}", pending_path.display()))?
        .len();
    let done: HashSet<u64> = held.keys().copied().collect();
    let mut writer = RowWriter {
        csv,
        pending,
        next: range.start,
        end: range.end,
        held,
        pending_bytes,
        last_sync: Instant::now(),
    };
    writer.accept(Vec::new(), bar)?; // rows held from an earlier run whose turn has come
    let counter = AtomicU64::new(range.start);
    let workers = pool.current_num_threads().max(1);
    let (tx, rx) = mpsc::channel::<Vec<(u64, String)>>();
    let written = std::thread::scope(|s| -> Result<u64> {
        let writer_thread = s.spawn(move || -> Result<u64> {
            for rows in rx {
                writer.accept(rows, bar)?;
            }
            writer.finish()
        });
        pool.scope(|ps| {
            for _ in 0..workers {
                let tx = tx.clone();
                let (counter, done) = (&counter, &done);
                ps.spawn(move |_| work(prepared, seed, range.end, counter, done, &tx, cancel));
            }
        });
        drop(tx);
        writer_thread
            .join()
            .map_err(|_| anyhow::anyhow!("the writer thread panicked"))?
    })?;
    if written < range.end {
        if cancel.is_cancelled() {
            return Err(crate::cancel::Cancelled.into());
        }
        bail!(
            "the rows of samples {written}..{} were not computed",
            range.end
        );
    }
    remove_if_exists(pending_path)
}

/// One worker: takes blocks of indices in order until the range or the run ends.
fn work(
    prepared: &PreparedEnsemble,
    seed: u64,
    end: u64,
    counter: &AtomicU64,
    done: &HashSet<u64>,
    tx: &mpsc::Sender<Vec<(u64, String)>>,
    cancel: &Cancel,
) {
    let mut block = 1u64;
    while !cancel.is_cancelled() {
        let a = counter.fetch_add(block, Ordering::Relaxed);
        if a >= end {
            return;
        }
        let b = end.min(a.saturating_add(block));
        let t0 = Instant::now();
        let mut rows = Vec::new();
        for k in a..b {
            if cancel.is_cancelled() {
                break;
            }
            if !done.contains(&k) {
                rows.push((k, prepared.row(seed, k)));
            }
        }
        let computed = rows.len() as u64;
        if !rows.is_empty() && tx.send(rows).is_err() {
            return; // the writer failed: its error is reported by the caller
        }
        if computed > 0 {
            let per_sample = t0.elapsed().as_secs_f64() / computed as f64;
            block = ((BLOCK_SECONDS / per_sample.max(1e-9)) as u64).clamp(1, MAX_BLOCK);
        }
    }
}

/// The writer's state: `samples.csv` up to `next`, the rows held past it.
struct RowWriter {
    csv: File,
    pending: File,
    next: u64,
    end: u64,
    held: BTreeMap<u64, String>,
    pending_bytes: u64,
    last_sync: Instant,
}

impl RowWriter {
    /// Writes the rows whose turn has come, holds (and spills) the others.
    fn accept(&mut self, rows: Vec<(u64, String)>, bar: &Progress) -> Result<()> {
        let n = rows.len() as u64;
        let keys: Vec<u64> = rows.iter().map(|(k, _)| *k).collect();
        self.held.extend(rows);
        let mut out = Vec::new();
        while let Some(row) = self.held.remove(&self.next) {
            out.extend_from_slice(row.as_bytes());
            out.push(b'\n');
            self.next += 1;
        }
        self.csv.write_all(&out)?;
        // the rows that came out of order are on disk before they count as done
        let mut spill = Vec::new();
        for row in keys.iter().filter_map(|k| self.held.get(k)) {
            spill.extend_from_slice(row.as_bytes());
            spill.push(b'\n');
        }
        if !spill.is_empty() {
            self.pending.write_all(&spill)?;
            self.pending_bytes += spill.len() as u64;
        } else if self.held.is_empty() && self.pending_bytes > PENDING_COMPACT_BYTES {
            self.csv.sync_data()?;
            self.pending.set_len(0)?;
            self.pending_bytes = 0;
        }
        if self.last_sync.elapsed() >= SYNC_INTERVAL {
            self.sync()?;
        }
        bar.inc(n);
        Ok(())
    }

    fn sync(&mut self) -> Result<()> {
        self.csv.sync_data()?;
        self.pending.sync_data()?;
        self.last_sync = Instant::now();
        Ok(())
    }

    /// Syncs both files; returns the end of the prefix written.
    fn finish(mut self) -> Result<u64> {
        self.sync()?;
        debug_assert!(self.next <= self.end);
        Ok(self.next)
    }
}
