//! The summary: three streaming passes over `samples.csv` to `summary.json`.

mod job;

use super::store::Manifest;
use super::store::Role;
use super::FORMAT;
use super::SAMPLES_CSV;
use super::SUMMARY_JSON;
use crate::output::write_atomic;
use anyhow::bail;
use anyhow::Context;
use anyhow::Result;
use mudpen_core::stats::ExactQuantiles;
use mudpen_core::stats::Moments;
use mudpen_core::stats::Z95;
use rayon::prelude::*;
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufRead;
use std::io::BufReader;
use std::io::Read;
use std::io::Seek;
use std::io::SeekFrom;
use std::ops::Range;
use std::path::Path;
use std::path::PathBuf;

/// Statistics of one column.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Stats {
    pub(crate) count: u64,
    pub(crate) mean: Option<f64>,
    pub(crate) sd: Option<f64>,
    pub(crate) min: Option<f64>,
    pub(crate) max: Option<f64>,
    pub(crate) p05: Option<f64>,
    pub(crate) p25: Option<f64>,
    pub(crate) p50: Option<f64>,
    pub(crate) p75: Option<f64>,
    pub(crate) p95: Option<f64>,
}

/// An ordered map for JSON (keys in column order).
#[derive(Debug, Clone)]
pub(crate) struct Ordered<V>(pub(crate) Vec<(String, V)>);

impl<V: Serialize> Serialize for Ordered<V> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

#[derive(Debug, Clone, Serialize)]
pub(crate) struct LoopJson {
    pub(crate) evaluated: u64,
    pub(crate) successes: u64,
    pub(crate) success_rate: Option<f64>,
    pub(crate) success_ci95: [f64; 2],
    pub(crate) outcomes: Ordered<Stats>,
}

#[derive(Debug, Clone, Serialize)]
pub(crate) struct Failure {
    pub(crate) sample: u64,
    pub(crate) error: String,
}

#[derive(Debug, Clone, Serialize)]
pub(crate) struct SummaryJson {
    pub(crate) format: &'static str,
    pub(crate) kind: String,
    pub(crate) title: Option<String>,
    pub(crate) seed: u64,
    pub(crate) samples: u64,
    pub(crate) evaluated: u64,
    pub(crate) failed: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) first_failure: Option<Failure>,
    pub(crate) quantiles: &'static str,
    pub(crate) inputs: Ordered<Stats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) outcomes: Option<Ordered<Stats>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) end_reason: Option<BTreeMap<String, u64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) open_loop: Option<LoopJson>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) closed_loop: Option<LoopJson>,
    /// The surveyed closed loop with learning.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) closed_loop_learning: Option<LoopJson>,
    /// The oracle bound: plans on the true seabed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) oracle: Option<LoopJson>,
    /// A job ensemble: each wire's rate, the re-drills, learning across wires. The loops
    /// above are then P(all wires threaded).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) job: Option<job::JobSummary>,
    pub(crate) context: serde_json::Value,
}

pub(crate) const QUANTILE_NOTE: &str = "exact type-7 order statistics (h = (n-1)p, linear between \
    neighbours), found by a 4096-bin histogram over [min, max] and a pass that keeps only the \
    bins holding the needed ranks; a bin with more than 2^20 values is interpolated, within \
    (max-min)/4096";

/// Bytes per block of the summary passes (each block is read and parsed by one worker).
pub(crate) const BLOCK_BYTES: u64 = 4 << 20;

/// The data rows of a `samples.csv`, cut into line-aligned blocks of about [`BLOCK_BYTES`]
/// and read block by block with the `csv` crate.
///
/// The cuts depend only on the file's bytes, and partial results are merged in block order,
/// so a pass gives the same bits at any thread count, and the same for a merged directory as
/// for a single run (their files are identical).
pub(crate) struct RowBlocks {
    pub(crate) path: PathBuf,
    pub(crate) ranges: Vec<Range<u64>>,
    pub(crate) ncols: usize,
    pub(crate) first_sample: u64,
}

impl RowBlocks {
    /// Checks the header and that the file ends with a complete row, and cuts the blocks.
    pub(crate) fn open(
        path: &Path,
        header: &str,
        first_sample: u64,
        block_bytes: u64,
    ) -> Result<Self> {
        let mut file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
        let len = file.metadata()?.len();
        let mut line = Vec::new();
        BufReader::new(&mut file).read_until(b'\n', &mut line)?;
        if line.last() != Some(&b'\n') || &line[..line.len() - 1] != header.as_bytes() {
            bail!(
                "{} line 1: the header does not match the manifest",
                path.display()
            );
        }
        let start = line.len() as u64;
        if len > start {
            let mut last = [0u8];
            file.seek(SeekFrom::Start(len - 1))?;
            file.read_exact(&mut last)?;
            if last[0] != b'\n' {
                bail!(
                    "{}: the last row is truncated (an interrupted run: finish it with --resume)",
                    path.display()
                );
            }
        }
        let mut ranges = Vec::new();
        let mut a = start;
        while a < len {
            let target = a + block_bytes.max(1);
            let b = if target >= len {
                len
            } else {
                // the end of the line holding byte target - 1
                file.seek(SeekFrom::Start(target - 1))?;
                let mut rest = Vec::new();
                BufReader::with_capacity(64 << 10, &mut file).read_until(b'\n', &mut rest)?;
                target - 1 + rest.len() as u64
            };
            ranges.push(a..b);
            a = b;
        }
        Ok(Self {
            path: path.to_path_buf(),
            ranges,
            ncols: header.split(',').count(),
            first_sample,
        })
    }

    /// One pass: `row` sees the fields of every row of a block, with a fresh `init()` per
    /// block; returns the blocks' results in order and the row count, after checking that the
    /// rows are the consecutive samples from `first_sample`.
    pub(crate) fn pass<P: Send>(
        &self,
        init: impl Fn() -> P + Sync,
        row: impl Fn(&mut P, &[&str]) + Sync,
    ) -> Result<(Vec<P>, u64)> {
        let parts: Vec<Result<(P, Option<u64>, u64)>> = self
            .ranges
            .par_iter()
            .map(|r| {
                let mut buf = vec![0u8; (r.end - r.start) as usize];
                let mut f = File::open(&self.path)?;
                f.seek(SeekFrom::Start(r.start))?;
                f.read_exact(&mut buf)?;
                std::str::from_utf8(&buf)
                    .with_context(|| format!("{}: not UTF-8", self.path.display()))?;
                let mut p = init();
                // the csv crate reads the rows (field counts are checked here, with the row's
                // sample index in the message, so the reader is flexible)
                let mut reader = csv::ReaderBuilder::new()
                    .has_headers(false)
                    .flexible(true)
                    .from_reader(&buf[..]);
                let mut record = csv::StringRecord::new();
                let (mut first, mut count) = (None, 0u64);
                loop {
                    let more = reader
                        .read_record(&mut record)
                        .with_context(|| format!("reading {}", self.path.display()))?;
                    if !more {
                        break;
                    }
                    let fields: Vec<&str> = record.iter().collect();
                    let index = fields[0].parse::<u64>().ok();
                    let expected = first.map(|f: u64| f + count);
                    if fields.len() != self.ncols
                        || index.is_none()
                        || (expected.is_some() && index != expected)
                    {
                        bail!(
                            "{}: a malformed row after sample {} (expected {} fields and \
                             consecutive sample indices)",
                            self.path.display(),
                            expected.map_or("(block start)".to_owned(), |e| format!("{}", e - 1)),
                            self.ncols
                        );
                    }
                    first = first.or(index);
                    row(&mut p, &fields);
                    count += 1;
                }
                Ok((p, first, count))
            })
            .collect();
        let mut next = self.first_sample;
        let mut out = Vec::with_capacity(parts.len());
        for part in parts {
            let (p, first, count) = part?;
            if count > 0 && first != Some(next) {
                bail!(
                    "{}: expected the row of sample {next}, found sample {}",
                    self.path.display(),
                    first.unwrap_or(0)
                );
            }
            next += count;
            out.push(p);
        }
        Ok((out, next - self.first_sample))
    }
}

pub(crate) fn parse_field(s: &str) -> Option<f64> {
    if s.is_empty() {
        None
    } else {
        s.parse().ok()
    }
}

/// Pass-1 results of a block.
#[derive(Debug, Clone, Default)]
pub(crate) struct Pass1 {
    pub(crate) moments: Vec<Moments>,
    /// (evaluated, successes) per loop.
    pub(crate) flags: [(u64, u64); 4],
    pub(crate) labels: BTreeMap<String, u64>,
    pub(crate) failed: u64,
    pub(crate) first_failure: Option<Failure>,
}

/// Writes `dir/summary.json` from `dir/ensemble.json` and `dir/samples.csv`; returns it and
/// the number of failed rows. The directory must hold every row of its manifest's range.
pub(crate) fn summarise(dir: &Path) -> Result<(serde_json::Value, u64)> {
    summarise_with(dir, BLOCK_BYTES)
}

pub(crate) fn summarise_with(dir: &Path, block_bytes: u64) -> Result<(serde_json::Value, u64)> {
    let m = Manifest::read(dir)?;
    let layout = m.layout();
    let cols = layout.columns_with_roles();
    let header = layout.header();
    let path = dir.join(SAMPLES_CSV);
    let numeric: Vec<usize> = cols
        .iter()
        .enumerate()
        .filter(|(_, (_, r))| matches!(r, Role::Input | Role::Outcome(_)))
        .map(|(i, _)| i)
        .collect();
    let error_col = cols.len() - 1;
    let blocks = RowBlocks::open(&path, &header, m.first_sample, block_bytes)?;

    // pass 1: moments, flags, labels, failures
    let (
        Pass1 {
            moments,
            flags,
            labels,
            failed,
            first_failure,
        },
        rows,
    ) = counting_pass(&blocks, &cols, &numeric, error_col)?;
    let expected = m.end_sample - m.first_sample;
    if rows != expected {
        bail!(
            "{}: {rows} of {expected} rows (samples {}..{}): the run is incomplete; finish it \
             with --resume",
            path.display(),
            m.first_sample,
            m.end_sample
        );
    }
    // passes 2 and 3: the quantiles
    let quant = quantile_passes(&blocks, &numeric, &moments)?;
    let stats = column_stats(cols.len(), &numeric, &moments, quant);
    let group = |want: Role, strip: &str| -> Ordered<Stats> {
        Ordered(
            cols.iter()
                .enumerate()
                .filter(|(_, (_, r))| *r == want)
                .filter_map(|(i, (name, _))| {
                    let key = name.strip_prefix(strip).unwrap_or(name).to_owned();
                    stats[i].clone().map(|s| (key, s))
                })
                .collect(),
        )
    };
    let loop_json = |g: usize, prefix: &str| -> LoopJson {
        let (n, k) = flags[g];
        let (lo, hi) = mudpen_core::stats::wilson_interval(k, n, Z95);
        LoopJson {
            evaluated: n,
            successes: k,
            success_rate: (n > 0).then(|| k as f64 / n as f64),
            success_ci95: [lo, hi],
            outcomes: group(Role::Outcome(g), prefix),
        }
    };
    let is_stage = layout.kind == "stage";
    let is_job = layout.kind == "job";
    let loops = layout.loops();
    let job = if is_job {
        Some(job::job_summary(&blocks, &layout)?)
    } else {
        None
    };
    let at = |name: &str| loops.iter().position(|l| *l == name);
    let summary = SummaryJson {
        format: FORMAT,
        kind: m.kind.clone(),
        title: m.title.clone(),
        seed: m.seed,
        samples: rows,
        evaluated: rows - failed,
        failed,
        first_failure,
        quantiles: QUANTILE_NOTE,
        inputs: group(Role::Input, ""),
        outcomes: is_stage.then(|| group(Role::Outcome(0), "")),
        end_reason: is_stage.then_some(labels),
        open_loop: (!is_stage && !is_job).then(|| loop_json(0, "open_")),
        closed_loop: at("closed").map(|g| loop_json(g, "closed_")),
        closed_loop_learning: at("learn").map(|g| loop_json(g, "learn_")),
        oracle: at("oracle").map(|g| loop_json(g, "oracle_")),
        job,
        context: m.context.clone(),
    };
    let mut bytes = serde_json::to_vec_pretty(&summary)?;
    bytes.push(b'\n');
    write_atomic(&dir.join(SUMMARY_JSON), &bytes)?;
    Ok((serde_json::to_value(&summary)?, failed))
}

/// The first pass over the rows: every numeric column's moments, each loop's flags, the end
/// reasons and the failures, merged over the blocks; and the number of rows.
fn counting_pass(
    blocks: &RowBlocks,
    cols: &[(String, Role)],
    numeric: &[usize],
    error_col: usize,
) -> Result<(Pass1, u64)> {
    let (parts, rows) = blocks.pass(
        || Pass1 {
            moments: vec![Moments::default(); cols.len()],
            ..Pass1::default()
        },
        |p, f| {
            let ok = f[error_col].is_empty();
            if !ok {
                p.failed += 1;
                if p.first_failure.is_none() {
                    p.first_failure = Some(Failure {
                        sample: f[0].parse().unwrap_or(0),
                        error: f[error_col].to_owned(),
                    });
                }
            }
            for &i in numeric {
                if let Some(x) = parse_field(f[i]) {
                    p.moments[i].push(x);
                }
            }
            if ok {
                for (i, (_, role)) in cols.iter().enumerate() {
                    match role {
                        Role::Flag(g) => {
                            p.flags[*g].0 += 1;
                            p.flags[*g].1 += u64::from(f[i] == "1");
                        }
                        Role::Label => *p.labels.entry(f[i].to_owned()).or_default() += 1,
                        _ => {}
                    }
                }
            }
        },
    )?;
    let mut moments = vec![Moments::default(); cols.len()];
    let mut flags = [(0u64, 0u64); 4];
    let mut labels: BTreeMap<String, u64> = BTreeMap::new();
    let mut failed = 0u64;
    let mut first_failure = None;
    for p in parts {
        for (a, b) in moments.iter_mut().zip(&p.moments) {
            a.merge(b);
        }
        for (a, b) in flags.iter_mut().zip(p.flags) {
            a.0 += b.0;
            a.1 += b.1;
        }
        for (k, v) in p.labels {
            *labels.entry(k).or_default() += v;
        }
        failed += p.failed;
        first_failure = first_failure.or(p.first_failure);
    }
    Ok((
        Pass1 {
            moments,
            flags,
            labels,
            failed,
            first_failure,
        },
        rows,
    ))
}

/// Passes 2 and 3: histograms of the numeric columns over [min, max], then the values of the
/// bins that hold the needed order statistics.
fn quantile_passes(
    blocks: &RowBlocks,
    numeric: &[usize],
    moments: &[Moments],
) -> Result<Vec<Option<ExactQuantiles>>> {
    let template: Vec<Option<ExactQuantiles>> = (0..moments.len())
        .map(|i| {
            numeric
                .contains(&i)
                .then(|| ExactQuantiles::new(&moments[i]))
        })
        .collect();
    let (parts, _) = blocks.pass(
        || template.clone(),
        |q, f| {
            for &i in numeric {
                if let (Some(x), Some(q)) = (parse_field(f[i]), q[i].as_mut()) {
                    q.count(x);
                }
            }
        },
    )?;
    let mut quant = template;
    for p in &parts {
        for (a, b) in quant.iter_mut().zip(p) {
            if let (Some(a), Some(b)) = (a.as_mut(), b.as_ref()) {
                a.merge_counts(b);
            }
        }
    }
    drop(parts);
    // pass 3: the values of the bins that hold the needed order statistics
    let refine: Vec<usize> = numeric
        .iter()
        .copied()
        .filter(|&i| quant[i].as_mut().is_some_and(|q| q.plan_refinement()))
        .collect();
    if !refine.is_empty() {
        let empty: Vec<Option<ExactQuantiles>> = quant
            .iter()
            .enumerate()
            .map(|(i, q)| q.as_ref().filter(|_| refine.contains(&i)).map(|q| q.part()))
            .collect();
        let (parts, _) = blocks.pass(
            || empty.clone(),
            |q, f| {
                for &i in &refine {
                    if let (Some(x), Some(q)) = (parse_field(f[i]), q[i].as_mut()) {
                        q.collect(x);
                    }
                }
            },
        )?;
        for p in parts {
            for (a, b) in quant.iter_mut().zip(p) {
                if let (Some(a), Some(b)) = (a.as_mut(), b) {
                    a.merge_kept(b);
                }
            }
        }
    }
    Ok(quant)
}

/// Each numeric column's statistics (`None` for the others).
fn column_stats(
    ncols: usize,
    numeric: &[usize],
    moments: &[Moments],
    mut quant: Vec<Option<ExactQuantiles>>,
) -> Vec<Option<Stats>> {
    let mut stats: Vec<Option<Stats>> = vec![None; ncols];
    for &i in numeric {
        let mm = &moments[i];
        let q = quant[i].take().and_then(|q| q.finish());
        stats[i] = Some(Stats {
            count: mm.count(),
            mean: mm.mean(),
            sd: mm.sd(),
            min: mm.min(),
            max: mm.max(),
            p05: q.map(|q| q[0]),
            p25: q.map(|q| q[1]),
            p50: q.map(|q| q[2]),
            p75: q.map(|q| q[3]),
            p95: q.map(|q| q[4]),
        });
    }
    stats
}

// ---------------------------------------------------------------------------------------------
